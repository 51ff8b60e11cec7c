"""The compiled engine (fdi_repro._engine) against the numpy engine it replaced, and its
invariances: batch, threads and chunking; the step-wise objects against the whole-record
kernels; input validation before any kernel is called."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest
from _golden import REFERENCE, assert_experiments_match, assert_montecarlo_matches

from fdi_repro.detect.window import WindowDetector, alarm_sequence, centroid_statistic
from fdi_repro.ident.arx import regressor_matrix
from fdi_repro.ident.rls import ForgettingSchedule, RecursiveLeastSquares, rls
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes.paper.config import DiagnosisConfig
from fdi_repro.schemes.paper.diagnosis import diagnose
from fdi_repro.schemes.paper.online import online_arx
from fdi_repro.studies import experiments as ex

#: The reference engine isolated while the alarm was on: the default until the readings search
#: made it "latched" (fdi_repro.studies.readings).
ALARM = DiagnosisConfig(isolate="alarm")


@pytest.fixture(scope="module")
def s():
    return ex.setup(diagnosis=ALARM)


@pytest.fixture(scope="module")
def ref():
    return np.load(REFERENCE)


def test_paper_runs_equal_the_numpy_engine(s, ref):
    """F1a, F1b and nominal at the book's seeds 7, 8, 9 against the pre-kernel implementation
    (tests/data/make_reference_numpy.py, run on commit a9a3407 on another machine): continuous
    signals within the tolerances of tests/_golden.py, every decision identical."""
    names = [str(n) for n in ref["names"]]
    seeds = [int(x) for x in ref["seeds"]]
    assert_experiments_match(ex.run_experiments(names, seeds, s), ref)


def test_monte_carlo_table_equals_the_numpy_engine(ref):
    """The per-run table of every variant whose definition did not change since the numpy
    engine (t2+q and signal-pca now use limits of their own statistic, limit-window is new)."""
    assert_montecarlo_matches(ref, ex.setup(diagnosis=ALARM))


def test_batch_equals_one_at_a_time_bit_for_bit(s):
    cfgs = [ex.experiment_config(n, s.loop) for n in ("F1a", "F1b", "nominal", "Kp-")]
    seeds = [3, 4, 5, 6]
    batch = diagnose(simulate(cfgs, seeds), s.nominal, s.imx, s.diagnosis)
    for i, (c, sd) in enumerate(zip(cfgs, seeds)):
        one = diagnose(simulate(c, [sd]), s.nominal, s.imx, s.diagnosis)
        for key in ("theta", "tau", "cd", "fd", "onset", "an", "fm", "fi", "scores"):
            np.testing.assert_array_equal(getattr(one, key)[0], getattr(batch, key)[i], err_msg=key)


def test_results_do_not_depend_on_the_number_of_threads(s):
    cfgs = [ex.experiment_config(n, s.loop) for n in ("F1a", "F1b", "nominal")] * 3
    seeds = list(range(9))
    before = numba.get_num_threads()
    out = []
    try:
        for n in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(n)
            out.append(diagnose(simulate(cfgs, seeds), s.nominal, s.imx, s.diagnosis))
    finally:
        numba.set_num_threads(before)
    for key in ("theta", "cd", "fd", "onset", "an", "fi"):
        np.testing.assert_array_equal(getattr(out[0], key), getattr(out[-1], key), err_msg=key)


def test_stepwise_rls_equals_the_whole_record_kernel():
    rec = simulate(LoopConfig(duration=300.0).with_fault("R", 1.5, 150.0), [1, 2])
    Phi = regressor_matrix(rec.y, rec.r, ex.DiagnosisConfig().order)
    det = np.zeros(rec.y.shape, dtype=bool)
    det[0, 460] = det[1, 470] = det[1, 700] = True
    whole = rls(Phi, rec.y, start=7, detections=det, Ts=rec.Ts)
    est = RecursiveLeastSquares(5, 2, ForgettingSchedule(), k0=7, Ts=rec.Ts)
    for k in range(7, rec.y.shape[1]):
        if det[:, k].any():
            est.fault_detected(det[:, k])
        th = est.step(Phi[:, k], rec.y[:, k])
        np.testing.assert_array_equal(th, whole.theta[:, k])
        np.testing.assert_array_equal(est.lam, whole.lam[:, k])
        np.testing.assert_array_equal(est.tau, whole.tau[:, k])
    np.testing.assert_array_equal(est.P, whole.P)


def test_open_loop_estimates_equal_rls():
    from fdi_repro.schemes.paper.nominal import open_loop_estimates

    rec = simulate(LoopConfig(duration=200.0), [1, 2])
    cfg = DiagnosisConfig()
    Phi = regressor_matrix(rec.y, rec.r, cfg.order)
    np.testing.assert_array_equal(
        open_loop_estimates(rec, cfg, keep_from=30),
        rls(Phi, rec.y, start=cfg.order.start, Ts=rec.Ts).theta[:, 30:],
    )


def test_offline_and_stepwise_detectors_equal_the_online_loop(s):
    rec = simulate([ex.experiment_config(n, s.loop) for n in ("F1b", "nominal")], [7, 8])
    cfg = s.diagnosis
    loop = online_arx(rec, s.nominal.pca, cfg, [s.nominal.limit], feedback=[False])
    arm = cfg.arm_step(rec.Ts)
    th = loop.theta[:, arm:]
    cd_off, valid = centroid_statistic(s.nominal.pca, th, cfg.window)
    np.testing.assert_array_equal(np.where(valid, cd_off, 0.0), loop.cd[:, arm:])
    fd, onset = alarm_sequence(cd_off, s.nominal.limit, valid, cfg.rearm)
    np.testing.assert_array_equal(fd, loop.fd[:, arm:])
    np.testing.assert_array_equal(onset, loop.onset[:, arm:])
    det = WindowDetector(s.nominal.pca, s.nominal.limit, cfg.window, 2, cfg.rearm)
    for k in range(th.shape[1]):
        cd, f, o = det.step(th[:, k])
        np.testing.assert_array_equal(cd, loop.cd[:, arm + k])
        np.testing.assert_array_equal(o, loop.onset[:, arm + k])
    assert loop.onset[0].any() and not loop.onset[1, 2600:].any()


def test_stacked_rows_equal_separate_calls(s):
    rec = simulate([ex.experiment_config(n, s.loop) for n in ("F1a", "nominal")], [1, 2])
    lims = [s.nominal.limit, 10.0, np.inf]
    both = online_arx(
        rec,
        s.nominal.pca,
        s.diagnosis,
        lims,
        q_limits=[np.inf, 3.0, np.inf],
        q_groups=[False, True, True],
    )
    for g, (lim, ql, qg) in enumerate(zip(lims, [np.inf, 3.0, np.inf], [False, True, True])):
        one = online_arx(rec, s.nominal.pca, s.diagnosis, [lim], q_limits=[ql], q_groups=[qg])
        sl = slice(2 * g, 2 * g + 2)
        for key in ("theta", "cd", "q", "fd", "onset", "tau"):
            np.testing.assert_array_equal(getattr(one, key), getattr(both, key)[sl], err_msg=key)


def test_release_returns_the_estimator_to_the_nominal_law(s):
    """After an onset whose alarm clears, ``release`` brings tau back to tau_n; without it the
    post-fault law (tending to tau_s) stays for the rest of the run."""
    rec = simulate(ex.experiment_config("nominal", s.loop), [5])
    low = 5.0  # a low limit: false alarms that clear again
    hold = online_arx(rec, s.nominal.pca, s.diagnosis, [low])
    rel = online_arx(rec, s.nominal.pca, DiagnosisConfig(release=10.0), [low])
    tau_n, tau_s = 120.0 * 3, 20.0 * 3
    assert hold.onset.any()
    k0 = int(np.argmax(hold.onset[0]))
    assert np.all(hold.tau[0, k0 + 1 :] <= tau_s + 1e-9)  # never back to the nominal law
    assert hold.tau[0, k0 + 1] == pytest.approx(10.0 * 3)  # tau_f right after the onset
    # the same first onset; then the nominal law once the alarm has been off for 30 samples
    k1 = int(np.argmax(rel.onset[0]))
    assert k1 == k0
    clear = ~rel.fd[0, k1 + 1 :]
    run = np.flatnonzero(np.convolve(clear, np.ones(30), "valid") == 30)
    assert run.size
    kr = k1 + 1 + run[0] + 29  # the 30th consecutive clear sample
    assert rel.tau[0, kr] < tau_n and rel.tau[0, kr + 1] == tau_n


def test_numba_cache_dir_works_with_a_read_only_package(tmp_path):
    """Installed read-only (site-packages, Binder): with NUMBA_CACHE_DIR the kernels compile
    once into that directory and the next process loads them from there."""
    pkg = tmp_path / "site"
    shutil.copytree(
        Path(__file__).parents[1] / "fdi_repro",
        pkg / "fdi_repro",
        ignore=shutil.ignore_patterns("__pycache__"),
    )
    for p in [pkg, *pkg.rglob("*")]:
        p.chmod(0o555 if p.is_dir() else 0o444)
    cache = tmp_path / "cache"
    env = dict(os.environ, PYTHONPATH=str(pkg), NUMBA_CACHE_DIR=str(cache))
    code = (
        "from fdi_repro.loop.simulation import simulate, LoopConfig; "
        "print(simulate(LoopConfig(duration=5.0), [0]).y.shape)"
    )
    try:
        for _ in range(2):
            out = subprocess.run(
                [sys.executable, "-c", code],
                env=env,
                capture_output=True,
                text=True,
                check=True,
                cwd=tmp_path,
            )
            assert out.stdout.strip() == "(1, 15)"
        assert any(cache.rglob("*.nbi")) and any(cache.rglob("*.nbc"))
        assert not any((pkg / "fdi_repro").rglob("*.nbi"))
    finally:
        for p in [pkg, *pkg.rglob("*")]:
            p.chmod(0o755 if p.is_dir() else 0o644)


STALE_PROBE = """
import sys

