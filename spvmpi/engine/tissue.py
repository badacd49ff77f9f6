"""The user-facing tissue: N cell centres and polarities in a square periodic box.

A thin layer over the kernels of :mod:`spvmpi.engine.tessellation`, :mod:`spvmpi.engine.geometry`,
:mod:`spvmpi.engine.forces` and :mod:`spvmpi.engine.dynamics`. Units: length √A0, time 1/(μ K_A A0).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

import numpy as np

from spvmpi.engine import advance, delaunay, dynamics, ordering, tessellation
from spvmpi.engine.params import ModelParams
from spvmpi.engine.queries import CellGeometry
from spvmpi.engine.state import COUNTERS, TissueState
from spvmpi.engine.structs import (
    Cells,
    Clock,
    KernelParams,
    Mesh,
    Workspace,
    kernel_params,
    make_workspace,
)

#: smallest number of cells accepted (a periodic Voronoi tessellation of fewer cells at unit
#: density has cells touching their own images)
MIN_CELLS = 4

#: steps between spatial re-sorts of the cells (fixed in absolute step count, so runs cut
#: into pieces stay bit-identical); cells that diffuse spoil the memory locality
RESORT_EVERY = 8192

#: topology and integration counters kept by every tissue: Lawson edge flips, topological
#: sub-steps (a move split so that no triangle inverts), full rebuilds from scipy, and
#: split steps (a stiff step integrated as shorter Euler sub-steps, see spvmpi.engine.dynamics)


class SimulationError(RuntimeError):
    """The integration cannot go on (non-finite state, or a step too large)."""


def _as_positions(positions, name="positions") -> np.ndarray:
    arr = np.array(positions, dtype=np.float64, copy=True)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise ValueError(f"{name} must be finite; cell {bad} is {arr[bad].tolist()}")
    return arr


def _as_box_size(box_size) -> float:
    if isinstance(box_size, bool) or not isinstance(box_size, (int, float, np.floating, np.integer)):
        raise ValueError(f"box_size must be a real number, got {box_size!r}")
    L = float(box_size)
    if not math.isfinite(L) or L <= 0:
        raise ValueError(f"box_size must be finite and > 0, got {box_size!r}")
    return L


def _wrapped(x: np.ndarray, L: float) -> np.ndarray:
    """x with the positions outside [0, L) wrapped into it (those inside kept bit for bit)."""
    outside = (x < 0.0) | (x >= L)
    if outside.any():
        x[outside] = np.mod(x[outside], L)
        x[x >= L] -= L  # mod can round up to L
    return x


def _as_angles(theta, n: int, seed) -> np.ndarray:
    """The polarity angles given, checked, or uniform ones from ``default_rng(seed)``."""
    if theta is None:
        return np.random.default_rng(seed).uniform(-np.pi, np.pi, n)
    th = np.array(theta, dtype=np.float64, copy=True)
    if th.shape != (n,):
        raise ValueError(f"theta must have shape ({n},), got {th.shape}")
    if not np.all(np.isfinite(th)):
        raise ValueError("theta must be finite")
    return th


class Tissue(CellGeometry):
    """Cell centres ``positions`` (N, 2) and polarity angles ``theta`` (N,) in a periodic
    square box of side ``box_size``.

    Positions inside [0, L) are kept bit for bit; positions outside are wrapped into it.
    ``theta=None`` draws uniform angles from ``numpy.random.default_rng(seed)``.
    """

    def __init__(self, positions, box_size, theta=None, seed=None):
        x = _as_positions(positions)
        L = _as_box_size(box_size)
        x = _wrapped(x, L)
        n = x.shape[0]
        if n < MIN_CELLS:
            raise ValueError(f"too few cells for a periodic tessellation: N = {n} < {MIN_CELLS}")
        th = _as_angles(theta, n, seed)
        self._check_coincident(x, L)
        self._x = x
        self._img = np.zeros((n, 2), dtype=np.int64)
        self._theta = th
        self._L = L
        self._perm = np.arange(n, dtype=np.int64)  # user index of each internal cell
        self._topo = delaunay.build(x, L)
        self.step = 0
        self.counters = {k: 0 for k in COUNTERS}
        self._sort_cells()

    def __repr__(self) -> str:
        c = ", ".join(f"{k}={v}" for k, v in self.counters.items())
        return (f"Tissue(n_cells={self.n_cells}, box_size={self._L:g}, step={self.step}, "
                f"density={self.n_cells / self._L ** 2:.4g}, {c})")

    # ------------------------------------------------------------------ construction
    @classmethod
    def random(cls, n_cells: int, seed=None, box_size: float | None = None) -> "Tissue":
        """Uniformly random centres (a Poisson point set) and polarities; L = √N by default
        (mean cell area 1)."""
        if isinstance(n_cells, bool) or not isinstance(n_cells, (int, np.integer)):
            raise ValueError(f"n_cells must be an integer, got {n_cells!r}")
        if n_cells < MIN_CELLS:
            raise ValueError(f"too few cells for a periodic tessellation: N = {n_cells} < {MIN_CELLS}")
        L = math.sqrt(n_cells) if box_size is None else box_size
        rng = np.random.default_rng(seed)
        x = rng.uniform(0.0, L, size=(int(n_cells), 2))
        th = rng.uniform(-np.pi, np.pi, int(n_cells))
        return cls(x, L, theta=th)

    @staticmethod
    def _check_coincident(x, L):
        from scipy.spatial import cKDTree

        tol = 1e-9 * L / math.sqrt(len(x))
        pairs = cKDTree(x, boxsize=L).query_pairs(tol, output_type="ndarray")
        if len(pairs):
            i, j = (int(v) for v in pairs[0])
            raise ValueError(f"coincident cell centres: cells {i} and {j} are closer than {tol:.3g}")

    # ------------------------------------------------------------------ state
    @property
    def n_cells(self) -> int:
        return self._x.shape[0]

    @property
    def box_size(self) -> float:
        return self._L

    def _user(self, internal: np.ndarray) -> np.ndarray:
        """Per-cell array in the user's cell order (the kernels keep cells sorted in space)."""
        out = np.empty_like(internal)
        out[self._perm] = internal
        return out

    def _sort_cells(self):
        """Renumber the cells along a space-filling curve (and the triangles with them)."""
        order = ordering.morton_order(self._x, self._L)
        self._x = np.ascontiguousarray(self._x[order])
        self._img = np.ascontiguousarray(self._img[order])
        self._theta = np.ascontiguousarray(self._theta[order])
        self._perm = np.ascontiguousarray(self._perm[order])
        self._topo = ordering.reorder(self._topo, order)
        self._sorted_at = self.step

    @property
    def positions(self) -> np.ndarray:
        """Cell centres wrapped into [0, L)², (N, 2)."""
        x = np.mod(self._x, self._L)
        x[x >= self._L] -= self._L
        return self._user(x)

    @property
    def unwrapped_positions(self) -> np.ndarray:
        """Continuous trajectories of the centres (for displacements and MSDs), (N, 2)."""
        return self._user(self._x + self._L * self._img)

    @property
    def theta(self) -> np.ndarray:
        """Polarity angles, unwrapped (never reduced modulo 2π), (N,)."""
        return self._user(self._theta)

    @property
    def topology(self) -> tessellation.Topology:
        """The periodic Delaunay triangulation with the user's cell indices; its shifts refer
        to :attr:`topology_positions`."""
        t = self._topo
        return tessellation.Topology(self._perm[t.tri], t.sh.copy(), t.nbr.copy(), t.opp.copy())

    @property
    def topology_positions(self) -> np.ndarray:
        """The positions (user order) that the shifts of :attr:`topology` refer to."""
        return self._user(self._x)

    def state(self) -> TissueState:
        """Everything needed for a bit-identical continuation (see :meth:`from_state`), as a
        :class:`~spvmpi.engine.state.TissueState` (copies of the engine's arrays)."""
        t = self._topo
        return TissueState(
            x=self._x.copy(), img=self._img.copy(), theta=self._theta.copy(),
            box_size=np.float64(self._L), step=np.int64(self.step),
            tri=t.tri.copy(), sh=t.sh.copy(), nbr=t.nbr.copy(), opp=t.opp.copy(),
            perm=self._perm.copy(), sorted_at=np.int64(self._sorted_at),
            counters=np.array([self.counters[k] for k in COUNTERS], dtype=np.int64),
        )

    @classmethod
    def from_state(cls, state: "TissueState | Mapping[str, Any]") -> "Tissue":
        """The tissue of a :class:`~spvmpi.engine.state.TissueState` (or of its stored arrays,
        :meth:`TissueState.arrays`), continuing bit for bit; ValueError for an invalid state."""
        st = state if isinstance(state, TissueState) else TissueState.from_arrays(state)
        st.validate()
        self = cls.__new__(cls)
        self._x = np.array(st.x, dtype=np.float64, order="C", copy=True)
        self._img = np.array(st.img, dtype=np.int64, order="C", copy=True)
        self._theta = np.array(st.theta, dtype=np.float64, copy=True)
        self._L = float(st.box_size)
        self._topo = tessellation.Topology(
            *(np.array(getattr(st, k), order="C", copy=True) for k in ("tri", "sh", "nbr", "opp"))
        )
        self.step = int(st.step)
        self._perm = np.array(st.perm, dtype=np.int64, copy=True)
        self._sorted_at = int(st.sorted_at)
        self.counters = {k: int(v) for k, v in zip(COUNTERS, st.counters)}
        return self

    # ------------------------------------------------------------------ dynamics
    def _rebuild(self):
        t = self._topo
        tessellation.wrap_into_box(self._x, self._img, self._L, t.tri, t.sh)
        self._topo = delaunay.build(self._x, self._L)
        self.counters["rebuilds"] += 1
        self._sort_cells()

    def advance(self, params: ModelParams, steps: int, dt: float = 0.01, seed=None, rng=None,
                scheme: str = "euler", series_every: int = 0,
                series: Iterable[str] = dynamics.SERIES, frame_steps=None,
                split_displacement: float = dynamics.SPLIT_DISPLACEMENT,
                check_stiffness: bool = True) -> dict:
        """Integrate ``steps`` steps of length ``dt`` in place (see :mod:`spvmpi.engine.dynamics`).

        ``scheme`` is a name in :data:`spvmpi.engine.schemes.SCHEMES`. ``rng`` is a
        ``numpy.random.Generator`` used and advanced in place; without it one is made from
        ``seed``. ``series_every=k`` records the named ``series`` at every step s with
        s % k == 0; ``frame_steps`` lists sorted, distinct absolute steps at which unwrapped
        positions and θ are stored. A dt beyond the explicit stability limits of the tissue
        forces (:data:`spvmpi.engine.params.STIFFNESS_LIMITS`) is refused up front unless
        ``check_stiffness=False``. A step that would move a cell by more than
        ``split_displacement`` (√A0) integrates its positions as shorter sub-steps
        (``counters["split_steps"]``). Returns a dict of arrays (:func:`spvmpi.engine.advance.results`).
        """
        advance.check_run(params, steps, dt, scheme, check_stiffness)
        series = advance.check_recording(series_every, series, split_displacement)
        rng = advance.check_rng(rng, seed)
        fsteps = advance.frames_due(frame_steps, self.step, steps)
        rec = advance.make_records(series_every, series, fsteps, self.step, steps, self.n_cells)
        run = _Run(kernel_params(params), float(dt), float(split_displacement), rng,
                   make_workspace(self.n_cells, self._topo.tri.shape[0]))
        ns = nf = 0
        end = self.step + steps
        while self.step < end:
            dns, dnf = self._advance_chunk(run, scheme, end, advance.records_from(rec, ns, nf))
            ns += dns
            nf += dnf
        self._finish_counters(run.counts)
        return advance.results(rec, series, ns, nf)

    def _advance_chunk(self, run: "_Run", scheme: str, end: int, rec) -> tuple[int, int]:
        """One call of the step loop, up to ``end`` or the next re-sort; then the rebuild,
        retry or error its status asks for. Returns the series rows and frames recorded."""
        if self.step % RESORT_EVERY == 0 and self._sorted_at != self.step:
            self._sort_cells()
        chunk = min(end - self.step, RESORT_EVERY - self.step % RESORT_EVERY)
        if run.retry_step == self.step:
            # the predictor failed again from a fresh triangulation (retrying would loop for
            # ever): this one step takes the Euler update with the same Gaussian increments,
            # as split steps do
            scheme, chunk = "euler", 1
        t = self._topo
        clock = Clock(run.dt, self.step, chunk, run.reuse_noise, run.split_disp)
        status, k, dns, dnf = dynamics.run_steps(
            scheme, Cells(self._x, self._img, self._theta, self._L), Mesh(t.tri, t.sh, t.nbr, t.opp),
            run.prm, clock, rec, run.work, run.counts, run.rng)
        if dnf:  # frames back into the user's cell order
            rec.frame_pos[:dnf][:, self._perm] = rec.frame_pos[:dnf].copy()
            rec.frame_theta[:dnf][:, self._perm] = rec.frame_theta[:dnf].copy()
        self.step += k
        run.reuse_noise = False
        self._after_status(status, run)
        return dns, dnf

    def _after_status(self, status: int, run: "_Run") -> None:
        """Rebuild after a topology failure, prepare the retry of a failed Heun predictor, or
        raise :class:`SimulationError` for a diverged or too fast step."""
        if status == tessellation.STATUS_OK:
            return
        if status in (tessellation.STATUS_INVERTED, tessellation.STATUS_FLIP_FAILED):
            self._rebuild()
        elif status == dynamics.STATUS_PREDICTOR_FAILED:
            self._rebuild()
            run.reuse_noise = True
            run.retry_step = self.step
        elif status == dynamics.STATUS_NONFINITE:
            self._finish_counters(run.counts)
            raise SimulationError(
                f"non-finite velocity at step {self.step}: the integration diverged "
                f"(reduce dt = {run.dt:g}, or check the stiffness K_A = {run.prm.KA:g}, "
                f"K_P = {run.prm.KP:g})")
        elif status == dynamics.STATUS_TOO_FAST:
            self._finish_counters(run.counts)
            vmax = float(np.max(np.hypot(run.work.v[:, 0], run.work.v[:, 1])))
            raise SimulationError(
                f"refused: at step {self.step} a cell would move {vmax * run.dt:.3g} √A0 in one "
                f"step, more than {dynamics.MAX_SPLIT} sub-steps of {run.split_disp} √A0 can "
                f"follow; reduce dt = {run.dt:g}")
        else:  # pragma: no cover
            raise SimulationError(f"unknown status {status}")

    def _finish_counters(self, counts):
        self.counters["flips"] += int(counts[0])
        self.counters["substeps"] += int(counts[1])
        self.counters["split_steps"] += int(counts[2])
        counts[:] = 0


@dataclass
class _Run:
    """What stays the same over the chunks of one :meth:`Tissue.advance` call."""

    prm: KernelParams
    dt: float
    split_disp: float
    rng: np.random.Generator
    work: Workspace
    counts: np.ndarray = field(default_factory=lambda: np.zeros(3, dtype=np.int64))
    reuse_noise: bool = False
    retry_step: int = -1  # step whose Heun predictor failed once, before a rebuild
