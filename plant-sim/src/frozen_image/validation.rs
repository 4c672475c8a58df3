//! Whole-trajectory checks of the frozen-image truth (tests only): the reduction to
//! the paper's model, conservation in free space, J2 against its secular theory
//! and its potential, drag against its power (inertial, and against the turning air),
//! eccentricity against Kepler, J2 and drag against Basilisk, and the cost of one
//! right-hand side.

use super::environment::{DragConfig, EnvironmentConfig};
use super::geom::{cross, dot, norm, sub, V3};
use super::model::{idx, AttitudeMode, AttitudeOffsets, FrozenDipole, FrozenImageConfig};
use super::{relative_state, renormalize_quaternions, FrozenImageTruth, STATE_LEN};
use crate::inertial::Inertial;
use crate::integrator::Integrator;
use crate::truth::tests::table1_roots;
use crate::truth::Truth;
use interfaces::FormationParams;

const MU: f64 = 0.2212;
const PERIOD_S: f64 = 0.1;
/// The fsw's LQR gain at the far root (Eq. 14 as the fsw designs it).
const K_FAR: [f64; 6] = [0.12771, 0.0, -35.4715, -1097.54, -97.386, 0.0];

fn v3(y: &[f64], i: usize) -> V3 {
    [y[i], y[i + 1], y[i + 2]]
}

fn locked_commanded() -> FrozenImageConfig {
    FrozenImageConfig {
        attitude: AttitudeMode::Locked,
        ..Default::default()
    }
}

/// Eq. 10: mu = mu_bar - K (x - x_bar), x_bar = [0, 0, rho0, 0, Omega rho0, 0].
fn eq10(x: &[f64; 6], rho0: f64, omega: f64) -> f64 {
    let xb = [0.0, 0.0, rho0, 0.0, omega * rho0, 0.0];
    MU - (0..6).map(|i| K_FAR[i] * (x[i] - xb[i])).sum::<f64>()
}

/// The locked, commanded frozen-image truth with central gravity alone flies the
/// paper's model: rho, theta1, theta2 against truth.rs (Eqs. 4-7) and against the
/// inertial point-mass model over 3000 s, open loop from far - 5 mm (it falls to the
/// near root) and under Eq. 10 from far + 5 mm (the far-controlled scenario).
#[test]
fn locked_commanded_reduces_to_the_paper_model() {
    let p = FormationParams::default();
    let truth = Truth::new(p).unwrap();
    let inertial = Inertial::new(p).unwrap();
    let fi = FrozenImageTruth::new(p, &locked_commanded(), &EnvironmentConfig::default()).unwrap();
    let (_near, far) = table1_roots(&truth);
    let omega = truth.omega_rad_s();
    for (name, d_rho, closed) in [
        ("open loop, far - 5 mm", -5e-3, false),
        ("Eq. 10, far + 5 mm", 5e-3, true),
    ] {
        let mut x = truth.equilibrium_state(far);
        x[2] += d_rho;
        let mut y = fi
            .initial_state(
                &fi.equilibrium_relative_state(far, &[0.0, 0.0, d_rho, 0.0, 0.0, 0.0]),
                &AttitudeOffsets::default(),
            )
            .unwrap();
        assert_eq!(relative_state(&y).unwrap()[4], x[4]);
        let mut z = inertial.from_rotating(&x, 0.0).unwrap();
        let mut it = Integrator::<6>::new(1e-12, 1e-15).unwrap();
        let mut iy = Integrator::<STATE_LEN>::new(1e-12, 1e-15).unwrap();
        let mut iz = Integrator::<12>::new(1e-12, 1e-15).unwrap();
        let (mut d_rho_max, mut d_th_max, mut d_inertial_max) = (0.0f64, 0.0f64, 0.0f64);
        let mut evals = 0u64;
        for k in 0..30_000u32 {
            let (t0, t1) = (f64::from(k) * PERIOD_S, f64::from(k + 1) * PERIOD_S);
            let xy = relative_state(&y).unwrap();
            let (mu_x, mu_y, mu_z) = if closed {
                let xz = inertial.to_rotating(&z, t0).unwrap();
                (
                    eq10(&x, far, omega),
                    eq10(&xy, far, omega),
                    eq10(&xz, far, omega),
                )
            } else {
                (MU, MU, MU)
            };
            it.advance(&mut x, t0, t1, |_t, x| truth.deriv(x, mu_x))
                .unwrap();
            evals += u64::from(
                iy.advance(&mut y, t0, t1, |_t, y| fi.deriv(y, mu_y))
                    .unwrap()
                    .evaluations,
            );
            iz.advance(&mut z, t0, t1, |_t, z| inertial.deriv(z, mu_z))
                .unwrap();
            let xy = relative_state(&y).unwrap();
            let xz = inertial.to_rotating(&z, t1).unwrap();
            d_rho_max = d_rho_max.max((xy[2] - x[2]).abs());
            d_th_max = d_th_max.max((xy[0] - x[0]).abs()).max((xy[1] - x[1]).abs());
            d_inertial_max = d_inertial_max.max((xy[2] - xz[2]).abs());
        }
        println!(
            "reduction, {name}: rho(3000 s) = {:.9} m; max |d rho| vs truth.rs {d_rho_max:.3e} m, vs inertial.rs {d_inertial_max:.3e} m; max |d theta| {d_th_max:.3e} rad; {evals} evaluations",
            x[2]
        );
        assert!(d_rho_max < 1e-8, "{name}: {d_rho_max:e}");
        assert!(d_inertial_max < 1e-8, "{name}: {d_inertial_max:e}");
        assert!(d_th_max < 1e-8, "{name}: {d_th_max:e}");
    }
}

