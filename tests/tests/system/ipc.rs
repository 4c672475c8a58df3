//! The iceoryx2 transport: round trips, the single-publisher guard, history
//! for late peers, dead-node cleanup, config files and message layouts.
//!
//! Every test uses its own instance id (pid + test name + counter) in a
//! test-only iceoryx2 domain (prefix `fxtest_`), so parallel test threads and
//! parallel `cargo test` runs never see each other's services. Everything a
//! test creates is dropped at its end, which removes the services.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use interfaces::{
    Channel, DipoleCommand, FswMode, Housekeeping, InstanceIdError, PlantState, RejectCounts,
};
use runtime::ipc::iceoryx2::config::Config;
use runtime::ipc::iceoryx2::node::{NodeState, NodeView};
use runtime::ipc::iceoryx2::prelude::{
    CallbackProgression, MessagingPattern, Node, SemanticString, ServiceName, ZeroCopySend,
};
use runtime::ipc::iceoryx2::service::Service as _;
use runtime::ipc::{self, FswLink, IpcError, IpcService, PlantLink, Role, WaitMode};

use fluxpin_tests::procs::{test_config, test_node};

/// A hard ceiling for every wait in these tests: a hung peer fails the test instead of hanging it.
const WAIT: Duration = Duration::from_secs(5);

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// `t<pid>-<test>-<n>`: unique per process, test and call.
fn instance(test: &str) -> String {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    format!("t{}-{test}-{n}", std::process::id())
}

fn deploy_config_path() -> PathBuf {
    fluxpin_tests::repo_root().join("deploy/iceoryx2.toml")
}

fn state(k: u64) -> PlantState {
    PlantState {
        seq: k,
        t_ns: k * 10_000_000,
        rho_m: 0.65 + 1e-4 * k as f64,
        u2_m_s: 6.7e-4,
        param_hash: 0xfeed,
        flags: PlantState::FLAG_LOCKSTEP,
        ..PlantState::default()
    }
}

/// The fsw's answer in these tests: a deterministic function of the state.
fn answer(s: &PlantState) -> DipoleCommand {
    let mut c = DipoleCommand::answering(s, 0.2212 + s.rho_m * 1e-3, FswMode::Regulate);
    c.param_hash = s.param_hash;
    c.flags = DipoleCommand::FLAG_LOCKSTEP;
    c
}

fn lockstep_round_trip(mode: WaitMode, steps: u64) {
    let inst = instance(match mode {
        WaitMode::Event => "rt-event",
        WaitMode::BusyPoll => "rt-poll",
        WaitMode::Hybrid => "rt-hybrid",
    });

    let plant_inst = inst.clone();
    let plant = thread::spawn(move || -> Result<Vec<DipoleCommand>, IpcError> {
        let node = test_node("test-plant");
        let link = PlantLink::plant(&node, &plant_inst, mode)?;
        let mut got = Vec::new();
        for k in 0..steps {
            // State 0 is usually published before the fsw exists: history delivers it.
            link.send(&state(k))?;
            let cmd = link
                .recv_matching(WAIT, |c| c.seq == k)?
                .unwrap_or_else(|| panic!("plant: no command for seq {k} within {WAIT:?}"));
            got.push(cmd);
        }
        let mut last = state(steps);
        last.flags |= PlantState::FLAG_END_OF_RUN;
        link.send(&last)?;
        // Wait for the fsw to take the last state before dropping the service.
        let _ = link.recv_matching(WAIT, |c| c.seq == steps)?;
        Ok(got)
    });

    let fsw_inst = inst.clone();
    let fsw = thread::spawn(move || -> Result<u64, IpcError> {
        thread::sleep(Duration::from_millis(30)); // start late on purpose
        let node = test_node("test-fsw");
        let link = FswLink::fsw(&node, &fsw_inst, mode)?;
        let mut answered = 0;
        loop {
            let s = link
                .recv_timeout(WAIT)?
                .unwrap_or_else(|| panic!("fsw: no state within {WAIT:?}"));
            link.send(&answer(&s))?;
            answered += 1;
            if s.has_flag(PlantState::FLAG_END_OF_RUN) {
                return Ok(answered);
            }
        }
    });

    let cmds = plant.join().expect("plant thread").expect("plant ok");
    let answered = fsw.join().expect("fsw thread").expect("fsw ok");
    assert_eq!(answered, steps + 1);
    assert_eq!(cmds.len() as u64, steps);
    for (k, c) in cmds.iter().enumerate() {
        assert_eq!(*c, answer(&state(k as u64)), "command {k}");
        assert_eq!(c.mode(), Ok(FswMode::Regulate));
    }

    // Everything was dropped: the services are gone.
    let config = test_config();
    for channel in [Channel::PlantState, Channel::DipoleCommand] {
        let name = channel.service_name(&inst).unwrap();
        let exists = IpcService::does_exist(
            &ServiceName::new(name.as_str()).unwrap(),
            &config,
            MessagingPattern::PublishSubscribe,
        )
        .unwrap();
        assert!(!exists, "{name} still exists after the test");
    }
}

