//! The on-target test cases, flown on the host by build.rs (the golden bits) and on the
//! board by tests/core_on_target.rs: the same source, the same fsw core, two CPUs.
//!
//! Each case designs the controller (`Controller::new`: equilibria, linearization, CARE)
//! for the paper's formation and flies it through `fsw_core::ports::run_cycle` against the
//! in-memory design-model plant (`fsw_core::ports_sim::ModelPlant`) from 5 mm off the root.
use fsw_core::control::{Controller, ControllerConfig};
use fsw_core::design::TargetRoot;
use fsw_core::ports::{run_cycle, NoHousekeeping, TickClock};
use fsw_core::ports_sim::ModelPlant;
use fsw_core::interfaces::FormationParams;

/// Control cycles flown per case (30 s at 10 Hz).
pub const CYCLES: usize = 300;

/// Which law flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Law {
    /// Eq. 10 in f64 (soft-float on an M4F).
    F64,
    /// Eq. 10 in f32 (the FPU).
    F32,
}

/// One case.
#[derive(Debug, Clone, Copy)]
pub struct Case {
    /// Name (the golden constants are `<NAME>_K`, `<NAME>_MU`).
    pub name: &'static str,
    /// The equilibrium held.
    pub target: TargetRoot,
    /// The law.
    pub law: Law,
}

/// Far and near, f64 and f32.
pub const CASES: [Case; 4] = [
    Case {
        name: "far_f64",
        target: TargetRoot::Far,
        law: Law::F64,
    },
    Case {
        name: "near_f64",
        target: TargetRoot::Near,
        law: Law::F64,
    },
    Case {
        name: "far_f32",
        target: TargetRoot::Far,
        law: Law::F32,
    },
    Case {
        name: "near_f32",
        target: TargetRoot::Near,
        law: Law::F32,
    },
];

/// Designs and flies `case`: the bits of K, and of each cycle's commanded dipole in `mu`.
pub fn fly(case: &Case, mu: &mut [u64; CYCLES]) -> Result<[u64; 6], &'static str> {
    let cfg = ControllerConfig::paper(FormationParams::default(), case.target);
    let ctl = Controller::new(&cfg).map_err(|_| "design failed")?;
    let k = ctl.gains().k.map(f64::to_bits);
    let mut x0 = ctl.x_bar();
    x0[2] += 0.005;
    let mut plant = ModelPlant::new(cfg.params, x0, cfg.period_ns, 10);
    let mut clock = TickClock::new(cfg.period_ns);
    let mut f64_core = ctl.clone();
    let mut f32_core = ctl.into_law::<f32>();
    for (i, m) in mu.iter_mut().enumerate() {
        clock.set_tick(i as u64);
        let c = match case.law {
            Law::F64 => run_cycle(
                &mut f64_core,
                &mut clock,
                &mut &plant,
                &mut &plant,
                &mut NoHousekeeping,
            ),
            Law::F32 => run_cycle(
                &mut f32_core,
                &mut clock,
                &mut &plant,
                &mut &plant,
                &mut NoHousekeeping,
            ),
        };
        if c.fault.is_some() {
            return Err("a port failed");
        }
        let cmd = c.command.ok_or("the cycle ended without a step")?;
        *m = cmd.mu_fp_am2.to_bits();
        plant.advance().map_err(|_| "the plant left its range")?;
    }
    Ok(k)
}
