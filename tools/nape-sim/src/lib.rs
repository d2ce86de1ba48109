//! `nape-sim`: runs a baked model through a scene and records it (docs/simulation.md).
//!
//! [`run`] loads the model and the scene, steps a [`nape_runtime::World`], and writes
//! `trajectory.mcap` (Foxglove schemas plus raw channels), `frames.pvd` with its VTU frames
//! in `frames/`, `summary.json`, and with the LBS baseline `lbs.json` and `lbs.md`. Every file
//! is written to a temporary name and renamed; on a runtime failure the MCAP file is closed,
//! the index lists the frames written, and the summary names the step, time and cause.

pub mod compare;
pub mod scene;
pub mod summary;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nape_format::{ElementKind, Model};
use nape_record::foxglove::{
    self, Color, FrameTransform, FrameTransforms, Quaternion, SceneEntity, SceneUpdate, Time,
    Vector3,
};
use nape_record::vtu::{CellValues, Grid, PvdIndex, VTK_TRIANGLE};
use nape_record::{McapRecorder, RawLayout, RecordError};
use nape_runtime::{Integrator, Options, World};

pub use summary::{Failure, Summary};

/// What a run is asked to do.
#[derive(Clone, Debug)]
pub struct SimOptions {
    /// The baked model.
    pub model: PathBuf,
    /// A scene file (`pipelines/scenes/*.toml`), if given.
    pub scene: Option<PathBuf>,
    /// Output directory.
    pub out: PathBuf,
    /// Time step, s.
    pub dt: f64,
    /// Integrator.
    pub integrator: Integrator,
    /// A VTU frame every N steps (and the first and last).
    pub vtu_every: usize,
    /// An MCAP frame every N steps (and the first and last).
    pub mcap_every: usize,
    /// Simulated duration, s (`None`: the scene's).
    pub duration: Option<f64>,
    /// Run the linear blend skinning comparison.
    pub lbs: bool,
    /// Threads for the factorization.
    pub threads: usize,
    /// Show a progress bar.
    pub progress: bool,
    /// Inverted FE elements tolerated after a step before the run is failed (0: none).
    pub max_inverted: usize,
    /// FE pieces as a frame and this many modes each (`Options::reduced_modes`; 0: the full
    /// FE model).
    pub reduced_modes: usize,
    /// With `reduced_modes`, only pieces of at least this many nodes are reduced
    /// (`Options::reduced_min_nodes`; 0: every piece).
    pub reduced_min_nodes: usize,
}

/// Why a run could not start or finish writing (runtime failures are not errors: they are
/// reported in the [`Summary`]).
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// An input is unusable; the message names the file.
    #[error("{0}")]
    Input(String),
    /// Writing an output failed.
    #[error("{0}")]
    Record(#[from] RecordError),
}

/// Foxglove colours of the recorded surfaces.
const SKIN: Color = Color {
    r: 0.93,
    g: 0.76,
    b: 0.65,
    a: 0.6,
};
const LBS_SKIN: Color = Color {
    r: 0.35,
    g: 0.55,
    b: 0.95,
    a: 0.5,
};
const MUSCLE: Color = Color {
    r: 0.75,
    g: 0.2,
    b: 0.2,
    a: 1.0,
};
const BONE: Color = Color {
    r: 0.93,
    g: 0.92,
    b: 0.85,
    a: 1.0,
};

/// Outward faces of a positive element (VTK order, docs/baked-format.md): triangles and quads.
fn element_faces(kind: ElementKind) -> &'static [&'static [usize]] {
    match kind {
        ElementKind::Tet4 => &[&[0, 2, 1], &[0, 1, 3], &[1, 2, 3], &[0, 3, 2]],
        ElementKind::Hex8 => &[
            &[0, 3, 2, 1],
            &[4, 5, 6, 7],
            &[0, 1, 5, 4],
            &[1, 2, 6, 5],
            &[2, 3, 7, 6],
            &[3, 0, 4, 7],
        ],
        ElementKind::Wedge6 => &[
            &[0, 1, 2],
            &[3, 5, 4],
            &[0, 3, 4, 1],
            &[1, 4, 5, 2],
            &[2, 5, 3, 0],
        ],
    }
}

