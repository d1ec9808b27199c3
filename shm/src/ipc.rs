//! iceoryx2 shared-memory channels for the messages (feature `ipc`).
//!
//! Each channel's settings live in one [`ChannelSpec`] constant beside the function that opens
//! it ([`Channels::wrench`], …), so publisher and subscribers always agree: iceoryx2 refuses to
//! open a service whose stored settings or type name differ, which turns a mismatched build
//! into an error at start-up instead of misread bytes.
//!
//! Choices that matter for the real-time path:
//! - **Safe overflow** on every channel: a full subscriber buffer loses its oldest sample, so
//!   a publisher in the 1 kHz loop never blocks on a slow reader; losses show up as sequence
//!   gaps ([`Subscriber::lost`]).
//! - **One publisher** per channel: a second one (a stale process, a wrong start script) is
//!   refused instead of interleaving two sequence counters.
//! - **Signal handling off** ([`SignalHandlingMode::Disabled`]): the host decides what SIGINT
//!   and SIGTERM do (stop the robot safely first); the library installs no handlers.
//! - **Dead-node cleanup** when [`Channels`] is created: resources of crashed processes are
//!   removed before services are opened, so a restarted publisher is admitted again. iceoryx2's
//!   default configuration already does this while creating the node and opening a service
//!   (`cleanup_dead_nodes_on_creation`, `cleanup_dead_nodes_on_open`); the explicit pass keeps
//!   it true under a configuration that turns those off.
//! - **A companion event service** of the same name: the publisher notifies after each send,
//!   so a subscriber can sleep in [`Subscriber::wait`] instead of spinning (spinning on two
//!   shared cores loses samples), and silence longer than the channel's
//!   [`ChannelSpec::deadline`] reports a publisher that died or stalled.
//! - **A watchdog over several channels** ([`Watchdog`], [`Watch`]): one iceoryx2 WaitSet
//!   with each channel's event attached under its deadline, so a supervisor sleeps in one
//!   call and learns which channels have new data and which went silent, by name. The
//!   control loop itself never waits: it polls [`Subscriber::latest`] and judges staleness by
//!   the stamps.
//! - **Quiet by default** ([`init_logging`]): command-line tools and tests call it before
//!   the first node so iceoryx2's start-up warnings do not bury their output.

use core::fmt;
use core::time::Duration;
use std::format;
use std::string::{String, ToString};
use std::vec::Vec;

use iceoryx2::port::update_connections::UpdateConnections;
pub use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::prelude::{
    CallbackProgression, LogLevel, NodeBuilder, NodeName, ServiceName, SignalHandlingMode, WaitSet,
    WaitSetBuilder, WaitSetGuard, ipc,
};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use crate::{
    ControllerLog, Header, HostStatus, Message, ObjectObservation, ReleaseTrigger, WrenchSample,
};

/// Marks the messages as sendable through iceoryx2 under their versioned type names.
///
/// `unsafe` is allowed in this module alone: `ZeroCopySend` is an `unsafe trait`.
#[allow(unsafe_code)]
mod zero_copy {
    use super::*;

    macro_rules! zero_copy_send {
        ($($t:ty),+) => {$(
            // SAFETY: the type is `#[repr(C)]` plain data of `u32`, `u64` and `f64` only, with
            // no pointers, references or handles and no padding (checked at compile time in
            // `layout`); every bit pattern is a valid value. The type name is versioned and
            // bumped on any layout change, so a peer with another layout fails to connect.
            unsafe impl ZeroCopySend for $t {
                unsafe fn type_name() -> &'static str {
                    <$t as Message>::TYPE_NAME
                }
            }
        )+};
    }

    zero_copy_send!(
        WrenchSample,
        ObjectObservation,
        ReleaseTrigger,
        ControllerLog,
        HostStatus
    );
}

