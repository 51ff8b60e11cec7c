"""Fault isolation with the influence-matrix (IMX) method (paper section II.E, eq. 8-14).

A parametric fault :math:`\\Delta\\gamma_j` in the physical parameter :math:`\\gamma_j`
moves the ARX parameter vector along its *influence vector* (eq. 8-11)::

    theta = theta_nom + Omega_j * dgamma_j,        Omega_j = d theta / d gamma_j   (eq. 9)

so the feature deviation ``dtheta = theta - theta_nom`` lies on the *fault template
line* spanned by ``Omega_j``.  This module isolates the faulty parameter from an
estimated ``dtheta`` in two ways:

* :func:`isolate_by_angle` -- the paper's method: the smallest of all *direct*
  angles (between ``dtheta`` and ``+Omega_j``) and *indirect* angles (between
  ``dtheta`` and ``-Omega_j``) gives the parameter and the sign of the fault;
* :func:`isolate_by_projection` -- the reference method of [12] (eq. 13-14): the
  largest absolute projection of ``dtheta`` on the unit influence vectors.

In both cases the fault magnitude is the least-squares estimate of eq. (12),
``dgamma* = Omega_j^T dtheta / ||Omega_j||^2``.

Units
-----
The columns of ``Omega`` are expected in *relative* units of the physical
parameter, i.e. ``Omega_j = gamma_j_nom * d theta / d gamma_j``, so that the
estimated magnitude reads directly as a relative change: ``dgamma* = 0.5`` means
``gamma_j -> 1.5 gamma_j`` (fault F1a of the paper), ``-0.5`` means
``gamma_j -> 0.5 gamma_j`` (fault F1b).  Nothing in the arithmetic depends on this
convention; it only fixes the meaning of ``magnitude``.

Equivalence of the two decision rules
-------------------------------------
Because eq. (14) uses *unit* influence vectors,
``|Omega_hat_j^T dtheta| = ||dtheta|| |cos(direct_j)|`` and
``min(direct_j, 180 - direct_j)`` is a decreasing function of ``|cos(direct_j)|``.
Hence the angle method and the max-projection method of eq. (14) pick the **same**
parameter and the **same** sign for every ``dtheta`` (they can differ only when two
candidates tie to rounding).  What the angle method adds is an interpretable,
scale-free score (an angle near 0 deg means a clean match, near 90 deg means
``dtheta`` is unexplained by every template).  The rules do differ from the
*unnormalised* variant ``argmax_j |Omega_j^T dtheta|`` (``normalize=False`` in
:func:`isolate_by_projection`), which favours influence vectors of large norm.

Conventions
-----------
* ``dtheta`` has shape ``(..., m)``: any number of leading (batch) axes, e.g.
  ``(N runs, K samples, m)``.  All results have the batch shape ``(...)`` (or
  ``(..., p)`` for per-column quantities); nothing loops over samples.
* A zero ``dtheta`` (every entry exactly 0) has no direction: its direct and
  indirect angles are defined as 90 deg (never NaN), its magnitudes and
  projections are 0, and its isolation is "none" (index -1, sign 0, fi 0).
  A non-zero ``dtheta`` is always isolated to its best template, however poor the
  match (look at ``angle_deg``; near 90 deg means uninformative).
* Ties are resolved towards the lowest column index and, within a column,
  towards the direct (+) template.
* Isolation only runs after a fault has been detected (paper section III.C).  The
  optional ``active`` mask (shape broadcastable to the batch shape) marks the
  samples where it runs; elsewhere the result is "none": index -1, sign 0,
  magnitude 0 and angle 90 deg.
* Bad input raises :class:`ValueError` naming the argument.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .._engine import isolation as _isolation
from .._validate import as_finite_array
from ..loop.scenarios import fault_label

__all__ = [
    "InfluenceMatrix",
    "IsolationResult",
    "direct_angles",
    "indirect_angles",
    "projections",
    "fault_magnitudes",
    "isolate_by_angle",
    "isolate_by_projection",
    "isolation_codes",
    "UNKNOWN",
]

#: Angle (deg) reported where there is no direction (zero ``dtheta``) or no isolation.
NO_ANGLE_DEG = 90.0

#: Isolation code of "a fault, but none of the templates explains it" (outside every
#: ``+-(j + 1)`` for up to 98 templates); schemes that can reject use it in their ``fi``.
UNKNOWN = 99


# --------------------------------------------------------------------------- helpers
def _readonly(a: np.ndarray) -> np.ndarray:
    a = a.copy()
    a.setflags(write=False)
    return a


def _robust_norm(x: np.ndarray, axis: int) -> np.ndarray:
    """Euclidean norm along ``axis`` without overflow/underflow (scaled by max |x|)."""
    s = np.max(np.abs(x), axis=axis, keepdims=True)
    safe = np.where(s > 0, s, 1.0)
    return np.squeeze(s, axis=axis) * np.linalg.norm(x / safe, axis=axis)


def _omega_array(Omega: InfluenceMatrix | ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Omega, unit, norms)`` from an :class:`InfluenceMatrix` or a raw ``(m, p)`` array."""
    if isinstance(Omega, InfluenceMatrix):
        return Omega.Omega, Omega.unit, Omega.norms
    W = as_finite_array(Omega, "Omega", ndim=2)
    _check_omega_shape_and_columns(W, None)
    norms = _robust_norm(W, axis=0)
    return W, W / norms, norms


