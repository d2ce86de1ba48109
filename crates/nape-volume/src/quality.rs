//! Element quality: volume, scaled Jacobian at every corner, aspect (edge) ratio, and for
//! tets the radius-edge ratio and dihedral angles; summary statistics and histograms.
//!
//! Definitions (as in Sandia's Verdict library, on which ParaView's quality filter is based):
//! - **Scaled Jacobian at a corner**: the determinant of the three unit edge vectors leaving
//!   the corner (in the cell's right-handed order), normalised so the ideal cell gives 1: a
//!   cube for hexes, a right prism over an equilateral triangle for wedges (divided by
//!   sin 60°), a regular tetrahedron for tets (multiplied by √2). Negative means inverted.
//! - **Aspect ratio**: longest edge over shortest edge (1 for the ideal cell).
//! - **Radius-edge ratio** (tets): circumradius over shortest edge, TetGen's `-q` measure
//!   (√6/4 ≈ 0.612 for a regular tet).
//! - **Dihedral angles** (tets): the six angles between the faces meeting at each edge.
//! - **Volume**: the integral of the Jacobian determinant over the reference cell (exact for
//!   trilinear hexes and linear wedges with Gauss quadrature; exact for tets).

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use crate::mesh::{Cell, CellKind, Point, VolumeMesh};

/// Quality of one cell.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CellQuality {
    /// Volume in m³ (negative for an inverted cell).
    pub volume_m3: f64,
    /// The smallest corner scaled Jacobian.
    pub min_scaled_jacobian: f64,
    /// Longest over shortest edge.
    pub aspect_ratio: f64,
    /// Circumradius over shortest edge (tets only).
    pub radius_edge: Option<f64>,
    /// Smallest dihedral angle in degrees (tets only).
    pub min_dihedral_deg: Option<f64>,
    /// Largest dihedral angle in degrees (tets only).
    pub max_dihedral_deg: Option<f64>,
}

fn det3(a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>) -> f64 {
    a.dot(&b.cross(&c))
}

fn scaled(a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>) -> f64 {
    let l = a.norm() * b.norm() * c.norm();
    if l > 0.0 { det3(a, b, c) / l } else { 0.0 }
}

/// The (corner, three neighbours) triples of each kind, neighbours in right-handed order.
fn corner_frames(kind: CellKind) -> &'static [[usize; 4]] {
    match kind {
        CellKind::Tet4 => &[[0, 1, 2, 3], [1, 2, 0, 3], [2, 0, 1, 3], [3, 0, 2, 1]],
        CellKind::Wedge6 => &[
            [0, 2, 1, 3],
            [1, 0, 2, 4],
            [2, 1, 0, 5],
            [3, 4, 5, 0],
            [4, 5, 3, 1],
            [5, 3, 4, 2],
        ],
        CellKind::Hex8 => &[
            [0, 1, 3, 4],
            [1, 2, 0, 5],
            [2, 3, 1, 6],
            [3, 0, 2, 7],
            [4, 7, 5, 0],
            [5, 4, 6, 1],
            [6, 5, 7, 2],
            [7, 6, 4, 3],
        ],
    }
}

/// The normalisation that makes the ideal cell's corners 1.
fn corner_scale(kind: CellKind) -> f64 {
    match kind {
        CellKind::Tet4 => std::f64::consts::SQRT_2,
        CellKind::Wedge6 => 2.0 / 3f64.sqrt(),
        CellKind::Hex8 => 1.0,
    }
}

/// The scaled Jacobian at every corner of a cell given its node positions (VTK order).
pub fn corner_scaled_jacobians(kind: CellKind, p: &[Point]) -> Vec<f64> {
    let s = corner_scale(kind);
    corner_frames(kind)
        .iter()
        .map(|&[c, a, b, d]| s * scaled(p[a] - p[c], p[b] - p[c], p[d] - p[c]))
        .collect()
}

