"""The live explorer: one diagnosed run of any single fault, and a verdict on its isolation.

:func:`explore` simulates the loop of paper Fig. 1 with one abrupt parametric fault (any
parameter of :data:`~fdi_repro.loop.simulation.FAULT_PARAMETERS`, any factor and time), diagnoses it
on-line (VFF-RLS, sliding-window PCA, influence-matrix isolation, Sec. II) and says in one
sentence whether the scheme isolated it (:class:`Verdict`).  The off-line part of the scheme
(nominal PCA model and influence matrix) depends only on the loop delay, the threshold mode and
the influence vectors; a :class:`SetupCache`, owned by the caller, keeps one per combination, so
that changing the fault or the seed re-runs only the on-line part.

:func:`build_panel` puts :func:`explore` behind ipywidgets controls that redraw the signals
figure of paper Figs. 2-3 (:func:`~fdi_repro.figures.signals.fig_signals`) and the verdict on every
change (the book's explorer chapter).  ipywidgets is imported only there: it comes with the
package's ``book`` extra.
"""

from __future__ import annotations

import html
import io
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from matplotlib.figure import Figure

from ._validate import check_choices, check_int, check_positive
from .figures.signals import fig_signals
from .loop.simulation import FAULT_PARAMETERS, LoopConfig
from .schemes.paper.config import THRESHOLDS, DiagnosisConfig, ThresholdMode
from .schemes.paper.diagnosis import DiagnosisResult
from .studies.experiments import (
    DEFAULT_SEED,
    FAULT_TIME,
    RunSummary,
    Setup,
    run_configs,
    setup,
    summarize,
)

__all__ = [
    "VERDICTS",
    "DEFAULT_INFLUENCE",
    "Verdict",
    "Exploration",
    "SetupCache",
    "explore",
    "verdict",
    "ExplorerPanel",
    "build_panel",
]

#: Possible :attr:`Verdict.status` values (see :func:`verdict` for the rule of each).
VERDICTS = (
    "isolated",
    "misisolated",
    "not isolated",
    "not detected",
    "not isolable",
    "no alarm",
    "false alarm",
)
#: The paper's influence vectors (Sec. IV.A): motor resistance and controller gain.
DEFAULT_INFLUENCE = ("R", "Kp")


def _label(parameter: str | None, sign: int | None) -> str:
    """``"R+"``, ``"Kp-"``, or ``"none"``: the notation of the book's Results chapter."""
    if parameter is None or not sign:
        return "none"
    return parameter + ("+" if sign > 0 else "-")


@dataclass(frozen=True)
class Verdict:
    """What the scheme concluded about one run, in words.

    Attributes
    ----------
    status : str
        One of :data:`VERDICTS`.
    expected : str
        The true fault as the isolation would name it (``"R+"``: ``R`` increased), or
        ``"none"`` for a fault-free run.
    isolated : str
        Parameter and sign isolated at the end of the run (``"none"`` if nothing is).
    text : str
        One sentence for a reader: the status, the detection delay and the isolation.
    """

    status: str
    expected: str
    isolated: str
    text: str


