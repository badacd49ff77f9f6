"""Figures of the paper's observables, for notebooks and for ``spvmpi analyze``.

Two layers. ``draw_*`` functions draw into the axes you give (``ax=``: one Axes, or a sequence
for the multi-panel figures) or into a new :class:`matplotlib.figure.Figure`, and return the
Figure (None when there is no usable data). ``plot_*`` functions draw, write <stem>.png and
<stem>.pdf (:func:`save`) and return the files written ([] without data, with a note logged at
INFO level). Importing this module never changes the matplotlib backend, and pyplot is never
used: new figures are plain ``Figure`` objects, which Jupyter shows and ``savefig`` writes with
any backend. Font sizes come from ``matplotlib.rcParams``; stored errors are drawn as bands
(curves) or bars (points). File stems from :func:`stem` cannot be misread (``p0=3.7_J=1``,
never ``p0-3.7``). Units: length √A0, time 1/(μ K_A A0).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure

log = logging.getLogger(__name__)

__all__ = ["PHASES", "cell_edges", "PhaseStyle", "phase_name", "draw_phase_points", "legend_outside",
           "save", "stem", "title_of",
           "draw_phase_diagram", "draw_msd", "draw_vicsek", "draw_cage", "draw_overlap_alpha2",
           "draw_msd_theta_chi4", "draw_maps",
           "plot_phase_diagram", "plot_msd", "plot_vicsek", "plot_cage",
           "plot_overlap_alpha2", "plot_maps", "plot_msd_theta_chi4"]


@dataclass(frozen=True)
class PhaseStyle:
    """How a phase is drawn in every phase diagram and snapshot of the package."""

    colour: str
    marker: str


#: the one colour and marker of each phase (Fig. 3a's four regions), used by every figure
PHASES = {"stationary solid": PhaseStyle("#4c72b0", "s"),
          "stationary liquid": PhaseStyle("#dd8452", "o"),
          "flocking solid": PhaseStyle("#55a868", "^"),
          "flocking liquid": PhaseStyle("#c44e52", "D")}
PHASE_COLOURS = {name: s.colour for name, s in PHASES.items()}


def phase_name(solid: bool, flocking: bool) -> str:
    """The phase of a state point: ``flocking solid``, ``stationary liquid``, ..."""
    return f"{'flocking' if flocking else 'stationary'} {'solid' if solid else 'liquid'}"


def draw_phase_points(ax, p0, J, phase, s: float = 40, alpha: float = 0.8) -> None:
    """Scatter state points (p0, J) in their phase's colour and marker (:data:`PHASES`), one
    legend entry per phase present; ``phase``: the phase name of each point."""
    p0, J, phase = np.asarray(p0, float), np.asarray(J, float), np.asarray(phase)
    for name, style in PHASES.items():
        m = phase == name
        if m.any():
            ax.scatter(p0[m], J[m], s=s, marker=style.marker, color=style.colour, label=name,
                       alpha=alpha)


def cell_edges(centres) -> np.ndarray:
    """Cell edges of a map over sorted, possibly non-uniform grid values (for ``pcolormesh``
    with ``shading="flat"``): the midpoints between neighbours, and the first and last values
    themselves, so that no cell reaches beyond the sampled range (an outer cell is half as
    wide as its spacing, never stretched). One value gives a cell of width 1 around it."""
    c = np.asarray(centres, dtype=np.float64)
    if c.ndim != 1 or c.size == 0 or np.any(np.diff(c) <= 0):
        raise ValueError("centres must be a non-empty, strictly increasing 1-d sequence")
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    return np.concatenate([[c[0]], 0.5 * (c[1:] + c[:-1]), [c[-1]]])


def legend_outside(ax, *more, **kw) -> None:
    """The legend to the right of ``ax``, outside the data, with the labelled artists of ``ax``
    and of the axes ``more`` (each label once; nothing when nothing is labelled)."""
    seen: dict = {}
    for a in (ax, *more):
        for h, lab in zip(*a.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    if seen:
        ax.legend(list(seen.values()), list(seen), loc="upper left", bbox_to_anchor=(1.02, 1.0),
                  borderaxespad=0.0, **kw)

FORMATS = ("png", "pdf")


# ------------------------------------------------------------------------------------ helpers
def stem(prefix: str, **params) -> str:
    """A file stem naming the parameters unambiguously: ``stem("maps", N=100, p0=3.7, J=1)``
    gives ``maps_N=100_p0=3.7_J=1`` (a minus sign only ever means a negative value)."""
    return "_".join([prefix] + [f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                                for k, v in params.items()])


def title_of(what: str = "", **params) -> str:
    """``what`` followed by the parameters shown, e.g. ``MSD, N = 100, J = 2``."""
    shown = [f"{k} = {v:g}" if isinstance(v, (float, int, np.number)) else f"{k} = {v}"
             for k, v in params.items() if v is not None]
    return ", ".join(([what] if what else []) + shown)


def save(fig, path, formats=None) -> list:
    """Write ``fig`` to <stem>.png and <stem>.pdf (or ``formats``; default the module-level
    ``FORMATS``) and return the paths written. A trailing .png/.pdf on ``path`` is dropped;
    other dots (e.g. 'p0=3.5') are kept."""
    formats = FORMATS if formats is None else tuple(formats)
    path = Path(path)
    name = path.name[:-4] if path.name.lower().endswith((".png", ".pdf")) else path.name
    path.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for ext in ("." + f for f in formats):
        p = path.parent / (name + ext)
        fig.savefig(p, dpi=120, bbox_inches="tight")
        out.append(p)
    return out


def _saved(fig, path, what: str) -> list:
    if fig is None:
        log.info("figure %s skipped: no data in this run", what)
        return []
    return save(fig, path)


def new_axes(ax, n: int, figsize):
    """(Figure, [n Axes]): the given axes, or a new Figure with n panels side by side."""
    if ax is None:
        fig = Figure(figsize=figsize, layout="constrained")
        axs = fig.subplots(1, n, squeeze=False)[0]
        return fig, list(axs)
    axs = [ax] if n == 1 and not isinstance(ax, (list, tuple, np.ndarray)) else list(np.ravel(ax))
    if len(axs) != n:
        raise ValueError(f"ax must be {'one Axes' if n == 1 else f'a sequence of {n} Axes'}, "
                         f"got {len(axs)}")
    return axs[0].figure, axs


def _colours(n):
    return matplotlib.colormaps["viridis"](np.linspace(0.05, 0.95, max(n, 1)))


def _nonempty(curves: list) -> list:
    """The curves that exist and have points."""
    return [c for c in curves if c is not None and len(c["t"])]


def _legend_if_labelled(ax) -> None:
    legend_outside(ax)


def _err(values, n):
    """Error values as a float array (NaN where absent) of length n, or None."""
    if values is None:
        return None
    e = np.asarray(values, dtype=np.float64)
    return e if e.shape == (n,) and np.any(np.isfinite(e)) else None


def _plot_curves(ax, curves: list, positive: bool = False) -> None:
    """One coloured line per curve dict(label, t, value[, sem]), with a ±sem band when the
    curve carries its error; ``positive`` keeps only t > 0 and value > 0 (log axes)."""
    for c, col in zip(curves, _colours(len(curves))):
        t, v = np.asarray(c["t"], float), np.asarray(c["value"], float)
        ok = (t > 0) & (v > 0) if positive else np.ones(t.shape, dtype=bool)
        ax.plot(t[ok], v[ok], "-", color=col, label=c.get("label"))
        e = _err(c.get("sem"), t.size)
        if e is not None:
            lo, hi = v - np.nan_to_num(e), v + np.nan_to_num(e)
            if positive:
                lo = np.where(lo > 0, lo, v)
            ax.fill_between(t[ok], lo[ok], hi[ok], color=col, alpha=0.25, lw=0)


# ------------------------------------------------------------------------------------ figures
def draw_phase_diagram(diagram: dict | None, ax=None):
    """Four regions of the (p0, J) plane (Fig. 3a) with the measured transition lines:
    solid-liquid p0_c(J) (D_self = 1e-3) and flocking J_c(p0) (chi_phi peak), with error bars.
    Each state point in its phase's colour and marker (:data:`PHASES`); legend outside."""
    if not diagram or np.asarray(diagram["label"]).size == 0 or not np.any(np.asarray(diagram["label"]) != ""):
        return None
    p0, J, lab = np.asarray(diagram["p0"]), np.asarray(diagram["J"]), np.asarray(diagram["label"])
    fig, (ax,) = new_axes(ax, 1, (7.5, 4.5))
    iJ, ip = np.nonzero(lab != "")
    draw_phase_points(ax, p0[ip], J[iJ], lab[iJ, ip], s=60)
    sl = [r for r in diagram["solid_liquid"] if r["p0_c"] is not None and np.isfinite(r["p0_c"])]
    if sl:
        ax.errorbar([r["p0_c"] for r in sl], [r["J"] for r in sl],
                    xerr=[np.nan_to_num(_f(r["err"])) for r in sl], fmt="o-", color="red",
                    label=r"solid-liquid ($D_{self}=10^{-3}$)")
    fl = [r for r in diagram["flocking_line"]
          if r["J_c"] is not None and np.isfinite(r["J_c"]) and not r["at_edge"]]
    if fl:
        ax.errorbar([r["p0"] for r in fl], [r["J_c"] for r in fl],
                    yerr=[np.nan_to_num(_f(r["err"])) for r in fl], fmt="o-", color="green",
                    label=r"flocking ($\chi_\varphi$ peak)")
    ax.set_xlabel(r"$p_0$")
    ax.set_ylabel(r"$J$ [$\mu K_A A_0$]")
    ax.set_title(title_of("phase diagram", N=diagram.get("N")))
    legend_outside(ax)
    return fig


