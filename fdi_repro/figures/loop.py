"""Figures of the loop itself: the closed-loop architecture (paper Fig. 1) and the loop-delay study.

=====================  =====================================================================
Function               Figure
=====================  =====================================================================
fig1_block_diagram     Fig. 1, closed-loop architecture (II.B), plus our loop delay ``z^-d``
fig_loop_delay         not in the paper: relay tuning and stability versus loop delay ``d``
=====================  =====================================================================

Neither needs a diagnosis: the block diagram is drawn from nothing, the loop-delay figure from
the rows of :func:`fdi_repro.studies.loopdelay.delay_study`.  Both are re-exported by
:mod:`fdi_repro.figures`.
"""

from __future__ import annotations

from collections.abc import Sequence
from os import PathLike
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import FancyBboxPatch
from matplotlib.ticker import NullFormatter

from .base import maybe_save, set_data

__all__ = ["fig1_block_diagram", "fig_loop_delay"]


def _box(
    ax: Axes,
    x0: float,
    y0: float,
    w: float,
    h: float,
    text: str,
    *,
    fc: str = "white",
    ls: str = "-",
    fontsize: float = 9.5,
    weight: str = "normal",
    pad: float = 0.04,
    text_xy: tuple[float, float] | None = None,
    va: str = "center",
) -> tuple:
    ax.add_patch(
        FancyBboxPatch(
            (x0, y0), w, h, boxstyle=f"round,pad={pad}", fc=fc, ec="k", lw=1.1, ls=ls, zorder=2
        )
    )
    tx, ty = text_xy if text_xy is not None else (x0 + w / 2, y0 + h / 2)
    ax.text(tx, ty, text, ha="center", va=va, fontsize=fontsize, weight=weight, zorder=3)
    return (x0, y0, w, h)


def _arrow(
    ax: Axes,
    xy_from: tuple[float, float],
    xy_to: tuple[float, float],
    color: str = "k",
    lw: float = 1.1,
) -> None:
    ax.annotate(
        "",
        xy=xy_to,
        xytext=xy_from,
        zorder=4,
        arrowprops=dict(
            arrowstyle="-|>", color=color, lw=lw, shrinkA=0, shrinkB=0, mutation_scale=11
        ),
    )


def _line(
    ax: Axes, xs: Sequence[float], ys: Sequence[float], color: str = "k", lw: float = 1.1
) -> None:
    ax.plot(xs, ys, color=color, lw=lw, solid_capstyle="butt", zorder=4)


