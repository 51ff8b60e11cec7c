"""Recursive least squares with the paper's variable forgetting factor, section II.C and III.C.

For each run, at sample ``k`` with regressor ``phi`` and output ``y`` (Söderström & Stoica,
paper ref. [13])::

    eps(k)   = y(k) - phi(k)^T theta(k-1)
    K(k)     = P(k-1) phi(k) / (lambda(k) + phi(k)^T P(k-1) phi(k))
    theta(k) = theta(k-1) + K(k) eps(k)
    P(k)     = (P(k-1) - K(k) phi(k)^T P(k-1)) / lambda(k)

with ``lambda(k) = 1 - 1/tau(k)`` and the memory horizon ``tau(k)`` [samples] of
:class:`ForgettingSchedule`.

Numerical guards (10^6-sample runs, no excitation):

* ``P`` is updated as ``(P - g g^T / den) / lambda`` with ``g = P phi``: the correction is an
  exact floating-point outer product, so a symmetric ``P`` stays bit-for-bit symmetric.
* Covariance wind-up: with ``lambda < 1`` and a regressor that does not excite some direction
  (dither off), ``P`` grows like ``lambda^-k`` in that direction.  Whenever ``trace(P)`` exceeds
  ``trace_max``, forgetting is suspended for that step (``lambda = 1``), which cannot increase
  ``P``; so ``trace(P) <= trace_max / lambda_min`` at all times.  The flag is recorded.
  The default ``trace_max = 1e8`` sits far above the operating level of this loop (trace(P) is
  ~3e4 at tau = 120 s and ~2e5 at tau = 20 s with the dither on), so the guard never touches
  the paper's schedule and acts only on genuine wind-up.
* A non-finite (or complex) regressor or output is refused up front (ValueError), never
  propagated; data so large that the recursion itself overflows (``|phi|^2 p0`` beyond the
  floating-point range, e.g. regressors of 1e160) leave a non-finite ``theta`` or ``P``, which is
  refused as well (ValueError naming ``Phi`` and ``y``): rescale the data.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from types import ModuleType

import numpy as np

from .._validate import as_finite_array, check_int, check_positive, check_probability

__all__ = ["ForgettingSchedule", "RLSResult", "RecursiveLeastSquares", "rls", "TRACE_MAX"]

#: Default wind-up guard level of ``trace(P)`` (see the module docstring): the RLS of every
#: scheme uses it, in the step-wise and whole-record estimators and in the on-line loop.
TRACE_MAX = 1e8


def _kernels() -> ModuleType:
    """The compiled RLS kernels (:mod:`fdi_repro._engine.rls`), imported when first used: the
    schedule's configuration (and the command line's parser, which reads the package's
    configuration classes) needs no numba."""
    from .._engine import rls

    return rls


@dataclass(frozen=True)
class ForgettingSchedule:
    """The paper's memory horizon ``tau(k)`` and forgetting factor ``lambda(k) = 1 - 1/tau(k)``.

    All times in seconds (the paper gives them as ``20/Ts`` etc., i.e. in samples):

    * start-up, ``0 <= t < startup``: ``tau = tau_s`` (20 s);
    * nominal region: ``tau = tau_n`` (120 s);
    * after a detection at sample ``k_f``:
      ``tau(k) = tau_f eta(k) + tau_s (1 - eta(k))``, ``eta(k) = exp(-(k - k_f)/beta)``,
      ``tau_f`` = 10 s, ``beta`` = 12 s.

    What the paper leaves open, decided here:

    * **End of start-up**: ``startup = 2 tau_s = 40 s``.  Then the nominal region before the
      faults at 840 s holds ``(840 - 40)/Ts = 2400`` samples, the paper's "around 2400 samples".
    * **After the post-fault transient**: the formula tends to ``tau_s``, and the estimator
      keeps that 20 s memory for the rest of the run (it stays ready to track; the paper never
      says it returns to ``tau_n``); a later detection onset (the detector re-armed and fired
      again) restarts the transient with the new ``k_f`` ("k_f is updated after fault
      detection").  ``recover`` [s], if given, returns the estimator to ``tau_n`` that long
      after the last ``k_f`` (off by default).

    Parameters
    ----------
    Ts : float or None
        Sampling period [s].  None (the default) means "the loop's": a
        :class:`~fdi_repro.schemes.paper.config.DiagnosisConfig` fills in the sampling period of the
        loop it diagnoses, so it is given once (in :class:`~fdi_repro.loop.simulation.LoopConfig`);
        :func:`rls` and :class:`RecursiveLeastSquares` take it as their ``Ts`` argument.  Every
        conversion of the times to samples (:attr:`period`, :meth:`tau`, :meth:`lam`,
        :attr:`startup_steps`, ...) refuses an unset period (ValueError): there is no default.
    tau_s, tau_n, tau_f, beta : float
        Memory horizons and decay constant [s] (paper: 20, 120, 10, 12).
    startup : float
        Length of the start-up region [s] (default 40 s, see above).
    recover : float or None
        Optional return to ``tau_n`` after a detection [s].
    """

    Ts: float | None = None
    tau_s: float = 20.0
    tau_n: float = 120.0
    tau_f: float = 10.0
    beta: float = 12.0
    startup: float = 40.0
    recover: float | None = None

    def __post_init__(self) -> None:
        if self.Ts is not None:
            object.__setattr__(self, "Ts", check_positive(self.Ts, "Ts"))
        for name in ("tau_s", "tau_n", "tau_f", "beta"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        object.__setattr__(
            self, "startup", check_positive(self.startup, "startup", allow_zero=True)
        )
        if self.recover is not None:
            object.__setattr__(self, "recover", check_positive(self.recover, "recover"))
        for name in ("tau_s", "tau_n", "tau_f"):
            if self.Ts is not None and getattr(self, name) / self.Ts <= 1.0:
                raise ValueError(f"{name} must exceed one sample (Ts), got {getattr(self, name)!r}")

    @property
    def period(self) -> float:
        """The sampling period ``Ts`` [s]; a ValueError while it is unset (the schedule's times
        are in seconds, its laws in samples)."""
        if self.Ts is None:
            raise ValueError(
                "Ts is unset: the schedule's times are in seconds, so its laws need the sampling "
                "period (ForgettingSchedule(Ts=...), .for_period(Ts), or the Ts of rls() and "
                "RecursiveLeastSquares)"
            )
        return self.Ts

    def for_period(self, Ts: float) -> ForgettingSchedule:
        """This schedule with the loop's sampling period (a ValueError if ``Ts`` is set and
        differs)."""
        Ts = check_positive(Ts, "Ts")
        if self.Ts is None:
            return replace(self, Ts=Ts)
        if self.Ts != Ts:
            raise ValueError(f"forgetting.Ts = {self.Ts} differs from the loop's Ts = {Ts}")
        return self

    @property
    def startup_steps(self) -> int:
        """First sample of the nominal region."""
        return int(round(self.startup / self.period))

    @property
    def recover_steps(self) -> int:
        """``recover`` in samples, -1 for never."""
        return -1 if self.recover is None else int(round(self.recover / self.period))

    def kernel_args(self) -> tuple[float, float, float, float, float, int, int]:
        """``(Ts, tau_s, tau_n, tau_f, beta, startup_steps, recover_steps)`` for the kernels."""
        return (
            self.period,
            self.tau_s,
            self.tau_n,
            self.tau_f,
            self.beta,
            self.startup_steps,
            self.recover_steps,
        )

    def tau(self, k, k_f=None) -> np.ndarray:
        """Memory horizon ``tau(k)`` in samples (the estimator's own formula, compiled).

        Parameters
        ----------
        k : int or array_like of int
            Sample index (or indices), ``>= 0``.
        k_f : int or array_like of int, optional
            Sample of the latest detection in force for each entry, negative = none.

        Returns
        -------
        ndarray, broadcast shape of ``k`` and ``k_f``
        """
        kk = np.asarray(k)
        if kk.dtype.kind not in "iu" or np.any(kk < 0):
            raise ValueError("k must be non-negative integers")
        kf = np.asarray(-1 if k_f is None else k_f)
        if kf.dtype.kind not in "iu":
            raise ValueError("k_f must be integers (negative = no detection)")
        try:
            kk, kf = np.broadcast_arrays(kk, kf)
        except ValueError:
            raise ValueError(
                f"k and k_f must broadcast, got shapes {np.shape(k)} and {np.shape(k_f)}"
            ) from None
        out = np.empty(kk.size)
        _kernels().tau_values(
            np.ascontiguousarray(kk, dtype=np.int64).ravel(),
            np.ascontiguousarray(kf, dtype=np.int64).ravel(),
            *self.kernel_args(),
            out,
        )
        return out.reshape(kk.shape)

    def lam(self, k, k_f=None) -> np.ndarray:
        """Forgetting factor ``lambda(k) = 1 - 1/tau(k)``."""
        return 1.0 - 1.0 / self.tau(k, k_f)


def _forgetting(forgetting, Ts) -> ForgettingSchedule | float:
    """The law of :func:`rls` and :class:`RecursiveLeastSquares`: a schedule with its sampling
    period (``Ts``, or its own ``Ts``; refused without either), or a constant ``lambda``
    (``Ts`` is then not needed, but checked when given)."""
    if Ts is not None:
        Ts = check_positive(Ts, "Ts")
    if not isinstance(forgetting, ForgettingSchedule):
        return check_probability(forgetting, "forgetting", open_high=False)
    if Ts is not None:
        return forgetting.for_period(Ts)
    if forgetting.Ts is None:
        raise ValueError(
            "Ts is required: the forgetting schedule's times are in seconds (give Ts, the "
            "sampling period [s], or ForgettingSchedule(Ts=...))"
        )
    return forgetting


def _check_finite_state(theta: np.ndarray, P: np.ndarray) -> None:
    """Refuse a recursion that overflowed: a non-finite ``theta`` or ``P`` (the inputs were
    finite, so the data are too large for floating point)."""
    bad = ~(
        np.isfinite(theta).all(axis=tuple(range(1, theta.ndim))) & np.isfinite(P).all(axis=(1, 2))
    )
    if bad.any():
        raise ValueError(
            f"Phi and y overflow the recursion in run(s) {np.flatnonzero(bad).tolist()} "
            "(non-finite theta or P): rescale the regressors and outputs"
        )


@dataclass(frozen=True, eq=False)
class RLSResult:
    """Whole-record RLS estimates.

    Attributes
    ----------
    theta : ndarray, shape (N, K, m)
        ``theta(k)`` after the update with sample ``k``; rows before ``start`` hold ``theta0``.
    lam : ndarray, shape (N, K)
        Forgetting factor used at each sample (1 where the wind-up guard suspended forgetting,
        NaN-free: 1 before ``start``).
    P : ndarray, shape (N, m, m)
        Final covariance.
    guarded : ndarray of bool, shape (N, K)
        Samples where the wind-up guard acted.
    tau : ndarray, shape (N, K)
        Memory horizon [samples] the schedule asked for at each sample (``1 / (1 - lambda)``
        for a constant ``lambda``), as recorded by the estimator.

    Notes
    -----
    Equality is identity (``eq=False``), as for the package's other containers of arrays
    (:class:`~fdi_repro.detect.pca.PCAModel`, the isolation results): the arrays are writable,
    so a value equality would change with them, and element-wise comparison has no single
    truth value; compare the arrays (``np.array_equal``) when that is what is meant.
    """

    theta: np.ndarray
    lam: np.ndarray
    P: np.ndarray
    guarded: np.ndarray
    tau: np.ndarray


#: The schedule's arguments passed with a constant ``lambda``: their values do not matter (the
#: kernels return the constant before they look at the schedule, so every row of the law
#: table holds it); the paper's values at its 1/3 s.
_CONSTANT_LAW_ARGS = (1.0 / 3.0, 20.0, 120.0, 10.0, 12.0, 120, -1)


def _schedule_args(
    f: ForgettingSchedule | float,
) -> tuple[float, float, float, float, float, float, int, int]:
    """``(const_lam, Ts, tau_s, tau_n, tau_f, beta, startup_steps, recover_steps)``:
    ``const_lam = 0`` selects the schedule."""
    if isinstance(f, ForgettingSchedule):
        return (0.0,) + f.kernel_args()
    return (float(f),) + _CONSTANT_LAW_ARGS


class RecursiveLeastSquares:
    """Batched, step-wise RLS with constant or scheduled forgetting (a small stateful filter).

    Like a Kalman filter object, it holds mutable state (``theta``, ``P``, the sample counter
    ``k`` and the latest detection sample ``k_f`` of each run) and advances one sample per
    :meth:`step`.  The on-line diagnosis loop calls :meth:`fault_detected` at a detection onset
    so that the forgetting schedule switches to its post-fault law from that sample on.  Each
    step runs the compiled update of :mod:`fdi_repro._engine.rls`, the one :func:`rls` and the
    diagnosis loop run, so a record processed step by step gives the same numbers, bit for bit.

    Parameters
    ----------
    n_params : int
        ``m``.
    n_runs : int
        ``N``, runs advanced together.
    forgetting : ForgettingSchedule or float
        Variable schedule (paper) or a constant ``lambda`` in (0, 1].
    theta0 : array_like, shape (m,) or (N, m), optional
        Initial estimate (default zeros).
    p0 : float
        Initial covariance ``P(0) = p0 I`` (default 1e3: an uninformative start).
    trace_max : float
        Wind-up guard level for ``trace(P)`` (default 1e8, see the module docstring).
    k0 : int
        Index of the first sample to be processed.
    Ts : float, optional
        Sampling period [s] of a schedule whose ``Ts`` is unset (required then: the schedule's
        times are in seconds); not needed with a constant ``lambda``.

    Attributes
    ----------
    theta : ndarray, shape (N, m)
    P : ndarray, shape (N, m, m)
    k : int
        Next sample to be processed.
    k_f : ndarray of int, shape (N,)
        Latest detection sample of each run (-1: none).
    lam, tau : ndarray, shape (N,)
        Forgetting factor used and memory horizon [samples] asked for by the last step.
    guarded : ndarray of bool, shape (N,)
        Whether the wind-up guard acted in the last step.
    """

    def __init__(
        self,
        n_params: int,
        n_runs: int = 1,
        forgetting=ForgettingSchedule(),
        theta0=None,
        p0: float = 1e3,
        trace_max: float | None = None,
        k0: int = 0,
        Ts: float | None = None,
    ):
        m = check_int(n_params, "n_params", minimum=1)
        n = check_int(n_runs, "n_runs", minimum=1)
        self.forgetting = _forgetting(forgetting, Ts)
        p0 = check_positive(p0, "p0")
        self.trace_max = check_positive(TRACE_MAX if trace_max is None else trace_max, "trace_max")
        if p0 * m > self.trace_max:
            raise ValueError(f"p0 * n_params = {p0 * m} exceeds trace_max = {self.trace_max}")
        self.theta = np.zeros((n, m))
        if theta0 is not None:
            t0 = as_finite_array(theta0, "theta0", ndim=(1, 2))
            if t0.shape not in ((m,), (n, m)):
                raise ValueError(f"theta0 must have shape ({m},) or ({n}, {m}), got {t0.shape}")
            self.theta[:] = t0
        self.P = np.broadcast_to(p0 * np.eye(m), (n, m, m)).copy()
        self.k = check_int(k0, "k0", minimum=0)
        self.k_f = np.full(n, -1, dtype=np.int64)
        self.lam = np.ones(n)
        self.tau = np.zeros(n)
        self.guarded = np.zeros(n, dtype=bool)

    @property
    def n_runs(self) -> int:
        return self.theta.shape[0]

    @property
    def n_params(self) -> int:
        return self.theta.shape[1]

    def fault_detected(self, mask=None) -> None:
        """Mark the current sample ``k`` (the next one :meth:`step` will process) as ``k_f``.

        Parameters
        ----------
        mask : array_like of bool, shape (N,), optional
            Runs in which a fault was detected now (default: all).
        """
        if mask is None:
            self.k_f[:] = self.k
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.n_runs,) or mask.dtype != bool:
                raise ValueError(
                    f"mask must be a bool array of shape ({self.n_runs},), got "
                    f"{mask.dtype} {mask.shape}"
                )
            self.k_f[mask] = self.k

    def current_lambda(self) -> np.ndarray:
        """Forgetting factor the next step will use, before the wind-up guard, shape (N,)."""
        f = self.forgetting
        if isinstance(f, float):
            return np.full(self.n_runs, f)
        return f.lam(np.full(self.n_runs, self.k, dtype=np.int64), self.k_f)

    def step(self, phi, y) -> np.ndarray:
        """Process sample ``k`` for every run and return ``theta(k)`` (N, m), a view of the state.

        Parameters
        ----------
        phi : array_like, shape (N, m)
            Regressors ``phi(k)``.
        y : array_like, shape (N,)
            Outputs ``y(k)``.

        Raises
        ------
        ValueError
            On bad input, or when the update overflows (non-finite ``theta`` or ``P``: data too
            large for floating point); the state is then left as it was before the call.
        """
        n, m = self.theta.shape
        phi = as_finite_array(phi, "phi")
        y = as_finite_array(y, "y")
        if phi.shape != (n, m):
            raise ValueError(f"phi must have shape ({n}, {m}), got {phi.shape}")
        if y.shape != (n,):
            raise ValueError(f"y must have shape ({n},), got {y.shape}")
        f = self.forgetting
        if isinstance(f, float):
            lam = np.full(n, f)
            self.tau = np.full(n, 1.0 / (1.0 - f) if f < 1 else np.inf)
        else:
            self.tau = f.tau(np.full(n, self.k, dtype=np.int64), self.k_f)
            lam = 1.0 - 1.0 / self.tau
        used = np.empty(n)
        guarded = np.empty(n, dtype=bool)
        before = (self.theta.copy(), self.P.copy())
        _kernels().rls_rows(
            self.theta,
            self.P,
            np.ascontiguousarray(phi),
            np.ascontiguousarray(y),
            lam,
            self.trace_max,
            used,
            guarded,
        )
        try:
            _check_finite_state(self.theta, self.P)
        except ValueError:
            self.theta[:], self.P[:] = before
            raise
        self.lam = used
        self.guarded = guarded
        self.k += 1
        return self.theta


def rls(
    Phi,
    y,
    forgetting=ForgettingSchedule(),
    start: int = 0,
    theta0=None,
    p0: float = 1e3,
    trace_max: float | None = None,
    detections=None,
    Ts: float | None = None,
) -> RLSResult:
    """Run RLS over whole records (batched, compiled); the update of :class:`RecursiveLeastSquares`.

    Parameters
    ----------
    Phi : array_like, shape (N, K, m) or (K, m)
        Regressors (e.g. :func:`fdi_repro.ident.arx.regressor_matrix`).
    y : array_like, shape (N, K) or (K,)
        Outputs.
    forgetting : ForgettingSchedule or float
        Variable schedule or constant ``lambda`` in (0, 1].
    start : int
        First sample processed (``ARXOrder.start`` for complete regressors).
    theta0, p0, trace_max
        See :class:`RecursiveLeastSquares`.
    detections : array_like, optional
        Known detection samples, for off-line studies of the schedule: either one ``k_f`` per
        run, ints of shape (N,) (negative = none), or a bool mask of shape (N, K) with True at
        every ``k_f`` (several detections per run).  ``k_f`` is the first sample processed with
        the post-fault law (the on-line loop's onset at sample ``k`` gives ``k_f = k + 1``).
    Ts : float, optional
        Sampling period [s] of a schedule whose ``Ts`` is unset (required then: the schedule's
        times are in seconds); not needed with a constant ``lambda``.

    Returns
    -------
    RLSResult

    Raises
    ------
    ValueError
        On bad input (the message names the argument), without ``Ts`` for a schedule that has
        none, and when the recursion overflows (non-finite ``theta`` or ``P``: rescale the data).
    """
    Phi = as_finite_array(Phi, "Phi", ndim=(2, 3))
    y = as_finite_array(y, "y", ndim=(1, 2))
    if Phi.ndim == 2:
        Phi, y = Phi[None], y[None] if y.ndim == 1 else y
    if y.shape != Phi.shape[:2]:
        raise ValueError(f"y must have shape {Phi.shape[:2]} to match Phi, got {y.shape}")
    n, K, m = Phi.shape
    if m < 1:
        raise ValueError("Phi must have at least one regressor column")
    start = check_int(start, "start", minimum=0)
    if K - start < 1:
        raise ValueError(f"y is too short: {K} samples with start = {start}")
    f = _forgetting(forgetting, Ts)
    p0 = check_positive(p0, "p0")
    trace_max = check_positive(TRACE_MAX if trace_max is None else trace_max, "trace_max")
    if p0 * m > trace_max:
        raise ValueError(f"p0 * n_params = {p0 * m} exceeds trace_max = {trace_max}")
    th0 = np.zeros((n, m))
    if theta0 is not None:
        t0 = as_finite_array(theta0, "theta0", ndim=(1, 2))
        if t0.shape not in ((m,), (n, m)):
            raise ValueError(f"theta0 must have shape ({m},) or ({n}, {m}), got {t0.shape}")
        th0[:] = t0
    det = np.zeros((n, K), dtype=bool)
    if detections is not None:
        d = np.asarray(detections)
        if d.shape == (n,) and d.dtype.kind in "iu":
            ok = (d >= 0) & (d < K)
            det[np.flatnonzero(ok), d[ok]] = True
        elif d.shape == (n, K) and d.dtype == bool:
            det[:] = d
        else:
            raise ValueError(
                f"detections must be ints of shape ({n},) or a bool mask of shape "
                f"({n}, {K}), got {d.dtype} {d.shape}"
            )
    theta = np.empty((n, K, m))
    lam = np.empty((n, K))
    tau = np.empty((n, K))
    guarded = np.zeros((n, K), dtype=bool)
    P = np.empty((n, m, m))
    _kernels().rls_series(
        np.ascontiguousarray(Phi),
        np.ascontiguousarray(y),
        th0,
        p0,
        start,
        det,
        *_schedule_args(f),
        trace_max,
        theta,
        lam,
        tau,
        guarded,
        P,
    )
    _check_finite_state(theta, P)
    return RLSResult(theta=theta, lam=lam, P=P, guarded=guarded, tau=tau)
