"""The paper's printed formulas, transcribed into the package's symbols, and the model labels.

These expressions are what the verdicts judge (theory.result.compare); nothing is derived from
them. Paper sections: main text "Flocking promotes solidification" (MT-solid), "Flocking requires
slow structural rearrangements" (MT-flock), SI "Mean square displacement in the solid phases"
(SI-MSD). The SI writes "v" in (1 - v/v0); it is read as the flock speed vbar (the only speed
besides v0). Units: length sqrt(A0), time 1/(mu K_A A0).
"""
from __future__ import annotations

import sympy as sp

from spvmpi.theory import symbols as S

t, v0, Dr, mu, k, J, vbar = S.t, S.v0, S.Dr, S.mu, S.k, S.J, S.vbar
g = mu * k
#: Default numeric values of every result (paper values and the paper's convention d = 1).
DEFAULTS = dict(S.PAPER_VALUES)

#: Re-check conditions: the T_eff convention (d = 1 paper, d = 2 equipartition) and vbar = v0.
PAPER_CONVENTION = {"d = 1, kappa = 1": {S.d: 1, S.kappa: 1}, "d = 2, kappa = 1": {S.d: 2, S.kappa: 1}}
DEEP_FLOCK = {"vbar = v0": {vbar: v0}}

ABP_MODEL = r"free ABP: dr = v0 n dt, dtheta = sqrt(2 Dr) dW"
TETHER_MODEL = r"tethered ABP (SI eq. j0): d(dr)/dt = v0 n - mu k dr, dtheta = sqrt(2 Dr) dW"
FLOCK_MODEL = (r"linearised flocking solid (SI eqs. y, theta): dy/dt = v0 theta - mu k y, "
               r"dtheta/dt = -J(theta - (dy/dt)/vbar) + eta")
TIMESCALE_MODEL = "time-scale argument (not an SDE)"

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