/// Volume of a cell by Gauss quadrature of its Jacobian determinant (exact for linear cells).
pub fn cell_volume(kind: CellKind, p: &[Point]) -> f64 {
    match kind {
        CellKind::Tet4 => det3(p[1] - p[0], p[2] - p[0], p[3] - p[0]) / 6.0,
        CellKind::Hex8 => {
            let g = 0.5 / 3f64.sqrt();
            let pts = [0.5 - g, 0.5 + g];
            let mut v = 0.0;
            for &u in &pts {
                for &w in &pts {
                    for &t in &pts {
                        v += 0.125 * hex_jacobian(p, u, w, t).determinant();
                    }
                }
            }
            v
        }
        CellKind::Wedge6 => {
            // Degree-2 triangle rule (weights 1/6 each on the reference triangle of area
            // 1/2) times the 2-point Gauss rule along the prism axis.
            let g = 0.5 / 3f64.sqrt();
            let tri = [
                (1.0 / 6.0, 1.0 / 6.0),
                (2.0 / 3.0, 1.0 / 6.0),
                (1.0 / 6.0, 2.0 / 3.0),
            ];
            let mut v = 0.0;
            for &(r, s) in &tri {
                for &t in &[0.5 - g, 0.5 + g] {
                    v += (1.0 / 6.0) * 0.5 * wedge_jacobian(p, r, s, t).determinant();
                }
            }
            // VTK's wedge winds its first triangle away from the second: flip the sign so
            // a valid wedge has positive volume.
            -v
        }
    }
}

/// Jacobian of the trilinear hex map at reference point (u, v, w) in [0,1]³.
fn hex_jacobian(p: &[Point], u: f64, v: f64, w: f64) -> Matrix3<f64> {
    let x = |i: usize| p[i].coords;
    let du = (x(1) - x(0)) * (1.0 - v) * (1.0 - w)
        + (x(2) - x(3)) * v * (1.0 - w)
        + (x(5) - x(4)) * (1.0 - v) * w
        + (x(6) - x(7)) * v * w;
    let dv = (x(3) - x(0)) * (1.0 - u) * (1.0 - w)
        + (x(2) - x(1)) * u * (1.0 - w)
        + (x(7) - x(4)) * (1.0 - u) * w
        + (x(6) - x(5)) * u * w;
    let dw = (x(4) - x(0)) * (1.0 - u) * (1.0 - v)
        + (x(5) - x(1)) * u * (1.0 - v)
        + (x(6) - x(2)) * u * v
        + (x(7) - x(3)) * (1.0 - u) * v;
    Matrix3::from_columns(&[du, dv, dw])
}

/// Jacobian of the linear wedge map at (r, s) on the triangle and t in [0,1] along the axis.
fn wedge_jacobian(p: &[Point], r: f64, s: f64, t: f64) -> Matrix3<f64> {
    let x = |i: usize| p[i].coords;
    let bottom = |a: usize, b: usize| x(b) - x(a);
    let dr = bottom(0, 1) * (1.0 - t) + bottom(3, 4) * t;
    let ds = bottom(0, 2) * (1.0 - t) + bottom(3, 5) * t;
    let q = 1.0 - r - s;
    let dt = (x(3) - x(0)) * q + (x(4) - x(1)) * r + (x(5) - x(2)) * s;
    Matrix3::from_columns(&[dr, ds, dt])
}

/// Circumradius of a tet (infinite for a flat one).
fn tet_circumradius(p: &[Point]) -> f64 {
    let a = p[1] - p[0];
    let b = p[2] - p[0];
    let c = p[3] - p[0];
    let d = 2.0 * det3(a, b, c);
    if d == 0.0 {
        return f64::INFINITY;
    }
    let num = a.norm_squared() * b.cross(&c)
        + b.norm_squared() * c.cross(&a)
        + c.norm_squared() * a.cross(&b);
    num.norm() / d.abs()
}

/// The six dihedral angles of a tet in degrees (one per edge).
pub fn tet_dihedral_angles_deg(p: &[Point]) -> [f64; 6] {
    let pairs = [
        [0, 1, 2, 3],
        [0, 2, 1, 3],
        [0, 3, 1, 2],
        [1, 2, 0, 3],
        [1, 3, 0, 2],
        [2, 3, 0, 1],
    ];
    pairs.map(|[i, j, k, l]| {
        let e = p[j] - p[i];
        let e2 = e.norm_squared();
        if e2 == 0.0 {
            return 0.0;
        }
        let perp = |q: Point| {
            let w = q - p[i];
            w - e * (w.dot(&e) / e2)
        };
        let (u, v) = (perp(p[k]), perp(p[l]));
        let (nu, nv) = (u.norm(), v.norm());
        if nu == 0.0 || nv == 0.0 {
            return 0.0;
        }
        (u.dot(&v) / (nu * nv)).clamp(-1.0, 1.0).acos().to_degrees()
    })
}

