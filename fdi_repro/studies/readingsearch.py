"""The design of the readings search: which readings are run, in which stages, and its outputs.

Design
------
The full factorial of all axes (:data:`~fdi_repro.studies.readingaxes.AXES`) has about 10^9
readings, far beyond any budget.  :func:`search` therefore runs stated stages (never an arbitrary
subset):

1. **screening**: the default and every one-axis change from it;
2. **factorial**: the full factorial over the axes whose screening effect (the largest change
   of any paper claim's fraction over the axis' values) is at least
   :data:`~fdi_repro.studies.readings.SCREEN_EFFECT`, the largest effects first, as many axes as
   keep the factorial within ``max_factorial`` readings;
3. **coordinate search**, within each class of readings (:data:`CLASSES`: all; implementable;
   literal; literal and better than the default on every claim): from the class' best reading
   so far, every one-axis change over *all* axes; move to the best improving one, until none
   improves;
4. **per claim**: for each paper claim that holds under no implementable (or no literal)
   reading so far, the same coordinate search maximising that claim's fraction;
5. **validation**: the finalists (the best and the most parsimonious readings of each class,
   the best for each claim) re-run on fresh seeds, since the best of thousands of readings
   judged on the same seeds is biased upwards.

With ``axes`` whose full factorial fits in ``max_factorial``, that factorial is run instead of
stages 1-4.  Each reading is scored by :class:`fdi_repro.studies.readingrunner.Runner`.

The files of a search (``readings.json``, ``readings.csv``) are written from its
:class:`SearchResult` by :mod:`fdi_repro.studies.readingfiles`.

The default
-----------
The package's default should be the reading most consistent with the paper.  A reading is
*literal* when none of its values departs from an explicit statement of the paper
(:attr:`~fdi_repro.studies.readingaxes.AxisValue.contradicts`: a chord where eq. (9) defines a
derivative, a ramp where the fault "occurs at time instant 840 s"...), and it *dominates* the
default when more paper claims hold under it and none is made worse by more than :data:`WORSE`
(:func:`dominates`).  :meth:`SearchResult.default_candidate` is the validated dominating
literal reading with the most claims holding, then the fewest changes (:func:`default_key`),
among those that tune no number the paper never gives
(:attr:`~fdi_repro.studies.readingaxes.AxisValue.number`: the reference level, the start-up length,
``P0``, the release and recovery times, the re-arm count, the loop delay, a central-difference
step): choosing those numbers by the claims they make hold would be tuning a hidden constant to
make a claim appear true.  The search still measures them.
"""

from __future__ import annotations

import copy
import itertools
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from types import MappingProxyType

import numpy as np

from .._validate import check_int
from .readingrunner import Runner
from .readings import (
    AXES,
    AXIS_NAMES,
    CLAIM_IDS,
    PAPER_CLAIMS,
    SCREEN_EFFECT,
    Reading,
    ReadingResult,
    check_axes,
    default_reading,
    score,
)
from .seeds import VALIDATION_SEED0

__all__ = [
    "search",
    "SearchResult",
    "factorial",
    "one_axis_changes",
    "marginal_effects",
    "CLASSES",
    "default_key",
    "dominates",
    "WORSE",
    "load_state",
    "check_state",
]


# =============================================================================== the design
def factorial(axes: Mapping[str, Sequence[str]], base: Reading | None = None) -> list[Reading]:
    """Every combination of the given axes' values, the other axes as in ``base`` (default:
    the package's defaults); isolation axes vary fastest (the runner shares the rest)."""
    base = default_reading() if base is None else base
    names = [n for n in AXIS_NAMES if n in axes]
    combos = itertools.product(*(axes[n] for n in names))
    return [base.replace(**dict(zip(names, c))) for c in combos]


def one_axis_changes(base: Reading, axes: Mapping[str, Sequence[str]]) -> list[Reading]:
    """``base`` and every reading that differs from it on exactly one of ``axes``."""
    out = [base]
    for n in AXIS_NAMES:
        if n in axes:
            out += [base.replace(**{n: v}) for v in axes[n] if v != base[n]]
    return out


def _order(readings: Iterable[Reading]) -> list[Reading]:
    """Sort so that readings sharing simulations and on-line loops come together."""
    rank = {n: i for i, n in enumerate(AXIS_NAMES)}

    def keyfn(r):
        return tuple(AXES[n].keys.index(v) for n, v in sorted(r.values, key=lambda t: rank[t[0]]))

    return sorted(dict.fromkeys(readings), key=keyfn)


