//! Bindings to Debian's TetGen 1.5 (`libtet1.5-dev`: `/usr/include/tetgen.h`, `libtet.so`)
//! through a small C++ shim, and a runner that executes TetGen in a child process.
//!
//! **Licence:** TetGen is AGPL-3.0-or-later and this crate links it, so this crate is
//! AGPL-3.0-or-later too. In nape only this crate and the `nape-volume` tool (which runs it)
//! carry that licence; nothing else may depend on it.
//!
//! Two entry points:
//! - [`tetrahedralize`] runs TetGen in this process. TetGen's thrown errors come back as
//!   [`TetgenError`], but Debian builds the library with assertions on, and some bad inputs
//!   (for example self-intersecting surfaces) trip an assertion that aborts the *whole
//!   process*. Use it only for input you have checked.
//! - [`isolate::tetrahedralize_isolated`] runs the same call in a child process (a worker
//!   program that calls [`isolate::worker_main_from_env`]) and turns an abort into
//!   [`TetgenError::Aborted`]; the caller survives.
//!
//! Units are whatever the caller's coordinates are; volumes are in those units cubed.

mod codec;
mod ffi;
pub mod isolate;

use std::ffi::CString;
use std::os::raw::c_int;

/// A piecewise linear complex: the input to TetGen's `-p` mode.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Plc {
    /// Vertex coordinates.
    pub points: Vec<[f64; 3]>,
    /// Facets, each one planar polygon given by zero-based indices into `points`.
    pub facets: Vec<Vec<u32>>,
    /// One marker per facet (copied to the boundary faces made from it); empty means all 0.
    pub facet_markers: Vec<i32>,
    /// Seed points strictly inside holes (cavities to leave empty).
    pub holes: Vec<[f64; 3]>,
    /// Regions (sub-domains) whose tets get an attribute and optionally a volume bound.
    pub regions: Vec<Region>,
}

impl Plc {
    /// A PLC from a closed triangle surface (one facet per triangle, all markers 0).
    pub fn from_triangles(points: Vec<[f64; 3]>, triangles: &[[u32; 3]]) -> Self {
        Plc {
            points,
            facets: triangles.iter().map(|t| t.to_vec()).collect(),
            ..Plc::default()
        }
    }
}

/// A sub-domain of the PLC, identified by a seed point strictly inside it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    /// A point strictly inside the region.
    pub seed: [f64; 3],
    /// The attribute given to every tet of the region (with [`Switches::region_attributes`]).
    pub attribute: f64,
    /// A maximum tet volume for this region only, if any.
    pub max_volume: Option<f64>,
}

/// The TetGen switches nape uses, as typed options instead of a switch string.
#[derive(Clone, Debug, PartialEq)]
pub struct Switches {
    /// Maximum tet volume (`-a`), in input units cubed.
    pub max_volume: Option<f64>,
    /// Maximum radius-edge ratio (`-q`); TetGen needs at least about 1.1.
    pub radius_edge: Option<f64>,
    /// Minimum dihedral angle in degrees (`-q` second value); only with `radius_edge`.
    pub min_dihedral_deg: Option<f64>,
    /// Keep the input surface as it is: no Steiner points on the boundary (`-Y`).
    pub preserve_surface: bool,
    /// Give every tet its region's attribute (`-A`); per-region volume bounds are applied too.
    pub region_attributes: bool,
    /// Relative tolerance for coplanarity tests (`-T`), TetGen's default 1e-8 if `None`.
    pub tolerance: Option<f64>,
    /// Suppress TetGen's console output (`-Q`).
    pub quiet: bool,
}

impl Default for Switches {
    fn default() -> Self {
        Switches {
            max_volume: None,
            radius_edge: None,
            min_dihedral_deg: None,
            preserve_surface: false,
            region_attributes: false,
            tolerance: None,
            quiet: true,
        }
    }
}

