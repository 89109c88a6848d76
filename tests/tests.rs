//! Cross-crate tests of the node set: the whole pipeline in one process
//! (nodes as threads, each test in its own iceoryx2 domain), the real
//! binaries as separate processes, and a running study seen from outside.

mod common;
mod dispatch;
mod pipeline;
mod process;
mod watch;
