"""The ``fdi-repro`` command.

``fdi-repro reproduce [--out DIR] [--seed N] [--delay D] [--threshold MODE] [--influence KIND]``
runs the paper's experiments with the embedded defaults and writes ``results.json``,
``fig1.png`` ... ``fig5.png`` and ``comparison.md`` into ``DIR``.

``fdi-repro montecarlo --runs N --out DIR [--scenarios ...] [--variants ...] [--workers W]`` runs
the Monte Carlo evaluation of the "Beyond the paper" chapter with schemes of the registry
(:mod:`fdi_repro.schemes.registry`).

``--plugin MODULE`` (``montecarlo`` and ``reproduce``, repeatable) imports ``MODULE`` first: a
module that registers schemes (``fdi_repro.schemes.registry.register``) makes them available to
``--variants`` and ``--scheme`` (e.g. ``fdi-repro montecarlo --plugin my_schemes --variants paper
toy``; ``MODULE`` must be importable: on ``PYTHONPATH`` or installed).

``fdi-repro readings --seeds N --out DIR [--axes AXIS[=V1,V2] ...] [--resume]`` searches the
readings of the paper (:mod:`fdi_repro.studies.readings`) and writes ``readings.csv``,
``readings.json``, ``heatmap.png`` and ``marginals.png`` into ``DIR``.

Bad arguments exit with status 2 and a one-line message (no traceback).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["main", "build_parser"]

DEFAULT_OUT = "fdi-repro-output"


class _OneLineParser(argparse.ArgumentParser):
    """argparse with one-line errors (usage stays available with --help)."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def _say(msg: str) -> None:
    print(msg, flush=True)


def build_parser() -> argparse.ArgumentParser:
    from .isolate.influence import INFLUENCE_READINGS
    from .schemes.paper.config import THRESHOLDS
    from .studies.experiments import DEFAULT_SEED

    p = _OneLineParser(prog="fdi-repro", description=__doc__.split("\n\n")[0])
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
        default="paper",
        metavar="SCHEME",
        help="diagnosis scheme of the registry: the paper's (default: the full reproduction), "
        "or any other (e.g. structured, the scheme of the chapter 'A diagnosis that works'): "
        "F1a and F1b diagnosed by it, with its own results table",
    )
    _plugin_argument(r)
    m = sub.add_parser("montecarlo", help="Monte Carlo evaluation of the diagnosis scheme")
    _montecarlo_arguments(m)
    g = sub.add_parser("readings", help="search the readings of the paper over many seeds")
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
        "(default: every axis; the others stay at their default)",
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
    from .figures.readings import write_outputs
    from .studies.outputs import write_json
    from .studies.readings import AXES, check_axes
    from .studies.readingsearch import search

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
        vseeds = [10_000 + i for i in range(nv)]
    out = Path(args.out)
    ck = out / "readings-checkpoint.json"
    meta = {"seeds": seeds, "validation_seeds": vseeds, "axes": axes, "max_factorial": mf}
    done = None
    if args.resume and ck.exists():
        saved = json.loads(ck.read_text())
        if saved.get("meta") != json.loads(json.dumps(meta)):
            raise ValueError(
                f"--resume: {ck} is from a search with other --seeds, --axes, "
                "--max-factorial or --validation-seeds"
            )
        done = saved
        _say(
            f"fdi-repro: resuming: {len(saved.get('results', {}))} readings and "
            f"{len(saved.get('validation', {}))} validations already done"
        )

    def checkpoint(state):
        write_json(ck, {"meta": meta} | state)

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
    best = res.best("any")
    if best is None:  # an empty search has no best reading
        raise ValueError("no reading was evaluated (every reading was already done?)")
    dflt = res.default_candidate()
    _say(
        f"{len(res.results)} readings x {len(seeds)} seeds in {res.runtime_s:.1f} s; best "
        f"reading ({best.n_holding} paper claims on >= 80 % of seeds): {best.reading.label}"
    )
    _say(f"default candidate ({dflt.n_holding} claims): {dflt.reading.label}")
    _say("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0


def _plugin_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="MODULE",
        help="import MODULE first (it registers schemes; repeatable)",
    )


def _load_plugins(modules) -> None:
    from .schemes.registry import load_plugin

    for m in modules or ():
        try:
            load_plugin(m)
        except ValueError as exc:
            raise ValueError(f"--{exc}") from None


