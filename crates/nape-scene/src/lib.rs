//! Scene files (`pipelines/scenes/*.toml`): what a simulation drives, activates and looks
//! at, and for how long. `docs/scenes.md` describes the format; in short:
//!
//! ```toml
//! [scene]
//! name = "flexion"
//! duration = "3 s"
//! gravity = "9.81 m/s2"          # along −z (the anatomy frame's down); default 9.81 m/s2
//! samples_per_second = 60        # keyframe density of the eased curves (default 60)
//! region = "neck"                # skin that must be simulated: "neck" (the binding's
//!                                # region, default) or "all"
//! region_margin = "10 mm"        # grows the region up and down (default 0)
//!
//! [[head]]                       # a head motion, spread over the cervical ball joints in
//! motion = "flexion"             # proportion to each level's range of motion (nape-rig):
//! keys = [                       # flexion | extension | lateral_bending | axial_rotation
//!   { time = "0 s", angle = "0 deg" },
//!   { time = "1.5 s", angle = "40 deg" },
//!   { time = "3 s", angle = "0 deg" },
//! ]
//! ease = "smooth"                # between keys: "smooth" (cosine, zero velocity at every
//!                                # key; default) or "linear"
//!
//! [[joint]]                      # one joint directly (its bodies become driven)
//! name = "TMJ"
//! dof = "x"                      # ball: "x" (flexion), "y" (lateral), "z" (axial)
//! keys = [{ time = "0 s", angle = "0 deg" }, { time = "1 s", angle = "20 deg" }]
//!
//! [[activation]]                 # actuator excitations, by name or `*` pattern
//! actuators = ["anterior-digastric-*"]
//! keys = [{ time = "0 s", level = 0.0 }, { time = "1 s", level = 0.8 }]
//! ```
//!
//! Angles follow the format's joint convention (docs/baked-format.md): about the joint's x
//! axis positive is flexion (the face moves down), about y positive bends to the left, about
//! z positive turns the face to the left. Extension is a negative flexion angle.

use std::collections::BTreeMap;
use std::path::Path;

use nape_format::{ActivationTrack, JointKind, JointTrack, Model, Scene};
use nape_mesh::quantity::{Kind, parse};
use serde::Deserialize;

/// Why a scene file cannot be used: the file and the problem.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The scene file.
        path: std::path::PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is malformed, or does not fit the model.
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The scene file.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl SceneError {
    fn invalid(path: &Path, message: String) -> SceneError {
        SceneError::Invalid {
            path: path.to_path_buf(),
            message,
        }
    }
}

/// A scene file as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Name, duration and region.
    pub scene: SceneMeta,
    /// Head motions.
    #[serde(default)]
    pub head: Vec<HeadDrive>,
    /// Single-joint drives.
    #[serde(default)]
    pub joint: Vec<JointDrive>,
    /// Actuator activations.
    #[serde(default)]
    pub activation: Vec<ActivationDrive>,
}

/// The `[scene]` table.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneMeta {
    /// Short name (`flexion`).
    pub name: String,
    /// What the scene shows.
    #[serde(default)]
    pub description: String,
    /// Duration with a unit.
    pub duration: String,
    /// Gravity's magnitude with a unit, along −z.
    pub gravity: Option<String>,
    /// Keyframes per second of the eased curves.
    pub samples_per_second: Option<u32>,
    /// `neck` or `all`.
    pub region: Option<String>,
    /// Growth of the region up and down, with a unit.
    pub region_margin: Option<String>,
    /// Where the amplitudes come from.
    #[serde(default)]
    pub source: String,
}

/// A head motion.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadDrive {
    /// `flexion`, `extension`, `lateral_bending` or `axial_rotation`.
    pub motion: String,
    /// Keyframes of the whole head's angle.
    pub keys: Vec<AngleKey>,
    /// `smooth` (default) or `linear`.
    pub ease: Option<String>,
}

/// A single-joint drive.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointDrive {
    /// Joint name.
    pub name: String,
    /// Ball joints: `x`, `y` or `z` (default `x`); revolute joints: `x` or absent.
    pub dof: Option<String>,
    /// Keyframes.
    pub keys: Vec<AngleKey>,
    /// `smooth` (default) or `linear`.
    pub ease: Option<String>,
}

/// An activation drive.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActivationDrive {
    /// Actuator names or patterns with `*`.
    pub actuators: Vec<String>,
    /// Keyframes of the activation level (0 to 1).
    pub keys: Vec<LevelKey>,
    /// `smooth` (default) or `linear`.
    pub ease: Option<String>,
}

