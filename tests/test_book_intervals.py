"""A fraction of random runs printed by a chapter carries its interval (issue 19).

The house rule: every fraction from random runs carries its interval and its number of runs.
This test reads the committed notebooks' text outputs (printed streams, Markdown tables and
text results, and the values glued into the prose) and applies a rule that a reader could apply:

1. **Fractions** are percentages (``40 %``, ``0.95%``) and counts ``k/n`` with ``k <= n``.
   Not fractions: confidence levels and quantile levels (a percentage followed by *CI*,
   *interval*, *range*, *quantile*, *level*, ...: ``95 % CI``, ``the 99 % quantile``), and
   thresholds and tolerances (a percentage after ``>=``, ``<=``, ``<``, ``>``, *at least*,
   *at most*, *within*, *above*, *below*).
2. **From random runs** means that the fraction's clause names a population of runs -- *runs*,
   *seeds*, *draws*, *realisations*, *training runs* -- or, in a Markdown table, that the header
   of the fraction's column does.  A clause is the text between ``;``, ``|`` and arrows
   (``->``, ``→``) of one line.  A share of one run's samples or time (``21 % of the detected
   samples``, ``on 44 % of the time``) is a property of that run, not a fraction of runs, and is
   not checked (a rate pooled over the samples of many runs would need their autocorrelation for
   an interval; the chapters give the per-run fraction beside it).
3. Such a fraction must be **followed by its interval**, at most three words later (a restated
   percentage may sit between): ``[lo, hi]``, ``[lo–hi %]``, ``(lo-hi %)``,
   ``(p %, 95 % CI lo-hi %)`` or ``95 % CI lo-hi``.

A deterministic percentage (a fit, a share of variance, a time fraction of the example run)
names no population of runs and passes; a fraction of runs printed bare fails.  The rule reads
what is printed, so a fraction whose population is named only in the prose around it is not
seen: the chapters name the runs where they print the fraction.  Known failures of the chapters
owned elsewhere are marked ``xfail(strict=True)``.
"""

from __future__ import annotations

import re

import pytest
from _book_cells import chapter_paths, load, tags, text

NUM = r"-?\d+(?:\.\d+)?"
#: Interval notations (replaced by a marker before the fractions are looked for).
INTERVAL = re.compile(
    rf"\[\s*{NUM}\s*%?\s*[,\-–]\s*{NUM}\s*%?\s*\]"  # [lo, hi], [lo–hi %]
    rf"|\(\s*(?:{NUM}\s*%\s*,\s*)?(?:95|90|99)\s*%\s*CI\s*{NUM}\s*%?\s*[-–]\s*{NUM}\s*[^\s)]*\s*\)"
    rf"|\(\s*{NUM}\s*%?\s*[-–]\s*{NUM}\s*%?\s*\)"  # (lo-hi %)
    rf"|(?:95|90|99)\s*%\s*CI\s*{NUM}\s*%?\s*[-–]\s*{NUM}\s*%?"  # 95 % CI lo-hi
)
MARK = "\u27e6CI\u27e7"
PCT = re.compile(rf"(?<![\w.\-–]){NUM}\s?%")
KN = re.compile(r"(?<![\w./])(\d+)/(\d+)(?![\w/]|\s*(?:s|h|Hz)\b)")
LEVEL_AFTER = re.compile(
    r"^\s*(?:" + re.escape(MARK) + r"|CI|confidence|interval|range|quantile|level|percentile"
    r"|Wilson|order-statistic|percent-variance|variance test)",
    re.I,
)
THRESHOLD_BEFORE = re.compile(
    r"(?:>=|<=|≥|≤|<|>|at least|at most|within|above|below|over|under|alpha\s*=)\s*$", re.I
)
WITHIN_RUN = re.compile(r"^\s*of (?:the )?(?:[\w-]+ ){0,2}(?:samples|time)\b", re.I)
RUNS = re.compile(r"\b(?:runs|seeds|draws|realisations|realizations|trials)\b", re.I)
#: after a fraction: at most three words, a restated percentage ("= 79.5 %", "(79.5 %,"), the
#: interval
COVERED = re.compile(
    r"^\s*(?:[A-Za-z][\w-]*\s+){0,3}?(?:[=(]?\s*" + NUM + r"\s*%\s*)?,?\s*" + re.escape(MARK)
)
SPLIT = re.compile(r";|\||->|→")
#: Chapters owned by another change in this phase, with what fails there today.
KNOWN: dict[str, str] = {}


def fractions(clause: str) -> list[tuple[str, bool]]:
    """``(token, has an interval)`` of each fraction of a clause (rule 1 and 3)."""
    s = INTERVAL.sub(MARK, clause)
    out = []
    spans = [m for m in PCT.finditer(s)]
    spans += [m for m in KN.finditer(s) if int(m.group(1)) <= int(m.group(2)) > 1]
    for m in sorted(spans, key=lambda m: m.start()):
        after, before = s[m.end() :], s[: m.start()]
        if m.re is PCT and (LEVEL_AFTER.match(after) or THRESHOLD_BEFORE.search(before)):
            continue
        if WITHIN_RUN.match(after):
            continue
        out.append((m.group(0), bool(COVERED.match(after))))
    return out


