"""Progress lines: a task being extended is not reported done before it ran, and a finished
run run again says so instead of a rate of 0 and an unknown ETA."""
import json

from spvmpi.ensemble.progress import FinishedTasks, Progress


def _write(run, tid, **row):
    (run / "status" / f"{tid}.json").write_text(json.dumps({"task_id": tid, **row}))


def _read(run, tid):
    return json.loads((run / "status" / f"{tid}.json").read_text())


def _printed(ft, capsys):
    ft.print_fresh(tty=False)
    return [line.split()[1] for line in capsys.readouterr().err.splitlines()]


def test_extended_tasks_are_reported_once_they_finish_again(tmp_path, capsys):
    (tmp_path / "status").mkdir()
    _write(tmp_path, "a", status="done", production_steps=100, wall_time_s=1.0)
    _write(tmp_path, "b", status="done", production_steps=100, wall_time_s=1.0)
    _write(tmp_path, "old", status="done", production_steps=100, wall_time_s=1.0)  # not run now
    ft = FinishedTasks(tmp_path, _read, {"a", "b"})
    assert _printed(ft, capsys) == []  # before any work: nothing has finished
    assert set(ft.rows) == {"a", "b", "old"}  # the summary still sees every row
    _write(tmp_path, "a", status="done", production_steps=200, wall_time_s=2.0)
    assert _printed(ft, capsys) == ["a"]
    assert _printed(ft, capsys) == []
    _write(tmp_path, "b", status="failed", production_steps=200, reason="x")
    assert _printed(ft, capsys) == ["b"]


def test_new_tasks_are_reported_at_once(tmp_path):
    (tmp_path / "status").mkdir()
    ft = FinishedTasks(tmp_path, _read, {"n"})
    _write(tmp_path, "n", status="done")
    assert [r["task_id"] for r in ft.fresh()] == ["n"]


def test_rerun_of_a_finished_run_says_nothing_is_left(capsys):
    Progress(32, 0, 0, enabled=True).show(0, 0, force=True, note="")
    err = capsys.readouterr().err
    assert "[32/32 tasks] nothing left to run" in err and "ETA" not in err
    p = Progress(4, 4, 1000, enabled=True)
    p.show(0, 0, force=True, note="")
    assert "starting" in capsys.readouterr().err
    p.show(1, 500, force=True, note="")
    assert "cell-steps/s" in capsys.readouterr().err


def test_checkpoint_step_is_read_from_the_attributes(tmp_path):
    import numpy as np

    from spvmpi.ensemble import taskfile

    path = tmp_path / "c.h5"
    assert taskfile.checkpoint_step(path) == 0  # none: the task starts from step 0
    taskfile.save_checkpoint(path, {"x": np.zeros(3)}, {}, {"step": 37})
    assert taskfile.checkpoint_step(path) == 37
    path.write_bytes(b"damaged")
    assert taskfile.checkpoint_step(path) == 0
