//! A procedural, deterministic adult neck: nape's embedded default data set.
//!
//! [`generate`] builds a head-neck-shoulders bust the way the real data set (BodyParts3D
//! bones and muscles, a MakeHuman skin) comes: one closed triangle surface per part, with a
//! role manifest ([`Phantom::manifest`]) that the rest of the pipeline reads. It needs no
//! files, so the pipeline, its tests and its examples always have an anatomy to work on.
//!
//! # Frame and units
//!
//! Positions are in metres, in the frame described by [`AXES`]: +x is the subject's left,
//! +y posterior, +z superior (as in BodyParts3D), and the origin is the centre of the body of
//! the first thoracic vertebra (T1). The cervical column rises along +z with a slight
//! lordosis; the head sits on the atlas in 7 degrees of extension.
//!
//! # Parts
//!
//! Bones and cartilages are signed distance functions (unions of round cones, ellipsoids,
//! elliptic cylinders and thickened triangles) polygonized by marching tetrahedra on a
//! body-centred cubic lattice, then remeshed. Each bone is carved by its neighbours dilated
//! by a joint gap (1.5 mm; 3 mm at the temporomandibular joint, for the articular disc), so
//! the bones are pairwise disjoint by construction. The muscles are slabs swept between an
//! origin ridge and an insertion ridge that sit a little inside the bones they attach to
//! ([`PhantomPart::attachments`]); they keep clear of every other bone and of each other.
//! The parts, in manifest order:
//!
//! | Stem | Role | What it is |
//! |------|------|------------|
//! | `cranium`, `face` | skull | neurocranium (condyles, mastoids) and facial skeleton: one rigid body |
//! | `mandible` | mandible | the lower jaw |
//! | `c1` ... `c7` | C1 ... C7 | the cervical vertebrae, each its own rigid body |
//! | `hyoid`, `thyroid`, `cricoid` | hyoid, thyroid, cricoid | the hyoid bone and the laryngeal cartilages |
//! | `t1`, `t2`, `t3`, `sternum`, `clavicle-*`, `scapula-*` | base | the fixed thorax and shoulder girdle: one body |
//! | `sternocleidomastoid-*` | sternocleidomastoid | mastoid and nuchal line to the manubrium and medial clavicle |
//! | `sternohyoid-*` | sternohyoid | hyoid body to the back of the manubrium |
//! | `thyrohyoid-*` | thyrohyoid | thyroid lamina to the greater horn of the hyoid |
//! | `trapezius-*` | trapezius | nuchal line and spinous processes C7-T2 to the lateral clavicle, acromion and scapular spine |
//! | `skin` | skin | the bust surface, at least 3 mm outside every other part |
//!
//! `*` is `left` or `right`; right parts are exact mirror images of the left ones.
//!
//! # Options
//!
//! [`PhantomOptions`] has three knobs:
//!
//! - `resolution` (1 to [`MAX_RESOLUTION`], default 2): triangle counts grow about linearly
//!   with it. Resolution 2 has about 96 000 triangles in all.
//! - `seed` (default 0): seed 0 is the canonical phantom; any other seed scales parts of the
//!   anatomy by factors near 1 (see [`Variation`]). The same options always give a
//!   bit-identical phantom.
//! - `dirty` (default false): inject the defects of real data into some parts, as listed
//!   below, and report them in [`PhantomPart::dirt`].
//!
//! # Dirt
//!
//! Real anatomy meshes are rarely clean. A dirty phantom carries every kind of defect the
//! cleaning stage must repair, each in a known place, and only defects that can be repaired
//! back to the clean part ([`DirtReport`] counts them):
//!
//! | Part | Dirt |
//! |------|------|
//! | `cranium` | an open seam (vertices duplicated along a plane), a stray closed fragment, an inverted inner shell (5 mm) |
//! | `c4` | an inverted inner shell (2.5 mm) |
//! | `mandible` | 3 duplicate faces, 4 degenerate faces (a repeated corner, collinear corners) |
//! | `sternocleidomastoid-right` | an open seam, 2 closed and 2 open stray fragments |
//! | `thyrohyoid-right` | 3 closed stray fragments |
//! | `trapezius-left` | an open seam, 2 open stray fragments, 4 fins (non-manifold edges) |
//!
//! # Plausibility
//!
//! The canonical phantom is an average adult male: the cervical column (top of the atlas to
//! the bottom of the C7 body, [`Landmarks`]) is about 0.12 m, the neck circumference at
//! mid-neck about 0.38 m (adult males: 0.36-0.40 m), and the hyoid, thyroid and cricoid sit
//! at the levels of C3, C4-C5 and C6. The tests of this crate check these targets, and that
//! every part is a closed, outward-oriented 2-manifold of one component without
//! self-intersections.

