//! `softcatch log` (feature `ipc`): a 10 s run at 1 kHz from a publisher in this process is
//! recorded by the logger process with every tick, in order, field for field, none lost.
#![cfg(feature = "ipc")]

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

use softcatch_shm::ipc::{Channels, test_messages as tm, unique_test_prefix};

#[test]
fn a_ten_second_run_at_1_khz_has_every_tick() {
    let prefix = unique_test_prefix();
    let dir = std::env::temp_dir().join(format!("softcatch-log-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("log.csv");
    let mut logger = Command::new(env!("CARGO_BIN_EXE_softcatch"))
        .args(["log", "--prefix", &prefix, "--until-silent", "0.5", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .spawn()
        .expect("start softcatch log");
    let mut stdout = BufReader::new(logger.stdout.take().unwrap());
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    assert!(line.starts_with("logging "), "{line}");

    softcatch_shm::ipc::init_logging();

    let channels = Channels::new(&prefix, "logger-test").unwrap();
    let mut publisher = channels.controller_log().unwrap().publisher().unwrap();
    let n = 10_000u64;
    for i in 0..n {
        publisher.publish(tm::controller_log(i)).unwrap();
        std::thread::sleep(Duration::from_micros(1000));
    }
    let status = logger.wait().unwrap();
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stdout, &mut rest).unwrap();
    println!("{rest}");
    assert!(status.success());
    assert!(
        rest.contains(&format!("controller log: {n} records, 0 lost")),
        "{rest}"
    );

    let csv = std::fs::read_to_string(&out).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len() as u64, n);
    for (i, r) in rows.iter().enumerate() {
        let sent = tm::controller_log(i as u64);
        assert_eq!(r.len(), header.len(), "row {i}");
        assert_eq!(r[col("sequence")], (i + 1).to_string(), "row {i}");
        assert_eq!(r[col("time")].parse::<f64>().unwrap(), sent.time, "row {i}");
        assert_eq!(
            r[col("tau_7")].parse::<f64>().unwrap(),
            sent.tau[6],
            "row {i}"
        );
        assert_eq!(
            r[col("catch_z")].parse::<f64>().unwrap(),
            sent.catch_position[2]
        );
        assert_eq!(r[col("step_ns")], sent.step_ns.to_string());
    }
}
