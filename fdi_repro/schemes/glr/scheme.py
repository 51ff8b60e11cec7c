"""The GLR scheme as a registry scheme (:class:`GLRScheme`, registered as ``glr``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from ...loop.record import SimRecord
from ...loop.simulation import LoopConfig
from ..base import SchemeResult
from .config import GLRConfig
from .model import GLRModel, fit_glr
from .schedule import run_glr

__all__ = ["GLRScheme"]


@dataclass(frozen=True)
class GLRScheme:
    """The GLR scheme (:mod:`fdi_repro.schemes.glr`) as a registry scheme.

    Parameters
    ----------
    name, description : str
    config : GLRConfig
    """

    name: str = "glr"
    description: str = (
        "self-normalised re-arming CUSUMs, isolation by continuous estimation of one physical "
        "parameter (switching transient kept) against a generic plant, 'unknown'"
    )
    config: GLRConfig = field(default_factory=GLRConfig)

    #: The scheme isolates.
    isolates: ClassVar[bool] = True
    #: No open-loop statistic for a ROC.
    statistic: ClassVar[str | None] = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.config, GLRConfig):
            raise ValueError(f"config must be a GLRConfig, got {type(self.config).__name__}")

    def fit(self, training: SimRecord, loop: LoopConfig) -> GLRModel:
        """:func:`~fdi_repro.schemes.glr.model.fit_glr` with this scheme's configuration."""
        return fit_glr(training, loop, self.config)

    def run(self, records: SimRecord, model: GLRModel) -> SchemeResult:
        """:func:`~fdi_repro.schemes.glr.schedule.run_glr` under this scheme's name."""
        out = run_glr(records, model, scheme=self.name)
        assert isinstance(out, SchemeResult)
        return out
