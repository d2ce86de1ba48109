//! Cleaning operations behind `nape-clean`, and the [`clean`] pipeline that runs them.
//!
//! Every operation is a public function that edits a [`SurfaceMesh`] in place and returns a
//! serialisable summary of what it did. [`clean`] runs them in a fixed order driven by a
//! [`CleanProfile`] and returns the summaries as [`OperationReport`]s, which serialise to
//! JSON objects such as `{"operation":"weld","vertices_merged":1298,...}`.
//!
//! Order: weld → drop degenerate and duplicate faces → repair non-manifold edges and
//! vertices → orient → drop inner shells → keep components → fill holes → clip and cap →
//! decimate → remesh. After filling, clipping, decimating and remeshing, a repair pass runs again and records
//! the operations that changed something.

mod clip;
mod components;
mod decimate;
mod degenerate;
mod holes;
mod intersect;
mod manifold;
mod orient;
mod remesh;
mod weld;

pub use clip::{ClipRegion, ClipReport, HalfSpace, clip};
pub use components::{
    ComponentsReport, InnerShellReport, KeepComponents, drop_inner_shells, keep_components,
};
pub use decimate::{DecimateReport, DecimateTarget, decimate};
pub use degenerate::{DegenerateReport, drop_degenerate_faces};
pub use holes::{HoleFilling, HoleReport, fill_holes};
pub use intersect::{count_self_intersections, self_intersecting_faces};
pub use manifold::{ManifoldReport, repair_non_manifold};
pub use orient::{OrientReport, orient_faces};
pub use remesh::{RemeshReport, RemeshTarget, remesh};
pub use weld::{WeldReport, collapse_repeated_corners, weld_vertices};

use serde::{Deserialize, Serialize};

use crate::mesh::{MeshDefect, SurfaceMesh};
use crate::topology::DEFAULT_DEGENERATE_AREA_RATIO;

/// Why [`clean`] could not produce a mesh.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CleanError {
    /// The input breaks the [`SurfaceMesh`] invariants.
    #[error("the input mesh is invalid: {0}")]
    InvalidMesh(#[from] MeshDefect),
    /// A profile setting cannot be used.
    #[error("clean profile setting `{field}` is invalid: {reason}")]
    InvalidProfile {
        /// The setting's name in the profile.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// An operation removed every face.
    #[error("no faces are left after `{operation}`{hint}")]
    NothingLeft {
        /// The operation's name (as in [`OperationReport`]).
        operation: &'static str,
        /// A hint at the likely cause (empty or starting with a separator).
        hint: &'static str,
    },
}

/// Settings of [`clean`]. Every field has a default (the profile used for real anatomy);
/// unknown fields are rejected when deserialising.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CleanProfile {
    /// Vertices closer than this (metres) are merged. Default 1 µm: well below the
    /// precision of mm-scale data printed with six significant digits (10 µm at 1 m), so
    /// only coincident seam copies merge.
    pub weld_tolerance_m: f64,
    /// Faces with an area at most this fraction of the squared bounding-box diagonal are
    /// degenerate and removed.
    pub degenerate_area_ratio: f64,
    /// Repair non-manifold edges and vertices.
    pub repair_non_manifold: bool,
    /// Orient faces consistently and outward.
    pub orient: bool,
    /// Remove components enclosed by a larger component.
    pub drop_inner_shells: bool,
    /// Which components to keep.
    pub keep_components: KeepComponents,
    /// Which holes to fill (`max_edges = 0` disables filling).
    pub fill_holes: HoleFilling,
    /// Clip to this region and cap the cuts (none by default).
    pub clip: Option<ClipRegion>,
    /// Decimate to this target (none by default).
    pub decimate: Option<DecimateTarget>,
    /// Remesh isotropically to this target (none by default).
    pub remesh: Option<RemeshTarget>,
}

impl Default for CleanProfile {
    fn default() -> Self {
        CleanProfile {
            weld_tolerance_m: 1e-6,
            degenerate_area_ratio: DEFAULT_DEGENERATE_AREA_RATIO,
            repair_non_manifold: true,
            orient: true,
            drop_inner_shells: true,
            keep_components: KeepComponents::Largest,
            fill_holes: HoleFilling::default(),
            clip: None,
            decimate: None,
            remesh: None,
        }
    }
}

