//! What the fsw's two processes (`fsw`, `fsw-board`) share as Linux programs: their
//! logging set-up and the exit-code contract the launcher and the tests rely on
//! (0 done, 2 bad configuration, 3 another fsw holds the instance, 1 anything else);
//! and the one way a scenario becomes a flying [`Runner`] ([`controller_for`],
//! [`runner_for`]), which the `fsw` process and a campaign's in-process lockstep run
//! (`deploy`) both take, so that the two fly the same controller, navigation and
//! timeline.

use crate::flight_log::{Header, Policy};
use crate::runner::{LinkPolicy, Runner};
use fsw_core::control::{Controller, Scalar};
use interfaces::scenario::{RunMode, Scenario};
use runtime::ipc::IpcService;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// Why an fsw process stops with a non-zero exit; the text is its one-line message.
#[derive(Debug)]
pub enum Failure {
    /// A bad scenario, gain file or command line: exit 2.
    Config(String),
    /// Another fsw holds the instance: exit 3.
    Busy(String),
    /// Anything else: exit 1.
    Other(String),
}

impl Failure {
    /// The one-line message, without the exit code it stands for.
    pub fn into_message(self) -> String {
        match self {
            Failure::Config(m) | Failure::Busy(m) | Failure::Other(m) => m,
        }
    }
}

/// tracing to stderr (`RUST_LOG`, default `info`) and iceoryx2's own log routed into it.
pub fn init_logging() {
    runtime::log::init_stderr("fsw", false);
    runtime::ipc::init_iceoryx2_logging();
}

/// The exit code of `result`, with its message on stderr prefixed by `program`.
pub fn exit_code(program: &str, result: Result<(), Failure>) -> ExitCode {
    let (code, m) = match result {
        Ok(()) => return ExitCode::SUCCESS,
        Err(Failure::Config(m)) => (2, m),
        Err(Failure::Busy(m)) => (3, m),
        Err(Failure::Other(m)) => (1, m),
    };
    eprintln!("{program}: {m}");
    ExitCode::from(code)
}

/// The controller `scenario` (read from `scenario_path`) flies, its law in f64: the
/// gains of `gains` or of the scenario's `control.gain_file` (relative to the scenario),
/// else designed now. Every refusal is [`Failure::Config`], naming the file.
pub fn controller_for(
    scenario: &Scenario,
    scenario_path: &Path,
    gains: Option<&Path>,
) -> Result<Controller<f64>, Failure> {
    let cfg = crate::config::controller_config(scenario)
        .map_err(|e| Failure::Config(format!("{}: {e}", scenario_path.display())))?;
    match &gain_path(scenario, scenario_path, gains) {
        Some(path) => {
            let g = crate::gainfile::read_gain_file(path, &cfg.params)
                .map_err(|e| Failure::Config(e.to_string()))?;
            Controller::with_gains(&cfg, g)
                .map_err(|e| Failure::Config(format!("{}: {e}", path.display())))
        }
        None => Controller::new(&cfg)
            .map_err(|e| Failure::Config(format!("{}: {e}", scenario_path.display()))),
    }
}

/// The gain file a run flies: `gains` (the command line's), else the scenario's
/// `control.gain_file` relative to the scenario; `None`: designed at start.
pub fn gain_path(
    scenario: &Scenario,
    scenario_path: &Path,
    gains: Option<&Path>,
) -> Option<PathBuf> {
    gains.map(Path::to_path_buf).or_else(|| {
        scenario.control.gain_file.as_ref().map(|g| {
            scenario_path
                .parent()
                .map_or_else(|| PathBuf::from(g), |d| d.join(g))
        })
    })
}

