//! `softcatch log`: records the controller log channel (and optionally the wrench channel) to
//! CSV files, every message in order, losses counted (feature `ipc`).
//!
//! The logger is not real-time: it sleeps on the channel's event service
//! ([`softcatch_shm::ipc::Subscriber::wait`]) and then drains everything queued. The controller
//! log channel buffers 2048 records per subscriber (2 s at 1 kHz), so a logger that stalls for
//! less than that — a slow disk flush — loses nothing; a longer stall loses the oldest records
//! (safe overflow: the controller never blocks), and the sequence gaps are counted and reported.
//!
//! It stops after `duration`, or once the publisher has been silent for `until_silent` after
//! the first record (the end of a controller run), whichever comes first.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::{Duration, Instant};

use softcatch_shm::ipc::{Channels, Subscriber, Wake, ZeroCopySend};
use softcatch_shm::{ControllerLog, Message, WrenchSample};

/// When the logger stops.
#[derive(Debug, Clone, Copy)]
pub struct LogSettings {
    /// Longest recording, if any.
    pub duration: Option<Duration>,
    /// Stop once the controller log has been silent this long after its first record.
    pub until_silent: Duration,
    /// Stop (writing everything received so far) once this is set, e.g. by Ctrl-C.
    pub stop: Option<&'static std::sync::atomic::AtomicBool>,
}

/// What one channel's recording got.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ChannelSummary {
    /// Messages written.
    pub records: u64,
    /// Messages lost (sequence gaps).
    pub lost: u64,
    /// First and last sequence numbers written.
    pub sequences: Option<(u64, u64)>,
}

/// The CSV header of the controller log.
pub const CONTROLLER_LOG_HEADER: &str = "stamp_ns,sequence,time,phase,planner_status,\
planner_iterations,flags,ee_x,ee_y,ee_z,ee_vx,ee_vy,ee_vz,des_x,des_y,des_z,des_vx,des_vy,\
des_vz,k_x,k_y,k_z,k_rx,k_ry,k_rz,f_x,f_y,f_z,m_x,m_y,m_z,tau_1,tau_2,tau_3,tau_4,tau_5,tau_6,\
tau_7,obj_x,obj_y,obj_z,obj_vx,obj_vy,obj_vz,catch_time,catch_x,catch_y,catch_z,step_ns";

/// The CSV header of the wrench log.
pub const WRENCH_HEADER: &str = "stamp_ns,sequence,f_x,f_y,f_z,m_x,m_y,m_z,status,device_status";

fn floats(line: &mut String, values: &[f64]) {
    for v in values {
        let _ = write!(line, ",{v}");
    }
}

/// One controller log record as a CSV line (without the newline). Floats are printed in
/// Rust's shortest round-trip form, so the file reads back bit for bit.
pub fn controller_log_row(r: &ControllerLog) -> String {
    let mut s = format!(
        "{},{},{},{},{},{},{}",
        r.header.stamp_ns,
        r.header.sequence,
        r.time,
        r.phase,
        r.planner_status,
        r.planner_iterations,
        r.flags
    );
    for v in [
        &r.ee_position[..],
        &r.ee_velocity,
        &r.desired_position,
        &r.desired_velocity,
        &r.stiffness,
        &r.force,
        &r.torque,
        &r.tau,
        &r.object_position,
        &r.object_velocity,
    ] {
        floats(&mut s, v);
    }
    let _ = write!(s, ",{}", r.catch_time);
    floats(&mut s, &r.catch_position);
    let _ = write!(s, ",{}", r.step_ns);
    s
}

/// One wrench sample as a CSV line (without the newline).
pub fn wrench_row(w: &WrenchSample) -> String {
    let mut s = format!("{},{}", w.header.stamp_ns, w.header.sequence);
    floats(&mut s, &w.force);
    floats(&mut s, &w.torque);
    let _ = write!(s, ",{},{}", w.status, w.device_status);
    s
}

/// Errors of a logger run, naming the file or channel.
pub type LogError = Box<dyn std::error::Error>;

struct Sink<T: Message + ZeroCopySend> {
    subscriber: Subscriber<T>,
    out: BufWriter<File>,
    row: fn(&T) -> String,
    summary: ChannelSummary,
    path: String,
}

impl<T: Message + ZeroCopySend> Sink<T> {
    fn new(
        subscriber: Subscriber<T>,
        path: &Path,
        header: &str,
        row: fn(&T) -> String,
    ) -> Result<Self, LogError> {
        let shown = path.display().to_string();
        let file = File::create(path).map_err(|e| format!("cannot create {shown}: {e}"))?;
        let mut out = BufWriter::with_capacity(1 << 20, file);
        writeln!(out, "{header}").map_err(|e| format!("{shown}: {e}"))?;
        Ok(Self {
            subscriber,
            out,
            row,
            summary: ChannelSummary::default(),
            path: shown,
        })
    }

    /// Writes everything queued; returns how many were written.
    fn drain(&mut self) -> Result<u64, LogError> {
        let mut n = 0;
        while let Some(m) = self.subscriber.receive()? {
            writeln!(self.out, "{}", (self.row)(&m)).map_err(|e| format!("{}: {e}", self.path))?;
            let seq = m.header().sequence;
            self.summary.sequences = Some(match self.summary.sequences {
                Some((first, _)) => (first, seq),
                None => (seq, seq),
            });
            n += 1;
        }
        self.summary.records += n;
        self.summary.lost = self.subscriber.lost();
        Ok(n)
    }

    fn finish(mut self) -> Result<ChannelSummary, LogError> {
        self.drain()?;
        self.out
            .flush()
            .map_err(|e| format!("{}: {e}", self.path))?;
        Ok(self.summary)
    }
}

/// Records the controller log of the channels under `prefix` into `out` (and the wrench
/// channel into `wrench_out`) until `settings` say stop. `ready` is called once subscribed.
pub fn record(
    prefix: &str,
    out: &Path,
    wrench_out: Option<&Path>,
    settings: &LogSettings,
    ready: impl FnOnce(&str),
) -> Result<(ChannelSummary, Option<ChannelSummary>), LogError> {
    let channels = Channels::new(prefix, "softcatch-log")?;
    let log_channel = channels.controller_log()?;
    let mut log = Sink::new(
        log_channel.subscriber()?,
        out,
        CONTROLLER_LOG_HEADER,
        controller_log_row,
    )?;
    let wrench_channel = match wrench_out {
        Some(_) => Some(channels.wrench()?),
        None => None,
    };
    let mut wrench = match (&wrench_channel, wrench_out) {
        (Some(c), Some(path)) => Some(Sink::new(c.subscriber()?, path, WRENCH_HEADER, wrench_row)?),
        _ => None,
    };
    ready(log_channel.name());
    let start = Instant::now();
    let mut last_record: Option<Instant> = None;
    loop {
        let wake = log.subscriber.wait(Duration::from_millis(20))?;
        let now = Instant::now();
        if log.drain()? > 0 {
            last_record = Some(now);
        }
        if let Some(w) = &mut wrench {
            w.drain()?;
        }
        if settings.duration.is_some_and(|d| now - start >= d)
            || settings
                .stop
                .is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed))
        {
            break;
        }
        if wake == Wake::Silent && last_record.is_some_and(|t| now - t >= settings.until_silent) {
            break;
        }
    }
    let log = log.finish()?;
    let wrench = wrench.map(Sink::finish).transpose()?;
    Ok((log, wrench))
}
