"""The import layering of the package, enforced: an ``ast`` scan of every module of the installed
``spvmpi`` (imports inside functions included) against the table of allowed edges, which
docs/ARCHITECTURE.md states word for word (checked here), and a planted forbidden import that
the scan must catch."""
from __future__ import annotations

import ast
import functools
import importlib.util
import re
import sys
from pathlib import Path

import pytest

#: layer -> (modules, the layers it may import besides itself); a module belongs to the layer
#: of the longest listed prefix of its name.
LAYERS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "jit": (("spvmpi.engine.jit",), ()),
    "engine": (("spvmpi.engine",), ("jit",)),
    "stats": (("spvmpi.analysis.stats",), ()),
    "helpers": (("spvmpi._format", "spvmpi._argtypes", "spvmpi.version"), ()),
    "theory": (("spvmpi.theory",), ("jit", "helpers")),
    "io": (("spvmpi.io",), ("engine",)),
    "observables": (("spvmpi.observables",), ("engine",)),
    "provenance": (("spvmpi.provenance",), ()),
    "ensemble": (("spvmpi.ensemble",), ("engine", "io", "observables", "provenance", "stats",
                                        "helpers")),
    "analysis": (("spvmpi.analysis",), ("ensemble", "io", "observables", "stats", "theory",
                                        "helpers")),
    "pictures": (("spvmpi.analysis.snapshots", "spvmpi.analysis.render",
                  "spvmpi.analysis.readme_figures"), ("engine", "ensemble", "analysis", "io",
                                                     "helpers")),
    "refine": (("spvmpi.refine",), ("ensemble", "analysis", "io", "stats", "helpers")),
    "studies": (("spvmpi.studies",), ("package", "engine", "jit", "theory", "analysis",
                                      "ensemble", "refine", "io", "stats", "helpers")),
    "export": (("spvmpi.export",), ("ensemble", "io", "helpers")),
    "tables": (("spvmpi.tables",), ("analysis", "ensemble")),
    "package": (("spvmpi",), ("engine", "io", "tables", "helpers")),
    "cli": (("spvmpi.cli", "spvmpi.__main__"), ("*",)),
}

#: third-party libraries that only some layers or modules may import
ONLY_IN: dict[str, tuple[str, ...]] = {
    "mpi4py": ("spvmpi.ensemble.world", "spvmpi.ensemble.workqueue"),
    "numba": ("spvmpi.engine", "spvmpi.studies"),
    "matplotlib": ("spvmpi.analysis", "spvmpi.studies", "spvmpi.cli"),
}

#: calls allowed only in some modules: figures never change the backend outside the command line
CALLS_ONLY_IN: dict[str, tuple[str, ...]] = {"matplotlib.use": ("spvmpi.cli",)}

DOC = Path(__file__).resolve().parents[2] / "docs" / "ARCHITECTURE.md"
TABLE_START = "<!-- layers: the table of tests/unit/test_layering.py, word for word -->"
TABLE_END = "<!-- end of layers -->"


def render_table() -> str:
    """The Markdown form of :data:`LAYERS` and :data:`ONLY_IN` that docs/ARCHITECTURE.md holds."""
    rows = ["| layer | modules | may import (besides itself) |", "| --- | --- | --- |"]
    for name, (mods, allowed) in LAYERS.items():
        may = "everything" if allowed == ("*",) else ", ".join(allowed) or "nothing of ours"
        rows.append(f"| {name} | {', '.join(f'`{m}`' for m in mods)} | {may} |")
    rows += ["", "| library or call | only in |", "| --- | --- |"]
    for lib, where in {**ONLY_IN, **{f"{c}()": w for c, w in CALLS_ONLY_IN.items()}}.items():
        rows.append(f"| `{lib}` | {', '.join(f'`{m}`' for m in where)} |")
    return "\n".join(rows)


def layer_of(module: str) -> str | None:
    best, size = None, -1
    for name, (mods, _) in LAYERS.items():
        for m in mods:
            if (module == m or module.startswith(m + ".")) and len(m) > size:
                best, size = name, len(m)
    return best


