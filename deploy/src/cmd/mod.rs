//! `sil cmd INSTANCE COMMAND [ARGS]`: sends one ground command to a running fsw and
//! prints its acknowledgement.
//!
//! Commands: `ping`, `set-target RHO_M [RATE_M_S]`, `set-mode standby|regulate|safehold`,
//! `load-gains GAIN_FILE` (a file written by `fsw-design --gains`), `activate-gains`,
//! `schedule-list`, `schedule-delete ID`. Any of them may end with `--exec-time-s S`: the
//! fsw queues it in its on-board schedule and executes it at fsw time S (the
//! acknowledgement printed is the insertion's, "scheduled as id N for t = S s"; the
//! execution's own goes down as an event).
//! Exit codes: 0 accepted, 1 rejected (the reason is printed), 2 bad command line,
//! 3 no acknowledgement within the timeout (no fsw on that instance?).

use crate::launcher::error::{Error, FileOp, IoContext, Result};
use interfaces::{CommandAck, CommandKind, GroundCommand};
use runtime::ipc;
use std::path::Path;
use std::time::{Duration, Instant};

/// How long to wait for the acknowledgement.
pub const ACK_TIMEOUT: Duration = Duration::from_secs(5);

/// Usage text.
pub const USAGE: &str = "usage: sil cmd INSTANCE ping | set-target RHO_M [RATE_M_S] | set-mode standby|regulate|safehold | load-gains GAIN_FILE | activate-gains | schedule-list | schedule-delete ID  [--exec-time-s S]";

const AT: &str = "cmd";

/// Builds the command from the words after the instance id (`--exec-time-s S`, anywhere
/// after the command word, sets its time tag; NaN and negative times are the fsw's to
/// refuse, with the reason, like every other time it cannot take).
pub fn parse(all: &[String]) -> Result<GroundCommand> {
    let mut exec_time_s = 0.0;
    let mut kept: Vec<String> = Vec::with_capacity(all.len());
    let mut it = all.iter();
    while let Some(w) = it.next() {
        if w == "--exec-time-s" {
            let v = it
                .next()
                .ok_or_else(|| Error::missing(AT, "--exec-time-s S", USAGE))?;
            exec_time_s = v
                .parse::<f64>()
                .map_err(|_| Error::value(AT, "--exec-time-s", format!("{v:?}"), "a time in s"))?;
        } else {
            kept.push(w.clone());
        }
    }
    let mut c = parse_words(&kept)?;
    c.exec_time_s = exec_time_s;
    Ok(c)
}

fn parse_words(words: &[String]) -> Result<GroundCommand> {
    let num = |i: usize, what: &str| -> Result<f64> {
        let w = words
            .get(i)
            .ok_or_else(|| Error::missing(AT, what, USAGE))?;
        w.parse::<f64>()
            .map_err(|_| Error::value(AT, what, format!("{w:?}"), "a number"))
    };
    let mut c = GroundCommand::default();
    match words.first().map(String::as_str) {
        Some("ping") => c.kind = CommandKind::Ping as u32,
        Some("activate-gains") => c.kind = CommandKind::ActivateGains as u32,
        Some("schedule-list") => c.kind = CommandKind::ScheduleList as u32,
        Some("schedule-delete") => {
            c.kind = CommandKind::ScheduleDelete as u32;
            let w = words
                .get(1)
                .ok_or_else(|| Error::missing(AT, "ID", USAGE))?;
            // Whether it is queued is the fsw's to say (with the reason).
            c.schedule_id = w.parse::<u16>().map_err(|_| {
                Error::value(AT, "ID", format!("{w:?}"), "a schedule id, 0 ..= 65535")
            })?;
        }
        Some("set-target") => {
            c.kind = CommandKind::SetTarget as u32;
            c.target_rho_m = num(1, "RHO_M")?;
            c.rate_m_s = if words.len() > 2 {
                num(2, "RATE_M_S")?
            } else {
                0.0
            };
        }
        Some("set-mode") => {
            c.kind = CommandKind::SetMode as u32;
            let m = words
                .get(1)
                .ok_or_else(|| Error::missing(AT, "MODE", USAGE))?;
            c.mode = fsw_linux::ground::mode_from_str(m)
                .ok_or_else(|| {
                    Error::value(AT, "MODE", format!("{m:?}"), "standby, regulate, safehold")
                })?
                .as_u32();
        }
        Some("load-gains") => {
            c.kind = CommandKind::LoadGains as u32;
            let path = words
                .get(1)
                .ok_or_else(|| Error::missing(AT, "GAIN_FILE", USAGE))?;
            let p = Path::new(path);
            let text = std::fs::read_to_string(p).at(p, FileOp::Read)?;
            let t: toml::Table =
                toml::from_str(&text).map_err(|e| Error::content(p, "", e.message()))?;
            let f = |k: &str| -> Result<f64> {
                t.get(k)
                    .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
                    .ok_or_else(|| Error::content(p, k, "missing or not a number"))
            };
            c.rho_ref_m = f("rho_ref_m")?;
            c.mu_bar_am2 = f("mu_bar_am2")?;
            let k = t
                .get("k")
                .and_then(|v| v.as_array())
                .filter(|a| a.len() == 6)
                .ok_or_else(|| Error::content(p, "k", "must be an array of 6 numbers"))?;
            for (i, v) in k.iter().enumerate() {
                c.k[i] = v
                    .as_float()
                    .or(v.as_integer().map(|x| x as f64))
                    .ok_or_else(|| Error::content(p, format!("k[{i}]"), "is not a number"))?;
            }
            let h = t
                .get("param_hash")
                .and_then(|v| v.as_str())
                .ok_or_else(|| Error::content(p, "param_hash", "is missing"))?;
            c.param_hash = u64::from_str_radix(h.trim_start_matches("0x"), 16).map_err(|_| {
                Error::content(p, "param_hash", format!("{h:?} is not hexadecimal"))
            })?;
        }
        Some(other) => {
            return Err(Error::unknown(
                AT,
                format!("ground command {other:?}"),
                USAGE,
            ))
        }
        None => return Err(Error::missing(AT, "COMMAND", USAGE)),
    }
    Ok(c)
}

