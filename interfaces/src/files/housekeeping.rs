//! `housekeeping.json`: the fsw's counters and design figures at the end of a run.
//!
//! This module owns the keys. The fsw fills a [`HousekeepingFile`] and writes it
//! ([`HousekeepingFile::write`]); `sil`, the bench and the tests read it back
//! ([`HousekeepingFile::read`]) into the same type, never by string keys. Every
//! field is optional on reading, so a file from an older fsw (or a fake one in a
//! test) reads with what it has; a JSON `null` (a NaN figure) reads as `None`.
//! Fields are declared in alphabetical order, the order the file has always had.
//!
//! ```
//! use interfaces::files::housekeeping::HousekeepingFile;
//! let hk = HousekeepingFile { cycles: Some(30_000), rho_target_m: Some(0.7), ..Default::default() };
//! let text = hk.to_json();
//! assert!(text.contains("\"cycles\": 30000"));
//! assert_eq!(HousekeepingFile::from_json(&text).unwrap(), hk);
//! ```

use std::collections::BTreeMap;
use std::path::Path;
use std::string::String;

use serde::{Deserialize, Serialize};

use super::FileError;

/// The file name inside a run's fsw output directory.
pub const FILE_NAME: &str = "housekeeping.json";

/// Every key of `housekeeping.json`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct HousekeepingFile {
    /// Processor-in-the-loop: the board's figures (instructions, stack, text), as
    /// `fsw-board` measured them; copied whole into summary.json's `board`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub board: Option<serde_json::Value>,
    /// Dipole commands sent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub commands_sent: Option<u64>,
    /// Control cycles run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cycles: Option<u64>,
    /// Real time: control deadlines the loop passed over because it was already past
    /// them (an overrun or a wake-up a period late); it goes on at the next deadline
    /// ahead instead of running the missed cycles back to back. Absent in lockstep.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deadlines_skipped: Option<u64>,
    /// Navigation: estimate rows not kept (the buffer was full).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub estimate_rows_dropped: Option<u64>,
    /// Cycles written to `flight.log`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flight_log_cycles: Option<u64>,
    /// Records of `flight.log` dropped (real time, a full queue): a log with drops is
    /// marked so in its end record, and `sil replay` refuses it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flight_log_dropped: Option<u64>,
    /// The mode at the end (`standby`, `regulate`, `safehold`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub final_mode: Option<String>,
    /// Where the fsw flew: absent on the host, `qemu-mps2-an386` on the board.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fsw_target: Option<String>,
    /// Ground commands accepted.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ground_commands_accepted: Option<u64>,
    /// Ground commands rejected.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ground_commands_rejected: Option<u64>,
    /// The integral trim added to Eq. 10 at the end, in A m^2 (only with `[control]
    /// integral_time_s`, and from the host fsw only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub integral_trim_am2: Option<f64>,
    /// The gain K in force at the end, order [theta1, theta2, rho, u1, u2, u3].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k: Option<[f64; 6]>,
    /// The scalar Eq. 10 was flown in (`f64` or `f32`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub law_scalar: Option<String>,
    /// Processor-in-the-loop: the UART link's counters, board and host side; copied
    /// whole into summary.json's `board_link`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link: Option<serde_json::Value>,
    /// Mode changes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode_changes: Option<u64>,
    /// Feedforward dipole mu_bar in force at the end, in A m^2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mu_bar_am2: Option<f64>,
    /// Navigation: mean normalized innovation squared over the updates (NaN/null
    /// without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nav_mean_nis: Option<f64>,
    /// Navigation: predictions the filter could not make (a state out of range).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nav_prediction_errors: Option<u64>,
    /// Navigation: measurements rejected by the innovation gate.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nav_rejected: Option<u64>,
    /// Navigation: filter restarts (first measurement, plant restarts, long gaps).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nav_restarts: Option<u64>,
    /// Navigation: measurement updates.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nav_updates: Option<u64>,
    /// Cycles whose step overran the period.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub overruns: Option<u64>,
    /// The formation parameter hash, `0x` and 16 hex digits.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub param_hash: Option<String>,
    /// Times the plant went silent and came back.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peer_losses: Option<u64>,
    /// Plant restarts seen (a new epoch).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plant_restarts: Option<u64>,
    /// The scheduling class the real-time loop got (`fifo` or `other`); `null` in
    /// lockstep, which never changes it (written, as it always was).
    pub realtime_policy: Option<String>,
    /// Rejected states by reason (the `RejectReason` names).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rejects: Option<BTreeMap<String, u64>>,
    /// Rejected states, all reasons.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rejects_total: Option<u64>,
    /// Target separation at the end, in metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rho_target_m: Option<f64>,
    /// SafeHold's capture: its start, in s of run time (absent: no capture this run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safehold_capture_start_s: Option<f64>,
    /// SafeHold's capture: when its schedule ends (null: the safe dipole is held for
    /// good), in s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safehold_capture_end_s: Option<f64>,
    /// SafeHold's last capture: the rung's energy certificate (>= 0.25 certified).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safehold_cert: Option<f64>,
    /// SafeHold's last capture: false when no rung was certified and the largest flew.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safehold_certified: Option<bool>,
    /// SafeHold's last capture: the safe dipole mu_s held, in A m^2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safehold_mu_s_am2: Option<f64>,
    /// SafeHold's phase at the end: `off`, `near_hold`, `predict`, `capture`, `done`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safehold_phase: Option<String>,
    /// SafeHold's last capture: the rung's kappa (its saddle at kappa times the far gap).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safehold_rung_kappa: Option<f64>,
    /// Cycles without a new state.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub silent_cycles: Option<u64>,
    /// Plant states received.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub states_received: Option<u64>,
    /// Largest controller step, in ns.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step_ns_max: Option<u64>,
    /// Median controller step, in ns.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step_ns_p50: Option<u64>,
    /// 99th percentile controller step, in ns.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step_ns_p99: Option<u64>,
    /// Ground link: telecommands with a wrong CRC.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tc_bad_crc: Option<u64>,
    /// Ground link: telecommand datagrams received.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tc_datagrams: Option<u64>,
    /// Ground link: telecommands rejected, all reasons.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tc_dropped: Option<u64>,
    /// Ground link: malformed telecommands.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tc_malformed: Option<u64>,
    /// Ground link: telecommands with an out-of-range argument.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tc_out_of_range: Option<u64>,
    /// Ground link: oversized telecommand datagrams.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tc_oversized: Option<u64>,
    /// Ground link: replayed telecommands (an APID and sequence count already executed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tc_replayed: Option<u64>,
    /// Ground link: truncated telecommands.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tc_truncated: Option<u64>,
    /// Ground link: telecommands on an unknown APID.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tc_wrong_apid: Option<u64>,
    /// Per-cycle timing rows not kept (the buffer was full).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timing_rows_dropped: Option<u64>,
    /// Ground link: tm.ccsds packets the real-time writer dropped (its queue was full);
    /// 0 in lockstep, which waits for the disk instead.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tm_file_dropped: Option<u64>,
    /// Ground link: CCSDS telemetry packets written to tm.ccsds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tm_packets: Option<u64>,
    /// Ground link: telemetry packets not sent by UDP (decimated to keep the receiver whole).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tm_udp_decimated: Option<u64>,
    /// Ground link: telemetry datagrams the socket refused.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tm_udp_errors: Option<u64>,
    /// Ground link: telemetry datagrams sent to `[ground] tm_udp`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tm_udp_sent: Option<u64>,
    /// Wall-clock time of the run, in seconds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wall_s: Option<f64>,
    /// Largest controller step as the core measured it, in ns.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub worst_step_ns: Option<u64>,
    /// Keys this type does not know (written by a newer fsw), kept on reading.
    #[serde(flatten)]
    pub other: BTreeMap<String, serde_json::Value>,
}

