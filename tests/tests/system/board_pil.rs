//! Processor-in-the-loop: `sil run --fsw-target qemu` (the firmware on QEMU's mps2-an386,
//! bridged by `fsw-board` over the semihosting link, and over the UART in one test)
//! against `sil run` (the Linux fsw), and the link's faults.
//!
//! Needs QEMU and Debian's cross toolchain (`.ci/run` installs them, the board section).
//! Without them each test prints why and passes, unless `FLUXPIN_REQUIRE_BOARD=1`
//! (`.ci/run` sets it once the install worked), when it fails. The bit-identity runs fly
//! the canonical scenarios whole (3000 s each, about 10 s of wall time on the board over the default semihosting link;
//! the UART link is about 85x slower per cycle and flies 30 s);
//! the fault runs are shortened to 60 s of simulated time. `FLUXPIN_PIL_SECONDS` shortens
//! them all (a quicker look while working on the link).

use fluxpin_tests::procs::housekeeping;
use fluxpin_tests::{bin, out_dir, repo_root, sil_cmd, write_scenario};
use interfaces::files::housekeeping::HousekeepingFile;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// What sil needs for a board run (sil's own check is the one that counts; this one
/// only decides whether to skip).
fn missing_tools() -> Option<String> {
    let on_path = std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join("qemu-system-arm").is_file()));
    let toolchain = [
        "/usr/bin/cargo",
        "/usr/bin/rustc",
        "/usr/lib/rustlib/src/rust/library/core",
        "/usr/bin/ld.lld-22",
    ]
    .iter()
    .all(|f| Path::new(f).exists());
    (!(on_path && toolchain)).then(|| {
        "QEMU or Debian's cross toolchain missing: apt-get install rustc-web cargo-web rust-web-src rust-web-llvm lld-22 qemu-system-arm".to_string()
    })
}

/// Where sil builds the firmware (fluxpin_deploy::run::board::firmware_target_dir).
fn firmware_target_dir() -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(d) if !d.is_empty() => PathBuf::from(d).join("thumbv7em"),
        _ => repo_root().join("deploy/embedded/firmware/target"),
    }
}

pub(super) fn board_available() -> bool {
    let missing = missing_tools();
    if let Some(m) = &missing {
        assert!(
            std::env::var("FLUXPIN_REQUIRE_BOARD").as_deref() != Ok("1"),
            "FLUXPIN_REQUIRE_BOARD=1 but {m}"
        );
        fluxpin_tests::skipped(m);
    }
    missing.is_none()
}

/// A canonical scenario, its duration set to `secs` (None: as the file has it) unless
/// `FLUXPIN_PIL_SECONDS` is set, and optionally more of `[run]` replaced.
fn scenario(dir: &Path, name: &str, file: &str, run_extra: &str, secs: Option<f64>) -> PathBuf {
    let text = std::fs::read_to_string(repo_root().join("deploy/scenarios").join(file)).unwrap();
    let secs = std::env::var("FLUXPIN_PIL_SECONDS")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .or(secs);
    let mut out = String::new();
    for line in text.lines() {
        let t = line.trim_start();
        if let (Some(secs), true) = (secs, t.starts_with("duration_s")) {
            out += &format!("duration_s = {secs:?}\n");
        } else if !run_extra.is_empty() && t.starts_with("lockstep_timeout_s") {
            // replaced by run_extra
        } else {
            out += line;
            out.push('\n');
        }
        if t == "[run]" && !run_extra.is_empty() {
            out += run_extra;
            out.push('\n');
        }
    }
    write_scenario(dir, name, &out)
}

/// `sil run SCENARIO --out OUT EXTRA...` with the test's binaries and `env`.
fn sil_command(scenario: &Path, out: &Path, env: &[(&str, &str)], extra: &[&str]) -> Command {
    let mut c = Command::new(bin("sil"));
    c.arg("run")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .args(extra)
        .env("FLUXPIN_PLANT_SIM_BIN", bin("plant-sim"))
        .env("FLUXPIN_FSW_BIN", bin("fsw"))
        .env("FLUXPIN_BOARD_BRIDGE_BIN", bin("fsw-board"));
    for (k, v) in env {
        c.env(k, v);
    }
    c
}

pub(super) fn sil(scenario: &Path, out: &Path, target: &str, env: &[(&str, &str)]) -> Output {
    sil_command(scenario, out, env, &["--fsw-target", target])
        // The board designs for seconds at boot: with the short lockstep timeouts of the
        // fault runs the plant would give up on it (10 timeouts) before its first answer.
        .env("FLUXPIN_PLANT_WAIT_FOREVER", "1")
        .output()
        .expect("sil starts")
}

