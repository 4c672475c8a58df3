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
//!    busy-polling and with event waits.
//! 5. Real time: the real binaries at 100 Hz and 1 kHz, fsw wake-up lateness
//!    and overruns from its timing.csv.
//! 6. The scipy baseline (`deploy/bench/scipy_baseline.py`), if python3 and scipy are there.
//!
//! No figure is checked against a target here: a slow machine prints slow numbers.
//! Every child (the peers, the real binaries) is started by the one launcher
//! ([`crate::core::launch`]): own process group, PDEATHSIG, a wall-clock limit.

pub mod floor;
pub mod wire;

use crate::core::error::{Error, FileOp, IoContext, Result};
use crate::core::instance::instance_id_with;
use crate::core::launch::{self, Outcome, Output, Pair, Program, Sched};
use crate::core::programs::{self, Child};
use fsw_core::control::{Controller, GainSet};
use fsw_core::design::{paper_weights, target_equilibrium, TargetRoot};
use fsw_core::linear::linearize_equilibrium;
use fsw_core::lqr::lqr_in_plane;
use interfaces::files::housekeeping::HousekeepingFile;
use interfaces::files::timing::{self, TimingFile};
use interfaces::scenario::{RunMode, Scenario};
use interfaces::ChildArgs;
use interfaces::PlantState;
use serde_json::{json, Map, Value};
use std::hint::black_box;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use wire::{LoopPlant, PeerRole, Rendezvous, TransportKind};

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
        loops, contention, sim speed of the real binaries, real-time jitter at
        100 Hz and 1 kHz, and the scipy baseline. A few minutes; --quick: seconds.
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
    machine(&mut cx);
    let result = (|| {
        in_process(&mut cx)?;
        pairs(&mut cx)?;
        raw_floors(&mut cx);
        contention(&mut cx)?;
        binaries(&mut cx);
        default_run(&mut cx);
        realtime(&mut cx);
        python(&mut cx);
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

fn machine(cx: &mut Ctx) {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let nproc = std::thread::available_parallelism().map_or(0, |n| n.get());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| s.trim().to_string())
        .unwrap_or_default();
    let load = std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default();
    say(&format!(
        "sil bench: {nproc} cpus ({cpu}), kernel {kernel}, load average {load}; quick = {}, lockstep cycles per pair = {}",
        cx.opts.quick, cx.cycles
    ));
    say("  (shared machine: figures are medians of one run, every comparison inside this one run)");
    cx.put(
        "machine",
        json!({"nproc": nproc, "cpu": cpu, "kernel": kernel, "loadavg_at_start": load}),
    );
    cx.put("quick", json!(cx.opts.quick));
    cx.put("lockstep_cycles", json!(cx.cycles));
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

fn in_process(cx: &mut Ctx) -> Result<()> {
    say("\n[1] in process (no IPC)");
    let cfg = fsw_linux::config::controller_config(&cx.far)
        .map_err(|e| Error::failed("the far scenario", e))?;
    let mut ctl = Controller::new(&cfg).map_err(|e| Error::failed("the far controller", e))?;
    let x_bar = ctl.x_bar();
    let mut s = PlantState {
        param_hash: cfg.params.hash(),
        flags: PlantState::FLAG_LOCKSTEP,
        ..PlantState::default()
    };
    s.set_state_array(x_bar);
    let mut k = 0u64;
    let batches = if cx.opts.quick { 50 } else { 300 };
    let step = Dist::of(&batched(batches, 1000, || {
        k += 1;
        s.seq = k;
        s.t_ns = k * cfg.period_ns;
        s.rho_m = x_bar[2] + if k & 1 == 0 { 1e-3 } else { -1e-3 };
        black_box(ctl.step(Some(black_box(&s)), s.t_ns));
    }));
    say(&format!(
        "  controller step (Regulate, batches of 1000): {}",
        step.line("ns")
    ));
    let p = cx.far.formation;
    let design = Dist::of(&batched(if cx.opts.quick { 30 } else { 200 }, 20, || {
        black_box(GainSet::design(black_box(&p), TargetRoot::Far, None)).ok();
    }));
    say(&format!(
        "  gain design (far equilibrium + linearization + CARE, GainSet::design): {}",
        scaled(&design, 1e-3).line("us")
    ));
    let w = paper_weights(TargetRoot::Far);
    let eq =
        target_equilibrium(&p, TargetRoot::Far).map_err(|e| Error::failed("far equilibrium", e))?;
    let lin = linearize_equilibrium(&p, &eq).map_err(|e| Error::failed("linearization", e))?;
    let care = Dist::of(&batched(if cx.opts.quick { 30 } else { 200 }, 50, || {
        black_box(lqr_in_plane(black_box(&lin), black_box(&w))).ok();
    }));
    say(&format!(
        "  CARE + K alone (lqr_in_plane, 4 in-plane states): {}",
        scaled(&care, 1e-3).line("us")
    ));
    // One plant period from the initial state, and the whole loop with no IPC.
    let base = LoopPlant::new(&cx.far)?;
    let mut lp = base.clone();
    let mu_bar = cx.far.formation.mu_bar_am2;
    let plant_period = Dist::of(
        &(0..if cx.opts.quick { 100 } else { 1000 })
            .map(|_| {
                let mut p = base.clone();
                let t = Instant::now();
                let r = p.advance_only(mu_bar);
                let ns = t.elapsed().as_nanos() as f64;
                r.map(|_| ns)
            })
            .collect::<Result<Vec<_>, _>>()?,
    );
    say(&format!(
        "  plant period (advance_to over 1/rate_hz = 0.1 s, ideal coil, far start): {}",
        scaled(&plant_period, 1e-3).line("us")
    ));
    let mut ctl = Controller::new(&cfg).map_err(|e| Error::failed("", e))?;
    let t = Instant::now();
    for k in 0..cx.cycles {
        lp.in_process_cycle(&mut ctl, k)?;
    }
    let loop_s = t.elapsed().as_secs_f64();
    let sim_s = cx.cycles as f64 / cx.far.control.rate_hz;
    say(&format!(
        "  closed loop in one process, {} cycles ({sim_s} s of flight): {loop_s:.4} s, {:.0} x real time; final rho = {:.9} m",
        cx.cycles,
        sim_s / loop_s,
        lp.rho_m()
    ));
    cx.put("step_ns", step.json());
    cx.put("step_ns_median", json!(step.p50));
    cx.put("design_us", scaled(&design, 1e-3).json());
    cx.put("design_us_median", json!(design.p50 / 1e3));
    cx.put("care_us_median", json!(care.p50 / 1e3));
    cx.put("plant_period_us", scaled(&plant_period, 1e-3).json());
    cx.put("in_process_loop_s", json!(loop_s));
    cx.put("in_process_rho_final_m", json!(lp.rho_m()));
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

/// The result of one pair run.
struct PairRun {
    /// Per-cycle wall time after warm-up, in ns.
    cycle_ns: Dist,
    /// Wall time of every cycle, in seconds.
    total_s: f64,
}

/// Runs one pair: this process as plant, a `sil __bench-peer` as fsw.
fn run_pair(
    dir: &Path,
    far: &Scenario,
    far_path: &Path,
    kind: TransportKind,
    role: PeerRole,
    cycles: u64,
) -> Result<PairRun> {
    let (binding, rv) = wire::bind_plant(kind, dir)?;
    let exe = std::env::current_exe().map_err(|e| Error::failed("cannot find sil itself", e))?;
    let peer = Program::new("sil __bench-peer", exe)
        .arg("__bench-peer")
        .args(["--transport", kind.name(), "--role", role.name()])
        .arg("--addr")
        .arg(rv.arg())
        .arg("--scenario")
        .arg(far_path)
        .env("RUST_LOG", "warn")
        .stderr(Output::Inherit);
    let mut child =
        launch::spawn(&peer).map_err(|e| Error::failed("cannot start the bench peer", e))?;
    let r: Result<PairRun> = (|| {
        let mut end = wire::accept_plant(binding)?;
        let mut lp = LoopPlant::new(far)?;
        let mut times = Vec::with_capacity(cycles as usize);
        let t_all = Instant::now();
        match role {
            PeerRole::Loop => {
                for k in 0..cycles {
                    let t = Instant::now();
                    lp.cycle(&mut end, k)?;
                    times.push(t.elapsed().as_nanos() as f64);
                }
            }
            PeerRole::Ping => {
                let mut s = lp.ping_state();
                for k in 0..cycles {
                    let t = Instant::now();
                    lp.ping(&mut end, k, &mut s)?;
                    times.push(t.elapsed().as_nanos() as f64);
                }
            }
        }
        let total_s = t_all.elapsed().as_secs_f64();
        lp.finish(&mut end, cycles);
        let warm = (cycles as usize / 100).clamp(1, 100);
        Ok(PairRun {
            cycle_ns: Dist::of(&times[warm.min(times.len())..]),
            total_s,
        })
    })();
    // The peer leaves by itself after the last cycle; one that does not is stopped.
    if child.wait_for(Duration::from_secs(3)).is_none() {
        child.kill();
    }
    if let Rendezvous::Path(p) = &rv {
        let _ = std::fs::remove_file(p);
    }
    r.map_err(|e| e.within(format!("{} {}", kind.name(), role.name())))
}

fn pairs(cx: &mut Ctx) -> Result<()> {
    say(&format!(
        "\n[2] two processes, far scenario at {} Hz, {} cycles each (plant = this process, fsw = `sil __bench-peer`)",
        cx.far.control.rate_hz, cx.cycles
    ));
    let mut floors = Map::new();
    let mut loops = Map::new();
    let mut res = Vec::new();
    for kind in TransportKind::ALL {
        let floor = run_pair(
            &cx.dir,
            &cx.far,
            &cx.far_path,
            kind,
            PeerRole::Ping,
            cx.cycles,
        )?;
        let lp = run_pair(
            &cx.dir,
            &cx.far,
            &cx.far_path,
            kind,
            PeerRole::Loop,
            cx.cycles,
        )?;
        say(&format!(
            "  {:<15} floor (bare round trip): {}",
            kind.name(),
            scaled(&floor.cycle_ns, 1e-3).line("us")
        ));
        say(&format!(
            "  {:<15} lockstep cycle         : {}; whole loop {:.4} s",
            kind.name(),
            scaled(&lp.cycle_ns, 1e-3).line("us"),
            lp.total_s
        ));
        floors.insert(
            kind.name().into(),
            json!({"ns": floor.cycle_ns.json(), "total_s": floor.total_s}),
        );
        loops.insert(
            kind.name().into(),
            json!({"ns": lp.cycle_ns.json(), "loop_s": lp.total_s,
                   "sim_speed_x": cx.cycles as f64 / cx.far.control.rate_hz / lp.total_s}),
        );
        res.push((kind, floor, lp));
    }
    let get = |k: TransportKind| res.iter().find(|r| r.0 == k).map(|r| (&r.1, &r.2));
    let (iox_floor, iox_loop) =
        get(TransportKind::IoxBusy).ok_or_else(|| Error::failed("", "no iceoryx2 result"))?;
    let (_, uds_loop) =
        get(TransportKind::UdsBlocking).ok_or_else(|| Error::failed("", "no socket result"))?;
    let (_, ev_loop) =
        get(TransportKind::IoxEvent).ok_or_else(|| Error::failed("", "no event result"))?;
    let (_, spin_loop) =
        get(TransportKind::UdsSpin).ok_or_else(|| Error::failed("", "no spin result"))?;
    let cycle = iox_loop.cycle_ns.p50;
    let floor = iox_floor.cycle_ns.p50;
    let sock = uds_loop.cycle_ns.p50;
    say(&format!(
        "  => cycle/floor = {:.2} (target <= 2); blocking-socket/iceoryx2-busy = {:.2} (target >= 5); iceoryx2-event/busy = {:.2}; socket-busy-poll/iceoryx2-busy = {:.2}",
        cycle / floor,
        sock / cycle,
        ev_loop.cycle_ns.p50 / cycle,
        spin_loop.cycle_ns.p50 / cycle
    ));
    say(&format!(
        "  => far scenario loop over iceoryx2 busy-poll: {:.4} s of loop time for {} s of flight (target < 0.2 s for 3000 s)",
        iox_loop.total_s,
        cx.cycles as f64 / cx.far.control.rate_hz
    ));
    cx.put("floor", Value::Object(floors));
    cx.put("lockstep", Value::Object(loops));
    cx.put("cycle_ns_median", json!(cycle));
    cx.put("cycle_ns_p99", json!(iox_loop.cycle_ns.p99));
    cx.put("floor_ns_median", json!(floor));
    cx.put("floor_ns_p99", json!(iox_floor.cycle_ns.p99));
    cx.put("socket_cycle_ns_median", json!(sock));
    cx.put("socket_cycle_ns_p99", json!(uds_loop.cycle_ns.p99));
    cx.put("event_cycle_ns_median", json!(ev_loop.cycle_ns.p50));
    cx.put("cycle_over_floor", json!(cycle / floor));
    cx.put("socket_over_cycle", json!(sock / cycle));
    cx.put("bench_loop_s_iceoryx2_busy", json!(iox_loop.total_s));
    Ok(())
}

/// Two pairs at once (4 processes on this machine's cores): total wall time.
fn contention(cx: &mut Ctx) -> Result<()> {
    let n = (cx.cycles / 3).max(20);
    say(&format!(
        "\n[3] contention: two lockstep pairs at once ({n} cycles each), as a parallel campaign runs them"
    ));
    let mut out = Map::new();
    for kind in [
        TransportKind::IoxBusy,
        TransportKind::IoxEvent,
        TransportKind::IoxHybrid,
    ] {
        let t = Instant::now();
        let results: Vec<Result<PairRun>> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..2)
                .map(|_| {
                    s.spawn(|| run_pair(&cx.dir, &cx.far, &cx.far_path, kind, PeerRole::Loop, n))
                })
                .collect();
            hs.into_iter()
                .map(|h| {
                    h.join()
                        .unwrap_or_else(|_| Err(Error::failed("", "pair thread panicked")))
                })
                .collect()
        });
        let wall = t.elapsed().as_secs_f64();
        let mut medians = Vec::new();
        for r in results {
            medians.push(r?.cycle_ns.p50);
        }
        say(&format!(
            "  {:<15} both pairs done in {wall:.3} s; median cycles {:.1} us and {:.1} us",
            kind.name(),
            medians[0] / 1e3,
            medians[1] / 1e3
        ));
        out.insert(
            kind.name().into(),
            json!({"wall_s": wall, "cycle_ns_median": medians}),
        );
    }
    cx.put("contention_two_pairs", Value::Object(out));
    Ok(())
}

