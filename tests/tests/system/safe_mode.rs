//! SafeHold at the far equilibrium, end to end through `sil run` (the real plant-sim and
//! fsw processes, lockstep): commanded through `[[events]]` and entered by a lost state
//! through `[sensor] fail_after_s`, from 0.2 mm outside and inside the far root, 6000 s.
//! Each case must keep the surface gap in (0, 0.2 m) throughout and rho's range over the
//! last 1000 s under 1 mm; the near equilibrium's SafeHold stays a hold on mu_bar.

use fluxpin_tests::procs::{panicked, run_to_end};
use fluxpin_tests::{out_dir, sil_run, write_scenario, Telemetry};
use interfaces::files::housekeeping::HousekeepingFile;

/// How SafeHold is entered at 500 s.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Entry {
    /// `set-mode safehold` through the scenario's `[[events]]`.
    Commanded,
    /// `[sensor] fail_after_s = 500`: every state from then on is invalid.
    Lost,
}

pub(crate) fn scenario(target: &str, d_rho_m: f64, entry: Entry, duration_s: f64) -> String {
    let mut text = format!(
        "[control]\ntarget = \"{target}\"\nrate_hz = 10.0\n\n[initial]\nd_rho_m = {d_rho_m:?}\n\n\
         [coil]\nmodel = \"ideal\"\n\n"
    );
    if let Entry::Lost = entry {
        text += "[sensor]\nfail_after_s = 500.0\n\n";
    }
    text += &format!("[run]\nduration_s = {duration_s:?}\nmode = \"lockstep\"\n\n");
    if let Entry::Commanded = entry {
        text += "[[events]]\nt_s = 500.0\ncommand = \"set-mode\"\nmode = \"safehold\"\n";
    }
    text
}

pub(crate) struct Outcome {
    pub gap_min_m: f64,
    pub gap_max_m: f64,
    pub range_last_1000_m: f64,
    pub final_gap_m: f64,
    pub hk: HousekeepingFile,
}

pub(crate) fn outcome(dir: &std::path::Path) -> Outcome {
    let t = Telemetry::read(dir);
    let contact_m = 0.6;
    let (t_s, rho) = (t.col("t_s"), t.col("rho_m"));
    let t_end = t_s.last().copied().unwrap_or(0.0);
    let gap = |r: f64| r - contact_m;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (&ti, &r) in t_s.iter().zip(rho) {
        if ti >= t_end - 1000.0 {
            lo = lo.min(r);
            hi = hi.max(r);
        }
    }
    Outcome {
        gap_min_m: rho.iter().copied().map(gap).fold(f64::INFINITY, f64::min),
        gap_max_m: rho
            .iter()
            .copied()
            .map(gap)
            .fold(f64::NEG_INFINITY, f64::max),
        range_last_1000_m: hi - lo,
        final_gap_m: gap(rho.last().copied().unwrap_or(f64::NAN)),
        hk: HousekeepingFile::read(dir).unwrap_or_else(|e| panic!("{e}")),
    }
}

fn fly(d_rho_m: f64, entry: Entry) -> Outcome {
    let name = format!(
        "safe-far-{}-{entry:?}",
        if d_rho_m > 0.0 { "out" } else { "in" }
    );
    let dir = out_dir(&name);
    let sc = write_scenario(&dir, &name, &scenario("far", d_rho_m, entry, 6000.0));
    let out = dir.join("out");
    sil_run(&sc, &out);
    let o = outcome(&out);
    let _ = std::fs::remove_dir_all(&dir);
    o
}

