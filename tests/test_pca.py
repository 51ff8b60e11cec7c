"""Tests of fdi_repro.detect.pca and fdi_repro.detect.limits (paper eq. (3)-(7))."""

import numpy as np
import pytest
from _match import whole as _msg
from scipy import stats

from fdi_repro.detect.limits import (
    f_table_lookup,
    q_limit_jackson_mudholkar,
    q_limit_window,
    t2_factor,
    t2_limit,
    t2_limit_chi2,
    t2_limit_mean,
    t2_limit_paper,
    t2_limit_window,
    window_variance_factors,
)
from fdi_repro.detect.pca import PCAModel, fit_pca, select_n_components, spe


def _random_cov(rng, m, eigs):
    q, _ = np.linalg.qr(rng.standard_normal((m, m)))
    return q @ np.diag(eigs) @ q.T


def _corr(cov):
    d = 1.0 / np.sqrt(np.diag(cov))
    return cov * d[:, None] * d[None, :]


def _binomial_ok(k, n, p, nsig=3.0):
    return abs(k / n - p) <= nsig * np.sqrt(p * (1 - p) / n)


# ---------------------------------------------------------------------- fit
@pytest.fixture(scope="module")
def gaussian_fit():
    rng = np.random.default_rng(12345)
    m, n = 5, 20000
    cov = _random_cov(rng, m, [10.0, 4.0, 1.5, 0.5, 0.1])
    cov = cov * np.outer([1.0, 3.0, 0.2, 5.0, 0.01], [1.0, 3.0, 0.2, 5.0, 0.01])  # units
    mean = np.array([1.0, -2.0, 0.3, 10.0, 0.05])
    theta = rng.multivariate_normal(mean, cov, size=n)
    return cov, mean, theta, fit_pca(theta, n_components=2)


def test_recovers_correlation_eigenstructure(gaussian_fit):
    cov, mean, theta, model = gaussian_fit
    lam, vec = np.linalg.eigh(_corr(cov))
    lam, vec = lam[::-1], vec[:, ::-1]
    assert np.min(np.diff(-lam)) > 0.1  # well separated: test meaningful
    np.testing.assert_allclose(model.eigenvalues, lam, rtol=0.05, atol=0.01)
    dots = np.abs(np.sum(model.eigenvectors * vec, axis=0))  # |cos| between true and estimated
    assert np.all(dots > 0.98), dots
    assert np.all(np.abs(model.mean - mean) < 4 * np.sqrt(np.diag(cov) / theta.shape[0]))
    np.testing.assert_allclose(model.scale, np.sqrt(np.diag(cov)), rtol=0.03)
    assert model.eigenvalues.sum() == pytest.approx(5.0)  # trace of a correlation matrix


def test_eigenvectors_orthonormal_and_sign_convention(gaussian_fit):
    model = gaussian_fit[3]
    v = model.eigenvectors
    np.testing.assert_allclose(v.T @ v, np.eye(5), atol=1e-12)
    idx = np.argmax(np.abs(v), axis=0)
    assert np.all(v[idx, np.arange(5)] > 0)
    # deterministic signs: the same data in reversed row order gives the same model
    again = fit_pca(gaussian_fit[2][::-1], n_components=2)
    np.testing.assert_allclose(again.eigenvectors, v, atol=1e-10)


def test_scores_have_covariance_diag_lambda(gaussian_fit):
    theta, model = gaussian_fit[2], gaussian_fit[3]
    scores = model.transform(theta)
    assert scores.shape == (theta.shape[0], 2)
    np.testing.assert_allclose(scores.mean(axis=0), 0.0, atol=1e-10)
    np.testing.assert_allclose(np.cov(scores.T), np.diag(model.eigenvalues[:2]), atol=1e-10)
    # in-sample mean of T^2 over a components is exactly a (n-1)/n
    n = theta.shape[0]
    assert model.t2(theta).mean() == pytest.approx(2 * (n - 1) / n, rel=1e-10)


def test_standardize_and_batched_shapes(gaussian_fit):
    theta, model = gaussian_fit[2], gaussian_fit[3]
    x = model.standardize(theta)
    np.testing.assert_allclose(x.std(axis=0, ddof=1), 1.0, rtol=1e-12)
    batch = theta[:24].reshape(2, 3, 4, 5)
    np.testing.assert_allclose(model.transform(batch).reshape(24, 2), model.transform(theta[:24]))
    assert model.t2(batch).shape == (2, 3, 4)
    s = model.transform(theta[:7])
    lam = model.eigenvalues
    expected = s[:, 0] ** 2 / lam[0] + s[:, 1] ** 2 / lam[1]
    np.testing.assert_allclose(model.t2_from_scores(s), expected)


