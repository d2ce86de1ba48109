//! The linear blend skinning comparison (`lbs.json`, `lbs.md`): the same run's bone poses
//! drive an LBS skin (nape-lbs), and at every VTU frame both skins are measured on the
//! simulated skin region (the vertices the physics simulates):
//! - the volume of the neck (nape-lbs `NeckRegion`): the skin triangles between the two
//!   planes of the region of interest the model was baked for (`scene.roi_z`, at rest), closed by a cap over
//!   each of its two boundary loops that follows its body, relative to rest; `null` with the
//!   reason when it cannot be closed (never a wrong number);
//! - vertices inside a bone (posed surfaces) and inside an FE muscle element (the physics'
//!   deformed muscles, the only muscles there are);
//! - for FE-bound vertices, the distance to the muscle point they are bound to (the body
//!   end of their connecting spring, where the physics has it), and its change from rest.

use nape_format::{Anchor, BindingKind, Model, Pose};
use nape_lbs::measure::{BoneInside, ElementGrid, NeckRegion, Stats, poses};
use nape_lbs::{LbsOptions, Weights};
use nape_runtime::World;
use serde::Serialize;

/// One skin's measures at one frame.
#[derive(Clone, Debug, Serialize)]
pub struct Side {
    /// Enclosed volume, m³ (`None`: not measurable, see `volume_unmeasurable`).
    pub volume_m3: Option<f64>,
    /// `(V − V₀) / V₀`.
    pub volume_change: Option<f64>,
    /// Why the volume cannot be measured at this frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub volume_unmeasurable: Option<String>,
    /// Region vertices inside a bone.
    pub inside_bones: usize,
    /// Region vertices inside an FE muscle element.
    pub inside_muscles: usize,
    /// Distance of FE-bound vertices to their muscle point, m.
    pub skin_muscle_distance: Stats,
    /// `|d − d₀|` of those vertices, m.
    pub skin_muscle_change: Stats,
}

/// Both skins at one frame.
#[derive(Clone, Debug, Serialize)]
pub struct Frame {
    /// Simulated time, s.
    pub time: f64,
    /// The physics skin.
    pub physics: Side,
    /// The LBS skin.
    pub lbs: Side,
    /// `|x_lbs − x_physics|` over region vertices, m.
    pub lbs_minus_physics: Stats,
}

/// Aggregates of one method over the frames.
#[derive(Clone, Debug, Serialize)]
pub struct Aggregate {
    /// Largest `|ΔV/V₀|`, signed, % (`None` when any frame is not measurable).
    pub volume_change_peak_pct: Option<f64>,
    /// `ΔV/V₀` at the last frame, % (`None` when it is not measurable).
    pub volume_change_final_pct: Option<f64>,
    /// Frames whose volume is not measurable.
    pub volume_unmeasurable_frames: usize,
    /// The first reason, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub volume_unmeasurable: Option<String>,
    /// Region vertices inside bones at rest / at most.
    pub inside_bones_rest: usize,
    /// At most over the frames.
    pub inside_bones_max: usize,
    /// Region vertices inside muscles at rest.
    pub inside_muscles_rest: usize,
    /// At most over the frames.
    pub inside_muscles_max: usize,
    /// Mean skin–muscle distance at rest, mm.
    pub skin_muscle_rest_mean_mm: f64,
    /// Smallest skin–muscle distance at any frame, mm.
    pub skin_muscle_min_mm: f64,
    /// Largest `|d − d₀|` at any frame, mm.
    pub skin_muscle_change_max_mm: f64,
    /// Mean over frames of the mean `|d − d₀|`, mm.
    pub skin_muscle_change_mean_mm: f64,
}

