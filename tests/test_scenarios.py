"""Scenarios as data (fdi_repro.loop.scenarios, fdi_repro.loop.suites): the grammar and its
errors, the configurations a scenario yields, its truth, the simulated fault signal of an
intermittent and a joint fault, and the TOML suites (and ``fdi-repro montecarlo --suite``)."""

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from fdi_repro import cli
from fdi_repro.loop.plant import DCMotor
from fdi_repro.loop.scenarios import (
    DEFAULT_SCENARIOS,
    FAULT_TIME,
    Conditions,
    FaultProfile,
    Scenario,
    check_scenarios,
    parse_scenario,
)
from fdi_repro.loop.simulation import LoopConfig, simulate
from fdi_repro.loop.suites import load_suite, read_suite

ROOT = Path(__file__).resolve().parents[1]
KNOWN = ("R", "Kp")
SHORT = LoopConfig(duration=60.0)  # Ts = 1/3 s: 180 samples


# ----------------------------------------------------------------------------- the grammar
@pytest.mark.parametrize(
    "spec, faults, conditions",
    [
        ("nominal", (), Conditions()),
        ("R*1.5", (FaultProfile("R", 1.5),), Conditions()),
        ("R×1.5", (FaultProfile("R", 1.5),), Conditions()),
        ("R*1.5@300", (FaultProfile("R", 1.5, 300.0),), Conditions()),
        ("R*1.5@840~300", (FaultProfile("R", 1.5, 840.0, 300.0),), Conditions()),
        ("R*1.5~300", (FaultProfile("R", 1.5, None, 300.0),), Conditions()),
        ("R*1.5@840..900", (FaultProfile("R", 1.5, 840.0, end=900.0),), Conditions()),
        ("Kp*0.5@840~30..900", (FaultProfile("Kp", 0.5, 840.0, 30.0, 900.0),), Conditions()),
        (
            "R*1.25+Kp*0.75",
            (FaultProfile("R", 1.25), FaultProfile("Kp", 0.75)),
            Conditions(),
        ),
        (
            "R*1.5@600..800+Kp*0.75@900",
            (FaultProfile("R", 1.5, 600.0, end=800.0), FaultProfile("Kp", 0.75, 900.0)),
            Conditions(),
        ),
        ("nominal,noise*3", (), Conditions(noise=3.0)),
        (
            "R*1.5,reference=0.4,dither*0.5,duration=1500",
            (FaultProfile("R", 1.5),),
            Conditions(dither=0.5, reference=0.4, duration=1500.0),
        ),
        (
            "nominal,reference=0.45@600,load=0.005@300,da_bits=12",
            (),
            Conditions(reference_steps=((600.0, 0.45),), load=((300.0, 0.005),), da_bits=12),
        ),
        ("nominal,load=0.002", (), Conditions(load=((0.0, 0.002),))),
        ("R*1e300", (FaultProfile("R", 1e300),), Conditions()),
        ("R*1e+300", (FaultProfile("R", 1e300),), Conditions()),
    ],
)
def test_each_form_of_the_grammar(spec, faults, conditions):
    s = parse_scenario(spec)
    assert s.faults == faults and s.conditions == conditions
    assert parse_scenario(s.spec) == s  # the canonical spelling reads back to the scenario
    assert s.name == s.spec


@pytest.mark.parametrize(
    "spec, canonical",
    [
        (" R * 1.50 @ 840.0 ~ 300.0 ", "R*1.5@840~300"),
        ("R×1.5", "R*1.5"),
        ("Kp*0.75 + R*1.25", "Kp*0.75+R*1.25"),
        ("R*1.5,duration=1500,noise*3,reference=0.4", "R*1.5,noise*3,reference=0.4,duration=1500"),
        ("nominal,noise*1", "nominal"),
        ("R*1.2345678", "R*1.2345678"),
        ("R*0.30000000000000004", "R*0.30000000000000004"),
        ("R*2e-7", "R*2e-07"),
    ],
)
def test_names_are_the_normalised_spelling(spec, canonical):
    s = parse_scenario(spec)
    assert s.name == canonical
    assert parse_scenario(canonical) == s