def test_properties(gaussian_fit):
    model = gaussian_fit[3]
    assert model.loadings.shape == (5, 2)
    np.testing.assert_array_equal(model.loadings, model.eigenvectors[:, :2])
    np.testing.assert_allclose(model.explained_variance_ratio.sum(), 1.0)
    assert model.cumulative_variance[-1] == pytest.approx(1.0)
    assert np.all(np.diff(model.eigenvalues) <= 0)
    assert model.n_samples == 20000 and model.n_components == 2
    with pytest.raises(ValueError, match=r"^assignment destination is read-only"):
        model.mean[0] = 3.0
    with pytest.raises(AttributeError):  # frozen dataclass
        model.n_components = 3


def test_select_n_components_paper_eigenvalues():
    lam = [3.36, 1.07, 4.3e-1, 1.39e-1, 4.06e-9]  # paper Sec. III.C
    assert select_n_components(lam, 0.80) == 2  # paper: a = 2, ~89 %
    assert select_n_components(lam, 0.60) == 1
    assert select_n_components(lam, 0.90) == 3
    assert select_n_components(lam, 0.99) == 4
    assert select_n_components(lam, 1.0) == 5  # 4.06e-9 still counts for 100 %
    assert select_n_components([1.0, 1.0], 1.0) == 2


def test_percent_variance_on_constructed_data():
    # two independent factors, each observed twice with 1 % noise:
    # correlation eigenvalues ~[1.99, 1.99, 0.01, 0.01]
    rng = np.random.default_rng(7)
    f = rng.standard_normal((5000, 2))
    theta = np.repeat(f, 2, axis=1) + 0.1 * rng.standard_normal((5000, 4))
    assert fit_pca(theta).n_components == 2  # default 80 %
    assert fit_pca(theta, variance=0.3).n_components == 1
    assert fit_pca(theta, variance=0.999).n_components == 4
    model = fit_pca(theta, n_components=3)
    assert model.n_components == 3


# ---------------------------------------------------------------------- thresholds
def test_t2_limit_matches_hand_formula():
    for a, n, alpha in [(2, 15, 0.001), (2, 2400, 0.05), (3, 40, 0.01), (1, 5, 0.1)]:
        hand = a * (n - 1) * (n + 1) / (n * (n - a)) * stats.f.ppf(1 - alpha, a, n - a)
        assert t2_limit(a, n, alpha) == pytest.approx(hand, rel=1e-12)
        assert t2_limit(a, n, alpha, gain=1.2) == pytest.approx(1.2 * hand, rel=1e-12)
        assert t2_limit_mean(a, n, 1, alpha) == pytest.approx(hand, rel=1e-12)  # L = 1 is eq. (7)


def test_t2_limit_large_n_and_chi2():
    assert t2_limit_chi2(2, 0.05) == pytest.approx(stats.chi2.ppf(0.95, 2))
    assert t2_limit(2, 10**7, 0.05) == pytest.approx(t2_limit_chi2(2, 0.05), rel=1e-4)
    assert t2_limit_mean(2, 10**7, 15, 0.01) == pytest.approx(t2_limit_chi2(2, 0.01) / 15, rel=1e-4)


def test_t2_limit_paper_values():
    factor = 2 * 14 * 16 / (15 * 13)
    assert t2_factor(2, 15) == pytest.approx(factor)
    assert factor == pytest.approx(2.297, abs=1e-3)
    assert t2_limit_paper() == pytest.approx(12.97 * 1.2 * factor)
    assert t2_limit_paper(apply_factor=False) == pytest.approx(12.97 * 1.2)
    assert t2_limit_paper(F=10.0, gain=1.0, a=1, n=3) == pytest.approx(10.0 * 1 * 2 * 4 / (3 * 2))


def test_f_table_lookup_finds_paper_value():
    hits = f_table_lookup()
    assert len(hits) == 1
    alpha, d1, d2, fval = hits[0]
    assert (alpha, d1, d2) == (0.001, 2, 12)
    assert fval == pytest.approx(12.974, abs=1e-3)
    # the stated n = L = 15, a = 2 (df2 = 13) does not give 12.97
    assert stats.f.ppf(0.999, 2, 13) == pytest.approx(12.31, abs=0.01)
    assert not any(h[2] == 13 for h in hits)
    everything = f_table_lookup(a=None, dfs=range(1, 101))
    assert (0.001, 2, 12) in [h[:3] for h in everything]
    assert (0.001, 1, 34) in [h[:3] for h in everything]
    assert f_table_lookup(value=12.97, tol=1e-6) == []


def test_t2_limit_mean_coverage_refitting_models():
    """Unconditional false-alarm rate of the window-mean limit (a = m: exact theory).

    Each trial: fit a model on n nominal samples, then test the centroid of L new samples.
    With small n the chi2 limit would be clearly too low; the F-based limit is exact.
    """
    rng = np.random.default_rng(2024)
    m, n, L, alpha, trials = 3, 25, 5, 0.05, 4000
    cov = _random_cov(rng, m, [3.0, 1.0, 0.3])
    chol = np.linalg.cholesky(cov)
    limit = t2_limit_mean(m, n, L, alpha)
    naive = t2_limit_chi2(m, alpha) / L
    train = rng.standard_normal((trials, n, m)) @ chol.T + 5.0
    test = rng.standard_normal((trials, L, m)) @ chol.T + 5.0
    cd = np.empty(trials)
    for i in range(trials):
        model = fit_pca(train[i], n_components=m)
        cd[i] = model.t2_from_scores(model.transform(test[i]).mean(axis=0))
    alarms = int(np.sum(cd > limit))
    assert _binomial_ok(alarms, trials, alpha), alarms / trials
    assert np.mean(cd > naive) > alpha + 4 * np.sqrt(alpha * (1 - alpha) / trials)


