"""The diagnosis against the dither level: "the proposed method requires a rich input signal".

The paper's conclusion says that the method needs a rich input; its experiments use one dither,
white noise of variance 1e-4 added to the reference (Section III.B).  This study scales that
variance (``dither_var`` of :class:`~fdi_repro.loop.simulation.LoopConfig`; ``scale`` 0 is no
dither at all, the reference a constant) and, at every level, builds the scheme as a user would
for that input — the nominal PCA model and the influence matrix from a training run *at the
same dither* (:func:`dither_setup`) — then runs the Monte Carlo
(:func:`fdi_repro.studies.montecarlo.run_montecarlo`) on a fault-free scenario, the paper's two
resistance faults (F1a ``R*1.5``, F1b ``R*0.5``) and a controller-gain fault (``Kp*1.5``).
Every fraction comes with its Wilson interval and run count
(:func:`fdi_repro.studies.summary.summarize_table`).

Run ``i`` of every level uses the seed :func:`~fdi_repro.loop.scenarios.run_seed` ``(seed, i)``,
so a level differs from another only by the scale of the same dither sequence (common random
numbers: the comparisons across levels are paired).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from .._validate import check_int, check_positive
from ..loop.simulation import LoopConfig
from ..schemes.paper.config import DiagnosisConfig
from .experiments import DEFAULT_SEED, Setup, setup
from .montecarlo import build_plan, run_montecarlo
from .summary import summarize_table

__all__ = [
    "DITHER_SCALES",
    "DITHER_SCENARIOS",
    "HEAD_RUNS",
    "dither_setup",
    "dither_study",
]

#: Scales of the paper's dither variance (1: 1e-4), from none to ten times the paper's.
DITHER_SCALES: tuple[float, ...] = (0.0, 0.1, 0.3, 1.0, 3.0, 10.0)
#: Fault-free, the paper's F1a and F1b, and a controller-gain fault.
DITHER_SCENARIOS: tuple[str, ...] = ("nominal", "R*1.5", "R*0.5", "Kp*1.5")
#: Per-run values kept for the first runs of every cell (what a test recomputes).
HEAD_RUNS = 10
#: Fractions of a fault scenario kept in the study (each with ``_ci``, ``_k``, ``_n``).
FRACTIONS = ("detected_120s", "correct_120s", "correct_end")


def dither_setup(
    scale: float, loop: LoopConfig = LoopConfig(), diagnosis: DiagnosisConfig = DiagnosisConfig()
) -> Setup:
    """The paper's set-up at ``scale`` times the dither variance of ``loop``.

    Parameters
    ----------
    scale : float >= 0
        Factor of ``loop.dither_var`` (0: no dither).
    loop : LoopConfig
    diagnosis : DiagnosisConfig

    Returns
    -------
    Setup
        Nominal model and influence matrices trained at that dither
        (:func:`fdi_repro.studies.experiments.setup`).
    """
    scale = check_positive(scale, "scale", allow_zero=True)
    if not isinstance(loop, LoopConfig):
        raise ValueError(f"loop must be a LoopConfig, got {type(loop).__name__}")
    return setup(loop=replace(loop, dither_var=loop.dither_var * scale), diagnosis=diagnosis)


def _value(x: Any) -> Any:
    """JSON value of one per-run entry (NaN -> None)."""
    if isinstance(x, (float, np.floating)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    return str(x) if isinstance(x, (np.str_,)) else x


def dither_study(
    scales: Sequence[float] = DITHER_SCALES,
    n_runs: int = 200,
    scenarios: Sequence[str] = DITHER_SCENARIOS,
    variant: str = "paper",
    seed: int = DEFAULT_SEED,
    workers: int = 1,
) -> dict[str, Any]:
    """Monte Carlo of one scheme at every dither level.

    Parameters
    ----------
    scales : sequence of float >= 0
        Dither variance scales (:func:`dither_setup`).
    n_runs : int >= 1
        Runs per scenario and level.
    scenarios : sequence of str
        Scenario specs (:func:`fdi_repro.loop.scenarios.parse_scenario`); ``"nominal"`` among
        them gives the false alarms.
    variant : str
        A scheme of the registry (:func:`fdi_repro.schemes.registry.names`).
    seed : int >= 0
        Base seed.
    workers : int >= 1
        Worker processes of the Monte Carlo (the results do not depend on it).

    Returns
    -------
    dict
        JSON types only: ``n_runs``, ``seed``, ``variant``, ``scenarios``, ``dither_var`` (the
        base variance) and ``levels``, one per scale: ``scale``, ``limit`` (T² limit),
        ``n_components``, ``angle_R_Kp_deg``, ``false_alarms`` (``per_hour``, ``fraction_runs``
        with ``_ci``, ``count``, ``n_runs``) and ``scenarios`` {name: the fractions of
        :data:`FRACTIONS` with ``_ci``, ``_k``, ``_n``, ``median_delay_s``}, and ``head``
        {name: per-run ``false_alarms``, ``detection_delay_s``, ``label_120s`` of the first
        :data:`HEAD_RUNS` runs}.
    """
    if isinstance(scales, (str, bytes)) or not isinstance(scales, Sequence) or not scales:
        raise ValueError(f"scales must be a non-empty sequence of numbers, got {scales!r}")
    scales = [check_positive(x, "scales", allow_zero=True) for x in scales]
    n_runs = check_int(n_runs, "n_runs", minimum=1)
    seed = check_int(seed, "seed", minimum=0)
    if isinstance(scenarios, str) or not isinstance(scenarios, Sequence) or not scenarios:
        raise ValueError(f"scenarios must be a non-empty sequence of specs, got {scenarios!r}")
    if not isinstance(variant, str):
        raise ValueError(f"variant must be a scheme name, got {variant!r}")
    base = LoopConfig()
    out: dict[str, Any] = {
        "n_runs": n_runs,
        "seed": seed,
        "variant": variant,
        "scenarios": list(scenarios),
        "dither_var": base.dither_var,
        "levels": [],
    }
    for scale in scales:
        s = dither_setup(scale, base)
        plan = build_plan(list(scenarios), [variant], s, roc=False)
        result = run_montecarlo(n_runs, plan=plan, seed=seed, workers=workers)
        sm = summarize_table(result)["variants"][variant]
        level: dict[str, Any] = {
            "scale": scale,
            "limit": plan.limits.get(variant),
            "n_components": int(s.nominal.pca.n_components),
            "angle_R_Kp_deg": float(s.imx.angle_between("R", "Kp")),
            "scenarios": {},
            "head": {},
        }
        fa = sm.get("false_alarms", {}).get("nominal_runs")
        if fa is not None:
            level["false_alarms"] = {
                k: fa[k]
                for k in ("per_hour", "per_hour_ci", "fraction_runs", "fraction_runs_ci", "count")
            } | {"n_runs": fa["n_runs"], "k_runs": int(round(fa["fraction_runs"] * fa["n_runs"]))}
        for sc in plan.scenarios:
            d = sm["scenarios"][sc.name]
            if sc.is_fault:
                e: dict[str, Any] = {"label": d["label"]}
                for key in FRACTIONS:
                    for suffix in ("", "_ci", "_k", "_n"):
                        e[key + suffix] = d.get(key + suffix)
                e["median_delay_s"] = d["detection_delay_s"]["median"]
                level["scenarios"][sc.name] = e
            rows = result.rows(variant, sc.name)
            level["head"][sc.name] = {
                c: [_value(x) for x in result.table[c][rows][:HEAD_RUNS]]
                for c in ("false_alarms", "detection_delay_s", "label_120s")
            }
        out["levels"].append(level)
    return out
