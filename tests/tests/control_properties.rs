//! Seeded property tests of the Cartesian impedance law: over 2·10⁵ calls with random and
//! garbage inputs, the command is always finite, within the torque limit and within one rate
//! step of the previous command, and `compute` never panics nor allocates.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use softcatch_core::control::{
    CartesianImpedance, ControlStatus, ControllerConfig, DampingDesign, Gains, Target,
};
use softcatch_core::limits::RobotLimits;
use softcatch_core::{Pose, RobotState, Twist, Vector7};
use softcatch_tests::alloc::assert_no_alloc;
use softcatch_tests::random;
use softcatch_tests::sim::impedance;

/// Calls per damping design.
const CALLS: usize = 100_000;

fn unit_quaternion(rng: &mut impl Rng) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(
        random::unit_vector(rng) * rng.random_range(0.0..std::f64::consts::PI),
    )
}

fn state(rng: &mut impl Rng, tick: usize) -> RobotState {
    let mass_scale = rng.random_range(0.01..5.0);
    RobotState {
        time: tick as f64 * 1e-3,
        q: random::uniform_matrix(rng, 2.5),
        dq: random::joint_velocity(rng, 2.0),
        tau_j: random::uniform_matrix(rng, 50.0),
        ee_pose: Pose::new(random::uniform_matrix(rng, 1.0), unit_quaternion(rng)),
        jacobian: random::jacobian(rng),
        mass: random::spd_mass(rng, mass_scale),
        coriolis: random::uniform_matrix(rng, 5.0),
        gravity: Vector7::zeros(),
    }
}

fn target(rng: &mut impl Rng, s: &RobotState) -> Target {
    // Mostly near the current pose, sometimes metres away (saturation).
    let reach = if rng.random_bool(0.2) { 10.0 } else { 0.05 };
    Target {
        pose: Pose::new(
            s.ee_pose.position + random::uniform_matrix::<3, 1>(rng, reach),
            unit_quaternion(rng),
        ),
        twist: Twist {
            linear: random::uniform_matrix(rng, 1.0),
            angular: random::uniform_matrix(rng, 2.0),
        },
        posture: s.q + random::uniform_matrix::<7, 1>(rng, 0.5),
        ..Default::default()
    }
}

fn gains(rng: &mut impl Rng) -> Gains {
    // A full SPD translational block like the learned HVS, up to a few thousand N/m.
    let a: Matrix3<f64> = random::uniform_matrix(rng, 1.0);
    let translational = a * a.transpose() * rng.random_range(0.0..1500.0);
    let rotational = Matrix3::from_diagonal(&random::uniform_matrix::<3, 1>(rng, 50.0).abs());
    Gains {
        translational,
        rotational,
    }
}

fn garbage_value(rng: &mut impl Rng) -> f64 {
    [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e300,
        -1e300,
        1e-300,
        f64::MAX,
        0.0,
    ][rng.random_range(0..8)]
}

/// Corrupts one field of the inputs in one of the ways a broken driver or planner could.
fn corrupt(rng: &mut impl Rng, s: &mut RobotState, t: &mut Target, g: &mut Gains) {
    let v = garbage_value(rng);
    match rng.random_range(0..16) {
        0 => s.q[rng.random_range(0..7)] = v,
        1 => s.dq[rng.random_range(0..7)] = v,
        2 => s.jacobian[(rng.random_range(0..6), rng.random_range(0..7))] = v,
        3 => s.mass[(rng.random_range(0..7), rng.random_range(0..7))] = v,
        4 => s.coriolis[rng.random_range(0..7)] = v,
        5 => s.ee_pose.position[rng.random_range(0..3)] = v,
        6 => {
            let mut c = s.ee_pose.orientation.into_inner();
            c.coords[rng.random_range(0..4)] = v;
            s.ee_pose.orientation = UnitQuaternion::new_unchecked(c);
        }
        7 => {
            let c = t.pose.orientation.into_inner() * rng.random_range(0.0..2.0);
            t.pose.orientation = UnitQuaternion::new_unchecked(c);
        }
        8 => t.pose.position[rng.random_range(0..3)] = v,
        9 => t.twist.angular[rng.random_range(0..3)] = v,
        10 => t.posture[rng.random_range(0..7)] = v,
        11 => g.translational[(rng.random_range(0..3), rng.random_range(0..3))] = v,
        12 => g.rotational *= -1.0,
        13 => s.mass = -s.mass,
        14 => {
            // Rank-deficient Jacobian: a singular arm, valid input.
            let col = rng.random_range(0..7);
            s.jacobian.set_column(col, &nalgebra::Vector6::zeros());
            let row = rng.random_range(0..6);
            s.jacobian
                .set_row(row, &nalgebra::RowVector::<f64, nalgebra::U7, _>::zeros());
        }
        _ => {
            s.ee_pose.orientation =
                UnitQuaternion::new_unchecked(Quaternion::new(0.0, 0.0, 0.0, 0.0))
        }
    }
}

