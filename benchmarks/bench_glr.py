"""On-line cost of the GLR scheme (issue 18) against the paper's scheme, on the same records.

Both schemes diagnose the same simulated runs (the simulation is not timed); each is timed
``--repeat`` times, interleaved, and the best time is kept (the machine is shared).  The GLR
scheme's kernels are warmed up first (numba compiles on the first call and caches).  The
issue-18 target is a ratio of at most 3 per run.

Scenarios: fault-free runs (monitoring only), abrupt R and Kp faults (a held label after a few
decisions), a fault without a signature (``unknown``: repeated fits, none held) and a 300-s R
drift (sliding windows).

Usage::

    .venv/bin/python benchmarks/bench_glr.py [--runs 50] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes.glr.model import fit_glr
from fdi_repro.schemes.glr.schedule import run_glr
from fdi_repro.schemes.paper.diagnosis import run_paper
from fdi_repro.studies.experiments import setup
from fdi_repro.studies.montecarlo import parse_scenario, run_seed

SCENARIOS = ("nominal", "R*1.5", "Kp*0.6", "J*1.5", "R*1.5@600~300")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=50)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args(argv)
    loop = LoopConfig()
    s = setup(loop)
    model = fit_glr(simulate(loop, [s.diagnosis.training_seed]), loop)
    seeds = [run_seed(7, i) for i in range(a.runs)]
    print(f"{a.runs} runs x {loop.n_samples} samples per scenario; best of {a.repeat}, interleaved")
    for name in SCENARIOS:
        rec = simulate(parse_scenario(name).config(loop), seeds)
        run_glr(rec.run(0), model)  # compile / load the kernels
        best = {"paper": float("inf"), "glr": float("inf")}
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            run_paper(rec, s.nominal, s.imx, s.diagnosis)
            best["paper"] = min(best["paper"], time.perf_counter() - t0)
            t0 = time.perf_counter()
            run_glr(rec, model)
            best["glr"] = min(best["glr"], time.perf_counter() - t0)
        per = {k: 1e3 * v / a.runs for k, v in best.items()}
        print(
            f"{name:>14}: paper {per['paper']:.2f} ms/run, glr {per['glr']:.2f} ms/run, "
            f"ratio {best['glr'] / best['paper']:.2f} (target <= 3)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
