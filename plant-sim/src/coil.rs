//! The electromagnet and its driver: commanded dipole -> driver -> current -> applied dipole.
//!
//! This module owns the hardware between the FSW's `DipoleCommand` and the
//! dipole the truth model sees, mu = turns x current x area, and the driver's
//! watchdog.
//!
//! - `ideal`: the applied dipole equals the (watchdog-filtered) command exactly.
//! - `rl`: a voltage-driven R-L coil. The current set point is
//!   I_cmd = clamp(quantize(mu_cmd / (N A)), -Imax, Imax) (the driver DAC's
//!   quantum `current_quantum_a`, then its current limit); optional set-point
//!   noise n ~ N(0, `current_noise_a`), one seeded sample per interval; the
//!   driver applies V = clamp(R (I_cmd + n), -V_lim, V_lim) with
//!   V_lim = min(Vmax, R Imax), so both the voltage limit and (through the
//!   steady state V/R) the current limit hold. L dI/dt = V - R I is solved
//!   exactly over each interval, I(t) = I_inf + (I0 - I_inf) exp(-(t - t0) R/L):
//!   the step-response time constant is exactly L/R, and I(t) stays between I0
//!   and I_inf, hence within +-Imax, for every command sequence.
//!
//! Why the exact exponential rather than augmenting the ODE with I: the coil
//! does not feel the spacecraft motion, so I(t) is known in closed form for the
//! whole interval; the truth integrator reads mu(t) from the [`CoilSegment`],
//! which is smooth inside the interval, and no stiff 3 ms state enters the
//! error control of the 6 slow states.
//!
//! Watchdog: when no fresh command has arrived for `watchdog_timeout_s`, the
//! driver ramps its command from the last value toward the safe dipole
//! (`safe_dipole_am2`, or the formation's mu_bar) at `watchdog_ramp_am2_s`, and
//! [`Coil::watchdog_tripped`] reports it. The driver looks at its watchdog at
//! the start of each interval it is driven over (each control tick in
//! lockstep), with the ramp value computed from the exact trip time, so with a
//! timeout that is a multiple of the tick it trips exactly at the timeout and
//! otherwise at most one interval later. A fresh command clears it.
//!
//! ```
//! use interfaces::scenario::{CoilConfig, CoilModel};
//! use plant_sim::coil::Coil;
//! let cfg = CoilConfig { model: CoilModel::Rl, ..CoilConfig::default() };
//! let mut coil = Coil::new(&cfg, 0.2212, 7)?;
//! coil.command(5.0, 0)?;
//! let seg = coil.drive(0, 100_000_000)?; // one 0.1 s tick
//! assert!((seg.dipole_am2(0.1) - 5.0).abs() < 1e-9); // 33 time constants later
//! # Ok::<(), plant_sim::PlantError>(())
//! ```

use crate::error::PlantError;
use crate::rng::Rng;
use interfaces::scenario::{CoilConfig, CoilModel};

/// The applied dipole over one driven interval: mu(t) = mu_inf + (mu0 - mu_inf) exp(-(t - t0)/tau).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoilSegment {
    /// Start of the interval, in seconds.
    pub t0_s: f64,
    /// Applied dipole at the start, in A m^2.
    pub mu0_am2: f64,
    /// Dipole the current tends to (N A V/R), in A m^2.
    pub mu_inf_am2: f64,
    /// 1/tau = R/L, in 1/s (0 for the ideal coil: constant dipole).
    pub inv_tau_per_s: f64,
    /// Largest dipole magnitude the current limit allows, N A Imax, in A m^2 (infinite for ideal).
    pub mu_limit_am2: f64,
}

impl CoilSegment {
    /// Applied dipole at time `t_s` inside the interval, in A m^2.
    pub fn dipole_am2(&self, t_s: f64) -> f64 {
        let mu = if self.inv_tau_per_s == 0.0 {
            self.mu_inf_am2
        } else {
            let dt = (t_s - self.t0_s).max(0.0);
            self.mu_inf_am2 + (self.mu0_am2 - self.mu_inf_am2) * libm::exp(-dt * self.inv_tau_per_s)
        };
        // Rounding could step one ulp past the limit that the physics never exceeds.
        mu.clamp(-self.mu_limit_am2, self.mu_limit_am2)
    }
}

