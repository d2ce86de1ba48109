//! `summary.json`.

use serde::Serialize;

use nape_format::{Model, Scene};
use nape_runtime::{Integrator, StepReport, World};

use crate::SimOptions;

/// A runtime failure: the step that failed, the simulated time it would have reached, why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Failure {
    /// 1-based step number.
    pub step: usize,
    /// Simulated time at the end of that step, s.
    pub time: f64,
    /// The runtime's message.
    pub cause: String,
}

/// Model and world sizes.
#[derive(Clone, Debug, Serialize)]
pub struct Counts {
    /// Rigid bodies.
    pub bodies: usize,
    /// Joints.
    pub joints: usize,
    /// FE bodies.
    pub fe_bodies: usize,
    /// FE nodes.
    pub fe_nodes: usize,
    /// FE elements.
    pub fe_elements: usize,
    /// Skin vertices.
    pub skin_vertices: usize,
    /// Skin triangles.
    pub skin_triangles: usize,
    /// Actuators.
    pub actuators: usize,
    /// Velocity unknowns.
    pub dofs: usize,
}

/// What a run did (the contract fields first).
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Steps completed.
    pub steps: usize,
    /// Time step, s.
    pub dt: f64,
    /// Wall time of the run (stepping and recording), s.
    pub wall_s: f64,
    /// `steps / wall_s`.
    pub steps_per_s: f64,
    /// Runtime failures (empty on success).
    pub failures: Vec<Failure>,
    /// Smallest corner scaled Jacobian of any FE element at any step (rest included).
    pub min_scaled_jacobian: Option<f64>,
    /// Where and when the smallest scaled Jacobian occurred.
    pub worst_element: Option<crate::WorstElement>,
    /// The same at rest (step 0): the meshes' own quality, what nape-check reports.
    pub rest_min_scaled_jacobian: Option<f64>,
    /// Largest total energy (kinetic + potential) reported after a step, J.
    pub max_energy_j: f64,
    /// Energy-growth flags of the runtime (at most 20 listed; `warning_count` counts all).
    pub warnings: Vec<Failure>,
    /// Flags raised.
    pub warning_count: usize,
    /// Tool.
    pub tool: String,
    /// Tool version.
    pub tool_version: String,
    /// The model file.
    pub model: String,
    /// The scene's name.
    pub scene: String,
    /// Where the scene came from.
    pub scene_source: String,
    /// Integrator.
    pub integrator: String,
    /// FE pieces reduced to a frame and this many modes each (0: the full FE model).
    pub reduced_modes: usize,
    /// `--reduced-min-nodes` (0: every piece reduced when `reduced_modes` > 0).
    pub reduced_min_nodes: usize,
    /// Steps planned.
    pub steps_planned: usize,
    /// Simulated duration planned, s.
    pub duration_s: f64,
    /// Simulated time reached, s.
    pub time_s: f64,
    /// Wall time inside `World::step`, s.
    pub step_wall_s: f64,
    /// `steps / step_wall_s`.
    pub steps_per_step_s: f64,
    /// Energy after the last step, J.
    pub final_energy_j: f64,
    /// Largest number of inverted elements after a step.
    pub max_inverted_elements: usize,
    /// Largest joint position error before a step, m.
    pub max_joint_error_m: f64,
    /// Largest skin vertex displacement from rest at a recorded frame, m.
    pub max_skin_displacement_m: f64,
    /// Numeric factorizations.
    pub factorizations: usize,
    /// VTU frames written.
    pub vtu_frames: usize,
    /// MCAP messages written.
    pub mcap_messages: u64,
    /// Sizes.
    pub counts: Counts,
    /// The LBS comparison's headline figures (lbs.json has all).
    pub lbs: Option<serde_json::Value>,
    #[serde(skip)]
    steps_observed: usize,
}

