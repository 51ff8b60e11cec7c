"""Plant, ZOH and the hybrid closed-loop simulator against independent oracles."""

from dataclasses import dataclass
from dataclasses import fields as _fields
from dataclasses import replace as _replace

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fdi_repro.loop.controller import PIController, pi_step
from fdi_repro.loop.plant import DCMotor, motor_state_space, motor_tf, motor_zoh
from fdi_repro.loop.simulation import Fault, LoopConfig, simulate, steady_state


def test_tf_matches_eq15_coefficients():
    G = motor_tf(DCMotor())
    num, den = control.tfdata(G)
    np.testing.assert_allclose(np.ravel(num[0][0]), [0.1])
    np.testing.assert_allclose(np.ravel(den[0][0]), [0.4, 1.7, 0.41])
    A, B, C = motor_state_space(DCMotor())
    Gs = control.ss(A, B[:, None], C[None], 0)
    np.testing.assert_allclose(control.dcgain(Gs), DCMotor().dc_gain, rtol=1e-12)


@pytest.mark.parametrize("motor", [DCMotor(), DCMotor(R=3.0), DCMotor(J=0.3, Kf=0.5)])
def test_zoh_equals_python_control_c2d(motor):
    Ts = 1 / 3
    Ad, Bd = motor_zoh(motor, Ts)
    A, B, C = motor_state_space(motor)
    sysd = control.c2d(control.ss(A, B[:, None], C[None], 0), Ts, "zoh")
    np.testing.assert_allclose(Ad, sysd.A, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bd, sysd.B[:, 0], rtol=1e-12, atol=1e-14)


def _ivp_reference(rec, cfg):
    """Integrate the continuous motor under the recorded piecewise-constant voltage."""
    Ts, d = cfg.Ts, cfg.delay
    u = rec.u[0]
    K = len(u)
    u_ss, _ = steady_state(cfg)
    x = rec.x[0, 0].copy()
    xs = [x.copy()]
    for k in range(K - 1):
        ua = cfg.actuator_gain * (u[k - d] if k - d >= 0 else u_ss)
        motor = cfg.at_step(k).motor
        A, B, _ = motor_state_space(motor)

        def f(t, z, A=A, B=B, ua=ua):
            return A @ z + B * ua

        sol = solve_ivp(f, (0, Ts), x, method="DOP853", rtol=1e-12, atol=1e-14)
        x = sol.y[:, -1]
        xs.append(x.copy())
    return np.array(xs)


def test_hybrid_simulation_equals_solve_ivp_across_parameter_switch():
    cfg = LoopConfig(duration=30.0, delay=2).with_fault("R", 1.5, 12.0).with_fault("J", 0.7, 20.0)
    rec = simulate(cfg, [3])
    ref = _ivp_reference(rec, cfg)
    np.testing.assert_allclose(rec.x[0], ref, atol=1e-9, rtol=0)
    # the switch really changed the trajectory
    rec0 = simulate(cfg.nominal(), [3])
    assert np.max(np.abs(rec0.x[0, -1] - rec.x[0, -1])) > 1e-3


def test_fault_switch_sample_and_true_fault_signal():
    cfg = LoopConfig(duration=10.0).with_fault("R", 0.5, 5.0)
    rec = simulate(cfg, [0])
    k = cfg.fault_step(cfg.faults[0])
    assert k == 15
    assert np.all(rec.fault[0, :k] == 0) and np.all(rec.fault[0, k:] == -1)


def test_steady_start_is_an_equilibrium():
    cfg = LoopConfig(duration=20.0, dither_var=0.0, noise_var=0.0)
    rec = simulate(cfg, [0])
    np.testing.assert_allclose(rec.y, cfg.reference, atol=1e-12)
    u_ss, _ = steady_state(cfg)
    np.testing.assert_allclose(rec.u, u_ss, atol=1e-12)


def test_batched_equals_one_at_a_time():
    base = LoopConfig(duration=60.0)
    cfgs = [
        base,
        base.with_fault("R", 1.5, 20.0),
        base.with_fault("Kp", 0.6, 30.0),
        base.scaled("J", 1.2),
    ]
    seeds = [5, 6, 7, 8]
    batch = simulate(cfgs, seeds)
    for i, (c, s) in enumerate(zip(cfgs, seeds)):
        one = simulate(c, [s])
        np.testing.assert_array_equal(batch.y[i], one.y[0])
        np.testing.assert_array_equal(batch.u[i], one.u[0])
        np.testing.assert_array_equal(batch.x[i], one.x[0])


