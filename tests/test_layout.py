"""The package's layout: one subpackage per stage of the data flow, no import from a later stage.

Data flow one way: ``_validate``, ``_engine`` -> ``loop`` -> ``ident`` -> ``detect`` ->
``isolate`` -> ``schemes`` -> ``studies`` -> ``figures`` -> ``explorer``, ``cli``.  Every import
of every module (at module level, in a function, under ``TYPE_CHECKING``) is read with ``ast``:
a module may import from its own stage or an earlier one; ``_engine`` imports only the standard
library, numpy, numba and itself.  Modules stay short enough to read (``MAX_LINES``), with the
exceptions listed, each with its reason.  ``import fdi_repro`` stays light: the names it offers
are imported when first used.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "fdi_repro"

#: The stages in the order of the data flow; a module's stage is its first name under fdi_repro.
STAGES = (
    ("_validate", "_engine"),
    ("loop",),
    ("ident",),
    ("detect",),
    ("isolate",),
    ("schemes",),
    ("studies",),
    ("figures",),
    ("explorer", "cli", "clichecks", "clihelp", "__main__"),
)
RANK = {name: i for i, names in enumerate(STAGES) for name in names}
#: What the compiled engine may import besides the standard library and itself.
ENGINE_IMPORTS = {"numpy", "numba"}

MAX_LINES = 650
#: Modules allowed to be longer than MAX_LINES, with the reason; each must still need it.
LONG_MODULES = {
    "isolate/influence_matrix.py": "one concept, the influence-matrix method of II.E: its "
    "container, the eq. (12)-(14) functions and the checks they share (3 lines over)",
    "studies/results.py": "the comparison with the paper: one rule per kind of row and the rows "
    "that apply them, read together when a row's status is questioned",
    "studies/montecarlo.py": "the plan, the chunk runner and the orchestration over processes "
    "share the plan's private layout of stacked rows",
    "studies/metrics.py": "a catalogue of independent pure functions, one per measure, used as "
    "one namespace (`metrics as M`) by the evaluation, the Monte Carlo and the tests",
}


def _modules() -> list[Path]:
    return sorted(p for p in PKG.rglob("*.py") if "__pycache__" not in p.parts)


def _dotted(path: Path) -> tuple[str, bool]:
    """``fdi_repro.a.b`` of a module file, and whether it is a package's ``__init__``."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        return ".".join(parts[:-1]), True
    return ".".join(parts), False


def _stage(dotted: str) -> str | None:
    """The stage of module ``fdi_repro.<stage>...`` (None: the package itself)."""
    parts = dotted.split(".")
    return parts[1] if len(parts) > 1 else None


def imports_of(source: str, module: str, is_package: bool) -> list[tuple[int, str]]:
    """``(line, absolute module)`` of every import in ``source`` (``from x import y`` gives
    ``x.y``: ``y`` may be a submodule; a name of ``x`` has ``x``'s stage anyway)."""
    package = module if is_package else module.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out += [(node.lineno, f"{target}.{a.name}") for a in node.names]
    return out


def layering_errors(path: Path, source: str | None = None) -> list[str]:
    """The imports of module ``path`` that break the layering, one message each."""
    module, is_package = _dotted(path)
    source = path.read_text() if source is None else source
    own = _stage(module)
    errors = []
    for line, target in imports_of(source, module, is_package):
        where = f"{path.relative_to(ROOT)}:{line}: {module} imports {target}"
        top = target.split(".")[0]
        if own == "_engine":
            ok = (
                top in ENGINE_IMPORTS
                or top in sys.stdlib_module_names
                or target.startswith("fdi_repro._engine")
            )
            if not ok:
                errors.append(f"{where} (the engine imports only numpy, numba and itself)")
            continue
        if top != "fdi_repro" or own is None:
            continue  # third party, or the package's own lazy __init__
        theirs = _stage(target)
        if theirs is None or theirs not in RANK:
            errors.append(f"{where} (a name of the package itself: import it from its module)")
        elif RANK[theirs] > RANK[own]:
            errors.append(f"{where} (stage {theirs!r} comes after {own!r})")
    return errors


