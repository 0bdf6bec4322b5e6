use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use crate::metrics::StatsMessage;
use tactile_signal::Sample;

/// iceoryx2 failures, each naming the service or node involved.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IpcError {
    /// A node could not be created.
    #[error("cannot create iceoryx2 node `{name}`: {message}")]
    Node {
        /// Node name.
        name: String,
        /// iceoryx2's diagnosis.
        message: String,
    },
    /// A service or one of its ports could not be opened.
    #[error("iceoryx2 service `{service}`: {message}")]
    Service {
        /// Service name.
        service: String,
        /// iceoryx2's diagnosis.
        message: String,
    },
    /// Sending or receiving failed.
    #[error("iceoryx2 transfer on `{service}`: {message}")]
    Transfer {
        /// Service name.
        service: String,
        /// iceoryx2's diagnosis.
        message: String,
    },
}

fn service_error(service: &str, e: impl std::fmt::Debug) -> IpcError {
    IpcError::Service {
        service: service.to_owned(),
        message: format!("{e:?}"),
    }
}

/// Every process opening a sample service asks for the same settings, so
/// that whoever creates it (a peer may come up before the gateway) creates
/// it pinned: subscribers and nodes below, publishers per service from
/// [`Services::max_publishers`](crate::Services::max_publishers) (1 on an
/// output: the gateway alone). Overflow is safe (a full subscriber queue
/// loses its oldest sample) and a publisher never blocks on a slow
/// subscriber: it discards for that one subscriber instead.
const MAX_SUBSCRIBERS: usize = 8;
const MAX_NODES: usize = 16;

/// Publishers of each output service: the gateway alone, so that nothing
/// bypasses its validation on the way to the robot or the operator.
pub const OUTPUT_PUBLISHERS: usize = 1;
/// Notifiers of an event service: its sample service's publishers, plus
/// headroom for a publisher that is being replaced.
const NOTIFIER_HEADROOM: usize = 2;

/// Creates a node and removes the stale resources of dead nodes (a gateway or
/// peer killed with SIGKILL leaves its shared memory behind).
pub fn create_node(name: &str) -> Result<(Node<ipc::Service>, u64, u64), IpcError> {
    let node_error = |e: &dyn std::fmt::Debug| IpcError::Node {
        name: name.to_owned(),
        message: format!("{e:?}"),
    };
    let node_name = NodeName::new(name).map_err(|e| node_error(&e))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .create::<ipc::Service>()
        .map_err(|e| node_error(&e))?;
    let state = node.try_cleanup_dead_nodes();
    Ok((node, state.cleanups, state.failed_cleanups))
}

/// A publish-subscribe service of wire samples that admits at most
/// `max_publishers`; an existing service created with more is refused
/// (another process created it with other settings, and would let a
/// second publisher in).
pub fn sample_service(
    node: &Node<ipc::Service>,
    name: &str,
    buffer: usize,
    max_publishers: usize,
) -> Result<PubSubFactory<ipc::Service, Sample, ()>, IpcError> {
    let service_name = ServiceName::new(name).map_err(|e| service_error(name, e))?;
    let service = node
        .service_builder(&service_name)
        .publish_subscribe::<Sample>()
        .subscriber_max_buffer_size(buffer)
        .history_size(0)
        .enable_safe_overflow(true)
        .max_publishers(max_publishers)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| service_error(name, e))?;
    let allowed = service.static_config().max_publishers();
    if allowed > max_publishers {
        return Err(IpcError::Service {
            service: name.to_owned(),
            message: format!(
                "exists with room for {allowed} publishers, at most {max_publishers} allowed: \
                 another process created it with other settings (stop it, or remove the service)"
            ),
        });
    }
    Ok(service)
}