def test_kp_fault_changes_controller_gain_from_its_sample():
    cfg = LoopConfig(duration=20.0)
    a = simulate(cfg, [1])
    b = simulate(cfg.with_fault("Kp", 2.0, 10.0), [1])
    k = 30
    np.testing.assert_array_equal(a.u[0, :k], b.u[0, :k])
    assert not np.allclose(a.u[0, k:], b.u[0, k:])


def test_noise_levels_are_the_configured_variances():
    cfg = LoopConfig(duration=2000.0)
    rec = simulate(cfg, [0])
    assert np.var(rec.r[0]) == pytest.approx(1e-4, rel=0.05)
    cfg2 = LoopConfig(duration=2000.0, dither_var=0.0)
    rec2 = simulate(cfg2, [0])
    # with no dither the loop only filters the sensor noise: y stays near r0
    assert np.std(rec2.y[0]) < 3e-3


def _windup_run(scheme):
    ctrl = PIController(antiwindup=scheme)
    cfg = LoopConfig(controller=ctrl)
    state = np.array([0.5])
    integ = []
    for _ in range(3000):  # a large error the saturated actuator can never remove
        pi_step(
            np.array([0.8]),
            state,
            ctrl.Kp,
            ctrl.Kp * cfg.Ts / ctrl.Ti,
            cfg.Ts / ctrl.tracking_time,
            ctrl.u_min,
            ctrl.u_max,
            scheme,
        )
        integ.append(state[0])
    return np.array(integ)


def test_antiwindup_keeps_integrator_bounded_where_naive_pi_winds_up():
    bc = _windup_run("back-calculation")
    cl = _windup_run("clamping")
    naive = _windup_run("none")
    assert np.max(np.abs(bc)) < 1.0 and np.max(np.abs(cl)) < 1.0
    assert naive[-1] > 50.0


def test_pi_step_unsaturated_is_textbook_pi():
    e = np.array([0.01, -0.02])
    integ = np.array([0.5, 0.4])
    u, integ2 = pi_step(
        e, integ.copy(), np.array([2.0, 2.0]), np.array([0.1, 0.1]), 0.05, 0, 1, "back-calculation"
    )
    np.testing.assert_allclose(u, 2.0 * e + [0.5, 0.4])
    np.testing.assert_allclose(integ2, [0.5, 0.4] + 0.1 * e)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(R=0.0), "R"),
        (dict(L=-1.0), "L"),
        (dict(J=float("nan")), "J"),
        (dict(Km=float("inf")), "Km"),
    ],
)
def test_bad_motor_parameters(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} must be finite and > 0"):
        DCMotor(**kwargs)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(Ts=0.0), "Ts"),
        (dict(Ts=-1.0), "Ts"),
        (dict(delay=-1), "delay"),
        (dict(delay=1.5), "delay"),
        (dict(noise_var=-1e-7), "noise_var"),
        (dict(duration=0.1), "duration"),
        (dict(initial="x"), "initial"),
    ],
)
def test_bad_loop_config(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} must\b"):
        LoopConfig(**kwargs)


def test_bad_fault_and_seeds():
    with pytest.raises(ValueError, match=r"^faults: parameter must be one of"):
        LoopConfig().with_fault("Q", 1.5, 10.0)
    with pytest.raises(ValueError, match=r"^parameter must be a non-empty string"):
        Fault("", 1.5, 10.0)
    with pytest.raises(ValueError, match=r"^factor must be finite"):
        Fault("R", -1.0, 10.0)
    with pytest.raises(ValueError, match=r"^seeds must not be empty"):
        simulate(LoopConfig(duration=5.0), [])
    with pytest.raises(ValueError, match=r"^config and seeds have mismatched lengths"):
        simulate([LoopConfig(duration=5.0)] * 2, [1, 2, 3])
    with pytest.raises(ValueError, match=r"^seeds: give one seed per run"):
        simulate([LoopConfig(duration=5.0)] * 2, [1])
    with pytest.raises(ValueError, match=r"^config: batched runs must share Ts"):
        simulate([LoopConfig(duration=5.0), LoopConfig(duration=5.0, Ts=0.5)], [1, 2])
    with pytest.raises(ValueError, match=r"^antiwindup must be one of"):
        PIController(antiwindup="magic")


