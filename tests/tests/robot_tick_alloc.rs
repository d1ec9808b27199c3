//! The robot bridge's 1 kHz callback body (`softcatch_host::robot::ControlTick::tick`) under the
//! counting allocator: a whole catch on the fixture — release trigger and wrench samples
//! through real shared-memory channels, log records into the forwarder's queue, the state built
//! with franka-rs's FR3 model — without one heap allocation inside a tick (feature `robot`).
#![cfg(feature = "robot")]

use std::time::Duration;

use softcatch_core::Vector7;
use softcatch_core::catcher::{CatcherConfig, Method, Phase};
use softcatch_fixtures::plant::{Plant, PlantConfig};
use softcatch_host::config::RobotConfig;
use softcatch_host::robot::{ControlTick, LogQueue, Realtime, RunOptions, TickChannels};
use softcatch_host::sim::{Scenario, build_catcher, load_model};
use softcatch_shm::ipc::{Channels, unique_test_prefix};
use softcatch_shm::{Header, ReleaseSource, ReleaseTrigger, WrenchSample};
use softcatch_tests::alloc::count_allocations;

fn now_ns() -> u64 {
    use softcatch_host::netft::{Clock, MonotonicClock};
    MonotonicClock.now_ns()
}

#[test]
fn a_catch_through_the_bridge_tick_allocates_nothing() {
    softcatch_shm::ipc::init_logging();
    let scenario = Scenario {
        method: Method::VmVic,
        ..Scenario::default()
    };
    let plant_config: PlantConfig = scenario.plant_config().unwrap();
    let mut plant = Plant::new(plant_config).unwrap();
    // The ticks run back to back on a shared machine: a preemption between publishing a
    // wrench sample and the tick must not fault the catch this test is not about.
    let config = CatcherConfig {
        wrench_max_age: 0.5,
        ..CatcherConfig::default()
    };
    let catcher = build_catcher(
        &scenario,
        &config,
        &plant_config,
        Some(load_model(None).unwrap()),
    )
    .unwrap();
    let prefix = unique_test_prefix();
    let options = RunOptions {
        address: String::new(),
        realtime: Realtime::Ignore,
        catcher: *catcher.config(),
        robot: RobotConfig::default(),
        model: None,
        prefix: prefix.clone(),
        duration: Some(1.5),
        recover: false,
        virtual_drop: None,
        sensor_timeout: Duration::from_secs(1),
    };
    let model = franka::Model::from_urdf(franka::model::FR3_URDF).unwrap();
    let mut tick = ControlTick::new(catcher, model, &options);
    let channels = Channels::new(&prefix, "tick-alloc-test").unwrap();
    let mut wrench = channels.wrench().unwrap().publisher().unwrap();
    let mut release = channels.release().unwrap().publisher().unwrap();
    // Opened after the publishers, as `softcatch run` opens them after waiting for the sensor:
    // the connections are made here, not in a tick.
    let mut io = TickChannels::open(&channels).unwrap();
    let mut queue: Box<LogQueue> = Box::default();
    let (mut log, mut log_out) = queue.split();
    let mut logged = 0;

    let mut trigger = ReleaseTrigger::now(Header::new(now_ns(), 1), ReleaseSource::Simulation);
    trigger.position = plant_config.ball0.position.into();
    trigger.valid = ReleaseTrigger::VALID_POSITION;
    release.publish(trigger).unwrap();

    let mut phases = Vec::new();
    let mut allocations = 0;
    let mut ticks = 0;
    let mut torque = Vector7::zeros();
    for k in 0..1500u64 {
        let obs = *plant.observation();
        let w = obs.wrench;
        wrench
            .publish(WrenchSample::new(
                Header::new(now_ns(), k + 1),
                w.force.into(),
                w.torque.into(),
            ))
            .unwrap();
        let state = franka::RobotState {
            q: obs.robot.q.into(),
            dq: obs.robot.dq.into(),
            tau_J: obs.robot.tau_j.into(),
            time: franka::Duration::from_millis(k),
            control_command_success_rate: 1.0,
            ..Default::default()
        };
        let period = franka::Duration::from_millis(u64::from(k > 0));
        let (out, n) = count_allocations(|| tick.tick(&mut io, &mut log, &state, period, false));
        while log_out.dequeue().is_some() {
            logged += 1;
        }
        allocations += n;
        ticks += 1;
        assert!(out.tau_J.iter().all(|t| t.is_finite()));
        torque = Vector7::from(out.tau_J);
        let phase = tick.output().phase;
        if phases.last() != Some(&phase) {
            phases.push(phase);
        }
        plant.step(Some(&torque));
    }
    let report = tick.report(0.0);
    println!(
        "phases {phases:?}, {ticks} ticks, callback median {:.1} µs, max {:.1} µs, last torque {torque:?}",
        report.callback_us.0, report.callback_us.2
    );
    assert_eq!(
        allocations, 0,
        "the callback body allocated {allocations} time(s)"
    );
    assert_eq!(
        report.log_records,
        (1500, 0),
        "every tick's record was queued"
    );
    assert_eq!(logged, 1500, "and came out of the queue");
    assert!(report.fault.is_none(), "{:?}", report.fault);
    // The release trigger came through the channel and the plate took the ball.
    assert!(phases.contains(&Phase::PreCatch), "{phases:?}");
    assert!(phases.contains(&Phase::PostCatch), "{phases:?}");
}