#[test]
fn far_safehold_keeps_the_formation_from_both_sides_commanded_and_lost() {
    let cases = [
        (2e-4, Entry::Commanded),
        (-2e-4, Entry::Commanded),
        (2e-4, Entry::Lost),
        (-2e-4, Entry::Lost),
    ];
    // Two at a time: the machine has two cores and each run is a pair of processes in
    // lockstep (mostly waiting on each other).
    let mut results = Vec::new();
    for pair in cases.chunks(2) {
        let handles: Vec<_> = pair
            .iter()
            .map(|&(d, e)| std::thread::spawn(move || (d, e, fly(d, e))))
            .collect();
        results.extend(handles.into_iter().map(|h| h.join().unwrap()));
    }
    for (d_rho, entry, o) in &results {
        println!(
            "MEASURED far {:+.1} mm, SafeHold {entry:?} at 500 s, 6000 s: gap {:.2} ..= {:.2} mm, rho range over the last 1000 s {:.2} um, final gap {:.3} mm; phase {:?}, rung kappa {:?} (mu_s {:?} A m^2, certified {:?}), capture {:?} ..= {:?} s",
            d_rho * 1e3,
            o.gap_min_m * 1e3,
            o.gap_max_m * 1e3,
            o.range_last_1000_m * 1e6,
            o.final_gap_m * 1e3,
            o.hk.safehold_phase,
            o.hk.safehold_rung_kappa,
            o.hk.safehold_mu_s_am2,
            o.hk.safehold_certified,
            o.hk.safehold_capture_start_s,
            o.hk.safehold_capture_end_s,
        );
        let what = format!("far {d_rho} m, {entry:?}");
        // The criteria.
        assert!(
            o.gap_min_m > 0.0 && o.gap_max_m < 0.2,
            "{what}: gap {} ..= {}",
            o.gap_min_m,
            o.gap_max_m
        );
        assert!(
            o.range_last_1000_m < 1e-3,
            "{what}: range {}",
            o.range_last_1000_m
        );
        // And where it ends: in the near well, the capture over, on mu_bar.
        assert!(
            (o.final_gap_m - 0.0201).abs() < 1e-3,
            "{what}: final gap {}",
            o.final_gap_m
        );
        assert_eq!(o.hk.final_mode.as_deref(), Some("safehold"), "{what}");
        assert_eq!(o.hk.safehold_phase.as_deref(), Some("done"), "{what}");
        assert_eq!(o.hk.safehold_rung_kappa, Some(1.5), "{what}");
        assert_eq!(o.hk.safehold_certified, Some(true), "{what}");
        // Commanded: the capture starts at 500 s; lost: 5 bad cycles, then 30 s on the
        // prediction.
        let start = o.hk.safehold_capture_start_s.unwrap();
        let want = match entry {
            Entry::Commanded => 500.0,
            Entry::Lost => 530.4,
        };
        assert!(
            (start - want).abs() < 0.05,
            "{what}: capture from {start} s"
        );
    }
}

/// The near equilibrium's SafeHold is today's: a hold on mu_bar, bit for bit, in both
/// entries (the capture is never chosen from the near well).
#[test]
fn near_safehold_holds_mu_bar_exactly() {
    for entry in [Entry::Commanded, Entry::Lost] {
        let name = format!("safe-near-{entry:?}");
        let dir = out_dir(&name);
        let sc = write_scenario(&dir, &name, &scenario("near", 5e-3, entry, 1500.0));
        let out = dir.join("out");
        sil_run(&sc, &out);
        let t = Telemetry::read(&out);
        let mu = t.col("mu_cmd_am2");
        let mut n = 0;
        for (k, m) in t.mode.iter().enumerate() {
            if m == "safehold" {
                assert_eq!(mu[k].to_bits(), 0.2212f64.to_bits(), "{entry:?} row {k}");
                n += 1;
            }
        }
        let o = outcome(&out);
        println!(
            "MEASURED near +5 mm, SafeHold {entry:?} at 500 s: {n} SafeHold rows all on mu_bar = 0.2212 exactly; gap {:.3} ..= {:.3} mm, phase {:?}",
            o.gap_min_m * 1e3,
            o.gap_max_m * 1e3,
            o.hk.safehold_phase
        );
        assert!(n > 9000, "{entry:?}: {n} SafeHold rows");
        assert_eq!(o.hk.safehold_phase.as_deref(), Some("near_hold"));
        assert_eq!(o.hk.safehold_rung_kappa, None);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// `fail_after_s` negative, NaN or beyond the run: both processes (and `sil`) refuse it
/// at start with the key, the value and the range, exit 2, one line.
#[test]
fn fail_after_s_out_of_range_is_refused_by_both_processes() {
    let dir = out_dir("safe-fail-after-bad");
    let cases = [
        ("-1.0", "sensor.fail_after_s = -1", "allowed 0e0 ..= 1e7"),
        ("nan", "sensor.fail_after_s = NaN", ""),
        (
            "7000.0",
            "sensor.fail_after_s = 7000",
            "run.duration_s = 6000",
        ),
    ];
    for (i, (value, want_a, want_b)) in cases.iter().enumerate() {
        let text = format!("[sensor]\nfail_after_s = {value}\n\n[run]\nduration_s = 6000.0\n");
        let sc = write_scenario(&dir, &format!("bad-{i}"), &text);
        let out = dir.join(format!("out-{i}"));
        let inst = format!("safe-bad-{}-{i}", std::process::id());
        let (s, o) = (sc.to_str().unwrap(), out.to_str().unwrap());
        let child = ["--scenario", s, "--instance", &inst, "--out", o];
        for (bin, args) in [
            ("fsw", child.to_vec()),
            ("plant-sim", child.to_vec()),
            ("sil", vec!["run", s, "--out", o]),
        ] {
            let args: Vec<&std::ffi::OsStr> = args.iter().map(std::ffi::OsStr::new).collect();
            let (st, _, err) = run_to_end(bin, &args);
            println!(
                "MEASURED {bin} on fail_after_s = {value}: exit {:?}: {}",
                st.code(),
                err.trim()
            );
            assert_eq!(st.code(), Some(2), "{bin}: {err}");
            assert!(!panicked(&err), "{bin}: {err}");
            assert_eq!(err.trim().lines().count(), 1, "{bin}: {err}");
            assert!(err.contains(want_a) && err.contains(want_b), "{bin}: {err}");
        }
        assert!(!out.join("telemetry.csv").exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}
