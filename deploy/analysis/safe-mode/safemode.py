"""The far-safe SafeHold: constants derived from FormationParams, and the mode selection rule.

Everything here mirrors what the Rust core computes once at configuration (f64, closed forms
plus the equilibria the fsw already solves) and per cycle (a table-free schedule in time).
"""
import math
import numpy as np
import fpmodel as fm

KAPPA = 1.5          # the safe dipole's own far root sits at KAPPA x the nominal far gap
N_EFOLD = 6.0        # damping e-folds waited in the safe well before returning to mu_bar
RAMP_EFOLD = 2.0     # ramp back to mu_bar over this many damping e-folding times
E_REL_NEAR = 0.5     # last good state below half the mu_bar well's depth: today's SafeHold
MU_S_MAX_FRAC = 0.5  # never command more than half of mu_max for the safe dipole


def tide_accel(P, rho):
    """Outward specific force at rest in the equilibrium attitude, without flux pinning."""
    x = fm.eq_state(P, rho)
    out = np.zeros(6)
    fm.rhs(x, 0.0, P, out)
    return out[3]


def U(P, rho, mu):
    """Rotating-frame potential at rest in the equilibrium attitude (J at zero relative speed)."""
    return fm.energy(fm.eq_state(P, rho), mu, P)


def constants(P, mu_max=10.0, kappa=KAPPA):
    near, far = fm.equilibria(P)
    c = P[2] + P[3]
    mb = P[5]
    s_far, s_near = far - c, near - c
    mu_s = fm.mu_hold(P, c + kappa * s_far)
    mu_s = min(mu_s, MU_S_MAX_FRAC * mu_max)
    sigma = P[6] * (P[0] + P[1]) / (2.0 * P[0] * P[1])     # C M / (2 m1 m2), 1/s
    a_net = ((mu_s / mb) ** 2 - 1.0) * tide_accel(P, far)  # net inward pull at the far root
    t_fall = math.sqrt(2.0 * (s_far - s_near) / a_net)
    t_hold = 2.0 * t_fall + N_EFOLD / sigma
    t_ramp = RAMP_EFOLD / sigma
    u_near, u_far = U(P, near, mb), U(P, far, mb)
    return dict(near=near, far=far, s_near=s_near, s_far=s_far, mu_bar=mb, mu_s=mu_s,
                sigma=sigma, a_net=a_net, t_fall=t_fall, t_hold=t_hold, t_ramp=t_ramp,
                u_near=u_near, u_far=u_far)


def profile(k):
    return np.array([1.0, k["mu_s"], k["t_hold"], k["t_ramp"]])


def e_rel(P, k, x):
    """(J_bar(x) - U_near) / (U_far - U_near): 0 at the near root, 1 at the saddle."""
    return (fm.energy(np.asarray(x, float), k["mu_bar"], P) - k["u_near"]) / (k["u_far"] - k["u_near"])


def choose(P, k, x_last, target_far):
    """'near-hold' (today's mu_bar) or 'capture'. x_last None: no good state ever."""
    if x_last is None:
        return "capture" if target_far else "near-hold"
    if x_last[2] < k["far"] and e_rel(P, k, x_last) < E_REL_NEAR:
        return "near-hold"
    return "capture"


if __name__ == "__main__":
    P = fm.params()
    k = constants(P)
    for key, v in k.items():
        print(f"{key:8s} {v:.6g}")
    print("profile", profile(k))


# ---------------------------------------------------------------- adaptive safe dipole (ladder)
KAPPA_LADDER = (1.5, 2.0, 3.0, 4.0)
CERT_MIN = 0.25      # keep at least this fraction of the entry-point barrier unused


def ladder(P, mu_max=10.0):
    """Per rung: (kappa, mu_s, U_s at the safe dipole's own far root, U_s at the nominal far root)."""
    near, far = fm.equilibria(P)
    c = P[2] + P[3]
    s_far = far - c
    out = []
    for kap in KAPPA_LADDER:
        rho_b = c + kap * s_far
        mu_s = fm.mu_hold(P, rho_b)
        if mu_s > mu_max:
            break
        out.append((kap, mu_s, U(P, rho_b, mu_s), U(P, far, mu_s), rho_b))
    return out


def certificate(P, rung, x):
    """Fraction of the barrier above the nominal far root still unused by the state x (>= 1 - ...)."""
    kap, mu_s, u_b, u_f, rho_b = rung
    if x[2] >= rho_b:
        return -1.0
    return (u_b - fm.energy(np.asarray(x, float), mu_s, P)) / (u_b - u_f)


def choose_rung(P, x, mu_max=10.0):
    """The smallest rung whose certificate is >= CERT_MIN; else the largest (uncertified)."""
    rungs = ladder(P, mu_max)
    for r in rungs:
        cert = certificate(P, r, x)
        if cert >= CERT_MIN:
            return r, cert, True
    return rungs[-1], certificate(P, rungs[-1], x), False


def constants_for(P, kappa, mu_max=10.0):
    return constants(P, mu_max=mu_max, kappa=kappa)