/// The event service paired with a sample service (same name, event pattern):
/// publishers notify after each send so that event-driven receivers wake.
pub fn event_service(
    node: &Node<ipc::Service>,
    name: &str,
    max_publishers: usize,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, IpcError> {
    let service_name = ServiceName::new(name).map_err(|e| service_error(name, e))?;
    node.service_builder(&service_name)
        .event()
        .max_notifiers(max_publishers + NOTIFIER_HEADROOM)
        .max_listeners(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| service_error(name, e))
}

/// The statistics service.
pub fn stats_service(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<PubSubFactory<ipc::Service, StatsMessage, ()>, IpcError> {
    let service_name = ServiceName::new(name).map_err(|e| service_error(name, e))?;
    node.service_builder(&service_name)
        .publish_subscribe::<StatsMessage>()
        .subscriber_max_buffer_size(16)
        .history_size(1)
        .max_publishers(2)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| service_error(name, e))
}

/// The sending half of a sample stream: a publisher and its notifier.
#[derive(Debug)]
pub struct SampleSender {
    name: String,
    service: PubSubFactory<ipc::Service, Sample, ()>,
    publisher: Publisher<ipc::Service, Sample, ()>,
    notifier: Notifier<ipc::Service>,
}

impl SampleSender {
    /// Opens (or creates) `name`, of at most `max_publishers`, for sending;
    /// refused when that many already publish.
    pub fn open(
        node: &Node<ipc::Service>,
        name: &str,
        buffer: usize,
        max_publishers: usize,
    ) -> Result<SampleSender, IpcError> {
        let service = sample_service(node, name, buffer, max_publishers)?;
        let publisher = service
            .publisher_builder()
            .max_loaned_samples(4)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| service_error(name, e))?;
        let notifier = event_service(node, name, max_publishers)?
            .notifier_builder()
            .create()
            .map_err(|e| service_error(name, e))?;
        Ok(SampleSender {
            name: name.to_owned(),
            service,
            publisher,
            notifier,
        })
    }

    /// Sends a copy of `sample` through a loaned shared-memory slot (zero-copy
    /// to every subscriber) and wakes event-driven receivers.
    pub fn send(&self, sample: &Sample) -> Result<(), IpcError> {
        let transfer = |e: &dyn std::fmt::Debug| IpcError::Transfer {
            service: self.name.clone(),
            message: format!("{e:?}"),
        };
        let slot = self.publisher.loan_uninit().map_err(|e| transfer(&e))?;
        slot.write_payload(*sample)
            .send()
            .map_err(|e| transfer(&e))?;
        self.notifier.notify().map_err(|e| transfer(&e))?;
        Ok(())
    }

    /// Subscribers currently connected (a read of the service's shared
    /// dynamic state: cheap enough for the forwarding loop's housekeeping).
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// The service name.
    pub fn name(&self) -> &str {
        &self.name
    }
}

/// The receiving half of a sample stream: a subscriber and, for event-driven
/// waiting, a listener.
#[derive(Debug)]
pub struct SampleReceiver {
    name: String,
    service: PubSubFactory<ipc::Service, Sample, ()>,
    subscriber: Subscriber<ipc::Service, Sample, ()>,
    listener: Listener<ipc::Service>,
}

impl SampleReceiver {
    /// Opens (or creates) `name`, of at most `max_publishers`, for receiving.
    pub fn open(
        node: &Node<ipc::Service>,
        name: &str,
        buffer: usize,
        max_publishers: usize,
    ) -> Result<SampleReceiver, IpcError> {
        let service = sample_service(node, name, buffer, max_publishers)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| service_error(name, e))?;
        let listener = event_service(node, name, max_publishers)?
            .listener_builder()
            .create()
            .map_err(|e| service_error(name, e))?;
        Ok(SampleReceiver {
            name: name.to_owned(),
            service,
            subscriber,
            listener,
        })
    }

    /// The next queued sample, copied out of shared memory.
    pub fn receive(&self) -> Result<Option<Sample>, IpcError> {
        Ok(self.receive_from()?.map(|(s, _)| s))
    }

    /// The next queued sample and the id of the publisher that sent it.
    pub fn receive_from(&self) -> Result<Option<(Sample, UniquePublisherId)>, IpcError> {
        match self.subscriber.receive() {
            Ok(Some(s)) => Ok(Some((*s.payload(), s.header().publisher_id()))),
            Ok(None) => Ok(None),
            Err(e) => Err(IpcError::Transfer {
                service: self.name.clone(),
                message: format!("{e:?}"),
            }),
        }
    }

    /// Drains pending event notifications (their content is irrelevant: the
    /// subscriber queue is the source of truth).
    pub fn drain_events(&self) {
        let _ = self.listener.try_wait(|_| {});
    }

    /// The listener, to attach to a WaitSet.
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    /// Publishers currently connected.
    pub fn publishers(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }

    /// The service name.
    pub fn name(&self) -> &str {
        &self.name
    }
}
