//! `softcatch pose`: the catching posture of a redundant Franka arm, searched and scored.
//!
//! Velocity matching is bounded by the posture more than by the solver (DESIGN §4b): the same
//! plate height and orientation can be held by a one-parameter family of joint configurations
//! per plate position, and their speed along the impact direction differs by a factor of two.
//! A candidate posture holds the plate at `plate_height`, facing up, inside a region in front
//! of the base; it must keep every joint a margin from its limits, have all links above the
//! base plane, the elbow below the plate and no link over the plate (where the object falls),
//! a gravity load well inside τ_max, and room to follow the plate down by `travel` along the
//! path the controller will take (the joint rates of [`softcatch_core::capacity::resolve`]).
//!
//! What is scored is what the catch needs, in one figure: the impulse of the reference drop,
//! F̂ = (1+e)·m_r·m_o/(m_r+m_o)·c (paper eq. 3–4 along the plate normal), where c is the best
//! closing speed a plate starting at rest can reach within the plan bounds the catcher would
//! derive there ([`softcatch_core::capacity::plan_bounds`], the impact's joint-velocity jump
//! reserved) and m_r the reflected mass along the normal. Lower is better; it rewards speed
//! and acceleration capacity and a light arm along the normal together. The impact forecast's
//! peak joint torque and velocity jump, the gravity and joint-limit margins are reported.
//!
//! The search samples joint configurations uniformly inside the margins, projects each onto
//! the constraint set (plate height and normal) by damped least squares, keeps the feasible
//! ones and refines the best few by random steps along the constraint set. It is seeded:
//! the same arguments give the same posture.

use std::fmt::Write as _;

use nalgebra::{SMatrix, SVector, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use softcatch_core::capacity::{
    JointBounds, PlanBoundsConfig, Redundancy, resolve, vertical_bounds,
};
use softcatch_core::impact::{ContactNormal, ImpactParams, PulseShape, predict_impact};
use softcatch_core::limits::{RobotLimits, RobotModel};
use softcatch_core::types::JOINTS;
use softcatch_core::{Matrix6x7, Vector6, Vector7};
use softcatch_fixtures::panda::{ArmModel, Kinematics};
use softcatch_fixtures::tool::ToolParams;

use crate::cli::Arm;

/// Standard gravity, m/s² (the object's fall).
const G: f64 = 9.806_65;

/// What a catching posture must satisfy and what it is scored against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PostureSpec {
    /// The arm.
    pub robot: RobotModel,
    /// Plate (EE) height above the base plane, m.
    pub plate_height: f64,
    /// Plate position region in front of the base: x_min, x_max, y_min, y_max, m.
    pub region: [f64; 4],
    /// Smallest distance of every joint from its limits, as a fraction of its range.
    pub joint_margin: f64,
    /// Room the plate must have to move straight down from the posture, m.
    pub travel: f64,
    /// Every link origin at least this high above the base plane, m (the base's own joints
    /// 1–2 excepted).
    pub base_clearance: f64,
    /// Links within this horizontal distance of the plate centre must stay this far below the
    /// plate, m (the object falls there).
    pub plate_clearance: f64,
    /// Largest gravity torque as a fraction of τ_max on any joint.
    pub gravity_ratio_max: f64,
    /// The highest drop the posture must survive held still: its impact's joint torques stay
    /// below the collision thresholds, m.
    pub max_drop: f64,
    /// Largest [`Posture::collision_ratio`]. The forecast assumes the catcher's deliberately
    /// short impact pulse (5 ms); on the fixture's stiff ball (≈ 8 ms contacts) a held-still
    /// 45 cm catch passed at a forecast of 1.23 and tripped joint 3's threshold at 1.59.
    pub collision_ratio_max: f64,
    /// The reference drop of the score: release height of the object's lowest point above the
    /// plate, m.
    pub drop_height: f64,
    /// The object of the score.
    pub object: ImpactParams,
    /// The catcher's plan bounds (fractions of the limits and reservations).
    pub plan: PlanBoundsConfig,
    /// Duration of the forecast impact pulse, s.
    pub impact_duration: f64,
}

impl PostureSpec {
    /// The defaults for `robot`: plate 0.5 m high, 0.35–0.65 m in front and at most 0.25 m to
    /// the side, 10 % joint margins, 25 cm of travel, the paper's 27 cm drop of a 0.5 kg ball,
    /// the catcher's default plan bounds.
    pub fn new(robot: RobotModel) -> Self {
        let catcher = softcatch_core::catcher::CatcherConfig::default();
        Self {
            robot,
            plate_height: 0.5,
            region: [0.35, 0.65, -0.25, 0.25],
            joint_margin: 0.10,
            travel: 0.25,
            base_clearance: 0.05,
            plate_clearance: 0.05,
            gravity_ratio_max: 0.5,
            drop_height: 0.27,
            max_drop: 0.45,
            collision_ratio_max: 1.3,
            object: catcher.object,
            plan: PlanBoundsConfig::default(),
            impact_duration: catcher.impact_duration,
        }
    }

