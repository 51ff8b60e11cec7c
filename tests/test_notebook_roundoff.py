"""No chapter prints a number whose value is round-off.

A difference between two computations that agree to rounding (a simulation against
python-control, a static gain against 1) is a few ulps of its operands, and its printed value
changes with the CPU's BLAS kernels: "6.6e-16" stored, "8.6e-16" on the next machine, and strict
nbval fails there.  Such a result is printed as a bound ("< 1e-12: True") or not at all.  This
test scans the committed chapters' text outputs for the class of output that broke: a number in
scientific notation below 1e-10 in magnitude that is not a stated bound (preceded by ``<``,
``<=``, ``≤``, "to", "within", "below", "tol"...).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

BOOK = Path(__file__).resolve().parents[1] / "book"
#: A number in scientific notation with an exponent of -11 or below.
TINY = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?[eE]-0*(?:1[1-9]|[2-9]\d|\d{3,})\b")
#: What may precede a tiny number that is a bound or a tolerance, not a measured value.
BOUND = re.compile(r"(<|<=|≤|\bto|\bwithin|\bbelow|\bunder|\btol|\brtol|\batol|=\s*tol)\s*$")


def _texts(nb: dict):
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "code":
            continue
        for out in cell.get("outputs", []):
            parts = [out.get("text", "")]
            data = out.get("data", {})
            parts += [data.get(k, "") for k in ("text/plain", "text/markdown", "text/html")]
            for p in parts:
                yield i, "".join(p) if isinstance(p, list) else p


def roundoff_outputs(nb: dict) -> list[tuple[int, str]]:
    """``(cell index, context)`` of every tiny number in ``nb``'s outputs that is not a bound."""
    found = []
    for i, text in _texts(nb):
        for m in TINY.finditer(text):
            before = text[max(0, m.start() - 12) : m.start()]
            if not BOUND.search(before):
                found.append((i, text[max(0, m.start() - 60) : m.end()]))
    return found


@pytest.mark.parametrize("path", sorted(BOOK.glob("*.ipynb")), ids=lambda p: p.name)
def test_no_chapter_prints_roundoff(path):
    bad = roundoff_outputs(json.loads(path.read_text(encoding="utf-8")))
    assert not bad, f"{path.name}: round-off printed as a value (print a bound): {bad}"


def _nb(text: str) -> dict:
    return {"cells": [{"cell_type": "code", "outputs": [{"name": "stdout", "text": text}]}]}


@pytest.mark.parametrize(
    "text",
    [
        "simulate == python-control closed loop: max |difference| 6.6e-16",
        "max |T(1) - 1| = 1.5e-13",
        "relative error 3.2E-14 of the scale",
        "[1.2e-17, 0.5]",
    ],
)
def test_the_scan_finds_printed_roundoff(text):
    assert roundoff_outputs(_nb(text))


@pytest.mark.parametrize(
    "text",
    [
        "max |difference| < 1e-12: True",
        "by hand == c2d to 1e-12: True",
        "eigenvalues [3.36 1.07 0.43 0.139 4.06e-09]",
        "noise variance 1e-07",
        "agree within 1e-12",
        "p = 2.5e135",
    ],
)
def test_the_scan_passes_bounds_and_real_small_numbers(text):
    assert not roundoff_outputs(_nb(text))
