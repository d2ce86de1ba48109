//! The glTF 2.0 binary (`.glb`) writer: the layout docs/export.md defines (the viewer's
//! contract), built with `gltf-json` and packed by `gltf`'s GLB writer.
//!
//! - Axes: glTF's +Y is up and +Z the asset's front; nape's world has +z up, +y posterior and
//!   +x the subject's left, so a nape point `(x, y, z)` is the glTF point `(x, z, −y)` (a
//!   rotation by −90° about x; handedness kept) and a rotation quaternion's vector part maps
//!   the same way. Units stay metres; nothing is recentred.
//! - One buffer (the GLB's BIN chunk), float32 positions, u32 indices, no normals (viewers
//!   shade flat: three.js does when a mesh has none).
//! - Top-level nodes `bones` (one child per rigid body, its surface in its body frame, posed
//!   by translation and rotation channels), `muscles` (one child per FE body, its boundary),
//!   `skin`, `skin_lbs`, `springs` (lines). A deforming mesh's base is output frame 0, and
//!   morph target `k` holds frame `k` minus the base; one animation, named after the scene,
//!   moves every node, its weights making target `k` 1 at time `k / fps` (linear in between).

use std::collections::BTreeMap;

use gltf::json;
use gltf::json::validation::{Checked, USize64};
use json::accessor::{ComponentType, GenericComponentType, Type};
use json::animation::{Interpolation, Property};
use json::buffer::Target;
use json::mesh::{Mode, MorphTarget, Semantic};

use crate::ExportError;
use crate::motion::{Group, Motion, Primitive};

/// A nape world point as a glTF point (see the module documentation).
pub fn to_gltf(p: [f64; 3]) -> [f64; 3] {
    [p[0], p[2], -p[1]]
}

/// A nape `[w, x, y, z]` rotation as a glTF `[x, y, z, w]` one (see the module documentation).
pub fn rotation_to_gltf(q: [f64; 4]) -> [f64; 4] {
    let [w, x, y, z] = q;
    [x, z, -y, w]
}

/// RGBA colours of the groups (linear, alpha blending where below 1).
fn colour(group: Group) -> [f32; 4] {
    match group {
        Group::Bones => [0.93, 0.92, 0.85, 1.0],
        Group::Muscles => [0.75, 0.2, 0.2, 1.0],
        Group::Skin => [0.93, 0.76, 0.65, 0.6],
        Group::SkinLbs => [0.35, 0.55, 0.95, 0.5],
        Group::Springs => [0.2, 0.75, 0.3, 1.0],
    }
}

/// What a written file holds: its size and how it splits by layer.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct GlbSize {
    /// Bytes of the whole file.
    pub file_bytes: u64,
    /// Bytes of the JSON chunk.
    pub json_bytes: u64,
    /// Binary bytes per group (`bones`, `muscles`, `skin`, ...) and `animation` (the shared
    /// key times and morph weights).
    pub bin_bytes: BTreeMap<String, u64>,
}

struct Builder {
    root: json::Root,
    bin: Vec<u8>,
    sizes: BTreeMap<String, u64>,
}

/// Component-wise bounds of rows.
fn bounds<const N: usize>(rows: &[[f32; N]]) -> (Vec<f32>, Vec<f32>) {
    let mut lo = vec![f32::INFINITY; N];
    let mut hi = vec![f32::NEG_INFINITY; N];
    for r in rows {
        for k in 0..N {
            lo[k] = lo[k].min(r[k]);
            hi[k] = hi[k].max(r[k]);
        }
    }
    (lo, hi)
}

fn json_numbers(v: &[f32]) -> json::Value {
    json::Value::from(v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>())
}

