//! Heap allocations per cycle, counted by a global allocator, then timed.
//!
//! Prints, before the criterion timings:
//! - `controller.step`: allocations per step over 10 000 steps (0 expected);
//! - one lockstep cycle over iceoryx2 in this process (plant publishes a
//!   PlantState, fsw receives it, steps, publishes the DipoleCommand, plant
//!   receives it): allocations per cycle, split into send and receive.
//!   iceoryx2 0.10's `Publisher::loan_uninit` (under `send_copy`) allocates one
//!   48-byte `Arc` per loaned sample, so 2 per cycle (one per hop) is what the
//!   library does today, not our code (see fsw/linux/tests/alloc.rs, which pins it).
//!
//! Then, timed by criterion in the same run: that lockstep cycle, and the fsw's
//! per-cycle housekeeping publish (`HousekeepingSink::publish`: one `send_copy` of the
//! 168-byte report to a connected subscriber, no event), the one iceoryx2 call the
//! runner makes on its loop thread after the command has gone out.
//!
//! `CARGO_TARGET_DIR=/work/tgt-bench cargo bench -p fluxpin-fsw-linux --features bench --bench alloc`

use criterion::{criterion_group, Criterion};
use fsw_core::control::{Controller, ControllerConfig};
use fsw_core::design::TargetRoot;
use interfaces::{FormationParams, PlantState};
use runtime::ipc::{self, FswLink, PlantLink, WaitMode};
use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::time::Duration;

struct Counting;
static ON: AtomicBool = AtomicBool::new(false);
static COUNT: AtomicU64 = AtomicU64::new(0);
static BYTES: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ON.load(Relaxed) {
            COUNT.fetch_add(1, Relaxed);
            BYTES.fetch_add(l.size() as u64, Relaxed);
        }
        // SAFETY: same layout contract as our caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: `p` came from `System.alloc` with layout `l`.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if ON.load(Relaxed) {
            COUNT.fetch_add(1, Relaxed);
            BYTES.fetch_add(n as u64, Relaxed);
        }
        // SAFETY: `p` came from `System.alloc` with layout `l`.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

/// Allocations and bytes made while `f` runs.
fn counted(f: impl FnOnce()) -> (u64, u64) {
    let (c0, b0) = (COUNT.load(Relaxed), BYTES.load(Relaxed));
    ON.store(true, Relaxed);
    f();
    ON.store(false, Relaxed);
    (COUNT.load(Relaxed) - c0, BYTES.load(Relaxed) - b0)
}

fn state_for(ctl: &Controller, k: u64, period_ns: u64) -> PlantState {
    let mut s = PlantState {
        seq: k,
        t_ns: k * period_ns,
        param_hash: ctl.housekeeping().param_hash,
        flags: PlantState::FLAG_LOCKSTEP,
        ..PlantState::default()
    };
    s.set_state_array(ctl.x_bar());
    s.rho_m += 1e-3 * (k as f64 * 0.01).sin();
    s
}

/// One lockstep cycle over iceoryx2 inside this process.
struct Pair {
    plant: PlantLink,
    fsw: FswLink,
    ctl: Controller,
    period_ns: u64,
    k: u64,
    _node: iceoryx2::node::Node<ipc::IpcService>,
}

impl Pair {
    fn new() -> Self {
        let instance = format!("bench-alloc-{}", std::process::id());
        let node = ipc::node(&format!("bench-alloc-{}", std::process::id())).expect("node");
        let plant = PlantLink::plant(&node, &instance, WaitMode::BusyPoll).expect("plant link");
        let fsw = FswLink::fsw(&node, &instance, WaitMode::BusyPoll).expect("fsw link");
        let cfg = ControllerConfig::paper(FormationParams::default(), TargetRoot::Far);
        let ctl = Controller::new(&cfg).expect("design");
        Self {
            plant,
            fsw,
            ctl,
            period_ns: cfg.period_ns,
            k: 0,
            _node: node,
        }
    }

