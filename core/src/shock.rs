//! The impact's time course and what the joints feel of it: the peak force and duration of a
//! Hunt–Crossley contact, and the link-side torque `τ_J` of elastic joints under that pulse.
//!
//! [`crate::impact`] gives the impulse of a collision; how high its force peaks depends on the
//! contact law, and what the joint torque sensors read depends on the joints' elasticity.
//!
//! **Contact.** `F = k·δⁿ·(1 + α·δ̇)` with `α = a / v_in` (Hunt and Crossley, ASME J. Appl.
//! Mech. 1975) and `a` set by the restitution `e` through `a − ln(1+a) = −e·a − ln(1−e·a)`
//! ([`hunt_crossley_damping`]). With `L = (m·c²/k)^(1/(n+1))` and `τ = L/c` the equation of the
//! penetration, `m·δ̈ = −F`, becomes `δ̈' = −δ'ⁿ·(1 + a·δ̇')` with `δ'(0) = 0`, `δ̇'(0) = 1`,
//! whatever the effective mass `m` and closing speed `c`: its peak force `φ` and duration `ψ`
//! are computed once ([`ContactResponse::new`], fixed-step RK4 at setup) and every forecast
//! scales them: `F_peak = φ·k·Lⁿ`, `T = ψ·τ`.
//!
//! **Joints.** Per joint `i`, the reduced elastic-joint model (Spong 1987) with the robot's
//! torque loop scaling the rotor inertia the link feels to `B' = B/(1 + K_T)` (Albu-Schäffer,
//! Ott and Hirzinger, IJRR 2007): a link of inertia `I = 1/(M⁻¹)ᵢᵢ` pushed by the impact's
//! joint torque `fᵢ(t)`, a motor `B'`, a spring `K`. The spring's deflection obeys
//! `μ·ẍ + K·x = (μ/I)·f(t)`, `μ = I·B'/(I + B')`. For a half-sine pulse of the contact's peak
//! and duration its undamped response is closed form; the peak over the pulse and the free
//! oscillation after it bounds the damped joint's ([`JointElasticity::peak_spring_torques`]).
//! A joint much stiffer than the pulse is short passes the share `B'/(I + B')` of the load, a
//! soft one less during the pulse and a ringing after it.

use core::f64::consts::PI;

use crate::error::{InputError, in_range, positive};
use crate::types::JOINTS;

/// Dimensionless time step of [`ContactResponse::new`]'s integration.
const STEP: f64 = 5e-3;
/// Steps it follows at most (100 time units; a nearly plastic contact lasts ≈ 10).
const MAX_STEPS: u32 = 20_000;

/// The elastic part of a Hunt–Crossley contact law, `F = k·δⁿ` (δ the penetration, m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLaw {
    /// `k`, N/m^n.
    pub stiffness: f64,
    /// `n`: 1 for a linear spring, 3/2 for Hertz's sphere.
    pub exponent: f64,
}

impl ContactLaw {
    /// Stiffness positive, exponent in `[1, 3]`.
    pub fn validate(&self) -> Result<(), InputError> {
        positive("contact_law.stiffness", self.stiffness)?;
        in_range("contact_law.exponent", self.exponent, 1.0, 3.0)?;
        Ok(())
    }
}

