"""Moments of a scalar order parameter m(t) for finite-size scaling: ⟨m⟩, ⟨m²⟩, ⟨m⁴⟩, the
susceptibility χ_m = N(⟨m²⟩ − ⟨m⟩²) and the Binder cumulant U_m = 1 − ⟨m⁴⟩/(3⟨m²⟩²), each with a
calibrated error.

m is φ (velocity directions, Model and Methods) or the polarisation P = |Σ_i n_i|/N of the
polarities (Eq. 3; P = |v_cm|/v0 because the forces of Eq. 1 sum to zero). Both are the modulus of
a two-component order parameter, so U_m → 1/3 in a disordered phase (the two components Gaussian:
⟨m⁴⟩ = 2⟨m²⟩²) and → 2/3 in an ordered one (m sharp). For N independent uniform rotors the exact
finite-N values are ⟨P²⟩ = 1/N, ⟨P⁴⟩ = (2N − 1)/N³, hence U_P = 1/3 + 1/(3N)
(:func:`rotor_moments`), the statistics of the polar SPV model at J = 0.

Errors. ⟨m²⟩, ⟨m⁴⟩, χ and U are functions of the means of m, m² and m⁴ and decorrelate as the
fluctuations (m − ⟨m⟩)², m² and m⁴ do, which is more slowly than m near an onset. Each takes the
Γ method of U. Wolff, Comput. Phys. Commun. 156, 143 (2004) (:func:`analysis.stats.derived_error`):
the error of F(⟨m⟩, ⟨m²⟩, ⟨m⁴⟩) is that of the mean of the projected series Σ ∂F/∂a (a_t − ā),
windowed on that series' own autocorrelation (Sokal's window W, Wolff's bias correction), with
ν = n/(2W + 1) degrees of freedom (Madras & Sokal 1988) carried in ``Estimate.dof``. (The former
block jackknife with 8–64 blocks of 20 τ had 7 degrees of freedom at best on short series and
undercovered on them, issue 23; ``n_blocks`` still selects it.) ⟨m⟩ itself takes
:func:`analysis.stats.time_average`. Replicas are combined afterwards by
:func:`analysis.stats.combine_replicas` (replica scatter when there are enough of them).
"""
from __future__ import annotations

import math

import numpy as np

from .stats import Estimate, autocorr_time, derived_error, student_t_factor, time_average

__all__ = ["MOMENT_NAMES", "order_moments", "moment_blocks", "rotor_moments", "binder"]

#: the outputs of :func:`order_moments`, in order
MOMENT_NAMES = ("mean", "m2", "m4", "chi", "binder")

#: block length in units of the slowest τ_int, and the allowed number of blocks
BLOCK_TAUS, MIN_BLOCKS, MAX_BLOCKS = 20.0, 8, 64


def binder(m2, m4):
    """U = 1 − ⟨m⁴⟩/(3⟨m²⟩²) (array-in, array-out)."""
    m2 = np.asarray(m2, dtype=np.float64)
    return 1.0 - np.asarray(m4, dtype=np.float64) / (3.0 * m2 * m2)


def rotor_moments(n_cells: int) -> dict:
    """Exact moments of P = |Σ_i n_i|/N for N independent uniform unit vectors in 2-D:
    ⟨P²⟩ = 1/N, ⟨P⁴⟩ = (2N² − N)/N⁴ (|S|⁴ summed over index quadruples: N terms i=j=k=l and
    2N(N−1) pairings), U_P = 1/3 + 1/(3N). The polar SPV model at J = 0 (Eq. 3) is such rotors."""
    n = float(n_cells)
    m2, m4 = 1.0 / n, (2.0 * n * n - n) / n**4
    return dict(m2=m2, m4=m4, binder=float(binder(m2, m4)))


