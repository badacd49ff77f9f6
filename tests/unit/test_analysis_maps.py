"""Displacement maps and their correlation c(x, y), C(x_par, x_perp)."""

import numpy as np
import pytest

from spvmpi.analysis.structure import (correlation_parallel_perp, displacement_map, map_correlation,
                                rotate_correlation)


def test_correlation_origin_and_uniform_field():
    rng = np.random.default_rng(0)
    f = rng.standard_normal((16, 16, 2))
    c = map_correlation(f)
    assert c[0, 0] == pytest.approx(1.0)
    u = np.zeros((16, 16, 2))
    u[...] = [0.3, -0.7]                       # uniform translation: c = 1 everywhere
    assert np.allclose(map_correlation(u), 1.0)
    assert np.all(np.isnan(map_correlation(np.zeros((4, 4, 2)))))


def test_correlation_of_independent_displacements_is_delta():
    # i.i.d. Gaussian vectors on M = 64^2 sites: c(r != 0) has sd 1/sqrt(2M) = 0.011; the
    # largest of the ~2000 independent values must stay below 5 sd.
    rng = np.random.default_rng(1)
    f = rng.standard_normal((64, 64, 2))
    c = map_correlation(f)
    off = c.copy()
    off[0, 0] = 0.0
    assert c[0, 0] == pytest.approx(1.0)
    assert np.max(np.abs(off)) < 5 / np.sqrt(2 * 64 * 64)
    # brute-force check of one offset against the definition
    sx, sy = 3, 5
    brute = np.sum(np.roll(f, (-sx, -sy), axis=(0, 1)) * f) / np.sum(f * f)
    assert c[sx, sy] == pytest.approx(brute)


def test_displacement_map_binning():
    # box 4, cell 1: 4 x 4 sites. Two cells in site (0, 0) with displacements (1, 0) and (0, 1),
    # one in site (3, 2) with (-2, 0); no CM correction.
    r0 = np.array([[0.2, 0.3], [0.7, 0.9], [3.5, 2.5]])
    d = np.array([[1.0, 0.0], [0.0, 1.0], [-2.0, 0.0]])
    field, h = displacement_map(r0, r0 + d, 4.0, 1.0, cm_frame=False)
    assert h == 1.0 and field.shape == (4, 4, 2)
    assert field[0, 0] == pytest.approx([0.5, 0.5])
    assert field[3, 2].tolist() == [-2.0, 0.0]
    assert np.count_nonzero(np.abs(field).sum(-1)) == 2
    # unwrapped positions outside the box are binned by their wrapped position
    f2, _ = displacement_map(r0 + 8.0, r0 + 8.0 + d, 4.0, 1.0, cm_frame=False)
    assert np.allclose(f2, field)
    # CM frame removes the mean displacement (-1/3, 1/3)
    f3, _ = displacement_map(r0, r0 + d, 4.0, 1.0)
    assert f3[3, 2] == pytest.approx([-2 + 1 / 3, -1 / 3])


def test_rotation_exact_on_grid():
    rng = np.random.default_rng(2)
    c = rng.standard_normal((8, 8))
    x, C = rotate_correlation(c, 0.0)
    k = np.arange(-4, 5)
    assert np.array_equal(x, k.astype(float))
    assert np.allclose(C, c[np.ix_(k % 8, k % 8)])
    # angle pi/2: C(x_par, x_perp) = c(-x_perp, x_par)
    x, C = rotate_correlation(c, np.pi / 2)
    assert np.allclose(C, c[(-k[None, :]) % 8, k[:, None] % 8])


@pytest.mark.parametrize("angle", [0.0, np.pi / 2])
def test_parallel_perp_of_stripes(angle):
    # 32 x 32 cells, one per site. Over the interval every cell moves with the flock (speed 2
    # along `angle`, removed by the CM frame) plus a random displacement along the motion that
    # is constant along the motion direction and varies across it. Then C(x_par, 0) = 1 for all
    # x_par while C(0, x_perp != 0) is ~ 0 (i.i.d. rows: |C| < 5/sqrt(32)).
    rng = np.random.default_rng(4)
    g = np.stack(np.meshgrid(np.arange(32), np.arange(32), indexing="ij"), -1).reshape(-1, 2) + 0.5
    e = np.array([np.cos(angle), np.sin(angle)])
    perp_coord = np.rint(g @ np.array([-e[1], e[0]]) - 0.5).astype(int) % 32
    amp = rng.standard_normal(32)[perp_coord]
    d = 2.0 * e + amp[:, None] * e
    pos = np.stack([g, g + d])
    r = correlation_parallel_perp(pos, np.array([0, 100]), 100, box=32.0)
    x, C = r["x"], r["C"]
    i0 = np.flatnonzero(x == 0)[0]
    assert r["n_maps"] == 1
    assert np.allclose(C[:, i0], 1.0)
    off = np.delete(C[i0, :], i0)
    assert np.max(np.abs(off)) < 5 / np.sqrt(32)


def test_time_averaged_map():
    # 4 x 4 cells, one per site, frames at steps 0, 10, 20. Over each lag-10 interval cell 0
    # moves (+1, 0) then (+3, 0), all other cells stay: in the CM frame cell 0's mean
    # displacement is 2 (1 - 1/16) along x, every other site gets -2/16.
    from spvmpi.analysis.structure import time_averaged_map

    g = np.stack(np.meshgrid(np.arange(4), np.arange(4), indexing="ij"), -1).reshape(-1, 2) + 0.5
    pos = np.stack([g, g, g]).astype(float)
    pos[1, 0, 0] += 1.0
    pos[2, 0, 0] += 4.0
    field, h, n = time_averaged_map(pos, np.array([0, 10, 20]), 10, box=4.0)
    assert n == 2 and h == 1.0
    assert field[0, 0] == pytest.approx([2 * 15 / 16, 0.0])
    assert field[1, 1] == pytest.approx([-2 / 16, 0.0])
