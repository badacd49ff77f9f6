"""The issue-24 job files do what their comments say: the dt pair on the same J grid with
independent streams (seed rule 4), the replication of lines_N400 with a new seed and round-0
grids shifted by half a spacing (15 independent pairs), the melting-dip lines with D_nn and the
aging and fit-window checks recorded (observable ``melting``)."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from spvmpi.ensemble import jobspec
from spvmpi.observables import OBSERVABLES
from spvmpi.refine import plan
from spvmpi.refine import run as refine_run

PAPER = Path(__file__).resolve().parents[2] / "jobs" / "paper"


def test_dt_pair_same_grid_same_time_independent_streams():
    a, b = (jobspec.load(PAPER / f"dt_grid_N100_dt0p0{x}.toml") for x in ("1", "05"))
    assert a.grid == b.grid and a.replicas == b.replicas and a.n_cells == b.n_cells
    assert a.dt * a.production_steps == b.dt * b.production_steps
    assert a.dt * a.equilibration_steps == b.dt * b.equilibration_steps
    ta = jobspec.expand(dataclasses.replace(a, seed_rule=4))
    tb = {t.task_id: t for t in jobspec.expand(dataclasses.replace(b, seed_rule=4))}
    assert set(tb) == {t.task_id for t in ta}
    assert all(t.seeds()[0] != tb[t.task_id].seeds()[0] for t in ta)
    # the grid is the J values the dt = 0.01 refine line measured at p0 = 3.1 (its reduced data)
    import json
    red = json.loads((PAPER.parents[1] / "docs/reproduction/paper/reduced/dt_N100_dt0p01.json").read_text())
    assert sorted({p["J"] for p in red["points"] if abs(p["p0"] - 3.1) < 1e-9}) == list(a.grid["J"])


def test_replication_shifts_every_round0_grid_by_half_a_spacing():
    spec0, rs0 = refine_run.load(str(PAPER / "lines_N400.toml"))
    spec1, rs1 = refine_run.load(str(PAPER / "lines_N400_replica.toml"))
    assert spec1.seed != spec0.seed and spec1.n_cells == spec0.n_cells and spec1.total_steps == spec0.total_steps
    assert rs1.J == rs0.J and rs1.flock_p0 == rs0.flock_p0
    lines0, lines1 = plan.make_lines(rs0), plan.make_lines(rs1)
    assert len(lines1) == len(lines0) >= 10
    for l0, l1 in zip(lines0, lines1):
        x0, x1 = np.array(sorted(l0.points)), np.array(sorted(l1.points))
        h = np.diff(x0)[0]
        assert np.allclose(x1, x0 + h / 2)  # no round-0 point in common


def test_melting_dip_lines_record_the_neighbour_criterion():
    assert {"d_nn", "d_self_aging_z", "d_self_early_window"} <= set(OBSERVABLES["melting"].scalars)
    sizes = []
    for name in ("melting_dip_N400", "melting_dip_N900"):
        spec, rs = refine_run.load(str(PAPER / f"{name}.toml"))
        assert "melting" in spec.observables and "d_self" in spec.observables
        assert rs.J == (0.0, 0.25, 0.5, 0.75, 1.0)
        sizes.append(spec.n_cells[0])
    assert sizes == [400, 900]