impl Switches {
    /// The TetGen switch string for these options (always `p` and `z`: a PLC with
    /// zero-based indices).
    pub fn to_switch_string(&self) -> String {
        self.switch_string(false)
    }

    /// The switch string, with a bare `a` (per-region volume bounds) when
    /// `region_volumes` is set.
    fn switch_string(&self, region_volumes: bool) -> String {
        let mut s = String::from("pz");
        if let Some(r) = self.radius_edge {
            s.push('q');
            s.push_str(&plain_decimal(r));
            if let Some(d) = self.min_dihedral_deg {
                s.push('/');
                s.push_str(&plain_decimal(d));
            }
        }
        if let Some(v) = self.max_volume {
            s.push('a');
            s.push_str(&plain_decimal(v));
        }
        if region_volumes {
            s.push('a');
        }
        if self.region_attributes {
            s.push('A');
        }
        if self.preserve_surface {
            s.push('Y');
        }
        if let Some(t) = self.tolerance {
            s.push('T');
            s.push_str(&plain_decimal(t));
        }
        if self.quiet {
            s.push('Q');
        }
        s
    }

    fn validate(&self) -> Result<(), TetgenError> {
        let positive = |name: &str, v: Option<f64>| match v {
            Some(x) if !(x.is_finite() && x > 0.0) => Err(TetgenError::InvalidInput(format!(
                "{name} must be a positive finite number, got {x}"
            ))),
            _ => Ok(()),
        };
        positive("max volume", self.max_volume)?;
        positive("radius-edge ratio", self.radius_edge)?;
        positive("tolerance", self.tolerance)?;
        if let Some(d) = self.min_dihedral_deg {
            if !(d.is_finite() && (0.0..70.0).contains(&d)) {
                return Err(TetgenError::InvalidInput(format!(
                    "minimum dihedral angle must be in [0, 70) degrees, got {d}"
                )));
            }
            if self.radius_edge.is_none() {
                return Err(TetgenError::InvalidInput(
                    "a minimum dihedral angle needs a radius-edge ratio too".into(),
                ));
            }
        }
        if let Some(r) = self.radius_edge
            && r < 1.0
        {
            return Err(TetgenError::InvalidInput(format!(
                "radius-edge ratio must be at least 1.0 (TetGen terminates only above about 1.1), got {r}"
            )));
        }
        Ok(())
    }
}

/// Formats a positive number as a plain decimal with 15 significant digits and no exponent,
/// which is what TetGen's switch parser reads.
fn plain_decimal(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return "0".into();
    }
    let magnitude = x.abs().log10().floor() as i32;
    let decimals = (14 - magnitude).clamp(0, 340) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// TetGen's output: a tetrahedral mesh and its boundary triangles.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TetMesh {
    /// Node coordinates (input points first, then Steiner points, in TetGen's order).
    pub points: Vec<[f64; 3]>,
    /// Tetrahedra as zero-based node indices, in TetGen's corner order.
    pub tets: Vec<[u32; 4]>,
    /// Attributes per tet (`attributes_per_tet` values each, row by row).
    pub tet_attributes: Vec<f64>,
    /// How many attributes each tet has (1 with region attributes, else 0).
    pub attributes_per_tet: usize,
    /// Boundary triangles (zero-based node indices).
    pub boundary_faces: Vec<[u32; 3]>,
    /// The facet marker of each boundary triangle.
    pub boundary_markers: Vec<i32>,
}

