"""The held-out evaluation through the package (``fdi-repro montecarlo --suite
suites/issue18-test.toml --variants paper glr``) beside the research's ``test-final`` numbers.

    python tools/glr_heldout_compare.py SUMMARY_JSON RESEARCH_JSONL [--out FILE.md]

``SUMMARY_JSON`` is the ``summary.json`` the command line wrote; ``RESEARCH_JSONL`` the
research's ``research18/results/test-final.jsonl`` (branch research-18: ``glr18`` frozen at
8dde3bc and the paper's scheme, the same seeds).  Per scenario, the numbers both define the same
way (counts ``k/n``):

* fault-free scenarios: runs with a false alarm;
* steps: detected within 120 s, the correct label 120 s after the detection, a wrong confident
  label then (for parameters without a signature and joint faults: any single label);
* drifts, intermittent and sequential faults: the research reads the label 120 s after the drift's
  end (the intermittent fault's end, the second fault's detection), the Monte Carlo 120 s after
  the detection and at the end of the run; both are shown, marked ``def``.

``same`` means identical counts.  The package's per-run table holds no intermittent "cleared"
measure; its "none at 120 s" and "correct at the end" (the second fault) are shown instead.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

NAMED = ("R+", "R-", "Kp+", "Kp-")


def _same(a: dict | None, b: dict | None) -> bool:
    return a is not None and b is not None and (a["k"], a["n"]) == (b["k"], b["n"])


def _kn(d: dict | None) -> str:
    return "-" if d is None else f"{d['k']}/{d['n']}"


def _pkg(s: dict, key: str) -> dict | None:
    if f"{key}_k" not in s:
        return None
    return {"k": int(s[f"{key}_k"]), "n": int(s[f"{key}_n"])}


def _labels(s: dict, which) -> dict:
    lab = s.get("labels", {})
    n = sum(v for k, v in lab.items() if k != "censored")
    return {"k": sum(v for k, v in lab.items() if which(k)), "n": n}


def _rows(name: str, kind: str, res: dict, pkg: dict) -> list[tuple[str, str, str, bool]]:
    """``(metric, research, package, same)`` rows of one scenario and scheme."""
    out = []
    if "note" in pkg:
        return [("(not run)", "-", pkg["note"], True)]
    if kind == "nominal":
        n = pkg["n_runs"]
        k = round(pkg["fraction_runs_with_false_alarm"] * n)
        r = res.get("fa_runs")
        out.append(("FA runs", _kn(r), f"{k}/{n}", r is not None and (r["k"], r["n"]) == (k, n)))
        return out
    drift = bool(re.search(r"~\d", name))
    seq = kind == "intermittent" or "@" in name.split("+")[-1] and "+" in name
    plain = not drift and not seq
    det = _pkg(pkg, "detected_120s")
    rd = res.get("detected")
    tag = "" if plain else " (def)"
    out.append(("detected 120 s" + tag, _kn(rd), _kn(det), _same(rd, det)))
    truth = pkg["truth"]
    if truth in NAMED:
        c = _pkg(pkg, "correct_120s")
        rc = res.get("correct")
        out.append(("correct 120 s" + tag, _kn(rc), _kn(c), _same(rc, c)))
        w = _labels(pkg, lambda k: k in NAMED and k != truth)
        rw = res.get("wrong")
        out.append(("wrong 120 s" + tag, _kn(rw), _kn(w), _same(rw, w)))
    else:
        w = _labels(pkg, lambda k: k in NAMED)
        rw = res.get("wrong")
        out.append(("single label 120 s" + tag, _kn(rw), _kn(w), _same(rw, w)))
    if not plain:
        e = _pkg(pkg, "correct_end")
        out.append(("correct at end (pkg)", "-", _kn(e), True))
    if kind == "intermittent":
        nn = _labels(pkg, lambda k: k == "none")
        out.append(("cleared (res) / none 120 s (pkg)", _kn(res.get("cleared")), _kn(nn), True))
        out.append(("2nd correct (res)", _kn(res.get("correct2")), "-", True))
    return out


def _beyond(name: str) -> bool:
    return "beyond" in name


def in_target_single(name: str) -> bool:
    """Single R/Kp faults of 25-60 % within the actuator's range, steps and drifts up to 300 s,
    no other condition (the research's report18.in_target_single)."""
    if "," in name or ("@" in name and "~" not in name) or _beyond(name):
        return False
    p, fac_s = name.split("@")[0].split("*")
    fac = float(fac_s)
    ramp = float(name.split("~")[1].rstrip("s")) if "~" in name else 0.0
    return p in ("R", "Kp") and 0.4 <= fac <= 1.6 and abs(fac - 1) >= 0.25 - 1e-9 and ramp <= 300


def _frac(s: dict, key: str) -> tuple[float, float, float] | None:
    if key not in s or s[key] is None:
        return None
    lo, hi = s.get(f"{key}_ci", (float("nan"), float("nan")))
    return float(s[key]), float(lo), float(hi)


def _end_labels(s: dict, which) -> tuple[float, float, float] | None:
    lab = s.get("final_isolation")
    if not lab:
        return None
    n = sum(v for k, v in lab.items() if k != "censored")
    k = sum(v for kk, v in lab.items() if which(kk))
    from fdi_repro.studies.metrics import wilson_interval

    lo, hi = wilson_interval(k, n)
    return k / n, lo, hi


def _pct(x: tuple[float, float, float] | None) -> str:
    return "-" if x is None else f"{100 * x[0]:.1f} % [{100 * x[1]:.1f}, {100 * x[2]:.1f}]"


def targets(summ: dict, kinds: dict[str, str]) -> list[str]:
    """The issue-18 targets, worst scenario per target, for each scheme (package numbers)."""
    names = summ["config"]["scenarios"]
    by = {k: [n for n in names if kinds.get(n) == k] for k in set(kinds.values())}
    single_t = [n for n in by.get("single", []) if in_target_single(n)]
    steps = [n for n in single_t if "~" not in n]
    drifts = [n for n in single_t if "~" in n]
    other = by.get("other", []) + by.get("joint", [])
    inter = by.get("intermittent", [])
    noise3 = [n for n in by.get("single", []) if "noise=3" in n]
    model = [n for n in by.get("single", []) if "model_error" in n]
    out = ["", "## Targets (package numbers; worst scenario, 95 % Wilson intervals)", ""]
    out += ["| target | glr | paper |", "|---|---|---|"]

    def worst(scheme, group, f, high=False):
        vals = []
        for n in group:
            s = summ["variants"][scheme]["scenarios"][n]
            if "note" in s:
                continue
            v = f(s, n)
            if v is not None:
                vals.append((v, n))
        if not vals:
            return "-"
        v, n = (max if high else min)(vals, key=lambda x: x[0][0])
        return f"{_pct(v)} ({n})"

    rows = [
        (
            f"fault-free ({len(by.get('nominal', []))} sc.): worst runs with a false alarm",
            by.get("nominal", []),
            lambda s, n: _frac(s, "fraction_runs_with_false_alarm"),
            True,
        ),
        (
            f"single R/Kp 25-60 % ({len(single_t)} sc.): worst detected within 120 s",
            single_t,
            lambda s, n: _frac(s, "detected_120s"),
            False,
        ),
        (
            f"... steps ({len(steps)} sc.): worst correct 120 s after detection",
            steps,
            lambda s, n: _frac(s, "correct_120s"),
            False,
        ),
        (
            f"... drifts <= 300 s ({len(drifts)} sc.): worst correct at the end",
            drifts,
            lambda s, n: _frac(s, "correct_end"),
            False,
        ),
        (
            "... steps: worst wrong label 120 s after detection",
            steps,
            lambda s, n: _labels_frac(s, lambda k: k in NAMED and k != s["truth"]),
            True,
        ),
        (
            "... drifts: worst wrong label at the end",
            drifts,
            lambda s, n: _end_labels(s, lambda k: k in NAMED and k != s["truth"]),
            True,
        ),
        (
            f"no signature / joint ({len(other)} sc.): worst single label at the end",
            other,
            lambda s, n: _end_labels(s, lambda k: k in NAMED),
            True,
        ),
        (
            f"intermittent ({len(inter)} sc.): worst second fault correct at the end",
            inter,
            lambda s, n: _frac(s, "correct_end"),
            False,
        ),
        (
            f"noise x3 ({len(noise3)} sc.): worst detected within 120 s",
            noise3,
            lambda s, n: _frac(s, "detected_120s"),
            False,
        ),
        (
            f"model +-10 % ({len(model)} sc.): worst correct 120 s after detection",
            model,
            lambda s, n: _frac(s, "correct_120s"),
            False,
        ),
    ]
    for label, group, f, high in rows:
        out.append(
            f"| {label} | {worst('glr', group, f, high)} | {worst('paper', group, f, high)} |"
        )
    for scheme in ("glr", "paper"):
        s = summ["variants"][scheme]["scenarios"]["nominal"]
        fa = summ["variants"][scheme].get("false_alarms", {}).get("nominal_runs", {})
        held = [
            (summ["variants"][scheme]["scenarios"][n].get("median_time_to_held_isolation_s"), n)
            for n in steps
        ]
        held = [(float("inf") if h is None else h, n) for h, n in held]
        out.append(
            f"| nominal, {scheme}: false alarms per hour {fa.get('per_hour', float('nan')):.2f} "
            f"{[round(x, 2) for x in fa.get('per_hour_ci', [])]}, runs "
            f"{_pct(_frac(s, 'fraction_runs_with_false_alarm'))}; worst median time to a held "
            f"correct isolation (steps) {max(held)[0]:.1f} s ({max(held)[1]}) | | |"
        )
    return out


def _labels_frac(s: dict, which) -> tuple[float, float, float] | None:
    d = _labels(s, which)
    if not d["n"]:
        return None
    from fdi_repro.studies.metrics import wilson_interval

    lo, hi = wilson_interval(d["k"], d["n"])
    return d["k"] / d["n"], lo, hi


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("summary")
    ap.add_argument("research")
    ap.add_argument("--out")
    a = ap.parse_args(argv)
    summ = json.loads(Path(a.summary).read_text())
    research: dict[tuple[str, str], dict] = {}
    for line in Path(a.research).read_text().splitlines():
        d = json.loads(line)
        research[(d["scheme"], d["name"])] = d
    lines = [
        "# Held-out test suite: the package's command line beside the research's test-final",
        "",
        f"Package: {summ['config']['runs_per_scenario']} runs per scenario, seed "
        f"{summ['config']['seed']}, {summ['config']['total_runs']} runs, "
        f"{summ['config']['elapsed_s']:.0f} s.  Research: test-final.jsonl (glr18 at 8dde3bc).",
        "",
        "| scenario | metric | glr18 (research) | glr (package) | same | paper (research) "
        "| paper (package) | same |",
        "|---|---|---|---|---|---|---|---|",
    ]
    n_same = n_cmp = 0
    for name in summ["config"]["scenarios"]:
        kind = research.get(("glr18", name), {}).get("kind", "?")
        rg = _rows(
            name,
            kind,
            research.get(("glr18", name), {}),
            summ["variants"]["glr"]["scenarios"][name],
        )
        rp = _rows(
            name,
            kind,
            research.get(("paper", name), {}),
            summ["variants"]["paper"]["scenarios"][name],
        )
        for i, (m, r1, p1, s1) in enumerate(rg):
            r2, p2, s2 = (rp[i][1], rp[i][2], rp[i][3]) if i < len(rp) else ("-", "-", True)
            comparable = "(def)" not in m and "(pkg)" not in m and "(res)" not in m
            if comparable and m != "(not run)":
                n_cmp += 2
                n_same += int(s1) + int(s2)
            mark = (lambda s: "yes" if s else "**no**") if comparable else (lambda s: "")
            lines.append(
                f"| {name if i == 0 else ''} | {m} | {r1} | {p1} | {mark(s1)} | {r2} | {p2} | "
                f"{mark(s2)} |"
            )
    lines += ["", f"Comparable entries identical: {n_same} of {n_cmp}."]
    kinds = {d_name: d["kind"] for (_, d_name), d in research.items()}
    lines += targets(summ, kinds)
    text = "\n".join(lines) + "\n"
    if a.out:
        Path(a.out).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
