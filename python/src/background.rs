//! Long work off the interpreter: the solver or a sweep runs on a thread of its own while the
//! calling thread waits with the GIL released, so other Python threads run meanwhile.
//!
//! The caller's thread keeps two duties that need the interpreter: it answers Ctrl-C (Python
//! runs signal handlers only on the main thread, and only when asked, between waits of
//! [`POLL`]: the work is told to stop through its flag and the `KeyboardInterrupt` is raised
//! once it has), and it passes the work's progress messages to Python callbacks. A result
//! wakes it at once, so a short call waits no poll interval.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError, Sender};
use std::time::Duration;

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

/// How often the waiting thread looks for Ctrl-C.
pub const POLL: Duration = Duration::from_millis(50);

/// What the work sends the waiting thread.
enum Msg<M, T> {
    /// A progress message for `on_message`.
    Progress(M),
    /// The work's result: the last message.
    Done(T),
}

/// A sender of the work's progress messages.
pub struct Messages<M, T>(Sender<Msg<M, T>>);

impl<M, T> Messages<M, T> {
    /// Sends `m` to the waiting thread (lost if that thread has stopped listening).
    pub fn send(&self, m: M) {
        let _ = self.0.send(Msg::Progress(m));
    }
}

/// Runs `work` on a new thread with the GIL released and returns its result. `on_message`
/// receives its progress messages on the calling thread, attached to the interpreter. On
/// Ctrl-C, or an error of `on_message`, `stop` is set, the work is left to end (it must
/// watch `stop`), and the Python error is raised instead of its result.
pub fn run<T, M>(
    py: Python<'_>,
    stop: &AtomicBool,
    work: impl FnOnce(Messages<M, T>) -> T + Send,
    mut on_message: impl FnMut(Python<'_>, M) -> PyResult<()>,
) -> PyResult<T>
where
    T: Send,
    M: Send,
{
    let (tx, mut rx) = mpsc::channel::<Msg<M, T>>();
    std::thread::scope(|s| {
        let done = tx.clone();
        s.spawn(move || {
            let result = work(Messages(tx));
            let _ = done.send(Msg::Done(result));
        });
        let mut raised: Option<PyErr> = None;
        loop {
            // The receiver is not `Sync`: it moves into the detached closure and back.
            let (got, back) = py.detach(move || (rx.recv_timeout(POLL), rx));
            rx = back;
            let failed = match got {
                Ok(Msg::Done(result)) => return raised.map_or(Ok(result), Err),
                Ok(Msg::Progress(m)) if raised.is_none() => on_message(py, m).err(),
                Ok(Msg::Progress(_)) => None,
                Err(RecvTimeoutError::Timeout) if raised.is_none() => py.check_signals().err(),
                Err(RecvTimeoutError::Timeout) => None,
                // The scope re-raises the worker's panic when it joins.
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(PyRuntimeError::new_err(
                        "the worker thread ended without a result",
                    ));
                }
            };
            if let Some(e) = failed {
                stop.store(true, Ordering::Relaxed);
                raised = Some(e);
            }
        }
    })
}
