"""Mutation testing of the core modules (``make mutate``; a maintainer command, not in CI).

What is mutated is one table, ``MUTATED``: one row per module under ``fdi_repro/``, with the test
files that test it and, for a module of ``_engine/``, the kernels of the core it holds.  Adding
a module to the run is adding its row.  Today the core is the arithmetic of the scheme and the
Python that guards it: ``ident/rls.py``, ``detect/pca.py`` and ``detect/limits.py``,
``isolate/influence_matrix.py`` and ``detect/window.py``, and the numba kernels they call (in
``_engine/rls.py``, ``_engine/window.py`` and ``_engine/isolation.py``).  Each mutant is run
against the tests of the table (mutmut runs, of those, the ones that reach the mutated
function; the ``slow`` million-sample test and the tests of ``DESELECT`` left out), and the
score is printed per module.

Why a staged copy: mutmut 3 mutates a function by renaming it and dispatching to the original
or a mutant through a Python "trampoline"; it leaves decorated functions alone, and a compiled
kernel could not call a trampoline anyway.  So the package is copied to ``_build/mutate``, the
``@_kernel()`` decorator of each core kernel is replaced by a comment (line numbers kept), and
everything runs with ``NUMBA_DISABLE_JIT=1``: numba's ``njit`` then returns the plain Python
function, so the kernels run as the Python they are written in (numba compiles the same
semantics; without the compile time the core tests even run faster).  Kernels outside the core
(the simulation, the on-line loop of ``_engine/online.py``, the sequential tests) keep their
decorator, which is what tells mutmut not to mutate them.  The decorator factory ``_kernel``
runs only at import, before any mutant is active: it lives in ``_engine/jit.py``, which is not
mutated.  As mutmut leaves decorated functions alone, the read-only ``@property`` getters of
the core modules are staged as plain methods wrapped by ``property()`` after their definition
(``ForgettingSchedule.recover_steps`` turns ``recover`` into samples).

Accepted equivalent mutants are listed in ``tests/mutation_equivalents.md`` (one table row per
mutant: its name, the mutated line, why no test can kill it).  The report checks each row
against the mutant's actual diff, so a stale entry (the source changed under it) is flagged
rather than silently accepted.

Usage::

    python tools/mutate.py                 # fresh run of every core mutant, then the report
    python tools/mutate.py --jobs 1        # one worker (the default is 2)
    python tools/mutate.py --resume [NAME ...]   # re-stage, keep the results, re-test what
                                                 # changed (or the NAMEs); after a test file
                                                 # changed, mutmut forgets the results of every
                                                 # mutant it covers: prefer a fresh run then
    python tools/mutate.py --report        # the report of the last run only
    python tools/mutate.py --report --survivors  # ... with the diff of every unaccepted survivor
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import NamedTuple

ROOT = Path(__file__).resolve().parent.parent
WORK = ROOT / "_build" / "mutate"
EQUIVALENTS = ROOT / "tests" / "mutation_equivalents.md"


class Target(NamedTuple):
    """A row of :data:`MUTATED`: the test files (under ``tests/``) that test the module, and,
    for an engine module, the kernels to mutate (their ``@_kernel`` is stripped; the module's
    other kernels keep it, which tells mutmut to leave them alone)."""

    tests: tuple[str, ...]
    kernels: tuple[str, ...] = ()


#: What is mutated, one row per module under fdi_repro/ (the report follows this order).
#: ``test_engine.py`` holds the kernels' own tests (step-wise objects == whole records).
MUTATED = {
    "ident/rls.py": Target(("test_arx_rls.py", "test_engine.py")),
    "detect/pca.py": Target(("test_pca.py", "test_detection.py")),
    "detect/limits.py": Target(("test_pca.py",)),
    "isolate/influence_matrix.py": Target(("test_isolation.py",)),
    "detect/window.py": Target(("test_detection.py", "test_engine.py")),
    "_engine/rls.py": Target(
        ("test_arx_rls.py", "test_engine.py"),
        kernels=(
            "_tau",
            "_phase",
            "_law_table",
            "tau_values",
            "_rls_update",
            "_lambda",
            "rls_series",
            "rls_rows",
        ),
    ),
    "_engine/window.py": Target(
        ("test_pca.py", "test_detection.py", "test_engine.py"),
        # the steps of detect/pca.py, then those of detect/window.py
        kernels=(
            "_standardize_project",
            "scores_series",
            "_t2",
            "t2_series",
            "_window_step",
            "centroid_series",
            "_alarm_update",
            "detector_rows",
            "alarm_series",
        ),
    ),
    "_engine/isolation.py": Target(
        ("test_isolation.py", "test_engine.py"), kernels=("_isolate_row", "isolate_rows")
    ),
}

#: Derived from the table: the mutated files, the kernels per engine module, the test files.
CORE_MODULES = tuple(MUTATED)
CORE_KERNELS = {mod: t.kernels for mod, t in MUTATED.items() if t.kernels}
TEST_FILES = tuple(dict.fromkeys(f"tests/{f}" for t in MUTATED.values() for f in t.tests))

#: Left out: the Monte Carlo table (minutes without the compiler; the pipeline's, not the core's)
#: and the on-disk cache tests (meaningless with NUMBA_DISABLE_JIT; the stale-cache test even
#: compiles the staged kernels, whose core steps are plain Python there).  The ``slow`` marker
#: leaves out the million-sample RLS run.
DESELECT = (
    "tests/test_engine.py::test_monte_carlo_table_equals_the_numpy_engine",
    "tests/test_engine.py::test_numba_cache_dir_works_with_a_read_only_package",
    "tests/test_engine.py::test_an_edited_callee_recompiles_its_callers",
)

MUTMUT_CONFIG = f"""

