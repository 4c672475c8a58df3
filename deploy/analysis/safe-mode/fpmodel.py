"""Flux-pinned two-spacecraft formation: the paper's Eqs. 4-7 with Eq. 1, in Python/numba.

Written from the paper (and cross-checked against fsw/src/model.rs, plant-sim/src/truth.rs):
state x = [theta1, theta2, rho, u1, u2, u3].  Parameters as interfaces/src/params.rs.

Parameter vector P (float64[10]):
  0 m1, 1 m2, 2 delta1, 3 delta2, 4 d0, 5 mu_bar, 6 C, 7 altitude, 8 mu_central, 9 r_central
"""
import math
import numpy as np
from numba import njit
from scipy.optimize import brentq
from scipy.linalg import solve_continuous_are

MU0 = 4e-7 * math.pi
KFP = 3.0 * MU0 / (2.0 * math.pi)  # 3 mu0 / (2 pi)

DEFAULT = dict(m1=100.0, m2=100.0, delta1=0.3, delta2=0.3, d0=0.02, mu_bar=0.2212,
               C=1.0, alt=600e3, mu_c=3.986004418e14, r_c=6378137.0)
KEYS = ["m1", "m2", "delta1", "delta2", "d0", "mu_bar", "C", "alt", "mu_c", "r_c"]


def params(**kw):
    d = dict(DEFAULT)
    d.update(kw)
    return np.array([d[k] for k in KEYS], dtype=np.float64)


@njit(cache=True)
def omega(P):
    r = P[9] + P[7]
    return math.sqrt(P[8] / (r * r * r))


@njit(cache=True)
def bracket4(s, d0):
    # 1/(s+d0)^4 - 1/(16 s^4), factored (exact zero at s = d0)
    a = s + d0
    a2 = a * a
    s2 = s * s
    return (s - d0) * (3.0 * s + d0) * (4.0 * s2 + a2) / (16.0 * s2 * s2 * a2 * a2)


@njit(cache=True)
def vfp(s, d0, mu):
    # potential of the conservative Eq. 1 force, dV/ds = f_cons
    a = s + d0
    return KFP * mu * mu * (1.0 / (48.0 * s * s * s) - 1.0 / (3.0 * a * a * a))


@njit(cache=True)
def inv_cubes(P, c12, q3):
    m1, m2 = P[0], P[1]
    M = m1 + m2
    rcm = P[9] + P[7]
    a1 = m2 / M * q3
    a2 = m1 / M * q3
    r1sq = rcm * rcm - 2.0 * rcm * a1 * c12 + a1 * a1
    r2sq = rcm * rcm + 2.0 * rcm * a2 * c12 + a2 * a2
    r1 = math.sqrt(r1sq)
    r2 = math.sqrt(r2sq)
    dsq = -2.0 * rcm * c12 * q3 + (m2 - m1) / M * q3 * q3
    d = dsq / (r1 + r2)
    r1r2 = r1 * r2
    diff = d * (r1sq + r1r2 + r2sq) / (r1r2 * r1r2 * r1r2)
    return 1.0 / (r1 * r1sq), 1.0 / (r2 * r2sq), diff


@njit(cache=True)
def rhs(x, mu_fp, P, out):
    q1, q2, q3, u1, u2, u3 = x[0], x[1], x[2], x[3], x[4], x[5]
    m1, m2 = P[0], P[1]
    M = m1 + m2
    rcm = P[9] + P[7]
    muc = P[8]
    s = q3 - P[2] - P[3]
    om = omega(P)
    s1, c1 = math.sin(q1), math.cos(q1)
    s2, c2 = math.sin(q2), math.cos(q2)
    t2 = s2 / c2
    r1i3, r2i3, diff = inv_cubes(P, c1 * c2, q3)
    f = KFP * mu_fp * mu_fp * bracket4(s, P[4]) + P[6] * u1
    out[0] = u2 / (c2 * q3) - om
    out[1] = u3 / q3
    out[2] = u1
    out[3] = (u2 * u2 + u3 * u3) / q3 - muc * (rcm * c1 * c2 * diff + q3 / M * (m1 * r2i3 + m2 * r1i3)) \
        - M / (m1 * m2) * f
    out[4] = -(u1 - t2 * u3) * u2 / q3 + muc * rcm * s1 * diff
    out[5] = -(u1 * u3 + t2 * u2 * u2) / q3 + muc * rcm * c1 * s2 * diff


@njit(cache=True)
def phi2(x):
    # (1+x)^(-1/2) - 1 + x/2 without cancellation
    y = math.sqrt(1.0 + x)
    return x * x * (y + 2.0) / (2.0 * y * (1.0 + y) * (1.0 + y))


@njit(cache=True)
def energy(x, mu_fp, P):
    """Jacobi-like integral J (truth.rs energy_integral_j): dJ/dt = -C u1^2 with mu held."""
    q1, q2, q3, u1, u2, u3 = x[0], x[1], x[2], x[3], x[4], x[5]
    m1, m2 = P[0], P[1]
    M = m1 + m2
    mred = m1 * m2 / M
    rcm = P[9] + P[7]
    a = m1 / M
    b = m2 / M
    om = omega(P)
    c = math.cos(q1) * math.cos(q2)
    c2 = math.cos(q2)
    w2 = u2 - om * q3 * c2
    kin = 0.5 * mred * (u1 * u1 + w2 * w2 + u3 * u3)
    cen = 0.5 * mred * (om * q3 * c2) ** 2
    x1 = (-2.0 * rcm * b * c * q3 + (b * q3) ** 2) / (rcm * rcm)
    x2 = (2.0 * rcm * a * c * q3 + (a * q3) ** 2) / (rcm * rcm)
    vg = -(P[8] / rcm) * (m1 * phi2(x1) + m2 * phi2(x2) - 0.5 * mred * q3 * q3 / (rcm * rcm))
    s = q3 - P[2] - P[3]
    return kin - cen + vg + vfp(s, P[4], mu_fp)


