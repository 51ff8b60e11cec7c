"""The plant channel's decisions of the GLR scheme: which physical parameter changed, by how much.

On the plant output-error residual ``r0 = y - yhat0(u)`` of one run, at a checkpoint ``c`` of an
alarm episode (:func:`plant_decision`):

* **switch windows** (the change is recent, ``c - t_hat <= max_switch_s``): for each configured
  plant parameter, the calibrated physical model switched at ``t0`` (between the CUSUM's last
  zero and the onset) to the parameter times ``gamma``, its state carried over the switch (the
  switching transient carries most of the information), ``gamma`` free (Gauss-Newton on
  ``log gamma``, :func:`fdi_repro._engine.switchfit.switch_fit_q`), the nominal model's error
  profiled out under its prior; against the *generic* hypothesis, any OE(2, 2, d + 1) plant
  from ``t0'`` on with a free initial condition (:func:`fdi_repro._engine.oefit.oe_generic_fit`),
  which every parametric plant change satisfies.  When the step does not fit, the model's own
  uncertainty (its unidentified directions) is profiled too, then short ramps are tried.
* **sliding windows** (the switch window is not stationary: a drift still running, a second
  change, a disturbance): the longest recent window (``windows_b_s``) on which the generic model
  fits, with a free initial condition and each family in OE form.

Each decision is :func:`fdi_repro.schemes.glr.decision.decide`'s three tests; the state of an
episode's decisions (warm starts, the accepted hypothesis ``st["hyp"]``) lives in a ``dict`` the
schedule keeps per episode.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import lfilter

from ..._engine.oefit import oe_family_fit, oe_generic_fit
from ..._engine.switchfit import nominal_states, ridge_rss, switch_fit_q, switch_scan_q
from ...isolate.influence_matrix import UNKNOWN
from .decision import chi2_quantile, decide, label_code
from .model import GLRModel

__all__ = [
    "PlantContext",
    "plant_decision",
    "family_arrays",
    "nominal_trajectory",
    "nominal_sensitivities",
]

#: Coarse grid of log multipliers that starts a switch fit.
_LAMS = np.log(
    np.array(
        [
            0.25,
            0.4,
            0.5,
            0.6,
            0.7,
            0.8,
            0.9,
            0.95,
            1.05,
            1.12,
            1.25,
            1.4,
            1.6,
            1.8,
            2.0,
            2.5,
            3.5,
            5.0,
        ]
    )
)


def nominal_trajectory(model: GLRModel, y: np.ndarray, u: np.ndarray):
    """State and output of the calibrated nominal model driven by ``u(k - d)`` from the steady
    state at the level of ``y[0]`` (one run).  Returns ``ua, xm (K, 2), ym``."""
    K = u.shape[0]
    row = model.nominal_tab
    Ad = np.ascontiguousarray(row[:4].reshape(2, 2))
    Bd = np.ascontiguousarray(row[4:6])
    C = np.ascontiguousarray(row[6:8])
    xper = np.linalg.solve(np.eye(2) - Ad, Bd)
    ua_ss = float(y[0] / float(C @ xper))
    ua = np.empty(K)
    xm = np.empty((K, 2))
    ym = np.empty(K)
    nominal_states(u, model.delay, Ad, Bd, C, ua_ss, ua, xm, ym)
    return ua, xm, ym


def nominal_sensitivities(model: GLRModel, yh: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(N, K, 4) sensitivities of the nominal OE output ``yh`` to its coefficients, all runs."""

    th = np.array(model.oe.theta)
    nk = model.delay + 1
    N, K = u.shape
    phi = np.zeros((4, N, K))
    phi[0, :, 1:] = -yh[:, :-1]
    phi[1, :, 2:] = -yh[:, :-2]
    phi[2, :, nk:] = u[:, :-nk]
    phi[3, :, nk + 1 :] = u[:, : -nk - 1]
    S = lfilter([1.0], np.r_[1.0, th[:2]], phi, axis=-1)
    return np.ascontiguousarray(np.moveaxis(S, 0, -1))