    /// Refuses values that make no posture possible, naming the field.
    pub fn validate(&self) -> Result<(), String> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("--{name} must be a positive number, got {v}"))
            }
        };
        positive("plate-height", self.plate_height)?;
        positive("drop", self.drop_height)?;
        positive("travel", self.travel)?;
        positive("max-drop", self.max_drop)?;
        positive("collision-ratio", self.collision_ratio_max)?;
        let [x0, x1, y0, y1] = self.region;
        if !(self.region.iter().all(|v| v.is_finite()) && x0 < x1 && y0 < y1) {
            return Err(format!(
                "--region must be x_min,x_max,y_min,y_max with x_min < x_max and y_min < y_max, \
                 got {x0},{x1},{y0},{y1}"
            ));
        }
        if !(0.0..0.5).contains(&self.joint_margin) {
            return Err(format!(
                "--margin must be in [0, 0.5), got {}",
                self.joint_margin
            ));
        }
        Ok(())
    }
}

/// Why a configuration is not a catching posture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rejection {
    /// The plate is not at the height or not facing up.
    OffConstraint,
    /// The plate is outside the region.
    OutsideRegion,
    /// A joint is closer to a limit than the margin (joint, fraction of range).
    JointMargin(usize, f64),
    /// A link origin is too close to the base plane (joint index of the frame).
    BelowBase(usize),
    /// The elbow (joint 4) is not below the plate.
    ElbowAbovePlate,
    /// A link is over the plate, in the object's path (joint index of the frame).
    OverPlate(usize),
    /// Gravity alone takes too much of τ_max (joint, ratio).
    Gravity(usize, f64),
    /// The plate cannot move straight down far enough (m reached).
    Travel(f64),
    /// Held still, the `max_drop` impact's forecast joint torque would exceed the robot's
    /// collision threshold (joint, ratio).
    Collision(usize, f64),
    /// A singular configuration.
    Singular,
}

/// The figures of one catching posture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Posture {
    /// Joint positions, rad.
    pub q: [f64; JOINTS],
    /// Plate centre in the base frame, m.
    pub plate: [f64; 3],
    /// Largest downward plate speed within the joint velocity limits, orientation held, m/s.
    pub speed_capacity: f64,
    /// The same with the minimum-norm joint rates J⁺ẋ instead of the redundancy used, m/s.
    pub speed_capacity_min_norm: f64,
    /// The joint that bounds `speed_capacity` (0-based).
    pub speed_joint: usize,
    /// Largest downward plate acceleration within the joint acceleration limits, m/s².
    pub acceleration_capacity: f64,
    /// The vertical speed bound of the catcher's plan there, impact reserve included, m/s.
    pub plan_speed: f64,
    /// The vertical acceleration bound of the catcher's plan there, m/s².
    pub plan_acceleration: f64,
    /// Reflected mass along the plate normal, 1/(ηᵀΛ⁻¹η), kg.
    pub reflected_mass: f64,
    /// Best closing speed of the reference drop within the plan bounds, m/s.
    pub closing_speed: f64,
    /// Plate displacement at that contact (negative = below the start), m.
    pub contact_displacement: f64,
    /// Plate speed at that contact (downwards), m/s.
    pub contact_speed: f64,
    /// The score: the impulse of that impact, N·s.
    pub impulse: f64,
    /// Peak |τ_i|/τ_max,i of the impact alone (forecast pulse) and its joint.
    pub impact_torque: (f64, usize),
    /// Largest joint-velocity jump of the impact over the joint's velocity limit, and its joint.
    pub impact_speed_jump: (f64, usize),
    /// The largest peak joint torque of a `max_drop` impact on the plate at rest (the fixed-pose
    /// catch) over the robot's catching collision thresholds, and its joint.
    pub collision_ratio: (f64, usize),
    /// Angular velocity the impact gives the plate, |Δω| (rad/s): the tilt that rolls the
    /// object off a flat plate.
    pub impact_tilt_rate: f64,
    /// Largest gravity torque over τ_max and its joint.
    pub gravity: (f64, usize),
    /// Smallest distance of a joint from its limits, fraction of range, and the joint.
    pub joint_margin: (f64, usize),
    /// How far the plate can move straight down along the controller's path (capped at twice
    /// the required travel), m.
    pub travel: f64,
    /// Height of the elbow (joint 4) above the base plane, m.
    pub elbow_height: f64,
}

/// The arm model, limits and tool the search works with.
#[derive(Debug, Clone)]
pub struct Arm7 {
    model: ArmModel,
    limits: RobotLimits,
}

impl Arm7 {
    /// The fixture's model of `robot` carrying the fixture's tool.
    pub fn new(robot: RobotModel) -> Self {
        let tool = ToolParams::default();
        Self {
            model: ArmModel::for_model(robot, &tool.load(), &tool.ee_in_flange()),
            limits: *RobotLimits::for_model(robot),
        }
    }

    /// The limits table.
    pub fn limits(&self) -> &RobotLimits {
        &self.limits
    }

    fn state(&self, q: &Vector7) -> (Kinematics, Matrix6x7) {
        let kin = self.model.kinematics(q);
        let j = self.model.ee_jacobian(&kin);
        (kin, j)
    }
}

fn vector(q: &[f64; JOINTS]) -> Vector7 {
    Vector7::from(*q)
}

