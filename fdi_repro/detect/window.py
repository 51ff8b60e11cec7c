"""Dynamic PCA by sliding window: centroid test in the scores space (paper Sec. II.D, last §).

The ``L`` most recent ARX parameter vectors ``theta(k-L+1) ... theta(k)`` are projected on the
scores space (eq. (6)); the scores form a cluster whose centroid ``c(k)`` is tested against the
ellipse of eq. (7), ``c_1^2/lambda_1 + c_2^2/lambda_2 <= T^2_alpha``.

* The paper computes the centroid "based on a k-means clustering algorithm".  With a single
  cluster, k-means (which minimises the within-cluster sum of squares) returns exactly the
  arithmetic mean of the points, so the centroid here is the trailing mean of the scores.
* ``cd(k) = sum_i c_i(k)^2 / lambda_i`` is the *squared* Mahalanobis distance between the
  centroid and the origin of the scores space (the paper's plot label is "the distance between
  the centroid and the origin").  It is compared with the limit as in eq. (7).
* ``fd(k) = cd(k) > limit``; its rising edge ``onset`` is the detection instant ``k_f``.

One implementation, three interfaces: the window mean, the T^2 of the centroid and the latch are
the compiled steps of :mod:`fdi_repro._engine.window`, run over whole records by
:func:`window_centroids` / :func:`centroid_statistic` / :func:`alarm_sequence` (off-line), one
sample per call by :class:`WindowDetector` (on-line, batched over runs), and inside the
diagnosis loop (:func:`fdi_repro.schemes.paper.online.online_arx`).  Fed the same samples, the three
give the same numbers bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .._engine import window as _window
from .._validate import as_finite_array, as_real_array, check_int, check_positive
from .pca import PCAModel

__all__ = [
    "window_centroids",
    "centroid_statistic",
    "alarm_sequence",
    "latch",
    "WindowDetector",
]


def _check_window(L, name: str = "L") -> int:
    return check_int(L, name, minimum=2)


def _check_model(model) -> PCAModel:
    if not isinstance(model, PCAModel):
        raise ValueError(f"model must be a PCAModel, got {type(model).__name__}")
    return model


def window_centroids(scores: ArrayLike, L: int) -> tuple[np.ndarray, np.ndarray]:
    """Trailing mean of the last ``L`` score vectors (k-means with one cluster).

    Parameters
    ----------
    scores : array_like, shape (..., K, a)
        Scores (eq. (6)); axis -2 is time (``K`` samples).
    L : int
        Window length, ``2 <= L <= K``.

    Returns
    -------
    centroids : ndarray, shape (..., K, a)
        ``c(k) = mean(scores[..., k-L+1:k+1, :])`` for ``k >= L-1``; **zero** for ``k < L-1``
        (window not yet full), so that the output never contains NaN.
    valid : ndarray of bool, shape (..., K)
        True where the window is full (``k >= L-1``).

    Notes
    -----
    The ring-buffer mean of the on-line detector (compiled), so ``c(k)`` equals the centroid
    :class:`WindowDetector` computes when fed the same scores from sample 0, bit for bit.
    """
    arr = as_finite_array(scores, "scores")
    if arr.ndim < 2 or arr.shape[-1] < 1:
        raise ValueError(f"scores must have shape (..., K, a) with a >= 1, got {arr.shape}")
    L = _check_window(L)
    K = arr.shape[-2]
    if L > K:
        raise ValueError(f"L = {L} is longer than the data (K = {K} samples in scores)")
    flat = np.ascontiguousarray(arr.reshape((-1,) + arr.shape[-2:]))
    cent = np.empty_like(flat)
    _window.centroid_series(flat, L, cent)
    cent[:, : L - 1] = 0.0
    valid = np.broadcast_to(np.arange(K) >= L - 1, arr.shape[:-1]).copy()
    return cent.reshape(arr.shape), valid


def centroid_statistic(model: PCAModel, theta: ArrayLike, L: int) -> tuple[np.ndarray, np.ndarray]:
    """Off-line centroid statistic ``cd(k)`` of a parameter trajectory.

    Parameters
    ----------
    model : PCAModel
        Nominal PCA model.
    theta : array_like, shape (..., K, m)
        ARX parameter vectors; axis -2 is time.
    L : int
        Sliding-window length, ``2 <= L <= K`` (paper: 15).

    Returns
    -------
    cd : ndarray, shape (..., K)
        ``sum_i c_i(k)^2 / lambda_i``, the squared Mahalanobis distance of the window centroid
        from the origin of the scores space (left side of eq. (7)); 0 where not ``valid``.
    valid : ndarray of bool, shape (..., K)
        True where the window is full.

    Notes
    -----
    Identical (to round-off) to the ``cd`` of :class:`WindowDetector` fed sample by sample.
    """
    model = _check_model(model)
    arr = as_finite_array(theta, "theta")
    m = model.n_features
    if arr.ndim < 2 or arr.shape[-1] != m:
        raise ValueError(f"theta must have shape (..., K, m) with m = {m}, got {arr.shape}")
    L = _check_window(L)
    if L > arr.shape[-2]:
        raise ValueError(f"L = {L} is longer than the data (K = {arr.shape[-2]} samples in theta)")
    cent, valid = window_centroids(model.transform(arr), L)
    return model.t2_from_scores(cent), valid


def alarm_sequence(
    cd: ArrayLike, limit: float, valid: ArrayLike | None = None, rearm: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Detection signal and onsets from a ``cd`` sequence (same logic as :class:`WindowDetector`).

    Parameters
    ----------
    cd : array_like, shape (..., K)
        Centroid statistic; the last axis is time.
    limit : float > 0
        Threshold ``T^2_alpha`` (times a gain).
    valid : array_like of bool, shape broadcastable to (..., K), optional
        Full-window mask (from :func:`centroid_statistic`); default all True.  Samples that are
        not valid never alarm and do not count towards re-arming.
    rearm : int >= 1
        Number of consecutive valid samples with ``cd <= limit`` needed after a detection
        before a new excursion can give a new onset.

    Returns
    -------
    fd : ndarray of bool, shape (..., K)
        ``valid & (cd > limit)``.
    onset : ndarray of bool, shape (..., K)
        True at the detection instants ``k_f``: the first sample of an excursion, provided the
        detector was armed (initially armed; disarmed by an onset; re-armed after ``rearm``
        consecutive in-ellipse valid samples).  With ``rearm = 1`` this is the rising edge of
        ``fd``.
    """
    arr = as_finite_array(cd, "cd")
    if arr.ndim < 1:
        raise ValueError(f"cd must have a time axis, got shape {arr.shape}")
    limit = check_positive(limit, "limit")
    rearm = check_int(rearm, "rearm", minimum=1)
    if valid is None:
        ok = np.ones(arr.shape, dtype=bool)
    else:
        try:
            ok = np.broadcast_to(np.asarray(valid, dtype=bool), arr.shape)
        except ValueError:
            raise ValueError(f"valid must broadcast to cd's shape {arr.shape}") from None
    fd = ok & (arr > limit)
    return fd, latch(fd, ok, rearm)


