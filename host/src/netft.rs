//! Bridge from an ATI Net F/T box to [`WrenchSample`]: the RDT ("Raw Data Transfer") protocol
//! over UDP.
//!
//! Source: ATI Industrial Automation, *Net F/T Installation and Operation Manual* (document
//! 9620-05-Net FT), section "UDP Interface Using RDT":
//! - the box listens on UDP port 49152 ([`RDT_PORT`]) and answers the address and port a
//!   request came from;
//! - a request is 8 bytes, big-endian: header `0x1234`, command (`u16`), sample count (`u32`,
//!   0 = infinite) — see [`request`] and [`RdtCommand`];
//! - a response record is 36 bytes, big-endian: `rdt_sequence`, `ft_sequence`, `status`
//!   (`u32` each), then Fx Fy Fz Tx Ty Tz as `i32` counts — see [`RdtRecord`];
//! - values in units are counts divided by Counts per Force / Counts per Torque, which the box
//!   publishes on its configuration page (`cfgcpf`, `cfgcpt` in `netftapi2.xml`) — see
//!   [`CountsPerUnit`];
//! - each record's `rdt_sequence` is one greater than the previous one of the same request,
//!   with roll-over: gaps are lost datagrams ([`SequenceTracker`]).
//!
//! The protocol logic ([`request`], [`RdtRecord`], [`SequenceTracker`]) is plain and separate
//! from the socket ([`NetFtClient`]), and time comes from a [`Clock`] that tests replace.
//!
//! The output rate of the box is set on its own configuration page; RDT has no command for it.

use std::fmt;
use std::io::ErrorKind;
use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use softcatch_shm::{Header, WrenchSample};

/// The UDP port a Net F/T box listens on for RDT requests (its factory setting).
pub const RDT_PORT: u16 = 49152;
/// First field of every RDT request.
pub const REQUEST_HEADER: u16 = 0x1234;
/// Bytes of an RDT request.
pub const REQUEST_LEN: usize = 8;
/// Bytes of an RDT response record.
pub const RECORD_LEN: usize = 36;

/// The RDT commands the bridge sends (the manual's table of RDT commands).
#[repr(u16)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RdtCommand {
    /// Stop streaming (`0x0000`); no response.
    Stop = 0x0000,
    /// Start high-speed real-time streaming (`0x0002`): one record per datagram.
    StartRealTime = 0x0002,
    /// Set the software bias (`0x0042`, tare): the current load becomes zero; no response.
    SetSoftwareBias = 0x0042,
}

impl RdtCommand {
    /// The command's wire code.
    pub const fn code(self) -> u16 {
        self as u16
    }
}

/// The 8-byte RDT request: header `0x1234`, `command`, `sample_count` (0 = infinite), all
/// big-endian.
pub const fn request(command: RdtCommand, sample_count: u32) -> [u8; REQUEST_LEN] {
    let h = REQUEST_HEADER.to_be_bytes();
    let c = command.code().to_be_bytes();
    let n = sample_count.to_be_bytes();
    [h[0], h[1], c[0], c[1], n[0], n[1], n[2], n[3]]
}

/// A datagram that is not one RDT record: its length, bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Malformed {
    /// Length of the datagram as read (at most the receive buffer's size), bytes.
    pub len: usize,
}

/// One RDT response record, as the box sends it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RdtRecord {
    /// Position of the record in the stream of the current request (+1 each, rolls over).
    pub rdt_sequence: u32,
    /// The box's internal sample counter.
    pub ft_sequence: u32,
    /// The box's system status code; 0 is healthy.
    pub status: u32,
    /// `[Fx, Fy, Fz, Tx, Ty, Tz]`, counts.
    pub counts: [i32; 6],
}

