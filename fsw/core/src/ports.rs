//! The fsw core's I/O seams: what a runner, or a board, plugs the controller into.
//!
//! This module owns the shape of one fixed-rate control cycle and the four
//! small traits it is written against; it owns no I/O. The Linux runner's
//! iceoryx2 link implements them in `ports_ipc` (std), the in-memory
//! design-model plant of [`crate::ports_sim`] implements them for host tests
//! and the `#![no_std]` example in `fsw/nostd-check`, and a board implements
//! them with its peripherals (see `deploy/embedded/README.md`):
//!
//! - [`StateSource`]: the newest [`PlantState`] (sensor fusion output), or none;
//! - [`DipoleSink`]: applies a [`DipoleCommand`] (coil current loop / PWM);
//! - [`Clock`]: the time the cycle is judged at, an integer count of ns;
//! - [`HousekeepingSink`]: where the counters go (telemetry downlink, log).
//!
//! [`run_cycle`] is the cycle itself: clock, state, [`FlightCore::step`],
//! command out, housekeeping out. It never panics and never allocates; a port
//! that fails is reported in the [`Cycle`] it returns, and the cycle still
//! commands (a failed state read is a stale cycle: the core holds or goes to
//! SafeHold, as it would without a sample).
//!
//! ```
//! use fsw_core::control::{Controller, ControllerConfig};
//! use fsw_core::ports::{run_cycle, NoHousekeeping, TickClock};
//! use fsw_core::ports_sim::ModelPlant;
//! use interfaces::FormationParams;
//! let cfg = ControllerConfig::paper(FormationParams::default(), fsw_core::design::TargetRoot::Far);
//! let mut ctl = Controller::new(&cfg)?;
//! let mut x0 = ctl.x_bar();
//! x0[2] += 0.005;
//! let mut plant = ModelPlant::new(cfg.params, x0, cfg.period_ns, 10);
//! let mut clock = TickClock::new(cfg.period_ns);
//! for k in 0..10 {
//!     clock.set_tick(k);
//!     let c = run_cycle(&mut ctl, &mut clock, &mut &plant, &mut &plant, &mut NoHousekeeping);
//!     assert!(c.fault.is_none() && c.had_state);
//!     plant.advance();
//! }
//! # Ok::<(), fsw_core::control::ConfigError>(())
//! ```

use crate::control::{Controller, Scalar};
use core::convert::Infallible;
use core::fmt;
use interfaces::{DipoleCommand, Housekeeping, PlantState};

/// Where the cycle's state comes from (a sensor pipeline, a link to a simulator).
pub trait StateSource {
    /// Why a read failed.
    type Error;
    /// The newest state, if a new one arrived since the last call (`None`: a stale cycle).
    fn latest_state(&mut self) -> Result<Option<PlantState>, Self::Error>;
    /// True when `e` means the run is over (a termination request, a closed link) rather
    /// than a failed read: the cycle then ends without a step. Default: never.
    #[inline]
    fn ends_run(&self, _e: &Self::Error) -> bool {
        false
    }
}

/// Where the cycle's command goes (a coil driver, a link to a simulator).
pub trait DipoleSink {
    /// Why applying failed.
    type Error;
    /// Applies (or publishes) one command.
    fn apply(&mut self, cmd: &DipoleCommand) -> Result<(), Self::Error>;
}

/// The time a cycle is judged at, in ns (simulated `seq x period` in lockstep, a
/// hardware timer's count on a board, CLOCK_MONOTONIC in the real-time runner).
pub trait Clock {
    /// Now, in nanoseconds. `newest` is the state this cycle read, if any: a lockstep
    /// clock takes the time from it ([`LockstepClock`]), a timer ignores it.
    fn now_ns(&mut self, newest: Option<&PlantState>) -> u64;
    /// A free-running stopwatch in ns for the cycle's own timing ([`CycleTiming`]), or
    /// `None` where the port has none (then nothing is timed and nothing is paid).
    #[inline]
    fn stopwatch_ns(&mut self) -> Option<u64> {
        None
    }
}

