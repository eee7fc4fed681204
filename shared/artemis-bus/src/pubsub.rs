//! Layout-checked, typed publish–subscribe on the contract's services.

use core::marker::PhantomData;
use std::time::{Duration, Instant};

use artemis_msgs::{LayoutTag, Message};
use iceoryx2::port::notifier::Notifier as IoxNotifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use crate::{LAYOUT_ATTRIBUTE, SERVICE_SETTINGS};

/// Errors opening a publisher or subscriber.
#[derive(Debug, thiserror::Error)]
pub enum PortOpenError {
    /// The peer that created the service uses another message layout (version or hash).
    #[error(
        "refusing service {service:?}: peer message layout {theirs} differs from ours {ours} \
         (type {type_name}); rebuild both processes from the same artemis-msgs"
    )]
    LayoutMismatch {
        /// Service name.
        service: String,
        /// Type name.
        type_name: &'static str,
        /// Our layout tag.
        ours: LayoutTag,
        /// The tag the service was created with, as advertised (may be unparsable text).
        theirs: String,
    },
    /// iceoryx2 refused the payload type: different type name, size or alignment.
    #[error(
        "refusing service {service:?}: peer payload type differs from ours ({type_name}, \
         {size} bytes, layout {ours}); rebuild both processes from the same artemis-msgs"
    )]
    TypeMismatch {
        /// Service name.
        service: String,
        /// Our type name.
        type_name: &'static str,
        /// Our size in bytes.
        size: usize,
        /// Our layout tag.
        ours: LayoutTag,
    },
    /// Any other iceoryx2 failure while opening the service or creating the port.
    #[error("cannot open {what} on service {service:?}: {detail}")]
    Iceoryx {
        /// Service name.
        service: String,
        /// "service", "publisher", "subscriber" or "notifier".
        what: &'static str,
        /// iceoryx2's error.
        detail: String,
    },
}

/// Errors of [`Publisher::publish`].
#[derive(Debug, thiserror::Error)]
pub enum PublishError {
    /// iceoryx2 could not deliver the sample.
    #[error("publish on {service:?} failed: {detail}")]
    Send {
        /// Service name.
        service: &'static str,
        /// iceoryx2's error.
        detail: String,
    },
}

/// Errors of [`Subscriber::receive`].
#[derive(Debug, thiserror::Error)]
pub enum ReceiveError {
    /// iceoryx2 could not receive.
    #[error("receive on {service:?} failed: {detail}")]
    Receive {
        /// Service name.
        service: &'static str,
        /// iceoryx2's error.
        detail: String,
    },
}

fn iox_err(service: &str, what: &'static str, e: impl core::fmt::Debug) -> PortOpenError {
    PortOpenError::Iceoryx {
        service: service.to_string(),
        what,
        detail: format!("{e:?}"),
    }
}

/// Opens (or creates) `M`'s service with the contract settings, advertising / requiring
/// `layout` as the [`LAYOUT_ATTRIBUTE`].
fn open_service<M: Message>(
    node: &Node<ipc::Service>,
    layout: LayoutTag,
) -> Result<PubSubFactory<ipc::Service, M, ()>, PortOpenError> {
    let service = M::SERVICE;
    let name: ServiceName = service
        .try_into()
        .map_err(|e| iox_err(service, "service", e))?;
    let key = LAYOUT_ATTRIBUTE
        .try_into()
        .map_err(|e| iox_err(service, "service", e))?;
    let value = layout
        .to_string()
        .as_str()
        .try_into()
        .map_err(|e| iox_err(service, "service", e))?;
    let verifier = AttributeVerifier::new()
        .require(&key, &value)
        .map_err(|e| iox_err(service, "service", e))?;
    let s = SERVICE_SETTINGS;
    let builder = || {
        node.service_builder(&name)
            .publish_subscribe::<M>()
            .max_publishers(s.max_publishers)
            .max_subscribers(s.max_subscribers)
            .max_nodes(s.max_nodes)
            .history_size(s.history_size)
            .subscriber_max_buffer_size(s.recorder_buffer.max(s.subscriber_buffer))
            .enable_safe_overflow(true)
    };
    match builder().open_or_create_with_attributes(&verifier) {
        Ok(f) => Ok(f),
        Err(PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
            PublishSubscribeOpenError::IncompatibleAttributes,
        )) => {
            // Find out what the peer advertises, for the error message.
            let theirs = builder()
                .open()
                .ok()
                .and_then(|f| f.attributes().key_value(&key, 0).map(|v| v.to_string()))
                .unwrap_or_else(|| "<none advertised>".into());
            Err(PortOpenError::LayoutMismatch {
                service: service.into(),
                type_name: M::TYPE_NAME,
                ours: layout,
                theirs,
            })
        }
        Err(PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
            PublishSubscribeOpenError::IncompatibleTypes,
        )) => Err(PortOpenError::TypeMismatch {
            service: service.into(),
            type_name: M::TYPE_NAME,
            size: core::mem::size_of::<M>(),
            ours: layout,
        }),
        Err(e) => Err(iox_err(service, "service", e)),
    }
}

