"""Isotropic tethered (caged) active particle: the J = 0 solid of the SI.

Model, SI "Mean square displacement in the solid phases", eq. (j0), with gamma = mu k the cage
relaxation rate (units 1/(mu K_A A0)):
    d(dr)/dt = v0 n(theta) - mu k dr,   dtheta = sqrt(2 Dr) dW.
The cell velocity is v = v0 n - mu k dr (used for the mean-square speed).

Derivations (Green's function dr(t) = dr(0) e^{-gamma t} + v0 int e^{-gamma (t-s)} n(s) ds and the
polarity correlation exp(-Dr|s1-s2|) of theory.abp):
* msd_from_tether: <dr(t)^2> with dr(0) = 0, uniformly random theta(0) (a transient);
* variance: the stationary <dr^2> (t -> oo of the above);
* correlation: stationary C(t) = <dr(t).dr(0)>, using the Markov property
  E[n(s) | past] = e^{-Dr s} n(0), so C(t) = e^{-gamma t} <dr^2> + v0 int_0^t e^{-gamma (t-s)}
  e^{-Dr s} <n.dr> ds with <n.dr> = v0/(gamma + Dr);
* msd_stationary: <[dr(t) - dr(0)]^2> between two stationary times = 2 (<dr^2> - C(t));
* mean_square_speed: stationary <|v|^2> = v0^2 - 2 gamma v0 <n.dr> + gamma^2 <dr^2>.
The generic case gamma != Dr is assumed; gamma = Dr is the continuous limit.
"""
from __future__ import annotations

import functools

import sympy as sp

from spvmpi.theory import abp
from spvmpi.theory import symbols as S
from spvmpi.theory.calculus import integrate_exp, long_time_limit, tidy

GAMMA = S.mu * S.k  # cage relaxation rate mu k


@functools.lru_cache(maxsize=None)
def msd_from_tether() -> sp.Expr:
    """<|dr(t)|^2> for dr(0) = 0 and random theta(0): v0^2 int int e^{-g(2t-s1-s2)} e^{-Dr|s1-s2|}."""
    corr = abp.polarity_correlation().subs(S.t, S.s1 - S.s2)  # s1 >= s2
    green = sp.exp(-GAMMA * (S.t - S.s1)) * sp.exp(-GAMMA * (S.t - S.s2))
    inner = integrate_exp(green * corr, S.s2, 0, S.s1)
    return tidy(2 * S.v0**2 * integrate_exp(inner, S.s1, 0, S.t))


@functools.lru_cache(maxsize=None)
def variance() -> sp.Expr:
    """Stationary <|dr|^2> = v0^2 / (mu k (mu k + Dr))."""
    return long_time_limit(msd_from_tether(), S.t)


@functools.lru_cache(maxsize=None)
def polarity_displacement() -> sp.Expr:
    """Stationary <n.dr> = v0 int_0^oo e^{-(gamma + Dr) u} du."""
    return sp.factor(S.v0 * integrate_exp(sp.exp(-(GAMMA + S.Dr) * S.u), S.u, 0, sp.oo))


@functools.lru_cache(maxsize=None)
def correlation() -> sp.Expr:
    """Stationary C(t) = <dr(t).dr(0)>, t >= 0."""
    drive = S.v0 * sp.exp(-GAMMA * (S.t - S.s1)) * sp.exp(-S.Dr * S.s1) * polarity_displacement()
    return tidy(sp.exp(-GAMMA * S.t) * variance() + integrate_exp(drive, S.s1, 0, S.t))


@functools.lru_cache(maxsize=None)
def msd_stationary() -> sp.Expr:
    """<|dr(t) - dr(0)|^2> between two stationary times."""
    return tidy(2 * (variance() - correlation()))


@functools.lru_cache(maxsize=None)
def msd_stationary_plateau() -> sp.Expr:
    """t -> oo of the stationary MSD: 2 <dr^2>."""
    return long_time_limit(msd_stationary(), S.t)


@functools.lru_cache(maxsize=None)
def mean_square_speed() -> sp.Expr:
    """Stationary <|v|^2> of v = v0 n - mu k dr: v0^2 Dr/(mu k + Dr)."""
    expr = S.v0**2 - 2 * GAMMA * S.v0 * polarity_displacement() + GAMMA**2 * variance()
    return sp.factor(sp.simplify(expr))


def moment_residuals() -> dict[str, sp.Expr]:
    """Residuals (all should be 0) of the Ito moment equations of the model.

    Transient from the tether point, m1 = <dr^2>, m2 = <dr.n>:
        m1' = 2 v0 m2 - 2 g m1,   m2' = v0 - (g + Dr) m2,   m1(0) = m2(0) = 0.
    Stationary correlation: C' = -g C + v0 <n(t).dr(0)> with <n(t).dr(0)> = e^{-Dr t} <n.dr>.
    Stationary second moments: 0 = 2 v0 <n.dr> - 2 g <dr^2>,  0 = v0 - (g + Dr) <n.dr>.
    """
    g = GAMMA
    m1 = msd_from_tether()
    m2 = (sp.diff(m1, S.t) + 2 * g * m1) / (2 * S.v0)
    C = correlation()
    var, nd = variance(), polarity_displacement()
    return {
        "m2 equation": sp.simplify(sp.diff(m2, S.t) - S.v0 + (g + S.Dr) * m2),
        "m1(0)": sp.simplify(m1.subs(S.t, 0)),
        "m2(0)": sp.simplify(m2.subs(S.t, 0)),
        "C equation": sp.simplify(sp.diff(C, S.t) + g * C - S.v0 * sp.exp(-S.Dr * S.t) * nd),
        "C(0) - variance": sp.simplify(C.subs(S.t, 0) - var),
        "stationary <dr^2>": sp.simplify(2 * S.v0 * nd - 2 * g * var),
        "stationary <n.dr>": sp.simplify(S.v0 - (g + S.Dr) * nd),
    }


