//! The Fluxpin processor-in-the-loop firmware: the fsw core on the board, behind its host link.
//!
//! Boot: instruction counter, stack paint, the host link (`host_link::init`: the
//! semihosting FIFOs sil names, else UART0 with its receive interrupt); a
//! [`Kind::Hello`] frame names the formation this firmware was built for. The host
//! (`fsw-board`, the bridge to iceoryx2) answers with [`Kind::Config`]; the board designs
//! its gains (`Controller::new`, timed), times one re-design about the same target (so
//! the re-design figure exists without a manoeuvre) and answers [`Kind::Ready`].
//!
//! Then one lockstep cycle per [`Kind::State`] frame: `fsw_core::ports::run_cycle` at
//! t = seq x period, exactly as the Linux runner steps, answered by a
//! [`Kind::Command`] frame. A [`Kind::Tick`] (the host's deadline passed without a
//! good state frame) is a stale cycle: the core holds its last command or goes to
//! SafeHold, as it would without a sample; its command answers no state. Ground
//! commands ([`Kind::Ground`]) are taken on arrival, i.e. before the next step, through
//! the core's on-board schedule (`fsw_core::schedule::Schedule::take`, the Linux fsw's
//! entry point, judged at the fsw time the frame carries) and acknowledged; a
//! time-tagged one waits in the board's schedule and runs before the step of the first
//! cycle at or after its time (`Schedule::run_due`, not on a stale lockstep cycle, as on
//! the host), acknowledged again then (an [`Kind::Ack`] answering no frame). A
//! `schedule_list` is answered with its [`Kind::Ack`] and then a [`Kind::Schedule`] frame
//! (every slot), from which the host builds the Linux fsw's `schedule` packet. The
//! schedule is empty at every boot.
//!
//! Each step is measured (the instruction counter) and judged against its budget, the
//! control period at the MCU's clock the Config frame names (`fsw_core::rate`, the
//! Linux real-time loop's rule): the step's time and an overrun go into the core's
//! housekeeping and into the Command frame, from which the host sends overrun events. A frame that fails its CRC or framing is counted and dropped; it is
//! never decoded into a value. [`Kind::End`]: a [`Kind::Report`] and a semihosting exit.
//!
//! Replay (`sil replay --fsw-target qemu`): a [`Kind::Replay`] frame is one cycle of a
//! flight log at the clock reading it carries (a real-time run's clock is in no state),
//! and [`Kind::Supervise`] does what the host's runner did between steps (a resync, the
//! SafeHold of a lost plant); ground commands come as [`Kind::Ground`], in log order.
//!
//! With `[nav] filter = "kalman"` (the Config frame carries the filter's configuration)
//! the board flies the host's flight core, `fsw_core::nav::NavStage` in front of the
//! controller, in f64 whatever the law's scalar: the filter's cost is inside each
//! cycle's instruction count, and every Command frame carries the cycle's estimate (the
//! host writes it to estimate.csv).
#![deny(missing_docs)]
#![no_std]
#![no_main]

use fsw_core::interfaces;
use cortex_m_rt::{entry, exception};
use fluxpin_board::{host_link, icount, stack, uart, FORMATION};
use fsw_core::commands::CommandCounters;
use fsw_core::interfaces::CommandAck;
use fsw_core::rate;
use fsw_core::schedule::{Happened, Listing, Origin, Schedule};
use fsw_core::control::Scalar;
use fsw_core::control::{Controller, ControllerConfig};
use fsw_core::design::TargetRoot;
use fsw_core::frame::{
    self, BoardConfig, CommandReply, Deframer, Hello, Kind, LinkCounters, Ready, Report,
    ScheduleNote, Supervise,
};
use fsw_core::lqr::LqrWeights;
use fsw_core::nav::{NavRecord, NavStage};
use fsw_core::ports::{
    run_cycle, Clock, FlightCore, KeepCommand, LockstepClock, NoHousekeeping, OnceState,
    SetClock, NO_STATE_SEQ,
};
use fsw_core::interfaces::{DipoleCommand, PlantState};
use panic_semihosting as _;

#[exception]
unsafe fn DefaultHandler(irqn: i16) {
    if irqn == uart::RX_IRQ as i16 {
        uart::on_rx_interrupt();
    }
}

