//! The export document: what a trajectory shows, resampled at the output frame rate, in
//! nape's world frame (m, +z up) and independent of the file format written from it.

use nalgebra::Point3;
use nape_format::{Anchor, ElementKind, FeBody, Model, Pose, SpringKind};
use nape_volume::{Cell, CellKind, VolumeMesh};

use crate::trajectory::{Frame, Trajectory};
use crate::{ExportError, Layer};

/// The top-level groups of an export (the glTF scene's top-level node names, docs/export.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Group {
    /// Rigid bodies: one child per body.
    Bones,
    /// FE muscle surfaces: one child per FE body.
    Muscles,
    /// The physics skin.
    Skin,
    /// The linear-blend-skinned skin from the same body poses.
    SkinLbs,
    /// Soft-constraint springs as line segments.
    Springs,
}

impl Group {
    /// Every group, in scene order.
    pub const ALL: [Group; 5] = [
        Group::Bones,
        Group::Muscles,
        Group::Skin,
        Group::SkinLbs,
        Group::Springs,
    ];

    /// The node name.
    pub fn name(self) -> &'static str {
        match self {
            Group::Bones => "bones",
            Group::Muscles => "muscles",
            Group::Skin => "skin",
            Group::SkinLbs => "skin_lbs",
            Group::Springs => "springs",
        }
    }
}

/// A rigid body: its surface in its body frame and its pose in every output frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Bone {
    /// The body's name.
    pub name: String,
    /// Surface vertices, body frame, m.
    pub vertices: Vec<[f64; 3]>,
    /// Surface triangles.
    pub triangles: Vec<[u32; 3]>,
    /// The body frame's pose per output frame, world.
    pub poses: Vec<Pose>,
}

/// How a deforming surface's vertices are joined.
#[derive(Clone, Debug, PartialEq)]
pub enum Primitive {
    /// Triangles, counter-clockwise from outside.
    Triangles(Vec<[u32; 3]>),
    /// Line segments.
    Lines(Vec<[u32; 2]>),
}

impl Primitive {
    /// Index count (3 per triangle, 2 per segment).
    pub fn index_count(&self) -> usize {
        match self {
            Primitive::Triangles(t) => 3 * t.len(),
            Primitive::Lines(l) => 2 * l.len(),
        }
    }

    /// The indices, flat.
    pub fn indices(&self) -> Vec<u32> {
        match self {
            Primitive::Triangles(t) => t.iter().flatten().copied().collect(),
            Primitive::Lines(l) => l.iter().flatten().copied().collect(),
        }
    }
}

/// A surface whose vertices move: the skins, a muscle's boundary, the springs.
#[derive(Clone, Debug, PartialEq)]
pub struct Surface {
    /// Its group.
    pub group: Group,
    /// Its name: the group's name, or the FE body's for a muscle.
    pub name: String,
    /// How its vertices are joined.
    pub primitive: Primitive,
    /// Vertex positions per output frame, world, m.
    pub frames: Vec<Vec<[f64; 3]>>,
}

/// What is exported: the trajectory resampled at `fps`.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    /// The scene's name (the animation's name).
    pub scene: String,
    /// Output frames per second.
    pub fps: f64,
    /// Output frame times `k / fps`, s.
    pub times: Vec<f64>,
    /// The recorded time each output frame was taken from (the recorded frame nearest to
    /// `k / fps` after the first), s.
    pub source_times: Vec<f64>,
    /// The recording's frame rate, 1/s (`None` for a single recorded frame).
    pub recorded_fps: Option<f64>,
    /// The licence notice the model's source data requires (empty if none).
    pub attribution: String,
    /// Rigid bodies (with the bones layer).
    pub bones: Vec<Bone>,
    /// Deforming surfaces, in group order.
    pub surfaces: Vec<Surface>,
}

/// The output frame rate when none is asked for and the recording is at least as fast, 1/s.
pub const DEFAULT_FPS: f64 = 30.0;

