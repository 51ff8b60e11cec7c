"""On-line cost of the structured scheme against the paper's scheme, on the same records.

Both schemes diagnose the same simulated runs (the simulation is not timed); each is timed
``--repeat`` times, interleaved, and the best time is kept (the machine is shared).  The
structured scheme's compiled kernels are warmed up first (numba compiles on the first call
and caches).  The target of issue 10 is a ratio of at most 3.

Scenarios: fault-free runs (monitoring only: no isolation work) and R x1.5 runs (an alarm and
its isolation in every run).

Usage::

    .venv/bin/python benchmarks/bench_schemes.py [--runs 250] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

from fdi_repro.isolate.signatures import learn_family
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes.paper.diagnosis import run_paper
from fdi_repro.schemes.structured import fit_structured, run_structured
from fdi_repro.studies.experiments import setup
from fdi_repro.studies.montecarlo import parse_scenario, run_seed


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=250)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args(argv)
    loop = LoopConfig()
    s = setup(loop)
    model = fit_structured(
        simulate(loop, [s.diagnosis.training_seed]), loop, family=learn_family(loop, "R")
    )
    seeds = [run_seed(7, i) for i in range(a.runs)]
    K = loop.n_samples
    print(f"{a.runs} runs x {K} samples per scenario; best of {a.repeat}, interleaved")
    for name in ("nominal", "R*1.5"):
        rec = simulate(parse_scenario(name).config(loop), seeds)
        run_structured(rec.run(0), model)  # compile / load the kernels
        best = {"paper": float("inf"), "structured": float("inf")}
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            run_paper(rec, s.nominal, s.imx, s.diagnosis)
            best["paper"] = min(best["paper"], time.perf_counter() - t0)
            t0 = time.perf_counter()
            run_structured(rec, model)
            best["structured"] = min(best["structured"], time.perf_counter() - t0)
        per = {k: 1e6 * v / (a.runs * K) for k, v in best.items()}
        print(
            f"{name:>8}: paper {per['paper']:.3f} us/sample, structured "
            f"{per['structured']:.3f} us/sample, ratio {best['structured'] / best['paper']:.2f} "
            f"(target <= 3)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
