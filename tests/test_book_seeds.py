"""Which seeds decide what: the statuses are judged on seeds that chose nothing.

The readings search (stored in ``book/data/readings-search.json.gz``) scored every reading on its
search seeds and validated its finalists -- among them the latched isolation that became the
package's default -- on its validation seeds.  The statuses of the comparison table
(:data:`fdi_repro.studies.results.STATUS_SEEDS`) must be judged on other seeds, or the default
would be judged on the data that picked it.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

from fdi_repro.schemes.paper.config import DiagnosisConfig
from fdi_repro.studies.experiments import DEFAULT_SEED
from fdi_repro.studies.results import STATUS_SEEDS

ROOT = Path(__file__).resolve().parents[1]
SEARCH = ROOT / "book" / "data" / "readings-search.json.gz"


def _search_seeds() -> tuple[set[int], set[int]]:
    with gzip.open(SEARCH, "rt", encoding="utf-8") as fh:
        state = json.load(fh)
    return set(state["seeds"]), set(state["validation_seeds"])


def test_status_seeds_are_disjoint_from_the_search_that_chose_the_default():
    search, validation = _search_seeds()
    assert len(search) >= 50 and len(validation) >= 200  # the stored search is the full one
    status = set(STATUS_SEEDS)
    assert len(status) == len(STATUS_SEEDS) == 100
    assert not status & search, sorted(status & search)[:5]
    assert not status & validation, sorted(status & validation)[:5]


def test_status_seeds_are_neither_the_example_nor_a_training_seed():
    # the eigenvalue rows train on training_seed + i, i < len(STATUS_SEEDS)
    t0 = DiagnosisConfig().training_seed
    training = set(range(t0, t0 + len(STATUS_SEEDS)))
    assert DEFAULT_SEED not in STATUS_SEEDS
    assert not set(STATUS_SEEDS) & training