/// The law in use (`[control] law_scalar`): one controller, its law in f64 or f32.
enum Core {
    F64(Controller),
    F32(Controller<f32>),
}

/// Runs `$body` with `$c` bound to the controller in use, whatever its law's scalar.
macro_rules! with_core {
    ($core:expr, $c:ident => $body:expr) => {
        match $core {
            Core::F64($c) => $body,
            Core::F32($c) => $body,
        }
    };
}

/// The flight core of one cycle: the controller, behind the filter when there is one
/// (the same pair `fsw_core::nav::Navigated` makes on the host, borrowed apart here because
/// the law's scalar is chosen at run time).
struct Flight<'a, S: Scalar> {
    ctl: &'a mut Controller<S>,
    nav: Option<&'a mut NavStage>,
}

impl<S: Scalar> FlightCore for Flight<'_, S> {
    fn step(&mut self, state: Option<&PlantState>, now_ns: u64) -> DipoleCommand {
        match self.nav.as_mut() {
            Some(n) => n.step(self.ctl, state, now_ns),
            None => self.ctl.step(state, now_ns),
        }
    }
    fn housekeeping(&self) -> &interfaces::Housekeeping {
        self.ctl.housekeeping()
    }
}

struct Board {
    tx_seq: u16,
    rx: LinkCounters,
    last_rx_seq: Option<u16>,
    core: Option<Core>,
    nav: Option<NavStage>,
    clock: LockstepClock,
    commands: CommandCounters,
    stale_ticks: u64,
    design_stack: u32,
    redesign_max: u64,
    /// Time-tagged commands waiting for their cycle (empty at boot).
    schedule: Schedule,
    /// A replay of a real-time log: the first cycle's clock, the origin of run time.
    rt_start_ns: Option<u64>,
    /// The control period, ns: a step's budget.
    period_ns: u64,
    /// The MCU clock the step is judged at, Hz (the Config frame's).
    mcu_clock_hz: u64,
}

/// Sends one frame with the next link sequence of `tx_seq` (a free function, so that a
/// frame goes out while the schedule and the controller are borrowed).
fn send_frame(tx_seq: &mut u16, kind: Kind, answers: u16, body: &[u8]) {
    let mut out = [0u8; frame::MAX_FRAME];
    if let Some(n) = frame::encode(kind, *tx_seq, answers, body, &mut out) {
        host_link::write(&out[..n]);
        *tx_seq = tx_seq.wrapping_add(1);
    }
}

/// A command's acknowledgement with its schedule note, then, for a `schedule_list`, the
/// schedule's slots (the host builds the `schedule` packet from them), both answering
/// `answers`.
fn send_ack(
    tx_seq: &mut u16,
    answers: u16,
    ack: &CommandAck,
    note: &ScheduleNote,
    listing: Option<&Listing>,
) {
    let mut b = [0u8; frame::ACK_LEN];
    frame::put_ack_noted(ack, note, &mut b);
    send_frame(tx_seq, Kind::Ack, answers, &b);
    if let Some(l) = listing {
        let mut b = [0u8; frame::LISTING_LEN];
        frame::put_listing(l, &mut b);
        send_frame(tx_seq, Kind::Schedule, answers, &b);
    }
}

impl Board {
    fn send(&mut self, kind: Kind, answers: u16, body: &[u8]) {
        send_frame(&mut self.tx_seq, kind, answers, body);
    }

