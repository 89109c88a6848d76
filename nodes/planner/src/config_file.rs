//! Reading a study config from disk: the one place where a config file's
//! folder anchors the relative paths of an external model's command, so
//! `railopt study --config F`, `railopt doe --config F` and
//! `railopt node planner --config F` agree on which program runs.

use std::path::{Path, PathBuf};

use railopt_study::study::{StudyConfig, StudyError};

/// A config as read: its text, and the parsed config with the model's
/// paths anchored at the file's folder (made absolute).
#[derive(Debug, Clone)]
pub struct ConfigFile {
    /// The text as written.
    pub text: String,
    /// The parsed, anchored config (not yet checked).
    pub config: StudyConfig,
}

impl ConfigFile {
    /// The text to keep with a study's output (`study.toml`): the file as
    /// written, unless anchoring changed a path, in which case the anchored
    /// config, so that a resumed study (which reads that copy from another
    /// folder) runs the same program.
    pub fn text_to_keep(&self) -> Result<String, StudyError> {
        let as_written = StudyConfig::from_toml(&self.text)?;
        if as_written == self.config {
            return Ok(self.text.clone());
        }
        Ok(format!(
            "# The study's config with the external model's paths made absolute.\n{}",
            self.config.to_toml()?
        ))
    }
}

/// Reads `path`, or the embedded default study when `None`.
pub fn read_config(path: Option<&Path>) -> Result<ConfigFile, StudyError> {
    let Some(path) = path else {
        let text = StudyConfig::default_toml().to_owned();
        let config = StudyConfig::from_toml(&text)?;
        return Ok(ConfigFile { text, config });
    };
    let text = std::fs::read_to_string(path).map_err(|e| StudyError::Read {
        path: path.display().to_string(),
        reason: e.to_string(),
    })?;
    let folder = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent.to_owned(),
        _ => PathBuf::from("."),
    };
    let folder = std::path::absolute(&folder).unwrap_or(folder);
    let config = StudyConfig::from_toml(&text)?.anchored_at(&folder, Path::exists);
    Ok(ConfigFile { text, config })
}
