"""Tests for fdi_repro.studies.information (what r and y alone say about R against Kp)."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_repro.studies.information import separability_rate

THETA = np.array([-1.2, 0.25, 0.036, 0.023])


def _u(seed=0):
    rng = np.random.default_rng(seed)
    return 0.5 + 0.02 * rng.standard_normal((3, 600))


def test_gain_change_is_inseparable_from_a_controller_gain_change():
    th = THETA.copy()
    th[2:] *= 0.9  # plant gain x 0.9 (e.g. the sensor gain)
    rate, g = separability_rate(_u(), th, THETA, 1e-3, start=100)
    assert rate < 1e-12
    assert g == pytest.approx(0.9, rel=1e-9)


def test_no_change_has_zero_rate_and_a_pole_change_a_positive_one():
    rate0, g0 = separability_rate(_u(), THETA, THETA, 1e-3, start=100)
    assert rate0 < 1e-12 and g0 == pytest.approx(1.0)
    th = THETA.copy()
    th[1] = 0.2  # move a pole
    rate, _ = separability_rate(_u(), th, THETA, 1e-3, start=100)
    assert rate > 1e-3
    # the rate scales with 1 / sigma^2
    rate2, _ = separability_rate(_u(), th, THETA, 2e-3, start=100)
    assert rate2 == pytest.approx(rate / 4, rel=1e-9)


def test_bad_input():
    with pytest.raises(ValueError, match=r"^sigma"):
        separability_rate(_u(), THETA, THETA, 0.0)
    with pytest.raises(ValueError, match=r"^start must be <"):
        separability_rate(_u(), THETA, THETA, 1.0, start=600)
    with pytest.raises(ValueError, match=r"^u must have ndim"):
        separability_rate(np.zeros(5), THETA, THETA, 1.0)
