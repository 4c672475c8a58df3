//! The rules of a plant-sim/fsw pair ([`Pair`], [`run_pair`]): who ended it, how the
//! other is stopped, the timeout, the progress lines, the record of the run.

use crate::launcher::progress::{self, Progress};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::process::ChildStdout;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use super::*;

/// A plant-sim/fsw pair to run, and the rules it runs by (module doc).
#[derive(Debug, Clone)]
pub struct Pair {
    /// The plant side.
    pub plant: Program,
    /// The flight side (the fsw, or an emulator running the firmware).
    pub fsw: Program,
    /// Programs started after the two and stopped with them (a bridge); one that
    /// dies fails the run like the fsw.
    pub helpers: Vec<Program>,
    /// Grace period between end of run / SIGTERM and the next step.
    pub grace: Duration,
    /// Wall-clock limit of the whole run.
    pub timeout: Option<Duration>,
    /// How often the children are looked at.
    pub poll: Duration,
    /// Draw the progress line under this label; plant-sim's stdout is then
    /// read for `progress` lines, anything else goes to its log.
    pub progress: Option<String>,
    /// Stop on `sil`'s SIGINT/SIGTERM (installs the handlers). Off, a signal
    /// ends `sil` and PDEATHSIG ends the children.
    pub interruptible: bool,
    /// Told once plant-sim has finished the run (exited with 0), before the fsw is
    /// waited for: its files are complete, and a caller can read them while the fsw
    /// still writes its reports.
    pub plant_done: Option<std::sync::mpsc::Sender<()>>,
    /// Printed on stderr once, at plant-sim's first progress line (the pair is up and
    /// flying): e.g. the instance and the `sil cmd` line that reaches it.
    pub up_line: Option<String>,
}

impl Pair {
    /// The two with the defaults: grace [`DEFAULT_GRACE`], no timeout, poll
    /// [`DEFAULT_POLL`], no progress line, interruptible.
    pub fn new(plant: Program, fsw: Program) -> Self {
        Self {
            plant,
            fsw,
            helpers: Vec::new(),
            grace: DEFAULT_GRACE,
            timeout: None,
            poll: DEFAULT_POLL,
            progress: None,
            up_line: None,
            interruptible: true,
            plant_done: None,
        }
    }
}

/// Which of a pair's programs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Who {
    /// The plant side.
    Plant,
    /// The flight side.
    Fsw,
    /// Helper `i` of [`Pair::helpers`].
    Helper(usize),
}

/// How a pair ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// plant-sim finished the run.
    Completed,
    /// A child died; the others were stopped.
    Died {
        /// Which one.
        who: Who,
        /// Its name ([`Program::name`]).
        name: String,
        /// How, in words ("exited with code 1", "was killed by signal 9").
        how: String,
    },
    /// A child could not be started; nothing is left running.
    SpawnFailed {
        /// Which one.
        who: Who,
        /// Its name ([`Program::name`]).
        name: String,
        /// What failed.
        error: String,
    },
    /// Still running after [`Pair::timeout`]; all were stopped.
    Timeout {
        /// The limit, in seconds.
        after_s: f64,
    },
    /// `sil` got SIGINT or SIGTERM; all were stopped.
    Interrupted {
        /// The signal number.
        signal: i32,
    },
}

/// What happened during a pair's run, for the summary and timing files.
#[derive(Debug, Clone)]
pub struct Record {
    /// How it ended.
    pub outcome: Outcome,
    /// plant-sim's exit code (negative: killed by that signal); `None` if never started.
    pub plant_exit: Option<i32>,
    /// fsw's exit code (negative: killed by that signal); `None` if never started.
    pub fsw_exit: Option<i32>,
    /// fsw did not end by itself after the run and was stopped by `sil`.
    pub fsw_stopped_by_sil: bool,
    /// Wall time from the first spawn to every child gone, in seconds.
    pub wall_s: f64,
    /// Wall time from the first spawn to plant-sim's first progress line, in seconds.
    pub startup_s: Option<f64>,
    /// Last simulated time reported by plant-sim, in seconds.
    pub last_t_s: Option<f64>,
    /// Run duration reported by plant-sim, in seconds.
    pub duration_s: Option<f64>,
    /// Progress lines received.
    pub progress_lines: u64,
}

