"""Order-parameter moments and Binder cumulants (analysis.moments): exact rotor values, and
errors calibrated on independent replicas of correlated series."""
import numpy as np
import pytest

from spvmpi.analysis import moments
from spvmpi.analysis.stats import autocorr_time


def _rotors(rng, n_cells, n_samples, step):
    """P(t) of N independent rotors whose angles random-walk by N(0, step²) per sample
    (uniform start): at every time the angles are independent and uniform."""
    th = rng.uniform(0, 2 * np.pi, n_cells) + np.cumsum(step * rng.standard_normal((n_samples, n_cells)), axis=0)
    return np.hypot(np.cos(th).sum(axis=1), np.sin(th).sum(axis=1)) / n_cells


def test_rotor_moments_are_exact_for_small_n():
    """The closed forms against brute-force enumeration of N = 2 (⟨P⁴⟩ by quadrature)."""
    a = np.linspace(0, 2 * np.pi, 4001)[:-1]
    p2 = (2 + 2 * np.cos(a)) / 4  # |n1 + n2|² / 4 with relative angle a
    r = moments.rotor_moments(2)
    assert r["m2"] == pytest.approx(p2.mean(), rel=1e-12)
    assert r["m4"] == pytest.approx((p2 ** 2).mean(), rel=1e-12)
    assert r["binder"] == pytest.approx(1 / 3 + 1 / 6)


def test_independent_rotors_give_the_exact_binder_cumulant():
    rng = np.random.default_rng(1)
    n = 12
    mo = moments.order_moments(_rotors(rng, n, 60000, 0.3), n)
    ex = moments.rotor_moments(n)
    for k in ("m2", "m4", "binder"):
        assert abs(mo[k].value - ex[k]) < 3 * mo[k].err, (k, mo[k], ex[k])
    assert mo["binder"].err < 0.01
    # chi_P = N(<P²> − <P>²) = 1 − N <P>², <P> from the same series
    assert mo["chi"].value == pytest.approx(n * (mo["m2"].value - mo["mean"].value ** 2), rel=1e-9)


@pytest.mark.parametrize("key", ["m2", "m4", "chi", "binder"])
def test_errors_are_calibrated_over_replicas(key):
    """40 independent correlated series: pulls about the replica mean have sd 1 (± 0.11 for 40
    replicas; bounds at ~2.5 sampling sd)."""
    rng = np.random.default_rng(2)
    ests = [moments.order_moments(_rotors(rng, 8, 12000, 0.15), 8)[key] for _ in range(40)]
    v = np.array([e.value for e in ests])
    s = np.array([e.err for e in ests])
    pulls = (v - v.mean()) / s / np.sqrt(1 - 1 / v.size)
    assert 0.72 < pulls.std() < 1.3, pulls.std()


def _slow_amplitude(rng, n):
    """m = a(t) s(t): a slow positive amplitude (AR(1), τ ≈ 200 samples) times a sign that
    flips every sample at random, so m decorrelates at once while m² follows a(t)."""
    a = np.empty(n)
    a[0] = 0.0
    z = rng.standard_normal(n)
    for k in range(1, n):
        a[k] = 0.995 * a[k - 1] + 0.1 * z[k]
    return (1.0 + 0.5 * np.tanh(a)) * rng.choice([-1.0, 1.0], n)


def test_blocks_follow_the_slowest_fluctuation_not_m():
    """Here m decorrelates at once but m² (hence χ and U) only over ~200 samples: the blocks
    are sized by the slow fluctuation (blocks of 20 τ(m²), not the 64 of τ(m)), and the χ errors
    are calibrated over 30 replicas (pull sd 1 ± 0.13)."""
    rng = np.random.default_rng(3)
    series = [_slow_amplitude(rng, 40000) for _ in range(30)]
    assert autocorr_time(series[0]) < 1.0 < 50 < autocorr_time(series[0] ** 2)
    nb, tau = moments.moment_blocks(series[0])
    assert tau > 50 and nb == int(40000 // (20 * tau)) < 64
    ests = [moments.order_moments(m, 1)["chi"] for m in series]
    v = np.array([e.value for e in ests])
    s = np.array([e.err for e in ests])
    sd = ((v - v.mean()) / s).std() / np.sqrt(1 - 1 / v.size)
    assert 0.7 < sd < 1.35, sd


def test_short_series_gives_nan_not_an_error():
    mo = moments.order_moments([0.1, 0.2, 0.3], 4)
    assert np.isnan(mo["binder"].value) and np.isnan(mo["chi"].err)


def _run(tmp_path, obs, seed=0):
    from spvmpi.analysis.synthetic import synthetic_attrs, write_task_file

    rng = np.random.default_rng(seed)
    series = []
    for rep in range(2):
        P = _rotors(rng, 16, 3000, 0.3)
        phi = _rotors(rng, 16, 3000, 0.3)
        s = dict(step=np.arange(3000) * 10, phi=phi, polarisation=P)
        write_task_file(tmp_path / "run" / "tasks" / f"t{rep}.h5",
                        synthetic_attrs(f"t{rep}", (0, 0), 3.8, 0.0, 16, rep, 0.01, 30000, obs), s)
        series.append(s)
    return series


def test_polarisation_and_binder_phi_through_the_registry(tmp_path):
    """A job asking for them records the polarisation series beside φ; `analyze` gives ⟨P⟩, ⟨P²⟩,
    ⟨P⁴⟩, χ_P, U_P and U_φ per point, each the replica mean of order_moments; U_φ only when asked
    for by name (its φ series serves φ and χ_φ too)."""
    from spvmpi.analysis.pipeline import AnalysisConfig, analyze_run
    from spvmpi.ensemble import jobspec

    job = tmp_path / "job.toml"
    job.write_text('n_cells = [16]\np0 = [3.8]\nJ = [0.0]\nseed = 1\nproduction_steps = 100\n'
                   'series_every = 5\nobservables = ["polarisation", "binder_phi"]\noutput = "o"\n')
    spec = jobspec.load(job)
    assert spec.series == ("phi", "polarisation")
    series = _run(tmp_path, ["phi", "polarisation", "binder_phi"])
    cfg = AnalysisConfig(make_figures=False, n_boot=10, discard_fraction=0.0)
    (pt,) = analyze_run(tmp_path / "run", config=cfg)["points"]
    per = [moments.order_moments(s["polarisation"], 16) for s in series]
    for out, key in (("P", "mean"), ("P2", "m2"), ("P4", "m4"), ("chi_P", "chi"), ("binder_P", "binder")):
        assert pt[out] == pytest.approx(np.mean([p[key].value for p in per]), rel=1e-12), out
        assert pt[out + "_err"] > 0
    assert pt["binder_phi"] == pytest.approx(
        np.mean([moments.order_moments(s["phi"], 16)["binder"].value for s in series]), rel=1e-12)
    # J = 0 rotors: U_P = 1/3 + 1/(3N)
    assert abs(pt["binder_P"] - moments.rotor_moments(16)["binder"]) < 3 * pt["binder_P_err"]

    _run(tmp_path, ["phi", "polarisation"])
    (pt,) = analyze_run(tmp_path / "run", config=cfg)["points"]
    assert "binder_phi" not in pt and "binder_P" in pt