/// The names of the services (publish-subscribe and event alike, each once) that exist under
/// `prefix`: empty once every process that used them has ended and dead nodes were cleaned up.
pub fn services_under(prefix: &str) -> Result<Vec<String>, IpcError> {
    use iceoryx2::service::Service as _;
    let mut names = Vec::new();
    let below = format!("{prefix}/");
    ipc::Service::list(iceoryx2::config::Config::global_config(), |service| {
        let name = service.static_details.name().to_string();
        if name.starts_with(&below) && !names.contains(&name) {
            names.push(name);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| failed(format!("list the services under {prefix}"))(&e))?;
    names.sort();
    Ok(names)
}

/// The service name prefix of the production channels.
pub const DEFAULT_PREFIX: &str = "softcatch";

/// Sets iceoryx2's log level for a command-line tool or test: the `IOX2_LOG_LEVEL`
/// environment variable (`trace`, `debug`, `info`, `warn`, `error`, `fatal`) if set, else
/// `error`.
///
/// iceoryx2 logs at `info` by default and warns on every start without a config file ("No
/// config file was loaded"), which is how softcatch runs; that warning is at `warn`, so
/// only `error` keeps the output readable. Call it before the first [`Channels::new`]: the
/// warning is printed when the first node loads the configuration. The level is
/// process-wide; libraries leave it alone, which is why [`Channels::new`] does not call this.
pub fn init_logging() {
    iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Error);
}

/// The settings of one channel, fixed at service creation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelSpec {
    /// Service name below the prefix: the service is `<prefix>/<name>`.
    pub name: &'static str,
    /// Samples a late subscriber receives on connecting (0: none).
    pub history: usize,
    /// Samples a subscriber buffers before the oldest is overwritten: the worst reader stall
    /// the channel absorbs without loss is `subscriber_buffer / rate`.
    pub subscriber_buffer: usize,
    /// Subscribers the service admits.
    pub max_subscribers: usize,
    /// Longest silence after which a subscriber's watchdog reports the publisher gone
    /// (`None`: sporadic messages, no watchdog).
    pub deadline: Option<Duration>,
}

/// Wrench samples: 128 samples absorb an 18 ms stall at the 7 kHz of a Net F/T box, 128 ms at
/// 1 kHz; the freshest one is what the controller uses.
pub const WRENCH: ChannelSpec = ChannelSpec {
    name: "wrench",
    history: 1,
    subscriber_buffer: 128,
    max_subscribers: 4,
    // 10 samples at 1 kHz: a dead bridge is seen within 20 ms even with wake-up jitter.
    deadline: Some(Duration::from_millis(10)),
};

/// Object observations: motion capture runs at 120–360 Hz; 64 absorb 178 ms at 360 Hz.
pub const OBJECT: ChannelSpec = ChannelSpec {
    name: "object",
    history: 1,
    subscriber_buffer: 64,
    max_subscribers: 4,
    // Six frames at 120 Hz.
    deadline: Some(Duration::from_millis(50)),
};

/// Release triggers: rare; a late subscriber sees the last one and judges it by its stamp.
pub const RELEASE: ChannelSpec = ChannelSpec {
    name: "release",
    history: 1,
    subscriber_buffer: 8,
    max_subscribers: 4,
    deadline: None,
};

/// Controller log at 1 kHz: 2048 records absorb a 2 s logger stall (a slow disk flush); no
/// history, a logger records from when it connects.
pub const CONTROLLER_LOG: ChannelSpec = ChannelSpec {
    name: "controller_log",
    history: 0,
    subscriber_buffer: 2048,
    max_subscribers: 2,
    deadline: Some(Duration::from_millis(100)),
};

/// Host status, a few Hz: a monitor that connects late sees the latest at once.
pub const HOST_STATUS: ChannelSpec = ChannelSpec {
    name: "host_status",
    history: 1,
    subscriber_buffer: 16,
    max_subscribers: 4,
    deadline: Some(Duration::from_secs(2)),
};

