//! [5] real time: the 1 kHz run as launched, alternated with cyclictest at the same rate
//! (the kernel's floor), and its report.

use crate::launcher::error::Result;
use serde_json::{json, Map, Value};

use super::binaries::{run_binaries_tuned, section, variant, FswTuning};
use super::*;

/// Launches of the real binaries at one rate and tuning, pooled, and the cyclictest
/// runs alternated with them.
pub(super) struct RtRounds {
    /// Wake-up lateness of every fsw cycle of every launch, us.
    late_us: Vec<f64>,
    /// |period - nominal| between consecutive wake-ups within each launch, us.
    dev_us: Vec<f64>,
    overruns: u64,
    /// The class the first launch ran in ("fifo" or "other"), from its housekeeping.
    policy: Option<String>,
    /// cyclictest under `cyclic_policy`, one run after each launch.
    cyclic: Vec<floor::Cyclic>,
    /// The class cyclictest ran in: the one asked for, else the first launch's, else "other".
    cyclic_policy: Option<String>,
    /// Why a cyclictest run did not count: not installed, or its error.
    cyclic_skipped: Option<String>,
}

/// `rounds` launches of `secs / rounds` each, as `sil run` launches them; after each,
/// when `cyclic` asks for it, cyclictest for as long at the same rate, on the fsw's
/// CPU, under the class the first launch got (`None`) or the one given. Alternating
/// makes the two sample the same minutes of a shared host, whose own cyclictest p99
/// moves by 10x between half minutes here.
pub(super) fn rt_rounds(
    cx: &Ctx,
    rate: f64,
    tuning: FswTuning,
    secs: f64,
    rounds: usize,
    cyclic: Option<Option<&str>>,
) -> Result<RtRounds> {
    let each = secs / rounds as f64;
    let text = variant(|t| {
        section(t, "control").insert("rate_hz".into(), toml::Value::Float(rate));
        section(t, "plant").insert("sensor_rate_hz".into(), toml::Value::Float(rate));
        let run = section(t, "run");
        run.insert("duration_s".into(), toml::Value::Float(each));
        run.insert("mode".into(), toml::Value::String("realtime".into()));
        if tuning == FswTuning::PolicyOther {
            run.insert(
                "realtime_policy".into(),
                toml::Value::String("other".into()),
            );
        }
    })?;
    let mut out = RtRounds {
        late_us: Vec::new(),
        dev_us: Vec::new(),
        overruns: 0,
        policy: None,
        cyclic: Vec::new(),
        cyclic_policy: None,
        cyclic_skipped: None,
    };
    let cpu = runtime::rt::loop_cpu(runtime::rt::LoopOf::Fsw);
    let loops = ((each * rate).round() as u64).max(100);
    let interval_us = (1e6 / rate).round() as u64;
    for round in 0..rounds {
        let r = run_binaries_tuned(
            cx,
            &format!("rt-{rate}-{tuning:?}-{round}"),
            &text,
            "hybrid",
            tuning,
        )?;
        let late: Vec<f64> = r.rows.iter().map(|(l, _)| l / 1e3).collect();
        out.dev_us
            .extend(late.windows(2).map(|w| (w[1] - w[0]).abs()));
        out.late_us.extend(late);
        out.overruns += r.hk.overruns.unwrap_or(0);
        if out.policy.is_none() {
            out.policy = r.hk.realtime_policy.clone();
        }
        let Some(asked) = cyclic else { continue };
        if out.cyclic_skipped.is_some() {
            continue;
        }
        let policy = out.cyclic_policy.get_or_insert_with(|| {
            asked
                .map(str::to_string)
                .or_else(|| out.policy.clone())
                .unwrap_or_else(|| "other".into())
        });
        match floor::cyclictest(
            policy,
            runtime::rt::FSW_FIFO_PRIORITY,
            interval_us,
            loops,
            cpu,
        ) {
            Ok(Some(c)) => out.cyclic.push(c),
            Ok(None) => {
                out.cyclic_skipped = Some("cyclictest not installed (rt-tests)".into());
            }
            Err(e) => out.cyclic_skipped = Some(e.to_string()),
        }
    }
    Ok(out)
}

