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

Every scheme comes from the registry (``fdi_repro.schemes.registry``; ``--plugin MODULE`` adds
the schemes a module registers), fitted by ``fdi_repro.studies.montecarlo.fit_models`` on the
paper's training run, and runs alone on each chunk (its own on-line cost).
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

from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes.paper.config import DiagnosisConfig
from fdi_repro.schemes.paper.models import PaperModel
from fdi_repro.schemes.registry import load_plugin, names, resolve
from fdi_repro.schemes.structured import StructuredModel
from fdi_repro.studies.evaluation import evaluate_scenario
from fdi_repro.studies.experiments import DEFAULT_SEED, FAULT_TIME
from fdi_repro.studies.montecarlo import DEFAULT_SCENARIOS, fit_models, run_seed

#: The schemes of the issue's tables (registry names): the paper's, its settled arming and
#: Mahalanobis isolation, the structured scheme and its ablations.
DEFAULT = (
    "paper",
    "settled-arming",
    "mahalanobis",
    "mahalanobis-secant",
    "structured",
    "structured-no-controller",
    "structured-no-plant",
    "structured-nearest",
    "structured-naive-start",
    "structured-linear-template",
    "structured-no-wait",
    "structured-no-tolerance",
)
TARGET_SCEN = ("R*0.5", "R*0.75", "R*1.25", "R*1.5", "Kp*0.5", "Kp*0.75", "Kp*1.25", "Kp*1.5")
SMALL_SCEN = ("R*0.9", "R*1.1", "Kp*0.9", "Kp*1.1")
UNKNOWN_SCEN = ("J*1.5", "sensor_gain*0.9")


def build(variants, loop):
    """The schemes (registry names) and their models, fitted on the paper's training run."""
    schemes = resolve(variants, "--variants")
    train = simulate(loop.nominal(), [DiagnosisConfig().training_seed])
    models = fit_models(schemes, train, loop.nominal())
    info = {}
    paper = next((m for m in models.values() if isinstance(m, PaperModel)), None)
    if paper is not None:
        info["t2_limit"] = float(paper.nominal.limit)
    st = next((m for m in models.values() if isinstance(m, StructuredModel)), None)
    if st is not None:
        info.update(
            oe_theta=st.oe.theta.tolist(),
            oe_sigma=st.oe.sigma,
            controller={
                "Kp": st.controller.Kp,
                "ki": st.controller.ki,
                "sigma": st.controller.sigma,
            },
            family_validation=st.family.validation,
            decision_delay_samples=st.decision_delay,
            cusum_threshold=st.config.threshold,
        )
    return schemes, models, info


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
    schemes, models, info = build(variants, loop)
    variants = [v.name for v in schemes]
    Ts = loop.Ts
    kf = int(math.ceil(FAULT_TIME / Ts - 1e-9))
    arm = int(round(40.0 / Ts))
    out = {
        "config": {
            "runs_per_scenario": n_runs,
            "seed": seed,
            "variants": variants,
            "descriptions": {v.name: v.description for v in schemes},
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
            for v in schemes:  # each alone: its own on-line cost
                acc[v.name] = _merge(acc[v.name], v.run(rec, models[v.name]))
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
        "Variants: "
        + "; ".join(
            f"`{v}`: {out['config']['descriptions'][v]}" for v in out["config"]["variants"]
        ),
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
    p.add_argument(
        "--variants", nargs="+", default=list(DEFAULT), help="registry names (default: %(default)s)"
    )
    p.add_argument("--plugin", action="append", default=[], help="import a module of schemes")
    p.add_argument("--scenarios", nargs="+", default=None)
    p.add_argument("--seed", type=int, default=DEFAULT_SEED)
    p.add_argument("--chunk", type=int, default=250)
    p.add_argument("--out", default="diag-tables")
    a = p.parse_args(argv)
    for m in a.plugin:
        load_plugin(m)
    unknown = [v for v in a.variants if v not in names()]
    if unknown:
        p.error(f"--variants: unknown {unknown}; choose from {names()}")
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
