"""Job specs: expansion, seeds, task ids, validation messages and exit status 2."""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from spvmpi import cli
from spvmpi.ensemble import estimate, jobspec
from spvmpi.ensemble.jobspec import JobSpecError

BASE = """
n_cells = [16, 36]
p0 = {start = 3.6, stop = 4.0, num = 3}
J = [0.0, 2.0]
replicas = 2
seed = 7
production_steps = 100
series_every = 10
"""


def spec_of(text: str, output: str = "out") -> jobspec.JobSpec:
    import tomllib

    return jobspec.parse(tomllib.loads(f'output = "{output}"\n' + text))


def test_expand_grid_order_params_and_cost():
    tasks = jobspec.expand(spec_of(BASE))
    assert len(tasks) == 2 * 3 * 2 * 2
    t = tasks[0]
    assert t.grid_index == (0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    assert t.task_id == "N16_p0=3.6_J=0_r0"
    assert tasks[1].task_id == "N16_p0=3.6_J=0_r1"
    assert tasks[-1].task_id == "N36_p0=4_J=2_r1"
    assert tasks[-1].params["p0"] == pytest.approx(4.0) and tasks[-1].params["J"] == 2.0
    assert tasks[-1].params["Dr"] == 0.5 and tasks[-1].params["v0"] == 1.0
    assert {t.cost for t in tasks} == {16 * 100, 36 * 100}
    assert len({t.task_id for t in tasks}) == len(tasks)


def test_ranges_and_scalars():
    s = spec_of(BASE.replace("J = [0.0, 2.0]", "J = {start = 0.0, stop = 1.0, step = 0.25}"))
    assert s.grid["J"] == (0.0, 0.25, 0.5, 0.75, 1.0)
    s = spec_of(BASE.replace("replicas = 2", "replicas = 1\nDr = [0.1, 0.5]"))
    ids = [t.task_id for t in jobspec.expand(s)]
    assert "N16_p0=3.6_J=0_Dr=0.1_r0" in ids  # a value away from its default gets its own tag
    assert "N16_p0=3.6_J=0_r0" in ids  # at the default (Dr = 0.5): the same id as without the axis


def test_grouped_tables_equal_flat():
    import tomllib

    grouped = tomllib.loads("""
[model]
p0 = {start = 3.6, stop = 4.0, num = 3}
J = [0.0, 2.0]
[system]
n_cells = [16, 36]
replicas = 2
[run]
seed = 7
production_steps = 100
series_every = 10
output = "out"
""")
    assert jobspec.parse(grouped) == spec_of(BASE)
    grouped["run"]["sead"] = 1
    with pytest.raises(JobSpecError, match="run.sead: unknown key; did you mean 'seed'"):
        jobspec.parse(grouped)


def test_seeds_depend_only_on_parameter_values():
    a = jobspec.expand(spec_of(BASE))
    b = list(reversed(jobspec.expand(spec_of(BASE))))
    sa = {t.task_id: t.seed_sequence.generate_state(4).tolist() for t in a}
    sb = {t.task_id: t.seed_sequence.generate_state(4).tolist() for t in b}
    assert sa == sb
    assert len({tuple(v) for v in sa.values()}) == len(a)  # all distinct
    t = a[5]
    ref = np.random.SeedSequence(entropy=7, spawn_key=jobspec.key_words(t.seed_key)).generate_state(4)
    assert np.array_equal(ref, t.seed_sequence.generate_state(4))
    s1, d1 = t.seeds()
    s2, d2 = t.seeds()
    assert s1 == s2 and np.array_equal(d1.generate_state(2), d2.generate_state(2))


def test_grown_grid_keeps_ids_seeds_and_hash():
    """More p0 and J values (before and between the old ones), more replicas, another N and a
    Dr axis holding the default: every old task keeps its id and streams, the hash its value."""
    old = jobspec.expand(spec_of(BASE))
    grown_spec = spec_of(BASE.replace("replicas = 2", "replicas = 3\nDr = [0.5, 0.25]")
                         .replace("J = [0.0, 2.0]", "J = [0.0, 1.0, 2.0]")
                         .replace("n_cells = [16, 36]", "n_cells = [16, 25, 36]")
                         .replace("p0 = {start = 3.6, stop = 4.0, num = 3}", "p0 = [3.5, 3.6, 3.8, 4.0]"))
    grown = {t.task_id: t for t in jobspec.expand(grown_spec)}
    assert len(grown) == 3 * 4 * 3 * 2 * 3
    for t in old:
        g = grown[t.task_id]
        assert g.key == t.key and g.seed_sequence.generate_state(4).tolist() == \
            t.seed_sequence.generate_state(4).tolist()
    assert jobspec.spec_hash(grown_spec) == jobspec.spec_hash(spec_of(BASE))
    for change in ("seed = 8", "seed = 7\ndt = 0.005", "seed = 7\nequilibration_steps = 3"):
        other = spec_of(BASE.replace("seed = 7", change))
        assert jobspec.spec_hash(other) != jobspec.spec_hash(spec_of(BASE))
        assert jobspec.settings_diff(jobspec.settings(other), jobspec.settings(spec_of(BASE)))


def test_new_job_field_with_default_keeps_the_hash():
    """How to add a job field: give it a default (the value every older job implicitly had);
    canonical() leaves fields at their default out, so existing run folders keep their hash."""
    import dataclasses

    Toy = dataclasses.make_dataclass("Toy", [("toy_knob", int, dataclasses.field(default=0))],
                                     bases=(jobspec.JobSpec,), frozen=True)
    spec = spec_of(BASE)
    same = Toy(**{f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)})
    assert jobspec.canonical(same) == jobspec.canonical(spec)
    assert jobspec.spec_hash(same) == jobspec.spec_hash(spec)
    changed = dataclasses.replace(same, toy_knob=3)
    assert jobspec.canonical(changed)["toy_knob"] == 3
    assert jobspec.spec_hash(changed) != jobspec.spec_hash(spec)