/// A scenario derived from the far one, as TOML text.
fn variant(edit: impl FnOnce(&mut toml::Table)) -> Result<String> {
    let mut t: toml::Table = FAR_SCENARIO.parse().map_err(|e| Error::failed("", e))?;
    edit(&mut t);
    toml::to_string(&t).map_err(|e| Error::failed("", e))
}

fn section<'a>(t: &'a mut toml::Table, name: &str) -> &'a mut toml::Table {
    t.entry(name.to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
        .expect("scenario sections are tables")
}

/// What one run of the real binaries left.
struct BinRun {
    wall_s: f64,
    /// (wait_or_late_ns, cycle_ns) per fsw cycle.
    rows: Vec<(f64, f64)>,
    hk: HousekeepingFile,
}

/// What the bench changes in the fsw child's scheduling before it starts (real-time variants).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FswTuning {
    /// As the launcher starts it.
    AsLaunched,
    /// `prctl(PR_SET_TIMERSLACK, 1)`: no 50 us default timer slack on its clock_nanosleep.
    TimerSlack1ns,
    /// SCHED_FIFO priority 10 (implies no timer slack), if the machine allows it.
    Fifo,
    /// As launched, with the scenario's `realtime_policy = "other"` (the SCHED_OTHER
    /// row to hold against cyclictest under SCHED_OTHER).
    PolicyOther,
}

