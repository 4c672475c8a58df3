//! Everything before the first plant state: what the scenario and the environment give
//! the bridge (the controller configuration, the timeline, the navigation filter, the
//! fault plan, the firmware and its size), refused early with the file named; and the
//! handshake with the board (its hello checked against this formation and protocol, the
//! configuration sent, the on-board design awaited).

use super::faults::{self, Fault};
use super::link::{Board, FromBoard, HELLO_TIMEOUT};
use super::Res;
use crate::ground::TimedCommand;
use crate::process::Failure;
use fsw_core::control::ControllerConfig;
use fsw_core::frame::{self, BoardConfig, BoardNav, Hello, Kind, Ready};
use fsw_core::nav::NavConfig;
use interfaces::child_args::ChildArgs;
use interfaces::scenario::{LawScalar, RunMode, Scenario};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The environment variable naming the firmware QEMU runs.
const ELF_ENV: &str = "FLUXPIN_BOARD_ELF";
/// How long the on-board design may take (QEMU on a loaded 2-core host).
const READY_TIMEOUT: Duration = Duration::from_secs(600);

/// What the bridge flies, from the scenario and the environment.
pub(crate) struct Setup {
    /// The scenario.
    pub(crate) sc: Scenario,
    /// Its controller configuration (sent to the board).
    pub(crate) cfg: ControllerConfig,
    /// Its `[[events]]`, sorted by time.
    pub(crate) timeline: Vec<TimedCommand>,
    /// The navigation filter the board flies, if any (`[nav] filter = "kalman"`).
    pub(crate) nav: Option<NavConfig>,
    /// The faults to inject.
    pub(crate) faults: Vec<(u64, Fault)>,
    /// The firmware QEMU runs.
    pub(crate) elf: PathBuf,
    /// Its `.text` section, in bytes.
    pub(crate) text_bytes: u64,
}

impl Setup {
    /// Reads the scenario of `args` and the environment, and creates the output
    /// directory. Every refusal of the scenario, the fault list or the firmware is
    /// [`Failure::Config`], naming the file.
    pub(crate) fn load(args: &ChildArgs) -> Res<Self> {
        let path = &args.scenario;
        let in_file =
            |e: &dyn std::fmt::Display| Failure::Config(format!("{}: {e}", path.display()));
        let sc = Scenario::from_file(path).map_err(|e| Failure::Config(e.to_string()))?;
        check_scenario(&sc, path)?;
        let cfg = crate::config::controller_config(&sc).map_err(|e| in_file(&e))?;
        let timeline = crate::ground::parse_timeline(&sc.events).map_err(|e| in_file(&e))?;
        // `[nav] filter = "kalman"`: the board flies the filter in front of Eq. 10, in f64.
        let nav = crate::config::nav_config(&sc);
        if let Some(c) = &nav {
            c.validate().map_err(|e| in_file(&e))?;
            tracing::info!(
                "navigation on board: Kalman filter on bearing and range (sigma theta {} rad, sigma rho {} m, sigma a {} m/s^2, gate NIS {})",
                c.angle_noise_rad,
                c.rho_noise_m,
                c.accel_noise_m_s2,
                c.gate_nis
            );
        }
        let faults = faults::parse(&std::env::var(faults::FAULTS_ENV).unwrap_or_default())
            .map_err(Failure::Config)?;
        let elf = firmware(std::env::var_os(ELF_ENV))?;
        std::fs::create_dir_all(&args.out)
            .map_err(|e| Failure::Other(format!("cannot create {}: {e}", args.out.display())))?;
        let text_bytes =
            elf_text_bytes(&elf).map_err(|e| Failure::Config(format!("{}: {e}", elf.display())))?;
        Ok(Self {
            sc,
            cfg,
            timeline,
            nav,
            faults,
            elf,
            text_bytes,
        })
    }
}

