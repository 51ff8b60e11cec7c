"""Every figure a chapter draws reaches the page, and every figure on a page has a caption.

A chapter that calls a plotting function and never shows its figure describes a picture the
reader cannot see (issue 19: the readings chapter drew its heat map and marginal effects and
displayed neither).  The rule, checked on the committed notebooks (their sources and executed
outputs):

* **plotting calls** are the calls, in a code cell's own statements, of

  - a public function of a ``fdi_repro.figures`` module annotated to return a
    :class:`matplotlib.figure.Figure` (every public ``fig*`` / ``plot_*`` function must be so
    annotated, so a new plotting function cannot escape the rule unannotated),
  - matplotlib's figure makers (``pyplot.figure``, ``subplots``, ``subplot_mosaic``), and
  - a function defined in the notebook whose body makes a plotting call (transitively);

  the names are resolved through the notebook's own imports (``from fdi_repro import figures``,
  ``import matplotlib.pyplot as plt``, ``from fdi_repro.figures.readings import plot_heatmap``);
* a code cell with a plotting call must have an ``image/png`` output, and not be removed from
  the page (``remove-cell`` / ``remove-output``);
* every ``image/png`` output that the page shows sits in a cell with a caption
  (``mystnb.figure.caption`` and ``name`` in the cell's metadata, which myst-nb renders as a
  numbered figure).

Known failures of chapters owned elsewhere are marked ``xfail(strict=True)`` so that fixing them
shows up.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import json
import pkgutil

import pytest
from _book_cells import chapter_paths, load, parse, tags

import fdi_repro.figures

#: matplotlib's figure makers (module, function).
MPL_MAKERS = {("matplotlib.pyplot", n) for n in ("figure", "subplots", "subplot_mosaic")}
#: Tags that keep a cell's output off the page.
REMOVED = {"remove-cell", "remove_cell", "remove-output", "remove_output"}
#: Chapters owned by another change in this phase, with what fails there today.
KNOWN: dict[str, str] = {}


def plotting_functions() -> dict[str, set[str]]:
    """``{module: {function names}}`` of the figure-returning functions of ``fdi_repro.figures``."""
    out: dict[str, set[str]] = {}
    pkg = fdi_repro.figures
    for info in pkgutil.iter_modules(pkg.__path__, pkg.__name__ + "."):
        mod = importlib.import_module(info.name)
        for name, obj in vars(mod).items():
            if name.startswith("_") or not inspect.isfunction(obj):
                continue
            if obj.__module__ != mod.__name__:
                continue
            ret = inspect.signature(obj).return_annotation
            if "Figure" in str(getattr(ret, "__name__", ret)):
                out.setdefault(mod.__name__, set()).add(name)
    # the lazy re-exports of the package itself
    for name, sub in pkg._EXPORTS.items():
        if name in out.get(f"{pkg.__name__}.{sub}", set()):
            out.setdefault(pkg.__name__, set()).add(name)
    return out


PLOTTING = plotting_functions()


def _is_plotting(target: tuple[str, str]) -> bool:
    module, name = target
    return target in MPL_MAKERS or name in PLOTTING.get(module, set())


def _imports(tree: ast.Module, aliases: dict[str, str]) -> None:
    """Record ``name -> dotted path`` for every import of a cell."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.asname:
                    aliases[a.asname] = a.name
                else:
                    aliases[a.name.split(".")[0]] = a.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom) and node.module:
            for a in node.names:
                aliases[a.asname or a.name] = f"{node.module}.{a.name}"


def _dotted(func: ast.expr, aliases: dict[str, str]) -> str | None:
    parts = []
    while isinstance(func, ast.Attribute):
        parts.append(func.attr)
        func = func.value
    if not isinstance(func, ast.Name):
        return None
    base = aliases.get(func.id, func.id if not parts else None)
    if base is None:
        return None
    return ".".join([base, *reversed(parts)])


def _target(dotted: str) -> tuple[str, str]:
    module, _, name = dotted.rpartition(".")
    return module, name


class _Calls(ast.NodeVisitor):
    """The calls a statement list makes, outside the bodies of the functions it defines."""

    def __init__(self, aliases: dict[str, str]) -> None:
        self.aliases = aliases
        self.calls: list[str] = []
        self.defs: dict[str, list[str]] = {}

    def visit_FunctionDef(self, node):  # the body runs when the function is called
        inner = _Calls(self.aliases)
        for stmt in node.body:
            inner.visit(stmt)
        self.defs[node.name] = inner.calls + [c for v in inner.defs.values() for c in v]

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_Call(self, node):
        d = _dotted(node.func, self.aliases)
        if d is not None:
            self.calls.append(d)
        self.generic_visit(node)


def plotting_cells(nb: dict) -> list[tuple[int, list[str]]]:
    """``(cell index, plotting calls)`` of the code cells that make a plotting call."""
    aliases: dict[str, str] = {}
    local: set[str] = set()
    per_cell = []
    cells = [(i, c) for i, c in enumerate(nb["cells"]) if c["cell_type"] == "code"]
    for i, cell in cells:
        tree = parse(cell)
        _imports(tree, aliases)
        visitor = _Calls(dict(aliases))
        for stmt in tree.body:
            visitor.visit(stmt)
        per_cell.append((i, visitor.calls, visitor.defs))
    # functions of the notebook that plot, to a fixed point (a helper may call a helper)
    defs = {name: calls for _, _, d in per_cell for name, calls in d.items()}
    changed = True
    while changed:
        changed = False
        for name, calls in defs.items():
            if name not in local and any(_is_plotting(_target(c)) or c in local for c in calls):
                local.add(name)
                changed = True
    out = []
    for i, calls, _ in per_cell:
        hits = [c for c in calls if _is_plotting(_target(c)) or c in local]
        if hits:
            out.append((i, hits))
    return out


