//! Whole-trajectory checks of the truth model and its integration (tests only):
//! energy integral, tolerance convergence, the paper's open-loop behaviour at
//! both equilibria, the inertial cross-check, and errors at contact.

use crate::error::PlantError;
use crate::inertial::Inertial;
use crate::integrator::Integrator;
use crate::plant::Plant;
use crate::truth::tests::table1_roots;
use crate::truth::Truth;
use interfaces::scenario::{CoilConfig, PlantConfig, SensorConfig};
use interfaces::FormationParams;

const MU: f64 = 0.2212;
const PERIOD_S: f64 = 0.1;

fn params_c(c: f64) -> FormationParams {
    FormationParams {
        damping_n_s_m: c,
        ..FormationParams::default()
    }
}

/// Open loop with constant dipole, in `PERIOD_S` control periods as the loop
/// will; `obs(k, t_s, x)` after every period. Returns the final state.
fn open_loop(
    truth: &Truth,
    x0: [f64; 6],
    t_end_s: f64,
    rtol: f64,
    atol: f64,
    mut obs: impl FnMut(usize, f64, &[f64; 6]),
) -> Result<[f64; 6], PlantError> {
    let mut integ = Integrator::<6>::new(rtol, atol)?;
    let mut x = x0;
    let n = (t_end_s / PERIOD_S).round() as usize;
    for k in 0..n {
        // Tick times from the integer tick count, never a running sum of dt.
        let t0 = k as f64 * PERIOD_S;
        let t1 = (k + 1) as f64 * PERIOD_S;
        integ.advance(&mut x, t0, t1, |_t, x| truth.deriv(x, MU))?;
        obs(k + 1, t1, &x);
    }
    Ok(x)
}

fn offset(x: [f64; 6], i: usize, d: f64) -> [f64; 6] {
    let mut y = x;
    y[i] += d;
    y
}

#[test]
fn energy_integral_conserved_far_minus_5mm_c0() {
    let truth = Truth::new(params_c(0.0)).unwrap();
    let (_near, far) = table1_roots(&truth);
    let x0 = offset(truth.equilibrium_state(far), 2, -5e-3);
    let j0 = truth.energy_integral_j(&x0, MU).unwrap();
    let mut max_dev = 0.0f64;
    let mut rho_min = f64::INFINITY;
    open_loop(&truth, x0, 3000.0, 1e-12, 1e-15, |_k, _t, x| {
        let j = truth.energy_integral_j(x, MU).unwrap();
        max_dev = max_dev.max((j - j0).abs());
        rho_min = rho_min.min(x[2]);
    })
    .unwrap();
    let rel = max_dev / j0.abs();
    println!(
        "energy: J0 = {j0:e} J, max |J - J0| over 3000 s = {max_dev:e} J ({rel:e} relative); rho_min {rho_min:.5} m"
    );
    assert!(rel <= 1e-9, "relative drift {rel:e}");
}

#[test]
fn energy_integral_never_rises_with_damping() {
    let truth = Truth::new(params_c(1.0)).unwrap();
    let (_near, far) = table1_roots(&truth);
    let x0 = offset(truth.equilibrium_state(far), 2, -5e-3);
    let mut j_prev = truth.energy_integral_j(&x0, MU).unwrap();
    let j0 = j_prev;
    let mut max_rise = 0.0f64;
    let mut j_end = j0;
    open_loop(&truth, x0, 3000.0, 1e-12, 1e-15, |_k, _t, x| {
        let j = truth.energy_integral_j(x, MU).unwrap();
        max_rise = max_rise.max(j - j_prev);
        j_prev = j;
        j_end = j;
    })
    .unwrap();
    println!(
        "damped energy: J0 = {j0:e} J, J(3000 s) = {j_end:e} J, largest rise over one 0.1 s period = {max_rise:e} J"
    );
    assert!(j_end < j0);
    assert!(max_rise <= 1e-18, "J rose by {max_rise:e} J in one period");
}

