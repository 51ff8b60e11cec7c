"""The loop's bad input (issue 16) and its inputs beyond the paper (fdi_repro.loop.simulation,
fdi_repro.loop.discrete, fdi_repro.loop.record, fdi_repro.loop.plant): a configuration that
cannot be simulated is refused before the run, the simulated signals are checked finite, bad
arguments name themselves; the load torque, the D/A quantisation and the reference steps
ported from the research-18 branch, against oracles, and bit-identical when unused."""

from dataclasses import dataclass, replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fdi_repro._engine import loop as _loop
from fdi_repro.loop import simulation
from fdi_repro.loop.controller import PIController
from fdi_repro.loop.discrete import steady_state
from fdi_repro.loop.plant import DCMotor, motor_state_space, plant_disturbance_zoh
from fdi_repro.loop.simulation import Fault, LoopConfig, simulate

QUIET = dict(noise_var=0.0, dither_var=0.0)


# ----------------------------------------------------------------------------- issue 16
@pytest.mark.parametrize(
    "parameter, factor, part",
    [
        ("R", 1e300, "not finite from sample 90 (t = 30 s) with R x 1e+300"),
        ("J", 1e-300, "with J x 1e-300"),
        ("L", 1e-300, "with L x 1e-300"),
        ("Ti", 1e-6, "back-calculation anti-windup diverges from sample 90"),
    ],
)
def test_a_loop_that_cannot_be_discretised_is_refused_before_the_run(
    parameter, factor, part, monkeypatch
):
    def never(*args):
        raise AssertionError("the kernel ran")

    monkeypatch.setattr(_loop, "simulate_loop", never)
    cfg = LoopConfig(duration=60.0).with_fault(parameter, factor, 30.0)
    with pytest.raises(ValueError, match=r"^config: ") as err:
        simulate(cfg, [0])
    assert part in str(err.value)


def test_clamping_takes_a_tiny_integral_time():
    """The divergence check is that of back-calculation's tracking, not a ban on small Ti."""
    cfg = LoopConfig(duration=60.0, controller=PIController(antiwindup="clamping"))
    rec = simulate(cfg.with_fault("Ti", 1e-6, 30.0), [0])
    assert np.all(np.isfinite(rec.y))


@dataclass(frozen=True)
class Unstable:
    """A first-order plant with a pole at +50 1/s: no bounded input holds it."""

    a: float = 50.0

    @property
    def parameter_names(self):
        return ("a",)

    def state_space(self):
        return np.array([[self.a]]), np.array([1.0]), np.array([1.0])

    def scaled(self, name, factor):
        return replace(self, a=self.a * factor)


def test_signals_that_overflow_are_refused_naming_the_run():
    cfg = LoopConfig(motor=Unstable(), duration=60.0, initial="rest")
    with pytest.raises(ValueError, match=r"^config: the simulated signals of run 1 are not finite"):
        simulate([replace(cfg, motor=Unstable(a=-1.0)), cfg], [0, 1])


@dataclass(frozen=True)
class Integrator:
    """An integrating plant: A = 0 is singular, no operating point."""

    @property
    def parameter_names(self):
        return ("k",)

    def state_space(self):
        return np.array([[0.0]]), np.array([1.0]), np.array([1.0])

    def scaled(self, name, factor):
        return self


def test_a_plant_without_an_operating_point_is_named():
    with pytest.raises(ValueError, match=r"^motor: the state matrix A of Integrator is singular"):
        simulate(LoopConfig(motor=Integrator(), duration=30.0), [0])
    with pytest.raises(ValueError, match=r"^motor: .*singular"):
        steady_state(LoopConfig(motor=Integrator()))
    rec = simulate(LoopConfig(motor=Integrator(), duration=30.0, initial="rest"), [0])
    assert np.all(np.isfinite(rec.y))


@pytest.mark.parametrize(
    "config, seeds, part",
    [
        (LoopConfig(duration=30.0), 1.5, "^seeds must be a non-negative int"),
        (LoopConfig(duration=30.0), "7", "^seeds must be a non-negative int"),
        (LoopConfig(duration=30.0), None, "^seeds must be a non-negative int"),
        (LoopConfig(duration=30.0), [], "^seeds must not be empty"),
        (LoopConfig(duration=30.0), [0, -1], "^seeds must be non-negative ints"),
        (LoopConfig(duration=30.0), True, "^seeds must be a non-negative int"),
        (LoopConfig(duration=30.0), [True], "^seeds must be non-negative ints"),
        (None, 1, "^config must be a LoopConfig .*got NoneType"),
        ("loop", 1, "^config must be a LoopConfig .*got str"),
        ([], 1, "^config must be a LoopConfig"),
        ([LoopConfig(duration=30.0), 3], [1, 2], "^config must be a LoopConfig"),
    ],
)
def test_bad_arguments_of_simulate_name_themselves(config, seeds, part):
    with pytest.raises(ValueError, match=part):
        simulate(config, seeds)