class PlantContext:
    """Per-run arrays for the plant decisions."""

    def __init__(self, model, r0, y, u, ua, xm, ym, Sn):
        self.model, self.r0, self.y, self.u, self.ua, self.xm, self.ym = model, r0, y, u, ua, xm, ym
        self.Sn = Sn
        self._traj = {}
        self.r0sq = np.concatenate([[0.0], np.cumsum(r0 * r0)])  # r0sq[k] = sum_{j<k}

    def traj(self, j):
        """(xms (1 + m, K, 2), yms (1 + m, K)) of family j's model and its perturbations."""
        if j not in self._traj:
            fam = self.model.families[j]
            K = self.u.shape[0]
            M1 = fam.noms.shape[0]
            xms = np.empty((M1, K, 2))
            yms = np.empty((M1, K))
            xms[0] = self.xm
            yms[0] = self.ym
            for ll in range(1, M1):
                row = fam.noms[ll]
                Ad = np.ascontiguousarray(row[:4].reshape(2, 2))
                Bd = np.ascontiguousarray(row[4:6])
                C = np.ascontiguousarray(row[6:8])
                xper = np.linalg.solve(np.eye(2) - Ad, Bd)
                ua_ss = float(self.y[0] / float(C @ xper))
                ua = np.empty(K)
                nominal_states(self.u, self.model.delay, Ad, Bd, C, ua_ss, ua, xms[ll], yms[ll])
            self._traj[j] = (np.ascontiguousarray(xms), np.ascontiguousarray(yms))
        return self._traj[j]


def _fq(Fs, s2, fam):
    """Prior of the nuisance columns: the nominal model's (Fs) and the model uncertainty's."""
    m = fam.tabs.shape[0] - 1
    F = np.zeros((4 + m, 4 + m))
    F[:4, :4] = Fs
    F[4:, 4:] = s2 * np.eye(m)
    return F


def _pre(ctx, t_s, t0):
    return float(ctx.r0sq[t0] - ctx.r0sq[t_s])


def family_arrays(ctx, j, Fs, s2, use_q):
    """Tables, trajectories and nuisance prior of family j: with the model-uncertainty columns
    (``use_q``) or the nominal-model columns only (cheaper; a hypothesis that passes without
    them passes with them)."""
    fam = ctx.model.families[j]
    xms, yms = ctx.traj(j)
    Fq = _fq(Fs, s2, fam)
    if use_q:
        return fam.tabs, xms, yms, Fq
    return fam.tabs[:1], xms[:1], yms[:1], np.ascontiguousarray(Fq[:4, :4])


def _switch_fit(ctx, fam, arrays, t_s, t0, lam0, n_r, end, iterations):
    """``(lam, Q)`` of the switched fit of family ``fam`` (its :func:`family_arrays`) switched at
    ``t0`` with a ramp of ``n_r`` samples, started from ``lam0``, over ``[t_s, end]``."""
    tabs, xms, yms, Fq = arrays
    return switch_fit_q(
        ctx.r0,
        ctx.ua,
        yms,
        np.ascontiguousarray(xms[:, t0]),
        tabs,
        fam.L0,
        fam.dL,
        lam0,
        t0,
        float(n_r),
        end,
        iterations,
        ctx.Sn,
        Fq,
        _pre(ctx, t_s, t0),
        fam.hstep,
    )


def _fam_switch(ctx, j, t_s, t_cands, c, Fs, st, n_r=1, warm=True, use_q=False):
    """Best ``(Q, j, lam, t0, n_r)`` of family ``j`` on ``[t_s, c]``."""
    model = ctx.model
    fam = model.families[j]
    cfg = model.config
    key = ("sw", j)
    tabs, xms, yms, Fq = family_arrays(ctx, j, Fs, st["s2"], use_q)

    fits = []
    starts = []
    if warm and key in st and st[key][2] == n_r:
        lam0, t0w, _ = st[key]
        around = (t0w,) if st.get("n_dec", 0) >= 3 else (t0w - 1, t0w, t0w + 1)
        starts = [(t, lam0) for t in around if t in t_cands]
    if not starts:
        kend = min(c, t_s + 60)
        tc = np.array(sorted(t_cands), dtype=np.int64)
        sc = switch_scan_q(
            ctx.r0,
            ctx.ua,
            yms,
            xms,
            tabs,
            fam.L0,
            fam.dL,
            _LAMS,
            tc,
            float(n_r),
            kend,
            ctx.Sn,
            Fq,
            ctx.r0sq,
            t_s,
            fam.hstep,
        )
        # refine every candidate on the short window (the grid is coarse), keep the best two
        short = []
        for i in range(tc.size):
            t0 = int(tc[i])
            if t0 >= kend - 1:
                continue
            l0 = float(_LAMS[int(np.argmin(sc[i]))])
            lam, Q = _switch_fit(ctx, fam, (tabs, xms, yms, Fq), t_s, t0, l0, n_r, kend, 4)
            short.append((Q, t0, lam))
        short.sort()
        starts = [(t0, lam) for _, t0, lam in short[:2]]
        if not starts and tc.size:
            i = int(np.argmin(sc.min(axis=1)))
            starts = [(int(tc[i]), float(_LAMS[int(np.argmin(sc[i]))]))]
    for t0, l0 in starts:
        lam, Q = _switch_fit(ctx, fam, (tabs, xms, yms, Fq), t_s, t0, l0, n_r, c, cfg.n_iter)
        fits.append((Q, j, lam, t0, n_r))
    if not fits:
        return (np.inf, j, 0.0, t_s, n_r)
    return min(fits, key=lambda f: f[0])