def _f(v):
    return np.nan if v is None else float(v)


def draw_msd(curves: list, D0: float | None = None, title: str = "", ax=None, N=None, J=None):
    """MSD(t) curves with ±sem bands (Fig. 3b). ``curves``: list of dict(label, t, value, sem).
    With ``D0`` the free-cell line 4 D0 t is drawn for reference."""
    curves = _nonempty(curves)
    if not curves:
        return None
    fig, (ax,) = new_axes(ax, 1, (5, 4))
    _plot_curves(ax, curves, positive=True)
    if D0:
        t = np.geomspace(min(np.min(np.asarray(c["t"])[np.asarray(c["t"]) > 0]) for c in curves),
                         max(np.max(c["t"]) for c in curves), 20)
        ax.plot(t, 4 * D0 * t, "k--", lw=0.8, label=r"$4D_0t$")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$t$ [$1/(\mu K_A A_0)$]")
    ax.set_ylabel(r"MSD [$A_0$]")
    ax.set_title(title or title_of("MSD", N=N, J=J))
    legend_outside(ax)
    return fig


def draw_vicsek(series: list, ax=None, title: str = ""):
    """phi and chi_phi against J with error bars (Fig. 3c, SI Fig. finite size). ``series``:
    list of dict(label, J, phi, phi_err, chi, chi_err, N), one per (N, p0); a dotted line marks
    the disordered value sqrt(pi/(4N)). Two panels (``ax``: two Axes)."""
    series = [s for s in series if s is not None and len(s["J"])]
    if not series:
        return None
    fig, (a1, a2) = new_axes(ax, 2, (9, 3.8))
    for k, (s, col) in enumerate(zip(series, _colours(len(series)))):
        a1.errorbar(s["J"], s["phi"], yerr=np.nan_to_num(np.asarray(s["phi_err"], float)),
                    fmt="o-", ms=3, color=col, label=s["label"])
        a1.axhline(np.sqrt(np.pi / (4 * s["N"])), color=col, ls=":", lw=0.8,
                   label=r"disordered $\sqrt{\pi/4N}$" if k == 0 else None)
        a2.errorbar(s["J"], s["chi"], yerr=np.nan_to_num(np.asarray(s["chi_err"], float)),
                    fmt="o-", ms=3, color=col, label=s["label"])
    a1.set_xlabel(r"$J$ [$\mu K_A A_0$]")
    a1.set_ylabel(r"$\varphi$")
    a2.set_xlabel(r"$J$ [$\mu K_A A_0$]")
    a2.set_ylabel(r"$\chi_\varphi = N\langle(\varphi-\langle\varphi\rangle)^2\rangle$")
    Ns = sorted({int(s["N"]) for s in series})
    a1.set_title(title or title_of("order parameter", N=", ".join(map(str, Ns))))
    a2.set_title(title_of("susceptibility", N=", ".join(map(str, Ns))))
    legend_outside(a2, a1)
    return fig


