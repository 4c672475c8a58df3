//! Zero heap allocations per fsw cycle: the runner's lockstep cycle (receive over
//! iceoryx2, Eq. 10, send, housekeeping, timing row) counted by a global allocator.
//!
//! Only allocations made on the fsw thread while counting is switched on are
//! counted; the plant side runs in another thread of this test.
//!
//! Measured: iceoryx2 0.10's `Publisher::loan_uninit` (under `send_copy`) allocates one
//! 48-byte shared-state `Arc` per sample it loans, so a cycle that publishes a command and
//! a housekeeping sample makes exactly two allocations, both inside iceoryx2. This test
//! pins that: the controller, the runner and the receive path allocate nothing, and the
//! only allocations are iceoryx2's, of that size, one per published sample.

use fsw_core::control::{Controller, ControllerConfig};
use fsw_core::design::TargetRoot;
use fsw_linux::ports_ipc::{LinkSink, LockstepSource};
use fsw_linux::runner::{CycleOutcome, LinkPolicy, Runner};
use interfaces::{FormationParams, PlantState};
use runtime::ipc::{self, FswLink, PlantLink, WaitMode};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::time::Duration;

struct Counting;
thread_local! {
    static ON: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
    static BYTES: Cell<u64> = const { Cell::new(0) };
}