#[test]
fn lockstep_round_trip_event_mode() {
    lockstep_round_trip(WaitMode::Event, 200);
}

#[test]
fn lockstep_round_trip_busy_poll() {
    lockstep_round_trip(WaitMode::BusyPoll, 200);
}

#[test]
fn lockstep_round_trip_hybrid() {
    lockstep_round_trip(WaitMode::Hybrid, 200);
}

/// Both ends on one node in one thread: nothing in a link assumes its peer is another
/// process or thread.
#[test]
fn both_ends_round_trip_in_one_thread() {
    let inst = instance("onethread");
    let node = test_node("test-onethread");
    let plant = PlantLink::plant(&node, &inst, WaitMode::Event).unwrap();
    let fsw = FswLink::fsw(&node, &inst, WaitMode::Event).unwrap();
    for k in 0..50 {
        assert_eq!(plant.send(&state(k)).unwrap(), 1);
        let s = fsw.recv_timeout(WAIT).unwrap().expect("state");
        assert_eq!(s, state(k));
        fsw.send(&answer(&s)).unwrap();
        let c = plant.recv_timeout(WAIT).unwrap().expect("command");
        assert_eq!(c, answer(&state(k)));
    }
    assert!(plant.peer_present() && fsw.peer_present());
}

#[test]
fn second_fsw_is_refused_clearly() {
    let inst = instance("two-fsw");
    let node_a = test_node("test-fsw-a");
    let node_b = test_node("test-fsw-b");
    let _first = FswLink::fsw(&node_a, &inst, WaitMode::Event).expect("first fsw");
    let err = FswLink::fsw(&node_b, &inst, WaitMode::Event).expect_err("second fsw refused");
    match &err {
        IpcError::AnotherPublisher {
            role,
            instance,
            service,
            holder,
        } => {
            assert_eq!(*role, Role::Fsw);
            assert_eq!(instance, &inst);
            assert_eq!(service, &format!("fluxpin/{inst}/dipole_cmd"));
            let holder = holder.as_deref().expect("holder known");
            assert!(
                holder.contains(&format!("pid {}", std::process::id())),
                "{holder}"
            );
        }
        other => panic!("wrong error: {other:?}"),
    }
    let msg = err.to_string();
    assert!(
        msg.contains(&format!(
            "another fsw is already publishing on instance {inst}"
        )),
        "{msg}"
    );
    // The refused fsw created no ports: the first one's peer still sees exactly one publisher.
    let plant = PlantLink::plant(&node_b, &inst, WaitMode::BusyPoll).unwrap();
    assert!(plant.peer_present());
}

#[test]
fn second_plant_is_refused_clearly() {
    let inst = instance("two-plant");
    let node = test_node("test-plants");
    let _first = PlantLink::plant(&node, &inst, WaitMode::BusyPoll).expect("first plant");
    let err = PlantLink::plant(&node, &inst, WaitMode::BusyPoll).expect_err("second refused");
    let msg = err.to_string();
    assert!(
        msg.contains(&format!(
            "another plant is already publishing on instance {inst}"
        )),
        "{msg}"
    );
}

