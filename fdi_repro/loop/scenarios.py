"""Fault scenarios: which parameter changes, by how much, when; and the seed of each run.

A :class:`Scenario` is "no fault" or ``parameter -> factor * parameter`` at the fault time (the
paper's 840 s).  It names the experiments of the book (the paper's ``F1a`` is ``R*1.5``), of
:func:`fdi_repro.studies.experiments.run_experiments` and of the Monte Carlo evaluation, so one
spelling serves everywhere: ``"nominal"``, ``"R*1.5"``, ``"Kp*0.5"``... (``"R×1.5"`` accepted).

Seeds: run ``i`` of every scenario uses :func:`run_seed` ``(seed, i)`` (common random numbers),
so its dither and sensor noise, hence its fault-free stretch, are the same in every scenario.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .._validate import check_int, check_positive
from .simulation import FAULT_PARAMETERS, LoopConfig

__all__ = [
    "FAULT_TIME",
    "Scenario",
    "ScenarioSpec",
    "parse_scenario",
    "DEFAULT_SCENARIOS",
    "check_scenarios",
    "run_seed",
    "fault_label",
]

#: Fault time of the paper's experiments [s].
FAULT_TIME = 840.0


def fault_label(parameter: str | None, sign: int) -> str:
    """The one spelling of a fault's identity: ``"R+"`` (increase), ``"Kp-"`` (decrease),
    ``"none"`` (no parameter or sign 0).  Used for true faults and isolation results alike."""
    if parameter is None or sign == 0:
        return "none"
    return f"{parameter}{'+' if sign > 0 else '-'}"


@dataclass(frozen=True)
class Scenario:
    """A Monte Carlo scenario: no fault, or ``parameter -> factor * parameter`` at 840 s.

    Attributes
    ----------
    name : str
        ``"nominal"`` or ``"<parameter>*<factor>"`` (ASCII), e.g. ``"R*1.5"``.
    parameter : str or None
    factor : float
        1 for the nominal scenario.
    """

    name: str
    parameter: str | None
    factor: float = 1.0

    @property
    def is_fault(self) -> bool:
        return self.parameter is not None

    @property
    def delta(self) -> float:
        """True relative change ``Delta gamma = factor - 1`` (0 for no fault)."""
        return self.factor - 1.0

    @property
    def label(self) -> str:
        """True parameter x sign label, ``"R+"``, ``"Kp-"``..., ``"none"`` for no fault."""
        return fault_label(self.parameter, int(np.sign(self.factor - 1.0)))

    def config(self, base: LoopConfig = LoopConfig(), fault_time: float = FAULT_TIME) -> LoopConfig:
        """Loop configuration of this scenario (memoised: a Monte Carlo asks for it per run)."""
        return _config(self, base, float(check_positive(fault_time, "fault_time")))


#: What :func:`parse_scenario` reads: a Scenario, its name (``"nominal"``, ``"R*1.5"``), or a
#: tuple ``(parameter, factor)`` or ``(name, parameter, factor)`` (parameter None: no fault).
ScenarioSpec = Scenario | str | tuple[str | None, float] | tuple[str, str | None, float]


def parse_scenario(spec: ScenarioSpec) -> Scenario:
    """Scenario from ``"nominal"``, ``"R*1.5"`` (``"R×1.5"`` accepted), a tuple
    ``(parameter, factor)`` or ``(name, parameter, factor)`` (the name is not used: it is
    rebuilt from the others), or a Scenario.

    Raises
    ------
    ValueError
        Naming ``scenarios`` for an unknown parameter, a bad factor or an unreadable spec.
    """
    if isinstance(spec, Scenario):
        return spec
    if isinstance(spec, tuple) and len(spec) in (2, 3):
        if len(spec) == 3:
            _, par, fac = spec
        else:
            par, fac = spec
        if par is None:
            return Scenario("nominal", None, 1.0)
        spec = f"{par}*{float(fac):g}"
    if not isinstance(spec, str):
        raise ValueError(f"scenarios: cannot read scenario {spec!r}")
    s = spec.strip().replace("×", "*")
    if s == "nominal":
        return Scenario("nominal", None, 1.0)
    if s.count("*") != 1:
        raise ValueError(
            f"scenarios: unknown scenario {spec!r}; use 'nominal' or "
            f"'<parameter>*<factor>' with a parameter in {FAULT_PARAMETERS}"
        )
    name, factor = s.split("*")
    name = name.strip()
    if name not in FAULT_PARAMETERS:
        raise ValueError(
            f"scenarios: unknown parameter {name!r} in {spec!r}; choose from {FAULT_PARAMETERS}"
        )
    try:
        f = float(factor)
    except ValueError:
        raise ValueError(f"scenarios: bad factor {factor!r} in {spec!r}") from None
    if not (math.isfinite(f) and f > 0 and f != 1.0):
        raise ValueError(
            f"scenarios: factor must be finite, > 0 and != 1, got {factor!r} in {spec!r}"
        )
    return Scenario(f"{name}*{f:g}", name, f)


#: The default scenario set: no fault; R and Kp at six sizes; J and the sensor gain, two faults
#: outside the influence matrix (R, Kp).
DEFAULT_SCENARIOS = tuple(
    [parse_scenario("nominal")]
    + [parse_scenario(f"{p}*{f:g}") for p in ("R", "Kp") for f in (0.5, 0.75, 0.9, 1.1, 1.25, 1.5)]
    + [parse_scenario("J*1.5"), parse_scenario("sensor_gain*0.9")]
)


def check_scenarios(scenarios: str | Scenario | Iterable[ScenarioSpec]) -> tuple[Scenario, ...]:
    """Scenarios from specs (:func:`parse_scenario`): one name or Scenario, or a sequence of
    specs, unique by name; ValueError naming ``scenarios`` otherwise."""
    if isinstance(scenarios, (str, Scenario)):
        scenarios = [scenarios]
    out = tuple(parse_scenario(s) for s in scenarios)
    if not out:
        raise ValueError("scenarios must name at least one scenario")
    names = [s.name for s in out]
    if len(set(names)) != len(names):
        raise ValueError(f"scenarios must be unique, got {names}")
    return out


def run_seed(seed: int, run: int) -> int:
    """Seed of run ``run``: a 32-bit integer drawn from ``SeedSequence(seed, spawn_key=(run,))``.

    Independent streams for different runs, a function of ``(seed, run)`` only.
    """
    check_int(seed, "seed", minimum=0)
    check_int(run, "run", minimum=0)
    return int(np.random.SeedSequence(seed, spawn_key=(run,)).generate_state(1, np.uint32)[0])


@lru_cache(maxsize=1024)
def _config(s: Scenario, base: LoopConfig, fault_time: float) -> LoopConfig:
    cfg = base.nominal()
    return cfg if s.parameter is None else cfg.with_fault(s.parameter, s.factor, fault_time)
