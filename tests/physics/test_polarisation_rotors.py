"""At J = 0 the polarities of the SPV model are N independent Brownian rotors (Eq. 3 without
alignment), whatever the cells do, so the engine's polarisation series must have the exact
rotor moments ⟨P²⟩ = 1/N and U_P = 1/3 + 1/(3N) (analysis.moments.rotor_moments)."""
import numpy as np

import spvmpi
from spvmpi.analysis import moments


def test_polarisation_at_J0_has_the_rotor_moments():
    n = 16
    t = spvmpi.Tissue.random(n, seed=5)
    p = spvmpi.ModelParams(p0=3.8, J=0.0, v0=1.0, Dr=0.5)
    rec = t.advance(p, 120000, dt=0.01, seed=6, series_every=20, series=("polarisation",))
    mo = moments.order_moments(rec["polarisation"], n)
    ex = moments.rotor_moments(n)
    for k in ("m2", "binder"):
        assert abs(mo[k].value - ex[k]) < 3 * mo[k].err, (k, mo[k], ex[k])
    assert mo["binder"].err < 0.03  # a test that can tell U_P from the ordered 2/3
    assert np.all((rec["polarisation"] >= 0) & (rec["polarisation"] <= 1))
