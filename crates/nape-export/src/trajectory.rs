//! Reading what nape-sim records in `trajectory.mcap` (docs/simulation.md): the body poses of
//! `/tf` (`foxglove.FrameTransforms`, JSON) and the raw `nape.f64le` channels
//! `/nape/skin_positions`, `/nape/lbs/skin_positions` (optional) and `/nape/fe_nodes`,
//! checked against the baked model the run stepped.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use nape_format::{Model, Pose};
use nape_record::mcap::RAW_ENCODING;
use serde::Deserialize;

use crate::ExportError;

/// The topic of the body poses.
pub const TF: &str = "/tf";
/// The topic of the physics skin's vertices.
pub const SKIN: &str = "/nape/skin_positions";
/// The topic of the linear-blend-skinned skin's vertices.
pub const LBS_SKIN: &str = "/nape/lbs/skin_positions";
/// The topic of the FE nodes.
pub const FE_NODES: &str = "/nape/fe_nodes";

/// How far (m) the first recorded skin may lie from the model's rest skin before the model is
/// taken not to be the one the run stepped.
pub const REST_TOLERANCE: f64 = 1e-6;

/// One recorded state.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Simulated time, s.
    pub time: f64,
    /// The pose of every rigid body's frame (model order), world.
    pub poses: Vec<Pose>,
    /// Every skin vertex, world, m.
    pub skin: Vec<[f64; 3]>,
    /// The LBS skin, when the run recorded it.
    pub lbs: Option<Vec<[f64; 3]>>,
    /// Every FE node, FE bodies concatenated in model order, world, m.
    pub fe_nodes: Vec<[f64; 3]>,
}

/// The messages of one MCAP file that the export reads, indexed by log time (ns).
pub struct Trajectory {
    /// The file (for messages).
    path: String,
    /// Recorded frame times (the skin channel's log times), ns, increasing.
    times: Vec<u64>,
    tf: BTreeMap<u64, Vec<u8>>,
    skin: BTreeMap<u64, Vec<u8>>,
    lbs: Option<BTreeMap<u64, Vec<u8>>>,
    fe: BTreeMap<u64, Vec<u8>>,
    /// Body index by name.
    bodies: HashMap<String, usize>,
    skin_rows: usize,
    fe_rows: usize,
}

#[derive(Deserialize)]
struct FrameTransforms {
    transforms: Vec<FrameTransform>,
}

#[derive(Deserialize)]
struct FrameTransform {
    child_frame_id: String,
    translation: Xyz,
    rotation: Xyzw,
}

#[derive(Deserialize)]
struct Xyz {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Deserialize)]
struct Xyzw {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

/// A raw channel's declared row count, checked against what the model needs.
fn raw_rows(
    path: &str,
    channel: &mcap::Channel<'_>,
    expected: usize,
    what: &str,
) -> Result<usize, ExportError> {
    let bad =
        |detail: String| ExportError::Mismatch(format!("{path}: {}: {detail}", channel.topic));
    if channel.message_encoding != RAW_ENCODING {
        return Err(bad(format!(
            "message encoding {:?}, expected {RAW_ENCODING}",
            channel.message_encoding
        )));
    }
    let field = |k: &str| {
        channel
            .metadata
            .get(k)
            .and_then(|v| v.parse::<usize>().ok())
    };
    let (Some(rows), Some(3)) = (field("rows"), field("columns")) else {
        return Err(bad(
            "the channel metadata does not declare rows of 3 columns".into(),
        ));
    };
    if rows != expected {
        return Err(bad(format!(
            "{rows} rows recorded, but the model has {expected} {what}: the model is not the one \
             this trajectory was simulated with"
        )));
    }
    Ok(rows)
}

fn decode_rows(
    path: &str,
    topic: &str,
    t: u64,
    data: &[u8],
    rows: usize,
) -> Result<Vec<[f64; 3]>, ExportError> {
    if data.len() != rows * 24 {
        return Err(ExportError::Input(format!(
            "{path}: {topic} at t = {} s: {} bytes, expected {} ({rows} rows of 3 doubles)",
            t as f64 * 1e-9,
            data.len(),
            rows * 24
        )));
    }
    Ok(data
        .chunks_exact(24)
        .map(|r| {
            let v = |i: usize| {
                let mut b = [0u8; 8];
                b.copy_from_slice(&r[8 * i..8 * i + 8]);
                f64::from_le_bytes(b)
            };
            [v(0), v(1), v(2)]
        })
        .collect())
}

impl Trajectory {
    /// Reads `path` and checks it against `model`: the raw channels' row counts, every body
    /// named in `/tf`, every frame complete, and the first recorded skin at the model's rest
    /// skin (within [`REST_TOLERANCE`]).
    pub fn read(path: &Path, model: &Model) -> Result<Trajectory, ExportError> {
        let name = path.display().to_string();
        let bytes = std::fs::read(path)
            .map_err(|e| ExportError::Input(format!("{name}: cannot read the trajectory: {e}")))?;
        let stream = mcap::MessageStream::new(&bytes)
            .map_err(|e| ExportError::Input(format!("{name}: not an MCAP file ({e})")))?;
        let skin_rows = model.skin.vertices.len();
        let fe_rows: usize = model.fe_bodies.iter().map(|f| f.nodes.len()).sum();
        let mut t = Trajectory {
            path: name.clone(),
            times: Vec::new(),
            tf: BTreeMap::new(),
            skin: BTreeMap::new(),
            lbs: None,
            fe: BTreeMap::new(),
            bodies: model
                .bodies
                .iter()
                .enumerate()
                .map(|(i, b)| (b.name.clone(), i))
                .collect(),
            skin_rows,
            fe_rows,
        };
        let mut checked: Vec<u16> = Vec::new();
        for m in stream {
            let m = m.map_err(|e| {
                ExportError::Input(format!("{name}: truncated or corrupt MCAP file ({e})"))
            })?;
            let topic = m.channel.topic.as_str();
            if ![TF, SKIN, LBS_SKIN, FE_NODES].contains(&topic) {
                continue;
            }
            if !checked.contains(&m.channel.id) {
                match topic {
                    SKIN | LBS_SKIN => {
                        raw_rows(&name, &m.channel, skin_rows, "skin vertices")?;
                    }
                    FE_NODES => {
                        raw_rows(&name, &m.channel, fe_rows, "FE nodes")?;
                    }
                    _ => {}
                }
                checked.push(m.channel.id);
            }
            let map = match topic {
                TF => &mut t.tf,
                SKIN => &mut t.skin,
                FE_NODES => &mut t.fe,
                _ => t.lbs.get_or_insert_with(BTreeMap::new),
            };
            map.insert(m.log_time, m.data.into_owned());
        }
        t.times = t.skin.keys().copied().collect();
        if t.times.is_empty() {
            return Err(ExportError::Input(format!(
                "{name}: no {SKIN} messages: not a nape-sim trajectory"
            )));
        }
        for &time in &t.times {
            let missing = [(TF, &t.tf), (FE_NODES, &t.fe)]
                .into_iter()
                .chain(t.lbs.as_ref().map(|l| (LBS_SKIN, l)))
                .find(|(_, m)| !m.contains_key(&time));
            if let Some((topic, _)) = missing {
                return Err(ExportError::Input(format!(
                    "{name}: the frame at t = {} s has no {topic} message (truncated recording?)",
                    time as f64 * 1e-9
                )));
            }
        }
        let first = t.frame(0)?;
        let far = first
            .skin
            .iter()
            .zip(&model.skin.vertices)
            .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt())
            .fold(0.0, f64::max);
        if far > REST_TOLERANCE {
            return Err(ExportError::Mismatch(format!(
                "{name}: the first recorded skin lies up to {:.3} mm from the model's rest skin: \
                 the model is not the one this trajectory was simulated with",
                far * 1e3
            )));
        }
        Ok(t)
    }

