//! The controller's modes, limits and state checks, and Eq. 10 against a hand evaluation.
// Test code: a failed expectation is the test failing (the core's no-panic lints are for flight code).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use fsw_core::control::{Controller, ControllerConfig};
use fsw_core::design::TargetRoot;
use interfaces::{FormationParams, FswMode, PlantState, RejectReason};
use proptest::prelude::*;

fn setup(target: TargetRoot) -> (ControllerConfig, Controller) {
    let cfg = ControllerConfig::paper(FormationParams::default(), target);
    let c = Controller::new(&cfg).unwrap();
    (cfg, c)
}

fn state(c: &Controller, seq: u64, d_rho: f64) -> PlantState {
    let mut s = PlantState::default();
    s.set_state_array(c.x_bar());
    s.rho_m += d_rho;
    s.seq = seq;
    s.t_ns = seq * c.config().period_ns;
    s.param_hash = c.config().params.hash();
    s
}

#[test]
fn eq10_law_by_hand() {
    let (_, mut c) = setup(TargetRoot::Far);
    let s = state(&c, 0, 0.003);
    let cmd = c.step(Some(&s), 0);
    let g = *c.gains();
    let x = s.state_array();
    let want = g.mu_bar_am2 - (0..6).map(|i| g.k[i] * (x[i] - g.x_bar[i])).sum::<f64>();
    assert_eq!(cmd.mu_fp_am2, want);
    assert_eq!(cmd.mode(), Ok(FswMode::Regulate));
    assert_eq!(cmd.seq, 0);
    // K[rho] < 0, so a larger separation asks for a larger (more attractive) dipole.
    assert!(cmd.mu_fp_am2 > g.mu_bar_am2);
}

#[test]
fn every_bad_state_is_rejected_and_counted_by_reason() {
    let (cfg, mut c) = setup(TargetRoot::Far);
    let p = cfg.params;
    let period = cfg.period_ns;
    assert!(c.check(&state(&c, 0, 0.0), 0).is_none());
    c.step(Some(&state(&c, 0, 0.0)), 0);
    let mut cases: Vec<(PlantState, u64, RejectReason)> = Vec::new();
    let mut s = state(&c, 1, 0.0);
    s.rho_m = f64::NAN;
    cases.push((s, period, RejectReason::NonFinite));
    let mut s = state(&c, 1, 0.0);
    s.u2_m_s = f64::INFINITY;
    cases.push((s, period, RejectReason::NonFinite));
    let mut s = state(&c, 1, 0.0);
    s.theta1_rad = f64::NEG_INFINITY;
    cases.push((s, period, RejectReason::NonFinite));
    let mut s = state(&c, 1, 0.0);
    s.rho_m = p.contact_rho_m();
    cases.push((s, period, RejectReason::Contact));
    let mut s = state(&c, 1, 0.0);
    s.rho_m = p.contact_rho_m() + p.s_max_m + 1e-6;
    cases.push((s, period, RejectReason::BeyondSMax));
    cases.push((state(&c, 0, 0.0), period, RejectReason::Duplicate));
    let mut s = state(&c, 1, 0.0);
    s.param_hash ^= 1;
    cases.push((s, period, RejectReason::ParamMismatch));
    let mut s = state(&c, 1, 0.0);
    s.t_ns = period * 1000;
    cases.push((s, period, RejectReason::FutureTime));
    let s = state(&c, 1, 0.0);
    cases.push((s, period * 1000, RejectReason::PastTime));
    for (s, now, want) in cases {
        assert_eq!(c.check(&s, now), Some(want), "{s:?}");
        let before = c.housekeeping().rejects.get(want);
        let cmd = c.step(Some(&s), now);
        assert_eq!(c.housekeeping().rejects.get(want), before + 1);
        assert!(cmd.mu_fp_am2.is_finite());
    }
    // Out of order and jumps, after good states 1 and 2.
    let (_, mut c) = setup(TargetRoot::Far);
    for k in 0..3 {
        let s = state(&c, k, 0.0);
        c.step(Some(&s), s.t_ns);
    }
    let s = state(&c, 1, 0.0);
    assert_eq!(c.check(&s, 3 * period), Some(RejectReason::OutOfOrder));
    let s = state(&c, 5, 0.0);
    assert_eq!(c.check(&s, 5 * period), Some(RejectReason::SeqJump));
    c.step(Some(&s), 5 * period);
    // After a jump the counter resynchronises: the next one is good.
    let s = state(&c, 6, 0.0);
    assert_eq!(c.check(&s, 6 * period), None);
    // A missing sample is a stale cycle.
    c.step(None, 7 * period);
    assert_eq!(c.housekeeping().rejects.get(RejectReason::Stale), 1);
}