/// The dimensionless Hunt–Crossley damping `a` that yields `restitution` (clamped to
/// `[0.01, 1]`): the root in `(0, 1/e)` of `a − ln(1+a) = −e·a − ln(1−e·a)`, by bisection to
/// machine precision (at most 200 halvings); 0 for `e = 1`.
pub fn hunt_crossley_damping(restitution: f64) -> f64 {
    let e = restitution.clamp(0.01, 1.0);
    if e >= 1.0 {
        return 0.0;
    }
    let f = |u: f64| u - libm::log1p(u);
    let g = |a: f64| f(a) - f(-e * a);
    // g > 0 just above 0 and → −∞ as a → 1/e.
    let (mut lo, mut hi) = (0.0_f64, 1.0 / e);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if mid > 0.0 && g(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// A contact law's impact response in scale-free form (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactResponse {
    law: ContactLaw,
    /// Dimensionless peak force φ.
    peak: f64,
    /// Dimensionless duration ψ.
    duration: f64,
}

impl ContactResponse {
    /// Integrates the dimensionless impact of `law` with restitution `restitution` (in
    /// `[0.01, 1]`) once: bounded work, meant for setup.
    pub fn new(law: &ContactLaw, restitution: f64) -> Result<Self, InputError> {
        law.validate()?;
        in_range("restitution", restitution, 0.01, 1.0)?;
        let n = law.exponent;
        let a = hunt_crossley_damping(restitution);
        let force = |x: f64, v: f64| {
            if x <= 0.0 {
                0.0
            } else {
                (libm::pow(x, n) * (1.0 + a * v)).max(0.0)
            }
        };
        let (mut x, mut v, mut peak) = (0.0_f64, 1.0_f64, 0.0_f64);
        let h = STEP;
        let mut steps = 0;
        while steps < MAX_STEPS {
            let k1 = (v, -force(x, v));
            let k2 = (
                v + 0.5 * h * k1.1,
                -force(x + 0.5 * h * k1.0, v + 0.5 * h * k1.1),
            );
            let k3 = (
                v + 0.5 * h * k2.1,
                -force(x + 0.5 * h * k2.0, v + 0.5 * h * k2.1),
            );
            let k4 = (v + h * k3.1, -force(x + h * k3.0, v + h * k3.1));
            let nx = x + h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            let nv = v + h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
            steps += 1;
            if nx <= 0.0 {
                let s = x / (x - nx);
                let duration = (f64::from(steps - 1) + s) * h;
                return Ok(Self {
                    law: *law,
                    peak,
                    duration,
                });
            }
            x = nx;
            v = nv;
            peak = peak.max(force(x, v));
        }
        Err(InputError::Malformed {
            field: "restitution",
            reason: "the contact does not end: too plastic for the forecast",
        })
    }

    /// Peak contact force, N, for `effective_mass` (kg) meeting at `closing_speed` (m/s);
    /// 0 when the bodies do not approach.
    pub fn peak_force(&self, effective_mass: f64, closing_speed: f64) -> f64 {
        if !(closing_speed > 0.0 && effective_mass > 0.0) {
            return 0.0;
        }
        let n = self.law.exponent;
        let l = self.length(effective_mass, closing_speed);
        self.peak * self.law.stiffness * libm::pow(l, n)
    }

    /// Contact duration, s (0 when the bodies do not approach).
    pub fn duration(&self, effective_mass: f64, closing_speed: f64) -> f64 {
        if !(closing_speed > 0.0 && effective_mass > 0.0) {
            return 0.0;
        }
        self.duration * self.length(effective_mass, closing_speed) / closing_speed
    }

    /// The dimensionless peak force φ and duration ψ.
    pub fn factors(&self) -> (f64, f64) {
        (self.peak, self.duration)
    }

    fn length(&self, m: f64, c: f64) -> f64 {
        libm::pow(
            m * c * c / self.law.stiffness,
            1.0 / (self.law.exponent + 1.0),
        )
    }
}

/// The joints' elasticity as the forecast models it (module docs; the fixture's
/// `softcatch_fixtures::joints` is the same model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointElasticity {
    /// Joint stiffness `K` per joint, Nm/rad.
    pub stiffness: [f64; JOINTS],
    /// Joint damping `D` per joint (gear and sensor), Nm·s/rad.
    pub damping: [f64; JOINTS],
    /// Reflected rotor inertia `B` per joint, kg·m².
    pub motor_inertia: [f64; JOINTS],
    /// Torque-feedback gain `K_T` of the robot's joint torque loop (≥ 0).
    pub torque_gain: f64,
    /// Damping ratio `ζ_m` of the motor against the link under torque control (≥ 0).
    pub motor_damping_ratio: f64,
}

