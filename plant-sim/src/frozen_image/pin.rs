//! Kordyuk's frozen-image flux pin in 3-D: point-dipole fields and forces in
//! closed form, the mobile and the frozen image of a magnet over an ideal flat
//! superconductor.
//!
//! This module owns the interaction between one point magnet and one plane,
//! in whatever frame the caller works in (the model uses inertial components),
//! with the plane through the origin and unit normal `n` pointing out of the
//! superconductor toward the magnet:
//! - the magnet sits at `r` (height `h = r . n > 0`), moment `m`;
//! - the mobile image of the present magnet sits at `r - 2 (r . n) n` with moment
//!   `m - 2 (m . n) n` (a magnetic charge sees a like charge: repulsion);
//! - the field-cooled magnet sat at `d0 n` with moment `-mu_fc n`; its frozen
//!   image, fixed in the superconductor, sits at `-d0 n` with moment
//!   `-(m_fc - 2 (m_fc . n) n) = -mu_fc n` (unlike charges: attraction);
//! - the force on the magnet is `grad (m . B_images)` with both images held where
//!   they are, the torque on it `m x B_images`.
//!
//! Why the force holds the images: the conservative part is then `-grad U` with
//! `U = -1/2 m . B_mobile - m . B_frozen` and the mobile image following the magnet,
//! because the gradient of `m . B_mobile` along a moving image doubles by mirror
//! symmetry (the tests check this against finite differences of `U`, and the couple
//! `m x B_images` against the derivative of `U` under a rotation of `m`).
//!
//! On the axis (`r = s n`, `m = -mu n`) the force along `-n` is
//! `3 mu0 / (2 pi) (mu mu_fc / (s + d0)^4 - mu^2 / (16 s^4))`: Eq. 1 of the paper
//! when `mu_fc = mu`.

use super::geom::{axpy, cross, dot, norm, scale, sub, V3};
use interfaces::MU0_H_M;

/// mu0 / (4 pi), in T m / A (the prefactor of a point dipole's field).
const K_DIPOLE: f64 = MU0_H_M / (4.0 * core::f64::consts::PI);

/// The field of a point dipole `m_am2` at offset `d_m` from it, in tesla:
/// mu0/(4 pi) (3 (m . d) d / |d|^5 - m / |d|^3).
#[inline]
pub fn dipole_field_t(m_am2: V3, d_m: V3) -> V3 {
    let d2 = dot(d_m, d_m);
    let inv_d = 1.0 / libm::sqrt(d2);
    let inv_d3 = inv_d * inv_d * inv_d;
    let inv_d5 = inv_d3 / d2;
    let md = dot(m_am2, d_m);
    axpy(
        scale(d_m, 3.0 * K_DIPOLE * md * inv_d5),
        -K_DIPOLE * inv_d3,
        m_am2,
    )
}

/// The force on dipole `m_am2` in the field of dipole `src_am2`, `d_m` the offset of
/// `m_am2` from the source, in newtons (the source held):
/// 3 mu0 / (4 pi |d|^5) ((m . d) src + (src . d) m + (m . src) d - 5 (m . d)(src . d) d / |d|^2).
#[inline]
pub fn dipole_force_n(m_am2: V3, src_am2: V3, d_m: V3) -> V3 {
    let d2 = dot(d_m, d_m);
    let inv_d = 1.0 / libm::sqrt(d2);
    let inv_d5 = inv_d * inv_d * inv_d / d2;
    let md = dot(m_am2, d_m);
    let sd = dot(src_am2, d_m);
    let k = 3.0 * K_DIPOLE * inv_d5;
    let mut f = scale(src_am2, k * md);
    f = axpy(f, k * sd, m_am2);
    axpy(f, k * (dot(m_am2, src_am2) - 5.0 * md * sd / d2), d_m)
}

/// The mirror image of a vector in the plane of unit normal `n`: v - 2 (v . n) n.
#[inline]
pub fn reflect(v: V3, n: V3) -> V3 {
    axpy(v, -2.0 * dot(v, n), n)
}

/// The frozen-image interaction at one configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Images {
    /// Force on the magnet, images held, in newtons (caller's components).
    pub force_n: V3,
    /// Torque on the magnet about its own centre, m x B_images, in N m.
    pub couple_n_m: V3,
    /// Field of both images at the magnet, in tesla.
    pub field_t: V3,
}

