"""Which reading of the paper?  The space of readings, the runner, the scoring and the design.

The paper leaves many implementation choices open.  Each open choice is an :class:`Axis` whose
values cite the sentence of the paper they interpret; a *reading* picks one value per axis
(:data:`AXES`; unnamed axes keep their default, the package's configuration).  A reading is
nothing but a configuration of the existing objects — :class:`~fdi_repro.simulation.LoopConfig`,
:class:`~fdi_repro.diagnosis.DiagnosisConfig` (with its
:class:`~fdi_repro.rls.ForgettingSchedule`), an :class:`~fdi_repro.influence.InfluenceSpec`,
the ``theta_nom`` choice and the faults' ramp — built by :meth:`Reading.parts`, so that the same
reading can be run by hand through :func:`fdi_repro.results.reproduce` (:meth:`Reading.reproduce`).

Scoring
-------
Every reading is run on F1a and F1b with the same ``seeds`` (at least 50 in the full search).
Each :data:`CLAIMS` entry is a statement of the paper judged on each seed; a claim's score is
the fraction of seeds on which it holds, with its Wilson interval.  For the rows of the
comparison table "holds" means that the row's rule (:mod:`fdi_repro.results`, the very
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

Design
------
The full factorial of all axes has about 10^9 readings, far beyond any budget.
:func:`search` therefore runs stated stages (never an arbitrary subset):

1. **screening**: the default and every one-axis change from it;
2. **factorial**: the full factorial over the axes whose screening effect (the largest change
   of any paper claim's fraction over the axis' values) is at least :data:`SCREEN_EFFECT`, the
   largest effects first, as many axes as keep the factorial within ``max_factorial`` readings;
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
stages 1-4.

The default
-----------
The package's default should be the reading most consistent with the paper.  A reading is
*literal* when none of its values departs from an explicit statement of the paper
(:attr:`AxisValue.contradicts`: a chord where eq. (9) defines a derivative, a ramp where the
fault "occurs at time instant 840 s"...), and it *dominates* the default when more paper claims
hold under it and none is made worse by more than :data:`WORSE` (:func:`dominates`).
:meth:`SearchResult.default_candidate` is the validated dominating literal reading with the
most claims holding, then the fewest changes (:func:`default_key`), among those that tune no
number the paper never gives (:attr:`AxisValue.number`: the reference level, the start-up
length, ``P0``, the release and recovery times, the re-arm count, the loop delay, a
central-difference step): choosing those numbers by the claims they make hold would be tuning a
hidden constant to make a claim appear true.  The search still measures them.

The runner shares everything a group of readings has in common: the influence matrices and the
nominal model are cached per off-line configuration, the simulated records per loop and fault
model, the on-line loop (VFF-RLS and detector) per detection setting, and only the isolation
pass, which does not feed back, is run per isolation reading, over the samples from ``L`` before
the fault on (the isolation signal before the fault enters no claim).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Any

import numpy as np

from ._validate import check_int
from .controller import PIController
from .diagnosis import DiagnosisConfig, NominalModel, isolation_signals, online_arx, train_nominal
from .experiments import (
    FAULT_TIME,
    RunSummary,
    experiment_config,
    nominal_model,
    summaries_from_metrics,
)
from .influence import INFLUENCE_READINGS, InfluenceSpec, influence_for, influence_study
from .isolation import InfluenceMatrix
from .loopdelay import spectral_radius
from .metrics import run_metrics, wilson_interval
from .pca import t2_limit_paper
from .results import ROW_KEYS, STATUSES, fault_statuses, offline_statuses, relay_tuning
from .rls import ForgettingSchedule
from .scenarios import fault_label
from .simulation import LoopConfig, simulate

__all__ = [
    "AxisValue",
    "Axis",
    "AXES",
    "AXIS_NAMES",
    "Claim",
    "CLAIMS",
    "CLAIM_IDS",
    "PAPER_CLAIMS",
    "HOLD",
    "SCREEN_EFFECT",
    "Reading",
    "ReadingParts",
    "default_reading",
    "check_axes",
    "ClaimScore",
    "ReadingResult",
    "score",
    "Runner",
    "search",
    "SearchResult",
    "factorial",
    "one_axis_changes",
    "marginal_effects",
    "CLASSES",
    "default_key",
    "EXPERIMENT_FACTORS",
    "run_claims",
    "dominates",
    "WORSE",
    "load_state",
    "search_json",
    "search_csv_rows",
]

#: A claim holds under a reading when it holds on at least this fraction of the seeds.
HOLD = 0.8
#: The PCA claims are judged on ``min(len(seeds), MAX_TRAINING_RUNS)`` training runs.
MAX_TRAINING_RUNS = 100
#: Screening: an axis matters when it moves some paper claim's fraction by at least this much
#: (the half-width of a 95 % Wilson interval at p = 0.5 with 50 seeds is 0.14).
SCREEN_EFFECT = 0.2


# =============================================================================== the axes
@dataclass(frozen=True)
class AxisValue:
    """One value of an axis.

    Attributes
    ----------
    key : str
        As written in ``--axes`` and in the outputs.
    reading : str
        How it reads the axis' sentence.
    contradicts : str
        The explicit statement of the paper this value departs from ("" if none): such a value
        is a reading worth measuring but not a candidate for the default (:attr:`Reading.literal`).
    number : bool
        Whether the value sets a number the paper never gives (a reference level, a start-up
        length, a step...) rather than reading one of its sentences another way: such numbers
        are not tuned on the claims (:attr:`Reading.tuned`).
    """

    key: str
    reading: str
    contradicts: str = ""
    number: bool = False


@dataclass(frozen=True)
class Axis:
    """An open choice of the paper.

    Attributes
    ----------
    name : str
    section : str
        Where the paper says it.
    quote : str
        The sentence(s) of the paper that admit more than one implementation (quoted as
        printed).
    values : tuple of AxisValue
        The readings; the first is the package's default.
    level : {"loop", "offline", "detection", "isolation", "fault"}
        What a change of the value invalidates (the runner's caches).
    """

    name: str
    section: str
    quote: str
    values: tuple
    level: str

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(v.key for v in self.values)

    @property
    def default(self) -> str:
        return self.values[0].key

    def value(self, key: str) -> AxisValue:
        for v in self.values:
            if v.key == key:
                return v
        raise ValueError(f"axes: {self.name} has no value {key!r}; valid: {', '.join(self.keys)}")


def _ax(name, section, quote, level, *values):
    return Axis(name, section, quote, tuple(AxisValue(*v) for v in values), level)


def _numbers(axis: Axis) -> Axis:
    """``axis`` with every value marked as a number the paper does not give."""
    return replace(axis, values=tuple(replace(v, number=True) for v in axis.values))


_EQ9 = "eq. (9): Omega_j = d theta / d gamma_j at gamma = gamma^nom (a derivative, not a chord)"
_EUCLID = (
    "II.E: 'well separated in the Euclidean space of feature vectors', the feature "
    "vector being theta (and Fig. 5 draws them in the plane {a1; a2} of ARX parameters)"
)


_RUN_AXES = (
    _numbers(
        _ax(
            "delay",
            "III.B, IV.A",
            "an ARX(na=3, nb=2, nk=6) model was used relating the output signal y(k) and the "
            "reference signal r(k) ... The PI controller cannot stabilize the system.",
            "loop",
            (
                "5",
                "loop delay d = 5: with the ZOH the r -> y delay is 6 = nk (the only d that also "
                "makes F1b unstable)",
            ),
            ("4", "d = 4: nk = 6 one sample longer than the loop's delay"),
            ("6", "d = 6: nk = 6 one sample shorter than the loop's delay"),
        )
    ),
    _ax(
        "sensor_noise",
        "III.B",
        "the sensor has a gain of four in order to have a closed-loop unitary static gain. A "
        "white noise signal with variance 1e-7 was added to the sensor.",
        "loop",
        ("output", "variance 1e-7 on the sensor's output y"),
        ("input", "variance 1e-7 on the sensor's input, i.e. 16e-7 on y after the gain of four"),
    ),
    _numbers(
        _ax(
            "reference",
            "III.C",
            "All the signals in the simulations were normalized to be in the range [0;1].",
            "loop",
            ("0.5", "reference at the middle of the range"),
            ("0.25", "a low operating point"),
            ("0.65", "a high operating point (the actuator's steady output near its limit 1)"),
        )
    ),
    _ax(
        "antiwindup",
        "III.B",
        "A digital PI Controller, with anti-windup term, was implemented",
        "loop",
        ("back-calculation", "back-calculation (tracking) with Tt = Ti"),
        ("clamping", "conditional integration"),
    ),
    _ax(
        "initial",
        "II.D",
        "It is assumed that the system is working in steady-state",
        "loop",
        ("steady", "the run starts at the operating point"),
        (
            "rest",
            "the run starts with the motor at rest and the integrator empty",
            "II.D: 'It is assumed that the system is working in steady-state'",
        ),
    ),
    _numbers(
        _ax(
            "p0",
            "II.C",
            "The traditional RLS algorithm may be found in [13].",
            "offline",
            ("1e3", "P(0) = 1e3 I, theta(0) = 0"),
            ("1e2", "P(0) = 1e2 I"),
            ("1e4", "P(0) = 1e4 I"),
        )
    ),
    _numbers(
        _ax(
            "startup",
            "II.C, III.C",
            "a) the start-up (tau(k) = tau_s) ... around 2400 samples have been used.",
            "offline",
            ("40", "start-up 2 tau_s = 40 s; nominal region 40-840 s (2400 samples)"),
            ("20", "start-up tau_s = 20 s (2460 samples)"),
            ("100", "start-up 100 s (2220 samples)"),
        )
    ),
    _ax(
        "training",
        "III.C",
        "The nominal ARX parameters, theta^nom, have been estimated in the nominal region ... "
        "Only one PCA model has been build, in off-line, for the nominal region.",
        "offline",
        ("separate", "a separate fault-free run"),
        (
            "same-run",
            "the nominal region (before 840 s) of the diagnosed runs themselves",
            "III.C: 'Only one PCA model has been build, in off-line'",
        ),
    ),
    _ax(
        "n_components",
        "II.D",
        "the percent variance test is used ... In this work, was assumed that only the first "
        "two principal components (a = 2) are retained in the PCA model",
        "offline",
        ("variance-test", "a from the 80 % percent-variance test (a = 2 at d = 5)"),
        ("2", "a = 2 whatever the test says"),
    ),
    _ax(
        "threshold",
        "III.C, IV.A",
        "a value F_alpha(a, n-a) = 12.97 was obtained from an F-distribution table; this value "
        "was obtained for n = L = 15 ... and was multiplied by a gain (1.2) ... the distance "
        "between the centroid and the origin for the PCA model cd(k)",
        "detection",
        ("paper", "eq. (7) factor x 12.97 x 1.2 = 35.76 on the squared distance"),
        ("paper-F-only", "12.97 x 1.2 = 15.56 (no eq. (7) factor)"),
        (
            "eq7",
            "eq. (7) with scipy's F_0.001(2, 13), x 1.2",
            "III.C: 'a value F_alpha(a, n-a) = 12.97 was obtained'",
        ),
        (
            "paper-unsquared",
            "35.76 on the unsquared distance, i.e. 35.76^2 on cd",
            "eq. (7): the ellipse t1^2/lambda1 + t2^2/lambda2 <= T^2_alpha bounds a squared "
            "distance",
        ),
    ),
    _numbers(
        _ax(
            "rearm",
            "II.C",
            "k_f is updated after fault detection.",
            "detection",
            (
                "1",
                "a new onset (and k_f) as soon as the centroid re-enters the ellipse and leaves "
                "it again",
            ),
            ("15", "re-armed only after L = 15 samples back inside the ellipse"),
        )
    ),
    _numbers(
        _ax(
            "release",
            "II.C",
            "different values are used to cope with different operating conditions: ... the "
            "nominal region without faults (tau(k) = tau_n)",
            "detection",
            ("none", "after a detection the post-fault law stays for the rest of the run"),
            (
                "5",
                "back to tau_n once the alarm has been off 5 s (L samples): the data did not "
                "confirm the fault",
            ),
            ("30", "back to tau_n once the alarm has been off 30 s"),
        )
    ),
    _numbers(
        _ax(
            "recover",
            "II.C",
            "the faulty situations where an exponential variation is assumed "
            "(tau(k) = tau_f eta(k) + tau_s (1 - eta(k)); eta(k) = exp(-(k-k_f)/beta))",
            "detection",
            ("none", "the memory tends to tau_s and stays there"),
            ("60", "back to tau_n 60 s after k_f, whatever the alarm"),
        )
    ),
    _ax(
        "fault",
        "III.C, IV.A",
        "Fault F1a is an increase (R -> 1.5 R) in the armature resistance ... fault occurs at "
        "time instant 840 s",
        "fault",
        ("abrupt", "R changes at one sample"),
        (
            "ramp-30",
            "R drifts linearly to its final value over 30 s",
            "IV.A: 'fault occurs at time instant 840 s'",
        ),
        (
            "ramp-60",
            "R drifts linearly to its final value over 60 s",
            "IV.A: 'fault occurs at time instant 840 s'",
        ),
    ),
)
_ISO_AXES = (
    _ax(
        "theta_nom",
        "III.C",
        "The nominal ARX parameters, theta^nom, have been estimated in the nominal region; "
        "around 2400 samples have been used.",
        "isolation",
        ("rls-mean", "the mean of the nominal RLS estimates (the PCA mean)"),
        ("batch-ls", "the batch least-squares fit of long nominal records"),
    ),
    _ax(
        "influence",
        "II.E",
        "The influence matrix is assumed to have been computed off-line, and stored for later "
        "use in on-line fault diagnosis, [12]. ... Omega_j = d theta / d gamma_j at "
        "gamma = gamma^nom (9)",
        "isolation",
        ("central", "central differences of simulated batch-LS fits, step 10 %"),
        ("central-0.05", "central differences, step 5 %", "", True),
        ("central-0.25", "central differences, step 25 %", "", True),
        ("asymptotic", "the derivative of the exact LS projection of the linear loop"),
        ("secant-1.5", "the chord to the x1.5 fault (F1a's size) for both faults", _EQ9),
        ("secant-0.5", "the chord to the x0.5 fault (F1b's size) for both faults", _EQ9),
        ("secant-fault", "the chord to each experiment's own fault size (oracle)", _EQ9),
        ("rls-steady-1.5", "the chord between the RLS's steady states, x1.5", _EQ9),
        ("rls-steady-0.5", "the chord between the RLS's steady states, x0.5", _EQ9),
        ("rls-steady-fault", "the RLS chord at each experiment's own fault size (oracle)", _EQ9),
    ),
    _ax(
        "isolation_space",
        "II.D, II.E",
        "assuming that the influence vectors are well separated in the Euclidean space of "
        "feature vectors ... First the original data (d_i = x_i) is scaled",
        "isolation",
        ("theta", "the raw ARX parameters"),
        ("scaled", "the autoscaled parameters of the PCA model (eq. 4)", _EUCLID),
        ("scores", "the PCA scores (the retained subspace, eq. 6)", _EUCLID),
    ),
    _ax(
        "deviation",
        "II.E",
        "Having estimated theta (hence Delta theta), the index of the faulty physical parameter "
        "... is determined by the minimum angle",
        "isolation",
        ("sample", "Delta theta = theta(k) - theta^nom"),
        ("window", "the mean of the detector's window of L = 15 estimates"),
        ("since-onset", "the mean of the estimates since the latest detection onset"),
    ),
    _ax(
        "isolate",
        "III.C",
        "The fault isolation task only performs after a fault is detected. Fault isolation "
        "signal becomes j when fault j is isolated",
        "isolation",
        ("latched", "isolate from the first detection onset on"),
        ("alarm", "isolate while the alarm is on"),
    ),
)

#: Every axis, by name, in the order of the data flow (loop, off-line, detection, fault model,
#: isolation).
AXES: Mapping[str, Axis] = MappingProxyType({a.name: a for a in _RUN_AXES + _ISO_AXES})
AXIS_NAMES = tuple(AXES)

_ORACLE = {("influence", "secant-fault"), ("influence", "rls-steady-fault")}


def check_axes(spec: Mapping[str, Iterable[str]] | Iterable[str] | None) -> dict[str, tuple]:
    """Validate a selection of axes: names (all their values) or name -> values.

    Returns ``{name: values}`` in :data:`AXES` order; ValueError naming ``axes`` and listing
    the valid names or values otherwise.
    """
    if spec is None:
        return {n: AXES[n].keys for n in AXIS_NAMES}
    items = spec.items() if isinstance(spec, Mapping) else ((n, None) for n in spec)
    out: dict[str, tuple] = {}
    for name, values in items:
        if name not in AXES:
            raise ValueError(f"axes: unknown axis {name!r}; valid: {', '.join(AXIS_NAMES)}")
        ax = AXES[name]
        vals = ax.keys if values is None else tuple(str(v) for v in values)
        for v in vals:
            ax.value(v)
        if not vals:
            raise ValueError(f"axes: {name} needs at least one value; valid: {', '.join(ax.keys)}")
        if name in out:
            raise ValueError(f"axes: {name} given twice")
        out[name] = tuple(dict.fromkeys(vals))
    if not out:
        raise ValueError(f"axes must name at least one axis; valid: {', '.join(AXIS_NAMES)}")
    return {n: out[n] for n in AXIS_NAMES if n in out}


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
        (:attr:`AxisValue.contradicts`): the candidates for the default."""
        return not self.departures

    @property
    def tuned(self) -> tuple[str, ...]:
        """Axes on which this reading sets a number the paper never gives to a value other
        than the default's (:attr:`AxisValue.number`)."""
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
        ramp = 0.0 if v["fault"] == "abrupt" else float(v["fault"].split("-")[1])
        return ReadingParts(
            loop=loop,
            diagnosis=diagnosis,
            influence=INFLUENCE_READINGS[v["influence"]],
            theta_nom=v["theta_nom"],
            ramp=ramp,
        )

    def reproduce(self, seed: int, fault: str):
        """This reading's F1a and F1b with ``seed`` run by hand through
        :func:`fdi_repro.results.reproduce` (the example seed alone); ``fault`` ("F1a"/"F1b")
        resolves an oracle influence reading to that experiment's fault size."""
        from .results import reproduce

        p = self.parts()
        spec = p.influence.for_fault(EXPERIMENT_FACTORS[fault])
        return reproduce(
            seed, p.loop, p.diagnosis, spec, theta_nom=p.theta_nom, ramp=p.ramp, seeds=()
        )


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
    (``label_majority`` of :func:`fdi_repro.metrics.run_metrics`).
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


# =============================================================================== the runner
def _offline_cfg(d: DiagnosisConfig) -> DiagnosisConfig:
    """The fields that shape the off-line model (detection/isolation ones at their defaults)."""
    f = d.forgetting
    return DiagnosisConfig(
        forgetting=replace(f, recover=None) if isinstance(f, ForgettingSchedule) else f,
        p0=d.p0,
        training=d.training,
        training_window=d.training_window,
        threshold=d.threshold,
        n_components=d.n_components,
    )


def _detection_cfg(d: DiagnosisConfig) -> DiagnosisConfig:
    """The fields of the on-line loop (isolation fields at their defaults)."""
    return replace(d, isolation_space="theta", deviation="sample", isolate="latched")


class Runner:
    """Evaluates readings over a fixed set of seeds, sharing what readings have in common.

    Parameters
    ----------
    seeds : sequence of int
        On-line seeds of F1a and F1b (distinct, >= 1).
    parameters : sequence of str
        Influence vectors (the paper's R and Kp).
    """

    def __init__(self, seeds: Sequence[int], parameters=("R", "Kp")) -> None:
        seeds = [check_int(s, "seeds", minimum=0) for s in seeds]
        if not seeds or len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds must be distinct non-negative ints, got {seeds!r}")
        self.seeds = tuple(seeds)
        self.parameters = tuple(parameters)
        self._studies: dict = {}
        self._imx: dict = {}
        self._nominal: dict = {}
        self._offline_claims: dict = {}
        self._loops: dict = {}
        self._records: dict = {}
        self._online: dict = {}

    # ------------------------------------------------------------------ off-line pieces
    def _study(self, loop: LoopConfig, d: DiagnosisConfig):
        key = (loop, d.order)
        if key not in self._studies:
            self._studies[key] = influence_study(loop, self.parameters, order=d.order)
        return self._studies[key]

    def _influence(self, p: ReadingParts, fault: str) -> InfluenceMatrix:
        spec = p.influence.for_fault(EXPERIMENT_FACTORS[fault])
        d = p.diagnosis
        key = (
            p.loop,
            d.order,
            spec,
            d.forgetting if spec.method == "rls-steady" else None,
            d.p0 if spec.method == "rls-steady" else None,
        )
        if key not in self._imx:
            self._imx[key] = influence_for(
                spec, p.loop, self.parameters, d.order, self._study(p.loop, d), d.forgetting, d.p0
            )
        return self._imx[key]

    def _nominal_model(self, p: ReadingParts) -> NominalModel:
        key = (p.loop, _offline_cfg(p.diagnosis), p.theta_nom)
        if key not in self._nominal:
            self._nominal[key] = nominal_model(
                p.loop, p.diagnosis, None, p.theta_nom, self._study(p.loop, p.diagnosis)
            )
        return self._nominal[key]

    def _loop_facts(self, loop: LoopConfig) -> tuple[dict, float]:
        """Relay tuning and the spectral radius with 0.5 R (per loop)."""
        if loop not in self._loops:
            self._loops[loop] = (relay_tuning(loop), spectral_radius(loop.scaled("R", 0.5)))
        return self._loops[loop]

    def _offline(self, p: ReadingParts) -> dict[str, ClaimScore]:
        """Scores of the claims that do not depend on the on-line runs."""
        d = p.diagnosis
        # the threshold sets the limit only: the PCA models (and these claims) do not see it
        key = (p.loop, replace(_offline_cfg(d), threshold="paper"))
        if key in self._offline_claims:
            return self._offline_claims[key]
        n = min(len(self.seeds), MAX_TRAINING_RUNS)
        relay, rho = self._loop_facts(p.loop)
        tseeds = (
            self.seeds[:n] if d.training == "same-run" else [d.training_seed + i for i in range(n)]
        )
        rec = simulate(p.loop.nominal(), list(tseeds))
        ok = {"eigenvalues": 0, "variance_2pc": 0, "two_components": 0}
        for i in range(rec.n_runs):
            pca = train_nominal(rec.run(i), d).pca
            cum = pca.cumulative_variance
            ev2 = float(cum[min(1, cum.size - 1)])
            st = offline_statuses(pca.eigenvalues, ev2, 0, relay, rho)
            for c in ("eigenvalues", "variance_2pc"):
                ok[c] += st[c] == STATUSES[0]
            ok["two_components"] += int(np.argmax(cum >= d.variance)) + 1 == 2
        nom = self._nominal_model(p) if d.training == "separate" else None
        samples = (
            nom.samples.shape[0]
            if nom is not None
            else train_nominal(rec.run(0), d).samples.shape[0]
        )
        fixed = offline_statuses(np.ones(5), 0.0, samples, relay, rho)
        out = {c: ClaimScore(ok[c], n) for c in ok}
        for c in ("f_table", "nominal_samples", "relay_pi", "f1b_unstable"):
            out[c] = ClaimScore(n if fixed[c] == STATUSES[0] else 0, n)
        self._offline_claims[key] = out
        return out

    # ------------------------------------------------------------------ on-line pieces
    def _record(self, p: ReadingParts):
        key = (p.loop, p.ramp)
        if key not in self._records:
            self._records.clear()  # readings come sorted: one record set at a time
            n = len(self.seeds)
            cfgs = [experiment_config("F1a", p.loop, ramp=p.ramp)] * n + [
                experiment_config("F1b", p.loop, ramp=p.ramp)
            ] * n
            self._records[key] = simulate(cfgs, list(self.seeds) * 2)
        return self._records[key]

    def _online_separate(self, p: ReadingParts):
        d = _detection_cfg(p.diagnosis)
        key = (p.loop, p.ramp, d)
        if key not in self._online:
            self._online.clear()
            rec = self._record(p)
            # theta_nom enters the isolation only: the detector's model is the same for both
            nom = self._nominal_model(replace(p, theta_nom="rls-mean"))
            self._online[key] = (rec, online_arx(rec, nom.pca, d, [nom.limit]))
        return self._online[key]

    def run_summaries(self, reading: Reading) -> tuple[list, list]:
        """The per-run summaries of F1a then F1b on every seed (``2 len(seeds)``
        :class:`~fdi_repro.experiments.RunSummary`) and their majority isolation labels."""
        p = reading.parts()
        if p.diagnosis.training == "same-run":
            return self._same_run(p)
        rec, loop = self._online_separate(p)
        return self._isolate(
            p,
            rec,
            self._nominal_model(p),
            loop.theta,
            loop.fd,
            loop.onset,
            np.arange(2 * len(self.seeds)),
        )

    def evaluate(self, reading: Reading, stage: str = "") -> ReadingResult:
        """Run one reading on every seed and score every claim."""
        claims = dict(self._offline(reading.parts()))
        n = len(self.seeds)
        sums, maj = self.run_summaries(reading)
        counts = {c: 0 for c in CLAIM_IDS if c not in claims}
        for i in range(n):
            for c, ok in run_claims(sums[i], sums[n + i], (maj[i], maj[n + i])).items():
                counts[c] += bool(ok)
        claims.update({c: ClaimScore(k, n) for c, k in counts.items()})
        return ReadingResult(reading, claims, stage)

    def _same_run(self, p: ReadingParts):
        """Each seed's pair diagnosed with a model trained on its own nominal stretch (as
        :func:`fdi_repro.results.reproduce` does for one seed)."""
        n = len(self.seeds)
        rec_all = self._record(p)
        study = self._study(p.loop, p.diagnosis)
        d = _detection_cfg(p.diagnosis)
        sums: list = [None] * (2 * n)
        maj: list = [None] * (2 * n)
        for i in range(n):
            idx = np.array([i, n + i])
            pair = rec_all.select(idx)
            nom = nominal_model(p.loop, p.diagnosis, pair, p.theta_nom, study)
            loop = online_arx(pair, nom.pca, d, [nom.limit])
            s_i, m_i = self._isolate(p, pair, nom, loop.theta, loop.fd, loop.onset, idx)
            sums[i], sums[n + i] = s_i
            maj[i], maj[n + i] = m_i
        return sums, maj

    def _isolate(self, p: ReadingParts, rec, nom: NominalModel, theta, fd, onset, rows):
        """Isolation pass and per-run summaries of the runs ``rows`` (F1a rows first, as
        simulated: row ``j`` of ``theta`` is run ``rows[j]`` of the seeds x experiments)."""
        cfg = p.diagnosis
        Ts = rec.Ts
        N, K = fd.shape
        n = len(self.seeds)
        kf = rec.configs[0].fault_step(rec.configs[0].faults[0])
        ntail = int(round(30.0 / Ts))
        k0 = max(0, kf - cfg.window + 1)
        names = self.parameters
        is_f1a = rows < n
        fi = np.zeros((N, K - k0), dtype=np.int64)
        an = np.zeros((N, ntail, len(names)))
        fm = np.zeros((N, ntail, len(names)))
        prior = onset[:, :k0].any(axis=1)
        for fault, mask in (("F1a", is_f1a), ("F1b", ~is_f1a)):
            if not mask.any():
                continue
            imx = self._influence(p, fault)
            imx = InfluenceMatrix(imx.Omega, imx.names, nom.theta_nom)
            # the mean since an onset before k0 needs the samples since then: whole records
            whole = mask & prior if cfg.deviation == "since-onset" else np.zeros(N, bool)
            for sel, start in ((mask & ~whole, k0), (whole, 0)):
                if not sel.any():
                    continue
                a, f, c = isolation_signals(
                    theta[sel, start:],
                    fd[sel, start:],
                    onset[sel, start:],
                    imx,
                    nom.pca,
                    cfg,
                    record_from=K - ntail - start,
                    prior_onset=onset[sel, :start].any(axis=1),
                )
                fi[sel] = c[:, k0 - start :]
                an[sel] = a
                fm[sel] = f
        codes = np.where(is_f1a, 1, -1) * (names.index("R") + 1)
        delta = np.where(is_f1a, 0.5, -0.5)
        m = run_metrics(
            onset,
            fd,
            kf,
            cfg.arm_step(Ts),
            Ts,
            names,
            codes,
            delta,
            fi=fi,
            fi_from=k0,
            fm_tail=fm,
            an_tail=an,
        )
        return summaries_from_metrics(m, names), list(m["label_majority"])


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
#: (:attr:`Reading.tuned`) and dominate the default (:func:`dominates`).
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
        """Readings of class ``cls`` (:data:`CLASSES`) best first (:func:`score`), each once."""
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
        "design": stages,
        "results": [r.to_compact(base) for r in results],
        "validation": [r.to_compact(base) for r in validation.values()],
    }


