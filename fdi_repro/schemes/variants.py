"""The schemes a Monte Carlo compares on the same records: a registry of variant objects.

A :class:`Variant` says how a scheme differs from the paper's, field by field, so the runner
(:mod:`fdi_repro.studies.montecarlo`) has no per-name logic: it groups the variants that share an
on-line loop, runs each loop once, and applies each variant's isolation to its loop's estimates.
Adding a variant is adding one entry to :data:`VARIANTS` (or passing a new ``Variant`` to
:func:`fdi_repro.studies.montecarlo.build_plan`).

=======================  ===============================================================
variant                  what changes with respect to the paper's scheme
=======================  ===============================================================
``paper``                nothing: VFF-RLS, T² limit 35.76 (F = 12.97, eq. 7 factor, gain
                         1.2), minimum-angle isolation, central-difference influence matrix
``projection``           isolation by the largest projection, eq. (14) (the same decisions,
                         see :mod:`fdi_repro.isolate.influence_matrix`)
``secant``               secant influence vectors (chord to the x1.5 fault) instead of the
                         central derivative
``limit-mean``           T² limit for the mean of L independent observations (``"mean"``)
``limit-window``         T² limit of the window mean with the autocorrelation of the
                         nominal estimates (``"window"``,
                         :func:`fdi_repro.detect.limits.t2_limit_window`)
``limit-chi2``           T² limit ``chi2_alpha(a)`` (``"chi2"``)
``no-feedback``          the VFF start-up and nominal law, but a detection does *not* switch
                         the memory horizon: the paper's claim (b) (post-fault forgetting
                         improves isolation) in isolation; same nominal model as ``paper``
``constant-forgetting``  constant ``lambda = 1 - Ts/120 s`` (the VFF's nominal value, no
                         start-up or post-fault law); its own nominal PCA model
``t2+q``                 alarm when T² **or** the Q (SPE) statistic of the window centroid
                         exceeds its limit (the window-mean Q limit, same alpha and gain)
``signal-pca``           the "traditional" PCA the paper contrasts itself with: PCA on lagged
                         ``[r, y, u]`` vectors, T² of their window mean; detection only
``settled-arming``       the paper's scheme with each run's detector armed when its own
                         estimator has settled (:mod:`fdi_repro.schemes.settled`)
``structured``           the diagnosis that isolates on this benchmark
                         (:mod:`fdi_repro.schemes.structured`): output-error and controller-parity
                         residuals, CUSUM detection, learned R signatures, "unknown"
=======================  ===============================================================
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal, get_args

from .._validate import check_choices
from .paper.config import THRESHOLDS, ThresholdMode

__all__ = [
    "Variant",
    "VARIANTS",
    "DEFAULT_VARIANTS",
    "check_variants",
    "ESTIMATORS",
    "INFLUENCES",
    "ARMINGS",
    "Estimator",
    "Arming",
    "InfluenceKind",
]

#: On-line estimators a variant may use.
Estimator = Literal["vff", "constant", "signals", "structured"]
#: When the detector of a VFF variant is armed.
Arming = Literal["fixed", "settled"]
#: Influence matrices a variant may isolate with (None: detection only).
InfluenceKind = Literal["central", "secant"]
#: The values of :data:`Estimator`.
ESTIMATORS: tuple[Estimator, ...] = get_args(Estimator)
#: The values of :data:`Arming`.
ARMINGS: tuple[Arming, ...] = get_args(Arming)
#: The values of :data:`InfluenceKind`.
INFLUENCES: tuple[InfluenceKind, ...] = get_args(InfluenceKind)


@dataclass(frozen=True)
class Variant:
    """One diagnosis scheme of the Monte Carlo, as its differences from the paper's.

    Parameters
    ----------
    name : str
        Registry key and the ``variant`` column of the per-run table.
    description : str
        One line for the summary.
    estimator : {"vff", "constant", "signals", "structured"}
        The paper's variable-forgetting RLS; RLS with a constant ``lambda`` (its own nominal
        model); no estimator: PCA on the loop signals (detection only); or the structured
        scheme (its own residuals, detection and isolation; ``influence`` is then None).
    threshold : str
        T² limit mode (:data:`fdi_repro.schemes.paper.config.THRESHOLDS`) of the VFF loop.
    q : bool
        Alarm also when the Q statistic of the window centroid exceeds its limit.
    feedback : bool
        Detection onsets switch the RLS to its post-fault law (the paper); False keeps the
        nominal law.
    influence : {"central", "secant"} or None
        Influence matrix of the isolation; None for detection only.
    rule : {"angle", "projection"}
        Isolation rule (they decide alike; kept for the record of which the paper proposes).
    arming : {"fixed", "settled"}
        Arm the VFF detector at the end of start-up (the paper) or, per run, once its
        estimator has settled (:func:`fdi_repro.schemes.settled.settled_arm`).
    """

    name: str
    description: str
    estimator: Estimator = "vff"
    threshold: ThresholdMode = "paper"
    q: bool = False
    feedback: bool = True
    influence: InfluenceKind | None = "central"
    rule: Literal["angle", "projection"] = "angle"
    arming: Arming = "fixed"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name must be a non-empty string, got {self.name!r}")
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"estimator must be one of {ESTIMATORS}, got {self.estimator!r}")
        if self.threshold not in THRESHOLDS:
            raise ValueError(f"threshold must be one of {THRESHOLDS}, got {self.threshold!r}")
        if self.influence is not None and self.influence not in INFLUENCES:
            raise ValueError(
                f"influence must be one of {INFLUENCES} or None, got {self.influence!r}"
            )
        if self.rule not in ("angle", "projection"):
            raise ValueError(f"rule must be 'angle' or 'projection', got {self.rule!r}")
        if self.estimator in ("signals", "structured") and self.influence is not None:
            raise ValueError(
                f"influence: the {self.estimator} estimator has no influence "
                "matrix (use influence=None)"
            )
        if self.arming not in ARMINGS:
            raise ValueError(f"arming must be one of {ARMINGS}, got {self.arming!r}")

    @property
    def isolates(self) -> bool:
        """Whether the variant isolates (an influence matrix, or the structured scheme)."""
        return self.influence is not None or self.estimator == "structured"

    @property
    def loop_key(self) -> tuple[str | bool, ...]:
        """Variants with equal keys share one on-line VFF loop (same alarms and estimates)."""
        if not self.feedback:
            return ("open",)
        return (self.threshold, self.q, self.arming)

    @property
    def statistic(self) -> str:
        """The ROC statistic whose scores describe this variant's detector."""
        if self.estimator == "constant":
            return "constant-forgetting T2"
        if self.estimator == "signals":
            return "signal-pca T2"
        if self.estimator == "structured":
            return "structured"
        return "T2 or Q" if self.q else "T2"