fn count() -> u64 {
    COUNT.with(|c| c.get())
}

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ON.with(|c| c.get()) {
            COUNT.with(|c| c.set(c.get() + 1));
            BYTES.with(|c| c.set(c.get() + l.size() as u64));
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if ON.with(|c| c.get()) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn lockstep_cycle_allocates_nothing() {
    let instance = format!("alloc-{}", std::process::id());
    let params = FormationParams::default();
    let cfg = ControllerConfig::paper(params, TargetRoot::Far);
    let controller = Controller::new(&cfg).unwrap();
    let x_bar = controller.x_bar();
    let n: u64 = 400;
    let inst = instance.clone();
    let plant = std::thread::spawn(move || {
        let node = ipc::node(&format!("alloc-plant-{inst}")).unwrap();
        let link = PlantLink::plant(&node, &inst, WaitMode::Event).unwrap();
        for k in 0..n {
            let mut s = PlantState {
                seq: k,
                t_ns: k * 100_000_000,
                param_hash: params.hash(),
                flags: PlantState::FLAG_LOCKSTEP,
                ..PlantState::default()
            };
            s.set_state_array(x_bar);
            s.rho_m += 1e-3 * (k as f64 * 0.01).sin();
            if k == n - 1 {
                s.flags |= PlantState::FLAG_END_OF_RUN;
            }
            link.send(&s).unwrap();
            if k == n - 1 {
                break; // the end-of-run state needs no answer
            }
            let got = link
                .recv_matching(Duration::from_secs(30), |c| c.seq == k)
                .unwrap();
            assert!(got.is_some(), "no answer to state {k}");
        }
    });
    let node = ipc::node(&format!("alloc-fsw-{instance}")).unwrap();
    let link = FswLink::fsw(&node, &instance, WaitMode::Event).unwrap();
    let hk = ipc::HousekeepingPublisher::open(&node, &instance).ok();
    let timeout = Duration::from_secs(30);
    let mut runner = Runner::new(
        controller,
        LinkPolicy::Lockstep { timeout },
        hk,
        n as usize + 16,
    );
    // With the ground link flying: tm.ccsds, UDP telemetry to a listener, a TC socket
    // polled every cycle (the ground link allocates nothing per cycle either).
    let tm_dir = std::env::temp_dir().join(format!("fluxpin-alloc-{}", std::process::id()));
    std::fs::create_dir_all(&tm_dir).unwrap();
    let rx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let ground_link =
        fsw_linux::ccsds::link::GroundLink::open(&fsw_linux::ccsds::link::LinkConfig {
            tm_file: Some(tm_dir.join("tm.ccsds")),
            tm_udp: Some(rx.local_addr().unwrap()),
            tc_udp: Some("127.0.0.1:0".parse().unwrap()),
            tm_udp_lockstep: true,
            tm_udp_max_hz: 1e5,
            lockstep: true,
            ..Default::default()
        })
        .unwrap();
    runner.core.ground = Some(
        fsw_linux::ground::Ground::new(Vec::new(), None, n as usize + 16)
            .unwrap()
            .with_link(ground_link),
    );
    let mut src = LockstepSource::new(&link, timeout);
    let mut counted_cycles = 0;
    for k in 0..n {
        // Warm up: connections, first samples, lazy statics.
        if k == 20 {
            ON.with(|c| c.set(true));
        }
        let out = runner
            .lockstep_cycle(&mut src, &mut LinkSink(&link))
            .unwrap();
        // Answered cycles publish two samples; the end-of-run state is not answered.
        if k >= 20 && out == CycleOutcome::Answered {
            counted_cycles += 1;
        }
        if out == CycleOutcome::EndOfRun {
            break;
        }
    }
    ON.with(|c| c.set(false));
    plant.join().unwrap();
    let tm = runner
        .core
        .ground
        .as_ref()
        .unwrap()
        .link
        .as_ref()
        .unwrap()
        .tm_counters;
    // Sent or decimated (a lockstep cycle here can outrun the 1e5 Hz rate limit).
    assert!(
        tm.packets > 300 && tm.udp_sent > 30 && tm.udp_sent + tm.udp_decimated == tm.packets,
        "the link flew: {tm:?}"
    );
    std::fs::remove_dir_all(&tm_dir).ok();
    let allocs = count();
    let bytes = BYTES.with(|c| c.get());
    assert!(counted_cycles > 300);
    // Two samples published per cycle (command + housekeeping), one iceoryx2 loan each.
    assert_eq!(
        allocs,
        2 * counted_cycles,
        "{allocs} heap allocations in {counted_cycles} cycles"
    );
    assert_eq!(
        bytes,
        48 * allocs,
        "allocations other than iceoryx2's per-loan Arc"
    );
}

#[test]
fn controller_step_allocates_nothing() {
    let cfg = ControllerConfig::paper(FormationParams::default(), TargetRoot::Far);
    let mut c = Controller::new(&cfg).unwrap();
    let mut s = PlantState {
        param_hash: cfg.params.hash(),
        ..PlantState::default()
    };
    s.set_state_array(c.x_bar());
    let before = count();
    ON.with(|f| f.set(true));
    for k in 0..10_000u64 {
        s.seq = k;
        s.t_ns = k * cfg.period_ns;
        s.rho_m = c.x_bar()[2] + 1e-3 * (k as f64 * 0.01).sin();
        let cmd = c.step(if k % 7 == 3 { None } else { Some(&s) }, s.t_ns);
        assert!(cmd.mu_fp_am2.is_finite());
    }
    // An on-board re-design allocates nothing either.
    c.set_target_rho(0.65).unwrap();
    ON.with(|f| f.set(false));
    assert_eq!(count(), before);
}

#[test]
fn the_navigation_stage_allocates_nothing_per_cycle() {
    // The filter between the sample and Eq. 10 (navigation): prediction (RK4 of Eqs. 4-7,
    // exp(A T), Qd), gated update, the controller on the estimate; relative samples,
    // a stale cycle and a rejected outlier included.
    use fsw_core::nav::{NavConfig, NavStage};
    let params = FormationParams::default();
    let cfg = ControllerConfig::paper(params, TargetRoot::Far);
    let mut ctl = Controller::new(&cfg).unwrap();
    let x_bar = ctl.x_bar();
    let mut nav = NavStage::new(&NavConfig::new(params, 0.1, 1e-5, 1e-5, 1e-6)).unwrap();
    let sample = |k: u64| {
        let mut s = PlantState {
            seq: k,
            t_ns: k * cfg.period_ns,
            param_hash: params.hash(),
            flags: PlantState::FLAG_SPEEDS_ABSENT,
            ..PlantState::default()
        };
        s.set_state_array([
            x_bar[0],
            x_bar[1],
            x_bar[2] + 1e-4,
            f64::NAN,
            f64::NAN,
            f64::NAN,
        ]);
        if k == 150 {
            s.rho_m += 1e-3;
        }
        s
    };
    // Warm up outside the count (first measurement, first design work).
    for k in 0..5 {
        nav.step(&mut ctl, Some(&sample(k)), k * cfg.period_ns);
    }
    ON.with(|c| c.set(true));
    let before = count();
    for k in 5..300 {
        let s = sample(k);
        let st = if k == 100 { None } else { Some(&s) };
        let cmd = nav.step(&mut ctl, st, k * cfg.period_ns);
        assert!(cmd.mu_fp_am2.is_finite());
    }
    let n = count() - before;
    ON.with(|c| c.set(false));
    assert_eq!(n, 0, "allocations in 295 navigated cycles");
    assert!(nav.filter().rejected() >= 1, "the outlier was gated");
}
