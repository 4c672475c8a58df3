"""Case (b) alternative: Eq. 10 flown on an open-loop prediction of the last good state (nominal
model, as the nav filter's prediction does), for how long? Truth dispersed, entry at 500 s."""
import numpy as np, fpmodel as fm, fpsim, safemode as sm
P = fm.params(); k = sm.constants(P)
K, _, _ = fm.lqr(P, k["far"], P[5]); xbar = fm.eq_state(P, k["far"])
cases = {"nominal": {}, "d0 0.018": dict(d0=0.018), "d0 0.022": dict(d0=0.022), "m1 105, m2 95": dict(m1=105.0, m2=95.0),
         "C 1.1": dict(C=1.1), "worst (d0 .022, m 95/95, C .9)": dict(d0=0.022, m1=95.0, m2=95.0, C=0.9)}
print("drift of rho from its value at entry while Eq. 10 flies the prediction (then capture at 1000 s)")
for name, kw in cases.items():
    Pt = fm.params(**kw); rf = fm.equilibria(Pt)[-1]
    x0 = fm.eq_state(Pt, rf); x0[2] += 2e-4
    prof = np.concatenate([[2.0, 1000.0], sm.profile(k)])
    rec, st, xe = fpsim.simulate(Pt, P, x0, 6500.0, K, xbar, P[5], 500.0, 5, prof, 0.0, 10.0, 1)
    t, rho = rec[:, 0], rec[:, 1]
    i0 = np.argmin(abs(t - 500.0)); d = np.abs(rho - rho[i0]); d[t < 500] = 0
    ts = []
    for th in (1e-5, 1e-4, 5e-4, 1e-3):
        j = np.nonzero(d > th)[0]; ts.append((t[j[0]] - 500.0) if len(j) else np.nan)
    ok = st[5] == 0 and st[0] > 0 and st[1] < 0.2 and st[3] - st[2] < 1e-3
    print(f" {name:32s} truth far root {rf:.5f}, rho at entry {rho[i0]:.5f}: |drift| > 10 um after {ts[0]:.0f} s, "
          f"> 0.1 mm {ts[1]:.0f} s, > 0.5 mm {ts[2]:.0f} s, > 1 mm {ts[3]:.0f} s; capture at 1000 s then: "
          f"gap [{st[0]*1e3:.2f}, {st[1]*1e3:.1f}] mm, range {1e6*(st[3]-st[2]):.1f} um {'PASS' if ok else 'FAIL'}")