#: The registry, in the order of the tables.
VARIANTS = {
    v.name: v
    for v in (
        Variant(
            "paper", "paper: VFF-RLS, T2 limit 35.76, minimum angle, central influence vectors"
        ),
        Variant("projection", "isolation by the largest projection, eq. (14)", rule="projection"),
        Variant("secant", "secant influence vectors (x1.5 chord)", influence="secant"),
        Variant(
            "limit-mean", "T2 limit for the mean of L independent observations", threshold="mean"
        ),
        Variant(
            "limit-window",
            "T2 limit of the window mean, autocorrelation of the estimates",
            threshold="window",
        ),
        Variant("limit-chi2", "T2 limit chi2_alpha(a)", threshold="chi2"),
        Variant(
            "no-feedback",
            "VFF start-up and nominal law, detection not fed back to the RLS",
            feedback=False,
        ),
        Variant("constant-forgetting", "constant lambda = 1 - Ts/120 s", estimator="constant"),
        Variant("t2+q", "alarm on T2 or Q (SPE, window-mean limit)", q=True),
        Variant(
            "signal-pca",
            "PCA on lagged [r, y, u] (detection only)",
            estimator="signals",
            influence=None,
        ),
        Variant(
            "settled-arming",
            "paper, each run armed when its estimator has settled",
            arming="settled",
        ),
        Variant(
            "structured",
            "output-error and controller residuals, CUSUM, learned R "
            "signatures, 'unknown' (a diagnosis that isolates)",
            estimator="structured",
            influence=None,
        ),
    )
}
DEFAULT_VARIANTS = tuple(VARIANTS)


def check_variants(variants: Iterable[str | Variant] | str | Variant) -> tuple[Variant, ...]:
    """Variants from registry names or :class:`Variant` objects, unique, in registry order
    first; ValueError naming ``variants`` (with the valid names) otherwise."""
    if isinstance(variants, (str, Variant)):
        variants = [variants]
    items = list(variants)
    names = check_choices(
        [v.name if isinstance(v, Variant) else v for v in items],
        "variants",
        tuple(VARIANTS) + tuple(v.name for v in items if isinstance(v, Variant)),
        "variant",
    )
    objs = {
        (v.name if isinstance(v, Variant) else v): (v if isinstance(v, Variant) else VARIANTS[v])
        for v in items
    }
    order = [n for n in VARIANTS if n in names] + [n for n in names if n not in VARIANTS]
    return tuple(objs[n] for n in order)
