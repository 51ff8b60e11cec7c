"""Issue 10: the paper's scheme, the structured scheme and their ablations on the same seeds.

Every scenario of the Monte Carlo (``fdi_repro.studies.montecarlo.DEFAULT_SCENARIOS``: no fault, R
and Kp at x0.5 ... x1.5, J x1.5, sensor gain x0.9) is simulated ``--runs`` times with the seeds of
``fdi-repro montecarlo`` (run ``i`` uses ``run_seed(seed, i)``, common random numbers), and
every selected variant diagnoses the very same records.  The measures are those of the issue's
targets table (``fdi_repro.studies.evaluation``), each fraction with its 95 % Wilson interval.

Writes ``<out>/tables.json`` (every number) and ``<out>/tables.md`` (the targets table, the
per-scenario tables and the ablation), and prints the markdown.

Usage::

    .venv/bin/python benchmarks/diagnosis_tables.py --runs 1000 --out diag-1000
    .venv/bin/python benchmarks/diagnosis_tables.py --runs 200 --variants paper structured \
        structured-nearest --out diag-screen
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from fdi_repro.isolate.influence_matrix import InfluenceMatrix
from fdi_repro.isolate.signatures import learn_family
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes.mahalanobis import run_paper_mahalanobis
from fdi_repro.schemes.paper.diagnosis import run_paper
from fdi_repro.schemes.settled import run_paper_settled
from fdi_repro.schemes.structured import (
    StructuredConfig,
    ablation_models,
    fit_structured,
    run_structured,
)
from fdi_repro.studies.evaluation import evaluate_scenario
from fdi_repro.studies.experiments import DEFAULT_SEED, FAULT_TIME, setup
from fdi_repro.studies.montecarlo import DEFAULT_SCENARIOS, run_seed

VARIANTS = {
    "paper": "the paper's scheme (VFF-RLS, window PCA T2, minimum angle)",
    "paper+settled-arming": "paper, armed per run when its estimator has settled",
    "paper+mahalanobis": "paper detection, Mahalanobis GLR isolation of Delta theta(k) "
    "(not yet / unknown states), central templates",
    "paper+mahalanobis-secant": "as above with the secant (x1.5) templates",
    "structured": "plant OE residual + controller parity, CUSUM, switched multi-size R "
    "templates, goodness-of-fit unknown",
    "structured-no-controller": "structured without the controller parity residual",
    "structured-no-plant": "structured without the plant OE residual",
    "structured-nearest": "structured, name the fitted template whatever the fit (no unknown)",
    "structured-naive-start": "structured, switched template without the learned first step",
    "structured-linear-template": "structured, one derivative at the nominal point instead of "
    "the multi-size family",
    "structured-no-wait": "structured, first decision one sample after the onset",
    "structured-no-tolerance": "structured, goodness of fit without the model tolerance",
}
TARGET_SCEN = ("R*0.5", "R*0.75", "R*1.25", "R*1.5", "Kp*0.5", "Kp*0.75", "Kp*1.25", "Kp*1.5")
SMALL_SCEN = ("R*0.9", "R*1.1", "Kp*0.9", "Kp*1.1")
UNKNOWN_SCEN = ("J*1.5", "sensor_gain*0.9")


def build(variants, loop):
    s = setup(loop)
    sec = s.influence.secant["1.5"]
    secant = InfluenceMatrix(sec.Omega, sec.names, s.nominal.theta_nom)
    train = simulate(loop.nominal(), [s.diagnosis.training_seed])
    needs = [v for v in variants if v.startswith("structured")]
    models = {}
    if needs:
        fam = learn_family(loop, "R")
        base = fit_structured(train, loop, StructuredConfig(), family=fam)
        models = {"structured": base, **ablation_models(base)}
    runners = {
        "paper": lambda rec: run_paper(rec, s.nominal, s.imx, s.diagnosis),
        "paper+settled-arming": lambda rec: run_paper_settled(rec, s.nominal, s.imx, s.diagnosis),
        "paper+mahalanobis": lambda rec: run_paper_mahalanobis(rec, s.nominal, s.imx, s.diagnosis),
        "paper+mahalanobis-secant": lambda rec: run_paper_mahalanobis(
            rec, s.nominal, secant, s.diagnosis, scheme="paper+mahalanobis-secant"
        ),
    }
    for v, m in models.items():
        runners[v] = (lambda mm, vv: lambda rec: run_structured(rec, mm, scheme=vv))(m, v)
    info = {"t2_limit": float(s.nominal.limit)}
    if needs:
        info.update(
            oe_theta=models["structured"].oe.theta.tolist(),
            oe_sigma=models["structured"].oe.sigma,
            controller={
                "Kp": models["structured"].controller.Kp,
                "ki": models["structured"].controller.ki,
                "sigma": models["structured"].controller.sigma,
            },
            family_validation=models["structured"].family.validation,
            decision_delay_samples=models["structured"].decision_delay,
            cusum_threshold=models["structured"].config.threshold,
        )
    return {v: runners[v] for v in variants}, info


def _merge(a, b):
    """Concatenate two SchemeResults' arrays (chunks of one scenario)."""
    if a is None:
        return b
    return replace(
        a,
        fd=np.concatenate([a.fd, b.fd]),
        onset=np.concatenate([a.onset, b.onset]),
        fi=np.concatenate([a.fi, b.fi]),
        magnitude=np.concatenate([a.magnitude, b.magnitude]),
        cost_s=a.cost_s + b.cost_s,
    )


