//! The campaign's conditions: each drawn from its own seed (the distributions are in the
//! module doc of [`super`]), and the envelope rule that says, before any run, whether a draw
//! is one the arm and plate should catch.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal, UnitSphere};
use softcatch_core::capacity::{JointBounds, PlanBoundsConfig, Redundancy, plan_bounds};
use softcatch_core::catcher::Method;
use softcatch_core::predict::GRAVITY;
use softcatch_fixtures::ball::{BallPreset, drop_on_fixed_plate};
use softcatch_fixtures::{Plant, PlantConfig};

use crate::sim::{Disturbances, Scenario, SimError, splitmix64};

/// Standard deviation of the release trigger's position error per axis, m.
pub const RELEASE_POSITION_SIGMA: f64 = 2e-3;

/// The seed of condition `index` of the campaign with master seed `master`: SplitMix64 of the
/// pair, so it does not depend on which thread draws it, nor on the conditions before it.
pub fn condition_seed(master: u64, index: u64) -> u64 {
    splitmix64(splitmix64(master) ^ index.wrapping_mul(0xd6e8_feb8_6659_fd93))
}

/// One drawn condition: the scenario every method runs (the method set per run).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Condition {
    /// Index in the campaign, from 0.
    pub index: usize,
    /// Its scenario (method VM-VIC until a run sets it); the seed is the condition's.
    pub scenario: Scenario,
    /// Magnitude of the drawn F/T bias drift, N/s (its direction is random).
    pub ft_drift_rate: f64,
}

fn uniform(rng: &mut StdRng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

fn log_uniform(rng: &mut StdRng, lo: f64, hi: f64) -> f64 {
    (lo.ln() + (hi.ln() - lo.ln()) * rng.random::<f64>()).exp()
}

/// Draws condition `index` of the campaign with master seed `master`; `duration`: simulated
/// time of each run, s.
pub fn draw(master: u64, index: usize, duration: f64) -> Condition {
    let seed = condition_seed(master, index as u64);
    let mut rng = StdRng::seed_from_u64(seed);
    let preset = if rng.random::<bool>() {
        BallPreset::Soft
    } else {
        BallPreset::Rubber
    };
    let base = Scenario::default().with_ball(preset);
    let height = uniform(&mut rng, 0.15, 0.45);
    let offset_x = uniform(&mut rng, -0.03, 0.03);
    let offset_y = uniform(&mut rng, -0.03, 0.03);
    let ball_mass = uniform(&mut rng, 0.3, 0.7);
    let ball_radius = uniform(&mut rng, 0.040, 0.055);
    let restitution = (base.restitution * uniform(&mut rng, 0.8, 1.2)).clamp(0.01, 1.0);
    let contact_stiffness = base.contact_stiffness * log_uniform(&mut rng, 0.5, 2.0);
    let noise = base.noise * log_uniform(&mut rng, 0.5, 4.0);
    let plate_mass_told = uniform(&mut rng, 0.9, 1.1);
    let plant_mass_scale = uniform(&mut rng, 0.95, 1.05);
    let plant_inertia_scale = uniform(&mut rng, 0.95, 1.05);
    let friction = uniform(&mut rng, 0.5, 2.0);
    let drift_rate = uniform(&mut rng, 0.0, 0.1);
    let direction: [f64; 3] = UnitSphere.sample(&mut rng);
    let ft_latency_ticks = rng.random_range(0..=3u32);
    let release_time_error = uniform(&mut rng, -5e-3, 5e-3);
    let mut release_position_error = [0.0; 3];
    if let Ok(n) = Normal::new(0.0, RELEASE_POSITION_SIGMA) {
        for e in &mut release_position_error {
            *e = n.sample(&mut rng);
        }
    }
    let object_dropout = uniform(&mut rng, 0.0, 0.2);
    let scenario = Scenario {
        height,
        offset_x,
        offset_y,
        ball_mass,
        ball_radius,
        restitution,
        contact_stiffness,
        noise,
        seed,
        duration,
        disturbances: Disturbances {
            plate_mass_told,
            plant_mass_scale,
            plant_inertia_scale,
            friction,
            ft_bias_drift: direction.map(|d| d * drift_rate),
            ft_latency_ticks,
            release_time_error,
            release_position_error,
            object_dropout,
        },
        ..base
    };
    Condition {
        index,
        scenario,
        ft_drift_rate: drift_rate,
    }
}

impl Condition {
    /// The condition's scenario for `method`.
    pub fn scenario(&self, method: Method) -> Scenario {
        Scenario {
            method,
            ..self.scenario
        }
    }
}

/// What the envelope rule needs of the arm and the plate, computed once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    /// Half the plate's side, m.
    pub half_side: f64,
    /// Downward plate speed the plan may reach at the catch pose, m/s.
    pub plate_speed: f64,
    /// Downward plate acceleration the plan may reach there, m/s².
    pub plate_acceleration: f64,
    /// The robot's Cartesian collision threshold along z, N.
    pub force_threshold: f64,
}