/// A general free-space case: unequal masses and inertias, fixed frozen dipole
/// off the commanded one, attitude offsets and rates. With C = 0 the energy and the
/// angular momentum about the centre of mass are conserved; with C and C_rot on,
/// the angular momentum still is (internal forces and couples come in pairs).
#[test]
fn free_space_conserves_momentum_and_energy() {
    let p = FormationParams {
        m2_kg: 60.0,
        delta2_m: 0.25,
        damping_n_s_m: 0.0,
        ..FormationParams::default()
    };
    let att = AttitudeOffsets {
        d_att1_rad: [0.02, -0.03, 0.05],
        d_att2_rad: [-0.04, 0.01, 0.02],
        d_omega1_rad_s: [2e-3, -1e-3, 5e-4],
        d_omega2_rad_s: [-1e-3, 2e-3, 1e-3],
    };
    let env = EnvironmentConfig {
        central_gravity: false,
        ..Default::default()
    };
    for (c, c_rot) in [(0.0, 0.0), (1.0, 0.05)] {
        let cfg = FrozenImageConfig {
            frozen_dipole: FrozenDipole::Fixed { mu_fc_am2: 0.25 },
            damping_rot_n_m_s_rad: c_rot,
            inertia1_kg_m2: Some([3.0, 4.0, 5.0]),
            inertia2_kg_m2: Some([2.0, 2.5, 1.8]),
            ..Default::default()
        };
        let p = FormationParams {
            damping_n_s_m: c,
            ..p
        };
        let fi = FrozenImageTruth::new(p, &cfg, &env).unwrap();
        let x0 = [0.01, -0.02, 0.57, 1e-4, 2e-4, -1e-4];
        let mut y = fi.initial_state(&x0, &att).unwrap();
        let l0 = fi.angular_momentum_about_com(&y).unwrap();
        let e0 = fi.energy_j(&y, MU).unwrap();
        let v0 = v3(&y, idx::COM_V);
        let mut integ = Integrator::<STATE_LEN>::new(1e-12, 1e-15).unwrap();
        let (mut dl, mut de, mut dq, mut max_tilt, mut gap_min) =
            (0.0f64, 0.0f64, 0.0f64, 0.0f64, f64::INFINITY);
        for k in 0..6000u32 {
            let (t0, t1) = (f64::from(k) * PERIOD_S, f64::from(k + 1) * PERIOD_S);
            integ
                .advance(&mut y, t0, t1, |_t, y| fi.deriv(y, MU))
                .unwrap();
            dl = dl.max(norm(sub(fi.angular_momentum_about_com(&y).unwrap(), l0)));
            de = de.max((fi.energy_j(&y, MU).unwrap() - e0).abs());
            for qi in [idx::Q1, idx::Q2] {
                let n2: f64 = y[qi..qi + 4].iter().map(|v| v * v).sum();
                dq = dq.max((libm::sqrt(n2) - 1.0).abs());
            }
            let out = fi.outputs(&y).unwrap();
            max_tilt = max_tilt.max(norm(out.att1_rad)).max(norm(out.att2_rad));
            gap_min = gap_min.min(out.gap_m);
        }
        // Linear momentum: the centre of mass moves uniformly, to the bit.
        assert_eq!(v3(&y, idx::COM_V), v0);
        println!(
            "free space, C = {c}, C_rot = {c_rot}: |L0| = {:.6e}, max |L - L0| = {dl:.3e} kg m^2/s ({:.1e} rel); E0 = {e0:.6e} J, max |E - E0| = {de:.3e} J; max ||q| - 1| = {dq:.1e}; max attitude from b {max_tilt:.3} rad; min gap {gap_min:.4} m",
            norm(l0),
            dl / norm(l0)
        );
        assert!(dl < 1e-10 * norm(l0), "{dl:e}");
        assert!(dq < 1e-11, "{dq:e}");
        if c == 0.0 {
            assert!(de < 1e-10 * e0.abs(), "{de:e}");
        } else {
            assert!(fi.energy_j(&y, MU).unwrap() < e0);
        }
    }
}