def fig1_block_diagram(path: str | PathLike | None = None) -> Figure:
    """Closed-loop control architecture of paper Fig. 1 (Sec. II.B), with our loop delay.

    The digital computer (supervision: VFF-RLS + PCA + IMX, and the PI controller) produces
    ``u(k)`` -> D/A -> loop delay ``z^-d`` -> actuator A -> plant P (DC motor) -> sensor S ->
    A/D -> ``y(k)``; the reference ``r(k)`` plus dither enters the computer; the disturbance
    ``w(t)`` enters the plant and the noise ``v(t)`` the sensor; ``u_r(t)`` and ``y_r(t)`` are
    the analog signals.  The dashed ``z^-d`` block is not in the paper: it is the loop delay
    ``d`` of :mod:`fdi_repro.studies.loopdelay` (the loop-delay section of the closed-loop chapter).

    Parameters
    ----------
    path : str or path-like, optional
        If given, also save the figure there (120 dpi, tight).

    Returns
    -------
    matplotlib.figure.Figure
        One axes, axis off.  ``fig.fdi_data = {"blocks": [...]}``: the block names drawn.
    """
    fig = Figure(figsize=(10, 4))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(-0.15, 10.15)
    ax.set_ylim(-0.55, 4.0)
    ax.set_axis_off()
    fs = 9.5
    yt, yb = 2.75, 0.95  # forward (top) and feedback (bottom) rows
    bh = 0.62  # height of the small blocks

    # digital computer with its two algorithms
    _box(
        ax,
        0.75,
        0.25,
        2.75,
        3.45,
        "Digital computer",
        fc="0.94",
        fontsize=10,
        weight="bold",
        text_xy=(2.125, 3.45),
        pad=0.02,
    )
    pi = _box(
        ax, 1.3, yt - 0.42, 1.95, 0.84, "PI controller\n$K_p$ = 1.69, $T_i$ = 6.42 s", fontsize=fs
    )
    sup = _box(
        ax,
        1.3,
        yb - 0.52,
        1.95,
        1.04,
        "Supervision\nVFF-RLS + PCA (detection)\n+ IMX (isolation)",
        fontsize=8.8,
    )
    # r(k) + dither into the PI, with a branch to the supervision
    ax.text(-0.1, yt + 0.12, "r(k)\n+ dither", ha="left", va="bottom", fontsize=fs)
    _arrow(ax, (-0.1, yt), (pi[0], yt))
    _line(ax, [1.0, 1.0], [yt, yb + 0.2])
    _arrow(ax, (1.0, yb + 0.2), (sup[0], yb + 0.2))
    ax.plot([1.0], [yt], "ko", ms=3.5, zorder=5)
    # supervision outputs
    _arrow(ax, (sup[0] + sup[2] / 2, sup[1]), (sup[0] + sup[2] / 2, -0.35))
    ax.text(
        sup[0] + sup[2] / 2 + 0.1,
        -0.3,
        "fd(k), fi(k), fm(k)",
        ha="left",
        va="bottom",
        fontsize=8.5,
        style="italic",
    )

    # forward path: u(k) -> D/A -> z^-d -> A -> P
    da = _box(ax, 4.05, yt - bh / 2, 0.7, bh, "D/A", fontsize=fs)
    dl = _box(ax, 5.25, yt - bh / 2, 0.8, bh, "$z^{-d}$", fontsize=11, ls="--", fc="#fff6df")
    ac = _box(ax, 6.55, yt - bh / 2, 0.6, bh, "A", fontsize=fs)
    pl = _box(ax, 7.85, yt - 0.4, 1.25, 0.8, "P\nDC motor", fontsize=fs)
    _arrow(ax, (pi[0] + pi[2], yt), (da[0], yt))
    ax.text(3.72, yt + 0.08, "u(k)", ha="center", va="bottom", fontsize=fs)
    _arrow(ax, (da[0] + da[2], yt), (dl[0], yt))
    _arrow(ax, (dl[0] + dl[2], yt), (ac[0], yt))
    _arrow(ax, (ac[0] + ac[2], yt), (pl[0], yt))
    ax.text(
        (ac[0] + ac[2] + pl[0]) / 2, yt + 0.08, "$u_r(t)$", ha="center", va="bottom", fontsize=fs
    )
    ax.text(
        dl[0] + dl[2] / 2,
        yt - bh / 2 - 0.12,
        "loop delay d\n(our addition: see the\nloop-delay section)",
        ha="center",
        va="top",
        fontsize=8,
        color="0.25",
        style="italic",
    )
    # disturbance w(t) into the plant
    _arrow(ax, (pl[0] + pl[2] / 2, 3.75), (pl[0] + pl[2] / 2, pl[1] + pl[3]))
    ax.text(pl[0] + pl[2] / 2 + 0.1, 3.6, "w(t)", ha="left", va="center", fontsize=fs)

    # feedback path: P -> S -> A/D -> computer
    xr = 9.75
    _line(ax, [pl[0] + pl[2], xr], [yt, yt])
    _line(ax, [xr, xr], [yt, yb])
    ax.text(xr + 0.06, (yt + yb) / 2, "$y_r(t)$", ha="left", va="center", fontsize=fs, rotation=90)
    se = _box(ax, 8.15, yb - bh / 2, 0.65, bh, "S", fontsize=fs)
    _arrow(ax, (xr, yb), (se[0] + se[2], yb))
    _arrow(ax, (se[0] + se[2] / 2, -0.35), (se[0] + se[2] / 2, se[1]))
    ax.text(se[0] + se[2] / 2 + 0.1, -0.3, "v(t)", ha="left", va="bottom", fontsize=fs)
    ad = _box(ax, 5.3, yb - bh / 2, 0.7, bh, "A/D", fontsize=fs)
    _arrow(ax, (se[0], yb), (ad[0] + ad[2], yb))
    # y(k) into the supervision, with a branch up to the PI (feedback e = r - y)
    xin = 3.42
    _arrow(ax, (ad[0], yb), (sup[0] + sup[2], yb))
    ax.text((ad[0] + 3.5) / 2, yb + 0.08, "y(k)", ha="center", va="bottom", fontsize=fs)
    _line(ax, [xin, xin], [yb, yt - 0.25])
    _arrow(ax, (xin, yt - 0.25), (pi[0] + pi[2], yt - 0.25))
    ax.plot([xin], [yb], "ko", ms=3.5, zorder=5)
    # the u(k) fed to the supervision is not needed by the ARX(r -> y) model; r and y are.
    set_data(
        fig,
        {
            "blocks": [
                "Digital computer",
                "PI controller",
                "Supervision",
                "D/A",
                "z^-d",
                "A",
                "P",
                "S",
                "A/D",
            ]
        },
    )
    return maybe_save(fig, path)


_DELAY_FIELDS = (
    "delay",
    "relay_Kp",
    "relay_Ti",
    "zn_Kp",
    "zn_Ti",
    "rho_nominal",
    "rho_R_up",
    "rho_R_down",
)


