"""Operating conditions of a scenario (:mod:`fdi_repro.loop.scenarios`): the sensor-noise and
dither levels, the reference, the run length, reference steps, a load torque, the D/A
resolution, and the model the schemes are fitted on (``model=R*1.1:Km*0.9``: signatures learned
on a model whose parameters are off, the true loop unchanged).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from .._validate import check_positive
from .simulation import FAULT_PARAMETERS, LoopConfig

__all__ = ["Conditions"]


def _num(x: float) -> str:
    """Shortest spelling of ``x`` that reads back to the same float (``840``, ``1.2345678``)."""
    if x == int(x) and abs(x) < 1e15:
        return str(int(x))
    return repr(float(x))


def _model_factors(value: object) -> tuple[tuple[str, float], ...]:
    """The ``model`` condition as ``((parameter, factor), ...)``: known parameters, each once,
    factors > 0; ValueError naming ``model`` otherwise."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (tuple, list)):
        raise ValueError(f"model must be a tuple of (parameter, factor) pairs, got {value!r}")
    out = []
    for item in value:
        if not isinstance(item, (tuple, list)) or len(item) != 2:
            raise ValueError(f"model must be a tuple of (parameter, factor) pairs, got {item!r}")
        p, f = item
        if p not in FAULT_PARAMETERS:
            raise ValueError(f"model: unknown parameter {p!r}; choose from {FAULT_PARAMETERS}")
        out.append((str(p), check_positive(f, f"model factor of {p}")))
    names = [p for p, _ in out]
    if len(set(names)) != len(names):
        raise ValueError(f"model: a parameter given twice in {names}")
    return tuple(out)


@dataclass(frozen=True)
class Conditions:
    """Operating conditions of a scenario, relative to the base loop it is applied to.

    Parameters
    ----------
    noise, dither : float
        Scales (>= 0) of the sensor-noise and dither variances (1: the base's).
    reference : float or None
        Reference level (None: the base's).
    duration : float or None
        Run length [s] (None: the base's).
    reference_steps : tuple of (float, float)
        Reference steps ``(time [s], level)``
        (:attr:`~fdi_repro.loop.simulation.LoopConfig.reference_steps`).
    load : tuple of (float, float)
        Load torque levels ``(time [s], T_L [N m])``
        (:attr:`~fdi_repro.loop.simulation.LoopConfig.load_torque`).
    da_bits : int or None
        D/A resolution (None: ideal).
    model : tuple of (str, float)
        ``(parameter, factor)`` pairs of the *model* the schemes are fitted on: the base loop
        with these parameters multiplied (the true loop, hence the records, is unchanged;
        :meth:`model_loop`).  Empty: the schemes are fitted on the true loop.
    """

    noise: float = 1.0
    dither: float = 1.0
    reference: float | None = None
    duration: float | None = None
    reference_steps: tuple[tuple[float, float], ...] = ()
    load: tuple[tuple[float, float], ...] = ()
    da_bits: int | None = None
    model: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "model", _model_factors(self.model))
        for name in ("noise", "dither"):
            object.__setattr__(
                self, name, check_positive(getattr(self, name), name, allow_zero=True)
            )
        if self.duration is not None:
            object.__setattr__(self, "duration", check_positive(self.duration, "duration"))
        # the loop's own validation, on a throw-away configuration (names the field)
        probe = LoopConfig(
            reference=0.5 if self.reference is None else self.reference,
            reference_steps=self.reference_steps,
            load_torque=self.load,
            da_bits=self.da_bits,
        )
        if self.reference is not None:
            object.__setattr__(self, "reference", probe.reference)
        object.__setattr__(self, "reference_steps", probe.reference_steps)
        object.__setattr__(self, "load", probe.load_torque)
        object.__setattr__(self, "da_bits", probe.da_bits)

    @property
    def specs(self) -> tuple[str, ...]:
        """The canonical spelling of each condition that differs from the base, in the
        grammar's order."""
        out = [
            f"{n}*{_num(v)}" for n, v in (("noise", self.noise), ("dither", self.dither)) if v != 1
        ]
        if self.reference is not None:
            out.append(f"reference={_num(self.reference)}")
        out += [f"reference={_num(v)}@{_num(t)}" for t, v in self.reference_steps]
        out += [f"load={_num(v)}" + (f"@{_num(t)}" if t else "") for t, v in self.load]
        if self.da_bits is not None:
            out.append(f"da_bits={self.da_bits}")
        if self.model:
            out.append("model=" + ":".join(f"{p}*{_num(f)}" for p, f in self.model))
        if self.duration is not None:
            out.append(f"duration={_num(self.duration)}")
        return tuple(out)

    def model_loop(self, base: LoopConfig) -> LoopConfig:
        """The loop the schemes are fitted on: ``base`` (its nominal part) with the
        :attr:`model` factors applied in order (``base.nominal()`` when there are none)."""
        out = base.nominal()
        for p, f in self.model:
            if p not in out.fault_parameters:
                raise ValueError(
                    f"model: unknown parameter {p!r}; choose from {out.fault_parameters}"
                )
            out = out.scaled(p, f)
        return out

    def apply(self, base: LoopConfig) -> LoopConfig:
        """``base`` under these conditions (``base`` itself when they are the defaults); the
        :attr:`model` condition does not change the loop (:meth:`model_loop`)."""
        if replace(self, model=()) == Conditions():
            return base
        return replace(
            base,
            noise_var=base.noise_var * self.noise,
            dither_var=base.dither_var * self.dither,
            reference=base.reference if self.reference is None else self.reference,
            duration=base.duration if self.duration is None else self.duration,
            reference_steps=self.reference_steps or base.reference_steps,
            load_torque=self.load or base.load_torque,
            da_bits=base.da_bits if self.da_bits is None else self.da_bits,
        )
