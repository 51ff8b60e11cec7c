"""Benchmark of the compiled engine (issue "one compiled engine"): times, ratios to the targets.

Measured in one run on this machine and reported as times, throughputs and ratios to the targets
(never as timed unit tests: the machines are shared and noisy).  Compile time is reported apart
from run time.  Usage (from the repository root)::

    python benchmarks/bench_core.py                 # everything (the Monte Carlo row ~1 min)
    python benchmarks/bench_core.py --quick         # fewer repetitions, Monte Carlo at 100 runs
    python benchmarks/bench_core.py --json benchmarks/last_core.json

Targets:
  one pipeline run (simulation, VFF-RLS, detector, isolation), after the first call   <= 1 ms
  1000 pipeline runs, 2 cores                                                         <= 0.3 s
  fdi-repro montecarlo --runs 1000 (15 scenarios x 1000 runs, every variant), 2 cores <= 20 s
  first call in a fresh process: cache warm / cold                                    <= 1 s / 15 s
  peak memory of that Monte Carlo                                                     <= 1 GB
  VFF-RLS throughput vs filterpy's per-step KalmanFilter, 2 cores                     >= 500x
  that Monte Carlo against its floor, measured in the same run                        <= 1.5x
    floor = (on-line rows the Monte Carlo runs) x (one row's on-line kernel time) / cores
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from fdi_repro.ident.arx import ARXOrder, regressor_matrix
from fdi_repro.ident.rls import ForgettingSchedule, rls
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes.paper.diagnosis import diagnose
from fdi_repro.studies.experiments import experiment_config, setup
from fdi_repro.studies.montecarlo import DEFAULT_SCENARIOS

ORDER = ARXOrder()
ROOT = Path(__file__).resolve().parents[1]


def best_of(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def pipeline(s, n_runs: int):
    rec = simulate(experiment_config("F1a", s.loop), list(range(n_runs)))
    return diagnose(rec, s.nominal, s.imx, s.diagnosis)


def filterpy_rate(n_samples: int = 3600) -> float:
    """Samples/s of the same VFF-RLS done per step with filterpy's KalmanFilter (the oracle)."""
    from filterpy.kalman import KalmanFilter

    rec = simulate(LoopConfig(), [0])
    Phi = regressor_matrix(rec.y[0], rec.r[0], ORDER)
    lam = ForgettingSchedule(Ts=rec.Ts).lam(np.arange(Phi.shape[0]))
    kf = KalmanFilter(dim_x=5, dim_z=1)
    kf.F, kf.Q, kf.R, kf.P = np.eye(5), np.zeros((5, 5)), np.eye(1), 1e3 * np.eye(5)
    t = time.perf_counter()
    for k in range(ORDER.start, n_samples):
        kf.alpha = 1.0 / np.sqrt(lam[k])
        kf.H = Phi[k][None, :]
        kf.predict()
        kf.update(rec.y[0, k])
    return (n_samples - ORDER.start) / (time.perf_counter() - t)


FIRST_CALL = """
import time
t0 = time.perf_counter()
from fdi_repro.studies.experiments import setup, run_experiments
t1 = time.perf_counter()
s = setup()
run_experiments(["F1a"], [7], s)
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def first_call(cache_dir: str) -> tuple[float, float]:
    """(import, first setup + diagnosis) seconds of a fresh process with this numba cache."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run(
        [sys.executable, "-c", FIRST_CALL], env=env, capture_output=True, text=True, check=True
    )
    imp, run = (float(x) for x in out.stdout.split())
    return imp, run


#: The nine variants of the issue that set the Monte Carlo target (the default set has grown
#: since: signal-PCA, settled arming and the structured scheme).
ISSUE_VARIANTS = ",".join(
    ("paper", "projection", "secant", "limit-mean", "limit-window", "limit-chi2")
    + ("no-feedback", "constant-forgetting", "t2+q")
)


def stages(s, n_runs: int) -> dict[str, float]:
    """Seconds of each stage of :func:`pipeline` for ``n_runs`` runs (best of 3, this thread
    count): the simulation, the on-line loop (VFF-RLS and detector) and the isolation pass."""
    from fdi_repro.isolate.influence_matrix import InfluenceMatrix
    from fdi_repro.schemes.paper.online import isolation_signals, online_arx

    cfg = experiment_config("F1a", s.loop)
    seeds = list(range(n_runs))
    rec = simulate(cfg, seeds)
    loop = online_arx(rec, s.nominal.pca, s.diagnosis, [s.nominal.limit], scores=True)
    imx = InfluenceMatrix(s.imx.Omega, s.imx.names, s.nominal.theta_nom)
    pca, d = s.nominal.pca, s.diagnosis
    return {
        "simulation": best_of(lambda: simulate(cfg, seeds), 3),
        "online": best_of(lambda: online_arx(rec, pca, d, [s.nominal.limit], scores=True), 3),
        "isolation": best_of(
            lambda: isolation_signals(loop.theta, loop.fd, loop.onset, imx, pca, d), 3
        ),
    }