def _check_omega_shape_and_columns(W: np.ndarray, names: Sequence[str] | None) -> None:
    m, p = W.shape
    if m < 1 or p < 1:
        raise ValueError(f"Omega must have shape (m, p) with m >= 1 and p >= 1, got {W.shape}")
    norms = _robust_norm(W, axis=0)
    zero = np.flatnonzero(norms == 0)
    if zero.size:
        j = int(zero[0])
        who = f" ({names[j]!r})" if names is not None else ""
        raise ValueError(
            f"Omega column {j}{who} has zero norm: an influence vector "
            "with no direction cannot be a fault template"
        )


def _check_dtheta(dtheta: ArrayLike, m: int, name: str = "dtheta") -> np.ndarray:
    D = as_finite_array(dtheta, name)
    if D.ndim < 1:
        raise ValueError(f"{name} must have ndim >= 1 (shape (..., m)), got shape {D.shape}")
    if D.shape[-1] != m:
        raise ValueError(
            f"{name} must have shape (..., m) with m = {m} (rows of Omega), got shape {D.shape}"
        )
    return D


def _check_finite_result(x: np.ndarray, what: str) -> np.ndarray:
    if not np.all(np.isfinite(x)):
        raise ValueError(
            f"{what} overflowed: dtheta is too large or Omega too small for floating point"
        )
    return x


def _active_mask(active: ArrayLike | None, batch_shape: tuple[int, ...]) -> np.ndarray:
    """Validate ``active`` and broadcast it to ``batch_shape`` (all True when ``None``)."""
    if active is None:
        return np.ones(batch_shape, dtype=bool)
    a = np.asarray(active)
    if a.dtype != bool:
        if not (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)):
            raise ValueError(f"active must be a boolean mask, got dtype {a.dtype}")
        if not np.all((a == 0) | (a == 1)):
            raise ValueError("active must be a boolean mask (only 0/1 values allowed)")
        a = a.astype(bool)
    try:
        b = np.broadcast_shapes(a.shape, batch_shape)
    except ValueError:
        b = None
    if b != batch_shape:
        raise ValueError(
            f"active must broadcast to the batch shape {batch_shape} of dtheta, got shape {a.shape}"
        )
    return np.broadcast_to(a, batch_shape)


