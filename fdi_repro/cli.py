"""The ``fdi-repro`` command.

``fdi-repro reproduce [--out DIR] [--seed N] [--delay D] [--threshold MODE] [--influence KIND]``
runs the paper's experiments with the embedded defaults and writes ``results.json``,
``fig1.png`` ... ``fig5.png`` and ``comparison.md`` into ``DIR``.

``fdi-repro montecarlo --runs N --out DIR [--scenarios ... | --suite FILE] [--workers W]`` runs
the Monte Carlo evaluation of the "Beyond the paper" chapter (the scenario grammar:
``fdi-repro montecarlo --help``, :mod:`fdi_repro.loop.scenarios`).

``fdi-repro readings --seeds N --out DIR [--axes AXIS[=V1,V2] ...] [--resume]`` searches the
readings of the paper (:mod:`fdi_repro.studies.readings`) and writes ``readings.csv``,
``readings.json``, ``heatmap.png`` and ``marginals.png`` into ``DIR``.

Exit status: 0 on success; 2 when the command line is wrong (an option's value, an ``--out``
that cannot be written, a ``--resume`` checkpoint of another search, a Monte Carlo whose
per-run table would not fit in memory), checked before any work; 1 when the work fails (a file
that cannot be read or written, a corrupt checkpoint, memory); 130 when interrupted (Ctrl-C).
Errors are one line on standard error (no traceback).

``--help``, ``--version`` and the argument errors of ``reproduce`` and ``readings`` answer
without importing the numerical stack (python-control, numba, scipy, matplotlib): the parser
reads its choices from modules of pure constants and the commands import the rest when they
run (``montecarlo`` parses its scenarios with :mod:`fdi_repro.loop.scenarios`, which imports
the simulation).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .clichecks import (
    EXIT_INTERRUPTED,
    Failure,
    available_memory,
    check_table_fits,
    message,
    read_checkpoint,
    work,
    writable,
)
from .clihelp import SCENARIO_HELP, axes_help

__all__ = ["main", "build_parser"]

DEFAULT_OUT = "fdi-repro-output"


class _OneLineParser(argparse.ArgumentParser):
    """argparse with one-line errors (usage stays available with --help)."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def _say(msg: str) -> None:
    print(msg, flush=True)


