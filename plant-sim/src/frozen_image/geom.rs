//! Three-vectors, unit quaternions and orthonormal frames on plain arrays.
//!
//! This module owns the small amount of 3-D algebra the frozen-image truth needs,
//! written out on `[f64; 3]` and `[f64; 4]` so that every operation is visible,
//! nothing allocates, and every transcendental call goes through `libm`.
//!
//! Conventions. A quaternion is scalar-first `[w, x, y, z]` and maps body
//! components to inertial ones, `v_N = q v_B q*`; its kinematics with the body
//! rates `omega_B` is `q_dot = q (0, omega_B) / 2`. A [`Frame`] holds the three body
//! axes in inertial components, so `v_N = sum_j v_B[j] axes[j]`.

/// A 3-vector (the frame and the unit are the caller's, named at the call).
pub type V3 = [f64; 3];
/// A quaternion, scalar first.
pub type Quat = [f64; 4];

/// a + b.
#[inline]
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// a - b.
#[inline]
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// s a.
#[inline]
pub fn scale(a: V3, s: f64) -> V3 {
    [s * a[0], s * a[1], s * a[2]]
}

/// a + s b.
#[inline]
pub fn axpy(a: V3, s: f64, b: V3) -> V3 {
    [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]
}

/// a . b.
#[inline]
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// a x b.
#[inline]
pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// |a|.
#[inline]
pub fn norm(a: V3) -> f64 {
    libm::sqrt(dot(a, a))
}

/// Hamilton product p q.
#[inline]
pub fn quat_mul(p: Quat, q: Quat) -> Quat {
    [
        p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3],
        p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2],
        p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1],
        p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0],
    ]
}

/// The conjugate (the inverse of a unit quaternion).
#[inline]
pub fn quat_conj(q: Quat) -> Quat {
    [q[0], -q[1], -q[2], -q[3]]
}

/// q / |q|; `None` when |q| is zero or not finite.
pub fn quat_normalized(q: Quat) -> Option<Quat> {
    let n = libm::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if n > 0.0 && n.is_finite() {
        let k = 1.0 / n;
        Some([k * q[0], k * q[1], k * q[2], k * q[3]])
    } else {
        None
    }
}

/// The rotation by the rotation vector `phi_rad` (axis times angle) as a unit quaternion.
pub fn quat_from_rotvec(phi_rad: V3) -> Quat {
    let angle = norm(phi_rad);
    let half = 0.5 * angle;
    // sin(half)/angle, with its series below 1e-4 rad where the quotient loses digits.
    let k = if angle < 1e-4 {
        0.5 - angle * angle / 48.0
    } else {
        libm::sin(half) / angle
    };
    [
        libm::cos(half),
        k * phi_rad[0],
        k * phi_rad[1],
        k * phi_rad[2],
    ]
}

/// The rotation vector (axis times angle, angle in [0, pi]) of a unit quaternion.
pub fn rotvec_from_quat(q: Quat) -> V3 {
    // q and -q are the same rotation: take w >= 0 for the angle in [0, pi].
    let q = if q[0] < 0.0 {
        [-q[0], -q[1], -q[2], -q[3]]
    } else {
        q
    };
    let v = [q[1], q[2], q[3]];
    let s = norm(v);
    let angle = 2.0 * libm::atan2(s, q[0]);
    // angle / s -> 2 / w as s -> 0.
    let k = if s < 1e-12 { 2.0 / q[0] } else { angle / s };
    scale(v, k)
}

/// An orthonormal frame: its three axes in inertial components.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Axis j (x, y, z) in inertial components.
    pub axes: [V3; 3],
}

impl Frame {
    /// The frame of a unit quaternion (body to inertial). `q` must be unit length.
    pub fn from_quat(q: Quat) -> Self {
        let [w, x, y, z] = q;
        let (xx, yy, zz) = (x * x, y * y, z * z);
        let (xy, xz, yz) = (x * y, x * z, y * z);
        let (wx, wy, wz) = (w * x, w * y, w * z);
        Self {
            axes: [
                [1.0 - 2.0 * (yy + zz), 2.0 * (xy + wz), 2.0 * (xz - wy)],
                [2.0 * (xy - wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz + wx)],
                [2.0 * (xz + wy), 2.0 * (yz - wx), 1.0 - 2.0 * (xx + yy)],
            ],
        }
    }

