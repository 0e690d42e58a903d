"""``catenary info``: what a file (or a preset name) holds, as data and as text.

A results file (``.op2``, ``.op4``, ``.h5``: :mod:`converters.results_info`) or a model
(survey, design, deck or preset: :func:`catenary_io.summary.summarize`)."""

from __future__ import annotations

from pathlib import Path

RESULT_SUFFIXES = (".op2", ".op4", ".h5", ".hdf5")


def is_results(file: str | Path) -> bool:
    """Whether ``file`` is read as results rather than as a model (by its suffix)."""
    return Path(file).suffix.lower() in RESULT_SUFFIXES


def describe(file: str | Path) -> dict:
    """The summary of ``file``: its results (tables, subcases, modes, matrices, a body's
    or an interaction run's contents) or its model (mesh, wires, sections, mass)."""
    if is_results(file):
        from converters.results_info import results_info

        return results_info(file)
    from catenary_io.formats import read_model
    from catenary_io.summary import summarize

    return summarize(read_model(file))


def describe_text(file: str | Path, data: dict) -> str:
    """:func:`describe`'s summary of ``file`` as text."""
    if is_results(file):
        from converters.results_info import format_results_info

        return format_results_info(data)
    from catenary_io.summary import format_summary

    return format_summary(data)
