"""theory.onset (rigid limit, first correction in the caged velocity noise, Kuramoto limit) and
theory.onset_report: symbolic limits, the two averaging steps against Monte Carlo, and the
committed onset_predictions.json / docs/THEORY.md section regenerated from the committed data."""
import json
import math
import os

import numpy as np
import pytest

from spvmpi.theory import onset, onset_report

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")
DATA = os.path.join(ROOT, "docs", "theory_data")


def test_symbolic_limits_vanish():
    for name, residual in onset.limit_checks().items():
        assert residual == 0, name


def test_direction_response_against_monte_carlo():
    # <cos arg(V e_x + w)> for a Gaussian w of total variance sigma^2: V sqrt(pi)/(2 sigma) + O(V^2)
    rng = np.random.default_rng(5)
    sigma, V, n = 0.3, 0.03, 2_000_000
    w = rng.normal(scale=sigma / math.sqrt(2), size=(n, 2))
    c = (V + w[:, 0]) / np.hypot(V + w[:, 0], w[:, 1])
    se = c.std() / math.sqrt(n)
    pred = V * math.sqrt(math.pi) / (2 * sigma)
    assert abs(c.mean() - pred) < 4 * se + 0.02 * pred  # O(V^2/sigma^2) = 1 % here
    assert abs(c.mean() - 2 * pred) > 10 * se  # a factor 2 (e.g. per-component sigma) rejected


def test_von_mises_linear_response_against_the_density():
    # <cos theta> of exp((h/Dr) cos theta) is I1/I0(h/Dr) -> h/(2 Dr)
    from scipy.special import i0, i1
    Dr, h = 0.5, 1e-3
    assert i1(h / Dr) / i0(h / Dr) == pytest.approx(h * float(onset.von_mises_response().subs(
        onset.S.Dr, Dr)), rel=1e-6)


def test_first_correction_numbers():
    # J_c = 4 Dr sigma/(sqrt(pi) v0); at Gaussian <1/|w|> = sqrt(pi)/sigma the two forms agree
    assert onset.jc_first_correction(0.3, 1.0, 0.5) == pytest.approx(4 * 0.5 * 0.3 / math.sqrt(math.pi))
    assert onset.jc_from_inverse_speed(math.sqrt(math.pi) / 0.3, 1.0, 0.5) == pytest.approx(
        onset.jc_first_correction(0.3, 1.0, 0.5))


@pytest.mark.skipif(not os.path.exists(os.path.join(DATA, "onset_study.json")),
                    reason="no committed onset study")
def test_predictions_and_section_are_regenerated_from_committed_data(monkeypatch):
    monkeypatch.chdir(ROOT)  # the data files name each other relative to the repository root
    built = onset_report.build("docs/theory_data")
    with open("docs/theory_data/onset_predictions.json") as fh:
        committed = json.load(fh)
    with open("docs/THEORY.md") as fh:
        doc = fh.read()
    assert json.loads(json.dumps(built)) == committed
    assert onset_report.markdown(committed) in doc
    for e in committed["entries"]:  # one entry per (p0, Dr, N, method) with J_c and error
        assert {"p0", "Dr", "N", "method", "J_c", "error"} <= set(e)
        if "z" in e and e["z"] is not None:
            assert (abs(e["z"]) < onset_report.Z_AGREE) == (e["verdict"] == "agrees")