impl RdtRecord {
    /// Decodes one record; anything but exactly [`RECORD_LEN`] bytes is malformed.
    pub fn decode(bytes: &[u8]) -> Result<Self, Malformed> {
        let bytes: &[u8; RECORD_LEN] = bytes
            .try_into()
            .map_err(|_| Malformed { len: bytes.len() })?;
        let word = |i: usize| {
            let mut w = [0u8; 4];
            w.copy_from_slice(&bytes[4 * i..4 * i + 4]);
            w
        };
        Ok(Self {
            rdt_sequence: u32::from_be_bytes(word(0)),
            ft_sequence: u32::from_be_bytes(word(1)),
            status: u32::from_be_bytes(word(2)),
            counts: core::array::from_fn(|k| i32::from_be_bytes(word(3 + k))),
        })
    }

    /// The record's 36 wire bytes (for simulated boxes and tests).
    pub fn encode(&self) -> [u8; RECORD_LEN] {
        let mut out = [0u8; RECORD_LEN];
        let words = [self.rdt_sequence, self.ft_sequence, self.status]
            .map(u32::to_be_bytes)
            .into_iter()
            .chain(self.counts.map(i32::to_be_bytes));
        for (chunk, w) in out.chunks_exact_mut(4).zip(words) {
            chunk.copy_from_slice(&w);
        }
        out
    }

    /// The record in N and Nm: `force = counts / counts_per_force`, `torque = counts /
    /// counts_per_torque`; a non-zero status word sets [`WrenchSample::STATUS_DEVICE_FAULT`]
    /// and is passed through in `device_status`.
    pub fn to_wrench(&self, counts: &CountsPerUnit, header: Header) -> WrenchSample {
        let c = self.counts.map(f64::from);
        let mut s = WrenchSample::new(
            header,
            [c[0], c[1], c[2]].map(|v| v / counts.counts_per_force),
            [c[3], c[4], c[5]].map(|v| v / counts.counts_per_torque),
        );
        s.device_status = self.status;
        if self.status != 0 {
            s.status |= WrenchSample::STATUS_DEVICE_FAULT;
        }
        s
    }
}

/// The box's conversion factors from counts to units.
///
/// The defaults, 1 000 000 counts per N and per Nm, are the values ATI's manuals show for a
/// configuration in N and Nm; the real ones belong to the box's active configuration and
/// calibration: read them from its configuration page (Counts per Force, Counts per Torque) and
/// pass them on (`--counts-per-force`, `--counts-per-torque`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CountsPerUnit {
    /// Counts per N. Default 1 000 000.
    pub counts_per_force: f64,
    /// Counts per Nm. Default 1 000 000.
    pub counts_per_torque: f64,
}

impl Default for CountsPerUnit {
    fn default() -> Self {
        Self {
            counts_per_force: 1_000_000.0,
            counts_per_torque: 1_000_000.0,
        }
    }
}

impl CountsPerUnit {
    /// Both factors must be finite and positive.
    pub fn validate(&self) -> Result<(), NetFtError> {
        for (field, value) in [
            ("counts_per_force", self.counts_per_force),
            ("counts_per_torque", self.counts_per_torque),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(NetFtError::InvalidSetting { field, value });
            }
        }
        Ok(())
    }
}

/// Where the box is and how to read it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetFtSettings {
    /// The box's address and RDT port. Default `192.168.1.1:49152`, the factory setting.
    pub address: SocketAddr,
    /// Conversion from counts to N and Nm.
    pub counts: CountsPerUnit,
    /// Silence after the last sample beyond which [`NetFtClient::poll`] reports
    /// [`Poll::Stale`]. Default 10 ms: ten samples at 1 kHz, the wrench channel's deadline.
    pub stale_after: Duration,
}

impl Default for NetFtSettings {
    fn default() -> Self {
        Self {
            address: SocketAddr::new(IpAddr::V4(Ipv4Addr::new(192, 168, 1, 1)), RDT_PORT),
            counts: CountsPerUnit::default(),
            stale_after: Duration::from_millis(10),
        }
    }
}

