"""Closed-loop simulation: Eq. 10 (Regulate) until SafeHold entry, then a safe-mode dipole profile.

Truth parameters Pt may differ from the FSW's nominal Pn (dispersion). 10 Hz zero-order hold,
RK4 substeps (default 2 x 0.05 s; checked against DOP853 in check_repro.py).

Safe profiles (prof[0] = kind):
  kind 0: mu_bar                                   (today's SafeHold)
  kind 1: capture: mu_s for T_hold, linear ramp to mu_bar over T_ramp, then mu_bar
          prof = [1, mu_s, T_hold, T_ramp]
  kind 2: Eq. 10 on an open-loop prediction (nominal model, from the state at entry) for T_pred,
          then the profile prof[2:] (e.g. [0] = mu_bar, or [1, mu_s, T_hold, T_ramp])
          prof = [2, T_pred, ...]
  kind 3: Eq. 10 on the true state for T_pred, then prof[2:]   [diagnostic]
"""
import math
import numpy as np
from numba import njit
from fpmodel import rk4_step, energy


@njit(cache=True)
def safe_mu(prof, tau, mu_bar):
    kind = int(prof[0])
    if kind == 1:
        mu_s, th, tr = prof[1], prof[2], prof[3]
        if tau < th:
            return mu_s
        if tau < th + tr:
            return mu_s + (mu_bar - mu_s) * (tau - th) / tr
        return mu_bar
    return mu_bar


@njit(cache=True)
def simulate(Pt, Pn, x0, t_end, K, xbar, mu_ff, t_entry, bad_cycles, prof, mu_min, mu_max,
             rec_every, period=0.1, nsub=2):
    """Returns (rec[n,5]: t, rho, u1, mu, theta1 ; stats[8]; x at entry)
    stats: 0 min gap, 1 max gap, 2 rho min last 1000 s, 3 rho max last 1000 s, 4 final rho,
           5 status (0 ok, 1 contact, 2 beyond 1 m), 6 rho at entry, 7 max gap after entry"""
    n = int(round(t_end / period))
    nrec = n // rec_every + 1
    rec = np.zeros((nrec, 5))
    x = x0.copy()
    xp = np.zeros(6)  # open-loop prediction (kind 2)
    k1 = np.zeros(6); k2 = np.zeros(6); k3 = np.zeros(6); k4 = np.zeros(6); tmp = np.zeros(6)
    h = period / nsub
    c = Pt[2] + Pt[3]
    mu_bar_n = Pn[5]
    stats = np.zeros(8)
    xe = np.zeros(6)  # the state at entry (the last good state in the lost-state case)
    th1max = 0.0
    stats[0] = 1e9; stats[1] = -1e9; stats[2] = 1e9; stats[3] = -1e9; stats[7] = -1e9
    i_entry = int(round(t_entry / period))
    mu_last = mu_ff
    t_last_window = t_end - 1000.0
    kind = int(prof[0])
    ir = 0
    for k in range(n):
        t = k * period
        if k < i_entry:
            mu = mu_ff
            for i in range(6):
                mu -= K[i] * (x[i] - xbar[i])
        elif k < i_entry + bad_cycles:
            mu = mu_last  # Regulate holds the last command on bad cycles
            if k == i_entry:
                for i in range(6):
                    xp[i] = x[i]
        else:
            if k == i_entry and bad_cycles == 0:
                for i in range(6):
                    xp[i] = x[i]
            tau = (k - i_entry - bad_cycles) * period
            if kind == 2 and tau < prof[1]:
                mu = mu_ff
                for i in range(6):
                    mu -= K[i] * (xp[i] - xbar[i])
            elif kind == 3 and tau < prof[1]:
                mu = mu_ff
                for i in range(6):
                    mu -= K[i] * (x[i] - xbar[i])
            elif kind == 3 or kind == 2:
                mu = safe_mu(prof[2:], tau - prof[1], mu_bar_n)
            else:
                mu = safe_mu(prof, tau, mu_bar_n)
        if not (mu == mu):
            mu = mu_bar_n
        if mu < mu_min:
            mu = mu_min
        if mu > mu_max:
            mu = mu_max
        mu_last = mu
        if k % rec_every == 0 and ir < nrec:
            rec[ir, 0] = t; rec[ir, 1] = x[2]; rec[ir, 2] = x[3]; rec[ir, 3] = mu; rec[ir, 4] = x[0]
            ir += 1
        if k == i_entry:
            stats[6] = x[2]
            for i in range(6):
                xe[i] = x[i]
        for j in range(nsub):
            rk4_step(x, mu, Pt, h, k1, k2, k3, k4, tmp)
            if kind == 2 and k >= i_entry:
                rk4_step(xp, mu, Pn, h, k1, k2, k3, k4, tmp)
            g = x[2] - c
            if g < stats[0]:
                stats[0] = g
            if g > stats[1]:
                stats[1] = g
            if k >= i_entry and g > stats[7]:
                stats[7] = g
            if g <= 0.0:
                stats[5] = 1
                stats[4] = x[2]
                return rec[:ir], stats, xe
            if g > 1.0 or not (g == g):
                stats[5] = 2
                stats[4] = x[2]
                return rec[:ir], stats, xe
        if (k + 1) * period > t_last_window:
            if x[2] < stats[2]:
                stats[2] = x[2]
            if x[2] > stats[3]:
                stats[3] = x[2]
    stats[4] = x[2]
    return rec[:ir], stats, xe
