"""Run the studies of the ``beyond`` chapter once and store their results in ``book/data/``.

The chapter needs 500 runs of 15 scenarios diagnosed by eleven schemes, a dither study, the
false alarms of more runs and the exercises' sweeps: about two minutes of simulation on the
project's two-core machine, too much for every build of the book.  This script runs them and
writes

* ``book/data/beyond_runs.npz``: the per-run columns the chapter reads (isolation labels,
  detection delays, magnitudes; the T² and Q ROC scores),
  :func:`fdi_repro.studies.stored.save_runs`;
* ``book/data/beyond_summary.json.gz``: the summary of those runs
  (:func:`fdi_repro.studies.summary.summarize_table`, every number of the chapter's tables);
* ``book/data/beyond_dither.json``: :func:`fdi_repro.studies.dither.dither_study`;
* ``book/data/beyond_extra.json``: the false alarms of the paper's scheme on runs 0-3999 (the
  reconciliation with the ``works`` chapter), the threshold-gain sweep of Exercise 3 and the
  three-template set-up of Exercise 2.

Results depend only on the seeds (never on the workers), so a rerun writes the same numbers
(all but the summary's recorded ``elapsed_s``);
``tests/test_beyond_stored.py`` recomputes a few runs of every file and fails when a change of
the code has left them stale.  Usage, from the repository root::

    python tools/beyond_study.py              # everything (about 3 minutes on 2 cores)
    python tools/beyond_study.py --only dither
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from fdi_repro.studies import experiments as ex
from fdi_repro.studies import metrics as M
from fdi_repro.studies import montecarlo as mc
from fdi_repro.studies import summary as mcsummary
from fdi_repro.studies.dither import dither_study
from fdi_repro.studies.stored import save_runs

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "book" / "data"
RUNS_FILE = DATA / "beyond_runs.npz"
SUMMARY_FILE = DATA / "beyond_summary.json.gz"
DITHER_FILE = DATA / "beyond_dither.json"
EXTRA_FILE = DATA / "beyond_extra.json"

#: Runs per scenario of the chapter's Monte Carlo.
N_RUNS = 500
#: The schemes of the chapter (the paper's and its variants; the ``works`` chapter's schemes
#: are evaluated there).
VARIANTS = (
    "paper",
    "projection",
    "secant",
    "limit-mean",
    "limit-window",
    "limit-chi2",
    "no-feedback",
    "constant-forgetting",
    "constant-forgetting-20",
    "t2+q",
    "signal-pca",
)
#: Per-run columns the chapter reads (beside :data:`fdi_repro.studies.stored.BASE_COLUMNS`).
COLUMNS = (
    "label_1s",
    "label_30s",
    "label_120s",
    "label_end",
    "label_majority",
    "detection_delay_s",
    "magnitude",
)
#: ROC statistics whose per-run scores the chapter reads.
ROC = ("T2", "Q")
#: Dither study: runs per scenario and level.
DITHER_RUNS = 200
#: False alarms of the paper's scheme: runs 0 .. FA_RUNS - 1 of the fault-free scenario.
FA_RUNS = 4000
FA_BLOCK = 500
#: Per-run false-alarm counts kept for the first runs.
HEAD = 50
#: Exercise 3: threshold gains, runs, scenarios.
GAINS = (1.2, 1.4, 1.6, 1.8, 2.0)
GAIN_RUNS = 300
GAIN_SCENARIOS = ("nominal", "Kp*0.75", "Kp*1.5", "R*1.5")
#: Exercise 2: runs and scenarios with a template for J.
J_RUNS = 200
J_SCENARIOS = ("nominal", "J*1.5", "R*1.5", "Kp*1.5")


def main_montecarlo() -> None:
    s = ex.setup()
    plan = mc.build_plan(mc.DEFAULT_SCENARIOS, VARIANTS, s)
    t0 = time.perf_counter()
    result = mc.run_montecarlo(N_RUNS, plan=plan)
    summary = mcsummary.summarize_table(result)
    save_runs(result, RUNS_FILE, COLUMNS, ROC)
    with gzip.open(SUMMARY_FILE, "wt", encoding="utf-8") as fh:
        json.dump(summary, fh)
    print(
        f"main Monte Carlo: {time.perf_counter() - t0:.0f} s -> {RUNS_FILE.name}, "
        f"{SUMMARY_FILE.name}"
    )


def _fa(counts: np.ndarray, monitored: np.ndarray, rng: np.random.Generator) -> dict:
    fa = M.false_alarm_rate(counts, monitored, rng=rng)
    k = int(np.sum(counts > 0))
    return {
        "n_runs": int(counts.size),
        "k_runs": k,
        "fraction_runs": fa["fraction_runs"],
        "fraction_runs_ci": fa["fraction_runs_ci"],
        "count": int(fa["count"]),
        "hours": float(fa["hours"]),
        "per_hour": fa["per_hour"],
        "per_hour_ci": fa["per_hour_ci"],
    }


def false_alarms() -> dict:
    """The paper's false alarms on runs 0..FA_RUNS-1 of the fault-free scenario, by slice."""
    from scipy import stats

    plan = mc.build_plan(["nominal"], ["paper"], ex.setup(), roc=False)
    r = mc.run_montecarlo(FA_RUNS, plan=plan)
    c = r.column("false_alarms", "paper", "nominal")
    T = r.column("monitored_nominal_s", "paper", "nominal")
    rng = np.random.default_rng(ex.DEFAULT_SEED)
    slices = {
        "0-499": (0, 500),
        "500-999": (500, 1000),
        "0-999": (0, 1000),
        f"0-{FA_RUNS - 1}": (0, FA_RUNS),
    }
    out = {k: _fa(c[a:b], T[a:b], rng) for k, (a, b) in slices.items()}
    blocks = (c > 0).reshape(-1, FA_BLOCK)
    k = blocks.sum(axis=1)
    table = np.stack([k, FA_BLOCK - k], axis=1)
    chi2, p, dof, _ = stats.chi2_contingency(table)
    # two halves of the works chapter's 1000 runs: a two-proportion z test
    k1, k2 = int(np.sum(c[:500] > 0)), int(np.sum(c[500:1000] > 0))
    pp = (k1 + k2) / 1000
    z = (k1 / 500 - k2 / 500) / np.sqrt(pp * (1 - pp) * (2 / 500))
    return {
        "seed": ex.DEFAULT_SEED,
        "slices": out,
        "block_runs": FA_BLOCK,
        "block_fractions": (k / FA_BLOCK).tolist(),
        "block_chi2": float(chi2),
        "block_dof": int(dof),
        "block_p": float(p),
        "halves_z": float(z),
        "halves_p_two_sided": float(2 * stats.norm.sf(abs(z))),
        "head": c[:HEAD].tolist(),  # per-run counts of the first runs (what a test recomputes)
    }


