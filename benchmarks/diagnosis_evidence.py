"""Issue 10, the evidence behind the tables: what r and y alone allow, and how robust the
structured scheme is to its assumptions.

0. **Noise model**: the plant-side ARX one-step residual against the OE simulation residual.
1. **Information in r and y** (``fdi_repro.studies.information.separability_rate``): the Kullback–
   Leibler rate, per sample, between an R fault and the closest Kp fault for an observer of
   the reference and the output only (the paper's estimator), in steady state after the fault,
   and the time an optimal sequential test would need to gather 10 nats (error odds e^-10).
   With the controller output measured, the parity residual separates them exactly.
2. **Robustness of the structured scheme** (``--runs`` runs per scenario, the seeds of
   ``fdi-repro montecarlo``), one assumption changed at a time:

   * the relative model tolerance of the goodness-of-fit test 1e-5, 1e-4, 1e-2 (default 1e-3);
   * the controller residual's noise floor (D/A resolution) 1e-4 and 1e-3 instead of 4.4e-6;
   * the sensor noise variance x10 and x100 (training run at the same noise);
   * the fault signatures learned on a wrong simulator (L x1.1, J x1.05, Kf x0.95);
   * the nominal models trained on other fault-free runs (seeds 1, 2, 3).

Usage::

    .venv/bin/python benchmarks/diagnosis_evidence.py --runs 200 --out diag-evidence
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from fdi_repro.ident.arx import fit_arx
from fdi_repro.ident.outputerror import PLANT_ORDER
from fdi_repro.isolate.signatures import learn_family
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes.structured import StructuredConfig, fit_structured, run_structured
from fdi_repro.studies.evaluation import evaluate_scenario
from fdi_repro.studies.experiments import DEFAULT_SEED, FAULT_TIME
from fdi_repro.studies.information import separability_rate
from fdi_repro.studies.montecarlo import parse_scenario, run_seed


def _sibling(name: str):
    """The benchmark script ``name`` next to this one, as a module (its table helpers)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        name, Path(__file__).resolve().parent / f"{name}.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


_tables = _sibling("diagnosis_tables")
_clean, _p = _tables._clean, _tables._f

SCENARIOS = (
    "nominal",
    "R*0.5",
    "R*0.75",
    "R*0.9",
    "R*1.1",
    "R*1.25",
    "R*1.5",
    "Kp*0.75",
    "Kp*0.9",
    "Kp*1.1",
    "Kp*1.25",
    "J*1.5",
    "sensor_gain*0.9",
)


def separability(loop=LoopConfig(), runs=20, seed=DEFAULT_SEED):
    """KL rate R vs the closest Kp change seen from (r, y), for the R scenarios."""

    def theta(cfg):
        rec = simulate(replace(cfg, noise_var=0.0, duration=300.0), [99])
        return fit_arx(rec.y, rec.u, PLANT_ORDER)[0]

    th0 = theta(loop)
    kf = int(math.ceil(FAULT_TIME / loop.Ts - 1e-9))
    out = {}
    for name in ("R*0.5", "R*0.75", "R*0.9", "R*1.1", "R*1.25", "R*1.5"):
        sc = parse_scenario(name)
        rec = simulate(sc.config(loop), [run_seed(seed, i) for i in range(runs)])
        rate, g = separability_rate(
            rec.u,
            theta(loop.scaled("R", sc.single.factor)),
            th0,
            math.sqrt(loop.noise_var),
            start=kf + 120,
        )
        out[name] = {
            "rate_nats_per_sample": rate,
            "equivalent_kp_factor": g,
            "seconds_for_10_nats": 10.0 / rate * loop.Ts if rate > 0 else None,
        }
    return out


def noise_model(loop=LoopConfig(), runs=20, seed=DEFAULT_SEED):
    """What the output-error noise model buys: the plant-side residual of an ARX(2, 2, 6)
    one-step predictor (equation error, the paper's noise model) against the OE simulation
    residual, both standardised by their fault-free level, 30-120 s after the fault.

    ``excess`` is ``mean(z^2) - 1``: twice the Kullback-Leibler information per sample that a
    variance test can use (white-noise approximation for the coloured ARX residual).
    """
    from fdi_repro.ident.arx import regressor_matrix
    from fdi_repro.ident.outputerror import fit_oe

    train = simulate(loop, [20051])
    th_arx = fit_arx(train.y, train.u, PLANT_ORDER)[0]
    oe = fit_oe(train.y, train.u)
    kf = int(math.ceil(FAULT_TIME / loop.Ts - 1e-9))
    seg = slice(kf + 90, kf + 360)
    pre = slice(200, kf)
    out = {}
    for name in ("J*1.5", "R*1.1", "sensor_gain*0.9"):
        sc = parse_scenario(name)
        rec = simulate(sc.config(loop), [run_seed(seed, i) for i in range(runs)])
        e_arx = rec.y - regressor_matrix(rec.y, rec.u, PLANT_ORDER) @ th_arx
        r_oe, _ = oe.residual(rec.y, rec.u)
        row = {}
        for key, e in (("arx", e_arx), ("oe", r_oe)):
            z = e / np.std(e[:, pre])
            row[key] = {
                "rms_after": float(np.sqrt(np.mean(z[:, seg] ** 2))),
                "excess": float(np.mean(z[:, seg] ** 2) - 1.0),
                "lag1_correlation_before": float(
                    np.mean(z[:, pre][:, 1:] * z[:, pre][:, :-1]) / np.mean(z[:, pre] ** 2)
                ),
            }
        out[name] = row
    return out


