"""Named structures passed across the Numba boundary (plain named tuples of arrays and floats).

Numba compiles attribute access on a named tuple to the same load as an index, so the kernels
read ``prm.KA`` or ``w.v`` at no cost while nothing is known by its position. Units: length
√A0, time 1/(μ K_A A0).
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np

#: model parameters of Eqs. 1-3 as the kernels need them (P0 = p0 √A0 precomputed)
KernelParams = namedtuple("KernelParams", "v0 mu J Dr KA KP A0 P0")

#: the dynamical state, in the kernels' (space-sorted) cell order: positions x (N, 2) inside or
#: near the box, image counts img (N, 2) (unwrapped position x + L img), polarity angles θ (N,),
#: box side L
Cells = namedtuple("Cells", "x img theta L")

#: the periodic Delaunay triangulation (see :mod:`spvmpi.engine.tessellation`)
Mesh = namedtuple("Mesh", "tri sh nbr opp")

#: what one call of the step loop integrates: steps step0 … step0+nsteps−1 of length dt;
#: ``reuse_noise`` keeps the Gaussian increments already in the workspace for the first step
#: (a retried Heun step); ``split_disp`` is the largest displacement (√A0) of one sub-step
Clock = namedtuple("Clock", "dt step0 nsteps reuse_noise split_disp")

#: what the step loop records: series every ``series_every`` steps (0: none) for the columns
#: flagged in ``flags`` (order of :data:`spvmpi.engine.series.SERIES`) into ``steps``/``out``;
#: frames (unwrapped positions, θ) at the sorted absolute steps ``frame_steps``
Records = namedtuple("Records", "series_every flags steps out frame_steps frame_pos frame_theta")

#: scratch arrays of the step loop; T triangles, N cells; (6T,) arrays are flat per-corner
#: 2-vectors, entry (t, a, k) at 6t + 2a + k (:data:`spvmpi.engine.tessellation.FLAT`)
Workspace = namedtuple("Workspace", (
    "d",  # (6T,) vertex − cell-centre vectors
    "area", "perim",  # (N,) cell areas and perimeters
    "evec",  # (6T,) Voronoi edge vectors
    "F",  # (N, 2) tissue forces
    "v", "v2",  # (N, 2) velocities at the start of the step and of a second stage
    "xold", "delta",  # (N, 2) positions before a move and the move
    "stack",  # (8T,) Lawson stack of edges to test
    "theta2",  # (N,) θ of a second stage (or at the start of a split step)
    "noise",  # (N,) Gaussian increments √(2 D_r dt) ξ of this step
    "ca", "cp",  # (N,) area and perimeter force coefficients
    "pol", "pol2",  # (N, 2) n = (cos θ, sin θ) of the two stages
    "eunit",  # (6T,) Voronoi edge unit vectors
    "dirty", "touched",  # (T,) triangles changed by flips: marks and their list
    "cell_marks", "cell_list",  # (N,) cells whose shapes are updated, (N, 3) with a corner each
    "ring",  # (T,) half-edges around one cell
    "inverted",  # (T,) triangles a move inverted
    "lag_tris", "lag_cells",  # (3T,) triangles around the lagging cells, (N,) those cells
    "vertex_tri",  # (N,) a triangle at each cell
))


def make_workspace(n: int, n_triangles: int) -> Workspace:
    """Scratch arrays of the step loop for n cells and ``n_triangles`` triangles."""
    T = n_triangles
    i64 = np.int64
    return Workspace(
        d=np.empty(6 * T), area=np.empty(n), perim=np.empty(n), evec=np.empty(6 * T),
        F=np.zeros((n, 2)), v=np.zeros((n, 2)), v2=np.zeros((n, 2)),
        xold=np.empty((n, 2)), delta=np.empty((n, 2)), stack=np.empty(8 * T, dtype=i64),
        theta2=np.zeros(n), noise=np.zeros(n), ca=np.empty(n), cp=np.empty(n),
        pol=np.empty((n, 2)), pol2=np.empty((n, 2)), eunit=np.empty(6 * T),
        dirty=np.zeros(T, dtype=np.bool_), touched=np.empty(T, dtype=i64),
        cell_marks=np.zeros(n, dtype=np.bool_), cell_list=np.empty((n, 3), dtype=i64),
        ring=np.empty(T, dtype=i64), inverted=np.empty(T, dtype=i64),
        lag_tris=np.empty(3 * T, dtype=i64), lag_cells=np.empty(n, dtype=i64),
        vertex_tri=np.empty(n, dtype=i64),
    )


def kernel_params(params) -> KernelParams:
    """The :class:`spvmpi.engine.params.ModelParams` as the kernels read them (floats)."""
    return KernelParams(float(params.v0), float(params.mu), float(params.J), float(params.Dr),
                        float(params.KA), float(params.KP), float(params.A0), float(params.P0))