/// `sc` flown on the host into `dir/host` and on the board into `dir/qemu`, both must
/// complete; returns the two run directories.
pub(super) fn fly_both(sc: &Path, dir: &Path) -> (PathBuf, PathBuf) {
    let host = dir.join("host");
    let qemu = dir.join("qemu");
    ok(sil(sc, &host, "host", &[]), "host run");
    ok(sil(sc, &qemu, "qemu", &[]), "board run");
    (host, qemu)
}

pub(super) fn ok(o: Output, what: &str) -> Output {
    assert!(
        o.status.success(),
        "{what} failed ({}):\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// Telemetry rows as text fields: the file prints f64 shortest round-trip, so equal text
/// is equal bits.
fn rows(dir: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(dir.join("telemetry.csv")).expect("telemetry.csv");
    let mut l = text.lines();
    let header = l.next().unwrap().split(',').map(str::to_string).collect();
    (
        header,
        l.map(|r| r.split(',').map(str::to_string).collect())
            .collect(),
    )
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The link counters of a board run's housekeeping (fsw-board always writes them).
fn link(hk: &HousekeepingFile) -> &serde_json::Value {
    hk.link
        .as_ref()
        .expect("a board run's housekeeping has `link`")
}

/// mu_cmd_am2 and rho_m of every row of `b` equal `a`'s, bit for bit; returns the rows.
fn assert_bit_identical(a: &Path, b: &Path, upto: Option<usize>) -> usize {
    let (ha, ra) = rows(a);
    let (hb, rb) = rows(b);
    let n = upto.unwrap_or(ra.len());
    assert!(
        rb.len() >= n && ra.len() >= n,
        "rows: host {}, board {}, want {n}",
        ra.len(),
        rb.len()
    );
    if upto.is_none() {
        assert_eq!(ra.len(), rb.len(), "row counts differ");
    }
    for name in ["mu_cmd_am2", "rho_m"] {
        let (ia, ib) = (col(&ha, name), col(&hb, name));
        for (k, (x, y)) in ra.iter().zip(&rb).take(n).enumerate() {
            assert_eq!(
                x[ia], y[ib],
                "{name} differs at row {k}: host {} board {}",
                x[ia], y[ib]
            );
        }
    }
    n
}

/// Every `fsw_state` packet of `dir/tm.ccsds` (whole, CRC checked by the codec), as
/// (field name, value bits) without the generation time (wall-clock based).
fn fsw_state_packets(dir: &Path) -> Vec<Vec<(&'static str, u64)>> {
    use fsw_core::ccsds::codec::{decode, split_packets};
    use fsw_core::ccsds::table::{Direction, APID_FSW_STATE, FSW_STATE};
    let bytes = std::fs::read(dir.join("tm.ccsds")).expect("tm.ccsds");
    let mut out = Vec::new();
    for p in split_packets(&bytes) {
        let p = p.expect("whole packets");
        let apid = u16::from_be_bytes([p[0], p[1]]) & 0x07ff;
        if apid != APID_FSW_STATE {
            continue;
        }
        let d = decode::<16>(Direction::Tm, p).expect("a valid fsw_state packet");
        out.push(
            FSW_STATE
                .fields
                .iter()
                .zip(d.values.iter())
                .filter(|(f, _)| f.name != "time_unix_ms")
                .map(|(f, v)| (f.name, v.as_u64()))
                .collect(),
        );
    }
    out
}

fn check_board_figures(dir: &Path) {
    let s = summary(dir);
    assert_eq!(s["fsw_target"], "qemu-mps2-an386");
    for k in [
        "step_instructions_median",
        "step_instructions_max",
        "design_instructions",
        "redesign_instructions_max",
        "stack_bytes_max",
        "text_bytes",
    ] {
        let v = s["board"][k]
            .as_f64()
            .unwrap_or_else(|| panic!("board.{k} is not a number: {}", s["board"]));
        assert!(v > 0.0, "board.{k} = {v}");
    }
    let b = &s["board"];
    // A step is thousands of instructions, a design at least one CARE: orders, not values.
    assert!(
        b["step_instructions_median"].as_f64().unwrap() < 100_000.0,
        "{b}"
    );
    assert!(
        b["design_instructions"].as_f64().unwrap()
            > b["redesign_instructions_max"].as_f64().unwrap(),
        "{b}"
    );
    for f in [
        "telemetry.csv",
        "separation.svg",
        "dipole.svg",
        "timing.csv",
        "reference.csv",
        "board.csv",
        "tm.ccsds",
    ] {
        assert!(dir.join(f).exists(), "{f} missing");
    }
}

#[test]
fn far_and_near_on_the_board_are_bit_identical_to_the_host() {
    if !board_available() {
        return;
    }
    for file in ["far-controlled.toml", "near-controlled.toml"] {
        let dir = out_dir(&format!("pil-{file}"));
        let sc = scenario(&dir, file.trim_end_matches(".toml"), file, "", None);
        let (host, qemu) = fly_both(&sc, &dir);
        let n = assert_bit_identical(&host, &qemu, None);
        assert!(n >= 600, "{n} rows");
        // The CCSDS downlink too: one fsw_state per cycle, the same fields bit for bit.
        let (ph, pq) = (fsw_state_packets(&host), fsw_state_packets(&qemu));
        assert_eq!(ph.len(), n, "host fsw_state packets");
        assert!(ph == pq, "fsw_state packets differ between host and board");
        assert_eq!(
            summary(&qemu)["telemetry_rows"],
            summary(&host)["telemetry_rows"]
        );
        check_board_figures(&qemu);
        assert_eq!(summary(&host)["fsw_target"], "host");
        let hk = housekeeping(&qemu);
        assert_eq!(link(&hk)["host"]["frames_refused"], 0, "{hk}");
        assert_eq!(link(&hk)["board"]["crc_errors"], 0, "{hk}");
        assert_eq!(link(&hk)["transport"], "semihosting", "{hk}");
        eprintln!(
            "{file}: {n} rows bit-identical; board {}",
            summary(&qemu)["board"]
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// The UART link (`FLUXPIN_BOARD_LINK=uart`: CMSDK UART0 on QEMU's chardev socket, the
/// transport a real board's serial line is) carries the same frames byte by byte: a far
/// run over it is bit-identical to the host too, and a flipped state frame is refused by
/// its CRC and flown as a stale cycle on this link as on the default one.
#[test]
fn the_uart_link_flies_bit_identical_to_the_host() {
    if !board_available() {
        return;
    }
    let dir = out_dir("pil-uart");
    let sc = scenario(
        &dir,
        "far-uart",
        "far-controlled.toml",
        "lockstep_timeout_s = 0.6",
        Some(30.0),
    );
    let host = dir.join("host");
    ok(sil(&sc, &host, "host", &[]), "host run");
    let qemu = dir.join("qemu");
    ok(
        sil(&sc, &qemu, "qemu", &[("FLUXPIN_BOARD_LINK", "uart")]),
        "board run over the UART",
    );
    let n = assert_bit_identical(&host, &qemu, None);
    assert!(n >= 300, "{n} rows");
    let hk = housekeeping(&qemu);
    assert_eq!(link(&hk)["transport"], "uart", "{hk}");
    assert_eq!(link(&hk)["board"]["crc_errors"], 0, "{hk}");
    assert_eq!(link(&hk)["host"]["frames_refused"], 0, "{hk}");
    let flipped = dir.join("flipped");
    ok(
        sil(
            &sc,
            &flipped,
            "qemu",
            &[
                ("FLUXPIN_BOARD_LINK", "uart"),
                ("FLUXPIN_BOARD_FAULTS", "flip@50"),
            ],
        ),
        "board run over the UART with a flipped frame",
    );
    let hk = housekeeping(&flipped);
    let (lb, lh) = (&link(&hk)["board"], &link(&hk)["host"]);
    let refused = lb["crc_errors"].as_u64().unwrap() + lb["malformed"].as_u64().unwrap();
    assert!(refused >= 1, "board refused {refused} frames: {hk}");
    assert!(lh["reply_timeouts"].as_u64().unwrap() >= 1, "{hk}");
    assert_eq!(lh["ticks_sent"], lb["stale_ticks"], "{hk}");
    // A single fault costs a stale cycle and a re-sent state, never a different dipole.
    assert_bit_identical(&host, &flipped, None);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Eq. 10 from the row's own state with the board's gains: the independent check that a
/// regulating command is the law's answer to that state (not merely the host's number).
fn eq10(hk: &HousekeepingFile, row: &[String], h: &[String]) -> f64 {
    let k = hk.k.expect("housekeeping has k");
    let rho0 = hk.rho_target_m.expect("housekeeping has rho_target_m");
    let mu_bar = hk.mu_bar_am2.expect("housekeeping has mu_bar_am2");
    let v = |n: &str| row[col(h, n)].parse::<f64>().unwrap();
    let x = [
        v("theta1_rad"),
        v("theta2_rad"),
        v("rho_m"),
        v("u1_m_s"),
        v("u2_m_s"),
        v("u3_m_s"),
    ];
    let omega = fsw_core::model::omega_rad_s(&interfaces::FormationParams::default());
    let x_bar = [0.0, 0.0, rho0, 0.0, omega * rho0, 0.0];
    let kx: f64 = (0..6).map(|i| k[i] * (x[i] - x_bar[i])).sum();
    (mu_bar - kx).clamp(0.0, 10.0)
}

#[test]
fn link_faults_are_counted_and_no_wrong_dipole_is_applied() {
    if !board_available() {
        return;
    }
    let dir = out_dir("pil-faults");
    // A short plant timeout: each lost answer costs one timeout of wall time.
    let sc = scenario(
        &dir,
        "far-faults",
        "far-controlled.toml",
        "lockstep_timeout_s = 0.6",
        Some(60.0),
    );
    let host = dir.join("host");
    let qemu = dir.join("qemu");
    ok(sil(&sc, &host, "host", &[]), "host run");
    let faults = "flip@50,truncate@100,drop@150,flip-reply@200,stall@250:1500,\
                  drop@300,drop@300,drop@300,drop@300,drop@300,drop@300";
    let o = ok(
        sil(&sc, &qemu, "qemu", &[("FLUXPIN_BOARD_FAULTS", faults)]),
        "board run with faults",
    );
    let _ = o;
    let hk = housekeeping(&qemu);
    let (lb, lh) = (&link(&hk)["board"], &link(&hk)["host"]);
    eprintln!("link counters: {}", link(&hk));
    assert_eq!(lh["faults_injected"], 11, "{hk}");
    // flip and truncate: refused by the board's CRC/framing; drop: a gap in the link sequence.
    let refused = lb["crc_errors"].as_u64().unwrap() + lb["malformed"].as_u64().unwrap();
    assert!(refused >= 2, "board refused {refused} frames: {hk}");
    assert!(lb["lost"].as_u64().unwrap() >= 7, "{hk}");
    // flip-reply: refused by the host.
    assert!(lh["frames_refused"].as_u64().unwrap() >= 1, "{hk}");
    // Every fault without an answer was a stale cycle on board (a Tick).
    assert!(lh["reply_timeouts"].as_u64().unwrap() >= 11, "{hk}");
    assert_eq!(lh["ticks_sent"], lb["stale_ticks"], "{hk}");
    assert!(hk.rejects.as_ref().unwrap()["stale"] >= 11, "{hk}");
    // Six cycles in a row without a state: SafeHold, then Regulate again.
    let (h, rq) = rows(&qemu);
    let (_, rh) = rows(&host);
    assert_eq!(rq.len(), rh.len(), "the faulty run completed every row");
    let (im, imode) = (col(&h, "mu_cmd_am2"), col(&h, "mode"));
    assert_eq!(
        rq[300][imode], "safehold",
        "state 300 answered after six lost frames"
    );
    assert!(rq.last().unwrap()[imode] == "regulate");
    // Before the stall: the same commands as the host, bit for bit (single faults cost a
    // stale cycle and a re-sent state, never a different dipole).
    assert_bit_identical(&host, &qemu, Some(250));
    // From the stall on the flight differs from the host's, as it must: the 1.5 s stall
    // outlasts two plant timeouts, so the stopped board finds state 250 three times and
    // three Ticks queued on its link when it resumes, answers the first and counts the
    // others bad (a repeated seq, a stale cycle): five bad cycles are SafeHold. At the far
    // root that is the lost-state grace (Predict): Eq. 10 on the prediction of the last
    // good state, which in this noise-free run follows the row's own state to well under
    // a micrometre; Regulate commands Eq. 10 of the row's own state (within rounding of the
    // sum order); never anything else.
    for (k, r) in rq.iter().enumerate().skip(250) {
        let mu: f64 = r[im].parse().unwrap();
        match r[imode].as_str() {
            "safehold" => {
                let want = eq10(&hk, r, &h);
                assert!(
                    (mu - want).abs() < 1e-6,
                    "row {k}: SafeHold {mu} vs Eq. 10 {want}"
                );
            }
            "regulate" => {
                let want = eq10(&hk, r, &h);
                assert!(
                    (mu - want).abs() <= 1e-12 * want.abs().max(1.0),
                    "row {k}: {mu} vs Eq. 10 {want}"
                );
            }
            m => panic!("row {k}: mode {m}"),
        }
    }
    // A lost answer leaves the bridge unable to say whether the board stepped: its flight
    // log is marked with a drop for each, and replay refuses it by name.
    assert!(hk.flight_log_dropped.unwrap() >= 11, "{hk}");
    let o = Command::new(bin("sil"))
        .arg("replay")
        .arg(&qemu)
        .arg("--out")
        .arg(dir.join("replay"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("the log has drops"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn qemu_left_for(sil_pid: u32) -> Vec<String> {
    let tag = format!("fluxpin-board-sil-{sil_pid}-");
    let mut left = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        if let Ok(c) = std::fs::read(e.path().join("cmdline")) {
            let c = String::from_utf8_lossy(&c).replace('\0', " ");
            if c.contains(&tag) {
                left.push(c);
            }
        }
    }
    left
}

fn sil_spawned(scenario: &Path, out: &Path, env: &[(&str, &str)], extra: &[&str]) -> (u32, Output) {
    let child = sil_command(scenario, out, env, extra)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("sil starts");
    let pid = child.id();
    (pid, child.wait_with_output().unwrap())
}

#[test]
fn a_killed_board_ends_the_run_cleanly_and_bad_input_is_one_line() {
    if !board_available() {
        return;
    }
    let dir = out_dir("pil-kill");
    let sc = scenario(
        &dir,
        "far-kill",
        "far-controlled.toml",
        "lockstep_timeout_s = 0.6",
        Some(60.0),
    );
    let host = dir.join("host");
    ok(sil(&sc, &host, "host", &[]), "host run");
    let qemu = dir.join("qemu");
    let (pid, o) = sil_spawned(
        &sc,
        &qemu,
        &[("FLUXPIN_BOARD_FAULTS", "kill@120")],
        &["--fsw-target", "qemu"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success(),
        "a killed board must fail the run: {err}"
    );
    // Whichever the launcher sees first: QEMU killed, or the bridge ending on the lost link.
    assert!(
        err.contains("qemu died") || err.contains("fsw-board died"),
        "{err}"
    );
    // Every row the plant wrote carries the board's own answer: the host's bits.
    let (_, rq) = rows(&qemu);
    assert!(rq.len() >= 120 && rq.len() <= 121, "{} rows", rq.len());
    assert_bit_identical(&host, &qemu, Some(rq.len()));
    assert!(
        qemu_left_for(pid).is_empty(),
        "QEMU left running: {:?}",
        qemu_left_for(pid)
    );

    // Bad input: one line, non-zero, nothing started.
    let one_line = |o: &Output, want: &str| {
        let e = String::from_utf8_lossy(&o.stderr);
        let lines: Vec<&str> = e
            .lines()
            .filter(|l| !l.starts_with("sil: firmware for"))
            .collect();
        assert!(!o.status.success(), "{e}");
        assert_eq!(lines.len(), 1, "{e}");
        assert!(lines[0].contains(want), "{e}");
    };
    let (_, o) = sil_spawned(&sc, &dir.join("x"), &[], &["--fsw-target", "fpga"]);
    one_line(&o, "unknown --fsw-target `fpga`");
    let (pid, o) = sil_spawned(
        &sc,
        &dir.join("x"),
        &[("FLUXPIN_BOARD_LINK", "serial")],
        &["--fsw-target", "qemu"],
    );
    one_line(&o, "unknown FLUXPIN_BOARD_LINK `serial`");
    assert!(qemu_left_for(pid).is_empty(), "QEMU left running");
    let (_, o) = sil_spawned(
        &sc,
        &dir.join("x"),
        &[("PATH", "/nonexistent")],
        &["--fsw-target", "qemu"],
    );
    one_line(
        &o,
        "apt-get install rustc-web cargo-web rust-web-src rust-web-llvm lld-22 qemu-system-arm",
    );
    // The firmware of the paper's formation, flown on another formation.
    let elf = std::fs::read_dir(firmware_target_dir())
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "elf"))
        .expect("a firmware was built");
    let text = std::fs::read_to_string(&sc)
        .unwrap()
        .replace("m1_kg = 100.0", "m1_kg = 120.0");
    let other = write_scenario(&dir, "other-formation", &text);
    let elf_s = elf.display().to_string();
    let (pid, o) = sil_spawned(
        &other,
        &dir.join("y"),
        &[("FLUXPIN_BOARD_ELF", &elf_s)],
        &["--fsw-target", "qemu"],
    );
    one_line(&o, "firmware built for parameter set");
    assert!(qemu_left_for(pid).is_empty(), "QEMU left running");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The scenario's `[[events]]` reach the board through the bridge and are executed before
/// its step, as on the host: a shortened manoeuvre (two `set-target` ramps, each a few
/// dozen on-board re-designs) flies bit-identical to the host, and every re-design fits
/// one 10 Hz period at 168 MHz (16 M instructions).
#[test]
fn a_manoeuvre_from_the_timeline_is_flown_on_board_as_on_the_host() {
    if !board_available() {
        return;
    }
    let dir = out_dir("pil-manoeuvre");
    let text =
        std::fs::read_to_string(repo_root().join("deploy/scenarios/manoeuvre-near-far-near.toml"))
            .unwrap();
    // Keep the file's [control], [coil] and [run] (lockstep), replace the timeline.
    let head = text.split("[[events]]").next().unwrap();
    let head = head.replace("duration_s = 8000.0", "duration_s = 150.0");
    assert!(
        head.contains("duration_s = 150.0"),
        "the manoeuvre scenario changed: {head}"
    );
    let sc = write_scenario(
        &dir,
        "manoeuvre-short",
        &format!(
            "{head}\n[[events]]\nt_s = 10.0\ncommand = \"set-target\"\nrho_m = 0.6206\nrate_m_s = 3e-5\n\n\
             [[events]]\nt_s = 80.0\ncommand = \"set-target\"\nrho_m = 0.6201\nrate_m_s = 3e-5\n"
        ),
    );
    let (host, qemu) = fly_both(&sc, &dir);
    let n = assert_bit_identical(&host, &qemu, None);
    assert_eq!(n, 1500, "rows");
    let b = &summary(&qemu)["board"];
    let redesigns = b["redesigns_in_flight"].as_u64().unwrap();
    // Two ramps of about 0.5 mm, one re-design per 10 um: dozens, not none.
    assert!(redesigns >= 40, "{b}");
    let worst = b["redesign_instructions_max"].as_f64().unwrap();
    assert!(worst > 0.0 && worst <= 16e6, "{b}");
    let hk = housekeeping(&qemu);
    assert_eq!(hk.ground_commands_accepted, Some(2), "{hk}");
    // The target moved on board as on the host: the far end of the first ramp is flown.
    let (h, r) = rows(&qemu);
    let rho_max = r
        .iter()
        .map(|row| row[col(&h, "rho_m")].parse::<f64>().unwrap())
        .fold(f64::MIN, f64::max);
    assert!(rho_max > 0.6204, "rho_m reached only {rho_max}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `sil cmd` reaches the board: the bridge forwards the command, the board executes it
/// before its next step and its acknowledgement (accepted, or rejected with the reason)
/// comes back to `sil cmd`. Ctrl-C to sil then stops the run and leaves no QEMU behind.
#[test]
fn ground_commands_reach_the_board_and_ctrl_c_leaves_nothing() {
    if !board_available() {
        return;
    }
    let dir = out_dir("pil-cmd");
    // Full length (about a minute on the board): long enough to be commanded.
    let text =
        std::fs::read_to_string(repo_root().join("deploy/scenarios/far-controlled.toml")).unwrap();
    let sc = write_scenario(&dir, "far-cmd", &text);
    let out = dir.join("qemu");
    let child = sil_command(&sc, &out, &[], &["--fsw-target", "qemu"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("sil starts");
    let pid = child.id();
    let t0 = std::time::Instant::now();
    let inst = loop {
        let log = std::fs::read_to_string(out.join("fsw.log")).unwrap_or_default();
        if let Some(i) = log
            .split("fsw-board on instance ")
            .nth(1)
            .and_then(|r| r.split(':').next())
        {
            break i.to_string();
        }
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(600),
            "the bridge never said its instance: {log}"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let (code, o) = sil_cmd(&inst, &["ping"]);
    assert_eq!(code, 0, "{o}");
    assert!(o.contains("accepted: pong"), "{o}");
    let (code, o) = sil_cmd(&inst, &["set-target", "0.6"]);
    assert_eq!(code, 1, "{o}");
    assert!(o.contains("rejected") && o.contains("out of range"), "{o}");
    let (code, o) = sil_cmd(&inst, &["set-mode", "safehold"]);
    assert_eq!(code, 0, "{o}");
    // Flight on until more than 100 SafeHold rows reached the telemetry (the plant
    // writes as it goes; a loaded machine flies the board slower, so this waits for
    // rows, not for a time), then SIGINT, as a terminal's Ctrl-C reaches sil.
    let t1 = std::time::Instant::now();
    while t1.elapsed() < std::time::Duration::from_secs(300) {
        let text = std::fs::read_to_string(out.join("telemetry.csv")).unwrap_or_default();
        if text.lines().filter(|l| l.contains(",safehold,")).count() > 150 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    // SAFETY: kill(2) on our own child.
    unsafe {
        libc::kill(pid as i32, libc::SIGINT);
    }
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        qemu_left_for(pid).is_empty(),
        "QEMU left running: {:?}",
        qemu_left_for(pid)
    );
    let (h, r) = rows(&out);
    let im = col(&h, "mode");
    // set-mode safehold on board reached the telemetry, and held to the end.
    let first = r
        .iter()
        .position(|row| row[im] == "safehold")
        .expect("no SafeHold row after set-mode safehold");
    assert!(
        r[first..].iter().all(|row| row[im] == "safehold"),
        "SafeHold left without a command"
    );
    assert!(
        r.len() > first + 100,
        "{} rows, SafeHold from {first}",
        r.len()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The navigation filter on the board: far-relative (bearing and range only, speeds
/// absent, acceleration noise in the truth; `[nav] filter = "kalman"`) flies on the board
/// with the same filter in f64 as on the host. Telemetry's mu_cmd_am2 and rho_m bit for bit,
/// estimate.csv byte for byte, and the filter's cost inside the cycle's instruction count.
#[test]
fn the_navigation_filter_flies_on_the_board_as_on_the_host() {
    if !board_available() {
        return;
    }
    let dir = out_dir("pil-nav");
    let sc = scenario(&dir, "far-relative", "far-relative.toml", "", Some(300.0));
    let (host, qemu) = fly_both(&sc, &dir);
    let n = assert_bit_identical(&host, &qemu, None);
    assert!(n >= 600, "{n} rows");
    let est = |d: &Path| std::fs::read(d.join("estimate.csv")).expect("estimate.csv");
    let (eh, eq) = (est(&host), est(&qemu));
    // One row of about 150 bytes per cycle.
    assert!(eh.len() > 100 * n, "{} bytes for {n} cycles", eh.len());
    assert!(eh == eq, "estimate.csv differs between host and board");
    let (sh, sq) = (summary(&host), summary(&qemu));
    for k in ["nav_rho_err_rms_m", "nav_u1_err_rms_m_s", "nav_mean_nis"] {
        assert!(sh[k].as_f64().is_some(), "{k}: {}", sh[k]);
        assert_eq!(sh[k], sq[k], "{k}");
    }
    // A filter cycle (RK4 prediction, exp(A T), the update) costs far more than Eq. 10
    // alone (a few thousand instructions), and is counted: the step figures include it.
    let b = &sq["board"];
    let step = b["step_instructions_median"].as_f64().unwrap();
    assert!(step > 100_000.0, "the filter is not in the step count: {b}");
    assert!(
        step < 16e6,
        "a filtered step no longer fits one 10 Hz period at 168 MHz: {b}"
    );
    eprintln!("navigation on board: {b}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The far SafeHold on the board: the must-show cases of `safe_mode` (far +0.2 mm with
/// `set-mode safehold` from the timeline at 500 s, far -0.2 mm with `[sensor]
/// fail_after_s = 500`, 6000 s) flown by the firmware on QEMU give the host's telemetry
/// bit for bit, and the same outcome: the gap in (0, 0.2 m), rho's range over the last
/// 1000 s under 1 mm. About 20 s of wall time per board run over semihosting.
#[test]
fn far_safehold_on_board_is_bit_identical_to_the_host() {
    use crate::safe_mode::{outcome, scenario, Entry};
    use fluxpin_tests::Telemetry;
    if !board_available() {
        return;
    }
    let dir = out_dir("pil-safehold");
    for (i, (d_rho, entry)) in [(2e-4, Entry::Commanded), (-2e-4, Entry::Lost)]
        .into_iter()
        .enumerate()
    {
        let sc = write_scenario(
            &dir,
            &format!("far-safe-{i}"),
            &scenario("far", d_rho, entry, 6000.0),
        );
        let run = dir.join(format!("run-{i}"));
        let (host, qemu) = fly_both(&sc, &run);
        let n = assert_bit_identical(&host, &qemu, None);
        assert!(n >= 60_000, "{n} rows");
        let (oh, ob) = (outcome(&host), outcome(&qemu));
        let (th, tb) = (Telemetry::read(&host), Telemetry::read(&qemu));
        assert_eq!(th.mode, tb.mode, "the mode column");
        assert_eq!(oh.gap_min_m.to_bits(), ob.gap_min_m.to_bits());
        println!(
            "MEASURED board far {:+.1} mm, SafeHold {entry:?} at 500 s: {n} rows bit-identical to the host; gap {:.2} ..= {:.2} mm, rho range over the last 1000 s {:.2} um",
            d_rho * 1e3,
            ob.gap_min_m * 1e3,
            ob.gap_max_m * 1e3,
            ob.range_last_1000_m * 1e6
        );
        assert!(ob.gap_min_m > 0.0 && ob.gap_max_m < 0.2);
        assert!(ob.range_last_1000_m < 1e-3);
        assert_eq!(ob.hk.final_mode.as_deref(), Some("safehold"));
        // The board reports its own safe mode: the host's keys, the same values.
        let (hh, hb) = (&oh.hk, &ob.hk);
        assert!(hb.safehold_phase.is_some(), "{hb}");
        assert_eq!(hb.safehold_phase, hh.safehold_phase);
        assert_eq!(
            hb.safehold_rung_kappa.map(f64::to_bits),
            hh.safehold_rung_kappa.map(f64::to_bits)
        );
        assert_eq!(
            hb.safehold_mu_s_am2.map(f64::to_bits),
            hh.safehold_mu_s_am2.map(f64::to_bits)
        );
        assert_eq!(hb.safehold_certified, hh.safehold_certified);
        assert_eq!(hb.safehold_capture_start_s, hh.safehold_capture_start_s);
        assert_eq!(hb.safehold_capture_end_s, hh.safehold_capture_end_s);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The same on-board schedule on the board: a lockstep run with time-tagged `[[events]]`
/// (a standby for 5 s, 33 pings for 15 s, the 33rd refused) flown on the host and on the
/// emulated Cortex-M4F, bit-identical; the board's telemetry shows the standby from
/// exactly the 5 s cycle, once, and its acknowledgements the queue's answers; the flight
/// log of the board run replays identical on the host.
#[test]
fn time_tagged_commands_run_on_the_board_at_the_same_cycle_as_on_the_host() {
    if !board_available() {
        return;
    }
    let dir = out_dir("pil-schedule");
    let sc = write_scenario(&dir, "sched", &crate::schedule::lockstep_with_schedule());
    let (host, qemu) = fly_both(&sc, &dir);
    let n = assert_bit_identical(&host, &qemu, None);
    assert_eq!(n, 200, "rows");
    let modes = |d: &Path| -> Vec<u64> {
        fsw_state_packets(d)
            .iter()
            .map(|p| p.iter().find(|(n, _)| *n == "mode").unwrap().1)
            .collect()
    };
    let (mh, mq) = (modes(&host), modes(&qemu));
    assert_eq!(mh, mq, "the fsw_state modes");
    assert!((1..50).all(|k| mq[k] == 1) && (50..80).all(|k| mq[k] == 0));
    assert!((80..200).all(|k| mq[k] == 1), "executed once");
    let log = std::fs::read_to_string(qemu.join("fsw-board.log"))
        .or_else(|_| std::fs::read_to_string(qemu.join("fsw.log")))
        .unwrap();
    assert!(log.contains("schedule empty at start"), "{log}");
    assert!(
        log.contains("scheduled as id 1 for t = 5 s") && log.contains("mode standby"),
        "{log}"
    );
    assert!(
        log.contains("schedule full: 32 commands queued, t = 15 s refused"),
        "{log}"
    );
    // The board's schedule notes reach the downlink: the same schedule events as the
    // host's, ids and times included.
    let sched_events = |d: &Path| -> Vec<(u64, u64, u64, u64)> {
        use fluxpin_tests::ground::{named, tm_packets};
        let p = tm_packets(d);
        named(&p, "event")
            .iter()
            .filter(|e| (4..=6).contains(&e.u("event_kind")))
            .map(|e| {
                (
                    e.u("event_kind"),
                    e.u("event_t_ns"),
                    e.u("event_schedule_id"),
                    e.u("event_cmd_id"),
                )
            })
            .collect()
    };
    let (eh, eq) = (sched_events(&host), sched_events(&qemu));
    assert_eq!(eq.len(), 66, "33 inserted, 33 executed: {eq:?}");
    assert_eq!(eh, eq, "host and board schedule events");
    assert!(eq.contains(&(5, 5_000_000_000, 1, 1)), "{eq:?}");
    let hk = housekeeping(&qemu);
    // 33 insertions and 33 executions accepted, the 33rd ping and nothing else refused;
    // the immediate regulate accepted.
    assert_eq!(hk.ground_commands_accepted, Some(67), "{hk}");
    let rdir = dir.join("replay");
    let (code, stdout, stderr) = crate::replay::replay(&[
        qemu.as_os_str(),
        "--out".as_ref(),
        rdir.as_os_str(),
        "--no-plot".as_ref(),
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(stdout.contains("identical"), "{stdout}{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The design for the rung Eq. 10 alone misses (a field-cooled dipole of 0.20 A m^2 on the
/// frozen-image truth) on the board: the integral trim is core code, so the firmware flies
/// it bit for bit as the host does, and the trim moves the command off Eq. 10's.
#[test]
fn the_integral_trim_flies_on_the_board_as_on_the_host() {
    if !board_available() {
        return;
    }
    let dir = out_dir("pil-integral");
    let base = scenario(&dir, "base", "far-controlled.toml", "", Some(1000.0));
    let text = std::fs::read_to_string(&base).unwrap().replace(
        "mu_max_am2 = 10.0\n",
        "mu_max_am2 = 10.0\nintegral_time_s = 200.0\n",
    )
        + "\n[truth]\nmodel = \"frozen-image\"\nfrozen_dipole = \"fixed\"\nmu_fc_am2 = 0.20\n";
    assert!(text.contains("integral_time_s"));
    let sc = write_scenario(&dir, "integral", &text);
    let (host, qemu) = fly_both(&sc, &dir);
    let n = assert_bit_identical(&host, &qemu, None);
    assert_eq!(n, 10_000, "1000 s at 10 Hz");
    let trim = housekeeping(&host)
        .integral_trim_am2
        .expect("the host's trim");
    // By 1000 s the trim carries most of the ~0.03 A m^2 the weaker image needs.
    assert!(trim > 0.01, "{trim}");
    eprintln!(
        "integral trim on board and host: {n} rows bit-identical, host trim {trim:+.6} A m^2"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