def test_t2_limit_mean_coverage_fixed_large_model():
    """a < m, one model from many samples, many i.i.d. windows (the detector's use case)."""
    rng = np.random.default_rng(99)
    m, n, L, alpha, windows = 5, 100000, 15, 0.01, 40000
    cov = _random_cov(rng, m, [6.0, 2.5, 1.0, 0.4, 0.1])
    chol = np.linalg.cholesky(cov)
    model = fit_pca(rng.standard_normal((n, m)) @ chol.T, n_components=2)
    limit = t2_limit_mean(2, n, L, alpha)
    data = rng.standard_normal((windows, L, m)) @ chol.T
    cd = model.t2_from_scores(model.transform(data).mean(axis=1))
    assert _binomial_ok(int(np.sum(cd > limit)), windows, alpha)


# ---------------------------------------------------------------------- bad inputs
GOOD = np.random.default_rng(0).standard_normal((30, 4))


@pytest.mark.parametrize(
    "theta, kwargs, match",
    [
        (GOOD[:2], {}, r"^theta needs at least 3 samples"),  # n < 3
        (np.zeros((10, 0)), {}, r"^theta needs at least one parameter"),  # m < 1
        (GOOD[0], {}, r"^theta must have ndim in \(2,\)"),  # 1-D
        (np.where(np.arange(4) == 2, np.nan, GOOD), {}, r"^theta contains NaN"),
        (np.where(np.arange(4) == 1, np.inf, GOOD), {}, r"^theta contains NaN or inf"),
        (
            np.column_stack([GOOD, np.full(30, 0.7)]),
            {},
            r"^theta has zero-variance \(constant\) column\(s\) \[4\]",
        ),  # constant parameter
        (
            np.column_stack([GOOD, np.zeros(30)]),
            {},
            r"^theta has zero-variance \(constant\) column\(s\) \[4\]",
        ),  # constant zero parameter
        (GOOD, {"n_components": 0}, r"^n_components must be >= 1"),  # a < 1
        (GOOD, {"n_components": 5}, r"^n_components must be <= m = 4"),  # a > m
        (GOOD[:4], {"n_components": 4}, r"^n_components must be < n = 4"),  # a >= n
        (GOOD, {"n_components": 2.0}, r"^n_components must be an integer"),  # not an int
        (GOOD, {"variance": 0.0}, r"^variance must be in \(0, 1\]"),
        (GOOD, {"variance": 1.5}, r"^variance must be in \(0, 1\]"),
        (GOOD, {"variance": np.nan}, r"^variance must be in \(0, 1\]"),
    ],
)
def test_fit_pca_bad_inputs(theta, kwargs, match):
    with pytest.raises(ValueError, match=match):
        fit_pca(theta, **kwargs)


def test_fit_pca_zero_eigenvalue_component():
    rng = np.random.default_rng(3)
    z = rng.standard_normal((50, 2))
    theta = np.column_stack([z, z[:, 0] + z[:, 1]])  # rank 2
    assert fit_pca(theta).n_components <= 2
    with pytest.raises(
        ValueError, match=r"^n_components = 3 retains a \(numerically\) zero eigenvalue"
    ):
        fit_pca(theta, n_components=3)


def test_model_methods_bad_inputs():
    model = fit_pca(GOOD, n_components=2)
    with pytest.raises(ValueError, match=r"^theta must have last dimension m = 4"):
        model.transform(GOOD[:, :3])
    with pytest.raises(ValueError, match=r"^theta contains NaN"):
        model.t2(np.full(4, np.nan))
    with pytest.raises(ValueError, match=r"^scores must have last dimension a = 2"):
        model.t2_from_scores(np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"^n_components must be <= m = 4"):
        PCAModel(
            mean=model.mean,
            scale=model.scale,
            eigenvalues=model.eigenvalues,
            eigenvectors=model.eigenvectors,
            n_components=7,
            n_samples=30,
        )
    with pytest.raises(ValueError, match=r"^scale must have shape"):
        PCAModel(
            mean=model.mean,
            scale=np.zeros(4),
            eigenvalues=model.eigenvalues,
            eigenvectors=model.eigenvectors,
            n_components=2,
            n_samples=30,
        )


