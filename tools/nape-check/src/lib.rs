//! `nape-check`: checks every invariant of a baked nape model (`.nape`) and names each
//! violation.
//!
//! The format's reader ([`nape_format::read`]) refuses a file at its first structural
//! problem; this crate reads with [`nape_format::read_unchecked`] instead (structure only, no
//! [`Model::validate`], the digest reported rather than enforced), so that everything wrong
//! with a file that decodes is reported at once, each as a [`Violation`] of a named
//! [`Invariant`], including the physical ones the reader leaves alone: positive masses and
//! element volumes, positive definite inertia, springs and actuators with sensible
//! parameters, anchors inside their elements, skin vertices tied to their bodies, joint
//! pivots and constraint anchors on their bodies' surfaces. `docs/baked-format.md`
//! ("nape-check") lists the invariants, tolerances, exit codes and report fields.
//!
//! ```
//! use nape_check::{CheckOptions, check};
//! let report = check(&nape_format::sample::sample_model(), &CheckOptions::default());
//! assert!(report.ok, "{}", report.human());
//! ```
//!
//! [`check`] never panics, whatever the model holds (indices out of range, NaN, arrays of
//! different lengths): it is meant for hostile files.

mod checks;
mod geometry;

use std::fmt::Write as _;
use std::path::Path;

use nape_format::{DigestStatus, FormatError, Model};
use serde::{Deserialize, Serialize};

/// Every invariant `nape-check` checks, in report order. The serialized (snake_case) names
/// are stable: CI checks and other tools match on them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Invariant {
    /// The stored content digest matches the content.
    Digest,
    /// Every float is finite.
    Finite,
    /// Every index is in range.
    IndexRange,
    /// The arrays of a group agree in length (in-memory models; a file always agrees).
    ArrayLengths,
    /// Names are non-empty and unique within their group.
    Names,
    /// Provenance digests are 64 lowercase hex digits.
    Provenance,
    /// Quaternions and revolute axes have unit norm (±1e-6).
    UnitNorm,
    /// Body masses, FE node masses and the masses of simulated skin vertices are positive;
    /// static skin vertices' masses are not negative.
    Mass,
    /// Inertia tensors are positive definite.
    InertiaSpd,
    /// Principal moments satisfy the triangle inequality.
    InertiaTriangle,
    /// A joint's parent and child differ.
    JointBodies,
    /// Joint limits are ordered, unused rows zero.
    JointLimits,
    /// Both joint frames' origins coincide in the world at rest.
    JointFramesCoincide,
    /// At rest a revolute joint's relative rotation is about its axis and every joint's rest
    /// angles are within its limits.
    JointRestPose,
    /// Joint pivots lie on (within the pivot tolerance of) or inside both bodies' surfaces;
    /// a bilateral joint's articulations do, on both sides of its pivot.
    JointPivotSurface,
    /// Actuator parameters: f_o > 0, 0 < l_o < l_max, γ ≥ 0, d_m ≥ 0, 0 ≤ r < 1.
    ActuatorParameters,
    /// Spring rest lengths are positive.
    SpringRestLength,
    /// Spring stiffnesses are positive.
    SpringStiffness,
    /// Spring dampings are not negative.
    SpringDamping,
    /// Every soft constraint has a rigid (bone) end within the anchor tolerance of the bone's
    /// surface.
    ConstraintAnchorSurface,
    /// FE materials: E > 0, −1 < ν < 0.5, density > 0, Rayleigh α, β ≥ 0.
    Material,
    /// Every element's volume, recomputed from its nodes, is positive.
    ElementVolume,
    /// Every element's smallest corner scaled Jacobian is positive.
    ElementScaledJacobian,
    /// Stored rest volumes equal the recomputed ones (relative 1e-9).
    RestVolume,
    /// FE-element anchor weights sum to 1.
    AnchorWeightsSum,
    /// FE-element anchors lie inside their element (every weight ≥ −1e-6).
    AnchorInsideElement,
    /// FE-element anchor weights are the element's shape functions at some point.
    AnchorShapeFunctions,
    /// FE-element anchor weights past the element's node count are zero.
    AnchorUnusedWeights,
    /// Skin bindings use an anchor of their kind (static: world or rigid).
    SkinBinding,
    /// Every bound skin vertex has a connecting spring, listed in `skin.springs`, from its
    /// skin-vertex anchor to its binding anchor.
    SkinConnectingSpring,
    /// Skin spring indices strictly increase.
    SkinSpringOrder,
    /// Every connected piece of an FE body (elements sharing nodes) is held: one of its nodes
    /// carries an anchor of a constraint spring, a crossed spring or an actuator, or tie
    /// springs join it to a held piece. A piece that nothing holds falls freely.
    FePieceHeld,
    /// Every tie spring joins two nodes of one FE body (format 1.2; nape-bake's ties across
    /// the gaps inside a muscle).
    TieEnds,
    /// Scene: ordered region of interest, tracks in increasing order with at least one key,
    /// strictly increasing key times, revolute values in column 0, activations in [0, 1].
    Scene,
    /// What [`Model::validate`] still refuses when every named invariant above holds (a
    /// safety net: a model nape-check passes always reads).
    FormatRule,
}

