"""The one TissueState schema: Tissue.state() -> TissueState -> stored arrays -> TissueState ->
Tissue.from_state continues bit for bit; the validator refuses broken states by name."""
import dataclasses

import numpy as np
import pytest

import spvmpi
from spvmpi.engine.state import STATE_FIELDS, TissueState
from spvmpi.ensemble import integrity, jobspec

P = spvmpi.ModelParams(p0=3.8, J=1.0)


def _tissue():
    t = spvmpi.Tissue.random(64, seed=5)
    t.advance(P, 200, dt=0.01, seed=1)
    return t


def test_state_is_typed_and_round_trips_through_its_arrays_bit_for_bit():
    t = _tissue()
    st = t.state()
    assert isinstance(st, TissueState) and st.problem() is None
    arrays = st.arrays()
    assert list(arrays) == list(STATE_FIELDS) == list(st)
    for k, (dtype, _) in STATE_FIELDS.items():
        assert np.asarray(arrays[k]).dtype == np.dtype(dtype), k
    back = TissueState.from_arrays({**arrays, "rng_state": "{}"})  # extra keys of a task file ignored
    a, b = spvmpi.Tissue.from_state(st), spvmpi.Tissue.from_state(back)
    ra = a.advance(P, 300, dt=0.01, seed=2, series_every=10, series=("phi", "q"))
    rb = b.advance(P, 300, dt=0.01, seed=2, series_every=10, series=("phi", "q"))
    for k in ra:
        assert np.array_equal(ra[k], rb[k]), k
    for k in STATE_FIELDS:
        assert np.array_equal(a.state()[k], b.state()[k]), k


BREAKS = {
    "non-finite positions or angles": lambda s: dataclasses.replace(s, x=np.where(np.arange(s.x.size).reshape(s.x.shape) == 3, np.nan, s.x)),
    "cell order is not a permutation": lambda s: dataclasses.replace(s, perm=np.zeros_like(s.perm)),
    "triangulation indices outside the cells": lambda s: dataclasses.replace(s, tri=s.tri + np.uint32(64)),
    "neighbour table inconsistent": lambda s: dataclasses.replace(s, nbr=s.nbr[:-1]),
    "bad box size": lambda s: dataclasses.replace(s, box_size=np.float64(-1.0)),
    "state arrays of shape": lambda s: dataclasses.replace(s, theta=s.theta[:-1]),
    "counters of shape": lambda s: dataclasses.replace(s, counters=s.counters[:2]),
}


@pytest.mark.parametrize("why", sorted(BREAKS))
def test_validator_names_what_is_broken_and_from_state_refuses_it(why):
    bad = BREAKS[why](_tissue().state())
    assert why in (bad.problem() or "")
    with pytest.raises(ValueError, match=why):
        spvmpi.Tissue.from_state(bad)


def test_missing_field_and_wrong_step_are_named():
    arrays = dict(_tissue().state().arrays())
    del arrays["perm"]
    with pytest.raises(ValueError, match="missing perm"):
        TissueState.from_arrays(arrays)
    st = _tissue().state()
    assert st.problem(step=int(st.step) + 1).startswith("state step")
    assert st.problem(n_cells=65).startswith("state arrays of shape")


def test_checkpoint_integrity_uses_the_schema():
    """integrity's state check of a checkpoint is TissueState.problem for the task's N and step."""
    spec = jobspec.parse({"n_cells": [64], "p0": 3.8, "J": 1.0, "seed": 1, "production_steps": 10,
                          "output": "x"})
    task = jobspec.expand(spec)[0]
    st = _tissue().state()
    assert integrity._state_problem(st.arrays(), task, int(st.step)) is None
    broken = BREAKS["cell order is not a permutation"](st)
    assert integrity._state_problem(broken.arrays(), task, int(st.step)) == broken.problem()
    arrays = dict(st.arrays())
    del arrays["tri"]
    assert "missing tri" in integrity._state_problem(arrays, task, int(st.step))
