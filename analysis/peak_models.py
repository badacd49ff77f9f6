"""Location of a susceptibility peak from several local models (issue 23, "line errors that see
the design").

The flocking line J_flock(p0) is the maximum of χ_φ(J) (paper Fig. 2; SI "Finite-size
effects"). A parabola through the top three points is exact for a quadratic, but a measured
χ_φ(J) is skewed (at N = 900 it rises over ~0.15 in J and falls within ~0.05), so on a coarse
grid its vertex is biased toward the flat side, and the distance between two three-point models
can vanish by accident. Here the peak is read from the points around the grid maximum (up to
two on either side, ≥ 5 points in all when the grid has them) by several local models:

* ``parabola3``: the parabola through the maximum and its two neighbours;
* ``parabola5``: the least-squares parabola through the (up to) five local points;
* ``gauss5``: the least-squares parabola in log χ (a Gaussian peak);
* ``cubic5``: the least-squares cubic, which can lean (a skewed peak);
* ``logcubic5``: the least-squares cubic in log χ (a skewed, log-normal-like peak).

Each model's maximum is searched in [x_{k−1}, x_{k+1}] around the grid maximum x_k. The location
is the mean of ``parabola3``, ``cubic5`` and ``logcubic5`` (:data:`LOCATORS`; on the skewed
synthetic peak of :mod:`spvmpi.studies.refine_calibration` at spacing 0.025 their mean biases
are −0.0033, −0.0027 and −0.0011, those of ``parabola5`` and ``gauss5`` −0.012); the spread of
all five (standard deviation, ddof = 1) is the *model error*, added in quadrature to the
resampled point errors. Every function takes many curves at once
(rows of ``Y``), so resampling the point errors costs one vectorised pass.
Units: those of x (J in μ K_A A0 for the flocking line).
"""
from __future__ import annotations

import numpy as np

__all__ = ["MODELS", "local_vertices", "peak_location", "peak_line"]

MODELS = ("parabola3", "parabola5", "gauss5", "cubic5", "logcubic5")
#: the models whose mean is the location: those exact through the top three points or able to
#: lean with a skewed peak (the symmetric five-point fits are pulled toward the flat side by
#: several times more, docs/ANALYSIS.md); all five enter the model error
LOCATORS = (0, 3, 4)
_FINE = 401  # evaluation points of a cubic between the maximum's neighbours


def _poly_max(u_win, Yw, deg, lo, hi):
    """Per row, the argmax over [lo, hi] of the least-squares polynomial of degree ``deg``
    through (u_win, Yw[row]); u measured from the grid maximum. NaN rows stay NaN."""
    A = np.vander(u_win, deg + 1, increasing=True)
    C = Yw @ np.linalg.pinv(A).T  # (m, deg + 1)
    if deg == 2:
        c1, c2 = C[:, 1], C[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(c2 < 0, -c1 / (2.0 * c2), np.nan)
        # no downward curvature: the grid maximum itself
        u = np.where(np.isfinite(u), u, 0.0)
        return np.clip(u, lo, hi)
    grid = np.linspace(lo, hi, _FINE)
    vals = C @ np.vander(grid, deg + 1, increasing=True).T
    return grid[np.argmax(vals, axis=1)]


def local_vertices(x, Y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The peak location of every model (:data:`MODELS`) for each row of ``Y`` (m, n) on the
    sorted abscissae ``x`` (n,). Returns (V (m, len(MODELS)), k (m,) the grid maximum's index,
    n_local (m,) the points used). A model that needs more points than the grid holds around
    the maximum, or a log model with a non-positive value, gives NaN; a maximum at an edge
    gives NaN for every model."""
    x = np.asarray(x, dtype=np.float64)
    Y = np.atleast_2d(np.asarray(Y, dtype=np.float64))
    m, n = Y.shape
    V = np.full((m, len(MODELS)), np.nan)
    k = np.argmax(np.where(np.isfinite(Y), Y, -np.inf), axis=1)
    n_local = np.zeros(m, dtype=np.int64)
    for kk in np.unique(k):
        rows = np.flatnonzero(k == kk)
        if kk == 0 or kk == n - 1:
            n_local[rows] = 1 + (kk > 0) + (kk < n - 1)
            continue
        idx = np.arange(max(kk - 2, 0), min(kk + 3, n))
        n_local[rows] = idx.size
        u = x[idx] - x[kk]
        lo, hi = x[kk - 1] - x[kk], x[kk + 1] - x[kk]
        Yw = Y[np.ix_(rows, idx)]
        three = np.isin(idx, (kk - 1, kk, kk + 1))
        V[rows, 0] = _poly_max(u[three], Yw[:, three], 2, lo, hi)
        with np.errstate(invalid="ignore", divide="ignore"):
            L = np.log(Yw)
        pos = np.all(np.isfinite(L), axis=1)
        if idx.size >= 4:
            V[rows, 1] = _poly_max(u, Yw, 2, lo, hi)
            if pos.any():
                V[rows[pos], 2] = _poly_max(u, L[pos], 2, lo, hi)
        if idx.size >= 5:
            V[rows, 3] = _poly_max(u, Yw, 3, lo, hi)
            if pos.any():
                V[rows[pos], 4] = _poly_max(u, L[pos], 3, lo, hi)
        V[rows] += x[kk]
    return V, k, n_local


def peak_location(x, Y) -> np.ndarray:
    """The located peak (the mean of the available models of :func:`local_vertices`) for each
    row of ``Y``; NaN where the maximum is at an edge of the grid."""
    V = local_vertices(x, Y)[0][:, LOCATORS]
    ok = np.isfinite(V)
    n = ok.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, np.where(ok, V, 0.0).sum(axis=1) / n, np.nan)


def peak_line(xs, y, y_err, n_boot: int = 300, seed: int = 0) -> dict:
    """The maximum of y(x) by the local models, with its errors: ``err_resample`` the std of the
    location over ``n_boot`` parametric resamples of the points (each drawn from N(y, y_err)),
    ``err_model`` the spread of the models on the measured curve, ``err`` both in quadrature.
    Also ``models`` (model -> location), ``n_local`` (points around the maximum), ``at_edge``,
    ``x_peak`` (NaN at an edge) and ``y_peak`` (the grid maximum)."""
    xs = np.asarray(xs, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    e = np.nan_to_num(np.asarray(y_err, dtype=np.float64), nan=0.0)
    o = np.argsort(xs)
    xs, y, e = xs[o], y[o], e[o]
    V, k, n_local = local_vertices(xs, y[None, :])
    at_edge = bool(k[0] == 0 or k[0] == xs.size - 1)
    ok = np.isfinite(V[0])
    est = float(peak_location(xs, y[None, :])[0])
    err_model = float(np.std(V[0][ok], ddof=1)) if ok.sum() >= 2 else 0.0
    err_res, fail = np.nan, 0.0
    if np.any(e > 0) and np.isfinite(est):
        rng = np.random.default_rng(seed)
        S = peak_location(xs, y[None, :] + e[None, :] * rng.standard_normal((n_boot, y.size)))
        good = np.isfinite(S)
        fail = float(1.0 - good.mean())
        err_res = float(np.std(S[good], ddof=1)) if good.sum() >= 2 else np.nan
    total = float(np.hypot(np.nan_to_num(err_res), err_model)) if np.isfinite(est) else np.nan
    return dict(x_peak=est, err=total, err_resample=err_res, err_model=err_model,
                models={m: float(v) for m, v in zip(MODELS, V[0])}, n_local=int(n_local[0]),
                at_edge=at_edge, y_peak=float(y[k[0]]), nan_fraction=fail)
