"""Numerical checks of the named results against Euler-Maruyama simulations (theory.sde).

Each check compares a simulated mean (with its standard error from independent particles) with
* the continuous-time result (theory.results), and
* the exact moment of the Euler scheme at the same dt (theory.euler), when it is known.
The difference discrete - continuous is the time-step bias. A check passes when
|sim - discrete| < tol * se (tol = 4), or, with no discrete value, |sim - theory| < tol * se;
and always |sim - theory| < tol * se + |bias|.

Default parameters are the paper's (v0 = 1, Dr = 0.5, mu = 1) with mu k = 1 and J = 2; time steps
0.01 (the paper's) and 0.1 (to make the O(dt) bias visible). Seeds are fixed.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from spvmpi.theory import euler, results, sde

V0, DR, MUK, J_ = 1.0, 0.5, 1.0, 2.0
TOL = 4.0


@dataclasses.dataclass(frozen=True)
class Check:
    result: str      # registry name of the continuous-time result
    label: str       # what was measured (with the time or lag)
    dt: float
    sim: float
    se: float
    theory: float
    discrete: float | None = None
    t: float | None = None       # time or lag of the measurement, when it has one
    params: tuple = ()           # extra model parameters as (name, value) pairs

    @property
    def bias(self) -> float | None:
        return None if self.discrete is None else self.discrete - self.theory

    @property
    def z_theory(self) -> float:
        return (self.sim - self.theory) / self.se if self.se > 0 else math.inf

    @property
    def z_discrete(self) -> float | None:
        if self.discrete is None:
            return None
        return (self.sim - self.discrete) / self.se if self.se > 0 else math.inf

    @property
    def passed(self) -> bool:
        ok_theory = abs(self.sim - self.theory) < TOL * self.se + abs(self.bias or 0.0)
        if self.discrete is not None:
            return ok_theory and abs(self.sim - self.discrete) < TOL * self.se
        return ok_theory

    def row(self) -> dict:
        d = dataclasses.asdict(self)
        d.update(bias=self.bias, z_theory=self.z_theory, z_discrete=self.z_discrete,
                 passed=self.passed)
        return d


def _r(name):
    return results.get(name)


def check_free_abp(n=20000, dt=0.01, seed=11, times=(1.0, 4.0, 20.0)) -> list[Check]:
    """Free ABP from the origin: MSD(t) and <cos(theta(t) - theta(0))>."""
    steps = np.array([int(round(tt / dt)) for tt in times])
    run = sde.tethered(n, V0, DR, 0.0, dt, 0, int(steps.max()), steps, seed, start_at_tether=True)
    msd, se = run.msd()
    corr, cse = run.polarity_correlation()
    disc = euler.tethered_msd_from_tether(0.0, V0, DR, dt, steps)
    out = []
    for i, tt in enumerate(times):
        out.append(Check("abp.msd", f"MSD(t={tt:g})", dt, msd[i], se[i],
                         float(_r("abp.msd").numeric(t=tt)), float(disc[i])))
        # the Gaussian angle increments of the scheme are exact: discrete = continuous
        out.append(Check("abp.polarity_correlation", f"<cos dtheta>(t={tt:g})", dt, corr[i],
                         cse[i], float(_r("abp.polarity_correlation").numeric(t=tt)),
                         float(np.exp(-DR * steps[i] * dt))))
    return out


def check_tethered_transient(n=20000, dt=0.01, seed=12, times=(1.0, 5.0, 30.0)) -> list[Check]:
    """Tethered ABP started at the tether point: <|dr(t)|^2>."""
    steps = np.array([int(round(tt / dt)) for tt in times])
    run = sde.tethered(n, V0, DR, MUK, dt, 0, int(steps.max()), steps, seed, start_at_tether=True)
    m, se = run.msd_from_start_point()
    disc = euler.tethered_msd_from_tether(MUK, V0, DR, dt, steps)
    r = _r("tethered.msd_from_tether")
    return [Check(r.name, f"<|dr|^2>(t={tt:g}) from tether", dt, m[i], se[i],
                  float(r.numeric(t=tt, k=MUK)), float(disc[i])) for i, tt in enumerate(times)]


def check_tethered_stationary(n=20000, dt=0.01, seed=13, t_burn=20.0, t_prod=30.0,
                              lags=(1.0, 5.0, 30.0)) -> list[Check]:
    """Stationary tethered ABP: <|dr|^2>, <|v|^2> (time averages) and the two-time MSD."""
    n_burn, n_prod = int(round(t_burn / dt)), int(round(t_prod / dt))
    steps = np.array([int(round(tt / dt)) for tt in lags])
    run = sde.tethered(n, V0, DR, MUK, dt, n_burn, n_prod, steps, seed)
    vals = {"mu_k": MUK, "v0": V0, "Dr": DR, "dt": dt}
    X_d, _ = [float(e.subs({euler.S.mu: 1, euler.S.k: MUK, euler.S.v0: V0, euler.S.Dr: DR,
                              euler.S.h: dt})) for e in euler.tethered_stationary()]
    v2_d = float(euler.tethered_mean_square_speed().subs(
        {euler.S.mu: 1, euler.S.k: MUK, euler.S.v0: V0, euler.S.Dr: DR, euler.S.h: dt}))
    out = [
        Check("tethered.variance", "<|dr|^2>", dt, *run.mean_se(run.mean_sq["r2"]),
              float(_r("tethered.variance").numeric(k=MUK)), X_d),
        Check("tethered.mean_square_speed", "<|v|^2>", dt, *run.mean_se(run.mean_sq["v2"]),
              float(_r("tethered.mean_square_speed").numeric(k=MUK)), v2_d),
    ]
    m, se = run.msd()
    disc = euler.tethered_msd_stationary(vals["mu_k"], V0, DR, dt, steps)
    r = _r("tethered.msd_stationary")
    out += [Check(r.name, f"MSD(t={tt:g}) stationary", dt, m[i], se[i],
                  float(r.numeric(t=tt, k=MUK)), float(disc[i])) for i, tt in enumerate(lags)]
    return out


def check_flocking_linear(n=20000, dt=0.01, seed=14, vbar=1.0, t_burn=15.0, t_prod=20.0,
                          lags=(0.5, 2.0, 10.0)) -> list[Check]:
    """Linearised flocking solid: <y^2>, <theta^2> and the exact stationary transverse MSD."""
    n_burn, n_prod = int(round(t_burn / dt)), int(round(t_prod / dt))
    steps = np.array([int(round(tt / dt)) for tt in lags])
    run = sde.flocking_linear(n, V0, DR, MUK, J_, vbar, dt, n_burn, n_prod, steps, seed)
    Sd = euler.flocking_stationary_numeric(MUK, J_, V0, vbar, DR, dt)
    p = dict(k=MUK, J=J_, vbar=vbar)
    out = [
        Check("flocking.y2_stationary", f"<y^2> (vbar={vbar:g})", dt,
              *run.mean_se(run.mean_sq["y2"]), float(_r("flocking.y2_stationary").numeric(**p)),
              float(Sd[0, 0])),
        Check("flocking.theta2_stationary", f"<theta^2> (vbar={vbar:g})", dt,
              *run.mean_se(run.mean_sq["theta2"]),
              float(_r("flocking.theta2_stationary").numeric(**p)), float(Sd[1, 1])),
    ]
    m, se = run.msd()
    disc = euler.flocking_msd_stationary(MUK, J_, V0, vbar, DR, dt, steps)
    r = _r("flocking.msd_exact_stationary")
    out += [Check(r.name, f"transverse MSD(t={tt:g}) (vbar={vbar:g})", dt, m[i], se[i],
                  float(r.numeric(complex_values=True, t=tt, **p)), float(disc[i]), t=tt,
                  params=tuple(sorted(p.items())))
            for i, tt in enumerate(lags)]
    return out


def nonlinear_vs_linear(n=4000, dt=0.01, seed=15, Dr=DR, t_burn=15.0, t_prod=25.0) -> dict:
    """Full nonlinear tethered aligning particle (cage moving at vbar = v0) against the linearised
    <y^2> and <theta^2>. Not a pass/fail check of the linear theory: it measures how far the
    linearisation is from the nonlinear model at a given noise (it should approach 1 as Dr -> 0)."""
    o = sde.aligning_nonlinear(n, V0, Dr, MUK, J_, V0, dt, int(round(t_burn / dt)),
                               int(round(t_prod / dt)), seed)
    p = dict(k=MUK, J=J_, vbar=V0, Dr=Dr)
    out = {"Dr": Dr, "J": J_, "mu_k": MUK, "dt": dt}
    for key, name in (("y2", "flocking.y2_stationary"), ("theta2", "flocking.theta2_stationary")):
        m, se = sde.Run.mean_se(o[key])
        th = float(_r(name).numeric(**p))
        out[key] = {"sim": m, "se": se, "linear": th, "ratio": m / th}
    out["cos"] = dict(zip(("sim", "se"), sde.Run.mean_se(o["cos"])))
    return out


def all_checks(fast: bool = False) -> list[Check]:
    """Every check at dt = 0.01 and dt = 0.1 (fast=True: fewer particles, for smoke tests)."""
    n = 4000 if fast else 20000
    out = []
    for dt in (0.01, 0.1):
        out += check_free_abp(n=n, dt=dt)
        out += check_tethered_transient(n=n, dt=dt)
        out += check_tethered_stationary(n=n, dt=dt)
        out += check_flocking_linear(n=n, dt=dt, vbar=1.0)
        out += check_flocking_linear(n=n, dt=dt, vbar=0.9, seed=16)
    return out