def latch(exceed: ArrayLike, counted: ArrayLike, rearm: int = 1) -> np.ndarray:
    """Detection onsets of an exceedance signal: the detector's latch (compiled).

    Parameters
    ----------
    exceed : array_like of bool, shape (..., K)
        The alarm condition at each sample (e.g. ``cd > limit``, or ``cd > limit or Q > q``).
    counted : array_like of bool, broadcastable to ``exceed``
        Samples that count towards re-arming when not exceeding (the full-window samples).
    rearm : int >= 1
        Consecutive counted samples without exceedance needed to re-arm after an onset.

    Returns
    -------
    onset : ndarray of bool, shape of ``exceed``
        True at the first sample of each excursion while armed (see :func:`alarm_sequence`).
    """
    ex = np.asarray(exceed)
    if ex.dtype != bool or ex.ndim < 1:
        raise ValueError(f"exceed must be a bool array with a time axis, got {ex.dtype} {ex.shape}")
    try:
        ok = np.broadcast_to(np.asarray(counted, dtype=bool), ex.shape)
    except ValueError:
        raise ValueError(f"counted must broadcast to exceed's shape {ex.shape}") from None
    rearm = check_int(rearm, "rearm", minimum=1)
    rows = (math.prod(ex.shape[:-1]), ex.shape[-1])
    onset = np.zeros(ex.shape, dtype=bool)
    _window.alarm_series(
        np.ascontiguousarray(ex.reshape(rows)),
        np.ascontiguousarray(ok.reshape(rows)),
        rearm,
        onset.reshape(rows),  # a view: the kernel writes into onset
    )
    return onset