def marginal_effects(
    results: Sequence[ReadingResult],
    axes: Mapping[str, Sequence[str]],
    reference: ReadingResult | None = None,
) -> dict:
    """Mean fraction of each claim over the readings with each axis value, minus the
    ``reference`` reading's fraction (default: minus the mean over all ``results``):
    ``{axis: {value: {claim: effect}}}``.

    Over a full factorial, without ``reference``, this is the main effect of each axis value;
    over a one-axis design with the base reading as ``reference``, the change from it.
    """
    if reference is None:
        base = {c: float(np.mean([r.claims[c].fraction for r in results])) for c in CLAIM_IDS}
    else:
        base = {c: reference.claims[c].fraction for c in CLAIM_IDS}
    out: dict = {}
    for n, vals in axes.items():
        out[n] = {}
        for v in vals:
            sel = [r for r in results if r.reading[n] == v]
            if not sel:
                continue
            out[n][v] = {
                c: float(np.mean([r.claims[c].fraction for r in sel]) - base[c]) for c in CLAIM_IDS
            }
    return out


#: Classes in which a claim that holds nowhere gets a search of its own (:func:`search`),
#: and the largest number of moves of such a search.
CLAIM_CLASSES = ("implementable", "literal")
CLAIM_MOVES = 8

#: A claim is made worse by a reading when its fraction drops by more than this (about the
#: standard error of a fraction of 100-200 seeds; the finalists are judged on 200).
WORSE = 0.05


def dominates(result: ReadingResult, reference: ReadingResult) -> bool:
    """Whether ``result`` is more consistent with all of the paper's claims than
    ``reference``: more of them hold (>= 80 % of seeds) and none is made worse
    (:data:`WORSE`)."""
    if result.n_holding <= reference.n_holding:
        return False
    return all(
        result.claims[c].fraction >= reference.claims[c].fraction - WORSE for c in PAPER_CLAIMS
    )


#: Classes of readings: name -> (predicate on the reading, predicate on its result given the
#: default's result).  Every reading; the implementable ones (the isolation is not told the
#: fault's size); the literal ones (no value departs from an explicit statement of the paper);
#: the candidates for the default: literal readings that tune no number the paper does not give
#: (:attr:`~fdi_repro.studies.readings.Reading.tuned`) and dominate the default (:func:`dominates`).
CLASSES: Mapping[str, tuple] = MappingProxyType(
    {
        "any": (lambda r: True, lambda res, ref: True),
        "implementable": (lambda r: not r.oracle, lambda res, ref: True),
        "literal": (lambda r: r.literal, lambda res, ref: True),
        "candidate": (lambda r: r.literal and not r.tuned, dominates),
    }
)


def _in_class(cls: str, res: ReadingResult, ref: ReadingResult) -> bool:
    keep, ok = CLASSES[cls]
    return keep(res.reading) and ok(res, ref)


def default_key(result: ReadingResult) -> tuple[int, int, float]:
    """How the default is chosen among the validated candidates: most paper claims
    holding, then the fewest changes from the current default, then the largest sum of
    fractions."""
    n, total = score(result)
    return (n, -len(result.reading.changes), total)


