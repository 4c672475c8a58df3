//! The wake-up of [`super::FutexService`]'s events: a Linux futex in the event's
//! shared memory, as an iceoryx2 0.10 event trigger.
//!
//! This module owns how a listener sleeps and how a notifier wakes it. iceoryx2's
//! event (`iceoryx2_cal::event::common::EventImpl`) keeps the event ids and the
//! notified state in a shared-memory segment and hands the sleeping to a trigger;
//! its own triggers are a Unix datagram socket (`ipc::Service`'s, a system call and a
//! scheduler hop per wake-up; BENCHMARKS.md has the cost) and a POSIX semaphore whose timed wait, on the monotonic clock, is not
//! a futex wait but a loop of 10 000 `sched_yield`s and then 100 us sleeps: a
//! waiting process burns its core, the opposite of what a blocking wait is for.
//!
//! Here the trigger is two words beside the event state:
//! - `pending`: set by a notifier, cleared by the listener when it drains; the
//!   futex word the listener sleeps on (`FUTEX_WAIT` while it is 0);
//! - `sleeping`: 1 while the listener is about to sleep or asleep, so that a
//!   notifier whose listener is awake (a hybrid wait that won its spin) skips the
//!   `FUTEX_WAKE` syscall.
//!
//! The two sides store their own word and then read the other's, both sequentially
//! consistent, so at least one sees the other: either the listener sees `pending`
//! and does not sleep, or the notifier sees `sleeping` and wakes it, and the kernel's
//! own check of `pending == 0` inside `FUTEX_WAIT` closes the gap in between. No
//! notification is lost; a wait may return with nothing new (the event drains an
//! empty set, as with iceoryx2's own triggers).
//!
//! Not process-private futex operations: the word lives in shared memory mapped by
//! both processes.

use core::mem::MaybeUninit;
use core::ptr::NonNull;
use core::sync::atomic::{AtomicU32, Ordering};
use core::time::Duration;
use std::time::Instant;

use iceoryx2::prelude::{FileName, Path};
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_bb_lock_free::mpmc::counting_bit_set::RelocatableCountingBitSet;
use iceoryx2_cal::dynamic_storage::{posix_shared_memory, DynamicStorage};
use iceoryx2_cal::event::common::EventImpl;
use iceoryx2_cal::event::event_state::EventState;
use iceoryx2_cal::event::trigger::{Configuration, HandlerInterface, State, WaiterInterface};
use iceoryx2_cal::event::{
    ListenerCreateError, ListenerWaitError, NotifierNotifyError, NotifierOpenError,
};
use iceoryx2_cal::named_concept::{NamedConceptPathHintRemoveError, NamedConceptRemoveError};

/// The event concept of [`super::FutexService`]: iceoryx2's counting bit set of event
/// ids in POSIX shared memory (as its `SemaphoreShmCountingBitSet`), woken by a futex.
pub type FutexShmCountingBitSet = EventImpl<
    RelocatableCountingBitSet,
    FutexMgmt,
    posix_shared_memory::Storage<State<RelocatableCountingBitSet, FutexMgmt>>,
    FutexNotifier,
    FutexListener,
>;

/// The trigger's words in the event's shared memory.
#[derive(Debug)]
#[repr(C)]
pub struct FutexMgmt {
    /// 1 once a notifier has announced something the listener has not drained; the futex word.
    pending: AtomicU32,
    /// 1 while the listener is about to sleep on `pending` or asleep.
    sleeping: AtomicU32,
}

// SAFETY: two atomics, position-independent, no pointers: valid in any process that maps them.
unsafe impl ZeroCopySend for FutexMgmt {}

/// The notifier's side: a pointer to the listener's [`FutexMgmt`], which lives in the
/// shared memory that iceoryx2's notifier keeps mapped for as long as this exists.
#[derive(Debug)]
pub struct FutexNotifier {
    mgmt: NonNull<FutexMgmt>,
}

/// The listener's side, over the [`FutexMgmt`] it created in the event's storage
/// (kept mapped by iceoryx2's listener for as long as this exists).
#[derive(Debug)]
pub struct FutexListener {
    mgmt: NonNull<FutexMgmt>,
}

// SAFETY: both only touch atomics through the pointer, and the memory outlives them
// (iceoryx2's `Handle` and `Waiter` hold the storage beside the trigger, dropped after it).
unsafe impl Send for FutexNotifier {}
unsafe impl Sync for FutexNotifier {}
unsafe impl Send for FutexListener {}
unsafe impl Sync for FutexListener {}

