"""The README is true: a fresh copy follows it top to bottom, every command and snippet in it
runs (on a shortened demo), its two set-up commands are the CI's, and every picture in it is
drawn by a command.

Executing the README: its ```bash and ```python blocks are run in order in a scratch folder
holding a copy of ``jobs/`` and ``examples/``, with ``jobs/demo.toml`` shortened (fewer steps,
the same 32 tasks and task ids) and the substitutions of :data:`SUBSTITUTE`. A command is either
run (it must exit 0) or listed in :data:`NOT_RUN` with the reason; a command in neither list fails
the test, so a new README command cannot go untried."""
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()

#: command prefixes not run here, and why
NOT_RUN = {
    "python3 -m venv": "the set-up commands: test_two_set_up_commands_are_the_ci_and_the_demo",
    "sbatch": "needs Slurm; the shard it runs is listed by the --shard --dry-run line",
    "spvmpi bench": "minutes of timing; tests/unit/test_bench.py runs it on tiny settings",
    "spvmpi accuracy": "minutes; tests/unit covers the study on tiny settings",
    "spvmpi stability": "minutes; tests/unit/test_stability.py",
    "mpirun -n 2 spvmpi run jobs/reduced/refine_N64.toml": "minutes; tests/unit/test_refine.py",
    "spvmpi run --report jobs/reduced/refine_N64.toml": "needs the refine run above",
    "python -P -m sphinx": "tests/unit/test_api_docs.py builds the API reference",
}

#: (pattern, replacement) applied to the commands: serial instead of mpirun (tests/mpi checks
#: that ranks do not change results), a growth that stays short, and the theory without its
#: slowest statement (the Fokker-Planck check, ~20 s of CPU; tests/unit/test_theory_*.py)
SUBSTITUTE = [(r"^mpirun -n 2 ", ""), (r"production_steps = 131072", "production_steps = 4096"),
              (r"^spvmpi theory$", "spvmpi theory --fast")]


def _shorten_demo(text: str) -> str:
    for key, value in (("equilibration_steps", 256), ("production_steps", 2048),
                       ("segment_steps", 1024), ("origin_every", 512), ("max_lag", 1024)):
        text, n = re.subn(rf"(?m)^{key} = \d+", f"{key} = {value}", text)
        assert n == 1, key
    return text


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def _commands() -> list[str]:
    out = []
    for block in _blocks("bash"):
        for line in block.splitlines():
            line = re.sub(r"\s+#.*$", "", line).strip()  # trailing comments
            if line:
                out.append(line)
    return out


def _not_run(cmd: str) -> bool:
    return any(cmd.startswith(p) for p in NOT_RUN)


def test_two_set_up_commands_are_the_ci_and_the_demo():
    setup = [c for c in _commands() if c.startswith("python3 -m venv")]
    assert len(setup) == 2, setup
    demo, tests = setup
    assert "pip install" in demo and demo.endswith("spvmpi run jobs/demo.toml --report")
    ci = [ln for ln in (ROOT / ".ci" / "run").read_text().splitlines()
          if "pip install '.[test]'" in ln and not ln.startswith("#")]
    assert len(ci) == 1 and tests.endswith(ci[0].strip())


def test_every_picture_is_drawn_by_a_command():
    from spvmpi.analysis.readme_figures import FIGURES

    images = re.findall(r"!\[[^]]*\]\(([^)]+)\)", README)
    assert images
    for path in images:
        assert path.startswith("docs/figures/") and Path(path).name in FIGURES, path
        assert (ROOT / path).stat().st_size > 10_000
    assert "python -P -m spvmpi.analysis.readme_figures runs/demo" in README


def test_the_suite_duration_is_stated():
    """The README states what `.ci/run` took and for how many tests; the count is at least the
    number of test functions and at most four times it (parametrised cases count once among the
    ``def test_`` lines, so the collected count is larger)."""
    m = re.search(r"`bash \.ci/run`.{0,300}?took (\d+) min.{0,300}?the suite itself, (\d+)\s+tests.{0,200}?took "
                  r"\d+ min", README, flags=re.DOTALL)
    assert m, "the README must state how long .ci/run and the suite took"
    defs = sum(p.read_text().count("\ndef test_") for p in (ROOT / "tests").rglob("test_*.py"))
    assert defs <= int(m.group(2)) <= 4 * defs


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    import shutil

    d = tmp_path_factory.mktemp("readme")
    for sub in ("jobs", "examples"):
        shutil.copytree(ROOT / sub, d / sub)
    # as in the repository's own folder, where a user runs the README: its source folder spvmpi/
    # (without spvmpi.analysis, which installs from analysis/) shadows the install unless -P
    shutil.copytree(ROOT / "spvmpi", d / "spvmpi")
    demo = d / "jobs" / "demo.toml"
    demo.write_text(_shorten_demo(demo.read_text()))
    return d


def _env():
    bindir = os.path.dirname(sys.executable)  # spvmpi's entry point sits beside this python
    return dict(os.environ, PATH=bindir + os.pathsep + os.environ.get("PATH", ""),
                MPLBACKEND="Agg")


def test_the_readme_runs_top_to_bottom(scratch):
    ran = []
    for cmd in _commands():
        if _not_run(cmd):
            continue
        for pattern, repl in SUBSTITUTE:
            cmd = re.sub(pattern, repl, cmd)
        if cmd.startswith(("python ", "python3 ")):
            cmd = shlex.quote(sys.executable) + cmd[cmd.index(" "):]
        out = subprocess.run(cmd, shell=True, cwd=scratch, env=_env(), capture_output=True,
                             text=True, timeout=900)
        assert out.returncode == 0, (cmd, out.stdout[-2000:], out.stderr[-2000:])
        ran.append((cmd, out.stdout))
    said = dict(ran)
    # the commands do what the README says they do
    verify = said["spvmpi status --verify runs/demo"]
    assert verify.startswith("demo: 32 tasks: 32 done") and "no problem found" in verify
    shard = said["spvmpi run jobs/demo.toml --shard 3/8 --dry-run --output runs/demo_shards"]
    assert shard.count("  N100_") == 4
    assert "exported 32 task(s)" in said["spvmpi export runs/demo --format gsd"]
    assert "python -m theory" not in said["spvmpi theory --fast"]
    assert (scratch / "runs" / "demo" / "report" / "phases.png").exists()
    assert (scratch / "runs" / "demo" / "render" / "phases.png").exists()
    assert list((scratch / "runs" / "demo" / "render").glob("N100_p0=3.8_J=1.5_r0.*"))
    # the growth went to its own folder: the demo is still the demo
    assert subprocess.run(["spvmpi", "run", "jobs/demo.toml", "--no-mpi", "--quiet"], cwd=scratch,
                          env=_env(), capture_output=True).returncode == 0
    # then the Python snippets, in order, in one namespace
    code = "\n".join(_blocks("python"))
    out = subprocess.run([sys.executable, "-P", "-c", code], cwd=scratch, env=_env(),
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