# ------------------------------------------------------------------ the linear loop r -> y
def _closed_loop_tf(cfg: LoopConfig) -> control.TransferFunction:
    """Oracle: T(z) = L / (1 + L), L = C(z) Ks Ka G_zoh(z) z^-d (unsaturated PI, python-control)."""
    Ts, c = cfg.Ts, cfg.controller
    G = control.c2d(motor_tf(cfg.motor), Ts, "zoh") * cfg.sensor_gain * cfg.actuator_gain
    ki = c.Kp * Ts / c.Ti
    C = control.tf([c.Kp, ki - c.Kp], [1, -1], Ts)  # Kp + ki / (z - 1)
    return control.feedback(C * G * control.tf([1], [1] + [0] * cfg.delay, Ts), 1)


@pytest.mark.parametrize("Ts", [1 / 3, 0.25, 0.5])
@pytest.mark.parametrize("d", [0, 2, 5])
def test_start_at_rest_is_the_closed_loop_step_response(d, Ts):
    # motor at rest and integrator empty, reference r0 from k = 0: a step of size r0; r0 = 0.25
    # keeps the actuator inside [0, 1] for every d here, so the loop is the linear T(z)
    cfg = LoopConfig(
        duration=120.0,
        initial="rest",
        dither_var=0.0,
        noise_var=0.0,
        delay=d,
        Ts=Ts,
        reference=0.25,
    )
    rec = simulate(cfg, [0])
    assert rec.u.max() < cfg.controller.u_max and rec.u.min() > cfg.controller.u_min
    np.testing.assert_array_equal(rec.x[0, 0], [0.0, 0.0])
    K = rec.y.shape[1]
    ref = control.forced_response(
        _closed_loop_tf(cfg), T=np.arange(K) * Ts, U=np.full(K, cfg.reference)
    ).outputs
    np.testing.assert_allclose(rec.y[0], ref, atol=1e-12)
    # pure delay d + 1 from r to y: the PI acts at k = 0, the motor sees it at k = d (the loop
    # delay) and the sampled speed moves one ZOH period later
    y = rec.y[0]
    assert np.all(y[: d + 1] == 0.0) and y[d + 1] > 1e-6
    assert y[-1] == pytest.approx(cfg.reference, abs=1e-4)  # integral action: unit gain


@pytest.mark.parametrize("d", [0, 5])
def test_dithered_loop_is_the_closed_loop_filter_of_the_reference(d):
    # at the operating point and without sensor noise, y - r0 = T(z) (r - r0): every sample of
    # the dither reaches y d + 1 samples later, and not before
    cfg = LoopConfig(duration=300.0, noise_var=0.0, delay=d)
    rec = simulate(cfg, [4])
    K = rec.y.shape[1]
    T = _closed_loop_tf(cfg)
    ref = control.forced_response(T, T=np.arange(K) * cfg.Ts, U=rec.r[0] - cfg.reference)
    np.testing.assert_allclose(rec.y[0] - cfg.reference, ref.outputs, atol=1e-12)
    h = control.impulse_response(T, T=np.arange(20) * cfg.Ts).outputs
    assert np.all(np.abs(h[: d + 1]) < 1e-15) and abs(h[d + 1]) > 1e-3


# ------------------------------------------------------------------ another plant, same loop


@dataclass(frozen=True)
class FlexibleShaftMotor:
    """A DC motor driving a load through a flexible shaft (4 states: i, w_motor, w_load, twist).

    A second plant that implements fdi_repro.loop.plant.Plant, as a student would write it: the
    loop measures the *load* speed.
    """

    Km: float = 0.1
    Kb: float = 0.1
    L: float = 0.5
    R: float = 2.0
    J1: float = 0.4
    J2: float = 0.4
    k: float = 2.0  # shaft stiffness [N m / rad]
    c: float = 0.05  # shaft damping [N m s / rad]
    Kf: float = 0.2

    @property
    def parameter_names(self):
        return tuple(f.name for f in _fields(self))

    def state_space(self):
        m = self
        A = np.array(
            [
                [-m.R / m.L, -m.Kb / m.L, 0.0, 0.0],
                [m.Km / m.J1, -(m.c + m.Kf) / m.J1, m.c / m.J1, -m.k / m.J1],
                [0.0, m.c / m.J2, -m.c / m.J2, m.k / m.J2],
                [0.0, 1.0, -1.0, 0.0],
            ]
        )
        return A, np.array([1.0 / m.L, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0, 0.0])

    def scaled(self, name, factor):
        return _replace(self, **{name: getattr(self, name) * factor})


