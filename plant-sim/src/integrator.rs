//! Adaptive Dormand-Prince 8(5,3) integrator (DOP853) on fixed-size arrays.
//!
//! This module owns the numerical integration between control ticks. The
//! method is the explicit Runge-Kutta pair of Hairer, Norsett and Wanner
//! ("Solving ODEs I", 2nd ed., section II.10) with its combined 5th/3rd-order
//! error estimate and step-size control. It works on `[f64; N]`, keeps every
//! stage on the stack (no allocation per step, no stored trajectory) and lands
//! exactly on the end of each interval, so the zero-order hold on the dipole is
//! exact at the tick.
//!
//! Why our own: the `ode_solvers` crate's `Dop853` owns the system, the whole
//! time span and a `Vec` of every output point (its `SolverResult`), which does
//! not fit a plant that is advanced one control period at a time with a
//! changing input, and grows memory for the whole run.
//!
//! ```
//! use plant_sim::integrator::Integrator;
//! // y' = -y from y(0) = 1 to t = 1.
//! let mut integ = Integrator::<1>::new(1e-12, 1e-15)?;
//! let mut y = [1.0];
//! integ.advance(&mut y, 0.0, 1.0, |_t, y| Ok([-y[0]]))?;
//! assert!((y[0] - libm::exp(-1.0)).abs() < 1e-11);
//! # Ok::<(), plant_sim::PlantError>(())
//! ```

// The DOP853 tables are kept digit for digit as published, so they can be
// checked against the source by eye; f64 rounds them.
#![allow(clippy::excessive_precision)]

use crate::error::PlantError;
use interfaces::ranges::{self, Range};
use interfaces::scenario::PlantConfig;

/// Counts of what one call to [`Integrator::advance`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stats {
    /// Accepted steps.
    pub accepted: u32,
    /// Rejected steps (error too large, or a stage left the model's domain).
    pub rejected: u32,
    /// Right-hand-side evaluations.
    pub evaluations: u32,
}

/// The DOP853 integrator state: tolerances and the step-size proposal carried
/// from one interval to the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Integrator<const N: usize> {
    rtol: f64,
    atol: f64,
    /// Step size proposed by the last accepted step, in seconds (0 = none yet).
    h_next_s: f64,
    /// Largest step size, in seconds (infinite = none).
    h_max_s: f64,
    /// Step limit per call to `advance`.
    max_steps: u32,
}

// Dormand-Prince 8(5,3) coefficients (Hairer's dop853.f; also scipy's
// dop853_coefficients). Stage nodes.
const C: [f64; 12] = [
    0.0,
    0.526001519587677318785587544488e-01,
    0.789002279381515978178381316732e-01,
    0.118350341907227396726757197510,
    0.281649658092772603273242802490,
    0.333333333333333333333333333333,
    0.25,
    0.307692307692307692307692307692,
    0.651282051282051282051282051282,
    0.6,
    0.857142857142857142857142857142,
    1.0,
];

