//! One plant control period: [`Plant::advance_to`] over 1/rate_hz (0.1 s at 10 Hz),
//! ideal coil, from the far scenario's initial state (the far root + 5 mm), with
//! the heap allocations of a period counted first (0 expected).
//!
//! `CARGO_TARGET_DIR=/work/tgt-bench cargo bench -p fluxpin-plant-sim --features bench --bench plant`

use criterion::{criterion_group, BatchSize, Criterion};
use interfaces::scenario::Scenario;
use plant_sim::cycle::PlantCycle;
use plant_sim::Plant;
use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};

struct Counting;
static ON: AtomicBool = AtomicBool::new(false);
static COUNT: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ON.load(Relaxed) {
            COUNT.fetch_add(1, Relaxed);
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
        }
        // SAFETY: `p` came from `System.alloc` with layout `l`.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

/// The far scenario shipped in deploy/, and its plant at t = 0.
fn far_plant() -> (Scenario, Plant) {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/far-controlled.toml");
    let sc = Scenario::from_file(&path).expect("far scenario");
    let mut plant = PlantCycle::from_scenario(&sc)
        .expect("initial state and plant")
        .into_plant();
    plant.command(sc.formation.mu_bar_am2).expect("command");
    (sc, plant)
}

fn period_ns(sc: &Scenario) -> u64 {
    (1e9 / sc.control.rate_hz).round() as u64
}

fn report_allocations() {
    let (sc, mut plant) = far_plant();
    let period = period_ns(&sc);
    let n = 1000u64;
    let mut steps = 0u64;
    let c0 = COUNT.load(Relaxed);
    ON.store(true, Relaxed);
    for k in 0..n {
        plant.command(sc.formation.mu_bar_am2).expect("command");
        let st = plant.advance_to((k + 1) * period).expect("advance");
        steps += u64::from(st.accepted);
        black_box(plant.measure());
    }
    ON.store(false, Relaxed);
    let allocs = COUNT.load(Relaxed) - c0;
    println!(
        "alloc: plant control period (command + advance_to + measure): {allocs} allocations in {n} periods; {:.2} accepted DOP853 steps per period",
        steps as f64 / n as f64
    );
}

fn one_period(c: &mut Criterion) {
    let (sc, plant) = far_plant();
    let period = period_ns(&sc);
    c.bench_function("plant_advance_one_period_far_10hz", |b| {
        b.iter_batched_ref(
            || plant.clone(),
            |p| black_box(p.advance_to(period)),
            BatchSize::SmallInput,
        )
    });
    // The same, 1 s into the open-loop (mu_bar held) trajectory: the step size
    // the integrator has settled to, not the first step's guess.
    let mut later = plant.clone();
    for k in 1..=10 {
        later.advance_to(k * period).expect("advance");
    }
    let t = later.t_ns();
    c.bench_function("plant_advance_one_period_far_10hz_settled", |b| {
        b.iter_batched_ref(
            || later.clone(),
            |p| black_box(p.advance_to(t + period)),
            BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, one_period);

fn main() {
    report_allocations();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