impl Invariant {
    /// Every invariant, in report order.
    pub const ALL: [Invariant; 35] = [
        Invariant::Digest,
        Invariant::Finite,
        Invariant::IndexRange,
        Invariant::ArrayLengths,
        Invariant::Names,
        Invariant::Provenance,
        Invariant::UnitNorm,
        Invariant::Mass,
        Invariant::InertiaSpd,
        Invariant::InertiaTriangle,
        Invariant::JointBodies,
        Invariant::JointLimits,
        Invariant::JointFramesCoincide,
        Invariant::JointRestPose,
        Invariant::JointPivotSurface,
        Invariant::ActuatorParameters,
        Invariant::SpringRestLength,
        Invariant::SpringStiffness,
        Invariant::SpringDamping,
        Invariant::ConstraintAnchorSurface,
        Invariant::Material,
        Invariant::ElementVolume,
        Invariant::ElementScaledJacobian,
        Invariant::RestVolume,
        Invariant::AnchorWeightsSum,
        Invariant::AnchorInsideElement,
        Invariant::AnchorShapeFunctions,
        Invariant::AnchorUnusedWeights,
        Invariant::SkinBinding,
        Invariant::SkinConnectingSpring,
        Invariant::SkinSpringOrder,
        Invariant::FePieceHeld,
        Invariant::TieEnds,
        Invariant::Scene,
        Invariant::FormatRule,
    ];

    /// The stable snake_case name (as in the JSON report).
    pub fn name(self) -> &'static str {
        match self {
            Invariant::Digest => "digest",
            Invariant::Finite => "finite",
            Invariant::IndexRange => "index_range",
            Invariant::ArrayLengths => "array_lengths",
            Invariant::Names => "names",
            Invariant::Provenance => "provenance",
            Invariant::UnitNorm => "unit_norm",
            Invariant::Mass => "mass",
            Invariant::InertiaSpd => "inertia_spd",
            Invariant::InertiaTriangle => "inertia_triangle",
            Invariant::JointBodies => "joint_bodies",
            Invariant::JointLimits => "joint_limits",
            Invariant::JointFramesCoincide => "joint_frames_coincide",
            Invariant::JointRestPose => "joint_rest_pose",
            Invariant::JointPivotSurface => "joint_pivot_surface",
            Invariant::ActuatorParameters => "actuator_parameters",
            Invariant::SpringRestLength => "spring_rest_length",
            Invariant::SpringStiffness => "spring_stiffness",
            Invariant::SpringDamping => "spring_damping",
            Invariant::ConstraintAnchorSurface => "constraint_anchor_surface",
            Invariant::Material => "material",
            Invariant::ElementVolume => "element_volume",
            Invariant::ElementScaledJacobian => "element_scaled_jacobian",
            Invariant::RestVolume => "rest_volume",
            Invariant::AnchorWeightsSum => "anchor_weights_sum",
            Invariant::AnchorInsideElement => "anchor_inside_element",
            Invariant::AnchorShapeFunctions => "anchor_shape_functions",
            Invariant::AnchorUnusedWeights => "anchor_unused_weights",
            Invariant::SkinBinding => "skin_binding",
            Invariant::SkinConnectingSpring => "skin_connecting_spring",
            Invariant::SkinSpringOrder => "skin_spring_order",
            Invariant::FePieceHeld => "fe_piece_held",
            Invariant::TieEnds => "tie_ends",
            Invariant::Scene => "scene",
            Invariant::FormatRule => "format_rule",
        }
    }
}

