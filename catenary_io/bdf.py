"""Nastran bulk data decks (through pyNastran): model -> deck variants.

The decks are written for MSC Nastran's semantics (QRG 2022.4; pages cited below) and
must make Nastran solve the model we solve: the same grids, elements, loads **and**
unstressed lengths. Nastran takes an element with no thermal strain as stress-free at
its grid length; our model's wires are drawn in their *tensioned* state (see
:mod:`catenary_io.model`). Every element's pre-strain ``eps = L0 / L - 1`` (``L`` its grid
length, ``L0`` its unstressed length: form-found or ``L / (1 + N / EA)``) is therefore a
thermal strain in the cards:

* one uniform temperature field, ``TEMPD 200 = -1 K`` selected by ``TEMPERATURE(LOAD)``,
  against ``TEMPD 201 = 0 K`` selected by ``TEMPERATURE(INITIAL)`` (QRG TEMPERATURE case
  control: in nonlinear static analysis the thermal strain is ``alpha (T - T0)`` with
  ``T0`` the TEMPERATURE(INITIAL) set; MAT1 ``TREF = 0`` gives linear elements the same
  ``T0``);
* one MAT1 per *tension group* (elements of one conductor with one pre-strain: contact
  wire, messenger, messenger between stitch clamps, stitch wire, each form-found
  dropper) whose expansion coefficient ``A = eps / (-1 K)`` carries the strain, so a
  MAT1's A is the group's pre-strain magnitude, not the conductor's alpha (named in its
  comment). A uniform field cannot leak between neighbouring elements as grid
  temperatures do (QRG TEMP: an element's temperature is the mean of its grids'), and
  only grid temperatures (TEMPD) are used, the thermal load every solution sequence
  applies to every element type.

Nastran's beam and rod strain is then ``(l - L) / L - eps`` and ours ``(l - L0) / L0``:
the same stress-free length, axial stiffnesses EA / L and EA / L0 that differ by the
pre-strain (about 1e-3), so at the design force the stretched lengths agree to
``L eps^2`` (0.7 mm over a 600 m EN 50318 contact wire). Droppers are exact: their PROD
area ``A = k L / E`` gives Nastran's rod the model's stiffness k (NSM restores the mass).
What only a Nastran run can confirm is MSC's large-rotation CBEAM strain measure at that
second order.

Other cards (SI units, PARAM,WTMASS,1.0):

* GRID (planar models: permanent single-point constraints 246 in the PS field);
* wires: CBEAM + PBEAM (A, I1 = I2 = EI/E, J = 2I, mass through MAT1 rho = mu/A);
  CBAR + PBAR in the linear variant (CBAR is linear in SOL 106);
* droppers: CROD + PROD, one per dropper; tension-only (the model's droppers carry no
  compression) through MATS1 TYPE=NLELAST with a TABLES1 stress-strain curve whose
  compressive slope is 1e-6 E (QRG MATS1: a nonlinear elastic curve defined in the first
  and third quadrants); linear in SOL 103's own subcases;
* CONM2 point masses; CELAS1 + PELAS grounded springs to one fixed ground grid; SPC1;
* FORCE: each wire's tension at its OWN anchor (a FORCE keeps its direction: a balance
  weight); GRAV; LOAD combining them (all loads in ONE subcase, the seed's finding);
  form-found elastic-support offsets as constant spring preload FORCEs;
* NLPARM: the seed's settings (NINC 24, KMETHOD AUTO, KSTEP 5, MAXITER 100, CONV UPW,
  EPSU = EPSP = EPSW 1e-3, MAXDIV 10, MAXBIS 10, INTOUT YES), tightened to 1e-4 above
  10 000 beam elements as the seed needed; EIGRL 0-30 Hz (the linear variant: ND = 50
  lowest modes, since the untensioned line has thousands of mHz modes in any band);
* with ``matrices``: a MALTER that writes KGG and MGG to the OP2 (``dialect`` 'msc': the
  QRG's label ``AFTER UPSTREAM SUPERELEMENT MATRIX AND LOAD ASSEMBLY``; 'nx': NX Nastran's
  ``(KGG, BGG, MGG, K4GG, PG)`` label of the pyNastran fixture static_solid_shell_bar_kelm).
  That KGG is elastic; the differential stiffness comes from the run's own element forces
  (``catenary reduce KGG.op2 --deck ... --preload sol106.op2``).

Variants: ``sol106`` cold start keeping its database (``scr=no``); ``restart103`` a
read-only restart of that database into SOL 103 that submits only what changes (QRG
RESTART, ASSIGN ``RUN1`` + ``RESTART LOGICAL=RUN1``; its Bulk Data is only the EIGRL):
the modes of the last converged nonlinear load step; ``sol106modes`` one SOL 106 run
with METHOD and PARAM,NMLOOP (modes at the last loop of the subcase); ``sol103preload``
SOL 103 with a *linear* static preload subcase (STATSUB(PRELOAD)): the linear-prestress
approximation, its static displacements meaningless for a sagging line; ``linear`` SOL
103 of CBAR/CROD, unprestressed (for solvers such as MYSTRAN).

Reading is :mod:`catenary_io.bdf_read` (Nastran's semantics: cards only).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from catenary_io import __version__
from catenary_io.atomic import atomic_path
from catenary_io.errors import InputError
from catenary_io.model import Model, default_unstressed_lengths

VARIANTS = ("sol106", "restart103", "sol106modes", "sol103preload", "linear")
SEED_NLPARM = {"ninc": 24, "kmethod": "AUTO", "kstep": 5, "maxiter": 100, "conv": "UPW",
               "epsu": 1e-3, "epsp": 1e-3, "epsw": 1e-3, "maxdiv": 10, "maxbis": 10,
               "intout": "YES"}
LARGE_DECK_BEAMS = 10_000  # the seed needed EPSU = EPSP = EPSW = 1e-4 above this
LOAD_ID, FORCE_ID, GRAV_ID, SPC_ID, NLPARM_ID, EIGRL_ID = 100, 10, 11, 1, 1, 2
TEMP_LOAD_ID, TEMP_INIT_ID = 200, 201
PRESTRAIN_DT = -1.0  # [K] the pre-strain field: TEMPD 200 against TEMPD 201 = 0
PRESTRAIN_EPS = 1e-14  # pre-strains that agree to this share one MAT1
COMPRESSIVE_SLOPE = 1e-6  # a slack dropper's tangent, as a fraction of E (not singular)
LINEAR_ND = 50  # modes the linear variant asks for (EIGRL ND, V2 blank)
DIALECTS = ("msc", "nx")
HOW_TO_RUN = {
    "sol106": "nastran sol106.bdf scr=no   (keeps sol106.MASTER/DBALL for the restart)",
    "restart103": "nastran restart103.bdf   (after sol106.bdf scr=no, in the same folder)",
    "sol106modes": "nastran sol106modes.bdf",
    "sol103preload": "nastran sol103preload.bdf",
    "linear": "nastran linear.bdf   (or MYSTRAN: mystran linear.bdf; MYSTRAN needs EIGRL "
              "V2 blank and exits 0 even when it stops on an error: read its F06)",
}
PURPOSE = {
    "sol106": "nonlinear static (gravity + tensions + pre-strains, one subcase), "
              "cold start keeping its database",
    "restart103": "normal modes of the last converged SOL 106 state: read-only restart, "
                  "only the changes",
    "sol106modes": "nonlinear static and normal modes of the prestressed state in one run",
    "sol103preload": "normal modes with LINEAR prestress (STATSUB(PRELOAD) of a linear "
                     "static subcase): an approximation, for comparison",
    "linear": "unprestressed normal modes of CBAR/CROD (no LGDISP, no preload)",
}
# MALTER anchors after the g-set assembly of KGG/MGG (QRG MALTER remark 10 for MSC; the
# NX label as in the pyNastran fixture static_solid_shell_bar_kelm.bdf, an NX run)
MALTER_LABEL = {"msc": "MALTER:AFTER UPSTREAM SUPERELEMENT MATRIX AND LOAD ASSEMBLY",
                "nx": "MALTER:(KGG, BGG, MGG, K4GG, PG)"}


@dataclass(frozen=True)
class DeckSettings:
    """Analysis settings a deck carries.

    ``nlparm``: NLPARM fields over the defaults (:func:`default_nlparm`); ``eigrl``:
    (V1, V2, ND), None for each variant's default; ``matrices``: ask Nastran for KGG and
    MGG in the OP2 (MALTER of ``dialect`` 'msc' or 'nx'); ``slack_droppers``: tension-only
    droppers in the SOL 106 variants (MATS1 NLELAST). Off by default: the QRG pages we
    could read do not say whether MSC evaluates an NLELAST curve at the mechanical strain
    (total less thermal), and the form-found dropper lengths are a thermal strain; every
    dropper of a form-found line is in tension, where a linear CROD is the same."""

    nlparm: dict = field(default_factory=dict)
    eigrl: tuple | None = None
    matrices: bool = False
    dialect: str = "msc"
    slack_droppers: bool = False


def default_nlparm(n_beams: int) -> dict:
    """The seed's NLPARM, with EPSU = EPSP = EPSW = 1e-4 above 10 000 beam elements."""
    nl = dict(SEED_NLPARM)
    if n_beams > LARGE_DECK_BEAMS:
        nl.update(epsu=1e-4, epsp=1e-4, epsw=1e-4)
    return nl


