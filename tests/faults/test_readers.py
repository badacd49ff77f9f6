"""Faults against what reads a run folder afterwards (analyze, results, curves, export, status):
the breaks 1-11 of issue 22, each injected on a tiny job (N = 16, at most 120 steps).

Each test names its break. Before the fixes these readers averaged different parameters as
replicas, counted damaged and foreign files, forgot tasks outside the last grid, served stale
tables and crashed on points that print alike; each test checks the behaviour documented in
docs/RELIABILITY.md ("Readers of a run folder").
"""
from __future__ import annotations

import json
import math
import shutil
import warnings

import h5py
import numpy as np
import pytest

from spvmpi import cli
from spvmpi.ensemble import jobspec, runner, simulate, taskfile

pd = pytest.importorskip("pandas")

import spvmpi  # noqa: E402
from spvmpi.analysis.pipeline import AnalysisConfig, analyze_run  # noqa: E402
from test_fault_injection import results as files  # noqa: E402 - every task file's content but timings

CFG = AnalysisConfig(make_figures=False, n_boot=10)


def raw(out, **kw):
    r = {"n_cells": [16], "p0": [3.8], "J": [0.0], "replicas": 2, "seed": 5, "equilibration_steps": 0,
         "production_steps": 60, "segment_steps": 30, "series_every": 4, "observables": ["phi", "q", "speed"],
         "output": str(out)}
    r.update(kw)
    return r


def tiny(out, **kw):
    return jobspec.parse(raw(out, **kw))


def run(spec, **kw):
    return runner.run_job(spec, use_mpi=False, progress=False, install_signals=False, **kw)