impl Setup {
    /// What a replay flies on the board: `sc` (a real-time run's too: the replay gives
    /// every cycle's clock), no timeline (the log's commands are sent as they were
    /// taken), no faults, the firmware `elf`.
    pub(crate) fn for_replay(sc: Scenario, path: &Path, elf: &Path) -> Res<Self> {
        let in_file =
            |e: &dyn std::fmt::Display| Failure::Config(format!("{}: {e}", path.display()));
        let cfg = crate::config::controller_config(&sc).map_err(|e| in_file(&e))?;
        let nav = crate::config::nav_config(&sc);
        if let Some(c) = &nav {
            c.validate().map_err(|e| in_file(&e))?;
        }
        let text_bytes =
            elf_text_bytes(elf).map_err(|e| Failure::Config(format!("{}: {e}", elf.display())))?;
        Ok(Self {
            sc,
            cfg,
            timeline: Vec::new(),
            nav,
            faults: Vec::new(),
            elf: elf.to_path_buf(),
            text_bytes,
        })
    }
}

/// Refuses what processor-in-the-loop cannot fly: a real-time run, a gain file (the
/// board designs its gains).
fn check_scenario(sc: &Scenario, path: &Path) -> Res<()> {
    if sc.run.mode != RunMode::Lockstep {
        return Err(Failure::Config(format!(
            "{}: run.mode = \"realtime\": processor-in-the-loop flies lockstep scenarios only",
            path.display()
        )));
    }
    if sc.control.gain_file.is_some() {
        return Err(Failure::Config(format!(
            "{}: control.gain_file: the board designs its gains on board; fly this scenario with --fsw-target host",
            path.display()
        )));
    }
    Ok(())
}

/// The firmware named by `FLUXPIN_BOARD_ELF` (`elf_env`), which must be a file.
fn firmware(elf_env: Option<OsString>) -> Res<PathBuf> {
    let elf = elf_env.map(PathBuf::from).ok_or_else(|| {
        Failure::Config("FLUXPIN_BOARD_ELF is not set (sil run --fsw-target qemu sets it)".into())
    })?;
    if !elf.is_file() {
        return Err(Failure::Config(format!(
            "FLUXPIN_BOARD_ELF={}: no such file",
            elf.display()
        )));
    }
    Ok(elf)
}

