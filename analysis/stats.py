"""Statistical errors, in one place: time averages, replicas, derived quantities, fits.

The rules (docs/ANALYSIS.md, "Uncertainties"):

* **one replica** — the error of a time average comes from that replica's own series:
  :func:`time_average` (the Γ method of :func:`gamma_error`: Sokal's window, Wolff's bias
  correction) gives the mean, its standard error, the effective number of independent samples
  n_eff = n / (2 τ_int) and the degrees of freedom of the error, ν = n/(2W + 1) (W the window);
  functions of several means (χ, U) by :func:`derived_error`;
* **several replicas** — :func:`combine_replicas` averages the replica values; with fewer than
  :data:`MIN_SCATTER_REPLICAS` replicas the error is the within-replica errors propagated
  (a scatter of 2–3 values is itself uncertain by a factor of several), with more it is the
  replica scatter s/√n times the Student-t factor t_{n−1}(0.8413) that makes it a 68 % interval;
  n_eff is summed over replicas and reported beside every value.

Time series from the engine (phi(t), q(t), ...) are autocorrelated, so the naive standard error
std/sqrt(n) underestimates the uncertainty. We use

* the Γ method (:func:`gamma_error`, :func:`derived_error`; U. Wolff, Comput. Phys. Commun. 156,
  143 (2004)) for the error of a mean and of a function of means such as a variance (chi_phi,
  the moments), with the degrees of freedom of Madras & Sokal; the blocking analysis of
  Flyvbjerg & Petersen (J. Chem. Phys. 91, 461 (1989); :func:`blocking`, with a plateau rule)
  and a block jackknife (:func:`block_jackknife`) stay available as cross-checks;
* the spread across independent replicas (``replica_mean``, sem with ddof = 1) for curves;
* derived quantities (transition locations) propagate point errors by resampling
  (:func:`analysis.phases.resample_points`).
"""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import numpy as np
from scipy import stats as _st

#: From this many replicas on, the replica scatter (with its Student-t factor) is the error:
#: below it a scatter of n − 1 ≤ 3 degrees of freedom is itself uncertain by ≥ 41 %
#: (1/√(2(n − 1))), while the within-replica errors carry their own, larger, degrees of freedom.
MIN_SCATTER_REPLICAS = 5


class Estimate(NamedTuple):
    """A value with its standard error and the effective number of independent samples behind
    it (n_eff; NaN when unknown). ``method`` says where the error comes from."""

    value: float
    err: float
    n_eff: float = math.nan
    method: str = ""
    dof: float = math.nan  # degrees of freedom of ``err`` (NaN: unknown, read as Gaussian)

__all__ = ["Estimate", "time_average", "autocorr_time", "combine_replicas", "student_t_factor",
           "MIN_SCATTER_REPLICAS", "blocking", "block_jackknife", "replica_mean", "jackknife",
           "jackknife_means", "satterthwaite_dof", "z_threshold", "verdict",
           "Z_GAUSS", "gamma_error", "derived_error", "variance_error"]


