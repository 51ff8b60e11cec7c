"""Scenarios: a fault schedule plus operating conditions, their spelling, their truth; the seeds.

A :class:`Scenario` is a schedule of :class:`FaultProfile` (none for a fault-free run) and the
:class:`Conditions` it runs in.  It names the experiments of the book (the paper's ``F1a`` is
``R*1.5``), of :func:`fdi_repro.studies.experiments.run_experiments` and of the Monte Carlo
evaluation, so one spelling serves everywhere (:func:`parse_scenario`, the command line, the
TOML suites of :mod:`fdi_repro.loop.suites`)::

    nominal                      no fault
    R*1.5                        R -> 1.5 R, a step at the default fault time (840 s)
    R*1.5@300                    a step at 300 s
    R*1.5@840~300                a linear drift over 300 s from 840 s
    R*1.5@840..900               intermittent: from 840 s, back to nominal at 900 s
    R*1.25+Kp*0.75               a joint fault (both at the default time)
    R*1.5@600..800+Kp*0.75@900   one fault after the other
    nominal,noise*3              conditions after commas: sensor-noise variance x 3,
    R*1.5,dither*0.5             dither variance x 0.5,
    R*1.5,reference=0.4          reference level 0.4 (``reference=0.6@600``: a step at 600 s),
    R*1.5,load=0.05@600          a load torque of 0.05 N m from 600 s (``load=0.05``: from 0 s),
    R*1.5,da_bits=12             a 12-bit D/A converter,
    R*1.5,model=R*1.1:Km*0.9     the schemes fitted on a model whose R is 10 % high and Km 10 %
                                 low (the true loop unchanged: "no precise model is needed"),
    R*1.5,duration=1500          a run of 1500 s

``×`` is read as ``*``.  Parameters: the motor's (``Km, Kb, L, R, J, Kf``) and the loop's
(``Kp, Ti, sensor_gain, actuator_gain``); factors > 0 and != 1; times in seconds inside the run
(``@T`` the start, ``~D`` a drift's duration, ``..E`` an intermittent fault's end).  The canonical
spelling (:attr:`Scenario.spec`, the default :attr:`Scenario.name`) writes numbers in their
shortest round-tripping form and the conditions in the order above, so
``parse_scenario(s.spec)`` gives ``s`` back.

**The truth** (:meth:`Scenario.truth`) is the label a correct single-fault diagnosis gives at
the end of the run: ``"R+"``, ``"Kp-"``... (:func:`fault_label`) when exactly one parameter
differs from nominal then and the scheme knows it, ``"none"`` when none does (no fault, or
every fault was intermittent and has ended), ``"unknown"`` otherwise (a parameter the scheme
does not know, or two parameters faulty at once).  An intermittent fault followed by a second
one is judged by the second (the first has ended); :meth:`Scenario.truth_at` and
:meth:`Scenario.intervals` give the truth over time, so that a metric can ask that a label be
cleared after an intermittent fault's end and that the second fault be detected.

Seeds: run ``i`` of every scenario uses :func:`run_seed` ``(seed, i)`` (common random numbers),
so its dither and sensor noise, hence its fault-free stretch, are the same in every scenario.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from .._validate import check_int, check_positive
from .conditions import Conditions, _num
from .discrete import run_plan
from .simulation import FAULT_PARAMETERS, Fault, LoopConfig

__all__ = [
    "FAULT_TIME",
    "FaultProfile",
    "Scenario",
    "ScenarioSpec",
    "parse_scenario",
    "DEFAULT_SCENARIOS",
    "check_scenarios",
    "run_seed",
    "fault_label",
]

#: Fault time of the paper's experiments [s]: the default start of a fault.
FAULT_TIME = 840.0


def fault_label(parameter: str | None, sign: int) -> str:
    """The one spelling of a fault's identity: ``"R+"`` (increase), ``"Kp-"`` (decrease),
    ``"none"`` (no parameter or sign 0).  Used for true faults and isolation results alike."""
    if parameter is None or sign == 0:
        return "none"
    return f"{parameter}{'+' if sign > 0 else '-'}"


@dataclass(frozen=True)
class FaultProfile:
    """One fault of a scenario: ``parameter -> factor * parameter``, as a step, a drift or an
    intermittent fault.

    Parameters
    ----------
    parameter : str
        A fault parameter of the loop
        (:attr:`~fdi_repro.loop.simulation.LoopConfig.fault_parameters`; checked when the
        scenario becomes a configuration).
    factor : float
        Final value / nominal value, finite, > 0 and != 1.
    time : float or None
        Start [s]; None: the default fault time given to :meth:`Scenario.config`.
    ramp : float
        Duration [s] of a linear drift to the final value (0: a step).
    end : float or None
        End [s] of an intermittent fault (back to nominal then); None: permanent.
    """

    parameter: str
    factor: float
    time: float | None = None
    ramp: float = 0.0
    end: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.parameter, str) or not self.parameter:
            raise ValueError(f"parameter must be a non-empty string, got {self.parameter!r}")
        f = check_positive(self.factor, "factor")
        if f == 1.0:
            raise ValueError("factor must differ from 1 (a factor of 1 is no fault)")
        object.__setattr__(self, "factor", f)
        if self.time is not None:
            object.__setattr__(self, "time", check_positive(self.time, "time", allow_zero=True))
        object.__setattr__(self, "ramp", check_positive(self.ramp, "ramp", allow_zero=True))
        if self.end is not None:
            end = check_positive(self.end, "end")
            if self.time is not None and end <= self.time:
                raise ValueError(f"end must be after the start {self.time:g} s, got {end:g}")
            object.__setattr__(self, "end", end)

    @property
    def sign(self) -> int:
        """+1 for an increase, -1 for a decrease."""
        return 1 if self.factor > 1.0 else -1

    @property
    def label(self) -> str:
        """``"R+"``, ``"Kp-"``... (:func:`fault_label`)."""
        return fault_label(self.parameter, self.sign)

    @property
    def spec(self) -> str:
        """Canonical spelling, ``"R*1.5@840~300"``."""
        s = f"{self.parameter}*{_num(self.factor)}"
        if self.time is not None:
            s += f"@{_num(self.time)}"
        if self.ramp:
            s += f"~{_num(self.ramp)}"
        if self.end is not None:
            s += f"..{_num(self.end)}"
        return s

    def start(self, fault_time: float = FAULT_TIME) -> float:
        """Start [s]: ``time``, or ``fault_time`` when the profile uses the default."""
        return float(fault_time) if self.time is None else self.time

    def fault(self, fault_time: float = FAULT_TIME) -> Fault:
        """The :class:`~fdi_repro.loop.simulation.Fault` of the loop configuration."""
        return Fault(self.parameter, self.factor, self.start(fault_time), self.ramp, self.end)

    def in_force(self, t: float, fault_time: float = FAULT_TIME) -> bool:
        """Whether the fault acts at time ``t`` [s] (from its start, before its end)."""
        return self.start(fault_time) <= t and (self.end is None or t < self.end)


@dataclass(frozen=True)
class Scenario:
    """A scenario: a fault schedule and the operating conditions of its runs.

    Parameters
    ----------
    name : str
        Its name in tables and files; empty (the default): the canonical spelling :attr:`spec`.
    faults : tuple of FaultProfile
        The schedule (empty: fault-free).  Faults on one parameter multiply.
    conditions : Conditions
        Noise, dither, reference, load, D/A and run length.
    """

    name: str = ""
    faults: tuple[FaultProfile, ...] = ()
    conditions: Conditions = Conditions()

    def __post_init__(self) -> None:
        if isinstance(self.faults, FaultProfile) or not isinstance(self.faults, (tuple, list)):
            raise ValueError(f"faults must be a sequence of FaultProfile, got {self.faults!r}")
        if not all(isinstance(f, FaultProfile) for f in self.faults):
            raise ValueError("faults must be a sequence of FaultProfile")
        object.__setattr__(self, "faults", tuple(self.faults))
        if not isinstance(self.conditions, Conditions):
            raise ValueError(f"conditions must be Conditions, got {self.conditions!r}")
        if not isinstance(self.name, str):
            raise ValueError(f"name must be a string, got {self.name!r}")
        object.__setattr__(self, "name", self.name.strip() or self.spec)

    @property
    def spec(self) -> str:
        """Canonical spelling (``parse_scenario(s.spec)`` equals ``s`` renamed to its spec)."""
        head = "+".join(f.spec for f in self.faults) if self.faults else "nominal"
        return ",".join((head,) + self.conditions.specs)

    @property
    def is_fault(self) -> bool:
        """Whether the schedule holds a fault."""
        return bool(self.faults)

    @property
    def single(self) -> FaultProfile | None:
        """The scenario's only fault (a step, a drift or an intermittent fault), or None for
        no fault or several."""
        return self.faults[0] if len(self.faults) == 1 else None

    @property
    def parameters(self) -> tuple[str, ...]:
        """The faulty parameters, in schedule order, each once."""
        return tuple(dict.fromkeys(f.parameter for f in self.faults))

    @property
    def label(self) -> str:
        """The truth for a scheme that knows every parameter: ``"R+"``, ``"none"``,
        ``"unknown"`` (two parameters faulty at the end)."""
        return self.truth(self.parameters)

    def truth_at(self, t: float, known: Sequence[str], fault_time: float = FAULT_TIME) -> str:
        """The truth at time ``t`` [s] for a scheme that knows the parameters ``known``.

        ``"none"`` when no parameter differs from nominal at ``t``; the :func:`fault_label` of
        the one that does (a drift counts from its start, with its final sign; faults on one
        parameter combine by their product) when ``known`` has it; ``"unknown"`` when it does
        not, or when two parameters differ at once.
        """
        net: dict[str, float] = {}
        for f in self.faults:
            if f.in_force(t, fault_time):
                net[f.parameter] = net.get(f.parameter, 1.0) * f.factor
        changed = [(p, m) for p, m in net.items() if m != 1.0]
        if not changed:
            return "none"
        if len(changed) > 1 or changed[0][0] not in tuple(known):
            return "unknown"
        p, m = changed[0]
        return fault_label(p, 1 if m > 1.0 else -1)

    def truth(self, known: Sequence[str], fault_time: float = FAULT_TIME) -> str:
        """The truth at the end of the run (after every change of the schedule): the label a
        correct single-fault diagnosis gives, ``"none"`` or ``"unknown"`` (:meth:`truth_at`)."""
        return self.truth_at(math.inf, known, fault_time)

    def changes(self, fault_time: float = FAULT_TIME) -> tuple[float, ...]:
        """The instants [s] at which the truth may change: starts and ends, sorted."""
        ts = {f.start(fault_time) for f in self.faults}
        ts |= {f.end for f in self.faults if f.end is not None}
        return tuple(sorted(ts))

    def intervals(
        self, known: Sequence[str], fault_time: float = FAULT_TIME
    ) -> tuple[tuple[float, float, str], ...]:
        """The truth over time: ``(from [s], to [s], label)`` pieces covering ``[0, inf)``,
        consecutive pieces with different labels (``to`` of the last is ``inf``)."""
        edges = [0.0] + [t for t in self.changes(fault_time) if t > 0.0] + [math.inf]
        out: list[tuple[float, float, str]] = []
        for a, b in zip(edges[:-1], edges[1:]):
            lab = self.truth_at(a, known, fault_time)
            if out and out[-1][2] == lab:
                out[-1] = (out[-1][0], b, lab)
            else:
                out.append((a, b, lab))
        return tuple(out)

    def onset(self, fault_time: float = FAULT_TIME) -> float | None:
        """Start [s] of the first fault (None: no fault)."""
        return min((f.start(fault_time) for f in self.faults), default=None)

    def onset_step(self, base: LoopConfig, fault_time: float = FAULT_TIME) -> int:
        """Sample of the first fault in the run of :meth:`config` (``K``: no fault)."""
        cfg = self.config(base, fault_time)
        t = self.onset(fault_time)
        return cfg.n_samples if t is None else min(cfg.step(t), cfg.n_samples)

    def drift_end(self, fault_time: float = FAULT_TIME) -> float | None:
        """End [s] of the last drift (start + ramp; None: no drift), from which a drift's label
        is judged."""
        ends = [f.start(fault_time) + f.ramp for f in self.faults if f.ramp > 0]
        return max(ends, default=None)

    def intermittent_end(self, fault_time: float = FAULT_TIME) -> float | None:
        """End [s] of the last intermittent fault (None: none), after which its label must
        be cleared."""
        return max((f.end for f in self.faults if f.end is not None), default=None)

    def config(self, base: LoopConfig = LoopConfig(), fault_time: float = FAULT_TIME) -> LoopConfig:
        """Loop configuration of this scenario: ``base`` under its conditions, with its faults
        (a fault without a time starts at ``fault_time``).  Memoised: a Monte Carlo asks for it
        per run.

        Raises
        ------
        ValueError
            Naming ``scenarios`` and the scenario: a parameter the loop does not have, a time
            outside the run, an intermittent fault ending before it starts, a loop that cannot
            be discretised or a steady start outside the actuator range (refused before any
            run).
        """
        if not isinstance(base, LoopConfig):
            raise ValueError(f"base must be a LoopConfig, got {type(base).__name__}")
        return _config(self, base, float(check_positive(fault_time, "fault_time")))


def _check_schedule(s: Scenario, cfg: LoopConfig, fault_time: float) -> None:
    """Refuse a fault the loop does not have, and what would never happen in the run."""
    T = cfg.duration
    for f in s.faults:
        if f.parameter not in cfg.fault_parameters:
            raise ValueError(
                f"unknown parameter {f.parameter!r}; choose from {cfg.fault_parameters}"
            )
        t0 = f.start(fault_time)
        what = "start" if f.time is not None else "start (the default fault time)"
        if t0 >= T:
            raise ValueError(
                f"the {f.parameter} fault's {what} {t0:g} s is outside the {T:g} s run"
            )
        if f.end is not None and f.end <= t0:
            raise ValueError(
                f"the {f.parameter} fault ends at {f.end:g} s, before its {what} {t0:g} s"
            )
        if f.end is not None and f.end >= T:
            raise ValueError(
                f"the {f.parameter} fault's end {f.end:g} s is outside the {T:g} s run"
            )
    for name, sched in (("reference step", cfg.reference_steps), ("load", cfg.load_torque)):
        for t, _ in sched:
            if t >= T:
                raise ValueError(f"the {name} at {t:g} s is outside the {T:g} s run")


@lru_cache(maxsize=1024)
def _config(s: Scenario, base: LoopConfig, fault_time: float) -> LoopConfig:
    try:
        cfg = s.conditions.apply(base.nominal())
        _check_schedule(s, cfg, fault_time)
        if s.faults:
            cfg = replace(cfg, faults=tuple(f.fault(fault_time) for f in s.faults))
        _, _, steady = run_plan(cfg)  # a loop that cannot be simulated: refused now
        c = cfg.controller
        if steady is not None and not (c.u_min <= steady[0] <= c.u_max):
            raise ValueError(
                f"the steady start needs u = {steady[0]:.3g}, outside the actuator range "
                f"[{c.u_min:g}, {c.u_max:g}] (reference {cfg.reference:g})"
            )
    except ValueError as exc:
        raise ValueError(f"scenarios: {s.name!r}: {exc}") from None
    return cfg


# --------------------------------------------------------------------------- the grammar
#: What :func:`parse_scenario` reads: a Scenario, its spelling (``"nominal"``, ``"R*1.5"``...),
#: or a tuple ``(parameter, factor)`` or ``(name, parameter, factor)`` (parameter None: no fault).
ScenarioSpec = Scenario | str | tuple[str | None, float] | tuple[str, str | None, float]

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_FAULT = re.compile(
    r"(?P<p>[^*]*)\*(?P<f>[^@~]*?)(?:@(?P<t>[^~]*?))?(?:~(?P<r>[^@]*?))?(?:\.\.(?P<e>[^@~]*))?"
)
_CONDITION = re.compile(r"(?P<k>[A-Za-z_]\w*)\s*(?P<op>[*=])\s*(?P<v>[^@]*?)(?:@(?P<t>.*))?")
#: The conditions of the grammar, as written.
CONDITIONS = (
    "noise*S",
    "dither*S",
    "reference=R[@T]",
    "load=L[@T]",
    "da_bits=B",
    "model=P*F[:P*F...]",
    "duration=D",
)


def _number(text: str | None, what: str) -> float:
    """A decimal number (no underscores, no inf/nan), or ValueError naming ``what``."""
    t = (text or "").strip()
    if not _NUMBER.fullmatch(t):
        raise ValueError(f"bad {what} {t!r} (a decimal number)")
    v = float(t)
    if not math.isfinite(v):
        raise ValueError(f"bad {what} {t!r} (not finite)")
    return v


def _fault(term: str) -> FaultProfile:
    m = _FAULT.fullmatch(term)
    if m is None:
        raise ValueError(
            f"bad fault {term!r}; write PARAMETER*FACTOR[@TIME][~RAMP][..END] or 'nominal'"
        )
    par = m["p"].strip()
    if par not in FAULT_PARAMETERS:
        raise ValueError(f"unknown parameter {par!r} in {term!r}; choose from {FAULT_PARAMETERS}")
    factor = _number(m["f"], f"factor of {par}")
    if factor <= 0 or factor == 1.0:
        raise ValueError(f"factor of {par} must be > 0 and != 1, got {m['f'].strip()!r}")
    time = None if m["t"] is None else _number(m["t"], f"time of {par}")
    if time is not None and time < 0:
        raise ValueError(f"time of {par} must be >= 0 s, got {m['t'].strip()!r}")
    ramp = 0.0 if m["r"] is None else _number(m["r"], f"ramp of {par}")
    if m["r"] is not None and ramp <= 0:
        raise ValueError(f"ramp of {par} must be > 0 s, got {m['r'].strip()!r}")
    end = None if m["e"] is None else _number(m["e"], f"end of {par}")
    if end is not None and time is not None and end <= time:
        raise ValueError(f"end of {par} ({_num(end)} s) must be after its start ({_num(time)} s)")
    if end is not None and end <= 0:
        raise ValueError(f"end of {par} must be > 0 s, got {m['e'].strip()!r}")
    return FaultProfile(par, factor, time, ramp, end)


def _model_term(term: str) -> tuple[str, float]:
    """``P*F`` of the ``model`` condition."""
    p, star, f = term.strip().partition("*")
    if not star or not p.strip():
        raise ValueError(f"bad model term {term.strip()!r}; write model=P*F[:P*F...]")
    factor = _number(f, f"model factor of {p.strip()}")
    if factor <= 0:
        raise ValueError(f"model factor of {p.strip()} must be > 0, got {f.strip()!r}")
    return p.strip(), factor


def _conditions(parts: Sequence[str]) -> Conditions:
    kw: dict[str, object] = {}
    steps: list[tuple[float, float]] = []
    load: list[tuple[float, float]] = []
    for part in parts:
        m = _CONDITION.fullmatch(part)
        key = None if m is None else (m["k"], m["op"], m["t"] is not None)
        ok = {
            ("noise", "*", False),
            ("dither", "*", False),
            ("reference", "=", False),
            ("reference", "=", True),
            ("load", "=", False),
            ("load", "=", True),
            ("da_bits", "=", False),
            ("model", "=", False),
            ("duration", "=", False),
        }
        if m is None or key not in ok:
            raise ValueError(f"unknown condition {part!r}; use {', '.join(CONDITIONS)}")
        k = m["k"]
        if k == "da_bits":
            if not m["v"].strip().isdigit():
                raise ValueError(f"bad da_bits {m['v'].strip()!r} (an integer 1 to 52)")
            value: object = int(m["v"])
        elif k == "model":
            value = tuple(_model_term(t) for t in m["v"].split(":"))
        else:
            value = _number(m["v"], k)
        if k == "reference" and m["t"] is not None:
            steps.append((_number(m["t"], "time of the reference step"), float(value)))  # type: ignore[arg-type]
            continue
        if k == "load":
            t = 0.0 if m["t"] is None else _number(m["t"], "time of the load")
            load.append((t, float(value)))  # type: ignore[arg-type]
            continue
        if k in kw:
            raise ValueError(f"condition {k!r} given twice")
        kw[k] = value
    return Conditions(reference_steps=tuple(steps), load=tuple(load), **kw)  # type: ignore[arg-type]


def _parse(text: str) -> Scenario:
    s = text.strip().replace("×", "*")
    head, *rest = [p.strip() for p in s.split(",")]
    if not head:
        raise ValueError("empty scenario; use 'nominal' or PARAMETER*FACTOR...")
    cond = _conditions(rest)
    faults: tuple[FaultProfile, ...] = ()
    if head != "nominal":
        # '+' joins faults; the '+' of an exponent (1e+300) is followed by a digit
        faults = tuple(_fault(t.strip()) for t in re.split(r"\+(?=\s*[A-Za-z_])", head))
    sc = Scenario("", faults, cond)
    if cond.duration is not None:  # the run length is known: check the times now
        _check_times(sc, cond.duration)
    return sc


def _check_times(sc: Scenario, T: float) -> None:
    for f in sc.faults:
        for what, t in (("time", f.time), ("end", f.end)):
            if t is not None and t >= T:
                raise ValueError(
                    f"{what} of {f.parameter} ({_num(t)} s) is outside the {_num(T)} s run"
                )
    for what, sched in (
        ("reference step", sc.conditions.reference_steps),
        ("load", sc.conditions.load),
    ):
        for t, _ in sched:
            if t >= T:
                raise ValueError(f"the {what} at {_num(t)} s is outside the {_num(T)} s run")


def parse_scenario(spec: ScenarioSpec) -> Scenario:
    """Scenario from its spelling (the grammar of the module docstring), a tuple
    ``(parameter, factor)`` or ``(name, parameter, factor)`` (a step at the default time; the
    name is not used: it is rebuilt from the others), or a Scenario.

    Raises
    ------
    ValueError
        One line naming ``scenarios``, the spec and its wrong part: an unknown parameter (the
        valid ones listed), a factor <= 0 or == 1, a time outside the run (when the spec gives
        the duration; otherwise when it becomes a configuration), a ramp <= 0, an end before
        its start, an unknown condition (the valid ones listed), a number Python would read
        but the grammar does not (``1_5``, ``inf``), a non-number.

    Examples
    --------
    >>> parse_scenario("R×1.5@840~300,noise*3").spec
    'R*1.5@840~300,noise*3'
    >>> parse_scenario("R*1.25+Kp*0.75").truth(("R", "Kp"))
    'unknown'
    """
    if isinstance(spec, Scenario):
        return spec
    if isinstance(spec, tuple) and len(spec) in (2, 3):
        par, fac = spec[-2], spec[-1]
        if par is None:
            return Scenario()
        try:
            if par not in FAULT_PARAMETERS:
                raise ValueError(f"unknown parameter {par!r}; choose from {FAULT_PARAMETERS}")
            return Scenario("", (FaultProfile(par, fac),))
        except ValueError as exc:
            raise ValueError(f"scenarios: {spec!r}: {exc}") from None
    if not isinstance(spec, str):
        raise ValueError(f"scenarios: cannot read scenario {spec!r}")
    try:
        return _parse(spec)
    except ValueError as exc:
        raise ValueError(f"scenarios: {spec!r}: {exc}") from None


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