impl FswTuning {
    fn name(self) -> &'static str {
        match self {
            FswTuning::AsLaunched => "as launched",
            FswTuning::TimerSlack1ns => "timer slack 1 ns",
            FswTuning::Fifo => "SCHED_FIFO 10",
            FswTuning::PolicyOther => "realtime_policy = \"other\"",
        }
    }

    fn sched(self) -> Sched {
        match self {
            FswTuning::AsLaunched | FswTuning::PolicyOther => Sched::AsLaunched,
            FswTuning::TimerSlack1ns => Sched::TimerSlack1ns,
            FswTuning::Fifo => Sched::Fifo(10),
        }
    }
}

fn run_binaries(cx: &Ctx, name: &str, toml_text: &str, wait: &str) -> Result<BinRun> {
    run_binaries_tuned(cx, name, toml_text, wait, FswTuning::AsLaunched)
}

fn run_binaries_tuned(
    cx: &Ctx,
    name: &str,
    toml_text: &str,
    wait: &str,
    tuning: FswTuning,
) -> Result<BinRun> {
    let plant_exe = programs::find(Child::PlantSim)?;
    let fsw_exe = programs::find(Child::Fsw)?;
    let dir = cx.dir.join(name);
    std::fs::create_dir_all(&dir).at(&dir, FileOp::Create)?;
    let sc = dir.join("scenario.toml");
    std::fs::write(&sc, toml_text).at(&sc, FileOp::Write)?;
    let parsed = Scenario::from_toml_str(toml_text, name)?;
    let args = ChildArgs::new(&sc, instance_id_with("bench"), &dir);
    let child = |which: Child, exe: &Path| {
        let log = dir.join(format!("{}.log", which.name()));
        Program::child(which, exe, &args)
            .stdout(Output::Null)
            .stderr(Output::Log(log))
            .env("FLUXPIN_WAIT", wait)
            .env("RUST_LOG", "warn")
    };
    let mut pair = Pair::new(
        child(Child::PlantSim, &plant_exe),
        child(Child::Fsw, &fsw_exe).sched(tuning.sched()),
    );
    pair.timeout = Some(Duration::from_secs_f64(
        parsed.run.duration_s.min(600.0) + 60.0,
    ));
    // Fine polling in lockstep, where the pair's wall time is one of the figures; in
    // real time the launcher's own, as `sil run` launches it (a bench process awake
    // every 0.5 ms is load the 1 kHz run would not have).
    if parsed.run.mode == RunMode::Lockstep {
        pair.poll = Duration::from_micros(500);
    }
    pair.interruptible = false;
    let rec = launch::run_pair(&pair);
    let wall_s = rec.wall_s;
    match &rec.outcome {
        Outcome::Completed if rec.fsw_exit == Some(0) => {}
        Outcome::Timeout { after_s } => {
            return Err(Error::failed(
                name,
                format!("the binaries did not finish within {after_s} s"),
            ))
        }
        Outcome::SpawnFailed {
            name: who, error, ..
        } => return Err(Error::failed(format!("cannot start {who}"), error)),
        o => {
            let who = match o {
                Outcome::Died { name, .. } => name.as_str(),
                _ => "fsw",
            };
            return Err(Error::failed(
                name,
                format!(
                    "{who} ended with {:?} (plant-sim {:?}, fsw {:?}); see {}",
                    o,
                    rec.plant_exit,
                    rec.fsw_exit,
                    dir.join(format!("{who}.log")).display()
                ),
            ));
        }
    }
    let rows = TimingFile::read(&dir.join(timing::FILE_NAME))?
        .cycles
        .iter()
        .map(|r| (r.wait_or_late_ns as f64, r.cycle_ns as f64))
        .collect();
    let hk = HousekeepingFile::read(&dir)?;
    Ok(BinRun { wall_s, rows, hk })
}

