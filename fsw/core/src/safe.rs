//! The safe mode that is safe at both equilibria: at SafeHold entry choose between
//! today's hold on mu_bar (NearHold) and a capture into the near equilibrium (Capture),
//! then fly a closed-form dipole schedule that needs no state at all.
//!
//! Why (`docs/safe-mode-design.md`): mu_bar holds the near root passively, but the far
//! root is an index-1 saddle of the energy integral J with mu_bar held, so a formation
//! there goes either way. Holding a larger safe dipole mu_s moves its own saddle outward
//! to gap kappa s_far: the formation then sits deep in the mu_s well, J can only fall
//! (dJ/dt = -C u1^2) and it is trapped; after 6 damping e-folds the dipole ramps back to
//! mu_bar, adiabatically, over 2 e-folds. This module owns:
//!
//! - [`SafeDesign`]: everything derived once from the parameter set and `mu_max` (f64):
//!   the safe-dipole ladder with each rung's saddle energy, the hold and ramp times, the
//!   near-well selector's energies, the lost-state prediction time;
//! - [`SafeHold`]: the per-entry state (phase, chosen rung, certificate, prediction).
//!
//! The per-cycle work is one compare (and one multiply-add on the ramp) on constants,
//! plus two RK4 steps per cycle in the Predict phase; the entry work is at most five
//! closed-form J evaluations. no_std, no allocation, no panic.
//!
//! ```
//! use fsw_core::safe::SafeDesign;
//! let p = interfaces::FormationParams::default();
//! let d = SafeDesign::new(&p, 10.0, 30_000_000_000)?.unwrap();
//! assert!((d.rungs[0].mu_s_am2 - 0.4527).abs() < 5e-5); // mu_s(kappa = 1.5), Table 1
//! assert!((d.rungs[0].t_hold_s - 885.3).abs() < 0.1);
//! assert!((d.t_ramp_s - 200.0).abs() < 1e-9);
//! # Ok::<(), fsw_core::model::ModelError>(())
//! ```

use crate::model::{energy_j, equilibria, holding_dipole_am2, omega_rad_s, tidal_accel_m_s2};
use crate::model::{ModelError, State};
use interfaces::FormationParams;

/// The ladder: mu_s(kappa) puts the safe dipole's own far root at gap kappa s_far.
pub const KAPPAS: [f64; 4] = [1.5, 2.0, 3.0, 4.0];
/// A rung is certified when the state keeps at least this fraction of the barrier
/// between the nominal far root and the rung's own saddle unused.
pub const CERT_MIN: f64 = 0.25;
/// Below this fraction of the mu_bar well's depth (and inside the far root) the state is
/// held on mu_bar as today: the near well keeps it.
pub const E_REL_NEAR: f64 = 0.5;
/// Damping e-folds waited in the safe well after the fall before the ramp.
pub const N_EFOLD_HOLD: f64 = 6.0;
/// Damping e-folds the ramp back to mu_bar takes (about five well periods at Table 1:
/// slow enough to be adiabatic).
pub const N_EFOLD_RAMP: f64 = 2.0;
/// Below this decay rate (C ~ 0: 6 e-folds would take more than 1e4 s) mu_s is held for
/// good: the well is undamped and a ramp would not find the formation settled.
pub const SIGMA_MIN_PER_S: f64 = 6.0e-4;
/// The lost-state grace on the prediction by default, in seconds: the truth leaves its
/// entry value by 10 um after about 26 s at the campaign's dispersions.
pub const PREDICT_DEFAULT_S: f64 = 30.0;
/// A last good state older than this at a lost-state entry is not propagated to now:
/// the capture starts at once on it, in ns.
pub const PREDICT_CATCH_UP_MAX_NS: u64 = 10_000_000_000;

/// One rung of the safe-dipole ladder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rung {
    /// The rung's kappa: its saddle sits at gap kappa s_far.
    pub kappa: f64,
    /// The safe dipole, in A m^2.
    pub mu_s_am2: f64,
    /// Its own far root (the saddle of J with mu_s held), in metres.
    pub rho_b_m: f64,
    /// J at rest at that saddle with mu_s held, in joules.
    pub u_b_j: f64,
    /// J at rest at the nominal far root with mu_s held, in joules.
    pub u_f_j: f64,
    /// How long mu_s is held before the ramp, in seconds: two falls plus six e-folds.
    pub t_hold_s: f64,
}