def test_tuples_keep_their_factor_unrounded():
    s = parse_scenario(("R", 1.2345678))
    assert s.single == FaultProfile("R", 1.2345678) and s.name == "R*1.2345678"
    x = 0.1 + 0.2  # 0.30000000000000004: the name must not round it
    s = parse_scenario(("name-not-used", "Kp", x))
    assert s.single.factor == x and float(s.name.split("*")[1]) == x
    assert parse_scenario(("x", None, 1.0)) == parse_scenario("nominal")


def test_the_default_set_keeps_its_names():
    names = [s.name for s in DEFAULT_SCENARIOS]
    assert names[:2] == ["nominal", "R*0.5"] and names[-2:] == ["J*1.5", "sensor_gain*0.9"]
    assert all(parse_scenario(n) == s for n, s in zip(names, DEFAULT_SCENARIOS))


@pytest.mark.parametrize(
    "spec, part",
    [
        ("X*1.5", "unknown parameter 'X'"),
        ("Rr*1.5", "'Kp'"),  # the valid parameters are listed
        ("R*0", "factor of R must be > 0 and != 1, got '0'"),
        ("R*-2", "factor of R must be > 0"),
        ("R*1", "!= 1, got '1'"),
        ("R*1.0", "!= 1, got '1.0'"),
        ("R*1_5", "bad factor of R '1_5'"),
        ("R*abc", "bad factor of R 'abc'"),
        ("R*inf", "bad factor of R 'inf'"),
        ("R*nan", "bad factor of R 'nan'"),
        ("R*", "bad factor of R ''"),
        ("R*1.5@abc", "bad time of R 'abc'"),
        ("R*1.5@-5", "time of R must be >= 0"),
        ("R*1.5@1_0", "bad time of R '1_0'"),
        ("R*1.5@840~0", "ramp of R must be > 0 s, got '0'"),
        ("R*1.5@840~-3", "ramp of R must be > 0"),
        ("R*1.5@840~x", "bad ramp of R 'x'"),
        ("R*1.5@900..800", "end of R (800 s) must be after its start (900 s)"),
        ("R*1.5@900..900", "must be after its start"),
        ("R*1.5@900..x", "bad end of R 'x'"),
        ("R*1.5@2000,duration=1500", "time of R (2000 s) is outside the 1500 s run"),
        ("R*1.5@800..1600,duration=1500", "end of R (1600 s) is outside the 1500 s run"),
        ("nominal,load=1@1600,duration=1500", "the load at 1600 s is outside"),
        ("R1.5", "bad fault 'R1.5'"),
        ("R*1.5+", "bad factor of R '1.5+'"),
        ("", "empty scenario"),
        ("nominal,foo=3", "unknown condition 'foo=3'; use noise*S"),
        ("nominal,noise=3", "unknown condition 'noise=3'"),
        ("nominal,duration*2", "unknown condition 'duration*2'"),
        ("nominal,noise*x", "bad noise 'x'"),
        ("nominal,noise*-1", "noise must be finite and >= 0"),
        ("nominal,noise*3,noise*2", "condition 'noise' given twice"),
        ("nominal,reference=x", "bad reference 'x'"),
        ("nominal,reference=0.4@x", "bad time of the reference step 'x'"),
        ("nominal,load=0.1@-1", "load_torque time must be finite and >= 0"),
        ("nominal,da_bits=0", "da_bits must be >= 1"),
        ("nominal,da_bits=53", "da_bits must be <= 52"),
        ("nominal,da_bits=1.5", "bad da_bits '1.5'"),
        ("nominal,duration=0", "duration must be finite and > 0"),
    ],
)
def test_a_bad_spec_gets_one_line_naming_the_wrong_part(spec, part):
    with pytest.raises(ValueError) as err:
        parse_scenario(spec)
    msg = str(err.value)
    assert msg.startswith(f"scenarios: {spec!r}: ") and part in msg and "\n" not in msg


