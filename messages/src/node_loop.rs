//! The wait loop of every node: sleep until a peer announces something or a
//! tick elapses, stop on SIGINT/SIGTERM, otherwise let the node handle what
//! arrived.
//!
//! A wake-up says only "something may have arrived"; the node then drains
//! its ports itself. Each listener is drained (`try_wait`) *before* the node
//! handles data, so a notification fired while the node works wakes the
//! next wait instead of being swallowed, and an old one does not wake it
//! again for nothing.
//!
//! [`run_node_loop`] is the whole loop for nodes that wait on every round.
//! [`NodeWaitSet`] and [`Waiter`] are its parts, for a node that sometimes
//! must not sleep (a worker holding a job keeps running it).

use core::ops::ControlFlow;
use core::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::{CallbackProgression, SynchronousMultiplexing, WaitSetBuilder};
use iceoryx2::service::Service;
use iceoryx2::waitset::{WaitSet, WaitSetGuard, WaitSetRunResult};

use crate::{MessageError, fail};

/// Why a wait returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// A listener fired or the tick elapsed; the listeners are drained.
    Woken,
    /// SIGINT or SIGTERM arrived: the node should stop.
    Signal,
}

/// How [`run_node_loop`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopEnd<T> {
    /// The handler broke out of the loop with this value.
    Done(T),
    /// SIGINT or SIGTERM arrived before the handler finished.
    Interrupted,
}

impl<T> LoopEnd<T> {
    /// The handler's value, or `interrupted` when a signal ended the loop.
    pub fn done_or<E>(self, interrupted: E) -> Result<T, E> {
        match self {
            Self::Done(value) => Ok(value),
            Self::Interrupted => Err(interrupted),
        }
    }
}

/// A node's `WaitSet`. The listeners are attached with [`Self::attach`];
/// the set lives apart from the attachments because they borrow it.
#[derive(Debug)]
pub struct NodeWaitSet<S: Service> {
    waitset: WaitSet<S>,
}

impl<S: Service> NodeWaitSet<S>
where
    Listener<S>: SynchronousMultiplexing,
{
    /// A `WaitSet` that reports SIGINT/SIGTERM (iceoryx2's default).
    pub fn new() -> Result<Self, MessageError> {
        let waitset = WaitSetBuilder::new()
            .create::<S>()
            .map_err(fail("waitset", "creating"))?;
        Ok(Self { waitset })
    }

    /// Attaches `listeners` and an interval of `tick`: a [`Waiter`] then
    /// sleeps until one of them fires, and at most for `tick`.
    pub fn attach<'w>(
        &'w self,
        listeners: &[&'w Listener<S>],
        tick: Duration,
    ) -> Result<Waiter<'w, S>, MessageError> {
        let mut attached = Vec::with_capacity(listeners.len());
        for listener in listeners {
            attached.push(
                self.waitset
                    .attach_notification(*listener)
                    .map_err(fail("waitset", "attaching a listener"))?,
            );
        }
        let tick = self
            .waitset
            .attach_interval(tick)
            .map_err(fail("waitset", "attaching the tick"))?;
        Ok(Waiter {
            waitset: &self.waitset,
            listeners: listeners.to_vec(),
            _attached: attached,
            _tick: tick,
        })
    }
}

/// Listeners and a tick attached to a [`NodeWaitSet`]; detached on drop.
pub struct Waiter<'w, S: Service> {
    waitset: &'w WaitSet<S>,
    listeners: Vec<&'w Listener<S>>,
    _attached: Vec<WaitSetGuard<'w, 'w, S>>,
    _tick: WaitSetGuard<'w, 'static, S>,
}

impl<S: Service> Waiter<'_, S>
where
    Listener<S>: SynchronousMultiplexing,
{
    /// Sleeps until a listener fires or the tick elapses, then drains every
    /// listener. Returns [`Wake::Signal`] instead when SIGINT/SIGTERM arrived.
    pub fn wait(&self) -> Result<Wake, MessageError> {
        let run = self
            .waitset
            .wait_and_process_once(|_| CallbackProgression::Continue)
            .map_err(fail("waitset", "waiting"))?;
        if matches!(
            run,
            WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt
        ) {
            return Ok(Wake::Signal);
        }
        for listener in &self.listeners {
            listener
                .try_wait(|_| {})
                .map_err(fail("listener", "draining"))?;
        }
        Ok(Wake::Woken)
    }
}

