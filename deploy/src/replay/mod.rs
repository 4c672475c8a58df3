//! `sil replay RUN_DIR [--out DIR] [--gains FILE] [--scenario FILE] [--fsw-target host|qemu]
//! [--dump CSV] [--no-plot]`: a run's flight core flown again on its `flight.log`.
//!
//! This module owns the verb: its command line, its exit codes (0 identical, 1 diverged,
//! 2 a log or an argument it cannot use, 3 it could not run), its outputs (`replay.json`,
//! `dipole-replay.svg`, the `--dump` CSV) and the verdict line it ends with. The replay
//! itself is `fsw_linux::replay` (host); a log it cannot use is refused before anything
//! is written, and the run directory it reads is never written to.

use fsw_linux::flight_log::{self, FlightLog};
use fsw_linux::plot::{draw_svg, LinePlot, Series};
use fsw_linux::replay::{compare, replay_host, write_dump, Overrides, Replayed, Verdict};
use std::path::{Path, PathBuf};

/// Exit code of an identical replay.
pub const EXIT_IDENTICAL: i32 = 0;
/// Exit code of a diverged replay.
pub const EXIT_DIVERGED: i32 = 1;
/// Exit code of a log or an argument the replay cannot use.
pub const EXIT_UNUSABLE: i32 = 2;
/// Exit code of a replay that could not run (QEMU missing or failed).
pub const EXIT_COULD_NOT_RUN: i32 = 3;

/// The usage line.
pub const USAGE: &str = "usage: sil replay RUN_DIR [--out DIR] [--gains FILE] [--scenario FILE] [--fsw-target host|qemu] [--dump CSV] [--no-plot]";

/// `sil replay`'s parsed command line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplayArgs {
    /// The run directory holding `flight.log`.
    pub run_dir: PathBuf,
    /// Where the outputs go (default `out/replay-<run dir name>`).
    pub out: Option<PathBuf>,
    /// A gain file to fly instead of the log's.
    pub gains: Option<PathBuf>,
    /// A scenario to fly instead of the log's (same formation).
    pub scenario: Option<PathBuf>,
    /// Where the core flies.
    pub fsw_target: crate::launcher::board::FswTarget,
    /// Every cycle as CSV, here.
    pub dump: Option<PathBuf>,
    /// No plot (the figure's drawing is most of a short replay's time).
    pub no_plot: bool,
}

/// Parses the arguments after `replay`; `Ok(None)` after `--help`.
pub fn parse_args(rest: &[String]) -> Result<Option<ReplayArgs>, String> {
    let (rest, fsw_target) =
        crate::launcher::board::take_fsw_target(rest).map_err(|e| e.to_string())?;
    let mut run_dir = None;
    let (mut out, mut gains, mut scenario, mut dump, mut no_plot) = (None, None, None, None, false);
    let mut it = rest.iter();
    while let Some(a) = it.next() {
        let slot = match a.as_str() {
            "-h" | "--help" => return Ok(None),
            "--no-plot" => {
                no_plot = true;
                continue;
            }
            "--out" | "-o" => &mut out,
            "--gains" => &mut gains,
            "--scenario" => &mut scenario,
            "--dump" => &mut dump,
            s if s.starts_with('-') && s.len() > 1 => {
                return Err(format!(
                    "replay: unknown option `{s}` (allowed --out, --gains, --scenario, --fsw-target, --dump, --no-plot); {USAGE}"
                ))
            }
            s => {
                if run_dir.replace(PathBuf::from(s)).is_some() {
                    return Err(format!("replay: one RUN_DIR only (`{s}` is a second); {USAGE}"));
                }
                continue;
            }
        };
        let Some(v) = it.next() else {
            return Err(format!("replay: `{a}` needs a value; {USAGE}"));
        };
        if slot.replace(PathBuf::from(v)).is_some() {
            return Err(format!("replay: `{a}` given twice; {USAGE}"));
        }
    }
    let run_dir = run_dir.ok_or_else(|| format!("replay: missing RUN_DIR; {USAGE}"))?;
    Ok(Some(ReplayArgs {
        run_dir,
        out,
        gains,
        scenario,
        fsw_target,
        dump,
        no_plot,
    }))
}

/// The default output directory: `out/replay-<run dir name>`.
pub fn default_out(run_dir: &Path) -> PathBuf {
    let name = run_dir
        .canonicalize()
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .or_else(|| {
            run_dir
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
        })
        .unwrap_or_else(|| "run".into());
    PathBuf::from("out").join(format!("replay-{name}"))
}

