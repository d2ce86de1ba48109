//! Structural validation of a [`Model`]: what every reader relies on before it indexes.
//!
//! These rules make a model safe to use (no index out of range, no NaN, consistent counts,
//! unit quaternions, ordered keyframes). Physical plausibility (positive masses and volumes,
//! positive definite inertia, anchors on surfaces) is `nape-check`'s job, so that it can
//! report those as named violations of a file that still reads.

use std::collections::BTreeSet;

use crate::error::FormatError;
use crate::model::{Anchor, BindingKind, JointKind, MAX_ELEMENT_NODES, Model, Pose};

/// Largest allowed deviation of a quaternion's or an axis's norm from 1.
pub const UNIT_TOLERANCE: f64 = 1e-6;

fn finite(field: impl FnOnce() -> String, value: f64) -> Result<(), FormatError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(FormatError::NonFinite {
            field: field(),
            value,
        })
    }
}

/// Checks every value; `field` is only called (to name the culprit) on failure.
fn finite_all(field: &dyn Fn() -> String, values: &[f64]) -> Result<(), FormatError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(FormatError::NonFinite {
            field: format!("{}[{i}]", field()),
            value: values[i],
        }),
    }
}

fn index(field: impl FnOnce() -> String, index: u32, len: usize) -> Result<(), FormatError> {
    if (index as usize) < len {
        Ok(())
    } else {
        Err(FormatError::IndexOutOfRange {
            field: field(),
            index: u64::from(index),
            len: len as u64,
        })
    }
}

fn unit(field: &str, values: &[f64]) -> Result<(), FormatError> {
    finite_all(&|| field.to_string(), values)?;
    let norm = values.iter().map(|v| v * v).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > UNIT_TOLERANCE {
        return Err(FormatError::invalid(
            field,
            format!("norm {norm} is not 1 (tolerance {UNIT_TOLERANCE})"),
        ));
    }
    Ok(())
}

fn pose(field: &str, p: &Pose) -> Result<(), FormatError> {
    finite_all(&|| format!("{field}.translation"), &p.translation)?;
    unit(&format!("{field}.rotation"), &p.rotation)
}

fn names<'a>(field: &str, names: impl Iterator<Item = &'a str>) -> Result<(), FormatError> {
    let mut seen = BTreeSet::new();
    for (i, name) in names.enumerate() {
        if name.is_empty() {
            return Err(FormatError::invalid(
                format!("{field}[{i}].name"),
                "empty name",
            ));
        }
        if !seen.insert(name) {
            return Err(FormatError::invalid(
                format!("{field}[{i}].name"),
                format!("duplicate name {name:?}"),
            ));
        }
    }
    Ok(())
}

fn sha256_hex(field: &str, value: &str, allow_empty: bool) -> Result<(), FormatError> {
    if allow_empty && value.is_empty() {
        return Ok(());
    }
    if value.len() != 64
        || !value
            .bytes()
            .all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
    {
        return Err(FormatError::invalid(
            field,
            format!("{value:?} is not 64 lowercase hex digits"),
        ));
    }
    Ok(())
}

fn increasing_times(field: &str, times: &[f64]) -> Result<(), FormatError> {
    finite_all(&|| field.to_string(), times)?;
    for (i, w) in times.windows(2).enumerate() {
        if w[1] <= w[0] {
            return Err(FormatError::invalid(
                format!("{field}[{}]", i + 1),
                format!("time {} does not follow {} (must increase)", w[1], w[0]),
            ));
        }
    }
    Ok(())
}

