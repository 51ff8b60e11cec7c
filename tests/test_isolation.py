"""Tests for fdi_repro.isolate.influence_matrix (influence-matrix fault isolation, paper II.E eq.
8-14)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _match import whole as _msg

from fdi_repro.isolate.influence_matrix import (
    InfluenceMatrix,
    IsolationResult,
    direct_angles,
    fault_magnitudes,
    indirect_angles,
    isolate_by_angle,
    isolate_by_projection,
    projections,
)

METHODS = [isolate_by_angle, isolate_by_projection]

# A 5-parameter ARX feature vector [a1 a2 a3 b0 b1] with three well separated templates
# of unequal norms (values are synthetic, only their geometry matters).
OMEGA3 = np.array(
    [
        [0.80, -0.10, 0.05],
        [-0.40, 0.60, 0.02],
        [0.10, 0.30, -0.20],
        [0.02, -0.05, 0.90],
        [0.01, 0.20, 0.40],
    ]
)
NAMES3 = ("R", "Kp", "J")
THETA_NOM = np.array([-1.9, 1.2, -0.25, 0.01, 0.02])


@pytest.fixture
def imx3() -> InfluenceMatrix:
    return InfluenceMatrix(OMEGA3, NAMES3, THETA_NOM)


# ----------------------------------------------------------------- exact recovery
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("j", [0, 1, 2])
@pytest.mark.parametrize("dgamma", [0.5, -0.5, 0.1, -0.9, 2.0, -1e-6, 1e-3])
def test_exact_recovery_linear_model(imx3, method, j, dgamma):
    dgam = np.zeros(3)
    dgam[j] = dgamma
    dtheta = OMEGA3 @ dgam  # eq. (11)
    res = method(dtheta, imx3)
    assert res.shape == ()
    assert int(res.index) == j
    assert int(res.sign) == (1 if dgamma > 0 else -1)
    assert abs(float(res.magnitude) - dgamma) <= 1e-12 * max(1.0, abs(dgamma))
    assert float(res.angle_deg) <= 1e-9
    assert int(res.fi()) == np.sign(dgamma) * (j + 1)
    assert res.label() == NAMES3[j] + ("+" if dgamma > 0 else "-")
    # the same through theta = theta_nom + Omega dgamma (eq. 8) and theta - theta_nom:
    # the subtraction costs ~1e-16 absolute, i.e. a tiny angle for tiny faults
    res2 = method(imx3.deviation(THETA_NOM + OMEGA3 @ dgam), imx3)
    assert (int(res2.index), int(res2.sign)) == (int(res.index), int(res.sign))
    assert abs(float(res2.magnitude) - dgamma) <= 1e-12 * max(1.0, abs(dgamma))
    assert float(res2.angle_deg) <= 1e-9 + 1e-13 / abs(dgamma)


@pytest.mark.parametrize("j", [0, 1, 2])
def test_fault_magnitudes_all_columns_eq12(imx3, j):
    dgam = 0.37
    dtheta = OMEGA3[:, j] * dgam
    fm = fault_magnitudes(dtheta, imx3)
    expected = OMEGA3.T @ dtheta / np.sum(OMEGA3**2, axis=0)  # eq. (12) literally
    np.testing.assert_allclose(fm, expected, rtol=1e-13, atol=1e-15)
    assert abs(fm[j] - dgam) < 1e-12


def test_paper_scenario_f1a_f1b(imx3):
    """F1a: R -> 1.5 R (fi = +1, 'R+'); F1b: R -> 0.5 R (fi = -1, direct angle to R ~ 180)."""
    for dgam, fi, lab in [(0.5, 1, "R+"), (-0.5, -1, "R-")]:
        dtheta = imx3.column("R") * dgam
        res = isolate_by_angle(dtheta, imx3)
        assert int(res.fi()) == fi and res.label() == lab
        assert float(res.magnitude) == pytest.approx(dgam, abs=1e-12)
        d = direct_angles(dtheta, imx3)
        assert d[0] == pytest.approx(0.0 if dgam > 0 else 180.0, abs=1e-9)


# ----------------------------------------------------------------- angles
def test_direct_plus_indirect_is_180(imx3):
    rng = np.random.default_rng(0)
    dtheta = rng.normal(size=(50, 5))
    d = direct_angles(dtheta, imx3)
    ind = indirect_angles(dtheta, imx3)
    np.testing.assert_allclose(d + ind, 180.0, atol=1e-12)
    assert d.shape == (50, 3)
    assert np.all((d >= 0) & (d <= 180))


def test_angles_hand_computed_2d():
    # columns: e1 (norm 1) and 2*e2 (norm 2), at 90 deg from each other
    Om = np.array([[1.0, 0.0], [0.0, 2.0]])
    c30, s30 = np.cos(np.radians(30)), np.sin(np.radians(30))
    np.testing.assert_allclose(direct_angles([c30, s30], Om), [30.0, 60.0], atol=1e-12)
    np.testing.assert_allclose(direct_angles([-1.0, 1.0], Om), [135.0, 45.0], atol=1e-12)
    np.testing.assert_allclose(direct_angles([0.0, -3.0], Om), [90.0, 180.0], atol=1e-12)
    np.testing.assert_allclose(indirect_angles([-1.0, 1.0], Om), [45.0, 135.0], atol=1e-12)
    # projections (eq. 13, signed) and magnitudes (eq. 12)
    np.testing.assert_allclose(projections([-1.0, 1.0], Om), [-1.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(fault_magnitudes([-1.0, 1.0], Om), [-1.0, 0.5], atol=1e-15)
    imx = InfluenceMatrix(Om, ("R", "Kp"))
    res = isolate_by_angle([-1.0, 1.5], imx)  # 33.69 deg to +e2, 56.31 deg to -e1
    assert res.label() == "Kp+"
    assert float(res.angle_deg) == pytest.approx(np.degrees(np.arctan2(1.0, 1.5)), abs=1e-12)
    assert float(res.magnitude) == pytest.approx(0.75, abs=1e-15)
    res = isolate_by_angle([-1.5, 1.0], imx)
    assert res.label() == "R-" and float(res.magnitude) == pytest.approx(-1.5)


def test_angle_between_templates():
    a = np.radians(60.0)
    imx = InfluenceMatrix(np.array([[1.0, 3 * np.cos(a)], [0.0, 3 * np.sin(a)]]), ("R", "Kp"))
    assert imx.angle_between("R", "Kp") == pytest.approx(60.0, abs=1e-12)
    assert imx.angle_between("Kp", "R") == pytest.approx(60.0, abs=1e-12)
    assert imx.angle_between("R", "R") == pytest.approx(0.0, abs=1e-12)
    imx2 = InfluenceMatrix(np.array([[1.0, -1.0], [0.0, 0.0]]), ("a", "b"))
    assert imx2.angle_between("a", "b") == pytest.approx(180.0, abs=1e-12)


def test_small_angles_are_accurate_and_scale_free():
    """Kahan's formula: tiny angles are not lost as with arccos(cos)."""
    Om = np.array([[1.0], [0.0]])
    eps = 1e-9  # radians
    d = direct_angles([np.cos(eps), np.sin(eps)], Om)
    assert d[0] == pytest.approx(np.degrees(eps), rel=1e-6)
    d = direct_angles([-np.cos(eps), np.sin(eps)], Om)
    assert 180.0 - d[0] == pytest.approx(np.degrees(eps), rel=1e-6)
    for scale in (1e-300, 1e-150, 1.0, 1e150, 1e300):
        np.testing.assert_allclose(
            direct_angles(scale * np.array([1.0, 1.0]), Om), [45.0], atol=1e-12
        )