def test_an_event_after_the_end_of_the_run_warns():
    cfg = LoopConfig(duration=60.0).with_fault("R", 1.5, 5000.0)
    with pytest.warns(UserWarning, match=r"the R fault at 5000 s of a 60 s run never acts"):
        rec = simulate(cfg, [0])
    assert not rec.fault.any()
    late = LoopConfig(duration=60.0, load_torque=((70.0, 0.01),), reference_steps=((60.0, 0.4),))
    with pytest.warns(UserWarning, match=r"reference step at 60 s, the load at 70 s"):
        simulate(late, [0])


def test_fault_and_schedule_validation():
    with pytest.raises(ValueError, match=r"^end must be after the fault time 10 s"):
        Fault("R", 1.5, 10.0, end=5.0)
    with pytest.raises(ValueError, match=r"before its first sample acts"):
        LoopConfig(faults=(Fault("R", 1.5, 10.1, end=10.2),))
    with pytest.raises(ValueError, match=r"^faults must be a sequence of Fault"):
        LoopConfig(faults=Fault("R", 1.5, 10.0))
    with pytest.raises(ValueError, match=r"^reference_steps must hold \(time, level\) pairs"):
        LoopConfig(reference_steps=((1.0,),))
    with pytest.raises(ValueError, match=r"^load_torque must be a sequence"):
        LoopConfig(load_torque="0.1@5")
    with pytest.raises(ValueError, match=r"^load_torque must be a finite number"):
        LoopConfig(load_torque=((5.0, np.nan),))
    with pytest.raises(ValueError, match=r"^reference_steps has two levels at one time"):
        LoopConfig(reference_steps=((5.0, 0.4), (5.0, 0.6)))
    for bits, part in ((0, ">= 1"), (53, "<= 52"), (True, "an integer"), (8.0, "an integer")):
        with pytest.raises(ValueError, match=f"^da_bits must be {part}"):
            LoopConfig(da_bits=bits)
    assert LoopConfig(load_torque=[(600, 0.01), (300, 0.02)]).load_torque == (
        (300.0, 0.02),
        (600.0, 0.01),
    )


def test_a_load_needs_a_plant_with_a_load_input():
    cfg = LoopConfig(motor=Unstable(a=-1.0), duration=30.0, load_torque=((10.0, 0.1),))
    with pytest.raises(ValueError, match=r"^motor: Unstable has no disturbance_input\(\)"):
        simulate(cfg, [0])


def test_records_compare_by_their_arrays():
    cfg = LoopConfig(duration=30.0)
    a, b = simulate(cfg, [0, 1]), simulate(cfg, [0, 1])
    assert a == b and a is not b and a.run(1) == b.select([1])
    assert a != simulate(cfg, [0, 2]) and a.run(0) != a.run(1)
    assert a != simulate(cfg.with_fault("R", 1.5, 20.0), [0, 1])
    assert (a == "record") is False
    with pytest.raises(TypeError):
        hash(a)


