"""The observable registry: one entry makes an observable valid in a job, computed per task and
summarised per state point, with no other edit."""

import h5py
import numpy as np
import pytest

from spvmpi import observables
from spvmpi.analysis.pipeline import AnalysisConfig, analyze_run
from spvmpi.analysis.schedule import frame_schedule
from spvmpi.analysis.stats import time_average
from spvmpi.analysis.synthetic import write_synthetic_run
from spvmpi.engine.series import SERIES
from spvmpi.ensemble import jobspec

JOB = """name = "toy"
n_cells = [16]
p0 = [3.8]
J = [1.0]
dt = 0.01
seed = 1
equilibration_steps = 10
production_steps = 100
series_every = 5
observables = {obs}
output = "out"
"""


def energy_per_cell(task):
    """Toy observable: the time-averaged energy per cell (K_A A0²)."""
    e = time_average(task.series["energy"] / task.N)
    return {"energy_per_cell": e}


@pytest.fixture
def toy():
    observables.register(observables.Observable(
        "energy_per_cell", "K_A A0²", "time-averaged tissue energy per cell",
        series=("energy",), compute=energy_per_cell))
    yield
    observables.unregister("energy_per_cell")


def test_every_entry_needs_known_raw_data_and_computes():
    for o in observables.OBSERVABLES.values():
        assert set(o.series) <= set(SERIES), o.name
        assert set(o.frames) <= set(observables.FRAME_FIELDS), o.name
        assert callable(o.compute_fn()), o.name
    assert len(set(observables.scalar_names())) == len(observables.scalar_names())
    assert {"phi", "chi", "q", "d_self", "tau_cage", "msd_plateau"} <= set(observables.scalar_names())


def test_register_rejects_unknown_data_and_duplicates():
    with pytest.raises(ValueError, match="unknown raw data"):
        observables.register(observables.Observable("x", "1", "x", series=("nope",),
                                                    compute=energy_per_cell))
    with pytest.raises(ValueError, match="already registered"):
        observables.register(observables.OBSERVABLES["phi"])


def test_toy_observable_is_validated_computed_and_summarised(tmp_path, toy):
    p = tmp_path / "job.toml"
    p.write_text(JOB.format(obs='["energy_per_cell"]'))
    spec = jobspec.load(p)  # validated against the registry: accepted, records energy only
    assert spec.series == ("energy",) and spec.frame_fields == ()
    paths = write_synthetic_run(tmp_path / "run", p0s=(3.8,), Js=(1.0,), n_cells=36, replicas=3,
                                frame_steps=frame_schedule(2000, 500, 500, 4), n_series=400,
                                seed=5, with_frames=False)
    p.write_text(JOB.format(obs='["energy_per_cel"]'))
    with pytest.raises(jobspec.JobSpecError, match="energy_per_cell"):
        jobspec.load(p)
    res = analyze_run(tmp_path / "run", config=AnalysisConfig(make_figures=False, n_boot=10))
    (pt,) = res["points"]
    per_task = []
    for path in paths:
        with h5py.File(path) as h:
            per_task.append(np.mean(h["series/energy"][()]) / 36)
    assert pt["energy_per_cell"] == pytest.approx(np.mean(per_task), rel=1e-12)
    assert pt["energy_per_cell_err"] > 0 and pt["energy_per_cell_neff"] > 3
    assert pt["replicas"]["energy_per_cell"] == pytest.approx(per_task, rel=1e-12)
    assert "energy_per_cell" in observables.scalar_names()


def test_undeclared_output_is_an_error(tmp_path, toy):
    from spvmpi.analysis.load import iter_tasks
    from spvmpi.analysis.pipeline import analyze_task

    observables.register(observables.Observable(
        "sloppy", "1", "returns a name it does not declare", series=("energy",),
        compute=lambda t: {"something_else": time_average(t.series["energy"])}))
    try:
        write_synthetic_run(tmp_path / "run", p0s=(3.8,), Js=(1.0,), n_cells=16, replicas=1,
                            n_series=100, with_frames=False)
        (h,) = list(iter_tasks(tmp_path / "run"))
        with pytest.raises(TypeError, match="undeclared output 'something_else'"):
            analyze_task(h, AnalysisConfig(make_figures=False))
    finally:
        observables.unregister("sloppy")
