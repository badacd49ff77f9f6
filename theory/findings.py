"""What the derivations conclude about the paper: statements computed from the registry
(theory.results) and the Fokker-Planck solution (theory.selfconsistent), printed by
`spvmpi theory` (all formats) and docs/THEORY.md. Every number below is computed here.

Conventions stated once: a T_eff maps a variance onto a temperature with d degrees of freedom,
k <dr^2> = d k_B T. The paper's printed forms use the total variance (d = 1 for the 2D cage and
for the 1D transverse flock fluctuation alike); per-component equipartition uses d = 2 for the
isotropic cage and d = 1 for the transverse one, which halves T_eff^s and leaves T_eff^f, so the
ratio T_eff^s/T_eff^f differs by a factor 2 between the two readings. Both are printed.
"""
from __future__ import annotations

import functools

import sympy as sp

from spvmpi.theory import results
from spvmpi.theory import symbols as S

#: parameters of the Fokker-Planck statement (paper: v0 = 1, Dr = 0.5; mu k of order 1)
FP_POINTS = dict(v0=1.0, Dr=0.5, mu_k=(1.0, 2.0, 4.0), J=(1.0, 2.0, 4.0, 8.0))


def _tex(expr) -> str:
    return sp.sstr(sp.factor(expr))


def temperature_ratio_readings() -> dict[str, sp.Expr]:
    """T_eff^s/T_eff^f at vbar = v0 in the two readings (total variance; per component)."""
    Ts = results.get("temperature.solid").expr
    Tf = results.get("temperature.flock_deep").expr
    total = sp.factor(sp.simplify((Ts / Tf).subs(S.d, 1)))
    per_component = sp.factor(sp.simplify(Ts.subs(S.d, 2) / Tf.subs(S.d, 1)))
    return {"total variance (paper, d = 1 for both)": total,
            "per-component equipartition (d = 2 cage, d = 1 transverse)": per_component}


def symbolic() -> list[str]:
    """Conclusions that follow from the sympy derivations alone."""
    g = results.get
    red = g("flocking.reduction_parameter").expr.subs(S.vbar, S.v0)
    out = [
        "Tethered cell (SI): the printed long-time limit is the stationary variance "
        f"<|dr|^2> = {_tex(g('tethered.variance').expr)} (MSD from the cage centre); the MSD "
        "between two stationary times, which a simulation measures, plateaus at twice that. "
        f"Printed MSD(t): {g('tethered.msd_stationary').verdict.text()}.",
        "Effective temperatures: the printed T_eff^g, T_eff^s, T_eff^f follow with d = 1 "
        "(k <dr^2> = k_B T), not 2D equipartition; the fitted k scales with d.",
        "T_eff^s/T_eff^f at vbar = v0, both readings: " + "; ".join(
            f"{k}: {_tex(v)}" for k, v in temperature_ratio_readings().items()) + ".",
        "Flocking solid (SI): the exact Lyapunov variance has the main text's denominator "
        "mu k + J(1 - v0/vbar); the SI's (1 - v/v0) agrees only at vbar = v0.",
        f"The SI's first-order reduction needs {_tex(red)} << 1 (J << mu k/4); the stationary "
        "variance is exact regardless.",
        f"Linearisation validity: <theta^2> at vbar = v0 is {_tex(g('flocking.theta2_deep').expr)}, "
        "not << 1 at Dr = 0.5 unless mu k, J >> 0.5.",
        f"Self-consistent flock speed, stiff cage: vbar/v0 = {_tex(g('selfconsistent.stiff_order').expr)}"
        f" = 1 - Dr/(2J) + ...; margin deep in the flock = {_tex(g('selfconsistent.deep_flock_margin').expr)}"
        " (not mu k): T_eff^f exceeds the printed value by "
        f"{_tex(g('selfconsistent.deep_flock_margin').verdict.factor)} even as J -> oo, and the "
        "linear flock has no stationary state for mu k < Dr/2.",
        f"Cage shape: alpha2 = {_tex(g('cage.alpha2').expr)} < 0 for all parameters (ring-like "
        "cage); long-lag displacement alpha2 = half of it. A positive alpha2 in a J = 0 solid "
        "is outside the single-harmonic-cage picture.",
        "J_flock = 1/tau*_cage + Dr is a postulate restated, not derived; its 'agreement' is by "
        "construction and is not evidence.",
        "D0 is not defined in the paper; the free-ABP derivation gives D0 = v0^2/(2 Dr).",
        "Flocking onset of a solid (theory.onset): a rigid tissue flocks at any J > 0 (J_c = 0); "
        f"to first order in the rms caged velocity sigma_w, J_c = {_tex(g('onset.first_correction').expr)} "
        f"(paper: J_flock = Dr; {g('onset.first_correction').verdict.text()}), rising faster than "
        "Dr because sigma_w^2 grows with Dr; with a torque proportional to |v| the rigid tissue is "
        f"the Kuramoto model, J_c = {_tex(g('onset.kuramoto').expr)}.",
    ]
    return out


@functools.lru_cache(maxsize=None)
def _fokker_planck_cached():
    return tuple(fokker_planck())


def fokker_planck(grid=None) -> list[str]:
    """Where a self-consistent flock exists at the paper's v0, Dr (coarse-grid FP solves)."""
    from spvmpi.theory import selfconsistent as sc
    grid = grid or sc.Grid(16, 24)
    p = FP_POINTS
    lines = []
    for mk in p["mu_k"]:
        found, none = [], []
        for J in p["J"]:
            try:
                fl = sc.solve(p["v0"], p["Dr"], mk, J, grid=grid)
                found.append(f"J = {J:g}: vbar/v0 = {fl.order:.2f}")
            except sc.NoFlockingSolution:
                none.append(f"{J:g}")
        txt = f"mu k = {mk:g}: " + ("; ".join(found) if found else "")
        if none:
            txt += ("; " if found else "") + "no self-consistent flock at J = " + ", ".join(none)
        lines.append(txt)
    return ["Self-consistent flock (nonlinear Fokker-Planck, v0 = 1, Dr = 0.5, grid "
            f"{grid.n_xy}^2 x {grid.n_theta}, extrapolated): " + " | ".join(lines) + ". Where no "
            "root exists the caged-cell model the paper linearises has no flocking state, so "
            "T_eff^f = v0^2 Dr/(mu^2 k J) and p_c(J) = p0* - T_eff^f describe no state of that "
            "model there, and a k fitted to p_c(J) is not a cage stiffness."]


def all_findings(with_fokker_planck: bool = True) -> list[str]:
    return symbolic() + (list(_fokker_planck_cached()) if with_fokker_planck else [])
