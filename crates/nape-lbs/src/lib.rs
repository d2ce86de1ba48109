//! Linear blend skinning (LBS), the baseline nape's physics is compared with
//! (docs/simulation.md), and the skin measures of the comparison.
//!
//! # Weights ([`Weights::compute`])
//! Automatic weights by inverse distance to the bone surfaces with a falloff (Shepard's
//! inverse-distance weighting with a compactly supported cut-off, the "closest bones" rule of
//! automatic rigging tools without the heat diffusion): for a simulated skin vertex at rest
//! position `p`, `d_b` is the distance from `p` to rigid body `b`'s closed surface (nape's OBB
//! tree, in the body frame) and `d₀ = min_b d_b`. Bodies with `d_b ≤ d₀ + falloff` get
//! `w_b ∝ max(d_b, ε)^(−power) · (1 − (d_b − d₀) / falloff)²`, only the `max_influences`
//! largest are kept, and the weights are normalised. Defaults: power 2, falloff 30 mm,
//! 4 influences, ε = 0.1 mm. A static skin vertex (not simulated by the physics either) is
//! carried rigidly by its carrier body (weight 1), or stays put when carried by the world,
//! exactly as the runtime moves it, so the two methods differ only where physics simulates.
//!
//! # Skinning ([`Weights::skin`])
//! `x = Σ_b w_b T_b(t) T_b(0)⁻¹ p`, with `T_b` the pose of body `b`'s frame in the world.
//!
//! # Measures ([`measure`])
//! The volume enclosed by the simulated skin region closed by caps over its boundary loops,
//! skin vertices inside bones or inside FE elements, and distance statistics.

pub mod measure;

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use nape_format::{Anchor, BindingKind, Model, Pose};
use nape_spatial::ObbTree;

/// Why weights could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum LbsError {
    /// The model has no rigid body with a surface.
    #[error("the model has no rigid body with a surface to skin to")]
    NoBones,
    /// A body's surface cannot be searched.
    #[error("body {body} ({name}): {detail}")]
    Surface {
        /// Body index.
        body: usize,
        /// Its name.
        name: String,
        /// Why.
        detail: String,
    },
    /// The model's skin bindings are inconsistent.
    #[error("skin vertex {0}: binding anchor is not a rigid or world anchor")]
    Binding(usize),
}

/// Weight parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LbsOptions {
    /// Exponent of the inverse distance.
    pub power: f64,
    /// Bodies further than `d₀ + falloff` from a vertex do not influence it, m.
    pub falloff: f64,
    /// Influences kept per vertex.
    pub max_influences: usize,
    /// Smallest distance used, m.
    pub epsilon: f64,
}

impl Default for LbsOptions {
    fn default() -> Self {
        LbsOptions {
            power: 2.0,
            falloff: 0.03,
            max_influences: 4,
            epsilon: 1e-4,
        }
    }
}

/// A pose as an isometry.
pub fn isometry(p: &Pose) -> Isometry3<f64> {
    let [w, x, y, z] = p.rotation;
    Isometry3::from_parts(
        Translation3::new(p.translation[0], p.translation[1], p.translation[2]),
        UnitQuaternion::new_normalize(Quaternion::new(w, x, y, z)),
    )
}

/// Per-vertex influences.
#[derive(Clone, Debug, PartialEq)]
pub struct Weights {
    /// For each skin vertex: (body, weight), weights summing to 1; empty: fixed in the world.
    pub influences: Vec<Vec<(u32, f64)>>,
    /// Rest positions, world, m.
    pub rest: Vec<[f64; 3]>,
    /// Rest poses of the bodies.
    pub rest_poses: Vec<Isometry3<f64>>,
    /// The options used.
    pub options: LbsOptions,
}

/// One OBB tree per rigid body with a surface (body frame), `None` for a body without one.
pub fn body_trees(model: &Model) -> Result<Vec<Option<ObbTree>>, LbsError> {
    model
        .bodies
        .iter()
        .enumerate()
        .map(|(i, b)| {
            if b.surface_triangles.is_empty() {
                return Ok(None);
            }
            let pts: Vec<Point3<f64>> = b
                .surface_vertices
                .iter()
                .map(|v| Point3::new(v[0], v[1], v[2]))
                .collect();
            ObbTree::from_triangles(&pts, &b.surface_triangles)
                .map(Some)
                .map_err(|e| LbsError::Surface {
                    body: i,
                    name: b.name.clone(),
                    detail: e.to_string(),
                })
        })
        .collect()
}

