"""The constants follow FormationParams: fsw and truth both on a non-default formation
(the fsw knows it), far +-0.2 mm, SafeHold commanded at 500 s, 6000 s."""
import numpy as np, fpmodel as fm, fpsim, safemode as sm
sets = {"Table 1": {}, "d0 0.015": dict(d0=0.015), "d0 0.03": dict(d0=0.03), "m 60/140": dict(m1=60.0, m2=140.0),
        "C 0.5": dict(C=0.5), "C 2.0": dict(C=2.0), "alt 400 km": dict(alt=400e3), "alt 1500 km": dict(alt=1500e3),
        "mu_bar 0.30": dict(mu_bar=0.30), "radii 0.2/0.5": dict(delta1=0.2, delta2=0.5)}
for name, kw in sets.items():
    P = fm.params(**kw)
    try:
        k = sm.constants(P)
    except Exception as e:
        print(name, "no design:", e); continue
    K, _, _ = fm.lqr(P, k["far"], P[5]); xbar = fm.eq_state(P, k["far"]); c = P[2] + P[3]
    A, _ = fm.linearize(P, k["far"], P[5]); lam = max(np.linalg.eigvals(A).real)
    res = []
    for d in (2e-4, -2e-4):
        x0 = xbar.copy(); x0[2] += d
        _, _, xe = fpsim.simulate(P, P, x0, 500.1, K, xbar, P[5], 500.0, 0, np.array([0.0]), 0.0, 10.0, 100)
        rung, cert, ok_c = sm.choose_rung(P, xe)
        kk = sm.constants_for(P, rung[0])
        rec, st, _ = fpsim.simulate(P, P, x0, 6000.0, K, xbar, P[5], 500.0, 0, sm.profile(kk), 0.0, 10.0, 100)
        ok = st[5] == 0 and st[0] > 0 and st[1] < 0.2 and st[3] - st[2] < 1e-3
        res.append(f"{d*1e3:+.1f}: gap [{st[0]*1e3:.2f},{st[1]*1e3:.1f}] mm rng {1e6*(st[3]-st[2]):.1f} um {'PASS' if ok else 'FAIL'}")
    print(f"{name:14s} gaps near/far {k['s_near']*1e3:.2f}/{k['s_far']*1e3:.1f} mm, e-fold {1/lam:.0f} s, mu_s {k['mu_s']:.4f} "
          f"({k['mu_s']/P[5]:.2f} mu_bar), T_hold {k['t_hold']:.0f} s, T_ramp {k['t_ramp']:.0f} s | " + " | ".join(res))