def blocking(x, min_blocks: int = 32) -> dict:
    """Error of the mean of an autocorrelated series by successive pair blocking.

    At blocking level k the series is averaged in blocks of 2**k samples; the estimate of the
    standard error is s_k = std(block means, ddof=1)/sqrt(n_k), with its own relative error
    1/sqrt(2(n_k - 1)). s_k grows with k until blocks are longer than the correlation time and
    then stays flat. We take the first level whose estimate agrees, within the statistical error
    of s_k, with every later level (with at least ``min_blocks`` blocks); if none does, the
    largest s_k is returned and ``converged`` is False.

    Returns dict: mean, sem, tau_int (integrated autocorrelation time in samples,
    sem^2 n / (2 var) with the convention tau_int = 1/2 for white noise), level, converged,
    n (number of samples).
    """
    x = np.asarray(x, dtype=np.float64).ravel()
    n = x.size
    if n == 0:
        return dict(mean=np.nan, sem=np.nan, tau_int=np.nan, level=0, converged=False, n=0)
    mean = float(x.mean())
    if n < 2:
        return dict(mean=mean, sem=np.nan, tau_int=np.nan, level=0, converged=False, n=n)
    var0 = float(x.var(ddof=1))
    sems, errs = [], []
    y = x.copy()
    while y.size >= max(min_blocks, 2):
        m = y.size
        s = float(np.sqrt(y.var(ddof=1) / m))
        sems.append(s)
        errs.append(s / np.sqrt(2.0 * (m - 1)))
        m2 = m // 2
        y = 0.5 * (y[: 2 * m2 : 2] + y[1 : 2 * m2 : 2])
    if not sems:  # too short for blocking: naive error
        s = float(np.sqrt(var0 / n))
        return dict(mean=mean, sem=s, tau_int=0.5, level=0, converged=False, n=n)
    sems = np.array(sems)
    errs = np.array(errs)
    level, converged = int(np.argmax(sems)), False
    for k in range(len(sems)):
        later = sems[k:]
        if np.all(np.abs(later - sems[k]) <= 2.0 * np.maximum(errs[k:], errs[k])) and k < len(sems) - 1:
            level, converged = k, True
            break
    sem = float(sems[level])
    tau = 0.5 * sem**2 * n / var0 if var0 > 0 else 0.5
    return dict(mean=mean, sem=sem, tau_int=float(tau), level=level, converged=converged, n=n)


def jackknife(values_fn, n_groups: int):
    """Delete-one jackknife: ``values_fn(k)`` returns the statistic without group k (k = -1: all).

    Returns (estimate on all data, jackknife standard error).
    """
    full = np.asarray(values_fn(-1), dtype=np.float64)
    if n_groups < 2:
        return full, np.full_like(full, np.nan)
    loo = np.array([values_fn(k) for k in range(n_groups)], dtype=np.float64)
    err = np.sqrt((n_groups - 1) / n_groups * np.sum((loo - loo.mean(axis=0)) ** 2, axis=0))
    return full, err


def jackknife_means(rows, fn):
    """Delete-one jackknife of a smooth function of column means, vectorised.

    ``rows`` (n, k): one row per independent-ish sample (e.g. a frame pair); ``fn(m)`` maps
    column means of shape (..., k) to the statistic (shape (...)). The leave-one-out means are
    (S - row)/(n - 1), so the cost is O(n k). Returns (fn(mean), error); error NaN if n < 2.
    """
    rows = np.asarray(rows, dtype=np.float64)
    n = rows.shape[0]
    full = fn(rows.mean(axis=0))
    if n < 2:
        return float(full), np.nan
    loo = fn((rows.sum(axis=0)[None, :] - rows) / (n - 1))
    err = np.sqrt((n - 1) / n * np.sum((loo - loo.mean()) ** 2))
    return float(full), float(err)