/// A source of one state, handed out once: a cycle fed by its caller (a board's link
/// frame, a flight log's record).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OnceState(pub Option<PlantState>);

impl StateSource for OnceState {
    type Error = Infallible;
    #[inline]
    fn latest_state(&mut self) -> Result<Option<PlantState>, Self::Error> {
        Ok(self.0.take())
    }
}

/// A sink that keeps the last command, for its caller to send on (after the cycle is
/// timed, or to compare with a recorded one).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct KeepCommand(pub DipoleCommand);

impl DipoleSink for KeepCommand {
    type Error = Infallible;
    #[inline]
    fn apply(&mut self, cmd: &DipoleCommand) -> Result<(), Self::Error> {
        self.0 = *cmd;
        Ok(())
    }
}

/// `seq` of a lockstep command sent on a stale cycle: it answers no state, so a
/// lockstep plant (restarted or late) never takes it for the answer to its state `k`.
pub const NO_STATE_SEQ: u64 = u64::MAX;

/// Where housekeeping goes after each cycle.
pub trait HousekeepingSink {
    /// Why publishing failed.
    type Error;
    /// Publishes the counters after a cycle.
    fn publish(&mut self, hk: &Housekeeping) -> Result<(), Self::Error>;
}

/// What a cycle runs: a [`Controller<S>`], its law in f64 or f32.
pub trait FlightCore {
    /// One control cycle; see [`Controller::step`].
    fn step(&mut self, state: Option<&PlantState>, now_ns: u64) -> DipoleCommand;
    /// Housekeeping counters so far.
    fn housekeeping(&self) -> &Housekeeping;
}

impl<S: Scalar> FlightCore for Controller<S> {
    #[inline]
    fn step(&mut self, state: Option<&PlantState>, now_ns: u64) -> DipoleCommand {
        Controller::step(self, state, now_ns)
    }
    fn housekeeping(&self) -> &Housekeeping {
        Controller::housekeeping(self)
    }
}

/// A port that failed during a cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PortFault<ES, ED, EH> {
    /// The state read failed; the cycle ran as a stale one.
    State(ES),
    /// The command could not be applied.
    Dipole(ED),
    /// Housekeeping could not be published.
    Housekeeping(EH),
}

impl<ES: fmt::Display, ED: fmt::Display, EH: fmt::Display> fmt::Display for PortFault<ES, ED, EH> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PortFault::State(e) => write!(f, "state source: {e}"),
            PortFault::Dipole(e) => write!(f, "dipole sink: {e}"),
            PortFault::Housekeeping(e) => write!(f, "housekeeping sink: {e}"),
        }
    }
}

impl<ES, ED, EH> core::error::Error for PortFault<ES, ED, EH>
where
    ES: fmt::Debug + fmt::Display,
    ED: fmt::Debug + fmt::Display,
    EH: fmt::Debug + fmt::Display,
{
}

/// Wall-clock figures of one cycle, from [`Clock::stopwatch_ns`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CycleTiming {
    /// Time spent in the state read (in lockstep: the wait for the plant), in ns.
    pub wait_ns: u64,
    /// Time spent in [`FlightCore::step`], in ns.
    pub step_ns: u64,
    /// Step, command out and housekeeping out, in ns.
    pub cycle_ns: u64,
}

/// What one cycle did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cycle<ES, ED, EH> {
    /// The command computed (and, unless `fault` says otherwise, applied); `None` when
    /// the cycle ended without a step (`end_of_run`).
    pub command: Option<DipoleCommand>,
    /// The time the cycle was judged at, in ns (0 when it ended without a step).
    pub now_ns: u64,
    /// A new state was read this cycle.
    pub had_state: bool,
    /// The run is over: the plant's last state (flagged [`PlantState::FLAG_END_OF_RUN`],
    /// which needs no answer) or a source that said so ([`StateSource::ends_run`]).
    /// Nothing was stepped, applied or published.
    pub end_of_run: bool,
    /// The first port that failed, if any.
    pub fault: Option<PortFault<ES, ED, EH>>,
    /// The cycle's timing, when the clock has a stopwatch.
    pub timing: Option<CycleTiming>,
}