def _isolate(
    D: np.ndarray,
    unit: np.ndarray,
    norms: np.ndarray,
    active: np.ndarray,
    weight: np.ndarray | None = None,
    check: bool = True,
    angles: bool = True,
) -> tuple[np.ndarray, ...]:
    """The compiled per-sample isolation (:func:`fdi_repro._engine.isolation.isolate_rows`) on
    ``D (..., m)``.

    Returns ``(an, fm, index, sign, angle, magnitude)`` with shapes ``(..., p)`` for the first
    two and ``(...)`` for the others (see the kernel).  Raises if the magnitudes overflow
    (unless ``check`` is False: the angles of a huge ``dtheta`` are still well defined).
    """
    batch = D.shape[:-1]
    m, p = unit.shape
    flat = np.ascontiguousarray(D.reshape(-1, m))
    B = flat.shape[0]
    act = np.ascontiguousarray(np.broadcast_to(active, batch).reshape(B))
    w = np.ones(p) if weight is None else np.ascontiguousarray(weight, dtype=float)
    an = np.empty((B, p))
    fm = np.empty((B, p))
    index = np.empty(B, dtype=np.int64)
    sign = np.empty(B, dtype=np.int64)
    angle = np.empty(B)
    mag = np.empty(B)
    with np.errstate(all="ignore"):
        _isolation.isolate_rows(
            flat,
            np.ascontiguousarray(unit),
            np.ascontiguousarray(norms),
            w,
            act,
            angles,
            an,
            fm,
            index,
            sign,
            angle,
            mag,
        )
    if check:
        _check_finite_result(fm, "fault magnitudes")
    return (
        an.reshape(batch + (p,)),
        fm.reshape(batch + (p,)),
        index.reshape(batch),
        sign.reshape(batch),
        angle.reshape(batch),
        mag.reshape(batch),
    )