def block_jackknife(x, stat, n_blocks: int | None = None, tau_int: float | None = None):
    """Block jackknife for a statistic ``stat(x) -> float`` of an autocorrelated series.

    The series is cut into ``n_blocks`` contiguous blocks (default: blocks of about
    20 tau_int samples, between 8 and 64 blocks; tau_int from :func:`blocking` if not given)
    and the statistic is recomputed
    with each block left out. Returns (stat(x), error, n_blocks); the error has n_blocks − 1
    degrees of freedom.
    """
    x = np.asarray(x, dtype=np.float64).ravel()
    n = x.size
    if n_blocks is None:
        if tau_int is None:
            tau_int = blocking(x)["tau_int"]
        tau_int = 0.5 if not np.isfinite(tau_int) else max(tau_int, 0.5)
        n_blocks = int(np.clip(n // max(20.0 * tau_int, 1.0), 8, 64))
    n_blocks = int(min(n_blocks, n))
    if n_blocks < 2:
        return float(stat(x)), np.nan, n_blocks
    edges = np.linspace(0, n, n_blocks + 1).astype(int)
    mask = np.ones(n, bool)

    def loo(k):
        if k < 0:
            return stat(x)
        mask[:] = True
        mask[edges[k]: edges[k + 1]] = False
        return stat(x[mask])

    est, err = jackknife(loo, n_blocks)
    return float(est), float(err), n_blocks


def replica_mean(values, axis: int = 0):
    """Mean and standard error (ddof = 1) across replicas along ``axis``, ignoring NaN.

    Returns (mean, sem, n_finite); sem is NaN where fewer than two replicas are finite.
    """
    v = np.asarray(values, dtype=np.float64)
    n = np.sum(np.isfinite(v), axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(v, axis=axis) if v.size else np.nan
        if np.any(n >= 2):
            sd = np.nanstd(v, axis=axis, ddof=1)
        else:
            sd = np.full(np.shape(mean), np.nan)
        sem = np.where(n >= 2, sd / np.sqrt(np.maximum(n, 1)), np.nan)
    return mean, sem, n


def autocorr_time(x, c: float = 5.0) -> float:
    """Integrated autocorrelation time τ_int = 1/2 + Σ_{t=1}^{W} ρ(t) of a series, in samples,
    with Sokal's automatic window (the smallest W with W >= c τ_int(W); A. Sokal, "Monte Carlo
    methods in statistical mechanics", Cargèse lectures 1996, sec. 3). ρ from the FFT of the
    mean-subtracted series. Returns 1/2 for white noise, NaN for fewer than 4 samples."""
    x = np.asarray(x, dtype=np.float64).ravel()
    n = x.size
    if n < 4:
        return math.nan
    y = x - x.mean()
    f = np.fft.rfft(y, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n]
    if acf[0] <= 0:
        return 0.5
    tau = 0.5 + np.cumsum(acf[1:] / acf[0])
    W = np.arange(1, n)
    ok = np.flatnonzero(W >= c * tau)
    return float(max(tau[ok[0]] if ok.size else tau[-1], 0.5))


def gamma_error(y, c: float = 5.0) -> dict:
    """Error of the mean of one stationary series by the Γ method, with honest degrees of freedom.

    Γ(t) = ⟨(y_s − ȳ)(y_{s+t} − ȳ)⟩ (normalised by n − t) from the FFT; the window W is Sokal's
    automatic one, the smallest W with W ≥ c τ_int(W) (A. Sokal, Cargèse lectures 1996, sec. 3;
    ``c`` = 5 as :func:`autocorr_time`); C = Γ(0) + 2 Σ_{t=1}^{W} Γ(t), corrected for the bias of
    the mean subtracted, C → C (1 + (2W + 1)/n) (U. Wolff, Comput. Phys. Commun. 156, 143
    (2004), Eq. (49)); sem = √(C/n), τ_int = C/(2Γ(0)) in samples (1/2 for white noise).

    The error is itself uncertain: var(τ̂_int)/τ_int² ≈ 2(2W + 1)/n (N. Madras & A. D. Sokal,
    J. Stat. Phys. 50, 109 (1988), Eq. (2.25)), and sem² ∝ τ̂_int, so sem² is distributed like
    a χ²/ν with ν = n/(2W + 1) degrees of freedom: pulls with this error follow Student's t_ν.
    (The old dof n_eff − 1 = n/(2τ) − 1 assumed τ known exactly; at n ≈ 60 τ_int, W ≈ 5 τ_int,
    that is ν ≈ 6 instead of 30, the excess rms pull 1.2 of the segment protocol.)

    Parameters: ``y`` float array (n,), equally spaced; ``c`` the window factor. Returns dict
    mean, sem, tau_int, window W, dof ν, n (sem NaN for fewer than 4 samples; sem 0 and
    ν = ∞ for a constant series)."""
    y = np.asarray(y, dtype=np.float64).ravel()
    n = y.size
    if n < 4:
        return dict(mean=float(y.mean()) if n else math.nan, sem=math.nan, tau_int=math.nan,
                    window=0, dof=math.nan, n=n)
    mean = float(y.mean())
    d = y - mean
    f = np.fft.rfft(d, 2 * n)
    gamma = np.fft.irfft(f * np.conj(f))[:n] / np.arange(n, 0, -1)
    if gamma[0] <= 0:
        return dict(mean=mean, sem=0.0, tau_int=0.5, window=0, dof=math.inf, n=n)
    tau = 0.5 + np.cumsum(gamma[1:] / gamma[0])
    ok = np.flatnonzero(np.arange(1, n) >= c * tau)
    W = int(ok[0] + 1) if ok.size else n - 1
    C = gamma[0] + 2.0 * float(np.sum(gamma[1: W + 1]))
    C_corr = max(C * (1.0 + (2.0 * W + 1.0) / n), gamma[0] / n)
    tau_int = max(C_corr / (2.0 * (gamma[0] + C / n)), 0.5)
    return dict(mean=mean, sem=math.sqrt(C_corr / n), tau_int=float(tau_int), window=W,
                dof=float(max(n / (2.0 * W + 1.0), 1.0)), n=n)


def derived_error(cols, grad) -> dict:
    """:func:`gamma_error` of a smooth function F of several column means (Wolff 2004, sec. 3):
    the error of F(ā) is that of the mean of the projected series Σ_α ∂F/∂a_α (a_α,t − ā_α),
    whose own autocorrelation sets the window (so χ = N var(m) is windowed on the fluctuations
    (m − ⟨m⟩)², not on m). ``cols`` (k, n); ``grad`` (k,) the gradient at the means."""
    cols = np.atleast_2d(np.asarray(cols, dtype=np.float64))
    g = np.asarray(grad, dtype=np.float64).reshape(-1, 1)
    return gamma_error(np.sum(g * (cols - cols.mean(axis=1, keepdims=True)), axis=0))


def variance_error(x, factor: float = 1.0) -> dict:
    """:func:`derived_error` of factor·var(x) = factor(⟨x²⟩ − ⟨x⟩²): gradient factor·(1, −2⟨x⟩) on
    (x², x), i.e. the Γ-method error of the mean of factor·(x − x̄)², windowed on the
    fluctuations' own autocorrelation (χ_φ with factor N). Returns its dict (sem, tau_int,
    window, dof, ...)."""
    x = np.asarray(x, dtype=np.float64).ravel()
    return derived_error(np.stack([x * x, x]), [factor, -2.0 * factor * float(x.mean())])


def time_average(x, discard: int = 0) -> Estimate:
    """Time average of one replica's series with its error (:func:`gamma_error`: Sokal window,
    Wolff's bias correction), n_eff = n / (2 τ_int) and the error's degrees of freedom
    ν = n/(2W + 1) (Madras–Sokal; the error of an error estimated from a window W)."""
    x = np.asarray(x, dtype=np.float64)[discard:]
    g = gamma_error(x)
    n = g["n"]
    if n < 4:
        return Estimate(float(g["mean"]), math.nan, math.nan, "too short")
    return Estimate(float(g["mean"]), float(g["sem"]), float(n / (2.0 * g["tau_int"])),
                    "autocorrelation time", float(g["dof"]))


def student_t_factor(n: int, level: float = 0.682689492) -> float:
    """Factor turning the standard error of a mean of n values into a ``level`` (default 1σ)
    confidence half-width: t_{n−1}((1+level)/2); 1.84 for n = 2, 1.03 for n = 20."""
    return float(_st.t.ppf(0.5 * (1.0 + level), n - 1)) if n >= 2 else math.nan


def combine_replicas(ests, min_scatter: int = MIN_SCATTER_REPLICAS) -> Estimate:
    """One value for a state point from the per-replica Estimates (equal-length runs).

    value: the mean of the finite replica values. err: with fewer than ``min_scatter``
    replicas, the within-replica errors propagated, sqrt(Σ σ_i²)/n (falling back on the
    t-scaled scatter if a within error is missing); from ``min_scatter`` on, the replica scatter
    std/√n times :func:`student_t_factor`. n_eff: summed over replicas.
    """
    ests = [e if isinstance(e, Estimate) else Estimate(*e) for e in ests]
    ok = [e for e in ests if np.isfinite(e.value)]
    n = len(ok)
    if n == 0:
        return Estimate(math.nan, math.nan, math.nan, "no finite replica")
    v = np.array([e.value for e in ok])
    s = np.array([e.err for e in ok], dtype=np.float64)
    ne = np.array([e.n_eff for e in ok], dtype=np.float64)
    n_eff = float(ne.sum()) if np.all(np.isfinite(ne)) else math.nan
    mean = float(v.mean())
    scatter = float(v.std(ddof=1) / math.sqrt(n) * student_t_factor(n)) if n >= 2 else math.nan
    if n >= min_scatter or (not np.all(np.isfinite(s)) and n >= 2):
        return Estimate(mean, scatter, n_eff, f"scatter of {n} replicas × t", float(n - 1))
    within = float(math.sqrt(np.sum(s**2)) / n) if np.all(np.isfinite(s)) else math.nan
    how = ok[0].method if n == 1 else f"within-replica ({n} replicas)"
    dof = satterthwaite_dof(s, [e.dof for e in ok])
    return Estimate(mean, within, n_eff, how, dof)


def satterthwaite_dof(errs, dofs) -> float:
    """Welch–Satterthwaite degrees of freedom of sqrt(Σ σ_i²): (Σσ_i²)² / Σ(σ_i⁴/ν_i)
    (B. L. Welch, Biometrika 34, 28 (1947)). A term with unknown ν (NaN) counts as exact
    (ν = ∞); all unknown → NaN (unknown)."""
    e2 = np.asarray(errs, dtype=np.float64) ** 2
    nu = np.asarray(dofs, dtype=np.float64)
    known = np.isfinite(nu) & (nu > 0)
    if not known.any() or not np.all(np.isfinite(e2)):
        return math.nan
    den = float(np.sum(e2[known] ** 2 / nu[known]))
    return float(e2.sum() ** 2 / den) if den > 0 else math.inf


#: |z| beyond which a single Gaussian comparison "disagrees" (two-sided p = 0.0027)
Z_GAUSS = 3.0


def z_threshold(dof: float = math.inf, looks: int = 1, z_gauss: float = Z_GAUSS) -> float:
    """The |z| threshold of a verdict: the two-sided tail probability p of a Gaussian beyond
    ``z_gauss`` (0.0027 for 3σ), Šidák-corrected for the worst of ``looks`` comparisons,
    p_1 = 1 − (1 − p)^(1/looks) (Z. Šidák, JASA 62, 626 (1967)), turned into the Student-t
    quantile with ``dof`` degrees of freedom (an error known from ν samples is itself
    uncertain, so a z of such an error has t tails). dof NaN or ∞: Gaussian."""
    p = 2.0 * _st.norm.sf(z_gauss)
    p1 = 1.0 - (1.0 - p) ** (1.0 / max(int(looks), 1))
    if dof is None or not np.isfinite(dof) or dof <= 0:
        return float(_st.norm.isf(p1 / 2.0))
    return float(_st.t.isf(p1 / 2.0, dof))


def verdict(z: float, dof: float = math.inf, looks: int = 1) -> str:
    """"agrees" when |z| is within :func:`z_threshold` (dof, looks), else "disagrees"."""
    return "agrees" if abs(z) <= z_threshold(dof, looks) else "disagrees"
