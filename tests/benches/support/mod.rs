//! What the benchmarks share: plans of no-op jobs and a stand-in for the
//! study's consumers.

use iceoryx2::prelude::ipc;
use railopt_messages::{self as msg};
use railopt_planner::{FixedPlan, PlannedJob};

/// `n` jobs of the default case, for runs whose workers do not simulate.
pub fn default_cases(n: u64) -> FixedPlan {
    FixedPlan {
        first: (0..n)
            .map(|id| PlannedJob {
                id,
                stage: serde_json::Value::Null,
                factors: Default::default(),
                case: Default::default(),
            })
            .collect(),
        second: Vec::new(),
    }
}

/// Stands in for fitter + analyzer: counts accepted results, then completes.
/// Returns the time from the first to the last accepted result, which
/// leaves out start-up (nodes meeting, first request retried at the idle
/// tick) and shutdown.
pub fn count_and_complete(config: &iceoryx2::config::Config, n: usize) -> std::time::Duration {
    use iceoryx2::node::NodeBuilder;
    use railopt_messages::Completion;
    let node = NodeBuilder::new()
        .config(config)
        .create::<ipc::Service>()
        .expect("node");
    let msg::Inbox {
        subscriber: sub,
        listener,
    } = msg::inbox(&node, &msg::ACCEPTED_TOPIC).expect("accepted");
    msg::announce_consumer(&node).expect("announce");
    let complete = msg::blocking_publisher(
        &msg::open_pubsub(&node, &msg::COMPLETE_TOPIC).expect("complete"),
        msg::COMPLETE,
    )
    .expect("publisher");
    let notifier = msg::open_event(&node, msg::COMPLETE)
        .expect("event")
        .notifier_builder()
        .create()
        .expect("notifier");
    let mut seen = 0;
    let mut first = None;
    while seen < n {
        listener
            .timed_wait(|_| {}, msg::IDLE_CHECK_INTERVAL)
            .expect("wait");
        while let Some(_sample) = sub.receive().expect("receive") {
            first.get_or_insert_with(std::time::Instant::now);
            seen += 1;
        }
    }
    let steady = first.map(|t| t.elapsed()).unwrap_or_default();
    complete
        .send_copy(Completion {
            ok: 1,
            reserved: 0,
            message: Default::default(),
        })
        .expect("send");
    notifier.notify().expect("notify");
    steady
}