def test_task_ids_stable_across_runs_and_output():
    a = [t.task_id for t in jobspec.expand(spec_of(BASE, "x"))]
    b = [t.task_id for t in jobspec.expand(spec_of(BASE, "y"))]
    assert a == b
    assert jobspec.spec_hash(spec_of(BASE, "x")) == jobspec.spec_hash(spec_of(BASE, "y"))
    assert jobspec.spec_hash(spec_of(BASE)) != jobspec.spec_hash(spec_of(BASE.replace("seed = 7", "seed = 8")))


def test_observables_select_raw_data():
    s = spec_of(BASE + '\nobservables = ["phi"]\n')
    assert s.series == ("phi",) and s.frame_fields == ()
    assert jobspec.expand(s)[0].frame_steps == ()
    s = spec_of(BASE + '\nobservables = ["msd_theta", "q"]\n[frames]\nevery = 20\n')
    assert s.series == ("q",) and s.frame_fields == ("theta",)
    assert jobspec.expand(s)[0].frame_steps == (0, 20, 40, 60, 80, 100)


def test_log_frames_with_origins():
    fs = jobspec.frame_steps(jobspec.FrameSchedule(origin_every=50, max_lag=100, per_decade=2), 120)
    assert fs[:4] == (0, 1, 3, 10) and 100 in fs and 50 + 32 in fs and 101 in fs
    assert all(isinstance(x, int) for x in fs) and list(fs) == sorted(set(fs)) and max(fs) <= 120


def test_segment_default_targets_a_minute():
    assert jobspec.default_segment_steps(100) == int(60 * jobspec.DEFAULT_RATE / 100)


