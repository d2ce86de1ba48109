//! The checks, one function per group of invariants. None of them trusts an index or a
//! length: a model here may be anything `read_unchecked` decodes, or any in-memory value.
//!
//! A value that is not finite is a violation of [`Invariant::Finite`] and, where the
//! invariant is a condition on that value (a positive mass, a positive stiffness), of that
//! invariant too (`!(x > 0.0)` holds for NaN). Geometric checks that cannot compute with a
//! non-finite or out-of-range input skip it: it is reported under `finite` or `index_range`.

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use nape_format::{
    Anchor, BindingKind, DigestStatus, ElementKind, JointKind, MAX_ELEMENT_NODES, Model,
    SpringKind, UNIT_TOLERANCE,
};
use nape_volume::CellKind;
use nape_volume::quality::{cell_volume, corner_scaled_jacobians};
use nape_volume::shape::shape_functions;

use crate::geometry::{Frame, NoSurface, P, Surface, euler_xyz};
use crate::{
    CheckOptions, CheckReport, ConstraintFigures, FeBodyFigures, Invariant, InvariantSummary,
    JointFigures, ModelCounts, Totals, Violation,
};

/// Counts and violations as the checks go.
struct Ctx<'o> {
    o: &'o CheckOptions,
    /// Per invariant (indexed by `Invariant as usize`): checked, violations, listed.
    stats: [(u64, u64, u64); Invariant::ALL.len()],
    violations: Vec<Violation>,
}

impl<'o> Ctx<'o> {
    fn new(o: &'o CheckOptions) -> Self {
        Ctx {
            o,
            stats: [(0, 0, 0); Invariant::ALL.len()],
            violations: Vec::new(),
        }
    }

    fn checked(&mut self, inv: Invariant, n: usize) {
        self.stats[inv as usize].0 += n as u64;
    }

    fn fail(&mut self, inv: Invariant, item: String, detail: String) {
        let s = &mut self.stats[inv as usize];
        s.1 += 1;
        if (s.2 as usize) < self.o.max_listed {
            s.2 += 1;
            self.violations.push(Violation {
                invariant: inv,
                item,
                detail,
            });
        }
    }

    /// Counts one check of `inv`; on `!ok` records a violation (the strings are only built
    /// then).
    fn test(
        &mut self,
        inv: Invariant,
        ok: bool,
        item: impl FnOnce() -> String,
        detail: impl FnOnce() -> String,
    ) {
        self.checked(inv, 1);
        if !ok {
            self.fail(inv, item(), detail());
        }
    }

    fn total_violations(&self) -> u64 {
        self.stats.iter().map(|s| s.1).sum()
    }
}

// ---------------------------------------------------------------------------------------
// Item names

fn name_of(name: Option<&String>) -> String {
    format!("{:?}", name.map_or("?", |n| n.as_str()))
}

fn body_item(m: &Model, b: usize) -> String {
    format!("body {b} {}", name_of(m.bodies.get(b).map(|x| &x.name)))
}

fn joint_item(m: &Model, j: usize) -> String {
    format!("joint {j} {}", name_of(m.joints.get(j).map(|x| &x.name)))
}

fn actuator_item(m: &Model, a: usize) -> String {
    format!(
        "actuator {a} {}",
        name_of(m.actuators.get(a).map(|x| &x.name))
    )
}

fn fe_item(m: &Model, f: usize) -> String {
    format!(
        "fe_body {f} {}",
        name_of(m.fe_bodies.get(f).map(|x| &x.name))
    )
}

fn element_item(m: &Model, f: usize, e: usize, kind: ElementKind) -> String {
    format!("{} element {e} ({})", fe_item(m, f), kind_name(kind))
}

fn kind_name(kind: ElementKind) -> &'static str {
    match kind {
        ElementKind::Tet4 => "tet4",
        ElementKind::Wedge6 => "wedge6",
        ElementKind::Hex8 => "hex8",
    }
}

fn spring_kind_name(kind: SpringKind) -> &'static str {
    match kind {
        SpringKind::Epidermal => "epidermal",
        SpringKind::Connecting => "connecting",
        SpringKind::Constraint => "constraint",
        SpringKind::Crossed => "crossed",
        SpringKind::Tie => "tie",
    }
}

fn spring_item(m: &Model, s: usize) -> String {
    match m.springs.kind.get(s) {
        Some(&k) => format!("spring {s} ({})", spring_kind_name(k)),
        None => format!("spring {s}"),
    }
}

fn anchor_kind_name(a: &Anchor) -> &'static str {
    match a {
        Anchor::World { .. } => "world",
        Anchor::Rigid { .. } => "rigid",
        Anchor::FeElement { .. } => "fe_element",
        Anchor::FeNode { .. } => "fe_node",
        Anchor::SkinVertex { .. } => "skin_vertex",
    }
}

fn anchor_item(m: &Model, a: usize) -> String {
    match m.anchors.get(a) {
        Some(x) => format!("anchor {a} ({})", anchor_kind_name(x)),
        None => format!("anchor {a}"),
    }
}

fn binding_name(kind: BindingKind) -> &'static str {
    match kind {
        BindingKind::Static => "static",
        BindingKind::Rigid => "rigid",
        BindingKind::Fe => "fe",
    }
}

fn cell_kind(kind: ElementKind) -> CellKind {
    match kind {
        ElementKind::Tet4 => CellKind::Tet4,
        ElementKind::Wedge6 => CellKind::Wedge6,
        ElementKind::Hex8 => CellKind::Hex8,
    }
}

fn mm(d: f64) -> String {
    format!("{:.4} mm", d * 1e3)
}

// ---------------------------------------------------------------------------------------
// The driver

/// Runs every check; `digest` is the file's digest status (None for an in-memory model).
pub(crate) fn run(m: &Model, o: &CheckOptions, digest: Option<&DigestStatus>) -> CheckReport {
    let mut c = Ctx::new(o);
    if let Some(status) = digest {
        c.checked(Invariant::Digest, 1);
        if let DigestStatus::Mismatch { stored, computed } = status {
            c.fail(
                Invariant::Digest,
                "file".into(),
                format!(
                    "the stored content digest {stored} does not match the content's {computed}"
                ),
            );
        }
    }
    finite(&mut c, m);
    indices(&mut c, m);
    lengths(&mut c, m);
    names_and_provenance(&mut c, m);
    unit_norms(&mut c, m);
    masses(&mut c, m);
    inertia(&mut c, m);
    let mut surfaces = Surfaces::new(m.bodies.len());
    let joints = joints(&mut c, m, &mut surfaces);
    actuators(&mut c, m);
    springs(&mut c, m);
    let constraints = constraints(&mut c, m, &mut surfaces);
    materials(&mut c, m);
    let fe_bodies = elements(&mut c, m);
    anchors(&mut c, m);
    skin(&mut c, m);
    fe_pieces(&mut c, m);
    tie_springs(&mut c, m);
    scene(&mut c, m);
    // The safety net: a model whose named invariants all hold must also pass the format's
    // own validation, so that a file nape-check passes always reads.
    c.checked(Invariant::FormatRule, 1);
    if c.total_violations() == 0
        && let Err(e) = m.validate()
    {
        c.fail(Invariant::FormatRule, "model".into(), e.to_string());
    }

    let mut report = CheckReport::empty(o);
    report.invariants = Invariant::ALL
        .iter()
        .map(|&inv| {
            let (checked, violations, listed) = c.stats[inv as usize];
            InvariantSummary {
                invariant: inv,
                checked,
                violations,
                listed,
            }
        })
        .collect();
    report.violation_count = c.total_violations();
    report.ok = report.violation_count == 0;
    report.violations = c.violations;
    report.counts = counts(m);
    report.totals = totals(m);
    report.fe_bodies = fe_bodies;
    report.joints = joints;
    report.constraints = constraints;
    report
}

