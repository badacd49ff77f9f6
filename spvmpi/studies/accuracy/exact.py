"""Exact references of part A, taken from the theory package (never typed in by hand).

Closed forms come from the results registry :mod:`spvmpi.theory.results` (derived with sympy
from the stated stochastic equations, see :mod:`spvmpi.theory.abp` and
:mod:`spvmpi.theory.tethered`), evaluated with :meth:`Result.numeric` at μ = 1, k = a (so the
cage rate is μk = a). Units: length √A0, time 1/(μ K_A A0).
"""
from __future__ import annotations

import functools

import numpy as np


def _result(name: str):
    from spvmpi.theory import results

    return results.get(name)


def free_abp_msd(t, v0=1.0, Dr=0.5):
    """MSD of a free active Brownian particle (registry ``abp.msd``), √A0²."""
    return _result("abp.msd").numeric(t=np.asarray(t, dtype=float), v0=v0, Dr=Dr)


def tethered_moment(t, v0=1.0, a=1.0, Dr=0.5):
    """⟨δr²⟩(t) of the tethered active particle started at δr = 0 with a = μk ≠ D_r (registry
    ``tethered.msd_from_tether``); tends to :func:`tethered_stationary`."""
    return _result("tethered.msd_from_tether").numeric(t=np.asarray(t, dtype=float), v0=v0,
                                                        Dr=Dr, mu=1.0, k=a)


def tethered_stationary(v0=1.0, a=1.0, Dr=0.5):
    """Stationary ⟨δr²⟩ = v0²/(μk(μk + D_r)) of the tethered particle (``tethered.variance``)."""
    return float(_result("tethered.variance").numeric(v0=v0, Dr=Dr, mu=1.0, k=a))


@functools.lru_cache(maxsize=None)
def _si_printed_limit():
    import sympy as sp

    from spvmpi.theory import symbols as S
    from spvmpi.theory.calculus import long_time_limit

    expr = long_time_limit(_result("tethered.msd_from_tether").printed[0].expr, S.t)
    return sp.lambdify((S.v0, S.mu, S.k, S.Dr), expr, modules="numpy")


def si_printed_tethered_limit(v0=1.0, a=1.0, Dr=0.5):
    """t → ∞ of the SI's printed MSD(t) (the registry's transcription of it), kept to document
    that it disagrees with the SI's own stationary value."""
    return float(_si_printed_limit()(v0, 1.0, a, Dr))


def relaxation_exact(psi0, J, t):
    """Solution of ∂t ψ = −J sin ψ: ψ(t) = 2 arctan(tan(ψ0/2) e^{−J t}) (|ψ0| < π)."""
    return 2.0 * np.arctan(np.tan(0.5 * psi0) * np.exp(-J * np.asarray(t, dtype=float)))


def scheme_free_msd(n_steps, dt, v0=1.0, Dr=0.5, heun=False):
    """Expectation of the free-particle MSD after n steps *of the scheme itself*. Euler: the
    exact moment recursion of the Euler scheme, :func:`spvmpi.theory.euler.tethered_msd_from_tether`
    at μk = 0. Heun (positions by the trapezoid rule, θ sampled exactly at the steps):
    v0² dt² Σ_jk w_j w_k e^{−D_r dt |j−k|} with the trapezoid weights w on the n+1 points."""
    if not heun:
        from spvmpi.theory.euler import tethered_msd_from_tether

        return float(tethered_msd_from_tether(0.0, v0, Dr, dt, [n_steps])[0])
    w = np.ones(n_steps + 1)
    w[0] = w[-1] = 0.5
    k = np.arange(len(w))
    rho = np.exp(-Dr * dt * np.abs(k[:, None] - k[None, :]))
    return float(v0 * v0 * dt * dt * (w @ rho @ w))
