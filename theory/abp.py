"""Free active Brownian particle in 2D (no tissue forces, no alignment).

Model (units: length sqrt(A0), time 1/(mu K_A A0)):
    dr = v0 n(theta) dt,   dtheta = sqrt(2 Dr) dW,   n = (cos theta, sin theta).
This is the gas limit of the SPV model quoted in the main text ("Flocking promotes
solidification", k_B T_eff^g) and the normalisation D0 of D_self (left undefined in the paper).

Derivations:
* polarity correlation <n(t).n(s)> = <cos(theta(t) - theta(s))> = exp(-Dr |t - s|), from the
  Gaussian increment theta(t) - theta(s) ~ N(0, 2 Dr |t - s|);
* MSD(t) = v0^2 int_0^t int_0^t <n(s1).n(s2)> ds1 ds2;
* D0 = lim_{t->oo} MSD(t) / (4 t) (2D Einstein relation, as Bi et al. 2016 normalise D_self).
"""
from __future__ import annotations

import functools

import sympy as sp

from spvmpi.theory import symbols as S
from spvmpi.theory.calculus import integrate_exp, tidy

_x = sp.Symbol("x", real=True)


@functools.lru_cache(maxsize=None)
def polarity_correlation() -> sp.Expr:
    """<cos(theta(t) - theta(0))> = E[cos X], X ~ N(0, 2 Dr t), by direct Gaussian integration."""
    var = 2 * S.Dr * S.t
    pdf = sp.exp(-_x**2 / (2 * var)) / sp.sqrt(2 * sp.pi * var)
    return sp.simplify(sp.integrate(sp.cos(_x) * pdf, (_x, -sp.oo, sp.oo), conds="none"))


@functools.lru_cache(maxsize=None)
def msd() -> sp.Expr:
    """MSD(t) = <[r(t) - r(0)]^2> of the free ABP, any initial angle (isotropic)."""
    corr = polarity_correlation().subs(S.t, S.s1 - S.s2)  # s1 >= s2
    inner = integrate_exp(corr, S.s2, 0, S.s1)
    return tidy(2 * S.v0**2 * integrate_exp(inner, S.s1, 0, S.t))


@functools.lru_cache(maxsize=None)
def diffusivity() -> sp.Expr:
    """D0 = lim MSD/(4t) = v0^2/(2 Dr)."""
    return sp.simplify(sp.limit(msd() / (4 * S.t), S.t, sp.oo))


def moment_residuals() -> dict[str, sp.Expr]:
    """Residuals (should simplify to 0) of the Ito moment equations that the derived MSD must
    satisfy: with m1 = <r^2>, m2 = <r.n>,  m1' = 2 v0 m2,  m2' = v0 - Dr m2,  m1(0) = m2(0) = 0;
    and for c = <cos dtheta>: c' = -Dr c, c(0) = 1."""
    m1 = msd()
    m2 = sp.diff(m1, S.t) / (2 * S.v0)
    c = polarity_correlation()
    return {
        "m2 equation": sp.simplify(sp.diff(m2, S.t) - S.v0 + S.Dr * m2),
        "m1(0)": sp.simplify(m1.subs(S.t, 0)),
        "m2(0)": sp.simplify(m2.subs(S.t, 0)),
        "c equation": sp.simplify(sp.diff(c, S.t) + S.Dr * c),
        "c(0) - 1": sp.simplify(c.subs(S.t, 0) - 1),
    }


def limit_checks() -> dict[str, sp.Expr]:
    """Residuals of the short- and long-time limits: ballistic MSD ~ v0^2 t^2 for Dr t << 1,
    diffusive MSD ~ 4 D0 t - 2 v0^2/Dr^2 for Dr t >> 1."""
    m = msd()
    return {
        "ballistic": sp.simplify(sp.limit(m / S.t**2, S.t, 0) - S.v0**2),
        "diffusive slope": sp.simplify(sp.limit(sp.diff(m, S.t), S.t, sp.oo) - 4 * diffusivity()),
        "diffusive offset": sp.simplify(sp.limit(m - 4 * diffusivity() * S.t, S.t, sp.oo)
                                        + 2 * S.v0**2 / S.Dr**2),
    }


@functools.lru_cache(maxsize=None)
def angular_msd() -> sp.Expr:
    """<[theta(t) - theta(0)]^2> at J = 0: the variance of the Wiener integral,
    int_0^t int_0^t 2 Dr delta(s1 - s2) ds1 ds2 = int_0^t 2 Dr ds."""
    return integrate_exp(2 * S.Dr, S.s1, 0, S.t)


def declare():
    """The registry entries of this module (theory.results)."""
    from spvmpi.theory import printed as P
    from spvmpi.theory.result import Printed, Result
    t, v0, Dr = S.t, S.v0, S.Dr
    common = dict(model=P.ABP_MODEL, defaults=P.DEFAULTS)
    return (
        Result(name="abp.msd", title="MSD of a free active Brownian particle in 2D", expr=msd(),
               assumptions=("any start; isotropic random theta(0)", "exact (no linearisation)"),
               printed=(Printed("project notes / standard result (not printed in the paper)",
                                (2 * v0**2 / Dr**2) * (Dr * t - 1 + sp.exp(-Dr * t))),),
               variable=t, checks=("abp.moment_residuals", "abp.limit_checks"), **common),
        Result(name="abp.polarity_correlation", title="<cos(theta(t) - theta(0))>",
               expr=polarity_correlation(), assumptions=("exact; Gaussian angle increments",),
               printed=(Printed("project notes / standard result", sp.exp(-Dr * t)),),
               variable=t, checks=("abp.moment_residuals",), **common),
        Result(name="abp.angular_msd", title="MSD_theta(t) at J = 0", expr=angular_msd(),
               assumptions=("J = 0: free rotational diffusion",),
               printed=(Printed("MT, angular MSD paragraph: MSD_theta = 2 Dr t", 2 * Dr * t),),
               variable=t, **common),
        Result(name="abp.D0", title="free-cell diffusivity D0 = lim MSD/(4t)",
               expr=diffusivity(), assumptions=("long-time limit; 2D Einstein relation MSD = 4 D t",),
               note="The paper normalises D_self by D0 without defining it; Bi et al. 2016 use "
                    "this v0^2/(2 Dr).", checks=("abp.limit_checks",), **common),
    )
