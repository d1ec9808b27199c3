//! A scenario as a JSON file (`softcatch campaign` writes one per failing run,
//! `softcatch sim --replay FILE` reruns it alone).
//!
//! Every field of [`Scenario`] is stored, disturbances and seed included, so the rerun is the
//! same run bit for bit: real numbers are written as strings holding the shortest decimal
//! that reads back to the same `f64` ([`exact`]), because serde_json's default float parser
//! is only nearly exact (its exact one, `float_roundtrip`, would also change how every model
//! file in the workspace parses, by an ulp — and every VM run with it). The enums are stored by
//! their command-line names, the elastic joints by their stiffness scale (the only way `sim`
//! and `campaign` make them). Unknown and missing fields are refused by name.

use std::path::Path;

use serde::{Deserialize, Serialize};
use softcatch_core::limits::RobotModel;
use softcatch_fixtures::ball::BallPreset;
use softcatch_fixtures::joints::{ElasticJoints, ElasticJointsExt, JointModel};
use softcatch_fixtures::sensor::NetFtFilter;

use super::{Disturbances, Scenario, SimError, method_from_name, method_name};

/// Version of the file layout.
pub const REPLAY_VERSION: u32 = 1;

fn panda() -> String {
    "panda".to_owned()
}

/// The file's contents.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReplayFile {
    version: u32,
    /// Where the run came from (e.g. the campaign's run id); not used to rerun it.
    #[serde(default)]
    origin: String,
    method: String,
    /// `panda` or `fr3`; files from before the field are Panda runs.
    #[serde(default = "panda")]
    robot: String,
    #[serde(with = "exact")]
    height: f64,
    ball: String,
    #[serde(with = "exact")]
    ball_mass: f64,
    #[serde(with = "exact")]
    ball_radius: f64,
    #[serde(with = "exact")]
    restitution: f64,
    #[serde(with = "exact")]
    contact_stiffness: f64,
    joints: String,
    #[serde(with = "exact")]
    joint_stiffness: f64,
    ft_filter: String,
    #[serde(with = "exact")]
    offset_x: f64,
    #[serde(with = "exact")]
    offset_y: f64,
    #[serde(with = "exact")]
    noise: f64,
    seed: u64,
    #[serde(with = "exact")]
    duration: f64,
    disturbances: Disturbances,
}

/// An `f64` as a string of its shortest round-trip decimal, read back with Rust's exact
/// parser: the same bits either way.
pub mod exact {
    use serde::{Deserialize, Deserializer, Serializer, de::Error as _};

    /// Writes `v` as a string.
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&v.to_string())
    }

    /// Reads a string written by [`serialize`].
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        let text = String::deserialize(d)?;
        text.parse()
            .map_err(|_| D::Error::custom(format!("`{text}` is not a number")))
    }

    /// The same for three numbers.
    pub mod triple {
        use serde::{Deserialize, Deserializer, Serializer, de::Error as _, ser::SerializeTuple};

        /// Writes `v` as three strings.
        pub fn serialize<S: Serializer>(v: &[f64; 3], s: S) -> Result<S::Ok, S::Error> {
            let mut t = s.serialize_tuple(3)?;
            for x in v {
                t.serialize_element(&x.to_string())?;
            }
            t.end()
        }

        /// Reads three strings written by [`serialize`].
        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
            let text = <[String; 3]>::deserialize(d)?;
            let mut v = [0.0; 3];
            for (x, t) in v.iter_mut().zip(&text) {
                *x = t
                    .parse()
                    .map_err(|_| D::Error::custom(format!("`{t}` is not a number")))?;
            }
            Ok(v)
        }
    }
}

/// `scenario` as the JSON text of a replay file; `origin` says where it came from.
pub fn to_json(scenario: &Scenario, origin: &str) -> String {
    let s = scenario;
    let file = ReplayFile {
        version: REPLAY_VERSION,
        origin: origin.to_owned(),
        method: method_name(s.method).to_owned(),
        robot: match s.robot {
            RobotModel::Panda => "panda",
            RobotModel::Fr3 => "fr3",
        }
        .to_owned(),
        height: s.height,
        ball: s.ball.name().to_owned(),
        ball_mass: s.ball_mass,
        ball_radius: s.ball_radius,
        restitution: s.restitution,
        contact_stiffness: s.contact_stiffness,
        joints: s.joints.name().to_owned(),
        joint_stiffness: s.joint_stiffness_scale(),
        ft_filter: s.ft_filter.name().to_owned(),
        offset_x: s.offset_x,
        offset_y: s.offset_y,
        noise: s.noise,
        seed: s.seed,
        duration: s.duration,
        disturbances: s.disturbances,
    };
    // A struct of numbers, strings and arrays always serialises.
    serde_json::to_string_pretty(&file).unwrap_or_default()
}