/// The output frames: for `k = 0, 1, ...` while `k / fps` lies within the recording, the index
/// of the recorded time nearest to `times[0] + k / fps`.
pub fn select_frames(times: &[f64], fps: f64) -> Vec<usize> {
    let Some((&t0, &t1)) = times.first().zip(times.last()) else {
        return Vec::new();
    };
    let last = ((t1 - t0) * fps + 1e-6).floor() as usize;
    (0..=last)
        .map(|k| {
            let t = t0 + k as f64 / fps;
            let i = times.partition_point(|&x| x < t);
            match (i.checked_sub(1), times.get(i)) {
                (Some(a), Some(&b)) if t - times[a] <= b - t => a,
                (_, Some(_)) => i,
                (Some(a), None) => a,
                (None, None) => 0,
            }
        })
        .collect()
}

fn cell_kind(kind: ElementKind) -> CellKind {
    match kind {
        ElementKind::Tet4 => CellKind::Tet4,
        ElementKind::Hex8 => CellKind::Hex8,
        ElementKind::Wedge6 => CellKind::Wedge6,
    }
}

/// An FE body's boundary as triangles (quads split) over the nodes it uses: (the body's node
/// index of each surface vertex, triangles in surface vertex numbering).
pub fn muscle_surface(body: &FeBody) -> (Vec<u32>, Vec<[u32; 3]>) {
    let mut mesh = VolumeMesh {
        nodes: body.nodes.iter().map(|&p| Point3::from(p)).collect(),
        ..VolumeMesh::default()
    };
    let mut at = 0;
    for &kind in &body.element_kinds {
        let n = kind.nodes();
        mesh.cells.extend(Cell::new(
            cell_kind(kind),
            &body.connectivity[at..at + n],
            0,
            0,
        ));
        at += n;
    }
    let mut map = vec![u32::MAX; body.nodes.len()];
    let mut used = Vec::new();
    let mut local = |n: u32| {
        let m = &mut map[n as usize];
        if *m == u32::MAX {
            *m = used.len() as u32;
            used.push(n);
        }
        *m
    };
    let mut triangles = Vec::new();
    for (face, _) in mesh.boundary_faces() {
        let f: Vec<u32> = face.iter().map(|&n| local(n)).collect();
        triangles.push([f[0], f[1], f[2]]);
        if f.len() == 4 {
            triangles.push([f[0], f[2], f[3]]);
        }
    }
    (used, triangles)
}

/// Where an anchor is in a frame.
fn anchor_position(model: &Model, frame: &Frame, fe_offsets: &[usize], a: &Anchor) -> [f64; 3] {
    match *a {
        Anchor::World { point } => point,
        Anchor::Rigid { body, point } => {
            let p = nape_lbs::isometry(&frame.poses[body as usize]) * Point3::from(point);
            [p.x, p.y, p.z]
        }
        Anchor::FeElement {
            fe_body,
            element,
            weights,
        } => {
            let f = &model.fe_bodies[fe_body as usize];
            let mut start = 0;
            for k in &f.element_kinds[..element as usize] {
                start += k.nodes();
            }
            let n = f.element_kinds[element as usize].nodes();
            let mut x = [0.0; 3];
            for (w, &node) in weights.iter().zip(&f.connectivity[start..start + n]) {
                let p = frame.fe_nodes[fe_offsets[fe_body as usize] + node as usize];
                (0..3).for_each(|k| x[k] += w * p[k]);
            }
            x
        }
        Anchor::FeNode { fe_body, node } => {
            frame.fe_nodes[fe_offsets[fe_body as usize] + node as usize]
        }
        Anchor::SkinVertex { vertex } => frame.skin[vertex as usize],
    }
}

