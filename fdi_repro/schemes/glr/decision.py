"""The three tests of every decision of the GLR scheme, and the label codes.

At a decision on a window of ``n`` samples, with the residual sums of squares of "no fault"
(``rss0``), of the *generic* hypothesis (any plant or PI change, ``rss_gen``) and of the best
single-parameter hypothesis (``rss_p``), all in units of the on-line noise variance ``s2``:

* the generic hypothesis fits (the window is stationary since the change): ``rss_gen / s2``
  below the ``chi2_{n - k_gen}`` quantile at ``alpha_gen`` plus a relative model tolerance;
* the parameter explains the change as well as the generic model: ``(rss_p - rss_gen) / s2``
  below the ``chi2_{k_gen - k_p}`` quantile at the level of the window's kind (``alpha``;
  ``alpha_b`` on sliding windows, ``alpha_early`` on short switch windows) plus the tolerance;
* the evidence against "no fault" is the detection's own: ``(rss0 - rss_p) / (2 s2) >= h``.
"""

from __future__ import annotations

import functools

from scipy import stats

from .config import GLRConfig

__all__ = ["chi2_quantile", "decide", "label_code"]


@functools.lru_cache(maxsize=100000)
def chi2_quantile(dof: float, alpha: float) -> float:
    """Upper ``alpha`` quantile of the chi-square law with ``dof`` degrees of freedom."""
    return float(stats.chi2.isf(alpha, dof))


def decide(
    rss0: float,
    rss_gen: float,
    rss_p: float,
    n: int,
    n_gen_par: int,
    n_p_par: int,
    s2: float,
    cfg: GLRConfig,
    h: float,
    mode: str = "S",
) -> tuple[bool, bool, bool]:
    """The three tests (module docstring): ``(generic_ok, p_ok, evidence_ok)``.

    ``mode`` is the window's kind: ``"S"`` a switch window (``"Sq"`` with the model-uncertainty
    columns, ``"R"`` a ramp), ``"B"`` a sliding window (level ``alpha_b``), ``"C"`` the
    controller channel.
    """
    E = max(rss0 - rss_gen, 0.0) / s2
    dof = max(n - n_gen_par, 1)
    gen_ok = rss_gen / s2 <= chi2_quantile(dof, cfg.alpha_gen) + cfg.tol_gen * E
    a = cfg.alpha_b if mode == "B" else (cfg.alpha_early if n < cfg.early_n else cfg.alpha)
    p_ok = (rss_p - rss_gen) / s2 <= chi2_quantile(n_gen_par - n_p_par, a) + cfg.tol * E
    ev_ok = (rss0 - rss_p) / (2.0 * s2) >= h
    return gen_ok, p_ok, ev_ok


def label_code(j: int, gamma: float) -> int:
    """Code of parameter ``j`` moved by the multiplier ``gamma``: ``+(j + 1)`` up, ``-(j + 1)``
    down."""
    return (j + 1) * (1 if gamma > 1 else -1)