fn binaries(cx: &mut Ctx) {
    let sim_s = cx.cycles as f64 / cx.far.control.rate_hz;
    say(&format!(
        "\n[4] the real plant-sim + fsw binaries, far scenario, {sim_s} s of flight at {} Hz (telemetry, housekeeping and all)",
        cx.far.control.rate_hz
    ));
    let text = match variant(|t| {
        section(t, "run").insert("duration_s".into(), toml::Value::Float(sim_s));
    }) {
        Ok(t) => t,
        Err(e) => {
            say(&format!("  skipped: {e}"));
            return;
        }
    };
    let mut out = Map::new();
    for wait in ["hybrid", "busy", "event"] {
        match run_binaries(cx, &format!("sim-{wait}"), &text, wait) {
            Ok(r) => {
                // Loop time: every fsw cycle (wait + work), less the first wait (start-up).
                let loop_s = r.rows.iter().map(|(w, c)| w + c).sum::<f64>() * 1e-9
                    - r.rows.first().map_or(0.0, |(w, _)| w * 1e-9);
                let per: Vec<f64> = r.rows.iter().skip(1).map(|(w, c)| w + c).collect();
                let d = Dist::of(&per);
                say(&format!(
                    "  FLUXPIN_WAIT={wait:<5}: loop {loop_s:.4} s => sim_speed_x {:.0} (start-up excluded); {:.3} s wall incl. start-up => {:.0} x; cycle {}",
                    sim_s / loop_s,
                    r.wall_s,
                    sim_s / r.wall_s,
                    scaled(&d, 1e-3).line("us")
                ));
                out.insert(
                    wait.into(),
                    json!({"loop_s": loop_s, "wall_s": r.wall_s,
                           "sim_speed_x": sim_s / loop_s,
                           "sim_speed_incl_startup_x": sim_s / r.wall_s,
                           "cycle_ns": d.json()}),
                );
                if wait == "busy" {
                    cx.put("sim_speed_x", json!(sim_s / loop_s));
                    cx.put("sim_speed_incl_startup_x", json!(sim_s / r.wall_s));
                    cx.put("sil_loop_s", json!(loop_s));
                }
                if wait == "hybrid" {
                    cx.put("sim_speed_default_x", json!(sim_s / loop_s));
                }
            }
            Err(e) => {
                say(&format!("  FLUXPIN_WAIT={wait}: skipped: {e}"));
                out.insert(wait.into(), json!({"error": e.to_string()}));
            }
        }
    }
    if !cx.json.contains_key("sim_speed_x") {
        cx.put("sim_speed_x", Value::Null);
    }
    cx.put("sil_binaries", Value::Object(out));
}

