//! Long work off the interpreter: the solver or a sweep runs on a thread of its own while the
//! calling thread waits with the GIL released, so other Python threads run meanwhile.
//!
//! A single case needs no thread of its own: it runs on the caller's thread with the GIL
//! released, and its cancel poll ([`Interrupt`]) looks for Ctrl-C every [`POLL`].
//!
//! The caller's thread keeps two duties that need the interpreter: it answers Ctrl-C (Python
//! runs signal handlers only on the main thread, and only when asked, between waits of
//! [`POLL`]: the work is told to stop through its flag and the `KeyboardInterrupt` is raised
//! once it has), and it passes the work's progress messages to Python callbacks. A result
//! wakes it at once, so a short call waits no poll interval.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError, Sender};
use std::time::{Duration, Instant};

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

/// A cancel poll for work on the calling thread with the GIL released (the solver asks at
/// every output sample): every [`POLL`] it takes the GIL to run Python's signal handlers, and
/// answers `true` from the first `KeyboardInterrupt` (or other error a handler raised) on,
/// which [`Interrupt::raised`] then returns.
pub struct Interrupt {
    /// Polls since the clock was last read.
    calls: AtomicU32,
    /// When the handlers last ran.
    last: Mutex<Instant>,
    /// Set once a handler raised.
    stopped: AtomicBool,
    /// What it raised.
    error: Mutex<Option<PyErr>>,
}

impl Default for Interrupt {
    fn default() -> Self {
        Self {
            calls: AtomicU32::new(0),
            last: Mutex::new(Instant::now()),
            stopped: AtomicBool::new(false),
            error: Mutex::new(None),
        }
    }
}

impl Interrupt {
    /// Polls between reads of the clock: an output sample costs far more than one poll.
    const CALLS_PER_CLOCK: u32 = 256;

    /// Whether to stop; runs the signal handlers when [`POLL`] has passed.
    pub fn poll(&self) -> bool {
        if self.stopped.load(Ordering::Relaxed) {
            return true;
        }
        // One thread polls: a plain load and store count (a locked read-modify-write at every
        // output sample was a few percent of a short case).
        let calls = self.calls.load(Ordering::Relaxed);
        self.calls.store(calls.wrapping_add(1), Ordering::Relaxed);
        if !calls.is_multiple_of(Self::CALLS_PER_CLOCK) {
            return false;
        }
        let Ok(mut last) = self.last.lock() else { return false };
        if last.elapsed() < POLL {
            return false;
        }
        *last = Instant::now();
        if let Err(e) = Python::attach(|py| py.check_signals()) {
            if let Ok(mut slot) = self.error.lock() {
                *slot = Some(e);
            }
            self.stopped.store(true, Ordering::Relaxed);
        }
        self.stopped.load(Ordering::Relaxed)
    }

    /// The error a signal handler raised while polling, if any.
    pub fn raised(&self) -> PyResult<()> {
        match self.error.lock().ok().and_then(|mut e| e.take()) {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}
