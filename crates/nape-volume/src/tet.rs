//! Tetrahedralization of a closed surface with TetGen (through `tetgen-sys`).

use nape_mesh::SurfaceMesh;
use nape_mesh::topology::MeshQuality;
use tetgen_sys::isolate::Worker;
use tetgen_sys::{Plc, Switches};

use crate::check::check_solid_surface;
use crate::error::VolumeError;
use crate::mesh::{Cell, CellKind, Point, VolumeMesh};
use crate::quality::cell_volume;

/// Where TetGen runs.
#[derive(Clone, Debug, Default)]
pub enum TetRunner {
    /// In this process. The surface checks run first, but an input that still trips one of
    /// TetGen's assertions aborts the process.
    #[default]
    InProcess,
    /// In a child process started from this worker (see [`tetgen_sys::isolate`]): an abort
    /// becomes an error.
    Isolated(Worker),
}

/// Options for [`tetrahedralize`].
#[derive(Clone, Debug)]
pub struct TetOptions {
    /// Maximum tet volume in m³ (paper: 1000 mm³ = 1e-6 m³).
    pub max_volume_m3: Option<f64>,
    /// Maximum radius-edge ratio (paper: 2.0).
    pub radius_edge: Option<f64>,
    /// Minimum dihedral angle in degrees (TetGen's default 0 when `None`).
    pub min_dihedral_deg: Option<f64>,
    /// Keep the surface triangles as they are (TetGen `-Y`), so the volume mesh's boundary
    /// is exactly the input surface.
    pub preserve_surface: bool,
    /// The body id given to every tet.
    pub body: i32,
    /// Where TetGen runs.
    pub runner: TetRunner,
}

impl Default for TetOptions {
    fn default() -> Self {
        TetOptions {
            max_volume_m3: Some(1e-6),
            radius_edge: Some(2.0),
            min_dihedral_deg: None,
            preserve_surface: true,
            body: 0,
            runner: TetRunner::InProcess,
        }
    }
}

/// The result of [`tetrahedralize`].
#[derive(Clone, Debug)]
pub struct TetOutcome {
    /// The tetrahedral mesh (positive tets in VTK order).
    pub mesh: VolumeMesh,
    /// The input surface's assessment, including its enclosed volume.
    pub surface: MeshQuality,
    /// The TetGen switches used (on coordinates shifted to the surface's centre and scaled
    /// by [`TetOutcome::scale`]).
    pub switches: String,
    /// The factor TetGen's coordinates were scaled by (1 / bounding-box diagonal in m).
    pub scale: f64,
}