#[test]
fn safehold_after_n_bad_cycles_commands_mu_bar_and_recovers() {
    // At the near root SafeHold is a hold on mu_bar (the far root's is in `safe`).
    let (cfg, mut c) = setup(TargetRoot::Near);
    let mut k = 0;
    for _ in 0..10 {
        let s = state(&c, k, 0.002);
        c.step(Some(&s), s.t_ns);
        k += 1;
    }
    assert_eq!(c.mode(), FswMode::Regulate);
    for i in 0..cfg.safehold_after_bad_cycles {
        let cmd = c.step(None, k * cfg.period_ns);
        if i + 1 < cfg.safehold_after_bad_cycles {
            assert_eq!(cmd.mode(), Ok(FswMode::Regulate), "cycle {i}");
        } else {
            assert_eq!(cmd.mode(), Ok(FswMode::SafeHold));
            assert_eq!(cmd.mu_fp_am2, cfg.params.mu_bar_am2);
        }
    }
    for i in 0..cfg.regulate_after_good_cycles {
        let s = state(&c, k, 0.002);
        let cmd = c.step(Some(&s), s.t_ns);
        k += 1;
        let want = if i + 1 < cfg.regulate_after_good_cycles {
            FswMode::SafeHold
        } else {
            FswMode::Regulate
        };
        assert_eq!(cmd.mode(), Ok(want));
    }
    assert_eq!(c.housekeeping().mode_changes, 3); // standby->regulate->safehold->regulate
}

#[test]
fn uncontrolled_commands_mu_bar_in_standby() {
    let cfg = ControllerConfig {
        enabled: false,
        ..ControllerConfig::paper(FormationParams::default(), TargetRoot::Far)
    };
    let mut c = Controller::new(&cfg).unwrap();
    for k in 0..5 {
        let s = state(&c, k, 0.004);
        let cmd = c.step(Some(&s), s.t_ns);
        assert_eq!(cmd.mode(), Ok(FswMode::Standby));
        assert_eq!(cmd.mu_fp_am2, cfg.params.mu_bar_am2);
    }
}

#[test]
fn commands_are_clamped_to_the_limits() {
    let (cfg, mut c) = setup(TargetRoot::Far);
    let s = state(&c, 0, 0.3); // far out: the law asks for a huge dipole
    let cmd = c.step(Some(&s), 0);
    assert_eq!(cmd.mu_fp_am2, cfg.mu_max_am2);
    let s = state(&c, 1, -0.09);
    let cmd = c.step(Some(&s), s.t_ns);
    assert_eq!(cmd.mu_fp_am2, cfg.mu_min_am2);
}

#[test]
fn target_change_redesigns_on_board_or_changes_nothing() {
    let (_, mut c) = setup(TargetRoot::Far);
    let before = *c.gains();
    assert!(c.set_target_rho(0.61).is_err()); // s < d0: no holding dipole
    assert_eq!(*c.gains(), before);
    c.set_target_rho(0.65).unwrap();
    assert!((c.gains().rho_ref_m - 0.65).abs() < 1e-15);
    assert!(c.gains().k[3] < 0.0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    #[test]
    fn any_state_gives_a_finite_command_within_limits(
        vals in prop::array::uniform6(prop_oneof![
            any::<f64>(),
            -1.0f64..1.0,
            Just(f64::NAN),
            Just(f64::INFINITY),
        ]),
        seq in any::<u64>(),
        t in any::<u64>(),
        now in any::<u64>(),
        hash_ok in any::<bool>(),
        present in any::<bool>(),
    ) {
        let (cfg, mut c) = setup(TargetRoot::Far);
        let mut s = PlantState::default();
        s.set_state_array(vals);
        s.seq = seq;
        s.t_ns = t;
        s.param_hash = if hash_ok { cfg.params.hash() } else { 7 };
        for _ in 0..3 {
            let cmd = c.step(if present { Some(&s) } else { None }, now);
            prop_assert!(cmd.mu_fp_am2.is_finite());
            prop_assert!(cmd.mu_fp_am2 >= cfg.mu_min_am2 && cmd.mu_fp_am2 <= cfg.mu_max_am2);
        }
    }
}
