"""The fdi-repro command: outputs, JSON keys and one-line errors."""

import contextlib
import io
import json
import os
import stat
import subprocess
import sys

import pytest
from _comparison_oracle import expected_status

from fdi_repro.cli import main
from fdi_repro.studies.results import STATUSES

KEYS = {
    "detection_delay_s",
    "isolated_parameter",
    "isolated_sign",
    "isolation_delay_s",
    "fault_magnitude",
    "final_angles_deg",
    "false_alarms_before_fault",
}


class _Terminal(io.StringIO):
    """A captured standard error that says it is a terminal (tqdm draws its bar there)."""

    def isatty(self) -> bool:
        return True


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """``fdi-repro reproduce`` once, with what it printed on a terminal."""
    d = tmp_path_factory.mktemp("repro")
    out, err = io.StringIO(), _Terminal()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        assert main(["reproduce", "--out", str(d)]) == 0
    return d, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def out_dir(reproduced):
    return reproduced[0]


def test_reproduce_writes_results_figures_and_comparison(out_dir):
    data = json.loads((out_dir / "results.json").read_text())
    assert len(data["eigenvalues"]) == 5
    assert 0.8 < data["explained_variance_2pc"] < 1.0
    assert data["t2_threshold"] == pytest.approx(35.757, abs=1e-3)
    assert data["config"]["loop_delay_samples"] == 5
    assert data["config"]["seed"] == 7 and "training_seed" in data["config"]
    assert data["config"]["loop"]["motor"]["R"] == 2.0
    for name in ("F1a", "F1b"):
        assert KEYS <= set(data[name])
        assert set(data[name]["final_angles_deg"]) == {"R", "Kp"}
    assert data["F1b"]["detection_delay_s"] <= 10.0
    for i in range(1, 6):
        png = (out_dir / f"fig{i}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    # every file written atomically (no temporary left), with the umask's permissions
    names = {"results.json", "comparison.md"} | {f"fig{i}.png" for i in range(1, 6)}
    assert {p.name for p in out_dir.iterdir()} == names
    mask = os.umask(0)
    os.umask(mask)
    assert {stat.S_IMODE((out_dir / n).stat().st_mode) for n in names} == {0o666 & ~mask}


def test_reproduce_shows_its_progress_bar_on_a_terminal(reproduced):
    _, out, err = reproduced
    assert out.startswith("fdi-repro: reproducing with seed 7, loop delay d = 5")
    assert "fig5.png" in err and "7/7" in err  # the bar's steps, the last one done
    assert "Traceback" not in err


def _md_rows(md: str) -> list[dict]:
    """The table rows of comparison.md as dicts (header and separator line dropped)."""
    lines = [ln for ln in md.splitlines() if ln.startswith("| ")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert header == ["section", "quantity", "paper", "ours", "status", "reason"]
    rows = []
    for ln in lines[1:]:
        cells = [c.strip() for c in ln[1:-1].split(" | ")]
        assert len(cells) == len(header), ln
        rows.append(dict(zip(header, cells)))
    return rows


def test_every_status_follows_its_rule_from_the_numbers(out_dir):
    data = json.loads((out_dir / "results.json").read_text())
    rows = data["comparison"]
    assert len(rows) == 13
    for row in rows:
        assert row["status"] in STATUSES, row
        assert row["status"] == expected_status(row, data), row["quantity"]
    # comparison.md shows the same rows with the same (bold) statuses, and the right counts
    md = (out_dir / "comparison.md").read_text()
    md_rows = _md_rows(md)
    assert [(r["quantity"], r["status"]) for r in md_rows] == [
        (r["quantity"], f"**{r['status']}**") for r in rows
    ]
    counts = ", ".join(f"{sum(r['status'] == st for r in rows)} {st}" for st in STATUSES)
    assert md.rstrip().splitlines()[-1] == counts


def test_default_folder_seed_and_quiet_options(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "stderr", _Terminal())  # a bar would show here, but --quiet
    assert main(["reproduce", "--seed", "3", "--quiet"]) == 0
    data = json.loads((tmp_path / "fdi-repro-output" / "results.json").read_text())
    assert data["config"]["seed"] == 3
    assert sys.stderr.getvalue() == ""
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split(":")[0] for ln in lines] == ["  F1a", "  F1b", "fdi-repro"]


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["reproduce", "--seed", "-1"], "--seed"),
        (["reproduce", "--seed", "x"], "--seed"),
        (["reproduce", "--threshold", "magic"], "--threshold"),
        (["reproduce", "--delay", "-2"], "delay"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_arguments_exit_nonzero_with_one_line(argv, needle, tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "fdi_repro.cli", *argv, "--out", str(tmp_path)]
        if argv[0] == "reproduce"
        else [sys.executable, "-m", "fdi_repro.cli", *argv],
        capture_output=True,
        text=True,
    )
    assert p.returncode != 0
    err = p.stderr.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1 and needle in err


