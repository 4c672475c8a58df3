import numpy as np, fpmodel as fm, fpsim, sys
P = fm.params(); near, far = fm.equilibria(P); c = P[2]+P[3]
K, A, B = fm.lqr(P, far, P[5]); xbar = fm.eq_state(P, far)
for kap in (1.25, 1.5, 2.0, 3.0):
    ms = fm.mu_hold(P, c + kap*(far-c))
    for th, tr in ((0.0, 0.0), (600.0, 200.0), (1000.0, 200.0)):
        if th == 0.0:
            prof = np.array([1.0, ms, 1e9, 1.0])   # hold forever
        else:
            prof = np.array([1.0, ms, th, tr])
        row = []
        for d in (2e-4, -2e-4):
            for bad in (0, 5):
                x0 = xbar.copy(); x0[2] += d
                rec, st, _ = fpsim.simulate(P, P, x0, 6000.0, K, xbar, P[5], 500.0, bad, prof, 0.0, 10.0, 10)
                row.append(f"{d*1e3:+.1f}/{bad}: gap[{st[0]*1e3:.2f},{st[1]*1e3:.2f}]mm rng{(st[3]-st[2])*1e6:.1f}um fin{(st[4]-c)*1e3:.3f}")
        print(f"kap {kap} mu_s {ms:.4f} hold {th} ramp {tr}:", " | ".join(row))
