"""The DC motor of paper section III.A, eq. (15), and its exact zero-order-hold discretisation.

The physical state is ``x = [i_a, omega]`` (armature current in A, shaft speed in rad/s)::

    L di/dt     = u_a - R i - Kb omega
    J domega/dt = Km i - Kf omega

whose transfer function from the armature voltage ``u_a`` to the speed ``omega`` is eq. (15),
``G_m(s) = Km / (L J s^2 + (L Kf + R J) s + (R Kf + Km Kb))``.  Keeping the physical state
(rather than a canonical realisation of eq. (15)) is what lets a parameter fault switch the
continuous model at a sample instant while the current and speed carry over.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from functools import lru_cache
from typing import Protocol, runtime_checkable

import control
import numpy as np
import scipy.linalg

from .._validate import check_positive

__all__ = [
    "Plant",
    "DCMotor",
    "MOTOR_PARAMETERS",
    "motor_tf",
    "motor_state_space",
    "zoh",
    "motor_zoh",
    "plant_zoh",
    "plant_disturbance_zoh",
    "check_plant",
]

#: Names of the physical parameters of :class:`DCMotor` (usable as fault targets).
MOTOR_PARAMETERS = ("Km", "Kb", "L", "R", "J", "Kf")


@runtime_checkable
class Plant(Protocol):
    """What the closed loop needs of a plant: the interface a student implements for a new one.

    A plant is an immutable (hashable, e.g. a frozen dataclass) description of a continuous,
    linear, single-input single-output system with named physical parameters:

    * ``parameter_names``: the names of its physical parameters, which are also its fault
      targets (``LoopConfig.with_fault(name, factor, time)``) and influence-vector names;
    * ``state_space()``: the continuous matrices ``(A (n, n), B (n,), C (n,))`` of
      ``dx/dt = A x + B u_a``, ``y_phys = C x`` in physical units, at its current values;
    * ``scaled(name, factor)``: a copy with one parameter multiplied by ``factor`` (a
      parametric fault, or a perturbation for an influence vector).

    The loop measures ``sensor_gain * y_phys`` and drives the plant with ``actuator_gain * u``;
    the simulator discretises ``state_space()`` exactly (:func:`plant_zoh`) at every parameter
    change.  A plant may also offer ``disturbance_input()``, the vector ``E (n,)`` of a load
    disturbance ``w`` in ``dx/dt = A x + B u_a + E w`` (:meth:`DCMotor.disturbance_input`);
    only a plant that has it accepts a load (``LoopConfig.load_torque``).  :class:`DCMotor` is
    the paper's plant; the book's closed-loop chapter builds a second one in an exercise.
    """

    @property
    def parameter_names(self) -> tuple[str, ...]: ...

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def scaled(self, name: str, factor: float) -> Plant: ...


def check_plant(plant: object, name: str = "plant") -> Plant:
    """Return ``plant`` if it implements :class:`Plant` with consistent matrices, else raise."""
    if type(plant) is DCMotor:  # validated by its own constructor (and the common case)
        return plant
    if not isinstance(plant, Plant):
        raise ValueError(
            f"{name} must implement the Plant interface (parameter_names, "
            f"state_space(), scaled()), got {type(plant).__name__}"
        )
    names = tuple(plant.parameter_names)
    if (
        not names
        or not all(isinstance(n, str) and n for n in names)
        or len(set(names)) != len(names)
    ):
        raise ValueError(f"{name}.parameter_names must be unique non-empty strings, got {names!r}")
    A, B, C = (np.asarray(m, dtype=float) for m in plant.state_space())
    n = A.shape[0] if A.ndim == 2 else -1
    if A.shape != (n, n) or B.shape != (n,) or C.shape != (n,) or n < 1:
        raise ValueError(
            f"{name}.state_space() must return A (n, n), B (n,), C (n,), got "
            f"shapes {A.shape}, {B.shape}, {C.shape}"
        )
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(C))):
        raise ValueError(f"{name}.state_space() contains NaN or inf")
    return plant


@dataclass(frozen=True)
class DCMotor:
    """Armature-controlled DC motor, paper eq. (15), S.I. units.

    Parameters
    ----------
    Km : float
        Torque constant [N m / A] (paper: 0.1).
    Kb : float
        Back-emf constant [V s / rad] (paper: 0.1).
    L : float
        Armature inductance [H] (paper: 0.5).
    R : float
        Armature resistance [Ohm] (paper: 2).
    J : float
        Rotor inertia [kg m^2] (paper: 0.8; the paper prints the unit as kg m^2/s^2).
    Kf : float
        Viscous-friction coefficient [N m s] (paper: 0.2).
    """

    Km: float = 0.1
    Kb: float = 0.1
    L: float = 0.5
    R: float = 2.0
    J: float = 0.8
    Kf: float = 0.2

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, check_positive(getattr(self, f.name), f.name))

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """:data:`MOTOR_PARAMETERS` (the :class:`Plant` interface)."""
        return MOTOR_PARAMETERS

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Physical state-space matrices, see :func:`motor_state_space`."""
        return motor_state_space(self)

    def scaled(self, name: str, factor: float) -> DCMotor:
        """Return a copy with parameter ``name`` multiplied by ``factor`` (e.g. ``"R", 1.5``)."""
        if name not in MOTOR_PARAMETERS:
            raise ValueError(f"name must be one of {MOTOR_PARAMETERS}, got {name!r}")
        return replace(self, **{name: getattr(self, name) * check_positive(factor, "factor")})

    def disturbance_input(self) -> np.ndarray:
        """Input vector ``E`` (2,) of a load torque ``T_L`` [N m]: ``J domega/dt = Km i - Kf
        omega - T_L``, so ``dx/dt = A x + B u_a + E T_L`` with ``E = [0, -1/J]``."""
        return np.array([0.0, -1.0 / self.J])

    @property
    def dc_gain(self) -> float:
        """Static gain of eq. (15), omega/u_a at s = 0 [rad/(V s)]."""
        return self.Km / (self.R * self.Kf + self.Km * self.Kb)

    @property
    def load_dc_gain(self) -> float:
        """Static gain from the load torque to the speed, omega/T_L at s = 0 [rad/(N m s)]:
        ``-R / (R Kf + Km Kb)`` (a load slows the motor)."""
        return -self.R / (self.R * self.Kf + self.Km * self.Kb)


