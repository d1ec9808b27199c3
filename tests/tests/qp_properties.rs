//! The velocity-matching QP solver and planner: infeasibility, KKT conditions checked by an
//! independent dense evaluation, zero allocation, and bad input.

use clarabel::solver::SolverStatus;
use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng, rngs::StdRng};
use softcatch_benches::clarabel_ref::{Accuracy, solve_axis};
use softcatch_core::plan::{PlanError, PlanStatus, Planner, PlannerConfig};
use softcatch_core::predict::{Ballistic, GRAVITY};
use softcatch_core::qp::{
    AxisConfig, AxisData, AxisLimits, AxisSolver, Info, POSITION, PolishStatus, RATE, Settings,
    SetupError, Status, VELOCITY, Weights, objective,
};
use softcatch_core::{InputError, Pose, Twist};
use softcatch_tests::alloc::assert_no_alloc;
use softcatch_tests::qp_cases;

const CAP: usize = qp_cases::CAPACITY;

fn solver(config: AxisConfig) -> Box<AxisSolver<CAP>> {
    Box::new(AxisSolver::new(config, Settings::default()).unwrap())
}

/// The object's velocity and lowest point over `t` steps of `dt` from step `tick` of its fall.
fn fall(ball: &Ballistic, tick: usize, t: usize, dt: f64) -> (Vec<f64>, Vec<f64>) {
    let vo = (0..t)
        .map(|k| ball.state_at((tick + k) as f64 * dt).velocity.z)
        .collect();
    let po = (0..t)
        .map(|k| ball.state_at((tick + k + 1) as f64 * dt).position.z - 0.0475)
        .collect();
    (vo, po)
}

fn z_axis(dt: f64) -> AxisConfig {
    AxisConfig {
        weights: Weights::PAPER_Z,
        limits: AxisLimits {
            position_min: 0.15,
            position_max: 0.9,
            velocity_max: 1.0,
            acceleration_max: 6.0,
        },
        dt,
    }
}

#[test]
fn unreachable_position_box_is_infeasible_for_both_solvers() {
    // Moving towards a bound faster than the acceleration limit can stop the EE before it:
    // stopping distance v²/2a exceeds the room left.
    let mut rng = StdRng::seed_from_u64(0x1f_ea51);
    for case in 0..20 {
        let config = z_axis(1e-3);
        let l = config.limits;
        let v = rng.random_range(0.6..1.0);
        let stop = v * v / (2.0 * l.acceleration_max);
        let room = rng.random_range(0.1..0.6) * stop;
        let (p0, v0) = if case % 2 == 0 {
            (l.position_max - room, v)
        } else {
            (l.position_min + room, -v)
        };
        let t = rng.random_range(200..400);
        let vo = vec![0.0; t];
        let po = vec![0.5; t];
        let data = AxisData {
            position: p0,
            velocity: v0,
            object_velocity: &vo,
            object_position: &po,
        };
        let mut s = qp_cases::patient_solver(config);
        let info = *s.solve(&data);
        assert_eq!(
            info.status,
            Status::PrimalInfeasible,
            "case {case}: {info:?}"
        );
        let r = solve_axis(&config, &data, Accuracy::Tight);
        assert!(
            matches!(
                r.status,
                SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible
            ),
            "case {case}: Clarabel {:?}",
            r.status
        );
        // The returned plan is still executable: rate and velocity bounds hold.
        let mut prev = v0;
        for &x in s.solution() {
            assert!(x.abs() <= l.velocity_max + 1e-12);
            assert!((x - prev).abs() <= config.dt * l.acceleration_max + 1e-12);
            prev = x;
        }
    }
}

/// The problem written densely from its definitions: A (3T × T), l, u, P, q.
struct Dense {
    a: DMatrix<f64>,
    l: DVector<f64>,
    u: DVector<f64>,
    p: DMatrix<f64>,
    q: DVector<f64>,
}

fn dense(config: &AxisConfig, data: &AxisData<'_>) -> Dense {
    let t = data.horizon();
    let dt = config.dt;
    let w = config.weights;
    let (lo, hi) = config.bounds();
    let mut a = DMatrix::zeros(3 * t, t);
    let mut l = DVector::zeros(3 * t);
    let mut u = DVector::zeros(3 * t);
    // p_k = p0 + Δt Σ_{j≤k} v_j: S maps v to p − p0.
    let mut s = DMatrix::zeros(t, t);
    for k in 0..t {
        for j in 0..=k {
            s[(k, j)] = dt;
        }
    }
    for k in 0..t {
        a[(k, k)] = 1.0;
        if k > 0 {
            a[(k, k - 1)] = -1.0;
        }
        let off = if k == 0 { data.velocity } else { 0.0 };
        l[k] = lo[RATE] + off;
        u[k] = hi[RATE] + off;
        a[(t + k, k)] = 1.0;
        l[t + k] = lo[VELOCITY];
        u[t + k] = hi[VELOCITY];
        for j in 0..t {
            a[(2 * t + k, j)] = s[(k, j)];
        }
        l[2 * t + k] = lo[POSITION] - data.position;
        u[2 * t + k] = hi[POSITION] - data.position;
    }
    // f(v) = ½α|v − vo|² + ½(β−γ)|p|² − β po·p, p = p0 + S v.
    let c_p = w.beta - w.gamma;
    let p = DMatrix::identity(t, t) * w.alpha + s.transpose() * &s * c_p;
    let vo = DVector::from_column_slice(data.object_velocity);
    let po = DVector::from_column_slice(data.object_position);
    let p0 = DVector::from_element(t, data.position);
    let q = -vo * w.alpha + s.transpose() * (p0 * c_p - po * w.beta);
    Dense { a, l, u, p, q }
}

fn check_kkt(label: &str, config: &AxisConfig, data: &AxisData<'_>, s: &AxisSolver<CAP>) {
    let Dense { a, l, u, p, q } = dense(config, data);
    let t = data.horizon();
    let x = DVector::from_column_slice(s.solution());
    let mut y = DVector::zeros(3 * t);
    for c in 0..3 {
        for (k, v) in s.dual(c).enumerate() {
            y[c * t + k] = v;
        }
    }
    let ax = &a * &x;
    // The solver's tolerances are 1e-6 absolute plus 1e-6 relative; polished solutions meet
    // them to rounding, ADMM-only ones just inside. Check at 1e-5.
    let tol_p = 1e-5 * (1.0 + ax.amax());
    let stationarity = (&p * &x + &q + a.transpose() * &y).amax();
    let scale = (&p * &x).amax().max(q.amax()).max(1.0);
    assert!(
        stationarity <= 1e-5 * scale,
        "{label}: ‖Px + q + Aᵀy‖∞ = {stationarity:.2e}"
    );
    for i in 0..3 * t {
        assert!(
            ax[i] >= l[i] - tol_p && ax[i] <= u[i] + tol_p,
            "{label}: row {i} infeasible"
        );
        // Complementarity with OSQP's sign convention: a multiplier that matters sits on its
        // bound.
        let tol_y = 1e-5 * scale;
        if y[i] > tol_y {
            assert!(
                (ax[i] - u[i]).abs() <= tol_p,
                "{label}: y_{i} > 0 off the upper bound"
            );
        }
        if y[i] < -tol_y {
            assert!(
                (ax[i] - l[i]).abs() <= tol_p,
                "{label}: y_{i} < 0 off the lower bound"
            );
        }
    }
}

#[test]
fn kkt_conditions_hold_at_returned_solutions() {
    let mut rng = StdRng::seed_from_u64(0x4b4b_5401);
    let mut checked = 0;
    for case in 0..60 {
        let case_qp = qp_cases::random_box_qp(&mut rng);
        let (config, data) = (case_qp.config, case_qp.data());
        let mut s = qp_cases::patient_solver(config);
        if s.solve(&data).status == Status::Solved {
            check_kkt(&format!("random case {case}"), &config, &data, &s);
            checked += 1;
        }
    }
    assert!(checked >= 50, "{checked}");
    // And along a warm-started catch.
    let ball = Ballistic::free_fall(Vector3::new(0.0, 0.0, 0.8175)).unwrap();
    let config = z_axis(1e-3);
    let mut s = solver(config);
    let (mut p, mut v) = (0.5, 0.0);
    for tick in 0..150 {
        let (vo, po) = fall(&ball, tick, 390 - tick, 1e-3);
        let data = AxisData {
            position: p,
            velocity: v,
            object_velocity: &vo,
            object_position: &po,
        };
        if tick > 0 {
            s.shift(1);
        }
        assert!(s.solve(&data).status.is_solved());
        if tick % 10 == 0 {
            check_kkt(&format!("catch tick {tick}"), &config, &data, &s);
        }
        v = s.solution()[0];
        p += 1e-3 * v;
    }
}

/// The vertical axis (β = γ) starts each new problem from its exact optimum without position
/// bounds: along seeded catches whose object estimate is re-drawn every tick (a new flight each
/// time, so no plan is its predecessor's tail), from varied heights and plate velocities, no
/// solve, the cold first one included, needs an ADMM iteration, nearly all one polish round,
/// and they meet the KKT conditions.
#[test]
fn the_vertical_axis_solves_every_new_flight_by_polishing_its_projection() {
    let mut rng = StdRng::seed_from_u64(0x7a_2026);
    let config = z_axis(1e-3);
    let (mut solves, mut one_round) = (0, 0);
    for case in 0..6 {
        let height = rng.random_range(0.15..0.45);
        let truth = Ballistic::free_fall(Vector3::new(0.0, 0.0, 0.5 + height + 0.0475)).unwrap();
        let mut s = solver(config);
        let (mut p, mut v) = (0.5, rng.random_range(-0.2..0.2));
        for tick in 0..120 {
            let now = tick as f64 * 1e-3;
            let state = truth.state_at(now);
            let noisy = Ballistic::new(
                state.position + Vector3::new(0.0, 0.0, rng.random_range(-2e-3..2e-3)),
                state.velocity + Vector3::new(0.0, 0.0, rng.random_range(-2e-2..2e-2)),
                GRAVITY,
            )
            .unwrap();
            let t = 360 - tick;
            let (vo, po) = fall(&noisy, 0, t, 1e-3);
            let data = AxisData {
                position: p,
                velocity: v,
                object_velocity: &vo,
                object_position: &po,
            };
            if tick > 0 {
                s.shift(1);
            }
            let info = *s.solve(&data);
            let label = format!("case {case} ({height:.2} m), tick {tick}");
            assert!(info.status.is_solved(), "{label}: {info:?}");
            // One round where the projection's active set is the optimum's; a second where a
            // ramp onto the velocity bound needs its chain corrected.
            assert!(
                info.polish_attempts <= 2 && info.iterations == 0,
                "{label}: {info:?}"
            );
            one_round += usize::from(info.polish_attempts == 1);
            if tick % 20 == 0 {
                check_kkt(&label, &config, &data, &s);
            }
            solves += 1;
            v = s.solution()[0];
            p += 1e-3 * v;
        }
    }
    assert_eq!(solves, 720);
    // Measured: 719 of 720.
    assert!(one_round >= 700, "{one_round} of {solves} in one round");
}