/// Every channel, for tools that open them all.
pub const ALL_CHANNELS: [ChannelSpec; 5] = [WRENCH, OBJECT, RELEASE, CONTROLLER_LOG, HOST_STATUS];

/// What failed while setting up or using a channel, with iceoryx2's own error text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IpcError {
    /// What was being done, e.g. `open service softcatch/wrench`.
    pub action: String,
    /// iceoryx2's error.
    pub detail: String,
}

impl fmt::Display for IpcError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.action, self.detail)
    }
}

impl core::error::Error for IpcError {}

fn failed(action: impl Into<String>) -> impl FnOnce(&dyn fmt::Debug) -> IpcError {
    let action = action.into();
    move |e| IpcError {
        action,
        detail: format!("{e:?}"),
    }
}

/// The node of one process and the prefix its channels live under.
#[derive(Debug)]
pub struct Channels {
    node: iceoryx2::node::Node<ipc::Service>,
    prefix: String,
    dead_nodes_cleaned: u64,
    dead_nodes_not_cleaned: u64,
}

impl Channels {
    /// Creates this process's node `node_name` for channels under `prefix` (normally
    /// [`DEFAULT_PREFIX`]; tests use [`unique_test_prefix`]) and removes dead nodes' resources.
    pub fn new(prefix: &str, node_name: &str) -> Result<Self, IpcError> {
        let name =
            NodeName::new(node_name).map_err(|e| failed(format!("node name {node_name:?}"))(&e))?;
        let node = NodeBuilder::new()
            .name(&name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| failed(format!("create node {node_name:?}"))(&e))?;
        let cleanup = node.try_cleanup_dead_nodes();
        Ok(Self {
            node,
            prefix: prefix.to_string(),
            dead_nodes_cleaned: cleanup.cleanups,
            dead_nodes_not_cleaned: cleanup.failed_cleanups,
        })
    }

    /// Removes the resources of nodes whose process died since (a subscriber that was killed
    /// stays connected until then, and publishers keep delivering to it); the nodes removed.
    pub fn cleanup_dead_nodes(&self) -> u64 {
        self.node.try_cleanup_dead_nodes().cleanups
    }

    /// The prefix of the service names.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// Dead nodes whose resources the explicit pass at creation removed (0 when iceoryx2's
    /// own clean-up on node creation got there first, as with its default configuration).
    pub fn dead_nodes_cleaned(&self) -> u64 {
        self.dead_nodes_cleaned
    }

    /// Dead nodes found at creation whose resources could not be removed (permissions, or
    /// another process cleaning them at the same time).
    pub fn dead_nodes_not_cleaned(&self) -> u64 {
        self.dead_nodes_not_cleaned
    }

    /// The full service name of `spec` under this prefix.
    pub fn service_name(&self, spec: &ChannelSpec) -> String {
        format!("{}/{}", self.prefix, spec.name)
    }

    /// The wrench channel ([`WRENCH`]).
    pub fn wrench(&self) -> Result<Channel<WrenchSample>, IpcError> {
        self.open(WRENCH)
    }

    /// The object observation channel ([`OBJECT`]).
    pub fn object(&self) -> Result<Channel<ObjectObservation>, IpcError> {
        self.open(OBJECT)
    }

    /// The release trigger channel ([`RELEASE`]).
    pub fn release(&self) -> Result<Channel<ReleaseTrigger>, IpcError> {
        self.open(RELEASE)
    }

    /// The controller log channel ([`CONTROLLER_LOG`]).
    pub fn controller_log(&self) -> Result<Channel<ControllerLog>, IpcError> {
        self.open(CONTROLLER_LOG)
    }

    /// The host status channel ([`HOST_STATUS`]).
    pub fn host_status(&self) -> Result<Channel<HostStatus>, IpcError> {
        self.open(HOST_STATUS)
    }