import numpy as np
from fdi_repro.loop.simulation import LoopConfig, SimRecord
from fdi_repro.schemes.paper.config import DiagnosisConfig
from fdi_repro.schemes.paper.nominal import open_loop_estimates

K = 120
gen = np.random.default_rng(0)
r = 0.5 + 0.1 * gen.standard_normal((1, K))
y = np.convolve(r[0], [0.0, 0.3, 0.2], "full")[:K][None] + 0.01 * gen.standard_normal((1, K))
rec = SimRecord(
    t=np.arange(K) * 1.0, r=r, y=y, u=r.copy(), x=np.zeros((1, K, 2)),
    fault=np.zeros((1, K), np.int8), configs=(LoopConfig(),), seeds=(0,),
)
np.save(sys.argv[1], open_loop_estimates(rec, DiagnosisConfig()))
"""


@pytest.mark.parametrize("where", ["package", "NUMBA_CACHE_DIR"])
def test_an_edited_callee_recompiles_its_callers(tmp_path, where):
    """numba checks a cached kernel against its own file only: ``online_series`` (online.py)
    compiles ``_rls_update`` (rls.py) into its machine code.  After ``rls.py`` changes, a fresh
    process must run the edited update (the engine's cache guard drops the stale files)."""
    pkg = tmp_path / "site"
    shutil.copytree(
        Path(__file__).parents[1] / "fdi_repro",
        pkg / "fdi_repro",
        ignore=shutil.ignore_patterns("__pycache__"),
    )
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT")}
    env["PYTHONPATH"] = str(pkg)
    cache = tmp_path / "cache"
    if where == "NUMBA_CACHE_DIR":
        env["NUMBA_CACHE_DIR"] = str(cache)
    probe = tmp_path / "probe.py"
    probe.write_text(STALE_PROBE)

    def estimates(name, **extra):
        subprocess.run(
            [sys.executable, str(probe), str(tmp_path / name)],
            env={**env, **extra},
            check=True,
            cwd=tmp_path,
            capture_output=True,
        )
        return np.load(tmp_path / name)

    before = estimates("before.npy")
    compiled = [*(pkg / "fdi_repro").rglob("*.nbi"), *cache.rglob("*.nbi")]
    assert any(p.name.startswith("online.online_series") for p in compiled)
    callee = pkg / "fdi_repro" / "_engine" / "rls.py"
    text = callee.read_text()
    assert text.count("gain = (y - pt) * inv_den") == 1
    callee.write_text(text.replace("gain = (y - pt) * inv_den", "gain = 0.5 * (y - pt) * inv_den"))
    after = estimates("after.npy")
    python = estimates("python.npy", NUMBA_DISABLE_JIT="1")  # the edited source, interpreted
    assert not np.allclose(after, before)
    np.testing.assert_allclose(after, python, rtol=1e-9, atol=1e-12)
    if where == "NUMBA_CACHE_DIR":
        assert len(list(cache.glob("_engine_*/fdi-repro-engine.stamp"))) == 1
        assert not any((pkg / "fdi_repro").rglob("*.nbi"))
    else:
        assert (pkg / "fdi_repro" / "_engine" / "__pycache__" / "fdi-repro-engine.stamp").is_file()


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: simulate(LoopConfig(duration=5.0), ["a"]), "seeds"),
        (lambda: simulate(LoopConfig(duration=5.0), [1], law="relay"), "law"),
        (lambda: rls(np.full((20, 2), np.nan), np.zeros(20)), "Phi"),
        (lambda: rls(np.zeros((20, 2)), np.zeros(19)), "y must have shape"),
        (lambda: rls(np.zeros((20, 2)), np.zeros(20), start=2.5), "start"),
        (
            lambda: rls(np.zeros((20, 2)), np.zeros(20), detections=np.zeros(20), Ts=1 / 3),
            "detections",
        ),
        (lambda: rls(np.zeros((20, 2)), np.zeros(20), theta0=np.zeros(3), Ts=1 / 3), "theta0"),
        (
            lambda: RecursiveLeastSquares(2, Ts=1 / 3).step(np.zeros((1, 3)), np.zeros(1)),
            "phi must have shape",
        ),
        (
            lambda: RecursiveLeastSquares(2, Ts=1 / 3).step(np.zeros((1, 2)), [np.inf]),
            "y contains NaN",
        ),
        (lambda: ForgettingSchedule().tau(1.5), "k must be non-negative integers"),
        (lambda: DiagnosisConfig(release=0.0), "release"),
        (lambda: DiagnosisConfig(isolation_space="pca"), "isolation_space"),
        (lambda: DiagnosisConfig(deviation="mean"), "deviation"),
        (lambda: DiagnosisConfig(isolate="always"), "isolate"),
        (lambda: DiagnosisConfig(threshold="strict"), "threshold"),
        (lambda: DiagnosisConfig(threshold=-1.0), "threshold"),
    ],
)
def test_bad_input_is_refused_before_any_kernel(call, name):
    with pytest.raises(ValueError, match=name):
        call()