/// Where the position enters the cost linearly (β = γ), the first polish round takes the
/// projection itself if it is a KKT point (its multipliers from one backward and one forward
/// sweep), and solves otherwise. Over seeded random instances of that kind (ramps at the rate
/// bound from v_now, plateaus on the velocity bound, stages with both rows on a bound, position
/// bounds that bind), cold and along receding horizons with a new noisy reference every solve,
/// every solved one meets the KKT conditions of the dense problem, with the multipliers the
/// solver stores, and none with the position rows slack at its solution needs more than that
/// round. Measured: 456 solves checked, 384 of them slack and all 384 taken as projected; 7
/// left unsolved at ADMM's cap where the position rows bind, with the projection taken or not.
#[test]
fn a_projection_taken_as_the_solution_is_a_kkt_point() {
    let mut rng = StdRng::seed_from_u64(0xacce_97ed);
    let (mut checked, mut slack_rounds, mut unsolved) = (0, 0, 0);
    for case in 0..120 {
        let mut rec = qp_cases::random_box_qp_with_noise(&mut rng, [0.0, 0.05][case % 2]);
        rec.config.weights.gamma = rec.config.weights.beta;
        let (lo, hi) = rec.config.bounds();
        if case % 3 == 0 {
            // From a velocity bound, or a rate step from it, towards the farther position
            // bound where the arm can still stop before it.
            let up = hi[POSITION] - rec.position > rec.position - lo[POSITION];
            let room = if up {
                hi[POSITION] - rec.position
            } else {
                rec.position - lo[POSITION]
            };
            let speed = hi[VELOCITY] - [0.0, hi[RATE]][case % 2];
            let braking = speed * speed / (2.0 * rec.config.limits.acceleration_max);
            if braking + 2.0 * rec.config.dt * speed < room {
                rec.velocity = if up { speed } else { -speed };
            }
        }
        let mut s = qp_cases::patient_solver(rec.config);
        let t = rec.object_velocity.len();
        let (mut p, mut v) = (rec.position, rec.velocity);
        for tick in 0..t.min(4) {
            // A new reference every solve (the noise redrawn), from where the plan went.
            let jitter = if tick == 0 { 0.0 } else { 0.02 };
            let vo: Vec<f64> = rec.object_velocity[tick..]
                .iter()
                .map(|x| x + rng.random_range(-jitter..=jitter))
                .collect();
            let data = AxisData {
                position: p,
                velocity: v,
                object_velocity: &vo,
                object_position: &rec.object_position[tick..],
            };
            if tick > 0 {
                s.shift(1);
            }
            let info = *s.solve(&data);
            let label = format!("case {case}, tick {tick}");
            if !info.status.is_solved() {
                unsolved += 1;
                break;
            }
            check_kkt(&label, &rec.config, &data, &s);
            checked += 1;
            let mut q = p;
            let slack = s.solution().iter().all(|&u| {
                q += rec.config.dt * u;
                q > lo[POSITION] + 1e-6 && q < hi[POSITION] - 1e-6
            });
            if slack {
                assert!(
                    info.iterations == 0 && info.polish_attempts == 1,
                    "{label}: {info:?}"
                );
                slack_rounds += 1;
            }
            (p, v) = (p + rec.config.dt * s.solution()[0], s.solution()[0]);
        }
    }
    println!("{checked} solves checked, {slack_rounds} slack, {unsolved} unsolved");
    assert!(
        checked >= 400 && slack_rounds >= 300 && unsolved <= 10,
        "{checked} checked, {slack_rounds} slack, {unsolved} unsolved"
    );
}

#[test]
fn solve_and_plan_do_not_allocate() {
    let ball = Ballistic::free_fall(Vector3::new(0.47, -0.01, 0.8175)).unwrap();
    let config = z_axis(1e-3);
    let vo: Vec<f64> = (0..390)
        .map(|k| ball.state_at(k as f64 * 1e-3).velocity.z)
        .collect();
    let po: Vec<f64> = (0..390)
        .map(|k| ball.state_at((k + 1) as f64 * 1e-3).position.z)
        .collect();
    let data = AxisData {
        position: 0.5,
        velocity: 0.0,
        object_velocity: &vo,
        object_position: &po,
    };
    let mut s = solver(config);
    // Cold (the projection and its polish round) and warm.
    let info = assert_no_alloc("AxisSolver::solve (cold)", || *s.solve(&data));
    assert!(info.polish_attempts > 0);
    assert_no_alloc("AxisSolver::solve (warm)", || s.solve(&data));
    // Cold where the projection does not apply (β ≠ γ): ADMM iterations, ρ updates, polish.
    let mut weights = config.weights;
    weights.gamma = 0.5;
    let mut s = solver(AxisConfig { weights, ..config });
    let info = assert_no_alloc("AxisSolver::solve (cold, ADMM)", || *s.solve(&data));
    assert!(info.iterations > 0, "{info:?}");

    let mut planner: Box<Planner<CAP>> = Box::new(Planner::new(PlannerConfig::default()).unwrap());
    planner.reset(UnitQuaternion::identity());
    let mut pose = Pose::new(Vector3::new(0.45, 0.0, 0.5), UnitQuaternion::identity());
    let twist = Twist::default();
    for tick in 0..20 {
        let now = tick as f64 * 1e-3;
        let plan = assert_no_alloc("Planner::plan", || {
            *planner.plan(now, &pose, &twist, &ball, 0.0)
        });
        assert_eq!(plan.status, PlanStatus::Planned);
        pose.position.z += 1e-3 * plan.velocity[2];
    }
}

#[test]
fn non_finite_input_is_an_error_status_never_a_panic_or_nan() {
    let config = z_axis(1e-3);
    let good_vo = vec![-1.0; 100];
    let good_po = vec![0.6; 100];
    let mut s = solver(config);
    let ok = AxisData {
        position: 0.5,
        velocity: 0.0,
        object_velocity: &good_vo,
        object_position: &good_po,
    };
    assert!(s.solve(&ok).status.is_solved());
    let before = s.solution().to_vec();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut vo = good_vo.clone();
        vo[37] = bad;
        let mut po = good_po.clone();
        po[99] = bad;
        let cases = [
            (
                AxisData {
                    position: bad,
                    ..ok
                },
                "data.position",
            ),
            (
                AxisData {
                    velocity: bad,
                    ..ok
                },
                "data.velocity",
            ),
            (
                AxisData {
                    object_velocity: &vo,
                    ..ok
                },
                "data.object_velocity",
            ),
            (
                AxisData {
                    object_position: &po,
                    ..ok
                },
                "data.object_position",
            ),
        ];
        for (data, field) in cases {
            let info = *s.solve(&data);
            assert_eq!(
                info.status,
                Status::InvalidInput(InputError::NonFinite { field })
            );
            assert!(s.solution().iter().all(|x| x.is_finite()));
            assert_eq!(s.solution(), &before[..], "the previous plan is kept");
        }
    }
    let short = vec![0.0; 99];
    let info = *s.solve(&AxisData {
        object_position: &short,
        ..ok
    });
    assert!(matches!(
        info.status,
        Status::InvalidInput(InputError::Malformed { .. })
    ));
    let empty: Vec<f64> = Vec::new();
    let info = *s.solve(&AxisData {
        object_velocity: &empty,
        object_position: &empty,
        ..ok
    });
    assert!(matches!(
        info.status,
        Status::InvalidInput(InputError::OutOfRange { .. })
    ));

    // The planner: NaN pose, twist, object state or time.
    let mut planner: Box<Planner<CAP>> = Box::new(Planner::new(PlannerConfig::default()).unwrap());
    let ball = Ballistic::free_fall(Vector3::new(0.45, 0.0, 0.8)).unwrap();
    let pose = Pose::new(Vector3::new(0.45, 0.0, 0.5), UnitQuaternion::identity());
    let twist = Twist::default();
    let mut bad_pose = pose;
    bad_pose.position.y = f64::NAN;
    let bad_twist = Twist {
        angular: Vector3::new(0.0, f64::INFINITY, 0.0),
        ..twist
    };
    for (now, p, tw, t_obj) in [
        (f64::NAN, pose, twist, 0.0),
        (0.0, bad_pose, twist, 0.0),
        (0.0, pose, bad_twist, 0.0),
        (0.0, pose, twist, f64::NAN),
    ] {
        let plan = *planner.plan(now, &p, &tw, &ball, t_obj);
        assert!(
            matches!(plan.status, PlanStatus::InvalidInput(_)),
            "{plan:?}"
        );
        assert!(plan.velocity.iter().all(|v| v.is_finite()));
    }
    // Time running backwards is refused too.
    assert_eq!(
        planner.plan(0.01, &pose, &twist, &ball, 0.0).status,
        PlanStatus::Planned
    );
    assert!(matches!(
        planner.plan(0.005, &pose, &twist, &ball, 0.0).status,
        PlanStatus::InvalidInput(InputError::OutOfRange { field: "now", .. })
    ));
    // A NaN object state cannot even be built.
    assert!(Ballistic::free_fall(Vector3::new(f64::NAN, 0.0, 1.0)).is_err());
}

