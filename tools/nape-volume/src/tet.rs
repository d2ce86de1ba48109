//! Tetrahedralization of a closed surface with TetGen (through `tetgen-sys`): the surface
//! is checked with [`nape_volume::check_solid_surface`], handed to TetGen as a [`Plc`], and
//! TetGen's [`TetMesh`](tetgen_sys::TetMesh) comes back as a checked [`VolumeMesh`].
//!
//! This lives in the tool, not in the `nape-volume` library, so that only `tetgen-sys` and
//! this tool carry TetGen's AGPL-3.0-or-later.

use nape_mesh::SurfaceMesh;
use nape_mesh::topology::MeshQuality;
use nape_volume::quality::cell_volume;
use nape_volume::{Cell, CellKind, Point, VolumeError, VolumeMesh, check_solid_surface};
use tetgen_sys::isolate::Worker;
use tetgen_sys::{Plc, Switches, TetgenError};

/// Why [`tetrahedralize`] made no mesh.
#[derive(Debug, thiserror::Error)]
pub enum TetError {
    /// An option is out of range.
    #[error("invalid option: {0}")]
    InvalidOption(String),
    /// The surface does not bound a solid (open, inverted, self-intersecting, ...).
    #[error(transparent)]
    Surface(#[from] VolumeError),
    /// TetGen failed or aborted.
    #[error("{0}")]
    Tetgen(#[from] TetgenError),
    /// TetGen returned a mesh that fails nape's checks.
    #[error("TetGen returned an unusable mesh: {0}")]
    BadOutput(String),
}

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
pub fn tetrahedralize(surface: &SurfaceMesh, opts: &TetOptions) -> Result<TetOutcome, TetError> {
    if let Some(v) = opts.max_volume_m3
        && !(v.is_finite() && v > 0.0)
    {
        return Err(TetError::InvalidOption(format!(
            "max volume must be positive, got {v}"
        )));
    }
    if let Some(r) = opts.radius_edge
        && !(r.is_finite() && r >= 1.0)
    {
        return Err(TetError::InvalidOption(format!(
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
        return Err(VolumeError::Degenerate(tri.face_count()).into());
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
            return Err(TetError::BadOutput(format!("tetrahedron {ti} is flat")));
        }
        let region = if out.attributes_per_tet > 0 {
            out.tet_attributes[ti * out.attributes_per_tet] as i32
        } else {
            0
        };
        let cell = Cell::new(CellKind::Tet4, &n, region, opts.body)
            .ok_or_else(|| TetError::BadOutput("wrong node count".into()))?;
        cells.push(cell);
    }
    let mut mesh = VolumeMesh {
        nodes,
        cells,
        body_names: Vec::new(),
    };
    mesh.remove_unused_nodes();
    mesh.check()
        .map_err(|e| TetError::BadOutput(e.to_string()))?;
    Ok(TetOutcome {
        mesh,
        surface: quality,
        switches: switches.to_switch_string(),
        scale,
    })
}
