"""Step 1: reproduce the measured far-SafeHold loss (today's SafeHold = mu_bar at the far root)."""
import numpy as np, time
import fpmodel as fm, fpsim
from scipy.integrate import solve_ivp

P = fm.params()
near, far = fm.equilibria(P)
K, A, B = fm.lqr(P, far, P[5])
xbar = fm.eq_state(P, far)
out = {}
for d in (+2e-4, -2e-4):
    x0 = xbar.copy(); x0[2] += d
    t0 = time.time()
    rec, st, _ = fpsim.simulate(P, P, x0, 6000.0, K, xbar, P[5], 500.0, 0, np.array([0.0]), 0.0, 10.0, 1)
    t, rho = rec[:, 1 - 1], rec[:, 1]
    def at(tt): return rho[np.argmin(abs(rec[:, 0] - tt))] - far
    print(f"d_rho {d*1e3:+.1f} mm: off root at 500 s {at(500)*1e6:.3f} um, 3000 s {at(3000)*1e3:.3f} mm, "
          f"rho(6000) {st[4]:.4f} m, min gap {st[0]*1e3:.2f} mm, max gap {st[1]:.4f} m, status {st[5]:.0f}, "
          f"rho range last 1000 s {(st[3]-st[2])*1e3:.3f} mm  [{time.time()-t0:.1f}s]")
    out[d] = rec
# accuracy check of RK4 2x0.05 vs DOP853 on the +0.2 mm case, 500..3000 s, mu_bar held
x500 = None
x0 = xbar.copy(); x0[2] += 2e-4
rec, st, _ = fpsim.simulate(P, P, x0, 500.0, K, xbar, P[5], 1e9, 0, np.array([0.0]), 0.0, 10.0, 1)
# re-run up to 500 s and grab the state by simulating with entry at 500 and t_end 500.0 is not exposing x;
# instead integrate mu_bar from the same x0 from t=0 with both integrators (open loop) for 3000 s
def f(t, x):
    o = np.zeros(6); fm.rhs(x, P[5], P, o); return o
sol = solve_ivp(f, (0, 3000), x0, method="DOP853", rtol=1e-12, atol=1e-15)
rec2, st2, _ = fpsim.simulate(P, P, x0, 3000.0, K, xbar, P[5], 0.0, 0, np.array([0.0]), 0.0, 10.0, 1)
print("open loop mu_bar 3000 s: DOP853 rho", sol.y[2, -1], " RK4 rho", st2[4], " diff", sol.y[2, -1] - st2[4])