def verdict(
    summary: RunSummary, parameter: str | None, factor: float, influence: tuple[str, ...]
) -> Verdict:
    """The verdict on one run from its summary (:func:`~fdi_repro.studies.experiments.summarize`).

    The rules, in order:

    * fault-free run (``parameter`` None): ``"no alarm"``, or ``"false alarm"`` if the
      detector fired at least once;
    * ``"not detected"``: no detection onset at or after the fault;
    * ``"not isolable"``: detected, but ``parameter`` has no influence vector, so the isolation
      can only name another parameter;
    * ``"isolated"``: the parameter and sign isolated at the end of the run are the fault's
      (the criterion of the book's seed tables); ``"not isolated"``: nothing is isolated at the
      end of the run (the detection did not last); else ``"misisolated"``.

    Parameters
    ----------
    summary : RunSummary
    parameter : str or None
        Faulty parameter (None: fault-free run).
    factor : float
        Fault factor (new value / nominal value).
    influence : tuple of str
        Parameters with an influence vector, in the order of the influence matrix.
    """
    isolated = _label(summary.isolated_parameter, summary.isolated_sign)
    if parameter is None:
        n = summary.false_alarms_before_fault
        if n == 0:
            return Verdict("no alarm", "none", isolated, "No fault, and no alarm.")
        return Verdict(
            "false alarm",
            "none",
            isolated,
            f"No fault, but {n} false alarm{'s' if n > 1 else ''} "
            f"(isolated at the end: {isolated}).",
        )
    expected = _label(parameter, 1 if factor > 1 else -1)
    fa = summary.false_alarms_before_fault
    before = f" ({fa} false alarm{'s' if fa > 1 else ''} before the fault)" if fa else ""
    delay = summary.detection_delay_s
    if delay is None:
        return Verdict(
            "not detected", expected, isolated, f"Fault {expected} not detected{before}."
        )
    detected = f"Fault {expected} detected after {delay:.1f} s{before}"
    if parameter not in influence:
        return Verdict(
            "not isolable",
            expected,
            isolated,
            f"{detected}; {parameter} has no influence vector, so it cannot be "
            f"isolated (isolated at the end: {isolated}).",
        )
    share = summary.correct_fraction or 0.0
    first = summary.isolation_after_detection_s
    first_txt = "never" if first is None else f"first {first:.1f} s after the detection"
    detail = f"{expected} named on {100 * share:.0f}\u00a0% of the detected samples, {first_txt}"
    if isolated == expected:
        return Verdict(
            "isolated",
            expected,
            isolated,
            f"{detected} and isolated: {expected} at the end of the run ({detail}).",
        )
    if isolated == "none":
        return Verdict(
            "not isolated",
            expected,
            isolated,
            f"{detected}, but nothing is isolated at the end of the run ({detail}).",
        )
    return Verdict(
        "misisolated",
        expected,
        isolated,
        f"{detected} but misisolated: {isolated} at the end of the run ({detail}).",
    )


@dataclass(frozen=True, eq=False)
class Exploration:
    """One explored run: its inputs, the diagnosis and the verdict.

    Attributes
    ----------
    parameter : str or None
        Faulty parameter (None: fault-free run).
    factor : float
        New value / nominal value of ``parameter``.
    fault_time : float
        Fault time [s].
    seed : int
        Seed of the run's dither and sensor noise.
    setup : Setup
        The off-line model the run was diagnosed with (loop delay, threshold, influence).
    result : DiagnosisResult
        The diagnosis signals of the single run (run 0).
    summary : RunSummary
    verdict : Verdict
    """

    parameter: str | None
    factor: float
    fault_time: float
    seed: int
    setup: Setup
    result: DiagnosisResult
    summary: RunSummary
    verdict: Verdict


class SetupCache:
    """Off-line setups (nominal PCA model, influence matrix), one per (delay, threshold, influence).

    A setup does not depend on the fault or on the run's seed (the nominal model is trained on
    a fault-free run with ``DiagnosisConfig.training_seed``), so it is built once per key and
    reused.  The cache holds every key it has seen; the explorer's controls span a few dozen.
    """

    def __init__(self) -> None:
        self._setups: dict[tuple[int, ThresholdMode, tuple[str, ...]], Setup] = {}

    def __len__(self) -> int:
        return len(self._setups)

    def get(self, delay: int, threshold: ThresholdMode, influence: Sequence[str]) -> Setup:
        """The setup of loop delay ``delay``, threshold mode ``threshold`` and these vectors."""
        key = (delay, threshold, tuple(influence))
        if key not in self._setups:
            self._setups[key] = setup(
                LoopConfig(delay=delay), DiagnosisConfig(threshold=threshold), parameters=key[2]
            )
        return self._setups[key]