/// Why TetGen did not produce a mesh.
#[derive(Debug, thiserror::Error)]
pub enum TetgenError {
    /// The input violates a precondition checked before TetGen runs.
    #[error("invalid TetGen input: {0}")]
    InvalidInput(String),
    /// TetGen ran out of memory (code 1).
    #[error("TetGen ran out of memory")]
    OutOfMemory,
    /// TetGen hit an internal error (code 2).
    #[error("TetGen hit an internal error (code 2)")]
    Internal,
    /// TetGen found intersecting input facets (code 3).
    #[error("TetGen found a self-intersection in the input surface")]
    SelfIntersection,
    /// TetGen found an input feature smaller than its tolerance (code 4).
    #[error("TetGen found an input feature smaller than its tolerance")]
    SmallFeature,
    /// TetGen found two nearly coincident input facets (code 5).
    #[error("TetGen found two very close input facets")]
    CloseFacets,
    /// TetGen rejected the input (code 10).
    #[error("TetGen rejected the input (code 10)")]
    InputRejected,
    /// TetGen threw a code this crate does not know.
    #[error("TetGen failed with code {0}")]
    Code(i32),
    /// TetGen finished but produced no tetrahedra.
    #[error("TetGen produced no tetrahedra")]
    NoTetrahedra,
    /// The worker process aborted (an assertion inside TetGen) or was killed.
    #[error("TetGen aborted ({how}){}", detail_suffix(detail))]
    Aborted {
        /// The signal or exit status.
        how: String,
        /// The last lines the worker wrote to its stdout and stderr.
        detail: String,
    },
    /// Starting or talking to the worker process failed.
    #[error("TetGen worker: {0}")]
    Worker(String),
}

fn detail_suffix(detail: &str) -> String {
    if detail.is_empty() {
        String::new()
    } else {
        format!(": {detail}")
    }
}

impl TetgenError {
    fn from_code(code: i32) -> Self {
        match code {
            1 | -1 => TetgenError::OutOfMemory,
            2 => TetgenError::Internal,
            3 => TetgenError::SelfIntersection,
            4 => TetgenError::SmallFeature,
            5 => TetgenError::CloseFacets,
            10 => TetgenError::InputRejected,
            -3 => TetgenError::InvalidInput("switch string too long".into()),
            -4 => TetgenError::OutOfMemory,
            other => TetgenError::Code(other),
        }
    }

    /// The numeric code used by the worker protocol (0 is never returned).
    fn to_code(&self) -> i32 {
        match self {
            TetgenError::OutOfMemory => 1,
            TetgenError::Internal => 2,
            TetgenError::SelfIntersection => 3,
            TetgenError::SmallFeature => 4,
            TetgenError::CloseFacets => 5,
            TetgenError::InputRejected => 10,
            TetgenError::Code(c) => *c,
            TetgenError::NoTetrahedra => 1001,
            TetgenError::InvalidInput(_) => 1002,
            TetgenError::Aborted { .. } | TetgenError::Worker(_) => 1003,
        }
    }
}

/// Checks sizes, indices and coordinates so that nothing malformed reaches TetGen.
pub fn validate(plc: &Plc, switches: &Switches) -> Result<(), TetgenError> {
    switches.validate()?;
    let bad = |m: String| Err(TetgenError::InvalidInput(m));
    let max = c_int::MAX as usize / 5;
    if plc.points.len() < 4 {
        return bad(format!(
            "{} points; a volume needs at least 4",
            plc.points.len()
        ));
    }
    if plc.points.len() > max || plc.facets.len() > max {
        return bad("too many points or facets for TetGen's 32-bit indices".into());
    }
    if let Some(i) = plc
        .points
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
    {
        return bad(format!("point {i} has a non-finite coordinate"));
    }
    if plc.facets.len() < 4 {
        return bad(format!(
            "{} facets; a closed surface needs at least 4",
            plc.facets.len()
        ));
    }
    let mut corners = 0usize;
    for (i, f) in plc.facets.iter().enumerate() {
        if f.len() < 3 {
            return bad(format!(
                "facet {i} has {} corners; a polygon needs at least 3",
                f.len()
            ));
        }
        if let Some(&v) = f.iter().find(|&&v| v as usize >= plc.points.len()) {
            return bad(format!(
                "facet {i} refers to point {v}, but there are only {} points",
                plc.points.len()
            ));
        }
        corners += f.len();
    }
    if corners > c_int::MAX as usize {
        return bad("too many facet corners for TetGen's 32-bit indices".into());
    }
    if !plc.facet_markers.is_empty() && plc.facet_markers.len() != plc.facets.len() {
        return bad(format!(
            "{} facet markers for {} facets",
            plc.facet_markers.len(),
            plc.facets.len()
        ));
    }
    let seeds = plc.holes.iter().chain(plc.regions.iter().map(|r| &r.seed));
    if seeds.clone().any(|p| !p.iter().all(|c| c.is_finite())) {
        return bad("a hole or region seed has a non-finite coordinate".into());
    }
    for r in &plc.regions {
        if !r.attribute.is_finite() {
            return bad("a region attribute is not finite".into());
        }
        if let Some(v) = r.max_volume
            && !(v.is_finite() && v > 0.0)
        {
            return bad(format!("a region's max volume must be positive, got {v}"));
        }
    }
    Ok(())
}

