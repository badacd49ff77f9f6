"""End-to-end runs through subprocesses: MPI vs serial identity, SIGKILL/SIGTERM and resume.

Ranks start through the ``mpiexec`` next to the running Python (the mpich wheel installs it
there); the tests are skipped when it is absent.
"""
from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from spvmpi.ensemble import taskfile as taskfile

pytestmark = pytest.mark.mpi

ROOT = Path(__file__).resolve().parents[2]
MPIEXEC = Path(sys.executable).parent / "mpiexec"
need_mpiexec = pytest.mark.skipif(not MPIEXEC.exists(), reason=f"no mpiexec next to {sys.executable}")
TIMING_ATTRS = {"wall_time_s", "cell_steps_per_s"}
#: provenance of the run (its MPI world, host): not a result
PROVENANCE_ATTRS = {"provenance", "mpi_size", "mpi_library", "host", "platform"}


@pytest.fixture(scope="module", autouse=True)
def compiled_engine():
    """Compile the engine once in this process: the ranks started below load Numba's cache."""
    from spvmpi.ensemble import simulate

    simulate.warmup(("euler",))


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("SLURM_", "PMI_", "OMPI_"))}
    return env


def cmd(job: Path, ranks: int | None, *extra: str) -> list[str]:
    run = [sys.executable, "-m", "spvmpi", "run", str(job), "--quiet", *extra]
    if ranks is None:
        return run + ["--no-mpi"]
    return [str(MPIEXEC), "-n", str(ranks), *run]


def run(job: Path, ranks: int | None, timeout: float = 120, *extra: str) -> subprocess.CompletedProcess:
    argv = cmd(job, ranks, *extra)
    if "--progress" in extra:  # progress lines on (the default outside tests)
        argv = [a for a in argv if a not in ("--quiet", "--progress")]
    p = subprocess.run(argv, cwd=ROOT, env=_env(), capture_output=True, text=True,
                       timeout=timeout)
    # 1 = some task failed (the engine refused a step): still deterministic, compared below
    assert p.returncode in (0, 1), p.stderr
    return p


def write_job(path: Path, out: Path, *, n_cells, production_steps, segment_steps, replicas=2,
              p0=(3.4, 3.7), J=(0.0, 1.0)) -> Path:
    path.write_text(f"""
output = "{out}"
n_cells = {list(n_cells)}
p0 = {list(p0)}
J = {list(J)}
replicas = {replicas}
seed = 99
equilibration_steps = 50
production_steps = {production_steps}
segment_steps = {segment_steps}
series_every = 8
observables = ["phi", "chi_phi", "q", "energy", "speed", "msd", "msd_theta"]
[frames]
every = 100
origin_every = 200
max_lag = 100
per_decade = 3
""")
    return path


def task_files(run_dir: Path) -> dict[str, Path]:
    return {p.stem: p for p in sorted((run_dir / "tasks").glob("*.h5"))}


def assert_same_results(a: Path, b: Path) -> None:
    fa, fb = task_files(a), task_files(b)
    assert fa and set(fa) == set(fb)
    statuses = []
    for tid in fa:
        A, B = taskfile.read_task(fa[tid]), taskfile.read_task(fb[tid])
        assert A["attrs"]["status"] == B["attrs"]["status"], tid
        assert A["attrs"]["reason"] == B["attrs"]["reason"], tid
        statuses.append(A["attrs"]["status"])
        for g in ("series", "frames"):
            assert (A[g] is None) == (B[g] is None)
            if A[g] is None:
                continue
            assert set(A[g]) == set(B[g])
            for k in A[g]:
                assert A[g][k].dtype == B[g][k].dtype
                assert np.array_equal(A[g][k], B[g][k]), (tid, g, k)
        keep = set(A["attrs"]) - TIMING_ATTRS - PROVENANCE_ATTRS
        for k in keep:
            assert np.array_equal(np.asarray(A["attrs"][k]), np.asarray(B["attrs"][k])), (tid, k)
    assert statuses.count("done") >= len(statuses) / 2, statuses


def sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


