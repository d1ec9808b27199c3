//! The Cartesian impedance law on cases computed by hand: identity-like Jacobians, pure
//! translation and rotation errors, the quaternion sign flip, both damping designs, the
//! null-space projector, torque and torque-rate saturation on step inputs, and the safe
//! output on bad input.

use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use softcatch_core::control::{
    CartesianImpedance, ControlFault, ControlStatus, ControllerConfig, DampingDesign, Gains,
    Output, Target, double_diagonal_damping, element_wise_damping, orientation_error,
};
use softcatch_core::limits::RobotLimits;
use softcatch_core::{InputError, Matrix6x7, Matrix7, Pose, RobotState, Twist, Vector6, Vector7};
use softcatch_tests::random;
use softcatch_tests::sim::impedance;

/// J = [I₆ | 0]: joint i moves EE axis i, joint 7 moves nothing. With M = I the null space is
/// joint 7 alone.
fn identity_like() -> RobotState {
    let mut jacobian = Matrix6x7::zeros();
    jacobian.fixed_view_mut::<6, 6>(0, 0).fill_with_identity();
    RobotState {
        time: 1.0,
        q: Vector7::from([0.1, -0.2, 0.3, -1.5, 0.2, 1.4, 0.7]),
        ee_pose: Pose::new(Vector3::new(0.4, 0.1, 0.5), UnitQuaternion::identity()),
        jacobian,
        mass: Matrix7::identity(),
        ..RobotState::default()
    }
}

fn hold(state: &RobotState) -> Target {
    Target {
        pose: state.ee_pose,
        twist: Twist::default(),
        posture: state.q,
        ..Default::default()
    }
}

fn no_posture() -> ControllerConfig {
    ControllerConfig {
        null_space_stiffness: 0.0,
        null_space_damping: 0.0,
        ..ControllerConfig::default()
    }
}

/// Repeats the same tick until the rate limiter has let the command reach the law.
fn settled(c: &mut CartesianImpedance, s: &RobotState, t: &Target, g: &Gains) -> Output {
    let mut out = c.compute(s, t, g);
    for _ in 0..200 {
        out = c.compute(s, t, g);
    }
    assert!(!out.rate_limited, "still ramping: {out:?}");
    out
}

fn gains() -> Gains {
    Gains {
        translational: Matrix3::from_diagonal(&Vector3::new(100.0, 200.0, 300.0)),
        rotational: Matrix3::from_diagonal(&Vector3::new(5.0, 6.0, 7.0)),
    }
}

fn close(a: &Vector7, b: &Vector7, tol: f64) -> bool {
    (a - b).amax() <= tol
}

#[test]
fn pure_translation_error_gives_jt_k_e() {
    let s = identity_like();
    let mut t = hold(&s);
    let e = Vector3::new(0.01, -0.02, 0.03);
    t.pose.position += e;
    let mut c = CartesianImpedance::new(no_posture()).unwrap();
    let out = settled(&mut c, &s, &t, &gains());
    let expected = Vector7::from([1.0, -4.0, 9.0, 0.0, 0.0, 0.0, 0.0]);
    assert!(close(&out.torque, &expected, 1e-12), "{}", out.torque);
    assert_eq!(out.status, ControlStatus::Nominal);
    assert!((out.pose_error - Vector6::new(0.01, -0.02, 0.03, 0.0, 0.0, 0.0)).amax() < 1e-15);
}

#[test]
fn pure_rotation_error_gives_jt_k_theta_axis() {
    let s = identity_like();
    let mut t = hold(&s);
    let axis = Vector3::new(1.0, -2.0, 2.0) / 3.0;
    let theta = 0.3;
    t.pose.orientation = UnitQuaternion::from_scaled_axis(axis * theta);
    let mut c = CartesianImpedance::new(no_posture()).unwrap();
    let out = settled(&mut c, &s, &t, &gains());
    // τ_{4..6} = K_r·θ·u = (5·0.1, 6·(−0.2), 7·0.2); no translational torque.
    let expected = Vector7::from([0.0, 0.0, 0.0, 0.5, -1.2, 1.4, 0.0]);
    assert!(close(&out.torque, &expected, 1e-12), "{}", out.torque);
}

