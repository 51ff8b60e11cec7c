"""Input validation shared by the package (scikit-learn style: errors name the argument)."""

from __future__ import annotations

import numbers
from collections.abc import Collection, Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "as_finite_array",
    "as_real_array",
    "check_positive",
    "check_int",
    "check_probability",
    "check_choices",
]


def as_finite_array(
    x: ArrayLike,
    name: str,
    ndim: int | tuple[int, ...] | None = None,
    min_len: int | None = None,
    axis: int = -1,
) -> NDArray[np.float64]:
    """Return ``x`` as a float array, refusing complex values, NaN/inf, a wrong ``ndim`` or too
    few samples.

    Parameters
    ----------
    x : array_like
        The data.
    name : str
        Argument name used in the error message.
    ndim : int or tuple of int, optional
        Allowed number(s) of dimensions.
    min_len : int, optional
        Minimum length along ``axis``.
    axis : int
        Axis along which ``min_len`` is checked.
    """
    arr = as_real_array(x, name)
    if ndim is not None:
        allowed = (ndim,) if isinstance(ndim, int) else tuple(ndim)
        if arr.ndim not in allowed:
            raise ValueError(f"{name} must have ndim in {allowed}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    if min_len is not None and (arr.ndim == 0 or arr.shape[axis] < min_len):
        got = 0 if arr.ndim == 0 else arr.shape[axis]
        raise ValueError(f"{name} is too short: needs at least {min_len} samples, got {got}")
    return arr


def as_real_array(x: ArrayLike, name: str) -> NDArray[np.float64]:
    """Return ``x`` as a float array, refusing what is not real numbers (complex values
    included: casting them to float would silently drop the imaginary part); NaN and inf pass.

    Parameters
    ----------
    x : array_like
        The data.
    name : str
        Argument name used in the error message.
    """
    try:
        raw = np.asarray(x)
        if raw.dtype.kind == "c":
            raise TypeError(f"got complex values ({raw.dtype})")
        arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be real numeric array-like ({exc})") from None
    return arr


def check_positive(value: object, name: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float, refusing non-finite, negative (and zero unless allowed).

    ``value`` may be anything: what is not a real number (a bool included) is refused.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return v


def check_int(value: object, name: str, *, minimum: int | None = None) -> int:
    """Return ``value`` as an int, refusing non-integers (a bool included) and values below
    ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {v}")
    return v


def check_probability(
    value: object, name: str, *, open_low: bool = True, open_high: bool = True
) -> float:
    """Return ``value`` as a float in (0, 1) (ends closed when asked)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    lo_ok = v > 0 if open_low else v >= 0
    hi_ok = v < 1 if open_high else v <= 1
    if not (np.isfinite(v) and lo_ok and hi_ok):
        lo = "(" if open_low else "["
        hi = ")" if open_high else "]"
        raise ValueError(f"{name} must be in {lo}0, 1{hi}, got {value!r}")
    return v


def check_choices(
    values: str | Iterable[str], name: str, allowed: Collection[str], what: str
) -> tuple[str, ...]:
    """Return ``values`` (one string or a sequence) as a tuple of unique members of ``allowed``.

    ``what`` names one item in the messages ("parameter", "variant").
    """
    out = (values,) if isinstance(values, str) else tuple(values)
    if not out:
        raise ValueError(f"{name} must name at least one {what}")
    for v in out:
        if v not in allowed:
            raise ValueError(f"{name}: unknown {what} {v!r}; choose from {tuple(allowed)}")
    if len(set(out)) != len(out):
        raise ValueError(f"{name} must be unique, got {out}")
    return out
