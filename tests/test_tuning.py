"""Relay auto-tuning (fdi_repro.loop.tuning) against the exact ultimate point of the sampled loop.

Oracle: python-control's ``stability_margins`` of the loop the relay sees, ``u -> y``
(eq. (15) discretised by ``control.c2d``, the sensor and actuator gains and the loop delay):
the gain margin is the ultimate gain ``Ku`` and ``2 pi / w_pc`` the ultimate period ``Tu``.
"""

import control
import numpy as np
import pytest

from fdi_repro.loop.controller import PIController
from fdi_repro.loop.linear import ultimate_gain
from fdi_repro.loop.plant import motor_tf
from fdi_repro.loop.simulation import LoopConfig, steady_state
from fdi_repro.loop.tuning import RULE_ALIASES, ZN_RULES, relay_autotune


def _margins(cfg: LoopConfig) -> tuple[float, float]:
    G = control.c2d(motor_tf(cfg.motor), cfg.Ts, "zoh") * cfg.sensor_gain * cfg.actuator_gain
    L = G * control.tf([1], [1] + [0] * cfg.delay, cfg.Ts)
    gm, _, _, wpc, _, _ = control.stability_margins(L)
    return float(gm), float(2 * np.pi / wpc)


CASES = [(d, 1 / 3) for d in range(2, 8)] + [(5, 0.25), (5, 0.5)]


@pytest.mark.parametrize("d, Ts", CASES)
def test_exact_ultimate_gain_is_python_control_gain_margin(d, Ts):
    cfg = LoopConfig(delay=d, Ts=Ts)
    Ku, Tu = ultimate_gain(cfg)
    gm, period = _margins(cfg)
    assert Ku == pytest.approx(gm, rel=1e-5)
    assert Tu == pytest.approx(period, rel=1e-5)


@pytest.mark.parametrize("d, Ts", CASES)
def test_relay_estimates_the_ultimate_point(d, Ts):
    cfg = LoopConfig(delay=d, Ts=Ts)
    gm, period = _margins(cfg)
    res = relay_autotune(cfg)
    # the relay switches between the two levels around the operating point (no clipping)
    u_ss, _ = steady_state(cfg)
    late = res.t >= 100.0
    np.testing.assert_allclose(np.unique(res.u[late]), [u_ss - 0.1, u_ss + 0.1], atol=1e-12)
    # period: the sampled relay switches only at sample instants, so within about a sample
    assert abs(res.Tu - period) <= 1.5 * Ts
    # gain: the describing function 4h/(pi a) treats the output as a sine; on this loop it
    # comes out 5-20 % low
    assert 0.8 <= res.Ku / gm <= 1.0
    # the rule: Kp = 0.4 Ku, Ti = 0.8 Tu
    assert (res.Kp, res.Ti) == pytest.approx((0.4 * res.Ku, 0.8 * res.Tu), rel=1e-12)
    assert res.rule == "modified-ziegler-nichols"


def test_rules_and_alias():
    assert ZN_RULES == {
        "modified-ziegler-nichols": (0.4, 0.8),
        "ziegler-nichols": (0.45, 1.0 / 1.2),
    }
    assert RULE_ALIASES == {"astrom-hagglund": "modified-ziegler-nichols"}
    mzn = relay_autotune(LoopConfig())
    old = relay_autotune(LoopConfig(), rule="astrom-hagglund")
    zn = relay_autotune(LoopConfig(), rule="ziegler-nichols")
    assert (old.Kp, old.Ti, old.rule) == (mzn.Kp, mzn.Ti, "modified-ziegler-nichols")
    assert (zn.Ku, zn.Tu) == (mzn.Ku, mzn.Tu)  # one experiment, two rules
    assert (zn.Kp, zn.Ti) == pytest.approx((0.45 * zn.Ku, zn.Tu / 1.2), rel=1e-12)


def test_relay_ignores_the_configured_pi():
    # the relay replaces the PI: its gains cannot change the experiment
    a = relay_autotune(LoopConfig())
    b = relay_autotune(LoopConfig(controller=PIController(Kp=3.0, Ti=2.0)))
    assert (a.Ku, a.Tu) == (b.Ku, b.Tu)


def test_relay_bad_inputs():
    with pytest.raises(ValueError, match=r"^rule must be one of \('modified-ziegler-nichols'"):
        relay_autotune(rule="tyreus-luyben")
    with pytest.raises(ValueError, match=r"^h must be finite and > 0"):
        relay_autotune(h=0.0)
    with pytest.raises(ValueError, match=r"^n_cycles must be >= 1"):
        relay_autotune(n_cycles=0)
    with pytest.raises(ValueError, match=r"^duration: only \d+ relay cycles in 20\.0 s"):
        relay_autotune(duration=20.0)
    with pytest.raises(ValueError, match=r"^eps must be finite and >= 0"):
        relay_autotune(eps=-1.0)