impl Record {
    fn new() -> Self {
        Self {
            outcome: Outcome::Completed,
            plant_exit: None,
            fsw_exit: None,
            fsw_stopped_by_sil: false,
            wall_s: 0.0,
            startup_s: None,
            last_t_s: None,
            duration_s: None,
            progress_lines: 0,
        }
    }
}

/// Forwards plant-sim's stdout: `progress` lines to the supervisor, anything else to `log`.
pub(super) fn forward_stdout(out: ChildStdout, log: Option<File>) -> mpsc::Receiver<(f64, f64)> {
    let (tx, rx) = mpsc::channel();
    let mut log = log;
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            match progress::parse_line(&line) {
                Some(p) => {
                    if tx.send(p).is_err() {
                        return;
                    }
                }
                None => {
                    if let Some(f) = log.as_mut() {
                        let _ = writeln!(f, "{line}");
                    }
                }
            }
        }
    });
    rx
}

/// Runs a pair (module doc): spawns all, watches, stops all. Blocks until every
/// child is gone; nothing it started outlives it.
pub fn run_pair(pair: &Pair) -> Record {
    if pair.interruptible {
        install_signal_handlers();
    }
    let started = Instant::now();
    let mut rec = Record::new();
    let mut plant_prog = pair.plant.clone();
    let tracking = pair.progress.is_some();
    if tracking {
        plant_prog.stdout = Output::Piped;
    }
    let fail = |rec: &mut Record, who: Who, name: &str, e: LaunchError| {
        rec.outcome = Outcome::SpawnFailed {
            who,
            name: name.to_string(),
            error: e.to_string(),
        };
        rec.wall_s = started.elapsed().as_secs_f64();
    };
    let mut plant = match spawn(&plant_prog) {
        Ok(c) => c,
        Err(e) => {
            fail(&mut rec, Who::Plant, &pair.plant.name, e);
            return rec;
        }
    };
    let mut fsw = match spawn(&pair.fsw) {
        Ok(c) => c,
        Err(e) => {
            rec.plant_exit = Some(exit_code(plant.stop(pair.grace)));
            fail(&mut rec, Who::Fsw, &pair.fsw.name, e);
            return rec;
        }
    };
    let mut helpers = Vec::with_capacity(pair.helpers.len());
    for (i, h) in pair.helpers.iter().enumerate() {
        match spawn(h) {
            Ok(c) => helpers.push(c),
            Err(e) => {
                for c in [&mut plant, &mut fsw].into_iter().chain(helpers.iter_mut()) {
                    c.signal_group(libc::SIGTERM);
                }
                rec.plant_exit = Some(exit_code(plant.stop(pair.grace)));
                rec.fsw_exit = Some(exit_code(fsw.stop(pair.grace)));
                for c in &mut helpers {
                    c.stop(pair.grace);
                }
                fail(&mut rec, Who::Helper(i), &h.name, e);
                return rec;
            }
        }
    }

    let rx = match plant.take_stdout() {
        Some(out) if tracking => {
            let log = pair
                .plant
                .log_path()
                .and_then(|p| OpenOptions::new().append(true).open(p).ok());
            Some(forward_stdout(out, log))
        }
        _ => None,
    };
    let mut bar = pair.progress.as_deref().map(Progress::new);
    let on_line = |(t, d): (f64, f64), rec: &mut Record, bar: &mut Option<Progress>| {
        if rec.startup_s.is_none() {
            rec.startup_s = Some(started.elapsed().as_secs_f64());
            if let Some(l) = &pair.up_line {
                eprintln!("{l}");
            }
        }
        rec.progress_lines += 1;
        rec.last_t_s = Some(t);
        rec.duration_s = Some(d);
        if let Some(b) = bar.as_mut() {
            b.update(t, d);
        }
    };
    let died = |who: Who, name: &str, how: String| Outcome::Died {
        who,
        name: name.to_string(),
        how,
    };

    let outcome = loop {
        if let Some(rx) = &rx {
            while let Ok(l) = rx.try_recv() {
                on_line(l, &mut rec, &mut bar);
            }
        }
        if pair.interruptible {
            if let Some(sig) = pending_signal() {
                break Outcome::Interrupted { signal: sig };
            }
        }
        if let Some((i, s)) = helpers
            .iter_mut()
            .enumerate()
            .find_map(|(i, h)| h.poll().filter(|s| !s.success()).map(|s| (i, s)))
        {
            break died(Who::Helper(i), &pair.helpers[i].name, describe(s));
        }
        match (plant.poll(), fsw.poll()) {
            (Some(p), _) if p.success() => break Outcome::Completed,
            (Some(p), _) => break died(Who::Plant, &pair.plant.name, describe(p)),
            (None, Some(f)) if !f.success() => {
                break died(Who::Fsw, &pair.fsw.name, describe(f));
            }
            (None, Some(_)) => {
                // fsw said it is done; plant-sim must follow promptly (and is
                // looked for as often as after its last progress line).
                match plant.wait_for_polling(pair.grace, pair.poll.min(FINAL_POLL)) {
                    Some(p) if p.success() => break Outcome::Completed,
                    Some(p) => break died(Who::Plant, &pair.plant.name, describe(p)),
                    None => {
                        break died(
                            Who::Fsw,
                            &pair.fsw.name,
                            format!(
                                "exited with code 0 before {} finished the run",
                                pair.plant.name
                            ),
                        )
                    }
                }
            }
            (None, None) => {}
        }
        if let Some(limit) = pair.timeout {
            if started.elapsed() >= limit {
                break Outcome::Timeout {
                    after_s: limit.as_secs_f64(),
                };
            }
        }
        let over = rec
            .last_t_s
            .zip(rec.duration_s)
            .is_some_and(|(t, d)| t >= d);
        std::thread::sleep(if over {
            pair.poll.min(FINAL_POLL)
        } else {
            pair.poll
        });
    };

    match &outcome {
        Outcome::Completed => {
            if let Some(tx) = &pair.plant_done {
                // A caller that stopped listening needs no word.
                let _ = tx.send(());
            }
            plant.reap();
            if fsw
                .wait_for_polling(pair.grace, pair.poll.min(FINAL_POLL))
                .is_none()
            {
                rec.fsw_stopped_by_sil = true;
            }
            for h in &mut helpers {
                h.signal_group(libc::SIGTERM);
            }
            fsw.stop(pair.grace);
        }
        Outcome::Died { who, .. } => {
            // The others first, then the dead one's group (its helpers).
            if *who != Who::Fsw {
                fsw.stop(pair.grace);
            }
            if *who != Who::Plant {
                plant.stop(pair.grace);
            }
            for h in &mut helpers {
                h.signal_group(libc::SIGTERM);
            }
        }
        Outcome::Interrupted { .. } | Outcome::SpawnFailed { .. } | Outcome::Timeout { .. } => {
            // All at once, so none waits on another's grace period.
            for c in [&mut plant, &mut fsw].into_iter().chain(helpers.iter_mut()) {
                c.signal_group(libc::SIGTERM);
            }
        }
    }
    for c in [&mut plant, &mut fsw].into_iter().chain(helpers.iter_mut()) {
        c.stop(pair.grace);
    }
    // The last progress lines still in the pipe.
    if let Some(rx) = &rx {
        while let Ok(l) = rx.recv_timeout(Duration::from_millis(200)) {
            on_line(l, &mut rec, &mut bar);
        }
    }
    if let Some(b) = bar.as_mut() {
        b.finish();
    }
    rec.plant_exit = plant.status().map(exit_code);
    rec.fsw_exit = fsw.status().map(exit_code);
    rec.wall_s = started.elapsed().as_secs_f64();
    rec.outcome = outcome;
    rec
}