# ---------------------------------------------------------------- bad job files
GOOD = BASE + '\nobservables = ["phi", "q"]\n'
BAD = [
    ("unknown key", GOOD + "replica = 3\n", "replica: unknown key; did you mean 'replicas'?"),
    ("misspelt param", GOOD.replace("p0 =", "p_0 ="), "p_0: unknown key; did you mean 'p0'?"),
    ("wrong type", GOOD.replace("replicas = 2", 'replicas = "two"'), "replicas: must be an integer >= 1"),
    ("p0 <= 0", GOOD.replace("p0 = {start = 3.6, stop = 4.0, num = 3}", "p0 = [-1.0, 3.8]"), "p0: must be > 0"),
    ("J < 0", GOOD.replace("J = [0.0, 2.0]", "J = -0.5"), "J: must be >= 0"),
    ("Dr < 0", GOOD + "Dr = -1.0\n", "Dr: must be >= 0"),
    ("dt <= 0", GOOD + "dt = 0.0\n", "dt: must be a number > 0"),
    ("n_cells too small", GOOD.replace("n_cells = [16, 36]", "n_cells = [9]"), "n_cells: must be integers >= 16"),
    ("replicas 0", GOOD.replace("replicas = 2", "replicas = 0"), "replicas: must be an integer >= 1"),
    # 1e3 is the integer 1000 (test_integral_float_step_counts_are_integers_with_the_same_hash)
    ("non-integral steps", GOOD.replace("production_steps = 100", "production_steps = 100.5"),
     "production_steps: must be an integer >= 0"),
    ("negative steps", GOOD + "equilibration_steps = -5\n", "equilibration_steps: must be an integer >= 0"),
    ("empty grid", GOOD.replace("J = [0.0, 2.0]", "J = []"), "J: empty list: the grid would be empty"),
    ("unknown observable", GOOD.replace('["phi", "q"]', '["phi", "msdd"]'),
     "observables: unknown observable 'msdd'; did you mean 'msd'?"),
    ("unknown scheme", GOOD + 'scheme = "rk4"\n', "scheme: unknown scheme 'rk4'"),
    ("frames missing", GOOD.replace('["phi", "q"]', '["msd"]'), "frames: observables need frames"),
    ("bad range table", GOOD.replace("num = 3", "nmu = 3"), "p0.nmu: unknown key; did you mean 'num'?"),
    ("missing p0", GOOD.replace("p0 = {start = 3.6, stop = 4.0, num = 3}", ""), "p0: required"),
    ("not toml", "p0 = [3.8,\n", "job: not valid TOML"),
    ("negative seed", GOOD.replace("seed = 7", "seed = -7"), "seed: must be an integer >= 0"),
    ("unknown frames key", GOOD + "[frames]\nevry = 10\n", "frames.evry: unknown key; did you mean 'every'?"),
    ("dt too large for the stiffness", GOOD + "KA = [1.0, 100.0]\n",
     "dt: dt = 0.01 is too large for the stiffness: μ K_A A0 dt = 1 > 0.35"),
]


def _tree(p: Path) -> dict[str, str]:
    return {str(f.relative_to(p)): hashlib.sha256(f.read_bytes()).hexdigest()
            for f in sorted(p.rglob("*")) if f.is_file()}


