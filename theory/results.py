"""Registry of named results: every derived expression with its model, assumptions, the paper's
printed forms and the sympy verdicts.

`all_results()` returns them in a fixed order; `get(name)` returns one. The printed forms below
are transcriptions of the paper's equations into the package's symbols (they are what is being
judged); every `expr` comes from a derivation function in the concept modules.

Paper sections: main text "Flocking promotes solidification" (MT-solid), "Flocking requires slow
structural rearrangements" (MT-flock), SI "Mean square displacement in the solid phases" (SI-MSD).
The SI writes "v" in (1 - v/v0); it is read as the flock speed vbar (the only speed besides v0).
"""
from __future__ import annotations

import functools

import sympy as sp

from spvmpi.theory import abp, euler, flocking, polygon, temperature, tethered, transitions
from spvmpi.theory import symbols as S
from spvmpi.theory.result import Printed, Result

t, v0, Dr, mu, k, J, vbar = S.t, S.v0, S.Dr, S.mu, S.k, S.J, S.vbar
g = mu * k
D = dict(S.PAPER_VALUES)

PAPER_CONVENTION = {"d = 1, kappa = 1": {S.d: 1, S.kappa: 1}, "d = 2, kappa = 1": {S.d: 2, S.kappa: 1}}
DEEP_FLOCK = {"vbar = v0": {vbar: v0}}

ABP_MODEL = r"free ABP: dr = v0 n dt, dtheta = sqrt(2 Dr) dW"
TETHER_MODEL = r"tethered ABP (SI eq. j0): d(dr)/dt = v0 n - mu k dr, dtheta = sqrt(2 Dr) dW"
FLOCK_MODEL = (r"linearised flocking solid (SI eqs. y, theta): dy/dt = v0 theta - mu k y, "
               r"dtheta/dt = -J(theta - (dy/dt)/vbar) + eta")

# ---- printed forms (transcriptions) ------------------------------------------------------------
SI_TETHER_MSD = (v0**2 / (2 * g)) * (1 - sp.exp(-g * t) - (g / Dr) * (1 - sp.exp(-Dr * t))) \
    / (1 - (g / Dr)**2)
SI_TETHER_LIMIT = v0**2 / (g * (g + Dr))
SI_DENOM = g + J * (1 - vbar / v0)          # SI: mu k + J (1 - v/v0)
MT_DENOM = g + J * (1 - v0 / vbar)          # main text: mu k + J (1 - v0/vbar)
SI_RATE = J * g / SI_DENOM
SI_Y2 = v0**2 * Dr / (J * g * SI_DENOM)
SI_Y2_T = SI_Y2 * (1 - sp.exp(-SI_RATE * t))
MT_Y2 = v0**2 * Dr / (g * J * MT_DENOM)
T_GAS = v0**2 / (mu * Dr)
T_SOLID = v0**2 / (mu * (g + Dr))
T_FLOCK = v0**2 * Dr / (mu**2 * k * J)