def draw_cage(mss_curves: list, p0, inv_tau, inv_tau_err=None, tau_free: float = 1.0,
              ax=None, N=None, J=None):
    """MSS_nn(t) curves with ±sem bands on log-log axes (the cage plateau) and 1/tau_cage
    against p0 with error bars (Fig. 4), the J = 0 rigidity point p0* = 3.813 (Bi et al. 2015,
    cited in Sec. Results) and 1/tau_free marked. ``mss_curves``: list of dict(label, t,
    value[, sem]); ``p0``/``inv_tau`` arrays (NaN skipped). Two panels."""
    mss_curves = _nonempty(mss_curves)
    if not mss_curves:
        return None
    fig, (a1, a2) = new_axes(ax, 2, (9, 3.8))
    _plot_curves(a1, mss_curves, positive=True)
    a1.set_xscale("log")
    a1.set_yscale("log")
    a1.set_xlabel(r"$t$ [$1/(\mu K_A A_0)$]")
    a1.set_ylabel(r"$MSS_{nn}$ [$A_0$]")
    a1.set_title(title_of("cage", N=N, J=J))
    _legend_if_labelled(a1)
    p0, inv_tau = np.asarray(p0, float), np.asarray(inv_tau, float)
    ok = np.isfinite(inv_tau)
    if ok.any():
        yerr = None if inv_tau_err is None else np.nan_to_num(np.asarray(inv_tau_err, float)[ok])
        a2.errorbar(p0[ok], inv_tau[ok], yerr=yerr, fmt="s-", label="measured")
    a2.axhline(1.0 / tau_free, ls=":", color="k", label=r"$1/\tau_{free}$")
    a2.axvline(3.813, ls="--", color="gray", lw=0.8, label=r"$p_0^* = 3.813$ (J = 0)")
    a2.set_xlabel("$p_0$")
    a2.set_ylabel(r"$1/\tau_{cage}$ [$\mu K_A A_0$]")
    a2.set_title(title_of("cage lifetime", N=N, J=J))
    legend_outside(a2)
    return fig