mod bones;
mod dirt;
mod layout;
mod muscles;
mod polygonize;
mod sdf;
mod skin;
mod sweep;

use std::path::PathBuf;

use nape_manifest::{AnatomyInfo, Manifest, MeshEntry, Role, Side};
use nape_mesh::{LengthUnit, SurfaceMesh};
use rayon::prelude::*;

pub use dirt::DirtReport;
pub use layout::{Landmarks, Variation};

use crate::layout::{MM, SplitMix64};
use crate::polygonize::{PolygonizeOptions, TriMesh, polygonize};
use crate::sdf::P3;

/// Options of [`generate`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PhantomOptions {
    /// Mesh density level, 1 to [`MAX_RESOLUTION`]: triangle counts grow about linearly
    /// with it (edge lengths shrink with its square root). 1 is coarse, 2 the default,
    /// 4 fine.
    pub resolution: u32,
    /// Seed of the anatomical variation ([`Variation::from_seed`]) and of the dirt. Seed 0
    /// is the canonical phantom.
    pub seed: u64,
    /// Inject the dirt of real data into some parts (see the crate documentation).
    pub dirty: bool,
}

impl Default for PhantomOptions {
    fn default() -> Self {
        PhantomOptions {
            resolution: 2,
            seed: 0,
            dirty: false,
        }
    }
}

/// The largest accepted [`PhantomOptions::resolution`].
pub const MAX_RESOLUTION: u32 = 16;

/// Why a phantom could not be generated.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PhantomError {
    /// The resolution is outside `1..=MAX_RESOLUTION`.
    #[error("resolution {resolution} is outside 1..={MAX_RESOLUTION}")]
    Resolution {
        /// The rejected value.
        resolution: u32,
    },
    /// A part came out empty (a bug in the generator).
    #[error("part {part} came out empty")]
    EmptyPart {
        /// The part's file stem.
        part: String,
    },
}

/// One mesh file of the phantom.
#[derive(Clone, Debug, PartialEq)]
pub struct PhantomPart {
    /// File stem (`cranium`, `c4`, `sternocleidomastoid-left`, ...); the file is
    /// `<stem>.obj`.
    pub stem: String,
    /// Which body of the model it belongs to.
    pub role: Role,
    /// Side (left/right for paired muscles, none for everything else, as in the
    /// BodyParts3D manifest: the base and the skull are single bodies).
    pub side: Side,
    /// Human-readable name.
    pub name: String,
    /// The surface, in metres, one group named after the stem.
    pub mesh: SurfaceMesh,
    /// For a muscle, the stems of the parts it attaches to (its ends lie a little inside
    /// them); empty for bones and the skin.
    pub attachments: Vec<String>,
    /// Dirt injected into this part (all zero unless generated with `dirty`).
    pub dirt: DirtReport,
}

/// A generated phantom.
#[derive(Clone, Debug, PartialEq)]
pub struct Phantom {
    /// The options it was generated with.
    pub options: PhantomOptions,
    /// The anatomical variation drawn from the seed.
    pub variation: Variation,
    /// Landmarks, in metres, in the phantom frame.
    pub landmarks: Landmarks,
    /// The parts, in manifest order.
    pub parts: Vec<PhantomPart>,
}

impl Phantom {
    /// The part with this file stem.
    pub fn part(&self, stem: &str) -> Option<&PhantomPart> {
        self.parts.iter().find(|p| p.stem == stem)
    }

    /// The parts with this role.
    pub fn parts_with_role(&self, role: Role) -> impl Iterator<Item = &PhantomPart> {
        self.parts.iter().filter(move |p| p.role == role)
    }

