"""The figures of the paper-scale report (``docs/reproduction/paper/figures``), drawn from the
reduced runs and the located lines (:mod:`analysis.paper_claims`)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .paper_claims import LIQUID_P0, SOLID_P0, best_by, select_lines

__all__ = ["write_figures"]


def write_figures(runs: dict, lines: list, main: dict | None, fig_dir: Path) -> list[str]:
    """Write the report's figures into ``fig_dir``; returns their file names. Plain Figures
    (no pyplot, no backend switch), every line labelled, legends outside the data."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from .figures import legend_outside, title_of

    fig_dir.mkdir(parents=True, exist_ok=True)
    names = []
    J_unit = r"[$\mu K_A A_0$]"

    def new(size):
        fig = Figure(figsize=size, layout="constrained")
        return fig, fig.subplots()

    def save(fig, name):
        fig.savefig(fig_dir / name, dpi=110, metadata={"Software": None})
        names.append(name)

    if main is not None:
        mine = [ln for ln in lines if ln["run"] == main["run"]]
        fig, ax = new((7.0, 4.2))
        pc = sorted((ln for ln in mine if ln["kind"] == "p_c"), key=lambda ln: ln["fixed"])
        jf = sorted((ln for ln in mine if ln["kind"] == "J_flock"), key=lambda ln: ln["fixed"])
        ax.errorbar([ln["value"] for ln in pc], [ln["fixed"] for ln in pc], xerr=[ln["err"] for ln in pc],
                    fmt="o-", ms=4, capsize=2, color="red", label=r"solid–liquid $p_c(J)$")
        ax.errorbar([ln["fixed"] for ln in jf], [ln["value"] for ln in jf], yerr=[ln["err"] for ln in jf],
                    fmt="s-", ms=4, capsize=2, color="green", label=r"flocking $J_{flock}(p_0)$")
        ax.set_xlabel("$p_0$")
        ax.set_ylabel("$J$ " + J_unit)
        st = main["settings"]
        ax.set_title(title_of("phase lines", N=st["N"], D_r=st.get("Dr"), dt=st.get("dt"))
                     + f" ({main['run']})")
        legend_outside(ax, fontsize=8)
        save(fig, "phase_lines.png")
    onset = best_by(select_lines(lines, "J_flock", SOLID_P0, dt=0.01, Dr=0.5), "N")
    if onset:
        fig, ax = new((6.0, 3.6))
        ax.errorbar(list(onset), [ln["value"] for ln in onset.values()], yerr=[ln["err"] for ln in onset.values()],
                    fmt="o", capsize=3, label="measured")
        ax.axhline(0.5, ls="--", c="k", lw=1, label=r"$D_r$ (the solid's prediction)")
        ax.set_xscale("log")
        ax.set_xlabel("$N$")
        ax.set_ylabel(f"$J_{{flock}}$($p_0$ = {SOLID_P0:g}) " + J_unit)
        ax.set_title(title_of("flocking onset against N", p0=SOLID_P0, D_r=0.5, dt=0.01))
        legend_outside(ax, fontsize=8)
        save(fig, "onset_vs_N.png")
    dr = {p0: best_by(select_lines(lines, "J_flock", p0, dt=0.01, N=400), "Dr") for p0 in (SOLID_P0, LIQUID_P0)}
    if any(len(v) >= 2 for v in dr.values()):
        fig, ax = new((6.0, 3.6))
        for p0, best in dr.items():
            ax.errorbar(list(best), [ln["value"] for ln in best.values()], yerr=[ln["err"] for ln in best.values()],
                        fmt="o-", capsize=3, label=f"$p_0$ = {p0:g}")
        xs = np.linspace(0, 1.05, 2)
        ax.plot(xs, xs, "k--", lw=1, label="$J = D_r$")
        ax.set_xlabel(r"$D_r$ [$\mu K_A A_0$]")
        ax.set_ylabel(r"$J_{flock}$ " + J_unit)
        ax.set_title(title_of("flocking onset against D_r", N=400, dt=0.01))
        legend_outside(ax, fontsize=8)
        save(fig, "Jflock_vs_Dr.png")
    hist = [(name, r) for name, r in sorted(runs.items()) if (r.get("refine") or {}).get("history")]
    if hist:
        import matplotlib

        fig, ax = new((8.0, 4.4))
        colours = matplotlib.colormaps["tab10"]
        styles = {"p_c": "-", "J_flock": "--"}
        kinds = set()
        for k, (_name, r) in enumerate(hist):
            ref = r["refine"]
            x = [h["tasks"] * ref["task_cell_steps"] for h in ref["history"]]
            for i, ln in enumerate(ref["lines"]):
                err = [h["lines"][i][1] for h in ref["history"]]
                rel = [e / ln["target"] if e is not None and math.isfinite(e) else np.nan for e in err]
                kind = ln.get("kind", "p_c")
                kinds.add(kind)
                ax.plot(x, rel, styles.get(kind, ":"), color=colours(k % 10), lw=0.8, alpha=0.7)
        handles = [Line2D([], [], color=colours(k % 10), label=name) for k, (name, _) in enumerate(hist)]
        handles += [Line2D([], [], color="0.3", ls=styles.get(kd, ":"), label=f"{kd} lines")
                    for kd in sorted(kinds)]
        handles.append(ax.axhline(1.0, c="k", ls=":", lw=1.2, label="target"))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("cell-steps of the refinement so far")
        ax.set_ylabel("line error / its target")
        ax.set_title("error against cost: every line, coloured by run")
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7)
        save(fig, "error_vs_cost.png")
    return names
