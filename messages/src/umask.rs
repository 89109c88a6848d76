//! The process's file-creation mask, which iceoryx2 changes for a moment.
//!
//! Creating a listener binds a Unix datagram socket, and iceoryx2 0.10 sets
//! the process-wide umask to the complement of the socket's permission
//! (`0177`) around the bind, restoring the previous mask afterwards. Two
//! threads binding at once can restore each other's temporary mask and
//! leave `0177` in force for good; and any thread that creates a directory
//! or starts a process in the meantime gets it: a directory without its
//! owner's `x`, a child that cannot use the folders it makes. Root never
//! notices (permission bits do not bind it); every other user does.
//!
//! So every listener railopt creates is created under one lock
//! ([`hold`]), the few places that create folders in a process whose other
//! threads may be creating listeners (nodes run as threads in the tests)
//! take the lock too, and every railopt binary starts with
//! [`keep_owner_access`], so that a mask inherited from such a moment
//! cannot lock it out of its own files.

use std::sync::{Mutex, MutexGuard, PoisonError};

use rustix::fs::Mode;

static MASK: Mutex<()> = Mutex::new(());

/// Holds the process's umask steady until the guard is dropped: no
/// listener of railopt's is created meanwhile.
pub fn hold() -> MutexGuard<'static, ()> {
    MASK.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Clears the owner's bits from the process's umask, leaving the group's
/// and others' as they were: the owner can always read, write and enter
/// what the process creates. Returns the mask now in force.
pub fn keep_owner_access() -> u32 {
    let _steady = hold();
    // umask(2) cannot be read without being set: set, then correct.
    let previous = rustix::process::umask(Mode::from_raw_mode(0o077));
    let kept = previous & !Mode::RWXU;
    rustix::process::umask(kept);
    kept.as_raw_mode()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_owner_bits_are_cleared_and_the_rest_kept() {
        let _steady = hold();
        let before = rustix::process::umask(Mode::from_raw_mode(0o177));
        drop(_steady);
        assert_eq!(keep_owner_access(), 0o077);
        let _steady = hold();
        rustix::process::umask(Mode::from_raw_mode(0o022));
        drop(_steady);
        assert_eq!(keep_owner_access(), 0o022);
        let _steady = hold();
        rustix::process::umask(before);
    }
}
