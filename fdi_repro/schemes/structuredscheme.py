"""The structured scheme (:mod:`fdi_repro.schemes.structured`) and its ablations as registry
schemes: :class:`StructuredScheme`, and :class:`StructuredFamily`, which fits the signatures once
for all of them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

from ..loop.simulation import LoopConfig, SimRecord
from .base import SchemeResult
from .structured import (
    ABLATIONS,
    StructuredConfig,
    StructuredModel,
    ablation_models,
    fit_structured,
    run_structured,
    structured_signals,
)

__all__ = ["StructuredScheme", "StructuredFamily"]


@dataclass(frozen=True)
class StructuredFamily:
    """The structured scheme and its ablations: the ``R`` signatures are learnt once for all."""

    def fit_many(
        self, training: SimRecord, loop: LoopConfig, schemes: Sequence[StructuredScheme]
    ) -> list[StructuredModel]:
        """The model of each scheme: :func:`~fdi_repro.schemes.structured.fit_structured` once
        per configuration (one signature family for all), the ablations derived from it
        (:func:`~fdi_repro.schemes.structured.ablation_models`)."""
        bases: dict[StructuredConfig, StructuredModel] = {}
        family = None
        out = []
        for s in schemes:
            if not isinstance(s, StructuredScheme):
                raise ValueError(f"schemes must be StructuredSchemes, got {type(s).__name__}")
            if s.config not in bases:
                bases[s.config] = fit_structured(training, loop, s.config, family=family)
                family = bases[s.config].family
            base = bases[s.config]
            out.append(base if s.ablation is None else ablation_models(base)[s.ablation])
        return out

    def run_many(
        self,
        records: SimRecord,
        members: Sequence[tuple[StructuredScheme, StructuredModel]],
        *,
        keep_from: int = 0,
        statistics: bool = False,
        tail_from: int | None = None,
    ) -> list[SchemeResult]:
        """:func:`~fdi_repro.schemes.structured.run_structured` of every member over the whole
        records (``fi_from = 0``; the scheme has no open-loop ROC statistic)."""
        return [run_structured(records, m, scheme=s.name) for s, m in members]


_FAMILY = StructuredFamily()


@dataclass(frozen=True)
class StructuredScheme:
    """The structured scheme, or one of its ablations, as a registry scheme.

    Parameters
    ----------
    name, description : str
    config : StructuredConfig
    ablation : str or None
        A key of :data:`~fdi_repro.schemes.structured.ABLATIONS`: the ingredient taken away.
    """

    name: str = "structured"
    description: str = (
        "output-error and controller residuals, CUSUM, learned R signatures, 'unknown' "
        "(a diagnosis that isolates)"
    )
    config: StructuredConfig = field(default_factory=StructuredConfig)
    ablation: str | None = None

    #: The family whose members share the learnt signatures.
    family: ClassVar[StructuredFamily] = _FAMILY
    #: The scheme isolates.
    isolates: ClassVar[bool] = True
    #: No open-loop statistic for a ROC.
    statistic: ClassVar[str | None] = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.config, StructuredConfig):
            raise ValueError(f"config must be a StructuredConfig, got {type(self.config).__name__}")
        if self.ablation is not None and self.ablation not in ABLATIONS:
            raise ValueError(
                f"ablation must be one of {tuple(ABLATIONS)} or None, got {self.ablation!r}"
            )

    def fit(self, training: SimRecord, loop: LoopConfig) -> StructuredModel:
        """:meth:`StructuredFamily.fit_many` of this scheme alone."""
        return _FAMILY.fit_many(training, loop, [self])[0]

    def run(self, records: SimRecord, model: StructuredModel) -> SchemeResult:
        """:func:`~fdi_repro.schemes.structured.run_structured` under this scheme's name."""
        return run_structured(records, model, scheme=self.name)

    def signals(self, records: SimRecord, model: StructuredModel) -> dict[str, Any]:
        """The scheme's per-sample signals for its figure
        (:func:`~fdi_repro.schemes.structured.structured_signals`)."""
        return structured_signals(records, model)