#[test]
fn setup_errors_name_the_field() {
    let good = z_axis(1e-3);
    let nonconvex = AxisConfig {
        weights: Weights {
            gamma: 1.5,
            ..Weights::PAPER_Z
        },
        ..good
    };
    assert_eq!(
        AxisSolver::<CAP>::new(nonconvex, Settings::default()).map(|_| ()),
        Err(SetupError::NonConvex {
            gamma: 1.5,
            beta: 1.0
        })
    );
    let e = AxisSolver::<CAP>::new(
        AxisConfig {
            weights: Weights {
                alpha: 0.0,
                ..Weights::PAPER_Z
            },
            ..good
        },
        Settings::default(),
    )
    .map(|_| ())
    .unwrap_err();
    assert_eq!(e.to_string(), "`weights.alpha` must be > 0, got 0");
    let e = AxisSolver::<CAP>::new(AxisConfig { dt: -1e-3, ..good }, Settings::default())
        .map(|_| ())
        .unwrap_err();
    assert!(e.to_string().contains("`dt`"), "{e}");
    let e = AxisSolver::<CAP>::new(
        good,
        Settings {
            relaxation: 2.5,
            ..Settings::default()
        },
    )
    .map(|_| ())
    .unwrap_err();
    assert!(e.to_string().contains("settings.relaxation"), "{e}");
    // Through the planner, the axis is named too.
    let cfg = PlannerConfig {
        weights_vertical: Weights {
            gamma: 2.0,
            ..Weights::PAPER_Z
        },
        ..PlannerConfig::default()
    };
    let e = Planner::<CAP>::new(cfg).map(|_| ()).unwrap_err();
    assert!(matches!(
        e,
        PlanError::Axis {
            axis: "z",
            error: SetupError::NonConvex { .. }
        }
    ));
    assert!(e.to_string().starts_with("axis z:"), "{e}");
    let cfg = PlannerConfig {
        workspace_min: [0.9, -0.4, 0.15],
        ..PlannerConfig::default()
    };
    let e = Planner::<CAP>::new(cfg).map(|_| ()).unwrap_err();
    assert!(e.to_string().contains("axis x"), "{e}");
}

#[test]
fn planner_finds_the_catching_point_and_shrinks_the_horizon() {
    let mut planner: Box<Planner<CAP>> = Box::new(Planner::new(PlannerConfig::default()).unwrap());
    planner.reset(UnitQuaternion::identity());
    let release = Vector3::new(0.45, 0.0, 0.5 + 0.27 + 0.0475);
    let ball = Ballistic::free_fall(release).unwrap();
    let mut pose = Pose::new(Vector3::new(0.45, 0.0, 0.5), UnitQuaternion::identity());
    let mut twist = Twist::default();
    let mut last_horizon = usize::MAX;
    let mut first_cp = None;
    for tick in 0..400 {
        let now = tick as f64 * 1e-3;
        if ball.state_at(now).position.z - 0.0475 <= pose.position.z {
            // The real contact: within a few ms of the first plan's prediction.
            let cp: softcatch_core::plan::CatchingPoint = first_cp.unwrap();
            assert!(
                (now - cp.time).abs() <= 3e-3,
                "contact at {now}, predicted {}",
                cp.time
            );
            return;
        }
        let plan = *planner.plan(now, &pose, &twist, &ball, 0.0);
        assert_eq!(plan.status, PlanStatus::Planned);
        // Horizon: to the floor, ⌈t/Δt⌉, shrinking by one per tick.
        let t_floor = ((2.0 * (release.z - 0.0475) / 9.81).sqrt() - now) / 1e-3;
        assert_eq!(plan.horizon, t_floor.ceil() as usize);
        assert!(plan.horizon < last_horizon);
        last_horizon = plan.horizon;
        let cp = plan.catching_point.expect("the plan meets the ball");
        if first_cp.is_none() {
            first_cp = Some(cp);
        }
        // At the catching point the plate is at the ball's lowest point.
        let ball_bottom = ball.state_at(cp.time).position.z - 0.0475;
        assert!(cp.position.z >= ball_bottom - 1e-9);
        assert!((cp.position.z - ball_bottom).abs() < 0.02);
        assert!(
            cp.relative_velocity().z > 0.0,
            "the plate closes on the ball"
        );
        let v = Vector3::new(plan.velocity[0], plan.velocity[1], plan.velocity[2]);
        pose.position += v * 1e-3;
        twist.linear = v;
    }
    panic!("no contact within 0.4 s");
}

/// The catcher's planner with its shared work budget on the fixture-like drop: no plan spends
/// more than the budget, and every first velocity respects the bounds. At 4 ms and the budget
/// that fits its tick the cold first plan is already the optimum (the vertical axis's cold
/// projection and a round for each other axis that is not at rest); at the smallest budget, 4
/// (two polish rounds a plan), it is Degraded at either step, the iteration continues across
/// plans until it converges, and the result then equals the unbudgeted plan's.
#[test]
fn a_work_budget_bounds_each_plan_and_the_solve_continues_over_plans() {
    use softcatch_core::catcher::{PLANNER_WORK_BUDGET, PLANNER_WORK_BUDGET_4MS};
    let default = softcatch_core::catcher::CatcherConfig::default().planner;
    assert_eq!(
        (default.dt, default.work_budget),
        (1e-3, PLANNER_WORK_BUDGET)
    );
    for (dt, budget) in [
        (4e-3, PLANNER_WORK_BUDGET_4MS),
        (4e-3, 4),
        (1e-3, PLANNER_WORK_BUDGET),
    ] {
        let budgeted = PlannerConfig {
            dt,
            work_budget: budget,
            ..default
        };
        let free = PlannerConfig {
            work_budget: u32::MAX,
            ..budgeted
        };
        let mut planners: [Box<Planner<CAP>>; 2] =
            [budgeted, free].map(|c| Box::new(Planner::new(c).unwrap()));
        // Released 2 and 3 cm off the plate, so that x, y and z each need a polish round (the
        // rotations, at rest on their zero reference, none).
        let release = Vector3::new(0.47, 0.03, 0.5 + 0.27 + 0.0475);
        let ball = Ballistic::free_fall(release).unwrap();
        // The plate follows the budgeted plans, as the catcher's does: each plan starts where
        // the last one's first step took it.
        let mut pose = Pose::new(Vector3::new(0.45, 0.0, 0.5), UnitQuaternion::identity());
        let mut twist = Twist::default();
        for p in &mut planners {
            p.reset(UnitQuaternion::identity());
            // Bounds of the size the catcher derives from the arm at its catch pose.
            p.set_rate_limits(2, 1.1, 6.7).unwrap();
        }
        let mut converged_at = None;
        for k in 0..10 {
            let now = k as f64 * budgeted.dt;
            let [b, f] = &mut planners;
            let plan = *b.plan(now, &pose, &twist, &ball, 0.0);
            let reference = *f.plan(now, &pose, &twist, &ball, 0.0);
            assert_eq!(reference.status, PlanStatus::Planned);
            let work: u32 = plan.axes.iter().map(|a| a.work).sum();
            assert!(work <= budget, "budget {budget}, plan {k}: {work}");
            let dv = 6.7 * budgeted.dt;
            assert!(
                (plan.velocity[2] - twist.linear.z).abs() <= dv + 1e-12,
                "plan {k}: {plan:?}"
            );
            if k == 0 {
                let needed: u32 = reference.axes.iter().map(|a| a.work).sum();
                if budget == PLANNER_WORK_BUDGET_4MS {
                    assert_eq!(plan.status, PlanStatus::Planned, "{plan:?}");
                } else {
                    assert_eq!(
                        plan.status,
                        PlanStatus::Degraded,
                        "the cold plan needs more"
                    );
                    assert!(needed > budget, "{needed}");
                }
            }
            if plan.status == PlanStatus::Planned {
                converged_at.get_or_insert(k);
                for i in 0..6 {
                    assert!(
                        (plan.velocity[i] - reference.velocity[i]).abs() < 1e-6,
                        "dt {dt}, budget {budget}, plan {k}"
                    );
                }
            }
            twist.linear = Vector3::new(plan.velocity[0], plan.velocity[1], plan.velocity[2]);
            pose.position += twist.linear * budgeted.dt;
        }
        let k = converged_at.expect("the budgeted solve converges over plans");
        println!("dt {dt}, budget {budget}: the cold solve converged in plan {k}");
        // Measured: plan 0 at 4 ms and its budget; at budget 4, the vertical axis's round and
        // one more a plan, plan 2 at 4 ms and plan 3 at 1 ms (x's cold solve takes two rounds,
        // y's one); plan 5 at 4 ms where the rotations at rest took a round each to be solved.
        assert!(k <= 3, "dt {dt}, budget {budget}: {k}");
    }
    // Less than two polish rounds (the vertical axis's and one more) is refused, naming the field.
    let e = Planner::<CAP>::new(PlannerConfig {
        work_budget: 3,
        ..default
    })
    .map(|_| ())
    .unwrap_err();
    assert!(
        matches!(e, PlanError::Invalid(ref i) if i.field() == "planner.work_budget"),
        "{e:?}"
    );
}

