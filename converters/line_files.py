"""A line's files: the survey file of a design (``catenary design``) and the Nastran
decks of a line (``catenary deck``)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from catenary_io.bdf import DeckSettings


def design_survey(source: str, output: str | Path, *, spans: str | None = None,
                  n_sections: int | None = None, overlap_spans: int = 3,
                  stagger: float | None = None, element_length: float | None = None,
                  name: str | None = None) -> str:
    """Write the survey file of the line designed by ``source`` (a preset or a design
    file) with the changes asked (``spans`` as :func:`catenary_io.design.parse_spans`
    reads them, ``n_sections`` tension sections sharing ``overlap_spans`` spans, the
    contact-wire ``stagger`` [m], the mesh's ``element_length`` [m], the line's ``name``).
    The line is meshed first, so a file that would not load is not written. Returns what
    was written, in one line."""
    from catenary_io.design import generate, layout_sections, parse_spans
    from catenary_io.design_file import read_design
    from catenary_io.mesh import build_model
    from catenary_io.presets import named_design
    from catenary_io.survey import write_survey

    line = None if Path(source).exists() else named_design(source)
    line = line if line is not None else read_design(source)
    changes = {"spans": parse_spans(spans) if spans else None, "stagger": stagger,
               "element_length": element_length, "name": name or None}
    line = line.with_changes(**{k: v for k, v in changes.items() if v is not None})
    if n_sections:
        line = line.with_changes(sections=layout_sections(len(line.spans), n_sections,
                                                          overlap_spans))
    survey = generate(line)
    model = build_model(survey)  # the written file must load: check before writing
    write_survey(survey, output)
    return (f"wrote {output}: {len(line.spans)} spans, {len(model.sections)} section(s), "
            f"{len(survey.points)} points, {len(survey.droppers)} droppers")


def write_decks(source: str, folder: str | Path, variants, settings: DeckSettings, *,
                form_find: bool = False) -> list[Path]:
    """Write the Nastran deck ``<variant>.bdf`` of each of ``variants`` (``all``: every
    one) of the line ``source`` (survey, design, deck or preset) into ``folder``;
    ``form_find``: the decks carry the form-found dropper lengths and support preloads.
    Returns the files."""
    from catenary_io.bdf import VARIANTS, write_deck
    from catenary_io.formats import read_model

    model = read_model(source)
    if form_find:
        from solvers.formfinding import form_find as find

        model = find(model).model
    chosen = VARIANTS if "all" in variants else variants
    return [write_deck(model, Path(folder) / f"{v}.bdf", v, settings, source=source)
            for v in chosen]
