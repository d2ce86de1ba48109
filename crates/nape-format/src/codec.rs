//! The container: safetensors layout, our JSON document under `__metadata__`, the digest,
//! the writer and the validating reader.

use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::ops::Range;
use std::path::Path;

use safetensors::tensor::{Dtype, TensorInfo, View};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::FormatError;
use crate::model::{
    ActivationTrack, Actuator, Anchor, BindingKind, Body, ElementKind, FeBody, InputFile, Joint,
    JointKind, JointTrack, MAX_ELEMENT_NODES, Material, Model, Motion, Pose, Provenance, Scene,
    Skin, SkinBinding, SpringKind, Springs,
};

/// The format name stored in every file.
pub const FORMAT_NAME: &str = "nape-model";
/// Major version: a reader refuses files with another major version.
pub const VERSION_MAJOR: u32 = 1;
/// Minor version: additive changes; a reader accepts newer minors and ignores what it does
/// not know.
pub const VERSION_MINOR: u32 = 2;
/// The only key of the safetensors `__metadata__` map; its value is the JSON document.
pub const METADATA_KEY: &str = "nape";
/// Largest header (JSON) length the reader accepts, bytes.
pub const MAX_HEADER_LEN: u64 = 64 * 1024 * 1024;
/// The document starts with exactly this, then the 64 hex digits of the digest.
const DIGEST_PREFIX: &str = "{\"content_sha256\":\"";
/// Domain separation string hashed first.
const DIGEST_DOMAIN: &[u8] = b"nape-model digest v1\n";

/// Format version `major.minor`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct FormatVersion {
    /// Incompatible changes.
    pub major: u32,
    /// Additive changes.
    pub minor: u32,
}

impl std::fmt::Display for FormatVersion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}.{}", self.major, self.minor)
    }
}

/// The version this crate writes.
pub const CURRENT_VERSION: FormatVersion = FormatVersion {
    major: VERSION_MAJOR,
    minor: VERSION_MINOR,
};

/// Units of every quantity in the file (always SI; stored so that the file says so).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Units {
    /// `m`.
    pub length: String,
    /// `kg`.
    pub mass: String,
    /// `s`.
    pub time: String,
    /// `N`.
    pub force: String,
    /// `rad`.
    pub angle: String,
}

impl Units {
    /// The only units the format uses.
    pub fn si() -> Self {
        Units {
            length: "m".into(),
            mass: "kg".into(),
            time: "s".into(),
            force: "N".into(),
            angle: "rad".into(),
        }
    }
}

/// Conventions, stored so that the file is self-describing; fixed for a major version.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Conventions {
    /// Quaternion component order, `wxyz`.
    pub quaternion: String,
    /// Inertia layout, `xx yy zz xy xz yz`.
    pub inertia: String,
    /// Element node order, `vtk`.
    pub element_nodes: String,
    /// Ball joint angles, `xyz-intrinsic`.
    pub ball_angles: String,
}

impl Conventions {
    /// The conventions of format version 1.
    pub fn v1() -> Self {
        Conventions {
            quaternion: "wxyz".into(),
            inertia: "xx yy zz xy xz yz".into(),
            element_nodes: "vtk".into(),
            ball_angles: "xyz-intrinsic".into(),
        }
    }
}

/// What a file says about itself (everything in the manifest that is not part of [`Model`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Manifest {
    /// Always [`FORMAT_NAME`].
    pub format: String,
    /// The file's format version.
    pub version: FormatVersion,
    /// Always SI.
    pub units: Units,
    /// Always [`Conventions::v1`] for major version 1.
    pub conventions: Conventions,
    /// The content digest stored in the file (64 lowercase hex digits): verified by [`read`]
    /// and [`read_with`] unless told otherwise, reported by [`read_unchecked`].
    pub content_sha256: String,
    /// Bytes of the safetensors header (JSON, padded).
    pub header_len: u64,
}

#[derive(Serialize, Deserialize)]
struct ProvenanceDoc {
    tool: String,
    tool_version: String,
    pipeline_sha256: String,
    inputs: Vec<InputDoc>,
    /// 1.1: absent when empty, so files without one are unchanged.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    attribution: String,
}

#[derive(Serialize, Deserialize)]
struct InputDoc {
    path: String,
    sha256: String,
}

#[derive(Serialize, Deserialize)]
struct BodyDoc {
    name: String,
    role: String,
}

#[derive(Serialize, Deserialize)]
struct NameDoc {
    name: String,
}

/// The JSON document; `content_sha256` must stay the first field (see the digest).
#[derive(Serialize, Deserialize)]
struct Document {
    content_sha256: String,
    format: String,
    format_version: FormatVersion,
    units: Units,
    conventions: Conventions,
    provenance: ProvenanceDoc,
    bodies: Vec<BodyDoc>,
    joints: Vec<NameDoc>,
    actuators: Vec<NameDoc>,
    fe_bodies: Vec<NameDoc>,
    scene: Option<NameDoc>,
}

#[derive(Deserialize)]
struct Probe {
    format: String,
    format_version: FormatVersion,
}

fn dtype_name(d: Dtype) -> &'static str {
    match d {
        Dtype::F64 => "F64",
        Dtype::U32 => "U32",
        Dtype::U8 => "U8",
        _ => "other",
    }
}

/// SHA-256 over the document (digest digits zeroed) and every tensor in name order.
fn content_digest<'a>(
    document_zeroed: &str,
    tensors: impl Iterator<Item = (&'a str, Dtype, &'a [usize], &'a [u8])>,
) -> String {
    let mut h = Sha256::new();
    let len = |h: &mut Sha256, n: usize| h.update((n as u64).to_le_bytes());
    h.update(DIGEST_DOMAIN);
    len(&mut h, document_zeroed.len());
    h.update(document_zeroed.as_bytes());
    for (name, dtype, shape, data) in tensors {
        len(&mut h, name.len());
        h.update(name.as_bytes());
        let d = dtype_name(dtype);
        len(&mut h, d.len());
        h.update(d.as_bytes());
        len(&mut h, shape.len());
        for &s in shape {
            len(&mut h, s);
        }
        len(&mut h, data.len());
        h.update(data);
    }
    let out = h.finalize();
    let mut hex = String::with_capacity(64);
    for b in out.iter() {
        hex.push_str(&format!("{b:02x}"));
    }
    hex
}

const ZERO_DIGEST: &str = "0000000000000000000000000000000000000000000000000000000000000000";

// ---------------------------------------------------------------------------------------
// Writer

struct Buf {
    dtype: Dtype,
    shape: Vec<usize>,
    data: Vec<u8>,
}

impl View for &Buf {
    fn dtype(&self) -> Dtype {
        self.dtype
    }
    fn shape(&self) -> &[usize] {
        &self.shape
    }
    fn data(&self) -> Cow<'_, [u8]> {
        Cow::Borrowed(&self.data)
    }
    fn data_len(&self) -> usize {
        self.data.len()
    }
}

