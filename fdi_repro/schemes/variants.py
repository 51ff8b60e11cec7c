"""The schemes of the package, as factories of configured schemes for the registry.

Each entry is a name and a factory (a class, or a :func:`functools.partial` of one with the
variant's settings); :mod:`fdi_repro.schemes.registry` registers them all.  The variants of the
paper's scheme are :class:`~fdi_repro.schemes.paper.scheme.PaperScheme` s that differ from the
paper's, field by field:

============================  ===============================================================
scheme                        what changes with respect to the paper's scheme
============================  ===============================================================
``paper``                     nothing: VFF-RLS, T² limit 35.76 (F = 12.97, eq. 7 factor, gain
                              1.2), minimum-angle isolation, central-difference influence matrix
``projection``                isolation by the largest projection, eq. (14), run by
                              :func:`fdi_repro.isolate.influence_matrix.isolate_by_projection`
                              (the same decisions, see :mod:`fdi_repro.isolate.influence_matrix`)
``secant``                    secant influence vectors (chord to the x1.5 fault) instead of the
                              central derivative
``limit-mean``                T² limit for the mean of L independent observations (``"mean"``)
``limit-window``              T² limit of the window mean with the autocorrelation of the
                              nominal estimates (``"window"``,
                              :func:`fdi_repro.detect.limits.t2_limit_window`)
``limit-chi2``                T² limit ``chi2_alpha(a)`` (``"chi2"``)
``no-feedback``               the VFF start-up and nominal law, but a detection does *not* switch
                              the memory horizon: the paper's claim (b) (post-fault forgetting
                              improves isolation) in isolation; same nominal model as ``paper``
``constant-forgetting``       constant ``lambda = 1 - Ts/120 s`` (the VFF's nominal value, no
                              start-up or post-fault law); its own nominal PCA model
``constant-forgetting-20``    constant ``lambda = 1 - Ts/20 s`` (the VFF's post-fault memory
                              held throughout: the short-memory side of claim (b)); its own
                              nominal PCA model
``t2+q``                      alarm when T² **or** the Q (SPE) statistic of the window centroid
                              exceeds its limit (the window-mean Q limit, same alpha and gain)
``signal-pca``                the "traditional" PCA the paper contrasts itself with: PCA on lagged
                              ``[r, y, u]`` vectors, T² of their window mean; detection only
                              (:class:`fdi_repro.schemes.signalpca.SignalPCAScheme`)
``settled-arming``            the paper's scheme with each run's detector armed when its own
                              estimator has settled (:mod:`fdi_repro.schemes.settled`)
``mahalanobis``               the paper's detection, the Mahalanobis GLR isolation of
                              ``Delta theta(k)`` (:mod:`fdi_repro.schemes.mahalanobis`), central
                              templates; ``mahalanobis-secant`` with the secant ones
``structured``                the diagnosis that isolates on this benchmark
                              (:mod:`fdi_repro.schemes.structured`): output-error and
                              controller-parity residuals, CUSUM detection, learned R
                              signatures, "unknown"; and its ablations
                              ``structured-no-controller`` ... (one ingredient taken away,
                              :data:`fdi_repro.schemes.structured.ABLATIONS`)
``glr``                       self-normalised re-arming CUSUMs, isolation by continuous estimation
                              of one physical parameter against a generic plant, "unknown"
                              (:mod:`fdi_repro.schemes.glr`, issue 18)
============================  ===============================================================

:data:`DEFAULT_VARIANTS` are the schemes a Monte Carlo compares by default (the first entries
of :data:`BUILTIN`, in this order).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any

from .defaults import DEFAULT_VARIANTS as _DEFAULTS
from .glr.scheme import GLRScheme
from .paper.scheme import PaperScheme
from .signalpca import SignalPCAScheme
from .structured import ABLATIONS
from .structuredscheme import StructuredScheme

__all__ = ["BUILTIN", "DEFAULT_VARIANTS"]


def _paper(name: str, description: str, **settings: Any) -> Callable[..., PaperScheme]:
    return partial(PaperScheme, name=name, description=description, **settings)


#: ``(name, factory)`` of every scheme of the package, in the order of the tables.
BUILTIN: tuple[tuple[str, Callable[..., Any]], ...] = (
    (
        ("paper", _paper("paper", PaperScheme.description)),
        (
            "projection",
            _paper(
                "projection",
                "isolation by the largest projection, eq. (14)",
                isolation="projection",
            ),
        ),
        ("secant", _paper("secant", "secant influence vectors (x1.5 chord)", influence="secant")),
        (
            "limit-mean",
            _paper(
                "limit-mean",
                "T2 limit for the mean of L independent observations",
                threshold="mean",
            ),
        ),
        (
            "limit-window",
            _paper(
                "limit-window",
                "T2 limit of the window mean, autocorrelation of the estimates",
                threshold="window",
            ),
        ),
        ("limit-chi2", _paper("limit-chi2", "T2 limit chi2_alpha(a)", threshold="chi2")),
        (
            "no-feedback",
            _paper(
                "no-feedback",
                "VFF start-up and nominal law, detection not fed back to the RLS",
                feedback=False,
            ),
        ),
        (
            "constant-forgetting",
            _paper("constant-forgetting", "constant lambda = 1 - Ts/120 s", memory=120.0),
        ),
        ("t2+q", _paper("t2+q", "alarm on T2 or Q (SPE, window-mean limit)", q=True)),
        ("signal-pca", SignalPCAScheme),
        (
            "settled-arming",
            _paper(
                "settled-arming",
                "paper, each run armed when its estimator has settled",
                arming="settled",
            ),
        ),
        ("structured", StructuredScheme),
        (
            "constant-forgetting-20",
            _paper("constant-forgetting-20", "constant lambda = 1 - Ts/20 s", memory=20.0),
        ),
        (
            "mahalanobis",
            _paper(
                "mahalanobis",
                "paper detection, Mahalanobis GLR isolation of Delta theta(k) "
                "(not yet / unknown states), central templates",
                isolation="mahalanobis",
            ),
        ),
        (
            "mahalanobis-secant",
            _paper(
                "mahalanobis-secant",
                "paper detection, Mahalanobis GLR isolation, secant (x1.5) templates",
                isolation="mahalanobis",
                influence="secant",
            ),
        ),
    )
    + tuple(
        (
            name,
            partial(StructuredScheme, name=name, description=f"structured, {what}", ablation=name),
        )
        for name, what in ABLATIONS.items()
    )
    + (("glr", GLRScheme),)
)

#: The schemes a Monte Carlo compares by default (:mod:`fdi_repro.schemes.defaults`: the
#: names alone, so the command line can list them without importing the schemes).
DEFAULT_VARIANTS: tuple[str, ...] = _DEFAULTS
