"""fdi_repro.studies.stored: chosen columns of a Monte Carlo result, written and read back."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_repro.studies import montecarlo as mc
from fdi_repro.studies.stored import BASE_COLUMNS, load_runs, save_runs

SCEN = ["nominal", "R*1.5", "Kp*0.5"]
VAR = ["paper", "signal-pca"]


@pytest.fixture(scope="module")
def plan():
    return mc.build_plan(SCEN, VAR)


@pytest.fixture(scope="module")
def result(plan):
    return mc.run_montecarlo(3, plan=plan)


def test_round_trip_keeps_the_columns_and_the_roc_scores(result, plan, tmp_path):
    cols = ("label_end", "detection_delay_s", "magnitude", "detected")
    path = save_runs(result, tmp_path / "runs.npz", cols, roc=("T2", "signal-pca T2"))
    back = load_runs(path, plan)
    assert list(back.table) == list(dict.fromkeys([*BASE_COLUMNS, *cols]))
    for c in back.table:
        a, b = result.table[c], back.table[c]
        if a.dtype == object:
            assert list(a) == list(b), c  # strings: the same labels, in the same rows
        else:
            np.testing.assert_array_equal(a, b, err_msg=c)  # numbers bit for bit (NaN too)
    assert back.n_runs == 3 and back.seed == result.seed
    assert set(back.roc) == {"T2", "signal-pca T2"}
    for m in back.roc:
        for part in mc.ROC_PARTS:
            np.testing.assert_array_equal(back.roc[m][part], result.roc[m][part])
    assert list(back.roc_scenario) == list(result.roc_scenario)
    assert back.roc_limits == {m: result.roc_limits[m] for m in back.roc}
    # the reader's selections work on the loaded result as on the original
    np.testing.assert_array_equal(
        back.column("detection_delay_s", "paper", "R*1.5"),
        result.column("detection_delay_s", "paper", "R*1.5"),
    )


def test_a_file_is_read_only_against_its_own_plan(result, tmp_path):
    path = save_runs(result, tmp_path / "runs.npz", ["label_end"])
    with pytest.raises(ValueError, match=r"^plan: the file holds the scenarios"):
        load_runs(path, mc.build_plan(["nominal", "R*1.5"], VAR))
    with pytest.raises(ValueError, match=r"^plan: the file holds the schemes"):
        load_runs(path, mc.build_plan(SCEN, ["paper"]))
    with pytest.raises(ValueError, match=r"^path: no stored runs"):
        load_runs(tmp_path / "missing.npz", mc.build_plan(SCEN, VAR))
    with pytest.raises(ValueError, match=r"^plan must be a MonteCarloPlan"):
        load_runs(path, "plan")


def test_bad_arguments_name_the_argument(result, tmp_path):
    with pytest.raises(ValueError, match=r"^result must be a MonteCarloResult"):
        save_runs({}, tmp_path / "x.npz", ["label_end"])
    with pytest.raises(ValueError, match=r"^columns: 'nope' is not a column"):
        save_runs(result, tmp_path / "x.npz", ["nope"])
    with pytest.raises(ValueError, match=r"^roc: 'nope' is not a ROC statistic"):
        save_runs(result, tmp_path / "x.npz", ["label_end"], roc=["nope"])
    with pytest.raises(ValueError, match=r"^columns and roc must be sequences"):
        save_runs(result, tmp_path / "x.npz", "label_end")
    with pytest.raises(ValueError, match=r"^path must be a path"):
        save_runs(result, 3, ["label_end"])
