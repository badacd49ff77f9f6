"""Phase classification and transition lines on synthetic inputs with known answers."""

import numpy as np
import pytest

from spvmpi.analysis.phases import (classify_flocking, classify_solid, crossing_interpolation_error,
                                   flocking_line, log_crossing, parabolic_peak,
                                   peak_interpolation_error, phase_diagram, solid_liquid_line)


def test_classify_solid_with_q_crosscheck():
    r = classify_solid([1e-5, 2e-3, 5e-4, np.nan], q=[3.70, 3.90, 3.85, 3.7])
    assert r["solid"].tolist() == [True, False, True, True]
    # third point: D says solid, q = 3.85 > 3.813 says liquid -> flagged
    assert r["disagree"].tolist() == [False, False, True, False]
    assert r["decided_by"].tolist() == ["d_self", "d_self", "d_self", "q"]
    assert classify_solid([1e-4, 1.0])["solid"].tolist() == [True, False]


def test_classify_flocking_finite_size_threshold():
    N = 400  # sqrt(pi/(4N)) = 0.0443, threshold 4x = 0.177
    r = classify_flocking([0.05, 0.9, 0.9, 0.3], N, J=[0.1, 2.0, 0.2, 2.0],
                          J_c=[0.5, 0.5, 0.5, np.nan])
    assert r["phi_threshold"][0] == pytest.approx(4 * np.sqrt(np.pi / (4 * N)))
    assert r["flocking"].tolist() == [False, True, False, True]
    assert r["disagree"].tolist() == [False, False, True, False]
    # random orientations at N = 100 (phi = 0.0886) are not flocking
    assert not classify_flocking([0.0886], 100)["flocking"][0]


def test_log_crossing_exact():
    # D = 1e-3 * 10**(4 (p0 - 3.77)) is log-linear: crossing exactly at p0 = 3.77, off-grid
    p0 = np.linspace(3.5, 4.0, 6)
    D = 1e-3 * 10 ** (4 * (p0 - 3.77))
    assert log_crossing(p0, D) == pytest.approx(3.77, abs=1e-12)
    assert np.isnan(log_crossing(p0, np.full(6, 1e-5)))   # all solid
    assert np.isnan(log_crossing(p0, np.full(6, 1e-1)))   # all liquid
    # noise-level negatives on the solid side are clipped at the floor 1e-6
    assert log_crossing([3.6, 3.8], [-1e-7, 1e-1]) == pytest.approx(3.6 + 0.2 * 3 / 5)


def test_parabolic_peak_exact_on_nonuniform_grid():
    J = np.array([0.0, 0.2, 0.5, 0.9, 1.6, 3.0])
    chi = 5.0 - 2.0 * (J - 0.73) ** 2
    x, y, edge = parabolic_peak(J, chi)
    assert (x, y, edge) == (pytest.approx(0.73), pytest.approx(5.0), False)
    x, y, edge = parabolic_peak(J, -J)
    assert edge and x == 0.0


def test_lines_with_resampled_point_errors():
    # 6 replicas per point with Gaussian noise (sd 0.2 on chi, relative 10 % on D), summarised
    # as mean ± sem: the estimate must lie within 4 errors of the true location.
    rng = np.random.default_rng(7)
    J = np.linspace(0.0, 3.0, 13)
    chi_true = 3.0 * np.exp(-((J - 1.2) ** 2) / 0.5)
    reps = np.array([c + 0.2 * rng.standard_normal(6) for c in chi_true])
    r = flocking_line(J, reps.mean(1), reps.std(1, ddof=1) / np.sqrt(6), n_boot=300)
    assert not r["at_edge"] and 0 < r["err"] < 0.3
    assert abs(r["J_c"] - 1.2) < 4 * r["err"]
    p0 = np.linspace(3.5, 4.0, 11)
    D_true = 1e-3 * 10 ** (6 * (p0 - 3.83))
    D_reps = np.array([d * (1 + 0.1 * rng.standard_normal(6)) for d in D_true])
    s = solid_liquid_line(p0, D_reps.mean(1), D_reps.std(1, ddof=1) / np.sqrt(6), n_boot=300)
    assert 0 < s["err"] < 0.05
    assert abs(s["x_c"] - 3.83) < 4 * s["err"]