const NO_RUNG: Rung = Rung {
    kappa: 0.0,
    mu_s_am2: 0.0,
    rho_b_m: 0.0,
    u_b_j: 0.0,
    u_f_j: 0.0,
    t_hold_s: 0.0,
};

/// Everything the safe mode derives from the parameter set and the limits, once, in f64.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeDesign {
    /// The nominal dipole, in A m^2.
    pub mu_bar_am2: f64,
    /// The near root, in metres.
    pub rho_near_m: f64,
    /// The far root, in metres.
    pub rho_far_m: f64,
    /// J at rest at the near root with mu_bar, in joules.
    pub u_near_j: f64,
    /// J at rest at the far root (the saddle) with mu_bar, in joules.
    pub u_far_j: f64,
    /// The ladder; `rungs[..n_rungs]` have mu_s <= mu_max.
    pub rungs: [Rung; 4],
    /// How many rungs are commandable.
    pub n_rungs: usize,
    /// The first rung's safe dipole whatever the limit, in A m^2: the least `mu_max` a
    /// far target needs.
    pub mu_s_first_am2: f64,
    /// The near-well decay rate sigma = C M / (2 m1 m2), in 1/s.
    pub sigma_per_s: f64,
    /// The ramp from mu_s back to mu_bar, in seconds.
    pub t_ramp_s: f64,
    /// C ~ 0: mu_s is held for good.
    pub hold_forever: bool,
    /// The lost-state prediction grace, in ns (0: capture at once).
    pub predict_ns: u64,
}

impl SafeDesign {
    /// The design for `p` with commands limited to `mu_max_am2`; `Ok(None)` when the set
    /// has a single equilibrium (nothing to capture from: today's SafeHold).
    pub fn new(
        p: &FormationParams,
        mu_max_am2: f64,
        predict_ns: u64,
    ) -> Result<Option<Self>, ModelError> {
        let eq = equilibria(p)?;
        let roots = eq.as_slice();
        let (Some(near), Some(far)) = (roots.first().copied(), roots.last().copied()) else {
            return Ok(None);
        };
        if roots.len() < 2 {
            return Ok(None);
        }
        let c = p.contact_rho_m();
        let s_far = far.rho_m - c;
        let om = omega_rad_s(p);
        let at_rest = |rho: f64| -> State { [0.0, 0.0, rho, 0.0, om * rho, 0.0] };
        let sigma = p.damping_n_s_m * p.total_mass_kg() / (2.0 * p.m1_kg * p.m2_kg);
        let sigma_div = if sigma > 0.0 {
            sigma
        } else {
            f64::MIN_POSITIVE
        };
        let tide_far = tidal_accel_m_s2(p, far.rho_m);
        let mu_bar = p.mu_bar_am2;
        let mut rungs = [NO_RUNG; 4];
        let mut n = 0;
        let mut mu_s_first = f64::NAN;
        for &kappa in KAPPAS.iter() {
            let rho_b = c + kappa * s_far;
            let mu_s = holding_dipole_am2(p, rho_b, 0.0)?;
            if mu_s_first.is_nan() {
                mu_s_first = mu_s;
            }
            // Higher rungs need still more dipole: the first one above the limit ends it.
            if mu_s > mu_max_am2 {
                break;
            }
            let ratio = mu_s / mu_bar;
            let a_net = (ratio * ratio - 1.0) * tide_far;
            if a_net.is_nan() || a_net <= 0.0 {
                continue;
            }
            let t_fall_s = libm::sqrt(2.0 * (far.s_m - near.s_m) / a_net);
            if let Some(r) = rungs.get_mut(n) {
                *r = Rung {
                    kappa,
                    mu_s_am2: mu_s,
                    rho_b_m: rho_b,
                    u_b_j: energy_j(p, &at_rest(rho_b), mu_s)?,
                    u_f_j: energy_j(p, &at_rest(far.rho_m), mu_s)?,
                    t_hold_s: 2.0 * t_fall_s + N_EFOLD_HOLD / sigma_div,
                };
                n += 1;
            }
        }
        Ok(Some(Self {
            mu_bar_am2: mu_bar,
            rho_near_m: near.rho_m,
            rho_far_m: far.rho_m,
            u_near_j: energy_j(p, &at_rest(near.rho_m), mu_bar)?,
            u_far_j: energy_j(p, &at_rest(far.rho_m), mu_bar)?,
            rungs,
            n_rungs: n,
            mu_s_first_am2: mu_s_first,
            sigma_per_s: sigma,
            t_ramp_s: N_EFOLD_RAMP / sigma_div,
            hold_forever: sigma < SIGMA_MIN_PER_S,
            predict_ns,
        }))
    }

