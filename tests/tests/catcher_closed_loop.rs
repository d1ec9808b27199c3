//! The catching phase machine in closed loop on the simulated Panda: each method on the
//! fixture's 27 cm drop of a 0.5 kg ball, zero allocation across a whole catch, and bad inputs
//! that latch the fault hold with finite, rate-limited torques.
//!
//! The object information is the fixture's ground-truth ball state each tick (a perfect
//! tracker), fed as a fresh ballistic estimate until the catcher leaves PreCatch.

use softcatch_core::catcher::{
    Catcher, CatcherConfig, CatcherError, FaultReason, Method, ObjectObservation,
    PLANNER_WORK_BUDGET_4MS, Phase, Status, TickInput, TickOutput,
};
use softcatch_core::contact::ContactConfig;
use softcatch_core::learn::{HumanVariableStiffness, Kmp};
use softcatch_core::plan::PlannerConfig;
use softcatch_core::predict::{Ballistic, GRAVITY};
use softcatch_core::{InputError, Vector7};
use softcatch_fixtures::{Observation, Plant, PlantConfig, RunStatus};
use softcatch_tests::alloc::count_allocations;

fn model() -> (Kmp, HumanVariableStiffness) {
    softcatch_host::sim::load_model(None).expect("the shipped post-catch model loads")
}

/// The fixture's plate as the contact detector's configuration.
fn contact_for(plant: &PlantConfig) -> ContactConfig {
    plant.tool.contact_config()
}

fn catcher(method: Method, plant: &PlantConfig) -> Box<Catcher> {
    catcher_with(method, plant, CatcherConfig::default().planner)
}

fn catcher_with(method: Method, plant: &PlantConfig, planner: PlannerConfig) -> Box<Catcher> {
    let config = CatcherConfig {
        method,
        contact: contact_for(plant),
        planner,
        ..CatcherConfig::default()
    };
    let model = (method != Method::FpIc).then(model);
    Box::new(Catcher::new(config, model).unwrap())
}

/// The tick input from an observation; the ball's true state as object information if `object`.
fn input(obs: &Observation, object: bool) -> TickInput {
    TickInput {
        robot: obs.robot,
        wrench: obs.wrench,
        wrench_time: obs.robot.time,
        object: object.then(|| ObjectObservation {
            ballistic: Ballistic::new(obs.truth.ball.position, obs.truth.ball.velocity, GRAVITY)
                .unwrap(),
            time: obs.robot.time,
        }),
    }
}

/// What a closed-loop catch measured.
#[derive(Debug)]
struct Catch {
    /// Final plant status.
    status: RunStatus,
    /// Final catcher phase.
    phase: Phase,
    /// The last non-nominal status, if any.
    fault: Option<Status>,
    /// The ball is on the plate at the end (in contact, the run not ended).
    ball_on_plate: bool,
    /// Ball centre minus plate centre, horizontally, at the end, m.
    ball_offset: f64,
    /// Ball speed relative to the plate at the end, m/s (rolling).
    ball_rolling_speed: f64,
    /// Largest |F| read by the wrist sensor, N.
    sensor_force_max: f64,
    /// Largest true ball–plate contact force, N.
    contact_force_max: f64,
    /// EE minus ball velocity (z) on the tick before the ball first touched, m/s.
    relative_velocity_at_impact: Option<f64>,
    /// The catcher's last predicted relative velocity (z) before contact, m/s.
    predicted_relative_velocity: Option<f64>,
    /// Tick the contact was declared.
    post_catch_at: Option<usize>,
    /// Tick Hold was entered.
    hold_at: Option<usize>,
    /// Allocation events inside `step`.
    allocations: u64,
    /// Largest distance between the desired and the measured EE position in PreCatch, m.
    pre_catch_tracking_error: f64,
    /// Smallest twist scale the catcher reported in PreCatch (1 = never slowed by the
    /// joint-speed bound).
    pre_catch_twist_scale: f64,
}

fn run_catch(method: Method, ticks: usize) -> Catch {
    run_catch_with(method, ticks, CatcherConfig::default().planner)
}