# ---- added by tools/mutate.py for the staged copy (not in the project's pyproject.toml)
[tool.mutmut]
source_paths = ["fdi_repro"]
only_mutate = {json.dumps(["fdi_repro/" + m for m in CORE_MODULES])}
pytest_add_cli_args = ["-m", "not slow", "-p", "no:cacheprovider",
                       {", ".join(f'"--deselect", "{d}"' for d in DESELECT)}]
pytest_add_cli_args_test_selection = {json.dumps(list(TEST_FILES))}
use_git_change_detection = false
"""

KILLED = "killed"
STATUS = {
    1: KILLED,
    3: KILLED,
    0: "survived",
    5: "no tests",
    33: "no tests",
    34: "skipped",
    36: "timeout",
    24: "timeout",
    -24: "timeout",
    152: "timeout",
    255: "timeout",
    37: KILLED,
    None: "not checked",
}


# ----------------------------------------------------------------------------------- staging
def strip_core_kernel_decorators(source: str, kernels: tuple[str, ...], where: str) -> str:
    """An engine module with the ``@_kernel(...)`` line of each of its core ``kernels``
    commented out (line numbers kept)."""
    tree = ast.parse(source)
    lines = source.splitlines(keepends=True)
    found = set()
    for node in tree.body:
        if not isinstance(node, ast.FunctionDef) or node.name not in kernels:
            continue
        decos = node.decorator_list
        ok = (
            len(decos) == 1
            and isinstance(decos[0], ast.Call)
            and isinstance(decos[0].func, ast.Name)
            and decos[0].func.id == "_kernel"
        )
        if not ok:
            raise SystemExit(
                f"tools/mutate.py: kernel {node.name} is not decorated by one "
                "@_kernel(...): update CORE_KERNELS or this script"
            )
        d = decos[0]
        for i in range(d.lineno - 1, d.end_lineno):
            indent = lines[i][: len(lines[i]) - len(lines[i].lstrip())]
            lines[i] = f"{indent}# {lines[i].strip()}  (removed by tools/mutate.py)\n"
        found.add(node.name)
    missing = sorted(set(kernels) - found)
    if missing:
        raise SystemExit(f"tools/mutate.py: kernels not found in {where}: {missing}")
    return "".join(lines)


def unwrap_properties(source: str) -> str:
    """Read-only ``@property`` getters as plain methods wrapped afterwards
    (``name = property(_mutmut_prop_name)``): mutmut leaves decorated functions alone, and
    getters such as ``ForgettingSchedule.recover_steps`` hold arithmetic worth mutating."""
    tree = ast.parse(source)
    lines = source.splitlines(keepends=True)
    edits = []  # (line index, replacement lines), bottom-up
    for cls in (n for n in tree.body if isinstance(n, ast.ClassDef)):
        for fn in cls.body:
            if not (
                isinstance(fn, ast.FunctionDef)
                and len(fn.decorator_list) == 1
                and isinstance(fn.decorator_list[0], ast.Name)
                and fn.decorator_list[0].id == "property"
            ):
                continue
            d = fn.decorator_list[0]
            indent = lines[fn.lineno - 1][
                : len(lines[fn.lineno - 1]) - len(lines[fn.lineno - 1].lstrip())
            ]
            new_def = lines[fn.lineno - 1].replace(
                f"def {fn.name}(", f"def _mutmut_prop_{fn.name}(", 1
            )
            wrap = f"{indent}{fn.name} = property(_mutmut_prop_{fn.name})\n"
            edits.append((fn.end_lineno, [wrap]))
            edits.append((fn.lineno - 1, None, new_def))
            edits.append(
                (d.lineno - 1, None, f"{indent}# @property  (unwrapped by tools/mutate.py)\n")
            )
    for e in sorted(edits, key=lambda e: e[0], reverse=True):
        if e[1] is None:
            lines[e[0]] = e[2]
        else:
            lines[e[0] : e[0]] = e[1]
    return "".join(lines)


def _sync(src: Path, dst: Path, text: str | None = None) -> None:
    """Write ``src`` (or ``text``) to ``dst`` only if the content differs: mutmut re-mutates a
    source file when it is newer than its mutated copy, so unchanged files keep their mtime."""
    data = src.read_bytes() if text is None else text.encode()
    if dst.exists() and dst.read_bytes() == data:
        return
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_bytes(data)


def stage(fresh: bool) -> None:
    """Copy the package, the tests and pyproject.toml to WORK (a fresh WORK unless resuming)."""
    named = (*(f"fdi_repro/{m}" for m in MUTATED), *TEST_FILES)
    missing = [p for p in named if not (ROOT / p).is_file()]
    if missing:
        raise SystemExit(f"tools/mutate.py: MUTATED names files that do not exist: {missing}")
    if fresh and WORK.exists():
        shutil.rmtree(WORK)
    WORK.mkdir(parents=True, exist_ok=True)
    for name in ("fdi_repro", "tests"):
        for src in (ROOT / name).rglob("*"):
            if (
                src.is_file()
                and "__pycache__" not in src.parts
                and src.suffix not in (".pyc", ".nbi", ".nbc")
            ):
                dst = WORK / src.relative_to(ROOT)
                rel = src.relative_to(ROOT / "fdi_repro").as_posix() if name == "fdi_repro" else ""
                text = None
                if rel in CORE_KERNELS:
                    text = strip_core_kernel_decorators(src.read_text(), CORE_KERNELS[rel], rel)
                elif rel in CORE_MODULES:
                    text = unwrap_properties(src.read_text())
                _sync(src, dst, text)
    _sync(
        ROOT / "pyproject.toml",
        WORK / "pyproject.toml",
        (ROOT / "pyproject.toml").read_text() + MUTMUT_CONFIG,
    )


def run_mutmut(jobs: int, names: list[str]) -> int:
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", MPLBACKEND="Agg")
    exe = Path(sys.executable).parent / "mutmut"
    cmd = [str(exe), "run", "--max-children", str(jobs), *names]
    return subprocess.call(cmd, cwd=WORK, env=env)


# ----------------------------------------------------------------------------------- report
def load_results() -> dict[str, dict[str, str]]:
    """``{module: {mutant name: status}}`` from mutmut's meta files."""
    out = {}
    for mod in CORE_MODULES:
        meta = WORK / "mutants" / "fdi_repro" / (mod + ".meta")
        if not meta.exists():
            continue
        codes = json.loads(meta.read_text())["exit_code_by_key"]
        out[mod] = {k: STATUS.get(v, "suspicious") for k, v in codes.items()}
    return out