#[test]
fn rotation_error_is_the_rotation_vector_in_the_base_frame() {
    // Current orientation not the identity: the error q_d ⊗ q⁻¹ is expressed in O.
    let q = UnitQuaternion::from_euler_angles(0.4, -0.7, 1.2);
    let delta = Vector3::new(0.05, 0.1, -0.2);
    let qd = UnitQuaternion::from_scaled_axis(delta) * q;
    let e = orientation_error(&qd, &q);
    assert!((e - delta).norm() < 1e-12, "{e}");
    // Tiny errors keep full relative precision (no acos near 1).
    let tiny = Vector3::new(1e-10, -2e-10, 3e-10);
    let e = orientation_error(&(UnitQuaternion::from_scaled_axis(tiny) * q), &q);
    // (1e-15 absolute covers the rounding of composing q_d; an acos-based angle returns 0.)
    assert!((e - tiny).norm() < 1e-15, "{e}");
    assert_eq!(orientation_error(&q, &q), Vector3::zeros());
}

#[test]
fn quaternion_sign_flip_takes_the_short_way() {
    let q = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
    let delta = Vector3::new(0.0, 0.0, 0.25);
    let qd = UnitQuaternion::from_scaled_axis(delta) * q;
    // −q_d is the same orientation; without the flip the error would be 2π − 0.25 the other
    // way round.
    let negated = UnitQuaternion::new_unchecked(-qd.into_inner());
    assert!(negated.coords.dot(&q.coords) < 0.0);
    let e = orientation_error(&negated, &q);
    assert!((e - delta).norm() < 1e-12, "{e}");
    // A desired orientation 350° about z away is 10° the other way.
    let far =
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 2.0 * core::f64::consts::PI - 0.1);
    assert!(far.w < 0.0);
    let e = orientation_error(&far, &UnitQuaternion::identity());
    assert!((e - Vector3::new(0.0, 0.0, -0.1)).norm() < 1e-12, "{e}");
    // Through the controller: the negated target commands the same torque.
    let s = identity_like();
    let mut t = hold(&s);
    t.pose.orientation = UnitQuaternion::from_scaled_axis(delta);
    let mut c = CartesianImpedance::new(no_posture()).unwrap();
    let a = settled(&mut c, &s, &t, &gains());
    t.pose.orientation = UnitQuaternion::new_unchecked(-t.pose.orientation.into_inner());
    let b = settled(&mut c, &s, &t, &gains());
    assert!(close(&a.torque, &b.torque, 1e-12));
    assert!((a.torque[5] - 7.0 * 0.25).abs() < 1e-12);
}

#[test]
fn element_wise_damping_uses_the_diagonal_of_a_full_stiffness() {
    let mut k = Matrix6::zeros();
    k.fixed_view_mut::<3, 3>(0, 0).copy_from(&Matrix3::new(
        400.0, 100.0, 0.0, //
        100.0, 900.0, -50.0, //
        0.0, -50.0, 100.0,
    ));
    k[(3, 3)] = 16.0;
    k[(4, 4)] = 25.0;
    k[(5, 5)] = 0.0;
    let d = element_wise_damping(&k, 0.707);
    let expected = [20.0, 30.0, 10.0, 4.0, 5.0, 0.0].map(|r| 2.0 * 0.707 * r);
    for i in 0..6 {
        for j in 0..6 {
            let want = if i == j { expected[i] } else { 0.0 };
            assert!(
                (d[(i, j)] - want).abs() < 1e-12,
                "D[{i},{j}] = {}",
                d[(i, j)]
            );
        }
    }
}

#[test]
fn double_diagonalisation_reduces_to_element_wise_for_unit_inertia_and_diagonal_k() {
    let k = Matrix6::from_diagonal(&Vector6::new(750.0, 300.0, 50.0, 20.0, 10.0, 1.0));
    let dd = double_diagonal_damping(&k, &Matrix6::identity(), 0.707).unwrap();
    let ew = element_wise_damping(&k, 0.707);
    assert!((dd - ew).amax() < 1e-10, "{dd}");
    // With a diagonal inertia Λ = diag(m), each axis gets 2ζ√(k·m).
    let m = Vector6::new(2.0, 3.0, 0.5, 0.01, 0.02, 0.007);
    let dd =
        double_diagonal_damping(&k, &Matrix6::from_diagonal(&m.map(|x| 1.0 / x)), 0.707).unwrap();
    for i in 0..6 {
        let want = 2.0 * 0.707 * (k[(i, i)] * m[i]).sqrt();
        assert!(
            (dd[(i, i)] - want).abs() < 1e-9 * want.max(1.0),
            "{i}: {}",
            dd[(i, i)]
        );
    }
    assert!((dd - Matrix6::from_diagonal(&dd.diagonal())).amax() < 1e-9);
}