#[test]
fn rate_limits_changed_at_run_time_solve_the_problem_with_those_limits() {
    // A warm solver whose bounds change mid-catch (as the catcher re-derives them from the
    // arm each plan) must return what a solver built with the new bounds returns.
    let ball = Ballistic::free_fall(Vector3::new(0.0, 0.0, 0.8175)).unwrap();
    let mut warm = solver(z_axis(4e-3));
    let (mut p, mut v) = (0.5, 0.0);
    let mut active = 0;
    for tick in 0..30 {
        let (vo, po) = fall(&ball, tick, 100 - tick, 4e-3);
        let data = AxisData {
            position: p,
            velocity: v,
            object_velocity: &vo,
            object_position: &po,
        };
        // Bounds that grow and shrink along the catch, always above the current speed.
        let vmax = 1.0 + 0.4 * (tick as f64 * 0.3).sin();
        let amax = 7.0 + 2.0 * (tick as f64 * 0.2).cos();
        warm.set_rate_limits(vmax, amax).unwrap();
        if tick > 0 {
            warm.shift(1);
        }
        assert!(warm.solve(&data).status.is_solved(), "tick {tick}");
        let mut config = z_axis(4e-3);
        config.limits.velocity_max = vmax;
        config.limits.acceleration_max = amax;
        assert_eq!(warm.config(), &config);
        check_kkt(&format!("tick {tick}"), &config, &data, &warm);
        let mut fresh = qp_cases::patient_solver(config);
        assert!(fresh.solve(&data).status.is_solved());
        let gap = warm
            .solution()
            .iter()
            .zip(fresh.solution())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(gap < 1e-5, "tick {tick}: {gap} m/s from a fresh solver");
        let peak = warm.solution().iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        active += usize::from(peak > vmax - 1e-6);
        v = warm.solution()[0];
        p += 4e-3 * v;
    }
    assert!(
        active > 20,
        "the velocity bound was active in only {active} of 30 plans"
    );
    // A bad bound is refused by name and changes nothing.
    let before = *warm.config();
    let e = warm.set_rate_limits(f64::NAN, 5.0).unwrap_err();
    assert!(e.to_string().contains("velocity_max"), "{e}");
    assert!(warm.set_rate_limits(1.0, -1.0).is_err());
    assert_eq!(warm.config(), &before);
}

/// The warm-start check: on the exact tail of a solved problem (the object's fall one step
/// later, the axis where its plan put it) the shifted plan is returned without a polish, and
/// it is the optimum a fresh solve finds; with the object's velocity changed by 1 cm/s the
/// check refuses the stale plan and the solve polishes.
#[test]
fn the_warm_check_returns_a_still_optimal_plan_and_only_that() {
    let dt = 1e-3;
    let ball = Ballistic::free_fall(Vector3::new(0.45, 0.0, 0.5 + 0.27 + 0.0475)).unwrap();
    let (vo, po) = fall(&ball, 0, 390, dt);
    let mut s = solver(z_axis(dt));
    let first = AxisData {
        position: 0.5,
        velocity: 0.0,
        object_velocity: &vo,
        object_position: &po,
    };
    assert!(s.solve(&first).status.is_solved());
    let plan: Vec<f64> = s.solution().to_vec();
    let (vo1, po1) = fall(&ball, 1, 389, dt);
    let tail = AxisData {
        position: 0.5 + dt * plan[0],
        velocity: plan[0],
        object_velocity: &vo1,
        object_position: &po1,
    };
    s.shift(1);
    let info = *s.solve(&tail);
    assert!(info.status.is_solved(), "{info:?}");
    assert_eq!((info.polish_attempts, info.iterations), (0, 0), "{info:?}");
    let mut fresh = solver(z_axis(dt));
    assert!(fresh.solve(&tail).status.is_solved());
    let dv = max_abs_diff(s.solution(), fresh.solution());
    assert!(
        dv <= 1e-9,
        "warm-checked plan differs from a fresh solve by {dv:e} m/s"
    );
    check_kkt("warm-checked tail", &z_axis(dt), &tail, &s);

    // The same shift with the object 1 cm/s faster: not the tail any more.
    let faster: Vec<f64> = vo1.iter().map(|v| v - 0.01).collect();
    let changed = AxisData {
        object_velocity: &faster,
        ..tail
    };
    let mut s2 = solver(z_axis(dt));
    s2.solve(&first);
    s2.shift(1);
    let info = *s2.solve(&changed);
    assert!(info.status.is_solved(), "{info:?}");
    assert!(info.polish_attempts >= 1, "{info:?}");
    let mut fresh = solver(z_axis(dt));
    fresh.solve(&changed);
    let dv = max_abs_diff(s2.solution(), fresh.solution());
    assert!(dv <= 1e-6, "changed problem: {dv:e} m/s from a fresh solve");
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// `s`'s solution of `data` is the optimum: it passes the dense KKT check and equals a fresh
/// solve's to 1e-6 m/s.
fn assert_optimum(label: &str, config: &AxisConfig, data: &AxisData<'_>, s: &AxisSolver<CAP>) {
    check_kkt(label, config, data, s);
    let mut fresh = solver(*config);
    assert!(fresh.solve(data).status.is_solved(), "{label}: fresh solve");
    let diff = max_abs_diff(s.solution(), fresh.solution());
    assert!(diff <= 1e-6, "{label}: {diff:e} m/s from a fresh solve");
}

/// A lateral axis whose start must ramp at the rate bound, warm from a plan whose ramp went the
/// other way (a tracker's estimate flipping between ticks): the polish pins the new ramp in a
/// few rounds, where one stage per round ran out of rounds (9) and left it to ADMM (25
/// iterations), and lands on the fresh solve's solution.
#[test]
fn a_rate_ramp_at_the_start_is_pinned_in_a_few_polish_rounds() {
    let dt = 1e-3;
    let config = AxisConfig {
        weights: Weights::PAPER_XY,
        limits: AxisLimits {
            position_min: -0.5,
            position_max: 0.5,
            velocity_max: 1.0,
            acceleration_max: 6.0,
        },
        dt,
    };
    let t = 390;
    let line = |x0: f64, v: f64| -> (Vec<f64>, Vec<f64>) {
        let vo = vec![v; t];
        let po = (0..t).map(|k| x0 + v * (k + 1) as f64 * dt).collect();
        (vo, po)
    };
    // The object 2 cm aside moving away at 0.1 m/s: the plate ramps up at 6 m/s² for about
    // 20 ms to follow it.
    let (vo, po) = line(0.02, 0.1);
    let first = AxisData {
        position: 0.0,
        velocity: 0.0,
        object_velocity: &vo,
        object_position: &po,
    };
    let mut s = solver(config);
    let info = *s.solve(&first);
    assert!(info.status.is_solved(), "{info:?}");
    let ramp = s.solution().iter().take_while(|&&v| v > 0.0).count();
    assert!(ramp >= 10, "the plan ramps for {ramp} steps");
    check_kkt("ramp, cold", &config, &first, &s);

    // Next tick the estimate has the object moving the other way: the start ramp flips.
    let (vo1, po1) = line(0.02, -0.1);
    let next = AxisData {
        position: dt * s.solution()[0],
        velocity: s.solution()[0],
        object_velocity: &vo1,
        object_position: &po1,
    };
    s.shift(1);
    let info = *s.solve(&next);
    assert!(info.status.is_solved(), "{info:?}");
    assert_optimum("ramp flipped, warm", &config, &next, &s);
    assert!(
        info.polish_attempts <= 4 && info.iterations == 0,
        "the flipped ramp: {info:?}"
    );
}

/// The vertical axis under a tracker's noise (seeded): the plan turns from a short rise into a
/// ramp down at the rate bound onto the velocity bound, and each tick's estimate moves where
/// the ramps turn and end. Every warm solve is the fresh solve's solution and meets the KKT
/// conditions. The polish's work is bounded: where the active set leaves a ramp running back
/// to a fixed velocity its length is set in closed form, and a ramp run past the velocity
/// bound ends on it (`docs/decisions.md` has the work before and after).
#[test]
fn a_ramp_onto_the_velocity_bound_is_found_by_the_polish_under_noise() {
    let dt = 1e-3;
    let config = z_axis(dt);
    let ball = Ballistic::free_fall(Vector3::new(0.45, 0.0, 0.5 + 0.45 + 0.0475)).unwrap();
    let mut rng = StdRng::seed_from_u64(0x7a_5e_ed);
    let mut s = solver(config);
    let (mut position, mut velocity) = (0.5, 0.0);
    let (mut rounds, mut iterations, mut at_bound) = (0, 0, 0);
    let ticks = 40;
    for tick in 0..ticks {
        let t = 420 - tick;
        let (mut vo, mut po) = fall(&ball, tick, t, dt);
        let (dv, dp) = (
            rng.random_range(-0.03..0.03),
            rng.random_range(-0.003..0.003),
        );
        vo.iter_mut().for_each(|v| *v += dv);
        po.iter_mut().for_each(|p| *p += dp);
        let data = AxisData {
            position,
            velocity,
            object_velocity: &vo,
            object_position: &po,
        };
        if tick > 0 {
            s.shift(1);
        }
        let info = *s.solve(&data);
        assert!(info.status.is_solved(), "tick {tick}: {info:?}");
        assert_optimum(&format!("tick {tick}"), &config, &data, &s);
        if tick > 0 {
            rounds += info.polish_attempts;
            iterations += info.iterations;
        }
        at_bound += usize::from(s.solution().iter().any(|&v| v <= -1.0 + 1e-9));
        (position, velocity) = (position + dt * s.solution()[0], s.solution()[0]);
    }
    assert_eq!(at_bound, ticks, "every plan reaches the velocity bound");
    assert!(
        rounds <= 300 && iterations <= 400,
        "warm ticks: {rounds} polish rounds, {iterations} ADMM iterations"
    );
}

/// The tail certificate (`AxisState::set_tail`): told that the reference is the last one's
/// shifted, the solver keeps an exact stored plan without work only where it still is the
/// optimum. Over seeded cases of the vertical axis (the horizon cut or lengthened by up to six
/// stages, the state on its plan or off it, the velocity bound tightened under the plan or
/// loosened) each solve must equal a fresh solve and pass the dense KKT check, and both
/// outcomes must occur; a zero problem (the rotations' usual one) must be kept whatever the
/// horizon and the bounds do.
#[test]
fn a_kept_tail_is_the_optimum_of_the_new_problem() {
    let dt = 1e-3;
    let ball = Ballistic::free_fall(Vector3::new(0.45, 0.0, 0.5 + 0.27 + 0.0475)).unwrap();
    let mut rng = StdRng::seed_from_u64(0x7a11_5eed);
    let t0 = 390;
    let (vo, po) = fall(&ball, 0, t0, dt);
    let first = AxisData {
        position: 0.5,
        velocity: 0.0,
        object_velocity: &vo,
        object_position: &po,
    };
    let mut polished = solver(z_axis(dt));
    polished.solve(&first);
    // A second solve of the same problem from the first's iterate, not checked first, ends in
    // an accepted polish.
    polished.set_warm_check(false);
    polished.shift(0);
    let info = *polished.solve(&first);
    polished.set_warm_check(true);
    assert_eq!(info.polish, PolishStatus::Success, "{info:?}");
    let plan = polished.solution().to_vec();
    let peak = plan.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let (mut kept, mut solved) = (0, 0);
    for case in 0..40 {
        let mut config = z_axis(dt);
        let mut s = polished.clone();
        let t = (t0 as i64 - 1 + rng.random_range(-6..=6)) as usize;
        let (vo1, po1) = fall(&ball, 1, t, dt);
        let off = [0.0, 1e-13, 1e-4][case % 3];
        let data = AxisData {
            position: 0.5 + dt * plan[0] + off,
            velocity: plan[0],
            object_velocity: &vo1,
            object_position: &po1,
        };
        if case % 4 == 1 {
            config.limits.velocity_max = 0.9 * peak;
        } else if case % 4 == 2 {
            config.limits.velocity_max = 1.1;
            config.limits.acceleration_max = 6.5;
        }
        let l = config.limits;
        s.set_rate_limits(l.velocity_max, l.acceleration_max)
            .unwrap();
        s.shift(1);
        s.set_tail(true);
        let info = *s.solve(&data);
        assert!(info.status.is_solved(), "case {case}: {info:?}");
        assert_optimum(
            &format!("case {case} (T {t}, off {off:e}, {info:?})"),
            &config,
            &data,
            &s,
        );
        if info.work == 0 {
            kept += 1;
        } else {
            solved += 1;
        }
    }
    assert!(kept > 0 && solved > 0, "{kept} kept, {solved} solved again");

    // A plan well inside its velocity bound (a 2 cm offset to close): a bound tightened under
    // it moves no row, yet the plan is no longer feasible; loosened, the plan stays optimal,
    // unless the axis is off its plan (in position or in velocity) by more than rounding.
    let horizontal = AxisConfig {
        weights: Weights::PAPER_XY,
        limits: AxisLimits {
            position_min: -1.0,
            position_max: 1.0,
            velocity_max: 1.0,
            acceleration_max: 6.0,
        },
        dt,
    };
    let (still, offset) = (vec![0.0; CAP], vec![0.02; CAP]);
    let t = 300;
    let first = AxisData {
        position: 0.0,
        velocity: 0.0,
        object_velocity: &still[..t],
        object_position: &offset[..t],
    };
    let mut polished = solver(horizontal);
    polished.solve(&first);
    polished.set_warm_check(false);
    polished.shift(0);
    assert_eq!(polished.solve(&first).polish, PolishStatus::Success);
    polished.set_warm_check(true);
    let plan = polished.solution().to_vec();
    let peak = plan.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    assert!(peak < 0.5, "peak {peak} m/s");
    for (velocity_max, dp, dv, keep) in [
        (0.5 * peak, 0.0, 0.0, false),
        (2.0, 0.0, 0.0, true),
        (2.0, 1e-13, 1e-13, true),
        (2.0, 1e-4, 0.0, false),
        (2.0, 0.0, 1e-4, false),
    ] {
        let mut config = horizontal;
        config.limits.velocity_max = velocity_max;
        let data = AxisData {
            position: dt * plan[0] + dp,
            velocity: plan[0] + dv,
            object_velocity: &still[..t - 1],
            object_position: &offset[..t - 1],
        };
        let mut s = polished.clone();
        s.set_rate_limits(velocity_max, 6.0).unwrap();
        s.shift(1);
        s.set_tail(true);
        let info = *s.solve(&data);
        let label = format!("v_max {velocity_max}, off ({dp:e}, {dv:e})");
        assert!(info.status.is_solved(), "{label}: {info:?}");
        assert_eq!(info.work == 0, keep, "{label}: {info:?}");
        assert_optimum(&label, &config, &data, &s);
    }

    // The zero problem: no reference, at rest.
    let rotation = AxisConfig {
        weights: Weights::PAPER_XY,
        limits: AxisLimits {
            position_min: -3.0,
            position_max: 3.0,
            velocity_max: 1.0,
            acceleration_max: 6.0,
        },
        dt,
    };
    let zeros = vec![0.0; CAP];
    let mut s = solver(rotation);
    let mut t = 300;
    for tick in 0..30 {
        let data = AxisData {
            position: 0.0,
            velocity: 0.0,
            object_velocity: &zeros[..t],
            object_position: &zeros[..t],
        };
        s.set_tail(tick > 0);
        let info = *s.solve(&data);
        assert!(info.status.is_solved(), "tick {tick}: {info:?}");
        if tick > 0 {
            assert_eq!(
                info.work, 0,
                "tick {tick}: the zero plan not kept: {info:?}"
            );
        }
        assert!(s.solution().iter().all(|&v| v == 0.0), "tick {tick}");
        s.set_rate_limits(rng.random_range(0.5..1.5), rng.random_range(4.0..8.0))
            .unwrap();
        s.shift(1);
        t = t - 1 + rng.random_range(0..=2) * 3 - 3;
    }
}

/// A solve that the work budget stops inside its polish goes on from the polish's working set
/// in the next solve (`AxisState`'s carried working set) instead of guessing again from the
/// unconverged iterate. The vertical axis of a 1 ms planner (T ≈ 400), cold, re-solved each
/// tick on a receding horizon with a per-solve budget of a few polish rounds, must converge to
/// a fresh solve's optimum within a bounded number of ticks, and every unfinished solve must
/// stay within its budget and its bounds.
#[test]
fn a_polish_stopped_by_the_budget_goes_on_from_its_working_set() {
    let dt = 1e-3;
    let config = z_axis(dt);
    let (lo, hi) = config.bounds();
    for (drop, budget) in [(0.27, 8), (0.27, 12), (0.45, 8), (0.45, 16)] {
        let ball = Ballistic::free_fall(Vector3::new(0.45, 0.0, 0.5 + drop + 0.0475)).unwrap();
        let t0 = ((2.0 * (drop + 0.5 - 0.15) / 9.81f64).sqrt() / dt) as usize;
        let mut s = solver(config);
        s.set_work_budget(budget);
        let (mut position, mut velocity) = (0.5, 0.0);
        let mut solved_at = None;
        for tick in 0..60 {
            let t = t0 - tick;
            let (vo, po) = fall(&ball, tick, t, dt);
            let data = AxisData {
                position,
                velocity,
                object_velocity: &vo,
                object_position: &po,
            };
            if tick > 0 {
                s.shift(1);
            }
            let info = *s.solve(&data);
            let label = format!("{drop} m, budget {budget}, tick {tick}");
            assert!(info.work <= budget, "{label}: {info:?}");
            if info.status.is_solved() {
                assert_optimum(&label, &config, &data, &s);
                solved_at = Some(tick);
                break;
            }
            assert_eq!(info.status, Status::MaxIterations, "{label}");
            // Unfinished, the executed solution still respects the rate and velocity bounds.
            assert_bound_respecting(&label, velocity, s.solution(), lo, hi);
            (position, velocity) = (position + dt * s.solution()[0], s.solution()[0]);
        }
        let tick = solved_at.unwrap_or_else(|| panic!("{drop} m, budget {budget}: unsolved"));
        println!("{drop} m, budget {budget}: solved at tick {tick}");
        // Measured: ticks 25, 17, 32 and 7. Continuing ADMM alone instead: tick 58 for the
        // first, and the second ends at tick 41 on ADMM's tolerance, 3.3e-6 m/s from the
        // optimum.
        assert!(
            tick <= 40,
            "{drop} m, budget {budget}: solved at tick {tick}"
        );
    }
}

/// `v`, started from `v_prev`, within the rate and velocity bounds `lo`, `hi` (rows 0, 1).
fn assert_bound_respecting(label: &str, v_prev: f64, v: &[f64], lo: [f64; 3], hi: [f64; 3]) {
    let mut before = v_prev;
    for (k, &u) in v.iter().enumerate() {
        let step = u - before;
        assert!(
            step >= lo[0] - 1e-12 && step <= hi[0] + 1e-12,
            "{label}: stage {k}"
        );
        assert!(
            u >= lo[1] - 1e-12 && u <= hi[1] + 1e-12,
            "{label}: stage {k}"
        );
        before = u;
    }
}

/// The data of a fall `(object velocities, lowest points)` from the state (p, v).
fn axis_data(fall: &(Vec<f64>, Vec<f64>), position: f64, velocity: f64) -> AxisData<'_> {
    AxisData {
        position,
        velocity,
        object_velocity: &fall.0,
        object_position: &fall.1,
    }
}

