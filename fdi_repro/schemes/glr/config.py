"""Configuration of the GLR scheme (:mod:`fdi_repro.schemes.glr`): every number of the design.

Every default was chosen on the issue-18 *design* scenarios and seeds and compared on the
*validation* ones (``suites/issue18-design.toml``, ``suites/issue18-validation.toml``); none was
chosen on the held-out test suite (``suites/issue18-test.toml``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..._validate import check_int, check_positive

__all__ = ["GLRConfig", "CONTROLLER_PARAMETERS"]

#: The parameters isolated on the controller channel (the rest are plant parameters).
CONTROLLER_PARAMETERS = ("Kp", "Ti")

_POSITIVE = (
    "arm",
    "arl0",
    "rho_p",
    "rho_c",
    "cap",
    "off_s",
    "off_level",
    "sigma_tau_s",
    "sigma_init_s",
    "clip",
    "decision_delay_s",
    "period_s",
    "full_until_s",
    "redecide_s",
    "ramp_max_s",
    "window_c_s",
    "max_switch_s",
    "sat_window_s",
    "prior_sd",
    "nuisance_scale",
    "uncertain_step",
    "q_gate",
)
_PROBABILITIES = ("alpha", "alpha_b", "alpha_early", "alpha_gen", "sat_fraction")
_NONNEGATIVE = ("kappa", "tol", "tol_gen")
_INTS = {
    "unknown_every": 1,
    "max_period_doublings": 0,
    "early_n": 0,
    "ramp_climb": 0,
    "ramp_tries": 0,
    "n_iter": 1,
    "n_uncertain": 0,
}


@dataclass(frozen=True)
class GLRConfig:
    """Settings of the GLR scheme.

    Parameters
    ----------
    parameters : tuple of str
        The parameters with a hypothesis: plant parameters (the motor's, ``sensor_gain``,
        ``actuator_gain``) isolated on the plant channel, ``Kp`` and ``Ti`` on the controller
        channel.  Codes ``+-(j + 1)`` of :attr:`SchemeResult.fi` follow this order.
    arm : float
        First monitored time [s] (the paper's 40 s).
    arl0 : float
        The CUSUM threshold is ``h = ln(arl0)`` (:attr:`h`).
    rho_p, rho_c : float
        Variance ratios the plant and controller CUSUMs are tuned to (> 1).
    cap : float
        The statistics are capped at ``cap * h`` (bounded CUSUMs: an alarm can end).
    off_s, off_level : float
        An alarm ends after ``off_s`` [s] with both statistics below ``off_level * h``; the
        label is cleared with it.
    sigma_tau_s, sigma_init_s : float
        Time constant [s] of the on-line noise-level estimates, after a growing mean over the
        first ``sigma_init_s`` [s].
    clip : float
        Winsorising of one squared residual, in variances.
    kappa : float
        Inflation of the variance in use by ``kappa sqrt(2 / n)`` (its sampling uncertainty).
    decision_delay_s, period_s, full_until_s : float
        First decision after the onset [s] (then doubling: 7.5, 15, 30, 60, 120 s), the
        re-examination period [s] after the doubling, and how long after the onset the
        decisions are full ones [s].
    unknown_every : int
        An ``unknown`` plant label is re-examined every this many periods.
    redecide_s : float
        Re-decision this long [s] after a held hypothesis' monitor fires.
    max_period_doublings : int
        A label the sliding window repeats is re-examined up to ``2**max_period_doublings``
        periods apart.
    alpha, alpha_b, alpha_early, alpha_gen : float
        Levels of the single-parameter goodness-of-fit test (switch windows), on sliding
        windows (drifts), on switch windows shorter than ``early_n`` samples, and of the generic
        (stationarity) test.
    early_n : int
    tol, tol_gen : float
        Relative model tolerances (fractions of the signal energy) of the two tests.
    windows_b_s : tuple of float
        Sliding windows [s], tried longest first.
    ramps : tuple of int
        Short ramps tried [samples].
    ramp_climb, ramp_tries : int
        Hill-climbing moves of a ramp's (start, length); decisions per episode that try ramps.
    ramp_max_s : float
        Ramps are tried only this soon [s] after the onset.
    window_c_s : float
        Window of the controller channel [s].
    max_switch_s : float
        Longest switch window [s].
    sat_window_s, sat_fraction : float
        The actuator is *saturated* when at least ``sat_fraction`` of the samples of the last
        ``sat_window_s`` [s] are at a limit.
    prior_sd : float
        Log-standard deviation of the approximate model's parameters (the calibration's prior:
        "a model off by about 10 %").
    n_iter : int
        Iterations of the Gauss-Newton / Levenberg-Marquardt fits.
    nuisance_scale : float
        Prior standard deviation of the nominal OE model's error, in units of its training
        standard deviation.
    n_uncertain : int
        Unidentified model directions profiled in the switched hypotheses.
    uncertain_step : float
        Finite-difference step along them [posterior sd].
    detect_model_var : bool
        Add the nominal model's prediction variance to the detector's noise variance.
    q_gate : float
        The model-uncertainty refit is tried only when the test statistic is within this factor
        of its limit.
    """

    parameters: tuple[str, ...] = ("R", "Kp")
    arm: float = 40.0
    arl0: float = 1e8
    rho_p: float = 9.0
    rho_c: float = 9.0
    cap: float = 2.0
    off_s: float = 5.0
    off_level: float = 0.25
    sigma_tau_s: float = 600.0
    sigma_init_s: float = 30.0
    clip: float = 9.0
    kappa: float = 2.0
    decision_delay_s: float = 7.5
    period_s: float = 30.0
    full_until_s: float = 120.0
    unknown_every: int = 4
    redecide_s: float = 2.0
    max_period_doublings: int = 2
    alpha: float = 1e-3
    alpha_b: float = 1e-2
    alpha_early: float = 1e-2
    early_n: int = 60
    alpha_gen: float = 1e-4
    tol: float = 4e-7
    tol_gen: float = 4e-7
    windows_b_s: tuple[float, ...] = (240.0, 180.0, 120.0, 90.0, 60.0)
    ramps: tuple[int, ...] = (2, 3, 5, 8, 13, 21, 34, 55)
    ramp_climb: int = 8
    ramp_tries: int = 2
    ramp_max_s: float = 30.0
    window_c_s: float = 60.0
    max_switch_s: float = 400.0
    sat_window_s: float = 30.0
    sat_fraction: float = 0.5
    prior_sd: float = 0.1
    n_iter: int = 8
    nuisance_scale: float = 2.0
    n_uncertain: int = 2
    uncertain_step: float = 0.5
    detect_model_var: bool = True
    q_gate: float = 4.0

    def __post_init__(self) -> None:
        ps = self.parameters
        if isinstance(ps, str) or not isinstance(ps, (tuple, list)) or not ps:
            raise ValueError(f"parameters must be a non-empty tuple of names, got {ps!r}")
        if not all(isinstance(p, str) and p for p in ps) or len(set(ps)) != len(ps):
            raise ValueError(f"parameters must be unique non-empty strings, got {ps!r}")
        object.__setattr__(self, "parameters", tuple(ps))
        for name in _POSITIVE:
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        for name in _NONNEGATIVE:
            v = check_positive(getattr(self, name), name, allow_zero=True)
            object.__setattr__(self, name, v)
        for name in _PROBABILITIES:
            v = check_positive(getattr(self, name), name)
            if not v < 1.0:
                raise ValueError(f"{name} must be in (0, 1), got {v!r}")
            object.__setattr__(self, name, v)
        for name, lo in _INTS.items():
            object.__setattr__(self, name, check_int(getattr(self, name), name, minimum=lo))
        for name in ("rho_p", "rho_c", "arl0"):
            if not getattr(self, name) > 1.0:
                raise ValueError(f"{name} must be > 1, got {getattr(self, name)!r}")
        if not isinstance(self.detect_model_var, bool):
            raise ValueError(f"detect_model_var must be a bool, got {self.detect_model_var!r}")
        if not self.off_level < 1.0:
            raise ValueError(f"off_level must be < 1 (a fraction of h), got {self.off_level!r}")
        w = self.windows_b_s
        if isinstance(w, (str, bytes)) or not isinstance(w, (tuple, list)) or not w:
            raise ValueError(f"windows_b_s must be a non-empty tuple of seconds, got {w!r}")
        object.__setattr__(self, "windows_b_s", tuple(check_positive(x, "windows_b_s") for x in w))
        r = self.ramps
        if isinstance(r, (str, bytes)) or not isinstance(r, (tuple, list)):
            raise ValueError(f"ramps must be a tuple of sample counts, got {r!r}")
        object.__setattr__(self, "ramps", tuple(check_int(x, "ramps", minimum=1) for x in r))

    @property
    def h(self) -> float:
        """The CUSUM threshold ``ln(arl0)``."""
        return math.log(self.arl0)

    @property
    def plant_parameters(self) -> tuple[str, ...]:
        """The configured parameters isolated on the plant channel, in order."""
        return tuple(p for p in self.parameters if p not in CONTROLLER_PARAMETERS)

    @property
    def controller_parameters(self) -> tuple[str, ...]:
        """The configured parameters isolated on the controller channel, in order."""
        return tuple(p for p in self.parameters if p in CONTROLLER_PARAMETERS)