/// The secular RAAN drift under J2 over 10 orbits (least-squares slope of the
/// osculating node) against -3/2 n J2 (R/p)^2 cos i; and with C = 0 and no drag,
/// the total energy (orbit, J2, images, rotation) conserved.
#[test]
fn j2_node_drift_and_energy() {
    let p = FormationParams {
        damping_n_s_m: 0.0,
        ..FormationParams::default()
    };
    let env = EnvironmentConfig {
        j2: true,
        ..Default::default()
    };
    let fi = FrozenImageTruth::new(p, &FrozenImageConfig::default(), &env).unwrap();
    let truth = Truth::new(p).unwrap();
    let (near, _far) = table1_roots(&truth);
    let att = AttitudeOffsets {
        d_att1_rad: [0.0, 0.01, -0.01],
        ..Default::default()
    };
    let mut y = fi
        .initial_state(
            &fi.equilibrium_relative_state(near, &[0.0, 0.0, 1e-3, 0.0, 0.0, 0.0]),
            &att,
        )
        .unwrap();
    let e0 = fi.energy_j(&y, MU).unwrap() + fi.com_kinetic_j(&y);
    let mu = p.mu_central_m3_s2;
    let r = p.r_cm_m();
    let n = libm::sqrt(mu / (r * r * r));
    let t_orbit = 2.0 * core::f64::consts::PI / n;
    let mut integ = Integrator::<STATE_LEN>::new(1e-12, 1e-15).unwrap();
    let (mut st, mut so, mut stt, mut sto, mut cnt) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut de = 0.0f64;
    // Time averages of the osculating a, e, i: the mean elements to first order in J2
    // (their short-period terms average out over whole orbits).
    let (mut a_sum, mut e_sum, mut i_sum) = (0.0, 0.0, 0.0);
    let step = 60.0;
    let n_steps = (10.0 * t_orbit / step) as u32;
    for k in 0..n_steps {
        let (t0, t1) = (f64::from(k) * step, f64::from(k + 1) * step);
        integ
            .advance(&mut y, t0, t1, |_t, y| fi.deriv(y, MU))
            .unwrap();
        let (rv, vv) = (v3(&y, idx::COM), v3(&y, idx::COM_V));
        let h = cross(rv, vv);
        let node = libm::atan2(h[0], -h[1]);
        let rn = norm(rv);
        a_sum += 1.0 / (2.0 / rn - dot(vv, vv) / mu);
        let ev = cross(vv, h);
        let ev = [
            ev[0] / mu - rv[0] / rn,
            ev[1] / mu - rv[1] / rn,
            ev[2] / mu - rv[2] / rn,
        ];
        e_sum += norm(ev);
        i_sum += libm::acos(h[2] / norm(h));
        st += t1;
        so += node;
        stt += t1 * t1;
        sto += t1 * node;
        cnt += 1.0;
        de = de.max((fi.energy_j(&y, MU).unwrap() + fi.com_kinetic_j(&y) - e0).abs());
    }
    let slope = (cnt * sto - st * so) / (cnt * stt - st * st);
    let inc = 51.6 * core::f64::consts::PI / 180.0;
    let r_eq = fi.environment().r_eq_m();
    let secular = -1.5 * n * (r_eq * r_eq) / (r * r) * 1.08262668e-3 * libm::cos(inc);
    let rel = (slope - secular) / secular;
    let (a_m, e_m, i_m) = (a_sum / cnt, e_sum / cnt, i_sum / cnt);
    let p_m = a_m * (1.0 - e_m * e_m);
    let n_m = libm::sqrt(mu / (a_m * a_m * a_m));
    let secular_mean = -1.5 * n_m * (r_eq * r_eq) / (p_m * p_m) * 1.08262668e-3 * libm::cos(i_m);
    let rel_mean = (slope - secular_mean) / secular_mean;
    println!(
        "J2 mean elements (time averages): a {a_m:.3} m (osculating start {r:.3}), e {e_m:.2e}, i {:.5} deg; theory on them {secular_mean:.6e} rad/s ({rel_mean:.2e} relative)",
        i_m * 180.0 / core::f64::consts::PI
    );
    let x = relative_state(&y).unwrap();
    println!(
        "J2 over 10 orbits: RAAN rate {slope:.6e} rad/s ({:.4} deg/day), secular theory {secular:.6e} ({rel:.2e} relative); max |E - E0| = {de:.3e} J of {e0:.6e} ({:.1e}); rho at the end {:.6} m",
        slope * 180.0 / core::f64::consts::PI * 86400.0,
        de / e0.abs(),
        x[2]
    );
    assert!(rel.abs() < 1e-2, "{rel:e}");
    // First-order theory: what is left is O(J2) = 1e-3.
    assert!(rel_mean.abs() < 3e-3, "{rel_mean:e}");
    assert!(de < 1e-11 * e0.abs(), "{de:e}");
}