def draw_overlap_alpha2(q_curves: list, a2_curves: list, ax=None, N=None, J=None):
    """Overlap Q(t) and the angular non-Gaussian parameter alpha_2(t), with ±sem bands (SI
    Fig.). Two panels."""
    q_curves = _nonempty(q_curves)
    a2_curves = _nonempty(a2_curves)
    if not q_curves and not a2_curves:
        return None
    fig, (a1, a2) = new_axes(ax, 2, (9, 3.8))
    _plot_curves(a1, q_curves)
    _plot_curves(a2, a2_curves)
    for a, yl in ((a1, "$Q(t)$"), (a2, r"$\alpha_2(t)$ of $\Delta\theta$")):
        a.set_xscale("log")
        a.set_xlabel(r"$t$ [$1/(\mu K_A A_0)$]")
        a.set_ylabel(yl)
    legend_outside(a2, a1)
    a1.set_title(title_of("overlap", N=N, J=J))
    a2.set_title(title_of(r"non-Gaussian $\alpha_2$", N=N, J=J))
    return fig


def draw_msd_theta_chi4(mt_curves: list, chi4_curves: list, ax=None, N=None, J=None):
    """MSD_theta(t) with the free line 2 D_r t, and chi_4(t), with ±sem bands (Fig. 6). Two
    panels."""
    mt_curves = _nonempty(mt_curves)
    chi4_curves = _nonempty(chi4_curves)
    if not mt_curves and not chi4_curves:
        return None
    fig, (a1, a2) = new_axes(ax, 2, (9, 3.8))
    _plot_curves(a1, mt_curves, positive=True)
    for Dr in sorted({c["Dr"] for c in mt_curves if c.get("Dr")}):
        t = np.concatenate([np.asarray(c["t"], float) for c in mt_curves])
        t = np.geomspace(t[t > 0].min(), t.max(), 20)
        a1.plot(t, 2 * Dr * t, "k:", lw=0.8, label=f"free $2D_rt$, $D_r = {Dr:g}$")
    _plot_curves(a2, chi4_curves)
    a1.set_xscale("log")
    a1.set_yscale("log")
    a1.set_ylabel(r"$MSD_\theta$ [rad$^2$]")
    a2.set_xscale("log")
    a2.set_ylabel(r"$\chi_4(t)$")
    for a in (a1, a2):
        a.set_xlabel(r"$t$ [$1/(\mu K_A A_0)$]")
    legend_outside(a2, a1)
    a1.set_title(title_of(r"$MSD_\theta$", N=N, J=J))
    a2.set_title(title_of(r"$\chi_4$", N=N, J=J))
    return fig