impl CleanProfile {
    /// Checks every setting; the error names the first unusable one.
    pub fn validate(&self) -> Result<(), CleanError> {
        let bad = |field, reason: String| Err(CleanError::InvalidProfile { field, reason });
        if !(self.weld_tolerance_m.is_finite() && self.weld_tolerance_m >= 0.0) {
            return bad(
                "weld_tolerance_m",
                format!(
                    "must be a finite length of at least 0, not {}",
                    self.weld_tolerance_m
                ),
            );
        }
        if !(self.degenerate_area_ratio.is_finite() && self.degenerate_area_ratio >= 0.0) {
            return bad(
                "degenerate_area_ratio",
                format!(
                    "must be finite and at least 0, not {}",
                    self.degenerate_area_ratio
                ),
            );
        }
        if let KeepComponents::AboveAreaFraction(f) = self.keep_components
            && !(0.0..=1.0).contains(&f)
        {
            return bad(
                "keep_components",
                format!("the area fraction must lie in 0..=1, not {f}"),
            );
        }
        if let Some(m) = self.fill_holes.max_perimeter_m
            && (m.is_nan() || m < 0.0)
        {
            return bad(
                "fill_holes.max_perimeter_m",
                format!("must be a length of at least 0, not {m}"),
            );
        }
        if let Some(c) = &self.clip {
            c.validate().or_else(|reason| bad("clip", reason))?;
        }
        if let Some(d) = &self.decimate {
            d.validate().or_else(|reason| bad("decimate", reason))?;
        }
        if let Some(r) = &self.remesh {
            r.validate().or_else(|reason| bad("remesh", reason))?;
        }
        Ok(())
    }
}

/// What one operation of [`clean`] did; serialises with an `operation` tag naming it.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "operation", rename_all = "snake_case")]
pub enum OperationReport {
    /// [`weld_vertices`].
    Weld(WeldReport),
    /// [`drop_degenerate_faces`].
    DropDegenerate(DegenerateReport),
    /// [`repair_non_manifold`].
    RepairNonManifold(ManifoldReport),
    /// [`orient_faces`].
    Orient(OrientReport),
    /// [`drop_inner_shells`].
    DropInnerShells(InnerShellReport),
    /// [`keep_components`].
    KeepComponents(ComponentsReport),
    /// [`fill_holes`].
    FillHoles(HoleReport),
    /// [`clip`].
    Clip(ClipReport),
    /// [`decimate`].
    Decimate(DecimateReport),
    /// [`remesh`].
    Remesh(RemeshReport),
}

impl OperationReport {
    /// The operation's name, as in the `operation` tag.
    pub fn name(&self) -> &'static str {
        match self {
            OperationReport::Weld(_) => "weld",
            OperationReport::DropDegenerate(_) => "drop_degenerate",
            OperationReport::RepairNonManifold(_) => "repair_non_manifold",
            OperationReport::Orient(_) => "orient",
            OperationReport::DropInnerShells(_) => "drop_inner_shells",
            OperationReport::KeepComponents(_) => "keep_components",
            OperationReport::FillHoles(_) => "fill_holes",
            OperationReport::Clip(_) => "clip",
            OperationReport::Decimate(_) => "decimate",
            OperationReport::Remesh(_) => "remesh",
        }
    }

    /// Whether the operation changed the mesh.
    pub fn changed(&self) -> bool {
        match self {
            OperationReport::Weld(r) => {
                r.vertices_merged
                    + r.unused_vertices_removed
                    + r.corners_collapsed
                    + r.faces_collapsed
                    > 0
            }
            OperationReport::DropDegenerate(r) => {
                r.faces_removed() + r.zero_area_faces_flipped + r.unused_vertices_removed > 0
            }
            OperationReport::RepairNonManifold(r) => {
                r.faces_detached + r.faces_removed + r.vertices_added > 0
            }
            OperationReport::Orient(r) => r.faces_flipped + r.patches_flipped_outward > 0,
            OperationReport::DropInnerShells(r) => r.shells_removed > 0,
            OperationReport::KeepComponents(r) => r.faces_removed > 0,
            OperationReport::FillHoles(r) => r.holes_filled > 0,
            OperationReport::Clip(r) => r.faces_removed + r.faces_cut + r.cap_triangles > 0,
            OperationReport::Decimate(r) => r.triangles_after != r.triangles_before,
            OperationReport::Remesh(r) => r.splits + r.collapses + r.flips > 0,
        }
    }
}

fn non_empty(
    mesh: &SurfaceMesh,
    operation: &'static str,
    hint: &'static str,
) -> Result<(), CleanError> {
    if mesh.faces.is_empty() {
        Err(CleanError::NothingLeft { operation, hint })
    } else {
        Ok(())
    }
}

