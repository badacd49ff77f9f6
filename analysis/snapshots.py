"""Pictures of the tissue: one frame's periodic Voronoi tessellation, coloured by a per-cell
quantity, with polarity or velocity arrows, and the four-phase panel of the paper's Fig. 1.

The geometry is the engine's (:meth:`spvmpi.engine.tissue.Tissue.cell_polygons`, the same
circumcentre vectors its areas and forces are summed from); this module only clips each
polygon and its periodic images to the box [0, L)², so every cell is drawn once, in pieces
where it crosses an edge, and the pieces tile the box. Drawing follows
:mod:`spvmpi.analysis.figures`: ``draw_*`` functions draw into ``ax=`` (or a new plain
``Figure``) and return the Figure; pyplot is never used.

Per-cell quantities (:data:`QUANTITIES`): the shape index p_i = P_i/√A_i (Methods), the speed
``|v_i|`` of Eq. 2, the polarity angle θ_i, the local polar order ``|Σ n_j|/(k_i + 1)`` over
the cell and its k_i Voronoi neighbours, cos φ_i of the instantaneous velocity direction (the
colour of the paper's Fig. 1, against the horizontal axis), and cos(φ_i − Φ) against the
direction Φ of the frame's mean velocity (the phase panel's colour: a flock that moves
vertically is uniform in it, while against the horizontal axis its cells scatter about
cos φ = 0 in both colours). :meth:`Snapshot.polar_order` gives the frame's instantaneous
polar order P = |Σ v_i/|v_i||/N (the Vicsek φ of one frame) and Φ. Units: length √A0, time
1/(μ K_A A0).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.collections import PolyCollection
from matplotlib.path import Path
from matplotlib.transforms import Bbox

from .figures import PHASES, new_axes, title_of

__all__ = [
    "ARROWS",
    "QUANTITIES",
    "Quantity",
    "Snapshot",
    "box_pieces",
    "draw_phase_snapshots",
    "draw_tissue",
    "polygon_area",
    "snapshot",
    "snapshot_of_tissue",
]


@dataclass(frozen=True)
class Quantity:
    """A per-cell colour: its axis label, colour map and fixed range (None: the data's)."""

    label: str
    cmap: str
    limits: tuple | None = None


QUANTITIES = {
    "shape_index": Quantity(r"shape index $P_i/\sqrt{A_i}$", "viridis"),
    "speed": Quantity(r"speed $|v_i|$ [$\sqrt{A_0}\,\mu K_A A_0$]", "magma"),
    "polarity": Quantity(r"polarity angle $\theta_i$ [rad]", "twilight", (-np.pi, np.pi)),
    "local_order": Quantity(r"local order $|\sum_{j\in i\cup nn(i)} n_j|/(k_i+1)$", "cividis",
                            (0.0, 1.0)),
    "velocity_cos": Quantity(r"$\cos\varphi_i$ of the velocity direction", "coolwarm",
                             (-1.0, 1.0)),
    "velocity_cos_mean": Quantity(r"$\cos(\varphi_i-\Phi)$, velocity against the mean direction",
                                  "coolwarm", (-1.0, 1.0)),
}

#: arrows drawn at the cell centres: the polarity n_i (drawn 0.4 √A0 long) or the velocity v_i
#: (drawn 0.4 √A0 long per unit of speed, √A0 μ K_A A0)
ARROWS = ("polarity", "velocity", "none")
_ARROW_LENGTH = 0.4


@dataclass(frozen=True)
class Snapshot:
    """One frame as plain arrays (user cell order): centres wrapped into [0, L)² (N, 2),
    Voronoi polygons (list of (k_i, 2), :meth:`Tissue.cell_polygons`), areas (N,),
    perimeters (N,), polarity angles θ (N,) or None when the frame has none, velocities (N, 2)
    or None without model parameters, neighbour pairs (M, 2) (both directions), the box side,
    and a description used in titles (parameters and time)."""

    box_size: float
    centres: np.ndarray
    polygons: list
    areas: np.ndarray
    perimeters: np.ndarray
    theta: np.ndarray | None
    velocity: np.ndarray | None
    neighbours: np.ndarray
    description: str = ""

    @property
    def n_cells(self) -> int:
        return self.centres.shape[0]

    def polar_order(self) -> tuple[float, float]:
        """(P, Φ): the polar order P = |Σ_i v_i/|v_i||/N of the frame's velocity directions
        (the Vicsek order parameter φ of the paper, Eq. 4, at this instant; of the polarities
        n_i when the snapshot has no velocities) and the direction Φ of that mean [rad]."""
        if self.velocity is not None:
            s = np.hypot(self.velocity[:, 0], self.velocity[:, 1])
            u = self.velocity / np.where(s > 0, s, 1.0)[:, None]
        elif self.theta is not None:
            u = np.stack([np.cos(self.theta), np.sin(self.theta)], axis=1)
        else:
            raise ValueError("the polar order needs the velocities or θ, which this frame does not hold")
        m = u.mean(axis=0)
        return float(np.hypot(m[0], m[1])), float(np.arctan2(m[1], m[0]))

    def quantity(self, name: str) -> np.ndarray:
        """The per-cell values of :data:`QUANTITIES` ``name`` (N,)."""
        if name not in QUANTITIES:
            raise ValueError(f"color_by must be one of {sorted(QUANTITIES)}, got {name!r}")
        if name == "shape_index":
            return self.perimeters / np.sqrt(self.areas)
        if name in ("speed", "velocity_cos", "velocity_cos_mean"):
            if self.velocity is None:
                raise ValueError(f"color_by={name!r} needs the velocities: pass the model "
                                 "parameters (params=) and a frame with θ")
            s = np.hypot(self.velocity[:, 0], self.velocity[:, 1])
            if name == "speed":
                return s
            phi = np.arctan2(self.velocity[:, 1], self.velocity[:, 0])
            return np.cos(phi - (self.polar_order()[1] if name == "velocity_cos_mean" else 0.0))
        if self.theta is None:
            raise ValueError(f"color_by={name!r} needs θ, which this frame does not hold "
                             "(ask the job for an observable that stores θ frames, e.g. msd_theta)")
        if name == "polarity":
            return np.angle(np.exp(1j * self.theta))
        n = np.exp(1j * self.theta)
        i, j = self.neighbours[:, 0], self.neighbours[:, 1]
        total = n + np.bincount(i, weights=n[j].real, minlength=self.n_cells) \
            + 1j * np.bincount(i, weights=n[j].imag, minlength=self.n_cells)
        return np.abs(total) / (np.bincount(i, minlength=self.n_cells) + 1)


def snapshot_of_tissue(tissue, params=None, description: str = "",
                       theta_known: bool = True) -> Snapshot:
    """The :class:`Snapshot` of a :class:`spvmpi.engine.tissue.Tissue`; with ``params``
    (:class:`spvmpi.engine.params.ModelParams`) also its velocities v_i = v0 n_i + μF_i (Eq. 2).
    ``theta_known=False`` marks a frame whose θ was not stored (no arrows, no velocities)."""
    tri = tissue.topology.tri.astype(np.int64)
    pairs = np.concatenate([tri[:, [a, (a + 1) % 3]] for a in range(3)])
    pairs = np.unique(pairs[pairs[:, 0] != pairs[:, 1]], axis=0)
    vel = tissue.velocities(params) if params is not None and theta_known else None
    return Snapshot(box_size=float(tissue.box_size), centres=tissue.positions,
                    polygons=tissue.cell_polygons(), areas=tissue.areas(),
                    perimeters=tissue.perimeters(), theta=tissue.theta if theta_known else None,
                    velocity=vel, neighbours=pairs, description=description)


def snapshot(positions, box_size: float, theta=None, params=None,
             description: str = "") -> Snapshot:
    """The :class:`Snapshot` of cell centres ``positions`` (N, 2; wrapped into the box) with
    polarity angles ``theta`` (N,) or None, in a periodic box of side ``box_size`` [√A0]."""
    from spvmpi.engine.tissue import Tissue

    known = theta is not None
    th = np.asarray(theta, dtype=np.float64) if known else np.zeros(len(positions))
    return snapshot_of_tissue(Tissue(positions, box_size, theta=th), params, description, known)


# ------------------------------------------------------------------------------ geometry
def polygon_area(v: np.ndarray) -> float:
    """Shoelace area of a polygon with vertices ``v`` (k, 2) in order (positive
    counter-clockwise)."""
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def box_pieces(polygons: list, box_size: float) -> tuple[np.ndarray, list]:
    """Every polygon and those of its periodic images (shifts of ±L) that reach into the box,
    clipped to [0, L]² (:meth:`matplotlib.path.Path.clip_to_bbox`). Returns (cell, pieces):
    the cell index of each piece and its vertices (m, 2). A cell's pieces add up to its own
    polygon, and all pieces tile the box once."""
    L = float(box_size)
    box = Bbox([[0.0, 0.0], [L, L]])
    cells, pieces = [], []
    for i, poly in enumerate(polygons):
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        for sx in (-1, 0, 1):
            for sy in (-1, 0, 1):
                s = np.array([sx * L, sy * L])
                if np.any(hi + s <= 0.0) or np.any(lo + s >= L):
                    continue
                shifted = poly + s
                if np.all(lo + s >= 0.0) and np.all(hi + s <= L):
                    part = shifted
                else:
                    clipped = Path(shifted, closed=True).clip_to_bbox(box, inside=True)
                    polys = clipped.to_polygons(closed_only=True)
                    if not polys:
                        continue
                    part = polys[0][:-1]
                if len(part) >= 3 and polygon_area(part) > 0.0:
                    cells.append(i)
                    pieces.append(part)
    return np.asarray(cells, dtype=np.int64), pieces


# ------------------------------------------------------------------------------ drawing
def colour_limits(name: str, values: list) -> tuple:
    q = QUANTITIES[name]
    if q.limits is not None:
        return q.limits
    v = np.concatenate([np.ravel(x) for x in values])
    v = v[np.isfinite(v)]
    return (float(v.min()), float(v.max())) if v.size else (0.0, 1.0)


def _draw_cells(ax, snap: Snapshot, color_by: str, arrows: str, clim) -> PolyCollection:
    if arrows not in ARROWS:
        raise ValueError(f"arrows must be one of {list(ARROWS)}, got {arrows!r}")
    values = snap.quantity(color_by)
    cells, pieces = box_pieces(snap.polygons, snap.box_size)
    pc = PolyCollection(pieces, array=values[cells], cmap=QUANTITIES[color_by].cmap,
                        edgecolors="0.15", linewidths=0.4)
    pc.set_clim(*clim)
    ax.add_collection(pc)
    if arrows == "polarity" and snap.theta is not None:
        u = _ARROW_LENGTH * np.stack([np.cos(snap.theta), np.sin(snap.theta)], axis=1)
    elif arrows == "velocity" and snap.velocity is not None:
        u = _ARROW_LENGTH * snap.velocity
    elif arrows != "none":
        raise ValueError(f"arrows={arrows!r} needs "
                         + ("θ in the frame" if arrows == "polarity" else "the velocities"))
    if arrows != "none":
        ax.quiver(snap.centres[:, 0], snap.centres[:, 1], u[:, 0], u[:, 1], angles="xy",
                  scale_units="xy", scale=1.0, width=0.004, color="k")
    L = snap.box_size
    ax.set_xlim(0.0, L)
    ax.set_ylim(0.0, L)
    ax.set_aspect("equal")
    ax.set_xlabel(r"$x$ [$\sqrt{A_0}$]")
    ax.set_ylabel(r"$y$ [$\sqrt{A_0}$]")
    return pc


def draw_tissue(snap: Snapshot, color_by: str = "shape_index", arrows: str = "polarity",
                ax=None, clim=None, colorbar: bool = True, title: str = ""):
    """The Voronoi cells of one frame clipped to the periodic box, coloured by ``color_by``
    (:data:`QUANTITIES`), with ``arrows`` (:data:`ARROWS`) at the centres. The first
    collection of the axes holds the pieces of :func:`box_pieces` in order. ``clim``: the
    colour range (default the quantity's fixed range, else the data's)."""
    fig, (ax,) = new_axes(ax, 1, (5.2, 4.4))
    clim = clim or colour_limits(color_by, [snap.quantity(color_by)])
    pc = _draw_cells(ax, snap, color_by, arrows, clim)
    if colorbar:
        fig.colorbar(pc, ax=ax, label=QUANTITIES[color_by].label, shrink=0.85)
    ax.set_title(title or snap.description)
    return fig


#: the panels of the paper's Fig. 1, in its order (a)–(d)
PANEL_ORDER = ("flocking solid", "flocking liquid", "stationary solid", "stationary liquid")


def _mark_order(ax, snap: Snapshot, phi: tuple | None) -> None:
    """The frame's mean direction Φ as a broad arrow from the box centre, of length P·L/2, and
    in the corner P of the frame and, when given, ``phi`` = (φ, err), the state point's
    time-averaged order of the run."""
    P, Phi = snap.polar_order()
    L = snap.box_size
    ax.annotate("", xy=(L / 2 + P * L / 2 * np.cos(Phi), L / 2 + P * L / 2 * np.sin(Phi)), xytext=(L / 2, L / 2),
                arrowprops=dict(arrowstyle="simple,head_width=1.2,head_length=1.2", fc="gold", ec="k", lw=1.0))
    text = f"P = {P:.2f} (this frame)"
    if phi is not None:
        text += f"\nφ = {phi[0]:.2f} ± {phi[1]:.2g} (run mean)"
    ax.text(0.02, 0.02, text, transform=ax.transAxes, fontsize=8, va="bottom", ha="left",
            bbox=dict(boxstyle="round", fc="white", ec="0.5", alpha=0.9))


def draw_phase_snapshots(snaps: dict, color_by: str = "velocity_cos_mean", arrows: str = "polarity",
                         ax=None, phi: dict | None = None):
    """One snapshot per phase, as the paper's Fig. 1: ``snaps`` maps phase names
    (:data:`spvmpi.analysis.figures.PHASES`) to :class:`Snapshot`; panels in the order of
    :data:`PANEL_ORDER`, one shared colour scale, each titled with its phase (in the phase's
    colour) and its parameters, with the frame's mean direction (an arrow of length P·L/2) and
    its polar order P, and, where ``phi`` maps the phase to (φ, err), the state point's
    time-averaged φ. The default colour is the velocity angle against the frame's mean
    direction (:data:`QUANTITIES`), so that a flock is uniform whichever way it moves.
    ``ax``: as many Axes as phases given. Returns None when ``snaps`` is empty."""
    unknown = sorted(set(snaps) - set(PANEL_ORDER))
    if unknown:
        raise ValueError(f"unknown phase names {unknown}; allowed: {list(PANEL_ORDER)}")
    names = [p for p in PANEL_ORDER if p in snaps]
    if not names:
        return None
    if ax is None:
        from matplotlib.figure import Figure

        rows = 1 if len(names) <= 2 else 2
        cols = int(np.ceil(len(names) / rows))
        fig = Figure(figsize=(3.6 * cols + 1.0, 3.5 * rows), layout="constrained")
        axs = list(fig.subplots(rows, cols, squeeze=False).ravel())
        for a in axs[len(names):]:
            a.set_axis_off()
        axs = axs[:len(names)]
    else:
        fig, axs = new_axes(ax, len(names), None)
    clim = colour_limits(color_by, [snaps[p].quantity(color_by) for p in names])
    pc = None
    for a, name in zip(axs, names):
        pc = _draw_cells(a, snaps[name], color_by, arrows, clim)
        _mark_order(a, snaps[name], (phi or {}).get(name))
        a.set_title(f"{name}\n{snaps[name].description}", color=PHASES[name].colour)
    fig.colorbar(pc, ax=axs, label=QUANTITIES[color_by].label, shrink=0.8)
    return fig


def describe(N: int, p0: float, J: float, t: float | None = None) -> str:
    """The title line of a snapshot: ``N = 100, p0 = 3.8, J = 0, t = 655``."""
    return title_of("", N=N, p0=p0, J=J, t=t)
