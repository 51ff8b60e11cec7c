"""Declared dependencies against what the code, the tests and the notebooks import.

Every third-party module imported by ``fdi_repro/`` must come from ``dependencies``, by
``tests/`` and ``benchmarks/`` from ``dependencies`` + the ``test`` extra, by the chapters from
``dependencies`` + the ``book`` extra; every declared name is pinned in ``constraints.txt``; and
``binder/requirements.txt`` holds, at the pinned version, every distribution the chapters import.
"""

from __future__ import annotations

import ast
import importlib.metadata
import json
import re
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
#: Provided by the Jupyter kernel itself (ipykernel, in the book extra, depends on it).
KERNEL = {"ipython"}


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _names(reqs) -> set[str]:
    return {_norm(re.match(r"[A-Za-z0-9_.-]+", r).group()) for r in reqs}


def _pins(path: Path) -> dict[str, str]:
    pins = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, version = line.split("==")
            pins[_norm(name)] = version.strip()
    return pins


CORE = _names(PYPROJECT["project"]["dependencies"])
EXTRAS = {k: _names(v) for k, v in PYPROJECT["project"]["optional-dependencies"].items()}
PINS = _pins(ROOT / "constraints.txt")


def _top_modules(source: str, notebook: bool = False) -> set[str]:
    if notebook:  # cell magics and shell lines are not Python
        source = "\n".join(
            ln for ln in source.splitlines() if not ln.lstrip().startswith(("%", "!"))
        )
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module.split(".")[0])
    return out


def _distributions(modules: set[str]) -> set[str]:
    """Distributions providing the third-party modules (stdlib, the package, tests' helpers out)."""
    where = importlib.metadata.packages_distributions()
    dists = set()
    for mod in modules:
        if mod in sys.stdlib_module_names or mod == "fdi_repro" or mod.startswith("_"):
            continue
        assert mod in where, f"module {mod!r} is imported but no installed distribution has it"
        dists |= {_norm(d) for d in where[mod]}
    return dists


def _imports(paths) -> set[str]:
    return _distributions(set().union(*(_top_modules(p.read_text()) for p in paths)))


def _notebook_imports() -> set[str]:
    mods = set()
    for nb in sorted((ROOT / "book").glob("*.ipynb")):
        for cell in json.loads(nb.read_text())["cells"]:
            if cell["cell_type"] == "code":
                mods |= _top_modules("".join(cell["source"]), notebook=True)
    return _distributions(mods)


def _module_level(source: str) -> set[str]:
    """Modules imported at module level (not inside a function: those are optional)."""
    tree = ast.parse(source)
    out = set()
    for node in tree.body:
        for sub in ast.walk(node) if not isinstance(node, (ast.FunctionDef, ast.ClassDef)) else []:
            if isinstance(sub, ast.Import):
                out |= {a.name.split(".")[0] for a in sub.names}
            elif isinstance(sub, ast.ImportFrom) and sub.module and sub.level == 0:
                out.add(sub.module.split(".")[0])
    return out


def test_the_package_needs_only_its_dependencies():
    paths = list((ROOT / "fdi_repro").rglob("*.py"))
    top = _distributions(set().union(*(_module_level(p.read_text()) for p in paths)))
    assert top <= CORE, (
        f"imported by fdi_repro at module level but not in dependencies: {top - CORE}"
    )
    # imports inside functions are optional features: they must come from a declared extra
    used = _imports(paths)
    extras = set().union(*EXTRAS.values())
    assert used <= CORE | extras, (
        f"imported by fdi_repro but declared nowhere: {used - CORE - extras}"
    )
    assert "filterpy" not in CORE  # an oracle of the tests, not a run-time need


def test_tests_and_benchmarks_need_only_the_test_extra():
    used = _imports([*(ROOT / "tests").glob("*.py"), *(ROOT / "benchmarks").glob("*.py")])
    have = CORE | EXTRAS["test"]
    assert used <= have, f"imported by tests/benchmarks but not declared: {used - have}"
    assert {"filterpy", "beautifulsoup4"} <= EXTRAS["test"]


def test_chapters_need_only_the_book_extra():
    used = _notebook_imports()
    have = CORE | EXTRAS["book"] | KERNEL
    assert used <= have, f"imported by book/*.ipynb but not declared: {used - have}"


@pytest.mark.parametrize("group", ["dependencies", "book", "test", "mutation"])
def test_every_declared_distribution_is_pinned(group):
    names = CORE if group == "dependencies" else EXTRAS[group]
    missing = {n for n in names if n not in PINS}
    assert not missing, f"{group}: not pinned in constraints.txt: {missing}"


def test_binder_has_what_the_chapters_import_at_the_pinned_versions():
    binder = _pins(ROOT / "binder" / "requirements.txt")
    need = _notebook_imports() - KERNEL
    assert need <= set(binder), f"missing from binder/requirements.txt: {need - set(binder)}"
    assert CORE <= set(binder)
    for name, version in binder.items():
        assert PINS.get(name) == version, (
            f"binder pins {name}=={version}, constraints.txt {PINS.get(name)}"
        )