def montecarlo(
    runs: int, cache_dir: str, variants: str | None = None
) -> tuple[float, float, float]:
    """(wall s of the command, its own elapsed s, peak RSS MB) of ``fdi-repro montecarlo``."""
    extra = f", '--variants', {variants!r}" if variants else ""
    with tempfile.TemporaryDirectory() as d:
        code = (
            "import resource, sys, time; from fdi_repro.cli import main; t = time.perf_counter(); "
            f"rc = main(['montecarlo', '--runs', '{runs}', '--out', {d!r}, '--quiet', "
            f"'--no-plots'{extra}]); print('WALL', time.perf_counter() - t); "
            "print('RSS', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss); sys.exit(rc)"
        )
        env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True, cwd=d
        )
        wall = float(next(x for x in out.stdout.splitlines() if x.startswith("WALL")).split()[1])
        rss = float(next(x for x in out.stdout.splitlines() if x.startswith("RSS")).split()[1])
        with open(Path(d) / "summary.json") as fh:
            elapsed = json.load(fh)["config"]["elapsed_s"]
    return wall, elapsed, rss / 1024.0


def online_rows_per_run(runs: int = 10) -> float:
    """On-line kernel rows the default Monte Carlo runs per run of a scenario (every scheme
    family, every stacked limit group): counted through the one entry of the kernel,
    :func:`fdi_repro._engine.online.run_online`, on a small in-process Monte Carlo."""
    from fdi_repro._engine import online
    from fdi_repro.studies import montecarlo as mc

    rows = [0]
    real = online.run_online

    def counting(y, r, orders, arm_runs, keep_from, law, detector, out):
        rows[0] += out.fd.shape[0]
        return real(y, r, orders, arm_runs, keep_from, law, detector, out)

    plan = mc.build_plan()
    online.run_online = counting
    try:
        mc.run_montecarlo(runs, plan=plan, workers=1)
    finally:
        online.run_online = real
    return rows[0] / (runs * len(plan.scenarios))