/// The coil driver and electromagnet, with its watchdog.
#[derive(Debug, Clone, PartialEq)]
pub struct Coil {
    cfg: CoilConfig,
    safe_dipole_am2: f64,
    rng: Rng,
    /// Coil current at the end of the last driven interval, in A.
    current_a: f64,
    /// Driver voltage during the last driven interval, in V.
    voltage_v: f64,
    /// The last fresh command, in A m^2.
    commanded_am2: f64,
    /// When it arrived, in ns.
    last_command_ns: u64,
    /// What the driver tracks after the watchdog, in A m^2.
    effective_am2: f64,
    tripped: bool,
    /// The driver hit its current or voltage limit in the last interval.
    saturated: bool,
    trips: u32,
    /// Exact trip time, in ns.
    trip_ns: u64,
    /// The effective command when the watchdog tripped, in A m^2.
    effective_at_trip_am2: f64,
    /// End of the last driven interval, in ns.
    driven_to_ns: u64,
}

fn move_toward(from: f64, to: f64, max_step: f64) -> f64 {
    if (to - from).abs() <= max_step {
        to
    } else if to > from {
        from + max_step
    } else {
        from - max_step
    }
}

impl Coil {
    /// A coil at rest on its safe dipole (`safe_dipole_am2`, else `mu_bar_am2`) at t = 0,
    /// with the current in steady state there; `seed` fixes its noise sequence.
    pub fn new(cfg: &CoilConfig, mu_bar_am2: f64, seed: u64) -> Result<Self, PlantError> {
        cfg.validate()?;
        interfaces::ranges::formation::MU_BAR_AM2.check(mu_bar_am2)?;
        let safe = cfg.safe_dipole_am2.unwrap_or(mu_bar_am2);
        let mut coil = Self {
            cfg: *cfg,
            safe_dipole_am2: safe,
            rng: Rng::new(seed),
            current_a: 0.0,
            voltage_v: 0.0,
            commanded_am2: safe,
            last_command_ns: 0,
            effective_am2: safe,
            tripped: false,
            saturated: false,
            trips: 0,
            trip_ns: 0,
            effective_at_trip_am2: safe,
            driven_to_ns: 0,
        };
        let i = coil.set_point_a(safe);
        coil.current_a = i;
        coil.voltage_v = cfg.resistance_ohm * i;
        Ok(coil)
    }

    fn na_m2(&self) -> f64 {
        self.cfg.turns * self.cfg.area_m2
    }

    /// The coil current now, as telemetry logs it, in amperes: the ideal coil's
    /// current follows its applied dipole at once (mu / (N A)); the R-L coil's is
    /// continuous, its state [`Coil::current_a`].
    pub fn current_now_a(&self) -> f64 {
        match self.cfg.model {
            CoilModel::Ideal => self.applied_dipole_am2() / self.na_m2(),
            CoilModel::Rl => self.current_a,
        }
    }

    /// The current set point for a dipole command: quantized, then limited.
    fn set_point_a(&self, mu_am2: f64) -> f64 {
        let imax = self.cfg.current_max_a;
        let mut i = mu_am2 / self.na_m2();
        if self.cfg.current_quantum_a > 0.0 {
            i = (i / self.cfg.current_quantum_a).round() * self.cfg.current_quantum_a;
        }
        i.clamp(-imax, imax)
    }

    /// A fresh dipole command at `t_ns`. A non-finite command is refused (and is
    /// not fresh: the watchdog keeps counting).
    pub fn command(&mut self, mu_cmd_am2: f64, t_ns: u64) -> Result<(), PlantError> {
        if !mu_cmd_am2.is_finite() {
            return Err(PlantError::NonFiniteDipole {
                value_am2: mu_cmd_am2,
            });
        }
        if t_ns < self.last_command_ns {
            return Err(PlantError::TimeWentBackwards {
                last_ns: self.last_command_ns,
                given_ns: t_ns,
            });
        }
        self.commanded_am2 = mu_cmd_am2;
        self.last_command_ns = t_ns;
        self.effective_am2 = mu_cmd_am2;
        self.tripped = false;
        Ok(())
    }

