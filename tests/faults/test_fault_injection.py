"""Fault injection on tiny runs (N = 16-36, a few hundred steps): every fault of docs/RELIABILITY.md.

Each test injects one fault (a kill at a file operation, random bytes, a foreign file, an
exception inside a task, malformed rows, a second run, a full disk, ...) and checks what the
runner does: the run resumes to task files bit-identical to an unbroken run, or the fault is
refused with a one-line message and a documented exit status.
"""
from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from spvmpi import cli
from spvmpi.ensemble import jobspec, runner, simulate, taskfile

VOLATILE = {"wall_time_s", "cell_steps_per_s", "notes"}


def tiny_spec(out, **kw):
    raw = {"n_cells": [16, 25], "p0": [3.8], "J": [0.0, 1.0], "seed": 5, "equilibration_steps": 20,
           "production_steps": 80, "segment_steps": 30, "series_every": 4,
           "observables": ["phi", "q", "msd"], "frames": {"every": 20}, "output": str(out)}
    raw.update(kw)
    return jobspec.parse(raw)


def run(spec, **kw):
    return runner.run_job(spec, use_mpi=False, progress=False, install_signals=False, **kw)


def results(run_dir) -> dict:
    """Everything of every task file but timings: {task_id: (attrs, series, frames)}."""
    out = {}
    for p in taskfile.task_files(run_dir):
        d = taskfile.read_task(p)
        attrs = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in d["attrs"].items()
                 if k not in VOLATILE}
        out[p.stem] = (attrs, *({k: v.tobytes() for k, v in (d[g] or {}).items()} for g in taskfile.GROUPS))
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "run"
    assert run(tiny_spec(out))["status"] == "complete"
    return results(out)


class Killed(BaseException):
    """Stands for SIGKILL: not an Exception, so no task-level handler catches it."""


def test_kill_at_every_file_rename_then_resume_bit_identical(tmp_path, reference, monkeypatch):
    real = os.replace
    calls = {"n": 0}

    def counting(a, b):
        calls["n"] += 1
        return real(a, b)

    monkeypatch.setattr(os, "replace", counting)
    run(tiny_spec(tmp_path / "count"))
    n_ops = calls["n"]
    assert n_ops > 20
    for k in range(1, n_ops + 1):
        out = tmp_path / f"k{k}"
        calls["n"] = 0

        def dying(a, b, k=k):
            calls["n"] += 1
            if calls["n"] == k:
                raise Killed(f"killed at file operation {k}")
            return real(a, b)

        monkeypatch.setattr(os, "replace", dying)
        with pytest.raises(Killed):
            run(tiny_spec(out))
        monkeypatch.setattr(os, "replace", real)
        res = run(tiny_spec(out))
        assert res["status"] == "complete", (k, res)
        assert results(out) == reference, k
        assert not list((out / "checkpoints").iterdir()), k
        assert not [p for p in out.rglob(".*tmp*")], k


def _checkpointed(tmp_path, name="run"):
    """A run stopped in the middle: one task with a checkpoint (and its .prev)."""
    spec = tiny_spec(tmp_path / name, n_cells=[25], J=[1.0], segment_steps=10)
    task = jobspec.expand(spec)[0]
    seen = {"n": 0}

    def between(cells):
        seen["n"] += 1
        return seen["n"] >= 6

    (tmp_path / name).mkdir()
    runner.prepare(spec, tmp_path / name)
    out = simulate.run_task(task, tmp_path / name, spec_hash=jobspec.spec_hash(spec), between=between,
                            chunk_steps=lambda: 10)
    assert out.status == "interrupted"
    return spec, task, taskfile.checkpoint_path(tmp_path / name, task.task_id)


def _dataset_offset(path, group, name):
    with h5py.File(path, "r") as f:
        ds = f[group][name]
        return ds.id.get_offset(), ds.id.get_storage_size()