/// A solve given no work (`set_work_budget(0)`) keeps its warm start, made bound-respecting,
/// reports that nothing was solved, and changes nothing about how the next solve starts: a
/// cold solver left without work first solves later exactly as one that starts then, and a
/// receding-horizon solve whose ticks are left without work at random (seeded) still reaches
/// a fresh solve's optimum, with every tick within its bounds.
#[test]
fn a_solve_without_work_keeps_its_warm_start_and_the_next_goes_on() {
    let dt = 1e-3;
    let config = z_axis(dt);
    let (lo, hi) = config.bounds();
    let drop = 0.27;
    let ball = Ballistic::free_fall(Vector3::new(0.45, 0.0, 0.5 + drop + 0.0475)).unwrap();
    let t0 = ((2.0 * (drop + 0.5 - 0.15) / 9.81f64).sqrt() / dt) as usize;

    // Cold and left without work, then solved: as a solver that starts at the second tick.
    let (f0, f1) = (fall(&ball, 0, t0, dt), fall(&ball, 1, t0 - 1, dt));
    let mut idle_first = solver(config);
    idle_first.set_work_budget(0);
    let info = *idle_first.solve(&axis_data(&f0, 0.5, 0.0));
    assert_eq!(info.status, Status::MaxIterations);
    assert_eq!(info.work, 0);
    assert!(info.dual_res.is_infinite(), "{info:?}");
    assert!(
        info.prim_res.is_finite() && info.objective.is_some_and(f64::is_finite),
        "{info:?}"
    );
    assert_bound_respecting("cold, no work", 0.0, idle_first.solution(), lo, hi);
    // Its plan is the rollout that follows the object as the bounds allow, with no
    // multipliers, its objective and position violation those of that rollout.
    let data0 = axis_data(&f0, 0.5, 0.0);
    let (mut v, mut p, mut viol) = (0.0_f64, 0.5, 0.0_f64);
    let rollout: Vec<f64> =
        f0.0.iter()
            .map(|&vo| {
                v = vo
                    .clamp(lo[VELOCITY], hi[VELOCITY])
                    .clamp(v + lo[RATE], v + hi[RATE]);
                p += dt * v;
                viol = viol.max(lo[POSITION] - p).max(p - hi[POSITION]);
                v
            })
            .collect();
    assert_eq!(idle_first.solution(), &rollout[..]);
    assert_eq!(info.objective, Some(objective(&config, &data0, &rollout)));
    assert_eq!(info.prim_res, viol);
    for class in [RATE, VELOCITY, POSITION] {
        assert!(idle_first.dual(class).all(|y| y == 0.0), "class {class}");
    }
    let v0 = idle_first.solution()[0];
    let (p1, v1) = (0.5 + dt * v0, v0);
    idle_first.set_work_budget(8);
    idle_first.shift(1);
    let mut late = solver(config);
    late.set_work_budget(8);
    let a = *idle_first.solve(&axis_data(&f1, p1, v1));
    let b = *late.solve(&axis_data(&f1, p1, v1));
    assert_eq!(a, b);
    assert_eq!(idle_first.solution(), late.solution());

    // A receding horizon with ticks left without work at random.
    for seed in 0..4 {
        let mut rng = StdRng::seed_from_u64(seed);
        let mut s = solver(config);
        let (mut position, mut velocity) = (0.5, 0.0);
        let mut solved_at = None;
        for tick in 0..80 {
            let f = fall(&ball, tick, t0 - tick, dt);
            let data = axis_data(&f, position, velocity);
            if tick > 0 {
                s.shift(1);
            }
            let idle = rng.random_bool(0.4);
            s.set_work_budget(if idle { 0 } else { 8 });
            let info = *s.solve(&data);
            let label = format!("seed {seed}, tick {tick}");
            assert_bound_respecting(&label, velocity, s.solution(), lo, hi);
            if idle {
                // Only the tail certificate's O(1) keep is open to a solve without work; else
                // it is unfinished, its dual residual not evaluated.
                assert_eq!(info.work, 0, "{label}");
                let kept = info.status.is_solved() && info.polish == PolishStatus::NotAttempted;
                let unfinished =
                    info.status == Status::MaxIterations && info.dual_res.is_infinite();
                assert!(kept || unfinished, "{label}: {info:?}");
            }
            if info.status.is_solved() {
                assert_optimum(&label, &config, &data, &s);
                solved_at.get_or_insert(tick);
            }
            (position, velocity) = (position + dt * s.solution()[0], s.solution()[0]);
        }
        let tick = solved_at.unwrap_or_else(|| panic!("seed {seed}: never solved"));
        println!("seed {seed}: first solved at tick {tick}");
        assert!(tick <= 60, "seed {seed}: first solved at tick {tick}");
    }
}