def test_zero_dtheta_no_nan(imx3):
    z = np.zeros(5)
    np.testing.assert_array_equal(direct_angles(z, imx3), [90.0, 90.0, 90.0])
    np.testing.assert_array_equal(indirect_angles(z, imx3), [90.0, 90.0, 90.0])
    np.testing.assert_array_equal(projections(z, imx3), [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(fault_magnitudes(z, imx3), [0.0, 0.0, 0.0])
    for method in METHODS:
        res = method(z, imx3)
        assert (int(res.index), int(res.sign), int(res.fi())) == (-1, 0, 0)
        assert float(res.angle_deg) == 90.0 and float(res.magnitude) == 0.0
        assert res.label() == "none"
        assert not bool(res.isolated)


# ----------------------------------------------------------------- method comparison
def test_angle_and_normalized_projection_agree_on_random_data():
    """|Omega_hat^T dtheta| = ||dtheta|| |cos|: eq. (14) and the angle rule pick the same fault."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        Om = rng.normal(size=(5, 3)) * rng.uniform(0.01, 100.0, size=3)  # unequal norms
        imx = InfluenceMatrix(Om, NAMES3)
        dtheta = rng.normal(size=(200, 5))
        a = isolate_by_angle(dtheta, imx)
        p = isolate_by_projection(dtheta, imx)
        np.testing.assert_array_equal(a.index, p.index)
        np.testing.assert_array_equal(a.sign, p.sign)
        np.testing.assert_allclose(a.angle_deg, p.angle_deg, atol=1e-9)
        np.testing.assert_allclose(a.magnitude, p.magnitude, rtol=1e-12, atol=1e-15)


def test_unnormalized_projection_disagrees_with_angle_method():
    """Unequal norms: raw |Omega_j^T dtheta| favours the long template, the angle the closest."""
    a = np.radians(60.0)
    Om = np.array([[1.0, 10 * np.cos(a)], [0.0, 10 * np.sin(a)]])  # ||R|| = 1, ||Kp|| = 10
    imx = InfluenceMatrix(Om, ("R", "Kp"))
    dtheta = np.array([1.0, 0.3])  # 16.7 deg from R, 43.3 deg from Kp
    by_angle = isolate_by_angle(dtheta, imx)
    by_proj = isolate_by_projection(dtheta, imx)
    by_raw = isolate_by_projection(dtheta, imx, normalize=False)
    assert by_angle.label() == "R+" and by_proj.label() == "R+"
    assert by_raw.label() == "Kp+"
    assert by_raw.method == "projection-unnormalized"
    assert float(by_angle.angle_deg) == pytest.approx(np.degrees(np.arctan(0.3)), abs=1e-12)
    assert float(by_raw.angle_deg) == pytest.approx(60.0 - np.degrees(np.arctan(0.3)), abs=1e-12)
    assert float(by_angle.magnitude) == pytest.approx(1.0)
    assert float(by_raw.magnitude) == pytest.approx((0.5 + 0.3 * np.sin(a)) / 10.0)


def test_projection_angle_is_to_signed_template(imx3):
    dtheta = -0.4 * imx3.column("Kp") + 0.01 * imx3.column("J")
    res = isolate_by_projection(dtheta, imx3)
    assert res.label() == "Kp-"
    d = direct_angles(dtheta, imx3)[1]
    assert float(res.angle_deg) == pytest.approx(180.0 - d, abs=1e-12)
    assert float(res.angle_deg) < 5.0


# ----------------------------------------------------------------- noise robustness
@pytest.mark.parametrize("method", METHODS)
def test_small_noise_keeps_the_right_answer(imx3, method):
    rng = np.random.default_rng(2)
    n = 500
    j = rng.integers(0, 3, size=n)
    dgam = rng.choice([-0.5, 0.5], size=n) * rng.uniform(0.5, 1.5, size=n)
    dtheta = OMEGA3[:, j].T * dgam[:, None]
    dtheta = dtheta + rng.normal(scale=1e-3, size=dtheta.shape)
    res = method(dtheta, imx3)
    np.testing.assert_array_equal(res.index, j)
    np.testing.assert_array_equal(res.sign, np.sign(dgam).astype(int))
    np.testing.assert_allclose(res.magnitude, dgam, atol=1e-2)
    assert np.all(res.angle_deg < 2.0)


# ----------------------------------------------------------------- vectorisation
@pytest.mark.parametrize("method", METHODS)
def test_vectorised_shapes_equal_loop(imx3, method):
    rng = np.random.default_rng(3)
    N, K = 4, 7
    dtheta = rng.normal(size=(N, K, 5))
    dtheta[1, 2] = 0.0  # a zero deviation inside the batch
    active = rng.random((N, K)) > 0.3
    res = method(dtheta, imx3, active=active)
    assert res.shape == (N, K)
    for arr in (res.index, res.sign, res.angle_deg, res.magnitude, res.fi()):
        assert arr.shape == (N, K)
    assert res.index.dtype.kind == "i" and res.sign.dtype.kind == "i"
    assert res.fi().dtype.kind == "i"
    assert direct_angles(dtheta, imx3).shape == (N, K, 3)
    assert fault_magnitudes(dtheta, imx3).shape == (N, K, 3)
    assert projections(dtheta, imx3).shape == (N, K, 3)
    labels = res.labels()
    assert labels.shape == (N, K)
    for n in range(N):
        for k in range(K):
            one = method(dtheta[n, k], imx3, active=active[n, k])
            assert int(one.index) == res.index[n, k]
            assert int(one.sign) == res.sign[n, k]
            # floats may differ in the last bit (BLAS blocking of the batched matmul)
            assert float(one.angle_deg) == pytest.approx(res.angle_deg[n, k], rel=1e-13, abs=1e-12)
            assert float(one.magnitude) == pytest.approx(res.magnitude[n, k], rel=1e-13, abs=1e-15)
            assert one.label() == res.label((n, k)) == labels[n, k]
            np.testing.assert_allclose(
                direct_angles(dtheta[n, k], imx3),
                direct_angles(dtheta, imx3)[n, k],
                rtol=1e-13,
                atol=1e-12,
            )
    assert res.label((1, 2)) == "none"


# ----------------------------------------------------------------- active mask and fi
@pytest.mark.parametrize("method", METHODS)
def test_active_mask(imx3, method):
    K = 6
    dtheta = np.tile(imx3.column("R") * 0.5, (K, 1))
    active = np.array([0, 0, 1, 1, 0, 1], dtype=bool)
    res = method(dtheta, imx3, active=active)
    np.testing.assert_array_equal(res.index, np.where(active, 0, -1))
    np.testing.assert_array_equal(res.sign, active.astype(int))
    np.testing.assert_array_equal(res.fi(), active.astype(int))
    np.testing.assert_array_equal(res.magnitude, np.where(active, 0.5, 0.0))
    np.testing.assert_allclose(res.angle_deg, np.where(active, 0.0, 90.0), atol=1e-9)
    np.testing.assert_array_equal(res.isolated, active)
    # 0/1 integers and a broadcastable (1,)-shaped / scalar mask are accepted
    res01 = method(dtheta, imx3, active=active.astype(int))
    np.testing.assert_array_equal(res01.index, res.index)
    assert np.all(method(dtheta, imx3, active=False).index == -1)
    assert np.all(method(dtheta, imx3, active=[True]).index == 0)


def test_fi_signs_and_labels():
    imx = InfluenceMatrix(np.array([[1.0, 0.0], [0.0, 1.0], [0.2, -0.3]]), ("R", "Kp"))
    dgam = np.array([[0.5, 0.0], [-0.5, 0.0], [0.0, 0.2], [0.0, -0.2], [0.0, 0.0]])
    dtheta = dgam @ imx.Omega.T
    res = isolate_by_angle(dtheta, imx)
    np.testing.assert_array_equal(res.fi(), [1, -1, 2, -2, 0])
    assert list(res.labels()) == ["R+", "R-", "Kp+", "Kp-", "none"]
    assert [res.label(i) for i in range(5)] == ["R+", "R-", "Kp+", "Kp-", "none"]


def test_isolation_result_is_frozen_and_readonly(imx3):
    res = isolate_by_angle(np.ones((3, 5)), imx3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.index = np.zeros(3)  # type: ignore[misc]
    with pytest.raises(ValueError, match=r"^assignment destination is read-only"):
        res.magnitude[0] = 1.0
    assert isinstance(res, IsolationResult) and res.method == "angle"


# ----------------------------------------------------------------- InfluenceMatrix
def test_influence_matrix_helpers(imx3):
    assert (imx3.m, imx3.p) == (5, 3)
    assert imx3.names == NAMES3
    np.testing.assert_array_equal(imx3.column("Kp"), OMEGA3[:, 1])
    np.testing.assert_allclose(np.linalg.norm(imx3.unit, axis=0), 1.0, atol=1e-15)
    np.testing.assert_allclose(imx3.norms, np.linalg.norm(OMEGA3, axis=0), rtol=1e-15)
    np.testing.assert_allclose(imx3.unit * imx3.norms, OMEGA3, rtol=1e-15)
    sub = imx3.with_columns(["J", "R"])
    assert sub.names == ("J", "R")
    np.testing.assert_array_equal(sub.Omega, OMEGA3[:, [2, 0]])
    np.testing.assert_array_equal(sub.theta_nom, THETA_NOM)
    theta = np.stack([THETA_NOM, THETA_NOM + 1.0])
    np.testing.assert_allclose(imx3.deviation(theta), [np.zeros(5), np.ones(5)], atol=1e-15)
    built = InfluenceMatrix.from_columns({"R": OMEGA3[:, 0], "Kp": OMEGA3[:, 1]}, THETA_NOM)
    np.testing.assert_array_equal(built.Omega, OMEGA3[:, :2])
    assert built.names == ("R", "Kp")
    # list names become a tuple; the input array is copied and stored read-only
    src = OMEGA3.copy()
    imx = InfluenceMatrix(src, list(NAMES3))
    src[0, 0] = 99.0
    assert imx.names == NAMES3 and imx.Omega[0, 0] == OMEGA3[0, 0]
    with pytest.raises(ValueError, match=r"^assignment destination is read-only"):
        imx.Omega[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        imx.names = ("a", "b", "c")  # type: ignore[misc]


def test_raw_array_and_imx_give_same_angles(imx3):
    dtheta = np.random.default_rng(4).normal(size=(10, 5))
    np.testing.assert_array_equal(direct_angles(dtheta, imx3), direct_angles(dtheta, OMEGA3))
    np.testing.assert_array_equal(fault_magnitudes(dtheta, imx3), fault_magnitudes(dtheta, OMEGA3))


# ----------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kwargs, arg",
    [
        (dict(Omega=np.ones(5), names=("R",)), "Omega"),  # ndim 1
        (dict(Omega=np.ones((5, 2, 1)), names=("R", "Kp")), "Omega"),  # ndim 3
        (dict(Omega=np.ones((5, 0)), names=()), "names|Omega"),
        (dict(Omega=np.full((5, 2), np.nan), names=("R", "Kp")), "Omega"),
        (dict(Omega=np.array([[1.0, np.inf], [0.0, 1.0]]), names=("R", "Kp")), "Omega"),
        (dict(Omega=np.array([[1.0, 0.0], [0.0, 0.0]]), names=("R", "Kp")), "Omega"),  # zero col
        (dict(Omega=np.eye(2), names=("R", "R")), "names"),  # duplicate
        (dict(Omega=np.eye(2), names=("R",)), "names"),  # wrong length
        (dict(Omega=np.eye(2), names="RK"), "names"),  # a bare string
        (dict(Omega=np.eye(2), names=("R", "")), "names"),
        (dict(Omega=np.eye(2), names=("R", 3)), "names"),
        (dict(Omega=np.eye(2), names=("R", "Kp"), theta_nom=np.zeros(3)), "theta_nom"),
        (dict(Omega=np.eye(2), names=("R", "Kp"), theta_nom=np.zeros((2, 1))), "theta_nom"),
        (dict(Omega=np.eye(2), names=("R", "Kp"), theta_nom=[0.0, np.nan]), "theta_nom"),
        (dict(Omega=[["a", "b"]], names=("R", "Kp")), "Omega"),
    ],
)
def test_influence_matrix_rejects_bad_input(kwargs, arg):
    with pytest.raises(ValueError, match=rf"^({arg})\b"):
        InfluenceMatrix(**kwargs)


def test_zero_column_error_names_parameter():
    with pytest.raises(ValueError, match=r"^Omega column 1 \('Kp'\) has zero norm"):
        InfluenceMatrix(np.array([[1.0, 0.0], [2.0, 0.0]]), ("R", "Kp"))


@pytest.mark.parametrize("func", [direct_angles, indirect_angles, projections, fault_magnitudes])
def test_functions_reject_bad_input(func):
    Om = np.eye(3)[:, :2]
    with pytest.raises(ValueError, match=r"^dtheta\b"):
        func(np.ones(4), Om)  # mismatched m
    with pytest.raises(ValueError, match=r"^dtheta\b"):
        func(np.ones((2, 2)), Om)
    with pytest.raises(ValueError, match=r"^dtheta\b"):
        func(1.0, Om)  # ndim 0
    with pytest.raises(ValueError, match=r"^dtheta\b"):
        func([1.0, np.nan, 0.0], Om)
    with pytest.raises(ValueError, match=r"^Omega\b"):
        func(np.ones(3), np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]]))  # zero column
    with pytest.raises(ValueError, match=r"^Omega\b"):
        func(np.ones(3), np.ones(3))  # ndim 1
    with pytest.raises(ValueError, match=r"^Omega\b"):
        func(np.ones(3), np.full((3, 2), np.nan))


@pytest.mark.parametrize("method", METHODS)
def test_isolation_rejects_bad_input(imx3, method):
    with pytest.raises(ValueError, match=r"^imx\b"):
        method(np.ones(5), OMEGA3)
    with pytest.raises(ValueError, match=r"^dtheta\b"):
        method(np.ones(4), imx3)
    with pytest.raises(ValueError, match=r"^dtheta\b"):
        method(np.array([1.0, 2.0, np.inf, 0.0, 0.0]), imx3)
    with pytest.raises(ValueError, match=r"^dtheta\b"):
        method(np.float64(1.0), imx3)
    with pytest.raises(ValueError, match=r"^active\b"):
        method(np.ones((4, 5)), imx3, active=np.ones(3, dtype=bool))
    with pytest.raises(ValueError, match=r"^active\b"):
        method(np.ones((4, 5)), imx3, active=np.ones((2, 4), dtype=bool))  # would enlarge
    with pytest.raises(ValueError, match=r"^active\b"):
        method(np.ones((4, 5)), imx3, active=[0, 1, 2, 1])
    with pytest.raises(ValueError, match=r"^active\b"):
        method(np.ones((4, 5)), imx3, active=["yes"] * 4)


def test_other_bad_inputs(imx3):
    with pytest.raises(ValueError, match=r"^name\b"):
        imx3.column("L")
    with pytest.raises(ValueError, match=r"^name\b"):
        imx3.angle_between("R", "L")
    with pytest.raises(ValueError, match=r"^name\b"):
        imx3.with_columns(["R", "L"])
    with pytest.raises(ValueError, match=r"^names\b"):
        imx3.with_columns(["R", "R"])
    with pytest.raises(ValueError, match=r"^theta\b"):
        imx3.deviation(np.ones(4))
    with pytest.raises(ValueError, match=r"^theta_nom\b"):
        InfluenceMatrix(OMEGA3, NAMES3).deviation(np.ones(5))
    with pytest.raises(ValueError, match=r"^normalize\b"):
        isolate_by_projection(np.ones(5), imx3, normalize="yes")
    with pytest.raises(ValueError, match=r"^columns\b"):
        InfluenceMatrix.from_columns({"R": np.ones(3), "Kp": np.ones(2)})
    res = isolate_by_angle(np.ones((3, 5)), imx3)
    with pytest.raises(ValueError, match=r"^i\b"):
        res.label(7)
    with pytest.raises(ValueError, match=r"^i\b"):
        res.label()  # a whole batch, not one element


def test_overflow_is_an_error_not_inf():
    imx = InfluenceMatrix(np.array([[1e-300], [0.0]]), ("R",))
    with pytest.raises(ValueError, match=r"^fault magnitudes overflowed: dtheta is too large"):
        fault_magnitudes(np.array([1e300, 0.0]), imx)
    with pytest.raises(ValueError, match=r"^fault magnitudes overflowed: dtheta is too large"):
        isolate_by_angle(np.array([1e300, 0.0]), imx)
    # the angle itself is still well defined
    assert direct_angles(np.array([1e300, 0.0]), imx)[0] == 0.0


def test_projections_that_round_past_the_largest_double_are_an_error():
    """Finite magnitudes times the norms can still overflow: a deviation of the largest double
    along a column of norm 3 has the magnitude 6e307 but the projection rounds to inf."""
    import warnings

    big = np.finfo(float).max
    Om = np.array([[3.0], [0.0]])
    assert np.isfinite(fault_magnitudes([big, 0.0], Om)).all()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning on the way to the error
        with pytest.raises(
            ValueError,
            match=_msg(
                "projections overflowed: dtheta is too large or Omega too small for floating point"
            ),
        ):
            projections([big, 0.0], Om)
    assert projections([big / 4, 0.0], Om)[0] == pytest.approx(big / 4, rel=1e-15)  # finite


def test_complex_deviations_and_templates_are_refused(imx3):
    text = "{} must be real numeric array-like (got complex values (complex128))"
    with pytest.raises(ValueError, match=_msg(text.format("dtheta"))):
        isolate_by_angle(np.ones(5) + 1j, imx3)
    with pytest.raises(ValueError, match=_msg(text.format("Omega"))):
        InfluenceMatrix(OMEGA3 + 0j, NAMES3)
    with pytest.raises(ValueError, match=_msg(text.format("Omega"))):
        direct_angles(np.ones(5), OMEGA3 * 1j)


def test_documented_ties_and_orthogonal_deviation():
    imx = InfluenceMatrix(np.eye(3)[:, :2], ("R", "Kp"))
    for method in METHODS:
        # equal angles to +R and -Kp: lowest column wins
        assert method([1.0, -1.0, 0.0], imx).label() == "R+"
        # non-zero dtheta orthogonal to every template: still isolated (first column, +),
        # with the uninformative angle 90 and magnitude 0 -- gate with `active`
        res = method([0.0, 0.0, 1.0], imx)
        assert res.label() == "R+"
        assert float(res.angle_deg) == 90.0 and float(res.magnitude) == 0.0


def test_angle_method_against_a_brute_force_oracle():
    """The compiled isolation equals the paper's rule written out with numpy: the smallest of
    the 2p direct and indirect angles (arccos of normalised dot products) picks the column and
    the sign, the magnitude is eq. (12)."""
    from fdi_repro.isolate.influence_matrix import InfluenceMatrix, direct_angles, isolate_by_angle

    rng = np.random.default_rng(3)
    W = rng.standard_normal((5, 3))
    imx = InfluenceMatrix(W, ("R", "Kp", "J"))
    D = rng.standard_normal((4, 7, 5))
    cos = np.einsum(
        "...i,ij->...j",
        D / np.linalg.norm(D, axis=-1, keepdims=True),
        W / np.linalg.norm(W, axis=0),
    )
    direct = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    both = np.concatenate([direct, 180.0 - direct], axis=-1)  # (..., 2p)
    pick = np.argmin(both, axis=-1)
    want_index = pick % 3
    want_sign = np.where(pick < 3, 1, -1)
    want_mag = np.take_along_axis(D @ W / np.sum(W * W, axis=0), want_index[..., None], -1)[..., 0]
    res = isolate_by_angle(D, imx)
    np.testing.assert_array_equal(res.index, want_index)
    np.testing.assert_array_equal(res.sign, want_sign)
    np.testing.assert_allclose(res.angle_deg, np.min(both, axis=-1), atol=1e-9)
    np.testing.assert_allclose(res.magnitude, want_mag, rtol=1e-12)
    np.testing.assert_allclose(direct_angles(D, imx), direct, atol=1e-9)


# ----------------------------------------------------------------- found by mutation testing


def _oracle_fi(D, W, normalize=True):
    """fi by brute force with numpy: the largest (unit or raw) projection, ties to the lowest
    column, sign + for a non-negative projection, 0 for a zero deviation."""
    proj = D @ (W / np.linalg.norm(W, axis=0) if normalize else W)
    j = np.argmax(np.abs(proj), axis=-1)
    s = np.where(np.take_along_axis(proj, j[..., None], -1)[..., 0] >= 0, 1, -1)
    return np.where(np.any(D != 0, axis=-1), s * (j + 1), 0)


def test_isolation_codes_equal_the_decisions_without_the_angles():
    from fdi_repro.isolate.influence_matrix import isolation_codes

    rng = np.random.default_rng(12)
    W = rng.standard_normal((5, 3)) * [1.0, 5.0, 0.2]  # unequal norms: the rules differ
    imx = InfluenceMatrix(W, ("R", "Kp", "J"))
    D = rng.standard_normal((2100, 5))  # more than two blocks of 1024 rows
    D[7] = 0.0
    D[8] = W[:, 0]  # column 0: code +1
    for normalize in (True, False):
        fi = isolation_codes(D, imx, normalize=normalize)
        assert fi.dtype == np.int64 and fi.shape == (2100,)
        np.testing.assert_array_equal(fi, _oracle_fi(D, W, normalize))
        ref = (
            isolate_by_angle(D, imx)
            if normalize
            else isolate_by_projection(D, imx, normalize=False)
        )
        np.testing.assert_array_equal(fi, ref.fi())
    assert isolation_codes(D, imx)[8] == 1 and isolation_codes(D, imx)[7] == 0
    assert np.any(isolation_codes(D, imx) != isolation_codes(D, imx, normalize=False))
    act = np.arange(2100) % 3 != 0
    np.testing.assert_array_equal(
        isolation_codes(D, imx, active=act), np.where(act, _oracle_fi(D, W), 0)
    )
    assert isolation_codes(D.reshape(3, 700, 5), imx).shape == (3, 700)
    with pytest.raises(ValueError, match=_msg("imx must be an InfluenceMatrix, got str")):
        isolation_codes(D, "imx")
    with pytest.raises(ValueError, match=_msg("normalize must be a bool, got 1")):
        isolation_codes(D, imx, normalize=1)
    with pytest.raises(
        ValueError,
        match=_msg("dtheta must have shape (..., m) with m = 5 (rows of Omega), got shape (4,)"),
    ):
        isolation_codes(np.ones(4), imx)
    with pytest.raises(
        ValueError,
        match=_msg("active must broadcast to the batch shape (2100,) of dtheta, got shape (3,)"),
    ):
        isolation_codes(D, imx, active=np.ones(3, bool))


def test_decisions_without_the_angles_skip_only_the_angles():
    # angles=False (the path of isolation_codes) leaves the angles NaN, as the kernel documents,
    # and changes nothing else: the same decisions and magnitudes as with the angles
    from fdi_repro.isolate.influence_matrix import _isolate

    rng = np.random.default_rng(14)
    W = rng.standard_normal((4, 3))
    imx = InfluenceMatrix(W, ("a", "b", "c"))
    D = rng.standard_normal((1030, 4))  # two blocks of rows
    D[5] = 0.0
    act = np.arange(1030) % 4 != 1
    an, fm, index, sign, angle, mag = _isolate(D, imx.unit, imx.norms, act, angles=False)
    ref = _isolate(D, imx.unit, imx.norms, act, angles=True)
    assert np.all(np.isnan(an)) and np.all(np.isnan(angle[index >= 0]))
    assert not np.any(np.isnan(ref[0])) and not np.any(np.isnan(ref[4]))
    for got, want in zip((fm, index, sign, mag), ref[1:4] + ref[5:], strict=True):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(
        np.where(index >= 0, sign * (index + 1), 0), np.where(act, _oracle_fi(D, W), 0)
    )


def test_from_columns_equals_the_constructor():
    cols = {"R": [1.0, 0.0, 0.0], "Kp": [0.0, 2.0, 1.0]}
    W = np.column_stack(list(cols.values()))
    built = InfluenceMatrix.from_columns(cols)  # no nominal vector
    direct = InfluenceMatrix(W, ("R", "Kp"))
    assert built.theta_nom is None and built.names == ("R", "Kp")
    np.testing.assert_array_equal(built.Omega, W)
    np.testing.assert_array_equal(built.unit, direct.unit)
    # a bad nominal vector is refused as the constructor refuses it, with the same message
    bad_noms = ([np.nan, 0.0, 0.0], [[np.nan, 0.0, 0.0]], [[1.0, 2.0, 3.0]], [1.0, 2.0], "abc")
    for bad in bad_noms:
        with pytest.raises(ValueError) as want:
            InfluenceMatrix(W, ("R", "Kp"), bad)
        assert str(want.value).startswith("theta_nom ")
        with pytest.raises(ValueError, match=_msg(str(want.value))):
            InfluenceMatrix.from_columns(cols, bad)


def test_many_rows_equal_the_brute_force_oracle():
    # the compiled isolation runs in blocks of 1024 rows: every row of every block is computed
    rng = np.random.default_rng(13)
    W = rng.standard_normal((4, 3))
    imx = InfluenceMatrix(W, ("a", "b", "c"))
    D = rng.standard_normal((2050, 4))
    res = isolate_by_angle(D, imx)
    fi = _oracle_fi(D, W)
    np.testing.assert_array_equal(res.fi(), fi)
    cos = (D / np.linalg.norm(D, axis=1, keepdims=True)) @ (W / np.linalg.norm(W, axis=0))
    np.testing.assert_allclose(direct_angles(D, imx), np.degrees(np.arccos(cos)), atol=1e-9)
    np.testing.assert_allclose(
        fault_magnitudes(D, imx), D @ W / np.sum(W * W, axis=0), rtol=1e-12, atol=1e-15
    )


def test_tiny_and_huge_deviations_keep_their_direction_without_warnings():
    import warnings

    Om = np.eye(2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_allclose(direct_angles([1e-308, 1e-308], Om), [45.0, 45.0], atol=1e-12)
        np.testing.assert_allclose(direct_angles([1e308, -1e308], Om), [45.0, 135.0], atol=1e-12)
        assert direct_angles([-1.0, 0.0], Om)[0] == 180.0  # exactly antiparallel
    with pytest.raises(
        ValueError,
        match=_msg(
            "fault magnitudes overflowed: dtheta is too large or Omega too small for floating point"
        ),
    ):
        fault_magnitudes([1e300, 0.0], np.array([[1e-300], [0.0]]))


def test_influence_matrix_shapes_and_stored_fields():
    one = InfluenceMatrix(np.array([[3.0], [4.0]]), ("R",), [1.0, 2.0])  # p = 1
    assert one.norms.shape == (1,) and one.norms[0] == 5.0
    np.testing.assert_array_equal(one.unit, [[0.6], [0.8]])
    assert not one.theta_nom.flags.writeable and one.theta_nom.dtype == float
    row = InfluenceMatrix(np.array([[1.0, -2.0]]), ("a", "b"))  # m = 1
    assert row.angle_between("a", "b") == 180.0
    assert row.with_columns("b").names == ("b",)  # a single name
    built = InfluenceMatrix.from_columns({"R": [1.0, 0.0]}, theta_nom=[0.5, 0.5])
    np.testing.assert_array_equal(built.theta_nom, [0.5, 0.5])
    np.testing.assert_array_equal(built.deviation([1.0, 1.0]), [0.5, 0.5])
    cases = [
        (
            lambda: InfluenceMatrix(np.eye(2)[:, :1] * [[0.0]], ("R",)),
            "Omega column 0 ('R') has zero norm: an influence vector with no direction cannot be a "
            "fault template",
        ),
        (
            lambda: direct_angles([1.0, 1.0], np.array([[1.0, 0.0], [0.0, 0.0]])),
            "Omega column 1 has zero norm: an influence vector with no direction cannot be a fault "
            "template",
        ),
        (
            lambda: InfluenceMatrix(np.eye(4)[:, :4], ("a", "b", "a", "c")),
            "names must be unique, duplicated: ['a']",
        ),
        (
            lambda: InfluenceMatrix(np.eye(4), ("a", "b", "a", "b")),
            "names must be unique, duplicated: ['a', 'b']",
        ),
        (
            lambda: InfluenceMatrix(np.eye(5)[:, :3], ("a", "b", "c"), np.ones((1, 5))),
            "theta_nom must have ndim in (1,), got shape (1, 5)",
        ),
        (
            lambda: InfluenceMatrix(np.eye(5)[:, :3], ("a", "b", "c"), np.ones(4)),
            "theta_nom must have shape (m,) = (5,), got (4,)",
        ),
        (
            lambda: InfluenceMatrix.from_columns([("R", [1.0, 0.0])]),
            "columns must be a non-empty mapping name -> influence vector",
        ),
        (
            lambda: InfluenceMatrix.from_columns({}),
            "columns must be a non-empty mapping name -> influence vector",
        ),
        (
            lambda: InfluenceMatrix.from_columns({"R": [np.nan, 0.0]}),
            "columns['R'] contains NaN or inf",
        ),
        (
            lambda: InfluenceMatrix.from_columns({"R": [[1.0, 0.0]]}),
            "columns['R'] must have ndim in (1,), got shape (1, 2)",
        ),
        (lambda: one.with_columns([]), "names must select at least one column"),
        (
            lambda: row.deviation([1.0]),
            "theta_nom is None: this InfluenceMatrix has no nominal vector",
        ),
        (lambda: isolate_by_angle([1.0, 1.0], "imx"), "imx must be an InfluenceMatrix, got str"),
        (
            lambda: isolate_by_angle(
                np.ones((2, 2)), InfluenceMatrix(np.eye(2), ("a", "b")), active=np.array(["a", "b"])
            ),
            "active must be a boolean mask, got dtype <U1",
        ),
    ]
    for call, text in cases:
        with pytest.raises(ValueError, match=_msg(text)):
            call()
    # 0/1 masks of any integer or floating type are accepted
    imx = InfluenceMatrix(np.eye(2), ("a", "b"))
    for dtype in (np.float32, np.int8, np.float64):
        res = isolate_by_angle(np.ones((2, 2)), imx, active=np.array([1, 0], dtype=dtype))
        np.testing.assert_array_equal(res.fi(), [1, 0])


def test_isolation_result_fields_method_and_labels():
    res = IsolationResult(
        index=[0.0, -1.0, 1.0],
        sign=[1.0, 0.0, -1.0],
        angle_deg=[1, 90, 2],
        magnitude=[1, 0, -2],
        names=["R", "Kp"],
        method="angle",
    )
    assert res.index.dtype == np.int64 and res.sign.dtype == np.int64
    assert res.angle_deg.dtype == float and res.magnitude.dtype == float
    for name in ("index", "sign", "angle_deg", "magnitude"):
        assert not getattr(res, name).flags.writeable, name
    assert res.names == ("R", "Kp")
    np.testing.assert_array_equal(res.fi(), [1, 0, -2])
    np.testing.assert_array_equal(res.isolated, [True, False, True])  # column 0 is isolated
    assert res.shape == (3,)
    assert list(res.labels()) == ["R+", "none", "Kp-"]
    assert [res.label(i) for i in range(3)] == ["R+", "none", "Kp-"]
    # index -1 is "none" whatever the sign says
    odd = IsolationResult(
        index=[-1], sign=[1], angle_deg=[90.0], magnitude=[0.0], names=("R",), method="angle"
    )
    assert odd.label(0) == "none" and list(odd.labels()) == ["none"]
    with pytest.raises(ValueError, match=_msg("sign must have the shape (3,) of index, got (2,)")):
        IsolationResult(
            index=[0, 1, 1],
            sign=[1, 1],
            angle_deg=[0, 0, 0],
            magnitude=[0, 0, 0],
            names=("a", "b"),
            method="angle",
        )
    imx = InfluenceMatrix(np.eye(2), ("a", "b"))
    assert isolate_by_projection([1.0, 0.0], imx).method == "projection"
    assert (
        isolate_by_projection([1.0, 0.0], imx, normalize=False).method == "projection-unnormalized"
    )


def test_overflowing_projections_raise_no_warning_and_label_messages():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = direct_angles([1.5e308, 1.5e308], np.array([[1.0], [1.0]]))  # the dot product is inf
    assert a[0] == pytest.approx(0.0, abs=1e-6)
    res = isolate_by_angle(np.ones((3, 2)), InfluenceMatrix(np.eye(2), ("a", "b")))
    with pytest.raises(
        ValueError,
        match=_msg(
            "i must index one element of a result of shape (3,), got i=slice(None, 2, None) "
            "selecting shape (2,)"
        ),
    ):
        res.label(slice(2))


def _oracle_angles(v: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Direct angles [deg] between the rows of ``v`` (..., m) of order 1 and the unit columns of
    ``U``: ``atan2(|v_perp|, v . u)``, accurate at every angle (no arccos)."""
    c = v @ U
    perp = v[..., :, None] - c[..., None, :] * U  # (..., m, p)
    return np.degrees(np.arctan2(np.linalg.norm(perp, axis=-2), c))


@pytest.mark.parametrize("scale", [1e-300, 1e-145, 1e-139, 1e-3, 1.0, 1e3, 1e139, 1e145, 1e300])
def test_isolation_kernel_equals_a_numpy_oracle_at_every_magnitude(imx3, scale):
    """Angles, magnitudes and decisions of ``scale * v`` against numpy on ``v`` (|v| ~ 1): the
    kernel normalises ``d`` directly for |d|^2 in (1e-280, 1e280) (scales 1e-139 to 1e139), and
    scaled by its largest entry outside (1e-300, 1e-145, 1e145, 1e300: |d|^2 out of that range,
    or under- or overflowing), the same numbers either way; near-parallel and near-antiparallel
    deviations (|cos| > 0.999, Kahan's formula) keep their tiny angles; ``angles=False`` gives
    the same decisions and magnitudes, and NaN angles."""
    from fdi_repro.isolate.influence_matrix import _isolate, isolation_codes

    U = imx3.unit
    rng = np.random.default_rng(21)
    v = rng.standard_normal((40, 5))
    rows = [v]
    for j in range(3):  # eps rad off +-Omega_j: Kahan's branch (1e-9 .. 0.02) and arccos (0.05)
        w = rng.standard_normal(5)
        w -= (w @ U[:, j]) * U[:, j]
        w /= np.linalg.norm(w)
        for eps in (1e-9, 1e-6, 1e-3, 0.02, 0.05):
            rows += [[np.cos(eps) * U[:, j] + np.sin(eps) * w]]
            rows += [[-np.cos(eps) * U[:, j] + np.sin(eps) * w]]
    v = np.concatenate(rows)
    D = scale * v
    ang = _oracle_angles(D / scale, U)
    near = np.abs(ang - 90.0) > 87.5  # |cos| > 0.999: within 2.56 deg of +-Omega_j
    assert np.sum(near) == 24 and np.min(np.minimum(ang, 180 - ang)) < 1e-7
    an = direct_angles(D, imx3)
    np.testing.assert_allclose(an[~near], ang[~near], rtol=0, atol=1e-10)
    np.testing.assert_allclose(an[near], ang[near], rtol=1e-7, atol=1e-13)
    np.testing.assert_allclose(
        fault_magnitudes(D, imx3) / scale, (D / scale) @ U / imx3.norms, rtol=0, atol=1e-13
    )
    proj = (D / scale) @ U
    j = np.argmax(np.abs(proj), axis=-1)
    pj = proj[np.arange(len(v)), j]
    sign = np.where(pj >= 0, 1, -1)
    aj = ang[np.arange(len(v)), j]
    for res in (isolate_by_angle(D, imx3), isolate_by_projection(D, imx3)):
        np.testing.assert_array_equal(res.index, j)
        np.testing.assert_array_equal(res.sign, sign)
        np.testing.assert_allclose(res.magnitude / scale, pj / imx3.norms[j], atol=1e-13)
    np.testing.assert_allclose(
        isolate_by_angle(D, imx3).angle_deg, np.where(sign > 0, aj, 180 - aj), atol=1e-10
    )
    np.testing.assert_array_equal(isolation_codes(D, imx3), sign * (j + 1))
    an0, fm0, index0, sign0, angle0, mag0 = _isolate(
        D, U, imx3.norms, np.ones(len(v), bool), check=False, angles=False
    )
    assert np.all(np.isnan(an0)) and np.all(np.isnan(angle0))
    np.testing.assert_array_equal(index0, j)
    np.testing.assert_array_equal(sign0, sign)
    np.testing.assert_array_equal(fm0, fault_magnitudes(D, imx3))
    np.testing.assert_array_equal(mag0, isolate_by_angle(D, imx3).magnitude)