/// The boundary of an FE body: faces used by one element, as triangles (quads split).
pub fn fe_boundary(body: &nape_format::FeBody) -> Vec<[u32; 3]> {
    let mut faces: BTreeMap<Vec<u32>, (usize, Vec<u32>)> = BTreeMap::new();
    let mut at = 0;
    for &kind in &body.element_kinds {
        let n = kind.nodes();
        let c = &body.connectivity[at..at + n];
        at += n;
        for f in element_faces(kind) {
            let nodes: Vec<u32> = f.iter().map(|&i| c[i]).collect();
            let mut key = nodes.clone();
            key.sort_unstable();
            faces.entry(key).or_insert((0, nodes)).0 += 1;
        }
    }
    let mut tris = Vec::new();
    for (n, f) in faces.values() {
        if *n != 1 {
            continue;
        }
        tris.push([f[0], f[1], f[2]]);
        if f.len() == 4 {
            tris.push([f[0], f[2], f[3]]);
        }
    }
    tris
}

fn to_vtk(kind: ElementKind) -> nape_volume::CellKind {
    match kind {
        ElementKind::Tet4 => nape_volume::CellKind::Tet4,
        ElementKind::Hex8 => nape_volume::CellKind::Hex8,
        ElementKind::Wedge6 => nape_volume::CellKind::Wedge6,
    }
}

/// The element with the smallest corner scaled Jacobian now.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct WorstElement {
    /// FE body index.
    pub fe_body: usize,
    /// Its name.
    pub fe_body_name: String,
    /// Element index within the body.
    pub element: usize,
    /// The smallest corner scaled Jacobian.
    pub scaled_jacobian: f64,
    /// Step at which it was measured.
    pub step: usize,
}

/// The smallest corner scaled Jacobian over every element of the world's FE bodies now
/// (nape-volume's Verdict measure, as nape-check reports it at rest), with its element;
/// `None` without elements.
pub fn min_scaled_jacobian(model: &Model, world: &World, step: usize) -> Option<WorstElement> {
    let mut worst: Option<WorstElement> = None;
    for (f, body) in model.fe_bodies.iter().enumerate() {
        let x = world.fe_nodes(f);
        let mut at = 0;
        for (e, &kind) in body.element_kinds.iter().enumerate() {
            let n = kind.nodes();
            let p: Vec<nape_volume::Point> = body.connectivity[at..at + n]
                .iter()
                .map(|&i| nalgebra::Point3::from(x[i as usize]))
                .collect();
            at += n;
            let m = nape_volume::quality::corner_scaled_jacobians(to_vtk(kind), &p)
                .into_iter()
                .fold(f64::INFINITY, f64::min);
            if worst.as_ref().is_none_or(|w| m < w.scaled_jacobian) {
                worst = Some(WorstElement {
                    fe_body: f,
                    fe_body_name: body.name.clone(),
                    element: e,
                    scaled_jacobian: m,
                    step,
                });
            }
        }
    }
    worst
}

/// The channels of the MCAP file.
struct Channels {
    tf: u16,
    bones: u16,
    skin: u16,
    muscles: u16,
    lbs_skin: Option<u16>,
    skin_positions: u16,
    lbs_positions: Option<u16>,
    fe_nodes: u16,
    actuators: u16,
    energy: u16,
}

/// nape's JSON Schema for `/nape/energy`.
pub const ENERGY_SCHEMA: &str = r#"{
  "title": "nape.StepState",
  "description": "One recorded step of a nape simulation (units: s, J, m)",
  "type": "object",
  "properties": {
    "step": {"type": "integer", "minimum": 0},
    "time": {"type": "number"},
    "kinetic_j": {"type": "number"},
    "potential_j": {"type": "number"},
    "total_j": {"type": "number"},
    "inverted_elements": {"type": "integer", "minimum": 0},
    "joint_error_m": {"type": "number"},
    "min_scaled_jacobian": {"type": ["number", "null"]}
  },
  "required": ["step", "time", "kinetic_j", "potential_j", "total_j", "inverted_elements", "joint_error_m", "min_scaled_jacobian"]
}"#;