# --------------------------------------------------------------------------- containers
@dataclass(frozen=True, eq=False)
class InfluenceMatrix:
    """Influence matrix ``Omega = [Omega_1 ... Omega_p]`` of eq. (10).

    Parameters
    ----------
    Omega : array_like, shape (m, p)
        Column ``j`` is the influence vector ``Omega_j = d theta / d gamma_j`` at
        ``gamma_nom`` (eq. 9), in relative units of ``gamma_j`` (see module notes).
        Finite; no column may be zero.
    names : sequence of str, length p
        Unique, non-empty names of the physical parameters, e.g. ``("R", "Kp")``.
    theta_nom : array_like, shape (m,), optional
        Nominal ARX parameter vector ``theta_nom``; needed only by :meth:`deviation`.

    Notes
    -----
    Stored arrays are read-only copies.  Equality is identity (``eq=False``):
    compare ``Omega``/``names`` explicitly if needed.  Parallel (or anti-parallel)
    columns are allowed but cannot be told apart; check :meth:`angle_between`.
    """

    Omega: np.ndarray
    names: tuple[str, ...]
    theta_nom: np.ndarray | None = None
    _norms: np.ndarray = field(init=False, repr=False)
    _unit: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        W = as_finite_array(self.Omega, "Omega", ndim=2)
        if isinstance(self.names, str) or not isinstance(self.names, Iterable):
            raise ValueError(f"names must be a sequence of str, got {self.names!r}")
        names = tuple(self.names)
        if not all(isinstance(n, str) and n for n in names):
            raise ValueError(f"names must be non-empty strings, got {names!r}")
        if len(names) != W.shape[1]:
            raise ValueError(
                f"names must have one entry per Omega column (p = {W.shape[1]}), got {len(names)}"
            )
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"names must be unique, duplicated: {dup}")
        _check_omega_shape_and_columns(W, names)
        theta_nom = self.theta_nom
        if theta_nom is not None:
            theta_nom = as_finite_array(theta_nom, "theta_nom", ndim=1)
            if theta_nom.shape != (W.shape[0],):
                raise ValueError(
                    f"theta_nom must have shape (m,) = ({W.shape[0]},), got {theta_nom.shape}"
                )
            theta_nom = _readonly(theta_nom)
        norms = _robust_norm(W, axis=0)
        object.__setattr__(self, "Omega", _readonly(W))
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "theta_nom", theta_nom)
        object.__setattr__(self, "_norms", _readonly(norms))
        object.__setattr__(self, "_unit", _readonly(W / norms))

    @classmethod
    def from_columns(
        cls, columns: Mapping[str, ArrayLike], theta_nom: ArrayLike | None = None
    ) -> InfluenceMatrix:
        """Build from ``{name: Omega_j (m,)}`` (column order = mapping order)."""
        if not isinstance(columns, Mapping) or not columns:
            raise ValueError("columns must be a non-empty mapping name -> influence vector")
        cols = []
        for name, v in columns.items():
            v = as_finite_array(v, f"columns[{name!r}]", ndim=1)
            cols.append(v)
        if len({c.shape for c in cols}) != 1:
            raise ValueError(
                f"columns must all have the same length m, got {[c.shape[0] for c in cols]}"
            )
        nom = None if theta_nom is None else as_finite_array(theta_nom, "theta_nom", ndim=1)
        return cls(np.stack(cols, axis=1), tuple(columns), nom)

    # ------------------------------------------------------------------ shape
    @property
    def m(self) -> int:
        """Number of ARX (feature) parameters, rows of ``Omega``."""
        return int(self.Omega.shape[0])

    @property
    def p(self) -> int:
        """Number of physical parameters (fault templates), columns of ``Omega``."""
        return int(self.Omega.shape[1])

    @property
    def norms(self) -> np.ndarray:
        """``||Omega_j||``, shape (p,)."""
        return self._norms

    @property
    def unit(self) -> np.ndarray:
        """Unit influence vectors ``Omega_hat_j = Omega_j / ||Omega_j||`` (eq. 13), (m, p)."""
        return self._unit

    # ------------------------------------------------------------------ access
    def index(self, name: str) -> int:
        """Column index of parameter ``name``."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"name {name!r} is not one of {self.names}") from None

    def column(self, name: str) -> np.ndarray:
        """Influence vector ``Omega_j`` of parameter ``name``, shape (m,) (read-only)."""
        return self.Omega[:, self.index(name)]

    def angle_between(self, name1: str, name2: str) -> float:
        """Direct angle (deg, in [0, 180]) between templates ``Omega_name1`` and ``Omega_name2``.

        The separation of the two template *lines* is ``min(a, 180 - a)``; the
        isolation is reliable when it is large compared with the angular noise of
        ``dtheta`` (paper II.E: "well separated" influence vectors).
        """
        i, j = self.index(name1), self.index(name2)
        an = _isolate(self._unit[None, :, i], self._unit[:, [j]], np.ones(1), np.zeros(1, bool))[0]
        return float(an[0, 0])

    def with_columns(self, names: Sequence[str]) -> InfluenceMatrix:
        """New matrix with the columns ``names`` only, in that order."""
        if isinstance(names, str):
            names = (names,)
        idx = [self.index(n) for n in names]
        if not idx:
            raise ValueError("names must select at least one column")
        return InfluenceMatrix(self.Omega[:, idx], tuple(names), self.theta_nom)

    def deviation(self, theta: ArrayLike) -> np.ndarray:
        """Feature deviation ``dtheta = theta - theta_nom``, shape (..., m)."""
        if self.theta_nom is None:
            raise ValueError("theta_nom is None: this InfluenceMatrix has no nominal vector")
        return _check_dtheta(theta, self.m, "theta") - self.theta_nom


@dataclass(frozen=True, eq=False)
class IsolationResult:
    """Outcome of a single-fault isolation, per batch element (shape ``(...)``).

    Attributes
    ----------
    index : ndarray of int, shape (...)
        0-based column of the isolated parameter; -1 = none (zero ``dtheta`` or inactive).
    sign : ndarray of int, shape (...)
        +1 increase (``dgamma > 0``), -1 decrease, 0 none.
    angle_deg : ndarray of float, shape (...)
        Angle (deg) between ``dtheta`` and the chosen *signed* template
        ``sign * Omega_index``: for the angle method, the minimum of all direct and
        indirect angles; 90 where none.
    magnitude : ndarray of float, shape (...)
        Eq. (12) estimate ``dgamma*`` for the chosen column (signed, relative units);
        0 where none.
    names : tuple of str
        Parameter names (columns of the influence matrix).
    method : str
        ``"angle"`` or ``"projection"`` (``"projection-unnormalized"`` for the variant).
    """

    index: np.ndarray
    sign: np.ndarray
    angle_deg: np.ndarray
    magnitude: np.ndarray
    names: tuple[str, ...]
    method: str

    def __post_init__(self) -> None:
        idx = np.asarray(self.index)
        shape = idx.shape
        for nm in ("sign", "angle_deg", "magnitude"):
            if np.shape(getattr(self, nm)) != shape:
                raise ValueError(
                    f"{nm} must have the shape {shape} of index, got {np.shape(getattr(self, nm))}"
                )
        object.__setattr__(self, "index", _readonly(idx.astype(np.int64)))
        object.__setattr__(self, "sign", _readonly(np.asarray(self.sign).astype(np.int64)))
        object.__setattr__(self, "angle_deg", _readonly(np.asarray(self.angle_deg, dtype=float)))
        object.__setattr__(self, "magnitude", _readonly(np.asarray(self.magnitude, dtype=float)))
        object.__setattr__(self, "names", tuple(self.names))

    @property
    def shape(self) -> tuple[int, ...]:
        """Batch shape ``(...)``."""
        return self.index.shape

    @property
    def isolated(self) -> np.ndarray:
        """Boolean mask, shape (...): a parameter was isolated (``index >= 0``)."""
        return self.index >= 0

    def fi(self) -> np.ndarray:
        """Fault isolation signal ``fi = sign * (index + 1)`` (paper III.C, IV), int, shape (...).

        ``fi = +j`` (1-based) flags an increase of parameter ``j``, ``-j`` a decrease,
        ``0`` no isolation.
        """
        return np.where(self.index >= 0, self.sign * (self.index + 1), 0).astype(np.int64)

    def labels(self) -> np.ndarray:
        """Labels such as ``"R+"``/``"Kp-"``, or ``"none"``; str array, shape (...)."""
        p = len(self.names)
        options = (
            [fault_label(n, -1) for n in reversed(self.names)]
            + ["none"]
            + [fault_label(n, +1) for n in self.names]
        )
        return np.asarray(options)[self.fi() + p]

    def label(self, i: int | tuple[int, ...] = ()) -> str:
        """Label of batch element ``i`` (default ``()`` for a single ``dtheta``), e.g. ``"R+"``."""
        try:
            k, s = self.index[i], self.sign[i]
        except (IndexError, TypeError, ValueError) as exc:
            raise ValueError(
                f"i must index one element of a result of shape {self.shape} ({exc})"
            ) from None
        if np.ndim(k) != 0:
            raise ValueError(
                f"i must index one element of a result of shape {self.shape}, "
                f"got i={i!r} selecting shape {np.shape(k)}"
            )
        k, s = int(k), int(s)
        return "none" if k < 0 else fault_label(self.names[k], s)


# --------------------------------------------------------------------------- functions
def direct_angles(dtheta: ArrayLike, Omega: InfluenceMatrix | ArrayLike) -> np.ndarray:
    """Direct angles between ``dtheta`` and each influence vector ``+Omega_j`` (paper II.E).

    Parameters
    ----------
    dtheta : array_like, shape (..., m)
        Feature deviations ``theta - theta_nom``.
    Omega : InfluenceMatrix or array_like, shape (m, p)
        Influence matrix (eq. 10); no zero column.

    Returns
    -------
    ndarray, shape (..., p)
        Angles in degrees, in [0, 180].  90 where ``dtheta`` is zero.  The indirect
        angle (to ``-Omega_j``) is ``180 - direct``, see :func:`indirect_angles`.
        This is the signal ``an(k)`` of the paper's figures 2-3.  Computed as ``arccos`` of
        the cosine, and by Kahan's formula ``2 atan2(|a - b|, |a + b|)`` for unit vectors near
        0 and 180 deg, where ``arccos`` loses digits.
    """
    _, U, norms = _omega_array(Omega)
    D = _check_dtheta(dtheta, U.shape[0])
    return _isolate(D, U, norms, np.zeros((), bool), check=False)[0]


def indirect_angles(dtheta: ArrayLike, Omega: InfluenceMatrix | ArrayLike) -> np.ndarray:
    """Indirect angles between ``dtheta`` and each ``-Omega_j``: ``180 - direct``, (..., p)."""
    return 180.0 - direct_angles(dtheta, Omega)


def projections(dtheta: ArrayLike, Omega: InfluenceMatrix | ArrayLike) -> np.ndarray:
    """Signed projections ``Omega_hat_j^T dtheta`` on the unit influence vectors (eq. 13).

    Parameters
    ----------
    dtheta : array_like, shape (..., m)
    Omega : InfluenceMatrix or array_like, shape (m, p)

    Returns
    -------
    ndarray, shape (..., p)
        Eq. (13) is the absolute value of this.  0 where ``dtheta`` is zero.
    """
    _, U, norms = _omega_array(Omega)
    D = _check_dtheta(dtheta, U.shape[0])
    with np.errstate(over="ignore"):  # |dtheta| near 1.8e308: refused by name just below
        P = _isolate(D, U, norms, np.zeros((), bool))[1] * norms
    return _check_finite_result(P, "projections")


def fault_magnitudes(dtheta: ArrayLike, Omega: InfluenceMatrix | ArrayLike) -> np.ndarray:
    """Least-squares fault magnitudes ``dgamma*_j = Omega_j^T dtheta / ||Omega_j||^2`` (eq. 12).

    Parameters
    ----------
    dtheta : array_like, shape (..., m)
    Omega : InfluenceMatrix or array_like, shape (m, p)

    Returns
    -------
    ndarray, shape (..., p)
        Signed estimate for every column, each as if it were the single fault
        (relative units of ``gamma_j``; the signal ``fm(k)`` of figures 2-3).
    """
    _, U, norms = _omega_array(Omega)
    D = _check_dtheta(dtheta, U.shape[0])
    return _isolate(D, U, norms, np.zeros((), bool))[1]


def _require_imx(imx: object) -> InfluenceMatrix:
    if not isinstance(imx, InfluenceMatrix):
        raise ValueError(f"imx must be an InfluenceMatrix, got {type(imx).__name__}")
    return imx


def isolate_by_angle(
    dtheta: ArrayLike, imx: InfluenceMatrix, *, active: ArrayLike | None = None
) -> IsolationResult:
    """Isolate a single fault by the minimum direct/indirect angle (the paper's method, II.E).

    For every column ``j`` the direct angle ``d_j`` (to ``+Omega_j``) and the
    indirect angle ``180 - d_j`` (to ``-Omega_j``) are formed; the smallest of these
    ``2p`` angles gives the parameter ``j`` and the sign: +1 (increase) if it is a
    direct angle, -1 (decrease) if indirect.  The magnitude is eq. (12) for that
    column.

    Parameters
    ----------
    dtheta : array_like, shape (..., m)
        Feature deviations ``theta - theta_nom``.
    imx : InfluenceMatrix
        Influence matrix with ``m`` rows and ``p`` named columns.
    active : array_like of bool, broadcastable to shape (...), optional
        Where isolation runs (e.g. after detection, paper III.C).  Elsewhere:
        index -1, sign 0, magnitude 0, angle 90.  Default: everywhere.

    Returns
    -------
    IsolationResult
        Batch shape ``(...)``; ``angle_deg`` is the minimum angle, in [0, 90].

    Notes
    -----
    The minimum over direct and indirect angles is the maximum ``|cos|``, i.e. the largest
    absolute unit projection: the decision is taken on the projections, whose sign symmetry is
    exact, so ties resolve as documented — to the lowest column index, and to the direct
    template (+1) when ``d_j = 90``.  Zero ``dtheta`` gives "none" (index -1, sign 0, angle 90,
    magnitude 0).  The decision equals that of :func:`isolate_by_projection` (module notes).
    """
    imx = _require_imx(imx)
    D = _check_dtheta(dtheta, imx.m)
    act = _active_mask(active, D.shape[:-1])
    _, _, index, sign, angle, mag = _isolate(D, imx.unit, imx.norms, act)
    return IsolationResult(index, sign, angle, mag, imx.names, "angle")


def isolate_by_projection(
    dtheta: ArrayLike,
    imx: InfluenceMatrix,
    *,
    active: ArrayLike | None = None,
    normalize: bool = True,
) -> IsolationResult:
    """Isolate a single fault by the largest projection (eq. 13-14, method of ref. [12]).

    ``index = argmax_j |Omega_hat_j^T dtheta|`` (eq. 14); the sign is that of the
    projection ``Omega_hat_index^T dtheta``, the magnitude eq. (12) for that column.

    Parameters
    ----------
    dtheta : array_like, shape (..., m)
        Feature deviations ``theta - theta_nom``.
    imx : InfluenceMatrix
        Influence matrix with ``m`` rows and ``p`` named columns.
    active : array_like of bool, broadcastable to shape (...), optional
        Where isolation runs; elsewhere index -1, sign 0, magnitude 0, angle 90.
    normalize : bool, default True
        ``True``: the paper's eq. (14) with unit vectors -- same decision as
        :func:`isolate_by_angle`.  ``False``: the unnormalised variant
        ``argmax_j |Omega_j^T dtheta|``, not in the paper, which favours columns of
        large norm; provided for comparison (``method="projection-unnormalized"``).

    Returns
    -------
    IsolationResult
        ``angle_deg`` is the direct angle between ``dtheta`` and the chosen signed
        template ``sign * Omega_index``.

    Notes
    -----
    Zero ``dtheta`` gives "none".  Ties go to the lowest column index; a zero
    projection of a non-zero ``dtheta`` gets sign +1.
    """
    imx = _require_imx(imx)
    if not isinstance(normalize, (bool, np.bool_)):
        raise ValueError(f"normalize must be a bool, got {normalize!r}")
    D = _check_dtheta(dtheta, imx.m)
    act = _active_mask(active, D.shape[:-1])
    _, _, index, sign, angle, mag = _isolate(
        D, imx.unit, imx.norms, act, None if normalize else imx.norms
    )
    method = "projection" if normalize else "projection-unnormalized"
    return IsolationResult(index, sign, angle, mag, imx.names, method)


def isolation_codes(
    dtheta: ArrayLike,
    imx: InfluenceMatrix,
    *,
    active: ArrayLike | None = None,
    normalize: bool = True,
) -> np.ndarray:
    """The isolation signal ``fi = sign * (index + 1)`` only (0: none), without the angles.

    The decision of :func:`isolate_by_angle` (``normalize=True``, the same as eq. (14)) or of
    the unnormalised projection, with no trigonometry: the fast path of a Monte Carlo that
    needs the decision at every sample and the angles only at a few.

    Parameters
    ----------
    dtheta : array_like, shape (..., m)
    imx : InfluenceMatrix
    active : array_like of bool, broadcastable to shape (...), optional
    normalize : bool

    Returns
    -------
    ndarray of int64, shape (...)
    """
    imx = _require_imx(imx)
    if not isinstance(normalize, (bool, np.bool_)):
        raise ValueError(f"normalize must be a bool, got {normalize!r}")
    D = _check_dtheta(dtheta, imx.m)
    act = _active_mask(active, D.shape[:-1])
    _, _, index, sign, _, _ = _isolate(
        D, imx.unit, imx.norms, act, None if normalize else imx.norms, angles=False
    )
    return np.where(index >= 0, sign * (index + 1), 0).astype(np.int64)
