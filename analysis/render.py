"""``spvmpi render RUN_DIR``: pictures and movies of the tissue from a run folder.

* ``spvmpi render RUN`` writes ``RUN/render/phases.png``: one snapshot per phase the analysis
  found (the paper's Fig. 1), each the final state of replica 0 of the state point deepest in
  its phase's corner of the (p0, J) plane (:func:`phase_representatives`);
* ``--task ID [--frame K]`` one task's stored frame K (default: its final state);
* ``--task ID --movie`` one picture per stored frame of the task, as MP4 when an ffmpeg is
  available (the ``imageio-ffmpeg`` wheel, or one on PATH), else as GIF (Pillow), with a
  progress bar on stderr.

Snapshots are drawn by :mod:`spvmpi.analysis.snapshots` from the engine's own tessellation.
Frames hold positions, and θ when the job asked for an observable that needs θ frames
(``msd_theta``, ``alpha2``); without θ the cells are drawn without arrows, coloured by their
shape index. Bad input exits 2 with one line ``error: ...`` and writes nothing.
Units: length √A0, time 1/(μ K_A A0).
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np

from spvmpi._argtypes import print_error

from . import snapshots as S
from .figures import PHASES, save

__all__ = [
    "main",
    "movie_writer",
    "phase_order",
    "phase_representatives",
    "phase_snapshots",
    "render_phases",
    "report_main",
    "snapshot_section",
    "task_movie_frames",
    "task_snapshot",
    "write_movie",
    "write_report",
]

_PARAMS = ("p0", "J", "v0", "Dr", "KA", "KP", "A0", "mu")


class RenderError(ValueError):
    """Bad input to ``spvmpi render`` (exit 2)."""


def _params(attrs: dict):
    from spvmpi.engine.params import ModelParams

    return ModelParams(**{k: float(attrs[k]) for k in _PARAMS if k in attrs})


def _read(task_path: Path) -> dict:
    from spvmpi.ensemble.taskfile import read_task

    if not task_path.exists():
        raise RenderError(f"--task: no task file {task_path}")
    task = read_task(task_path)
    if task["attrs"].get("status") != "done":
        raise RenderError(f"--task: task {task_path.stem} is not finished "
                          f"(status {task['attrs'].get('status')!r})")
    return task


def _describe(attrs: dict, production_step: int | None) -> str:
    t = None if production_step is None else production_step * float(attrs["dt"])
    return S.describe(int(attrs["n_cells"]), float(attrs["p0"]), float(attrs["J"]), t)


def task_snapshot(task_path, frame: int | None = None) -> S.Snapshot:
    """The snapshot of a finished task file: its final state (``frame=None``: the engine's
    own stored triangulation, positions and θ) or stored frame ``frame`` (negative counts from
    the end). Titled with N, p0, J and the production time t = step·dt."""
    from spvmpi.engine.tissue import Tissue

    task = _read(Path(task_path))
    at = task["attrs"]
    prm = _params(at)
    if frame is None:
        state = task["state"]
        if state is None:
            raise RenderError(f"task {Path(task_path).stem} holds no final state")
        tissue = Tissue.from_state(state)
        step = int(state["step"]) - int(at.get("equilibration_steps", 0))
        return S.snapshot_of_tissue(tissue, prm, _describe(at, step))
    fr = task["frames"] or {}
    n = len(fr.get("step", ()))
    if not -n <= frame < n:
        raise RenderError(f"--frame must be in [{-n}, {n - 1}] for task {Path(task_path).stem} "
                          f"({n} stored frames), got {frame}")
    return _frame_snapshot(fr, at, prm, frame)


def _frame_snapshot(fr: dict, at: dict, prm, k: int) -> S.Snapshot:
    L = float(at.get("box_size", np.sqrt(int(at["n_cells"]))))
    theta = fr["theta"][k] if "theta" in fr else None
    return S.snapshot(fr["positions"][k], L, theta, prm, _describe(at, int(fr["step"][k])))


def task_movie_frames(task_path) -> list[S.Snapshot]:
    """One snapshot per stored frame of a finished task, in step order."""
    task = _read(Path(task_path))
    fr = task["frames"] or {}
    if "positions" not in fr or len(fr.get("step", ())) == 0:
        raise RenderError(f"task {Path(task_path).stem} stores no position frames: the job "
                          "needs an observable with frames (msd, msd_theta, ...)")
    prm = _params(task["attrs"])
    return [_frame_snapshot(fr, task["attrs"], prm, k) for k in range(len(fr["step"]))]


# ------------------------------------------------------------------------- phases of a run
def phase_representatives(run_dir) -> dict[str, Path]:
    """For each phase in ``RUN/analysis/analysis.json``, the task file of replica 0 of the
    state point deepest in the phase's corner of the (p0, J) plane: among the points of the
    largest N in that phase, the one with the highest sum of the ranks of p0 (low for solid,
    high for liquid) and J (high for flocking, low for stationary)."""
    from spvmpi.ensemble.taskfile import read_attrs, task_files

    run_dir = Path(run_dir)
    path = run_dir / "analysis" / "analysis.json"
    if not path.exists():
        raise RenderError(f"{run_dir} has no analysis (run `spvmpi analyze {run_dir}` first)")
    best = _representative_points(json.loads(path.read_text()).get("points", []))
    files = {}
    for f in task_files(run_dir):
        a = read_attrs(f)
        if int(a.get("replica", 0)) == 0 and a.get("status") == "done":
            files[(int(a["n_cells"]), float(a["p0"]), float(a["J"]))] = f
    return {name: files[key] for name, p in best.items()
            if (key := (int(p["N"]), float(p["p0"]), float(p["J"]))) in files}


def _representative_points(points: list) -> dict[str, dict]:
    """Phase name -> the analysis point of :func:`phase_representatives`."""
    points = [p for p in points if p.get("phase") in PHASES]
    if not points:
        return {}
    N = max(p["N"] for p in points)
    points = [p for p in points if p["N"] == N]
    p0s, Js = sorted({p["p0"] for p in points}), sorted({p["J"] for p in points})
    best: dict[str, dict] = {}
    for p in points:
        name = p["phase"]
        rp, rJ = p0s.index(p["p0"]), Js.index(p["J"])
        score = (rp if "liquid" in name else -rp) + (rJ if "flocking" in name else -rJ)
        if name not in best or score > best[name][0]:
            best[name] = (score, p)
    return {name: p for name, (_, p) in best.items()}


def phase_order(run_dir) -> dict[str, tuple[float, float]]:
    """Phase name -> (φ, its error) of the representative state point (time- and replica-
    averaged, ``RUN/analysis/analysis.json``); phases without φ are left out."""
    path = Path(run_dir) / "analysis" / "analysis.json"
    if not path.exists():
        return {}
    best = _representative_points(json.loads(path.read_text()).get("points", []))
    return {name: (float(p["phi"]), float(p.get("phi_err", math.nan))) for name, p in best.items()
            if p.get("phi") is not None}


def phase_snapshots(run_dir) -> dict[str, S.Snapshot]:
    """The final-state snapshot of each phase's representative (:func:`phase_representatives`)."""
    return {k: task_snapshot(v) for k, v in phase_representatives(run_dir).items()}


