//! Seeded property tests of the impact model on random robots: the laws it must obey whatever
//! the configuration.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng, rngs::StdRng};
use softcatch_core::impact::{ContactNormal, ImpactParams, predict_impact};
use softcatch_tests::random;

const CASES: usize = 5000;

#[test]
fn restitution_energy_and_momentum_laws_hold() {
    let mut rng = StdRng::seed_from_u64(0x5eed_0001);
    let mut approaching = 0;
    for case in 0..CASES {
        let j = random::jacobian(&mut rng);
        let scale = rng.random_range(0.1..5.0);
        let m = random::spd_mass(&mut rng, scale);
        let dq = random::joint_velocity(&mut rng, 1.0);
        let params = ImpactParams {
            object_mass: rng.random_range(0.05..5.0),
            restitution: rng.random_range(0.0..=1.0),
        };
        let lever = random::unit_vector(&mut rng) * rng.random_range(0.0..0.1);
        let contact = ContactNormal::new(random::unit_vector(&mut rng), lever).unwrap();
        let v_o: Vector3<f64> = random::uniform_matrix(&mut rng, 3.0);
        let imp = predict_impact(&params, &j, &m, &dq, &contact, &v_o).unwrap();

        let eta = contact.as_vector();
        let n = contact.normal();
        let ctx = format!("case {case}: {imp:?}");
        assert!(imp.impulse >= 0.0 && imp.impulse.is_finite(), "{ctx}");
        assert!(imp.mobility.inverse_mass >= 0.0, "{ctx}");

        // Momentum: the object gains F̂·n, the robot's generalised momentum changes by the
        // joint torque impulse, which is −Jᵀη F̂.
        let dp_obj = (imp.object_velocity - v_o) * params.object_mass;
        assert!((dp_obj - n * imp.impulse).norm() < 1e-9, "{ctx}");
        let dp_robot = m * imp.joint_velocity_change;
        assert!(
            (dp_robot - imp.joint_torque_impulse).norm() < 1e-9 * (1.0 + imp.impulse),
            "{ctx}"
        );
        assert!(
            (j.transpose() * eta * (-imp.impulse) - imp.joint_torque_impulse).norm() < 1e-9,
            "{ctx}"
        );

        let ke = |dq: &softcatch_core::Vector7, v: &Vector3<f64>| {
            0.5 * (dq.transpose() * m * dq)[0] + 0.5 * params.object_mass * v.norm_squared()
        };
        let before = ke(&dq, &v_o);
        let after = ke(&(dq + imp.joint_velocity_change), &imp.object_velocity);
        if imp.closing_speed > 0.0 {
            approaching += 1;
            // Newton's law of restitution along η (eq. 3).
            let rel_after = eta.dot(&imp.ee_twist.to_vector()) - n.dot(&imp.object_velocity);
            assert!(
                (rel_after + params.restitution * imp.closing_speed).abs()
                    < 1e-9 * (1.0 + imp.closing_speed),
                "{ctx}"
            );
            // Kinetic energy lost: ½ m_eff (1 − e²) c², never gained.
            let loss = 0.5
                * imp.effective_mass
                * (1.0 - params.restitution.powi(2))
                * imp.closing_speed.powi(2);
            assert!(
                (before - after - loss).abs() < 1e-9 * (1.0 + before),
                "{ctx}"
            );
        } else {
            assert_eq!(imp.impulse, 0.0, "{ctx}");
            assert!((before - after).abs() < 1e-12 * (1.0 + before), "{ctx}");
        }
    }
    // The random draw must exercise both branches in earnest.
    assert!(
        approaching > CASES / 4 && approaching < CASES * 3 / 4,
        "{approaching}"
    );
}

#[test]
fn reflected_mass_is_bounded_by_the_operational_inertia() {
    // w_r = ηᵀΛ⁻¹η lies between the extreme eigenvalues of Λ⁻¹ times |η|².
    let mut rng = StdRng::seed_from_u64(0x5eed_0002);
    for _ in 0..1000 {
        let j = random::jacobian(&mut rng);
        let m = random::spd_mass(&mut rng, 2.0);
        let lambda_inv = softcatch_core::impact::inverse_operational_inertia(&j, &m).unwrap();
        let eig = lambda_inv.symmetric_eigenvalues();
        let contact = ContactNormal::at_origin(random::unit_vector(&mut rng)).unwrap();
        let mob = softcatch_core::impact::mobility(&j, &m, &contact).unwrap();
        assert!(mob.inverse_mass >= eig.min() - 1e-12);
        assert!(mob.inverse_mass <= eig.max() + 1e-12);
        assert!((0.0..=1.0).contains(&mob.ratio));
    }
}
