//! The real-time set-up moves the process's other threads off the fsw's CPU.
//! A test binary of its own: the move applies to every thread of the process.

#![cfg(feature = "std")]

use interfaces::rt::{allowed_cpus, loop_cpu, others_cpus, prepare, LoopOf};
use interfaces::scenario::RealtimePolicy;
use std::sync::mpsc::channel;

#[test]
fn other_threads_leave_the_fsw_cpu() {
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
