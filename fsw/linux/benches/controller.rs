//! In-process figures of the fsw core: one controller step (Eq. 10 with its state
//! checks, modes and housekeeping) and the gain design (equilibrium + linearization +
//! CARE), in pieces and whole.
//!
//! `CARGO_TARGET_DIR=/work/tgt-bench cargo bench -p fluxpin-fsw-linux --features bench --bench controller`
//! (see BENCHMARKS.md for the figures and the machine). Nothing here asserts a time.
// Test code: a failed expectation is the test failing (the core's no-panic lints are for flight code).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{criterion_group, criterion_main, Criterion};
use fsw_core::control::{Controller, ControllerConfig, GainSet};
use fsw_core::design::{design_target, paper_weights, target_equilibrium, TargetRoot};
use fsw_core::linear::linearize_equilibrium;
use fsw_core::lqr::{lqr_in_plane, LqrWeights};
use interfaces::{FormationParams, PlantState};
use std::hint::black_box;

/// A lockstep stream of good states near the far equilibrium: every call is a
/// Regulate step (seq + 1, stamped at its own time, rho wobbling by 1 mm).
fn controller_step(c: &mut Criterion) {
    let cfg = ControllerConfig::paper(FormationParams::default(), TargetRoot::Far);
    let mut ctl = Controller::new(&cfg).expect("paper design");
    let x_bar = ctl.x_bar();
    let mut s = PlantState {
        param_hash: cfg.params.hash(),
        flags: PlantState::FLAG_LOCKSTEP,
        ..PlantState::default()
    };
    s.set_state_array(x_bar);
    let mut k: u64 = 0;
    c.bench_function("controller_step_regulate", |b| {
        b.iter(|| {
            k += 1;
            s.seq = k;
            s.t_ns = k * cfg.period_ns;
            s.rho_m = x_bar[2] + if k & 1 == 0 { 1e-3 } else { -1e-3 };
            black_box(ctl.step(Some(black_box(&s)), s.t_ns))
        })
    });
    // A cycle without a state (hold, then SafeHold): the cheap path.
    c.bench_function("controller_step_stale", |b| {
        b.iter(|| {
            k += 1;
            black_box(ctl.step(None, k * cfg.period_ns))
        })
    });
}

fn gain_design(c: &mut Criterion) {
    let p = FormationParams::default();
    let w: LqrWeights = paper_weights(TargetRoot::Far);
    let eq = target_equilibrium(&p, TargetRoot::Far).expect("far root");
    let lin = linearize_equilibrium(&p, &eq).expect("linearization");
    let mut g = c.benchmark_group("design");
    // The whole chain of `fsw-design` for one root: equilibria, A/B, eig(A), CARE, eig(A-BK).
    g.bench_function("design_target_far", |b| {
        b.iter(|| black_box(design_target(black_box(&p), TargetRoot::Far, None)))
    });
    // What `Controller::new` runs: equilibria, linearization, CARE (no eigenvalues).
    g.bench_function("gainset_design_far", |b| {
        b.iter(|| black_box(GainSet::design(black_box(&p), TargetRoot::Far, None)))
    });
    g.bench_function("equilibria_far_root", |b| {
        b.iter(|| black_box(target_equilibrium(black_box(&p), TargetRoot::Far)))
    });
    g.bench_function("linearize_far", |b| {
        b.iter(|| black_box(linearize_equilibrium(black_box(&p), black_box(&eq))))
    });
    // The CARE alone, the piece scipy's solve_continuous_are is compared with.
    g.bench_function("lqr_in_plane_care_far", |b| {
        b.iter(|| black_box(lqr_in_plane(black_box(&lin), black_box(&w))))
    });
    g.finish();
}

criterion_group!(benches, controller_step, gain_design);
criterion_main!(benches);