# ----------------------------------------------------------------------------- the research port
def _ivp(rec, cfg):
    """The continuous motor under the recorded voltage and the configured load torque."""
    Ts, d = cfg.Ts, cfg.delay
    u, w = rec.u[0], cfg.load_profile()
    u_ss, _ = steady_state(cfg)
    x = rec.x[0, 0].copy()
    xs = [x.copy()]
    for k in range(len(u) - 1):
        ua = cfg.actuator_gain * (u[k - d] if k - d >= 0 else u_ss)
        motor = cfg.at_step(k).motor
        A, B, _ = motor_state_space(motor)
        E = motor.disturbance_input()

        def f(t, z, A=A, B=B, E=E, ua=ua, wk=w[k]):
            return A @ z + B * ua + E * wk

        x = solve_ivp(f, (0, Ts), x, method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
        xs.append(x.copy())
    return np.array(xs)


def test_the_load_torque_enters_as_the_continuous_model_says():
    """A load step, then a J fault (the load's input vector -1/J changes with it)."""
    cfg = LoopConfig(duration=30.0, delay=2, load_torque=((5.0, 0.01), (15.0, -0.004)))
    cfg = cfg.with_fault("J", 0.6, 10.0)
    rec = simulate(cfg, [3])
    np.testing.assert_allclose(rec.x[0], _ivp(rec, cfg), atol=1e-9, rtol=0)
    assert np.max(np.abs(rec.x[0] - simulate(replace(cfg, load_torque=()), [3]).x[0])) > 1e-3
    Ed = plant_disturbance_zoh(DCMotor(), 1 / 3)
    assert Ed[1] < 0 and not Ed.flags.writeable


def test_a_load_step_moves_the_speed_by_the_models_dc_gain():
    """Open loop (a PI too weak to act: Kp = 1e-9, Ti = 1e9 s): the speed moves by
    ``load_dc_gain * T_L``; closed loop: the integrator brings it back and the controller
    output moves by ``-load_dc_gain * T_L / (dc_gain * Ka)``."""
    m, T = DCMotor(), 0.002
    weak = LoopConfig(controller=PIController(Kp=1e-9, Ti=1e9), duration=200.0, **QUIET)
    rec = simulate(replace(weak, load_torque=((20.0, T),)), [0])
    dy = rec.y[0, -1] - rec.y[0, 0]
    assert dy == pytest.approx(weak.sensor_gain * m.load_dc_gain * T, rel=1e-6)
    assert m.load_dc_gain == pytest.approx(-m.R / (m.R * m.Kf + m.Km * m.Kb))
    pi = LoopConfig(duration=600.0, load_torque=((20.0, T),), **QUIET)
    rec = simulate(pi, [0])
    u_ss = steady_state(replace(pi, load_torque=()))[0]
    assert rec.y[0, -1] == pytest.approx(pi.reference, abs=1e-9)
    du = -m.load_dc_gain * T / (m.dc_gain * pi.actuator_gain)
    assert rec.u[0, -1] - u_ss == pytest.approx(du, rel=1e-6)


def test_a_load_from_time_zero_is_part_of_the_steady_start():
    cfg = LoopConfig(duration=60.0, load_torque=((0.0, 0.002),), **QUIET)
    rec = simulate(cfg, [0])
    np.testing.assert_allclose(rec.y, cfg.reference, atol=1e-12)
    assert rec.u[0, 0] > steady_state(replace(cfg, load_torque=()))[0]


@pytest.mark.parametrize("bits", [4, 8, 12])
def test_the_quantised_u_is_on_the_da_grid(bits):
    cfg = LoopConfig(duration=120.0, da_bits=bits)
    rec = simulate(cfg, [0])
    c = cfg.controller
    q = (c.u_max - c.u_min) / (2**bits - 1)
    n = (rec.u[0] - c.u_min) / q
    np.testing.assert_allclose(n, np.round(n), atol=1e-6)
    assert len(np.unique(np.round(n))) <= 2**bits
    assert np.all((rec.u >= c.u_min) & (rec.u <= c.u_max))
    ideal = simulate(replace(cfg, da_bits=None), [0])
    assert not np.allclose(rec.u, ideal.u)
    # the loop still regulates: the output stays near the reference
    assert abs(np.mean(rec.y[0, 180:]) - cfg.reference) < 0.01


def test_runs_of_different_resolutions_share_a_batch():
    cfgs = [LoopConfig(duration=30.0), LoopConfig(duration=30.0, da_bits=6)]
    both = simulate(cfgs, [0, 1])
    assert both.run(0) == simulate(cfgs[0], [0]) and both.run(1) == simulate(cfgs[1], [1])


def test_reference_steps():
    cfg = LoopConfig(duration=300.0, reference_steps=((100.0, 0.45), (50.0, 0.55)), **QUIET)
    rec = simulate(cfg, [0])
    k50, k100 = cfg.step(50.0), cfg.step(100.0)
    assert k50 == 150 and k100 == 300
    np.testing.assert_array_equal(rec.r[0, :k50], 0.5)
    np.testing.assert_array_equal(rec.r[0, k50:k100], 0.55)
    np.testing.assert_array_equal(rec.r[0, k100:], 0.45)
    assert rec.y[0, k100 - 1] == pytest.approx(0.55, abs=1e-4)  # tracked before the next step
    assert rec.y[0, -1] == pytest.approx(0.45, abs=1e-6)
    # with dither: the same dither around the new level
    d = simulate(replace(cfg, dither_var=1e-4), [0])
    d0 = simulate(replace(cfg, dither_var=1e-4, reference_steps=()), [0])
    np.testing.assert_allclose(d.r - cfg.reference_profile(), d0.r - 0.5, atol=1e-15)


def test_the_new_inputs_are_bit_identical_when_unused():
    """A zero load, a step to the same level and no D/A change nothing, to the last bit."""
    cfg = LoopConfig(duration=120.0).with_fault("R", 1.5, 60.0)
    ref = simulate(cfg, [5, 6])
    same = replace(cfg, load_torque=((30.0, 0.0),), reference_steps=((40.0, 0.5),), da_bits=None)
    got = simulate(same, [5, 6])
    for a in ("r", "y", "u", "x", "fault"):
        np.testing.assert_array_equal(getattr(got, a), getattr(ref, a), err_msg=a)
    assert simulation.steady_state is steady_state  # still importable from its former home
