//! The Net F/T bridge against a fake RDT box on 127.0.0.1: a thread that records the requests
//! it gets, answers a start with the next scripted list of datagrams at about 1 kHz, ends the
//! stream on stop and applies a tare as an offset.
//!
//! Deterministic on a busy machine: every assertion is about counts and values, never about
//! timing. The client waits, with generous timeouts, until it has read as many datagrams as
//! the box sent.

use std::net::{SocketAddr, UdpSocket};
use std::process::Command;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use softcatch_host::netft::{
    Clock, CountsPerUnit, NetFtClient, NetFtSettings, Poll, RdtCommand, RdtRecord, request,
};
use softcatch_shm::WrenchSample;

/// Generous: a loaded CI machine may starve the box thread for a while.
const PATIENCE: Duration = Duration::from_secs(20);

/// One datagram of a script.
#[derive(Debug, Clone)]
enum Datagram {
    Record(RdtRecord),
    Raw(Vec<u8>),
}

/// What the box streams after a start.
#[derive(Debug, Clone)]
enum Script {
    /// These datagrams, then silence.
    List(Vec<Datagram>),
    /// Records numbered 1, 2, … with these counts, until stopped.
    Endless([i32; 6]),
}

#[derive(Debug, Default)]
struct Shared {
    requests: Mutex<Vec<Vec<u8>>>,
    sent: AtomicU64,
    streaming: AtomicBool,
    quit: AtomicBool,
}

/// The fake box; stops its thread when dropped.
#[derive(Debug)]
struct FakeBox {
    address: SocketAddr,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl FakeBox {
    /// A box that answers the n-th start with `scripts[n]` (later starts: nothing).
    fn spawn(scripts: Vec<Script>) -> Self {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        let address = socket.local_addr().unwrap();
        let shared = Arc::new(Shared::default());
        let thread = std::thread::spawn({
            let shared = Arc::clone(&shared);
            move || serve(&socket, scripts, &shared)
        });
        Self {
            address,
            shared,
            thread: Some(thread),
        }
    }

    fn requests(&self) -> Vec<Vec<u8>> {
        self.shared.requests.lock().unwrap().clone()
    }

    fn sent(&self) -> u64 {
        self.shared.sent.load(Ordering::SeqCst)
    }

    fn streaming(&self) -> bool {
        self.shared.streaming.load(Ordering::SeqCst)
    }
}

impl Drop for FakeBox {
    fn drop(&mut self) {
        self.shared.quit.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            t.join().unwrap();
        }
    }
}

fn serve(socket: &UdpSocket, scripts: Vec<Script>, shared: &Shared) {
    let mut scripts = scripts.into_iter();
    let mut peer: Option<SocketAddr> = None;
    let mut stream: Option<(Script, usize)> = None;
    let mut offset = [0i32; 6];
    let mut last_counts = [0i32; 6];
    let mut next_send = Instant::now();
    let mut buf = [0u8; 64];
    while !shared.quit.load(Ordering::SeqCst) {
        // The read timeout paces the stream at about one datagram per millisecond.
        socket
            .set_read_timeout(Some(Duration::from_millis(1)))
            .unwrap();
        if let Ok((len, from)) = socket.recv_from(&mut buf) {
            let bytes = buf[..len].to_vec();
            shared.requests.lock().unwrap().push(bytes.clone());
            if len == 8 && bytes[..2] == [0x12, 0x34] {
                match u16::from_be_bytes([bytes[2], bytes[3]]) {
                    0x0002 => {
                        peer = Some(from);
                        stream = scripts.next().map(|s| (s, 0));
                        shared.streaming.store(stream.is_some(), Ordering::SeqCst);
                    }
                    0x0000 => {
                        stream = None;
                        shared.streaming.store(false, Ordering::SeqCst);
                    }
                    0x0042 => offset = last_counts,
                    _ => {}
                }
            }
        }
        let (Some(to), Some((script, index))) = (peer, stream.as_mut()) else {
            continue;
        };
        if Instant::now() < next_send {
            continue;
        }
        next_send = Instant::now() + Duration::from_millis(1);
        let bytes = match script {
            Script::List(list) => match list.get(*index) {
                Some(Datagram::Record(r)) => {
                    last_counts = r.counts;
                    biased(r, &offset).encode().to_vec()
                }
                Some(Datagram::Raw(raw)) => raw.clone(),
                None => {
                    stream = None;
                    shared.streaming.store(false, Ordering::SeqCst);
                    continue;
                }
            },
            Script::Endless(counts) => {
                last_counts = *counts;
                let r = record(*index as u32 + 1, *counts, 0);
                biased(&r, &offset).encode().to_vec()
            }
        };
        *index += 1;
        socket.send_to(&bytes, to).unwrap();
        shared.sent.fetch_add(1, Ordering::SeqCst);
    }
}