impl Default for JointElasticity {
    /// The assumed Panda of the fixture's elastic joints (`softcatch_fixtures::joints`, where
    /// the range and its reasons are given): `K` 1.5·10⁴ / 5·10³ Nm/rad, `B` 0.3 / 0.1 kg·m²,
    /// `D` 10 % of critical, `K_T` = 3, `ζ_m` = 0.7. Franka publishes none of them: calibrate
    /// from a recorded impact.
    fn default() -> Self {
        let stiffness: [f64; JOINTS] = [1.5e4, 1.5e4, 1.5e4, 1.5e4, 5.0e3, 5.0e3, 5.0e3];
        let motor_inertia: [f64; JOINTS] = [0.3, 0.3, 0.3, 0.3, 0.1, 0.1, 0.1];
        let mut damping = [0.0; JOINTS];
        for ((d, k), b) in damping.iter_mut().zip(&stiffness).zip(&motor_inertia) {
            *d = 2.0 * 0.1 * libm::sqrt(k * b);
        }
        Self {
            stiffness,
            damping,
            motor_inertia,
            torque_gain: 3.0,
            motor_damping_ratio: 0.7,
        }
    }
}

/// Integration steps per period of a joint's mode; over the pulse at least 16 and at most 200.
const STEPS_PER_PERIOD: f64 = 24.0;
const PULSE_STEPS: f64 = 16.0;
const MAX_PULSE_STEPS: f64 = 200.0;

impl JointElasticity {
    /// Stiffness and inertia positive and finite, damping, gain and ratio ≥ 0.
    pub fn validate(&self) -> Result<(), InputError> {
        for &k in &self.stiffness {
            positive("joint_elasticity.stiffness", k)?;
        }
        for &d in &self.damping {
            in_range("joint_elasticity.damping", d, 0.0, 1e9)?;
        }
        for &b in &self.motor_inertia {
            positive("joint_elasticity.motor_inertia", b)?;
        }
        in_range("joint_elasticity.torque_gain", self.torque_gain, 0.0, 1e3)?;
        in_range(
            "joint_elasticity.motor_damping_ratio",
            self.motor_damping_ratio,
            0.0,
            1e3,
        )?;
        Ok(())
    }

    /// The largest |spring torque| `|K·x + D·ẋ|`, Nm, of joint `joint` with link-side inertia
    /// `link_inertia` (kg·m²) under a half-sine joint torque of peak `amplitude` (Nm) lasting
    /// `duration` (s): [`Self::peak_spring_torques`] for one joint.
    pub fn peak_spring_torque(
        &self,
        joint: usize,
        link_inertia: f64,
        amplitude: f64,
        duration: f64,
    ) -> f64 {
        if joint >= JOINTS {
            return 0.0;
        }
        let (mut inertia, mut load) = ([1.0; JOINTS], [0.0; JOINTS]);
        inertia[joint] = link_inertia;
        load[joint] = amplitude;
        self.peak_spring_torques(&inertia, &load, duration)[joint]
    }

