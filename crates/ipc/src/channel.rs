//! The two halves of a stream: an [`Outbox`] (publisher + notifier) and an [`Inbox`]
//! (subscriber + listener), opened with the same service settings by every role.
//!
//! Per-step paths (`Outbox::send`, `Inbox::try_receive`, `Inbox::wait`) use only
//! iceoryx2's non-allocating calls: `loan_uninit` / `write_payload` / `send`,
//! `receive`, `notify`, `Listener::timed_wait`. (`WaitSet` is not used: its
//! `wait_and_process_once_with_timeout` builds a `Vec` of triggered file descriptors on
//! every call.) Allocation happens only on setup, on errors, and when the set of
//! connected ports changes (a peer joins or leaves).

use std::fmt::Debug;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use crate::error::{IpcError, iox};
use crate::run::{Role, RunSpec, Stream};

/// Subscribers per stream: controller, recorder, and one spare (a restarted role whose
/// dead predecessor is not yet cleaned up).
const MAX_SUBSCRIBERS: usize = 3;
/// Publishers per stream: the owner and a restarted owner.
const MAX_PUBLISHERS: usize = 2;
/// Nodes per service: three roles, each possibly restarted once.
const MAX_NODES: usize = 6;

/// Opens (or creates) the publish-subscribe service of `stream`, with settings that do not
/// depend on the opening role, so every process asks for the same thing.
///
/// * safe overflow: a full subscriber buffer drops its oldest sample instead of
///   blocking the publisher, so a slow recorder never stalls the plant (the recorder
///   counts the gaps in `seq`);
/// * history of 1: a subscriber that connects late (a restarted controller) gets the
///   latest sample.
pub(crate) fn open_pubsub<T>(
    node: &Node<ipc::Service>,
    spec: &RunSpec,
    stream: Stream,
) -> Result<PubSubFactory<ipc::Service, T, ()>, IpcError>
where
    T: ZeroCopySend + Debug + Copy + 'static,
{
    let name = spec.service_name(stream);
    let service_name = ServiceName::new(&name).map_err(iox("make service name", name.as_str()))?;
    node.service_builder(&service_name)
        .publish_subscribe::<T>()
        .enable_safe_overflow(true)
        .history_size(1)
        .subscriber_max_buffer_size(spec.recorder_buffer().max(crate::run::CONTROL_PATH_BUFFER))
        .subscriber_max_borrowed_samples(2)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_publishers(MAX_PUBLISHERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(iox("open publish-subscribe service", name.as_str()))
}

fn open_event(
    node: &Node<ipc::Service>,
    spec: &RunSpec,
    stream: Stream,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, IpcError> {
    let name = spec.service_name(stream);
    let service_name = ServiceName::new(&name).map_err(iox("make service name", name.as_str()))?;
    node.service_builder(&service_name)
        .event()
        .max_listeners(2 * MAX_SUBSCRIBERS)
        .max_notifiers(2 * MAX_PUBLISHERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(iox("open event service", name.as_str()))
}

fn port_name(role: Role) -> Result<PortName, IpcError> {
    PortName::new(role.as_str()).map_err(iox("make port name", role.as_str()))
}

/// Publishing half of a stream: writes a sample in place, then wakes the listeners.
#[derive(Debug)]
pub(crate) struct Outbox<T: ZeroCopySend + Debug + Copy + 'static> {
    service: String,
    factory: PubSubFactory<ipc::Service, T, ()>,
    publisher: Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
}

impl<T: ZeroCopySend + Debug + Copy + 'static> Outbox<T> {
    /// Opens the stream's services and creates the publisher and notifier of `role`.
    pub(crate) fn create(
        node: &Node<ipc::Service>,
        spec: &RunSpec,
        stream: Stream,
        role: Role,
    ) -> Result<Self, IpcError> {
        let service = spec.service_name(stream);
        let factory = open_pubsub::<T>(node, spec, stream)?;
        let events = open_event(node, spec, stream)?;
        let name = port_name(role)?;
        let publisher = factory
            .publisher_builder()
            .name(&name)
            .max_loaned_samples(1)
            .create()
            .map_err(iox("create publisher", service.as_str()))?;
        let notifier = events
            .notifier_builder()
            .name(&name)
            .create()
            .map_err(iox("create notifier", service.as_str()))?;
        Ok(Outbox {
            service,
            factory,
            publisher,
            notifier,
        })
    }

    /// Writes `value` straight into shared memory, delivers it and notifies. No allocation.
    pub(crate) fn send(&self, value: &T) -> Result<(), IpcError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(iox("loan sample", self.service.as_str()))?;
        let sample = sample.write_payload(*value);
        sample
            .send()
            .map_err(iox("send sample", self.service.as_str()))?;
        self.notifier
            .notify()
            .map_err(iox("notify", self.service.as_str()))?;
        Ok(())
    }

    /// Re-reads the set of subscribers (delivers history to newly connected ones).
    pub(crate) fn update_connections(&self) -> Result<(), IpcError> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.publisher
            .update_connections()
            .map_err(iox("update connections", self.service.as_str()))
    }

    /// Whether a subscriber created by `role` is connected to this stream.
    pub(crate) fn has_subscriber(&self, role: Role) -> bool {
        use iceoryx2::service::port_factory::PortFactory as _;
        let mut found = false;
        self.factory.dynamic_config().list_subscribers(|details| {
            if details.subscriber_name.as_str() == role.as_str() {
                found = true;
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        });
        found
    }

    /// The service name.
    pub(crate) fn service(&self) -> &str {
        &self.service
    }
}