fn biased(r: &RdtRecord, offset: &[i32; 6]) -> RdtRecord {
    let mut r = *r;
    for (c, o) in r.counts.iter_mut().zip(offset) {
        *c = c.wrapping_sub(*o);
    }
    r
}

fn record(rdt_sequence: u32, counts: [i32; 6], status: u32) -> RdtRecord {
    RdtRecord {
        rdt_sequence,
        ft_sequence: rdt_sequence.wrapping_mul(3),
        status,
        counts,
    }
}

fn records(sequences: &[u32]) -> Script {
    Script::List(
        sequences
            .iter()
            .map(|&s| Datagram::Record(record(s, [s as i32, -(s as i32), 0, 0, 0, 0], 0)))
            .collect(),
    )
}

fn settings(fake: &FakeBox) -> NetFtSettings {
    NetFtSettings {
        address: fake.address,
        counts: CountsPerUnit {
            counts_per_force: 1_000.0,
            counts_per_torque: 10_000.0,
        },
        ..NetFtSettings::default()
    }
}

/// Every accepted sample in order, until the client has read `datagrams` datagrams.
fn read_all<C: Clock>(client: &mut NetFtClient<C>, datagrams: u64) -> Vec<WrenchSample> {
    let deadline = Instant::now() + PATIENCE;
    let mut out = Vec::new();
    while client.counters().received < datagrams {
        assert!(
            Instant::now() < deadline,
            "read {:?} of {datagrams} datagrams",
            client.counters()
        );
        if let Some(s) = client.next(Duration::from_millis(100)).unwrap() {
            out.push(s);
        }
    }
    out
}