def render_phases(run_dir, path=None, color_by: str = "velocity_cos_mean", arrows: str = "polarity",
                  snaps: dict | None = None, formats=None) -> list:
    """The four-phase panel of a run (``snaps``, default :func:`phase_snapshots`) written to
    ``path`` (default ``RUN/render/phases``, .png and .pdf, or ``formats``); returns the files
    ([] when the analysis labelled no point)."""
    run_dir = Path(run_dir)
    snaps = phase_snapshots(run_dir) if snaps is None else snaps
    if not snaps:
        return []
    fig = S.draw_phase_snapshots(snaps, color_by=color_by, arrows=arrows, phi=phase_order(run_dir))
    return save(fig, path or run_dir / "render" / "phases", formats)


# ------------------------------------------------------------------------------- movies
def movie_writer(fps: int, prefer: str = "mp4"):
    """(writer, extension): matplotlib's FFMpegWriter with the imageio-ffmpeg binary or an
    ffmpeg on PATH, else the PillowWriter (GIF)."""
    import matplotlib
    from matplotlib import animation

    exe = None
    if prefer == "mp4":
        try:
            import imageio_ffmpeg

            exe = imageio_ffmpeg.get_ffmpeg_exe()
        except (ImportError, RuntimeError):
            exe = shutil.which("ffmpeg")
    if exe:
        matplotlib.rcParams["animation.ffmpeg_path"] = exe
        return animation.FFMpegWriter(fps=fps, codec="libx264",
                                      extra_args=["-pix_fmt", "yuv420p"]), ".mp4"
    return animation.PillowWriter(fps=fps), ".gif"