@njit(cache=True)
def rk4_step(x, mu, P, h, k1, k2, k3, k4, tmp):
    rhs(x, mu, P, k1)
    for i in range(6):
        tmp[i] = x[i] + 0.5 * h * k1[i]
    rhs(tmp, mu, P, k2)
    for i in range(6):
        tmp[i] = x[i] + 0.5 * h * k2[i]
    rhs(tmp, mu, P, k3)
    for i in range(6):
        tmp[i] = x[i] + h * k3[i]
    rhs(tmp, mu, P, k4)
    for i in range(6):
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


# ---------------------------------------------------------------- equilibria, design

def residual(P, rho, mu):
    x = np.array([0.0, 0.0, rho, 0.0, omega(P) * rho, 0.0])
    out = np.zeros(6)
    rhs(x, mu, P, out)
    return out[3]


def equilibria(P, mu=None, s_max=1.0):
    mu = P[5] if mu is None else mu
    c = P[2] + P[3]
    d0 = P[4]
    ss = np.geomspace(d0 * 1.0000001, s_max, 4000)
    vals = [residual(P, c + s, mu) for s in ss]
    roots = []
    for i in range(len(ss) - 1):
        if vals[i] == 0.0:
            roots.append(c + ss[i])
        elif vals[i] * vals[i + 1] < 0:
            roots.append(brentq(lambda r: residual(P, r, mu), c + ss[i], c + ss[i + 1], xtol=1e-15, rtol=1e-15))
    return roots


def eq_state(P, rho):
    return np.array([0.0, 0.0, rho, 0.0, omega(P) * rho, 0.0])


def jacobian(P, x0, mu):
    A = np.zeros((6, 6))
    f0 = np.zeros(6)
    for j in range(6):
        h = 1e-7 * max(abs(x0[j]), 1e-3) if j != 4 else 1e-9
        xp = x0.copy(); xp[j] += h
        xm = x0.copy(); xm[j] -= h
        fp = np.zeros(6); fm = np.zeros(6)
        rhs(xp, mu, P, fp); rhs(xm, mu, P, fm)
        A[:, j] = (fp - fm) / (2 * h)
    hm = 1e-6
    fp = np.zeros(6); fm = np.zeros(6)
    rhs(x0, mu + hm, P, fp); rhs(x0, mu - hm, P, fm)
    B = (fp - fm) / (2 * hm)
    return A, B


def linearize(P, rho, mu):
    """Closed form (fsw/src/linear.rs) about [0,0,rho,0,Omega rho,0] with mu held."""
    m1, m2 = P[0], P[1]
    M = m1 + m2
    rcm = P[9] + P[7]
    muc = P[8]
    om = omega(P)
    u2 = om * rho
    kred = M / (m1 * m2)
    r1i3, r2i3, diff = inv_cubes(P, 1.0, rho)
    r1 = rcm - m2 / M * rho
    r2 = rcm + m1 / M * rho
    d1 = 3.0 * m2 / M / r1 ** 4
    d2 = -3.0 * m1 / M / r2 ** 4
    ssum = m1 * r2i3 + m2 * r1i3
    dssum = m1 * d2 + m2 * d1
    s = rho - P[2] - P[3]
    d0 = P[4]
    a5 = (s + d0) ** 5
    dfdrho = -6.0 * MU0 * mu * mu / math.pi * (1.0 / a5 - 1.0 / (16.0 * s ** 5))
    dfdmu = 3.0 * MU0 * mu / math.pi * bracket4(s, d0)
    A = np.zeros((6, 6))
    A[0, 2] = -u2 / rho ** 2
    A[0, 4] = 1.0 / rho
    A[1, 5] = 1.0 / rho
    A[2, 3] = 1.0
    A[3, 2] = -u2 * u2 / rho ** 2 - muc * (rcm * (d2 - d1) + ssum / M + rho / M * dssum) - kred * dfdrho
    A[3, 3] = -kred * P[6]
    A[3, 4] = 2.0 * u2 / rho
    A[4, 0] = muc * rcm * diff
    A[4, 3] = -u2 / rho
    A[5, 1] = -u2 * u2 / rho + muc * rcm * diff
    B = np.zeros(6)
    B[3] = -kred * dfdmu
    return A, B


IN_PLANE = [0, 2, 3, 4]


def lqr(P, rho, mu, qdiag=(0, 0, 1e3, 0, 0, 0), r=1.0):
    A, B = linearize(P, rho, mu)
    A4 = A[np.ix_(IN_PLANE, IN_PLANE)]
    B4 = B[IN_PLANE].reshape(4, 1)
    Q4 = np.diag([qdiag[i] for i in IN_PLANE])
    X = solve_continuous_are(A4, B4, Q4, np.array([[r]]))
    k4 = (B4.T @ X / r).ravel()
    K = np.zeros(6)
    for i, ii in enumerate(IN_PLANE):
        K[ii] = k4[i]
    return K, A, B


def mu_hold(P, rho):
    """Fig. 3: the dipole that makes rho an equilibrium (s > d0)."""
    s = rho - P[2] - P[3]
    x = eq_state(P, rho)
    out = np.zeros(6)
    rhs(x, 0.0, P, out)  # tide only
    kred = (P[0] + P[1]) / (P[0] * P[1])
    k = KFP * bracket4(s, P[4])
    return math.sqrt(out[3] / kred / k)
