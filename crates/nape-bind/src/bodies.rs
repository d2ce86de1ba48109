//! The bodies a binding projects onto: rigid bones and cartilage (their cleaned surfaces, in
//! the body frame) and FE muscles (the boundary of their volume mesh, each boundary triangle
//! knowing its cell), each with an OBB tree.
//!
//! **Body frames.** At rest a rigid body's frame has its origin at the centre of the volume
//! its closed surface encloses (the centre of mass at uniform density) and its axes parallel
//! to the anatomy frame. Points stored "in the body frame" (`local`) are offsets from that
//! origin, in metres. The baked model uses the same frames.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use nape_manifest::{Role, RoleKind, Side};
use nape_mesh::SurfaceMesh;
use nape_spatial::{ClosestHit, ObbTree};
use nape_volume::{VolumeMesh, read_vtu};
use rayon::prelude::*;
use serde::Serialize;

use crate::anatomy::CleanAnatomy;
use crate::error::BindError;

/// A point, metres.
pub type Point = nalgebra::Point3<f64>;

/// A triangulated closed surface and its OBB tree, in one frame.
#[derive(Clone, Debug)]
pub struct Surface {
    /// Vertex positions.
    pub positions: Vec<Point>,
    /// Triangles, wound counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// The OBB tree over `triangles`.
    pub tree: ObbTree,
    /// Axis-aligned bounds of `positions`.
    pub bounds: (Point, Point),
}

impl Surface {
    /// A surface over `triangles` of `positions`.
    pub fn new(positions: Vec<Point>, triangles: Vec<[u32; 3]>) -> Result<Surface, String> {
        if triangles.is_empty() {
            return Err("the surface has no triangles".into());
        }
        let tree = ObbTree::from_triangles(&positions, &triangles).map_err(|e| e.to_string())?;
        let mut lo = Point::from([f64::INFINITY; 3]);
        let mut hi = Point::from([f64::NEG_INFINITY; 3]);
        for p in &positions {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        Ok(Surface {
            positions,
            triangles,
            tree,
            bounds: (lo, hi),
        })
    }

    /// The unit outward normal of triangle `t` (zero for a degenerate triangle).
    pub fn normal(&self, t: usize) -> Vector3<f64> {
        let [a, b, c] = self.triangles[t].map(|i| self.positions[i as usize]);
        (b - a)
            .cross(&(c - a))
            .try_normalize(0.0)
            .unwrap_or_default()
    }

    /// Whether `p` lies inside the closed surface. Outside the bounds it is not; when the
    /// closest point falls inside a triangle that triangle's side decides; on an edge or a
    /// corner, the parity of ray crossings along three fixed directions (majority vote).
    pub fn contains(&self, p: &Point) -> bool {
        let (lo, hi) = self.bounds;
        if (0..3).any(|k| p[k] < lo[k] || p[k] > hi[k]) {
            return false;
        }
        let Some(hit) = self.tree.closest_point(p) else {
            return false;
        };
        if hit.distance == 0.0 {
            return true;
        }
        if hit.barycentric.iter().all(|&b| b > 1e-6) {
            return (p - hit.point).dot(&self.normal(hit.triangle)) < 0.0;
        }
        const DIRS: [[f64; 3]; 3] = [
            [0.5773502691896258, 0.5773502691896258, 0.5773502691896258],
            [-0.2672612419124244, 0.5345224838248488, -0.8017837257372732],
            [0.8728715609439694, -0.4364357804719847, -0.2182178902359924],
        ];
        let votes = DIRS
            .iter()
            .filter(|d| self.crossings(p, &Vector3::from(**d)) % 2 == 1)
            .count();
        votes >= 2
    }

    /// How many times the ray from `p` along unit `dir` crosses the surface.
    fn crossings(&self, p: &Point, dir: &Vector3<f64>) -> usize {
        let (lo, hi) = self.bounds;
        let reach = (hi - lo).norm() * 2.0 + 1.0;
        let mut origin = *p;
        let mut count = 0;
        let step = 1e-9 * reach;
        while let Some(h) = self.tree.cast_ray(&origin, dir, reach) {
            count += 1;
            origin = h.point + dir * step;
            if count > self.triangles.len() {
                break;
            }
        }
        count
    }
}

/// What kind of body it is, with what the kind needs.
#[derive(Clone, Debug)]
pub enum BodyKind {
    /// A rigid bone or cartilage; its surface is stored in the body frame.
    Rigid {
        /// The body frame's origin in the anatomy frame at rest.
        origin: Point,
    },
    /// An FE muscle; its surface is the volume mesh's boundary, in the anatomy frame.
    Fe {
        /// The volume mesh.
        mesh: VolumeMesh,
        /// For each boundary triangle, the cell it is a face of.
        triangle_cell: Vec<u32>,
        /// The VTU it was read from.
        file: PathBuf,
    },
}

/// One body a binding may project onto.
#[derive(Clone, Debug)]
pub struct Body {
    /// Name (the cleaned file's stem: `C3`, `sternohyoid-left`).
    pub name: String,
    /// Anatomical role.
    pub role: Role,
    /// Side.
    pub side: Side,
    /// Rigid or FE, with what the kind needs.
    pub kind: BodyKind,
    /// The surface projected onto (body frame for rigid bodies, anatomy frame for FE).
    pub surface: Surface,
}

/// A closest point on a body, in the anatomy frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyHit {
    /// Distance from the query point, metres.
    pub distance: f64,
    /// The closest point, anatomy frame.
    pub point: Point,
    /// The surface triangle.
    pub triangle: usize,
    /// Barycentric coordinates on that triangle.
    pub barycentric: [f64; 3],
    /// Its unit outward normal.
    pub normal: Vector3<f64>,
}