@pytest.mark.parametrize("where", ["state/x", "acc/series_phi", "meta", "prev too"])
def test_random_bytes_in_a_checkpoint_are_detected(tmp_path, where, capfd):
    spec, task, ck = _checkpointed(tmp_path)
    ref_out = tmp_path / "ref"
    run(tiny_spec(ref_out, n_cells=[25], J=[1.0], segment_steps=10))
    rng = np.random.default_rng(1)
    targets = [ck] + ([ck.with_name(ck.name + ".prev")] if where == "prev too" else [])
    for p in targets:
        if where in ("meta", "prev too"):
            raw = bytearray(p.read_bytes())
            i = raw.find(b'"rng_state"')
            raw[i + 20:i + 40] = rng.integers(0, 256, 20, dtype=np.uint8).tobytes()
            p.write_bytes(bytes(raw))
        else:
            off, size = _dataset_offset(p, *where.split("/"))
            with open(p, "r+b") as fh:
                fh.seek(off + size // 2)
                fh.write(rng.integers(0, 256, 8, dtype=np.uint8).tobytes())
    res = run(spec)
    err = capfd.readouterr().err
    assert "checkpoint discarded" in err
    assert res["status"] == "complete"
    assert results(tmp_path / "run") == results(ref_out)  # from .prev or from step 0: same result


def test_shortened_records_with_fresh_checksums_are_inconsistent(tmp_path, capfd):
    spec, task, ck = _checkpointed(tmp_path)
    c, _ = taskfile.load_checkpoint(ck)
    acc = dict(c["acc"], series_phi=c["acc"]["series_phi"][:-3])
    meta = {k: v for k, v in c["meta"].items() if k != "checksums"}
    os.remove(ck.with_name(ck.name + ".prev"))
    taskfile.save_checkpoint(ck, c["state"], acc, meta)  # checksums recomputed: only consistency fails
    os.remove(ck.with_name(ck.name + ".prev"))
    res = run(spec)
    err = capfd.readouterr().err
    assert "checkpoint discarded" in err and "series/phi has" in err and "restarted from step 0" not in err
    assert res["status"] == "complete"
    data = taskfile.read_task(taskfile.task_path(tmp_path / "run", task.task_id))
    assert len(data["series"]["phi"]) == len(data["series"]["step"]) == 80 // 4
    assert "restarted from step 0" in data["attrs"]["notes"]


@pytest.mark.parametrize("fault", ["unknown bit generator", "missing group", "non-finite state"])
def test_malformed_checkpoint_is_discarded_not_fatal(tmp_path, fault, capfd):
    spec, task, ck = _checkpointed(tmp_path)
    os.remove(ck.with_name(ck.name + ".prev"))
    c, _ = taskfile.load_checkpoint(ck)
    meta = {k: v for k, v in c["meta"].items() if k != "checksums"}
    state = dict(c["state"])
    if fault == "unknown bit generator":
        meta["rng_state"] = meta["rng_state"].replace("PCG64", "NoSuchGen")
    elif fault == "non-finite state":
        state["x"] = state["x"].copy()
        state["x"][3, 0] = np.nan
    os.remove(ck)
    taskfile.save_checkpoint(ck, state, c["acc"], meta)  # fresh checksums: only the checks can tell
    if fault == "missing group":
        with h5py.File(ck, "a") as f:
            del f["state"]
    res = run(spec)
    assert res["status"] == "complete" and "checkpoint discarded" in capfd.readouterr().err


def test_random_bytes_in_a_task_file_are_detected_and_recomputed(tmp_path, reference, capfd):
    out = tmp_path / "run"
    run(tiny_spec(out))
    victim = taskfile.task_files(out)[1]
    off, size = _dataset_offset(victim, "frames", "positions")
    with open(victim, "r+b") as fh:
        fh.seek(off + size // 3)
        fh.write(b"\x13\x37" * 4)
    assert cli.main(["status", "--verify", str(out)]) == 1
    assert "checksum mismatch in frames/positions" in capfd.readouterr().out
    res = run(tiny_spec(out))
    assert "rejected (checksum mismatch in frames/positions)" in capfd.readouterr().err
    assert res["status"] == "complete" and res["n_run"] == 1
    assert results(out) == reference
    assert victim.with_name(victim.name + ".rejected").exists()
    assert cli.main(["status", "--verify", str(out)]) == 0


def test_foreign_task_file_is_detected(tmp_path, reference, capfd):
    mine, other = tmp_path / "mine", tmp_path / "other"
    run(tiny_spec(mine))
    run(tiny_spec(other, seed=6))
    a, b = taskfile.task_files(mine)[0], taskfile.task_files(other)[2]
    shutil.copy(b, a)  # another job's file (and another task's) under this task's name
    res = run(tiny_spec(mine))
    err = capfd.readouterr().err
    assert "foreign file: p0" in err or "foreign file: J" in err or "foreign file: n_cells" in err
    assert "spec hash" in err and res["n_run"] == 1
    assert results(mine) == reference


def test_memory_error_in_one_task_is_isolated(tmp_path, monkeypatch):
    real = simulate._engine

    def engine():
        Tissue, MP = real()

        class Hungry(Tissue):
            @classmethod
            def random(cls, n, seed=None):
                if n == 25:
                    raise MemoryError("Unable to allocate 5.4 TiB for an array")
                return super().random(n, seed=seed)
        return Hungry, MP

    monkeypatch.setattr(simulate, "_engine", engine)
    res = run(tiny_spec(tmp_path / "run"))
    assert res["status"] == "failed" and res["counts"] == {"done": 2, "failed": 2, "pending": 0, "interrupted": 0}
    summ = taskfile.read_summary(tmp_path / "run")["tasks"]
    assert {r["reason"] for r in summ if r["status"] == "failed"} == {"MemoryError: Unable to allocate 5.4 TiB for an array"}


def test_malformed_status_rows_and_summary_tolerated(tmp_path, capsys):
    out = tmp_path / "run"
    spec = tiny_spec(out)
    run(spec)
    ids = [t.task_id for t in jobspec.expand(spec)]
    for tid, text in zip(ids, ["{}", "[]", "garbage", '{"task_id": 3}']):
        (out / "status" / f"{tid}.json").write_text(text)
    res = run(spec)
    assert res["status"] == "complete" and res["counts"]["done"] == 4
    assert cli.main(["status", str(out)]) == 0 and "4 done" in capsys.readouterr().out
    (out / "summary.json").write_text("[1, 2")
    for tid in ids:
        (out / "status" / f"{tid}.json").write_text("[]")
    assert cli.main(["status", str(out)]) == 0
    text = capsys.readouterr().out
    assert "summary.json unreadable" in text and "4 tasks" in text
    (out / "summary.json").write_text('{"tasks": [{}, [], 5]}')
    assert cli.main(["status", str(out)]) == 0


def test_status_works_before_the_first_summary(tmp_path, capsys):
    out = tmp_path / "run"
    spec = tiny_spec(out)
    out.mkdir()
    runner.prepare(spec, out)  # what the first second of a run leaves: job.json, empty folders
    assert cli.main(["status", str(out)]) == 0
    assert "4 tasks: 0 done, 0 failed, 0 interrupted, 4 pending" in capsys.readouterr().out


def test_second_concurrent_run_refused_and_stale_lock_ignored(tmp_path, capsys, job_file):
    out = tmp_path / "run"
    job = job_file(output=out)
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / ".lock").write_text(json.dumps({"host": os.uname().nodename, "pid": holder.pid,
                                               "started": "now"}))
        assert cli.main(["run", str(job), "--no-mpi", "--quiet"]) == 2
        err = capsys.readouterr().err
        assert f"pid {holder.pid}" in err and "in use by another run" in err and err.count("\n") == 1
        assert not (out / "tasks").exists()  # nothing written
    finally:
        holder.kill()
        holder.wait()
    # the holder is dead now: its lock is stale and does not block
    assert cli.main(["run", str(job), "--no-mpi", "--quiet"]) == 0
    assert not (out / ".lock").exists()


def test_disk_full_is_a_clean_exit_and_the_folder_resumes(tmp_path, reference, monkeypatch, capsys):
    out = tmp_path / "run"
    job = tmp_path / "job.toml"
    spec = tiny_spec(out)
    real = taskfile.save_checkpoint
    calls = {"n": 0}

    def full(*a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(*a, **k)

    monkeypatch.setattr(taskfile, "save_checkpoint", full)
    monkeypatch.setattr(jobspec, "load", lambda *a, **k: spec)
    job.write_text("# the spec above\n")
    assert cli.main(["run", str(job), "--no-mpi", "--quiet"]) == 3
    err = capsys.readouterr().err
    assert err.startswith("error: task ") and "No space left on device" in err and "resumable" in err
    assert err.count("\n") == 1
    monkeypatch.setattr(taskfile, "save_checkpoint", real)
    assert cli.main(["run", str(job), "--no-mpi", "--quiet"]) == 0
    assert results(out) == reference


def test_sigterm_during_the_final_summary_keeps_it(tmp_path, monkeypatch):
    out = tmp_path / "run"
    real = taskfile.write_summary

    def interrupted(*a, **k):
        os.kill(os.getpid(), signal.SIGTERM)  # arrives while the summary is written
        return real(*a, **k)

    monkeypatch.setattr(taskfile, "write_summary", interrupted)
    res = runner.run_job(tiny_spec(out), use_mpi=False, progress=False)
    assert res["status"] == "complete"
    assert (out / "summary.csv").read_text().count("\n") == 5
    assert not list(out.glob(".summary*"))


@pytest.fixture
def tiny_filesystem(tmp_path):
    """A 300 KiB tmpfs (needs the right to mount: skipped elsewhere)."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=300k", "tmpfs", str(mnt)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    yield mnt
    subprocess.run(["umount", str(mnt)], capture_output=True)


MPIEXEC = Path(sys.executable).parent / "mpiexec"


@pytest.mark.skipif(not MPIEXEC.exists(), reason="no mpiexec beside Python")
def test_real_full_disk_on_two_ranks_exits_3_without_a_crash(tmp_path, tiny_filesystem):
    job = tmp_path / "job.toml"
    job.write_text(f'output = "{tiny_filesystem / "run"}"\nn_cells = [100, 64]\np0 = [3.8, 3.9]\n'
                   'J = 0.0\nseed = 1\nproduction_steps = 2000\nsegment_steps = 200\n'
                   'observables = ["msd"]\n[frames]\nevery = 20\n')
    env = dict(os.environ)
    argv = [sys.executable, "-m", "spvmpi", "run", str(job), "--quiet"]
    p = subprocess.run([str(MPIEXEC), "-n", "2", *argv, "--no-limits"], env=env, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 3, p.stderr
    assert "No space left on device" in p.stderr and "resumable" in p.stderr
    assert "Segmentation" not in p.stdout + p.stderr and "Traceback" not in p.stderr
    shutil.copytree(tiny_filesystem / "run", tmp_path / "moved")  # the user frees space elsewhere
    q = subprocess.run(argv + ["--no-mpi", "--output", str(tmp_path / "moved")], env=env,
                       capture_output=True, text=True, timeout=120)
    assert q.returncode == 0, q.stderr
    assert cli.main(["status", "--verify", str(tmp_path / "moved")]) == 0


def test_read_only_output_is_refused_before_the_run(tmp_path, capsys, job_file):
    ro = tmp_path / "ro"
    ro.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(ro)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a read-only tmpfs here")
    try:
        job = job_file(output=ro / "run")
        assert cli.main(["run", str(job), "--no-mpi", "--quiet", "--no-limits"]) == 2
        err = capsys.readouterr().err
        assert err == f"error: output: cannot use '{ro / 'run'}' as the run folder: Read-only file system\n"
    finally:
        subprocess.run(["umount", str(ro)], capture_output=True)
