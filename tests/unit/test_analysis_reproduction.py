"""The committed reproduction reports cannot go stale: re-rendered from the committed reduced
data (docs/reproduction/reduced/*.json) they must equal the committed files byte for byte.
If this fails after a change to the analysis or the theory, re-render with
``python -m spvmpi.analysis.reproduction --render docs/reproduction`` and commit the result."""
import json
import shutil
from pathlib import Path

import pytest

from spvmpi.analysis import reproduction

DOCS = Path(__file__).resolve().parents[2] / "docs" / "reproduction"


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    if not (DOCS / "reduced" / "phase.json").exists():
        pytest.fail("docs/reproduction/reduced/phase.json is missing: the reports have no data")
    out = tmp_path_factory.mktemp("repro")
    shutil.copytree(DOCS / "reduced", out / "reduced")
    (out / "figures").mkdir()
    for png in (DOCS / "figures").glob("*.png"):  # only the names enter the report
        (out / "figures" / png.name).write_bytes(b"")
    reproduction.render(out)
    return out


@pytest.mark.parametrize("name", ["REPORT.md", "claims.json", "theory/theory_report.md"])
def test_committed_report_is_what_its_data_gives(rendered, name):
    assert (rendered / name).read_text() == (DOCS / name).read_text(), (
        f"docs/reproduction/{name} differs from its re-rendering; run "
        "python -m spvmpi.analysis.reproduction --render docs/reproduction")


def test_one_k_in_every_document(rendered):
    claims = json.loads((DOCS / "claims.json").read_text())["claims"]
    k_claim = [c for c in claims if c["claim"].startswith("cage stiffness k")]
    assert len(k_claim) == 1
    k_text = k_claim[0]["measured"]  # "0.xyz ± e"
    theory = (DOCS / "theory" / "theory_report.md").read_text()
    k_value = k_text.split(" ± ")[0]
    assert f"| **k** (weighted mean of the above, scaled errors) | {float(k_value):.3g}" in theory
    assert k_text in (DOCS / "REPORT.md").read_text()