fn run_catch_with(method: Method, ticks: usize, planner: PlannerConfig) -> Catch {
    let config = PlantConfig::default();
    let mut plant = Plant::new(config).unwrap();
    let mut c = catcher_with(method, &config, planner);
    let mut out = TickOutput::default();
    let mut r = Catch {
        status: RunStatus::Running,
        phase: Phase::Idle,
        fault: None,
        ball_on_plate: false,
        ball_offset: f64::NAN,
        ball_rolling_speed: f64::NAN,
        sensor_force_max: 0.0,
        contact_force_max: 0.0,
        relative_velocity_at_impact: None,
        predicted_relative_velocity: None,
        post_catch_at: None,
        hold_at: None,
        allocations: 0,
        pre_catch_twist_scale: 1.0,
        pre_catch_tracking_error: 0.0,
    };
    let mut obs = *plant.observation();
    for tick in 0..ticks {
        let in_flight = matches!(c.phase(), Phase::Idle | Phase::PreCatch);
        let tick_input = input(&obs, in_flight);
        let (status, n) = count_allocations(|| c.step(&tick_input, &mut out));
        r.allocations += n;
        if status != Status::Nominal {
            r.fault = Some(status);
        }
        if in_flight && let Some(v) = out.relative_velocity {
            r.predicted_relative_velocity = Some(v.z);
        }
        if out.phase == Phase::PreCatch {
            r.pre_catch_twist_scale = r.pre_catch_twist_scale.min(out.twist_scale);
            let e = (out.desired_pose.position - obs.robot.ee_pose.position).norm();
            r.pre_catch_tracking_error = r.pre_catch_tracking_error.max(e);
        }
        assert!(out.damping.iter().all(|d| d.is_finite()), "tick {tick}");
        if out.phase == Phase::PostCatch && r.post_catch_at.is_none() {
            r.post_catch_at = Some(tick);
        }
        if out.phase == Phase::Hold && r.hold_at.is_none() {
            r.hold_at = Some(tick);
        }
        let before = obs;
        obs = *plant.step(Some(&out.torque));
        if obs.truth.in_contact && r.relative_velocity_at_impact.is_none() {
            r.relative_velocity_at_impact =
                Some(before.truth.ee_twist.linear.z - before.truth.ball.velocity.z);
        }
        r.sensor_force_max = r.sensor_force_max.max(obs.wrench.force.norm());
        r.contact_force_max = r.contact_force_max.max(obs.truth.contact_force.norm());
        if obs.status != RunStatus::Running {
            break;
        }
    }
    r.status = obs.status;
    r.phase = c.phase();
    r.ball_on_plate = obs.status == RunStatus::Running && obs.truth.in_contact;
    let offset = obs.truth.ball.position - obs.truth.ee_pose.position;
    r.ball_offset = offset.xy().norm();
    r.ball_rolling_speed = (obs.truth.ball.velocity - obs.truth.ee_twist.linear).norm();
    r
}

fn report(method: Method, r: &Catch) {
    println!(
        "{method:?}: outcome {:?}, phase {:?}, ball on plate {} ({:.3} m off-centre, rolling at \
         {:.3} m/s), F_max sensor {:.1} N, \
         F_max contact (truth) {:.1} N, relative velocity at impact {:?} m/s (predicted {:?}), \
         contact declared at tick {:?}, hold at {:?}, smallest PreCatch twist scale {:.5}, \
         PreCatch tracking error ≤ {:.1} mm",
        r.status,
        r.phase,
        r.ball_on_plate,
        r.ball_offset,
        r.ball_rolling_speed,
        r.sensor_force_max,
        r.contact_force_max,
        r.relative_velocity_at_impact,
        r.predicted_relative_velocity,
        r.post_catch_at,
        r.hold_at,
        r.pre_catch_twist_scale,
        r.pre_catch_tracking_error * 1e3
    );
    assert_eq!(r.allocations, 0, "Catcher::step allocated: {r:?}");
    assert_eq!(r.fault, None, "{r:?}");
    assert!(
        !matches!(r.status, RunStatus::Stopped(_)),
        "safety stop: {r:?}"
    );
    assert!(r.post_catch_at.is_some(), "{r:?}");
}

