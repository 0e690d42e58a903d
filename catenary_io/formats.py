"""Format registry: file extension -> reader, so every command takes any model file.

Like meshio: each format is a small module; this maps names to them.
"""

from __future__ import annotations

from pathlib import Path

from catenary_io.errors import InputError, Problem
from catenary_io.model import Model


def _read_survey(path: Path) -> Model:
    from catenary_io.mesh import build_model
    from catenary_io.survey import read_survey

    return build_model(read_survey(path))


def _read_design(path: Path) -> Model:
    from catenary_io.design import generate
    from catenary_io.design_file import read_design
    from catenary_io.mesh import build_model

    return build_model(generate(read_design(path)))


def _read_deck(path: Path) -> Model:
    from catenary_io.bdf_read import read_deck

    return read_deck(path).model


READERS = {".csv": _read_survey, ".survey": _read_survey, ".toml": _read_design,
           ".bdf": _read_deck, ".dat": _read_deck, ".nas": _read_deck, ".blk": _read_deck}


def read_model(path: str | Path) -> Model:
    """Read a model from a survey (``.csv``), design (``.toml``) or Nastran deck (``.bdf``,
    ``.dat``, ``.nas``) file, or a line's name.

    A name without a file behind it that names an example or preset (``laka``,
    ``en50318``, ``re200``, ...) gives that line's model.
    """
    from catenary_io.presets import line_names, named_design

    path = Path(path)
    design = None if path.exists() else named_design(str(path))
    if design is not None:
        from catenary_io.design import generate
        from catenary_io.mesh import build_model

        return build_model(generate(design))
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise InputError(Problem(f"unknown file type '{path.suffix}' (known: "
                                 f"{', '.join(READERS)}, or a line's name: "
                                 f"{', '.join(line_names())})", str(path)))
    if not path.exists():
        raise InputError(Problem("file not found", str(path)))
    return reader(path)