def test_online_arx_refuses_bad_arguments(s):
    rec = simulate(LoopConfig(duration=60.0), [0])
    pca = s.nominal.pca
    for kwargs, name in [
        (dict(limits=[]), "limits"),
        (dict(limits=["x"]), "limits"),
        (dict(limits=[1.0], q_limits=[1.0, 2.0]), "q_limits"),
        (dict(limits=[1.0], feedback=[1]), "feedback"),
        (dict(limits=[1.0], arm=2), "arm"),
        (dict(limits=[1.0], keep_from=180), "keep_from"),
    ]:
        with pytest.raises(ValueError, match=name):
            online_arx(rec, pca, s.diagnosis, **kwargs)
    with pytest.raises(ValueError, match="pca must be a PCAModel"):
        online_arx(rec, "pca", s.diagnosis, [1.0])
    with pytest.raises(ValueError, match="cfg must be a DiagnosisConfig"):
        diagnose(rec, s.nominal, s.imx, "cfg")


def test_the_sampling_period_is_given_once():
    """A default DiagnosisConfig takes the loop's Ts: the schedule's horizons stay in seconds."""
    loop = LoopConfig(Ts=0.25, duration=300.0)
    cfg = DiagnosisConfig()
    rec = simulate(loop, [1])
    train = ex.train_nominal(rec, DiagnosisConfig(training_window=(40.0, 300.0)))
    f = cfg.schedule_for(0.25)
    assert f.Ts == 0.25 and f.startup_steps == 160  # 40 s at 4 samples/s
    out = online_arx(rec, train.pca, cfg, [np.inf])
    assert out.tau[0, 200] == pytest.approx(120.0 / 0.25)  # tau_n = 120 s in samples
    with pytest.raises(ValueError, match=r"^forgetting.Ts = 0.5 differs from the loop's Ts"):
        DiagnosisConfig(forgetting=ForgettingSchedule(Ts=0.5)).schedule_for(0.25)