fn open_channels(r: &mut McapRecorder, model: &Model, lbs: bool) -> Result<Channels, RecordError> {
    let v = model.skin.vertices.len();
    let fe: usize = model.fe_bodies.iter().map(|f| f.nodes.len()).sum();
    let a = model.actuators.len();
    let names: Vec<&str> = model.actuators.iter().map(|x| x.name.as_str()).collect();
    let raw = |rows, columns, units: &str, description: &str| RawLayout {
        rows,
        columns,
        units: units.into(),
        description: description.into(),
    };
    Ok(Channels {
        tf: r.add_frame_transforms("/tf")?,
        bones: r.add_scene_update("/bones")?,
        skin: r.add_scene_update("/skin")?,
        muscles: r.add_scene_update("/muscles")?,
        lbs_skin: if lbs {
            Some(r.add_scene_update("/lbs/skin")?)
        } else {
            None
        },
        skin_positions: r.add_raw_channel(
            "/nape/skin_positions",
            raw(v, 3, "m", "every skin vertex (model order), world frame"),
        )?,
        lbs_positions: if lbs {
            Some(r.add_raw_channel(
                "/nape/lbs/skin_positions",
                raw(
                    v,
                    3,
                    "m",
                    "the skin deformed by linear blend skinning, world frame",
                ),
            )?)
        } else {
            None
        },
        fe_nodes: r.add_raw_channel(
            "/nape/fe_nodes",
            raw(
                fe,
                3,
                "m",
                "every FE node, FE bodies concatenated in model order",
            ),
        )?,
        actuators: r.add_raw_channel(
            "/nape/actuator_forces",
            raw(
                a,
                2,
                "N, 1",
                &format!(
                    "per actuator (tension, activation); actuators: {}",
                    names.join(",")
                ),
            ),
        )?,
        energy: r.add_json_channel(
            "/nape/energy",
            "nape.StepState",
            ENERGY_SCHEMA,
            &BTreeMap::new(),
        )?,
    })
}

/// Everything a run needs per frame.
struct Recording {
    mcap: McapRecorder,
    ch: Channels,
    pvd: PvdIndex,
    boundaries: Vec<Vec<[u32; 3]>>,
    rest_skin: Vec<[f64; 3]>,
    rest_fe: Vec<[f64; 3]>,
}

fn pose_tf(t: f64, name: &str, p: &nape_format::Pose) -> FrameTransform {
    FrameTransform {
        timestamp: Time::from_seconds(t),
        parent_frame_id: "world".into(),
        child_frame_id: name.into(),
        translation: Vector3 {
            x: p.translation[0],
            y: p.translation[1],
            z: p.translation[2],
        },
        rotation: Quaternion::from_wxyz(p.rotation),
    }
}

impl Recording {
    fn bones_once(&mut self, model: &Model) -> Result<(), RecordError> {
        let entities = model
            .bodies
            .iter()
            .map(|b| {
                SceneEntity::triangles(
                    Time::default(),
                    &b.name,
                    &format!("bone/{}", b.name),
                    true,
                    foxglove::triangle_list(&b.surface_vertices, &b.surface_triangles, BONE),
                )
            })
            .collect();
        self.mcap.write_json(
            self.ch.bones,
            0.0,
            &SceneUpdate {
                deletions: [],
                entities,
            },
        )
    }

