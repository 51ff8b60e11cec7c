"""The two figures of the ``works`` chapter that issue 19 corrected.

* :func:`fdi_repro.figures.schemes.fig_structured` draws the detection signal on its own axis
  (it used to be scaled by 3.2 onto the isolation axis, where it sat at the "unk." tick);
* :func:`fdi_repro.figures.montecarlo.plot_held_isolation` counts a run as held only when it
  has held the right isolation for at least ``min_hold`` seconds before the end of the record
  ("held to the end" is censored by the end of the record).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from fdi_repro.figures.montecarlo import plot_held_isolation  # noqa: E402
from fdi_repro.figures.schemes import fig_structured  # noqa: E402
from fdi_repro.loop.simulation import LoopConfig, simulate  # noqa: E402
from fdi_repro.schemes import registry  # noqa: E402
from fdi_repro.studies import experiments as ex  # noqa: E402
from fdi_repro.studies import montecarlo as mc  # noqa: E402


def test_fig_structured_draws_the_detection_signal_on_its_own_axis():
    loop = LoopConfig()
    sch = registry.get("structured")
    model = sch.fit(simulate(loop, [ex.setup().diagnosis.training_seed]), loop)
    rec = simulate([ex.experiment_config("F1a", loop)], [7])
    res = sch.run(rec, model)
    fig = fig_structured(rec, res, sch.signals(rec, model), window=(780.0, 960.0))
    axes = fig.axes
    fd_ax, fi_ax = axes[-2], axes[-1]
    assert [t.get_text() for t in fd_ax.get_yticklabels()] == ["off", "on"]
    sl = (rec.t >= 780.0) & (rec.t <= 960.0)
    fd = res.fd[0, sl].astype(float)
    assert fd.max() == 1.0  # F1a is detected in the window
    np.testing.assert_array_equal(fd_ax.get_lines()[0].get_ydata(), fd)
    # the isolation axis holds the isolation code and the true sign only: nothing at 3.2
    for ln in fi_ax.get_lines():
        y = np.asarray(ln.get_ydata(), dtype=float)
        assert not np.any(np.isclose(y, 3.2)), ln.get_label()
    assert len(fi_ax.get_lines()) == 2


@pytest.fixture(scope="module")
def small():
    plan = mc.build_plan(["R*1.5", "Kp*1.5"], ["paper", "structured"], roc=False)
    return mc.run_montecarlo(4, plan=plan)


def test_plot_held_isolation_stops_min_hold_before_the_end(small):
    plan = small.plan
    after = plan.K * plan.Ts - plan.fault_time
    fig = plot_held_isolation(small, ("paper", "structured"), min_hold=100.0)
    ax = fig.axes[1]  # Kp*1.5
    for ln, v in zip(ax.get_lines(), ("paper", "structured")):
        t = np.asarray(ln.get_xdata(), dtype=float)
        assert t.max() == pytest.approx(after - 100.0)
        h = small.column("held_isolation_s", v, "Kp*1.5")
        # the last point counts the runs right from at most after - min_hold s to the end
        assert ln.get_ydata()[-1] == pytest.approx(np.mean(h <= after - 100.0))
    # min_hold = 0 is the uncensored curve, to the end of the record
    t0 = plot_held_isolation(small, ("paper",), min_hold=0.0).axes[0].get_lines()[0].get_xdata()
    assert max(t0) == pytest.approx(after)


@pytest.mark.parametrize(
    "kw", [{"min_hold": -1.0}, {"min_hold": 400.0}, {"horizon": 300.0}, {"horizon": 0.0}]
)
def test_plot_held_isolation_rejects_a_hold_or_horizon_past_the_record(small, kw):
    with pytest.raises(ValueError, match="min_hold|horizon"):
        plot_held_isolation(small, ("paper",), **kw)