#[test]
fn halving_tolerance_twice_changes_rho_by_less_than_1e10() {
    let truth = Truth::new(params_c(0.0)).unwrap();
    let (_near, far) = table1_roots(&truth);
    let x0 = offset(truth.equilibrium_state(far), 2, -5e-3);
    // In 0.1 s periods every step is one tick long and far inside the tolerance,
    // so the tolerance does not even change the steps; the adaptive control is
    // exercised by integrating the whole 3000 s as one interval as well.
    let ticks =
        |f: f64| open_loop(&truth, x0, 3000.0, 1e-12 * f, 1e-15 * f, |_, _, _| {}).unwrap()[2];
    let one = |f: f64| {
        let mut integ = Integrator::<6>::new(1e-12 * f, 1e-15 * f).unwrap();
        let mut x = x0;
        let st = integ
            .advance(&mut x, 0.0, 3000.0, |_t, x| truth.deriv(x, MU))
            .unwrap();
        (x[2], st)
    };
    let (r0, r1, r2) = (ticks(1.0), ticks(0.5), ticks(0.25));
    let ((a0, s0), (a1, _), (a2, s2)) = (one(1.0), one(0.5), one(0.25));
    println!(
        "convergence, 0.1 s periods: rho(3000 s) = {r0:.15} m; |tol/2 - tol| = {:e} m, |tol/4 - tol/2| = {:e} m",
        (r1 - r0).abs(),
        (r2 - r1).abs()
    );
    println!(
        "convergence, one 3000 s interval: rho = {a0:.15} m ({} steps at tol, {} at tol/4); |tol/2 - tol| = {:e} m, |tol/4 - tol/2| = {:e} m, |one interval - periods| = {:e} m",
        s0.accepted,
        s2.accepted,
        (a1 - a0).abs(),
        (a2 - a1).abs(),
        (a0 - r0).abs()
    );
    for d in [
        r1 - r0,
        r2 - r1,
        r2 - r0,
        a1 - a0,
        a2 - a1,
        a2 - a0,
        a2 - r2,
    ] {
        assert!(d.abs() < 1e-10, "{d:e}");
    }
}

#[test]
fn near_equilibrium_plus_5mm_settles_c1() {
    let truth = Truth::new(params_c(1.0)).unwrap();
    let (near, _far) = table1_roots(&truth);
    let x0 = offset(truth.equilibrium_state(near), 2, 5e-3);
    let mut rho_max_late = f64::NEG_INFINITY;
    let mut rho_min_late = f64::INFINITY;
    let x = open_loop(&truth, x0, 3000.0, 1e-12, 1e-15, |_k, t, x| {
        if t > 2500.0 {
            rho_max_late = rho_max_late.max(x[2]);
            rho_min_late = rho_min_late.min(x[2]);
        }
    })
    .unwrap();
    println!(
        "near +5 mm: root {near:.7} m, rho(3000 s) = {:.7} m, range over the last 500 s [{rho_min_late:.7}, {rho_max_late:.7}] m",
        x[2]
    );
    assert!((x[2] - 0.62010).abs() < 0.5e-5, "rho {}", x[2]);
    assert!((rho_max_late - 0.62010).abs() < 0.5e-5 && (rho_min_late - 0.62010).abs() < 0.5e-5);
}

#[test]
fn far_equilibrium_plus_5mm_escapes_c1() {
    let truth = Truth::new(params_c(1.0)).unwrap();
    let (_near, far) = table1_roots(&truth);
    let x0 = offset(truth.equilibrium_state(far), 2, 5e-3);
    let mut escape_s = None;
    let mut min_rho = f64::INFINITY;
    let r = open_loop(&truth, x0, 1000.0, 1e-12, 1e-15, |_k, t, x| {
        min_rho = min_rho.min(x[2]);
        if escape_s.is_none() && x[2] > 0.75 {
            escape_s = Some(t);
        }
    });
    println!("far +5 mm: rho passes 0.75 m at t = {escape_s:?} s (end: {r:?})");
    let t = escape_s.expect("rho never passed 0.75 m within 1000 s");
    assert!(t <= 1000.0);
    assert!(min_rho > far, "rho went back below the far root");
}

