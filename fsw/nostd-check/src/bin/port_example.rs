//! A bare-metal-style port of the fsw core, run on the host: `#![no_std]`,
//! `#![no_main]`, no `alloc`, a timer interrupt at a fixed rate, the same
//! `fsw_core::ports::run_cycle` and `Controller::step` the Linux runner flies, and an
//! in-memory plant (the design model on a fixed-step RK4,
//! `fsw_core::ports_sim::ModelPlant`). libc stands in for the board: its entry point
//! calls `main`, `write` is the UART, SIGALRM from `setitimer` is the timer
//! interrupt, `pause` is `wfi`, and `makecontext` gives the stack measurement a
//! painted stack of its own.
//!
//! Prints, one line each: the gains designed on board (f64), the stack used by
//! one step, then for every cycle `cmd k=<k> <CommandLine>` (the f64 core), a
//! `f32` line every 100 cycles comparing an f32 core flying its own copy of the
//! plant, and a `summary`. Only the `timer` line depends on the host's timing:
//! simulated time is the tick count x the period, so the commands are the same
//! on every run and every machine with IEEE f64 (`fsw/linux/tests/embedded_port.rs`
//! compares them bit for bit with the same plant flown through iceoryx2).
//!
//! Usage: `fluxpin-port-example [cycles]` (default 600, i.e. 60 s at 10 Hz).
#![deny(missing_docs)]
#![no_std]
#![no_main]

use core::fmt::Write;
use core::sync::atomic::{AtomicU32, Ordering};
use fsw_core::control::{Controller, ControllerConfig};
use fsw_core::design::TargetRoot;
use fsw_core::ports::{run_cycle, CommandLine, LastHousekeeping, TickClock};
use fsw_core::ports_sim::ModelPlant;
use interfaces::{FormationParams, PlantState};

/// Default number of control cycles.
const DEFAULT_CYCLES: u64 = 600;
/// RK4 substeps per control period of the in-memory plant.
const SUBSTEPS: u32 = 10;
/// Initial offset from the far root, in metres (the paper's far scenario).
const OFFSET_M: f64 = 0.005;
/// The host timer's period, in microseconds: 100 times faster than the 10 Hz it stands
/// for. Simulated time comes from the tick count, not from this.
const TIMER_US: libc::suseconds_t = 1000;

type Line = heapless::String<320>;

/// Ticks raised by the timer interrupt. 32-bit: a Cortex-M4 has no 64-bit atomics.
static TICKS: AtomicU32 = AtomicU32::new(0);

/// The timer interrupt: counts the tick and returns. The control cycle runs in the
/// loop it wakes (`pause` returns), so the handler never touches the controller.
extern "C" fn timer_isr(_signal: libc::c_int) {
    TICKS.fetch_add(1, Ordering::Release);
}

fn out(s: &str) {
    let mut b = s.as_bytes();
    while !b.is_empty() {
        // SAFETY: `b` is a valid buffer of `b.len()` bytes for the duration of the call.
        let n = unsafe { libc::write(1, b.as_ptr().cast(), b.len()) };
        if n > 0 {
            b = &b[n as usize..];
        } else if n < 0 && unsafe { *libc::__errno_location() } == libc::EINTR {
            continue;
        } else {
            return;
        }
    }
}

fn outf(line: &mut Line, args: core::fmt::Arguments<'_>) {
    line.clear();
    let _ = line.write_fmt(args);
    let _ = line.push('\n');
    out(line);
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    out("panic\n");
    // SAFETY: ending the process is always sound.
    unsafe { libc::_exit(101) }
}

/// The precompiled `core` for this host target carries unwind tables that name the
/// personality routine; with panic = "abort" it is never called.
#[no_mangle]
pub extern "C" fn rust_eh_personality() {}

/// Starts (`us > 0`) or stops (`us = 0`) the periodic timer.
fn set_timer(us: libc::suseconds_t) {
    let tv = libc::timeval {
        tv_sec: 0,
        tv_usec: us,
    };
    let itv = libc::itimerval {
        it_interval: tv,
        it_value: tv,
    };
    // SAFETY: plain syscalls on values we own; the handler only touches an atomic.
    unsafe {
        if us > 0 {
            libc::signal(
                libc::SIGALRM,
                timer_isr as extern "C" fn(libc::c_int) as libc::sighandler_t,
            );
        }
        libc::setitimer(libc::ITIMER_REAL, &itv, core::ptr::null_mut());
    }
}

/// Stack measurement: run a job on a static stack of its own, painted with a
/// pattern, and find the deepest word it overwrote.
mod stack {
    use core::cell::UnsafeCell;
    use core::mem::MaybeUninit;