def _images(cell: dict) -> int:
    return sum("image/png" in o.get("data", {}) for o in cell.get("outputs", []))


def unshown_figures(nb: dict) -> list[str]:
    bad = []
    for i, hits in plotting_cells(nb):
        cell = nb["cells"][i]
        if REMOVED & tags(cell):
            bad.append(f"cell {i}: {hits} in a cell removed from the page")
        elif not _images(cell):
            bad.append(f"cell {i}: {hits} but no image/png output")
    return bad


def uncaptioned_figures(nb: dict) -> list[str]:
    bad = []
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "code" or not _images(cell) or REMOVED & tags(cell):
            continue
        fig = cell.get("metadata", {}).get("mystnb", {}).get("figure", {})
        if not str(fig.get("caption", "")).strip() or not fig.get("name"):
            bad.append(f"cell {i}: an image without mystnb.figure caption and name")
    return bad


CHAPTERS = chapter_paths()


def _param(path, known_key=None):
    marks = []
    if known_key and path.stem == known_key.split("-")[0]:
        marks.append(pytest.mark.xfail(strict=True, reason=KNOWN[known_key]))
    return pytest.param(path, id=path.stem, marks=marks)


@pytest.mark.parametrize("path", [_param(p) for p in CHAPTERS])
def test_every_figure_drawn_is_shown(path):
    bad = unshown_figures(load(path))
    assert not bad, f"{path.name}: figures drawn but not shown: " + "; ".join(bad)


@pytest.mark.parametrize("path", [_param(p) for p in CHAPTERS])
def test_every_figure_shown_has_a_caption(path):
    bad = uncaptioned_figures(load(path))
    assert not bad, f"{path.name}: " + "; ".join(bad)


# ------------------------------------------------------------------ the rule itself can fail
def _nb(*cells) -> dict:
    out = []
    for src, outputs, meta in cells:
        out.append({"cell_type": "code", "source": src, "outputs": outputs, "metadata": meta or {}})
    return {"cells": out}


PNG = [{"output_type": "display_data", "data": {"image/png": "iVBORw0", "text/plain": "<Figure>"}}]
CAP = {"mystnb": {"figure": {"caption": "A caption.", "name": "fig-x"}}}


def test_the_set_of_plotting_functions():
    assert "fig2" in PLOTTING["fdi_repro.figures"]
    assert {"plot_heatmap", "plot_marginals"} <= PLOTTING["fdi_repro.figures.readings"]
    assert "marginal_table" not in PLOTTING["fdi_repro.figures.readings"]
    # every public fig*/plot_* function of the figures modules is annotated to return a Figure
    pkg = fdi_repro.figures
    for info in pkgutil.iter_modules(pkg.__path__, pkg.__name__ + "."):
        mod = importlib.import_module(info.name)
        for name, obj in vars(mod).items():
            if inspect.isfunction(obj) and obj.__module__ == mod.__name__:
                if name.startswith(("fig", "plot_")):
                    assert name in PLOTTING.get(mod.__name__, set()), f"{mod.__name__}.{name}"


def test_a_figure_drawn_and_not_displayed_is_caught():
    nb = _nb(
        ("from fdi_repro.figures.readings import plot_heatmap, marginal_table", [], None),
        ("fig = plot_heatmap(sr)\nprint('ok')", [], None),
        ("tab = marginal_table(sr)", [], None),
    )
    assert [i for i, _ in plotting_cells(nb)] == [1]
    assert unshown_figures(nb) == [
        "cell 1: ['fdi_repro.figures.readings.plot_heatmap'] but no image/png output"
    ]
    nb["cells"][1]["outputs"] = PNG
    assert unshown_figures(nb) == []


def test_aliases_attributes_matplotlib_and_local_helpers():
    nb = _nb(
        (
            "%matplotlib inline\nimport matplotlib.pyplot as plt\nfrom fdi_repro import figures",
            [],
            None,
        ),
        ("def draw(x):\n    fig, ax = plt.subplots()\n    return fig", [], None),
        ("def twice():\n    return draw(1), draw(2)", [], None),
        ("f = figures.fig2(res, 0)", [], None),
        ("twice()", [], None),
        ("import numpy as np\nnp.zeros(3)", [], None),
    )
    assert [i for i, _ in plotting_cells(nb)] == [3, 4]
    nb["cells"][3]["outputs"] = PNG
    nb["cells"][3]["metadata"] = {"tags": ["remove-cell"]}
    assert [b.split(":")[0] for b in unshown_figures(nb)] == ["cell 3", "cell 4"]


def test_a_shown_figure_without_caption_is_caught():
    nb = _nb(("fig = plt.figure()", PNG, None), ("g = plt.figure()", PNG, CAP))
    assert uncaptioned_figures(nb) == ["cell 0: an image without mystnb.figure caption and name"]
    assert json.dumps(nb)  # a plain notebook dict, as the chapters are read