def one_row_seconds(s, n_runs: int = 500) -> float:
    """Seconds of the on-line kernel per row (one run, one limit group), on one thread."""
    from fdi_repro.schemes.paper.online import online_arx

    rec = simulate(experiment_config("F1a", s.loop), list(range(n_runs)))
    numba.set_num_threads(1)
    try:
        t = best_of(lambda: online_arx(rec, s.nominal.pca, s.diagnosis, [s.nominal.limit]), 3)
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    return t / n_runs


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", help="also write the figures to this JSON file")
    args = ap.parse_args()
    rep = 3 if args.quick else 7
    rows = []

    def row(name, value, unit, target, better="lower"):
        ratio = value / target if better == "lower" else target / value
        rows.append(
            {
                "measure": name,
                "value": value,
                "unit": unit,
                "target": target,
                "ratio_to_target": ratio,
                "met": bool(ratio <= 1.0),
            }
        )

    with tempfile.TemporaryDirectory() as cache:
        imp_c, cold = first_call(cache)
        imp_w, warm = first_call(cache)
        s = setup()
        pipeline(s, 2)  # compiled and cached in this process
        p1 = best_of(lambda: pipeline(s, 1), 5 * rep)
        p1000 = best_of(lambda: pipeline(s, 1000), max(2, rep // 2))
        numba.set_num_threads(1)
        p1000_1 = best_of(lambda: pipeline(s, 1000), max(2, rep // 2))
        st1 = stages(s, 1000)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        stn = stages(s, 1000)
        rec = simulate(LoopConfig(), list(range(1000)))
        Phi = regressor_matrix(rec.y, rec.r, ORDER)
        rls(Phi[:2], rec.y[:2], start=ORDER.start, Ts=rec.Ts)
        fp, t_rls = 0.0, np.inf
        for _ in range(3):  # interleaved: noise hits both alike
            fp = max(fp, filterpy_rate())
            t_rls = min(t_rls, best_of(lambda: rls(Phi, rec.y, start=ORDER.start, Ts=rec.Ts), 1))
        rate = 1000 * (rec.y.shape[1] - ORDER.start) / t_rls
        mc_runs = 100 if args.quick else 1000
        mc_wall, mc_elapsed, mc_rss = montecarlo(mc_runs, cache)
        mc9_wall, mc9_elapsed, _ = montecarlo(mc_runs, cache, ISSUE_VARIANTS)
        rows_per_run = online_rows_per_run()
        t_row = one_row_seconds(s)
        n_scen = len(DEFAULT_SCENARIOS)
        floor = rows_per_run * n_scen * mc_runs * t_row / (os.cpu_count() or 1)

    row("one pipeline run, after the first call", 1e3 * p1, "ms", 1.0)
    row(f"1000 pipeline runs, {numba.config.NUMBA_NUM_THREADS} threads", p1000, "s", 0.3)
    row("first call, fresh process, cache warm (setup + 1 run)", warm, "s", 1.0)
    row("first call, fresh process, cache cold (compile + run)", cold, "s", 15.0)
    row(
        f"fdi-repro montecarlo --runs {mc_runs} (15 x {mc_runs} runs, every variant)",
        mc_wall * (1000 / mc_runs),
        "s",
        20.0,
    )
    row(
        f"the same with the issue's nine variants ({mc_runs} runs/scenario)",
        mc9_wall * (1000 / mc_runs),
        "s",
        20.0,
    )
    row(f"peak memory of that Monte Carlo ({mc_runs} runs/scenario)", mc_rss, "MB", 1024.0)
    row("VFF-RLS batched / filterpy per-step (x)", rate / fp, "x", 500.0, better="higher")
    row(
        f"that Monte Carlo's runs / its floor ({rows_per_run:.1f} on-line rows a run)",
        mc_elapsed / floor,
        "x",
        1.5,
    )

    print(
        f"machine: {os.cpu_count()} cores, numba threads {numba.config.NUMBA_NUM_THREADS}, "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    print(
        f"1000 runs on 1 thread: {p1000_1:.3f} s (speed-up with all threads "
        f"{p1000_1 / p1000:.2f}x); import of the package {imp_w:.2f} s (cold {imp_c:.2f} s)"
    )
    for name in st1:
        print(
            f"1000 runs, {name}: {st1[name]:.3f} s on 1 thread, {stn[name]:.3f} s on "
            f"{numba.config.NUMBA_NUM_THREADS} ({1e3 * st1[name] / 1000:.3f} ms a run)"
        )
    print(
        f"filterpy per-step VFF-RLS: {fp:,.0f} samples/s; compiled VFF-RLS (1000 runs): "
        f"{rate:,.0f} samples/s"
    )
    print(
        f"Monte Carlo: command {mc_wall:.1f} s, of which the runs {mc_elapsed:.1f} s "
        f"(the rest: off-line set-up and writing); row scaled to 1000 runs when --quick"
    )
    print(
        f"Monte Carlo floor: {rows_per_run:.1f} on-line rows per run x {n_scen} scenarios x "
        f"{mc_runs} runs x {1e3 * t_row:.3f} ms a row / {os.cpu_count()} cores = {floor:.1f} s "
        f"against its runs' {mc_elapsed:.1f} s"
    )
    print(f"{'measure':62s} {'value':>9s} {'unit':>4s} {'target':>7s} {'ratio':>6s}  met")
    for r in rows:
        print(
            f"{r['measure']:62s} {r['value']:9.3f} {r['unit']:>4s} {r['target']:7.1f} "
            f"{r['ratio_to_target']:6.2f}  {'yes' if r['met'] else 'NO'}"
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(
                {
                    "rows": rows,
                    "filterpy_samples_per_s": fp,
                    "compiled_samples_per_s": rate,
                    "pipeline_1000_one_thread_s": p1000_1,
                    "montecarlo_command_s": mc_wall,
                    "montecarlo_runs_s": mc_elapsed,
                    "montecarlo_runs_per_scenario": mc_runs,
                    "montecarlo_issue_variants_command_s": mc9_wall,
                    "stages_1000_one_thread_s": st1,
                    "stages_1000_all_threads_s": stn,
                    "cold_first_call_s": cold,
                    "warm_first_call_s": warm,
                    "load_average": os.getloadavg()[0],
                    "montecarlo_online_rows_per_run": rows_per_run,
                    "online_row_s": t_row,
                    "montecarlo_floor_s": floor,
                },
                fh,
                indent=2,
            )


if __name__ == "__main__":
    main()