def test_threshold_as_a_number_or_a_callable(s):
    from dataclasses import replace

    from fdi_repro.schemes.paper.nominal import threshold

    a, n = s.nominal.pca.n_components, s.nominal.samples.shape[0]
    assert threshold(replace(s.diagnosis, threshold=20.0), a, n) == 20.0
    seen = []

    def rule(a_, n_, L_):
        seen.append((a_, n_, L_))
        return 3.0 * a_

    assert threshold(replace(s.diagnosis, threshold=rule), a, n) == 3.0 * a
    assert seen == [(a, n, s.diagnosis.window)]
    with pytest.raises(ValueError, match=r"^threshold \(callable's result\) must be finite"):
        threshold(replace(s.diagnosis, threshold=lambda *_: -1.0), a, n)
    with pytest.raises(ValueError, match=r"^threshold: the callable raised ZeroDivisionError"):
        threshold(replace(s.diagnosis, threshold=lambda *_: 1 / 0), a, n)
    # the number is the limit the detector uses
    rec = simulate(ex.experiment_config("nominal", s.loop), [3])
    low = ex.train_nominal(
        simulate(s.loop, [s.diagnosis.training_seed]), replace(s.diagnosis, threshold=2.0)
    )
    assert low.limit == 2.0
    assert diagnose(rec, low, s.imx, replace(s.diagnosis, threshold=2.0)).onset.any()