/// Quality of one cell given its node positions in VTK order.
pub fn quality_of(kind: CellKind, p: &[Point]) -> CellQuality {
    let sj = corner_scaled_jacobians(kind, p)
        .into_iter()
        .fold(f64::INFINITY, f64::min);
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for &[a, b] in kind.edges() {
        let l = (p[b] - p[a]).norm();
        lo = lo.min(l);
        hi = hi.max(l);
    }
    let aspect_ratio = if lo > 0.0 { hi / lo } else { f64::INFINITY };
    let (radius_edge, min_d, max_d) = if kind == CellKind::Tet4 {
        let re = if lo > 0.0 {
            tet_circumradius(p) / lo
        } else {
            f64::INFINITY
        };
        let d = tet_dihedral_angles_deg(p);
        (
            Some(re),
            Some(d.iter().copied().fold(f64::INFINITY, f64::min)),
            Some(d.iter().copied().fold(0.0, f64::max)),
        )
    } else {
        (None, None, None)
    };
    CellQuality {
        volume_m3: cell_volume(kind, p),
        min_scaled_jacobian: sj,
        aspect_ratio,
        radius_edge,
        min_dihedral_deg: min_d,
        max_dihedral_deg: max_d,
    }
}

/// Quality of one cell of `mesh`.
pub fn cell_quality(mesh: &VolumeMesh, cell: &Cell) -> CellQuality {
    quality_of(cell.kind, &mesh.cell_points(cell))
}

/// The quality of every cell of `mesh`, in cell order.
pub fn mesh_quality(mesh: &VolumeMesh) -> Vec<CellQuality> {
    mesh.cells.iter().map(|c| cell_quality(mesh, c)).collect()
}

/// A histogram with equal-width bins over `[lo, hi)`, plus counts below and above.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Histogram {
    /// Lower edge of the first bin.
    pub lo: f64,
    /// Upper edge of the last bin.
    pub hi: f64,
    /// Counts per bin.
    pub counts: Vec<u64>,
    /// Values below `lo`.
    pub below: u64,
    /// Values at or above `hi` (non-finite values count here).
    pub above: u64,
}

impl Histogram {
    /// A histogram of `values` with `bins` bins over `[lo, hi)`.
    pub fn new(values: impl IntoIterator<Item = f64>, lo: f64, hi: f64, bins: usize) -> Self {
        let mut h = Histogram {
            lo,
            hi,
            counts: vec![0; bins.max(1)],
            below: 0,
            above: 0,
        };
        let n = h.counts.len();
        let w = (hi - lo) / n as f64;
        for v in values {
            if v < lo {
                h.below += 1;
            } else if v >= hi || !v.is_finite() {
                h.above += 1;
            } else {
                let i = (((v - lo) / w) as usize).min(n - 1);
                h.counts[i] += 1;
            }
        }
        h
    }

    /// Total number of values counted.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum::<u64>() + self.below + self.above
    }
}

/// Minimum, maximum and mean of a set of values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stats {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Arithmetic mean.
    pub mean: f64,
}

impl Stats {
    /// Statistics of `values`, or `None` when there are none.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let (mut min, mut max, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
        for v in values {
            min = min.min(v);
            max = max.max(v);
            sum += v;
            n += 1;
        }
        (n > 0).then(|| Stats {
            min,
            max,
            mean: sum / n as f64,
        })
    }
}

/// Element counts by type, as they appear in reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ElementCounts {
    /// Tetrahedra.
    pub tetra: usize,
    /// Wedges (triangular prisms).
    pub wedge: usize,
    /// Hexahedra.
    pub hexahedron: usize,
    /// All cells.
    pub total: usize,
}

impl ElementCounts {
    /// The counts of `mesh`.
    pub fn of(mesh: &VolumeMesh) -> Self {
        ElementCounts {
            tetra: mesh.count(CellKind::Tet4),
            wedge: mesh.count(CellKind::Wedge6),
            hexahedron: mesh.count(CellKind::Hex8),
            total: mesh.cells.len(),
        }
    }
}

/// Histograms of the main measures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Histograms {
    /// Minimum corner scaled Jacobian per cell, 10 bins over [0, 1) (above: exactly 1).
    pub min_scaled_jacobian: Histogram,
    /// Aspect ratio per cell, 10 bins over [1, 6).
    pub aspect_ratio: Histogram,
    /// Radius-edge ratio per tet, 10 bins over [0.6, 2.6).
    pub radius_edge: Option<Histogram>,
    /// Every dihedral angle of every tet in degrees, 18 bins over [0, 180).
    pub dihedral_deg: Option<Histogram>,
    /// Volume per cell in m³, 10 bins between the smallest and largest volume.
    pub volume_m3: Histogram,
}