impl std::fmt::Display for Invariant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Tolerances and limits of a check. Lengths in metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckOptions {
    /// How far a joint pivot may be from each body's surface when it is outside it.
    pub pivot_tolerance_m: f64,
    /// How far along its lateral line from the pivot a bilateral joint's articulations may
    /// be (0: no bilateral joints, every pivot must be on both surfaces).
    pub bilateral_reach_m: f64,
    /// How far a constraint's bone end may be from the bone's surface.
    pub anchor_tolerance_m: f64,
    /// How far apart the two joint frames' origins may be in the world at rest.
    pub joint_frame_tolerance_m: f64,
    /// How far a revolute joint's rest rotation may turn off its axis, and a rest angle lie
    /// outside its limits, rad.
    pub joint_rest_tolerance_rad: f64,
    /// Relative difference allowed between a stored and the recomputed rest volume.
    pub rest_volume_rel: f64,
    /// How far the sum of an FE anchor's weights may be from 1.
    pub weight_sum_tolerance: f64,
    /// How negative an FE anchor's weight may be (a point on a face gives −0 to −1e-16), and
    /// how far the weights may be from the element's shape functions.
    pub weight_inside_tolerance: f64,
    /// Relative tolerance of the inertia triangle inequality (`c ≤ (a + b)(1 + rel)`).
    pub inertia_rel: f64,
    /// Violations listed per invariant in the report (all are counted).
    pub max_listed: usize,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions {
            pivot_tolerance_m: 5e-3,
            bilateral_reach_m: 0.08,
            anchor_tolerance_m: 1e-3,
            joint_frame_tolerance_m: 1e-6,
            joint_rest_tolerance_rad: 1e-6,
            rest_volume_rel: 1e-9,
            weight_sum_tolerance: 1e-9,
            weight_inside_tolerance: 1e-6,
            inertia_rel: 1e-9,
            max_listed: 100,
        }
    }
}

/// One broken invariant at one place.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Violation {
    /// Which invariant.
    pub invariant: Invariant,
    /// Where: the body, joint, element, spring, anchor or vertex, by index and name
    /// (`body 1 "skull"`, `fe_body 0 "sternohyoid" element 2 (tet4)`, `spring 8 (constraint)`).
    pub item: String,
    /// What is wrong, with the values.
    pub detail: String,
}

/// How one invariant fared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InvariantSummary {
    /// Which invariant.
    pub invariant: Invariant,
    /// How many items (values, elements, springs...) were checked.
    pub checked: u64,
    /// How many of them break it.
    pub violations: u64,
    /// How many of those are listed in [`CheckReport::violations`] (at most
    /// [`CheckOptions::max_listed`]).
    pub listed: u64,
}

/// Group sizes of the model.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ModelCounts {
    /// Rigid bodies.
    pub bodies: usize,
    /// Surface triangles over all rigid bodies.
    pub surface_triangles: usize,
    /// Joints.
    pub joints: usize,
    /// Actuators.
    pub actuators: usize,
    /// Springs of every kind.
    pub springs: usize,
    /// Springs of kind constraint.
    pub constraint_springs: usize,
    /// Anchors.
    pub anchors: usize,
    /// FE bodies.
    pub fe_bodies: usize,
    /// FE nodes over all FE bodies.
    pub fe_nodes: usize,
    /// FE elements over all FE bodies.
    pub fe_elements: usize,
    /// Skin vertices.
    pub skin_vertices: usize,
    /// Skin render triangles.
    pub skin_triangles: usize,
    /// Springs of the skin.
    pub skin_springs: usize,
}

/// Masses, kg (a NaN mass gives null in JSON).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Totals {
    /// Sum of the rigid bodies' masses.
    pub rigid_mass_kg: f64,
    /// Sum of the FE bodies' lumped node masses.
    pub fe_mass_kg: f64,
    /// Sum of the skin's vertex masses.
    pub skin_mass_kg: f64,
    /// All three.
    pub total_mass_kg: f64,
}

/// Measured figures of one FE body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeBodyFigures {
    /// FE body index.
    pub index: usize,
    /// Its name.
    pub name: String,
    /// Number of elements.
    pub elements: usize,
    /// Elements whose nodes could be measured (indices in range, coordinates finite).
    pub measured: usize,
    /// Sum of the recomputed element volumes, m³.
    pub volume_m3: f64,
    /// Smallest recomputed element volume, m³ (null without measured elements).
    pub min_volume_m3: Option<f64>,
    /// Smallest corner scaled Jacobian over the elements (null without measured elements).
    pub min_scaled_jacobian: Option<f64>,
    /// The element with that scaled Jacobian.
    pub worst_element: Option<usize>,
    /// Sum of the lumped node masses, kg.
    pub mass_kg: f64,
    /// Density times the recomputed volume, kg (equals `mass_kg` for row-sum lumping).
    pub density_volume_kg: f64,
}

