"""The fdi-repro command: outputs, JSON keys and one-line errors."""

import json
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


@pytest.fixture(scope="module")
def out_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("repro")
    assert main(["reproduce", "--out", str(d)]) == 0
    return d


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


def test_default_folder_and_seed_option(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["reproduce", "--seed", "3"]) == 0
    data = json.loads((tmp_path / "fdi-repro-output" / "results.json").read_text())
    assert data["config"]["seed"] == 3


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


def test_reproduce_with_the_structured_scheme(tmp_path, monkeypatch):
    """`reproduce --scheme structured`: F1a and F1b isolated by the structured scheme, the
    files written, the numbers those of run_structured on the same records."""
    import json as _json

    import numpy as np

    from fdi_repro.cli import main
    from fdi_repro.schemes import structured

    seen = []  # what run_structured was given and returned during the command

    def spy(record, model, *args, **kwargs):
        res = real(record, model, *args, **kwargs)
        seen.append((record, res))
        return res

    real = structured.run_structured
    monkeypatch.setattr(structured, "run_structured", spy)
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
    (rec, out) = seen[0]
    for i, name in enumerate(("F1a", "F1b")):
        kf = rec.configs[i].fault_step(rec.configs[i].faults[0])
        delay = (np.flatnonzero(out.onset[i, kf:])[0]) * rec.Ts  # first onset after the fault
        assert res["runs"][name]["detection_delay_s"] == pytest.approx(delay)
        (row,) = [r for r in table.splitlines() if r.startswith(f"| {name} | detection delay |")]
        assert row.endswith(f" | {delay:.1f} s |"), row  # the last column: the scheme's delay