impl Builder {
    /// A buffer view over `bytes`, appended to the one buffer (4-byte aligned).
    fn view(
        &mut self,
        bytes: &[u8],
        target: Option<Target>,
        group: &str,
    ) -> json::Index<json::buffer::View> {
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        *self.sizes.entry(group.to_string()).or_default() += (self.bin.len() - offset) as u64;
        self.root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64(bytes.len() as u64),
            byte_offset: Some(USize64(offset as u64)),
            byte_stride: None,
            name: None,
            target: target.map(Checked::Valid),
            extensions: None,
            extras: Default::default(),
        })
    }

    /// A float accessor over rows of N components, with bounds when `with_bounds`.
    fn floats<const N: usize>(
        &mut self,
        rows: &[[f32; N]],
        target: Option<Target>,
        group: &str,
        with_bounds: bool,
    ) -> json::Index<json::Accessor> {
        let bytes: Vec<u8> = rows
            .iter()
            .flatten()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let view = self.view(&bytes, target, group);
        let (min, max) = if with_bounds && !rows.is_empty() {
            let (lo, hi) = bounds(rows);
            (Some(json_numbers(&lo)), Some(json_numbers(&hi)))
        } else {
            (None, None)
        };
        let type_ = match N {
            1 => Type::Scalar,
            3 => Type::Vec3,
            _ => Type::Vec4,
        };
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64(rows.len() as u64),
            component_type: Checked::Valid(GenericComponentType(ComponentType::F32)),
            extensions: None,
            extras: Default::default(),
            type_: Checked::Valid(type_),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    /// An index accessor.
    fn indices(&mut self, indices: &[u32], group: &str) -> json::Index<json::Accessor> {
        let bytes: Vec<u8> = indices.iter().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.view(&bytes, Some(Target::ElementArrayBuffer), group);
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64(indices.len() as u64),
            component_type: Checked::Valid(GenericComponentType(ComponentType::U32)),
            extensions: None,
            extras: Default::default(),
            type_: Checked::Valid(Type::Scalar),
            min: None,
            max: None,
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    fn material(&mut self, group: Group) -> json::Index<json::Material> {
        let c = colour(group);
        self.root.push(json::Material {
            name: Some(group.name().to_string()),
            alpha_mode: Checked::Valid(if c[3] < 1.0 {
                json::material::AlphaMode::Blend
            } else {
                json::material::AlphaMode::Opaque
            }),
            double_sided: true,
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                base_color_factor: json::material::PbrBaseColorFactor(c),
                metallic_factor: json::material::StrengthFactor(0.0),
                roughness_factor: json::material::StrengthFactor(0.8),
                ..Default::default()
            },
            ..Default::default()
        })
    }

    /// A mesh of one primitive; `targets` morph targets when given.
    fn mesh(
        &mut self,
        name: &str,
        position: json::Index<json::Accessor>,
        indices: json::Index<json::Accessor>,
        mode: Mode,
        material: json::Index<json::Material>,
        targets: Option<Vec<MorphTarget>>,
    ) -> json::Index<json::Mesh> {
        let weights = targets.as_ref().map(|t| {
            let mut w = vec![0.0; t.len()];
            w[0] = 1.0;
            w
        });
        let primitive = json::mesh::Primitive {
            attributes: BTreeMap::from([(Checked::Valid(Semantic::Positions), position)]),
            extensions: None,
            extras: Default::default(),
            indices: Some(indices),
            material: Some(material),
            mode: Checked::Valid(mode),
            targets,
        };
        self.root.push(json::Mesh {
            extensions: None,
            extras: Default::default(),
            name: Some(name.to_string()),
            primitives: vec![primitive],
            weights,
        })
    }

    fn node(&mut self, name: &str) -> json::Index<json::Node> {
        self.root.push(json::Node {
            name: Some(name.to_string()),
            ..Default::default()
        })
    }
}

/// A linear sampler from the key times `input` to `output`; its index.
fn sampler(
    samplers: &mut Vec<json::animation::Sampler>,
    input: json::Index<json::Accessor>,
    output: json::Index<json::Accessor>,
) -> usize {
    samplers.push(json::animation::Sampler {
        extensions: None,
        extras: Default::default(),
        input,
        interpolation: Checked::Valid(Interpolation::Linear),
        output,
    });
    samplers.len() - 1
}

/// A channel animating `path` of `node` by sampler `sampler`.
fn channel(
    channels: &mut Vec<json::animation::Channel>,
    sampler: usize,
    node: json::Index<json::Node>,
    path: Property,
) {
    channels.push(json::animation::Channel {
        sampler: json::Index::new(sampler as u32),
        target: json::animation::Target {
            extensions: None,
            extras: Default::default(),
            node,
            path: Checked::Valid(path),
        },
        extensions: None,
        extras: Default::default(),
    });
}

fn f32x3(p: [f64; 3]) -> [f32; 3] {
    [p[0] as f32, p[1] as f32, p[2] as f32]
}

