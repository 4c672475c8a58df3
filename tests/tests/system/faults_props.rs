//! Property tests on every validator and on the controller step.
//! For any input: no panic; whatever is accepted is finite and in range; every
//! command is finite and within [mu_min, mu_max].

use fsw_core::control::{Controller, ControllerConfig};
use fsw_core::design::TargetRoot;
use interfaces::scenario::Scenario;
use interfaces::{FormationParams, FswMode, PlantState};
use proptest::prelude::*;

fn weird_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>(),
        -2.0f64..2.0,
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-0.0),
        Just(f64::MIN_POSITIVE),
        Just(1e300),
    ]
}

/// Scenario keys with numeric values, for structured inputs.
const NUMERIC_KEYS: [(&str, &str); 14] = [
    ("formation", "m1_kg"),
    ("formation", "d0_m"),
    ("formation", "mu_bar_am2"),
    ("formation", "s_max_m"),
    ("control", "rate_hz"),
    ("control", "r"),
    ("control", "mu_max_am2"),
    ("initial", "d_rho_m"),
    ("coil", "turns"),
    ("coil", "watchdog_timeout_s"),
    ("plant", "rtol"),
    ("plant", "sensor_rate_hz"),
    ("run", "duration_s"),
    ("run", "lockstep_timeout_s"),
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn scenario_parser_never_panics_on_any_text(text in "\\PC{0,300}") {
        let _ = Scenario::from_toml_str(&text, "fuzz.toml");
    }

    #[test]
    fn scenario_parser_never_panics_on_toml_like_text(
        lines in prop::collection::vec(
            ("(formation|control|coil|run|plant|initial|truth|sensor)", "[a-z_0-9]{1,20}", "(-?[0-9]{1,4}(\\.[0-9]{0,6})?(e-?[0-9]{1,3})?|\"[a-z]{0,8}\"|true|nan|inf|-inf|\\[[0-9., ]{0,20}\\])"),
            0..8,
        )
    ) {
        let mut text = String::new();
        for (sec, key, val) in lines {
            text.push_str(&format!("[{sec}]\n{key} = {val}\n"));
        }
        let _ = Scenario::from_toml_str(&text, "fuzz.toml");
    }

    #[test]
    fn an_accepted_scenario_validates_and_is_finite(
        picks in prop::collection::vec((0..NUMERIC_KEYS.len(), weird_f64()), 1..5)
    ) {
        let mut by_section = std::collections::BTreeMap::<&str, Vec<String>>::new();
        for (i, v) in picks {
            let (sec, key) = NUMERIC_KEYS[i];
            let lit = if v.is_nan() { "nan".to_string() } else if v.is_infinite() { if v > 0.0 { "inf".into() } else { "-inf".into() } } else { format!("{v:e}") };
            let lines = by_section.entry(sec).or_default();
            if !lines.iter().any(|l| l.starts_with(&format!("{key} ="))) {
                lines.push(format!("{key} = {lit}"));
            }
        }
        let text: String = by_section.iter().map(|(s, ls)| format!("[{s}]\n{}\n", ls.join("\n"))).collect();
        if let Ok(s) = Scenario::from_toml_str(&text, "p.toml") {
            prop_assert!(s.validate().is_ok());
            prop_assert!(s.formation.validate().is_ok());
            prop_assert!(s.control.rate_hz.is_finite() && s.control.rate_hz > 0.0);
            prop_assert!(s.run.duration_s.is_finite() && s.run.duration_s > 0.0);
        }
    }

    #[test]
    fn formation_validate_never_panics_and_accepts_only_finite_positive(
        v in prop::array::uniform11(weird_f64())
    ) {
        let p = FormationParams {
            m1_kg: v[0], m2_kg: v[1], delta1_m: v[2], delta2_m: v[3], d0_m: v[4],
            mu_bar_am2: v[5], damping_n_s_m: v[6], altitude_m: v[7],
            mu_central_m3_s2: v[8], r_central_m: v[9], s_max_m: v[10],
        };
        if p.validate().is_ok() {
            prop_assert!(v.iter().all(|x| x.is_finite()));
            prop_assert!(p.m1_kg > 0.0 && p.m2_kg > 0.0 && p.delta1_m > 0.0 && p.s_max_m > 0.0);
            prop_assert!(p.contact_rho_m().is_finite());
        }
    }

    #[test]
    fn gain_parser_never_panics_on_mutated_files_and_accepts_only_valid_sets(
        at in 0.0f64..1.0,
        len in 0usize..40,
        insert in "\\PC{0,20}",
    ) {
        let p = FormationParams::default();
        let good = fsw_linux::gainfile::write_gain_file(&p, TargetRoot::Far, None).unwrap();
        let mut start = (at * good.len() as f64) as usize;
        while !good.is_char_boundary(start) { start -= 1; }
        let mut end = (start + len).min(good.len());
        while !good.is_char_boundary(end) { end -= 1; }
        let text = format!("{}{}{}", &good[..start], insert, &good[end..]);
        if let Ok(g) = fsw_linux::gainfile::parse_gain_file(&text, &p) {
            prop_assert!(g.validate_for(&p).is_ok());
            let cfg = ControllerConfig::paper(p, TargetRoot::Far);
            prop_assert!(Controller::with_gains(&cfg, g).is_ok());
        }
    }

    #[test]
    fn any_sequence_of_states_losses_and_restarts_gives_commands_within_limits(
        steps in prop::collection::vec(
            (0u8..6, prop::array::uniform6(weird_f64()), any::<u64>(), any::<u64>()),
            1..60,
        ),
        target_far in any::<bool>(),
    ) {
        let target = if target_far { TargetRoot::Far } else { TargetRoot::Near };
        let cfg = ControllerConfig::paper(FormationParams::default(), target);
        let mut c = Controller::new(&cfg).unwrap();
        let x_bar = c.x_bar();
        let mut now = 0u64;
        for (i, (kind, vals, seq, t)) in steps.into_iter().enumerate() {
            now = now.saturating_add(cfg.period_ns);
            let mut s = PlantState { param_hash: cfg.params.hash(), seq: i as u64, t_ns: now, ..PlantState::default() };
            s.set_state_array(x_bar);
            let state = match kind {
                0 => None,                                   // stale
                1 => Some(s),                                // good
                2 => { s.set_state_array(vals); Some(s) }    // anything
                3 => { s.seq = seq; s.t_ns = t; Some(s) }    // any counter / stamp
                4 => { c.enter_safehold(); None }            // the runner declared the plant lost
                _ => { c.resync(); Some(s) }                 // a restarted plant
            };
            let cmd = c.step(state.as_ref(), now);
            prop_assert!(cmd.mu_fp_am2.is_finite());
            prop_assert!(cmd.mu_fp_am2 >= cfg.mu_min_am2 && cmd.mu_fp_am2 <= cfg.mu_max_am2);
            let mode = cmd.mode();
            prop_assert!(mode.is_ok());
            if mode == Ok(FswMode::SafeHold) {
                // NearHold and a finished capture hold mu_bar exactly; a capture holds its
                // rung's mu_s, then ramps between the two; Predict flies Eq. 10 (checked
                // above: finite, within limits).
                use fsw_core::safe::Phase;
                let mu_bar = cfg.params.mu_bar_am2;
                match c.safe_hold().phase {
                    Phase::NearHold | Phase::Done => prop_assert_eq!(cmd.mu_fp_am2, mu_bar),
                    Phase::Capture { .. } => {
                        let mu_s = c.safe_hold().rung.map(|r| r.mu_s_am2).unwrap_or(f64::NAN);
                        prop_assert!(cmd.mu_fp_am2 >= mu_bar && cmd.mu_fp_am2 <= mu_s, "{} not in [{mu_bar}, {mu_s}]", cmd.mu_fp_am2);
                    }
                    Phase::Predict { .. } => {}
                    Phase::Off => prop_assert!(false, "SafeHold with its phase off"),
                }
            }
        }
    }
}

/// The stable fuzz harness runs clean (a short run; longer with `fuzz-scenario --iterations N`).
#[test]
fn fuzz_harness_finds_no_panic() {
    let (st, out, err) = fluxpin_tests::procs::run_to_end(
        "fuzz-scenario",
        &[
            std::ffi::OsStr::new("--iterations"),
            std::ffi::OsStr::new("20000"),
        ],
    );
    assert_eq!(st.code(), Some(0), "{out}{err}");
    assert!(out.contains(" 0 panics"), "{out}");
    println!("MEASURED {}", out.trim());
}