    /// The commandable rungs.
    pub fn ladder(&self) -> &[Rung] {
        self.rungs.get(..self.n_rungs).unwrap_or(&[])
    }

    /// E_rel = (J(x, mu_bar) - U_near) / (U_far - U_near): 0 at the near root, 1 at the
    /// far saddle; +inf when J cannot be evaluated (so the state is captured).
    pub fn e_rel(&self, p: &FormationParams, x: &State) -> f64 {
        match energy_j(p, x, self.mu_bar_am2) {
            Ok(j) => (j - self.u_near_j) / (self.u_far_j - self.u_near_j),
            Err(_) => f64::INFINITY,
        }
    }

    /// True when the state is held on mu_bar (NearHold): inside the far root and below
    /// half the near well's depth. Near-controlled gives E_rel = 0, so the near SafeHold
    /// is today's.
    pub fn near_hold(&self, p: &FormationParams, x: &State) -> bool {
        x[2] < self.rho_far_m && self.e_rel(p, x) < E_REL_NEAR
    }

    /// The smallest certified rung for state `x` and its certificate, or the largest rung
    /// uncertified (`false`). `None` without a commandable rung.
    pub fn choose_rung(&self, p: &FormationParams, x: &State) -> Option<(usize, f64, bool)> {
        let mut last = None;
        for (i, r) in self.ladder().iter().enumerate() {
            let cert = certificate(r, p, x);
            if cert >= CERT_MIN {
                return Some((i, cert, true));
            }
            last = Some((i, cert, false));
        }
        last
    }

    /// The capture schedule at `tau_s` after its start on `rung`, in A m^2, and whether it
    /// is over: mu_s, then a linear ramp to mu_bar, then mu_bar.
    pub fn schedule(&self, rung: &Rung, tau_s: f64) -> (f64, bool) {
        if self.hold_forever || tau_s < rung.t_hold_s {
            (rung.mu_s_am2, false)
        } else if tau_s < rung.t_hold_s + self.t_ramp_s {
            let f = (tau_s - rung.t_hold_s) / self.t_ramp_s;
            (rung.mu_s_am2 + (self.mu_bar_am2 - rung.mu_s_am2) * f, false)
        } else {
            (self.mu_bar_am2, true)
        }
    }

    /// How long a capture on `rung` lasts (hold and ramp), in ns; `u64::MAX` when mu_s is
    /// held for good.
    pub fn capture_ns(&self, rung: &Rung) -> u64 {
        if self.hold_forever {
            return u64::MAX;
        }
        let t = libm::ceil((rung.t_hold_s + self.t_ramp_s) * 1e9);
        if t.is_nan() || t >= 1.8e19 {
            u64::MAX
        } else {
            t as u64
        }
    }
}

/// The certificate of a rung for state `x`: (U_b - J(x, mu_s)) / (U_b - U_f), the
/// fraction of the barrier above the nominal far root that the state leaves unused; -1
/// outside the rung's saddle or when J cannot be evaluated.
pub fn certificate(r: &Rung, p: &FormationParams, x: &State) -> f64 {
    if x[2].is_nan() || x[2] >= r.rho_b_m {
        return -1.0;
    }
    match energy_j(p, x, r.mu_s_am2) {
        Ok(j) => (r.u_b_j - j) / (r.u_b_j - r.u_f_j),
        Err(_) => -1.0,
    }
}

/// Why SafeHold was entered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cause {
    /// By ground command: the state is still known.
    Commanded,
    /// Without a good state (bad cycles, or the plant declared lost).
    Lost,
}

/// Where SafeHold is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Phase {
    /// Not in SafeHold.
    Off,
    /// Today's SafeHold: mu_bar.
    NearHold,
    /// Lost state: Eq. 10 on the prediction until `until_ns`.
    Predict {
        /// The end of the grace, in ns.
        until_ns: u64,
    },
    /// The committed capture on `ladder()[rung]`, started at `t0_ns`.
    Capture {
        /// Index into the ladder.
        rung: usize,
        /// Its start, in ns.
        t0_ns: u64,
    },
    /// The schedule is over: mu_bar, the passive near equilibrium.
    Done,
}

impl Phase {
    /// The name housekeeping and the log show.
    pub const fn as_str(&self) -> &'static str {
        match self {
            Phase::Off => "off",
            Phase::NearHold => "near_hold",
            Phase::Predict { .. } => "predict",
            Phase::Capture { .. } => "capture",
            Phase::Done => "done",
        }
    }
}

