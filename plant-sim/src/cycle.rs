//! One lockstep cycle of the plant side, written once: the `plant-sim` process, `sil
//! bench` and the in-process tests all repeat [`PlantCycle::step`].
//!
//! This module owns the plant's half of the lockstep contract (see
//! [`process`](crate::process)): cycle k measures the world at t_k = k x period and
//! builds state k (the [`PlantState`] the fsw reads: the measurement, the coil's
//! current, the plant's flags: lockstep, coil watchdog and saturation, speeds absent), hands it to whoever answers (iceoryx2, a socket, a
//! controller in the same process), applies the answer to the coil at t_k, takes the
//! telemetry row of t_k, and integrates to t_k+1. Where the answer comes from, what
//! happens while waiting and where the row goes stay with the caller.
//!
//! ```
//! use interfaces::scenario::Scenario;
//! use interfaces::DipoleCommand;
//! use plant_sim::cycle::PlantCycle;
//! let sc = Scenario::default();
//! let mut cycle = PlantCycle::from_scenario(&sc)?;
//! let hash = cycle.param_hash();
//! let done = cycle.step(0, |s| {
//!     Ok::<_, ()>(DipoleCommand { seq: s.seq, param_hash: hash, mu_fp_am2: 0.2212, ..DipoleCommand::default() })
//! }).unwrap();
//! assert_eq!(done.row.seq, 0);
//! assert!(done.advanced.is_ok());
//! assert_eq!(cycle.plant().t_ns(), cycle.period_ns());
//! # Ok::<(), plant_sim::cycle::SetupError>(())
//! ```

use crate::equilibria;
use crate::error::PlantError;
use crate::frozen_image::{self, FrozenImageTruth};
use crate::integrator::Stats;
use crate::plant::Plant;
use interfaces::files::telemetry::Row;
use interfaces::scenario::{RunMode, Scenario, TruthModel};
use interfaces::{DipoleCommand, PlantState};

/// The control period of a scenario, in ns: `round(1e9 / control.rate_hz)`, at least 1
/// (the lockstep step and the hold of the truth's random acceleration alike).
pub fn control_period_ns(sc: &Scenario) -> u64 {
    ((1e9 / sc.control.rate_hz).round() as u64).max(1)
}

/// Why [`PlantCycle::from_scenario`] refused a (valid) scenario: physics, never a range
/// (the scenario's `validate` is the only range table).
#[derive(Debug, Clone, PartialEq)]
pub enum SetupError {
    /// No initial state: no equilibrium of the truth model, or its parameters refused.
    Initial(equilibria::InitialStateError),
    /// The plant refused the initial state (outside the model's domain).
    Plant {
        /// The initial state, [theta1, theta2, rho, u1, u2, u3] (boxed: keeps the
        /// error small).
        x0: Box<[f64; 6]>,
        /// Why.
        error: PlantError,
    },
}

impl std::fmt::Display for SetupError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SetupError::Initial(e) => write!(f, "{e}"),
            SetupError::Plant { x0, error } => {
                write!(f, "initial state x0 = {x0:?} refused: {error}")
            }
        }
    }
}

impl std::error::Error for SetupError {}

/// Why a cycle could not be completed (the world did not move).
#[derive(Debug, Clone, PartialEq)]
pub enum CycleError<E> {
    /// The answer did not come (the caller's error: timeout, transport, signal).
    Answer(E),
    /// The command was computed for another formation parameter set.
    ParamMismatch(ParamMismatch),
}

/// A command computed for another formation parameter set than the plant's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParamMismatch {
    /// The hash the command carries.
    pub fsw_hash: u64,
    /// The plant's.
    pub plant_hash: u64,
}

impl std::fmt::Display for ParamMismatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "command for parameter set {:#018x}, plant has {:#018x}",
            self.fsw_hash, self.plant_hash
        )
    }
}

impl std::error::Error for ParamMismatch {}

/// What one cycle did.
#[derive(Debug, Clone)]
pub struct Cycle {
    /// The command that answered state k.
    pub cmd: DipoleCommand,
    /// The coil driver refused the command (non-finite, time): the previous one holds.
    pub refused: Option<PlantError>,
    /// The telemetry row of t_k, taken after the command (written also when the
    /// integration then fails).
    pub row: Row,
    /// The integration to t_k+1; an error says where the trajectory left the model
    /// (state, time and coil stay at t_k).
    pub advanced: Result<Stats, PlantError>,
}

/// The plant of a run and the rules of its side of a lockstep cycle.
#[derive(Debug, Clone)]
pub struct PlantCycle {
    plant: Plant,
    period_ns: u64,
    param_hash: u64,
    epoch: u64,
    base_flags: u32,
    /// `[sensor] fail_after_s`: from this plant time on, in ns, every state is invalid.
    fail_after_ns: Option<u64>,
}

