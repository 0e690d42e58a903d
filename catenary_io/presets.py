"""Preset line designs with their provenance.

Tags as in ``shared/domain/reference-cases.md``: [C] confirmed in a published source,
[S] secondary (widely reproduced), [U] typical value used where no source gives one.
Every preset keeps a ``provenance`` dict (parameter -> tag and source) and a one-line
``source`` that the survey file carries.
"""

from __future__ import annotations

from collections.abc import Callable

from catenary_io.design import LineDesign, StitchDesign

EN50318_SRC = ("EN 50318:2002 Annex A reference catenary, as widely reproduced [S]; "
               "values marked [U] are not given there")
BENCH_SRC = "Bruni et al. (2015), Vehicle System Dynamics 53(3), benchmark catenary [S]"
RE_SRC = "German standard catenary (DB Re series), typical design values [U]/[S]"


def en50318(n_spans: int = 10) -> LineDesign:
    """EN 50318:2002 reference catenary: 10 x 60 m, simple (no stitch), 9 droppers/span."""
    return LineDesign(
        name="EN 50318:2002 reference catenary",
        spans=(60.0,) * n_spans,
        contact_wire="EN50318-CW", contact_wire_tension=20e3,
        messenger_wire="EN50318-MW", messenger_tension=16e3,
        system_height=1.2, contact_wire_height=5.3, presag=0.0,
        first_dropper=4.5, droppers_per_span=9,
        dropper_conductor="BzII-10", dropper_stiffness=1e5,
        support="support-en50318", steady_arm="steady-arm-generic",
        damping_ratio=0.005,
        description="EN 50318:2002 reference model, 10 spans of 60 m",
        source=EN50318_SRC,
        provenance={
            "spans": "10 x 60 m [S]", "droppers_per_span": "9 [S]",
            "contact_wire": "1.35 kg/m, EI 195 N m2, 20 kN [S]",
            "messenger_wire": "1.07 kg/m, EI 131.7 N m2, 16 kN [S]",
            "dropper_stiffness": "1e5 N/m in tension, none in compression [S]",
            "support": "messenger support stiffness 5e4 N/m [S]",
            "damping_ratio": "structural damping about 0.005 [S]",
            "system_height": "1.2 m [U]", "presag": "none [U]",
            "first_dropper": "4.5 m, the rest evenly spaced [U]",
            "contact_wire_height": "5.3 m [U] (irrelevant in 2D)",
            "dropper_conductor": "Bz II 10 mass [U]",
            "clamps": "benchmark 2015 clamp masses 0.195/0.165 kg [U]",
            "steady_arm": "1 kg hinged arm [U]",
        },
    )


def benchmark(n_spans: int = 10) -> LineDesign:
    """The 2015 international benchmark catenary: 55 m spans, presag 55 mm."""
    return LineDesign(
        name="2015 benchmark catenary",
        spans=(55.0,) * n_spans,
        contact_wire="BENCH2015-CW", contact_wire_tension=22e3,
        messenger_wire="BENCH2015-MW", messenger_tension=16e3,
        system_height=1.2, contact_wire_height=5.3, presag=0.055,
        first_dropper=4.5, droppers_per_span=9,
        dropper_conductor="BENCH2015-DROPPER",
        dropper_top_clamp="clamp-dropper-mw", dropper_bottom_clamp="clamp-dropper-cw",
        support="support-rigid", steady_arm="steady-arm-generic",
        description="Benchmark catenary of Bruni et al. 2015, 10 spans of 55 m",
        source=BENCH_SRC,
        provenance={
            "spans": "55 m [S]", "droppers": "9 at 4.5 m then every 5.75 m [S]",
            "presag": "55 mm = span/1000, parabolic (0, 24, 41, 52, 55 mm) [S]",
            "contact_wire": "1.35 kg/m, EI 195 N m2, 22 kN [S]",
            "messenger_wire": "1.08 kg/m, EI 131.7 N m2, 16 kN [S]",
            "dropper": "EA 200 kN, 0.117 kg/m [S]",
            "clamps": "0.195 kg messenger side, 0.165 kg contact-wire side [S]",
            "system_height": "1.2 m [S]", "n_spans": "10 [U]",
            "support": "rigid messenger support [U]", "steady_arm": "1 kg hinged arm [U]",
        },
    )