/// `lbs.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// Scene.
    pub scene: String,
    /// Weight method.
    pub method: String,
    /// Weight parameters.
    pub options: LbsOptions,
    /// Largest and mean influences per weighted vertex.
    pub influences_max: usize,
    /// Mean influences.
    pub influences_mean: f64,
    /// Region vertices (simulated skin vertices: the counts and distances).
    pub region_vertices: usize,
    /// The volume's region: skin triangles between the planes.
    pub region_triangles: usize,
    /// Boundary loops closed by caps (2 when measurable).
    pub region_loops: usize,
    /// The volume's planes, `z` at rest, m.
    pub volume_planes_z: [f64; 2],
    /// The bodies the lower and upper caps follow, with their weights (`world`: still).
    pub volume_cap_bodies: Vec<String>,
    /// Why the region cannot be closed at all, if so.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub volume_region_error: Option<String>,
    /// FE-bound region vertices.
    pub fe_bound_vertices: usize,
    /// Rest volume, m³ (`None`: the region cannot be closed).
    pub rest_volume_m3: Option<f64>,
    /// Physics aggregates.
    pub physics: Aggregate,
    /// LBS aggregates.
    pub lbs: Aggregate,
    /// Largest `|x_lbs − x_physics|`, mm.
    pub lbs_minus_physics_max_mm: f64,
    /// Mean over frames of the mean, mm.
    pub lbs_minus_physics_mean_mm: f64,
    /// Every frame.
    pub frames: Vec<Frame>,
}

/// The comparison's state over a run.
pub struct Comparison {
    /// The LBS weights.
    pub weights: Weights,
    region: Result<NeckRegion, String>,
    planes: [f64; 2],
    cap_bodies: Vec<String>,
    bones: BoneInside,
    simulated: Vec<usize>,
    fe_bound: Vec<(usize, usize)>,
    rest_distance: Vec<f64>,
    rest_volume: Option<f64>,
    frames: Vec<Frame>,
}

/// The volume's planes: `planes` if given, else the scene's region of interest, else the z
/// range of the simulated skin.
fn volume_planes(model: &Model, planes: Option<[f64; 2]>) -> [f64; 2] {
    if let Some(p) = planes {
        return p;
    }
    if let Some(s) = &model.scene {
        return s.roi_z;
    }
    let z = model
        .skin
        .vertices
        .iter()
        .zip(&model.skin.bindings)
        .filter(|(_, b)| b.kind != BindingKind::Static)
        .map(|(v, _)| v[2]);
    let (lo, hi) = z.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), z| {
        (a.min(z), b.max(z))
    });
    [lo, hi]
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn fe_anchor_rest(model: &Model, anchor: usize) -> Option<[f64; 3]> {
    match model.anchors.get(anchor)? {
        Anchor::FeElement {
            fe_body,
            element,
            weights,
        } => {
            let b = model.fe_bodies.get(*fe_body as usize)?;
            let off = b.connectivity_offsets();
            let e = *element as usize;
            let nodes = b.connectivity.get(off[e]..*off.get(e + 1)?)?;
            let mut p = [0.0; 3];
            for (i, &n) in nodes.iter().enumerate() {
                let x = b.nodes.get(n as usize)?;
                (0..3).for_each(|k| p[k] += weights[i] * x[k]);
            }
            Some(p)
        }
        Anchor::FeNode { fe_body, node } => model
            .fe_bodies
            .get(*fe_body as usize)?
            .nodes
            .get(*node as usize)
            .copied(),
        _ => None,
    }
}