// Stage matrix, row i holds a_{i,0..i}; zeros kept for a plain loop.
const A: [[f64; 12]; 12] = {
    let mut a = [[0.0; 12]; 12];
    a[1][0] = 5.26001519587677318785587544488e-2;
    a[2][0] = 1.97250569845378994544595329183e-2;
    a[2][1] = 5.91751709536136983633785987549e-2;
    a[3][0] = 2.95875854768068491816892993775e-2;
    a[3][2] = 8.87627564304205475450678981324e-2;
    a[4][0] = 2.41365134159266685502369798665e-1;
    a[4][2] = -8.84549479328286085344864962717e-1;
    a[4][3] = 9.24834003261792003115737966543e-1;
    a[5][0] = 3.7037037037037037037037037037e-2;
    a[5][3] = 1.70828608729473871279604482173e-1;
    a[5][4] = 1.25467687566822425016691814123e-1;
    a[6][0] = 3.7109375e-2;
    a[6][3] = 1.70252211019544039314978060272e-1;
    a[6][4] = 6.02165389804559606850219397283e-2;
    a[6][5] = -1.7578125e-2;
    a[7][0] = 3.70920001185047927108779319836e-2;
    a[7][3] = 1.70383925712239993810214054705e-1;
    a[7][4] = 1.07262030446373284651809199168e-1;
    a[7][5] = -1.53194377486244017527936158236e-2;
    a[7][6] = 8.27378916381402288758473766002e-3;
    a[8][0] = 6.24110958716075717114429577812e-1;
    a[8][3] = -3.36089262944694129406857109825;
    a[8][4] = -8.68219346841726006818189891453e-1;
    a[8][5] = 2.75920996994467083049415600797e1;
    a[8][6] = 2.01540675504778934086186788979e1;
    a[8][7] = -4.34898841810699588477366255144e1;
    a[9][0] = 4.77662536438264365890433908527e-1;
    a[9][3] = -2.48811461997166764192642586468;
    a[9][4] = -5.90290826836842996371446475743e-1;
    a[9][5] = 2.12300514481811942347288949897e1;
    a[9][6] = 1.52792336328824235832596922938e1;
    a[9][7] = -3.32882109689848629194453265587e1;
    a[9][8] = -2.03312017085086261358222928593e-2;
    a[10][0] = -9.3714243008598732571704021658e-1;
    a[10][3] = 5.18637242884406370830023853209;
    a[10][4] = 1.09143734899672957818500254654;
    a[10][5] = -8.14978701074692612513997267357;
    a[10][6] = -1.85200656599969598641566180701e1;
    a[10][7] = 2.27394870993505042818970056734e1;
    a[10][8] = 2.49360555267965238987089396762;
    a[10][9] = -3.0467644718982195003823669022;
    a[11][0] = 2.27331014751653820792359768449;
    a[11][3] = -1.05344954667372501984066689879e1;
    a[11][4] = -2.00087205822486249909675718444;
    a[11][5] = -1.79589318631187989172765950534e1;
    a[11][6] = 2.79488845294199600508499808837e1;
    a[11][7] = -2.85899827713502369474065508674;
    a[11][8] = -8.87285693353062954433549289258;
    a[11][9] = 1.23605671757943030647266201528e1;
    a[11][10] = 6.43392746015763530355970484046e-1;
    a
};

// 8th-order weights.
const B: [f64; 12] = [
    5.42937341165687622380535766363e-2,
    0.0,
    0.0,
    0.0,
    0.0,
    4.45031289275240888144113950566,
    1.89151789931450038304281599044,
    -5.8012039600105847814672114227,
    3.1116436695781989440891606237e-1,
    -1.52160949662516078556178806805e-1,
    2.01365400804030348374776537501e-1,
    4.47106157277725905176885569043e-2,
];

// 5th-order error weights.
const E5: [f64; 12] = [
    0.1312004499419488073250102996e-1,
    0.0,
    0.0,
    0.0,
    0.0,
    -0.1225156446376204440720569753e1,
    -0.4957589496572501915214079952,
    0.1664377182454986536961530415e1,
    -0.3503288487499736816886487290,
    0.3341791187130174790297318841,
    0.8192320648511571246570742613e-1,
    -0.2235530786388629525884427845e-1,
];

// 3rd-order error weights: B minus the 3rd-order solution's weights.
const E3: [f64; 12] = {
    let mut e = B;
    e[0] -= 0.244094488188976377952755905512;
    e[8] -= 0.733846688281611857341361741547;
    e[11] -= 0.220588235294117647058823529412e-1;
    e
};

/// Order of the propagating solution (used by the step-size controller and the tests).
pub const ORDER: i32 = 8;

impl<const N: usize> Integrator<N> {
    /// An integrator with relative tolerance `rtol` and absolute tolerance `atol`
    /// (state units, applied to every component).
    pub fn new(rtol: f64, atol: f64) -> Result<Self, PlantError> {
        ranges::plant::RTOL.check(rtol)?;
        ranges::plant::ATOL.check(atol)?;
        Ok(Self {
            rtol,
            atol,
            h_next_s: 0.0,
            h_max_s: f64::INFINITY,
            max_steps: 1_000_000,
        })
    }

    /// An integrator with the tolerances of a scenario's `[plant]` section.
    pub fn from_config(cfg: &PlantConfig) -> Result<Self, PlantError> {
        Self::new(cfg.rtol, cfg.atol)
    }

