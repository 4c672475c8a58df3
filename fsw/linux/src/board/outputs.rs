//! What the bridge writes in the output directory: housekeeping.json (the Linux fsw's
//! keys from the board's final counters, plus `fsw_target`, `board` and `link`),
//! timing.csv, board.csv, reference.csv and, with a filter, estimate.csv; and the
//! [`Record`] of the run they are made from. The formats are the ones sil and the PIL
//! tests read: every byte counts.

use super::Res;
use crate::ground::{write_reference, RefRow};
use crate::process::Failure;
use crate::runner::{mean_nis, reject_map, TimingRow};
use fsw_core::frame::{Ready, Report};
use interfaces::files::estimate;
use interfaces::files::housekeeping::HousekeepingFile;
use interfaces::files::timing;
use interfaces::Housekeeping;
use std::path::Path;

/// The machine QEMU emulates, as summary.json names it.
const FSW_TARGET: &str = "qemu-mps2-an386";

/// One answered cycle of board.csv.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct BoardRow {
    /// The board cycle index.
    pub(crate) cycle: u64,
    /// The plant state answered.
    pub(crate) seq: u64,
    /// Guest instructions of the cycle (QEMU -icount).
    pub(crate) instructions: u64,
    /// The cycle included a gain re-design.
    pub(crate) redesigned: bool,
}

/// Counters of the host side (housekeeping.json's `link.host`).
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub(crate) struct HostCounters {
    /// Board frames that did not decode.
    pub(crate) frames_refused: u64,
    /// States the board did not answer by the reply deadline.
    pub(crate) reply_timeouts: u64,
    /// Tick frames sent (stale cycles asked for).
    pub(crate) ticks_sent: u64,
    /// Commands published that answer no state.
    pub(crate) stale_commands: u64,
    /// Plant states received (the end of run not counted).
    pub(crate) states_received: u64,
    /// Ground commands sent to the board.
    pub(crate) ground_sent: u64,
    /// Acknowledgements received from the board.
    pub(crate) acks: u64,
    /// Faults injected.
    pub(crate) faults_injected: u64,
}

/// What a run recorded, from which the outputs are written.
#[derive(Debug, Default)]
pub(crate) struct Record {
    /// Per answered state (board.csv).
    pub(crate) board_rows: Vec<BoardRow>,
    /// Per answered state (reference.csv, written by the Linux fsw's own writer).
    pub(crate) reference: Vec<RefRow>,
    /// Per published command, timing.csv's row (step_ns = cycle_ns = the round trip).
    pub(crate) timing: Vec<TimingRow>,
    /// The estimate of every board cycle with one (estimate.csv).
    pub(crate) estimates: Vec<estimate::Row>,
    /// The host side's counters.
    pub(crate) host: HostCounters,
    /// Frames written to the board.
    pub(crate) frames_sent: u64,
    /// Ground commands accepted.
    pub(crate) acks_ok: u64,
    /// Ground commands rejected (on board, or here by the command-once rule).
    pub(crate) acks_bad: u64,
    /// The host's housekeeping (the board's final counters replace it where a Report came).
    pub(crate) hk: Housekeeping,
    /// "semihosting" or "uart".
    pub(crate) transport: &'static str,
    /// The board flies the navigation filter.
    pub(crate) nav: bool,
    /// What flight.log came to.
    pub(crate) flight_log: Option<crate::flight_log::writer::LogReport>,
}

/// The median and the maximum of `v` (0, 0 when empty).
fn median_max(mut v: Vec<u64>) -> (u64, u64) {
    v.sort_unstable();
    match (v.get(v.len() / 2), v.last()) {
        (Some(&med), Some(&max)) => (med, max),
        _ => (0, 0),
    }
}

