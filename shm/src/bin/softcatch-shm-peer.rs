//! The other process of softcatch-shm's cross-process tests (feature `ipc`).
//!
//! `softcatch-shm-peer PREFIX COUNT` opens every channel under `PREFIX`, publishes messages
//! 1..=COUNT of each from `ipc::test_messages`, prints `published COUNT` and then serves
//! standard input: each line `more` publishes the next message of every channel and prints
//! `published N`; `stream N` prints `streaming N` and publishes the next N messages of every
//! channel at about 1 kHz; end of input exits. While idle it keeps the publishers'
//! connections up to date, so late subscribers get the history.
//!
//! `softcatch-shm-peer echo FROM TO COUNT` republishes the wrench samples of `FROM` on `TO`
//! until COUNT were echoed: the far end of the latency measurement.

use std::io::{BufRead, Write};
use std::sync::mpsc;
use std::time::Duration;

use softcatch_shm::ipc::{self, Channels, IpcError, test_messages as tm};

struct Publishers {
    wrench: ipc::Publisher<softcatch_shm::WrenchSample>,
    object: ipc::Publisher<softcatch_shm::ObjectObservation>,
    release: ipc::Publisher<softcatch_shm::ReleaseTrigger>,
    log: ipc::Publisher<softcatch_shm::ControllerLog>,
    status: ipc::Publisher<softcatch_shm::HostStatus>,
}

impl Publishers {
    fn publish(&mut self, i: u64) -> Result<(), IpcError> {
        self.wrench.publish(tm::wrench(i))?;
        self.object.publish(tm::object(i))?;
        self.release.publish(tm::release(i))?;
        self.log.publish(tm::controller_log(i))?;
        self.status.publish(tm::host_status(i))?;
        Ok(())
    }

    fn update_connections(&self) -> Result<(), IpcError> {
        self.wrench.update_connections()?;
        self.object.update_connections()?;
        self.release.update_connections()?;
        self.log.update_connections()?;
        self.status.update_connections()
    }
}

fn run(prefix: &str, count: u64) -> Result<(), IpcError> {
    let channels = Channels::new(prefix, "softcatch-shm-peer")?;
    let (wrench, object, release, log, status) = (
        channels.wrench()?,
        channels.object()?,
        channels.release()?,
        channels.controller_log()?,
        channels.host_status()?,
    );
    let mut publishers = Publishers {
        wrench: wrench.publisher()?,
        object: object.publisher()?,
        release: release.publisher()?,
        log: log.publisher()?,
        status: status.publisher()?,
    };
    for i in 1..=count {
        publishers.publish(i)?;
    }
    let mut next = count + 1;
    say(&format!("published {count}"));

    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let mut to_stream = 0u64;
    loop {
        match rx.recv_timeout(Duration::from_millis(1)) {
            Ok(line) if line.trim() == "more" => {
                publishers.publish(next)?;
                say(&format!("published {next}"));
                next += 1;
            }
            Ok(line) if line.trim().starts_with("stream ") => {
                match line.trim()["stream ".len()..].parse::<u64>() {
                    Ok(n) => {
                        to_stream = n;
                        say(&format!("streaming {n}"));
                    }
                    Err(_) => eprintln!("softcatch-shm-peer: bad count in {line:?}"),
                }
            }
            Ok(other) => eprintln!("softcatch-shm-peer: ignoring {other:?}"),
            Err(mpsc::RecvTimeoutError::Timeout) if to_stream > 0 => {
                publishers.publish(next)?;
                next += 1;
                to_stream -= 1;
            }
            Err(mpsc::RecvTimeoutError::Timeout) => publishers.update_connections()?,
            Err(mpsc::RecvTimeoutError::Disconnected) => return Ok(()),
        }
    }
}

fn say(line: &str) {
    let mut out = std::io::stdout().lock();
    // A closed stdout means the test is gone; the next stdin read ends the process.
    let _ = writeln!(out, "{line}").and_then(|()| out.flush());
}

/// Echoes wrench samples from `from/wrench` to `to/wrench` as they arrive, sleeping on the
/// channel's event between them, until `count` were echoed.
fn echo(from: &str, to: &str, count: u64) -> Result<(), IpcError> {
    let (inbound, outbound) = (
        Channels::new(from, "softcatch-shm-peer-echo-in")?,
        Channels::new(to, "softcatch-shm-peer-echo-out")?,
    );
    let (inbound, outbound) = (inbound.wrench()?, outbound.wrench()?);
    let mut subscriber = inbound.subscriber()?;
    let mut publisher = outbound.publisher()?;
    say("echoing");
    ipc::echo(
        &mut subscriber,
        &mut publisher,
        count,
        Duration::from_secs(5),
    )
}

fn main() -> std::process::ExitCode {
    ipc::init_logging();
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize| args.get(i).map(String::as_str);
    let count = |i: usize| arg(i).and_then(|c| c.parse::<u64>().ok());
    let result = match (arg(1), arg(2), arg(3)) {
        (Some("echo"), Some(from), Some(to)) if count(4).is_some() => {
            echo(from, to, count(4).unwrap_or_default())
        }
        (Some(prefix), _, None) if count(2).is_some() => run(prefix, count(2).unwrap_or_default()),
        _ => {
            eprintln!("usage: softcatch-shm-peer PREFIX COUNT | echo FROM_PREFIX TO_PREFIX COUNT");
            return std::process::ExitCode::from(2);
        }
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("softcatch-shm-peer: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
