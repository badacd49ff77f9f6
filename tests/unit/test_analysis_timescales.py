"""tau_Q, tau_cage, delta from the MSD crossover and D_self on exact curves."""

import numpy as np
import pytest

from spvmpi.analysis.motion import LagCurve, d0_free, d_self, delta_from_msd, tau_q
from spvmpi.analysis.structure import tau_cage


def curve(t, v):
    t = np.asarray(t, float)
    return LagCurve(np.arange(1, t.size + 1), t, np.asarray(v, float), np.zeros(t.size),
                    np.full(t.size, 10))


def test_tau_q_exponential():
    # Q = exp(-t/5) on a dense grid: int_{1}^{tmax} Q dt = 5 (e^{-1/5} - e^{-tmax/5});
    # trapezoid error ~ h^2/12 * integral of Q'' -> < 1e-4 here.
    t = np.linspace(0, 200, 20001)
    r = tau_q(t, np.exp(-t / 5), t_star=1.0)
    assert r["tau_Q"] == pytest.approx(5 * (np.exp(-0.2) - np.exp(-40)), abs=1e-4)
    assert not r["truncated"]
    r = tau_q(t[:200], np.exp(-t[:200] / 5), t_star=1.0)   # stops at t = 1.99: Q = 0.67 left
    assert r["truncated"]
    assert np.isnan(tau_q([0, 1], [1, 1], t_star=5.0)["tau_Q"])


def test_tau_cage_interpolation_and_solid():
    t = np.array([0.0, 1.0, 2.0, 4.0, 8.0])
    m = np.array([1.0, 1.1, 1.5, 2.5, 4.0])      # doubles between t = 2 and 4: 2 + 2*0.5/1
    r = tau_cage(t, m, tau_free=1.0)
    assert r["found"] and r["tau_cage"] == pytest.approx(3.0)
    assert r["tau_cage_star"] == pytest.approx(2.0) and r["inv_tau_cage"] == pytest.approx(1 / 3)
    s = tau_cage(t, np.full(5, 1.0))             # caged: never doubles -> 1/tau = 0
    assert not s["found"] and np.isnan(s["tau_cage"]) and s["inv_tau_cage"] == 0.0


def test_d_self_exact_line_and_window():
    # MSD = 4 D t + c with D = 0.3, c = -2 (ABP-like offset): slope exact, D_self = D/D0 with
    # D0 = v0^2/(2 Dr) = 1; the raw ratio MSD/(4 t D0) at t_max is biased low by c/(4 t_max).
    t = np.geomspace(0.1, 1000, 41)
    r = d_self(curve(t, 4 * 0.3 * t - 2.0), d0_free(1.0, 0.5))
    assert r["d_self"] == pytest.approx(0.3, rel=1e-10)
    assert r["window"] == pytest.approx([100.0, 1000.0])
    assert r["d_self_err"] == pytest.approx(0.0, abs=1e-10)
    assert r["ratio_last"] == pytest.approx(0.3 - 2.0 / 4000)
    # a curve still bending in the window (MSD ~ t^0.8) gets a large sub-window spread
    b = d_self(curve(t, t**0.8), 1.0)
    assert b["d_self_sub_spread"] > 0.1 * abs(b["d_self"])


def test_delta_from_msd_crossover():
    # caged-then-diffusive MSD: plateau 0.4 then 4 D t, D = 1e-3: the local exponent dips to
    # ~0 and recovers; t_sd lies between the plateau and the diffusive regime and
    # delta = sqrt(MSD(t_sd)) is of the order of the plateau sqrt(0.4) = 0.63.
    t = np.geomspace(0.01, 1e5, 120)
    m = 0.4 * (1 - np.exp(-t)) + 4e-3 * t
    r = delta_from_msd(curve(t, m))
    assert r["found"] and 10 < r["t_sd"] < 1e3
    assert 0.6 < r["delta"] < 1.0
    # purely diffusive: no subdiffusive regime -> default 0.66
    r = delta_from_msd(curve(t, 4 * t))
    assert not r["found"] and r["delta"] == 0.66
