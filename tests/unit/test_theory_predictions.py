"""The predictions table of docs/THEORY.md is regenerated from the committed data files and must
match the document; the verdict arithmetic is checked on hand-made rows."""
import os

import pytest

from spvmpi.theory import predictions

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")
DATA = os.path.join(ROOT, "docs", "theory_data")


def test_verdict_rule():
    assert predictions._verdict(1.0, 0.1, 1.2) == ("-2.0", "agrees")
    assert predictions._verdict(1.0, 0.1, 1.4)[1] == "disagrees"
    assert predictions._verdict(1.0, 0.1, None)[1] == "no prediction"
    assert predictions._verdict(1.0, 0.3, 1.5, 0.4) == ("-1.0", "agrees")


@pytest.mark.skipif(not os.path.isdir(DATA), reason="no committed theory data")
def test_table_in_theory_md_is_regenerated_from_committed_data():
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        text = predictions.table("docs/theory_data")
        with open("docs/THEORY.md") as fh:
            doc = fh.read()
    finally:
        os.chdir(cwd)
    assert text in doc