@pytest.mark.parametrize(
    "spec, part",
    [
        (("X", 1.5), "unknown parameter 'X'"),
        (("R", 1.0), "factor must differ from 1"),
        (("R", -1.0), "factor must be finite and > 0"),
        (("R", "1.5"), "factor must be a real number"),
    ],
)
def test_a_bad_tuple_names_its_part(spec, part):
    with pytest.raises(ValueError, match=r"^scenarios: .*" + part):
        parse_scenario(spec)


def test_other_bad_input():
    with pytest.raises(ValueError, match=r"^scenarios: cannot read scenario 3"):
        parse_scenario(3)
    with pytest.raises(ValueError, match="scenarios must be unique"):
        check_scenarios(["R*1.5", "R×1.5"])
    with pytest.raises(ValueError, match="at least one"):
        check_scenarios([])
    with pytest.raises(ValueError, match="faults must be a sequence of FaultProfile"):
        Scenario("x", FaultProfile("R", 1.5))
    with pytest.raises(ValueError, match="end must be after the start"):
        FaultProfile("R", 1.5, 900.0, end=800.0)
    with pytest.raises(ValueError, match="conditions must be Conditions"):
        Scenario("x", (), {"noise": 3})
    with pytest.raises(ValueError, match="base must be a LoopConfig"):
        parse_scenario("R*1.5").config("loop")


# ----------------------------------------------------------------------------- configurations
def test_default_scenarios_give_the_configs_they_gave_before():
    """No condition: the base loop itself; one step: exactly the former ``with_fault``."""
    base = LoopConfig()
    assert parse_scenario("nominal").config(base) == base
    assert parse_scenario("R*1.5").config(base) == base.with_fault("R", 1.5, FAULT_TIME)
    assert parse_scenario("R*1.5").config(base, 500.0).faults[0].time == 500.0
    assert parse_scenario("R*1.5@300").config(base, 500.0).faults[0].time == 300.0


def test_a_ramp_rises_linearly_to_its_factor():
    cfg = parse_scenario("R*1.5@10~3").config(SHORT)  # k0 = 30, n = 9 samples
    assert cfg.change_steps() == tuple(range(30, 39))
    assert cfg.multipliers(29) == ()
    for k in range(30, 39):
        assert cfg.multipliers(k) == (("R", pytest.approx(1 + 0.5 * (k - 29) / 9, abs=1e-15)),)
    assert cfg.multipliers(120) == (("R", 1.5),)


def test_an_intermittent_fault_returns_to_nominal_at_its_end():
    cfg = parse_scenario("R*1.5@10..20").config(SHORT)
    assert cfg.change_steps() == (30, 60)
    assert [cfg.multipliers(k) for k in (29, 30, 59, 60, 179)] == [
        (),
        (("R", 1.5),),
        (("R", 1.5),),
        (),
        (),
    ]
    assert cfg.at_step(60) == cfg.nominal() and cfg.at_step(45).motor.R == 3.0
    # a drift cut short by the end of the fault
    cut = parse_scenario("R*1.5@10~30..20").config(SHORT)
    assert cut.multipliers(59)[0][1] < 1.5 and cut.multipliers(60) == ()


def test_joint_and_successive_faults():
    joint = parse_scenario("R*1.25+Kp*0.75").config()
    k = joint.fault_step(joint.faults[0])
    assert joint.multipliers(k) == (("Kp", 0.75), ("R", 1.25))
    at = joint.at_step(k)
    assert at.motor.R == 2.5 and at.controller.Kp == pytest.approx(1.69 * 0.75)
    same = parse_scenario("R*1.2@10+R*1.25@20").config(SHORT)  # one parameter: the product
    assert same.multipliers(45) == (("R", 1.2),)
    assert same.multipliers(60)[0][1] == pytest.approx(1.5)


def test_conditions_reach_noise_dither_reference_duration_load_and_da():
    base = LoopConfig()
    cfg = parse_scenario(
        "R*1.5,noise*3,dither*0.5,reference=0.4,reference=0.45@600,load=0.005@300,"
        "da_bits=12,duration=1500"
    ).config(base)
    assert cfg.noise_var == pytest.approx(3 * base.noise_var)
    assert cfg.dither_var == pytest.approx(0.5 * base.dither_var)
    assert cfg.reference == 0.4 and cfg.reference_steps == ((600.0, 0.45),)
    assert cfg.duration == 1500.0 and cfg.n_samples == 4500
    assert cfg.load_torque == ((300.0, 0.005),) and cfg.da_bits == 12
    assert cfg.faults[0].parameter == "R"
    rec = simulate(
        parse_scenario("nominal,reference=0.4,dither*0,noise*0,duration=30").config(), [0]
    )
    np.testing.assert_allclose(rec.y, 0.4, atol=1e-12)  # the steady start of the new level