def test_reproduce_with_the_structured_scheme(tmp_path):
    """`reproduce --scheme structured`: F1a and F1b isolated by the structured scheme, the
    files written, the numbers those of run_structured on the same records."""
    import json as _json

    from fdi_repro.cli import main

    assert main(["reproduce", "--scheme", "structured", "--out", str(tmp_path)]) == 0
    for name in (
        "results_structured.json",
        "comparison_structured.md",
        "fig2_structured.png",
        "fig3_structured.png",
    ):
        assert (tmp_path / name).stat().st_size > 0
    res = _json.loads((tmp_path / "results_structured.json").read_text())
    assert res["runs"]["F1a"]["label_120s"] == "R+" and res["runs"]["F1b"]["label_120s"] == "R-"
    assert 0.3 < res["runs"]["F1a"]["magnitude"] < 0.7
    table = (tmp_path / "comparison_structured.md").read_text()
    assert "| F1a | detection delay | 30 s |" in table


# ---------------------------------------------------------------- start-up, help and version
HEAVY = ("control", "numba", "scipy", "matplotlib")
PARSE = """
import sys
from fdi_repro.cli import main
try:
    code = main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
heavy = sorted(m for m in {heavy!r} if m in sys.modules)
print("HEAVY", heavy, "CODE", code, file=sys.stderr)
"""


