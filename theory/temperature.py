"""Effective temperatures of the reduced models (main text, "Flocking promotes solidification").

The paper maps fluctuations onto a temperature by comparison with passive Brownian particles.
The mapping needs a convention, kept explicit here as the symbol d (theory.symbols.d):
* diffusion: a free passive particle has MSD(t) -> 2 d mu k_B T t, so k_B T = lim MSD/(2 d mu t);
* a passive particle in a harmonic cage of stiffness k has k <dr^2> = d k_B T.
d = 2 is equipartition in two dimensions; the paper's printed forms correspond to d = 1 (it quotes
<dr^2>_th = k_B T/k for the tethered Brownian particle), which the verdicts demonstrate.
Variances are the stationary <dr^2> (equal to the long-time MSD measured from the tether point),
not the plateau of the MSD between two stationary times, which is twice as large.
Units: energy K_A A0^2 (k_B T in units where mu K_A A0 is the inverse time).
"""
from __future__ import annotations

import sympy as sp

from spvmpi.theory import abp, flocking, tethered
from spvmpi.theory import symbols as S
from spvmpi.theory.calculus import long_time_limit


def passive_cage_variance(dim: int = 2) -> sp.Expr:
    """Stationary <|dr|^2> of a passive Brownian particle in a harmonic cage in `dim` dimensions,
    d(dr) = -mu k dr dt + sqrt(2 mu k_B T) dW per component (Einstein D = mu k_B T):
    per component 2 mu k_B T int_0^oo e^{-2 mu k u} du = k_B T/k. This is the reference the paper
    compares with ("<[Delta r]^2>_th = k_B T/k"), which is the one-component (dim = 1) value."""
    from spvmpi.theory.calculus import integrate_exp
    per = 2 * S.mu * S.kT * integrate_exp(sp.exp(-2 * S.mu * S.k * S.u), S.u, 0, sp.oo)
    return sp.factor(dim * per)


def from_diffusion(msd: sp.Expr) -> sp.Expr:
    """k_B T = lim_{t->oo} MSD(t) / (2 d mu t)."""
    return sp.factor(long_time_limit(sp.diff(msd, S.t), S.t) / (2 * S.d * S.mu))


def from_cage(variance: sp.Expr) -> sp.Expr:
    """k_B T = k <dr^2> / d."""
    return sp.factor(S.k * variance / S.d)


def gas() -> sp.Expr:
    """k_B T_eff^g of the free ABP from its diffusivity: v0^2/(d mu Dr)."""
    return from_diffusion(abp.msd())


def solid() -> sp.Expr:
    """k_B T_eff^s of the J = 0 tethered ABP from its stationary variance."""
    return from_cage(tethered.variance())


def flock() -> sp.Expr:
    """k_B T_eff^f of a flocking solid cell from its transverse stationary variance (the
    longitudinal fluctuation is not driven at linear order, SI eq. (eq:x)), general vbar."""
    return from_cage(flocking.y2_stationary())


def flock_deep() -> sp.Expr:
    """T_eff^f deep in the flock, vbar -> v0 (the paper's approximation)."""
    return sp.factor(flock().subs(S.vbar, S.v0))


def declare():
    """The registry entries of this module (theory.results)."""
    from spvmpi.theory import printed as P
    from spvmpi.theory.result import Printed, Result
    D = P.DEFAULTS
    return (
        Result(name="temperature.passive_cage_variance",
               title="<|dr|^2> of a passive Brownian particle in a 2D harmonic cage",
               expr=passive_cage_variance(2),
               model="d(dr) = -mu k dr dt + sqrt(2 mu k_B T) dW (2D)",
               assumptions=("stationary state",),
               printed=(Printed("MT-solid: <[Delta r]^2>_th = k_B T/k", S.kT / S.k),), defaults=D,
               note="The printed reference is the one-component value; in 2D equipartition gives "
                    "2 k_B T/k. This is the origin of the convention d = 1 in the printed T_eff."),
        Result(name="temperature.gas", title="k_B T_eff^g from the free-ABP diffusivity",
               expr=gas(), model=P.ABP_MODEL,
               assumptions=("MSD -> 2 d mu k_B T t defines T (convention d)",),
               printed=(Printed("MT-solid: k_B T_eff^g = v0^2/(mu Dr)", P.T_GAS,
                                P.PAPER_CONVENTION),), defaults=D),
        Result(name="temperature.solid", title="k_B T_eff^s of the J = 0 caged cell",
               expr=solid(), model=P.TETHER_MODEL,
               assumptions=("stationary variance", "k <dr^2> = d k_B T (convention d)"),
               printed=(Printed("MT-solid: k_B T_eff^s = v0^2/[mu (mu k + Dr)]", P.T_SOLID,
                                P.PAPER_CONVENTION),), defaults=D),
        Result(name="temperature.flock", title="k_B T_eff^f of a flocking solid cell (general vbar)",
               expr=flock(), model=P.FLOCK_MODEL,
               assumptions=("stationary transverse variance", "linearised about theta = 0",
                            "longitudinal fluctuation undriven at linear order", "k <y^2> = d k_B T"),
               printed=(Printed("MT-solid and SI-MSD: T_eff^f = v0^2 Dr/(mu^2 k J) (vbar ~ v0)",
                                P.T_FLOCK, {"d = 1, vbar = v0": {S.d: 1, S.vbar: S.v0}}),),
               defaults=D, domain=flocking.stability_margin()),
        Result(name="temperature.flock_deep", title="k_B T_eff^f deep in the flock (vbar = v0)",
               expr=flock_deep(), model=P.FLOCK_MODEL,
               assumptions=("as temperature.flock with vbar = v0",),
               printed=(Printed("MT-solid and SI-MSD: T_eff^f = v0^2 Dr/(mu^2 k J)", P.T_FLOCK,
                                P.PAPER_CONVENTION),), defaults=D),
    )
