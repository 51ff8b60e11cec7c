"""Which reading of the paper?  The space of readings and the claims each one is judged by.

The paper leaves many implementation choices open.  Each open choice is an
:class:`~fdi_repro.studies.readingaxes.Axis` whose values cite the sentence of the paper they
interpret; a *reading* picks one value per axis (:data:`~fdi_repro.studies.readingaxes.AXES`;
unnamed axes keep their default, the package's configuration).  A reading is nothing but a
configuration of the existing objects —
:class:`~fdi_repro.loop.simulation.LoopConfig`,
:class:`~fdi_repro.schemes.paper.config.DiagnosisConfig` (with its
:class:`~fdi_repro.ident.rls.ForgettingSchedule`), an
:class:`~fdi_repro.isolate.influencespec.InfluenceSpec`, the ``theta_nom`` choice and the
faults' ramp — built by :meth:`Reading.parts`, so that the same reading can be run by hand through
:func:`fdi_repro.studies.results.reproduce` (:meth:`Reading.reproduce`).
:class:`fdi_repro.studies.readingrunner.Runner` evaluates readings over many seeds and
:func:`fdi_repro.studies.readingsearch.search` runs the stated design over the space.

Scoring
-------
Every reading is run on F1a and F1b with the same ``seeds`` (at least 50 in the full search).
Each :data:`CLAIMS` entry is a statement of the paper judged on each seed; a claim's score is
the fraction of seeds on which it holds, with its Wilson interval.  For the rows of the
comparison table "holds" means that the row's rule (:mod:`fdi_repro.studies.results`, the very
functions that decide the table's statuses) says "reproduced"; the other claims (first correct
isolation within 1 s, the sign of the isolation, no false alarm, F1b detected before F1a) have
their rule stated in :data:`CLAIMS`.  A claim *holds under a reading* when its fraction is at
least :data:`HOLD` (80 %).  Readings are ranked by the number of the paper's claims that hold,
then by the sum of their fractions (:func:`score`).

The claims on the nominal PCA model (eigenvalues, explained variance, ``a = 2``) are judged on
models trained on ``len(seeds)`` (at most :data:`MAX_TRAINING_RUNS`) fault-free training runs
(seeds ``training_seed + i``; with ``training="same-run"`` the on-line seeds themselves), the
on-line rows on the diagnosed runs (one off-line model per reading, trained on
``training_seed``, as the paper's "only one PCA model has been build"); the F table, the sample
count, the relay tuning and the stability of the linear loop do not depend on the noise.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from ..detect.limits import t2_limit_paper
from ..ident.rls import ForgettingSchedule
from ..isolate.influencespec import INFLUENCE_READINGS, InfluenceSpec
from ..loop.controller import PIController
from ..loop.scenarios import fault_label
from ..loop.simulation import LoopConfig
from ..schemes.paper.config import DiagnosisConfig
from .experiments import FAULT_TIME, RunSummary
from .metrics import wilson_interval

# the axes live in readingaxes (pure data; re-exported, documented there)
from .readingaxes import AXES as AXES
from .readingaxes import AXIS_NAMES as AXIS_NAMES
from .readingaxes import Axis as Axis
from .readingaxes import AxisValue as AxisValue
from .readingaxes import check_axes as check_axes
from .results import ROW_KEYS, STATUSES, fault_statuses

__all__ = [
    "Claim",
    "CLAIMS",
    "CLAIM_IDS",
    "PAPER_CLAIMS",
    "HOLD",
    "SCREEN_EFFECT",
    "Reading",
    "ReadingParts",
    "default_reading",
    "ClaimScore",
    "ReadingResult",
    "score",
    "EXPERIMENT_FACTORS",
    "run_claims",
]

#: A claim holds under a reading when it holds on at least this fraction of the seeds.
HOLD = 0.8
#: The PCA claims are judged on ``min(len(seeds), MAX_TRAINING_RUNS)`` training runs.
MAX_TRAINING_RUNS = 100
#: Screening: an axis matters when it moves some paper claim's fraction by at least this much
#: (the half-width of a 95 % Wilson interval at p = 0.5 with 50 seeds is 0.14).
SCREEN_EFFECT = 0.2
#: The oracle values (they know the size of the fault they isolate).
_ORACLE = {("influence", "secant-fault"), ("influence", "rls-steady-fault")}


# =============================================================================== a reading
@dataclass(frozen=True)
class ReadingParts:
    """The configuration a reading stands for (the package's own objects)."""

    loop: LoopConfig
    diagnosis: DiagnosisConfig
    influence: InfluenceSpec
    theta_nom: str
    ramp: float


@dataclass(frozen=True)
class Reading:
    """One value per axis (``values``: axis name -> value key; missing axes at default)."""

    values: tuple

    @classmethod
    def of(cls, values: Mapping[str, str] | None = None, **kw: str) -> Reading:
        """A reading from ``{axis: value}`` (and/or keywords); unnamed axes at their default."""
        given = dict(values or {}) | kw
        for name, key in given.items():
            if name not in AXES:
                raise ValueError(f"axes: unknown axis {name!r}; valid: {', '.join(AXIS_NAMES)}")
            AXES[name].value(str(key))
        return cls(tuple((n, str(given.get(n, AXES[n].default))) for n in AXIS_NAMES))

    def __getitem__(self, name: str) -> str:
        return dict(self.values)[name]

    def as_dict(self) -> dict[str, str]:
        return dict(self.values)

    def replace(self, **kw: str) -> Reading:
        return Reading.of(self.as_dict() | kw)

    @property
    def key(self) -> str:
        """Canonical text of the reading (the checkpoint's key)."""
        return ";".join(f"{n}={v}" for n, v in self.values)

    @property
    def changes(self) -> dict[str, str]:
        """The axes that differ from the default."""
        return {n: v for n, v in self.values if v != AXES[n].default}

    @property
    def label(self) -> str:
        """Short label: the changes from the default ("default" if none)."""
        ch = self.changes
        return ", ".join(f"{n}={v}" for n, v in ch.items()) or "default"

    @property
    def oracle(self) -> bool:
        """Whether the isolation is told the fault's size (not an implementable scheme)."""
        return any(item in _ORACLE for item in self.values)

    @property
    def literal(self) -> bool:
        """Whether no value departs from an explicit statement of the paper
        (:attr:`~fdi_repro.studies.readingaxes.AxisValue.contradicts`): the candidates for the
        default."""
        return not self.departures

    @property
    def tuned(self) -> tuple[str, ...]:
        """Axes on which this reading sets a number the paper never gives to a value other
        than the default's (:attr:`~fdi_repro.studies.readingaxes.AxisValue.number`)."""
        return tuple(n for n, v in self.values if v != AXES[n].default and AXES[n].value(v).number)

    @property
    def departures(self) -> dict[str, str]:
        """Axis -> the explicit statement its value departs from."""
        return {
            n: AXES[n].value(v).contradicts for n, v in self.values if AXES[n].value(v).contradicts
        }

    def parts(self) -> ReadingParts:
        """The configuration objects of this reading."""
        v: dict[str, Any] = self.as_dict()  # values checked against AXES on construction
        loop = LoopConfig(
            delay=int(v["delay"]),
            reference=float(v["reference"]),
            noise_var=1e-7 * (16.0 if v["sensor_noise"] == "input" else 1.0),
            controller=PIController(antiwindup=v["antiwindup"]),
            initial=v["initial"],
        )
        startup = float(v["startup"])
        forgetting = ForgettingSchedule(
            startup=startup, recover=None if v["recover"] == "none" else float(v["recover"])
        )
        thr: Any = v["threshold"]
        if thr == "paper-unsquared":
            thr = t2_limit_paper() ** 2
        diagnosis = DiagnosisConfig(
            forgetting=forgetting,
            p0=float(v["p0"]),
            training=v["training"],
            training_window=(startup, FAULT_TIME),
            threshold=thr,
            rearm=int(v["rearm"]),
            release=None if v["release"] == "none" else float(v["release"]),
            n_components=None if v["n_components"] == "variance-test" else int(v["n_components"]),
            isolation_space=v["isolation_space"],
            deviation=v["deviation"],
            isolate=v["isolate"],
        )
        ramp = FAULT_RAMPS_S[v["fault"]]
        return ReadingParts(
            loop=loop,
            diagnosis=diagnosis,
            influence=INFLUENCE_READINGS[v["influence"]],
            theta_nom=v["theta_nom"],
            ramp=ramp,
        )

    def reproduce(self, seed: int, fault: str):
        """This reading's F1a and F1b with ``seed`` run by hand through
        :func:`fdi_repro.studies.results.reproduce` (the example seed alone); ``fault``
        ("F1a"/"F1b") resolves an oracle influence reading to that experiment's fault size."""
        from .results import reproduce

        p = self.parts()
        spec = p.influence.for_fault(EXPERIMENT_FACTORS[fault])
        return reproduce(
            seed, p.loop, p.diagnosis, spec, theta_nom=p.theta_nom, ramp=p.ramp, seeds=()
        )


#: Ramp duration [s] of each value of the ``fault`` axis (0: the abrupt fault).
FAULT_RAMPS_S = MappingProxyType({"abrupt": 0.0, "ramp-30": 30.0, "ramp-60": 60.0})

#: Fault factors of the paper's two experiments.
EXPERIMENT_FACTORS = {"F1a": 1.5, "F1b": 0.5}


def default_reading() -> Reading:
    """The package's defaults (the reading the book's other chapters use)."""
    return Reading.of()


# =============================================================================== the claims
@dataclass(frozen=True)
class Claim:
    """A statement of the paper and how it is judged on one seed.

    Attributes
    ----------
    id : str
    section : str
    statement : str
        The paper's words.
    rule : str
        When it holds on a seed.
    paper : bool
        A statement of the paper (counted by :func:`score`); False for a number the paper does
        not report, scored for completeness.
    """

    id: str
    section: str
    statement: str
    rule: str
    paper: bool = True


_ROW = "the comparison row's rule gives 'reproduced' ({})"
CLAIMS = (
    Claim(
        "eigenvalues",
        "III.C",
        "For the nominal region, the eigenvalues obtained are "
        "lambda = [3.36 1.07 4.3e-1 1.39e-1 4.06e-9].",
        _ROW.format("first three within 25 %, fourth within 50 %; per training run"),
    ),
    Claim(
        "variance_2pc",
        "III.C",
        "The first two principal components (a = 2) justify around "
        "89% of the total unitary variance",
        _ROW.format("within 3 points; per training run"),
    ),
    Claim(
        "two_components",
        "III.C",
        "The first two principal components (a = 2) justify around "
        "89% of the total unitary variance; this value justify why only two principal "
        "components were retained in the PCA model.",
        "the percent-variance test (80 %) keeps a = 2 on the training run",
    ),
    Claim(
        "f_table",
        "III.C",
        "a value F_alpha(a, n-a) = 12.97 was obtained from an "
        "F-distribution table; this value was obtained for n = L = 15 ... and a = 2",
        _ROW.format("12.97 is F(a, n - a) of some table level"),
    ),
    Claim(
        "nominal_samples", "III.C", "around 2400 samples have been used", _ROW.format("within 5 %")
    ),
    Claim(
        "relay_pi",
        "III.B",
        "tuned based on the relay method, [1]; the controller parameters "
        "are Kp = 1.69, Ti = 6.42 [s]",
        _ROW.format("Kp and Ti within 10 % by a rule"),
    ),
    Claim(
        "f1b_unstable",
        "IV.A",
        "The PI controller cannot stabilize the system.",
        _ROW.format("spectral radius of the linear loop with 0.5 R above 1"),
    ),
    Claim(
        "no_false_alarm",
        "III.C",
        "was multiplied by a gain (1.2), in order to reduce the false alarm rate",
        "no detection onset between the end of start-up and the fault (Figs. 2-3 show fd "
        "only after the fault; F1a and F1b share the fault-free stretch of a seed)",
    ),
    Claim(
        "F1a.detection_delay",
        "IV.A",
        "the detection time delay is 30 s",
        _ROW.format("within max(2 s, 30 %)"),
    ),
    Claim(
        "F1a.isolation",
        "IV.A",
        "After the fault is detected, less than 1 s is sufficient to be well isolated",
        _ROW.format("R+ first <= 1 s after the detection and on most detected samples"),
    ),
    Claim(
        "F1a.isolated_1s",
        "IV.A",
        "less than 1 s is sufficient to be well isolated",
        "the first R+ decision comes <= 1 s after the detection",
    ),
    Claim(
        "F1a.sign",
        "IV.A",
        "the minimum angle tends to zero, and that indicates an increase "
        "in the physical parameter, R",
        "R+ is the most frequent isolation decision after the detection",
    ),
    Claim(
        "F1a.angle",
        "IV.A",
        "the minimum angle tends to zero",
        _ROW.format("angle to Omega_R within 15 deg of 0 over the last 30 s"),
    ),
    Claim(
        "F1a.magnitude",
        "IV.A",
        "the estimated fault magnitude is about 0.6, a value near the real value (0.5)",
        _ROW.format("within 0.15 of 0.6 over the last 30 s"),
    ),
    Claim(
        "F1b.detection_delay",
        "IV.A",
        "The detection delay is 2 s",
        _ROW.format("within max(2 s, 30 %)"),
    ),
    Claim(
        "F1b.isolation",
        "IV.A",
        "1 s is sufficient to isolate the fault",
        _ROW.format("R- first <= 1 s after the detection and on most detected samples"),
    ),
    Claim(
        "F1b.isolated_1s",
        "IV.A",
        "1 s is sufficient to isolate the fault",
        "the first R- decision comes <= 1 s after the detection",
    ),
    Claim(
        "F1b.sign",
        "IV.A",
        "meaning a decrease in R, as shown by the negative (dotted) signal in fi(k) graphic",
        "R- is the most frequent isolation decision after the detection",
    ),
    Claim(
        "F1b.angle",
        "IV.A",
        "The angle tends to 180 degree",
        _ROW.format("angle to Omega_R within 15 deg of 180 over the last 30 s"),
    ),
    Claim(
        "F1b.faster",
        "IV.A",
        "the diagnosis performance is better than the F1 case. The detection delay is 2 s",
        "F1b is detected sooner than F1a on the same seed",
    ),
    Claim(
        "F1b.magnitude",
        "IV.A",
        "(not reported for F1b)",
        "eq. (12) magnitude within 0.15 of the true -0.5 over the last 30 s",
        paper=False,
    ),
)
CLAIM_IDS = tuple(c.id for c in CLAIMS)
PAPER_CLAIMS = tuple(c.id for c in CLAIMS if c.paper)
_ONLINE_ROWS = tuple(k for k in ROW_KEYS if k.startswith(("F1a.", "F1b.")))


def run_claims(f1a: RunSummary, f1b: RunSummary, majority: tuple[str, str]) -> dict[str, bool]:
    """Whether each on-line claim holds on one seed (its F1a and F1b runs).

    ``majority`` are the most frequent isolation labels after the detection of the two runs
    (``label_majority`` of :func:`fdi_repro.studies.metrics.run_metrics`).
    """
    st = fault_statuses("F1a", f1a) | fault_statuses("F1b", f1b)
    out = {k: st[k] == STATUSES[0] for k in _ONLINE_ROWS}
    for name, sm, maj in (("F1a", f1a, majority[0]), ("F1b", f1b, majority[1])):
        ia = sm.isolation_after_detection_s
        out[f"{name}.isolated_1s"] = ia is not None and ia <= 1.0
        want = fault_label("R", int(np.sign(EXPERIMENT_FACTORS[name] - 1)))
        out[f"{name}.sign"] = maj == want
    out["no_false_alarm"] = f1a.false_alarms_before_fault == 0
    da, db = f1a.detection_delay_s, f1b.detection_delay_s
    out["F1b.faster"] = db is not None and (da is None or db < da)
    fm = f1b.fault_magnitude
    out["F1b.magnitude"] = fm is not None and abs(fm - (-0.5)) <= 0.15
    return out


# =============================================================================== the results
@dataclass(frozen=True)
class ClaimScore:
    """Seeds on which a claim holds: ``k`` of ``n``, its fraction and 95 % Wilson interval."""

    k: int
    n: int

    @property
    def fraction(self) -> float:
        return self.k / self.n if self.n else float("nan")

    @property
    def ci(self) -> tuple[float, float]:
        return wilson_interval(self.k, self.n)

    @property
    def holds(self) -> bool:
        return self.n > 0 and self.k >= HOLD * self.n


@dataclass(frozen=True)
class ReadingResult:
    """A reading's claim scores (claim id -> :class:`ClaimScore`) and the stage that ran it."""

    reading: Reading
    claims: Mapping[str, ClaimScore]
    stage: str = ""

    @property
    def n_holding(self) -> int:
        """Paper claims that hold on >= 80 % of the seeds."""
        return sum(self.claims[c].holds for c in PAPER_CLAIMS)

    def to_json(self) -> dict:
        return {
            "axes": self.reading.as_dict(),
            "label": self.reading.label,
            "oracle": self.reading.oracle,
            "stage": self.stage,
            "n_holding": self.n_holding,
            "claims": {c: self.claims[c].fraction for c in CLAIM_IDS},
            "counts": {c: [self.claims[c].k, self.claims[c].n] for c in CLAIM_IDS},
        }

    @classmethod
    def from_json(cls, d: Mapping, base: Mapping[str, str] | None = None) -> ReadingResult:
        """From :meth:`to_json`, or from :meth:`to_compact` with the ``base`` it was written
        against."""
        counts = d["counts"]
        if not isinstance(counts, Mapping):
            counts = dict(zip(CLAIM_IDS, counts))
        axes = dict(base or {}) | dict(d["axes"])
        return cls(
            Reading.of(axes), {c: ClaimScore(*counts[c]) for c in CLAIM_IDS}, d.get("stage", "")
        )

    def to_compact(self, base: Reading) -> dict:
        """The axes that differ from ``base``, the stage and the ``[k, n]`` of each claim in
        :data:`CLAIM_IDS` order (checkpoints)."""
        return {
            "axes": {n: v for n, v in self.reading.values if v != base[n]},
            "stage": self.stage,
            "counts": [[self.claims[c].k, self.claims[c].n] for c in CLAIM_IDS],
        }


def score(result: ReadingResult) -> tuple[int, float]:
    """Ranking key of a reading: (paper claims holding on >= 80 % of seeds, sum of the paper
    claims' fractions)."""
    return (result.n_holding, float(sum(result.claims[c].fraction for c in PAPER_CLAIMS)))
