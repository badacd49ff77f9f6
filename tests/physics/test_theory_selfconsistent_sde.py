"""Fokker-Planck solution of the nonlinear caged aligning cell (theory.selfconsistent) against the
Euler-Maruyama kernel theory.sde.aligning_nonlinear (1000 particles, dt = 0.005, fixed seed).
Tolerance: 4 standard errors of the SDE plus the FP grid-error bound |fine - coarse|, plus the
Euler bias allowance 0.005 (O(dt))."""
import numpy as np
import pytest

from spvmpi.theory import sde
from spvmpi.theory import selfconsistent as sc


@pytest.mark.parametrize("mu_k,J,vbar", [(2.0, 2.0, 0.6), (1.0, 8.0, 0.6)])
def test_fp_matches_sde(mu_k, J, vbar):
    r = sde.aligning_nonlinear(1000, 1.0, 0.5, mu_k, J, vbar, 0.005, 2000, 12000, 7)
    a = sc.averages(1.0, 0.5, mu_k, J, vbar, sc.Grid(24, 32))
    for key, sim in (("cos_theta", r["cos"]), ("y2", r["y2"])):
        se = sim.std(ddof=1) / np.sqrt(sim.size)
        assert abs(sim.mean() - a[key]) < 4 * se + a[key + "_grid_error"] + 0.005, key