fn counts(m: &Model) -> ModelCounts {
    ModelCounts {
        bodies: m.bodies.len(),
        surface_triangles: m.bodies.iter().map(|b| b.surface_triangles.len()).sum(),
        joints: m.joints.len(),
        actuators: m.actuators.len(),
        springs: m.springs.len(),
        constraint_springs: m
            .springs
            .kind
            .iter()
            .filter(|&&k| k == SpringKind::Constraint)
            .count(),
        anchors: m.anchors.len(),
        fe_bodies: m.fe_bodies.len(),
        fe_nodes: m.fe_bodies.iter().map(|f| f.nodes.len()).sum(),
        fe_elements: m.fe_bodies.iter().map(|f| f.element_kinds.len()).sum(),
        skin_vertices: m.skin.vertices.len(),
        skin_triangles: m.skin.triangles.len(),
        skin_springs: m.skin.springs.len(),
    }
}

fn totals(m: &Model) -> Totals {
    let rigid: f64 = m.bodies.iter().map(|b| b.mass).sum();
    let fe: f64 = m.fe_bodies.iter().flat_map(|f| &f.node_masses).sum();
    let skin: f64 = m.skin.vertex_masses.iter().sum();
    Totals {
        rigid_mass_kg: rigid,
        fe_mass_kg: fe,
        skin_mass_kg: skin,
        total_mass_kg: rigid + fe + skin,
    }
}

// ---------------------------------------------------------------------------------------
// Finite values

/// Checks every value of `values`; violations name `item` and `field[i]` (or `field` for a
/// single value).
fn fin(c: &mut Ctx, item: &dyn Fn() -> String, field: &str, values: &[f64]) {
    c.checked(Invariant::Finite, values.len());
    for (i, v) in values.iter().enumerate() {
        if !v.is_finite() {
            let at = if values.len() == 1 {
                field.to_string()
            } else {
                format!("{field}[{i}]")
            };
            c.fail(Invariant::Finite, item(), format!("{at} = {v}"));
        }
    }
}

/// Checks rows of 3 (positions), naming the row.
fn fin_rows(c: &mut Ctx, item: &dyn Fn() -> String, field: &str, rows: &[[f64; 3]]) {
    c.checked(Invariant::Finite, rows.len() * 3);
    for (r, row) in rows.iter().enumerate() {
        if !row.iter().all(|v| v.is_finite()) {
            c.fail(Invariant::Finite, item(), format!("{field} {r} = {row:?}"));
        }
    }
}

fn finite(c: &mut Ctx, m: &Model) {
    for (b, body) in m.bodies.iter().enumerate() {
        let item = || body_item(m, b);
        fin(c, &item, "mass", &[body.mass]);
        fin(c, &item, "com", &body.com);
        fin(c, &item, "inertia", &body.inertia);
        fin(c, &item, "rest translation", &body.rest_pose.translation);
        fin(c, &item, "rest rotation", &body.rest_pose.rotation);
        fin_rows(c, &item, "surface vertex", &body.surface_vertices);
    }
    for (j, joint) in m.joints.iter().enumerate() {
        let item = || joint_item(m, j);
        if let JointKind::Revolute { axis } = &joint.kind {
            fin(c, &item, "axis", axis);
        }
        fin(
            c,
            &item,
            "parent translation",
            &joint.parent_frame.translation,
        );
        fin(c, &item, "parent rotation", &joint.parent_frame.rotation);
        fin(
            c,
            &item,
            "child translation",
            &joint.child_frame.translation,
        );
        fin(c, &item, "child rotation", &joint.child_frame.rotation);
        let limits: Vec<f64> = joint.limits.iter().flatten().copied().collect();
        fin(c, &item, "limits", &limits);
    }
    for (a, act) in m.actuators.iter().enumerate() {
        let item = || actuator_item(m, a);
        for (field, v) in [
            ("f_o", act.f_o),
            ("l_o", act.l_o),
            ("l_max", act.l_max),
            ("gamma", act.gamma),
            ("d_m", act.d_m),
            ("tendon_ratio", act.tendon_ratio),
        ] {
            fin(c, &item, field, &[v]);
        }
    }
    let sp = &m.springs;
    for (field, values) in [("k", &sp.k), ("d", &sp.d), ("rest_length", &sp.rest_length)] {
        c.checked(Invariant::Finite, values.len());
        for (s, v) in values.iter().enumerate() {
            if !v.is_finite() {
                c.fail(
                    Invariant::Finite,
                    spring_item(m, s),
                    format!("{field} = {v}"),
                );
            }
        }
    }
    for (f, fe) in m.fe_bodies.iter().enumerate() {
        let item = || fe_item(m, f);
        fin_rows(c, &item, "node", &fe.nodes);
        fin(c, &item, "node masses", &fe.node_masses);
        fin(c, &item, "rest volumes", &fe.rest_volumes);
        let mat = &fe.material;
        for (field, v) in [
            ("youngs_modulus", mat.youngs_modulus),
            ("poisson_ratio", mat.poisson_ratio),
            ("density", mat.density),
            ("rayleigh_alpha", mat.rayleigh_alpha),
            ("rayleigh_beta", mat.rayleigh_beta),
        ] {
            fin(c, &item, field, &[v]);
        }
    }
    for (a, anchor) in m.anchors.iter().enumerate() {
        let item = || anchor_item(m, a);
        match anchor {
            Anchor::World { point } | Anchor::Rigid { point, .. } => fin(c, &item, "point", point),
            Anchor::FeElement { weights, .. } => fin(c, &item, "weights", weights),
            Anchor::FeNode { .. } | Anchor::SkinVertex { .. } => {}
        }
    }
    let skin_item = || "skin".to_string();
    fin_rows(c, &skin_item, "vertex", &m.skin.vertices);
    fin(c, &skin_item, "vertex masses", &m.skin.vertex_masses);
    if let Some(scene) = &m.scene {
        let item = || format!("scene {:?}", scene.name);
        fin(c, &item, "duration", &[scene.duration]);
        fin(c, &item, "gravity", &scene.gravity);
        fin(c, &item, "roi_z", &scene.roi_z);
        for (t, track) in scene.joint_tracks.iter().enumerate() {
            let item = || format!("scene joint track {t}");
            fin(c, &item, "times", &track.times);
            fin_rows(c, &item, "value", &track.values);
        }
        for (t, track) in scene.activation_tracks.iter().enumerate() {
            let item = || format!("scene activation track {t}");
            fin(c, &item, "times", &track.times);
            fin(c, &item, "values", &track.values);
        }
    }
}

// ---------------------------------------------------------------------------------------
// Indices and lengths

fn idx(c: &mut Ctx, item: &dyn Fn() -> String, what: &dyn Fn() -> String, i: u32, len: usize) {
    c.test(Invariant::IndexRange, (i as usize) < len, item, || {
        format!("{} = {i} is out of range (must be below {len})", what())
    });
}