def moment_blocks(m) -> tuple[int, float]:
    """(number of jackknife blocks, τ) for the moments of ``m``: τ is the largest τ_int (samples)
    of m, (m − ⟨m⟩)², m² and m⁴; blocks are BLOCK_TAUS × τ long, their number clipped to
    [MIN_BLOCKS, MAX_BLOCKS] (and to the length)."""
    m = np.asarray(m, dtype=np.float64)
    taus = [autocorr_time(y) for y in (m, (m - m.mean()) ** 2, m * m, m**4)]
    tau = max([t for t in taus if np.isfinite(t)] + [0.5])
    nb = int(min(np.clip(m.size // max(BLOCK_TAUS * tau, 1.0), MIN_BLOCKS, MAX_BLOCKS), m.size))
    return nb, float(tau)


def _stats(s1, s2, s4, n, n_cells):
    """(⟨m²⟩, ⟨m⁴⟩, χ, U) from the sums of m, m², m⁴ over n samples (arrays broadcast)."""
    m1, m2, m4 = s1 / n, s2 / n, s4 / n
    return m2, m4, n_cells * (m2 - m1 * m1), binder(m2, m4)


def order_moments(m, n_cells: int, n_blocks: int | None = None) -> dict[str, Estimate]:
    """The moments of one order-parameter series (module docstring).

    Parameters
    ----------
    m : float array (n_s,)
        Equally spaced samples of the order parameter (dimensionless, ∈ [0, 1]).
    n_cells : int
        N (the factor of χ_m).
    n_blocks : int, optional
        If given, a delete-one block jackknife over that many blocks instead of the Γ method.

    Returns
    -------
    {"mean", "m2", "m4", "chi", "binder"} → :class:`analysis.stats.Estimate`; n_eff of a
    non-linear statistic is n_s/(2τ) with τ of its projected series, ``dof`` its error's
    degrees of freedom; NaN for a series shorter than 4 samples.
    """
    m = np.asarray(m, dtype=np.float64).ravel()
    n = m.size
    mean = time_average(m)
    if n < 4:
        nan = Estimate(math.nan, math.nan, math.nan, "too short")
        return dict(mean=mean, m2=nan, m4=nan, chi=nan, binder=nan)
    if n_blocks is None:
        return _gamma_moments(m, n_cells, mean)
    nb, tau = moment_blocks(m)
    nb = int(min(n_blocks, n))
    edges = np.linspace(0, n, nb + 1).astype(int)
    cols = np.stack([m, m * m, m**4])
    sums = np.add.reduceat(cols, edges[:-1], axis=1)  # (3, nb)
    counts = np.diff(edges).astype(np.float64)
    tot = sums.sum(axis=1)
    full = _stats(*tot, n, n_cells)
    loo = _stats(*(tot[:, None] - sums), n - counts, n_cells)
    fac = math.sqrt((nb - 1) / nb) * student_t_factor(nb)
    n_eff = n / (2.0 * tau)
    how = f"block jackknife ({nb} blocks) × t"
    out = {"mean": mean}
    for name, f, lo in zip(("m2", "m4", "chi", "binder"), full, loo):
        err = fac * float(np.sqrt(np.sum((lo - lo.mean()) ** 2)))
        out[name] = Estimate(float(f), err, n_eff, how, float(nb - 1))
    return out


def _gamma_moments(m, n_cells: int, mean: Estimate) -> dict[str, Estimate]:
    """The Γ-method errors of the module docstring: gradients of ⟨m²⟩, ⟨m⁴⟩, χ = N(a2 − a1²)
    and U = 1 − a4/(3 a2²) with respect to the means (a1, a2, a4) of (m, m², m⁴)."""
    cols = np.stack([m, m * m, m**4])
    a1, a2, a4 = cols.mean(axis=1)
    full = _stats(a1, a2, a4, 1.0, n_cells)
    grads = ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (-2.0 * n_cells * a1, float(n_cells), 0.0),
             (0.0, 2.0 * a4 / (3.0 * a2**3), -1.0 / (3.0 * a2 * a2)))
    out = {"mean": mean}
    for name, f, g in zip(("m2", "m4", "chi", "binder"), full, grads):
        r = derived_error(cols, g)
        out[name] = Estimate(float(f), float(r["sem"]), m.size / (2.0 * r["tau_int"]),
                             f"Γ method (window {r['window']})", float(r["dof"]))
    return out
