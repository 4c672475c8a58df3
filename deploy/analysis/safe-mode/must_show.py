"""The required cases in the Python model: far +-0.2 mm, SafeHold at 500 s commanded and
by a lost state (5 bad cycles of held command first), 6000 s; and the near root's SafeHold."""
import sys, numpy as np
import fpmodel as fm, fpsim, safemode as sm

P = fm.params(); k = sm.constants(P)
RECS = {}
c = P[2] + P[3]
def case(target, d_rho, bad, design, t_entry=500.0, t_end=6000.0, Pt=None, pred_s=0.0, verbose=True):
    Pt = P if Pt is None else Pt
    rho_t = k["far"] if target == "far" else k["near"]
    w = (0, 0, 1e3, 0, 0, 0) if target == "far" else (0, 0, 1e3, 1e6, 0, 0)
    K, _, _ = fm.lqr(P, rho_t, P[5], w)
    xbar = fm.eq_state(P, rho_t)
    x0 = fm.eq_state(Pt, fm.equilibria(Pt)[1 if target == "far" else 0]); x0[2] += d_rho
    # the state at entry decides the profile (as the fsw would, on its last good state)
    _, _, xe = fpsim.simulate(Pt, P, x0, t_entry + 0.1, K, xbar, P[5], t_entry, bad, np.array([0.0]), 0.0, 10.0, 10)
    if design == "today":
        choice, prof = "mu_bar", np.array([0.0])
    else:
        choice = sm.choose(P, k, xe, target == "far")
        rung, cert, certified = sm.choose_rung(P, xe)
        prof = sm.profile(sm.constants_for(P, rung[0])) if choice == "capture" else np.array([0.0])
        if choice == "capture":
            choice = f"capture(k{rung[0]},cert {cert:.2f})"
        if pred_s > 0 and choice.startswith("capture"):
            prof = np.concatenate([[2.0, pred_s], prof])
    rec, st, _ = fpsim.simulate(Pt, P, x0, t_end, K, xbar, P[5], t_entry, bad, prof, 0.0, 10.0, 10)
    RECS[(target, d_rho, bad, design, pred_s)] = rec
    t, rho, th1 = rec[:, 0], rec[:, 1], rec[:, 4]
    rn = fm.equilibria(Pt)[0]
    off = np.abs(rho - rn) > 1e-3
    settle = t[np.nonzero(off)[0][-1] + 1] if off.any() and st[5] == 0 and not off[-1] else (np.nan if off[-1] else t[0])
    last = t > t_end - 1000
    r = dict(target=target, d_rho_mm=d_rho * 1e3, entry="lost" if bad else "commanded", design=design, choice=choice,
             e_rel=sm.e_rel(P, k, xe), min_gap_mm=st[0] * 1e3, max_gap_mm=st[1] * 1e3,
             range_last_1000_um=(st[3] - st[2]) * 1e6, final_gap_mm=(st[4] - c) * 1e3, status=int(st[5]),
             settle_1mm_s=settle - t_entry, th1_amp_last_rad=np.abs(th1[last]).max(),
             mu_max_cmd=rec[:, 3].max())
    r["pass"] = bool(st[5] == 0 and st[0] > 0 and st[1] < 200 and (st[3] - st[2]) < 1e-3)
    if verbose:
        print(f"{target:4s} {d_rho*1e3:+.1f} mm {r['entry']:9s} {design:6s} -> {choice:24s} E_rel {r['e_rel']:.3f} | "
              f"gap [{r['min_gap_mm']:.2f}, {r['max_gap_mm']:.2f}] mm, range(last 1000 s) {r['range_last_1000_um']:.1f} um, "
              f"final gap {r['final_gap_mm']:.3f} mm, settle(1 mm) {r['settle_1mm_s']:.0f} s, theta1 amp {r['th1_amp_last_rad']:.3f} rad, "
              f"max mu {r['mu_max_cmd']:.4f} -> {'PASS' if r['pass'] else 'FAIL'}")
    return r

if __name__ == "__main__":
    print("constants:", {kk: round(float(v), 6) for kk, v in k.items()})
    for design in ("today", "new"):
        for d in (2e-4, -2e-4):
            for bad in (0, 5):
                case("far", d, bad, design)
        for bad in (0, 5):
            case("near", 5e-3, bad, design)
    print("with a 30 s Eq. 10 hold on the open-loop prediction before the capture (lost state only):")
    for d in (2e-4, -2e-4):
        case("far", d, 5, "new", pred_s=30.0)

    import matplotlib; matplotlib.use("Agg"); import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    for (tg, d, bad, des, ps), rec in RECS.items():
        if tg != "far" or ps:
            continue
        lab = f"{des} {d*1e3:+.1f} mm {'lost' if bad else 'cmd'}"
        ax[0].plot(rec[:, 0], rec[:, 1] - c, label=lab, ls="-" if des == "new" else "--")
        ax[1].plot(rec[:, 0], rec[:, 3], label=lab, ls="-" if des == "new" else "--")
    ax[0].set_ylim(0, 0.2); ax[0].set_ylabel("surface gap (m)"); ax[0].legend(fontsize=7)
    ax[1].set_ylabel("mu_FP (A m^2)"); ax[1].set_xlabel("t (s)"); ax[1].set_ylim(0, 0.5)
    fig.tight_layout(); fig.savefig("must_show.png", dpi=90)
