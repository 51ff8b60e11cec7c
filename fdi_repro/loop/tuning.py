"""Relay-feedback auto-tuning (Åström & Hägglund, paper ref. [1]) with Ziegler–Nichols PI rules.

The paper's PI (Kp = 1.69, Ti = 6.42 s) "was tuned based on the relay method" (III.B).  Here the
PI of the simulated loop is replaced by a relay with hysteresis around the operating point; the
loop settles into a limit cycle whose period ``Tu`` and output amplitude ``a`` give, through the
describing function of the relay, the ultimate gain ``Ku = 4 h / (pi a)``.  The PI then follows
from a Ziegler–Nichols frequency-response (ultimate-gain) rule:

* ``"modified-ziegler-nichols"``: ``Kp = 0.4 Ku``, ``Ti = 0.8 Tu``, the Ziegler–Nichols PI rule
  as ref. [1] presents it, a modification of the 1942 original, used with the relay;
* ``"ziegler-nichols"`` (the 1942 original): ``Kp = 0.45 Ku``, ``Ti = Tu / 1.2``.

``"astrom-hagglund"`` is still accepted as an old name of the first rule (earlier editions of
the book used it); it names the authors who present the rule, not a rule of their own.

For the paper's numbers the first rule needs ``Ku = 4.225``, ``Tu = 8.03 s``; the second
``Ku = 3.76``, ``Tu = 7.70 s``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .._validate import check_int, check_positive
from .controller import RelayLaw
from .simulation import LoopConfig, simulate

__all__ = ["ZN_RULES", "RULE_ALIASES", "RelayResult", "relay_autotune"]

#: Ziegler–Nichols frequency-response PI rules as (Kp / Ku, Ti / Tu).
ZN_RULES = {"modified-ziegler-nichols": (0.4, 0.8), "ziegler-nichols": (0.45, 1.0 / 1.2)}
#: Old rule names still accepted by :func:`relay_autotune` -> the rule they mean.
RULE_ALIASES = {"astrom-hagglund": "modified-ziegler-nichols"}


@dataclass(frozen=True)
class RelayResult:
    """Outcome of a relay experiment.

    Attributes
    ----------
    Ku : float
        Ultimate gain estimate ``4 h / (pi a)``.
    Tu : float
        Ultimate period [s] (mean of the last full relay cycles).
    amplitude : float
        Output oscillation amplitude ``a`` (half peak-to-peak, normalised units).
    Kp, Ti : float
        PI parameters from ``rule``.
    rule : str
        The rule's name in :data:`ZN_RULES` (an alias is resolved).
    t, y, u : ndarray
        The relay experiment record (single run).
    """

    Ku: float
    Tu: float
    amplitude: float
    Kp: float
    Ti: float
    rule: str
    t: np.ndarray
    y: np.ndarray
    u: np.ndarray


def relay_autotune(
    config: LoopConfig = LoopConfig(),
    h: float = 0.1,
    eps: float | None = None,
    duration: float = 300.0,
    n_cycles: int = 5,
    rule: str = "modified-ziegler-nichols",
    seed: int = 0,
) -> RelayResult:
    """Run a relay experiment on the simulated loop and derive a PI.

    Parameters
    ----------
    config : LoopConfig
        Loop to tune (its faults are ignored; the dither is switched off).
    h : float
        Relay amplitude around the operating-point controller output.
    eps : float, optional
        Hysteresis half-width; default ``5 sqrt(noise_var)`` so sensor noise cannot chatter it.
    duration : float
        Experiment length [s].
    n_cycles : int
        Number of final full cycles averaged for ``Tu`` and ``a``.
    rule : {"modified-ziegler-nichols", "ziegler-nichols"}
        PI rule of :data:`ZN_RULES` (``"astrom-hagglund"``: old name of the first).
    seed : int
        Seed of the sensor noise.

    Returns
    -------
    RelayResult
    """
    rule = RULE_ALIASES.get(rule, rule)
    if rule not in ZN_RULES:
        raise ValueError(
            f"rule must be one of {tuple(ZN_RULES) + tuple(RULE_ALIASES)}, got {rule!r}"
        )
    h = check_positive(h, "h")
    n_cycles = check_int(n_cycles, "n_cycles", minimum=1)
    cfg = replace(config.nominal(), dither_var=0.0, duration=check_positive(duration, "duration"))
    eps = (
        5.0 * np.sqrt(cfg.noise_var) if eps is None else check_positive(eps, "eps", allow_zero=True)
    )
    ctrl = cfg.controller
    rec = simulate(cfg, [seed], law=RelayLaw(h, eps, ctrl.u_min, ctrl.u_max))
    y, u, t = rec.y[0], rec.u[0], rec.t
    ups = np.flatnonzero(u[1:] > u[:-1])  # relay switches to the upper level
    if len(ups) < n_cycles + 2:
        raise ValueError(
            f"duration: only {len(ups)} relay cycles in {duration} s; need {n_cycles + 2}"
        )
    last = ups[-(n_cycles + 1) :]
    Tu = float(np.mean(np.diff(last)) * cfg.Ts)
    seg = y[last[0] : last[-1] + 1]
    a = float((seg.max() - seg.min()) / 2.0)
    Ku = 4.0 * h / (np.pi * a)
    kr, tr = ZN_RULES[rule]
    return RelayResult(
        Ku=float(Ku),
        Tu=Tu,
        amplitude=a,
        Kp=float(kr * Ku),
        Ti=float(tr * Tu),
        rule=rule,
        t=t,
        y=y,
        u=u,
    )
