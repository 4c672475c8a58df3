#!/usr/bin/env python3
"""Outside baseline for `sil bench`: scipy on the same design and trajectory.

1. scipy.linalg.solve_continuous_are on the in-plane design of the far
   equilibrium (A, B from `fsw-design --json`, Q = diag(q_diag), R = r, the
   in-plane states [theta1, rho, u1, u2]); K = R^-1 B' P is checked against the
   Rust K.
2. A 10 Hz zero-order-hold loop of scipy.integrate.solve_ivp(DOP853) over the
   far scenario's trajectory (x0 = far root + 5 mm, Eqs. 4-7 with Eq. 1 as
   plant-sim's truth model writes them, rtol 1e-12, atol 1e-15 as plant-sim),
   with the same K and law mu = mu_bar - K (x - x_bar), clamped to [0, 10].

Prints medians and p99 and, given the Rust figures, the ratios; the last line
is one JSON object. Skips cleanly (exit 0, {"skipped": ...}) without scipy.

    python3 deploy/bench/scipy_baseline.py [--fsw-design PATH] [--scenario FILE]
        [--rust-design-us X] [--rust-care-us X] [--rust-loop-s S --cycles N] [--quick]
"""

import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import time

# One BLAS thread: the Rust design is single-threaded, and on a 2-core machine a
# threaded BLAS fights itself for a 4x4 problem.
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

IN_PLANE = [0, 2, 3, 4]
MU0 = 4.0e-7 * math.pi


def skip(why):
    print(f"scipy_baseline: skipped: {why}")
    print(json.dumps({"skipped": why}))
    sys.exit(0)


def pct(v, q):
    s = sorted(v)
    return s[round((len(s) - 1) * q)]


def find_fsw_design(given):
    if given:
        return given
    here = os.path.dirname(os.path.abspath(__file__))
    roots = [os.environ.get("CARGO_TARGET_DIR", ""), os.path.join(here, "..", "..", "target")]
    for r in roots:
        for prof in ("release", "debug"):
            p = os.path.join(r, prof, "fsw-design")
            if r and os.path.isfile(p):
                return p
    return shutil.which("fsw-design")


def read_toml_formation(path):
    """The [formation] keys of the scenario, if tomllib is there (Python >= 3.11)."""
    try:
        import tomllib
    except ImportError:
        return {}
    with open(path, "rb") as f:
        return tomllib.load(f).get("formation", {})