/// Drag: the energy lost equals the work of the drag forces, integrated alongside as
/// a 27th state (P = sum m_i a_drag,i . v_i, inertial velocities), over one orbit.
#[test]
fn drag_energy_loss_matches_its_power() {
    let p = FormationParams {
        damping_n_s_m: 0.0,
        ..FormationParams::default()
    };
    let drag = DragConfig {
        cd2: 1.5,
        area2_m2: Some(0.5),
        ..DragConfig::with_density(1e-10)
    };
    let env = EnvironmentConfig {
        j2: true,
        drag: Some(drag),
        ..Default::default()
    };
    let fi = FrozenImageTruth::new(p, &FrozenImageConfig::default(), &env).unwrap();
    let truth = Truth::new(p).unwrap();
    let (near, _far) = table1_roots(&truth);
    let y0 = fi
        .initial_state(
            &fi.equilibrium_relative_state(near, &[0.0; 6]),
            &AttitudeOffsets::default(),
        )
        .unwrap();
    let e = |y: &[f64; STATE_LEN]| fi.energy_j(y, MU).unwrap() + fi.com_kinetic_j(y);
    let e0 = e(&y0);
    let mut w = [0.0; STATE_LEN + 1];
    w[..STATE_LEN].copy_from_slice(&y0);
    let (a, b) = (p.m1_kg / p.total_mass_kg(), p.m2_kg / p.total_mass_kg());
    let env_r = *fi.environment();
    let rhs = |_t: f64, w: &[f64; STATE_LEN + 1]| {
        let mut y = [0.0; STATE_LEN];
        y.copy_from_slice(&w[..STATE_LEN]);
        let dy = fi.deriv(&y, MU)?;
        let (rel, relv, com, comv) = (v3(&y, 0), v3(&y, 3), v3(&y, 6), v3(&y, 9));
        let r1 = [
            com[0] - b * rel[0],
            com[1] - b * rel[1],
            com[2] - b * rel[2],
        ];
        let r2 = [
            com[0] + a * rel[0],
            com[1] + a * rel[1],
            com[2] + a * rel[2],
        ];
        let v1 = [
            comv[0] - b * relv[0],
            comv[1] - b * relv[1],
            comv[2] - b * relv[2],
        ];
        let v2 = [
            comv[0] + a * relv[0],
            comv[1] + a * relv[1],
            comv[2] + a * relv[2],
        ];
        let power = p.m1_kg * dot(env_r.drag_accel_m_s2(0, r1, v1), v1)
            + p.m2_kg * dot(env_r.drag_accel_m_s2(1, r2, v2), v2);
        let mut out = [0.0; STATE_LEN + 1];
        out[..STATE_LEN].copy_from_slice(&dy);
        out[STATE_LEN] = power;
        Ok(out)
    };
    let mut integ = Integrator::<{ STATE_LEN + 1 }>::new(1e-12, 1e-15).unwrap();
    integ.advance(&mut w, 0.0, 5800.0, rhs).unwrap();
    let mut y = [0.0; STATE_LEN];
    y.copy_from_slice(&w[..STATE_LEN]);
    let de = e(&y) - e0;
    let work = w[STATE_LEN];
    let rel = (de - work) / work;
    let x = relative_state(&y).unwrap();
    println!(
        "drag over 5800 s: Delta E = {de:.9e} J, work of drag = {work:.9e} J ({rel:.2e} relative); theta1 at the end {:.4e} rad (differential drag)",
        x[0]
    );
    assert!(work < 0.0);
    assert!(rel.abs() < 1e-7, "{rel:e}");
}

/// Drag against the turning air, from the conventions rather than through the model's
/// drag function: with a potential symmetric about z (central and J2), E - omega_E L_z of
/// the two craft is conserved without drag and with drag changes at
/// sum m_i a_i . v_rel,i = -sum 1/2 rho(|r_i| - R) Cd_i A_i |v_rel,i|^3, the power spent
/// against the air (v_rel = v - omega_E z x r), integrated alongside as a 27th state over
/// one orbit of e = 0.01 with unlike craft (Cd 2.2 on pi 0.3^2 m^2, Cd 1.5 on 0.5 m^2), pin
/// off (measured 3.8e-8 relative). A still atmosphere's figure, -sum 1/2 rho Cd A |v|^3,
/// is printed beside it: 13 % away, so the bound (1e-7) sees the frame drag is taken in.
#[test]
fn drag_dissipates_against_the_turning_air() {
    let p = FormationParams::default();
    let (cd, area_m2) = ([2.2, 1.5], [core::f64::consts::PI * 0.09, 0.5]);
    let (rho_ref_kg_m3, h_ref_m, scale_m) = (1e-11, p.altitude_m, 70e3);
    let drag = DragConfig {
        cd1: cd[0],
        cd2: cd[1],
        area1_m2: Some(area_m2[0]),
        area2_m2: Some(area_m2[1]),
        ref_altitude_m: Some(h_ref_m),
        scale_height_m: scale_m,
        ..DragConfig::with_density(rho_ref_kg_m3)
    };
    let env = EnvironmentConfig {
        j2: true,
        eccentricity: 0.01,
        drag: Some(drag),
        ..Default::default()
    };
    let cfg = FrozenImageConfig {
        flux_pinning: false,
        attitude: AttitudeMode::Locked,
        ..Default::default()
    };
    let fi = FrozenImageTruth::new(p, &cfg, &env).unwrap();
    let y0 = fi
        .initial_state(
            &fi.equilibrium_relative_state(0.7, &[0.0; 6]),
            &AttitudeOffsets::default(),
        )
        .unwrap();
    let env_r = *fi.environment();
    let (a, b) = (p.m1_kg / p.total_mass_kg(), p.m2_kg / p.total_mass_kg());
    let masses = [p.m1_kg, p.m2_kg];
    let w_e = super::environment::EARTH_RATE_RAD_S;
    // Each craft's inertial position and velocity from the centre of mass and rho.
    let craft = |y: &[f64]| -> [(V3, V3); 2] {
        let (rel, relv, com, comv) = (
            v3(y, idx::REL),
            v3(y, idx::REL_V),
            v3(y, idx::COM),
            v3(y, idx::COM_V),
        );
        let at = |f: f64| {
            (
                [
                    com[0] + f * rel[0],
                    com[1] + f * rel[1],
                    com[2] + f * rel[2],
                ],
                [
                    comv[0] + f * relv[0],
                    comv[1] + f * relv[1],
                    comv[2] + f * relv[2],
                ],
            )
        };
        [at(-b), at(a)]
    };
    let jacobi_j = |y: &[f64]| -> f64 {
        craft(y)
            .iter()
            .zip(masses)
            .map(|((r, v), m)| {
                m * (0.5 * dot(*v, *v) + env_r.potential_j_kg(*r) - w_e * cross(*r, *v)[2])
            })
            .sum()
    };
    // -1/2 rho Cd A |u|^3 summed, u the velocity relative to air turning at `w` about z.
    let power_w = |y: &[f64], w: f64| -> f64 {
        craft(y)
            .iter()
            .enumerate()
            .map(|(k, (r, v))| {
                let rho =
                    rho_ref_kg_m3 * libm::exp(-(norm(*r) - p.r_central_m - h_ref_m) / scale_m);
                let u = norm([v[0] + w * r[1], v[1] - w * r[0], v[2]]);
                -0.5 * rho * cd[k] * area_m2[k] * u * u * u
            })
            .sum()
    };
    let mut w = [0.0; STATE_LEN + 2];
    w[..STATE_LEN].copy_from_slice(&y0);
    let rhs = |_t: f64, w: &[f64; STATE_LEN + 2]| {
        let mut y = [0.0; STATE_LEN];
        y.copy_from_slice(&w[..STATE_LEN]);
        let dy = fi.deriv(&y, MU)?;
        let mut out = [0.0; STATE_LEN + 2];
        out[..STATE_LEN].copy_from_slice(&dy);
        out[STATE_LEN] = power_w(&y, w_e);
        out[STATE_LEN + 1] = power_w(&y, 0.0);
        Ok(out)
    };
    let mut integ = Integrator::<{ STATE_LEN + 2 }>::new(1e-12, 1e-15).unwrap();
    integ.advance(&mut w, 0.0, 5900.0, rhs).unwrap();
    let d_jacobi = jacobi_j(&w[..STATE_LEN]) - jacobi_j(&y0);
    let (work_air, work_still) = (w[STATE_LEN], w[STATE_LEN + 1]);
    let rel = (d_jacobi - work_air) / work_air;
    println!(
        "drag against the turning air over 5900 s, e = 0.01: Delta (E - omega_E L_z) = {d_jacobi:.9e} J, -integral 1/2 rho Cd A |v_rel|^3 = {work_air:.9e} J ({rel:.2e} relative); a still atmosphere's figure {work_still:.6e} J ({:.2e} relative)",
        (work_still - work_air) / work_air
    );
    assert!(work_air < 0.0);
    assert!(rel.abs() < 1e-7, "{rel:e}");
    assert!(((work_still - work_air) / work_air).abs() > 1e-2);
}

