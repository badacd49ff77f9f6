"""A real (tiny) run folder for the tool-chain tests: 16 cells, p0 in {3.7, 3.9}, J = 1,
two replicas, 200 production steps with log-spaced frames (positions and θ)."""
from pathlib import Path

JOB = """
name = "toolchain_tiny"
n_cells = [16]
p0 = [3.7, 3.9]
J = [1.0]
replicas = 2
seed = 2718
dt = 0.01
equilibration_steps = 30
production_steps = 200
segment_steps = 100
series_every = 5
observables = ["phi", "chi_phi", "q", "energy", "speed", "msd", "msd_theta"]
output = "{out}"

[frames]
every = 50
origin_every = 100
max_lag = 64
per_decade = 4
"""


def make_tiny_run(folder: Path) -> Path:
    """Run the tiny job serially into ``folder/run`` and return that run folder."""
    from spvmpi.ensemble.runner import run_job

    folder.mkdir(parents=True, exist_ok=True)
    out = folder / "run"
    job = folder / "tiny.toml"
    job.write_text(JOB.format(out=out.as_posix()))
    res = run_job(job, use_mpi=False, progress=False, install_signals=False)
    assert res["status"] == "complete", res
    return out
