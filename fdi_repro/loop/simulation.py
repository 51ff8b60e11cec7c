"""Hybrid closed-loop simulation of paper Fig. 1 (sections II.B, III.B–C), batched over runs.

The loop, per sample ``k`` (period ``Ts``), in normalised units::

    r(k) = r0(k) + dither(k)                   dither ~ N(0, dither_var)   (III.B: 1e-4)
    y(k) = Ks * omega(k Ts) + v(k)             v ~ N(0, noise_var)         (III.B: 1e-7, Ks = 4)
    u(k) = Q(PI(r(k) - y(k)))                  saturated to [0, 1], anti-windup (controller.py)
    u_a(t) = Ka * u(k - d)  for  k Ts <= t < (k+1) Ts   (D/A zero-order hold, loop delay d)

The continuous motor (eq. 15, physical state ``[i_a, omega]``) is advanced over each period with
its exact zero-order-hold model, so the samples equal those of a continuous-time simulation
(Simulink's hybrid model in III.C) to rounding error; a parameter fault switches the continuous
model at a sample instant and the current and speed carry over.

Beyond the paper, and bit-identical to it when unused: reference steps (``r0(k)``,
:attr:`LoopConfig.reference_steps`; the paper's ``r0`` is constant), a load disturbance entering
the plant beside ``u_a`` (:attr:`LoopConfig.load_torque`, the DC motor's load torque) and a
D/A quantiser ``Q`` of ``2**da_bits`` levels (:attr:`LoopConfig.da_bits`; the paper's D/A is
ideal).  The discretised coefficients of a configuration, and the checks that refuse one that
cannot be simulated, are in :mod:`fdi_repro.loop.discrete`; the record in
:mod:`fdi_repro.loop.record`.

The loop transport delay ``d`` (samples) is not in eq. (15); see :mod:`fdi_repro.studies.loopdelay`
for the evidence behind the default ``d = 5`` (pure delay of the closed loop r -> y of ``d + 1 = 6``
samples, the paper's ``nk = 6``).

Runs are vectorised: every array carries a leading run axis ``N`` and only time is looped.  Each
run draws its dither and sensor noise from its own generator, so a run gives the same record
whether it is simulated alone or in a batch.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .._engine import loop as _loop
from .._validate import check_int, check_positive
from .controller import ANTIWINDUP_SCHEMES, PIController, RelayLaw
from .discrete import n_states, run_plan
from .discrete import steady_state as steady_state  # re-exported: its home before discrete.py
from .plant import MOTOR_PARAMETERS, DCMotor, Plant, check_plant
from .record import Seed, SimRecord

__all__ = [
    "FAULT_PARAMETERS",
    "LOOP_PARAMETERS",
    "Fault",
    "LoopConfig",
    "simulate",
    "make_generators",
]

#: Loop parameters that are not plant parameters but may still be faulted.
LOOP_PARAMETERS = ("Kp", "Ti", "sensor_gain", "actuator_gain")
#: Every parameter a :class:`Fault` (or an influence vector) may target in the paper's loop
#: (another plant brings its own ``parameter_names``, see :attr:`LoopConfig.fault_parameters`).
FAULT_PARAMETERS = MOTOR_PARAMETERS + LOOP_PARAMETERS


@dataclass(frozen=True)
class Fault:
    """A parametric fault: a multiplicative change of one parameter, abrupt or as a ramp,
    permanent or intermittent.

    Parameters
    ----------
    parameter : str
        A plant parameter (motor ``R``, ``J``... see :attr:`LoopConfig.fault_parameters`) or a
        loop parameter (:data:`LOOP_PARAMETERS`, e.g. the controller gain ``Kp``).  Checked
        against the plant by :class:`LoopConfig`.
    factor : float
        Final value = factor * nominal value (F1a: ``R`` by 1.5, F1b: ``R`` by 0.5).
    time : float
        Fault time [s]; the change starts at the first sample instant ``k0 Ts >= time``.
    ramp : float
        Duration [s] of a linear drift from the nominal to the final value (0: abrupt, the
        paper's faults).  Over the ``n = ceil(ramp / Ts)`` samples from ``k0`` the multiplier is
        ``1 + (factor - 1) (k - k0 + 1) / n``.
    end : float or None
        End of an intermittent fault [s]: from the first sample instant ``k1 Ts >= end`` the
        parameter is back at its nominal value (a drift not finished by then is cut short).
        None: the fault is permanent.
    """

    parameter: str
    factor: float
    time: float
    ramp: float = 0.0
    end: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.parameter, str) or not self.parameter:
            raise ValueError(f"parameter must be a non-empty string, got {self.parameter!r}")
        object.__setattr__(self, "factor", check_positive(self.factor, "factor"))
        object.__setattr__(self, "time", check_positive(self.time, "time", allow_zero=True))
        object.__setattr__(self, "ramp", check_positive(self.ramp, "ramp", allow_zero=True))
        if self.end is not None:
            end = check_positive(self.end, "end")
            if end <= self.time:
                raise ValueError(
                    f"end must be after the fault time {self.time:g} s, got {self.end!r}"
                )
            object.__setattr__(self, "end", end)

    @property
    def sign(self) -> int:
        """+1 for an increase, -1 for a decrease, 0 for a factor of exactly 1."""
        return int(np.sign(self.factor - 1.0))

    def multiplier(self, k: int, k0: int, Ts: float, k1: int | None = None) -> float:
        """Multiplier of the nominal value at sample ``k`` for a fault acting on samples
        ``k0 <= k < k1`` (``k1`` None: to the end of the run)."""
        if k < k0 or (k1 is not None and k >= k1):
            return 1.0
        n = int(math.ceil(self.ramp / Ts - 1e-9))
        if n <= 0 or k - k0 + 1 >= n:
            return self.factor
        return 1.0 + (self.factor - 1.0) * (k - k0 + 1) / n


@dataclass(frozen=True)
class LoopConfig:
    """Everything that defines one closed-loop experiment (paper III.B–C defaults).

    Parameters
    ----------
    motor : Plant
        Nominal plant: the paper's DC motor (eq. 15) by default, or any object implementing
        :class:`fdi_repro.loop.plant.Plant`.
    controller : PIController
        PI controller (Kp = 1.69, Ti = 6.42 s).
    Ts : float
        Sampling period [s] (1/3 s).
    duration : float
        Experiment length [s] (1200 s).
    reference : float
        Constant reference level ``r0`` in normalised units.  The paper does not state it;
        0.5, the middle of the normalised range [0, 1], keeps the actuator away from its
        limits for the nominal plant and both R faults.
    dither_var : float
        Variance of the white dither added to ``r(k)`` (1e-4).
    noise_var : float
        Variance of the white sensor noise added to ``y(k)`` (1e-7).
    sensor_gain : float
        Ks (4, "to have a closed-loop unitary static gain").
    actuator_gain : float
        Ka (1).
    delay : int
        Loop transport delay ``d`` [samples] between the controller output and the motor
        voltage (see :mod:`fdi_repro.studies.loopdelay`).
    faults : tuple of Fault
        Fault schedule (empty for a nominal run).
    initial : {"steady", "rest"}
        Start at the operating-point equilibrium ("the system is working in steady-state",
        II.D) or with the motor at rest and the integrator empty.
    reference_steps : tuple of (float, float)
        Reference changes ``(time [s], new level)``: from the first sample at or after ``time``
        the reference (before dither) is the new level.  Empty (the paper's): ``reference``
        throughout.  The steady start is that of ``reference``.
    load_torque : tuple of (float, float)
        Load disturbance ``(time [s], level)``, piecewise constant from each time on (0 before
        the first), held over each period: for the DC motor a load torque ``T_L`` [N m] in
        ``J domega/dt = Km i - Kf omega - T_L``
        (:meth:`fdi_repro.loop.plant.DCMotor.disturbance_input`).  Not a parametric fault.
        A level at time 0 is part of the steady start.  Empty (the paper's): no load.
    da_bits : int or None
        Resolution of the D/A converter on the actuator range ``[u_min, u_max]``
        (``2**da_bits`` levels, 1 to 52 bits): the motor receives, and the record holds, the
        quantised controller output; the controller's own state is not quantised.  None (the
        paper's): an ideal D/A.
    """

    motor: Plant = field(default_factory=DCMotor)
    controller: PIController = field(default_factory=PIController)
    Ts: float = 1.0 / 3.0
    duration: float = 1200.0
    reference: float = 0.5
    dither_var: float = 1e-4
    noise_var: float = 1e-7
    sensor_gain: float = 4.0
    actuator_gain: float = 1.0
    delay: int = 5
    faults: tuple[Fault, ...] = ()
    initial: Literal["steady", "rest"] = "steady"
    reference_steps: tuple[tuple[float, float], ...] = ()
    load_torque: tuple[tuple[float, float], ...] = ()
    da_bits: int | None = None

    def __post_init__(self) -> None:
        check_plant(self.motor, "motor")
        if not isinstance(self.controller, PIController):
            raise ValueError(
                f"controller must be a PIController, got {type(self.controller).__name__}"
            )
        for name in ("Ts", "duration", "sensor_gain", "actuator_gain"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        for name in ("dither_var", "noise_var"):
            object.__setattr__(
                self, name, check_positive(getattr(self, name), name, allow_zero=True)
            )
        object.__setattr__(self, "reference", _finite(self.reference, "reference"))
        object.__setattr__(self, "delay", check_int(self.delay, "delay", minimum=0))
        if isinstance(self.faults, Fault) or not isinstance(self.faults, (tuple, list)):
            raise ValueError(f"faults must be a sequence of Fault, got {self.faults!r}")
        faults = tuple(self.faults)
        if not all(isinstance(f, Fault) for f in faults):
            raise ValueError("faults must be a sequence of Fault")
        allowed = self.fault_parameters
        for f in faults:
            if f.parameter not in allowed:
                raise ValueError(f"faults: parameter must be one of {allowed}, got {f.parameter!r}")
        object.__setattr__(self, "faults", faults)
        if self.initial not in ("steady", "rest"):
            raise ValueError(f"initial must be 'steady' or 'rest', got {self.initial!r}")
        for name in ("reference_steps", "load_torque"):
            object.__setattr__(self, name, _schedule(getattr(self, name), name))
        if self.da_bits is not None:
            bits = check_int(self.da_bits, "da_bits", minimum=1)
            if bits > 52:  # below the resolution of a double on [0, 1]: an ideal D/A
                raise ValueError(f"da_bits must be <= 52 (or None: ideal), got {bits}")
            object.__setattr__(self, "da_bits", bits)
        if self.n_samples < 2:
            raise ValueError(f"duration must cover at least 2 samples of Ts, got {self.duration!r}")
        for f in faults:
            k1 = self.end_step(f)
            if k1 is not None and k1 <= self.fault_step(f):
                raise ValueError(
                    f"faults: the {f.parameter} fault from {f.time:g} s ends at {f.end:g} s, "
                    f"before its first sample acts (Ts = {self.Ts:g} s)"
                )

    @property
    def plant(self) -> Plant:
        """The plant (the field is named ``motor`` after the paper's)."""
        return self.motor

    @property
    def fault_parameters(self) -> tuple[str, ...]:
        """Parameters a fault or an influence vector may target: the plant's, then the loop's."""
        return tuple(self.motor.parameter_names) + LOOP_PARAMETERS

    @property
    def n_samples(self) -> int:
        """Number of samples ``K = round(duration / Ts)``."""
        return int(round(self.duration / self.Ts))

    def step(self, time: float) -> int:
        """First sample ``k`` with ``k Ts >= time`` (the instant an event at ``time`` acts)."""
        return int(math.ceil(time / self.Ts - 1e-9))

    def fault_step(self, fault: Fault) -> int:
        """Sample index at which ``fault`` takes effect (first ``k`` with ``k Ts >= time``)."""
        return self.step(fault.time)

    def end_step(self, fault: Fault) -> int | None:
        """First sample at which an intermittent ``fault`` no longer acts (None: permanent)."""
        return None if fault.end is None else self.step(fault.end)

    def in_force(self, fault: Fault, k: int) -> bool:
        """Whether ``fault`` acts at sample ``k`` (from its step, before its end step)."""
        k1 = self.end_step(fault)
        return self.fault_step(fault) <= k and (k1 is None or k < k1)

    def late_events(self) -> tuple[str, ...]:
        """The faults, reference steps and load levels scheduled at or after the end of the
        run (they never act), described; empty when every event happens inside the run."""
        K = self.n_samples
        out = [
            f"the {f.parameter} fault at {f.time:g} s"
            for f in self.faults
            if self.fault_step(f) >= K
        ]
        for name, sched in (("reference step", self.reference_steps), ("load", self.load_torque)):
            out += [f"the {name} at {t:g} s" for t, _ in sched if self.step(t) >= K]
        return tuple(out)

    def value(self, name: str) -> float:
        """Nominal value of a parameter named in :attr:`fault_parameters`."""
        if name in self.motor.parameter_names:
            return float(getattr(self.motor, name))
        if name in ("Kp", "Ti"):
            return getattr(self.controller, name)
        if name in ("sensor_gain", "actuator_gain"):
            return getattr(self, name)
        raise ValueError(f"name must be one of {self.fault_parameters}, got {name!r}")

    def scaled(self, name: str, factor: float) -> LoopConfig:
        """Copy with the *nominal* value of parameter ``name`` multiplied by ``factor``."""
        factor = check_positive(factor, "factor")
        if name in self.motor.parameter_names:
            return replace(self, motor=self.motor.scaled(name, factor))
        change: dict[str, Any] = {name: self.value(name) * factor}
        if name in ("Kp", "Ti"):
            return replace(self, controller=replace(self.controller, **change))
        if name in ("sensor_gain", "actuator_gain"):
            return replace(self, **change)
        raise ValueError(f"name must be one of {self.fault_parameters}, got {name!r}")

    def with_fault(
        self,
        parameter: str,
        factor: float,
        time: float,
        ramp: float = 0.0,
        end: float | None = None,
    ) -> LoopConfig:
        """Copy with one more fault in the schedule."""
        return replace(self, faults=self.faults + (Fault(parameter, factor, time, ramp, end),))

    def nominal(self) -> LoopConfig:
        """Copy with the fault schedule emptied."""
        return replace(self, faults=())

    def change_steps(self) -> tuple[int, ...]:
        """Samples ``< K`` at which some parameter changes (each sample of a ramp, the end of
        an intermittent fault)."""
        steps: set[int] = set()
        K = self.n_samples
        for f in self.faults:
            k0, k1 = self.fault_step(f), self.end_step(f)
            n = max(1, int(math.ceil(f.ramp / self.Ts - 1e-9)))
            stop = min(k0 + n, K) if k1 is None else min(k0 + n, k1, K)
            steps.update(range(k0, stop))
            if k1 is not None and k1 < K:
                steps.add(k1)
        return tuple(sorted(steps))

    def multipliers(self, k: int) -> tuple[tuple[str, float], ...]:
        """``(parameter, multiplier)`` of every parameter changed at sample ``k`` (product over
        faults on the same parameter), sorted by name."""
        out: dict[str, float] = {}
        for f in self.faults:
            m = f.multiplier(k, self.fault_step(f), self.Ts, self.end_step(f))
            if m != 1.0:
                out[f.parameter] = out.get(f.parameter, 1.0) * m
        return tuple(sorted(out.items()))

    def at_step(self, k: int) -> LoopConfig:
        """Fault-free configuration whose nominal values are those in force at sample ``k``."""
        cfg = self.nominal()
        for name, m in self.multipliers(k):
            cfg = cfg.scaled(name, m)
        return cfg

    def fault_signal(self) -> NDArray[np.int8]:
        """True fault signal (K,) of :attr:`SimRecord.fault`: at each sample the sign of the
        fault in force, 0 when none is; with several in force (a joint fault, or a second fault
        while the first still acts) the sign of the one that started first (schedule order
        between faults starting at one sample)."""
        K = self.n_samples
        out = np.zeros(K, dtype=np.int8)
        order = sorted(range(len(self.faults)), key=lambda i: (self.fault_step(self.faults[i]), i))
        for i in reversed(order):  # the earliest painted last: it wins where several act
            f = self.faults[i]
            k1 = self.end_step(f)
            out[min(self.fault_step(f), K) : K if k1 is None else min(k1, K)] = f.sign
        return out

    def reference_profile(self) -> NDArray[np.float64]:
        """Reference level before dither at every sample (K,): ``reference``, then each step's
        level from its sample on."""
        K = self.n_samples
        out = np.full(K, self.reference)
        for t, level in self.reference_steps:
            out[min(self.step(t), K) :] = level
        return out

    def load_profile(self) -> NDArray[np.float64]:
        """Load disturbance at every sample (K,): 0, then each level from its sample on."""
        K = self.n_samples
        out = np.zeros(K)
        for t, level in self.load_torque:
            out[min(self.step(t), K) :] = level
        return out


def _finite(value: object, name: str) -> float:
    """``value`` as a finite float (a bool refused), else ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if not np.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def _schedule(value: object, name: str) -> tuple[tuple[float, float], ...]:
    """A schedule of ``(time >= 0, finite level)`` pairs, sorted by time, times distinct."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (tuple, list)):
        raise ValueError(f"{name} must be a sequence of (time, level) pairs, got {value!r}")
    out = []
    for item in value:
        if not isinstance(item, (tuple, list)) or len(item) != 2:
            raise ValueError(f"{name} must hold (time, level) pairs, got {item!r}")
        out.append(
            (check_positive(item[0], f"{name} time", allow_zero=True), _finite(item[1], name))
        )
    out.sort(key=lambda p: p[0])
    times = [t for t, _ in out]
    if len(set(times)) != len(times):
        raise ValueError(f"{name} has two levels at one time: {tuple(out)}")
    return tuple(out)


def make_generators(
    seeds: Seed | Sequence[Seed], n: int | None = None
) -> list[np.random.Generator]:
    """One ``numpy.random.Generator`` per run from an int, a generator, or a sequence of them."""
    seeds = _seed_list(seeds)
    if n is not None and len(seeds) == 1 and n > 1:
        raise ValueError("seeds: give one seed per run (a shared seed would repeat the noise)")
    out = []
    for s in seeds:
        if isinstance(s, np.random.Generator):
            out.append(s)
        elif isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0:
            out.append(np.random.default_rng(int(s)))
        else:
            raise ValueError(f"seeds must be non-negative ints or numpy Generators, got {s!r}")
    return out


def _seed_list(seeds: object) -> list:
    if isinstance(seeds, (int, np.integer, np.random.Generator)) and not isinstance(seeds, bool):
        return [seeds]
    if isinstance(seeds, (str, bytes)) or not isinstance(seeds, (Sequence, np.ndarray)):
        raise ValueError(
            "seeds must be a non-negative int, a numpy Generator or a sequence of them, "
            f"got {seeds!r}"
        )
    out = list(seeds)
    if not out:
        raise ValueError("seeds must not be empty")
    return out


def _broadcast(configs: object, seeds: object) -> tuple[tuple[LoopConfig, ...], list]:
    if isinstance(configs, LoopConfig):
        cfgs: tuple = (configs,)
    elif isinstance(configs, (Sequence, np.ndarray)) and not isinstance(configs, (str, bytes)):
        cfgs = tuple(configs)
    else:
        cfgs = ()
    if not cfgs or not all(isinstance(c, LoopConfig) for c in cfgs):
        raise ValueError(
            "config must be a LoopConfig or a non-empty sequence of LoopConfig, got "
            f"{type(configs).__name__}"
        )
    sds = _seed_list(seeds)
    n = max(len(cfgs), len(sds))
    if len(cfgs) not in (1, n) or len(sds) not in (1, n):
        raise ValueError(f"config and seeds have mismatched lengths {len(cfgs)} and {len(sds)}")
    if len(cfgs) == 1:
        cfgs = cfgs * n
    if len(sds) == 1 and n > 1:
        raise ValueError("seeds: give one seed per run (a shared seed would repeat the noise)")
    c0 = cfgs[0]
    nx = n_states(c0.motor)
    for c in cfgs[1:]:
        same = (
            c.Ts == c0.Ts
            and c.n_samples == c0.n_samples
            and c.delay == c0.delay
            and c.initial == c0.initial
            and c.controller.antiwindup == c0.controller.antiwindup
            and c.controller.u_min == c0.controller.u_min
            and c.controller.u_max == c0.controller.u_max
            and (c.motor is c0.motor or n_states(c.motor) == nx)
        )
        if not same:
            raise ValueError(
                "config: batched runs must share Ts, duration, delay, initial, the "
                "number of plant states and the controller's saturation and "
                "anti-windup scheme"
            )
    return cfgs, sds


def _check_finite(rec_arrays: tuple[np.ndarray, ...], cfgs: tuple[LoopConfig, ...]) -> None:
    """Refuse a simulation whose signals are not finite (an unstable discretised loop that
    overflowed), naming the run, the first sample and the faults in force there."""
    if all(np.isfinite(a).all() for a in rec_arrays):  # the common case: one cheap pass
        return
    bad = np.zeros(rec_arrays[0].shape, dtype=bool)
    for a in rec_arrays:
        bad |= ~np.isfinite(a.reshape(a.shape[0], a.shape[1], -1)).all(axis=2)
    j = int(np.argmax(bad.any(axis=1)))
    k = int(np.argmax(bad[j]))
    c = cfgs[j]
    ch = ", ".join(f"{p} x {m:g}" for p, m in c.multipliers(k)) or "the nominal parameters"
    raise ValueError(
        f"config: the simulated signals of run {j} are not finite from sample {k} "
        f"(t = {k * c.Ts:g} s) with {ch}: the discretised loop is unstable there"
    )


def simulate(
    config: LoopConfig | Sequence[LoopConfig],
    seeds: Seed | Sequence[Seed],
    law: RelayLaw | None = None,
) -> SimRecord:
    """Simulate the closed loop of Fig. 1 for a batch of runs (compiled kernel).

    Parameters
    ----------
    config : LoopConfig or sequence of LoopConfig
        One configuration for all runs, or one per run (they must share Ts, duration, delay,
        ``initial``, the number of plant states, the controller's saturation/anti-windup
        scheme; parameters, reference, noise levels, load, D/A resolution and fault schedules
        may differ).
    seeds : int, Generator, or sequence of them
        One per run; run ``i`` draws its dither then its sensor noise from its own generator.
    law : RelayLaw, optional
        Replaces the configured PI by a relay with hysteresis around the initial controller
        output (relay auto-tuning, :func:`fdi_repro.loop.tuning.relay_autotune`).

    Returns
    -------
    SimRecord
        ``N = max(len(config), len(seeds))`` runs.  A run's record does not depend on the
        batch it is simulated in, nor on the number of threads.

    Raises
    ------
    ValueError
        Naming ``config``, ``seeds`` or ``law`` for a bad argument; ``config`` for a loop that
        cannot be discretised (:func:`fdi_repro.loop.discrete.run_plan`: refused before the
        run) or whose simulated signals are not finite; ``reference`` for a steady start
        outside the actuator range.

    Warns
    -----
    UserWarning
        For a fault, reference step or load level scheduled at or after the end of the run (it
        never acts).

    Examples
    --------
    >>> from fdi_repro.loop.simulation import LoopConfig, simulate
    >>> rec = simulate(LoopConfig(duration=60.0), seeds=[0, 1])
    >>> rec.y.shape
    (2, 180)
    """
    if law is not None and not isinstance(law, RelayLaw):
        raise ValueError(
            f"law must be None (the configured PI) or a RelayLaw, got {type(law).__name__}"
        )
    cfgs, sds = _broadcast(config, seeds)
    gens = make_generators(sds)
    n, c0 = len(cfgs), cfgs[0]
    K, d = c0.n_samples, c0.delay
    ctrl = c0.controller
    # piecewise-constant coefficients per run (checked: refused here, before any run)
    plans = [run_plan(c) for c in cfgs]
    for c in dict.fromkeys(cfgs):
        if late := c.late_events():
            warnings.warn(
                f"config: {', '.join(late)} of a {c.duration:g} s run never acts",
                stacklevel=2,
            )

    r = np.empty((n, K))
    v = np.empty((n, K))
    load = np.zeros((n, K))
    for j, (c, g) in enumerate(zip(cfgs, gens)):
        _loop.draw_noise(
            g, c.reference_profile(), math.sqrt(c.dither_var), math.sqrt(c.noise_var), r[j], v[j]
        )
        if c.load_torque:
            load[j] = c.load_profile()

    S = max(len(pl[0]) for pl in plans)
    nx = n_states(c0.motor)
    seg_k = np.full((n, S), K + 1, dtype=np.int64)
    Ad = np.zeros((n, S, nx, nx))
    Bd = np.zeros((n, S, nx))
    C = np.zeros((n, S, nx))
    Ed = np.zeros((n, S, nx))
    coef = np.zeros((4, n, S))  # Ks, Kp, ki, kt
    x0 = np.zeros((n, nx))
    u0 = np.zeros(n)
    fault = np.zeros((n, K), dtype=np.int8)
    for j, (c, (steps, segs, steady)) in enumerate(zip(cfgs, plans)):
        for q, (k, seg) in enumerate(zip(steps, segs)):
            seg_k[j, q] = k
            Ad[j, q], Bd[j, q], C[j, q], Ed[j, q] = seg[:4]
            coef[:, j, q] = seg[4:]
        if steady is not None:
            u_ss, x_ss = steady
            if not (ctrl.u_min <= u_ss <= ctrl.u_max):
                raise ValueError(
                    f"reference {c.reference} needs u_ss = {u_ss:.3f}, outside the "
                    f"actuator range [{ctrl.u_min}, {ctrl.u_max}]"
                )
            x0[j] = x_ss
            u0[j] = u_ss
        if c.faults:
            fault[j] = c.fault_signal()
    if law is None:
        code, h, eps = ANTIWINDUP_SCHEMES.index(ctrl.antiwindup), 0.0, 0.0
    else:
        code, h, eps = _loop.LAW_RELAY, law.h, law.eps
        ctrl = replace(ctrl, u_min=law.u_min, u_max=law.u_max)
    span = ctrl.u_max - ctrl.u_min
    q_step = np.array([0.0 if c.da_bits is None else span / (2.0**c.da_bits - 1.0) for c in cfgs])

    y_out = np.empty((n, K))
    u_out = np.empty((n, K))
    x_out = np.empty((n, K, nx))
    _loop.simulate_loop(
        r,
        v,
        x0,
        u0,
        seg_k,
        Ad,
        Bd,
        C,
        coef[0],
        coef[1],
        coef[2],
        coef[3],
        code,
        float(ctrl.u_min),
        float(ctrl.u_max),
        float(h),
        float(eps),
        d,
        load,
        Ed,
        q_step,
        y_out,
        u_out,
        x_out,
    )
    _check_finite((y_out, u_out, x_out), cfgs)
    t = np.arange(K) * c0.Ts
    return SimRecord(
        t=t, r=r, y=y_out, u=u_out, x=x_out, fault=fault, configs=cfgs, seeds=tuple(sds)
    )
