//! A worker that ends with the process that started it.
//!
//! `railopt host` starts its workers in a domain of its own that nothing
//! else scans. Killed outright (SIGKILL, the OOM killer), the host leaves
//! its relay's iceoryx2 ports behind, and to a waiting worker those still
//! look connected: the worker would wait for jobs forever.
//!
//! The kernel's parent-death signal (`prctl(PR_SET_PDEATHSIG)`) is used
//! rather than a worker watching the relay's node: it is delivered the
//! moment the parent dies, whatever the worker is doing (waiting, or deep
//! in a job that never looks at its ports), and needs no polling or
//! liveness scan of a dead node's leftovers, which would only notice the
//! death at the next scan and only while the worker is idle. SIGTERM is
//! the signal, so the worker stops as on any other request to stop: it
//! leaves its own ports cleanly and an external model's guard ends the
//! model. The signal follows the parent *thread* that started the worker,
//! so the host starts its workers on the thread that lives as long as it.

use crate::WorkerError;

/// Makes this process receive SIGTERM when its parent dies, and fails if
/// the parent `parent_pid` has died already (before the request took hold,
/// the process was handed to another parent).
#[cfg(target_os = "linux")]
pub fn exit_with_parent(parent_pid: u32) -> Result<(), WorkerError> {
    use rustix::process::{Pid, Signal, getppid, set_parent_process_death_signal};

    set_parent_process_death_signal(Some(Signal::TERM)).map_err(|error| {
        WorkerError::Parent(format!("asking for the parent-death signal: {error}"))
    })?;
    if u32::try_from(Pid::as_raw(getppid())).ok() != Some(parent_pid) {
        return Err(WorkerError::Parent(format!(
            "the process {parent_pid} that started this worker is gone"
        )));
    }
    Ok(())
}

/// Only Linux has a parent-death signal; elsewhere a worker cannot promise
/// to end with its parent, and says so rather than outlive it silently.
#[cfg(not(target_os = "linux"))]
pub fn exit_with_parent(parent_pid: u32) -> Result<(), WorkerError> {
    Err(WorkerError::Parent(format!(
        "ending with the parent process {parent_pid} needs Linux"
    )))
}