fn wait_until(what: &str, mut done: impl FnMut() -> bool) {
    let deadline = Instant::now() + PATIENCE;
    while !done() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn start_tare_and_stop_are_the_documented_bytes() {
    let fake = FakeBox::spawn(vec![]);
    let mut client = NetFtClient::connect(settings(&fake)).unwrap();
    client.start().unwrap();
    client.tare().unwrap();
    client.stop().unwrap();
    wait_until("three requests", || fake.requests().len() == 3);
    assert_eq!(
        fake.requests(),
        [
            vec![0x12, 0x34, 0x00, 0x02, 0, 0, 0, 0],
            vec![0x12, 0x34, 0x00, 0x42, 0, 0, 0, 0],
            vec![0x12, 0x34, 0x00, 0x00, 0, 0, 0, 0],
        ]
    );
    assert_eq!(
        request(RdtCommand::StartRealTime, 0).to_vec(),
        fake.requests()[0]
    );
}

#[test]
fn a_stream_is_converted_in_order_with_rising_stamps() {
    let counts = [1_500, -2_000, -4_900, 10_000, -2_500, 0];
    let list = (1..=20)
        .map(|s| Datagram::Record(record(s, counts, 0)))
        .collect();
    let fake = FakeBox::spawn(vec![Script::List(list)]);
    let mut client = NetFtClient::connect(settings(&fake)).unwrap();
    client.start().unwrap();
    let samples = read_all(&mut client, 20);
    assert_eq!(samples.len(), 20);
    for (i, s) in samples.iter().enumerate() {
        assert_eq!(s.header.sequence, i as u64 + 1);
        assert_eq!(s.force, [1.5, -2.0, -4.9]);
        assert_eq!(s.torque, [1.0, -0.25, 0.0]);
        assert_eq!(s.status, 0);
        assert!(s.is_usable());
    }
    assert!(
        samples
            .windows(2)
            .all(|w| w[0].header.stamp_ns <= w[1].header.stamp_ns)
    );
    assert!(samples[0].header.stamp_ns > 0);
    let c = client.counters();
    assert_eq!(
        (c.received, c.accepted, c.lost, c.malformed),
        (20, 20, 0, 0)
    );
    assert_eq!(client.last(), samples.last().copied());
}

#[test]
fn skipped_sequence_numbers_are_counted_as_lost_exactly() {
    let fake = FakeBox::spawn(vec![records(&[1, 2, 3, 7, 8, 10, 11])]);
    let mut client = NetFtClient::connect(settings(&fake)).unwrap();
    client.start().unwrap();
    let samples = read_all(&mut client, 7);
    let c = client.counters();
    assert_eq!(
        (c.accepted, c.lost, c.reordered, c.duplicates),
        (7, 4, 0, 0)
    );
    let gaps: Vec<u64> = samples
        .iter()
        .filter(|s| s.status & WrenchSample::STATUS_GAP_BEFORE != 0)
        .map(|s| s.header.sequence)
        .collect();
    assert_eq!(gaps, [7, 10]);
    assert!(
        samples.iter().all(WrenchSample::is_usable),
        "a gap is informational"
    );
}

#[test]
fn reordered_and_duplicate_datagrams_are_dropped_and_never_freshest() {
    // 3 and 6 repeat; 4, 2 and 7 come late.
    let order = [1, 2, 3, 3, 5, 4, 6, 6, 2, 8, 7];
    let fake = FakeBox::spawn(vec![records(&order)]);
    let mut client = NetFtClient::connect(settings(&fake)).unwrap();
    client.start().unwrap();
    let deadline = Instant::now() + PATIENCE;
    let mut freshest = Vec::new();
    while client.counters().received < order.len() as u64 {
        assert!(Instant::now() < deadline, "{:?}", client.counters());
        if let Poll::Fresh(s) = client.poll().unwrap() {
            freshest.push(s.header.sequence);
        }
        std::thread::sleep(Duration::from_micros(300));
    }
    assert!(freshest.windows(2).all(|w| w[0] < w[1]), "{freshest:?}");
    assert_eq!(freshest.last(), Some(&8));
    assert!(!freshest.iter().any(|s| [4, 7].contains(s)), "{freshest:?}");
    let c = client.counters();
    assert_eq!(
        (c.accepted, c.duplicates, c.reordered, c.lost),
        (6, 2, 3, 2)
    );
    assert_eq!(
        c.received,
        c.accepted + c.duplicates + c.reordered + c.malformed
    );
    // Everything was read: nothing new, and the last sample is still the freshest.
    assert!(!matches!(client.poll().unwrap(), Poll::Fresh(_)));
    assert_eq!(client.last().map(|s| s.header.sequence), Some(8));
}

#[test]
fn datagrams_of_other_lengths_are_counted_as_malformed() {
    let good = |s| Datagram::Record(record(s, [1, 2, 3, 4, 5, 6], 0));
    let two_records = [
        record(9, [0; 6], 0).encode(),
        record(10, [0; 6], 0).encode(),
    ]
    .concat();
    let script = Script::List(vec![
        good(1),
        Datagram::Raw(vec![]),
        Datagram::Raw(vec![0; 35]),
        good(2),
        Datagram::Raw(vec![0; 37]),
        Datagram::Raw(request(RdtCommand::StartRealTime, 0).to_vec()),
        Datagram::Raw(two_records),
        good(3),
    ]);
    let fake = FakeBox::spawn(vec![script]);
    let mut client = NetFtClient::connect(settings(&fake)).unwrap();
    client.start().unwrap();
    let samples = read_all(&mut client, 8);
    let c = client.counters();
    assert_eq!((c.received, c.accepted, c.malformed, c.lost), (8, 3, 5, 0));
    let sequences: Vec<u64> = samples.iter().map(|s| s.header.sequence).collect();
    assert_eq!(sequences, [1, 2, 3]);
}

#[test]
fn a_nonzero_status_word_makes_the_sample_unhealthy() {
    let statuses = [0, 0x8000_0000, 0x0000_0001, 0];
    let script = Script::List(
        statuses
            .iter()
            .zip(1..)
            .map(|(&st, s)| Datagram::Record(record(s, [0, 0, -9_810, 0, 0, 0], st)))
            .collect(),
    );
    let fake = FakeBox::spawn(vec![script]);
    let mut client = NetFtClient::connect(settings(&fake)).unwrap();
    client.start().unwrap();
    let samples = read_all(&mut client, 4);
    for (s, &st) in samples.iter().zip(&statuses) {
        assert_eq!(s.device_status, st);
        let fault = s.status & WrenchSample::STATUS_DEVICE_FAULT != 0;
        assert_eq!(fault, st != 0);
        assert_eq!(s.is_usable(), st == 0);
        assert_eq!(s.force[2], -9.81, "values still passed through");
    }
}

#[test]
fn the_sequence_wraps_around_at_u32_max() {
    let max = u32::MAX;
    let fake = FakeBox::spawn(vec![records(&[max - 2, max - 1, max, 0, 1, 3, max])]);
    let mut client = NetFtClient::connect(settings(&fake)).unwrap();
    client.start().unwrap();
    let samples = read_all(&mut client, 7);
    let m = u64::from(max);
    let sequences: Vec<u64> = samples.iter().map(|s| s.header.sequence).collect();
    assert_eq!(sequences, [m - 2, m - 1, m, m + 1, m + 2, m + 4]);
    let c = client.counters();
    assert_eq!((c.accepted, c.lost, c.reordered), (6, 1, 1));
}

#[test]
fn tare_zeroes_the_box_offset() {
    let bias = [2_000, -1_000, -5_000, 300, 0, -200];
    let loaded = [2_500, -1_000, -14_810, 300, 1_000, -200];
    let list = |counts| {
        Script::List(
            (1..=5)
                .map(|s| Datagram::Record(record(s, counts, 0)))
                .collect(),
        )
    };
    let fake = FakeBox::spawn(vec![list(bias), list(loaded)]);
    let mut client = NetFtClient::connect(settings(&fake)).unwrap();
    client.start().unwrap();
    let before = read_all(&mut client, 5);
    assert!(before.iter().all(|s| s.force == [2.0, -1.0, -5.0]));
    assert!(
        before
            .iter()
            .all(|s| s.status & WrenchSample::STATUS_TARED == 0)
    );
    client.stop().unwrap();
    client.tare().unwrap();
    client.start().unwrap();
    let after = read_all(&mut client, 10);
    assert_eq!(after.len(), 5);
    for s in &after {
        assert_eq!(s.force, [0.5, 0.0, -9.81]);
        assert_eq!(s.torque, [0.0, 0.1, 0.0]);
        assert_ne!(s.status & WrenchSample::STATUS_TARED, 0);
    }
    // The second request's numbering restarts at 1 and is not taken for a reordering.
    assert_eq!(after[0].header.sequence, 1);
    let c = client.counters();
    assert_eq!((c.accepted, c.lost, c.reordered), (10, 0, 0));
}

#[test]
fn stop_ends_the_stream() {
    let fake = FakeBox::spawn(vec![Script::Endless([0, 0, -1_000, 0, 0, 0])]);
    let mut client = NetFtClient::connect(settings(&fake)).unwrap();
    client.start().unwrap();
    let samples = read_all(&mut client, 30);
    assert_eq!(samples.len(), 30);
    client.stop().unwrap();
    wait_until("the box to stop", || !fake.streaming());
    let sent = fake.sent();
    read_all(&mut client, sent);
    let c = client.counters();
    assert_eq!((c.received, c.accepted, c.lost), (sent, sent, 0));
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(fake.sent(), sent, "the box sent after stop");
    assert!(!matches!(client.poll().unwrap(), Poll::Fresh(_)));
}

/// A clock the test moves by hand.
#[derive(Debug, Clone, Default)]
struct ManualClock(Arc<AtomicU64>);

impl ManualClock {
    fn advance(&self, d: Duration) {
        self.0.fetch_add(d.as_nanos() as u64, Ordering::SeqCst);
    }
}

impl Clock for ManualClock {
    fn now_ns(&self) -> u64 {
        self.0.load(Ordering::SeqCst) + 1
    }
}

#[test]
fn a_silent_box_is_reported_without_blocking() {
    let fake = FakeBox::spawn(vec![Script::List(vec![])]);
    let clock = ManualClock::default();
    let mut client = NetFtClient::with_clock(settings(&fake), clock.clone()).unwrap();
    client.start().unwrap();
    let asked = Instant::now();
    assert_eq!(client.next(Duration::from_millis(200)).unwrap(), None);
    assert!(asked.elapsed() < PATIENCE, "next() overran its timeout");
    clock.advance(Duration::from_secs(2));
    assert_eq!(
        client.poll().unwrap(),
        Poll::NoData {
            waited: Duration::from_secs(2)
        }
    );
    assert_eq!(client.counters().received, 0);
}

#[test]
fn a_box_that_falls_silent_goes_stale() {
    let fake = FakeBox::spawn(vec![records(&[1])]);
    let clock = ManualClock::default();
    let mut client = NetFtClient::with_clock(settings(&fake), clock.clone()).unwrap();
    client.start().unwrap();
    read_all(&mut client, 1);
    clock.advance(Duration::from_millis(4));
    assert_eq!(
        client.poll().unwrap(),
        Poll::Waiting {
            age: Duration::from_millis(4)
        }
    );
    clock.advance(Duration::from_millis(20));
    assert_eq!(
        client.poll().unwrap(),
        Poll::Stale {
            age: Duration::from_millis(24)
        }
    );
}

#[test]
fn the_cli_reports_rate_losses_and_the_wrench() {
    let fake = FakeBox::spawn(vec![Script::Endless([0, 0, -4_900_000, 0, 0, 0])]);
    let out = Command::new(env!("CARGO_BIN_EXE_softcatch"))
        .args([
            "netft",
            "--address",
            "127.0.0.1",
            "--duration",
            "1.5",
            "--tare",
        ])
        .args(["--port", &fake.address.port().to_string()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains(" Hz of 1000  lost 0"), "{stdout}");
    assert!(stdout.contains("total: "), "{stdout}");
    wait_until("the stop request", || fake.requests().len() == 3);
    let codes: Vec<u8> = fake.requests().iter().map(|r| r[3]).collect();
    assert_eq!(codes, [0x42, 0x02, 0x00], "tare, start, stop");
}

#[test]
fn the_cli_refuses_bad_counts_by_flag_name() {
    let out = Command::new(env!("CARGO_BIN_EXE_softcatch"))
        .args(["netft", "--address", "127.0.0.1", "--counts-per-force", "0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--counts-per-force"), "{stderr}");
}

/// With the `ipc` feature, every sample the box sends is published, in order, on the wrench
/// channel of the given prefix.
#[cfg(feature = "ipc")]
#[test]
fn the_cli_publishes_every_sample_on_the_wrench_channel() {
    use softcatch_shm::ipc::{Channels, unique_test_prefix};
    let prefix = unique_test_prefix();
    softcatch_shm::ipc::init_logging();
    let channels = Channels::new(&prefix, "netft-test").unwrap();
    let wrench = channels.wrench().unwrap();
    let mut subscriber = wrench.subscriber().unwrap();
    let n = 50;
    let fake = FakeBox::spawn(vec![records(&(1..=n).collect::<Vec<_>>())]);
    let mut child = Command::new(env!("CARGO_BIN_EXE_softcatch"))
        .args(["netft", "--address", "127.0.0.1", "--duration", "3"])
        .args([
            "--port",
            &fake.address.port().to_string(),
            "--prefix",
            &prefix,
        ])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + PATIENCE;
    let mut got = Vec::new();
    while got.len() < n as usize && Instant::now() < deadline {
        match subscriber.receive().unwrap() {
            Some(s) => got.push(s),
            None => std::thread::sleep(Duration::from_micros(500)),
        }
    }
    assert!(child.wait().unwrap().success());
    assert_eq!(got.len(), n as usize);
    for (s, i) in got.iter().zip(1u64..) {
        assert_eq!(s.header.sequence, i, "the publisher numbers from 1");
        assert_eq!(s.force, [i as f64 / 1e6, -(i as f64) / 1e6, 0.0]);
        assert!(s.header.stamp_ns > 0 && s.is_usable());
    }
    assert_eq!(subscriber.lost(), 0);
}