/// A typed publisher that stamps headers and wakes listeners after every send.
pub struct Publisher<M: Message> {
    // Field order = drop order: ports before their service.
    publisher: IoxPublisher<ipc::Service, M, ()>,
    notifier: IoxNotifier<ipc::Service>,
    _service: PubSubFactory<ipc::Service, M, ()>,
    layout: LayoutTag,
    seq: u64,
}

impl<M: Message> Publisher<M> {
    pub(crate) fn open(
        node: &Node<ipc::Service>,
        layout: LayoutTag,
    ) -> Result<Self, PortOpenError> {
        let service = open_service::<M>(node, layout)?;
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(|e| iox_err(M::SERVICE, "publisher", e))?;
        let notifier = crate::event::open_event(node, M::SERVICE, &Default::default())
            .map_err(|e| iox_err(M::SERVICE, "notifier", e))?
            .notifier_builder()
            .create()
            .map_err(|e| iox_err(M::SERVICE, "notifier", e))?;
        Ok(Publisher {
            publisher,
            notifier,
            _service: service,
            layout,
            seq: 0,
        })
    }

    /// Delivers history to subscribers that joined since the last send and wakes listeners,
    /// without sending anything new. For a publisher that is waiting for late joiners.
    pub fn refresh(&self) {
        use iceoryx2::port::update_connections::UpdateConnections;
        let _ = self.publisher.update_connections();
        let _ = self.notifier.notify();
    }

    /// Sequence number of the last message sent (0 before the first).
    pub fn last_seq(&self) -> u64 {
        self.seq
    }

    /// Sends `msg` with the next sequence number (last + 1), the current monotonic time and our
    /// layout tag, then wakes listeners. Returns the sequence number used. No allocation.
    pub fn publish(&mut self, msg: &M) -> Result<u64, PublishError> {
        self.publish_with_seq(msg, self.seq + 1)
    }

    /// Like [`Publisher::publish`] with an explicit sequence number (e.g. the sim tick, so that
    /// related services share numbering). Later `publish` calls continue from `seq`.
    pub fn publish_with_seq(&mut self, msg: &M, seq: u64) -> Result<u64, PublishError> {
        let mut m = *msg;
        let h = m.header_mut();
        h.stamp_ns = crate::monotonic_ns();
        h.seq = seq;
        h.layout = self.layout.raw();
        self.publisher
            .send_copy(m)
            .map_err(|e| PublishError::Send {
                service: M::SERVICE,
                detail: format!("{e:?}"),
            })?;
        self.seq = seq;
        // A failed wake-up is not fatal: the data is delivered, receivers have deadlines.
        let _ = self.notifier.notify();
        Ok(seq)
    }
}

/// A typed subscriber that drops (and counts) samples with a foreign layout tag, and, once
/// [`Subscriber::single_publisher`] is set, samples from any publisher but the one it follows.
pub struct Subscriber<M: Message> {
    subscriber: IoxSubscriber<ipc::Service, M, ()>,
    _service: PubSubFactory<ipc::Service, M, ()>,
    layout: LayoutTag,
    rejected: u64,
    last_rejected_layout: Option<LayoutTag>,
    single: Option<SinglePublisher>,
    _m: PhantomData<M>,
}