def _re(name, cw, t_cw, mw, t_mw, stitch, speed, n_spans=10, span=65.0):
    return LineDesign(
        name=f"{name} ({speed} km/h)",
        spans=(span,) * n_spans,
        contact_wire=cw, contact_wire_tension=t_cw,
        messenger_wire=mw, messenger_tension=t_mw,
        system_height=1.8, contact_wire_height=5.5, presag=0.0,
        first_dropper=5.0, max_dropper_spacing=12.0,
        dropper_conductor="BzII-10", stitch=stitch, stagger=0.4,
        support="support-rigid", steady_arm="steady-arm-generic",
        description=f"German standard catenary {name}, {n_spans} spans of {span:g} m",
        source=RE_SRC,
        provenance={
            "contact_wire": f"{cw} at {t_cw / 1e3:g} kN [U]",
            "messenger_wire": f"{mw} at {t_mw / 1e3:g} kN [U]",
            "system_height": "1.8 m [S for Re200, U otherwise]",
            "stitch": f"{stitch.length:g} m {stitch.conductor} at {stitch.tension / 1e3:g} kN "
                      "(length [S], tension [U])",
            "first_dropper": "5 m from the support with an 18 m stitch wire [S]",
            "max_dropper_spacing": "12 m [U]", "span": f"{span:g} m [U]",
            "contact_wire_height": "5.5 m [S]", "stagger": "+/-0.4 m [S]",
        },
    )


def re200(n_spans: int = 10) -> LineDesign:
    return _re("Re200", "AC-100-Cu", 10e3, "BzII-50", 10e3,
               StitchDesign(18.0, "BzII-25", 2.8e3), 200, n_spans)


def re250(n_spans: int = 10) -> LineDesign:
    return _re("Re250", "AC-120-CuAg", 15e3, "BzII-70", 15e3,
               StitchDesign(18.0, "BzII-35", 3.5e3), 250, n_spans)


def re330(n_spans: int = 10) -> LineDesign:
    return _re("Re330", "AC-120-CuMg", 27e3, "BzII-120", 21e3,
               StitchDesign(18.0, "BzII-35", 3.5e3), 330, n_spans)


PRESETS: dict[str, Callable[..., LineDesign]] = {
    "en50318": en50318, "benchmark": benchmark, "re200": re200, "re250": re250,
    "re330": re330,
}


# Synthetic lines for the examples. The seed's survey is not available: these have its
# shape (primer section 4), not its data.
LAKA_SPANS = (63, 65, 62.5, 67, 64, 60.5, 66, 68, 70, 74.9, 62, 65, 58, 52, 45, 45, 48, 55,
              62, 66, 70, 68, 64, 62, 60, 63, 65, 55, 61, 63, 66, 63, 60, 56, 54, 50)


def laka_re200() -> LineDesign:
    """About 2.2 km of Re200 in four overlapping tension sections, shaped like the seed's
    La-Ka line: spans 45-74.9 m, 3-span overlaps, a bridge lowering the contact wire to
    5.3 m; 2D (x-z) as the seed's survey."""
    base = re200()
    return base.with_changes(
        name="La-Ka synthetic Re200 line",
        spans=tuple(float(s) for s in LAKA_SPANS),
        sections=((0, 6), (3, 24), (21, 36), (33, 36)),
        stagger=0.0,
        height_profile=((0.0, 5.5), (820.0, 5.5), (920.0, 5.3), (985.0, 5.3), (1085.0, 5.5),
                        (2300.0, 5.5)),
        description="Synthetic 2.2 km Re200 line in four overlapping tension sections with a "
                    "bridge (contact wire lowered to 5.3 m at 920-985 m), shaped like the "
                    "seed study's La-Ka line",
        source="synthetic; shape after the seed study's La-Ka line (primer section 4); "
               "design values of the Re200 preset [U]/[S]",
    )


def single_section() -> LineDesign:
    """A small single tension section: 5 spans of Re200, 2D."""
    return re200(5).with_changes(name="Single-section Re200 example", stagger=0.0,
                                 description="One tension section of Re200, 5 spans of 65 m")


EXAMPLES: dict[str, Callable[[], LineDesign]] = {"laka": laka_re200,
                                                  "single-section": single_section}


def named_design(name: str) -> LineDesign | None:
    """The example or preset design called ``name`` (``laka``, ``en50318``, ``re200``,
    ...), or ``None`` when no line has that name: the one place a name becomes a line."""
    factory = {**EXAMPLES, **PRESETS}.get(name)
    return factory() if factory is not None else None


def line_names() -> tuple[str, ...]:
    """Every name :func:`named_design` knows."""
    return (*EXAMPLES, *PRESETS)
