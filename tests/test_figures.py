"""Tests of fdi_repro.figures (paper Figs. 1-5 and the loop-delay figure).

The figures are checked through their structure (number of axes, key artists) and the
``fig.fdi_data`` dictionaries they document, against numbers recomputed here from the result
record.  One small diagnosis result (F1a and F1b, seed 7, full 1200 s: < 1 s) serves the module.
"""

import re
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402

from fdi_repro import figures  # noqa: E402
from fdi_repro.isolate.influence_matrix import direct_angles  # noqa: E402
from fdi_repro.studies.experiments import FAULT_TIME, run_experiments, setup  # noqa: E402


@pytest.fixture(scope="module")
def res():
    s = setup()
    return run_experiments(["F1a", "F1b"], [7, 7], s)


def _hlines_at(ax, value):
    """Lines of ``ax`` that are horizontal at ``value`` (ydata constant == value)."""
    out = []
    for ln in ax.get_lines():
        y = np.asarray(ln.get_ydata(), dtype=float)
        if y.size and np.allclose(y, value):
            out.append(ln)
    return out


def _vlines_at(ax, value):
    out = []
    for ln in ax.get_lines():
        x = np.asarray(ln.get_xdata(), dtype=float)
        if x.size == 2 and np.allclose(x, value):
            out.append(ln)
    return out


# --------------------------------------------------------------------------- Fig. 1
def test_fig1_block_diagram():
    n0 = len(plt.get_fignums())
    fig = figures.fig1_block_diagram()
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 1
    texts = " ".join(t.get_text() for t in fig.axes[0].texts)
    for word in (
        "D/A",
        "A/D",
        "DC motor",
        "PI controller",
        "Supervision",
        "w(t)",
        "v(t)",
        "u(k)",
        "y(k)",
        "r(k)",
        "z^{-d}",
        "our addition",
    ):
        assert word in texts, word
    # no typed chapter number: the book numbers its chapters itself
    assert not re.search(r"\bCh(apter|\.)\s*\d", texts), texts
    assert len(plt.get_fignums()) == n0  # not registered with pyplot


# --------------------------------------------------------------------------- Figs. 2-3
def test_fig_signals_panels_threshold_and_truth(res):
    fig = figures.fig_signals(res, 1)
    assert isinstance(fig, Figure)
    axs = fig.axes
    assert len(axs) == 8
    d = fig.fdi_data
    assert d["limit"] == pytest.approx(res.nominal.limit)
    assert d["panels"][3] == "cd(k)"
    # the cd panel holds a line at the threshold value
    assert len(_hlines_at(axs[3], res.nominal.limit)) == 1
    # a vertical fault line at 840 s in every panel
    assert d["fault"]["time"] == pytest.approx(FAULT_TIME)
    for ax in axs:
        assert _vlines_at(ax, FAULT_TIME), ax.get_ylabel()
    # angles panel: 0..180 deg, one line per influence vector with a legend entry
    assert axs[4].get_ylim() == (0, 180)
    labels = [t.get_text() for t in axs[4].get_legend().get_texts()]
    assert labels == ["iv1 (R)", "iv2 (Kp)"]
    # F1b: R -> 0.5 R, true dgamma -0.5 and true fi -1 (R is imx column 0)
    assert d["fault"]["dgamma"] == pytest.approx(-0.5)
    assert d["fault"]["fi"] == -1
    true_fm = [ln for ln in axs[5].get_lines() if ln.get_linestyle() == ":"]
    assert len(true_fm) == 1
    t = np.asarray(true_fm[0].get_xdata())
    y = np.asarray(true_fm[0].get_ydata())
    assert np.all(y[t < FAULT_TIME] == 0) and np.allclose(y[t >= FAULT_TIME], -0.5)
    true_fi = [ln for ln in axs[7].get_lines() if ln.get_linestyle() == ":"]
    assert set(np.unique(true_fi[0].get_ydata())) == {-1, 0}
    true_fd = [ln for ln in axs[6].get_lines() if ln.get_linestyle() == ":"]
    assert set(np.unique(true_fd[0].get_ydata())) == {0, 1}
    # the detection time is the first onset after the fault
    k = res.record.configs[1].fault_step(res.record.configs[1].faults[0])
    onset = np.flatnonzero(res.onset[1, k:])
    assert d["detection_time"] == pytest.approx(res.t[k + onset[0]])


@pytest.mark.parametrize("scale", ["linear", "log"])
def test_fig_signals_cd_scales(res, scale):
    fig = figures.fig_signals(res, 0, cd_scale=scale)
    assert fig.axes[3].get_yscale() == scale
    assert _hlines_at(fig.axes[3], res.nominal.limit)