@functools.lru_cache(maxsize=None)
def all_results() -> tuple[Result, ...]:
    """All named results (derived on first call, then cached)."""
    R = []
    add = R.append

    # ---- free ABP ----
    add(Result("abp.msd", "MSD of a free active Brownian particle in 2D", abp.msd(), ABP_MODEL,
               ("any start; isotropic random theta(0)", "exact (no linearisation)"),
               (Printed("project notes / standard result (not printed in the paper)",
                        (2 * v0**2 / Dr**2) * (Dr * t - 1 + sp.exp(-Dr * t))),),
               variable=t, defaults=D))
    add(Result("abp.polarity_correlation", "<cos(theta(t) - theta(0))>",
               abp.polarity_correlation(), ABP_MODEL, ("exact; Gaussian angle increments",),
               (Printed("project notes / standard result", sp.exp(-Dr * t)),), variable=t, defaults=D))
    add(Result("abp.angular_msd", "MSD_theta(t) at J = 0", abp.angular_msd(), ABP_MODEL,
               ("J = 0: free rotational diffusion",),
               (Printed("MT, angular MSD paragraph: MSD_theta = 2 Dr t", 2 * Dr * t),),
               variable=t, defaults=D))
    add(Result("abp.D0", "free-cell diffusivity D0 = lim MSD/(4t)", abp.diffusivity(), ABP_MODEL,
               ("long-time limit; 2D Einstein relation MSD = 4 D t",), (), defaults=D,
               note="The paper normalises D_self by D0 without defining it; Bi et al. 2016 use "
                    "this v0^2/(2 Dr)."))

    # ---- tethered ABP ----
    add(Result("tethered.variance", "stationary <|dr|^2> of the caged cell", tethered.variance(),
               TETHER_MODEL, ("stationary state", "exact (linear model)", "generic mu k != Dr"),
               (Printed("SI-MSD long-time limit of MSD(t); MT-solid lim MSD", SI_TETHER_LIMIT),),
               defaults=D,
               note="The printed 'long-time MSD' equals the stationary variance, i.e. the MSD "
                    "measured from the tether point, not the MSD between two stationary times."))
    add(Result("tethered.msd_from_tether", "MSD from the tether point, <|dr(t)|^2>, dr(0) = 0",
               tethered.msd_from_tether(), TETHER_MODEL,
               ("transient: dr(0) = 0, uniformly random theta(0)", "exact"),
               (Printed("SI-MSD printed MSD(t)", SI_TETHER_MSD),), variable=t, defaults=D))
    add(Result("tethered.msd_stationary", "MSD <|dr(t) - dr(0)|^2> between stationary times",
               tethered.msd_stationary(), TETHER_MODEL, ("stationary state", "exact"),
               (Printed("SI-MSD printed MSD(t)", SI_TETHER_MSD),), variable=t, defaults=D,
               note="The printed MSD(t) has this time dependence but the prefactor v0^2/(2 mu k) "
                    "instead of 2 v0^2/(mu k Dr), which is not even dimensionally a length^2."))
    add(Result("tethered.msd_stationary_plateau", "plateau of the stationary MSD",
               tethered.msd_stationary_plateau(), TETHER_MODEL, ("stationary state, t -> oo",),
               (Printed("SI-MSD long-time limit; MT-solid lim MSD", SI_TETHER_LIMIT),),
               defaults=D))
    add(Result("tethered.correlation", "stationary <dr(t).dr(0)>", tethered.correlation(),
               TETHER_MODEL, ("stationary state",), (), variable=t, defaults=D))
    add(Result("tethered.mean_square_speed", "stationary <|v|^2>, v = v0 n - mu k dr",
               tethered.mean_square_speed(), TETHER_MODEL, ("stationary state",), (), defaults=D))

    # ---- effective temperatures ----
    add(Result("temperature.passive_cage_variance",
               "<|dr|^2> of a passive Brownian particle in a 2D harmonic cage",
               temperature.passive_cage_variance(2),
               "d(dr) = -mu k dr dt + sqrt(2 mu k_B T) dW (2D)", ("stationary state",),
               (Printed("MT-solid: <[Delta r]^2>_th = k_B T/k", S.kT / k),), defaults=D,
               note="The printed reference is the one-component value; in 2D equipartition gives "
                    "2 k_B T/k. This is the origin of the convention d = 1 in the printed T_eff."))
    add(Result("temperature.gas", "k_B T_eff^g from the free-ABP diffusivity", temperature.gas(),
               ABP_MODEL, ("MSD -> 2 d mu k_B T t defines T (convention d)",),
               (Printed("MT-solid: k_B T_eff^g = v0^2/(mu Dr)", T_GAS, PAPER_CONVENTION),),
               defaults=D))
    add(Result("temperature.solid", "k_B T_eff^s of the J = 0 caged cell", temperature.solid(),
               TETHER_MODEL, ("stationary variance", "k <dr^2> = d k_B T (convention d)"),
               (Printed("MT-solid: k_B T_eff^s = v0^2/[mu (mu k + Dr)]", T_SOLID, PAPER_CONVENTION),),
               defaults=D))
    add(Result("temperature.flock", "k_B T_eff^f of a flocking solid cell (general vbar)",
               temperature.flock(), FLOCK_MODEL,
               ("stationary transverse variance", "linearised about theta = 0",
                "longitudinal fluctuation undriven at linear order", "k <y^2> = d k_B T"),
               (Printed("MT-solid and SI-MSD: T_eff^f = v0^2 Dr/(mu^2 k J) (vbar ~ v0)", T_FLOCK,
                        {"d = 1, vbar = v0": {S.d: 1, vbar: v0}}),),
               defaults=D))
    add(Result("temperature.flock_deep", "k_B T_eff^f deep in the flock (vbar = v0)",
               temperature.flock_deep(), FLOCK_MODEL,
               ("as temperature.flock with vbar = v0",),
               (Printed("MT-solid and SI-MSD: T_eff^f = v0^2 Dr/(mu^2 k J)", T_FLOCK,
                        PAPER_CONVENTION),), defaults=D))

    # ---- flocking solid, transverse ----
    lin = ("linearised about theta = 0 (valid if <theta^2> << 1)", "stationary state")
    add(Result("flocking.y2_stationary", "stationary transverse <y^2> (exact Lyapunov solution)",
               flocking.y2_stationary(), FLOCK_MODEL, lin + ("requires stability margin > 0",),
               (Printed("MT-solid: lim MSD = v0^2 Dr/[mu k J (mu k + J(1 - v0/vbar))]", MT_Y2),
                Printed("SI-MSD: lim <y^2> with (1 - v/v0)", SI_Y2, DEEP_FLOCK)),
               defaults=D))
    add(Result("flocking.theta2_stationary", "stationary <theta^2> (linearisation check)",
               flocking.theta2_stationary(), FLOCK_MODEL, lin, (), defaults=D,
               note="Validity of the linearisation: <theta^2> << 1; at vbar = v0 this is "
                    "Dr/J + Dr/(mu k) << 1."))
    add(Result("flocking.theta2_deep", "<theta^2> at vbar = v0",
               sp.expand(flocking.theta2_stationary().subs(vbar, v0)), FLOCK_MODEL, lin, (),
               defaults=D))
    add(Result("flocking.reduced_rate", "relaxation rate lambda of the reduced first-order equation",
               flocking.reduced_rate(), FLOCK_MODEL,
               lin[:1] + ("overdamped reduction: drop y'' (needs reduction parameter << 1)",),
               (Printed("SI-MSD reduced equation, rate J mu k/(mu k + J(1 - v/v0))", SI_RATE,
                        DEEP_FLOCK),), defaults=D,
               note="Exact second-order equation: " + sp.sstr(flocking.second_order_equation())))
    add(Result("flocking.reduced_noise", "noise amplitude of the reduced equation",
               flocking.reduced_noise_amplitude(), FLOCK_MODEL, lin[:1],
               (Printed("SI-MSD reduced equation, v0/(mu k + J(1 - v/v0))", v0 / SI_DENOM,
                        DEEP_FLOCK),), defaults=D))
    add(Result("flocking.reduced_msd_from_zero", "<y(t)^2> of the reduced equation, y(0) = 0",
               flocking.reduced_msd_from_zero(), FLOCK_MODEL,
               lin[:1] + ("transient from y(0) = 0", "overdamped reduction"),
               (Printed("SI-MSD printed <[y(t)]^2>", SI_Y2_T, DEEP_FLOCK),), variable=t, defaults=D))
    add(Result("flocking.reduced_msd_stationary", "<[y(t) - y(0)]^2> of the reduced equation",
               flocking.reduced_msd_stationary(), FLOCK_MODEL,
               lin + ("overdamped reduction",),
               (Printed("SI-MSD printed <[y(t)]^2>", SI_Y2_T, DEEP_FLOCK),), variable=t, defaults=D))
    add(Result("flocking.msd_exact_stationary", "exact transverse stationary MSD (second order)",
               flocking.msd_exact_stationary(), FLOCK_MODEL, lin,
               (Printed("SI-MSD printed <[y(t)]^2>", SI_Y2_T, DEEP_FLOCK),), variable=t, defaults=D,
               note="Two-exponential (or damped oscillating) relaxation with the roots of "
                    "s^2 + (mu k + J(1 - v0/vbar)) s + J mu k; reduces to the reduced-equation MSD "
                    "only when the reduction parameter is small."))
    add(Result("flocking.stability_margin", "-tr A: flock linearly stable iff > 0 (det A = J mu k)",
               flocking.stability_margin(), FLOCK_MODEL, ("linear stability, Routh-Hurwitz 2x2",),
               (), defaults=D,
               note="In a rigidly translating tissue the internal forces cancel, so vbar = "
                    "v0 <cos theta> <= v0 and J(1 - v0/vbar) <= 0 lowers the margin below mu k."))
    add(Result("flocking.critical_vbar", "vbar below which the linearised flock is unstable",
               flocking.critical_vbar(), FLOCK_MODEL, ("linear stability",), (), defaults=D))
    add(Result("flocking.reduction_parameter", "4 J mu k/damping^2 (reduced equation needs << 1)",
               flocking.reduction_parameter(), FLOCK_MODEL, ("overdamped reduction validity",),
               (), defaults=D, note="At vbar = v0 it is 4J/(mu k): the SI's long-time reduction "
                                    "needs J << mu k/4, while the stationary <y^2> is exact anyway."))

    # ---- transition lines ----
    conv = ("Delta E = kappa (p0* - p0)", "melting when Delta E = k_B T_eff (convention d)")
    add(Result("transitions.pc_isotropic", "p_c(v0, J = 0)", transitions.pc_isotropic(),
               TETHER_MODEL, conv,
               (Printed("MT-solid: p_c = p0* - v0^2/[mu(mu k + Dr)]", S.p0s - T_SOLID,
                        PAPER_CONVENTION, offset=S.p0s),), defaults=D))
    add(Result("transitions.pc_flocking", "p_c(v0, J >> Dr)", transitions.pc_flocking(),
               FLOCK_MODEL, conv + ("vbar = v0",),
               (Printed("MT-solid: p_c ~ p0* - v0^2 Dr/(mu^2 k J)", S.p0s - T_FLOCK,
                        PAPER_CONVENTION, offset=S.p0s),), defaults=D))
    add(Result("transitions.pc_flocking_general", "p_c(v0, J) with the full vbar dependence",
               transitions.pc_flocking_general(), FLOCK_MODEL, conv, (), defaults=D))
    add(Result("transitions.Jc", "J_c(v0, p0): flocking solid -> flocking liquid", transitions.Jc(),
               FLOCK_MODEL, conv + ("vbar = v0",),
               (Printed("MT eq. (Jc)", v0**2 * Dr / (mu**2 * k) / (S.p0s - S.p0),
                        PAPER_CONVENTION),), defaults=D))
    heur = ("postulate: flocking iff J exceeds the neighbour-exchange rate 1/tau*_cage + 1/tau_r",
            "tau_r = 1/Dr, tau*_cage = tau_cage - a/v0")
    add(Result("transitions.J_flock", "J_flock(p0) = 1/tau*_cage + Dr", transitions.J_flock(),
               "time-scale argument (not an SDE)", heur,
               (Printed("MT-flock: J_flock = 1/tau*_cage + Dr",
                        1 / (S.tau_cage - S.a_size / v0) + Dr),), defaults=D,
               note="Agreement is by construction: the paper's time-scale postulate is restated, "
                    "not derived from a stochastic model."))
    add(Result("transitions.J_flock_solid", "J_flock deep in the solid (tau_cage -> oo)",
               transitions.J_flock_solid(), "time-scale argument (not an SDE)", heur,
               (Printed("MT-flock and SI: J_flock(p0 << p0*) = Dr", Dr),), defaults=D))
    add(Result("transitions.tau_cage_from_J_flock", "cage lifetime implied by a measured J_flock",
               transitions.tau_cage_from_J_flock(), "time-scale argument (not an SDE)", heur, (),
               defaults=D))

    # ---- geometry ----
    add(Result("polygon.shape_index", "shape index of the unit-area regular n-gon",
               polygon.shape_index(), "regular polygon geometry", ("unit area",),
               (Printed("project notes: 2 sqrt(n tan(pi/n))", 2 * sp.sqrt(S.n * sp.tan(sp.pi / S.n))),),
               note="n = 4, 5, 6: " + ", ".join(
                   f"{float(polygon.shape_index().subs(S.n, m)):.4f}" for m in (4, 5, 6))
               + f"; n -> oo: 2 sqrt(pi) = {float(polygon.circle_limit()):.4f}"))

    # ---- Euler schemes ----
    add(Result("euler.tethered_variance", "stationary <|dr|^2> of the Euler scheme (step dt)",
               euler.tethered_variance(), "Euler scheme of " + TETHER_MODEL,
               ("stationary state of the discrete scheme", "exact in dt"), (), defaults=D))
    add(Result("euler.tethered_variance_bias", "first-order relative bias of the Euler variance",
               euler.first_order_bias(euler.tethered_variance(), tethered.variance()) * S.h,
               "Euler scheme of " + TETHER_MODEL, ("O(dt) term of (discrete/continuous - 1)",), (),
               defaults=D))
    add(Result("euler.tethered_mean_square_speed_bias", "first-order relative bias of Euler <|v|^2>",
               euler.first_order_bias(euler.tethered_mean_square_speed(),
                                      tethered.mean_square_speed()) * S.h,
               "Euler scheme of " + TETHER_MODEL, ("O(dt) term",), (), defaults=D))
    fb = euler.flocking_relative_bias()
    add(Result("euler.flocking_y2_bias", "first-order relative bias of the Euler <y^2>",
               fb[0, 0] * S.h, "Euler scheme of " + FLOCK_MODEL,
               ("O(dt) term, from A S1 + S1 A^T + A S0 A^T = 0",), (), defaults=D))
    add(Result("euler.flocking_theta2_bias", "first-order relative bias of the Euler <theta^2>",
               fb[1, 1] * S.h, "Euler scheme of " + FLOCK_MODEL,
               ("O(dt) term, from A S1 + S1 A^T + A S0 A^T = 0",), (), defaults=D))
    add(Result("euler.ou_variance", "stationary variance of the Euler scheme of an OU process",
               euler.ou_variance(), "dx = -lambda x dt + sqrt(2 D) dW, Euler step h",
               ("stationary state of the discrete scheme", "exact in h"), (), defaults=D,
               note="Relative bias lambda h/(2 - lambda h) = lambda h/2 + O(h^2)."))
    return tuple(R)


def get(name: str) -> Result:
    for r in all_results():
        if r.name == name:
            return r
    raise KeyError(name)


def names() -> tuple[str, ...]:
    return tuple(r.name for r in all_results())