/// An eccentric start: the centre of mass (formation pinned, central gravity only)
/// against the Kepler ellipse from the same perigee, over 1.5 orbits.
#[test]
fn eccentric_centre_of_mass_follows_kepler() {
    let p = FormationParams::default();
    let ecc = 0.02;
    let env = EnvironmentConfig {
        eccentricity: ecc,
        ..Default::default()
    };
    let fi = FrozenImageTruth::new(p, &FrozenImageConfig::default(), &env).unwrap();
    let truth = Truth::new(p).unwrap();
    let (near, _far) = table1_roots(&truth);
    let mut y = fi
        .initial_state(
            &fi.equilibrium_relative_state(near, &[0.0; 6]),
            &AttitudeOffsets::default(),
        )
        .unwrap();
    let orbit = fi.environment().initial_orbit();
    let s0 = [0.0, orbit.com_m_s[1], orbit.com_m_s[2]];
    let s0 = [s0[0] / norm(s0), s0[1] / norm(s0), s0[2] / norm(s0)];
    let mu = p.mu_central_m3_s2;
    let a_m = p.r_cm_m() / (1.0 - ecc);
    let n = libm::sqrt(mu / (a_m * a_m * a_m));
    let mut integ = Integrator::<STATE_LEN>::new(1e-12, 1e-15).unwrap();
    let mut worst = 0.0f64;
    let mut rho_span = (f64::INFINITY, 0.0f64);
    let step = 100.0;
    for k in 0..((1.5 * 2.0 * core::f64::consts::PI / n / step) as u32) {
        let (t0, t1) = (f64::from(k) * step, f64::from(k + 1) * step);
        integ
            .advance(&mut y, t0, t1, |_t, y| fi.deriv(y, MU))
            .unwrap();
        let m_anom = n * t1;
        let mut ea = m_anom;
        for _ in 0..50 {
            ea -= (ea - ecc * libm::sin(ea) - m_anom) / (1.0 - ecc * libm::cos(ea));
        }
        let (x_pf, y_pf) = (
            a_m * (libm::cos(ea) - ecc),
            a_m * libm::sqrt(1.0 - ecc * ecc) * libm::sin(ea),
        );
        let kepler = [x_pf + y_pf * s0[0], y_pf * s0[1], y_pf * s0[2]];
        worst = worst.max(norm(sub(v3(&y, idx::COM), kepler)));
        let rho = relative_state(&y).unwrap()[2];
        rho_span = (rho_span.0.min(rho), rho_span.1.max(rho));
    }
    println!(
        "eccentric e = {ecc}: max |R - Kepler| over 1.5 orbits = {worst:.3e} m; rho in [{:.6}, {:.6}] m (the near root {near:.6} m, driven by the varying tide)",
        rho_span.0, rho_span.1
    );
    assert!(worst < 1e-3, "{worst:e}");
}

/// A golden centre-of-mass trajectory: rows of t_s, x_m, y_m, z_m, vx_m_s, vy_m_s, vz_m_s.
fn golden_rows(csv: &str) -> Vec<[f64; 7]> {
    csv.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
            core::array::from_fn(|i| v[i])
        })
        .collect()
}