/// housekeeping.json's `board`: the board's cost in guest instructions and bytes.
fn board_json(
    rec: &Record,
    ready: &Ready,
    report: Option<&Report>,
    text_bytes: u64,
) -> serde_json::Value {
    let steps: Vec<u64> = rec
        .board_rows
        .iter()
        .filter(|r| !r.redesigned)
        .map(|r| r.instructions)
        .collect();
    let flight_redesign = rec
        .board_rows
        .iter()
        .filter(|r| r.redesigned)
        .map(|r| r.instructions)
        .max()
        .unwrap_or(0);
    let (step_med, step_max) = median_max(steps);
    serde_json::json!({
        "units": "guest instructions (QEMU -icount shift=0 via the CMSDK timer, resolution 40), not Cortex-M4 cycles; bytes",
        "step_instructions_median": step_med,
        "step_instructions_max": step_max,
        "design_instructions": ready.design_instructions,
        "redesign_instructions_max": ready.redesign_instructions.max(flight_redesign),
        "redesigns_in_flight": rec.board_rows.iter().filter(|r| r.redesigned).count(),
        "stack_bytes_max": report.map_or(u64::from(ready.design_stack_bytes), |r| u64::from(r.stack_bytes_max)),
        "design_stack_bytes": ready.design_stack_bytes,
        "flight_stack_bytes": report.map(|r| r.flight_stack_bytes),
        "text_bytes": text_bytes,
    })
}

/// housekeeping.json's `link`: both ends' counters and the transport.
fn link_json(rec: &Record, report: Option<&Report>) -> serde_json::Value {
    let b = report.map(|r| r.link).unwrap_or_default();
    let c = &rec.host;
    serde_json::json!({
        "board": {
            "frames_ok": b.frames_ok,
            "crc_errors": b.crc_errors,
            "malformed": b.malformed,
            "lost": b.lost,
            "stale_ticks": report.map(|r| r.stale_ticks),
        },
        "host": {
            "frames_sent": rec.frames_sent,
            "frames_refused": c.frames_refused,
            "reply_timeouts": c.reply_timeouts,
            "ticks_sent": c.ticks_sent,
            "stale_commands": c.stale_commands,
            "ground_commands_sent": c.ground_sent,
            "faults_injected": c.faults_injected,
        },
        "board_report": report.is_some(),
        "transport": rec.transport,
    })
}

/// housekeeping.json: the board's final counters where its Report came (the host's
/// otherwise), with the design, the link and, with a filter, the navigation counters.
fn housekeeping_file(
    rec: &Record,
    ready: &Ready,
    report: Option<&Report>,
    text_bytes: u64,
    wall_s: f64,
) -> HousekeepingFile {
    let hk = report.map_or(rec.hk, |r| r.hk);
    let mut file = HousekeepingFile {
        fsw_target: Some(FSW_TARGET.into()),
        board: Some(board_json(rec, ready, report, text_bytes)),
        link: Some(link_json(rec, report)),
        ground_commands_accepted: Some(rec.acks_ok),
        ground_commands_rejected: Some(rec.acks_bad),
        cycles: Some(hk.cycles),
        commands_sent: Some(rec.hk.commands_sent),
        rejects: Some(reject_map(&hk.rejects)),
        rejects_total: Some(hk.rejects.total()),
        mode_changes: Some(hk.mode_changes),
        // The board's own judging of its steps at the MCU clock (fsw_core::rate).
        overruns: Some(hk.overruns),
        worst_step_ns: Some(hk.worst_step_ns),
        rho_target_m: Some(hk.rho_target_m),
        mu_bar_am2: Some(ready.mu_bar_am2),
        k: Some(ready.k),
        final_mode: Some(
            interfaces::FswMode::try_from(hk.mode)
                .map_or("unknown", |m| m.as_str())
                .into(),
        ),
        param_hash: Some(format!("{:#018x}", rec.hk.param_hash)),
        states_received: Some(rec.host.states_received),
        silent_cycles: Some(rec.host.reply_timeouts),
        wall_s: Some(wall_s),
        ..Default::default()
    };
    if let Some(r) = report {
        // The host runner's keys, from the board's own safe mode.
        let safe = &r.safe;
        file.safehold_phase = Some(safe.phase_name().into());
        if let (Some((kappa, mu_s)), Some((start_ns, end_ns))) = (safe.rung, safe.capture_ns) {
            file.safehold_rung_kappa = Some(kappa);
            file.safehold_mu_s_am2 = Some(mu_s);
            file.safehold_certified = Some(safe.certified);
            file.safehold_cert = Some(safe.cert);
            file.safehold_capture_start_s = Some(start_ns as f64 * 1e-9);
            file.safehold_capture_end_s = (end_ns != u64::MAX).then_some(end_ns as f64 * 1e-9);
        }
    }
    if let Some(l) = rec.flight_log {
        file.flight_log_cycles = Some(l.cycles);
        file.flight_log_dropped = Some(l.dropped);
    }
    if rec.nav {
        let n = report.map(|r| r.nav).unwrap_or_default();
        file.nav_updates = Some(n.updates);
        file.nav_rejected = Some(n.rejected);
        file.nav_restarts = Some(n.restarts);
        file.nav_prediction_errors = Some(n.prediction_errors);
        file.nav_mean_nis = Some(mean_nis(&rec.estimates));
        file.estimate_rows_dropped = Some(0);
    }
    file
}

