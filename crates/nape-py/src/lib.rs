//! `nape._nape`, the Rust half of the Python package `nape` (docs/embedding.md): a loaded
//! [`Model`] and a stepped [`World`] over `nape-runtime`, state as numpy arrays, runtime
//! errors as Python exceptions carrying the runtime's message.
//!
//! Particle and FE node positions are returned as read-only numpy views of the runtime's
//! own memory (no copy: `&[Vector3<f64>]` is contiguous `f64` triples); skin positions,
//! body poses and activations are computed or gathered, so they are fresh arrays.

use std::path::PathBuf;
use std::time::Instant;

use nape_capi::{NapeCounts, state_digest};
use nape_runtime::{Integrator, Options, RuntimeError};
use numpy::{PyArray1, PyArray2, PyArrayMethods};

// numpy arrays over the world's memory need `unsafe` (`PyArray::borrow_from_array` and the
// reinterpretation of `[Vector3<f64>]` as `[f64]`); the workspace denies it elsewhere.
#[allow(unsafe_code)]
mod view;
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyIndexError, PyKeyError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

create_exception!(nape, NapeError, PyException, "Base class of nape's errors.");
create_exception!(
    nape,
    FormatError,
    NapeError,
    "The bytes or file are not a valid .nape model (docs/baked-format.md)."
);
create_exception!(
    nape,
    ModelError,
    NapeError,
    "The runtime refuses the model: a valid file that cannot be simulated."
);
create_exception!(
    nape,
    StepError,
    NapeError,
    "A step failed (unstable, not finite, unconverged, inverted elements); the world is left at the state before the step."
);

fn runtime_err(e: RuntimeError) -> PyErr {
    let msg = e.to_string();
    match e {
        RuntimeError::Input(_) => PyValueError::new_err(msg),
        RuntimeError::Format(_) | RuntimeError::Unsupported(_) | RuntimeError::Element { .. } => {
            ModelError::new_err(msg)
        }
        _ => StepError::new_err(msg),
    }
}

fn format_err(e: nape_format::FormatError, source: &str) -> PyErr {
    match e {
        nape_format::FormatError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => FormatError::new_err(format!("{source}: {e}")),
    }
}

/// An item of a named group: its index, or its name.
#[derive(FromPyObject)]
enum Item {
    Index(usize),
    Name(String),
}

impl Item {
    fn resolve(&self, names: &[String], what: &str) -> PyResult<usize> {
        match self {
            Item::Index(i) if *i < names.len() => Ok(*i),
            Item::Index(i) => Err(PyIndexError::new_err(format!(
                "{what} {i} does not exist (the model has {})",
                names.len()
            ))),
            Item::Name(n) => names.iter().position(|m| m == n).ok_or_else(|| {
                PyKeyError::new_err(format!("no {what} named {n:?} (the model has {names:?})"))
            }),
        }
    }
}

/// A loaded, validated baked model (immutable). Make worlds of it with [`Model::world`].
#[pyclass(module = "nape", frozen)]
struct Model {
    model: nape_format::Model,
    counts: NapeCounts,
    /// Where it came from, for messages and `repr`.
    source: String,
}

fn names<'a>(it: impl Iterator<Item = &'a String>) -> Vec<String> {
    it.cloned().collect()
}