#[test]
fn double_diagonalisation_gives_every_mode_the_damping_ratio() {
    // Full SPD inertia and stiffness: in coordinates where Λ = I (x = L⁻ᵀ y, Λ = LLᵀ), the
    // damping must be 2ζ times the square root of the stiffness: B² = 4ζ²A with
    // A = L⁻¹KL⁻ᵀ, B = L⁻¹DL⁻ᵀ, and B symmetric positive definite.
    let a = Matrix6::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 - 2.0);
    let lambda = a * a.transpose() + Matrix6::identity() * 0.5;
    let b = Matrix6::from_fn(|i, j| ((i * 5 + j * 11) % 7) as f64 - 3.0);
    let k = b * b.transpose() * 40.0 + Matrix6::identity();
    let lambda_inv = lambda.try_inverse().unwrap();
    let zeta = 0.707;
    let d = double_diagonal_damping(&k, &lambda_inv, zeta).unwrap();
    let l = lambda.cholesky().unwrap().l();
    let li = l.try_inverse().unwrap();
    let am = li * k * li.transpose();
    let bm = li * d * li.transpose();
    let residual = (bm * bm - am * (4.0 * zeta * zeta)).amax() / am.amax();
    assert!(residual < 1e-9, "{residual:e}");
    assert!(bm.cholesky().is_some());
    assert!((d - d.transpose()).amax() < 1e-9 * d.amax());
}

#[test]
fn damping_acts_on_the_twist_error() {
    let s0 = identity_like();
    let mut s = s0;
    s.dq = Vector7::from([0.01, 0.0, -0.02, 0.0, 0.0, 0.03, 0.5]);
    let mut t = hold(&s);
    t.twist.linear = Vector3::new(0.0, 0.01, 0.0);
    let mut c = CartesianImpedance::new(no_posture()).unwrap();
    let out = settled(&mut c, &s, &t, &gains());
    let d = [100.0, 200.0, 300.0, 5.0, 6.0, 7.0].map(|k: f64| 2.0 * 0.707 * k.sqrt());
    // ė = ẋ_d − J q̇ = (−0.01, 0.01, 0.02, 0, 0, −0.03); joint 7 moves nothing.
    let e = [-0.01, 0.01, 0.02, 0.0, 0.0, -0.03];
    let expected = Vector7::from_fn(|i, _| if i < 6 { d[i] * e[i] } else { 0.0 });
    assert!(close(&out.torque, &expected, 1e-12), "{}", out.torque);
}

#[test]
fn coriolis_is_added() {
    let mut s = identity_like();
    s.coriolis = Vector7::from([0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7]);
    let mut c = CartesianImpedance::new(ControllerConfig::default()).unwrap();
    let out = settled(&mut c, &s, &hold(&s), &gains());
    assert!(close(&out.torque, &s.coriolis, 1e-15), "{}", out.torque);
}

#[test]
fn posture_torque_stays_in_the_null_space() {
    // Identity-like J and M = I: the null space is joint 7, the projector diag(0,…,0,1).
    let s = identity_like();
    let mut t = hold(&s);
    t.posture = s.q + Vector7::from([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.05]);
    let config = ControllerConfig::default();
    let mut c = CartesianImpedance::new(config).unwrap();
    let out = settled(&mut c, &s, &t, &gains());
    let mut expected = Vector7::zeros();
    expected[6] = config.null_space_stiffness * 0.05;
    assert!(close(&out.torque, &expected, 1e-12), "{}", out.torque);

    // A general arm: the posture torque produces no EE acceleration, J M⁻¹ τ_null = 0.
    let mut rng = StdRng::seed_from_u64(6);
    let mut s = s;
    s.jacobian = random::jacobian(&mut rng);
    s.mass = random::spd_mass(&mut rng, 1.0);
    let mut without = CartesianImpedance::new(no_posture()).unwrap();
    let base = settled(&mut without, &s, &t, &gains());
    let with = settled(&mut c, &s, &t, &gains());
    assert_eq!(with.status, ControlStatus::Nominal);
    let null = with.torque - base.torque;
    assert!(null.amax() > 0.1, "the posture term must act: {null}");
    let accel = s.jacobian * s.mass.try_inverse().unwrap() * null;
    assert!(accel.amax() < 1e-9 * null.amax(), "{accel}");
}

