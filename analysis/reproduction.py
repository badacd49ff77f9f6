"""The paper's claims, point by point, against a reduced reproduction.

``python -m spvmpi.analysis.reproduction --phase RUN --finite-size RUN --out DIR`` reads the
analysed runs of ``jobs/reduced/phase.toml`` and ``jobs/reduced/finite_size.toml`` (analysing
them first if needed) and writes their reduced data to ``DIR/reduced/`` (plain JSON: per point
values, errors, n_eff, replica counts and labels; per line crossings with both error parts; the
run cost), copies the figures, and renders the reports from the reduced data alone.
``python -m spvmpi.analysis.reproduction --render DIR`` re-renders ``DIR/REPORT.md``,
``DIR/claims.json`` and ``DIR/theory/theory_report.md`` from ``DIR/reduced/`` (what the
regeneration test does), so a committed report can always be checked against its data.
Units: length √A0, time 1/(μ K_A A0).

Claims (paper section in brackets):
1. flocking sets in in the solid at J_c ≈ D_r [SI, finite-size effects];
2. φ_max → 1 in the solid and ≈ 0.8 in the liquid [SI];
3. alignment promotes solidification: p_c rises with J [Flocking promotes solidification];
4. q ≈ 3.813 on the solid–liquid line [Methods];
5. above p0 ≈ 4.2 the tissue is gas-like, q → 4.186 [Flocking requires slow rearrangements];
6. the cage stiffness fitted to the melting lines is k = 0.85 ± 0.03 [Eq. 4]; the k quoted is
   the one of :func:`analysis.comparison.fit_k`, the same number the theory report shows.
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np

from spvmpi._format import document_json
from spvmpi.theory import compare

from .phases import Q_STAR
from .report import load_analysis, theory_rows
from .vicsek import phi_random

Q_RANDOM = 4.186
K_PAPER = (0.85, 0.03)


def z_score(measured, err, expected, expected_err=0.0):
    s = math.hypot(err or 0.0, expected_err or 0.0)
    return (measured - expected) / s if s > 0 else float("inf")


def verdict_of(z, tol=3.0):
    return "agrees" if abs(z) <= tol else "disagrees"


def _points(analysis, N=None):
    return [p for p in analysis["points"] if N is None or p["N"] == N]


def _diagram(analysis, N):
    return analysis["diagrams"][str(N)]


def _solid_at_J0(analysis, N) -> set:
    """The p0 whose J = 0 point the one classification (analysis.phases.classify_point) calls solid."""
    return {p["p0"] for p in _points(analysis, N) if p["J"] == 0 and p.get("solid")}


def value_at_crossing(xs, ys, errs, xc, xc_err):
    """``ys`` interpolated linearly at the crossing ``xc`` between its neighbours in ``xs``
    (ascending), with the points' errors and the slope times ``xc_err`` in quadrature:
    (value, error), or None when ``xc`` is outside (xs[0], xs[-1]]."""
    xs = np.asarray(xs, dtype=np.float64)
    j = int(np.searchsorted(xs, xc))
    if j == 0 or j >= len(xs):
        return None
    w = (xc - xs[j - 1]) / (xs[j] - xs[j - 1])
    value = (1 - w) * ys[j - 1] + w * ys[j]
    slope = (ys[j] - ys[j - 1]) / (xs[j] - xs[j - 1])
    return value, math.hypot(math.hypot((1 - w) * errs[j - 1], w * errs[j]), slope * xc_err)


def _q_on_line(analysis, N):
    """q interpolated (linearly in p0) at the measured crossing p_c(J) of each J row."""
    out = []
    pts = _points(analysis, N)
    for line in _diagram(analysis, N)["solid_liquid"]:
        pc = line.get("p0_c")
        if pc is None or not math.isfinite(pc):
            continue
        row = sorted((p for p in pts if p["J"] == line["J"]), key=lambda p: p["p0"])
        got = value_at_crossing([p["p0"] for p in row], [p["q"] for p in row],
                                [p.get("q_err") or 0.0 for p in row], pc, line.get("err") or 0.0)
        if got is not None:
            out.append({"J": line["J"], "p0_c": pc, "q": got[0], "q_err": got[1]})
    return out


def claims(phase: dict, finite: dict | None, Dr: float = 0.5) -> list[dict]:
    """Each claim: what the paper says, what was measured (with its error), verdict, notes."""
    N = min(int(k) for k in phase["diagrams"])
    rows = []
    dia = _diagram(phase, N)
    pts = _points(phase, N)
    Js = sorted({p["J"] for p in pts})

    # 1. flocking onset in the solid
    meas = []
    for src in [phase] + ([finite] if finite else []):
        for _key, d in sorted(src["diagrams"].items(), key=lambda kv: int(kv[0])):
            solid_p0 = _solid_at_J0(src, d["N"])
            for line in d["flocking_line"]:
                if line["p0"] in solid_p0 and not line.get("at_edge"):
                    meas.append((f"N={d['N']}, p0={line['p0']:g}", line["J_c"], line["err"]))
    for where, Jc, err in meas:
        z = z_score(Jc, err, Dr)
        rows.append({"claim": "flocking onset in the solid, J_c = D_r", "paper": f"{Dr:g}",
                     "where": where, "measured": f"{Jc:.3g} ± {err:.2g}", "z": z,
                     "verdict": verdict_of(z)})

    # 2. phi_max
    Jmax = max(Js)
    for label, sel, expect, tol in (("solid", [p for p in pts if p["J"] == Jmax and p["solid"]], 1.0, 0.05),
                                    ("liquid", [p for p in pts if p["J"] == Jmax and not p["solid"]
                                                and p["p0"] < 4.0], 0.8, 0.05)):
        for p in sel:
            z = z_score(p["phi"], p["phi_err"], expect, tol)
            rows.append({"claim": f"phi_max in the {label}", "paper": f"{'→ 1' if expect == 1 else '≈ 0.8'}",
                         "where": f"N={N}, p0={p['p0']:g}, J={Jmax:g}",
                         "measured": f"{p['phi']:.3f} ± {p['phi_err']:.2g}", "z": z,
                         "verdict": verdict_of(z) + " (±0.05 allowed)"})

    # 3. p_c rises with J
    line = [(r["J"], r["p0_c"], r["err"]) for r in dia["solid_liquid"] if math.isfinite(r["p0_c"])]
    if len(line) >= 2:
        J0 = min(line)
        J1 = max(line)
        z = z_score(J1[1] - J0[1], math.hypot(J0[2], J1[2]), 0.0)
        rows.append({"claim": "alignment promotes solidification: p_c(J) rises",
                     "paper": "p_c(J = 8) > p_c(J = 0)",
                     "where": f"N={N}, J = {J0[0]:g} → {J1[0]:g}",
                     "measured": f"p_c = {J0[1]:.3f} ± {J0[2]:.2g} → {J1[1]:.3f} ± {J1[2]:.2g}",
                     "z": z, "verdict": "agrees" if z > 3 else "disagrees"})

    # 4. q on the line
    for r in _q_on_line(phase, N):
        z = z_score(r["q"], r["q_err"], Q_STAR)
        rows.append({"claim": "q on the solid–liquid line", "paper": f"{Q_STAR}",
                     "where": f"N={N}, J={r['J']:g} (p_c = {r['p0_c']:.3f})",
                     "measured": f"{r['q']:.4f} ± {r['q_err']:.2g}", "z": z,
                     "verdict": verdict_of(z) if abs(r["q"] - Q_STAR) > 0.01 else "agrees (within 0.01)"})

    # 5. gas-like regime
    for p in pts:
        if p["p0"] >= 4.2 and p["J"] == 0:
            z = z_score(p["q"], p.get("q_err") or 0.0, Q_RANDOM, 0.002)
            rows.append({"claim": "gas-like above p0 ≈ 4.2: q → q_rand", "paper": f"{Q_RANDOM}",
                         "where": f"N={N}, p0={p['p0']:g}, J=0",
                         "measured": f"{p['q']:.4f} ± {(p.get('q_err') or 0):.2g}", "z": z,
                         "verdict": verdict_of(z) if abs(p["q"] - Q_RANDOM) > 0.01 else "agrees (within 0.01)"})
    return rows


_POINT_DROP = ("task_ids", "curves", "has_maps", "replica_errors")
_DIAGRAM_KEEP = ("N", "p0", "J", "label", "solid_liquid", "solid_liquid_J", "flocking_line",
                 "disagreements", "phi_factor")


def reduce_analysis(analysis: dict) -> dict:
    """The reduced data of one analysed run: per point values, errors, n_eff, replica values and
    counts and labels; per diagram the transition lines with their errors (plain JSON)."""
    pts = [{k: v for k, v in p.items() if k not in _POINT_DROP} for p in analysis["points"]]
    dia = {key: {k: d[k] for k in _DIAGRAM_KEEP if k in d} for key, d in analysis["diagrams"].items()}
    return {"points": pts, "diagrams": dia}


def k_claim(theory: dict) -> dict | None:
    """Claim 6 from THE k (analysis.comparison.fit_k, as the theory report quotes it)."""
    fits = theory["fits"]
    if "k" not in fits:
        return None
    k, k_err = fits["k"]
    z = z_score(k, k_err, *K_PAPER)
    parts = [f"{n.replace('k_from_', 'from ')}: χ²/dof = {f.chi2_dof:.3g}"
             + (f", error × {f.scale:.2g}" if f.scaled else "")
             for n, f in fits.items() if n.startswith("k_from")]
    return {"claim": "cage stiffness k fitted to the melting lines (p0* = "
                     f"{compare.P0_STAR} fixed)", "paper": f"{K_PAPER[0]} ± {K_PAPER[1]}",
            "where": "; ".join(parts), "measured": f"{k:.3f} ± {k_err:.2g}", "z": z,
            "verdict": verdict_of(z)}


def _cost_lines(timing: dict | None) -> list:
    if not timing:
        return []
    lines = ["## Cost", "", "| run | tasks | wall time | cell-steps | cell-steps/s (all ranks) |",
             "|---|---|---|---|---|"]
    for name, t in timing.items():
        if not name.startswith("_"):
            lines.append(f"| {name} | {t['tasks']} | {t['wall_s'] / 60:.1f} min | {t['cell_steps']:.3g} | "
                         f"{t['cell_steps'] / t['wall_s']:.3g} |")
    if "_commands" in timing:
        lines += ["", f"Commands: `{timing['_commands']}`"]
    return lines + [""]


def _caveats(phase: dict, finite: dict | None, rows: list, theory: dict) -> list:
    """Why a verdict may fail, worded from this run's numbers (nothing typed by hand)."""
    Ns = sorted({p["N"] for a in (phase, finite) if a for p in a["points"]})
    reps = sorted({p["n_replicas"] for p in phase["points"]})
    n_bad = sum(1 for r in rows if r["verdict"].startswith("disagrees"))
    lines = [f"{n_bad} of {len(rows)} checks disagree beyond 3σ. Errors: each replica's own "
             "time-series error (integrated autocorrelation time), combined by analysis.stats.combine_replicas "
             f"({', '.join(map(str, reps))} replicas per point here); transition lines add the "
             "interpolation error between grid points.", "",
             f"- **Finite size.** N = {', '.join(map(str, Ns))} against the paper's 400–4900; "
             "φ of a random state is √(π/4N) = "
             + ", ".join(f"{float(phi_random(n)):.3f} (N = {n})" for n in Ns) + "."]
    if "k" in theory["fits"]:
        k = theory["fits"]["k"][0]
        lines.append(f"- **The theory line.** p_c(J) = p0* − v0²D_r/(μ²kJ) is derived for J ≫ D_r in "
                     f"a linearised tethered-cell model; at the fitted k, ⟨θ²⟩ ≥ D_r/(μk) = "
                     f"{compare.PAPER['Dr'] / (compare.PAPER['mu'] * k):.2f}, so the linearisation is not controlled and k absorbs model error.")
    lines.append("- **q on the line** is q interpolated at the measured crossing; the paper's 3.813 "
                 "is the J = 0 value at v0 → 0.")
    return lines + [""]