/// Projects `q` onto the plate-up set at `height` with the plate inside `region` (x_min,
/// x_max, y_min, y_max) by damped least squares on (height, normal, distance outside the
/// region); `None` if it does not converge.
fn project(arm: &Arm7, q: &Vector7, height: f64, region: &[f64; 4]) -> Option<Vector7> {
    let mut q = *q;
    let outside = |v: f64, lo: f64, hi: f64| {
        if v < lo {
            v - lo
        } else if v > hi {
            v - hi
        } else {
            0.0
        }
    };
    for _ in 0..100 {
        let (kin, j) = arm.state(&q);
        let p = kin.ee.translation.vector;
        let n = kin.ee.rotation * Vector3::z();
        let r = SVector::<f64, 5>::new(
            p.z - height,
            n.x,
            n.y,
            outside(p.x, region[0], region[1]),
            outside(p.y, region[2], region[3]),
        );
        if r.amax() < 1e-10 {
            return Some(q);
        }
        let mut jr = SMatrix::<f64, 5, JOINTS>::zeros();
        for i in 0..JOINTS {
            let w = Vector3::new(j[(3, i)], j[(4, i)], j[(5, i)]);
            let dn = w.cross(&n);
            jr[(0, i)] = j[(2, i)];
            jr[(1, i)] = dn.x;
            jr[(2, i)] = dn.y;
            jr[(3, i)] = if r[3] != 0.0 { j[(0, i)] } else { 0.0 };
            jr[(4, i)] = if r[4] != 0.0 { j[(1, i)] } else { 0.0 };
        }
        let a = jr * jr.transpose() + SMatrix::<f64, 5, 5>::identity() * 1e-6;
        let step = jr.transpose() * a.cholesky()?.solve(&r);
        q -= step;
        if !q.iter().all(|x| x.is_finite()) {
            return None;
        }
    }
    None
}

/// The best closing speed of an object released at rest `drop` m above a plate that starts at
/// rest at the same instant and moves with |v| ≤ `v_max`, |a| ≤ `a_max`: over contact times t,
/// the largest downward speed w the plate can have at t while still reaching the object's
/// height (the highest reachable position with end velocity −w rises first, then accelerates
/// down). Returns (closing speed, plate displacement, plate speed).
pub fn best_closing_speed(drop: f64, v_max: f64, a_max: f64) -> (f64, f64, f64) {
    // Highest position at t with end velocity −w (w ≤ a·t): up for t1, down for t − t1.
    let highest = |t: f64, w: f64| {
        let t1 = (a_max * t - w) / (2.0 * a_max);
        let t2 = t - t1;
        0.5 * a_max * t1 * t1 + a_max * t1 * t2 - 0.5 * a_max * t2 * t2
    };
    // Lowest position at t: down at a until v_max, then at v_max.
    let lowest = |t: f64| {
        let ta = v_max / a_max;
        if t <= ta {
            -0.5 * a_max * t * t
        } else {
            -0.5 * a_max * ta * ta - v_max * (t - ta)
        }
    };
    let mut best = (drop.sqrt() * (2.0 * G).sqrt(), 0.0, 0.0);
    for k in 1..=4000 {
        let t = 1e-3 * f64::from(k) * 0.5;
        let ball = drop - 0.5 * G * t * t;
        if lowest(t) > ball {
            break; // the object would pass below any reachable plate position: t is too late
        }
        let w_top = v_max.min(a_max * t);
        if highest(t, 0.0) < ball {
            continue; // not even a plate at rest at t could be that high: too early
        }
        // Largest w ∈ [0, w_top] with highest(t, w) ≥ ball (highest decreases in w).
        let (mut lo, mut hi) = (0.0, w_top);
        if highest(t, hi) >= ball {
            lo = hi;
        } else {
            for _ in 0..50 {
                let m = 0.5 * (lo + hi);
                if highest(t, m) >= ball {
                    lo = m;
                } else {
                    hi = m;
                }
            }
        }
        let closing = G * t - lo;
        if closing < best.0 {
            best = (closing, ball, lo);
        }
    }
    best
}

/// Scores `q` as a catching posture, or says why it is not one (the first check it fails).
pub fn evaluate(arm: &Arm7, spec: &PostureSpec, q: &Vector7) -> Result<Posture, Rejection> {
    let (kin, _) = arm.state(q);
    let p = kin.ee.translation.vector;
    let n = kin.ee.rotation * Vector3::z();
    if (p.z - spec.plate_height).abs() > 1e-6 || n.z < 1.0 - 1e-9 {
        return Err(Rejection::OffConstraint);
    }
    let [x0, x1, y0, y1] = spec.region;
    if !(x0..=x1).contains(&p.x) || !(y0..=y1).contains(&p.y) {
        return Err(Rejection::OutsideRegion);
    }
    let margin = joint_margin(&arm.limits.joint, q);
    if margin.0 < spec.joint_margin {
        return Err(Rejection::JointMargin(margin.1, margin.0));
    }
    geometry(&kin, spec)?;
    let posture = figures(arm, spec, q)?;
    if posture.gravity.0 > spec.gravity_ratio_max {
        return Err(Rejection::Gravity(posture.gravity.1, posture.gravity.0));
    }
    if posture.travel < spec.travel {
        return Err(Rejection::Travel(posture.travel));
    }
    if posture.collision_ratio.0 > spec.collision_ratio_max {
        return Err(Rejection::Collision(
            posture.collision_ratio.1,
            posture.collision_ratio.0,
        ));
    }
    Ok(posture)
}

