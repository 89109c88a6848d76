//! Service names and the one place where each service is opened with its
//! limits. Every node opens with `open_or_create` and identical QoS, so the
//! start order of the processes does not matter; a peer with another schema
//! version gets [`MessageError::SchemaMismatch`].

use core::fmt::Debug;

use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{BackpressureStrategy, EventId, ServiceName, ZeroCopySend};
use iceoryx2::service::Service;
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::builder::request_response::{
    RequestResponseOpenError, RequestResponseOpenOrCreateError,
};
use iceoryx2::service::port_factory::{
    event as event_factory, publish_subscribe, request_response,
};

use crate::qos::*;
use crate::wire::*;
use crate::{MessageError, ipc_error};

/// Work request-response: workers ask, the planner answers with one job.
pub const WORK: &str = "railopt/work";
/// Companion event of [`WORK`]: a worker fires it after sending a request.
pub const WORK_EVENT: &str = "railopt/work";
/// Event the planner fires at one worker's listener when it answered it.
pub const WORK_REPLY_EVENT: &str = "railopt/work-reply";
/// Results pub/sub: workers → planner.
pub const RESULTS: &str = "railopt/results";
/// Accepted results pub/sub: planner → fitter, analyzer (de-duplicated).
pub const ACCEPTED: &str = "railopt/accepted";
/// Fit task pub/sub: planner → fitter (history 1).
pub const FIT_TASK: &str = "railopt/fit-task";
/// Simulator pub/sub: planner → workers (history 1): which model runs the jobs.
pub const SIMULATOR: &str = "railopt/simulator";
/// Surrogate model pub/sub: fitter → analyzer.
pub const MODEL: &str = "railopt/model";
/// Decision pub/sub: analyzer → planner.
pub const DECISION: &str = "railopt/decision";
/// Completion pub/sub: analyzer → planner.
pub const COMPLETE: &str = "railopt/complete";
/// Study status pub/sub: planner → everyone.
pub const STATUS: &str = "railopt/status";

/// Limits of one publish-subscribe service.
#[derive(Debug, Clone, Copy)]
pub struct PubSubSpec {
    /// Service name.
    pub name: &'static str,
    /// Most publishers.
    pub max_publishers: usize,
    /// Most subscribers.
    pub max_subscribers: usize,
    /// Buffer per subscriber (per publisher connection).
    pub buffer: usize,
    /// Samples kept for late subscribers.
    pub history: usize,
    /// Whether a full buffer overwrites its oldest sample. Off wherever a
    /// lost sample is a lost result.
    pub safe_overflow: bool,
}

/// One publish-subscribe service: its limits and the one payload type it
/// carries, so that a node opens it by name alone and cannot pair it with
/// another type by mistake.
#[derive(Debug)]
pub struct Topic<T> {
    /// The service's name and limits.
    pub spec: PubSubSpec,
    payload: core::marker::PhantomData<fn() -> T>,
}

impl<T> Topic<T> {
    /// The service of `spec`, carrying `T`.
    pub const fn new(spec: PubSubSpec) -> Self {
        Self {
            spec,
            payload: core::marker::PhantomData,
        }
    }

    /// The same service declared with another payload: what a peer of
    /// another schema version does, for tests of the schema check.
    pub const fn with_payload<U>(&self) -> Topic<U> {
        Topic::new(self.spec)
    }
}

