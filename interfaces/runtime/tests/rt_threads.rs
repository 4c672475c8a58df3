//! The real-time set-up moves the process's other threads off the fsw's CPU, and
//! lockstep's loops go onto different CPUs on two. A test binary of its own: the move
//! applies to every thread of the process (the tests here take turns: [`TURN`]).

use interfaces::scenario::RealtimePolicy;
use runtime::rt::{allowed_cpus, loop_cpu, others_cpus, pin_lockstep_loop, prepare, LoopOf};
use std::sync::mpsc::channel;
use std::sync::Mutex;

/// `prepare` moves every other thread of the process: no other test may be pinning one meanwhile.
static TURN: Mutex<()> = Mutex::new(());

#[test]
fn other_threads_leave_the_fsw_cpu() {
    let _turn = TURN.lock().unwrap_or_else(|e| e.into_inner());
    let Some(fsw) = loop_cpu(LoopOf::Fsw) else {
        assert!(
            others_cpus().is_empty(),
            "fewer than two CPUs: nothing to move"
        );
        return;
    };
    let others = others_cpus();
    assert!(!others.is_empty() && !others.contains(&fsw), "{others:?}");
    // A thread started first, as the writers are, that reports its CPUs when asked.
    let (ask, asked) = channel::<()>();
    let (tell, told) = channel::<Vec<usize>>();
    let helper = std::thread::spawn(move || {
        tell.send(allowed_cpus()).unwrap();
        asked.recv().unwrap();
        tell.send(allowed_cpus()).unwrap();
    });
    // Its CPUs before the set-up, read once it runs.
    let before = told.recv().unwrap();
    let (r, loop_cpus) = std::thread::spawn(|| {
        let r = prepare(RealtimePolicy::Other, LoopOf::Fsw).unwrap();
        (r, allowed_cpus())
    })
    .join()
    .unwrap();
    ask.send(()).unwrap();
    let after = told.recv().unwrap();
    helper.join().unwrap();
    assert!(
        before.contains(&fsw),
        "the helper started on every CPU: {before:?}"
    );
    assert_eq!(after, others, "{r:?}");
    assert_eq!(
        loop_cpus,
        vec![fsw],
        "the loop itself stays on its CPU: {r:?}"
    );
    // The helper and the harness's main thread at least.
    assert!(r.others_moved >= 2, "{r:?}");
    assert_eq!(r.others_cpus, others);
    assert!(
        r.line().contains("other thread(s) moved to CPUs"),
        "{}",
        r.line()
    );
}

#[test]
fn lockstep_loops_take_different_cpus_on_two_and_stay_free_otherwise() {
    let _turn = TURN.lock().unwrap_or_else(|e| e.into_inner());
    let allowed = allowed_cpus();
    // Each on a thread of its own, as each process's loop: what it was given and where it is.
    let run = |who| {
        std::thread::spawn(move || (pin_lockstep_loop(who).unwrap(), allowed_cpus()))
            .join()
            .unwrap()
    };
    let (plant, plant_cpus) = run(LoopOf::Plant);
    let (fsw, fsw_cpus) = run(LoopOf::Fsw);
    if allowed.len() == 2 {
        assert_eq!(plant, Some(allowed[0]));
        assert_eq!(fsw, Some(allowed[1]));
        assert_eq!(plant_cpus, vec![allowed[0]]);
        assert_eq!(fsw_cpus, vec![allowed[1]]);
    } else {
        assert_eq!((plant, fsw), (None, None), "{allowed:?}");
        assert_eq!(plant_cpus, allowed);
        assert_eq!(fsw_cpus, allowed);
    }
    // The calling thread only: this one is where it was.
    assert_eq!(allowed_cpus(), allowed);
}