def _ramp_decision(ctx, t_hat, k_on, c, s2, Fs, st):
    """Short ramps (``cfg.ramps`` samples) of each family on their own window, against the
    generic hypothesis that explains the ramp's samples perfectly and fits any OE plant after
    it.  Returns ``(Q0, Q_gen, Q_p, n, j, lam, t0, n_r)`` of the best ramp, or None.  Once a
    ramp has been accepted (``st["ramp"]``) only it is re-fitted (warm)."""
    model = ctx.model
    cfg = model.config
    nk = model.delay + 1
    if "ramp" in st:
        j, lam0, t0, n_r, t_s, thw = st["ramp"]
        fam = model.families[j]
        tabs, xms, yms, Fq = family_arrays(ctx, j, Fs, s2, False)
        lam, Q_p = _switch_fit(ctx, fam, (tabs, xms, yms, Fq), t_s, t0, lam0, n_r, c, cfg.n_iter)
        th_init = thw
    else:
        # the step fit's switch sample estimates the ramp's centre; search the length with the
        # start placed half a length before it, then a short hill climb on (t0, n_r)
        best = None
        t_lo = nk + 3
        for j in range(len(model.families)):
            key = ("sw", j)
            if key not in st:
                continue
            lam_s, t_c, _ = st[key]
            fam = model.families[j]
            tabs, xms, yms, Fq = family_arrays(ctx, j, Fs, s2, False)
            for n_r in cfg.ramps:
                t0 = int(round(t_c - (n_r - 1) / 2.0))
                if t0 < t_lo or t0 + n_r >= c - 8:
                    continue
                t_s = min(t0, max(t_hat - 2, t_lo))
                lam, Q = _switch_fit(
                    ctx, fam, (tabs, xms, yms, Fq), t_s, t0, lam_s, n_r, c, cfg.n_iter
                )
                score = Q / s2 - (c - t_s + 1)
                if best is None or score < best[0]:
                    best = (score, (Q, j, lam, t0, n_r), t_s)
        if best is None:
            return None
        _, (Q_p, j, lam, t0, n_r), t_s = best
        fam = model.families[j]
        tabs, xms, yms, Fq = family_arrays(ctx, j, Fs, s2, False)
        for _ in range(cfg.ramp_climb):
            moved = False
            for dt, dn in ((0, 1), (0, -1), (-1, 1), (1, -1), (-1, 2), (1, -2), (-1, 0), (1, 0)):
                t0c, nrc = t0 + dt, n_r + dn
                if nrc < 1 or t0c < t_lo or t0c + nrc >= c - 8:
                    continue
                t_sc = min(t_s, t0c)
                lam_c, Qc = _switch_fit(ctx, fam, (tabs, xms, yms, Fq), t_sc, t0c, lam, nrc, c, 4)
                Qc_same = Qc + (_pre(ctx, t_s, t_sc) if t_sc > t_s else 0.0)
                Qb_same = Q_p + (_pre(ctx, t_sc, t_s) if t_sc < t_s else 0.0)
                if Qc_same < Qb_same - 1e-9 * Qb_same:
                    t_s = min(t_s, t_sc)
                    Q_p, t0, n_r, lam = (
                        Qc + (_pre(ctx, t_s, t_sc) if t_sc > t_s else 0.0),
                        t0c,
                        nrc,
                        lam_c,
                    )
                    moved = True
                    break
            if not moved:
                break
        th_init = model.families[j].theta(lam)
    t1 = t0 + n_r
    if t1 >= c - 8:
        return None
    thg, rss = oe_generic_fit(ctx.y, ctx.u, t1, c, th_init, nk, cfg.n_iter)
    Q_gen = _pre(ctx, t_s, t0) + s2 * n_r + rss
    Q0 = ridge_rss(ctx.r0, ctx.Sn, t_s, c, Fs)
    st["ramp_cand"] = (j, lam, t0, n_r, t_s, thg)
    return Q0, min(Q_gen, Q_p), Q_p, c - t_s + 1, j, lam, t0, n_r


