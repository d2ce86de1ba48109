//! The Foxglove messages nape writes, as serde types whose field names and JSON types are
//! those of Foxglove's schemas (`schemas/FrameTransforms.json`, `schemas/SceneUpdate.json`,
//! copied from foxglove-sdk). Every field a schema lists as required is always written.

use serde::Serialize;

/// `FrameTransforms.json`, embedded unchanged.
pub const FRAME_TRANSFORMS_SCHEMA: &str = include_str!("../schemas/FrameTransforms.json");
/// `SceneUpdate.json`, embedded unchanged.
pub const SCENE_UPDATE_SCHEMA: &str = include_str!("../schemas/SceneUpdate.json");

/// `time` / `duration`: seconds and nanoseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: u64,
    /// Nanoseconds, 0..1e9.
    pub nsec: u32,
}

impl Time {
    /// The time `t` seconds after zero (negative and NaN clamp to zero).
    pub fn from_seconds(t: f64) -> Time {
        Time::from_nanos(nanos(t))
    }
    /// From nanoseconds.
    pub fn from_nanos(ns: u64) -> Time {
        Time {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// Seconds to whole nanoseconds (negative and NaN give 0).
pub fn nanos(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e9).round() as u64
    } else {
        0
    }
}

/// `foxglove.Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `foxglove.Point3` (points are written in single precision: 0.1 µm at 1 m).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Point3 {
    /// x.
    pub x: f32,
    /// y.
    pub y: f32,
    /// z.
    pub z: f32,
}

/// `foxglove.Quaternion` (note Foxglove's x, y, z, w fields; nape's arrays are w, x, y, z).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Quaternion {
    /// From nape's `[w, x, y, z]`.
    pub fn from_wxyz(q: [f64; 4]) -> Self {
        Quaternion {
            x: q[1],
            y: q[2],
            z: q[3],
            w: q[0],
        }
    }
    /// The identity.
    pub const IDENTITY: Quaternion = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };
}

/// `foxglove.FrameTransform`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrameTransform {
    /// Timestamp.
    pub timestamp: Time,
    /// Parent frame (`world`).
    pub parent_frame_id: String,
    /// Child frame (the body's name).
    pub child_frame_id: String,
    /// Child origin in the parent.
    pub translation: Vector3,
    /// Child orientation in the parent.
    pub rotation: Quaternion,
}

/// `foxglove.FrameTransforms`.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FrameTransforms {
    /// One per body.
    pub transforms: Vec<FrameTransform>,
}

/// `foxglove.Pose`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Pose {
    /// Position.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

impl Pose {
    /// The identity pose.
    pub const IDENTITY: Pose = Pose {
        position: Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        },
        orientation: Quaternion::IDENTITY,
    };
}

/// `foxglove.Color`, components in 0..1.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha.
    pub a: f64,
}

/// `foxglove.KeyValuePair`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct KeyValuePair {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// `foxglove.TriangleListPrimitive`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TriangleListPrimitive {
    /// Origin of the points.
    pub pose: Pose,
    /// Vertices.
    pub points: Vec<Point3>,
    /// Solid colour.
    pub color: Color,
    /// Per-vertex colours (empty: the solid colour).
    pub colors: Vec<Color>,
    /// Three indices per triangle into `points`.
    pub indices: Vec<u32>,
}

/// `foxglove.SceneEntity` with only triangle lists (the other primitive lists are written
/// empty, as the schema requires them).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SceneEntity {
    /// Timestamp.
    pub timestamp: Time,
    /// Frame of the points.
    pub frame_id: String,
    /// Entity id: a later entity with the same id replaces it.
    pub id: String,
    /// Zero: until replaced.
    pub lifetime: Time,
    /// Whether the entity follows its frame.
    pub frame_locked: bool,
    /// Metadata.
    pub metadata: Vec<KeyValuePair>,
    /// Always empty.
    pub arrows: [(); 0],
    /// Always empty.
    pub cubes: [(); 0],
    /// Always empty.
    pub spheres: [(); 0],
    /// Always empty.
    pub cylinders: [(); 0],
    /// Always empty.
    pub lines: [(); 0],
    /// The triangle lists.
    pub triangles: Vec<TriangleListPrimitive>,
    /// Always empty.
    pub texts: [(); 0],
    /// Always empty.
    pub models: [(); 0],
}

