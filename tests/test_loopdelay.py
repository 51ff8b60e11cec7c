"""The loop-delay evidence recorded in fdi_repro.studies.loopdelay's docstring."""

import control
import numpy as np
import pytest

from fdi_repro.loop.linear import closed_loop_matrix, spectral_radius, ultimate_gain
from fdi_repro.loop.plant import motor_tf
from fdi_repro.loop.simulation import LoopConfig
from fdi_repro.studies.loopdelay import delay_study


@pytest.mark.parametrize("d", [0, 1, 5])
def test_closed_loop_poles_match_python_control(d):
    cfg = LoopConfig(delay=d)
    Ts, c = cfg.Ts, cfg.controller
    G = control.c2d(motor_tf(cfg.motor), Ts, "zoh") * cfg.sensor_gain * cfg.actuator_gain
    ki = c.Kp * Ts / c.Ti
    C = control.tf([c.Kp, ki - c.Kp], [1, -1], Ts)  # Kp + ki / (z - 1)
    delay = control.tf([1], [1] + [0] * d, Ts)  # z^-d
    L = C * G * delay
    T = control.feedback(L, 1)
    ours = np.sort_complex(np.linalg.eigvals(closed_loop_matrix(cfg)))
    theirs = np.sort_complex(np.asarray(control.poles(T)))
    # the state matrix may carry extra poles at 0 (delay buffer) that cancel in the tf
    ours_nz = ours[np.abs(ours) > 1e-9]
    theirs_nz = theirs[np.abs(theirs) > 1e-9]
    np.testing.assert_allclose(np.sort(np.abs(ours_nz)), np.sort(np.abs(theirs_nz)), atol=1e-7)
    assert spectral_radius(cfg) == pytest.approx(np.max(np.abs(theirs)), abs=1e-7)


def test_ultimate_gain_is_marginal():
    cfg = LoopConfig()
    Ku, Tu = ultimate_gain(cfg)
    from dataclasses import replace

    below = replace(cfg, controller=replace(cfg.controller, Kp=0.99 * Ku, Ti=1e12))
    above = replace(cfg, controller=replace(cfg.controller, Kp=1.01 * Ku, Ti=1e12))
    assert spectral_radius(below) < 1 < spectral_radius(above)
    assert 6.0 < Tu < 8.0


def test_default_delay_is_the_one_consistent_with_the_paper():
    rows = delay_study(range(8))
    by_d = {r.delay: r for r in rows}
    # F1b unstable only from d = 5 on: d = 5 is the smallest delay reproducing it
    assert all(by_d[d].rho_R_down < 1 for d in range(5))
    assert all(by_d[d].rho_R_down > 1 for d in range(5, 8))
    # the nominal and F1a loops stay stable for every d
    assert all(r.rho_nominal < 1 and r.rho_R_up < 1 for r in rows)
    # ARX(3,2,6) fits best where nk = 6 is the true loop delay d + 1
    assert max(rows, key=lambda r: r.fit_percent).delay == 5
    assert LoopConfig().delay == 5
    # relay Ti nearest 6.42 s for d in 5..6, relay Kp nearest 1.69 for d in 3..4
    assert min(rows, key=lambda r: abs(r.relay_Ti - 6.42)).delay in (5, 6)
    assert min(rows, key=lambda r: abs(r.relay_Kp - 1.69)).delay in (3, 4)