@pytest.mark.parametrize(
    "spec, part",
    [
        ("R*1.5@5000", "the R fault's start 5000 s is outside the 1200 s run"),
        ("R*1.5..800", "ends at 800 s, before its start (the default fault time) 840 s"),
        ("R*1.5@840..1300", "end 1300 s is outside the 1200 s run"),
        ("nominal,load=0.05@1300", "the load at 1300 s is outside"),
        ("nominal,reference=0.6@1200", "the reference step at 1200 s is outside"),
        ("nominal,reference=1.5", "steady start needs u = 1.54, outside the actuator range"),
        ("R*1e300", "discretised loop is not finite from sample 2520 (t = 840 s) with R x 1e+300"),
        ("J*1e-300", "not finite from sample 2520 (t = 840 s) with J x 1e-300"),
        ("Ti*1e-6", "back-calculation anti-windup diverges from sample 2520"),
    ],
)
def test_a_scenario_that_cannot_run_is_refused_by_config(spec, part):
    """Before any run: a time outside the run, a loop that cannot be discretised."""
    s = parse_scenario(spec)
    with pytest.raises(ValueError) as err:
        s.config(LoopConfig())
    msg = str(err.value)
    assert msg.startswith(f"scenarios: {s.name!r}: ") and part in msg and "\n" not in msg


def test_a_parameter_of_another_plant():
    class Other(DCMotor):
        pass

    s = Scenario("", (FaultProfile("bogus", 1.5),))
    with pytest.raises(ValueError, match=r"unknown parameter 'bogus'; choose from \('Km'"):
        s.config(LoopConfig(motor=Other()))


# ----------------------------------------------------------------------------- the truth
@pytest.mark.parametrize(
    "spec, known, truth",
    [
        ("nominal", KNOWN, "none"),
        ("nominal,noise*3", KNOWN, "none"),
        ("R*1.5", KNOWN, "R+"),
        ("R*0.5@300", KNOWN, "R-"),
        ("Kp*0.75@840~300", KNOWN, "Kp-"),
        ("J*1.5", KNOWN, "unknown"),
        ("J*1.5", ("R", "Kp", "J"), "J+"),
        ("sensor_gain*0.9", KNOWN, "unknown"),
        ("R*1.25+Kp*0.75", KNOWN, "unknown"),
        ("R*1.5@840..900", KNOWN, "none"),
        ("R*1.5@600..700+Kp*0.75@900", KNOWN, "Kp-"),
        ("R*1.5@600..1000+Kp*0.75@900", KNOWN, "Kp-"),
        ("R*1.5@600+Kp*0.75@900", KNOWN, "unknown"),
        ("R*1.2@600+R*1.25@900", KNOWN, "R+"),
        ("R*2@600+R*0.5@900", KNOWN, "none"),
        ("R*1.5@600..700+J*1.5@900", KNOWN, "unknown"),
    ],
)
def test_the_truth_of_every_class(spec, known, truth):
    assert parse_scenario(spec).truth(known) == truth