impl SceneEntity {
    /// An entity holding one triangle list in `frame_id`.
    pub fn triangles(
        timestamp: Time,
        frame_id: &str,
        id: &str,
        frame_locked: bool,
        list: TriangleListPrimitive,
    ) -> Self {
        SceneEntity {
            timestamp,
            frame_id: frame_id.into(),
            id: id.into(),
            lifetime: Time::default(),
            frame_locked,
            metadata: Vec::new(),
            arrows: [],
            cubes: [],
            spheres: [],
            cylinders: [],
            lines: [],
            triangles: vec![list],
            texts: [],
            models: [],
        }
    }
}

/// `foxglove.SceneUpdate` (no deletions).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SceneUpdate {
    /// Always empty.
    pub deletions: [(); 0],
    /// The entities.
    pub entities: Vec<SceneEntity>,
}

/// A triangle list of `positions` (m) and `triangles` in one colour.
pub fn triangle_list(
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
    color: Color,
) -> TriangleListPrimitive {
    TriangleListPrimitive {
        pose: Pose::IDENTITY,
        points: positions
            .iter()
            .map(|p| Point3 {
                x: p[0] as f32,
                y: p[1] as f32,
                z: p[2] as f32,
            })
            .collect(),
        color,
        colors: Vec::new(),
        indices: triangles.iter().flatten().copied().collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every required field of Foxglove's schema appears in what we serialize, and nothing
    /// else: checked on the embedded schema itself.
    fn keys(v: &serde_json::Value) -> Vec<String> {
        let mut k: Vec<String> = v
            .as_object()
            .map(|o| o.keys().cloned().collect())
            .unwrap_or_default();
        k.sort();
        k
    }

    fn required(schema: &serde_json::Value) -> Vec<String> {
        let mut k: Vec<String> = schema["required"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|s| s.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default();
        k.sort();
        k
    }

    #[test]
    fn frame_transforms_fields_are_foxgloves() {
        let schema: serde_json::Value =
            serde_json::from_str(FRAME_TRANSFORMS_SCHEMA).expect("schema");
        assert_eq!(schema["title"], "foxglove.FrameTransforms");
        let msg = FrameTransforms {
            transforms: vec![FrameTransform {
                timestamp: Time::from_seconds(1.5),
                parent_frame_id: "world".into(),
                child_frame_id: "C3".into(),
                translation: Vector3::default(),
                rotation: Quaternion::from_wxyz([1.0, 0.0, 0.0, 0.0]),
            }],
        };
        let v = serde_json::to_value(&msg).expect("json");
        assert_eq!(keys(&v), required(&schema));
        let item = &schema["properties"]["transforms"]["items"];
        assert_eq!(keys(&v["transforms"][0]), required(item));
        assert_eq!(v["transforms"][0]["timestamp"]["sec"], 1);
        assert_eq!(v["transforms"][0]["timestamp"]["nsec"], 500_000_000);
        assert_eq!(v["transforms"][0]["rotation"]["w"], 1.0);
    }

    #[test]
    fn scene_update_fields_are_foxgloves() {
        let schema: serde_json::Value = serde_json::from_str(SCENE_UPDATE_SCHEMA).expect("schema");
        assert_eq!(schema["title"], "foxglove.SceneUpdate");
        let list = triangle_list(
            &[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            &[[0, 1, 2]],
            Color {
                r: 1.0,
                g: 0.8,
                b: 0.7,
                a: 1.0,
            },
        );
        let msg = SceneUpdate {
            deletions: [],
            entities: vec![SceneEntity::triangles(
                Time::default(),
                "world",
                "skin",
                false,
                list,
            )],
        };
        let v = serde_json::to_value(&msg).expect("json");
        assert_eq!(keys(&v), required(&schema));
        let entity = &schema["properties"]["entities"]["items"];
        assert_eq!(keys(&v["entities"][0]), required(entity));
        let tri = &entity["properties"]["triangles"]["items"];
        assert_eq!(keys(&v["entities"][0]["triangles"][0]), required(tri));
        assert_eq!(
            v["entities"][0]["triangles"][0]["indices"],
            serde_json::json!([0, 1, 2])
        );
    }

    #[test]
    fn time_splits_seconds() {
        assert_eq!(
            Time::from_seconds(2.25),
            Time {
                sec: 2,
                nsec: 250_000_000
            }
        );
        assert_eq!(Time::from_seconds(-1.0), Time::default());
        assert_eq!(nanos(f64::NAN), 0);
    }
}