#[test]
fn fp_ic_catches_the_27_cm_drop() {
    let r = run_catch(Method::FpIc, 2000);
    report(Method::FpIc, &r);
    assert_eq!(r.status, RunStatus::Running, "{r:?}");
    assert!(r.ball_on_plate, "{r:?}");
    assert_eq!(r.phase, Phase::Hold, "{r:?}");
}

/// The velocity-matching methods on this fixture, with the default planner (1 ms) and the 4 ms
/// one: each plan's bounds come from the joint limits at the arm's configuration, so the plan
/// is one the arm can follow. The joint-speed safety net leaves the 4 ms plans alone and
/// trims the 1 ms ones by at most 0.1 %: on the last PreCatch tick the impact forecast that
/// follows the plan has grown the joint-velocity jump it reserves by a tick's worth (0.16 %),
/// and the plate is on its bound. The plate meets the ball well below FP-IC's closing speed,
/// and the closing speed the last plan forecast is the one measured. The catch must complete:
/// Hold reached, the ball on the plate 2 s after release, no safety stop.
fn check_velocity_matching(method: Method) {
    let fp = run_catch(Method::FpIc, 2000);
    let v_fp = fp.relative_velocity_at_impact.unwrap();
    let default = CatcherConfig::default().planner;
    let four_ms = PlannerConfig {
        dt: 4e-3,
        work_budget: PLANNER_WORK_BUDGET_4MS,
        ..default
    };
    for (planner, least_scale) in [(default, 0.999), (four_ms, 1.0)] {
        let r = run_catch_with(method, 2000, planner);
        println!("planner every {} ms:", planner.dt * 1e3);
        report(method, &r);
        let v = r.relative_velocity_at_impact.unwrap();
        assert!(
            v < v_fp - 0.5,
            "too little velocity matching: {v} vs FP-IC {v_fp}"
        );
        let planned = r.predicted_relative_velocity.unwrap().abs();
        assert!(
            (planned - v).abs() < 0.1,
            "planned {planned} m/s, measured {v} m/s"
        );
        assert!(
            r.pre_catch_twist_scale >= least_scale,
            "the plan was scaled: {r:?}"
        );
        // The plan is tracked by the 750 N/m impedance with its acceleration fed forward (11 mm
        // at most here); an untracked plan drifts by the ≈ 8 cm the plate travels before
        // contact.
        assert!(r.pre_catch_tracking_error < 0.03, "{r:?}");
        assert!(r.ball_on_plate, "{r:?}");
        assert_eq!(r.phase, Phase::Hold, "{r:?}");
    }
}

#[test]
fn vm_ic_catches_the_27_cm_drop() {
    check_velocity_matching(Method::VmIc);
}

#[test]
fn vm_vic_catches_the_27_cm_drop() {
    check_velocity_matching(Method::VmVic);
}

#[test]
fn methods_that_need_the_model_refuse_to_start_without_it() {
    for method in [Method::VmIc, Method::VmVic] {
        let config = CatcherConfig {
            method,
            ..CatcherConfig::default()
        };
        let e = Catcher::new(config, None).unwrap_err();
        assert_eq!(e, CatcherError::MissingModel { method });
    }
    let fp = CatcherConfig {
        method: Method::FpIc,
        ..CatcherConfig::default()
    };
    assert!(Catcher::new(fp, None).is_ok());
    let bad = CatcherConfig {
        fault_stiffness: 0.0,
        ..fp
    };
    assert_eq!(
        Catcher::new(bad, None).unwrap_err(),
        CatcherError::Invalid(InputError::NotPositive {
            field: "catcher.fault_stiffness",
            value: 0.0
        })
    );
    let mut uneven = fp;
    uneven.planner.dt = 2.5e-3;
    match Catcher::new(uneven, None).unwrap_err() {
        CatcherError::Invalid(e) => assert_eq!(e.field(), "planner.dt"),
        e => panic!("{e:?}"),
    }
}