    /// Per joint, the largest |spring torque| `|K·x + D·ẋ|`, Nm, with link-side inertias
    /// `link_inertia` (kg·m²) under half-sine joint torques of peaks `load` (Nm) lasting
    /// `duration` (s), over the pulse and one period of each joint's mode after it. The
    /// deflection `x = q − θ` obeys `ẍ + (D/μ + d'/B')·ẋ + (K/μ)·x = f(t)/I` with
    /// `d' = 2·ζ_m·√(K·B')` the torque loop's motor damping (module docs). Fixed-step RK4, the
    /// seven joints side by side (their recurrences are independent), at most 224 steps; a
    /// pulse longer than 8 periods of a joint loads it quasi-statically (its share).
    pub fn peak_spring_torques(
        &self,
        link_inertia: &[f64; JOINTS],
        load: &[f64; JOINTS],
        duration: f64,
    ) -> [f64; JOINTS] {
        let mut out = [0.0; JOINTS];
        if !(duration > 0.0 && duration.is_finite()) {
            return out;
        }
        // Per joint: input scale f/I, damping c, ω², period; inactive joints keep f = 0.
        let (mut f, mut c, mut omega2, mut period) =
            ([0.0; JOINTS], [0.0; JOINTS], [1.0; JOINTS], [1.0; JOINTS]);
        let mut during = PULSE_STEPS;
        for i in 0..JOINTS {
            let (k, b, inertia) = (self.stiffness[i], self.motor_inertia[i], link_inertia[i]);
            let amplitude = libm::fabs(load[i]);
            if !(inertia > 0.0 && amplitude > 0.0 && amplitude.is_finite()) {
                continue;
            }
            let motor = b / (1.0 + self.torque_gain);
            let mu = inertia * motor / (inertia + motor);
            let motor_damping = 2.0 * self.motor_damping_ratio * libm::sqrt(k * motor);
            period[i] = 2.0 * PI * libm::sqrt(mu / k);
            if duration * STEPS_PER_PERIOD > period[i] * MAX_PULSE_STEPS {
                out[i] = amplitude * motor / (inertia + motor);
                continue;
            }
            f[i] = amplitude / inertia;
            c[i] = self.damping[i] / mu + motor_damping / motor;
            omega2[i] = k / mu;
            during = during.max(libm::ceil(STEPS_PER_PERIOD * duration / period[i]));
        }
        let during = during.min(MAX_PULSE_STEPS) as u32;
        let (mut x, mut v, mut peak) = ([0.0; JOINTS], [0.0; JOINTS], [0.0_f64; JOINTS]);
        let accel = |i: usize, u: f64, x: f64, v: f64| u - c[i] * v - omega2[i] * x;
        // The pulse, then one free period of each joint's mode.
        for forced in [true, false] {
            let steps = if forced {
                during
            } else {
                STEPS_PER_PERIOD as u32
            };
            let h: [f64; JOINTS] = core::array::from_fn(|i| {
                if forced {
                    duration / f64::from(steps)
                } else {
                    period[i] / f64::from(steps)
                }
            });
            // sin(Ω·t) at the half steps by rotation (the same for every joint).
            let half = 0.5 * PI / f64::from(during);
            let (turn_sin, turn_cos) = (libm::sin(half), libm::cos(half));
            let (mut sin, mut cos) = (0.0_f64, 1.0_f64);
            for _ in 0..steps {
                let (s0, s1, s2) = if forced {
                    let (s1, c1) = (
                        sin * turn_cos + cos * turn_sin,
                        cos * turn_cos - sin * turn_sin,
                    );
                    let (s2, c2) = (s1 * turn_cos + c1 * turn_sin, c1 * turn_cos - s1 * turn_sin);
                    let now = sin;
                    (sin, cos) = (s2, c2);
                    (now, s1, s2)
                } else {
                    (0.0, 0.0, 0.0)
                };
                for i in 0..JOINTS {
                    let (h, x0, v0) = (h[i], x[i], v[i]);
                    let k1 = (v0, accel(i, f[i] * s0, x0, v0));
                    let k2 = (
                        v0 + 0.5 * h * k1.1,
                        accel(i, f[i] * s1, x0 + 0.5 * h * k1.0, v0 + 0.5 * h * k1.1),
                    );
                    let k3 = (
                        v0 + 0.5 * h * k2.1,
                        accel(i, f[i] * s1, x0 + 0.5 * h * k2.0, v0 + 0.5 * h * k2.1),
                    );
                    let k4 = (
                        v0 + h * k3.1,
                        accel(i, f[i] * s2, x0 + h * k3.0, v0 + h * k3.1),
                    );
                    x[i] = x0 + h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
                    v[i] = v0 + h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
                    peak[i] = peak[i].max(libm::fabs(
                        self.stiffness[i] * x[i] + self.damping[i] * v[i],
                    ));
                }
            }
        }
        for i in 0..JOINTS {
            if f[i] > 0.0 {
                out[i] = peak[i];
            }
        }
        out
    }

