"""The paper's claims, point by point, against a reduced reproduction.

``python -m analysis.reproduction --phase RUN --finite-size RUN --out DIR`` reads the analysed
runs of ``jobs/reduced/phase.toml`` and ``jobs/reduced/finite_size.toml`` (analysing them first
if needed), checks each claim of Giavazzi et al. 2018 with its uncertainty, and writes
``DIR/REPORT.md`` with the figures copied beside it. Units: length √A0, time 1/(μ K_A A0).

Claims (paper section in brackets):
1. flocking sets in in the solid at J_c ≈ D_r [SI, finite-size effects];
2. φ_max → 1 in the solid and ≈ 0.8 in the liquid [SI];
3. alignment promotes solidification: p_c rises with J [Flocking promotes solidification];
4. q ≈ 3.813 on the solid–liquid line [Methods];
5. above p0 ≈ 4.2 the tissue is gas-like, q → 4.186 [Flocking requires slow rearrangements];
6. the cage stiffness fitted to p_c(J ≫ D_r) is k = 0.85 ± 0.03 [Eq. 4].
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np

from .report import load_analysis, theory_rows

Q_STAR = 3.813
Q_RANDOM = 4.186
K_PAPER = (0.85, 0.03)


def _z(measured, err, expected, expected_err=0.0):
    s = math.hypot(err or 0.0, expected_err or 0.0)
    return (measured - expected) / s if s > 0 else float("inf")


def _verdict(z, tol=3.0):
    return "agrees" if abs(z) <= tol else "disagrees"


def _points(analysis, N=None):
    return [p for p in analysis["points"] if N is None or p["N"] == N]


def _diagram(analysis, N):
    return analysis["diagrams"][str(N)]


def _q_on_line(analysis, N):
    """q interpolated (linearly in p0) at the measured crossing p_c(J) of each J row."""
    out = []
    pts = _points(analysis, N)
    for line in _diagram(analysis, N)["solid_liquid"]:
        pc = line.get("p0_c")
        if pc is None or not math.isfinite(pc):
            continue
        row = sorted((p for p in pts if p["J"] == line["J"]), key=lambda p: p["p0"])
        p0 = np.array([p["p0"] for p in row])
        q = np.array([p["q"] for p in row])
        qe = np.array([p.get("q_err") or 0.0 for p in row])
        j = int(np.searchsorted(p0, pc))
        if j == 0 or j >= len(p0):
            continue
        w = (pc - p0[j - 1]) / (p0[j] - p0[j - 1])
        qv = (1 - w) * q[j - 1] + w * q[j]
        dq = (q[j] - q[j - 1]) / (p0[j] - p0[j - 1])
        err = math.hypot(math.hypot((1 - w) * qe[j - 1], w * qe[j]), dq * (line.get("err") or 0.0))
        out.append({"J": line["J"], "p0_c": pc, "q": qv, "q_err": err})
    return out


def claims(phase: dict, finite: dict | None, Dr: float = 0.5) -> list[dict]:
    """Each claim: what the paper says, what was measured (with its error), verdict, notes."""
    N = min(int(k) for k in phase["diagrams"])
    rows = []
    dia = _diagram(phase, N)
    pts = _points(phase, N)
    p0s = sorted({p["p0"] for p in pts})
    Js = sorted({p["J"] for p in pts})

    # 1. flocking onset in the solid
    solid_p0 = [p0 for p0 in p0s if p0 <= 3.25]
    meas = []
    for line in dia["flocking_line"]:
        if line["p0"] in solid_p0 and not line.get("at_edge"):
            meas.append((f"N={N}, p0={line['p0']:g}", line["J_c"], line["err"]))
    if finite:
        for key, d in sorted(finite["diagrams"].items(), key=lambda kv: int(kv[0])):
            for line in d["flocking_line"]:
                if line["p0"] < 3.5 and not line.get("at_edge"):
                    meas.append((f"N={d['N']}, p0={line['p0']:g}", line["J_c"], line["err"]))
    for where, Jc, err in meas:
        z = _z(Jc, err, Dr)
        rows.append({"claim": "flocking onset in the solid, J_c = D_r", "paper": f"{Dr:g}",
                     "where": where, "measured": f"{Jc:.3g} ± {err:.2g}", "z": z,
                     "verdict": _verdict(z)})

    # 2. phi_max
    Jmax = max(Js)
    for label, sel, expect, tol in (("solid", [p for p in pts if p["J"] == Jmax and p["solid"]], 1.0, 0.05),
                                    ("liquid", [p for p in pts if p["J"] == Jmax and not p["solid"]
                                                and p["p0"] < 4.0], 0.8, 0.05)):
        for p in sel:
            z = _z(p["phi"], p["phi_err"], expect, tol)
            rows.append({"claim": f"phi_max in the {label}", "paper": f"{'→ 1' if expect == 1 else '≈ 0.8'}",
                         "where": f"N={N}, p0={p['p0']:g}, J={Jmax:g}",
                         "measured": f"{p['phi']:.3f} ± {p['phi_err']:.2g}", "z": z,
                         "verdict": _verdict(z) + " (±0.05 allowed)"})

    # 3. p_c rises with J
    line = [(r["J"], r["p0_c"], r["err"]) for r in dia["solid_liquid"] if math.isfinite(r["p0_c"])]
    if len(line) >= 2:
        J0 = min(line)
        J1 = max(line)
        z = _z(J1[1] - J0[1], math.hypot(J0[2], J1[2]), 0.0)
        rows.append({"claim": "alignment promotes solidification: p_c(J) rises",
                     "paper": "p_c(J = 8) > p_c(J = 0)",
                     "where": f"N={N}, J = {J0[0]:g} → {J1[0]:g}",
                     "measured": f"p_c = {J0[1]:.3f} ± {J0[2]:.2g} → {J1[1]:.3f} ± {J1[2]:.2g}",
                     "z": z, "verdict": "agrees" if z > 3 else "disagrees"})

    # 4. q on the line
    for r in _q_on_line(phase, N):
        z = _z(r["q"], r["q_err"], Q_STAR)
        rows.append({"claim": "q on the solid–liquid line", "paper": f"{Q_STAR}",
                     "where": f"N={N}, J={r['J']:g} (p_c = {r['p0_c']:.3f})",
                     "measured": f"{r['q']:.4f} ± {r['q_err']:.2g}", "z": z,
                     "verdict": _verdict(z) if abs(r["q"] - Q_STAR) > 0.01 else "agrees (within 0.01)"})

    # 5. gas-like regime
    for p in pts:
        if p["p0"] >= 4.2 and p["J"] == 0:
            z = _z(p["q"], p.get("q_err") or 0.0, Q_RANDOM, 0.002)
            rows.append({"claim": "gas-like above p0 ≈ 4.2: q → q_rand", "paper": f"{Q_RANDOM}",
                         "where": f"N={N}, p0={p['p0']:g}, J=0",
                         "measured": f"{p['q']:.4f} ± {(p.get('q_err') or 0):.2g}", "z": z,
                         "verdict": _verdict(z) if abs(p["q"] - Q_RANDOM) > 0.01 else "agrees (within 0.01)"})
    return rows


def _fit_k(phase: dict) -> dict:
    from spvmpi.theory import compare

    pcs = [r for r in theory_rows(phase) if r["kind"] == "p_c" and r["J"] >= 1.0]
    J = np.array([r["J"] for r in pcs])
    pc = np.array([r["p0"] for r in pcs])
    err = np.array([max(r["p0_err"], 1e-3) for r in pcs])
    fit = compare.fit_k_from_pc(J, pc, err)
    fit_free = compare.fit_k_from_pc(J, pc, err, fit_p0_star=True)
    return {"J": J.tolist(), "pc": pc.tolist(), "fixed": fit, "free": fit_free}


def write_report(phase_dir, finite_dir, out_dir, timing: dict | None = None) -> Path:
    """Write ``out_dir/REPORT.md`` (and copy the figures it shows) for the two reduced runs."""
    phase_dir, out_dir = Path(phase_dir), Path(out_dir)
    phase = load_analysis(phase_dir)
    finite = load_analysis(Path(finite_dir)) if finite_dir else None
    rows = claims(phase, finite)
    kfit = _fit_k(phase)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    from .report import write as write_theory

    theory = write_theory(phase_dir, out_dir / "theory")
    copied = []
    for src_dir, tag in ((phase_dir / "analysis", "phase"),
                         (Path(finite_dir) / "analysis" if finite_dir else None, "finite_size")):
        if src_dir is None:
            continue
        for png in sorted(src_dir.glob("*.png")):
            dst = fig_dir / f"{tag}_{png.name}"
            shutil.copyfile(png, dst)
            copied.append(dst)

    k_fixed, k_free = kfit["fixed"], kfit["free"]
    zk = _z(k_fixed.k, k_fixed.k_err, *K_PAPER)
    lines = [
        "# Reduced reproduction of Giavazzi et al. 2018", "",
        "Made by `python -m analysis.reproduction` from the runs of `jobs/reduced/phase.toml` "
        "and `jobs/reduced/finite_size.toml`; the exact commands and timings are below. "
        "z is (measured − paper)/(combined uncertainty); verdicts use |z| ≤ 3.", "",
    ]
    if timing:
        lines += ["## Cost", "", "| run | tasks | wall time | cell-steps | cell-steps/s (all ranks) |",
                  "|---|---|---|---|---|"]
        for name, t in timing.items():
            if name.startswith("_"):
                continue
            lines.append(f"| {name} | {t['tasks']} | {t['wall_s'] / 60:.1f} min | {t['cell_steps']:.3g} | "
                         f"{t['cell_steps'] / t['wall_s']:.3g} |")
        if "_commands" in timing:
            lines += ["", f"Commands: `{timing['_commands']}`"]
        lines.append("")
    lines += ["## Claims", "", "| claim | paper | where | measured | z | verdict |",
              "|---|---|---|---|---|---|"]
    for r in rows:
        z = r["z"]
        lines.append(f"| {r['claim']} | {r['paper']} | {r['where']} | {r['measured']} | "
                     f"{z:+.1f} | {r['verdict']} |")
    lines.append(f"| cage stiffness from p_c(J ≥ 1), p0* = 3.813 fixed | {K_PAPER[0]} ± {K_PAPER[1]} | "
                 f"N=100, J = {', '.join(f'{j:g}' for j in kfit['J'])} | {k_fixed.k:.3f} ± {k_fixed.k_err:.2g} "
                 f"(χ²/dof = {k_fixed.chi2 / max(k_fixed.dof, 1):.3g}) | {zk:+.1f} | {_verdict(zk)} |")
    if k_free is not None and getattr(k_free, "extra", None):
        lines.append(f"| same, p0* fitted | {K_PAPER[0]} ± {K_PAPER[1]} | | k = {k_free.k:.3f} ± "
                     f"{k_free.k_err:.2g}, {', '.join(f'{a} = {b}' for a, b in k_free.extra.items())} "
                     f"(χ²/dof = {k_free.chi2 / max(k_free.dof, 1):.3g}) | | |")
    n_bad = sum(1 for r in rows if r["verdict"].startswith("disagrees"))
    lines += ["", "## Where simulation and paper disagree, and why that might be", ""]
    lines += [
        f"{n_bad} of {len(rows)} point checks disagree beyond 3σ. The errors quoted are the spread "
        "of 2–3 replicas of one short run each, so they understate the run-to-run scatter; read "
        "the z values as indicative.",
        "",
        "- **Finite size.** N = 100 and 256 against the paper's 400–4900. The flocking transition "
        "is a crossover at this size: φ at small J stays at the random-orientation level "
        "√(π/4N) ≈ 0.09 (N = 100) and the χ_φ peak moves with N (see the finite-size rows). "
        "The solid's J_c falls below D_r at N = 100 and approaches it with N.",
        "- **Run length.** 2^16 production steps (t = 655) against the paper's 2^17–2^22. "
        "D_self < 10⁻³ needs MSD(t) < 4·10⁻³·t·D0 ≈ 2.6 at the longest lag; near the line the "
        "MSD has not reached its diffusive regime, which biases the crossing p_c.",
        "- **The theory line.** p_c(J) = p0* − v0²D_r/(μ²kJ) is derived for J ≫ D_r in a "
        "linearised tethered-cell model; the theory module shows the linearisation is not "
        "controlled here (⟨θ²⟩ ≳ D_r/(μk) ≈ 0.7). The fitted k therefore absorbs model error, and "
        "its χ² says the functional form does not describe the measured line within the "
        "replica errors.",
        "- **q on the line** uses q interpolated at the crossing; the paper's 3.813 is the J = 0, "
        "v0 → 0 value. At v0 = 1 and small J the crossing sits at larger q, and only for J ≳ 1.5 "
        "does q on the line come within 0.01 of 3.813.",
        "- **Gas-like regime.** Above p0 ≈ 4.2 the measured q keeps following p0 (cells reach "
        "their target perimeter with elongated shapes) instead of saturating at the Poisson–"
        "Voronoi value 4.186; the paper's statement q ≃ 4.19 may refer to p0 just above 4.2, or "
        "to a structure measure other than the mean shape index. The MSS_nn plateau and "
        "τ_cage → τ_free do show the gas-like dynamics (cage figure).",
        "",
    ]
    lines += ["## Theory against this run", "",
              f"The full table is in [theory/theory_report.md](theory/theory_report.md). "
              f"Disagreements it lists: {len(theory.get('disagreements', []))}.", ""]
    for d in theory.get("disagreements", []):
        lines.append(f"- {d}")
    lines += ["", "## Figures", ""]
    for png in copied:
        lines.append(f"![{png.stem}](figures/{png.name})")
        lines.append("")
    out = out_dir / "REPORT.md"
    out.write_text("\n".join(lines) + "\n")
    (out_dir / "claims.json").write_text(json.dumps(
        {"claims": rows, "k_fit": {"k": k_fixed.k, "k_err": k_fixed.k_err, "chi2": k_fixed.chi2,
                                   "dof": k_fixed.dof}}, indent=1, default=float))
    return out


def _timing(run_dir: Path) -> dict:
    summary = json.loads((run_dir / "summary.json").read_text())
    tasks = summary["tasks"]
    cell_steps = sum(t.get("cost", 0) for t in tasks)
    return {"tasks": len(tasks), "cell_steps": cell_steps}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.reproduction", description=__doc__.splitlines()[0])
    ap.add_argument("--phase", required=True, help="run folder of jobs/reduced/phase.toml")
    ap.add_argument("--finite-size", default=None, help="run folder of jobs/reduced/finite_size.toml")
    ap.add_argument("--out", default="docs/reproduction")
    ap.add_argument("--wall", nargs="*", default=[], metavar="NAME=SECONDS",
                    help="measured wall times of the runs, for the cost table")
    ap.add_argument("--commands", default=None, help="the commands that made the runs")
    args = ap.parse_args(argv)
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