pub(super) fn realtime(cx: &mut Ctx) {
    let secs = cx
        .opts
        .rt_ms
        .map_or(if cx.opts.quick { 3.0 } else { 60.0 }, |ms| ms as f64 / 1e3);
    // Enough rounds that both sides see the host's good and bad half minutes, few
    // enough that start-up stays a small part of each launch.
    let rounds: usize = if cx.opts.quick { 1 } else { 6 };
    say(&format!(
        "\n[5] real time: plant-sim + fsw on the wall clock, {secs} s per rate; fsw wake-up lateness behind its absolute deadline (clock_nanosleep TIMER_ABSTIME); the 1 kHz runs in {rounds} launch{} alternated with cyclictest at the same policy",
        if rounds == 1 { "" } else { "es" }
    ));
    let mut out = Map::new();
    let mut cyclic_out = Map::new();
    let third = (secs / 3.0).max(0.1);
    let variants = [
        (100.0, FswTuning::AsLaunched, secs, 1, None),
        (1000.0, FswTuning::AsLaunched, secs, rounds, Some(None)),
        (1000.0, FswTuning::TimerSlack1ns, third, 1, None),
        (1000.0, FswTuning::Fifo, third, 1, None),
        (
            1000.0,
            FswTuning::PolicyOther,
            third,
            rounds.div_ceil(3),
            Some(Some("other")),
        ),
    ];
    for (rate, tuning, secs, n, cyclic) in variants {
        // cyclictest "other" once: the as-launched rounds already ran it if they ran "other".
        let cyclic = match cyclic {
            Some(Some(p)) if cyclic_out.contains_key(p) => None,
            c => c,
        };
        let r = rt_rounds(cx, rate, tuning, secs, n, cyclic);
        let key = format!(
            "rt{}{}",
            if rate >= 1000.0 { "1k" } else { "100" },
            match tuning {
                FswTuning::AsLaunched => "",
                FswTuning::TimerSlack1ns => "_timerslack_1ns",
                FswTuning::Fifo => "_sched_fifo",
                FswTuning::PolicyOther => "_policy_other",
            }
        );
        match r {
            Ok(r) => {
                let period_us = 1e6 / rate;
                let d = Dist::of(&r.late_us);
                let dp = Dist::of(&r.dev_us);
                let missed = r.late_us.iter().filter(|l| **l >= period_us).count();
                let policy = json!(r.policy);
                say(&format!(
                    "  {rate:>6} Hz, {secs} s in {n} launch{}, fsw {} (ran {policy}): lateness {}; |period - nominal| median {:.1} us, p99 {:.1} us; overruns (fsw hk) {}, wake-ups a whole period late {missed}",
                    if n == 1 { "" } else { "es" },
                    tuning.name(),
                    d.line("us"),
                    dp.p50,
                    dp.p99,
                    r.overruns
                ));
                out.insert(
                    key.clone(),
                    json!({"rate_hz": rate, "seconds": secs, "launches": n,
                           "lateness_us": d.json(), "period_dev_us": dp.json(),
                           "overruns": r.overruns, "late_by_a_period": missed,
                           "realtime_policy": policy}),
                );
                if rate >= 1000.0 && tuning == FswTuning::AsLaunched {
                    cx.put("rt1k_jitter_p99_us", json!(d.p99));
                    cx.put("rt1k_policy", policy);
                    cx.put("rt1k_overruns", json!(r.overruns));
                }
                if let Some(asked) = cyclic {
                    // The first round always sets it (rounds >= 1).
                    let policy = r.cyclic_policy.unwrap_or_else(|| "other".into());
                    let v = match (floor::Cyclic::pooled(&r.cyclic), r.cyclic_skipped) {
                        (_, Some(why)) => json!({"skipped": why}),
                        (Ok(c), None) => {
                            if asked.is_none() {
                                cx.put("cyclictest_p99_us", json!(c.p99_us));
                            }
                            json!({"p50_us": c.p50_us, "p99_us": c.p99_us, "max_us": c.max_us,
                                   "n": c.n, "overflows": c.overflows, "runs": r.cyclic.len(),
                                   "alternated_with": key})
                        }
                        (Err(e), None) => json!({"error": e.to_string()}),
                    };
                    cyclic_out.insert(policy, v);
                }
            }
            Err(e) => {
                say(&format!("  {rate} Hz, fsw {}: skipped: {e}", tuning.name()));
                out.insert(key, json!({"error": e.to_string()}));
            }
        }
    }
    if !cx.json.contains_key("rt1k_jitter_p99_us") {
        cx.put("rt1k_jitter_p99_us", Value::Null);
        cx.put("rt1k_policy", Value::Null);
    }
    cx.put("realtime", Value::Object(out));
    cyclictest_report(cx, cyclic_out);
}

/// [5b] the kernel's own floor: cyclictest at the 1 kHz loop's interval, on the fsw's
/// CPU, one run after each 1 kHz launch: under the class the as-launched run got
/// (`rt1k_policy`, at the fsw's FIFO priority) and under SCHED_OTHER beside the
/// `realtime_policy = "other"` runs. `cyclictest_p99_us` is the former, null when
/// cyclictest is not installed.
pub(super) fn cyclictest_report(cx: &mut Ctx, out: Map<String, Value>) {
    say("\n[5b] the kernel's floor: cyclictest -i1000 -m, one thread on the fsw's CPU, one run after each 1 kHz launch above, as long, at its policy");
    for (policy, v) in &out {
        let f = |k: &str| v.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
        if let Some(why) = v.get("skipped").or_else(|| v.get("error")) {
            say(&format!(
                "  cyclictest {policy:<5}: skipped: {}",
                why.as_str().unwrap_or("?")
            ));
        } else {
            say(&format!(
                "  cyclictest {policy:<5}: lateness p50 {:.0} us, p99 {:.0} us, max {:.0} us ({} wake-ups in {} runs, {} beyond the histogram; beside {})",
                f("p50_us"),
                f("p99_us"),
                f("max_us"),
                f("n"),
                f("runs"),
                f("overflows"),
                v.get("alternated_with").and_then(Value::as_str).unwrap_or("?"),
            ));
        }
    }
    if !cx.json.contains_key("cyclictest_p99_us") {
        cx.put("cyclictest_p99_us", Value::Null);
    }
    cx.put("cyclictest", Value::Object(out));
}
