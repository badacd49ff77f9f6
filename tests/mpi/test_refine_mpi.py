"""The refine mode end to end on the real engine (N = 16, short runs): the same lines and the
same task files serially and under ``mpiexec -n 2``, and after an interruption between rounds
(resumed by rerunning the same command) or a SIGKILL in a round."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from spvmpi.ensemble import taskfile
from spvmpi.refine import run as refine_run
from refine_jobs import BRACKETED_JOB as JOB  # noqa: E402
from test_mpi_runs import MPIEXEC, ROOT, _env, compiled_engine, need_mpiexec  # noqa: F401 (autouse warm-up)


def _cmd(job: Path, ranks: int | None) -> list[str]:
    run = [sys.executable, "-m", "spvmpi", "run", str(job), "--quiet"]
    return run + ["--no-mpi"] if ranks is None else [str(MPIEXEC), "-n", str(ranks), *run]


def _job(tmp_path: Path, name: str) -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(JOB.format(out=tmp_path / name))
    return p


def _run(job: Path, ranks: int | None) -> None:
    p = subprocess.run(_cmd(job, ranks), cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr


def _lines(run_dir: Path) -> list:
    rep = json.loads((run_dir / "refine.json").read_text())
    return [{k: row.get(k) for k in ("line", "status", "points", "value", "err")} for row in rep["lines"]]


def _data(run_dir: Path) -> dict:
    out = {}
    for p in sorted((run_dir / "tasks").glob("*.h5")):
        d = taskfile.read_task(p)
        out[p.name] = {f"{g}/{k}": np.asarray(v) for g in taskfile.GROUPS for k, v in d[g].items()}
    return out


def _same(a: Path, b: Path) -> None:
    assert _lines(a) == _lines(b)
    da, db = _data(a), _data(b)
    assert sorted(da) == sorted(db)
    for name in da:
        assert sorted(da[name]) == sorted(db[name])
        for k in da[name]:
            assert np.array_equal(da[name][k], db[name][k]), (name, k)


@need_mpiexec
def test_refine_serial_equals_two_ranks_and_resumes(tmp_path):
    serial, mpi, resumed = (_job(tmp_path, n) for n in ("serial", "mpi", "resumed"))
    _run(serial, None)
    assert len(_lines(tmp_path / "serial")[0]["points"]) > 3  # it refined beyond round 0
    recorded = json.loads((tmp_path / "serial" / refine_run.ANALYSIS_FILE).read_text())
    rules = refine_run.load(str(_job(tmp_path, "settings")))[1].rules  # the job's (default) planner rules
    assert recorded == json.loads(json.dumps(refine_run.analysis_settings(rules)))  # what it planned with
    _run(mpi, 2)
    _same(tmp_path / "serial", tmp_path / "mpi")
    # an interruption between rounds 1 and 2, then the same command again
    rep = refine_run.run_refine(str(resumed), use_mpi=False, progress=False, stop_after=1)
    assert rep["status"] == "paused"
    _run(resumed, 2)
    _same(tmp_path / "serial", tmp_path / "resumed")


def test_refine_resumes_after_sigkill(tmp_path):
    ref, killed = _job(tmp_path, "ref"), _job(tmp_path, "killed")
    _run(ref, None)
    p = subprocess.Popen(_cmd(killed, None), cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    tasks = tmp_path / "killed" / "tasks"
    t0 = time.monotonic()
    while time.monotonic() - t0 < 120 and p.poll() is None:  # kill in round 1 (round 0: 3 tasks)
        if tasks.is_dir() and len(list(tasks.glob("*.h5"))) > 3:
            break
        time.sleep(0.02)
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    assert not (tmp_path / "killed" / "refine.json").exists()  # killed before its end
    _run(killed, None)
    _same(tmp_path / "ref", tmp_path / "killed")


def test_refine_report_names_the_lines_and_their_cost(tmp_path):
    """``spvmpi run --report`` on a refine job: RUN/report/REPORT.md from analysis.paper_scale,
    with the located line and the cost table; the reduced data beside it."""
    job = _job(tmp_path, "reported")
    p = subprocess.run(_cmd(job, None) + ["--report"], cwd=ROOT, env=_env(), capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    report = (tmp_path / "reported" / "report" / "REPORT.md").read_text()
    line = _lines(tmp_path / "reported")[0]
    assert f"| reported | 16 | 0.5 | 0.01 | p_c(J=0) | {line['value']:.4f} ± {line['err']:.2g} |" in report
    assert "| run | N | D_r | dt | lines | tasks |" in report
    assert (tmp_path / "reported" / "report" / "reduced" / "reported.json").exists()