/// Measured figures of one joint at rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointFigures {
    /// Joint index.
    pub index: usize,
    /// Its name.
    pub name: String,
    /// The pivot (midpoint of both joint frames' origins) in the world, m.
    pub pivot_m: Option<[f64; 3]>,
    /// Distance between both joint frames' origins at rest, m.
    pub frame_gap_m: Option<f64>,
    /// Signed distance of the pivot to the parent's surface (negative inside), m.
    pub parent_distance_m: Option<f64>,
    /// Signed distance of the pivot to the child's surface (negative inside), m.
    pub child_distance_m: Option<f64>,
    /// For a pivot off a surface: on each side of it (+ and − along the joint's lateral
    /// line), the smallest distance of a point of that line to both bodies' surfaces (the
    /// larger of the two), m.
    pub lateral_distances_m: Option<[f64; 2]>,
    /// Whether the joint passed as bilateral (both lateral distances within the tolerance).
    pub bilateral: bool,
}

/// Measured figures of the soft constraints.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ConstraintFigures {
    /// Bone ends measured.
    pub measured: usize,
    /// Largest distance of a bone end to its bone's surface, m.
    pub max_distance_m: Option<f64>,
    /// Mean distance, m.
    pub mean_distance_m: Option<f64>,
}

/// The outcome of a check: what `nape-check --json` prints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckReport {
    /// `nape-check`.
    pub tool: String,
    /// Its version.
    pub tool_version: String,
    /// The file checked (null for an in-memory model).
    pub file: Option<String>,
    /// Whether the file could be read (false: `error` says why; exit code 2).
    pub readable: bool,
    /// Why the file could not be read.
    pub error: Option<String>,
    /// Whether every invariant holds (exit code 0; otherwise 1, or 2 when unreadable).
    pub ok: bool,
    /// Total number of violations (listed or not).
    pub violation_count: u64,
    /// The tolerances used.
    pub options: CheckOptions,
    /// Group sizes.
    pub counts: ModelCounts,
    /// Masses.
    pub totals: Totals,
    /// One summary per invariant, in [`Invariant::ALL`] order.
    pub invariants: Vec<InvariantSummary>,
    /// The violations, in check order, at most [`CheckOptions::max_listed`] per invariant.
    pub violations: Vec<Violation>,
    /// Per FE body: volumes, the smallest scaled Jacobian, masses.
    pub fe_bodies: Vec<FeBodyFigures>,
    /// Per joint: pivot distances.
    pub joints: Vec<JointFigures>,
    /// Constraint anchor distances.
    pub constraints: ConstraintFigures,
}

impl CheckReport {
    /// The report for a file that could not be read.
    pub fn unreadable(file: Option<String>, error: String, options: &CheckOptions) -> Self {
        CheckReport {
            file,
            readable: false,
            error: Some(error),
            ok: false,
            ..CheckReport::empty(options)
        }
    }

    fn empty(options: &CheckOptions) -> Self {
        CheckReport {
            tool: "nape-check".into(),
            tool_version: env!("CARGO_PKG_VERSION").into(),
            file: None,
            readable: true,
            error: None,
            ok: true,
            violation_count: 0,
            options: options.clone(),
            counts: ModelCounts::default(),
            totals: Totals::default(),
            invariants: Vec::new(),
            violations: Vec::new(),
            fe_bodies: Vec::new(),
            joints: Vec::new(),
            constraints: ConstraintFigures::default(),
        }
    }

    /// The summary of one invariant.
    pub fn summary(&self, invariant: Invariant) -> Option<&InvariantSummary> {
        self.invariants.iter().find(|s| s.invariant == invariant)
    }

    /// Whether `invariant` has at least one violation.
    pub fn violates(&self, invariant: Invariant) -> bool {
        self.summary(invariant).is_some_and(|s| s.violations > 0)
    }

