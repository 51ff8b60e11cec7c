"""The status rules of the comparison table (fdi_repro.studies.results), on constructed inputs.

Each rule is checked on each side of every boundary its row's reason states; the values are
chosen by hand so that the expected status is known without running anything.
"""

import numpy as np
import pytest

from fdi_repro.detect.limits import f_table_lookup
from fdi_repro.studies import results as R

OK, PARTLY, NOT = R.STATUSES

PAPER_EIG = np.array([3.36, 1.07, 0.43, 0.139, 4.06e-9])


@pytest.mark.parametrize(
    "scale, fourth, want",
    [
        ((1.0, 1.0, 1.0), 1.0, OK),
        ((1.24, 0.76, 1.0), 1.49, OK),  # just inside 25 % and 50 %
        ((1.0, 1.0, 1.0), 1.51, PARTLY),  # fourth just outside 50 %
        ((1.0, 1.0, 1.0), 0.49, PARTLY),
        ((1.26, 1.0, 1.0), 1.0, NOT),  # first just outside 25 %
        ((1.0, 1.0, 0.74), 0.25, NOT),
    ],
)
def test_eigenvalue_rule(scale, fourth, want):
    ours = PAPER_EIG.copy()
    ours[:3] *= scale
    ours[3] *= fourth
    assert R.eigenvalue_status(ours, PAPER_EIG) == want


@pytest.mark.parametrize(
    "ours, want",
    [(0.89, OK), (0.919, OK), (0.861, OK), (0.921, PARTLY), (0.85, PARTLY), (0.5, PARTLY)],
)
def test_variance_rule(ours, want):
    assert R.variance_status(ours, 0.89) == want


def test_f_table_rule():
    # the paper's 12.97 is F_0.001(2, 12): in the table, not with (a, n - a) = (2, 13)
    hits = f_table_lookup(12.97, a=2)
    assert [(h[0], h[1], h[2]) for h in hits] == [(0.001, 2, 12)]
    assert R.f_table_status(hits, 2, 15) == PARTLY
    assert R.f_table_status(hits, 2, 14) == OK  # n = 14 would make it the stated entry
    assert R.f_table_status(f_table_lookup(12.31, a=2), 2, 15) == OK  # F_0.001(2, 13)
    assert R.f_table_status([], 2, 15) == NOT
    assert R.f_table_status([(0.001, 1, 13, 12.97)], 2, 15) == PARTLY  # other df1


@pytest.mark.parametrize(
    "n, want",
    [
        (2400, OK),
        (2520, OK),
        (2280, OK),
        (2521, PARTLY),
        (1200, PARTLY),
        (3600, PARTLY),
        (1199, NOT),
        (3601, NOT),
    ],
)
def test_sample_count_rule(n, want):
    assert R.sample_count_status(n, 2400) == want


@pytest.mark.parametrize(
    "kp, ti, want",
    [
        ((1.69, 3.0), (6.42, 1.0), OK),
        ((0.5, 1.85), (1.0, 5.79), OK),  # each within 10 % by a different rule
        ((1.29, 1.46), (5.87, 6.11), PARTLY),  # the d = 5 relay: Ti only
        ((1.85, 1.0), (1.0, 2.0), PARTLY),  # Kp only (1.85 <= 1.1 * 1.69 = 1.859)
        ((1.87, 1.5), (5.7, 7.1), NOT),
    ],
)
def test_relay_rule(kp, ti, want):
    assert R.relay_status(kp, ti, 1.69, 6.42) == want


@pytest.mark.parametrize("rho, want", [(1.002, OK), (1.0, NOT), (0.958, NOT)])
def test_instability_rule(rho, want):
    assert R.instability_status(rho) == want


@pytest.mark.parametrize(
    "ours, paper, want",
    [
        (30.0, 30.0, OK),
        (39.0, 30.0, OK),
        (21.0, 30.0, OK),
        (39.1, 30.0, PARTLY),
        (48.0, 30.0, PARTLY),  # partly: within twice max(2 s, 30 %) = 18 s
        (12.0, 30.0, PARTLY),
        (48.1, 30.0, NOT),
        (11.9, 30.0, NOT),
        (2.7, 30.0, NOT),  # seed-7 F1a: detected ten times sooner, by the loop's transient
        (None, 30.0, NOT),
        (4.0, 2.0, OK),
        (0.0, 2.0, OK),
        (4.1, 2.0, PARTLY),  # max(2 s, 30 %) = 2 s here
        (6.0, 2.0, PARTLY),
        (6.1, 2.0, NOT),
    ],
)
def test_detection_delay_rule(ours, paper, want):
    assert R.detection_delay_status(ours, paper) == want


@pytest.mark.parametrize(
    "first, frac, final, want",
    [
        (0.3, 0.9, "R+", OK),
        (1.0, 0.5, "none", OK),
        (1.1, 0.9, "R+", PARTLY),  # correct, but later than 1 s
        (0.3, 0.49, "R+", PARTLY),  # quick, not on most samples, right at the end
        (136.3, 0.21, "none", NOT),  # seed-7 F1a: late, rarely, not at the end
        (188.7, 0.0056, "Kp+", NOT),  # seed-7 F1b: isolated as the neighbouring template
        (None, None, "R+", NOT),  # never correct
        (200.0, None, "R+", PARTLY),
    ],
)
def test_isolation_rule(first, frac, final, want):
    assert R.isolation_status(first, frac, final, "R+") == want


@pytest.mark.parametrize(
    "ours, target, want",
    [
        (9.0, 0.0, OK),
        (15.0, 0.0, OK),
        (15.1, 0.0, PARTLY),
        (45.0, 0.0, PARTLY),
        (45.1, 0.0, NOT),
        (146.0, 180.0, PARTLY),
        (166.0, 180.0, OK),
        (None, 180.0, NOT),
    ],
)
def test_angle_rule(ours, target, want):
    assert R.angle_status(ours, target) == want


@pytest.mark.parametrize(
    "ours, want",
    [
        (0.6, OK),
        (0.451, OK),
        (0.749, OK),
        (0.449, PARTLY),
        (2.0, PARTLY),
        (0.0, NOT),
        (-0.6, NOT),
        (None, NOT),
    ],
)
def test_magnitude_rule(ours, want):
    assert R.magnitude_status(ours, 0.6, 0.5) == want


def test_evidence_fraction_strict_and_at_least_partly():
    st = (OK, PARTLY, PARTLY, NOT)
    ev = R.Evidence((1, 2, 3, 4), (), {}, np.zeros((0, 5)), np.zeros(0), {"F1a.angle": st})
    strict, loose = ev.fraction("F1a.angle"), ev.fraction("F1a.angle", "partly")
    assert (strict["k"], strict["n"]) == (1, 4)
    assert (loose["k"], loose["n"]) == (3, 4)
    assert loose["ci"][0] < 0.75 < loose["ci"][1]
    with pytest.raises(ValueError, match=r"^at_least must be one of"):
        ev.fraction("F1a.angle", "not reproduced")


def test_rows_by_construction_are_rows():
    assert set(R.BY_CONSTRUCTION) == {"nominal_samples", "f1b_unstable"}
    assert set(R.BY_CONSTRUCTION) <= set(R.ROW_KEYS)