/// Runs TetGen in this process.
///
/// TetGen's thrown errors become [`TetgenError`] values, but an assertion inside TetGen
/// aborts the whole process: call this only on input known to be a closed, non
/// self-intersecting surface, or use [`isolate::tetrahedralize_isolated`].
pub fn tetrahedralize(plc: &Plc, switches: &Switches) -> Result<TetMesh, TetgenError> {
    validate(plc, switches)?;
    let region_volumes = plc.regions.iter().any(|r| r.max_volume.is_some());
    let switch_string = CString::new(switches.switch_string(region_volumes))
        .map_err(|_| TetgenError::InvalidInput("switch string contains a NUL byte".into()))?;

    let points: Vec<f64> = plc.points.iter().flatten().copied().collect();
    let facet_sizes: Vec<c_int> = plc.facets.iter().map(|f| f.len() as c_int).collect();
    let facet_corners: Vec<c_int> = plc.facets.iter().flatten().map(|&v| v as c_int).collect();
    let markers: Vec<c_int> = if plc.facet_markers.is_empty() {
        vec![0; plc.facets.len()]
    } else {
        plc.facet_markers.clone()
    };
    let holes: Vec<f64> = plc.holes.iter().flatten().copied().collect();
    let regions: Vec<f64> = plc
        .regions
        .iter()
        .flat_map(|r| {
            [
                r.seed[0],
                r.seed[1],
                r.seed[2],
                r.attribute,
                r.max_volume.unwrap_or(-1.0),
            ]
        })
        .collect();

    let input = ffi::NapeTetInput {
        points: points.as_ptr(),
        n_points: plc.points.len() as c_int,
        facet_sizes: facet_sizes.as_ptr(),
        facet_corners: facet_corners.as_ptr(),
        facet_markers: markers.as_ptr(),
        n_facets: plc.facets.len() as c_int,
        holes: holes.as_ptr(),
        n_holes: plc.holes.len() as c_int,
        regions: regions.as_ptr(),
        n_regions: plc.regions.len() as c_int,
    };
    let mut output = ffi::NapeTetOutput::empty();
    // SAFETY: `switch_string` is a valid NUL-terminated string; every pointer in `input`
    // points into a live Vec with exactly the element count the shim reads (3 per point,
    // `n_facets` sizes and markers, the sum of the sizes as corners, 3 per hole, 5 per
    // region), and `validate` checked that every index is in range and every count fits a
    // C int. `output` is a valid, null-initialised struct the shim only writes to.
    let code = unsafe { ffi::nape_tet_run(switch_string.as_ptr(), &input, &mut output) };
    if code != 0 {
        // The shim frees its partial output on every error path.
        return Err(TetgenError::from_code(code));
    }
    let mesh = copy_output(&output);
    // SAFETY: `output` was filled by `nape_tet_run` (malloc'd arrays or nulls) and is freed
    // exactly once here; `copy_output` made owned copies beforehand.
    unsafe { ffi::nape_tet_free(&mut output) };
    let mesh = mesh?;
    if mesh.tets.is_empty() {
        return Err(TetgenError::NoTetrahedra);
    }
    Ok(mesh)
}