def explore(
    parameter: str | None = "R",
    factor: float = 1.5,
    fault_time: float = FAULT_TIME,
    seed: int = DEFAULT_SEED,
    delay: int = LoopConfig().delay,
    threshold: ThresholdMode = "paper",
    influence: Sequence[str] | str = DEFAULT_INFLUENCE,
    *,
    cache: SetupCache | None = None,
) -> Exploration:
    """Simulate and diagnose one run with one abrupt fault, and give the verdict on it.

    The defaults are the paper's fault F1a (``R -> 1.5 R`` at 840 s, Sec. III.C) with the
    book's default seed and off-line model; ``parameter="R", factor=0.5`` is F1b.

    Parameters
    ----------
    parameter : str or None
        Faulty parameter, one of :data:`~fdi_repro.loop.simulation.FAULT_PARAMETERS`; None for a
        fault-free run (then ``factor`` and ``fault_time`` are not used).
    factor : float
        New value / nominal value: > 0 and not 1 (1.5: a 50 % increase).
    fault_time : float
        Fault time [s], inside the run: ``0 < fault_time < duration`` (1200 s).
    seed : int
        Seed (>= 0) of the run's dither and sensor noise.
    delay : int
        Loop transport delay [samples] (>= 0; the default 5 makes the paper's nk = 6).
    threshold : str
        Detection threshold mode, one of :data:`~fdi_repro.schemes.paper.config.THRESHOLDS`.
    influence : sequence of str
        Parameters with an influence vector (eq. 9), at least one, no repeats; the paper's are
        ``("R", "Kp")``.
    cache : SetupCache, optional
        Where to find or keep the off-line setup; without one it is built for this call only.

    Returns
    -------
    Exploration
        The diagnosis of the run, its summary and the verdict (:func:`verdict`).

    Raises
    ------
    ValueError
        If an argument is out of its range; the message names it.
    """
    if parameter is not None and parameter not in FAULT_PARAMETERS:
        raise ValueError(f"parameter must be None or one of {FAULT_PARAMETERS}, got {parameter!r}")
    factor = check_positive(factor, "factor")
    if parameter is not None and factor == 1.0:
        raise ValueError("factor must differ from 1 (for a fault-free run give parameter=None)")
    fault_time = check_positive(fault_time, "fault_time")
    loop = LoopConfig(delay=check_int(delay, "delay", minimum=0))
    if fault_time >= loop.duration:
        raise ValueError(
            f"fault_time must be inside the run (< {loop.duration:g} s), got {fault_time!r}"
        )
    seed = check_int(seed, "seed", minimum=0)
    if not isinstance(threshold, str) or threshold not in THRESHOLDS:
        raise ValueError(f"threshold must be one of {THRESHOLDS}, got {threshold!r}")
    influence = check_choices(influence, "influence", FAULT_PARAMETERS, "parameter")
    if cache is not None and not isinstance(cache, SetupCache):
        raise ValueError(f"cache must be a SetupCache or None, got {type(cache).__name__}")
    s = (cache if cache is not None else SetupCache()).get(loop.delay, threshold, influence)
    cfg = s.loop.nominal()
    if parameter is not None:
        cfg = cfg.with_fault(parameter, factor, fault_time)
    result = run_configs([cfg], [seed], s)
    summary = summarize(result, 0)
    return Exploration(
        parameter=parameter,
        factor=factor,
        fault_time=fault_time,
        seed=seed,
        setup=s,
        result=result,
        summary=summary,
        verdict=verdict(summary, parameter, factor, influence),
    )


# ----------------------------------------------------------------------------- the panel
#: Label of the "no fault" entry of the panel's parameter menu.
NO_FAULT = "(no fault)"