def _progress(k: int, n: int, stream) -> None:
    width = 30
    done = int(width * k / n)
    stream.write(f"\rrender movie [{'#' * done}{'.' * (width - done)}] {k}/{n} frames")
    if k == n:
        stream.write("\n")
    stream.flush()


def write_movie(snaps: list, path, color_by: str = "shape_index", arrows: str = "polarity",
                fps: int = 8, fmt: str = "mp4", progress: bool = True) -> Path:
    """One movie frame per snapshot (one colour scale over all), written to ``path`` with the
    extension of the writer used (:func:`movie_writer`); returns the file. ``progress``: a
    progress bar on stderr."""
    from matplotlib.figure import Figure

    if not snaps:
        raise RenderError("no frames to render")
    if snaps[0].theta is None and (arrows != "none" or color_by != "shape_index"):
        color_by, arrows = "shape_index", "none"  # the frames hold no θ
    writer, ext = movie_writer(fps, fmt)
    path = Path(path)
    path = path.parent / (path.name + ext)  # names hold dots (p0=3.7): never with_suffix
    path.parent.mkdir(parents=True, exist_ok=True)
    clim = S.colour_limits(color_by, [s.quantity(color_by) for s in snaps])
    fig = Figure(figsize=(5.6, 4.6), layout="constrained")
    ax = fig.subplots()
    S.draw_tissue(snaps[0], color_by, arrows, ax=ax, clim=clim)
    # keep the frame size fixed: the colour bar stays, only the main axes are redrawn
    fig.set_layout_engine("none")
    with writer.saving(fig, str(path), dpi=100):
        for k, snap in enumerate(snaps):
            ax.clear()
            S.draw_tissue(snap, color_by, arrows, ax=ax, clim=clim, colorbar=False)
            writer.grab_frame()
            if progress:
                _progress(k + 1, len(snaps), sys.stderr)
    return path


# ------------------------------------------------------------------- the run's report
def snapshot_section(run_dir: Path, out: Path) -> list[str]:
    """The report's section with one snapshot per phase the analysis found, its caption naming
    the state points and times drawn; [] when no point is labelled."""
    try:
        snaps = phase_snapshots(run_dir)
    except RenderError:
        return []
    if not render_phases(run_dir, out / "phases", snaps=snaps):
        return []
    drawn = [f"{name}: {snaps[name].description}" for name in S.PANEL_ORDER if name in snaps]
    return ["", "## The tissue in each phase", "",
            "![one snapshot per phase](phases.png)", "",
            f"Final states of replica 0 of one state point per phase found ({len(snaps)} of 4), "
            "the point deepest in its phase's corner of the (p0, J) plane: " + "; ".join(drawn)
            + " (t in 1/(μ K_A A0) since the start of production). Colour: cos φ of each cell's "
            "velocity direction (as the paper's Fig. 1); arrows: the polarities. `spvmpi render "
            + Path(run_dir).as_posix() + "` draws the same panel (and `--task ID --movie` a "
            "task's movie).", ""]


