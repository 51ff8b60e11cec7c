"""A diagnosis that isolates on this benchmark: structured residuals, CUSUM, switched templates.

The scheme ("structured") replaces the paper's single closed-loop estimator by two residuals,
each blind to one class of faults (Gertler's structured residuals, paper ref. [6]; Isermann's
parity equations and output-error residuals, paper ref. [7]):

========================  ================================  ====================================
residual                  moved by                          not moved by
========================  ================================  ====================================
plant OE residual r0      R, J, sensor gain (plant side)    Kp (controller): exactly zero effect
controller parity eps_c   Kp (and Ti)                       every plant or sensor fault
========================  ================================  ====================================

(:mod:`fdi_repro.ident.outputerror`, :mod:`fdi_repro.ident.parity`).  On-line, per sample:

1. **Detection** — three Page CUSUMs (:mod:`fdi_repro.detect.sequential`): a variance test on the
   standardised ``r0`` (any plant fault raises its energy) and a two-sided test of the known
   ``Kp`` signature in ``eps_c``.  Each threshold is ``h = ln(ARL0)``, Lorden's bound: a mean
   time between false alarms of at least ``ARL0`` samples per channel (default 1e8 samples,
   about a year).  Monitoring starts at ``arm`` (40 s, the paper's end of start-up, so that the
   false-alarm counts are comparable; nothing here needs a settling time).
2. **Not yet isolated** — for ``decision_delay`` samples after the onset (one time constant of
   the plant's slow pole, 4 s) the isolation says 0.
3. **Isolation** at checkpoints ``onset + n_d 2^j`` (the evidence doubles between two
   decisions):

   * controller channel only: least squares of ``Delta Kp`` on the signature, and ``Kp+`` /
     ``Kp-`` by its sign, unless the fit leaves a residual that the ``Kp`` signature does not
     explain (then :data:`~fdi_repro.isolate.influence_matrix.UNKNOWN`);
   * plant channel only: the switched ``R`` signature of :mod:`fdi_repro.isolate.signatures` is
     fitted (size ``gamma``, and the switch sample between the CUSUM's change-time estimate and
     the onset), and ``R+`` / ``R-`` is named by the sign of ``gamma - 1`` *only if the fit explains
     the residual*: a goodness-of-fit test at level ``alpha`` on the white residual (``sigma`` known
     from the training run), with a relative model tolerance ``tolerance`` for the error of the
     identified nominal model (the idea of Doraiswami & Stevenson's robust influence matrix,
     paper ref. [5]).  A fit that fails is an :data:`~fdi_repro.isolate.influence_matrix.UNKNOWN`
     fault — the inertia ``J`` changes the dynamics but not the operating point, the sensor gain
     makes the output jump at the fault, and no ``R`` template does either;
   * both channels: :data:`~fdi_repro.isolate.influence_matrix.UNKNOWN` (no single template explains
     two).

   A template is named only when, in addition, its log-likelihood ratio against "no fault"
   reaches the detection threshold ``h`` (otherwise "not yet": a fault that some template
   explains only a little of is not named on thin evidence).  ``UNKNOWN`` is held to the end
   of the alarm; ``R``/``Kp`` is re-examined at each checkpoint.

Stated error probabilities: a false alarm per channel at most once per ``ARL0`` samples on
average (Lorden); a true ``R`` fault declared unknown with probability at most ``alpha`` per
checkpoint when the templates are exact (chi-square goodness of fit); ``R+`` named for ``R-``
requires the likelihood ratio to favour the wrong sign, which at these signal-to-noise ratios
(an ``R`` change of 10 % moves ``r0`` by ~150 noise standard deviations) does not happen.

The ablation switches (``channels``, ``isolation``) remove one ingredient at a time.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field, replace
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from .._validate import check_choices, check_int, check_positive, check_probability
from ..detect.sequential import alarm_episodes, cusum, lorden_threshold, signature_llr, variance_llr
from ..ident.outputerror import OEModel, fit_oe
from ..ident.parity import DEFAULT_SIGMA_FLOOR, ControllerModel, controller_residual, fit_controller
from ..isolate.influence_matrix import UNKNOWN
from ..isolate.signatures import (
    FaultFamily,
    SwitchedFit,
    fit_switched,
    learn_family,
    tangent_family,
)
from ..loop.simulation import LoopConfig, SimRecord
from .base import SchemeResult

__all__ = [
    "ABLATIONS",
    "ablation_models",
    "StructuredConfig",
    "StructuredModel",
    "fit_structured",
    "run_structured",
    "structured_signals",
    "ISOLATION_MODES",
    "IsolationMode",
]

#: ``"switched"``: switched-template fit with the goodness-of-fit test (the scheme);
#: ``"nearest"``: the same fit, the sign of ``gamma - 1`` named whatever the fit quality (no
#: unknown-fault rejection: the ablation of the test).
IsolationMode = Literal["switched", "nearest"]
#: The values of :data:`IsolationMode`.
ISOLATION_MODES: tuple[IsolationMode, ...] = get_args(IsolationMode)
_CHANNELS = ("plant", "controller")
_BLOCK = 200


@dataclass(frozen=True)
class StructuredConfig:
    """Settings of the structured scheme (see the module docstring).

    Parameters
    ----------
    arm : float
        First monitored time [s].
    rho : float
        Residual variance ratio the plant CUSUM is tuned to (> 1).
    arl0 : float
        Mean samples between false alarms guaranteed per channel (Lorden): ``h = ln(arl0)``.
    delta_kp : float
        Smallest relative ``Kp`` change the controller CUSUM is tuned to.
    decision_delay : int or None
        Samples between the onset and the first isolation decision; None: one time constant
        of the slowest pole of the identified plant (12 samples, 4 s, here) — within less than
        that the switched ``R`` response has not shown its shape, and a short stretch of
        another fault's residual can look like its beginning.
    alpha : float
        Level of the goodness-of-fit test (false "unknown" per decision, exact templates).
    tolerance : float
        Relative model tolerance: the fit may leave ``tolerance`` times the residual energy
        unexplained (error of the identified nominal model).
    grid_step : float
        Step of the ``gamma`` grid of the first fit (refined by a parabola).
    t0_search : int
        Candidate switch samples run from ``t_r - t0_search`` (``t_r``: the CUSUM's last zero
        before the onset, its change-time estimate) to the sample before the onset.
    channels : tuple of str
        Residuals used (``"plant"``, ``"controller"``): ablation.
    isolation : {"switched", "nearest"}
        One of :data:`ISOLATION_MODES`.
    sigma_floor : float
        Floor of the controller residual's standard deviation (see :mod:`fdi_repro.ident.parity`).
    """

    arm: float = 40.0
    rho: float = 4.0
    arl0: float = 1e8
    delta_kp: float = 0.01
    decision_delay: int | None = None
    alpha: float = 1e-6
    tolerance: float = 1e-3
    grid_step: float = 0.01
    t0_search: int = 1
    channels: tuple[str, ...] = _CHANNELS
    isolation: IsolationMode = "switched"
    sigma_floor: float = DEFAULT_SIGMA_FLOOR

    def __post_init__(self) -> None:
        check_positive(self.arm, "arm", allow_zero=True)
        if not check_positive(self.rho, "rho") > 1:
            raise ValueError(f"rho must be > 1, got {self.rho!r}")
        lorden_threshold(self.arl0)
        check_positive(self.delta_kp, "delta_kp")
        if self.decision_delay is not None:
            check_int(self.decision_delay, "decision_delay", minimum=1)
        check_probability(self.alpha, "alpha")
        check_positive(self.tolerance, "tolerance", allow_zero=True)
        check_positive(self.grid_step, "grid_step")
        check_int(self.t0_search, "t0_search", minimum=0)
        object.__setattr__(
            self, "channels", check_choices(self.channels, "channels", _CHANNELS, "channel")
        )
        if self.isolation not in ISOLATION_MODES:
            raise ValueError(f"isolation must be one of {ISOLATION_MODES}, got {self.isolation!r}")
        check_positive(self.sigma_floor, "sigma_floor")

    @property
    def threshold(self) -> float:
        """CUSUM threshold ``h = ln(arl0)``."""
        return lorden_threshold(self.arl0)


@dataclass(frozen=True, eq=False)
class StructuredModel:
    """Off-line part of the structured scheme (frozen).

    Attributes
    ----------
    oe : OEModel
        Nominal plant model ``u -> y`` and the residual noise level.
    controller : ControllerModel
        Nominal PI law and the parity residual's noise level.
    family : FaultFamily
        Switched signatures of the ``R`` fault.
    config : StructuredConfig
    names : tuple of str
        ``("R", "Kp")``: the codes ``+-1`` and ``+-2``.
    Ts : float
    """

    oe: OEModel
    controller: ControllerModel
    family: FaultFamily
    config: StructuredConfig
    names: tuple[str, ...] = ("R", "Kp")
    Ts: float = 1.0 / 3.0
    grid: np.ndarray = field(init=False, repr=False)
    hypotheses: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] = field(
        init=False, repr=False
    )

    def __post_init__(self) -> None:
        if not isinstance(self.oe, OEModel):
            raise ValueError("oe must be an OEModel")
        if not isinstance(self.controller, ControllerModel):
            raise ValueError("controller must be a ControllerModel")
        if not isinstance(self.family, FaultFamily):
            raise ValueError("family must be a FaultFamily")
        if not isinstance(self.config, StructuredConfig):
            raise ValueError("config must be a StructuredConfig")
        if self.family.order != self.oe.order:
            raise ValueError("family and oe must share the OE order")
        lo, hi = self.family.bounds
        grid = np.arange(lo, hi + 1e-12, self.config.grid_step)
        object.__setattr__(self, "grid", grid[grid <= hi])
        # the templates of the fixed grid, evaluated once (the on-line fits reuse them)
        object.__setattr__(self, "hypotheses", self.family.hypotheses(self.oe.theta, self.grid))

    @property
    def decision_delay(self) -> int:
        """Samples from the onset to the first isolation decision (:class:`StructuredConfig`)."""
        if self.config.decision_delay is not None:
            return self.config.decision_delay
        na = self.oe.order.na
        rad = float(np.max(np.abs(np.roots(np.concatenate([[1.0], self.oe.theta[:na]])))))
        return max(1, int(np.ceil(-1.0 / np.log(rad))))


def fit_structured(
    training: SimRecord,
    loop: LoopConfig = LoopConfig(),
    config: StructuredConfig = StructuredConfig(),
    family: FaultFamily | None = None,
) -> StructuredModel:
    """Fit the structured scheme: nominal OE model and PI law from a fault-free training record,
    and the switched ``R`` signatures by simulation of ``loop``.

    Parameters
    ----------
    training : SimRecord
        Fault-free run(s) (the paper's training run: seed 20051, 1200 s).
    loop : LoopConfig
        Nominal loop of the signature simulations.
    config : StructuredConfig
    family : FaultFamily, optional
        Precomputed signatures (default :func:`fdi_repro.isolate.signatures.learn_family` of ``R``).
    """
    if not isinstance(training, SimRecord):
        raise ValueError(f"training must be a SimRecord, got {type(training).__name__}")
    if any(c.faults for c in training.configs):
        raise ValueError("training must be fault-free")
    oe = fit_oe(training.y, training.u)
    c = loop.controller
    ctrl = fit_controller(
        training.r, training.y, training.u, c.u_min, c.u_max, sigma_floor=config.sigma_floor
    )
    fam = learn_family(loop, "R") if family is None else family
    return StructuredModel(oe=oe, controller=ctrl, family=fam, config=config, Ts=training.Ts)


@functools.lru_cache(maxsize=65536)
def _chi2_isf(alpha: float, dof: int) -> float:
    return float(stats.chi2.isf(alpha, dof))


def _gof_limit(n: int, alpha: float, tol: float, energy: float) -> float:
    """Largest ``RSS / sigma^2`` accepted: chi-square quantile plus the model tolerance."""
    return _chi2_isf(alpha, max(n - 1, 1)) + tol * energy


def _plant_decision(model: StructuredModel, r0, phi, span, t0s, sel=slice(None)):
    """Fit the ``R`` family on the grid points ``sel`` (all: the first fit) and decide.

    Returns the code, the fit and the index of its best point in the full grid.  A local fit
    whose best point is at the edge of its window is redone on the full grid.
    """

    h0, h1, h2 = model.hypotheses

    def fit_on(s: slice) -> SwitchedFit:
        return fit_switched(
            r0,
            phi,
            span,
            t0s,
            model.family,
            model.oe.theta,
            model.grid[s],
            hypotheses=(h0[s], h1[s], h2[s]),
            check=False,
        )

    grid = model.grid[sel]
    fit = fit_on(sel)
    base = sel.start or 0
    if grid.size < model.grid.size and fit.index in (0, grid.size - 1):
        fit = fit_on(slice(None))
        base = 0
    index = base + fit.index
    s2 = model.oe.sigma**2
    sign = 1 if fit.gamma > 1 else -1
    if model.config.isolation == "nearest":
        return sign, fit, index
    if fit.rss / s2 > _gof_limit(
        fit.n, model.config.alpha, model.config.tolerance, fit.rss_nominal / s2
    ):
        return UNKNOWN, fit, index
    # name R only once the R hypothesis beats "no fault" by the detection's own evidence level
    llr = (fit.rss_nominal - fit.rss) / (2.0 * s2)
    return (sign if llr >= model.config.threshold else 0), fit, index


def _controller_decision(
    model: StructuredModel, eps, psi, valid, e_ctrl, t_c: int, k_on: int, c: int
):
    """Fit ``Delta Kp`` with the switch sample in ``[t_c + 1 - t0_search, k_on]`` (best of them).

    At the switch sample the integral term still carries the old gain, so its signature is
    ``Kp e(t)`` instead of ``psi(t)``; from the next sample on it is ``psi``.
    """
    cfg = model.config
    s2 = model.controller.sigma**2
    best = None
    for t in range(max(t_c + 1 - cfg.t0_search, 1), max(k_on, t_c + 1) + 1):
        lo = min(t, t_c + 1)
        sl = slice(lo, c + 1)
        v = valid[sl]
        sig = psi[sl].copy()
        sig[: t - lo] = 0.0
        sig[t - lo] = model.controller.Kp * e_ctrl[t]
        e, p = eps[sl][v], sig[v]
        spp = float(p @ p)
        if e.size < 2 or spp == 0:
            continue
        dg = float(p @ e) / spp
        rss = float(np.sum((e - dg * p) ** 2))
        if best is None or rss < best[0]:
            best = (rss, dg, float(e @ e), e.size)
    if best is None:
        return 0, np.nan
    rss, dg, e2, n = best
    sign = 2 if dg > 0 else -2
    if cfg.isolation == "nearest":
        return sign, dg
    if rss / s2 > _gof_limit(n, cfg.alpha, cfg.tolerance, e2 / s2):
        return UNKNOWN, dg
    return (sign if (e2 - rss) / (2.0 * s2) >= cfg.threshold else 0), dg


def _isolate_block(model, onset, fd, crossed, last0, r0, phi, eps, psi, valid, e_ctrl, fi, mag):
    cfg = model.config
    K = fd.shape[1]
    nd = model.decision_delay
    w = cfg.t0_search
    for i, k_on in zip(*np.nonzero(onset)):
        after = np.flatnonzero(~fd[i, k_on:])
        end = k_on + (int(after[0]) if after.size else K - k_on)  # first sample off
        c = k_on + nd
        fit_state = None
        code = 0
        while c < end:
            nxt = min(k_on + 2 * (c - k_on), end)
            mask = int(crossed[i, c])
            plant, ctrl = bool(mask & 1), bool(mask & 6)
            m = np.nan
            if plant and ctrl:
                code = UNKNOWN
            elif plant:
                if fit_state is None:
                    # the switch lies between the CUSUM's last zero and the sample before the
                    # onset (the switch sample's own output is unaffected)
                    t_r = int(last0[0][i, k_on])
                    lo = max(t_r - w, 1)
                    t0s = np.arange(lo, max(k_on - 1, t_r) + 1)
                    span = (int(t0s[0]), c)
                    sel = slice(None)
                else:
                    g_idx, t0, s0 = fit_state
                    t0s = np.array([t0])
                    span = (s0, c)
                    # re-examination: the previous best grid point and its neighbours
                    sel = slice(max(g_idx - 1, 0), min(g_idx + 2, model.grid.size))
                    if sel.stop - sel.start < 3:
                        sel = slice(None)
                code, fit, g_idx = _plant_decision(model, r0[i], phi[i], span, t0s, sel)
                fit_state = (g_idx, fit.t0, span[0])
                m = fit.gamma - 1.0
            elif ctrl:
                src = 1 if mask & 2 else 2
                t_c = int(last0[src][i, k_on])
                code, m = _controller_decision(
                    model, eps[i], psi[i], valid[i], e_ctrl[i], t_c, k_on, c
                )
            if code == UNKNOWN:
                fi[i, c:end] = UNKNOWN
                break
            fi[i, c:nxt] = code
            mag[i, c:nxt] = m
            c = nxt


def _check_run(record, model) -> int:
    if not isinstance(record, SimRecord):
        raise ValueError(f"record must be a SimRecord, got {type(record).__name__}")
    if not isinstance(model, StructuredModel):
        raise ValueError(f"model must be a StructuredModel, got {type(model).__name__}")
    if abs(record.Ts - model.Ts) > 1e-12:
        raise ValueError(f"record.Ts = {record.Ts} differs from the model's Ts = {model.Ts}")
    arm = int(round(model.config.arm / record.Ts))
    if arm >= record.y.shape[1]:
        raise ValueError(
            f"record is too short: {record.y.shape[1]} samples, monitoring starts at {arm}"
        )
    return arm


def _channels(
    r: np.ndarray, y: np.ndarray, u: np.ndarray, model: StructuredModel, arm: int
) -> dict[str, np.ndarray]:
    """Residuals and CUSUM statistics of one block of runs (arrays (n, K))."""
    cfg = model.config
    n, K = y.shape
    r0, yhat = model.oe.residual(y, u)
    out: dict[str, np.ndarray] = {
        "r0": r0,
        "phi": np.ascontiguousarray(model.oe.regressors(yhat, u)),
    }
    zero = np.zeros((n, K))
    if "plant" in cfg.channels:
        out["gp"], out["lp"] = cusum(variance_llr(r0 / model.oe.sigma, cfg.rho), start=arm)
    else:
        out["gp"], out["lp"] = zero, np.tile(np.arange(K), (n, 1))
    out["eps"], out["psi"], out["valid"] = controller_residual(r, y, u, model.controller)
    if "controller" in cfg.channels:
        sp, sm = signature_llr(
            out["eps"], out["psi"], cfg.delta_kp, model.controller.sigma, out["valid"]
        )
        out["gc1"], out["lc1"] = cusum(sp, start=arm)
        out["gc2"], out["lc2"] = cusum(sm, start=arm)
    else:
        out["gc1"] = out["gc2"] = zero
        out["lc1"] = out["lc2"] = out["lp"]
    return out


def structured_signals(record: SimRecord, model: StructuredModel) -> dict[str, Any]:
    """The scheme's per-sample signals, for figures (each (N, K)).

    Returns
    -------
    dict
        ``r0`` (plant OE residual / its sigma), ``eps_c`` (controller parity residual / its
        sigma), ``g_plant``, ``g_kp_plus``, ``g_kp_minus`` (the CUSUM statistics) and
        ``threshold`` (their common threshold ``h``).
    """
    arm = _check_run(record, model)
    c = _channels(record.r, record.y, record.u, model, arm)
    return {
        "r0": c["r0"] / model.oe.sigma,
        "eps_c": c["eps"] / model.controller.sigma,
        "g_plant": c["gp"],
        "g_kp_plus": c["gc1"],
        "g_kp_minus": c["gc2"],
        "threshold": model.config.threshold,
    }


def run_structured(
    record: SimRecord, model: StructuredModel, scheme: str = "structured"
) -> SchemeResult:
    """Run the structured scheme on-line over simulated records (batched over runs).

    Parameters
    ----------
    record : SimRecord
    model : StructuredModel
        From :func:`fit_structured`.
    scheme : str
        Name carried by the result.

    Returns
    -------
    SchemeResult
        Codes ``+-1`` for ``R``, ``+-2`` for ``Kp``,
        :data:`~fdi_repro.isolate.influence_matrix.UNKNOWN`.
    """
    arm = _check_run(record, model)
    N, K = record.y.shape
    h = model.config.threshold
    fd = np.zeros((N, K), dtype=bool)
    onset = np.zeros((N, K), dtype=bool)
    fi = np.zeros((N, K), dtype=np.int64)
    mag = np.full((N, K), np.nan)
    t_start = time.perf_counter()
    for a in range(0, N, _BLOCK):
        sl = slice(a, a + _BLOCK)
        c = _channels(record.r[sl], record.y[sl], record.u[sl], model, arm)
        f, o, crossed = alarm_episodes(np.stack([c["gp"], c["gc1"], c["gc2"]], axis=-1), [h, h, h])
        fd[sl], onset[sl] = f, o
        _isolate_block(
            model,
            o,
            f,
            crossed,
            (c["lp"], c["lc1"], c["lc2"]),
            c["r0"],
            c["phi"],
            c["eps"],
            c["psi"],
            c["valid"],
            record.r[sl] - record.y[sl],
            fi[sl],
            mag[sl],
        )
    cost = time.perf_counter() - t_start
    return SchemeResult(
        fd=fd,
        onset=onset,
        fi=fi,
        magnitude=mag,
        names=model.names,
        Ts=record.Ts,
        cost_s=cost,
        scheme=scheme,
    )


#: The ablations of the structured scheme: name -> what is taken away.
ABLATIONS = {
    "structured-no-controller": "without the controller parity residual",
    "structured-no-plant": "without the plant output-error residual",
    "structured-nearest": "the fitted template named whatever the fit (no 'unknown')",
    "structured-naive-start": "switched template without the learned first step",
    "structured-linear-template": "one derivative at the nominal point instead of the "
    "multi-size family",
    "structured-no-wait": "first decision one sample after the onset",
    "structured-no-tolerance": "goodness of fit without the model tolerance",
}


def ablation_models(base: StructuredModel) -> dict[str, StructuredModel]:
    """The structured scheme with one ingredient taken away at a time (:data:`ABLATIONS`)."""
    if not isinstance(base, StructuredModel):
        raise ValueError(f"base must be a StructuredModel, got {type(base).__name__}")
    cfg, fam = base.config, base.family
    return {
        "structured-no-controller": replace(base, config=replace(cfg, channels=("plant",))),
        "structured-no-plant": replace(base, config=replace(cfg, channels=("controller",))),
        "structured-nearest": replace(base, config=replace(cfg, isolation="nearest")),
        "structured-naive-start": replace(
            base, family=replace(fam, first=fam.delta[:, None, :].copy())
        ),
        "structured-linear-template": replace(base, family=tangent_family(fam)),
        "structured-no-wait": replace(base, config=replace(cfg, decision_delay=1)),
        "structured-no-tolerance": replace(base, config=replace(cfg, tolerance=0.0)),
    }
