//! `sil bench`: the process-level figures, all in one run, against each other.
//!
//! Sections, in order (each prints its lines; the LAST line of stdout is one
//! JSON object with every figure):
//! 1. In process: `Controller::step`, the gain design, one plant period, and the
//!    closed loop of the far scenario with no IPC at all.
//! 2. Lockstep pairs (this process = plant, a child `sil __bench-peer` = fsw,
//!    see [`wire`]) over every transport, and the bare
//!    round trip of the same messages over each (the floor).
//! 3. Contention: two pairs at once, busy-polling against event waits (what a
//!    parallel campaign on 2 cores sees).
//! 4. The real `plant-sim` and `fsw` binaries on the far scenario (sim_speed_x),
//!    busy-polling and with event waits; 4b the whole `sil run`; 4c the whole `sil run`
//!    on the frozen-image truth beside the default model (`sim_speed_frozen_image_x`);
//!    4d the whole `sil replay --no-plot` of the far scenario's flight log beside
//!    `sil --version` (`replay_speed_x`, `replay_wall_ms`).
//! 5. Real time: the real binaries at 100 Hz and 1 kHz, fsw wake-up lateness
//!    and overruns from its timing.csv.
//! 6. The scipy baseline (`deploy/bench/scipy_baseline.py`), if python3 and scipy are there.
//!
//! One file per section: `machine.rs` (the host, first), `in_process.rs` (1), `pairs.rs`
//! (2, 3), `floors.rs` (2b), `binaries.rs` (4), `default_run.rs` (4b), `frozen_image.rs`
//! (4c), `replay.rs` (4d), `realtime.rs` (5, 5b), `python.rs` (6); this file holds the
//! options, the order and the summary.
//!
//! No figure is checked against a target here: a slow machine prints slow numbers.
//! Every child (the peers, the real binaries) is started by the one launcher
//! ([`crate::launcher::launch`]): own process group, PDEATHSIG, a wall-clock limit.

pub mod floor;
pub mod wire;

mod binaries;
mod default_run;
mod floors;
mod frozen_image;
mod in_process;
mod machine;
mod pairs;
mod python;
mod realtime;
mod replay;

use crate::launcher::error::{Error, FileOp, IoContext, Result};
use crate::launcher::instance::instance_id_with;
use interfaces::scenario::Scenario;
use serde_json::{json, Map, Value};
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

/// The far scenario the figures are for (shipped in deploy/scenarios).
const FAR_SCENARIO: &str = include_str!("../../scenarios/far-controlled.toml");

/// Options of `sil bench`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BenchOpts {
    /// Short real-time runs (a few seconds) and fewer samples: a smoke run.
    pub quick: bool,
    /// Lockstep cycles per pair (default: the far scenario's 30 000).
    pub cycles: Option<u64>,
    /// Milliseconds per real-time run (default 60 s, 3 s with `--quick`).
    pub rt_ms: Option<u64>,
    /// Run the scipy baseline script.
    pub python: bool,
    /// Keep the bench's files here (default: a temporary directory, removed).
    pub out: Option<PathBuf>,
}

/// The first line of [`USAGE`].
const USAGE_LINE: &str =
    "usage: sil bench [--quick] [--cycles N] [--rt-seconds S] [--no-python] [--out DIR]";

/// Usage of `sil bench`.
pub const USAGE: &str = "\
sil bench [--quick] [--cycles N] [--rt-seconds S] [--no-python] [--out DIR]
        Benchmarks: controller step, gain design, lockstep cycle over iceoryx2
        (busy-poll and event) against its ping-pong floor and Unix/UDP socket
        loops, contention, sim speed of the real binaries, the replay of a
        flight log, real-time jitter at 100 Hz and 1 kHz, and the scipy
        baseline. A few minutes; --quick: seconds.
        The last line of output is one JSON object with every figure.
";

/// Parses the options after `bench`.
pub fn parse_opts(rest: &[String]) -> Result<BenchOpts> {
    let mut o = BenchOpts {
        quick: false,
        cycles: None,
        rt_ms: None,
        python: true,
        out: None,
    };
    let mut it = rest.iter();
    while let Some(a) = it.next() {
        let mut val = |name: &str| {
            it.next()
                .cloned()
                .ok_or_else(|| Error::missing("bench", format!("the value of {name}"), USAGE_LINE))
        };
        match a.as_str() {
            "--quick" => o.quick = true,
            "--no-python" => o.python = false,
            "--cycles" => {
                let v = val("--cycles")?;
                let n: u64 = v
                    .parse()
                    .ok()
                    .filter(|n| (20..=10_000_000).contains(n))
                    .ok_or_else(|| {
                        Error::value("bench", "--cycles", &v, "a whole number in 20 ..= 10000000")
                    })?;
                o.cycles = Some(n);
            }
            "--rt-seconds" => {
                let v = val("--rt-seconds")?;
                let s: f64 = v
                    .parse()
                    .ok()
                    .filter(|s| (0.1..=3600.0).contains(s))
                    .ok_or_else(|| {
                        Error::value("bench", "--rt-seconds", &v, "a number in 0.1 ..= 3600")
                    })?;
                o.rt_ms = Some((s * 1e3).round() as u64);
            }
            "--out" | "-o" => o.out = Some(PathBuf::from(val("--out")?)),
            s => {
                return Err(Error::unknown(
                    "bench",
                    format!("option `{s}`"),
                    "--quick, --cycles, --rt-seconds, --no-python, --out; try `sil help bench`",
                ))
            }
        }
    }
    Ok(o)
}