def _version() -> str:
    """The installed distribution's version (``unknown`` when run from a bare checkout)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("fdi-repro")
    except PackageNotFoundError:
        return "unknown (not installed)"


class _VersionAction(argparse.Action):
    """``--version``: the distribution's version, read from its metadata only when asked."""

    def __init__(
        self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None
    ):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog} {_version()}")  # on standard output, as argparse's own
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    # Modules of constants only: --help and argument errors must not import the numerical stack.
    from .isolate.influencespec import INFLUENCE_READINGS
    from .schemes.paper.config import THRESHOLDS
    from .studies.seeds import DEFAULT_SEED

    p = _OneLineParser(prog="fdi-repro", description=__doc__.split("\n\n")[0])
    p.add_argument("--version", action=_VersionAction, help="show the version and exit")
    sub = p.add_subparsers(dest="command", parser_class=_OneLineParser)
    r = sub.add_parser(
        "reproduce",
        help="run the paper's experiments and write results, figures and the comparison table",
    )
    r.add_argument("--out", default=DEFAULT_OUT, help=f"output folder (default: {DEFAULT_OUT})")
    r.add_argument(
        "--seed",
        type=int,
        default=DEFAULT_SEED,
        help=f"seed of the F1a/F1b runs (default: {DEFAULT_SEED})",
    )
    r.add_argument(
        "--delay",
        type=int,
        default=None,
        help="loop transport delay d in samples (default: 5, see the loop-delay study)",
    )
    r.add_argument(
        "--threshold",
        choices=THRESHOLDS,
        default="paper",
        help="detection limit (default: paper = eq. 7 with F = 12.97, gain 1.2)",
    )
    r.add_argument(
        "--influence",
        choices=[k for k, v in INFLUENCE_READINGS.items() if not v.depends_on_fault],
        default="central",
        help="influence vectors used on-line (default: central)",
    )
    r.add_argument(
        "--training",
        choices=("separate", "same-run"),
        default="separate",
        help="nominal PCA samples: a separate fault-free run, or the nominal region "
        "of the diagnosed runs (default: separate)",
    )
    r.add_argument(
        "--scheme",
        choices=("paper", "structured"),
        default="paper",
        help="diagnosis scheme: the paper's (default), or the structured scheme of "
        "the chapter 'A diagnosis that works' (writes its own results and figures)",
    )
    r.add_argument("--quiet", action="store_true", help="no progress bar or progress messages")
    m = sub.add_parser(
        "montecarlo",
        help="Monte Carlo evaluation of the diagnosis scheme",
        epilog=SCENARIO_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _montecarlo_arguments(m)
    g = sub.add_parser(
        "readings",
        help="search the readings of the paper over many seeds",
        epilog=axes_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    g.add_argument(
        "--seeds",
        type=int,
        default=50,
        help="seeds per reading (default 50; the seeds are 0 .. N-1)",
    )
    g.add_argument(
        "--out",
        default="fdi-repro-output/readings",
        help="output directory (readings.csv, readings.json, PNG plots)",
    )
    g.add_argument(
        "--axes",
        nargs="+",
        default=None,
        metavar="AXIS[=V1,V2]",
        help="axes to search, each with all its values or the values given "
        "(default: every axis; the others stay at their default; the axes are listed below)",
    )
    g.add_argument(
        "--max-factorial",
        type=int,
        default=8000,
        help="largest factorial stage (default 8000 readings)",
    )
    g.add_argument(
        "--validation-seeds",
        type=int,
        default=None,
        help="fresh seeds for the finalists (default max(100, --seeds); 0: none)",
    )
    g.add_argument(
        "--resume",
        action="store_true",
        help="reuse the readings completed by an interrupted search in --out",
    )
    g.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def _axes_argument(values) -> dict | None:
    """``["influence", "delay=4,5"]`` -> ``{"influence": None, "delay": ("4", "5")}``."""
    if values is None:
        return None
    out: dict = {}
    for item in (v for v in values if v.strip()):
        name, eq, vals = item.partition("=")
        name = name.strip()
        if name in out:
            raise ValueError(f"--axes: {name} given twice")
        out[name] = tuple(v.strip() for v in vals.split(",") if v.strip()) if eq else None
        if eq and not out[name]:
            raise ValueError(f"--axes: {name}= needs at least one value")
    return out


def _readings(args: argparse.Namespace) -> int:
    os.environ.setdefault("MPLBACKEND", "Agg")
    import json

    from ._validate import check_int
    from .studies.readingaxes import AXES, check_axes
    from .studies.seeds import VALIDATION_SEED0

    n = check_int(args.seeds, "--seeds", minimum=1)
    mf = check_int(args.max_factorial, "--max-factorial", minimum=1)
    axes = _axes_argument(args.axes)
    if axes is not None:
        try:
            axes = check_axes(
                {k: (AXES[k].keys if v is None else v) if k in AXES else v for k, v in axes.items()}
            )
        except ValueError as exc:
            raise ValueError(f"--{exc}") from None
    seeds = list(range(n))
    if args.validation_seeds is None:
        vseeds = None
    else:
        nv = check_int(args.validation_seeds, "--validation-seeds", minimum=0)
        vseeds = [VALIDATION_SEED0 + i for i in range(nv)]
    out = writable(args.out)
    ck = out / "readings-checkpoint.json"
    meta = {"seeds": seeds, "validation_seeds": vseeds, "axes": axes, "max_factorial": mf}
    done = None
    if args.resume:
        done = read_checkpoint(ck, json.loads(json.dumps(meta)))
        if done is None:
            _say(f"fdi-repro: no checkpoint in {out}: the search starts afresh")
        else:
            _say(
                f"fdi-repro: resuming: {len(done.get('results', {}))} readings and "
                f"{len(done.get('validation', {}))} validations already done"
            )

    from .figures.readings import write_outputs
    from .studies.outputs import write_json
    from .studies.readingsearch import search

    def checkpoint(state):
        write_json(ck, {"meta": meta} | state)

    try:
        with work():
            res = search(
                seeds,
                axes,
                max_factorial=mf,
                validation_seeds=vseeds,
                done=done,
                progress=not args.quiet,
                checkpoint=checkpoint,
            )
            paths = write_outputs(res, out, plots=not args.no_plots)
    except KeyboardInterrupt:
        if ck.exists():
            print(
                f"fdi-repro: the readings completed are saved in {ck}; the same command with "
                "--resume goes on from them",
                file=sys.stderr,
            )
        raise
    best = res.best("any")
    if best is None:  # an empty search has no best reading
        raise Failure("no reading was evaluated (every reading was already done?)")
    dflt = res.default_candidate()
    _say(
        f"{len(res.results)} readings x {len(seeds)} seeds in {res.runtime_s:.1f} s; best "
        f"reading ({best.n_holding} paper claims on >= 80 % of seeds): {best.reading.label}"
    )
    _say(f"default candidate ({dflt.n_holding} claims): {dflt.reading.label}")
    _say("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0


def _montecarlo_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of ``fdi-repro montecarlo``."""
    from .schemes.variants import VARIANTS
    from .studies.seeds import DEFAULT_SEED

    parser.add_argument("--runs", type=int, default=1000, help="runs per scenario (default 1000)")
    parser.add_argument(
        "--out",
        default="fdi-repro-output/montecarlo",
        help="output directory (runs.csv, summary.json, PNG plots)",
    )
    which = parser.add_mutually_exclusive_group()
    which.add_argument(
        "--scenarios",
        nargs="+",
        default=None,
        metavar="SCENARIO",
        help="scenarios in the grammar below, e.g. R*1.5 'Kp*0.75@840~300' 'nominal,noise*3' "
        "(default: nominal, R and Kp at x0.5 ... x1.5, J*1.5, sensor_gain*0.9)",
    )
    which.add_argument(
        "--suite",
        default=None,
        metavar="FILE",
        help="a TOML suite of scenarios (see below; e.g. suites/example.toml); its seed is "
        "the base seed unless --seed is given",
    )
    parser.add_argument(
        "--variants",
        nargs="+",
        default=None,
        metavar="VARIANT",
        help=f"subset of {', '.join(VARIANTS)} (default all)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        help="processes (default 1: the kernels already use every core; 2 on 2 cores also "
        "runs the Python-level parts in parallel, about 20 %% faster at twice the memory)",
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        help=f"base seed (default: the suite's, else {DEFAULT_SEED})",
    )
    parser.add_argument(
        "--chunk-size",
        type=int,
        default=250,
        help="runs per chunk (peak memory ~ 1 MB per run of a chunk; default 250)",
    )
    parser.add_argument(
        "--roc-window",
        type=float,
        default=120.0,
        help="ROC detection window after the fault [s] (default 120)",
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def _split(values):
    if values is None:
        return None
    out = []
    for v in values:
        out += [x for x in str(v).split(",") if x.strip()]
    return out


def _montecarlo(args: argparse.Namespace) -> int:
    os.environ.setdefault("MPLBACKEND", "Agg")
    from ._validate import check_int, check_positive
    from .figures.montecarlo import write_outputs
    from .loop.scenarios import DEFAULT_SCENARIOS, check_scenarios
    from .loop.suites import read_suite
    from .schemes.variants import DEFAULT_VARIANTS, check_variants
    from .studies.experiments import DEFAULT_SEED
    from .studies.montecarlo import build_plan, run_montecarlo
    from .studies.summary import headline

    runs = check_int(args.runs, "--runs", minimum=1)
    workers = check_int(args.workers, "--workers", minimum=1)
    chunk = check_int(args.chunk_size, "--chunk-size", minimum=1)
    suite = None if args.suite is None else read_suite(args.suite)
    if args.seed is not None:
        seed = check_int(args.seed, "--seed", minimum=0)
    else:
        seed = DEFAULT_SEED if suite is None or suite.seed is None else suite.seed
    var = _split(args.variants)
    # one scenario per argument: a comma inside one introduces its conditions
    if suite is not None:
        scen = suite.scenarios
    else:
        scen = DEFAULT_SCENARIOS if args.scenarios is None else check_scenarios(args.scenarios)
    var = DEFAULT_VARIANTS if var is None else check_variants(var)
    roc_window = check_positive(args.roc_window, "--roc-window")
    check_table_fits(runs, len(scen), len(var), available_memory())
    out = writable(args.out)
    with work():
        plan = build_plan(scen, var, roc=True, roc_window=roc_window)
        res = run_montecarlo(
            runs, seed=seed, workers=workers, chunk_size=chunk, plan=plan, progress=not args.quiet
        )
        paths = write_outputs(res, out, plots=not args.no_plots)
    print(headline(paths["summary"]))
    print(
        f"{runs * len(plan.scenarios)} runs in {res.elapsed_s:.1f} s; wrote "
        + ", ".join(str(p) for k, p in paths.items() if k != "summary")
    )
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    # Saving PNGs needs no screen; choose the file backend unless the caller chose one.
    os.environ.setdefault("MPLBACKEND", "Agg")
    from ._validate import check_int

    # the checks that need no simulation first: a wrong option answers at once
    check_int(args.seed, "--seed", minimum=0)
    if args.delay is not None:
        check_int(args.delay, "--delay", minimum=0)
    writable(args.out)
    from .loop.simulation import LoopConfig
    from .schemes.paper.config import DiagnosisConfig

    try:
        loop = LoopConfig() if args.delay is None else LoopConfig(delay=args.delay)
    except ValueError as exc:
        raise ValueError(f"--{exc}") from None
    if args.scheme == "structured":
        return _reproduce_structured(args, loop)
    diag = DiagnosisConfig(threshold=args.threshold, training=args.training)
    return _reproduce_paper(args, loop, diag)


def _steps(names: list[str], quiet: bool):
    """A progress bar over named steps (tqdm, on standard error; none with ``--quiet`` or when
    standard error is not a terminal)."""
    from tqdm.auto import tqdm

    return tqdm(total=len(names), desc=names[0], unit="step", disable=True if quiet else None)


def _reproduce_paper(args: argparse.Namespace, loop, diag) -> int:
    """``reproduce`` with the paper's scheme: results, comparison table and figures 1-5, each
    file written atomically."""
    from . import figures
    from .loop.scenarios import fault_label
    from .studies.outputs import atomic_path, write_text
    from .studies.results import comparison_markdown, dumps, reproduce

    out = Path(args.out)
    t0 = time.perf_counter()
    if not args.quiet:
        _say(
            f"fdi-repro: reproducing with seed {args.seed}, loop delay d = {loop.delay}, "
            f"threshold '{args.threshold}', influence '{args.influence}'"
        )
    # each figure from the diagnosis result of F1a (run 0) and F1b (run 1)
    drawings: list[tuple[str, Callable[[Any], Any]]] = [
        ("fig1.png", lambda res: figures.fig1_block_diagram()),
        ("fig2.png", lambda res: figures.fig2(res, 0)),
        ("fig3.png", lambda res: figures.fig3(res, 1)),
        ("fig4.png", lambda res: figures.fig4_scores(res, 1)),
        ("fig5.png", lambda res: figures.fig5_influence(res, 1)),
    ]
    names = ["off-line model, F1a and F1b (and the status seeds)", "results"]
    names += [name for name, _ in drawings]
    bar = _steps(names, args.quiet)
    try:
        with work():
            rep = reproduce(args.seed, loop, diag, args.influence)
            bar.update()
            bar.set_description(names[1])
            write_text(out / "results.json", dumps(rep))
            write_text(out / "comparison.md", comparison_markdown(rep))
            bar.update()
            for i, (name, draw) in enumerate(drawings):
                bar.set_description(names[2 + i])
                with atomic_path(out / name) as tmp:
                    figures.save(draw(rep.result), tmp)
                bar.update()
    finally:
        bar.close()
    for name, sm in rep.summaries.items():
        iso = fault_label(sm.isolated_parameter, sm.isolated_sign or 0)
        dd = "undetected" if sm.detection_delay_s is None else f"{sm.detection_delay_s:.1f} s"
        _say(f"  {name}: detection delay {dd}, isolated {iso}")
    _say(
        f"fdi-repro: done in {time.perf_counter() - t0:.1f} s; wrote results.json, "
        f"comparison.md, fig1.png ... fig5.png in {out}/"
    )
    return 0


def _reproduce_structured(args: argparse.Namespace, loop) -> int:
    """``reproduce --scheme structured``: the paper's two faults diagnosed by the structured
    scheme, beside the paper's reported numbers."""
    from .figures.schemes import fig_structured
    from .loop.simulation import simulate
    from .schemes.structured import fit_structured, run_structured, structured_signals
    from .studies.experiments import PAPER, experiment_config
    from .studies.metrics import run_metrics
    from .studies.outputs import write_json, write_text

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    _say(
        f"fdi-repro: F1a and F1b with the structured scheme, seed {args.seed}, "
        f"loop delay d = {loop.delay}"
    )
    model = fit_structured(simulate(loop.nominal(), [20051]), loop.nominal())
    cfgs = [experiment_config(n, loop) for n in ("F1a", "F1b")]
    rec = simulate(cfgs, [args.seed, args.seed])
    res = run_structured(rec, model)
    sig = structured_signals(rec, model)
    kf = np.array([c.fault_step(c.faults[0]) for c in cfgs])
    m = run_metrics(
        res.onset,
        res.fd,
        kf,
        int(round(model.config.arm / rec.Ts)),
        rec.Ts,
        model.names,
        np.array([1, -1]),
        np.array([0.5, -0.5]),
        fi=res.fi,
        magnitude_tail=res.magnitude[:, -int(round(30.0 / rec.Ts)) :],
    )
    runs = {}
    lines = [
        "# The paper's faults diagnosed by the structured scheme "
        f"(seed {args.seed}, loop delay d = {loop.delay})",
        "",
        "| fault | quantity | paper (its own scheme) | structured scheme |",
        "|---|---|---|---|",
    ]
    for j, name in enumerate(("F1a", "F1b")):
        d = {k: (v[j].item() if hasattr(v[j], "item") else v[j]) for k, v in m.items()}
        runs[name] = d
        p = PAPER[name]
        want = "R+" if name == "F1a" else "R-"
        lines += [
            f"| {name} | detection delay | {p['detection_delay_s']:g} s | "
            f"{d['detection_delay_s']:.1f} s |",
            f"| {name} | isolated (120 s after detection) | {want}, within 1 s | "
            f"{d['label_120s']} |",
            f"| {name} | time from the fault to a held correct isolation | – | "
            + (
                "never"
                if not np.isfinite(d["held_isolation_s"])
                else f"{d['held_isolation_s']:.1f} s"
            )
            + " |",
            f"| {name} | estimated magnitude | "
            + (f"about {p['fault_magnitude']:g}" if "fault_magnitude" in p else "–")
            + f" (true {p['true_magnitude']:g}) | {d['magnitude']:+.3f} |",
        ]
        fig_structured(
            rec,
            res,
            sig,
            run=j,
            title=f"{name} diagnosed by the structured scheme",
            path=out / f"fig{2 + j}_structured.png",
            window=(780.0, 960.0),
        )
    write_json(
        out / "results_structured.json",
        {
            "seed": args.seed,
            "loop_delay_samples": loop.delay,
            "runs": runs,
            "cusum_threshold": model.config.threshold,
            "decision_delay_samples": model.decision_delay,
        },
    )
    write_text(out / "comparison_structured.md", "\n".join(lines) + "\n")
    for name, d in runs.items():
        _say(
            f"  {name}: detection delay {d['detection_delay_s']:.1f} s, "
            f"isolated {d['label_120s']} 120 s after detection"
        )
    _say(f"fdi-repro: done in {time.perf_counter() - t0:.1f} s; outputs in {out}/")
    return 0


#: The commands: name -> the function that runs it (returns the exit status).
_COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "reproduce": _reproduce,
    "montecarlo": _montecarlo,
    "readings": _readings,
}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``fdi-repro`` console script; returns the exit status (see the
    module notes)."""
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 0
        return _COMMANDS[args.command](args)
    except KeyboardInterrupt:
        print("fdi-repro: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (Failure, OSError, MemoryError) as exc:
        print(f"fdi-repro: error: {message(exc)}", file=sys.stderr)
        return 1
    except ValueError as exc:
        print(f"fdi-repro: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
