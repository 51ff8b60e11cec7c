"""The space of readings of the paper: its open choices as :class:`Axis` objects (:data:`AXES`).

Each open choice of the paper is an :class:`Axis` whose values cite the sentence they
interpret; :mod:`fdi_repro.studies.readings` builds a reading (one value per axis) into the
package's configuration objects and judges it by the paper's claims.  This module is pure data
(no numerical library), so that the command line can list the axes and check ``--axes`` without
importing the numerical stack.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType

__all__ = ["AxisValue", "Axis", "AXES", "AXIS_NAMES", "check_axes"]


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
        is a reading worth measuring but not a candidate for the default
        (:attr:`fdi_repro.studies.readings.Reading.literal`).
    number : bool
        Whether the value sets a number the paper never gives (a reference level, a start-up
        length, a step...) rather than reading one of its sentences another way: such numbers
        are not tuned on the claims (:attr:`fdi_repro.studies.readings.Reading.tuned`).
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


def check_axes(spec: Mapping[str, Iterable[str]] | Iterable[str] | None) -> dict[str, tuple]:
    """Validate a selection of axes: names (all their values) or name -> values.

    ``spec`` may be one axis name (``"delay"``: all its values), an iterable of names, or a
    mapping of names to values (``{"delay": ("4", "5")}``, or one value ``{"delay": "4"}``);
    None selects every axis.

    Returns ``{name: values}`` in :data:`AXES` order; ValueError naming ``axes`` and listing
    the valid names or values otherwise.
    """
    if spec is None:
        return {n: AXES[n].keys for n in AXIS_NAMES}
    if isinstance(spec, str):  # one axis name (not its letters)
        spec = [spec]
    items = spec.items() if isinstance(spec, Mapping) else ((n, None) for n in spec)
    out: dict[str, tuple] = {}
    for name, values in items:
        if name not in AXES:
            raise ValueError(f"axes: unknown axis {name!r}; valid: {', '.join(AXIS_NAMES)}")
        ax = AXES[name]
        if isinstance(values, str):  # one value (not its characters)
            values = (values,)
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