def _within(module: str, prefixes) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def imports_of(source: str, module: str, is_package: bool = False):
    """(imported module, line, call) of every import in ``source`` (at any depth, so lazy
    imports inside functions count) and every ``matplotlib.use`` call; relative imports are
    resolved against ``module``."""
    tree = ast.parse(source)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno, None) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base if is_package else base[:-1]
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            # `from spvmpi import analysis` imports the subpackage spvmpi.analysis, not the package
            for a in node.names:
                sub = f"{target}.{a.name}"
                ours = target.split(".")[0] == "spvmpi"
                out.append((sub if ours and _is_module(sub) else target, node.lineno, None))
        elif isinstance(node, ast.Call):
            f = node.func
            if isinstance(f, ast.Attribute) and f.attr == "use" and isinstance(f.value, ast.Name) \
                    and f.value.id in ("matplotlib", "mpl"):
                out.append((None, node.lineno, "matplotlib.use"))
    return out


def _is_module(name: str) -> bool:
    """True for a module of the package (from the file listing: nothing is imported)."""
    return name in package_modules()


def violations(module: str, source: str, is_package: bool = False) -> list[str]:
    """Every import or call of ``module`` that the tables forbid, one line each."""
    here = layer_of(module)
    assert here is not None, f"{module} is in no layer of LAYERS: add it"
    allowed = LAYERS[here][1]
    bad = []
    for target, line, call in imports_of(source, module, is_package):
        if call is not None:
            if not _within(module, CALLS_ONLY_IN[call]):
                bad.append(f"{module}:{line} calls {call}() (only in {CALLS_ONLY_IN[call]})")
            continue
        top = target.split(".")[0]
        if top in ONLY_IN and not _within(module, ONLY_IN[top]):
            bad.append(f"{module}:{line} imports {target} (only in {ONLY_IN[top]})")
        if top != "spvmpi":
            continue
        there = layer_of(target)
        if there is None:
            bad.append(f"{module}:{line} imports {target}, which is in no layer")
        elif there != here and allowed != ("*",) and there not in allowed:
            bad.append(f"{module}:{line} imports {target}: layer {here} may not import layer {there}")
    return bad


@functools.lru_cache(maxsize=None)
def package_modules() -> dict[str, tuple[Path, bool]]:
    """Module name -> (file, is a package) of every module of the imported spvmpi (the install
    under test: theory/ and analysis/ are wherever the import system finds them)."""
    out = {}
    for pkg in ("spvmpi", "spvmpi.theory", "spvmpi.analysis"):
        spec = importlib.util.find_spec(pkg)
        root = Path(spec.origin).parent
        for p in sorted(root.rglob("*.py")):
            rel = p.relative_to(root).with_suffix("").parts
            name = ".".join((pkg,) + (rel[:-1] if rel[-1] == "__init__" else rel))
            out.setdefault(name, (p, rel[-1] == "__init__"))
    return out


def test_every_module_keeps_to_the_layer_table():
    mods = package_modules()
    assert {"spvmpi.engine.tissue", "spvmpi.theory.sde", "spvmpi.analysis.pipeline",
            "spvmpi.ensemble.runner", "spvmpi.io.gsd"} <= set(mods)
    bad = [v for name, (p, pkg) in mods.items() for v in violations(name, p.read_text(), pkg)]
    assert not bad, "forbidden imports:\n" + "\n".join(bad)


@pytest.mark.parametrize("module, source, expect", [
    # the engine reading a file through the ensemble, hidden in a function (a lazy import)
    ("spvmpi.engine.tissue", "def f():\n    from spvmpi.ensemble.taskfile import read_task\n",
     "layer engine may not import layer ensemble"),
    # the ensemble planning with the analysis
    ("spvmpi.ensemble.runner", "import spvmpi.analysis.pipeline as p\n",
     "layer ensemble may not import layer analysis"),
    ("spvmpi.theory.cage", "from spvmpi.engine import tissue\n", "layer theory may not import layer engine"),
    ("spvmpi.analysis.figures", "from ..engine import forces\n", "layer analysis may not import layer engine"),
    ("spvmpi.analysis.figures", "from spvmpi import engine\n", "layer analysis may not import layer engine"),
    ("spvmpi.analysis.pipeline", "from mpi4py import MPI\n", "imports mpi4py (only in"),
    ("spvmpi.analysis.figures", "import matplotlib\nmatplotlib.use('Agg')\n", "calls matplotlib.use()"),
])
def test_a_planted_forbidden_import_is_caught(module, source, expect):
    bad = violations(module, source)
    assert len(bad) == 1 and expect in bad[0], bad


