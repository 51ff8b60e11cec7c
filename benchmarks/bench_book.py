"""Benchmark of the book's build: each chapter's execution time and its share of the total.

``make book`` executes every chapter (``execute_notebooks: force``), so the build time is, to a
few seconds of Sphinx, the sum of the chapters' execution times.  This script executes each
chapter of ``_toc.yml`` the way the build does (nbclient, a fresh ``python3`` kernel per chapter,
the working directory ``book/``, like ``tools/execute_notebooks.py``) without writing anything,
and reports, in one run on this machine:

* each chapter's wall time and its share of the total (the ratios are what carries across
  machines; the seconds depend on the machine and its load);
* the slowest cells of each chapter (``--cells N``), so that the study behind a slow chapter is
  visible;
* the total against the build target measured in the same run (:data:`TARGET_S`: a fresh
  ``make book`` on the project's 2-core machine in at most 180 s), as a ratio.

Usage (from the repository root, with the package importable, e.g. ``PYTHONPATH=$PWD``)::

    python benchmarks/bench_book.py                       # every chapter, in the book's order
    python benchmarks/bench_book.py book/report.ipynb     # some chapters
    python benchmarks/bench_book.py --cells 3 --json benchmarks/last_book.json
    python benchmarks/bench_book.py --jobs 2              # two chapters at a time (wall time)

``--jobs N`` runs N kernels at once (as a parallel Sphinx read would): the total is then the wall
time of the whole run, and each chapter's time is measured under the others' load.  numba
compiles kernels on first use and caches them; run once to warm the cache before timing (the
first chapter to call a kernel otherwise pays its compilation).  Never a timed unit test: the
machine is shared and noisy.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime
from pathlib import Path

import nbformat
import yaml
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
#: A fresh ``make book`` on the project's 2-core machine, in seconds (issue 19).
TARGET_S = 180.0


def chapters() -> list[Path]:
    """The notebooks of ``_toc.yml`` (root first), in the book's order."""
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text(encoding="utf-8"))
    files = [toc["root"]] + [c["file"] for c in toc.get("chapters", [])]
    return [ROOT / f"{f}.ipynb" for f in files if (ROOT / f"{f}.ipynb").is_file()]


def _seconds(start: str | None, end: str | None) -> float:
    if not start or not end:
        return 0.0
    parse = datetime.fromisoformat
    return (parse(end.replace("Z", "+00:00")) - parse(start.replace("Z", "+00:00"))).total_seconds()


def execute(path: Path, timeout: int = 900) -> dict:
    """Execute one chapter in memory; its wall time (kernel start included) and cell times."""
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(
        nb,
        timeout=timeout,
        kernel_name="python3",
        record_timing=True,
        resources={"metadata": {"path": str(path.parent)}},
    )
    t0 = time.perf_counter()
    client.execute()
    wall = time.perf_counter() - t0
    cells = []
    for i, cell in enumerate(nb.cells):
        ex = cell.get("metadata", {}).get("execution", {})
        sec = _seconds(ex.get("iopub.execute_input"), ex.get("shell.execute_reply"))
        if cell.cell_type == "code":
            first = next((ln for ln in cell.source.splitlines() if ln.strip()), "")
            cells.append({"cell": i, "seconds": sec, "first_line": first[:70]})
    return {"chapter": path.stem, "seconds": wall, "cells": cells}


def report(rows: list[dict], total: float, n_cells: int) -> dict:
    """Print the table and return it as data (shares and ratios)."""
    summed = sum(r["seconds"] for r in rows)
    print(f"{'chapter':22s} {'seconds':>8s} {'share':>7s}")
    for r in sorted(rows, key=lambda r: -r["seconds"]):
        r["share"] = r["seconds"] / summed if summed else 0.0
        print(f"{r['chapter']:22s} {r['seconds']:8.1f} {100 * r['share']:6.1f} %")
        for c in sorted(r["cells"], key=lambda c: -c["seconds"])[:n_cells]:
            print(f"{'':4s}cell {c['cell']:3d} {c['seconds']:7.1f} s  {c['first_line']}")
    ratio = total / TARGET_S
    print(f"{'total (wall)':22s} {total:8.1f}   = {ratio:.2f} x the {TARGET_S:g} s target")
    if abs(total - summed) > 1.0:
        print(f"{'sum of the chapters':22s} {summed:8.1f}")
    return {
        "machine": platform.platform(),
        "cpus": os.cpu_count(),
        "target_s": TARGET_S,
        "total_s": total,
        "ratio_to_target": ratio,
        "chapters": rows,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("notebooks", nargs="*", help="chapters to execute (default: the book's)")
    ap.add_argument("--cells", type=int, default=2, help="slowest cells shown per chapter")
    ap.add_argument("--jobs", type=int, default=1, help="chapters executed at once")
    ap.add_argument("--json", default=None, help="write the table to this JSON file")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        ap.error("--jobs must be >= 1")
    paths = [Path(p).resolve() for p in args.notebooks] or chapters()
    t0 = time.perf_counter()
    rows = []
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        for row in pool.map(execute, paths):
            print(f"  executed {row['chapter']} in {row['seconds']:.1f} s", flush=True)
            rows.append(row)
    out = report(rows, time.perf_counter() - t0, args.cells)
    out["jobs"] = args.jobs
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
