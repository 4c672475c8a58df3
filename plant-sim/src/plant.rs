//! The assembled plant: truth model + integrator + coil + sensor on an integer clock.
//!
//! This module owns one control period of the simulated world, the unit the
//! plant process repeats: take the latest dipole command, drive the coil over
//! the period, integrate the truth (Eqs. 4-7, or the frozen-image model's 26-element
//! state of [`crate::frozen_image`]) with the coil's applied dipole mu(t) (held
//! constant for the ideal coil: zero-order hold), land exactly on the tick, and
//! measure. Whichever truth flies, the sensors see its (theta1, theta2, rho, u1, u2,
//! u3), so the fsw flies either unchanged. Time is an integer count of nanoseconds; seconds are derived from it
//! for each interval, never summed.
//!
//! ```
//! use interfaces::{scenario::Scenario, FormationParams};
//! use plant_sim::{plant::Plant, truth::Truth};
//! let sc = Scenario::default();
//! let x0 = Truth::new(sc.formation)?.equilibrium_state(0.6201);
//! let mut plant = Plant::new(sc.formation, &sc.coil, &sc.sensor, &sc.plant, sc.run.seed, x0)?;
//! plant.command(0.2212)?;
//! plant.advance_to(100_000_000)?; // one 0.1 s period
//! assert_eq!(plant.t_ns(), 100_000_000);
//! # Ok::<(), plant_sim::PlantError>(())
//! ```

use crate::coil::Coil;
use crate::disturbance::Disturbance;
use crate::error::PlantError;
use crate::frozen_image::{self, FrozenImageTruth, STATE_LEN};
use crate::integrator::{Integrator, Stats};
use crate::rng::derive_seed;
use crate::sensor::{Measurement, Sensor};
use crate::truth::Truth;
use interfaces::files::telemetry::FROZEN_IMAGE_CELLS;
use interfaces::scenario::{CoilConfig, PlantConfig, SensorConfig};
use interfaces::FormationParams;

/// Stream salts: the coil and the sensor draw independent noise from one run seed.
const SALT_COIL: u64 = 0xC011;
const SALT_SENSOR: u64 = 0x5E45;
const SALT_ACCEL: u64 = 0xACCE1;

/// The frozen-image truth in flight: the model, its integrator and its 3-D state.
#[derive(Debug, Clone)]
struct FrozenImage {
    truth: FrozenImageTruth,
    integrator: Integrator<STATE_LEN>,
    y: [f64; STATE_LEN],
}

/// The simulated formation with its hardware.
#[derive(Debug, Clone)]
pub struct Plant {
    truth: Truth,
    integrator: Integrator<6>,
    /// The frozen-image truth when it flies (boxed: the paper plant stays small); `x`
    /// is then its sensors' derivation, refreshed at every tick.
    frozen: Option<Box<FrozenImage>>,
    coil: Coil,
    sensor: Sensor,
    /// The truth's held random acceleration (`[truth] accel_noise_m_s2`; off by default).
    disturbance: Option<Disturbance>,
    x: [f64; 6],
    t_ns: u64,
}

impl Plant {
    /// A plant at t = 0 in state `x0` (checked against the model's domain), with
    /// every configuration refused by key if out of range.
    pub fn new(
        params: FormationParams,
        coil: &CoilConfig,
        sensor: &SensorConfig,
        plant: &PlantConfig,
        seed: u64,
        x0: [f64; 6],
    ) -> Result<Self, PlantError> {
        let truth = Truth::new(params)?;
        truth.deriv(&x0, params.mu_bar_am2)?;
        Ok(Self {
            truth,
            integrator: Integrator::from_config(plant)?,
            coil: Coil::new(coil, params.mu_bar_am2, derive_seed(seed, SALT_COIL))?,
            sensor: Sensor::new(sensor, derive_seed(seed, SALT_SENSOR))?,
            frozen: None,
            disturbance: None,
            x: x0,
            t_ns: 0,
        })
    }

    /// A plant at t = 0 flying the frozen-image truth `model` from its 3-D state `y0`
    /// (see [`FrozenImageTruth::initial_state`]); the paper's `Truth` of `params` stays
    /// for what needs the design model's geometry.
    pub fn new_frozen_image(
        params: FormationParams,
        coil: &CoilConfig,
        sensor: &SensorConfig,
        plant: &PlantConfig,
        seed: u64,
        model: FrozenImageTruth,
        y0: [f64; STATE_LEN],
    ) -> Result<Self, PlantError> {
        let truth = Truth::new(params)?;
        model.deriv(&y0, params.mu_bar_am2)?;
        let x0 = frozen_image::relative_state(&y0)?;
        Ok(Self {
            truth,
            integrator: Integrator::from_config(plant)?,
            frozen: Some(Box::new(FrozenImage {
                truth: model,
                integrator: Integrator::from_config(plant)?,
                y: y0,
            })),
            coil: Coil::new(coil, params.mu_bar_am2, derive_seed(seed, SALT_COIL))?,
            sensor: Sensor::new(sensor, derive_seed(seed, SALT_SENSOR))?,
            disturbance: None,
            x: x0,
            t_ns: 0,
        })
    }

    /// Adds the truth's random relative acceleration along b1, b2, b3 (see
    /// [`crate::disturbance`]), drawn from its own stream of `seed`; a zero one changes
    /// nothing, not even the integration steps.
    pub fn with_disturbance(
        mut self,
        accel_noise_m_s2: f64,
        control_period_ns: u64,
        seed: u64,
    ) -> Result<Self, PlantError> {
        let d = Disturbance::new(
            accel_noise_m_s2,
            control_period_ns,
            derive_seed(seed, SALT_ACCEL),
        )?;
        self.disturbance = (!d.is_off()).then_some(d);
        Ok(self)
    }

