//! The equilibrium solve alone and the whole gain design it feeds, with the 20 000-point
//! scan it replaced timed in the same run as the baseline (the target and the figures:
//! BENCHMARKS.md).
//!
//! `cargo bench -p fluxpin-fsw-linux --features bench --bench equilibria` (BENCHMARKS.md has the figures and the
//! machine). Nothing here asserts a time.
// Test code: a failed expectation is the test failing (the core's no-panic lints are for flight code).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "../../core/tests/flight/support/scan_oracle.rs"]
mod scan_oracle;

use criterion::{criterion_group, criterion_main, Criterion};
use fsw_core::control::{Controller, ControllerConfig, GainSet};
use fsw_core::design::{design_target, TargetRoot};
use fsw_core::model::{equilibria, mu_bar_am2};
use interfaces::FormationParams;
use std::hint::black_box;

fn equilibrium_solve(c: &mut Criterion) {
    let p = FormationParams::default();
    let mut g = c.benchmark_group("equilibria");
    // Both roots of Table 1 (Fig. 4), as every design path asks for them.
    g.bench_function("solver_table1", |b| {
        b.iter(|| black_box(equilibria(black_box(&p))))
    });
    // Two roots 6e-7 m apart, a million times closer than Table 1's: the slow case of the
    // safeguarded Newton (near-double roots converge linearly at first).
    let close = FormationParams {
        mu_bar_am2: 0.046_021_5,
        ..p
    };
    if equilibria(&close).map(|e| e.len()) == Ok(2) {
        g.bench_function("solver_close_roots", |b| {
            b.iter(|| black_box(equilibria(black_box(&close))))
        });
    }
    g.sample_size(10);
    g.bench_function("scan_table1_baseline", |b| {
        b.iter(|| black_box(scan_oracle::scan_equilibria(black_box(&p))))
    });
    g.finish();
}

fn whole_design(c: &mut Criterion) {
    let p = FormationParams::default();
    let mut g = c.benchmark_group("design");
    // What boots the flight software: config checks, equilibria, A/B, CARE, K.
    let far = ControllerConfig::paper(p, TargetRoot::Far);
    let near = ControllerConfig::paper(p, TargetRoot::Near);
    g.bench_function("controller_new_far", |b| {
        b.iter(|| black_box(Controller::new(black_box(&far)).is_ok()))
    });
    g.bench_function("controller_new_near", |b| {
        b.iter(|| black_box(Controller::new(black_box(&near)).is_ok()))
    });
    // What `sil bench` reports as design_us_median.
    g.bench_function("gainset_design_far", |b| {
        b.iter(|| black_box(GainSet::design(black_box(&p), TargetRoot::Far, None)))
    });
    // A re-design on board (set-target): mu_bar(rho), A/B, CARE, K; no equilibrium solve.
    let mut ctl = Controller::new(&far).expect("paper design");
    let rho_far = ctl.x_bar()[2];
    let mut k = 0u64;
    g.bench_function("redesign_set_target", |b| {
        b.iter(|| {
            k += 1;
            let rho = rho_far + if k & 1 == 0 { 1e-3 } else { -1e-3 };
            black_box(ctl.set_target_rho(black_box(rho)).is_ok())
        })
    });
    g.bench_function("mu_bar_far", |b| {
        b.iter(|| black_box(mu_bar_am2(black_box(&p), black_box(rho_far))))
    });
    // The ground tool's chain for one root: equilibria, A/B, eig(A), CARE, eig(A-BK).
    g.bench_function("design_target_far", |b| {
        b.iter(|| black_box(design_target(black_box(&p), TargetRoot::Far, None)))
    });
    g.finish();
}

criterion_group!(benches, equilibrium_solve, whole_design);
criterion_main!(benches);