impl Comparison {
    /// Weights and rest measures of `model`; the neck volume between the planes `z = planes`
    /// (world, rest; `None`: the model's scene's region of interest).
    pub fn new(model: &Model, planes: Option<[f64; 2]>) -> Result<Comparison, nape_lbs::LbsError> {
        let weights = Weights::compute(model, LbsOptions::default())?;
        let sim: Vec<bool> = model
            .skin
            .bindings
            .iter()
            .map(|b| b.kind != BindingKind::Static)
            .collect();
        let simulated: Vec<usize> = (0..sim.len()).filter(|&v| sim[v]).collect();
        let planes = volume_planes(model, planes);
        let region = NeckRegion::new(
            &model.skin.vertices,
            &model.skin.triangles,
            planes,
            &weights.influences,
        )
        .map_err(|e| e.to_string());
        let cap_bodies = match &region {
            Ok(r) => r
                .caps()
                .iter()
                .map(|c| {
                    c.bodies
                        .iter()
                        .filter(|x| x.1 >= 0.005)
                        .map(|&(b, w)| {
                            let name = b
                                .and_then(|b| model.bodies.get(b))
                                .map_or("world", |b| b.name.as_str());
                            format!("{name} {w:.2}")
                        })
                        .collect::<Vec<_>>()
                        .join(", ")
                })
                .collect(),
            Err(_) => Vec::new(),
        };
        let bones = BoneInside::new(model, |_| true)?;
        let mut fe_bound = Vec::new();
        let mut rest_distance = Vec::new();
        for &v in &simulated {
            let b = model.skin.bindings[v];
            if b.kind == BindingKind::Fe
                && let Some(p) = fe_anchor_rest(model, b.anchor as usize)
            {
                fe_bound.push((v, b.anchor as usize));
                rest_distance.push(dist(&model.skin.vertices[v], &p));
            }
        }
        let still = vec![nalgebra::Isometry3::identity(); model.bodies.len()];
        let rest_volume = region
            .as_ref()
            .ok()
            .and_then(|r| r.volume(&model.skin.vertices, &still).ok());
        Ok(Comparison {
            weights,
            region,
            planes,
            cap_bodies,
            bones,
            simulated,
            fe_bound,
            rest_distance,
            rest_volume,
            frames: Vec::new(),
        })
    }

    fn side(
        &self,
        x: &[[f64; 3]],
        anchors: &[[f64; 3]],
        grid: &ElementGrid,
        posed: &[nalgebra::Isometry3<f64>],
        moves: &[nalgebra::Isometry3<f64>],
    ) -> Side {
        let volume = match &self.region {
            Ok(r) => r.volume(x, moves).map_err(|e| e.to_string()),
            Err(e) => Err(format!("the region cannot be closed: {e}")),
        };
        let d: Vec<f64> = self
            .fe_bound
            .iter()
            .zip(anchors)
            .map(|(&(v, _), a)| dist(&x[v], a))
            .collect();
        Side {
            volume_m3: volume.as_ref().ok().copied(),
            volume_change: match (&volume, self.rest_volume) {
                (Ok(v), Some(v0)) => Some((v - v0) / v0),
                _ => None,
            },
            volume_unmeasurable: volume.err(),
            inside_bones: self
                .simulated
                .iter()
                .filter(|&&v| self.bones.inside(&x[v], posed).is_some())
                .count(),
            inside_muscles: self
                .simulated
                .iter()
                .filter(|&&v| grid.inside(&x[v]).is_some())
                .count(),
            skin_muscle_distance: Stats::of(d.iter().copied()),
            skin_muscle_change: Stats::of(
                d.iter()
                    .zip(&self.rest_distance)
                    .map(|(a, b)| (a - b).abs()),
            ),
        }
    }

    /// Measures both skins now.
    pub fn measure(
        &mut self,
        model: &Model,
        world: &World,
        time: f64,
        physics: &[[f64; 3]],
        lbs: &[[f64; 3]],
        body_poses: &[Pose],
    ) {
        let nodes: Vec<Vec<[f64; 3]>> = (0..model.fe_bodies.len())
            .map(|f| world.fe_nodes(f).iter().map(|p| [p.x, p.y, p.z]).collect())
            .collect();
        let refs: Vec<&[[f64; 3]]> = nodes.iter().map(Vec::as_slice).collect();
        let grid = ElementGrid::new(&model.fe_bodies, &refs, 0.01);
        let anchors: Vec<[f64; 3]> = self
            .fe_bound
            .iter()
            .map(|&(_, a)| world.anchor_position(a))
            .collect();
        let posed = poses(body_poses);
        let moves: Vec<nalgebra::Isometry3<f64>> = posed
            .iter()
            .zip(&self.weights.rest_poses)
            .map(|(p, r)| p * r.inverse())
            .collect();
        let frame = Frame {
            time,
            physics: self.side(physics, &anchors, &grid, &posed, &moves),
            lbs: self.side(lbs, &anchors, &grid, &posed, &moves),
            lbs_minus_physics: Stats::of(
                self.simulated.iter().map(|&v| dist(&physics[v], &lbs[v])),
            ),
        };
        self.frames.push(frame);
    }

