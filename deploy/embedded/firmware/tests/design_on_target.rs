//! On-target test: the whole gain design fits its budget: one 10 Hz control period of a 168 MHz M4F.
//!
//! `Controller::new` (equilibria, linearization, CARE, closed-loop check) for the paper's
//! far and near targets, and one re-design about a separation 1 mm off the far target
//! (the path a manoeuvre's scheduled K takes), each timed in guest instructions (QEMU
//! `-icount`: instructions, not M4 cycles). The budget is one 10 Hz period at 168 MHz:
//! 16 800 000 instructions at one instruction per cycle, taken as 16 000 000. Over it,
//! or a design that fails, exits through semihosting with status 1.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use fluxpin_board::icount;
use fsw_core::control::{Controller, ControllerConfig};
use fsw_core::design::TargetRoot;
use fsw_core::interfaces::FormationParams;
use panic_semihosting as _;

/// One 10 Hz period at 168 MHz, rounded down (the design's budget).
const BUDGET_INSTRUCTIONS: u64 = 16_000_000;

#[entry]
fn main() -> ! {
    icount::init();
    let mut failed = 0u32;
    let mut check = |what: &str, instructions: Option<u64>| match instructions {
        Some(n) if n <= BUDGET_INSTRUCTIONS => {
            hprintln!(
                "ok {}: {} instructions (budget {})",
                what,
                n,
                BUDGET_INSTRUCTIONS
            )
        }
        Some(n) => {
            failed += 1;
            hprintln!(
                "FAIL {}: {} instructions, over the budget of {}",
                what,
                n,
                BUDGET_INSTRUCTIONS
            )
        }
        None => {
            failed += 1;
            hprintln!("FAIL {}: the design failed", what)
        }
    };
    for (name, target) in [
        ("far design", TargetRoot::Far),
        ("near design", TargetRoot::Near),
    ] {
        let cfg = ControllerConfig::paper(FormationParams::default(), target);
        let t0 = icount::now();
        let made = Controller::new(&cfg);
        let n = icount::instructions_since(t0);
        check(name, made.as_ref().ok().map(|_| n));
        if let (TargetRoot::Far, Ok(ctl)) = (target, made) {
            let mut probe = ctl.clone();
            let rho_m = ctl.gains().rho_ref_m - 1e-3;
            let t1 = icount::now();
            let ok = probe.set_target_rho(rho_m).is_ok();
            let n = icount::instructions_since(t1);
            check("far re-design 1 mm in", ok.then_some(n));
        }
    }
    if failed == 0 {
        hprintln!("design_on_target: 3 passed, 0 failed");
        debug::exit(debug::EXIT_SUCCESS);
    } else {
        hprintln!("design_on_target: {} failed", failed);
        debug::exit(debug::EXIT_FAILURE);
    }
    loop {}
}