/// Order statistics of a sample, in its units.
#[derive(Debug, Clone, Copy, Default)]
pub struct Dist {
    /// Sample size.
    pub n: usize,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Maximum.
    pub max: f64,
    /// Minimum.
    pub min: f64,
    /// Mean.
    pub mean: f64,
}

impl Dist {
    /// The statistics of `v` (nearest-rank percentiles; all 0 when empty).
    pub fn of(v: &[f64]) -> Self {
        if v.is_empty() {
            return Self::default();
        }
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let at = |q: f64| s[((s.len() - 1) as f64 * q).round() as usize];
        Self {
            n: s.len(),
            p50: at(0.5),
            p99: at(0.99),
            p999: at(0.999),
            max: s[s.len() - 1],
            min: s[0],
            mean: s.iter().sum::<f64>() / s.len() as f64,
        }
    }

    fn json(&self) -> Value {
        json!({"n": self.n, "p50": self.p50, "p99": self.p99, "p999": self.p999,
               "max": self.max, "min": self.min, "mean": self.mean})
    }

    fn line(&self, unit: &str) -> String {
        format!(
            "median {:.3} {unit}, p99 {:.3}, p99.9 {:.3}, max {:.3}, mean {:.3} (n = {})",
            self.p50, self.p99, self.p999, self.max, self.mean, self.n
        )
    }
}

struct Ctx {
    opts: BenchOpts,
    dir: PathBuf,
    keep_dir: bool,
    far: Scenario,
    far_path: PathBuf,
    cycles: u64,
    json: Map<String, Value>,
}

impl Ctx {
    fn put(&mut self, key: &str, v: Value) {
        self.json.insert(key.to_string(), v);
    }
}

/// Runs `sil bench`; returns the exit code.
pub fn main_with_opts(opts: &BenchOpts) -> i32 {
    match bench(opts) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("sil bench: {e}");
            crate::EXIT_FAILED
        }
    }
}

/// Why a timed `sil` command gave no figure.
enum SilFailed {
    /// It could not be started.
    Spawn(String),
    /// It exited unsuccessfully (or was killed after its limit).
    Exit(std::process::ExitStatus),
}

/// `sil ARGS` from `exe`, the whole command from spawn to reap, killed after `limit`:
/// its wall time in s. The launcher polls the child every 2 ms, so a figure is late by
/// at most that much (on both sides of an alternation).
fn sil_wall_s(
    exe: &std::path::Path,
    args: &[&std::ffi::OsStr],
    limit: std::time::Duration,
) -> std::result::Result<f64, SilFailed> {
    use crate::launcher::launch::{self, Output, Program};
    let p = Program::new("sil", exe)
        .args(args.iter().copied())
        .env_remove("FLUXPIN_WAIT")
        .stdout(Output::Null)
        .stderr(Output::Null);
    let t0 = Instant::now();
    let mut c = launch::spawn(&p).map_err(|e| SilFailed::Spawn(e.to_string()))?;
    let st = c.wait_for(limit).unwrap_or_else(|| c.kill());
    c.reap();
    let wall = t0.elapsed().as_secs_f64();
    if st.success() {
        Ok(wall)
    } else {
        Err(SilFailed::Exit(st))
    }
}

fn say(s: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{s}");
    let _ = out.flush();
}

fn bench(opts: &BenchOpts) -> Result<()> {
    let (dir, keep_dir) = match &opts.out {
        Some(d) => (d.clone(), true),
        None => (
            std::env::temp_dir().join(instance_id_with("sil-bench")),
            false,
        ),
    };
    std::fs::create_dir_all(&dir).at(&dir, FileOp::Create)?;
    let far_path = dir.join("far-controlled.toml");
    std::fs::write(&far_path, FAR_SCENARIO).at(&far_path, FileOp::Write)?;
    let far = Scenario::from_toml_str(FAR_SCENARIO, "far-controlled.toml")?;
    let full = (far.run.duration_s * far.control.rate_hz).round() as u64;
    let cycles = opts.cycles.unwrap_or(full);
    let mut cx = Ctx {
        opts: opts.clone(),
        dir: dir.clone(),
        keep_dir,
        far,
        far_path,
        cycles,
        json: Map::new(),
    };
    machine::machine(&mut cx);
    let result = (|| {
        in_process::in_process(&mut cx)?;
        pairs::pairs(&mut cx)?;
        floors::raw_floors(&mut cx);
        pairs::contention(&mut cx)?;
        binaries::binaries(&mut cx);
        default_run::default_run(&mut cx);
        frozen_image::frozen_image(&mut cx);
        replay::replay(&mut cx);
        realtime::realtime(&mut cx);
        python::python(&mut cx);
        Ok::<(), Error>(())
    })();
    if !cx.keep_dir {
        let _ = std::fs::remove_dir_all(&cx.dir);
    }
    result?;
    summary(&mut cx);
    say(&Value::Object(cx.json.clone()).to_string());
    Ok(())
}