    /// Caps the step size, in seconds (e.g. to resolve a short coil transient).
    pub fn with_max_step_s(mut self, h_max_s: f64) -> Result<Self, PlantError> {
        // Not a scenario key: a bound of this API, through the same check.
        Range::closed("integrator.h_max_s", 1e-12, f64::MAX).check(h_max_s)?;
        self.h_max_s = h_max_s;
        Ok(self)
    }

    /// Relative tolerance.
    pub fn rtol(&self) -> f64 {
        self.rtol
    }

    /// Absolute tolerance.
    pub fn atol(&self) -> f64 {
        self.atol
    }

    /// Forgets the carried step-size proposal (after a discontinuity in the input).
    pub fn reset_step(&mut self) {
        self.h_next_s = 0.0;
    }

    /// Integrates `x` from `t0_s` to exactly `t1_s` with `rhs(t, x) = dx/dt`.
    ///
    /// `rhs` returns an error when `x` leaves the model's domain; at a trial
    /// stage that only makes the step smaller (the true trajectory may stay
    /// inside), at an accepted point it ends the call with that error. On any
    /// error `x` holds the last accepted state, so the caller can report where
    /// the trajectory went wrong; this function never panics.
    pub fn advance<F>(
        &mut self,
        x: &mut [f64; N],
        t0_s: f64,
        t1_s: f64,
        mut rhs: F,
    ) -> Result<Stats, PlantError>
    where
        F: FnMut(f64, &[f64; N]) -> Result<[f64; N], PlantError>,
    {
        let mut stats = Stats::default();
        if !(t0_s.is_finite() && t1_s.is_finite() && t1_s >= t0_s) {
            return Err(PlantError::BadInterval { t0_s, t1_s });
        }
        if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PlantError::NonFiniteState {
                model: "integrator",
                index,
                value,
            });
        }
        if t1_s == t0_s {
            return Ok(stats);
        }
        let span = t1_s - t0_s;
        let mut t = t0_s;
        let mut k = [[0.0; N]; 12];
        k[0] = rhs(t, x)?;
        stats.evaluations += 1;
        let mut h = if self.h_next_s > 0.0 {
            self.h_next_s
        } else {
            self.initial_step(x, &k[0], span)
        };
        h = h.min(self.h_max_s);
        let mut last_rejected = false;
        let mut last_stage_error: Option<PlantError> = None;
        loop {
            if stats.accepted + stats.rejected >= self.max_steps {
                return Err(PlantError::TooManySteps {
                    t_s: t,
                    max_steps: self.max_steps,
                });
            }
            // Time resolution: below this a step no longer moves t.
            let h_min = 16.0 * f64::EPSILON * t.abs().max(t1_s.abs()).max(1e-300);
            if h < h_min {
                return Err(
                    last_stage_error.unwrap_or(PlantError::StepSizeUnderflow { t_s: t, h_s: h })
                );
            }
            let remaining = t1_s - t;
            // Land exactly on t1; stretch by up to 1e-9 to avoid a sliver step.
            let (h_step, lands) = if h >= remaining * (1.0 - 1e-9) {
                (remaining, true)
            } else {
                (h, false)
            };
            match self.try_step(x, t, h_step, &mut k, &mut rhs, &mut stats) {
                Ok((x_new, err)) => {
                    if err <= 1.0 {
                        stats.accepted += 1;
                        *x = x_new;
                        t = if lands { t1_s } else { t + h_step };
                        let mut fac = if err > 0.0 {
                            (0.9 * libm::pow(err, -1.0 / f64::from(ORDER))).clamp(0.333, 6.0)
                        } else {
                            6.0
                        };
                        if last_rejected {
                            fac = fac.min(1.0);
                        }
                        let h_new = (h_step * fac).min(self.h_max_s);
                        if lands {
                            // A step shortened to land on t1 says little about the
                            // next interval: keep the larger of the two proposals.
                            self.h_next_s = h_new.max(h.min(self.h_max_s));
                            return Ok(stats);
                        }
                        h = h_new;
                        last_rejected = false;
                        last_stage_error = None;
                        // First stage of the next step; an error here is at an
                        // accepted point, so it is the trajectory's error.
                        k[0] = rhs(t, x)?;
                        stats.evaluations += 1;
                    } else {
                        stats.rejected += 1;
                        last_rejected = true;
                        let fac = if err.is_finite() {
                            (0.9 * libm::pow(err, -1.0 / f64::from(ORDER))).clamp(0.1, 0.9)
                        } else {
                            0.1
                        };
                        h = h_step * fac;
                    }
                }
                Err(e) => {
                    // A trial stage left the domain (or went non-finite): shrink.
                    stats.rejected += 1;
                    last_rejected = true;
                    last_stage_error = Some(e);
                    h = h_step * 0.25;
                }
            }
        }
    }

    /// One DOP853 step of size `h_s` from (t, x) with `k[0] = rhs(t, x)` given.
    /// Returns the 8th-order solution and the scaled error norm (<= 1: acceptable).
    fn try_step<F>(
        &self,
        x: &[f64; N],
        t: f64,
        h_s: f64,
        k: &mut [[f64; N]; 12],
        rhs: &mut F,
        stats: &mut Stats,
    ) -> Result<([f64; N], f64), PlantError>
    where
        F: FnMut(f64, &[f64; N]) -> Result<[f64; N], PlantError>,
    {
        // Stage by stage over the whole state (the inner loop runs along contiguous
        // memory and vectorizes), each element summed in the order j = 0, 1, ..: the
        // same operations in the same order as element by element, so the same bits. A
        // zero coefficient (half of DOP853's tableau) is skipped: adding its product,
        // +-0 for the finite stages the model returns, changes no sum.
        for s in 1..12 {
            let mut acc = [0.0; N];
            for (j, kj) in k.iter().enumerate().take(s) {
                let a = A[s][j];
                if a == 0.0 {
                    continue;
                }
                for (ai, kji) in acc.iter_mut().zip(kj) {
                    *ai += a * kji;
                }
            }
            let mut xs = *x;
            for (xi, ai) in xs.iter_mut().zip(&acc) {
                *xi += h_s * ai;
            }
            stats.evaluations += 1;
            let ks = rhs(t + C[s] * h_s, &xs)?;
            k[s] = ks;
        }
        let mut x_new = *x;
        let mut err5 = 0.0;
        let mut err3 = 0.0;
        let (mut acc, mut e5s, mut e3s) = ([0.0; N], [0.0; N], [0.0; N]);
        for j in 0..12 {
            let (b, c5, c3) = (B[j], E5[j], E3[j]);
            for i in 0..N {
                let kji = k[j][i];
                acc[i] += b * kji;
                e5s[i] += c5 * kji;
                e3s[i] += c3 * kji;
            }
        }
        for i in 0..N {
            let (acc, e5, e3) = (acc[i], e5s[i], e3s[i]);
            x_new[i] = x[i] + h_s * acc;
            let sc = self.atol + self.rtol * x[i].abs().max(x_new[i].abs());
            if sc > 0.0 {
                err5 += (e5 / sc) * (e5 / sc);
                err3 += (e3 / sc) * (e3 / sc);
            } else if e5 != 0.0 || e3 != 0.0 {
                err5 = f64::INFINITY;
            }
        }
        if let Some((index, &value)) = x_new.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PlantError::NonFiniteState {
                model: "integrator",
                index,
                value,
            });
        }
        let mut deno = err5 + 0.01 * err3;
        if deno <= 0.0 {
            deno = 1.0;
        }
        // Hairer's combined estimate: |h| err5 / sqrt(N (err5 + 0.01 err3)).
        let err = h_s.abs() * err5 * (1.0 / (N as f64 * deno)).sqrt();
        Ok((x_new, if err.is_nan() { f64::INFINITY } else { err }))
    }

    /// A first step size from the size of the state and its derivative
    /// (Hairer's heuristic without the second derivative), capped by the span.
    fn initial_step(&self, x: &[f64; N], f0: &[f64; N], span_s: f64) -> f64 {
        let (mut d0, mut d1) = (0.0, 0.0);
        for i in 0..N {
            let sc = self.atol + self.rtol * x[i].abs();
            if sc > 0.0 {
                d0 += (x[i] / sc) * (x[i] / sc);
                d1 += (f0[i] / sc) * (f0[i] / sc);
            }
        }
        let h = if d0 < 1e-10 || d1 < 1e-10 {
            1e-6
        } else {
            0.01 * (d0 / d1).sqrt()
        };
        h.min(span_s)
    }
}

