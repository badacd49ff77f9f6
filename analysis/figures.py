"""Figures (matplotlib, Agg backend), each written as PNG and PDF next to each other.

Every function takes arrays or analysis results and an output path *stem* (suffix ignored) and
returns the list of files written; with no usable data it writes nothing, logs a note at INFO
level and returns []. Units: length sqrt(A0), time 1/(mu K_A A0).
"""

from __future__ import annotations

import logging
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

log = logging.getLogger(__name__)

__all__ = ["save", "plot_phase_diagram", "plot_msd", "plot_vicsek", "plot_cage",
           "plot_overlap_alpha2", "plot_maps", "plot_msd_theta_chi4"]

PHASE_COLOURS = {"stationary solid": "#4c72b0", "stationary liquid": "#dd8452",
                 "flocking solid": "#55a868", "flocking liquid": "#c44e52"}


FORMATS = ("png", "pdf")


def save(fig, path, formats=None) -> list:
    """Write ``fig`` to <stem>.png and <stem>.pdf (or ``formats``; default the module-level
    ``FORMATS``), close it, return the paths written.

    A trailing .png/.pdf on ``path`` is dropped; other dots (e.g. 'p0-3.5') are kept."""
    formats = FORMATS if formats is None else tuple(formats)
    path = Path(path)
    name = path.name[:-4] if path.name.lower().endswith((".png", ".pdf")) else path.name
    path.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for ext in ("." + f for f in formats):
        p = path.parent / (name + ext)
        fig.savefig(p, dpi=120, bbox_inches="tight")
        out.append(p)
    plt.close(fig)
    return out


def _skip(what: str) -> list:
    log.info("figure %s skipped: no data in this run", what)
    return []


def _colours(n):
    return plt.cm.viridis(np.linspace(0.05, 0.95, max(n, 1)))


def plot_phase_diagram(diagram: dict | None, path) -> list:
    """Four regions of the (p0, J) plane (Fig. 3a) with the measured transition lines:
    solid-liquid p0_c(J) (D_self = 1e-3) and flocking J_c(p0) (chi_phi peak), with error bars."""
    if not diagram or diagram["label"].size == 0 or not np.any(diagram["label"] != ""):
        return _skip("phase diagram")
    p0, J, lab = diagram["p0"], diagram["J"], diagram["label"]
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    for name, col in PHASE_COLOURS.items():
        iJ, ip = np.nonzero(lab == name)
        if iJ.size:
            ax.scatter(p0[ip], J[iJ], s=60, marker="s", color=col, label=name, alpha=0.8)
    sl = [r for r in diagram["solid_liquid"] if np.isfinite(r["p0_c"])]
    if sl:
        ax.errorbar([r["p0_c"] for r in sl], [r["J"] for r in sl],
                    xerr=[np.nan_to_num(r["err"]) for r in sl], fmt="o-", color="red",
                    label=r"solid-liquid ($D_{self}=10^{-3}$)")
    fl = [r for r in diagram["flocking_line"] if np.isfinite(r["J_c"]) and not r["at_edge"]]
    if fl:
        ax.errorbar([r["p0"] for r in fl], [r["J_c"] for r in fl],
                    yerr=[np.nan_to_num(r["err"]) for r in fl], fmt="o-", color="green",
                    label=r"flocking ($\chi_\varphi$ peak)")
    ax.set_xlabel(r"$p_0$")
    ax.set_ylabel(r"$J$")
    ax.set_title(f"phase diagram, N = {diagram['N']}")
    ax.legend(fontsize=7, loc="best")
    return save(fig, path)


def _nonempty(curves: list) -> list:
    """The curves that exist and have points."""
    return [c for c in curves if c is not None and len(c["t"])]


def _legend_if_labelled(ax) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6)


