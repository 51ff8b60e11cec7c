"""Influence vectors ``Omega_j = d theta / d gamma_j`` by simulation (paper II.E, eqs. 8–10).

The paper assumes the influence matrix "computed off-line, and stored" [12].  Here it is
computed from the simulated loop itself: for each physical parameter ``gamma_j`` (the motor's
``R``, ``J``..., the controller gain ``Kp``, the sensor gain...) long noisy records are simulated
with the parameter perturbed, ARX(3, 2, 6) is fitted by batch least squares, and

* ``method="central"``: ``Omega_j = (theta(gamma_j (1 + h)) - theta(gamma_j (1 - h))) / (2 h)``,
  the derivative of eq. (9) at ``gamma^nom``;
* ``method="secant"``: ``Omega_j = (theta(gamma_j f) - theta(gamma_j)) / (f - 1)``, the chord to
  the actual fault size ``f`` (``f = 1.5`` for F1a), for which eq. (11) is exact when the fault
  is exactly that size.

``gamma`` is in **relative** units: ``Delta gamma = f - 1`` (``+0.5`` for ``R -> 1.5 R``), so the
magnitude of eq. (12) compares directly with the paper's "about 0.6, near 0.5".

Common random numbers: every perturbed configuration is simulated with the same seeds as the
nominal one, so the difference of the fits is not swamped by the noise of either.

How ``Omega`` is obtained is the paper's most consequential open choice ("the influence matrix
is assumed to have been computed off-line, and stored for later use", II.E), so besides the two
simulated estimates above the module offers, as
:class:`~fdi_repro.isolate.influencespec.InfluenceSpec` readings:

* ``"asymptotic"``: the derivative of the exact least-squares limit of ARX(na, nb, nk) on the
  *linear* discrete closed loop, ``theta* = E[phi phi^T]^-1 E[phi y]``, with the expectations
  computed from the stationary covariance of the loop driven by the white dither and sensor
  noise (:func:`asymptotic_theta`): what the central differences estimate, without their
  Monte Carlo error and without the actuator's saturation;
* ``"rls-steady"``: the chord from the RLS's own nominal steady state to its post-fault steady
  state, the on-line estimator run with the scheme's forgetting law and a detection at the fault
  (:func:`rls_steady_influence`): the template line the on-line ``Delta theta`` actually tends to;
* secant and RLS chords at ``factor="fault"``: each experiment's own fault size, an *oracle*
  reading (the isolation would have to know the size of the fault it is isolating).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import solve_discrete_lyapunov

from .._validate import check_choices, check_int, check_positive
from ..ident.arx import ARXOrder, fit_arx, regressor_matrix
from ..ident.rls import ForgettingSchedule, rls
from ..loop.linear import closed_loop_maps, spectral_radius
from ..loop.simulation import FAULT_PARAMETERS, LoopConfig, simulate
from .influence_matrix import InfluenceMatrix

# the readings of how Omega is obtained live in influencespec (re-exported, documented there)
from .influencespec import INFLUENCE_METHODS as INFLUENCE_METHODS
from .influencespec import INFLUENCE_READINGS as INFLUENCE_READINGS
from .influencespec import InfluenceSpec as InfluenceSpec
from .influencespec import influence_spec as influence_spec

__all__ = [
    "InfluenceStudy",
    "fit_theta",
    "influence_matrix",
    "influence_study",
    "asymptotic_theta",
    "asymptotic_influence",
    "rls_steady_influence",
    "influence_for",
]


def fit_theta(
    configs: Sequence[LoopConfig],
    seeds: Sequence[int],
    order: ARXOrder = ARXOrder(),
    skip: float = 0.0,
) -> np.ndarray:
    """Batch least-squares ARX fit of each configuration, averaged over seeds.

    Parameters
    ----------
    configs : sequence of LoopConfig
        ``C`` configurations (fault-free; a nominal change of parameters is a ``scaled`` copy).
    seeds : sequence of int
        ``S`` seeds, shared by every configuration (common random numbers).
    order : ARXOrder
    skip : float
        Initial transient discarded [s].

    Returns
    -------
    theta : ndarray, shape (C, S, m)
    """
    configs = list(configs)
    seeds = list(seeds)
    if not configs or not seeds:
        raise ValueError("configs and seeds must not be empty")
    batch = [c for c in configs for _ in seeds]
    rec = simulate(batch, [s for _ in configs for s in seeds])
    k0 = int(round(check_positive(skip, "skip", allow_zero=True) / configs[0].Ts))
    theta = fit_arx(rec.y[:, k0:], rec.r[:, k0:], order)
    return theta.reshape(len(configs), len(seeds), order.n_params)


def _check_names(parameters, config: LoopConfig | None = None) -> tuple[str, ...]:
    allowed = FAULT_PARAMETERS if config is None else config.fault_parameters
    return check_choices(parameters, "parameters", allowed, "parameter")


@dataclass(frozen=True, eq=False)
class InfluenceStudy:
    """Influence matrices of one configuration by both methods, and how far apart they are.

    Attributes
    ----------
    central : InfluenceMatrix
        Central-difference derivatives (eq. 9).
    secant : dict of str -> InfluenceMatrix
        Secant vectors, one matrix per fault factor (key ``"1.5"``, ``"0.5"``...).
    theta_nom : ndarray, shape (m,)
        Nominal batch-LS parameters.
    theta_spread : ndarray, shape (m,)
        Standard deviation of the nominal fit across seeds (noise level of one estimate).
    """

    central: InfluenceMatrix
    secant: dict
    theta_nom: np.ndarray
    theta_spread: np.ndarray

    def angle_central_secant(self, name: str, factor: float) -> float:
        """Angle [deg] between the central and the secant vector of ``name`` at ``factor``."""
        a = self.central.column(name)
        b = self.secant[f"{factor:g}"].column(name)
        c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
        return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))

    def norm_ratio(self, name: str, factor: float) -> float:
        """``||Omega_secant|| / ||Omega_central||`` for ``name`` at ``factor``."""
        return float(
            np.linalg.norm(self.secant[f"{factor:g}"].column(name))
            / np.linalg.norm(self.central.column(name))
        )


def influence_matrix(
    config: LoopConfig = LoopConfig(),
    parameters=("R", "Kp"),
    method: str = "central",
    step: float = 0.1,
    factor: float | None = None,
    order: ARXOrder = ARXOrder(),
    duration: float = 6000.0,
    seeds: Sequence[int] = (1001, 1002, 1003, 1004),
    skip: float = 60.0,
) -> InfluenceMatrix:
    """Influence matrix ``Omega`` (m, p) of eq. (10), in relative units of each parameter.

    Parameters
    ----------
    config : LoopConfig
        Nominal loop (its fault schedule is ignored).
    parameters : sequence of str
        Names from :data:`fdi_repro.loop.simulation.FAULT_PARAMETERS` (paper: ``("R", "Kp")``).
    method : {"central", "secant"}
    step : float
        Relative perturbation ``h`` of the central difference (0 < h < 1).
    factor : float
        Fault factor of the secant (required for ``"secant"``, e.g. 1.5).
    order : ARXOrder
    duration : float
        Length of each identification record [s].
    seeds : sequence of int
        Seeds shared by all configurations.
    skip : float
        Initial transient discarded [s].

    Returns
    -------
    InfluenceMatrix
        Columns ordered as ``parameters``; ``theta_nom`` the nominal fit.
    """
    if method == "central":
        return influence_study(config, parameters, (), step, order, duration, seeds, skip).central
    if method == "secant":
        if factor is None:
            raise ValueError("factor is required for method='secant'")
        st = influence_study(config, parameters, (factor,), step, order, duration, seeds, skip)
        return st.secant[f"{float(factor):g}"]
    raise ValueError(f"method must be 'central' or 'secant', got {method!r}")


def influence_study(
    config: LoopConfig = LoopConfig(),
    parameters=("R", "Kp"),
    factors=(1.5, 0.5),
    step: float = 0.1,
    order: ARXOrder = ARXOrder(),
    duration: float = 6000.0,
    seeds: Sequence[int] = (1001, 1002, 1003, 1004),
    skip: float = 60.0,
) -> InfluenceStudy:
    """Central and secant influence matrices in one batch of simulations (common seeds)."""
    names = _check_names(parameters, config)
    h = check_positive(step, "step")
    if h >= 1:
        raise ValueError(f"step must be in (0, 1), got {step!r}")
    fs = [check_positive(f, "factors") for f in factors]
    if any(f == 1.0 for f in fs):
        raise ValueError("factors must differ from 1")
    check_int(len(seeds), "seeds", minimum=1)
    base = replace(config.nominal(), duration=check_positive(duration, "duration"))
    cfgs = [base]
    cfgs += [base.scaled(p, 1 + s * h) for p in names for s in (1, -1)]
    cfgs += [base.scaled(p, f) for f in fs for p in names]
    th_all = fit_theta(cfgs, seeds, order, skip)
    th = th_all.mean(axis=1)
    nom = th[0]
    p = len(names)
    central = InfluenceMatrix(
        np.column_stack([(th[1 + 2 * j] - th[2 + 2 * j]) / (2 * h) for j in range(p)]), names, nom
    )
    off = 1 + 2 * p
    secant = {}
    for i, f in enumerate(fs):
        cols = [(th[off + i * p + j] - nom) / (f - 1.0) for j in range(p)]
        secant[f"{f:g}"] = InfluenceMatrix(np.column_stack(cols), names, nom)
    return InfluenceStudy(
        central=central,
        secant=secant,
        theta_nom=nom,
        theta_spread=th_all[0].std(axis=0, ddof=1) if len(seeds) > 1 else np.zeros(order.n_params),
    )


def asymptotic_theta(config: LoopConfig = LoopConfig(), order: ARXOrder = ARXOrder()) -> np.ndarray:
    """Exact least-squares limit ``theta* = E[phi phi^T]^-1 E[phi y]`` of ARX ``order`` (eq. 1).

    The expectations are those of the *linear* discrete closed loop (no saturation) in its
    stationary regime around the operating point: ``y`` and ``r`` have the mean ``r0`` (unit
    static gain), and the fluctuations are driven by the white dither (variance
    ``dither_var``) and sensor noise (``noise_var``) through the loop of
    :func:`fdi_repro.loop.linear.closed_loop_matrix`.  With ``P`` the stationary state covariance
    (discrete Lyapunov equation ``P = M P M^T + B Sw B^T``), the covariances of the regressor
    follow from ``R_yy(t) = C M^t P C^T + C M^(t-1) B Sw D^T`` and
    ``E[y~(k) r~(k-t)] = C M^(t-1) B[:, 0] dither_var`` (``t >= 1``).  The regression has no
    intercept, so the means enter ``E[phi phi^T]`` and ``E[phi y]`` as ``mu mu^T`` and
    ``mu r0``.

    This is the fit that batch least squares on an infinitely long record of the linear loop
    returns (the estimate of :func:`fit_theta`, without its noise).  Any
    :class:`~fdi_repro.loop.plant.Plant` (the state of
    :func:`~fdi_repro.loop.linear.closed_loop_matrix`).

    Returns
    -------
    theta : ndarray, shape (na + nb,)

    Raises
    ------
    ValueError
        If the linear loop is unstable (no stationary regime), e.g. ``R -> 0.5 R`` at ``d = 5``.
    """
    if not isinstance(config, LoopConfig):
        raise ValueError(f"config must be a LoopConfig, got {type(config).__name__}")
    if not isinstance(order, ARXOrder):
        raise ValueError(f"order must be an ARXOrder, got {type(order).__name__}")
    rho = spectral_radius(config)
    if rho >= 1.0:
        raise ValueError(
            f"config: the linear closed loop is unstable (spectral radius {rho:.4f}), "
            "it has no stationary ARX projection"
        )
    M, B, C = closed_loop_maps(config)
    sr, sv = config.dither_var, config.noise_var
    Sw = np.diag([sr, sv])
    P = solve_discrete_lyapunov(M, B @ Sw @ B.T)
    na, nb, nk = order.na, order.nb, order.nk
    lags = max(na, nk + nb) + 1
    powers = [np.eye(M.shape[0])]
    for _ in range(lags):
        powers.append(M @ powers[-1])
    CB = np.array([C @ powers[t] @ B for t in range(lags)])  # (lags, 2): C M^t B
    D = np.array([0.0, 1.0])

    def ryy(t: int) -> float:
        t = abs(t)
        if t == 0:
            return float(C @ P @ C + D @ Sw @ D)
        return float(C @ powers[t] @ P @ C + CB[t - 1] @ Sw @ D)

    def ryr(t: int) -> float:  # E[y~(k) r~(k - t)]: r acts on y after one sample or more
        return float(CB[t - 1, 0] * sr) if t >= 1 else 0.0

    m = order.n_params
    R = np.zeros((m, m))
    rhs = np.zeros(m)
    for i in range(1, na + 1):  # regressor -y(k-i)
        for i2 in range(1, na + 1):
            R[i - 1, i2 - 1] = ryy(i - i2)
        for j in range(nb):  # with r(k-nk-j): E[-y(k-i) r(k-nk-j)] = -R_yr(nk+j-i)
            R[i - 1, na + j] = R[na + j, i - 1] = -ryr(nk + j - i)
        rhs[i - 1] = -ryy(i)
    for j in range(nb):
        R[na + j, na + j] = sr
        rhs[na + j] = ryr(nk + j)
    r0 = config.reference
    mu = np.concatenate([np.full(na, -r0), np.full(nb, r0)])
    return np.linalg.solve(R + np.outer(mu, mu), rhs + mu * r0)


def asymptotic_influence(
    config: LoopConfig = LoopConfig(),
    parameters=("R", "Kp"),
    step: float = 1e-4,
    order: ARXOrder = ARXOrder(),
) -> InfluenceMatrix:
    """Influence matrix (relative units) as central differences of :func:`asymptotic_theta`.

    The map is exact, so a small ``step`` gives the derivative of eq. (9) itself.
    """
    names = _check_names(parameters, config)
    h = check_positive(step, "step")
    if h >= 1:
        raise ValueError(f"step must be in (0, 1), got {step!r}")
    base = config.nominal()
    cols = [
        (
            asymptotic_theta(base.scaled(p, 1 + h), order)
            - asymptotic_theta(base.scaled(p, 1 - h), order)
        )
        / (2 * h)
        for p in names
    ]
    return InfluenceMatrix(np.column_stack(cols), names, asymptotic_theta(base, order))


def rls_steady_influence(
    config: LoopConfig = LoopConfig(),
    parameters=("R", "Kp"),
    factor: float = 1.5,
    order: ARXOrder = ARXOrder(),
    forgetting: ForgettingSchedule | float = ForgettingSchedule(),
    p0: float = 1e3,
    fault_time: float = 240.0,
    settle: float = 200.0,
    average: float = 1000.0,
    seeds: Sequence[int] = (1001, 1002, 1003, 1004),
) -> InfluenceMatrix:
    """Influence matrix from the RLS's steady states: ``(theta_f - theta_0) / (factor - 1)``.

    For each parameter, records of the loop with ``parameter -> factor * parameter`` at
    ``fault_time`` and of the fault-free loop (the same seeds: common random numbers) are run
    through the VFF-RLS of :func:`fdi_repro.ident.rls.rls` with a detection at the fault sample, so
    that both follow the scheme's post-fault forgetting law; ``theta_f`` and ``theta_0`` are the
    mean estimates from ``settle`` seconds after the fault for ``average`` seconds, averaged
    over the seeds.  This is the direction the on-line ``Delta theta`` settles in after a
    detection (transients excluded), at the fault size ``factor``.

    Returns
    -------
    InfluenceMatrix
        ``theta_nom`` = the fault-free mean ``theta_0``.
    """
    names = _check_names(parameters, config)
    f = check_positive(factor, "factor")
    if f == 1.0:
        raise ValueError("factor must differ from 1")
    check_int(len(seeds), "seeds", minimum=1)
    tf = check_positive(fault_time, "fault_time")
    st = check_positive(settle, "settle", allow_zero=True)
    av = check_positive(average, "average")
    base = replace(config.nominal(), duration=tf + st + av)
    cfgs = [base] + [base.with_fault(p, f, tf) for p in names]
    seeds = list(seeds)
    rec = simulate([c for c in cfgs for _ in seeds], [s for _ in cfgs for s in seeds])
    kf = int(math.ceil(tf / base.Ts - 1e-9))
    est = rls(
        regressor_matrix(rec.y, rec.r, order),
        rec.y,
        forgetting,
        start=order.start,
        p0=p0,
        detections=np.full(rec.y.shape[0], kf, dtype=np.int64),
    )
    k1 = kf + int(round(st / base.Ts))
    mean = est.theta[:, k1:].mean(axis=1).reshape(len(cfgs), len(seeds), -1).mean(axis=1)
    Omega = np.column_stack([(mean[1 + j] - mean[0]) / (f - 1.0) for j in range(len(names))])
    return InfluenceMatrix(Omega, names, mean[0])


def influence_for(
    spec,
    config: LoopConfig = LoopConfig(),
    parameters=("R", "Kp"),
    order: ARXOrder = ARXOrder(),
    study: InfluenceStudy | None = None,
    forgetting: ForgettingSchedule | float = ForgettingSchedule(),
    p0: float = 1e3,
) -> InfluenceMatrix:
    """The influence matrix of one reading
    (:class:`~fdi_repro.isolate.influencespec.InfluenceSpec` or a name of
    :data:`~fdi_repro.isolate.influencespec.INFLUENCE_READINGS`) for the nominal loop ``config``.

    Parameters
    ----------
    spec : InfluenceSpec or str
        Must not depend on the fault (resolve ``factor="fault"`` with
        :meth:`~fdi_repro.isolate.influencespec.InfluenceSpec.for_fault` first).
    config : LoopConfig
    parameters : sequence of str
    order : ARXOrder
    study : InfluenceStudy, optional
        A study of the same loop, parameters and order whose matrices are reused when they are
        the ones asked for (central with ``h = 0.1``, secants at its factors).
    forgetting, p0
        The on-line estimator's law and initial covariance (``"rls-steady"`` only).
    """
    spec = influence_spec(spec)
    if spec.depends_on_fault:
        raise ValueError(
            f"influence {spec.label!r} depends on the fault: resolve it with "
            "InfluenceSpec.for_fault(factor)"
        )
    names = _check_names(parameters, config)
    if spec.method == "asymptotic":
        return asymptotic_influence(config, names, spec.h, order)
    if spec.method == "rls-steady":
        return rls_steady_influence(config, names, spec.factor, order, forgetting, p0)
    if study is not None and (
        study.central.names != names or study.theta_nom.shape != (order.n_params,)
    ):
        study = None  # not the study of these parameters
    if spec.method == "central":
        if study is not None and spec.h == 0.1:
            return study.central
        return influence_study(config, names, (), spec.h, order).central
    key = f"{spec.factor:g}"
    if study is not None and key in study.secant:
        return study.secant[key]
    return influence_study(config, names, (spec.factor,), 0.1, order).secant[key]
