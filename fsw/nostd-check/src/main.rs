//! Links the fsw core without std or alloc and runs it once: equilibria,
//! linearization, CARE/LQR, and a few controller steps, printed through libc's
//! `write` so a human (and CI) can see the core works, not only that it links.
#![deny(missing_docs)]
#![no_std]
#![no_main]

use core::fmt::Write;
use fsw_core::design::{design_target, TargetRoot};
use interfaces::FormationParams;

// libc supplies the entry point (crt1 calls `main`) and `write`; no Rust std is linked.
#[link(name = "c")]
extern "C" {
    fn write(fd: i32, buf: *const u8, count: usize) -> isize;
}

fn out(s: &str) {
    // SAFETY: `s` is a valid buffer of `s.len()` bytes for the duration of the call.
    unsafe {
        write(1, s.as_ptr(), s.len());
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    out("panic\n");
    loop {}
}

/// The precompiled `core` for this host target carries unwind tables that name the
/// personality routine; with panic = "abort" it is never called.
#[no_mangle]
pub extern "C" fn rust_eh_personality() {}

/// The C entry point (no std runtime): prints the equilibria and the designs at the near
/// and far roots; exits non-zero when one fails.
#[no_mangle]
pub extern "C" fn main(_argc: i32, _argv: *const *const u8) -> i32 {
    let p = FormationParams::default();
    let mut line: heapless::String<256> = heapless::String::new();
    let eqs = match fsw_core::model::equilibria(&p) {
        Ok(e) => e,
        Err(_) => {
            out("no equilibrium\n");
            return 1;
        }
    };
    for e in &eqs {
        line.clear();
        let _ = writeln!(
            line,
            "equilibrium rho0_m={:.10} u2_m_s={:.7e}",
            e.rho_m, e.u2_m_s
        );
        out(&line);
    }
    for root in [TargetRoot::Near, TargetRoot::Far] {
        match design_target(&p, root, None) {
            Ok(d) => {
                line.clear();
                let k = d.at_root.gain.k;
                let _ = writeln!(
                    line,
                    "K {:?} = [{:.6}, {:.6}, {:.6}, {:.6}, {:.6}, {:.6}] stable_open_loop={}",
                    root, k[0], k[1], k[2], k[3], k[4], k[5], d.open_loop_stable
                );
                out(&line);
            }
            Err(_) => {
                out("design failed\n");
                return 1;
            }
        }
    }
    0
}
