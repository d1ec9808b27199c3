//! Closed-loop catching sequences: the planner drives an ideal velocity-tracking EE towards a
//! falling ball, tick by tick, and every tick's six axis problems are recorded so that other
//! solvers can be given exactly the same problems.

use nalgebra::{UnitQuaternion, Vector3};
use rand::{SeedableRng, rngs::StdRng};
use rand_distr::{Distribution, Normal};
use softcatch_core::plan::{AXES, Plan, Planner, PlannerConfig};
use softcatch_core::predict::{Ballistic, GRAVITY};
use softcatch_core::qp::{AxisConfig, AxisData};
use softcatch_core::{Pose, Twist};
use std::time::Instant;

/// Horizon capacity used by the harnesses: 512 steps, 0.512 s at Δt = 1 ms.
pub const CAPACITY: usize = 512;

/// Noise on the object estimate, re-drawn every tick (seeded).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateNoise {
    /// Standard deviation of each position component, m.
    pub position_std: f64,
    /// Standard deviation of each velocity component, m/s.
    pub velocity_std: f64,
    /// Seed.
    pub seed: u64,
}

/// One closed-loop catching scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name for reports.
    pub name: String,
    /// Height of the ball's lowest point above the plate at release, m.
    pub drop_height: f64,
    /// Ball centre relative to the plate centre at release (x, y), m.
    pub offset: [f64; 2],
    /// Plate centre (EE) at release, m.
    pub plate: [f64; 3],
    /// EE velocity at release, m/s.
    pub initial_velocity: [f64; 3],
    /// Noise on the object estimate, if any.
    pub noise: Option<EstimateNoise>,
    /// Planner configuration (Δt is also the re-planning period).
    pub planner: PlannerConfig,
}

impl Scenario {
    /// The benchmark's drop: ball 0.27 m above a plate held at (0.45, 0, 0.5) m, a 2 cm / −1 cm
    /// lateral offset so the horizontal axes have work, at rest, no noise.
    pub fn paper_drop(name: &str, dt: f64) -> Self {
        Self {
            name: name.to_owned(),
            drop_height: 0.27,
            offset: [0.02, -0.01],
            plate: [0.45, 0.0, 0.5],
            initial_velocity: [0.0; 3],
            noise: None,
            planner: PlannerConfig {
                dt,
                ..PlannerConfig::default()
            },
        }
    }
}

/// The problem of one axis at one tick, owned.
#[derive(Debug, Clone)]
pub struct AxisRecord {
    /// Axis configuration.
    pub config: AxisConfig,
    /// Measured position.
    pub position: f64,
    /// Measured velocity.
    pub velocity: f64,
    /// Object velocities v_o,k.
    pub object_velocity: Vec<f64>,
    /// Object positions p_o,k+1.
    pub object_position: Vec<f64>,
    /// Our solution.
    pub solution: Vec<f64>,
}

impl AxisRecord {
    /// Borrowed view for the solvers.
    pub fn data(&self) -> AxisData<'_> {
        AxisData {
            position: self.position,
            velocity: self.velocity,
            object_velocity: &self.object_velocity,
            object_position: &self.object_position,
        }
    }
}

/// One tick of a sequence.
#[derive(Debug, Clone)]
pub struct TickRecord {
    /// Time since release, s.
    pub time: f64,
    /// Wall time of our `Planner::plan` call (prediction, six warm-started solves, catching
    /// point), s.
    pub plan_time: f64,
    /// The plan.
    pub plan: Plan,
    /// The six axis problems and our solutions.
    pub axes: Vec<AxisRecord>,
}

/// How a sequence ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ending {
    /// The plate reached the ball's lowest point (the real contact), at this time (s).
    Contact(f64),
    /// The ball reached the floor first.
    Floor,
    /// The planner reported the object gone or an input problem.
    Stopped,
}

/// Runs `scenario` in closed loop until contact, calling `record` for every tick. Returns how it
/// ended. With `keep_records` false the axis problems are not copied (cheaper).
pub fn run(scenario: &Scenario, keep_records: bool, mut record: impl FnMut(TickRecord)) -> Ending {
    let cfg = scenario.planner;
    let dt = cfg.dt;
    let r = cfg.object_radius;
    let release = Vector3::new(
        scenario.plate[0] + scenario.offset[0],
        scenario.plate[1] + scenario.offset[1],
        scenario.plate[2] + scenario.drop_height + r,
    );
    let Ok(truth) = Ballistic::free_fall(release) else {
        return Ending::Stopped;
    };
    let Ok(mut planner) = Planner::<CAPACITY>::new(cfg).map(Box::new) else {
        return Ending::Stopped;
    };
    planner.reset(UnitQuaternion::identity());
    let mut pose = Pose::new(Vector3::from(scenario.plate), UnitQuaternion::identity());
    let mut twist = Twist {
        linear: Vector3::from(scenario.initial_velocity),
        angular: Vector3::zeros(),
    };
    let mut rng = StdRng::seed_from_u64(scenario.noise.map_or(0, |n| n.seed));
    let noise = scenario.noise.map(|n| {
        (
            Normal::new(0.0, n.position_std).expect("finite, non-negative position_std"),
            Normal::new(0.0, n.velocity_std).expect("finite, non-negative velocity_std"),
        )
    });
    for tick in 0..100_000 {
        let now = tick as f64 * dt;
        let s = truth.state_at(now);
        if s.position.z - r <= pose.position.z {
            return Ending::Contact(now);
        }
        if s.position.z - r <= cfg.floor_height {
            return Ending::Floor;
        }
        let (estimate, epoch) = match &noise {
            Some((np, nv)) => {
                let p = s.position + Vector3::from_fn(|_, _| np.sample(&mut rng));
                let v = s.velocity + Vector3::from_fn(|_, _| nv.sample(&mut rng));
                match Ballistic::new(p, v, GRAVITY) {
                    Ok(b) => (b, now),
                    Err(_) => return Ending::Stopped,
                }
            }
            None => (truth, 0.0),
        };
        let start = Instant::now();
        let plan = *planner.plan(now, &pose, &twist, &estimate, epoch);
        let plan_time = start.elapsed().as_secs_f64();
        if !matches!(
            plan.status,
            softcatch_core::plan::PlanStatus::Planned | softcatch_core::plan::PlanStatus::Degraded
        ) {
            return Ending::Stopped;
        }
        let mut axes = Vec::new();
        if keep_records {
            for i in 0..AXES {
                let (Some(solver), Some(data)) = (
                    planner.solver(i),
                    planner.axis_data(
                        i,
                        planner.axis_position(&pose, i),
                        if i < 3 {
                            twist.linear[i]
                        } else {
                            twist.angular[i - 3]
                        },
                    ),
                ) else {
                    continue;
                };
                axes.push(AxisRecord {
                    config: *solver.config(),
                    position: data.position,
                    velocity: data.velocity,
                    object_velocity: data.object_velocity.to_vec(),
                    object_position: data.object_position.to_vec(),
                    solution: solver.solution().to_vec(),
                });
            }
        }
        record(TickRecord {
            time: now,
            plan_time,
            plan,
            axes,
        });
        // The EE tracks the first planned velocity exactly over one planner step.
        let v = Vector3::new(plan.velocity[0], plan.velocity[1], plan.velocity[2]);
        let w = Vector3::new(plan.velocity[3], plan.velocity[4], plan.velocity[5]);
        pose.position += v * dt;
        pose.orientation = UnitQuaternion::from_scaled_axis(w * dt) * pose.orientation;
        twist = Twist {
            linear: v,
            angular: w,
        };
    }
    Ending::Stopped
}