def _generic_switch(ctx, t_s, t0s, c, th_init, st):
    """Best generic hypothesis (any OE plant from ``t0'`` on, free initial condition; nominal
    before) on ``[t_s, c]``: ``(Q, theta, t0')``.  Candidates screened on a short window at the
    first decision, warm-started afterwards."""
    nk = ctx.model.delay + 1
    n_iter = ctx.model.config.n_iter
    if "gen" in st:
        th_w, t0w = st["gen"]
        around = (t0w,) if st.get("n_dec", 0) >= 3 else (t0w - 1, t0w, t0w + 1)
        cands = [(t, th_w) for t in around if t_s <= t < c - 8]
    else:
        scr = []
        for t0 in sorted(set(t0s)):
            if not (t_s <= t0 < c - 8):
                continue
            for th in (th_init,):
                thg, rss = oe_generic_fit(ctx.y, ctx.u, t0, min(c, t0 + 90), th, nk, 3)
                scr.append((rss + _pre(ctx, t_s, t0), t0, thg))
        scr.sort(key=lambda x: x[0])
        cands = [(t0, th) for _, t0, th in scr[:2]]
    best = None
    for t0, th in cands:
        thg, rss = oe_generic_fit(ctx.y, ctx.u, t0, c, th, nk, n_iter)
        Q = rss + _pre(ctx, t_s, t0)
        if best is None or Q < best[0]:
            best = (Q, thg, t0)
    if best is None:
        return np.inf, th_init, t_s
    st["gen"] = (best[1], best[2])
    return best