    fn aggregate(&self, pick: impl Fn(&Frame) -> &Side) -> Aggregate {
        let sides: Vec<&Side> = self.frames.iter().map(&pick).collect();
        let changes: Option<Vec<f64>> = sides.iter().map(|s| s.volume_change).collect();
        let peak = changes.map(|c| {
            c.into_iter()
                .fold(0.0_f64, |a, b| if b.abs() > a.abs() { b } else { a })
        });
        let first = sides.first();
        Aggregate {
            volume_change_peak_pct: peak.map(|p| 100.0 * p),
            volume_change_final_pct: sides
                .last()
                .and_then(|s| s.volume_change)
                .map(|c| 100.0 * c),
            volume_unmeasurable_frames: sides.iter().filter(|s| s.volume_change.is_none()).count(),
            volume_unmeasurable: sides.iter().find_map(|s| s.volume_unmeasurable.clone()),
            inside_bones_rest: first.map_or(0, |s| s.inside_bones),
            inside_bones_max: sides.iter().map(|s| s.inside_bones).max().unwrap_or(0),
            inside_muscles_rest: first.map_or(0, |s| s.inside_muscles),
            inside_muscles_max: sides.iter().map(|s| s.inside_muscles).max().unwrap_or(0),
            skin_muscle_rest_mean_mm: 1e3 * first.map_or(0.0, |s| s.skin_muscle_distance.mean),
            skin_muscle_min_mm: 1e3
                * sides
                    .iter()
                    .map(|s| s.skin_muscle_distance.min)
                    .fold(f64::INFINITY, f64::min)
                    .min(1e9),
            skin_muscle_change_max_mm: 1e3
                * sides
                    .iter()
                    .map(|s| s.skin_muscle_change.max)
                    .fold(0.0, f64::max),
            skin_muscle_change_mean_mm: 1e3
                * sides.iter().map(|s| s.skin_muscle_change.mean).sum::<f64>()
                / sides.len().max(1) as f64,
        }
    }

    /// The report.
    pub fn report(&self, scene: &str) -> Report {
        let (influences_max, influences_mean) = self.weights.influence_counts();
        Report {
            scene: scene.into(),
            method: "inverse distance to the bone surfaces (power 2) with a quadratic falloff over 30 mm beyond the nearest bone, 4 influences; static skin carried by its body".into(),
            options: self.weights.options,
            influences_max,
            influences_mean,
            region_vertices: self.simulated.len(),
            region_triangles: self.region.as_ref().map_or(0, |r| r.triangle_count()),
            region_loops: self.region.as_ref().map_or(0, |_| 2),
            volume_planes_z: self.planes,
            volume_cap_bodies: self.cap_bodies.clone(),
            volume_region_error: self.region.as_ref().err().cloned(),
            fe_bound_vertices: self.fe_bound.len(),
            rest_volume_m3: self.rest_volume,
            physics: self.aggregate(|f| &f.physics),
            lbs: self.aggregate(|f| &f.lbs),
            lbs_minus_physics_max_mm: 1e3
                * self.frames.iter().map(|f| f.lbs_minus_physics.max).fold(0.0, f64::max),
            lbs_minus_physics_mean_mm: 1e3
                * self.frames.iter().map(|f| f.lbs_minus_physics.mean).sum::<f64>()
                / self.frames.len().max(1) as f64,
            frames: self.frames.clone(),
        }
    }
}