class Truth:
    """plant-sim's truth model (plant-sim/src/truth.rs), line for line."""

    def __init__(self, f):
        self.m1 = f.get("m1_kg", 100.0)
        self.m2 = f.get("m2_kg", 100.0)
        self.delta = f.get("delta1_m", 0.3) + f.get("delta2_m", 0.3)
        self.d0 = f.get("d0_m", 0.02)
        self.c = f.get("damping_n_s_m", 1.0)
        self.mu = f.get("mu_central_m3_s2", 3.986004418e14)
        self.r_cm = f.get("r_central_m", 6378137.0) + f.get("altitude_m", 600e3)
        self.omega = math.sqrt(self.mu / self.r_cm**3)
        m = self.m1 + self.m2
        self.mu_red = self.m1 * self.m2 / m
        self.a = self.m1 / m
        self.b = self.m2 / m

    def force(self, s, mu_fp):
        d0 = self.d0
        k = 3.0 * MU0 * mu_fp * mu_fp / (2.0 * math.pi)
        sd = s + d0
        s2 = s * s
        sd2 = sd * sd
        num = (s - d0) * (3.0 * s + d0) * (4.0 * s2 + sd2)
        return k * num / (16.0 * s2 * s2 * sd2 * sd2)

    def deriv(self, _t, x, mu_fp):
        q1, q2, q3, u1, u2, u3 = x
        s = q3 - self.delta
        r_cm, a, b = self.r_cm, self.a, self.b
        s1, c1 = math.sin(q1), math.cos(q1)
        s2, c2 = math.sin(q2), math.cos(q2)
        t2 = s2 / c2
        c = c1 * c2
        r1_sq = r_cm * r_cm - 2.0 * r_cm * b * c * q3 + (b * q3) ** 2
        r2_sq = r_cm * r_cm + 2.0 * r_cm * a * c * q3 + (a * q3) ** 2
        d12 = -2.0 * r_cm * c * q3 + (b - a) * q3 * q3
        r1, r2 = math.sqrt(r1_sq), math.sqrt(r2_sq)
        inv_r1_3 = 1.0 / (r1_sq * r1)
        inv_r2_3 = 1.0 / (r2_sq * r2)
        diff = d12 / (r1 + r2) * (r1_sq + r1 * r2 + r2_sq) * inv_r1_3 * inv_r2_3
        f = self.force(s, mu_fp) + self.c * u1
        q1d = u2 / (c2 * q3) - self.omega
        q2d = u3 / q3
        q3d = u1
        grav1 = r_cm * c * diff + q3 * (a * inv_r2_3 + b * inv_r1_3)
        u1d = (u2 * u2 + u3 * u3) / q3 - self.mu * grav1 - f / self.mu_red
        u2d = -(u1 - t2 * u3) * u2 / q3 + self.mu * r_cm * s1 * diff
        u3d = -(u1 * u3 + t2 * u2 * u2) / q3 + self.mu * r_cm * c1 * s2 * diff
        return [q1d, q2d, q3d, u1d, u2d, u3d]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--fsw-design")
    ap.add_argument("--scenario")
    ap.add_argument("--rust-design-us", type=float)
    ap.add_argument("--rust-care-us", type=float)
    ap.add_argument("--rust-loop-s", type=float)
    ap.add_argument("--cycles", type=int, default=30000, help="cycles the Rust loop ran")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()

    try:
        import numpy as np
        import scipy
        from scipy.integrate import solve_ivp
        from scipy.linalg import solve_continuous_are
    except ImportError as e:
        skip(f"scipy not installed ({e}); pip install scipy")

    exe = find_fsw_design(args.fsw_design)
    if not exe:
        skip("fsw-design not found (build it, or pass --fsw-design)")
    cmd = [exe] + ([args.scenario] if args.scenario else []) + ["--json"]
    try:
        doc = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
    except (OSError, subprocess.CalledProcessError, ValueError) as e:
        skip(f"{' '.join(cmd)} failed: {e}")
    far = doc["equilibria"][-1]
    A = np.array(far["a"])
    B = np.array(far["b"])
    k_rust = np.array(far["k"])
    A4 = A[np.ix_(IN_PLANE, IN_PLANE)]
    B4 = B[IN_PLANE].reshape(4, 1)
    Q4 = np.diag(np.array(far["q_diag"])[IN_PLANE])
    R = np.array([[far["r"]]])
    print(f"scipy {scipy.__version__}, numpy {np.__version__}, python {sys.version.split()[0]}")

    # 1. The CARE.
    P = solve_continuous_are(A4, B4, Q4, R)
    K4 = np.linalg.solve(R, B4.T @ P).ravel()
    k_rel = float(np.max(np.abs(K4 - k_rust[IN_PLANE])) / np.max(np.abs(k_rust)))
    reps = 200 if args.quick else 2000
    for _ in range(20):
        solve_continuous_are(A4, B4, Q4, R)
    t_care = []
    for _ in range(reps):
        t0 = time.perf_counter_ns()
        solve_continuous_are(A4, B4, Q4, R)
        t_care.append((time.perf_counter_ns() - t0) / 1e3)
    care_med, care_p99 = statistics.median(t_care), pct(t_care, 0.99)
    print(
        f"solve_continuous_are (4 in-plane states, 1 input): median {care_med:.1f} us, "
        f"p99 {care_p99:.1f} us (n = {reps}); K agrees with Rust's to {k_rel:.1e} (relative)"
    )
    out = {
        "scipy_version": scipy.__version__,
        "care_us_median": care_med,
        "care_us_p99": care_p99,
        "k_rel_diff": k_rel,
    }
    if args.rust_design_us:
        out["care_over_rust_design"] = care_med / args.rust_design_us
        print(
            f"  ratio: scipy CARE alone / Rust whole gain design "
            f"(equilibrium + linearization + CARE) = {out['care_over_rust_design']:.1f} x"
        )
    if args.rust_care_us:
        out["care_over_rust_care"] = care_med / args.rust_care_us
        print(f"  ratio: scipy CARE / Rust CARE + K = {out['care_over_rust_care']:.1f} x")

    # 2. The 10 Hz ZOH loop of solve_ivp(DOP853).
    form = read_toml_formation(args.scenario) if args.scenario else {}
    truth = Truth(form)
    rho_bar = far["rho_m"]
    x_bar = np.array([0.0, 0.0, rho_bar, 0.0, far["u2_m_s"], 0.0])
    x = x_bar.copy()
    x[2] += 0.005
    mu_bar = far["mu_bar_am2"]
    cycles = min(args.cycles, 600) if args.quick else args.cycles
    dt = 0.1
    t0 = time.perf_counter()
    per = []
    for k in range(cycles):
        tc = time.perf_counter_ns()
        mu = mu_bar - float(k_rust @ (x - x_bar))
        mu = min(max(mu, 0.0), 10.0)
        sol = solve_ivp(
            truth.deriv, (k * dt, (k + 1) * dt), x, method="DOP853",
            rtol=1e-12, atol=1e-15, args=(mu,),
        )
        if not sol.success:
            skip(f"solve_ivp failed at cycle {k}: {sol.message}")
        x = sol.y[:, -1]
        per.append((time.perf_counter_ns() - tc) / 1e3)
    loop_s = time.perf_counter() - t0
    cyc_med = statistics.median(per)
    print(
        f"solve_ivp(DOP853) 10 Hz ZOH loop, {cycles} cycles ({cycles * dt:.0f} s of flight): "
        f"{loop_s:.2f} s; per cycle median {cyc_med:.0f} us, p99 {pct(per, 0.99):.0f} us; "
        f"final rho {x[2]:.9f} m"
    )
    out.update({
        "ivp_cycles": cycles,
        "ivp_loop_s": loop_s,
        "ivp_cycle_us_median": cyc_med,
        "ivp_cycle_us_p99": pct(per, 0.99),
        "ivp_rho_final_m": float(x[2]),
    })
    if args.rust_loop_s:
        rust_per_cycle = args.rust_loop_s / args.cycles
        out["ivp_over_rust_loop"] = (loop_s / cycles) / rust_per_cycle
        print(
            f"  ratio: per cycle, scipy loop / Rust in-process loop = {out['ivp_over_rust_loop']:.0f} x"
        )
    print(json.dumps(out))


if __name__ == "__main__":
    main()