    /// 64 KiB: far more than a step needs, enough for the on-board design (~21 KiB).
    const WORDS: usize = 8 * 1024;
    const PAINT: u64 = 0xA5A5_A5A5_A5A5_A5A5;

    struct Shared<T>(UnsafeCell<T>);
    // SAFETY: single-threaded program; the timer is off while this module runs.
    unsafe impl<T> Sync for Shared<T> {}

    static STACK: Shared<[u64; WORDS]> = Shared(UnsafeCell::new([0; WORDS]));
    static MAIN: Shared<MaybeUninit<libc::ucontext_t>> =
        Shared(UnsafeCell::new(MaybeUninit::uninit()));
    static JOB_CTX: Shared<MaybeUninit<libc::ucontext_t>> =
        Shared(UnsafeCell::new(MaybeUninit::uninit()));
    static JOB: Shared<Option<*mut (dyn FnMut() + 'static)>> = Shared(UnsafeCell::new(None));

    extern "C" fn trampoline() {
        // SAFETY: `measure` set JOB to a closure that outlives this call.
        unsafe {
            if let Some(job) = (*JOB.0.get()).take() {
                (*job)();
            }
        }
    }

    /// Bytes of the painted stack `job` touched (including the trampoline's
    /// frame), or None if it could not run or overflowed the region.
    pub fn measure(job: &mut dyn FnMut()) -> Option<usize> {
        // SAFETY: single-threaded, timer off; the closure lives until swapcontext returns,
        // after which JOB is None again. The stack region is a static we own.
        unsafe {
            let stack = &mut *STACK.0.get();
            for w in stack.iter_mut() {
                core::ptr::write_volatile(w, PAINT);
            }
            let job: *mut (dyn FnMut() + '_) = job;
            *JOB.0.get() = Some(core::mem::transmute::<
                *mut (dyn FnMut() + '_),
                *mut (dyn FnMut() + 'static),
            >(job));
            let main = (*MAIN.0.get()).as_mut_ptr();
            let ctx = (*JOB_CTX.0.get()).as_mut_ptr();
            core::ptr::write_bytes(ctx, 0, 1);
            if libc::getcontext(ctx) != 0 {
                return None;
            }
            (*ctx).uc_stack.ss_sp = stack.as_mut_ptr().cast();
            (*ctx).uc_stack.ss_size = WORDS * 8;
            (*ctx).uc_link = main;
            libc::makecontext(ctx, trampoline, 0);
            if libc::swapcontext(main, ctx) != 0 {
                return None;
            }
            *JOB.0.get() = None;
            // The stack grows down: the first word from the bottom that lost its paint.
            let first = stack
                .iter()
                .position(|w| core::ptr::read_volatile(w) != PAINT)?;
            if first == 0 {
                return None;
            }
            Some((WORDS - first) * 8)
        }
    }
}

fn parse_cycles(argc: i32, argv: *const *const libc::c_char) -> Option<u64> {
    if argc < 2 || argv.is_null() {
        return None;
    }
    // SAFETY: the C runtime passes argc valid NUL-terminated strings in argv.
    let arg = unsafe { core::ffi::CStr::from_ptr(*argv.add(1)) };
    let mut n: u64 = 0;
    for &b in arg.to_bytes() {
        if !b.is_ascii_digit() {
            return None;
        }
        n = n.checked_mul(10)?.checked_add(u64::from(b - b'0'))?;
    }
    Some(n)
}

/// The C entry point (no std runtime): flies the port example and prints its cycle trace.
#[no_mangle]
pub extern "C" fn main(argc: i32, argv: *const *const libc::c_char) -> i32 {
    let mut line = Line::new();
    let cycles = parse_cycles(argc, argv).unwrap_or(DEFAULT_CYCLES);

    // Gains designed on board, in f64, once at boot (no_std CARE); fsw-design --gains
    // on the ground gives the same numbers to flash instead.
    let cfg = ControllerConfig::paper(FormationParams::default(), TargetRoot::Far);
    let ctl = match Controller::new(&cfg) {
        Ok(c) => c,
        Err(_) => {
            out("gain design failed\n");
            return 1;
        }
    };
    let g = *ctl.gains();
    outf(
        &mut line,
        format_args!(
            "gains target=far rho_ref_m={:.12} mu_bar_am2={:.12} k=[{:e}, {:e}, {:e}, {:e}, {:e}, {:e}]",
            g.rho_ref_m, g.mu_bar_am2, g.k[0], g.k[1], g.k[2], g.k[3], g.k[4], g.k[5]
        ),
    );

    let mut x0 = ctl.x_bar();
    x0[2] += OFFSET_M;

    // Stack of one step, on a painted stack of its own (timer not started yet).
    {
        let base = stack::measure(&mut || {
            core::hint::black_box(0u32);
        });
        let mut probe = ctl.clone();
        let mut s = PlantState {
            param_hash: cfg.params.hash(),
            ..PlantState::default()
        };
        s.set_state_array(x0);
        let f64_step = stack::measure(&mut || {
            core::hint::black_box(probe.step(Some(core::hint::black_box(&s)), 0));
        });
        let mut probe32 = ctl.clone().into_law::<f32>();
        let f32_step = stack::measure(&mut || {
            core::hint::black_box(probe32.step(Some(core::hint::black_box(&s)), 0));
        });
        let plant = ModelPlant::new(cfg.params, x0, cfg.period_ns, SUBSTEPS);
        let mut probe = ctl.clone();
        let cycle = stack::measure(&mut || {
            let mut clock = TickClock::new(cfg.period_ns);
            let mut hk = LastHousekeeping::default();
            core::hint::black_box(run_cycle(
                &mut probe,
                &mut clock,
                &mut &plant,
                &mut &plant,
                &mut hk,
            ));
        });
        let design = stack::measure(&mut || {
            core::hint::black_box(Controller::new(core::hint::black_box(&cfg)).is_ok());
        });
        let b = base.unwrap_or(0);
        let net = |v: Option<usize>| v.map_or(-1, |v| v as i64 - b as i64);
        outf(
            &mut line,
            format_args!(
                "stack bytes (net of the {b}-byte trampoline): step_f64={} step_f32={} run_cycle={} design_on_board={}",
                net(f64_step),
                net(f32_step),
                net(cycle),
                net(design)
            ),
        );
    }

    let mut c64 = ctl.clone();
    let mut c32 = ctl.into_law::<f32>();
    let mut p64 = ModelPlant::new(cfg.params, x0, cfg.period_ns, SUBSTEPS);
    let mut p32 = p64.clone();
    let mut hk64 = LastHousekeeping::default();
    let mut hk32 = LastHousekeeping::default();
    let mut clock = TickClock::new(cfg.period_ns);
    let mut max_diff_m = 0.0f64;
    let mut late = 0u32;

    let mut done = 0u32;
    TICKS.store(0, Ordering::Relaxed);
    set_timer(TIMER_US);
    let mut k: u64 = 0;
    while k < cycles {
        let ticks = TICKS.load(Ordering::Acquire);
        if ticks == done {
            // wfi: sleep until the next interrupt.
            // SAFETY: pause only waits for a signal.
            unsafe { libc::pause() };
            continue;
        }
        if ticks.wrapping_sub(done) > 1 {
            late += 1;
        }
        done = done.wrapping_add(1);

        // The control cycle of tick k, then the world moves one period.
        clock.set_tick(k);
        let c = run_cycle(&mut c64, &mut clock, &mut &p64, &mut &p64, &mut hk64);
        if let Some(cmd) = &c.command {
            outf(&mut line, format_args!("cmd k={k} {}", CommandLine(cmd)));
        }
        let _ = run_cycle(&mut c32, &mut clock, &mut &p32, &mut &p32, &mut hk32);
        if p64.advance().is_err() || p32.advance().is_err() {
            set_timer(0);
            outf(
                &mut line,
                format_args!("plant left the model after cycle {k}"),
            );
            return 2;
        }
        let d = libm::fabs(p32.state()[2] - p64.state()[2]);
        max_diff_m = max_diff_m.max(d);
        k += 1;
        if k.is_multiple_of(100) {
            outf(
                &mut line,
                format_args!(
                    "f32 k={k} rho_f64_m={:.12} rho_f32_m={:.12} diff_m={:.3e}",
                    p64.state()[2],
                    p32.state()[2],
                    d
                ),
            );
        }
    }
    set_timer(0);
    let rho_ref = c64.gains().rho_ref_m;
    outf(
        &mut line,
        format_args!(
            "summary cycles={cycles} t_s={:.1} rho_err_f64_m={:.3e} rho_err_f32_m={:.3e} max_f32_f64_diff_m={:.3e} mode_f64={} mode_f32={} rejects={}",
            p64.t_ns() as f64 * 1e-9,
            p64.state()[2] - rho_ref,
            p32.state()[2] - rho_ref,
            max_diff_m,
            hk64.0.mode,
            hk32.0.mode,
            hk64.0.rejects.total() + hk32.0.rejects.total(),
        ),
    );
    outf(
        &mut line,
        format_args!(
            "timer period_us={TIMER_US} ticks={} late_cycles={late}",
            TICKS.load(Ordering::Relaxed)
        ),
    );
    0
}
