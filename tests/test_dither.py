"""fdi_repro.studies.dither: the diagnosis against the dither level."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_repro.loop.scenarios import run_seed
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.studies import experiments as ex
from fdi_repro.studies import montecarlo as mc
from fdi_repro.studies.dither import FRACTIONS, dither_setup, dither_study


def test_the_setup_is_trained_at_the_scaled_dither():
    base = LoopConfig()
    s = dither_setup(0.3)
    assert s.loop.dither_var == pytest.approx(0.3 * base.dither_var)
    assert dither_setup(0.0).loop.dither_var == 0.0
    # the nominal model is the one of a training run at that dither, not the paper's
    paper = ex.setup()
    assert not np.allclose(s.nominal.pca.eigenvalues, paper.nominal.pca.eigenvalues)
    np.testing.assert_allclose(
        dither_setup(1.0).nominal.pca.eigenvalues, paper.nominal.pca.eigenvalues
    )
    # no dither: the reference is a constant
    rec = simulate(dither_setup(0.0).loop, [run_seed(7, 0)])
    assert np.ptp(rec.r) == 0.0


def test_a_level_of_the_study_is_the_monte_carlo_of_its_setup():
    st = dither_study([0.3], n_runs=6, scenarios=["nominal", "R*1.5"])
    (lv,) = st["levels"]
    plan = mc.build_plan(["nominal", "R*1.5"], ["paper"], dither_setup(0.3), roc=False)
    r = mc.run_montecarlo(6, plan=plan)
    delay = r.column("detection_delay_s", "paper", "R*1.5")
    e = lv["scenarios"]["R*1.5"]
    assert e["detected_120s_k"] == int(np.sum(delay <= 120.0))
    assert e["detected_120s_n"] == 6
    lo, hi = e["detected_120s_ci"]
    assert lo <= e["detected_120s"] <= hi
    assert set(FRACTIONS) <= set(e)
    fa = r.column("false_alarms", "paper", "nominal")
    assert lv["false_alarms"]["k_runs"] == int(np.sum(fa > 0))
    assert lv["head"]["nominal"]["false_alarms"] == fa.tolist()
    assert lv["limit"] == pytest.approx(plan.limits["paper"])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"scales": []}, r"^scales must be a non-empty sequence"),
        ({"scales": "1"}, r"^scales must be a non-empty sequence"),
        ({"scales": [-1.0]}, r"^scales"),
        ({"n_runs": 0}, r"^n_runs"),
        ({"scenarios": "nominal"}, r"^scenarios must be a non-empty sequence"),
        ({"variant": 3}, r"^variant must be a scheme name"),
        ({"seed": -1}, r"^seed"),
    ],
)
def test_bad_arguments_name_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        dither_study(**kwargs)


def test_bad_setup_arguments():
    with pytest.raises(ValueError, match=r"^scale"):
        dither_setup(-0.1)
    with pytest.raises(ValueError, match=r"^loop must be a LoopConfig"):
        dither_setup(1.0, loop="loop")