/// The flight log's header for `controller` flying `scenario` (read from
/// `scenario_path`, with the gain file `gains` of the command line) on `fsw_target`.
pub fn flight_log_header<S: Scalar>(
    controller: &Controller<S>,
    scenario: &Scenario,
    scenario_path: &Path,
    gains: Option<&Path>,
    fsw_target: &str,
) -> Result<Header, Failure> {
    let g = controller.gains();
    let mut h = flight_log_header_for(scenario, scenario_path, gains, fsw_target)?;
    h.param_hash = controller.housekeeping().param_hash;
    h.period_ns = controller.config().period_ns;
    (h.k, h.rho_ref_m, h.mu_bar_am2) = (g.k, g.rho_ref_m, g.mu_bar_am2);
    Ok(h)
}

/// The flight log's header of `scenario` on `fsw_target`, without the core's figures
/// (parameter hash, period, gain table: zero until the caller sets them).
pub fn flight_log_header_for(
    scenario: &Scenario,
    scenario_path: &Path,
    gains: Option<&Path>,
    fsw_target: &str,
) -> Result<Header, Failure> {
    let read = |p: &Path| {
        std::fs::read_to_string(p)
            .map_err(|e| Failure::Config(format!("cannot read {}: {e}", p.display())))
    };
    let gain_text = match gain_path(scenario, scenario_path, gains) {
        Some(p) => read(&p)?,
        None => String::new(),
    };
    Ok(Header {
        version: crate::flight_log::VERSION,
        param_hash: 0,
        fsw_target: fsw_target.into(),
        build_id: crate::flight_log::build_id(),
        policy: match scenario.run.mode {
            RunMode::Lockstep => Policy::Lockstep,
            RunMode::Realtime => Policy::Realtime,
        },
        period_ns: 0,
        scenario_text: read(scenario_path)?,
        scenario_path: scenario_path.display().to_string(),
        gain_text,
        k: [0.0; 6],
        rho_ref_m: 0.0,
        mu_bar_am2: 0.0,
    })
}

/// The runner that flies `controller` for `scenario`: its link policy (lockstep's
/// cycle timeout, or periodic), timing and estimate buffers reserved for the whole
/// run, the navigation stage of `[nav] filter = "kalman"`, and the ground timeline
/// of `[[events]]` (with commands over iceoryx2 when `ground_node` names the node and
/// instance). No CCSDS link: the caller adds one where it wants `tm.ccsds` or UDP.
pub fn runner_for<S: Scalar>(
    controller: Controller<S>,
    scenario: &Scenario,
    scenario_path: &Path,
    hk_pub: Option<runtime::ipc::HousekeepingPublisher>,
    ground_node: Option<(&iceoryx2::node::Node<IpcService>, &str)>,
) -> Result<Runner<S>, Failure> {
    let cycles = (scenario.run.duration_s * scenario.control.rate_hz).round() as usize;
    let config_error =
        |e: &dyn std::fmt::Display| Failure::Config(format!("{}: {e}", scenario_path.display()));
    let timeline = crate::ground::parse_timeline(&scenario.events).map_err(|e| config_error(&e))?;
    let policy = match scenario.run.mode {
        RunMode::Lockstep => LinkPolicy::Lockstep {
            timeout: Duration::from_secs_f64(scenario.run.lockstep_timeout_s),
        },
        RunMode::Realtime => LinkPolicy::Periodic,
    };
    let mut runner = Runner::new(controller, policy, hk_pub, cycles + 16);
    // `[nav] filter = "kalman"`: Eq. 10 acts on the filter's estimate.
    if let Some(nav_cfg) = crate::config::nav_config(scenario) {
        let nav = fsw_core::nav::NavStage::new(&nav_cfg).map_err(|e| config_error(&e))?;
        tracing::info!(
            "navigation: Kalman filter on bearing and range (sigma theta {} rad, sigma rho {} m, sigma a {} m/s^2, gate NIS {})",
            nav_cfg.angle_noise_rad,
            nav_cfg.rho_noise_m,
            nav_cfg.accel_noise_m_s2,
            nav_cfg.gate_nis
        );
        runner = runner.with_nav(nav, cycles + 16);
    }
    runner.core.ground = Some(
        crate::ground::Ground::new(timeline, ground_node, cycles + 16).map_err(Failure::Other)?,
    );
    Ok(runner)
}