    fn open<T: Message + ZeroCopySend>(&self, spec: ChannelSpec) -> Result<Channel<T>, IpcError> {
        let full = self.service_name(&spec);
        let name =
            ServiceName::new(&full).map_err(|e| failed(format!("service name {full:?}"))(&e))?;
        let service = self
            .node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .history_size(spec.history)
            .subscriber_max_buffer_size(spec.subscriber_buffer)
            .max_subscribers(spec.max_subscribers)
            .max_publishers(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| failed(format!("open service {full} ({})", T::TYPE_NAME))(&e))?;
        let event = self
            .node
            .service_builder(&name)
            .event()
            .max_notifiers(1)
            .max_listeners(spec.max_subscribers)
            .open_or_create()
            .map_err(|e| failed(format!("open event service {full}"))(&e))?;
        Ok(Channel {
            service,
            event,
            spec,
            name: full,
        })
    }
}

/// An open channel: makes its one publisher and its subscribers.
#[derive(Debug)]
pub struct Channel<T: Message + ZeroCopySend> {
    service: PortFactory<ipc::Service, T, ()>,
    event: iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
    spec: ChannelSpec,
    name: String,
}

impl<T: Message + ZeroCopySend> Channel<T> {
    /// The channel's settings.
    pub fn spec(&self) -> &ChannelSpec {
        &self.spec
    }

    /// The full service name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The channel's publisher; fails if another one exists.
    pub fn publisher(&self) -> Result<Publisher<T>, IpcError> {
        let inner = self
            .service
            .publisher_builder()
            .create()
            .map_err(|e| failed(format!("create publisher on {}", self.name))(&e))?;
        let notifier = self
            .event
            .notifier_builder()
            .create()
            .map_err(|e| failed(format!("create notifier on {}", self.name))(&e))?;
        Ok(Publisher {
            inner,
            notifier,
            sequence: 0,
            undelivered: 0,
        })
    }

    /// A subscriber with the channel's buffer size.
    pub fn subscriber(&self) -> Result<Subscriber<T>, IpcError> {
        let inner = self
            .service
            .subscriber_builder()
            .buffer_size(self.spec.subscriber_buffer)
            .create()
            .map_err(|e| failed(format!("create subscriber on {}", self.name))(&e))?;
        let listener = self
            .event
            .listener_builder()
            .create()
            .map_err(|e| failed(format!("create listener on {}", self.name))(&e))?;
        Ok(Subscriber {
            inner,
            listener,
            last: None,
            lost: 0,
        })
    }
}

/// Sends messages and numbers them.
#[derive(Debug)]
pub struct Publisher<T: Message + ZeroCopySend> {
    inner: iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
    notifier: iceoryx2::port::notifier::Notifier<ipc::Service>,
    sequence: u64,
    undelivered: u64,
}

impl<T: Message + ZeroCopySend> Publisher<T> {
    /// Sends `message` with the next sequence number (its stamp is the caller's), wakes the
    /// waiting subscribers and returns that number. Never blocks: a full subscriber loses its
    /// oldest sample.
    pub fn publish(&mut self, message: T) -> Result<u64, IpcError> {
        let sequence = self.send(message)?;
        self.notify()?;
        Ok(sequence)
    }

    /// Sends `message` like [`Self::publish`] but wakes no one: subscribers that poll see it,
    /// sleeping ones and [`Watch`]es do not until the next [`Self::notify`]. For a publisher
    /// whose readers all poll, or one that sends a burst and notifies once.
    pub fn send(&mut self, mut message: T) -> Result<u64, IpcError> {
        let sequence = self.sequence + 1;
        message.header_mut().sequence = sequence;
        let recipients = self
            .inner
            .send_copy(message)
            .map_err(|e| failed("send")(&e))?;
        if recipients == 0 {
            self.undelivered += 1;
        }
        self.sequence = sequence;
        Ok(sequence)
    }

    /// Messages sent while no subscriber was connected: nobody received them. A subscriber
    /// whose process died counts as connected until its node is cleaned up
    /// ([`Channels::cleanup_dead_nodes`]).
    pub fn undelivered(&self) -> u64 {
        self.undelivered
    }

