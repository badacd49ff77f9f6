"""The figures of the paper-scale report (``docs/reproduction/paper/figures``), drawn from the
reduced runs and the located lines (:mod:`analysis.paper_claims`)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .paper_claims import LIQUID_P0, SOLID_P0, best_by, select_lines

__all__ = ["write_figures"]


def write_figures(runs: dict, lines: list, main: dict | None, fig_dir: Path) -> list[str]:
    from matplotlib.figure import Figure  # no pyplot: the backend is left as it is

    fig_dir.mkdir(parents=True, exist_ok=True)
    names = []

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(fig_dir / name, dpi=110, metadata={"Software": None})
        names.append(name)

    if main is not None:
        mine = [ln for ln in lines if ln["run"] == main["run"]]
        fig = Figure(figsize=(5.5, 4.2))
        ax = fig.subplots()
        pc = sorted((ln for ln in mine if ln["kind"] == "p_c"), key=lambda ln: ln["fixed"])
        jf = sorted((ln for ln in mine if ln["kind"] == "J_flock"), key=lambda ln: ln["fixed"])
        ax.errorbar([ln["value"] for ln in pc], [ln["fixed"] for ln in pc], xerr=[ln["err"] for ln in pc],
                    fmt="o-", ms=4, capsize=2, label="solid–liquid p_c(J)")
        ax.errorbar([ln["fixed"] for ln in jf], [ln["value"] for ln in jf], yerr=[ln["err"] for ln in jf],
                    fmt="s-", ms=4, capsize=2, label="flocking J_flock(p0)")
        ax.set_xlabel("p0")
        ax.set_ylabel("J")
        ax.set_title(f"phase lines, N = {main['settings']['N']} ({main['run']})")
        ax.legend(fontsize=8)
        save(fig, "phase_lines.png")
    onset = best_by(select_lines(lines, "J_flock", SOLID_P0, dt=0.01, Dr=0.5), "N")
    if onset:
        fig = Figure(figsize=(4.8, 3.6))
        ax = fig.subplots()
        ax.errorbar(list(onset), [ln["value"] for ln in onset.values()], yerr=[ln["err"] for ln in onset.values()],
                    fmt="o", capsize=3)
        ax.axhline(0.5, ls="--", c="k", lw=1, label="D_r")
        ax.set_xscale("log")
        ax.set_xlabel("N")
        ax.set_ylabel(f"J_flock(p0 = {SOLID_P0:g})")
        ax.legend(fontsize=8)
        save(fig, "onset_vs_N.png")
    dr = {p0: best_by(select_lines(lines, "J_flock", p0, dt=0.01, N=400), "Dr") for p0 in (SOLID_P0, LIQUID_P0)}
    if any(len(v) >= 2 for v in dr.values()):
        fig = Figure(figsize=(4.8, 3.6))
        ax = fig.subplots()
        for p0, best in dr.items():
            ax.errorbar(list(best), [ln["value"] for ln in best.values()], yerr=[ln["err"] for ln in best.values()],
                        fmt="o-", capsize=3, label=f"p0 = {p0:g}")
        xs = np.linspace(0, 1.05, 2)
        ax.plot(xs, xs, "k--", lw=1, label="J = D_r")
        ax.set_xlabel("D_r")
        ax.set_ylabel("J_flock")
        ax.legend(fontsize=8)
        save(fig, "Jflock_vs_Dr.png")
    hist = [(name, r) for name, r in sorted(runs.items()) if (r.get("refine") or {}).get("history")]
    if hist:
        fig = Figure(figsize=(5.5, 4.0))
        ax = fig.subplots()
        for _name, r in hist:
            ref = r["refine"]
            x = [h["tasks"] * ref["task_cell_steps"] for h in ref["history"]]
            for i, ln in enumerate(ref["lines"]):
                err = [h["lines"][i][1] for h in ref["history"]]
                rel = [e / ln["target"] if e is not None and math.isfinite(e) else np.nan for e in err]
                ax.plot(x, rel, "-", lw=0.8, alpha=0.7)
        ax.axhline(1.0, c="k", ls="--", lw=1, label="target")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("cell-steps of the refinement so far")
        ax.set_ylabel("line error / target")
        ax.set_title("error against cost, every line of every run")
        ax.legend(fontsize=8)
        save(fig, "error_vs_cost.png")
    return names
