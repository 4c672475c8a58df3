//! The scalar the per-cycle law runs in: f64, or f32 on a single-precision FPU such
//! as the Cortex-M4F's.
//!
//! This module owns the [`Scalar`] trait and the precision argument; the law itself
//! (Eq. 10, the clamp, the state checks) is [`crate::control::Controller<S>`]'s, and
//! there is no other copy. What runs in `S` per cycle: the state error rounded to
//! `S`, K (x - x_bar), mu_bar minus it, and the clamp to [mu_min, mu_max]. What
//! never runs in `S`: the design. The equilibrium residual (near-cancelling tide and
//! flux-pinning terms, resolved to ~1e-15 m/s^2), the near-equilibrium B and the
//! CARE need f64, so gains are always designed in f64 (on the ground with
//! `fsw-design --gains`, or on board by [`crate::design`] in f64 software
//! arithmetic) and the controller rounds them to `S` where the law reads them.
//!
//! Precision of an f32 law (far root, rho ~ 0.70 m, u2 = Omega rho ~ 7.6e-4 m/s):
//! with [`crate::control::ErrorIn::F64`] (the default) the error x - x_bar is
//! formed in f64 and only then rounded, so it keeps ~7 significant digits of a
//! 1e-5 m offset. With [`crate::control::ErrorIn::S`] (a sensor pipeline that is
//! f32 end to end) the state is rounded first: rho is quantised to its f32 spacing
//! (6e-8 m at 0.7 m) and u2 to 6e-11 m/s, a floor the closed loop carries as a
//! noise of that size (`tests/tests/system/embedded_f32.rs` measures both).

use core::fmt::{Debug, Display};
use core::iter::Sum;
use core::ops::{Add, Mul, Neg, Sub};

/// A floating-point type the law can run in (f32 and f64).
pub trait Scalar:
    Copy
    + PartialOrd
    + Debug
    + Display
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Neg<Output = Self>
    + Sum
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// "f32" or "f64" (the names of `[control] law_scalar`).
    const NAME: &'static str;
    /// Rounds an f64 to this type (round to nearest; beyond range: +-inf).
    fn from_f64(v: f64) -> Self;
    /// Widens to f64 (exact for f32 and f64).
    fn to_f64(self) -> f64;
    /// Neither NaN nor infinite.
    fn is_finite(self) -> bool;
}

impl Scalar for f64 {
    const ZERO: Self = 0.0;
    const NAME: &'static str = "f64";
    #[inline]
    fn from_f64(v: f64) -> Self {
        v
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
}

impl Scalar for f32 {
    const ZERO: Self = 0.0;
    const NAME: &'static str = "f32";
    #[inline]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    #[inline]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[inline]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
}