/// The summary written into reports.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct QualitySummary {
    /// Element counts per type.
    pub elements: ElementCounts,
    /// Number of nodes.
    pub nodes: usize,
    /// Total volume in m³.
    pub volume_m3: f64,
    /// Smallest cell volume in m³.
    pub min_volume_m3: f64,
    /// Largest cell volume in m³.
    pub max_volume_m3: f64,
    /// Smallest corner scaled Jacobian over all cells.
    pub min_scaled_jacobian: f64,
    /// Mean over cells of the per-cell minimum scaled Jacobian.
    pub mean_scaled_jacobian: f64,
    /// Largest aspect ratio.
    pub max_aspect_ratio: f64,
    /// Mean aspect ratio.
    pub mean_aspect_ratio: f64,
    /// Largest radius-edge ratio over the tets (absent without tets).
    pub max_radius_edge: Option<f64>,
    /// Mean radius-edge ratio over the tets.
    pub mean_radius_edge: Option<f64>,
    /// Smallest dihedral angle over the tets, degrees.
    pub min_dihedral_deg: Option<f64>,
    /// Largest dihedral angle over the tets, degrees.
    pub max_dihedral_deg: Option<f64>,
    /// Cells whose minimum scaled Jacobian is not positive (inverted or flat).
    pub inverted_elements: usize,
    /// Histograms.
    pub histograms: Histograms,
}