fn indices(c: &mut Ctx, m: &Model) {
    let nb = m.bodies.len();
    let nf = m.fe_bodies.len();
    let na = m.anchors.len();
    let ns = m.springs.len();
    let nv = m.skin.vertices.len();
    for (b, body) in m.bodies.iter().enumerate() {
        let n = body.surface_vertices.len();
        for (t, tri) in body.surface_triangles.iter().enumerate() {
            for (k, &i) in tri.iter().enumerate() {
                idx(
                    c,
                    &|| body_item(m, b),
                    &|| format!("surface triangle {t} corner {k}"),
                    i,
                    n,
                );
            }
        }
    }
    for (j, joint) in m.joints.iter().enumerate() {
        idx(
            c,
            &|| joint_item(m, j),
            &|| "parent".into(),
            joint.parent,
            nb,
        );
        idx(c, &|| joint_item(m, j), &|| "child".into(), joint.child, nb);
    }
    for (a, act) in m.actuators.iter().enumerate() {
        for (e, &i) in act.anchors.iter().enumerate() {
            idx(c, &|| actuator_item(m, a), &|| format!("anchor {e}"), i, na);
        }
    }
    for (s, pair) in m.springs.anchors.iter().enumerate() {
        for (e, &i) in pair.iter().enumerate() {
            idx(c, &|| spring_item(m, s), &|| format!("anchor {e}"), i, na);
        }
    }
    for (a, anchor) in m.anchors.iter().enumerate() {
        let item = || anchor_item(m, a);
        match *anchor {
            Anchor::World { .. } => {}
            Anchor::Rigid { body, .. } => idx(c, &item, &|| "body".into(), body, nb),
            Anchor::FeElement {
                fe_body, element, ..
            } => {
                idx(c, &item, &|| "fe_body".into(), fe_body, nf);
                if let Some(fe) = m.fe_bodies.get(fe_body as usize) {
                    let ne = fe.element_kinds.len();
                    idx(c, &item, &|| "element".into(), element, ne);
                }
            }
            Anchor::FeNode { fe_body, node } => {
                idx(c, &item, &|| "fe_body".into(), fe_body, nf);
                if let Some(fe) = m.fe_bodies.get(fe_body as usize) {
                    idx(c, &item, &|| "node".into(), node, fe.nodes.len());
                }
            }
            Anchor::SkinVertex { vertex } => idx(c, &item, &|| "vertex".into(), vertex, nv),
        }
    }
    for (f, fe) in m.fe_bodies.iter().enumerate() {
        let n = fe.nodes.len();
        for (k, &i) in fe.connectivity.iter().enumerate() {
            idx(
                c,
                &|| fe_item(m, f),
                &|| format!("connectivity entry {k}"),
                i,
                n,
            );
        }
    }
    for (t, tri) in m.skin.triangles.iter().enumerate() {
        for (k, &i) in tri.iter().enumerate() {
            idx(
                c,
                &|| "skin".into(),
                &|| format!("triangle {t} corner {k}"),
                i,
                nv,
            );
        }
    }
    for (k, &s) in m.skin.springs.iter().enumerate() {
        idx(c, &|| "skin".into(), &|| format!("spring entry {k}"), s, ns);
    }
    for (v, binding) in m.skin.bindings.iter().enumerate() {
        idx(
            c,
            &|| format!("skin vertex {v}"),
            &|| "binding anchor".into(),
            binding.anchor,
            na,
        );
    }
    if let Some(scene) = &m.scene {
        for (t, track) in scene.joint_tracks.iter().enumerate() {
            let item = || format!("scene joint track {t}");
            idx(c, &item, &|| "joint".into(), track.joint, m.joints.len());
        }
        for (t, track) in scene.activation_tracks.iter().enumerate() {
            let item = || format!("scene activation track {t}");
            idx(
                c,
                &item,
                &|| "actuator".into(),
                track.actuator,
                m.actuators.len(),
            );
        }
    }
}

fn same_len(c: &mut Ctx, item: &dyn Fn() -> String, what: &str, len: usize, want: usize) {
    c.test(Invariant::ArrayLengths, len == want, item, || {
        format!("{len} {what} for {want}")
    });
}

fn lengths(c: &mut Ctx, m: &Model) {
    let sp = &m.springs;
    let n = sp.kind.len();
    let springs = || "springs".to_string();
    same_len(c, &springs, "anchor pairs", sp.anchors.len(), n);
    same_len(c, &springs, "stiffnesses", sp.k.len(), n);
    same_len(c, &springs, "dampings", sp.d.len(), n);
    same_len(c, &springs, "rest lengths", sp.rest_length.len(), n);
    for (f, fe) in m.fe_bodies.iter().enumerate() {
        let item = || fe_item(m, f);
        same_len(
            c,
            &item,
            "node masses",
            fe.node_masses.len(),
            fe.nodes.len(),
        );
        same_len(
            c,
            &item,
            "rest volumes",
            fe.rest_volumes.len(),
            fe.element_kinds.len(),
        );
        let needed: usize = fe.element_kinds.iter().map(|k| k.nodes()).sum();
        same_len(
            c,
            &item,
            "connectivity entries",
            fe.connectivity.len(),
            needed,
        );
    }
    let skin = || "skin".to_string();
    let nv = m.skin.vertices.len();
    same_len(c, &skin, "vertex masses", m.skin.vertex_masses.len(), nv);
    same_len(c, &skin, "bindings", m.skin.bindings.len(), nv);
    if let Some(scene) = &m.scene {
        for (t, track) in scene.joint_tracks.iter().enumerate() {
            let item = || format!("scene joint track {t}");
            same_len(c, &item, "values", track.values.len(), track.times.len());
        }
        for (t, track) in scene.activation_tracks.iter().enumerate() {
            let item = || format!("scene activation track {t}");
            same_len(c, &item, "values", track.values.len(), track.times.len());
        }
    }
}

// ---------------------------------------------------------------------------------------
// Names, provenance, unit norms

fn unique_names<'a>(c: &mut Ctx, group: &str, names: impl Iterator<Item = &'a str>) {
    let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, name) in names.enumerate() {
        c.checked(Invariant::Names, 1);
        if name.is_empty() {
            c.fail(
                Invariant::Names,
                format!("{group} {i}"),
                "empty name".into(),
            );
        } else if let Some(first) = seen.get(name) {
            c.fail(
                Invariant::Names,
                format!("{group} {i} {name:?}"),
                format!("duplicate name (first used by {group} {first})"),
            );
        } else {
            seen.insert(name, i);
        }
    }
}

fn is_sha256(s: &str) -> bool {
    s.len() == 64 && s.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
}

fn names_and_provenance(c: &mut Ctx, m: &Model) {
    unique_names(c, "body", m.bodies.iter().map(|b| b.name.as_str()));
    unique_names(c, "joint", m.joints.iter().map(|b| b.name.as_str()));
    unique_names(c, "actuator", m.actuators.iter().map(|b| b.name.as_str()));
    unique_names(c, "fe_body", m.fe_bodies.iter().map(|b| b.name.as_str()));
    if let Some(scene) = &m.scene {
        c.test(
            Invariant::Names,
            !scene.name.is_empty(),
            || "scene".into(),
            || "empty name".into(),
        );
    }
    let p = &m.provenance;
    c.test(
        Invariant::Provenance,
        p.pipeline_sha256.is_empty() || is_sha256(&p.pipeline_sha256),
        || "provenance".into(),
        || {
            format!(
                "pipeline_sha256 {:?} is not 64 lowercase hex digits",
                p.pipeline_sha256
            )
        },
    );
    for (i, input) in p.inputs.iter().enumerate() {
        c.test(
            Invariant::Provenance,
            is_sha256(&input.sha256),
            || format!("provenance input {i} {:?}", input.path),
            || format!("sha256 {:?} is not 64 lowercase hex digits", input.sha256),
        );
    }
}

fn unit(c: &mut Ctx, item: &dyn Fn() -> String, what: &str, v: &[f64]) {
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    c.test(
        Invariant::UnitNorm,
        (norm - 1.0).abs() <= UNIT_TOLERANCE,
        item,
        || format!("{what} {v:?} has norm {norm}, not 1 (tolerance {UNIT_TOLERANCE})"),
    );
}