def module_of(name: str) -> str:
    """The core module (``ident/rls.py``) of a mutant name (``fdi_repro.ident.rls.x_rls__mutmut_1``,
    ``fdi_repro.ident.rls.xǁRecursiveLeastSquaresǁstep__mutmut_4``)."""
    parts = name.split(".")
    for i, part in enumerate(parts):
        if part.startswith(("x_", "xǁ")):
            return "/".join(parts[1:i]) + ".py"
    raise ValueError(f"not a mutant name: {name}")


def diff_of(name: str) -> str:
    """The unified diff of a mutant (mutmut's own, read in-process from the staged copy)."""
    from mutmut.mutation.diff_apply import get_diff_for_mutant

    cwd = os.getcwd()
    os.chdir(WORK)
    try:
        return get_diff_for_mutant(name, path=f"fdi_repro/{module_of(name)}")
    finally:
        os.chdir(cwd)


def changed_lines(diff: str) -> tuple[str, str]:
    """The removed and the added lines of a mutant's diff, whitespace-normalised."""
    minus, plus = [], []
    for line in diff.splitlines():
        if line.startswith("---") or line.startswith("+++"):
            continue
        if line.startswith("-"):
            minus.append(" ".join(line[1:].split()))
        elif line.startswith("+"):
            plus.append(" ".join(line[1:].split()))
    return " / ".join(minus), " / ".join(plus)