def eigrl_for(variant: str, settings: DeckSettings) -> tuple:
    if settings.eigrl is not None:
        return tuple(settings.eigrl)
    return (0.0, None, LINEAR_ND) if variant == "linear" else (0.0, 30.0, None)


def prestrain(model: Model) -> np.ndarray:
    """Each element's pre-strain ``L0 / L - 1`` ``(m,)`` (L: grid length, L0: unstressed)."""
    L = model.element_lengths()
    L0 = (model.unstressed_length if model.unstressed_length is not None
          else default_unstressed_lengths(model))
    return L0 / L - 1.0


def dropper_stiffness(model: Model) -> np.ndarray:
    """Axial stiffness k [N/m] of every element as our solver takes it (droppers: the
    given k or EA / L0; NaN for wires)."""
    L0 = (model.unstressed_length if model.unstressed_length is not None
          else default_unstressed_lengths(model))
    given = np.array([w.stiffness for w in model.wires])[model.elements.wire]
    k = np.where(np.isfinite(given), given, model.element_property("axial_stiffness") / L0)
    return np.where(model.element_roles == "dropper", k, np.nan)


def _orientation(d: np.ndarray) -> np.ndarray:
    """CBEAM orientation vectors: horizontal and normal to the element (v = z x e1)."""
    e1 = d / np.linalg.norm(d, axis=1)[:, None]
    v = np.cross([0.0, 0.0, 1.0], e1)
    steep = np.linalg.norm(v, axis=1) < 1e-6
    v[steep] = [1.0, 0.0, 0.0]
    return v / np.linalg.norm(v, axis=1)[:, None]