#[derive(Default)]
struct Out {
    tensors: BTreeMap<String, Buf>,
}

fn to_u32(field: &str, n: usize) -> Result<u32, FormatError> {
    u32::try_from(n).map_err(|_| FormatError::invalid(field, format!("{n} does not fit a u32")))
}

impl Out {
    fn f64(&mut self, name: &str, shape: Vec<usize>, values: impl IntoIterator<Item = f64>) {
        let mut data = Vec::with_capacity(shape.iter().product::<usize>() * 8);
        for v in values {
            data.extend_from_slice(&v.to_le_bytes());
        }
        self.tensors.insert(
            name.to_string(),
            Buf {
                dtype: Dtype::F64,
                shape,
                data,
            },
        );
    }
    fn u32(&mut self, name: &str, shape: Vec<usize>, values: impl IntoIterator<Item = u32>) {
        let mut data = Vec::with_capacity(shape.iter().product::<usize>() * 4);
        for v in values {
            data.extend_from_slice(&v.to_le_bytes());
        }
        self.tensors.insert(
            name.to_string(),
            Buf {
                dtype: Dtype::U32,
                shape,
                data,
            },
        );
    }
    fn u8(&mut self, name: &str, values: Vec<u8>) {
        self.tensors.insert(
            name.to_string(),
            Buf {
                dtype: Dtype::U8,
                shape: vec![values.len()],
                data: values,
            },
        );
    }
    /// Offsets (prefix sums of `lens`, starting at 0) as a u32 tensor.
    fn offsets(
        &mut self,
        name: &str,
        lens: impl Iterator<Item = usize>,
    ) -> Result<(), FormatError> {
        let mut out = vec![0u32];
        let mut at = 0usize;
        for n in lens {
            at = at
                .checked_add(n)
                .ok_or_else(|| FormatError::invalid(name, "offset overflow"))?;
            out.push(to_u32(name, at)?);
        }
        let len = out.len();
        self.u32(name, vec![len], out);
        Ok(())
    }
}

fn flat<const N: usize>(rows: &[[f64; N]]) -> impl Iterator<Item = f64> + '_ {
    rows.iter().flat_map(|r| r.iter().copied())
}

fn flat_u32<const N: usize>(rows: &[[u32; N]]) -> impl Iterator<Item = u32> + '_ {
    rows.iter().flat_map(|r| r.iter().copied())
}

