//! The `railopt` front-door CLI and the study launcher.
//!
//! The science lives in the node crates; this crate parses command lines,
//! reads and writes files, and starts and supervises the node processes.

pub mod cmd;
pub mod host;
pub mod launcher;
pub mod tls;
