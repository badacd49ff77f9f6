"""``spvmpi report RUN_DIR``: theory against simulation for one analysed run.

Reads ``RUN_DIR/analysis/analysis.json`` (running :func:`analysis.pipeline.analyze_run` first
when it is missing), turns the measured state points and transition lines into the rows that
:func:`analysis.comparison.write_report` takes, and writes ``RUN_DIR/report/theory_report.md`` with
its figures. Units: length √A0, time 1/(μ K_A A0).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from spvmpi._argtypes import print_error


def _finite(x) -> bool:
    return x is not None and isinstance(x, (int, float)) and math.isfinite(x)


def load_analysis(run_dir: Path, analysis_dir: Path | None = None) -> dict:
    """The run's analysis.json, computed now if it does not exist yet."""
    path = (analysis_dir or run_dir / "analysis") / "analysis.json"
    if not path.exists():
        from .pipeline import analyze_run

        analyze_run(run_dir, analysis_dir)
    return json.loads(path.read_text())


_STATE_KEYS = {"phi": "phi", "phi_err": "phi_err", "chi": "chi", "d_self": "d_self",
               "d_self_err": "d_self_err", "q": "q", "q_err": "q_err", "msd_plateau": "msd_plateau",
               "msd_plateau_err": "msd_plateau_err", "v2": "mean_square_speed",
               "v2_err": "mean_square_speed_err"}


def _state_row(pt: dict) -> dict:
    row = {"kind": "state", "p0": pt["p0"], "J": pt["J"], "N": pt["N"], "Dr": pt.get("Dr", 0.5),
           "solid": pt.get("solid"), "flocking": pt.get("flocking"), "phase": pt.get("phase")}
    for key, src in _STATE_KEYS.items():
        value = pt.get(src)
        if _finite(value):
            row[key] = value
    return row


def _line_rows(N, diagram, tau_cage) -> list[dict]:
    rows = []
    for line in diagram.get("solid_liquid", []):
        if _finite(line.get("p0_c")) and _finite(line.get("err")):
            rows.append({"kind": "p_c", "N": N, "J": line["J"], "p0": line["p0_c"], "p0_err": line["err"]})
    for line in diagram.get("solid_liquid_J", []):
        if _finite(line.get("J_c")) and _finite(line.get("err")) and line["err"] > 0:
            rows.append({"kind": "J_c", "N": N, "p0": line["p0"], "J": line["J_c"], "J_err": line["err"]})
    for line in diagram.get("flocking_line", []):
        if _finite(line.get("J_c")) and not line.get("at_edge") and _finite(line.get("err")):
            row = {"kind": "J_flock", "N": N, "p0": line["p0"], "J": line["J_c"], "J_err": line["err"]}
            if (N, line["p0"]) in tau_cage:
                row["tau_cage"], row["tau_cage_err"] = tau_cage[(N, line["p0"])]
            rows.append(row)
    return rows


def theory_rows(analysis: dict) -> list[dict]:
    """Rows for :func:`analysis.comparison.write_report` from an analysis.json: every (N, p0, J)
    point with its classification (kind state), the D_self = 10⁻³ crossings p_c(J) in p0 and
    J_c(p0) in J, and the peaks of χ_φ in J (J_flock) with the J = 0 cage lifetime τ_cage at
    that p0 when it was measured."""
    rows = [_state_row(pt) for pt in analysis.get("points", [])]
    tau_cage = {(pt["N"], pt["p0"]): (pt["tau_cage"], pt.get("tau_cage_err") or 0.0)
                for pt in analysis.get("points", []) if pt["J"] == 0 and _finite(pt.get("tau_cage"))}
    for key, diagram in analysis.get("diagrams", {}).items():
        rows += _line_rows(diagram.get("N", int(key)), diagram, tau_cage)
    return rows


def write(run_dir, out_dir=None, analysis_dir=None) -> dict:
    """Write the theory-vs-simulation report of ``run_dir``; returns analysis.comparison's result."""
    from .comparison import write_report

    run_dir = Path(run_dir)
    if not (run_dir / "tasks").is_dir():
        raise FileNotFoundError(f"{run_dir} is not a run folder (no tasks/ inside)")
    analysis = load_analysis(run_dir, Path(analysis_dir) if analysis_dir else None)
    out = Path(out_dir) if out_dir else run_dir / "report"
    return write_report(theory_rows(analysis), out)


def main(argv=None, write_fn=None) -> int:
    """``spvmpi report``; ``write_fn`` (default :func:`write`) writes the report (the command
    line passes :func:`spvmpi.analysis.render.write_report`, which adds the tissue's pictures)."""
    ap = argparse.ArgumentParser(prog="spvmpi report", description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", help="run folder (with tasks/*.h5)")
    ap.add_argument("--out", default=None, help="output folder (default RUN_DIR/report)")
    args = ap.parse_args(argv)
    try:
        res = (write_fn or write)(args.run_dir, args.out)
    except FileNotFoundError as e:
        print_error(str(e))
        return 2
    print(f"report -> {res['paths']['markdown']}")
    for line in res.get("disagreements", []):
        print(f"  disagreement: {line}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
