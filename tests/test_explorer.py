"""The live explorer (fdi_repro.explorer): runs, verdicts, setup cache, input errors, panel."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_repro.explorer import NO_FAULT, VERDICTS, SetupCache, build_panel, explore, verdict
from fdi_repro.studies.experiments import RunSummary, run_experiments, setup


@pytest.fixture(scope="module")
def cache():
    return SetupCache()


# ------------------------------------------------------------------ the run behind the verdict


def test_default_is_the_named_experiment_F1a(cache):
    """explore()'s defaults are F1a: the same signals as run_experiments(["F1a"], [7], ...)."""
    ex = explore(cache=cache)
    ref = run_experiments(["F1a"], [7], setup())
    assert ex.result.record.configs[0] == ref.record.configs[0]
    for name in ("fd", "fi", "cd", "an", "fm", "theta"):
        np.testing.assert_array_equal(getattr(ex.result, name), getattr(ref, name), err_msg=name)


def test_fault_schedule_follows_the_arguments(cache):
    ex = explore("J", 1.3, 600.0, seed=3, cache=cache)
    cfg = ex.result.record.configs[0]
    assert [(f.parameter, f.factor, f.time) for f in cfg.faults] == [("J", 1.3, 600.0)]
    assert ex.seed == 3 and ex.result.n_runs == 1
    assert explore(None, cache=cache).result.record.configs[0].faults == ()


# ---------------------------------------------------------------------- verdicts, known answers


@pytest.mark.parametrize(
    "kwargs, status, expected, isolated",
    [
        # One influence vector: the isolation can only choose the sign of the projection, so the
        # answer is known by construction (a decrease must come out negative, an increase positive).
        (dict(parameter="R", factor=0.5, influence=("R",)), "isolated", "R-", "R-"),
        (dict(parameter="Kp", factor=1.5, influence=("Kp",)), "isolated", "Kp+", "Kp+"),
        (dict(parameter="Kp", factor=0.5, influence=("Kp",)), "isolated", "Kp-", "Kp-"),
        # A fault of a parameter without an influence vector is never isolable, whatever is named.
        (dict(parameter="Kp", factor=1.5, influence=("R",)), "not isolable", "Kp+", "R-"),
        (dict(parameter="J", factor=2.0), "not isolable", "J+", "R+"),
        # The book's Results chapter: Kp+ is isolated, F1b (0.5 R) ends as Kp+ (the nearly opposite
        # templates), F1a ends as R+ (its detection does not last, the latched isolation does);
        # the fault-free run has no alarm.
        (dict(parameter="Kp", factor=1.5), "isolated", "Kp+", "Kp+"),
        (dict(parameter="R", factor=0.5), "misisolated", "R-", "Kp+"),
        (dict(), "isolated", "R+", "R+"),
        (dict(parameter=None), "no alarm", "none", "none"),
    ],
)
def test_verdicts_with_known_answers(cache, kwargs, status, expected, isolated):
    v = explore(cache=cache, **kwargs).verdict
    assert (v.status, v.expected, v.isolated) == (status, expected, isolated), v.text
    assert v.status in VERDICTS
    assert (expected in v.text) if kwargs.get("parameter", "R") else v.text.startswith("No fault")


def _summary(**kw) -> RunSummary:
    base = dict(
        detection_delay_s=2.0,
        false_alarms_before_fault=0,
        isolated_parameter="R",
        isolated_sign=1,
        isolation_delay_s=2.5,
        isolation_after_detection_s=0.5,
        fault_magnitude=0.5,
        final_angles_deg={"R": 5.0, "Kp": 170.0},
        detected_fraction_after=1.0,
        correct_fraction=0.9,
    )
    base.update(kw)
    return RunSummary(**base)


@pytest.mark.parametrize(
    "summary_kw, parameter, factor, status",
    [
        ({}, "R", 1.5, "isolated"),
        ({"isolated_sign": -1}, "R", 1.5, "misisolated"),  # right parameter, wrong sign
        ({"isolated_parameter": "Kp"}, "R", 1.5, "misisolated"),
        ({"isolated_parameter": None, "isolated_sign": None}, "R", 1.5, "not isolated"),
        ({"isolated_sign": -1}, "R", 0.5, "isolated"),
        ({"detection_delay_s": None}, "R", 1.5, "not detected"),
        ({"detection_delay_s": None}, "J", 1.5, "not detected"),  # undetected before unisolable
        ({}, "J", 1.5, "not isolable"),
        ({"detection_delay_s": None}, None, 1.0, "no alarm"),
        ({"detection_delay_s": None, "false_alarms_before_fault": 2}, None, 1.0, "false alarm"),
    ],
)
def test_verdict_rules(summary_kw, parameter, factor, status):
    v = verdict(_summary(**summary_kw), parameter, factor, ("R", "Kp"))
    assert v.status == status, v.text