/// Runs VM-VIC for 100 ticks of flight, then spoils one tick's input with `spoil`, then keeps
/// feeding valid inputs for 300 ticks. Returns the status of the spoiled tick and checks the
/// fault hold: latched, torques finite, within τ_max and one rate step apart, the plant running.
fn fault_after(spoil: impl Fn(&mut TickInput)) -> Status {
    let config = PlantConfig::default();
    let mut plant = Plant::new(config).unwrap();
    let mut c = catcher(Method::VmVic, &config);
    let cfg = *c.config();
    let step_max = cfg.controller.torque_step();
    let tau_max = cfg.controller.torque_limit();
    let mut out = TickOutput::default();
    let mut last = Vector7::zeros();
    let mut obs = *plant.observation();
    let mut spoiled = None;
    for tick in 0..400 {
        let mut i = input(&obs, true);
        if tick == 100 {
            spoil(&mut i);
        }
        let status = c.step(&i, &mut out);
        if tick == 100 {
            spoiled = Some(status);
        }
        if tick < 100 {
            assert_eq!(status, Status::Nominal, "tick {tick}");
        } else {
            assert_eq!(out.phase, Phase::Fault, "tick {tick}");
            assert_eq!(Some(status), spoiled, "the fault reason is latched");
        }
        let t = out.torque;
        assert!(t.iter().all(|x| x.is_finite()), "tick {tick}: {t}");
        for j in 0..7 {
            assert!(t[j].abs() <= tau_max[j] + 1e-12, "tick {tick}");
            assert!((t[j] - last[j]).abs() <= step_max[j] + 1e-12, "tick {tick}");
        }
        last = t;
        obs = *plant.step(Some(&t));
        assert_eq!(obs.status, RunStatus::Running, "tick {tick}");
    }
    spoiled.unwrap()
}

#[test]
fn nan_state_faults_naming_the_field() {
    let s = fault_after(|i| i.robot.q[3] = f64::NAN);
    println!("{s:?}");
    assert_eq!(
        s,
        Status::Fault(FaultReason::Input(InputError::NonFinite {
            field: "robot_state.q"
        }))
    );
}

#[test]
fn stale_wrench_faults_with_its_age() {
    let s = fault_after(|i| i.wrench_time = i.robot.time - 6e-3);
    println!("{s:?}");
    match s {
        Status::Fault(FaultReason::StaleWrench { age }) => assert!((age - 6e-3).abs() < 1e-9),
        s => panic!("{s:?}"),
    }
}

#[test]
fn time_going_backwards_faults() {
    let s = fault_after(|i| {
        i.robot.time -= 2e-3;
        i.wrench_time = i.robot.time;
        if let Some(o) = &mut i.object {
            o.time = i.robot.time;
        }
    });
    println!("{s:?}");
    assert!(
        matches!(s, Status::Fault(FaultReason::TimeNotIncreasing { previous, now }) if now < previous),
        "{s:?}"
    );
}

/// A forward jump of the robot clock beyond `max_tick_gap` (default 20 ms) would otherwise be
/// integrated into the desired pose as it is.
#[test]
fn time_jumping_ahead_faults() {
    let gap = CatcherConfig::default().max_tick_gap;
    assert_eq!(gap, 20e-3);
    let s = fault_after(|i| {
        i.robot.time += 0.05;
        i.wrench_time = i.robot.time;
        if let Some(o) = &mut i.object {
            o.time = i.robot.time;
        }
    });
    println!("{s:?}");
    assert!(
        matches!(s, Status::Fault(FaultReason::TimeGap { previous, now })
            if now - previous > gap && (now - previous - 0.051).abs() < 1e-9),
        "{s:?}"
    );
}

#[test]
fn a_tick_gap_within_the_bound_is_nominal() {
    let config = PlantConfig::default();
    let plant = Plant::new(config).unwrap();
    let mut c = catcher(Method::VmVic, &config);
    let mut out = TickOutput::default();
    let obs = *plant.observation();
    let mut i = input(&obs, true);
    assert_eq!(c.step(&i, &mut out), Status::Nominal);
    // 19 lost ticks: still within the 20 ms bound.
    i.robot.time += 0.019;
    i.wrench_time = i.robot.time;
    if let Some(o) = &mut i.object {
        o.time = i.robot.time;
    }
    assert_eq!(c.step(&i, &mut out), Status::Nominal);
}

