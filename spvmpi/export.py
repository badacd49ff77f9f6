"""``spvmpi export RUN_DIR --format gsd [--out DIR]``: one trajectory file per task.

Each finished task with frames (positions and θ) becomes ``DIR/<task_id>.gsd`` (default
``RUN_DIR/gsd``), in the conventions of :mod:`spvmpi.io.gsd` (:func:`task_to_gsd`). Only task files that pass
the one reader's checks are exported (:mod:`spvmpi.ensemble.reader`); the others, and tasks
without frames, are listed and skipped. A bad run folder exits 2 with one line and writes
nothing; an output that cannot be written exits 2 (3 for a full disk) with one line.
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from spvmpi._argtypes import print_error
from spvmpi.ensemble.taskfile import read_task
from spvmpi.io import gsd as G
from spvmpi.io.atomic import remove_stale_temporaries

__all__ = ["task_to_gsd", "export_run", "main"]

FORMATS = ("gsd",)


def _task_files(run_dir: Path) -> list[Path]:
    from spvmpi.ensemble.taskfile import task_files

    return task_files(run_dir)


def task_to_gsd(task_path: str | Path, out_path: str | Path) -> Path | None:
    """One GSD file with every frame of a task file (``RUN_DIR/tasks/<id>.h5``, layout in
    docs/ARCHITECTURE.md). Returns None (writes nothing) when the task has no frames with both
    positions and θ. Frame k is at engine step ``equilibration_steps + frames/step[k]``; the
    production step, dt and the model parameters go in the log (``spvmpi/...``)."""
    task = read_task(task_path)
    fr, at = task["frames"], task["attrs"]
    if not fr or "positions" not in fr or "theta" not in fr or len(fr["step"]) == 0:
        return None
    eq = int(at.get("equilibration_steps", 0))
    log = {f"spvmpi/{k}": np.float64(at[k]) for k in ("dt", "p0", "J", "v0", "Dr", "KA", "KP",
                                                      "A0", "mu") if k in at}
    log["spvmpi/equilibration_steps"] = np.int64(eq)
    steps = np.asarray(fr["step"], dtype=np.int64) + eq
    pos, th = fr["positions"], fr["theta"]
    box = float(at.get("box_size", math.sqrt(int(at["n_cells"]))))
    last = None
    state = task.get("state")
    if state is not None and at.get("status") == "done":
        state = dict(state)
        rng = str(state.pop("rng_state"))
        st = G.engine_state(state, int(at["n_cells"]))
        last = {**G.state_log(state), G.RNG: np.frombuffer(rng.encode(), dtype=np.uint8)}
        if int(st.step) != steps[-1]:  # the schedule ends before the final state
            u, t = G.user_order(st)
            steps, pos, th = np.append(steps, int(st.step)), np.concatenate([pos, u[None]]), \
                np.concatenate([th, t[None]])
    return G.write_frames(out_path, steps, pos, th, box, log, last)



def export_run(run_dir: str | Path, out_dir: str | Path | None = None,
               fmt: str = "gsd") -> dict[str, list]:
    """Write one file per task of ``run_dir`` that passes the reader's checks
    (:func:`spvmpi.ensemble.reader.check_folder`); returns {"written": [paths], "skipped":
    [(task_id, why)]}: failed, shorter, damaged or foreign files and tasks without frames."""
    from spvmpi.ensemble.reader import check_folder

    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {list(FORMATS)}, got {fmt!r}")
    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run_dir / fmt
    check = check_folder(run_dir)
    if out.is_dir():  # a killed export's half-written files (spvmpi.io.atomic's naming)
        remove_stale_temporaries(out, f".{fmt}")
    skipped = [(Path(name).stem, why if kind == "bad" else f"{kind}: {why}")
               for name, why, kind in check.left_out]
    written = []
    for p, _ in check.usable:
        path = task_to_gsd(p, out / f"{p.stem}.gsd")
        if path is None:
            skipped.append((p.stem, "no frames with positions and theta"))
        else:
            written.append(path)
    return {"written": written, "skipped": skipped}


class _Terminated(Exception):
    """SIGTERM during an export (raised so that the temporary file being written is removed)."""


@contextmanager
def _terminate_as_exit() -> Iterator[None]:
    """SIGTERM raises :class:`_Terminated` inside the block (main thread only)."""
    def handler(signum, frame):
        raise _Terminated

    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: leave the signal alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="spvmpi export",
                                 description="Export a run folder's task frames as trajectories.")
    ap.add_argument("run_dir", help="run folder with tasks/*.h5")
    ap.add_argument("--format", default="gsd", help=f"one of {', '.join(FORMATS)} (default gsd)")
    ap.add_argument("--out", default=None, help="output folder (default RUN_DIR/<format>)")
    args = ap.parse_args(argv)
    run_dir = Path(args.run_dir)
    if args.format not in FORMATS:
        print_error(f"--format must be one of {list(FORMATS)}, got {args.format!r}")
        return 2
    if not _task_files(run_dir):
        print_error(f"RUN_DIR {run_dir} has no task files (tasks/*.h5)")
        return 2
    try:
        with _terminate_as_exit():
            res = export_run(run_dir, args.out, args.format)
    except _Terminated:
        print_error("export stopped by SIGTERM: the files written are complete, none half-written; "
                    "run it again to finish")
        return 128 + signal.SIGTERM
    except OSError as err:  # an output folder that cannot be made or written, a full disk
        print_error(f"cannot write the export: {err.strerror or err}"
                    f"{f' ({err.filename})' if err.filename else ''}")
        return 3 if getattr(err, "errno", None) in (28, 122) else 2
    for tid, why in res["skipped"]:
        print(f"skipped {tid}: {why}", file=sys.stderr)
    out = Path(args.out) if args.out else run_dir / args.format
    print(f"exported {len(res['written'])} task(s) to {out} ({len(res['skipped'])} skipped)")
    return 0 if res["written"] or not res["skipped"] else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
