//! The goal of a study's quality characteristic: which way its
//! signal-to-noise ratio counts (smaller, larger or nominal is better).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// The goal of a robust design's quality characteristic: which way its
/// signal-to-noise ratio counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Goal {
    /// Smaller is better (the ride index W).
    #[default]
    Smaller,
    /// Larger is better.
    Larger,
    /// On target: small variance relative to the mean.
    Nominal,
}

impl FromStr for Goal {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "smaller" => Ok(Goal::Smaller),
            "larger" => Ok(Goal::Larger),
            "nominal" => Ok(Goal::Nominal),
            other => Err(format!(
                "unknown goal '{other}' (expected smaller, larger or nominal)"
            )),
        }
    }
}

impl fmt::Display for Goal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Goal::Smaller => "smaller",
            Goal::Larger => "larger",
            Goal::Nominal => "nominal",
        })
    }
}