#[test]
fn far_equilibrium_theta1_kick_falls_to_near_c1() {
    let truth = Truth::new(params_c(1.0)).unwrap();
    let (near, far) = table1_roots(&truth);
    let x0 = offset(truth.equilibrium_state(far), 0, 0.01);
    let mut below_s = None;
    let x = open_loop(&truth, x0, 3000.0, 1e-12, 1e-15, |_k, t, x| {
        if below_s.is_none() && x[2] < 0.5 * (near + far) {
            below_s = Some(t);
        }
    })
    .unwrap();
    println!(
        "far + 0.01 rad theta1: below mid-way at {below_s:?} s, rho(3000 s) = {:.6} m (near root {near:.6})",
        x[2]
    );
    assert!(below_s.is_some());
    assert!((x[2] - near).abs() < 1e-3, "rho {}", x[2]);
}

#[test]
fn inertial_model_agrees_with_eqs_4_7() {
    // A general state: off both equilibria, in- and out-of-plane, damped.
    let truth = Truth::new(params_c(1.0)).unwrap();
    let inertial = Inertial::new(params_c(1.0)).unwrap();
    let (near, _far) = table1_roots(&truth);
    let mut x = truth.equilibrium_state(near);
    x[0] = 0.01;
    x[1] = 0.02;
    x[2] += 5e-3;
    x[3] = -1e-5;
    x[5] = 1e-5;
    let mut y = inertial.from_rotating(&x, 0.0).unwrap();
    let mut it = Integrator::<6>::new(1e-12, 1e-15).unwrap();
    let mut ii = Integrator::<12>::new(1e-12, 1e-15).unwrap();
    let mut max_drho = 0.0f64;
    let mut max_dtheta1 = 0.0f64;
    let n = 30_000usize;
    for k in 0..n {
        let (t0, t1) = (k as f64 * PERIOD_S, (k + 1) as f64 * PERIOD_S);
        it.advance(&mut x, t0, t1, |_t, x| truth.deriv(x, MU))
            .unwrap();
        ii.advance(&mut y, t0, t1, |_t, y| inertial.deriv(y, MU))
            .unwrap();
        let back = inertial.to_rotating(&y, t1).unwrap();
        max_drho = max_drho.max((back[2] - x[2]).abs());
        max_dtheta1 = max_dtheta1.max((back[0] - x[0]).abs());
    }
    println!(
        "inertial vs Eqs. 4-7 over 3000 s: max |d rho| = {max_drho:e} m, max |d theta1| = {max_dtheta1:e} rad"
    );
    assert!(max_drho < 1e-9, "{max_drho:e}");
}

