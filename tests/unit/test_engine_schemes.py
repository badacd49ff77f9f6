"""Adding a scheme is one jitted step function plus one registry entry.

A toy scheme registered here is assembled from the engine's own pieces in the same order as
``euler`` (the split sub-steps, the explicit polarity update, the local move), so it must
reproduce ``euler`` bit for bit through :meth:`Tissue.advance`; the job spec accepts it by name.
"""
import inspect
import zlib

import numpy as np
import pytest
from numba import njit

from spvmpi import ModelParams
from spvmpi.engine import schemes, steps
from spvmpi.engine.kinematics import euler_polarity
from spvmpi.engine.tissue import Tissue
from spvmpi.ensemble import jobspec


@njit(cache=True, error_model="numpy")
def toy_step(m, cells, mesh, w, prm, dt, counts):
    """Euler rebuilt from the pieces: split sub-steps when needed, else polarity then move."""
    if m > 1:
        status = steps.split_positions(m, cells, mesh, w, prm, dt, counts)
        if status == steps.STATUS_NONFINITE:
            return status, False, False
        euler_polarity(cells.theta, w.pol, w.v, w.noise, prm.J, prm.Dr, dt)
        return status, True, False
    euler_polarity(cells.theta, w.pol, w.v, w.noise, prm.J, prm.Dr, dt)
    return steps.move_local(cells, mesh, w, counts)


@pytest.fixture
def toy_scheme(monkeypatch):
    # the registry code is a compile-time constant of the cached step loop. spvmpi.engine.jit
    # recompiles the loop when an engine source changes, but this toy lives outside the engine:
    # derive its code from the toy's own source, so that an edited toy never meets a loop
    # compiled for an older one
    code = 1000 + zlib.crc32(inspect.getsource(toy_step.py_func).encode()) % 1_000_000
    monkeypatch.setitem(schemes.SCHEMES, "toy_euler",
                        schemes.Scheme("toy_euler", code, "euler assembled from its pieces", 1, 2.0))
    monkeypatch.setitem(steps.STEP_FUNCTIONS, code, toy_step)
    return "toy_euler"


#: the smallest job (tests/unit/test_jobspec.py has the full rules)
BASE_JOB = {"name": "toy", "n_cells": 16, "p0": 3.8, "J": 1.0, "seed": 1, "dt": 0.01,
            "replicas": 1, "equilibration_steps": 0, "production_steps": 10, "output": "unused"}


def _run(scheme, split_displacement=0.5):
    t = Tissue.random(64, seed=5)
    rec = t.advance(ModelParams(p0=3.8, J=1.0), 300, rng=np.random.default_rng(6), scheme=scheme,
                    series_every=10, frame_steps=[0, 150], split_displacement=split_displacement)
    return t, rec


def test_toy_scheme_reproduces_euler_bit_for_bit(toy_scheme):
    # a small split_displacement makes some steps split, so both branches of the toy are taken
    for split in (0.5, 0.012):
        a, ra = _run("euler", split)
        b, rb = _run(toy_scheme, split)
        assert np.array_equal(a.unwrapped_positions, b.unwrapped_positions)
        assert np.array_equal(a.theta, b.theta)
        assert a.counters == b.counters
        for k in ra:
            assert np.array_equal(ra[k], rb[k]), k
    assert b.counters["split_steps"] > 0  # the split branch was exercised


def test_job_spec_accepts_a_registered_scheme(toy_scheme):
    assert toy_scheme in jobspec.default_schemes()
    raw = dict(BASE_JOB, scheme=toy_scheme)
    assert jobspec.parse(raw).scheme == toy_scheme
    with pytest.raises(jobspec.JobSpecError, match="scheme"):
        jobspec.parse(dict(BASE_JOB, scheme="no_such_scheme"))


def test_every_registered_scheme_has_a_step_function():
    for s in schemes.SCHEMES.values():
        assert s.code in steps.STEP_FUNCTIONS, s.name
    assert len({s.code for s in schemes.SCHEMES.values()}) == len(schemes.SCHEMES)
