"""Test oracle: the status each comparison row should have, recomputed from ``results.json``.

Written from the rules as the rows' reasons state them (and, for the two rows whose reason states
no rule, from the rule documented in :mod:`fdi_repro.studies.results`), using only the raw numbers
of ``results.json`` and scipy, never the package's rule code.  A row this oracle does not know
fails the test, so a new row needs its rule here too.

Each rule is applied to every seed of ``results.json``'s ``evidence`` (the per-seed run
summaries, the eigenvalues of every training run) and the row's status follows from the counts:
reproduced on at least 80 % of the seeds, else at least partly on at least half, else not.
"""

from __future__ import annotations

import re

from scipy import stats

#: Significance levels of a usual printed F table.
_TABLE_ALPHAS = (0.1, 0.05, 0.025, 0.01, 0.005, 0.001)


def _three(ok: bool, half: bool) -> str:
    return "reproduced" if ok else ("partly" if half else "not reproduced")


def _near(a: float, b: float, rel: float) -> bool:
    return abs(a - b) <= rel * abs(b)


def _eigenvalues(row, data):
    ours, paper = data["eigenvalues"], data["paper"]["eigenvalues"]
    first3 = all(abs(o - p) <= 0.25 * p for o, p in zip(ours[:3], paper[:3]))
    fourth = abs(ours[3] / paper[3] - 1) <= 0.5
    return _three(first3 and fourth, first3)


def _variance(row, data):
    return "reproduced" if abs(data["explained_variance_2pc"] - 0.89) <= 0.03 else "partly"


def _f_value(row, data):
    # which (alpha, df2) of a printed F(2, df2) table read 12.97 to two decimals
    hits = [
        (al, d2)
        for al in _TABLE_ALPHAS
        for d2 in range(2, 101)
        if abs(stats.f.ppf(1 - al, 2, d2) - data["paper"]["F"]) <= 0.01
    ]
    n, a = data["paper"]["window"], data["paper"]["n_components"]
    return _three(any(d2 == n - a for _, d2 in hits), bool(hits))


def _samples(row, data):
    n = int(row["ours"].split(";")[0])
    want = data["paper"]["n_nominal_samples"]
    return _three(_near(n, want, 0.05), _near(n, want, 0.5))


def _relay(row, data):
    rt, p = data["relay_tuning"], data["paper"]
    kp = any(_near(rt[r]["Kp"], p["Kp"], 0.1) for r in ("astrom_hagglund", "ziegler_nichols"))
    ti = any(_near(rt[r]["Ti"], p["Ti"], 0.1) for r in ("astrom_hagglund", "ziegler_nichols"))
    return _three(kp and ti, kp or ti)


def _unstable(row, data):
    return "reproduced" if data["spectral_radius"]["0.5R"] > 1 else "not reproduced"


def _delay(name):
    def rule(row, data):
        ours, paper = data[name]["detection_delay_s"], data["paper"][name]["detection_delay_s"]
        if ours is None:
            return "not reproduced"
        tol = max(2.0, 0.3 * paper)  # partly: within twice the tolerance
        return _three(abs(ours - paper) <= tol, abs(ours - paper) <= 2 * tol)

    return rule


def _isolation(name):
    def rule(row, data):
        s, p = data[name], data["paper"][name]
        first = s["isolation_after_detection_s"]
        most = (s["correct_fraction"] or 0.0) >= 0.5
        at_end = (
            s["isolated_parameter"] == p["isolated_parameter"]
            and s["isolated_sign"] == p["isolated_sign"]
        )
        return _three(
            first is not None and first <= 1.0 and most, first is not None and (most or at_end)
        )

    return rule


def _angle(name):
    def rule(row, data):
        ang = data[name]["final_angles_deg"].get("R")
        if ang is None:
            return "not reproduced"
        dev = abs(ang - data["paper"][name]["final_angle_deg"])
        return _three(dev <= 15.0, dev <= 45.0)

    return rule


def _magnitude(name):
    def rule(row, data):
        fm, p = data[name]["fault_magnitude"], data["paper"][name]
        if fm is None:
            return "not reproduced"
        return _three(
            abs(fm - p["fault_magnitude"]) <= 0.15,
            (fm > 0) == (p["true_magnitude"] > 0) and fm != 0,
        )

    return rule


_RULES = [
    (r"^eigenvalues of the nominal PCA$", _eigenvalues),
    (r"^variance explained by 2 PCs$", _variance),
    (r"^F_alpha\(a, n-a\) for n = L = 15, a = 2$", _f_value),
    (r"^nominal samples for the PCA model$", _samples),
    (r"^relay-tuned PI \(Kp, Ti\)$", _relay),
    (r"^F1b \(0\.5R\): PI cannot stabilise the loop$", _unstable),
]
for _n in ("F1a", "F1b"):
    _RULES += [
        (rf"^{_n}: detection delay$", _delay(_n)),
        (rf"^{_n}: isolated as R[+-] within 1 s of detection$", _isolation(_n)),
        (rf"^{_n}: angle to Omega_R tends to$", _angle(_n)),
        (rf"^{_n}: estimated fault magnitude \(eq\. 12\)$", _magnitude(_n)),
    ]


def _seed_views(row: dict, data: dict) -> list[dict]:
    """``data`` as seen by the row's rule on each seed: the example's fields replaced by one
    seed's (a training run's eigenvalues, or an on-line run's summaries)."""
    ev = data["evidence"]
    q = row["quantity"]
    if q in ("eigenvalues of the nominal PCA", "variance explained by 2 PCs"):
        return [
            data | {"eigenvalues": e, "explained_variance_2pc": v}
            for e, v in zip(ev["eigenvalues"], ev["explained_variance_2pc"])
        ]
    name = q[:3]
    if name in ("F1a", "F1b"):
        return [data | {name: sm} for sm in ev["runs"][name]]
    return [data]  # the rows that involve no noise


def expected_status(row: dict, data: dict) -> str:
    """Status the row's rule gives on the numbers of ``data`` (a parsed ``results.json``),
    over the seeds of its evidence."""
    for pattern, rule in _RULES:
        if re.match(pattern, row["quantity"]):
            per_seed = [rule(row, view) for view in _seed_views(row, data)]
            n = len(per_seed)
            ok = sum(st == "reproduced" for st in per_seed)
            some = sum(st != "not reproduced" for st in per_seed)
            return _three(ok >= 0.8 * n, some >= 0.5 * n)
    raise AssertionError(f"no oracle rule for the comparison row {row['quantity']!r}")