def gain_sweep() -> dict:
    base = ex.setup()
    rows = []
    for gain in GAINS:
        sg = ex.setup(diagnosis=replace(base.diagnosis, gain=gain))
        pl = mc.build_plan(list(GAIN_SCENARIOS), ["paper"], sg, roc=False)
        sm = mcsummary.summarize_table(mc.run_montecarlo(GAIN_RUNS, plan=pl))["variants"]["paper"]
        fa = sm["false_alarms"]["nominal_runs"]
        row = {
            "gain": gain,
            "limit": pl.limits["paper"],
            "per_hour": fa["per_hour"],
            "per_hour_ci": fa["per_hour_ci"],
            "fraction_runs": fa["fraction_runs"],
            "fraction_runs_ci": fa["fraction_runs_ci"],
            "k_runs": int(round(fa["fraction_runs"] * fa["n_runs"])),
            "n_runs": fa["n_runs"],
            "scenarios": {},
        }
        for nm in GAIN_SCENARIOS[1:]:
            d = sm["scenarios"][nm]
            row["scenarios"][nm] = {
                k: d[k]
                for k in (
                    "detected_fraction",
                    "detected_fraction_ci",
                    "detected_fraction_k",
                    "detected_fraction_n",
                )
            } | {"median_delay_s": d["detection_delay_s"]["median"]}
        rows.append(row)
    return {"runs": GAIN_RUNS, "scenarios": list(GAIN_SCENARIOS), "rows": rows}


def j_template() -> dict:
    s3 = ex.setup(parameters=("R", "Kp", "J"))
    pl = mc.build_plan(list(J_SCENARIOS), ["paper"], s3, roc=False)
    sm = mcsummary.summarize_table(mc.run_montecarlo(J_RUNS, plan=pl))["variants"]["paper"]
    out: dict = {
        "runs": J_RUNS,
        "angle_R_J_deg": float(s3.imx.angle_between("R", "J")),
        "angle_Kp_J_deg": float(s3.imx.angle_between("Kp", "J")),
        "scenarios": {},
    }
    for nm in J_SCENARIOS[1:]:
        d = sm["scenarios"][nm]
        fin = d["final_isolation"]
        n = d["n_runs"]
        out["scenarios"][nm] = {
            "label": d["label"],
            "n_runs": n,
            "detected_fraction": d["detected_fraction"],
            "detected_fraction_ci": d["detected_fraction_ci"],
            "final": {
                lab: {"k": k, "ci": list(M.wilson_interval(k, n))} for lab, k in fin.items() if k
            },
        }
    return out


def extra() -> None:
    t0 = time.perf_counter()
    out = {"false_alarms": false_alarms(), "gain_sweep": gain_sweep(), "j_template": j_template()}
    EXTRA_FILE.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    print(f"extra: {time.perf_counter() - t0:.0f} s -> {EXTRA_FILE.name}")


def dither() -> None:
    t0 = time.perf_counter()
    d = dither_study(n_runs=DITHER_RUNS)
    DITHER_FILE.write_text(json.dumps(d, indent=1) + "\n", encoding="utf-8")
    print(f"dither study: {time.perf_counter() - t0:.0f} s -> {DITHER_FILE.name}")


PARTS = {"montecarlo": main_montecarlo, "dither": dither, "extra": extra}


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