def bare_fractions(line: str, population: bool = False) -> list[str]:
    """The fractions of random runs in ``line`` printed without an interval (rule 2 and 3).
    ``population``: the line's table header names the runs."""
    bad = []
    for clause in SPLIT.split(line):
        if population or RUNS.search(INTERVAL.sub(MARK, clause)):
            bad += [tok for tok, ok in fractions(clause) if not ok]
    return bad


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def check_text(txt: str) -> list[str]:
    """Bare fractions of random runs in one text output (a Markdown table's cells by the header
    of their column)."""
    bad = []
    header: list[bool] | None = None
    for line in txt.splitlines():
        if not line.lstrip().startswith("|"):
            header = None
            found = bare_fractions(line)
        elif re.fullmatch(r"[\s|:\-]+", line):
            continue  # the header's separator row
        elif header is None:  # the header row: which columns count runs
            header = [bool(RUNS.search(c)) for c in _cells(line)]
            found = bare_fractions(line)
        else:
            cells = _cells(line)
            found = []
            for j, cell in enumerate(cells):
                found += bare_fractions(cell, j < len(header) and header[j])
        bad += [f"{t!r} in {line.strip()[:120]!r}" for t in found]
    return bad


def output_texts(nb: dict):
    """``(cell index, text)`` of every text output the book shows or glues into its prose."""
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "code":
            continue
        removed_output = {"remove-output", "remove_output"} & tags(cell)
        for o in cell.get("outputs", []):
            glued = o.get("metadata", {}).get("scrapbook")
            if removed_output and not glued:
                continue
            if o["output_type"] == "stream":
                yield i, text(o["text"])
            elif "data" in o:
                d = o["data"]
                keys = [k for k in d if k.endswith(("text/markdown", "text/plain"))]
                if "image/png" in d or not keys:
                    continue
                md = [k for k in keys if k.endswith("text/markdown")]
                yield i, text(d[(md or keys)[0]])


def bare_in_notebook(nb: dict) -> list[str]:
    return [f"cell {i}: {b}" for i, txt in output_texts(nb) for b in check_text(txt)]


def _param(path):
    marks = []
    if path.stem in KNOWN:
        marks.append(pytest.mark.xfail(strict=True, reason=KNOWN[path.stem]))
    return pytest.param(path, id=path.stem, marks=marks)


@pytest.mark.parametrize("path", [_param(p) for p in chapter_paths()])
def test_fractions_of_runs_carry_their_interval(path):
    bad = bare_in_notebook(load(path))
    assert not bad, f"{path.name}: fractions of random runs without an interval:\n" + "\n".join(
        bad[:20]
    )


# ------------------------------------------------------------------ the rule itself
@pytest.mark.parametrize(
    "line",
    [
        "no fault: runs with a false alarm 78/100",
        "variable faster than constant 120 s in 100% of the runs",
        "median 558 s (95 % CI 547-565 s), reached in 100/100 runs",
        "F1a: detection delay: 200/200 runs with a value, median 2.33",
        "k -> 0.5 k: runs with a false alarm 78/100, detected 0/100 (95 % CI 0%-4%)",
        "40 % of the 100 seeds",
    ],
)
def test_bare_fractions_of_runs_fail(line):
    assert bare_fractions(line)


@pytest.mark.parametrize(
    "line",
    [
        "44/200 (17%-28%) runs with one",
        "rule met on 6/100 training runs (6 %, 95 % CI 3-12 %), at least partly on 9/100 (9 %, "
        "95 % CI 5-16 %)",
        "F1a.sign: 6 % [3, 12] of 100 -> 97 % [92, 99] of 100",
        "exceeded in 4.94% (95 % CI 4.81%-5.08%) of 100000 draws; alpha = 5%",
        "empirical 99 % quantile of 100 runs = 19.98: exceeded on 0.95% of the samples of 100 "
        "other runs",
        "status: reproduced if the rule is met on >= 80 % of the seeds",
        "one-step fit over 100 records: median 85.6 %, 5-95 % range 84.5-86.1 %",
        "separate run  F1a  2.67  44%  R+",  # one run's time fraction: no population named
        "Fault R+ detected after 2.7 s (R+ named on 21 % of the detected samples)",
        "percent-variance test at 80%: a = 2 (paper: a = 2, 2 PCs explain 89%)",
        "Ts = 1/3 s over 200 runs",
        "no_false_alarm: validation 159/200 seeds (79.5 %, [73, 85]), here 86/100 seeds = 86 % "
        "[78, 91]",
    ],
)
def test_fractions_with_intervals_or_not_of_runs_pass(line):
    assert not bare_fractions(line), bare_fractions(line)


def test_markdown_tables_are_read_by_their_header():
    table = (
        "| variant | paper | F1a angle, of 100 seeds |\n|---|---|---|\n| default | 89 % | 40 % |\n"
        "| d = 4 | 89 % | 3 % [1, 8] |"
    )
    assert check_text(table) == ["'40 %' in '| default | 89 % | 40 % |'"]  # its column only
    assert check_text(table.replace("40 %", "40 % [31, 50]")) == []
    assert check_text(table.replace("40 %", "40/100 [31–50 %]")) == []
    # the same table without a population in its header is not a table of runs
    assert check_text(table.replace(", of 100 seeds", "")) == []
