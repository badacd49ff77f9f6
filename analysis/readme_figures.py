"""``python -P -m spvmpi.analysis.readme_figures RUN_DIR [--out docs/figures]``: the README's
figures, redrawn from a run folder of ``jobs/demo.toml`` (after ``spvmpi run jobs/demo.toml
--report``):

* ``demo_phase_diagram.png``: :func:`spvmpi.analysis.figures.draw_phase_diagram` of the
  diagram in ``RUN/analysis/analysis.json`` (the run's largest N);
* ``demo_phases.png``: one snapshot per phase (:func:`spvmpi.analysis.render.render_phases`,
  the picture of ``spvmpi render RUN``).

Every image the README shows is one of :data:`FIGURES` (tests/unit/test_readme.py).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .figures import draw_phase_diagram, save
from .render import files_or_error, render_phases

#: file name -> what it shows
FIGURES = {"demo_phase_diagram.png": "the (p0, J) phase diagram of the demo run",
           "demo_phases.png": "one snapshot per phase of the demo run"}


def write(run_dir, out_dir="docs/figures") -> list[Path]:
    """Draw :data:`FIGURES` from ``run_dir`` into ``out_dir``; returns the files written."""
    run_dir, out_dir = Path(run_dir), Path(out_dir)
    analysis = json.loads((run_dir / "analysis" / "analysis.json").read_text())
    diagrams = analysis.get("diagrams", {})
    if not diagrams:
        raise ValueError(f"{run_dir}: the analysis holds no phase diagram")
    N = max(diagrams, key=int)
    written = save(draw_phase_diagram(diagrams[N]), out_dir / "demo_phase_diagram", ("png",))
    written += render_phases(run_dir, out_dir / "demo_phases", formats=("png",))
    return written


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spvmpi.analysis.readme_figures",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("run_dir")
    ap.add_argument("--out", default="docs/figures")
    args = ap.parse_args(argv)
    return files_or_error(lambda: write(args.run_dir, args.out), (OSError, ValueError))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