#[test]
fn late_subscriber_gets_the_last_sample_from_history() {
    let inst = instance("history");
    let node = test_node("test-history");
    let plant = PlantLink::plant(&node, &inst, WaitMode::Event).unwrap();
    assert_eq!(plant.send(&state(1)).unwrap(), 0, "nobody subscribed yet");
    assert_eq!(plant.send(&state(2)).unwrap(), 0);

    let fsw = FswLink::fsw(&node, &inst, WaitMode::Event).unwrap();
    // iceoryx2 hands history over only on the publisher's next send or update_connections.
    assert_eq!(fsw.try_recv().unwrap(), None);
    plant.update_connections().unwrap();
    assert_eq!(fsw.try_recv().unwrap(), Some(state(2)), "history size is 1");
    assert_eq!(fsw.try_recv().unwrap(), None);
}

#[test]
fn recv_timeout_is_bounded_without_a_peer() {
    let inst = instance("timeout");
    let node = test_node("test-timeout");
    for mode in WaitMode::ALL {
        let fsw = FswLink::fsw(&node, &inst, mode).unwrap();
        let t0 = Instant::now();
        assert_eq!(fsw.recv_timeout(Duration::from_millis(60)).unwrap(), None);
        let dt = t0.elapsed();
        assert!(
            dt >= Duration::from_millis(60) && dt < Duration::from_secs(2),
            "{mode:?}: {dt:?}"
        );
        assert!(!fsw.peer_present());
    }
}

#[test]
fn realtime_reader_takes_the_newest_sample() {
    let inst = instance("latest");
    let node = test_node("test-latest");
    let plant = PlantLink::plant(&node, &inst, WaitMode::BusyPoll).unwrap();
    let fsw = FswLink::fsw(&node, &inst, WaitMode::BusyPoll).unwrap();
    // More than the subscriber buffer: safe overflow drops the oldest, the publisher never blocks.
    for k in 0..(ipc::qos::SUBSCRIBER_BUFFER as u64 + 5) {
        plant.send(&state(k)).unwrap();
    }
    let newest = fsw.try_recv_latest().unwrap().expect("samples");
    assert_eq!(newest.seq, ipc::qos::SUBSCRIBER_BUFFER as u64 + 4);
    assert_eq!(fsw.try_recv().unwrap(), None);
}

#[test]
fn housekeeping_round_trip() {
    let inst = instance("hk");
    let node = test_node("test-hk");
    let publisher = ipc::housekeeping_publisher(&node, &inst).unwrap();
    let subscriber = ipc::housekeeping_subscriber(&node, &inst).unwrap();
    let mut hk = Housekeeping {
        t_ns: 123,
        cycles: 10,
        rho_target_m: 0.65,
        ..Housekeeping::default()
    };
    hk.rejects.increment(interfaces::RejectReason::BeyondSMax);
    hk.set_mode(FswMode::SafeHold);
    publisher.send_copy(hk).unwrap();
    let got = *subscriber.receive().unwrap().expect("sample").payload();
    assert_eq!(got, hk);
    assert_eq!(got.mode(), Ok(FswMode::SafeHold));
    let err = ipc::housekeeping_publisher(&node, &inst).expect_err("second refused");
    assert!(err
        .to_string()
        .contains("another fsw is already publishing on instance"));
}

#[test]
fn instance_ids_are_validated() {
    let node = test_node("test-ids");
    for (bad, want) in [
        ("", InstanceIdError::Empty),
        (
            "a/b",
            InstanceIdError::InvalidChar {
                index: 1,
                byte: b'/',
            },
        ),
        (
            "sp ace",
            InstanceIdError::InvalidChar {
                index: 2,
                byte: b' ',
            },
        ),
        (
            "dot.ted",
            InstanceIdError::InvalidChar {
                index: 3,
                byte: b'.',
            },
        ),
    ] {
        match FswLink::fsw(&node, bad, WaitMode::BusyPoll) {
            Err(IpcError::InstanceId { instance, error }) => {
                assert_eq!(instance, bad);
                assert_eq!(error, want, "{bad:?}");
            }
            other => panic!("{bad:?}: {other:?}"),
        }
    }
    let long = "x".repeat(interfaces::INSTANCE_ID_MAX_LEN + 1);
    let err = PlantLink::plant(&node, &long, WaitMode::BusyPoll).expect_err("too long");
    assert!(err.to_string().contains("65 bytes long"), "{err}");
    let err = ipc::open_plant_state(&node, "a:b").expect_err("bad char");
    assert!(
        err.to_string().contains("instance id \"a:b\" refused"),
        "{err}"
    );
}