/// Launches of the real binaries at one rate and tuning, pooled, and the cyclictest
/// runs alternated with them.
struct RtRounds {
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
fn rt_rounds(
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

fn realtime(cx: &mut Ctx) {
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
fn cyclictest_report(cx: &mut Ctx, out: Map<String, Value>) {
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

/// [2b] the transport's own floors beside the pair's: raw iceoryx2 ports and one atomic,
/// two threads busy-polling.
fn raw_floors(cx: &mut Ctx) {
    let n = (cx.cycles as usize).clamp(1000, 30_000);
    say(&format!(
        "\n[2b] raw floors, {n} round trips between two threads busy-polling"
    ));
    match floor::raw_iceoryx2_pingpong(n) {
        Ok(v) => {
            let d = Dist::of(&v);
            say(&format!(
                "  iceoryx2 ports, no events (PlantState out, DipoleCommand back): {}",
                scaled(&d, 1e-3).line("us")
            ));
            cx.put("iceoryx2_raw_pingpong_ns_median", json!(d.p50));
            cx.put("iceoryx2_raw_pingpong_ns", d.json());
        }
        Err(e) => {
            say(&format!("  iceoryx2 raw ping-pong: skipped: {e}"));
            cx.put("iceoryx2_raw_pingpong_ns_median", Value::Null);
        }
    }
    match floor::atomic_pingpong(n.max(10_000)) {
        Ok(v) => {
            let d = Dist::of(&v);
            say(&format!(
                "  one atomic (the cache line's round trip):                     {}",
                scaled(&d, 1e-3).line("us")
            ));
            cx.put("atomic_pingpong_ns_median", json!(d.p50));
        }
        Err(e) => {
            say(&format!("  atomic ping-pong: skipped: {e}"));
            cx.put("atomic_pingpong_ns_median", Value::Null);
        }
    }
}

/// [4b] the README's main job as `sil run` runs it: `sil run far-controlled.toml`, the
/// whole command (start-up, both processes, summary and plots), with the default wait.
/// `default_run_speed_x` = 3000 s of flight / the median wall time.
fn default_run(cx: &mut Ctx) {
    let runs = if cx.opts.quick { 3 } else { 5 };
    let sim_s = cx.far.run.duration_s;
    say(&format!(
        "\n[4b] the README's main job: `sil run far-controlled.toml` ({sim_s} s of flight), the whole command, FLUXPIN_WAIT unset, {runs} runs"
    ));
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => {
            say(&format!("  skipped: {e}"));
            cx.put("default_run_speed_x", Value::Null);
            return;
        }
    };
    let mut walls = Vec::new();
    for i in 0..runs {
        let out = cx.dir.join(format!("default-run-{i}"));
        let p = Program::new("sil", &exe)
            .arg("run")
            .arg(&cx.far_path)
            .arg("--out")
            .arg(&out)
            .env_remove("FLUXPIN_WAIT")
            .stdout(Output::Null)
            .stderr(Output::Null);
        let t0 = Instant::now();
        let status = match launch::spawn(&p) {
            Ok(mut c) => {
                let st = c.wait_for(Duration::from_secs(120));
                let st = st.unwrap_or_else(|| c.kill());
                c.reap();
                st
            }
            Err(e) => {
                say(&format!("  skipped: cannot start sil: {e}"));
                break;
            }
        };
        let wall = t0.elapsed().as_secs_f64();
        if !status.success() {
            say(&format!("  run {i}: sil run failed ({status})"));
            break;
        }
        walls.push(wall);
    }
    if walls.is_empty() {
        cx.put("default_run_speed_x", Value::Null);
        return;
    }
    let d = Dist::of(&walls);
    say(&format!(
        "  wall {}; default_run_speed_x = {:.0} (median)",
        d.line("s"),
        sim_s / d.p50
    ));
    cx.put("default_run_speed_x", json!(sim_s / d.p50));
    cx.put("default_run_wall_s", d.json());
}

/// `deploy/bench/scipy_baseline.py`, next to the sources this binary was built from, or under the cwd.
fn script_path() -> Option<PathBuf> {
    [
        Path::new(env!("CARGO_MANIFEST_DIR")).join("bench/scipy_baseline.py"),
        PathBuf::from("deploy/bench/scipy_baseline.py"),
    ]
    .into_iter()
    .find(|p| p.is_file())
}

fn python(cx: &mut Ctx) {
    say("\n[6] outside baseline: scipy (deploy/bench/scipy_baseline.py)");
    if !cx.opts.python {
        say("  skipped (--no-python)");
        cx.put("scipy", json!({"skipped": "--no-python"}));
        return;
    }
    let Some(script) = script_path() else {
        say("  skipped: deploy/bench/scipy_baseline.py not found");
        cx.put("scipy", json!({"skipped": "script not found"}));
        return;
    };
    let design_exe = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(|d| d.join("fsw-design")))
        .filter(|p| p.is_file());
    let mut cmd = Command::new("python3");
    cmd.arg(&script).arg("--scenario").arg(&cx.far_path);
    if let Some(d) = &design_exe {
        cmd.arg("--fsw-design").arg(d);
    }
    for (flag, key) in [
        ("--rust-design-us", "design_us_median"),
        ("--rust-care-us", "care_us_median"),
        ("--rust-loop-s", "in_process_loop_s"),
    ] {
        if let Some(v) = cx.json.get(key).and_then(Value::as_f64) {
            cmd.arg(flag).arg(v.to_string());
        }
    }
    cmd.arg("--cycles").arg(cx.cycles.to_string());
    if cx.opts.quick {
        cmd.arg("--quick");
    }
    match cmd.stdin(Stdio::null()).stderr(Stdio::inherit()).output() {
        Ok(o) => {
            let text = String::from_utf8_lossy(&o.stdout);
            for l in text.lines() {
                say(&format!("  | {l}"));
            }
            let last = text
                .lines()
                .last()
                .and_then(|l| serde_json::from_str::<Value>(l).ok());
            cx.put(
                "scipy",
                last.unwrap_or(json!({"skipped": "no JSON from the script"})),
            );
        }
        Err(e) => {
            say(&format!("  skipped: cannot run python3: {e}"));
            cx.put("scipy", json!({"skipped": format!("python3: {e}")}));
        }
    }
}

fn summary(cx: &mut Ctx) {
    let f = |k: &str| cx.json.get(k).and_then(Value::as_f64);
    say("\nsummary (targets of issues 6 and 13; met or not, as measured in this run):");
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
