"""Another machine, played on this one: the discretised plant moved by one unit in the last place.

OpenBLAS chooses its kernels for the CPU it runs on, so scipy's ``expm`` (the plant's exact
zero-order hold) returns matrices that differ in the last bits from one x86-64 machine to the
next, and every result downstream differs with them.  Here every discretised matrix is moved by
one ulp (``np.nextafter``) up or down, the whole set-up (training run, influence study,
nominal model) and the paper's experiments are rebuilt on it, and the results are held to the
stored references by the same comparison as the golden tests (``tests/_golden.py``): continuous
signals within tolerance, every decision identical.  A bit-for-bit comparison fails here.
"""

from __future__ import annotations

import contextlib

import numpy as np
import pytest
from _golden import (
    REFERENCE,
    RTOL_SIGNAL,
    assert_experiments_match,
    assert_montecarlo_matches,
    relative_deviation,
)

from fdi_repro.loop import discrete, simulation
from fdi_repro.schemes.paper.config import DiagnosisConfig
from fdi_repro.studies import experiments as ex


@pytest.fixture(scope="module")
def ref():
    return np.load(REFERENCE)


@contextlib.contextmanager
def moved_by_one_ulp(direction: int):
    """Every ``(Ad, Bd)`` of the simulator (:mod:`fdi_repro.loop.discrete`) moved one ulp
    towards ``direction * inf``."""
    original = discrete.plant_zoh

    def moved(plant, Ts):
        return tuple(np.nextafter(m, direction * np.inf) for m in original(plant, Ts))

    discrete._cached_plan.cache_clear()
    discrete.plant_zoh = moved
    try:
        yield
    finally:
        discrete.plant_zoh = original
        discrete._cached_plan.cache_clear()


@pytest.mark.parametrize("direction", [1, -1], ids=["up", "down"])
def test_paper_experiments_hold_on_another_machine(ref, direction):
    names = [str(n) for n in ref["names"]]
    seeds = [int(x) for x in ref["seeds"]]
    with moved_by_one_ulp(direction):
        s = ex.setup(diagnosis=DiagnosisConfig(isolate="alarm"))
        res = ex.run_experiments(names, seeds, s)
    # the perturbation is real: the loop signals are not the stored bits (so a bit-for-bit
    # comparison would fail), yet far inside the tolerance
    dev = relative_deviation(res.record.y, ref["y"])
    assert 0 < dev < RTOL_SIGNAL / 10
    assert_experiments_match(res, ref)


def test_monte_carlo_holds_on_another_machine(ref):
    with moved_by_one_ulp(1):
        assert_montecarlo_matches(ref, ex.setup(diagnosis=DiagnosisConfig(isolate="alarm")))


def test_the_perturbation_reaches_the_simulator():
    """The patch point is the one the simulator uses (a moved name would make the tests above
    compare unperturbed runs)."""
    cfg = simulation.LoopConfig(duration=30.0)
    base = simulation.simulate(cfg, [1]).y
    with moved_by_one_ulp(1):
        moved = simulation.simulate(cfg, [1]).y
    assert not np.array_equal(base, moved)
    assert relative_deviation(moved, base) < RTOL_SIGNAL