impl NetFtSettings {
    /// The counts are valid, `stale_after` is positive and the port is not 0.
    pub fn validate(&self) -> Result<(), NetFtError> {
        self.counts.validate()?;
        if self.stale_after.is_zero() {
            return Err(NetFtError::InvalidSetting {
                field: "stale_after",
                value: 0.0,
            });
        }
        if self.address.port() == 0 {
            return Err(NetFtError::InvalidSetting {
                field: "port",
                value: 0.0,
            });
        }
        Ok(())
    }
}

/// A setup or I/O failure of the bridge.
#[derive(Debug)]
#[non_exhaustive]
pub enum NetFtError {
    /// A setting is out of range; `field` names it.
    InvalidSetting {
        /// The setting's name.
        field: &'static str,
        /// The refused value.
        value: f64,
    },
    /// A socket operation failed.
    Io {
        /// What was being done, e.g. `send start to 192.168.1.1:49152`.
        action: String,
        /// The operating system's error.
        source: std::io::Error,
    },
}

impl fmt::Display for NetFtError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::InvalidSetting { field, value } => {
                write!(f, "invalid Net F/T setting {field} = {value}")
            }
            Self::Io { action, source } if source.kind() == ErrorKind::ConnectionRefused => {
                write!(
                    f,
                    "{action}: {source} (nothing answers RDT at that address and port)"
                )
            }
            Self::Io { action, source } => write!(f, "{action}: {source}"),
        }
    }
}

impl std::error::Error for NetFtError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io { source, .. } => Some(source),
            Self::InvalidSetting { .. } => None,
        }
    }
}

/// How a record's `rdt_sequence` relates to the last accepted one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrival {
    /// Newer: accept it. `lost` records were skipped since the last accepted one;
    /// `sequence` is the record's number extended past roll-over (the first accepted record
    /// keeps its own number).
    Next {
        /// Records missing in between.
        lost: u32,
        /// The sequence number extended to 64 bits.
        sequence: u64,
    },
    /// The same number as the last accepted record: drop it.
    Duplicate,
    /// Older than the last accepted record (arrived out of order): drop it.
    Reordered,
}

/// Classifies `rdt_sequence` numbers: newer, duplicate or older, with roll-over at `u32::MAX`.
///
/// A number up to 2³¹ − 1 ahead (modulo 2³²) of the last accepted one is newer, anything else
/// is older: serial-number arithmetic, so the wrap from `u32::MAX` to 0 is one step. A
/// datagram that arrives late is counted twice from the consumer's view: as lost when the gap
/// is seen, then as reordered when it arrives and is dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SequenceTracker {
    last: Option<(u32, u64)>,
}

impl SequenceTracker {
    /// Forget the stream (a new request restarts the box's numbering).
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// Classifies `sequence` and, if it is newer, makes it the last accepted one.
    pub fn accept(&mut self, sequence: u32) -> Arrival {
        let Some((last, extended)) = self.last else {
            self.last = Some((sequence, u64::from(sequence)));
            return Arrival::Next {
                lost: 0,
                sequence: u64::from(sequence),
            };
        };
        let step = sequence.wrapping_sub(last);
        if step == 0 {
            Arrival::Duplicate
        } else if step < 1 << 31 {
            let extended = extended + u64::from(step);
            self.last = Some((sequence, extended));
            Arrival::Next {
                lost: step - 1,
                sequence: extended,
            }
        } else {
            Arrival::Reordered
        }
    }

    /// The last accepted number, as received and extended, or `None` before the first.
    pub fn last(&self) -> Option<(u32, u64)> {
        self.last
    }
}

/// What the client saw since it was created, datagrams.
///
/// `received == accepted + duplicates + reordered + malformed`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counters {
    /// Every datagram read from the socket.
    pub received: u64,
    /// Records accepted in order (returned, or superseded by a fresher one in [`NetFtClient::poll`]).
    pub accepted: u64,
    /// Records the sequence numbers show missing.
    pub lost: u64,
    /// Records with the number of the last accepted one, dropped.
    pub duplicates: u64,
    /// Records older than the last accepted one, dropped.
    pub reordered: u64,
    /// Datagrams of another length than one record, dropped.
    pub malformed: u64,
}

