//! Ground-segment test helpers: `tm.ccsds` decoded by the fsw's codec, telemetry.csv
//! bits by seq, and the Python side (the XTCE-driven decoder, yamcs-client) run in the
//! venv of `deploy/ground/yamcs-ctl.sh`.
//!
//! Java, python3 or pip may be missing on a bare machine: [`have`] skips with the reason,
//! unless `FLUXPIN_GROUND_REQUIRED=1` (set by `.ci/run`, which installs them), where the
//! test fails instead.

use crate::{repo_root, Telemetry};
use fsw_core::ccsds::codec::{decode, split_packets, Value};
use fsw_core::ccsds::table::Direction;
use std::collections::HashMap;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;

/// One decoded telemetry packet: its container name, CCSDS sequence count and values by
/// field name. Floats are kept as their bits (`Value::F64`), text as text.
#[derive(Debug, Clone)]
pub struct Packet {
    /// Container name (`fsw_state`, `housekeeping`, `event`).
    pub name: String,
    /// CCSDS sequence count.
    pub seq_count: u16,
    /// Field values by name.
    pub values: HashMap<String, Value<'static>>,
}

impl Packet {
    /// An integer (or enum, bool) field.
    pub fn u(&self, k: &str) -> u64 {
        self.values
            .get(k)
            .unwrap_or_else(|| panic!("{}: no field {k}", self.name))
            .as_u64()
    }

    /// A float field's bits.
    pub fn bits(&self, k: &str) -> u64 {
        match self.values.get(k) {
            Some(Value::F64(v)) => v.to_bits(),
            other => panic!("{}.{k} is not a float: {other:?}", self.name),
        }
    }

    /// A float field.
    pub fn f(&self, k: &str) -> f64 {
        f64::from_bits(self.bits(k))
    }

    /// A text field.
    pub fn text(&self, k: &str) -> String {
        match self.values.get(k) {
            Some(Value::Text(s)) => s.to_string(),
            other => panic!("{}.{k} is not text: {other:?}", self.name),
        }
    }
}

/// Every packet of `dir/tm.ccsds`, in file order; panics on a byte that is not part of
/// a whole, valid packet.
pub fn tm_packets(dir: &Path) -> Vec<Packet> {
    let path = dir.join("tm.ccsds");
    let bytes: &'static [u8] = Box::leak(
        std::fs::read(&path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            .into_boxed_slice(),
    );
    split_packets(bytes)
        .enumerate()
        .map(|(i, p)| {
            let p = p.unwrap_or_else(|e| panic!("{}: packet {i}: {e}", path.display()));
            let d = decode::<{ fsw_core::ccsds::table::MAX_TM_FIELDS }>(Direction::Tm, p)
                .unwrap_or_else(|e| panic!("{}: packet {i}: {e}", path.display()));
            Packet {
                name: d.def.name.to_string(),
                seq_count: d.seq_count,
                values: d
                    .def
                    .fields
                    .iter()
                    .zip(d.values)
                    .map(|(f, v)| (f.name.to_string(), v))
                    .collect(),
            }
        })
        .collect()
}

/// The packets called `name`.
pub fn named<'a>(p: &'a [Packet], name: &str) -> Vec<&'a Packet> {
    p.iter().filter(|x| x.name == name).collect()
}

/// telemetry.csv's (rho_m, mu_cmd_am2) bits by seq.
pub fn telemetry_bits(dir: &Path) -> HashMap<u64, (u64, u64)> {
    let t = Telemetry::read(dir);
    let (seq, rho, mu) = (t.col("seq"), t.col("rho_m"), t.col("mu_cmd_am2"));
    (0..t.rows)
        .map(|i| (seq[i] as u64, (rho[i].to_bits(), mu[i].to_bits())))
        .collect()
}

/// `FLUXPIN_GROUND_REQUIRED=1`: a missing tool fails the test instead of skipping it.
pub fn required() -> bool {
    std::env::var("FLUXPIN_GROUND_REQUIRED").is_ok_and(|v| v == "1")
}

/// True when `ok`; else skips (prints why, returns false) or, when [`required`], fails.
pub fn have(what: &str, ok: bool) -> bool {
    if !ok {
        assert!(!required(), "{what} is missing (FLUXPIN_GROUND_REQUIRED=1)");
        crate::skipped(&format!(
            "{what} is missing; set FLUXPIN_GROUND_REQUIRED=1 to fail instead"
        ));
    }
    ok
}

/// `deploy/ground/yamcs-ctl.sh`.
pub fn ctl() -> PathBuf {
    repo_root().join("deploy/ground/yamcs-ctl.sh")
}

/// Runs the venv's python with `args` (the script installs the venv on first use):
/// stdout, or the error text.
pub fn python(args: &[&OsStr]) -> Result<String, String> {
    let o = Command::new("bash")
        .arg(ctl())
        .arg("python")
        .args(args)
        .output()
        .map_err(|e| e.to_string())?;
    if o.status.success() {
        Ok(String::from_utf8_lossy(&o.stdout).into())
    } else {
        Err(String::from_utf8_lossy(&o.stderr).trim().to_string())
    }
}

/// The venv's python imports ccsdspy and yamcs-client.
pub fn python_ok() -> bool {
    match python(&["-c".as_ref(), "import ccsdspy, yamcs.client".as_ref()]) {
        Ok(_) => true,
        Err(e) => {
            eprintln!("{e}");
            false
        }
    }
}

/// Java runs.
pub fn java_ok() -> bool {
    Command::new("java")
        .arg("-version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// A free loopback UDP port (bound and released; a test uses it at once).
pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// A free loopback TCP port.
pub fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// The bits of a float printed by the Python side as 16 hex digits.
pub fn hex_bits(v: &serde_json::Value) -> u64 {
    let s = v.as_str().unwrap_or_else(|| panic!("{v} is not hex text"));
    u64::from_str_radix(s, 16).unwrap_or_else(|e| panic!("{s}: {e}"))
}

/// Waits until the fsw running into `dir` opened its ground link (tm.ccsds exists; the TC
/// socket is bound with it), at most 30 s.
pub fn wait_for_link(dir: &Path) {
    let t = std::time::Instant::now();
    while !dir.join("tm.ccsds").exists() {
        assert!(
            t.elapsed() < std::time::Duration::from_secs(30),
            "the fsw never opened its link"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}