/// board.csv: per answered cycle, its guest instructions and re-design flag.
fn board_csv(rows: &[BoardRow]) -> String {
    let mut s = String::from("cycle,seq,instructions,redesigned\n");
    for r in rows {
        s += &format!(
            "{},{},{},{}\n",
            r.cycle,
            r.seq,
            r.instructions,
            u8::from(r.redesigned)
        );
    }
    s
}

/// Writes the outputs of `rec` in `dir`: estimate.csv (with a filter), housekeeping.json,
/// timing.csv, board.csv and reference.csv, in that order. `text_bytes` is the
/// firmware's `.text`, `wall_s` the run's wall time. The error names the file.
pub(crate) fn write(
    dir: &Path,
    rec: &Record,
    ready: &Ready,
    report: Option<&Report>,
    text_bytes: u64,
    wall_s: f64,
) -> Res<()> {
    let io =
        |p: &Path, e: std::io::Error| Failure::Other(format!("cannot write {}: {e}", p.display()));
    let file = housekeeping_file(rec, ready, report, text_bytes, wall_s);
    if rec.nav {
        let p = dir.join(estimate::FILE_NAME);
        std::fs::File::create(&p)
            .and_then(|f| estimate::write_rows(f, &rec.estimates))
            .map_err(|e| io(&p, e))?;
    }
    file.write(dir).map_err(|e| Failure::Other(e.to_string()))?;
    timing::write_file(&dir.join(timing::FILE_NAME), &rec.timing, &[])
        .map_err(|e| Failure::Other(e.to_string()))?;
    let p = dir.join("board.csv");
    std::fs::write(&p, board_csv(&rec.board_rows)).map_err(|e| io(&p, e))?;
    write_reference(dir, &rec.reference).map_err(Failure::Other)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(cycle: u64, instructions: u64, redesigned: bool) -> BoardRow {
        BoardRow {
            cycle,
            seq: cycle + 10,
            instructions,
            redesigned,
        }
    }

    #[test]
    fn median_max_of_odd_even_and_empty() {
        assert_eq!(median_max(vec![]), (0, 0));
        assert_eq!(median_max(vec![5, 1, 9]), (5, 9));
        assert_eq!(median_max(vec![4, 1, 3, 2]), (3, 4), "upper median");
    }

    #[test]
    fn board_csv_and_reference_csv_formats() {
        assert_eq!(
            board_csv(&[row(0, 1200, false), row(1, 98_000, true)]),
            "cycle,seq,instructions,redesigned\n0,10,1200,0\n1,11,98000,1\n"
        );
        assert_eq!(board_csv(&[]), "cycle,seq,instructions,redesigned\n");
        let rows = [
            RefRow {
                t_ns: 0,
                rho_ref_m: 1.0,
                mu_ref_am2: 0.5,
            },
            RefRow {
                t_ns: 1_500_000_000,
                rho_ref_m: 0.123456789,
                mu_ref_am2: -2.25,
            },
        ];
        let dir = std::env::temp_dir().join(format!("fsw-board-reference-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        write_reference(&dir, &rows).unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.join("reference.csv")).unwrap(),
            "t_s,rho_ref_m,mu_ref_am2\n0,1,0.5\n1.5,0.123456789,-2.25\n"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn record() -> Record {
        let mut rec = Record {
            board_rows: vec![row(0, 100, false), row(1, 300, false), row(2, 7000, true)],
            frames_sent: 42,
            acks_ok: 2,
            acks_bad: 1,
            transport: "semihosting",
            ..Record::default()
        };
        rec.host.states_received = 3;
        rec.host.reply_timeouts = 1;
        rec.host.faults_injected = 4;
        rec.hk.cycles = 3;
        rec.hk.commands_sent = 4;
        rec.hk.param_hash = 0xAB;
        rec
    }

    fn ready() -> Ready {
        Ready {
            design_instructions: 5_000_000,
            redesign_instructions: 6000,
            design_stack_bytes: 2048,
            mu_bar_am2: 1.5,
            ..Ready::default()
        }
    }

    #[test]
    fn board_json_takes_steps_without_redesigns_and_the_largest_redesign() {
        let j = board_json(&record(), &ready(), None, 4096);
        assert_eq!(j["step_instructions_median"], 300);
        assert_eq!(j["step_instructions_max"], 300);
        assert_eq!(
            j["redesign_instructions_max"], 7000,
            "the flight's beats the design's"
        );
        assert_eq!(j["redesigns_in_flight"], 1);
        assert_eq!(j["stack_bytes_max"], 2048, "the design's without a report");
        assert_eq!(j["flight_stack_bytes"], serde_json::Value::Null);
        assert_eq!(j["text_bytes"], 4096);
        let r = Report {
            stack_bytes_max: 3000,
            flight_stack_bytes: 900,
            ..Report::default()
        };
        let j = board_json(&record(), &ready(), Some(&r), 4096);
        assert_eq!(j["stack_bytes_max"], 3000);
        assert_eq!(j["flight_stack_bytes"], 900);
    }

    #[test]
    fn link_json_has_both_ends_and_says_whether_the_board_reported() {
        let j = link_json(&record(), None);
        assert_eq!(j["board_report"], false);
        assert_eq!(j["board"]["stale_ticks"], serde_json::Value::Null);
        assert_eq!(j["board"]["frames_ok"], 0);
        assert_eq!(j["host"]["frames_sent"], 42);
        assert_eq!(j["host"]["reply_timeouts"], 1);
        assert_eq!(j["host"]["faults_injected"], 4);
        assert_eq!(j["transport"], "semihosting");
        let mut r = Report {
            stale_ticks: 6,
            ..Report::default()
        };
        r.link.crc_errors = 2;
        let j = link_json(&record(), Some(&r));
        assert_eq!(j["board_report"], true);
        assert_eq!(j["board"]["stale_ticks"], 6);
        assert_eq!(j["board"]["crc_errors"], 2);
    }

    #[test]
    fn housekeeping_takes_the_boards_counters_where_it_reported() {
        let rec = record();
        let f = housekeeping_file(&rec, &ready(), None, 1, 2.5);
        assert_eq!(f.fsw_target.as_deref(), Some("qemu-mps2-an386"));
        assert_eq!(f.cycles, Some(3));
        assert_eq!(f.commands_sent, Some(4));
        assert_eq!(f.param_hash.as_deref(), Some("0x00000000000000ab"));
        assert_eq!(f.silent_cycles, Some(1));
        assert_eq!(f.states_received, Some(3));
        assert_eq!(f.ground_commands_accepted, Some(2));
        assert_eq!(f.ground_commands_rejected, Some(1));
        assert_eq!(f.mu_bar_am2, Some(1.5));
        assert_eq!(f.wall_s, Some(2.5));
        assert_eq!(f.nav_updates, None, "no nav keys without a filter");
        let mut r = Report::default();
        r.hk.cycles = 99;
        r.hk.commands_sent = 1;
        r.hk.mode = interfaces::FswMode::SafeHold as u32;
        let f = housekeeping_file(&rec, &ready(), Some(&r), 1, 2.5);
        assert_eq!(f.cycles, Some(99), "the board's count");
        assert_eq!(f.commands_sent, Some(4), "the host's: what it published");
        assert_eq!(f.final_mode.as_deref(), Some("safehold"));
        let nav = Record {
            nav: true,
            ..record()
        };
        let f = housekeeping_file(&nav, &ready(), None, 1, 2.5);
        assert_eq!(f.nav_updates, Some(0));
        assert_eq!(f.estimate_rows_dropped, Some(0));
    }

    #[test]
    fn write_puts_every_file_in_the_directory() {
        let dir = std::env::temp_dir().join(format!("fsw-board-outputs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let rec = Record {
            nav: true,
            ..record()
        };
        write(&dir, &rec, &ready(), None, 1, 0.5).unwrap();
        for f in [
            "housekeeping.json",
            "timing.csv",
            "board.csv",
            "reference.csv",
            estimate::FILE_NAME,
        ] {
            assert!(dir.join(f).is_file(), "{f}");
        }
        assert_eq!(
            std::fs::read_to_string(dir.join("board.csv")).unwrap(),
            board_csv(&rec.board_rows)
        );
        let e = write(&dir.join("missing"), &rec, &ready(), None, 1, 0.5).unwrap_err();
        assert!(
            e.into_message().starts_with("cannot write "),
            "names the file"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
