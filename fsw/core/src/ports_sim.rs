//! An in-memory plant for ports without the plant simulator: the design model
//! (Eqs. 4-7, [`crate::model::rhs`]) under a fixed-step RK4, with an ideal coil
//! (zero-order hold on the commanded dipole) and a perfect sensor.
//!
//! This module owns the bench a port is checked against before it meets the
//! real plant: the `#![no_std]` example in `fsw/nostd-check` flies it from its
//! timer tick, and the host test `fsw/linux/tests/embedded_port.rs` flies the same
//! plant through the Linux runner's iceoryx2 link; both print the same
//! commands, bit for bit. It is `no_std`, allocation-free, and uses the same
//! f64 operations in every build. It is **not** the truth model: that is
//! `plant-sim` (independent equations, an adaptive integrator, coil dynamics).
//!
//! `&ModelPlant` is both a [`StateSource`] (the state at the current tick, once
//! per tick) and a [`DipoleSink`] (the dipole held over the next period), so
//! one plant can stand on both sides of [`crate::ports::run_cycle`].

use crate::model::{rhs, ModelError, State};
use crate::ports::{DipoleSink, StateSource};
use core::cell::Cell;
use core::convert::Infallible;
use interfaces::{DipoleCommand, FormationParams, PlantState};

/// The design model on a fixed-step RK4, one control period per [`ModelPlant::advance`].
#[derive(Debug, Clone)]
pub struct ModelPlant {
    params: FormationParams,
    param_hash: u64,
    x: State,
    tick: u64,
    period_ns: u64,
    substeps: u32,
    mu_am2: Cell<f64>,
    fresh: Cell<bool>,
}

impl ModelPlant {
    /// The plant at tick 0 in state `x0`, holding mu_bar of `params`, taking `substeps`
    /// RK4 steps (at least 1) per control period of `period_ns`.
    pub fn new(params: FormationParams, x0: State, period_ns: u64, substeps: u32) -> Self {
        Self {
            param_hash: params.hash(),
            mu_am2: Cell::new(params.mu_bar_am2),
            params,
            x: x0,
            tick: 0,
            period_ns,
            substeps: substeps.max(1),
            fresh: Cell::new(true),
        }
    }

    /// The state [theta1, theta2, rho, u1, u2, u3] now.
    pub fn state(&self) -> &State {
        &self.x
    }

    /// Control periods integrated so far.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Simulated time, in ns.
    pub fn t_ns(&self) -> u64 {
        self.tick.saturating_mul(self.period_ns)
    }

    /// The dipole held now, in A m^2.
    pub fn dipole_am2(&self) -> f64 {
        self.mu_am2.get()
    }

    /// The sample the sensor gives now (seq = tick, t = tick x period).
    pub fn sample(&self) -> PlantState {
        let mut s = PlantState {
            seq: self.tick,
            t_ns: self.t_ns(),
            mu_measured_am2: self.mu_am2.get(),
            param_hash: self.param_hash,
            epoch: 1,
            flags: PlantState::FLAG_LOCKSTEP,
            ..PlantState::default()
        };
        s.set_state_array(self.x);
        s
    }

    /// Holds `mu_am2` over the next period (the ideal coil).
    pub fn command(&self, mu_am2: f64) {
        self.mu_am2.set(mu_am2);
    }

    /// Integrates one control period with the held dipole and moves to the next tick.
    /// On error (contact, non-finite) nothing changes.
    pub fn advance(&mut self) -> Result<(), ModelError> {
        let h = self.period_ns as f64 * 1e-9 / f64::from(self.substeps);
        let mu = self.mu_am2.get();
        let mut x = self.x;
        for _ in 0..self.substeps {
            x = rk4(&self.params, &x, mu, h)?;
        }
        self.x = x;
        self.tick += 1;
        self.fresh.set(true);
        Ok(())
    }
}

/// One classical RK4 step of Eqs. 4-7 with the dipole held.
pub fn rk4(p: &FormationParams, x: &State, mu_am2: f64, h: f64) -> Result<State, ModelError> {
    let at = |k: &State, c: f64| -> State { core::array::from_fn(|i| x[i] + c * k[i]) };
    let k1 = rhs(p, x, mu_am2)?;
    let k2 = rhs(p, &at(&k1, 0.5 * h), mu_am2)?;
    let k3 = rhs(p, &at(&k2, 0.5 * h), mu_am2)?;
    let k4 = rhs(p, &at(&k3, h), mu_am2)?;
    Ok(core::array::from_fn(|i| {
        x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    }))
}

impl StateSource for &ModelPlant {
    type Error = Infallible;
    fn latest_state(&mut self) -> Result<Option<PlantState>, Infallible> {
        Ok(if self.fresh.replace(false) {
            Some(self.sample())
        } else {
            None
        })
    }
}

impl DipoleSink for &ModelPlant {
    type Error = Infallible;
    fn apply(&mut self, cmd: &DipoleCommand) -> Result<(), Infallible> {
        self.command(cmd.mu_fp_am2);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::equilibria;
    use std::prelude::rust_2021::*;

    #[test]
    fn holds_an_equilibrium_and_samples_once_per_tick() {
        let p = FormationParams::default();
        let eq = equilibria(&p).unwrap();
        let e = eq.as_slice()[1];
        let mut plant = ModelPlant::new(p, e.state(), 100_000_000, 10);
        plant.command(e.mu_bar_am2);
        let mut src = &plant;
        assert!(src.latest_state().unwrap().is_some());
        assert!(src.latest_state().unwrap().is_none());
        for _ in 0..100 {
            plant.advance().unwrap();
        }
        assert_eq!(plant.t_ns(), 10_000_000_000);
        // The far root is unstable, but 10 s from rest barely moves it.
        assert!(
            (plant.state()[2] - e.rho_m).abs() < 1e-9,
            "{:?}",
            plant.state()
        );
    }
}