    #[allow(clippy::too_many_arguments)]
    fn mcap_frame(
        &mut self,
        model: &Model,
        world: &World,
        step: usize,
        skin: &[[f64; 3]],
        lbs: Option<&[[f64; 3]]>,
        fe: &[[f64; 3]],
        msj: Option<f64>,
        joint_error: f64,
        inverted: usize,
    ) -> Result<(), RecordError> {
        let t = world.time();
        let ts = Time::from_seconds(t);
        let transforms = model
            .bodies
            .iter()
            .enumerate()
            .map(|(i, b)| pose_tf(t, &b.name, &world.body_pose(i)))
            .collect();
        self.mcap
            .write_json(self.ch.tf, t, &FrameTransforms { transforms })?;
        let skin_entity = |id: &str, x: &[[f64; 3]], c: Color| SceneUpdate {
            deletions: [],
            entities: vec![SceneEntity::triangles(
                ts,
                "world",
                id,
                false,
                foxglove::triangle_list(x, &model.skin.triangles, c),
            )],
        };
        self.mcap
            .write_json(self.ch.skin, t, &skin_entity("skin", skin, SKIN))?;
        if let (Some(ch), Some(x)) = (self.ch.lbs_skin, lbs) {
            self.mcap
                .write_json(ch, t, &skin_entity("lbs_skin", x, LBS_SKIN))?;
        }
        let muscles = model
            .fe_bodies
            .iter()
            .enumerate()
            .map(|(f, b)| {
                let x: Vec<[f64; 3]> = world.fe_nodes(f).iter().map(|p| [p.x, p.y, p.z]).collect();
                SceneEntity::triangles(
                    ts,
                    "world",
                    &format!("muscle/{}", b.name),
                    false,
                    foxglove::triangle_list(&x, &self.boundaries[f], MUSCLE),
                )
            })
            .collect();
        self.mcap.write_json(
            self.ch.muscles,
            t,
            &SceneUpdate {
                deletions: [],
                entities: muscles,
            },
        )?;
        self.mcap.write_raw(self.ch.skin_positions, t, skin)?;
        if let (Some(ch), Some(x)) = (self.ch.lbs_positions, lbs) {
            self.mcap.write_raw(ch, t, x)?;
        }
        self.mcap.write_raw(self.ch.fe_nodes, t, fe)?;
        let act: Vec<[f64; 2]> = world
            .actuator_forces()
            .iter()
            .zip(world.activations())
            .map(|(&f, &a)| [f, a])
            .collect();
        self.mcap.write_raw(self.ch.actuators, t, &act)?;
        let e = world.energy();
        self.mcap.write_json(
            self.ch.energy,
            t,
            &serde_json::json!({
                "step": step,
                "time": t,
                "kinetic_j": e.kinetic,
                "potential_j": e.potential,
                "total_j": e.total(),
                "inverted_elements": inverted,
                "joint_error_m": joint_error,
                "min_scaled_jacobian": msj,
            }),
        )
    }

    fn vtu_frame(
        &mut self,
        model: &Model,
        world: &World,
        step: usize,
        skin: &[[f64; 3]],
        lbs: Option<&[[f64; 3]]>,
        fe: &[[f64; 3]],
    ) -> Result<(), RecordError> {
        let mut g = Grid::new();
        let mut part = Vec::new();
        let mut body = Vec::new();
        let mut disp = Vec::new();
        let base = g.add_points(skin);
        for t in &model.skin.triangles {
            g.add_cell(VTK_TRIANGLE, base, t);
            part.push(0);
            body.push(-1);
        }
        for (x, r) in skin.iter().zip(&self.rest_skin) {
            disp.extend((0..3).map(|k| x[k] - r[k]));
        }
        let base = g.add_points(fe);
        let mut node0 = 0usize;
        for (f, b) in model.fe_bodies.iter().enumerate() {
            let mut at = 0;
            for &kind in &b.element_kinds {
                let n = kind.nodes();
                g.add_cell(kind.tag(), base + node0, &b.connectivity[at..at + n]);
                at += n;
                part.push(1);
                body.push(f as i32);
            }
            node0 += b.nodes.len();
        }
        for (x, r) in fe.iter().zip(&self.rest_fe) {
            disp.extend((0..3).map(|k| x[k] - r[k]));
        }
        for (i, b) in model.bodies.iter().enumerate() {
            let pose = nape_lbs::isometry(&world.body_pose(i));
            let rest = nape_lbs::isometry(&b.rest_pose);
            let pts: Vec<[f64; 3]> = b
                .surface_vertices
                .iter()
                .map(|v| {
                    let p = nalgebra::Point3::from(*v);
                    let x = pose * p;
                    let r = rest * p;
                    disp.extend([x.x - r.x, x.y - r.y, x.z - r.z]);
                    [x.x, x.y, x.z]
                })
                .collect();
            let base = g.add_points(&pts);
            for t in &b.surface_triangles {
                g.add_cell(VTK_TRIANGLE, base, t);
                part.push(2);
                body.push(i as i32);
            }
        }
        if let Some(x) = lbs {
            let base = g.add_points(x);
            for t in &model.skin.triangles {
                g.add_cell(VTK_TRIANGLE, base, t);
                part.push(3);
                body.push(-1);
            }
            for (x, r) in x.iter().zip(&self.rest_skin) {
                disp.extend((0..3).map(|k| x[k] - r[k]));
            }
        }
        g.cell_data.push(("part".into(), CellValues::I32(part)));
        g.cell_data.push(("body".into(), CellValues::I32(body)));
        g.point_data.push(("displacement".into(), 3, disp));
        let file = format!("frames/frame_{step:06}.vtu");
        self.pvd.write_frame(world.time(), &file, &g)
    }
}

