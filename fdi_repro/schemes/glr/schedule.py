"""The on-line part of the GLR scheme: self-normalised detection and the decision schedule.

:func:`run_glr` diagnoses a batch of records with a fitted
:class:`~fdi_repro.schemes.glr.model.GLRModel`:

1. **Residuals**: the plant output-error residual ``r0 = y - yhat0(u)`` and the controller
   parity residual ``eps_c`` (plant and controller faults stay apart exactly).
2. **Detection** (:func:`fdi_repro._engine.selfnorm.monitor_kernel`): both residuals divided by
   on-line noise levels (frozen in alarms, inflated by their own sampling uncertainty) plus the
   nominal model's prediction variance; variance CUSUMs capped at ``cap * h``; an alarm ends
   when both statistics stay below ``off_level * h`` for ``off_s`` seconds, and its label with it.
3. **Schedule** of each alarm episode: full decisions at ``decision_delay_s`` after the onset,
   doubling up to ``full_until_s`` (7.5, 15, 30, 60, 120 s); an accepted hypothesis is then
   *held* and watched by a per-sample variance CUSUM of its own residual
   (:func:`fdi_repro._engine.switchfit.hyp_monitor_q`,
   :func:`fdi_repro._engine.selfnorm.lin_monitor`), which fires on a second fault, the end of an
   intermittent fault, or a drift that continues: the label becomes "not yet" (0) and the
   situation is re-decided ``redecide_s`` later.  Unheld labels are re-examined periodically; a
   channel that crosses later (a second fault on the other side of the loop) triggers a
   re-decision.  Both channels crossed: :data:`~fdi_repro.isolate.influence_matrix.UNKNOWN`, the two
   labels in :attr:`GLRExtras.multi`.
4. **Saturation**: :attr:`GLRExtras.saturated` flags samples whose last ``sat_window_s``
   seconds are mostly at an actuator limit (a state to report, not a fault size).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..._engine.selfnorm import lin_monitor, monitor_kernel
from ..._engine.switchfit import hyp_monitor_q, switch_nuisance_q
from ...ident.parity import DEFAULT_SIGMA_FLOOR, controller_residual
from ...isolate.influence_matrix import UNKNOWN
from ...loop.record import SimRecord
from ..base import SchemeResult
from .controller import ctrl_decision
from .model import GLRModel
from .plant import (
    PlantContext,
    family_arrays,
    nominal_sensitivities,
    nominal_trajectory,
    plant_decision,
)

__all__ = ["GLRExtras", "run_glr"]


@dataclass(frozen=True, eq=False)
class GLRExtras:
    """What the GLR scheme says beyond its :class:`~fdi_repro.schemes.base.SchemeResult`.

    Attributes
    ----------
    multi : ndarray of int64, shape (N, K, 2)
        The plant and controller channels' labels where both fired (``fi`` is then
        :data:`~fdi_repro.isolate.influence_matrix.UNKNOWN`: a multiple fault).
    saturated : ndarray of bool, shape (N, K)
        The actuator was at a limit in at least ``sat_fraction`` of the last ``sat_window_s``.
    sigma_p : ndarray, shape (N, K)
        The on-line plant noise level (standard deviation, inflation included).
    g_plant, g_ctrl : ndarray, shape (N, K)
        The two capped CUSUM statistics (threshold ``h``).
    """

    multi: NDArray[np.int64]
    saturated: NDArray[np.bool_]
    sigma_p: NDArray[np.float64]
    g_plant: NDArray[np.float64]
    g_ctrl: NDArray[np.float64]


def run_glr(
    records: SimRecord, model: GLRModel, scheme: str = "glr", extras: bool = False
) -> SchemeResult | tuple[SchemeResult, GLRExtras]:
    """Diagnose ``records`` with the fitted GLR scheme ``model``.

    Parameters
    ----------
    records : SimRecord
        ``N`` runs of ``K`` samples at the model's sampling period.
    model : GLRModel
    scheme : str
        The name the result carries.
    extras : bool
        Also return the :class:`GLRExtras`.

    Returns
    -------
    SchemeResult or (SchemeResult, GLRExtras)
        ``fi``: 0 (none / not yet), ``+-(j + 1)`` for ``model.names[j]`` up/down,
        :data:`~fdi_repro.isolate.influence_matrix.UNKNOWN`; ``magnitude``: ``gamma - 1`` of the
        named parameter (a ramp's final value), NaN otherwise.

    Raises
    ------
    ValueError
        ``records`` or ``model`` of the wrong type, or a sampling period not the model's.
    """
    if not isinstance(records, SimRecord):
        raise ValueError(f"records must be a SimRecord, got {type(records).__name__}")
    if not isinstance(model, GLRModel):
        raise ValueError(f"model must be a GLRModel (fit_glr), got {type(model).__name__}")
    if not isinstance(scheme, str) or not scheme:
        raise ValueError(f"scheme must be a non-empty string, got {scheme!r}")
    if abs(records.Ts - model.Ts) > 1e-12 * model.Ts:
        raise ValueError(f"records.Ts ({records.Ts:g} s) must be the model's ({model.Ts:g} s)")
    arm_k = int(round(model.config.arm / records.Ts))
    if records.y.shape[1] <= arm_k + 1:
        raise ValueError(
            f"records must be longer than the arming time ({model.config.arm:g} s), got "
            f"{records.y.shape[1]} samples"
        )
    res, ext = _run(records, model, scheme)
    return (res, ext) if extras else res


def _run(record: SimRecord, model: GLRModel, scheme: str) -> tuple[SchemeResult, GLRExtras]:
    """The on-line part of one batch (see :func:`run_glr`)."""
    cfg = model.config
    Ts = record.Ts
    N, K = record.y.shape
    t_start = time.perf_counter()
    y = np.ascontiguousarray(record.y)
    u = np.ascontiguousarray(record.u)
    r0, yhat0 = model.oe.residual(y, u)
    r0 = np.ascontiguousarray(r0)
    Sn_all = nominal_sensitivities(model, yhat0, u)  # (N, K, 4)
    eps, psi, valid = controller_residual(record.r, y, u, model.controller)
    e = record.r - y
    e1 = np.zeros_like(e)
    e1[:, 1:] = e[:, :-1]
    e1[~valid] = 0.0
    arm = int(round(cfg.arm / Ts))
    h = cfg.h
    fd = np.zeros((N, K), dtype=bool)
    onset = np.zeros((N, K), dtype=bool)
    gp = np.zeros((N, K))
    gc = np.zeros((N, K))
    lastp = np.zeros((N, K), dtype=np.int64)
    lastc = np.zeros((N, K), dtype=np.int64)
    s2p = np.zeros((N, K))
    s2c = np.zeros((N, K))
    chan = np.zeros((N, K), dtype=np.int64)
    lam_s = Ts / cfg.sigma_tau_s
    n_init = cfg.sigma_init_s / Ts

    # the nominal model's own uncertainty in the detection: Var(Sn delta), delta ~ N(0, F^-1 k^2)
    if cfg.detect_model_var:
        P = np.linalg.inv(model.fisher) * cfg.nuisance_scale**2
        vm = np.ascontiguousarray(np.sum((Sn_all @ P) * Sn_all, axis=-1))
    else:
        vm = np.zeros((N, K))
    for i in range(N):
        monitor_kernel(
            r0[i],
            np.ascontiguousarray(eps[i]),
            np.ascontiguousarray(valid[i]),
            arm,
            model.oe.sigma**2,
            model.controller.sigma**2,
            DEFAULT_SIGMA_FLOOR**2,
            lam_s,
            n_init,
            cfg.clip,
            cfg.kappa,
            cfg.rho_p,
            cfg.rho_c,
            h,
            cfg.cap * h,
            int(round(cfg.off_s / Ts)),
            fd[i],
            onset[i],
            gp[i],
            gc[i],
            lastp[i],
            lastc[i],
            s2p[i],
            s2c[i],
            chan[i],
            cfg.off_level * h,
            vm[i],
        )
    fi = np.zeros((N, K), dtype=np.int64)
    mag = np.full((N, K), np.nan)
    multi = np.zeros((N, K, 2), dtype=np.int64)
    nd = max(1, int(round(cfg.decision_delay_s / Ts)))
    per = max(1, int(round(cfg.period_s / Ts)))
    full_until = int(round(cfg.full_until_s / Ts))
    rd = max(1, int(round(cfg.redecide_s / Ts)))
    for i in range(N):
        ctx = None
        for k_on in [int(k) for k in np.flatnonzero(onset[i])]:
            off = np.flatnonzero(~fd[i, k_on:])
            end = k_on + (int(off[0]) if off.size else K - k_on)
            if ctx is None:
                ua, xm, ym = nominal_trajectory(model, y[i], u[i])
                ctx = PlantContext(
                    model, r0[i], y[i], u[i], ua, xm, ym, np.ascontiguousarray(Sn_all[i])
                )
            st: dict = {}
            cst: dict = {}
            s2p_on = float(s2p[i, k_on - 1])
            s2c_on = float(s2c[i, k_on - 1])
            kp_on = kc_on = -1
            c = k_on + nd
            code_p = code_c = 0
            m_p = m_c = np.nan
            n_late = 0
            while c < end:
                if kp_on < 0:
                    w = np.flatnonzero(gp[i, k_on : c + 1] >= h)
                    kp_on = k_on + int(w[0]) if w.size else -1
                if kc_on < 0:
                    w = np.flatnonzero(gc[i, k_on : c + 1] >= h)
                    kc_on = k_on + int(w[0]) if w.size else -1
                late = c - k_on >= full_until
                step = c - k_on
                if c + step - k_on <= full_until:
                    nxt_s = c + step
                else:
                    nxt_s = None  # decided below (held hypothesis: to the end)
                kx = -1  # first sample at which an accepted hypothesis stops explaining the data
                if kp_on >= 0:
                    if not (late and code_p == UNKNOWN and n_late % cfg.unknown_every):
                        code_p, m_p = plant_decision(
                            ctx, int(lastp[i, kp_on]) + 1, kp_on, c, s2p_on, st
                        )
                    hyp = st.get("hyp")
                    if hyp is not None:
                        jj, lam_h, t0_h, nr_h, s2_h, q_h = hyp
                        fam = model.families[jj]
                        tabs_h, xms_h, yms_h, Fq_h = family_arrays(
                            ctx, jj, s2p_on * model.fisher / cfg.nuisance_scale**2, s2p_on, q_h
                        )
                        x0s_h = np.ascontiguousarray(xms_h[:, t0_h])
                        coef_h = switch_nuisance_q(
                            ctx.r0,
                            ctx.ua,
                            yms_h,
                            x0s_h,
                            tabs_h,
                            fam.L0,
                            fam.dL,
                            lam_h,
                            t0_h,
                            float(nr_h),
                            c,
                            ctx.Sn,
                            Fq_h,
                            fam.hstep,
                        )
                        kx = hyp_monitor_q(
                            ctx.r0,
                            ctx.ua,
                            yms_h,
                            x0s_h,
                            tabs_h,
                            fam.L0,
                            fam.dL,
                            lam_h,
                            t0_h,
                            float(nr_h),
                            c + 1,
                            (end if nxt_s is None else min(nxt_s, end)) - 1,
                            ctx.Sn,
                            coef_h,
                            fam.hstep,
                            max(s2p_on, s2_h),
                            cfg.rho_p,
                            h,
                        )
                if kc_on >= 0:
                    t_hat_c = int(lastc[i, kc_on]) + 1
                    code_c, m_c = ctrl_decision(
                        model, eps[i], psi[i], e1[i], valid[i], t_hat_c, c, s2c_on, cst
                    )
                    ch = cst.get("chyp")
                    if ch is not None:
                        X = psi[i][:, None] if ch[0] == "Kp" else e1[i][:, None]
                        cf = (
                            (ch[1] - 1.0)
                            if ch[0] == "Kp"
                            else (1.0 / ch[1] - 1.0) * model.controller.ki
                        )
                        kxc = lin_monitor(
                            eps[i],
                            np.ascontiguousarray(X),
                            np.array([cf]),
                            valid[i],
                            c + 1,
                            (end if nxt_s is None else min(nxt_s, end)) - 1,
                            max(s2c_on, ch[2]),
                            cfg.rho_c,
                            h,
                        )
                        if kxc >= 0 and (kx < 0 or kxc < kx):
                            kx = kxc
                # the next decision: doubling, then periodic; a held hypothesis is not re-examined
                # until its monitor fires
                if nxt_s is not None:
                    nxt = nxt_s
                else:
                    held = (kp_on < 0 or st.get("hyp") is not None) and (
                        kc_on < 0 or cst.get("chyp") is not None
                    )
                    # a label that the sliding window repeats is re-examined ever less often
                    same = code_p == st.get("last_late_code") and code_p not in (0, UNKNOWN)
                    st["late_rep"] = st.get("late_rep", 0) + 1 if same else 0
                    st["last_late_code"] = code_p
                    nxt = (
                        end
                        if held
                        else c + per * (2 ** min(st["late_rep"], cfg.max_period_doublings))
                    )
                    n_late += 1
                # a channel that has not crossed yet: decide again as soon as it does (a second
                # fault on the other side of the loop while a label is held)
                for g_arr, ch_on in ((gp[i], kp_on), (gc[i], kc_on)):
                    if ch_on < 0 and nxt > c + 1:
                        w = np.flatnonzero(g_arr[c + 1 : nxt] >= h)
                        if w.size:
                            nxt = min(nxt, c + 1 + int(w[0]) + rd)
                if kx >= 0 and kx + rd < nxt:
                    nxt = kx + rd
                nxt = min(max(nxt, c + 1), end)
                if kp_on >= 0 and kc_on >= 0:
                    code, m = UNKNOWN, np.nan
                    multi[i, c:nxt, 0] = code_p
                    multi[i, c:nxt, 1] = code_c
                elif kp_on >= 0:
                    code, m = code_p, m_p
                else:
                    code, m = code_c, m_c
                stop = nxt if kx < 0 else min(nxt, kx)
                fi[i, c:stop] = code
                mag[i, c:stop] = m
                if stop < nxt:  # the label's hypothesis failed: "not yet" until re-decided
                    fi[i, stop:nxt] = 0
                c = nxt
    # saturation state
    cu = model.controller
    sat = ((u <= cu.u_min) | (u >= cu.u_max)).astype(float)
    ws = max(1, int(round(cfg.sat_window_s / Ts)))
    cs = np.cumsum(np.pad(sat, ((0, 0), (ws, 0))), axis=1)
    frac = (cs[:, ws:] - cs[:, :-ws]) / ws
    saturated = frac >= cfg.sat_fraction
    cost = time.perf_counter() - t_start
    res = SchemeResult(
        fd=fd,
        onset=onset,
        fi=fi,
        magnitude=mag,
        names=model.names,
        Ts=Ts,
        cost_s=cost,
        scheme=scheme,
    )
    return res, GLRExtras(multi, saturated, np.sqrt(s2p), gp, gc)
