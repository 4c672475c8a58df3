//! Real child processes for fault tests: `fsw` and `plant-sim` started through
//! the one launcher (`deploy::launcher::launch`: own process group, PDEATHSIG, the
//! child command line written by `interfaces::ChildArgs`), their stderr
//! collected live, a hard timeout on every wait, and a guard that kills what is
//! still running when dropped. Plus an observer that listens to an instance's
//! commands and housekeeping without taking part in the loop.

use interfaces::files::housekeeping::HousekeepingFile;
use std::ffi::OsStr;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::ExitStatus;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use deploy::launcher::launch::{self, GroupChild, Output, Program};
use interfaces::{ChildArgs, DipoleCommand, Housekeeping};
use runtime::ipc::iceoryx2::config::Config;
use runtime::ipc::iceoryx2::node::Node;
use runtime::ipc::{self, IpcService};

/// iceoryx2 prefix of the tests' own domain. Fixed, not per process: iceoryx2 keeps one
/// small global management segment per prefix in /dev/shm for good, so a per-run prefix
/// would leave one behind per run. Instance ids keep runs apart.
pub const TEST_PREFIX: &str = "fxtest_";

/// The shipped iceoryx2 config (`deploy/iceoryx2.toml`) in the tests' domain.
pub fn test_config() -> Config {
    let (base, _) = ipc::load_config().expect("deploy iceoryx2 config loads");
    ipc::with_prefix(&base, TEST_PREFIX).expect("valid prefix")
}

/// A node named `name` in the tests' domain ([`test_config`]).
pub fn test_node(name: &str) -> Node<IpcService> {
    ipc::node_with_config::<IpcService>(name, &test_config()).expect("node")
}

/// An instance id unique to this test process and test name.
pub fn instance(test: &str) -> String {
    format!("ft-{}-{test}", std::process::id())
}

/// A running `fsw` or `plant-sim`; SIGKILLed (with its group) and reaped on drop if still running.
pub struct Proc {
    /// The program name, for messages.
    pub name: String,
    child: Option<GroupChild>,
    stderr: Arc<Mutex<String>>,
    reader: Option<JoinHandle<()>>,
}

impl Proc {
    /// Starts `bin(name) --scenario SC --instance ID --out OUT` plus `extra` args, with `env`.
    pub fn spawn(
        name: &str,
        scenario: &Path,
        instance: &str,
        out: &Path,
        extra: &[&str],
        env: &[(&str, &str)],
    ) -> Proc {
        let mut p = Program::new(name, crate::bin(name))
            .args(extra.iter().copied())
            .env("RUST_LOG", "info")
            .env_remove("RUST_BACKTRACE")
            .stderr(Output::Piped);
        p.child_args = Some(ChildArgs::new(scenario, instance, out));
        for (k, v) in env {
            p = p.env(*k, *v);
        }
        let mut child = launch::spawn(&p).unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
        let stderr = Arc::new(Mutex::new(String::new()));
        let pipe = child.take_stderr().expect("stderr piped");
        let sink = Arc::clone(&stderr);
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(pipe).lines() {
                let Ok(line) = line else { break };
                let mut s = sink.lock().unwrap_or_else(|e| e.into_inner());
                s.push_str(&line);
                s.push('\n');
            }
        });
        Proc {
            name: name.to_owned(),
            child: Some(child),
            stderr,
            reader: Some(reader),
        }
    }

    /// The process id.
    pub fn pid(&self) -> i32 {
        self.child.as_ref().map_or(0, GroupChild::pid)
    }

    /// stderr so far.
    pub fn stderr(&self) -> String {
        self.stderr
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// How often `needle` occurs in stderr so far.
    pub fn count(&self, needle: &str) -> usize {
        self.stderr().matches(needle).count()
    }

    /// Waits until stderr contains `needle`; panics with the log after `timeout`.
    pub fn wait_for_log(&self, needle: &str, timeout: Duration) {
        let start = Instant::now();
        while !self.stderr().contains(needle) {
            if start.elapsed() > timeout {
                panic!(
                    "{} did not log {needle:?} within {timeout:?}; stderr:\n{}",
                    self.name,
                    self.stderr()
                );
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// True while the process runs.
    pub fn alive(&mut self) -> bool {
        self.child.as_mut().is_some_and(|c| c.poll().is_none())
    }

    /// kill -9 (its whole group), then reap.
    pub fn kill9(&mut self) {
        if let Some(mut c) = self.child.take() {
            c.kill();
        }
        self.join_reader();
    }

    /// Sends `sig` (e.g. `libc::SIGTERM`) to the process.
    pub fn signal(&self, sig: i32) {
        if let Some(c) = &self.child {
            c.signal(sig);
        }
    }

    /// Waits for exit at most `timeout` (else kills it and panics): the status and stderr.
    pub fn wait(&mut self, timeout: Duration) -> (ExitStatus, String) {
        let c = self.child.as_mut().expect("process not yet reaped");
        let Some(status) = c.wait_for(timeout) else {
            self.kill9();
            panic!(
                "{} still running after {timeout:?}; stderr:\n{}",
                self.name,
                self.stderr()
            );
        };
        if let Some(mut c) = self.child.take() {
            // Ends what the process may have left in its group.
            c.reap();
        }
        self.join_reader();
        (status, self.stderr())
    }

    fn join_reader(&mut self) {
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill9();
    }
}

/// Runs `bin(name)` with `args` to completion (hard timeout 20 s): status, stdout, stderr.
/// The arguments are given as they are (a test of a bad command line writes its own).
pub fn run_to_end(name: &str, args: &[&OsStr]) -> (ExitStatus, String, String) {
    run_to_end_with(name, args, &[], Duration::from_secs(20))
}

/// As [`run_to_end`], with environment variables set (`Some`) or removed (`None`)
/// for the child only, and a hard timeout of `limit`.
pub fn run_to_end_with(
    name: &str,
    args: &[&OsStr],
    env: &[(&str, Option<&str>)],
    limit: Duration,
) -> (ExitStatus, String, String) {
    let mut p = Program::new(name, crate::bin(name))
        .args(args.iter().copied())
        .env_remove("RUST_BACKTRACE")
        .env("FLUXPIN_PLANT_SIM_BIN", crate::bin("plant-sim"))
        .env("FLUXPIN_FSW_BIN", crate::bin("fsw"))
        .stdout(Output::Piped)
        .stderr(Output::Piped);
    for (k, v) in env {
        p = match v {
            Some(v) => p.env(*k, *v),
            None => p.env_remove(*k),
        };
    }
    let mut child = launch::spawn(&p).unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
    let read = |r: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut s = String::new();
            if let Some(mut r) = r {
                let _ = r.read_to_string(&mut s);
            }
            s
        })
    };
    let o = read(
        child
            .take_stdout()
            .map(|r| Box::new(r) as Box<dyn Read + Send>),
    );
    let e = read(
        child
            .take_stderr()
            .map(|r| Box::new(r) as Box<dyn Read + Send>),
    );
    let Some(status) = child.wait_for(limit) else {
        child.kill();
        panic!("{name} {args:?} still running after {limit:?}");
    };
    child.reap();
    (
        status,
        o.join().unwrap_or_default(),
        e.join().unwrap_or_default(),
    )
}

