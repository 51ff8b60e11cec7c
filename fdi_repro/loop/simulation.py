"""Hybrid closed-loop simulation of paper Fig. 1 (sections II.B, III.B–C), batched over runs.

The loop, per sample ``k`` (period ``Ts``), in normalised units::

    r(k) = r0 + dither(k)                      dither ~ N(0, dither_var)   (III.B: 1e-4)
    y(k) = Ks * omega(k Ts) + v(k)             v ~ N(0, noise_var)         (III.B: 1e-7, Ks = 4)
    u(k) = PI(r(k) - y(k))                     saturated to [0, 1], anti-windup (controller.py)
    u_a(t) = Ka * u(k - d)  for  k Ts <= t < (k+1) Ts   (D/A zero-order hold, loop delay d)

The continuous motor (eq. 15, physical state ``[i_a, omega]``) is advanced over each period with
its exact zero-order-hold model, so the samples equal those of a continuous-time simulation
(Simulink's hybrid model in III.C) to rounding error; a parameter fault switches the continuous
model at a sample instant and the current and speed carry over.

The loop transport delay ``d`` (samples) is not in eq. (15); see :mod:`fdi_repro.studies.loopdelay`
for the evidence behind the default ``d = 5`` (pure delay of the closed loop r -> y of ``d + 1 = 6``
samples, the paper's ``nk = 6``).

Runs are vectorised: every array carries a leading run axis ``N`` and only time is looped.  Each
run draws its dither and sensor noise from its own generator, so a run gives the same record
whether it is simulated alone or in a batch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .._engine import loop as _loop
from .._validate import check_int, check_positive
from .controller import ANTIWINDUP_SCHEMES, PIController, RelayLaw
from .plant import MOTOR_PARAMETERS, DCMotor, Plant, check_plant, plant_zoh

__all__ = [
    "FAULT_PARAMETERS",
    "LOOP_PARAMETERS",
    "Fault",
    "LoopConfig",
    "SimRecord",
    "simulate",
    "steady_state",
    "make_generators",
    "Seed",
]

#: Loop parameters that are not plant parameters but may still be faulted.
LOOP_PARAMETERS = ("Kp", "Ti", "sensor_gain", "actuator_gain")
#: Every parameter a :class:`Fault` (or an influence vector) may target in the paper's loop
#: (another plant brings its own ``parameter_names``, see :attr:`LoopConfig.fault_parameters`).
FAULT_PARAMETERS = MOTOR_PARAMETERS + LOOP_PARAMETERS
#: What seeds one run's noise: a non-negative integer or a numpy Generator.
Seed = int | np.integer[Any] | np.random.Generator


@dataclass(frozen=True)
class Fault:
    """A parametric fault: a multiplicative change of one parameter, abrupt or as a ramp.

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
    """

    parameter: str
    factor: float
    time: float
    ramp: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.parameter, str) or not self.parameter:
            raise ValueError(f"parameter must be a non-empty string, got {self.parameter!r}")
        object.__setattr__(self, "factor", check_positive(self.factor, "factor"))
        object.__setattr__(self, "time", check_positive(self.time, "time", allow_zero=True))
        object.__setattr__(self, "ramp", check_positive(self.ramp, "ramp", allow_zero=True))

    @property
    def sign(self) -> int:
        """+1 for an increase, -1 for a decrease, 0 for a factor of exactly 1."""
        return int(np.sign(self.factor - 1.0))

    def multiplier(self, k: int, k0: int, Ts: float) -> float:
        """Multiplier of the nominal value at sample ``k`` for a fault starting at ``k0``."""
        if k < k0:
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
        if (
            isinstance(self.reference, bool)
            or not isinstance(self.reference, (int, float, np.floating))
            or not np.isfinite(self.reference)
        ):
            raise ValueError(f"reference must be a finite number, got {self.reference!r}")
        object.__setattr__(self, "reference", float(self.reference))
        object.__setattr__(self, "delay", check_int(self.delay, "delay", minimum=0))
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
        if self.n_samples < 2:
            raise ValueError(f"duration must cover at least 2 samples of Ts, got {self.duration!r}")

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

    def fault_step(self, fault: Fault) -> int:
        """Sample index at which ``fault`` takes effect (first ``k`` with ``k Ts >= time``)."""
        return int(math.ceil(fault.time / self.Ts - 1e-9))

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
        self, parameter: str, factor: float, time: float, ramp: float = 0.0
    ) -> LoopConfig:
        """Copy with one more fault in the schedule."""
        return replace(self, faults=self.faults + (Fault(parameter, factor, time, ramp),))

    def nominal(self) -> LoopConfig:
        """Copy with the fault schedule emptied."""
        return replace(self, faults=())

    def change_steps(self) -> tuple[int, ...]:
        """Samples ``< K`` at which some parameter changes (each sample of a ramp)."""
        steps: set[int] = set()
        K = self.n_samples
        for f in self.faults:
            k0 = self.fault_step(f)
            n = max(1, int(math.ceil(f.ramp / self.Ts - 1e-9)))
            steps.update(k for k in range(k0, k0 + n) if k < K)
        return tuple(sorted(steps))

    def multipliers(self, k: int) -> tuple[tuple[str, float], ...]:
        """``(parameter, multiplier)`` of every parameter changed at sample ``k`` (product over
        faults on the same parameter), sorted by name."""
        out: dict[str, float] = {}
        for f in self.faults:
            m = f.multiplier(k, self.fault_step(f), self.Ts)
            if m != 1.0:
                out[f.parameter] = out.get(f.parameter, 1.0) * m
        return tuple(sorted(out.items()))

    def at_step(self, k: int) -> LoopConfig:
        """Fault-free configuration whose nominal values are those in force at sample ``k``."""
        cfg = self.nominal()
        for name, m in self.multipliers(k):
            cfg = cfg.scaled(name, m)
        return cfg


@dataclass(frozen=True)
class SimRecord:
    """Result of :func:`simulate` for ``N`` runs of ``K`` samples.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Sample instants ``k Ts`` [s].
    r, y, u : ndarray, shape (N, K)
        Reference (with dither), measured output (with noise), controller output.
    x : ndarray, shape (N, K, nx)
        Physical plant state at the sample instants (``[i_a, omega]`` for the DC motor).
    fault : ndarray of int8, shape (N, K)
        True fault signal: 0 before the (first) fault, then its sign (+1 increase, -1 decrease).
    configs : tuple of LoopConfig
        Configuration of each run.
    seeds : tuple of int or numpy.random.Generator
        The seed or generator each run was given.
    """

    t: np.ndarray
    r: np.ndarray
    y: np.ndarray
    u: np.ndarray
    x: np.ndarray
    fault: np.ndarray
    configs: tuple[LoopConfig, ...]
    seeds: tuple[Seed, ...]

    @property
    def n_runs(self) -> int:
        return self.y.shape[0]

    @property
    def Ts(self) -> float:
        return self.configs[0].Ts

    def run(self, i: int) -> SimRecord:
        """The single-run record of run ``i`` (arrays keep a leading axis of length 1)."""
        return self.select([i])

    def select(self, runs: Sequence[int]) -> SimRecord:
        """The record of the runs ``runs`` (indices into this batch), in that order."""
        idx = np.asarray(runs, dtype=np.int64)
        if idx.ndim != 1 or np.any((idx < -self.n_runs) | (idx >= self.n_runs)):
            raise ValueError(f"runs must be a sequence of run indices below {self.n_runs}")
        return replace(
            self,
            r=self.r[idx],
            y=self.y[idx],
            u=self.u[idx],
            x=self.x[idx],
            fault=self.fault[idx],
            configs=tuple(self.configs[j] for j in idx),
            seeds=tuple(self.seeds[j] for j in idx),
        )


def steady_state(config: LoopConfig) -> tuple[float, NDArray[np.float64]]:
    """Operating point of the nominal loop: controller output ``u_ss`` and plant state ``x_ss``.

    With integral action the loop settles where ``y = r0``, i.e. ``Ks C x_ss = r0`` with
    ``x_ss = -A^-1 B Ka u_ss``.
    """
    A, B, C = (np.asarray(m, dtype=float) for m in config.motor.state_space())
    x_per_u = np.linalg.solve(A, -B * config.actuator_gain)
    u_ss = config.reference / (config.sensor_gain * float(C @ x_per_u))
    return float(u_ss), x_per_u * u_ss


def make_generators(
    seeds: Seed | Sequence[Seed], n: int | None = None
) -> list[np.random.Generator]:
    """One ``numpy.random.Generator`` per run from an int, a generator, or a sequence of them."""
    if isinstance(seeds, (int, np.integer, np.random.Generator)):
        seeds = [seeds]
    seeds = list(seeds)
    if not seeds:
        raise ValueError("seeds must not be empty")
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


def _broadcast(configs, seeds) -> tuple[tuple[LoopConfig, ...], list]:
    cfgs = (configs,) if isinstance(configs, LoopConfig) else tuple(configs)
    if not cfgs or not all(isinstance(c, LoopConfig) for c in cfgs):
        raise ValueError("config must be a LoopConfig or a non-empty sequence of LoopConfig")
    sds = [seeds] if isinstance(seeds, (int, np.integer, np.random.Generator)) else list(seeds)
    if not sds:
        raise ValueError("seeds must not be empty")
    n = max(len(cfgs), len(sds))
    if len(cfgs) not in (1, n) or len(sds) not in (1, n):
        raise ValueError(f"config and seeds have mismatched lengths {len(cfgs)} and {len(sds)}")
    if len(cfgs) == 1:
        cfgs = cfgs * n
    if len(sds) == 1 and n > 1:
        raise ValueError("seeds: give one seed per run (a shared seed would repeat the noise)")
    c0 = cfgs[0]
    nx = _n_states(c0.motor)
    for c in cfgs[1:]:
        same = (
            c.Ts == c0.Ts
            and c.n_samples == c0.n_samples
            and c.delay == c0.delay
            and c.initial == c0.initial
            and c.controller.antiwindup == c0.controller.antiwindup
            and c.controller.u_min == c0.controller.u_min
            and c.controller.u_max == c0.controller.u_max
            and (c.motor is c0.motor or _n_states(c.motor) == nx)
        )
        if not same:
            raise ValueError(
                "config: batched runs must share Ts, duration, delay, initial, the "
                "number of plant states and the controller's saturation and "
                "anti-windup scheme"
            )
    return cfgs, sds


def _n_states(plant: Plant) -> int:
    return int(np.asarray(plant.state_space()[0]).shape[0])


def _segment(cfg: LoopConfig) -> tuple:
    """Loop coefficients ``(Ad, Bd, C, Ks, Kp, ki, kt)`` of a fault-free configuration."""
    Ad, Bd = plant_zoh(cfg.motor, cfg.Ts)
    C = np.asarray(cfg.motor.state_space()[2], dtype=float)
    c = cfg.controller
    return (
        Ad,
        Bd * cfg.actuator_gain,
        C,
        cfg.sensor_gain,
        c.Kp,
        c.Kp * cfg.Ts / c.Ti,
        cfg.Ts / c.tracking_time,
    )


def _plan(cfg: LoopConfig) -> tuple:
    """``(change steps, segment coefficients, (u_ss, x_ss) or None)`` of one run's config."""
    steps = (0,) + tuple(k for k in cfg.change_steps() if k > 0)
    segs = tuple(_segment(cfg.at_step(k)) for k in steps)
    steady = steady_state(cfg.nominal()) if cfg.initial == "steady" else None
    return steps, segs, steady


