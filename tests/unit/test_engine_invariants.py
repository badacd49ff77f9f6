"""The one invariant checker (spvmpi.engine.invariants): holds on valid states, and each rule
fails on a state that breaks it."""
import numpy as np
import pytest

import spvmpi
from spvmpi.engine import invariants

P = spvmpi.ModelParams(p0=3.8, J=1.0)


def test_valid_states_pass_every_rule():
    for t in (spvmpi.Tissue.random(64, seed=1), spvmpi.Tissue.random(400, seed=2)):
        inv = invariants.check_invariants(t, P, compare_fresh=True)
        assert not invariants.failed(inv), inv
        assert set(inv) == {"finite", "in box", "ΣA=L²", "A>0", "ΣF=0", "Σz=6N", "Delaunay", "E finite",
                            "= fresh build"}
        assert inv["ΣA=L²"][1] <= invariants.RTOL


def test_a_moved_cell_breaks_the_triangulation_rules():
    t = spvmpi.Tissue.random(64, seed=1)
    t._x[3] += np.array([0.7, 0.4])  # move a cell without repairing the triangulation
    bad = invariants.failed(invariants.check_invariants(t, P, compare_fresh=True))
    assert "Delaunay" in bad and "= fresh build" in bad


def test_non_finite_state_stops_the_check():
    t = spvmpi.Tissue.random(64, seed=1)
    t._x[5, 0] = np.nan
    assert invariants.check_invariants(t, P) == {"finite": (False, None)}


class _Fake:
    """A tissue whose areas or forces are perturbed, to see each sum rule fail at its bound."""

    def __init__(self, t, dA=0.0, dF=0.0):
        self._t, self.dA, self.dF = t, dA, dF

    def __getattr__(self, name):
        return getattr(self._t, name)

    def areas(self):
        a = self._t.areas().copy()
        a[0] += self.dA
        return a

    def forces(self, p):
        f = self._t.forces(p).copy()
        f[0, 0] += self.dF
        return f


@pytest.mark.parametrize("factor,holds", [(0.5, True), (2.0, False)])
def test_sum_rules_fail_just_beyond_their_tolerance(factor, holds):
    t = spvmpi.Tissue.random(100, seed=3)
    L2 = t.box_size ** 2
    inv = invariants.check_invariants(_Fake(t, dA=factor * invariants.RTOL * L2), P)
    assert inv["ΣA=L²"][0] is holds
    fmax = max(1.0, float(np.abs(t.forces(P)).max()))
    inv = invariants.check_invariants(_Fake(t, dF=factor * invariants.RTOL * np.sqrt(100) * fmax), P)
    assert inv["ΣF=0"][0] is holds