fn unit_norms(c: &mut Ctx, m: &Model) {
    for (b, body) in m.bodies.iter().enumerate() {
        unit(
            c,
            &|| body_item(m, b),
            "rest rotation",
            &body.rest_pose.rotation,
        );
    }
    for (j, joint) in m.joints.iter().enumerate() {
        let item = || joint_item(m, j);
        unit(c, &item, "parent rotation", &joint.parent_frame.rotation);
        unit(c, &item, "child rotation", &joint.child_frame.rotation);
        if let JointKind::Revolute { axis } = &joint.kind {
            unit(c, &item, "axis", axis);
        }
    }
}

// ---------------------------------------------------------------------------------------
// Masses and inertia

fn masses(c: &mut Ctx, m: &Model) {
    for (b, body) in m.bodies.iter().enumerate() {
        c.test(
            Invariant::Mass,
            body.mass > 0.0 && body.mass.is_finite(),
            || body_item(m, b),
            || format!("mass {} kg is not positive", body.mass),
        );
    }
    for (f, fe) in m.fe_bodies.iter().enumerate() {
        for (n, &mass) in fe.node_masses.iter().enumerate() {
            c.test(
                Invariant::Mass,
                mass > 0.0 && mass.is_finite(),
                || format!("{} node {n}", fe_item(m, f)),
                || format!("lumped mass {mass} kg is not positive"),
            );
        }
    }
    for (v, &mass) in m.skin.vertex_masses.iter().enumerate() {
        match m.skin.bindings.get(v).map(|b| b.kind) {
            Some(BindingKind::Static) => c.test(
                Invariant::Mass,
                mass >= 0.0 && mass.is_finite(),
                || format!("skin vertex {v} (static)"),
                || format!("mass {mass} kg is negative"),
            ),
            Some(kind) => c.test(
                Invariant::Mass,
                mass > 0.0 && mass.is_finite(),
                || format!("skin vertex {v} ({})", binding_name(kind)),
                || format!("mass {mass} kg of a simulated vertex is not positive"),
            ),
            None => {} // no binding: array_lengths
        }
    }
}

