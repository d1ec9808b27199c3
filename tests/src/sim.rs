//! Pieces of closed-loop runs on the fixture shared by the control and contact tests.

use nalgebra::Vector3;
use softcatch_core::control::{CartesianImpedance, ControllerConfig, DampingDesign};
use softcatch_fixtures::PlantConfig;
use softcatch_fixtures::ball::BallState;

/// The default plant with the ball so far away (1000 m up, off to the side) that it plays no
/// part: it needs 14 s to reach the floor.
pub fn no_ball() -> PlantConfig {
    PlantConfig {
        ball0: BallState {
            position: Vector3::new(-3.0, -3.0, 1000.0),
            ..BallState::default()
        },
        ..PlantConfig::default()
    }
}

/// The default impedance controller with damping design `damping`.
pub fn impedance(damping: DampingDesign) -> CartesianImpedance {
    let config = ControllerConfig {
        damping,
        ..ControllerConfig::default()
    };
    match CartesianImpedance::new(config) {
        Ok(c) => c,
        Err(e) => panic!("the default controller configuration is valid: {e}"),
    }
}
