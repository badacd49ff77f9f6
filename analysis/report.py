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


def _finite(x) -> bool:
    return x is not None and isinstance(x, (int, float)) and math.isfinite(x)


def load_analysis(run_dir: Path, analysis_dir: Path | None = None) -> dict:
    """The run's analysis.json, computed now if it does not exist yet."""
    path = (analysis_dir or run_dir / "analysis") / "spvmpi.analysis.json"
    if not path.exists():
        from .pipeline import analyze_run

        analyze_run(run_dir, analysis_dir)
    return json.loads(path.read_text())


def theory_rows(analysis: dict) -> list[dict]:
    """Rows for :func:`analysis.comparison.write_report` (kinds state, p_c, J_flock) from an
    analysis.json: every (N, p0, J) point, the D_self = 10⁻³ crossings p_c(J) and the peaks
    of χ_φ in J, with the J = 0 cage lifetime τ_cage at that p0 when it was measured."""
    rows: list[dict] = []
    tau_cage: dict[tuple, tuple] = {}
    for pt in analysis.get("points", []):
        row = {"kind": "state", "p0": pt["p0"], "J": pt["J"], "N": pt["N"]}
        for key, src in (("phi", "phi"), ("phi_err", "phi_err"), ("chi", "chi"),
                         ("d_self", "d_self"), ("d_self_err", "d_self_err"), ("q", "q"),
                         ("q_err", "q_err")):
            value = pt.get(src)
            row[key] = value if _finite(value) else float("nan")
        rows.append(row)
        if pt["J"] == 0 and _finite(pt.get("tau_cage")):
            tau_cage[(pt["N"], pt["p0"])] = (pt["tau_cage"], pt.get("tau_cage_err") or 0.0)
    for key, diagram in analysis.get("diagrams", {}).items():
        N = diagram.get("N", int(key))
        for line in diagram.get("solid_liquid", []):
            if _finite(line.get("p0_c")):
                rows.append({"kind": "p_c", "N": N, "J": line["J"], "p0": line["p0_c"],
                             "p0_err": line.get("err") if _finite(line.get("err")) else 0.0})
        for line in diagram.get("flocking_line", []):
            if _finite(line.get("J_c")) and not line.get("at_edge"):
                row = {"kind": "J_flock", "N": N, "p0": line["p0"], "J": line["J_c"],
                       "J_err": line.get("err") if _finite(line.get("err")) else 0.0}
                if (N, line["p0"]) in tau_cage:
                    row["tau_cage"], row["tau_cage_err"] = tau_cage[(N, line["p0"])]
                rows.append(row)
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="spvmpi report", description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", help="run folder (with tasks/*.h5)")
    ap.add_argument("--out", default=None, help="output folder (default RUN_DIR/report)")
    args = ap.parse_args(argv)
    try:
        res = write(args.run_dir, args.out)
    except FileNotFoundError as e:
        print(f"spvmpi report: error: {e}", file=sys.stderr)
        return 2
    print(f"report -> {res['paths']['markdown']}")
    for line in res.get("disagreements", []):
        print(f"  disagreement: {line}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