/// Runs a node: waits on `listeners` (and at least every `tick`), then
/// calls `on_wake`, until it breaks with a value or fails, or a signal
/// arrives ([`LoopEnd::Interrupted`]). `on_wake` drains its own ports; it
/// is called after every wake-up, whether or not anything arrived.
pub fn run_node_loop<S, T, E>(
    listeners: &[&Listener<S>],
    tick: Duration,
    mut on_wake: impl FnMut() -> Result<ControlFlow<T>, E>,
) -> Result<LoopEnd<T>, E>
where
    S: Service,
    Listener<S>: SynchronousMultiplexing,
    E: From<MessageError>,
{
    let waitset = NodeWaitSet::<S>::new()?;
    let waiter = waitset.attach(listeners, tick)?;
    loop {
        if waiter.wait()? == Wake::Signal {
            return Ok(LoopEnd::Interrupted);
        }
        if let ControlFlow::Break(value) = on_wake()? {
            return Ok(LoopEnd::Done(value));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{domain_config, listener, notifier, sweep_study_files};
    use iceoryx2::node::NodeBuilder;
    use iceoryx2::prelude::ipc;

    const EVENT: &str = "railopt/test-loop";
    /// Long enough that only a notification can explain a wake-up.
    const LONG_TICK: Duration = Duration::from_secs(3600);

    fn in_domain(name: &str, test: impl FnOnce(&iceoryx2::node::Node<ipc::Service>)) {
        let id = format!("m{}-{name}", std::process::id());
        let config = domain_config(&id).expect("domain");
        {
            let node = NodeBuilder::new()
                .config(&config)
                .create::<ipc::Service>()
                .expect("node");
            test(&node);
        }
        sweep_study_files(&id).expect("sweep");
    }

    #[test]
    fn a_notification_wakes_the_handler_and_is_drained() {
        in_domain("wake", |node| {
            let listener = listener(node, EVENT).expect("listener");
            let notifier = notifier(node, EVENT).expect("notifier");
            notifier.notify().expect("notify");
            notifier.notify().expect("notify");
            let mut calls = 0;
            let end =
                run_node_loop::<ipc::Service, _, MessageError>(&[&listener], LONG_TICK, || {
                    calls += 1;
                    Ok(ControlFlow::Break(calls))
                })
                .expect("loop");
            assert_eq!(end, LoopEnd::Done(1));
            let left = listener.try_wait(|_| {}).expect("try_wait");
            assert_eq!(left, 0, "the loop drained the notifications it woke for");
        });
    }

    #[test]
    fn the_handler_runs_once_per_wake_up_until_it_breaks() {
        in_domain("rounds", |node| {
            let listener = listener(node, EVENT).expect("listener");
            let notifier = notifier(node, EVENT).expect("notifier");
            notifier.notify().expect("notify");
            let mut calls = 0;
            let end =
                run_node_loop::<ipc::Service, _, MessageError>(&[&listener], LONG_TICK, || {
                    calls += 1;
                    if calls < 3 {
                        // Fired while handling: must wake the next wait.
                        notifier.notify().expect("notify");
                        Ok(ControlFlow::Continue(()))
                    } else {
                        Ok(ControlFlow::Break("third"))
                    }
                })
                .expect("loop");
            assert_eq!(end, LoopEnd::Done("third"));
            assert_eq!(calls, 3);
        });
    }

    #[test]
    fn the_tick_wakes_the_handler_without_any_notification() {
        in_domain("tick", |node| {
            let listener = listener(node, EVENT).expect("listener");
            let mut calls = 0;
            let end = run_node_loop::<ipc::Service, _, MessageError>(
                &[&listener],
                Duration::from_millis(1),
                || {
                    calls += 1;
                    Ok(if calls == 2 {
                        ControlFlow::Break(calls)
                    } else {
                        ControlFlow::Continue(())
                    })
                },
            )
            .expect("loop");
            assert_eq!(end, LoopEnd::Done(2));
        });
    }

    #[test]
    fn a_handler_error_ends_the_loop_with_that_error() {
        #[derive(Debug)]
        enum Failure {
            Message,
            Handler(u32),
        }
        impl From<MessageError> for Failure {
            fn from(_: MessageError) -> Self {
                Self::Message
            }
        }
        in_domain("error", |node| {
            let listener = listener(node, EVENT).expect("listener");
            notifier(node, EVENT)
                .expect("notifier")
                .notify()
                .expect("notify");
            let end = run_node_loop::<ipc::Service, (), _>(&[&listener], LONG_TICK, || {
                Err(Failure::Handler(7))
            });
            assert!(matches!(end, Err(Failure::Handler(7))), "{end:?}");
        });
    }

    #[test]
    fn an_interrupted_loop_maps_to_the_callers_value() {
        assert_eq!(LoopEnd::Done(3).done_or("stopped"), Ok(3));
        assert_eq!(
            LoopEnd::<u8>::Interrupted.done_or("stopped"),
            Err("stopped")
        );
    }
}
