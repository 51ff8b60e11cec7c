"""How every kernel is compiled: the decorator factory ``_kernel`` (numba's ``njit``,
cached on disk, numpy's error model) and the array types of the kernels' arguments.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["FloatArray", "IntArray", "BoolArray"]


# Array types of the kernels' arguments (C-contiguous, as the callers pass them).
FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

_Kernel = TypeVar("_Kernel", bound=Callable[..., Any])


def _kernel(parallel: bool = False) -> Callable[[_Kernel], _Kernel]:
    """``njit`` as every kernel uses it: cached on disk; ``error_model="numpy"`` (a division by
    zero gives inf/NaN like numpy instead of a per-division Python check: inputs are validated
    before they get here).

    Typed as returning the function itself: numba's dispatcher is called with the arguments of
    the Python function, so its annotations are what the type checker sees at the call sites.
    """
    return cast(
        Callable[[_Kernel], _Kernel], njit(cache=True, error_model="numpy", parallel=parallel)
    )
