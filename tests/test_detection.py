"""Tests of fdi_repro.detect.window (sliding-window dynamic PCA, paper Sec. II.D)."""

import numpy as np
import pytest
from _latch_oracle import latch_oracle as _latch_oracle
from _match import whole as _msg

from fdi_repro.detect.limits import t2_limit_mean
from fdi_repro.detect.pca import fit_pca
from fdi_repro.detect.window import (
    WindowDetector,
    alarm_sequence,
    centroid_statistic,
    window_centroids,
)

M = 5


def _cov(rng):
    q, _ = np.linalg.qr(rng.standard_normal((M, M)))
    return q @ np.diag([6.0, 2.5, 1.0, 0.4, 0.1]) @ q.T


@pytest.fixture(scope="module")
def setup():
    rng = np.random.default_rng(31)
    cov = _cov(rng)
    chol = np.linalg.cholesky(cov)
    mean = np.array([0.9, -0.4, 0.05, 1.3, -0.02])
    scale = np.array([1.0, 0.5, 0.01, 2.0, 0.001])  # parameters of very different size
    n = 100000
    train = mean + scale * (rng.standard_normal((n, M)) @ chol.T)
    model = fit_pca(train, n_components=2)

    def sample(shape, r):
        return mean + scale * (r.standard_normal(shape + (M,)) @ chol.T)

    return model, sample, n


def _run_online(det, theta, active=None):
    """Feed theta (N, K, m) sample by sample; return stacked (cd, fd, onset), each (N, K)."""
    out = [
        det.step(theta[:, k], None if active is None else active[:, k])
        for k in range(theta.shape[1])
    ]
    return tuple(np.stack([o[i] for o in out], axis=1) for i in range(3))


# ---------------------------------------------------------------------- offline
def test_window_centroids_matches_direct_mean():
    rng = np.random.default_rng(1)
    scores = rng.standard_normal((3, 40, 2))
    L = 7
    cent, valid = window_centroids(scores, L)
    assert cent.shape == scores.shape and valid.shape == (3, 40)
    for k in range(40):
        if k < L - 1:
            assert not valid[:, k].any()
            np.testing.assert_array_equal(cent[:, k], 0.0)
        else:
            assert valid[:, k].all()
            np.testing.assert_allclose(
                cent[:, k], scores[:, k - L + 1 : k + 1].mean(axis=1), atol=1e-13
            )


def test_centroid_statistic_definition(setup):
    model, sample, _ = setup
    theta = sample((2, 30), np.random.default_rng(2))
    cd, valid = centroid_statistic(model, theta, 15)
    assert cd.shape == (2, 30) and np.all(np.isfinite(cd))
    c = model.transform(theta[:, 10:25]).mean(axis=1)  # window ending at k = 24
    lam = model.eigenvalues
    np.testing.assert_allclose(cd[:, 24], c[:, 0] ** 2 / lam[0] + c[:, 1] ** 2 / lam[1], rtol=1e-12)
    assert np.all(cd[:, :14] == 0) and not valid[:, :14].any() and valid[:, 14:].all()


# ---------------------------------------------------------------------- online == offline
def test_online_equals_offline_per_sample(setup):
    model, sample, _ = setup
    rng = np.random.default_rng(3)
    N, K, L = 6, 400, 15
    theta = sample((N, K), rng)
    theta[:, 200:] += 3 * model.scale * model.loadings[:, 0]  # a fault: large cd values
    limit = 2.0
    det = WindowDetector(model, limit, window=L, n_runs=N, rearm=3)
    cd_on, fd_on, on_on = _run_online(det, theta)
    cd_off, valid = centroid_statistic(model, theta, L)
    np.testing.assert_allclose(cd_on, cd_off, rtol=1e-10, atol=1e-10)
    fd_off, on_off = alarm_sequence(cd_off, limit, valid=valid, rearm=3)
    np.testing.assert_array_equal(fd_on, fd_off)
    np.testing.assert_array_equal(on_on, on_off)
    assert fd_on[:, 200:].any() and on_on.any()  # the comparison is not vacuous


