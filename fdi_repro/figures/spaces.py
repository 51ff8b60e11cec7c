"""Figures in the scores and parameter spaces: paper Figs. 4 (PCA scores) and 5 (influence vectors).

=====================  =====================================================================
Function               Figure
=====================  =====================================================================
fig4_scores            Fig. 4: PCA scores and the T^2 threshold ellipse of eq. (7)
fig5_influence         Fig. 5: influence vectors and feature deviation in the {a1; a2} plane
=====================  =====================================================================

Drawn from a :class:`fdi_repro.schemes.paper.diagnosis.DiagnosisResult`, never re-running an
algorithm; re-exported by :mod:`fdi_repro.figures`.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from os import PathLike
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse

from ..detect.window import window_centroids
from ..isolate.influence_matrix import direct_angles
from ..schemes.paper.diagnosis import DiagnosisResult
from .base import arm_step, check_result, check_run, iv_color, maybe_save, set_data, true_fault

__all__ = ["fig4_scores", "fig5_influence"]


def fig4_scores(
    result: DiagnosisResult,
    run: int = 0,
    ax: Axes | None = None,
    *,
    path: str | PathLike | None = None,
) -> Figure:
    """Evolution of the PCA scores and the threshold ellipse, paper Fig. 4 (Sec. II.D, IV.A).

    Draws, in the plane of the first two scores ``(t1, t2)`` (eq. 6): the nominal training
    scores as a light cloud; the run's scores ``t(k)`` after start-up, blue before the fault and
    red after it; the trajectory of the sliding-window centroid (mean of the last ``L``
    scores, :func:`fdi_repro.detect.window.window_centroids`) -- the point the detector actually
    tests; and the threshold ellipse ``t1^2/lambda1 + t2^2/lambda2 = limit`` of eq. (7)
    (``lambda`` from ``result.nominal.pca.eigenvalues``, ``limit`` the detection threshold).
    The start of the plotted record (end of the RLS start-up), the fault instant and the end
    of the run are marked.

    Parameters
    ----------
    result : DiagnosisResult
        With a one-component PCA model the figure shows ``t1(k)`` against time and the
        threshold interval instead of the plane.
    run : int
        Run to draw, ``0 <= run < result.n_runs``.
    ax : matplotlib.axes.Axes, optional
        Draw into this axes (its figure is returned: for an axes of a subfigure, the figure
        that holds the subfigure); default a new 7 x 5.5 in figure.
    path : str or path-like, optional
        If given, also save the figure there.

    Returns
    -------
    matplotlib.figure.Figure
        One axes (when ``ax`` is None).  ``fig.fdi_data``: ``run``, ``limit``, ``lambdas``
        (lambda1, lambda2), ``semi_axes`` (``sqrt(limit * lambda_i)``), ``centroids`` (the
        plotted centroid trajectory, shape (n, 2)) and ``centroid_steps`` (their sample
        indices).

    Notes
    -----
    With ``a = 2`` the squared normalised radius of a centroid is exactly ``cd(k)``, so the
    centroid trajectory leaves the ellipse exactly when ``fd(k)`` becomes True.  With ``a > 2``
    the ellipse is the section ``t3 = ... = 0`` of the threshold ellipsoid.
    """
    result = check_result(result)
    run = check_run(result, run)
    pca = result.nominal.pca
    if ax is None:
        fig = Figure(figsize=(7, 5.5), layout="constrained")
        ax = fig.add_subplot()
    elif isinstance(ax, Axes):
        root = ax.get_figure(root=True)  # an axes of a SubFigure: the figure that is saved
        if root is None:
            raise ValueError("ax must belong to a figure")
        fig = root
    else:
        raise ValueError(f"ax must be a matplotlib Axes or None, got {type(ax).__name__}")
    if pca.n_components < 2:
        return maybe_save(_fig4_one_component(result, run, fig, ax), path)
    lam = np.asarray(pca.eigenvalues[:2], dtype=float)
    limit = float(result.nominal.limit)
    tf = true_fault(result, run)
    L = result.config.window
    K = result.scores.shape[1]
    k0 = min(arm_step(result), K - 1)
    kf = tf["step"] if tf["step"] is not None else K

    nom = pca.transform(result.nominal.samples)[:, :2]
    ax.plot(
        nom[:, 0],
        nom[:, 1],
        ".",
        ms=2,
        color="0.8",
        alpha=0.5,
        rasterized=True,
        label="nominal training scores",
        zorder=1,
    )
    sc = result.scores[run, :, :2]
    ax.plot(
        sc[k0:kf, 0],
        sc[k0:kf, 1],
        ".",
        ms=2.5,
        color="tab:blue",
        alpha=0.6,
        label="scores before fault",
        zorder=2,
    )
    if kf < K:
        ax.plot(
            sc[kf:, 0],
            sc[kf:, 1],
            ".-",
            ms=2.5,
            lw=0.3,
            color="tab:red",
            alpha=0.6,
            label="scores after fault",
            zorder=3,
        )
    cent, valid = window_centroids(result.scores[run], L)
    kc = np.arange(K)[valid & (np.arange(K) >= k0 + L - 1)]
    cxy = cent[kc, :2]
    ax.plot(
        cxy[:, 0], cxy[:, 1], "-", lw=1.1, color="k", label=f"window centroid (L = {L})", zorder=4
    )
    ell = Ellipse(
        (0, 0),
        2 * np.sqrt(limit * lam[0]),
        2 * np.sqrt(limit * lam[1]),
        fill=False,
        ec="tab:green",
        lw=1.8,
        zorder=5,
        label=f"threshold $t_1^2/\\lambda_1 + t_2^2/\\lambda_2$ = {limit:.3g}",
    )
    ax.add_patch(ell)
    ax.plot(
        *sc[k0],
        "o",
        ms=7,
        mfc="none",
        mec="tab:blue",
        mew=1.5,
        zorder=6,
        label=f"start (t = {result.t[k0]:.0f} s)",
    )
    if kf < K:
        ax.plot(
            *sc[kf],
            "X",
            ms=9,
            color="tab:red",
            mec="k",
            mew=0.6,
            zorder=6,
            label=f"fault instant (t = {result.t[kf]:.0f} s)",
        )
    ax.plot(
        *sc[-1],
        "s",
        ms=7,
        mfc="white",
        mec="k",
        mew=1.2,
        zorder=6,
        label=f"end (t = {result.t[-1]:.0f} s)",
    )
    # fit the view to everything drawn, including the ellipse
    a1, a2 = np.sqrt(limit * lam)
    xs = np.concatenate([sc[k0:, 0], [-a1, a1]])
    ys = np.concatenate([sc[k0:, 1], [-a2, a2]])
    px, py = 0.05 * np.ptp(xs), 0.05 * np.ptp(ys)
    ax.set_xlim(xs.min() - px, xs.max() + px)
    ax.set_ylim(ys.min() - py, ys.max() + py)
    ax.axhline(0, color="0.7", lw=0.5, zorder=0)
    ax.axvline(0, color="0.7", lw=0.5, zorder=0)
    ax.set_xlabel("$t_1$ (first principal component)")
    ax.set_ylabel("$t_2$ (second principal component)")
    what = (
        "nominal run"
        if tf["time"] is None
        else f"{tf['parameter']} → {tf['factor']:g} {tf['parameter']}"
    )
    ax.set_title(f"Evolution of PCA scores, run {run} ({what})")
    ax.legend(
        loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False, markerscale=1.5
    )
    ax.grid(True, lw=0.3, alpha=0.5)
    set_data(
        fig,
        dict(
            run=run,
            limit=limit,
            lambdas=tuple(lam.tolist()),
            semi_axes=(float(a1), float(a2)),
            centroids=cxy.copy(),
            centroid_steps=kc,
        ),
    )
    return maybe_save(fig, path)


def _fig4_one_component(result: DiagnosisResult, run: int, fig: Figure, ax: Axes) -> Figure:
    """Fig. 4 when the PCA keeps one component: ``t1(k)`` and the band ``|t1| <= sqrt(limit l1)``.

    (With ``a = 1`` the "ellipse" of eq. (7) is an interval; e.g. a loop delay ``d = 4``.)
    """
    lam1 = float(result.nominal.pca.eigenvalues[0])
    limit = float(result.nominal.limit)
    L = result.config.window
    K = result.scores.shape[1]
    k0 = min(arm_step(result), K - 1)
    t = result.t
    sc = result.scores[run, :, 0]
    cent, valid = window_centroids(result.scores[run], L)
    kc = np.arange(K)[valid & (np.arange(K) >= k0 + L - 1)]
    half = float(np.sqrt(limit * lam1))
    ax.plot(t[k0:], sc[k0:], ".", ms=2, color="tab:blue", alpha=0.5, label="score $t_1(k)$")
    ax.plot(t[kc], cent[kc, 0], "-", lw=1.1, color="k", label=f"window centroid (L = {L})")
    for sgn in (1, -1):
        ax.axhline(
            sgn * half,
            color="tab:green",
            lw=1.8,
            label=f"threshold $t_1^2/\\lambda_1$ = {limit:.3g}" if sgn > 0 else None,
        )
    tf = true_fault(result, run)
    if tf["time"] is not None:
        ax.axvline(tf["time"], color="tab:red", lw=0.8, ls=":", label="fault")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("$t_1$ (the only retained component)")
    ax.set_title(f"Evolution of the PCA score, run {run} (one component retained)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    ax.grid(True, lw=0.3, alpha=0.5)
    set_data(
        fig,
        dict(
            run=run,
            limit=limit,
            lambdas=(lam1,),
            semi_axes=(half,),
            centroids=cent[kc, :1].copy(),
            centroid_steps=kc,
        ),
    )
    return fig


def _check_plane(result: DiagnosisResult, plane: Any) -> tuple[int, int, tuple[str, str]]:
    names = result.config.order.names
    ok = (
        isinstance(plane, (tuple, list))
        and len(plane) == 2
        and all(isinstance(p, str) for p in plane)
    )
    if not ok or plane[0] not in names or plane[1] not in names or plane[0] == plane[1]:
        raise ValueError(
            f"plane must be two different ARX parameter names from {names}, got {plane!r}"
        )
    return names.index(plane[0]), names.index(plane[1]), (plane[0], plane[1])


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    # the isolation's own angle (one implementation); 90 deg when either vector is zero
    if not np.any(b):
        return 90.0
    return float(direct_angles(a, b[:, None])[0])


def fig5_influence(
    result: DiagnosisResult,
    run: int = 0,
    plane: Sequence[str] = ("a1", "a2"),
    at: float | None = None,
    *,
    tail: float = 30.0,
    path: str | PathLike | None = None,
) -> Figure:
    """Influence vectors and feature deviation in a plane of ARX parameters, paper Fig. 5.

    In the plane ``plane`` of two ARX parameters: the nominal parameters ``theta_nom``
    ("thnom"); the influence vectors ``Omega_j`` drawn from ``theta_nom`` ("iv1 (R)",
    "iv2 (Kp)", numbered in ``imx`` order), each scaled by the true fault size ``|Delta gamma|``
    (0.5 when the run has no fault) so that they compare with ``Delta theta`` (eq. 11); the
    feature deviation ``Delta theta = theta - theta_nom`` ("dth"); and, in light grey, the
    trajectory ``theta(k)`` after the fault.  The angle between dth and iv1 is annotated, both
    in the full parameter space (the angle the isolation uses, ``an(k)``) and within the
    plane (what the picture shows).

    Parameters
    ----------
    result : DiagnosisResult
    run : int
        Run to draw, ``0 <= run < result.n_runs``.
    plane : pair of str
        Two different names of ``result.config.order.names`` (paper: ``("a1", "a2")``; also
        ``("a1", "a3")``, ``("a2", "a3")``...).
    at : float, optional
        Time [s] at which ``theta`` is taken (nearest sample).  Default: the mean ``theta``
        over the last ``tail`` seconds of the run.
    tail : float
        Averaging span of the default ``at`` [s].
    path : str or path-like, optional
        If given, also save the figure there.

    Returns
    -------
    matplotlib.figure.Figure
        One axes.  ``fig.fdi_data``: ``run``, ``plane``, ``theta_nom`` (2,), ``theta`` (2,)
        (the tip of dth), ``dth`` (2,) and ``dth_full`` (m,) (``theta - theta_nom``),
        ``iv_scale`` (the factor applied to the influence vectors), ``iv_ends`` (dict name ->
        (2,) tip of each scaled vector), ``angle_full_deg`` and ``angle_plane_deg`` (dth vs.
        iv1), ``angle_iv1_iv2_deg`` (separation of the first two templates in the full space,
        None with one influence vector), and ``at`` (the time used, or the averaging span
        ``(t0, t1)`` of the samples averaged).
    """
    result = check_result(result)
    run = check_run(result, run)
    i, j, plane = _check_plane(result, plane)
    t = result.t
    K = len(t)
    th_all = result.theta[run]
    if at is None:
        tail = float(tail)
        if not (np.isfinite(tail) and tail > 0):
            raise ValueError(f"tail must be a positive number of seconds, got {tail!r}")
        n = max(1, min(K, int(round(tail / result.record.Ts))))
        theta = th_all[-n:].mean(axis=0)
        at_used: Any = (float(t[-n]), float(t[-1]))
        dth_label = f"dth (mean over {t[-1] - t[-n] + result.record.Ts:g} s)"
    else:
        if isinstance(at, bool) or not isinstance(at, numbers.Real) or not (t[0] <= at <= t[-1]):
            raise ValueError(f"at must be a time in [{t[0]:g}, {t[-1]:g}] s, got {at!r}")
        k = int(np.argmin(np.abs(t - at)))
        theta = th_all[k]
        at_used = float(t[k])
        dth_label = f"dth (t = {t[k]:g} s)"
    nom = np.asarray(result.nominal.theta_nom, dtype=float)
    dth_full = theta - nom
    tf = true_fault(result, run)
    scale = abs(tf["dgamma"]) if tf["dgamma"] is not None else 0.5
    Om = np.asarray(result.imx.Omega, dtype=float)
    names = result.imx.names

    fig = Figure(figsize=(7.5, 6), layout="constrained")
    ax = fig.add_subplot()
    P = np.array([i, j])
    o = nom[P]
    pts = [o[None, :], theta[P][None, :]]
    if tf["step"] is not None:
        traj = th_all[tf["step"] :, P]
        ax.plot(
            traj[:, 0],
            traj[:, 1],
            "-",
            lw=0.6,
            color="0.75",
            zorder=1,
            label="θ(k) after the fault",
        )
        pts.append(traj)
    iv_ends = {}
    arrows = []
    for c in range(Om.shape[1]):
        end = o + scale * Om[P, c]
        iv_ends[names[c]] = end
        pts.append(end[None, :])
        col = iv_color(c)
        arrows.append((end, col, f"iv{c + 1} ({names[c]})"))
    dend = theta[P]
    arrows.append((dend, "tab:red", "dth"))
    # draw the arrows (annotations do not autoscale: fix the limits from all the points)
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = np.where(hi - lo > 0, hi - lo, 1e-3)
    ax.set_xlim(lo[0] - 0.22 * span[0], hi[0] + 0.25 * span[0])  # room for the tip labels
    ax.set_ylim(lo[1] - 0.15 * span[1], hi[1] + 0.15 * span[1])
    for end, col, lab in arrows:
        lw = 2.2 if lab == "dth" else 1.8
        ax.annotate(
            "",
            xy=tuple(end),
            xytext=tuple(o),
            zorder=4,
            arrowprops=dict(
                arrowstyle="-|>", color=col, lw=lw, shrinkA=0, shrinkB=0, mutation_scale=16
            ),
        )
        # label beyond the tip, along the arrow's direction on screen
        d = (end - o) / span
        nd = np.hypot(*d)
        off = (d / nd * 14) if nd > 0 else np.array([8.0, 8.0])
        ax.annotate(
            lab,
            xy=tuple(end),
            xytext=tuple(off),
            textcoords="offset points",
            ha="left" if off[0] >= 0 else "right",
            va="bottom" if off[1] >= 0 else "top",
            color=col,
            fontsize=10,
            weight="bold",
            zorder=5,
        )
    ax.plot(*o, "ko", ms=6, zorder=6)
    ax.annotate(
        "thnom",
        xy=tuple(o),
        xytext=(-8, -8),
        textcoords="offset points",
        ha="right",
        va="top",
        fontsize=10,
        zorder=6,
    )
    # legend entries for the arrows
    handles = (
        [Line2D([], [], color="0.75", lw=1.0, label="θ(k) after the fault")]
        if tf["step"] is not None
        else []
    )
    handles += [
        Line2D([], [], color=col, lw=2, label=lab if lab != "dth" else dth_label)
        for _, col, lab in arrows
    ]
    handles.append(Line2D([], [], color="k", marker="o", ls="", label="thnom = θ_nom"))
    sc_txt = f"|Δγ| = {scale:g}" if tf["dgamma"] is not None else "0.5 (no fault)"
    ax.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        fontsize=8.5,
        frameon=False,
        title=f"influence vectors × {sc_txt}",
        title_fontsize=8.5,
    )
    a_full = _angle_deg(dth_full, Om[:, 0])
    a_plane = _angle_deg(dth_full[P], Om[P, 0])
    m_ = len(nom)
    txt = (
        f"angle(dth, iv1):\n  {a_full:.0f}° in the {m_}-D parameter space\n"
        f"  {a_plane:.0f}° in the plane {{{plane[0]}; {plane[1]}}}"
    )
    a_iv = None
    if Om.shape[1] > 1:
        a_iv = _angle_deg(Om[:, 0], Om[:, 1])
        txt += f"\nangle(iv1, iv2):\n  {a_iv:.0f}° in the {m_}-D parameter space"
    # outside the data, under the legend
    ax.text(
        1.03,
        0.0,
        txt,
        transform=ax.transAxes,
        ha="left",
        va="bottom",
        fontsize=8.5,
        linespacing=1.4,
        bbox=dict(fc="white", ec="0.7"),
        zorder=7,
    )
    ax.set_xlabel(plane[0])
    ax.set_ylabel(plane[1])
    ax.grid(True, lw=0.3, alpha=0.5)
    what = (
        "nominal run"
        if tf["time"] is None
        else f"{tf['parameter']} → {tf['factor']:g} {tf['parameter']}"
    )
    ax.set_title(f"Influence vectors and feature deviation, run {run} ({what})")
    set_data(
        fig,
        dict(
            run=run,
            plane=plane,
            theta_nom=o.copy(),
            theta=dend.copy(),
            dth=(dend - o),
            dth_full=dth_full,
            iv_scale=float(scale),
            iv_ends=iv_ends,
            angle_full_deg=a_full,
            angle_plane_deg=a_plane,
            angle_iv1_iv2_deg=a_iv,
            at=at_used,
        ),
    )
    return maybe_save(fig, path)
