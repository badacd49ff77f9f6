"""Reports worded from the run (issue 26): a refine report of one small run is not headed "at
the paper's scale", says nothing about other runs, names the command that made it, prints no
empty table, and its theory part is fed with the lines the run located. The committed
paper-scale report re-renders unchanged (tests/unit/test_analysis_paper_scale.py)."""
import shutil
from pathlib import Path

from spvmpi.analysis import paper_scale

REDUCED = Path(__file__).resolve().parents[2] / "docs" / "reproduction" / "paper" / "reduced"


def _render(tmp_path, *runs, provenance=None):
    (tmp_path / "reduced").mkdir()
    for r in runs:
        shutil.copy(REDUCED / f"{r}.json", tmp_path / "reduced")
    paper_scale.render(tmp_path, provenance)
    return (tmp_path / "REPORT.md").read_text(), (tmp_path / "theory" / "theory_report.md").read_text()


def _empty_tables(md: str) -> list[str]:
    lines = md.splitlines()
    return [lines[i - 1] for i, ln in enumerate(lines)
            if ln.startswith("|---") and (i + 1 >= len(lines) or not lines[i + 1].startswith("|"))]


def test_a_small_refine_run_is_worded_from_what_it_holds(tmp_path):
    made = "Made by `spvmpi run --report jobs/x.toml` from the run folder `runs/x`."
    md, theory = _render(tmp_path, "dt_N100_dt0p01", provenance=made)
    assert md.startswith("# Adaptive phase lines of dt_N100_dt0p01 (N = 100, below the paper's N = 400)")
    assert "paper's scale" not in md and "several runs shared" not in md
    assert made in md and "paper_scale render docs/reproduction/paper" not in md
    assert "N = 400 lines" not in md and "## Theory against the N = 100 lines of dt_N100_dt0p01" in md
    assert "Against the paper's 22 × 32 grid" not in md
    assert not _empty_tables(md), _empty_tables(md)
    # the three located p_c lines reach the theory
    assert "No transition points were supplied" not in theory
    assert "| k from p_c(J) |" in theory


def test_a_run_without_crossings_leaves_its_empty_sections_out(tmp_path):
    md, _ = _render(tmp_path, "onset_solid_N100")
    assert not _empty_tables(md), _empty_tables(md)
    assert "## Theory against" not in md  # no p_c line: nothing for the theory


def test_the_committed_report_keeps_its_heading(tmp_path):
    md, _ = _render(tmp_path, *(p.stem for p in REDUCED.glob("*.json")))
    assert md.startswith("# Giavazzi et al. 2018 at the paper's scale")
    assert "several runs shared the 2-core machine" in md and "## Theory against the N = 400 lines" in md
