"""Monte Carlo of the far-safe SafeHold over the campaign's dispersions (and a wider stress set).
Usage: mc.py ARM N SEED   ARM in {campaign, stress}
campaign: truth m1, m2 ~ TN(100, 2.5, 95..105) kg, d0 ~ U(0.018, 0.022) m, C ~ U(0.9, 1.1) N s/m
          (the fsw keeps Table 1), initial offsets rho U(+-3 mm), theta1, theta2 U(+-3 mrad),
          u1 U(+-1e-5 m/s), theta1_dot, theta2_dot U(+-1e-5 rad/s); Eq. 10 about the far root until
          SafeHold at t_entry ~ U(1, 3000) s; half commanded, half lost state (5 held cycles);
          then 5500 s.  Success: 0 < gap < 0.2 m throughout, rho range over the last 1000 s < 1 mm.
stress:   SafeHold at t = 0 straight from the offset state (no Regulate), offsets rho U(-20, +40) mm,
          u1 U(+-5e-4 m/s), theta1, theta2 U(+-0.2 rad), their rates U(+-5e-4 rad/s);
          masses U(80, 120) kg, d0 U(0.016, 0.024) m, C U(0.7, 1.3); 4000 s."""
import sys, time, json, numpy as np
import fpmodel as fm, fpsim, safemode as sm

arm = sys.argv[1] if len(sys.argv) > 1 else "campaign"
adaptive = len(sys.argv) > 4 and sys.argv[4] == "ladder"
N = int(sys.argv[2]) if len(sys.argv) > 2 else 200
seed = int(sys.argv[3]) if len(sys.argv) > 3 else 1
rng = np.random.default_rng(seed)
P = fm.params(); k = sm.constants(P); prof_cap = sm.profile(k)
K, _, _ = fm.lqr(P, k["far"], P[5]); xbar = fm.eq_state(P, k["far"])

def tn(mean, sd, lo, hi):
    while True:
        v = rng.normal(mean, sd)
        if lo <= v <= hi:
            return v

rows = []
t0 = time.time()
for n in range(N):
    if arm == "campaign":
        Pt = fm.params(m1=tn(100, 2.5, 95, 105), m2=tn(100, 2.5, 95, 105),
                       d0=rng.uniform(0.018, 0.022), C=rng.uniform(0.9, 1.1))
        rf = fm.equilibria(Pt)[-1]
        dx = np.array([rng.uniform(-3e-3, 3e-3), rng.uniform(-3e-3, 3e-3), rng.uniform(-3e-3, 3e-3),
                       rng.uniform(-1e-5, 1e-5), rf * rng.uniform(-1e-5, 1e-5), rf * rng.uniform(-1e-5, 1e-5)])
        dx = dx[[0, 1, 2, 3, 4, 5]]
        t_entry = float(np.round(rng.uniform(1, 3000), 1)); bad = 5 if n % 2 else 0
        t_end = t_entry + 5500.0
    else:
        Pt = fm.params(m1=rng.uniform(80, 120), m2=rng.uniform(80, 120),
                       d0=rng.uniform(0.016, 0.024), C=rng.uniform(0.7, 1.3))
        rf = fm.equilibria(Pt)[-1]
        dx = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-0.02, 0.04),
                       rng.uniform(-5e-4, 5e-4), rf * rng.uniform(-5e-4, 5e-4), rf * rng.uniform(-5e-4, 5e-4)])
        t_entry = 0.0; bad = 0; t_end = 4000.0
    # state order: theta1, theta2, rho, u1, u2, u3 ; dx above is [th1, th2, rho, u1, u2, u3]
    x0 = fm.eq_state(Pt, rf) + dx
    _, _, xe = fpsim.simulate(Pt, P, x0, t_entry + 0.1, K, xbar, P[5], t_entry, bad, np.array([0.0]), 0.0, 10.0, 100)
    choice = sm.choose(P, k, xe, True)
    prof = prof_cap if choice == "capture" else np.array([0.0])
    rung, cert, certified = sm.choose_rung(P, xe)
    if adaptive and choice == "capture":
        prof = sm.profile(sm.constants_for(P, rung[0]))
    rec, st, _ = fpsim.simulate(Pt, P, x0, t_end, K, xbar, P[5], t_entry, bad, prof, 0.0, 10.0, 100)
    ok = bool(st[5] == 0 and st[0] > 0 and st[1] < 0.2 and st[3] - st[2] < 1e-3)
    rows.append(dict(n=n, ok=ok, choice=choice, bad=bad, t_entry=t_entry, m1=Pt[0], m2=Pt[1], d0=Pt[4], C=Pt[6],
                     dx=dx.tolist(), e_rel=float(sm.e_rel(P, k, xe)), rho_entry=float(xe[2]), u1_entry=float(xe[3]),
                     min_gap=float(st[0]), max_gap=float(st[1]), rng_last=float(st[3] - st[2]), status=int(st[5]),
                     final_gap=float(st[4] - Pt[2] - Pt[3]), kappa=rung[0] if adaptive else sm.KAPPA, cert15=float(sm.certificate(P, sm.ladder(P)[0], xe)), cert=float(cert), certified=bool(certified)))
json.dump(rows, open(f"mc_{arm}_{N}_{seed}{'_ladder' if adaptive else ''}.json", "w"))
okn = sum(r["ok"] for r in rows)
from math import comb
def cp_lower(s, n, a=0.05):  # Clopper-Pearson one-sided lower bound
    from scipy.stats import beta
    return 0.0 if s == 0 else beta.ppf(a, s, n - s + 1)
def cp_upper(s, n, a=0.05):
    from scipy.stats import beta
    return 1.0 if s == n else beta.ppf(1 - a, s + 1, n - s)
print(f"{arm}: {okn}/{N} ok; 95% two-sided interval of the success probability "
      f"[{cp_lower(okn, N, 0.025):.4f}, {cp_upper(okn, N, 0.025):.4f}]  [{time.time()-t0:.0f}s]")
mg = [r["min_gap"] for r in rows]; xg = [r["max_gap"] for r in rows]; rl = [r["rng_last"] for r in rows]
print(f" min gap: min {min(mg)*1e3:.2f} mm; max gap: max {max(xg)*1e3:.1f} mm; rho range last 1000 s: max {max(rl)*1e6:.1f} um")
cert_ok = [r for r in rows if r["cert15"] >= sm.CERT_MIN]
print(f" kappa-1.5 certificate >= {sm.CERT_MIN}: {len(cert_ok)} runs, of which ok {sum(r['ok'] for r in cert_ok)}")
if adaptive:
    print(f" rungs used: {dict((kk, sum(r['kappa']==kk for r in rows)) for kk in sm.KAPPA_LADDER)}; uncertified {sum(not r['certified'] for r in rows)}, of which ok {sum(r['ok'] for r in rows if not r['certified'])}")
print(f" choices: {dict((c, sum(r['choice']==c for r in rows)) for c in ('capture','near-hold'))}")
for r in rows:
    if not r["ok"]:
        print("  FAIL", {kk: (round(v, 5) if isinstance(v, float) else v) for kk, v in r.items() if kk != "dx"}, np.round(r["dx"], 5).tolist())
