"""The controller channel's decisions of the GLR scheme: ``Kp`` (and ``Ti``) by linear least
squares of the parity residual.

A change of the PI law's proportional gain moves the parity residual ``eps_c`` along the ``Kp``
signature ``psi`` (:func:`fdi_repro.ident.parity.controller_residual`), a change of the integral
gain along the delayed error ``e1``.  On the last ``window_c_s`` seconds since the change
(:func:`ctrl_decision`): each configured parameter's column with a linear time trend (so that a
drift fits), against the generic PI change (both columns with trends), with the three tests of
:func:`fdi_repro.schemes.glr.decision.decide`.
"""

from __future__ import annotations

import numpy as np

from ...isolate.influence_matrix import UNKNOWN
from .decision import decide, label_code

__all__ = ["ctrl_decision"]


def ctrl_decision(model, eps, psi, e1, valid, t_hat: int, c: int, s2: float, st=None):
    cfg = model.config
    h = cfg.h
    if st is not None:
        st.pop("chyp", None)
    if "Kp" not in model.ctrl_params and "Ti" not in model.ctrl_params:
        return UNKNOWN, np.nan
    wc = int(round(cfg.window_c_s / model.Ts))
    s = max(t_hat + 2, c - wc + 1)
    if c - s < 6:
        return 0, np.nan
    sl = slice(s, c + 1)
    v = valid[sl]
    E_ = eps[sl][v]
    if E_.size < 8:
        return 0, np.nan
    tau = (np.arange(s, c + 1)[v] - c) / max(wc, 1)
    P = psi[sl][v]
    Q = e1[sl][v]
    X_gen = np.stack([P, tau * P, Q, tau * Q], axis=1)
    rss0 = float(E_ @ E_)
    coef_g, *_ = np.linalg.lstsq(X_gen, E_, rcond=None)
    rss_gen = float(np.sum((E_ - X_gen @ coef_g) ** 2))
    best = None
    for j, name in enumerate(model.names):
        if name not in model.ctrl_params:
            continue
        X = X_gen[:, :2] if name == "Kp" else X_gen[:, 2:]
        coef, *_ = np.linalg.lstsq(X, E_, rcond=None)
        rss = float(np.sum((E_ - X @ coef) ** 2))
        if name == "Kp":
            f = 1.0 + coef[0]
        else:  # Ti -> ki: eps = (ki' - ki) e1 with ki' = ki / (Ti factor)
            f = 1.0 / (1.0 + coef[0] / model.controller.ki)
        if best is None or rss < best[0]:
            best = (rss, j, f)
    assert best is not None  # at least one controller parameter (checked on entry)
    rss_p, j, f = best
    rss_gen = min(rss_gen, rss_p)
    gen_ok, p_ok, ev_ok = decide(rss0, rss_gen, rss_p, E_.size, 4, 2, s2, cfg, h, "C")
    if not gen_ok:
        return 0, np.nan
    if p_ok:
        if ev_ok and st is not None:
            st["chyp"] = (model.names[j], float(f), rss_p / max(E_.size, 1))
        return (label_code(j, f) if ev_ok else 0), f - 1.0
    return UNKNOWN, np.nan