def draw_maps(field, h, x, C, title: str = "", ax=None):
    """Coarse-grained displacement map (arrows, CM frame; the pipeline passes the time-averaged
    map of the main text) and C(x_par, x_perp) with its cuts C(x_par, 0), C(0, x_perp) (Fig. 5).
    Three panels."""
    if field is None or C is None:
        return None
    field, C, x = np.asarray(field), np.asarray(C), np.asarray(x)
    nb = field.shape[0]
    g = (np.arange(nb) + 0.5) * h
    X, Y = np.meshgrid(g, g, indexing="ij")
    fig, axs = new_axes(ax, 3, (13, 4))
    axs[0].quiver(X, Y, field[..., 0], field[..., 1], angles="xy", scale_units="xy", scale=None)
    axs[0].set_aspect("equal")
    axs[0].set_title(title or "displacement map")
    hx = 0.5 * (x[1] - x[0]) if len(x) > 1 else 0.5
    im = axs[1].imshow(C.T, origin="lower", extent=[x[0] - hx, x[-1] + hx, x[0] - hx, x[-1] + hx],
                       cmap="RdBu_r", vmin=-1, vmax=1)
    fig.colorbar(im, ax=axs[1], label=r"$C(x_\parallel, x_\perp)$")
    axs[1].set_xlabel(r"$x_\parallel$ [$\sqrt{A_0}$]")
    axs[1].set_ylabel(r"$x_\perp$ [$\sqrt{A_0}$]")
    i0 = int(np.argmin(np.abs(x)))
    axs[2].plot(x[i0:], C[i0:, i0], "^-", color="red", label=r"$C(x_\parallel,0)$")
    axs[2].plot(x[i0:], C[i0, i0:], "o-", color="blue", label=r"$C(0,x_\perp)$")
    axs[2].set_xlabel(r"distance [$\sqrt{A_0}$]")
    axs[2].set_ylabel("correlation")
    legend_outside(axs[2])
    return fig


# ---------------------------------------------------------------- files (spvmpi analyze)
def plot_phase_diagram(diagram: dict | None, path) -> list:
    """:func:`draw_phase_diagram` written to ``path`` (.png, .pdf); returns the files."""
    return _saved(draw_phase_diagram(diagram), path, "phase diagram")


def plot_msd(curves: list, path, D0: float | None = None, title: str = "", N=None, J=None) -> list:
    """:func:`draw_msd` written to ``path``."""
    return _saved(draw_msd(curves, D0=D0, title=title, N=N, J=J), path, "MSD")


def plot_vicsek(series: list, path, title: str = "") -> list:
    """:func:`draw_vicsek` written to ``path``."""
    return _saved(draw_vicsek(series, title=title), path, "Vicsek")


def plot_cage(mss_curves: list, p0, inv_tau, path, inv_tau_err=None, tau_free: float = 1.0,
              N=None, J=None) -> list:
    """:func:`draw_cage` written to ``path``."""
    return _saved(draw_cage(mss_curves, p0, inv_tau, inv_tau_err=inv_tau_err, tau_free=tau_free,
                            N=N, J=J), path, "MSS_nn")


def plot_overlap_alpha2(q_curves: list, a2_curves: list, path, N=None, J=None) -> list:
    """:func:`draw_overlap_alpha2` written to ``path``."""
    return _saved(draw_overlap_alpha2(q_curves, a2_curves, N=N, J=J), path, "Q and alpha2")


def plot_msd_theta_chi4(mt_curves: list, chi4_curves: list, path, N=None, J=None) -> list:
    """:func:`draw_msd_theta_chi4` written to ``path``."""
    return _saved(draw_msd_theta_chi4(mt_curves, chi4_curves, N=N, J=J), path,
                  "MSD_theta and chi4")


def plot_maps(field, h, x, C, path, title: str = "") -> list:
    """:func:`draw_maps` written to ``path``."""
    return _saved(draw_maps(field, h, x, C, title=title), path, "displacement maps")