impl Model {
    /// Checks the structural rules of the format (see the module docs and
    /// `docs/baked-format.md`, "Validation"): the reader runs this on every file, and a
    /// writer should run it before writing.
    pub fn validate(&self) -> Result<(), FormatError> {
        let prov = &self.provenance;
        sha256_hex(
            "metadata.provenance.pipeline_sha256",
            &prov.pipeline_sha256,
            true,
        )?;
        for (i, input) in prov.inputs.iter().enumerate() {
            sha256_hex(
                &format!("metadata.provenance.inputs[{i}].sha256"),
                &input.sha256,
                false,
            )?;
        }

        let n_bodies = self.bodies.len();
        names(
            "metadata.bodies",
            self.bodies.iter().map(|b| b.name.as_str()),
        )?;
        for (b, body) in self.bodies.iter().enumerate() {
            finite(|| format!("bodies.mass[{b}]"), body.mass)?;
            finite_all(&|| format!("bodies.com[{b}]"), &body.com)?;
            finite_all(&|| format!("bodies.inertia[{b}]"), &body.inertia)?;
            pose(&format!("bodies.rest[{b}]"), &body.rest_pose)?;
            for (v, p) in body.surface_vertices.iter().enumerate() {
                finite_all(&|| format!("bodies.surface_vertices[body {b}][{v}]"), p)?;
            }
            let nv = body.surface_vertices.len();
            for (t, tri) in body.surface_triangles.iter().enumerate() {
                for (c, &i) in tri.iter().enumerate() {
                    index(
                        || format!("bodies.surface_triangles[body {b}][{t}][{c}]"),
                        i,
                        nv,
                    )?;
                }
            }
        }

        names(
            "metadata.joints",
            self.joints.iter().map(|j| j.name.as_str()),
        )?;
        if !self.head_shares.is_empty() {
            if self.head_shares.len() != self.joints.len() {
                return Err(FormatError::invalid(
                    "joints.head_share",
                    format!(
                        "{} rows for {} joints",
                        self.head_shares.len(),
                        self.joints.len()
                    ),
                ));
            }
            for (j, share) in self.head_shares.iter().enumerate() {
                finite_all(&|| format!("joints.head_share[{j}]"), share)?;
                if share.iter().any(|s| !(0.0..=1.0).contains(s)) {
                    return Err(FormatError::invalid(
                        format!("joints.head_share[{j}]"),
                        "a share lies outside 0..1",
                    ));
                }
            }
            for (c, motion) in ["flexion/extension", "lateral bending", "axial rotation"]
                .iter()
                .enumerate()
            {
                let sum: f64 = self.head_shares.iter().map(|s| s[c]).sum();
                if sum != 0.0 && (sum - 1.0).abs() > 1e-9 {
                    return Err(FormatError::invalid(
                        "joints.head_share",
                        format!("the {motion} shares sum to {sum}, not 1 (or 0)"),
                    ));
                }
            }
        }
        for (j, joint) in self.joints.iter().enumerate() {
            index(|| format!("joints.bodies[{j}][0]"), joint.parent, n_bodies)?;
            index(|| format!("joints.bodies[{j}][1]"), joint.child, n_bodies)?;
            if joint.parent == joint.child {
                return Err(FormatError::invalid(
                    format!("joints.bodies[{j}]"),
                    format!("parent and child are the same body {}", joint.parent),
                ));
            }
            pose(&format!("joints.parent[{j}]"), &joint.parent_frame)?;
            pose(&format!("joints.child[{j}]"), &joint.child_frame)?;
            if let JointKind::Revolute { axis } = &joint.kind {
                unit(&format!("joints.axis[{j}]"), axis)?;
            }
            for (d, [lo, hi]) in joint.limits.iter().enumerate() {
                finite(|| format!("joints.limits[{j}][{d}][0]"), *lo)?;
                finite(|| format!("joints.limits[{j}][{d}][1]"), *hi)?;
                if lo > hi {
                    return Err(FormatError::invalid(
                        format!("joints.limits[{j}][{d}]"),
                        format!("min {lo} is above max {hi}"),
                    ));
                }
                if d >= joint.kind.dofs() && (*lo != 0.0 || *hi != 0.0) {
                    return Err(FormatError::invalid(
                        format!("joints.limits[{j}][{d}]"),
                        "a revolute joint has one degree of freedom: rows 1 and 2 must be [0, 0]",
                    ));
                }
            }
        }

        let n_anchors = self.anchors.len();
        names(
            "metadata.actuators",
            self.actuators.iter().map(|a| a.name.as_str()),
        )?;
        for (a, act) in self.actuators.iter().enumerate() {
            for (e, &i) in act.anchors.iter().enumerate() {
                index(|| format!("actuators.anchors[{a}][{e}]"), i, n_anchors)?;
            }
            for (field, v) in [
                ("f_o", act.f_o),
                ("l_o", act.l_o),
                ("l_max", act.l_max),
                ("gamma", act.gamma),
                ("d_m", act.d_m),
                ("tendon_ratio", act.tendon_ratio),
            ] {
                finite(|| format!("actuators.{field}[{a}]"), v)?;
            }
        }

        let sp = &self.springs;
        let n_springs = sp.kind.len();
        for (field, len) in [
            ("springs.anchors", sp.anchors.len()),
            ("springs.k", sp.k.len()),
            ("springs.d", sp.d.len()),
            ("springs.rest_length", sp.rest_length.len()),
        ] {
            if len != n_springs {
                return Err(FormatError::invalid(
                    field,
                    format!("{len} entries for {n_springs} springs"),
                ));
            }
        }
        for (s, pair) in sp.anchors.iter().enumerate() {
            for (e, &i) in pair.iter().enumerate() {
                index(|| format!("springs.anchors[{s}][{e}]"), i, n_anchors)?;
            }
        }
        finite_all(&|| "springs.k".to_string(), &sp.k)?;
        finite_all(&|| "springs.d".to_string(), &sp.d)?;
        finite_all(&|| "springs.rest_length".to_string(), &sp.rest_length)?;

        names(
            "metadata.fe_bodies",
            self.fe_bodies.iter().map(|f| f.name.as_str()),
        )?;
        for (f, fe) in self.fe_bodies.iter().enumerate() {
            let nn = fe.nodes.len();
            for (n, p) in fe.nodes.iter().enumerate() {
                finite_all(&|| format!("fe.nodes[body {f}][{n}]"), p)?;
            }
            if fe.node_masses.len() != nn {
                return Err(FormatError::invalid(
                    format!("fe.node_masses[body {f}]"),
                    format!("{} masses for {nn} nodes", fe.node_masses.len()),
                ));
            }
            finite_all(&|| format!("fe.node_masses[body {f}]"), &fe.node_masses)?;
            let ne = fe.element_kinds.len();
            if fe.rest_volumes.len() != ne {
                return Err(FormatError::invalid(
                    format!("fe.rest_volume[body {f}]"),
                    format!("{} volumes for {ne} elements", fe.rest_volumes.len()),
                ));
            }
            finite_all(&|| format!("fe.rest_volume[body {f}]"), &fe.rest_volumes)?;
            let needed: usize = fe.element_kinds.iter().map(|k| k.nodes()).sum();
            if fe.connectivity.len() != needed {
                return Err(FormatError::invalid(
                    format!("fe.connectivity[body {f}]"),
                    format!(
                        "{} node indices for elements needing {needed}",
                        fe.connectivity.len()
                    ),
                ));
            }
            for (c, &i) in fe.connectivity.iter().enumerate() {
                index(|| format!("fe.connectivity[body {f}][{c}]"), i, nn)?;
            }
            let m = &fe.material;
            for (field, v) in [
                ("youngs_modulus", m.youngs_modulus),
                ("poisson_ratio", m.poisson_ratio),
                ("density", m.density),
                ("rayleigh_alpha", m.rayleigh_alpha),
                ("rayleigh_beta", m.rayleigh_beta),
            ] {
                finite(|| format!("fe.{field}[{f}]"), v)?;
            }
        }

        let n_skin = self.skin.vertices.len();
        for (a, anchor) in self.anchors.iter().enumerate() {
            match anchor {
                Anchor::World { point } => finite_all(&|| format!("anchors.point[{a}]"), point)?,
                Anchor::Rigid { body, point } => {
                    index(|| format!("anchors.index[{a}][0]"), *body, n_bodies)?;
                    finite_all(&|| format!("anchors.point[{a}]"), point)?;
                }
                Anchor::FeElement {
                    fe_body,
                    element,
                    weights,
                } => {
                    index(
                        || format!("anchors.index[{a}][0]"),
                        *fe_body,
                        self.fe_bodies.len(),
                    )?;
                    let fe = &self.fe_bodies[*fe_body as usize];
                    index(
                        || format!("anchors.index[{a}][1]"),
                        *element,
                        fe.element_kinds.len(),
                    )?;
                    finite_all(&|| format!("anchors.weights[{a}]"), weights)?;
                    let used = fe.element_kinds[*element as usize].nodes();
                    if let Some(extra) = (used..MAX_ELEMENT_NODES).find(|&i| weights[i] != 0.0) {
                        return Err(FormatError::invalid(
                            format!("anchors.weights[{a}][{extra}]"),
                            format!("nonzero weight past the element's {used} nodes"),
                        ));
                    }
                }
                Anchor::FeNode { fe_body, node } => {
                    index(
                        || format!("anchors.index[{a}][0]"),
                        *fe_body,
                        self.fe_bodies.len(),
                    )?;
                    let fe = &self.fe_bodies[*fe_body as usize];
                    index(|| format!("anchors.index[{a}][1]"), *node, fe.nodes.len())?;
                }
                Anchor::SkinVertex { vertex } => {
                    index(|| format!("anchors.index[{a}][0]"), *vertex, n_skin)?;
                }
            }
        }

        let skin = &self.skin;
        for (v, p) in skin.vertices.iter().enumerate() {
            finite_all(&|| format!("skin.vertices[{v}]"), p)?;
        }
        if skin.vertex_masses.len() != n_skin {
            return Err(FormatError::invalid(
                "skin.vertex_masses",
                format!("{} masses for {n_skin} vertices", skin.vertex_masses.len()),
            ));
        }
        finite_all(&|| "skin.vertex_masses".to_string(), &skin.vertex_masses)?;
        if skin.bindings.len() != n_skin {
            return Err(FormatError::invalid(
                "skin.binding_kind",
                format!("{} bindings for {n_skin} vertices", skin.bindings.len()),
            ));
        }
        for (t, tri) in skin.triangles.iter().enumerate() {
            for (c, &i) in tri.iter().enumerate() {
                index(|| format!("skin.triangles[{t}][{c}]"), i, n_skin)?;
            }
        }
        for (i, &s) in skin.springs.iter().enumerate() {
            index(|| format!("skin.springs[{i}]"), s, n_springs)?;
            if i > 0 && skin.springs[i - 1] >= s {
                return Err(FormatError::invalid(
                    format!("skin.springs[{i}]"),
                    "spring indices must be strictly increasing",
                ));
            }
        }
        for (v, binding) in skin.bindings.iter().enumerate() {
            index(
                || format!("skin.binding_anchor[{v}]"),
                binding.anchor,
                n_anchors,
            )?;
            let anchor = &self.anchors[binding.anchor as usize];
            let fits = match binding.kind {
                BindingKind::Static => {
                    matches!(anchor, Anchor::Rigid { .. } | Anchor::World { .. })
                }
                BindingKind::Rigid => matches!(anchor, Anchor::Rigid { .. }),
                BindingKind::Fe => {
                    matches!(anchor, Anchor::FeElement { .. } | Anchor::FeNode { .. })
                }
            };
            if !fits {
                return Err(FormatError::invalid(
                    format!("skin.binding_anchor[{v}]"),
                    format!(
                        "a {:?} binding cannot use anchor {} of tag {}",
                        binding.kind,
                        binding.anchor,
                        anchor.tag()
                    ),
                ));
            }
        }

        if let Some(scene) = &self.scene {
            if scene.name.is_empty() {
                return Err(FormatError::invalid("metadata.scene.name", "empty name"));
            }
            finite(|| "scene.duration[0]".into(), scene.duration)?;
            finite_all(&|| "scene.gravity".to_string(), &scene.gravity)?;
            finite_all(&|| "scene.roi_z".to_string(), &scene.roi_z)?;
            if scene.roi_z[0] > scene.roi_z[1] {
                return Err(FormatError::invalid(
                    "scene.roi_z",
                    format!("z_min {} is above z_max {}", scene.roi_z[0], scene.roi_z[1]),
                ));
            }
            for (t, track) in scene.joint_tracks.iter().enumerate() {
                index(
                    || format!("scene.joint_track_joint[{t}]"),
                    track.joint,
                    self.joints.len(),
                )?;
                if t > 0 && scene.joint_tracks[t - 1].joint >= track.joint {
                    return Err(FormatError::invalid(
                        format!("scene.joint_track_joint[{t}]"),
                        "joint tracks must be in strictly increasing joint order",
                    ));
                }
                if track.values.len() != track.times.len() || track.times.is_empty() {
                    return Err(FormatError::invalid(
                        format!("scene.joint_track_offsets[{t}]"),
                        format!(
                            "{} times and {} values (need the same, at least one)",
                            track.times.len(),
                            track.values.len()
                        ),
                    ));
                }
                increasing_times(&format!("scene.joint_key_times[track {t}]"), &track.times)?;
                let dofs = self.joints[track.joint as usize].kind.dofs();
                for (k, value) in track.values.iter().enumerate() {
                    finite_all(&|| format!("scene.joint_key_values[track {t}][{k}]"), value)?;
                    if value[dofs..].iter().any(|&x| x != 0.0) {
                        return Err(FormatError::invalid(
                            format!("scene.joint_key_values[track {t}][{k}]"),
                            "a revolute joint's values use column 0 only",
                        ));
                    }
                }
            }
            for (t, track) in scene.activation_tracks.iter().enumerate() {
                index(
                    || format!("scene.activation_track_actuator[{t}]"),
                    track.actuator,
                    self.actuators.len(),
                )?;
                if t > 0 && scene.activation_tracks[t - 1].actuator >= track.actuator {
                    return Err(FormatError::invalid(
                        format!("scene.activation_track_actuator[{t}]"),
                        "activation tracks must be in strictly increasing actuator order",
                    ));
                }
                if track.values.len() != track.times.len() || track.times.is_empty() {
                    return Err(FormatError::invalid(
                        format!("scene.activation_track_offsets[{t}]"),
                        format!(
                            "{} times and {} values (need the same, at least one)",
                            track.times.len(),
                            track.values.len()
                        ),
                    ));
                }
                increasing_times(
                    &format!("scene.activation_key_times[track {t}]"),
                    &track.times,
                )?;
                finite_all(
                    &|| format!("scene.activation_key_values[track {t}]"),
                    &track.values,
                )?;
            }
        }
        Ok(())
    }
}
