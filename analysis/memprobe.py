"""Measure the peak memory of :func:`analysis.pipeline.analyze_run` on synthetic run folders.

``python -m spvmpi.analysis.memprobe [--tasks 100] [--cells 400] [--tmp DIR]`` writes a synthetic run
(:func:`analysis.synthetic.write_synthetic_run`, one replica per (p0, J) point, frames on
``frame_schedule(total_steps, origin_every, max_lag, per_decade)``) into a temporary folder,
runs the analysis under ``tracemalloc`` (which sees Python objects and numpy buffers) and
reports the traced peak, the process's maximum resident set size (``resource.getrusage``) and
the size of one task's frames. The figure quoted in docs/ANALYSIS.md comes from this script.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

from .pipeline import AnalysisConfig, analyze_run
from .schedule import frame_schedule
from .synthetic import write_synthetic_run


def measure(n_tasks: int = 100, n_cells: int = 400, total_steps: int = 100000,
            origin_every: int = 5000, max_lag: int = 20000, per_decade: int = 5,
            tmp: str | None = None, figures: bool = False) -> dict:
    """Write a synthetic run of ``n_tasks`` tasks and return the memory figures (bytes)."""
    side = int(np.ceil(np.sqrt(n_tasks)))
    p0s = tuple(np.round(np.linspace(3.5, 4.0, side), 4))
    Js = tuple(np.round(np.linspace(0.0, 3.0, int(np.ceil(n_tasks / side))), 4))
    steps = frame_schedule(total_steps, origin_every, max_lag, per_decade)
    with tempfile.TemporaryDirectory(dir=tmp) as d:
        run = Path(d) / "run"
        t0 = time.perf_counter()
        paths = write_synthetic_run(run, p0s=p0s, Js=Js, n_cells=n_cells, replicas=1,
                                    frame_steps=steps, n_series=10000, seed=1)
        t_write = time.perf_counter() - t0
        file_bytes = sum(p.stat().st_size for p in paths)
        cfg = AnalysisConfig(make_figures=figures, figure_formats=("png",), n_boot=100)
        tracemalloc.start()
        t0 = time.perf_counter()
        analyze_run(run, config=cfg)
        t_an = time.perf_counter() - t0
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    return dict(n_tasks=len(paths), n_cells=n_cells, n_frames=int(steps.size),
                frames_bytes_per_task=int(steps.size * n_cells * 3 * 8),
                files_bytes=int(file_bytes), traced_peak_bytes=int(peak), max_rss_bytes=int(rss),
                analyze_s=t_an, write_s=t_write, figures=figures)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m spvmpi.analysis.memprobe")
    ap.add_argument("--tasks", type=int, default=100)
    ap.add_argument("--cells", type=int, default=400)
    ap.add_argument("--tmp", default=None)
    ap.add_argument("--figures", action="store_true")
    a = ap.parse_args(argv)
    r = measure(a.tasks, a.cells, tmp=a.tmp, figures=a.figures)
    mb = 1024.0 ** 2
    print(f"tasks={r['n_tasks']} N={r['n_cells']} n_frames/task={r['n_frames']} "
          f"frames/task={r['frames_bytes_per_task'] / mb:.1f} MiB files={r['files_bytes'] / mb:.0f} MiB "
          f"traced peak={r['traced_peak_bytes'] / mb:.1f} MiB max RSS={r['max_rss_bytes'] / mb:.0f} MiB "
          f"analyze={r['analyze_s']:.0f} s figures={r['figures']}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