    /// A fresh dipole command, stamped with the plant's current time.
    pub fn command(&mut self, mu_cmd_am2: f64) -> Result<(), PlantError> {
        self.coil.command(mu_cmd_am2, self.t_ns)
    }

    /// Advances the world to `t1_ns`. On error nothing changes (state, time and
    /// coil stay at the start of the interval) and the error says where the
    /// trajectory left the model (contact, range, non-finite).
    pub fn advance_to(&mut self, t1_ns: u64) -> Result<Stats, PlantError> {
        if t1_ns < self.t_ns {
            return Err(PlantError::TimeWentBackwards {
                last_ns: self.t_ns,
                given_ns: t1_ns,
            });
        }
        let mut coil = self.coil.clone();
        let seg = coil.drive(self.t_ns, t1_ns)?;
        if let Some(f) = self.frozen.as_mut() {
            let mut y = f.y;
            let mut integ = f.integrator;
            let model = &f.truth;
            let stats = integ.advance(
                &mut y,
                self.t_ns as f64 * 1e-9,
                t1_ns as f64 * 1e-9,
                |t, y| model.deriv(y, seg.dipole_am2(t)),
            )?;
            // At the tick, between calls to `advance`, never inside a step: the
            // integrator's slow drift of |q| is reset where it cannot bend a step.
            frozen_image::renormalize_quaternions(&mut y);
            let x = frozen_image::relative_state(&y)?;
            f.y = y;
            f.integrator = integ;
            self.coil = coil;
            self.x = x;
            self.t_ns = t1_ns;
            return Ok(stats);
        }
        let mut x = self.x;
        let mut integ = self.integrator;
        let truth = &self.truth;
        let stats = match &self.disturbance {
            None => integ.advance(
                &mut x,
                self.t_ns as f64 * 1e-9,
                t1_ns as f64 * 1e-9,
                |t, x| truth.deriv(x, seg.dipole_am2(t)),
            )?,
            // The acceleration is piecewise constant on the control-period grid: integrate
            // each piece apart, so that no step straddles a jump.
            Some(d) => {
                let mut total = Stats::default();
                d.for_each_piece(self.t_ns, t1_ns, |a_ns, b_ns, acc| {
                    let s =
                        integ.advance(&mut x, a_ns as f64 * 1e-9, b_ns as f64 * 1e-9, |t, x| {
                            let mut dx = truth.deriv(x, seg.dipole_am2(t))?;
                            for (d, a) in dx[3..].iter_mut().zip(acc) {
                                *d += a;
                            }
                            Ok(dx)
                        })?;
                    total.accepted += s.accepted;
                    total.rejected += s.rejected;
                    total.evaluations += s.evaluations;
                    Ok::<(), PlantError>(())
                })?;
                total
            }
        };
        self.coil = coil;
        self.integrator = integ;
        self.x = x;
        self.t_ns = t1_ns;
        Ok(stats)
    }

    /// What the FSW reads now.
    pub fn measure(&mut self) -> Measurement {
        self.sensor.measure(&self.x, self.coil.applied_dipole_am2())
    }

    /// The truth state [theta1, theta2, rho, u1, u2, u3] (under the frozen-image truth,
    /// derived from its 3-D state as the sensors derive it).
    pub fn state(&self) -> &[f64; 6] {
        &self.x
    }

    /// The frozen-image truth, when it flies.
    pub fn frozen_image(&self) -> Option<&FrozenImageTruth> {
        self.frozen.as_deref().map(|f| &f.truth)
    }

    /// The frozen-image truth's 3-D state, when it flies (see [`crate::frozen_image::model`]).
    pub fn frozen_image_state(&self) -> Option<&[f64; STATE_LEN]> {
        self.frozen.as_deref().map(|f| &f.y)
    }

    /// The frozen-image telemetry cells now, in the order of
    /// `interfaces::files::telemetry::FROZEN_IMAGE_COLUMNS` (attitudes, gap, lateral
    /// offset, centre of mass, rho); NaN where the geometry cannot be evaluated; `None`
    /// under the paper's truth.
    pub fn frozen_image_cells(&self) -> Option<[f64; FROZEN_IMAGE_CELLS]> {
        let f = self.frozen.as_deref()?;
        let Ok(o) = f.truth.outputs(&f.y) else {
            return Some([f64::NAN; FROZEN_IMAGE_CELLS]);
        };
        let mut c = [0.0; FROZEN_IMAGE_CELLS];
        c[0..3].copy_from_slice(&o.att1_rad);
        c[3..6].copy_from_slice(&o.att2_rad);
        c[6] = o.gap_m;
        c[7] = o.lateral_m;
        c[8..11].copy_from_slice(&o.com_m);
        c[11..14].copy_from_slice(&o.rel_m);
        Some(c)
    }

    /// Simulated time, in nanoseconds.
    pub fn t_ns(&self) -> u64 {
        self.t_ns
    }

    /// The truth model.
    pub fn truth(&self) -> &Truth {
        &self.truth
    }

    /// The sensor (what it measures).
    pub fn sensor(&self) -> &Sensor {
        &self.sensor
    }

    /// The coil (current, voltage, watchdog flag for telemetry).
    pub fn coil(&self) -> &Coil {
        &self.coil
    }
}