    /// Wakes the subscribers waiting on this channel. A system call (a datagram per waiting
    /// listener) unless every listener still has an earlier notification pending.
    pub fn notify(&self) -> Result<(), IpcError> {
        self.notifier.notify().map_err(|e| failed("notify")(&e))?;
        Ok(())
    }

    /// The sequence number of the last message sent (0 before the first).
    pub fn sequence(&self) -> u64 {
        self.sequence
    }

    /// Connects subscribers that appeared since the last send and hands them the history;
    /// call it periodically when a publisher is idle.
    pub fn update_connections(&self) -> Result<(), IpcError> {
        self.inner
            .update_connections()
            .map_err(|e| failed("update publisher connections")(&e))
    }
}

/// Receives messages, non-blocking, and counts the ones it never saw.
#[derive(Debug)]
pub struct Subscriber<T: Message + ZeroCopySend> {
    inner: iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
    listener: iceoryx2::port::listener::Listener<ipc::Service>,
    last: Option<Header>,
    lost: u64,
}

impl<T: Message + ZeroCopySend> Subscriber<T> {
    /// The oldest message not yet taken, or `None` if there is none; for loggers, which want
    /// every message in order.
    pub fn receive(&mut self) -> Result<Option<T>, IpcError> {
        let Some(sample) = self.inner.receive().map_err(|e| failed("receive")(&e))? else {
            return Ok(None);
        };
        let message = *sample.payload();
        let header = *message.header();
        if let Some(lost) = self.last.and_then(|last| header.lost_since(&last)) {
            self.lost += lost;
        }
        self.last = Some(header);
        Ok(Some(message))
    }

    /// The freshest message, dropping any older ones queued, or `None` if nothing arrived
    /// since the last call; for the control loop, which wants the newest data only. Skipped
    /// messages are not counted as lost.
    pub fn latest(&mut self) -> Result<Option<T>, IpcError> {
        let mut newest = None;
        while let Some(sample) = self.inner.receive().map_err(|e| failed("receive")(&e))? {
            newest = Some(*sample.payload());
        }
        if let Some(m) = &newest {
            self.last = Some(*m.header());
        }
        Ok(newest)
    }

    /// Connects to publishers that appeared since the last call, taking nothing. iceoryx2
    /// otherwise does this in the next receive, mapping each new publisher's data segment —
    /// which allocates; a real-time reader calls this before its loop.
    pub fn update_connections(&self) -> Result<(), IpcError> {
        self.inner
            .has_samples()
            .map(|_| ())
            .map_err(|e| failed("update subscriber connections")(&e))
    }

    /// Messages lost between those taken with [`Self::receive`] (sequence gaps: overflow or a
    /// publisher that sent while this subscriber was not connected).
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// Sleeps until the publisher notifies or `timeout` passes. Notifications that arrived
    /// meanwhile are consumed; the messages stay queued for [`Self::receive`] or
    /// [`Self::latest`]. Not for the 1 kHz loop, which polls [`Self::latest`].
    pub fn wait(&self, timeout: Duration) -> Result<Wake, IpcError> {
        let notifications = self
            .listener
            .timed_wait(|_| {}, timeout)
            .map_err(|e| failed("wait for a notification")(&e))?;
        Ok(if notifications > 0 {
            Wake::Notified
        } else {
            Wake::Silent
        })
    }

    /// The header of the last message taken.
    pub fn last(&self) -> Option<Header> {
        self.last
    }
}

/// Republishes each message `subscriber` receives on `publisher`, sleeping on the channel's
/// event between them, until `count` were echoed; fails if nothing arrives for `patience`.
/// The far end of a round-trip latency measurement (`softcatch-shm-peer echo`, the
/// `ipc-bench` example).
pub fn echo<T: Message + ZeroCopySend>(
    subscriber: &mut Subscriber<T>,
    publisher: &mut Publisher<T>,
    count: u64,
    patience: Duration,
) -> Result<(), IpcError> {
    let mut echoed = 0;
    while echoed < count {
        if subscriber.wait(patience)? == Wake::Silent {
            return Err(IpcError {
                action: "echo".to_string(),
                detail: format!("nothing for {patience:?} after {echoed} of {count}"),
            });
        }
        while let Some(message) = subscriber.receive()? {
            publisher.publish(message)?;
            echoed += 1;
        }
    }
    Ok(())
}

