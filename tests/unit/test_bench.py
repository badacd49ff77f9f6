"""The benchmark's bookkeeping (the timings themselves are machine facts, not tests)."""
import pytest

from spvmpi.studies import bench


def test_flatness_cancels_drift_between_rounds():
    """A machine that drifts by 2x between rounds but treats all sizes alike has flatness 1;
    a size that truly costs 1.5x more shows as 1.5 both ways."""
    runs = [{"phase": "solid", "rates": [1.0, 2.0, 4.0]},
            {"phase": "solid", "rates": [1.0, 2.0, 4.0]},
            {"phase": "liquid", "rates": [3.0, 3.0, 3.0]}]
    assert bench.flatness(runs, "solid") == pytest.approx((1.0, 1.0))
    assert bench.flatness(runs, "liquid") is None
    runs = [{"phase": "solid", "rates": [1.5, 3.0, 6.0]}, {"phase": "solid", "rates": [1.0, 2.0, 4.0]}]
    assert bench.flatness(runs, "solid") == pytest.approx((1.5, 1.5))


def test_flatness_discards_a_block_slowed_by_host_load():
    """Five rounds of two equally costly sizes. A burst of host load that halves one block
    in one round leaves both figures at 1; bursts in three of the five rounds (twice on one
    size, once on the other) push the within-round median to 2, while the robust figure
    stays 1."""
    fast = [{"phase": "solid", "rates": [1.0] * 5}, {"phase": "solid", "rates": [1.0, 1.0, 0.5, 1.0, 1.0]}]
    assert bench.flatness(fast, "solid") == pytest.approx((1.0, 1.0))
    noisy = [{"phase": "solid", "rates": [0.5, 1.0, 1.0, 1.0, 0.5]},
             {"phase": "solid", "rates": [1.0, 1.0, 0.5, 1.0, 1.0]}]
    robust, within = bench.flatness(noisy, "solid")
    assert within == pytest.approx(2.0)
    assert robust == pytest.approx(1.0)


def test_throughput_counts_the_topology_work():
    runs = bench.throughput([16], (("liquid", 3.8),), block_cell_steps=1600, repeats=2)
    (r,) = runs
    assert r["steps"] == 100 and len(r["rates"]) == 2 and r["rate"] > 0
    assert set(r["per_step"]) == {"flips", "substeps", "rebuilds", "split_steps"}


def test_steal_fraction_from_proc_stat_readings():
    assert bench._steal_fraction((1000, 10), (2000, 60)) == pytest.approx(0.05)
    assert bench._steal_fraction(None, (1, 1)) is None
    assert bench._steal_fraction((5, 0), (5, 0)) is None


@pytest.mark.parametrize("argv,message", [
    (["--repeats", "0"], "argument --repeats: 0 is out of range: must be >= 1"),
    (["--repeats", "x"], "argument --repeats: 'x' is not an integer"),
    (["--sizes", "100", "4"], "argument --sizes: 4 is out of range: must be >= 16"),
    (["--cell-steps", "-5"], "argument --cell-steps: -5 is out of range: must be >= 1"),
])
def test_bad_bench_arguments_exit_2_naming_the_option(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        bench.main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("argv,message", [
    (["--rate", "0"], "argument --rate: 0 is out of range: must be > 0"),
    (["--rate", "nan"], "argument --rate: nan is out of range: must be > 0"),
    (["--threads", "0"], "argument --threads: 0 is out of range: must be >= 1"),
])
def test_bad_run_arguments_exit_2_naming_the_option(argv, message, capsys, tmp_path):
    from spvmpi import cli

    with pytest.raises(SystemExit) as exc:
        cli.main(["run", str(tmp_path / "job.toml"), "--dry-run", *argv])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir()), "nothing may be written"


def test_bench_is_a_library_module():
    """bench validates its options without the command line, and compares with the one
    definition of the reference code's rate."""
    import subprocess
    import sys

    code = ("import sys, spvmpi.studies.bench as b, spvmpi.ensemble.jobspec as j; "
            "assert 'spvmpi.cli' not in sys.modules, 'bench imports the CLI'; "
            "assert b.REFERENCE_CELLGPU_RATE is j.CELLGPU_RATE")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_bench_rejects_too_few_cells(capsys):
    with pytest.raises(SystemExit) as exc:
        bench.main(["--sizes", "4"])
    assert exc.value.code == 2
    assert "--sizes" in capsys.readouterr().err