impl HousekeepingFile {
    /// The file's text: pretty JSON and a final newline.
    pub fn to_json(&self) -> String {
        // A struct of numbers, strings and maps with string keys always serializes.
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }

    /// Parses the file's text; the error names the line and what was wrong.
    pub fn from_json(text: &str) -> Result<Self, String> {
        serde_json::from_str(text).map_err(|e| e.to_string())
    }

    /// Writes `dir/housekeeping.json`.
    pub fn write(&self, dir: &Path) -> Result<(), FileError> {
        let path = dir.join(FILE_NAME);
        std::fs::write(&path, self.to_json()).map_err(|error| FileError::Io { path, error })
    }

    /// Reads `dir/housekeeping.json`.
    pub fn read(dir: &Path) -> Result<Self, FileError> {
        let path = dir.join(FILE_NAME);
        let text = std::fs::read_to_string(&path).map_err(|error| FileError::Io {
            path: path.clone(),
            error,
        })?;
        Self::from_json(&text).map_err(|message| FileError::Format { path, message })
    }
}

/// The file's text, so that a failing check can show the whole file.
impl core::fmt::Display for HousekeepingFile {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.to_json())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_sorted_nan_is_null_and_unknown_keys_survive() {
        let hk = HousekeepingFile {
            wall_s: Some(1.5),
            cycles: Some(3),
            rho_target_m: Some(f64::NAN),
            k: Some([0.1, 0.0, -35.0, -1097.0, -97.0, 0.0]),
            ..Default::default()
        };
        let text = hk.to_json();
        let (c, k, r, w) = (
            text.find("\"cycles\"").unwrap(),
            text.find("\"k\"").unwrap(),
            text.find("\"rho_target_m\": null").unwrap(),
            text.find("\"wall_s\"").unwrap(),
        );
        assert!(c < k && k < r && r < w, "{text}");
        let back = HousekeepingFile::from_json(&text).unwrap();
        assert_eq!(back.rho_target_m, None);
        assert_eq!(back.k, hk.k);
        let newer =
            HousekeepingFile::from_json("{\"cycles\": 4, \"realtime\": {\"fifo\": true}}").unwrap();
        assert_eq!(newer.cycles, Some(4));
        assert!(newer.other.contains_key("realtime"));
        assert!(newer.to_json().contains("\"realtime\""));
        assert!(HousekeepingFile::from_json("{\"cycles\": \"x\"}").is_err());
    }

    #[test]
    fn a_full_file_is_byte_identical_to_the_sorted_json_object_it_replaced() {
        let hk = HousekeepingFile {
            commands_sent: Some(1),
            cycles: Some(2),
            final_mode: Some("regulate".into()),
            ground_commands_accepted: Some(3),
            ground_commands_rejected: Some(4),
            k: Some([0.12771, 0.0, -35.4715, -1097.54, -97.386, 0.0]),
            mode_changes: Some(5),
            mu_bar_am2: Some(0.2212),
            overruns: Some(6),
            param_hash: Some("0x0123456789abcdef".into()),
            peer_losses: Some(7),
            plant_restarts: Some(8),
            rejects: Some([("stale".to_string(), 9u64), ("contact".into(), 10)].into()),
            rejects_total: Some(19),
            rho_target_m: Some(0.7000141012),
            silent_cycles: Some(11),
            states_received: Some(12),
            step_ns_max: Some(13),
            step_ns_p50: Some(14),
            step_ns_p99: Some(15),
            timing_rows_dropped: Some(16),
            wall_s: Some(1.25),
            worst_step_ns: Some(17),
            ..Default::default()
        };
        // serde_json's Value keeps an object's keys sorted, as `json!` did.
        let value = serde_json::to_value(&hk).unwrap();
        // 23 keys and `realtime_policy`, which is always written (null in lockstep).
        assert_eq!(value.as_object().unwrap().len(), 24);
        let sorted = serde_json::to_string_pretty(&value).unwrap() + "\n";
        assert_eq!(hk.to_json(), sorted);
    }
}