impl PlantCycle {
    /// The run of a validated scenario at t = 0: x0 = x_bar + `[initial]`, x_bar at the
    /// nominal target root as the FSW believes it; the plant flies the truth (dispersed)
    /// parameters. Also returns rho0, the target equilibrium separation, in metres.
    pub fn setup(sc: &Scenario) -> Result<(Self, f64), SetupError> {
        let (x0, rho0_m) = equilibria::initial_state(sc).map_err(SetupError::Initial)?;
        let plant = match sc.truth.model {
            TruthModel::Paper => Plant::new(
                sc.truth_params(),
                &sc.coil,
                &sc.sensor,
                &sc.plant,
                sc.run.seed,
                x0,
            )
            // The truth's held acceleration, one draw per control period (the command's hold).
            .and_then(|p| {
                p.with_disturbance(
                    sc.truth.accel_noise_m_s2,
                    control_period_ns(sc),
                    sc.run.seed,
                )
            })
            .map_err(|error| SetupError::Plant {
                x0: Box::new(x0),
                error,
            })?,
            TruthModel::FrozenImage => {
                let (cfg, env, att) = frozen_image::from_scenario(sc);
                let params = sc.truth_params();
                // The same root and offsets; Omega the richer truth's own (its orbit's
                // rate at t = 0), as its bodies start turning at it.
                let model = FrozenImageTruth::new(params, &cfg, &env);
                let x0 = model.as_ref().map_or(x0, |m| {
                    m.equilibrium_relative_state(rho0_m, &sc.initial.as_array())
                });
                model
                    .and_then(|m| {
                        let y0 = m.initial_state(&x0, &att)?;
                        Plant::new_frozen_image(
                            params,
                            &sc.coil,
                            &sc.sensor,
                            &sc.plant,
                            sc.run.seed,
                            m,
                            y0,
                        )
                    })
                    .map_err(|error| SetupError::Plant {
                        x0: Box::new(x0),
                        error,
                    })?
            }
        };
        Ok((Self::new(plant, sc), rho0_m))
    }

    /// [`PlantCycle::setup`] without rho0.
    pub fn from_scenario(sc: &Scenario) -> Result<Self, SetupError> {
        Self::setup(sc).map(|(c, _)| c)
    }

    /// `plant` flown at the scenario's control rate, its states stamped with the
    /// scenario's parameter hash and run mode; epoch 0.
    pub fn new(plant: Plant, sc: &Scenario) -> Self {
        let mut c = Self::lockstep(plant, control_period_ns(sc), sc.formation.hash());
        if sc.run.mode == RunMode::Realtime {
            c.base_flags = 0;
        }
        // Validated: 0 ..= run.duration_s, so the conversion is exact enough and bounded.
        c.fail_after_ns = sc.sensor.fail_after_s.map(|s| libm::round(s * 1e9) as u64);
        c
    }

    /// `plant` cycled in lockstep every `period_ns`, its states stamped with
    /// `param_hash` (the formation the fsw must fly); epoch 0. For a plant built
    /// without a scenario file.
    pub fn lockstep(plant: Plant, period_ns: u64, param_hash: u64) -> Self {
        Self {
            plant,
            period_ns,
            param_hash,
            epoch: 0,
            base_flags: PlantState::FLAG_LOCKSTEP,
            fail_after_ns: None,
        }
    }

    /// Stamps every state with `epoch` (the process's start-up mark, so a peer can tell
    /// a restarted plant).
    pub fn with_epoch(mut self, epoch: u64) -> Self {
        self.epoch = epoch;
        self
    }

    /// The control period, in nanoseconds: round(1e9 / rate_hz).
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The formation parameter hash every state carries and every command must carry.
    pub fn param_hash(&self) -> u64 {
        self.param_hash
    }

    /// The epoch every state carries.
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The plant, leaving the cycle (a benchmark drives it alone).
    pub fn into_plant(self) -> Plant {
        self.plant
    }

    /// The plant, to drive it outside a lockstep cycle (real time).
    pub fn plant_mut(&mut self) -> &mut Plant {
        &mut self.plant
    }

    /// Measures the world now and builds the state `seq` stamped `t_ns`, with the run
    /// mode's flags, the coil's, and `extra_flags`.
    pub fn state(&mut self, seq: u64, t_ns: u64, extra_flags: u32) -> PlantState {
        let m = self.plant.measure();
        let coil = self.plant.coil();
        let mut flags = self.base_flags | extra_flags;
        if coil.watchdog_tripped() {
            flags |= PlantState::FLAG_COIL_WATCHDOG_TRIPPED;
        }
        if coil.saturated() {
            flags |= PlantState::FLAG_COIL_SATURATED;
        }
        if !self.plant.sensor().measures_speeds() {
            flags |= PlantState::FLAG_SPEEDS_ABSENT;
        }
        let mut s = PlantState {
            seq,
            t_ns,
            param_hash: self.param_hash,
            epoch: self.epoch,
            mu_measured_am2: m.dipole_am2,
            coil_current_a: coil.current_a(),
            flags,
            ..PlantState::default()
        };
        s.set_state_array(m.state);
        if self
            .fail_after_ns
            .is_some_and(|fail_ns| self.plant.t_ns() >= fail_ns)
        {
            // A failed sensor sends no measurement: the flag says so and NaN makes sure
            // nothing can fly on the numbers. The physics goes on.
            s.flags |= PlantState::FLAG_STATE_INVALID;
            s.set_state_array([f64::NAN; 6]);
        }
        s
    }