    /// The unit quaternion of this frame (Shepperd's method: the largest of the four
    /// candidate divisors, so no division by a small number).
    pub fn to_quat(&self) -> Quat {
        // Rotation matrix R[i][j] = component i of axis j.
        let r = |i: usize, j: usize| self.axes[j][i];
        let tr = r(0, 0) + r(1, 1) + r(2, 2);
        let q = if tr >= r(0, 0) && tr >= r(1, 1) && tr >= r(2, 2) {
            let s = 2.0 * libm::sqrt(1.0 + tr);
            [
                0.25 * s,
                (r(2, 1) - r(1, 2)) / s,
                (r(0, 2) - r(2, 0)) / s,
                (r(1, 0) - r(0, 1)) / s,
            ]
        } else if r(0, 0) >= r(1, 1) && r(0, 0) >= r(2, 2) {
            let s = 2.0 * libm::sqrt(1.0 + r(0, 0) - r(1, 1) - r(2, 2));
            [
                (r(2, 1) - r(1, 2)) / s,
                0.25 * s,
                (r(0, 1) + r(1, 0)) / s,
                (r(0, 2) + r(2, 0)) / s,
            ]
        } else if r(1, 1) >= r(2, 2) {
            let s = 2.0 * libm::sqrt(1.0 + r(1, 1) - r(0, 0) - r(2, 2));
            [
                (r(0, 2) - r(2, 0)) / s,
                (r(0, 1) + r(1, 0)) / s,
                0.25 * s,
                (r(1, 2) + r(2, 1)) / s,
            ]
        } else {
            let s = 2.0 * libm::sqrt(1.0 + r(2, 2) - r(0, 0) - r(1, 1));
            [
                (r(1, 0) - r(0, 1)) / s,
                (r(0, 2) + r(2, 0)) / s,
                (r(1, 2) + r(2, 1)) / s,
                0.25 * s,
            ]
        };
        quat_normalized(q).unwrap_or([1.0, 0.0, 0.0, 0.0])
    }

    /// Inertial components of a vector given on this frame's axes.
    #[inline]
    pub fn to_inertial(&self, v: V3) -> V3 {
        let a = &self.axes;
        [
            v[0] * a[0][0] + v[1] * a[1][0] + v[2] * a[2][0],
            v[0] * a[0][1] + v[1] * a[1][1] + v[2] * a[2][1],
            v[0] * a[0][2] + v[1] * a[1][2] + v[2] * a[2][2],
        ]
    }

    /// Components on this frame's axes of a vector given in inertial components.
    #[inline]
    pub fn to_frame(&self, v: V3) -> V3 {
        [
            dot(self.axes[0], v),
            dot(self.axes[1], v),
            dot(self.axes[2], v),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_frame_round_trips() {
        for phi in [
            [0.3, -0.2, 0.1],
            [3.0, 0.1, -0.05],
            [0.0, 3.1, 0.0],
            [1e-9, 0.0, 2e-9],
        ] {
            let q = quat_from_rotvec(phi);
            let f = Frame::from_quat(q);
            // Orthonormal and right-handed.
            for i in 0..3 {
                for j in 0..3 {
                    let d = dot(f.axes[i], f.axes[j]);
                    assert!((d - f64::from(u8::from(i == j))).abs() < 1e-15);
                }
            }
            let c = cross(f.axes[0], f.axes[1]);
            assert!(norm(sub(c, f.axes[2])) < 1e-15);
            let back = rotvec_from_quat(f.to_quat());
            assert!(norm(sub(back, phi)) < 1e-14, "{phi:?} -> {back:?}");
            // The rotation fixes its axis and turns a perpendicular vector by |phi|.
            let ax = f.to_inertial(phi);
            assert!(norm(sub(ax, phi)) < 1e-15);
            // q v q* equals the frame's mapping.
            let v = [0.2, -0.7, 0.4];
            let qv = quat_mul(quat_mul(q, [0.0, v[0], v[1], v[2]]), quat_conj(q));
            assert!(norm(sub([qv[1], qv[2], qv[3]], f.to_inertial(v))) < 1e-15);
            assert!(norm(sub(f.to_frame(f.to_inertial(v)), v)) < 1e-15);
        }
    }
}