@pytest.mark.parametrize(
    "func, args, match",
    [
        (t2_limit, (0, 15, 0.05), r"^a must be >= 1"),
        (t2_limit, (2, 2, 0.05), r"^n must be > a = 2"),
        (t2_limit, (2, 15, 0.0), r"^alpha must be in \(0, 1\)"),
        (t2_limit, (2, 15, 1.0), r"^alpha must be in \(0, 1\)"),
        (t2_limit, (2, 15, 0.05, 0.0), r"^gain must be finite and > 0"),
        (t2_limit, (2, 15, 0.05, -1.0), r"^gain must be finite and > 0"),
        (t2_limit_mean, (2, 15, 0, 0.05), r"^L must be >= 1"),
        (t2_limit_mean, (2, 1, 15, 0.05), r"^n must be > a = 2"),
        (t2_limit_mean, (2, 15, 15, 1.5), r"^alpha must be in \(0, 1\)"),
        (t2_limit_mean, (2, 15, 15, 0.05, np.inf), r"^gain must be finite and > 0"),
        (t2_limit_chi2, (0, 0.05), r"^a must be >= 1"),
        (t2_limit_chi2, (2, -0.1), r"^alpha must be in \(0, 1\)"),
        (t2_limit_paper, (-1.0,), r"^F must be finite and > 0"),
        (t2_limit_paper, (12.97, 0.0), r"^gain must be finite and > 0"),
        (t2_limit_paper, (12.97, 1.2, 2, 2), r"^n must be > a = 2"),
        (t2_limit_paper, (12.97, 1.2, 2, 15, "yes"), r"^apply_factor must be a bool"),
        (f_table_lookup, (0.0,), r"^value must be finite and > 0"),
        (f_table_lookup, (12.97, 0), r"^a must be >= 1"),
        (f_table_lookup, (12.97, 2, (0.0,)), r"^alphas must be in \(0, 1\)"),
        (f_table_lookup, (12.97, 2, (0.05,), [0]), r"^dfs must be >= 1"),
        (f_table_lookup, (12.97, 2, (0.05,), range(2, 5), -1.0), r"^tol must be finite and > 0"),
    ],
)
def test_threshold_bad_inputs(func, args, match):
    with pytest.raises(ValueError, match=match):
        func(*args)


# ---------------------------------------------------------------------- found by mutation testing


def _hand_model(eig=(2.0, 1.0, 0.5, 0.25), a=2, n=500):
    """Identity eigenvectors, zero mean, unit scale: scores are the first ``a`` columns of theta
    and the residual components the others, so the statistics have closed forms."""
    m = len(eig)
    return PCAModel(
        mean=np.zeros(m),
        scale=np.ones(m),
        eigenvalues=np.array(eig),
        eigenvectors=np.eye(m),
        n_components=a,
        n_samples=n,
    )


def test_model_fields_are_read_only_float_copies_of_the_input():
    mean = np.array([1.0, 2.0])
    model = PCAModel(
        mean=mean,
        scale=[1, 2],
        eigenvalues=[1.5, 0.5],
        eigenvectors=[[1, 0], [0, 1]],
        n_components=np.int64(1),
        n_samples=np.int64(3),
    )
    mean[0] = 99.0  # the caller's array stays writable ...
    assert model.mean[0] == 1.0  # ... and is not the model's
    for name in ("mean", "scale", "eigenvalues", "eigenvectors"):
        arr = getattr(model, name)
        assert arr.dtype == float and not arr.flags.writeable, name
    assert type(model.n_components) is int and type(model.n_samples) is int
    assert model.n_samples == 3  # n = a + 1 is enough
    np.testing.assert_array_equal(model.standardize([3.0, 6.0]), [2.0, 2.0])
    np.testing.assert_array_equal(model.transform([3.0, 6.0]), [2.0])  # one vector (1-D)
    one = PCAModel(
        mean=[0.0],
        scale=[1.0],
        eigenvalues=[1.0],
        eigenvectors=[[1.0]],
        n_components=1,
        n_samples=2,
    )  # m = 1
    assert one.t2([2.0]) == 4.0
    # equal eigenvalues and a trailing zero one are allowed (a = 1 does not retain it)
    PCAModel(
        mean=[0, 0],
        scale=[1, 1],
        eigenvalues=[1.0, 1.0],
        eigenvectors=np.eye(2),
        n_components=2,
        n_samples=3,
    )
    PCAModel(
        mean=[0, 0],
        scale=[1, 1],
        eigenvalues=[2.0, 0.0],
        eigenvectors=np.eye(2),
        n_components=1,
        n_samples=3,
    )