impl Report {
    /// The figures `summary.json` repeats.
    pub fn headline(&self) -> serde_json::Value {
        serde_json::json!({
            "physics": self.physics,
            "lbs": self.lbs,
            "lbs_minus_physics_max_mm": self.lbs_minus_physics_max_mm,
            "lbs_minus_physics_mean_mm": self.lbs_minus_physics_mean_mm,
        })
    }

    /// `lbs.md`: one table, physics beside LBS.
    pub fn markdown(&self) -> String {
        let (p, l) = (&self.physics, &self.lbs);
        let mut s = format!(
            "# LBS vs physics: {}\n\nRegion: {} simulated skin vertices; {} vertices bound to FE muscles; {} frames compared.\nNeck volume: {}.\nLBS weights: {}.\n\n| measure | physics | LBS |\n|---|---|---|\n",
            self.scene,
            self.region_vertices,
            self.fe_bound_vertices,
            self.frames.len(),
            match (&self.volume_region_error, self.rest_volume_m3) {
                (Some(e), _) => format!("not measurable ({e})"),
                (None, Some(v)) => format!(
                    "{} skin triangles between z = {:.1} and {:.1} mm at rest, closed by caps following {} (rest volume {:.1} cm³)",
                    self.region_triangles,
                    1e3 * self.volume_planes_z[0],
                    1e3 * self.volume_planes_z[1],
                    self.volume_cap_bodies
                        .iter()
                        .map(|c| format!("({c})"))
                        .collect::<Vec<_>>()
                        .join(" and "),
                    v * 1e6
                ),
                (None, None) => "not measurable at rest".into(),
            },
            self.method
        );
        let pct = |v: Option<f64>, a: &Aggregate| match v {
            Some(v) => format!("{v:+.2}"),
            None => format!(
                "not measurable ({} frames: {})",
                a.volume_unmeasurable_frames,
                a.volume_unmeasurable.as_deref().unwrap_or("see lbs.json")
            ),
        };
        let (pp, lp) = (
            pct(p.volume_change_peak_pct, p),
            pct(l.volume_change_peak_pct, l),
        );
        let (pf, lf) = (
            pct(p.volume_change_final_pct, p),
            pct(l.volume_change_final_pct, l),
        );
        let mut row = |name: &str, a: String, b: String| {
            s.push_str(&format!("| {name} | {a} | {b} |\n"));
        };
        row("peak volume change (%)", pp, lp);
        row("final volume change (%)", pf, lf);
        row(
            "vertices inside bones (rest → max)",
            format!("{} → {}", p.inside_bones_rest, p.inside_bones_max),
            format!("{} → {}", l.inside_bones_rest, l.inside_bones_max),
        );
        row(
            "vertices inside muscles (rest → max)",
            format!("{} → {}", p.inside_muscles_rest, p.inside_muscles_max),
            format!("{} → {}", l.inside_muscles_rest, l.inside_muscles_max),
        );
        row(
            "skin–muscle distance at rest, mean (mm)",
            format!("{:.2}", p.skin_muscle_rest_mean_mm),
            format!("{:.2}", l.skin_muscle_rest_mean_mm),
        );
        row(
            "skin–muscle distance, smallest (mm)",
            format!("{:.2}", p.skin_muscle_min_mm),
            format!("{:.2}", l.skin_muscle_min_mm),
        );
        row(
            "skin–muscle distance change, max (mm)",
            format!("{:.2}", p.skin_muscle_change_max_mm),
            format!("{:.2}", l.skin_muscle_change_max_mm),
        );
        row(
            "skin–muscle distance change, mean (mm)",
            format!("{:.3}", p.skin_muscle_change_mean_mm),
            format!("{:.3}", l.skin_muscle_change_mean_mm),
        );
        s.push_str(&format!(
            "\nLBS − physics skin position: max {:.2} mm, mean {:.3} mm.\n",
            self.lbs_minus_physics_max_mm, self.lbs_minus_physics_mean_mm
        ));
        s
    }
}
