"""The whole chain on a small real run: job file → engine → task files → analysis → figures →
theory-vs-simulation report (issue: observables and analysis; the demo of the main job).

N = 64, two p0 on either side of the rigidity transition and two J, 2 replicas, 6000 steps:
small enough for CI, long enough that the liquid's MSD grows well past the solid's.
"""
import json

import numpy as np
import pytest

from spvmpi import cli

JOB = """
name = "chain"
n_cells = [64]
p0 = [3.2, 3.9]
J = [0.0, 2.0]
replicas = 2
seed = 99
dt = 0.01
equilibration_steps = 1000
production_steps = 6000
series_every = 10
observables = ["phi", "chi_phi", "q", "speed", "msd", "d_self", "mss_nn", "msd_theta"]
output = "{out}"

[frames]
origin_every = 2000
max_lag = 4000
per_decade = 6
"""


@pytest.fixture(scope="module")
def chain_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("chain")
    run_dir = root / "run"
    spec = root / "chain.toml"
    spec.write_text(JOB.format(out=run_dir))
    assert cli.main(["run", str(spec), "--no-mpi", "--quiet"]) == 0
    assert cli.main(["analyze", str(run_dir)]) == 0
    assert cli.main(["report", str(run_dir)]) == 0
    return run_dir


def test_task_files_and_figures(chain_run):
    assert len(list((chain_run / "tasks").glob("*.h5"))) == 8
    figs = {p.name for p in (chain_run / "analysis").glob("*.png")}
    assert any(f.startswith("phase_diagram") for f in figs), figs
    assert any(f.startswith("msd") for f in figs), figs
    assert (chain_run / "report" / "theory_report.md").stat().st_size > 500


def test_solid_and_liquid_are_told_apart(chain_run):
    """At J = 0 the p0 = 3.9 liquid diffuses (D_self well above 1e-3) and the p0 = 3.2 solid
    does not; q is below 3.813 in the solid and above it in the liquid."""
    res = json.loads((chain_run / "analysis" / "analysis.json").read_text())
    pts = {(p["p0"], p["J"]): p for p in res["points"]}
    solid, liquid = pts[(3.2, 0.0)], pts[(3.9, 0.0)]
    assert liquid["d_self"] > 10 * max(solid["d_self"], 1e-4), (solid["d_self"], liquid["d_self"])
    assert liquid["d_self"] > 1e-2
    assert solid["q"] < 3.83 < liquid["q"]


def test_alignment_raises_polar_order(chain_run):
    """J = 2 > D_r orders the solid far above the random-orientation level √(π/4N) ≈ 0.11."""
    res = json.loads((chain_run / "analysis" / "analysis.json").read_text())
    pts = {(p["p0"], p["J"]): p for p in res["points"]}
    assert pts[(3.2, 2.0)]["phi"] > 0.8
    assert pts[(3.2, 0.0)]["phi"] < 0.5
    assert np.isfinite(pts[(3.2, 2.0)]["chi"])
