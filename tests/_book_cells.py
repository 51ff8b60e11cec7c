"""Shared helpers of the book's tests: the chapters of ``_toc.yml`` and their code cells.

The tests read the committed notebooks (sources and executed outputs); they run nothing.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def chapter_paths() -> list[Path]:
    """Every notebook of the book (``_toc.yml``'s root and chapters), in the book's order."""
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text(encoding="utf-8"))
    files = [toc["root"]] + [c["file"] for c in toc.get("chapters", [])]
    return [ROOT / f"{f}.ipynb" for f in files if (ROOT / f"{f}.ipynb").is_file()]


def load(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def source(cell: dict) -> str:
    src = cell.get("source", "")
    return "".join(src) if isinstance(src, list) else src


def python_source(cell: dict) -> str:
    """A code cell's source with IPython's magics and shell lines blanked (line numbers kept)."""
    lines = []
    for line in source(cell).splitlines():
        stripped = line.lstrip()
        lines.append("" if stripped.startswith(("%", "!")) else line)
    return "\n".join(lines)


def parse(cell: dict) -> ast.Module:
    return ast.parse(python_source(cell))


def tags(cell: dict) -> set[str]:
    return set(cell.get("metadata", {}).get("tags", []))


def text(value) -> str:
    return "".join(value) if isinstance(value, list) else str(value)
