"""Non-default ARX orders end to end: setup -> run_experiments -> summarize -> comparison.

Issue 12.1: ``experiments.setup`` computed the influence study with the default ARX(3, 2, 6)
whatever ``diagnosis.order`` said, so ARX(2, 2, 6) raised and ARX(3, 2, 5) silently paired
ARX(3, 2, 6) influence vectors with an ARX(3, 2, 5) nominal model.
"""

import numpy as np
import pytest
from _comparison_oracle import expected_status

from fdi_repro.ident.arx import ARXOrder
from fdi_repro.isolate.influence import influence_study
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes.paper.config import DiagnosisConfig
from fdi_repro.studies.experiments import DEFAULT_SEED, run_experiments, setup, summarize
from fdi_repro.studies.results import STATUSES, comparison, reproduce, to_json_dict

ORDERS = [ARXOrder(2, 2, 6), ARXOrder(3, 2, 6), ARXOrder(4, 3, 6), ARXOrder(3, 2, 5)]


@pytest.fixture(scope="module", params=ORDERS, ids=lambda o: f"arx{o.na}{o.nb}{o.nk}")
def order_setup(request):
    order = request.param
    return order, setup(diagnosis=DiagnosisConfig(order=order))


def test_setup_builds_the_influence_study_with_the_diagnosis_order(order_setup):
    order, s = order_setup
    m = order.n_params
    assert s.nominal.theta_nom.shape == (m,)
    assert s.imx.Omega.shape == (m, 2) and s.imx.names == ("R", "Kp")
    assert s.influence.theta_nom.shape == (m,)
    # the study of this order, computed directly, is the one setup holds
    direct = influence_study(LoopConfig(), ("R", "Kp"), order=order)
    np.testing.assert_array_equal(s.influence.central.Omega, direct.central.Omega)
    np.testing.assert_array_equal(s.imx.Omega, direct.central.Omega)
    # independent of the influence code: the batch-LS nominal fit of the same order on one
    # long fault-free record (scipy-free normal equations) lies near the study's theta_nom
    rec = simulate(LoopConfig(duration=6000.0), [1001])
    k0 = 180
    y, r = rec.y[0, k0:], rec.r[0, k0:]
    rows = range(order.start, y.size)
    Phi = np.array(
        [
            [-y[k - i] for i in range(1, order.na + 1)]
            + [r[k - order.nk - j] for j in range(order.nb)]
            for k in rows
        ]
    )
    theta_ls = np.linalg.solve(Phi.T @ Phi, Phi.T @ y[order.start :])
    spread = np.linalg.norm(s.influence.theta_spread) * 4  # 4 seeds pooled vs 1 seed
    assert np.linalg.norm(theta_ls - s.influence.theta_nom) < spread
    # closed-loop unit static gain A(1) = B(1) holds for every gamma, so each influence vector
    # has sum(a-part) = sum(b-part): the a/b split of the rows is that of this order
    W = s.imx.Omega
    np.testing.assert_allclose(
        W[: order.na].sum(0), W[order.na :].sum(0), atol=2e-3 * np.abs(W).max()
    )


def test_run_experiments_and_summaries_work_for_every_order(order_setup):
    order, s = order_setup
    m = order.n_params
    res = run_experiments(["nominal", "F1a", "F1b"], [DEFAULT_SEED] * 3, s)
    K = res.record.y.shape[1]
    assert res.theta.shape == (3, K, m)
    assert res.an.shape == (3, K, 2) and res.fm.shape == (3, K, 2)
    assert res.scores.shape[2] == s.nominal.pca.n_components
    # isolation only from the first detection onset on (isolate="latched"), codes only of the
    # two templates
    started = np.logical_or.accumulate(res.onset, axis=1)
    assert np.all(res.fi[~started] == 0) and np.all(res.fi[started] != 0)
    assert set(np.unique(res.fi)) <= {-2, -1, 0, 1, 2}
    nominal, f1a, f1b = (summarize(res, i) for i in range(3))
    assert nominal.detection_delay_s is None and nominal.isolation_delay_s is None
    # the unstable F1b loop is detected within 10 s by every one of these models
    assert f1b.detection_delay_s is not None and 0 <= f1b.detection_delay_s <= 10.0
    assert f1a.detection_delay_s is not None
    assert set(f1a.final_angles_deg) == {"R", "Kp"}


def test_same_run_training_with_another_order():
    order = ARXOrder(4, 3, 6)
    s = setup(diagnosis=DiagnosisConfig(order=order, training="same-run"))
    res = run_experiments(["F1b"], [DEFAULT_SEED], s)
    assert res.nominal.theta_nom.shape == (order.n_params,)
    assert res.imx.Omega.shape == (order.n_params, 2)


def test_comparison_table_for_every_order(order_setup):
    order, _ = order_setup
    rep = reproduce(diagnosis=DiagnosisConfig(order=order))
    rows = comparison(rep)
    assert {r.status for r in rows} <= set(STATUSES)
    data = to_json_dict(rep)
    assert len(data["theta_nom"]) == order.n_params
    for row in data["comparison"]:
        assert row["status"] == expected_status(row, data), row["quantity"]