    /// The role manifest for the files `<stem>.obj` written side by side with it.
    pub fn manifest(&self) -> Manifest {
        Manifest {
            anatomy: AnatomyInfo {
                name: "phantom".into(),
                source: format!(
                    "nape-phantom {} (procedural), resolution {}, seed {}{}",
                    env!("CARGO_PKG_VERSION"),
                    self.options.resolution,
                    self.options.seed,
                    if self.options.dirty { ", dirty" } else { "" }
                ),
                attribution: String::new(),
                axes: AXES.into(),
            },
            mesh: self
                .parts
                .iter()
                .map(|p| MeshEntry {
                    file: PathBuf::from(format!("{}.obj", p.stem)),
                    role: p.role,
                    side: p.side,
                    units: LengthUnit::Metre,
                    name: p.name.clone(),
                    group: None,
                    part: None,
                })
                .collect(),
        }
    }
}

/// The frame of the phantom, in words (also written into the manifest).
pub const AXES: &str = "metres; +x subject's left, +y posterior, +z superior (as BodyParts3D); \
origin at the centre of the first thoracic vertebral body";

/// Lattice spacing and target edge length of the skin at resolution 2, in metres.
const H_SKIN: f64 = 5.0 * MM;
const EDGE_SKIN: f64 = 8.0 * MM;

fn to_surface(m: &TriMesh, stem: &str, scale: f64) -> SurfaceMesh {
    let pos = m
        .positions
        .iter()
        .map(|p| P3::from(p.coords * scale))
        .collect();
    SurfaceMesh::from_triangles(pos, m.triangles.iter().copied(), stem)
}

fn mirrored(m: &TriMesh) -> TriMesh {
    TriMesh {
        positions: m
            .positions
            .iter()
            .map(|p| P3::new(-p.x, p.y, p.z))
            .collect(),
        triangles: m.triangles.iter().map(|t| [t[0], t[2], t[1]]).collect(),
    }
}