#[test]
fn max_tick_gap_is_validated_by_name() {
    let config = CatcherConfig {
        method: Method::FpIc,
        max_tick_gap: 0.0,
        ..CatcherConfig::default()
    };
    assert_eq!(
        Catcher::new(config, None).unwrap_err(),
        CatcherError::Invalid(InputError::NotPositive {
            field: "catcher.max_tick_gap",
            value: 0.0
        })
    );
}

#[test]
fn stale_object_information_faults_in_flight() {
    let s = fault_after(|i| {
        if let Some(o) = &mut i.object {
            o.time = i.robot.time - 0.05;
        }
    });
    println!("{s:?}");
    assert!(
        matches!(s, Status::Fault(FaultReason::StaleObject { age }) if (age - 0.05).abs() < 1e-9),
        "{s:?}"
    );
}

#[test]
fn catcher_size_is_reported() {
    let size = size_of::<Catcher>();
    println!(
        "size_of::<Catcher>() = {size} bytes ({:.1} KiB)",
        size as f64 / 1024.0
    );
    assert!(size <= 256 * 1024, "{size}");
}

#[test]
fn a_release_trigger_propagates_as_free_fall() {
    let p0 = nalgebra::Vector3::new(0.4, -0.1, 0.8);
    let trigger = ObjectObservation::released(p0, 0.5).unwrap();
    let later = trigger.at(0.7).unwrap();
    assert_eq!(later.time, 0.7);
    let now = later.ballistic.state_at(0.0);
    let t = 0.2;
    let expected_z = p0.z + 0.5 * GRAVITY.z * t * t;
    assert!((now.position.z - expected_z).abs() < 1e-12, "{now:?}");
    assert!((now.velocity.z - GRAVITY.z * t).abs() < 1e-12);
    assert_eq!(now.position.xy(), p0.xy());
    assert!(ObjectObservation::released(p0, f64::NAN).is_err());
}

/// A fault on the very first tick (here: no wrench stream yet, or a NaN pose first) must hold
/// the arm where it is — there is no last valid pose yet, and the default pose (the base
/// origin) or the zero posture would pull the arm across the workspace.
#[test]
fn a_fault_before_the_first_valid_tick_holds_where_the_arm_is() {
    for nan_first in [false, true] {
        let mut config = PlantConfig::default();
        // No ball on the plate: only the hold is under test.
        config.ball0.position.z += 100.0;
        let mut plant = Plant::new(config).unwrap();
        let mut c = catcher(Method::VmVic, &config);
        let mut out = TickOutput::default();
        let mut obs = *plant.observation();
        let start = obs.robot.ee_pose.position;
        let mut worst = 0.0f64;
        for tick in 0..1500 {
            let mut i = input(&obs, false);
            i.wrench_time = i.robot.time - 1.0; // a stream that never came
            if nan_first && tick < 3 {
                i.robot.ee_pose.position.x = f64::NAN;
            }
            let status = c.step(&i, &mut out);
            assert!(
                matches!(status, Status::Fault(_)),
                "tick {tick}: {status:?}"
            );
            if nan_first && tick < 3 {
                assert_eq!(out.torque, Vector7::zeros(), "no pose yet: no torque");
            } else {
                let d = (out.desired_pose.position - start).norm();
                assert!(d < 1e-3, "tick {tick}: hold target {d} m from the arm");
            }
            obs = *plant.step(Some(&out.torque));
            assert_eq!(obs.status, RunStatus::Running, "tick {tick}");
            worst = worst.max((obs.truth.ee_pose.position - start).norm());
        }
        println!("nan first {nan_first}: drift {:.2} mm", worst * 1e3);
        assert!(worst < 1e-3, "the arm moved {worst} m in the hold");
    }
}