/// Copies the shim's output arrays into owned vectors, checking every index.
fn copy_output(out: &ffi::NapeTetOutput) -> Result<TetMesh, TetgenError> {
    let count = |n: c_int| usize::try_from(n).map_err(|_| TetgenError::Internal);
    let n_points = count(out.n_points)?;
    let n_tets = count(out.n_tets)?;
    let n_attr = count(out.n_tet_attributes)?;
    let n_faces = count(out.n_faces)?;

    let points_flat = slice_or_empty(out.points, 3 * n_points)?;
    let tets_flat = slice_or_empty(out.tets, 4 * n_tets)?;
    let attrs = slice_or_empty(out.tet_attributes, n_attr * n_tets)?;
    let faces_flat = slice_or_empty(out.faces, 3 * n_faces)?;
    let markers = if out.face_markers.is_null() {
        vec![0; n_faces]
    } else {
        slice_or_empty(out.face_markers, n_faces)?.to_vec()
    };

    let index = |v: c_int| match u32::try_from(v) {
        Ok(i) if (i as usize) < n_points => Ok(i),
        _ => Err(TetgenError::Internal),
    };
    let points = points_flat
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    let tets = tets_flat
        .chunks_exact(4)
        .map(|c| Ok([index(c[0])?, index(c[1])?, index(c[2])?, index(c[3])?]))
        .collect::<Result<Vec<_>, TetgenError>>()?;
    let boundary_faces = faces_flat
        .chunks_exact(3)
        .map(|c| Ok([index(c[0])?, index(c[1])?, index(c[2])?]))
        .collect::<Result<Vec<_>, TetgenError>>()?;
    Ok(TetMesh {
        points,
        tets,
        tet_attributes: attrs.to_vec(),
        attributes_per_tet: n_attr,
        boundary_faces,
        boundary_markers: markers,
    })
}