/// An axis at rest on a zero reference, with either weights (β > γ, and β = γ where a position
/// off zero costs nothing to keep) and its position at zero, inside its bounds, on one, or just
/// off one: the solve is Clarabel's optimum and a KKT point of the dense problem, and it spends
/// no work exactly where x ≡ 0 is the optimum with every row strictly inside its bounds (seeded
/// cases; a tiny velocity or reference entry makes a case not at rest).
#[test]
fn an_axis_at_rest_is_solved_at_zero_without_work_where_that_is_the_optimum() {
    let mut rng = StdRng::seed_from_u64(0x5e77_1ed0);
    let (mut settled, mut solved) = (0, 0);
    let mut worst = [0.0_f64; 2];
    for case in 0..120 {
        let weights = if case % 2 == 0 {
            Weights::PAPER_XY
        } else {
            Weights::PAPER_Z
        };
        let config = AxisConfig {
            weights,
            limits: AxisLimits {
                position_min: -0.5,
                position_max: 0.5,
                velocity_max: 2.5,
                acceleration_max: 25.0,
            },
            dt: 1e-3,
        };
        let t = rng.random_range(1..=300);
        let position = match (case / 2) % 5 {
            0 => 0.0,
            1 => rng.random_range(-0.4..0.4),
            2 => 0.5,
            3 => -0.5 + 1e-9,
            _ => rng.random_range(-1e-12..1e-12),
        };
        let velocity = if rng.random_bool(0.8) { 0.0 } else { 1e-9 };
        let (mut vo, po) = (vec![0.0; t], vec![0.0; t]);
        if rng.random_bool(0.15) {
            vo[rng.random_range(0..t)] = 1e-6;
        }
        let data = AxisData {
            position,
            velocity,
            object_velocity: &vo,
            object_position: &po,
        };
        let mut s = solver(config);
        let info = *s.solve(&data);
        let label = format!("case {case}");
        assert!(info.status.is_solved(), "{label}: {info:?}");
        check_kkt(&label, &config, &data, &s);
        let at_rest = velocity == 0.0
            && vo.iter().all(|&x| x == 0.0)
            && position.abs() < 0.5
            && (position == 0.0 || weights.beta == weights.gamma);
        // Where a row sits on or next to its bound Clarabel's interior point stops up to 1e-6
        // off it; its objective is never below ours.
        let r = solve_axis(&config, &data, Accuracy::Tight);
        let diff = max_abs_diff(s.solution(), &r.velocities);
        worst[usize::from(at_rest)] = worst[usize::from(at_rest)].max(diff);
        assert!(diff <= 1e-5, "{label}: {diff:e} m/s from Clarabel");
        let (ours, theirs) = (
            objective(&config, &data, s.solution()),
            objective(&config, &data, &r.velocities),
        );
        assert!(
            ours <= theirs + 1e-9 * theirs.abs().max(1.0),
            "{label}: objective {ours} against Clarabel's {theirs}"
        );
        if at_rest {
            settled += 1;
            assert_eq!(
                (info.work, info.iterations, info.polish_attempts),
                (0, 0, 0),
                "{label}: {info:?}"
            );
            assert!(s.solution().iter().all(|&x| x == 0.0), "{label}");
        } else {
            solved += 1;
            assert!(
                info.work > 0,
                "{label}: not at rest, solved without work: {info:?}"
            );
        }
    }
    println!(
        "{settled} settled at rest, {solved} solved; max |Δv| against Clarabel {:.1e} and {:.1e}",
        worst[1], worst[0]
    );
    assert!(
        settled >= 30 && solved >= 30,
        "{settled} settled, {solved} solved"
    );
}

/// A held axis (a rotation: a zero reference) given no work from rest or near it, cold and
/// warm: its plan, residual and objective are those of the whole sweep written out here, to
/// the bit, whatever signs of zero its state and reference carry (seeded cases); without the
/// objective (`Settings::objective` off), the same plan and residual. Where it is at rest and
/// its position costs nothing to keep, the solve is instead solved at x ≡ +0 without work.
#[test]
fn a_held_axis_without_work_is_the_whole_sweep_to_the_bit() {
    let dt = 1e-3;
    let config = AxisConfig {
        weights: Weights::PAPER_XY,
        limits: AxisLimits {
            position_min: -1.0,
            position_max: 1.0,
            velocity_max: 1.0,
            acceleration_max: 20.0,
        },
        dt,
    };
    let (lo, hi) = config.bounds();
    let mut rng = StdRng::seed_from_u64(0x0e1d_2e57);
    let (mut rests, mut sweeps) = (0, 0);
    for case in 0..200 {
        let t = rng.random_range(1..=400);
        // Zeros of either sign, with a few stages off zero.
        let signed = |rng: &mut StdRng| if rng.random_bool(0.2) { -0.0 } else { 0.0 };
        let mut vo: Vec<f64> = (0..t).map(|_| signed(&mut rng)).collect();
        let mut po: Vec<f64> = (0..t).map(|_| signed(&mut rng)).collect();
        if rng.random_bool(0.3) {
            let k = rng.random_range(0..t);
            vo[k] = rng.random_range(-0.01..0.01);
            po[rng.random_range(0..t)] = rng.random_range(-0.01..0.01);
        }
        let position = match case % 4 {
            0 => 0.0,
            1 => -0.0,
            _ => rng.random_range(-0.05..0.05),
        };
        let velocity = match case % 3 {
            0 => 0.0,
            1 => -0.0,
            _ => rng.random_range(-0.1..0.1),
        };
        let data = AxisData {
            position,
            velocity,
            object_velocity: &vo,
            object_position: &po,
        };
        for objective in [true, false] {
            let warm = case % 2 == 1;
            let settings = Settings {
                objective,
                ..Settings::default()
            };
            let mut s: Box<AxisSolver<CAP>> = Box::new(AxisSolver::new(config, settings).unwrap());
            let from: Vec<f64> = if warm {
                // A solved plan, shifted by one stage onto this problem (its last velocity held
                // over the added stage); a one-stage plan shifts out whole, and the solve is cold.
                let info = *s.solve(&data);
                assert!(info.status.is_solved(), "case {case}: {info:?}");
                s.shift(1);
                match s.solution().last() {
                    Some(&last) => {
                        let mut x = s.solution().to_vec();
                        x.resize(t, last);
                        x
                    }
                    None => vo.clone(),
                }
            } else {
                vo.clone()
            };
            s.set_work_budget(0);
            s.set_tail(false);
            let info = *s.solve(&data);
            // The sweep: each stage clamped to the bounds from the last, its rows and cost added.
            let (mut v, mut p) = (velocity, position);
            let (mut viol, mut cost) = (0.0_f64, 0.0);
            let mut plan = Vec::with_capacity(t);
            for k in 0..t {
                let u = from[k].clamp(lo[VELOCITY], hi[VELOCITY]);
                let u = if u < v + lo[RATE] {
                    v + lo[RATE]
                } else if u > v + hi[RATE] {
                    v + hi[RATE]
                } else {
                    u
                };
                p += dt * u;
                for x in [lo[POSITION] - p, p - hi[POSITION], u.abs() - hi[VELOCITY]] {
                    if x > viol {
                        viol = x;
                    }
                }
                let w = config.weights;
                let (dv, dp) = (u - vo[k], p - po[k]);
                cost += w.alpha * dv * dv + w.beta * dp * dp - w.gamma * p * p;
                plan.push(u);
                v = u;
            }
            // At rest on a zero reference with a position that costs nothing to keep, x ≡ 0 is
            // the optimum, and the solver says so without work; the sweep gives the same values
            // (zeros of either sign).
            let w = config.weights;
            let at_rest = velocity == 0.0
                && vo.iter().chain(&po).all(|&x| x == 0.0)
                && (position == 0.0 || w.beta == w.gamma);
            if at_rest {
                rests += 1;
                assert_eq!(info.status, Status::Solved, "case {case}: {info:?}");
                assert!(plan.iter().all(|&u| u == 0.0), "case {case}");
                assert!(
                    s.solution().iter().all(|&u| u.to_bits() == 0),
                    "case {case}"
                );
                assert_eq!((info.prim_res, info.dual_res), (0.0, 0.0), "case {case}");
                assert_eq!(info.objective, objective.then_some(0.0), "case {case}");
                assert_eq!(info.work, 0, "case {case}");
                continue;
            }
            sweeps += 1;
            assert_eq!(info.status, Status::MaxIterations, "case {case}: {info:?}");
            let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(s.solution()),
                bits(&plan),
                "case {case}, objective {objective}: plan"
            );
            assert_eq!(
                info.prim_res.to_bits(),
                viol.to_bits(),
                "case {case}, objective {objective}: residual"
            );
            assert_eq!(
                info.objective.map(f64::to_bits),
                objective.then_some((0.5 * cost).to_bits()),
                "case {case}: objective"
            );
        }
    }
    println!("{rests} solves at rest, {sweeps} sweeps");
    assert!(
        rests >= 50 && sweeps >= 200,
        "{rests} at rest, {sweeps} sweeps"
    );
}