/// Flies the centre of mass (pin off, attitude locked) under `env` against the golden
/// `rows` from the same start, and under `without` (the same case less the perturbation
/// checked) beside it. Returns max |R - R_golden| in m, max |V - V_golden| in m/s, and
/// the perturbation's effect: max |R_without - R_golden| in m.
fn fly_against_golden(
    rows: &[[f64; 7]],
    env: EnvironmentConfig,
    without: EnvironmentConfig,
) -> (f64, f64, f64) {
    let p = FormationParams::default();
    let cfg = FrozenImageConfig {
        flux_pinning: false,
        attitude: AttitudeMode::Locked,
        ..Default::default()
    };
    let fi = FrozenImageTruth::new(p, &cfg, &env).unwrap();
    let mut y = fi
        .initial_state(
            &fi.equilibrium_relative_state(0.7, &[0.0; 6]),
            &AttitudeOffsets::default(),
        )
        .unwrap();
    // The same start to rounding (the file's first row is the reference's initial state;
    // it forms the perigee speed in another order, so they may differ in the last bits).
    for i in 0..3 {
        assert!((y[idx::COM + i] - rows[0][1 + i]).abs() <= 1e-9, "{i}");
        assert!((y[idx::COM_V + i] - rows[0][4 + i]).abs() <= 1e-11, "{i}");
    }
    let other = FrozenImageTruth::new(p, &cfg, &without).unwrap();
    let mut yo = y;
    let mut integ = Integrator::<STATE_LEN>::new(1e-14, 1e-15).unwrap();
    let mut integ_o = integ;
    let (mut dr, mut dv, mut effect) = (0.0f64, 0.0f64, 0.0f64);
    for w in rows.windows(2) {
        let (t0, t1) = (w[0][0], w[1][0]);
        integ
            .advance(&mut y, t0, t1, |_t, y| fi.deriv(y, MU))
            .unwrap();
        integ_o
            .advance(&mut yo, t0, t1, |_t, y| other.deriv(y, MU))
            .unwrap();
        let r_g = [w[1][1], w[1][2], w[1][3]];
        let v_g = [w[1][4], w[1][5], w[1][6]];
        dr = dr.max(norm(sub(v3(&y, idx::COM), r_g)));
        dv = dv.max(norm(sub(v3(&y, idx::COM_V), v_g)));
        effect = effect.max(norm(sub(v3(&yo, idx::COM), r_g)));
    }
    (dr, dv, effect)
}

/// The environment against a propagator no one here wrote: Basilisk 2.12 (PyPI `bsk`,
/// RKF78 at rtol 1e-13, a J2-only spherical-harmonics field written by
/// `deploy/analysis/basilisk/j2_orbit.py`, which made the golden file) flies the centre
/// of mass from perigee with e = 0.001, i = 51.6 deg, J2, no drag, for 3000 s. The
/// frozen-image truth with the pin off flies the same start; its centre of mass must
/// follow Basilisk's to 0.1 mm in position and 0.1 um/s in velocity (measured 2.9e-6 m
/// and 5.0e-9 m/s; J2 alone moves the orbit 39 km from Kepler's in that time, so the
/// bound would see a J2 wrong in its ninth digit).
#[test]
fn basilisk_j2_orbit_agrees() {
    let rows = golden_rows(include_str!("testdata/basilisk_j2_e0.001.csv"));
    assert_eq!(rows.len(), 51);
    let env = EnvironmentConfig {
        j2: true,
        eccentricity: 1e-3,
        inclination_deg: 51.6,
        ..Default::default()
    };
    let (dr, dv, j2_effect) =
        fly_against_golden(&rows, env, EnvironmentConfig { j2: false, ..env });
    println!(
        "Basilisk 2.12 (RKF78, J2 only), e = 0.001, i = 51.6 deg, 3000 s: max |R - R_bsk| = {dr:.3e} m, |V - V_bsk| = {dv:.3e} m/s; without J2 the centre of mass is {j2_effect:.3e} m from Basilisk's"
    );
    assert!(j2_effect > 1e4, "J2 moves the orbit: {j2_effect:e}");
    assert!(dr < 1e-4 && dv < 1e-7, "{dr:e} m, {dv:e} m/s");
}

