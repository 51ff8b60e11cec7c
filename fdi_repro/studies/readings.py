"""Which reading of the paper?  The space of readings and the claims each one is judged by.

The paper leaves many implementation choices open.  Each open choice is an :class:`Axis` whose
values cite the sentence of the paper they interpret; a *reading* picks one value per axis
(:data:`AXES`; unnamed axes keep their default, the package's configuration).  A reading is
nothing but a configuration of the existing objects —
:class:`~fdi_repro.loop.simulation.LoopConfig`,
:class:`~fdi_repro.schemes.paper.config.DiagnosisConfig` (with its
:class:`~fdi_repro.ident.rls.ForgettingSchedule`), an
:class:`~fdi_repro.isolate.influence.InfluenceSpec`, the ``theta_nom`` choice and the faults' ramp —
built by :meth:`Reading.parts`, so that the same reading can be run by hand through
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

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Any

import numpy as np

from ..detect.limits import t2_limit_paper
from ..ident.rls import ForgettingSchedule
from ..isolate.influence import INFLUENCE_READINGS, InfluenceSpec
from ..loop.controller import PIController
from ..loop.scenarios import fault_label
from ..loop.simulation import LoopConfig
from ..schemes.paper.config import DiagnosisConfig
from .experiments import FAULT_TIME, RunSummary
from .metrics import wilson_interval
from .results import ROW_KEYS, STATUSES, fault_statuses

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