/// [`RESULTS`]: workers → planner; never drops.
pub const RESULTS_TOPIC: Topic<JobResult> = Topic::new(PubSubSpec {
    name: RESULTS,
    max_publishers: RESULTS_MAX_PUBLISHERS,
    max_subscribers: RESULTS_MAX_SUBSCRIBERS,
    buffer: RESULT_BUFFER,
    history: 0,
    safe_overflow: false,
});
/// [`ACCEPTED`]: planner → fitter, analyzer; never drops.
pub const ACCEPTED_TOPIC: Topic<JobResult> = Topic::new(PubSubSpec {
    name: ACCEPTED,
    max_publishers: ACCEPTED_MAX_PUBLISHERS,
    max_subscribers: ACCEPTED_MAX_SUBSCRIBERS,
    buffer: ACCEPTED_BUFFER,
    history: 0,
    safe_overflow: false,
});
/// [`FIT_TASK`]: planner → fitter, history 1 for a late fitter.
pub const FIT_TASK_TOPIC: Topic<FitTaskWire> = Topic::new(PubSubSpec {
    name: FIT_TASK,
    max_publishers: FIT_TASK_MAX_PUBLISHERS,
    max_subscribers: FIT_TASK_MAX_SUBSCRIBERS,
    buffer: FIT_TASK_BUFFER,
    history: FIT_TASK_HISTORY,
    safe_overflow: false,
});
/// [`SIMULATOR`]: planner → workers, history 1 for workers that join late.
pub const SIMULATOR_TOPIC: Topic<SimulatorWire> = Topic::new(PubSubSpec {
    name: SIMULATOR,
    max_publishers: SIMULATOR_MAX_PUBLISHERS,
    max_subscribers: SIMULATOR_MAX_SUBSCRIBERS,
    buffer: SIMULATOR_BUFFER,
    history: SIMULATOR_HISTORY,
    safe_overflow: false,
});
/// [`MODEL`]: fitter → analyzer, history 1 for late subscribers.
pub const MODEL_TOPIC: Topic<ModelWire> = Topic::new(PubSubSpec {
    name: MODEL,
    max_publishers: MODEL_MAX_PUBLISHERS,
    max_subscribers: MODEL_MAX_SUBSCRIBERS,
    buffer: MODEL_BUFFER,
    history: MODEL_HISTORY,
    safe_overflow: false,
});
/// [`DECISION`]: analyzer → planner.
pub const DECISION_TOPIC: Topic<DecisionWire> = Topic::new(PubSubSpec {
    name: DECISION,
    max_publishers: DECISION_MAX_PUBLISHERS,
    max_subscribers: DECISION_MAX_SUBSCRIBERS,
    buffer: DECISION_BUFFER,
    history: DECISION_HISTORY,
    safe_overflow: false,
});
/// [`COMPLETE`]: analyzer → planner.
pub const COMPLETE_TOPIC: Topic<Completion> = Topic::new(PubSubSpec {
    name: COMPLETE,
    max_publishers: COMPLETE_MAX_PUBLISHERS,
    max_subscribers: COMPLETE_MAX_SUBSCRIBERS,
    buffer: COMPLETE_BUFFER,
    history: COMPLETE_BUFFER,
    safe_overflow: false,
});
/// [`STATUS`]: planner → everyone; latest wins (safe overflow on).
pub const STATUS_TOPIC: Topic<StudyStatus> = Topic::new(PubSubSpec {
    name: STATUS,
    max_publishers: STATUS_MAX_PUBLISHERS,
    max_subscribers: STATUS_MAX_SUBSCRIBERS,
    buffer: STATUS_BUFFER,
    history: STATUS_HISTORY,
    safe_overflow: true,
});

/// Event ids used on the companion event services.
pub mod event_id {
    /// A data sample was sent.
    pub const SENT: usize = 1;
    /// A worker sent a work request.
    pub const REQUEST: usize = 2;
    /// A reply to a work request was sent.
    pub const REPLY: usize = 3;
    /// A consumer (fitter, analyzer) has subscribed to `accepted`.
    pub const CONSUMER_READY: usize = 4;
}

fn service_name(name: &'static str) -> Result<ServiceName, MessageError> {
    ServiceName::new(name).map_err(|e| ipc_error(name, "naming the service", e))
}

/// Opens (or creates) the publish-subscribe service of `topic`, with its
/// limits and payload.
pub fn open_pubsub<S: Service, T: Debug + ZeroCopySend>(
    node: &Node<S>,
    topic: &Topic<T>,
) -> Result<publish_subscribe::PortFactory<S, T, ()>, MessageError> {
    let spec = &topic.spec;
    node.service_builder(&service_name(spec.name)?)
        .publish_subscribe::<T>()
        .max_publishers(spec.max_publishers)
        .max_subscribers(spec.max_subscribers)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(spec.buffer)
        .history_size(spec.history)
        .enable_safe_overflow(spec.safe_overflow)
        .open_or_create()
        .map_err(|e| match e {
            PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                PublishSubscribeOpenError::IncompatibleTypes,
            ) => MessageError::SchemaMismatch {
                service: spec.name,
                expected: type_name_of::<T>(),
            },
            other => ipc_error(spec.name, "opening", other),
        })
}

