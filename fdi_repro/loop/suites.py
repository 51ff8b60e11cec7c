"""Suites of scenarios read from TOML files (``fdi-repro montecarlo --suite FILE``).

A suite file lists scenarios in the grammar of :mod:`fdi_repro.loop.scenarios`, as a list of
strings and/or as ``[[scenario]]`` tables with a ``spec`` and an optional ``name``; optional
suite-level defaults are the fault time of the faults that give none and the base seed of the
runs::

    # suites/example.toml
    name = "example"          # optional: the suite's name
    fault_time = 600          # optional: start of the faults written without @TIME [s]
    seed = 11                 # optional: base seed of the runs (run_seed(seed, i))
    scenarios = ["nominal", "R*1.5", "Kp*0.75@840~300"]

    [[scenario]]
    spec = "R*1.5@600..700+Kp*0.75@900"
    name = "intermittent-then-Kp"

The suite's ``fault_time`` is written into the scenarios (``R*1.5`` becomes ``R*1.5@600``), so
a scenario of a suite means the same wherever it is run.  Every error names the file, the entry
and its wrong part.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

from .._validate import check_int, check_positive
from .scenarios import FaultProfile, Scenario, parse_scenario

__all__ = ["Suite", "read_suite", "load_suite", "SUITE_KEYS"]

#: Top-level keys of a suite file, and the keys of a ``[[scenario]]`` table.
SUITE_KEYS = ("name", "fault_time", "seed", "scenarios", "scenario")
ENTRY_KEYS = ("spec", "name")


@dataclass(frozen=True)
class Suite:
    """A suite of scenarios read from a file.

    Attributes
    ----------
    scenarios : tuple of Scenario
        In file order: the ``scenarios`` list, then the ``[[scenario]]`` tables.
    name : str
        The suite's ``name``, or the file's stem.
    seed : int or None
        Base seed of the runs (None: the caller's default).
    fault_time : float or None
        The default fault time written into the scenarios (None: the caller's default).
    path : str
        The file read.
    """

    scenarios: tuple[Scenario, ...]
    name: str
    seed: int | None
    fault_time: float | None
    path: str


def _timed(s: Scenario, fault_time: float | None) -> Scenario:
    """``s`` with ``fault_time`` written into its faults that have no time."""
    if fault_time is None or all(f.time is not None for f in s.faults):
        return s
    faults = tuple(f if f.time is not None else _at(f, fault_time) for f in s.faults)
    renamed = s.name == s.spec
    out = replace(s, faults=faults)
    return replace(out, name=out.spec) if renamed else out


def _at(f: FaultProfile, t: float) -> FaultProfile:
    return replace(f, time=t)


def read_suite(path: str | Path) -> Suite:
    """Read a suite file (the format of the module docstring).

    Raises
    ------
    ValueError
        One line naming the file (and the entry): a missing or unreadable file, invalid
        TOML, an unknown key (the valid ones listed), an entry that is not a scenario spec
        (:func:`fdi_repro.loop.scenarios.parse_scenario`'s message), a name used twice, no
        scenario at all.
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"suite: no such file {str(p)!r}")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"suite {str(p)!r}: not valid TOML ({exc})") from None
    where = f"suite {str(p)!r}"
    unknown = sorted(set(data) - set(SUITE_KEYS))
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r}; use {', '.join(SUITE_KEYS)}")
    try:
        fault_time = data.get("fault_time")
        if fault_time is not None:
            fault_time = check_positive(fault_time, "fault_time")
        seed = data.get("seed")
        if seed is not None:
            seed = check_int(seed, "seed", minimum=0)
        name = data.get("name", p.stem)
        if not isinstance(name, str) or not name.strip():
            raise ValueError(f"name must be a non-empty string, got {name!r}")
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None

    entries: list[tuple[str, str, str | None]] = []  # (where, spec, name)
    listed = data.get("scenarios", [])
    if not isinstance(listed, list):
        raise ValueError(f"{where}: scenarios must be a list of strings, got {listed!r}")
    for i, spec in enumerate(listed):
        entries.append((f"scenarios[{i}]", spec, None))
    tables = data.get("scenario", [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise ValueError(f"{where}: scenario must be [[scenario]] tables, got {tables!r}")
    for i, table in enumerate(tables):
        at = f"[[scenario]] {i + 1}"
        bad = sorted(set(table) - set(ENTRY_KEYS))
        if bad:
            raise ValueError(f"{where}, {at}: unknown key {bad[0]!r}; use {', '.join(ENTRY_KEYS)}")
        if "spec" not in table:
            raise ValueError(f"{where}, {at}: no spec")
        entries.append((at, table["spec"], table.get("name")))

    out: list[Scenario] = []
    seen: dict[str, str] = {}
    for at, spec, nm in entries:
        if not isinstance(spec, str):
            raise ValueError(f"{where}, {at}: a scenario spec must be a string, got {spec!r}")
        if nm is not None and (not isinstance(nm, str) or not nm.strip()):
            raise ValueError(f"{where}, {at}: name must be a non-empty string, got {nm!r}")
        try:
            s = _timed(parse_scenario(spec), fault_time)
        except ValueError as exc:
            raise ValueError(f"{where}, {at}: {exc}") from None
        if nm is not None:
            s = replace(s, name=nm.strip())
        if s.name in seen:
            raise ValueError(f"{where}, {at}: the name {s.name!r} is also {seen[s.name]}")
        seen[s.name] = at
        out.append(s)
    if not out:
        raise ValueError(f"{where}: no scenario (give scenarios = [...] or [[scenario]] tables)")
    return Suite(tuple(out), name.strip(), seed, fault_time, str(p))


def load_suite(path: str | Path) -> tuple[Scenario, ...]:
    """The scenarios of a suite file (:func:`read_suite`)."""
    return read_suite(path).scenarios