    /// Drives the coil over [t0_ns, t1_ns]: applies the watchdog at t0, holds the
    /// driver output over the interval, and returns the applied dipole as a function
    /// of time; the coil current is then the exact value at t1.
    pub fn drive(&mut self, t0_ns: u64, t1_ns: u64) -> Result<CoilSegment, PlantError> {
        if t1_ns < t0_ns {
            return Err(PlantError::TimeWentBackwards {
                last_ns: t0_ns,
                given_ns: t1_ns,
            });
        }
        if t0_ns < self.driven_to_ns {
            return Err(PlantError::TimeWentBackwards {
                last_ns: self.driven_to_ns,
                given_ns: t0_ns,
            });
        }
        self.update_watchdog(t0_ns);
        let t0_s = t0_ns as f64 * 1e-9;
        let dt_s = (t1_ns - t0_ns) as f64 * 1e-9;
        let na = self.na_m2();
        let seg = match self.cfg.model {
            CoilModel::Ideal => {
                let mu = self.effective_am2;
                self.current_a = mu / na;
                self.saturated = false;
                self.voltage_v = self.cfg.resistance_ohm * self.current_a;
                CoilSegment {
                    t0_s,
                    mu0_am2: mu,
                    mu_inf_am2: mu,
                    inv_tau_per_s: 0.0,
                    mu_limit_am2: f64::INFINITY,
                }
            }
            CoilModel::Rl => {
                let r = self.cfg.resistance_ohm;
                let imax = self.cfg.current_max_a;
                let mut i_set = self.set_point_a(self.effective_am2);
                if self.cfg.current_noise_a > 0.0 {
                    i_set += self.cfg.current_noise_a * self.rng.normal();
                }
                let v_lim = self.cfg.voltage_max_v.min(r * imax);
                let v = (r * i_set).clamp(-v_lim, v_lim);
                self.saturated =
                    (self.effective_am2 / na).abs() > imax || (r * i_set).abs() > v_lim;
                let i_inf = (v / r).clamp(-imax, imax);
                let i0 = self.current_a;
                let inv_tau = r / self.cfg.inductance_h;
                let i1 = i_inf + (i0 - i_inf) * libm::exp(-dt_s * inv_tau);
                self.current_a = i1.clamp(-imax, imax);
                self.voltage_v = v;
                CoilSegment {
                    t0_s,
                    mu0_am2: na * i0,
                    mu_inf_am2: na * i_inf,
                    inv_tau_per_s: inv_tau,
                    mu_limit_am2: na * imax,
                }
            }
        };
        self.driven_to_ns = t1_ns;
        Ok(seg)
    }

    fn update_watchdog(&mut self, now_ns: u64) {
        let timeout_ns = (self.cfg.watchdog_timeout_s * 1e9).round() as u64;
        let elapsed_ns = now_ns.saturating_sub(self.last_command_ns);
        if elapsed_ns < timeout_ns {
            return;
        }
        if !self.tripped {
            self.tripped = true;
            self.trips = self.trips.saturating_add(1);
            self.trip_ns = self.last_command_ns.saturating_add(timeout_ns);
            self.effective_at_trip_am2 = self.effective_am2;
        }
        let ramp_s = now_ns.saturating_sub(self.trip_ns) as f64 * 1e-9;
        self.effective_am2 = move_toward(
            self.effective_at_trip_am2,
            self.safe_dipole_am2,
            self.cfg.watchdog_ramp_am2_s * ramp_s,
        );
    }

    /// True while the watchdog has taken over (no fresh command within the timeout).
    pub fn watchdog_tripped(&self) -> bool {
        self.tripped
    }

    /// True when the driver clipped the set point at its current or voltage limit
    /// in the last driven interval (telemetry's coil-saturated flag).
    pub fn saturated(&self) -> bool {
        self.saturated
    }

    /// When the last fresh command arrived, in ns (0 before the first).
    pub fn last_command_ns(&self) -> u64 {
        self.last_command_ns
    }

