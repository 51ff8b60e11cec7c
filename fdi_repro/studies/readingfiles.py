"""The files of a readings search: the content of ``readings.json`` (:func:`search_json`) and
the rows of ``readings.csv`` (:func:`search_csv_rows`), from a
:class:`~fdi_repro.studies.readingsearch.SearchResult`.
"""

from __future__ import annotations

from collections.abc import Iterable

from .readings import AXES, AXIS_NAMES, CLAIM_IDS, CLAIMS, HOLD, default_reading
from .readingsearch import CLASSES, WORSE, SearchResult

__all__ = ["search_json", "search_csv_rows", "CSV_HEAD", "CSV_TAIL"]


def search_json(result: SearchResult, top: int = 10) -> dict:
    """The content of ``readings.json``.

    Keys: ``axes`` (name -> values), ``axis_notes`` (each axis' section, quoted sentence and
    what each value reads), ``claims`` (each claim's statement and rule), ``readings`` (every
    reading evaluated: ``axes`` name -> value, ``claims`` claim id -> fraction of seeds), and
    ``validation`` (the finalists on the validation seeds), ``best`` (``per_claim``: the
    readings with the highest fraction of each claim; ``holding``: how many readings of each
    class make each claim hold; ``overall``: the best reading of each class; ``default``: the
    reading that should be the default, and ``current_default``), ``design`` (what each stage
    ran), ``seeds``, ``validation_seeds``, ``runtime_s``.
    """
    readings = [r.to_json() | {"literal": r.reading.literal} for r in result.results]
    validation = [r.to_json() | {"literal": r.reading.literal} for r in result.validation.values()]
    per_claim = {}
    holding = {}
    for c in CLAIM_IDS:
        best = result.best_per_claim(c)
        per_claim[c] = {
            "fraction": best[0].claims[c].fraction,
            "n_readings": len(best),
            "readings": [r.reading.as_dict() for r in best[:top]],
            "labels": [r.reading.label for r in best[:top]],
        }
        holding[c] = {cls: len(result.holding(c, cls)) for cls in CLASSES}
    overall = {}
    for cls in CLASSES:
        b = result.best(cls)
        overall[cls] = None if b is None else b.to_json() | {"literal": b.reading.literal}
    cur = result.validation.get(default_reading().key, result.reference)
    return {
        "axes": {n: list(v) for n, v in result.axes.items()},
        "axis_notes": {
            n: {
                "section": AXES[n].section,
                "quote": AXES[n].quote,
                "values": {
                    v.key: {"reading": v.reading, "contradicts": v.contradicts}
                    for v in AXES[n].values
                },
            }
            for n in result.axes
        },
        "claims": [
            {
                "id": c.id,
                "section": c.section,
                "statement": c.statement,
                "rule": c.rule,
                "paper": c.paper,
            }
            for c in CLAIMS
        ],
        "hold": HOLD,
        "worse": WORSE,
        "seeds": list(result.seeds),
        "validation_seeds": list(result.validation_seeds),
        "design": result.stages,
        "runtime_s": result.runtime_s,
        "readings": readings,
        "validation": validation,
        "best": {
            "per_claim": per_claim,
            "holding": holding,
            "overall": overall,
            "default": result.default_candidate().to_json(),
            "current_default": cur.to_json(),
        },
    }


#: Columns of ``readings.csv`` before the axes.
CSV_HEAD = ("reading", "label", "stage", "oracle", "literal")
#: Columns of ``readings.csv`` after the axes.
CSV_TAIL = ("claim", "fraction", "k", "n", "ci_low", "ci_high")


def search_csv_rows(result: SearchResult) -> Iterable[list]:
    """Rows of ``readings.csv``: one per reading x claim (header first)."""
    names = list(result.axes) + [n for n in AXIS_NAMES if n not in result.axes]
    yield list(CSV_HEAD) + names + list(CSV_TAIL)
    for i, r in enumerate(result.results):
        head = [i, r.reading.label, r.stage, r.reading.oracle, r.reading.literal]
        vals = [r.reading[n] for n in names]
        for c in CLAIM_IDS:
            cs = r.claims[c]
            lo, hi = cs.ci
            yield head + vals + [c, f"{cs.fraction:.4f}", cs.k, cs.n, f"{lo:.4f}", f"{hi:.4f}"]