/// Every check `posture` fails (empty for a feasible one).
pub fn violations(arm: &Arm7, spec: &PostureSpec, posture: &Posture) -> Vec<Rejection> {
    let q = vector(&posture.q);
    let kin = arm.model.kinematics(&q);
    let mut out = Vec::new();
    let [x0, x1, y0, y1] = spec.region;
    let p = posture.plate;
    if !(x0..=x1).contains(&p[0]) || !(y0..=y1).contains(&p[1]) {
        out.push(Rejection::OutsideRegion);
    }
    if posture.joint_margin.0 < spec.joint_margin {
        out.push(Rejection::JointMargin(
            posture.joint_margin.1,
            posture.joint_margin.0,
        ));
    }
    if let Err(r) = geometry(&kin, spec) {
        out.push(r);
    }
    if posture.gravity.0 > spec.gravity_ratio_max {
        out.push(Rejection::Gravity(posture.gravity.1, posture.gravity.0));
    }
    if posture.travel < spec.travel {
        out.push(Rejection::Travel(posture.travel));
    }
    if posture.collision_ratio.0 > spec.collision_ratio_max {
        out.push(Rejection::Collision(
            posture.collision_ratio.1,
            posture.collision_ratio.0,
        ));
    }
    out
}

/// The figures of `q`, whether or not it passes the checks (`None`-like errors only for a
/// singular configuration).
pub fn figures(arm: &Arm7, spec: &PostureSpec, q: &Vector7) -> Result<Posture, Rejection> {
    let l = &arm.limits.joint;
    let (kin, j) = arm.state(q);
    let p = kin.ee.translation.vector;
    let n = kin.ee.rotation * Vector3::z();
    let margin = joint_margin(l, q);
    let model = &arm.model;
    let mass = model.mass_matrix(&kin);
    let gravity = model.gravity_torques(&kin, &Vector3::new(0.0, 0.0, -G));
    let gravity = worst_ratio(&gravity, &l.tau_max);
    let (travel, on_the_way) = travel_down(arm, spec, q);
    let down = Vector6::new(0.0, 0.0, -1.0, 0.0, 0.0, 0.0);
    // The robot's joint limits at q (an FR3's velocity limits close towards its position limits).
    let (speed_limits, accel_limits) = JointBounds::at(&arm.limits, q);
    let redundancy = Redundancy::new(&j).ok_or(Rejection::Singular)?;
    let speed = redundancy
        .capacity(&down, &speed_limits)
        .ok_or(Rejection::Singular)?;
    let speed_min_norm = redundancy.minimum_norm_rate(&down, &speed_limits);
    let accel = redundancy
        .capacity(&down, &accel_limits)
        .ok_or(Rejection::Singular)?;
    let contact = ContactNormal::at_origin(n).map_err(|_| Rejection::Singular)?;
    // The plan bounds reserve the impact's jump, which depends on the closing speed the bounds
    // allow: a few fixed-point rounds from no reserve.
    let mut jump = Vector7::zeros();
    let mut figures = None;
    for _ in 0..4 {
        let none = Vector7::zeros();
        let (mut v, mut a) = vertical_bounds(
            &redundancy,
            &speed_limits,
            &accel_limits,
            &spec.plan,
            &none,
            &none,
            &jump,
        )
        .ok_or(Rejection::Singular)?;
        // The catch happens on the way down: the bounds there count too.
        for qk in on_the_way.iter().flatten() {
            let (_, jk) = arm.state(qk);
            let (sk, ak) = JointBounds::at(&arm.limits, qk);
            if let Some((vk, ack)) = Redundancy::new(&jk)
                .and_then(|r| vertical_bounds(&r, &sk, &ak, &spec.plan, &none, &none, &jump))
            {
                v = v.min(vk);
                a = a.min(ack);
            }
        }
        let v = v.min(spec.plan_speed_cap(arm));
        let (closing, displacement, plate_speed) = best_closing_speed(spec.drop_height, v, a);
        let ball_velocity = Vector3::new(0.0, 0.0, -(closing + plate_speed));
        let dq = redundancy
            .resolve(&(down * plate_speed), &l.dq_max)
            .ok_or(Rejection::Singular)?
            .joint_rates;
        let impact = predict_impact(&spec.object, &j, &mass, &dq, &contact, &ball_velocity)
            .map_err(|_| Rejection::Singular)?;
        jump = impact.joint_velocity_change;
        figures = Some((v, a, closing, displacement, plate_speed, impact, dq));
    }
    let (v, a, closing, displacement, plate_speed, impact, dq) =
        figures.ok_or(Rejection::Singular)?;
    let reflected_mass = impact
        .mobility
        .reflected_mass()
        .ok_or(Rejection::Singular)?;
    let peak = impact
        .peak_joint_torques(spec.impact_duration, PulseShape::HalfSine)
        .map_err(|_| Rejection::Singular)?;
    Ok(Posture {
        q: (*q).into(),
        plate: p.into(),
        speed_capacity: speed.rate,
        speed_capacity_min_norm: speed_min_norm,
        speed_joint: speed.binding_joint,
        acceleration_capacity: accel.rate,
        plan_speed: v,
        plan_acceleration: a,
        reflected_mass,
        closing_speed: closing,
        contact_displacement: displacement,
        contact_speed: plate_speed,
        impulse: impact.impulse,
        impact_torque: worst_ratio(&peak, &l.tau_max),
        impact_speed_jump: worst_ratio(&impact.joint_velocity_change, &l.dq_max),
        collision_ratio: at_rest_collision_ratio(spec, &j, &mass, &contact)?,
        impact_tilt_rate: (impact.ee_twist.angular - (j * dq).fixed_rows::<3>(3)).norm(),
        gravity,
        joint_margin: margin,
        travel,
        elbow_height: kin.origin[3].z,
    })
}

