//! [`WaitMode`]: how a [`Link`](super::Link) waits for its peer's next sample,
//! and the one parser of `FLUXPIN_WAIT` that both processes use.
//!
//! This module owns the wait strategy's names, its default and its spin
//! budget. The strategies:
//!
//! - [`WaitMode::Hybrid`] (the default): spin on the subscriber for at most
//!   [`HYBRID_SPIN_BUDGET`], then block on the peer's iceoryx2 event. The spin
//!   adapts: it doubles after a spin that won and halves (to [`HYBRID_MIN_SPIN`])
//!   after one that lost. Alone on
//!   two cores a lockstep answer arrives within a few microseconds, inside the
//!   spin, so no process ever sleeps and pays the wake-up of an idle virtual
//!   CPU (measured ~90 us a cycle on these machines, 10x the work of the
//!   cycle). With more pairs than cores the peer is often not running; then
//!   the spin gives up its core after the budget (yielding meanwhile) and
//!   the wait blocks like [`WaitMode::Event`], so a crowded machine is shared
//!   instead of burnt.
//! - [`WaitMode::BusyPoll`]: spin (with a yield every 64 polls) until the
//!   sample or the timeout. Lowest latency, burns a core for the whole run.
//! - [`WaitMode::Event`]: block on the peer's event at once (every cycle pays
//!   a wake-up).
//!
//! The sample data never depends on the strategy: lockstep telemetry is
//! byte-identical under all three (a SIL test holds it to that).

use core::fmt;
use core::str::FromStr;
use std::time::Duration;

/// Environment variable both processes read once at start: `hybrid` (or unset
/// or empty: the default), `busy` or `event`. Anything else is refused by name.
pub const WAIT_ENV: &str = "FLUXPIN_WAIT";

/// How long a [`WaitMode::Hybrid`] wait spins before it blocks.
///
/// Long enough to cover a lockstep peer's turnaround (a few us of arithmetic
/// plus one iceoryx2 hop) with a wide margin for a preempted peer, short
/// enough that a waiting process whose peer has no core gives its own core
/// back within a scheduler tick's fraction.
pub const HYBRID_SPIN_BUDGET: Duration = Duration::from_micros(200);

/// The shortest spin an adaptive [`WaitMode::Hybrid`] wait shrinks to after its
/// spins keep losing (the peer not running): about one lockstep answer of a peer
/// that is running, so a wait that could win cheaply still tries.
pub const HYBRID_MIN_SPIN: Duration = Duration::from_micros(5);

/// How a [`Link`](super::Link) waits for the next sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub enum WaitMode {
    /// Spin on the subscriber (lowest latency, burns a core).
    BusyPoll,
    /// Block on the peer's event service, waking on every "new sample" notification.
    Event,
    /// Spin for [`HYBRID_SPIN_BUDGET`], then block on the peer's event service.
    #[default]
    Hybrid,
}

impl WaitMode {
    /// Every mode, the default first.
    pub const ALL: [WaitMode; 3] = [WaitMode::Hybrid, WaitMode::BusyPoll, WaitMode::Event];

    /// The `FLUXPIN_WAIT` value that selects this mode: `hybrid`, `busy` or `event`.
    pub const fn as_str(self) -> &'static str {
        match self {
            WaitMode::BusyPoll => "busy",
            WaitMode::Event => "event",
            WaitMode::Hybrid => "hybrid",
        }
    }

    /// True when the wait may block on the peer's event (and so needs a listener).
    pub const fn uses_listener(self) -> bool {
        matches!(self, WaitMode::Event | WaitMode::Hybrid)
    }

    /// How long this mode spins before it blocks: zero for `event`, the whole
    /// timeout for `busy`, [`HYBRID_SPIN_BUDGET`] for `hybrid`.
    pub const fn spin_budget(self) -> Duration {
        match self {
            WaitMode::BusyPoll => Duration::MAX,
            WaitMode::Event => Duration::ZERO,
            WaitMode::Hybrid => HYBRID_SPIN_BUDGET,
        }
    }

    /// Parses a `FLUXPIN_WAIT` value; the empty string is the default.
    pub fn parse(value: &str) -> Result<Self, WaitModeError> {
        match value {
            "" => Ok(WaitMode::default()),
            "hybrid" => Ok(WaitMode::Hybrid),
            "busy" => Ok(WaitMode::BusyPoll),
            "event" => Ok(WaitMode::Event),
            other => Err(WaitModeError {
                value: other.to_owned(),
            }),
        }
    }

    /// Reads [`WAIT_ENV`] (unset: the default). A value that is not valid
    /// UTF-8 or not one of the three names is refused.
    pub fn from_env() -> Result<Self, WaitModeError> {
        match std::env::var_os(WAIT_ENV) {
            None => Ok(WaitMode::default()),
            Some(v) => match v.to_str() {
                Some(s) => Self::parse(s),
                None => Err(WaitModeError {
                    value: v.to_string_lossy().into_owned(),
                }),
            },
        }
    }
}

impl fmt::Display for WaitMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for WaitMode {
    type Err = WaitModeError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

/// A `FLUXPIN_WAIT` value that names no wait mode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WaitModeError {
    /// The value that was given.
    pub value: String,
}

impl fmt::Display for WaitModeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{WAIT_ENV} = {:?} refused: allowed \"hybrid\" (the default), \"busy\" or \"event\"",
            self.value
        )
    }
}

impl core::error::Error for WaitModeError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_the_default_is_hybrid() {
        for m in WaitMode::ALL {
            assert_eq!(WaitMode::parse(m.as_str()), Ok(m));
            assert_eq!(m.to_string().parse::<WaitMode>(), Ok(m));
        }
        assert_eq!(WaitMode::default(), WaitMode::Hybrid);
        assert_eq!(WaitMode::parse(""), Ok(WaitMode::Hybrid));
    }

    #[test]
    fn unknown_values_are_refused_by_name() {
        for bad in ["bsy", "Busy", "EVENT", " hybrid", "poll", "spin", "1"] {
            let e = WaitMode::parse(bad).unwrap_err();
            let msg = e.to_string();
            assert!(msg.contains(WAIT_ENV), "{msg}");
            assert!(msg.contains(&format!("{bad:?}")), "{msg}");
            assert!(
                msg.contains("\"hybrid\"") && msg.contains("\"busy\"") && msg.contains("\"event\"")
            );
        }
    }

    #[test]
    fn budgets_order_the_modes() {
        assert_eq!(WaitMode::Event.spin_budget(), Duration::ZERO);
        assert!(WaitMode::Hybrid.spin_budget() > Duration::ZERO);
        assert!(WaitMode::BusyPoll.spin_budget() > Duration::from_secs(3600));
        assert!(WaitMode::Hybrid.uses_listener() && WaitMode::Event.uses_listener());
        assert!(!WaitMode::BusyPoll.uses_listener());
    }
}
