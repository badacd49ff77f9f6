"""Two-time single-particle dynamics: MSD, D_self, MSD_theta, alpha_2, overlap Q, chi_4, tau_Q.

All functions take plain arrays: ``positions`` (n_f, N, 2) **unwrapped** cell centres in units of
sqrt(A0), ``theta`` (n_f, N) unwrapped polarity angles (rad), ``steps`` (n_f,) integer frame steps
and ``dt`` (time unit 1/(mu K_A A0)). Averages run over all (origin, origin + lag) pairs found by
:func:`analysis.schedule.pair_frames_by_lag` and over cells.

Error bars (``sem``) of a curve are the standard error over the per-pair values
(std(ddof=1)/sqrt(n_pairs)). Pairs whose time windows overlap are correlated, so within one
trajectory this is a lower bound; the error the pipeline reports for grouped results is the spread
across independent replicas.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .schedule import LagPairs, pair_frames_by_lag
from .stats import jackknife_means, student_t_factor

__all__ = [
    "LagCurve", "pair_values", "pair_values_by_origin", "msd", "msd_theta", "alpha2", "alpha2_theta", "d0_free",
    "d_self", "d_self_origin_jackknife", "overlap_pairs", "overlap", "chi4", "tau_q", "delta_from_msd",
]


@dataclass
class LagCurve:
    """A two-time observable as a function of lag.

    lag_steps : int64 (n,) lags in steps; t : float (n,) lags in time units (lag*dt);
    value, sem : float (n,); n_pairs : int (n,) number of (origin, origin+lag) pairs.
    """

    lag_steps: np.ndarray
    t: np.ndarray
    value: np.ndarray
    sem: np.ndarray
    n_pairs: np.ndarray
    meta: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return dict(lag_steps=self.lag_steps.tolist(), t=self.t.tolist(),
                    value=self.value.tolist(), sem=self.sem.tolist(),
                    n_pairs=self.n_pairs.tolist(), meta=self.meta)


def _pairs(steps, pairs: LagPairs | None, max_lag=None) -> LagPairs:
    if pairs is None:
        pairs = pair_frames_by_lag(np.asarray(steps), max_lag=max_lag)
    return pairs


def pair_values(frames, pairs: LagPairs, fn, cm_frame: bool = False, chunk: int = 256) -> list:
    """Evaluate ``fn(d, first, second)`` on the displacements of every frame pair, lag by lag.

    ``d = frames[second] - frames[first]`` has shape (P, N, ...) for a chunk of P pairs; with
    ``cm_frame`` the centre-of-mass displacement (mean over cells, axis 1) is subtracted, i.e.
    the displacement of r'_i = r_i - r_CM (Model and Methods). ``fn`` returns one row per pair.
    Returns a list (one entry per lag) of arrays with one row per pair. Memory is bounded by
    ``chunk`` pairs at a time.
    """
    frames = np.asarray(frames)
    out = []
    for _, a, b in pairs.items():
        vals = []
        for s in range(0, len(a), chunk):
            ia, ib = a[s: s + chunk], b[s: s + chunk]
            d = frames[ib] - frames[ia]
            if cm_frame:
                d = d - d.mean(axis=1, keepdims=True)
            vals.append(np.asarray(fn(d, ia, ib)))
        out.append(np.concatenate(vals, axis=0))
    return out


def pair_values_by_origin(frames, pairs: LagPairs, fn, cm_frame: bool = False,
                          chunk: int = 256) -> list:
    """Like :func:`pair_values`, but grouped by time origin: ``fn(i, d)`` gets the origin frame
    index ``i`` and the displacements ``d = frames[js] - frames[i]`` (L, N, ...) to all partner
    frames ``js`` of that origin (any lag), and returns L values. Useful when each origin needs
    its own set-up (neighbour lists, lattice sites), which is then done once per origin.
    Returns a list (one entry per lag) of per-pair values, in the order of ``pairs``.
    """
    frames = np.asarray(frames)
    lengths = pairs.n_pairs()
    if lengths.sum() == 0:
        return [np.zeros(0) for _ in lengths]
    F = np.concatenate(pairs.first)
    S = np.concatenate(pairs.second)
    out = np.empty(F.size)
    order = np.argsort(F, kind="stable")
    starts = np.flatnonzero(np.r_[True, F[order][1:] != F[order][:-1]])
    ends = np.r_[starts[1:], F.size]
    for s0, s1 in zip(starts, ends):
        idx = order[s0:s1]
        i = int(F[idx[0]])
        for c in range(0, idx.size, chunk):
            ii = idx[c: c + chunk]
            d = frames[S[ii]] - frames[i]
            if cm_frame:
                d = d - d.mean(axis=1, keepdims=True)
            out[ii] = fn(i, d)
    return np.split(out, np.cumsum(lengths)[:-1])


def _curve(pairs: LagPairs, per_pair: list, dt: float, meta=None) -> LagCurve:
    vals = np.array([v.mean() for v in per_pair]) if per_pair else np.zeros(0)
    sem = np.array([v.std(ddof=1) / np.sqrt(v.size) if v.size > 1 else np.nan for v in per_pair])
    return LagCurve(pairs.lags.copy(), pairs.lags * float(dt), vals, sem, pairs.n_pairs(),
                    dict(meta or {}))


def msd(positions, steps, dt: float, pairs: LagPairs | None = None, cm_frame: bool = True,
        max_lag=None) -> LagCurve:
    """Mean-square displacement in the centre-of-mass frame (Model and Methods):

    MSD(t) = N^-1 < sum_i [r'_i(t0 + t) - r'_i(t0)]^2 >,   r'_i = r_i - r_CM,

    averaged over cells and time origins t0. Units: length^2 = A0. For N independent particles
    the CM subtraction lowers the MSD by the factor (1 - 1/N).
    """
    pairs = _pairs(steps, pairs, max_lag)
    vals = pair_values(positions, pairs, lambda d, a, b: np.mean(np.sum(d * d, axis=-1), axis=1),
                       cm_frame=cm_frame)
    origins = [np.asarray(steps)[a] for a in pairs.first]
    return _curve(pairs, vals, dt, dict(observable="msd", cm_frame=cm_frame, per_pair=vals,
                                        origin_steps=origins))


def msd_theta(theta, steps, dt: float, pairs: LagPairs | None = None, max_lag=None) -> LagCurve:
    """Angular MSD (section 'Flocking enhances dynamical heterogeneities'):

    MSD_theta(t) = N^-1 < sum_i [theta_i(t0 + t) - theta_i(t0)]^2 >   (rad^2),

    with unwrapped angles; equals 2 D_r t for free rotational diffusion (J = 0).
    """
    pairs = _pairs(steps, pairs, max_lag)
    vals = pair_values(theta, pairs, lambda d, a, b: np.mean(d * d, axis=1))
    return _curve(pairs, vals, dt, dict(observable="msd_theta"))


def alpha2(frames, steps, dt: float, dim: int, pairs: LagPairs | None = None,
           cm_frame: bool = False, max_lag=None) -> LagCurve:
    """Non-Gaussian parameter of displacements in ``dim`` dimensions:

    alpha_2(t) = <dx^4> / ((1 + 2/dim) <dx^2>^2) - 1,

    where <dx^a> is the average over cells and origins of |x_i(t0+t) - x_i(t0)|^a. The
    normalisation is the Gaussian value of <|x|^4>/<|x|^2>^2 in ``dim`` dimensions (3 for
    dim = 1, 2 for dim = 2), so alpha_2 = 0 for Gaussian displacements. Error: delete-one
    jackknife over frame pairs (NaN with a single pair).
    """
    pairs = _pairs(steps, pairs, max_lag)
    norm = 1.0 + 2.0 / dim

    def moments(d, a, b):
        r2 = d * d if dim == 1 else np.sum(d * d, axis=-1)
        return np.stack([r2.mean(axis=1), (r2 * r2).mean(axis=1)], axis=1)

    mom = pair_values(frames, pairs, moments, cm_frame=cm_frame)
    value, err = [], []
    for m in mom:
        v, e = jackknife_means(m, lambda s: s[..., 1] / (norm * s[..., 0] ** 2) - 1.0)
        value.append(v)
        err.append(e)
    return LagCurve(pairs.lags.copy(), pairs.lags * float(dt), np.array(value), np.array(err),
                    pairs.n_pairs(), dict(observable="alpha2", dim=dim, cm_frame=cm_frame))


def alpha2_theta(theta, steps, dt: float, pairs: LagPairs | None = None, max_lag=None) -> LagCurve:
    """Non-Gaussian parameter of angular displacements (SI, 'Overlap and non-Gaussian parameter'):

    alpha_2(t) = (1/3) <Dtheta^4>/<Dtheta^2>^2 - 1.

    The printed 1/3 is the correct 1-D normalisation (a Gaussian has <x^4> = 3<x^2>^2), so this
    vanishes for Gaussian angular displacements; e.g. Laplace-distributed displacements give 1.
    """
    return alpha2(theta, steps, dt, dim=1, pairs=pairs, max_lag=max_lag)


def d0_free(v0: float = 1.0, Dr: float = 0.5) -> float:
    """Free-cell diffusivity D0 = v0^2/(2 D_r) (Bi et al. 2016), used to normalise D_self.

    The paper leaves D0 undefined; this is the long-time diffusivity of an isolated active
    Brownian particle (2-D MSD -> 4 D0 t). Units length^2/time.
    """
    return v0 * v0 / (2.0 * Dr)


def _linfit(t, y):
    """Least squares y = s t + c; returns slope, its standard error (nan if < 3 points)."""
    A = np.vstack([t, np.ones_like(t)]).T
    coef, res, *_ = np.linalg.lstsq(A, y, rcond=None)
    n = t.size
    if n < 3:
        return float(coef[0]), np.nan
    resid = y - A @ coef
    s2 = resid @ resid / (n - 2)
    var = s2 / np.sum((t - t.mean()) ** 2)
    return float(coef[0]), float(np.sqrt(var))


def d_self(curve: LagCurve, D0: float, window=None, n_sub: int = 3, min_pairs: int = 1) -> dict:
    """Normalised self-diffusivity D_self = lim MSD(t)/(4 t D0) (Model and Methods, SI Fig.).

    Estimated as slope/(4 D0) of a straight-line fit MSD = 4 D t + c on a late-time window
    (the intercept absorbs the ballistic/caging offset, which makes the raw ratio MSD/(4tD0)
    converge only as 1/t). Default window: the last decade of lags with at least
    ``min_pairs`` pairs, [t_max/10, t_max]. Uncertainty ``d_self_err``: the larger of the fit's
    standard error and the spread (std, ddof=1) of the slopes fitted on ``n_sub`` log-equal
    sub-windows, which also flags a window that is not yet in the diffusive regime.
    Also returned: ``ratio_last`` = MSD/(4 t D0) at the last lag of the window, the window,
    the sub-window values.
    """
    ok = np.isfinite(curve.value) & (curve.n_pairs >= min_pairs) & (curve.t > 0)
    t, y = curve.t[ok], curve.value[ok]
    if t.size < 2:
        return dict(d_self=np.nan, d_self_err=np.nan, window=[np.nan, np.nan], ratio_last=np.nan,
                    sub=[], n_points=int(t.size), D0=D0)
    if window is None:
        window = (t[-1] / 10.0, t[-1])
    lo, hi = float(window[0]), float(window[1])
    w = (t >= lo * (1 - 1e-12)) & (t <= hi * (1 + 1e-12))
    if w.sum() < 2:  # widen to the last two points
        w = np.zeros_like(t, bool)
        w[-2:] = True
    tw, yw = t[w], y[w]
    slope, slope_err = _linfit(tw, yw)
    sub = []
    edges = np.geomspace(tw[0], tw[-1], n_sub + 1) if tw[0] > 0 else None
    if edges is not None:
        for k in range(n_sub):
            m = (tw >= edges[k] * (1 - 1e-12)) & (tw <= edges[k + 1] * (1 + 1e-12))
            if m.sum() >= 2:
                sub.append(_linfit(tw[m], yw[m])[0] / (4.0 * D0))
    spread = float(np.std(sub, ddof=1)) if len(sub) >= 2 else np.nan
    fit_err = slope_err / (4.0 * D0)
    err = np.nanmax([fit_err, spread]) if np.isfinite([fit_err, spread]).any() else np.nan
    return dict(d_self=slope / (4.0 * D0), d_self_err=float(err), d_self_fit_err=float(fit_err),
                d_self_sub_spread=spread, window=[float(tw[0]), float(tw[-1])],
                ratio_last=float(yw[-1] / (4.0 * tw[-1] * D0)), sub=[float(s) for s in sub],
                n_points=int(tw.size), D0=float(D0))


#: the largest number of origin blocks of :func:`d_self_origin_jackknife`
MAX_ORIGIN_BLOCKS = 16


def d_self_origin_jackknife(curve: LagCurve, D0: float, n_blocks: int | None = None,
                            with_dof: bool = False):
    """Error of :func:`d_self` from the time origins: the origins are cut into ``n_blocks``
    contiguous blocks and D_self recomputed with each block's pairs left out (delete-one
    jackknife; B. Efron, "The jackknife, the bootstrap and other resampling plans", SIAM 1982),
    times the Student-t factor of n_blocks − 1 degrees of freedom. Default: as many blocks as
    fit, each at least as long as the longest lag t_max, in the span of origins plus t_max, at
    least 2 and at most :data:`MAX_ORIGIN_BLOCKS` = 16 (was 8: a jackknife of 8 blocks has
    7 dof and t₇ pulls have rms 1.18). Windows of neighbouring blocks overlap by up to t_max;
    on Brownian walkers over 32 t_max the jackknife error still equals the scatter of D_self
    (tests/unit/test_gamma_errors.py). A run of ≥ 8 t_max gets ≥ 8 blocks; the usual lags up
    to half the span give 2 blocks and 1 degree of freedom, which the t factor and
    ``with_dof`` state (no more independent information exists at those lags).
    Unlike the scatter of sub-window slopes, this sees the slow fluctuations that
    make the MSDs of all lags from one stretch of the run move together. Needs the per-pair
    values :func:`msd` keeps in ``curve.meta``; NaN with fewer than 2 blocks of origins.
    ``with_dof``: return (error, degrees of freedom n_blocks − 1) instead."""
    per_pair, origins = curve.meta.get("per_pair"), curve.meta.get("origin_steps")
    nan = (np.nan, np.nan) if with_dof else np.nan
    if per_pair is None or not len(origins):
        return nan
    all_o = np.unique(np.concatenate(origins))
    if n_blocks is None:
        span = float(all_o[-1] - all_o[0] + curve.lag_steps[-1])
        n_blocks = int(np.clip(span // max(curve.lag_steps[-1], 1), 2, MAX_ORIGIN_BLOCKS))
    edges = np.quantile(all_o, np.linspace(0, 1, min(n_blocks, all_o.size) + 1))
    blocks = [np.searchsorted(edges[1:-1], o, side="right") for o in origins]
    nb = len(edges) - 1
    if nb < 2:
        return nan

    def without(b):
        v = np.array([vals[blk != b].mean() if np.any(blk != b) else np.nan
                      for vals, blk in zip(per_pair, blocks)])
        c = LagCurve(curve.lag_steps, curve.t, v, curve.sem, curve.n_pairs)
        return d_self(c, D0, window=window)["d_self"]

    window = d_self(curve, D0)["window"]
    loo = np.array([without(b) for b in range(nb)])
    loo = loo[np.isfinite(loo)]
    if loo.size < 2:
        return nan
    err = np.sqrt((loo.size - 1) / loo.size * np.sum((loo - loo.mean()) ** 2))
    err = float(err * student_t_factor(loo.size))
    return (err, float(loo.size - 1)) if with_dof else err


def overlap_pairs(positions, steps, delta: float, box: float | None = None,
                  pairs: LagPairs | None = None, method: str = "lattice", cm_frame: bool = True,
                  max_lag=None):
    """Overlap Q of every frame pair; returns (pairs, list of per-pair Q arrays, one per lag).

    ``method="lattice"`` (SI, 'Overlap and non-Gaussian parameter'): space is cut into square
    sites of side ``delta`` (origin at 0, positions at the origin frame wrapped into [0, box));
    a site occupied at t0 scores 1 if at t0 + t it still holds one of the cells it held at t0.
    Q = (sites scoring 1) / (sites occupied at t0). Cells are followed with their unwrapped
    (CM-corrected) displacement, so a cell that crosses the box does not come back.
    ``method="particle"``: the common particle-based overlap
    Q = N^-1 sum_i Theta(delta - |dr'_i|), a cutoff ``delta`` on each cell's displacement.
    With ``cm_frame`` (default) the centre-of-mass displacement is removed first, so a rigid
    translation of a flock leaves Q = 1.
    """
    pairs = _pairs(steps, pairs, max_lag)
    positions = np.asarray(positions, dtype=np.float64)
    if method == "particle":
        fn = (lambda d, a, b: np.mean(np.sum(d * d, axis=-1) < delta * delta, axis=1))  # noqa: E731
    elif method == "lattice":
        if box is None:
            raise ValueError("box is required for the lattice overlap")

        m = int(np.ceil(box / delta)) + 1

        def fn(i, d):
            r0 = np.mod(positions[i], box)
            s0 = np.floor(r0 / delta).astype(np.int64)                 # (N, 2) sites at t0
            _, site = np.unique(s0[:, 0] * m + s0[:, 1], return_inverse=True)
            n_occ = int(site.max()) + 1
            s1 = np.floor((r0[None] + d) / delta).astype(np.int64)    # (L, N, 2)
            same = np.all(s1 == s0[None], axis=-1)                     # (L, N)
            L = same.shape[0]
            flat = (np.arange(L)[:, None] * n_occ + site[None, :])[same]
            kept = np.bincount(flat, minlength=L * n_occ).reshape(L, n_occ) > 0
            return kept.sum(axis=1) / n_occ
        return pairs, pair_values_by_origin(positions, pairs, fn, cm_frame=cm_frame)
    else:
        raise ValueError(f"unknown overlap method {method!r} (use 'lattice' or 'particle')")
    return pairs, pair_values(positions, pairs, fn, cm_frame=cm_frame)


def overlap(positions, steps, dt: float, delta: float, box: float | None = None,
            pairs: LagPairs | None = None, method: str = "lattice", cm_frame: bool = True,
            max_lag=None) -> LagCurve:
    """Mean overlap Q(t) over time origins (see :func:`overlap_pairs` for the definitions)."""
    pairs, vals = overlap_pairs(positions, steps, delta, box, pairs, method, cm_frame, max_lag)
    return _curve(pairs, vals, dt, dict(observable="Q", method=method, delta=delta,
                                        cm_frame=cm_frame))


def chi4(q_per_pair: list, pairs: LagPairs, n_cells: int, dt: float) -> LagCurve:
    """Four-point susceptibility chi_4(t) = N [<Q(t)^2> - <Q(t)>^2] (main text, Fig. theta(b)).

    The average <.> runs over the frame pairs (time origins) with lag t, and over replicas if
    their per-pair Q values are concatenated before the call; the variance uses ddof = 0.
    Error: delete-one jackknife over pairs.
    """
    val, err = [], []
    for q in q_per_pair:
        q = np.asarray(q, dtype=np.float64)
        v, e = jackknife_means(np.stack([q, q * q], axis=1),
                               lambda m: n_cells * (m[..., 1] - m[..., 0] ** 2))
        val.append(v)
        err.append(e if q.size > 2 else np.nan)
    return LagCurve(pairs.lags.copy(), pairs.lags * float(dt), np.array(val), np.array(err),
                    pairs.n_pairs(), dict(observable="chi4", n_cells=n_cells))


def tau_q(t, Q, t_star: float = 1.0, truncation_level: float = 0.05) -> dict:
    """tau_Q = int_{t*}^{infinity} Q(t) dt (SI), by the trapezoid rule on the measured lags.

    Q is linearly interpolated at t*; the integral stops at the last lag t_max, so it is a lower
    bound when Q(t_max) > ``truncation_level`` (flag ``truncated``). Default t* = 1 = tau_free
    (time for a free cell to move one cell size a = sqrt(A0) at v0 = 1), which skips the fast
    vibrational decay; pass t* explicitly for other runs.
    """
    t = np.asarray(t, dtype=np.float64)
    Q = np.asarray(Q, dtype=np.float64)
    ok = np.isfinite(Q)
    t, Q = t[ok], Q[ok]
    if t.size < 2 or t_star >= t[-1]:
        return dict(tau_Q=np.nan, t_star=t_star, t_max=float(t[-1]) if t.size else np.nan,
                    Q_tmax=np.nan, truncated=True)
    q_star = float(np.interp(t_star, t, Q))
    m = t > t_star
    tt = np.concatenate([[t_star], t[m]])
    qq = np.concatenate([[q_star], Q[m]])
    val = float(np.sum(0.5 * (qq[1:] + qq[:-1]) * np.diff(tt)))
    return dict(tau_Q=val, t_star=float(t_star), t_max=float(t[-1]), Q_tmax=float(Q[-1]),
                truncated=bool(Q[-1] > truncation_level))


def delta_from_msd(curve: LagCurve, default: float = 0.66) -> dict:
    """Overlap cutoff delta = sqrt(MSD(t_sd)) (SI), t_sd = subdiffusive-to-diffusive crossover.

    The local exponent a(t) = dlog MSD/dlog t is computed between consecutive lags; t_sd is the
    first lag after the minimum of a(t) where a(t) climbs back to (1 + a_min)/2. If the MSD is
    never clearly subdiffusive (a_min > 0.8) or never recovers, ``default`` (the SI value 0.66)
    is returned with ``found`` False.
    """
    ok = (curve.value > 0) & (curve.t > 0)
    t, y = curve.t[ok], curve.value[ok]
    if t.size < 4:
        return dict(delta=default, t_sd=np.nan, found=False)
    lt, ly = np.log(t), np.log(y)
    a = np.diff(ly) / np.diff(lt)
    tm = np.exp(0.5 * (lt[1:] + lt[:-1]))
    k = int(np.argmin(a))
    if a[k] > 0.8:
        return dict(delta=default, t_sd=np.nan, found=False)
    target = 0.5 * (1.0 + a[k])
    later = np.flatnonzero(a[k:] >= target)
    if later.size == 0:
        return dict(delta=default, t_sd=np.nan, found=False)
    t_sd = float(tm[k + later[0]])
    return dict(delta=float(np.sqrt(np.interp(np.log(t_sd), lt, y))), t_sd=t_sd, found=True)