def run(
    n_runs,
    variants,
    scenarios=DEFAULT_SCENARIOS,
    seed=DEFAULT_SEED,
    chunk=250,
    loop=LoopConfig(),
    progress=True,
):
    runners, info = build(variants, loop)
    Ts = loop.Ts
    kf = int(math.ceil(FAULT_TIME / Ts - 1e-9))
    arm = int(round(40.0 / Ts))
    out = {
        "config": {
            "runs_per_scenario": n_runs,
            "seed": seed,
            "variants": list(variants),
            "scenarios": [s.name for s in scenarios],
            "fault_time_s": FAULT_TIME,
            "arm_s": 40.0,
            "horizon_s": 120.0,
        },
        "setup": info,
        "results": {v: {} for v in variants},
        "cost_s": {v: 0.0 for v in variants},
        "sim_s": 0.0,
    }
    t_all = time.perf_counter()
    for sc in scenarios:
        acc = {v: None for v in variants}
        for a in range(0, n_runs, chunk):
            idx = range(a, min(a + chunk, n_runs))
            t0 = time.perf_counter()
            rec = simulate(sc.config(loop), [run_seed(seed, i) for i in idx])
            out["sim_s"] += time.perf_counter() - t0
            for v, f in runners.items():
                acc[v] = _merge(acc[v], f(rec))
            del rec
        f = sc.single  # one step of one parameter, or None (nominal)
        par, fac = (f.parameter, f.factor) if f else (None, 1.0)
        for v in variants:
            res = acc[v]
            out["cost_s"][v] += res.cost_s
            out["results"][v][sc.name] = evaluate_scenario(res, par, fac, kf, arm)
        if progress:
            print(
                f"  {sc.name}: done ({time.perf_counter() - t_all:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
    total_runs = n_runs * len(scenarios)
    out["cost_ms_per_run"] = {v: 1e3 * c / total_runs for v, c in out["cost_s"].items()}
    if "paper" in variants:
        out["cost_ratio_to_paper"] = {
            v: out["cost_s"][v] / out["cost_s"]["paper"] for v in variants
        }
    return out


# ----------------------------------------------------------------------------- tables
def _f(d):
    if d is None:
        return "–"
    return f"{100 * d['value']:.1f} % [{100 * d['low']:.1f}, {100 * d['high']:.1f}]"


def _complement(d):
    """The fraction ``1 - p`` of a Wilson-interval dict ``{value, low, high}`` (bounds swap)."""
    return {**d, "value": 1 - d["value"], "low": 1 - d["high"], "high": 1 - d["low"]}


def _inf(x):
    return math.inf if x is None else x


def _t(x):
    return "∞" if x is None or (isinstance(x, float) and math.isinf(x)) else f"{x:.1f}"


def targets_table(out, variant):
    R = out["results"][variant]
    rows = []
    if "nominal" in R:
        fa = R["nominal"]["false_alarms"]
        lo, hi = fa["per_hour_ci"]
        rows.append(
            (
                "false alarms per hour / fault-free runs with any",
                f"{fa['per_hour']:.3f} [{lo:.3f}, {hi:.3f}] / {_f(fa['fraction_runs'])}",
                "≤ 0.5 / ≤ 2 %",
            )
        )
    tsc = [s for s in TARGET_SCEN if s in R]
    if tsc:
        worst = min(tsc, key=lambda s: R[s]["detected_within"]["value"])
        rows.append(
            (
                "R, Kp ±25/50 %: detected within 120 s (worst scenario)",
                f"{_f(R[worst]['detected_within'])} ({worst})",
                "≥ 99 %",
            )
        )
        worst = min(tsc, key=lambda s: R[s]["correct_after_detection"]["value"])
        rows.append(
            (
                "same: parameter and sign correct 120 s after detection (worst)",
                f"{_f(R[worst]['correct_after_detection'])} ({worst})",
                "≥ 95 %",
            )
        )
        worst = max(tsc, key=lambda s: _inf(R[s]["median_time_to_held_isolation_s"]))
        rows.append(
            (
                "same: median time fault → correct held isolation [s] (worst)",
                f"{_t(R[worst]['median_time_to_held_isolation_s'])} ({worst})",
                "≤ 30 s",
            )
        )
    for s in SMALL_SCEN:
        if s in R:
            rows.append(
                (
                    f"{s}: detected within 120 s / correct 120 s after detection",
                    f"{_f(R[s]['detected_within'])} / {_f(R[s].get('correct_after_detection'))}",
                    "report, beat the paper",
                )
            )
    for s in UNKNOWN_SCEN:
        if s in R:
            rows.append(
                (
                    f"{s}: declared unknown 120 s after detection / never named R or Kp",
                    f"{_f(R[s]['unknown_declared'])} / " + _f(_complement(R[s]["named_template"])),
                    "≥ 80 %",
                )
            )
    if "cost_ratio_to_paper" in out:
        rows.append(
            (
                "on-line cost vs the paper's scheme (wall clock, same records)",
                f"{out['cost_ratio_to_paper'][variant]:.2f}× "
                f"({out['cost_ms_per_run'][variant]:.2f} ms per 1200 s run)",
                "≤ 3×",
            )
        )
    lines = [
        f"### {variant}: targets ({out['config']['runs_per_scenario']} runs per scenario)",
        "",
        "| measure | measured (95 % Wilson interval) | target |",
        "|---|---|---|",
    ]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines)


