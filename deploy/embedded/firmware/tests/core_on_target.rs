//! On-target test: the fsw core designed and flown on the Cortex-M4F equals the host bit
//! for bit.
//!
//! For each case of `cases.rs` (far and near, f64 and f32 laws): `Controller::new` on the
//! board (equilibria, linearization, CARE), then 300 cycles of `run_cycle` against the
//! in-memory plant. K and every commanded dipole are compared with the golden bits the
//! same source produced on the host at build time (build.rs). Any difference, or a design
//! that fails, exits through semihosting with status 1; all equal, status 0. Prints the
//! guest instructions of each design (QEMU -icount: instructions, not cycles).
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use fluxpin_board::cases::{fly, CASES, CYCLES};
use fluxpin_board::{golden, icount};
use panic_semihosting as _;

#[entry]
fn main() -> ! {
    icount::init();
    let goldens: [(&[u64; 6], &[u64; CYCLES]); 4] = [
        (&golden::FAR_F64_K, &golden::FAR_F64_MU),
        (&golden::NEAR_F64_K, &golden::NEAR_F64_MU),
        (&golden::FAR_F32_K, &golden::FAR_F32_MU),
        (&golden::NEAR_F32_K, &golden::NEAR_F32_MU),
    ];
    let mut failed = 0u32;
    for (case, (gk, gmu)) in CASES.iter().zip(goldens) {
        let mut mu = [0u64; CYCLES];
        let t0 = icount::now();
        let k = match fly(case, &mut mu) {
            Ok(k) => k,
            Err(e) => {
                hprintln!("FAIL {}: {}", case.name, e);
                failed += 1;
                continue;
            }
        };
        let instr = icount::instructions_since(t0);
        let k_diff = k.iter().zip(gk).filter(|(a, b)| a != b).count();
        let first_mu_diff = mu.iter().zip(gmu.iter()).position(|(a, b)| a != b);
        match (k_diff, first_mu_diff) {
            (0, None) => hprintln!(
                "ok {}: K and {} commands bit-identical to the host; design + flight {} instructions",
                case.name,
                CYCLES,
                instr
            ),
            (_, at) => {
                failed += 1;
                hprintln!(
                    "FAIL {}: {} of 6 gains differ; first differing command at cycle {:?}",
                    case.name,
                    k_diff,
                    at
                );
                if let Some(i) = at {
                    hprintln!("  board {:#018x} host {:#018x}", mu[i], gmu[i]);
                }
            }
        }
    }
    if failed == 0 {
        hprintln!("core_on_target: {} passed, 0 failed", CASES.len());
        debug::exit(debug::EXIT_SUCCESS);
    } else {
        hprintln!(
            "core_on_target: {} passed, {} failed",
            CASES.len() as u32 - failed,
            failed
        );
        debug::exit(debug::EXIT_FAILURE);
    }
    loop {}
}
