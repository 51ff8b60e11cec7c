"""The discretised loop of a configuration: the coefficients the compiled simulation runs on.

A :class:`~fdi_repro.loop.simulation.LoopConfig` is turned, once per configuration (memoised),
into piecewise-constant segments: from sample 0 and from every sample at which a fault changes
a parameter, the exact ZOH plant ``(Ad, Bd)`` (:func:`fdi_repro.loop.plant.plant_zoh`), the
output map ``C``, the load input ``Ed`` and the PI coefficients ``(Ks, Kp, ki = Kp Ts / Ti,
kt = Ts / Tt)`` in force there; and the operating point of a steady start
(:func:`steady_state`).  This is where a configuration that cannot be simulated is refused,
*before* any run: a discretised plant or PI that is not finite (``R x 1e300``, ``J x 1e-300``),
a back-calculation anti-windup whose discretisation diverges (``Ts / Tt >= 2``: ``Ti x 1e-6``
with ``Tt = Ti``), a plant without an operating point (a singular ``A``).  Each error names the
argument (``config``, ``motor``) and, for a fault, the parameters in force.
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .plant import Plant, plant_disturbance_zoh, plant_zoh

if TYPE_CHECKING:
    from .simulation import LoopConfig

__all__ = ["steady_state", "run_plan", "n_states"]

#: ``(change steps, per-segment coefficients, (u_ss, x_ss) or None)``: see :func:`run_plan`.
Plan = tuple[tuple[int, ...], tuple[tuple, ...], "tuple[float, NDArray[np.float64]] | None"]


def n_states(plant: Plant) -> int:
    """Number of states of ``plant`` (rows of its ``A``)."""
    return int(np.asarray(plant.state_space()[0]).shape[0])


def steady_state(config: LoopConfig) -> tuple[float, NDArray[np.float64]]:
    """Operating point of the nominal loop: controller output ``u_ss`` and plant state ``x_ss``.

    With integral action the loop settles where ``y = r0``, i.e. ``Ks C x_ss = r0`` with
    ``x_ss = -A^-1 (B Ka u_ss + E w0)``, ``w0`` the load at time 0 (none: ``w0 = 0``).

    Raises
    ------
    ValueError
        Naming ``motor`` when the plant has no operating point (``A`` singular, e.g. an
        integrating plant, or no static gain from ``u`` to ``y``): start it with
        ``initial="rest"``.
    """
    A, B, C = (np.asarray(m, dtype=float) for m in config.motor.state_space())
    name = type(config.motor).__name__
    try:
        x_per_u = np.linalg.solve(A, -B * config.actuator_gain)
    except np.linalg.LinAlgError:
        raise ValueError(
            f"motor: the state matrix A of {name} is singular, so the loop has no operating "
            "point to start from (initial='steady'); use initial='rest'"
        ) from None
    gain = config.sensor_gain * float(C @ x_per_u)
    if not np.isfinite(gain) or gain == 0.0:
        raise ValueError(
            f"motor: {name} has no finite, non-zero static gain from u to y ({gain!r}), so "
            "the loop has no operating point (initial='steady'); use initial='rest'"
        )
    w0 = float(config.load_profile()[0]) if config.load_torque else 0.0
    if w0 == 0.0:
        u_ss = config.reference / gain
        return float(u_ss), x_per_u * u_ss
    E = getattr(config.motor, "disturbance_input", None)
    x_load = np.linalg.solve(A, -np.asarray(E(), dtype=float) * w0) if E else np.zeros_like(B)
    u_ss = (config.reference - config.sensor_gain * float(C @ x_load)) / gain
    return float(u_ss), x_per_u * u_ss + x_load


def _changes(cfg: LoopConfig, k: int) -> str:
    """The parameters changed at sample ``k``, for a message (``"R x 1e+300"``)."""
    ch = cfg.multipliers(k)
    return ", ".join(f"{p} x {m:g}" for p, m in ch) if ch else "the nominal parameters"


def _segment(cfg: LoopConfig, k: int, load: bool) -> tuple:
    """Loop coefficients ``(Ad, Bd, C, Ed, Ks, Kp, ki, kt)`` in force from sample ``k``."""
    seg = cfg.at_step(k)
    where = f"from sample {k} (t = {k * cfg.Ts:g} s) with {_changes(cfg, k)}"
    with np.errstate(all="ignore"):  # an overflow is reported below, naming the fault
        try:
            Ad, Bd = plant_zoh(seg.motor, seg.Ts)
        except (ValueError, np.linalg.LinAlgError, OverflowError):
            Ad = Bd = np.array([np.nan])
        C = np.asarray(seg.motor.state_space()[2], dtype=float)
        Ed = plant_disturbance_zoh(seg.motor, seg.Ts) if load else np.zeros(C.shape[0])
        c = seg.controller
        coef = (seg.sensor_gain, c.Kp, c.Kp * seg.Ts / c.Ti, seg.Ts / c.tracking_time)
        Bk = Bd * seg.actuator_gain
    arrays = (Ad, Bk, C, Ed)
    if not (all(np.all(np.isfinite(a)) for a in arrays) and np.all(np.isfinite(coef))):
        raise ValueError(
            f"config: the discretised loop is not finite {where} (plant ZOH, gains or PI "
            "coefficients overflow): refused before the run"
        )
    if c.antiwindup == "back-calculation" and coef[3] >= 2.0:
        raise ValueError(
            f"config: the back-calculation anti-windup diverges {where}: Ts/Tt = {coef[3]:.4g} "
            f">= 2 (Tt = {c.tracking_time:g} s, Ts = {seg.Ts:g} s); give the controller a "
            "longer Tt or another antiwindup scheme"
        )
    return (Ad, Bk, C, Ed) + coef


def _plan(cfg: LoopConfig) -> Plan:
    steps = (0,) + tuple(k for k in cfg.change_steps() if k > 0)
    load = bool(cfg.load_torque)
    segs = tuple(_segment(cfg, k, load) for k in steps)
    steady = steady_state(cfg.nominal()) if cfg.initial == "steady" else None
    return steps, segs, steady


@lru_cache(maxsize=4096)
def _cached_plan(cfg: LoopConfig) -> Plan:
    return _plan(cfg)


def run_plan(cfg: LoopConfig) -> Plan:
    """``(change steps, segment coefficients, (u_ss, x_ss) or None)`` of one run's config.

    Segment ``q`` holds ``(Ad, Bd Ka, C, Ed, Ks, Kp, ki, kt)`` from ``steps[q]`` on;
    ``(u_ss, x_ss)`` is the steady start (None for ``initial="rest"``).  Memoised
    (configurations are immutable; a Monte Carlo repeats a few).

    Raises
    ------
    ValueError
        A configuration whose discretised loop is not finite or whose discretised
        anti-windup diverges (naming ``config`` and the parameters in force), or a plant
        without an operating point (naming ``motor``).
    """
    try:
        return _cached_plan(cfg)
    except TypeError:  # an unhashable user plant
        return _plan(cfg)