def test_another_plant_runs_through_the_same_loop_and_diagnosis():
    from fdi_repro.loop.plant import Plant
    from fdi_repro.studies.experiments import run_configs, setup

    plant = FlexibleShaftMotor()
    assert isinstance(plant, Plant)
    cfg = LoopConfig(motor=plant, duration=200.0, noise_var=0.0)
    assert cfg.fault_parameters[:9] == plant.parameter_names and "Kp" in cfg.fault_parameters
    rec = simulate(cfg, [4])
    assert rec.x.shape == (1, 600, 4)
    # oracle: the linear closed loop r -> y from python-control (unsaturated PI, delay d)
    Ts, c = cfg.Ts, cfg.controller
    A, B, Cm = plant.state_space()
    G = control.c2d(control.ss(A, B[:, None], Cm[None], 0), Ts, "zoh") * cfg.sensor_gain
    Cpi = control.tf([c.Kp, c.Kp * Ts / c.Ti - c.Kp], [1, -1], Ts)
    T = control.feedback(Cpi * G * control.tf([1], [1] + [0] * cfg.delay, Ts), 1)
    ref = control.forced_response(T, T=rec.t, U=rec.r[0] - cfg.reference).outputs
    np.testing.assert_allclose(rec.y[0] - cfg.reference, ref, atol=1e-10)
    # the loop-delay study's closed-loop matrix works for any plant: its spectral radius is
    # the largest closed-loop pole modulus of python-control's loop
    from fdi_repro.loop.linear import spectral_radius

    assert spectral_radius(cfg) == pytest.approx(np.max(np.abs(control.poles(T))), rel=1e-9)
    # the whole scheme on the new plant: a fault of one of its own parameters, isolated among
    # influence vectors of its own parameters
    s = setup(LoopConfig(motor=plant), parameters=("R", "k"))
    res = run_configs([LoopConfig(motor=plant).with_fault("k", 0.5, 840.0)], [7], s)
    assert res.imx.names == ("R", "k") and res.theta.shape == (1, 3600, 5)
    with pytest.raises(ValueError, match=r"^faults: parameter must be one of"):
        LoopConfig(motor=plant).with_fault("J", 1.5, 10.0)  # the motor's J is not this plant's
    with pytest.raises(ValueError, match=r"^motor must implement the Plant interface"):
        LoopConfig(motor=object())


def test_the_exact_asymptotic_fit_works_for_another_plant():
    """asymptotic_theta (the influence readings' exact LS projection) on the 4-state plant:
    the limit of batch least squares on long records of the same loop."""
    from dataclasses import replace

    from fdi_repro.ident.arx import ARXOrder, fit_arx
    from fdi_repro.isolate.influence import asymptotic_theta

    cfg = LoopConfig(motor=FlexibleShaftMotor(), reference=0.25)
    order = ARXOrder()
    rec = simulate(replace(cfg, duration=30000.0), list(range(200, 212)))
    fits = np.array([fit_arx(rec.y[i, 300:], rec.r[i, 300:], order) for i in range(12)])
    sem = fits.std(axis=0, ddof=1) / np.sqrt(len(fits))
    got = asymptotic_theta(cfg, order)
    np.testing.assert_array_less(np.abs(fits.mean(axis=0) - got), 4 * sem)
    # and it is not the DC motor's projection
    assert (
        np.max(np.abs(got - asymptotic_theta(LoopConfig(reference=0.25), order))) > 20 * sem.max()
    )


def test_a_record_selects_its_runs():
    rec = simulate(LoopConfig(duration=30.0), [3, 4, 5])
    sub = rec.select([2, 0])
    np.testing.assert_array_equal(sub.y, rec.y[[2, 0]])
    np.testing.assert_array_equal(sub.x, rec.x[[2, 0]])
    assert sub.seeds == (rec.seeds[2], rec.seeds[0]) and sub.configs == (
        rec.configs[2],
        rec.configs[0],
    )
    np.testing.assert_array_equal(rec.run(1).u, rec.u[1:2])
    with pytest.raises(ValueError, match=r"^runs must be a sequence of run indices below 3"):
        rec.select([3])
