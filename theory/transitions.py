"""Transition lines of the phase diagram from effective temperatures and barrier balance
(main text, "Flocking promotes solidification" and "Flocking requires slow structural
rearrangements").

Assumptions, explicit as symbols:
* energy barriers of T1 transitions Delta E = kappa (p0* - p0) near p0* (kappa = 1 in the paper);
* the solid melts when Delta E equals the effective thermal energy k_B T_eff (theory.temperature,
  with its convention d);
* the flocking threshold compares the alignment rate J with the total rate of neighbour exchange,
  1/tau*_cage + 1/tau_r with tau_r = 1/Dr and tau*_cage = tau_cage - tau_free, tau_free = a/v0.
  This last one is a time-scale postulate of the paper, not derived from a stochastic equation;
  it is restated here so its consequences (solid limit, inversion for tau_cage) can be used.
"""
from __future__ import annotations

import sympy as sp

from spvmpi.theory import symbols as S
from spvmpi.theory import flocking, temperature

_p = sp.Symbol("p_c", positive=True)


def melting_line(T_eff: sp.Expr) -> sp.Expr:
    """p_c solving kappa (p0* - p_c) = k_B T_eff, written as p0* - (shift)."""
    sol = sp.solve(sp.Eq(S.kappa * (S.p0s - _p), T_eff), _p)[0]
    return S.p0s - sp.factor(sp.simplify(S.p0s - sol))


def pc_isotropic() -> sp.Expr:
    """p_c(v0, J = 0) = p0* - T_eff^s/kappa."""
    return (melting_line(temperature.solid()))


def pc_flocking() -> sp.Expr:
    """p_c(v0, J >> Dr) = p0* - T_eff^f(vbar = v0)/kappa."""
    return (melting_line(temperature.flock_deep()))


def pc_flocking_general() -> sp.Expr:
    """p_c with the full vbar dependence of T_eff^f (not printed in the paper)."""
    return (melting_line(temperature.flock()))


def Jc() -> sp.Expr:
    """J_c(v0, p0): the J at which p_c(v0, J >> Dr) = p0."""
    sols = sp.solve(sp.Eq(pc_flocking(), S.p0), S.J)
    return sp.factor(sols[0])


def tau_cage_star() -> sp.Expr:
    """tau*_cage = tau_cage - tau_free with tau_free = a/v0."""
    return S.tau_cage - S.a_size / S.v0


def J_flock() -> sp.Expr:
    """J solving 1/J = 1/(1/tau*_cage + 1/tau_r), tau_r = 1/Dr."""
    tau_r = 1 / S.Dr
    sol = sp.solve(sp.Eq(1 / S.J, 1 / (1 / tau_cage_star() + 1 / tau_r)), S.J)[0]
    return sp.apart(sp.simplify(sol), S.tau_cage)


def J_flock_solid() -> sp.Expr:
    """tau_cage -> oo (deep in the solid): J_flock = Dr."""
    return sp.limit(J_flock(), S.tau_cage, sp.oo)


def tau_cage_from_J_flock() -> sp.Expr:
    """Invert J_flock(p0) for the cage lifetime that the measured threshold implies."""
    return sp.apart(sp.solve(sp.Eq(J_flock(), S.J), S.tau_cage)[0], S.J)


def declare():
    """The registry entries of this module (theory.results)."""
    from spvmpi.theory import printed as P
    from spvmpi.theory.result import Printed, Result
    D = P.DEFAULTS
    conv = ("Delta E = kappa (p0* - p0)", "melting when Delta E = k_B T_eff (convention d)")
    heur = ("postulate: flocking iff J exceeds the neighbour-exchange rate 1/tau*_cage + 1/tau_r",
            "tau_r = 1/Dr, tau*_cage = tau_cage - a/v0")
    postulate = dict(model=P.TIMESCALE_MODEL, assumptions=heur, defaults=D,
                     status="postulate (restated, not derived)")
    return (
        Result(name="transitions.pc_isotropic", title="p_c(v0, J = 0)", expr=pc_isotropic(),
               model=P.TETHER_MODEL, assumptions=conv,
               printed=(Printed("MT-solid: p_c = p0* - v0^2/[mu(mu k + Dr)]", S.p0s - P.T_SOLID,
                                P.PAPER_CONVENTION, offset=S.p0s),), defaults=D),
        Result(name="transitions.pc_flocking", title="p_c(v0, J >> Dr)", expr=pc_flocking(),
               model=P.FLOCK_MODEL, assumptions=conv + ("vbar = v0",),
               printed=(Printed("MT-solid: p_c ~ p0* - v0^2 Dr/(mu^2 k J)", S.p0s - P.T_FLOCK,
                                P.PAPER_CONVENTION, offset=S.p0s),), defaults=D),
        Result(name="transitions.pc_flocking_general",
               title="p_c(v0, J) with the full vbar dependence", expr=pc_flocking_general(),
               model=P.FLOCK_MODEL, assumptions=conv, defaults=D,
               domain=flocking.stability_margin()),
        Result(name="transitions.Jc", title="J_c(v0, p0): flocking solid -> flocking liquid",
               expr=Jc(), model=P.FLOCK_MODEL, assumptions=conv + ("vbar = v0",),
               printed=(Printed("MT eq. (Jc)", S.v0**2 * S.Dr / (S.mu**2 * S.k) / (S.p0s - S.p0),
                                P.PAPER_CONVENTION),), defaults=D),
        Result(name="transitions.J_flock", title="J_flock(p0) = 1/tau*_cage + Dr", expr=J_flock(),
               printed=(Printed("MT-flock: J_flock = 1/tau*_cage + Dr",
                                1 / (S.tau_cage - S.a_size / S.v0) + S.Dr),),
               note="Agreement is by construction: the paper's time-scale postulate is restated, "
                    "not derived from a stochastic model.", **postulate),
        Result(name="transitions.J_flock_solid", title="J_flock deep in the solid (tau_cage -> oo)",
               expr=J_flock_solid(),
               printed=(Printed("MT-flock and SI: J_flock(p0 << p0*) = Dr", S.Dr),), **postulate),
        Result(name="transitions.tau_cage_from_J_flock",
               title="cage lifetime implied by a measured J_flock", expr=tau_cage_from_J_flock(),
               **postulate),
    )
