//! [`GroupChild`]: a started child that leads its own process group: polled,
//! signalled, stopped, reaped.

use std::os::unix::process::ExitStatusExt;
use std::process::{Child, ChildStderr, ChildStdout, ExitStatus};
use std::time::{Duration, Instant};

/// A child that leads its own process group: polled, signalled, stopped, reaped.
/// SIGKILLed with its group and reaped on drop if still running.
pub struct GroupChild {
    child: Child,
    status: Option<ExitStatus>,
}

impl GroupChild {
    pub(super) fn new(child: Child) -> Self {
        Self {
            child,
            status: None,
        }
    }

    /// The process id (also its process group id).
    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    /// The stdout pipe, once, if [`Output::Piped`](super::Output::Piped).
    pub fn take_stdout(&mut self) -> Option<ChildStdout> {
        self.child.stdout.take()
    }

    /// The stderr pipe, once, if [`Output::Piped`](super::Output::Piped).
    pub fn take_stderr(&mut self) -> Option<ChildStderr> {
        self.child.stderr.take()
    }

    /// The exit status, once the child has exited (never blocks).
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
            }
        }
        self.status
    }

    /// The exit status if known, without looking again.
    pub fn status(&self) -> Option<ExitStatus> {
        self.status
    }

    /// Sends `sig` to the child alone (not yet reaped, so the pid is still ours).
    pub fn signal(&self, sig: i32) {
        if self.status.is_none() {
            // SAFETY: kill(2) has no memory-safety preconditions.
            unsafe {
                libc::kill(self.pid(), sig);
            }
        }
    }

    /// Signals the child's process group (the child is its group's leader).
    pub fn signal_group(&self, sig: i32) {
        // SAFETY: kill(2) has no memory-safety preconditions; a group that is
        // already gone gives ESRCH, which is fine to ignore.
        unsafe {
            libc::kill(-self.pid(), sig);
        }
    }

    /// Waits up to `timeout` for the child to exit.
    pub fn wait_for(&mut self, timeout: Duration) -> Option<ExitStatus> {
        self.wait_for_polling(timeout, Duration::from_millis(2))
    }

    pub(super) fn wait_for_polling(
        &mut self,
        timeout: Duration,
        poll: Duration,
    ) -> Option<ExitStatus> {
        let until = Instant::now() + timeout;
        loop {
            if let Some(s) = self.poll() {
                return Some(s);
            }
            if Instant::now() >= until {
                return None;
            }
            std::thread::sleep(poll);
        }
    }

    /// SIGTERM, `grace`, SIGKILL; then sweeps the group of helpers left behind.
    pub fn stop(&mut self, grace: Duration) -> ExitStatus {
        if self.poll().is_none() {
            self.signal_group(libc::SIGTERM);
            if self.wait_for(grace).is_none() {
                self.signal_group(libc::SIGKILL);
            }
        }
        self.reap()
    }

    /// SIGKILL to the group at once, then reap.
    pub fn kill(&mut self) -> ExitStatus {
        if self.poll().is_none() {
            self.signal_group(libc::SIGKILL);
        }
        self.reap()
    }

    /// Waits for the child and ends whatever is left in its group.
    pub fn reap(&mut self) -> ExitStatus {
        let s = match self.status {
            Some(s) => s,
            None => {
                let s = self
                    .child
                    .wait()
                    .unwrap_or_else(|_| ExitStatus::from_raw(libc::SIGKILL));
                self.status = Some(s);
                s
            }
        };
        self.signal_group(libc::SIGKILL);
        s
    }
}

impl Drop for GroupChild {
    fn drop(&mut self) {
        if self.status.is_none() {
            self.kill();
        }
    }
}