fn encode_tensors(model: &Model) -> Result<Out, FormatError> {
    let mut o = Out::default();
    let b = &model.bodies;
    let nb = b.len();
    o.u8("bodies.motion", b.iter().map(|x| x.motion.tag()).collect());
    o.f64("bodies.mass", vec![nb], b.iter().map(|x| x.mass));
    o.f64("bodies.com", vec![nb, 3], b.iter().flat_map(|x| x.com));
    o.f64(
        "bodies.inertia",
        vec![nb, 6],
        b.iter().flat_map(|x| x.inertia),
    );
    o.f64(
        "bodies.rest_translation",
        vec![nb, 3],
        b.iter().flat_map(|x| x.rest_pose.translation),
    );
    o.f64(
        "bodies.rest_rotation",
        vec![nb, 4],
        b.iter().flat_map(|x| x.rest_pose.rotation),
    );
    o.offsets(
        "bodies.surface_vertex_offsets",
        b.iter().map(|x| x.surface_vertices.len()),
    )?;
    let nv: usize = b.iter().map(|x| x.surface_vertices.len()).sum();
    o.f64(
        "bodies.surface_vertices",
        vec![nv, 3],
        b.iter().flat_map(|x| flat(&x.surface_vertices)),
    );
    o.offsets(
        "bodies.surface_triangle_offsets",
        b.iter().map(|x| x.surface_triangles.len()),
    )?;
    let nt: usize = b.iter().map(|x| x.surface_triangles.len()).sum();
    o.u32(
        "bodies.surface_triangles",
        vec![nt, 3],
        b.iter().flat_map(|x| flat_u32(&x.surface_triangles)),
    );

    let j = &model.joints;
    let nj = j.len();
    o.u8("joints.kind", j.iter().map(|x| x.kind.tag()).collect());
    o.u32(
        "joints.bodies",
        vec![nj, 2],
        j.iter().flat_map(|x| [x.parent, x.child]),
    );
    o.f64(
        "joints.axis",
        vec![nj, 3],
        j.iter().flat_map(|x| match x.kind {
            JointKind::Ball => [0.0; 3],
            JointKind::Revolute { axis } => axis,
        }),
    );
    o.f64(
        "joints.parent_translation",
        vec![nj, 3],
        j.iter().flat_map(|x| x.parent_frame.translation),
    );
    o.f64(
        "joints.parent_rotation",
        vec![nj, 4],
        j.iter().flat_map(|x| x.parent_frame.rotation),
    );
    o.f64(
        "joints.child_translation",
        vec![nj, 3],
        j.iter().flat_map(|x| x.child_frame.translation),
    );
    o.f64(
        "joints.child_rotation",
        vec![nj, 4],
        j.iter().flat_map(|x| x.child_frame.rotation),
    );
    o.f64(
        "joints.limits",
        vec![nj, 3, 2],
        j.iter()
            .flat_map(|x| x.limits.iter().flat_map(|r| *r).collect::<Vec<_>>()),
    );
    if !model.head_shares.is_empty() {
        o.f64(
            "joints.head_share",
            vec![model.head_shares.len(), 3],
            model.head_shares.iter().flatten().copied(),
        );
    }

    let a = &model.actuators;
    let na = a.len();
    o.u32(
        "actuators.anchors",
        vec![na, 2],
        a.iter().flat_map(|x| x.anchors),
    );
    o.f64("actuators.f_o", vec![na], a.iter().map(|x| x.f_o));
    o.f64("actuators.l_o", vec![na], a.iter().map(|x| x.l_o));
    o.f64("actuators.l_max", vec![na], a.iter().map(|x| x.l_max));
    o.f64("actuators.gamma", vec![na], a.iter().map(|x| x.gamma));
    o.f64("actuators.d_m", vec![na], a.iter().map(|x| x.d_m));
    o.f64(
        "actuators.tendon_ratio",
        vec![na],
        a.iter().map(|x| x.tendon_ratio),
    );

    let s = &model.springs;
    let ns = s.len();
    o.u8("springs.kind", s.kind.iter().map(|k| k.tag()).collect());
    o.u32("springs.anchors", vec![ns, 2], flat_u32(&s.anchors));
    o.f64("springs.k", vec![ns], s.k.iter().copied());
    o.f64("springs.d", vec![ns], s.d.iter().copied());
    o.f64(
        "springs.rest_length",
        vec![ns],
        s.rest_length.iter().copied(),
    );

    let an = &model.anchors;
    let nan = an.len();
    o.u8("anchors.kind", an.iter().map(|x| x.tag()).collect());
    o.u32(
        "anchors.index",
        vec![nan, 2],
        an.iter().flat_map(|x| match *x {
            Anchor::World { .. } => [0, 0],
            Anchor::Rigid { body, .. } => [body, 0],
            Anchor::FeElement {
                fe_body, element, ..
            } => [fe_body, element],
            Anchor::FeNode { fe_body, node } => [fe_body, node],
            Anchor::SkinVertex { vertex } => [vertex, 0],
        }),
    );
    o.f64(
        "anchors.point",
        vec![nan, 3],
        an.iter().flat_map(|x| match *x {
            Anchor::World { point } | Anchor::Rigid { point, .. } => point,
            _ => [0.0; 3],
        }),
    );
    o.f64(
        "anchors.weights",
        vec![nan, MAX_ELEMENT_NODES],
        an.iter().flat_map(|x| match *x {
            Anchor::FeElement { weights, .. } => weights,
            _ => [0.0; MAX_ELEMENT_NODES],
        }),
    );

    let f = &model.fe_bodies;
    let nf = f.len();
    o.offsets("fe.body_node_offsets", f.iter().map(|x| x.nodes.len()))?;
    o.offsets(
        "fe.body_element_offsets",
        f.iter().map(|x| x.element_kinds.len()),
    )?;
    let nn: usize = f.iter().map(|x| x.nodes.len()).sum();
    let ne: usize = f.iter().map(|x| x.element_kinds.len()).sum();
    let nc: usize = f.iter().map(|x| x.connectivity.len()).sum();
    o.f64(
        "fe.nodes",
        vec![nn, 3],
        f.iter().flat_map(|x| flat(&x.nodes)),
    );
    o.f64(
        "fe.node_masses",
        vec![nn],
        f.iter().flat_map(|x| x.node_masses.iter().copied()),
    );
    o.u8(
        "fe.element_kind",
        f.iter()
            .flat_map(|x| x.element_kinds.iter().map(|k| k.tag()))
            .collect(),
    );
    o.offsets(
        "fe.connectivity_offsets",
        f.iter()
            .flat_map(|x| x.element_kinds.iter().map(|k| k.nodes())),
    )?;
    o.u32(
        "fe.connectivity",
        vec![nc],
        f.iter().flat_map(|x| x.connectivity.iter().copied()),
    );
    o.f64(
        "fe.rest_volume",
        vec![ne],
        f.iter().flat_map(|x| x.rest_volumes.iter().copied()),
    );
    o.f64(
        "fe.youngs_modulus",
        vec![nf],
        f.iter().map(|x| x.material.youngs_modulus),
    );
    o.f64(
        "fe.poisson_ratio",
        vec![nf],
        f.iter().map(|x| x.material.poisson_ratio),
    );
    o.f64("fe.density", vec![nf], f.iter().map(|x| x.material.density));
    o.f64(
        "fe.rayleigh_alpha",
        vec![nf],
        f.iter().map(|x| x.material.rayleigh_alpha),
    );
    o.f64(
        "fe.rayleigh_beta",
        vec![nf],
        f.iter().map(|x| x.material.rayleigh_beta),
    );

    let sk = &model.skin;
    let nsv = sk.vertices.len();
    o.f64("skin.vertices", vec![nsv, 3], flat(&sk.vertices));
    o.f64(
        "skin.vertex_masses",
        vec![sk.vertex_masses.len()],
        sk.vertex_masses.iter().copied(),
    );
    o.u32(
        "skin.triangles",
        vec![sk.triangles.len(), 3],
        flat_u32(&sk.triangles),
    );
    o.u32(
        "skin.springs",
        vec![sk.springs.len()],
        sk.springs.iter().copied(),
    );
    o.u8(
        "skin.binding_kind",
        sk.bindings.iter().map(|x| x.kind.tag()).collect(),
    );
    o.u32(
        "skin.binding_anchor",
        vec![sk.bindings.len()],
        sk.bindings.iter().map(|x| x.anchor),
    );

    if let Some(sc) = &model.scene {
        o.f64("scene.duration", vec![1], [sc.duration]);
        o.f64("scene.gravity", vec![3], sc.gravity);
        o.f64("scene.roi_z", vec![2], sc.roi_z);
        let jt = &sc.joint_tracks;
        o.u32(
            "scene.joint_track_joint",
            vec![jt.len()],
            jt.iter().map(|t| t.joint),
        );
        o.offsets(
            "scene.joint_track_offsets",
            jt.iter().map(|t| t.times.len()),
        )?;
        let nk: usize = jt.iter().map(|t| t.times.len()).sum();
        o.f64(
            "scene.joint_key_times",
            vec![nk],
            jt.iter().flat_map(|t| t.times.iter().copied()),
        );
        o.f64(
            "scene.joint_key_values",
            vec![nk, 3],
            jt.iter().flat_map(|t| flat(&t.values)),
        );
        let at = &sc.activation_tracks;
        o.u32(
            "scene.activation_track_actuator",
            vec![at.len()],
            at.iter().map(|t| t.actuator),
        );
        o.offsets(
            "scene.activation_track_offsets",
            at.iter().map(|t| t.times.len()),
        )?;
        let nk: usize = at.iter().map(|t| t.times.len()).sum();
        o.f64(
            "scene.activation_key_times",
            vec![nk],
            at.iter().flat_map(|t| t.times.iter().copied()),
        );
        o.f64(
            "scene.activation_key_values",
            vec![nk],
            at.iter().flat_map(|t| t.values.iter().copied()),
        );
    }

    // Every count must fit the u32 indices that refer to it.
    for (field, n) in [
        ("bodies", nb),
        ("anchors", nan),
        ("springs", ns),
        ("skin.vertices", nsv),
        ("fe.nodes", nn),
        ("fe.elements", ne),
    ] {
        to_u32(field, n)?;
    }
    Ok(o)
}

fn document(model: &Model, digest: &str) -> Document {
    let p = &model.provenance;
    Document {
        content_sha256: digest.to_string(),
        format: FORMAT_NAME.into(),
        format_version: CURRENT_VERSION,
        units: Units::si(),
        conventions: Conventions::v1(),
        provenance: ProvenanceDoc {
            tool: p.tool.clone(),
            tool_version: p.tool_version.clone(),
            pipeline_sha256: p.pipeline_sha256.clone(),
            attribution: p.attribution.clone(),
            inputs: p
                .inputs
                .iter()
                .map(|i| InputDoc {
                    path: i.path.clone(),
                    sha256: i.sha256.clone(),
                })
                .collect(),
        },
        bodies: model
            .bodies
            .iter()
            .map(|b| BodyDoc {
                name: b.name.clone(),
                role: b.role.clone(),
            })
            .collect(),
        joints: names(model.joints.iter().map(|x| &x.name)),
        actuators: names(model.actuators.iter().map(|x| &x.name)),
        fe_bodies: names(model.fe_bodies.iter().map(|x| &x.name)),
        scene: model.scene.as_ref().map(|s| NameDoc {
            name: s.name.clone(),
        }),
    }
}