/// Why [`Subscriber::wait`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// The publisher sent at least one message.
    Notified,
    /// Nothing within the timeout: with the channel's deadline, the publisher is gone or
    /// stalled and the consumer must go to its safe behaviour.
    Silent,
}

/// The channels one [`Watchdog`] can watch: the report keeps one bit per channel.
pub const MAX_WATCHED: usize = 64;

/// A channel added to a [`Watchdog`], for reading a [`WatchReport`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct WatchId(u8);

/// A watchdog over several channels: an iceoryx2 WaitSet with each channel's event attached
/// under the channel's [`ChannelSpec::deadline`].
///
/// It has listeners of its own on the channels' event services (one slot of each channel's
/// `max_subscribers`), so the subscribers stay free for `&mut` use beside it. Add channels
/// with [`Self::watch`], then [`Self::arm`] it and [`Watch::wait`]. Waking allocates inside
/// iceoryx2: this is for a supervising thread, not for the 1 kHz loop.
pub struct Watchdog {
    waitset: WaitSet<ipc::Service>,
    watched: Vec<Watched>,
}

struct Watched {
    name: String,
    deadline: Option<Duration>,
    listener: iceoryx2::port::listener::Listener<ipc::Service>,
}

impl fmt::Debug for Watchdog {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut list = f.debug_map();
        for w in &self.watched {
            list.entry(&w.name, &w.deadline);
        }
        list.finish()
    }
}

impl Watchdog {
    /// An empty watchdog. The WaitSet installs no signal handlers, as for the nodes.
    pub fn new() -> Result<Self, IpcError> {
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| failed("create waitset")(&e))?;
        Ok(Self {
            waitset,
            watched: Vec::new(),
        })
    }

    /// Watches `channel` for new data and, if it has a deadline, for silence longer than it.
    pub fn watch<T: Message + ZeroCopySend>(
        &mut self,
        channel: &Channel<T>,
    ) -> Result<WatchId, IpcError> {
        let index = self.watched.len();
        if index >= MAX_WATCHED {
            return Err(IpcError {
                action: format!("watch {}", channel.name),
                detail: format!("a watchdog watches at most {MAX_WATCHED} channels"),
            });
        }
        let listener = channel
            .event
            .listener_builder()
            .create()
            .map_err(|e| failed(format!("create listener on {}", channel.name))(&e))?;
        self.watched.push(Watched {
            name: channel.name.clone(),
            deadline: channel.spec.deadline,
            listener,
        });
        Ok(WatchId(index as u8))
    }

    /// The full service name of a watched channel.
    pub fn name(&self, id: WatchId) -> Option<&str> {
        self.watched.get(usize::from(id.0)).map(|w| w.name.as_str())
    }

    /// Attaches every watched channel to the WaitSet; each deadline starts now.
    pub fn arm(&self) -> Result<Watch<'_>, IpcError> {
        let mut guards = Vec::with_capacity(self.watched.len());
        for w in &self.watched {
            let guard = match w.deadline {
                Some(deadline) => self.waitset.attach_deadline(&w.listener, deadline),
                None => self.waitset.attach_notification(&w.listener),
            }
            .map_err(|e| failed(format!("attach {} to the waitset", w.name))(&e))?;
            guards.push(guard);
        }
        Ok(Watch {
            watchdog: self,
            guards,
        })
    }
}

/// An armed [`Watchdog`]: its channels are attached and their deadlines run.
pub struct Watch<'w> {
    watchdog: &'w Watchdog,
    guards: Vec<WaitSetGuard<'w, 'w, ipc::Service>>,
}