/// Cleans a copy of `mesh` with `profile` (see the module documentation for the order) and
/// returns it with one report per operation run.
///
/// Fails on an input that breaks the [`SurfaceMesh`] invariants, an unusable profile, or
/// when an operation leaves no faces (e.g. a clip region that misses the mesh).
pub fn clean(
    mesh: &SurfaceMesh,
    profile: &CleanProfile,
) -> Result<(SurfaceMesh, Vec<OperationReport>), CleanError> {
    mesh.check()?;
    profile.validate()?;
    let mut m = mesh.clone();
    let mut ops = Vec::new();
    ops.push(OperationReport::Weld(weld_vertices(
        &mut m,
        profile.weld_tolerance_m,
    )));
    non_empty(
        &m,
        "weld",
        ": every face collapsed; is the weld tolerance too large?",
    )?;
    ops.push(OperationReport::DropDegenerate(drop_degenerate_faces(
        &mut m,
        profile.degenerate_area_ratio,
    )));
    non_empty(&m, "drop_degenerate", ": every face is degenerate")?;
    if profile.repair_non_manifold {
        ops.push(OperationReport::RepairNonManifold(repair_non_manifold(
            &mut m,
        )));
        non_empty(&m, "repair_non_manifold", "")?;
    }
    if profile.orient {
        ops.push(OperationReport::Orient(orient_faces(&mut m)));
    }
    if profile.drop_inner_shells {
        ops.push(OperationReport::DropInnerShells(drop_inner_shells(&mut m)));
    }
    ops.push(OperationReport::KeepComponents(keep_components(
        &mut m,
        profile.keep_components,
    )));
    non_empty(&m, "keep_components", "")?;
    if profile.fill_holes.max_edges > 0 {
        let r = fill_holes(&mut m, &profile.fill_holes);
        let filled = r.holes_filled > 0;
        ops.push(OperationReport::FillHoles(r));
        if filled && profile.orient {
            push_if_changed(&mut ops, OperationReport::Orient(orient_faces(&mut m)));
        }
    }
    if let Some(region) = &profile.clip {
        ops.push(OperationReport::Clip(clip(&mut m, region)));
        non_empty(&m, "clip", ": the clip region does not overlap the mesh")?;
        repair_pass(&mut m, profile, &mut ops)?;
    }
    if let Some(target) = &profile.decimate {
        // A face budget can make the edge collapses fold the surface through itself (the
        // phantom's trapezius at resolution 6: 3 crossing pairs): with `avoid_crossings`,
        // decimate again from the same input with a budget 15 % larger, up to four times, when
        // the input did not cross itself already.
        // The input is kept only when a retry is possible.
        let input =
            (target.avoid_crossings && count_self_intersections(&m) == 0).then(|| m.clone());
        let mut target = target.clone();
        let mut retries = 0;
        loop {
            let mut pass = Vec::new();
            let mut report = decimate(&mut m, &target);
            non_empty(&m, "decimate", "")?;
            repair_pass(&mut m, profile, &mut pass)?;
            let crossings = if target.avoid_crossings {
                count_self_intersections(&m)
            } else {
                0
            };
            if let (Some(faces), Some(input), true) = (target.max_faces, &input, crossings > 0)
                && retries < 4
            {
                retries += 1;
                target.max_faces = Some(faces + faces.div_ceil(100) * 15);
                m = input.clone();
                continue;
            }
            report.crossing_retries = retries;
            report.crossings_after = crossings;
            ops.push(OperationReport::Decimate(report));
            ops.extend(pass);
            break;
        }
    }
    if let Some(target) = &profile.remesh {
        ops.push(OperationReport::Remesh(remesh(&mut m, target)));
        non_empty(&m, "remesh", "")?;
        repair_pass(&mut m, profile, &mut ops)?;
    }
    Ok((m, ops))
}

fn push_if_changed(ops: &mut Vec<OperationReport>, r: OperationReport) {
    if r.changed() {
        ops.push(r);
    }
}

/// Re-runs the repairs after an operation that rebuilds faces; records only what changed.
fn repair_pass(
    m: &mut SurfaceMesh,
    profile: &CleanProfile,
    ops: &mut Vec<OperationReport>,
) -> Result<(), CleanError> {
    push_if_changed(
        ops,
        OperationReport::DropDegenerate(drop_degenerate_faces(m, profile.degenerate_area_ratio)),
    );
    non_empty(m, "drop_degenerate", "")?;
    if profile.repair_non_manifold {
        push_if_changed(
            ops,
            OperationReport::RepairNonManifold(repair_non_manifold(m)),
        );
    }
    if profile.orient {
        push_if_changed(ops, OperationReport::Orient(orient_faces(m)));
    }
    // Components go before holes: a repair can split a fin off into a fragment of its own,
    // and the hole it leaves only shows once that fragment is gone.
    push_if_changed(
        ops,
        OperationReport::KeepComponents(keep_components(m, profile.keep_components)),
    );
    non_empty(m, "keep_components", "")?;
    if profile.fill_holes.max_edges > 0 {
        let r = fill_holes(m, &profile.fill_holes);
        let filled = r.holes_filled > 0;
        push_if_changed(ops, OperationReport::FillHoles(r));
        if filled && profile.orient {
            push_if_changed(ops, OperationReport::Orient(orient_faces(m)));
        }
    }
    Ok(())
}