    /// Rigid joints: the rotor's share `B'/(I + B')` of `amplitude` (Nm) passes the gear.
    pub fn rigid_share(&self, joint: usize, link_inertia: f64, amplitude: f64) -> f64 {
        let Some(&b) = self.motor_inertia.get(joint) else {
            return 0.0;
        };
        let motor = b / (1.0 + self.torque_gain);
        libm::fabs(amplitude) * motor / (link_inertia + motor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elastic_hertz_matches_its_closed_form() {
        // Undamped Hertz: δ_max = (5mc²/4k)^(2/5), F = kδ_max^1.5, T = 2.9433·δ_max/c.
        let law = ContactLaw {
            stiffness: 3.9e5,
            exponent: 1.5,
        };
        let r = ContactResponse::new(&law, 1.0).unwrap();
        let (m, c) = (0.66, 2.3);
        let depth = libm::pow(1.25 * m * c * c / law.stiffness, 0.4);
        let force = law.stiffness * libm::pow(depth, 1.5);
        let duration = 2.943_275_184_324_704_7 * depth / c;
        assert!((r.peak_force(m, c) / force - 1.0).abs() < 1e-6);
        assert!((r.duration(m, c) / duration - 1.0).abs() < 1e-5);
    }

    #[test]
    fn linear_spring_lasts_half_a_period() {
        let law = ContactLaw {
            stiffness: 1e5,
            exponent: 1.0,
        };
        let r = ContactResponse::new(&law, 1.0).unwrap();
        let (m, c) = (0.5, 2.0);
        let w = libm::sqrt(law.stiffness / m);
        assert!((r.duration(m, c) * w / PI - 1.0).abs() < 1e-5);
        assert!((r.peak_force(m, c) / (m * c * w) - 1.0).abs() < 1e-6);
        assert_eq!(r.peak_force(m, -1.0), 0.0);
    }

    #[test]
    fn damping_solves_the_restitution_relation() {
        for e in [0.1, 0.2, 0.5, 0.9] {
            let a = hunt_crossley_damping(e);
            let f = |u: f64| u - libm::log1p(u);
            assert!((f(a) - f(-e * a)).abs() < 1e-12, "{e}");
        }
        assert_eq!(hunt_crossley_damping(1.0), 0.0);
    }

    #[test]
    fn spring_torque_is_the_static_share_for_long_pulses_and_follows_the_impulse_for_short() {
        // Undamped, for the closed forms.
        let j = JointElasticity {
            damping: [0.0; JOINTS],
            motor_damping_ratio: 0.0,
            ..JointElasticity::default()
        };
        let (inertia, amplitude) = (0.05, 20.0);
        let motor = 0.1 / 4.0;
        let share = motor / (inertia + motor);
        // A pulse 100× the joint's period: quasi-static; 6× still within 10 %.
        let slow = j.peak_spring_torque(5, inertia, amplitude, 1.0);
        let six = j.peak_spring_torque(
            5,
            inertia,
            amplitude,
            6.0 * 2.0 * PI * libm::sqrt(inertia * motor / (inertia + motor) / 5e3),
        );
        assert!(
            six > amplitude * share && six < 1.1 * amplitude * share,
            "{six}"
        );
        assert!((slow / (amplitude * share) - 1.0).abs() < 0.02, "{slow}");
        assert!((j.rigid_share(5, inertia, amplitude) / (amplitude * share) - 1.0).abs() < 1e-12);
        // A pulse far shorter than the period: the impulse sets the ringing,
        // |Δẋ|·√(Kμ) with Δẋ = (2/π)·A·T/I.
        let t = 1e-5;
        let mu = inertia * motor / (inertia + motor);
        let ringing = 2.0 / PI * amplitude * t / inertia * libm::sqrt(5e3 * mu);
        let fast = j.peak_spring_torque(5, inertia, amplitude, t);
        assert!((fast / ringing - 1.0).abs() < 0.02, "{fast} {ringing}");
        // Damping lowers it; an unknown joint feels nothing.
        let damped = JointElasticity::default().peak_spring_torque(5, inertia, amplitude, 8e-3);
        assert!(damped < j.peak_spring_torque(5, inertia, amplitude, 8e-3));
        assert_eq!(j.peak_spring_torque(9, inertia, amplitude, 1.0), 0.0);
    }
}