/// Drag (with J2) against Basilisk 2.12: `deploy/analysis/basilisk/drag_orbit.py` flies
/// the centre of mass with Basilisk's dragDynamicEffector, exponentialAtmosphere and
/// zeroWindModel (the air turning at 7.2921159e-5 rad/s about z), J2 as above, the two
/// default spheres as one body (their summed Cd A on their summed mass: for identical
/// craft what the mass-weighted mean of their accelerations gives, to (|rho| / H)^2,
/// below 1e-8 of the drag here),
/// 1e-11 kg/m^3 at 600 km, H 70 km, i = 51.6 deg, from perigee with e = 0 and e = 0.01
/// (apogee 740 km: the density falls 6.4 times, so the exponential and the spherical
/// altitude are exercised), 3000 s. Basilisk holds the density and the air velocity over
/// each task step (0.025 s) where plant-sim evaluates them continuously: a first-order
/// error, which the script measures by doubling the step (1.8e-5 m and 6.0e-5 m) and
/// against a second formulation of its own (scipy DOP853, rtol 1e-12, drag continuous:
/// 1.1e-5 m, 1.5e-8 m/s and 6.7e-5 m, 8.5e-8 m/s; plant-sim flown against that
/// formulation's own trajectory is 8.7e-6 m from it in both cases, its rtol at 7e6 m).
/// The bounds, 0.2 mm and 0.3 um/s,
/// cover that error 3 times (measured here 2.0e-5 m, 2.5e-8 m/s and 5.8e-5 m,
/// 7.5e-8 m/s). Drag moves the orbit 15 m and 11 m in that time (the same run without
/// drag) and a still atmosphere instead of a turning one 1.3 m and 1.0 m (the script),
/// so the bound sees drag wrong by 2e-5 of itself, off, or in the wrong frame.
#[test]
fn basilisk_drag_orbit_agrees() {
    for (ecc, csv) in [
        (0.0, include_str!("testdata/basilisk_drag_e0.csv")),
        (0.01, include_str!("testdata/basilisk_drag_e0.01.csv")),
    ] {
        let rows = golden_rows(csv);
        assert_eq!(rows.len(), 51);
        let env = EnvironmentConfig {
            j2: true,
            eccentricity: ecc,
            inclination_deg: 51.6,
            drag: Some(DragConfig::with_density(1e-11)),
            ..Default::default()
        };
        let (dr, dv, drag_effect) =
            fly_against_golden(&rows, env, EnvironmentConfig { drag: None, ..env });
        println!(
            "Basilisk 2.12 (RKF78, J2 and drag, turning exponential atmosphere), e = {ecc}, i = 51.6 deg, 3000 s: max |R - R_bsk| = {dr:.3e} m, |V - V_bsk| = {dv:.3e} m/s; without drag the centre of mass is {drag_effect:.3e} m from Basilisk's"
        );
        assert!(drag_effect > 5.0, "drag moves the orbit: {drag_effect:e}");
        assert!(dr < 2e-4 && dv < 3e-7, "e = {ecc}: {dr:e} m, {dv:e} m/s");
    }
}

/// The cost of one right-hand side of the full model (free attitude, fixed frozen
/// dipole, J2, drag) and of the locked reduction, and a whole far-controlled run of
/// 3000 s at 10 Hz in process, as a multiple of real time. Prints; asserts nothing
/// about time (`cargo test --release -- --ignored --nocapture rhs_cost`).
#[test]
#[ignore]
fn rhs_cost() {
    let p = FormationParams::default();
    let full_env = EnvironmentConfig {
        j2: true,
        drag: Some(DragConfig::with_density(1e-13)),
        ..Default::default()
    };
    let full = FrozenImageConfig {
        frozen_dipole: FrozenDipole::Fixed { mu_fc_am2: MU },
        damping_rot_n_m_s_rad: 1e-3,
        ..Default::default()
    };
    let truth = Truth::new(p).unwrap();
    let (_near, far) = table1_roots(&truth);
    for (name, cfg, env) in [
        ("full (free, fixed, J2, drag)", full, full_env),
        (
            "locked, commanded, central gravity",
            locked_commanded(),
            EnvironmentConfig::default(),
        ),
    ] {
        let fi = FrozenImageTruth::new(p, &cfg, &env).unwrap();
        let att = if cfg.attitude == AttitudeMode::Free {
            AttitudeOffsets {
                d_att1_rad: [0.0, 0.01, 0.0],
                ..Default::default()
            }
        } else {
            AttitudeOffsets::default()
        };
        let y0 = fi
            .initial_state(
                &fi.equilibrium_relative_state(far, &[0.0, 0.0, 5e-3, 0.0, 0.0, 0.0]),
                &att,
            )
            .unwrap();
        let n = 2_000_000u32;
        let mut acc = 0.0;
        let mut y = y0;
        let t = std::time::Instant::now();
        for i in 0..n {
            y[0] = y0[0] + f64::from(i & 7) * 1e-12;
            let dy = fi.deriv(std::hint::black_box(&y), MU).unwrap();
            acc += dy[3];
        }
        let ns = t.elapsed().as_secs_f64() * 1e9 / f64::from(n);
        std::hint::black_box(acc);
        // The whole run: 30 000 ticks, the controller's Eq. 10 on the sensors' state.
        let mut y = y0;
        let mut integ = Integrator::<STATE_LEN>::new(1e-12, 1e-15).unwrap();
        let mut evals = 0u64;
        let t = std::time::Instant::now();
        for k in 0..30_000u32 {
            let (t0, t1) = (f64::from(k) * PERIOD_S, f64::from(k + 1) * PERIOD_S);
            let mu = eq10(&relative_state(&y).unwrap(), far, truth.omega_rad_s());
            evals += u64::from(
                integ
                    .advance(&mut y, t0, t1, |_t, y| fi.deriv(y, mu))
                    .unwrap()
                    .evaluations,
            );
            renormalize_quaternions(&mut y);
        }
        let run_s = t.elapsed().as_secs_f64();
        let x = relative_state(&y).unwrap();
        println!(
            "rhs cost, {name}: {ns:.0} ns/evaluation; 3000 s far + 5 mm under Eq. 10: {run_s:.3} s ({:.0}x real time, physics and controller only), {evals} evaluations ({:.1}/tick), rho(3000 s) - far = {:.3e} m",
            3000.0 / run_s,
            evals as f64 / 30_000.0,
            x[2] - far
        );
    }
    // The paper model's right-hand side, for scale.
    let x0 = truth.equilibrium_state(far + 5e-3);
    let n = 2_000_000u32;
    let mut acc = 0.0;
    let t = std::time::Instant::now();
    for i in 0..n {
        let mut x = x0;
        x[2] += f64::from(i & 7) * 1e-12;
        acc += truth.deriv(std::hint::black_box(&x), MU).unwrap()[3];
    }
    std::hint::black_box(acc);
    println!(
        "rhs cost, truth.rs (Eqs. 4-7): {:.0} ns/evaluation",
        t.elapsed().as_secs_f64() * 1e9 / f64::from(n)
    );
}

