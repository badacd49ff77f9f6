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
            assert (abs(e["z"]) <= e["z_limit"] + 0.005) == (e["verdict"] == "agrees")
            assert e["z_limit"] >= onset_report.Z_AGREE - 1e-9  # t tails are never thinner
    # every paper point has the network's J_c(oo) entry and its chi_phi peaks up to N = 900
    points = {(e["p0"], e["Dr"]) for e in committed["entries"] if e["N"] == "inf"
              and e["method"].startswith("harmonic network J_c(oo)")}
    assert points == {(2.9, 0.5), (3.0, 0.5), (3.1, 0.5), (3.1, 0.25), (3.1, 1.0)}
    assert {e["N"] for e in committed["entries"] if e["method"] == "harmonic network chi_phi peak"} \
        == {100, 256, 400, 900}


def test_t_quantile_verdict_limits():
    assert onset_report.threshold(None) == pytest.approx(3.0)
    assert onset_report.threshold(math.inf) == pytest.approx(3.0)
    assert onset_report.threshold(2) > 9.0  # t_2 at the 3-sigma tail: 19.2
    assert onset_report.threshold(1000) == pytest.approx(3.0, abs=0.02)
    # Welch-Satterthwaite: two equal errors with 3 dof each give 6
    assert onset_report._dof(0.1, 3, 0.1, 3) == pytest.approx(6.0)
    assert onset_report._dof(0.1, None, 0.0, 3) is None


def _synthetic_onsets(path, value=0.52):
    doc = {"schema": "synthetic, the fields of analysis.onset_claims.onsets_document",
           "entries": [{"p0": 3.1, "D_r": 0.5, "phase": "solid", "J_c_inf": value,
                        "error_stat": 0.01, "error_syst": 0.02, "error": math.hypot(0.01, 0.02),
                        "sizes": [100, 256, 400, 900], "status": "target reached", "dt": 0.01,
                        "chi_phi_peaks": {"400": {"x": 0.47, "x_err": 0.001},
                                          "100": {"x": 0.53, "x_err": 0.5}}},
                       {"p0": 3.0, "D_r": 0.5, "phase": "solid", "J_c_inf": None,
                        "status": "not yet measured"}]}
    with open(path, "w") as fh:
        json.dump(doc, fh)


@pytest.mark.skipif(not os.path.exists(os.path.join(DATA, "network_onset.json")),
                    reason="no committed network study")
def test_spv_onsets_json_is_picked_up_when_it_exists(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    path = tmp_path / "onsets.json"
    absent = onset_report.build("docs/theory_data", onsets_path=str(tmp_path / "none.json"))
    _synthetic_onsets(path)
    built = onset_report.build("docs/theory_data", onsets_path=str(path))
    key = lambda e: (e["p0"], e["Dr"], e["N"], e["method"])  # noqa: E731
    inf = [e for e in built["entries"] if e["N"] == "inf" and e["p0"] == 3.1 and e["Dr"] == 0.5
           and e["method"].startswith("harmonic network J_c(oo)")][0]
    assert inf["measured"] == 0.52 and "target reached" in inf["measured_what"]
    if inf["J_c"] is not None:
        z = (0.52 - inf["J_c"]) / math.hypot(math.hypot(0.01, 0.02), inf["error"])
        assert inf["z"] == pytest.approx(z, abs=0.01)
    # the approximations are set beside the SPV's J_c(oo) too, and the entry without a value
    # (p0 = 3.0) is ignored
    assert any("z_spv" in e for e in built["entries"] if e["p0"] == 3.1 and e["Dr"] == 0.5)
    assert not any("z_spv" in e for e in built["entries"] if e["p0"] == 3.0)
    # the per-N peak of onsets.json replaces the reduced runs' at N = 400
    pk = [e for e in built["entries"] if key(e) == (3.1, 0.5, 400, "harmonic network chi_phi peak")][0]
    assert pk["measured"] == 0.47 and "onsets.json" in pk["measured_what"]
    pk100 = [e for e in built["entries"] if key(e) == (3.1, 0.5, 100, "harmonic network chi_phi peak")][0]
    assert "onsets.json" not in pk100["measured_what"]  # the reduced runs' peak is more precise
    assert "Against the SPV's J_c(oo)" in onset_report.markdown(built)
    # without the file nothing is compared with an SPV J_c(oo)
    assert not any("z_spv" in e for e in absent["entries"])
    assert all("measured" not in e for e in absent["entries"] if e["N"] == "inf"
               and e["method"].startswith("harmonic network J_c(oo)"))