def render(out_dir) -> Path:
    """REPORT.md, claims.json and theory/theory_report.md of ``out_dir`` from ``out_dir/reduced``."""
    out_dir = Path(out_dir)
    red = out_dir / "reduced"
    phase = json.loads((red / "phase.json").read_text())
    fpath = red / "finite_size.json"
    finite = json.loads(fpath.read_text()) if fpath.exists() else None
    tpath = red / "timing.json"
    timing = json.loads(tpath.read_text()) if tpath.exists() else None
    from .comparison import write_report as write_theory

    theory = write_theory(theory_rows(phase), out_dir / "theory")
    rows = claims(phase, finite)
    k_row = k_claim(theory)
    if k_row:
        rows.append(k_row)
    lines = ["# Reduced reproduction of Giavazzi et al. 2018", "",
             "Rendered by `python -m spvmpi.analysis.reproduction --render docs/reproduction` from the "
             "reduced data in `reduced/` (made from the runs of `jobs/reduced/phase.toml` and "
             "`jobs/reduced/finite_size.toml`). z is (measured − paper)/(combined uncertainty); "
             "verdicts use |z| ≤ 3.", "",
             "The paper at its own scale (N = 400 lines located adaptively, N = 100–900, D_r = "
             "0.25–1, the time step) is in [paper/REPORT.md](paper/REPORT.md).", ""]
    lines += _cost_lines(timing)
    lines += ["## Claims", "", "| claim | paper | where | measured | z | verdict |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['claim']} | {r['paper']} | {r['where']} | {r['measured']} | {r['z']:+.1f} | "
              f"{r['verdict']} |" for r in rows]
    lines += ["", "## Where simulation and paper disagree, and why that might be", ""]
    lines += _caveats(phase, finite, rows, theory)
    lines += ["## Theory against this run", "",
              "The full table is in [theory/theory_report.md](theory/theory_report.md). "
              f"Disagreements it lists: {len(theory['disagreements'])}.", ""]
    lines += [f"- {d}" for d in theory["disagreements"]]
    lines += ["", "## Figures", ""]
    for png in sorted((out_dir / "figures").glob("*.png")):
        lines += [f"![{png.stem}](figures/{png.name})", ""]
    out = out_dir / "REPORT.md"
    out.write_text("\n".join(lines) + "\n")
    doc = {"claims": rows}
    if "k" in theory["fits"]:  # THE k, for the documents that quote it (docs/THEORY.md)
        k, k_err = theory["fits"]["k"]
        doc["k_fit"] = {"k": k, "k_err": k_err, "p0_star": compare.P0_STAR,
                        "fits": {n: {"k": f.k, "k_err_scaled": f.k_err_scaled, "chi2_dof": f.chi2_dof}
                                 for n, f in theory["fits"].items() if n.startswith("k_from")}}
    (out_dir / "claims.json").write_text(document_json(doc))
    return out