/// Generates the phantom.
pub fn generate(options: &PhantomOptions) -> Result<Phantom, PhantomError> {
    if !(1..=MAX_RESOLUTION).contains(&options.resolution) {
        return Err(PhantomError::Resolution {
            resolution: options.resolution,
        });
    }
    let density = (f64::from(options.resolution) / 2.0).sqrt();
    let var = Variation::from_seed(options.seed);
    let lay = layout::Layout::new(var);
    let bone_defs = bones::bones(&lay);

    // Bones: polygonize the left and midline parts, mirror the right ones.
    let meshes: Vec<Option<TriMesh>> = bone_defs
        .par_iter()
        .map(|b| {
            if b.mirror_of.is_some() {
                return None;
            }
            let (h, edge) = b.spacing();
            // Below the default resolution the lattice coarsens more slowly than the target
            // edge, so that thin processes survive.
            let lattice = h / density.max(1.0) * (1.0 / density.min(1.0)).powf(0.25);
            Some(polygonize(
                &b.sdf,
                &b.sdf.bounds(),
                &PolygonizeOptions {
                    h: lattice,
                    edge: edge / density,
                },
            ))
        })
        .collect();
    let mut bone_meshes: Vec<TriMesh> = Vec::with_capacity(bone_defs.len());
    for (i, b) in bone_defs.iter().enumerate() {
        let m = match (&meshes[i], b.mirror_of) {
            (Some(m), _) => m.clone(),
            (None, Some(src)) => {
                let j = bone_defs.iter().position(|x| x.stem == src).unwrap_or(i);
                mirrored(meshes[j].as_ref().unwrap_or(&TriMesh::default()))
            }
            (None, None) => TriMesh::default(),
        };
        bone_meshes.push(m);
    }

    // Muscles (left side built, right side mirrored).
    let find = |stem: &str| {
        bone_defs
            .iter()
            .find(|b| b.stem == stem)
            .map(|b| b.raw.clone())
    };
    let (Some(face), Some(jaw)) = (find("face"), find("mandible")) else {
        return Err(PhantomError::EmptyPart {
            part: "face".into(),
        });
    };
    let env = skin::envelope(&lay, &face, &jaw);
    let muscle_defs = muscles::muscles(&lay, &bone_defs, &env, density);
    let mut spheres = Vec::new();
    for m in &muscle_defs {
        for &(c, r) in &m.muscle.spheres {
            spheres.push((c, r));
            spheres.push((P3::new(-c.x, c.y, c.z), r));
        }
    }
    let muscle_sdfs = vec![sdf::Sdf::Spheres {
        set: std::sync::Arc::new(sweep::SphereSet::new(spheres, 12.0 * MM)),
    }];

    // Skin.
    let raw: Vec<sdf::Sdf> = bone_defs.iter().map(|b| b.raw.clone()).collect();
    let skin_sdf = skin::skin(&lay, &env, &raw, &muscle_sdfs);
    let skin_mesh = polygonize(
        &skin_sdf,
        &skin::skin_bounds(&skin_sdf, &lay),
        &PolygonizeOptions {
            h: H_SKIN / density,
            edge: EDGE_SKIN / density,
        },
    );

    // Assemble in manifest order.
    let s = var.scale;
    let mut parts: Vec<PhantomPart> = Vec::new();
    for (b, m) in bone_defs.iter().zip(&bone_meshes) {
        parts.push(PhantomPart {
            stem: b.stem.to_string(),
            role: b.role,
            side: Side::None,
            name: b.name.to_string(),
            mesh: to_surface(m, b.stem, s),
            attachments: Vec::new(),
            dirt: DirtReport::default(),
        });
    }
    for m in &muscle_defs {
        let base = m.role.name();
        for (side, mesh) in [
            (Side::Left, m.muscle.mesh.clone()),
            (Side::Right, mirrored(&m.muscle.mesh)),
        ] {
            let stem = format!("{base}-{}", side.name());
            let name = format!(
                "{} {}",
                if side == Side::Left { "Left" } else { "Right" },
                muscle_name(m.role)
            );
            let attachments = m
                .attachments
                .iter()
                .map(|a| {
                    if side == Side::Right {
                        a.replace("-left", "-right")
                    } else {
                        a.to_string()
                    }
                })
                .collect();
            parts.push(PhantomPart {
                mesh: to_surface(&mesh, &stem, s),
                stem,
                role: m.role,
                side,
                name,
                attachments,
                dirt: DirtReport::default(),
            });
        }
    }
    parts.push(PhantomPart {
        stem: "skin".into(),
        role: Role::Skin,
        side: Side::None,
        name: "Skin (head, neck and shoulders bust)".into(),
        mesh: to_surface(&skin_mesh, "skin", s),
        attachments: Vec::new(),
        dirt: DirtReport::default(),
    });
    parts.sort_by_key(|p| (p.role, p.side));
    for p in &parts {
        if p.mesh.faces.is_empty() {
            return Err(PhantomError::EmptyPart {
                part: p.stem.clone(),
            });
        }
    }
    if options.dirty {
        let mut rng = SplitMix64::new(options.seed ^ 0xD1E7_D1E7_D1E7_D1E7);
        for p in &mut parts {
            if let Some(plan) = dirt::plan(&p.stem) {
                let inside = interior_point(&p.stem, &lay).map(|q| P3::from(q.coords * s));
                let c = inside.unwrap_or_else(|| {
                    p.mesh
                        .bounds()
                        .map(|(a, b)| nalgebra::center(&a, &b))
                        .unwrap_or(P3::origin())
                });
                p.dirt = dirt::apply(&mut p.mesh, &plan, c, &mut rng);
            }
        }
    }
    let mut landmarks = lay.landmarks;
    scale_landmarks(&mut landmarks, s);
    Ok(Phantom {
        options: *options,
        variation: var,
        landmarks,
        parts,
    })
}

/// A point well inside a part that gets an inner shell.
fn interior_point(stem: &str, lay: &layout::Layout) -> Option<P3> {
    match stem {
        "cranium" => Some(lay.head.p(0.0, -19.5, 70.0)),
        "c4" => lay.vertebra("C4").map(|v| v.frame.o),
        _ => None,
    }
}

fn scale_landmarks(l: &mut Landmarks, s: f64) {
    l.c1_top_z *= s;
    l.c7_bottom_z *= s;
    l.mid_neck_z *= s;
    l.bust_bottom_z *= s;
    for p in l.vertebra_centres.iter_mut() {
        *p = P3::from(p.coords * s);
    }
    for p in [
        &mut l.condyles,
        &mut l.mastoid_tip_left,
        &mut l.jugular_notch,
        &mut l.laryngeal_prominence,
    ] {
        *p = P3::from(p.coords * s);
    }
}

fn muscle_name(role: Role) -> &'static str {
    match role {
        Role::Sternocleidomastoid => "sternocleidomastoid",
        Role::Sternohyoid => "sternohyoid",
        Role::Thyrohyoid => "thyrohyoid",
        Role::Trapezius => "trapezius (descending and transverse parts, neck portion)",
        _ => "muscle",
    }
}