fn names<'a>(it: impl Iterator<Item = &'a String>) -> Vec<NameDoc> {
    it.map(|n| NameDoc { name: n.clone() }).collect()
}

/// Encodes a model as the bytes of a `.nape` file, after [`Model::validate`].
///
/// The same model always gives the same bytes.
pub fn write(model: &Model) -> Result<Vec<u8>, FormatError> {
    model.validate()?;
    write_unvalidated(model)
}

/// [`write`] without [`Model::validate`]: encodes whatever the model holds (NaN, indices out
/// of range...) with a correct digest, so that tests of checkers can make files that
/// [`read`] refuses but [`read_unchecked`] decodes. Fails (without panicking) when a tensor's
/// data does not fill its shape (arrays of a group that disagree in length) or a count does
/// not fit a u32. Not for producing models: use [`write`].
#[doc(hidden)]
pub fn write_unvalidated(model: &Model) -> Result<Vec<u8>, FormatError> {
    let out = encode_tensors(model)?;
    let zeroed = serde_json::to_string(&document(model, ZERO_DIGEST))
        .map_err(|e| FormatError::Metadata(e.to_string()))?;
    let digest = content_digest(
        &zeroed,
        out.tensors
            .iter()
            .map(|(n, b)| (n.as_str(), b.dtype, b.shape.as_slice(), b.data.as_slice())),
    );
    let mut doc = zeroed;
    doc.replace_range(DIGEST_PREFIX.len()..DIGEST_PREFIX.len() + 64, &digest);
    let meta: HashMap<String, String> = [(METADATA_KEY.to_string(), doc)].into_iter().collect();
    safetensors::serialize(out.tensors.iter().map(|(n, b)| (n.as_str(), b)), Some(meta))
        .map_err(|e| FormatError::Container(e.to_string()))
}

