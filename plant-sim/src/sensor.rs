//! The sensor model: what the FSW reads.
//!
//! This module owns the measurement of the truth state and of the coil dipole:
//! q = [theta1, theta2, rho], u = [u1, u2, u3] and the applied dipole, each with
//! additive Gaussian noise of the standard deviation `SensorConfig` gives. All
//! noise is off by default; when set it is drawn from a seeded generator, so a
//! scenario's telemetry is reproducible bit for bit.
//!
//! ```
//! use interfaces::scenario::{SensorConfig, SensorMode};
//! use plant_sim::sensor::Sensor;
//! let mut sensor = Sensor::new(&SensorConfig::default(), 1)?;
//! let x = [0.0, 0.0, 0.62, 0.0, 6.7e-4, 0.0];
//! let m = sensor.measure(&x, 0.2212);
//! assert_eq!(m.state, x); // noise off: exact
//! # Ok::<(), plant_sim::PlantError>(())
//! ```

use crate::error::PlantError;
use crate::rng::Rng;
use interfaces::scenario::{SensorConfig, SensorMode};

/// One measurement, in the truth state's order and units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// [theta1 rad, theta2 rad, rho m, u1 m/s, u2 m/s, u3 m/s]; in `relative` mode the
    /// three speeds are absent (NaN).
    pub state: [f64; 6],
    /// Measured coil dipole, in A m^2.
    pub dipole_am2: f64,
}

/// The sensor suite with its noise generator.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensor {
    cfg: SensorConfig,
    rng: Rng,
}

impl Sensor {
    /// A sensor with the noise levels of `cfg` (refused by key if negative or non-finite).
    pub fn new(cfg: &SensorConfig, seed: u64) -> Result<Self, PlantError> {
        cfg.validate()?;
        Ok(Self {
            cfg: *cfg,
            rng: Rng::new(seed),
        })
    }

    fn noisy(&mut self, value: f64, sigma: f64) -> f64 {
        // Draw only when a noise is set, so noise-free channels stay exact.
        if sigma > 0.0 {
            value + sigma * self.rng.normal()
        } else {
            value
        }
    }

    /// Whether the speeds u1, u2, u3 are measured (`state` mode), or absent (NaN,
    /// `relative` mode: bearing and range only).
    pub fn measures_speeds(&self) -> bool {
        self.cfg.mode != SensorMode::Relative
    }

    /// Measures truth state `x` and applied dipole `dipole_am2`.
    pub fn measure(&mut self, x: &[f64; 6], dipole_am2: f64) -> Measurement {
        let c = self.cfg;
        let sig = [
            c.angle_noise_rad,
            c.angle_noise_rad,
            c.rho_noise_m,
            c.velocity_noise_m_s,
            c.velocity_noise_m_s,
            c.velocity_noise_m_s,
        ];
        let mut state = *x;
        for (v, s) in state.iter_mut().zip(sig) {
            *v = self.noisy(*v, s);
        }
        if c.mode == SensorMode::Relative {
            // Bearing and range only: no speed is measured (and none is drawn, so the
            // bearing/range noise is the same sequence as in state mode without velocity noise).
            for v in &mut state[3..] {
                *v = f64::NAN;
            }
        }
        let dipole_am2 = self.noisy(dipole_am2, c.dipole_noise_am2);
        Measurement { state, dipole_am2 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_seeded_and_sized() {
        let cfg = SensorConfig {
            rho_noise_m: 1e-3,
            ..SensorConfig::default()
        };
        let x = [0.0, 0.0, 0.62, 0.0, 6.7e-4, 0.0];
        let mut a = Sensor::new(&cfg, 3).unwrap();
        let mut b = Sensor::new(&cfg, 3).unwrap();
        let n = 20_000;
        let mut sum2 = 0.0;
        for _ in 0..n {
            let ma = a.measure(&x, 0.2);
            assert_eq!(ma, b.measure(&x, 0.2));
            assert_eq!(ma.state[0], 0.0);
            assert_eq!(ma.dipole_am2, 0.2);
            sum2 += (ma.state[2] - 0.62).powi(2);
        }
        let sd = (sum2 / n as f64).sqrt();
        assert!((sd - 1e-3).abs() < 3e-5, "{sd}");
        // Relative mode: bearing and range only, speeds absent.
        let rel = SensorConfig {
            mode: SensorMode::Relative,
            ..cfg
        };
        let m = Sensor::new(&rel, 3).unwrap().measure(&x, 0.2);
        assert!(m.state[3..].iter().all(|v| v.is_nan()));
        assert_eq!(m.state[..2], x[..2]);
        assert!((m.state[2] - 0.62).abs() < 1e-2);
        let bad = SensorConfig {
            rho_noise_m: -1.0,
            ..SensorConfig::default()
        };
        let e = Sensor::new(&bad, 1).unwrap_err();
        assert!(e.to_string().contains("sensor.rho_noise_m"), "{e}");
    }
}
