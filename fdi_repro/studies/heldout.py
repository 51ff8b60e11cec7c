"""The targets of a diagnosis judged on a held-out suite (issue 18), from a Monte Carlo summary.

A suite's scenarios are sorted into groups by what they are (their fault schedule and
conditions, :mod:`fdi_repro.loop.scenarios`), never by their names: fault-free runs under any
condition; single faults of ``R`` or ``Kp`` of 25 % to 60 % either way, at any time, under the
default conditions (steps, and drifts up to 300 s); the same faults of +-50 % under three times
the training noise, or under a model off by +-10 % (``model=``); faults of parameters without a
signature and joint faults (two faults, or a fault with a load torque); intermittent faults
followed by a second fault.  Each target is then the worst scenario of its group, with its
Wilson 95 % interval and run count, and whether it meets the bound.

Each target reads one per-run measure of the Monte Carlo summary (:data:`TARGETS` says which):
a step's label 120 s after its detection, a drift's 120 s after the drift ends
(``correct_after_drift``), an intermittent fault's alarm off and label cleared within 120 s of
its end (``cleared_after_end``) and the second fault detected (``second_detected``),
:func:`fdi_repro.studies.metrics.run_metrics`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from ..loop.conditions import Conditions
from ..loop.scenarios import Scenario
from ..loop.suites import Suite
from .metrics import wilson_interval

__all__ = ["Target", "TargetResult", "TARGETS", "scenario_group", "evaluate_targets"]

#: The parameters with a signature in the schemes judged here (a named label of another
#: parameter cannot occur).
NAMED = ("R+", "R-", "Kp+", "Kp-")


def _single_rkp(sc: Scenario) -> bool:
    if len(sc.faults) != 1:
        return False
    f = sc.faults[0]
    return (
        f.parameter in ("R", "Kp")
        and f.end is None
        and 0.25 - 1e-9 <= abs(f.factor - 1) <= 0.6 + 1e-9
    )


def scenario_group(sc: Scenario) -> str | None:
    """The target group of a scenario (None: in no group, e.g. a fault beyond the range).

    ``"fault-free"``, ``"single"`` (R/Kp 25-60 %, at any time, steps and drifts up to 300 s,
    default conditions), ``"noise3"`` and ``"model"`` (the same faults under noise x3 or
    a model condition), ``"other"`` (a parameter without a signature, two faults, a load
    torque with a fault), ``"intermittent"`` (a fault that ends, then another).
    """
    c = sc.conditions
    if not sc.faults:
        return "fault-free" if not c.load else None
    if any(f.end is not None for f in sc.faults):
        return "intermittent" if len(sc.faults) > 1 else None
    if len(sc.faults) > 1 or c.load or sc.faults[0].parameter not in ("R", "Kp"):
        return "other"
    if not _single_rkp(sc):
        return None
    f = sc.faults[0]
    if c == Conditions() and f.ramp <= 300.0:
        return "single"
    others = Conditions(noise=c.noise, model=c.model)
    if c == others and c.noise == 3.0 and not c.model and abs(abs(f.factor - 1) - 0.5) < 1e-9:
        return "noise3"
    if c == others and c.model and c.noise == 1.0 and abs(abs(f.factor - 1) - 0.5) < 1e-9:
        return "model"
    return None


def _fraction(d: Mapping[str, Any], key: str) -> tuple[int, int] | None:
    if d.get(f"{key}_n") is None:
        return None
    return int(d[f"{key}_k"]), int(d[f"{key}_n"])


def _labels(d: Mapping[str, Any], which: str, named: Callable[[str, str], bool]):
    lab = d.get(which)
    if not lab:
        return None
    n = sum(v for k, v in lab.items() if k != "censored")
    return sum(v for k, v in lab.items() if named(k, d["truth"])), n


def _wrong(label: str, truth: str) -> bool:
    return label in NAMED and label != truth


def _count(d):
    n = d.get("n_runs")
    frac = d.get("fraction_runs_with_false_alarm")
    return None if n is None or frac is None else (round(frac * n), n)


@dataclass(frozen=True)
class Target:
    """One target: a group, what is measured on each of its scenarios, and the bound.

    ``measure(scenario, summary_entry) -> (k, n) or None`` counts runs; the target holds when the
    worst scenario's fraction ``k / n`` is ``>= bound`` (``at_least``) or ``<= bound``.
    """

    text: str
    group: tuple[str, ...]
    measure: Callable[[Scenario, Mapping[str, Any]], tuple[int, int] | None]
    bound: float
    at_least: bool
    reads: str


def _by_profile(step: str, drift: str):
    def measure(sc: Scenario, d: Mapping[str, Any]):
        return _fraction(d, drift if sc.faults[0].ramp > 0 else step)

    return measure


TARGETS: tuple[Target, ...] = (
    Target(
        "fault-free, any condition: runs with a false alarm <= 5 %",
        ("fault-free",),
        lambda sc, d: _count(d),
        0.05,
        False,
        "fraction of runs with an alarm",
    ),
    Target(
        "single R/Kp 25-60 %, steps and drifts <= 300 s: detected >= 99 %",
        ("single",),
        lambda sc, d: _fraction(d, "detected_fraction"),
        0.99,
        True,
        "detected after the fault",
    ),
    Target(
        "... correct label >= 95 %",
        ("single",),
        _by_profile("correct_120s", "correct_after_drift"),
        0.95,
        True,
        "steps: 120 s after the detection; drifts: 120 s after the drift ends",
    ),
    Target(
        "... wrong confident label <= 1 %",
        ("single",),
        lambda sc, d: _labels(d, "labels_after_drift" if sc.faults[0].ramp else "labels", _wrong),
        0.01,
        False,
        "a named label other than the truth (read as the previous row)",
    ),
    Target(
        "no signature, joint faults: confident wrong single label <= 2 %",
        ("other",),
        lambda sc, d: _labels(d, "final_isolation", _wrong),
        0.02,
        False,
        "a named R/Kp label at the end of the run",
    ),
    Target(
        "intermittent: alarm off and label cleared within 120 s of the fault's end >= 95 %",
        ("intermittent",),
        lambda sc, d: _fraction(d, "cleared_after_end"),
        0.95,
        True,
        "alarm off and label none at a sample within 120 s of the end, before the next fault",
    ),
    Target(
        "... a second fault after it detected >= 99 %",
        ("intermittent",),
        lambda sc, d: _fraction(d, "second_detected"),
        0.99,
        True,
        "an alarm starting after the second fault's start",
    ),
    Target(
        "noise x3, no retraining: R, Kp +-50 % detected within 120 s >= 95 %",
        ("noise3",),
        lambda sc, d: _fraction(d, "detected_120s"),
        0.95,
        True,
        "detected within 120 s of the fault",
    ),
    Target(
        "model off by +-10 %: R, Kp +-50 % correct >= 90 %",
        ("model",),
        lambda sc, d: _fraction(d, "correct_120s"),
        0.90,
        True,
        "120 s after the detection",
    ),
)


@dataclass(frozen=True)
class TargetResult:
    """A target on one scheme: its worst scenario, ``k`` of ``n`` runs, the Wilson 95 %
    interval, the number of scenarios of the group, and whether the bound is met."""

    target: Target
    scheme: str
    scenario: str
    k: int
    n: int
    ci: tuple[float, float]
    scenarios: int
    met: bool

    @property
    def fraction(self) -> float:
        return self.k / self.n


def evaluate_targets(summary: Mapping[str, Any], suite: Suite, scheme: str) -> list[TargetResult]:
    """Every target of :data:`TARGETS` for ``scheme`` in a Monte Carlo ``summary`` of ``suite``
    (:func:`fdi_repro.studies.summary.summarize`, or the ``summary.json`` the command line
    writes): the worst scenario of each group; a target whose group the suite does not have
    is left out.  Scenarios without runs for the scheme (a model
    it cannot be built on) are left out.
    """
    if not isinstance(suite, Suite):
        raise ValueError(f"suite must be a Suite, got {type(suite).__name__}")
    try:
        entries = summary["variants"][scheme]["scenarios"]
    except (KeyError, TypeError):
        raise ValueError(f"summary has no scheme {scheme!r}") from None
    groups = {sc.name: scenario_group(sc) for sc in suite.scenarios}
    missing = [name for name in groups if name not in entries]
    if missing:
        raise ValueError(f"summary lacks scenarios of the suite: {missing[:5]}")
    out = []
    for t in TARGETS:
        worst = None
        count = 0
        for sc in suite.scenarios:
            d = entries[sc.name]
            if groups[sc.name] not in t.group or not d.get("n_runs"):
                continue
            kn = t.measure(sc, d)
            if kn is None or kn[1] == 0:
                continue
            count += 1
            frac = kn[0] / kn[1]
            if worst is None or (frac < worst[0] if t.at_least else frac > worst[0]):
                worst = (frac, sc.name, kn)
        if worst is None:
            continue  # the suite has no scenario of this group
        frac, name, (k, n) = worst
        met = frac >= t.bound if t.at_least else frac <= t.bound
        out.append(TargetResult(t, scheme, name, k, n, wilson_interval(k, n), count, met))
    return out