/// One fixed-rate control cycle: the newest state from `state`, now from `clock`,
/// `core.step`, the command to `dipole`, the counters to `hk`.
///
/// Call it once per timer tick (from the tick's interrupt, from the loop the interrupt
/// wakes, or from a lockstep loop): every runner flies this function, the Linux
/// runner in lockstep and real time, the soak, the port example and the board.
/// Never panics, never allocates. A state flagged end-of-run, or a read error the
/// source calls the end of the run, ends the cycle before the step.
pub fn run_cycle<C, Clk, Src, Snk, Hk>(
    core: &mut C,
    clock: &mut Clk,
    state: &mut Src,
    dipole: &mut Snk,
    hk: &mut Hk,
) -> Cycle<Src::Error, Snk::Error, Hk::Error>
where
    C: FlightCore + ?Sized,
    Clk: Clock + ?Sized,
    Src: StateSource + ?Sized,
    Snk: DipoleSink + ?Sized,
    Hk: HousekeepingSink + ?Sized,
{
    let t_read = clock.stopwatch_ns();
    let mut fault = None;
    let got = match state.latest_state() {
        Ok(s) => s,
        Err(e) => {
            let ends = state.ends_run(&e);
            fault = Some(PortFault::State(e));
            if ends {
                return Cycle {
                    command: None,
                    now_ns: 0,
                    had_state: false,
                    end_of_run: true,
                    fault,
                    timing: None,
                };
            }
            None
        }
    };
    if got.is_some_and(|s| s.flags & PlantState::FLAG_END_OF_RUN != 0) {
        return Cycle {
            command: None,
            now_ns: 0,
            had_state: true,
            end_of_run: true,
            fault,
            timing: None,
        };
    }
    let t_step = clock.stopwatch_ns();
    let now_ns = clock.now_ns(got.as_ref());
    let command = core.step(got.as_ref(), now_ns);
    let t_stepped = clock.stopwatch_ns();
    if let Err(e) = dipole.apply(&command) {
        fault.get_or_insert(PortFault::Dipole(e));
    }
    if let Err(e) = hk.publish(core.housekeeping()) {
        fault.get_or_insert(PortFault::Housekeeping(e));
    }
    let timing = match (t_read, t_step, t_stepped, clock.stopwatch_ns()) {
        (Some(a), Some(b), Some(c), Some(d)) => Some(CycleTiming {
            wait_ns: b.saturating_sub(a),
            step_ns: c.saturating_sub(b),
            cycle_ns: d.saturating_sub(b),
        }),
        _ => None,
    };
    Cycle {
        command: Some(command),
        now_ns,
        had_state: got.is_some(),
        end_of_run: false,
        fault,
        timing,
    }
}

/// Lockstep time: a state is judged at its simulated time `seq x period`; a stale
/// cycle at the last state's. Nothing is summed in floating point, so time never drifts.
#[derive(Debug, Clone, Copy)]
pub struct LockstepClock {
    /// The control period, in ns.
    pub period_ns: u64,
    /// The sequence number of the last state read (0 before the first).
    pub last_seq: u64,
    stopwatch: Option<fn() -> u64>,
}

impl LockstepClock {
    /// A lockstep clock with period `period_ns`, before its first state, without a stopwatch.
    pub const fn new(period_ns: u64) -> Self {
        Self {
            period_ns,
            last_seq: 0,
            stopwatch: None,
        }
    }
    /// Times every cycle with `stopwatch` (a monotonic count of ns).
    pub const fn with_stopwatch(mut self, stopwatch: fn() -> u64) -> Self {
        self.stopwatch = Some(stopwatch);
        self
    }
}

impl Clock for LockstepClock {
    #[inline]
    fn now_ns(&mut self, newest: Option<&PlantState>) -> u64 {
        if let Some(s) = newest {
            self.last_seq = s.seq;
        }
        self.last_seq.saturating_mul(self.period_ns)
    }
    #[inline]
    fn stopwatch_ns(&mut self) -> Option<u64> {
        self.stopwatch.map(|f| f())
    }
}

