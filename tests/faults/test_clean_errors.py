"""Every user-facing failure: one line ``error: ...``, a documented exit status, nothing written."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from spvmpi import cli

ROOT = Path(__file__).resolve().parents[2]
JOB = 'n_cells = [16]\np0 = 3.8\nJ = 0.0\nseed = 1\nproduction_steps = 20\n'


def _run_cli(capsys, *argv) -> tuple[int, str]:
    rc = cli.main(list(argv))
    return rc, capsys.readouterr().err


@pytest.mark.parametrize("label,output,message", [
    ("under a file", "{tmp}/afile/x", "Not a directory"),
    ("NUL byte", "{tmp}/a\\u0000b", "embedded null byte"),
    ("too long", "{tmp}/" + "a" * 300, "File name too long"),
])
def test_bad_output_paths(tmp_path, capsys, label, output, message):
    (tmp_path / "afile").write_text("x")
    job = tmp_path / "job.toml"
    job.write_text(JOB + f'output = "{output.format(tmp=tmp_path)}"\n')
    rc, err = _run_cli(capsys, "run", str(job), "--no-mpi", "--quiet")
    assert rc == 2 and err.startswith("error: output: ") and message in err and err.count("\n") == 1


@pytest.mark.parametrize("label,text,message", [
    ("p0 nan", JOB.replace("p0 = 3.8", "p0 = nan"), "p0: must be a finite number, got nan"),
    ("dt inf", JOB + "dt = inf\n", "dt: must be a number > 0, got inf"),
    ("duplicate key", JOB + "J = 1.0\n", "key 'J' is given twice"),
    ("huge num", JOB.replace("p0 = 3.8", "p0 = {start = 3.0, stop = 4.0, num = 1000000000000}"),
     "p0.num: must be an integer in [1, 1000000]"),
    ("huge replicas", JOB + "replicas = 1000000000000\n", "replicas: must be an integer in [1, 1000000]"),
    ("huge step range", JOB.replace("J = 0.0", "J = {start = 0.0, stop = 1.0, step = 1e-13}"),
     "J.step: the range has more than 1000000 values"),
    ("observables empty", JOB + "observables = []\n", "observables: empty"),
    ("series without production", JOB.replace("production_steps = 20", "production_steps = 0\n"
                                              "equilibration_steps = 10"), "production_steps: must be >= 1"),
    ("msd with frame 0 only", JOB + 'observables = ["msd"]\n[frames]\nevery = 100\n',
     "frames: the only frame would be production step 0"),
    ("too many tasks", JOB.replace("p0 = 3.8", "p0 = {start = 3.0, stop = 4.0, num = 1000000}")
     .replace("J = 0.0", "J = {start = 0.0, stop = 1.0, num = 100}"), "limits: 1e+08 tasks > 1e+06"),
    ("frames beyond memory", JOB.replace("production_steps = 20", "production_steps = 1000000000")
     .replace("n_cells = [16]", "n_cells = [400]") + 'observables = ["msd"]\n[frames]\nevery = 1\n',
     "of memory, this machine has"),
])
def test_bad_jobs_one_line_exit_2_nothing_written(tmp_path, capsys, label, text, message):
    job = tmp_path / "job.toml"
    job.write_text(text + f'output = "{tmp_path / "out"}"\n' if "[frames]" not in text else
                   f'output = "{tmp_path / "out"}"\n' + text)
    rc, err = _run_cli(capsys, "run", str(job), "--no-mpi", "--quiet")
    assert rc == 2 and err.startswith("error: ") and message in err, err
    assert err.count("\n") == 1 and not (tmp_path / "out").exists()


def test_scheme_beyond_its_stable_range_warns(tmp_path, capsys, job_file):
    job = job_file(J=300.0, output=tmp_path / "out")
    rc, err = _run_cli(capsys, "run", "--dry-run", str(job))
    assert rc == 0 and "warning: scheme 'euler' is unstable for J·dt > 2" in err and "J·dt = 3" in err


def test_bad_option_values(tmp_path, capsys, job_file):
    job = job_file(output=tmp_path / "out")
    for bad in ("inf", "nan", "-1"):
        with pytest.raises(SystemExit) as exc:
            cli.main(["run", str(job), "--dry-run", "--rate", bad])
        assert exc.value.code == 2
    assert "--rate" in capsys.readouterr().err


def test_tilde_expanded_and_terminal_escapes_sanitised(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))
    job = tmp_path / "job.toml"
    job.write_text(JOB + 'output = "~/run"\nname = "evil\\u001b]0;owned\\u0007\\u001b[31m"\n')
    rc, _ = _run_cli(capsys, "run", str(job), "--no-mpi", "--quiet")
    assert rc == 0 and (tmp_path / "run" / "job.json").exists() and not Path("~").exists()
    assert cli.main(["status", "~/run"]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\x07" not in out and "evil?]0;owned??[31m" in out


def test_internal_error_is_one_line_unless_debug(tmp_path, capsys, monkeypatch, job_file):
    from spvmpi.ensemble import runner

    def bug(*a, **k):
        raise KeyError("a bug")

    monkeypatch.setattr(runner, "run_job", bug)
    job = job_file(output=tmp_path / "out")
    rc, err = _run_cli(capsys, "run", str(job), "--no-mpi")
    assert rc == 70 and err.count("\n") == 1 and "internal error: KeyError: 'a bug'" in err
    rc, err = _run_cli(capsys, "--debug", "run", str(job), "--no-mpi")
    assert rc == 70 and "Traceback" in err


def test_status_of_a_non_run_folder(tmp_path, capsys):
    rc, err = _run_cli(capsys, "status", str(tmp_path))
    assert rc == 2 and "is not an spvmpi run folder" in err
    (tmp_path / "summary.json").write_text("garbage")
    rc, err = _run_cli(capsys, "status", str(tmp_path))
    assert rc == 2 and err.count("\n") == 1


def test_launcher_without_working_mpi4py_stops(tmp_path, job_file):
    """Under mpirun (a PMI variable set) a broken mpi4py is an error, not N serial runs."""
    fake = tmp_path / "fake" / "mpi4py"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('libmpi.so.12: cannot open shared object file')\n")
    job = job_file(output=tmp_path / "out")
    env = dict(os.environ, PMI_RANK="0", PMI_SIZE="2",
               PYTHONPATH=os.pathsep.join([str(fake.parent), os.environ.get("PYTHONPATH", "")]))
    p = subprocess.run([sys.executable, "-m", "spvmpi", "run", str(job), "--quiet"], env=env,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert "mpi: started by an MPI launcher but mpi4py cannot start MPI" in p.stderr
    assert not (tmp_path / "out").exists()