@lru_cache(maxsize=4096)
def _cached_plan(cfg: LoopConfig) -> tuple:
    return _plan(cfg)


def _run_plan(cfg: LoopConfig) -> tuple:
    """:func:`_plan`, memoised (configurations are immutable; a Monte Carlo repeats a few)."""
    try:
        return _cached_plan(cfg)
    except TypeError:  # an unhashable user plant
        return _plan(cfg)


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
        ``initial``, the number of plant states and the controller's saturation/anti-windup
        scheme; parameters, reference, noise levels and fault schedules may differ).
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

    r = np.empty((n, K))
    v = np.empty((n, K))
    for j, (c, g) in enumerate(zip(cfgs, gens)):
        _loop.draw_noise(
            g, c.reference, math.sqrt(c.dither_var), math.sqrt(c.noise_var), r[j], v[j]
        )

    # piecewise-constant coefficients per run: a segment from 0 and from every change step
    plans = [_run_plan(c) for c in cfgs]
    S = max(len(pl[0]) for pl in plans)
    nx = _n_states(c0.motor)
    seg_k = np.full((n, S), K + 1, dtype=np.int64)
    Ad = np.zeros((n, S, nx, nx))
    Bd = np.zeros((n, S, nx))
    C = np.zeros((n, S, nx))
    coef = np.zeros((4, n, S))  # Ks, Kp, ki, kt
    x0 = np.zeros((n, nx))
    u0 = np.zeros(n)
    fault = np.zeros((n, K), dtype=np.int8)
    for j, (c, (steps, segs, steady)) in enumerate(zip(cfgs, plans)):
        for q, (k, seg) in enumerate(zip(steps, segs)):
            seg_k[j, q] = k
            Ad[j, q], Bd[j, q], C[j, q] = seg[0], seg[1], seg[2]
            coef[:, j, q] = seg[3:]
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
            first = min(c.faults, key=c.fault_step)
            fault[j, min(c.fault_step(first), K) :] = first.sign
    if law is None:
        code, h, eps = ANTIWINDUP_SCHEMES.index(ctrl.antiwindup), 0.0, 0.0
    else:
        code, h, eps = _loop.LAW_RELAY, law.h, law.eps
        ctrl = replace(ctrl, u_min=law.u_min, u_max=law.u_max)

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
        y_out,
        u_out,
        x_out,
    )
    t = np.arange(K) * c0.Ts
    return SimRecord(
        t=t, r=r, y=y_out, u=u_out, x=x_out, fault=fault, configs=cfgs, seeds=tuple(sds)
    )
