//! [1] the loop in one process: the controller step, the plant cycle and the lockstep cycle
//! without a transport, in batches.

use crate::launcher::error::{Error, Result};
use fsw_core::control::{Controller, GainSet};
use fsw_core::design::{paper_weights, target_equilibrium, TargetRoot};
use fsw_core::linear::linearize_equilibrium;
use fsw_core::lqr::lqr_in_plane;
use interfaces::PlantState;
use serde_json::json;
use std::hint::black_box;
use std::time::Instant;
use wire::LoopPlant;

use super::*;

pub(super) fn in_process(cx: &mut Ctx) -> Result<()> {
    say("\n[1] in process (no IPC)");
    let cfg = fsw_linux::config::controller_config(&cx.far)
        .map_err(|e| Error::failed("the far scenario", e))?;
    let mut ctl = Controller::new(&cfg).map_err(|e| Error::failed("the far controller", e))?;
    let x_bar = ctl.x_bar();
    let mut s = PlantState {
        param_hash: cfg.params.hash(),
        flags: PlantState::FLAG_LOCKSTEP,
        ..PlantState::default()
    };
    s.set_state_array(x_bar);
    let mut k = 0u64;
    let batches = if cx.opts.quick { 50 } else { 300 };
    let step = Dist::of(&batched(batches, 1000, || {
        k += 1;
        s.seq = k;
        s.t_ns = k * cfg.period_ns;
        s.rho_m = x_bar[2] + if k & 1 == 0 { 1e-3 } else { -1e-3 };
        black_box(ctl.step(Some(black_box(&s)), s.t_ns));
    }));
    say(&format!(
        "  controller step (Regulate, batches of 1000): {}",
        step.line("ns")
    ));
    let p = cx.far.formation;
    let design = Dist::of(&batched(if cx.opts.quick { 30 } else { 200 }, 20, || {
        black_box(GainSet::design(black_box(&p), TargetRoot::Far, None)).ok();
    }));
    say(&format!(
        "  gain design (far equilibrium + linearization + CARE, GainSet::design): {}",
        scaled(&design, 1e-3).line("us")
    ));
    let w = paper_weights(TargetRoot::Far);
    let eq =
        target_equilibrium(&p, TargetRoot::Far).map_err(|e| Error::failed("far equilibrium", e))?;
    let lin = linearize_equilibrium(&p, &eq).map_err(|e| Error::failed("linearization", e))?;
    let care = Dist::of(&batched(if cx.opts.quick { 30 } else { 200 }, 50, || {
        black_box(lqr_in_plane(black_box(&lin), black_box(&w))).ok();
    }));
    say(&format!(
        "  CARE + K alone (lqr_in_plane, 4 in-plane states): {}",
        scaled(&care, 1e-3).line("us")
    ));
    // One plant period from the initial state, and the whole loop with no IPC.
    let base = LoopPlant::new(&cx.far)?;
    let mut lp = base.clone();
    let mu_bar = cx.far.formation.mu_bar_am2;
    let plant_period = Dist::of(
        &(0..if cx.opts.quick { 100 } else { 1000 })
            .map(|_| {
                let mut p = base.clone();
                let t = Instant::now();
                let r = p.advance_only(mu_bar);
                let ns = t.elapsed().as_nanos() as f64;
                r.map(|_| ns)
            })
            .collect::<Result<Vec<_>, _>>()?,
    );
    say(&format!(
        "  plant period (advance_to over 1/rate_hz = 0.1 s, ideal coil, far start): {}",
        scaled(&plant_period, 1e-3).line("us")
    ));
    let mut ctl = Controller::new(&cfg).map_err(|e| Error::failed("", e))?;
    let t = Instant::now();
    for k in 0..cx.cycles {
        lp.in_process_cycle(&mut ctl, k)?;
    }
    let loop_s = t.elapsed().as_secs_f64();
    let sim_s = cx.cycles as f64 / cx.far.control.rate_hz;
    say(&format!(
        "  closed loop in one process, {} cycles ({sim_s} s of flight): {loop_s:.4} s, {:.0} x real time; final rho = {:.9} m",
        cx.cycles,
        sim_s / loop_s,
        lp.rho_m()
    ));
    cx.put("step_ns", step.json());
    cx.put("step_ns_median", json!(step.p50));
    cx.put("design_us", scaled(&design, 1e-3).json());
    cx.put("design_us_median", json!(design.p50 / 1e3));
    cx.put("care_us_median", json!(care.p50 / 1e3));
    cx.put("plant_period_us", scaled(&plant_period, 1e-3).json());
    cx.put("in_process_loop_s", json!(loop_s));
    cx.put("in_process_rho_final_m", json!(lp.rho_m()));
    Ok(())
}
