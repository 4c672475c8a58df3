//! A soak of the real fsw runner ([`Runner::lockstep_cycle`] and the
//! controller it drives) in lockstep against a plant, through a transport that
//! injects faults from a seeded generator: dropped, duplicated and delayed
//! samples, plant restarts (a new epoch, the sequence from 0) and fsw restarts (a
//! new controller and runner; samples queued for the old one are lost, the new
//! one gets the last sample from history, as iceoryx2 gives it).
//!
//! Checked: no panic; every sample sent is either consumed by the fsw or counted
//! as dropped with a reason (exact bookkeeping, nothing in flight at the end);
//! telemetry rows == plant cycles; fsw cycles == samples consumed + silent
//! cycles; every command finite and within [mu_min, mu_max]; the formation stays
//! within 5 mm of the far equilibrium throughout.
//!
//! The transport is an in-memory queue with iceoryx2's QoS (8-deep subscriber
//! queue, the oldest dropped on overflow, history 1), so that every sample can
//! be accounted for; the IPC path itself is covered by the process tests.
//!
//! Default: 10^6 cycles in release (about 2 s; 50 000 in a debug build). Longer on demand:
//! `FLUXPIN_SOAK_CYCLES=10000000 cargo test --release -p fluxpin-tests --test soak -- --nocapture`
//! (`FLUXPIN_SOAK_SEED` picks the seed, default 1).

use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

use fsw_core::control::{Controller, ControllerConfig};
use fsw_core::design::TargetRoot;
use fsw_core::ports::{DipoleSink, StateSource};
use fsw_linux::runner::{CycleOutcome, LinkPolicy, Runner, RunnerFault};
use interfaces::files::telemetry::{Row, TelemetryWriter};
use interfaces::{DipoleCommand, FormationParams, FswMode, PlantState};
use std::convert::Infallible;

const QUEUE: usize = 8;

/// xorshift64*: reproducible from the seed.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    /// True with probability `p`.
    fn chance(&mut self, p: f64) -> bool {
        ((self.next() >> 11) as f64) / ((1u64 << 53) as f64) < p
    }
}

#[derive(Default)]
struct Books {
    sent: u64,
    duplicated: u64,
    history_redelivered: u64,
    dropped: BTreeMap<&'static str, u64>,
    faults: BTreeMap<&'static str, u64>,
}

/// The fault-injecting queue between the plant and the fsw.
struct Faulty {
    queue: VecDeque<PlantState>,
    delayed: Option<PlantState>,
    last_sent: Option<PlantState>,
    cmds: VecDeque<DipoleCommand>,
    books: Books,
}

impl Faulty {
    fn deliver(&mut self, s: PlantState) {
        if self.queue.len() == QUEUE {
            self.queue.pop_front();
            *self.books.dropped.entry("queue_overflow").or_default() += 1;
        }
        self.queue.push_back(s);
        self.last_sent = Some(s);
    }
}

/// The fsw's read end of the queue: in process, an empty queue is a timeout that has
/// already elapsed.
struct Rx<'a>(&'a mut VecDeque<PlantState>);

impl StateSource for Rx<'_> {
    type Error = Infallible;
    fn latest_state(&mut self) -> Result<Option<PlantState>, Infallible> {
        Ok(self.0.pop_front())
    }
}

/// The fsw's command end: every command is kept for the plant to pick its answer from.
struct Tx<'a>(&'a mut VecDeque<DipoleCommand>);

impl DipoleSink for Tx<'_> {
    type Error = Infallible;
    fn apply(&mut self, cmd: &DipoleCommand) -> Result<(), Infallible> {
        self.0.push_back(*cmd);
        Ok(())
    }
}

/// One lockstep cycle of the real runner over the fault-injecting queue.
fn fsw_cycle(runner: &mut Runner, link: &mut Faulty) -> CycleOutcome {
    match runner.lockstep_cycle(&mut Rx(&mut link.queue), &mut Tx(&mut link.cmds)) {
        Ok(out) => out,
        Err(RunnerFault::State(never) | RunnerFault::Dipole(never)) => match never {},
    }
}

