//! Planning before the release ([`CatcherConfig::expected_release`]): on the Idle ticks before
//! any object information the catcher solves the plan of the announced drop, so that its first
//! PreCatch plan starts warm. The fixture lets its ball go at t = 0, so the arm first waits
//! `IDLE_TICKS` ticks at rest (its first observation repeated, the clock running) and the
//! catch's clock is shifted by that wait.

use nalgebra::Vector3;
use softcatch_core::catcher::{
    Catcher, CatcherConfig, CatcherError, Method, ObjectObservation, Phase, Status, TickInput,
    TickOutput,
};
use softcatch_core::plan::PlanStatus;
use softcatch_fixtures::{Plant, PlantConfig, RunStatus};

/// Ticks of waiting before the release: 50 ms.
const IDLE_TICKS: usize = 50;

/// What a catch's first plans and its impact looked like.
#[derive(Debug)]
struct Primed {
    /// The plan status and largest ADMM iteration count of the first PreCatch tick.
    first_plan: (PlanStatus, u32),
    /// Degraded plans over the flight.
    degraded: usize,
    /// EE minus ball velocity (z) on the tick before the first touch, m/s.
    closing_speed: Option<f64>,
    status: RunStatus,
    faulted: bool,
}

fn run(method: Method, planner_dt: f64, expected_release: Option<[f64; 3]>) -> Primed {
    run_with(method, planner_dt, expected_release, true).0
}

/// Every tick's output of a catch after the wait (as text: `{:?}` writes each number so that
/// it reads back to the same bits), and the warm-ups run.
type Trace = (Vec<String>, u32);

fn run_with(
    method: Method,
    planner_dt: f64,
    expected_release: Option<[f64; 3]>,
    warm_up: bool,
) -> (Primed, Trace) {
    let plant_config = PlantConfig::default();
    let mut plant = Plant::new(plant_config).expect("default plant");
    let mut config = CatcherConfig {
        method,
        contact: plant_config.tool.contact_config(),
        expected_release,
        warm_up,
        ..CatcherConfig::default()
    };
    config.planner.dt = planner_dt;
    let model = (method != Method::FpIc)
        .then(|| softcatch_host::sim::load_model(None).expect("the shipped model loads"));
    let mut catcher = Box::new(Catcher::new(config, model).expect("valid configuration"));
    let mut out = TickOutput::default();
    let wait = IDLE_TICKS as f64 * 1e-3;
    let mut obs = *plant.observation();
    let mut faulted = false;
    for k in 0..IDLE_TICKS {
        let mut robot = obs.robot;
        robot.time = k as f64 * 1e-3;
        let input = TickInput {
            robot,
            wrench: obs.wrench,
            wrench_time: robot.time,
            object: None,
        };
        faulted |= catcher.step(&input, &mut out) != Status::Nominal;
        assert_eq!(catcher.phase(), Phase::Idle);
    }
    let release = ObjectObservation::released(plant_config.ball0.position, wait).expect("finite");
    let mut first_plan = None;
    let mut degraded = 0;
    let mut closing_speed = None;
    let mut trace = Vec::new();
    for _ in 0..1500 {
        let mut robot = obs.robot;
        robot.time += wait;
        let in_flight = matches!(catcher.phase(), Phase::Idle | Phase::PreCatch);
        let input = TickInput {
            robot,
            wrench: obs.wrench,
            wrench_time: robot.time,
            object: if in_flight {
                release.at(robot.time)
            } else {
                None
            },
        };
        faulted |= catcher.step(&input, &mut out) != Status::Nominal;
        trace.push(format!("{out:?}"));
        if out.phase == Phase::PreCatch {
            first_plan.get_or_insert((out.planner_status, out.planner_iterations));
            degraded += usize::from(out.planner_status == PlanStatus::Degraded);
        }
        let before = obs;
        obs = *plant.step(Some(&out.torque));
        if obs.truth.in_contact && closing_speed.is_none() {
            closing_speed = Some(before.truth.ee_twist.linear.z - before.truth.ball.velocity.z);
        }
        if obs.status != RunStatus::Running {
            break;
        }
    }
    let primed = Primed {
        first_plan: first_plan.expect("the catcher planned"),
        degraded,
        closing_speed,
        status: obs.status,
        faulted,
    };
    (primed, (trace, catcher.warm_ups()))
}

#[test]
fn a_primed_catch_starts_warm_and_catches_as_the_unprimed_one() {
    let release = PlantConfig::default().ball0.position;
    for dt in [1e-3, 4e-3] {
        let cold = run(Method::VmVic, dt, None);
        let primed = run(Method::VmVic, dt, Some(release.into()));
        println!("dt {dt}: cold {cold:?}\n        primed {primed:?}");
        for r in [&cold, &primed] {
            assert!(!r.faulted && r.status == RunStatus::Running, "{r:?}");
        }
        // Primed: the first plan is solved by the polish alone, and no plan runs out of budget.
        assert_eq!(primed.first_plan, (PlanStatus::Planned, 0), "dt {dt}");
        assert_eq!(primed.degraded, 0, "dt {dt}");
        // The same catch: the plans are the same optimum.
        let (a, b) = (
            cold.closing_speed.expect("contact"),
            primed.closing_speed.expect("contact"),
        );
        assert!(
            (a - b).abs() <= 1e-3,
            "dt {dt}: closing {a} cold, {b} primed"
        );
        // Unprimed, the plans after the first impact forecast may run out of budget; priming
        // never adds one.
        assert!(cold.degraded >= primed.degraded, "dt {dt}: {cold:?}");
    }
}

#[test]
fn warming_up_in_idle_leaves_the_catch_the_same_to_the_bit() {
    let release: [f64; 3] = PlantConfig::default().ball0.position.into();
    for (method, dt, announced) in [
        (Method::VmVic, 1e-3, None),
        (Method::VmIc, 4e-3, None),
        (Method::VmVic, 1e-3, Some(release)),
    ] {
        let (a, (on, warm_ups)) = run_with(method, dt, announced, true);
        let (b, (off, none)) = run_with(method, dt, announced, false);
        let label = format!("{method:?}, dt {dt}, announced {announced:?}");
        // Unannounced, every planner period of the wait; before a prime, its first tick.
        let expected = match announced {
            None => IDLE_TICKS.div_ceil((dt / 1e-3).round() as usize),
            Some(_) => 1,
        };
        assert_eq!((warm_ups as usize, none), (expected, 0), "{label}");
        assert!(
            !a.faulted && a.status == RunStatus::Running,
            "{label}: {a:?}"
        );
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "{label}");
        assert_eq!(on.len(), off.len(), "{label}");
        for (k, (x, y)) in on.iter().zip(&off).enumerate() {
            assert_eq!(x, y, "{label}: tick {k} after the release");
        }
    }
}

#[test]
fn a_release_point_that_is_not_finite_is_refused_by_name() {
    let config = CatcherConfig {
        method: Method::FpIc,
        expected_release: Some([0.4, f64::NAN, 0.8]),
        ..CatcherConfig::default()
    };
    let e = Catcher::new(config, None).map(|_| ()).unwrap_err();
    assert!(matches!(e, CatcherError::Invalid(_)), "{e:?}");
    assert!(e.to_string().contains("catcher.expected_release"), "{e}");
}

#[test]
fn a_release_below_the_floor_stops_priming_without_a_fault() {
    // The point is "released" under the base plane: there is no flight to plan.
    let r = run(
        Method::VmIc,
        1e-3,
        Some(Vector3::new(0.45, 0.0, -0.2).into()),
    );
    assert!(!r.faulted && r.status == RunStatus::Running, "{r:?}");
}
