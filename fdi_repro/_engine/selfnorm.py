"""Kernels of the self-normalised detection of the GLR scheme (:mod:`fdi_repro.schemes.glr`):
on-line noise levels, two capped variance CUSUMs normalised by them and their alarm episodes
with re-arming (:func:`monitor_kernel`); the variance CUSUM of the residual of an accepted
linear hypothesis (:func:`lin_monitor`, the controller channel's monitor).
"""

from __future__ import annotations

import math

from .jit import _kernel

__all__ = ["monitor_kernel", "lin_monitor"]


@_kernel()
def monitor_kernel(
    rp,
    rc,
    vc,
    arm,
    s2p0,
    s2c0,
    s2c_floor,
    lam_s,
    n_init,
    clip2,
    kappa,
    rho_p,
    rho_c,
    h,
    g_cap,
    n_off,
    fd,
    onset,
    gp_out,
    gc_out,
    lastp,
    lastc,
    s2p_out,
    s2c_out,
    chan,
    off_level,
    vm,
):
    """Detection of one run (arrays of length K; outputs written).

    rp : plant OE residual; rc, vc : controller parity residual and its validity.
    s2p0, s2c0 : training variances (start of the estimates); s2c_floor : floor of the
    controller variance.  lam_s : forgetting of the variance estimates (per sample) once
    ``n_init`` samples have been averaged (a growing mean before).  clip2 : winsorising level
    (in variances) of one squared residual.  kappa : inflation of the variance in use by
    ``kappa sqrt(2 / n_eff)`` (its own sampling uncertainty).  rho_p, rho_c : variance ratios
    the CUSUMs are tuned to; h : threshold; g_cap : cap of the statistics; n_off : samples at
    zero of both statistics that end an alarm.
    chan : (K,) int: bit 1 plant, bit 2 controller crossed within the episode.
    """
    K = rp.shape[0]
    s2p = s2p0
    s2c = s2c0
    np_ = 0.0
    nc_ = 0.0
    gp = 0.0
    gc = 0.0
    lzp = 0
    lzc = 0
    on = False
    zeros = 0
    mask = 0
    ap = 1.0 - 1.0 / rho_p
    bp = math.log(rho_p)
    ac = 1.0 - 1.0 / rho_c
    bc = math.log(rho_c)
    for k in range(K):
        # variance in use (from the previous samples), inflated by its own uncertainty
        up = s2p * (1.0 + kappa * math.sqrt(2.0 / max(np_, 2.0))) + vm[k]
        uc = max(s2c * (1.0 + kappa * math.sqrt(2.0 / max(nc_, 2.0))), s2c_floor)
        zp = rp[k] * rp[k] / up
        zc = rc[k] * rc[k] / uc if vc[k] else 1.0
        if k >= arm:
            gp = min(max(0.0, gp + 0.5 * (ap * zp - bp)), g_cap)
            if vc[k]:
                gc = min(max(0.0, gc + 0.5 * (ac * zc - bc)), g_cap)
        if gp == 0.0:
            lzp = k
        if gc == 0.0:
            lzc = k
        gp_out[k] = gp
        gc_out[k] = gc
        lastp[k] = lzp
        lastc[k] = lzc
        crossed = (gp >= h) or (gc >= h)
        if not on:
            if crossed and k >= arm:
                on = True
                onset[k] = True
                zeros = 0
                mask = 0
        if on:
            if gp >= h:
                mask |= 1
            if gc >= h:
                mask |= 2
            if gp < off_level and gc < off_level:
                zeros += 1
                if zeros >= n_off:
                    on = False
            else:
                zeros = 0
        fd[k] = on
        chan[k] = mask if on else 0
        # noise levels: updated outside alarms and while the statistics are quiet
        quiet = (not on) and gp < 0.25 * h and gc < 0.25 * h
        if quiet and k >= 10:
            if np_ < n_init:
                np_ += 1.0
                w = 1.0 / np_
            else:
                w = lam_s
                np_ = min(np_ + 1.0, 2.0 / lam_s)
            x = rp[k] * rp[k]
            if np_ > n_init:
                x = min(x, clip2 * s2p)
            s2p = (1.0 - w) * s2p + w * x
            if vc[k]:
                if nc_ < n_init:
                    nc_ += 1.0
                    wc = 1.0 / nc_
                else:
                    wc = lam_s
                    nc_ = min(nc_ + 1.0, 2.0 / lam_s)
                xc = rc[k] * rc[k]
                if nc_ > n_init:
                    xc = min(xc, clip2 * s2c)
                s2c = (1.0 - wc) * s2c + wc * xc
        s2p_out[k] = s2p * (1.0 + kappa * math.sqrt(2.0 / max(np_, 2.0)))
        s2c_out[k] = max(s2c * (1.0 + kappa * math.sqrt(2.0 / max(nc_, 2.0))), s2c_floor)


@_kernel()
def lin_monitor(eps, X, coef, valid, k_from, k_end, s2, rho, h):
    """The same for the controller channel: residual ``eps - X coef`` (X (K, p))."""
    a = 1.0 - 1.0 / rho
    b = math.log(rho)
    G = 0.0
    for k in range(k_from, k_end + 1):
        if not valid[k]:
            continue
        e = eps[k]
        for j in range(X.shape[1]):
            e -= X[k, j] * coef[j]
        G = max(0.0, G + 0.5 * (a * e * e / s2 - b))
        if G >= h:
            return k
    return -1
