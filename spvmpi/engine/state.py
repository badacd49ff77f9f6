"""The one schema of a tissue's engine state: :class:`TissueState`.

A state is everything a bit-identical continuation needs (``Tissue.state()`` ->
``Tissue.from_state``): the wrapped centres and their periodic images, the polarities, the box,
the step, the periodic Delaunay triangulation, the engine's cell order and its counters. The
task files' ``/state`` group and checkpoints (``spvmpi.ensemble.taskfile``), their integrity
checks (``spvmpi.ensemble.integrity``) and the engine-state log of a GSD frame
(``spvmpi.io.gsd``) all read and write it through this record: :meth:`TissueState.arrays`
gives the named arrays they store (names, dtypes and shapes as below), :meth:`from_arrays` reads
them back and :meth:`problem`/:meth:`validate` check them.

Units: length √A0 (``x``, ``box_size``), angles in radians; ``step`` counts engine steps.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Iterator

import numpy as np

from spvmpi.engine import tessellation

__all__ = ["TissueState", "COUNTERS", "STATE_FIELDS"]

#: the engine counters, in the order of :attr:`TissueState.counters`
COUNTERS = ("flips", "substeps", "rebuilds", "split_steps")

#: name -> (dtype, meaning) of each stored array (N cells, T = 2N triangles)
STATE_FIELDS: dict[str, tuple[Any, str]] = {
    "x": (np.float64, "(N, 2) wrapped centres in [0, L), engine order"),
    "img": (np.int64, "(N, 2) periodic image of each centre (unwrapped = x + L img)"),
    "theta": (np.float64, "(N,) polarity angles, engine order"),
    "box_size": (np.float64, "() side L of the periodic square box"),
    "step": (np.int64, "() absolute engine step"),
    "tri": (tessellation.INDEX, "(T, 3) cells of each Delaunay triangle"),
    "sh": (tessellation.SHIFT, "(T, 3, 2) periodic shift of each corner"),
    "nbr": (tessellation.INDEX, "(T, 3) triangle across each edge"),
    "opp": (tessellation.INDEX, "(T, 3) corner of that triangle opposite the edge"),
    "perm": (np.int64, "(N,) user index of each engine-order cell"),
    "sorted_at": (np.int64, "() engine step of the last cell re-ordering"),
    "counters": (np.int64, f"({len(COUNTERS)},) cumulative {', '.join(COUNTERS)}"),
}


@dataclass(frozen=True, eq=False)
class TissueState(Mapping):
    """A tissue's engine state (the fields of :data:`STATE_FIELDS`, as numpy values of those
    dtypes). Build one with :meth:`from_arrays`, which converts and copies; a state made
    by ``Tissue.state()`` is valid by construction. It also reads as a mapping of its stored
    arrays (``state["x"]``, ``dict(state)``, :meth:`arrays`), in :data:`STATE_FIELDS` order."""

    x: np.ndarray
    img: np.ndarray
    theta: np.ndarray
    box_size: np.float64
    step: np.int64
    tri: np.ndarray
    sh: np.ndarray
    nbr: np.ndarray
    opp: np.ndarray
    perm: np.ndarray
    sorted_at: np.int64
    counters: np.ndarray

    __eq__ = object.__eq__  # arrays: compare field by field (np.array_equal), not with ==
    __hash__ = object.__hash__

    def __getitem__(self, name: str) -> Any:
        if name not in STATE_FIELDS:
            raise KeyError(name)
        return getattr(self, name)

    def __iter__(self) -> Iterator[str]:
        return iter(STATE_FIELDS)

    def __len__(self) -> int:
        return len(STATE_FIELDS)

    @property
    def n_cells(self) -> int:
        return int(self.x.shape[0])

    def arrays(self) -> dict[str, Any]:
        """The named arrays as stored in task files, checkpoints and GSD logs."""
        return {k: getattr(self, k) for k in STATE_FIELDS}

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, Any]) -> "TissueState":
        """The state of stored arrays (copied, converted to the schema's dtypes; other keys,
        e.g. a task file's ``rng_state``, ignored). Raises ValueError naming a missing field."""
        missing = [k for k in STATE_FIELDS if k not in arrays]
        if missing:
            raise ValueError(f"tissue state: missing {', '.join(missing)}")
        vals = {}
        for k, (dtype, _) in STATE_FIELDS.items():
            a = np.array(arrays[k], copy=True)
            if np.issubdtype(np.dtype(dtype), np.integer) and a.size and np.issubdtype(a.dtype, np.number):
                info = np.iinfo(dtype)
                if a.min() < info.min or a.max() > info.max:
                    raise ValueError(f"tissue state: array {k!r} has entries outside the range of "
                                     f"{np.dtype(dtype).name}")
            if a.ndim == 0:
                vals[k] = dtype(a)
            else:
                vals[k] = np.ascontiguousarray(a, dtype=dtype)
        return cls(**vals)

    def problem(self, n_cells: int | None = None, step: int | None = None) -> str | None:
        """Why this is not a usable state (of ``n_cells`` cells at ``step``, when given), or None."""
        n = self.n_cells if n_cells is None else int(n_cells)
        x, theta, tri = self.x, self.theta, self.tri
        if x.shape != (n, 2) or theta.shape != (n,):
            return f"state arrays of shape {x.shape}, {theta.shape} for N = {n}"
        if self.img.shape != (n, 2):
            return f"image array of shape {self.img.shape} for N = {n}"
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(theta))):
            return "non-finite positions or angles"
        if tri.ndim != 2 or tri.shape[1] != 3 or not np.all(tri < n):
            return "triangulation indices outside the cells"
        if self.sh.shape != tri.shape + (2,):
            return f"shift array of shape {self.sh.shape} for {len(tri)} triangles"
        for name in ("nbr", "opp"):
            a = getattr(self, name)
            bound = len(tri) if name == "nbr" else 3
            if a.shape != tri.shape or not np.all(a < bound):
                return "neighbour table inconsistent with the triangulation"
        if self.perm.shape != (n,) or not np.array_equal(np.sort(self.perm), np.arange(n)):
            return "cell order is not a permutation"
        if step is not None and int(self.step) != step:
            return f"state step {self.step} != checkpoint step {step}"
        if not (np.isfinite(self.box_size) and self.box_size > 0):
            return "bad box size"
        if self.counters.shape != (len(COUNTERS),):
            return f"counters of shape {self.counters.shape}, need ({len(COUNTERS)},)"
        return None

    def validate(self, n_cells: int | None = None, step: int | None = None) -> "TissueState":
        """This state, or ValueError with :meth:`problem`'s reason."""
        why = self.problem(n_cells, step)
        if why:
            raise ValueError(f"invalid tissue state: {why}")
        return self
