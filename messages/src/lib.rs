//! Wire types, service names and QoS limits shared by every railopt process.
//!
//! Every process of a study talks over iceoryx2 shared-memory services under
//! the study's own *domain* (the iceoryx2 config prefix built from the study
//! id by [`domain_config`]), so two studies on one machine never meet.
//!
//! Data flow (pull model; one dispatcher, any number of workers):
//!
//! ```text
//!  worker ──work (req: WorkRequest)──▶ planner ──(resp: WorkReply)──▶ worker
//!  worker ──results (JobResult)──────▶ planner ──accepted (JobResult)──▶ fitter, analyzer
//!  fitter ──model (ModelWire)────────▶ analyzer ──decision (DecisionWire)──▶ planner
//!  analyzer ──complete (Completion)──▶ planner ──status (StudyStatus)──▶ everyone
//! ```
//!
//! Every data service has a companion event service of the same name whose
//! notifier the sender fires after each send, so receivers sleep in a
//! `WaitSet` instead of polling; every node waits the same way
//! ([`node_loop`]). Two exceptions save wake-ups: a worker's
//! result is announced by the `work` event of the request it sends right
//! after, and `accepted` results are announced per batch.
//!
//! The cross-process type check of iceoryx2 compares only the type name,
//! size and alignment, so every wire type carries a schema version in its
//! `type_name` (`railopt/<Type>/vN`): a peer built with another schema
//! version fails to open the service with [`MessageError::SchemaMismatch`].
//! The layout behind each type name is frozen by `tests/layout.rs`, so a
//! changed layout cannot keep its name; outside tools (iceoryx2's `iox2`,
//! its Python and C++ bindings) reach a study through the config file of
//! [`write_domain_config`].

#![warn(missing_docs)]

pub mod cleanup;
pub mod cluster;
pub mod convert;
pub mod log;
pub mod node_loop;
pub mod qos;
pub mod root;
pub mod services;
pub mod umask;
pub mod wire;

pub use cleanup::{cleanup_dead_nodes, join_study, sweep_ended_study, sweep_study_files};
pub use node_loop::{LoopEnd, NodeWaitSet, Waiter, Wake, run_node_loop};
pub use qos::*;
pub use services::*;
pub use wire::*;

use std::path::{Path, PathBuf};

use iceoryx2::config::Config;
use iceoryx2::prelude::FileName;
use iceoryx2_bb_container::semantic_string::SemanticString;

/// Errors of the messaging layer.
#[derive(Debug, thiserror::Error)]
pub enum MessageError {
    /// A study id that cannot name a domain.
    #[error("invalid study id `{id}`: {reason}")]
    InvalidStudyId {
        /// The offending id.
        id: String,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// The service exists with another payload type: the peer speaks another
    /// schema version (or another program entirely).
    #[error(
        "cannot connect to service `{service}`: the running study uses an incompatible message schema \
         (this process speaks `{expected}`); all nodes of a study must be built from the same \
         railopt version"
    )]
    SchemaMismatch {
        /// Service name.
        service: &'static str,
        /// The type name this process expects.
        expected: &'static str,
    },
    /// Any other failure of an iceoryx2 call.
    #[error("{what} failed on service `{service}`: {detail}")]
    Ipc {
        /// The service concerned.
        service: &'static str,
        /// The operation that failed.
        what: &'static str,
        /// iceoryx2's error, as text.
        detail: String,
    },
    /// A value does not fit a fixed-capacity wire field.
    #[error("`{field}` does not fit the wire format: {reason}")]
    Capacity {
        /// The field.
        field: &'static str,
        /// Why.
        reason: String,
    },
    /// A study's files were to be swept while some of its nodes run.
    #[error("study {study} is still running ({alive} live nodes); stop it first")]
    StillRunning {
        /// The study id.
        study: String,
        /// Its live nodes.
        alive: usize,
    },
    /// A cluster message that is not one: unparsable, beyond a limit, or
    /// with a field that does not fit.
    #[error("malformed cluster message: {reason}")]
    ClusterMessage {
        /// What is wrong with it.
        reason: String,
    },
    /// A cluster message larger than either side accepts.
    #[error("cluster message of {bytes} bytes; at most {limit} are accepted")]
    ClusterTooLarge {
        /// Its size.
        bytes: usize,
        /// The limit.
        limit: usize,
    },
    /// A cluster peer speaking another schema version.
    #[error(
        "the peer speaks cluster message schema v{theirs}, this process v{ours}; \
         every host of a study must run the same railopt version"
    )]
    ClusterSchema {
        /// The peer's version.
        theirs: u32,
        /// Ours.
        ours: u32,
    },
    /// This user's iceoryx2 root cannot be used safely.
    #[error("the iceoryx2 root `{path}` cannot be used: {reason}")]
    PrivateRoot {
        /// The directory.
        path: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A file-system failure on a file of the domain.
    #[error("`{path}`: {source}")]
    Io {
        /// The file or directory.
        path: String,
        /// The error.
        source: std::io::Error,
    },
}

/// Longest accepted study id.
pub const MAX_STUDY_ID_LEN: usize = 32;

/// Prefix of every file a railopt domain creates (followed by the study id and `_`).
pub const DOMAIN_PREFIX: &str = "railopt_";