/// A publisher that never drops: blocking backpressure.
pub fn blocking_publisher<S: Service, T: Debug + ZeroCopySend>(
    factory: &publish_subscribe::PortFactory<S, T, ()>,
    name: &'static str,
) -> Result<Publisher<S, T, ()>, MessageError> {
    factory
        .publisher_builder()
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .create()
        .map_err(|e| ipc_error(name, "creating a publisher", e))
}

/// What a node reads from a topic: its subscriber, and the listener of the
/// companion event its WaitSet sleeps on.
pub struct Inbox<S: Service, T: Debug + ZeroCopySend + 'static> {
    /// Samples of the topic.
    pub subscriber: Subscriber<S, T, ()>,
    /// Woken when a peer announces a sample.
    pub listener: Listener<S>,
}

/// What a node sends on a topic: a publisher that never drops, and the
/// notifier that announces each sample.
pub struct Outbox<S: Service, T: Debug + ZeroCopySend + 'static> {
    /// Blocking backpressure: never drops (a topic with safe overflow
    /// still replaces its oldest sample, which is what "latest wins" means).
    pub publisher: Publisher<S, T, ()>,
    /// Announces a sample to the topic's listeners.
    pub notifier: Notifier<S>,
    /// The topic's service name, for errors.
    pub topic: &'static str,
}

impl<S: Service, T: Debug + ZeroCopySend + Copy + 'static> Outbox<S, T> {
    /// Sends a copy of `value` and announces it; the number of subscribers
    /// that received it.
    pub fn post(&self, value: T) -> Result<usize, MessageError> {
        let receivers = self
            .publisher
            .send_copy(value)
            .map_err(|e| ipc_error(self.topic, "publishing", e))?;
        self.announce()?;
        Ok(receivers)
    }

    /// Sends a copy of `value` through a loaned sample, for a payload too
    /// large to pass by value (the caller keeps it on the heap), and
    /// announces it; the number of subscribers that received it.
    pub fn post_large(&self, value: &T) -> Result<usize, MessageError> {
        let receivers = self
            .publisher
            .loan_uninit()
            .map_err(|e| ipc_error(self.topic, "loaning", e))?
            .write_payload(*value)
            .send()
            .map_err(|e| ipc_error(self.topic, "publishing", e))?;
        self.announce()?;
        Ok(receivers)
    }

    /// Wakes the topic's listeners.
    pub fn announce(&self) -> Result<(), MessageError> {
        self.notifier
            .notify_with_custom_event_id(EventId::new(event_id::SENT))
            .map(|_| ())
            .map_err(|e| ipc_error(self.topic, "notifying", e))
    }
}

/// Opens `topic` for reading: its subscriber (with the topic's buffer) and
/// its listener, in one call.
pub fn inbox<S: Service, T: Debug + ZeroCopySend + 'static>(
    node: &Node<S>,
    topic: &Topic<T>,
) -> Result<Inbox<S, T>, MessageError> {
    Ok(Inbox {
        subscriber: reader(node, topic)?,
        listener: listener(node, topic.spec.name)?,
    })
}

/// A subscriber of `topic` with the topic's buffer, for a node that does
/// not sleep on the topic's event (it polls, or another event wakes it).
pub fn reader<S: Service, T: Debug + ZeroCopySend + 'static>(
    node: &Node<S>,
    topic: &Topic<T>,
) -> Result<Subscriber<S, T, ()>, MessageError> {
    open_pubsub(node, topic)?
        .subscriber_builder()
        .buffer_size(topic.spec.buffer)
        .create()
        .map_err(|e| ipc_error(topic.spec.name, "creating a subscriber", e))
}

/// Opens `topic` for sending: a publisher that never drops and the
/// notifier that announces each sample, in one call.
pub fn outbox<S: Service, T: Debug + ZeroCopySend + 'static>(
    node: &Node<S>,
    topic: &Topic<T>,
) -> Result<Outbox<S, T>, MessageError> {
    let name = topic.spec.name;
    Ok(Outbox {
        publisher: blocking_publisher(&open_pubsub(node, topic)?, name)?,
        notifier: notifier(node, name)?,
        topic: name,
    })
}

/// Request-response factory type of the work service.
pub type WorkFactory<S> = request_response::PortFactory<S, WorkRequest, (), WorkReply, ()>;