def test_the_truth_over_time():
    s = parse_scenario("R*1.5@600..1000+Kp*0.75@900")
    assert [s.truth_at(t, KNOWN) for t in (0, 599.9, 600, 899, 900, 999.9, 1000, 1199)] == [
        "none", "none", "R+", "R+", "unknown", "unknown", "Kp-", "Kp-"
    ]  # fmt: skip
    assert s.intervals(KNOWN) == (
        (0.0, 600.0, "none"),
        (600.0, 900.0, "R+"),
        (900.0, 1000.0, "unknown"),
        (1000.0, math.inf, "Kp-"),
    )
    assert s.onset() == 600.0 and s.intermittent_end() == 1000.0 and s.drift_end() is None
    i = parse_scenario("R*1.5@840..900")
    assert i.intervals(KNOWN) == (
        (0.0, 840.0, "none"),
        (840.0, 900.0, "R+"),
        (900.0, math.inf, "none"),
    )
    d = parse_scenario("Kp*0.75~300")
    assert d.onset() == FAULT_TIME and d.drift_end() == 1140.0 and d.drift_end(600.0) == 900.0
    assert d.truth_at(900.0, KNOWN) == "Kp-"  # a drift counts from its start
    n = parse_scenario("nominal")
    assert n.onset() is None and n.intervals(KNOWN) == ((0.0, math.inf, "none"),)
    base = LoopConfig()
    assert n.onset_step(base) == 3600 and d.onset_step(base) == 2520
    assert parse_scenario("R*1.5@300").onset_step(base) == 900


def test_the_attributes_consumers_use():
    s = parse_scenario("R*1.25+Kp*0.75")
    assert s.is_fault and s.single is None and s.parameters == ("R", "Kp")
    assert s.label == "unknown" and parse_scenario("J*1.5").label == "J+"
    one = parse_scenario("R*1.5@840..900")
    assert one.single == FaultProfile("R", 1.5, 840.0, end=900.0) and one.label == "none"
    assert not parse_scenario("nominal").is_fault and parse_scenario("nominal").label == "none"


# ----------------------------------------------------------------------------- the record
def test_the_fault_signal_of_an_intermittent_and_a_joint_fault():
    rec = simulate(
        [
            parse_scenario(s).config(SHORT)
            for s in (
                "R*1.5@10..20",  # 0, +1 on [30, 60), 0
                "R*1.5@10..20+Kp*0.75@30",  # ... then -1 from 90
                "R*1.25@10+Kp*0.75@10",  # joint: the first in the schedule
                "Kp*0.75@10+R*1.25@10",
                "R*1.5@10..40+Kp*0.75@20",  # overlapping: R's sign until its end
            )
        ],
        [0, 1, 2, 3, 4],
    )
    k = np.arange(180)
    want = [
        np.where((k >= 30) & (k < 60), 1, 0),
        np.where((k >= 30) & (k < 60), 1, np.where(k >= 90, -1, 0)),
        np.where(k >= 30, 1, 0),
        np.where(k >= 30, -1, 0),
        np.where((k >= 30) & (k < 120), 1, np.where(k >= 120, -1, 0)),
    ]
    np.testing.assert_array_equal(rec.fault, np.array(want, dtype=np.int8))
    assert rec.fault.dtype == np.int8
    # the intermittent fault really ends: from its end the loop runs the nominal coefficients
    cfg = rec.configs[0]
    assert cfg.at_step(60) == cfg.nominal() and len(cfg.faults) == 1 and cfg.faults[0].end == 20.0


# ----------------------------------------------------------------------------- suites
def test_the_example_suite():
    suite = read_suite(ROOT / "suites" / "example.toml")
    assert suite.name == "example" and suite.seed == 7 and suite.fault_time == 840.0
    names = [s.name for s in suite.scenarios]
    assert names[0] == "nominal" and "R*1.5@840" in names and names[-1] == "intermittent-R-then-Kp"
    assert len(set(names)) == len(names) == 11
    last = suite.scenarios[-1]
    assert last.spec == "R*1.5@600..700+Kp*0.75@900" and last.truth(KNOWN) == "Kp-"
    for s in suite.scenarios:  # every one is a loop that runs
        assert s.config(LoopConfig()).n_samples == 3600
    assert load_suite(ROOT / "suites" / "example.toml") == suite.scenarios


