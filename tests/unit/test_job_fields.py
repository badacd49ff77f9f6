"""The job-field declaration (spvmpi.ensemble.fields.FIELDS) is what the parser, its messages,
the identity rules and docs/RUNNER.md's key table follow."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from spvmpi.ensemble import fields, identity, jobspec
from spvmpi.ensemble.fields import FIELD, FIELDS, REQUIRED, JobSpecError

ROOT = Path(__file__).resolve().parents[2]

#: a valid job giving every required key; other keys at their defaults
MINIMAL = {"n_cells": [16], "p0": 3.8, "J": 1.0, "seed": 7, "production_steps": 100, "output": "out"}
#: a job using every optional key the tests below vary (frame observables need frames)
FULL = {**MINIMAL, "observables": ["phi", "msd"], "frames": {"every": 10}}


def _parse(raw):
    return jobspec.parse(raw)


def test_runner_md_key_table_is_the_declaration():
    doc = (ROOT / "docs" / "RUNNER.md").read_text()
    assert fields.with_key_table(doc) == doc, \
        "docs/RUNNER.md's key table is stale: python -m spvmpi.ensemble.fields docs/RUNNER.md"
    for f in FIELDS:
        if f.key:
            assert f"| `{f.qualified}` |" in doc


def test_jobspec_attributes_are_the_declared_ones():
    declared = {f.attr for f in FIELDS}
    assert {f.name for f in dataclasses.fields(jobspec.JobSpec)} == declared
    for f in FIELDS:
        assert len({g.role for g in FIELDS if g.attr == f.attr}) == 1, f.attr
    assert {f.name: f.default for f in dataclasses.fields(jobspec.FrameSchedule)} == \
        {f.key: f.default for f in FIELDS if f.table == "frames"}


def test_absent_keys_take_their_declared_default():
    spec = _parse(MINIMAL)
    for f in FIELDS:
        if not f.key or f.default is REQUIRED or f.default_doc is not None:
            continue
        if f.attr == "grid":
            assert spec.grid[f.key] == (f.default,)
        elif f.attr == "frames":
            if f.table:
                assert getattr(spec.frames, f.key) == f.default
        else:
            assert getattr(spec, f.attr) == f.default, f.key


@pytest.mark.parametrize("key", [f.key for f in FIELDS if f.key and f.required])
def test_required_keys_are_named_when_missing(key):
    raw = {k: v for k, v in MINIMAL.items() if k != key}
    with pytest.raises(JobSpecError) as err:
        _parse(raw)
    assert err.value.field == key and err.value.message.startswith("required")


@pytest.mark.parametrize("name", [f.qualified for f in FIELDS if f.kind == "int"])
def test_integer_bounds_come_from_the_declaration(name):
    f = FIELD[name]

    def job(value):
        raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in FULL.items()}
        if f.table:
            raw[f.table][f.key] = value
        else:
            raw[f.key] = value
        return raw

    with pytest.raises(JobSpecError, match=f"^{name}: must be an integer >= {f.lo}, got {f.lo - 1}$"):
        _parse(job(f.lo - 1))
    with pytest.raises(JobSpecError, match=f"^{name}: must be an integer >= {f.lo}, got 1.5"):
        _parse(job(1.5))
    if f.hi is not None:
        with pytest.raises(JobSpecError) as err:
            _parse(job(f.hi + 1))
        assert str(err.value) == f"{name}: must be an integer in {f.allowed}, got {f.hi + 1}"


@pytest.mark.parametrize("key", [f.key for f in FIELDS if f.section and f.key in FULL])
def test_grouping_table_is_the_declared_one(key):
    section = FIELD[key].section
    grouped = {k: v for k, v in FULL.items() if k != key}
    grouped[section] = {key: FULL[key]}
    assert _parse(grouped) == _parse(FULL)
    other = next(s for s in fields.SECTIONS if s != section)
    wrong = {k: v for k, v in FULL.items() if k != key}
    wrong[other] = {key: FULL[key]}
    with pytest.raises(JobSpecError, match=f"^{other}.{key}: unknown key"):
        _parse(wrong)


#: a changed value for keys of each role (another valid value than FULL's)
CHANGES = {"dt": 0.005, "seed": 8, "scheme": "heun", "equilibration_steps": 5, "series_every": 5,
           "observables": ["phi", "msd", "q"], "name": "other", "output": "elsewhere",
           "segment_steps": 50, "replicas": 3, "n_cells": [16, 25], "p0": [3.8, 3.9], "J": [1.0, 2.0],
           "Dr": 0.25, "production_steps": 200, "frames": {"every": 10, "max_lag": 8}}


@pytest.mark.parametrize("key", sorted(CHANGES))
def test_identity_role_decides_the_hash(key):
    base = _parse(FULL)
    changed = _parse({**FULL, key: CHANGES[key]})
    role = FIELD[key].role
    same_hash = identity.spec_hash(changed) == identity.spec_hash(base)
    assert same_hash == (role != fields.HASH), (key, role)
    in_canonical = identity.canonical(changed) != identity.canonical(base)
    assert in_canonical == (role != fields.NONE), (key, role)
    in_settings = identity.settings(changed) != identity.settings(base)
    assert in_settings == (role in (fields.HASH, fields.EXTEND)), (key, role)


def test_every_role_is_exercised():
    assert {FIELD[k].role for k in CHANGES} == {fields.HASH, fields.EXTEND, fields.GRID, fields.NONE}


def test_identity_attribute_sets_are_the_roles():
    assert set(identity.NOT_RESULTS) == {"output", "segment_steps", "name", "init"}
    assert set(identity.GRID_FIELDS) == {"grid", "n_cells", "replicas", "points"}
    assert set(identity.EXTENDABLE) == {"production_steps", "frames"}