fn fe_positions(model: &Model, world: &World, out: &mut Vec<[f64; 3]>) {
    out.clear();
    for f in 0..model.fe_bodies.len() {
        out.extend(world.fe_nodes(f).iter().map(|p| [p.x, p.y, p.z]));
    }
}

/// Removes the VTU frames a previous run left in `dir` (only `frame_*.vtu`).
fn clear_old_frames(dir: &Path) -> Result<(), SimError> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with("frame_") && name.ends_with(".vtu") {
            std::fs::remove_file(e.path()).map_err(|err| {
                SimError::Input(format!(
                    "{}: cannot remove an old frame: {err}",
                    e.path().display()
                ))
            })?;
        }
    }
    Ok(())
}

/// Runs a simulation (see the crate documentation). `Ok` also when the runtime failed: the
/// summary's `failures` says so.
pub fn run(opts: &SimOptions) -> Result<Summary, SimError> {
    if !(opts.dt.is_finite() && opts.dt > 0.0) {
        return Err(SimError::Input(format!(
            "--dt {}: the time step must be a positive number of seconds",
            opts.dt
        )));
    }
    if let Some(d) = opts.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(SimError::Input(format!("--duration {d}: must be positive")));
    }
    if opts.vtu_every == 0 || opts.mcap_every == 0 {
        return Err(SimError::Input(
            "--vtu-every and --mcap-every must be at least 1".into(),
        ));
    }
    let mut model = nape_format::read_file(&opts.model)
        .map_err(|e| SimError::Input(format!("{}: {e}", opts.model.display())))?;
    // The neck volume's planes: the region the model was baked for (a scene bake's
    // `roi_z` is the full model's neck region), not that of a scene compiled against a
    // pruned model (whose simulated skin may be only a patch).
    let baked_roi = model.scene.as_ref().map(|s| s.roi_z);
    let scene_note = scene::resolve(&mut model, opts.scene.as_deref())?;
    let Some(scene) = model.scene.clone() else {
        return Err(SimError::Input(format!(
            "{}: the model carries no scene and no --scene was given",
            opts.model.display()
        )));
    };
    let duration = opts.duration.unwrap_or(scene.duration);
    let steps = ((duration / opts.dt) - 1e-9).ceil().max(1.0) as usize;

    let options = Options {
        integrator: opts.integrator,
        threads: opts.threads.max(1),
        reduced_modes: opts.reduced_modes,
        reduced_min_nodes: opts.reduced_min_nodes,
        ..Options::default()
    };
    let mut world = World::new(&model, options).map_err(|e| {
        SimError::Input(format!(
            "{}: cannot be simulated: {e}",
            opts.model.display()
        ))
    })?;
    let lbs =
        if opts.lbs {
            Some(compare::Comparison::new(&model, baked_roi).map_err(|e| {
                SimError::Input(format!("{}: LBS weights: {e}", opts.model.display()))
            })?)
        } else {
            None
        };

    let frames_dir = opts.out.join("frames");
    std::fs::create_dir_all(&frames_dir).map_err(|e| {
        SimError::Input(format!(
            "{}: cannot create the output directory: {e}",
            frames_dir.display()
        ))
    })?;
    clear_old_frames(&frames_dir)?;
    let mut mcap = McapRecorder::create(&opts.out.join("trajectory.mcap"))?;
    let ch = open_channels(&mut mcap, &model, lbs.is_some())?;
    let mut rec = Recording {
        mcap,
        ch,
        pvd: PvdIndex::new(&opts.out.join("frames.pvd")),
        boundaries: model.fe_bodies.iter().map(fe_boundary).collect(),
        rest_skin: model.skin.vertices.clone(),
        rest_fe: model
            .fe_bodies
            .iter()
            .flat_map(|f| f.nodes.iter().copied())
            .collect(),
    };
    rec.pvd.write()?;
    rec.bones_once(&model)?;

    let mut summary = Summary::new(opts, &model, &scene, steps, scene_note, &world);
    let mut lbs = lbs;
    let bar = if opts.progress {
        indicatif::ProgressBar::new(steps as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} steps ({per_sec}, eta {eta}) {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let (mut skin, mut fe, mut lbs_x) = (Vec::new(), Vec::new(), Vec::new());
    let start = Instant::now();
    let mut step_s = 0.0;
    let mut joint_error = 0.0;
    let mut inverted = 0;
    let mut step = 0usize;
    // the last step written to each recording: a failed step leaves the state of the step
    // before it, which must not be recorded twice
    let (mut mcap_done, mut vtu_done): (Option<usize>, Option<usize>) = (None, None);
    loop {
        // record the state after `step` steps
        let last = step == steps || !summary.failures.is_empty();
        let mcap_now = (step.is_multiple_of(opts.mcap_every) || last) && mcap_done != Some(step);
        let vtu_now = (step.is_multiple_of(opts.vtu_every) || last) && vtu_done != Some(step);
        let worst = min_scaled_jacobian(&model, &world, step);
        let msj = worst.as_ref().map(|w| w.scaled_jacobian);
        summary.observe_jacobian(worst);
        if mcap_now || vtu_now {
            world.skin_positions(&mut skin);
            fe_positions(&model, &world, &mut fe);
            summary.observe_skin(&skin, &rec.rest_skin);
            let poses: Vec<nape_format::Pose> = (0..model.bodies.len())
                .map(|b| world.body_pose(b))
                .collect();
            let lbs_now = match lbs.as_mut() {
                Some(c) => {
                    c.weights.skin(&poses, &mut lbs_x);
                    if vtu_now {
                        c.measure(&model, &world, world.time(), &skin, &lbs_x, &poses);
                    }
                    Some(lbs_x.as_slice())
                }
                None => None,
            };
            if mcap_now {
                rec.mcap_frame(
                    &model,
                    &world,
                    step,
                    &skin,
                    lbs_now,
                    &fe,
                    msj,
                    joint_error,
                    inverted,
                )?;
                mcap_done = Some(step);
            }
            if vtu_now {
                rec.vtu_frame(&model, &world, step, &skin, lbs_now, &fe)?;
                vtu_done = Some(step);
            }
        }
        if last {
            break;
        }
        let t0 = Instant::now();
        let result = world.step(opts.dt);
        step_s += t0.elapsed().as_secs_f64();
        match result {
            Ok(r) => {
                step += 1;
                joint_error = r.joint_error;
                inverted = r.inverted_elements;
                summary.observe_step(&r);
                if r.inverted_elements > opts.max_inverted {
                    summary.fail(
                        step,
                        r.time,
                        format!("{} FE elements inverted", r.inverted_elements),
                    );
                } else if let Some(g) = r.energy_growth {
                    // A flag, not an error: the runtime leaves the actuators' passive force
                    // out of the potential energy, so it can fire when they relax.
                    summary.warn(
                        step,
                        r.time,
                        format!("energy grew by {g:e} J in a closed system"),
                    );
                }
            }
            Err(e) => {
                summary.fail(step + 1, world.time() + opts.dt, e.to_string());
            }
        }
        bar.set_position(step as u64);
    }
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    summary.finish(step, wall, step_s, rec.pvd.frames().len());
    summary.mcap_messages = rec.mcap.finish()?;
    if let Some(c) = &lbs {
        let report = c.report(&scene.name);
        nape_record::atomic::write_atomic(
            &opts.out.join("lbs.json"),
            &serde_json::to_vec_pretty(&report).map_err(RecordError::from)?,
        )?;
        nape_record::atomic::write_atomic(&opts.out.join("lbs.md"), report.markdown().as_bytes())?;
        summary.lbs = Some(report.headline());
    }
    nape_record::atomic::write_atomic(
        &opts.out.join("summary.json"),
        &serde_json::to_vec_pretty(&summary).map_err(RecordError::from)?,
    )?;
    Ok(summary)
}