#[derive(Debug, Default)]
struct Counts {
    nominal: usize,
    near_singular: usize,
    fault: usize,
    saturated: usize,
    rate_limited: usize,
}

fn run(damping: DampingDesign, seed: u64) -> Counts {
    let config = ControllerConfig {
        damping,
        ..ControllerConfig::default()
    };
    let (lim, step) = (config.torque_limit(), config.torque_step());
    let mut c = CartesianImpedance::new(config).unwrap();
    let mut rng = StdRng::seed_from_u64(seed);
    let mut counts = Counts::default();
    let mut last = Vector7::zeros();
    let (mut s, mut t, mut g) = (RobotState::default(), Target::default(), Gains::default());
    for tick in 0..CALLS {
        // Runs of a fixed valid input (the command converges, then saturates) alternate with
        // fresh random inputs and corrupted ones.
        if tick % 50 == 0 || rng.random_bool(0.3) {
            s = state(&mut rng, tick);
            t = target(&mut rng, &s);
            g = gains(&mut rng);
        }
        let (mut s1, mut t1, mut g1) = (s, t, g);
        if rng.random_bool(0.3) {
            corrupt(&mut rng, &mut s1, &mut t1, &mut g1);
        }
        let out = c.compute(&s1, &t1, &g1);
        let tau = out.torque;
        assert!(tau.iter().all(|x| x.is_finite()), "tick {tick}: {tau}");
        for j in 0..7 {
            assert!(tau[j].abs() <= lim[j], "tick {tick} joint {j}: {}", tau[j]);
            let change = (tau[j] - last[j]).abs();
            assert!(
                change <= step[j] * (1.0 + 1e-12),
                "tick {tick} joint {j}: {change}"
            );
        }
        RobotLimits::PANDA.check_torque(&tau, &last, 1e-3).unwrap();
        assert_eq!(&tau, c.last_torque());
        match out.status {
            ControlStatus::Nominal => counts.nominal += 1,
            ControlStatus::NearSingular => counts.near_singular += 1,
            ControlStatus::Fault(_) => {
                counts.fault += 1;
                // A fault moves the command towards zero, never away.
                for j in 0..7 {
                    assert!(tau[j].abs() <= last[j].abs(), "tick {tick}");
                }
            }
        }
        counts.saturated += usize::from(out.torque_saturated);
        counts.rate_limited += usize::from(out.rate_limited);
        last = tau;
    }
    counts
}

#[test]
fn random_and_garbage_inputs_keep_the_command_safe() {
    for (damping, seed) in [
        (DampingDesign::ElementWise, 1),
        (DampingDesign::DoubleDiagonalisation, 2),
    ] {
        let counts = run(damping, seed);
        println!("{damping:?}, {CALLS} calls: {counts:?}");
        // Every branch was exercised, often.
        assert!(counts.nominal > CALLS / 4, "{counts:?}");
        assert!(counts.fault > CALLS / 10, "{counts:?}");
        assert!(counts.near_singular > 100, "{counts:?}");
        assert!(counts.saturated > 1000, "{counts:?}");
        assert!(counts.rate_limited > CALLS / 4, "{counts:?}");
    }
}

#[test]
fn compute_does_not_allocate() {
    let mut rng = StdRng::seed_from_u64(3);
    let inputs: Vec<_> = (0..2000)
        .map(|tick| {
            let mut s = state(&mut rng, tick);
            let mut t = target(&mut rng, &s);
            let mut g = gains(&mut rng);
            if tick % 3 == 0 {
                corrupt(&mut rng, &mut s, &mut t, &mut g);
            }
            (s, t, g)
        })
        .collect();
    for damping in [
        DampingDesign::ElementWise,
        DampingDesign::DoubleDiagonalisation,
    ] {
        let mut c = impedance(damping);
        let faults = assert_no_alloc("CartesianImpedance::compute", || {
            inputs
                .iter()
                .filter(|(s, t, g)| matches!(c.compute(s, t, g).status, ControlStatus::Fault(_)))
                .count()
        });
        assert!(faults > 100 && faults < 2000, "{faults}");
    }
}
