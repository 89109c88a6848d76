//! Cleaning up after processes that died without releasing their
//! shared memory.
//!
//! iceoryx2 notices a dead process only when someone scans the node list,
//! so a node that starts into an existing domain first removes the stale
//! resources of dead nodes ([`cleanup_dead_nodes`]); and once a study is
//! over (or before a resumed study reuses its id), whatever files are left
//! under the study's prefix can be swept ([`sweep_study_files`]).

use std::path::Path;

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeBuilder, NodeState, NodeView};
use iceoryx2::prelude::CallbackProgression;
use iceoryx2::prelude::NodeName;
use iceoryx2::service::Service;

use crate::{MessageError, domain_prefix, ipc_error};

/// Node ids of the dead and the alive nodes of a domain.
#[derive(Debug, Default, Clone)]
pub struct NodeCensus {
    /// Nodes whose process is gone.
    pub dead: Vec<u128>,
    /// Nodes whose process runs.
    pub alive: Vec<u128>,
}

/// Creates this process's node `name` in a study's domain, closes the
/// domain's one world-writable segment to other users
/// ([`crate::root::restrict_global_segments`]), then cleans up what crashed
/// processes left there, before any service is opened.
pub fn join_study<S: Service>(config: &Config, name: &str) -> Result<Node<S>, MessageError> {
    let node_name = NodeName::new(name).map_err(|e| ipc_error("node", "naming", e))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(config)
        .create::<S>()
        .map_err(|e| ipc_error("node", "creating", e))?;
    crate::root::restrict_global_segments(&config.global.prefix.to_string())?;
    cleanup_dead_nodes::<S>(config)?;
    Ok(node)
}

/// Lists the nodes of a domain, removing the stale resources of every dead
/// one. Returns the census taken before the cleanup.
pub fn cleanup_dead_nodes<S: Service>(config: &Config) -> Result<NodeCensus, MessageError> {
    let mut census = NodeCensus::default();
    let mut dead = Vec::new();
    Node::<S>::list(config, |state| {
        match state {
            NodeState::Alive(view) => census.alive.push(view.id().value()),
            NodeState::Dead(view) => {
                census.dead.push(view.id().value());
                dead.push(view);
            }
            // Inaccessible/undefined nodes are neither ours to clean nor
            // proof of life; leave them alone.
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| ipc_error("node list", "listing nodes", e))?;
    for view in dead {
        // Another process may be cleaning the same node right now; that is
        // not a failure of ours.
        let _ = view.try_remove_stale_resources();
    }
    Ok(census)
}

/// Where iceoryx2 keeps its non-shared-memory files (node and service
/// descriptions).
fn root_dir(config: &Config) -> std::path::PathBuf {
    std::path::PathBuf::from(config.global.root_path().to_string())
}

/// Removes every file of the study's domain from `/dev/shm` and from the
/// iceoryx2 root directory. Call only when no process of the study runs
/// (after it ended, or before a resume reuses the id). Returns the number of
/// files removed.
pub fn sweep_study_files(study_id: &str) -> Result<usize, MessageError> {
    let prefix = domain_prefix(study_id)?;
    let config = crate::domain_config(study_id)?;
    let mut removed = sweep_dir(Path::new("/dev/shm"), &prefix, false)?;
    let root = root_dir(&config);
    if root.is_dir() {
        removed += sweep_dir(&root, &prefix, true)?;
    }
    Ok(removed)
}

fn sweep_dir(dir: &Path, prefix: &str, recurse: bool) -> Result<usize, MessageError> {
    let io = |path: &Path, source| MessageError::Io {
        path: path.display().to_string(),
        source,
    };
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(io(dir, e)),
    };
    let mut removed = 0;
    for entry in entries {
        let entry = entry.map_err(|e| io(dir, e))?;
        let path = entry.path();
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let file_type = entry.file_type().map_err(|e| io(&path, e))?;
        if file_type.is_dir() {
            if recurse {
                removed += sweep_dir(&path, prefix, true)?;
            }
        } else if name.starts_with(prefix) {
            match std::fs::remove_file(&path) {
                Ok(()) => removed += 1,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(io(&path, e)),
            }
        }
    }
    Ok(removed)
}

/// Removes what an ended study left behind (dead nodes' resources, then
/// every file of its domain), refusing while any node of the study still
/// runs. Returns the number of files removed. `railopt study` calls it after
/// a study and before a resume; `railopt clean` offers it to scripts.
pub fn sweep_ended_study<S: Service>(study_id: &str) -> Result<usize, MessageError> {
    let config = crate::domain_config(study_id)?;
    let census = cleanup_dead_nodes::<S>(&config)?;
    if !census.alive.is_empty() {
        return Err(MessageError::StillRunning {
            study: study_id.to_owned(),
            alive: census.alive.len(),
        });
    }
    sweep_study_files(study_id)
}

/// Counts the files of the study's domain still present in `/dev/shm`.
pub fn count_shm_files(study_id: &str) -> Result<usize, MessageError> {
    let prefix = domain_prefix(study_id)?;
    let entries = match std::fs::read_dir("/dev/shm") {
        Ok(entries) => entries,
        Err(_) => return Ok(0),
    };
    Ok(entries
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .count())
}