def limit_checks() -> dict[str, sp.Expr]:
    """Residuals (all 0) of the limits:
    * k -> 0 of the transient MSD is the free-ABP MSD (theory.abp);
    * the transient MSD is ballistic v0^2 t^2 at short times (the cell starts at speed v0);
    * the stationary MSD is ballistic with the stationary <|v|^2> (not v0^2) at short times;
    * the stationary MSD tends to 2 <dr^2>;
    * Dr -> oo: the variance vanishes like v0^2/(mu k Dr) (white-noise limit with D0 = v0^2/(2Dr),
      i.e. the passive result <dr^2> = 2 D0/(mu k) in 2D);
    * Dr -> 0: the particle sits at |dr| = v0/(mu k);
    * k -> 0: the mean-square speed is v0^2.
    """
    return {
        "k -> 0 transient == free ABP": sp.simplify(
            sp.limit(msd_from_tether(), S.k, 0) - abp.msd()),
        "transient ballistic": sp.simplify(sp.limit(msd_from_tether() / S.t**2, S.t, 0) - S.v0**2),
        "stationary ballistic with <v^2>": sp.simplify(
            sp.limit(msd_stationary() / S.t**2, S.t, 0) - mean_square_speed()),
        "plateau - 2 variance": sp.simplify(msd_stationary_plateau() - 2 * variance()),
        "white-noise limit": sp.simplify(
            sp.limit(variance() * S.Dr, S.Dr, sp.oo) - 2 * abp.diffusivity() * S.Dr / GAMMA),
        "Dr -> 0: variance -> (v0/mu k)^2": sp.simplify(
            sp.limit(variance(), S.Dr, 0) - (S.v0 / GAMMA)**2),
        "k -> 0: speed^2 -> v0^2": sp.simplify(sp.limit(mean_square_speed(), S.k, 0) - S.v0**2),
    }


def declare():
    """The registry entries of this module (theory.results)."""
    from spvmpi.theory import printed as P
    from spvmpi.theory.result import Printed, Result
    common = dict(model=P.TETHER_MODEL, defaults=P.DEFAULTS)
    checks = ("tethered.moment_residuals", "tethered.limit_checks")
    msd_printed = (Printed("SI-MSD printed MSD(t)", P.SI_TETHER_MSD),)
    limit_printed = (Printed("SI-MSD long-time limit of MSD(t); MT-solid lim MSD",
                             P.SI_TETHER_LIMIT),)
    return (
        Result(name="tethered.variance", title="stationary <|dr|^2> of the caged cell",
               expr=variance(), assumptions=("stationary state", "exact (linear model)",
                                             "generic mu k != Dr"),
               printed=limit_printed, checks=checks,
               note="The printed 'long-time MSD' equals the stationary variance, i.e. the MSD "
                    "measured from the tether point, not the MSD between two stationary times.",
               **common),
        Result(name="tethered.msd_from_tether",
               title="MSD from the tether point, <|dr(t)|^2>, dr(0) = 0", expr=msd_from_tether(),
               assumptions=("transient: dr(0) = 0, uniformly random theta(0)", "exact"),
               printed=msd_printed, variable=S.t, checks=checks, **common),
        Result(name="tethered.msd_stationary",
               title="MSD <|dr(t) - dr(0)|^2> between stationary times", expr=msd_stationary(),
               assumptions=("stationary state", "exact"), printed=msd_printed, variable=S.t,
               checks=checks,
               note="The printed MSD(t) has this time dependence but the prefactor v0^2/(2 mu k) "
                    "instead of 2 v0^2/(mu k Dr), which is not even dimensionally a length^2.",
               **common),
        Result(name="tethered.msd_stationary_plateau", title="plateau of the stationary MSD",
               expr=msd_stationary_plateau(), assumptions=("stationary state, t -> oo",),
               printed=(Printed("SI-MSD long-time limit; MT-solid lim MSD", P.SI_TETHER_LIMIT),),
               checks=checks, **common),
        Result(name="tethered.correlation", title="stationary <dr(t).dr(0)>", expr=correlation(),
               assumptions=("stationary state",), variable=S.t, checks=checks, **common),
        Result(name="tethered.mean_square_speed", title="stationary <|v|^2>, v = v0 n - mu k dr",
               expr=mean_square_speed(), assumptions=("stationary state",), checks=checks,
               **common),
    )
