"""The neighbour-relative melting criterion D_nn (analysis.melting) at small real state points:
N = 16 engine runs of a solid (p0 = 3.1; at rest, J = 0, and flocking, J = 2) and a liquid
(p0 = 3.9). The solid must stay below the paper's 10⁻³ in D_nn as in D_self, the liquid above,
and in the liquid the neighbours separate as fast as the cells move (D_nn ≈ D_self within three
combined errors), while the per-task aging and fit-window checks are reported beside them."""
import math

import pytest

from spvmpi import cli
from spvmpi.analysis.load import iter_tasks
from spvmpi.analysis.task_analysis import AnalysisConfig, analyze_task

JOB = """
name = "melting"
n_cells = [16]
p0 = [3.1, 3.9]
J = [0.0, 2.0]
replicas = 2
seed = 77
dt = 0.01
equilibration_steps = 2000
production_steps = 16000
series_every = 8
observables = ["phi", "msd", "d_self", "mss_nn", "melting"]
output = "{out}"

[frames]
origin_every = 500
max_lag = 8000
per_decade = 6
"""


@pytest.mark.slow
def test_d_nn_tells_solid_from_liquid_like_d_self(tmp_path):
    job = tmp_path / "job.toml"
    job.write_text(JOB.format(out=tmp_path / "run"))
    assert cli.main(["run", str(job), "--no-mpi", "--quiet"]) == 0
    cfg = AnalysisConfig(make_figures=False)
    seen = 0
    for h in iter_tasks(tmp_path / "run"):
        sc = analyze_task(h, cfg).scalars
        for k in ("d_self_first_half", "d_self_second_half", "d_self_aging_z", "d_self_early_window"):
            assert k in sc
        ds, nn = sc["d_self"], sc["d_nn"]
        if h.attrs["p0"] < 3.5:
            assert nn.value < 1e-3 and ds.value < 1e-3
        else:
            assert nn.value > 1e-2 and ds.value > 1e-2
            assert abs(nn.value - ds.value) <= 3 * math.hypot(nn.err, ds.err)
        seen += 1
    assert seen == 8