impl Body {
    /// A rigid body from its closed surface (anatomy frame): the frame origin is the centre of
    /// the enclosed volume, and the tree is built in the body frame.
    pub fn rigid(name: &str, role: Role, side: Side, mesh: &SurfaceMesh) -> Result<Body, String> {
        let origin = mesh
            .volume_centroid()
            .ok_or("the surface encloses no volume (open or inverted)")?;
        let tris: Vec<[u32; 3]> = mesh.triangles().map(|(t, _)| t).collect();
        let local = mesh.positions.iter().map(|p| p - origin.coords).collect();
        Ok(Body {
            name: name.to_string(),
            role,
            side,
            kind: BodyKind::Rigid { origin },
            surface: Surface::new(local, tris)?,
        })
    }

    /// An FE body from its volume mesh: the surface is the mesh boundary (quads split along
    /// their 0–2 diagonal), each triangle remembering its cell.
    pub fn fe(
        name: &str,
        role: Role,
        side: Side,
        mesh: VolumeMesh,
        file: PathBuf,
    ) -> Result<Body, String> {
        mesh.check().map_err(|e| e.to_string())?;
        let mut triangles = Vec::new();
        let mut triangle_cell = Vec::new();
        for (face, cell) in mesh.boundary_faces() {
            let tris: &[[usize; 3]] = if face.len() == 4 {
                &[[0, 1, 2], [0, 2, 3]]
            } else {
                &[[0, 1, 2]]
            };
            for t in tris {
                triangles.push(t.map(|i| face[i]));
                triangle_cell.push(cell as u32);
            }
        }
        let surface = Surface::new(mesh.nodes.clone(), triangles)?;
        Ok(Body {
            name: name.to_string(),
            role,
            side,
            kind: BodyKind::Fe {
                mesh,
                triangle_cell,
                file,
            },
            surface,
        })
    }

    /// Whether this is an FE muscle.
    pub fn is_fe(&self) -> bool {
        matches!(self.kind, BodyKind::Fe { .. })
    }

    /// The offset from the anatomy frame to the surface's frame (the body frame origin for
    /// rigid bodies, zero for FE bodies).
    pub fn origin(&self) -> Vector3<f64> {
        match &self.kind {
            BodyKind::Rigid { origin } => origin.coords,
            BodyKind::Fe { .. } => Vector3::zeros(),
        }
    }

    /// A hit in the anatomy frame. Its normal is the triangle's when the closest point lies
    /// inside the triangle; on an edge or a corner (where the triangle reported is one of
    /// several with the same distance) it is the direction from the point to `q`, signed
    /// like the triangle's normal: the normal of the feature's Voronoi region.
    fn hit(&self, h: ClosestHit, q: &Point) -> BodyHit {
        let face = self.surface.normal(h.triangle);
        let offset = q - h.point;
        let normal = match offset.try_normalize(0.0) {
            Some(d) if h.barycentric.iter().any(|&b| b <= 1e-9) => {
                if d.dot(&face) < 0.0 {
                    -d
                } else {
                    d
                }
            }
            _ => face,
        };
        BodyHit {
            distance: h.distance,
            point: h.point + self.origin(),
            triangle: h.triangle,
            barycentric: h.barycentric,
            normal,
        }
    }

    /// The closest point of the body's surface to `p` (anatomy frame).
    pub fn closest(&self, p: &Point) -> Option<BodyHit> {
        let q = p - self.origin();
        self.surface.tree.closest_point(&q).map(|h| self.hit(h, &q))
    }

    /// The closest point within `max_dist` of `p` (anatomy frame).
    pub fn closest_within(&self, p: &Point, max_dist: f64) -> Option<BodyHit> {
        let q = p - self.origin();
        self.surface
            .tree
            .closest_point_within(&q, max_dist)
            .map(|h| self.hit(h, &q))
    }