#[test]
fn contact_and_bad_input_return_errors() {
    // The image-model repulsion 1/(16 s^4) is an infinite barrier, so a trajectory
    // cannot reach contact; leaving the model range is the reachable failure. With
    // s_max = 0.2 m the far-equilibrium escape (+5 mm) leaves it after ~1000 s.
    let p = FormationParams {
        s_max_m: 0.2,
        ..FormationParams::default()
    };
    let truth = Truth::new(p).unwrap();
    let (_near, far) = table1_roots(&Truth::new(FormationParams::default()).unwrap());
    let x = offset(truth.equilibrium_state(far), 2, 5e-3);
    let e = open_loop(&truth, x, 3000.0, 1e-12, 1e-15, |_, _, _| {}).unwrap_err();
    println!("escape run: {e}");
    assert!(matches!(e, PlantError::OutOfModelRange { .. }), "{e}");
    assert!(e.to_string().contains("s_max_m"), "{e}");
    // A state at contact is refused by name.
    let e = truth
        .deriv(&[0.0, 0.0, 0.59, 0.0, 0.0, 0.0], MU)
        .unwrap_err();
    assert!(matches!(e, PlantError::Contact { .. }), "{e}");
    // The plant refuses a non-finite command and a start at contact, by name.
    let sc = (
        CoilConfig::default(),
        SensorConfig::default(),
        PlantConfig::default(),
    );
    let e = Plant::new(p, &sc.0, &sc.1, &sc.2, 1, [0.0, 0.0, 0.6, 0.0, 0.0, 0.0]).unwrap_err();
    assert!(e.to_string().contains("contact"), "{e}");
    let mut plant = Plant::new(p, &sc.0, &sc.1, &sc.2, 1, truth.equilibrium_state(0.6201)).unwrap();
    let e = plant.command(f64::INFINITY).unwrap_err();
    assert!(e.to_string().contains("not finite"), "{e}");
    // After a failed advance the plant is unchanged.
    let mut plant2 = Plant::new(p, &sc.0, &sc.1, &sc.2, 1, x).unwrap();
    let before = *plant2.state();
    let e = plant2.advance_to(3_000_000_000_000).unwrap_err();
    println!("plant advance over the escape: {e}");
    assert_eq!(*plant2.state(), before);
    assert_eq!(plant2.t_ns(), 0);
    let bad = PlantConfig {
        rtol: 0.0,
        ..PlantConfig::default()
    };
    let e = Plant::new(p, &sc.0, &sc.1, &bad, 1, truth.equilibrium_state(0.6201)).unwrap_err();
    assert!(e.to_string().contains("plant.rtol"), "{e}");
}

#[test]
fn plant_with_rl_coil_tracks_ideal_closely() {
    // The R-L coil (tau = 3 ms) in 0.1 s periods barely differs from the ideal coil.
    let p = FormationParams::default();
    let truth = Truth::new(p).unwrap();
    let (near, _) = table1_roots(&truth);
    let x0 = offset(truth.equilibrium_state(near), 2, 5e-3);
    let rl = CoilConfig {
        model: interfaces::scenario::CoilModel::Rl,
        ..CoilConfig::default()
    };
    let mk = |c: &CoilConfig| {
        Plant::new(
            p,
            c,
            &SensorConfig::default(),
            &PlantConfig::default(),
            1,
            x0,
        )
        .unwrap()
    };
    let (mut a, mut b) = (mk(&CoilConfig::default()), mk(&rl));
    for k in 1..=3000u64 {
        // Alternate the command to exercise the coil transient every period.
        let mu = if k % 2 == 0 { 0.25 } else { 0.2 };
        a.command(mu).unwrap();
        b.command(mu).unwrap();
        a.advance_to(k * 100_000_000).unwrap();
        b.advance_to(k * 100_000_000).unwrap();
    }
    let d = (a.state()[2] - b.state()[2]).abs();
    println!("ideal vs R-L coil after 300 s of alternating commands: |d rho| = {d:e} m");
    assert!(d < 1e-4 && d > 0.0);
    let m = b.measure();
    assert_eq!(m.state, *b.state());
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(300))]
    /// Any state and dipole, finite or not: one control period returns a value or
    /// an error, never a panic, and a returned state is finite.
    #[test]
    fn one_period_never_panics(
        q1 in -4.0f64..4.0,
        q2 in -1.6f64..1.6,
        rho in 0.0f64..2.0,
        u in proptest::array::uniform3(-1.0f64..1.0),
        mu in proptest::prelude::prop_oneof![-20.0f64..20.0, proptest::prelude::Just(f64::NAN)],
    ) {
        let truth = Truth::new(FormationParams::default()).unwrap();
        let mut integ = Integrator::<6>::new(1e-12, 1e-15).unwrap();
        let mut x = [q1, q2, rho, u[0], u[1], u[2]];
        if integ.advance(&mut x, 0.0, PERIOD_S, |_t, x| truth.deriv(x, mu)).is_ok() {
            proptest::prop_assert!(x.iter().all(|v| v.is_finite()));
        }
    }
}