/// Size of the ELF's `.text` section, in bytes (32-bit little-endian ELF, as the
/// firmware is); the error says what is wrong with the file.
pub(crate) fn elf_text_bytes(path: &Path) -> Result<u64, String> {
    let d = std::fs::read(path).map_err(|e| e.to_string())?;
    let u16_at = |o: usize| {
        d.get(o..o + 2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]) as usize)
    };
    let u32_at = |o: usize| {
        d.get(o..o + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    if d.get(..5) != Some(&[0x7F, b'E', b'L', b'F', 1][..]) {
        return Err("not a 32-bit ELF file".into());
    }
    let bad = || "truncated ELF section table".to_string();
    let (shoff, shentsize, shnum, shstrndx) = (
        u32_at(0x20).ok_or_else(bad)?,
        u16_at(0x2E).ok_or_else(bad)?,
        u16_at(0x30).ok_or_else(bad)?,
        u16_at(0x32).ok_or_else(bad)?,
    );
    let sh = |i: usize, field: usize| u32_at(shoff + i * shentsize + field).ok_or_else(bad);
    let strtab = sh(shstrndx, 0x10)?;
    for i in 0..shnum {
        let name_off = strtab + sh(i, 0)?;
        let name = d.get(name_off..).unwrap_or(&[]);
        if name.starts_with(b".text\0") {
            return Ok(sh(i, 0x14)? as u64);
        }
    }
    Err("no .text section".into())
}

/// The configuration the board flies: the scenario's controller (its law in f32 where
/// `[control] law_scalar = "f32"`, else f64) and navigation filter.
fn board_config(s: &Setup) -> BoardConfig {
    let cfg = &s.cfg;
    BoardConfig {
        param_hash: s.sc.formation.hash(),
        enabled: cfg.enabled,
        target_far: cfg.target == fsw_core::design::TargetRoot::Far,
        law_f32: s.sc.control.law_scalar == LawScalar::F32,
        weights: cfg.weights.map(|w| (w.q_diag, w.r)),
        period_ns: cfg.period_ns,
        mu_min_am2: cfg.mu_min_am2,
        mu_max_am2: cfg.mu_max_am2,
        safehold_after_bad_cycles: cfg.safehold_after_bad_cycles,
        regulate_after_good_cycles: cfg.regulate_after_good_cycles,
        max_state_age_ns: cfg.max_state_age_ns,
        max_future_ns: cfg.max_future_ns,
        max_seq_step: cfg.max_seq_step,
        safehold_predict_ns: cfg.safehold_predict_ns,
        integral: cfg.integral,
        nav: s.nav.as_ref().map(BoardNav::from_config),
        // Whole Hz: the range table keeps it within 1 kHz ..= 10 GHz.
        mcu_clock_hz: s.sc.board.mcu_clock_hz.round() as u64,
    }
}

/// Refuses firmware that speaks another link protocol or was built for another
/// formation than `want_hash`: a configuration error naming the firmware `elf`.
fn check_hello(hello: &Hello, want_hash: u64, elf: &Path) -> Res<()> {
    if hello.protocol != frame::PROTOCOL_VERSION {
        return Err(Failure::Config(format!(
            "{}: firmware speaks link protocol {}, this fsw-board {}: rebuild it (sil run --fsw-target qemu builds it when stale)",
            elf.display(),
            hello.protocol,
            frame::PROTOCOL_VERSION
        )));
    }
    if hello.param_hash != want_hash {
        return Err(Failure::Config(format!(
            "{}: firmware built for parameter set {:#018x}, the scenario flies {want_hash:#018x}: rebuild it for this formation (sil run --fsw-target qemu does)",
            elf.display(),
            hello.param_hash
        )));
    }
    Ok(())
}

/// The board's hello, checked; its configuration, sent; its design, awaited. Returns
/// what the board designed. A refused configuration is a configuration error naming
/// the scenario `scenario_path`.
pub(crate) fn handshake(board: &mut Board, s: &Setup, scenario_path: &Path) -> Res<Box<Ready>> {
    let hello = match board.wait_for(HELLO_TIMEOUT, "hello")? {
        FromBoard::Hello(h) => h,
        _ => {
            return Err(Failure::Other(
                "the board's first frame was not its hello".into(),
            ))
        }
    };
    check_hello(&hello, s.sc.formation.hash(), &s.elf)?;
    let mut b = [0u8; BoardConfig::LEN];
    board_config(s).put(&mut b);
    board.link.send(Kind::Config, &b, None)?;
    let t_design = Instant::now();
    let ready = match board.wait_for(READY_TIMEOUT, "design")? {
        FromBoard::Ready(r) => r,
        _ => {
            return Err(Failure::Other(
                "the board did not answer its configuration".into(),
            ))
        }
    };
    if ready.status != 0 {
        return Err(Failure::Config(format!(
            "{}: the board refused the configuration: {}",
            scenario_path.display(),
            ready.text()
        )));
    }
    tracing::info!(
        "board ready in {:.1} s wall: target rho = {:.10} m, mu_bar = {} A m^2, K = {:?}; design {} instructions, re-design {} (guest instructions, QEMU -icount)",
        t_design.elapsed().as_secs_f64(),
        ready.rho_ref_m,
        ready.mu_bar_am2,
        ready.k,
        ready.design_instructions,
        ready.redesign_instructions
    );
    Ok(ready)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::board::faults::Qemu;
    use crate::board::link::tests::{board_frame, NO_PID};
    use std::io::{Read, Write};
    use std::os::unix::net::UnixStream;

    fn scenario(text: &str) -> Scenario {
        Scenario::from_toml_str(text, "t.toml").unwrap()
    }

    #[test]
    fn refuses_realtime_runs_and_gain_files_naming_the_scenario() {
        let p = Path::new("dir/s.toml");
        assert!(check_scenario(&scenario("[run]\nmode = \"lockstep\"\n"), p).is_ok());
        let e = check_scenario(&scenario("[run]\nmode = \"realtime\"\n"), p).unwrap_err();
        assert!(matches!(e, Failure::Config(_)));
        assert_eq!(
            e.into_message(),
            "dir/s.toml: run.mode = \"realtime\": processor-in-the-loop flies lockstep scenarios only"
        );
        let e = check_scenario(
            &scenario("[run]\nmode = \"lockstep\"\n[control]\ngain_file = \"g.toml\"\n"),
            p,
        )
        .unwrap_err();
        assert!(matches!(e, Failure::Config(_)));
        assert!(
            e.into_message()
                .starts_with("dir/s.toml: control.gain_file: "),
            "names the key"
        );
    }

    #[test]
    fn firmware_must_be_named_and_exist() {
        let e = firmware(None).unwrap_err();
        assert!(matches!(e, Failure::Config(_)));
        assert_eq!(
            e.into_message(),
            "FLUXPIN_BOARD_ELF is not set (sil run --fsw-target qemu sets it)"
        );
        let e = firmware(Some("/nonexistent/fw.elf".into())).unwrap_err();
        assert_eq!(
            e.into_message(),
            "FLUXPIN_BOARD_ELF=/nonexistent/fw.elf: no such file"
        );
        let dir = std::env::temp_dir();
        assert!(
            firmware(Some(dir.into())).is_err(),
            "a directory is no firmware"
        );
    }

    /// A minimal 32-bit ELF: header, section-name table, sections null, .data, .text.
    fn elf(text_size: u32, with_text: bool) -> Vec<u8> {
        let names = b"\0.shstrtab\0.data\0.text\0";
        let text_name: u32 = if with_text { 17 } else { 11 };
        let shoff = 0x34 + names.len() as u32;
        let mut d = vec![0u8; 0x34];
        d[..5].copy_from_slice(&[0x7F, b'E', b'L', b'F', 1]);
        d[0x20..0x24].copy_from_slice(&shoff.to_le_bytes());
        d[0x2E..0x30].copy_from_slice(&40u16.to_le_bytes());
        d[0x30..0x32].copy_from_slice(&4u16.to_le_bytes());
        d[0x32..0x34].copy_from_slice(&1u16.to_le_bytes());
        d.extend_from_slice(names);
        let section = |name: u32, offset: u32, size: u32| {
            let mut s = [0u8; 40];
            s[0..4].copy_from_slice(&name.to_le_bytes());
            s[0x10..0x14].copy_from_slice(&offset.to_le_bytes());
            s[0x14..0x18].copy_from_slice(&size.to_le_bytes());
            s
        };
        d.extend_from_slice(&[0u8; 40]);
        d.extend_from_slice(&section(1, 0x34, names.len() as u32));
        d.extend_from_slice(&section(11, 0, 99));
        d.extend_from_slice(&section(text_name, 0, text_size));
        d
    }

    /// [`elf_text_bytes`] of `bytes` written to a temp file named `name`, removed again.
    fn text_bytes_of(name: &str, bytes: &[u8]) -> Result<u64, String> {
        let p = std::env::temp_dir().join(format!("fsw-board-{}-{name}", std::process::id()));
        std::fs::write(&p, bytes).unwrap();
        let got = elf_text_bytes(&p);
        let _ = std::fs::remove_file(&p);
        got
    }

    #[test]
    fn reads_the_text_section_size_and_names_what_is_wrong() {
        assert_eq!(text_bytes_of("ok.elf", &elf(12345, true)), Ok(12345));
        assert_eq!(
            text_bytes_of("notext.elf", &elf(12345, false)),
            Err("no .text section".into())
        );
        let mut cut = elf(1, true);
        cut.truncate(0x34 + 30);
        assert_eq!(
            text_bytes_of("cut.elf", &cut),
            Err("truncated ELF section table".into())
        );
        let mut elf64 = elf(1, true);
        elf64[4] = 2;
        assert_eq!(
            text_bytes_of("64.elf", &elf64),
            Err("not a 32-bit ELF file".into())
        );
    }

    #[test]
    fn hello_of_another_protocol_or_formation_is_a_configuration_error() {
        let elf = Path::new("fw.elf");
        let ok = Hello {
            param_hash: 0xABC,
            protocol: frame::PROTOCOL_VERSION,
        };
        assert!(check_hello(&ok, 0xABC, elf).is_ok());
        let e = check_hello(
            &Hello {
                protocol: frame::PROTOCOL_VERSION + 1,
                ..ok
            },
            0xABC,
            elf,
        )
        .unwrap_err();
        assert!(matches!(e, Failure::Config(_)));
        assert!(e.into_message().starts_with(&format!(
            "fw.elf: firmware speaks link protocol {}, this fsw-board {}",
            frame::PROTOCOL_VERSION + 1,
            frame::PROTOCOL_VERSION
        )));
        let e = check_hello(&ok, 0xDEF, elf).unwrap_err();
        assert!(matches!(e, Failure::Config(_)));
        assert!(e.into_message().starts_with(
            "fw.elf: firmware built for parameter set 0x0000000000000abc, the scenario flies 0x0000000000000def"
        ));
    }

    fn setup(text: &str) -> Setup {
        let sc = scenario(text);
        Setup {
            cfg: crate::config::controller_config(&sc).unwrap(),
            nav: crate::config::nav_config(&sc),
            sc,
            timeline: Vec::new(),
            faults: Vec::new(),
            elf: PathBuf::from("fw.elf"),
            text_bytes: 0,
        }
    }

    #[test]
    fn board_config_carries_the_formation_law_scalar_and_controller() {
        let s = setup("[run]\nmode = \"lockstep\"\n[control]\nlaw_scalar = \"f32\"\n");
        let bc = board_config(&s);
        assert_eq!(bc.param_hash, s.sc.formation.hash());
        assert!(bc.law_f32);
        assert_eq!(bc.period_ns, s.cfg.period_ns);
        assert_eq!(
            bc.safehold_after_bad_cycles,
            s.cfg.safehold_after_bad_cycles
        );
        assert!(bc.nav.is_none());
        let s = setup("[run]\nmode = \"lockstep\"\n");
        assert!(!board_config(&s).law_f32);
    }

    /// Plays the board's side of the handshake on `qemu_end`: hello (with `hello`),
    /// then, after the host's Config frame, `ready`. Returns the Config body received.
    fn fake_board(mut qemu_end: UnixStream, hello: Hello, ready: Ready) -> Vec<u8> {
        let mut b = [0u8; Hello::LEN];
        hello.put(&mut b);
        qemu_end
            .write_all(&board_frame(Kind::Hello, 1, 0, &b))
            .unwrap();
        let mut d = frame::Deframer::new();
        let mut byte = [0u8; 1];
        let body = loop {
            if qemu_end.read(&mut byte).unwrap() == 0 {
                return Vec::new();
            }
            if let Ok(Some(n)) = d.push(byte[0]) {
                let f = frame::decode(d.block_mut(n)).unwrap();
                assert_eq!(f.kind, Kind::Config);
                break f.body.to_vec();
            }
        };
        let mut r = [0u8; Ready::LEN];
        ready.put(&mut r);
        qemu_end
            .write_all(&board_frame(Kind::Ready, 2, 1, &r))
            .unwrap();
        body
    }

    fn fly_handshake(s: &Setup, ready: Ready) -> (Res<Box<Ready>>, Vec<u8>) {
        let (host, qemu_end) = UnixStream::pair().unwrap();
        let hello = Hello {
            param_hash: s.sc.formation.hash(),
            protocol: frame::PROTOCOL_VERSION,
        };
        let t = std::thread::spawn(move || fake_board(qemu_end, hello, ready));
        let rx = host.try_clone().unwrap();
        let mut board = Board::over(rx, host, Qemu::new(NO_PID), "uart");
        let r = handshake(&mut board, s, Path::new("s.toml"));
        drop(board);
        (r, t.join().unwrap())
    }

    #[test]
    fn handshake_sends_the_configuration_and_returns_the_design() {
        let s = setup("[run]\nmode = \"lockstep\"\n");
        let ready = Ready {
            rho_ref_m: 0.75,
            mu_bar_am2: 3.5,
            design_instructions: 123_456,
            ..Ready::default()
        };
        let (r, body) = fly_handshake(&s, ready);
        let got = r.unwrap();
        assert_eq!(got.rho_ref_m, 0.75);
        assert_eq!(got.design_instructions, 123_456);
        assert_eq!(BoardConfig::get(&body), board_config(&s));
    }

    #[test]
    fn a_refused_configuration_is_a_configuration_error_naming_the_scenario() {
        let s = setup("[run]\nmode = \"lockstep\"\n");
        let mut ready = Ready {
            status: 1,
            ..Ready::default()
        };
        ready.set_text("mu_max_am2 below mu_bar");
        let (r, _) = fly_handshake(&s, ready);
        let e = r.unwrap_err();
        assert!(matches!(e, Failure::Config(_)));
        assert_eq!(
            e.into_message(),
            "s.toml: the board refused the configuration: mu_max_am2 below mu_bar"
        );
    }
}
