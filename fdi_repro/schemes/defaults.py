"""The names of the schemes a Monte Carlo compares by default, and nothing else.

The registry's entries (:mod:`fdi_repro.schemes.variants`) import every scheme, and with them
the numerical libraries; ``fdi-repro --help`` lists these names without that cost.
"""

from __future__ import annotations

__all__ = ["DEFAULT_VARIANTS"]

#: The schemes a Monte Carlo compares by default: the paper's, its variants, and the two
#: schemes of the chapter "A diagnosis that works" (settled arming, structured).
DEFAULT_VARIANTS: tuple[str, ...] = (
    "paper",
    "projection",
    "secant",
    "limit-mean",
    "limit-window",
    "limit-chi2",
    "no-feedback",
    "constant-forgetting",
    "t2+q",
    "signal-pca",
    "settled-arming",
    "structured",
)