#[pymethods]
impl Model {
    /// Loads and validates a `.nape` file. Raises OSError when it cannot be read and
    /// nape.FormatError when it is not a valid model (the message names the file).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Model> {
        let source = path.display().to_string();
        let model = nape_format::read_file(&path).map_err(|e| format_err(e, &source))?;
        Ok(Model {
            counts: NapeCounts::of(&model),
            model,
            source,
        })
    }

    /// Loads and validates a model from the bytes of a `.nape` file.
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Model> {
        let source = format!("model bytes ({} bytes)", data.len());
        let model = nape_format::read(data).map_err(|e| format_err(e, &source))?;
        Ok(Model {
            counts: NapeCounts::of(&model),
            model,
            source,
        })
    }

    /// Body names, in index order.
    #[getter]
    fn body_names(&self) -> Vec<String> {
        names(self.model.bodies.iter().map(|b| &b.name))
    }

    /// Joint names, in index order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        names(self.model.joints.iter().map(|j| &j.name))
    }

    /// Actuator names, in index order.
    #[getter]
    fn actuator_names(&self) -> Vec<String> {
        names(self.model.actuators.iter().map(|a| &a.name))
    }

    /// FE body names, in index order.
    #[getter]
    fn fe_body_names(&self) -> Vec<String> {
        names(self.model.fe_bodies.iter().map(|f| &f.name))
    }

    /// Skin vertices (simulated and carried).
    #[getter]
    fn skin_vertex_count(&self) -> usize {
        self.counts.skin_vertices
    }

    /// FE nodes over every FE body.
    #[getter]
    fn fe_node_count(&self) -> usize {
        self.counts.fe_nodes
    }

    /// The name of the scene the model was baked for, or None.
    #[getter]
    fn scene(&self) -> Option<String> {
        self.model.scene.as_ref().map(|s| s.name.clone())
    }

    /// A new world at time 0 in the rest pose. `integrator` is "backward_euler" (the
    /// default), "trapezoidal" or "bdf2"; `reduced_modes` > 0 moves every FE piece as a rigid frame
    /// plus that many vibration modes (docs/runtime.md, "Reduced FE pieces"), only the pieces
    /// of at least `reduced_min_nodes` nodes when that is > 0.
    #[pyo3(signature = (*, integrator = "backward_euler", newton_iterations = 0, threads = 1, fail_on_inversion = false, reduced_modes = 0, reduced_min_nodes = 0))]
    fn world(
        &self,
        integrator: &str,
        newton_iterations: usize,
        threads: usize,
        fail_on_inversion: bool,
        reduced_modes: usize,
        reduced_min_nodes: usize,
    ) -> PyResult<World> {
        let integrator = match integrator {
            "backward_euler" => Integrator::BackwardEuler,
            "trapezoidal" => Integrator::Trapezoidal,
            "bdf2" => Integrator::Bdf2,
            other => {
                return Err(PyValueError::new_err(format!(
                    "integrator {other:?}: expected \"backward_euler\", \"trapezoidal\" or \"bdf2\""
                )));
            }
        };
        if threads == 0 {
            return Err(PyValueError::new_err("threads must be at least 1"));
        }
        let options = Options {
            integrator,
            newton_iterations,
            threads,
            fail_on_inversion,
            reduced_modes,
            reduced_min_nodes,
            ..Options::default()
        };
        let world = nape_runtime::World::new(&self.model, options).map_err(runtime_err)?;
        Ok(World {
            world,
            counts: self.counts,
            joints: self.joint_names(),
            actuators: self.actuator_names(),
            skin: Vec::new(),
        })
    }

    fn __repr__(&self) -> String {
        let c = &self.counts;
        format!(
            "nape.Model({:?}: {} bodies, {} joints, {} actuators, {} FE bodies with {} nodes, \
             {} skin vertices, scene {})",
            self.source,
            c.bodies,
            c.joints,
            c.actuators,
            c.fe_bodies,
            c.fe_nodes,
            c.skin_vertices,
            self.scene().map_or("None".into(), |n| format!("{n:?}"))
        )
    }
}

/// A simulated world: one model's state, advanced by `step(dt)`. Not for concurrent use
/// from several threads (the methods hold the GIL).
#[pyclass(module = "nape")]
struct World {
    world: nape_runtime::World,
    counts: NapeCounts,
    joints: Vec<String>,
    actuators: Vec<String>,
    /// Scratch for the skin positions.
    skin: Vec<[f64; 3]>,
}

