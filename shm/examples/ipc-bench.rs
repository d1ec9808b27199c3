//! Timing of the iceoryx2 channels at 1 kHz (feature `ipc`), against the targets of the
//! shared-memory issue:
//!
//! ```text
//! cargo run --release -p softcatch-shm --features ipc --example ipc-bench [--json] [--count N]
//! ```
//!
//! Three phases of `N` (default 2000) wrench samples each:
//!
//! 1. at 1 kHz to an echoing process that sleeps on the channel's event and sends each sample
//!    straight back: **publish** ([`Publisher::publish`], copy into shared memory then
//!    notify) and the **one-way latency** with event wake-up, as half the round trip;
//! 2. the same, with publish's two parts timed separately: **send** ([`Publisher::send`], the
//!    publish without the notify) and **notify** ([`Publisher::notify`]);
//! 3. in this process alone: notify when no process sleeps on it (the system call without the
//!    wake-up), send at 1 kHz with no other process, and send back to back.
//!
//! Each figure is the median, the 99th percentile and the worst case, in µs; `--json` prints
//! one JSON object instead of the table. The far end is this executable again, started as
//! `ipc-bench echo FROM TO N`: it runs [`ipc::echo`], the loop of `softcatch-shm-peer echo`,
//! since `cargo run --example` does not build the crate's binaries.
//!
//! # Where the publish time goes
//!
//! On the development machine (a shared 2-core VM, everything pinned to one core with
//! `taskset -c 0`), publish took 15–18 µs median against the 5 µs target, while the one-way
//! latency met its targets (16–19 µs median, 28–117 µs p99). Of the publish:
//! - **notify** is 10–13 µs: a `sendto` on a Unix datagram socket per listener that consumed
//!   its last notification (6.5–7.4 µs with no process to wake), plus waking the echo
//!   process, which on a shared core may run before `sendto` returns. The rare multi-ms worst
//!   cases are this call being preempted on the shared core.
//! - **send** is 4.3–5.0 µs at 1 kHz but 0.2 µs back to back: the same loan, copy of the
//!   sample and queue push, all in user space, most likely run cold after each 1 ms sleep
//!   (caches, TLB, the CPU's idle state). Without the echo process it is the same
//!   (4.4–4.6 µs), so it is not the other process evicting the caches.
//!
//! So a publisher whose readers all poll (the 1 kHz loop reads with [`Subscriber::latest`])
//! saves most of the cost with [`Publisher::send`]; a reader that sleeps, or an
//! [`ipc::Watch`], needs the notify.
//!
//! [`Publisher::publish`]: softcatch_shm::ipc::Publisher::publish
//! [`Publisher::send`]: softcatch_shm::ipc::Publisher::send
//! [`Publisher::notify`]: softcatch_shm::ipc::Publisher::notify
//! [`Subscriber::latest`]: softcatch_shm::ipc::Subscriber::latest
//! [`ipc::echo`]: softcatch_shm::ipc::echo
//! [`ipc::Watch`]: softcatch_shm::ipc::Watch

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use softcatch_shm::ipc::{self, Channels, IpcError, Wake, test_messages as tm};

/// Targets of the issue, in µs.
const TARGET_LATENCY_MEDIAN: f64 = 30.0;
const TARGET_LATENCY_P99: f64 = 150.0;
const TARGET_PUBLISH_MEDIAN: f64 = 5.0;
/// Round trips before the measured ones: page faults and first connections.
const WARM_UP: u64 = 50;
const PERIOD: Duration = Duration::from_millis(1);

/// Median, 99th percentile and worst case of one quantity, in µs.
#[derive(Debug, Clone, Copy)]
struct Summary {
    median: f64,
    p99: f64,
    max: f64,
}

impl Summary {
    fn of(samples: &mut [Duration]) -> Self {
        samples.sort_unstable();
        let at = |q: f64| {
            let i = ((samples.len().saturating_sub(1)) as f64 * q).round() as usize;
            samples.get(i).map_or(f64::NAN, |d| d.as_secs_f64() * 1e6)
        };
        Self {
            median: at(0.5),
            p99: at(0.99),
            max: at(1.0),
        }
    }

    fn json(&self) -> String {
        format!(
            r#"{{"median_us":{:.3},"p99_us":{:.3},"max_us":{:.3}}}"#,
            self.median, self.p99, self.max
        )
    }
}

#[derive(Debug)]
struct Report {
    count: usize,
    publish: Summary,
    one_way: Summary,
    send: Summary,
    notify: Summary,
    notify_no_wake: Summary,
    send_alone: Summary,
    send_warm: Summary,
}

