"""How the influence matrix ``Omega`` of eq. (10) is obtained: the readings of paper II.E as
:class:`InfluenceSpec` objects, by name in :data:`INFLUENCE_READINGS`.

:mod:`fdi_repro.isolate.influence` computes the matrix of a reading; this module only names the
readings (no numerical library behind it), so that the command line lists them without
importing the simulation.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from .._validate import check_positive

__all__ = [
    "INFLUENCE_METHODS",
    "FAULT_FACTOR",
    "InfluenceSpec",
    "INFLUENCE_READINGS",
    "influence_spec",
]

#: Methods of :class:`InfluenceSpec`.
INFLUENCE_METHODS = ("central", "secant", "asymptotic", "rls-steady")

#: The factor value that stands for "each experiment's own fault size".
FAULT_FACTOR = "fault"


@dataclass(frozen=True)
class InfluenceSpec:
    """How the influence matrix ``Omega`` of eq. (10) is obtained (one reading of II.E).

    Parameters
    ----------
    method : {"central", "secant", "asymptotic", "rls-steady"}
        ``"central"``: central differences of batch-LS fits of simulated records (eq. (9) by
        simulation); ``"secant"``: the chord from the nominal fit to the fit at ``factor``;
        ``"asymptotic"``: central differences of the exact LS limit of the linear loop
        (:func:`~fdi_repro.isolate.influence.asymptotic_theta`); ``"rls-steady"``: the chord
        between the RLS's nominal and post-fault steady states
        (:func:`~fdi_repro.isolate.influence.rls_steady_influence`).
    step : float or None
        Relative step ``h`` of the central differences (``0 < h < 1``); None = the method's
        default (0.1 for ``"central"``, 1e-4 for ``"asymptotic"``, whose map is exact).
    factor : float, "fault" or None
        Fault factor of a chord (``"secant"``, ``"rls-steady"``), e.g. 1.5; ``"fault"`` = the
        factor of the experiment being diagnosed (an oracle reading: resolve it with
        :meth:`for_fault`).  None for the derivative methods.
    """

    method: str = "central"
    step: float | None = None
    factor: float | str | None = None

    def __post_init__(self) -> None:
        if self.method not in INFLUENCE_METHODS:
            raise ValueError(f"method must be one of {INFLUENCE_METHODS}, got {self.method!r}")
        chord = self.method in ("secant", "rls-steady")
        if chord:
            if self.step is not None:
                raise ValueError(f"step applies to the derivative methods, not {self.method!r}")
            if self.factor is None:
                raise ValueError(f"factor is required for method {self.method!r}")
            if self.factor != FAULT_FACTOR:
                f = check_positive(self.factor, "factor")
                if f == 1.0:
                    raise ValueError("factor must differ from 1")
                object.__setattr__(self, "factor", f)
        else:
            if self.factor is not None:
                raise ValueError(f"factor applies to the chord methods, not {self.method!r}")
            if self.step is not None:
                h = check_positive(self.step, "step")
                if h >= 1:
                    raise ValueError(f"step must be in (0, 1), got {self.step!r}")
                object.__setattr__(self, "step", h)

    @property
    def h(self) -> float | None:
        """The central-difference step in force (None for the chords)."""
        if self.method in ("secant", "rls-steady"):
            return None
        if self.step is not None:
            return self.step
        return 0.1 if self.method == "central" else 1e-4

    @property
    def depends_on_fault(self) -> bool:
        """Whether the matrix is that of the diagnosed fault's own size (an oracle reading)."""
        return self.factor == FAULT_FACTOR

    def for_fault(self, factor: float) -> InfluenceSpec:
        """This reading for an experiment whose fault has ``factor`` (itself if it does not
        depend on the fault)."""
        return replace(self, factor=factor) if self.depends_on_fault else self

    @property
    def label(self) -> str:
        """Name of the reading: its key in :data:`INFLUENCE_READINGS`, else a spelled-out form."""
        for name, spec in INFLUENCE_READINGS.items():
            if spec == self:
                return name
        if self.factor is not None:
            f = self.factor if isinstance(self.factor, str) else f"{self.factor:g}"
            return f"{self.method} x{f}"
        return f"{self.method} h={self.h:g}"


#: The named readings of "how Omega is obtained" (the values of the readings search; the first
#: three names are those :func:`fdi_repro.studies.experiments.setup` has always accepted).
INFLUENCE_READINGS = {
    "central": InfluenceSpec("central"),
    "secant-1.5": InfluenceSpec("secant", factor=1.5),
    "secant-0.5": InfluenceSpec("secant", factor=0.5),
    "central-0.05": InfluenceSpec("central", step=0.05),
    "central-0.25": InfluenceSpec("central", step=0.25),
    "secant-fault": InfluenceSpec("secant", factor=FAULT_FACTOR),
    "asymptotic": InfluenceSpec("asymptotic"),
    "rls-steady-1.5": InfluenceSpec("rls-steady", factor=1.5),
    "rls-steady-0.5": InfluenceSpec("rls-steady", factor=0.5),
    "rls-steady-fault": InfluenceSpec("rls-steady", factor=FAULT_FACTOR),
}


def influence_spec(spec) -> InfluenceSpec:
    """An :class:`InfluenceSpec` from itself or from a name of :data:`INFLUENCE_READINGS`."""
    if isinstance(spec, InfluenceSpec):
        return spec
    if isinstance(spec, str) and spec in INFLUENCE_READINGS:
        return INFLUENCE_READINGS[spec]
    raise ValueError(
        f"influence must be an InfluenceSpec or one of {tuple(INFLUENCE_READINGS)}, got {spec!r}"
    )