#[pymethods]
impl World {
    /// Advances the world by `dt` seconds and returns what the step did (a dict: time,
    /// solves, factorizations, active_limits, inverted_elements, kinetic, potential,
    /// energy_growth, assemble_seconds, factor_seconds, solve_seconds, and step_seconds:
    /// the wall time of the runtime's step inside this call). Raises
    /// nape.StepError when the step fails (the world stays at the state before it) and
    /// ValueError for a bad `dt`.
    fn step<'py>(&mut self, py: Python<'py>, dt: f64) -> PyResult<Bound<'py, PyDict>> {
        let start = Instant::now();
        let r = self.world.step(dt).map_err(runtime_err)?;
        let step_seconds = start.elapsed().as_secs_f64();
        let d = PyDict::new(py);
        d.set_item("time", r.time)?;
        d.set_item("solves", r.solves)?;
        d.set_item("factorizations", r.factorizations)?;
        d.set_item("active_limits", r.active_limits)?;
        d.set_item("inverted_elements", r.inverted_elements)?;
        d.set_item("kinetic", r.energy.kinetic)?;
        d.set_item("potential", r.energy.potential)?;
        d.set_item("energy_growth", r.energy_growth)?;
        d.set_item("assemble_seconds", r.assemble_seconds)?;
        d.set_item("factor_seconds", r.factor_seconds)?;
        d.set_item("solve_seconds", r.solve_seconds)?;
        d.set_item("step_seconds", step_seconds)?;
        Ok(d)
    }

    /// Simulated time, s.
    #[getter]
    fn time(&self) -> f64 {
        self.world.time()
    }

    /// Rigid bodies.
    #[getter]
    fn body_count(&self) -> usize {
        self.counts.bodies
    }

    /// Unknowns of the step's linear system (particle, body, reduced frame and mode
    /// velocities; constraint rows not counted).
    #[getter]
    fn dofs(&self) -> usize {
        self.world.dofs()
    }

    /// FE bodies.
    #[getter]
    fn fe_body_count(&self) -> usize {
        self.counts.fe_bodies
    }

    /// Prescribes joint `joint`'s values (index or name; three angles, rad; a revolute
    /// joint uses the first), overriding the scene's track until `clear_joint_values`.
    fn set_joint_values(&mut self, joint: Item, values: [f64; 3]) -> PyResult<()> {
        let j = joint.resolve(&self.joints, "joint")?;
        self.world.set_joint_values(j, values).map_err(runtime_err)
    }

    /// Returns joint `joint` to its scene track (or to zero without one).
    fn clear_joint_values(&mut self, joint: Item) -> PyResult<()> {
        let j = joint.resolve(&self.joints, "joint")?;
        self.world.clear_joint_values(j).map_err(runtime_err)
    }

    /// Applies a constant external force (N, world frame; three numbers) to particle
    /// `particle` (FE nodes first, then simulated skin vertices) at every step until it is
    /// replaced or `clear_external_forces` is called.
    fn set_particle_force(&mut self, particle: usize, force: [f64; 3]) -> PyResult<()> {
        self.world
            .set_particle_force(particle, force)
            .map_err(runtime_err)
    }

    /// Removes every external force.
    fn clear_external_forces(&mut self) {
        self.world.clear_external_forces();
    }

    /// Joint `joint`'s current angles (X-Y'-Z'' Euler angles; revolute: the angle, 0, 0),
    /// rad.
    fn joint_angles(&self, joint: Item) -> PyResult<[f64; 3]> {
        let j = joint.resolve(&self.joints, "joint")?;
        Ok(self.world.joint_angles(j))
    }

    /// Sets actuator `actuator`'s activation (index or name; 0 to 1), overriding the
    /// scene's track.
    fn set_activation(&mut self, actuator: Item, activation: f64) -> PyResult<()> {
        let a = actuator.resolve(&self.actuators, "actuator")?;
        self.world
            .set_activation(a, activation)
            .map_err(runtime_err)
    }

    /// The current activations, one per actuator (a new array).
    fn activations<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.world.activations())
    }

    /// Every particle position (FE nodes, then simulated skin vertices), m: a read-only
    /// `(n, 3)` view of the world's memory (no copy) that follows the steps.
    fn particle_positions<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let w = slf.borrow();
        view::points(slf.as_any(), w.world.particle_positions())
    }

    /// The node positions of FE body `fe_body` (index), m: a read-only `(n, 3)` view of
    /// the world's memory (no copy) that follows the steps.
    fn fe_nodes<'py>(
        slf: &Bound<'py, Self>,
        fe_body: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let w = slf.borrow();
        if fe_body >= w.counts.fe_bodies {
            return Err(PyIndexError::new_err(format!(
                "FE body {fe_body} does not exist (the model has {})",
                w.counts.fe_bodies
            )));
        }
        view::points(slf.as_any(), w.world.fe_nodes(fe_body))
    }

    /// Every skin vertex position (simulated and carried), m: a new `(n, 3)` array.
    fn skin_positions<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.world.skin_positions(&mut self.skin);
        PyArray1::from_slice(py, self.skin.as_flattened()).reshape([self.skin.len(), 3])
    }

    /// Every body's frame pose in the world: a new `(bodies, 7)` array of translation
    /// `x y z` (m) and unit quaternion `w x y z`.
    fn body_poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let mut v = Vec::with_capacity(7 * self.counts.bodies);
        for b in 0..self.counts.bodies {
            let p = self.world.body_pose(b);
            v.extend_from_slice(&p.translation);
            v.extend_from_slice(&p.rotation);
        }
        PyArray1::from_vec(py, v).reshape([self.counts.bodies, 7])
    }

    /// Kinetic and potential energy at the last evaluation, J: `(kinetic, potential)`.
    fn energy(&self) -> (f64, f64) {
        let e = self.world.energy();
        (e.kinetic, e.potential)
    }

    /// The state digest, computed in Rust (docs/embedding.md; `nape.python_state_digest`
    /// computes the same in Python).
    fn state_digest(&self) -> u64 {
        state_digest(&self.world, &self.counts)
    }

    fn __repr__(&self) -> String {
        format!(
            "nape.World(t = {} s, {} particles, {} bodies)",
            self.world.time(),
            self.world.particle_count(),
            self.counts.bodies
        )
    }
}

/// The Rust extension of the `nape` package.
#[pymodule]
fn _nape(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<Model>()?;
    m.add_class::<World>()?;
    m.add("NapeError", py.get_type::<NapeError>())?;
    m.add("FormatError", py.get_type::<FormatError>())?;
    m.add("ModelError", py.get_type::<ModelError>())?;
    m.add("StepError", py.get_type::<StepError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