impl Counters {
    /// The counts since `earlier` (a copy taken before), for per-interval reports.
    pub fn since(&self, earlier: &Counters) -> Counters {
        Counters {
            received: self.received.saturating_sub(earlier.received),
            accepted: self.accepted.saturating_sub(earlier.accepted),
            lost: self.lost.saturating_sub(earlier.lost),
            duplicates: self.duplicates.saturating_sub(earlier.duplicates),
            reordered: self.reordered.saturating_sub(earlier.reordered),
            malformed: self.malformed.saturating_sub(earlier.malformed),
        }
    }
}

/// The time source of the stamps and of staleness, ns.
pub trait Clock {
    /// The current time, ns; never 0 (0 is the message header's "never stamped").
    fn now_ns(&self) -> u64;
}

/// The kernel's CLOCK_MONOTONIC, ns: the clock of the shared-memory messages' stamps
/// ([`softcatch_shm::Header::stamp_ns`]), the same in every process of the machine, so a
/// consumer in another process computes a sample's age with its own reading of it. The
/// default clock of [`NetFtClient::connect`].
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        let t = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
        let ns = u64::try_from(t.tv_sec)
            .unwrap_or(0)
            .saturating_mul(1_000_000_000)
            .saturating_add(u64::try_from(t.tv_nsec).unwrap_or(0));
        ns.max(1)
    }
}

/// ns since the clock was made (from 1), from [`Instant`], which is CLOCK_MONOTONIC on Linux.
///
/// Its origin is this clock's creation, not the kernel's: stamps compare within one process
/// only (use [`MonotonicClock`] for the channels).
#[derive(Debug, Clone, Copy)]
pub struct EpochClock {
    epoch: Instant,
}

impl EpochClock {
    /// A clock whose time starts now.
    pub fn new() -> Self {
        Self {
            epoch: Instant::now(),
        }
    }
}

impl Default for EpochClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for EpochClock {
    fn now_ns(&self) -> u64 {
        u64::try_from(self.epoch.elapsed().as_nanos())
            .unwrap_or(u64::MAX)
            .saturating_add(1)
    }
}

/// What [`NetFtClient::poll`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Poll {
    /// New data: the freshest record accepted since the last call.
    Fresh(WrenchSample),
    /// Nothing new; the last sample is `age` old, within `stale_after`.
    Waiting {
        /// Time since the last sample was received.
        age: Duration,
    },
    /// Nothing new for longer than `stale_after`: the box stopped, or the link is down.
    Stale {
        /// Time since the last sample was received.
        age: Duration,
    },
    /// No record at all since the client was created or last started: the box does not answer
    /// (wrong address or port, RDT disabled, a firewall).
    NoData {
        /// Time since the client was created or last started.
        waited: Duration,
    },
}

/// Largest datagram read; longer ones are truncated, which still marks them malformed.
const RECEIVE_BUFFER: usize = 2 * RECORD_LEN;

/// An RDT client of one Net F/T box.
///
/// The socket is connected to the box, so datagrams from other senders are never read.
/// [`Self::poll`] never blocks (for the control loop); [`Self::next`] waits at most its
/// timeout (for a bridge that forwards every sample). A receive error such as
/// `ConnectionRefused` (an ICMP "port unreachable" from a host without an RDT server) is
/// returned once; the client stays usable.
#[derive(Debug)]
pub struct NetFtClient<C: Clock = MonotonicClock> {
    socket: UdpSocket,
    blocking: bool,
    settings: NetFtSettings,
    clock: C,
    tracker: SequenceTracker,
    counters: Counters,
    tared: bool,
    started_ns: u64,
    last: Option<WrenchSample>,
}

impl NetFtClient<MonotonicClock> {
    /// A client of the box at `settings.address`, stamping with CLOCK_MONOTONIC
    /// ([`MonotonicClock`]).
    pub fn connect(settings: NetFtSettings) -> Result<Self, NetFtError> {
        Self::with_clock(settings, MonotonicClock)
    }
}

