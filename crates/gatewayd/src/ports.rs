//! Where each direction's samples come from and go to: iceoryx2 on this
//! host, or the link to the other site.
//!
//! | direction of a side that is | input             | output            |
//! |-----------------------------|-------------------|-------------------|
//! | on this host (no link)      | iceoryx2 `*-in`   | iceoryx2 `*-out`  |
//! | at the other site           | the link          | iceoryx2 `*-out`  |
//! | here, the other side remote | iceoryx2 `*-in`   | relayed onto the link, unpredicted |

use std::cell::RefCell;

use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;

use crate::config::Config;
use crate::gateway::GatewayError;
use crate::ipc::{IpcError, OUTPUT_PUBLISHERS, SampleReceiver, SampleSender};
use crate::link::{Link, RemoteId};
use crate::metrics::LinkCounters;
use crate::wakeup::Wakeup;
use tactile_signal::{Sample, Side};

const SIDES: [Side; 2] = [Side::Operator, Side::Robot];

/// Who published an input sample: an iceoryx2 publisher on this host, or
/// the Zenoh session of a gateway at the other site.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum PublisherId {
    Local(UniquePublisherId),
    Remote(RemoteId),
}

impl std::fmt::Display for PublisherId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PublisherId::Local(p) => write!(f, "{}", p.value()),
            PublisherId::Remote(z) => write!(f, "zenoh:{z}"),
        }
    }
}

/// Every port of the gateway, indexed operator then robot.
pub(crate) struct Ports {
    /// `None`: the side's samples arrive over the link.
    inputs: [Option<SampleReceiver>; 2],
    /// `None`: the side's samples are relayed onto the link.
    outputs: [Option<SampleSender>; 2],
    link: Option<Link>,
    /// Held on the relayed side's output service while the other site
    /// consumes the relayed stream, so that a local peer waiting for the
    /// other peer finds a subscriber there, as on one host.
    proxy: RefCell<Option<SampleReceiver>>,
    /// The relayed side's output service on this host (the proxy's).
    relayed_output: Option<String>,
    buffer: usize,
}

impl Ports {
    /// Opens every port the configuration asks for, the link included.
    pub(crate) fn open(node: &Node<ipc::Service>, config: &Config) -> Result<Ports, GatewayError> {
        let buffer = config.services.subscriber_buffer;
        let mut inputs = [None, None];
        let mut outputs = [None, None];
        for (i, side) in SIDES.into_iter().enumerate() {
            if !config.arrives_over_link(side) {
                inputs[i] = Some(SampleReceiver::open(
                    node,
                    config.services.input(side),
                    buffer,
                    config.services.input_publishers,
                )?);
            }
            if !config.relayed_over_link(side) {
                outputs[i] = Some(SampleSender::open(
                    node,
                    config.services.output(side),
                    buffer,
                    OUTPUT_PUBLISHERS,
                )?);
            }
        }
        let link = config.link.as_ref().map(Link::open).transpose()?;
        Ok(Ports {
            inputs,
            outputs,
            link,
            proxy: RefCell::new(None),
            relayed_output: config
                .link
                .as_ref()
                .map(|l| config.services.output(l.remote.opposite()).to_owned()),
            buffer,
        })
    }

    /// The next sample of input `index`, and who published it.
    pub(crate) fn receive(&self, index: usize) -> Result<Option<(Sample, PublisherId)>, IpcError> {
        match (&self.inputs[index], &self.link) {
            (Some(rx), _) => Ok(rx.receive_from()?.map(|(s, p)| (s, PublisherId::Local(p)))),
            (None, Some(link)) => Ok(link.receive().map(|(s, p)| (s, PublisherId::Remote(p)))),
            (None, None) => Ok(None),
        }
    }

    /// Where direction `index` publishes; `None` when it is relayed.
    pub(crate) fn output(&self, index: usize) -> Option<&SampleSender> {
        self.outputs[index].as_ref()
    }

    /// Sends a sample of the relayed direction to the other site.
    pub(crate) fn relay(&self, sample: &Sample) {
        if let Some(link) = &self.link {
            link.relay(sample);
        }
    }

    /// The iceoryx2 listeners of the local inputs, for the WaitSet.
    pub(crate) fn listeners(&self) -> impl Iterator<Item = &Listener<ipc::Service>> {
        self.inputs.iter().flatten().map(SampleReceiver::listener)
    }

    /// The link's wake-up, for the WaitSet.
    pub(crate) fn link_wakeup(&self) -> Option<&Wakeup> {
        self.link.as_ref().map(Link::wakeup)
    }

    /// Clears every pending wake-up after the WaitSet returned (the queues
    /// are the source of truth).
    pub(crate) fn drain_events(&self) {
        self.inputs
            .iter()
            .flatten()
            .for_each(SampleReceiver::drain_events);
        if let Some(w) = self.link_wakeup() {
            w.acknowledge();
        }
    }

    /// Carries presence over the link both ways (housekeeping): whether
    /// the local peer consumes the stream that arrives over the link, and
    /// whether the other site consumes the relayed one.
    pub(crate) fn update_presence(&self, node: &Node<ipc::Service>) {
        let Some(link) = &self.link else { return };
        let remote = link.remote();
        let served = usize::from(remote == Side::Robot);
        if let Some(tx) = &self.outputs[served] {
            link.set_local_consumer(tx.subscribers() >= 1);
        }
        let Some(name) = &self.relayed_output else {
            return;
        };
        let mut proxy = self.proxy.borrow_mut();
        match (link.remote_consumer(), proxy.is_some()) {
            (true, false) => {
                let relayed = remote.opposite();
                match SampleReceiver::open(node, name, self.buffer, OUTPUT_PUBLISHERS) {
                    Ok(rx) => {
                        tracing::info!(
                            side = relayed.name(),
                            "the other site consumes the relayed stream"
                        );
                        *proxy = Some(rx);
                    }
                    Err(e) => tracing::warn!("cannot mirror the other site's consumer: {e}"),
                }
            }
            (false, true) => {
                tracing::info!("the other site no longer consumes the relayed stream");
                *proxy = None;
            }
            _ => {}
        }
    }

    /// Whether this site has a link to another.
    pub(crate) fn has_link(&self) -> bool {
        self.link.is_some()
    }

    /// What crossed the link (all 0 without one).
    pub(crate) fn link_counters(&self) -> LinkCounters {
        self.link.as_ref().map(Link::counters).unwrap_or_default()
    }
}