@pytest.mark.parametrize(
    "argv, code",
    [
        (["--help"], 0),
        (["--version"], 0),
        (["reproduce", "--help"], 0),
        (["montecarlo", "--help"], 0),
        (["readings", "--help"], 0),
        ([], 0),
        (["frobnicate"], 2),
        (["reproduce", "--seed", "-1"], 2),
        (["reproduce", "--delay", "-2"], 2),
        (["reproduce", "--threshold", "magic"], 2),
        (["readings", "--seeds", "0"], 2),
        (["readings", "--axes", "bogus"], 2),
        (["readings", "--axes", "delay=9"], 2),
    ],
)
def test_help_and_argument_errors_import_no_numerical_library(argv, code, tmp_path):
    """The parser and the argument checks read only modules of constants: python-control,
    numba, scipy and matplotlib (seconds to import) are never loaded."""
    p = subprocess.run(
        [sys.executable, "-c", PARSE.format(heavy=HEAVY), *argv],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    last = p.stderr.strip().splitlines()[-1]
    assert last == f"HEAVY [] CODE {code}", p.stderr


def test_version_is_the_distributions(capsys):
    from importlib.metadata import version

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out == f"fdi-repro {version('fdi-repro')}\n"


def test_python_dash_m_fdi_repro_is_the_command(tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "fdi_repro", "reproduce", "--seed", "-5"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert p.returncode == 2 and p.stderr == "fdi-repro: error: --seed must be >= 0, got -5\n"
    p = subprocess.run(
        [sys.executable, "-m", "fdi_repro", "--help"], capture_output=True, text=True
    )
    assert p.returncode == 0 and "reproduce" in p.stdout and "--version" in p.stdout


def test_readings_help_lists_every_axis_and_its_values(capsys):
    from fdi_repro.studies.readingaxes import AXES

    with pytest.raises(SystemExit):
        main(["readings", "--help"])
    text = capsys.readouterr().out
    listing = text[text.index("axes and their values") :]
    rows = {}
    for line in listing.splitlines()[1:]:
        if line[2] != " ":  # a new axis; else the continuation of the previous one's values
            name, _, values = line.strip().partition(" ")
            rows[name] = values.strip()
        else:
            rows[name] += " " + line.strip()
    assert rows == {n: ", ".join(a.keys) for n, a in AXES.items()}


# ---------------------------------------------------------------- exit status, --out, Ctrl-C
def _no_work(*args, **kwargs):
    raise AssertionError("the work started before the arguments were checked")


@pytest.mark.parametrize(
    "command",
    [
        ["reproduce"],
        ["montecarlo", "--runs", "1", "--scenarios", "nominal", "--variants", "paper"],
        ["readings", "--seeds", "1", "--axes", "isolate"],
    ],
)
def test_an_unwritable_out_is_refused_before_the_work(command, tmp_path, capsys, monkeypatch):
    import fdi_repro.studies.montecarlo as mc
    import fdi_repro.studies.readingsearch as rs
    import fdi_repro.studies.results as results

    monkeypatch.setattr(results, "reproduce", _no_work)
    monkeypatch.setattr(mc, "build_plan", _no_work)
    monkeypatch.setattr(rs, "search", _no_work)
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    assert main([*command, "--out", str(blocker / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"fdi-repro: error: --out: cannot write into {blocker / 'out'}: ")
    assert len(err.splitlines()) == 1


@pytest.mark.parametrize(
    "exc, code, line",
    [
        (ValueError("the run failed"), 1, "fdi-repro: error: the run failed"),
        (RuntimeError("a worker died"), 1, "fdi-repro: error: a worker died"),
        (OSError(28, "No space left on device"), 1, "fdi-repro: error: [Errno 28] No space"),
        (MemoryError(), 1, "fdi-repro: error: out of memory"),
        (KeyboardInterrupt(), 130, "fdi-repro: interrupted"),
    ],
)
def test_a_failure_of_the_work_exits_1_and_an_interrupt_130(
    exc, code, line, tmp_path, capsys, monkeypatch
):
    import fdi_repro.studies.results as results

    def fail(*args, **kwargs):
        raise exc

    monkeypatch.setattr(results, "reproduce", fail)
    assert main(["reproduce", "--out", str(tmp_path), "--quiet"]) == code
    err = capsys.readouterr().err
    assert err.startswith(line) and len(err.splitlines()) == 1
    assert not list(tmp_path.iterdir())  # nothing half written


def test_ctrl_c_in_a_running_command_is_one_line_and_status_130(tmp_path):
    """SIGINT while ``reproduce`` computes (inside the compiled kernels, most of the time)."""
    import signal
    import time

    proc = subprocess.Popen(
        [sys.executable, "-m", "fdi_repro", "reproduce", "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    first = proc.stdout.readline()  # printed once the arguments are checked: the work starts
    assert first.startswith("fdi-repro: reproducing"), first
    time.sleep(2.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 130
    assert err.strip().splitlines()[-1] == "fdi-repro: interrupted" and "Traceback" not in err
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left


# ---------------------------------------------------------------- montecarlo: memory
def test_montecarlo_refuses_a_table_that_cannot_fit_before_the_work(tmp_path, capsys, monkeypatch):
    import fdi_repro.studies.montecarlo as mc

    monkeypatch.setattr(mc, "build_plan", _no_work)
    argv = ["montecarlo", "--runs", "1000000000", "--out", str(tmp_path), "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    S, V = len(mc.DEFAULT_SCENARIOS), len(mc.DEFAULT_VARIANTS)
    assert err.startswith(
        f"fdi-repro: error: --runs: 1000000000 runs x {S} scenarios x {V} variants"
    )
    assert "runs fit" in err and len(err.splitlines()) == 1


def test_the_memory_check_gives_the_largest_run_count_that_fits():
    from fdi_repro.clichecks import MC_BYTES_PER_ROW, check_table_fits

    available = 10 * 3 * 4 * MC_BYTES_PER_ROW + 7
    check_table_fits(10, 3, 4, available)  # fits exactly
    with pytest.raises(
        ValueError, match=r"^--runs: 11 runs x 3 scenarios x 4 variants .* at most 10 runs fit"
    ):
        check_table_fits(11, 3, 4, available)
    check_table_fits(10**12, 3, 4, None)  # the system does not say: not checked