class _Materials:
    """MAT1 ids by (conductor, pre-strain group), PBEAM/PBAR ids by (conductor, MAT1)."""

    def __init__(self, bdf, model: Model, linear: bool):
        self.bdf, self.model, self.linear = bdf, model, linear
        self.mat: dict[tuple, int] = {}
        self.prop: dict[tuple, int] = {}
        self.next_id = 1

    def _id(self) -> int:
        self.next_id += 1
        return self.next_id - 1

    def material(self, conductor: str, eps: float, tension_only: bool = False) -> int:
        c = self.model.conductors[conductor]
        group = 0.0 if self.linear else round(eps / PRESTRAIN_EPS) * PRESTRAIN_EPS
        key = (conductor, group, tension_only)
        if key not in self.mat:
            mid = self._id()
            self.mat[key] = mid
            alpha = c.thermal_expansion if self.linear else eps / PRESTRAIN_DT
            what = (f"conductor {conductor}" if self.linear else
                    f"conductor {conductor}, pre-strain {eps:.6e} (A = pre-strain per K of "
                    f"TEMPD {TEMP_LOAD_ID}; its alpha {c.thermal_expansion:.3g}/K)")
            self.bdf.add_mat1(mid, c.youngs_modulus, None, 0.3, rho=c.mass_per_length / c.area,
                              a=float(alpha), tref=0.0, comment=what)
            if tension_only:
                tid = self._id()
                E = c.youngs_modulus
                # strain from -1 to 1 (the table extrapolates): compression nearly free
                self.bdf.add_tables1(tid, np.array([-1.0, 0.0, 1.0]),
                                     np.array([-COMPRESSIVE_SLOPE * E, 0.0, E]),
                                     comment="tension-only dropper: stress against strain")
                self.bdf.add_mats1(mid, tid, "NLELAST", None, None, None, None, None)
        return self.mat[key]

    def beam_property(self, conductor: str, mid: int) -> int:
        key = (conductor, mid)
        if key not in self.prop:
            pid = self._id()
            self.prop[key] = pid
            c = self.model.conductors[conductor]
            inertia = c.second_moment
            if self.linear:
                self.bdf.add_pbar(pid, mid, A=c.area, i1=inertia, i2=inertia, i12=0.0,
                                  j=2 * inertia)
            else:
                self.bdf.add_pbeam(pid, mid, [0.0], ["YES"], [c.area], [inertia], [inertia],
                                   [0.0], [2 * inertia])
        return self.prop[key]