@pytest.mark.parametrize("label,text,message", BAD, ids=[b[0] for b in BAD])
def test_bad_job_file_exit_2(tmp_path, capsys, label, text, message):
    out = tmp_path / "out"
    job = tmp_path / "job.toml"
    job.write_text(f'output = "{out}"\n' + text)
    before = _tree(tmp_path)
    rc = cli.main(["run", str(job), "--no-mpi", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("error: ") and message in err, err
    assert _tree(tmp_path) == before and not out.exists()  # nothing written


def test_output_folder_with_other_job_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "job.json").write_text('{"spec_hash": "0123abcd", "format": 3, "settings": {"seed": 1}}')
    job = tmp_path / "job.toml"
    job.write_text(GOOD + f'\noutput = "{out}"\n')
    before = _tree(tmp_path)
    assert cli.main(["run", str(job), "--no-mpi"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: output: ") and "holds a different job (differs in: " in err and "seed" in err
    assert _tree(tmp_path) == before
    (out / "job.json").write_text("[1, 2]")  # valid JSON, but not a job record
    assert cli.main(["run", str(job), "--no-mpi"]) == 2
    assert "not an spvmpi job record" in capsys.readouterr().err
    (out / "job.json").unlink()
    (out / "stray.txt").write_text("x")
    assert cli.main(["run", str(job), "--no-mpi"]) == 2
    assert "not an spvmpi run folder" in capsys.readouterr().err


def test_slurm_ntasks_mismatch(tmp_path, capsys, monkeypatch):
    job = tmp_path / "job.toml"
    job.write_text(GOOD + f'\noutput = "{tmp_path / "out"}"\n')
    monkeypatch.setenv("SLURM_NTASKS", "4")
    assert cli.main(["run", str(job), "--no-mpi"]) == 2
    assert "error: SLURM_NTASKS: Slurm started 4 tasks but the MPI world has 1" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_dry_run_prints_cost_and_writes_nothing(tmp_path, capsys):
    job = tmp_path / "job.toml"
    job.write_text(GOOD + f'\noutput = "{tmp_path / "out"}"\n')
    assert cli.main(["run", "--dry-run", str(job), "--rate", "1e3", "--ranks", "4"]) == 0
    out = capsys.readouterr().out
    assert "24 tasks" in out and "at 1e+03 cell-steps/s" in out and "cellGPU" in out
    cs = 12 * (16 + 36) * 100
    slow = estimate.relative_rate(100)  # N = 16 and 36 lie below the rate table: its N = 100 value
    assert 0.5 < slow < 1.5 and estimate.relative_rate(16) == estimate.relative_rate(36) == slow
    assert f"estimated CPU time: {cs / (1e3 * slow) + 24 * estimate.TASK_OVERHEAD_S:.3g} s" in out
    assert "on 4 rank(s)" in out and "memory: " in out and "disk: " in out
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("seconds,text", [(42.0, "42 s"), (600.0, "10 min"), (3 * 3600.0, "3 h"),
                                          (10 * 86400.0, "10 days")])
def test_durations_read_as_they_fit(seconds, text):
    from spvmpi.ensemble.progress import duration

    assert duration(seconds) == text


def test_shipped_jobs_are_valid():
    root = Path(__file__).resolve().parents[2] / "jobs"
    files = sorted(root.rglob("*.toml"))
    assert root / "demo.toml" in files and root / "test_tiny.toml" in files
    for f in files:
        if "refine" in jobspec.read_toml(f):  # refine jobs: tests/unit/test_refine.py
            continue
        assert jobspec.expand(jobspec.load(f)), f


def test_shards_are_disjoint_cover_the_job_and_balance_the_cost():
    from spvmpi.ensemble.schedule import shard_of

    tasks = jobspec.expand(spec_of(BASE))
    shares = [shard_of(tasks, (i, 3)) for i in range(3)]
    ids = [t.task_id for s in shares for t in s]
    assert sorted(ids) == sorted(t.task_id for t in tasks) and len(set(ids)) == len(ids)
    costs = [sum(t.cost for t in s) for s in shares]
    assert max(costs) - min(costs) <= max(t.cost for t in tasks)
    assert shard_of(tasks, (1, 3)) == shares[1]  # deterministic
    assert shard_of(tasks, None) == tasks


@pytest.mark.parametrize("bad", ["2/2", "-1/2", "1", "a/b", "0/0", "1/2/3"])
def test_bad_shard_exit_2(tmp_path, capsys, bad):
    job = tmp_path / "job.toml"
    job.write_text(GOOD + f'\noutput = "{tmp_path / "out"}"\n')
    assert cli.main(["run", str(job), "--no-mpi", f"--shard={bad}"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --shard: must be i/n with integers 0 <= i < n") and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_production_may_only_grow_and_frames_must_keep_the_old_ones():
    old = spec_of(BASE + '\nobservables = ["msd"]\n[frames]\nevery = 20\n')
    longer = spec_of(BASE.replace("production_steps = 100", "production_steps = 300")
                     + '\nobservables = ["msd"]\n[frames]\nevery = 20\n')
    assert jobspec.spec_hash(old) == jobspec.spec_hash(longer)
    assert jobspec.growth_problem(old, longer) is None and jobspec.growth_problem(old, old) is None
    assert jobspec.growth_problem(longer, old).field == "production_steps"
    finer = spec_of(BASE.replace("production_steps = 100", "production_steps = 300")
                    + '\nobservables = ["msd"]\n[frames]\nevery = 10\n')
    err = jobspec.growth_problem(old, finer)
    assert err.field == "frames" and "new [10, 30, 50, 70, 90]" in str(err)
    t = jobspec.expand(longer)[0].shortened(100)
    assert t.production_steps == 100 and t.frame_steps == jobspec.expand(old)[0].frame_steps


def test_a_folder_another_shard_is_just_creating_is_accepted(tmp_path):
    """Shards started at the same moment: one may see the other's lock (and empty subfolders)
    before its job.json exists; that folder is not 'foreign'. A stray file still is."""
    from spvmpi.ensemble import runfolder
    from spvmpi.ensemble.lock import shard_lock_name

    out = tmp_path / "out"
    spec = spec_of(GOOD, str(out))
    (out / "tasks").mkdir(parents=True)
    (out / shard_lock_name((0, 2))).write_text("{}")
    runfolder.check_output(spec, out)
    (out / "stray.txt").write_text("x")
    with pytest.raises(jobspec.JobSpecError, match="not an spvmpi run folder"):
        runfolder.check_output(spec, out)


def test_integral_float_step_counts_are_integers_with_the_same_hash():
    base = {"n_cells": [16], "p0": 3.8, "J": 0.0, "seed": 1, "output": "/tmp/x"}
    a = jobspec.parse({**base, "production_steps": 1e5})
    b = jobspec.parse({**base, "production_steps": 100000})
    assert a.production_steps == 100000 and isinstance(a.production_steps, int)
    assert jobspec.spec_hash(a) == jobspec.spec_hash(b)
    with pytest.raises(jobspec.JobSpecError, match="production_steps: must be an integer"):
        jobspec.parse({**base, "production_steps": 100.5})
