"""Geometry of the current state of a tissue: Voronoi areas, perimeters, side counts, shape
index, energy (Eq. 1), forces and velocities (Eq. 2). Units: length √A0, time 1/(μ K_A A0),
energy K_A A0².
"""
from __future__ import annotations

import numpy as np

from spvmpi.engine.forces import energy as _energy
from spvmpi.engine.forces import tissue_forces
from spvmpi.engine.geometry import cell_shapes, circumcentres
from spvmpi.engine.geometry import neighbor_counts as _neighbor_counts
from spvmpi.engine.params import ModelParams


class CellGeometry:
    """The geometric queries of :class:`spvmpi.engine.tissue.Tissue` (a mixin: it reads the
    tissue's positions ``_x``, box side ``_L``, triangulation ``_topo`` and its ``_user``
    reordering into the user's cell order)."""

    def _geometry(self):
        T = self._topo.tri.shape[0]
        n = self.n_cells
        d = np.empty(6 * T)
        circumcentres(self._x, self._L, self._topo.tri, self._topo.sh, d)
        area = np.empty(n)
        perim = np.empty(n)
        evec = np.empty(6 * T)
        eunit = np.empty(6 * T)
        cell_shapes(self._topo.tri, self._topo.nbr, self._topo.opp, d, area, perim, evec, eunit)
        return d, area, perim, (evec, eunit)

    def areas(self) -> np.ndarray:
        """Voronoi cell areas A_i (units A0); Σ A_i = L²."""
        return self._user(self._geometry()[1])

    def perimeters(self) -> np.ndarray:
        """Voronoi cell perimeters P_i (units √A0)."""
        return self._user(self._geometry()[2])

    def neighbor_counts(self) -> np.ndarray:
        """Number of neighbours (polygon sides) of each cell; Σ = 6N."""
        return self._user(_neighbor_counts(self._topo.tri, self.n_cells))

    def cell_polygons(self) -> list[np.ndarray]:
        """The Voronoi polygon of every cell (user order): its vertices counter-clockwise,
        (k_i, 2), each the cell's centre in [0, L)² plus d = h_t − r_i, the vector to the
        circumcentre h_t of a Delaunay triangle at the cell (the same vectors the areas and
        forces are summed from; :mod:`spvmpi.engine.geometry`). Polygons of cells near an edge
        reach beyond the box; their shoelace areas are :meth:`areas`. Units √A0."""
        d = self._geometry()[0].reshape(-1, 2)
        cell = self._topo.tri.reshape(-1).astype(np.int64)
        # a cell's centre lies inside its (convex) Voronoi polygon: sorting the vectors by
        # angle orders the vertices counter-clockwise
        order = np.lexsort((np.arctan2(d[:, 1], d[:, 0]), cell))
        centre = np.mod(self._x, self._L)
        verts = centre[cell[order]] + d[order]
        polys = np.split(verts, np.cumsum(np.bincount(cell, minlength=self.n_cells))[:-1])
        out: list = [None] * self.n_cells
        for k, poly in enumerate(polys):
            out[self._perm[k]] = poly
        return out

    def shape_index(self) -> float:
        """Mean cell shape index q = ⟨P_i/√A_i⟩ (Methods)."""
        _, a, p, _ = self._geometry()
        return float(np.mean(p / np.sqrt(a)))

    def energy(self, params: ModelParams) -> float:
        """Tissue energy E = Σ K_A(A − A0)² + K_P(P − P0)² (Eq. 1), units K_A A0²."""
        _, a, p, _ = self._geometry()
        return float(_energy(a, p, params.KA, params.KP, params.A0, params.P0))

    def forces(self, params: ModelParams) -> np.ndarray:
        """F_i = −∇_i E (N, 2), units K_A A0^{3/2}, from the analytic vertex Jacobians."""
        d, a, p, (evec, eunit) = self._geometry()
        F = np.zeros((self.n_cells, 2))
        tissue_forces(self._topo.tri, self._topo.nbr, self._topo.opp, d, evec, eunit, a, p, params.KA, params.KP, params.A0,
                      params.P0, F, np.empty(self.n_cells), np.empty(self.n_cells))
        return self._user(F)

    def velocities(self, params: ModelParams) -> np.ndarray:
        """v_i = v0 n_i + μ F_i (Eq. 2), (N, 2)."""
        th = self.theta
        n = np.stack([np.cos(th), np.sin(th)], axis=1)
        return params.v0 * n + params.mu * self.forces(params)