/// Checks a study id: 1 to [`MAX_STUDY_ID_LEN`] ASCII letters, digits or `-`.
/// The id becomes part of file names in /dev/shm, so nothing else is allowed.
pub fn check_study_id(id: &str) -> Result<&str, MessageError> {
    let fail = |reason| {
        Err(MessageError::InvalidStudyId {
            id: id.to_owned(),
            reason,
        })
    };
    if id.is_empty() {
        return fail("it is empty");
    }
    if id.len() > MAX_STUDY_ID_LEN {
        return fail("it is longer than 32 characters");
    }
    if !id.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-') {
        return fail("only ASCII letters, digits and `-` are allowed");
    }
    Ok(id)
}

/// The iceoryx2 file prefix of a study's domain: `railopt_<id>_`.
pub fn domain_prefix(study_id: &str) -> Result<String, MessageError> {
    Ok(format!("{DOMAIN_PREFIX}{}_", check_study_id(study_id)?))
}

/// The iceoryx2 config of a study's domain: the default config with
/// `global.prefix` set to [`domain_prefix`], so every service, node and
/// shared-memory file of the study is separate from every other study, and
/// the root directory set to this user's private one
/// ([`root::ensure_private_root`], created here if it is missing), so that
/// no other user's files stand in the way or can be read.
pub fn domain_config(study_id: &str) -> Result<Config, MessageError> {
    let prefix = domain_prefix(study_id)?;
    let mut config = Config::default();
    let root = root::ensure_private_root()?;
    // iceoryx2 joins names to the root as text: keep the trailing slash its
    // own default has.
    let root_text = format!("{}/", root.display());
    let root_path = iceoryx2::prelude::Path::new(root_text.as_bytes()).map_err(|e| {
        MessageError::PrivateRoot {
            path: root_text.clone(),
            reason: format!("iceoryx2 does not take it as a path: {e:?}"),
        }
    })?;
    config.global.set_root_path(&root_path);
    config.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|e| MessageError::InvalidStudyId {
            id: study_id.to_owned(),
            reason: if matches!(
                e,
                iceoryx2::prelude::SemanticStringError::ExceedsMaximumLength
            ) {
                "the file prefix would be too long"
            } else {
                "it does not make a valid file name"
            },
        })?;
    Ok(config)
}

/// Where a study's output folder keeps its domain config, relative to the
/// folder: iceoryx2 looks for `config/iceoryx2.toml` under the working
/// directory before any other config file, and its `iox2` tools take no
/// config argument, so `cd OUT && iox2 service list` sees the study.
pub const DOMAIN_CONFIG_FILE: &str = "config/iceoryx2.toml";

/// [`domain_config`] as the text of an iceoryx2 config file, so that tools
/// outside railopt (the `iox2` CLI, the Python and C++ bindings) can join
/// the study's domain.
pub fn domain_config_toml(study_id: &str) -> Result<String, MessageError> {
    toml::to_string(&domain_config(study_id)?).map_err(|e| MessageError::Ipc {
        service: "config",
        what: "writing the domain config as TOML",
        detail: e.to_string(),
    })
}

/// Writes [`domain_config_toml`] to [`DOMAIN_CONFIG_FILE`] under `out` and
/// returns its path. Written to a temporary file and renamed, so a tool
/// never reads half a config.
pub fn write_domain_config(study_id: &str, out: &Path) -> Result<PathBuf, MessageError> {
    let text = domain_config_toml(study_id)?;
    let path = out.join(DOMAIN_CONFIG_FILE);
    let io = |path: &Path| {
        let path = path.display().to_string();
        move |source| MessageError::Io { path, source }
    };
    if let Some(dir) = path.parent() {
        let _steady = umask::hold();
        std::fs::create_dir_all(dir).map_err(io(dir))?;
    }
    let partial = path.with_extension("toml.partial");
    std::fs::write(&partial, text).map_err(io(&partial))?;
    std::fs::rename(&partial, &path).map_err(io(&path))?;
    Ok(path)
}

/// A `map_err` adapter: `.map_err(fail(SERVICE, "sending"))`.
pub fn fail<E: std::fmt::Debug>(
    service: &'static str,
    what: &'static str,
) -> impl FnOnce(E) -> MessageError {
    move |error| ipc_error(service, what, error)
}

/// Builds an [`MessageError::Ipc`] from any iceoryx2 error.
pub fn ipc_error(
    service: &'static str,
    what: &'static str,
    error: impl std::fmt::Debug,
) -> MessageError {
    MessageError::Ipc {
        service,
        what,
        detail: format!("{error:?}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn study_ids_are_checked() {
        assert!(check_study_id("abc-123").is_ok());
        assert!(check_study_id("").is_err());
        assert!(check_study_id("a/b").is_err());
        assert!(check_study_id("a_b").is_err());
        assert!(check_study_id(&"x".repeat(33)).is_err());
        assert!(check_study_id(&"x".repeat(32)).is_ok());
    }

    #[test]
    fn the_written_domain_config_is_the_domain_config() {
        let dir = std::env::temp_dir().join(format!("railopt-config-{}", std::process::id()));
        let path = write_domain_config("s1", &dir).expect("written");
        assert_eq!(path, dir.join(DOMAIN_CONFIG_FILE));
        let file = iceoryx2::prelude::FilePath::new(path.to_string_lossy().as_bytes())
            .expect("a valid path");
        let read = Config::from_file(&file).expect("iceoryx2 reads it");
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(read, domain_config("s1").expect("valid id"));
        assert_ne!(read, Config::default(), "the prefix is in the file");
    }

    #[test]
    fn domain_config_sets_the_prefix() {
        let config = domain_config("s1").expect("valid id");
        assert_eq!(config.global.prefix.as_bytes(), b"railopt_s1_");
        assert!(domain_config("bad id").is_err());
    }
}