def build_bdf(model: Model, variant: str = "sol106", settings: DeckSettings | None = None,
              source: str = ""):
    """A pyNastran ``BDF`` object of one deck variant."""
    from pyNastran.bdf.bdf import BDF

    if variant not in VARIANTS:
        raise InputError(f"unknown deck variant '{variant}' (known: {', '.join(VARIANTS)})")
    s = settings or DeckSettings()
    if s.dialect not in DIALECTS:
        raise InputError(f"unknown Nastran dialect '{s.dialect}' (known: {', '.join(DIALECTS)})")
    bdf = BDF(debug=False, log=_quiet_log())
    n_beams = int(np.sum(model.element_roles != "dropper"))
    nl = {**default_nlparm(n_beams), **s.nlparm}
    if variant == "restart103":  # a restart submits only what changes (QRG RESTART)
        _restart_bulk(bdf, s, nl)
        return bdf
    linear = variant == "linear"
    planar = model.is_planar
    for nid, xyz in zip(model.nodes.ids, model.nodes.xyz, strict=True):
        bdf.add_grid(int(nid), xyz, ps="246" if planar else "")
    eps = np.zeros(len(model.elements)) if linear else prestrain(model)
    mats = _Materials(bdf, model, linear)
    # slack droppers (opt-in, see DeckSettings): nonlinear elastic in SOL 106 only
    tension_only = s.slack_droppers and variant in ("sol106", "sol106modes")
    _elements(bdf, model, eps, mats, tension_only)
    _masses_springs_constraints(bdf, model, planar, mats)
    _loads(bdf, model)
    with_temp = not linear and bool(np.any(eps != 0.0))
    if with_temp:
        bdf.add_tempd(TEMP_LOAD_ID, PRESTRAIN_DT, comment="pre-strain field (see MAT1 A)")
        bdf.add_tempd(TEMP_INIT_ID, 0.0, comment="stress-free temperature")
    _analysis(bdf, variant, s, nl)
    _case_control(bdf, variant, with_temp, s)
    return bdf


