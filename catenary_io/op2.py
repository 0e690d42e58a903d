"""OP2 results through pyNastran: writing ours, reading ours and Nastran's.

Written tables (MSC dialect):

* ``OUGV1`` subcase 1, nonlinear statics (analysis code 10): the displacements of every
  stored load step with its load factor;
* ``OEF1X`` subcase 1: the axial force of every element at the last step as a CROD force
  table (axial, torque = 0), element ids as in the model (stresses N/A go to the HDF5
  file: pyNastran 1.4 wrote a rod stress table built from arrays that it could not read
  back);
* ``OUGV1`` subcase 2, real eigenvectors (table code 7): mass-normalised mode shapes,
  eigenvalues and frequencies in the headers (pyNastran 1.4 writes no LAMA table).

OP2 real tables are single precision: values read back equal ours to float32.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from catenary_io.atomic import atomic_path
from catenary_io.errors import FormatError, InputError, Problem
from catenary_io.results import ModesResult, StaticResult

STATIC_SUBCASE = 1
MODES_SUBCASE = 2


def _node_gridtype(node_ids: np.ndarray) -> np.ndarray:
    return np.column_stack([node_ids, np.ones(len(node_ids), dtype=np.int64)])


def write_op2(path: str | Path, static: StaticResult | None = None,
              modes: ModesResult | None = None, title: str = "catenary-toolkit") -> Path:
    """Write results to an OP2 file (atomically)."""
    from pyNastran.op2.op2 import OP2
    from pyNastran.op2.tables.oef_forces.oef_force_objects import RealRodForceArray
    from pyNastran.op2.tables.oug.oug_displacements import RealDisplacementArray
    from pyNastran.op2.tables.oug.oug_eigenvectors import RealEigenvectorArray

    op2 = OP2(debug=False, log=_quiet_log())
    op2.set_mode("msc")
    title = title[:128]
    if static is not None:
        ngt = _node_gridtype(static.node_ids)
        disp = RealDisplacementArray.add_transient_case(
            "OUGV1", ngt, static.displacements.astype(np.float32), STATIC_SUBCASE,
            times=static.load_factors.astype(np.float32), title=title,
            subtitle="nonlinear static", label="displacements per load step")
        disp.analysis_code = 10
        disp.approach_code = 100 + disp.approach_code % 10
        disp.lftsfqs = static.load_factors.astype(np.float32)
        op2.displacements[STATIC_SUBCASE] = disp
        if static.axial_force.size:
            data = np.zeros((1, len(static.element_ids), 2), dtype=np.float32)
            data[0, :, 0] = static.axial_force[-1]
            force = RealRodForceArray.add_static_case(
                "OEF1X", "CROD", static.element_ids, data, STATIC_SUBCASE, title=title,
                subtitle="nonlinear static", label="axial force, last load step")
            op2.op2_results.force.crod_force[STATIC_SUBCASE] = force
    if modes is not None and len(modes):
        ngt = _node_gridtype(modes.node_ids)
        vec = RealEigenvectorArray.add_modal_case(
            "OUGV1", ngt, modes.shapes.astype(np.float32), MODES_SUBCASE,
            modes=np.arange(1, len(modes) + 1), eigenvalues=modes.eigenvalues,
            mode_cycles=modes.frequencies, title=title, subtitle="normal modes",
            label="mass-normalised eigenvectors")
        vec.table_code = 7
        op2.eigenvectors[MODES_SUBCASE] = vec
    with atomic_path(path) as tmp:
        op2.write_op2(str(tmp), post=-1, endian=b"<", nastran_format="msc")
    return Path(path)


def _quiet_log():
    from cpylog import get_logger  # pyNastran's logger package

    return get_logger(level="error")


@dataclass
class Op2Results:
    """Everything read from one OP2 file, in the solver's result types.

    ``matrices``: name -> scipy sparse matrix (DMAP OUTPUT2 matrices such as KGG, MGG,
    KELM); ``fatal``: the file ends with a Nastran FATAL marker (what came before it is
    kept and reported).
    """

    path: str
    statics: dict = field(default_factory=dict)  # subcase -> StaticResult
    modes: dict = field(default_factory=dict)  # subcase -> ModesResult
    matrices: dict = field(default_factory=dict)
    tables: list[str] = field(default_factory=list)
    fatal: bool = False


def read_op2(path: str | Path) -> Op2Results:
    """Read displacements (every load step), eigenvectors/eigenvalues and rod forces.

    Broken, truncated or non-OP2 files raise :class:`InputError` / :class:`FormatError`.
    """
    from pyNastran.op2.op2 import OP2

    path = Path(path)
    if not path.is_file():
        raise InputError(Problem("file not found", str(path)))
    from pyNastran.f06.errors import FatalError

    from catenary_io.hdf5 import memory_capped

    op2 = OP2(debug=False, log=_quiet_log())
    fatal = False
    try:
        with memory_capped(path, "OP2 file"), contextlib.redirect_stdout(io.StringIO()):
            op2.read_op2(str(path), skip_undefined_matrices=False)  # (it prints on odd tables)
    except FatalError:
        fatal = True  # Nastran wrote a FATAL marker; keep what precedes it
    except (FormatError, MemoryError):
        raise
    except Exception as exc:  # pyNastran raises many types on a broken file
        raise FormatError(Problem(f"not a readable OP2 file ({type(exc).__name__}: "
                                  f"{str(exc)[:120]})", str(path))) from None
    out = Op2Results(str(path), fatal=fatal)
    try:
        _collect(op2, out)
    except Exception as exc:  # a file that parsed into inconsistent tables
        raise FormatError(Problem(f"inconsistent OP2 tables ({type(exc).__name__}: "
                                  f"{str(exc)[:120]})", str(path))) from None
    problems = _problems(out)
    if problems:
        raise FormatError([Problem(p, str(path)) for p in problems])
    if not out.statics and not out.modes and not out.matrices:
        raise FormatError(Problem("no displacement, eigenvector or matrix table in this OP2 "
                                  f"file (tables: {', '.join(out.tables) or 'none'})",
                                  str(path)))
    return out


def _problems(out: Op2Results) -> list[str]:
    """What makes the tables read unusable: sizes that disagree, repeated or non-positive
    ids, numbers that are not finite (an axial stress may be NaN: none in the file)."""
    problems: list[str] = []
    for sub, s in out.statics.items():
        if _node_table(problems, f"displacements of subcase {sub}", s.displacements,
                       s.node_ids, s.load_factors, "load factors"):
            if s.axial_force.size:
                _ids(problems, f"forces of subcase {sub}: the element ids", s.element_ids)
                _finite(problems, f"forces of subcase {sub}", s.axial_force)
            if s.axial_stress.size:
                _finite(problems, f"stresses of subcase {sub}", s.axial_stress, nan_ok=True)
    for sub, m in out.modes.items():
        _node_table(problems, f"eigenvectors of subcase {sub}", m.shapes, m.node_ids,
                    m.eigenvalues, "eigenvalues")
    for name, matrix in out.matrices.items():
        _finite(problems, f"matrix {name}", np.asarray(matrix.data))
    return problems


def _node_table(problems: list, where: str, data, node_ids, per_row, what: str) -> bool:
    """Check a (rows, nodes, 6) table with its node ids and one ``what`` per row."""
    rows, n = data.shape[:2]
    if data.shape[2:] != (6,) or len(node_ids) != n or per_row.shape != (rows,):
        problems.append(f"{where}: {data.shape} for {len(node_ids)} nodes and "
                        f"{len(per_row)} {what}")
        return False
    _ids(problems, f"{where}: the node ids", node_ids)
    _finite(problems, where, data)
    _finite(problems, f"{where}: the {what}", per_row)
    return True


def _ids(problems: list, where: str, ids) -> None:
    if len(ids) and (ids.min() < 1 or len(np.unique(ids)) != len(ids)):
        problems.append(f"{where} repeat an id or hold one below 1")


def _finite(problems: list, where: str, a, nan_ok: bool = False) -> None:
    bad = np.isinf(a) if nan_ok else ~np.isfinite(a)
    if np.any(bad):
        problems.append(f"{where} holds {a[bad].ravel()[0]}, not a finite number")


def _line_element_tables(tables) -> dict:
    """Subcase -> (element ids, values (n_steps, m)) from (table dict, kind, column) triples.

    ``kind`` 'beam' tables have stations: end A of each element is kept, and a column
    ``slice`` is averaged (a beam's axial stress is the mean of its fibre stresses)."""
    out: dict = {}
    for table_dict, kind, column in tables:
        for key, table in table_dict.items():
            sub = _subcase(key)
            data = np.asarray(table.data)
            if kind == "beam":
                eids = np.asarray(table.element_node)[:, 0]
                first = np.concatenate([[True], eids[1:] != eids[:-1]])
                values = data[:, first][:, :, column]
                ids = eids[first]
                if values.ndim == 3:
                    values = values.mean(axis=2)
            else:
                ids, values = np.asarray(table.element), data[:, :, column]
            if sub in out:
                ids = np.concatenate([out[sub][0], ids])
                values = np.concatenate([out[sub][1], values], axis=1)
            out[sub] = (ids.astype(np.int64), values.astype(float))
    return out


def _axial(op2) -> dict:
    """Axial forces [N] of rods, bars and beams by subcase (columns as pyNastran's
    headers: rod 'axial', bar 'axial', beam 'axial_force')."""
    force = op2.op2_results.force
    return _line_element_tables([(force.crod_force, "rod", 0), (force.cbar_force, "bar", 6),
                                 (force.cbeam_force, "beam", 5)])


def _axial_stress(op2) -> dict:
    """Axial stresses [Pa] of rods, bars and beams by subcase."""
    stress = op2.op2_results.stress
    return _line_element_tables([(stress.crod_stress, "rod", 0), (stress.cbar_stress, "bar", 4),
                                 (stress.cbeam_stress, "beam", slice(0, 4))])


def _collect(op2, out: Op2Results) -> None:
    import scipy.sparse as sp

    out.tables = sorted(name for name in op2.get_table_types() if _present(op2, name))
    for name, matrix in op2.matrices.items():
        data = getattr(matrix, "data", None)
        if data is None:
            continue
        out.matrices[str(name)] = sp.csr_matrix(data) if not sp.issparse(data) else data.tocsr()
    forces = _axial(op2)
    stresses = _axial_stress(op2)
    for key, table in op2.displacements.items():
        sub = _subcase(key)
        n_steps = table.data.shape[0]
        steps = getattr(table, "lftsfqs", None) if table.analysis_code == 10 else None
        steps = np.asarray(steps, dtype=float) if steps is not None else np.ones(n_steps)
        ids, axial = forces.get(sub, (np.zeros(0, dtype=np.int64), np.zeros((0, 0))))
        if axial.size and axial.shape[0] != len(steps):
            axial = axial[-1:]
        sids, sigma = stresses.get(sub, (ids, np.zeros((0, 0))))
        if sigma.size and not np.array_equal(sids, ids):
            order = {e: k for k, e in enumerate(sids.tolist())}
            pick = [order.get(e, -1) for e in ids.tolist()]
            sigma = np.where(np.array(pick)[None, :] >= 0, sigma[:, pick], np.nan) \
                if len(ids) else sigma
            ids = ids if len(ids) else sids
        if sigma.size and sigma.shape[0] != len(steps):
            sigma = sigma[-1:]
        out.statics[sub] = StaticResult(
            node_ids=np.asarray(table.node_gridtype[:, 0], dtype=np.int64),
            displacements=np.asarray(table.data, dtype=float),
            load_factors=steps, element_ids=ids, axial_force=axial, axial_stress=sigma,
            title=str(getattr(table, "title", "")).strip())
    for key, table in op2.eigenvectors.items():
        sub = _subcase(key)
        eig = _eigenvalues(op2, table)
        out.modes[sub] = ModesResult(
            node_ids=np.asarray(table.node_gridtype[:, 0], dtype=np.int64),
            eigenvalues=eig, shapes=np.asarray(table.data, dtype=float),
            generalized_mass=np.ones(len(eig)),
            title=str(getattr(table, "title", "")).strip())


def _present(op2, name: str) -> bool:
    obj = op2
    for part in name.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            return False
    return bool(obj) if isinstance(obj, dict) else obj is not None and not callable(obj)


def _subcase(key) -> int:
    return int(key[0] if isinstance(key, tuple) else key)


def _eigenvalues(op2, table) -> np.ndarray:
    """Eigenvalues [rad^2/s^2]: from the LAMA table when present, else the headers."""
    for lama in op2.eigenvalues.values():
        values = np.asarray(lama.eigenvalues, dtype=float)
        if len(values) >= table.data.shape[0]:
            return values[: table.data.shape[0]]
    eigns = np.asarray(getattr(table, "eigns", []), dtype=float)
    cycles = np.asarray(getattr(table, "mode_cycles", []), dtype=float)
    if len(eigns) == table.data.shape[0] and np.any(eigns != 0):
        return eigns
    if len(cycles) == table.data.shape[0]:
        return (2 * np.pi * cycles) ** 2
    return eigns