impl<C: Clock> NetFtClient<C> {
    /// A client of the box at `settings.address`, stamping with `clock`.
    pub fn with_clock(settings: NetFtSettings, clock: C) -> Result<Self, NetFtError> {
        settings.validate()?;
        let address = settings.address;
        let io = |action: &str| {
            let action = format!("{action} ({address})");
            move |source| NetFtError::Io { action, source }
        };
        let local: SocketAddr = match address {
            SocketAddr::V4(_) => (Ipv4Addr::UNSPECIFIED, 0).into(),
            SocketAddr::V6(_) => (std::net::Ipv6Addr::UNSPECIFIED, 0).into(),
        };
        let socket = UdpSocket::bind(local).map_err(io("bind a UDP socket"))?;
        socket
            .connect(address)
            .map_err(io("connect the UDP socket"))?;
        socket
            .set_nonblocking(true)
            .map_err(io("make the socket non-blocking"))?;
        let started_ns = clock.now_ns();
        Ok(Self {
            socket,
            blocking: false,
            settings,
            clock,
            tracker: SequenceTracker::default(),
            counters: Counters::default(),
            tared: false,
            started_ns,
            last: None,
        })
    }

    /// Sends `command` with `sample_count` (0 = infinite).
    pub fn send(&mut self, command: RdtCommand, sample_count: u32) -> Result<(), NetFtError> {
        let bytes = request(command, sample_count);
        match self.socket.send(&bytes) {
            Ok(n) if n == bytes.len() => Ok(()),
            Ok(n) => Err(self.io_error(
                &format!("send {command:?}"),
                std::io::Error::new(ErrorKind::WriteZero, format!("sent {n} of 8 bytes")),
            )),
            Err(e) => Err(self.io_error(&format!("send {command:?}"), e)),
        }
    }

    /// Starts real-time streaming without end; the box's numbering restarts, so does the
    /// tracking of sequence gaps and the [`Poll::NoData`] timer.
    pub fn start(&mut self) -> Result<(), NetFtError> {
        self.send(RdtCommand::StartRealTime, 0)?;
        self.tracker.reset();
        self.started_ns = self.clock.now_ns();
        Ok(())
    }

    /// Stops streaming. Datagrams already in flight may still arrive.
    pub fn stop(&mut self) -> Result<(), NetFtError> {
        self.send(RdtCommand::Stop, 0)
    }

    /// Sets the box's software bias: the current load reads zero from now on. Samples read
    /// afterwards carry [`WrenchSample::STATUS_TARED`] (including any few already in flight
    /// when the box applied it).
    pub fn tare(&mut self) -> Result<(), NetFtError> {
        self.send(RdtCommand::SetSoftwareBias, 0)?;
        self.tared = true;
        Ok(())
    }

    /// Reads every datagram waiting, without blocking, and reports the freshest accepted
    /// record, or how long the box has been silent.
    pub fn poll(&mut self) -> Result<Poll, NetFtError> {
        self.set_blocking(false)?;
        let mut freshest = None;
        loop {
            match self.read_one() {
                Ok(Some(sample)) => freshest = Some(sample),
                Ok(None) => {}
                Err(e) if is_timeout(&e) => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(self.io_error("receive", e)),
            }
        }
        Ok(match freshest {
            Some(sample) => Poll::Fresh(sample),
            None => self.silence(),
        })
    }

    /// The next accepted record in arrival order, waiting at most `timeout`; `None` if none
    /// came (malformed, duplicate and reordered datagrams are counted and skipped).
    pub fn next(&mut self, timeout: Duration) -> Result<Option<WrenchSample>, NetFtError> {
        let deadline = Instant::now() + timeout;
        self.set_blocking(true)?;
        loop {
            let remaining = deadline.saturating_duration_since(Instant::now());
            if remaining.is_zero() {
                return Ok(None);
            }
            // A zero read timeout would mean "block forever" to the OS: 1 µs at least.
            self.socket
                .set_read_timeout(Some(remaining.max(Duration::from_micros(1))))
                .map_err(|e| self.io_error("set the read timeout", e))?;
            match self.read_one() {
                Ok(Some(sample)) => return Ok(Some(sample)),
                Ok(None) => {}
                Err(e) if is_timeout(&e) || e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(self.io_error("receive", e)),
            }
        }
    }