    /// Gives `cmd` to the coil now, after the parameter check. `Ok(Some(e))`: the
    /// coil driver refused it and the previous command holds.
    pub fn apply(&mut self, cmd: &DipoleCommand) -> Result<Option<PlantError>, ParamMismatch> {
        if cmd.param_hash != self.param_hash {
            return Err(ParamMismatch {
                fsw_hash: cmd.param_hash,
                plant_hash: self.param_hash,
            });
        }
        Ok(self.plant.command(cmd.mu_fp_am2).err())
    }

    /// The telemetry row of the true state now, row `seq`, with `cmd` (None: no command yet).
    pub fn row(&self, seq: u64, cmd: Option<&DipoleCommand>) -> Row {
        let (mu_cmd_am2, mode, fsw_flags) = match cmd {
            Some(c) => (
                c.mu_fp_am2,
                c.mode().map_or("unknown", |m| m.as_str()),
                c.flags,
            ),
            None => (f64::NAN, "none", 0),
        };
        let coil = self.plant.coil();
        Row {
            t_s: self.plant.t_ns() as f64 / 1e9,
            x: *self.plant.state(),
            mu_cmd_am2,
            mu_applied_am2: coil.applied_dipole_am2(),
            mode,
            seq,
            coil_current_a: coil.current_now_a(),
            watchdog_tripped: coil.watchdog_tripped(),
            fsw_flags,
            frozen_image: self.plant.frozen_image_cells(),
        }
    }

    /// Lockstep cycle `k`: state k at t_k = k x period goes to `answer`; its command
    /// is applied at t_k, the row of t_k taken, and the world integrated to t_k+1. On
    /// an error nothing moved.
    pub fn step<E>(
        &mut self,
        k: u64,
        answer: impl FnOnce(&PlantState) -> Result<DipoleCommand, E>,
    ) -> Result<Cycle, CycleError<E>> {
        let t_k = k * self.period_ns;
        let s = self.state(k, t_k, 0);
        let cmd = answer(&s).map_err(CycleError::Answer)?;
        let refused = self.apply(&cmd).map_err(CycleError::ParamMismatch)?;
        let row = self.row(k, Some(&cmd));
        let advanced = self.plant.advance_to(t_k + self.period_ns);
        Ok(Cycle {
            cmd,
            refused,
            row,
            advanced,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn answer(hash: u64, mu_am2: f64) -> impl FnOnce(&PlantState) -> Result<DipoleCommand, ()> {
        move |s| {
            Ok(DipoleCommand {
                seq: s.seq,
                t_ns: s.t_ns,
                param_hash: hash,
                mu_fp_am2: mu_am2,
                ..DipoleCommand::default()
            })
        }
    }

    #[test]
    fn a_cycle_sends_state_k_applies_its_answer_and_lands_on_the_next_tick() {
        let sc = Scenario::default();
        let mut c = PlantCycle::from_scenario(&sc).unwrap();
        let (period, hash) = (c.period_ns(), c.param_hash());
        let mut seen = None;
        for k in 0..3 {
            c.step(k, answer(hash, 0.25)).unwrap();
        }
        let done = c
            .step(3, |s| {
                seen = Some(*s);
                answer(hash, 0.25)(s)
            })
            .unwrap();
        let s = seen.unwrap();
        assert_eq!((s.seq, s.t_ns, s.param_hash), (3, 3 * period, hash));
        assert_ne!(s.flags & PlantState::FLAG_LOCKSTEP, 0);
        assert_eq!((done.row.seq, done.row.t_s), (3, (3 * period) as f64 / 1e9));
        assert_eq!(done.row.mu_cmd_am2, 0.25);
        assert!(done.refused.is_none() && done.advanced.is_ok());
        assert_eq!(c.plant().t_ns(), 4 * period);
    }

    #[test]
    fn a_foreign_command_moves_nothing_and_a_refused_one_holds_the_last() {
        let sc = Scenario::default();
        let mut c = PlantCycle::from_scenario(&sc).unwrap();
        let hash = c.param_hash();
        let x0 = *c.plant().state();
        let e = c.step(0, answer(hash ^ 1, 0.25)).unwrap_err();
        assert_eq!(
            e,
            CycleError::ParamMismatch(ParamMismatch {
                fsw_hash: hash ^ 1,
                plant_hash: hash
            })
        );
        assert_eq!((c.plant().t_ns(), *c.plant().state()), (0, x0));
        assert_eq!(
            c.step(0, |_| Err::<DipoleCommand, _>(7)).unwrap_err(),
            CycleError::Answer(7)
        );
        assert_eq!(c.plant().t_ns(), 0);

        c.step(0, answer(hash, 0.25)).unwrap();
        let done = c.step(1, answer(hash, f64::NAN)).unwrap();
        assert!(matches!(
            done.refused,
            Some(PlantError::NonFiniteDipole { .. })
        ));
        assert_eq!(done.row.mu_applied_am2, 0.25, "the previous command holds");
        assert!(done.advanced.is_ok());
    }
}