def test_every_module_has_a_stage():
    stray = [str(p) for p in _modules() if (s := _stage(_dotted(p)[0])) and s not in RANK]
    assert not stray, f"modules outside the stages of the data flow: {stray}"


def test_no_module_imports_from_a_later_stage():
    errors = [e for p in _modules() for e in layering_errors(p)]
    assert not errors, "imports against the data flow:\n" + "\n".join(errors)


@pytest.mark.parametrize(
    "path, line, broken",
    [
        ("loop/simulation.py", "from ..ident.arx import ARXOrder", "stage 'ident' comes after"),
        ("detect/pca.py", "from ..schemes import base", "stage 'schemes' comes after"),
        ("isolate/influence.py", "from fdi_repro.studies import metrics", "comes after"),
        ("_engine/rls.py", "from .._validate import check_int", "the engine imports only"),
        ("_engine/loop.py", "import scipy", "the engine imports only"),
        ("ident/rls.py", "from .. import LoopConfig", "a name of the package itself"),
    ],
)
def test_the_check_catches_an_upward_import(path, line, broken):
    """The check can fail: one planted import against the data flow, in a function."""
    p = PKG / path
    source = p.read_text() + f"\n\ndef _planted():\n    {line}\n"
    errors = layering_errors(p, source)
    assert len(errors) == 1 and broken in errors[0], errors


def test_modules_are_short_enough():
    long = {
        str(p.relative_to(PKG)): n
        for p in _modules()
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    unexplained = {k: v for k, v in long.items() if k not in LONG_MODULES}
    assert not unexplained, f"modules over {MAX_LINES} lines: {unexplained}"
    stale = sorted(set(LONG_MODULES) - set(long))
    assert not stale, f"LONG_MODULES lists modules that are no longer long (or gone): {stale}"


def test_every_subpackage_says_what_its_stage_is():
    for init in PKG.rglob("__init__.py"):
        doc = ast.get_docstring(ast.parse(init.read_text()))
        assert doc and len(doc.splitlines()) > 1, f"{init}: no docstring"
        children = sorted(
            p.stem
            for p in init.parent.iterdir()
            if (p.suffix == ".py" and p.stem != "__init__") or (p / "__init__.py").is_file()
        )
        if init.parent != PKG:
            missing = [c for c in children if f"{init.parent.name}.{c}`" not in doc]
            assert not missing, f"{init}: modules not listed in the docstring: {missing}"


LIGHT = """
import sys
import fdi_repro
heavy = sorted(m for m in ("control", "numba", "matplotlib", "scipy") if m in sys.modules)
print(heavy, sorted(m for m in sys.modules if m.startswith("fdi_repro")))
"""


def test_importing_the_package_is_light():
    out = subprocess.run(
        [sys.executable, "-c", LIGHT], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "[] ['fdi_repro']"


def test_the_package_offers_its_names_lazily():
    import importlib

    import fdi_repro

    for name, module in fdi_repro._EXPORTS.items():
        assert getattr(fdi_repro, name) is getattr(importlib.import_module(module), name)
        assert name in dir(fdi_repro)
    assert sorted(fdi_repro.__all__) == sorted(fdi_repro._EXPORTS)
    with pytest.raises(AttributeError, match="no attribute 'kernels'"):
        _ = fdi_repro.kernels


@pytest.mark.parametrize("package", ["fdi_repro.schemes.paper", "fdi_repro.figures"])
def test_lazy_re_exports_are_the_defining_objects(package):
    import importlib

    pkg = importlib.import_module(package)
    for name, module in pkg._EXPORTS.items():
        assert getattr(pkg, name) is getattr(importlib.import_module(f"{package}.{module}"), name)
    # a submodule never shadows a re-exported name (``diagnose`` is in ``diagnosis``)
    assert not set(pkg._EXPORTS) & {p.stem for p in Path(pkg.__file__).parent.glob("*.py")}