/// Opens (or creates) the work request-response service.
pub fn open_work<S: Service>(node: &Node<S>) -> Result<WorkFactory<S>, MessageError> {
    node.service_builder(&service_name(WORK)?)
        .request_response::<WorkRequest, WorkReply>()
        .max_servers(WORK_MAX_SERVERS)
        .max_clients(WORK_MAX_CLIENTS)
        .max_nodes(MAX_NODES)
        .max_active_requests_per_client(MAX_ACTIVE_REQUESTS_PER_CLIENT)
        .max_response_buffer_size(WORK_RESPONSE_BUFFER)
        .enable_safe_overflow_for_requests(false)
        .enable_safe_overflow_for_responses(false)
        .open_or_create()
        .map_err(|e| match e {
            RequestResponseOpenOrCreateError::RequestResponseOpenError(
                RequestResponseOpenError::IncompatibleRequestOrResponseType,
            ) => MessageError::SchemaMismatch {
                service: WORK,
                expected: type_name_of::<WorkReply>(),
            },
            other => ipc_error(WORK, "opening", other),
        })
}

/// Opens (or creates) an event service with the study's limits.
pub fn open_event<S: Service>(
    node: &Node<S>,
    name: &'static str,
) -> Result<event_factory::PortFactory<S>, MessageError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(EVENT_MAX_NOTIFIERS)
        .max_listeners(EVENT_MAX_LISTENERS)
        .max_nodes(MAX_NODES)
        .event_id_max_value(EVENT_ID_MAX)
        .open_or_create()
        .map_err(|e| match e {
            EventOpenOrCreateError::EventOpenError(
                EventOpenError::IncompatibleMessagingPattern,
            ) => ipc_error(
                name,
                "opening (a service of another pattern has this name)",
                e,
            ),
            other => ipc_error(name, "opening", other),
        })
}

/// The versioned type name a wire type declares.
pub fn type_name_of<T: ZeroCopySend>() -> &'static str {
    // The trait only marks this unsafe because *overriding* it wrongly breaks
    // the cross-process type check; the derive sets it from `#[type_name]`.
    #[allow(unsafe_code)]
    unsafe {
        <T as ZeroCopySend>::type_name()
    }
}

/// A listener of the companion event service `name`: what a WaitSet sleeps on
/// until a peer announces a sample.
pub fn listener<S: Service>(
    node: &Node<S>,
    name: &'static str,
) -> Result<Listener<S>, MessageError> {
    let event = open_event(node, name)?;
    // Binding its socket changes the process's umask for a moment.
    let _steady = crate::umask::hold();
    event
        .listener_builder()
        .create()
        .map_err(|e| ipc_error(name, "creating a listener", e))
}

/// A notifier of the companion event service `name`, fired after each send.
pub fn notifier<S: Service>(
    node: &Node<S>,
    name: &'static str,
) -> Result<Notifier<S>, MessageError> {
    open_event(node, name)?
        .notifier_builder()
        .create()
        .map_err(|e| ipc_error(name, "creating a notifier", e))
}

/// Wakes the planner once a consumer's `accepted` subscriber exists, so
/// dispatch starts at once instead of at the planner's next scan tick.
pub fn announce_consumer<S: Service>(node: &Node<S>) -> Result<(), MessageError> {
    notifier(node, WORK_EVENT)?
        .notify_with_custom_event_id(EventId::new(event_id::CONSUMER_READY))
        .map(|_| ())
        .map_err(|e| ipc_error(WORK_EVENT, "notifying", e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_wire_type_names_its_schema_version() {
        let names = [
            type_name_of::<WorkRequest>(),
            type_name_of::<WorkReply>(),
            type_name_of::<JobResult>(),
            type_name_of::<DecisionWire>(),
            type_name_of::<ModelWire>(),
            type_name_of::<FitTaskWire>(),
            type_name_of::<Completion>(),
            type_name_of::<StudyStatus>(),
            type_name_of::<CaseWire>(),
            type_name_of::<RunOutputs>(),
            type_name_of::<SimulatorWire>(),
        ];
        for name in names {
            let version = name.rsplit_once("/v").map(|(_, v)| v).unwrap_or_default();
            assert!(
                name.starts_with("railopt/")
                    && !version.is_empty()
                    && version.bytes().all(|b| b.is_ascii_digit()),
                "{name}"
            );
        }
    }
}