@dataclass(frozen=True, eq=False)
class SearchResult:
    """Everything :func:`search` found.

    Attributes
    ----------
    results : list of ReadingResult
        Every reading evaluated on ``seeds``, in the order run.
    validation : dict of str -> ReadingResult
        The finalists re-run on ``validation_seeds`` (by :attr:`Reading.key`).
    axes : dict
        The axes searched (name -> values).
    seeds, validation_seeds : tuple of int
    stages : dict
        What each stage ran (``"screening"``: the effect of each axis; ``"factorial"``: the
        axes crossed; ``"coordinate"``: the path of each search; ``"validation"``: the
        finalists).
    runtime_s : float
    """

    results: list
    validation: dict
    axes: dict
    seeds: tuple
    validation_seeds: tuple
    stages: dict
    runtime_s: float

    def by_key(self) -> dict[str, ReadingResult]:
        return {r.reading.key: r for r in self.results}

    def result(self, reading: Reading) -> ReadingResult:
        return self.by_key()[reading.key]

    @property
    def reference(self) -> ReadingResult:
        """The default reading's result on the search seeds."""
        return self.by_key()[default_reading().key]

    def ranked(self, cls: str = "any") -> list[ReadingResult]:
        """Readings of class ``cls`` (:data:`CLASSES`) best first
        (:func:`~fdi_repro.studies.readings.score`), each once."""
        ref = self.reference
        seen = {r.reading.key: r for r in self.results if _in_class(cls, r, ref)}
        return sorted(seen.values(), key=score, reverse=True)

    def validated(self, cls: str = "any") -> list[ReadingResult]:
        """Finalists of class ``cls`` judged on the validation seeds, best first."""
        ref = self.validation.get(default_reading().key)
        if ref is None:
            return []
        return sorted(
            (r for r in self.validation.values() if _in_class(cls, r, ref)), key=score, reverse=True
        )

    def best(self, cls: str = "any") -> ReadingResult | None:
        """The best reading of class ``cls``: on the validation seeds when finalists were
        validated, else on the search seeds (None if the class is empty)."""
        pool = self.validated(cls) if self.validation else self.ranked(cls)
        return pool[0] if pool else None

    def default_candidate(self) -> ReadingResult:
        """The reading that should be the default: the validated candidate (:data:`CLASSES`)
        that is best by :func:`default_key`, or the default itself when there is none."""
        pool = self.validated("candidate") if self.validation else self.ranked("candidate")
        if not pool:
            return self.validation[default_reading().key] if self.validation else self.reference
        return max(pool, key=default_key)

    def best_per_claim(self, claim: str) -> list[ReadingResult]:
        """The readings with the highest fraction of ``claim`` (ties all kept), best first."""
        res = self.ranked()
        top = max(r.claims[claim].fraction for r in res)
        return [r for r in res if r.claims[claim].fraction == top]

    def holding(self, claim: str, cls: str = "any") -> list[ReadingResult]:
        """Readings of class ``cls`` under which ``claim`` holds on >= 80 % of the seeds, best
        first."""
        return [r for r in self.ranked(cls) if r.claims[claim].holds]


def _finalists(results: Sequence[ReadingResult], per_class: int) -> list[Reading]:
    """Per class: the ``per_class`` best readings and, at each of the three best levels of
    claims holding, up to ``per_class`` with the fewest changes from the default."""
    out: list[Reading] = [default_reading()]
    uniq = {r.reading.key: r for r in results}
    ref = uniq[default_reading().key]
    for cls in CLASSES:
        pool = sorted((r for r in uniq.values() if _in_class(cls, r, ref)), key=score, reverse=True)
        if not pool:
            continue
        out += [r.reading for r in pool[:per_class]]
        for level in sorted({r.n_holding for r in pool}, reverse=True)[:3]:
            top = [r for r in pool if r.n_holding == level]
            top.sort(key=lambda r: (len(r.reading.changes), -score(r)[1]))
            out += [r.reading for r in top[:per_class]]
        if cls in CLAIM_CLASSES:  # and the best reading for each claim
            out += [
                max(pool, key=lambda r: (r.claims[c].fraction, score(r))).reading
                for c in PAPER_CLAIMS
            ]
    return list(dict.fromkeys(out))


def _state(results, validation, stages, seeds, vseeds, axes) -> dict:
    """A JSON-ready checkpoint of a search (see :func:`load_state`)."""
    base = default_reading()
    return {
        "claim_ids": list(CLAIM_IDS),
        "base": base.as_dict(),
        "axes": {n: list(v) for n, v in axes.items()},
        "seeds": list(seeds),
        "validation_seeds": list(vseeds),
        "design": copy.deepcopy(stages),  # a snapshot: the search goes on changing its own
        "results": [r.to_compact(base) for r in results],
        "validation": [r.to_compact(base) for r in validation.values()],
    }


def _known(state: Mapping) -> tuple[dict, dict]:
    if not state:
        return {}, {}
    if not isinstance(state, Mapping):
        raise ValueError(f"done must be a checkpoint (a dict), got {type(state).__name__}")
    if list(state.get("claim_ids", [])) != list(CLAIM_IDS):
        raise ValueError("done: the checkpoint scores other claims; run the search afresh")
    try:
        base = state["base"]
        out = []
        for part in ("results", "validation"):
            rs = [ReadingResult.from_json(d, base) for d in state.get(part, [])]
            out.append({r.reading.key: r for r in rs})
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
        raise ValueError(
            f"done: not a complete checkpoint of a search ({type(exc).__name__}: {exc})"
        ) from None
    return out[0], out[1]


def check_state(state: Mapping) -> Mapping:
    """``state`` if it is a checkpoint :func:`search` can resume from (``done``), else
    ValueError starting with ``"done:"``; the readings are read as :func:`search` reads them."""
    _known(state)
    return state


