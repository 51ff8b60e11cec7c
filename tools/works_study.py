"""Run the studies of the ``works`` chapter once and store their results in ``book/data/``.

The chapter needs 1000 runs of 15 scenarios diagnosed by three schemes, an ablation of the
structured scheme (200 runs of eight scenarios by eight schemes) and a noise table (100 runs of
five scenarios at three sensor-noise levels): about a minute and a half of simulation on the
project's two-core machine, too much for every build of the book.  This script runs them and
writes

* ``book/data/works_runs.npz``: the per-run columns the chapter's figures read (detection
  delays, time to a held isolation), :func:`fdi_repro.studies.stored.save_runs`;
* ``book/data/works_summary.json.gz``: the summary of those runs
  (:func:`fdi_repro.studies.summary.summarize_table`, every number of the chapter's tables);
* ``book/data/works_ablation.json``: :func:`fdi_repro.studies.evaluation.evaluate_scenario` of
  the structured scheme and each of its ablations
  (:data:`fdi_repro.schemes.structured.ABLATIONS`) on the chapter's ablation scenarios;
* ``book/data/works_noise.json``: the same for the structured scheme at 1, 10 and 100 times the
  paper's sensor-noise variance (each level's scheme fitted on a training run at that noise).

Each evaluation keeps, beside its summary, the per-run decisions of its first :data:`HEAD`
runs (the final isolation code, the first alarm after the fault, the final magnitude): what
``tests/test_works_stored.py`` recomputes.  Results depend only on the seeds (never on the
workers), so a rerun writes the same numbers (all but the summary's recorded ``elapsed_s``).
Usage, from the repository root::

    python tools/works_study.py               # everything (about 2 minutes on 2 cores)
    python tools/works_study.py --only ablation
"""

from __future__ import annotations

import argparse
import gzip
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from fdi_repro.loop.scenarios import FAULT_TIME, parse_scenario, run_seed
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes import registry
from fdi_repro.schemes.structured import ABLATIONS
from fdi_repro.studies import experiments as ex
from fdi_repro.studies import montecarlo as mc
from fdi_repro.studies import summary as mcsummary
from fdi_repro.studies.evaluation import evaluate_scenario
from fdi_repro.studies.stored import save_runs

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "book" / "data"
RUNS_FILE = DATA / "works_runs.npz"
SUMMARY_FILE = DATA / "works_summary.json.gz"
ABLATION_FILE = DATA / "works_ablation.json"
NOISE_FILE = DATA / "works_noise.json"

#: Runs per scenario of the chapter's Monte Carlo, and its schemes.
N_RUNS = 1000
VARIANTS = ("paper", "settled-arming", "structured")
#: Per-run columns the chapter's figures read (beside ``stored.BASE_COLUMNS``).
COLUMNS = ("detection_delay_s", "held_isolation_s")
#: The ablation: runs per scenario, scenarios, schemes.
AB_RUNS = 200
AB_SCENARIOS = (
    "nominal",
    "R*0.5",
    "R*0.9",
    "R*1.5",
    "Kp*0.5",
    "Kp*1.5",
    "J*1.5",
    "sensor_gain*0.9",
)
AB_SCHEMES = ("structured", *ABLATIONS)
#: The noise table: runs per scenario, noise levels (times the paper's 1e-7), scenarios, and the
#: seed of each level's training run.
NOISE_RUNS = 100
NOISE_LEVELS = (1, 10, 100)
NOISE_SCENARIOS = ("nominal", "R*1.5", "R*0.9", "Kp*1.5", "J*1.5")
NOISE_TRAINING_SEED = 20051
#: Seed of the runs (run i has the seed run_seed(SEED, i), as in the Monte Carlo).
SEED = ex.DEFAULT_SEED
#: Runs of each evaluation whose per-run decisions are stored.
HEAD = 4


def _jsonable(x: Any) -> Any:
    """Plain JSON types (NaN as None) of an evaluation's nested dictionary."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return None if not math.isfinite(float(x)) else float(x)
    return x


def fault_of(name: str) -> tuple[str | None, float]:
    """``(parameter, factor)`` of a scenario's single fault, ``(None, 1.0)`` without one."""
    f = parse_scenario(name).single
    return (f.parameter, f.factor) if f else (None, 1.0)


def steps(loop: LoopConfig, arm_s: float) -> tuple[int, int]:
    """The fault step of the Monte Carlo and the arming step of the structured scheme."""
    kf = int(math.ceil(FAULT_TIME / loop.Ts - 1e-9))  # as MonteCarloPlan.fault_step
    return kf, int(round(arm_s / loop.Ts))


