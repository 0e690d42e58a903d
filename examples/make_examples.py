"""Regenerate the example survey files from their designs.

    python examples/make_examples.py [OUTDIR]

Writes ``laka_re200.survey.csv`` (about 2.2 km of Re200 in four overlapping tension
sections with a bridge, shaped like the seed study's La-Ka line) and
``single_section.survey.csv`` (5 spans of Re200) to OUTDIR (default: next to this
script). The design file ``laka_re200.toml`` describes the same line as
``catenary_io.presets.laka_re200``.
"""

import sys
from pathlib import Path

from catenary_io.design import generate
from catenary_io.presets import EXAMPLES
from catenary_io.survey import write_survey

HERE = Path(__file__).parent

if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE
    out.mkdir(parents=True, exist_ok=True)
    for name, file in (("laka", "laka_re200.survey.csv"),
                       ("single-section", "single_section.survey.csv")):
        path = write_survey(generate(EXAMPLES[name]()), out / file)
        print(f"wrote {path}")
