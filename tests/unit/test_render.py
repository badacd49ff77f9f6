"""`spvmpi render` on a real tiny run: the phase panel from the analysis, one task's final
state and stored frames, and a movie with one frame per stored frame (MP4 and GIF)."""
import numpy as np
import pytest
from PIL import Image
from spvmpi.analysis import render as R
from spvmpi.analysis.pipeline import AnalysisConfig, analyze_run
from toolchain_run import make_tiny_run

from spvmpi.ensemble.taskfile import read_task


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    run = make_tiny_run(tmp_path_factory.mktemp("render"))
    analyze_run(run, config=AnalysisConfig(make_figures=False, n_boot=20))
    return run


def _task(run):
    return sorted((run / "tasks").glob("*_r0.h5"))[0]


def test_final_state_snapshot_is_the_stored_state(run):
    snap = R.task_snapshot(_task(run))
    state = read_task(_task(run))["state"]
    assert snap.n_cells == 16 and snap.velocity is not None
    np.testing.assert_allclose(sum(snap.areas), float(state["box_size"]) ** 2)
    assert "N = 16" in snap.description and "t = 2" in snap.description  # 200 steps × 0.01


def test_phase_panel_and_single_frames(run, tmp_path, capsys):
    assert R.main([str(run), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "phases.png").stat().st_size > 0
    reps = R.phase_representatives(run)
    assert reps and all(p.stem.endswith("_r0") for p in reps.values())
    tid = _task(run).stem
    assert R.main([str(run), "--task", tid, "--frame", "-1", "--color-by", "local_order",
                   "--out", str(tmp_path)]) == 0
    assert (tmp_path / f"{tid}_frame=-1.png").exists()
    assert R.main([str(run), "--task", tid, "--arrows", "velocity", "--color-by", "speed",
                   "--out", str(tmp_path)]) == 0
    assert (tmp_path / f"{tid}_final.png").exists()


@pytest.mark.parametrize("argv, msg", [
    (["--task", "nope"], "no task file"),
    (["--movie"], "need --task"),
    (["--task", "{tid}", "--frame", "99"], "--frame must be in"),
    (["--task", "{tid}", "--fps", "0", "--movie"], "--fps must be >= 1"),
])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(run, tmp_path, capsys, argv, msg):
    argv = [a.format(tid=_task(run).stem) for a in argv]
    assert R.main([str(run), *argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and msg in err[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("fmt", ["gif", "mp4"])
def test_movie_has_one_frame_per_stored_frame(run, tmp_path, capsys, fmt):
    n = len(read_task(_task(run))["frames"]["step"])
    assert n > 3
    tid = _task(run).stem
    if fmt == "mp4":
        imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    assert R.main([str(run), "--task", tid, "--movie", "--format", fmt, "--out", str(tmp_path)]) == 0
    out = tmp_path / f"{tid}.{fmt}"
    assert out.exists()
    if fmt == "gif":
        with Image.open(out) as im:
            assert im.n_frames == n
    else:
        assert imageio_ffmpeg.count_frames_and_secs(str(out))[0] == n
    assert f"{n}/{n} frames" in capsys.readouterr().err  # the progress bar reached the end


def test_the_runs_report_shows_one_snapshot_per_phase(run, tmp_path, capsys):
    assert R.report_main([str(run), "--out", str(tmp_path)]) == 0
    md = (tmp_path / "theory_report.md").read_text()
    assert "## The tissue in each phase" in md and (tmp_path / "phases.png").exists()
    phases = R.phase_representatives(run)
    assert f"({len(phases)} of 4)" in md
    for name in phases:  # the caption names what was drawn, from the run
        assert f"{name}: N = 16, p0 = " in md


def test_phase_panel_prints_each_representatives_run_phi(run):
    """The φ printed on each panel is the analysis' time- and replica-averaged φ of the very
    state point whose snapshot the panel shows (issue 26)."""
    import json

    points = json.loads((run / "analysis" / "analysis.json").read_text())["points"]
    reps, order = R.phase_representatives(run), R.phase_order(run)
    assert set(order) == set(reps)
    for name, path in reps.items():
        snap = R.task_snapshot(path)
        (p,) = [q for q in points if q.get("phase") == name and f"p0={q['p0']:g}_J={q['J']:g}_" in path.name]
        assert order[name] == (p["phi"], p["phi_err"]) and 0.0 <= snap.polar_order()[0] <= 1.0