/// An angle keyframe.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AngleKey {
    /// Time with a unit.
    pub time: String,
    /// Angle with a unit.
    pub angle: String,
}

/// An activation keyframe.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LevelKey {
    /// Time with a unit.
    pub time: String,
    /// Activation, 0 to 1.
    pub level: f64,
}

/// A keyed curve in SI units.
#[derive(Clone, Debug, PartialEq)]
struct Curve {
    times: Vec<f64>,
    values: Vec<f64>,
    smooth: bool,
}

impl Curve {
    /// The value at `t` (held constant before the first and after the last key).
    fn at(&self, t: f64) -> f64 {
        let n = self.times.len();
        if t <= self.times[0] {
            return self.values[0];
        }
        if t >= self.times[n - 1] {
            return self.values[n - 1];
        }
        let i = self.times.partition_point(|&x| x <= t) - 1;
        let (t0, t1) = (self.times[i], self.times[i + 1]);
        let s = (t - t0) / (t1 - t0);
        let s = if self.smooth {
            0.5 * (1.0 - (std::f64::consts::PI * s).cos())
        } else {
            s
        };
        self.values[i] + s * (self.values[i + 1] - self.values[i])
    }
}

/// A scene ready to compile against a model: SI units, names unresolved.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneSpec {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Duration, s.
    pub duration: f64,
    /// Gravity magnitude along −z, m/s².
    pub gravity: f64,
    /// Keyframes per second.
    pub samples_per_second: u32,
    /// Whether the region is the whole skin (else the binding's neck region).
    pub region_all: bool,
    /// Region growth, m.
    pub region_margin: f64,
    head: Vec<(HeadMotion, Curve)>,
    joints: Vec<(String, Option<String>, Curve)>,
    activations: Vec<(Vec<String>, Curve)>,
}

/// A head motion kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeadMotion {
    /// Forward bending, positive about x.
    Flexion,
    /// Backward bending: negative about x.
    Extension,
    /// Bending to the side, about y.
    LateralBending,
    /// Turning, about z.
    AxialRotation,
}