    fn configure(&mut self, c: &BoardConfig, answers: u16) {
        let mut ready = Ready::default();
        let mut cfg = ControllerConfig::paper(
            FORMATION,
            if c.target_far {
                TargetRoot::Far
            } else {
                TargetRoot::Near
            },
        );
        cfg.enabled = c.enabled;
        cfg.weights = c.weights.map(|(q_diag, r)| LqrWeights { q_diag, r });
        cfg.period_ns = c.period_ns;
        cfg.mu_min_am2 = c.mu_min_am2;
        cfg.mu_max_am2 = c.mu_max_am2;
        cfg.safehold_after_bad_cycles = c.safehold_after_bad_cycles;
        cfg.regulate_after_good_cycles = c.regulate_after_good_cycles;
        cfg.max_state_age_ns = c.max_state_age_ns;
        cfg.max_future_ns = c.max_future_ns;
        cfg.max_seq_step = c.max_seq_step;
        cfg.safehold_predict_ns = c.safehold_predict_ns;
        cfg.integral = c.integral;
        self.period_ns = c.period_ns;
        self.mcu_clock_hz = c.mcu_clock_hz;
        let nav = c.nav.map(|n| NavStage::new(&n.config(FORMATION)));
        if let Some(Err(e)) = &nav {
            ready.status = 1;
            let mut t: heapless::String<{ frame::READY_TEXT_LEN }> = heapless::String::new();
            let _ = core::fmt::write(&mut t, format_args!("navigation filter: {e}"));
            ready.set_text(&t);
        } else if c.param_hash != FORMATION.hash() {
            ready.status = 2;
            let mut t: heapless::String<{ frame::READY_TEXT_LEN }> = heapless::String::new();
            let _ = core::fmt::write(
                &mut t,
                format_args!(
                    "firmware built for formation {:#018x}, host flies {:#018x}",
                    FORMATION.hash(),
                    c.param_hash
                ),
            );
            ready.set_text(&t);
        } else {
            stack::paint();
            let t0 = icount::now();
            let made = Controller::new(&cfg);
            ready.design_instructions = icount::instructions_since(t0);
            match made {
                Ok(ctl) => {
                    // One re-design about the target, the path a manoeuvre's scheduled K takes.
                    let mut probe = ctl.clone();
                    let t1 = icount::now();
                    let _ = probe.set_target_rho(ctl.gains().rho_ref_m);
                    ready.redesign_instructions = icount::instructions_since(t1);
                    self.design_stack = stack::high_water_bytes();
                    ready.design_stack_bytes = self.design_stack;
                    ready.k = ctl.gains().k;
                    ready.rho_ref_m = ctl.gains().rho_ref_m;
                    ready.mu_bar_am2 = ctl.gains().mu_bar_am2;
                    self.clock = LockstepClock::new(cfg.period_ns);
                    self.nav = nav.and_then(Result::ok);
                    self.core = Some(if c.law_f32 {
                        Core::F32(ctl.into_law::<f32>())
                    } else {
                        Core::F64(ctl)
                    });
                    // Flight stack is measured from here on.
                    stack::paint();
                }
                Err(e) => {
                    ready.status = 1;
                    let mut t: heapless::String<{ frame::READY_TEXT_LEN }> =
                        heapless::String::new();
                    let _ = core::fmt::write(&mut t, format_args!("{e}"));
                    ready.set_text(&t);
                }
            }
        }
        let mut b = [0u8; Ready::LEN];
        ready.put(&mut b);
        self.send(Kind::Ready, answers, &b);
    }

    /// One cycle: a state (Some) or a stale tick (None), at the lockstep clock.
    fn cycle(&mut self, state: Option<PlantState>, answers: u16) {
        let mut clock = self.clock;
        // The cycle's run time, as the bridge stamps its ground frames: seq x period. A
        // stale lockstep cycle runs no scheduled command (the host's does not either).
        let mut probe = self.clock;
        let due_t_ns = state.as_ref().map(|s| probe.now_ns(Some(s)));
        self.run_due(due_t_ns);
        self.cycle_on(&mut clock, state, true, answers);
        self.clock = clock;
    }

    /// Runs every scheduled command due at run time `t_ns` (none when `None`), each
    /// acknowledged as it runs, before the cycle's step.
    fn run_due(&mut self, t_ns: Option<u64>) {
        let (Some(t_ns), Some(core)) = (t_ns, self.core.as_mut()) else {
            return;
        };
        with_core!(core, c => {
            let cycle = c.housekeeping().cycles;
            while let Some(o) = self.schedule.run_due(c, t_ns, cycle, &mut self.commands) {
                let note = o.ran.map_or(ScheduleNote::default(), |e| ScheduleNote {
                    what: ScheduleNote::EXECUTED,
                    schedule_id: e.id,
                    exec_time_s: e.exec_time_s,
                });
                // The listing as it stands when the scheduled schedule_list runs.
                let listing = (o.happened == Happened::Listed).then(|| self.schedule.listing());
                send_ack(&mut self.tx_seq, 0, &o.ack, &note, listing.as_ref());
            }
        });
    }

