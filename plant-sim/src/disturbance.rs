//! The truth's random relative acceleration (`[truth] accel_noise_m_s2`).
//!
//! This module owns the disturbance the navigation filter's process noise models: a
//! relative acceleration along b1, b2 and b3 (independent axes, standard deviation
//! `sigma`), drawn once per control period and held constant over it, added to u1_dot,
//! u2_dot and u3_dot of Eqs. 5-7. Period `k` spans `[k T, (k + 1) T)` of simulated time,
//! the interval over which command `k` is held, in lockstep and in real time alike.
//!
//! Why a value per period index rather than a running stream: the draw of period `k` is a
//! pure function of the run seed and `k`, so it does not depend on how the plant slices
//! time (one advance per control period in lockstep, one per sensor tick in real time),
//! and a run is reproducible bit for bit whichever way it was stepped.
//!
//! ```
//! use plant_sim::disturbance::Disturbance;
//! let d = Disturbance::new(1e-6, 100_000_000, 7)?;
//! assert_eq!(d.accel_m_s2(3), d.accel_m_s2(3));
//! assert_ne!(d.accel_m_s2(3), d.accel_m_s2(4));
//! assert_eq!(Disturbance::new(0.0, 100_000_000, 7)?.accel_m_s2(3), [0.0; 3]);
//! # Ok::<(), plant_sim::PlantError>(())
//! ```

use crate::error::PlantError;
use crate::rng::{derive_seed, Rng};
use interfaces::ranges::truth::ACCEL_NOISE_M_S2;

/// A held random relative acceleration, one draw per control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbance {
    sigma_m_s2: f64,
    period_ns: u64,
    seed: u64,
}

impl Disturbance {
    /// A disturbance of standard deviation `sigma_m_s2` per axis, held over periods of
    /// `period_ns`; refused by key if out of range.
    pub fn new(sigma_m_s2: f64, period_ns: u64, seed: u64) -> Result<Self, PlantError> {
        ACCEL_NOISE_M_S2.check(sigma_m_s2)?;
        Ok(Self {
            sigma_m_s2,
            period_ns: period_ns.max(1),
            seed,
        })
    }

    /// True when the disturbance is zero (the plant then integrates exactly as without it).
    pub fn is_off(&self) -> bool {
        self.sigma_m_s2 == 0.0
    }

    /// The control period, in ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Index of the period that holds time `t_ns`.
    pub fn index_at(&self, t_ns: u64) -> u64 {
        t_ns / self.period_ns
    }

    /// The acceleration held over period `index`, along [b1, b2, b3], in m/s^2.
    pub fn accel_m_s2(&self, index: u64) -> [f64; 3] {
        if self.is_off() {
            return [0.0; 3];
        }
        let mut rng = Rng::new(derive_seed(self.seed, index));
        let s = self.sigma_m_s2;
        [s * rng.normal(), s * rng.normal(), s * rng.normal()]
    }

    /// Splits `[t0_ns, t1_ns)` at period boundaries: calls `f(a_ns, b_ns, accel)` for
    /// each piece in order, with the acceleration held over it.
    pub fn for_each_piece<E>(
        &self,
        t0_ns: u64,
        t1_ns: u64,
        mut f: impl FnMut(u64, u64, [f64; 3]) -> Result<(), E>,
    ) -> Result<(), E> {
        let mut a = t0_ns;
        while a < t1_ns {
            let k = self.index_at(a);
            let end = (k.saturating_add(1))
                .saturating_mul(self.period_ns)
                .min(t1_ns);
            f(a, end, self.accel_m_s2(k))?;
            a = end;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_sized_independent_and_refused_out_of_range() {
        let d = Disturbance::new(2e-6, 100_000_000, 11).unwrap();
        let n = 20_000;
        let mut s2 = [0.0; 3];
        let mut cross = 0.0;
        for k in 0..n {
            let a = d.accel_m_s2(k);
            for i in 0..3 {
                s2[i] += a[i] * a[i];
            }
            cross += a[0] * a[1];
        }
        for v in s2 {
            let sd = (v / n as f64).sqrt();
            assert!((sd - 2e-6).abs() < 0.03 * 2e-6, "{sd}");
        }
        // Independent axes: the correlation of b1 and b2 is within 4 / sqrt(n) of 0.
        let corr = cross / n as f64 / 4e-12;
        assert!(corr.abs() < 4.0 / (n as f64).sqrt(), "{corr}");
        for bad in [-1e-6, f64::NAN, 1.0] {
            let e = Disturbance::new(bad, 100_000_000, 1).unwrap_err();
            assert!(e.to_string().contains("truth.accel_noise_m_s2"), "{e}");
        }
    }

    #[test]
    fn pieces_follow_the_period_grid() {
        let d = Disturbance::new(1e-6, 100, 3).unwrap();
        let mut pieces = Vec::new();
        d.for_each_piece(50, 320, |a, b, acc| {
            pieces.push((a, b, acc));
            Ok::<(), ()>(())
        })
        .unwrap();
        let spans: Vec<(u64, u64)> = pieces.iter().map(|p| (p.0, p.1)).collect();
        assert_eq!(spans, vec![(50, 100), (100, 200), (200, 300), (300, 320)]);
        assert_eq!(pieces[1].2, d.accel_m_s2(1));
        assert_eq!(pieces[3].2, d.accel_m_s2(3));
    }
}