    /// The report as pretty JSON (deterministic: same model and options, same text).
    pub fn to_json(&self) -> String {
        // Plain data with string keys: serialization cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// A readable summary: verdict, sizes, the invariants checked, every listed violation.
    pub fn human(&self) -> String {
        let mut s = String::new();
        let file = self.file.as_deref().unwrap_or("<model>");
        if !self.readable {
            let _ = writeln!(
                s,
                "nape-check: UNREADABLE: {}",
                self.error.as_deref().unwrap_or(file)
            );
            return s;
        }
        let broken = self.invariants.iter().filter(|i| i.violations > 0).count();
        if self.ok {
            let _ = writeln!(s, "nape-check: {file}: OK, every invariant holds");
        } else {
            let _ = writeln!(
                s,
                "nape-check: {file}: FAIL, {} violation{} of {broken} invariant{}",
                self.violation_count,
                if self.violation_count == 1 { "" } else { "s" },
                if broken == 1 { "" } else { "s" }
            );
        }
        let c = &self.counts;
        let _ = writeln!(
            s,
            "  {} bodies ({} surface triangles), {} joints, {} actuators, {} springs ({} constraints), {} anchors",
            c.bodies,
            c.surface_triangles,
            c.joints,
            c.actuators,
            c.springs,
            c.constraint_springs,
            c.anchors
        );
        let _ = writeln!(
            s,
            "  {} FE bodies ({} nodes, {} elements), skin {} vertices, {} triangles, {} springs",
            c.fe_bodies,
            c.fe_nodes,
            c.fe_elements,
            c.skin_vertices,
            c.skin_triangles,
            c.skin_springs
        );
        let t = &self.totals;
        let _ = writeln!(
            s,
            "  mass {:.6} kg (rigid {:.6}, FE {:.6}, skin {:.6})",
            t.total_mass_kg, t.rigid_mass_kg, t.fe_mass_kg, t.skin_mass_kg
        );
        for f in &self.fe_bodies {
            let _ = writeln!(
                s,
                "  FE body {} {:?}: {} elements, volume {:.4} cm3, min scaled Jacobian {}",
                f.index,
                f.name,
                f.elements,
                f.volume_m3 * 1e6,
                f.min_scaled_jacobian
                    .map_or("-".to_string(), |j| format!("{j:.4}"))
            );
        }
        for j in &self.joints {
            let mm = |d: Option<f64>| d.map_or("-".to_string(), |d| format!("{:.3} mm", d * 1e3));
            let _ = write!(
                s,
                "  joint {} {:?}: pivot to parent surface {}, to child surface {} (negative: inside)",
                j.index,
                j.name,
                mm(j.parent_distance_m),
                mm(j.child_distance_m)
            );
            if let Some([a, b]) = j.lateral_distances_m {
                let _ = write!(
                    s,
                    "; {}: articulations {} and {} from both surfaces",
                    if j.bilateral {
                        "bilateral"
                    } else {
                        "not bilateral"
                    },
                    mm(Some(a)),
                    mm(Some(b))
                );
            }
            let _ = writeln!(s);
        }
        if let Some(d) = self.constraints.max_distance_m {
            let _ = writeln!(
                s,
                "  {} constraint bone ends, at most {:.4} mm from their bone's surface",
                self.constraints.measured,
                d * 1e3
            );
        }
        let _ = writeln!(
            s,
            "  {:<27} {:>10} {:>10}",
            "invariant", "checked", "violations"
        );
        for i in &self.invariants {
            let _ = writeln!(
                s,
                "  {:<27} {:>10} {:>10}{}",
                i.invariant.name(),
                i.checked,
                i.violations,
                if i.violations > 0 { "  <-" } else { "" }
            );
        }
        if !self.violations.is_empty() {
            let _ = writeln!(s, "violations:");
            for v in &self.violations {
                let _ = writeln!(s, "  {}: {}: {}", v.invariant, v.item, v.detail);
            }
            let unlisted = self.violation_count - self.violations.len() as u64;
            if unlisted > 0 {
                let _ = writeln!(s, "  ... and {unlisted} more (see --json or --max-listed)");
            }
        }
        s
    }
}

/// Why a file could not be checked: it is missing or not a readable model (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not a structurally sound `.nape` file.
    #[error("{path}: not a readable nape model: {source}")]
    Format {
        /// The file.
        path: String,
        /// The cause.
        source: FormatError,
    },
}

/// Checks an in-memory model (the digest is not known, so [`Invariant::Digest`] checks
/// nothing).
pub fn check(model: &Model, options: &CheckOptions) -> CheckReport {
    checks::run(model, options, None)
}

/// Decodes a file's bytes with [`nape_format::read_unchecked`] and checks the model,
/// including its digest. A structural failure (header, dtypes, shapes, offsets) is an
/// error: there is no model to check.
pub fn check_bytes(bytes: &[u8], options: &CheckOptions) -> Result<CheckReport, FormatError> {
    let (model, _manifest, digest) = nape_format::read_unchecked(bytes)?;
    Ok(check_decoded(&model, &digest, options))
}

/// Checks a model that [`nape_format::read_unchecked`] decoded, with its digest status.
pub fn check_decoded(model: &Model, digest: &DigestStatus, options: &CheckOptions) -> CheckReport {
    checks::run(model, options, Some(digest))
}

/// Reads and checks a `.nape` file.
pub fn check_file(path: &Path, options: &CheckOptions) -> Result<CheckReport, CheckError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| CheckError::Io {
        path: name.clone(),
        source,
    })?;
    let mut report = check_bytes(&bytes, options).map_err(|source| CheckError::Format {
        path: name.clone(),
        source,
    })?;
    report.file = Some(name);
    Ok(report)
}