    /// One cycle on `clock`; `stale_answers_nothing`: a stale command carries NO_STATE_SEQ.
    fn cycle_on<C: Clock>(
        &mut self,
        clock: &mut C,
        state: Option<PlantState>,
        stale_answers_nothing: bool,
        answers: u16,
    ) {
        let Some(core) = self.core.as_mut() else {
            return;
        };
        let designed_before = with_core!(&*core, c => c.reference().designed_at_m);
        let t0 = icount::now();
        let mut src = OnceState(state);
        let mut sink = KeepCommand::default();
        let nav = self.nav.as_mut();
        let c = with_core!(&mut *core, c => {
            let mut flight = Flight { ctl: c, nav };
            run_cycle(&mut flight, clock, &mut src, &mut sink, &mut NoHousekeeping).command
        });
        let instructions = icount::instructions_since(t0);
        // The step against its budget, the control period at the MCU's clock: the core's
        // rule, which the Linux fsw's real-time loop judges by the wall clock. The step
        // starts at its tick (lockstep has no wall deadline), so it is due at 0.
        let step_ns = rate::cycles_to_ns(instructions, self.mcu_clock_hz);
        let overran = rate::judge(0, step_ns, self.period_ns).is_some();
        with_core!(&mut *core, c => {
            c.record_step_time(step_ns);
            if overran {
                c.record_overrun();
            }
        });
        // The bridge never forwards the plant's end-of-run state: every cycle here steps.
        let Some(mut cmd) = c else {
            return;
        };
        if state.is_none() && stale_answers_nothing {
            cmd.seq = NO_STATE_SEQ;
        }
        let (designed_after, rho_ref_m, mu_ref_am2) = with_core!(&*core, c => (
            c.reference().designed_at_m,
            c.gains().rho_ref_m,
            c.gains().mu_bar_am2
        ));
        let redesigned = designed_after.to_bits() != designed_before.to_bits();
        if redesigned {
            self.redesign_max = self.redesign_max.max(instructions);
        }
        let reply = CommandReply {
            cmd,
            instructions,
            redesigned,
            step_ns,
            overran,
            rho_ref_m,
            mu_ref_am2,
            nav: self
                .nav
                .as_ref()
                .map_or(NavRecord::default(), |n| *n.record()),
        };
        let mut b = [0u8; CommandReply::LEN];
        reply.put(&mut b);
        self.send(Kind::Command, answers, &b);
    }

    /// What the host's runner did to the core between steps, done here.
    fn supervise(&mut self, body: &[u8]) {
        let (Some(core), Some(a)) = (self.core.as_mut(), Supervise::from_u8(body[0])) else {
            self.rx.malformed += 1;
            return;
        };
        with_core!(core, c => match a {
            Supervise::Resync => c.resync(),
            Supervise::EnterSafehold => {
                c.enter_safehold();
            }
        });
    }

    fn ground(&mut self, body: &[u8], answers: u16) {
        let Some(core) = self.core.as_mut() else {
            return;
        };
        let (cmd, t_ns) = frame::get_ground(body);
        let o = with_core!(core, c => {
            let cycle = c.housekeeping().cycles;
            self.schedule
                .take(c, &cmd, Origin::default(), t_ns, cycle, &mut self.commands)
        });
        let note = match o.happened {
            Happened::Inserted(e) => ScheduleNote {
                what: ScheduleNote::INSERTED,
                schedule_id: e.id,
                exec_time_s: e.exec_time_s,
            },
            Happened::Deleted(e) => ScheduleNote {
                what: ScheduleNote::DELETED,
                schedule_id: e.id,
                exec_time_s: e.exec_time_s,
            },
            Happened::Nothing | Happened::Listed => ScheduleNote::default(),
        };
        let listing = (o.happened == Happened::Listed).then(|| self.schedule.listing());
        send_ack(&mut self.tx_seq, answers, &o.ack, &note, listing.as_ref());
    }