/// A planner whose work budget is below one polish round per axis (1 ms steps, T ≈ 400, every
/// axis away from its optimum: a lateral offset, a tilted plate): no plan spends more than the
/// budget, no axis that is not solved goes more than four plans in a row without work, every
/// plan's command respects the rate bounds, an axis reported solved has the unbudgeted
/// planner's plan for the same inputs, and every axis gets solved. (The rotations here never
/// reach their plans exactly, so they need work in every plan, and at budget 4 the plan as a
/// whole is never Planned: one round a plan is shared by five axes.)
#[test]
#[allow(clippy::needless_range_loop)] // axis index into parallel arrays
fn a_budget_below_a_round_per_axis_grants_every_axis_work_in_turn() {
    let free = PlannerConfig {
        dt: 1e-3,
        ..PlannerConfig::default()
    };
    let ball = Ballistic::free_fall(Vector3::new(0.47, -0.03, 0.5 + 0.27 + 0.0475)).unwrap();
    let tilt = UnitQuaternion::from_euler_angles(0.05, -0.04, 0.03);
    for budget in [4, 6, 8, 10] {
        let budgeted = PlannerConfig {
            work_budget: budget,
            ..free
        };
        let mut b = Box::new(Planner::<CAP>::new(budgeted).unwrap());
        let mut f = Box::new(Planner::<CAP>::new(free).unwrap());
        b.reset(UnitQuaternion::identity());
        f.reset(UnitQuaternion::identity());
        let mut pose = Pose::new(Vector3::new(0.45, 0.0, 0.5), tilt);
        let mut twist = Twist::default();
        let mut waited = [0; 6];
        let mut solved_at = [None; 6];
        for k in 0..200 {
            let now = k as f64 * free.dt;
            let plan = *b.plan(now, &pose, &twist, &ball, 0.0);
            let reference = *f.plan(now, &pose, &twist, &ball, 0.0);
            let label = format!("budget {budget}, plan {k}");
            let work: u32 = plan.axes.iter().map(|a| a.work).sum();
            assert!(work <= budget, "{label}: {work}");
            for i in 0..6 {
                let info = plan.axes[i];
                if info.work == 0 && !info.status.is_solved() {
                    waited[i] += 1;
                    assert!(waited[i] <= 4, "{label}: axis {i} waited {}", waited[i]);
                } else {
                    waited[i] = 0;
                }
                if info.status.is_solved() {
                    let d = (plan.velocity[i] - reference.velocity[i]).abs();
                    assert!(
                        d <= 1e-6,
                        "{label}: axis {i} {d:e} from the unbudgeted plan"
                    );
                }
                let current = if i < 3 {
                    twist.linear[i]
                } else {
                    twist.angular[i - 3]
                };
                let a = b.solver(i).unwrap().config().limits.acceleration_max;
                assert!(
                    (plan.velocity[i] - current).abs() <= a * free.dt + 1e-12,
                    "{label}: axis {i}"
                );
            }
            for (at, info) in solved_at.iter_mut().zip(&plan.axes) {
                if info.status.is_solved() {
                    at.get_or_insert(k);
                }
            }
            // Execute the command for one step.
            let v = Vector3::new(plan.velocity[0], plan.velocity[1], plan.velocity[2]);
            let w = Vector3::new(plan.velocity[3], plan.velocity[4], plan.velocity[5]);
            pose.position += v * free.dt;
            pose.orientation = UnitQuaternion::from_scaled_axis(w * free.dt) * pose.orientation;
            twist = Twist {
                linear: v,
                angular: w,
            };
        }
        println!("budget {budget}: each axis first solved at plan {solved_at:?}");
        for (i, k) in solved_at.iter().enumerate() {
            let k = k.unwrap_or_else(|| panic!("budget {budget}: axis {i} never solved"));
            // Measured: the other axes by plan 9 at every budget (each needs two rounds from
            // cold, and gets one in five plans); the vertical one, cold, at plans 116, 76, 56
            // and 55 with one, two, three and four rounds a plan (budgets 4 to 10).
            let bound = if i == 2 { 150 } else { 20 };
            assert!(
                k <= bound,
                "budget {budget}: axis {i} first solved at plan {k}"
            );
        }
    }
}

/// A tracker that re-sends the same flight with a new epoch every tick gives the planner the
/// same reference: the lateral axes' exact plans are kept by the tail certificate (no work),
/// with the plans of a planner told the one estimate throughout. A flight that moves by a
/// micrometre a tick is a new reference along the axis it moves on, solved again there, and the
/// same reference along the others, whose plans are kept: moved along x, the y plans are kept;
/// moved along z (a new height every tick, as an integrator's rounding of the fall gives), both
/// lateral plans are, the same as the one estimate's.
#[test]
fn a_re_sent_estimate_of_the_same_flight_keeps_the_lateral_plans() {
    let release = Vector3::new(0.47, -0.02, 0.5 + 0.27 + 0.0475);
    let ball = Ballistic::free_fall(release).unwrap();
    let mut planners: [Box<Planner<CAP>>; 4] =
        core::array::from_fn(|_| Box::new(Planner::new(PlannerConfig::default()).unwrap()));
    let mut poses = [Pose::new(Vector3::new(0.45, 0.0, 0.5), UnitQuaternion::identity()); 4];
    let mut twists = [Twist::default(); 4];
    // Lateral solves kept: re-sent (x and y), moved along x (x; y), moved along z (x and y).
    let (mut kept, mut moved_kept, mut other_kept, mut lowered_kept) = (0, 0, 0, 0);
    let kept_plan = |info: &Info| {
        info.status.is_solved() && info.work == 0 && info.polish == PolishStatus::NotAttempted
    };
    for tick in 0..60 {
        let now = tick as f64 * 1e-3;
        let s = ball.state_at(now);
        let resent = Ballistic::new(s.position, s.velocity, GRAVITY).unwrap();
        let nudge = |axis: usize| {
            let mut d = Vector3::zeros();
            d[axis] = 1e-6 * tick as f64;
            Ballistic::new(s.position + d, s.velocity, GRAVITY).unwrap()
        };
        let objects = [(ball, 0.0), (resent, now), (nudge(0), now), (nudge(2), now)];
        let mut plans = [None; 4];
        for (i, (planner, (object, epoch))) in planners.iter_mut().zip(objects).enumerate() {
            let plan = *planner.plan(now, &poses[i], &twists[i], &object, epoch);
            assert_eq!(plan.status, PlanStatus::Planned, "tick {tick}, planner {i}");
            let v = Vector3::new(plan.velocity[0], plan.velocity[1], plan.velocity[2]);
            poses[i].position += v * 1e-3;
            twists[i].linear = v;
            plans[i] = Some(plan);
        }
        let [one, re, along_x, along_z] = plans.map(Option::unwrap);
        for axis in [0, 1] {
            let info = re.axes[axis];
            kept += usize::from(kept_plan(&info));
            assert_eq!(info, one.axes[axis], "tick {tick}, axis {axis}");
            if tick > 0 {
                if axis == 0 {
                    moved_kept += usize::from(kept_plan(&along_x.axes[axis]));
                } else {
                    other_kept += usize::from(kept_plan(&along_x.axes[axis]));
                }
                lowered_kept += usize::from(kept_plan(&along_z.axes[axis]));
            }
            assert_eq!(
                along_z.velocity[axis], one.velocity[axis],
                "tick {tick}, axis {axis}: moved along z"
            );
        }
        assert_eq!(re.velocity, one.velocity, "tick {tick}");
    }
    // Measured: 118 of the 120 lateral solves kept (all but the first tick's two); moved along
    // x, none of its 59 x solves and 59 of its 59 y solves; moved along z, 118 of 118.
    assert!(kept >= 100, "kept {kept} of 120");
    assert_eq!(moved_kept, 0, "a moved flight's plan kept");
    assert!(
        other_kept >= 50,
        "moved along x: {other_kept} of 59 y plans kept"
    );
    assert!(
        lowered_kept >= 100,
        "moved along z: {lowered_kept} of 118 lateral plans kept"
    );
}