@pytest.mark.parametrize(
    "kwargs, text",
    [
        (dict(mean=[]), "mean must have at least one element"),
        (dict(mean=[[0.0, 0.0]]), "mean must have ndim in (1,), got shape (1, 2)"),
        (dict(mean=[np.nan, 0.0]), "mean contains NaN or inf"),
        (dict(scale=[[1.0, 1.0]]), "scale must have ndim in (1,), got shape (1, 2)"),
        (dict(scale=[1.0, np.inf]), "scale contains NaN or inf"),
        (dict(scale=[1.0, 0.0]), "scale must have shape (2,) and be > 0"),
        (dict(eigenvalues=[[2.0, 1.0]]), "eigenvalues must have ndim in (1,), got shape (1, 2)"),
        (dict(eigenvalues=[2.0, np.nan]), "eigenvalues contains NaN or inf"),
        (dict(eigenvalues=[2.0, -1.0]), "eigenvalues must have shape (2,), be >= 0 and descending"),
        (dict(eigenvalues=[1.0, 1.5]), "eigenvalues must have shape (2,), be >= 0 and descending"),
        (
            dict(eigenvalues=[1.0, 1.0, 0.5]),
            "eigenvalues must have shape (2,), be >= 0 and descending",
        ),
        (dict(eigenvectors=[1.0, 0.0]), "eigenvectors must have ndim in (2,), got shape (2,)"),
        (dict(eigenvectors=[[np.nan, 0.0], [0.0, 1.0]]), "eigenvectors contains NaN or inf"),
        (dict(eigenvectors=np.eye(3)), "eigenvectors must have shape (2, 2), got (3, 3)"),
        (dict(n_components=0), "n_components must be >= 1, got 0"),
        (dict(n_components=1.0), "n_components must be an integer, got 1.0"),
        (
            dict(eigenvalues=[2.0, 0.0], n_components=2),
            "n_components = 2 retains a zero eigenvalue (lambda_2 = 0.0); "
            "the T^2 statistic would divide by zero",
        ),
        (dict(n_samples=2), "n_samples must be >= 3, got 2"),
        (dict(n_samples=3.0), "n_samples must be an integer, got 3.0"),
    ],
)
def test_pca_model_refuses_by_name(kwargs, text):
    args = (
        dict(
            mean=[0.0, 0.0],
            scale=[1.0, 1.0],
            eigenvalues=[2.0, 1.0],
            eigenvectors=np.eye(2),
            n_components=2,
            n_samples=3,
        )
        | kwargs
    )
    with pytest.raises(ValueError, match=_msg(text)):
        PCAModel(**args)


def test_model_methods_messages():
    model = _hand_model()
    with pytest.raises(
        ValueError, match=_msg("theta must have last dimension m = 4, got shape ()")
    ):
        model.standardize(1.0)
    with pytest.raises(ValueError, match=_msg("scores contains NaN or inf")):
        model.t2_from_scores([np.nan, 0.0])
    assert model.t2_from_scores([2.0, 1.0]) == 3.0  # 4/2 + 1/1: a float for one vector


def test_select_n_components_edges():
    lam = [3.36, 1.07, 4.3e-1, 1.39e-1, 4.06e-9]
    assert select_n_components(lam) == 2  # the default is the paper's 80 %
    assert select_n_components([1.0, 1.0], 0.5) == 1  # exactly 50 % meets ">= 50 %"
    assert select_n_components([1.0]) == 1
    assert select_n_components([2.0, 0.0], 0.9) == 1  # a zero eigenvalue is allowed
    assert select_n_components([0.5, 0.25], 0.9) == 2  # a total below 1 is fine
    assert select_n_components([1.0, 1.0], 1.0) == 2
    bad = "eigenvalues must be >= 0, descending and not all zero"
    for eig in ([0.0, 0.0], [1.0, -0.1], [0.5, 1.0], [1.0, 2.5]):
        with pytest.raises(ValueError, match=_msg(bad)):
            select_n_components(eig)
    with pytest.raises(
        ValueError, match=_msg("eigenvalues is too short: needs at least 1 samples, got 0")
    ):
        select_n_components([])
    with pytest.raises(
        ValueError, match=_msg("eigenvalues must have ndim in (1,), got shape (1, 2)")
    ):
        select_n_components([[1.0, 0.5]])
    with pytest.raises(ValueError, match=_msg("eigenvalues contains NaN or inf")):
        select_n_components([1.0, np.nan])
    with pytest.raises(ValueError, match=_msg("variance must be in (0, 1], got 0")):
        select_n_components([1.0], 0)


def test_fit_pca_edges():
    rng = np.random.default_rng(11)
    assert fit_pca(rng.standard_normal((3, 2)), n_components=1).n_samples == 3  # n = 3
    assert fit_pca(rng.standard_normal((20, 1))).n_components == 1  # m = 1
    # fewer samples than parameters: the full V is still (m, m)
    wide = fit_pca(rng.standard_normal((4, 6)), n_components=2)
    assert wide.eigenvectors.shape == (6, 6)
    np.testing.assert_allclose(wide.eigenvectors.T @ wide.eigenvectors, np.eye(6), atol=1e-12)
    # a column whose sample standard deviation is exactly 1 is not constant
    x = np.column_stack([[-1.0, 0.0, 1.0], [0.3, -0.1, 0.5]])
    np.testing.assert_array_equal(fit_pca(x, n_components=1).scale[0], 1.0)
    # a column that varies only at round-off level relative to its mean counts as constant
    near = np.column_stack([rng.standard_normal(50), 1e6 + 1e-7 * rng.standard_normal(50)])
    with pytest.raises(
        ValueError,
        match=_msg(
            "theta has zero-variance (constant) column(s) [1]: the scaling of eq. (4) divides "
            "by the standard deviation; drop the constant parameter(s)"
        ),
    ):
        fit_pca(near)
    # lambda_3 ~ 1e-15: below m eps lambda_1 (1.3e-15), so numerically zero
    z = rng.standard_normal((1000, 2))
    th = np.column_stack([z, z[:, 0] + z[:, 1] + 6.4e-8 * rng.standard_normal(1000)])
    lam3 = fit_pca(th, n_components=2).eigenvalues[2]
    assert 7e-16 < lam3 < 1.3e-15
    with pytest.raises(
        ValueError,
        match=_msg(
            f"n_components = 3 retains a (numerically) zero eigenvalue lambda_3 = {lam3:.3g}; "
            "choose fewer components"
        ),
    ):
        fit_pca(th, n_components=3)
    with pytest.raises(ValueError, match=_msg("variance must be in (0, 1], got 0.0")):
        fit_pca(th, variance=0.0)