def _montecarlo_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of ``fdi-repro montecarlo``."""
    from .schemes.variants import DEFAULT_VARIANTS
    from .studies.experiments import DEFAULT_SEED

    parser.add_argument("--runs", type=int, default=1000, help="runs per scenario (default 1000)")
    parser.add_argument(
        "--out",
        default="fdi-repro-output/montecarlo",
        help="output directory (runs.csv, summary.json, PNG plots)",
    )
    parser.add_argument(
        "--scenarios",
        nargs="+",
        default=None,
        metavar="SCENARIO",
        help="'nominal' or PARAMETER*FACTOR, e.g. R*1.5 Kp*0.75 "
        "(default: nominal, R and Kp at x0.5 ... x1.5, J*1.5, sensor_gain*0.9)",
    )
    parser.add_argument(
        "--variants",
        nargs="+",
        default=None,
        metavar="VARIANT",
        help="schemes of the registry (default: "
        f"{', '.join(DEFAULT_VARIANTS)}; more with --plugin)",
    )
    _plugin_argument(parser)
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        help="processes (default 1: the kernels already use every core; 2 on 2 cores also "
        "runs the Python-level parts in parallel, about 20 %% faster at twice the memory)",
    )
    parser.add_argument(
        "--seed", type=int, default=DEFAULT_SEED, help=f"base seed (default {DEFAULT_SEED})"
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
    from .schemes.registry import resolve
    from .schemes.variants import DEFAULT_VARIANTS
    from .studies.montecarlo import build_plan, run_montecarlo
    from .studies.summary import headline

    _load_plugins(args.plugin)
    runs = check_int(args.runs, "--runs", minimum=1)
    workers = check_int(args.workers, "--workers", minimum=1)
    chunk = check_int(args.chunk_size, "--chunk-size", minimum=1)
    seed = check_int(args.seed, "--seed", minimum=0)
    scen = _split(args.scenarios)
    var = _split(args.variants)
    scen = DEFAULT_SCENARIOS if scen is None else check_scenarios(scen)
    var = resolve(DEFAULT_VARIANTS if var is None else var, "--variants")
    roc_window = check_positive(args.roc_window, "--roc-window")
    plan = build_plan(scen, var, roc=True, roc_window=roc_window)
    res = run_montecarlo(
        runs, seed=seed, workers=workers, chunk_size=chunk, plan=plan, progress=not args.quiet
    )
    paths = write_outputs(res, args.out, plots=not args.no_plots)
    print(headline(paths["summary"]))
    print(
        f"{runs * len(plan.scenarios)} runs in {res.elapsed_s:.1f} s; wrote "
        + ", ".join(str(p) for k, p in paths.items() if k != "summary")
    )
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    # Saving PNGs needs no screen; choose the file backend unless the caller chose one.
    os.environ.setdefault("MPLBACKEND", "Agg")
    from . import figures
    from .loop.scenarios import fault_label
    from .loop.simulation import LoopConfig
    from .schemes.paper.config import DiagnosisConfig
    from .schemes.registry import SCHEMES
    from .studies.outputs import write_text
    from .studies.results import comparison_markdown, dumps, reproduce

    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    loop = LoopConfig() if args.delay is None else LoopConfig(delay=args.delay)
    _load_plugins(args.plugin)
    if args.scheme not in SCHEMES:
        raise ValueError(f"--scheme: unknown scheme {args.scheme!r}; choose from {SCHEMES.names()}")
    if args.scheme != "paper":
        return _reproduce_scheme(args, loop, SCHEMES.get(args.scheme))
    diag = DiagnosisConfig(threshold=args.threshold, training=args.training)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    _say(
        f"fdi-repro: reproducing with seed {args.seed}, loop delay d = {loop.delay}, "
        f"threshold '{args.threshold}', influence '{args.influence}'"
    )
    _say("  off-line: nominal PCA model and influence matrix; on-line: F1a and F1b ...")
    rep = reproduce(args.seed, loop, diag, args.influence)
    write_text(out / "results.json", dumps(rep))
    write_text(out / "comparison.md", comparison_markdown(rep))
    _say(f"  wrote {out / 'results.json'} and {out / 'comparison.md'}")
    _say("  drawing figures 1-5 ...")
    res = rep.result
    figures.save(figures.fig1_block_diagram(), out / "fig1.png")
    figures.save(figures.fig2(res, 0), out / "fig2.png")
    figures.save(figures.fig3(res, 1), out / "fig3.png")
    figures.save(figures.fig4_scores(res, 1), out / "fig4.png")
    figures.save(figures.fig5_influence(res, 1), out / "fig5.png")
    for name, sm in rep.summaries.items():
        iso = fault_label(sm.isolated_parameter, sm.isolated_sign or 0)
        dd = "undetected" if sm.detection_delay_s is None else f"{sm.detection_delay_s:.1f} s"
        _say(f"  {name}: detection delay {dd}, isolated {iso}")
    _say(f"fdi-repro: done in {time.perf_counter() - t0:.1f} s; outputs in {out}/")
    return 0


def _reproduce_scheme(args: argparse.Namespace, loop, scheme) -> int:
    """``reproduce --scheme NAME``: the paper's two faults diagnosed by a registry scheme,
    beside the paper's reported numbers (and the scheme's figure, if it offers its signals)."""
    from .figures.schemes import fig_structured
    from .loop.simulation import simulate
    from .schemes.paper.config import DiagnosisConfig
    from .studies.experiments import PAPER, experiment_config
    from .studies.outputs import write_json, write_text
    from .studies.pipeline import diagnose_runs

    name = scheme.name
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    _say(
        f"fdi-repro: F1a and F1b with the {name} scheme, seed {args.seed}, "
        f"loop delay d = {loop.delay}"
    )
    cfg = DiagnosisConfig()
    model = scheme.fit(simulate(loop.nominal(), [cfg.training_seed]), loop.nominal())
    cfgs = [experiment_config(n, loop) for n in ("F1a", "F1b")]
    arm = cfg.arm_step(loop.Ts)
    dg = diagnose_runs(cfgs, [args.seed, args.seed], [scheme], {name: model}, arm, keep_from=0)
    rec, m, res = dg.records, dg.metrics[name], dg.results[name]
    runs = {}
    lines = [
        f"# The paper's faults diagnosed by the {name} scheme "
        f"(seed {args.seed}, loop delay d = {loop.delay})",
        "",
        f"| fault | quantity | paper (its own scheme) | {name} scheme |",
        "|---|---|---|---|",
    ]
    signals = getattr(scheme, "signals", None)
    for j, fault in enumerate(("F1a", "F1b")):
        d = {k: (v[j].item() if hasattr(v[j], "item") else v[j]) for k, v in m.items()}
        runs[fault] = d
        p = PAPER[fault]
        want = "R+" if fault == "F1a" else "R-"
        delay = d["detection_delay_s"]
        lines += [
            f"| {fault} | detection delay | {p['detection_delay_s']:g} s | "
            + ("not detected" if not np.isfinite(delay) else f"{delay:.1f} s")
            + " |",
            f"| {fault} | isolated (120 s after detection) | {want}, within 1 s | "
            f"{d['label_120s']} |",
            f"| {fault} | time from the fault to a held correct isolation | – | "
            + (
                "never"
                if not np.isfinite(d["held_isolation_s"])
                else f"{d['held_isolation_s']:.1f} s"
            )
            + " |",
            f"| {fault} | estimated magnitude | "
            + (f"about {p['fault_magnitude']:g}" if "fault_magnitude" in p else "–")
            + f" (true {p['true_magnitude']:g}) | {d['magnitude']:+.3f} |",
        ]
        if signals is not None:
            fig_structured(
                rec,
                res,
                signals(rec, model),
                run=j,
                title=f"{fault} diagnosed by the {name} scheme",
                path=out / f"fig{2 + j}_{name}.png",
                window=(780.0, 960.0),
            )
    write_json(
        out / f"results_{name}.json",
        {
            "seed": args.seed,
            "loop_delay_samples": loop.delay,
            "scheme": name,
            "description": scheme.description,
            "runs": runs,
        },
    )
    write_text(out / f"comparison_{name}.md", "\n".join(lines) + "\n")
    for fault, d in runs.items():
        _say(
            f"  {fault}: detection delay {d['detection_delay_s']:.1f} s, "
            f"isolated {d['label_120s']} 120 s after detection"
        )
    _say(f"fdi-repro: done in {time.perf_counter() - t0:.1f} s; outputs in {out}/")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``fdi-repro`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        if args.command == "reproduce":
            return _reproduce(args)
        if args.command == "readings":
            return _readings(args)
        return _montecarlo(args)
    except (ValueError, OSError) as exc:
        print(f"fdi-repro: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
