//! [`PlantState`]: the relative state of the formation and the coil state, plant -> fsw.

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

/// Relative state of the formation and of the coil, as the plant's sensors report it.
///
/// The state follows the paper's generalized coordinates (Eq. 2) and speeds
/// (Eq. 3): `theta1`, `-theta2` are a 3-2 Euler sequence from the RSW frame to
/// the body frame **B**, `rho` is the centre-to-centre separation along
/// **b1**, and `u1`, `u2`, `u3` are the measure numbers of `N d(rho)/dt` along
/// **b1**, **b2**, **b3**.
///
/// In lockstep the plant publishes state `seq = k` stamped `t_ns = k x period`
/// and waits for the [`DipoleCommand`](super::DipoleCommand) that names `k`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "ipc", type_name("fluxpin::PlantStateV2"))]
#[repr(C)]
pub struct PlantState {
    /// Sample counter `k`, starting at 0 and incremented by one per published state.
    pub seq: u64,
    /// Time of the sample, in nanoseconds: simulated time `k x period` in lockstep, the plant's clock in real time.
    pub t_ns: u64,
    /// In-plane angle theta_1 (q_1, first rotation of the 3-2 sequence, about **r x s**), in radians.
    pub theta1_rad: f64,
    /// Out-of-plane angle theta_2 (q_2; the second rotation is by -theta_2), in radians.
    pub theta2_rad: f64,
    /// Centre-to-centre separation rho (q_3) along **b1**, in metres.
    pub rho_m: f64,
    /// Generalized speed u_1 = rho_dot, along **b1**, in metres per second.
    pub u1_m_s: f64,
    /// Generalized speed u_2 = cos(theta_2) rho (theta_1_dot + Omega), along **b2**, in metres per second.
    pub u2_m_s: f64,
    /// Generalized speed u_3 = rho theta_2_dot, along **b3**, in metres per second.
    pub u3_m_s: f64,
    /// Flux-pinning dipole mu_FP as the coil sensor measures it, in A m^2.
    pub mu_measured_am2: f64,
    /// Coil current as measured, in amperes.
    pub coil_current_a: f64,
    /// [`FormationParams::hash`](crate::FormationParams::hash) of the plant's nominal formation, as read from the scenario.
    pub param_hash: u64,
    /// Identifies one run of the plant process (e.g. its start time and pid): a change tells
    /// the FSW the plant restarted, so its sequence counter starts afresh.
    pub epoch: u64,
    /// Status bits, see the `FLAG_*` constants; unknown bits must be ignored.
    pub flags: u32,
    /// Explicit padding to an 8-byte multiple; always 0.
    pub _reserved: u32,
}

const _: () = assert!(core::mem::size_of::<PlantState>() == 104);
const _: () = assert!(core::mem::align_of::<PlantState>() == 8);

impl PlantState {
    /// Bit 0: the coil driver's watchdog has tripped (no fresh command) and it is ramping to its safe dipole.
    pub const FLAG_COIL_WATCHDOG_TRIPPED: u32 = 1 << 0;
    /// Bit 1: the plant runs in lockstep (it waits for the command that answers each state).
    pub const FLAG_LOCKSTEP: u32 = 1 << 1;
    /// Bit 2: the coil driver is saturated (current or voltage limit active).
    pub const FLAG_COIL_SATURATED: u32 = 1 << 2;
    /// Bit 3: this is the last state of the run; the plant will not publish another one.
    pub const FLAG_END_OF_RUN: u32 = 1 << 3;
    /// Bit 4: the sensors measure bearing and range only (`[sensor] mode = "relative"`):
    /// `u1_m_s`, `u2_m_s`, `u3_m_s` are absent and hold NaN, so nothing can fly on them.
    pub const FLAG_SPEEDS_ABSENT: u32 = 1 << 4;
    /// Bit 5: the sensors have failed (`[sensor] fail_after_s`): this state is no
    /// measurement, its state fields hold NaN, and the fsw must not fly on it.
    pub const FLAG_STATE_INVALID: u32 = 1 << 5;

    /// The state vector `[theta1, theta2, rho, u1, u2, u3]` (rad, rad, m, m/s, m/s, m/s), the order of Eqs. 2-3.
    pub const fn state_array(&self) -> [f64; 6] {
        [
            self.theta1_rad,
            self.theta2_rad,
            self.rho_m,
            self.u1_m_s,
            self.u2_m_s,
            self.u3_m_s,
        ]
    }

    /// Sets the six state fields from `[theta1, theta2, rho, u1, u2, u3]` (rad, rad, m, m/s, m/s, m/s).
    pub fn set_state_array(&mut self, x: [f64; 6]) {
        let [theta1, theta2, rho, u1, u2, u3] = x;
        self.theta1_rad = theta1;
        self.theta2_rad = theta2;
        self.rho_m = rho;
        self.u1_m_s = u1;
        self.u2_m_s = u2;
        self.u3_m_s = u3;
    }

    /// True when every bit of `flag` is set in [`flags`](Self::flags).
    pub const fn has_flag(&self, flag: u32) -> bool {
        self.flags & flag == flag
    }

    /// True when every floating-point field is finite (neither NaN nor infinite).
    pub fn is_finite(&self) -> bool {
        self.state_array().iter().all(|v| v.is_finite())
            && self.mu_measured_am2.is_finite()
            && self.coil_current_a.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_array_order_is_theta1_theta2_rho_u1_u2_u3() {
        let s = PlantState {
            theta1_rad: 1.0,
            theta2_rad: 2.0,
            rho_m: 3.0,
            u1_m_s: 4.0,
            u2_m_s: 5.0,
            u3_m_s: 6.0,
            ..PlantState::default()
        };
        assert_eq!(s.state_array(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let mut t = PlantState::default();
        t.set_state_array(s.state_array());
        assert_eq!(t, s);
    }

    #[test]
    fn flags_and_finiteness() {
        let mut s = PlantState {
            flags: PlantState::FLAG_LOCKSTEP,
            ..PlantState::default()
        };
        assert!(s.has_flag(PlantState::FLAG_LOCKSTEP));
        assert!(!s.has_flag(PlantState::FLAG_COIL_WATCHDOG_TRIPPED));
        assert!(s.is_finite());
        s.u2_m_s = f64::NAN;
        assert!(!s.is_finite());
    }
}