def write_report(run_dir, out_dir=None, analysis_dir=None) -> dict:
    """:func:`spvmpi.analysis.report.write` (theory against simulation) with the section of the
    tissue's pictures (:func:`snapshot_section`) appended to its Markdown."""
    from .report import write

    res = write(run_dir, out_dir, analysis_dir)
    run_dir = Path(run_dir)
    section = snapshot_section(run_dir, Path(out_dir) if out_dir else run_dir / "report")
    if section:
        md = Path(res["paths"]["markdown"])
        md.write_text(md.read_text() + "\n".join(section) + "\n")
        res["paths"]["phases"] = md.parent / "phases.png"
    return res


def report_main(argv=None) -> int:
    """``spvmpi report``, pictures included (:func:`write_report`)."""
    from .report import main as report

    return report(argv, write_fn=write_report)


# ---------------------------------------------------------------------------------- CLI
def files_or_error(make, errors=(RenderError, ValueError)) -> int:
    """Run ``make()`` (returning the files it wrote), print each file, return 0; on ``errors``
    print the one error line and return 2 (nothing more is written)."""
    try:
        files = make()
    except errors as e:
        print_error(str(e))
        return 2
    for f in files:
        print(f"wrote {f}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="spvmpi render", description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", help="run folder (with tasks/*.h5)")
    ap.add_argument("--task", default=None, help="task id (a file name in RUN/tasks without .h5)")
    ap.add_argument("--frame", type=int, default=None,
                    help="stored frame index of --task (negative from the end; default the final state)")
    ap.add_argument("--movie", action="store_true", help="every stored frame of --task as a movie")
    ap.add_argument("--color-by", default=None, choices=sorted(S.QUANTITIES),
                    help="per-cell colour (default velocity_cos_mean for the phase panel: the "
                         "paper's Fig. 1 colour, cos of the velocity angle, taken against the frame's "
                         "mean direction; shape_index otherwise)")
    ap.add_argument("--arrows", default="polarity", choices=S.ARROWS)
    ap.add_argument("--format", default="mp4", choices=("mp4", "gif"),
                    help="movie format (mp4 needs ffmpeg, else GIF is written)")
    ap.add_argument("--fps", type=int, default=8, help="movie frames per second (>= 1)")
    ap.add_argument("--out", default=None, help="output folder (default RUN/render)")
    args = ap.parse_args(argv)
    return files_or_error(lambda: _render(args))


def _render(args) -> list:
    run_dir = Path(args.run_dir)
    out = Path(args.out) if args.out else run_dir / "render"
    if not (run_dir / "tasks").is_dir():
        raise RenderError(f"RUN_DIR {run_dir} is not a run folder (no tasks/ inside)")
    if args.fps < 1:
        raise RenderError(f"--fps must be >= 1, got {args.fps}")
    if (args.movie or args.frame is not None) and args.task is None:
        raise RenderError("--movie and --frame need --task ID (the ids: ls RUN/tasks)")
    if args.task is None:
        files = render_phases(run_dir, out / "phases", args.color_by or "velocity_cos_mean", args.arrows)
        if not files:
            raise RenderError(f"the analysis of {run_dir} labelled no state point")
        return files
    task = run_dir / "tasks" / f"{args.task}.h5"
    color = args.color_by or "shape_index"
    if args.movie:
        return [write_movie(task_movie_frames(task), out / args.task, color, args.arrows, args.fps,
                            args.format)]
    snap = task_snapshot(task, args.frame)
    tag = "final" if args.frame is None else f"frame={args.frame}"
    return save(S.draw_tissue(snap, color, args.arrows), out / f"{args.task}_{tag}")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