@need_mpiexec
def test_serial_n1_n2_bit_identical(tmp_path):
    outs = {}
    for label, ranks in (("serial", None), ("n1", 1), ("n2", 2)):
        out = tmp_path / label
        job = write_job(tmp_path / f"{label}.toml", out, n_cells=(16, 36), production_steps=400,
                        segment_steps=128)
        p = run(job, ranks, 120, "--progress")
        assert "[16/16 tasks]" in p.stderr and "cell-steps/s" in p.stderr and "ETA" in p.stderr
        outs[label] = out
    assert len(task_files(outs["serial"])) == 16
    assert_same_results(outs["serial"], outs["n1"])
    assert_same_results(outs["serial"], outs["n2"])
    ranks = {r["rank"] for r in taskfile.read_summary(outs["n2"])["tasks"]}
    assert ranks == {0, 1}  # both ranks simulated: no idle master
    # a second run of the same command recomputes nothing and rewrites nothing
    before = {k: (sha(p), p.stat().st_mtime_ns) for k, p in task_files(outs["n2"]).items()}
    run(tmp_path / "n2.toml", 2)
    assert {k: (sha(p), p.stat().st_mtime_ns) for k, p in task_files(outs["n2"]).items()} == before


# tasks of ~0.5 s in segments of ~0.03 s, so that a kill finds checkpoints to resume from
LONG = dict(n_cells=(64,), production_steps=32000, segment_steps=2000, replicas=2)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("ref")
    job = write_job(d / "ref.toml", d / "out", **LONG)
    run(job, None)
    return d / "out"


def _start_and_wait_first_file(job: Path, out: Path, ranks: int) -> subprocess.Popen:
    p = subprocess.Popen(cmd(job, ranks), cwd=ROOT, env=_env(), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    t0 = time.time()
    while not task_files(out):
        assert p.poll() is None, p.communicate()
        assert time.time() - t0 < 60, "no task finished within 60 s"
        time.sleep(0.02)
    return p


@need_mpiexec
def test_sigkill_then_resume(tmp_path, reference):
    out = tmp_path / "out"
    job = write_job(tmp_path / "job.toml", out, **LONG)
    p = _start_and_wait_first_file(job, out, 2)
    t0 = time.time()  # kill as soon as a running task has checkpointed
    while not any((out / "checkpoints").glob("[!.]*.h5")):
        assert p.poll() is None and time.time() - t0 < 60, "no checkpoint appeared"
        time.sleep(0.002)
    os.killpg(p.pid, signal.SIGKILL)
    p.communicate(timeout=30)
    done_before = {k: sha(v) for k, v in task_files(out).items()}
    assert 0 < len(done_before) < 8
    assert any((out / "checkpoints").glob("[!.]*.h5*")), "nothing checkpointed before the kill"
    run(job, 2)
    after = task_files(out)
    assert {k: sha(after[k]) for k in done_before} == done_before  # finished files untouched
    assert_same_results(reference, out)
    assert not list((out / "checkpoints").iterdir())  # no checkpoint, no temporary file left


@need_mpiexec
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGUSR1], ids=["TERM", "USR1"])
def test_signal_clean_exit_then_resume(tmp_path, reference, sig):
    out = tmp_path / "out"
    job = write_job(tmp_path / "job.toml", out, **LONG)
    p = _start_and_wait_first_file(job, out, 2)
    p.send_signal(sig)  # mpiexec forwards it to every rank (as Slurm signals every task)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 128 + sig, err
    assert "interrupted; rerun the same command to resume" in err
    done_before = {k: sha(v) for k, v in task_files(out).items()}
    assert len(done_before) < 8
    summ = taskfile.read_summary(out)["info"]  # the signal may fall between two tasks of a rank
    assert summ["interrupted"] + summ["pending"] >= 1 and summ["done"] + summ["failed"] == len(done_before)
    run(job, 2)
    after = task_files(out)
    assert {k: sha(after[k]) for k in done_before} == done_before
    assert_same_results(reference, out)


BUGGY = """
import sys
from mpi4py import MPI
from spvmpi import cli
from spvmpi.ensemble import simulate
real = simulate.run_task
def run_task(task, *a, **k):
    if MPI.COMM_WORLD.Get_rank() == 1:
        raise KeyError("a bug on rank 1")
    return real(task, *a, **k)
simulate.run_task = run_task
sys.exit(cli.main(sys.argv[1:]))
"""


@need_mpiexec
def test_bug_on_one_rank_aborts_instead_of_hanging(tmp_path):
    job = write_job(tmp_path / "job.toml", tmp_path / "out", n_cells=(16,), production_steps=100,
                    segment_steps=50)
    script = tmp_path / "buggy.py"
    script.write_text(BUGGY)
    p = subprocess.run([str(MPIEXEC), "-n", "2", sys.executable, str(script), "run", str(job), "--quiet"],
                       cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=60)
    assert p.returncode != 0 and "a bug on rank 1" in p.stderr