    /// Number of recorded frames.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Whether no frame was recorded (never true for a trajectory [`read`](Self::read) accepted).
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Recorded frame times, s.
    pub fn times(&self) -> Vec<f64> {
        self.times.iter().map(|&t| t as f64 * 1e-9).collect()
    }

    /// Whether the run recorded the LBS skin.
    pub fn has_lbs(&self) -> bool {
        self.lbs.is_some()
    }

    /// Decodes recorded frame `i` (below [`len`](Self::len)).
    pub fn frame(&self, i: usize) -> Result<Frame, ExportError> {
        let time = *self
            .times
            .get(i)
            .ok_or_else(|| ExportError::Input(format!("{}: no recorded frame {i}", self.path)))?;
        fn get(m: &BTreeMap<u64, Vec<u8>>, time: u64) -> &[u8] {
            m.get(&time).map_or(&[], Vec::as_slice)
        }
        let skin = decode_rows(
            &self.path,
            SKIN,
            time,
            get(&self.skin, time),
            self.skin_rows,
        )?;
        let fe_nodes = decode_rows(
            &self.path,
            FE_NODES,
            time,
            get(&self.fe, time),
            self.fe_rows,
        )?;
        let lbs = match &self.lbs {
            Some(m) => Some(decode_rows(
                &self.path,
                LBS_SKIN,
                time,
                get(m, time),
                self.skin_rows,
            )?),
            None => None,
        };
        let at = time as f64 * 1e-9;
        let tf: FrameTransforms = serde_json::from_slice(get(&self.tf, time))
            .map_err(|e| ExportError::Input(format!("{}: {TF} at t = {at} s: {e}", self.path)))?;
        let mut poses: Vec<Option<Pose>> = vec![None; self.bodies.len()];
        for x in tf.transforms {
            let Some(&b) = self.bodies.get(&x.child_frame_id) else {
                return Err(ExportError::Mismatch(format!(
                    "{}: {TF} names body {:?}, which the model does not have: the model is not \
                     the one this trajectory was simulated with",
                    self.path, x.child_frame_id
                )));
            };
            let r = x.rotation;
            poses[b] = Some(Pose {
                translation: [x.translation.x, x.translation.y, x.translation.z],
                rotation: [r.w, r.x, r.y, r.z],
            });
        }
        let poses = poses
            .into_iter()
            .enumerate()
            .map(|(b, p)| {
                p.ok_or_else(|| {
                    let name = self
                        .bodies
                        .iter()
                        .find(|(_, i)| **i == b)
                        .map_or("?", |(n, _)| n.as_str());
                    ExportError::Mismatch(format!(
                        "{}: {TF} at t = {at} s has no pose for body {name:?}",
                        self.path
                    ))
                })
            })
            .collect::<Result<Vec<Pose>, ExportError>>()?;
        Ok(Frame {
            time: at,
            poses,
            skin,
            lbs,
            fe_nodes,
        })
    }

    /// The recording's frame rate: the inverse of the median interval between frames,
    /// rounded to 1e-6 of itself (log times are whole nanoseconds), 1/s (`None` with a
    /// single frame).
    pub fn rate(&self) -> Option<f64> {
        let mut d: Vec<u64> = self.times.windows(2).map(|w| w[1] - w[0]).collect();
        if d.is_empty() {
            return None;
        }
        d.sort_unstable();
        let rate = 1e9 / d[d.len() / 2] as f64;
        let scale = 10f64.powi(6 - rate.log10().floor() as i32);
        Some((rate * scale).round() / scale)
    }
}