def load_state(
    state: Mapping, axes: Mapping[str, Sequence[str]] | None = None, runtime_s: float = float("nan")
) -> SearchResult:
    """The :class:`SearchResult` of a search's final checkpoint (as written by the command's
    ``readings-checkpoint.json``); ``axes`` default to every value met in it."""
    known, vknown = _known(state)
    results = list(known.values())
    if axes is None and "axes" in state:
        axes = {n: tuple(v) for n, v in state["axes"].items()}
    if axes is None:
        met = {n: {r.reading[n] for r in results} for n in AXIS_NAMES}
        axes = {
            n: tuple(k for k in AXES[n].keys if k in met[n]) for n in AXIS_NAMES if len(met[n]) > 1
        }
    return SearchResult(
        results=results,
        validation=vknown,
        axes=dict(axes),
        seeds=tuple(state["seeds"]),
        validation_seeds=tuple(state.get("validation_seeds", ())),
        stages=dict(state.get("design", {})),
        runtime_s=state.get("design", {}).get("total_s", runtime_s),
    )


def search(
    seeds: Sequence[int],
    axes: Mapping[str, Sequence[str]] | Iterable[str] | None = None,
    max_factorial: int = 8000,
    validation_seeds: Sequence[int] | None = None,
    finalists: int = 10,
    done: Mapping | None = None,
    progress: bool = True,
    checkpoint: Callable[[dict], None] | None = None,
    checkpoint_every: float = 20.0,
) -> SearchResult:
    """The staged search of the module notes over ``axes`` (default: all).

    Parameters
    ----------
    seeds : sequence of int
        On-line seeds (>= 50 for the full search).
    axes : names or name -> values, optional
        The axes to search (others at default); validated by
        :func:`~fdi_repro.studies.readingaxes.check_axes`.  When their
        full factorial has at most ``max_factorial`` readings it is run whole, without
        screening or coordinate search.
    max_factorial : int
        Largest factorial stage.
    validation_seeds : sequence of int, optional
        Fresh seeds on which the finalists are re-run (the best of thousands of readings on
        the same seeds is biased upwards); default ``10000, 10001, ...``
        (:data:`~fdi_repro.studies.seeds.VALIDATION_SEED0` on), as many as ``seeds`` and at
        least 200; empty = no validation.
    finalists : int
        Finalists per class (:func:`_finalists`).
    done : dict, optional
        A checkpoint of an interrupted search with the same seeds (what ``checkpoint``
        received): its readings are not run again.
    progress : bool
        tqdm progress bars.
    checkpoint : callable, optional
        Called with the state of the search (JSON-ready: the readings evaluated so far, each
        with the axes that differ from the default and the ``[k, n]`` of each claim; the
        validations; the design so far; see :func:`load_state`) every ``checkpoint_every``
        seconds, at the end of each stage, and when a ``KeyboardInterrupt`` stops a stage
        (then the interrupt propagates): a search interrupted at any time resumes from the
        readings it completed.
    """
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    axes = check_axes(axes)
    max_factorial = check_int(max_factorial, "max_factorial", minimum=1)
    runner = Runner(seeds)
    vseeds = (
        tuple(VALIDATION_SEED0 + i for i in range(max(200, len(runner.seeds))))
        if validation_seeds is None
        else tuple(validation_seeds)
    )
    if set(vseeds) & set(runner.seeds):
        raise ValueError("validation_seeds must differ from seeds")
    done = done or {}
    known, vknown = _known(done)
    results: list[ReadingResult] = []
    have: dict[str, ReadingResult] = {}
    validation: dict[str, ReadingResult] = {}
    last_save = [time.perf_counter()]

    def save(force: bool = False) -> None:
        if checkpoint is None:
            return
        if force or time.perf_counter() - last_save[0] > checkpoint_every:
            checkpoint(_state(results, validation, stages, runner.seeds, vseeds, axes))
            last_save[0] = time.perf_counter()

    timing: dict[str, float] = {}
    stages: dict = {}

    def run(readings: Sequence[Reading], stage: str) -> list[ReadingResult]:
        t1 = time.perf_counter()
        out = []
        try:
            for r in tqdm(_order(readings), desc=stage, disable=not progress, leave=False):
                if r.key not in have:
                    res = known.get(r.key)
                    res = runner.evaluate(r, stage) if res is None else replace(res, stage=stage)
                    have[r.key] = res
                    results.append(res)
                out.append(have[r.key])
                save()
        except KeyboardInterrupt:
            save(force=True)  # the readings completed so far, then stop
            raise
        name = stage.split(" ")[0]
        timing[name] = timing.get(name, 0.0) + time.perf_counter() - t1
        return out

    size = math.prod(len(v) for v in axes.values())
    base = default_reading()
    ref = run([base], "reference")[0]
    save(force=True)
    if size <= max_factorial:
        run(factorial(axes, base), "factorial")
        stages["factorial"] = {"axes": list(axes), "readings": size, "left_out": []}
        save(force=True)
    else:
        # 1. screening: one axis at a time from the default
        screen = run(one_axis_changes(base, axes), "screening")
        effects = {}
        for n, vals in axes.items():
            eff = [
                abs(have[base.replace(**{n: v}).key].claims[c].fraction - ref.claims[c].fraction)
                for v in vals
                for c in PAPER_CLAIMS
            ]
            effects[n] = max(eff) if eff else 0.0
        matter = sorted(
            (n for n in axes if effects[n] >= SCREEN_EFFECT and len(axes[n]) > 1),
            key=lambda n: -effects[n],
        )
        chosen, left, prod = [], [], 1
        for n in matter:
            if prod * len(axes[n]) <= max_factorial:
                chosen.append(n)
                prod *= len(axes[n])
            else:
                left.append(n)
        stages["screening"] = {
            "readings": len(screen),
            "effects": effects,
            "threshold": SCREEN_EFFECT,
            "matter": matter,
        }
        save(force=True)
        # 2. full factorial over the axes that matter (and fit)
        run(factorial({n: axes[n] for n in chosen}, base), "factorial")
        stages["factorial"] = {"axes": chosen, "readings": prod, "left_out": left}
        save(force=True)
        # 3. coordinate search within each class, from its best reading so far, over every axis
        searches = []
        for cls in CLASSES:
            pool = [r for r in results if _in_class(cls, r, ref)]
            if not pool:
                continue
            cur = max(pool, key=score)
            trail = [cur.reading.label]
            for _ in range(50):
                cand = [r for r in one_axis_changes(cur.reading, axes) if CLASSES[cls][0](r)]
                ok = [r for r in run(cand, "coordinate") if _in_class(cls, r, ref)]
                best = max(ok, key=score) if ok else cur
                if score(best) <= score(cur):
                    break
                cur = best
                trail.append(cur.reading.label)
            searches.append(
                {"class": cls, "from": trail[0], "to": cur.reading.label, "path": trail}
            )
        stages["coordinate"] = {"searches": searches}
        save(force=True)
        # 4. per claim: a claim that holds under no reading of a class gets a coordinate
        # search of its own, maximising its fraction
        claim_searches = []
        varying = [
            c for c in PAPER_CLAIMS if len({r.claims[c].k for r in results}) > 1
        ]  # F table, relay: fixed
        for cls in CLAIM_CLASSES:
            for c in varying:
                pool = [r for r in results if _in_class(cls, r, ref)]
                if not pool or any(r.claims[c].holds for r in pool):
                    continue

                def key(r, c=c):
                    return (r.claims[c].fraction, score(r))

                cur = max(pool, key=key)
                start = cur
                for _ in range(CLAIM_MOVES):
                    cand = [r for r in one_axis_changes(cur.reading, axes) if CLASSES[cls][0](r)]
                    ok = [r for r in run(cand, f"claim {c}") if _in_class(cls, r, ref)]
                    best = max(ok, key=key) if ok else cur
                    if key(best) <= key(cur):
                        break
                    cur = best
                claim_searches.append(
                    {
                        "class": cls,
                        "claim": c,
                        "from": start.reading.label,
                        "to": cur.reading.label,
                        "fraction": cur.claims[c].fraction,
                    }
                )
        stages["claims"] = {"searches": claim_searches}
        save(force=True)
    # 5. validation of the finalists on fresh seeds
    t1 = time.perf_counter()
    if vseeds:
        vrunner = Runner(vseeds)
        fin = _finalists(results, finalists)
        try:
            for r in tqdm(_order(fin), desc="validation", disable=not progress, leave=False):
                validation[r.key] = (
                    vknown[r.key] if r.key in vknown else vrunner.evaluate(r, "validation")
                )
                save()
        except KeyboardInterrupt:
            save(force=True)
            raise
        stages["validation"] = {"readings": len(fin), "seeds": len(vseeds)}
        timing["validation"] = time.perf_counter() - t1
    stages["runtime_s"] = timing
    stages["total_s"] = time.perf_counter() - t0
    save(force=True)
    return SearchResult(
        results=results,
        validation=validation,
        axes=axes,
        seeds=runner.seeds,
        validation_seeds=vseeds,
        stages=stages,
        runtime_s=time.perf_counter() - t0,
    )
