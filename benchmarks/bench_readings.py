"""Benchmark of the readings search (issue "settle the isolation"): times and ratios to targets.

Measured in one run on this machine (shared, noisy), never as a timed unit test.  Usage (from the
repository root)::

    python benchmarks/bench_readings.py              # the chapter's design and the cost per reading
    python benchmarks/bench_readings.py --full       # also the full search (3-7 minutes)
    python benchmarks/bench_readings.py --json benchmarks/last_readings.json

Targets:
  the full search (every axis, 50 seeds per reading, fdi-repro readings --seeds 50) <= 10 min
  the chapter's executed design (the five isolation axes, 50 seeds, validated)       <= 60 s
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from fdi_repro.studies.readingrunner import Runner
from fdi_repro.studies.readings import Reading
from fdi_repro.studies.readingsearch import search

TARGETS = {"full_search_s": 600.0, "chapter_design_s": 60.0}


def _row(name: str, seconds: float, target: float | None = None) -> dict:
    ratio = None if target is None else seconds / target
    txt = f"{name:44s} {seconds:8.2f} s"
    if ratio is not None:
        txt += f"   {ratio:5.2f} x target ({target:g} s)"
    print(txt, flush=True)
    return {"seconds": seconds, "target_s": target, "ratio": ratio}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--full", action="store_true", help="also run the full search")
    ap.add_argument("--json", default=None, help="write the rows to this JSON file")
    args = ap.parse_args(argv)
    out = {"machine": platform.platform(), "rows": {}}
    rows = out["rows"]
    # warm the compiled kernels and the caches of a first reading
    runner = Runner(range(50))
    runner.evaluate(Reading.of())
    t = time.perf_counter()
    for infl in ("central", "secant-0.5", "asymptotic"):
        for space in ("theta", "scaled", "scores"):
            runner.evaluate(Reading.of(influence=infl, isolation_space=space))
    rows["isolation_reading_s"] = _row(
        "one reading differing in its isolation only", (time.perf_counter() - t) / 9
    )
    t = time.perf_counter()
    for thr in ("paper-F-only", "eq7"):
        for rel in ("5", "30"):
            runner.evaluate(Reading.of(threshold=thr, release=rel))
    rows["detection_reading_s"] = _row(
        "one reading with its own on-line loop", (time.perf_counter() - t) / 4
    )
    t = time.perf_counter()
    for d in ("4", "6"):
        runner.evaluate(Reading.of(delay=d))
    rows["loop_reading_s"] = _row(
        "one reading with its own loop and off-line model", (time.perf_counter() - t) / 2
    )
    t = time.perf_counter()
    search(
        range(50),
        ["influence", "isolation_space", "deviation", "isolate", "theta_nom"],
        progress=False,
    )
    rows["chapter_design_s"] = _row(
        "the chapter's design", time.perf_counter() - t, TARGETS["chapter_design_s"]
    )
    if args.full:
        t = time.perf_counter()
        res = search(range(50), progress=False)
        rows["full_search_s"] = _row(
            f"the full search ({len(res.results)} readings)",
            time.perf_counter() - t,
            TARGETS["full_search_s"],
        )
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
