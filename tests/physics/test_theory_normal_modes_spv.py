"""The normal-mode prediction of the J = 0 MSD plateau (theory.normal_modes, no fitted
parameter) against the SPV engine started from the same relaxed configuration.

N = 36, p0 = 3.0 (deep in the solid), v0 = 0.05 (linear regime), Dr = 0.5, dt = 0.01, 8
replicas (seeds 1..8) of t_prod = 200 after t_burn = 20. Tolerance: 4 standard errors over
replicas plus the Euler-scheme bias of the mode sum at dt = 0.01 (theory.euler per mode). A
wrong factor 2 (per-component intensity 1/2) or a sign in the Hessian fails by > 20 se.
"""
import dataclasses

import numpy as np
import pytest

from spvmpi.engine.params import ModelParams
from spvmpi.engine.tissue import Tissue
from spvmpi.studies import normal_modes as study
from spvmpi.theory import normal_modes as nm


def test_msd_plateau_and_variance_match_mode_sums():
    t = Tissue.random(36, seed=3)
    p = ModelParams(p0=3.0, v0=0.05, Dr=0.5)
    study.relax(t, dataclasses.replace(p, v0=0.0))
    pred = study.predict(t, p)
    sums = nm.mode_sums(pred.eigenvalues[2:], 36, p.v0, p.Dr, p.mu, dt=0.01)
    runs = [study.simulate(t, p, seed=s, lags=(50.0,)) for s in range(1, 9)]
    msd = np.array([r["msd"][0] for r in runs])
    var = np.array([r["variance"] for r in runs])
    se_m, se_v = msd.std(ddof=1) / np.sqrt(8), var.std(ddof=1) / np.sqrt(8)
    bias = abs(sums["plateau_euler"] - sums["plateau"])
    assert abs(msd.mean() - pred.msd([50.0])[0]) < 4 * se_m + bias
    assert abs(var.mean() - sums["variance_euler"]) < 4 * se_v
    assert abs(msd.mean() - 2 * pred.plateau) > 20 * se_m  # a factor 2 would be resolved
    assert pred.mu_k_eff == pytest.approx(nm.mu_k_effective(pred.plateau, p.v0, p.Dr, p.mu))