@dataclass(frozen=True, eq=False)
class ExplorerPanel:
    """The explorer's ipywidgets panel (display it in a notebook: it shows ``widget``).

    Attributes
    ----------
    widget : ipywidgets.VBox
        The whole panel: controls, verdict, figure.
    controls : dict of str -> ipywidgets.Widget
        One control per argument of :func:`explore` (``parameter``, ``factor``, ``fault_time``,
        ``seed``, ``delay``, ``threshold``, ``influence``).
    verdict : ipywidgets.HTML
        The verdict sentence (or the error message of an input out of range).
    figure : ipywidgets.Image
        The signals figure (paper Figs. 2-3) as a PNG.
    cache : SetupCache
        The off-line setups the panel has built.
    """

    widget: Any
    controls: dict[str, Any]
    verdict: Any
    figure: Any
    cache: SetupCache

    def _repr_mimebundle_(self, **kwargs: Any) -> dict[str, Any]:
        # The widget view for a live notebook; a short, stable text for anything else (a static
        # page, a PDF, nbval's comparison of outputs).
        bundle = dict(self.widget._repr_mimebundle_(**kwargs))
        bundle["text/plain"] = (
            "Explorer panel: run the notebook (Binder, Colab, Live Code) to use it."
        )
        return bundle


def _png(fig: Figure, dpi: int) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return buf.getvalue()


def build_panel(cache: SetupCache | None = None, *, dpi: int = 72) -> ExplorerPanel:
    """Controls for every argument of :func:`explore`, redrawing the figure and the verdict.

    The panel starts at :func:`explore`'s defaults (the paper's F1a) and runs it once.  Each
    change of a control re-runs :func:`explore` (the sliders only when released) and replaces
    the verdict and the signals figure (:func:`~fdi_repro.figures.signals.fig_signals`, the kind of
    paper Figs. 2-3); an input out of range shows its error message instead.

    Parameters
    ----------
    cache : SetupCache, optional
        Off-line setups to reuse (a new cache by default).
    dpi : int
        Resolution of the figure [dots per inch].

    Returns
    -------
    ExplorerPanel
    """
    import ipywidgets as w  # the book extra: only the panel needs it

    dpi = check_int(dpi, "dpi", minimum=10)
    cache = SetupCache() if cache is None else cache
    wide = {"style": {"description_width": "9em"}, "layout": w.Layout(width="24em")}
    controls = {
        "parameter": w.Dropdown(
            options=(NO_FAULT, *FAULT_PARAMETERS), value="R", description="fault parameter", **wide
        ),
        "factor": w.FloatSlider(
            value=1.5,
            min=0.1,
            max=3.0,
            step=0.05,
            description="factor",
            continuous_update=False,
            **wide,
        ),
        "fault_time": w.FloatSlider(
            value=FAULT_TIME,
            min=60.0,
            max=1140.0,
            step=10.0,
            description="fault time [s]",
            continuous_update=False,
            **wide,
        ),
        "seed": w.BoundedIntText(
            value=DEFAULT_SEED, min=0, max=2**31 - 1, description="seed", **wide
        ),
        "delay": w.IntSlider(
            value=LoopConfig().delay,
            min=0,
            max=8,
            description="loop delay",
            continuous_update=False,
            **wide,
        ),
        "threshold": w.Dropdown(options=THRESHOLDS, value="paper", description="threshold", **wide),
        "influence": w.SelectMultiple(
            options=FAULT_PARAMETERS,
            value=DEFAULT_INFLUENCE,
            rows=5,
            description="influence vectors",
            **wide,
        ),
    }
    verdict_box = w.HTML()
    figure = w.Image(format="png")

    def redraw(_change: object = None) -> None:
        values = {name: c.value for name, c in controls.items()}
        if values["parameter"] == NO_FAULT:
            values["parameter"] = None
        try:
            ex = explore(**values, cache=cache)
        except ValueError as exc:
            verdict_box.value = f"<b>Input out of range:</b> {html.escape(str(exc))}"
            return
        verdict_box.value = (
            f"<b>{html.escape(ex.verdict.status)}.</b> {html.escape(ex.verdict.text)}"
        )
        figure.value = _png(fig_signals(ex.result, 0), dpi)

    for c in controls.values():
        c.observe(redraw, names="value")
    redraw()
    left = w.VBox([controls[k] for k in ("parameter", "factor", "fault_time", "seed")])
    right = w.VBox([controls[k] for k in ("delay", "threshold", "influence")])
    widget = w.VBox([w.HBox([left, right]), verdict_box, figure])
    return ExplorerPanel(
        widget=widget, controls=controls, verdict=verdict_box, figure=figure, cache=cache
    )
