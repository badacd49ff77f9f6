"""Neighbour-resolved and spatial observables: MSS_nn, cage times, displacement maps, C(x_par, x_perp).

Units: length sqrt(A0), time 1/(mu K_A A0). Positions are unwrapped (n_f, N, 2); the periodic box
has side ``box`` (L = sqrt(N) at unit density).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .motion import LagCurve, pair_values_by_origin
from .schedule import LagPairs, pair_frames_by_lag

__all__ = [
    "nth_neighbours", "mss_nn", "tau_cage", "displacement_map", "time_averaged_map",
    "map_correlation",
    "rotate_correlation", "mean_direction", "correlation_parallel_perp",
]


def nth_neighbours(positions, box: float, orders=(3, 4)) -> np.ndarray:
    """Indices of the ``orders``-th nearest neighbours of each cell (by distance, minimum image).

    ``positions`` (N, 2), any (unwrapped) coordinates; 1 = the nearest other cell.
    Returns int array (N, len(orders)).
    """
    r = np.mod(np.asarray(positions, dtype=np.float64), box)
    r = np.where(r >= box, 0.0, r)  # guard against mod rounding up to box
    tree = cKDTree(r, boxsize=box)
    kmax = max(orders)
    _, idx = tree.query(r, k=kmax + 1)
    return idx[:, list(orders)]


def mss_nn(positions, steps, dt: float, box: float, pairs: LagPairs | None = None,
           orders=(3, 4), max_lag=None) -> LagCurve:
    """Neighbours mean-square separation (SI, Eq. msdnn):

    MSS_nn(t) = (1/2N) < sum_i sum_{j(i)} [r_i(t0 + t) - r_j(t0 + t)]^2 >,

    where j(i) are the 3rd and 4th nearest neighbours of cell i at the origin t0 (by distance,
    minimum image), averaged over cells and origins. The separation at t0 + t is the minimum-
    image separation at t0 plus the difference of the two cells' unwrapped displacements, so it
    stays continuous when the pair drifts apart by more than L/2. The curve includes lag 0
    (MSS_nn(0), averaged over the same origins). Units A0.
    For an ideal gas of independent Brownian particles with diffusivity D,
    MSS_nn(t) = MSS_nn(0) + 8 D t.
    """
    positions = np.asarray(positions, dtype=np.float64)
    if pairs is None:
        pairs = pair_frames_by_lag(np.asarray(steps), max_lag=max_lag)
    mss0: dict[int, float] = {}                                        # MSS at each origin

    def origin_data(i):
        nb = nth_neighbours(positions[i], box, orders)                # (N, k)
        sep = positions[i][nb] - positions[i][:, None, :]              # (N, k, 2)
        sep -= box * np.rint(sep / box)                                # minimum image
        mss0[i] = float(np.mean(np.sum(sep * sep, axis=-1)))
        return nb, sep

    def fn(i, d):
        nb, sep = origin_data(i)
        s = sep[None] + np.take(d, nb, axis=1) - d[:, :, None, :]      # (L, N, k, 2)
        return np.mean(np.sum(s * s, axis=-1), axis=(1, 2))

    vals = pair_values_by_origin(positions, pairs, fn)
    used = np.unique(np.concatenate(pairs.first)) if len(pairs) else np.arange(min(1, len(positions)))
    v0 = np.array([mss0[int(i)] if int(i) in mss0 else (origin_data(int(i)), mss0[int(i)])[1]
                   for i in used])
    lags = np.concatenate([[0], pairs.lags])
    value = np.concatenate([[v0.mean()], [v.mean() for v in vals]])
    sem = np.concatenate([[v0.std(ddof=1) / np.sqrt(v0.size) if v0.size > 1 else np.nan],
                          [v.std(ddof=1) / np.sqrt(v.size) if v.size > 1 else np.nan for v in vals]])
    npairs = np.concatenate([[v0.size], pairs.n_pairs()])
    return LagCurve(lags.astype(np.int64), lags * float(dt), value, sem, npairs,
                    dict(observable="mss_nn", orders=list(orders)))


def tau_cage(t, mss, tau_free: float = 1.0) -> dict:
    """Cage lifetime (SI): MSS_nn(tau_cage) = 2 MSS_nn(0), by linear interpolation in t between
    the two lags that bracket the first up-crossing; tau_cage* = tau_cage - tau_free with
    tau_free = a/v0 (a = sqrt(A0) = 1, v0 = 1 by default). NaN (``found`` False) if MSS_nn never
    doubles within the measured lags (solid, or run too short)."""
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(mss, dtype=np.float64)
    target = 2.0 * y[0]
    above = np.flatnonzero(y >= target)
    if above.size == 0 or above[0] == 0:
        return dict(tau_cage=np.nan, tau_cage_star=np.nan, inv_tau_cage=0.0 if above.size == 0 else np.nan,
                    tau_free=tau_free, found=False)
    k = above[0]
    t1, t2, y1, y2 = t[k - 1], t[k], y[k - 1], y[k]
    tc = float(t1 + (target - y1) * (t2 - t1) / (y2 - y1)) if y2 != y1 else float(t2)
    return dict(tau_cage=tc, tau_cage_star=tc - tau_free, inv_tau_cage=1.0 / tc,
                tau_free=tau_free, found=True)


def displacement_map(r0, r1, box: float, cell: float = 1.0, cm_frame: bool = True):
    """Coarse-grained displacement field Delta r(x, y) over one interval (main text, SI).

    Cells are binned by their (wrapped) position at the start ``r0`` (N, 2) on a periodic lattice
    of n_b = max(1, round(box/cell)) sites per side (site side box/n_b, i.e. delta_l = 1 up to
    the rounding needed for the lattice to tile the periodic box); each site holds the mean
    displacement r1 - r0 (unwrapped, minus the CM displacement if ``cm_frame``) of its cells,
    and 0 if empty. Returns (field (n_b, n_b, 2) indexed [ix, iy], site side).
    """
    r0 = np.asarray(r0, dtype=np.float64)
    d = np.asarray(r1, dtype=np.float64) - r0
    if cm_frame:
        d = d - d.mean(axis=0)
    nb = max(1, int(round(box / cell)))
    h = box / nb
    ij = np.floor(np.mod(r0, box) / h).astype(np.int64) % nb
    flat = ij[:, 0] * nb + ij[:, 1]
    cnt = np.bincount(flat, minlength=nb * nb).astype(np.float64)
    field = np.zeros((nb * nb, 2))
    for c in range(2):
        s = np.bincount(flat, weights=d[:, c], minlength=nb * nb)
        field[:, c] = np.divide(s, cnt, out=np.zeros_like(s), where=cnt > 0)
    return field.reshape(nb, nb, 2), h


def time_averaged_map(positions, steps, lag: int, box: float, cell: float = 1.0,
                      pairs: LagPairs | None = None):
    """Time-averaged displacement map of the main text (Fig. 5a, b):

    Delta r_i = < r'_i(t + tau_alpha) - r'_i(t) >_t,   tau_alpha = lag * dt,

    averaged over every origin t with a frame at t + lag (CM frame), binned on the lattice of
    :func:`displacement_map` by the cells' positions at the first such origin.
    Returns (field (n_b, n_b, 2), site side, n_origins); (None, None, 0) without pairs.
    """
    positions = np.asarray(positions, dtype=np.float64)
    if pairs is None:
        pairs = pair_frames_by_lag(np.asarray(steps), lags=[lag])
    k = np.flatnonzero(pairs.lags == lag)
    if k.size == 0:
        return None, None, 0
    a, b = pairs.first[k[0]], pairs.second[k[0]]
    d = positions[b] - positions[a]                       # (P, N, 2)
    d = d - d.mean(axis=1, keepdims=True)
    r0 = positions[a[0]]
    field, h = displacement_map(r0, r0 + d.mean(axis=0), box, cell, cm_frame=True)
    return field, h, int(len(a))


def map_correlation(field) -> np.ndarray:
    """Normalised spatial correlation of a periodic vector field (SI):

    c(x, y) = sum_{x',y'} Dr(x + x', y + y') . Dr(x', y') / sum_{x',y'} |Dr(x', y')|^2,

    computed with FFTs (Wiener-Khinchin) on the periodic lattice; c[0, 0] = 1, indices are
    lattice offsets (negative offsets at the end, numpy FFT order). Returns (n_b, n_b);
    NaN everywhere if the field vanishes.
    """
    f = np.asarray(field, dtype=np.float64)
    power = np.zeros(f.shape[:2])
    for c in range(f.shape[-1]):
        F = np.fft.fft2(f[..., c])
        power += np.real(np.fft.ifft2(F * np.conj(F)))
    norm = np.sum(f * f)
    if norm <= 0:
        return np.full(f.shape[:2], np.nan)
    return power / norm


def mean_direction(displacements) -> float:
    """Direction (rad) of the mean of a set of vectors (N, 2), e.g. the CM displacement of a sample."""
    m = np.asarray(displacements, dtype=np.float64).reshape(-1, 2).mean(axis=0)
    return float(np.arctan2(m[1], m[0]))


def rotate_correlation(c, angle: float, h: float = 1.0, extent: float | None = None):
    """C(x_par, x_perp) = c(x_par cos a - x_perp sin a, x_perp cos a + x_par sin a) (SI).

    ``c`` is a periodic correlation map in FFT order with lattice spacing ``h``; it is sampled by
    periodic bilinear interpolation on a square grid x_par, x_perp in [-extent, extent] with
    spacing h (default extent: half the box). Returns (x_axis, C) with C indexed [i_par, i_perp].
    """
    c = np.asarray(c, dtype=np.float64)
    nb = c.shape[0]
    if extent is None:
        extent = (nb // 2) * h
    k = int(np.floor(extent / h + 1e-9))
    x = np.arange(-k, k + 1) * h
    xp, xq = np.meshgrid(x, x, indexing="ij")
    ca, sa = np.cos(angle), np.sin(angle)
    gx = (xp * ca - xq * sa) / h
    gy = (xq * ca + xp * sa) / h
    ix0 = np.floor(gx).astype(np.int64)
    iy0 = np.floor(gy).astype(np.int64)
    fx, fy = gx - ix0, gy - iy0
    # snap tiny rounding residues so that grid-aligned rotations are exact
    fx = np.where(np.abs(fx - np.rint(fx)) < 1e-9, np.rint(fx), fx)
    fy = np.where(np.abs(fy - np.rint(fy)) < 1e-9, np.rint(fy), fy)
    ix0 = ix0 + (fx >= 1).astype(np.int64)
    iy0 = iy0 + (fy >= 1).astype(np.int64)
    fx = np.where(fx >= 1, 0.0, fx)
    fy = np.where(fy >= 1, 0.0, fy)

    def at(i, j):
        return c[np.mod(i, nb), np.mod(j, c.shape[1])]

    C = ((1 - fx) * (1 - fy) * at(ix0, iy0) + fx * (1 - fy) * at(ix0 + 1, iy0)
         + (1 - fx) * fy * at(ix0, iy0 + 1) + fx * fy * at(ix0 + 1, iy0 + 1))
    return x, C


def correlation_parallel_perp(positions, steps, lag: int, box: float, cell: float = 1.0,
                              pairs: LagPairs | None = None, max_maps: int | None = None) -> dict:
    """Average C(x_par, x_perp) over the frame pairs (origin, origin + lag) of one trajectory.

    For each pair: displacement map over the interval tau_alpha = lag*dt in the CM frame
    (:func:`displacement_map`), its correlation c (:func:`map_correlation`), rotated by the
    direction of the CM displacement over the same interval (the mean migration direction of the
    sample; 0 when the CM does not move) and averaged. Returns dict with ``x`` (axis), ``C``
    (mean over pairs), ``n_maps``, ``example_field`` (the first map) and ``h`` (site side).
    Combine trajectories by averaging ``C`` weighted by ``n_maps``.
    """
    positions = np.asarray(positions, dtype=np.float64)
    steps = np.asarray(steps)
    if pairs is None:
        pairs = pair_frames_by_lag(steps, lags=[lag])
    k = np.flatnonzero(pairs.lags == lag)
    if k.size == 0:
        return dict(x=None, C=None, n_maps=0, example_field=None, h=None)
    a, b = pairs.first[k[0]], pairs.second[k[0]]
    if max_maps is not None:
        a, b = a[:max_maps], b[:max_maps]
    acc, x, ex, h, n = None, None, None, None, 0
    for i, j in zip(a, b):
        field, h = displacement_map(positions[i], positions[j], box, cell, cm_frame=True)
        c = map_correlation(field)
        if not np.all(np.isfinite(c)):
            continue
        ang = mean_direction(positions[j] - positions[i])
        x, C = rotate_correlation(c, ang, h)
        acc = C if acc is None else acc + C
        n += 1
        if ex is None:
            ex = field
    return dict(x=x, C=None if acc is None else acc / n, n_maps=n, example_field=ex, h=h)