def _plot_curves(ax, curves: list, positive: bool = False) -> None:
    """One coloured line per curve dict(label, t, value); ``positive`` keeps only the points
    with t > 0 and value > 0 (for log axes)."""
    for c, col in zip(curves, _colours(len(curves))):
        t, v = np.asarray(c["t"]), np.asarray(c["value"])
        ok = (t > 0) & (v > 0) if positive else np.ones(t.shape, dtype=bool)
        ax.plot(t[ok], v[ok], "-", color=col, label=c["label"])


def plot_msd(curves: list, path, D0: float | None = None, title: str = "") -> list:
    """MSD(t) curves (Fig. 3b). ``curves``: list of dict(label, t, value, sem). With ``D0`` the
    free-cell line 4 D0 t is drawn for reference."""
    curves = _nonempty(curves)
    if not curves:
        return _skip("MSD")
    fig, ax = plt.subplots(figsize=(5, 4))
    _plot_curves(ax, curves, positive=True)
    if D0:
        t = np.geomspace(min(np.min(np.asarray(c["t"])[np.asarray(c["t"]) > 0]) for c in curves),
                         max(np.max(c["t"]) for c in curves), 20)
        ax.plot(t, 4 * D0 * t, "k--", lw=0.8, label=r"$4D_0t$")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$t$ [$1/(\mu K_A A_0)$]")
    ax.set_ylabel(r"MSD [$A_0$]")
    ax.set_title(title)
    ax.legend(fontsize=6, ncol=2)
    return save(fig, path)


def plot_vicsek(series: list, path) -> list:
    """phi and chi_phi against J (Fig. 3c, SI Fig. finite size). ``series``: list of dict(label,
    J, phi, phi_err, chi, chi_err, N), one per (N, p0); a dotted line marks sqrt(pi/(4N))."""
    series = [s for s in series if s is not None and len(s["J"])]
    if not series:
        return _skip("Vicsek")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.8))
    for s, col in zip(series, _colours(len(series))):
        a1.errorbar(s["J"], s["phi"], yerr=np.nan_to_num(s["phi_err"]), fmt="o-", ms=3,
                    color=col, label=s["label"])
        a1.axhline(np.sqrt(np.pi / (4 * s["N"])), color=col, ls=":", lw=0.8)
        a2.errorbar(s["J"], s["chi"], yerr=np.nan_to_num(s["chi_err"]), fmt="o-", ms=3,
                    color=col, label=s["label"])
    a1.set_xlabel("$J$")
    a1.set_ylabel(r"$\varphi$")
    a2.set_xlabel("$J$")
    a2.set_ylabel(r"$\chi_\varphi = N\langle(\varphi-\langle\varphi\rangle)^2\rangle$")
    a1.legend(fontsize=6)
    return save(fig, path)


def plot_cage(mss_curves: list, p0: np.ndarray, inv_tau: np.ndarray, path,
              inv_tau_err=None, tau_free: float = 1.0) -> list:
    """MSS_nn(t) curves and 1/tau_cage against p0 (Fig. 4). ``mss_curves``: list of dict(label,
    t, value); ``p0``/``inv_tau`` arrays (NaN skipped)."""
    mss_curves = _nonempty(mss_curves)
    if not mss_curves:
        return _skip("MSS_nn")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.8))
    for c, col in zip(mss_curves, _colours(len(mss_curves))):
        t, v = np.asarray(c["t"]), np.asarray(c["value"])
        a1.plot(t[t > 0], v[t > 0], "-", color=col, label=c["label"])
    a1.set_xscale("log")
    a1.set_xlabel("$t$")
    a1.set_ylabel(r"$MSS_{nn}$ [$A_0$]")
    a1.legend(fontsize=6)
    p0, inv_tau = np.asarray(p0, float), np.asarray(inv_tau, float)
    ok = np.isfinite(inv_tau)
    if ok.any():
        yerr = None if inv_tau_err is None else np.nan_to_num(np.asarray(inv_tau_err)[ok])
        a2.errorbar(p0[ok], inv_tau[ok], yerr=yerr, fmt="s-")
    a2.axhline(1.0 / tau_free, ls=":", color="k", label=r"$1/\tau_{free}$")
    a2.axvline(3.813, ls="--", color="gray", lw=0.8)
    a2.set_xlabel("$p_0$")
    a2.set_ylabel(r"$1/\tau_{cage}$")
    a2.legend(fontsize=7)
    return save(fig, path)


