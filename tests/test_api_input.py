"""Bad input to the paper's scheme is refused when it is given, with a message naming it.

The probes of issue 16 against :class:`fdi_repro.schemes.paper.config.DiagnosisConfig`,
:func:`fdi_repro.schemes.paper.nominal.train_nominal`,
:func:`fdi_repro.schemes.paper.diagnosis.diagnose` and :func:`fdi_repro.studies.experiments.setup`:
each was a traceback from deep inside, a late refusal, or silently accepted garbage.
"""

import numpy as np
import pytest

from fdi_repro.isolate.influence_matrix import InfluenceMatrix
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes.paper.config import DiagnosisConfig
from fdi_repro.schemes.paper.diagnosis import diagnose
from fdi_repro.schemes.paper.nominal import NominalModel, train_nominal
from fdi_repro.studies.experiments import experiment_config, setup


# ------------------------------------------------------------------ DiagnosisConfig, when built
@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"training_window": "ab"}, r"^training_window must be \(t0, t1\)"),
        ({"training_window": (40.0,)}, r"^training_window must be \(t0, t1\)"),
        ({"training_window": (1.0, 2.0, 3.0)}, r"^training_window must be \(t0, t1\)"),
        ({"training_window": ("a", "b")}, r"^training_window must be \(t0, t1\)"),
        ({"training_window": (float("nan"), 840.0)}, r"^training_window must be \(t0, t1\)"),
        ({"training_window": (-1.0, 840.0)}, r"^training_window must be \(t0, t1\)"),
        ({"training_window": (840.0, 840.0)}, r"^training_window must be \(t0, t1\)"),
        ({"training_window": 840.0}, r"^training_window must be \(t0, t1\)"),
        ({"n_components": 0}, r"^n_components must be >= 1, got 0"),
        ({"n_components": 2.5}, r"^n_components must be an integer, got 2\.5"),
        ({"n_components": True}, r"^n_components must be an integer"),
        ({"n_components": 6}, r"^n_components must be <= m = 5"),
        ({"variance": 2}, r"^variance must be in \(0, 1\], got 2"),
        ({"variance": float("nan")}, r"^variance must be in \(0, 1\], got nan"),
        ({"variance": 0.0}, r"^variance must be in \(0, 1\]"),
        ({"variance": "0.8"}, r"^variance must be a real number"),
    ],
)
def test_diagnosis_config_refuses_bad_values_when_built(kwargs, message):
    with pytest.raises(ValueError, match=message):
        DiagnosisConfig(**kwargs)


def test_diagnosis_config_accepts_the_edges_and_normalises_the_window():
    cfg = DiagnosisConfig(training_window=[40, 840], n_components=5, variance=1.0)
    assert cfg.training_window == (40.0, 840.0) and isinstance(cfg.training_window, tuple)
    assert DiagnosisConfig(training_window=(0, 1)).training_window == (0.0, 1.0)
    assert DiagnosisConfig(n_components=np.int64(2)).n_components == 2


# ------------------------------------------------------------------ train_nominal
@pytest.fixture(scope="module")
def nominal():
    return train_nominal(simulate(LoopConfig(), [20051]))


def test_the_nominal_model_records_its_sampling_period(nominal):
    assert nominal.Ts == LoopConfig().Ts
    assert train_nominal(simulate(LoopConfig(Ts=0.5), [1])).Ts == 0.5
    with pytest.raises(ValueError, match=r"^Ts must be finite and > 0"):
        NominalModel(nominal.pca, nominal.theta_nom, nominal.limit, nominal.samples, 0.0)


@pytest.mark.parametrize("ramp", [0.0, 60.0])
def test_train_nominal_refuses_a_fault_inside_the_training_window(ramp):
    rec = simulate(experiment_config("F1a", fault_time=300.0, ramp=ramp), [1])
    with pytest.raises(
        ValueError, match=r"^record: run 0 has a fault from 300 s, inside the training_window"
    ):
        train_nominal(rec)
    # a window that ends before the fault is fault-free: accepted
    early = train_nominal(rec, DiagnosisConfig(training_window=(40.0, 300.0)))
    assert early.samples.shape == (780, 5)  # 40-300 s at 3 samples a second


