"""Known answer through the finite-size-scaling pipeline: the noisy mean-field Kuramoto model
(studies.kuramoto), K_c = 2D exactly. Task files -> `spvmpi analyze` -> analysis.fss, as for
the SPV runs. The committed study (docs/fss) is checked and re-rendered; a CI-sized study is
run here and must recover K_c = 2D within its stated error, with an error small enough that a
D wrong by 30 % either way would fail."""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from spvmpi.studies import kuramoto as ku

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "fss"


def test_time_stepping_has_the_exact_linear_growth():
    """Without noise, one step multiplies a small first Fourier mode z by (1 + g/2) =
    e^{K dt/2} (the noise then multiplies its mean by e^{−D dt}, exactly for Gaussian steps),
    so the discrete incoherent state loses stability at K = 2D for any dt."""
    n, eps, K, dt = 200_000, 1e-4, 1.0, 0.1
    phi = 2 * np.pi * np.arange(n) / n
    theta = phi + 2 * eps * np.sin(phi)  # z ≈ eps (first harmonic), higher harmonics O(eps²)
    z0 = np.exp(1j * theta).mean()
    th = theta.copy()
    ku._run(th, 2.0 * math.expm1(0.5 * K * dt), 0.0, 1, 0, 1, np.random.default_rng(0))
    z1 = np.exp(1j * th).mean()
    assert abs(z1 / z0 - math.exp(0.5 * K * dt)) < 1e-6
    # and the noise factor: mean of e^{i√(2D dt) ξ} is e^{−D dt}
    D = 0.5
    g = np.random.default_rng(1).standard_normal(2_000_000)
    assert abs(np.exp(1j * math.sqrt(2 * D * dt) * g).mean() - math.exp(-D * dt)) < 2e-3


def test_committed_study_is_the_full_configuration_and_rerenders():
    res = json.loads((DOC / "kuramoto.json").read_text())
    assert res["config"] == json.loads(json.dumps(dataclasses.asdict(ku.FULL)))
    assert (DOC / "KURAMOTO.md").read_text() == ku.render(res)


def test_committed_study_recovers_K_c():
    v = ku.verdicts(json.loads((DOC / "kuramoto.json").read_text()))
    assert v["within_2sigma"] and v["pairs_consistent"], v


def test_committed_study_recovers_the_mean_field_nu():
    """1/ν̄ = 1/2 per N within its stated error (stat ⊕ sys); the three-parameter collapse of R
    gave 0.579 ± 0.016 ± 0.022, z = +2.9 (analysis.fss module docstring)."""
    v = ku.verdicts(json.loads((DOC / "kuramoto.json").read_text()))
    assert abs(v["inv_nu_z"]) <= 2, v


@pytest.mark.slow
def test_committed_analysis_is_regenerated_from_the_kept_points():
    """`--reanalyse` on the committed points reproduces the committed finite-size analysis."""
    res = json.loads((DOC / "kuramoto.json").read_text())
    assert json.loads(json.dumps(ku.reanalyse(res))) == res


@pytest.mark.slow
def test_ci_study_recovers_K_c(tmp_path):
    """The CI-sized study (4 sizes, 9 K values, 5 replicas) through the same code."""
    res = ku.study(ku.CI, tmp_path / "run")
    on = res["fss"]["onset"]
    v = ku.verdicts(res)
    assert v["within_2sigma"] and v["pairs_consistent"], (on["x_c"], on["err"], v)
    assert on["err"] < 0.08
    for wrong_D in (0.7 * ku.CI.D, 1.3 * ku.CI.D):  # K_c = 2D of a wrong D is excluded
        assert abs(on["x_c"] - 2 * wrong_D) > 3 * on["err"]
    # the analysis read the task files: U_R at the smallest K is near the disordered 1/3
    low = [p for p in res["points"] if p["J"] == ku.CI.K[0]]
    assert all(0.3 < p["binder_P"] < 0.5 for p in low)