/// Listens to an instance's dipole commands and housekeeping (an extra subscriber; it
/// takes no part in the loop and never blocks the publishers).
pub struct Observer {
    _node: Node<IpcService>,
    cmds: ipc::DipoleCommandSubscriber,
    hk: ipc::HousekeepingSubscriber,
    /// Every command received so far, with the wall time it was seen.
    pub seen: Vec<(Instant, DipoleCommand)>,
    /// The newest housekeeping sample.
    pub last_hk: Option<Housekeeping>,
}

impl Observer {
    /// Opens (or creates) the instance's command and housekeeping services.
    pub fn new(instance: &str) -> Observer {
        let node = ipc::node(&format!("fluxpin-observer-{instance}")).expect("observer node");
        let cmds = ipc::DipoleCommandSubscriber::open(&node, instance).expect("cmd subscriber");
        let hk = ipc::HousekeepingSubscriber::open(&node, instance).expect("hk subscriber");
        Observer {
            _node: node,
            cmds,
            hk,
            seen: Vec::new(),
            last_hk: None,
        }
    }

    /// Drains both queues.
    pub fn poll(&mut self) {
        while let Ok(Some(s)) = self.cmds.receive() {
            self.seen.push((Instant::now(), s));
        }
        while let Ok(Some(s)) = self.hk.receive() {
            self.last_hk = Some(s);
        }
    }

    /// Polls until `pred` holds for a newly seen command; returns its index in `seen`.
    pub fn wait_cmd(&mut self, timeout: Duration, pred: impl Fn(&DipoleCommand) -> bool) -> usize {
        let start = Instant::now();
        let mut from = self.seen.len();
        loop {
            self.poll();
            if let Some(i) = self.seen[from..].iter().position(|(_, c)| pred(c)) {
                return from + i;
            }
            from = self.seen.len();
            assert!(
                start.elapsed() < timeout,
                "no matching command within {timeout:?}; last: {:?}",
                self.seen.last()
            );
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Polls until `pred` holds for the newest housekeeping sample.
    pub fn wait_hk(
        &mut self,
        timeout: Duration,
        pred: impl Fn(&Housekeeping) -> bool,
    ) -> Housekeeping {
        let start = Instant::now();
        loop {
            self.poll();
            if let Some(h) = self.last_hk.filter(|h| pred(h)) {
                return h;
            }
            assert!(
                start.elapsed() < timeout,
                "no matching housekeeping within {timeout:?}; last: {:?}",
                self.last_hk
            );
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

/// Reads DIR/housekeeping.json into its one type (never by string keys).
pub fn housekeeping(dir: &Path) -> HousekeepingFile {
    HousekeepingFile::read(dir).unwrap_or_else(|e| panic!("{e}"))
}

/// True when stderr shows a panic or a backtrace.
pub fn panicked(stderr: &str) -> bool {
    stderr.contains("panicked")
        || stderr.contains("RUST_BACKTRACE")
        || stderr.contains("stack backtrace")
}
