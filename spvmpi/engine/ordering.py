"""Renumbering of the cells along a space-filling curve, for memory locality (Python).

Positions are unchanged; only the cell and triangle numbering moves, so the kernels stay
bit-identical whatever the order (they sum in triangle order).
"""
from __future__ import annotations

import numpy as np

from spvmpi.engine.tessellation import Topology


def morton_order(x: np.ndarray, L: float) -> np.ndarray:
    """Permutation that sorts points along a Z-order (Morton) curve over the box, so that
    cells close in space are close in memory (cache locality of the kernels)."""
    n = x.shape[0]
    bits = max(1, int(np.ceil(np.log2(max(2.0, np.sqrt(n))))) + 1)
    g = np.clip((np.mod(x, L) / L * (1 << bits)).astype(np.int64), 0, (1 << bits) - 1)
    key = np.zeros(n, dtype=np.int64)
    for b in range(bits):
        key |= ((g[:, 0] >> b) & 1) << (2 * b)
        key |= ((g[:, 1] >> b) & 1) << (2 * b + 1)
    return np.argsort(key, kind="stable")


def reorder(topo: Topology, cell_order: np.ndarray) -> Topology:
    """The same triangulation after renumbering the cells (new cell k = old cell
    ``cell_order[k]``), with the triangles sorted by their smallest new cell index."""
    n = cell_order.shape[0]
    new_of_old = np.empty(n, dtype=np.int64)
    new_of_old[cell_order] = np.arange(n)
    tri = new_of_old[topo.tri]
    t_order = np.argsort(tri.min(axis=1), kind="stable")
    t_new_of_old = np.empty_like(t_order)
    t_new_of_old[t_order] = np.arange(t_order.shape[0])
    return Topology(
        np.ascontiguousarray(tri[t_order]),
        np.ascontiguousarray(topo.sh[t_order]),
        np.ascontiguousarray(t_new_of_old[topo.nbr[t_order]]),
        np.ascontiguousarray(topo.opp[t_order]),
    )
