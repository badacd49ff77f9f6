"""The adaptive lines are calibrated end to end (issue 23), at CI size: whole synthetic
refinements through the real planner and locator (spvmpi.studies.refine_calibration) on the
fine starting grids, where rules 2 over-covered and had heavy-tailed peak pulls.

Criteria, each a test that can fail:
* coverage of ±err inside the binomial 99 % band around 68.3 % for the number of runs;
* |bias| < mean err / 3 (the bias measured to its own standard error: the bound must hold at
  bias + 2 se);
* tails: rms pull ≤ 1.5. Errors estimated from few replicas give Student-t pulls, whose rms is
  √(ν/(ν − 2)) ≤ 1.29 for ν ≥ 5 degrees of freedom (the fixing points carry ≥ 8 replicas after
  the confirmation round), so a larger rms means tails heavier than the errors' own
  uncertainty: the false maxima of rules 2 (rms pull 2.95-3.77 in the committed table).
The full calibration (1000 runs per row) is docs/refine/calibration.md."""
import math

import numpy as np
import pytest
from scipy import stats

from spvmpi.studies import refine_calibration as rc

pytestmark = pytest.mark.slow
N_RUNS = 150
SEED = 2301  # not the seed of the committed calibration: these runs are new data


def calibration_problems(runs) -> list[str]:
    """What is off in a set of runs (empty: calibrated by the three criteria of the module)."""
    d = np.array([r["value"] - r["truth"] for r in runs])
    e = np.array([r["err"] for r in runs])
    ok = np.isfinite(d) & np.isfinite(e) & (e > 0)
    d, e = d[ok], e[ok]
    n = d.size
    out = []
    if n < 0.95 * len(runs):
        out.append(f"only {n} of {len(runs)} located")
    covered = int(np.sum(np.abs(d) <= e))
    lo, hi = stats.binom.ppf([0.005, 0.995], n, 0.683)
    if not lo <= covered <= hi:
        out.append(f"coverage {covered}/{n} outside the 99 % band [{lo:.0f}, {hi:.0f}]")
    bias, se = d.mean(), d.std(ddof=1) / math.sqrt(n)
    if abs(bias) - 2 * se >= e.mean() / 3:
        out.append(f"bias {bias:+.5f} ± {se:.5f} against mean err/3 = {e.mean() / 3:.5f}")
    rms = float(np.sqrt(np.mean((d / e) ** 2)))
    if rms > 1.5:
        out.append(f"rms pull {rms:.2f} > 1.5 (heavy tails)")
    return out


def _runs(kind, grid, rules):
    return [rc.one_run(kind, grid, rules, i, SEED) for i in range(N_RUNS)]


@pytest.mark.parametrize("kind", ["p_c", "J_flock"])
def test_the_newest_rules_are_calibrated_on_the_fine_grids(kind):
    problems = calibration_problems(_runs(kind, "fine", rc.refine.RULES[-1]))
    assert not problems, problems


def test_the_criteria_reject_rules_2_on_the_skewed_peak():
    # rules 2 zoom into false maxima on the flat side of the skewed peak: heavy-tailed pulls
    problems = calibration_problems(_runs("J_flock", "fine", 2))
    assert any("pull" in p for p in problems), problems


def test_the_criteria_accept_exact_gaussian_errors_and_reject_halved_ones():
    rng = np.random.default_rng(5)
    runs = [{"truth": 0.0, "value": float(z), "err": 1.0} for z in rng.standard_normal(N_RUNS)]
    assert calibration_problems(runs) == []
    assert any("coverage" in p for p in calibration_problems([r | {"err": 0.5} for r in runs]))
    assert any("pull" in p for p in calibration_problems([r | {"value": 10 * r["value"]} if i % 10 == 0 else r
                                                          for i, r in enumerate(runs)]))
    assert any("bias" in p for p in calibration_problems([r | {"value": r["value"] + 1.0} for r in runs]))