    /// The counters since creation.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The last accepted sample.
    pub fn last(&self) -> Option<WrenchSample> {
        self.last
    }

    /// The settings.
    pub fn settings(&self) -> &NetFtSettings {
        &self.settings
    }

    /// The local address the box sends to.
    pub fn local_addr(&self) -> Result<SocketAddr, NetFtError> {
        self.socket
            .local_addr()
            .map_err(|e| self.io_error("read the local address", e))
    }

    /// How long nothing has come, as a [`Poll`] without new data.
    fn silence(&self) -> Poll {
        let now = self.clock.now_ns();
        match self.last {
            Some(last) if self.tracker.last().is_some() => {
                let age = Duration::from_nanos(now.saturating_sub(last.header.stamp_ns));
                if age > self.settings.stale_after {
                    Poll::Stale { age }
                } else {
                    Poll::Waiting { age }
                }
            }
            _ => Poll::NoData {
                waited: Duration::from_nanos(now.saturating_sub(self.started_ns)),
            },
        }
    }

    /// Reads one datagram and classifies it; `Ok(Some)` for an accepted record.
    fn read_one(&mut self) -> std::io::Result<Option<WrenchSample>> {
        let mut buf = [0u8; RECEIVE_BUFFER];
        let len = self.socket.recv(&mut buf)?;
        let stamp_ns = self.clock.now_ns();
        self.counters.received += 1;
        let Ok(record) = RdtRecord::decode(&buf[..len]) else {
            self.counters.malformed += 1;
            return Ok(None);
        };
        match self.tracker.accept(record.rdt_sequence) {
            Arrival::Duplicate => {
                self.counters.duplicates += 1;
                Ok(None)
            }
            Arrival::Reordered => {
                self.counters.reordered += 1;
                Ok(None)
            }
            Arrival::Next { lost, sequence } => {
                self.counters.accepted += 1;
                self.counters.lost += u64::from(lost);
                let mut sample =
                    record.to_wrench(&self.settings.counts, Header::new(stamp_ns, sequence));
                if lost > 0 {
                    sample.status |= WrenchSample::STATUS_GAP_BEFORE;
                }
                if self.tared {
                    sample.status |= WrenchSample::STATUS_TARED;
                }
                self.last = Some(sample);
                Ok(Some(sample))
            }
        }
    }

    fn set_blocking(&mut self, blocking: bool) -> Result<(), NetFtError> {
        if self.blocking != blocking {
            self.socket
                .set_nonblocking(!blocking)
                .map_err(|e| self.io_error("switch the socket's blocking mode", e))?;
            self.blocking = blocking;
        }
        Ok(())
    }

    fn io_error(&self, action: &str, source: std::io::Error) -> NetFtError {
        NetFtError::Io {
            action: format!("{action} ({})", self.settings.address),
            source,
        }
    }
}

/// `WouldBlock` (non-blocking, or a read timeout on Unix) or `TimedOut` (a read timeout on
/// Windows).
fn is_timeout(e: &std::io::Error) -> bool {
    matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut)
}