/// [`Posture::collision_ratio`]: a `spec.max_drop` fall onto the plate held still.
fn at_rest_collision_ratio(
    spec: &PostureSpec,
    j: &Matrix6x7,
    mass: &softcatch_core::Matrix7,
    contact: &ContactNormal,
) -> Result<(f64, usize), Rejection> {
    let ball = Vector3::new(0.0, 0.0, -(2.0 * G * spec.max_drop).sqrt());
    let impact = predict_impact(&spec.object, j, mass, &Vector7::zeros(), contact, &ball)
        .map_err(|_| Rejection::Singular)?;
    let peak = impact
        .peak_joint_torques(spec.impact_duration, PulseShape::HalfSine)
        .map_err(|_| Rejection::Singular)?;
    let thresholds = softcatch_fixtures::safety::CollisionThresholds::catching().joint_torque;
    Ok(worst_ratio(&peak, &thresholds))
}

impl PostureSpec {
    /// The robot's Cartesian speed limit at the plan's speed fraction, m/s.
    fn plan_speed_cap(&self, arm: &Arm7) -> f64 {
        arm.limits.cartesian.translational_velocity * self.plan.joint_speed_fraction
    }
}

/// max_i |v_i| / limit_i and its index.
fn worst_ratio(v: &Vector7, limit: &[f64; JOINTS]) -> (f64, usize) {
    v.iter()
        .zip(limit)
        .map(|(x, l)| x.abs() / l)
        .enumerate()
        .fold(
            (0.0, 0),
            |best, (i, r)| if r > best.0 { (r, i) } else { best },
        )
}

/// The smallest distance of a joint from its limits as a fraction of its range, and the joint.
fn joint_margin(l: &softcatch_core::limits::JointLimits, q: &Vector7) -> (f64, usize) {
    (0..JOINTS)
        .map(|i| {
            let range = l.q_max[i] - l.q_min[i];
            ((q[i] - l.q_min[i]).min(l.q_max[i] - q[i]) / range, i)
        })
        .fold(
            (f64::INFINITY, 0),
            |best, m| if m.0 < best.0 { m } else { best },
        )
}

/// Links above the base plane, the elbow below the plate, nothing over the plate.
fn geometry(kin: &Kinematics, spec: &PostureSpec) -> Result<(), Rejection> {
    let p = kin.ee.translation.vector;
    // Joints 1–2 sit on the base column (0.333 m up); the rest must clear the base plane.
    for i in 2..JOINTS {
        if kin.origin[i].z < spec.base_clearance {
            return Err(Rejection::BelowBase(i));
        }
    }
    if kin.origin[3].z > p.z {
        return Err(Rejection::ElbowAbovePlate);
    }
    // Joint 7's frame is under the plate by construction (the flange points up).
    let reach = 0.5 * ToolParams::default().plate_side * core::f64::consts::SQRT_2;
    for i in 0..JOINTS - 1 {
        let o = kin.origin[i];
        let horizontal = ((o.x - p.x).powi(2) + (o.y - p.y).powi(2)).sqrt();
        if horizontal < reach + spec.plate_clearance && o.z > p.z - spec.plate_clearance {
            return Err(Rejection::OverPlate(i));
        }
    }
    Ok(())
}