    /// Where the open segment from `a` to `b` (anatomy frame) first enters or leaves the
    /// surface: the hit point with its triangle's outward normal, `distance` from `a`.
    pub fn first_crossing(&self, a: &Point, b: &Point) -> Option<BodyHit> {
        let o = a - self.origin();
        let dir = b - a;
        let h = self
            .surface
            .tree
            .cast_ray(&o, &dir, 1.0 - 1e-9)
            .filter(|h| h.t > 1e-9)?;
        Some(BodyHit {
            distance: h.t * dir.norm(),
            point: h.point + self.origin(),
            triangle: h.triangle,
            barycentric: h.barycentric,
            normal: self.surface.normal(h.triangle),
        })
    }

    /// The closest point to `p` (anatomy frame), within `max_dist`, on the triangles whose
    /// outward normal `accept`s; the normal reported is the triangle's.
    pub fn closest_facing(
        &self,
        p: &Point,
        max_dist: f64,
        accept: impl Fn(&Vector3<f64>) -> bool,
    ) -> Option<BodyHit> {
        let q = p - self.origin();
        let h = self
            .surface
            .tree
            .closest_point_within_where(&q, max_dist, |t| accept(&self.surface.normal(t)))?;
        Some(BodyHit {
            distance: h.distance,
            point: h.point + self.origin(),
            triangle: h.triangle,
            barycentric: h.barycentric,
            normal: self.surface.normal(h.triangle),
        })
    }

    /// Distance from `p` (anatomy frame) to the body's axis-aligned bounds (0 inside them):
    /// a lower bound on the distance to its surface.
    pub fn bounds_distance(&self, p: &Point) -> f64 {
        let q = p - self.origin();
        let (lo, hi) = self.surface.bounds;
        (lo - q).sup(&(q - hi)).sup(&Vector3::zeros()).norm()
    }

    /// Whether `p` (anatomy frame) is inside the body.
    pub fn contains(&self, p: &Point) -> bool {
        self.surface.contains(&(p - self.origin()))
    }
}

/// The frame of a rigid body, as written into binding files.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct FrameRecord {
    /// Body name.
    pub body: String,
    /// Origin of the body frame in the anatomy frame at rest, metres (axes are the anatomy
    /// frame's).
    pub origin: [f64; 3],
}

/// Every body of a cleaned anatomy that a binding can use: the rigid ones, and the FE
/// muscles whose volume meshes were given.
#[derive(Clone, Debug)]
pub struct Bodies {
    /// The bodies, in manifest order.
    pub list: Vec<Body>,
}

impl Bodies {
    /// Rigid bodies from the anatomy and, when `volumes` is given, an FE body for every
    /// muscle from `<volumes>/<muscle>.vtu` (a missing file is an error).
    pub fn load(anatomy: &CleanAnatomy, volumes: Option<&Path>) -> Result<Bodies, BindError> {
        // Trees are built in parallel, one body per task; the list keeps manifest order.
        let list = anatomy
            .bodies
            .par_iter()
            .filter_map(|b| match b.role.kind() {
                RoleKind::Rigid => Some(Body::rigid(&b.name, b.role, b.side, &b.surface).map_err(
                    |message| BindError::Input {
                        path: b.file.clone(),
                        message,
                    },
                )),
                RoleKind::Muscle => {
                    let file = volumes?.join(format!("{}.vtu", b.name));
                    Some(fe_body(&b.name, b.role, b.side, &file))
                }
                RoleKind::Skin | RoleKind::Unused => None,
            })
            .collect::<Result<Vec<Body>, BindError>>()?;
        Ok(Bodies { list })
    }

    /// The body called `name`.
    pub fn get(&self, name: &str) -> Option<&Body> {
        self.list.iter().find(|b| b.name == name)
    }

    /// The rigid bodies' frames.
    pub fn frames(&self) -> Vec<FrameRecord> {
        self.list
            .iter()
            .filter_map(|b| match &b.kind {
                BodyKind::Rigid { origin } => Some(FrameRecord {
                    body: b.name.clone(),
                    origin: [origin.x, origin.y, origin.z],
                }),
                BodyKind::Fe { .. } => None,
            })
            .collect()
    }
}

/// Reads an FE muscle's volume mesh and builds the tree of its boundary.
fn fe_body(name: &str, role: Role, side: Side, file: &Path) -> Result<Body, BindError> {
    let input = |message: String| BindError::Input {
        path: file.to_path_buf(),
        message,
    };
    let bytes = std::fs::read(file).map_err(|e| {
        input(if e.kind() == std::io::ErrorKind::NotFound {
            format!("no volume mesh for muscle `{name}` (run nape-volume first)")
        } else {
            e.to_string()
        })
    })?;
    let (mesh, _) = read_vtu(&bytes).map_err(|e| input(e.to_string()))?;
    Body::fe(name, role, side, mesh, file.to_path_buf()).map_err(input)
}