/// Sleeps to the next 1 kHz tick.
fn tick(next: &mut Instant) {
    *next += PERIOD;
    std::thread::sleep(next.saturating_duration_since(Instant::now()));
}

fn start_echo(ping: &str, pong: &str, count: u64) -> Result<Child, String> {
    let me = std::env::current_exe().map_err(|e| format!("own path: {e}"))?;
    let mut child = Command::new(me)
        .args(["echo", ping, pong, &count.to_string()])
        .stdout(Stdio::piped())
        .spawn()
        .map_err(|e| format!("start the echo process: {e}"))?;
    let mut line = String::new();
    let stdout = child.stdout.take().ok_or("echo stdout not piped")?;
    BufReader::new(stdout)
        .read_line(&mut line)
        .map_err(|e| format!("read the echo process: {e}"))?;
    if line.trim() != "echoing" {
        return Err(format!("the echo process said {line:?}"));
    }
    Ok(child)
}

fn run(count: u64) -> Result<Report, String> {
    let ipc_err = |e: IpcError| e.to_string();
    let (ping, pong) = (ipc::unique_test_prefix(), ipc::unique_test_prefix());
    let (channels_out, channels_in) = (
        Channels::new(&ping, "ipc-bench-ping").map_err(ipc_err)?,
        Channels::new(&pong, "ipc-bench-pong").map_err(ipc_err)?,
    );
    let (out, back) = (
        channels_out.wrench().map_err(ipc_err)?,
        channels_in.wrench().map_err(ipc_err)?,
    );
    let mut publisher = out.publisher().map_err(ipc_err)?;
    let mut subscriber = back.subscriber().map_err(ipc_err)?;
    let mut child = start_echo(&ping, &pong, WARM_UP + 2 * count)?;

    // Waits for the echo of sample `i`.
    let mut pong_of = |i: u64| -> Result<(), String> {
        loop {
            if subscriber
                .wait(Duration::from_millis(100))
                .map_err(ipc_err)?
                == Wake::Silent
            {
                return Err(format!("echo {i} lost"));
            }
            if subscriber.receive().map_err(ipc_err)?.is_some() {
                return Ok(());
            }
        }
    };

    let n = count as usize;
    let (mut publish, mut one_way) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let (mut send, mut notify) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let mut next = Instant::now();
    for i in 0..WARM_UP + count {
        tick(&mut next);
        let sent = Instant::now();
        publisher.publish(tm::wrench(i)).map_err(ipc_err)?;
        let published = sent.elapsed();
        pong_of(i)?;
        if i >= WARM_UP {
            publish.push(published);
            one_way.push(sent.elapsed() / 2);
        }
    }
    for i in WARM_UP + count..WARM_UP + 2 * count {
        tick(&mut next);
        let started = Instant::now();
        publisher.send(tm::wrench(i)).map_err(ipc_err)?;
        let sent = Instant::now();
        publisher.notify().map_err(ipc_err)?;
        let notified = Instant::now();
        pong_of(i)?;
        send.push(sent - started);
        notify.push(notified - sent);
    }
    let status = child
        .wait()
        .map_err(|e| format!("wait for the echo: {e}"))?;
    if !status.success() {
        return Err(format!("the echo process exited with {status}"));
    }

    // Phase 3, in this process: the notify's system call when no one sleeps on it, and send
    // back to back with warm caches.
    let local = Channels::new(&ipc::unique_test_prefix(), "ipc-bench-local").map_err(ipc_err)?;
    let local = local.wrench().map_err(ipc_err)?;
    let mut local_publisher = local.publisher().map_err(ipc_err)?;
    let mut local_subscriber = local.subscriber().map_err(ipc_err)?;
    let (mut notify_no_wake, mut send_warm) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let mut send_alone = Vec::with_capacity(n);
    for i in 0..count {
        tick(&mut next);
        let started = Instant::now();
        local_publisher.send(tm::wrench(i)).map_err(ipc_err)?;
        let sent = Instant::now();
        local_publisher.notify().map_err(ipc_err)?;
        send_alone.push(sent - started);
        notify_no_wake.push(sent.elapsed());
        // Consumed, so the next notify makes the system call again.
        local_subscriber.wait(Duration::ZERO).map_err(ipc_err)?;
        local_subscriber.latest().map_err(ipc_err)?;
    }
    for i in 0..count {
        let started = Instant::now();
        local_publisher.send(tm::wrench(i)).map_err(ipc_err)?;
        send_warm.push(started.elapsed());
        local_subscriber.latest().map_err(ipc_err)?;
    }
    Ok(Report {
        count: n,
        publish: Summary::of(&mut publish),
        one_way: Summary::of(&mut one_way),
        send: Summary::of(&mut send),
        notify: Summary::of(&mut notify),
        notify_no_wake: Summary::of(&mut notify_no_wake),
        send_alone: Summary::of(&mut send_alone),
        send_warm: Summary::of(&mut send_warm),
    })
}

