"""Seed rule 4 (run-folder format 4): every setting that changes the dynamics enters the seeds,
while folders of format 3 keep rule 3 and stay readable and growable (docs/RUNNER.md,
"Seeds"). Rule 3's values are pinned in tests/unit/test_identity_golden.py."""
from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from spvmpi.ensemble import fields, identity, jobspec, runfolder
from spvmpi.refine import run as refine_run
from spvmpi.ensemble.fields import JobSpecError

ROOT = Path(__file__).resolve().parents[2]

#: job -> (spec hash, tasks, (task id, initial-position seed, first word of the dynamics
#: stream) of the first, middle and last task) under seed rule 4, recorded when it was introduced
GOLDEN_4 = {
    "jobs/demo.toml": ("6ed210fb10356ad0e0c68b7ac756b63b6978a654cf872c9762bba910b8fabf6d", 32, (
        ("N100_p0=3.2_J=0_r0", 9714504478279560965, 4208466677),
        ("N100_p0=3.8_J=0_r0", 11267307188844526218, 2874889430),
        ("N100_p0=4.1_J=4_r1", 7106290946717257391, 3921812662))),
    "jobs/paper/dt_N100_dt0p005.toml": ("c04012fb80943f5183b430097342dc70eefc5006e97b3afcaeaf63969be431c7", 54, (
        ("N100_p0=2.9_J=0_r0", 1041705593429216836, 3570197783),
        ("N100_p0=3.5_J=0_r0", 7481123459467074563, 452511032),
        ("N100_p0=4.1_J=4_r0", 8405330635161715902, 1677818719))),
    "jobs/paper/dt_N100_dt0p01.toml": ("9c1a1f417af32e7aaf993136fe97b5b634823702566d828409addd0dec50b86e", 54, (
        ("N100_p0=2.9_J=0_r0", 5162562670140756949, 3866208847),
        ("N100_p0=3.5_J=0_r0", 17453218293525095680, 3914806941),
        ("N100_p0=4.1_J=4_r0", 14164992608461717607, 1030326806))),
    "jobs/test_tiny.toml": ("04d8be27b5b215c03048ac3ef9cade150b69d91a4ee1a30bd9e7ef38c0136750", 16, (
        ("N16_p0=3.7_J=0_r0", 5627292620026054484, 1521340308),
        ("N25_p0=3.7_J=0_r0", 14660115875036450774, 2676018303),
        ("N25_p0=3.9_J=1_r1", 16549264311518051842, 1084841053))),
}


def _spec(rel: str) -> jobspec.JobSpec:
    path = str(ROOT / rel)
    return refine_run.load(path)[0] if refine_run.is_refine_job(path) else jobspec.load(path)