/// Writes `motion` as a GLB file's bytes, with the size of each part.
pub fn write_glb(motion: &Motion) -> Result<(Vec<u8>, GlbSize), ExportError> {
    let n = motion.times.len();
    if n == 0 {
        return Err(ExportError::Input(
            "the trajectory has no frame to export".into(),
        ));
    }
    let mut b = Builder {
        root: json::Root {
            asset: json::Asset {
                generator: Some(concat!("nape-export ", env!("CARGO_PKG_VERSION")).into()),
                copyright: (!motion.attribution.is_empty()).then(|| motion.attribution.clone()),
                ..Default::default()
            },
            ..Default::default()
        },
        bin: Vec::new(),
        sizes: BTreeMap::new(),
    };
    let times: Vec<[f32; 1]> = motion.times.iter().map(|&t| [t as f32]).collect();
    let input = b.floats(&times, None, "animation", true);
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    let mut top = Vec::new();

    if !motion.bones.is_empty() {
        let material = b.material(Group::Bones);
        let mut children = Vec::new();
        for bone in &motion.bones {
            let node = b.node(&bone.name);
            if !bone.triangles.is_empty() {
                let v: Vec<[f32; 3]> = bone.vertices.iter().map(|&p| f32x3(to_gltf(p))).collect();
                let pos = b.floats(&v, Some(Target::ArrayBuffer), "bones", true);
                let idx = b.indices(
                    &bone.triangles.iter().flatten().copied().collect::<Vec<_>>(),
                    "bones",
                );
                let mesh = b.mesh(&bone.name, pos, idx, Mode::Triangles, material, None);
                b.root.nodes[node.value()].mesh = Some(mesh);
            }
            let t: Vec<[f32; 3]> = bone
                .poses
                .iter()
                .map(|p| f32x3(to_gltf(p.translation)))
                .collect();
            let mut r: Vec<[f32; 4]> = Vec::with_capacity(n);
            for p in &bone.poses {
                let q = rotation_to_gltf(p.rotation);
                let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
                let mut q = q.map(|x| (x / norm) as f32);
                // keep neighbouring keys in the same hemisphere so slerp takes the short way
                if r.last()
                    .is_some_and(|l| l.iter().zip(&q).map(|(a, b)| a * b).sum::<f32>() < 0.0)
                {
                    q = q.map(|x| -x);
                }
                r.push(q);
            }
            let node_data = &mut b.root.nodes[node.value()];
            node_data.translation = Some(t[0]);
            node_data.rotation = Some(json::scene::UnitQuaternion(r[0]));
            let t_out = b.floats(&t, None, "bones", false);
            let r_out = b.floats(&r, None, "bones", false);
            let st = sampler(&mut samplers, input, t_out);
            channel(&mut channels, st, node, Property::Translation);
            let sr = sampler(&mut samplers, input, r_out);
            channel(&mut channels, sr, node, Property::Rotation);
            children.push(node);
        }
        let group = b.node(Group::Bones.name());
        b.root.nodes[group.value()].children = Some(children);
        top.push(group);
    }

    // the morph weights: key k sets target k to 1, every other to 0
    let mut weights: Vec<[f32; 1]> = vec![[0.0]; n * n];
    for k in 0..n {
        weights[k * n + k] = [1.0];
    }
    let mut weights_sampler: Option<usize> = None;
    let mut muscles = Vec::new();
    for group in Group::ALL {
        let surfaces: Vec<_> = motion
            .surfaces
            .iter()
            .filter(|s| s.group == group)
            .collect();
        if surfaces.is_empty() {
            continue;
        }
        let material = b.material(group);
        for s in surfaces {
            let base: Vec<[f32; 3]> = s.frames[0].iter().map(|&p| f32x3(to_gltf(p))).collect();
            let pos = b.floats(&base, Some(Target::ArrayBuffer), group.name(), true);
            let idx = b.indices(&s.primitive.indices(), group.name());
            let targets = s
                .frames
                .iter()
                .map(|f| {
                    let d: Vec<[f32; 3]> = f
                        .iter()
                        .zip(&base)
                        .map(|(&p, b0)| {
                            let p = f32x3(to_gltf(p));
                            [p[0] - b0[0], p[1] - b0[1], p[2] - b0[2]]
                        })
                        .collect();
                    MorphTarget {
                        positions: Some(b.floats(
                            &d,
                            Some(Target::ArrayBuffer),
                            group.name(),
                            true,
                        )),
                        normals: None,
                        tangents: None,
                    }
                })
                .collect();
            let mode = match s.primitive {
                Primitive::Triangles(_) => Mode::Triangles,
                Primitive::Lines(_) => Mode::Lines,
            };
            let mesh = b.mesh(&s.name, pos, idx, mode, material, Some(targets));
            let node = b.node(&s.name);
            b.root.nodes[node.value()].mesh = Some(mesh);
            let at = match weights_sampler {
                Some(at) => at,
                None => {
                    let w = b.floats(&weights, None, "animation", false);
                    let at = sampler(&mut samplers, input, w);
                    weights_sampler = Some(at);
                    at
                }
            };
            channel(&mut channels, at, node, Property::MorphTargetWeights);
            if group == Group::Muscles {
                muscles.push(node);
            } else {
                top.push(node);
            }
        }
        if group == Group::Muscles {
            let node = b.node(Group::Muscles.name());
            b.root.nodes[node.value()].children = Some(std::mem::take(&mut muscles));
            top.push(node);
        }
    }
    b.root.push(json::Animation {
        extensions: None,
        extras: Default::default(),
        channels,
        name: Some(motion.scene.clone()),
        samplers,
    });
    let scene = b.root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: Some(motion.scene.clone()),
        nodes: top,
    });
    b.root.scene = Some(scene);
    b.root.push(json::Buffer {
        byte_length: USize64(b.bin.len() as u64),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    let json_bytes = b
        .root
        .to_vec()
        .map_err(|e| ExportError::Input(format!("encoding the glTF document: {e}")))?;
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0,
        },
        json: std::borrow::Cow::Owned(json_bytes),
        bin: Some(std::borrow::Cow::Owned(b.bin)),
    };
    let bytes = glb
        .to_vec()
        .map_err(|e| ExportError::Input(format!("encoding the GLB container: {e}")))?;
    if u32::try_from(bytes.len()).is_err() {
        return Err(ExportError::Input(format!(
            "the GLB would be {} bytes, above glTF's 4 GiB limit: export fewer layers or frames",
            bytes.len()
        )));
    }
    let size = GlbSize {
        file_bytes: bytes.len() as u64,
        json_bytes: glb.json.len() as u64,
        bin_bytes: b.sizes,
    };
    Ok((bytes, size))
}