def _evaluate(model, loop, runs, seed):
    kf = int(math.ceil(FAULT_TIME / loop.Ts - 1e-9))
    arm = int(round(40.0 / loop.Ts))
    res = {}
    for name in SCENARIOS:
        sc = parse_scenario(name)
        rec = simulate(sc.config(loop), [run_seed(seed, i) for i in range(runs)])
        f = sc.single  # one step of one parameter, or None (nominal)
        par, fac = (f.parameter, f.factor) if f else (None, 1.0)
        e = evaluate_scenario(run_structured(rec, model), par, fac, kf, arm)
        res[name] = e
    return res


def robustness(runs, seed=DEFAULT_SEED, progress=True):
    loop = LoopConfig()
    fam = learn_family(loop, "R")
    cases = {}
    train = simulate(loop, [20051])

    def log(msg):
        if progress:
            print(msg, file=sys.stderr, flush=True)

    base = fit_structured(train, loop, family=fam)
    for tol in (1e-5, 1e-4, 1e-2):
        m = replace(base, config=replace(base.config, tolerance=tol))
        cases[f"model tolerance {tol:g} (default 1e-3)"] = _evaluate(m, loop, runs, seed)
        log(f"tolerance {tol} done")
    for floor in (1e-4, 1e-3):
        m = fit_structured(train, loop, StructuredConfig(sigma_floor=floor), family=fam)
        cases[f"controller noise floor {floor:g}"] = _evaluate(m, loop, runs, seed)
        log(f"floor {floor} done")
    for mult in (10.0, 100.0):
        lp = replace(loop, noise_var=loop.noise_var * mult)
        m = fit_structured(simulate(lp, [20051]), lp, family=fam)
        cases[f"sensor noise variance x{mult:g}"] = _evaluate(m, lp, runs, seed)
        log(f"noise x{mult} done")
    wrong = replace(
        loop,
        motor=replace(
            loop.motor, L=loop.motor.L * 1.1, J=loop.motor.J * 1.05, Kf=loop.motor.Kf * 0.95
        ),
    )
    m = replace(base, family=learn_family(wrong, "R"))
    cases["signatures from a wrong simulator (L x1.1, J x1.05, Kf x0.95)"] = _evaluate(
        m, loop, runs, seed
    )
    log("wrong simulator done")
    for ts in (1, 2, 3):
        m = fit_structured(simulate(loop, [ts]), loop, family=fam)
        cases[f"nominal models from training seed {ts}"] = _evaluate(m, loop, runs, seed)
        log(f"training seed {ts} done")
    return cases


def markdown(sep, cases, runs, noise=None):
    lines = [
        "### What r and y alone say about R against Kp (steady state after the fault)",
        "",
        "| fault | KL rate R vs closest Kp [nats/sample] | equivalent Kp factor | "
        "time for 10 nats [s] |",
        "|---|---|---|---|",
    ]
    for k, v in sep.items():
        t = v["seconds_for_10_nats"]
        lines.append(
            f"| {k} | {v['rate_nats_per_sample']:.4g} | {v['equivalent_kp_factor']:.3f} | "
            f"{'–' if t is None else f'{t:.1f}'} |"
        )
    if noise:
        lines += [
            "",
            "### What the noise model buys (plant-side residual, 30-120 s after the fault)",
            "",
            "| fault | ARX one-step: rms / excess per sample | OE simulation: rms / excess "
            "per sample |",
            "|---|---|---|",
        ]
        for k, v in noise.items():
            lines.append(
                f"| {k} | {v['arx']['rms_after']:.2f} / {v['arx']['excess']:.3g} | "
                f"{v['oe']['rms_after']:.2f} / {v['oe']['excess']:.3g} |"
            )
        lines.append(
            f"\nLag-1 correlation of the fault-free residual: ARX "
            f"{next(iter(noise.values()))['arx']['lag1_correlation_before']:.2f}, OE "
            f"{next(iter(noise.values()))['oe']['lag1_correlation_before']:.2f}."
        )
    lines += [
        "",
        f"### Robustness of the structured scheme ({runs} runs per scenario)",
        "",
        "| case | FA runs | worst correct 120 s (R, Kp ±25/50 %) | R*0.9 / R*1.1 correct | "
        "Kp*0.9 / Kp*1.1 correct | J unknown / named ever | sensor gain unknown / named ever |",
        "|---|---|---|---|---|---|---|",
    ]
    for case, R in cases.items():
        big = [s for s in ("R*0.5", "R*0.75", "R*1.25", "R*1.5", "Kp*0.75", "Kp*1.25") if s in R]
        worst = min(big, key=lambda s: R[s]["correct_after_detection"]["value"])

        def pair(a, b, key, R=R):
            return f"{_p(R[a][key])} / {_p(R[b][key])}"

        def unk(s, R=R):
            return f"{_p(R[s]['unknown_declared'])} / {_p(R[s]['named_template'])}"

        cad = "correct_after_detection"
        lines.append(
            f"| {case} | {_p(R['nominal']['false_alarms']['fraction_runs'])} | "
            f"{_p(R[worst][cad])} ({worst}) | {pair('R*0.9', 'R*1.1', cad)} | "
            f"{pair('Kp*0.9', 'Kp*1.1', cad)} | {unk('J*1.5')} | {unk('sensor_gain*0.9')} |"
        )
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=200)
    p.add_argument("--out", default="diag-evidence")
    a = p.parse_args(argv)
    sep = separability()
    noise = noise_model()
    cases = robustness(a.runs)
    d = Path(a.out)
    d.mkdir(parents=True, exist_ok=True)
    (d / "evidence.json").write_text(
        json.dumps(
            _clean({"separability": sep, "noise_model": noise, "robustness": cases}),
            indent=1,
            allow_nan=False,
        )
    )
    md = markdown(sep, cases, a.runs, noise)
    (d / "evidence.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