/// A clock set from outside before each cycle: the real-time runner's wake-up time.
#[derive(Debug, Clone, Copy)]
pub struct SetClock {
    /// The time the next cycle is judged at, in ns.
    pub now_ns: u64,
    stopwatch: Option<fn() -> u64>,
}

impl SetClock {
    /// A clock reading `now_ns` until set again, timing cycles with `stopwatch` if given.
    pub const fn new(now_ns: u64, stopwatch: Option<fn() -> u64>) -> Self {
        Self { now_ns, stopwatch }
    }
}

impl Clock for SetClock {
    #[inline]
    fn now_ns(&mut self, _: Option<&PlantState>) -> u64 {
        self.now_ns
    }
    #[inline]
    fn stopwatch_ns(&mut self) -> Option<u64> {
        self.stopwatch.map(|f| f())
    }
}

/// A fixed-rate clock driven by a tick counter: now = tick x period.
///
/// The timer interrupt (or the lockstep loop) sets the tick; nothing is summed in
/// floating point, so time never drifts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickClock {
    /// The control period, in ns.
    pub period_ns: u64,
    /// Ticks since start.
    pub tick: u64,
}

impl TickClock {
    /// Tick 0 of a clock with period `period_ns`.
    pub const fn new(period_ns: u64) -> Self {
        Self { period_ns, tick: 0 }
    }
    /// Sets the tick count (from the timer's counter).
    pub fn set_tick(&mut self, tick: u64) {
        self.tick = tick;
    }
}

impl Clock for TickClock {
    #[inline]
    fn now_ns(&mut self, _: Option<&PlantState>) -> u64 {
        self.tick.saturating_mul(self.period_ns)
    }
}

/// A housekeeping sink that drops everything (a port without telemetry yet).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NoHousekeeping;

/// An optional sink: `None` publishes nowhere (a runner whose service could not be opened).
impl<T: HousekeepingSink> HousekeepingSink for Option<T> {
    type Error = T::Error;
    fn publish(&mut self, hk: &Housekeeping) -> Result<(), T::Error> {
        match self {
            Some(sink) => sink.publish(hk),
            None => Ok(()),
        }
    }
}

impl HousekeepingSink for NoHousekeeping {
    type Error = Infallible;
    fn publish(&mut self, _: &Housekeeping) -> Result<(), Infallible> {
        Ok(())
    }
}

/// A one-state mailbox: the state a caller in the same thread handed over, read once.
/// With [`LastCommand`] it joins a cycle to a simulator in the same process (a
/// campaign's in-process lockstep run): the caller puts state k in, runs the cycle,
/// takes command k out.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OneState(pub Option<PlantState>);

impl StateSource for OneState {
    type Error = Infallible;
    fn latest_state(&mut self) -> Result<Option<PlantState>, Infallible> {
        Ok(self.0.take())
    }
}

/// Keeps the last command a cycle applied, for the caller to take ([`OneState`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LastCommand(pub Option<DipoleCommand>);

impl DipoleSink for LastCommand {
    type Error = Infallible;
    fn apply(&mut self, cmd: &DipoleCommand) -> Result<(), Infallible> {
        self.0 = Some(*cmd);
        Ok(())
    }
}

/// Keeps the last housekeeping record (for a background task to downlink).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LastHousekeeping(pub Housekeeping);

impl HousekeepingSink for LastHousekeeping {
    type Error = Infallible;
    fn publish(&mut self, hk: &Housekeeping) -> Result<(), Infallible> {
        self.0 = *hk;
        Ok(())
    }
}

/// One command as a text line, the same on every build: `seq=.. t_ns=.. mode=.. flags=..
/// mu_bits=<f64 bits, hex> mu=<A m^2>`. The bits make a comparison of two runs exact.
#[derive(Debug, Clone, Copy)]
pub struct CommandLine<'a>(pub &'a DipoleCommand);