def test_online_inactive_runs_are_frozen(setup):
    model, sample, _ = setup
    rng = np.random.default_rng(4)
    N, K, L = 3, 120, 10
    theta = sample((N, K), rng)
    active = np.ones((N, K), dtype=bool)
    active[1, 30:60] = False  # run 1 paused for 30 samples
    theta[1, 30:60] = np.nan  # ignored while inactive
    det = WindowDetector(model, 1.0, window=L, n_runs=N)
    cd, fd, onset = _run_online(det, theta, active)
    assert np.all(cd[1, 30:60] == 0) and not fd[1, 30:60].any() and not onset[1, 30:60].any()
    # run 1 equals the offline statistic of its active samples only
    kept = theta[1, active[1]]
    cd_off, _ = centroid_statistic(model, kept, L)
    np.testing.assert_allclose(cd[1, active[1]], cd_off, rtol=1e-10, atol=1e-10)
    cd0, _ = centroid_statistic(model, theta[0], L)
    np.testing.assert_allclose(cd[0], cd0, rtol=1e-10, atol=1e-10)


def test_reset_clears_window(setup):
    model, sample, _ = setup
    rng = np.random.default_rng(5)
    N, L = 2, 8
    theta = sample((N, 60), rng)
    det = WindowDetector(model, 1.0, window=L, n_runs=N)
    _run_online(det, theta[:, :30])
    det.reset(np.array([True, False]))
    np.testing.assert_array_equal(det.count, [0, L])
    cd, _, _ = _run_online(det, theta[:, 30:])
    ref0, _ = centroid_statistic(model, theta[0, 30:], L)  # run 0 restarts at k = 30
    ref1, _ = centroid_statistic(model, theta[1], L)  # run 1 untouched
    np.testing.assert_allclose(cd[0], ref0, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(cd[1], ref1[30:], rtol=1e-10, atol=1e-10)


# ---------------------------------------------------------------------- detection of a shift
def test_detects_mean_shift_after_window_crosses(setup):
    model, sample, n = setup
    rng = np.random.default_rng(6)
    N, K, L, k0, alpha = 20, 500, 15, 300, 1e-6
    delta = 5.0  # shift of t1 (std sqrt(lam1))
    theta = sample((N, K), rng)
    theta[:, k0:] += delta * model.scale * model.loadings[:, 0]
    limit = t2_limit_mean(2, n, L, alpha)
    det = WindowDetector(model, limit, window=L, n_runs=N)
    cd, fd, onset = _run_online(det, theta)
    assert not fd[:, :k0].any()  # never before the fault
    # noise-free crossing: j shifted samples in the window, (j delta / L)^2 / lam1 > limit
    j = int(np.ceil(L * np.sqrt(limit * model.eigenvalues[0]) / delta))
    assert 1 < j < L
    first = np.argmax(onset, axis=1)
    assert onset.sum(axis=1).min() >= 1
    assert np.all(first >= k0)
    assert np.all(np.abs(first - (k0 + j - 1)) <= 4), first - k0
    assert fd[:, k0 + L :].all()  # stays latched in alarm


def test_clean_case_never_fires(setup):
    model, sample, n = setup
    theta = sample((50, 600), np.random.default_rng(7))
    det = WindowDetector(model, t2_limit_mean(2, n, 15, 1e-6), window=15, n_runs=50)
    cd, fd, onset = _run_online(det, theta)
    assert cd.max() > 0 and not fd.any() and not onset.any()


def test_false_alarm_rate_non_overlapping_windows(setup):
    model, sample, n = setup
    N, L, per_run, alpha = 400, 15, 50, 0.05
    theta = sample((N, L * per_run), np.random.default_rng(8))
    det = WindowDetector(model, t2_limit_mean(2, n, L, alpha), window=L, n_runs=N)
    _, fd, _ = _run_online(det, theta)
    fd_windows = fd[:, L - 1 :: L]  # non-overlapping windows
    assert fd_windows.shape == (N, per_run)
    count = fd_windows.size
    rate = fd_windows.mean()
    assert abs(rate - alpha) <= 3 * np.sqrt(alpha * (1 - alpha) / count), rate


# ---------------------------------------------------------------------- latch / re-arm logic
def test_alarm_sequence_rising_edge_and_rearm():
    cd = np.array([0, 5, 5, 0, 5, 0, 0, 5, 5, 0, 0, 0, 5], dtype=float)
    fd, onset = alarm_sequence(cd, 1.0, rearm=1)
    np.testing.assert_array_equal(fd, cd > 1)
    np.testing.assert_array_equal(np.flatnonzero(onset), [1, 4, 7, 12])  # every rising edge
    _, onset2 = alarm_sequence(cd, 1.0, rearm=2)
    np.testing.assert_array_equal(np.flatnonzero(onset2), [1, 7, 12])  # 1-sample dip ignored
    _, onset3 = alarm_sequence(cd, 1.0, rearm=3)
    np.testing.assert_array_equal(np.flatnonzero(onset3), [1, 12])
    # samples with a non-full window never alarm and do not count towards re-arming
    valid = np.ones(cd.size, dtype=bool)
    valid[9:11] = False
    fdv, onset4 = alarm_sequence(cd, 1.0, valid=valid, rearm=2)
    np.testing.assert_array_equal(np.flatnonzero(onset4), [1, 7])
    cd_b = np.stack([cd, cd[::-1]])  # batched over runs
    _, ob = alarm_sequence(cd_b, 1.0)
    np.testing.assert_array_equal(ob[1], alarm_sequence(cd[::-1], 1.0)[1])


def test_detector_rearm_with_real_excursions(setup):
    model, sample, _ = setup
    L = 5
    theta = np.tile(model.mean, (1, 200, 1))  # noise-free nominal
    shift = 5.0 * model.scale * model.loadings[:, 0]
    theta[0, 50:70] += shift  # two excursions
    theta[0, 120:140] += shift
    det = WindowDetector(model, 1.0, window=L, n_runs=1)
    cd, fd, onset = _run_online(det, theta)
    assert np.flatnonzero(onset[0]).size == 2
    assert 50 <= np.flatnonzero(onset[0])[0] < 50 + L
    assert 120 <= np.flatnonzero(onset[0])[1] < 120 + L
    det2 = WindowDetector(model, 1.0, window=L, n_runs=1, rearm=60)
    _, _, onset2 = _run_online(det2, theta)
    assert np.flatnonzero(onset2[0]).size == 1  # not re-armed in between
    det2.reset()
    assert det2.armed.all()


def test_reset_keep_alarm(setup):
    model, _, _ = setup
    theta = np.tile(model.mean + 5.0 * model.scale * model.loadings[:, 0], (1, 30, 1))
    det = WindowDetector(model, 1.0, window=4, n_runs=1, rearm=1)
    _, _, onset = _run_online(det, theta[:, :10])
    assert onset[0].sum() == 1 and not det.armed[0]
    det.reset(keep_alarm=True)
    _, fd, onset = _run_online(det, theta[:, 10:])
    assert fd[0, 3:].all() and not onset.any()  # same excursion, no new onset
    det.reset()
    _, _, onset = _run_online(det, theta[:, 10:])
    assert np.flatnonzero(onset[0]).tolist() == [3]


# ---------------------------------------------------------------------- bad inputs
def test_bad_inputs(setup):
    model, sample, _ = setup
    theta = sample((2, 20), np.random.default_rng(10))
    with pytest.raises(ValueError, match=r"^L must be >= 2"):
        centroid_statistic(model, theta, 1)
    with pytest.raises(ValueError, match=r"^L = 21 is longer than the data"):
        centroid_statistic(model, theta, 21)  # window longer than data
    with pytest.raises(ValueError, match=r"^theta must have shape"):
        centroid_statistic(model, theta[..., :4], 5)  # wrong m
    with pytest.raises(ValueError, match=r"^theta contains NaN"):
        centroid_statistic(model, np.where(np.arange(M) == 0, np.nan, theta), 5)
    with pytest.raises(ValueError, match=r"^theta must have shape"):
        centroid_statistic(model, theta[0, 0], 5)  # no time axis
    with pytest.raises(ValueError, match=r"^model must be a PCAModel"):
        centroid_statistic("model", theta, 5)
    with pytest.raises(ValueError, match=r"^scores contains NaN"):
        window_centroids(np.ones((3, 2)) * np.inf, 2)
    with pytest.raises(ValueError, match=r"^L = 4 is longer than the data"):
        window_centroids(np.ones((3, 2)), 4)
    with pytest.raises(ValueError, match=r"^window must be >= 2"):
        WindowDetector(model, 1.0, window=1)
    with pytest.raises(ValueError, match=r"^limit must be"):
        WindowDetector(model, 0.0)
    with pytest.raises(ValueError, match=r"^limit must be"):
        WindowDetector(model, np.nan)
    with pytest.raises(ValueError, match=r"^n_runs must be"):
        WindowDetector(model, 1.0, n_runs=0)
    with pytest.raises(ValueError, match=r"^rearm must be"):
        WindowDetector(model, 1.0, rearm=0)
    with pytest.raises(ValueError, match=r"^model must be a PCAModel"):
        WindowDetector(None, 1.0)
    det = WindowDetector(model, 1.0, window=3, n_runs=2)
    with pytest.raises(ValueError, match=r"^theta must have shape"):
        det.step(theta[:, 0, :4])  # wrong m
    with pytest.raises(ValueError, match=r"^theta must have shape"):
        det.step(theta[0, 0])  # wrong N
    with pytest.raises(ValueError, match=r"^theta contains NaN"):
        det.step(np.where(np.arange(M) == 2, np.inf, theta[:, 0]))
    with pytest.raises(ValueError, match=r"^active must be a bool array"):
        det.step(theta[:, 0], active=np.array([1, 0]))
    with pytest.raises(ValueError, match=r"^mask must be a bool array"):
        det.reset(np.array([True]))
    with pytest.raises(ValueError, match=r"^cd contains NaN"):
        alarm_sequence([0.0, np.nan], 1.0)
    with pytest.raises(ValueError, match=r"^limit must be"):
        alarm_sequence([0.0, 1.0], -1.0)
    with pytest.raises(ValueError, match=r"^rearm must be"):
        alarm_sequence([0.0, 1.0], 1.0, rearm=0)
    with pytest.raises(ValueError, match=r"^valid must broadcast"):
        alarm_sequence([0.0, 1.0], 1.0, valid=[True, False, True])


# ---------------------------------------------------------------------- re-alarming (oracle)
@pytest.mark.parametrize("rearm", [1, 2, 3, 7])
def test_alarm_sequence_equals_the_latch_oracle_on_random_sequences(rearm):
    rng = np.random.default_rng(100 + rearm)
    N, K = 40, 300
    # bursts: runs of exceedances and dips of every length, so re-arming is exercised
    cd = np.where(rng.random((N, K)) < 0.35, 2.0, 0.5) * rng.uniform(0.9, 1.1, (N, K))
    valid = rng.random((N, K)) > 0.1
    fd, onset = alarm_sequence(cd, 1.0, valid=valid, rearm=rearm)
    np.testing.assert_array_equal(fd, valid & (cd > 1.0))
    want = np.array([_latch_oracle(fd[i], valid[i], rearm) for i in range(N)])
    np.testing.assert_array_equal(onset, want)
    assert onset.sum() > N  # several onsets per run: re-alarming happened


def test_window_detector_realarms_after_rearm_in_ellipse_samples(setup):
    """Constructed excursions separated by in-ellipse gaps of 1, 2, 3 and 5 samples."""
    model, _, _ = setup
    lam1 = model.eigenvalues[0]
    a = 10.0 * np.sqrt(lam1)  # score t1 = a: cd = 100 full, 25 half-window
    direction = model.scale * model.loadings[:, 0]
    L, rearm = 2, 3
    gaps = [1, 2, 3, 5]
    # with L = 2 a shifted block [k0, k1] gives cd > 1 on [k0, k1 + 1]: exceedance runs of 3
    # samples for 2-sample blocks; the cd gap between runs is (block gap) - 1
    starts, k = [], 10
    for g in [0] + gaps:
        k += g + 1 if starts else 0
        starts.append(k)
        k += 2
    K = starts[-1] + 20
    theta = np.tile(model.mean, (1, K, 1))
    for s in starts:
        theta[0, s : s + 2] += a * direction
    det = WindowDetector(model, 1.0, window=L, n_runs=1, rearm=rearm)
    cd, fd, onset = _run_online(det, theta)
    runs = [np.arange(s, s + 3) for s in starts]
    for r in runs:
        assert fd[0, r].all()
    assert fd[0].sum() == 3 * len(runs)
    # in-ellipse gaps of 1, 2 (< rearm: no new onset), 3 and 5 (>= rearm: new onsets)
    cd_gaps = [runs[i + 1][0] - runs[i][-1] - 1 for i in range(len(gaps))]
    assert cd_gaps == gaps
    np.testing.assert_array_equal(np.flatnonzero(onset[0]), [runs[0][0], runs[3][0], runs[4][0]])
    # the same logic, by the oracle, on the detector's own cd with its full-window mask
    full = np.arange(K) >= L - 1
    np.testing.assert_array_equal(onset[0], _latch_oracle(fd[0], full, rearm))
    # rearm = 1: every excursion is a new onset
    det1 = WindowDetector(model, 1.0, window=L, n_runs=1, rearm=1)
    _, _, onset1 = _run_online(det1, theta)
    np.testing.assert_array_equal(np.flatnonzero(onset1[0]), [r[0] for r in runs])


# ---------------------------------------------------------------------- found by mutation testing


def test_scores_are_the_standardised_vectors_times_the_loadings(setup):
    model, sample, _ = setup
    theta = sample((7,), np.random.default_rng(20))
    want = ((theta - model.mean) / model.scale) @ model.loadings  # eq. (4) then eq. (6)
    np.testing.assert_allclose(model.transform(theta), want, rtol=1e-10, atol=1e-12)


def test_ring_resync_is_the_oldest_first_sum_bit_for_bit():
    # whenever the ring wraps (k = L-1, 2L-1, ...) the running sum is recomputed from the ring,
    # oldest first: the centroid there is exactly that sequential sum times 1/L
    rng = np.random.default_rng(21)
    L, K = 6, 60
    x = rng.standard_normal((K, 2)) * 10.0 ** rng.integers(-3, 4, (K, 1))
    cent, _ = window_centroids(x, L)
    for k in range(L - 1, K, L):
        acc = np.zeros(2)
        for j in range(k - L + 1, k + 1):
            acc = acc + x[j]
        np.testing.assert_array_equal(cent[k], acc * (1.0 / L))


def test_a_huge_excursion_leaves_no_round_off_behind():
    # running sums (+ new - old) alone would keep ~1e12 eps = 1e-4 of the excursion for ever
    rng = np.random.default_rng(22)
    L = 5
    x = rng.standard_normal((200, 1))
    x[50:53] += 1e12
    cent, _ = window_centroids(x, L)
    direct = np.array([x[k - L + 1 : k + 1].mean(axis=0) for k in range(L - 1, 200)])
    np.testing.assert_allclose(cent[70:], direct[70 - L + 1 :], atol=1e-12)


def test_window_equal_to_the_record_and_shapes():
    s = np.arange(10.0).reshape(5, 2)
    cent, valid = window_centroids(s, 5)  # L = K is allowed
    np.testing.assert_array_equal(cent[4], [4.0, 5.0])
    assert valid.tolist() == [False] * 4 + [True]
    model = fit_pca(np.random.default_rng(23).standard_normal((50, 3)), n_components=2)
    cd, _ = centroid_statistic(model, np.zeros((4, 3)), 4)
    assert cd.shape == (4,)
    for bad in (np.ones(3), np.zeros((20, 0)), np.zeros((3, 20, 0))):  # no time axis, a = 0
        with pytest.raises(
            ValueError,
            match=_msg(f"scores must have shape (..., K, a) with a >= 1, got {bad.shape}"),
        ):
            window_centroids(bad, 2)
    # a batch of no runs is not an error: no centroids
    assert window_centroids(np.zeros((0, 20, 2)), 5)[0].shape == (0, 20, 2)
    with pytest.raises(
        ValueError, match=_msg("L = 21 is longer than the data (K = 20 samples in theta)")
    ):
        centroid_statistic(model, np.zeros((2, 20, 3)), 21)
    with pytest.raises(ValueError, match=_msg("model must be a PCAModel, got str")):
        centroid_statistic("model", np.zeros((20, 3)), 5)


def test_alarm_boundaries_defaults_and_dtypes():
    cd = np.array([0.0, 2.0, 1.0, 2.0, 0.5, 2.0])
    fd, onset = alarm_sequence(cd, 1.0)  # cd == limit is inside the ellipse
    assert fd.tolist() == [False, True, False, True, False, True]
    assert np.flatnonzero(onset).tolist() == [1, 3, 5]  # default rearm = 1: every rising edge
    fd_i, onset_i = alarm_sequence(cd, 1.0, valid=[1, 1, 1, 1, 1, 1])
    assert fd_i.dtype == bool and onset_i.dtype == bool
    from fdi_repro.detect.window import latch

    ex = cd > 1.0
    assert np.flatnonzero(latch(ex, True)).tolist() == [1, 3, 5]
    assert latch(ex, True).dtype == bool
    assert latch(np.zeros((2, 0), bool), True).shape == (2, 0)  # an empty record
    assert alarm_sequence(np.zeros((3, 0)), 1.0)[1].shape == (3, 0)
    cases = [
        (lambda: alarm_sequence(1.0, 1.0), "cd must have a time axis, got shape ()"),
        (lambda: alarm_sequence(cd, 1.0, rearm=1.5), "rearm must be an integer, got 1.5"),
        (
            lambda: latch(np.bool_(True), True),
            "exceed must be a bool array with a time axis, got bool ()",
        ),
        (
            lambda: latch(np.zeros(3), True),
            "exceed must be a bool array with a time axis, got float64 (3,)",
        ),
        (lambda: latch(ex, [True, False]), "counted must broadcast to exceed's shape (6,)"),
        (lambda: latch(ex, True, rearm=0), "rearm must be >= 1, got 0"),
        (lambda: latch(ex, True, rearm="2"), "rearm must be an integer, got '2'"),
    ]
    for call, text in cases:
        with pytest.raises(ValueError, match=_msg(text)):
            call()


def test_window_detector_defaults_state_and_exact_limit(setup):
    model, sample, _ = setup
    det = WindowDetector(model, 3.0)
    assert (det.window, det.n_runs, det.rearm, det.limit) == (15, 1, 1, 3.0)
    assert det.model is model
    assert det.count.dtype == np.int64 and det.armed.dtype == bool and det.armed.all()
    theta = sample((2, 40), np.random.default_rng(24))
    theta[:, 20:] += 2 * model.scale * model.loadings[:, 0]
    ref = WindowDetector(model, 1.0, window=5, n_runs=2)
    cd, fd, onset = _run_online(ref, theta)
    assert fd.dtype == bool and onset.dtype == bool and ref.count.tolist() == [5, 5]
    # the limit set to a cd value the detector produced: that sample is not an exceedance
    k = int(np.argmax(cd[0]))
    lim = float(cd[0, k])
    _, fd2, _ = _run_online(WindowDetector(model, lim, window=5, n_runs=2), theta)
    assert not fd2[0, k] and np.array_equal(fd2[0], cd[0] > lim)


def test_inactive_rows_do_not_stop_the_rows_after_them(setup):
    model, sample, _ = setup
    N, K, L = 3, 50, 6
    theta = sample((N, K), np.random.default_rng(25))
    active = np.ones((N, K), dtype=bool)
    active[0, 10:20] = False  # the first row paused
    det = WindowDetector(model, 1.0, window=L, n_runs=N)
    cd, _, _ = _run_online(det, theta, active)
    for i in (1, 2):
        ref, _ = centroid_statistic(model, theta[i], L)
        np.testing.assert_array_equal(cd[i], ref)  # bit for bit
    ref0, _ = centroid_statistic(model, theta[0, active[0]], L)
    np.testing.assert_array_equal(cd[0, active[0]], ref0)


def test_reset_restarts_the_ring_bit_for_bit(setup):
    model, sample, _ = setup
    L = 7
    theta = sample((2, 80), np.random.default_rng(26))
    det = WindowDetector(model, 1.0, window=L, n_runs=2)
    _run_online(det, theta[:, :33])  # reset mid-ring
    det.reset(np.array([True, False]))
    cd, _, _ = _run_online(det, theta[:, 33:])
    ref0, _ = centroid_statistic(model, theta[0, 33:], L)
    ref1, _ = centroid_statistic(model, theta[1], L)
    np.testing.assert_array_equal(cd[0], ref0)
    np.testing.assert_array_equal(cd[1], ref1[33:])


# ---------------------------------------------------------------------- bad input (issue 16)


def test_an_argument_checked_again_downstream_is_reported_first():
    """alarm_sequence checks rearm before valid (latch would check rearm again, but only after
    the valid mask has been refused): the first bad argument is the one named."""
    with pytest.raises(ValueError, match=_msg("rearm must be >= 1, got 0")):
        alarm_sequence(np.ones(6), 1.0, valid=np.ones(4, bool), rearm=0)
    with pytest.raises(ValueError, match=_msg("valid must broadcast to cd's shape (6,)")):
        alarm_sequence(np.ones(6), 1.0, valid=np.ones(4, bool), rearm=1)


def test_complex_scores_and_estimates_are_refused(setup):
    model, sample, _ = setup
    text = "{} must be real numeric array-like (got complex values (complex128))"
    with pytest.raises(ValueError, match=_msg(text.format("scores"))):
        window_centroids(np.ones((20, 2)) + 0j, 5)
    with pytest.raises(ValueError, match=_msg(text.format("theta"))):
        centroid_statistic(model, sample((20,), np.random.default_rng(27)) + 1j, 5)
    with pytest.raises(ValueError, match=_msg(text.format("cd"))):
        alarm_sequence(np.ones(6) * 1j, 1.0)
    det = WindowDetector(model, 1.0, window=5)
    with pytest.raises(ValueError, match=_msg(text.format("theta"))):
        det.step(sample((1,), np.random.default_rng(28)) + 1j)
    assert det.count.tolist() == [0]  # nothing pushed


def test_the_window_count_is_the_pushes_since_empty_capped_at_L(setup):
    """The detector's window count (which gates cd) is the window step's own push counter:
    it rises by one per active sample up to L, stays at L, restarts from 0 after a reset."""
    model, sample, _ = setup
    L = 4
    det = WindowDetector(model, 1e9, window=L, n_runs=2)
    theta = sample((2, 12), np.random.default_rng(29))
    counts, cds = [], []
    for k in range(12):
        if k == 7:
            det.reset(np.array([True, False]))
        cd, _, _ = det.step(theta[:, k], np.array([True, k % 2 == 0]))
        counts.append(det.count.tolist())
        cds.append(cd.tolist())
    assert [c[0] for c in counts] == [1, 2, 3, 4, 4, 4, 4, 1, 2, 3, 4, 4]
    assert [c[1] for c in counts] == [1, 1, 2, 2, 3, 3, 4, 4, 4, 4, 4, 4]
    assert [cd[0] > 0 for cd in cds] == [c[0] == L for c in counts]