/// One line of `softcatch netft`'s once-a-second report: the rate over `seconds` beside the
/// `expected_hz` the box is configured for, the losses and drops of the interval `window` and
/// the latest wrench.
pub fn report_line(
    window: &Counters,
    seconds: f64,
    expected_hz: f64,
    latest: Option<&WrenchSample>,
) -> String {
    let rate = if seconds > 0.0 {
        window.accepted as f64 / seconds
    } else {
        0.0
    };
    let mut line = format!(
        "{rate:8.1} Hz of {expected_hz}  lost {}  reordered {}  duplicate {}  malformed {}",
        window.lost, window.reordered, window.duplicates, window.malformed
    );
    match latest {
        Some(s) if window.accepted > 0 => {
            let [fx, fy, fz, tx, ty, tz] = s.to_array();
            line.push_str(&format!(
                "  F [{fx:9.4} {fy:9.4} {fz:9.4}] N  T [{tx:8.5} {ty:8.5} {tz:8.5}] Nm  \
                 device status {:#010x}{}",
                s.device_status,
                if s.is_usable() { "" } else { " UNHEALTHY" }
            ));
        }
        _ => line.push_str(&format!("  no data for {seconds:.1} s")),
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_are_the_documented_bytes() {
        assert_eq!(
            request(RdtCommand::Stop, 0),
            [0x12, 0x34, 0x00, 0x00, 0, 0, 0, 0]
        );
        assert_eq!(
            request(RdtCommand::StartRealTime, 0),
            [0x12, 0x34, 0x00, 0x02, 0, 0, 0, 0]
        );
        assert_eq!(
            request(RdtCommand::SetSoftwareBias, 0),
            [0x12, 0x34, 0x00, 0x42, 0, 0, 0, 0]
        );
        assert_eq!(
            request(RdtCommand::StartRealTime, 0x0102_0304),
            [0x12, 0x34, 0x00, 0x02, 0x01, 0x02, 0x03, 0x04]
        );
    }

    #[test]
    fn a_hand_made_record_decodes_big_endian_with_negative_counts() {
        #[rustfmt::skip]
        let bytes: [u8; RECORD_LEN] = [
            0x00, 0x00, 0x01, 0x02, // rdt_sequence 258
            0xde, 0xad, 0xbe, 0xef, // ft_sequence
            0x80, 0x00, 0x00, 0x01, // status
            0x00, 0x0f, 0x42, 0x40, // Fx 1_000_000
            0xff, 0xff, 0xff, 0xff, // Fy -1
            0xff, 0xf0, 0xbd, 0xc0, // Fz -1_000_000
            0x7f, 0xff, 0xff, 0xff, // Tx i32::MAX
            0x80, 0x00, 0x00, 0x00, // Ty i32::MIN
            0x00, 0x00, 0x00, 0x00, // Tz 0
        ];
        let r = RdtRecord::decode(&bytes).unwrap();
        assert_eq!(r.rdt_sequence, 258);
        assert_eq!(r.ft_sequence, 0xdead_beef);
        assert_eq!(r.status, 0x8000_0001);
        assert_eq!(r.counts, [1_000_000, -1, -1_000_000, i32::MAX, i32::MIN, 0]);
        assert_eq!(r.encode(), bytes);
    }

    #[test]
    fn other_lengths_are_malformed() {
        let record = RdtRecord::default().encode();
        for len in [0, 8, 35] {
            assert_eq!(RdtRecord::decode(&record[..len]), Err(Malformed { len }));
        }
        let long = [0u8; 37];
        assert_eq!(RdtRecord::decode(&long), Err(Malformed { len: 37 }));
    }

    #[test]
    fn counts_convert_to_units_and_status_to_flags() {
        let counts = CountsPerUnit {
            counts_per_force: 1_000.0,
            counts_per_torque: 4_000.0,
        };
        let r = RdtRecord {
            rdt_sequence: 1,
            ft_sequence: 9,
            status: 0,
            counts: [1_500, -2_000, -4_900, 400, -800, 0],
        };
        let s = r.to_wrench(&counts, Header::new(5, 1));
        assert_eq!(s.force, [1.5, -2.0, -4.9]);
        assert_eq!(s.torque, [0.1, -0.2, 0.0]);
        assert_eq!((s.status, s.device_status), (0, 0));
        assert!(s.is_usable());
        let faulty = RdtRecord {
            status: 0x8000_0000,
            ..r
        }
        .to_wrench(&counts, Header::new(5, 1));
        assert_eq!(faulty.status, WrenchSample::STATUS_DEVICE_FAULT);
        assert_eq!(faulty.device_status, 0x8000_0000);
        assert!(!faulty.is_usable());
    }

    #[test]
    fn invalid_counts_are_refused_by_name() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let c = CountsPerUnit {
                counts_per_torque: bad,
                ..CountsPerUnit::default()
            };
            let err = c.validate().unwrap_err().to_string();
            assert!(err.contains("counts_per_torque"), "{err}");
        }
        assert!(NetFtSettings::default().validate().is_ok());
        let zero_stale = NetFtSettings {
            stale_after: Duration::ZERO,
            ..NetFtSettings::default()
        };
        assert!(
            zero_stale
                .validate()
                .unwrap_err()
                .to_string()
                .contains("stale_after")
        );
    }

    #[test]
    fn the_tracker_counts_gaps_and_drops_old_numbers() {
        let mut t = SequenceTracker::default();
        let next = |lost, sequence| Arrival::Next { lost, sequence };
        assert_eq!(t.accept(10), next(0, 10));
        assert_eq!(t.accept(11), next(0, 11));
        assert_eq!(t.accept(11), Arrival::Duplicate);
        assert_eq!(t.accept(14), next(2, 14));
        assert_eq!(t.accept(12), Arrival::Reordered);
        assert_eq!(t.accept(0), Arrival::Reordered);
        assert_eq!(t.last(), Some((14, 14)));
        t.reset();
        assert_eq!(t.accept(1), next(0, 1));
    }

    #[test]
    fn the_tracker_rolls_over_at_u32_max() {
        let mut t = SequenceTracker::default();
        let max = u64::from(u32::MAX);
        t.accept(u32::MAX - 1);
        assert_eq!(
            t.accept(u32::MAX),
            Arrival::Next {
                lost: 0,
                sequence: max
            }
        );
        assert_eq!(
            t.accept(0),
            Arrival::Next {
                lost: 0,
                sequence: max + 1
            }
        );
        assert_eq!(t.accept(u32::MAX), Arrival::Reordered);
        assert_eq!(
            t.accept(3),
            Arrival::Next {
                lost: 2,
                sequence: max + 4
            }
        );
        // Half the number space ahead is the boundary between newer and older.
        let mut t = SequenceTracker::default();
        t.accept(0);
        assert_eq!(t.accept(1 << 31), Arrival::Reordered);
        assert!(matches!(t.accept((1 << 31) - 1), Arrival::Next { .. }));
    }

    #[test]
    fn counters_subtract_per_interval() {
        let a = Counters {
            received: 10,
            accepted: 7,
            lost: 2,
            duplicates: 1,
            reordered: 1,
            malformed: 1,
        };
        let b = Counters {
            received: 25,
            accepted: 20,
            lost: 3,
            ..a
        };
        let d = b.since(&a);
        assert_eq!(
            (d.received, d.accepted, d.lost, d.malformed),
            (15, 13, 1, 0)
        );
    }

    #[test]
    fn the_report_names_rate_losses_and_health() {
        let window = Counters {
            received: 1000,
            accepted: 998,
            lost: 2,
            ..Counters::default()
        };
        let mut s = WrenchSample::new(Header::new(1, 1), [0.5, -0.25, -4.9], [0.0; 3]);
        let line = report_line(&window, 1.0, 1000.0, Some(&s));
        assert!(line.contains("998.0 Hz of 1000  lost 2"), "{line}");
        assert!(
            line.contains("-4.9000") && !line.contains("UNHEALTHY"),
            "{line}"
        );
        s.device_status = 1;
        s.status = WrenchSample::STATUS_DEVICE_FAULT;
        assert!(report_line(&window, 1.0, 1000.0, Some(&s)).contains("UNHEALTHY"));
        let silent = report_line(&Counters::default(), 1.0, 1000.0, Some(&s));
        assert!(silent.contains("no data for 1.0 s"), "{silent}");
    }
}