def _restart_bulk(bdf, s: DeckSettings, nl: dict) -> None:
    """The restart103 deck: its EIGRL and the loop it restarts from, nothing of the model."""
    _add_eigrl(bdf, "restart103", s)
    # from the last loop of subcase 1 (QRG LOOPID: the default of a SOL 106 restart);
    # NMLOOP: the nonlinear stiffness (QRG ESE remark 7, "a PARAM NMLOOP restart")
    bdf.add_param("SUBCASID", [1])
    bdf.add_param("NMLOOP", [int(nl["ninc"])])
    _case_control(bdf, "restart103", False, s)


def _add_eigrl(bdf, variant: str, s: DeckSettings) -> None:
    eig = eigrl_for(variant, s)
    bdf.add_eigrl(EIGRL_ID, v1=eig[0], v2=eig[1], nd=eig[2])


def _elements(bdf, model: Model, eps: np.ndarray, mats: _Materials,
              tension_only: bool) -> None:
    """Every wire's elements with their properties and materials, wire by wire: a CROD
    for each dropper, CBEAMs (CBARs in the linear variant) for the other wires. ``eps``:
    each element's pre-strain ``(m,)``."""
    k_dropper = dropper_stiffness(model)
    lengths = model.element_lengths()
    ends_xyz = model.element_xyz()
    for w_idx, w in enumerate(model.wires):
        sel = np.where(model.elements.wire == w_idx)[0]
        tag = (f"catenary-wire {w.name} role={w.role} section={w.section} "
               f"conductor={w.conductor}")
        if w.role == "dropper":
            e = sel[0]
            _dropper_rod(bdf, model, e, eps[e], k_dropper[e] * lengths[e], mats,
                         tension_only, tag)
            continue
        vecs = _orientation(ends_xyz[sel, 1] - ends_xyz[sel, 0])
        add = bdf.add_cbar if mats.linear else bdf.add_cbeam
        for j, (e, v) in enumerate(zip(sel, vecs, strict=True)):
            pid = mats.beam_property(w.conductor, mats.material(w.conductor, eps[e]))
            n1, n2 = (int(x) for x in model.elements.nodes[e])
            add(int(model.elements.ids[e]), pid, [n1, n2], list(v), None,
                comment=tag if j == 0 else "")


def _dropper_rod(bdf, model: Model, e: int, eps: float, k_length: float, mats: _Materials,
                 tension_only: bool, tag: str) -> None:
    """The CROD and PROD of the dropper at element position ``e``: its area ``A = k L / E``
    gives the rod the dropper's stiffness ``k`` (``k_length``: k L [N]), its NSM the mass."""
    conductor = model.wires[model.elements.wire[e]].conductor
    c = model.conductors[conductor]
    mid = mats.material(conductor, eps, tension_only)
    area = k_length / c.youngs_modulus  # EA / L = k
    pid = mats._id()
    bdf.add_prod(pid, mid, area, nsm=c.mass_per_length - c.mass_per_length / c.area * area)
    n1, n2 = (int(v) for v in model.elements.nodes[e])
    bdf.add_crod(int(model.elements.ids[e]), pid, [n1, n2], comment=tag)


def _loads(bdf, model: Model) -> None:
    """FORCE of each anchor tension, FORCE preloads of the springs' offsets, GRAV and the
    LOAD that combines them."""
    for node, vec in zip(model.forces.node, model.forces.vector, strict=True):
        mag = float(np.linalg.norm(vec))
        if mag:
            bdf.add_force(FORCE_ID, int(node), mag, list(vec / mag))
    # form-found elastic-support offsets: a linear spring's offset is a constant preload
    for node, kxyz, off in zip(model.springs.node, model.springs.stiffness,
                               model.springs.offset, strict=True):
        f = kxyz * off
        mag = float(np.linalg.norm(f))
        if mag > 0:
            bdf.add_force(FORCE_ID, int(node), mag, list(f / mag),
                          comment="catenary-spring-preload")
    g = float(np.linalg.norm(model.gravity))
    bdf.add_grav(GRAV_ID, g, list(model.gravity / g) if g else [0.0, 0.0, -1.0])
    grav = bdf.loads[GRAV_ID][-1]
    grav.mb = None  # field 8 blank: MB only concerns partitioned superelements (QRG GRAV)
    bdf.add_load(LOAD_ID, 1.0, [1.0, 1.0], [FORCE_ID, GRAV_ID])