def _drawn_x(ax):
    """Time values of the solid data lines of ``ax`` (dotted truth and markers excluded)."""
    xs = [
        np.asarray(ln.get_xdata(), dtype=float)
        for ln in ax.get_lines()
        if ln.get_linestyle() == "-" and len(ln.get_xdata()) > 2
    ]
    return np.concatenate(xs) if xs else np.array([])


def test_fig_signals_mask_isolation_starts_at_the_first_onset(res):
    full = figures.fig_signals(res, 0)
    masked = figures.fig_signals(res, 0, mask_isolation=True)
    k_on = int(np.flatnonzero(res.onset[0])[0])
    assert full.fdi_data["isolation_shown_from"] == pytest.approx(res.t[0])
    assert masked.fdi_data["isolation_shown_from"] == pytest.approx(res.t[k_on])
    for panel in (4, 5):  # an(k), fm(k)
        x = _drawn_x(masked.axes[panel])
        assert x.min() == pytest.approx(res.t[k_on])
        assert _drawn_x(full.axes[panel]).min() == pytest.approx(res.t[0])
        # the data drawn are the result's own, from the onset on
        line = [
            ln
            for ln in masked.axes[panel].get_lines()
            if ln.get_linestyle() == "-" and len(ln.get_xdata()) > 2
        ][0]
        sig = res.an if panel == 4 else res.fm
        np.testing.assert_array_equal(line.get_ydata(), sig[0, k_on:, 0])
        texts = " ".join(t.get_text() for t in masked.axes[panel].texts)
        assert "not drawn before the first detection" in texts
    # the other panels are unchanged
    for panel in (0, 1, 2, 3, 6, 7):
        np.testing.assert_array_equal(_drawn_x(masked.axes[panel]), _drawn_x(full.axes[panel]))
    # the paper's figures mask by default, and can be asked not to
    assert figures.fig2(res, 0).fdi_data["isolation_shown_from"] == pytest.approx(res.t[k_on])
    assert figures.fig3(res, 1, mask_isolation=False).fdi_data[
        "isolation_shown_from"
    ] == pytest.approx(res.t[0])
    with pytest.raises(ValueError, match=r"^mask_isolation must be a bool"):
        figures.fig_signals(res, 0, mask_isolation="yes")


def test_fig_signals_mask_without_any_detection():
    s = setup()
    quiet = run_experiments(["nominal"], [7], s)
    assert not quiet.onset.any()  # seed 7 has no false alarm at the paper's limit
    fig = figures.fig_signals(quiet, 0, mask_isolation=True)
    assert fig.fdi_data["isolation_shown_from"] is None
    assert _drawn_x(fig.axes[4]).size == 0
    assert "no detection" in " ".join(t.get_text() for t in fig.axes[4].texts)


def test_fig2_fig3_captions(res):
    assert figures.fig2(res, 0).get_suptitle() == "Signals for fault F1a."
    assert figures.fig3(res, 1).get_suptitle() == "Signals for fault F1b."


# --------------------------------------------------------------------------- Fig. 4
def test_fig4_scores(res):
    fig = figures.fig4_scores(res, 1)
    assert len(fig.axes) == 1
    ax = fig.axes[0]
    d = fig.fdi_data
    lam = res.nominal.pca.eigenvalues[:2]
    lim = res.nominal.limit
    ell = [p for p in ax.patches if isinstance(p, Ellipse)]
    assert len(ell) == 1
    assert ell[0].width == pytest.approx(2 * np.sqrt(lim * lam[0]))
    assert ell[0].height == pytest.approx(2 * np.sqrt(lim * lam[1]))
    assert d["semi_axes"] == pytest.approx(tuple(np.sqrt(lim * lam)))
    # with a = 2 the centroid's normalised radius is cd(k): the detector's statistic
    c = d["centroids"]
    k = d["centroid_steps"]
    assert res.nominal.pca.n_components == 2
    np.testing.assert_allclose((c**2 / lam).sum(axis=1), res.cd[1, k], rtol=1e-8, atol=1e-9)
    assert ax.get_xlabel().startswith("$t_1$") and ax.get_ylabel().startswith("$t_2$")


def test_fig4_into_given_axes(res):
    fig = Figure()
    ax = fig.add_subplot()
    assert figures.fig4_scores(res, 0, ax=ax) is fig
    with pytest.raises(ValueError, match=r"^ax must be a matplotlib Axes"):
        figures.fig4_scores(res, 0, ax="nope")