/// One fixed DOP853 step (no error control) of `rhs` from (t, x) with step `h_s`.
///
/// For order-of-accuracy tests and for callers that want a fixed-step reference.
pub fn dop853_fixed_step<const N: usize, F>(
    x: &mut [f64; N],
    t_s: f64,
    h_s: f64,
    mut rhs: F,
) -> Result<(), PlantError>
where
    F: FnMut(f64, &[f64; N]) -> Result<[f64; N], PlantError>,
{
    let integ = Integrator::<N>::new(1e-12, 1e-15)?;
    let mut k = [[0.0; N]; 12];
    k[0] = rhs(t_s, x)?;
    let mut stats = Stats::default();
    let (x_new, _) = integ.try_step(x, t_s, h_s, &mut k, &mut rhs, &mut stats)?;
    *x = x_new;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn oscillator(_t: f64, y: &[f64; 2]) -> Result<[f64; 2], PlantError> {
        Ok([y[1], -y[0]])
    }

    fn fixed_error(h: f64, t_end: f64) -> f64 {
        let n = (t_end / h).round() as usize;
        let mut y = [1.0, 0.0];
        for i in 0..n {
            dop853_fixed_step(&mut y, i as f64 * h, h, oscillator).unwrap();
        }
        ((y[0] - libm::cos(t_end)).powi(2) + (y[1] + libm::sin(t_end)).powi(2)).sqrt()
    }

    #[test]
    fn fixed_step_order_is_eight() {
        // Harmonic oscillator over 10 s: global error ratio on halving h is 2^8.
        let e1 = fixed_error(0.5, 10.0);
        let e2 = fixed_error(0.25, 10.0);
        let e3 = fixed_error(0.125, 10.0);
        let p1 = (e1 / e2).log2();
        let p2 = (e2 / e3).log2();
        println!("DOP853 fixed-step errors {e1:e} {e2:e} {e3:e}, observed orders {p1:.3} {p2:.3}");
        assert!((p1 - 8.0).abs() < 0.4, "order {p1}");
        assert!((p2 - 8.0).abs() < 0.4, "order {p2}");
    }

    #[test]
    fn time_dependent_rhs_uses_stage_nodes() {
        // y' = cos t: exact y = sin t; with a wrong node table this fails at order 1.
        let e = |h: f64| {
            let mut y = [0.0];
            let n = (4.0 / h).round() as usize;
            for i in 0..n {
                dop853_fixed_step(&mut y, i as f64 * h, h, |t, _y| Ok([libm::cos(t)])).unwrap();
            }
            (y[0] - libm::sin(4.0)).abs()
        };
        let p = (e(0.5) / e(0.25)).log2();
        assert!(p > 7.0, "order {p}");
    }

    #[test]
    fn adaptive_meets_tolerance_and_lands_on_ticks() {
        let mut integ = Integrator::<2>::new(1e-12, 1e-15).unwrap();
        let mut y = [1.0, 0.0];
        let mut t = 0.0;
        for k in 1..=1000 {
            let t1 = k as f64 * 0.1;
            integ.advance(&mut y, t, t1, oscillator).unwrap();
            t = t1;
        }
        let err = ((y[0] - libm::cos(100.0)).powi(2) + (y[1] + libm::sin(100.0)).powi(2)).sqrt();
        assert!(err < 1e-10, "error {err:e}");
    }

    #[test]
    fn bad_interval_and_nonfinite_state_are_errors() {
        let mut integ = Integrator::<2>::new(1e-10, 1e-12).unwrap();
        let mut y = [1.0, 0.0];
        assert!(matches!(
            integ.advance(&mut y, 1.0, 0.0, oscillator),
            Err(PlantError::BadInterval { .. })
        ));
        let mut y = [f64::NAN, 0.0];
        assert!(matches!(
            integ.advance(&mut y, 0.0, 1.0, oscillator),
            Err(PlantError::NonFiniteState { index: 0, .. })
        ));
        // Finite-time blow-up y' = y^2 from 1: singular at t = 1.
        let mut y = [1.0];
        let mut integ1 = Integrator::<1>::new(1e-10, 1e-12).unwrap();
        let r = integ1.advance(&mut y, 0.0, 2.0, |_t, y| Ok([y[0] * y[0]]));
        assert!(r.is_err(), "{r:?}");
        assert!(Integrator::<1>::new(f64::NAN, 1e-12).is_err());
    }
}
