//! SIGINT ends a node's loop as [`LoopEnd::Interrupted`]. A binary of its
//! own, because the signal reaches every thread of the process.

use core::ops::ControlFlow;
use core::time::Duration;

use iceoryx2::node::NodeBuilder;
use iceoryx2::prelude::ipc;
use railopt_messages::{self as msg, LoopEnd, MessageError, run_node_loop};

#[test]
fn sigint_ends_the_node_loop_as_interrupted() {
    let id = format!("m{}-signal", std::process::id());
    let config = msg::domain_config(&id).expect("domain");
    let mut calls = 0;
    let end = {
        let node = NodeBuilder::new()
            .config(&config)
            .create::<ipc::Service>()
            .expect("node");
        let listener = msg::listener(&node, "railopt/test-signal").expect("listener");
        msg::notifier(&node, "railopt/test-signal")
            .expect("notifier")
            .notify()
            .expect("notify");
        // The first wait has installed iceoryx2's signal handler, so the
        // signal is recorded, not fatal. The short tick only bounds how long
        // a signal handled by another thread takes to be seen.
        run_node_loop::<ipc::Service, (), MessageError>(
            &[&listener],
            Duration::from_millis(20),
            || {
                calls += 1;
                if calls == 1 {
                    let sent = std::process::Command::new("kill")
                        .args(["-INT", &std::process::id().to_string()])
                        .status()
                        .expect("kill runs");
                    assert!(sent.success());
                }
                // A loop that missed the signal stops here, and fails below.
                Ok(if calls > 100 {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                })
            },
        )
    };
    msg::sweep_study_files(&id).expect("sweep");
    assert_eq!(end.expect("loop"), LoopEnd::Interrupted);
    assert!(calls >= 1, "the loop ran the handler before the signal");
}