impl fmt::Debug for Watch<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_tuple("Watch").field(self.watchdog).finish()
    }
}

impl Watch<'_> {
    /// Sleeps until a watched channel is notified, a deadline passes or `timeout` passes, and
    /// says which. Notifications are consumed; the messages stay queued for the subscribers.
    /// A deadline is reported again each further deadline of silence. An empty report means
    /// `timeout` passed (or a signal interrupted the wait) with neither.
    pub fn wait(&mut self, timeout: Duration) -> Result<WatchReport, IpcError> {
        let mut report = WatchReport::default();
        let mut consume_failed = None;
        let watched = &self.watchdog.watched;
        let guards = &self.guards;
        self.watchdog
            .waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    for (bit, (guard, w)) in guards.iter().zip(watched).enumerate() {
                        if id.has_event_from(guard) {
                            // Unconsumed, the listener stays readable and the WaitSet spins.
                            if let Err(e) = w.listener.try_wait(|_| {}) {
                                consume_failed = Some(failed(format!(
                                    "take the notifications of {}",
                                    w.name
                                ))(&e));
                            }
                            report.notified |= 1 << bit;
                        } else if id.has_missed_deadline(guard) {
                            report.missed |= 1 << bit;
                        }
                    }
                    CallbackProgression::Continue
                },
                timeout,
            )
            .map_err(|e| failed("wait on the watchdog")(&e))?;
        match consume_failed {
            Some(e) => Err(e),
            None => Ok(report),
        }
    }

    /// The names of the channels `report` says missed their deadline.
    pub fn missed<'a>(&'a self, report: &'a WatchReport) -> impl Iterator<Item = &'a str> + 'a {
        self.names(report.missed)
    }

    /// The names of the channels `report` says were notified.
    pub fn notified<'a>(&'a self, report: &'a WatchReport) -> impl Iterator<Item = &'a str> + 'a {
        self.names(report.notified)
    }

    fn names(&self, bits: u64) -> impl Iterator<Item = &str> + '_ {
        self.watchdog
            .watched
            .iter()
            .enumerate()
            .filter(move |(bit, _)| bits & (1 << bit) != 0)
            .map(|(_, w)| w.name.as_str())
    }
}

/// What one [`Watch::wait`] saw, per channel.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WatchReport {
    notified: u64,
    missed: u64,
}

impl WatchReport {
    /// The channel's publisher notified: new data is queued.
    pub fn notified(&self, id: WatchId) -> bool {
        self.notified & (1 << id.0) != 0
    }

    /// The channel was silent for longer than its deadline: its publisher is gone or stalled.
    pub fn missed(&self, id: WatchId) -> bool {
        self.missed & (1 << id.0) != 0
    }

    /// Some channel missed its deadline.
    pub fn any_missed(&self) -> bool {
        self.missed != 0
    }

    /// Neither data nor a missed deadline: the wait timed out.
    pub fn is_empty(&self) -> bool {
        self.notified == 0 && self.missed == 0
    }
}

/// A prefix no other test, test run or process uses: `softcatch-test/<pid>-<n>-<ns>`, so
/// parallel tests never see each other's channels.
pub fn unique_test_prefix() -> String {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    format!("softcatch-test/{}-{n}-{nanos}", std::process::id())
}

/// Deterministic messages for round-trip tests: message `i` has every field set, each to a
/// value that differs between fields and between messages, so a swapped, shifted or dropped
/// field shows. The sequence number is left 0 (the publisher sets it).
pub mod test_messages {
    use crate::{
        ControllerLog, Header, HostStatus, ObjectObservation, ReleaseTrigger, WrenchSample,
    };

    fn f(i: u64, field: u64, k: usize) -> f64 {
        // Exactly representable: small integers and a binary fraction.
        (i * 1000 + field * 10 + k as u64) as f64 + 0.25
    }

