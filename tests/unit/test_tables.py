"""Tidy tables (spvmpi.results / spvmpi.curves) of a real tiny run."""
import numpy as np
import pytest

pd = pytest.importorskip("pandas")

import spvmpi  # noqa: E402
from spvmpi.analysis.pipeline import AnalysisConfig, analyze_run  # noqa: E402
from spvmpi.ensemble.taskfile import read_task  # noqa: E402
from toolchain_run import make_tiny_run  # noqa: E402

HEADLINE = ("phi", "chi", "q", "energy", "speed", "d_self")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return make_tiny_run(tmp_path_factory.mktemp("tables"))


def test_one_row_per_task_with_headline_observables_and_errors(run):
    df = spvmpi.results(run)
    tasks = sorted(p.stem for p in (run / "tasks").glob("*.h5"))
    assert sorted(df["task_id"]) == tasks and len(df) == 4
    for c in ("N", "p0", "J", "replica", "v0", "Dr", "dt"):
        assert c in df.columns
    for k in HEADLINE:
        assert df[k].notna().all() and df[k + "_err"].notna().all() and (df[k + "_err"] > 0).all()
    # the table's phi is the time mean of the task's own series
    row = df.set_index("task_id").loc[tasks[0]]
    phi = read_task(run / "tasks" / f"{tasks[0]}.h5")["series"]["phi"]
    assert row["phi"] == pytest.approx(phi.mean(), rel=1e-12)
    assert set(df["p0"]) == {3.7, 3.9} and set(df["N"]) == {16}


def test_per_point_from_analysis_json_and_fallback_agree(run, tmp_path):
    fallback = spvmpi.results(run, per="point")
    analyze_run(run, config=AnalysisConfig(make_figures=False, n_boot=20))
    pts = spvmpi.results([run], per="point")
    assert len(pts) == 2 and (pts["n_replicas"] == 2).all() and "phase" in pts.columns
    for k in HEADLINE:
        np.testing.assert_allclose(pts[k], fallback[k], rtol=1e-12)
        assert (pts[k + "_err"] > 0).all()
    # several run folders stack, with the run_dir column telling them apart
    both = spvmpi.results([run, run], per="point")
    assert len(both) == 4 and both["run_dir"].nunique() == 1


def test_curves_long_form(run):
    c = spvmpi.curves(run, "msd", per="task")
    assert set(c.columns) >= {"task_id", "N", "p0", "J", "replica", "lag_steps", "t", "value", "value_err"}
    assert not callable(c.value_err) and (c.value_err == c["value_err"]).all()  # the column
    assert c["task_id"].nunique() == 4
    assert np.allclose(c["t"], c["lag_steps"] * 0.01)
    assert (c["value"] > 0).all()
    p = spvmpi.curves(run, "msd")
    assert set(zip(p["p0"], p["J"])) == {(3.7, 1.0), (3.9, 1.0)}
    with pytest.raises(ValueError, match="observable must be one of"):
        spvmpi.curves(run, "nope")
    with pytest.raises(ValueError, match="per must be"):
        spvmpi.results(run, per="cell")


def test_to_xarray_dims(run):
    # xarray is in the test extra: this test runs (no skip)
    from spvmpi.tables import to_xarray

    ds = to_xarray(spvmpi.curves(run, "msd", per="task"))
    assert set(ds["value"].dims) == {"N", "p0", "J", "replica", "lag_steps"}
    assert set(ds["value_err"].dims) == set(ds["value"].dims)


def test_half_finished_run_warns_about_missing_and_failed_tasks(run, tmp_path, capsys):
    import shutil

    import h5py

    from spvmpi.analysis.pipeline import main as analyze_main

    half = tmp_path / "half"
    shutil.copytree(run, half)
    files = sorted((half / "tasks").glob("*.h5"))
    files[0].unlink()  # never written (pending)
    with h5py.File(files[1], "a") as f:  # failed in the engine
        f.attrs["status"], f.attrs["reason"] = "failed", "SimulationError: test"
    with pytest.warns(RuntimeWarning) as rec:
        df = spvmpi.results(half)
    text = [str(w.message) for w in rec]
    assert len(df) == 2
    assert any("1 of 4 tasks of the job have no task file" in t and files[0].stem in t for t in text)
    assert any("1 of 4 tasks failed" in t and "SimulationError: test" in t for t in text)
    assert analyze_main([str(half), "--no-figures", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.count("spvmpi analyze: warning: ") == 2 and files[0].stem in err and files[1].stem in err
    import warnings

    with warnings.catch_warnings():  # the complete run: no warning
        warnings.simplefilter("error")
        spvmpi.results(run, per="point")
