"""The registry of schemes (fdi_repro.schemes.registry): names, errors, every entry fitted and
run, a user's scheme added in one file and one line and run by the Monte Carlo and the CLI."""

from __future__ import annotations

import json
import sys
import textwrap

import numpy as np
import pytest

from fdi_repro import cli
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.schemes import registry
from fdi_repro.schemes.base import Family, Scheme, SchemeResult
from fdi_repro.schemes.registry import Registry
from fdi_repro.schemes.variants import DEFAULT_VARIANTS
from fdi_repro.studies import metrics as M
from fdi_repro.studies import montecarlo as mc
from fdi_repro.studies.pipeline import run_schemes

#: A user's scheme: one file, one registration line (the module docstring of the registry).
TOY = """
from dataclasses import dataclass

import numpy as np

from fdi_repro.schemes.base import SchemeResult
from fdi_repro.schemes.registry import register


@dataclass(frozen=True)
class Toy:
    name: str = "toy"
    description: str = "alarm while |r - y| exceeds 1.5 times its largest nominal value"
    factor: float = 1.5

    isolates = False

    def fit(self, training, loop):
        k0 = int(round(40.0 / training.Ts))
        return self.factor * float(np.abs(training.r - training.y)[:, k0:].max())

    def run(self, records, model):
        k0 = int(round(40.0 / records.Ts))
        fd = np.abs(records.r - records.y) > model
        fd[:, :k0] = False
        onset = fd & ~np.concatenate([np.zeros_like(fd[:, :1]), fd[:, :-1]], axis=1)
        N, K = fd.shape
        return SchemeResult(fd=fd, onset=onset, fi=np.zeros((N, K), dtype=np.int64),
                            magnitude=np.full((N, K), np.nan), names=(), Ts=records.Ts,
                            cost_s=0.0, scheme=self.name)


register(Toy)
"""


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """The toy module on the path, registered into a copy of the default registry (the
    registry and the module are restored after the test)."""
    name = f"toy_scheme_{abs(hash(tmp_path)) % 10**8}"
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(TOY))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry.SCHEMES, "_factories", dict(registry.SCHEMES._factories))
    yield name
    sys.modules.pop(name, None)


@pytest.fixture(scope="module")
def short():
    """A 600 s loop, its training run and two runs: fault-free and R x1.5 at 450 s (the
    constant-forgetting estimator, which starts from theta = 0 with a 120 s memory, needs the
    longer training)."""
    loop = LoopConfig(duration=600.0)
    train = simulate(loop, [20051])
    rec = simulate([loop, loop.with_fault("R", 1.5, 450.0)], [3, 3])
    return loop, train, rec


def test_names_and_the_default_set():
    names = registry.names()
    assert names[:12] == DEFAULT_VARIANTS
    assert {"mahalanobis", "mahalanobis-secant", "structured-no-plant"} <= set(names)
    assert len(set(names)) == len(names) == len(registry.SCHEMES)
    for n in names:
        s = registry.get(n)
        assert isinstance(s, Scheme) and s.name == n and s.description


def test_unknown_names_and_duplicates_are_refused():
    with pytest.raises(ValueError, match=r"^name: unknown scheme 'best'; choose from \('paper'"):
        registry.get("best")
    with pytest.raises(ValueError, match=r"^variants: unknown scheme 'best'; choose from"):
        registry.resolve(["paper", "best"])
    with pytest.raises(ValueError, match=r"^variants must be unique"):
        registry.resolve(["paper", "paper"])
    with pytest.raises(ValueError, match=r"^variants must name at least one"):
        registry.resolve([])
    with pytest.raises(ValueError, match=r"^variants: 3 is neither a scheme"):
        registry.resolve([3])
    reg = Registry(registry.SCHEMES._factories.items())
    with pytest.raises(ValueError, match=r"^name: a scheme 'paper' is already registered"):
        reg.register(registry.SCHEMES._factories["paper"])
    with pytest.raises(ValueError, match=r"^factory: .* built a int, not a scheme"):
        reg.register(int, "int")
    with pytest.raises(ValueError, match=r"^factory: .* must build a scheme with no arguments"):
        reg.register(lambda x: x, "needs-x")
    with pytest.raises(TypeError, match=r"^params: scheme 'paper' does not take \['bogus'\]"):
        reg.get("paper", bogus=1)
    assert "int" not in reg and "needs-x" not in reg


def test_get_configures_a_registered_variant():
    s = registry.get("paper", threshold="chi2", name="mine")
    assert (s.name, s.threshold) == ("mine", "chi2")
    assert registry.get("limit-chi2").threshold == "chi2"
    assert registry.get("limit-chi2").family == registry.get("paper").family
    assert isinstance(registry.get("paper").family, Family)