#[test]
fn message_layouts_and_type_names() {
    use core::mem::{align_of, size_of};
    assert_eq!(size_of::<PlantState>(), 104);
    assert_eq!(size_of::<DipoleCommand>(), 40);
    assert_eq!(size_of::<Housekeeping>(), 168);
    assert_eq!(size_of::<RejectCounts>(), 80);
    assert_eq!(align_of::<PlantState>(), 8);
    assert_eq!(align_of::<DipoleCommand>(), 8);
    assert_eq!(align_of::<Housekeeping>(), 8);
    // SAFETY: type_name only returns the declared name.
    unsafe {
        assert_eq!(
            <PlantState as ZeroCopySend>::type_name(),
            "fluxpin::PlantStateV2"
        );
        assert_eq!(
            <DipoleCommand as ZeroCopySend>::type_name(),
            "fluxpin::DipoleCommandV1"
        );
        assert_eq!(
            <Housekeeping as ZeroCopySend>::type_name(),
            "fluxpin::HousekeepingV2"
        );
    }
}

#[test]
fn mismatched_payload_type_is_refused() {
    // A peer that opens the state service with another type is refused by iceoryx2.
    #[derive(Debug, Clone, Copy, ZeroCopySend)]
    #[type_name("fluxpin::PlantStateV0")]
    #[repr(C)]
    struct OldPlantState {
        seq: u64,
    }
    let inst = instance("types");
    let node = test_node("test-types");
    let _current = ipc::open_plant_state(&node, &inst).unwrap();
    let err = ipc::open_pubsub::<_, OldPlantState>(&node, &inst, Channel::PlantState)
        .expect_err("old layout refused");
    let msg = err.to_string();
    assert!(
        msg.contains(&format!("fluxpin/{inst}/plant_state")) && msg.contains("IncompatibleTypes"),
        "{msg}"
    );
}

/// A `sil cmd` of before the time tag (GroundCommandV2, 112 bytes) cannot open the
/// command service of an fsw that takes V3: refused by type name, never misread.
#[test]
fn a_ground_command_v2_sender_is_refused_by_type_name() {
    #[derive(Debug, Clone, Copy, ZeroCopySend)]
    #[type_name("fluxpin::GroundCommandV2")]
    #[repr(C)]
    struct GroundCommandV2 {
        id: u64,
        kind: u32,
        mode: u32,
        rest: [u64; 12],
    }
    assert_eq!(core::mem::size_of::<GroundCommandV2>(), 112);
    // SAFETY: type_name only returns the declared name.
    assert_eq!(
        unsafe { <interfaces::GroundCommand as ZeroCopySend>::type_name() },
        "fluxpin::GroundCommandV3"
    );
    let inst = instance("cmdv2");
    let node = test_node("test-cmdv2");
    let _current =
        ipc::open_pubsub::<_, interfaces::GroundCommand>(&node, &inst, Channel::GroundCommand)
            .unwrap();
    let err = ipc::open_pubsub::<_, GroundCommandV2>(&node, &inst, Channel::GroundCommand)
        .expect_err("the V2 layout refused");
    let msg = err.to_string();
    assert!(
        msg.contains(&format!("fluxpin/{inst}/ground_cmd")) && msg.contains("IncompatibleTypes"),
        "{msg}"
    );
}