/// Where a draw stands against the envelope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvelopeCheck {
    /// The ball's silhouette is on the plate at first contact.
    pub on_plate: bool,
    /// Relative speed left after the best velocity matching, m/s.
    pub residual_speed: f64,
    /// Peak force of that residual impact on a rigid plate, N.
    pub peak_force: f64,
    /// Both hold and the peak stays below the threshold.
    pub inside: bool,
}

impl Envelope {
    /// The envelope of the default fixture: its plate, the catcher's plan bounds at the
    /// catch pose (no impact jump reserved) and its collision thresholds.
    pub fn of_fixture() -> Result<Self, SimError> {
        let p = PlantConfig::default();
        let plant = Plant::new(p).map_err(|e| SimError::Scenario(format!("fixture: {e}")))?;
        let robot = &plant.observation().robot;
        let arm = Redundancy::new(&robot.jacobian)
            .ok_or_else(|| SimError::Scenario("the catch pose is singular".into()))?;
        let (speed, acceleration) = JointBounds::at(&p.limits, &robot.q);
        let bounds = plan_bounds(
            &arm,
            &speed,
            &acceleration,
            &PlanBoundsConfig::default(),
            &nalgebra::zero(),
        )
        .ok_or_else(|| SimError::Scenario("no plan bounds at the catch pose".into()))?;
        Ok(Self {
            half_side: 0.5 * p.tool.plate_side,
            plate_speed: bounds.velocity[2],
            plate_acceleration: bounds.acceleration[2],
            force_threshold: p.collision.cartesian[2],
        })
    }

    /// Whether `scenario`'s draw lies in the envelope.
    pub fn check(&self, s: &Scenario) -> EnvelopeCheck {
        let g = -GRAVITY.z;
        let room = self.half_side - s.ball_radius;
        let on_plate = s.offset_x.abs() <= room && s.offset_y.abs() <= room;
        let fall_time = (2.0 * s.height / g).sqrt();
        let impact_speed = g * fall_time;
        let plate = self.plate_speed.min(self.plate_acceleration * fall_time);
        let residual_speed = (impact_speed - plate).max(0.0);
        let mut ball = s.ball.ball();
        ball.mass = s.ball_mass;
        ball.radius = s.ball_radius;
        let mut contact = s.ball.contact();
        contact.restitution = s.restitution;
        contact.stiffness = s.contact_stiffness;
        // The bare law, without gravity: a soft, lossy ball pressed by its weight may never
        // separate (no `Impact` to report), and the weight adds only m·g ≈ 5 N to the peak.
        let peak_force = if residual_speed > 0.0 {
            drop_on_fixed_plate(&ball, &contact, residual_speed, 0.0, 1e-5)
                .ok()
                .flatten()
                .map_or(f64::INFINITY, |i| i.peak_force)
        } else {
            0.0
        };
        EnvelopeCheck {
            on_plate,
            residual_speed,
            peak_force,
            inside: on_plate && peak_force < self.force_threshold,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_depend_on_the_seed_and_index_only() {
        assert_eq!(draw(7, 3, 1.0), draw(7, 3, 1.0));
        assert_ne!(draw(7, 3, 1.0).scenario, draw(7, 4, 1.0).scenario);
        assert_ne!(draw(7, 3, 1.0).scenario, draw(8, 3, 1.0).scenario);
        for i in 0..200 {
            let c = draw(1, i, 3.0);
            c.scenario.validate().unwrap();
            assert!((0.15..=0.45).contains(&c.scenario.height));
            assert!(c.scenario.disturbances.ft_latency_ticks <= 3);
        }
    }

    #[test]
    fn the_envelope_takes_the_edge_and_the_impact() {
        let e = Envelope::of_fixture().unwrap();
        assert!(e.plate_speed > 0.5 && e.plate_speed < 2.0, "{e:?}");
        let s = Scenario::default();
        let c = e.check(&s);
        assert!(c.inside && c.on_plate, "{c:?}");
        let soft = e.check(&Scenario::default().with_ball(BallPreset::Soft));
        assert!(soft.inside && soft.peak_force.is_finite(), "{soft:?}");
        let edge = Scenario {
            offset_x: e.half_side - s.ball_radius + 1e-3,
            ..s
        };
        assert!(!e.check(&edge).inside);
    }
}
