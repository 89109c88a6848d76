//! Where this user's iceoryx2 files live, and who may read them.
//!
//! iceoryx2 keeps its node and service descriptions under one root
//! directory, `/tmp/iceoryx2` by default: shared by every user of the
//! machine and created `0750` by whoever comes first, so after one user ran
//! a study a second user's nodes cannot start. railopt gives every user a
//! root of their own, [`private_root`] (`/dev/shm/railopt-<uid>/`, mode
//! `0700`), and makes the one shared-memory file iceoryx2 creates for
//! everyone (a domain's `…global_mgmt` segment, `0666`) its owner's only.
//!
//! The root sits on `/dev/shm` rather than `/tmp` so that everything
//! iceoryx2 keeps for a study lies on one tmpfs: a private `/dev/shm` (a
//! container, a mount namespace) then separates all of it at once, and a
//! reboot clears it together with the shared memory it describes. The path
//! depends on the user id alone, not on the environment
//! (`$XDG_RUNTIME_DIR` is unset under batch schedulers and `cron`), so
//! every process of one user finds the same root.

use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

use crate::MessageError;

/// The directory the private roots sit in.
pub const ROOT_PARENT: &str = "/dev/shm";

/// Where shared-memory files appear (`shm_open` names).
pub const SHM_DIR: &str = "/dev/shm";

/// The suffix of the per-domain segment iceoryx2 creates world-writable.
const GLOBAL_MGMT_SUFFIX: &str = ".global_mgmt";

/// This user's iceoryx2 root: `/dev/shm/railopt-<uid>/`.
pub fn private_root() -> PathBuf {
    let uid = rustix::process::getuid().as_raw();
    Path::new(ROOT_PARENT).join(format!("railopt-{uid}"))
}

/// Creates [`private_root`] (mode `0700`) if it is missing and checks that
/// it is a directory of this user's that nobody else can enter; a root
/// another user made (or a symbolic link in its place) is refused, since
/// whoever owns it could read or forge the study's service descriptions.
/// Returns its path.
pub fn ensure_private_root() -> Result<PathBuf, MessageError> {
    let root = private_root();
    let refuse = |reason: String| MessageError::PrivateRoot {
        path: root.display().to_string(),
        reason,
    };
    match std::fs::DirBuilder::new().mode(0o700).create(&root) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(refuse(format!("it cannot be created: {e}"))),
    }
    let meta = std::fs::symlink_metadata(&root)
        .map_err(|e| refuse(format!("it cannot be inspected: {e}")))?;
    if !meta.file_type().is_dir() {
        return Err(refuse("it exists and is not a directory".to_owned()));
    }
    let uid = rustix::process::getuid().as_raw();
    if meta.uid() != uid {
        return Err(refuse(format!(
            "it belongs to user {} and not to this user ({uid}); remove it or ask its owner to",
            meta.uid()
        )));
    }
    if meta.mode() & 0o077 != 0 {
        std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o700))
            .map_err(|e| refuse(format!("it cannot be made private: {e}")))?;
    }
    Ok(root)
}

/// Makes the domain's `…global_mgmt` segments (created `0666` by iceoryx2)
/// readable and writable by their owner only. Files of other users are left
/// alone. Returns how many were changed.
pub fn restrict_global_segments(prefix: &str) -> Result<usize, MessageError> {
    let io = |path: &Path, source| MessageError::Io {
        path: path.display().to_string(),
        source,
    };
    let dir = Path::new(SHM_DIR);
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(io(dir, e)),
    };
    let uid = rustix::process::getuid().as_raw();
    let mut changed = 0;
    for entry in entries.filter_map(Result::ok) {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if !(name.starts_with(prefix) && name.ends_with(GLOBAL_MGMT_SUFFIX)) {
            continue;
        }
        let path = entry.path();
        let Ok(meta) = std::fs::symlink_metadata(&path) else {
            // Swept by another process meanwhile.
            continue;
        };
        if meta.uid() == uid && meta.file_type().is_file() && meta.mode() & 0o077 != 0 {
            match std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)) {
                Ok(()) => changed += 1,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(io(&path, e)),
            }
        }
    }
    Ok(changed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_private_root_is_this_users_and_closed_to_others() {
        let root = ensure_private_root().expect("the root is ready");
        assert_eq!(root, private_root());
        let meta = std::fs::metadata(&root).expect("it exists");
        assert_eq!(meta.uid(), rustix::process::getuid().as_raw());
        assert_eq!(meta.mode() & 0o777, 0o700);
        assert!(
            root.ends_with(format!("railopt-{}", rustix::process::getuid().as_raw())),
            "{}",
            root.display()
        );
    }
}