/// Writes a model to `path` atomically: a temporary file in the same directory, then a rename.
pub fn write_file(model: &Model, path: &Path) -> Result<(), FormatError> {
    let bytes = write(model)?;
    let io = |source| FormatError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let file_name = path
        .file_name()
        .ok_or_else(|| io(std::io::Error::other("path has no file name")))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(file_name);
    tmp_name.push(format!(".tmp-{}", std::process::id()));
    let tmp = dir.join(tmp_name);
    let result = (|| {
        use std::io::Write;
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(&bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Reader

struct In<'a> {
    bytes: &'a [u8],
    data_start: usize,
    infos: HashMap<String, &'a TensorInfo>,
    used: BTreeSet<String>,
}

impl<'a> In<'a> {
    fn raw(&mut self, name: &str, dtype: Dtype) -> Result<(&'a [u8], Vec<usize>), FormatError> {
        let info = *self
            .infos
            .get(name)
            .ok_or_else(|| FormatError::MissingTensor {
                name: name.to_string(),
            })?;
        self.used.insert(name.to_string());
        if info.dtype != dtype {
            return Err(FormatError::WrongDtype {
                name: name.to_string(),
                found: format!("{:?}", info.dtype),
                expected: dtype_name(dtype).to_string(),
            });
        }
        let (s, e) = info.data_offsets;
        let start = self
            .data_start
            .checked_add(s)
            .ok_or_else(|| FormatError::Container(format!("tensor {name}: offset overflow")))?;
        let end = self
            .data_start
            .checked_add(e)
            .ok_or_else(|| FormatError::Container(format!("tensor {name}: offset overflow")))?;
        let align = dtype.bitsize() / 8;
        if align > 1 && start % align != 0 {
            return Err(FormatError::Misaligned {
                name: name.to_string(),
                offset: start,
                align,
            });
        }
        let data = self.bytes.get(start..end).ok_or_else(|| {
            FormatError::Container(format!("tensor {name}: data outside the file"))
        })?;
        Ok((data, info.shape.clone()))
    }

    fn shaped(
        &mut self,
        name: &str,
        dtype: Dtype,
        expected: &[usize],
    ) -> Result<&'a [u8], FormatError> {
        let (data, shape) = self.raw(name, dtype)?;
        if shape != expected {
            return Err(FormatError::WrongShape {
                name: name.to_string(),
                found: shape,
                expected: expected.to_vec(),
            });
        }
        Ok(data)
    }

    /// The leading dimension of a tensor whose other dimensions are `trailing`.
    fn count(
        &mut self,
        name: &str,
        dtype: Dtype,
        trailing: &[usize],
    ) -> Result<usize, FormatError> {
        let (_, shape) = self.raw(name, dtype)?;
        if shape.len() != trailing.len() + 1 || shape[1..] != *trailing {
            let mut expected = vec![shape.first().copied().unwrap_or(0)];
            expected.extend_from_slice(trailing);
            return Err(FormatError::WrongShape {
                name: name.to_string(),
                found: shape,
                expected,
            });
        }
        Ok(shape[0])
    }

    fn f64(&mut self, name: &str, expected: &[usize]) -> Result<Vec<f64>, FormatError> {
        let data = self.shaped(name, Dtype::F64, expected)?;
        Ok(data
            .chunks_exact(8)
            .map(|c| {
                let mut a = [0u8; 8];
                a.copy_from_slice(c);
                f64::from_le_bytes(a)
            })
            .collect())
    }

    fn u32(&mut self, name: &str, expected: &[usize]) -> Result<Vec<u32>, FormatError> {
        let data = self.shaped(name, Dtype::U32, expected)?;
        Ok(data
            .chunks_exact(4)
            .map(|c| {
                let mut a = [0u8; 4];
                a.copy_from_slice(c);
                u32::from_le_bytes(a)
            })
            .collect())
    }

    fn u8(&mut self, name: &str, len: usize) -> Result<Vec<u8>, FormatError> {
        Ok(self.shaped(name, Dtype::U8, &[len])?.to_vec())
    }

    /// Offsets of `parts` ranges over `total` rows: starts at 0, non-decreasing, ends at total.
    fn ranges(
        &mut self,
        name: &str,
        parts: usize,
        total: usize,
    ) -> Result<Vec<Range<usize>>, FormatError> {
        let len = parts
            .checked_add(1)
            .ok_or_else(|| FormatError::invalid(name, "count overflow"))?;
        let off = self.u32(name, &[len])?;
        if off[0] != 0 {
            return Err(FormatError::invalid(
                format!("{name}[0]"),
                format!("{} is not 0", off[0]),
            ));
        }
        let mut out = Vec::with_capacity(parts);
        for i in 0..parts {
            let (a, b) = (off[i] as usize, off[i + 1] as usize);
            if b < a {
                return Err(FormatError::invalid(
                    format!("{name}[{}]", i + 1),
                    format!("offset {b} is below the previous {a}"),
                ));
            }
            out.push(a..b);
        }
        let last = off[parts] as usize;
        if last != total {
            return Err(FormatError::invalid(
                format!("{name}[{parts}]"),
                format!("last offset {last} is not the total {total}"),
            ));
        }
        Ok(out)
    }
}

fn rows<const N: usize>(flat: &[f64]) -> Vec<[f64; N]> {
    flat.chunks_exact(N)
        .map(|c| {
            let mut a = [0.0; N];
            a.copy_from_slice(c);
            a
        })
        .collect()
}

fn rows_u32<const N: usize>(flat: &[u32]) -> Vec<[u32; N]> {
    flat.chunks_exact(N)
        .map(|c| {
            let mut a = [0; N];
            a.copy_from_slice(c);
            a
        })
        .collect()
}

fn tag<T>(field: &str, i: usize, t: u8, f: impl Fn(u8) -> Option<T>) -> Result<T, FormatError> {
    f(t).ok_or_else(|| FormatError::BadTag {
        field: format!("{field}[{i}]"),
        tag: t,
    })
}

fn zero_f64(field: impl FnOnce() -> String, values: &[f64]) -> Result<(), FormatError> {
    if values.iter().any(|v| v.to_bits() != 0) {
        return Err(FormatError::invalid(field(), "unused entries must be +0.0"));
    }
    Ok(())
}

fn zero_u32(field: impl FnOnce() -> String, value: u32) -> Result<(), FormatError> {
    if value != 0 {
        return Err(FormatError::invalid(field(), "unused entry must be 0"));
    }
    Ok(())
}

fn pose(t: &[f64], q: &[f64]) -> Pose {
    let mut p = Pose::IDENTITY;
    p.translation.copy_from_slice(t);
    p.rotation.copy_from_slice(q);
    p
}

fn decode(doc: Document, t: &mut In<'_>) -> Result<Model, FormatError> {
    let provenance = Provenance {
        tool: doc.provenance.tool,
        tool_version: doc.provenance.tool_version,
        pipeline_sha256: doc.provenance.pipeline_sha256,
        attribution: doc.provenance.attribution,
        inputs: doc
            .provenance
            .inputs
            .into_iter()
            .map(|i| InputFile {
                path: i.path,
                sha256: i.sha256,
            })
            .collect(),
    };

    // Bodies.
    let nb = doc.bodies.len();
    let motion = t.u8("bodies.motion", nb)?;
    let mass = t.f64("bodies.mass", &[nb])?;
    let com = t.f64("bodies.com", &[nb, 3])?;
    let inertia = t.f64("bodies.inertia", &[nb, 6])?;
    let rest_t = t.f64("bodies.rest_translation", &[nb, 3])?;
    let rest_q = t.f64("bodies.rest_rotation", &[nb, 4])?;
    let nsv = t.count("bodies.surface_vertices", Dtype::F64, &[3])?;
    let sv = t.f64("bodies.surface_vertices", &[nsv, 3])?;
    let sv_r = t.ranges("bodies.surface_vertex_offsets", nb, nsv)?;
    let nst = t.count("bodies.surface_triangles", Dtype::U32, &[3])?;
    let st = t.u32("bodies.surface_triangles", &[nst, 3])?;
    let st_r = t.ranges("bodies.surface_triangle_offsets", nb, nst)?;
    let mut bodies = Vec::with_capacity(nb);
    for (i, d) in doc.bodies.into_iter().enumerate() {
        bodies.push(Body {
            name: d.name,
            role: d.role,
            motion: tag("bodies.motion", i, motion[i], Motion::from_tag)?,
            mass: mass[i],
            com: rows::<3>(&com[i * 3..i * 3 + 3])[0],
            inertia: rows::<6>(&inertia[i * 6..i * 6 + 6])[0],
            rest_pose: pose(&rest_t[i * 3..i * 3 + 3], &rest_q[i * 4..i * 4 + 4]),
            surface_vertices: rows::<3>(&sv[sv_r[i].start * 3..sv_r[i].end * 3]),
            surface_triangles: rows_u32::<3>(&st[st_r[i].start * 3..st_r[i].end * 3]),
        });
    }

    // Joints.
    let nj = doc.joints.len();
    let kind = t.u8("joints.kind", nj)?;
    let jb = t.u32("joints.bodies", &[nj, 2])?;
    let axis = t.f64("joints.axis", &[nj, 3])?;
    let pt = t.f64("joints.parent_translation", &[nj, 3])?;
    let pq = t.f64("joints.parent_rotation", &[nj, 4])?;
    let ct = t.f64("joints.child_translation", &[nj, 3])?;
    let cq = t.f64("joints.child_rotation", &[nj, 4])?;
    let lim = t.f64("joints.limits", &[nj, 3, 2])?;
    let mut joints = Vec::with_capacity(nj);
    for (i, d) in doc.joints.into_iter().enumerate() {
        let ax = &axis[i * 3..i * 3 + 3];
        let kind = match kind[i] {
            0 => {
                zero_f64(|| format!("joints.axis[{i}]"), ax)?;
                JointKind::Ball
            }
            1 => JointKind::Revolute {
                axis: rows::<3>(ax)[0],
            },
            other => {
                return Err(FormatError::BadTag {
                    field: format!("joints.kind[{i}]"),
                    tag: other,
                });
            }
        };
        let l = &lim[i * 6..i * 6 + 6];
        joints.push(Joint {
            name: d.name,
            kind,
            parent: jb[i * 2],
            child: jb[i * 2 + 1],
            parent_frame: pose(&pt[i * 3..i * 3 + 3], &pq[i * 4..i * 4 + 4]),
            child_frame: pose(&ct[i * 3..i * 3 + 3], &cq[i * 4..i * 4 + 4]),
            limits: [[l[0], l[1]], [l[2], l[3]], [l[4], l[5]]],
        });
    }

    // Head-motion shares (1.1; absent when the model has none).
    let head_shares = if t.infos.contains_key("joints.head_share") {
        t.f64("joints.head_share", &[nj, 3])?
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect()
    } else {
        Vec::new()
    };

    // Actuators.
    let na = doc.actuators.len();
    let aa = t.u32("actuators.anchors", &[na, 2])?;
    let f_o = t.f64("actuators.f_o", &[na])?;
    let l_o = t.f64("actuators.l_o", &[na])?;
    let l_max = t.f64("actuators.l_max", &[na])?;
    let gamma = t.f64("actuators.gamma", &[na])?;
    let d_m = t.f64("actuators.d_m", &[na])?;
    let tr = t.f64("actuators.tendon_ratio", &[na])?;
    let actuators = doc
        .actuators
        .into_iter()
        .enumerate()
        .map(|(i, d)| Actuator {
            name: d.name,
            anchors: [aa[i * 2], aa[i * 2 + 1]],
            f_o: f_o[i],
            l_o: l_o[i],
            l_max: l_max[i],
            gamma: gamma[i],
            d_m: d_m[i],
            tendon_ratio: tr[i],
        })
        .collect();

    // Springs.
    let ns = t.count("springs.kind", Dtype::U8, &[])?;
    let sk = t.u8("springs.kind", ns)?;
    let springs = Springs {
        kind: sk
            .iter()
            .enumerate()
            .map(|(i, &k)| tag("springs.kind", i, k, SpringKind::from_tag))
            .collect::<Result<_, _>>()?,
        anchors: rows_u32::<2>(&t.u32("springs.anchors", &[ns, 2])?),
        k: t.f64("springs.k", &[ns])?,
        d: t.f64("springs.d", &[ns])?,
        rest_length: t.f64("springs.rest_length", &[ns])?,
    };

    // FE bodies.
    let nf = doc.fe_bodies.len();
    let nn = t.count("fe.nodes", Dtype::F64, &[3])?;
    let nodes = t.f64("fe.nodes", &[nn, 3])?;
    let node_masses = t.f64("fe.node_masses", &[nn])?;
    let node_r = t.ranges("fe.body_node_offsets", nf, nn)?;
    let ne = t.count("fe.element_kind", Dtype::U8, &[])?;
    let ek = t.u8("fe.element_kind", ne)?;
    let elem_r = t.ranges("fe.body_element_offsets", nf, ne)?;
    let kinds: Vec<ElementKind> = ek
        .iter()
        .enumerate()
        .map(|(i, &k)| tag("fe.element_kind", i, k, ElementKind::from_tag))
        .collect::<Result<_, _>>()?;
    let nc = t.count("fe.connectivity", Dtype::U32, &[])?;
    let conn = t.u32("fe.connectivity", &[nc])?;
    let conn_r = t.ranges("fe.connectivity_offsets", ne, nc)?;
    for (e, (r, k)) in conn_r.iter().zip(&kinds).enumerate() {
        if r.len() != k.nodes() {
            return Err(FormatError::invalid(
                format!("fe.connectivity_offsets[{}]", e + 1),
                format!(
                    "element {e} ({k:?}) spans {} nodes, not {}",
                    r.len(),
                    k.nodes()
                ),
            ));
        }
    }
    let rest_volume = t.f64("fe.rest_volume", &[ne])?;
    let youngs = t.f64("fe.youngs_modulus", &[nf])?;
    let poisson = t.f64("fe.poisson_ratio", &[nf])?;
    let density = t.f64("fe.density", &[nf])?;
    let alpha = t.f64("fe.rayleigh_alpha", &[nf])?;
    let beta = t.f64("fe.rayleigh_beta", &[nf])?;
    let mut fe_bodies = Vec::with_capacity(nf);
    for (i, d) in doc.fe_bodies.into_iter().enumerate() {
        let er = elem_r[i].clone();
        let (c0, c1) = if er.is_empty() {
            (0, 0)
        } else {
            (conn_r[er.start].start, conn_r[er.end - 1].end)
        };
        fe_bodies.push(FeBody {
            name: d.name,
            nodes: rows::<3>(&nodes[node_r[i].start * 3..node_r[i].end * 3]),
            node_masses: node_masses[node_r[i].clone()].to_vec(),
            element_kinds: kinds[er.clone()].to_vec(),
            connectivity: conn[c0..c1].to_vec(),
            rest_volumes: rest_volume[er].to_vec(),
            material: Material {
                youngs_modulus: youngs[i],
                poisson_ratio: poisson[i],
                density: density[i],
                rayleigh_alpha: alpha[i],
                rayleigh_beta: beta[i],
            },
        });
    }

    // Anchors.
    let nan = t.count("anchors.kind", Dtype::U8, &[])?;
    let akind = t.u8("anchors.kind", nan)?;
    let aidx = t.u32("anchors.index", &[nan, 2])?;
    let apt = t.f64("anchors.point", &[nan, 3])?;
    let aw = t.f64("anchors.weights", &[nan, MAX_ELEMENT_NODES])?;
    let mut anchors = Vec::with_capacity(nan);
    for i in 0..nan {
        let (i0, i1) = (aidx[i * 2], aidx[i * 2 + 1]);
        let point = rows::<3>(&apt[i * 3..i * 3 + 3])[0];
        let w = &aw[i * MAX_ELEMENT_NODES..(i + 1) * MAX_ELEMENT_NODES];
        let no_point = || zero_f64(|| format!("anchors.point[{i}]"), &point);
        let no_weights = || zero_f64(|| format!("anchors.weights[{i}]"), w);
        let no_i1 = || zero_u32(|| format!("anchors.index[{i}][1]"), i1);
        let anchor = match akind[i] {
            0 => {
                zero_u32(|| format!("anchors.index[{i}][0]"), i0)?;
                no_i1()?;
                no_weights()?;
                Anchor::World { point }
            }
            1 => {
                no_i1()?;
                no_weights()?;
                Anchor::Rigid { body: i0, point }
            }
            2 => {
                no_point()?;
                let mut weights = [0.0; MAX_ELEMENT_NODES];
                weights.copy_from_slice(w);
                Anchor::FeElement {
                    fe_body: i0,
                    element: i1,
                    weights,
                }
            }
            3 => {
                no_point()?;
                no_weights()?;
                Anchor::FeNode {
                    fe_body: i0,
                    node: i1,
                }
            }
            4 => {
                no_point()?;
                no_weights()?;
                no_i1()?;
                Anchor::SkinVertex { vertex: i0 }
            }
            other => {
                return Err(FormatError::BadTag {
                    field: format!("anchors.kind[{i}]"),
                    tag: other,
                });
            }
        };
        anchors.push(anchor);
    }

    // Skin.
    let nsk = t.count("skin.vertices", Dtype::F64, &[3])?;
    let vertices = rows::<3>(&t.f64("skin.vertices", &[nsk, 3])?);
    let vertex_masses = t.f64("skin.vertex_masses", &[nsk])?;
    let ntri = t.count("skin.triangles", Dtype::U32, &[3])?;
    let triangles = rows_u32::<3>(&t.u32("skin.triangles", &[ntri, 3])?);
    let nspr = t.count("skin.springs", Dtype::U32, &[])?;
    let skin_springs = t.u32("skin.springs", &[nspr])?;
    let bkind = t.u8("skin.binding_kind", nsk)?;
    let banchor = t.u32("skin.binding_anchor", &[nsk])?;
    let bindings = bkind
        .iter()
        .zip(&banchor)
        .enumerate()
        .map(|(i, (&k, &a))| {
            Ok(SkinBinding {
                kind: tag("skin.binding_kind", i, k, BindingKind::from_tag)?,
                anchor: a,
            })
        })
        .collect::<Result<_, FormatError>>()?;
    let skin = Skin {
        vertices,
        vertex_masses,
        triangles,
        springs: skin_springs,
        bindings,
    };

    // Scene.
    let scene = match doc.scene {
        None => None,
        Some(d) => {
            let duration = t.f64("scene.duration", &[1])?[0];
            let g = t.f64("scene.gravity", &[3])?;
            let roi = t.f64("scene.roi_z", &[2])?;
            let ntj = t.count("scene.joint_track_joint", Dtype::U32, &[])?;
            let tj = t.u32("scene.joint_track_joint", &[ntj])?;
            let nk = t.count("scene.joint_key_times", Dtype::F64, &[])?;
            let jr = t.ranges("scene.joint_track_offsets", ntj, nk)?;
            let times = t.f64("scene.joint_key_times", &[nk])?;
            let values = t.f64("scene.joint_key_values", &[nk, 3])?;
            let joint_tracks = tj
                .iter()
                .zip(&jr)
                .map(|(&joint, r)| JointTrack {
                    joint,
                    times: times[r.clone()].to_vec(),
                    values: rows::<3>(&values[r.start * 3..r.end * 3]),
                })
                .collect();
            let nta = t.count("scene.activation_track_actuator", Dtype::U32, &[])?;
            let ta = t.u32("scene.activation_track_actuator", &[nta])?;
            let nk = t.count("scene.activation_key_times", Dtype::F64, &[])?;
            let ar = t.ranges("scene.activation_track_offsets", nta, nk)?;
            let times = t.f64("scene.activation_key_times", &[nk])?;
            let values = t.f64("scene.activation_key_values", &[nk])?;
            let activation_tracks = ta
                .iter()
                .zip(&ar)
                .map(|(&actuator, r)| ActivationTrack {
                    actuator,
                    times: times[r.clone()].to_vec(),
                    values: values[r.clone()].to_vec(),
                })
                .collect();
            Some(Scene {
                name: d.name,
                duration,
                gravity: [g[0], g[1], g[2]],
                roi_z: [roi[0], roi[1]],
                joint_tracks,
                activation_tracks,
            })
        }
    };

    Ok(Model {
        provenance,
        bodies,
        joints,
        actuators,
        springs,
        fe_bodies,
        anchors,
        skin,
        scene,
        head_shares,
    })
}

/// Options of [`read_with`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadOptions {
    /// Compute the content digest and refuse a mismatch (default). Turning it off saves the
    /// SHA-256 pass over the whole file for a runtime loading a file that `nape-check`
    /// already verified; every structural check still runs, so the model is as safe to
    /// index either way.
    pub verify_digest: bool,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            verify_digest: true,
        }
    }
}