def head(res: Any, kf: int, n: int = HEAD) -> dict[str, list]:
    """Per-run decisions of the first ``n`` runs of a scheme result."""
    onset = np.asarray(res.onset)[:n, kf:]
    first = np.where(onset.any(axis=1), np.argmax(onset, axis=1) + kf, -1)
    return {
        "fi_end": np.asarray(res.fi)[:n, -1].tolist(),
        "first_onset_after_fault": first.tolist(),
        "magnitude_end": _jsonable(np.asarray(res.magnitude)[:n, -1]),
    }


def evaluate(
    schemes: list, models: dict, loop: LoopConfig, name: str, n_runs: int, kf: int, arm: int
) -> dict[str, dict]:
    """Evaluation (with its head) of every scheme on ``n_runs`` runs of scenario ``name``."""
    rec = simulate(parse_scenario(name).config(loop), [run_seed(SEED, i) for i in range(n_runs)])
    out = {}
    for sch in schemes:
        res = sch.run(rec, models[sch.name])
        e = evaluate_scenario(res, *fault_of(name), kf, arm)
        out[sch.name] = _jsonable(e) | {"head": head(res, kf)}
    return out


def main_montecarlo() -> None:
    t0 = time.perf_counter()
    plan = mc.build_plan(variants=list(VARIANTS), roc=False)
    result = mc.run_montecarlo(N_RUNS, plan=plan)
    summary = mcsummary.summarize_table(result)
    save_runs(result, RUNS_FILE, COLUMNS)
    with gzip.open(SUMMARY_FILE, "wt", encoding="utf-8") as fh:
        json.dump(summary, fh)
    print(f"Monte Carlo: {time.perf_counter() - t0:.0f} s -> {RUNS_FILE.name}, {SUMMARY_FILE.name}")


def ablation() -> None:
    t0 = time.perf_counter()
    loop = LoopConfig()
    train = simulate(loop, [ex.setup().diagnosis.training_seed])
    schemes = registry.resolve(list(AB_SCHEMES))
    models = mc.fit_models(schemes, train, loop)
    kf, arm = steps(loop, models["structured"].config.arm)
    by_scenario = {nm: evaluate(schemes, models, loop, nm, AB_RUNS, kf, arm) for nm in AB_SCENARIOS}
    out = {
        "runs": AB_RUNS,
        "seed": SEED,
        "head_runs": HEAD,
        "fault_step": kf,
        "arm_step": arm,
        "scenarios": list(AB_SCENARIOS),
        "schemes": {v: ABLATIONS.get(v, "all ingredients") for v in AB_SCHEMES},
        "results": {v: {nm: by_scenario[nm][v] for nm in AB_SCENARIOS} for v in AB_SCHEMES},
    }
    ABLATION_FILE.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    print(f"ablation: {time.perf_counter() - t0:.0f} s -> {ABLATION_FILE.name}")


def noise_level(
    k_noise: int, scenarios: tuple[str, ...] = NOISE_SCENARIOS, n_runs: int = NOISE_RUNS
) -> dict[str, dict]:
    """The structured scheme at ``k_noise`` times the paper's sensor-noise variance."""
    lp = LoopConfig(noise_var=LoopConfig().noise_var * k_noise)
    structured = registry.get("structured")
    mdl = structured.fit(simulate(lp, [NOISE_TRAINING_SEED]), lp)
    kf, arm = steps(lp, mdl.config.arm)
    return {
        nm: evaluate([structured], {"structured": mdl}, lp, nm, n_runs, kf, arm)["structured"]
        for nm in scenarios
    }


def noise() -> None:
    t0 = time.perf_counter()
    out = {
        "runs": NOISE_RUNS,
        "seed": SEED,
        "head_runs": HEAD,
        "training_seed": NOISE_TRAINING_SEED,
        "scenarios": list(NOISE_SCENARIOS),
        "levels": [{"noise_factor": k, "scenarios": noise_level(k)} for k in NOISE_LEVELS],
    }
    NOISE_FILE.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    print(f"noise table: {time.perf_counter() - t0:.0f} s -> {NOISE_FILE.name}")


PARTS = {"montecarlo": main_montecarlo, "ablation": ablation, "noise": noise}


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--only", choices=sorted(PARTS), action="append", help="run only this part (repeatable)"
    )
    args = ap.parse_args(argv)
    DATA.mkdir(parents=True, exist_ok=True)
    for name in args.only or list(PARTS):
        PARTS[name]()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