def quiet_results(*a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return spvmpi.results(*a, **kw)


# ---- break 1: the init GSD file replaced during a run -------------------------------------
def _init_file(path, seed):
    from spvmpi import ModelParams, Tissue
    from spvmpi.io.gsd import tissue_to_gsd

    t = Tissue.random(16, seed=seed)
    t.advance(ModelParams(p0=3.8, J=1.0), 3, dt=0.01, seed=1)
    return tissue_to_gsd(t, path)


def test_1_init_replaced_during_the_run_stops_it_and_the_rerun_equals_an_unbroken_run(tmp_path, monkeypatch):
    pytest.importorskip("gsd.hoomd")
    init = _init_file(tmp_path / "init.gsd", seed=1)
    original = init.read_bytes()
    _init_file(tmp_path / "other.gsd", seed=2)
    kw = dict(init=str(init), replicas=3)
    ref = tmp_path / "ref"
    assert run(tiny(ref, **kw))["status"] == "complete"
    out = tmp_path / "run"
    spec = tiny(out, **kw)
    real = simulate.run_task
    calls = {"n": 0}

    def swapping(task, *a, **k):  # after the first task, someone replaces the init file
        calls["n"] += 1
        if calls["n"] == 2:
            shutil.copy(tmp_path / "other.gsd", init)
        return real(task, *a, **k)

    monkeypatch.setattr(simulate, "run_task", swapping)
    res = run(spec)
    assert res["status"] == "stopped" and "changed during the run" in res["error"]
    assert len(taskfile.task_files(out)) == 1  # no task started from the new file
    monkeypatch.setattr(simulate, "run_task", real)
    init.write_bytes(original)  # the original is back: the folder resumes to the unbroken result
    assert run(tiny(out, **kw))["status"] == "complete"
    assert files(out) == files(ref)
    assert cli.main(["status", "--verify", str(out)]) == 0


def test_1_init_replaced_is_exit_3_one_line(tmp_path, monkeypatch, capsys):
    pytest.importorskip("gsd.hoomd")
    init = _init_file(tmp_path / "init.gsd", seed=1)
    job = tmp_path / "job.toml"
    job.write_text("\n".join([f'init = "{init}"', 'n_cells = [16]', 'p0 = 3.8', 'J = 0.0', 'seed = 5',
                              'production_steps = 20', 'series_every = 4', f'output = "{tmp_path / "run"}"']))
    spec = jobspec.load(job)
    _init_file(init, seed=2)  # changed after parsing, before the task reads it
    monkeypatch.setattr(jobspec, "load", lambda *a, **k: spec)
    assert cli.main(["run", "--no-mpi", "--quiet", str(job)]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: task N16_p0=3.8_J=0_r0: init: ") \
        and "changed during the run" in err[0]


# ---- break 2: tasks of different model parameters averaged as replicas ------------------
def test_2_points_keyed_by_every_model_parameter(tmp_path):
    out = tmp_path / "run"
    assert run(tiny(out, v0=[0.05, 0.5], replicas=2))["status"] == "complete"
    per_task = spvmpi.results(out)
    res = analyze_run(out, config=CFG)
    assert len(res["points"]) == 2 and all(p["n_replicas"] == 2 for p in res["points"])
    pts = spvmpi.results(out, per="point").set_index("v0")
    assert sorted(pts.index) == [0.05, 0.5]
    for v0, grp in per_task.groupby("v0"):  # each point is the mean of its own replicas
        assert pts.loc[v0, "speed"] == pytest.approx(grp["speed"].mean(), rel=1e-9)
    assert pts.loc[0.05, "speed"] != pts.loc[0.5, "speed"]
    # the same without analysis.json (grouping the task results)
    shutil.rmtree(out / "analysis")
    again = spvmpi.results(out, per="point").set_index("v0")
    np.testing.assert_allclose(again.loc[[0.05, 0.5], "speed"], pts.loc[[0.05, 0.5], "speed"], rtol=1e-12)


def test_2_every_point_key_defines_a_point():
    from spvmpi.analysis.grouping import POINT_KEYS, group_results, point_name
    from spvmpi.analysis.stats import Estimate
    from spvmpi.analysis.task_analysis import TaskResult

    base = dict(task_id="t", N=16, p0=3.8, J=0.0, replica=0, dt=0.01, v0=1.0, Dr=0.5, KA=1.0, KP=1.0,
                A0=1.0, mu=1.0, scheme="euler")
    other = {"N": 25, "p0": 3.9, "J": 1.0, "v0": 0.5, "Dr": 0.25, "KA": 2.0, "KP": 0.5, "A0": 1.5, "mu": 2.0,
             "dt": 0.005, "scheme": "exact_align"}
    assert set(other) == set(POINT_KEYS)
    rs = [TaskResult(meta=dict(base, **({k: other[k]} if k else {})), scalars={"phi": Estimate(0.1, 0.01, 5.0)},
                     summaries={"phi": "replicas"}) for k in [None, *POINT_KEYS]]
    pts = group_results(rs)
    assert len(pts) == 1 + len(POINT_KEYS) and all(p["n_replicas"] == 1 for p in pts)
    assert len({point_name(p) for p in pts}) == len(pts)


# ---- break 3: damaged and foreign task files used silently -------------------------------
def _damage(path):
    off = h5py.File(path, "r")["series/phi"].id.get_offset()
    with open(path, "r+b") as fh:
        fh.seek(off + 8)
        fh.write(b"\x13\x37" * 4)


def test_3_damaged_and_foreign_files_are_left_out_by_every_reader(tmp_path, capsys):
    out, other = tmp_path / "run", tmp_path / "other"
    run(tiny(out, J=[0.0, 1.0]))
    run(tiny(other, J=[0.0, 1.0], seed=6))
    clean = spvmpi.results(out).set_index("task_id")
    fs = taskfile.task_files(out)
    _damage(fs[0])
    shutil.copy(taskfile.task_files(other)[1], fs[1])  # another job's file under this task's name
    with pytest.warns(RuntimeWarning) as rec:
        df = spvmpi.results(out)
    text = " ".join(str(w.message) for w in rec)
    assert f"left out {fs[0].name}: checksum mismatch in series/phi" in text
    assert f"left out {fs[1].name}: foreign file" in text
    assert sorted(df["task_id"]) == sorted(p.stem for p in fs[2:])
    np.testing.assert_array_equal(df.set_index("task_id").loc[[p.stem for p in fs[2:]], "phi"],
                                  clean.loc[[p.stem for p in fs[2:]], "phi"])
    assert cli.main(["analyze", str(out), "--no-figures", "--quiet"]) == 0
    cap = capsys.readouterr()
    assert "analysed 2 of 4 task files (2 skipped)" in cap.out
    assert cap.err.count("spvmpi analyze: warning: left out") == 2
    a = json.loads((out / "analysis" / "analysis.json").read_text())
    assert sum(p["n_replicas"] for p in a["points"]) == 2
    # export skips them too
    from spvmpi.export import export_run

    ex = export_run(out)
    assert {tid for tid, _ in ex["skipped"]} >= {fs[0].stem, fs[1].stem}


# ---- break 4: job.json shrinks to the last, smaller grid ---------------------------------
def test_4_the_folder_record_never_shrinks(tmp_path, capsys):
    out = tmp_path / "run"
    run(tiny(out, J=[0.0, 1.0]))
    run(tiny(out, J=[0.0]))  # a smaller job on the same folder: its tasks are all done
    outside = [p for p in taskfile.task_files(out) if "J=1_" in p.stem][0]
    _damage(outside)
    assert cli.main(["status", "--verify", str(out)]) == 1
    assert f"{outside.name}: checksum mismatch in series/phi" in capsys.readouterr().out
    assert cli.main(["status", str(out)]) == 0
    assert "4 tasks: 4 done" in capsys.readouterr().out
    with pytest.warns(RuntimeWarning, match=f"left out {outside.name}"):
        spvmpi.results(out)
    have = taskfile.read_job_json(out)
    assert {tuple(g["grid"]["J"]) for g in have["grids"]} == {(0.0, 1.0), (0.0,)}


# ---- break 5: status shows unextended tasks as done ---------------------------------------
def test_5_status_counts_unextended_tasks_as_pending(tmp_path, capsys):
    out = tmp_path / "run"
    run(tiny(out))
    assert cli.main(["status", str(out)]) == 0
    assert "2 tasks: 2 done" in capsys.readouterr().out
    longer = tiny(out, production_steps=120)
    runner.prepare(longer, out)  # the first seconds of the extension: job.json says 120 steps
    assert cli.main(["status", str(out)]) == 0
    text = capsys.readouterr().out
    assert "2 tasks: 0 done, 0 failed, 0 interrupted, 2 pending" in text
    assert cli.main(["run", "--no-mpi", "--dry-run", str(_toml(tmp_path, longer))]) == 0
    assert "resume: 0 of 2 tasks finished; 2 left" in capsys.readouterr().out  # the dry run agrees


def _toml(tmp_path, spec):
    lines = [f'n_cells = {list(spec.n_cells)}', 'p0 = 3.8', 'J = 0.0', 'replicas = 2', 'seed = 5',
             f'production_steps = {spec.production_steps}', 'segment_steps = 30', 'series_every = 4',
             'observables = ["phi", "q", "speed"]', f'output = "{spec.output}"']
    p = tmp_path / "job.toml"
    p.write_text("\n".join(lines))
    return p


# ---- break 6: stale per-point tables and curves after growth or extension -----------------
def test_6_tables_are_never_stale(tmp_path):
    out = tmp_path / "run"
    run(tiny(out, observables=["phi", "q", "msd"], frames={"every": 10}))
    analyze_run(out, config=CFG)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # fresh: read from the analysis, no warning
        first = spvmpi.results(out, per="point")
        spvmpi.curves(out, "msd")
    assert first["n_replicas"].tolist() == [2]
    run(tiny(out, observables=["phi", "q", "msd"], frames={"every": 10}, replicas=3))  # grown
    with pytest.warns(RuntimeWarning, match="older than the task files"):
        pts = spvmpi.results(out, per="point")
    assert pts["n_replicas"].tolist() == [3]
    with pytest.warns(RuntimeWarning, match="older than the task files"):
        c = spvmpi.curves(out, "msd")
    per_task = quiet_results(out)
    assert pts["phi"].iloc[0] == pytest.approx(per_task["phi"].mean(), rel=1e-9)
    assert len(c) > 0
    analyze_run(out, config=CFG)  # refreshed: no warning again
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert spvmpi.results(out, per="point")["n_replicas"].tolist() == [3]


# ---- break 7: shards of two versions of a job file on one folder ---------------------------
def test_7_a_shard_of_another_version_of_the_job_is_refused(tmp_path):
    out = tmp_path / "run"
    v1, v2 = tiny(out, J=[0.0, 1.0]), tiny(out, J=[0.0, 1.0, 2.0])
    assert run(v1, shard=(0, 2))["status"] in ("complete", "interrupted")
    with pytest.raises(jobspec.JobSpecError, match="another version of the job"):
        run(v2, shard=(1, 2))
    assert run(v1, shard=(1, 2))["status"] == "complete"
    assert run(v2, shard=(1, 2))["status"] in ("complete", "interrupted")  # v1 complete: v2 may start


# ---- break 8: points that print alike with %g; values a linspace rounds ----------------------
def test_8_points_that_print_alike_are_analysed_apart(tmp_path):
    out = tmp_path / "run"
    run(tiny(out, p0=[3.7, 3.7000001], Dr=[0.25, 0.5], replicas=1))
    res = analyze_run(out, config=CFG)
    assert len(res["points"]) == 4
    with h5py.File(out / "analysis" / "curves.h5", "r") as h:
        assert len(h) == 4
    assert not list((out / "analysis").glob(".*tmp*"))
    pts = spvmpi.results(out, per="point")
    assert sorted(set(pts["p0"])) == [3.7, 3.7000001] and sorted(set(pts["Dr"])) == [0.25, 0.5]


def test_8_curves_file_is_written_atomically(tmp_path, monkeypatch):
    out = tmp_path / "run"
    run(tiny(out, observables=["phi", "q", "msd"], frames={"every": 10}))
    analyze_run(out, config=CFG)
    before = (out / "analysis" / "curves.h5").read_bytes()
    real, calls = h5py.Group.create_dataset, {"n": 0}

    def dying(self, *a, **k):  # a kill in the middle of writing curves.h5
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(self, *a, **k)

    monkeypatch.setattr(h5py.Group, "create_dataset", dying)
    with pytest.raises(KeyboardInterrupt):
        analyze_run(out, config=CFG)
    monkeypatch.setattr(h5py.Group, "create_dataset", real)
    assert (out / "analysis" / "curves.h5").read_bytes() == before
    assert not list((out / "analysis").glob(".*tmp*"))


def test_8_axis_values_have_one_canonical_rounding(tmp_path):
    lin = tiny(tmp_path / "a", p0={"start": 2.5, "stop": 2.9, "num": 5})
    lst = tiny(tmp_path / "a", p0=[2.9])
    assert lin.grid["p0"][-1] == 2.9 and repr(lin.grid["p0"][1]) == "2.6"
    rng = tiny(tmp_path / "a", p0={"start": 0.1, "stop": 0.3, "step": 0.1})
    assert rng.grid["p0"] == (0.1, 0.2, 0.3)
    assert {t.task_id for t in jobspec.expand(lst)} <= {t.task_id for t in jobspec.expand(lin)}
    assert jobspec.canonical_value(2.9000000000000004) == 2.9 and jobspec.canonical_value(3.7000001) == 3.7000001


# ---- break 9: init files that are not files, or hold configurations no task can start from ----
@pytest.mark.parametrize("kind", ["/dev/zero", "fifo", "folder", "nan", "coincident"])
def test_9_bad_init_refused_up_front_one_line(tmp_path, kind, capsys):
    import os

    if kind in ("nan", "coincident"):
        pytest.importorskip("gsd.hoomd")
        import gsd.hoomd

        init = _init_file(tmp_path / "init.gsd", seed=1)
        with gsd.hoomd.open(init, "r") as f:
            frame = f[-1]
        pos = frame.particles.position
        if kind == "nan":
            pos[3, 0] = np.nan
        else:
            pos[3] = pos[4]
        with gsd.hoomd.open(init, "w") as f:
            f.append(frame)
        want = "is not finite" if kind == "nan" else "cells share the centre"
    elif kind == "fifo":
        init = tmp_path / "pipe.gsd"
        os.mkfifo(init)
        want = "is a named pipe: init must be a regular GSD file"
    elif kind == "folder":
        init = tmp_path
        want = "is a folder"
    else:
        init, want = "/dev/zero", "is a device"
    job = tmp_path / "job.toml"
    job.write_text("\n".join([f'init = "{init}"', 'n_cells = [16]', 'p0 = 3.8', 'J = 0.0', 'seed = 5',
                              'production_steps = 20', 'series_every = 4', f'output = "{tmp_path / "run"}"']))
    assert cli.main(["run", "--no-mpi", "--quiet", "--dry-run", str(job)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: init: ") and want in err[0], err
    assert not (tmp_path / "run").exists()


def test_9_export_to_an_unwritable_place_is_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    run(tiny(out, observables=["phi", "msd", "msd_theta"], frames={"every": 20}))
    (tmp_path / "file").write_text("x")
    assert cli.main(["export", str(out), "--out", str(tmp_path / "file" / "gsd")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: cannot write the export: "), err


# ---- break 10: refine's messages when tasks fail; its stability warning ---------------------


def _refine_job(tmp_path, dt=None, **keys):
    from refine_jobs import BASE, GOOD

    base = BASE.format(out=tmp_path / "run") if dt is None else BASE.format(out=tmp_path / "run").replace(
        "seed = 1\n", f"seed = 1\ndt = {dt}\n")
    job = tmp_path / "job.toml"
    job.write_text(base + "".join(f"{k} = {v}\n" for k, v in {**GOOD, **keys}.items()))
    return job


def test_10_refine_round_of_failed_tasks_is_not_called_a_bad_bracket(tmp_path):
    from spvmpi.refine import plan as refine
    from spvmpi.refine import run as refine_run

    spec, rs = refine_run.load(str(_refine_job(tmp_path)))

    def unmeasured(lines):  # what measure gives when every task of the round failed
        return [refine.LineResult(math.nan, math.nan, 0.0, 0.0, ()) for _ in lines]

    with pytest.raises(jobspec.JobSpecError, match=r"^refine: p_c\(J=0\) could not be measured after "
                                                   r"round 0: tasks of the round failed") as err:
        refine_run.refine_rounds(spec, rs, lambda ls: "failed", unmeasured)
    assert "widen" not in str(err.value)
    with pytest.raises(jobspec.JobSpecError, match="widen the bracket"):  # all ran: the bracket is wrong
        refine_run.refine_rounds(spec, rs, lambda ls: "complete", unmeasured)


def test_10_refine_job_beyond_the_stable_j_dt_warns(tmp_path, capsys):
    job = _refine_job(tmp_path, dt=0.1, J="[0.0, 30.0]")  # J·dt = 3 > 2
    assert cli.main(["run", str(job), "--dry-run"]) == 0
    assert "warning: scheme 'euler' is unstable for J·dt > 2" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


_SIGNAL_IN_SETUP = """
import os, signal, sys
from spvmpi.ensemble import jobspec, runner
real = runner.pending_tasks
def signalled(*a, **k):  # SIGTERM while rank 0 reads the folder, before any task
    os.kill(os.getpid(), signal.SIGTERM)
    return real(*a, **k)
runner.pending_tasks = signalled
spec = jobspec.parse({raw!r})
res = runner.run_job(spec, use_mpi=False, progress=False)
print(res["status"], res["signal"])
"""

_SIGNAL_WHILE_MEASURING = """
import os, signal
from spvmpi.refine import run as refine_run
real = refine_run._Measure.__call__
def signalled(self, lines):  # SIGUSR1 while rank 0 measures round 0
    os.kill(os.getpid(), signal.SIGUSR1)
    return real(self, lines)
refine_run._Measure.__call__ = signalled
rep = refine_run.run_refine({job!r}, use_mpi=False, progress=False)
print(rep["status"], rep["signal"])
"""


def _python(code, tmp_path):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path, env={**__import__("os").environ, "SPVMPI_NO_MPI": "1"})


def test_10_a_stop_signal_during_set_up_is_a_clean_stop(tmp_path):
    out = tmp_path / "run"
    p = _python(_SIGNAL_IN_SETUP.format(raw=raw(out)), tmp_path)
    assert p.returncode == 0 and p.stdout.split() == ["interrupted", "15"], (p.returncode, p.stderr[-500:])
    assert not taskfile.task_files(out) and not (out / ".lock").exists()
    assert run(tiny(out))["status"] == "complete"




def test_10_a_stop_signal_while_refine_measures_is_a_clean_stop(tmp_path):
    from refine_jobs import BRACKETED_JOB

    job = tmp_path / "job.toml"
    job.write_text(BRACKETED_JOB.format(out=tmp_path / "run"))
    p = _python(_SIGNAL_WHILE_MEASURING.format(job=str(job)), tmp_path)
    assert p.returncode == 0 and p.stdout.split() == ["interrupted", str(int(__import__("signal").SIGUSR1))], \
        (p.returncode, p.stderr[-500:])
    assert not (tmp_path / "run" / ".lock").exists()


# ---- break 11: the smaller ones -------------------------------------------------------------
def _no_series_every(out, production):
    r = raw(out, production_steps=production)
    del r["series_every"]
    return jobspec.parse(r)


def test_11_extension_with_series_every_left_out(tmp_path, capsys):
    out = tmp_path / "run"
    assert run(_no_series_every(out, 60))["status"] == "complete"  # series every 60 steps (its default)
    res = run(_no_series_every(out, 120))  # the default would be 100: the folder's 60 is kept
    assert res["status"] == "complete" and res["n_run"] == 2
    assert "series_every: kept at the run folder's 60" in capsys.readouterr().err
    ref = tmp_path / "ref"
    run(tiny(ref, production_steps=120, series_every=60))
    assert files(out) == files(ref)


def test_11_an_extension_started_but_not_run_may_return_to_the_shorter_job(tmp_path):
    out = tmp_path / "run"
    run(tiny(out))
    runner.prepare(tiny(out, production_steps=120), out)  # killed before any task was extended
    res = run(tiny(out))
    assert res["status"] == "complete" and res["n_run"] == 0
    run(tiny(out, production_steps=120))  # extended: now the shorter job is refused, saying why
    with pytest.raises(jobspec.JobSpecError, match=r"^production_steps: may only grow on an existing run "
                                                   r"folder: 2 of its task files hold 120 production steps"):
        run(tiny(out))


def test_11_a_resume_is_not_charged_the_files_already_written(tmp_path, monkeypatch):
    from spvmpi.ensemble import estimate

    out = tmp_path / "run"
    spec = tiny(out, replicas=4, observables=["phi", "msd"], frames={"every": 2})
    run(spec)
    est = estimate.estimate(spec, jobspec.DEFAULT_RATE)
    written = sum(p.stat().st_size for p in taskfile.task_files(out))
    assert written > 0.5 * est["disk"]
    free = est["disk"] + est["checkpoint"] - written // 2  # less than a fresh run needs
    monkeypatch.setattr(estimate, "_free_disk", lambda p: free)
    assert estimate.limit_problems(spec, out, 1, jobspec.DEFAULT_RATE) == []
    assert estimate.limit_problems(spec, tmp_path / "new", 1, jobspec.DEFAULT_RATE)  # a new folder is


def test_11_verify_ignores_checkpoints_that_vanish_while_it_reads(tmp_path, monkeypatch):
    from spvmpi.ensemble import status

    out = tmp_path / "run"
    run(tiny(out))
    ck = taskfile.checkpoint_path(out, jobspec.expand(tiny(out))[0].task_id)
    ck.write_bytes(b"")  # a checkpoint of the running job, removed while --verify reads it
    real = taskfile.load_checkpoint

    def vanishing(path, check):
        got = real(path, check)
        path.unlink(missing_ok=True)
        return got

    monkeypatch.setattr(taskfile, "load_checkpoint", vanishing)
    assert status.verify(out) == []


def test_11_hdf5_file_locking_from_the_environment_does_not_reject_files(tmp_path):
    import os
    import subprocess
    import sys

    out = tmp_path / "run"
    run(tiny(out))
    before = files(out)
    victim = taskfile.task_files(out)[0]
    env = {**os.environ, "HDF5_USE_FILE_LOCKING": "TRUE", "SPVMPI_NO_MPI": "1"}
    holder = subprocess.Popen([sys.executable, "-c", f"import h5py, sys, time\nf = h5py.File({str(victim)!r}, 'a')\n"
                               "print('held', flush=True)\ntime.sleep(120)"], stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert holder.stdout.readline().strip() == "held"  # a notebook holds the file open
        job = _toml(tmp_path, tiny(out))
        p = subprocess.run([sys.executable, "-m", "spvmpi", "run", "--no-mpi", str(job)], capture_output=True,
                           text=True, env=env, timeout=300, cwd=tmp_path)
    finally:
        holder.kill()
        holder.wait()
    assert p.returncode == 0 and "rejected" not in p.stderr and "nothing to do" in p.stderr, p.stderr
    assert files(out) == before and not list((out / "tasks").glob("*.rejected"))


def test_11_the_lock_heartbeat_survives_a_wall_clock_set_back(tmp_path, monkeypatch):
    import os
    import time

    from spvmpi.ensemble import lock

    out = tmp_path / "run"
    out.mkdir()
    fl = lock.FolderLock(out)
    fl.acquire()
    os.utime(fl.path, (1.0, 1.0))
    real_time, real_mono = time.time, time.monotonic
    monkeypatch.setattr(time, "time", lambda: real_time() - 3600)  # the clock set back an hour
    monkeypatch.setattr(time, "monotonic", lambda: real_mono() + lock.HEARTBEAT_S)  # while time passes
    fl.beat()
    assert fl.path.stat().st_mtime > 1.0
    fl.release()


def test_11_grouped_plan_equals_the_task_by_task_plan():
    from spvmpi.ensemble import estimate, schedule

    spec = tiny("/tmp/x", n_cells=[16, 25, 36], J=[0.0, 0.5, 1.0], p0=[3.7, 3.8], replicas=3)
    tasks = jobspec.expand(spec)
    for shard in (None, (0, 2), (1, 2), (2, 5)):
        mine = schedule.shard_of(tasks, shard)
        groups = estimate.cost_groups(spec, shard)
        assert sum(k for _, k in groups) == len(mine)
        for ranks in (1, 3, 7):
            a = schedule.plan_schedule([t.cost for t in schedule.order_tasks(mine)], ranks)
            b = schedule.plan_groups(groups, ranks)
            assert a["loads"] == b["loads"] and a["makespan"] == b["makespan"]


def test_11_a_dry_run_of_a_million_tasks_expands_none(tmp_path, monkeypatch, capsys):
    import time
    import tracemalloc

    job = tmp_path / "job.toml"
    job.write_text("\n".join(['n_cells = [16, 25]', 'p0 = {start = 3.0, stop = 4.0, num = 500}',
                              'J = {start = 0.0, stop = 2.0, num = 100}', 'replicas = 10', 'seed = 1',
                              'production_steps = 100', f'output = "{tmp_path / "run"}"']))

    def no_expand(*a, **k):
        raise AssertionError("the dry run expanded the tasks")

    monkeypatch.setattr(jobspec, "expand", no_expand)
    tracemalloc.start()
    t0 = time.process_time()
    assert cli.main(["run", "--no-mpi", "--dry-run", "--ranks", "64", str(job)]) == 0
    cpu = time.process_time() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    out = capsys.readouterr().out
    assert "job job: 1000000 tasks" in out and "estimated wall time on 64 rank(s)" in out
    assert peak < 50 * 2**20 and cpu < 15, (peak, cpu)  # was 19 s and 1 GB expanding them


def test_11_the_dry_run_prices_many_tiny_tasks_within_a_factor_4(tmp_path, capsys):
    import time

    from spvmpi.ensemble import estimate

    warm = tiny(tmp_path / "warm", production_steps=10, series_every=10, replicas=1)
    run(warm)  # the engine compiled or loaded: its warm-up is not a task's cost
    spec = tiny(tmp_path / "run", production_steps=10, series_every=10, replicas=40)
    predicted = estimate.estimate(spec, jobspec.DEFAULT_RATE)["cpu_s"]
    t0 = time.process_time()
    res = run(spec)
    measured = time.process_time() - t0 - res["warmup_s"]
    assert res["status"] == "complete"
    assert predicted / 4 < measured < 4 * predicted, (predicted, measured)  # cell-steps alone: 2 ms


# ---- the last of break 11: an N-dependent rate, killed exports, finished shards' locks -------
def _rate_table():
    from pathlib import Path

    from spvmpi.ensemble import estimate

    return json.loads(Path(estimate.__file__).with_name("rate_table.json").read_text())  # spvmpi bench data


def test_11_the_dry_run_prices_n_100000_by_the_measured_rate(tmp_path, capsys):
    from spvmpi.ensemble import estimate
    from spvmpi.ensemble.progress import duration

    table = _rate_table()
    rates = dict(zip(table["n_cells"], table["cpu_rate"]))
    slower = rates[400] / rates[100000]
    assert table["reference_n"] == 400 and slower > 1.1, rates  # the measured slowdown at 10^5
    per, cpu = {}, {}
    for n in (400, 100000):
        spec = tiny(tmp_path / f"r{n}", n_cells=[n], production_steps=3000, series_every=100)
        e = estimate.estimate(spec, jobspec.DEFAULT_RATE)
        per[n], cpu[n] = (e["cpu_s"] - e["overhead_s"]) / e["cell_steps"], e["cpu_s"]
    assert per[400] == pytest.approx(1 / jobspec.DEFAULT_RATE, rel=1e-12)  # --rate is the rate at N = 400
    assert per[100000] / per[400] == pytest.approx(slower, rel=1e-9)  # was 1: one flat rate
    job = tmp_path / "big.toml"
    job.write_text("\n".join(['n_cells = [100000]', 'p0 = [3.8]', 'J = [0.0]', 'replicas = 2', 'seed = 5',
                              'equilibration_steps = 0', 'production_steps = 3000', 'series_every = 100',
                              f'output = "{tmp_path / "r100000"}"']))
    assert cli.main(["run", "--no-mpi", "--dry-run", str(job)]) == 0
    out = capsys.readouterr().out
    assert f"estimated CPU time: {duration(cpu[100000])} at " in out, out
    assert duration(cpu[100000]) != duration(2 * 3000 * 100000 / jobspec.DEFAULT_RATE + 2 * estimate.TASK_OVERHEAD_S)


def test_11_the_rate_is_interpolated_log_log_and_constant_beyond_the_table():
    from spvmpi.ensemble import estimate

    table = _rate_table()
    ns, rates = table["n_cells"], dict(zip(table["n_cells"], table["cpu_rate"]))
    for a, b in zip(ns, ns[1:]):
        assert estimate.relative_rate(a) == pytest.approx(rates[a] / rates[400], rel=1e-12)
        mid = math.sqrt(a * b)  # the geometric midpoint: the geometric mean of the two rates
        assert estimate.relative_rate(mid) == pytest.approx(math.sqrt(rates[a] * rates[b]) / rates[400], rel=1e-9)
    assert estimate.relative_rate(16) == estimate.relative_rate(min(ns))
    assert estimate.relative_rate(10**7) == estimate.relative_rate(max(ns))
    assert estimate.relative_rate(400) == 1.0


_SIGTERM_IN_EXPORT = """
import os, signal, sys
from spvmpi import cli
from spvmpi.io import gsd as G

frame = G._frame

def signalled(*a, **k):  # SIGTERM in the middle of writing a GSD file
    os.kill(os.getpid(), signal.SIGTERM)
    return frame(*a, **k)

G._frame = signalled
sys.exit(cli.main(["export", {run!r}]))
"""


def _frames_run(out):
    run(tiny(out, observables=["phi", "msd", "msd_theta"], frames={"every": 20}))
    return out


def test_11_a_killed_export_leaves_no_temporary_files(tmp_path):
    import os

    out = _frames_run(tmp_path / "run")
    p = _python(_SIGTERM_IN_EXPORT.format(run=str(out)), tmp_path)
    assert p.returncode == 143, (p.returncode, p.stderr[-500:])  # was killed, -15, with a .tmp left
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: export stopped by SIGTERM"), err
    assert not [f for f in os.listdir(out / "gsd") if ".tmp" in f]
    assert cli.main(["export", str(out)]) == 0 and len(list((out / "gsd").glob("*.gsd"))) == 2


def test_11_an_export_removes_the_temporary_files_of_a_killed_one(tmp_path):
    import os

    out = _frames_run(tmp_path / "run")
    (out / "gsd").mkdir()
    tid = taskfile.task_files(out)[0].stem
    dead = out / "gsd" / f".{tid}.gsd.tmp{2**31 - 2}"  # no such process: a killed export's file
    live = out / "gsd" / f".{tid}.gsd.tmp{os.getppid()}"  # a running export's: left alone
    other = out / "gsd" / ".notes.txt.tmp1"  # not an export's file
    for f in (dead, live, other):
        f.write_bytes(b"half a file")
    assert cli.main(["export", str(out)]) == 0
    assert not dead.exists() and live.exists() and other.exists()  # was: the dead one stayed


def test_11_an_export_failing_mid_write_leaves_no_temporary_file(tmp_path, monkeypatch, capsys):
    import errno
    import os

    from spvmpi.io import gsd as G

    out = _frames_run(tmp_path / "run")

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(G, "_frame", full)
    assert cli.main(["export", str(out)]) == 3
    assert capsys.readouterr().err.startswith("error: cannot write the export: No space left on device")
    assert not [f for f in os.listdir(out / "gsd") if ".tmp" in f]


def test_11_a_finished_shard_removes_its_lock(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "run"
    job = tmp_path / "job.toml"
    job.write_text("\n".join(['n_cells = [16]', 'p0 = 3.8', 'J = 0.0', 'replicas = 4', 'seed = 5',
                              'production_steps = 60', 'series_every = 4', f'output = "{out}"']))
    for i in (0, 1):
        p = subprocess.run([sys.executable, "-m", "spvmpi", "run", "--no-mpi", "--shard", f"{i}/2", str(job)],
                           capture_output=True, text=True, timeout=300, cwd=tmp_path)
        assert p.returncode == 0, p.stderr[-500:]
        assert not list(out.glob(".lock*")), list(out.glob(".lock*"))
    assert len(taskfile.task_files(out)) == 4