/// Reads and validates a `.nape` file from its bytes, returning the model and the manifest.
///
/// Treats the input as hostile: every check in `docs/baked-format.md` ("Validation") runs
/// before anything is returned, and no input makes it panic.
pub fn read_with_manifest(bytes: &[u8]) -> Result<(Model, Manifest), FormatError> {
    read_with(bytes, ReadOptions::default())
}

/// [`read_with_manifest`] with options.
pub fn read_with(bytes: &[u8], options: ReadOptions) -> Result<(Model, Manifest), FormatError> {
    let mode = if options.verify_digest {
        DigestMode::Enforce
    } else {
        DigestMode::Skip
    };
    let (model, manifest, _) = read_inner(bytes, mode)?;
    model.validate()?;
    Ok((model, manifest))
}

/// Whether a file's stored content digest matches its content (see [`read_unchecked`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DigestStatus {
    /// The stored digest is the digest of the content.
    Match,
    /// The stored digest differs from the digest of the content.
    Mismatch {
        /// The digest stored in the metadata.
        stored: String,
        /// The digest of the content as read.
        computed: String,
    },
}

/// Decodes a structurally sound file without judging its content: for checkers (`nape-check`)
/// that name every problem of a file instead of stopping at the first.
///
/// The container, document, version, units, conventions, tensor dtypes and shapes, enum tags,
/// offset tables, connectivity spans and unused (padding) entries are checked exactly as by
/// [`read_with`] (steps 1–3 of "Validation" in `docs/baked-format.md`; a failure is a
/// [`FormatError`]). The content digest is computed but not enforced (its outcome is the
/// [`DigestStatus`]), and [`Model::validate`] does not run: the model may hold NaN, indices out
/// of range, non-unit quaternions and so on, so a caller must not index with its values
/// unchecked. [`Manifest::content_sha256`] is the stored digest. Every array's length still
/// follows from the header (so decoding allocates at most a small multiple of the file size)
/// and no input makes it panic; `crates/nape-format/fuzz` fuzzes this path too.
pub fn read_unchecked(bytes: &[u8]) -> Result<(Model, Manifest, DigestStatus), FormatError> {
    read_inner(bytes, DigestMode::Report)
}