/// How far the plate can move straight down from `q` (orientation and horizontal position
/// held) along the joint rates the controller uses, before a joint comes within half the
/// margin of its limit, the geometry fails or the arm turns singular; up to 2·`spec.travel`.
/// Also returns the configurations the path passes 5 and 10 cm down (where a catch happens).
fn travel_down(arm: &Arm7, spec: &PostureSpec, q: &Vector7) -> (f64, [Option<Vector7>; 2]) {
    const STEP: f64 = 0.005;
    let mut on_the_way = [None; 2];
    let l = &arm.limits.joint;
    let start = arm.model.kinematics(q).ee;
    let mut q = *q;
    let mut travelled = 0.0;
    let half = PostureSpec {
        joint_margin: 0.5 * spec.joint_margin,
        ..*spec
    };
    while travelled < 2.0 * spec.travel {
        let (_, j) = arm.state(&q);
        let Some(r) = resolve(&j, &Vector6::new(0.0, 0.0, -STEP, 0.0, 0.0, 0.0), &l.dq_max) else {
            return (travelled, on_the_way);
        };
        q += r.joint_rates;
        travelled += STEP;
        // Back onto the straight path: one Gauss–Newton step on the full pose error.
        let (kin, j) = arm.state(&q);
        let target = start.translation.vector - Vector3::new(0.0, 0.0, travelled);
        let dp = target - kin.ee.translation.vector;
        let dr = (start.rotation * kin.ee.rotation.inverse()).scaled_axis();
        let e = Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z);
        if let Some(c) = (j * j.transpose()).cholesky() {
            q += j.transpose() * c.solve(&e);
        }
        let kin = arm.model.kinematics(&q);
        if joint_margin(l, &q).0 < half.joint_margin || geometry_floor(&kin, spec).is_err() {
            return (travelled - STEP, on_the_way);
        }
        for (slot, depth) in on_the_way.iter_mut().zip([0.05, 0.10]) {
            if slot.is_none() && travelled >= depth - 1e-9 {
                *slot = Some(q);
            }
        }
    }
    (travelled, on_the_way)
}

/// The geometric checks that still apply while the plate is lowered: links above the base.
fn geometry_floor(kin: &Kinematics, spec: &PostureSpec) -> Result<(), Rejection> {
    for i in 2..JOINTS {
        if kin.origin[i].z < spec.base_clearance {
            return Err(Rejection::BelowBase(i));
        }
    }
    Ok(())
}

/// The result of a search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchReport {
    /// The best posture found.
    pub best: Posture,
    /// Configurations sampled.
    pub sampled: usize,
    /// Of those, feasible after projection.
    pub feasible: usize,
}

/// Searches `samples` random configurations (seeded) for the posture of lowest impulse, then
/// refines the best `keep` of them by random steps along the constraint set. `None` if no
/// sample is feasible.
pub fn search(arm: &Arm7, spec: &PostureSpec, samples: usize, seed: u64) -> Option<SearchReport> {
    const KEEP: usize = 8;
    const REFINE_STEPS: usize = 300;
    let l = arm.limits.joint;
    let mut rng = StdRng::seed_from_u64(seed);
    let m = spec.joint_margin;
    let sample = |rng: &mut StdRng| {
        Vector7::from_fn(|i, _| {
            let (lo, hi) = (l.q_min[i], l.q_max[i]);
            let pad = m * (hi - lo);
            rng.random_range((lo + pad)..(hi - pad))
        })
    };
    let mut found: Vec<Posture> = Vec::new();
    for _ in 0..samples {
        let q0 = sample(&mut rng);
        if let Some(q) = project(arm, &q0, spec.plate_height, &spec.region)
            && let Ok(p) = evaluate(arm, spec, &q)
        {
            found.push(p);
        }
    }
    let feasible = found.len();
    found.sort_by(|a, b| a.impulse.total_cmp(&b.impulse));
    found.truncate(KEEP);
    let mut best: Option<Posture> = None;
    for start in found {
        let mut current = start;
        let mut sigma = 0.05;
        for step in 0..REFINE_STEPS {
            if step == REFINE_STEPS / 2 {
                sigma = 0.01;
            }
            let q = vector(&current.q) + Vector7::from_fn(|_, _| rng.random_range(-sigma..sigma));
            if let Some(q) = project(arm, &q, spec.plate_height, &spec.region)
                && let Ok(p) = evaluate(arm, spec, &q)
                && p.impulse < current.impulse
            {
                current = p;
            }
        }
        // Joint 7 turns the plate about its own normal: it changes neither the Jacobian at the
        // plate nor (but for the plate's corners) the inertia, so it goes to mid-range.
        let mut centred = vector(&current.q);
        centred[JOINTS - 1] = 0.5 * (l.q_min[JOINTS - 1] + l.q_max[JOINTS - 1]);
        if let Ok(p) = evaluate(arm, spec, &centred)
            && p.impulse <= current.impulse * (1.0 + 1e-3)
        {
            current = p;
        }
        if best.is_none_or(|b| current.impulse < b.impulse) {
            best = Some(current);
        }
    }
    best.map(|best| SearchReport {
        best,
        sampled: samples,
        feasible,
    })
}