    /// State k out, answered, command back.
    fn cycle(&mut self) {
        let s = state_for(&self.ctl, self.k, self.period_ns);
        self.plant.send(&s).expect("send state");
        let got = self
            .fsw
            .recv_timeout(Duration::from_secs(1))
            .expect("recv")
            .expect("state arrives");
        let cmd = self.ctl.step(Some(&got), got.t_ns);
        self.fsw.send(&cmd).expect("send command");
        let back = self
            .plant
            .recv_timeout(Duration::from_secs(1))
            .expect("recv")
            .expect("command arrives");
        black_box(back);
        self.k += 1;
    }
}

fn report_allocations() {
    // The controller alone.
    let cfg = ControllerConfig::paper(FormationParams::default(), TargetRoot::Far);
    let mut ctl = Controller::new(&cfg).expect("design");
    let steps = 10_000u64;
    let (n, _) = counted(|| {
        for k in 0..steps {
            let s = state_for(&ctl, k, cfg.period_ns);
            black_box(ctl.step(Some(&s), s.t_ns));
        }
    });
    println!(
        "alloc: controller.step: {n} allocations in {steps} steps ({} per step)",
        n as f64 / steps as f64
    );

    // A lockstep cycle over iceoryx2 (two hops), after warm-up.
    let mut pair = Pair::new();
    for _ in 0..50 {
        pair.cycle();
    }
    let cycles = 1000u64;
    let (n, bytes) = counted(|| {
        for _ in 0..cycles {
            pair.cycle();
        }
    });
    println!(
        "alloc: iceoryx2 lockstep cycle (2 x send_copy + 2 x receive + step): {n} allocations, {bytes} bytes in {cycles} cycles ({} per cycle, {} bytes each)",
        n as f64 / cycles as f64,
        bytes.checked_div(n).unwrap_or(0)
    );
    // Which half: one send alone, one receive alone.
    let s = state_for(&pair.ctl, pair.k, pair.period_ns);
    let (n_send, b_send) = counted(|| {
        pair.plant.send(&s).expect("send");
    });
    let (n_recv, _) = counted(|| {
        black_box(pair.fsw.try_recv().expect("recv"));
    });
    println!(
        "alloc: one Link::send (send_copy + notify): {n_send} allocations ({b_send} bytes); one Link::try_recv: {n_recv} allocations"
    );
}

fn timed(c: &mut Criterion) {
    let mut pair = Pair::new();
    for _ in 0..50 {
        pair.cycle();
    }
    // In-process, single thread: the software cost of two iceoryx2 hops plus a step,
    // without any cross-process wake-up (compare `sil bench`'s floor).
    c.bench_function("iceoryx2_inprocess_lockstep_cycle", |b| {
        b.iter(|| pair.cycle())
    });
    // The housekeeping publish with a subscriber connected (as sil's and the ground's
    // are), drained every 1000 sends so its queue is as in a run: never empty, never
    // stuck.
    use fsw_core::ports::HousekeepingSink;
    let instance = format!("bench-hk-{}", std::process::id());
    let node = ipc::node(&instance).expect("node");
    let mut publisher = fsw_linux::ports_ipc::HousekeepingPublisher(
        ipc::HousekeepingPublisher::open(&node, &instance).expect("hk publisher"),
    );
    let subscriber = ipc::housekeeping_subscriber(&node, &instance).expect("hk subscriber");
    let hk = *pair.ctl.housekeeping();
    let mut sent = 0u64;
    c.bench_function("housekeeping_publish", |b| {
        b.iter(|| {
            publisher.publish(black_box(&hk)).expect("publish");
            sent += 1;
            if sent.is_multiple_of(1000) {
                while let Ok(Some(s)) = subscriber.receive() {
                    black_box(*s);
                }
            }
        })
    });
}

criterion_group!(benches, timed);

fn main() {
    report_allocations();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