/// What the reader does with the content digest.
#[derive(Clone, Copy, PartialEq, Eq)]
enum DigestMode {
    /// Compute it and refuse a mismatch.
    Enforce,
    /// Do not compute it.
    Skip,
    /// Compute it and report the outcome.
    Report,
}

/// Everything but [`Model::validate`]: container, document, digest (by `digest`), tensors.
fn read_inner(
    bytes: &[u8],
    digest: DigestMode,
) -> Result<(Model, Manifest, DigestStatus), FormatError> {
    if bytes.len() < 8 {
        return Err(FormatError::Truncated { len: bytes.len() });
    }
    let mut n8 = [0u8; 8];
    n8.copy_from_slice(&bytes[..8]);
    let header_len = u64::from_le_bytes(n8);
    if header_len > MAX_HEADER_LEN {
        return Err(FormatError::HeaderTooLarge {
            header_len,
            limit: MAX_HEADER_LEN,
        });
    }
    // header_len ≤ 64 MiB, so this neither overflows nor truncates.
    let header_end = 8 + header_len as usize;
    if header_end > bytes.len() {
        return Err(FormatError::HeaderPastEnd {
            header_len,
            file_len: bytes.len(),
        });
    }
    if header_len % 8 != 0 {
        return Err(FormatError::HeaderMisaligned { header_len });
    }
    // The header is JSON padded with spaces (0x20) only, so that one model has one encoding.
    let header = &bytes[8..header_end];
    let json_end = header.iter().rposition(|&b| b != b' ').map_or(0, |i| i + 1);
    if header.get(json_end.wrapping_sub(1)) != Some(&b'}') {
        return Err(FormatError::Container(
            "the header must be a JSON object padded with spaces only".into(),
        ));
    }
    let (_, meta) = safetensors::SafeTensors::read_metadata(bytes)
        .map_err(|e| FormatError::Container(e.to_string()))?;
    let document = meta
        .metadata()
        .as_ref()
        .and_then(|m| m.get(METADATA_KEY))
        .ok_or_else(|| FormatError::Metadata(format!("no __metadata__ entry {METADATA_KEY:?}")))?;

    let probe: Probe =
        serde_json::from_str(document).map_err(|e| FormatError::Metadata(e.to_string()))?;
    if probe.format != FORMAT_NAME {
        return Err(FormatError::WrongFormat {
            found: probe.format,
        });
    }
    if probe.format_version.major != VERSION_MAJOR {
        return Err(FormatError::UnsupportedVersion {
            found: probe.format_version.to_string(),
            supported: CURRENT_VERSION.to_string(),
        });
    }
    let version = probe.format_version;

    // Digest: the document with its digest digits zeroed, then every tensor by name.
    let p = DIGEST_PREFIX.len();
    let stored = document
        .get(p..p + 64)
        .filter(|_| document.starts_with(DIGEST_PREFIX))
        .filter(|d| d.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f')))
        .filter(|_| document.as_bytes().get(p + 64) == Some(&b'"'))
        .ok_or_else(|| {
            FormatError::Metadata(format!(
                "the document must start with {DIGEST_PREFIX} and 64 lowercase hex digits"
            ))
        })?
        .to_string();
    let infos: HashMap<String, &TensorInfo> = meta.tensors();
    let mut status = DigestStatus::Match;
    if digest != DigestMode::Skip {
        let mut zeroed = document.clone();
        zeroed.replace_range(p..p + 64, ZERO_DIGEST);
        let sorted: BTreeMap<&str, &TensorInfo> =
            infos.iter().map(|(n, i)| (n.as_str(), *i)).collect();
        let data = &bytes[header_end..];
        let computed = content_digest(
            &zeroed,
            sorted.iter().map(|(n, i)| {
                let (s, e) = i.data_offsets;
                (
                    *n,
                    i.dtype,
                    i.shape.as_slice(),
                    data.get(s..e).unwrap_or(&[]),
                )
            }),
        );
        if computed != stored {
            // Under cargo-fuzz the digest is computed but not enforced (see fuzz/fuzz_targets).
            if digest == DigestMode::Enforce && !cfg!(fuzzing) {
                return Err(FormatError::DigestMismatch { stored, computed });
            }
            status = DigestStatus::Mismatch {
                stored: stored.clone(),
                computed,
            };
        }
    }

    let doc: Document =
        serde_json::from_str(document).map_err(|e| FormatError::Metadata(e.to_string()))?;
    if doc.units != Units::si() {
        return Err(FormatError::invalid(
            "metadata.units",
            "units must be m, kg, s, N, rad",
        ));
    }
    if doc.conventions != Conventions::v1() {
        return Err(FormatError::invalid(
            "metadata.conventions",
            "conventions differ from format version 1's",
        ));
    }
    let units = doc.units.clone();
    let conventions = doc.conventions.clone();
    let mut input = In {
        bytes,
        data_start: header_end,
        infos,
        used: BTreeSet::new(),
    };
    let model = decode(doc, &mut input)?;
    if version <= CURRENT_VERSION
        && let Some(extra) = input
            .infos
            .keys()
            .filter(|n| !input.used.contains(*n))
            .min()
    {
        return Err(FormatError::UnexpectedTensor {
            name: extra.clone(),
            version: version.to_string(),
        });
    }
    Ok((
        model,
        Manifest {
            format: FORMAT_NAME.to_string(),
            version,
            units,
            conventions,
            content_sha256: stored,
            header_len,
        },
        status,
    ))
}

/// Reads and validates a `.nape` file from its bytes (see [`read_with_manifest`]).
pub fn read(bytes: &[u8]) -> Result<Model, FormatError> {
    read_with_manifest(bytes).map(|(m, _)| m)
}

/// Reads and validates a `.nape` file.
pub fn read_file(path: &Path) -> Result<Model, FormatError> {
    let bytes = std::fs::read(path).map_err(|source| FormatError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read(&bytes)
}

#[cfg(test)]
pub(crate) mod testing {
    //! Taking a file apart and putting it back together with a correct digest, so that tests
    //! can corrupt one thing at a time.

    use super::*;

    /// A file's document and tensors (dtype, shape, bytes).
    pub struct Parts {
        pub doc: String,
        pub tensors: BTreeMap<String, (Dtype, Vec<usize>, Vec<u8>)>,
    }

    pub fn split(bytes: &[u8]) -> Parts {
        let st = safetensors::SafeTensors::deserialize(bytes).expect("valid container");
        let (_, meta) = safetensors::SafeTensors::read_metadata(bytes).expect("valid container");
        let doc = meta
            .metadata()
            .as_ref()
            .and_then(|m| m.get(METADATA_KEY))
            .expect("has our metadata")
            .clone();
        let tensors = st
            .tensors()
            .into_iter()
            .map(|(n, v)| (n, (v.dtype(), v.shape().to_vec(), v.data().to_vec())))
            .collect();
        Parts { doc, tensors }
    }

    /// Reassembles with a fresh digest; `order` lists tensor names in data order (default:
    /// F64, then U32, then U8, each by name).
    pub fn join(parts: &Parts, order: Option<Vec<String>>) -> Vec<u8> {
        let mut doc = parts.doc.clone();
        let p = DIGEST_PREFIX.len();
        doc.replace_range(p..p + 64, ZERO_DIGEST);
        let digest = content_digest(
            &doc,
            parts
                .tensors
                .iter()
                .map(|(n, (d, s, b))| (n.as_str(), *d, s.as_slice(), b.as_slice())),
        );
        doc.replace_range(p..p + 64, &digest);
        let order = order.unwrap_or_else(|| {
            let mut names: Vec<_> = parts.tensors.keys().cloned().collect();
            names.sort_by_key(|n| (std::cmp::Reverse(parts.tensors[n].0), n.clone()));
            names
        });
        let mut header = format!(
            "{{\"__metadata__\":{{\"{METADATA_KEY}\":{}}}",
            serde_json::to_string(&doc).expect("a string serializes")
        );
        let mut data = Vec::new();
        for name in &order {
            let (d, s, b) = &parts.tensors[name];
            let start = data.len();
            data.extend_from_slice(b);
            header.push_str(&format!(
                ",{}:{{\"dtype\":\"{}\",\"shape\":{:?},\"data_offsets\":[{},{}]}}",
                serde_json::to_string(name).expect("a string serializes"),
                dtype_name(*d),
                s,
                start,
                data.len()
            ));
        }
        header.push('}');
        while header.len() % 8 != 0 {
            header.push(' ');
        }
        let mut out = (header.len() as u64).to_le_bytes().to_vec();
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(&data);
        out
    }

    pub fn f64_bytes(values: &[f64]) -> Vec<u8> {
        values.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    pub fn u32_bytes(values: &[u32]) -> Vec<u8> {
        values.iter().flat_map(|v| v.to_le_bytes()).collect()
    }
}