/// Arguments of `softcatch pose`.
#[derive(Debug, clap::Args)]
pub struct PoseArgs {
    /// Which arm.
    #[arg(long, value_enum, default_value_t = Arm::Panda)]
    pub robot: Arm,
    /// Plate height above the base plane, m.
    #[arg(long, default_value_t = 0.5)]
    pub plate_height: f64,
    /// Plate position region `x_min,x_max,y_min,y_max`, m.
    #[arg(long, default_value = "0.35,0.65,-0.25,0.25")]
    pub region: String,
    /// Smallest distance of each joint from its limits, fraction of its range.
    #[arg(long, default_value_t = 0.10)]
    pub margin: f64,
    /// Room the plate must have to move down from the posture, m.
    #[arg(long, default_value_t = 0.25)]
    pub travel: f64,
    /// Largest gravity torque of the posture as a fraction of τ_max on any joint.
    #[arg(long, default_value_t = 0.5)]
    pub gravity_ratio: f64,
    /// Highest drop the posture must survive held still (the fixed-pose catch), m.
    #[arg(long, default_value_t = 0.45)]
    pub max_drop: f64,
    /// Largest forecast joint torque of that held-still impact over the collision thresholds.
    #[arg(long, default_value_t = 1.3)]
    pub collision_ratio: f64,
    /// Release height of the reference drop above the plate, m.
    #[arg(long, default_value_t = 0.27)]
    pub drop: f64,
    /// Random configurations to sample.
    #[arg(long, default_value_t = 20_000)]
    pub samples: usize,
    /// Seed of the search.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Score this configuration (7 comma-separated joint positions, rad) instead of the
    /// current default, beside the posture found.
    #[arg(long, allow_hyphen_values = true)]
    pub q: Option<String>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// The default start pose of `robot` (the fixture's and `[robot] start_q`'s).
pub fn default_pose(robot: RobotModel) -> [f64; JOINTS] {
    softcatch_fixtures::plant::catch_pose(robot)
}

/// `softcatch pose`.
pub fn run(args: &PoseArgs) -> Result<(), String> {
    let robot: RobotModel = args.robot.into();
    let region: Vec<f64> = args
        .region
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("--region: {e} in {:?}", args.region))?;
    let region: [f64; 4] = region
        .try_into()
        .map_err(|_| format!("--region needs 4 numbers, got {:?}", args.region))?;
    let spec = PostureSpec {
        plate_height: args.plate_height,
        region,
        joint_margin: args.margin,
        travel: args.travel,
        drop_height: args.drop,
        max_drop: args.max_drop,
        gravity_ratio_max: args.gravity_ratio,
        collision_ratio_max: args.collision_ratio,
        ..PostureSpec::new(robot)
    };
    spec.validate()?;
    let arm = Arm7::new(robot);
    let report = search(&arm, &spec, args.samples, args.seed).ok_or_else(|| {
        format!(
            "no catching posture found in {} samples: widen --region, lower --margin or \
             --travel, or change --plate-height",
            args.samples
        )
    })?;
    let default_q = match &args.q {
        Some(text) => {
            let q: Vec<f64> = text
                .split(',')
                .map(|v| v.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|e| format!("--q: {e} in {text:?}"))?;
            let q: [f64; JOINTS] = q
                .try_into()
                .map_err(|_| format!("--q needs 7 joint positions, got {text:?}"))?;
            vector(&q)
        }
        None => vector(&default_pose(robot)),
    };
    let default = figures(&arm, &spec, &default_q);
    let default_violations = match &default {
        Ok(p) => violations(&arm, &spec, p),
        Err(r) => vec![*r],
    };
    if args.json {
        let mut default_json = match &default {
            Ok(p) => posture_json(p),
            Err(_) => serde_json::json!({ "q": default_q.as_slice() }),
        };
        default_json["violations"] = serde_json::json!(
            default_violations
                .iter()
                .map(|r| format!("{r:?}"))
                .collect::<Vec<_>>()
        );
        let mut best = posture_json(&report.best);
        best["robot"] = serde_json::json!(format!("{:?}", robot).to_lowercase());
        best["sampled"] = serde_json::json!(report.sampled);
        best["feasible"] = serde_json::json!(report.feasible);
        best["default"] = default_json;
        println!("{best}");
        return Ok(());
    }
    println!(
        "softcatch pose — {:?}, plate {:.2} m high, region x {:.2}–{:.2} m, y {:.2}–{:.2} m; \
         {} samples, {} feasible, seed {}",
        robot,
        spec.plate_height,
        region[0],
        region[1],
        region[2],
        region[3],
        report.sampled,
        report.feasible,
        args.seed
    );
    print!("{}", table(&report.best, default.as_ref().ok(), &spec));
    if !default_violations.is_empty() {
        println!(
            "  the current default fails: {}",
            default_violations
                .iter()
                .map(|r| format!("{r:?}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(())
}

/// The posture as JSON (the keys `q`, `speed_capacity_mps`, `reflected_mass_kg` among others).
pub fn posture_json(p: &Posture) -> serde_json::Value {
    serde_json::json!({
        "q": p.q,
        "plate_position_m": p.plate,
        "speed_capacity_mps": p.speed_capacity,
        "speed_capacity_min_norm_mps": p.speed_capacity_min_norm,
        "speed_capacity_joint": p.speed_joint + 1,
        "acceleration_capacity_mps2": p.acceleration_capacity,
        "plan_speed_mps": p.plan_speed,
        "plan_acceleration_mps2": p.plan_acceleration,
        "reflected_mass_kg": p.reflected_mass,
        "closing_speed_mps": p.closing_speed,
        "contact_displacement_m": p.contact_displacement,
        "contact_plate_speed_mps": p.contact_speed,
        "impulse_ns": p.impulse,
        "impact_torque_ratio": p.impact_torque.0,
        "impact_torque_joint": p.impact_torque.1 + 1,
        "impact_speed_jump_ratio": p.impact_speed_jump.0,
        "impact_speed_jump_joint": p.impact_speed_jump.1 + 1,
        "impact_tilt_rate_radps": p.impact_tilt_rate,
        "collision_ratio": p.collision_ratio.0,
        "collision_ratio_joint": p.collision_ratio.1 + 1,
        "gravity_torque_ratio": p.gravity.0,
        "gravity_torque_joint": p.gravity.1 + 1,
        "joint_margin": p.joint_margin.0,
        "joint_margin_joint": p.joint_margin.1 + 1,
        "travel_down_m": p.travel,
        "elbow_height_m": p.elbow_height,
    })
}

/// The rows of the table for one posture: label and value.
fn cells(p: &Posture, spec: &PostureSpec) -> Vec<(String, String)> {
    let q =
        p.q.iter()
            .map(|x| format!("{x:.4}"))
            .collect::<Vec<_>>()
            .join(" ");
    vec![
        ("q, rad".into(), q),
        (
            "plate position, m".into(),
            format!("{:.3} {:.3} {:.3}", p.plate[0], p.plate[1], p.plate[2]),
        ),
        (
            "speed capacity down".into(),
            format!("{:.2} m/s (joint {})", p.speed_capacity, p.speed_joint + 1),
        ),
        (
            "  with J⁺ only".into(),
            format!("{:.2} m/s", p.speed_capacity_min_norm),
        ),
        (
            "acceleration capacity".into(),
            format!("{:.1} m/s²", p.acceleration_capacity),
        ),
        (
            "plan bounds (catcher)".into(),
            format!("{:.2} m/s, {:.1} m/s²", p.plan_speed, p.plan_acceleration),
        ),
        (
            "reflected mass along z".into(),
            format!("{:.2} kg", p.reflected_mass),
        ),
        (
            format!("{:.0} cm drop: closing speed", spec.drop_height * 100.0),
            format!(
                "{:.2} m/s (plate {:.2} m/s down, {:+.3} m)",
                p.closing_speed, p.contact_speed, p.contact_displacement
            ),
        ),
        ("  impulse (score)".into(), format!("{:.3} N·s", p.impulse)),
        (
            "  impact torque".into(),
            format!(
                "{:.2} of τ_max (joint {})",
                p.impact_torque.0,
                p.impact_torque.1 + 1
            ),
        ),
        (
            "  joint-velocity jump".into(),
            format!(
                "{:.2} of q̇_max (joint {})",
                p.impact_speed_jump.0,
                p.impact_speed_jump.1 + 1
            ),
        ),
        (
            "  plate tilt rate".into(),
            format!("{:.2} rad/s", p.impact_tilt_rate),
        ),
        (
            "held-still impact vs collision".into(),
            format!(
                "{:.2} of threshold (joint {})",
                p.collision_ratio.0,
                p.collision_ratio.1 + 1
            ),
        ),
        (
            "gravity torque".into(),
            format!("{:.2} of τ_max (joint {})", p.gravity.0, p.gravity.1 + 1),
        ),
        (
            "joint-limit margin".into(),
            format!(
                "{:.0} % of range (joint {})",
                100.0 * p.joint_margin.0,
                p.joint_margin.1 + 1
            ),
        ),
        ("room to move down".into(), format!("≥ {:.2} m", p.travel)),
        ("elbow height".into(), format!("{:.3} m", p.elbow_height)),
    ]
}

/// The chosen posture's figures beside the default's.
fn table(best: &Posture, default: Option<&Posture>, spec: &PostureSpec) -> String {
    let chosen = cells(best, spec);
    let other = default.map(|d| cells(d, spec));
    let mut out = String::new();
    let _ = writeln!(out, "  {:<28} {:<52} current default", "", "chosen");
    for (k, (name, value)) in chosen.iter().enumerate() {
        let d = other
            .as_ref()
            .and_then(|o| o.get(k))
            .map_or("—", |(_, v)| v.as_str());
        let _ = writeln!(out, "  {name:<28} {value:<52} {d}");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closing_speed_of_a_plate_at_rest_is_the_free_fall_speed() {
        // With no motion allowed the plate meets the object at its free-fall speed √(2gh).
        let (c, d, w) = best_closing_speed(0.27, 1e-9, 1e-9);
        assert!((c - (2.0 * G * 0.27).sqrt()).abs() < 2e-3, "{c}");
        assert!(d.abs() < 1e-3 && w < 1e-6);
    }

    #[test]
    fn a_plate_with_unbounded_speed_but_bounded_acceleration_trades_height_for_speed() {
        let (slow, ..) = best_closing_speed(0.27, 0.5, 6.0);
        let (fast, ..) = best_closing_speed(0.27, 1.5, 6.0);
        let (agile, ..) = best_closing_speed(0.27, 1.5, 12.0);
        assert!(fast < slow && agile < fast, "{slow} {fast} {agile}");
        // A plate that could match the object exactly (a ≥ g, unbounded speed) closes at ≈ 0
        // only if it can follow the object down: here the speed bound is what remains.
        let (c, _, w) = best_closing_speed(0.27, 1.0, 50.0);
        assert!((w - 1.0).abs() < 1e-6, "ends at the speed bound: {w}");
        assert!(c > 0.0 && c < (2.0 * G * 0.27).sqrt() - 0.9, "{c}");
    }
}