    fn report(&mut self, answers: u16) {
        let flight = stack::high_water_bytes();
        let hk = self
            .core
            .as_ref()
            .map(|core| with_core!(core, c => *c.housekeeping()))
            .unwrap_or_default();
        let mut link = self.rx;
        link.malformed += u64::from(host_link::overflows());
        let safe = self
            .core
            .as_ref()
            .map(|core| with_core!(core, c => frame::SafeReport::of(c.safe_hold())))
            .unwrap_or_default();
        let r = Report {
            safe,
            hk,
            link,
            stale_ticks: self.stale_ticks,
            stack_bytes_max: self.design_stack.max(flight),
            flight_stack_bytes: flight,
            redesign_instructions_max: self.redesign_max,
            nav: self.nav.as_ref().map_or(Default::default(), |n| {
                let f = n.filter();
                frame::NavCounters {
                    updates: f.updates(),
                    rejected: f.rejected(),
                    restarts: f.restarts(),
                    prediction_errors: n.errors(),
                }
            }),
        };
        let mut b = [0u8; Report::LEN];
        r.put(&mut b);
        self.send(Kind::Report, answers, &b);
    }
}

#[entry]
fn main() -> ! {
    icount::init();
    host_link::init();
    let mut board = Board {
        tx_seq: 0,
        rx: LinkCounters::default(),
        last_rx_seq: None,
        core: None,
        nav: None,
        clock: LockstepClock::new(100_000_000),
        commands: CommandCounters::default(),
        stale_ticks: 0,
        design_stack: 0,
        redesign_max: 0,
        schedule: Schedule::new(),
        rt_start_ns: None,
        period_ns: 100_000_000,
        // Until the Config frame names one: the clock the guide's figures assume.
        mcu_clock_hz: 168_000_000,
    };
    // Read once so that the linker keeps the mark the host checks in the ELF.
    // SAFETY: a read of an initialised static.
    let _mark = unsafe {
        core::ptr::read_volatile(core::ptr::addr_of!(fluxpin_board::FLUXPIN_FORMATION_MARK))
    };
    let mut b = [0u8; Hello::LEN];
    Hello {
        param_hash: FORMATION.hash(),
        protocol: frame::PROTOCOL_VERSION,
    }
    .put(&mut b);
    board.send(Kind::Hello, 0, &b);
    let mut deframer = Deframer::new();
    let mut body = [0u8; frame::MAX_BODY];
    loop {
        let byte = host_link::read_byte();
        let n = match deframer.push(byte) {
            Ok(Some(n)) => n,
            Ok(None) => continue,
            Err(e) => {
                board.rx.refuse(&e);
                continue;
            }
        };
        let (kind, seq, len) = match frame::decode(deframer.block_mut(n)) {
            Ok(f) => {
                body[..f.body.len()].copy_from_slice(f.body);
                (f.kind, f.seq, f.body.len())
            }
            Err(e) => {
                board.rx.refuse(&e);
                continue;
            }
        };
        board.rx.accept(seq, &mut board.last_rx_seq);
        let body = &body[..len];
        match kind {
            Kind::Config => board.configure(&BoardConfig::get(body), seq),
            Kind::State => board.cycle(Some(frame::get_state(body)), seq),
            Kind::Tick => {
                board.stale_ticks += 1;
                board.cycle(None, seq);
            }
            Kind::Ground => board.ground(body, seq),
            Kind::Replay => {
                let r = frame::Replay::get(body);
                // The run time the host's ground side judged at: the clock in lockstep,
                // since the first cycle in real time; none on a stale lockstep cycle.
                let t_ns = if r.stale_answers_nothing {
                    r.state.map(|_| r.now_ns)
                } else {
                    Some(r.now_ns - *board.rt_start_ns.get_or_insert(r.now_ns))
                };
                board.run_due(t_ns);
                let mut clock = SetClock::new(r.now_ns, None);
                board.cycle_on(&mut clock, r.state, r.stale_answers_nothing, seq);
            }
            Kind::Supervise => board.supervise(body),
            Kind::End => {
                board.report(seq);
                cortex_m_semihosting::debug::exit(cortex_m_semihosting::debug::EXIT_SUCCESS);
            }
            // Board-to-host kinds arriving here are a host bug: counted as malformed.
            _ => board.rx.malformed += 1,
        }
    }
}