def test_threshold_helpers_messages():
    with pytest.raises(ValueError, match=_msg("n must be an integer, got '15'")):
        t2_factor(2, "15")
    with pytest.raises(ValueError, match=_msg("alphas must not be empty")):
        f_table_lookup(alphas=())
    with pytest.raises(ValueError, match=_msg("dfs must not be empty")):
        f_table_lookup(dfs=())


def _wilson_hilferty(k, alpha):
    """Wilson & Hilferty (1931): chi2_alpha(k) ~ k (1 - 2/(9k) + z_alpha sqrt(2/(9k)))^3."""
    z = stats.norm.ppf(1 - alpha)
    return k * (1 - 2 / (9 * k) + z * np.sqrt(2 / (9 * k))) ** 3


def test_q_limit_equal_residual_eigenvalues_is_wilson_hilferty():
    # equal residual eigenvalues lam (k of them): Q = lam chi2_k, and Jackson-Mudholkar's
    # h0 = 1/3 reduces the formula to Wilson-Hilferty's cube-root approximation of chi2_k
    for lam, k, alpha in [(2.0, 3, 0.01), (0.5, 5, 0.05), (3.0, 1, 0.001)]:
        eig = np.r_[10.0, 6.0, np.full(k, lam)]
        q = q_limit_jackson_mudholkar(eig, 2, alpha)
        assert q == pytest.approx(lam * _wilson_hilferty(k, alpha), rel=1e-12)
        # ... itself within a few % of the exact quantile (worst for one degree of freedom)
        assert q == pytest.approx(lam * stats.chi2.ppf(1 - alpha, k), rel=0.03 if k > 1 else 0.05)
        assert q_limit_jackson_mudholkar(eig, 2, alpha, gain=1.5) == pytest.approx(
            1.5 * q, rel=1e-14
        )


def test_q_limit_unequal_residual_eigenvalues_against_monte_carlo():
    rng = np.random.default_rng(5)
    res = np.array([1.0, 0.5, 0.1])
    q_mc = np.quantile((rng.standard_normal((400_000, 3)) ** 2) @ res, 0.99)
    q = q_limit_jackson_mudholkar(np.r_[4.0, 2.0, res], 2, 0.01)
    assert q == pytest.approx(q_mc, rel=0.06)  # an approximation: 4.5 % high here
    # a zero residual eigenvalue does not count
    assert q_limit_jackson_mudholkar([4.0, 2.0, 1.0, 0.5, 0.1, 0.0], 2, 0.01) == pytest.approx(q)


@pytest.mark.parametrize(
    "args, text",
    [
        (([[3.0, 1.0, 0.5]], 1, 0.01), "eigenvalues must be a finite, non-negative 1-D array"),
        (([3.0, np.nan, 0.5], 1, 0.01), "eigenvalues must be a finite, non-negative 1-D array"),
        (([3.0, 1.0, -0.5], 1, 0.01), "eigenvalues must be a finite, non-negative 1-D array"),
        (([3.0, 1.0, 0.5], 0, 0.01), "a must be >= 1, got 0"),
        (([3.0, 1.0, 0.5], 3, 0.01), "a must be < m = 3 (no residual space), got 3"),
        (([3.0, 1.0, 0.5], 1, 1.0), "alpha must be in (0, 1), got 1.0"),
        (([3.0, 1.0, 0.5], 1, 0.01, 0.0), "gain must be finite and > 0, got 0.0"),
        (([3.0, 0.0, 0.0], 1, 0.01), "eigenvalues: the residual eigenvalues are all zero"),
    ],
)
def test_q_limit_refuses_by_name(args, text):
    with pytest.raises(ValueError, match=_msg(text)):
        q_limit_jackson_mudholkar(*args)