def _known(state: Mapping) -> tuple[dict, dict]:
    if not state:
        return {}, {}
    if list(state.get("claim_ids", [])) != list(CLAIM_IDS):
        raise ValueError("done: the checkpoint scores other claims; run the search afresh")
    base = state["base"]
    out = []
    for part in ("results", "validation"):
        rs = [ReadingResult.from_json(d, base) for d in state.get(part, [])]
        out.append({r.reading.key: r for r in rs})
    return out[0], out[1]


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
        The axes to search (others at default); validated by :func:`check_axes`.  When their
        full factorial has at most ``max_factorial`` readings it is run whole, without
        screening or coordinate search.
    max_factorial : int
        Largest factorial stage.
    validation_seeds : sequence of int, optional
        Fresh seeds on which the finalists are re-run (the best of thousands of readings on
        the same seeds is biased upwards); default ``10000, 10001, ...``, as many as ``seeds``
        and at least 200; empty = no validation.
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
        seconds and at the end of each stage.
    """
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    axes = check_axes(axes)
    max_factorial = check_int(max_factorial, "max_factorial", minimum=1)
    runner = Runner(seeds)
    vseeds = (
        tuple(10_000 + i for i in range(max(200, len(runner.seeds))))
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
        for r in tqdm(_order(readings), desc=stage, disable=not progress, leave=False):
            if r.key not in have:
                res = known.get(r.key)
                res = runner.evaluate(r, stage) if res is None else replace(res, stage=stage)
                have[r.key] = res
                results.append(res)
            out.append(have[r.key])
            save()
        name = stage.split(" ")[0]
        timing[name] = timing.get(name, 0.0) + time.perf_counter() - t1
        return out

    size = math.prod(len(v) for v in axes.values())
    base = default_reading()
    ref = run([base], "reference")[0]
    if size <= max_factorial:
        run(factorial(axes, base), "factorial")
        stages["factorial"] = {"axes": list(axes), "readings": size, "left_out": []}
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
        for r in tqdm(_order(fin), desc="validation", disable=not progress, leave=False):
            validation[r.key] = (
                vknown[r.key] if r.key in vknown else vrunner.evaluate(r, "validation")
            )
            save()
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


# =============================================================================== outputs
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