/// The scenario of the replay file text `text`; the error names the bad field.
pub fn from_json(text: &str) -> Result<Scenario, SimError> {
    let bad = |m: String| SimError::Scenario(format!("replay file: {m}"));
    let f: ReplayFile = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
    if f.version != REPLAY_VERSION {
        return Err(bad(format!(
            "`version` = {} (this build reads {REPLAY_VERSION})",
            f.version
        )));
    }
    let method = method_from_name(&f.method)
        .ok_or_else(|| bad(format!("`method` = {:?}: fp-ic, vm-ic or vm-vic", f.method)))?;
    let ball = BallPreset::from_name(&f.ball)
        .ok_or_else(|| bad(format!("`ball` = {:?}: rubber or soft", f.ball)))?;
    let joints = match f.joints.as_str() {
        "rigid" => JointModel::Rigid,
        "elastic" => JointModel::Elastic(ElasticJoints::default().scaled(f.joint_stiffness)),
        other => return Err(bad(format!("`joints` = {other:?}: rigid or elastic"))),
    };
    let ft_filter = NetFtFilter::from_name(&f.ft_filter)
        .ok_or_else(|| bad(format!("`ft_filter` = {:?}", f.ft_filter)))?;
    let robot = match f.robot.as_str() {
        "panda" => RobotModel::Panda,
        "fr3" => RobotModel::Fr3,
        other => return Err(bad(format!("`robot` = {other:?}: panda or fr3"))),
    };
    let scenario = Scenario {
        method,
        robot,
        height: f.height,
        ball,
        ball_mass: f.ball_mass,
        ball_radius: f.ball_radius,
        restitution: f.restitution,
        contact_stiffness: f.contact_stiffness,
        joints,
        ft_filter,
        offset_x: f.offset_x,
        offset_y: f.offset_y,
        noise: f.noise,
        seed: f.seed,
        duration: f.duration,
        disturbances: f.disturbances,
    };
    scenario.validate().map_err(|e| bad(e.to_string()))?;
    Ok(scenario)
}

/// Writes `scenario` to `path` as a replay file.
pub fn write(path: &Path, scenario: &Scenario, origin: &str) -> Result<(), SimError> {
    std::fs::write(path, to_json(scenario, origin))
        .map_err(|e| SimError::Output(format!("{}: {e}", path.display())))
}

/// Reads the replay file at `path`.
pub fn read(path: &Path) -> Result<Scenario, SimError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| SimError::Scenario(format!("{}: {e}", path.display())))?;
    from_json(&text).map_err(|e| SimError::Scenario(format!("{}: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use softcatch_core::catcher::Method;

    use super::*;

    #[test]
    fn a_disturbed_scenario_reads_back_exactly() {
        let s = Scenario {
            method: Method::FpIc,
            height: 0.1 + 0.2,
            ball_mass: 0.123_456_789_012_345_67,
            offset_x: -1.0 / 3.0,
            seed: u64::MAX,
            disturbances: Disturbances {
                plate_mass_told: 1.0 / 7.0 + 1.0,
                ft_bias_drift: [1e-17, -0.0, 3.3],
                ft_latency_ticks: 3,
                object_dropout: 0.1,
                ..Disturbances::default()
            },
            ..Scenario::default().with_ball(BallPreset::Soft)
        };
        let back = from_json(&to_json(&s, "test")).unwrap();
        assert_eq!(back, s);
        assert_eq!(back.offset_x.to_bits(), s.offset_x.to_bits());
    }

    #[test]
    fn a_malformed_file_names_the_field() {
        let s = to_json(&Scenario::default(), "");
        let e = from_json(&s.replace("\"height\"", "\"hieght\"")).unwrap_err();
        assert!(e.to_string().contains("hieght"), "{e}");
        let e = from_json(&s.replace("\"vm-vic\"", "\"vm-foo\"")).unwrap_err();
        assert!(e.to_string().contains("`method`"), "{e}");
        let e = from_json(&s.replace("\"object_dropout\": \"0\"", "\"object_dropout\": \"2\""))
            .unwrap_err();
        assert!(e.to_string().contains("object_dropout"), "{e}");
    }
}
