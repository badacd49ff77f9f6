"""The committed point-error report (docs/point_errors) is what its command gives: part 1 (χ²
of the replica scatter in the committed reduced data) exactly, part 2 (segment protocol) at a
smaller size. If this fails after a change to the analysis, regenerate with the command on the
report's first lines and commit the result."""
import json
from pathlib import Path

import numpy as np
import pytest

from spvmpi.studies import point_errors as pe

REPO = Path(__file__).resolve().parents[2]
DOCS = REPO / "docs" / "point_errors"


def test_committed_report_renders_from_its_json():
    data = json.loads((DOCS / "point_errors.json").read_text())
    assert pe.render(data) == (DOCS / "point_errors.md").read_text()


def test_replica_chi2_is_what_the_committed_reduced_data_give():
    data = json.loads((DOCS / "point_errors.json").read_text())
    assert json.loads(json.dumps(pe.replica_chi2(root=REPO))) == data["replica_chi2"]


def test_replica_chi2_of_exact_errors_is_one(tmp_path):
    # synthetic reduced data whose within-replica errors are exact: χ²/dof = 1 within its band
    rng = np.random.default_rng(0)
    pts = []
    for _ in range(400):
        v = 1.0 + 0.1 * rng.standard_normal(2)
        pts.append({"replicas": {"phi": list(v)}, "phi_err": 0.1 / np.sqrt(2), "phi_method": "within-replica (2 replicas)"})
    (tmp_path / "r.json").write_text(json.dumps({"points": pts}))
    (row,) = pe.replica_chi2(["r.json"], root=tmp_path)
    assert row["dof"] == 400 and abs(row["chi2_dof"] - 1) < 3 * row["band"]


@pytest.mark.slow
def test_segment_protocol_runs_at_a_small_size(tmp_path):
    s = pe.segment_pulls(runs=2, steps=8000, segments=4, workdir=tmp_path)
    assert s["segment_steps"] == 2000 - 250
    for k in pe.OBS:
        o = s["observables"][k]
        assert o["pulls"] == 8 and np.isfinite(o["rms_pull"]) and 0 < o["rms_pull"] < 5
