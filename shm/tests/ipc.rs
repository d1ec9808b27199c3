//! Cross-process tests of the iceoryx2 channels (feature `ipc`): every message type makes the
//! round trip from a separate publisher process (`softcatch-shm-peer`) byte for byte, and
//! subscribers may start before or after the publisher.
#![cfg(feature = "ipc")]

use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use softcatch_shm::ipc::{
    self, Channels, Subscriber, Wake, Watchdog, test_messages as tm, unique_test_prefix,
};
use softcatch_shm::{
    ControllerLog, HostStatus, Message, ObjectObservation, ReleaseTrigger, WrenchSample,
};

/// The publisher process; killed if a test fails before closing it.
struct Peer {
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
}

impl Peer {
    fn start(prefix: &str, count: u64) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_softcatch-shm-peer"))
            .args([prefix, &count.to_string()])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("start softcatch-shm-peer");
        let stdin = child.stdin.take();
        let stdout = BufReader::new(child.stdout.take().expect("stdout is piped"));
        let mut peer = Self {
            child,
            stdin,
            stdout,
        };
        peer.expect(&format!("published {count}"));
        peer
    }

    fn expect(&mut self, line: &str) {
        let mut got = String::new();
        self.stdout
            .read_line(&mut got)
            .expect("read the peer's stdout");
        assert_eq!(got.trim(), line, "the peer said something else (or died)");
    }

    fn command(&mut self, command: &str, answer: &str) {
        let stdin = self.stdin.as_mut().expect("peer stdin open");
        writeln!(stdin, "{command}").expect("write to the peer");
        stdin.flush().expect("flush to the peer");
        self.expect(answer);
    }

    fn more(&mut self, next: u64) {
        self.command("more", &format!("published {next}"));
    }

    /// SIGKILL: the peer dies without cleaning up, as a crashed bridge would.
    fn kill(mut self) {
        self.child.kill().expect("kill the peer");
        self.child.wait().expect("reap the peer");
        self.stdin = None;
    }

    fn finish(mut self) {
        drop(self.stdin.take());
        let status = self.child.wait().expect("wait for the peer");
        assert!(status.success(), "peer exited with {status}");
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        if self.stdin.is_some() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Takes messages in order until `n` arrived or 2 s passed.
fn receive<T: Message + ipc::ZeroCopySend>(s: &mut Subscriber<T>, n: usize) -> Vec<T> {
    receive_within(s, n, Duration::from_secs(2))
}

/// Takes messages in order until `n` arrived or `patience` passed.
fn receive_within<T: Message + ipc::ZeroCopySend>(
    s: &mut Subscriber<T>,
    n: usize,
    patience: Duration,
) -> Vec<T> {
    let deadline = Instant::now() + patience;
    let mut got = Vec::new();
    while got.len() < n && Instant::now() < deadline {
        match s.receive().expect("receive") {
            Some(m) => got.push(m),
            None => std::thread::sleep(Duration::from_micros(200)),
        }
    }
    got
}

/// Messages `range` of `make`, numbered as the peer's publisher numbers them.
fn expected<T: Message>(make: fn(u64) -> T, range: std::ops::RangeInclusive<u64>) -> Vec<T> {
    range
        .map(|i| {
            let mut m = make(i);
            m.header_mut().sequence = i;
            m
        })
        .collect()
}

struct Subscribers {
    wrench: Subscriber<WrenchSample>,
    object: Subscriber<ObjectObservation>,
    release: Subscriber<ReleaseTrigger>,
    log: Subscriber<ControllerLog>,
    status: Subscriber<HostStatus>,
}

fn subscribe_all(channels: &Channels) -> Subscribers {
    let (w, o, r, l, h) = (
        channels.wrench().expect("wrench channel"),
        channels.object().expect("object channel"),
        channels.release().expect("release channel"),
        channels.controller_log().expect("log channel"),
        channels.host_status().expect("status channel"),
    );
    Subscribers {
        wrench: w.subscriber().expect("wrench subscriber"),
        object: o.subscriber().expect("object subscriber"),
        release: r.subscriber().expect("release subscriber"),
        log: l.subscriber().expect("log subscriber"),
        status: h.subscriber().expect("status subscriber"),
    }
}

#[test]
fn every_message_type_round_trips_across_processes() {
    ipc::init_logging();
    const COUNT: u64 = 6;
    let prefix = unique_test_prefix();
    let channels = Channels::new(&prefix, "round-trip-test").expect("node");
    let mut s = subscribe_all(&channels);
    let peer = Peer::start(&prefix, COUNT);
    let n = COUNT as usize;
    assert_eq!(receive(&mut s.wrench, n), expected(tm::wrench, 1..=COUNT));
    assert_eq!(receive(&mut s.object, n), expected(tm::object, 1..=COUNT));
    assert_eq!(receive(&mut s.release, n), expected(tm::release, 1..=COUNT));
    assert_eq!(
        receive(&mut s.log, n),
        expected(tm::controller_log, 1..=COUNT)
    );
    assert_eq!(
        receive(&mut s.status, n),
        expected(tm::host_status, 1..=COUNT)
    );
    assert_eq!(s.wrench.lost() + s.log.lost(), 0);
    assert!(
        s.wrench.receive().expect("receive").is_none(),
        "nothing beyond what was sent"
    );
    peer.finish();
}

#[test]
fn subscribers_that_start_late_get_the_history_then_new_messages() {
    ipc::init_logging();
    const COUNT: u64 = 4;
    let prefix = unique_test_prefix();
    let mut peer = Peer::start(&prefix, COUNT);
    let channels = Channels::new(&prefix, "start-order-test").expect("node");
    let mut s = subscribe_all(&channels);
    // History 1: the last message published before the subscriber existed.
    assert_eq!(
        receive(&mut s.wrench, 1),
        expected(tm::wrench, COUNT..=COUNT)
    );
    assert_eq!(
        receive(&mut s.object, 1),
        expected(tm::object, COUNT..=COUNT)
    );
    assert_eq!(
        receive(&mut s.release, 1),
        expected(tm::release, COUNT..=COUNT)
    );
    assert_eq!(
        receive(&mut s.status, 1),
        expected(tm::host_status, COUNT..=COUNT)
    );
    // The log keeps no history: a logger records from when it connects.
    assert!(receive_within(&mut s.log, 1, Duration::from_millis(100)).is_empty());

    peer.more(COUNT + 1);
    let next = COUNT + 1..=COUNT + 1;
    assert_eq!(
        receive(&mut s.wrench, 1),
        expected(tm::wrench, next.clone())
    );
    assert_eq!(
        receive(&mut s.object, 1),
        expected(tm::object, next.clone())
    );
    assert_eq!(
        receive(&mut s.release, 1),
        expected(tm::release, next.clone())
    );
    assert_eq!(
        receive(&mut s.log, 1),
        expected(tm::controller_log, next.clone())
    );
    assert_eq!(receive(&mut s.status, 1), expected(tm::host_status, next));
    assert_eq!(s.wrench.lost(), 0, "history then the next message: no gap");
    peer.finish();
}

#[test]
fn a_second_publisher_is_refused() {
    ipc::init_logging();
    let prefix = unique_test_prefix();
    let channels = Channels::new(&prefix, "one-publisher-test").expect("node");
    let wrench = channels.wrench().expect("wrench channel");
    let _first = wrench.publisher().expect("first publisher");
    let second = wrench.publisher();
    assert!(second.is_err(), "a second publisher was admitted");
}

/// Messages nobody received are counted, and a prefix's services are gone with its ports.
#[test]
fn undelivered_messages_are_counted_and_services_are_freed() {
    ipc::init_logging();
    let prefix = unique_test_prefix();
    {
        let channels = Channels::new(&prefix, "undelivered-test").expect("node");
        let log = channels.controller_log().expect("log channel");
        let mut publisher = log.publisher().expect("publisher");
        publisher.send(tm::controller_log(1)).expect("send");
        assert_eq!(publisher.undelivered(), 1, "no subscriber yet");
        let subscriber = log.subscriber().expect("subscriber");
        publisher.send(tm::controller_log(2)).expect("send");
        assert_eq!(publisher.undelivered(), 1, "the subscriber got it");
        drop(subscriber);
        publisher.send(tm::controller_log(3)).expect("send");
        assert_eq!(publisher.undelivered(), 2, "the subscriber is gone");
        assert_eq!(
            ipc::services_under(&prefix).expect("list"),
            [format!("{prefix}/controller_log")]
        );
    }
    assert_eq!(
        ipc::services_under(&prefix).expect("list"),
        Vec::<String>::new()
    );
}

#[test]
fn a_full_subscriber_loses_the_oldest_and_counts_the_gap() {
    ipc::init_logging();
    let prefix = unique_test_prefix();
    let channels = Channels::new(&prefix, "overflow-test").expect("node");
    let status = channels.host_status().expect("status channel");
    let mut publisher = status.publisher().expect("publisher");
    let mut subscriber = status.subscriber().expect("subscriber");
    let buffer = ipc::HOST_STATUS.subscriber_buffer as u64;
    let sent = buffer + 5;
    for i in 1..=sent {
        publisher
            .publish(tm::host_status(i))
            .expect("publish never blocks");
    }
    let first = subscriber.receive().expect("receive").expect("a message");
    let mut last = first;
    while let Some(m) = subscriber.receive().expect("receive") {
        last = m;
    }
    assert_eq!(last.header.sequence, sent, "the newest is kept");
    assert_eq!(
        first.header.sequence,
        sent - buffer + 1,
        "the oldest were overwritten"
    );
    assert_eq!(subscriber.lost(), 0, "no gap among those kept");
}

#[test]
fn a_killed_publisher_is_detected_within_the_deadline_and_a_new_one_is_admitted() {
    ipc::init_logging();
    let prefix = unique_test_prefix();
    let mut peer = Peer::start(&prefix, 0);
    let channels = Channels::new(&prefix, "watchdog-test").expect("node");
    let wrench = channels.wrench().expect("wrench channel");
    let mut subscriber = wrench.subscriber().expect("subscriber");
    let deadline = ipc::WRENCH
        .deadline
        .expect("the wrench channel has a deadline");
    peer.command("stream 1000000", "streaming 1000000");

    let (mut received, mut silent_while_streaming) = (0, 0);
    let started = Instant::now();
    while received < 50 {
        assert!(
            started.elapsed() < Duration::from_secs(5),
            "the stream did not arrive"
        );
        match subscriber.wait(deadline).expect("wait") {
            Wake::Notified => {
                while subscriber.receive().expect("receive").is_some() {
                    received += 1;
                }
            }
            Wake::Silent => silent_while_streaming += 1,
        }
    }

    peer.kill();
    let killed = Instant::now();
    while subscriber.wait(deadline).expect("wait") == Wake::Notified {
        while subscriber.receive().expect("receive").is_some() {}
        assert!(
            killed.elapsed() < Duration::from_secs(1),
            "still notified after the kill"
        );
    }
    let detected = killed.elapsed();
    println!(
        "publisher killed: silence reported after {detected:?} (deadline {deadline:?}); \
         {silent_while_streaming} silent waits while streaming"
    );
    assert!(
        detected <= Duration::from_millis(20),
        "detected after {detected:?}"
    );

    // The dead peer holds the channel's one publisher slot until its node is cleaned, which
    // creating the new node does (iceoryx2's own pass, then ours).
    let restarted = Channels::new(&prefix, "watchdog-test-restart").expect("node");
    println!(
        "dead nodes at restart: {} cleaned, {} not cleaned",
        restarted.dead_nodes_cleaned(),
        restarted.dead_nodes_not_cleaned()
    );
    assert_eq!(restarted.dead_nodes_not_cleaned(), 0);
    let channel = restarted.wrench().expect("wrench channel");
    let mut publisher = channel
        .publisher()
        .expect("a new publisher after the dead one");
    publisher.publish(tm::wrench(1)).expect("publish");
    assert!(
        receive(&mut subscriber, 1).len() == 1,
        "the old subscriber hears the new publisher"
    );
}

#[test]
fn latest_takes_the_freshest_and_drops_the_rest() {
    ipc::init_logging();
    let prefix = unique_test_prefix();
    let channels = Channels::new(&prefix, "latest-test").expect("node");
    let object = channels.object().expect("object channel");
    let mut publisher = object.publisher().expect("publisher");
    let mut subscriber = object.subscriber().expect("subscriber");
    assert_eq!(subscriber.latest().expect("receive"), None);
    for i in 1..=3 {
        publisher.publish(tm::object(i)).expect("publish");
    }
    let expected_latest = expected(tm::object, 3..=3);
    assert_eq!(
        subscriber.latest().expect("receive"),
        Some(expected_latest[0])
    );
    assert_eq!(subscriber.last().map(|h| h.sequence), Some(3));
    assert_eq!(
        subscriber.latest().expect("receive"),
        None,
        "the older two were dropped"
    );
    assert_eq!(subscriber.receive().expect("receive"), None);
    publisher.publish(tm::object(4)).expect("publish");
    assert_eq!(
        subscriber.receive().expect("receive"),
        Some(expected(tm::object, 4..=4)[0])
    );
    assert_eq!(subscriber.lost(), 0, "skipping with `latest` is not a loss");
}

#[test]
fn a_watchdog_names_the_channel_of_a_killed_publisher_and_hears_its_successor() {
    ipc::init_logging();
    let prefix = unique_test_prefix();
    let mut peer = Peer::start(&prefix, 0);
    let channels = Channels::new(&prefix, "watchdog-set-test").expect("node");
    let (wrench, object) = (
        channels.wrench().expect("wrench channel"),
        channels.object().expect("object channel"),
    );
    let mut wrench_in = wrench.subscriber().expect("wrench subscriber");
    let mut object_in = object.subscriber().expect("object subscriber");
    let mut watchdog = Watchdog::new().expect("watchdog");
    let w = watchdog.watch(&wrench).expect("watch wrench");
    let o = watchdog.watch(&object).expect("watch object");
    assert_eq!(watchdog.name(w), Some(wrench.name()));
    let deadline = ipc::WRENCH.deadline.expect("wrench deadline");
    // Armed once the stream runs, so start-up is not mistaken for a stall.
    peer.command("stream 1000000", "streaming 1000000");
    let mut watch = watchdog.arm().expect("arm");

    let (mut wrench_seen, mut object_seen, mut waits) = (0, 0, 0);
    let mut last_wrench = Instant::now();
    let streaming = Instant::now();
    while streaming.elapsed() < Duration::from_millis(300) {
        let report = watch.wait(Duration::from_millis(100)).expect("wait");
        waits += 1;
        let missed: Vec<_> = watch.missed(&report).collect();
        assert!(missed.is_empty(), "{missed:?} missed while publishing");
        if report.notified(w) {
            last_wrench = Instant::now();
            while wrench_in.latest().expect("receive").is_some() {
                wrench_seen += 1;
            }
        }
        if report.notified(o) {
            while object_in.latest().expect("receive").is_some() {
                object_seen += 1;
            }
        }
    }
    assert!(
        wrench_seen > 50 && object_seen > 50,
        "{wrench_seen} wrench, {object_seen} object"
    );

    peer.kill();
    let killed = Instant::now();
    let (report, detected) = loop {
        let report = watch.wait(Duration::from_millis(100)).expect("wait");
        if report.notified(w) {
            last_wrench = Instant::now();
            while wrench_in.latest().expect("receive").is_some() {}
        }
        if report.missed(w) {
            break (report, Instant::now());
        }
        assert!(
            killed.elapsed() < Duration::from_secs(2),
            "no miss reported"
        );
    };
    let silence = detected - last_wrench;
    println!(
        "watchdog: wrench deadline ({deadline:?}) missed {silence:?} after the last wrench \
         wake-up, {:?} after the kill; {waits} waits while streaming",
        detected - killed
    );
    assert_eq!(watch.missed(&report).collect::<Vec<_>>(), [wrench.name()]);
    assert!(
        silence + Duration::from_millis(1) >= deadline,
        "early: {silence:?}"
    );
    assert!(silence <= Duration::from_millis(100), "late: {silence:?}");
    let object_deadline = ipc::OBJECT.deadline.expect("object deadline");
    while !watch
        .wait(Duration::from_millis(100))
        .expect("wait")
        .missed(o)
    {
        assert!(
            killed.elapsed() < object_deadline + Duration::from_secs(1),
            "object silence not reported"
        );
    }

    // A new publisher process: its node's start removes the dead one's, which held each
    // channel's one publisher and notifier slot.
    let peer = Peer::start(&prefix, 1);
    let restarted = Instant::now();
    while !watch
        .wait(Duration::from_millis(100))
        .expect("wait")
        .notified(w)
    {
        assert!(
            restarted.elapsed() < Duration::from_secs(2),
            "successor not heard"
        );
    }
    let sample = receive(&mut wrench_in, 1);
    assert_eq!(sample.first().map(|m| m.header.sequence), Some(1));
    peer.finish();
}
