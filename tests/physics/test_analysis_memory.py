"""Streaming: the analysis' peak memory must not grow with the number of task files."""

import tracemalloc

import pytest

from spvmpi.analysis.pipeline import AnalysisConfig, analyze_run
from spvmpi.analysis.schedule import frame_schedule
from spvmpi.analysis.synthetic import write_synthetic_run


def traced_peak(run_dir):
    tracemalloc.start()
    analyze_run(run_dir, config=AnalysisConfig(make_figures=False, n_boot=20))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak


@pytest.mark.slow
def test_peak_memory_independent_of_task_count(tmp_path):
    # 3 vs 12 tasks at N = 100 with ~190 frames each (0.45 MiB of frames per task): if frames
    # were accumulated, 12 tasks would need >= 4 MiB more than 3; we allow 25 % growth
    # (per-task curves and scalars are kept, a few kB each).
    steps = frame_schedule(20000, 2000, 4000, 5)
    kw = dict(n_cells=100, replicas=1, frame_steps=steps, n_series=2000)
    write_synthetic_run(tmp_path / "a", p0s=(3.6, 4.0, 4.1), Js=(0.0,), **kw)
    write_synthetic_run(tmp_path / "b", p0s=(3.6, 3.7, 4.0, 4.1), Js=(0.0, 1.0, 2.0), **kw)
    p_small = traced_peak(tmp_path / "a")
    p_large = traced_peak(tmp_path / "b")
    frames_per_task = steps.size * 100 * 3 * 8
    assert p_large < 1.25 * p_small + 0.5 * frames_per_task, (p_small, p_large)
