"""Finite-size scaling (analysis.fss) on synthetic curves built from a known scaling function:
U(x; N) = f((x − x_c) N^{1/ν̄}) (+ a correction to scaling), m = N^{−β/ν̄} F(z), plus Gaussian noise
of the stated size. The estimators must recover x_c and the exponents within their errors."""
import json
import math

import numpy as np
import pytest

from spvmpi.analysis import fss

XC, INV_NU, BETA_NU = 1.0, 0.5, 0.25
SIZES = [64, 128, 256, 512, 1024]


def _binder(x, n, corr=0.0):
    z = (x - XC) * n**INV_NU
    return 1 / 3 + (1 / 6) * (1 + np.tanh(z / 2)) + corr * n**-0.5 * np.exp(-z * z)


X_GRID = np.linspace(0.8, 1.2, 17)


def _curves(rng, err=0.004, corr=0.0, x=X_GRID):
    us = [_binder(x, n, corr) + err * rng.standard_normal(x.size) for n in SIZES]
    return [x] * len(SIZES), us, [np.full(x.size, err)] * len(SIZES)


def test_crossing_of_two_noisy_lines_is_calibrated():
    """Two straight lines crossing at x = 0.3: the bootstrap error is the scatter of the
    crossing over noise realisations (pull sd within its sampling error), and unbiased."""
    rng = np.random.default_rng(5)
    x = np.linspace(0.0, 1.0, 11)
    pulls, errs = [], []
    for _ in range(120):
        e = 0.01
        u1 = 0.5 + 0.2 * (x - 0.3) + e * rng.standard_normal(x.size)
        u2 = 0.5 + 0.6 * (x - 0.3) + e * rng.standard_normal(x.size)
        c = fss.binder_crossing(x, u1, np.full(11, e), x, u2, np.full(11, e), n_boot=200,
                                seed=int(rng.integers(1 << 30)))
        pulls.append((c.x - 0.3) / c.err)
        errs.append(c.err)
    pulls = np.array(pulls)
    # sd of 120 unit normals: 1 ± 0.065; the model term adds a little
    assert 0.8 < pulls.std() < 1.2, pulls.std()
    assert abs(pulls.mean()) < 3 / math.sqrt(120)


def test_adjacent_sizes_within_their_errors_do_not_cross():
    """N = 64 and 128 with errors of 0.004 at a spacing of 0.025: ΔU changes by ~1σ across its
    sign change, so no crossing is claimed (noise alone gives sign changes)."""
    rng = np.random.default_rng(13)
    xs, us, es = _curves(rng)
    c = fss.binder_crossing(xs[0], us[0], es[0], xs[1], us[1], es[1], n_boot=50)
    assert math.isnan(c.x)


def test_crossing_needs_a_sign_change():
    x = np.linspace(0, 1, 6)
    c = fss.binder_crossing(x, x, np.full(6, 0.01), x, x + 1.0, np.full(6, 0.01), n_boot=50)
    assert math.isnan(c.x) and math.isnan(c.err)


def test_crossing_on_different_grids_interpolates():
    """Curve 2 on a shifted, coarser grid: it is interpolated onto curve 1's points."""
    x1 = np.linspace(0.0, 1.0, 21)
    x2 = np.linspace(0.05, 0.95, 7)
    c = fss.binder_crossing(x1, 0.2 * (x1 - 0.42), np.full(21, 1e-4),
                            x2, 0.9 * (x2 - 0.42), np.full(7, 1e-4), n_boot=100)
    assert c.x == pytest.approx(0.42, abs=5e-3)


def test_onset_without_corrections_recovers_xc_in_every_pair():
    rng = np.random.default_rng(11)
    r = fss.onset(SIZES, *_curves(rng), theta=INV_NU, n_boot=200)
    assert len(r["pairs"]) == 10
    for p in r["pairs"]:
        assert abs(p["x"] - XC) < 3 * p["err"], p
    assert abs(r["x_c"] - XC) < 2 * r["err"]
    assert r["err"] < 0.03


def test_onset_extrapolates_a_drifting_crossing():
    """A correction to scaling moves the small pairs' crossings by several of their errors; the
    extrapolated x_c still contains x_c = 1 within its stated (stat ⊕ sys) error, and the error
    is small enough to tell x_c = 1 from 1.12."""
    rng = np.random.default_rng(12)
    r = fss.onset(SIZES, *_curves(rng, err=0.002, corr=0.3), theta=INV_NU, n_boot=200)
    small = next(p for p in r["pairs"] if (p["n1"], p["n2"]) == (64, 128))
    assert abs(small["x"] - XC) > 3 * small["err"]  # the drift is real
    assert abs(r["x_c"] - XC) < 2 * r["err"]
    assert r["err"] < 0.04
    assert r["err_sys"] > 0 and "θ = 0.5" in r["method"]


def test_onset_with_two_sizes_reports_the_pair():
    rng = np.random.default_rng(13)
    xs, us, es = _curves(rng)
    r = fss.onset(SIZES[::4], xs[::4], us[::4], es[::4], n_boot=100)  # N = 64, 1024
    assert np.isfinite(r["x_c"]) and r["x_c"] == r["pairs"][0]["x"] and math.isnan(r["err_sys"])
    assert "fewer than 3 pairs" in r["method"]