impl fmt::Display for CommandLine<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let c = self.0;
        write!(
            f,
            "seq={} t_ns={} mode={} flags={:#x} mu_bits={:016x} mu={:.12e}",
            c.seq,
            c.t_ns,
            c.mode,
            c.flags,
            c.mu_fp_am2.to_bits(),
            c.mu_fp_am2
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::ControllerConfig;
    use crate::design::TargetRoot;
    use interfaces::{FormationParams, FswMode};
    use std::prelude::rust_2021::*;

    struct Failing;
    impl StateSource for Failing {
        type Error = &'static str;
        fn latest_state(&mut self) -> Result<Option<PlantState>, &'static str> {
            Err("bus error")
        }
    }
    impl DipoleSink for Failing {
        type Error = &'static str;
        fn apply(&mut self, _: &DipoleCommand) -> Result<(), &'static str> {
            Err("driver fault")
        }
    }

    #[test]
    fn a_failed_read_is_a_stale_cycle_that_still_commands() {
        let cfg = ControllerConfig::paper(FormationParams::default(), TargetRoot::Far);
        let mut ctl = Controller::new(&cfg).unwrap();
        let mut clock = TickClock::new(cfg.period_ns);
        clock.set_tick(3);
        let c = run_cycle(
            &mut ctl,
            &mut clock,
            &mut Failing,
            &mut Failing,
            &mut NoHousekeeping,
        );
        assert_eq!(c.now_ns, 300_000_000);
        assert!(!c.had_state);
        assert_eq!(c.fault, Some(PortFault::State("bus error")));
        let cmd = c.command.expect("a stale cycle still commands");
        assert_eq!(cmd.mode(), Ok(FswMode::Standby));
        assert_eq!(cmd.mu_fp_am2, ctl.gains().mu_bar_am2);
        assert_eq!(
            ctl.housekeeping()
                .rejects
                .get(interfaces::RejectReason::Stale),
            1
        );
    }

    #[test]
    fn the_plants_last_state_and_a_closed_source_end_the_cycle_without_a_step() {
        let cfg = ControllerConfig::paper(FormationParams::default(), TargetRoot::Far);
        let mut ctl = Controller::new(&cfg).unwrap();
        let last = PlantState {
            flags: PlantState::FLAG_END_OF_RUN,
            ..PlantState::default()
        };
        struct Once(Option<PlantState>);
        impl StateSource for Once {
            type Error = &'static str;
            fn latest_state(&mut self) -> Result<Option<PlantState>, &'static str> {
                self.0.take().map(Some).ok_or("closed")
            }
            fn ends_run(&self, e: &&'static str) -> bool {
                *e == "closed"
            }
        }
        let mut src = Once(Some(last));
        let mut clock = LockstepClock::new(cfg.period_ns);
        let c = run_cycle(
            &mut ctl,
            &mut clock,
            &mut src,
            &mut Failing,
            &mut NoHousekeeping,
        );
        assert!(c.end_of_run && c.had_state && c.command.is_none() && c.fault.is_none());
        let c = run_cycle(
            &mut ctl,
            &mut clock,
            &mut src,
            &mut Failing,
            &mut NoHousekeeping,
        );
        assert!(c.end_of_run && !c.had_state && c.command.is_none());
        assert_eq!(c.fault, Some(PortFault::State("closed")));
        // Nothing was stepped: no cycle counted, nothing applied (the sink would fail).
        assert_eq!(ctl.housekeeping().cycles, 0);
    }

    #[test]
    fn lockstep_time_is_the_states_and_a_stale_cycle_keeps_the_last() {
        let mut clock = LockstepClock::new(100_000_000);
        assert_eq!(clock.stopwatch_ns(), None);
        let s = PlantState {
            seq: 42,
            ..PlantState::default()
        };
        assert_eq!(clock.now_ns(Some(&s)), 4_200_000_000);
        assert_eq!(clock.now_ns(None), 4_200_000_000);
        let mut timed = LockstepClock::new(1).with_stopwatch(|| 7);
        assert_eq!(timed.stopwatch_ns(), Some(7));
    }
}