def test_spe_is_the_energy_of_the_residual_components(gaussian_fit):
    theta, model = gaussian_fit[2][:200], gaussian_fit[3]
    x = (theta - model.mean) / model.scale
    want = np.sum((x @ model.eigenvectors[:, 2:]) ** 2, axis=1)  # orthogonality of V
    np.testing.assert_allclose(spe(model, theta), want, rtol=1e-10)
    inside = model.mean + model.scale * (model.loadings @ [1.5, -0.7])  # in the retained plane
    assert spe(model, inside) == pytest.approx(0.0, abs=1e-20)
    assert spe(model, theta.reshape(4, 50, 5)).shape == (4, 50)


def _ar1(rng, rho, n, c=1):
    e = rng.standard_normal((n, c))
    x = np.empty((n, c))
    x[0] = e[0] / np.sqrt(1 - rho**2)
    for k in range(1, n):
        x[k] = rho * x[k - 1] + e[k]
    return x


def test_window_variance_factors_closed_forms():
    rng = np.random.default_rng(8)
    # AR(1): Var(mean of L) / Var(x) = (1/L)[1 + 2 sum_h (1 - h/L) rho^h]
    for rho, L in [(0.9, 5), (0.5, 3), (0.0, 15)]:
        c = window_variance_factors(_ar1(rng, rho, 100_000, 2), L)
        h = np.arange(1, L)
        want = (1 + 2 * np.sum((1 - h / L) * rho**h)) / L
        np.testing.assert_allclose(c, want, rtol=0.04)
    # a period-2 series: every 3-mean is +-1/3 (factor 1/9); every 2-mean is 0 (clipped at 1e-12)
    alt = np.tile([1.0, -1.0], 100_000)[:, None]
    np.testing.assert_allclose(window_variance_factors(alt, 3), [1 / 9], rtol=1e-9)
    np.testing.assert_array_equal(window_variance_factors(alt, 2), [1e-12])
    np.testing.assert_array_equal(window_variance_factors(alt, 1), [1.0])  # L = 1: one sample
    assert window_variance_factors(np.c_[alt, 5.0 + alt[::-1]], 3).shape == (2,)  # per column


@pytest.mark.parametrize(
    "series, L, text",
    [
        (np.arange(10.0), 2, "series must have ndim in (2,), got shape (10,)"),
        (np.full((10, 1), np.nan), 2, "series contains NaN or inf"),
        (np.arange(10.0)[:, None], 0, "L must be >= 1, got 0"),
        (np.arange(10.0)[:, None], 1.5, "L must be an integer, got 1.5"),
        (np.arange(10.0)[:, None], 5, "series is too short: 10 samples for a window of 5"),
        (
            np.c_[np.arange(12.0), np.ones(12)],
            2,
            "series has a constant column: no autocorrelation to estimate",
        ),
    ],
)
def test_window_variance_factors_refuses_by_name(series, L, text):
    with pytest.raises(ValueError, match=_msg(text)):
        window_variance_factors(series, L)
    assert window_variance_factors(np.arange(11.0)[:, None], 5).shape == (1,)  # n = 2L + 1


def test_t2_limit_window_satterthwaite():
    rng = np.random.default_rng(9)
    model = _hand_model()
    # both scores with the same window factor c: sum c chi2_1 = c chi2_2 exactly
    alt = np.tile([1.0, -1.0], 20_000)
    series = np.c_[alt, alt[::-1], rng.standard_normal((40_000, 2))]
    c = window_variance_factors(series[:, :2], 3)
    assert c[0] == c[1]
    lim = t2_limit_window(model, series, 3, 0.01, gain=1.2)
    assert lim == pytest.approx(1.2 * c[0] * stats.chi2.ppf(0.99, 2), rel=1e-12)
    # unequal factors: Satterthwaite's g chi2_h against the quantile of c1 chi2_1 + c2 chi2_1
    series = np.c_[_ar1(rng, 0.8, 100_000), rng.standard_normal((100_000, 3))]
    c = window_variance_factors(series[:, :2], 5)
    z2 = rng.standard_normal((400_000, 2)) ** 2
    q_mc = np.quantile(z2 @ c, 0.95)
    assert t2_limit_window(model, series, 5, 0.05) == pytest.approx(q_mc, rel=0.03)
    for args, text in [
        ((1, series, 5, 0.05), "model must be a PCAModel, got int"),
        ((model, series, 0, 0.05), "L must be >= 1, got 0"),
        ((model, series, 5, 0.0), "alpha must be in (0, 1), got 0.0"),
        ((model, series, 5, 0.05, -1.0), "gain must be finite and > 0, got -1.0"),
    ]:
        with pytest.raises(ValueError, match=_msg(text)):
            t2_limit_window(*args)