def test_every_entry_fits_and_runs_on_a_short_record(short):
    """Each registry entry (families fitted together) gives a valid result of its name; every
    scheme is in alarm after R x1.5 except the one blind to plant faults by design (the structured
    scheme without its plant residual)."""
    loop, train, rec = short
    schemes = registry.resolve(registry.names())
    models = mc.fit_models(schemes, train, loop)
    results = run_schemes(rec, schemes, models)
    kf = rec.configs[1].fault_step(rec.configs[1].faults[0])
    for s in schemes:
        r = results[s.name]
        assert isinstance(r, SchemeResult) and r.scheme == s.name and r.shape == rec.y.shape
        blind = s.name == "structured-no-plant"
        assert r.fd[1, kf:].any() != blind, s.name  # in alarm after the fault
    # a scheme's own fit and run give what its family gave
    p = registry.get("secant")
    alone = p.run(rec, p.fit(train, loop))
    np.testing.assert_array_equal(alone.fi, results["secant"].fi)
    np.testing.assert_array_equal(alone.onset, results["secant"].onset)


def test_a_users_scheme_in_one_file_runs_through_the_monte_carlo(toy, short):
    __import__(toy)
    assert "toy" in registry.names()
    plan = mc.build_plan(["nominal", "R*1.5"], ["paper", "toy"], roc=False)
    r = mc.run_montecarlo(3, plan=plan, seed=5)
    assert list(dict.fromkeys(r.table["variant"])) == ["paper", "toy"]
    # its rows are its own run on the same records
    toy_scheme = plan.variants[1]
    rec = simulate(
        [sc.config(plan.loop) for sc in plan.scenarios for _ in range(3)],
        [mc.run_seed(5, i) for i in range(3)] * 2,
    )
    res = toy_scheme.run(rec, plan.models["toy"])
    kf = np.array([plan.K] * 3 + [plan.fault_step] * 3)
    np.testing.assert_array_equal(
        r.column("false_alarms", "toy"), M.false_alarm_counts(res.onset, plan.arm, kf)
    )
    det = M.first_onset_after(res.onset, kf)
    np.testing.assert_array_equal(
        r.column("detection_delay_s", "toy"), np.where(det >= 0, (det - kf) * plan.Ts, np.nan)
    )
    assert np.isnan(r.column("magnitude_R", "toy")).all()


def test_a_users_scheme_through_the_cli_plugin(toy, tmp_path, capsys):
    out = tmp_path / "mc"
    argv = [
        "montecarlo",
        "--runs",
        "2",
        "--scenarios",
        "nominal",
        "R*1.5",
        "--variants",
        "paper",
        "toy",
        "--plugin",
        toy,
        "--out",
        str(out),
        "--no-plots",
        "--quiet",
    ]
    assert cli.main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["variants"]) == ["paper", "toy"]
    d = summary["variants"]["toy"]["scenarios"]["R*1.5"]
    assert d["truth"] == "R+" and "detected_120s" in d and "correct_120s" not in d
    # a module that cannot be imported: one line naming --plugin
    assert cli.main(argv[:-4] + ["--plugin", "no_such_module_xyz", "--out", str(out)]) == 2
    assert "--plugin: cannot import 'no_such_module_xyz'" in capsys.readouterr().err


def test_cli_montecarlo_writes_the_new_summary_keys(tmp_path):
    """`fdi-repro montecarlo --runs 20 --scenarios nominal 'R*1.5' --variants paper structured`."""
    out = tmp_path / "mc20"
    argv = [
        "montecarlo",
        "--runs",
        "20",
        "--scenarios",
        "nominal",
        "R*1.5",
        "--variants",
        "paper",
        "structured",
        "--out",
        str(out),
        "--quiet",
    ]
    assert cli.main(argv) == 0
    s = json.loads((out / "summary.json").read_text())
    for v in ("paper", "structured"):
        for nm in ("nominal", "R*1.5"):
            d = s["variants"][v]["scenarios"][nm]
            assert {"truth", "labels", "censored", "time_in_alarm", "alarm_off_at_end"} <= set(d)
            assert sum(d["labels"].values()) == 20 and d["alarm_off_at_end_n"] == 20
        d = s["variants"][v]["scenarios"]["R*1.5"]
        assert d["truth"] == "R+" and d["detected_120s_n"] + d["censored"]["detected_120s"] == 20
        assert d["correct_120s_n"] + d["censored"]["label_120s"] == 20
        assert 0 <= d["correct_120s_ci"][0] <= d["correct_120s"] <= d["correct_120s_ci"][1]
    for png in ("roc.png", "delays.png", "confusion.png", "magnitudes.png"):
        assert (out / png).stat().st_size > 0


def test_the_default_set_names_registered_schemes():
    """The light list of defaults (for --help) names schemes the registry has, and the
    variants module exports the same tuple."""
    from fdi_repro.schemes import defaults, variants
    from fdi_repro.schemes.registry import SCHEMES

    assert variants.DEFAULT_VARIANTS == defaults.DEFAULT_VARIANTS
    missing = [n for n in defaults.DEFAULT_VARIANTS if n not in SCHEMES]
    assert not missing