/// Bounds a warm-up asks for: other than the configuration's, so that a warm-up that left
/// them set would change the plans after it.
struct Scrambled([(f64, f64); 6]);

impl softcatch_core::plan::AxisBoundsHook for Scrambled {
    fn bounds(&mut self, axis: usize, _: &[&[f64]; 6], _: &[f64; 6]) -> Option<(f64, f64)> {
        self.0.get(axis).copied()
    }
}

#[test]
fn a_warm_up_leaves_the_next_plans_the_same_to_the_bit() {
    let mut rng = StdRng::seed_from_u64(0x4e_4ea5);
    let mut refused = 0;
    for case in 0..24 {
        let mut config = PlannerConfig {
            dt: if case % 2 == 0 { 1e-3 } else { 4e-3 },
            work_budget: [u32::MAX, 12, 6][(case / 3) % 3],
            ..PlannerConfig::default()
        };
        // Some solved by ADMM, with ρ updates: the polish only at termination, and a vertical
        // cost the projection does not solve.
        if case % 6 >= 4 {
            config.weights_vertical.gamma = 0.5;
            config.settings.polish = softcatch_core::qp::Polish::AtTermination;
        }
        let mut fresh: Box<Planner<CAP>> = Box::new(Planner::new(config).unwrap());
        let mut warmed = fresh.clone();
        fresh.reset(UnitQuaternion::identity());
        warmed.reset(UnitQuaternion::identity());
        let pose = Pose::new(
            Vector3::new(
                0.45,
                rng.random_range(-0.05..0.05),
                rng.random_range(0.4..0.6),
            ),
            UnitQuaternion::from_euler_angles(0.0, 0.0, rng.random_range(-0.1..0.1)),
        );
        // The warm-up: any flight, from a short throw downwards to a long drop, with bounds
        // and a start of its own.
        let throw = Ballistic::new(
            pose.position
                + Vector3::new(
                    rng.random_range(-0.03..0.03),
                    rng.random_range(-0.03..0.03),
                    rng.random_range(0.05..0.4),
                ),
            Vector3::new(0.0, 0.0, -rng.random_range(0.0..20.0)),
            GRAVITY,
        )
        .unwrap();
        let twist = Twist {
            linear: Vector3::new(0.0, 0.0, rng.random_range(-0.3..0.3)),
            angular: Vector3::zeros(),
        };
        let mut hook = Scrambled(core::array::from_fn(|_| {
            (rng.random_range(0.3..0.9), rng.random_range(2.0..5.0))
        }));
        let plan = warmed.warm_up_with(&pose, &twist, &throw, &mut hook);
        assert!(plan.is_some(), "case {case}: a cold planner warms up");
        assert!(warmed.is_cold(), "case {case}");
        // The catch that follows: a new estimate of the same drop on every plan, some primed.
        let release = pose.position + Vector3::new(0.01, -0.01, rng.random_range(0.2..0.45));
        let primed = case % 4 == 3;
        if primed {
            let ball = Ballistic::free_fall(release).unwrap();
            let a = *fresh.prime_with(&pose, &Twist::default(), &ball, &mut ());
            let b = *warmed.prime_with(&pose, &Twist::default(), &ball, &mut ());
            assert_eq!(format!("{a:?}"), format!("{b:?}"), "case {case}: the prime");
            // A warm planner refuses to warm up, and stays as it is.
            assert!(
                warmed
                    .warm_up_with(&pose, &twist, &throw, &mut ())
                    .is_none()
            );
            refused += 1;
        }
        let mut at = pose;
        for tick in 0..8 {
            let now = (tick + 1) as f64 * config.dt;
            let noise = |rng: &mut StdRng, s: f64| {
                Vector3::new(
                    rng.random_range(-s..s),
                    rng.random_range(-s..s),
                    rng.random_range(-s..s),
                )
            };
            let ball = Ballistic::new(
                release + noise(&mut rng, 2e-3),
                noise(&mut rng, 2e-2),
                GRAVITY,
            )
            .unwrap();
            let a = *fresh.plan(now, &at, &Twist::default(), &ball, 0.0);
            let b = *warmed.plan(now, &at, &Twist::default(), &ball, 0.0);
            assert_eq!(
                format!("{a:?}"),
                format!("{b:?}"),
                "case {case} (dt {}, budget {}), plan {tick}",
                config.dt,
                config.work_budget
            );
            for i in 0..6 {
                let bits = |p: &Planner<CAP>| -> Vec<u64> {
                    p.solver(i)
                        .unwrap()
                        .solution()
                        .iter()
                        .map(|v| v.to_bits())
                        .collect()
                };
                assert_eq!(
                    bits(&fresh),
                    bits(&warmed),
                    "case {case}, plan {tick}, axis {i}"
                );
            }
            at.position += Vector3::from_row_slice(&a.velocity[..3]) * config.dt;
        }
    }
    assert!(refused > 0);
}

/// `Settings::objective` changes the report alone: over seeded receding-horizon sequences of
/// random instances (cold and warm solves, kept tails, solves without work or cut short by a
/// budget, ADMM with the polish at termination), a solver with it off returns the same
/// solution and report to the bit, the objective `None`; with it on the objective is
/// `qp::objective` of the solution, to the bit. The planner, off by default, plans the same as
/// one with it on.
#[test]
fn the_objective_setting_changes_the_report_alone() {
    let mut rng = StdRng::seed_from_u64(0x0b_5ec7);
    let (mut kept, mut idle, mut polished, mut admm) = (0, 0, 0, 0);
    for case in 0..300 {
        let rec = qp_cases::random_box_qp_with_noise(&mut rng, [0.0, 0.02][case % 2]);
        let on = Settings {
            max_iter: 4000,
            polish: if case % 3 == 2 {
                softcatch_core::qp::Polish::AtTermination
            } else {
                softcatch_core::qp::Polish::Eager
            },
            ..Settings::default()
        };
        let off = Settings {
            objective: false,
            ..on
        };
        let mut a: Box<AxisSolver<CAP>> = Box::new(AxisSolver::new(rec.config, on).unwrap());
        let mut b: Box<AxisSolver<CAP>> = Box::new(AxisSolver::new(rec.config, off).unwrap());
        let (mut p, mut v) = (rec.position, rec.velocity);
        let t = rec.object_velocity.len();
        for tick in 0..t.min(6) {
            let budget = [0, 1, 3, 8, u32::MAX][rng.random_range(0..5)];
            for s in [&mut a, &mut b] {
                s.set_work_budget(budget);
                if tick > 0 {
                    // The tail of the same reference, from where the plan put the axis.
                    s.shift(1);
                    s.set_tail(case % 4 < 2);
                }
            }
            if tick > 0 {
                (p, v) = a.start();
            }
            let data = AxisData {
                position: p,
                velocity: v,
                object_velocity: &rec.object_velocity[tick..],
                object_position: &rec.object_position[tick..],
            };
            let ia = *a.solve(&data);
            let ib = *b.solve(&data);
            let label = format!("case {case}, tick {tick}, budget {budget}");
            let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(a.solution()), bits(b.solution()), "{label}");
            assert_eq!(ib.objective, None, "{label}");
            assert_eq!(
                Info {
                    objective: None,
                    ..ia
                },
                ib,
                "{label}"
            );
            assert_eq!(
                ia.objective.map(f64::to_bits),
                Some(objective(&rec.config, &data, a.solution()).to_bits()),
                "{label}: {ia:?}"
            );
            kept += usize::from(
                ia.status.is_solved() && ia.work == 0 && ia.polish == PolishStatus::NotAttempted,
            );
            idle += usize::from(ia.status == Status::MaxIterations && ia.dual_res.is_infinite());
            polished += usize::from(ia.polish == PolishStatus::Success);
            admm += usize::from(ia.iterations > 0);
            if a.solution().is_empty() {
                break;
            }
        }
    }
    println!("kept {kept}, without work {idle}, polished {polished}, with ADMM {admm}");
    assert!(
        kept > 0 && idle > 0 && polished > 0 && admm > 0,
        "paths: kept {kept}, without work {idle}, polished {polished}, with ADMM {admm}"
    );

    // The planner: off by default, the same plans as with it on, over a noisy catch.
    let release = Vector3::new(0.47, -0.02, 0.5 + 0.27 + 0.0475);
    for budget in [u32::MAX, 6] {
        let off = PlannerConfig {
            work_budget: budget,
            ..PlannerConfig::default()
        };
        assert!(!off.settings.objective);
        let mut on = off;
        on.settings.objective = true;
        let mut planners: [Box<Planner<CAP>>; 2] =
            [off, on].map(|c| Box::new(Planner::new(c).unwrap()));
        let mut pose = Pose::new(Vector3::new(0.45, 0.0, 0.5), UnitQuaternion::identity());
        for tick in 0..40 {
            let now = tick as f64 * 1e-3;
            let noise = Vector3::new(
                rng.random_range(-2e-3..2e-3),
                rng.random_range(-2e-3..2e-3),
                rng.random_range(-2e-3..2e-3),
            );
            let ball = Ballistic::new(release + noise, Vector3::zeros(), GRAVITY).unwrap();
            let [p_off, p_on] = planners
                .each_mut()
                .map(|pl| *pl.plan(now, &pose, &Twist::default(), &ball, 0.0));
            let label = format!("budget {budget}, tick {tick}");
            assert_eq!(
                p_off.velocity.map(f64::to_bits),
                p_on.velocity.map(f64::to_bits),
                "{label}"
            );
            assert_eq!(p_off.status, p_on.status, "{label}");
            for (x, y) in p_off.axes.iter().zip(&p_on.axes) {
                assert_eq!(x.objective, None, "{label}");
                assert!(y.objective.is_some(), "{label}");
                assert_eq!(
                    *x,
                    Info {
                        objective: None,
                        ..*y
                    },
                    "{label}"
                );
            }
            pose.position += Vector3::from_row_slice(&p_off.velocity[..3]) * 1e-3;
        }
    }
}