def test_q_limit_window_scales_each_residual_eigenvalue_by_its_factor():
    rng = np.random.default_rng(10)
    model = _hand_model(eig=(2.0, 1.0, 0.5, 0.25))
    series = np.c_[
        rng.standard_normal((50_000, 2)), _ar1(rng, 0.9, 50_000), rng.standard_normal((50_000, 1))
    ]
    c = window_variance_factors(series[:, 2:], 15)  # residual components 3 and 4
    assert c[0] > 5 * c[1]  # very different factors
    want = q_limit_jackson_mudholkar([2.0, 1.0, 0.5 * c[0], 0.25 * c[1]], 2, 0.01, 1.1)
    assert q_limit_window(model, series, 15, 0.01, 1.1) == pytest.approx(want, rel=1e-12)
    with pytest.raises(ValueError, match=_msg("model must be a PCAModel, got str")):
        q_limit_window("model", series, 15, 0.01)
    with pytest.raises(ValueError, match=_msg("L must be >= 1, got 0")):
        q_limit_window(model, series, 0, 0.01)
    full = _hand_model(eig=(2.0, 1.0), a=2)
    with pytest.raises(ValueError, match=_msg("model: no residual space (a = m)")):
        q_limit_window(full, series[:, :2], 15, 0.01)


def test_window_factor_never_exceeds_one_sample():
    # a smooth bump hardly changes within a window: the factor is close to 1 and never above it
    t = np.linspace(-1, 1, 161)
    c = window_variance_factors(np.exp(-((t / 0.3) ** 2))[:, None], 5)
    assert 0.99 < c[0] <= 1.0


def test_q_limit_window_default_gain_is_one():
    rng = np.random.default_rng(14)
    model = _hand_model()
    series = rng.standard_normal((5000, 4))
    assert q_limit_window(model, series, 5, 0.05) == q_limit_window(model, series, 5, 0.05, 1.0)


# ---------------------------------------------------------------------- bad input (issue 16)


def test_an_argument_checked_again_downstream_is_reported_first():
    """Each function checks its own arguments, in order, before calling what would check them
    again: the first bad argument is the one named, with its own message."""
    rng = np.random.default_rng(15)
    # 3 samples of 5 parameters: n_components = 0 would otherwise reach the zero eigenvalues
    with pytest.raises(ValueError, match=_msg("n_components must be >= 1, got 0")):
        fit_pca(rng.standard_normal((3, 5)), n_components=0)
    model, series = _hand_model(), rng.standard_normal((200, 4))
    # t2_limit_window: L before alpha (window_variance_factors would check L after it)
    with pytest.raises(ValueError, match=_msg("L must be >= 1, got 0")):
        t2_limit_window(model, series, 0, 2.0)
    # q_limit_window: L before the residual space (a model with a = m)
    full = _hand_model(eig=(2.0, 1.0), a=2)
    with pytest.raises(ValueError, match=_msg("L must be >= 1, got 0")):
        q_limit_window(full, series[:, :2], 0, 0.01)


def test_fit_pca_refuses_data_beyond_the_floating_point_range():
    rng = np.random.default_rng(16)
    theta = rng.standard_normal((50, 4))
    with (
        np.errstate(all="raise"),  # the caller's error settings do not turn it into another error
        pytest.raises(
            ValueError,
            match=_msg(
                "theta is too large for floating point: the mean or standard deviation of "
                "column(s) [0, 1, 2, 3] overflows; rescale theta"
            ),
        ),
    ):
        fit_pca(theta * 1e300)
    big = theta.copy()
    big[:, 2] *= 1e200
    with pytest.raises(ValueError, match=r"column\(s\) \[2\] overflows"):
        fit_pca(big)
    with (
        np.errstate(all="raise"),
        pytest.raises(
            ValueError,
            match=_msg(
                "theta is too small for floating point: the variance of column(s) [0, 1, 2, 3] "
                "underflows to 0 although they vary; rescale theta"
            ),
        ),
    ):
        fit_pca(theta * 1e-300)
    # standardisation is scale-free: large and small data within the range fit the same model
    ref = fit_pca(theta, n_components=2)
    for f in (1e150, 1e-150):
        m = fit_pca(theta * f, n_components=2)
        np.testing.assert_allclose(m.eigenvalues, ref.eigenvalues, rtol=1e-12)
        np.testing.assert_allclose(m.eigenvectors, ref.eigenvectors, atol=1e-12)


def test_complex_values_are_refused_not_cast():
    rng = np.random.default_rng(17)
    text = "{} must be real numeric array-like (got complex values (complex128))"
    with pytest.raises(ValueError, match=_msg(text.format("theta"))):
        fit_pca(rng.standard_normal((50, 4)) + 1j)
    model = _hand_model()
    with pytest.raises(ValueError, match=_msg(text.format("theta"))):
        model.t2(np.ones(4) + 0j)
    with pytest.raises(ValueError, match=_msg(text.format("scores"))):
        model.t2_from_scores(np.ones(2) * 1j)
    with pytest.raises(ValueError, match=_msg(text.format("eigenvalues"))):
        q_limit_jackson_mudholkar(np.array([3.0, 1.0, 0.5]) + 0j, 1, 0.01)
    with pytest.raises(ValueError, match=_msg(text.format("eigenvalues"))):
        select_n_components(np.array([3.0, 1.0]) + 0j)
    with pytest.raises(ValueError, match=_msg(text.format("series"))):
        window_variance_factors(rng.standard_normal((50, 2)) + 1j, 3)
