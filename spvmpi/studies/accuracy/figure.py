"""The accuracy figure: |error| against dt (exact cases) and relative |bias| against wall time
per unit of simulated time (SPV observables), one colour per scheme."""
from __future__ import annotations

import numpy as np

from spvmpi.studies.accuracy.config import OBSERVABLES


def wall_per_time_unit(cfg, case, s, dt) -> float:
    """Wall seconds per unit of simulated time at N = spv_cells for one (scheme, dt)."""
    return case["wall"][(s, dt)] / case["cell_steps"][(s, dt)] * cfg.spv_cells / dt


def _log_axes(ax, xlabel, ylabel, title):
    import matplotlib.ticker

    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)


def _exact_panel(ax, case, schemes, colors):
    for s in schemes:
        rows = [r for r in case["rows"] if r["scheme"] == s]
        e = np.abs([r["error"] for r in rows])
        e = np.where(e > 0, e, 1e-17)
        ax.errorbar([r["dt"] for r in rows], e, yerr=[r["sigma"] for r in rows], marker="o",
                    color=colors[s], label=s, capsize=2)
        if case["name"] == "free":
            ax.plot([r["dt"] for r in rows], np.abs([r["scheme_bias"] for r in rows]), ls=":",
                    color=colors[s])
    extra = " (euler ≡ exact_align at J = 0)" if case["name"] == "tethered" else ""
    _log_axes(ax, "dt", "|error|", case["name"] + extra)


def _spv_panel(ax, cfg, case, obs, label, colors):
    o = case["observables"][obs]
    for s in cfg.schemes:
        walls = [wall_per_time_unit(cfg, case, s, dt) for dt in cfg.spv_dts]
        e = np.abs(o["schemes"][s]["errors"]) / abs(o["ref"])
        ax.errorbar(walls, e, yerr=o["schemes"][s]["sigmas"] / abs(o["ref"]), marker="o",
                    color=colors[s], label=s, capsize=2)
    ax.axhline(0.01, color="k", lw=0.7, ls="--")
    _log_axes(ax, f"wall s per time unit (N={cfg.spv_cells})", "|bias| / reference",
              f"{case['name']} (p0={case['p0']:g}, J={case['J']:g}): {label}")


def make_figure(cfg, exact_cases, spv, path):
    """Write the figure to ``path`` (PNG): top row the exact cases, one row per SPV case."""
    from matplotlib.figure import Figure  # no pyplot: the backend is left as it is

    colors = {s: f"C{i}" for i, s in enumerate(cfg.schemes)}
    ncol = max(len(exact_cases), len(OBSERVABLES))
    nrow = 1 + len(spv)
    fig = Figure(figsize=(3.4 * ncol, 3.0 * nrow))
    axes = fig.subplots(nrow, ncol, squeeze=False)
    for j, case in enumerate(exact_cases):
        _exact_panel(axes[0, j], case, cfg.schemes, colors)
    for j in range(len(exact_cases), ncol):
        axes[0, j].axis("off")
    for i, case in enumerate(spv, start=1):
        for j, (obs, label) in enumerate(OBSERVABLES):
            _spv_panel(axes[i, j], cfg, case, obs, label, colors)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