def test_the_scan_passes_what_the_table_allows():
    assert violations("spvmpi.ensemble.taskfile", "from spvmpi.io.atomic import atomic_write\n") == []
    assert violations("spvmpi.cli", "def f():\n    from spvmpi.analysis import pipeline\n") == []
    assert violations("spvmpi.engine.forces", "from spvmpi.engine.jit import kernel\nimport numba\n") == []


def test_a_planted_import_in_a_copy_of_a_real_module_fails_the_scan(tmp_path):
    """The real engine module with one forbidden line appended: the full check flags it."""
    p, _ = package_modules()["spvmpi.engine.tissue"]
    planted = p.read_text() + "\n\ndef _peek(path):\n    from spvmpi.analysis import load\n"
    assert violations("spvmpi.engine.tissue", p.read_text()) == []
    bad = violations("spvmpi.engine.tissue", planted)
    assert len(bad) == 1 and "layer engine may not import layer analysis" in bad[0]


def private_uses(source: str, module: str, is_package: bool = False) -> list[str]:
    """Every use of another module's private name (``from spvmpi.x import _f``, ``x._f`` for a
    module ``x`` of ours bound by an import)."""
    tree = ast.parse(source)
    bound, out = {}, []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = [(t, line) for t, line, _ in imports_of(ast.unparse(node), module, is_package)]
            for a, (target, _) in zip(node.names, base):
                if target.split(".")[0] != "spvmpi":
                    continue
                if target.endswith("." + a.name) and _is_module(target):
                    bound[a.asname or a.name] = target
                elif a.name.startswith("_") and not a.name.startswith("__"):
                    out.append(f"{module}:{node.lineno} imports the private {target}.{a.name}")
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("spvmpi") and a.asname:
                    bound[a.asname] = a.name
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in bound \
                and node.attr.startswith("_") and not node.attr.startswith("__"):
            out.append(f"{module}:{node.lineno} uses the private {bound[node.value.id]}.{node.attr}")
    return out


def test_no_module_uses_another_modules_private_names():
    bad = [v for name, (p, pkg) in package_modules().items() for v in private_uses(p.read_text(), name, pkg)]
    assert not bad, "make these public (or keep them inside their module):\n" + "\n".join(bad)


def test_a_planted_private_use_is_caught():
    src = "from spvmpi.engine import kinematics\nfrom spvmpi.analysis.phases import _hidden\nkinematics._x()\n"
    assert private_uses(src, "spvmpi.studies.bench") == [
        "spvmpi.studies.bench:2 imports the private spvmpi.analysis.phases._hidden",
        "spvmpi.studies.bench:3 uses the private spvmpi.engine.kinematics._x"]


@pytest.mark.skipif(not DOC.exists(), reason="docs/ARCHITECTURE.md not beside the tests")
def test_architecture_doc_states_the_table_word_for_word():
    text = DOC.read_text()
    assert TABLE_START in text and TABLE_END in text, f"docs/ARCHITECTURE.md lacks {TABLE_START}"
    doc = text.split(TABLE_START, 1)[1].split(TABLE_END, 1)[0].strip()
    assert doc == render_table(), ("docs/ARCHITECTURE.md's layer table differs from "
                                   "tests/unit/test_layering.py; paste the output of render_table()")


def test_every_layer_named_in_a_rule_exists():
    for name, (_, allowed) in LAYERS.items():
        assert set(allowed) <= set(LAYERS) | {"*"}, name
    assert re.fullmatch(r"[a-z_.]+", "".join(m for mods, _ in LAYERS.values() for m in mods))


if __name__ == "__main__":  # print the table for docs/ARCHITECTURE.md
    sys.stdout.write(render_table() + "\n")