def test_verdict_text_counts_false_alarms_before_the_fault():
    v = verdict(_summary(false_alarms_before_fault=3), "R", 1.5, ("R", "Kp"))
    assert v.status == "isolated" and "3 false alarms before the fault" in v.text


# ------------------------------------------------------------------------------ the setup cache


def test_setup_cache_keys_on_delay_threshold_influence():
    c = SetupCache()
    a = explore("R", 1.5, cache=c)
    b = explore("Kp", 0.5, 300.0, seed=11, cache=c)  # other fault and seed: same setup
    assert len(c) == 1 and a.setup is b.setup
    explore(cache=c, delay=4)
    explore(cache=c, threshold="eq7")
    explore(cache=c, influence=("Kp", "R"))  # order matters: another matrix
    assert len(c) == 4
    assert c.get(4, "paper", ("R", "Kp")).loop.delay == 4
    assert c.get(5, "eq7", ("R", "Kp")).diagnosis.threshold == "eq7"
    assert c.get(5, "paper", ("Kp", "R")).imx.names == ("Kp", "R")
    assert len(c) == 4


# ------------------------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(parameter="X"), "parameter"),
        (dict(parameter=3), "parameter"),
        (dict(factor=0.0), "factor"),
        (dict(factor=-1.5), "factor"),
        (dict(factor=1.0), "factor"),
        (dict(factor=float("nan")), "factor"),
        (dict(fault_time=0.0), "fault_time"),
        (dict(fault_time=1200.0), "fault_time"),
        (dict(fault_time="840"), "fault_time"),
        (dict(seed=-1), "seed"),
        (dict(seed=1.5), "seed"),
        (dict(delay=-1), "delay"),
        (dict(delay=2.0), "delay"),
        (dict(threshold="paper2"), "threshold"),
        (dict(threshold=None), "threshold"),
        (dict(influence=()), "influence"),
        (dict(influence=("R", "Q")), "influence"),
        (dict(influence=("R", "R")), "influence"),
        (dict(parameter=["R"]), "parameter"),
        (dict(cache={}), "cache"),
    ],
)
def test_bad_input_names_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        explore(**kwargs)


# ------------------------------------------------------------------------------------ the panel


def test_panel_builds_its_widgets_and_redraws_on_change():
    pytest.importorskip("ipywidgets")
    import html

    import ipywidgets as w

    c = SetupCache()
    panel = build_panel(c)
    assert set(panel.controls) == {
        "parameter",
        "factor",
        "fault_time",
        "seed",
        "delay",
        "threshold",
        "influence",
    }
    assert all(isinstance(ctl, w.Widget) for ctl in panel.controls.values())
    assert isinstance(panel.widget, w.VBox) and panel.figure in panel.widget.children
    # Starts at explore()'s defaults (F1a), figure drawn.
    assert html.escape(explore(cache=c).verdict.text) in panel.verdict.value
    first_png = panel.figure.value
    assert first_png[:8] == b"\x89PNG\r\n\x1a\n" and len(first_png) > 10_000
    # A new factor: the verdict and the figure are redrawn (F1b), the setup is reused.
    panel.controls["factor"].value = 0.5
    assert html.escape(explore("R", 0.5, cache=c).verdict.text) in panel.verdict.value
    assert panel.figure.value != first_png and len(c) == 1
    # An input out of range shows its error instead of raising in the widget callback.
    panel.controls["factor"].value = 1.0
    assert "out of range" in panel.verdict.value and "factor" in panel.verdict.value
    panel.controls["parameter"].value = NO_FAULT
    assert "no alarm" in panel.verdict.value
    panel.controls["delay"].value = 4
    assert len(c) == 2
    bundle = panel._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" in bundle
    assert bundle["text/plain"].startswith("Explorer panel")


def test_panel_bad_dpi():
    pytest.importorskip("ipywidgets")
    with pytest.raises(ValueError, match=r"^dpi\b"):
        build_panel(dpi=0)