/// Checks `surface` (closed, manifold, outward, no self-intersections) and fills it with
/// tetrahedra.
///
/// Coordinates are shifted to the bounding-box centre and scaled to unit diagonal before
/// TetGen sees them (volumes scale accordingly), which keeps TetGen's tolerances meaningful
/// for any unit; the result is mapped back, and input vertices keep their exact coordinates.
pub fn tetrahedralize(surface: &SurfaceMesh, opts: &TetOptions) -> Result<TetOutcome, VolumeError> {
    if let Some(v) = opts.max_volume_m3
        && !(v.is_finite() && v > 0.0)
    {
        return Err(VolumeError::InvalidOption(format!(
            "max volume must be positive, got {v}"
        )));
    }
    if let Some(r) = opts.radius_edge
        && !(r.is_finite() && r >= 1.0)
    {
        return Err(VolumeError::InvalidOption(format!(
            "radius-edge ratio must be at least 1.0, got {r}"
        )));
    }
    let quality = check_solid_surface(surface)?;
    let tri = surface.triangulated();
    let (lo, hi) = tri
        .bounds()
        .ok_or(VolumeError::Defect(nape_mesh::MeshDefect::Empty))?;
    let centre = nalgebra::center(&lo, &hi);
    let diag = (hi - lo).norm();
    if diag.is_nan() || diag <= 0.0 {
        return Err(VolumeError::Degenerate(tri.face_count()));
    }
    let scale = 1.0 / diag;
    let to_local = |p: &Point| {
        let q = (p - centre) * scale;
        [q.x, q.y, q.z]
    };
    let local: Vec<[f64; 3]> = tri.positions.iter().map(to_local).collect();
    let triangles: Vec<[u32; 3]> = tri.faces.iter().map(|f| [f[0], f[1], f[2]]).collect();
    let plc = Plc::from_triangles(local.clone(), &triangles);
    let switches = Switches {
        max_volume: opts.max_volume_m3.map(|v| v * scale.powi(3)),
        radius_edge: opts.radius_edge,
        min_dihedral_deg: opts.min_dihedral_deg,
        preserve_surface: opts.preserve_surface,
        ..Switches::default()
    };
    let out = match &opts.runner {
        TetRunner::InProcess => tetgen_sys::tetrahedralize(&plc, &switches)?,
        TetRunner::Isolated(worker) => {
            tetgen_sys::isolate::tetrahedralize_isolated(&plc, &switches, worker)?
        }
    };

    // Map back; input vertices that TetGen kept in place get their exact coordinates.
    let mut nodes: Vec<Point> = out
        .points
        .iter()
        .map(|q| centre + nalgebra::Vector3::new(q[0], q[1], q[2]) / scale)
        .collect();
    for (i, q) in out.points.iter().enumerate().take(local.len()) {
        let l = local[i];
        if (q[0] - l[0]).abs() + (q[1] - l[1]).abs() + (q[2] - l[2]).abs() < 1e-14 {
            nodes[i] = tri.positions[i];
        }
    }
    let mut cells = Vec::with_capacity(out.tets.len());
    for (ti, t) in out.tets.iter().enumerate() {
        let mut n = *t;
        let p = n.map(|i| nodes[i as usize]);
        let v = cell_volume(CellKind::Tet4, &p);
        if v < 0.0 {
            n.swap(1, 2);
        }
        if v == 0.0 || !v.is_finite() {
            return Err(VolumeError::BadTetgenOutput(format!(
                "tetrahedron {ti} is flat"
            )));
        }
        let region = if out.attributes_per_tet > 0 {
            out.tet_attributes[ti * out.attributes_per_tet] as i32
        } else {
            0
        };
        let cell = Cell::new(CellKind::Tet4, &n, region, opts.body)
            .ok_or_else(|| VolumeError::BadTetgenOutput("wrong node count".into()))?;
        cells.push(cell);
    }
    let mut mesh = VolumeMesh {
        nodes,
        cells,
        body_names: Vec::new(),
    };
    mesh.remove_unused_nodes();
    mesh.check()
        .map_err(|e| VolumeError::BadTetgenOutput(e.to_string()))?;
    Ok(TetOutcome {
        mesh,
        surface: quality,
        switches: switches.to_switch_string(),
        scale,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::quality::{mesh_quality, summarize};
    use nape_mesh::Point as SPoint;

    /// A UV sphere of radius r (closed, outward).
    pub(crate) fn sphere(r: f64, rings: usize, segments: usize) -> SurfaceMesh {
        let mut pos = vec![SPoint::new(0.0, 0.0, r)];
        for i in 1..rings {
            let th = std::f64::consts::PI * i as f64 / rings as f64;
            for j in 0..segments {
                let ph = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
                pos.push(SPoint::new(
                    r * th.sin() * ph.cos(),
                    r * th.sin() * ph.sin(),
                    r * th.cos(),
                ));
            }
        }
        pos.push(SPoint::new(0.0, 0.0, -r));
        let s = segments as u32;
        let ring = |i: u32, j: u32| 1 + i * s + (j % s);
        let south = pos.len() as u32 - 1;
        let mut tris = Vec::new();
        for j in 0..s {
            tris.push([0, ring(0, j), ring(0, j + 1)]);
        }
        for i in 0..(rings as u32 - 2) {
            for j in 0..s {
                tris.push([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)]);
                tris.push([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]);
            }
        }
        for j in 0..s {
            tris.push([
                south,
                ring(rings as u32 - 2, j + 1),
                ring(rings as u32 - 2, j),
            ]);
        }
        SurfaceMesh::from_triangles(pos, tris, "sphere")
    }

    #[test]
    fn sphere_volume_is_kept_and_tets_are_bounded() {
        // A 20 mm sphere far from the origin, like anatomy in BodyParts3D's frame.
        let mut s = sphere(0.02, 16, 32);
        for p in &mut s.positions {
            p.coords += nalgebra::Vector3::new(0.1, -0.2, 1.4);
        }
        let opts = TetOptions {
            max_volume_m3: Some(1e-7),
            ..TetOptions::default()
        };
        let out = tetrahedralize(&s, &opts).unwrap();
        let q = mesh_quality(&out.mesh);
        let sum = summarize(&out.mesh, &q);
        let rel = (sum.volume_m3 - out.surface.volume_m3).abs() / out.surface.volume_m3;
        assert!(rel < 1e-9, "volume off by {rel}");
        assert!(
            sum.max_volume_m3 <= 1e-7 * (1.0 + 1e-9),
            "{}",
            sum.max_volume_m3
        );
        assert!(sum.min_scaled_jacobian > 0.0);
        assert!(sum.max_radius_edge.unwrap() < 4.0);
        // -Y keeps the surface: the boundary is exactly the input triangles.
        assert_eq!(out.mesh.boundary_faces().len(), s.face_count());
        assert!(out.mesh.cells.len() > 100);
    }

    #[test]
    fn inverted_open_and_crossing_surfaces_are_refused() {
        let mut inv = sphere(0.01, 8, 12);
        for f in &mut inv.faces {
            f.reverse();
        }
        assert!(matches!(
            tetrahedralize(&inv, &TetOptions::default()),
            Err(VolumeError::Inverted { .. })
        ));
        let mut open = sphere(0.01, 8, 12);
        open.faces.pop();
        open.face_groups.pop();
        assert!(matches!(
            tetrahedralize(&open, &TetOptions::default()),
            Err(VolumeError::OpenSurface { edges: 3, loops: 1 })
        ));
        let mut two = sphere(0.01, 8, 12);
        let mut other = sphere(0.01, 8, 12);
        for p in &mut other.positions {
            p.x += 0.01;
        }
        two.append(&other);
        assert!(matches!(
            tetrahedralize(&two, &TetOptions::default()),
            Err(VolumeError::SelfIntersecting { .. })
        ));
    }
}