impl Motion {
    /// Builds the export of `layers` from a trajectory of `model` at `fps` output frames per
    /// second (`None`: the recording's rate, at most 30). The skin layer brings the LBS skin:
    /// recorded by the run, or skinned here by `nape-lbs` from the recorded poses.
    pub fn build(
        model: &Model,
        trajectory: &Trajectory,
        fps: Option<f64>,
        layers: &[Layer],
    ) -> Result<Motion, ExportError> {
        let recorded = trajectory.times();
        let rate = trajectory.rate();
        let fps = match (fps, rate) {
            (None, _) => rate.unwrap_or(DEFAULT_FPS).min(DEFAULT_FPS),
            (Some(f), _) if !(f.is_finite() && f > 0.0) => {
                return Err(ExportError::Usage(format!(
                    "--fps {f}: must be a positive number of frames per second"
                )));
            }
            (Some(f), Some(rate)) if f > rate * (1.0 + 1e-6) => {
                return Err(ExportError::Input(format!(
                    "--fps {f}: the trajectory was recorded at {rate:.3} frames per second; \
                     ask for at most that"
                )));
            }
            (Some(f), _) => f,
        };
        let picks = select_frames(&recorded, fps);
        let frames = picks
            .iter()
            .map(|&i| trajectory.frame(i))
            .collect::<Result<Vec<Frame>, ExportError>>()?;
        let has = |l: Layer| layers.contains(&l);
        let mut bones = Vec::new();
        if has(Layer::Bones) {
            for (b, body) in model.bodies.iter().enumerate() {
                bones.push(Bone {
                    name: body.name.clone(),
                    vertices: body.surface_vertices.clone(),
                    triangles: body.surface_triangles.clone(),
                    poses: frames.iter().map(|f| f.poses[b]).collect(),
                });
            }
        }
        let mut surfaces = Vec::new();
        if has(Layer::Muscles) {
            let mut offset = 0;
            for body in &model.fe_bodies {
                let (used, triangles) = muscle_surface(body);
                surfaces.push(Surface {
                    group: Group::Muscles,
                    name: body.name.clone(),
                    primitive: Primitive::Triangles(triangles),
                    frames: frames
                        .iter()
                        .map(|f| {
                            used.iter()
                                .map(|&n| f.fe_nodes[offset + n as usize])
                                .collect()
                        })
                        .collect(),
                });
                offset += body.nodes.len();
            }
        }
        if has(Layer::Skin) {
            let triangles = Primitive::Triangles(model.skin.triangles.clone());
            surfaces.push(Surface {
                group: Group::Skin,
                name: Group::Skin.name().into(),
                primitive: triangles.clone(),
                frames: frames.iter().map(|f| f.skin.clone()).collect(),
            });
            let lbs = if trajectory.has_lbs() {
                frames
                    .iter()
                    .map(|f| f.lbs.clone().unwrap_or_default())
                    .collect()
            } else {
                let w = nape_lbs::Weights::compute(model, nape_lbs::LbsOptions::default())
                    .map_err(|e| ExportError::Input(format!("LBS weights of the model: {e}")))?;
                frames
                    .iter()
                    .map(|f| {
                        let mut x = Vec::new();
                        w.skin(&f.poses, &mut x);
                        x
                    })
                    .collect()
            };
            surfaces.push(Surface {
                group: Group::SkinLbs,
                name: Group::SkinLbs.name().into(),
                primitive: triangles,
                frames: lbs,
            });
        }
        if has(Layer::Springs) {
            let mut fe_offsets = vec![0];
            for f in &model.fe_bodies {
                fe_offsets.push(fe_offsets[fe_offsets.len() - 1] + f.nodes.len());
            }
            let springs: Vec<[u32; 2]> = (0..model.springs.len())
                .filter(|&s| model.springs.kind[s] == SpringKind::Constraint)
                .map(|s| model.springs.anchors[s])
                .collect();
            let lines = (0..springs.len() as u32)
                .map(|i| [2 * i, 2 * i + 1])
                .collect();
            surfaces.push(Surface {
                group: Group::Springs,
                name: Group::Springs.name().into(),
                primitive: Primitive::Lines(lines),
                frames: frames
                    .iter()
                    .map(|f| {
                        springs
                            .iter()
                            .flatten()
                            .map(|&a| {
                                anchor_position(model, f, &fe_offsets, &model.anchors[a as usize])
                            })
                            .collect()
                    })
                    .collect(),
            });
        }
        Ok(Motion {
            scene: model
                .scene
                .as_ref()
                .map_or_else(|| "motion".to_string(), |s| s.name.clone()),
            fps,
            times: (0..frames.len()).map(|k| k as f64 / fps).collect(),
            source_times: frames.iter().map(|f| f.time).collect(),
            recorded_fps: rate,
            attribution: model.provenance.attribution.clone(),
            bones,
            surfaces,
        })
    }

    /// Largest distance between an output frame's time and the recorded time it was taken
    /// from, s (0 when `fps` divides the recording's rate).
    pub fn max_time_offset(&self) -> f64 {
        let t0 = self.source_times.first().copied().unwrap_or(0.0);
        self.times
            .iter()
            .zip(&self.source_times)
            .map(|(t, s)| (s - t0 - t).abs())
            .fold(0.0, f64::max)
    }
}