# --------------------------------------------------------------------------- Fig. 5
def test_fig5_arrows_end_at_dtheta(res):
    fig = figures.fig5_influence(res, 1)
    assert len(fig.axes) == 1
    ax = fig.axes[0]
    d = fig.fdi_data
    n = int(round(30.0 / res.record.Ts))
    theta = res.theta[1, -n:].mean(axis=0)
    nom = res.nominal.theta_nom
    np.testing.assert_allclose(d["dth_full"], theta - nom)
    np.testing.assert_allclose(d["theta_nom"], nom[:2])
    np.testing.assert_allclose(d["dth"], (theta - nom)[:2])
    # F1b: |dgamma| = 0.5 scales the influence vectors
    assert d["iv_scale"] == pytest.approx(0.5)
    for j, name in enumerate(res.imx.names):
        np.testing.assert_allclose(d["iv_ends"][name], nom[:2] + 0.5 * res.imx.Omega[:2, j])
    # the arrows drawn: one annotation with an arrow per influence vector + dth, from thnom
    arrows = [a for a in ax.texts if getattr(a, "arrow_patch", None) is not None]
    assert len(arrows) == res.imx.p + 1
    tips = np.array([a.xy for a in arrows])
    assert np.any(np.all(np.isclose(tips, nom[:2] + d["dth"]), axis=1))
    for a in arrows:
        np.testing.assert_allclose(a.xyann, nom[:2])
    # labels of the paper
    labels = {t.get_text() for t in ax.texts}
    assert {"thnom", "dth", "iv1 (R)", "iv2 (Kp)"} <= labels
    # the annotated angle is the isolation's direct angle to iv1 in the full space
    assert d["angle_full_deg"] == pytest.approx(direct_angles(theta - nom, res.imx)[0])


def test_fig5_other_plane_and_time(res):
    fig = figures.fig5_influence(res, 0, plane=("a2", "a3"), at=1000.0)
    d = fig.fdi_data
    k = int(np.argmin(np.abs(res.t - 1000.0)))
    np.testing.assert_allclose(d["theta"], res.theta[0, k, [1, 2]])
    assert d["at"] == pytest.approx(res.t[k])
    assert fig.axes[0].get_xlabel() == "a2" and fig.axes[0].get_ylabel() == "a3"
    with pytest.raises(ValueError, match=r"^at must be a time in"):
        figures.fig5_influence(res, 0, at=5000.0)


@pytest.mark.parametrize(
    "plane", [("a1", "a1"), ("a1", "zz"), "a1a2", ("a1",), ("a1", "a2", "a3"), (1, 2)]
)
def test_fig5_bad_plane(res, plane):
    with pytest.raises(ValueError, match=r"^plane must be"):
        figures.fig5_influence(res, 0, plane=plane)


# --------------------------------------------------------------------------- run checks
@pytest.mark.parametrize(
    "fn",
    [
        figures.fig_signals,
        figures.fig2,
        figures.fig3,
        figures.fig4_scores,
        figures.fig5_influence,
        figures.true_fault,
    ],
)
@pytest.mark.parametrize("run", [-1, 2, 1.0, True, "0"])
def test_bad_run(res, fn, run):
    with pytest.raises(ValueError, match=r"^run must be an int"):
        fn(res, run)


def test_bad_result():
    with pytest.raises(ValueError, match=r"^result must be a DiagnosisResult"):
        figures.fig_signals(object(), 0)


# --------------------------------------------------------------------------- loop delay
def _rows():
    return [
        SimpleNamespace(
            delay=d,
            relay_Kp=14.0 / (1 + 2 * d),
            relay_Ti=1.0 + d,
            zn_Kp=16.0 / (1 + 2 * d),
            zn_Ti=1.1 + d,
            rho_nominal=0.96,
            rho_R_up=0.965,
            rho_R_down=0.95 + 0.01 * d,
        )
        for d in range(8)
    ]


def test_fig_loop_delay():
    fig = figures.fig_loop_delay(_rows()[::-1])  # order of the rows does not matter
    assert len(fig.axes) == 3
    assert _hlines_at(fig.axes[0], 1.69)
    assert _hlines_at(fig.axes[1], 6.42)
    assert _hlines_at(fig.axes[2], 1.0)
    np.testing.assert_array_equal(fig.fdi_data["delay"], np.arange(8))
    legend = " ".join(t.get_text() for t in fig.axes[0].get_legend().get_texts())
    # 0.4 Ku / 0.8 Tu is the modified Ziegler-Nichols rule of the paper's ref. [1]
    assert "modified Ziegler–Nichols (0.4 Ku)" in legend and "Åström" not in legend
    assert len(fig.axes[2].get_lines()) >= 4  # R, 1.5 R, 0.5 R, limit
    with pytest.raises(ValueError, match=r"^rows must not be empty"):
        figures.fig_loop_delay([])
    with pytest.raises(ValueError, match=r"^rows: each row needs the fields"):
        figures.fig_loop_delay([SimpleNamespace(delay=0)])