def scenario_table(out, variant):
    R = out["results"][variant]
    lines = [
        f"### {variant}: per scenario",
        "",
        "| scenario | detected ≤ 120 s | median delay [s] | correct 120 s after det. | "
        "unknown 120 s after det. | named R/Kp ever | held | median t_held [s] | "
        "labels 120 s after det. |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, e in R.items():
        if "detected_within" not in e:
            fa = e["false_alarms"]
            lines.append(
                f"| {name} | false alarms {fa['per_hour']:.3f}/h, runs with any "
                f"{_f(fa['fraction_runs'])} | | | | | | | |"
            )
            continue
        lab = ", ".join(f"{k} {v}" for k, v in sorted(e["labels_after_detection"].items()))
        lines.append(
            f"| {name} | {_f(e['detected_within'])} | "
            f"{_t(e['detection_delay_s']['median'])} | {_f(e.get('correct_after_detection'))} | "
            f"{_f(e['unknown_declared'])} | {_f(e['named_template'])} | "
            f"{_f(e.get('held'))} | {_t(e.get('median_time_to_held_isolation_s'))} | {lab} |"
        )
    return "\n".join(lines)


def ablation_table(out):
    vs = out["config"]["variants"]
    cols = [
        (
            "FA/h",
            lambda R: f"{R['nominal']['false_alarms']['per_hour']:.2f}" if "nominal" in R else "–",
        ),
        (
            "FA runs",
            lambda R: (
                f"{100 * R['nominal']['false_alarms']['fraction_runs']['value']:.1f} %"
                if "nominal" in R
                else "–"
            ),
        ),
    ]
    for s in TARGET_SCEN + SMALL_SCEN:
        cols.append(
            (
                f"{s} correct",
                (
                    lambda ss: (
                        lambda R: (
                            f"{100 * R[ss]['correct_after_detection']['value']:.1f} %"
                            if ss in R
                            else "–"
                        )
                    )
                )(s),
            )
        )
    for s in UNKNOWN_SCEN:
        cols.append(
            (
                f"{s} unknown",
                (
                    lambda ss: (
                        lambda R: (
                            f"{100 * R[ss]['unknown_declared']['value']:.1f} %" if ss in R else "–"
                        )
                    )
                )(s),
            )
        )
        cols.append(
            (
                f"{s} named ever",
                (
                    lambda ss: (
                        lambda R: (
                            f"{100 * R[ss]['named_template']['value']:.1f} %" if ss in R else "–"
                        )
                    )
                )(s),
            )
        )
    cols.append(
        (
            "worst median t_held [s]",
            lambda R: _t(
                max(
                    (
                        _inf(R[s].get("median_time_to_held_isolation_s"))
                        for s in TARGET_SCEN
                        if s in R
                    ),
                    default=None,
                )
            ),
        )
    )
    for s in ("R*0.5", "R*1.5"):
        cols.append(
            (
                f"{s} Δγ* median",
                (
                    lambda ss: (
                        lambda R: (
                            f"{R[ss]['magnitude_median']:+.3f}"
                            if ss in R and R[ss].get("magnitude_median") is not None
                            else "–"
                        )
                    )
                )(s),
            )
        )
    lines = [
        "### Ablation: detection and isolation 120 s after detection, same records",
        "",
        "| variant | " + " | ".join(c for c, _ in cols) + " | cost ×paper |",
        "|---|" + "---|" * (len(cols) + 1),
    ]
    for v in vs:
        R = out["results"][v]
        ratio = out.get("cost_ratio_to_paper", {}).get(v)
        lines.append(
            f"| {v} | "
            + " | ".join(f(R) for _, f in cols)
            + f" | {'–' if ratio is None else f'{ratio:.2f}'} |"
        )
    return "\n".join(lines)


def markdown(out):
    parts = [
        f"# Diagnosis tables ({out['config']['runs_per_scenario']} runs per scenario, "
        f"seed {out['config']['seed']})",
        "",
    ]
    for v in out["config"]["variants"]:
        if v in ("paper", "structured"):
            parts += [targets_table(out, v), "", scenario_table(out, v), ""]
    parts += [
        ablation_table(out),
        "",
        "Variants: " + "; ".join(f"`{v}`: {VARIANTS[v]}" for v in out["config"]["variants"]),
    ]
    return "\n".join(parts)


def _clean(o):
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, (np.floating, float)):
        return None if not math.isfinite(float(o)) else float(o)
    if isinstance(o, np.integer):
        return int(o)
    return o


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=200)
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    p.add_argument("--scenarios", nargs="+", default=None)
    p.add_argument("--seed", type=int, default=DEFAULT_SEED)
    p.add_argument("--chunk", type=int, default=250)
    p.add_argument("--out", default="diag-tables")
    a = p.parse_args(argv)
    scen = DEFAULT_SCENARIOS
    if a.scenarios:
        scen = tuple(s for s in DEFAULT_SCENARIOS if s.name in a.scenarios)
    out = run(a.runs, a.variants, scen, a.seed, a.chunk)
    d = Path(a.out)
    d.mkdir(parents=True, exist_ok=True)
    (d / "tables.json").write_text(json.dumps(_clean(out), indent=1, allow_nan=False))
    md = markdown(out)
    (d / "tables.md").write_text(md)
    print(md)
    print(
        f"\nsimulation {out['sim_s']:.0f} s; diagnosis "
        + ", ".join(f"{v} {c:.1f} s" for v, c in out["cost_s"].items()),
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
