"""Local models of the line locations (analysis.local_models): exact answers on curves each
model represents exactly, and the model spread on a skewed peak."""

import numpy as np
import pytest

from spvmpi.analysis import local_models as lm


@pytest.mark.parametrize("x", [np.linspace(0, 1, 11), np.array([0, 0.2, 0.33, 0.41, 0.5, 0.62, 0.7, 1.0])])
def test_quadratic_peak_is_exact_for_the_polynomial_models(x):
    y = 2.0 - 3.0 * (x - 0.437) ** 2
    V, k, n_local = lm.local_vertices(x, y[None, :])
    for name in ("parabola3", "parabola5", "cubic5"):
        assert V[0, lm.MODELS.index(name)] == pytest.approx(0.437, abs=3e-3 if name == "cubic5" else 1e-9)
    assert n_local[0] == 5


def test_gaussian_peak_is_exact_for_the_log_parabola():
    x = np.linspace(0, 1, 21)
    y = np.exp(-((x - 0.5123) ** 2) / (2 * 0.1**2))
    V, _, _ = lm.local_vertices(x, y[None, :])
    assert V[0, lm.MODELS.index("gauss5")] == pytest.approx(0.5123, abs=1e-9)


def test_peak_at_an_edge_is_flagged():
    x = np.linspace(0, 1, 6)
    r = lm.peak_line(x, 1 + x, 0.01 * np.ones(6))
    assert r["at_edge"] and np.isnan(r["x_peak"])


def test_skewed_peak_model_spread_shrinks_with_the_spacing():
    # a skewed peak (its maximum at 0.55 exactly): the models disagree on a coarse grid and
    # agree on a fine one; the located value's bias shrinks like the spread
    def f(J):
        u = (J - 0.55) / 0.06
        return np.exp(-u * u * (1 + 0.85 * np.tanh(u)) / 2) + 0.02
    out = {}
    for h in (0.05, 0.0125):
        x = np.arange(0, 1.2, h) + 0.3 * h
        out[h] = lm.peak_line(x, f(x), 1e-6 * f(x))
    assert out[0.05]["err_model"] > 4 * out[0.0125]["err_model"]
    assert abs(out[0.05]["x_peak"] - 0.55) < 3 * out[0.05]["err_model"]
    assert abs(out[0.0125]["x_peak"] - 0.55) < 2e-3


def test_log_linear_crossing_is_exact_for_every_model():
    x = np.array([3.0, 3.5, 3.7, 3.74, 3.8, 3.9, 4.2])
    y = 10 ** (-3 + 4.0 * (x - 3.76))
    r = lm.crossing_line(x, y, 0.05 * y)
    for name, v in r["models"].items():
        assert v == pytest.approx(3.76, abs=1e-9), name
    assert r["x_c"] == pytest.approx(3.76, abs=1e-9) and r["err_model"] < 1e-9
    assert (x[r["k"]], x[r["k"] + 1]) == (3.74, 3.8)


def test_crossing_resampled_error_matches_the_sampling_spread():
    # the error of the crossing from four points with 10 % errors: the resampled half-width
    # must match the spread of the estimate over fresh noise within 20 % (200 draws: ±10 %)
    rng = np.random.default_rng(3)
    x = np.array([3.6, 3.7, 3.74, 3.78, 3.82, 3.9])
    true = 10 ** (-3 + 7.5 * (x - 3.765))
    est, err = [], []
    for _ in range(200):
        y = true * (1 + 0.1 * rng.standard_normal(x.size))
        r = lm.crossing_line(x, y, 0.1 * true)
        est.append(r["x_c"])
        err.append(r["err_resample"])
    assert abs(np.mean(err) / np.std(est) - 1) < 0.2
    assert abs(np.mean(est) - 3.765) < 3 * np.std(est) / np.sqrt(200)


def test_no_crossing_is_nan():
    x = np.linspace(3, 4, 5)
    r = lm.crossing_line(x, np.full(5, 1e-5), np.full(5, 1e-6))
    assert np.isnan(r["x_c"]) and r["k"] == -1