/// Why a replay stopped before a verdict, with its exit code.
struct Stop(i32, String);

/// `sil replay ARGS`: the exit code.
pub fn replay_verb(rest: &[String]) -> i32 {
    let args = match parse_args(rest) {
        Ok(Some(a)) => a,
        Ok(None) => {
            println!("{USAGE}");
            return 0;
        }
        Err(e) => {
            eprintln!("sil: {e}");
            return EXIT_UNUSABLE;
        }
    };
    match replay(&args) {
        Ok(v) => {
            println!("{}", v.line());
            if v.identical {
                EXIT_IDENTICAL
            } else {
                EXIT_DIVERGED
            }
        }
        Err(Stop(code, m)) => {
            eprintln!("sil replay: {m}");
            code
        }
    }
}

/// Reads, replays, compares and writes the outputs.
fn replay(a: &ReplayArgs) -> Result<Verdict, Stop> {
    let unusable = |m: String| Stop(EXIT_UNUSABLE, m);
    let file = a.run_dir.join(flight_log::FILE_NAME);
    let log = flight_log::read(&file).map_err(|e| unusable(e.to_string()))?;
    let out = a.out.clone().unwrap_or_else(|| default_out(&a.run_dir));
    if same_dir(&out, &a.run_dir) {
        return Err(unusable(format!(
            "--out {} is the run directory: a replay never writes into the run it reads",
            out.display()
        )));
    }
    let o = Overrides {
        scenario: a.scenario.as_deref(),
        gains: a.gains.as_deref(),
    };
    let (replayed, target) = match a.fsw_target {
        crate::launcher::board::FswTarget::Host => {
            (replay_host(&log, &file, &o).map_err(unusable)?, "host")
        }
        crate::launcher::board::FswTarget::Qemu => {
            use crate::launcher::board::ReplayStop;
            // The core must build from the log on the host before QEMU is worth starting.
            let sc = fsw_linux::replay::scenario_checked(&log, &file, &o).map_err(unusable)?;
            let cmds = crate::launcher::board::replay_on_board(&log, sc, &o, &out).map_err(
                |e| match e {
                    ReplayStop::Unusable(m) => unusable(m),
                    ReplayStop::CouldNotRun(m) => Stop(EXIT_COULD_NOT_RUN, m),
                },
            )?;
            (
                cmds.into_iter().map(|cmd| Replayed { cmd }).collect(),
                "qemu",
            )
        }
    };
    let v = compare(&log, &replayed);
    std::fs::create_dir_all(&out)
        .map_err(|e| Stop(1, format!("cannot create {}: {e}", out.display())))?;
    let json = serde_json::to_string_pretty(&v.to_json(target)).unwrap_or_default();
    let path = out.join("replay.json");
    std::fs::write(&path, json + "\n")
        .map_err(|e| Stop(1, format!("cannot write {}: {e}", path.display())))?;
    if let Some(d) = &a.dump {
        write_dump(d, &log, &replayed).map_err(|e| Stop(1, e))?;
    }
    if !a.no_plot {
        plot(&out, &log, &replayed).map_err(|e| Stop(1, e))?;
    }
    Ok(v)
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// `dipole-replay.svg`: recorded and replayed dipole against the cycle's clock.
fn plot(out: &Path, log: &FlightLog, replayed: &[Replayed]) -> Result<(), String> {
    let t0 = log.cycles.first().map_or(0, |c| c.record.now_ns);
    let t = |c: &flight_log::LoggedCycle| c.record.now_ns.saturating_sub(t0) as f64 * 1e-9;
    let rec: Vec<(f64, f64)> = log
        .cycles
        .iter()
        .map(|c| (t(c), c.record.cmd.mu_fp_am2))
        .collect();
    let rep: Vec<(f64, f64)> = log
        .cycles
        .iter()
        .zip(replayed)
        .map(|(c, r)| (t(c), r.cmd.mu_fp_am2))
        .collect();
    let series = [
        Series {
            label: "recorded mu_cmd",
            points: &crate::report::telemetry::decimate(&rec, 4000),
            dashed: false,
        },
        Series {
            label: "replayed mu_cmd",
            points: &crate::report::telemetry::decimate(&rep, 4000),
            dashed: true,
        },
    ];
    draw_svg(
        &out.join("dipole-replay.svg"),
        &LinePlot {
            title: "Dipole command: recorded and replayed",
            x_label: "t since the first cycle [s]",
            y_label: "mu_FP [A m^2]",
            series: &series,
            markers: &[],
            y_range: None,
        },
    )
}