impl SceneSpec {
    /// Reads a scene file.
    pub fn load(path: &Path) -> Result<SceneSpec, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        SceneSpec::parse(&text, path)
    }

    /// Parses a scene file's text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<SceneSpec, SceneError> {
        let bad = |m: String| SceneError::invalid(path, m);
        let file: SceneFile = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        let q = |s: &str, kind: Kind, what: &str| {
            parse(s, kind).map_err(|e| bad(format!("{what}: {e}")))
        };
        let m = &file.scene;
        if m.name.is_empty() {
            return Err(bad("[scene] name is empty".into()));
        }
        let duration = q(&m.duration, Kind::Time, "duration")?;
        if duration <= 0.0 {
            return Err(bad("duration must be positive".into()));
        }
        let gravity = match &m.gravity {
            Some(g) => q(g, Kind::Acceleration, "gravity")?,
            None => 9.81,
        };
        let region_all = match m.region.as_deref() {
            None | Some("neck") => false,
            Some("all") => true,
            Some(other) => {
                return Err(bad(format!(
                    "region {other:?}: expected \"neck\" or \"all\""
                )));
            }
        };
        let region_margin = match &m.region_margin {
            Some(s) => nape_mesh::quantity::parse_length(s)
                .map_err(|e| bad(format!("region_margin: {e}")))?,
            None => 0.0,
        };
        let samples_per_second = m.samples_per_second.unwrap_or(60);
        if samples_per_second == 0 || samples_per_second > 10_000 {
            return Err(bad("samples_per_second must be 1 to 10000".into()));
        }
        let curve = |what: &str,
                     keys: Vec<(f64, f64)>,
                     ease: &Option<String>|
         -> Result<Curve, SceneError> {
            if keys.is_empty() {
                return Err(bad(format!("{what}: no keys")));
            }
            if keys.windows(2).any(|w| w[1].0 <= w[0].0) {
                return Err(bad(format!("{what}: key times must increase")));
            }
            if keys.iter().any(|k| k.0 < 0.0 || k.0 > duration) {
                return Err(bad(format!(
                    "{what}: key times must lie within 0 and the duration"
                )));
            }
            let smooth = match ease.as_deref() {
                None | Some("smooth") => true,
                Some("linear") => false,
                Some(other) => {
                    return Err(bad(format!(
                        "{what}: ease {other:?}: expected smooth or linear"
                    )));
                }
            };
            Ok(Curve {
                times: keys.iter().map(|k| k.0).collect(),
                values: keys.iter().map(|k| k.1).collect(),
                smooth,
            })
        };
        let angle_keys = |what: &str, keys: &[AngleKey]| -> Result<Vec<(f64, f64)>, SceneError> {
            keys.iter()
                .map(|k| {
                    Ok((
                        q(&k.time, Kind::Time, what)?,
                        q(&k.angle, Kind::Angle, what)?,
                    ))
                })
                .collect()
        };
        let mut head = Vec::new();
        for h in &file.head {
            let motion = match h.motion.as_str() {
                "flexion" => HeadMotion::Flexion,
                "extension" => HeadMotion::Extension,
                "lateral_bending" => HeadMotion::LateralBending,
                "axial_rotation" => HeadMotion::AxialRotation,
                other => {
                    return Err(bad(format!(
                        "head motion {other:?}: expected flexion, extension, lateral_bending or axial_rotation"
                    )));
                }
            };
            let what = format!("head {}", h.motion);
            head.push((motion, curve(&what, angle_keys(&what, &h.keys)?, &h.ease)?));
        }
        let mut joints = Vec::new();
        for j in &file.joint {
            let what = format!("joint {}", j.name);
            joints.push((
                j.name.clone(),
                j.dof.clone(),
                curve(&what, angle_keys(&what, &j.keys)?, &j.ease)?,
            ));
        }
        let mut activations = Vec::new();
        for a in &file.activation {
            let what = format!("activation {}", a.actuators.join(","));
            if a.actuators.is_empty() {
                return Err(bad(format!("{what}: no actuators")));
            }
            let keys = a
                .keys
                .iter()
                .map(|k| {
                    if !(0.0..=1.0).contains(&k.level) {
                        return Err(bad(format!("{what}: level {} outside 0..1", k.level)));
                    }
                    Ok((q(&k.time, Kind::Time, &what)?, k.level))
                })
                .collect::<Result<Vec<_>, _>>()?;
            activations.push((a.actuators.clone(), curve(&what, keys, &a.ease)?));
        }
        Ok(SceneSpec {
            name: m.name.clone(),
            description: m.description.clone(),
            duration,
            gravity,
            samples_per_second,
            region_all,
            region_margin,
            head,
            joints,
            activations,
        })
    }

    /// The sample times: a uniform grid over the duration plus every key time.
    fn times(&self) -> Vec<f64> {
        let n = ((self.duration * f64::from(self.samples_per_second)).ceil() as usize).max(1);
        let mut t: Vec<f64> = (0..=n)
            .map(|k| self.duration * k as f64 / n as f64)
            .collect();
        let keys = self
            .head
            .iter()
            .map(|h| &h.1)
            .chain(self.joints.iter().map(|j| &j.2))
            .chain(self.activations.iter().map(|a| &a.1));
        for c in keys {
            t.extend_from_slice(&c.times);
        }
        t.sort_by(f64::total_cmp);
        t.dedup();
        t
    }

    /// Compiles the scene against a baked model (full or baked for another scene): per-joint
    /// and per-actuator tracks. Head motions use the model's head shares; the region is the
    /// z range of its simulated skin vertices (`neck`, the skin binding's region) or of its
    /// whole skin (`all`), grown by the margin. `path` names the scene file in errors.
    pub fn compile(&self, model: &Model, path: &Path) -> Result<Scene, SceneError> {
        let bad = |m: String| SceneError::invalid(path, m);
        let times = self.times();
        let mut joint_values: BTreeMap<u32, Vec<[f64; 3]>> = BTreeMap::new();
        for (motion, curve) in &self.head {
            if model.head_shares.is_empty() {
                return Err(bad(
                    "a head motion needs the model's head shares (format 1.1; bake it again)"
                        .into(),
                ));
            }
            for (j, share) in model.head_shares.iter().enumerate() {
                let (dof, s) = match motion {
                    HeadMotion::Flexion => (0, share[0]),
                    HeadMotion::Extension => (0, -share[0]),
                    HeadMotion::LateralBending => (1, share[1]),
                    HeadMotion::AxialRotation => (2, share[2]),
                };
                if s == 0.0 {
                    continue;
                }
                let values = joint_values
                    .entry(j as u32)
                    .or_insert_with(|| vec![[0.0; 3]; times.len()]);
                for (v, &t) in values.iter_mut().zip(&times) {
                    v[dof] += s * curve.at(t);
                }
            }
        }
        for (name, dof, curve) in &self.joints {
            let (j, joint) = model
                .joints
                .iter()
                .enumerate()
                .find(|(_, j)| &j.name == name)
                .ok_or_else(|| bad(format!("no joint {name} in the model")))?;
            let dof = match (dof.as_deref(), &joint.kind) {
                (None | Some("x"), _) => 0,
                (Some("y"), JointKind::Ball) => 1,
                (Some("z"), JointKind::Ball) => 2,
                (Some(d), _) => return Err(bad(format!("joint {name}: dof {d:?} does not exist"))),
            };
            let values = joint_values
                .entry(j as u32)
                .or_insert_with(|| vec![[0.0; 3]; times.len()]);
            for (v, &t) in values.iter_mut().zip(&times) {
                v[dof] += curve.at(t);
            }
        }
        let mut activation_values: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
        for (patterns, curve) in &self.activations {
            let mut matched = false;
            for (a, act) in model.actuators.iter().enumerate() {
                if patterns.iter().any(|p| glob(p, &act.name)) {
                    matched = true;
                    let values = activation_values
                        .entry(a as u32)
                        .or_insert_with(|| vec![0.0; times.len()]);
                    for (v, &t) in values.iter_mut().zip(&times) {
                        *v = (*v + curve.at(t)).clamp(0.0, 1.0);
                    }
                }
            }
            if !matched {
                return Err(bad(format!(
                    "activation {}: no actuator matches (the model has {})",
                    patterns.join(", "),
                    model
                        .actuators
                        .iter()
                        .map(|a| a.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
        }
        Ok(Scene {
            name: self.name.clone(),
            duration: self.duration,
            gravity: [0.0, 0.0, -self.gravity],
            roi_z: {
                let roi_z = region_z(model, self.region_all);
                [roi_z[0] - self.region_margin, roi_z[1] + self.region_margin]
            },
            joint_tracks: joint_values
                .into_iter()
                .map(|(joint, values)| JointTrack {
                    joint,
                    times: times.clone(),
                    values,
                })
                .collect(),
            activation_tracks: activation_values
                .into_iter()
                .map(|(actuator, values)| ActivationTrack {
                    actuator,
                    times: times.clone(),
                    values,
                })
                .collect(),
        })
    }
}

/// The z range of the model's simulated skin vertices (`all`: of every skin vertex); the
/// FE nodes' when the model has no such skin; `[0, 0]` for a model with neither.
fn region_z(model: &Model, all: bool) -> [f64; 2] {
    let skin = &model.skin;
    let skin_z = z_range(
        skin.vertices
            .iter()
            .zip(&skin.bindings)
            .filter(|(_, b)| all || b.kind != nape_format::BindingKind::Static)
            .map(|(v, _)| v[2]),
    );
    skin_z
        .or_else(|| {
            z_range(
                model
                    .fe_bodies
                    .iter()
                    .flat_map(|f| f.nodes.iter().map(|n| n[2])),
            )
        })
        .unwrap_or([0.0, 0.0])
}

/// `[min, max]` of `z`, `None` when empty.
fn z_range(z: impl Iterator<Item = f64>) -> Option<[f64; 2]> {
    z.fold(None, |r, z| {
        Some(r.map_or([z, z], |[lo, hi]: [f64; 2]| [lo.min(z), hi.max(z)]))
    })
}

/// Whether `name` matches `pattern`, where `*` stands for any run of characters.
pub fn glob(pattern: &str, name: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == name;
    }
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if !name.starts_with(first) || name.len() < first.len() + last.len() || !name.ends_with(last) {
        return false;
    }
    let mut rest = &name[first.len()..name.len() - last.len()];
    for mid in &parts[1..parts.len() - 1] {
        match rest.find(mid) {
            Some(i) => rest = &rest[i + mid.len()..],
            None => return false,
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn globs_match_like_a_shell() {
        assert!(glob("anterior-digastric-*", "anterior-digastric-left"));
        assert!(glob("*-left", "geniohyoid-left"));
        assert!(glob("*hyoid*", "geniohyoid-right"));
        assert!(!glob("*-left", "geniohyoid-right"));
        assert!(glob("exact", "exact") && !glob("exact", "exactly"));
        assert!(!glob("a*a", "a"));
    }

    #[test]
    fn smooth_curves_ease_in_and_out_and_hold_at_the_ends() {
        let c = Curve {
            times: vec![0.0, 1.0, 2.0],
            values: vec![0.0, 1.0, 0.0],
            smooth: true,
        };
        assert_eq!(c.at(-1.0), 0.0);
        assert!((c.at(0.5) - 0.5).abs() < 1e-15);
        assert!(c.at(0.1) < 0.1 * 0.5, "eases in: {}", c.at(0.1));
        assert_eq!(c.at(1.0), 1.0);
        assert_eq!(c.at(3.0), 0.0);
        let l = Curve { smooth: false, ..c };
        assert!((l.at(0.1) - 0.1).abs() < 1e-15);
    }

    #[test]
    fn bad_scenes_name_the_file_and_the_problem() {
        let path = Path::new("s.toml");
        for (text, needle) in [
            ("[scene]\nname = \"a\"\nduration = \"2\"\n", "duration"),
            ("[scene]\nname = \"a\"\nduration = \"-2 s\"\n", "positive"),
            (
                "[scene]\nname = \"a\"\nduration = \"2 s\"\nregion = \"arm\"\n",
                "region",
            ),
            (
                "[scene]\nname = \"a\"\nduration = \"2 s\"\n[[head]]\nmotion = \"nod\"\nkeys = []\n",
                "nod",
            ),
            (
                "[scene]\nname = \"a\"\nduration = \"2 s\"\n[[head]]\nmotion = \"flexion\"\n\
                 keys = [{ time = \"1 s\", angle = \"1 deg\" }, { time = \"0.5 s\", angle = \"0 deg\" }]\n",
                "increase",
            ),
            (
                "[scene]\nname = \"a\"\nduration = \"2 s\"\n[[activation]]\nactuators = [\"x\"]\n\
                 keys = [{ time = \"0 s\", level = 2.0 }]\n",
                "outside 0..1",
            ),
            (
                "[scene]\nname = \"a\"\nduration = \"2 s\"\nspeed = 3\n",
                "speed",
            ),
        ] {
            let e = SceneSpec::parse(text, path)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default();
            assert!(e.contains("s.toml") && e.contains(needle), "{text}: {e}");
        }
    }

    #[test]
    fn compiling_spreads_head_motions_by_the_models_shares_and_matches_actuators() {
        let model = nape_format::sample::sample_model();
        let text = "[scene]\nname = \"t\"\nduration = \"1 s\"\nsamples_per_second = 10\n\
                    [[head]]\nmotion = \"extension\"\n\
                    keys = [{ time = \"0 s\", angle = \"0 deg\" }, { time = \"1 s\", angle = \"10 deg\" }]\n\
                    [[joint]]\nname = \"skull-mandible\"\nease = \"linear\"\n\
                    keys = [{ time = \"0 s\", angle = \"0 deg\" }, { time = \"1 s\", angle = \"20 deg\" }]\n\
                    [[activation]]\nactuators = [\"anterior_*\"]\n\
                    keys = [{ time = \"0 s\", level = 0.0 }, { time = \"1 s\", level = 0.5 }]\n";
        let path = Path::new("t.toml");
        let spec = SceneSpec::parse(text, path).unwrap_or_else(|e| panic!("{e}"));
        let scene = spec.compile(&model, path).unwrap_or_else(|e| panic!("{e}"));
        // Joint 0 takes the whole extension (share 1), as a negative flexion angle; joint 1 is
        // driven directly; the sample's second joint has no share.
        assert_eq!(scene.joint_tracks.len(), 2);
        let head = &scene.joint_tracks[0];
        assert_eq!((head.joint, head.times.len()), (0, 11));
        let last = head.values[10];
        assert!(
            (last[0] + 10f64.to_radians()).abs() < 1e-12 && last[1] == 0.0,
            "{last:?}"
        );
        let jaw = &scene.joint_tracks[1];
        assert!(
            (jaw.values[5][0] - 10f64.to_radians()).abs() < 1e-12,
            "linear half way"
        );
        assert_eq!(scene.activation_tracks.len(), 1);
        assert!((scene.activation_tracks[0].values[10] - 0.5).abs() < 1e-15);
        assert_eq!(scene.gravity, [0.0, 0.0, -9.81]);
        assert!(scene.roi_z[0] <= scene.roi_z[1]);
        let mut with_scene = model.clone();
        with_scene.scene = Some(scene);
        with_scene.validate().unwrap_or_else(|e| panic!("{e}"));

        // Without shares a head motion cannot be compiled; an unknown actuator is named.
        let mut bare = model.clone();
        bare.head_shares.clear();
        let e = spec
            .compile(&bare, path)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("t.toml") && e.contains("head shares"), "{e}");
        let text = "[scene]\nname = \"t\"\nduration = \"1 s\"\n[[activation]]\nactuators = [\"masseter\"]\n\
                    keys = [{ time = \"0 s\", level = 0.0 }]\n";
        let e = SceneSpec::parse(text, path)
            .and_then(|s| s.compile(&model, path))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            e.contains("masseter") && e.contains("anterior_digastric"),
            "{e}"
        );
    }
}