/// The safe mode's state between cycles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeHold {
    /// The phase.
    pub phase: Phase,
    /// The prediction flown in Predict (and the state the rung was chosen on).
    pub x_pred: State,
    /// The time `x_pred` is for, in ns.
    pub x_pred_t_ns: u64,
    /// The chosen rung, once a capture started.
    pub rung: Option<Rung>,
    /// The chosen rung's certificate.
    pub cert: f64,
    /// The chosen rung was certified (false: the largest rung, uncertified).
    pub certified: bool,
    /// The capture's start and end, in ns (end `u64::MAX`: held for good).
    pub capture_ns: Option<(u64, u64)>,
}

impl Default for SafeHold {
    fn default() -> Self {
        Self {
            phase: Phase::Off,
            x_pred: [0.0; 6],
            x_pred_t_ns: 0,
            rung: None,
            cert: f64::NAN,
            certified: true,
            capture_ns: None,
        }
    }
}

impl SafeHold {
    /// SafeHold entered at `now_ns`. `last`: the last good state, already propagated to
    /// now for a lost entry (None: never had one, or too old to predict); `far_target`
    /// decides when there is no state at all.
    pub fn enter(
        d: &SafeDesign,
        p: &FormationParams,
        last: Option<&State>,
        now_ns: u64,
        cause: Cause,
        predictable: bool,
        far_target: bool,
    ) -> Self {
        let capture = match last {
            None => far_target,
            Some(x) => !d.near_hold(p, x),
        } && d.n_rungs > 0;
        // No state ever: the rung is chosen as if the formation rested on the far root.
        let rest_far = [
            0.0,
            0.0,
            d.rho_far_m,
            0.0,
            omega_rad_s(p) * d.rho_far_m,
            0.0,
        ];
        let x0 = last.copied().unwrap_or(rest_far);
        let mut s = Self {
            phase: Phase::NearHold,
            x_pred: x0,
            ..Self::default()
        };
        if capture {
            if cause == Cause::Lost && predictable && last.is_some() && d.predict_ns > 0 {
                s.phase = Phase::Predict {
                    until_ns: now_ns.saturating_add(d.predict_ns),
                };
            } else {
                s.start_capture(d, p, now_ns);
            }
        }
        s
    }

    /// Chooses the rung on `x_pred` and starts the schedule at `now_ns`.
    pub fn start_capture(&mut self, d: &SafeDesign, p: &FormationParams, now_ns: u64) {
        match d.choose_rung(p, &self.x_pred) {
            Some((i, cert, certified)) => {
                let r = d.rungs.get(i).copied().unwrap_or(NO_RUNG);
                self.rung = Some(r);
                self.cert = cert;
                self.certified = certified;
                self.capture_ns = Some((now_ns, now_ns.saturating_add(d.capture_ns(&r))));
                self.phase = Phase::Capture {
                    rung: i,
                    t0_ns: now_ns,
                };
            }
            None => self.phase = Phase::NearHold,
        }
    }

    /// The dipole of this cycle before the common clamp, in A m^2, for the open-loop
    /// phases; `None` in Predict (the caller flies Eq. 10 on `x_pred`). Ends Predict on
    /// time and the schedule when it is over.
    pub fn open_loop_am2(
        &mut self,
        d: &SafeDesign,
        p: &FormationParams,
        now_ns: u64,
    ) -> Option<f64> {
        if let Phase::Predict { until_ns } = self.phase {
            if now_ns >= until_ns {
                self.start_capture(d, p, now_ns);
            }
        }
        match self.phase {
            Phase::Predict { .. } => None,
            Phase::Capture { rung, t0_ns } => {
                let Some(r) = d.rungs.get(rung) else {
                    self.phase = Phase::Done;
                    return Some(d.mu_bar_am2);
                };
                let tau_s = now_ns.saturating_sub(t0_ns) as f64 * 1e-9;
                let (mu, over) = d.schedule(r, tau_s);
                if over {
                    self.phase = Phase::Done;
                }
                Some(mu)
            }
            Phase::Off | Phase::NearHold | Phase::Done => Some(d.mu_bar_am2),
        }
    }

    /// The committed capture's end, in ns, while it runs (good states do not end it).
    pub fn committed_until_ns(&self) -> Option<u64> {
        match self.phase {
            Phase::Capture { .. } => self.capture_ns.map(|(_, end)| end),
            _ => None,
        }
    }
}
