//! On-target test: the board link's frame codec (fsw_core::frame) on the Cortex-M4F, and the
//! instruction counter the board figures rest on.
//!
//! - a state round-trips bit for bit through encode/decode on the board;
//! - every single-bit flip and every truncation of a state frame is refused;
//! - the CMSDK-timer instruction counter reads 40 x the ticks of a loop of known length
//!   within 1 % (a calibration: a broken -icount setting or timer fails it).
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use fluxpin_board::icount;
use fsw_core::frame::{decode, encode, get_state, put_state, Kind, MAX_FRAME, STATE_LEN};
use fsw_core::interfaces::PlantState;
use panic_semihosting as _;

fn check(ok: bool, what: &str, failed: &mut u32) {
    if ok {
        hprintln!("ok {}", what);
    } else {
        hprintln!("FAIL {}", what);
        *failed += 1;
    }
}

#[entry]
fn main() -> ! {
    icount::init();
    let mut failed = 0;
    let s = PlantState {
        seq: 12_345,
        t_ns: 1_234_500_000_000,
        rho_m: 0.702_183_559_123,
        u2_m_s: 7.6e-4,
        theta1_rad: -1.0e-12,
        param_hash: 0x0123_4567_89AB_CDEF,
        epoch: 3,
        flags: 2,
        ..PlantState::default()
    };
    let mut body = [0u8; STATE_LEN];
    put_state(&s, &mut body);
    let mut f = [0u8; MAX_FRAME];
    let n = encode(Kind::State, 9, 0, &body, &mut f).unwrap_or(0);
    let mut g = f;
    let round = decode(&mut g[..n.saturating_sub(1)]).map(|d| get_state(d.body));
    check(
        round == Ok(s),
        "a state round-trips bit for bit",
        &mut failed,
    );

    let mut accepted = 0u32;
    for bit in 0..(n - 1) * 8 {
        let mut g = f;
        g[bit / 8] ^= 1 << (bit % 8);
        let end = g[..n - 1].iter().position(|&x| x == 0).unwrap_or(n - 1);
        accepted += u32::from(decode(&mut g[..end]).is_ok());
    }
    for cut in 0..n - 1 {
        let mut g = f;
        accepted += u32::from(decode(&mut g[..cut]).is_ok());
    }
    check(
        accepted == 0,
        "every bit flip and truncation is refused",
        &mut failed,
    );

    // A loop of 200 000 iterations of a known 5-instruction body (nop x3, subs, bne).
    let t0 = icount::now();
    // SAFETY: a register-only delay loop.
    unsafe {
        core::arch::asm!(
            "2:", "nop", "nop", "nop", "subs {0}, {0}, #1", "bne 2b",
            inout(reg) 200_000u32 => _,
            options(nomem, nostack)
        );
    }
    let got = icount::instructions_since(t0);
    let want = 1_000_000u64;
    hprintln!("icount: {} instructions counted for {} executed", got, want);
    check(
        got.abs_diff(want) * 100 <= want,
        "the timer counts instructions within 1 %",
        &mut failed,
    );

    if failed == 0 {
        hprintln!("link_on_target: 3 passed, 0 failed");
        debug::exit(debug::EXIT_SUCCESS);
    } else {
        hprintln!("link_on_target: {} passed, {} failed", 3 - failed, failed);
        debug::exit(debug::EXIT_FAILURE);
    }
    loop {}
}