def test_train_nominal_accepts_a_fault_after_the_training_window(nominal):
    """F1a's fault starts at 840 s, the end of the nominal region (training='same-run')."""
    rec = simulate([LoopConfig(), experiment_config("F1a")], [20051, 20051])
    pooled = train_nominal(rec)
    np.testing.assert_array_equal(pooled.samples[:2400], nominal.samples)
    np.testing.assert_array_equal(pooled.samples[2400:], nominal.samples)  # same seed, same noise
    with pytest.raises(ValueError, match=r"^record: run 1 has a fault from 840 s"):
        train_nominal(rec, DiagnosisConfig(training_window=(40.0, 840.5)))


def test_train_nominal_refuses_a_config_that_is_not_one():
    rec = simulate(LoopConfig(duration=100.0), [1])
    with pytest.raises(ValueError, match=r"^cfg must be a DiagnosisConfig, got dict"):
        train_nominal(rec, {"window": 15})


# ------------------------------------------------------------------ diagnose: the record
@pytest.fixture(scope="module")
def imx():
    return InfluenceMatrix(np.arange(10.0).reshape(5, 2) + 1.0, ("R", "Kp"))


def test_diagnose_refuses_a_record_at_another_sampling_period(nominal, imx):
    rec = simulate(LoopConfig(Ts=0.1, duration=100.0), [1])
    with pytest.raises(
        ValueError, match=r"^record is sampled at Ts = 0\.1 s but the nominal model was trained at "
    ):
        diagnose(rec, nominal, imx)


@pytest.mark.parametrize(
    "cfg, duration, message",
    [
        (
            DiagnosisConfig(arm=1e6),
            1200.0,
            r"^arm: the detector armed at 1e\+06 s \(arm = 1e\+06 s\)",
        ),
        (DiagnosisConfig(arm=1196.0), 1200.0, r"^arm: the detector armed at 1196 s"),
        (DiagnosisConfig(), 44.0, r"^arm: .*\(the end of the start-up\)"),
        (DiagnosisConfig(window=5000), 1200.0, r"^window L = 5000 is longer than the record"),
    ],
)
def test_diagnose_refuses_a_detector_that_would_never_run(nominal, imx, cfg, duration, message):
    rec = simulate(LoopConfig(duration=duration), [1])
    with pytest.raises(ValueError, match=message):
        diagnose(rec, nominal, imx, cfg)


def test_diagnose_runs_with_the_last_possible_arm(nominal, imx):
    """``arm`` one full window before the end is the latest accepted: the boundary is exact."""
    rec = simulate(LoopConfig(duration=100.0), [1])
    K, L = rec.y.shape[1], 15
    last = (K - L) * rec.Ts
    res = diagnose(rec, nominal, imx, DiagnosisConfig(arm=last))
    assert res.cd[0, : K - 1].max() == 0.0 and res.cd[0, K - 1] > 0.0
    with pytest.raises(ValueError, match=r"^arm: "):
        diagnose(rec, nominal, imx, DiagnosisConfig(arm=last + rec.Ts))


# ------------------------------------------------------------------ setup, before any simulation
@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"loop": "x"}, r"^loop must be a LoopConfig, got str"),
        ({"diagnosis": "x"}, r"^diagnosis must be a DiagnosisConfig, got str"),
        ({"theta_nom": "x"}, r"^theta_nom must be one of \('rls-mean', 'batch-ls'\), got 'x'"),
        ({"nominal_record": "x"}, r"^nominal_record must be a SimRecord or None, got str"),
    ],
)
def test_setup_refuses_bad_arguments_first(kwargs, message, monkeypatch):
    import fdi_repro.studies.experiments as ex

    def no_work(*a, **k):
        raise AssertionError("setup simulated before checking its arguments")

    monkeypatch.setattr(ex, "influence_study", no_work)
    with pytest.raises(ValueError, match=message):
        setup(**kwargs)


def test_setup_refuses_a_training_record_at_another_period(monkeypatch):
    import fdi_repro.studies.experiments as ex

    monkeypatch.setattr(ex, "influence_study", None)  # never reached
    rec = simulate(LoopConfig(Ts=0.5, duration=100.0), [1])
    with pytest.raises(ValueError, match=r"^nominal_record is sampled at Ts = 0\.5 s, the loop at"):
        setup(nominal_record=rec)