impl Weights {
    /// Weights of every skin vertex of `model` (see the crate documentation).
    pub fn compute(model: &Model, options: LbsOptions) -> Result<Weights, LbsError> {
        let trees = body_trees(model)?;
        if trees.iter().all(Option::is_none) {
            return Err(LbsError::NoBones);
        }
        let rest_poses: Vec<Isometry3<f64>> = model
            .bodies
            .iter()
            .map(|b| isometry(&b.rest_pose))
            .collect();
        let skin = &model.skin;
        let mut influences = Vec::with_capacity(skin.vertices.len());
        for (v, p) in skin.vertices.iter().enumerate() {
            let binding = skin.bindings.get(v);
            if binding.is_none_or(|b| b.kind == BindingKind::Static) {
                let anchor = binding.map(|b| b.anchor as usize);
                match anchor.and_then(|a| model.anchors.get(a)) {
                    Some(Anchor::Rigid { body, .. }) => influences.push(vec![(*body, 1.0)]),
                    Some(Anchor::World { .. }) => influences.push(Vec::new()),
                    _ => return Err(LbsError::Binding(v)),
                }
                continue;
            }
            let pw = Point3::new(p[0], p[1], p[2]);
            let mut d: Vec<(u32, f64)> = trees
                .iter()
                .enumerate()
                .filter_map(|(b, t)| {
                    let t = t.as_ref()?;
                    let q = rest_poses[b].inverse_transform_point(&pw);
                    t.closest_point(&q).map(|h| (b as u32, h.distance))
                })
                .collect();
            let d0 = d.iter().map(|x| x.1).fold(f64::INFINITY, f64::min);
            d.retain(|x| x.1 <= d0 + options.falloff);
            let mut w: Vec<(u32, f64)> = d
                .iter()
                .map(|&(b, db)| {
                    let fall = 1.0 - (db - d0) / options.falloff;
                    (
                        b,
                        db.max(options.epsilon).powf(-options.power) * fall * fall,
                    )
                })
                .collect();
            w.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            w.truncate(options.max_influences.max(1));
            let sum: f64 = w.iter().map(|x| x.1).sum();
            if sum > 0.0 {
                w.iter_mut().for_each(|x| x.1 /= sum);
            } else if let Some(first) = w.first_mut() {
                first.1 = 1.0;
                w.truncate(1);
            }
            influences.push(w);
        }
        Ok(Weights {
            influences,
            rest: skin.vertices.clone(),
            rest_poses,
            options,
        })
    }

    /// The skinned positions for body poses `poses` (one per body, world), into `out`.
    pub fn skin(&self, poses: &[Pose], out: &mut Vec<[f64; 3]>) {
        let moves: Vec<Isometry3<f64>> = poses
            .iter()
            .zip(&self.rest_poses)
            .map(|(p, r)| isometry(p) * r.inverse())
            .collect();
        out.clear();
        out.extend(self.influences.iter().zip(&self.rest).map(|(inf, p)| {
            let p = Point3::new(p[0], p[1], p[2]);
            if inf.is_empty() {
                return [p.x, p.y, p.z];
            }
            let mut x = Vector3::zeros();
            for &(b, w) in inf {
                x += w * (moves[b as usize] * p).coords;
            }
            [x.x, x.y, x.z]
        }));
    }

    /// Largest number of influences of a vertex, and the mean over vertices with any.
    pub fn influence_counts(&self) -> (usize, f64) {
        let with: Vec<usize> = self
            .influences
            .iter()
            .map(Vec::len)
            .filter(|&n| n > 0)
            .collect();
        let max = with.iter().copied().max().unwrap_or(0);
        let mean = if with.is_empty() {
            0.0
        } else {
            with.iter().sum::<usize>() as f64 / with.len() as f64
        };
        (max, mean)
    }
}

#[cfg(test)]
mod tests;