PIDS = """
import os, sys
from mpi4py import MPI
from spvmpi import cli
open(os.path.join(sys.argv[1], f"rank{MPI.COMM_WORLD.Get_rank()}.pid"), "w").write(str(os.getpid()))
sys.exit(cli.main(sys.argv[2:]))
"""
#: documented bound (docs/RUNNER.md, "Signals"): every rank checkpointed and out within this
STOP_BOUND_S = 5.0


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@need_mpiexec
def test_sigterm_to_an_idle_rank_stops_every_rank_within_the_bound(tmp_path):
    """One small and one long task on 2 ranks: SIGTERM to the rank that finished the small one
    (idle, waiting for the other) reaches the busy rank, which checkpoints and exits."""
    out = tmp_path / "out"
    job = tmp_path / "job.toml"
    job.write_text(f'output = "{out}"\nn_cells = [16, 144]\np0 = 3.8\nJ = 1.0\nseed = 3\n'
                   'production_steps = 400000\nsegment_steps = 10000000\nseries_every = 100\n'
                   'observables = ["phi"]\n')
    script = tmp_path / "pids.py"
    script.write_text(PIDS)
    p = subprocess.Popen([str(MPIEXEC), "-n", "2", sys.executable, str(script), str(tmp_path), "run",
                          str(job), "--quiet"], cwd=ROOT, env=_env(), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    small = out / "status" / "N16_p0=3.8_J=1_r0.json"
    t0 = time.time()
    while not small.exists():
        assert p.poll() is None and time.time() - t0 < 120, p.communicate()
        time.sleep(0.05)
    idle = json.loads(small.read_text())["rank"]
    time.sleep(0.5)  # the idle rank is now waiting for the other
    pid = int((tmp_path / f"rank{idle}.pid").read_text())
    cpu0, w0 = _cpu_seconds(pid), time.time()
    time.sleep(1.5)
    spent = (_cpu_seconds(pid) - cpu0) / (time.time() - w0)
    print(f"idle rank CPU use while waiting: {spent:.1%}")
    assert spent < 0.2, f"the waiting rank spins: {spent:.0%} of a core"
    t_sig = time.time()
    os.kill(pid, signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    took = time.time() - t_sig
    assert p.returncode == 128 + signal.SIGTERM, err
    print(f"all ranks out {took:.2f} s after SIGTERM to idle rank {idle}")
    assert took < STOP_BOUND_S, f"{took:.1f} s"
    ck = taskfile.checkpoint_path(out, "N144_p0=3.8_J=1_r0")
    assert ck.exists() and taskfile.load_checkpoint(ck)[0]["meta"]["step"] > 0


@need_mpiexec
def test_two_shards_fill_one_folder_equal_to_mpirun_n2(tmp_path):
    """`run --shard 0/2` and `--shard 1/2`, at the same time on one folder, give the task files
    (every dataset checksum, final state included) of one `mpiexec -n 2` run, and the complete
    summary; a third run of a live shard is refused."""
    job = write_job(tmp_path / "job.toml", tmp_path / "shards", n_cells=(16,), production_steps=400,
                    segment_steps=128)
    procs = [subprocess.Popen(cmd(job, None, "--shard", f"{i}/2"), cwd=ROOT, env=_env(),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in (0, 1)]
    outs = [p.communicate(timeout=180) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    whole = write_job(tmp_path / "whole.toml", tmp_path / "n2", n_cells=(16,), production_steps=400,
                      segment_steps=128)
    run(whole, 2)
    assert_same_results(tmp_path / "shards", tmp_path / "n2")
    sums = {tid: taskfile.read_attrs(p)["checksums"] for tid, p in task_files(tmp_path / "shards").items()}
    assert sums == {tid: taskfile.read_attrs(p)["checksums"] for tid, p in task_files(tmp_path / "n2").items()}
    assert all("state/x" in json.loads(v) for v in sums.values()) and len(sums) == 8
    info = taskfile.read_summary(tmp_path / "shards")["info"]
    assert info["done"] + info["failed"] == 8 and info["pending"] == 0
    # a live holder of shard 0/2's lock: shard 0/2 again, the whole job and 0/3 are refused
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (tmp_path / "shards" / ".lock.shard-0-of-2").write_text(json.dumps(
            {"host": os.uname().nodename, "pid": holder.pid, "started": "now"}))
        for extra in (("--shard", "0/2"), (), ("--shard", "0/3")):
            p = subprocess.run(cmd(job, None, *extra), cwd=ROOT, env=_env(), capture_output=True, text=True)
            assert p.returncode == 2 and "in use by another run (.lock.shard-0-of-2" in p.stderr, p.stderr
        p = subprocess.run(cmd(job, None, "--shard", "1/2"), cwd=ROOT, env=_env(), capture_output=True, text=True)
        assert p.returncode == 0, p.stderr  # the other shard may run beside it
    finally:
        holder.kill()
        holder.wait()