ONE_SIGNATURE = """
import importlib
import pkgutil

import numba
from fdi_repro import _engine
from fdi_repro.studies.experiments import run_experiments, setup
from fdi_repro.studies.results import reproduce

s = setup()
run_experiments(["F1a", "F1b"], [7, 7], s)
reproduce(7, seeds=())
for info in pkgutil.iter_modules(_engine.__path__):
    module = importlib.import_module(f"fdi_repro._engine.{info.name}")
    for name in dir(module):
        f = getattr(module, name)
        if isinstance(f, numba.core.registry.CPUDispatcher) and len(f.signatures) > 1:
            print(info.name, name, len(f.signatures))
"""


def test_the_paper_path_compiles_each_kernel_once():
    """The set-up and the paper's runs call every kernel with one type signature: a second one
    (e.g. a read-only model array where a writable one came first) compiles the kernel again,
    seconds of a cold first call."""
    out = subprocess.run(
        [sys.executable, "-c", ONE_SIGNATURE], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == ""


def test_the_named_groups_of_run_online_are_the_kernels_arguments_in_order():
    """run_online unpacks Law, Detector and Outputs positionally into online_series: their
    fields must be the kernel's parameters, in the kernel's order (a reordered field would
    pass, say, tau_n as tau_s)."""
    import inspect

    from fdi_repro._engine import online

    kernel = getattr(online.online_series, "py_func", online.online_series)
    params = list(inspect.signature(kernel).parameters)
    rename = {"loadings": "P", "window": "L"}
    groups = (
        ["y", "r", "na", "nb", "nk", "start", "arm_runs", "keep_from"]
        + list(online.Law._fields)
        + [rename.get(f, f) for f in online.Detector._fields]
        + [f + "_out" for f in online.Outputs._fields]
    )
    assert groups == params