def _analysis(bdf, variant: str, s: DeckSettings, nl: dict) -> None:
    """PARAMs, NLPARM (``nl``: its fields) and EIGRL of the variant."""
    bdf.add_param("WTMASS", [1.0])
    bdf.add_param("POST", [-1])
    bdf.add_param("AUTOSPC", ["YES"])
    if variant in ("sol106", "sol106modes"):
        bdf.add_param("LGDISP", [1])
        bdf.add_nlparm(NLPARM_ID, ninc=nl["ninc"], kmethod=nl["kmethod"], kstep=nl["kstep"],
                       max_iter=nl["maxiter"], conv=nl["conv"], int_out=nl["intout"],
                       eps_u=nl["epsu"], eps_p=nl["epsp"], eps_w=nl["epsw"],
                       max_div=nl["maxdiv"], max_bisect=nl["maxbis"])
    if variant == "sol106modes":
        # QRG 2022.4 NMLOOP: modes "at the last iteration loop of each subcase" (the final
        # converged load, whatever the bisections); NINC is also the last loop's number
        # where a release reads the value as a loop id and the run did not bisect
        bdf.add_param("NMLOOP", [int(nl["ninc"])])
    if variant != "sol106":
        _add_eigrl(bdf, variant, s)


def _masses_springs_constraints(bdf, model: Model, planar: bool, mats: _Materials) -> None:
    eid = int(model.elements.ids.max()) + 1
    for node, m in zip(model.masses.node, model.masses.mass, strict=True):
        bdf.add_conm2(eid, int(node), float(m))
        eid += 1
    pelas: dict[float, int] = {}
    ground = int(model.nodes.ids.max()) + 1
    if len(model.springs):
        # one fixed ground grid for every spring (MYSTRAN rejects blank CELAS1 G2)
        bdf.add_grid(ground, [0.0, 0.0, 0.0], comment="catenary-ground: springs end here")
        bdf.add_spc1(SPC_ID, "123456", [ground])
    for node, kxyz in zip(model.springs.node, model.springs.stiffness, strict=True):
        for dof in np.where(kxyz > 0)[0]:
            k = float(kxyz[dof])
            if k not in pelas:
                pelas[k] = mats._id()
                bdf.add_pelas(pelas[k], k)
            bdf.add_celas1(eid, pelas[k], [int(node), ground], c1=int(dof) + 1, c2=int(dof) + 1)
            eid += 1
    patterns: dict[str, list[int]] = {}
    for node, dofs in zip(model.constraints.node, model.constraints.dofs, strict=True):
        comp = "".join(str(k + 1) for k in np.where(dofs)[0])
        if planar:
            comp = "".join(ch for ch in comp if ch not in "246")
        if comp:
            patterns.setdefault(comp, []).append(int(node))
    for comp, nodes in patterns.items():
        bdf.add_spc1(SPC_ID, comp, nodes)