/// The field of source `src_am2` at the dipole `m_am2` and the force on `m_am2`, the
/// source along the unit vector `u` at distance `dist_m` behind it (offset of `m_am2`
/// from the source `dist_m u`): [`dipole_field_t`] and [`dipole_force_n`] with the
/// distance known, so no square root and one division.
#[inline]
fn field_and_force(m_am2: V3, src_am2: V3, u: V3, dist_m: f64) -> (V3, V3) {
    let inv_d = 1.0 / dist_m;
    let inv_d3 = inv_d * inv_d * inv_d;
    let mu_ = dot(m_am2, u);
    let su = dot(src_am2, u);
    let b = axpy(
        scale(u, 3.0 * K_DIPOLE * su * inv_d3),
        -K_DIPOLE * inv_d3,
        src_am2,
    );
    let k = 3.0 * K_DIPOLE * inv_d3 * inv_d;
    let mut f = scale(src_am2, k * mu_);
    f = axpy(f, k * su, m_am2);
    f = axpy(f, k * (dot(m_am2, src_am2) - 5.0 * mu_ * su), u);
    (b, f)
}

/// The conservative frozen-image force and couple on magnet `m_am2` at `r_m` (plane
/// through the origin, unit normal `n` toward the magnet), field-cooled at height
/// `d0_m` with strength `mu_fc_am2`. The caller checks `r . n > 0`.
#[inline]
pub fn images(r_m: V3, n: V3, m_am2: V3, mu_fc_am2: f64, d0_m: f64) -> Images {
    let h = dot(r_m, n);
    // Mobile image at r - 2 h n: the magnet sits 2 h along n from it, exactly.
    let (b_mob, f_mob) = field_and_force(m_am2, reflect(m_am2, n), n, 2.0 * h);
    // Frozen image at -d0 n with moment -mu_fc n.
    let d_fro = axpy(r_m, d0_m, n);
    let dist = libm::sqrt(dot(d_fro, d_fro));
    let (b_fro, f_fro) =
        field_and_force(m_am2, scale(n, -mu_fc_am2), scale(d_fro, 1.0 / dist), dist);
    let field = [
        b_mob[0] + b_fro[0],
        b_mob[1] + b_fro[1],
        b_mob[2] + b_fro[2],
    ];
    Images {
        force_n: [
            f_mob[0] + f_fro[0],
            f_mob[1] + f_fro[1],
            f_mob[2] + f_fro[2],
        ],
        couple_n_m: cross(m_am2, field),
        field_t: field,
    }
}

/// The interaction energy U = -1/2 m . B_mobile - m . B_frozen, in joules, the
/// mobile image following the magnet (the potential of [`images`]' force and couple).
pub fn potential_j(r_m: V3, n: V3, m_am2: V3, mu_fc_am2: f64, d0_m: f64) -> f64 {
    let h = dot(r_m, n);
    let b_mob = dipole_field_t(reflect(m_am2, n), scale(n, 2.0 * h));
    let b_fro = dipole_field_t(scale(n, -mu_fc_am2), axpy(r_m, d0_m, n));
    -0.5 * dot(m_am2, b_mob) - dot(m_am2, b_fro)
}