def motor_tf(motor: DCMotor) -> control.TransferFunction:
    """Transfer function of eq. (15), u_a -> omega, as a python-control object."""
    m = motor
    return control.tf([m.Km], [m.L * m.J, m.L * m.Kf + m.R * m.J, m.R * m.Kf + m.Km * m.Kb])


def motor_state_space(motor: DCMotor) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous physical state-space matrices ``(A (2,2), B (2,), C (2,))``.

    State ``[i_a, omega]``, input ``u_a`` [V], output ``omega`` [rad/s].
    """
    m = motor
    A = np.array([[-m.R / m.L, -m.Kb / m.L], [m.Km / m.J, -m.Kf / m.J]])
    B = np.array([1.0 / m.L, 0.0])
    C = np.array([0.0, 1.0])
    return A, B, C


def zoh(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of ``dx/dt = A x + B u``.

    ``[[Ad, Bd], [0, 1]] = expm([[A, B], [0, 0]] Ts)``: with ``u`` constant over a sample
    period the discrete model is exact at the sample instants (no integration error).

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n,)
    Ts : float
        Sampling period [s].

    Returns
    -------
    Ad : ndarray, shape (n, n)
    Bd : ndarray, shape (n,)
    """
    Ts = check_positive(Ts, "Ts")
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n] = B
    E = scipy.linalg.expm(M * Ts)
    return E[:n, :n], E[:n, n]


def _disturbance_zoh(plant: Plant, Ts: float) -> np.ndarray:
    A = np.asarray(plant.state_space()[0], dtype=float)
    E = getattr(plant, "disturbance_input", None)
    if E is None:
        raise ValueError(
            f"motor: {type(plant).__name__} has no disturbance_input(): it takes no load "
            "(give load_torque=() or a plant with a load input)"
        )
    Ev = np.asarray(E(), dtype=float)
    if Ev.shape != (A.shape[0],) or not np.all(np.isfinite(Ev)):
        raise ValueError(
            f"motor.disturbance_input() must return a finite vector of shape ({A.shape[0]},), "
            f"got {Ev.shape}"
        )
    return zoh(A, Ev, Ts)[1]


@lru_cache(maxsize=4096)
def _cached_disturbance_zoh(plant: Plant, Ts: float) -> np.ndarray:
    Ed = _disturbance_zoh(plant, Ts)
    Ed.setflags(write=False)
    return Ed


def plant_disturbance_zoh(plant: Plant, Ts: float) -> np.ndarray:
    """Exact ZOH input vector ``Ed`` (n,) of a load disturbance held over each period,
    ``x(k+1) = Ad x(k) + Bd u_a(k) + Ed w(k)`` (read-only, memoised like :func:`plant_zoh`).

    Raises
    ------
    ValueError
        Naming ``motor`` when the plant has no ``disturbance_input()`` or a malformed one.
    """
    try:
        return _cached_disturbance_zoh(plant, float(Ts))  # type: ignore[arg-type]
    except TypeError:  # an unhashable user plant: no memo
        return _disturbance_zoh(plant, float(Ts))


def motor_zoh(motor: DCMotor, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH model of the motor's physical state, see :func:`zoh`."""
    A, B, _ = motor_state_space(motor)
    return zoh(A, B, Ts)


@lru_cache(maxsize=4096)
def _cached_zoh(plant: Plant, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    A, B, _ = plant.state_space()
    Ad, Bd = zoh(np.asarray(A, dtype=float), np.asarray(B, dtype=float), Ts)
    Ad.setflags(write=False)
    Bd.setflags(write=False)
    return Ad, Bd


def plant_zoh(plant: Plant, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH model ``(Ad, Bd)`` of any :class:`Plant` (read-only arrays, memoised).

    Plants are immutable, so the matrix exponential of a given plant and period is computed
    once: a Monte Carlo of thousands of runs of the same faults needs a handful of them.
    """
    try:
        # a Plant need not be hashable (mypy: "expected Hashable"): TypeError is handled below
        return _cached_zoh(plant, float(Ts))  # type: ignore[arg-type]
    except TypeError:  # an unhashable user plant: no memo
        A, B, _ = plant.state_space()
        return zoh(np.asarray(A, dtype=float), np.asarray(B, dtype=float), Ts)