    /// The exact time of the last watchdog trip (last command + timeout), in ns.
    pub fn watchdog_trip_ns(&self) -> u64 {
        self.trip_ns
    }

    /// True when the watchdog has taken over and its ramp has reached the safe dipole.
    pub fn at_safe_dipole(&self) -> bool {
        self.tripped && self.effective_am2 == self.safe_dipole_am2
    }

    /// How many times the watchdog has tripped since start.
    pub fn watchdog_trips(&self) -> u32 {
        self.trips
    }

    /// The dipole applied at the end of the last driven interval, in A m^2.
    pub fn applied_dipole_am2(&self) -> f64 {
        match self.cfg.model {
            CoilModel::Ideal => self.effective_am2,
            CoilModel::Rl => self.na_m2() * self.current_a,
        }
    }

    /// Coil current at the end of the last driven interval, in amperes.
    pub fn current_a(&self) -> f64 {
        self.current_a
    }

    /// Driver output voltage during the last driven interval, in volts.
    pub fn voltage_v(&self) -> f64 {
        self.voltage_v
    }

    /// The last fresh command, in A m^2.
    pub fn commanded_am2(&self) -> f64 {
        self.commanded_am2
    }

    /// The command the driver tracks after the watchdog, in A m^2.
    pub fn effective_command_am2(&self) -> f64 {
        self.effective_am2
    }

    /// The safe dipole the watchdog ramps to, in A m^2.
    pub fn safe_dipole_am2(&self) -> f64 {
        self.safe_dipole_am2
    }

