"""Poisson-Voronoi statistics of uniformly random centres (unit density), from the engine's
geometry: <A> = 1, <P> = 4 and <sides> = 6 exactly, Var(A) = 0.280, <P/sqrt A> = 4.186
(Meijering 1953 and Gilbert 1962, tabulated in Okabe, Boots, Sugihara & Chiu, "Spatial
Tessellations", 2nd ed., Wiley 2000, ch. 5; q_rand = 4.186 as quoted by the paper, Giavazzi
et al. 2018; provenance in tests/validation/README.md).

Error bars: M = 64 independent tissues of N = 1600 cells (fixed seeds 5000..5063); each
quantity is estimated per tissue, and the standard error is the standard deviation of the
per-tissue estimates over sqrt(M). Tolerance: 4 standard errors, plus, for the two constants
known only to about three decimals (Var A and q), an allowance of 0.003 for the reference's
rounding and the O(1/N) finite-size bias of a periodic box with exactly N points (measured
here for N = 400: Var(A) = 0.2759 +- 0.0016, vs 0.2833 +- 0.0020 for N = 10^4).
"""
import numpy as np
import pytest

import spvmpi

M, N = 64, 1600


@pytest.fixture(scope="module")
def samples():
    out = {"A": [], "P": [], "varA": [], "q": [], "sides": []}
    for s in range(M):
        t = spvmpi.Tissue.random(N, seed=5000 + s)
        a, p = t.areas(), t.perimeters()
        out["A"].append(a.mean())
        out["P"].append(p.mean())
        out["varA"].append(np.mean((a - 1.0) ** 2))  # the mean area is exactly 1
        out["q"].append(np.mean(p / np.sqrt(a)))
        out["sides"].append(t.neighbor_counts().mean())
    return {k: np.array(v) for k, v in out.items()}


def _mean_se(v):
    return v.mean(), v.std(ddof=1) / np.sqrt(len(v))


def test_mean_area_and_sides_exact(samples):
    assert np.allclose(samples["A"], 1.0, rtol=0, atol=1e-12)
    assert np.all(samples["sides"] == 6.0)


@pytest.mark.parametrize("key,expected,allowance", [("P", 4.0, 0.0), ("varA", 0.280, 0.003),
                                                    ("q", 4.186, 0.003)])
def test_poisson_voronoi_moments(samples, key, expected, allowance):
    m, se = _mean_se(samples[key])
    assert se > 0
    assert abs(m - expected) <= 4 * se + allowance, (
        f"{key}: {m:.5f} +- {se:.5f} (M={M} tissues of N={N}), expected {expected} "
        f"(tolerance 4 SE + {allowance})")