#[test]
fn deploy_config_is_complete_and_strictly_valid() {
    let path = deploy_config_path();
    let config = ipc::load_config_file(&path).expect("deploy/iceoryx2.toml parses");
    // Written out in full: every key of the 0.10 defaults is present (values may be tuned).
    let text = std::fs::read_to_string(&path).unwrap();
    let file: toml::Table = toml::from_str(&text).unwrap();
    let defaults: toml::Table = toml::from_str(&ipc::default_config_toml().unwrap()).unwrap();
    assert_eq!(
        keys(&file, ""),
        keys(&defaults, ""),
        "deploy/iceoryx2.toml lists every key"
    );
    // The defaults but for the root path, tuned on purpose: on tmpfs iceoryx2's
    // fsync of every static file costs nothing (see the file's header).
    assert_eq!(config.global.root_path().as_bytes(), b"/dev/shm/iceoryx2/");
    let mut rest = config.clone();
    rest.global
        .set_root_path(Config::default().global.root_path());
    assert_eq!(rest, Config::default());
    assert!(matches!(
        ipc::find_config_file(),
        Ok(ipc::ConfigSource::Deploy(_)) | Ok(ipc::ConfigSource::Env(_))
    ));
}

fn keys(t: &toml::Table, at: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (k, v) in t {
        let full = format!("{at}.{k}");
        match v {
            toml::Value::Table(sub) => out.extend(keys(sub, &full)),
            _ => out.push(full),
        }
    }
    out.sort();
    out
}

#[test]
fn config_typos_are_refused_with_the_key() {
    let err = ipc::parse_config("[global]\nprefx = \"x_\"\n").expect_err("typo");
    assert!(err.contains("global.prefx"), "{err}");
    let err = ipc::parse_config("[defaults.publish-subscribe]\nmax-publishers = \"two\"\n")
        .expect_err("wrong type");
    assert!(err.contains("invalid iceoryx2 setting"), "{err}");
    // Optional keys that the defaults leave unset are accepted.
    let c = ipc::parse_config("[defaults.event]\nnotifier-dead-event = 3\n").unwrap();
    assert_eq!(c.defaults.event.notifier_dead_event, Some(3));
    let err = ipc::with_prefix(&Config::default(), "bad/prefix").expect_err("bad prefix");
    assert!(err.to_string().contains("global.prefix"), "{err}");
    let c =
        ipc::with_root_path(&Config::default(), std::path::Path::new("/tmp/fluxpin-iox")).unwrap();
    assert_eq!(c.global.root_path().as_bytes(), b"/tmp/fluxpin-iox/");
}

/// Prints `Config::default()` as TOML (how deploy/iceoryx2.toml was made):
/// `cargo test -p fluxpin-tests --release --test system -- --ignored --exact ipc::print_default_config --nocapture`
#[test]
#[ignore]
fn print_default_config() {
    println!("{}", ipc::default_config_toml().unwrap());
}

const CHILD_ENV: &str = "FLUXPIN_TEST_CHILD_FSW_INSTANCE";

/// Run only as the child of `killed_fsw_is_reclaimed_and_replaced`: holds the
/// fsw publisher until killed.
#[test]
#[ignore]
fn child_fsw_holder() {
    let Ok(inst) = std::env::var(CHILD_ENV) else {
        return;
    };
    let node = test_node("test-child-fsw");
    let _link = FswLink::fsw(&node, &inst, WaitMode::Event).expect("child fsw");
    println!("CHILD-READY");
    thread::sleep(Duration::from_secs(30));
}

