"""How fast may the formation move inward at SafeHold entry before it touches? (kappa ladder rung 1.5
and today's mu_bar, entry at the far root, nominal truth)"""
import numpy as np, fpmodel as fm, fpsim, safemode as sm
P = fm.params(); k = sm.constants(P)
for name, prof in (("capture k1.5", sm.profile(k)), ("mu_bar", np.array([0.0]))):
    for u1 in (-3e-3, -5e-3, -1e-2, -2e-2, -3e-2, -5e-2):
        x0 = fm.eq_state(P, k["far"]); x0[3] = u1
        rec, st, _ = fpsim.simulate(P, P, x0, 3000.0, np.zeros(6), x0, P[5], 0.0, 0, prof, 0.0, 10.0, 100)
        print(f"{name:13s} u1 {u1*1e3:+6.1f} mm/s: min gap {st[0]*1e3:7.3f} mm, max gap {st[1]*1e3:6.1f} mm, status {st[5]:.0f}, "
              f"rho range last 1000 s {(st[3]-st[2])*1e6:.1f} um, certificate(k1.5) {sm.certificate(P, sm.ladder(P)[0], x0):+.2f}")