/// Summarises per-cell qualities of `mesh` (from [`mesh_quality`]).
pub fn summarize(mesh: &VolumeMesh, q: &[CellQuality]) -> QualitySummary {
    let nan = f64::NAN;
    let vol = Stats::of(q.iter().map(|c| c.volume_m3));
    let sj = Stats::of(q.iter().map(|c| c.min_scaled_jacobian));
    let ar = Stats::of(q.iter().map(|c| c.aspect_ratio));
    let re = Stats::of(q.iter().filter_map(|c| c.radius_edge));
    let dmin = Stats::of(q.iter().filter_map(|c| c.min_dihedral_deg));
    let dmax = Stats::of(q.iter().filter_map(|c| c.max_dihedral_deg));
    let tets: Vec<&Cell> = mesh
        .cells
        .iter()
        .filter(|c| c.kind == CellKind::Tet4)
        .collect();
    let (vlo, vhi) = vol.map_or((0.0, 1.0), |s| (s.min, s.max));
    let vhi_open = if vhi > vlo {
        vhi + (vhi - vlo) * 1e-9
    } else {
        vlo.abs().max(1e-30) * 2.0
    };
    QualitySummary {
        elements: ElementCounts::of(mesh),
        nodes: mesh.nodes.len(),
        volume_m3: q.iter().map(|c| c.volume_m3).sum(),
        min_volume_m3: vol.map_or(nan, |s| s.min),
        max_volume_m3: vol.map_or(nan, |s| s.max),
        min_scaled_jacobian: sj.map_or(nan, |s| s.min),
        mean_scaled_jacobian: sj.map_or(nan, |s| s.mean),
        max_aspect_ratio: ar.map_or(nan, |s| s.max),
        mean_aspect_ratio: ar.map_or(nan, |s| s.mean),
        max_radius_edge: re.map(|s| s.max),
        mean_radius_edge: re.map(|s| s.mean),
        min_dihedral_deg: dmin.map(|s| s.min),
        max_dihedral_deg: dmax.map(|s| s.max),
        inverted_elements: q
            .iter()
            .filter(|c| c.min_scaled_jacobian.is_nan() || c.min_scaled_jacobian <= 0.0)
            .count(),
        histograms: Histograms {
            min_scaled_jacobian: Histogram::new(
                q.iter().map(|c| c.min_scaled_jacobian),
                0.0,
                1.0,
                10,
            ),
            aspect_ratio: Histogram::new(q.iter().map(|c| c.aspect_ratio), 1.0, 6.0, 10),
            radius_edge: (!tets.is_empty())
                .then(|| Histogram::new(q.iter().filter_map(|c| c.radius_edge), 0.6, 2.6, 10)),
            dihedral_deg: (!tets.is_empty()).then(|| {
                Histogram::new(
                    tets.iter()
                        .flat_map(|c| tet_dihedral_angles_deg(&mesh.cell_points(c))),
                    0.0,
                    180.0,
                    18,
                )
            }),
            volume_m3: Histogram::new(q.iter().map(|c| c.volume_m3), vlo, vhi_open, 10),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(a: &[[f64; 3]]) -> Vec<Point> {
        a.iter().map(|p| Point::new(p[0], p[1], p[2])).collect()
    }

    fn cube() -> Vec<Point> {
        pts(&[
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1.0, 1.0, 1.0],
            [0.0, 1.0, 1.0],
        ])
    }

    #[test]
    fn ideal_cells_score_one() {
        let q = quality_of(CellKind::Hex8, &cube());
        assert!((q.min_scaled_jacobian - 1.0).abs() < 1e-12);
        assert!((q.volume_m3 - 1.0).abs() < 1e-12);
        assert!((q.aspect_ratio - 1.0).abs() < 1e-12);

        let h = 3f64.sqrt() / 2.0;
        // VTK wedge: first triangle wound away from the second.
        let w = pts(&[
            [0.0, 0.0, 0.0],
            [0.5, h, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.5, h, 1.0],
            [1.0, 0.0, 1.0],
        ]);
        let q = quality_of(CellKind::Wedge6, &w);
        assert!((q.min_scaled_jacobian - 1.0).abs() < 1e-12, "{q:?}");
        assert!((q.volume_m3 - h / 2.0).abs() < 1e-12);

        let t = pts(&[
            [1.0, 1.0, 1.0],
            [1.0, -1.0, -1.0],
            [-1.0, 1.0, -1.0],
            [-1.0, -1.0, 1.0],
        ]);
        let t = if cell_volume(CellKind::Tet4, &t) < 0.0 {
            vec![t[0], t[2], t[1], t[3]]
        } else {
            t
        };
        let q = quality_of(CellKind::Tet4, &t);
        assert!((q.min_scaled_jacobian - 1.0).abs() < 1e-12, "{q:?}");
        assert!((q.radius_edge.unwrap() - 6f64.sqrt() / 4.0).abs() < 1e-12);
        let d = (1.0f64 / 3.0).acos().to_degrees();
        assert!((q.min_dihedral_deg.unwrap() - d).abs() < 1e-9);
        assert!((q.max_dihedral_deg.unwrap() - d).abs() < 1e-9);
        assert!((q.volume_m3 - 8.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn every_corner_of_a_hex_is_checked() {
        // Push corner 6 through the opposite face: only corner 6 (and its neighbours) turn
        // negative, which a centre-only Jacobian would miss.
        let mut p = cube();
        p[6] = Point::new(0.2, 0.2, 0.2);
        let sj = corner_scaled_jacobians(CellKind::Hex8, &p);
        assert!(sj[6] < 0.0, "{sj:?}");
        assert!(sj[0] > 0.0);
        // Swapping top and bottom inverts everything.
        let mut inv = cube();
        inv.rotate_left(4);
        assert!(
            corner_scaled_jacobians(CellKind::Hex8, &inv)
                .iter()
                .all(|&s| s < 0.0)
        );
        assert!(cell_volume(CellKind::Hex8, &inv) < 0.0);
    }

    #[test]
    fn warped_hex_volume_is_exact() {
        // A hex with a non-planar top face: compare the quadrature with a fine midpoint
        // sum of the same Jacobian determinant.
        let mut p = cube();
        p[6] = Point::new(1.2, 1.1, 1.5);
        let exact = cell_volume(CellKind::Hex8, &p);
        let n = 40;
        let mut s = 0.0;
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let c = |x: usize| (x as f64 + 0.5) / n as f64;
                    s += hex_jacobian(&p, c(i), c(j), c(k)).determinant();
                }
            }
        }
        s /= (n * n * n) as f64;
        assert!((exact - s).abs() < 1e-4 * exact, "{exact} vs {s}");
    }

    #[test]
    fn histogram_counts_everything_once() {
        let h = Histogram::new([-1.0, 0.0, 0.05, 0.5, 0.99, 1.0, f64::NAN], 0.0, 1.0, 10);
        assert_eq!(h.below, 1);
        assert_eq!(h.above, 2);
        assert_eq!(h.counts[0], 2);
        assert_eq!(h.counts[5], 1);
        assert_eq!(h.counts[9], 1);
        assert_eq!(h.total(), 7);
    }

    #[test]
    fn sliver_tet_has_small_dihedral_and_large_radius_edge() {
        let t = pts(&[
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.01],
        ]);
        let t = if cell_volume(CellKind::Tet4, &t) < 0.0 {
            vec![t[0], t[2], t[1], t[3]]
        } else {
            t
        };
        let q = quality_of(CellKind::Tet4, &t);
        assert!(q.min_dihedral_deg.unwrap() < 3.0);
        assert!(q.max_dihedral_deg.unwrap() > 170.0);
        assert!(q.min_scaled_jacobian < 0.05 && q.min_scaled_jacobian > 0.0);
    }
}