impl Abandonable for FutexNotifier {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl Abandonable for FutexListener {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl<E: EventState, Storage: DynamicStorage<State<E, FutexMgmt>>>
    HandlerInterface<E, FutexMgmt, Storage> for FutexNotifier
{
    fn open(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &FutexMgmt,
    ) -> Result<Self, NotifierOpenError> {
        Ok(Self {
            mgmt: NonNull::from(mgmt),
        })
    }

    fn notify(&self) -> Result<(), NotifierNotifyError> {
        // SAFETY: see the Send/Sync note: the mapping outlives self.
        let m = unsafe { self.mgmt.as_ref() };
        m.pending.store(1, Ordering::SeqCst);
        if m.sleeping.load(Ordering::SeqCst) != 0 {
            // At most one listener sleeps on a trigger. A failed wake (only EFAULT or
            // EINVAL, impossible for a mapped aligned word) leaves `pending` set: the
            // listener still sees it at its next slice, so it is not an error here.
            futex_wake(&m.pending);
        }
        Ok(())
    }
}

impl FutexListener {
    /// Sleeps until a notifier sets `pending`, `deadline` passes (`Ok` either way) or a
    /// signal interrupts the sleep.
    fn wait_until(&self, deadline: Option<Instant>) -> Result<(), ListenerWaitError> {
        // SAFETY: see the Send/Sync note: the mapping outlives self.
        let m = unsafe { self.mgmt.as_ref() };
        loop {
            if m.pending.load(Ordering::SeqCst) != 0 {
                return Ok(());
            }
            let left = match deadline {
                Some(d) => match d.checked_duration_since(Instant::now()) {
                    Some(left) if !left.is_zero() => Some(left),
                    _ => return Ok(()),
                },
                None => None,
            };
            m.sleeping.store(1, Ordering::SeqCst);
            let r = if m.pending.load(Ordering::SeqCst) == 0 {
                futex_wait(&m.pending, left)
            } else {
                Ok(())
            };
            m.sleeping.store(0, Ordering::SeqCst);
            r?;
        }
    }
}

impl<E: EventState, Storage: DynamicStorage<State<E, FutexMgmt>>>
    WaiterInterface<E, FutexMgmt, Storage> for FutexListener
{
    const IS_FILE_DESCRIPTOR_BASED: bool = false;

    // Nothing outside the event's storage, which iceoryx2 removes itself.
    unsafe fn remove(
        _name: &FileName,
        _config: &Configuration,
    ) -> Result<bool, NamedConceptRemoveError> {
        Ok(true)
    }

    fn remove_path_hint(_value: &Path) -> Result<(), NamedConceptPathHintRemoveError> {
        Ok(())
    }

    fn create(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &mut MaybeUninit<FutexMgmt>,
    ) -> Result<Self, ListenerCreateError> {
        let m = mgmt.write(FutexMgmt {
            pending: AtomicU32::new(0),
            sleeping: AtomicU32::new(0),
        });
        Ok(Self {
            mgmt: NonNull::from(&*m),
        })
    }

    // iceoryx2 drains the event ids after every wait; a try needs no sleep.
    fn try_wait(&self) -> Result<(), ListenerWaitError> {
        Ok(())
    }

    fn timed_wait(&self, timeout: Duration) -> Result<(), ListenerWaitError> {
        self.wait_until(Some(Instant::now() + timeout))
    }

    fn blocking_wait(&self) -> Result<(), ListenerWaitError> {
        self.wait_until(None)
    }

    fn empty_buffer(&self) -> Result<(), ListenerWaitError> {
        // SAFETY: see the Send/Sync note: the mapping outlives self.
        unsafe { self.mgmt.as_ref() }
            .pending
            .store(0, Ordering::SeqCst);
        Ok(())
    }
}

/// `FUTEX_WAIT` on `word` while it is 0, at most `timeout` (relative, CLOCK_MONOTONIC).
/// A wake-up, a changed word (EAGAIN) or the timeout are `Ok`: the caller looks again.
fn futex_wait(word: &AtomicU32, timeout: Option<Duration>) -> Result<(), ListenerWaitError> {
    let ts = timeout.map(|t| libc::timespec {
        tv_sec: t.as_secs().min(i64::MAX as u64) as libc::time_t,
        tv_nsec: t.subsec_nanos() as libc::c_long,
    });
    let ts_ptr = ts
        .as_ref()
        .map_or(core::ptr::null(), |t| t as *const libc::timespec);
    // SAFETY: `word` is a valid, aligned u32 for the call; the kernel only reads it.
    let r = unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAIT,
            0u32,
            ts_ptr,
            core::ptr::null::<u32>(),
            0u32,
        )
    };
    if r == 0 {
        return Ok(());
    }
    match std::io::Error::last_os_error().raw_os_error() {
        Some(libc::EAGAIN) | Some(libc::ETIMEDOUT) => Ok(()),
        Some(libc::EINTR) => Err(ListenerWaitError::InterruptSignal),
        _ => Err(ListenerWaitError::InternalFailure),
    }
}

/// `FUTEX_WAKE` of one waiter on `word`.
fn futex_wake(word: &AtomicU32) {
    // SAFETY: `word` is a valid, aligned u32; FUTEX_WAKE does not touch memory.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAKE,
            1u32,
            core::ptr::null::<libc::timespec>(),
            core::ptr::null::<u32>(),
            0u32,
        );
    }
}