#[test]
fn killed_fsw_is_reclaimed_and_replaced() {
    let inst = instance("killed");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "ipc::child_fsw_holder",
            "--ignored",
            "--nocapture",
        ])
        .env(CHILD_ENV, &inst)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn child");
    let stdout = child.stdout.take().unwrap();
    let ready = thread::spawn(move || {
        BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
            .any(|l| l.contains("CHILD-READY"))
    });
    let t0 = Instant::now();
    while !ready.is_finished() && t0.elapsed() < WAIT {
        thread::sleep(Duration::from_millis(5));
    }
    assert!(
        ready.is_finished() && ready.join().unwrap(),
        "child never ready"
    );

    let config = test_config();
    let node = ipc::node_with_config::<IpcService>("test-parent", &config).unwrap();
    let err = FswLink::fsw(&node, &inst, WaitMode::Event).expect_err("child holds the slot");
    assert!(
        err.to_string().contains(&format!("pid {}", child.id())),
        "{err}"
    );

    child.kill().unwrap(); // SIGKILL: no destructor runs in the child
    child.wait().unwrap();

    // The dead child's node is found and reclaimed through iceoryx2 (here, or
    // by any other test thread that creates a node meanwhile), which frees the slot.
    let report = ipc::cleanup_dead_nodes::<IpcService>(&config).unwrap();
    assert_eq!(report.failed, 0, "{report:?}");
    let mut child_nodes = 0;
    Node::<IpcService>::list(&config, |state| {
        let pid = match &state {
            NodeState::Alive(v) => v.details().as_ref().map(|d| d.process_id().value()),
            NodeState::Dead(v) => v.details().as_ref().map(|d| d.process_id().value()),
            _ => None,
        };
        if pid == Some(child.id() as i32) {
            child_nodes += 1;
        }
        CallbackProgression::Continue
    })
    .unwrap();
    assert_eq!(child_nodes, 0, "the killed child's node was reclaimed");
    let replacement = FswLink::fsw(&node, &inst, WaitMode::Event).expect("replacement fsw");
    let plant = PlantLink::plant(&node, &inst, WaitMode::Event).unwrap();
    plant.send(&state(0)).unwrap();
    let s = replacement.recv_timeout(WAIT).unwrap().expect("state");
    assert_eq!(s, state(0));
}

/// CPU time of the calling thread.
fn thread_cpu_time() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec we own.
    assert_eq!(
        unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) },
        0
    );
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

/// A blocked event wait gives its core back (the futex of `ipc::FutexService`: iceoryx2's
/// own semaphore trigger waits with a timeout by calling sched_yield 10 000 times and then
/// sleeping 100 us at a time, a loop that burns the core), and a notification from
/// another thread ends a long wait at once, carrying its event id.
#[test]
fn a_blocked_event_wait_sleeps_and_a_notification_wakes_it() {
    let node = test_node("test-futex-listener");
    let inst = instance("futex");
    let events = ipc::open_events(&node, &inst, Channel::PlantState).unwrap();
    let listener = events.listener_builder().create().unwrap();

    // In slices, as `Link::recv_timeout` blocks (each slice a wait of its own: the
    // semaphore's yield loop starts again in each).
    let cpu0 = thread_cpu_time();
    let t0 = Instant::now();
    let mut n = 0;
    for _ in 0..30 {
        n += listener.timed_wait(|_| {}, ipc::EVENT_WAIT_SLICE).unwrap();
    }
    let waited = t0.elapsed();
    let cpu = thread_cpu_time() - cpu0;
    assert_eq!(n, 0, "nothing was notified");
    assert!(waited >= ipc::EVENT_WAIT_SLICE * 30, "{waited:?}");
    assert!(
        cpu < waited / 4,
        "a blocked wait spent {cpu:?} of CPU in {waited:?}"
    );

    let notifier_inst = inst.clone();
    let notifier = thread::spawn(move || {
        let node = test_node("test-futex-notifier");
        let events = ipc::open_events(&node, &notifier_inst, Channel::PlantState).unwrap();
        let notifier = events.notifier_builder().create().unwrap();
        thread::sleep(Duration::from_millis(50));
        notifier
            .notify_with_custom_event_id(ipc::EVENT_NEW_SAMPLE)
            .unwrap();
        // Kept until the listener has seen it.
        thread::sleep(Duration::from_millis(200));
    });
    let t0 = Instant::now();
    let mut ids = Vec::new();
    while !ids.contains(&ipc::EVENT_NEW_SAMPLE) && t0.elapsed() < WAIT {
        listener.timed_wait(|a| ids.push(a.id), WAIT).unwrap();
    }
    let woke = t0.elapsed();
    notifier.join().unwrap();
    assert!(ids.contains(&ipc::EVENT_NEW_SAMPLE), "{ids:?}");
    assert!(woke < WAIT / 2, "woken after {woke:?}");
}
