"""Envelope grids: SafeHold (capture) entered at t = 0 from the far root plus an offset, nominal truth.
Success: no contact, gap < 0.2 m throughout, rho's range over the last 1000 s < 1 mm, and rho
within 1 mm of the near root at the end. Usage: envelope.py [kappa] [t_end]"""
import sys, time, json, numpy as np
import fpmodel as fm, fpsim, safemode as sm

def run(P, k, dx, prof, t_end=3000.0, Pt=None):
    Pt = P if Pt is None else Pt
    x0 = fm.eq_state(P, k["far"]) + dx
    K = np.zeros(6); xbar = fm.eq_state(P, k["far"])
    rec, st, _ = fpsim.simulate(Pt, P, x0, t_end, K, xbar, P[5], 0.0, 0, prof, 0.0, 10.0, 100)
    c = Pt[2] + Pt[3]
    ok = st[5] == 0 and st[0] > 0 and st[1] < 0.2 and (st[3] - st[2]) < 1e-3 and abs(st[4] - k["near"]) < 1e-3
    return ok, st

def grid(P, k, prof, i, ri, j, rj, t_end):
    res = np.zeros((len(ri), len(rj)), bool); mg = np.zeros_like(res, float); xg = np.zeros_like(mg)
    for a, vi in enumerate(ri):
        for b, vj in enumerate(rj):
            dx = np.zeros(6); dx[i] += vi; dx[j] += vj
            ok, st = run(P, k, dx, prof, t_end)
            res[a, b] = ok; mg[a, b] = st[0]; xg[a, b] = st[1]
    return res, mg, xg

if __name__ == "__main__":
    kap = float(sys.argv[1]) if len(sys.argv) > 1 else sm.KAPPA
    t_end = float(sys.argv[2]) if len(sys.argv) > 2 else 3000.0
    P = fm.params(); k = sm.constants(P, kappa=kap); prof = sm.profile(k)
    rho_f = k["far"]
    out = {}
    t0 = time.time()
    # 1. rho offset x u1 (rho_dot)
    ri = np.linspace(-0.06, 0.09, 31); rj = np.linspace(-3e-3, 3e-3, 31)
    res, mg, xg = grid(P, k, prof, 2, ri, 3, rj, t_end)
    print(f"kappa {kap}: mu_s {k['mu_s']:.4f}  [{time.time()-t0:.0f}s]")
    print("grid d_rho (rows, mm) x u1 (cols, mm/s): '#' ok, '.' fail")
    print("        " + "".join(f"{v*1e3:+.1f}"[0:4].rjust(1)[0] if False else "" for v in rj))
    for a, v in enumerate(ri):
        print(f"{v*1e3:+7.1f} " + "".join("#" if r else "." for r in res[a]))
    print("cols u1 from", rj[0], "to", rj[-1])
    # outward-speed tolerance at the root and inward
    a0 = np.argmin(abs(ri - 0.0))
    okc = rj[res[a0]]
    print(f"at d_rho = 0: u1 captured in [{okc.min()*1e3:.2f}, {okc.max()*1e3:.2f}] mm/s; min gap over ok cells {mg[res].min()*1e3:.2f} mm, max gap {xg[res].max()*1e3:.1f} mm")
    out["rho_u1"] = dict(ri=ri.tolist(), rj=rj.tolist(), ok=res.tolist(), min_gap=mg.tolist(), max_gap=xg.tolist())
    # 2. theta1 x theta1 rate (u2 offset = rho * d theta1dot)
    ti = np.linspace(-0.5, 0.5, 21); tj = np.linspace(-1.5e-3, 1.5e-3, 21)
    res2, mg2, xg2 = grid(P, k, prof, 0, ti, 4, tj * rho_f, t_end)
    print("grid theta1 (rows, rad) x theta1_dot (cols, -1.5..1.5 mrad/s)")
    for a, v in enumerate(ti):
        print(f"{v:+6.2f} " + "".join("#" if r else "." for r in res2[a]))
    out["th1"] = dict(ri=ti.tolist(), rj=tj.tolist(), ok=res2.tolist(), min_gap=mg2.tolist())
    # 3. theta2 x theta2 rate (u3 offset = rho * d theta2dot)
    res3, mg3, xg3 = grid(P, k, prof, 1, ti, 5, tj * rho_f, t_end)
    print("grid theta2 (rows, rad) x theta2_dot (cols, -1.5..1.5 mrad/s)")
    for a, v in enumerate(ti):
        print(f"{v:+6.2f} " + "".join("#" if r else "." for r in res3[a]))
    out["th2"] = dict(ri=ti.tolist(), rj=tj.tolist(), ok=res3.tolist(), min_gap=mg3.tolist())
    json.dump(out, open(f"envelope_k{kap}.json", "w"))
    print(f"done [{time.time()-t0:.0f}s]")