def _case_control(bdf, variant: str, with_temp: bool, s: DeckSettings) -> None:
    from pyNastran.bdf.case_control_deck import CaseControlDeck

    out = ["  DISPLACEMENT(PLOT,SORT1) = ALL", "  SPCFORCES(PLOT,SORT1) = ALL",
           "  FORCE(PLOT,SORT1) = ALL", "  STRESS(PLOT,SORT1) = ALL"]
    head = ["TITLE = catenary-toolkit deck", "ECHO = NONE"]
    nonlinear = variant in ("sol106", "sol106modes")
    if with_temp and nonlinear:
        head.append(f"TEMPERATURE(INITIAL) = {TEMP_INIT_ID}")
    static = ["SUBCASE 1", "  LABEL = gravity + tensions + pre-strains (one subcase)",
              f"  SPC = {SPC_ID}", f"  LOAD = {LOAD_ID}"]
    if with_temp:
        static.append(f"  TEMPERATURE(LOAD) = {TEMP_LOAD_ID}")
    exe: list[str] = []
    if variant == "sol106":
        lines, sol = static + [f"  NLPARM = {NLPARM_ID}"] + out, 106
    elif variant == "sol106modes":
        lines, sol = static + [f"  NLPARM = {NLPARM_ID}", f"  METHOD = {EIGRL_ID}"] + out, 106
    elif variant == "restart103":
        # read-only restart (QRG RESTART example 3): the cold start's database is kept
        exe = ["ASSIGN RUN1='sol106.MASTER'", "RESTART LOGICAL=RUN1"]
        lines = ["SUBCASE 1", "  LABEL = modes of the last converged SOL 106 state",
                 f"  SPC = {SPC_ID}", f"  METHOD = {EIGRL_ID}",
                 "  DISPLACEMENT(PLOT,SORT1) = ALL"]
        sol = 103
    elif variant == "sol103preload":
        lines = static + out + ["SUBCASE 2", "  LABEL = modes with linear prestress",
                                f"  SPC = {SPC_ID}", f"  METHOD = {EIGRL_ID}",
                                "  STATSUB(PRELOAD) = 1", "  DISPLACEMENT(PLOT,SORT1) = ALL"]
        sol = 103
    else:
        lines = ["SUBCASE 1", "  LABEL = unprestressed modes", f"  SPC = {SPC_ID}",
                 f"  METHOD = {EIGRL_ID}", "  DISPLACEMENT(PLOT,SORT1) = ALL"]
        sol = 103
    alter = []
    if s.matrices and variant != "restart103":
        alter = [f"MALTER '{MALTER_LABEL[s.dialect]}' $",
                 "OUTPUT2 KGG//-3/-12/KGG// $", "OUTPUT2 MGG//-3/-12/MGG// $"]
    bdf.sol = sol
    bdf.executive_control_lines = exe + [f"SOL {sol}"] + alter + ["CEND"]
    bdf.sol_iline = len(exe)
    bdf.case_control_deck = CaseControlDeck(head + lines + ["BEGIN BULK"], log=bdf.log)


def deck_header(model: Model, variant: str, source: str) -> str:
    lines = [f"catenary-toolkit {__version__} Nastran deck, variant '{variant}'",
             f"model: {model.name}", f"source: {source or '(in memory)'}",
             "units: SI (m, kg, s, N, Pa); PARAM,WTMASS,1.0",
             f"purpose: {PURPOSE[variant]}", f"run: {HOW_TO_RUN[variant]}"]
    if variant != "linear" and variant != "restart103":
        lines.append(f"pre-strain: TEMPD {TEMP_LOAD_ID} = {PRESTRAIN_DT:g} K against "
                     f"TEMPERATURE(INITIAL) TEMPD {TEMP_INIT_ID} = 0 K; each MAT1 A is its "
                     "tension group's pre-strain L0/L - 1 per K of that field")
    if variant == "restart103":
        lines.append("bulk data: only the EIGRL; the model is the cold start's database")
    return "".join(f"$ {line}\n" for line in lines)


def write_deck(model: Model, path: str | Path, variant: str = "sol106",
               settings: DeckSettings | None = None, source: str = "") -> Path:
    """Write one deck variant (atomically), with its header comment and ENDDATA."""
    bdf = build_bdf(model, variant, settings, source)
    with atomic_path(path) as tmp:
        bdf.write_bdf(str(tmp), enddata=True, write_header=True, size=16)
        body = tmp.read_text()
        tmp.write_text(deck_header(model, variant, source) + body)
    return Path(path)


def _quiet_log():
    from cpylog import get_logger

    return get_logger(level="error")
