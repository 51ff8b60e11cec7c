"""Faithfulness of the package's GLR scheme to the issue-18 prototype: the same decisions on the
same records.

    PYTHONPATH=$PWD /work/main/.venv/bin/python tools/glr_faithfulness.py [--research /work/h18]
        [--runs 20] [--out /tmp/glr-faithfulness]

Two phases in two processes (the prototype imports the research branch's older package layout):

1. ``--phase prototype`` (run with ``PYTHONPATH=<research worktree>``): simulates ~12 scenarios of
   the prototype's suites (``research18/scenarios18.py``) on the *design* seeds, fits ``glr18``
   (``research18/scheme18.py``) on the paper's training run (seed 20051) and on a model off by
   +-10 % where the scenario says so, runs it, and stores the records, their descriptions and the
   decisions in ``OUT/prototype.npz``.
2. ``--phase package`` (this worktree): simulates the same configurations with the package (to
   report whether the simulators agree), fits ``fdi_repro.schemes.glr`` on the *stored* training
   record and runs it on the *stored* records, and compares ``fd``, ``onset``, ``fi`` exactly and
   ``magnitude`` (equal where both are NaN, else to 1e-9 relative).

Without ``--phase`` the script runs both (the first in a subprocess) and prints the comparison.
Exit status 0 when every decision is identical.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

#: (suite, scenario name) pairs of the prototype's suites: steps, drifts, an unknown fault, an
#: intermittent fault, sequential plant + controller faults, a model off by 10 %, noise x3, load.
SCENARIOS = (
    ("design", "nominal"),
    ("validation", "R*1.5"),
    ("validation", "R*0.5"),
    ("validation", "Kp*0.6"),
    ("validation", "Kp*1.5"),
    ("validation", "J*1.5"),
    ("validation", "R*1.5@600~30s"),
    ("validation", "R*1.5 int 60s"),
    ("design", "R*1.3@600+Kp*0.7@800"),
    ("validation", "R*0.5,model_error=v1"),
    ("validation", "Kp*1.5,noise=3.0"),
    ("validation", "load+0.005"),
    ("validation", "Km*0.8"),
)
SEED = 180_001  # the design seeds (no held-out seed is used here)
TRAINING_SEED = 20051
OUTPUTS = ("fd", "onset", "fi", "magnitude")


def _prototype(out: Path, runs: int) -> None:
    from fdi_repro.scenarios import run_seed
    from fdi_repro.simulation import LoopConfig, simulate
    from research18.scenarios18 import SUITES, model_loop
    from research18.scheme18 import Config18, fit18, run18

    base = LoopConfig()
    training = simulate(base, [TRAINING_SEED])
    models: dict = {}
    seeds = [run_seed(SEED, i) for i in range(runs)]
    data: dict[str, np.ndarray] = {
        "training_r": training.r,
        "training_y": training.y,
        "training_u": training.u,
    }
    desc = []
    for j, (suite, name) in enumerate(SCENARIOS):
        spec = next(s for s in SUITES[suite]() if s.name == name)
        loop = spec.loop(base)
        me = spec.model_error
        if me not in models:
            models[me] = fit18(training, model_loop(me, base), Config18())
        approx = model_loop(me, base).motor
        rec = simulate(loop, seeds)
        res = run18(rec, models[me])
        for a in ("r", "y", "u"):
            data[f"{j}_{a}"] = getattr(rec, a)
        for a in OUTPUTS:
            data[f"{j}_{a}"] = np.asarray(getattr(res, a))
        desc.append(
            {
                "suite": suite,
                "name": name,
                "faults": [[f.parameter, f.factor, f.time, f.ramp] for f in loop.faults],
                "noise_var": loop.noise_var,
                "dither_var": loop.dither_var,
                "reference": loop.reference,
                "reference_steps": [list(x) for x in loop.reference_steps],
                "load_torque": [list(x) for x in loop.load_torque],
                "da_bits": loop.da_bits,
                "model": {n: getattr(approx, n) for n in ("Km", "Kb", "L", "R", "J", "Kf")},
            }
        )
        print(f"prototype: {name}: {runs} runs", flush=True)
    data["seeds"] = np.asarray(seeds)
    np.savez_compressed(out / "prototype.npz", **data)
    (out / "scenarios.json").write_text(json.dumps(desc, indent=1))


def _package(out: Path) -> int:
    from dataclasses import replace

    from fdi_repro.loop.plant import DCMotor
    from fdi_repro.loop.simulation import Fault, LoopConfig, simulate
    from fdi_repro.schemes.glr.model import fit_glr
    from fdi_repro.schemes.glr.schedule import run_glr

    data = np.load(out / "prototype.npz")
    desc = json.loads((out / "scenarios.json").read_text())
    seeds = [int(s) for s in data["seeds"]]
    base = LoopConfig()
    training = simulate(base, [TRAINING_SEED])
    same_training = all(
        np.array_equal(getattr(training, a), data[f"training_{a}"]) for a in ("r", "y", "u")
    )
    training = replace(training, r=data["training_r"], y=data["training_y"], u=data["training_u"])
    models: dict = {}
    bad = 0
    print(f"training record identical in both simulators: {same_training}")
    print(
        f"{'scenario':26s} {'sim':>5s} {'runs':>4s} {'onsets':>6s} {'fd':>4s} {'fi':>4s} "
        f"{'mag':>4s}  final labels (package)"
    )
    for j, d in enumerate(desc):
        loop = replace(
            base,
            noise_var=d["noise_var"],
            dither_var=d["dither_var"],
            reference=d["reference"],
            reference_steps=tuple(tuple(x) for x in d["reference_steps"]),
            load_torque=tuple(tuple(x) for x in d["load_torque"]),
            da_bits=d["da_bits"],
            faults=tuple(Fault(p, f, t, r) for p, f, t, r in d["faults"]),
        )
        key = json.dumps(d["model"], sort_keys=True)
        if key not in models:
            approx = replace(base, motor=DCMotor(**d["model"]))
            models[key] = fit_glr(training, approx)
        rec = simulate(loop, seeds)
        same_sim = all(np.array_equal(getattr(rec, a), data[f"{j}_{a}"]) for a in ("r", "y", "u"))
        rec = replace(rec, r=data[f"{j}_r"], y=data[f"{j}_y"], u=data[f"{j}_u"])
        res = run_glr(rec, models[key])
        assert not isinstance(res, tuple)
        ok = {}
        for a in ("fd", "onset", "fi"):
            ok[a] = np.array_equal(np.asarray(getattr(res, a)), data[f"{j}_{a}"])
        m_pkg, m_pro = np.asarray(res.magnitude), data[f"{j}_magnitude"]
        ok["mag"] = bool(
            np.array_equal(np.isnan(m_pkg), np.isnan(m_pro))
            and np.allclose(np.nan_to_num(m_pkg), np.nan_to_num(m_pro), rtol=1e-9, atol=0)
        )
        n_on = int(np.asarray(res.onset).sum())
        bad += not all(ok.values())
        finals = np.asarray(res.fi)[:, -1]
        labels = dict(zip(*np.unique(finals, return_counts=True)))
        print(
            f"{d['name']:26s} {'same' if same_sim else 'DIFF':>5s} {len(seeds):4d} {n_on:6d} "
            + " ".join(f"{'ok' if ok[a] else 'DIFF':>4s}" for a in ("fd", "fi", "mag"))
            + f"  {{{', '.join(f'{int(k)}: {int(v)}' for k, v in labels.items())}}}"
            + ("" if ok["onset"] else "  (onsets differ)")
        )
    print(f"scenarios with any difference: {bad} of {len(desc)}")
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--phase", choices=("prototype", "package"))
    ap.add_argument("--research", default="/work/h18")
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--out", default="/tmp/glr-faithfulness")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.phase == "prototype":
        _prototype(out, a.runs)
        return 0
    if a.phase is None:
        env = dict(os.environ, PYTHONPATH=a.research, NUMBA_NUM_THREADS="1")
        cmd = [sys.executable, __file__, "--phase", "prototype", "--runs", str(a.runs)]
        subprocess.run(cmd + ["--out", str(out)], env=env, check=True, cwd=a.research)
    return _package(out)


if __name__ == "__main__":
    sys.exit(main())
