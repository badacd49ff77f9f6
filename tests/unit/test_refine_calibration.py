"""The committed calibration of the adaptive lines (docs/refine/calibration.*) is what its
command gives: the Markdown from the JSON, and the first runs of every case re-run here at CI
size must reproduce the committed runs exactly (the real planner and locator, with their
synthetic data). If this fails after a change to the refine rules or the locators, regenerate
with `python -m spvmpi.studies.refine_calibration --out docs/refine --runs 1000 --workers 2` and commit."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from spvmpi.studies import refine_calibration as rc

DOCS = Path(__file__).resolve().parents[2] / "docs" / "refine"


@pytest.fixture(scope="module")
def committed():
    return json.loads((DOCS / "calibration.json").read_text())


def test_committed_report_renders_from_its_json(committed):
    assert rc.render(committed) == (DOCS / "calibration.md").read_text()


def test_the_first_runs_of_every_case_reproduce_the_committed_ones(committed):
    assert committed["runs_per_case"] * len(rc.CASES) >= 1000
    for case in committed["cases"]:
        for i in range(2):
            got = rc.one_run(case["kind"], case["grid"], case["rules"], i, committed["seed"])
            assert json.loads(json.dumps(got)) == case["runs"][i], (case["kind"], case["grid"], case["rules"], i)


def test_known_answers_of_the_generators():
    assert rc.crossing_truth(3.77, 3.77) == pytest.approx(1e-3)
    J = np.linspace(0, 1.5, 150001)
    assert J[np.argmax(rc.peak_truth(J, 0.55))] == pytest.approx(0.55, abs=1e-5)
    # skewed like the N = 900 profile: the left half-width several times the right one
    y = rc.peak_truth(J, 0.55)
    half = J[y >= 0.5 * y.max()]
    assert (0.55 - half[0]) > 2.5 * (half[-1] - 0.55)


def test_summary_of_known_records():
    runs = [{"truth": 0.0, "value": d, "err": 1.0, "status": "target", "tasks": 10} for d in (0.5, -0.5, 1.5, -2.0)]
    s = rc.summarise(runs)
    assert s["coverage"] == 0.5 and s["bias"] == pytest.approx(-0.125) and s["mean_err"] == 1.0
    assert s["rms_pull"] == pytest.approx(math.sqrt((0.25 + 0.25 + 2.25 + 4) / 4))