def fig_loop_delay(
    rows: Sequence[Any], *, chosen: int | None = 5, path: str | PathLike | None = None
) -> Figure:
    """Relay tuning and closed-loop stability versus the loop delay ``d`` (not in the paper).

    Three panels versus ``d`` [samples], from the rows of
    :func:`fdi_repro.studies.loopdelay.delay_study`: the relay-tuned ``Kp`` by both PI rules of
    :data:`fdi_repro.loop.tuning.ZN_RULES` (the modified Ziegler–Nichols rule 0.4 Ku / 0.8 Tu, as
    the paper's ref. [1] presents it, and the original Ziegler–Nichols rule 0.45 Ku / Tu / 1.2)
    with the paper's 1.69; ``Ti`` by both rules with the paper's 6.42 s; the spectral radius of
    the linear closed loop with the paper's PI for ``R``, ``1.5 R`` (F1a) and ``0.5 R`` (F1b),
    with the stability limit 1 dashed.

    Parameters
    ----------
    rows : sequence of DelayRow
        Any objects with the attributes ``delay, relay_Kp, relay_Ti, zn_Kp, zn_Ti,
        rho_nominal, rho_R_up, rho_R_down``.
    chosen : int or None
        Delay to mark with a vertical line (the package default ``d = 5``); None for none.
    path : str or path-like, optional
        If given, also save the figure there.

    Returns
    -------
    matplotlib.figure.Figure
        Three axes sharing ``d``.  ``fig.fdi_data``: ``delay`` and one array per field drawn.
    """
    rows = list(rows)
    if not rows:
        raise ValueError("rows must not be empty (see fdi_repro.studies.loopdelay.delay_study)")
    for r in rows:
        missing = [f for f in _DELAY_FIELDS if not hasattr(r, f)]
        if missing:
            raise ValueError(f"rows: each row needs the fields {_DELAY_FIELDS}, missing {missing}")
    rows = sorted(rows, key=lambda r: r.delay)
    data = {f: np.array([float(getattr(r, f)) for r in rows]) for f in _DELAY_FIELDS}
    d = data["delay"]
    fig = Figure(figsize=(7, 7.5), layout="constrained")
    axs = fig.subplots(3, 1, sharex=True)
    mk = dict(marker="o", ms=4)
    ax = axs[0]
    ax.plot(d, data["relay_Kp"], **mk, label="relay, modified Ziegler–Nichols (0.4 Ku)")
    ax.plot(d, data["zn_Kp"], **mk, ls="--", label="relay, Ziegler–Nichols (0.45 Ku)")
    ax.axhline(1.69, color="k", lw=1.0, ls=":", label="paper: 1.69")
    ax.set_ylabel("$K_p$")
    if data["relay_Kp"].max() > 5 * 1.69:  # d = 0 gives a huge gain: log axis
        ax.set_yscale("log")
        lo = min(data["relay_Kp"].min(), data["zn_Kp"].min(), 1.69)
        hi = max(data["relay_Kp"].max(), data["zn_Kp"].max())
        ticks = [v for v in (0.2, 0.5, 1, 2, 5, 10, 20, 50, 100) if lo / 1.5 <= v <= hi * 1.5]
        ax.set_yticks(ticks, [f"{v:g}" for v in ticks])
        ax.yaxis.set_minor_formatter(NullFormatter())
    ax = axs[1]
    ax.plot(d, data["relay_Ti"], **mk, label="relay, modified Ziegler–Nichols (0.8 Tu)")
    ax.plot(d, data["zn_Ti"], **mk, ls="--", label="relay, Ziegler–Nichols (Tu / 1.2)")
    ax.axhline(6.42, color="k", lw=1.0, ls=":", label="paper: 6.42 s")
    ax.set_ylabel("$T_i$ [s]")
    ax = axs[2]
    ax.plot(d, data["rho_nominal"], **mk, color="tab:blue", label="R (nominal)")
    ax.plot(d, data["rho_R_up"], **mk, color="tab:orange", label="1.5 R (F1a)")
    ax.plot(d, data["rho_R_down"], **mk, color="tab:red", label="0.5 R (F1b)")
    ax.axhline(1.0, color="k", lw=1.0, ls="--", label="stability limit 1")
    ax.set_ylabel("spectral radius\n(paper's PI)")
    ax.set_xlabel("loop delay d [samples]")
    ax.set_xticks(d)
    for ax in axs:
        if chosen is not None and d.min() <= chosen <= d.max():
            ax.axvline(chosen, color="0.6", lw=3, alpha=0.3, zorder=0)
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
        ax.grid(True, lw=0.3, alpha=0.6)
    if chosen is not None and d.min() <= chosen <= d.max():
        axs[0].annotate(
            f"default d = {chosen}",
            xy=(chosen, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(4, -4),
            textcoords="offset points",
            ha="left",
            va="top",
            fontsize=8,
            color="0.35",
        )
    fig.suptitle("Loop delay: relay tuning and stability of the paper's loop")
    set_data(fig, dict(data))
    return maybe_save(fig, path)