/// Outcome of one bounded wait on an [`Inbox`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Wake {
    /// Woken by a notification (or spuriously): look at the subscriber.
    Notified,
    /// The timeout passed without a notification.
    TimedOut,
    /// SIGINT/SIGTERM.
    Terminate,
}

/// Receiving half of a stream: a subscriber and a listener on the stream's event service.
#[derive(Debug)]
pub(crate) struct Inbox<T: ZeroCopySend + Debug + Copy + 'static> {
    service: String,
    factory: PubSubFactory<ipc::Service, T, ()>,
    // Created before the subscriber so that a visible subscriber implies a listener.
    listener: Listener<ipc::Service>,
    subscriber: Subscriber<ipc::Service, T, ()>,
}

impl<T: ZeroCopySend + Debug + Copy + 'static> Inbox<T> {
    /// Opens the stream's services and creates the listener and subscriber of `role`.
    pub(crate) fn create(
        node: &Node<ipc::Service>,
        spec: &RunSpec,
        stream: Stream,
        role: Role,
        buffer: usize,
        history: usize,
    ) -> Result<Self, IpcError> {
        let service = spec.service_name(stream);
        let factory = open_pubsub::<T>(node, spec, stream)?;
        let events = open_event(node, spec, stream)?;
        let name = port_name(role)?;
        let listener = events
            .listener_builder()
            .name(&name)
            .create()
            .map_err(iox("create listener", service.as_str()))?;
        let subscriber = factory
            .subscriber_builder()
            .name(&name)
            .buffer_size(buffer)
            .history_request(history)
            .create()
            .map_err(iox("create subscriber", service.as_str()))?;
        Ok(Inbox {
            service,
            factory,
            listener,
            subscriber,
        })
    }

    /// Takes the oldest buffered sample, if any (copied out; the shared-memory slot is
    /// released at once). No allocation.
    pub(crate) fn try_receive(&self) -> Result<Option<T>, IpcError> {
        let sample = self
            .subscriber
            .receive()
            .map_err(iox("receive sample", self.service.as_str()))?;
        Ok(sample.map(|s| *s.payload()))
    }

    /// Blocks on the event service (a socket receive, not a spin) for at most `timeout`.
    /// No allocation.
    pub(crate) fn wait(&self, timeout: Duration) -> Result<Wake, IpcError> {
        use iceoryx2::port::listener::ListenerWaitError;
        let mut notified = false;
        let result = if timeout.is_zero() {
            self.listener.try_wait(|_| notified = true)
        } else {
            self.listener.timed_wait(|_| notified = true, timeout)
        };
        match result {
            Ok(_) if notified => Ok(Wake::Notified),
            Ok(_) => Ok(Wake::TimedOut),
            Err(ListenerWaitError::InterruptSignal) => Ok(Wake::Terminate),
            Err(e) => Err(iox("wait on listener", self.service.as_str())(e)),
        }
    }

    /// Whether a publisher created by `role` is connected to this stream.
    pub(crate) fn has_publisher(&self, role: Role) -> bool {
        use iceoryx2::service::port_factory::PortFactory as _;
        let mut found = false;
        self.factory.dynamic_config().list_publishers(|details| {
            if details.publisher_name.as_str() == role.as_str() {
                found = true;
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        });
        found
    }

    /// The service name.
    pub(crate) fn service(&self) -> &str {
        &self.service
    }
}