def write_report(phase_dir, finite_dir, out_dir, timing: dict | None = None) -> Path:
    """Reduce the two analysed runs into ``out_dir/reduced``, copy their figures, then
    :func:`render`."""
    phase_dir, out_dir = Path(phase_dir), Path(out_dir)
    red = out_dir / "reduced"
    red.mkdir(parents=True, exist_ok=True)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    for name, d in (("phase", phase_dir), ("finite_size", finite_dir)):
        if d is None:
            continue
        data = reduce_analysis(load_analysis(Path(d)))
        (red / f"{name}.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
        for png in sorted((Path(d) / "analysis").glob("*.png")):
            shutil.copyfile(png, fig_dir / f"{name}_{png.name}")
    if timing:
        (red / "timing.json").write_text(json.dumps(timing, indent=1, sort_keys=True) + "\n")
    return render(out_dir)


def _timing(run_dir: Path) -> dict:
    summary = json.loads((run_dir / "summary.json").read_text())
    tasks = summary["tasks"]
    cell_steps = sum(t.get("cost", 0) for t in tasks)
    return {"tasks": len(tasks), "cell_steps": cell_steps}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spvmpi.analysis.reproduction",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--phase", default=None, help="run folder of jobs/reduced/phase.toml")
    ap.add_argument("--finite-size", default=None, help="run folder of jobs/reduced/finite_size.toml")
    ap.add_argument("--render", default=None, metavar="DIR",
                    help="only re-render DIR's reports from DIR/reduced")
    ap.add_argument("--out", default="docs/reproduction")
    ap.add_argument("--wall", nargs="*", default=[], metavar="NAME=SECONDS",
                    help="measured wall times of the runs, for the cost table")
    ap.add_argument("--commands", default=None, help="the commands that made the runs")
    args = ap.parse_args(argv)
    if args.render:
        print(f"reproduction report -> {render(args.render)}")
        return 0
    if not args.phase:
        ap.error("--phase RUN (or --render DIR) is required")
    timing = {}
    walls = dict(w.split("=", 1) for w in args.wall)
    for name, d in (("phase", args.phase), ("finite_size", args.finite_size)):
        if d and name in walls:
            t = _timing(Path(d))
            t["wall_s"] = float(walls[name])
            timing[name] = t
    if args.commands:
        timing["_commands"] = args.commands
    out = write_report(args.phase, args.finite_size, args.out, timing or None)
    print(f"reproduction report -> {out}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
