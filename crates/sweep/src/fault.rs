//! Fault injection for the crash tests: with `GEARSIM_FAULT=<point>` (or `<point>:<n>`) in the
//! environment, the process aborts, as a SIGKILL would stop it, the first (or n-th) time it
//! reaches [`point`] `<point>`. The points sit between the steps of the writer, the journal
//! recovery and the compaction whose order makes them crash-safe; without the variable a point
//! costs one relaxed atomic load.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

fn wanted() -> &'static Option<(String, u64)> {
    static WANTED: OnceLock<Option<(String, u64)>> = OnceLock::new();
    WANTED.get_or_init(|| {
        let v = std::env::var("GEARSIM_FAULT").ok()?;
        let (p, n) = match v.split_once(':') {
            Some((p, n)) => (p.to_string(), n.parse().unwrap_or(1)),
            None => (v, 1),
        };
        Some((p, n.max(1)))
    })
}

/// Aborts the process here if `GEARSIM_FAULT` names this point (and this is its n-th hit).
pub fn point(name: &str) {
    static HITS: AtomicU64 = AtomicU64::new(0);
    if let Some((p, n)) = wanted()
        && p == name
        && HITS.fetch_add(1, Ordering::Relaxed) + 1 == *n
    {
        eprintln!("gearsim: GEARSIM_FAULT: aborting at `{name}` (hit {n})");
        std::process::abort();
    }
}

/// Waits here for `ms` milliseconds if `GEARSIM_PAUSE=<point>:<ms>` names this point: tests use
/// it to change a file while a command is between two reads of it.
pub fn pause(name: &str) {
    static WANTED: OnceLock<Option<(String, u64)>> = OnceLock::new();
    let w = WANTED.get_or_init(|| {
        let v = std::env::var("GEARSIM_PAUSE").ok()?;
        let (p, ms) = v.split_once(':')?;
        Some((p.to_string(), ms.parse().ok()?))
    });
    if let Some((p, ms)) = w
        && p == name
    {
        std::thread::sleep(std::time::Duration::from_millis(*ms));
    }
}