    /// The configuration.
    pub fn config(&self) -> &CoilConfig {
        &self.cfg
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const MS: u64 = 1_000_000;

    fn rl() -> CoilConfig {
        CoilConfig {
            model: CoilModel::Rl,
            safe_dipole_am2: Some(0.0),
            ..CoilConfig::default()
        }
    }

    #[test]
    fn step_response_time_constant_is_l_over_r() {
        let cfg = rl();
        let tau = cfg.inductance_h / cfg.resistance_ohm;
        let mut coil = Coil::new(&cfg, 0.2212, 1).unwrap();
        assert_eq!(coil.current_a(), 0.0);
        coil.command(5.0, 0).unwrap();
        let i_final = 5.0 / (cfg.turns * cfg.area_m2);
        // Drive in 1 ms intervals, sample each segment every microsecond, find
        // the first time the current reaches 1 - 1/e of its final value.
        let mut crossing_s = None;
        for k in 0..100u64 {
            let seg = coil.drive(k * MS, (k + 1) * MS).unwrap();
            for j in 0..1000u64 {
                let t = (k * MS + j * 1000) as f64 * 1e-9;
                let i = seg.dipole_am2(t) / (cfg.turns * cfg.area_m2);
                if crossing_s.is_none() && i >= (1.0 - libm::exp(-1.0)) * i_final {
                    crossing_s = Some(t);
                }
            }
        }
        let t63 = crossing_s.unwrap();
        println!("RL step: 63.2 % at {t63:e} s, L/R = {tau:e} s");
        assert!((t63 - tau).abs() < 0.01 * tau, "{t63} vs {tau}");
        assert!((coil.current_a() - i_final).abs() < 1e-9 * i_final);
        assert!(!coil.saturated());
        coil.command(1e3, 100 * MS).unwrap();
        coil.drive(100 * MS, 200 * MS).unwrap();
        assert!(coil.saturated());
        assert!(coil.current_a() <= cfg.current_max_a);
    }

    #[test]
    fn ideal_coil_applies_the_command_exactly() {
        let mut coil = Coil::new(&CoilConfig::default(), 0.2212, 1).unwrap();
        assert_eq!(coil.applied_dipole_am2(), 0.2212);
        coil.command(0.3, 0).unwrap();
        let seg = coil.drive(0, 100 * MS).unwrap();
        assert_eq!(seg.dipole_am2(0.05), 0.3);
        assert_eq!(coil.applied_dipole_am2(), 0.3);
        assert!(coil.command(f64::NAN, 100 * MS).is_err());
        assert_eq!(coil.applied_dipole_am2(), 0.3);
    }

    #[test]
    fn watchdog_fires_at_its_timeout_and_ramps_to_safe() {
        let cfg = CoilConfig {
            watchdog_timeout_s: 1.0,
            watchdog_ramp_am2_s: 0.5,
            safe_dipole_am2: None,
            ..CoilConfig::default()
        };
        let mut coil = Coil::new(&cfg, 0.2212, 1).unwrap();
        let tick = 100 * MS;
        let mut tripped_at = None;
        for k in 0..60u64 {
            let t0 = k * tick;
            if k <= 20 {
                coil.command(1.2212, t0).unwrap();
            }
            coil.drive(t0, t0 + tick).unwrap();
            if coil.watchdog_tripped() && tripped_at.is_none() {
                tripped_at = Some(t0);
            }
        }
        // Last command at 2.0 s: trips at exactly 3.0 s, not before.
        assert_eq!(tripped_at, Some(3000 * MS));
        // Ramp of 1 A m^2 at 0.5 A m^2/s takes 2 s: at 5.9 s it is on the safe value.
        assert!((coil.applied_dipole_am2() - 0.2212).abs() < 1e-12);
        assert_eq!(coil.watchdog_trips(), 1);
        // Half-way check on a fresh coil.
        let mut c2 = Coil::new(&cfg, 0.2212, 1).unwrap();
        c2.command(1.2212, 0).unwrap();
        c2.drive(2000 * MS, 2100 * MS).unwrap();
        assert!(c2.watchdog_tripped());
        assert!((c2.applied_dipole_am2() - 0.7212).abs() < 1e-12);
        c2.command(0.5, 2100 * MS).unwrap();
        assert!(!c2.watchdog_tripped());
    }

    #[test]
    fn bad_config_is_refused_by_key() {
        let bad = CoilConfig {
            resistance_ohm: f64::NAN,
            ..CoilConfig::default()
        };
        let e = Coil::new(&bad, 0.2212, 1).unwrap_err();
        assert!(e.to_string().contains("coil.resistance_ohm"), "{e}");
    }

    #[test]
    fn noise_is_seeded() {
        let cfg = CoilConfig {
            current_noise_a: 0.01,
            current_quantum_a: 0.001,
            ..rl()
        };
        let run = |seed| {
            let mut c = Coil::new(&cfg, 0.2212, seed).unwrap();
            c.command(3.0, 0).unwrap();
            (0..50u64)
                .map(|k| {
                    c.drive(k * 100 * MS, (k + 1) * 100 * MS).unwrap();
                    c.current_a()
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        #[test]
        fn limits_never_exceeded(
            r in 0.1f64..50.0,
            l in 1e-4f64..1.0,
            imax in 0.01f64..10.0,
            vmax in 0.1f64..100.0,
            noise in prop_oneof![Just(0.0), 0.0f64..5.0],
            quantum in prop_oneof![Just(0.0), 0.0f64..0.5],
            seed in any::<u64>(),
            cmds in proptest::collection::vec((-1e4f64..1e4, 1u64..200_000_000, any::<bool>()), 1..60),
        ) {
            let cfg = CoilConfig {
                model: CoilModel::Rl,
                resistance_ohm: r,
                inductance_h: l,
                current_max_a: imax,
                voltage_max_v: vmax,
                current_noise_a: noise,
                current_quantum_a: quantum,
                ..CoilConfig::default()
            };
            let mut coil = Coil::new(&cfg, 0.2212, seed).unwrap();
            let na = cfg.turns * cfg.area_m2;
            let mut t = 0u64;
            for (mu, dt, fresh) in cmds {
                if fresh {
                    coil.command(mu, t).unwrap();
                }
                let seg = coil.drive(t, t + dt).unwrap();
                for j in 0..=10u64 {
                    let ts = (t + dt * j / 10) as f64 * 1e-9;
                    prop_assert!(seg.dipole_am2(ts).abs() <= na * imax);
                }
                t += dt;
                prop_assert!(coil.current_a().abs() <= imax, "I = {}", coil.current_a());
                prop_assert!(coil.voltage_v().abs() <= vmax, "V = {}", coil.voltage_v());
                prop_assert!(coil.applied_dipole_am2().abs() <= na * imax);
            }
        }
    }
}