impl Summary {
    /// A summary before the first step.
    pub fn new(
        opts: &SimOptions,
        model: &Model,
        scene: &Scene,
        steps: usize,
        scene_source: String,
        world: &World,
    ) -> Self {
        Summary {
            steps: 0,
            dt: opts.dt,
            wall_s: 0.0,
            steps_per_s: 0.0,
            failures: Vec::new(),
            warnings: Vec::new(),
            warning_count: 0,
            min_scaled_jacobian: None,
            rest_min_scaled_jacobian: None,
            worst_element: None,
            max_energy_j: world.energy().total(),
            tool: "nape-sim".into(),
            tool_version: env!("CARGO_PKG_VERSION").into(),
            model: opts.model.display().to_string(),
            scene: scene.name.clone(),
            scene_source,
            integrator: match opts.integrator {
                Integrator::Trapezoidal => "newmark".into(),
                Integrator::BackwardEuler => "backward-euler".into(),
                Integrator::Bdf2 => "bdf2".into(),
            },
            reduced_modes: opts.reduced_modes,
            reduced_min_nodes: opts.reduced_min_nodes,
            steps_planned: steps,
            duration_s: steps as f64 * opts.dt,
            time_s: 0.0,
            step_wall_s: 0.0,
            steps_per_step_s: 0.0,
            final_energy_j: world.energy().total(),
            max_inverted_elements: 0,
            max_joint_error_m: 0.0,
            max_skin_displacement_m: 0.0,
            factorizations: 0,
            vtu_frames: 0,
            mcap_messages: 0,
            counts: Counts {
                bodies: model.bodies.len(),
                joints: model.joints.len(),
                fe_bodies: model.fe_bodies.len(),
                fe_nodes: model.fe_bodies.iter().map(|f| f.nodes.len()).sum(),
                fe_elements: model.fe_bodies.iter().map(|f| f.element_kinds.len()).sum(),
                skin_vertices: model.skin.vertices.len(),
                skin_triangles: model.skin.triangles.len(),
                actuators: model.actuators.len(),
                dofs: world.dofs(),
            },
            lbs: None,
            steps_observed: 0,
        }
    }

    /// Takes a scaled Jacobian minimum into account.
    pub fn observe_jacobian(&mut self, worst: Option<crate::WorstElement>) {
        let m = worst.as_ref().map(|w| w.scaled_jacobian);
        if self.steps_observed == 0 {
            self.rest_min_scaled_jacobian = m;
        }
        self.steps_observed += 1;
        if let Some(w) = worst
            && self
                .min_scaled_jacobian
                .is_none_or(|x| w.scaled_jacobian < x)
        {
            self.min_scaled_jacobian = Some(w.scaled_jacobian);
            self.worst_element = Some(w);
        }
    }

    /// Takes a step's report into account.
    pub fn observe_step(&mut self, r: &StepReport) {
        let e = r.energy.total();
        self.max_energy_j = self.max_energy_j.max(e);
        self.final_energy_j = e;
        self.max_inverted_elements = self.max_inverted_elements.max(r.inverted_elements);
        self.max_joint_error_m = self.max_joint_error_m.max(r.joint_error);
        self.factorizations += r.factorizations;
        self.time_s = r.time;
    }

    /// Takes a recorded skin into account.
    pub fn observe_skin(&mut self, skin: &[[f64; 3]], rest: &[[f64; 3]]) {
        for (x, r) in skin.iter().zip(rest) {
            let d = ((x[0] - r[0]).powi(2) + (x[1] - r[1]).powi(2) + (x[2] - r[2]).powi(2)).sqrt();
            self.max_skin_displacement_m = self.max_skin_displacement_m.max(d);
        }
    }

    /// Records a failure.
    pub fn fail(&mut self, step: usize, time: f64, cause: String) {
        self.failures.push(Failure { step, time, cause });
    }

    /// Records a flag that does not stop the run.
    pub fn warn(&mut self, step: usize, time: f64, cause: String) {
        self.warning_count += 1;
        if self.warnings.len() < 20 {
            self.warnings.push(Failure { step, time, cause });
        }
    }

    /// Closes the figures.
    pub fn finish(&mut self, steps: usize, wall_s: f64, step_s: f64, vtu_frames: usize) {
        self.steps = steps;
        self.wall_s = wall_s;
        self.steps_per_s = if wall_s > 0.0 {
            steps as f64 / wall_s
        } else {
            0.0
        };
        self.step_wall_s = step_s;
        self.steps_per_step_s = if step_s > 0.0 {
            steps as f64 / step_s
        } else {
            0.0
        };
        self.vtu_frames = vtu_frames;
    }
}