/// The one publisher a command subscriber follows, and when it was last heard.
#[derive(Debug, Clone, Copy)]
struct SinglePublisher {
    handover: Duration,
    followed: Option<(u128, Instant)>,
    foreign: u64,
    handovers: u64,
    /// `foreign` when last returned by [`Subscriber::foreign_to_report`].
    reported: u64,
}

impl<M: Message> Subscriber<M> {
    pub(crate) fn open(
        node: &Node<ipc::Service>,
        layout: LayoutTag,
        buffer: usize,
    ) -> Result<Self, PortOpenError> {
        let service = open_service::<M>(node, layout)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| iox_err(M::SERVICE, "subscriber", e))?;
        Ok(Subscriber {
            subscriber,
            _service: service,
            layout,
            rejected: 0,
            last_rejected_layout: None,
            single: None,
            _m: PhantomData,
        })
    }

    /// Accepts samples from one publisher only: the first one heard, until it has been silent
    /// for `handover`, when the next publisher heard takes its place (a restarted controller).
    /// Samples from any other publisher are dropped and counted in
    /// [`Subscriber::foreign`]. For command services, so that a second process publishing on
    /// them cannot take the robot over while the first one is running.
    pub fn single_publisher(mut self, handover: Duration) -> Self {
        self.single = Some(SinglePublisher {
            handover,
            followed: None,
            foreign: 0,
            handovers: 0,
            reported: 0,
        });
        self
    }

    /// Samples dropped because another publisher was being followed
    /// ([`Subscriber::single_publisher`]).
    pub fn foreign(&self) -> u64 {
        self.single.map_or(0, |s| s.foreign)
    }

    /// The foreign-sample count when it has reached a new power of two since the last call
    /// (1, 2, 4, 8, …), else `None`: when a process should warn, without flooding its log.
    pub fn foreign_to_report(&mut self) -> Option<u64> {
        let s = self.single.as_mut()?;
        let due = s.foreign.is_power_of_two() && s.foreign != s.reported;
        due.then(|| {
            s.reported = s.foreign;
            s.foreign
        })
    }

    /// Times a new publisher was followed after the previous one fell silent (the first one
    /// heard is not counted).
    pub fn handovers(&self) -> u64 {
        self.single.map_or(0, |s| s.handovers)
    }

    /// Whether a sample from publisher `origin` arriving now is accepted (and updates whom
    /// the subscriber follows).
    fn accept_origin(&mut self, origin: u128) -> bool {
        let Some(s) = self.single.as_mut() else {
            return true;
        };
        let now = Instant::now();
        match s.followed {
            Some((id, _)) if id == origin => {}
            Some((_, last)) if now.duration_since(last) < s.handover => {
                s.foreign += 1;
                return false;
            }
            Some(_) => s.handovers += 1,
            None => {}
        }
        s.followed = Some((origin, now));
        true
    }

    /// The oldest unread sample, or `None` if there is none. Samples whose header carries
    /// another layout tag are skipped and counted in [`Subscriber::rejected`].
    pub fn receive(&mut self) -> Result<Option<M>, ReceiveError> {
        loop {
            let sample = self
                .subscriber
                .receive()
                .map_err(|e| ReceiveError::Receive {
                    service: M::SERVICE,
                    detail: format!("{e:?}"),
                })?;
            let Some(sample) = sample else {
                return Ok(None);
            };
            let m: M = *sample;
            if m.header().layout != self.layout.raw() {
                self.rejected += 1;
                self.last_rejected_layout = Some(LayoutTag::from_raw(m.header().layout));
                continue;
            }
            if self.accept_origin(sample.origin().value()) {
                return Ok(Some(m));
            }
        }
    }

    /// Drains the queue and returns the newest valid sample, if any arrived.
    pub fn latest(&mut self) -> Result<Option<M>, ReceiveError> {
        let mut last = None;
        while let Some(m) = self.receive()? {
            last = Some(m);
        }
        Ok(last)
    }

    /// Number of samples dropped because their header's layout tag was not ours.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Layout tag of the last rejected sample.
    pub fn last_rejected_layout(&self) -> Option<LayoutTag> {
        self.last_rejected_layout
    }
}
