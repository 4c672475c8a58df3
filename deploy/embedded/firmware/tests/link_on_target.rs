//! On-target test: the board link's frame codec (fsw_core::frame) on the Cortex-M4F, and the
//! instruction counter the board figures rest on.
//!
//! - a state round-trips bit for bit through encode/decode on the board;
//! - every single-bit flip and every truncation of a state frame is refused;
//! - a full schedule listing (the link's largest body) round-trips, and the step budget's
//!   arithmetic (`fsw_core::rate`, u128 on a 32-bit core) gives the host's figures;
//! - the CMSDK-timer instruction counter reads 40 x the ticks of a loop of known length
//!   within 1 % (a calibration: a broken -icount setting or timer fails it).
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use fluxpin_board::icount;
use fsw_core::frame::{
    decode, encode, get_listing, get_state, put_listing, put_state, Kind, LISTING_LEN, MAX_FRAME,
    STATE_LEN,
};
use fsw_core::rate;
use fsw_core::schedule::{Listing, Slot};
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

    let mut l = Listing {
        count: 32,
        ..Listing::default()
    };
    for (i, slot) in l.slots.iter_mut().enumerate() {
        *slot = Slot {
            id: 0xFF00 + i as u16,
            exec_time_s: 15.0 + i as f64 * 0.1,
            cmd_kind: (i % 7) as u8,
        };
    }
    let mut lb = [0u8; LISTING_LEN];
    put_listing(&l, &mut lb);
    let mut f = [0u8; MAX_FRAME];
    let n = encode(Kind::Schedule, 10, 9, &lb, &mut f).unwrap_or(0);
    let round = decode(&mut f[..n.saturating_sub(1)]).map(|d| get_listing(d.body));
    let budget_ok = rate::cycles_to_ns(2_800, 168_000_000) == 16_667
        && rate::cycles_to_ns(2_800, 20_000) == 140_000_000
        && rate::judge(0, 140_000_000, 100_000_000).is_some()
        && rate::judge(0, 100_000_000, 100_000_000).is_none();
    check(
        round == Ok(l) && budget_ok,
        "a full schedule listing round-trips; the step budget as on the host",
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
        hprintln!("link_on_target: 4 passed, 0 failed");
        debug::exit(debug::EXIT_SUCCESS);
    } else {
        hprintln!("link_on_target: {} passed, {} failed", 4 - failed, failed);
        debug::exit(debug::EXIT_FAILURE);
    }
    loop {}
}