#[test]
fn torque_saturates_and_rate_limits_on_a_step() {
    // A 1 m step in z on the identity-like arm asks for 300 N → 300 Nm on joint 3 (87 max)
    // and a 1 rad step about x asks for 5 Nm on joint 4.
    let s = identity_like();
    let mut t = hold(&s);
    t.pose.position.z += 1.0;
    t.pose.orientation = UnitQuaternion::from_scaled_axis(Vector3::new(1.0, 0.0, 0.0));
    let config = ControllerConfig::default();
    let (lim, step) = (config.torque_limit(), config.torque_step());
    assert!((step[0] - 0.95).abs() < 1e-12 && (lim[2] - 0.95 * 87.0).abs() < 1e-12);
    let mut c = CartesianImpedance::new(no_posture()).unwrap();
    let mut last = Vector7::zeros();
    let mut saturated_at = None;
    for tick in 0..200 {
        let out = c.compute(&s, &t, &gains());
        let change = out.torque - last;
        assert!(change.amax() <= step[0] + 1e-12, "tick {tick}: {change}");
        assert!(out.torque.component_div(&lim).amax() <= 1.0 + 1e-12);
        RobotLimits::PANDA
            .check_torque(&out.torque, &last, 1e-3)
            .unwrap();
        // Joint 3 climbs by exactly one step per tick until the torque limit.
        let want = ((tick + 1) as f64 * step[2]).min(lim[2]);
        assert!(
            (out.torque[2] - want).abs() < 1e-9,
            "tick {tick}: {}",
            out.torque[2]
        );
        if out.torque_saturated && saturated_at.is_none() {
            saturated_at = Some(tick);
        }
        last = out.torque;
    }
    assert!(saturated_at.is_some());
    assert!(
        (last[3] - 5.0).abs() < 1e-12,
        "the unsaturated joint reaches the law"
    );
    // The step back: the command unwinds at the rate limit, not at once.
    let out = c.compute(&s, &hold(&s), &gains());
    assert!(out.rate_limited);
    assert!((out.torque[2] - (lim[2] - step[2])).abs() < 1e-9);
}