/// The ladder of the issue, measured (prints; asserts only that each rung runs):
/// far + 5 mm under Eq. 10 with the fsw's gain, 3000 s at 10 Hz, C = 1, on each rung
/// locked/commanded -> free/commanded -> free/fixed (mu_fc = mu_bar) -> + J2 -> + drag
/// (1e-13 kg/m^3 at 600 km) -> + e = 0.001. Settling: the last time |rho - rho0| was
/// above 0.1 mm (`cargo test --release -- --ignored --nocapture ladder`).
#[test]
#[ignore]
fn ladder_under_eq10() {
    let p = FormationParams::default();
    let truth = Truth::new(p).unwrap();
    let (_near, far) = table1_roots(&truth);
    let fixed = FrozenDipole::Fixed { mu_fc_am2: MU };
    let free = |frozen| FrozenImageConfig {
        frozen_dipole: frozen,
        ..Default::default()
    };
    let j2 = EnvironmentConfig {
        j2: true,
        ..Default::default()
    };
    let drag = EnvironmentConfig {
        drag: Some(DragConfig::with_density(1e-13)),
        ..j2
    };
    let ecc = EnvironmentConfig {
        eccentricity: 1e-3,
        ..drag
    };
    let rungs = [
        (
            "locked/commanded",
            locked_commanded(),
            EnvironmentConfig::default(),
        ),
        (
            "free/commanded",
            free(FrozenDipole::Commanded),
            EnvironmentConfig::default(),
        ),
        ("free/fixed", free(fixed), EnvironmentConfig::default()),
        ("free/fixed + J2", free(fixed), j2),
        ("free/fixed + J2 + drag", free(fixed), drag),
        ("free/fixed + J2 + drag + e 0.001", free(fixed), ecc),
    ];
    // The paper model itself, for reference.
    let mut x = truth.equilibrium_state(far);
    x[2] += 5e-3;
    let mut it = Integrator::<6>::new(1e-12, 1e-15).unwrap();
    let mut settle_paper = 0.0;
    for k in 0..30_000u32 {
        let (t0, t1) = (f64::from(k) * PERIOD_S, f64::from(k + 1) * PERIOD_S);
        let mu = eq10(&x, far, truth.omega_rad_s());
        it.advance(&mut x, t0, t1, |_t, x| truth.deriv(x, mu))
            .unwrap();
        if (x[2] - far).abs() > 1e-4 {
            settle_paper = t1;
        }
    }
    println!("ladder: paper model (truth.rs): settles to 0.1 mm at {settle_paper:.1} s");
    for (name, cfg, env) in rungs {
        let fi = FrozenImageTruth::new(p, &cfg, &env).unwrap();
        let mut y = fi
            .initial_state(
                &fi.equilibrium_relative_state(far, &[0.0, 0.0, 5e-3, 0.0, 0.0, 0.0]),
                &AttitudeOffsets::default(),
            )
            .unwrap();
        let mut integ = Integrator::<STATE_LEN>::new(1e-12, 1e-15).unwrap();
        let (mut settle, mut att_max, mut th_max) = (0.0, 0.0f64, 0.0f64);
        let (mut mu_lo, mut mu_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut late_sum, mut late_n, mut late_dev) = (0.0, 0.0, 0.0f64);
        let mut failed = None;
        for k in 0..30_000u32 {
            let (t0, t1) = (f64::from(k) * PERIOD_S, f64::from(k + 1) * PERIOD_S);
            // The fsw's x_bar uses the paper's Omega (the circular mean motion).
            let mu = eq10(&relative_state(&y).unwrap(), far, truth.omega_rad_s());
            mu_lo = mu_lo.min(mu);
            mu_hi = mu_hi.max(mu);
            if let Err(e) = integ.advance(&mut y, t0, t1, |_t, y| fi.deriv(y, mu)) {
                failed = Some((t0, e));
                break;
            }
            renormalize_quaternions(&mut y);
            let x = relative_state(&y).unwrap();
            let out = fi.outputs(&y).unwrap();
            att_max = att_max.max(norm(out.att1_rad)).max(norm(out.att2_rad));
            th_max = th_max.max(x[0].abs()).max(x[1].abs());
            if (x[2] - far).abs() > 1e-4 {
                settle = t1;
            }
            if t1 > 2500.0 {
                late_sum += x[2] - far;
                late_n += 1.0;
                late_dev = late_dev.max((x[2] - far).abs());
            }
        }
        match failed {
            Some((t, e)) => println!("ladder: {name}: LEFT THE MODEL at t = {t:.1} s: {e}"),
            None => println!(
                "ladder: {name}: settles to 0.1 mm at {settle:.1} s; rho - rho0 over the last 500 s: mean {:.3e} m, max {late_dev:.3e} m; max attitude from b {att_max:.3e} rad; max |theta| {th_max:.3e} rad; mu in [{mu_lo:.4}, {mu_hi:.4}] A m^2",
                late_sum / late_n
            ),
        }
    }
}
