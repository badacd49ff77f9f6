"""Calibration of the error bars (issue 14): independent short runs of ONE liquid state point,
each analysed alone, must scatter about their mean as their own stated errors say.

24 replicas of N = 16, p0 = 3.9, J = 0.5 (liquid, not flocking), 8000 production steps. For
each replica i and observable x ∈ {φ, q, D_self} the pull is (x_i − x̄)/σ_i with σ_i the error
``spvmpi analyze`` states for that replica alone (blocking for φ and q, the sub-window scatter
for D_self). With calibrated errors a pull is ~N(0, 1 − 1/n); the number of |pull| < 1 is then
Binomial(n, 0.683) and of |pull| < 2 Binomial(n, 0.954). The test accepts counts within three
binomial standard deviations of those means (n = 24: 10 … 23 within 1, >= 20 within 2), which
fails for errors that are wrong by a factor of about 2 either way. The measured fractions are
printed (pytest -s) and stated in docs/ANALYSIS.md.
"""
import math

import numpy as np
import pytest

from jobfiles import write_job
from spvmpi import cli
from spvmpi.analysis.load import iter_tasks
from spvmpi.analysis.pipeline import AnalysisConfig, analyze_task

N_REP = 24
JOB = {"name": "calibration", "n_cells": [16], "p0": [3.9], "J": [0.5], "replicas": N_REP, "seed": 314,
       "dt": 0.01, "equilibration_steps": 1000, "production_steps": 8000, "series_every": 4,
       "observables": ["phi", "q", "msd", "d_self"],
       "frames": {"origin_every": 500, "max_lag": 2000, "per_decade": 6}}


def _band(n, p):
    mean, sd = n * p, math.sqrt(n * p * (1 - p))
    return max(0, math.ceil(mean - 3 * sd)), min(n, math.floor(mean + 3 * sd))


@pytest.fixture(scope="module")
def per_replica(tmp_path_factory):
    root = tmp_path_factory.mktemp("calibration")
    spec = write_job(root / "job.toml", {**JOB, "output": root / "run"})
    assert cli.main(["run", str(spec), "--no-mpi", "--quiet"]) == 0
    cfg = AnalysisConfig(make_figures=False)
    out = {"phi": [], "q": [], "d_self": []}
    for h in iter_tasks(root / "run"):
        sc = analyze_task(h, cfg).scalars
        for k in out:
            out[k].append((sc[k].value, sc[k].err))
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize("name", ["phi", "q", "d_self"])
def test_pulls_are_standard_normal(per_replica, name):
    v, e = per_replica[name].T
    assert v.size == N_REP and np.all(e > 0)
    pulls = (v - v.mean()) / e
    n1, n2 = int(np.sum(np.abs(pulls) < 1)), int(np.sum(np.abs(pulls) < 2))
    lo1, hi1 = _band(N_REP, 0.6827)
    lo2, _ = _band(N_REP, 0.9545)
    print(f"{name}: {n1}/{N_REP} within 1σ, {n2}/{N_REP} within 2σ, pull sd {pulls.std(ddof=1):.2f}")
    assert lo1 <= n1 <= hi1, (name, n1, pulls.round(2))
    assert n2 >= lo2, (name, n2, pulls.round(2))