fn verdict(value: f64, target: f64) -> &'static str {
    if value <= target { "met" } else { "MISSED" }
}

fn print_table(r: &Report) {
    println!(
        "iceoryx2 channels at 1 kHz, {} samples per phase (µs)",
        r.count
    );
    println!("{:<36} {:>9} {:>9} {:>9}", "", "median", "p99", "max");
    let row = |name: &str, s: &Summary| {
        println!("{name:<36} {:>9.2} {:>9.2} {:>9.2}", s.median, s.p99, s.max);
    };
    row("publish (send + notify)", &r.publish);
    row("one-way latency (round trip / 2)", &r.one_way);
    row("send only (publish without notify)", &r.send);
    row("notify only", &r.notify);
    row("notify, no process woken", &r.notify_no_wake);
    row("send at 1 kHz, no other process", &r.send_alone);
    row("send back to back (warm caches)", &r.send_warm);
    println!();
    println!(
        "target publish median <= {TARGET_PUBLISH_MEDIAN} µs: {}",
        verdict(r.publish.median, TARGET_PUBLISH_MEDIAN)
    );
    println!(
        "target latency median <= {TARGET_LATENCY_MEDIAN} µs: {}",
        verdict(r.one_way.median, TARGET_LATENCY_MEDIAN)
    );
    println!(
        "target latency p99 <= {TARGET_LATENCY_P99} µs: {}",
        verdict(r.one_way.p99, TARGET_LATENCY_P99)
    );
}

fn print_json(r: &Report) {
    println!(
        r#"{{"count":{},"publish":{},"one_way_latency":{},"send":{},"notify":{},"notify_no_wake":{},"send_alone":{},"send_warm":{},"targets":{{"publish_median_us":{TARGET_PUBLISH_MEDIAN},"latency_median_us":{TARGET_LATENCY_MEDIAN},"latency_p99_us":{TARGET_LATENCY_P99}}}}}"#,
        r.count,
        r.publish.json(),
        r.one_way.json(),
        r.send.json(),
        r.notify.json(),
        r.notify_no_wake.json(),
        r.send_alone.json(),
        r.send_warm.json()
    );
}

/// The echo role: `ipc-bench echo FROM TO COUNT`.
fn echo(from: &str, to: &str, count: u64) -> Result<(), IpcError> {
    let (inbound, outbound) = (
        Channels::new(from, "ipc-bench-echo-in")?,
        Channels::new(to, "ipc-bench-echo-out")?,
    );
    let (inbound, outbound) = (inbound.wrench()?, outbound.wrench()?);
    let mut subscriber = inbound.subscriber()?;
    let mut publisher = outbound.publisher()?;
    println!("echoing");
    ipc::echo(
        &mut subscriber,
        &mut publisher,
        count,
        Duration::from_secs(5),
    )
}

fn main() -> ExitCode {
    ipc::init_logging();
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let [role, from, to, count] = args.as_slice()
        && role == "echo"
    {
        let Ok(count) = count.parse() else {
            eprintln!("ipc-bench echo: bad count {count:?}");
            return ExitCode::from(2);
        };
        return match echo(from, to, count) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("ipc-bench echo: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let (mut json, mut count) = (false, 2000u64);
    let mut it = args.iter();
    while let Some(arg) = it.next() {
        match arg.as_str() {
            "--json" => json = true,
            "--count" => match it.next().and_then(|c| c.parse().ok()) {
                Some(c) if c > 0 => count = c,
                _ => {
                    eprintln!("ipc-bench: --count needs a positive number");
                    return ExitCode::from(2);
                }
            },
            other => {
                eprintln!(
                    "ipc-bench: unknown argument {other:?}; usage: ipc-bench [--json] [--count N]"
                );
                return ExitCode::from(2);
            }
        }
    }
    match run(count) {
        Ok(report) if json => print_json(&report),
        Ok(report) => print_table(&report),
        Err(e) => {
            eprintln!("ipc-bench: {e}");
            return ExitCode::FAILURE;
        }
    }
    ExitCode::SUCCESS
}
