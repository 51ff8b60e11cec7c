"""The loop-delay question: how much transport delay does the paper's loop contain?

Eq. (15) has no delay, yet the paper (i) identifies ARX(3, 2, 6) from ``r`` to ``y``, a pure delay
of 6 samples = 2 s; (ii) reports that after ``R -> 0.5 R`` "the PI controller cannot stabilize
the system"; (iii) says the PI was relay-tuned to ``Kp = 1.69, Ti = 6.42 s``.  A loop delay of
``d`` samples between controller and motor (:attr:`LoopConfig.delay`) is the one free element
that bears on all three, so :func:`delay_study` measures, for each ``d``: the relay-tuned PI
(:mod:`fdi_repro.loop.tuning`), the exact ultimate gain of the sampled loop, the spectral radius of
the linear closed loop with the paper's PI for ``R``, ``1.5 R`` and ``0.5 R``, and the ARX(3, 2, 6)
fit.

Measured (seed 0, relay amplitude ``h = 0.1``, 1200 s nominal record for the ARX fit; the book's
closed-loop chapter regenerates it and ``tests/test_loopdelay.py`` checks the claims below)::

    d  relay Kp / Ti [s]           exact   Tu     rho(R)  rho(1.5R)  rho(0.5R)  ARX(3,2,6)
       0.4Ku/0.8Tu  0.45Ku/Tu/1.2  Ku      [s]                                  fit [%]
    0  14.17/1.07   15.95/1.11     33.40   1.32   0.960   0.966      0.954      62.8
    1   4.45/2.13    5.01/2.22     11.03   2.71   0.960   0.965      0.954      65.0
    2   2.56/3.20    2.88/3.33      7.12   3.89   0.959   0.965      0.954      67.7
    3   1.78/4.27    2.01/4.44      5.41   5.00   0.959   0.964      0.954      70.0
    4   1.60/4.80    1.80/5.00      4.44   6.05   0.958   0.963      0.983      75.8
    5   1.29/5.87    1.46/6.11      3.80   7.06   0.958   0.963      1.002      85.7
    6   1.19/6.40    1.34/6.67      3.36   8.03   0.957   0.962      1.014      82.6
    7   1.10/6.93    1.23/7.22      3.03   8.98   0.958   0.962      1.021      77.6

(``rho``: spectral radius of the linear loop with the paper's PI, Kp = 1.69, Ti = 6.42 s.)

Reasoning for the default ``d = 5``: the sampled PI output reaches the motor through the ZOH one
sample later, so the closed loop's pure delay from ``r`` to ``y`` is ``d + 1`` samples; only
``d = 5`` makes the paper's ``nk = 6`` the true delay of the loop (the identified ``b0, b1`` are
then the two largest impulse-response terms).  ``d = 5`` is also the smallest delay for which the
F1b loop is unstable, as the paper reports ("the PI controller cannot stabilize the system"),
and it puts the relay-tuned ``Ti`` (5.9 s by 0.8 Tu, 6.1 s by Tu/1.2) nearer the paper's 6.42 s
than any ``d <= 4``; by the exact ultimate gain, 0.45 Ku = 1.71 is the paper's Kp = 1.69.
No ``d`` reproduces ``Kp = 1.69`` and ``Ti = 6.42`` together with one rule: the relay ``Kp``
points to ``d ~ 3–4``, ``Ti`` to ``d ~ 6`` (where 0.8 Tu_exact = 6.42 s exactly).  The paper's
relay experiment (amplitude, hysteresis, continuous or sampled) is not described well enough to
settle this; the book reports it as "partly reproduced".
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace

import numpy as np

from .._validate import check_int
from ..ident.arx import ARXOrder, fit_arx, fit_quality, predict_arx
from ..loop.linear import spectral_radius, ultimate_gain
from ..loop.simulation import LoopConfig, simulate
from ..loop.tuning import relay_autotune

__all__ = ["DelayRow", "delay_study"]


@dataclass(frozen=True)
class DelayRow:
    """One row of the loop-delay study (see the module docstring)."""

    delay: int
    relay_Kp: float
    relay_Ti: float
    relay_Ku: float
    relay_Tu: float
    zn_Kp: float
    zn_Ti: float
    Ku: float
    Tu: float
    rho_nominal: float
    rho_R_up: float
    rho_R_down: float
    theta: np.ndarray
    fit_percent: float
    residual_std: float


def delay_study(
    delays: Iterable[int] = range(8),
    base: LoopConfig = LoopConfig(),
    seed: int = 0,
    order: ARXOrder = ARXOrder(),
    duration: float = 1200.0,
    relay_h: float = 0.1,
) -> list[DelayRow]:
    """Measure, for each loop delay ``d``, the evidence listed in the module docstring.

    The ARX(3, 2, 6) columns come from a nominal run of ``duration`` seconds (batch least
    squares, one-step-ahead fit on the same record).
    """
    rows = []
    for d in delays:
        d = check_int(d, "delays", minimum=0)
        cfg = replace(base.nominal(), delay=d)
        ah = relay_autotune(cfg, h=relay_h, seed=seed)
        zn = relay_autotune(cfg, h=relay_h, seed=seed, rule="ziegler-nichols")
        Ku, Tu = ultimate_gain(cfg)
        rec = simulate(replace(cfg, duration=duration), [seed])
        theta = fit_arx(rec.y[0], rec.r[0], order)
        yhat = predict_arx(theta, rec.y[0], rec.r[0], order)
        k0 = order.start
        rows.append(
            DelayRow(
                delay=d,
                relay_Kp=ah.Kp,
                relay_Ti=ah.Ti,
                relay_Ku=ah.Ku,
                relay_Tu=ah.Tu,
                zn_Kp=zn.Kp,
                zn_Ti=zn.Ti,
                Ku=Ku,
                Tu=Tu,
                rho_nominal=spectral_radius(cfg),
                rho_R_up=spectral_radius(cfg.scaled("R", 1.5)),
                rho_R_down=spectral_radius(cfg.scaled("R", 0.5)),
                theta=theta,
                fit_percent=fit_quality(rec.y[0, k0:], yhat[k0:]),
                residual_std=float(np.std(rec.y[0, k0:] - yhat[k0:])),
            )
        )
    return rows
