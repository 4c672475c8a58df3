//! The transport's own floor for `sil bench`: two threads on raw iceoryx2 publishers and
//! subscribers of the real message types, both busy-polling, with none of the link's
//! notifications, history delivery or sequence checks.
//!
//! Here rather than in the bench because its iceoryx2 code, like the links', is then
//! compiled once, in this crate (see [`super::PlantLink`]).

use std::time::{Duration, Instant};

use super::services::open_pubsub;
use super::{node, IpcService};
use interfaces::messages::{Channel, DipoleCommand, PlantState};

/// What failed and why: the bench's error (`what`, `cause`).
pub type Failed = (String, String);

fn failed(what: &str, e: impl std::fmt::Display) -> Failed {
    (what.to_owned(), e.to_string())
}

/// `n` round trips (after `n / 10` unrecorded) of a [`PlantState`] out and a
/// [`DipoleCommand`] back between two threads over raw iceoryx2 ports, both ends
/// busy-polling, each answer awaited at most `answer_timeout`. Returns each round trip's wall time, in ns.
pub fn raw_pingpong(
    instance: &str,
    n: usize,
    answer_timeout: Duration,
) -> Result<Vec<f64>, Failed> {
    let instance = instance.to_owned();
    let inst = instance.clone();
    // The answering end: its own node and ports (iceoryx2's ipc ports stay on their thread).
    let pong = std::thread::Builder::new()
        .name("raw-pong".into())
        .spawn(move || -> Result<(), Failed> {
            let node = node(&format!("bench-raw-pong-{inst}")).map_err(|e| failed("node", e))?;
            let states = open_pubsub::<IpcService, PlantState>(&node, &inst, Channel::PlantState)
                .map_err(|e| failed("service", e))?;
            let cmds =
                open_pubsub::<IpcService, DipoleCommand>(&node, &inst, Channel::DipoleCommand)
                    .map_err(|e| failed("service", e))?;
            let sub = states
                .subscriber_builder()
                .create()
                .map_err(|e| failed("subscriber", e))?;
            let publ = cmds
                .publisher_builder()
                .create()
                .map_err(|e| failed("publisher", e))?;
            let mut last = Instant::now();
            loop {
                match sub.receive().map_err(|e| failed("receive", e))? {
                    Some(s) => {
                        let seq = s.payload().seq;
                        let cmd = DipoleCommand {
                            seq,
                            ..DipoleCommand::default()
                        };
                        publ.send_copy(cmd).map_err(|e| failed("send", e))?;
                        if seq == u64::MAX {
                            return Ok(());
                        }
                        last = Instant::now();
                    }
                    None if last.elapsed() > answer_timeout => {
                        return Err(failed(
                            "raw ping-pong",
                            format!("no state for {} s", answer_timeout.as_secs_f64()),
                        ))
                    }
                    None => core::hint::spin_loop(),
                }
            }
        })
        .map_err(|e| failed("thread", e))?;
    let node = node(&format!("bench-raw-ping-{instance}")).map_err(|e| failed("node", e))?;
    let states = open_pubsub::<IpcService, PlantState>(&node, &instance, Channel::PlantState)
        .map_err(|e| failed("service", e))?;
    let cmds = open_pubsub::<IpcService, DipoleCommand>(&node, &instance, Channel::DipoleCommand)
        .map_err(|e| failed("service", e))?;
    let publ = states
        .publisher_builder()
        .create()
        .map_err(|e| failed("publisher", e))?;
    let sub = cmds
        .subscriber_builder()
        .create()
        .map_err(|e| failed("subscriber", e))?;
    let round = |seq: u64, resend: bool| -> Result<(), Failed> {
        let msg = PlantState {
            seq,
            ..PlantState::default()
        };
        publ.send_copy(msg).map_err(|e| failed("send", e))?;
        let t0 = Instant::now();
        let mut sent = t0;
        loop {
            if let Some(c) = sub.receive().map_err(|e| failed("receive", e))? {
                if c.payload().seq == seq {
                    return Ok(());
                }
            }
            // Until both ends are connected a sample can reach nobody: say it again.
            if resend && sent.elapsed() > Duration::from_millis(1) {
                publ.send_copy(msg).map_err(|e| failed("send", e))?;
                sent = Instant::now();
            }
            if t0.elapsed() > answer_timeout {
                return Err(failed(
                    "raw ping-pong",
                    format!("no answer to {seq} for {} s", answer_timeout.as_secs_f64()),
                ));
            }
            core::hint::spin_loop();
        }
    };
    let warm = (n / 10).max(10);
    let mut out = Vec::with_capacity(n);
    let mut result = round(0, true);
    for k in 1..=(warm + n) as u64 {
        if result.is_err() {
            break;
        }
        let t0 = Instant::now();
        result = round(k, false);
        if k as usize > warm {
            out.push(t0.elapsed().as_nanos() as f64);
        }
    }
    // The end message is answered too (u64::MAX), then the pong thread returns.
    let _ = publ.send_copy(PlantState {
        seq: u64::MAX,
        ..PlantState::default()
    });
    let joined = pong.join().map_err(|_| failed("raw-pong", "panicked"))?;
    result?;
    joined?;
    Ok(out)
}