@pytest.mark.parametrize("rel", sorted(GOLDEN_4))
def test_rule_4_golden(rel):
    digest, n_tasks, sample = GOLDEN_4[rel]
    spec = _spec(rel)
    assert spec.seed_rule == identity.FOLDER_FORMAT == 4
    assert jobspec.spec_hash(spec) == digest
    tasks = jobspec.expand(spec)
    assert len(tasks) == n_tasks
    for task, want in zip((tasks[0], tasks[len(tasks) // 2], tasks[-1]), sample):
        init, dyn = task.seeds()
        assert (task.task_id, init, int(dyn.generate_state(1)[0])) == want


def test_rule_4_formula_by_hand():
    """The derivation spelled out: sha256 of the task values plus the dynamics settings
    (sorted JSON), four little-endian words as the SeedSequence spawn key."""
    t = jobspec.expand(_spec("jobs/test_tiny.toml"))[3]
    key = {**t.key, "dynamics": {"dt": t.dt, "scheme": t.scheme, "equilibration_steps":
                                 t.equilibration_steps, "init_sha256": None, "init_frame": -1}}
    d = hashlib.sha256(json.dumps(key, sort_keys=True, separators=(",", ":")).encode()).digest()
    words = tuple(int.from_bytes(d[4 * i:4 * i + 4], "little") for i in range(4))
    ref = np.random.SeedSequence(entropy=t.seed_entropy, spawn_key=words)
    assert np.array_equal(ref.generate_state(4), t.seed_sequence.generate_state(4))


def test_dt_checks_become_independent():
    """The two dt jobs of the paper-scale check: same task ids; under rule 3 the same streams
    (the defect), under rule 4 different ones."""
    a, b = (_spec(f"jobs/paper/dt_N100_dt0p0{x}.toml") for x in ("05", "1"))
    for rule, same in ((3, True), (4, False)):
        ta = jobspec.expand(dataclasses.replace(a, seed_rule=rule))
        tb = {t.task_id: t for t in jobspec.expand(dataclasses.replace(b, seed_rule=rule))}
        for t in ta:
            s = tb[t.task_id]
            assert (t.seeds()[0] == s.seeds()[0]) is same
            assert (t.seed_sequence.generate_state(2).tolist()
                    == s.seed_sequence.generate_state(2).tolist()) is same


@pytest.mark.parametrize("change", ["dt = 0.005", "scheme = \"heun\"", "equilibration_steps = 7"])
def test_every_dynamics_setting_changes_the_seeds(tmp_path, change):
    base = (ROOT / "jobs/test_tiny.toml").read_text()
    p = tmp_path / "job.toml"
    p.write_text(base + "\n")
    t0 = jobspec.expand(jobspec.load(p))
    lines = [ln for ln in base.splitlines() if not ln.startswith(change.split(" =")[0] + " ")]
    p.write_text("\n".join(lines[:1] + [change] + lines[1:]) + "\n")
    t1 = {t.task_id: t for t in jobspec.expand(jobspec.load(p))}
    assert all(t.seeds()[0] != t1[t.task_id].seeds()[0] for t in t0)


def test_recording_settings_keep_the_streams():
    """What is recorded draws no random number: the streams stay (the spec hash changes)."""
    spec = _spec("jobs/test_tiny.toml")
    other = dataclasses.replace(spec, series_every=spec.series_every + 1, observables=("phi",))
    a, b = jobspec.expand(spec), jobspec.expand(other)
    assert [t.seed_key for t in a] == [t.seed_key for t in b]
    assert jobspec.spec_hash(spec) != jobspec.spec_hash(other)


def test_every_result_setting_is_classified():
    """A new setting of role ``hash`` must be declared as dynamics or as recording only."""
    hashed = {f.attr for f in fields.FIELDS if f.role == fields.HASH}
    assert hashed == set(identity.DYNAMICS_SETTINGS) | set(identity.RECORDING_SETTINGS)
    assert not set(identity.DYNAMICS_SETTINGS) & set(identity.RECORDING_SETTINGS)


def test_unknown_rule_is_refused():
    with pytest.raises(ValueError, match="seed_rule must be one of"):
        identity.seed_key({"n_cells": 16}, 5, {})


def test_format_3_folder_keeps_its_rule_and_grows(tmp_path):
    """A folder written before rule 4 (job.json format 3) keeps rule 3: the job adopts it, is
    accepted, and a grown grid keeps every old task's id and streams; a new folder gets 4."""
    spec = _spec("jobs/test_tiny.toml")
    old = dataclasses.replace(spec, seed_rule=3)
    run = tmp_path / "old"
    runfolder.prepare(old, run)
    assert json.loads((run / "job.json").read_text())["format"] == 3
    adopted = runfolder.for_folder(spec, run)
    assert adopted.seed_rule == 3 and jobspec.spec_hash(adopted) == jobspec.spec_hash(old)
    runfolder.check_output(adopted, run)
    with pytest.raises(JobSpecError, match="format 3"):
        runfolder.check_output(spec, run)  # rule 4 into a format-3 folder: refused, not mixed
    grown = dataclasses.replace(spec, replicas=spec.replicas + 1)
    grown = runfolder.for_folder(grown, run)
    runfolder.check_output(grown, run)
    g = {t.task_id: t for t in jobspec.expand(grown)}
    for t in jobspec.expand(old):
        assert g[t.task_id].seeds()[0] == t.seeds()[0]
    assert runfolder.folder_job(run).seed_rule == 3
    new = tmp_path / "new"
    assert runfolder.for_folder(spec, new).seed_rule == 4
    runfolder.prepare(spec, new)
    assert json.loads((new / "job.json").read_text())["format"] == 4
    assert runfolder.folder_job(new).seed_rule == 4