    fn arr<const N: usize>(i: u64, field: u64) -> [f64; N] {
        core::array::from_fn(|k| f(i, field, k))
    }

    fn header(i: u64) -> Header {
        Header::new(1_000_000_000 + i * 1_000_000, 0)
    }

    /// Wrench sample `i`.
    pub fn wrench(i: u64) -> WrenchSample {
        WrenchSample {
            header: header(i),
            force: arr(i, 1),
            torque: arr(i, 2),
            status: (i as u32) << 4 | WrenchSample::STATUS_TARED,
            device_status: 0x100 + i as u32,
        }
    }

    /// Object observation `i`.
    pub fn object(i: u64) -> ObjectObservation {
        ObjectObservation {
            header: header(i),
            position: arr(i, 1),
            orientation: arr(i, 2),
            velocity: arr(i, 3),
            angular_velocity: arr(i, 4),
            source: 1 + (i % 4) as u32,
            valid: 0xf0 + i as u32,
        }
    }

    /// Release trigger `i`.
    pub fn release(i: u64) -> ReleaseTrigger {
        ReleaseTrigger {
            header: header(i),
            release_ns: 999_000_000 + i,
            position: arr(i, 1),
            source: 1 + (i % 4) as u32,
            valid: 0x10 + i as u32,
        }
    }

    /// Controller log record `i`.
    pub fn controller_log(i: u64) -> ControllerLog {
        ControllerLog {
            header: header(i),
            time: f(i, 1, 0),
            phase: (i % 5) as u32,
            planner_status: 4 - (i % 5) as u32,
            planner_iterations: 7 * i as u32,
            flags: 0x1f ^ i as u32,
            ee_position: arr(i, 2),
            ee_velocity: arr(i, 3),
            desired_position: arr(i, 4),
            desired_velocity: arr(i, 5),
            stiffness: arr(i, 6),
            force: arr(i, 7),
            torque: arr(i, 8),
            tau: arr(i, 9),
            object_position: arr(i, 10),
            object_velocity: arr(i, 11),
            catch_time: f(i, 12, 0),
            catch_position: arr(i, 13),
            step_ns: 40_000 + i as u32,
            reserved: 0,
        }
    }

    /// Host status `i`.
    pub fn host_status(i: u64) -> HostStatus {
        HostStatus {
            header: header(i),
            state: (i % 4) as u32,
            faults: 0xa0 + i as u32,
            ticks: 1_000 * i + 1,
            deadline_misses: i + 2,
            lost_messages: i + 3,
            worst_step_ns: 90_000 + i,
            pid: 4_000 + i as u32,
            reserved: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_channel_of_another_type_or_with_larger_settings_is_refused() {
        init_logging();
        let channels = Channels::new(&unique_test_prefix(), "refusal-test").expect("node");
        let _wrench = channels.wrench().expect("wrench channel");
        let other_type = channels.open::<HostStatus>(WRENCH);
        assert!(other_type.is_err(), "another type name was accepted");
        let bigger = ChannelSpec {
            subscriber_buffer: 2 * WRENCH.subscriber_buffer,
            ..WRENCH
        };
        let err = channels.open::<WrenchSample>(bigger).err();
        assert!(
            err.is_some(),
            "a larger buffer than the service's was accepted"
        );
        let more_history = ChannelSpec {
            history: WRENCH.history + 4,
            ..WRENCH
        };
        assert!(channels.open::<WrenchSample>(more_history).is_err());
        assert!(channels.wrench().is_ok(), "the same settings open again");
        std::println!("{}", err.expect("checked"));
    }

    #[test]
    fn test_prefixes_differ_and_are_valid_service_names() {
        let (a, b) = (unique_test_prefix(), unique_test_prefix());
        assert_ne!(a, b);
        for spec in ALL_CHANNELS {
            let name = format!("{a}/{}", spec.name);
            assert!(ServiceName::new(&name).is_ok(), "{name}");
        }
    }
}