def test_interpolation_error_of_a_crossing_on_a_coarse_grid():
    # exact points (no noise) of a curved log D on a grid 0.3 apart: resampling gives nothing,
    # the interpolation error must cover the true crossing and stay below h/sqrt(12).
    p0 = np.array([3.0, 3.3, 3.6, 3.9, 4.2])
    logD = -3 + 4 * (p0 - 3.47) - 6 * (p0 - 3.47) ** 2  # crossing at 3.47 exactly
    s = solid_liquid_line(p0, 10 ** logD, np.zeros(5), n_boot=10)
    assert np.isnan(s["err_resample"]) and 0 < s["err"] <= 0.3 / np.sqrt(12) + 1e-12
    assert abs(s["x_c"] - 3.47) <= s["err"] + 1e-9  # the log-D parabola is exact here
    assert crossing_interpolation_error(p0[1:3], 10 ** logD[1:3]) == pytest.approx(0.3 / np.sqrt(12))
    # a straight line in log D is interpolated exactly
    assert crossing_interpolation_error(p0, 10 ** (-3 + 5 * (p0 - 3.47))) == pytest.approx(0, abs=1e-9)
    # the peak of a Gaussian chi: the y- and log-y parabolas differ by less than h/sqrt(12)
    J = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    e = peak_interpolation_error(J, np.exp(-(J - 0.8) ** 2))
    assert 0 < e < 0.5 / np.sqrt(12)


def test_phase_diagram_four_phases():
    # 2 x 4 grid, N = 100: solid for p0 = 3.6 (D = 1e-5, q = 3.7), liquid for p0 = 4.0
    # (D = 0.1, q = 3.95); chi peaks at J = 1 (grid 0, 0.5, 1, 2), phi high for J > 1.
    pts = []
    for p0, D, q in ((3.6, 1e-5, 3.7), (4.0, 0.1, 3.95)):
        for J, phi, chi in ((0.0, 0.09, 0.2), (0.5, 0.1, 1.0), (1.0, 0.5, 6.0), (2.0, 0.95, 0.5)):
            pts.append(dict(N=100, p0=p0, J=J, d_self=D, q=q, phi=phi, chi=chi,
                            d_self_err=0.0, chi_err=0.0))
    pts.append(dict(N=36, p0=3.6, J=0.0, d_self=1.0, q=4.0, phi=0.1, chi=1.0))  # other N ignored
    dg = phase_diagram(pts, n_boot=20)
    assert dg["N"] == 100
    assert dg["J"].tolist() == [0.0, 0.5, 1.0, 2.0]
    lab = dg["label"]
    assert lab[0, 0] == "stationary solid" and lab[0, 1] == "stationary liquid"
    assert lab[3, 0] == "flocking solid" and lab[3, 1] == "flocking liquid"
    # J = 1 is the chi peak itself (J_c = 1, parabola through 0.5, 1, 2): J > J_c fails
    assert lab[2, 0] == "stationary solid"
    fl = {r["p0"]: r for r in dg["flocking_line"]}
    assert 1.0 < fl[3.6]["J_c"] < 1.3  # parabola through (0.5, 1), (1, 6), (2, 0.5): 1.234
    sl = {r["J"]: r for r in dg["solid_liquid"]}
    assert sl[0.0]["p0_c"] == pytest.approx(3.6 + 0.4 * 2 / 4)  # log10: -5 -> -1, crossing -3
    assert any("J=1" in d for d in dg["disagreements"])  # phi = 0.5 above threshold, J <= J_c