/// A slice over `len` elements at `ptr`; a null pointer is only accepted for `len == 0`.
fn slice_or_empty<'a, T>(ptr: *const T, len: usize) -> Result<&'a [T], TetgenError> {
    if len == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(TetgenError::Internal);
    }
    // SAFETY: the shim allocated `len` elements of T at `ptr` (it copies exactly the counts
    // it reports), the pointer is non-null and aligned (malloc), and the memory stays alive
    // and unmodified until `nape_tet_free`, which the caller runs only after copying.
    Ok(unsafe { std::slice::from_raw_parts(ptr, len) })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cube [0, s]^3 as 12 outward triangles.
    pub(crate) fn cube(s: f64) -> Plc {
        let points = (0..8)
            .map(|i| {
                [
                    s * f64::from(i & 1),
                    s * f64::from((i >> 1) & 1),
                    s * f64::from((i >> 2) & 1),
                ]
            })
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let tris: Vec<[u32; 3]> = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        Plc::from_triangles(points, &tris)
    }

    fn tet_volume(p: &[[f64; 3]], t: [u32; 4]) -> f64 {
        let [a, b, c, d] = t.map(|i| p[i as usize]);
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let w = [d[0] - a[0], d[1] - a[1], d[2] - a[2]];
        (u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
            + u[2] * (v[0] * w[1] - v[1] * w[0]))
            / 6.0
    }

    #[test]
    fn switch_string_is_plain_decimals() {
        let s = Switches {
            max_volume: Some(1e-6),
            radius_edge: Some(2.0),
            min_dihedral_deg: Some(10.0),
            preserve_surface: true,
            ..Switches::default()
        };
        assert_eq!(s.to_switch_string(), "pzq2/10a0.000001YQ");
        assert_eq!(plain_decimal(1000.0), "1000");
        assert_eq!(plain_decimal(0.125), "0.125");
    }

    #[test]
    fn cube_fills_its_volume_and_respects_max_volume() {
        let plc = cube(2.0);
        let sw = Switches {
            max_volume: Some(0.05),
            radius_edge: Some(2.0),
            ..Switches::default()
        };
        let m = tetrahedralize(&plc, &sw).unwrap();
        let vols: Vec<f64> = m
            .tets
            .iter()
            .map(|&t| tet_volume(&m.points, t).abs())
            .collect();
        let total: f64 = vols.iter().sum();
        assert!((total - 8.0).abs() < 1e-9, "total {total}");
        assert!(vols.iter().all(|&v| v <= 0.05 * (1.0 + 1e-9) && v > 0.0));
        assert!(m.tets.len() >= 160);
        // Every boundary face lies on the cube's surface.
        assert!(!m.boundary_faces.is_empty());
        for f in &m.boundary_faces {
            let on_side = (0..3).any(|axis| {
                f.iter().all(|&i| m.points[i as usize][axis].abs() < 1e-12)
                    || f.iter()
                        .all(|&i| (m.points[i as usize][axis] - 2.0).abs() < 1e-12)
            });
            assert!(on_side);
        }
    }

    #[test]
    fn preserve_surface_keeps_the_input_triangles() {
        let plc = cube(1.0);
        let sw = Switches {
            max_volume: Some(0.01),
            radius_edge: Some(2.0),
            preserve_surface: true,
            ..Switches::default()
        };
        let m = tetrahedralize(&plc, &sw).unwrap();
        assert_eq!(m.boundary_faces.len(), 12);
        let total: f64 = m.tets.iter().map(|&t| tet_volume(&m.points, t).abs()).sum();
        assert!((total - 1.0).abs() < 1e-12);
    }

    #[test]
    fn region_attributes_reach_the_tets() {
        let mut plc = cube(1.0);
        plc.regions.push(Region {
            seed: [0.5, 0.5, 0.5],
            attribute: 7.0,
            max_volume: None,
        });
        let sw = Switches {
            region_attributes: true,
            ..Switches::default()
        };
        let m = tetrahedralize(&plc, &sw).unwrap();
        assert_eq!(m.attributes_per_tet, 1);
        assert_eq!(m.tet_attributes.len(), m.tets.len());
        assert!(m.tet_attributes.iter().all(|&a| a == 7.0));
    }

    #[test]
    fn hole_seed_empties_an_inner_cavity() {
        // Outer cube [0,3]^3 with an inward-facing inner cube [1,2]^3 and a hole seed in it.
        let outer = cube(3.0);
        let inner = cube(1.0);
        let mut plc = outer.clone();
        let off = plc.points.len() as u32;
        plc.points.extend(
            inner
                .points
                .iter()
                .map(|p| [p[0] + 1.0, p[1] + 1.0, p[2] + 1.0]),
        );
        plc.facets.extend(
            inner
                .facets
                .iter()
                .map(|f| f.iter().rev().map(|&v| v + off).collect()),
        );
        plc.holes.push([1.5, 1.5, 1.5]);
        let m = tetrahedralize(&plc, &Switches::default()).unwrap();
        let total: f64 = m.tets.iter().map(|&t| tet_volume(&m.points, t).abs()).sum();
        assert!((total - 26.0).abs() < 1e-9, "total {total}");
    }

    #[test]
    fn malformed_input_is_rejected_before_tetgen() {
        let mut plc = cube(1.0);
        plc.facets[3][1] = 99;
        assert!(matches!(
            tetrahedralize(&plc, &Switches::default()),
            Err(TetgenError::InvalidInput(m)) if m.contains("point 99")
        ));
        let mut plc = cube(1.0);
        plc.points[0][2] = f64::NAN;
        assert!(matches!(
            tetrahedralize(&plc, &Switches::default()),
            Err(TetgenError::InvalidInput(_))
        ));
        let sw = Switches {
            max_volume: Some(-1.0),
            ..Switches::default()
        };
        assert!(matches!(
            tetrahedralize(&cube(1.0), &sw),
            Err(TetgenError::InvalidInput(_))
        ));
    }
}