def plot_overlap_alpha2(q_curves: list, a2_curves: list, path) -> list:
    """Overlap Q(t) and the angular non-Gaussian parameter alpha_2(t) (SI Fig.)."""
    q_curves = _nonempty(q_curves)
    a2_curves = _nonempty(a2_curves)
    if not q_curves and not a2_curves:
        return _skip("Q and alpha2")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.8))
    _plot_curves(a1, q_curves)
    _plot_curves(a2, a2_curves)
    for a, yl in ((a1, "$Q(t)$"), (a2, r"$\alpha_2(t)$ of $\Delta\theta$")):
        a.set_xscale("log")
        a.set_xlabel("$t$")
        a.set_ylabel(yl)
        _legend_if_labelled(a)
    return save(fig, path)


def plot_msd_theta_chi4(mt_curves: list, chi4_curves: list, path) -> list:
    """MSD_theta(t) with the free line 2 D_r t, and chi_4(t) (Fig. 6)."""
    mt_curves = _nonempty(mt_curves)
    chi4_curves = _nonempty(chi4_curves)
    if not mt_curves and not chi4_curves:
        return _skip("MSD_theta and chi4")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.8))
    _plot_curves(a1, mt_curves, positive=True)
    for c in mt_curves:
        if c.get("Dr"):
            t = np.asarray(c["t"])
            a1.plot(t[t > 0], 2 * c["Dr"] * t[t > 0], "k:", lw=0.6)
    _plot_curves(a2, chi4_curves)
    a1.set_xscale("log")
    a1.set_yscale("log")
    a1.set_xlabel("$t$")
    a1.set_ylabel(r"$MSD_\theta$ [rad$^2$]")
    a2.set_xscale("log")
    a2.set_xlabel("$t$")
    a2.set_ylabel(r"$\chi_4(t)$")
    for a in (a1, a2):
        _legend_if_labelled(a)
    return save(fig, path)


def plot_maps(field, h, x, C, path, title: str = "") -> list:
    """Coarse-grained displacement map (arrows, CM frame; the pipeline passes the time-averaged
    map of the main text) and C(x_par, x_perp) with its cuts C(x_par, 0), C(0, x_perp) (Fig. 5)."""
    if field is None or C is None:
        return _skip("displacement maps")
    field = np.asarray(field)
    nb = field.shape[0]
    g = (np.arange(nb) + 0.5) * h
    X, Y = np.meshgrid(g, g, indexing="ij")
    fig, axs = plt.subplots(1, 3, figsize=(13, 4))
    axs[0].quiver(X, Y, field[..., 0], field[..., 1], angles="xy", scale_units="xy", scale=None)
    axs[0].set_aspect("equal")
    axs[0].set_title(title or "displacement map")
    hx = 0.5 * (x[1] - x[0]) if len(x) > 1 else 0.5
    im = axs[1].imshow(np.asarray(C).T, origin="lower",
                       extent=[x[0] - hx, x[-1] + hx, x[0] - hx, x[-1] + hx],
                       cmap="RdBu_r", vmin=-1, vmax=1)
    fig.colorbar(im, ax=axs[1])
    axs[1].set_xlabel(r"$x_\parallel$")
    axs[1].set_ylabel(r"$x_\perp$")
    i0 = int(np.argmin(np.abs(x)))
    axs[2].plot(x[i0:], np.asarray(C)[i0:, i0], "^-", color="red", label=r"$C(x_\parallel,0)$")
    axs[2].plot(x[i0:], np.asarray(C)[i0, i0:], "o-", color="blue", label=r"$C(0,x_\perp)$")
    axs[2].set_xlabel(r"distance [$\sqrt{A_0}$]")
    axs[2].legend()
    return save(fig, path)