fn scaled(d: &Dist, f: f64) -> Dist {
    Dist {
        n: d.n,
        p50: d.p50 * f,
        p99: d.p99 * f,
        p999: d.p999 * f,
        max: d.max * f,
        min: d.min * f,
        mean: d.mean * f,
    }
}

fn summary(cx: &mut Ctx) {
    let f = |k: &str| cx.json.get(k).and_then(Value::as_f64);
    say("\nsummary (the targets; met or not, as measured in this run):");
    let line = |what: &str, v: Option<f64>, ok: fn(f64) -> bool, shown: String| {
        let verdict = match v {
            Some(v) if ok(v) => "met",
            Some(_) => "MISSED",
            None => "not measured",
        };
        say(&format!("  {what:<52} {shown:<28} {verdict}"));
    };
    let cf = f("cycle_over_floor");
    line(
        "lockstep cycle <= 2 x iceoryx2 floor",
        cf,
        |v| v <= 2.0,
        format!("{:.2} x", cf.unwrap_or(f64::NAN)),
    );
    let sc = f("socket_over_cycle");
    line(
        "blocking-socket loop >= 5 x slower than iceoryx2",
        sc,
        |v| v >= 5.0,
        format!("{:.2} x", sc.unwrap_or(f64::NAN)),
    );
    let full = (cx.far.run.duration_s * cx.far.control.rate_hz).round() as u64;
    let loop_s = f("sil_loop_s").map(|s| s * full as f64 / cx.cycles as f64);
    line(
        "3000 s far scenario < 0.2 s loop time (sil binaries)",
        loop_s,
        |v| v < 0.2,
        format!("{:.3} s", loop_s.unwrap_or(f64::NAN)),
    );
    let st = f("step_ns_median");
    line(
        "controller step <= 100 ns",
        st,
        |v| v <= 100.0,
        format!("{:.1} ns", st.unwrap_or(f64::NAN)),
    );
    let ratio = cx
        .json
        .get("scipy")
        .and_then(|s| s.get("care_over_rust_design"))
        .and_then(Value::as_f64);
    line(
        "gain design >= 20 x faster than scipy's CARE",
        ratio,
        |v| v >= 20.0,
        format!("{:.1} x", ratio.unwrap_or(f64::NAN)),
    );
    let j = f("rt1k_jitter_p99_us");
    line(
        "1 kHz p99 jitter <= 50 us",
        j,
        |v| v <= 50.0,
        format!("{:.1} us", j.unwrap_or(f64::NAN)),
    );
    let dr = f("default_run_speed_x");
    line(
        "sil run far-controlled (default wait) >= 10 000 x",
        dr,
        |v| v >= 10_000.0,
        format!("{:.0} x", dr.unwrap_or(f64::NAN)),
    );
    let rw = f("replay_wall_ms");
    line(
        "sil replay far-controlled --no-plot <= 100 ms",
        rw,
        |v| v <= 100.0,
        format!("{:.1} ms", rw.unwrap_or(f64::NAN)),
    );
    let hb = match (f("sim_speed_default_x"), f("sim_speed_x")) {
        (Some(h), Some(b)) if b > 0.0 => Some(h / b),
        _ => None,
    };
    line(
        "default wait >= 0.8 x busy (sil binaries, same run)",
        hb,
        |v| v >= 0.8,
        format!("{:.2} x", hb.unwrap_or(f64::NAN)),
    );
    let cy = match (f("rt1k_jitter_p99_us"), f("cyclictest_p99_us")) {
        (Some(a), Some(b)) if b > 0.0 => Some(a / b),
        _ => None,
    };
    line(
        "1 kHz p99 <= 1.5 x cyclictest p99 (same policy)",
        cy,
        |v| v <= 1.5,
        format!("{:.2} x", cy.unwrap_or(f64::NAN)),
    );
}

/// Times `f` in `batches` batches of `per` calls; the per-call figure of each batch, in ns.
fn batched(batches: usize, per: u32, mut f: impl FnMut()) -> Vec<f64> {
    for _ in 0..per {
        f();
    }
    (0..batches)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..per {
                f();
            }
            t.elapsed().as_nanos() as f64 / f64::from(per)
        })
        .collect()
}