/// Runs `sil cmd`; returns the exit code.
pub fn cmd_verb(args: &[String]) -> i32 {
    let Some((instance, words)) = args.split_first() else {
        eprintln!("sil cmd: {USAGE}");
        return 2;
    };
    if let Err(e) = interfaces::validate_instance_id(instance) {
        eprintln!("sil cmd: instance {instance:?}: {e}");
        return 2;
    }
    let mut cmd = match parse(words) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("sil cmd: {e}");
            return 2;
        }
    };
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    cmd.id = (u64::from(std::process::id()) << 32) ^ nanos;
    // The command-once rule: an fsw that starts after this instant never executes it.
    cmd.sent_mono_ns = runtime::rt::monotonic_ns();
    match send_and_wait(instance, &cmd) {
        Ok(Some(a)) if a.is_accepted() => {
            println!("accepted: {}", a.reason());
            0
        }
        Ok(Some(a)) => {
            println!("rejected: {}", a.reason());
            1
        }
        Ok(None) => {
            eprintln!(
                "sil cmd: no acknowledgement from instance {instance} within {} s (is an fsw running there?)",
                ACK_TIMEOUT.as_secs()
            );
            3
        }
        Err(e) => {
            eprintln!("sil cmd: {e}");
            1
        }
    }
}

fn send_and_wait(instance: &str, cmd: &GroundCommand) -> Result<Option<CommandAck>> {
    let node = ipc::node(&format!("fluxpin-ground-{}", std::process::id()))
        .map_err(|e| Error::failed("iceoryx2 node", e))?;
    // The acknowledgement subscriber before the command's publisher: a fast fsw's answer
    // has a subscriber to reach.
    let acks = ipc::CommandAckSubscriber::open(&node, instance).map_err(|e| match e {
        ipc::PortOpenError::Service(e) => Error::failed("acknowledgement service", e),
        ipc::PortOpenError::Port(e) => Error::failed("acknowledgement subscriber", e),
    })?;
    let publisher = ipc::GroundCommandPublisher::open(&node, instance).map_err(|e| match e {
        ipc::PortOpenError::Service(e) => Error::failed("ground command service", e),
        ipc::PortOpenError::Port(e) => Error::failed(
            format!("another ground tool is commanding instance {instance}"),
            e,
        ),
    })?;
    publisher.send(cmd).map_err(|e| Error::failed("send", e))?;
    let until = Instant::now() + ACK_TIMEOUT;
    while Instant::now() < until {
        while let Ok(Some(a)) = acks.receive() {
            if a.id == cmd.id {
                return Ok(Some(a));
            }
        }
        // The fsw polls once per cycle; keep the sample reachable for a late subscriber.
        let _ = publisher.update_connections();
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(None)
}