# --------------------------------------------------------------------------- saving
def test_save_png(tmp_path):
    p = tmp_path / "fig1.png"
    figures.save(figures.fig1_block_diagram(), p)
    data = p.read_bytes()
    assert len(data) > 1000 and data[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match=r"^fig must be a matplotlib Figure"):
        figures.save("not a figure", tmp_path / "x.png")


def test_path_argument_saves(res, tmp_path):
    p = tmp_path / "fig5.png"
    fig = figures.fig5_influence(res, 1, path=p)
    assert isinstance(fig, Figure) and p.stat().st_size > 1000


def test_fig4_with_one_component_draws_the_threshold_interval():
    from fdi_repro.schemes.paper.config import DiagnosisConfig
    from fdi_repro.studies.experiments import run_experiments, setup

    s1 = setup(diagnosis=DiagnosisConfig(n_components=1))
    res1 = run_experiments(["F1b"], [7], s1)
    fig = figures.fig4_scores(res1, 0)
    d = fig.fdi_data
    assert len(d["lambdas"]) == 1
    assert d["semi_axes"][0] == pytest.approx(np.sqrt(d["limit"] * d["lambdas"][0]))
    np.testing.assert_allclose(
        d["centroids"][:, 0] ** 2 / d["lambdas"][0], res1.cd[0, d["centroid_steps"]], rtol=1e-9
    )


# --------------------------------------------------------------------------- distributions
def test_ecdf_counts_runs_without_a_value():
    x, p, n = figures.ecdf([3.0, np.nan, 1.0, 2.0])
    np.testing.assert_array_equal(x, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(p, [0.25, 0.5, 0.75])  # tops out at 3 of 4 runs
    assert n == 4
    with pytest.raises(ValueError, match=r"^values contains inf"):
        figures.ecdf([1.0, np.inf])


def test_fig_ecdfs_draws_each_group_and_the_reference_lines():
    rng = np.random.default_rng(0)
    a = rng.normal(2.0, 1.0, 50)
    b = np.r_[rng.normal(5.0, 1.0, 30), np.full(20, np.nan)]
    pans = [
        figures.EcdfPanel("delay", {"A": a, "B": b}, "s", paper=30.0, truth=1.0, log=False),
        figures.EcdfPanel("angle", {"A": a}, "deg"),
    ]
    fig = figures.fig_ecdfs(pans, ncols=2, title="t")
    assert len(fig.axes) == 2
    d = fig.fdi_data["panels"]
    gb = d[0]["groups"]["B"]
    assert gb["n"] == 50 and gb["finite"] == 30
    assert gb["median"] == pytest.approx(np.median(b[:30]))
    assert gb["p"][-1] == pytest.approx(0.6)
    # the step curves end at the fractions of runs with a value
    tops = sorted(
        round(float(np.max(ln.get_ydata())), 6)
        for ln in fig.axes[0].get_lines()
        if len(ln.get_ydata()) > 2
    )
    assert tops == [0.6, 1.0]
    assert _vlines_at(fig.axes[0], 30.0) and _vlines_at(fig.axes[0], 1.0)
    assert not _vlines_at(fig.axes[1], 30.0)
    legend = " ".join(t.get_text() for t in fig.axes[0].get_legend().get_texts())
    assert "B: 30/50" in legend and "paper: 30" in legend


@pytest.mark.parametrize(
    "kwargs, msg",
    [
        (dict(samples={}), r"^samples must be a non-empty mapping"),
        (dict(samples={"A": []}), r"^samples\['A'\] must be a non-empty 1-D array"),
        (dict(samples={"A": [1.0, np.inf]}), r"^samples\['A'\] contains inf"),
        (dict(samples={"A": [1.0]}, paper=np.nan), r"^paper must be a finite number"),
    ],
)
def test_ecdf_panel_validation(kwargs, msg):
    with pytest.raises(ValueError, match=msg):
        figures.EcdfPanel("t", **kwargs)


def test_fig_ecdfs_validation():
    with pytest.raises(ValueError, match=r"^panels must be a non-empty sequence"):
        figures.fig_ecdfs([])
    with pytest.raises(ValueError, match=r"^ncols must be a positive int"):
        figures.fig_ecdfs([figures.EcdfPanel("t", {"A": [1.0]})], ncols=0)