def load_equivalents() -> dict[str, str]:
    """``{mutant name: mutated line}`` from the table of tests/mutation_equivalents.md."""
    out = {}
    row = re.compile(r"^\|\s*`([\w.ǁ]+__mutmut_\d+)`\s*\|\s*`(.*?)`\s*\|")
    for line in EQUIVALENTS.read_text().splitlines():
        m = row.match(line)
        if m:
            out[m.group(1)] = " ".join(m.group(2).replace("\\|", "|").split())
    return out


def report(show_survivors: bool) -> int:
    results = load_results()
    if not results:
        print("no mutation results: run `make mutate` first")
        return 1
    accepted = load_equivalents()
    stale = []
    for name, line in accepted.items():
        status = results.get(module_of(name), {}).get(name)
        if status is None:
            stale.append(f"{name}: no such mutant")
        elif status != "survived":
            stale.append(f"{name}: {status}, not a survivor")
        elif changed_lines(diff_of(name))[1] != line:
            stale.append(f"{name}: the mutant is now `{changed_lines(diff_of(name))[1]}`")
    print(
        f"\n{'module':<28}{'mutants':>8}{'killed':>8}{'survived':>9}{'other':>7}"
        f"{'score':>8}{'accepted':>9}{'adjusted':>10}"
    )
    tot = dict(n=0, k=0, s=0, e=0)
    survivors = []
    for mod, res in results.items():
        n = len(res)
        k = sum(s == KILLED for s in res.values())
        s = sum(s == "survived" for s in res.values())
        e = sum(1 for name, st in res.items() if st == "survived" and name in accepted)
        survivors += [name for name, st in res.items() if st != KILLED and name not in accepted]
        adj = k / (n - e) if n > e else 1.0
        print(f"{mod:<28}{n:>8}{k:>8}{s:>9}{n - k - s:>7}{k / n:>8.1%}{e:>9}{adj:>10.1%}")
        tot["n"] += n
        tot["k"] += k
        tot["s"] += s
        tot["e"] += e
    n, k, s, e = tot["n"], tot["k"], tot["s"], tot["e"]
    print(f"{'core':<28}{n:>8}{k:>8}{s:>9}{n - k - s:>7}{k / n:>8.1%}{e:>9}{k / (n - e):>10.1%}")
    print(
        f"\nscore: {k} of {n} mutants killed ({k / n:.1%}); {e} accepted as equivalent "
        f"(tests/mutation_equivalents.md): {k} of {n - e} ({k / (n - e):.1%})"
    )
    if stale:
        print("\nstale entries in tests/mutation_equivalents.md:")
        for line in stale:
            print("  " + line)
    if survivors:
        print(f"\n{len(survivors)} mutants neither killed nor accepted:")
        for name in survivors:
            status = results[module_of(name)][name]
            if show_survivors:
                print(f"\n## {status}\n{diff_of(name)}")
            else:
                print(f"  {name}: {status}")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2, help="parallel mutant workers (default 2)")
    ap.add_argument("--resume", action="store_true", help="keep the results of the last run")
    ap.add_argument("--report", action="store_true", help="only print the last run's report")
    ap.add_argument("--survivors", action="store_true", help="print the survivors' diffs")
    ap.add_argument("names", nargs="*", help="mutants to (re-)test, with --resume")
    args = ap.parse_args()
    if args.names and not args.resume:
        ap.error("mutant names need --resume")
    if not args.report:
        t0 = time.monotonic()
        stage(fresh=not args.resume)
        rc = run_mutmut(args.jobs, args.names)
        print(f"\nmutmut run: exit {rc}, {time.monotonic() - t0:.0f} s with {args.jobs} workers")
        if rc != 0:
            return rc
    return report(args.survivors)


if __name__ == "__main__":
    sys.exit(main())