#[test]
fn bad_input_ramps_towards_zero_and_names_the_field() {
    let s = identity_like();
    let mut t = hold(&s);
    t.pose.position.x += 0.05; // 5 N on joint 1
    let mut c = CartesianImpedance::new(no_posture()).unwrap();
    let good = settled(&mut c, &s, &t, &gains());
    assert!((good.torque[0] - 5.0).abs() < 1e-12);

    let mut bad = s;
    bad.q[2] = f64::NAN;
    let out = c.compute(&bad, &t, &gains());
    assert_eq!(
        out.status,
        ControlStatus::Fault(ControlFault::Input(InputError::NonFinite {
            field: "robot_state.q"
        }))
    );
    assert!(
        (out.torque[0] - (5.0 - 0.95)).abs() < 1e-12,
        "{}",
        out.torque
    );
    for _ in 0..10 {
        let out = c.compute(&bad, &t, &gains());
        assert!(out.torque.iter().all(|x| x.is_finite()));
    }
    assert_eq!(c.last_torque()[0], 0.0, "ramped to zero and stays there");
    // Recovery: the law resumes from zero at the rate limit.
    let out = c.compute(&s, &t, &gains());
    assert_eq!(out.status, ControlStatus::Nominal);
    assert!((out.torque[0] - 0.95).abs() < 1e-12);

    let fault_field = |c: &mut CartesianImpedance, s: &RobotState, t: &Target, g: &Gains| match c
        .compute(s, t, g)
        .status
    {
        ControlStatus::Fault(ControlFault::Input(e)) => e.field(),
        other => panic!("expected an input fault, got {other:?}"),
    };
    let mut t2 = t;
    t2.twist.angular.y = f64::INFINITY;
    assert_eq!(fault_field(&mut c, &s, &t2, &gains()), "target.twist");
    let mut t2 = t;
    t2.pose.orientation = UnitQuaternion::new_unchecked(t.pose.orientation.into_inner() * 1.1);
    assert_eq!(
        fault_field(&mut c, &s, &t2, &gains()),
        "target.pose.orientation"
    );
    let mut s2 = s;
    s2.ee_pose.orientation =
        UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(0.0, 0.0, 0.0, 0.0));
    assert_eq!(
        fault_field(&mut c, &s2, &t, &gains()),
        "robot_state.ee_pose.orientation"
    );
    let mut g = gains();
    g.translational[(0, 1)] = 50.0; // not symmetric
    assert_eq!(fault_field(&mut c, &s, &t, &g), "gains.translational");
    let mut g = gains();
    g.rotational[(2, 2)] = -1.0; // not positive semi-definite
    assert_eq!(fault_field(&mut c, &s, &t, &g), "gains.rotational");
    let mut s2 = s;
    s2.mass[(4, 4)] = -1.0;
    assert_eq!(
        c.compute(&s2, &t, &gains()).status,
        ControlStatus::Fault(ControlFault::MassNotPositiveDefinite)
    );
    let mut s2 = s;
    s2.jacobian[(0, 0)] = 1e200; // finite, but J·dq and Jᵀ·F overflow
    s2.dq[0] = 1e200;
    assert_eq!(
        c.compute(&s2, &t, &gains()).status,
        ControlStatus::Fault(ControlFault::NonFiniteResult)
    );
}

#[test]
fn a_singular_arm_drops_the_posture_term() {
    let mut s = identity_like();
    s.jacobian.set_column(4, &Vector6::zeros()); // joint 5 moves nothing: J has rank 5
    let mut t = hold(&s);
    t.posture[6] += 0.5;
    t.pose.position.x += 0.01;
    for damping in [
        DampingDesign::ElementWise,
        DampingDesign::DoubleDiagonalisation,
    ] {
        let mut c = impedance(damping);
        let out = settled(&mut c, &s, &t, &gains());
        assert_eq!(out.status, ControlStatus::NearSingular);
        assert_eq!(
            out.damping,
            element_wise_damping(&gains().stiffness(), 0.707)
        );
        let expected = Vector7::from([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert!(close(&out.torque, &expected, 1e-12), "{}", out.torque);
    }
}

#[test]
fn configuration_errors_name_the_field() {
    let field = |c: ControllerConfig| match CartesianImpedance::new(c).unwrap_err() {
        softcatch_core::control::ControlError::Invalid(e) => e.field(),
        other => panic!("{other:?}"),
    };
    let d = ControllerConfig::default();
    assert!(d.validate().is_ok());
    assert_eq!(
        field(ControllerConfig {
            torque_rate_fraction: 1.0,
            ..d
        }),
        "control.torque_rate_fraction"
    );
    assert_eq!(
        field(ControllerConfig {
            torque_fraction: 0.0,
            ..d
        }),
        "control.torque_fraction"
    );
    assert_eq!(
        field(ControllerConfig {
            damping_ratio: f64::NAN,
            ..d
        }),
        "control.damping_ratio"
    );
    assert_eq!(
        field(ControllerConfig {
            null_space_stiffness: -1.0,
            ..d
        }),
        "control.null_space_stiffness"
    );
    assert_eq!(
        field(ControllerConfig { period: 0.0, ..d }),
        "control.period"
    );
}

#[test]
fn reset_seeds_the_rate_limit_inside_the_torque_limit() {
    let s = identity_like();
    let mut c = CartesianImpedance::new(no_posture()).unwrap();
    c.reset(&Vector7::from([10.0, -500.0, f64::NAN, 0.0, 0.0, 0.0, 0.0]));
    assert_eq!(c.last_torque()[1], -0.95 * 87.0);
    assert_eq!(c.last_torque()[2], 0.0);
    let out = c.compute(&s, &hold(&s), &gains());
    assert!((out.torque[0] - 9.05).abs() < 1e-12, "{}", out.torque);
}