fn inertia(c: &mut Ctx, m: &Model) {
    let rel = c.o.inertia_rel;
    for (b, body) in m.bodies.iter().enumerate() {
        let i = body.inertia;
        if !i.iter().all(|v| v.is_finite()) {
            continue;
        }
        let t = Matrix3::new(i[0], i[3], i[4], i[3], i[1], i[5], i[4], i[5], i[2]);
        let mut e: Vec<f64> = SymmetricEigen::new(t).eigenvalues.iter().copied().collect();
        e.sort_by(f64::total_cmp);
        let (a, bb, cc) = (e[0], e[1], e[2]);
        let spd = a > 0.0;
        c.test(
            Invariant::InertiaSpd,
            spd,
            || body_item(m, b),
            || {
                format!(
                    "inertia {i:?} kg m2 is not positive definite (principal moments {a:e}, {bb:e}, {cc:e})"
                )
            },
        );
        if spd {
            c.test(
                Invariant::InertiaTriangle,
                cc <= (a + bb) * (1.0 + rel),
                || body_item(m, b),
                || {
                    format!(
                        "principal moments {a:e}, {bb:e}, {cc:e} kg m2 break the triangle inequality ({cc:e} > {a:e} + {bb:e})"
                    )
                },
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// Joints

/// Body surfaces, built when first needed (`None` inside: not built yet).
struct Surfaces {
    built: Vec<Option<Result<Surface, NoSurface>>>,
}

impl Surfaces {
    fn new(n: usize) -> Self {
        Surfaces {
            built: (0..n).map(|_| None).collect(),
        }
    }

    /// The surface of body `b` (which must exist in `m`).
    fn get(&mut self, m: &Model, b: usize) -> Option<&Result<Surface, NoSurface>> {
        let slot = self.built.get_mut(b)?;
        if slot.is_none() {
            *slot = Some(Surface::of(m.bodies.get(b)?));
        }
        slot.as_ref()
    }
}

/// Signed distance of a world point to body `b`'s surface (negative inside); `Err` when the
/// body has no surface triangles, `Ok(None)` when its pose or surface is unusable for
/// reasons reported elsewhere.
fn signed_distance(
    m: &Model,
    surfaces: &mut Surfaces,
    b: usize,
    world: &P,
) -> Result<Option<f64>, NoSurface> {
    let Some(frame) = m.bodies.get(b).and_then(|x| Frame::of(&x.rest_pose)) else {
        return Ok(None);
    };
    let local = frame.inverse_apply(world);
    match surfaces.get(m, b) {
        None | Some(Err(NoSurface::Broken)) => Ok(None),
        Some(Err(NoSurface::Empty)) => Err(NoSurface::Empty),
        Some(Ok(s)) => {
            let d = s.distance(&local);
            Ok(Some(if s.contains(&local) { -d } else { d }))
        }
    }
}

/// Step of the search along a bilateral joint's lateral line, metres (distances are
/// 1-Lipschitz, so the best sample is within half a step of the best point).
const LATERAL_STEP_M: f64 = 2.5e-4;

/// On the half-line from `pivot` along `dir` (world, unit), up to the bilateral reach: the
/// smallest over its points of the larger of the two bodies' surface distances (unsigned),
/// metres; infinite when a surface is unusable.
fn bilateral_side(
    m: &Model,
    surfaces: &mut Surfaces,
    bodies: [usize; 2],
    pivot: &P,
    dir: &Vector3<f64>,
    o: &CheckOptions,
) -> f64 {
    let frames = bodies.map(|b| m.bodies.get(b).and_then(|x| Frame::of(&x.rest_pose)));
    let steps = (o.bilateral_reach_m / LATERAL_STEP_M).ceil().min(1e6) as usize;
    let mut best = f64::INFINITY;
    for k in 1..=steps {
        let q = pivot + dir * (k as f64 * LATERAL_STEP_M);
        let mut worst = 0.0f64;
        for (b, frame) in bodies.iter().zip(&frames) {
            let d = match (frame, surfaces.get(m, *b)) {
                (Some(f), Some(Ok(s))) => s.distance(&f.inverse_apply(&q)),
                _ => f64::INFINITY,
            };
            worst = worst.max(d);
        }
        best = best.min(worst);
    }
    best
}

fn joints(c: &mut Ctx, m: &Model, surfaces: &mut Surfaces) -> Vec<JointFigures> {
    let o = c.o;
    let mut figures = Vec::with_capacity(m.joints.len());
    for (j, joint) in m.joints.iter().enumerate() {
        let item = || joint_item(m, j);
        let (p, ch) = (joint.parent as usize, joint.child as usize);
        c.test(
            Invariant::JointBodies,
            joint.parent != joint.child,
            item,
            || format!("parent and child are the same body {}", joint.parent),
        );
        let dofs = joint.kind.dofs();
        for (d, &[lo, hi]) in joint.limits.iter().enumerate() {
            if !(lo.is_finite() && hi.is_finite()) {
                continue;
            }
            if d < dofs {
                c.test(Invariant::JointLimits, lo <= hi, item, || {
                    format!("limit {d}: min {lo} rad is above max {hi} rad")
                });
            } else {
                c.test(Invariant::JointLimits, lo == 0.0 && hi == 0.0, item, || {
                    format!("limit {d} of a revolute joint is [{lo}, {hi}], not [0, 0]")
                });
            }
        }

        let mut fig = JointFigures {
            index: j,
            name: joint.name.clone(),
            pivot_m: None,
            frame_gap_m: None,
            parent_distance_m: None,
            child_distance_m: None,
            lateral_distances_m: None,
            bilateral: false,
        };
        let world = |b: usize, frame: &nape_format::Pose| -> Option<Frame> {
            let body = Frame::of(&m.bodies.get(b)?.rest_pose)?;
            Some(body.compose(&Frame::of(frame)?))
        };
        let (Some(fp), Some(fc)) = (world(p, &joint.parent_frame), world(ch, &joint.child_frame))
        else {
            figures.push(fig);
            continue; // an index out of range or a non-finite pose: reported already
        };
        let gap = (fp.translation - fc.translation).norm();
        fig.frame_gap_m = Some(gap);
        c.test(
            Invariant::JointFramesCoincide,
            gap <= o.joint_frame_tolerance_m,
            item,
            || {
                format!(
                    "the parent's and the child's joint frame origins are {} apart at rest (tolerance {})",
                    mm(gap),
                    mm(o.joint_frame_tolerance_m)
                )
            },
        );

        // The rest configuration: relative rotation of the child's joint frame.
        let rel = fp.rotation.inverse() * fc.rotation;
        let tol = o.joint_rest_tolerance_rad;
        let angles: Vec<f64> = match joint.kind {
            JointKind::Ball => euler_xyz(&rel).to_vec(),
            JointKind::Revolute { axis } => {
                let n = Vector3::from(axis);
                let norm = n.norm();
                if !(norm.is_finite() && norm > 0.0) {
                    Vec::new()
                } else {
                    let n = n / norm;
                    let q = rel.quaternion();
                    let v = q.imag();
                    let along = v.dot(&n);
                    let off = 2.0 * (v - n * along).norm();
                    c.test(Invariant::JointRestPose, off <= tol, item, || {
                        format!(
                            "at rest the child's joint frame is turned {off:.3e} rad off the revolute axis {axis:?}"
                        )
                    });
                    let mut angle = 2.0 * along.atan2(q.w);
                    if angle > std::f64::consts::PI {
                        angle -= 2.0 * std::f64::consts::PI;
                    } else if angle <= -std::f64::consts::PI {
                        angle += 2.0 * std::f64::consts::PI;
                    }
                    vec![angle]
                }
            }
        };
        for (d, &angle) in angles.iter().enumerate() {
            let [lo, hi] = joint.limits[d];
            if lo.partial_cmp(&hi).is_none_or(|o| o.is_gt()) {
                continue; // joint_limits
            }
            c.test(
                Invariant::JointRestPose,
                angle >= lo - tol && angle <= hi + tol,
                item,
                || format!("rest angle {d} = {angle:.6} rad is outside the limits [{lo}, {hi}]"),
            );
        }

        // The pivot on both surfaces.
        let pivot = P::from((fp.translation + fc.translation) * 0.5);
        fig.pivot_m = Some([pivot.x, pivot.y, pivot.z]);
        let mut measured = Vec::with_capacity(2);
        for (b, role) in [(p, "parent"), (ch, "child")] {
            match signed_distance(m, surfaces, b, &pivot) {
                Ok(None) => {}
                Err(_) => c.test(Invariant::JointPivotSurface, false, item, || {
                    format!("the {role} {} has no surface triangles", body_item(m, b))
                }),
                Ok(Some(d)) => {
                    if role == "parent" {
                        fig.parent_distance_m = Some(d);
                    } else {
                        fig.child_distance_m = Some(d);
                    }
                    measured.push((b, role, d));
                }
            }
        }
        // A bilateral joint (two articulations, one per side: the occipital condyles, the
        // lateral atlanto-axial joints, both TMJs, both cricothyroid joints) has its pivot
        // midway between them, away from bone by construction (docs/rig.md). It passes when
        // on each side of the pivot its lateral line (the revolute axis; for a ball joint the
        // joint frame's x axis, the anatomy's left-right axis at rest) has a point within the
        // tolerance of both bodies: where that side's articulation is.
        let far = measured.iter().any(|&(_, _, d)| d > o.pivot_tolerance_m);
        if far && measured.len() == 2 && o.bilateral_reach_m > 0.0 {
            let lateral = match joint.kind {
                JointKind::Revolute { axis } => Vector3::from(axis),
                JointKind::Ball => Vector3::x(),
            };
            let norm = lateral.norm();
            if norm.is_finite() && norm > 0.0 {
                let dir = fp.rotation * (lateral / norm);
                let sides = [1.0, -1.0]
                    .map(|side| bilateral_side(m, surfaces, [p, ch], &pivot, &(dir * side), o));
                fig.lateral_distances_m = Some(sides);
                fig.bilateral = sides.iter().all(|&d| d <= o.pivot_tolerance_m);
            }
        }
        for (b, role, d) in measured {
            let bilateral = fig.bilateral;
            let lateral = fig.lateral_distances_m;
            c.test(
                Invariant::JointPivotSurface,
                d <= o.pivot_tolerance_m || bilateral,
                item,
                || {
                    let mut text = format!(
                        "the pivot at [{:.4}, {:.4}, {:.4}] m is {} outside the surface of the {role} {} (tolerance {})",
                        pivot.x,
                        pivot.y,
                        pivot.z,
                        mm(d),
                        body_item(m, b),
                        mm(o.pivot_tolerance_m)
                    );
                    if let Some([a, bb]) = lateral {
                        text.push_str(&format!(
                            ", and it is not the midpoint of two articulations either: along the joint's lateral line the closest points to both bodies are {} (+ side) and {} (- side) from them (reach {})",
                            mm(a),
                            mm(bb),
                            mm(o.bilateral_reach_m)
                        ));
                    }
                    text
                },
            );
        }
        figures.push(fig);
    }
    figures
}

// ---------------------------------------------------------------------------------------
// Actuators, springs, constraints, materials

fn actuators(c: &mut Ctx, m: &Model) {
    for (a, act) in m.actuators.iter().enumerate() {
        let item = || actuator_item(m, a);
        let mut rule = |ok: bool, what: &str| {
            c.test(Invariant::ActuatorParameters, ok, item, || what.to_string());
        };
        rule(
            act.f_o > 0.0 && act.f_o.is_finite(),
            &format!("f_o = {} N is not positive", act.f_o),
        );
        rule(
            act.l_o > 0.0 && act.l_o < act.l_max && act.l_max.is_finite(),
            &format!(
                "l_o = {} m and l_max = {} m break 0 < l_o < l_max",
                act.l_o, act.l_max
            ),
        );
        rule(
            act.gamma >= 0.0 && act.gamma.is_finite(),
            &format!("gamma = {} is negative", act.gamma),
        );
        rule(
            act.d_m >= 0.0 && act.d_m.is_finite(),
            &format!("d_m = {} N is negative", act.d_m),
        );
        rule(
            act.tendon_ratio >= 0.0 && act.tendon_ratio < 1.0,
            &format!("tendon ratio {} is outside [0, 1)", act.tendon_ratio),
        );
    }
}

fn springs(c: &mut Ctx, m: &Model) {
    let sp = &m.springs;
    for (s, &l) in sp.rest_length.iter().enumerate() {
        c.test(
            Invariant::SpringRestLength,
            l > 0.0 && l.is_finite(),
            || spring_item(m, s),
            || format!("rest length {l} m is not positive and finite"),
        );
    }
    for (s, &k) in sp.k.iter().enumerate() {
        c.test(
            Invariant::SpringStiffness,
            k > 0.0 && k.is_finite(),
            || spring_item(m, s),
            || format!("stiffness {k} N/m is not positive and finite"),
        );
    }
    for (s, &d) in sp.d.iter().enumerate() {
        c.test(
            Invariant::SpringDamping,
            d >= 0.0 && d.is_finite(),
            || spring_item(m, s),
            || format!("damping {d} N is negative or not finite"),
        );
    }
}

fn constraints(c: &mut Ctx, m: &Model, surfaces: &mut Surfaces) -> ConstraintFigures {
    let tol = c.o.anchor_tolerance_m;
    let mut distances = Vec::new();
    for (s, &kind) in m.springs.kind.iter().enumerate() {
        if kind != SpringKind::Constraint {
            continue;
        }
        let Some(ends) = m.springs.anchors.get(s) else {
            continue;
        };
        let rigid: Vec<(usize, u32, [f64; 3])> = ends
            .iter()
            .filter_map(|&a| match m.anchors.get(a as usize) {
                Some(&Anchor::Rigid { body, point }) => Some((a as usize, body, point)),
                _ => None,
            })
            .collect();
        if rigid.is_empty() {
            // Only when both ends exist: a missing anchor is an index_range violation.
            if ends.iter().all(|&a| (a as usize) < m.anchors.len()) {
                c.test(
                    Invariant::ConstraintAnchorSurface,
                    false,
                    || spring_item(m, s),
                    || {
                        format!(
                            "has no rigid (bone) end: its ends are {} and {}",
                            anchor_item(m, ends[0] as usize),
                            anchor_item(m, ends[1] as usize)
                        )
                    },
                );
            }
            continue;
        }
        for (a, body, point) in rigid {
            let b = body as usize;
            if b >= m.bodies.len() || !point.iter().all(|v| v.is_finite()) {
                continue;
            }
            let d = match surfaces.get(m, b) {
                Some(Ok(surface)) => surface.distance(&P::from(point)),
                Some(Err(NoSurface::Empty)) => {
                    c.test(
                        Invariant::ConstraintAnchorSurface,
                        false,
                        || spring_item(m, s),
                        || format!("its bone {} has no surface triangles", body_item(m, b)),
                    );
                    continue;
                }
                _ => continue,
            };
            distances.push(d);
            c.test(
                Invariant::ConstraintAnchorSurface,
                d <= tol,
                || spring_item(m, s),
                || {
                    format!(
                        "its bone end {} at {point:?} (body frame) is {} from the surface of {} (tolerance {})",
                        anchor_item(m, a),
                        mm(d),
                        body_item(m, b),
                        mm(tol)
                    )
                },
            );
        }
    }
    let n = distances.len();
    ConstraintFigures {
        measured: n,
        max_distance_m: distances.iter().copied().reduce(f64::max),
        mean_distance_m: (n > 0).then(|| distances.iter().sum::<f64>() / n as f64),
    }
}

fn materials(c: &mut Ctx, m: &Model) {
    for (f, fe) in m.fe_bodies.iter().enumerate() {
        let mat = &fe.material;
        let item = || fe_item(m, f);
        let mut rule = |ok: bool, what: String| {
            c.test(Invariant::Material, ok, item, || what);
        };
        rule(
            mat.youngs_modulus > 0.0 && mat.youngs_modulus.is_finite(),
            format!("Young's modulus {} Pa is not positive", mat.youngs_modulus),
        );
        rule(
            mat.poisson_ratio > -1.0 && mat.poisson_ratio < 0.5,
            format!("Poisson's ratio {} is outside (-1, 0.5)", mat.poisson_ratio),
        );
        rule(
            mat.density > 0.0 && mat.density.is_finite(),
            format!("density {} kg/m3 is not positive", mat.density),
        );
        rule(
            mat.rayleigh_alpha >= 0.0 && mat.rayleigh_alpha.is_finite(),
            format!("Rayleigh alpha {} 1/s is negative", mat.rayleigh_alpha),
        );
        rule(
            mat.rayleigh_beta >= 0.0 && mat.rayleigh_beta.is_finite(),
            format!("Rayleigh beta {} s is negative", mat.rayleigh_beta),
        );
    }
}

// ---------------------------------------------------------------------------------------
// Elements

/// The node positions of element `e` of an FE body whose connectivity starts at `start`, if
/// every index is in range and every coordinate finite.
fn element_nodes(
    fe: &nape_format::FeBody,
    start: usize,
    kind: ElementKind,
) -> Option<Vec<nape_volume::Point>> {
    let conn = fe.connectivity.get(start..start + kind.nodes())?;
    conn.iter()
        .map(|&i| {
            let p = fe.nodes.get(i as usize)?;
            p.iter()
                .all(|v| v.is_finite())
                .then(|| nape_volume::Point::from(*p))
        })
        .collect()
}

fn elements(c: &mut Ctx, m: &Model) -> Vec<FeBodyFigures> {
    let rel = c.o.rest_volume_rel;
    let mut figures = Vec::with_capacity(m.fe_bodies.len());
    for (f, fe) in m.fe_bodies.iter().enumerate() {
        let mut fig = FeBodyFigures {
            index: f,
            name: fe.name.clone(),
            elements: fe.element_kinds.len(),
            measured: 0,
            volume_m3: 0.0,
            min_volume_m3: None,
            min_scaled_jacobian: None,
            worst_element: None,
            mass_kg: fe.node_masses.iter().sum(),
            density_volume_kg: 0.0,
        };
        let mut start = 0usize;
        for (e, &kind) in fe.element_kinds.iter().enumerate() {
            let at = start;
            start += kind.nodes();
            let Some(p) = element_nodes(fe, at, kind) else {
                continue;
            };
            let ck = cell_kind(kind);
            let volume = cell_volume(ck, &p);
            let sj = corner_scaled_jacobians(ck, &p)
                .into_iter()
                .fold(f64::INFINITY, f64::min);
            fig.measured += 1;
            fig.volume_m3 += volume;
            fig.min_volume_m3 = Some(fig.min_volume_m3.map_or(volume, |v| v.min(volume)));
            if fig.min_scaled_jacobian.is_none_or(|w| sj < w) {
                fig.min_scaled_jacobian = Some(sj);
                fig.worst_element = Some(e);
            }
            let item = || element_item(m, f, e, kind);
            c.test(Invariant::ElementVolume, volume > 0.0, item, || {
                format!("recomputed volume {volume:e} m3 is not positive (inverted or flat)")
            });
            c.test(Invariant::ElementScaledJacobian, sj > 0.0, item, || {
                format!("smallest corner scaled Jacobian {sj:.6} is not positive")
            });
            if let Some(&stored) = fe.rest_volumes.get(e)
                && stored.is_finite()
            {
                c.test(
                    Invariant::RestVolume,
                    (stored - volume).abs() <= rel * volume.abs(),
                    item,
                    || {
                        format!(
                            "stored rest volume {stored:e} m3 differs from the recomputed {volume:e} m3 (relative {:.3e}, tolerance {rel:e})",
                            (stored - volume).abs() / volume.abs()
                        )
                    },
                );
            }
        }
        fig.density_volume_kg = fe.material.density * fig.volume_m3;
        figures.push(fig);
    }
    figures
}

// ---------------------------------------------------------------------------------------
// Anchors

/// Corner signs of the hexahedron's natural coordinates (`nape_volume::shape`'s convention).
const HEX_SIGNS: [[f64; 3]; 8] = [
    [-1.0, -1.0, -1.0],
    [1.0, -1.0, -1.0],
    [1.0, 1.0, -1.0],
    [-1.0, 1.0, -1.0],
    [-1.0, -1.0, 1.0],
    [1.0, -1.0, 1.0],
    [1.0, 1.0, 1.0],
    [-1.0, 1.0, 1.0],
];

/// The natural coordinates that weights summing to 1 stand for (the shape functions
/// reproduce linear functions, so each coordinate is the weighted sum of the nodes'
/// coordinates).
fn natural_from_weights(kind: ElementKind, w: &[f64]) -> [f64; 3] {
    match kind {
        ElementKind::Tet4 => [w[1], w[2], w[3]],
        ElementKind::Wedge6 => [
            w[1] + w[4],
            w[2] + w[5],
            (w[3] + w[4] + w[5]) - (w[0] + w[1] + w[2]),
        ],
        ElementKind::Hex8 => {
            let mut n = [0.0; 3];
            for (wi, s) in w.iter().zip(HEX_SIGNS) {
                for k in 0..3 {
                    n[k] += wi * s[k];
                }
            }
            n
        }
    }
}

fn anchors(c: &mut Ctx, m: &Model) {
    let o = c.o;
    for (a, anchor) in m.anchors.iter().enumerate() {
        let &Anchor::FeElement {
            fe_body,
            element,
            weights,
        } = anchor
        else {
            continue;
        };
        let Some(&kind) = m
            .fe_bodies
            .get(fe_body as usize)
            .and_then(|fe| fe.element_kinds.get(element as usize))
        else {
            continue; // index_range
        };
        if !weights.iter().all(|w| w.is_finite()) {
            continue; // finite
        }
        let item = || {
            format!(
                "{} in {}",
                anchor_item(m, a),
                element_item(m, fe_body as usize, element as usize, kind)
            )
        };
        let n = kind.nodes();
        let (used, unused) = weights.split_at(n.min(MAX_ELEMENT_NODES));
        c.test(
            Invariant::AnchorUnusedWeights,
            unused.iter().all(|&w| w == 0.0),
            item,
            || format!("weights {unused:?} past the element's {n} nodes are not zero"),
        );
        let sum: f64 = used.iter().sum();
        let sums_to_one = (sum - 1.0).abs() <= o.weight_sum_tolerance;
        c.test(Invariant::AnchorWeightsSum, sums_to_one, item, || {
            format!(
                "weights {used:?} sum to {sum}, not 1 (tolerance {:e})",
                o.weight_sum_tolerance
            )
        });
        let min = used.iter().copied().fold(f64::INFINITY, f64::min);
        c.test(
            Invariant::AnchorInsideElement,
            min >= -o.weight_inside_tolerance,
            item,
            || {
                format!(
                    "weight {min:e} is negative: the point lies outside the element (tolerance {:e})",
                    o.weight_inside_tolerance
                )
            },
        );
        if sums_to_one && kind != ElementKind::Tet4 {
            let natural = natural_from_weights(kind, used);
            let (shape, _) = shape_functions(cell_kind(kind), natural);
            let off = used
                .iter()
                .zip(shape)
                .map(|(w, s)| (w - s).abs())
                .fold(0.0, f64::max);
            c.test(
                Invariant::AnchorShapeFunctions,
                off <= o.weight_inside_tolerance,
                item,
                || {
                    format!(
                        "weights {used:?} are not the element's shape functions at any point (off by {off:e} at natural coordinates {natural:?})"
                    )
                },
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// Skin

/// Every tie spring joins two FE-node anchors of one FE body.
fn tie_springs(c: &mut Ctx, m: &Model) {
    for (s, (&kind, ends)) in m.springs.kind.iter().zip(&m.springs.anchors).enumerate() {
        if kind != SpringKind::Tie || ends.iter().any(|&a| a as usize >= m.anchors.len()) {
            continue;
        }
        let body = |a: u32| match m.anchors[a as usize] {
            Anchor::FeNode { fe_body, .. } => Some(fe_body),
            _ => None,
        };
        let ok = matches!((body(ends[0]), body(ends[1])), (Some(a), Some(b)) if a == b);
        c.test(
            Invariant::TieEnds,
            ok,
            || spring_item(m, s),
            || {
                format!(
                    "must join two nodes of one FE body; its ends are {} and {}",
                    anchor_item(m, ends[0] as usize),
                    anchor_item(m, ends[1] as usize)
                )
            },
        );
    }
}

/// The node pairs of the tie springs of FE body `f` whose two ends are nodes of it.
fn tie_ends(m: &Model, f: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
    let node = move |a: u32| match m.anchors.get(a as usize) {
        Some(Anchor::FeNode { fe_body, node }) if *fe_body as usize == f => Some(*node as usize),
        _ => None,
    };
    m.springs
        .kind
        .iter()
        .zip(&m.springs.anchors)
        .filter(|(k, _)| **k == SpringKind::Tie)
        .filter_map(move |(_, &[a, b])| Some((node(a)?, node(b)?)))
}

/// Every connected piece of every FE body holds a node that a constraint spring, a crossed
/// spring or an actuator pulls on, or is tied to such a piece by tie springs. Out-of-range
/// indices are skipped (`index_range` names them).
fn fe_pieces(c: &mut Ctx, m: &Model) {
    let offsets: Vec<Vec<usize>> = m
        .fe_bodies
        .iter()
        .map(|f| f.connectivity_offsets())
        .collect();
    let mut held: Vec<Vec<bool>> = m
        .fe_bodies
        .iter()
        .map(|f| vec![false; f.nodes.len()])
        .collect();
    let mut hold = |a: u32| {
        let (f, nodes): (u32, Vec<u32>) = match m.anchors.get(a as usize) {
            Some(Anchor::FeNode { fe_body, node }) => (*fe_body, vec![*node]),
            Some(Anchor::FeElement {
                fe_body,
                element,
                weights,
            }) => {
                let (Some(fe), Some(o)) = (
                    m.fe_bodies.get(*fe_body as usize),
                    offsets.get(*fe_body as usize),
                ) else {
                    return;
                };
                let e = *element as usize;
                let span = o
                    .get(e)
                    .zip(o.get(e + 1))
                    .and_then(|(&lo, &hi)| fe.connectivity.get(lo..hi));
                let nodes = span
                    .unwrap_or_default()
                    .iter()
                    .zip(weights)
                    .filter(|(_, w)| **w != 0.0)
                    .map(|(&n, _)| n)
                    .collect();
                (*fe_body, nodes)
            }
            _ => return,
        };
        if let Some(h) = held.get_mut(f as usize) {
            for n in nodes {
                if let Some(x) = h.get_mut(n as usize) {
                    *x = true;
                }
            }
        }
    };
    for (k, ends) in m.springs.kind.iter().zip(&m.springs.anchors) {
        if matches!(k, SpringKind::Constraint | SpringKind::Crossed) {
            ends.iter().for_each(|&a| hold(a));
        }
    }
    for a in &m.actuators {
        a.anchors.iter().for_each(|&x| hold(x));
    }
    for (f, fe) in m.fe_bodies.iter().enumerate() {
        let n = fe.nodes.len();
        let elements: Vec<&[u32]> = offsets[f]
            .windows(2)
            .filter_map(|w| fe.connectivity.get(w[0]..w[1]))
            .filter(|e| !e.is_empty() && e.iter().all(|&i| (i as usize) < n))
            .collect();
        let piece = nape_format::connected_pieces(n, &elements);
        let mut pieces: Vec<(usize, usize, bool)> = Vec::new(); // elements, first, held
        let mut piece_of_node = vec![usize::MAX; n];
        for (e, (&p, el)) in piece.iter().zip(&elements).enumerate() {
            if p == pieces.len() {
                pieces.push((0, e, false));
            }
            pieces[p].0 += 1;
            pieces[p].2 |= el.iter().any(|&i| held[f][i as usize]);
            el.iter().for_each(|&i| piece_of_node[i as usize] = p);
        }
        // A piece tied to a held piece of the same body is held through its ties.
        let ties: Vec<(usize, usize)> = tie_ends(m, f)
            .filter_map(|(a, b)| {
                let (pa, pb) = (*piece_of_node.get(a)?, *piece_of_node.get(b)?);
                (pa != usize::MAX && pb != usize::MAX).then_some((pa, pb))
            })
            .collect();
        loop {
            let mut changed = false;
            for &(pa, pb) in &ties {
                if pieces[pa].2 != pieces[pb].2 {
                    pieces[pa].2 = true;
                    pieces[pb].2 = true;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        for (count, first, is_held) in pieces {
            c.test(
                Invariant::FePieceHeld,
                is_held,
                || fe_item(m, f),
                || {
                    format!(
                        "a piece of {count} element(s) (from element {first}) is held by no \
                         constraint, crossed spring or actuator, nor tied to a held piece: it \
                         would fall freely"
                    )
                },
            );
        }
    }
}

fn skin(c: &mut Ctx, m: &Model) {
    let skin = &m.skin;
    // Skin-vertex anchors per vertex, connecting springs of the skin by anchor pair, and
    // every spring by anchor pair (to say what is wrong when the connecting one is missing).
    let mut vertex_anchors: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
    for (a, anchor) in m.anchors.iter().enumerate() {
        if let Anchor::SkinVertex { vertex } = *anchor {
            vertex_anchors.entry(vertex).or_default().push(a as u32);
        }
    }
    let pair = |e: [u32; 2]| (e[0].min(e[1]), e[0].max(e[1]));
    let in_skin: BTreeSet<u32> = skin.springs.iter().copied().collect();
    let mut connecting: BTreeSet<(u32, u32)> = BTreeSet::new();
    let mut any: BTreeMap<(u32, u32), usize> = BTreeMap::new();
    for (s, (&kind, &ends)) in m.springs.kind.iter().zip(&m.springs.anchors).enumerate() {
        if kind == SpringKind::Connecting && in_skin.contains(&(s as u32)) {
            connecting.insert(pair(ends));
        }
        any.entry(pair(ends)).or_insert(s);
    }

    for (v, binding) in skin.bindings.iter().enumerate() {
        let item = || format!("skin vertex {v} ({})", binding_name(binding.kind));
        let Some(anchor) = m.anchors.get(binding.anchor as usize) else {
            continue; // index_range
        };
        let fits = match binding.kind {
            BindingKind::Static => matches!(anchor, Anchor::World { .. } | Anchor::Rigid { .. }),
            BindingKind::Rigid => matches!(anchor, Anchor::Rigid { .. }),
            BindingKind::Fe => matches!(anchor, Anchor::FeElement { .. } | Anchor::FeNode { .. }),
        };
        c.test(Invariant::SkinBinding, fits, item, || {
            let allowed = match binding.kind {
                BindingKind::Static => "world or rigid",
                BindingKind::Rigid => "rigid",
                BindingKind::Fe => "fe_element or fe_node",
            };
            format!(
                "its binding anchor is {}, but a {} binding needs a {allowed} anchor",
                anchor_item(m, binding.anchor as usize),
                binding_name(binding.kind)
            )
        });
        if binding.kind == BindingKind::Static {
            continue;
        }
        let own = vertex_anchors.get(&(v as u32)).map_or(&[][..], |x| x);
        let found = own
            .iter()
            .any(|&a| connecting.contains(&pair([a, binding.anchor])));
        c.test(Invariant::SkinConnectingSpring, found, item, || {
            let Some(&a) = own.first() else {
                return "no skin_vertex anchor refers to it, so no spring can tie it".into();
            };
            match own
                .iter()
                .find_map(|&a| any.get(&pair([a, binding.anchor])))
            {
                Some(&s) if !in_skin.contains(&(s as u32)) => format!(
                    "{} joins it to its binding {} but is not listed in skin.springs",
                    spring_item(m, s),
                    anchor_item(m, binding.anchor as usize)
                ),
                Some(&s) => format!(
                    "{} joins it to its binding {} but is not a connecting spring",
                    spring_item(m, s),
                    anchor_item(m, binding.anchor as usize)
                ),
                None => format!(
                    "no connecting spring in skin.springs joins {} to its binding {}",
                    anchor_item(m, a as usize),
                    anchor_item(m, binding.anchor as usize)
                ),
            }
        });
    }

    for (i, w) in skin.springs.windows(2).enumerate() {
        c.test(
            Invariant::SkinSpringOrder,
            w[0] < w[1],
            || "skin".into(),
            || {
                format!(
                    "spring entry {} = {} does not follow {} (indices must strictly increase)",
                    i + 1,
                    w[1],
                    w[0]
                )
            },
        );
    }
}

// ---------------------------------------------------------------------------------------
// Scene

fn increasing(c: &mut Ctx, item: &dyn Fn() -> String, times: &[f64]) {
    c.test(Invariant::Scene, !times.is_empty(), item, || {
        "has no keyframe".into()
    });
    for (k, w) in times.windows(2).enumerate() {
        if w[0].is_finite() && w[1].is_finite() {
            c.test(Invariant::Scene, w[1] > w[0], item, || {
                format!(
                    "key time {} = {} s does not follow {} s (times must strictly increase)",
                    k + 1,
                    w[1],
                    w[0]
                )
            });
        }
    }
}

fn scene(c: &mut Ctx, m: &Model) {
    let Some(scene) = &m.scene else {
        return;
    };
    let item = || format!("scene {:?}", scene.name);
    c.test(
        Invariant::Scene,
        scene.duration > 0.0 && scene.duration.is_finite(),
        item,
        || format!("duration {} s is not positive", scene.duration),
    );
    let [z0, z1] = scene.roi_z;
    if z0.is_finite() && z1.is_finite() {
        c.test(Invariant::Scene, z0 <= z1, item, || {
            format!("region of interest z_min {z0} m is above z_max {z1} m")
        });
    }
    for (t, track) in scene.joint_tracks.iter().enumerate() {
        let item = || format!("scene joint track {t} (joint {})", track.joint);
        if t > 0 {
            let prev = scene.joint_tracks[t - 1].joint;
            c.test(Invariant::Scene, prev < track.joint, item, || {
                format!("joint {} does not follow joint {prev} (tracks in strictly increasing joint order)", track.joint)
            });
        }
        increasing(c, &item, &track.times);
        if let Some(joint) = m.joints.get(track.joint as usize) {
            let dofs = joint.kind.dofs();
            for (k, value) in track.values.iter().enumerate() {
                c.test(
                    Invariant::Scene,
                    value[dofs..].iter().all(|&x| x == 0.0),
                    item,
                    || format!("key {k} = {value:?}: a revolute joint's values use column 0 only"),
                );
            }
        }
    }
    for (t, track) in scene.activation_tracks.iter().enumerate() {
        let item = || format!("scene activation track {t} (actuator {})", track.actuator);
        if t > 0 {
            let prev = scene.activation_tracks[t - 1].actuator;
            c.test(Invariant::Scene, prev < track.actuator, item, || {
                format!("actuator {} does not follow actuator {prev} (tracks in strictly increasing actuator order)", track.actuator)
            });
        }
        increasing(c, &item, &track.times);
        for (k, &a) in track.values.iter().enumerate() {
            c.test(Invariant::Scene, (0.0..=1.0).contains(&a), item, || {
                format!("activation {a} at key {k} is outside [0, 1]")
            });
        }
    }
}

#[cfg(test)]
mod tests;
