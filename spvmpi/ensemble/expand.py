"""Expansion of a :class:`~spvmpi.ensemble.fields.JobSpec` into its :class:`Task` list, and
the cost constants that set the default checkpoint period (pure).

Units: step counts are integers (the time of step s is ``s * dt``, time 1/(μ K_A A0)); a
task's cost is in cell-steps (N × total steps).
"""
from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field
from typing import Any, Iterator, Mapping

import numpy as np

from spvmpi.ensemble.fields import JobSpec
from spvmpi.ensemble.frames import frame_steps
from spvmpi.ensemble.identity import DYNAMICS_SETTINGS, key_words, seed_key, seed_sequence, task_id_of

__all__ = ["Task", "expand", "default_segment_steps", "DEFAULT_RATE", "CELLGPU_RATE",
           "SEGMENT_SECONDS"]

#: Engine speed used for cost estimates and default segment lengths, cell-steps per second per
#: core: a deliberately low figure, below the `spvmpi bench` medians at N = 400 on the 2-core
#: development machine (docs/BENCH.md), so that estimates err on the long side.
DEFAULT_RATE = 3.2e6
#: CPU rate of the public reference code cellGPU, for comparison (cell-steps/s per core).
CELLGPU_RATE = 7.0e5
#: Wall-clock target of one checkpointed segment when ``segment_steps`` is not given, seconds.
SEGMENT_SECONDS = 60.0


@dataclass(frozen=True)
class Task:
    """One simulation of the grid: parameters, grid indices, seed and cost."""

    task_id: str
    grid_index: tuple[int, ...]  # place in this job's grid (i_N, i_p0, ..., i_mu, replica); not identity
    n_cells: int
    params: Mapping[str, float]  # p0, J, v0, Dr, KA, KP, A0, mu
    replica: int
    seed_entropy: int
    dt: float
    scheme: str
    equilibration_steps: int
    production_steps: int
    series_every: int
    series: tuple[str, ...]
    frame_fields: tuple[str, ...]
    frame_steps: tuple[int, ...] = field(repr=False)  # production steps
    observables: tuple[str, ...] = ()
    segment_steps: int = 0
    init: str | None = None  # GSD file of the initial configuration (None: random, from the seeds)
    init_frame: int = -1
    init_sha256: str | None = None  # the init file's hash at parse time: checked before each task reads it
    seed_rule: int = 3  # the run folder's seed derivation (identity.SEED_RULES)
    dynamics: tuple[tuple[str, Any], ...] = ()  # identity.DYNAMICS_SETTINGS as (name, value)

    @property
    def key(self) -> dict[str, Any]:
        """The task's own parameter values: what it is, whatever job or grid it came from."""
        return {"n_cells": self.n_cells, **{k: float(v) for k, v in self.params.items()},
                "replica": self.replica}

    @property
    def seed_key(self) -> dict[str, Any]:
        """What the task's seeds derive from besides the root seed (:func:`identity.seed_key`):
        its values, and under seed rule 4 the dynamics settings of its job."""
        return seed_key(self.key, self.seed_rule, dict(self.dynamics))

    @property
    def spawn_key(self) -> tuple[int, ...]:
        """Four 32-bit words of the sha256 of :attr:`seed_key`: the task's place among the root
        seed's streams, from its own values (not from the grid it came from)."""
        return key_words(self.seed_key)

    @property
    def seed_sequence(self) -> np.random.SeedSequence:
        """Root of this task's random streams; depends only on the root seed and
        :attr:`seed_key` (so a grown grid keeps every existing task's streams)."""
        return seed_sequence(self.seed_entropy, self.seed_key)

    def seeds(self) -> tuple[int, np.random.SeedSequence]:
        """(integer seed for the initial positions, SeedSequence for the dynamics rng)."""
        init, dyn = self.seed_sequence.spawn(2)
        return int(init.generate_state(1, np.uint64)[0]), dyn

    @property
    def total_steps(self) -> int:
        return self.equilibration_steps + self.production_steps

    def shortened(self, production_steps: int) -> "Task":
        """This task as a job with only ``production_steps`` of production ran it: the same
        streams, series and the frames up to that step (a finished task file of a shorter job)."""
        return dataclasses.replace(self, production_steps=int(production_steps),
                                   frame_steps=tuple(s for s in self.frame_steps if s <= production_steps))

    @property
    def cost(self) -> int:
        """Cell-steps: N x total steps."""
        return self.n_cells * self.total_steps


def default_segment_steps(n_cells: int, rate: float = DEFAULT_RATE) -> int:
    """Steps of one checkpointed segment, about SEGMENT_SECONDS at ``rate`` cell-steps/s."""
    return max(1000, int(SEGMENT_SECONDS * rate / n_cells))


def _grid_points(spec: JobSpec) -> Iterator[tuple[tuple[int, ...], int, dict[str, float], int]]:
    """(grid index, N, parameters, replica) of every task: the product of the grid, or the
    explicit :attr:`JobSpec.points` (index: N, point, replica)."""
    names = list(spec.grid)
    if spec.points:
        for i_n, n in enumerate(spec.n_cells):
            for i_p, (vals, reps) in enumerate(spec.points):
                for rep in range(reps):
                    yield (i_n, i_p, rep), n, dict(zip(names, vals)), rep
        return
    axes = [range(len(spec.n_cells))] + [range(len(v)) for v in spec.grid.values()] + [range(spec.replicas)]
    for idx in itertools.product(*axes):
        i_n, pidx, rep = idx[0], idx[1:-1], idx[-1]
        yield idx, spec.n_cells[i_n], {p: spec.grid[p][pidx[k]] for k, p in enumerate(names)}, rep


def expand(spec: JobSpec) -> list[Task]:
    """All tasks of the job in grid order (N outermost, replica innermost).

    ``task_id`` and the random streams come from the task's own parameter values
    (:func:`~spvmpi.ensemble.identity.task_id_of`, :attr:`Task.spawn_key`), so they do not
    change when the grid grows.
    """
    fsteps = frame_steps(spec.frames, spec.production_steps) if spec.frame_fields else ()
    dynamics = tuple((k, getattr(spec, k)) for k in DYNAMICS_SETTINGS)
    tasks = []
    for idx, n, params, rep in _grid_points(spec):
        tasks.append(Task(
            task_id=task_id_of(n, params, rep), grid_index=tuple(int(i) for i in idx), n_cells=n,
            params=params, replica=rep,
            seed_entropy=spec.seed, dt=spec.dt, scheme=spec.scheme,
            equilibration_steps=spec.equilibration_steps, production_steps=spec.production_steps,
            series_every=spec.series_every if spec.series else 0, series=spec.series,
            frame_fields=spec.frame_fields, frame_steps=fsteps, observables=spec.observables,
            segment_steps=spec.segment_steps or default_segment_steps(n),
            init=spec.init, init_frame=spec.init_frame, init_sha256=spec.init_sha256,
            seed_rule=spec.seed_rule, dynamics=dynamics,
        ))
    return tasks
