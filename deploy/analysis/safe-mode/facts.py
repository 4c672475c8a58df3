"""Dynamics facts: roots, e-folding, energy levels, the saddle, holding dipoles."""
import numpy as np, math
import fpmodel as fm
P = fm.params()
mb = P[5]
near, far = fm.equilibria(P)
c = P[2] + P[3]
def U(rho, mu, th1=0.0):
    x = fm.eq_state(P, rho); x[0] = th1
    x[4] = fm.omega(P) * rho * 1.0  # at rest in RSW: w2 = u2 - Omega rho c2 = 0 with c2=1
    return fm.energy(x, mu, P)
print(f"near rho {near:.7f} (gap {1e3*(near-c):.4f} mm), far rho {far:.7f} (gap {1e3*(far-c):.4f} mm)")
A, B = fm.linearize(P, far, mb)
ev = np.linalg.eigvals(A); lam = max(ev.real)
print(f"far: unstable eigenvalue {lam:.6f} /s, e-folding {1/lam:.1f} s; eigs {np.round(ev,6)}")
A2, _ = fm.linearize(P, near, mb); print("near eigs", np.round(np.linalg.eigvals(A2), 6))
Un, Uf = U(near, mb), U(far, mb)
print(f"U_near {Un:.6e} J, U_far(saddle) {Uf:.6e} J, well depth {Uf-Un:.4e} J "
      f"(= 1/2 mu_red v^2 with v = {math.sqrt(2*(Uf-Un)/50):.4e} m/s)")
# inner turning point at saddle energy (no damping)
from scipy.optimize import brentq
rt = brentq(lambda r: U(r, mb) - Uf, c + 1e-3, near)
print(f"inner turning point at saddle energy (undamped): gap {1e3*(rt-c):.3f} mm")
# minimum of mu_bar(rho): stability boundary of the family
rr = np.linspace(near + 1e-5, far, 20001); mus = [fm.mu_hold(P, r) for r in rr]
i = int(np.argmin(mus)); print(f"mu_bar(rho) min {mus[i]:.5f} at rho {rr[i]:.5f} (gap {1e3*(rr[i]-c):.2f} mm): family unstable beyond")
# (rho, theta1) potential: lowest escape saddle?
for th in (0.0, 0.2, 0.5, 1.0, math.pi/2):
    vals = [U(r, mb, th) for r in np.linspace(0.62, 1.2, 2000)]
    print(f" theta1 {th:.2f}: max over rho in [0.62,1.2] of U - U_saddle = {max(vals)-Uf:+.3e} J, U(1.2)-U_saddle = {vals[-1]-Uf:+.3e}")
# holding dipoles for the far root at k * s_far
for kap in (1.25, 1.5, 2.0, 3.0):
    r = c + kap * (far - c); ms = fm.mu_hold(P, r)
    nr, fr = fm.equilibria(P, ms, s_max=1.0)
    bar = U(fr, ms) - U(far, ms)
    print(f" kappa {kap}: mu_s {ms:.4f} ({ms/mb:.3f} mu_bar), its roots gaps {1e3*(nr-c):.3f} / {1e3*(fr-c):.1f} mm, "
          f"barrier above the entry point (rho_far, at rest) {bar:.3e} J")
