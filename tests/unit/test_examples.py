"""The scripts in examples/ run end to end on tiny sizes and write their figures."""
import os
import subprocess
import sys

import pytest

from toolchain_run import make_tiny_run

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _run(script, *args):
    env = dict(os.environ, MPLBACKEND="agg")
    out = subprocess.run([sys.executable, os.path.join(ROOT, "examples", script), *map(str, args)],
                         env=env, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout


def test_tissue_to_figure(tmp_path):
    pytest.importorskip("gsd")
    text = _run("tissue_to_figure.py", "--cells", 16, "--steps", 400, "--out", tmp_path)
    assert (tmp_path / "msd.png").stat().st_size > 1000
    assert len(list(tmp_path.glob("tissue_p0=*.gsd"))) == 2 and "MSD" in text


def test_phase_diagram_pandas(tmp_path):
    pytest.importorskip("pandas")
    run = make_tiny_run(tmp_path / "job")
    text = _run("phase_diagram_pandas.py", run, "--out", tmp_path / "out")
    assert (tmp_path / "out" / "phase_diagram.png").stat().st_size > 1000
    assert "2 points" in text