class WindowDetector:
    """On-line sliding-window PCA detector, batched over ``N`` runs (stateful object).

    Like a Kalman-filter object, it holds state and is advanced one sample at a time with
    :meth:`step`.  The state of each run is a ring buffer of the last ``L`` score vectors
    (shape ``(N, L, a)``), the ring position, the number of samples in the window and the
    alarm latch.  Each step is the compiled detector step of :mod:`fdi_repro._engine.window`.

    Parameters
    ----------
    model : PCAModel
        Nominal PCA model (eq. (3)-(6)).
    limit : float > 0
        Threshold on ``cd`` (e.g. :func:`fdi_repro.detect.limits.t2_limit_paper` or
        :func:`fdi_repro.detect.limits.t2_limit_mean`).
    window : int >= 2
        Window length ``L`` (paper: 15).
    n_runs : int >= 1
        Number ``N`` of independent runs processed together.
    rearm : int >= 1
        Consecutive in-ellipse samples (with a full window) needed to re-arm after a detection.

    Notes
    -----
    * Until a run's window holds ``L`` samples, its ``cd`` is 0 and ``fd`` is False (the
      statistic is not defined yet; 0 keeps the output NaN-free).
    * ``fd(k) = cd(k) > limit``.  ``onset(k)`` is True at the first sample of an excursion if
      the detector is armed: this is the detection instant ``k_f`` to feed back to the RLS
      forgetting schedule.  An onset disarms the run (latch); ``fd`` stays True as long as
      ``cd > limit``.  Once ``cd`` has been back inside the ellipse for ``rearm`` consecutive
      full-window samples, the run re-arms and a later excursion produces a new onset.
      With ``rearm = 1``, ``onset`` is exactly the rising edge of ``fd``; a larger ``rearm``
      ignores short dips inside the ellipse (no repeated onsets for one fault).
    * Samples of inactive runs (``active`` False in :meth:`step`) are not pushed: the run's
      state is frozen and its outputs are ``cd = 0``, ``fd = False``, ``onset = False``.
    * The centroid is a running sum of the ring, re-synchronised from the ring every ``L``
      pushes, so round-off does not accumulate over long runs.
    """

    def __init__(
        self, model: PCAModel, limit: float, window: int = 15, n_runs: int = 1, rearm: int = 1
    ) -> None:
        self._model = _check_model(model)
        self._limit = check_positive(limit, "limit")
        self._L = _check_window(window, "window")
        self._N = check_int(n_runs, "n_runs", minimum=1)
        self._rearm = check_int(rearm, "rearm", minimum=1)
        a = model.n_components
        self._P = np.ascontiguousarray(model.loadings)  # (m, a)
        self._mean = np.ascontiguousarray(model.mean)
        self._inv_scale = 1.0 / model.scale
        self._inv_lam = 1.0 / model.eigenvalues[:a]
        self._ring = np.zeros((self._N, self._L, a))
        self._sums = np.zeros((self._N, a))
        self._pos = np.zeros(self._N, dtype=np.int64)
        self._count = np.zeros(self._N, dtype=np.int64)
        self._armed = np.ones(self._N, dtype=bool)
        self._below = np.zeros(self._N, dtype=np.int64)

    # ------------------------------------------------------------------ read-only views
    @property
    def model(self) -> PCAModel:
        """The nominal PCA model."""
        return self._model

    @property
    def limit(self) -> float:
        """Threshold on ``cd``."""
        return self._limit

    @property
    def window(self) -> int:
        """Window length ``L``."""
        return self._L

    @property
    def n_runs(self) -> int:
        """Number of runs ``N``."""
        return self._N

    @property
    def rearm(self) -> int:
        """Re-arming length."""
        return self._rearm

    @property
    def count(self) -> np.ndarray:
        """Samples currently in each run's window, shape ``(N,)``, in ``[0, L]`` (copy)."""
        return self._count.copy()

    @property
    def armed(self) -> np.ndarray:
        """Whether each run can produce a new onset, shape ``(N,)`` (copy)."""
        return self._armed.copy()

    # ------------------------------------------------------------------ operations
    def reset(self, mask: ArrayLike | None = None, *, keep_alarm: bool = False) -> None:
        """Clear the window of the selected runs.

        Parameters
        ----------
        mask : array_like of bool, shape (N,), optional
            Runs to reset; default all.
        keep_alarm : bool
            If False (default) the alarm latch is also reset (run armed again).  If True the
            latch is kept, so a fault still present when the window refills gives no new onset.
        """
        sel = self._check_mask(mask, "mask")
        # an empty window refills from slot 0, and its first full window (slot L - 1) sums the
        # ring afresh: the old ring and sums are never read again, so they are left as they are
        self._pos[sel] = 0
        self._count[sel] = 0
        if not keep_alarm:
            self._armed[sel] = True
            self._below[sel] = 0

    def _check_mask(self, mask, name: str) -> np.ndarray:
        if mask is None:
            return np.ones(self._N, dtype=bool)
        arr = np.asarray(mask)
        if arr.shape != (self._N,) or arr.dtype != bool:
            raise ValueError(
                f"{name} must be a bool array of shape ({self._N},), "
                f"got dtype {arr.dtype} shape {arr.shape}"
            )
        return arr

    def step(
        self, theta: ArrayLike, active: ArrayLike | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Push one parameter vector per run and test the window centroid.

        Parameters
        ----------
        theta : array_like, shape (N, m)
            Current ARX parameter estimate of each run.  Rows of inactive runs are ignored
            (they may hold NaN); active rows must be finite.
        active : array_like of bool, shape (N,), optional
            Runs to update; default all.

        Returns
        -------
        cd : ndarray, shape (N,)
            Squared Mahalanobis distance of the window centroid (0 until the window is full,
            and for inactive runs).
        fd : ndarray of bool, shape (N,)
            ``cd > limit``.
        onset : ndarray of bool, shape (N,)
            Detection instants (rising edge with latching/re-arming, see class notes).
        """
        arr = as_real_array(theta, "theta")
        m = self._model.n_features
        if arr.shape != (self._N, m):
            raise ValueError(f"theta must have shape ({self._N}, {m}), got {arr.shape}")
        act = self._check_mask(active, "active")
        if not np.isfinite(arr[act]).all():
            raise ValueError("theta contains NaN or inf in an active run")
        x = np.ascontiguousarray(np.where(act[:, None], arr, self._mean))
        cd = np.empty(self._N)
        fd = np.empty(self._N, dtype=bool)
        onset = np.empty(self._N, dtype=bool)
        _window.detector_rows(
            x,
            np.ascontiguousarray(act),
            self._mean,
            self._inv_scale,
            self._P,
            self._inv_lam,
            self._limit,
            self._rearm,
            self._ring,
            self._sums,
            self._pos,
            self._count,
            self._armed,
            self._below,
            cd,
            fd,
            onset,
        )
        return cd, fd, onset