/// The magnet's height above the plane (`r . n`) and its offset along the plane
/// (`|r - (r . n) n|`), in metres.
#[inline]
pub fn gap_and_lateral_m(r_m: V3, n: V3) -> (f64, f64) {
    let h = dot(r_m, n);
    (h, norm(sub(r_m, scale(n, h))))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::truth::Truth;
    use interfaces::FormationParams;

    const MU: f64 = 0.2212;
    const D0: f64 = 0.02;

    fn unit(v: V3) -> V3 {
        scale(v, 1.0 / norm(v))
    }

    /// The field against central differences of its scalar potential: outside the
    /// source B = -grad psi with psi = mu0/(4 pi) m . d / |d|^3.
    #[test]
    fn dipole_field_is_minus_gradient_of_its_potential() {
        let m = [0.1, -0.3, 0.2];
        let d = [0.05, 0.02, -0.07];
        let psi = |d: V3| K_DIPOLE * dot(m, d) / libm::pow(dot(d, d), 1.5);
        let b = dipole_field_t(m, d);
        for i in 0..3 {
            let h = 1e-6;
            let mut dp = d;
            let mut dm = d;
            dp[i] += h;
            dm[i] -= h;
            let g = -(psi(dp) - psi(dm)) / (2.0 * h);
            assert!(
                (g - b[i]).abs() < 1e-8 * norm(b),
                "{i}: {g:e} vs {:e}",
                b[i]
            );
        }
    }

    /// The force on a dipole in a held field against central differences of m . B.
    #[test]
    fn dipole_force_is_gradient_of_m_dot_b() {
        let m = [0.15, 0.05, -0.2];
        let src = [-0.1, 0.2, 0.05];
        let d = [0.03, -0.08, 0.06];
        let f = dipole_force_n(m, src, d);
        for i in 0..3 {
            let h = 1e-6;
            let mut dp = d;
            let mut dm = d;
            dp[i] += h;
            dm[i] -= h;
            let g = (dot(m, dipole_field_t(src, dp)) - dot(m, dipole_field_t(src, dm))) / (2.0 * h);
            assert!(
                (g - f[i]).abs() < 1e-7 * norm(f),
                "{i}: {g:e} vs {:e}",
                f[i]
            );
        }
    }

    /// The fused image evaluation equals the general field and force functions.
    #[test]
    fn fused_images_equal_the_general_functions() {
        let n = unit([0.2, 0.1, 1.0]);
        let r = [0.01, -0.02, 0.05];
        let m = scale(unit([0.1, 0.3, -1.0]), MU);
        let im = images(r, n, m, 0.9 * MU, D0);
        let d_mob = scale(n, 2.0 * dot(r, n));
        let d_fro = axpy(r, D0, n);
        let (m_mob, m_fro) = (reflect(m, n), scale(n, -0.9 * MU));
        let f = axpy(
            dipole_force_n(m, m_mob, d_mob),
            1.0,
            dipole_force_n(m, m_fro, d_fro),
        );
        let b = axpy(
            dipole_field_t(m_mob, d_mob),
            1.0,
            dipole_field_t(m_fro, d_fro),
        );
        assert!(norm(sub(f, im.force_n)) < 1e-14 * norm(f));
        assert!(norm(sub(b, im.field_t)) < 1e-14 * norm(b));
    }

    /// The conservative force equals -grad U with the mobile image following and the
    /// frozen image held, at general tilted, offset configurations and both mu_fc readings.
    #[test]
    fn force_is_minus_gradient_of_u() {
        let n = unit([0.1, -0.2, 1.0]);
        let cases = [
            ([0.004, -0.003, 0.03], [0.05, 0.1, -1.0], MU),
            ([0.01, 0.02, 0.08], [0.3, -0.2, -0.9], MU),
            ([-0.002, 0.001, 0.015], [0.0, 0.0, -1.0], 0.8 * MU),
            ([0.03, -0.01, 0.1], [1.0, 0.2, -0.1], 1.3 * MU),
        ];
        let mut worst = 0.0f64;
        for (r, mdir, mu_fc) in cases {
            assert!(dot(r, n) > 0.0);
            let m = scale(unit(mdir), MU);
            let im = images(r, n, m, mu_fc, D0);
            for i in 0..3 {
                let h = 1e-7;
                let mut rp = r;
                let mut rm = r;
                rp[i] += h;
                rm[i] -= h;
                let g = -(potential_j(rp, n, m, mu_fc, D0) - potential_j(rm, n, m, mu_fc, D0))
                    / (2.0 * h);
                let rel = (g - im.force_n[i]).abs() / norm(im.force_n);
                worst = worst.max(rel);
                assert!(rel < 1e-7, "{r:?} {i}: -dU {g:e} vs F {:e}", im.force_n[i]);
            }
            // The couple against -dU/dtheta under a rotation of m about each axis
            // (the mobile image's moment follows m).
            for axis in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
                let t = 1e-6;
                let rot = |a: f64| {
                    // Rodrigues for a small rotation of m about `axis` by a.
                    let (s, c) = libm::sincos(a);
                    let kxm = cross(axis, m);
                    let kdm = dot(axis, m);
                    axpy(axpy(scale(m, c), s, kxm), kdm * (1.0 - c), axis)
                };
                let g = -(potential_j(r, n, rot(t), mu_fc, D0)
                    - potential_j(r, n, rot(-t), mu_fc, D0))
                    / (2.0 * t);
                let tq = dot(im.couple_n_m, axis);
                assert!(
                    (g - tq).abs() < 1e-7 * norm(im.couple_n_m).max(1e-12),
                    "couple about {axis:?}: -dU/dth {g:e} vs {tq:e}"
                );
            }
        }
        println!("frozen image: max |(-grad U) - F| / |F| over 4 cases = {worst:e}");
    }

    /// On the axis: the closed form, and Eq. 1 as truth.rs implements it when mu_fc = mu.
    #[test]
    fn coaxial_force_is_the_closed_form_and_eq1() {
        let truth = Truth::new(FormationParams::default()).unwrap();
        let n = unit([0.3, 0.4, -0.5]);
        let mut worst_closed = 0.0f64;
        let mut worst_eq1 = 0.0f64;
        for s in [0.005, 0.0199, 0.02, 0.0201, 0.05, 0.1, 0.3] {
            for mu_fc in [MU, 0.7 * MU] {
                let im = images(scale(n, s), n, scale(n, -MU), mu_fc, D0);
                let f = -dot(im.force_n, n);
                let k = 3.0 * MU0_H_M / (2.0 * core::f64::consts::PI);
                let closed = k
                    * (MU * mu_fc / libm::pow(s + D0, 4.0) - MU * MU / (16.0 * libm::pow(s, 4.0)));
                // The scale of the two terms: their difference cancels near s = d0.
                let scale_n = k
                    * (MU * MU / (16.0 * libm::pow(s, 4.0)) + MU * mu_fc / libm::pow(s + D0, 4.0));
                let rel = (f - closed).abs() / scale_n;
                worst_closed = worst_closed.max(rel);
                assert!(rel < 1e-14, "s {s} mu_fc {mu_fc}: {f:e} vs {closed:e}");
                // No lateral force and no couple on the axis.
                let lat = norm(axpy(im.force_n, f, n));
                assert!(lat < 1e-15 * scale_n, "lateral {lat:e}");
                assert!(norm(im.couple_n_m) < 1e-15 * scale_n);
                if mu_fc == MU {
                    let eq1 = truth.flux_force_conservative_n(s, MU);
                    let rel = (f - eq1).abs() / scale_n;
                    worst_eq1 = worst_eq1.max(rel);
                    assert!(rel < 1e-14, "s {s}: {f:e} vs Eq. 1 {eq1:e}");
                }
            }
        }
        println!(
            "coaxial: max |f - closed form| = {worst_closed:e}, |f - Eq. 1 (truth.rs)| = {worst_eq1:e} (relative to the sum of the two terms' sizes)"
        );
    }

    /// At the field-cooled pose (mu_fc = mu) there is no force and no couple; a
    /// magnet turned by a small angle about an in-plane axis is turned back, one
    /// displaced along the plane is pulled back, one pushed toward the plane is pushed out.
    #[test]
    fn field_cooled_pose_is_restoring() {
        let n = [0.0, 0.0, 1.0];
        let r_fc = scale(n, D0);
        let m_fc = scale(n, -MU);
        let im = images(r_fc, n, m_fc, MU, D0);
        assert!(norm(im.force_n) < 1e-18 && norm(im.couple_n_m) < 1e-18);
        for (axis, th) in [([1.0, 0.0, 0.0], 0.01), ([0.0, 1.0, 0.0], -0.02)] {
            let (s, c) = libm::sincos(th);
            let m = axpy(scale(m_fc, c), s, cross(axis, m_fc));
            let im = images(r_fc, n, m, MU, D0);
            let tq = dot(im.couple_n_m, axis);
            // Linear stiffness mu0 mu^2 / (4 pi (2 d0)^3) (the tangential image moment's field).
            let k_th = K_DIPOLE * MU * MU / libm::pow(2.0 * D0, 3.0);
            println!(
                "tilt {th} rad about {axis:?}: couple {tq:e} N m, -k theta = {:e}",
                -k_th * th
            );
            assert!(tq * th < 0.0, "not restoring: {tq:e}");
            assert!((tq + k_th * th).abs() < 0.02 * k_th * th.abs());
        }
        let im = images(add3(r_fc, [1e-3, 0.0, 0.0]), n, m_fc, MU, D0);
        assert!(im.force_n[0] < 0.0, "lateral {:?}", im.force_n);
        let im = images(scale(n, 0.9 * D0), n, m_fc, MU, D0);
        assert!(im.force_n[2] > 0.0, "closer {:?}", im.force_n);
        let im = images(scale(n, 1.1 * D0), n, m_fc, MU, D0);
        assert!(im.force_n[2] < 0.0, "farther {:?}", im.force_n);
    }

    fn add3(a: V3, b: V3) -> V3 {
        [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
    }
}