def test_onset_is_reproducible():
    rng = np.random.default_rng(14)
    c = _curves(rng)
    a = fss.onset(SIZES, *c, n_boot=50, seed=3)
    b = fss.onset(SIZES, *c, n_boot=50, seed=3)
    assert json.dumps(a) == json.dumps(b)  # NaN-safe comparison, bit for bit


def test_peak_exponent_recovers_gamma_over_nu():
    rng = np.random.default_rng(2)
    x = np.linspace(0.5, 1.5, 21)
    heights, errs = [], []
    for n in SIZES:
        z = (x - XC) * n**INV_NU
        chi = n**0.5 / (1 + z * z)
        e = 0.02 * chi
        pk = fss.susceptibility_peak(x, chi + e * rng.standard_normal(x.size), e, n_boot=200,
                                     n_top=3)
        assert abs(pk["x"] - XC) < 3 * pk["x_err"] + 1e-3
        heights.append(pk["height"])
        errs.append(pk["height_err"])
    g = fss.peak_exponent(SIZES, heights, errs)
    assert abs(g["gamma_nu"] - 0.5) < 3 * g["err"] and g["err"] < 0.05


def test_peak_at_the_grid_edge_is_flagged():
    x = np.linspace(0, 1, 6)
    pk = fss.susceptibility_peak(x, x, np.full(6, 0.01), n_boot=20)
    assert pk["at_edge"] and pk["x"] == 1.0


def test_data_collapse_recovers_the_exponents():
    rng = np.random.default_rng(3)
    x = np.linspace(0.85, 1.15, 13)
    xs, ms, es = [], [], []
    for n in SIZES[:4]:
        z = (x - XC) * n**INV_NU
        m = n**-BETA_NU * np.log1p(np.exp(2 * z))
        e = 0.01 * m
        xs.append(x)
        ms.append(m + e * rng.standard_normal(x.size))
        es.append(e)
    c = fss.data_collapse(SIZES[:4], xs, ms, es, start=(0.97, 0.6, 0.3), n_boot=8)
    for key, true in (("x_c", XC), ("inv_nu", INV_NU), ("beta_nu", BETA_NU)):
        assert abs(c[key] - true) < max(4 * c[key + "_err"], 0.01), (key, c)
    assert c["S"] < 3


def test_binder_collapse_with_beta_fixed_is_not_pulled_by_an_amplitude_correction():
    """m = N^{-β/ν̄} F(z) (1 − 3 N^{-1/2} tanh z), a correction to scaling that depends on z (as
    the Kuramoto R's does): the three-parameter collapse of m trades 1/ν̄ against β/ν̄ and misses
    1/ν̄; the dimensionless U (β/ν̄ ≡ 0, no amplitude to correct) recovers it within its error,
    and β/ν̄ is then fitted alone with the U collapse's resampled (x_c, 1/ν̄) carried along."""
    rng = np.random.default_rng(5)
    x = np.linspace(0.85, 1.15, 11)
    xs, ms, es, us, ues = [], [], [], [], []
    for n in SIZES:
        z = (x - XC) * n**INV_NU
        m = n**-BETA_NU * np.log1p(np.exp(2 * z)) * (1 - 3.0 * n**-0.5 * np.tanh(z))
        e = 0.01 * m
        xs.append(x)
        ms.append(m + e * rng.standard_normal(x.size))
        es.append(e)
        us.append(_binder(x, n) + 0.003 * rng.standard_normal(x.size))
        ues.append(np.full(x.size, 0.003))
    free = fss.data_collapse(SIZES, xs, ms, es, start=(1.0, 0.5, 0.25), n_boot=0)
    assert abs(free["inv_nu"] - INV_NU) > 0.03  # the amplitude correction pulls the free fit
    u, draws = fss.data_collapse(SIZES, xs, us, ues, start=(0.98, 0.6, 0.0),
                                 fixed={"beta_nu": 0.0}, n_boot=12, return_draws=True)
    assert u["beta_nu"] == 0.0 and u["beta_nu_err"] == 0.0 and draws.shape == (12, 3)
    for key, true in (("x_c", XC), ("inv_nu", INV_NU)):
        assert abs(u[key] - true) < 3 * u[key + "_err"], (key, u)
    b = fss.data_collapse(SIZES, xs, ms, es, start=(u["x_c"], u["inv_nu"], 0.2),
                          fixed={"x_c": u["x_c"], "inv_nu": u["inv_nu"]},
                          fixed_draws=draws[:, :2], n_boot=12)
    assert b["x_c"] == u["x_c"] and b["inv_nu_err"] > 0  # the carried draws give it an error
    assert np.isfinite(b["beta_nu_err"]) and b["beta_nu_err"] > 0
    with pytest.raises(ValueError, match="fixed"):
        fss.data_collapse(SIZES, xs, us, ues, fixed={"nu": 2.0})


def test_peak_bracket_is_per_size():
    b = fss.peak_bracket({100: 0.4, 400: 0.5}, {100: 0.6, 400: 0.45, 900: 0.3})
    assert b["by_size"] == {100: (0.4, 0.6), 400: (0.45, 0.5)} and b["largest"] == (0.45, 0.5)
