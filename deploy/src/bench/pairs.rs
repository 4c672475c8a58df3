//! [2] and [3]: plant and fsw as two processes over each transport (socket, iceoryx2 waits), one
//! pair and two at once.

use crate::launcher::error::{Error, Result};
use crate::launcher::launch::{self, Output, Program};
use interfaces::scenario::Scenario;
use serde_json::{json, Map, Value};
use std::path::Path;
use std::time::{Duration, Instant};
use wire::{LoopPlant, PeerRole, Rendezvous, TransportKind};

use super::*;

/// The result of one pair run.
pub(super) struct PairRun {
    /// Per-cycle wall time after warm-up, in ns.
    cycle_ns: Dist,
    /// Wall time of every cycle, in seconds.
    total_s: f64,
}

/// Runs one pair: this process as plant, a `sil __bench-peer` as fsw.
pub(super) fn run_pair(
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

pub(super) fn pairs(cx: &mut Ctx) -> Result<()> {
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
pub(super) fn contention(cx: &mut Ctx) -> Result<()> {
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
