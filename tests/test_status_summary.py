"""fdi_repro.studies.results.status_summary: the comparison rows as data for the status tables."""

from __future__ import annotations

import pytest

from fdi_repro.studies.results import (
    BY_CONSTRUCTION,
    ROW_KEYS,
    STATUSES,
    comparison,
    reproduce,
    status_summary,
)


@pytest.fixture(scope="module")
def rep():
    return reproduce(seeds=(1000, 1001, 1002, 1003))


def test_rows_match_the_comparison(rep):
    rows, table = comparison(rep), status_summary(rep)
    assert [d["key"] for d in table] == list(ROW_KEYS)
    for d, r in zip(table, rows):
        assert d["quantity"] == r.quantity and d["status"] == r.status
        assert r.ours.startswith(d["example"]) and len(d["example"]) < len(r.ours)
        assert d["by_construction"] == BY_CONSTRUCTION.get(d["key"])


def test_fractions_strict_within_partly(rep):
    for d in status_summary(rep):
        if d["key"] in ("f_table", "nominal_samples", "relay_pi", "f1b_unstable"):
            assert d["strict"] is None and d["partly"] is None
            continue
        s, p = d["strict"], d["partly"]
        assert s["n"] == p["n"] == 4 and s["k"] <= p["k"]
        st = rep.evidence.statuses[d["key"]]
        assert s["k"] == sum(x == STATUSES[0] for x in st)
        assert p["k"] == sum(x != STATUSES[2] for x in st)