def _write(tmp_path, text, name="suite.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_a_suite_of_tables_and_defaults(tmp_path):
    p = _write(
        tmp_path,
        'scenarios = ["nominal", "R*1.5"]\nfault_time = 600\n'
        '[[scenario]]\nspec = "Kp*0.75~60"\nname = "drift"\n'
        '[[scenario]]\nspec = "R*0.5@300"\n',
    )
    suite = read_suite(p)
    assert [s.name for s in suite.scenarios] == ["nominal", "R*1.5@600", "drift", "R*0.5@300"]
    assert suite.scenarios[2].faults[0].time == 600.0 and suite.seed is None
    assert suite.name == "suite"  # the file's stem


@pytest.mark.parametrize(
    "text, part",
    [
        ("scenarios = [", "not valid TOML"),
        ('scenario = "x"\nbogus = 1', "unknown key 'bogus'; use name, fault_time, seed"),
        ("seed = -1\nscenarios = ['nominal']", "seed must be >= 0"),
        ("seed = 1.5\nscenarios = ['nominal']", "seed must be an integer"),
        ("fault_time = 0\nscenarios = ['nominal']", "fault_time must be finite and > 0"),
        ("scenarios = 'nominal'", "scenarios must be a list of strings"),
        ("scenarios = ['nominal', 3]", "scenarios[1]: a scenario spec must be a string"),
        ("scenarios = ['nominal', 'X*2']", "scenarios[1]: scenarios: 'X*2': unknown parameter 'X'"),
        ("scenarios = ['R*1_5']", "scenarios[0]: scenarios: 'R*1_5': bad factor of R '1_5'"),
        ("[[scenario]]\nname = 'a'", "[[scenario]] 1: no spec"),
        ("[[scenario]]\nspec = 'R*1.5'\ncolour = 'red'", "[[scenario]] 1: unknown key 'colour'"),
        ("[[scenario]]\nspec = 'R*1.5'\nname = ''", "[[scenario]] 1: name must be a non-empty"),
        (
            "scenarios = ['R*1.5']\n[[scenario]]\nspec = 'Kp*2'\nname = 'R*1.5'",
            "[[scenario]] 1: the name 'R*1.5' is also scenarios[0]",
        ),
        ("name = 'empty'", "no scenario"),
    ],
)
def test_a_bad_suite_names_the_file_the_entry_and_the_part(tmp_path, text, part):
    p = _write(tmp_path, text)
    with pytest.raises(ValueError) as err:
        read_suite(p)
    msg = str(err.value)
    assert msg.startswith(f"suite {str(p)!r}") and part in msg and "\n" not in msg


def test_a_missing_suite(tmp_path):
    with pytest.raises(ValueError, match=r"^suite: no such file .*nowhere\.toml"):
        read_suite(tmp_path / "nowhere.toml")


def test_montecarlo_runs_a_suite_from_the_command_line(tmp_path, capsys):
    p = _write(
        tmp_path,
        'seed = 11\nscenarios = ["nominal"]\n'
        '[[scenario]]\nspec = "R*1.5@840..900"\nname = "blip"\n',
    )
    out = tmp_path / "mc"
    argv = ["montecarlo", "--runs", "2", "--out", str(out), "--suite", str(p)]
    argv += ["--variants", "paper", "--no-plots", "--quiet"]
    assert cli.main(argv) == 0
    with open(out / "runs.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["scenario"] for r in rows] == ["nominal"] * 2 + ["blip"] * 2
    assert rows[2]["true_label"] == "none" and rows[2]["parameter"] == "R"
    from fdi_repro.loop.scenarios import run_seed

    assert [int(r["seed"]) for r in rows[:2]] == [run_seed(11, 0), run_seed(11, 1)]
    capsys.readouterr()
    both = ["montecarlo", "--suite", str(p), "--scenarios", "nominal", "--out", str(out)]
    with pytest.raises(SystemExit) as ex:
        cli.main(both)
    assert ex.value.code == 2 and "not allowed with argument" in capsys.readouterr().err
    assert cli.main(["montecarlo", "--suite", str(tmp_path / "none.toml"), "--out", str(out)]) == 2
    assert "suite: no such file" in capsys.readouterr().err


def test_the_help_documents_the_grammar(capsys):
    with pytest.raises(SystemExit):
        cli.main(["montecarlo", "--help"])
    text = capsys.readouterr().out
    for form in ("R*1.5@840~300", "R*1.5@840..900", "R*1.25+Kp*0.75", "nominal,noise*3", "--suite"):
        assert form in text