def plant_decision(ctx: PlantContext, t_hat: int, k_on: int, c: int, s2: float, st: dict):
    """Code (0 not yet, +-(j+1), UNKNOWN) and magnitude of the plant channel at checkpoint c."""
    model = ctx.model
    cfg = model.config
    nk = model.delay + 1
    h = cfg.h
    Ts = model.Ts
    st["hyp"] = None
    st["n_dec"] = st.get("n_dec", 0) + 1
    if not model.families:
        return UNKNOWN, np.nan
    Fs = s2 * model.fisher / cfg.nuisance_scale**2
    st["s2"] = s2
    max_sw = int(round(cfg.max_switch_s / Ts))
    # the switch lies between the CUSUM's last zero and the alarm onset (a little margin)
    t_s = max(t_hat - 2, nk + 3)
    t_cands = [t for t in range(t_s, max(k_on, t_hat) + 1) if t < c - 2]
    if len(t_cands) > 40:
        t_cands = t_cands[-40:]
    if c - t_hat <= max_sw and t_cands and not st.get("S_dead"):
        fits = [_fam_switch(ctx, j, t_s, t_cands, c, Fs, st) for j in range(len(model.families))]
        b = min(fits, key=lambda f: f[0])
        Q_p, j, lam, t0, n_r = b
        st[("sw", j)] = (lam, t0, 1)
        Q_gen, th_g, t0g = _generic_switch(
            ctx, t_s, t_cands + [t0], c, model.families[j].theta(lam), st
        )
        Q0 = ridge_rss(ctx.r0, ctx.Sn, t_s, c, Fs)
        n = c - t_s + 1
        gen_ok, p_ok, ev_ok = decide(Q0, min(Q_gen, Q_p), Q_p, n, 6, 1, s2, cfg, h)
        use_q = False
        lim = chi2_quantile(5, cfg.alpha) + cfg.tol * max(Q0 - min(Q_gen, Q_p), 0.0) / s2
        if (
            not (gen_ok and p_ok)
            and model.families[j].tabs.shape[0] > 1
            and (Q_p - min(Q_gen, Q_p)) / s2 <= cfg.q_gate * lim
        ):
            # the model's own uncertainty: refit the best family with it
            fq = _fam_switch(ctx, j, t_s, t_cands, c, Fs, st, use_q=True)
            if fq[0] < Q_p:
                Q_p, j, lam, t0, _ = fq
                use_q = True
                st[("sw", j)] = (lam, t0, 1)
                gen_ok, p_ok, ev_ok = decide(Q0, min(Q_gen, Q_p), Q_p, n, 6, 1, s2, cfg, h, "Sq")
        Q_gen = min(Q_gen, Q_p)
        if (
            (not gen_ok or not p_ok)
            and cfg.ramps
            and (
                "ramp" in st
                or (
                    st.get("ramp_tries", 0) < cfg.ramp_tries
                    and c - k_on <= int(round(cfg.ramp_max_s / Ts))
                )
            )
        ):
            if "ramp" not in st:
                st["ramp_tries"] = st.get("ramp_tries", 0) + 1
            rd = _ramp_decision(ctx, t_hat, k_on, c, s2, Fs, st)
            if rd is not None:
                Q0r, Q_genr, Q_pr, nr_, jr, lamr, t0r, n_rr = rd
                g2, p2, e2 = decide(Q0r, Q_genr, Q_pr, nr_, 8, 1, s2, cfg, h, "R")
                if g2 and p2:
                    st["ramp"] = st["ramp_cand"]
                    st["hyp"] = (jr, lamr, t0r, n_rr, Q_pr / nr_, False) if e2 else None
                    return (label_code(jr, math.exp(lamr)) if e2 else 0), math.exp(lamr) - 1.0
                if g2 and not p2:
                    st.pop("ramp", None)
                    return UNKNOWN, np.nan
                st.pop("ramp", None)
        if not gen_ok and c - t_hat >= int(round(cfg.full_until_s / Ts)) and "ramp" not in st:
            st["S_dead"] = True  # the switch window only grows: it cannot become stationary
        if gen_ok:
            if p_ok:
                st["hyp"] = (j, lam, t0, 1, Q_p / n, use_q) if ev_ok else None
                return (label_code(j, math.exp(lam)) if ev_ok else 0), math.exp(lam) - 1.0
            st["unknown_S"] = st.get("unknown_S", 0) + 1
            return UNKNOWN, np.nan
    # not stationary since t0: the longest recent window on which the generic model fits.
    # The shortest window first: if the generic model does not fit the last W_min seconds,
    # no longer window can be stationary ("not yet").
    th0 = np.array(model.oe.theta)
    j0 = (
        int(
            np.argmin(
                [
                    st.get(("b", jj), (0.0, np.inf))[1]
                    if len(st.get(("b", jj), ())) > 1
                    else np.inf
                    for jj in range(len(model.families))
                ]
            )
        )
        if model.families
        else 0
    )
    th_init = model.families[j0].theta(float(st.get(("b", j0), st.get(("sw", j0), (0.0,)))[0]))

    def generic_on(s_):
        thg, Qg = oe_generic_fit(ctx.y, ctx.u, s_, c, st.get("b_gen", th_init), nk, cfg.n_iter)
        return (
            thg,
            Qg,
            (
                Qg / s2
                <= chi2_quantile(max(c - s_ + 1 - 6, 1), cfg.alpha_gen)
                + cfg.tol_gen * float(ctx.r0sq[c + 1] - ctx.r0sq[s_]) / s2
            ),
        )

    w_min = int(round(min(cfg.windows_b_s) / Ts))
    s_min = c - w_min + 1
    if s_min <= t_hat + 2:
        return 0, np.nan
    thg, Q_gen, ok = generic_on(s_min)
    if not ok:
        return 0, np.nan
    st["b_gen"] = thg
    s_best, Q_gen_best = s_min, Q_gen
    starts = []
    w_max = int(round(max(cfg.windows_b_s) / Ts))
    if "b_start" in st and st["b_start"] < s_min and c - st["b_start"] + 1 <= w_max:
        starts.append(st["b_start"])  # the stationary window found before, grown
    starts += [c - int(round(W_s / Ts)) + 1 for W_s in sorted(cfg.windows_b_s, reverse=True)]
    for s_ in starts:
        if s_ >= s_best or s_ <= t_hat + 2:
            continue
        thg2, Qg2, ok2 = generic_on(s_)
        if ok2:
            s_best, Q_gen_best = s_, Qg2
            st["b_gen"] = thg2
            break
    s_ = s_best
    st["b_start"] = s_
    wb = c - s_ + 1
    best = None
    for j, fam in enumerate(model.families):
        lam0 = float(st[("b", j)][0] if ("b", j) in st else st.get(("sw", j), (0.0,))[0])
        lam, Q = oe_family_fit(
            ctx.y, ctx.u, s_, c, th0, fam.tabo, fam.L0, fam.dL, lam0, nk, cfg.n_iter, Fs, False
        )
        st[("b", j)] = (lam, Q / wb)
        if best is None or Q < best[0]:
            best = (Q, j, lam)
    assert best is not None  # at least one family (checked on entry)
    Q_p, j, lam = best
    Q_gen = min(Q_gen_best, Q_p)
    fam0 = model.families[0]
    _, Q0 = oe_family_fit(
        ctx.y, ctx.u, s_, c, th0, fam0.tabo, fam0.L0, fam0.dL, 0.0, nk, cfg.n_iter, Fs, True
    )
    gen_ok, p_ok, ev_ok = decide(Q0, Q_gen, Q_p, wb, 6, 1, s2, cfg, h, "B")
    if not gen_ok:
        return 0, np.nan
    if p_ok:
        return (label_code(j, math.exp(lam)) if ev_ok else 0), math.exp(lam) - 1.0
    return UNKNOWN, np.nan
