//! Cross-crate tests of the node set: the whole pipeline in one process
//! (nodes as threads, each test in its own iceoryx2 domain), the real
//! binaries as separate processes, hosts of a cluster in user and mount namespaces
//! of their own, a running study seen from outside and the HTML report in
//! a browser.

mod architecture;
mod browser;
mod closed_form;
mod cluster;
mod common;
mod decoders;
mod default_outputs;
mod dispatch;
mod examples;
mod external;
mod montecarlo;
mod pipeline;
mod process;
mod watch;