fn rk4(p: &FormationParams, x: &[f64; 6], mu: f64, dt: f64) -> [f64; 6] {
    let f = |x: &[f64; 6]| fsw_core::model::rhs(p, x, mu).expect("state in the model's range");
    let add = |a: &[f64; 6], b: &[f64; 6], h: f64| core::array::from_fn(|i| a[i] + h * b[i]);
    let k1 = f(x);
    let k2 = f(&add(x, &k1, dt / 2.0));
    let k3 = f(&add(x, &k2, dt / 2.0));
    let k4 = f(&add(x, &k3, dt));
    core::array::from_fn(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[test]
fn soak_lockstep_with_random_faults_loses_nothing() {
    let cycles = env_u64(
        "FLUXPIN_SOAK_CYCLES",
        if cfg!(debug_assertions) {
            50_000
        } else {
            1_000_000
        },
    );
    let seed = env_u64("FLUXPIN_SOAK_SEED", 1);
    let mut rng = Rng(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1);
    let p = FormationParams::default();
    let cfg = ControllerConfig::paper(p, TargetRoot::Far);
    let policy = LinkPolicy::Lockstep {
        timeout: Duration::ZERO,
    };
    let new_runner = || Runner::new(Controller::new(&cfg).unwrap(), policy, None, 0);
    let mut runner = new_runner();
    let mut link = Faulty {
        queue: VecDeque::new(),
        delayed: None,
        last_sent: None,
        cmds: VecDeque::new(),
        books: Books::default(),
    };
    let x_bar = runner.controller().x_bar();
    let x0 = {
        let mut x = x_bar;
        x[2] += 0.002;
        x
    };
    let dt = cfg.period_ns as f64 * 1e-9;
    let mut tel = TelemetryWriter::new(std::io::sink()).unwrap();
    let (mut x, mut k, mut epoch) = (x0, 0u64, 1u64);
    let (mut plant_cycles, mut fsw_cycles, mut consumed, mut silent) = (0u64, 0u64, 0u64, 0u64);
    let (mut worst_dev, mut commands, mut plant_timeouts) = (0.0f64, 0u64, 0u64);
    let mut modes = BTreeMap::<&'static str, u64>::new();
    let start = Instant::now();
    let rates = [
        ("drop", 0.004),
        ("duplicate", 0.004),
        ("delay", 0.004),
        ("plant_restart", 0.0002),
        ("fsw_restart", 0.0002),
        ("fsw_stall", 0.001),
    ];
    let mut stall = 0u32;
    while plant_cycles < cycles {
        // Plant: publish state k (again, if the last one went unanswered).
        let mut s = PlantState {
            seq: k,
            t_ns: k * cfg.period_ns,
            param_hash: p.hash(),
            epoch,
            flags: PlantState::FLAG_LOCKSTEP,
            ..PlantState::default()
        };
        s.set_state_array(x);
        let fault = rates
            .iter()
            .find(|(_, r)| rng.chance(*r))
            .map(|(name, _)| *name);
        link.books.sent += 1;
        if let Some(d) = link.delayed.take() {
            link.deliver(d); // a delayed sample arrives late, before the next one
        }
        match fault {
            Some("drop") => *link.books.dropped.entry("injected_drop").or_default() += 1,
            Some("duplicate") => {
                link.books.duplicated += 1;
                link.deliver(s);
                link.deliver(s);
            }
            Some("delay") => link.delayed = Some(s),
            _ => link.deliver(s),
        }
        if let Some(f) = fault {
            *link.books.faults.entry(f).or_default() += 1;
        }
        if fault == Some("fsw_stall") {
            stall = 1 + (rng.next() % 12) as u32; // the fsw misses 1..12 plant timeouts
        }
        // Fsw: cycles until its queue is empty (at least one: a timeout if nothing came).
        // A stalled fsw runs no cycle this time.
        if stall == 0 {
            loop {
                let before = runner.counters().states_received;
                let out = fsw_cycle(&mut runner, &mut link);
                fsw_cycles += 1;
                consumed += runner.counters().states_received - before;
                if out == CycleOutcome::Timeout {
                    silent += 1;
                }
                if link.queue.is_empty() {
                    break;
                }
            }
        }
        stall = stall.saturating_sub(1);
        // Plant: take the answer to state k, drop the rest.
        let mut answer = None;
        while let Some(c) = link.cmds.pop_front() {
            commands += 1;
            assert!(
                c.mu_fp_am2.is_finite() && (cfg.mu_min_am2..=cfg.mu_max_am2).contains(&c.mu_fp_am2),
                "{c:?}"
            );
            if c.seq == k {
                answer = Some(c);
            }
        }
        match answer {
            Some(c) => {
                let mode = c.mode().map_or("unknown", FswMode::as_str);
                *modes.entry(mode).or_default() += 1;
                tel.write_row(&Row {
                    t_s: k as f64 * dt,
                    x,
                    mu_cmd_am2: c.mu_fp_am2,
                    mu_applied_am2: c.mu_fp_am2,
                    mode,
                    seq: k,
                    coil_current_a: 0.0,
                    watchdog_tripped: false,
                    fsw_flags: c.flags,
                    frozen_image: None,
                })
                .unwrap();
                x = rk4(&p, &x, c.mu_fp_am2, dt);
                worst_dev = worst_dev.max((x[2] - x_bar[2]).abs());
                k += 1;
                plant_cycles += 1;
            }
            None => plant_timeouts += 1,
        }
        // Peer restarts, between cycles.
        if fault == Some("plant_restart") {
            epoch += 1;
            k = 0;
            x = x0;
        }
        if fault == Some("fsw_restart") {
            *link.books.dropped.entry("fsw_restart_queued").or_default() += link.queue.len() as u64;
            link.queue.clear();
            link.cmds.clear();
            // The new subscriber gets the history sample.
            if let Some(h) = link.last_sent {
                link.books.history_redelivered += 1;
                link.queue.push_back(h);
            }
            runner = new_runner();
        }
    }
    // Drain what is still in flight.
    if let Some(d) = link.delayed.take() {
        link.deliver(d);
    }
    while !link.queue.is_empty() {
        let before = runner.counters().states_received;
        fsw_cycle(&mut runner, &mut link);
        fsw_cycles += 1;
        consumed += runner.counters().states_received - before;
    }
    let books = &link.books;
    let dropped: u64 = books.dropped.values().sum();
    let delivered = books.sent + books.duplicated + books.history_redelivered;
    assert_eq!(
        delivered,
        consumed + dropped,
        "sent {} + duplicated {} + history {} != consumed {consumed} + dropped {:?}",
        books.sent,
        books.duplicated,
        books.history_redelivered,
        books.dropped
    );
    assert_eq!(tel.rows(), plant_cycles, "telemetry rows == cycles");
    assert_eq!(
        fsw_cycles,
        consumed + silent,
        "every fsw cycle consumed a sample or was silent"
    );
    assert!(worst_dev < 5e-3, "formation strayed {worst_dev} m");
    println!(
        "SOAK seed {seed}: {plant_cycles} plant cycles = {} telemetry rows; {fsw_cycles} fsw cycles ({silent} silent); {commands} commands, all finite and within limits; faults injected {:?}; samples sent {} + duplicated {} + history re-deliveries {} = consumed {consumed} + dropped {dropped} {:?}; {plant_timeouts} plant timeouts (state re-sent); answered modes {:?}; worst |rho - rho_bar| {:.3e} m; {:.1} s",
        tel.rows(),
        books.faults,
        books.sent,
        books.duplicated,
        books.history_redelivered,
        books.dropped,
        modes,
        worst_dev,
        start.elapsed().as_secs_f64()
    );
}
