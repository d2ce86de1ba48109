//! The stepper: a baked [`nape_format::Model`] turned into a simulated world.
//!
//! # Unknowns
//! Velocities only; positions follow from them. Every FE node and every simulated skin vertex
//! is a *particle* with 3 velocity unknowns (world frame); every dynamic rigid body has 6:
//! the velocity of its centre of mass in the world frame and its angular velocity in its
//! body frame, so that its mass matrix `diag(m I, I_body)` is constant. Static bodies never
//! move; kinematic bodies are posed through the joint tree (parent → child) from the
//! prescribed joint values (the scene's tracks or [`World::set_joint_values`]).
//!
//! # Integrator
//! With `θ = 1/2` (trapezoidal: Newmark γ = 1/2, β = 1/4, the paper) or `θ = 1` (backward
//! Euler): `M (v₁ − v₀) = h [(1 − θ) f(x₀, v₀) + θ f(x₁, v₁)] + Gᵀ λ` and
//! `x₁ = x₀ ⊕ h [(1 − θ) v₀ + θ v₁]` (rigid rotations by the exponential map in the body
//! frame). The gyroscopic torque `−ω × I ω` is evaluated at `ω_θ = (1 − θ) ω₀ + θ ω₁`
//! (the implicit midpoint for θ = 1/2, which conserves both the energy and the angular
//! momentum of a free body). BDF2 ([`Integrator::Bdf2`]) is the backward Euler step of
//! `⅔ h` from a shifted start (`bdf2.rs`). Each Newton iteration solves
//! `[A Gᵀ; G −εI] [Δv; μ] = [R; b − G v]` with `A = M + hθ C + (hθ)² K` (C and K the
//! damping and stiffness matrices, symmetrised: warped FE stiffness, line tangents with the
//! geometric term of compressed lines and negative slopes dropped), assembled into a pattern
//! found once; zero extra iterations is the paper's one linearized solve per step. The first
//! linearization is at the start-of-step state (forces, stiffness and damping at `x₀, v₀`,
//! plus the term `−hθ K h v₀` that moves it to the consistent point, as in Baraff & Witkin
//! 1998); later iterations linearize at the iterate. (Linearizing first at the predicted
//! `x₀ + h v₀` made trapezoidal ringing of stiff FE bodies grow into a blow-up: measured
//! on the swung-box test.)
//!
//! # Constraints
//! Joints touching a dynamic body are bilateral rows (ball: 3, the coincident joint-frame
//! origins; revolute: 5, plus the axis kept perpendicular to the child frame's two
//! perpendiculars), at the velocity level with Baumgarte stabilisation:
//! `G v₁ = −ζ C(x₀) / h` (ζ = [`Options::stabilization`]), so a position error decays by
//! `1 − ζ` per step and drift stays bounded. Joint limits of those joints are unilateral
//! rows on the Euler-angle rates (the format's X-Y′-Z″ angles; revolute: the angle),
//! handled by a small active set per step (see [`Options::max_limit_passes`]). Limits of
//! kinematic joints clamp the prescribed values.
//!
//! # Failure
//! A step that produces NaN, a speed above [`Options::max_speed`], an unconverged Newton or
//! linear solve, or (optionally) inverted elements returns an error and leaves the world at
//! the state before the step; energy growth of a closed system (no moving kinematic body, no
//! activation) beyond a tolerance is flagged in the [`StepReport`].

#![allow(clippy::needless_range_loop)] // index loops over coupled arrays read best here

use std::time::Instant;

use nalgebra::{
    Isometry3, Matrix3, Matrix3x6, Matrix6, Point3, Translation3, UnitQuaternion, Vector3,
};
use nape_format::{Anchor, BindingKind, JointKind, Model, Motion};
#[cfg(feature = "fem")]
use nape_linalg::Adder;
use nape_linalg::{Assembly, Ldlt, LinalgError, gmres};

use crate::fem::{self, Element, ElementEval, Rayleigh};
use crate::hill::PeckMuscle;
use crate::math::{
    euler_xyz, euler_xyz_angles, euler_xyz_rate_matrix, exp_map, log_map, perpendiculars, quat,
    skew, wxyz,
};
use crate::spring::{self, Spring};

#[cfg(feature = "fem")]
mod reduced;

mod bdf2;

/// Why a model could not be loaded or a step failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RuntimeError {
    /// The model breaks the format's rules.
    #[error("invalid model: {0}")]
    Format(String),
    /// The model is structurally valid but cannot be simulated.
    #[error("model cannot be simulated: {0}")]
    Unsupported(String),
    /// An FE element's rest shape or material is unusable.
    #[error("FE body {fe_body} element {element}: {source}")]
    Element {
        /// FE body index.
        fe_body: usize,
        /// Element index within the body.
        element: usize,
        /// What is wrong.
        source: fem::FemError,
    },
    /// An input is out of range (index, NaN, time step).
    #[error("bad input: {0}")]
    Input(String),
    /// The linear solver failed.
    #[error("linear solve failed: {0}")]
    Linear(#[from] LinalgError),
    /// The iterative linear solve did not reach its tolerance even after refactorizing.
    #[error("linear solve did not converge (relative residual {residual:e})")]
    LinearNotConverged {
        /// The relative residual reached.
        residual: f64,
    },
    /// Newton iterations did not converge.
    #[error("Newton iterations did not converge in {iterations} (last update {update:e} m)")]
    NewtonNotConverged {
        /// Iterations made.
        iterations: usize,
        /// Largest position update of the last iteration, m.
        update: f64,
    },
    /// The state became NaN or infinite.
    #[error("state is not finite after the step")]
    NonFinite,
    /// A speed above the limit: the simulation is blowing up.
    #[error("speed {speed:e} m/s exceeds the limit {limit:e} m/s: the step is unstable")]
    Exploded {
        /// The largest speed found.
        speed: f64,
        /// The limit ([`Options::max_speed`]).
        limit: f64,
    },
    /// Elements inverted and [`Options::fail_on_inversion`] is set.
    #[error("{count} FE elements inverted")]
    InvertedElements {
        /// How many.
        count: usize,
    },
}

/// The time integrator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Newmark γ = 1/2, β = 1/4 (trapezoidal; the paper): second order, no numerical
    /// damping, rings on stiff nonlinear systems.
    Trapezoidal,
    /// Backward Euler: first order, numerically dissipative, robust.
    BackwardEuler,
    /// BDF2, the second-order backward differentiation formula: damps the unresolved
    /// high frequencies as backward Euler does (L-stable) with second-order accuracy on the
    /// resolved motion. Run as a backward Euler step of ⅔ h from a shifted start; the first
    /// step, a change of step length and a state set from outside take a backward Euler step.
    Bdf2,
}

impl Integrator {
    fn theta(self) -> f64 {
        match self {
            Integrator::Trapezoidal => 0.5,
            Integrator::BackwardEuler | Integrator::Bdf2 => 1.0,
        }
    }
}

/// How the KKT system of each Newton iteration is solved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LinearSolver {
    /// A fresh numeric `L D Lᵀ` every solve (symbolic part reused).
    Direct,
    /// The factorization is kept and used as the preconditioner of GMRES; it is refreshed
    /// every `refactor_every` steps, and whenever GMRES needs more than `max_iterations`.
    StaleFactor {
        /// Steps between refactorizations (1: every step).
        refactor_every: usize,
        /// GMRES iteration budget before the factorization is refreshed.
        max_iterations: usize,
        /// Relative residual at which GMRES stops.
        tolerance: f64,
    },
}

/// Stepping options. The default integrator is backward Euler: trapezoidal (the paper's)
/// rings on the baked models' stiff, tiny-mass FE nodes and blew up after about 20 steps at
/// 1/60 s on both the phantom and the BodyParts3D neck (docs/runtime.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// The integrator.
    pub integrator: Integrator,
    /// Extra Newton iterations after the first linearized solve (0: the paper's one
    /// linearized solve per step).
    pub newton_iterations: usize,
    /// Newton stops when the largest position update `hθ |Δv|` is below this, m.
    pub newton_tolerance: f64,
    /// Whether running out of Newton iterations is an error (else the last iterate is kept).
    pub fail_on_newton: bool,
    /// The linear solver strategy.
    pub linear_solver: LinearSolver,
    /// Baumgarte factor ζ of the joint rows (0: velocity level only, 1: full correction).
    pub stabilization: f64,
    /// Gravity, m/s²; `None` takes the scene's (zero without a scene).
    pub gravity: Option<[f64; 3]>,
    /// Speed above which a step is reported as exploding, m/s.
    pub max_speed: f64,
    /// Whether an inverted FE element fails the step (else it is counted in the report).
    pub fail_on_inversion: bool,
    /// Active-set passes for joint limits per Newton iteration.
    pub max_limit_passes: usize,
    /// With [`LinearSolver::StaleFactor`]: precondition with the old factor rotated by each
    /// node's rotation since it was computed (`Q F⁻¹ Qᵀ`), instead of the old factor as is.
    /// Off by default: on the BodyParts3D neck neither variant converges in 30 GMRES
    /// iterations with a one-step-old factor (docs/runtime.md).
    pub warp_stale_factor: bool,
    /// Threads (1: sequential). With 2 or more, the FE evaluation and assembly run on two
    /// threads (models with at least 256 elements) and the factorization on `threads`.
    pub threads: usize,
    /// Project the dynamic bodies back onto the joint constraints after every step (a small
    /// dense solve in the mass metric).
    pub post_stabilization: bool,
    /// Evaluate forces and energy at the end of every step (about a quarter of a step's
    /// cost on the baked necks). Off (the default): the energy at the end of a step is
    /// taken from the next step's first evaluation, which is at that state, so the energy
    /// check of a step is reported by the next one ([`StepReport::energy_growth`]), and
    /// [`World::energy`] and the line forces are those of the start of the last step.
    /// Trapezoidal needs the forces at the start of each step either way.
    pub end_of_step_evaluation: bool,
    /// Reduce every connected FE piece to a floating rigid frame plus its this many lowest
    /// vibration modes (0, the default: the full corotated FE model). The piece's elements
    /// are then not evaluated: each mode is an oscillator of the piece's linear stiffness in
    /// its frame, and springs and anchors on its nodes act on the frame and the modes
    /// (docs/runtime.md, "Reduced FE pieces"). A piece has at most `3 n − 6` modes.
    pub reduced_modes: usize,
    /// With [`Options::reduced_modes`], only pieces of at least this many nodes are reduced;
    /// smaller ones stay full FE (0, the default: every piece).
    pub reduced_min_nodes: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            integrator: Integrator::BackwardEuler,
            newton_iterations: 0,
            newton_tolerance: 1e-7,
            fail_on_newton: false,
            linear_solver: LinearSolver::Direct,
            stabilization: 0.2,
            gravity: None,
            max_speed: 100.0,
            fail_on_inversion: false,
            max_limit_passes: 4,
            threads: 1,
            warp_stale_factor: false,
            post_stabilization: true,
            end_of_step_evaluation: false,
            reduced_modes: 0,
            reduced_min_nodes: 0,
        }
    }
}

/// Kinetic and potential energy, J.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energy {
    /// `½ vᵀ M v`.
    pub kinetic: f64,
    /// Springs, FE strain energy, actuators' passive elastic energy and gravity (the active
    /// and damping parts of actuators are not conservative and are left out).
    pub potential: f64,
}

impl Energy {
    /// Kinetic plus potential.
    pub fn total(&self) -> f64 {
        self.kinetic + self.potential
    }
}

/// What a step did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepReport {
    /// Simulated time after the step, s.
    pub time: f64,
    /// Linearized solves made (1 + Newton iterations).
    pub solves: usize,
    /// Largest position update of the last Newton iteration, m.
    pub newton_update: f64,
    /// GMRES iterations over the step.
    pub linear_iterations: usize,
    /// Largest relative residual `|b − A x| / |b|` of the step's linear solves.
    pub linear_residual: f64,
    /// Numeric factorizations over the step.
    pub factorizations: usize,
    /// Joint-limit rows active at the end of the step.
    pub active_limits: usize,
    /// Largest joint position error before the step, m.
    pub joint_error: f64,
    /// FE elements inverted (det F ≤ 0) at the last evaluation.
    pub inverted_elements: usize,
    /// Energy at the end of the step (when evaluated, else at the last evaluation).
    pub energy: Energy,
    /// For a closed system: the energy gained over the step beyond the tolerance, J
    /// (`None`: no growth, or not a closed system). Without
    /// [`Options::end_of_step_evaluation`] this is the previous step's.
    pub energy_growth: Option<f64>,
    /// Seconds spent evaluating forces and assembling.
    pub assemble_seconds: f64,
    /// Seconds spent in numeric factorizations.
    pub factor_seconds: f64,
    /// Seconds spent in the linear solves (GMRES and triangular solves).
    pub solve_seconds: f64,
}

#[derive(Clone, Copy, Debug)]
enum Point {
    Fixed(Vector3<f64>),
    /// A point of a rigid body, relative to its centre of mass, body frame.
    Body {
        body: usize,
        r: Vector3<f64>,
    },
    Particles {
        n: usize,
        idx: [u32; fem::MAX_NODES],
        w: [f64; fem::MAX_NODES],
    },
    /// A point of a reduced FE piece (an index into `World::embedded`).
    #[cfg(feature = "fem")]
    Reduced(usize),
}

#[derive(Clone, Debug)]
struct Rigid {
    motion: Motion,
    mass: f64,
    inertia: Matrix3<f64>,
    com_local: Vector3<f64>,
    pos: Vector3<f64>,
    rot: UnitQuaternion<f64>,
    v: Vector3<f64>,
    w: Vector3<f64>,
    dof: Option<usize>,
}

impl Rigid {
    fn point(&self, r: &Vector3<f64>) -> Vector3<f64> {
        self.pos + self.rot * r
    }
    fn point_velocity(&self, r: &Vector3<f64>) -> Vector3<f64> {
        self.v + self.rot * self.w.cross(r)
    }
    fn origin_pose(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(self.pos - self.rot * self.com_local),
            self.rot,
        )
    }
    fn set_origin_pose(&mut self, pose: &Isometry3<f64>) {
        self.rot = pose.rotation;
        self.pos = pose.translation.vector + pose.rotation * self.com_local;
    }
}

#[derive(Clone, Debug)]
#[cfg_attr(not(feature = "fem"), allow(dead_code))]
struct FeElem {
    element: Element,
    /// Its nodes' particles.
    nodes: [u32; fem::MAX_NODES],
    /// Their first unknowns (`3 p` unless some FE pieces are reduced).
    dofs: [u32; fem::MAX_NODES],
    rayleigh: Rayleigh,
}

#[derive(Clone, Copy, Debug)]
struct Line {
    a: usize,
    b: usize,
}

#[derive(Clone, Copy, Debug)]
struct Term {
    dof: usize,
    cols: usize,
    j: Matrix3x6<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum LimitState {
    Inactive,
    Lower,
    Upper,
}

/// One constraint row: up to two bodies, 6 coefficients each (linear world, angular body).
#[derive(Clone, Debug)]
struct Row {
    /// (body, dof base) of the dynamic sides.
    sides: [Option<(usize, usize)>; 2],
    /// Value slots of the 6 columns of each side, and of the diagonal.
    slots: [[usize; 6]; 2],
    diag: usize,
    g: [[f64; 6]; 2],
    rhs: f64,
    active: bool,
}

#[derive(Clone, Debug)]
struct Limit {
    joint: usize,
    dof: usize,
    row: usize,
    state: LimitState,
    angle: f64,
    target_low: f64,
    target_high: f64,
}

#[derive(Clone, Debug)]
struct JointData {
    kind: JointKind,
    parent: usize,
    child: usize,
    parent_frame: Isometry3<f64>,
    child_frame: Isometry3<f64>,
    limits: [[f64; 2]; 3],
    /// First bilateral row, if the joint touches a dynamic body.
    first_row: Option<usize>,
}

/// A joint track's keyframe times and values.
type JointKeys = (Vec<f64>, Vec<[f64; 3]>);

/// A simulated world built from a baked model.
pub struct World {
    options: Options,
    gravity: Vector3<f64>,
    time: f64,
    // particles
    x: Vec<Vector3<f64>>,
    v: Vec<Vector3<f64>>,
    mass: Vec<f64>,
    /// Rayleigh mass-proportional damping of each particle's FE body (0 for skin), 1/s.
    alpha: Vec<f64>,
    x0: Vec<Vector3<f64>>,
    v0: Vec<Vector3<f64>>,
    fe_node_offsets: Vec<usize>,
    elements: Vec<FeElem>,
    // bodies
    bodies: Vec<Rigid>,
    bodies0: Vec<Rigid>,
    joints: Vec<JointData>,
    /// Joints driving kinematic children, in tree order.
    drive_order: Vec<usize>,
    joint_override: Vec<Option<[f64; 3]>>,
    joint_tracks: Vec<Option<JointKeys>>,
    // lines
    points: Vec<Point>,
    springs: Vec<(Line, Spring)>,
    /// Per spring, whether a reduced piece's modes carry it (a tie inside the piece): its
    /// tension is read out, its force is the piece's modal stiffness.
    absorbed: Vec<bool>,
    spring_tension: Vec<f64>,
    actuators: Vec<(Line, PeckMuscle)>,
    actuator_tension: Vec<f64>,
    activation: Vec<f64>,
    activation_override: Vec<Option<f64>>,
    activation_tracks: Vec<Option<(Vec<f64>, Vec<f64>)>>,
    skin_points: Vec<usize>,
    /// External forces set by the caller: (first unknown of a particle or a dynamic body's
    /// centre of mass, force in N, world frame).
    external: Vec<(usize, Vector3<f64>)>,
    // system
    ndof: usize,
    rows: Vec<Row>,
    limits: Vec<Limit>,
    asm: Option<Assembly>,
    ldlt: Option<Ldlt>,
    steps_since_factor: usize,
    force: Vec<f64>,
    force0: Vec<f64>,
    force0_valid: bool,
    /// Without end-of-step evaluations: the energy at the start of the last step and
    /// whether that step was closed.
    last_energy: Option<(Energy, bool)>,
    kd: Vec<f64>,
    energy: Energy,
    inverted: usize,
    #[cfg_attr(not(feature = "fem"), allow(dead_code))]
    eval_scratch: ElementEval,
    terms: Vec<Term>,
    free_components: Vec<FreeComponent>,
    /// Where each FE element's adds start in the assembly sequence (and where they end).
    #[cfg(feature = "fem")]
    fe_positions: Vec<usize>,
    /// The second thread's FE buffers.
    #[cfg(feature = "fem")]
    fe_threads: Option<FeThread>,
    /// Rotation of each particle's neighbourhood now (FE nodes: the polar rotations of
    /// their elements averaged; skin particles: their carrier's), for the warped stale
    /// factor.
    node_rot: Vec<Matrix3<f64>>,
    /// `node_rot` and the dynamic bodies' rotations when the factor was computed.
    node_rot_factor: Vec<Matrix3<f64>>,
    body_rot_factor: Vec<Matrix3<f64>>,
    /// Per simulated skin particle, whose rotation it takes: a particle or a body.
    skin_carrier: Vec<(usize, Carrier)>,
    /// The model's bodies (the first of `bodies`; the reduced pieces' frames follow).
    model_bodies: usize,
    /// The particles with unknowns of their own, in the order of their unknowns (all but the
    /// nodes of reduced FE pieces).
    free: Vec<usize>,
    /// Per particle, its first unknown (`usize::MAX` for a node of a reduced piece).
    dof_of: Vec<usize>,
    /// Reduced FE pieces ([`Options::reduced_modes`]).
    #[cfg(feature = "fem")]
    pieces: Vec<reduced::Piece>,
    /// Points embedded in reduced pieces.
    #[cfg(feature = "fem")]
    embedded: Vec<reduced::EmbeddedPoint>,
    /// Per particle, its reduced piece and index there (empty without reduction).
    reduced_owner: Vec<Option<(usize, usize)>>,
    /// External forces on nodes of reduced pieces: (particle, its point, force).
    external_nodes: Vec<(usize, usize, Vector3<f64>)>,
    /// Per joint, the force its bilateral rows exerted on the child over the last step
    /// (world frame, N; zero before the first step).
    joint_reaction: Vec<Vector3<f64>>,
    /// [`Integrator::Bdf2`]: the state one step back (none until a step completed, or after
    /// the state was set from outside).
    history: Option<bdf2::History>,
    /// [`Integrator::Bdf2`]: the unshifted state at the start of the step under way.
    step_start: Option<bdf2::History>,
    /// [`Integrator::Bdf2`]: the buffers of the history a step replaced, reused.
    spare: Option<bdf2::History>,
}

#[derive(Clone, Copy, Debug)]
#[cfg_attr(not(feature = "fem"), allow(dead_code))]
enum Carrier {
    Particle(usize),
    Body(usize),
    None,
}

/// The stale factor warped by the rotations since it was computed:
/// `P⁻¹ = Q F⁻¹ Qᵀ`, `Q = diag(R_now R_factorᵀ)` per particle and per body's linear block.
struct Warped<'a> {
    ldlt: &'a mut Ldlt,
    q: &'a [Matrix3<f64>],
    body_q: &'a [(usize, Matrix3<f64>)],
    tmp: Vec<f64>,
}

impl Warped<'_> {
    fn rotate(&self, v: &mut [f64], transpose: bool) {
        let apply = |v: &mut [f64], d: usize, q: &Matrix3<f64>| {
            let x = Vector3::new(v[d], v[d + 1], v[d + 2]);
            let y = if transpose { q.transpose() * x } else { q * x };
            v[d..d + 3].copy_from_slice(y.as_slice());
        };
        for (p, q) in self.q.iter().enumerate() {
            apply(v, 3 * p, q);
        }
        for (d, q) in self.body_q {
            apply(v, *d, q);
        }
    }
}

impl nape_linalg::Preconditioner for Warped<'_> {
    fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        let mut t = std::mem::take(&mut self.tmp);
        t.clear();
        t.extend_from_slice(r);
        self.rotate(&mut t, true);
        self.ldlt.solve_in_place(&mut t);
        self.rotate(&mut t, false);
        z.copy_from_slice(&t);
        self.tmp = t;
    }
}

/// A connected piece of an FE body that no spring, actuator or skin binding touches: it
/// moves under gravity and damping alone (a meshing or binding defect, usually).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreeComponent {
    /// FE body index.
    pub fe_body: usize,
    /// Nodes in the piece.
    pub nodes: usize,
    /// Its mass, kg.
    pub mass: f64,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("time", &self.time)
            .field("particles", &self.x.len())
            .field("bodies", &self.bodies.len())
            .field("dofs", &self.ndof)
            .field("constraint_rows", &self.rows.len())
            .finish()
    }
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn iso(p: &nape_format::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(v3(p.translation)), quat(p.rotation))
}

fn interpolate<T: Copy>(times: &[f64], values: &[T], t: f64, lerp: impl Fn(T, T, f64) -> T) -> T {
    if t <= times[0] {
        return values[0];
    }
    let last = times.len() - 1;
    if t >= times[last] {
        return values[last];
    }
    let k = times.partition_point(|&tk| tk <= t);
    let (t0, t1) = (times[k - 1], times[k]);
    lerp(values[k - 1], values[k], (t - t0) / (t1 - t0))
}

impl World {
    /// Builds the world at time 0 in the rest pose (kinematic bodies posed from the joint
    /// values at t = 0) with the given options.
    pub fn new(model: &Model, options: Options) -> Result<World, RuntimeError> {
        model
            .validate()
            .map_err(|e| RuntimeError::Format(e.to_string()))?;
        let unsupported = |s: String| Err(RuntimeError::Unsupported(s));
        #[cfg(not(feature = "fem"))]
        if !model.fe_bodies.is_empty() {
            return unsupported("the model has FE bodies: build nape-runtime with `fem`".into());
        }
        #[cfg(not(feature = "actuators"))]
        if !model.actuators.is_empty() {
            return unsupported(
                "the model has actuators: build nape-runtime with `actuators`".into(),
            );
        }
        #[cfg(not(feature = "skin"))]
        if model
            .skin
            .bindings
            .iter()
            .any(|b| b.kind != BindingKind::Static)
        {
            return unsupported(
                "the model has simulated skin vertices: build nape-runtime with `skin`".into(),
            );
        }

        // Particles: FE nodes, then simulated skin vertices.
        let mut x = Vec::new();
        let mut mass = Vec::new();
        let mut fe_node_offsets = Vec::new();
        let mut alpha = Vec::new();
        for (f, fe) in model.fe_bodies.iter().enumerate() {
            fe_node_offsets.push(x.len());
            for (i, (p, &m)) in fe.nodes.iter().zip(&fe.node_masses).enumerate() {
                alpha.push(fe.material.rayleigh_alpha);
                if m.is_nan() || m <= 0.0 {
                    return unsupported(format!(
                        "FE body {f} node {i} has mass {m} (must be positive)"
                    ));
                }
                x.push(v3(*p));
                mass.push(m);
            }
        }
        let mut elements = Vec::new();
        for (f, fe) in model.fe_bodies.iter().enumerate() {
            let material = fem::Material {
                youngs_modulus: fe.material.youngs_modulus,
                poisson_ratio: fe.material.poisson_ratio,
                density: fe.material.density,
            };
            let rayleigh = Rayleigh {
                alpha: fe.material.rayleigh_alpha,
                beta: fe.material.rayleigh_beta,
            };
            let offsets = fe.connectivity_offsets();
            for (e, kind) in fe.element_kinds.iter().enumerate() {
                let conn = &fe.connectivity[offsets[e]..offsets[e + 1]];
                let rest: Vec<Point3<f64>> = conn
                    .iter()
                    .map(|&i| Point3::from(v3(fe.nodes[i as usize])))
                    .collect();
                let kind = fem::ElementKind::from_vtk_type(kind.tag())
                    .ok_or_else(|| RuntimeError::Unsupported(format!("element kind {kind:?}")))?;
                let element = Element::new(kind, &rest, &material).map_err(|source| {
                    RuntimeError::Element {
                        fe_body: f,
                        element: e,
                        source,
                    }
                })?;
                let mut nodes = [0u32; fem::MAX_NODES];
                for (k, &i) in conn.iter().enumerate() {
                    nodes[k] = (fe_node_offsets[f] + i as usize) as u32;
                }
                let mut sorted = conn.to_vec();
                sorted.sort_unstable();
                sorted.dedup();
                if sorted.len() != conn.len() {
                    return unsupported(format!("FE body {f} element {e} repeats a node"));
                }
                elements.push(FeElem {
                    element,
                    nodes,
                    dofs: nodes.map(|p| 3 * p),
                    rayleigh,
                });
            }
        }
        fe_node_offsets.push(x.len());
        let skin = &model.skin;
        let mut skin_particle = vec![None; skin.vertices.len()];
        for (i, b) in skin.bindings.iter().enumerate() {
            if b.kind != BindingKind::Static {
                let m = skin.vertex_masses[i];
                if m.is_nan() || m <= 0.0 {
                    return unsupported(format!("simulated skin vertex {i} has mass {m}"));
                }
                skin_particle[i] = Some(x.len());
                x.push(v3(skin.vertices[i]));
                mass.push(m);
                alpha.push(0.0);
            }
        }
        let np = x.len();

        // Rigid bodies.
        let mut ndof = 3 * np;
        let mut bodies = Vec::new();
        for (b, body) in model.bodies.iter().enumerate() {
            let [xx, yy, zz, xy, xz, yz] = body.inertia;
            let inertia = Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
            let dof = if body.motion == Motion::Dynamic {
                if body.mass.is_nan() || body.mass <= 0.0 {
                    return unsupported(format!("dynamic body {b} has mass {}", body.mass));
                }
                if inertia.cholesky().is_none() {
                    return unsupported(format!("dynamic body {b}: inertia not positive definite"));
                }
                let d = ndof;
                ndof += 6;
                Some(d)
            } else {
                None
            };
            let com_local = v3(body.com);
            let mut rigid = Rigid {
                motion: body.motion,
                mass: body.mass,
                inertia,
                com_local,
                pos: Vector3::zeros(),
                rot: UnitQuaternion::identity(),
                v: Vector3::zeros(),
                w: Vector3::zeros(),
                dof,
            };
            rigid.set_origin_pose(&iso(&body.rest_pose));
            bodies.push(rigid);
        }

        // Points (anchors), then the static skin vertices' carriers.
        let mut points = Vec::new();
        for (k, a) in model.anchors.iter().enumerate() {
            let p = match a {
                Anchor::World { point } => Point::Fixed(v3(*point)),
                Anchor::Rigid { body, point } => {
                    let b = *body as usize;
                    Point::Body {
                        body: b,
                        r: v3(*point) - bodies[b].com_local,
                    }
                }
                Anchor::FeElement {
                    fe_body,
                    element,
                    weights,
                } => {
                    let f = *fe_body as usize;
                    let fe = &model.fe_bodies[f];
                    let offsets = fe.connectivity_offsets();
                    let e = *element as usize;
                    let conn = &fe.connectivity[offsets[e]..offsets[e + 1]];
                    let mut idx = [0u32; fem::MAX_NODES];
                    for (i, &c) in conn.iter().enumerate() {
                        idx[i] = (fe_node_offsets[f] + c as usize) as u32;
                    }
                    Point::Particles {
                        n: conn.len(),
                        idx,
                        w: *weights,
                    }
                }
                Anchor::FeNode { fe_body, node } => {
                    let mut idx = [0u32; fem::MAX_NODES];
                    let mut w = [0.0; fem::MAX_NODES];
                    idx[0] = (fe_node_offsets[*fe_body as usize] + *node as usize) as u32;
                    w[0] = 1.0;
                    Point::Particles { n: 1, idx, w }
                }
                Anchor::SkinVertex { vertex } => {
                    let v = *vertex as usize;
                    match skin_particle[v] {
                        Some(pi) => {
                            let mut idx = [0u32; fem::MAX_NODES];
                            let mut w = [0.0; fem::MAX_NODES];
                            idx[0] = pi as u32;
                            w[0] = 1.0;
                            Point::Particles { n: 1, idx, w }
                        }
                        None => Self::carried(model, &bodies, v).ok_or_else(|| {
                            RuntimeError::Unsupported(format!(
                                "anchor {k}: static skin vertex {v} has no rigid or world carrier"
                            ))
                        })?,
                    }
                }
            };
            points.push(p);
        }
        let mut skin_points = Vec::with_capacity(skin.vertices.len());
        for (v, sp) in skin_particle.iter().enumerate() {
            let p = match sp {
                Some(pi) => {
                    let mut idx = [0u32; fem::MAX_NODES];
                    let mut w = [0.0; fem::MAX_NODES];
                    idx[0] = *pi as u32;
                    w[0] = 1.0;
                    Point::Particles { n: 1, idx, w }
                }
                None => Self::carried(model, &bodies, v).ok_or_else(|| {
                    RuntimeError::Unsupported(format!(
                        "static skin vertex {v} has no rigid or world carrier"
                    ))
                })?,
            };
            skin_points.push(points.len());
            points.push(p);
        }

        let springs: Vec<(Line, Spring)> = (0..model.springs.len())
            .map(|s| {
                let [a, b] = model.springs.anchors[s];
                let (k, d, l0) = (
                    model.springs.k[s],
                    model.springs.d[s],
                    model.springs.rest_length[s],
                );
                // Strain-rate damping needs a rest length; a zero-length soft constraint
                // damps the lengthening rate with d in N·s/m.
                let spring =
                    Spring::strain_rate_damped(k, d, l0).unwrap_or_else(|| Spring::new(k, d, 0.0));
                (
                    Line {
                        a: a as usize,
                        b: b as usize,
                    },
                    spring,
                )
            })
            .collect();
        let mut actuators = Vec::new();
        for (i, a) in model.actuators.iter().enumerate() {
            let muscle = PeckMuscle {
                max_force: a.f_o,
                optimal_length: a.l_o,
                max_length: a.l_max,
                tendon_ratio: a.tendon_ratio,
                passive_fraction: a.gamma,
                damping: a.d_m,
            };
            muscle
                .validate()
                .map_err(|e| RuntimeError::Unsupported(format!("actuator {i}: {e}")))?;
            actuators.push((
                Line {
                    a: a.anchors[0] as usize,
                    b: a.anchors[1] as usize,
                },
                muscle,
            ));
        }

        // Joints: the driving tree for kinematic children, rows for dynamic ones.
        let mut joints = Vec::new();
        let mut rows = Vec::new();
        let mut limits = Vec::new();
        let mut driven_by = vec![None; bodies.len()];
        for (j, joint) in model.joints.iter().enumerate() {
            let (p, c) = (joint.parent as usize, joint.child as usize);
            let touches_dynamic =
                bodies[p].motion == Motion::Dynamic || bodies[c].motion == Motion::Dynamic;
            let mut first_row = None;
            if bodies[c].motion == Motion::Kinematic {
                if driven_by[c].is_some() {
                    return unsupported(format!("kinematic body {c} is the child of two joints"));
                }
                driven_by[c] = Some(j);
            }
            if touches_dynamic && bodies[c].motion != Motion::Kinematic {
                first_row = Some(rows.len());
                let count = match joint.kind {
                    JointKind::Ball => 3,
                    JointKind::Revolute { .. } => 5,
                };
                for _ in 0..count {
                    rows.push(Self::new_row(&bodies, p, c));
                }
                for dof in 0..joint.kind.dofs() {
                    let [lo, hi] = joint.limits[dof];
                    if lo.is_finite() || hi.is_finite() {
                        limits.push(Limit {
                            joint: j,
                            dof,
                            row: rows.len(),
                            state: LimitState::Inactive,
                            angle: 0.0,
                            target_low: 0.0,
                            target_high: 0.0,
                        });
                        rows.push(Self::new_row(&bodies, p, c));
                    }
                }
            }
            joints.push(JointData {
                kind: joint.kind,
                parent: p,
                child: c,
                parent_frame: iso(&joint.parent_frame),
                child_frame: iso(&joint.child_frame),
                limits: joint.limits,
                first_row,
            });
        }
        // Tree order: a driven body after its parent is posed.
        let mut posed: Vec<bool> = driven_by.iter().map(|d| d.is_none()).collect();
        let mut drive_order = Vec::new();
        loop {
            let mut progress = false;
            for (c, d) in driven_by.iter().enumerate() {
                if let Some(j) = *d
                    && !posed[c]
                    && posed[joints[j].parent]
                {
                    posed[c] = true;
                    drive_order.push(j);
                    progress = true;
                }
            }
            if !progress {
                break;
            }
        }
        if let Some(c) = posed.iter().position(|p| !p) {
            return unsupported(format!(
                "kinematic body {c} is driven through a cycle of joints"
            ));
        }

        let scene = model.scene.as_ref();
        let gravity = v3(options
            .gravity
            .or(scene.map(|s| s.gravity))
            .unwrap_or([0.0; 3]));
        let mut joint_tracks = vec![None; joints.len()];
        let mut activation_tracks = vec![None; actuators.len()];
        if let Some(s) = scene {
            for t in &s.joint_tracks {
                joint_tracks[t.joint as usize] = Some((t.times.clone(), t.values.clone()));
            }
            for t in &s.activation_tracks {
                activation_tracks[t.actuator as usize] = Some((t.times.clone(), t.values.clone()));
            }
        }
        let nrows = rows.len();
        let mut world = World {
            options,
            gravity,
            time: 0.0,
            v: vec![Vector3::zeros(); np],
            x0: x.clone(),
            v0: vec![Vector3::zeros(); np],
            x,
            mass,
            alpha,
            fe_node_offsets,
            elements,
            bodies0: bodies.clone(),
            bodies,
            drive_order,
            joint_override: vec![None; joints.len()],
            joints,
            joint_tracks,
            points,
            spring_tension: vec![0.0; springs.len()],
            springs,
            actuator_tension: vec![0.0; actuators.len()],
            activation: vec![0.0; actuators.len()],
            activation_override: vec![None; actuators.len()],
            activation_tracks,
            actuators,
            skin_points,
            ndof,
            rows,
            limits,
            asm: None,
            ldlt: None,
            external: Vec::new(),
            steps_since_factor: 0,
            force: vec![0.0; ndof],
            force0: vec![0.0; ndof],
            force0_valid: false,
            last_energy: None,
            kd: vec![0.0; ndof],
            energy: Energy::default(),
            inverted: 0,
            eval_scratch: ElementEval::default(),
            terms: Vec::new(),
            free_components: Vec::new(),
            #[cfg(feature = "fem")]
            fe_positions: Vec::new(),
            #[cfg(feature = "fem")]
            fe_threads: None,
            node_rot: vec![Matrix3::identity(); np],
            node_rot_factor: vec![Matrix3::identity(); np],
            body_rot_factor: Vec::new(),
            skin_carrier: Vec::new(),
            model_bodies: model.bodies.len(),
            free: (0..np).collect(),
            dof_of: (0..np).map(|p| 3 * p).collect(),
            #[cfg(feature = "fem")]
            pieces: Vec::new(),
            #[cfg(feature = "fem")]
            embedded: Vec::new(),
            reduced_owner: Vec::new(),
            external_nodes: Vec::new(),
            joint_reaction: Vec::new(),
            absorbed: vec![false; model.springs.len()],
            history: None,
            step_start: None,
            spare: None,
        };
        for (v, sp) in skin_particle.iter().enumerate() {
            let Some(p) = sp else { continue };
            let anchor = model.skin.bindings[v].anchor as usize;
            let carrier = match world.points.get(anchor) {
                Some(Point::Particles { idx, .. }) => Carrier::Particle(idx[0] as usize),
                Some(Point::Body { body, .. }) => Carrier::Body(*body),
                _ => Carrier::None,
            };
            world.skin_carrier.push((*p, carrier));
        }
        world.body_rot_factor = world
            .bodies
            .iter()
            .map(|b| b.rot.to_rotation_matrix().into_inner())
            .collect();
        world.free_components = world.find_free_components();
        #[cfg(feature = "fem")]
        if world.options.reduced_modes > 0 {
            world.reduce_pieces(model)?;
        }
        world.pose_kinematic(0.0, None);
        world.joint_reaction = vec![Vector3::zeros(); world.joints.len()];
        world.update_activations(0.0);
        world.bodies0 = world.bodies.clone();

        // The pattern: one collecting pass of the assembly, then the constraint rows.
        let ndof = world.ndof;
        let n = ndof + nrows;
        if n > 0 {
            let mut asm = Assembly::collect(n);
            world.evaluate(Some((&mut asm, 1.0)), false, None);
            for (r, row) in world.rows.iter().enumerate() {
                for side in row.sides.iter().flatten() {
                    for c in 0..6 {
                        asm.add(ndof + r, side.1 + c, 0.0);
                    }
                }
                asm.add(ndof + r, ndof + r, 0.0);
            }
            asm.finish_pattern();
            let m = asm.matrix();
            for (r, row) in world.rows.iter_mut().enumerate() {
                for (s, side) in row.sides.iter().enumerate() {
                    if let Some((_, dof)) = side {
                        for c in 0..6 {
                            row.slots[s][c] = m.slot(ndof + r, dof + c).unwrap_or(usize::MAX);
                        }
                    }
                }
                row.diag = m.slot(ndof + r, ndof + r).unwrap_or(usize::MAX);
            }
            let mut ldlt = Ldlt::new_kkt(m, ndof)?;
            ldlt.set_threads(world.options.threads)?;
            world.ldlt = Some(ldlt);
            world.asm = Some(asm);
        }
        world.evaluate(None, true, None);
        world.force0_valid = true;
        world.force0.copy_from_slice(&world.force);
        Ok(world)
    }

    fn new_row(bodies: &[Rigid], p: usize, c: usize) -> Row {
        let side = |b: usize| bodies[b].dof.map(|d| (b, d));
        Row {
            sides: [side(p), side(c)],
            slots: [[usize::MAX; 6]; 2],
            diag: usize::MAX,
            g: [[0.0; 6]; 2],
            rhs: 0.0,
            active: false,
        }
    }

    /// The point that carries static skin vertex `v`: fixed in its carrier's frame.
    fn carried(model: &Model, bodies: &[Rigid], v: usize) -> Option<Point> {
        let rest = v3(model.skin.vertices[v]);
        match model.anchors.get(model.skin.bindings[v].anchor as usize)? {
            Anchor::World { .. } => Some(Point::Fixed(rest)),
            Anchor::Rigid { body, .. } => {
                let b = &bodies[*body as usize];
                Some(Point::Body {
                    body: *body as usize,
                    r: b.rot.inverse() * (rest - b.pos),
                })
            }
            _ => None,
        }
    }

    /// Connected pieces of the FE bodies that nothing holds (found at load).
    fn find_free_components(&self) -> Vec<FreeComponent> {
        let np = self.x.len();
        let mut parent: Vec<usize> = (0..np).collect();
        fn find(p: &mut [usize], mut i: usize) -> usize {
            while p[i] != i {
                p[i] = p[p[i]];
                i = p[i];
            }
            i
        }
        for e in &self.elements {
            let n = e.element.kind().node_count();
            for k in 1..n {
                let a = find(&mut parent, e.nodes[0] as usize);
                let b = find(&mut parent, e.nodes[k] as usize);
                parent[a] = b;
            }
        }
        let mut held = vec![false; np];
        let lines = self
            .springs
            .iter()
            .map(|(l, _)| *l)
            .chain(self.actuators.iter().map(|(l, _)| *l));
        for line in lines {
            for p in [line.a, line.b] {
                if let Point::Particles { n, idx, .. } = self.points[p] {
                    for &i in &idx[..n] {
                        held[i as usize] = true;
                    }
                }
            }
        }
        let fe_nodes = *self.fe_node_offsets.last().unwrap_or(&0);
        let mut comps: std::collections::BTreeMap<usize, (bool, usize, f64)> = Default::default();
        for i in 0..fe_nodes {
            let r = find(&mut parent, i);
            let c = comps.entry(r).or_insert((false, 0, 0.0));
            c.0 |= held[i];
            c.1 += 1;
            c.2 += self.mass[i];
        }
        comps
            .iter()
            .filter(|(_, c)| !c.0)
            .map(|(&root, c)| FreeComponent {
                fe_body: self.fe_node_offsets.partition_point(|&o| o <= root) - 1,
                nodes: c.1,
                mass: c.2,
            })
            .collect()
    }

    /// Connected pieces of FE bodies that no spring or actuator holds: they fall freely.
    pub fn free_fe_components(&self) -> &[FreeComponent] {
        &self.free_components
    }

    // ---------------------------------------------------------------- inputs

    /// Prescribes the values of joint `joint` (rad; the limits' parameterisation), overriding
    /// the scene's track from now on. Only joints with a kinematic child are driven.
    pub fn set_joint_values(&mut self, joint: usize, values: [f64; 3]) -> Result<(), RuntimeError> {
        if joint >= self.joints.len() || values.iter().any(|v| !v.is_finite()) {
            return Err(RuntimeError::Input(format!(
                "joint {joint} values {values:?} (joints: {})",
                self.joints.len()
            )));
        }
        self.joint_override[joint] = Some(values);
        Ok(())
    }

    /// Returns joint `joint` to its scene track (or to zero without one).
    pub fn clear_joint_values(&mut self, joint: usize) -> Result<(), RuntimeError> {
        let joints = self.joint_override.len();
        let o = self.joint_override.get_mut(joint).ok_or_else(|| {
            RuntimeError::Input(format!("joint {joint} (the model has {joints} joints)"))
        })?;
        *o = None;
        Ok(())
    }

    /// Applies a constant external force (N, world frame) to particle `particle` (FE nodes
    /// first, then simulated skin vertices) at every step until it is replaced or
    /// [`World::clear_external_forces`] is called. The energy check treats a world with
    /// external forces as driven (their work is not booked).
    pub fn set_particle_force(
        &mut self,
        particle: usize,
        force: [f64; 3],
    ) -> Result<(), RuntimeError> {
        if particle >= self.x.len() {
            return Err(RuntimeError::Input(format!(
                "particle {particle} (the world has {} particles)",
                self.x.len()
            )));
        }
        #[cfg(feature = "fem")]
        if let Some(Some((piece, local))) = self.reduced_owner.get(particle).copied() {
            if force.iter().any(|f| !f.is_finite()) {
                return Err(RuntimeError::Input(format!(
                    "external force {force:?} is not finite"
                )));
            }
            match self.external_nodes.iter_mut().find(|e| e.0 == particle) {
                Some(e) => e.2 = v3(force),
                None => {
                    let point = self.node_point(piece, local);
                    self.external_nodes.push((particle, point, v3(force)));
                }
            }
            self.invalidate();
            return Ok(());
        }
        self.set_external(self.pdof(particle), force)
    }

    /// Applies a constant external force (N, world frame) at the centre of mass of dynamic
    /// body `body`, as [`World::set_particle_force`] does to a particle.
    pub fn set_body_force(&mut self, body: usize, force: [f64; 3]) -> Result<(), RuntimeError> {
        match self.bodies.get(body).and_then(|b| b.dof) {
            Some(dof) => self.set_external(dof, force),
            None => Err(RuntimeError::Input(format!(
                "body {body} is not a dynamic body"
            ))),
        }
    }

    /// Removes every external force.
    pub fn clear_external_forces(&mut self) {
        self.external.clear();
        self.external_nodes.clear();
        self.invalidate();
    }

    fn set_external(&mut self, dof: usize, force: [f64; 3]) -> Result<(), RuntimeError> {
        if force.iter().any(|f| !f.is_finite()) {
            return Err(RuntimeError::Input(format!(
                "external force {force:?} is not finite"
            )));
        }
        match self.external.iter_mut().find(|(d, _)| *d == dof) {
            Some(e) => e.1 = v3(force),
            None => self.external.push((dof, v3(force))),
        }
        self.invalidate();
        Ok(())
    }

    /// Sets the activation of actuator `actuator` (0 to 1), overriding the scene's track.
    pub fn set_activation(&mut self, actuator: usize, activation: f64) -> Result<(), RuntimeError> {
        if actuator >= self.actuators.len() || !(0.0..=1.0).contains(&activation) {
            return Err(RuntimeError::Input(format!(
                "actuator {actuator} activation {activation} (actuators: {}, range [0, 1])",
                self.actuators.len()
            )));
        }
        self.activation_override[actuator] = Some(activation);
        self.activation[actuator] = activation;
        self.invalidate();
        Ok(())
    }

    /// Sets the velocity of every particle and dynamic body to zero.
    pub fn zero_velocities(&mut self) {
        self.v.iter_mut().for_each(|v| *v = Vector3::zeros());
        for b in &mut self.bodies {
            if b.motion == Motion::Dynamic {
                b.v = Vector3::zeros();
                b.w = Vector3::zeros();
            }
        }
        self.state_set();
    }

    /// Sets the state of dynamic body `body`: centre-of-mass velocity (world) and angular
    /// velocity (body frame).
    pub fn set_body_velocity(
        &mut self,
        body: usize,
        linear: [f64; 3],
        angular_body: [f64; 3],
    ) -> Result<(), RuntimeError> {
        match self.bodies.get_mut(body) {
            Some(b) if b.motion == Motion::Dynamic => {
                b.v = v3(linear);
                b.w = v3(angular_body);
                self.state_set();
                Ok(())
            }
            _ => Err(RuntimeError::Input(format!(
                "body {body} is not a dynamic body"
            ))),
        }
    }

    /// Sets the velocity of particle `particle` (FE nodes first, then simulated skin
    /// vertices), m/s.
    pub fn set_particle_velocity(
        &mut self,
        particle: usize,
        v: [f64; 3],
    ) -> Result<(), RuntimeError> {
        self.settable(particle)?;
        match self.v.get_mut(particle) {
            Some(p) => {
                *p = v3(v);
                self.state_set();
                Ok(())
            }
            None => Err(RuntimeError::Input(format!("no particle {particle}"))),
        }
    }

    /// Sets the position of particle `particle`, m.
    pub fn set_particle_position(
        &mut self,
        particle: usize,
        x: [f64; 3],
    ) -> Result<(), RuntimeError> {
        self.settable(particle)?;
        match self.x.get_mut(particle) {
            Some(p) => {
                *p = v3(x);
                self.state_set();
                Ok(())
            }
            None => Err(RuntimeError::Input(format!("no particle {particle}"))),
        }
    }

    // ---------------------------------------------------------------- state

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The options.
    pub fn options(&self) -> &Options {
        &self.options
    }

    /// Velocity unknowns (3 per particle, 6 per dynamic body).
    pub fn dofs(&self) -> usize {
        self.ndof
    }

    /// Constraint rows of the KKT system (bilateral joint rows and limit rows).
    pub fn constraint_rows(&self) -> usize {
        self.rows.len()
    }

    /// Entries of the KKT matrix's lower triangle and of its `L D Lᵀ` factor.
    pub fn system_size(&self) -> (usize, usize) {
        (
            self.asm.as_ref().map_or(0, |a| a.matrix().nnz()),
            self.ldlt.as_ref().map_or(0, |l| l.factor_nnz()),
        )
    }

    /// Number of particles (FE nodes, then simulated skin vertices).
    pub fn particle_count(&self) -> usize {
        self.x.len()
    }

    /// Number of rigid bodies (the model's, in its order).
    pub fn body_count(&self) -> usize {
        self.model_bodies
    }

    /// Number of joints.
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// Number of springs ([`World::spring_forces`] has one entry per spring).
    pub fn spring_count(&self) -> usize {
        self.springs.len()
    }

    /// Number of actuators.
    pub fn actuator_count(&self) -> usize {
        self.actuators.len()
    }

    /// Number of skin vertices, static and simulated ([`World::skin_positions`]).
    pub fn skin_vertex_count(&self) -> usize {
        self.skin_points.len()
    }

    /// Particle positions, m. The storage is allocated once in [`World::new`] and never
    /// moves or changes length for the world's life (steps overwrite it in place), so a
    /// frontend may keep a view of it between steps (nape-py's zero-copy arrays do).
    pub fn particle_positions(&self) -> &[Vector3<f64>] {
        &self.x
    }

    /// Particle velocities, m/s.
    pub fn particle_velocities(&self) -> &[Vector3<f64>] {
        &self.v
    }

    /// Node positions of FE body `fe_body`, m: a part of [`World::particle_positions`], with
    /// the same lifetime guarantee. Panics if `fe_body` is out of range.
    pub fn fe_nodes(&self, fe_body: usize) -> &[Vector3<f64>] {
        &self.x[self.fe_node_offsets[fe_body]..self.fe_node_offsets[fe_body + 1]]
    }

    /// Every skin vertex position (simulated ones and those carried by bodies), m.
    pub fn skin_positions(&self, out: &mut Vec<[f64; 3]>) {
        out.clear();
        out.extend(self.skin_points.iter().map(|&p| {
            let x = self.point_position(&self.points[p]);
            [x.x, x.y, x.z]
        }));
    }

    /// The pose of body `body`'s frame in the world.
    pub fn body_pose(&self, body: usize) -> nape_format::Pose {
        let p = self.bodies[body].origin_pose();
        nape_format::Pose {
            translation: p.translation.vector.into(),
            rotation: wxyz(&p.rotation),
        }
    }

    /// Body `body`'s centre-of-mass velocity (world) and angular velocity (body frame).
    pub fn body_velocity(&self, body: usize) -> ([f64; 3], [f64; 3]) {
        let b = &self.bodies[body];
        (b.v.into(), b.w.into())
    }

    /// Angular momentum of body `body` about its centre of mass, world frame.
    pub fn body_angular_momentum(&self, body: usize) -> [f64; 3] {
        let b = &self.bodies[body];
        (b.rot * (b.inertia * b.w)).into()
    }

    /// The position of an anchor of the model, m.
    pub fn anchor_position(&self, anchor: usize) -> [f64; 3] {
        self.point_position(&self.points[anchor]).into()
    }

    /// Spring tensions at the last evaluation, N (positive pulls the ends together).
    pub fn spring_forces(&self) -> &[f64] {
        &self.spring_tension
    }

    /// Actuator tensions at the last evaluation, N.
    pub fn actuator_forces(&self) -> &[f64] {
        &self.actuator_tension
    }

    /// The current activations.
    pub fn activations(&self) -> &[f64] {
        &self.activation
    }

    /// Energy at the last evaluation.
    pub fn energy(&self) -> Energy {
        self.energy
    }

    /// Joint position error (distance of the two joint-frame origins) of joint `joint`, m.
    pub fn joint_error(&self, joint: usize) -> f64 {
        let j = &self.joints[joint];
        let (pp, _) = self.joint_frame(j, true);
        let (pc, _) = self.joint_frame(j, false);
        (pp - pc).norm()
    }

    /// The joint's angles now (X-Y′-Z″ Euler angles; revolute: `[angle, 0, 0]`), rad.
    pub fn joint_angles(&self, joint: usize) -> [f64; 3] {
        let j = &self.joints[joint];
        let (_, qp) = self.joint_frame(j, true);
        let (_, qc) = self.joint_frame(j, false);
        let rel = qp.inverse() * qc;
        match j.kind {
            JointKind::Ball => euler_xyz_angles(rel.to_rotation_matrix().matrix()),
            JointKind::Revolute { axis } => [revolute_angle(&rel, &v3(axis)), 0.0, 0.0],
        }
    }

    // ---------------------------------------------------------------- internals

    fn point_position(&self, p: &Point) -> Vector3<f64> {
        match p {
            Point::Fixed(x) => *x,
            Point::Body { body, r } => self.bodies[*body].point(r),
            #[cfg(feature = "fem")]
            Point::Reduced(e) => {
                let (b, s, _) = self.embedded_offset(*e);
                b.point(&s)
            }
            Point::Particles { n, idx, w } => {
                let mut s = Vector3::zeros();
                for k in 0..*n {
                    s += self.x[idx[k] as usize] * w[k];
                }
                s
            }
        }
    }

    fn point_velocity(&self, p: &Point) -> Vector3<f64> {
        match p {
            Point::Fixed(_) => Vector3::zeros(),
            Point::Body { body, r } => self.bodies[*body].point_velocity(r),
            #[cfg(feature = "fem")]
            Point::Reduced(e) => {
                let (b, s, sd) = self.embedded_offset(*e);
                b.point_velocity(&s) + b.rot * sd
            }
            Point::Particles { n, idx, w } => {
                let mut s = Vector3::zeros();
                for k in 0..*n {
                    s += self.v[idx[k] as usize] * w[k];
                }
                s
            }
        }
    }

    /// Joint frame origin and orientation in the world on the parent (or child) side.
    fn joint_frame(&self, j: &JointData, parent: bool) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let (b, f) = if parent {
            (&self.bodies[j.parent], &j.parent_frame)
        } else {
            (&self.bodies[j.child], &j.child_frame)
        };
        let pose = b.origin_pose() * f;
        (pose.translation.vector, pose.rotation)
    }

    fn joint_values(&self, j: usize, t: f64) -> [f64; 3] {
        let mut v = self.joint_override[j].unwrap_or_else(|| {
            self.joint_tracks[j]
                .as_ref()
                .map_or([0.0; 3], |(times, values)| {
                    interpolate(times, values, t, |a, b, s| {
                        [
                            a[0] + (b[0] - a[0]) * s,
                            a[1] + (b[1] - a[1]) * s,
                            a[2] + (b[2] - a[2]) * s,
                        ]
                    })
                })
        });
        let joint = &self.joints[j];
        for (d, value) in v.iter_mut().enumerate().take(joint.kind.dofs()) {
            let [lo, hi] = joint.limits[d];
            *value = value.clamp(lo.min(hi), hi.max(lo));
        }
        v
    }

    /// Poses the kinematic bodies at time `t`; with `h`, sets their velocities to the
    /// finite difference from the current poses over `h`.
    fn pose_kinematic(&mut self, t: f64, h: Option<f64>) {
        for k in 0..self.drive_order.len() {
            let j = self.drive_order[k];
            let values = self.joint_values(j, t);
            let joint = &self.joints[j];
            let rel = match joint.kind {
                JointKind::Ball => euler_xyz(values),
                JointKind::Revolute { axis } => {
                    UnitQuaternion::from_scaled_axis(v3(axis) * values[0])
                }
            };
            let parent = self.bodies[joint.parent].origin_pose();
            let pose = parent
                * joint.parent_frame
                * Isometry3::from_parts(Translation3::identity(), rel)
                * joint.child_frame.inverse();
            let c = joint.child;
            let old = (self.bodies[c].pos, self.bodies[c].rot);
            self.bodies[c].set_origin_pose(&pose);
            if let Some(h) = h {
                let b = &mut self.bodies[c];
                b.v = (b.pos - old.0) / h;
                b.w = log_map(&(old.1.inverse() * b.rot)) / h;
            }
        }
    }

    fn update_activations(&mut self, t: f64) {
        for a in 0..self.actuators.len() {
            self.activation[a] = self.activation_override[a].unwrap_or_else(|| {
                self.activation_tracks[a]
                    .as_ref()
                    .map_or(0.0, |(times, values)| {
                        interpolate(times, values, t, |a, b, s| a + (b - a) * s)
                    })
                    .clamp(0.0, 1.0)
            });
        }
    }

    /// The Jacobian terms of a point (velocity unknowns it depends on), scaled by `sign`.
    fn push_terms(&mut self, p: usize, sign: f64) {
        match self.points[p] {
            Point::Fixed(_) => {}
            Point::Body { body, r } => {
                let b = &self.bodies[body];
                if let Some(dof) = b.dof {
                    let mut j = Matrix3x6::zeros();
                    j.fixed_view_mut::<3, 3>(0, 0)
                        .copy_from(&(Matrix3::identity() * sign));
                    let rot = b.rot.to_rotation_matrix().into_inner();
                    j.fixed_view_mut::<3, 3>(0, 3)
                        .copy_from(&(-(rot * skew(&r)) * sign));
                    self.terms.push(Term { dof, cols: 6, j });
                }
            }
            #[cfg(feature = "fem")]
            Point::Reduced(e) => {
                let (b, s, _) = self.embedded_offset(e);
                let Some(dof) = b.dof else { return };
                let rot = b.rot.to_rotation_matrix().into_inner();
                let mut j = Matrix3x6::zeros();
                j.fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&(Matrix3::identity() * sign));
                j.fixed_view_mut::<3, 3>(0, 3)
                    .copy_from(&(-(rot * skew(&s)) * sign));
                self.terms.push(Term { dof, cols: 6, j });
                let ep = &self.embedded[e];
                let piece = &self.pieces[ep.piece];
                let r = piece.modes();
                for k0 in (0..r).step_by(6) {
                    let cols = (r - k0).min(6);
                    let mut j = Matrix3x6::zeros();
                    for k in 0..cols {
                        let col = Vector3::new(
                            ep.phi[k0 + k],
                            ep.phi[r + k0 + k],
                            ep.phi[2 * r + k0 + k],
                        );
                        j.set_column(k, &(rot * col * sign));
                    }
                    self.terms.push(Term {
                        dof: piece.qdof + k0,
                        cols,
                        j,
                    });
                }
            }
            Point::Particles { n, idx, w } => {
                for k in 0..n {
                    let mut j = Matrix3x6::zeros();
                    j.fixed_view_mut::<3, 3>(0, 0)
                        .copy_from(&(Matrix3::identity() * (w[k] * sign)));
                    self.terms.push(Term {
                        dof: self.pdof(idx[k] as usize),
                        cols: 3,
                        j,
                    });
                }
            }
        }
    }

    /// Adds force `f` acting at point `p` to the generalized force vector.
    fn apply_force(&mut self, p: usize, f: &Vector3<f64>) {
        match self.points[p] {
            Point::Fixed(_) => {}
            Point::Body { body, r } => {
                let b = &self.bodies[body];
                if let Some(dof) = b.dof {
                    let torque = r.cross(&(b.rot.inverse() * f));
                    for c in 0..3 {
                        self.force[dof + c] += f[c];
                        self.force[dof + 3 + c] += torque[c];
                    }
                }
            }
            #[cfg(feature = "fem")]
            Point::Reduced(e) => {
                let (b, s, _) = self.embedded_offset(e);
                let local = b.rot.inverse() * f;
                let torque = s.cross(&local);
                if let Some(dof) = b.dof {
                    for c in 0..3 {
                        self.force[dof + c] += f[c];
                        self.force[dof + 3 + c] += torque[c];
                    }
                }
                let ep = &self.embedded[e];
                let piece = &self.pieces[ep.piece];
                let r = piece.modes();
                for k in 0..r {
                    self.force[piece.qdof + k] +=
                        ep.phi[k] * local.x + ep.phi[r + k] * local.y + ep.phi[2 * r + k] * local.z;
                }
            }
            Point::Particles { n, idx, w } => {
                for k in 0..n {
                    let d = self.pdof(idx[k] as usize);
                    for c in 0..3 {
                        self.force[d + c] += w[k] * f[c];
                    }
                }
            }
        }
    }

    /// Adds the stamp `Σ_{s,t} J_sᵀ S J_t` of the current terms (S symmetric 3×3).
    fn stamp_terms(terms: &[Term], s: &Matrix3<f64>, asm: &mut Assembly) {
        for a in 0..terms.len() {
            let ta = &terms[a];
            let sja: Matrix3x6<f64> = s * ta.j;
            for b in 0..=a {
                let tb = &terms[b];
                let blk: Matrix6<f64> = tb.j.transpose() * sja; // rows: b's cols, cols: a's
                if a == b {
                    for r in 0..ta.cols {
                        for c in 0..=r {
                            asm.add(ta.dof + r, ta.dof + c, blk[(r, c)]);
                        }
                    }
                } else if ta.dof == tb.dof {
                    for r in 0..ta.cols {
                        for c in 0..=r {
                            asm.add(ta.dof + r, ta.dof + c, blk[(r, c)] + blk[(c, r)]);
                        }
                    }
                } else {
                    for r in 0..tb.cols {
                        for c in 0..ta.cols {
                            asm.add(tb.dof + r, ta.dof + c, blk[(r, c)]);
                        }
                    }
                }
            }
        }
    }

    /// Evaluates the generalized forces (into `self.force`), the energy and the line
    /// tensions at the current state; with `asm = Some((assembly, hθ))` also replays (or
    /// collects) the assembly of `A = M + hθ C + (hθ)² K` (without the constraint rows).
    ///
    /// With `delta` (and an assembly), also accumulates `K δ` (the same symmetrised
    /// stiffness) into `self.kd`.
    fn evaluate(
        &mut self,
        mut asm: Option<(&mut Assembly, f64)>,
        energy: bool,
        delta: Option<&[f64]>,
    ) {
        self.force.iter_mut().for_each(|f| *f = 0.0);
        let delta = if asm.is_some() { delta } else { None };
        if delta.is_some() {
            self.kd.iter_mut().for_each(|f| *f = 0.0);
        }
        let g = self.gravity;
        let mut potential = 0.0;
        let mut kinetic = 0.0;
        // Masses and gravity.
        // Rayleigh's α M term with the system's (the model's) masses, once per particle.
        for i in 0..self.free.len() {
            let p = self.free[i];
            let m = self.mass[p];
            let am = self.alpha[p] * m;
            let d = self.pdof(p);
            for c in 0..3 {
                self.force[d + c] += m * g[c] - am * self.v[p][c];
            }
            potential -= m * g.dot(&self.x[p]);
            kinetic += 0.5 * m * self.v[p].norm_squared();
            if let Some((a, hth)) = asm.as_mut() {
                for c in 0..3 {
                    a.add(d + c, d + c, m + *hth * am);
                }
            }
        }
        for &(dof, f) in &self.external {
            for c in 0..3 {
                self.force[dof + c] += f[c];
            }
        }
        #[cfg(feature = "fem")]
        for e in 0..self.external_nodes.len() {
            let (_, point, f) = self.external_nodes[e];
            self.apply_force(point, &f);
        }
        for b in &self.bodies {
            let Some(dof) = b.dof else { continue };
            for c in 0..3 {
                self.force[dof + c] += b.mass * g[c];
            }
            potential -= b.mass * g.dot(&b.pos);
            kinetic += 0.5 * (b.mass * b.v.norm_squared() + b.w.dot(&(b.inertia * b.w)));
            if let Some((a, _)) = asm.as_mut() {
                for c in 0..3 {
                    a.add(dof + c, dof + c, b.mass);
                }
                for r in 0..3 {
                    for c in 0..=r {
                        a.add(dof + 3 + r, dof + 3 + c, b.inertia[(r, c)]);
                    }
                }
            }
        }
        // BDF2: the joints' reactions (the last step's) at their lever arms, so that the
        // constraint geometry's restoring torque is implicit; without it BDF2's shifted start
        // integrates it explicitly and a pendulum's swing grows (0.3 % a step at ω h = 0.1).
        if self.options.integrator == Integrator::Bdf2
            && let Some((a, hth)) = asm.as_mut()
        {
            for j in 0..self.joints.len() {
                let joint = &self.joints[j];
                if joint.first_row.is_none() {
                    continue;
                }
                let f = self.joint_reaction[j];
                let sides = [
                    (joint.parent, joint.parent_frame.translation.vector, -f),
                    (joint.child, joint.child_frame.translation.vector, f),
                ];
                for (body, at, force) in sides {
                    let b = &self.bodies[body];
                    let Some(dof) = b.dof else { continue };
                    let (s, fb) = (at - b.com_local, b.rot.inverse() * force);
                    self.stamp_lever(dof, &s, &fb, a, *hth, delta);
                }
            }
        }
        // FE elements, and the reduced pieces' frames and modes.
        self.evaluate_fe(&mut asm, energy, delta, &mut potential);
        #[cfg(feature = "fem")]
        self.evaluate_pieces(&mut asm, delta, &mut potential, &mut kinetic);
        // Springs and actuators.
        let mut terms = std::mem::take(&mut self.terms);
        let lines = self.springs.len() + self.actuators.len();
        for l in 0..lines {
            let (line, is_spring) = if l < self.springs.len() {
                (self.springs[l].0, true)
            } else {
                (self.actuators[l - self.springs.len()].0, false)
            };
            let xa = self.point_position(&self.points[line.a]);
            let xb = self.point_position(&self.points[line.b]);
            let va = self.point_velocity(&self.points[line.a]);
            let vb = self.point_velocity(&self.points[line.b]);
            if is_spring && self.absorbed[l] {
                let d = xb - xa;
                let n = d.try_normalize(0.0).unwrap_or_else(Vector3::zeros);
                self.spring_tension[l] = self.springs[l]
                    .1
                    .tension(d.norm(), n.dot(&(vb - va)))
                    .tension;
                continue;
            }
            let pa = [Point3::from(xa), Point3::from(xb)];
            let vv = [va, vb];
            let (lf, tension) = if is_spring {
                let s = self.springs[l].1;
                let lf = s.evaluate(pa, vv);
                if energy {
                    potential += s.potential_energy(lf.length);
                }
                self.spring_tension[l] = lf.tension;
                (lf, s.tension(lf.length, lf.rate))
            } else {
                self.actuator_line(l - self.springs.len(), pa, vv, energy, &mut potential)
            };
            self.apply_force(line.a, &lf.forces[0]);
            self.apply_force(line.b, &lf.forces[1]);
            if let Some((a, hth)) = asm.as_mut() {
                #[cfg(feature = "fem")]
                for (end, f) in [(line.a, lf.forces[0]), (line.b, lf.forces[1])] {
                    self.stamp_frame_geometric(end, &f, a, *hth, delta);
                }
                let d = xb - xa;
                let len = d.norm();
                let nrm = if len >= spring::MIN_LENGTH {
                    d / len
                } else {
                    Vector3::zeros()
                };
                let nn = nrm * nrm.transpose();
                let geo = if len >= spring::MIN_LENGTH {
                    (Matrix3::identity() - nn) * (tension.tension.max(0.0) / len)
                } else {
                    Matrix3::identity() * tension.d_length.max(0.0)
                };
                let ks = nn * tension.d_length.max(0.0) + geo;
                let s = nn * (*hth * tension.d_rate.max(0.0)) + ks * (*hth * *hth);
                terms.clear();
                self.terms = terms;
                self.push_terms(line.a, 1.0);
                self.push_terms(line.b, -1.0);
                terms = std::mem::take(&mut self.terms);
                Self::stamp_terms(&terms, &s, a);
                if let Some(dl) = delta {
                    let mut rel = Vector3::zeros();
                    for t in &terms {
                        for c in 0..t.cols {
                            rel += t.j.column(c) * dl[t.dof + c];
                        }
                    }
                    let f = ks * rel;
                    for t in &terms {
                        let g = t.j.transpose() * f;
                        for c in 0..t.cols {
                            self.kd[t.dof + c] += g[c];
                        }
                    }
                }
            }
        }
        self.terms = terms;
        if energy {
            self.energy = Energy { kinetic, potential };
        }
    }

    /// The FE part of [`World::evaluate`]: element forces, Rayleigh β damping, strain
    /// energy, tangent blocks, node rotations; on two threads when
    /// [`Options::threads`] > 1 and the model has enough elements (the second half of the
    /// elements replays its adds into an [`nape_linalg::AssemblyPart`]).
    #[cfg(feature = "fem")]
    fn evaluate_fe(
        &mut self,
        asm: &mut Option<(&mut Assembly, f64)>,
        energy: bool,
        delta: Option<&[f64]>,
        potential: &mut f64,
    ) {
        let tangent = asm.is_some();
        let track = tangent && !self.elements.is_empty();
        if track {
            self.node_rot.iter_mut().for_each(|r| *r = Matrix3::zeros());
        }
        let ndof = self.ndof;
        let np = self.x.len();
        let World {
            elements,
            x,
            v,
            force,
            node_rot,
            kd,
            eval_scratch,
            options,
            fe_positions,
            fe_threads,
            ..
        } = self;
        let replaying = asm.as_ref().is_some_and(|(a, _)| a.is_replaying());
        let parallel = options.threads > 1
            && elements.len() >= 256
            && replaying
            && fe_positions.len() == elements.len() + 1;
        let (inverted, pot) = match asm.as_mut() {
            Some((a, hth)) if parallel => {
                let hth = *hth;
                let split = elements.len() / 2;
                let t = fe_threads.get_or_insert_with(|| FeThread {
                    part: a.part(),
                    force: Vec::new(),
                    node_rot: Vec::new(),
                    kd: Vec::new(),
                    scratch: ElementEval::default(),
                });
                t.part.reset(fe_positions[split]);
                t.force.clear();
                t.force.resize(ndof, 0.0);
                t.kd.clear();
                t.kd.resize(ndof, 0.0);
                t.node_rot.clear();
                t.node_rot.resize(np, Matrix3::zeros());
                let (first, second) = elements.split_at(split);
                let (x, v) = (&x[..], &v[..]);
                let FeThread {
                    part,
                    force: force2,
                    node_rot: rot2,
                    kd: kd2,
                    scratch: scratch2,
                } = t;
                let (r1, r2) = std::thread::scope(|s| {
                    let h = s.spawn(|| {
                        fe_chunk(
                            second,
                            x,
                            v,
                            Some((&mut *part, hth)),
                            energy,
                            delta,
                            FeOut {
                                force: force2,
                                node_rot: track.then_some(&mut rot2[..]),
                                kd: kd2,
                            },
                            scratch2,
                        )
                    });
                    let r1 = fe_chunk(
                        first,
                        x,
                        v,
                        Some((&mut **a, hth)),
                        energy,
                        delta,
                        FeOut {
                            force: &mut force[..],
                            node_rot: track.then_some(&mut node_rot[..]),
                            kd: &mut kd[..],
                        },
                        eval_scratch,
                    );
                    let r2 = h.join().unwrap_or_else(|e| std::panic::resume_unwind(e));
                    (r1, r2)
                });
                a.skip_to(fe_positions[elements.len()]);
                a.absorb(part);
                for (f, g) in force.iter_mut().zip(force2.iter()) {
                    *f += g;
                }
                if delta.is_some() {
                    for (f, g) in kd.iter_mut().zip(kd2.iter()) {
                        *f += g;
                    }
                }
                if track {
                    for (r, q) in node_rot.iter_mut().zip(rot2.iter()) {
                        *r += q;
                    }
                }
                (r1.0 + r2.0, r1.1 + r2.1)
            }
            Some((a, hth)) if !replaying => {
                // The collecting pass: one element at a time, recording where each one's adds
                // start (the threaded replay needs it).
                let hth = *hth;
                fe_positions.clear();
                let (mut inv, mut pot) = (0, 0.0);
                for e in 0..elements.len() {
                    fe_positions.push(a.position());
                    let r = fe_chunk(
                        &elements[e..e + 1],
                        x,
                        v,
                        Some((&mut **a, hth)),
                        energy,
                        delta,
                        FeOut {
                            force: &mut force[..],
                            node_rot: track.then_some(&mut node_rot[..]),
                            kd: &mut kd[..],
                        },
                        eval_scratch,
                    );
                    inv += r.0;
                    pot += r.1;
                }
                fe_positions.push(a.position());
                (inv, pot)
            }
            other => fe_chunk(
                elements,
                x,
                v,
                other.map(|(a, h)| (&mut **a, *h)),
                energy,
                delta,
                FeOut {
                    force: &mut force[..],
                    node_rot: track.then_some(&mut node_rot[..]),
                    kd: &mut kd[..],
                },
                eval_scratch,
            ),
        };
        *potential += pot;
        self.inverted = inverted;
        if track {
            let fe_nodes = *self.fe_node_offsets.last().unwrap_or(&0);
            for r in &mut self.node_rot[..fe_nodes] {
                *r = if r.norm_squared() > 0.0 {
                    fem::polar_decomposition(r).rotation
                } else {
                    Matrix3::identity()
                };
            }
            for &(p, carrier) in &self.skin_carrier {
                self.node_rot[p] = match carrier {
                    Carrier::Particle(q) => self.node_rot[q],
                    Carrier::Body(b) => self.bodies[b].rot.to_rotation_matrix().into_inner(),
                    Carrier::None => Matrix3::identity(),
                };
            }
        }
    }

    /// Built without the `fem` feature: models with FE bodies are refused at load.
    #[cfg(not(feature = "fem"))]
    fn evaluate_fe(
        &mut self,
        _asm: &mut Option<(&mut Assembly, f64)>,
        _energy: bool,
        _delta: Option<&[f64]>,
        _potential: &mut f64,
    ) {
    }

    /// An actuator's line force and tension law at the given end states.
    #[cfg(feature = "actuators")]
    fn actuator_line(
        &mut self,
        a: usize,
        pa: [Point3<f64>; 2],
        vv: [Vector3<f64>; 2],
        energy: bool,
        potential: &mut f64,
    ) -> (spring::LineForce, spring::Tension) {
        let m = self.actuators[a].1;
        let act = self.activation[a];
        let lf = m.evaluate(pa, vv, act);
        self.actuator_tension[a] = lf.tension;
        if energy {
            *potential += passive_energy(&m, lf.length);
        }
        (lf, m.tension(lf.length, lf.rate, act).total)
    }

    /// Built without `actuators`: models with actuators are refused at load, so this is
    /// never called; it gives no force.
    #[cfg(not(feature = "actuators"))]
    fn actuator_line(
        &mut self,
        _a: usize,
        pa: [Point3<f64>; 2],
        vv: [Vector3<f64>; 2],
        _energy: bool,
        _potential: &mut f64,
    ) -> (spring::LineForce, spring::Tension) {
        let zero = spring::Tension {
            tension: 0.0,
            d_length: 0.0,
            d_rate: 0.0,
        };
        (spring::line_force(pa, vv, |_, _| zero), zero)
    }

    /// Computes the constraint rows at the current (start-of-step) state.
    fn build_rows(&mut self, h: f64) -> f64 {
        let zeta = self.options.stabilization;
        let mut worst: f64 = 0.0;
        for j in 0..self.joints.len() {
            let joint = self.joints[j].clone();
            let Some(first) = joint.first_row else {
                continue;
            };
            let (pp, qp) = self.joint_frame(&joint, true);
            let (pc, qc) = self.joint_frame(&joint, false);
            let bp = &self.bodies[joint.parent];
            let bc = &self.bodies[joint.child];
            let rp = joint.parent_frame.translation.vector - bp.com_local;
            let rc = joint.child_frame.translation.vector - bc.com_local;
            let c = pp - pc;
            worst = worst.max(c.norm());
            let vel_p = bp.point_velocity(&rp);
            let vel_c = bc.point_velocity(&rc);
            let (rotp, rotc) = (bp.rot, bc.rot);
            let (wp, wc) = (bp.rot * bp.w, bc.rot * bc.w);
            let (dyn_p, dyn_c) = (bp.dof.is_some(), bc.dof.is_some());
            for k in 0..3 {
                let e = Vector3::ith(k, 1.0);
                let row = &mut self.rows[first + k];
                let mut known = 0.0;
                if dyn_p {
                    let ang = rp.cross(&(rotp.inverse() * e));
                    row.g[0] = [e.x, e.y, e.z, ang.x, ang.y, ang.z];
                } else {
                    known += vel_p[k];
                }
                if dyn_c {
                    let ang = -rc.cross(&(rotc.inverse() * e));
                    row.g[1] = [-e.x, -e.y, -e.z, ang.x, ang.y, ang.z];
                } else {
                    known -= vel_c[k];
                }
                row.rhs = -zeta * c[k] / h - known;
                row.active = true;
            }
            if let JointKind::Revolute { axis } = joint.kind {
                let u = v3(axis);
                let a = qp * u;
                let (p1, p2) = perpendiculars(&u);
                for (m, perp) in [p1, p2].iter().enumerate() {
                    let b = qc * perp;
                    let cval = a.dot(&b);
                    let gw = b.cross(&a);
                    let row = &mut self.rows[first + 3 + m];
                    let mut known = 0.0;
                    if dyn_p {
                        let ang = -(rotp.inverse() * gw);
                        row.g[0] = [0.0, 0.0, 0.0, ang.x, ang.y, ang.z];
                    } else {
                        known -= gw.dot(&wp);
                    }
                    if dyn_c {
                        let ang = rotc.inverse() * gw;
                        row.g[1] = [0.0, 0.0, 0.0, ang.x, ang.y, ang.z];
                    } else {
                        known += gw.dot(&wc);
                    }
                    row.rhs = -zeta * cval / h - known;
                    row.active = true;
                }
            }
        }
        // Limit rows: angle, rate Jacobian, targets; the state is decided by the active set.
        for li in 0..self.limits.len() {
            let lim = self.limits[li].clone();
            let joint = self.joints[lim.joint].clone();
            let (_, qp) = self.joint_frame(&joint, true);
            let (_, qc) = self.joint_frame(&joint, false);
            let rel = qp.inverse() * qc;
            let (angle, gw) = match joint.kind {
                JointKind::Ball => {
                    let ang = euler_xyz_angles(rel.to_rotation_matrix().matrix());
                    let e = euler_xyz_rate_matrix(ang);
                    match e.try_inverse() {
                        Some(inv) => {
                            let row = inv.row(lim.dof).transpose();
                            (ang[lim.dof], qp * row)
                        }
                        None => (ang[lim.dof], Vector3::zeros()),
                    }
                }
                JointKind::Revolute { axis } => {
                    let u = v3(axis);
                    (revolute_angle(&rel, &u), qp * u)
                }
            };
            let bp = &self.bodies[joint.parent];
            let bc = &self.bodies[joint.child];
            let (wp, wc) = (bp.rot * bp.w, bc.rot * bc.w);
            let mut known = 0.0;
            let row = &mut self.rows[lim.row];
            if bp.dof.is_some() {
                let ang = -(bp.rot.inverse() * gw);
                row.g[0] = [0.0, 0.0, 0.0, ang.x, ang.y, ang.z];
            } else {
                known -= gw.dot(&wp);
            }
            if bc.dof.is_some() {
                let ang = bc.rot.inverse() * gw;
                row.g[1] = [0.0, 0.0, 0.0, ang.x, ang.y, ang.z];
            } else {
                known += gw.dot(&wc);
            }
            let [lo, hi] = joint.limits[lim.dof];
            let target = |bound: f64| {
                let gap = bound - angle;
                if (bound == lo && angle >= lo) || (bound == hi && angle <= hi) {
                    gap / h
                } else {
                    zeta * gap / h
                }
            };
            let l = &mut self.limits[li];
            l.angle = angle;
            l.target_low = target(lo) - known;
            l.target_high = target(hi) - known;
            if l.state == LimitState::Inactive && angle < lo {
                l.state = LimitState::Lower;
            }
            if l.state == LimitState::Inactive && angle > hi {
                l.state = LimitState::Upper;
            }
            // Leave a limit that the joint has moved away from.
            if (l.state == LimitState::Lower && angle > lo + 0.05)
                || (l.state == LimitState::Upper && angle < hi - 0.05)
            {
                l.state = LimitState::Inactive;
            }
            Self::apply_limit_state(&mut self.rows[l.row], l);
        }
        worst
    }

    fn apply_limit_state(row: &mut Row, l: &Limit) {
        match l.state {
            LimitState::Inactive => {
                row.active = false;
                row.rhs = 0.0;
            }
            LimitState::Lower => {
                row.active = true;
                row.rhs = l.target_low;
            }
            LimitState::Upper => {
                row.active = true;
                row.rhs = l.target_high;
            }
        }
    }

    /// Writes the constraint rows' values into the assembled matrix.
    fn write_rows(&mut self) {
        let Some(asm) = self.asm.as_mut() else { return };
        let values = asm.matrix_mut().values_mut();
        for row in &self.rows {
            for s in 0..2 {
                if row.sides[s].is_some() {
                    for c in 0..6 {
                        values[row.slots[s][c]] = if row.active { row.g[s][c] } else { 0.0 };
                    }
                }
            }
            values[row.diag] = if row.active { -1e-12 } else { -1.0 };
        }
    }

    fn row_dot(&self, row: &Row, v: &[f64]) -> f64 {
        let mut s = 0.0;
        for k in 0..2 {
            if let Some((_, dof)) = row.sides[k] {
                for c in 0..6 {
                    s += row.g[k][c] * v[dof + c];
                }
            }
        }
        s
    }

    /// Solves the assembled KKT system for `rhs`, into `sol`.
    fn solve(
        &mut self,
        rhs: &[f64],
        sol: &mut [f64],
        refactor: bool,
        report: &mut StepReport,
    ) -> Result<(), RuntimeError> {
        let (Some(asm), Some(ldlt)) = (self.asm.as_ref(), self.ldlt.as_mut()) else {
            return Ok(());
        };
        let (tol, budget) = match self.options.linear_solver {
            LinearSolver::Direct => (1e-8, 20),
            LinearSolver::StaleFactor {
                max_iterations,
                tolerance,
                ..
            } => (tolerance, max_iterations),
        };
        let mut fresh = false;
        if refactor || !ldlt.is_factored() {
            let t = Instant::now();
            ldlt.factorize(asm.matrix())?;
            report.factor_seconds += t.elapsed().as_secs_f64();
            report.factorizations += 1;
            self.steps_since_factor = 0;
            fresh = true;
            self.node_rot_factor.copy_from_slice(&self.node_rot);
            for (f, b) in self.body_rot_factor.iter_mut().zip(&self.bodies) {
                *f = b.rot.to_rotation_matrix().into_inner();
            }
        }
        let t = Instant::now();
        // A fresh factor: one triangular solve (GMRES then only checks the residual, one
        // product, and polishes if regularised pivots made it inexact).
        if fresh {
            sol.copy_from_slice(rhs);
            ldlt.solve_in_place(sol);
        } else {
            sol.iter_mut().for_each(|s| *s = 0.0);
        }
        let mut info = if fresh || !self.options.warp_stale_factor {
            gmres(asm.matrix(), rhs, sol, ldlt, tol, 30, budget)
        } else {
            let q: Vec<Matrix3<f64>> = self
                .free
                .iter()
                .map(|&p| self.node_rot[p] * self.node_rot_factor[p].transpose())
                .collect();
            let body_q: Vec<(usize, Matrix3<f64>)> = self
                .bodies
                .iter()
                .zip(&self.body_rot_factor)
                .filter_map(|(b, then)| {
                    b.dof.map(|d| {
                        (
                            d,
                            b.rot.to_rotation_matrix().into_inner() * then.transpose(),
                        )
                    })
                })
                .collect();
            let mut pre = Warped {
                ldlt: &mut *ldlt,
                q: &q,
                body_q: &body_q,
                tmp: Vec::new(),
            };
            gmres(asm.matrix(), rhs, sol, &mut pre, tol, 30, budget)
        };
        report.linear_iterations += info.iterations;
        if !info.converged && !fresh {
            report.solve_seconds += t.elapsed().as_secs_f64();
            let tf = Instant::now();
            ldlt.factorize(asm.matrix())?;
            report.factor_seconds += tf.elapsed().as_secs_f64();
            report.factorizations += 1;
            self.steps_since_factor = 0;
            let t = Instant::now();
            sol.iter_mut().for_each(|s| *s = 0.0);
            info = gmres(asm.matrix(), rhs, sol, ldlt, tol.min(1e-10), 30, 20);
            report.linear_iterations += info.iterations;
            report.solve_seconds += t.elapsed().as_secs_f64();
        } else {
            report.solve_seconds += t.elapsed().as_secs_f64();
        }
        report.linear_residual = report.linear_residual.max(info.relative_residual);
        if !info.converged || sol.iter().any(|s| !s.is_finite()) {
            return Err(RuntimeError::LinearNotConverged {
                residual: info.relative_residual,
            });
        }
        Ok(())
    }

    /// Sets positions from the start-of-step state and the velocity iterate:
    /// `x = x₀ ⊕ h [(1 − θ) v₀ + θ v]`.
    fn advance_positions(&mut self, h: f64, theta: f64) {
        for p in 0..self.x.len() {
            self.x[p] = self.x0[p] + (self.v0[p] * (1.0 - theta) + self.v[p] * theta) * h;
        }
        for (b, b0) in self.bodies.iter_mut().zip(&self.bodies0) {
            if b.dof.is_none() {
                continue;
            }
            b.pos = b0.pos + (b0.v * (1.0 - theta) + b.v * theta) * h;
            b.rot = b0.rot * exp_map(&((b0.w * (1.0 - theta) + b.w * theta) * h));
        }
        #[cfg(feature = "fem")]
        if !self.pieces.is_empty() {
            for p in &mut self.pieces {
                for k in 0..p.values.len() {
                    p.q[k] = p.q0[k] + (p.qd0[k] * (1.0 - theta) + p.qd[k] * theta) * h;
                }
            }
            self.sync_pieces();
        }
    }

    /// Stamps the rotational geometric stiffness of a force `f` (body frame; fixed in the
    /// world) acting at offset `s` (body frame, from the centre of mass) on the dynamic body
    /// whose unknowns start at `dof`: the torque `s × Rᵀ f` changes with the rotation `δθ` as
    /// `[s]× [Rᵀ f]× δθ`; the positive part of its symmetric part
    /// ([`crate::math::clamped_lever_stiffness`]) goes into the angular block (and `K δ`).
    fn stamp_lever(
        &mut self,
        dof: usize,
        s: &Vector3<f64>,
        f: &Vector3<f64>,
        asm: &mut Assembly,
        hth: f64,
        delta: Option<&[f64]>,
    ) {
        let k = crate::math::clamped_lever_stiffness(s, f);
        for r in 0..3 {
            for c in 0..=r {
                asm.add(dof + 3 + r, dof + 3 + c, hth * hth * k[(r, c)]);
            }
        }
        if let Some(dl) = delta {
            let kd = k * Vector3::new(dl[dof + 3], dl[dof + 4], dl[dof + 5]);
            for c in 0..3 {
                self.kd[dof + 3 + c] += kd[c];
            }
        }
    }

    /// The state was changed from outside: the cached start-of-step forces and the energy
    /// baseline no longer hold.
    fn invalidate(&mut self) {
        self.force0_valid = false;
        self.last_energy = None;
    }

    /// The state itself was set from outside: as [`World::invalidate`], and BDF2's previous
    /// state no longer precedes it.
    fn state_set(&mut self) {
        self.invalidate();
        self.history = None;
    }

    fn restore(&mut self) {
        self.x.copy_from_slice(&self.x0);
        self.v.copy_from_slice(&self.v0);
        self.bodies.clone_from(&self.bodies0);
        #[cfg(feature = "fem")]
        if !self.pieces.is_empty() {
            for p in &mut self.pieces {
                p.q.clone_from(&p.q0);
                p.qd.clone_from(&p.qd0);
            }
            self.sync_pieces();
        }
        self.force0_valid = false;
    }

    /// Advances the world by `dt` seconds.
    pub fn step(&mut self, dt: f64) -> Result<StepReport, RuntimeError> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(RuntimeError::Input(format!(
                "time step {dt} (must be positive)"
            )));
        }
        let mut report = StepReport::default();
        let ta = Instant::now();
        // BDF2: backward Euler over ⅔ dt from the shifted start (`bdf2.rs`), once there is a
        // previous step of the same length.
        let mut h = dt;
        if self.options.integrator == Integrator::Bdf2 {
            let mut start = self.spare.take().unwrap_or_default();
            self.snapshot_into(&mut start, dt);
            let prev = self.history.take();
            if let Some(p) = prev.as_ref().filter(|p| (p.dt - dt).abs() <= 1e-9 * dt) {
                self.shift_to_bdf2_start(p);
                h = 2.0 * dt / 3.0;
            }
            self.history = prev;
            self.step_start = Some(start);
        }
        let theta = self.options.integrator.theta();
        let hth = h * theta;

        // Start of step: forces at (x₀, v₀) (trapezoidal), saved state.
        if theta < 1.0 && !self.force0_valid {
            self.evaluate(None, true, None);
            self.force0.copy_from_slice(&self.force);
        }
        let energy0 = self.energy;
        self.x0.copy_from_slice(&self.x);
        self.v0.copy_from_slice(&self.v);
        self.bodies0.clone_from(&self.bodies);
        #[cfg(feature = "fem")]
        for p in &mut self.pieces {
            p.q0.clone_from(&p.q);
            p.qd0.clone_from(&p.qd);
        }
        let closed_before = self.is_closed();

        // Kinematic bodies and activations at the end of the step.
        let t1 = self.time + dt;
        self.pose_kinematic(t1, Some(h));
        self.update_activations(t1);
        let closed = closed_before && self.is_closed();
        // The constraint rows' known velocities used the kinematic bodies' previous
        // velocities; rebuild them with the step's ones (geometry stays at x₀).
        {
            let kin: Vec<Rigid> = self.bodies.clone();
            let saved = std::mem::replace(&mut self.bodies, self.bodies0.clone());
            for (b, k) in self.bodies.iter_mut().zip(&kin) {
                if b.motion == Motion::Kinematic {
                    b.v = k.v;
                    b.w = k.w;
                }
            }
            report.joint_error = self.build_rows(h);
            self.bodies = saved;
        }
        report.assemble_seconds += ta.elapsed().as_secs_f64();

        let n = self.ndof + self.rows.len();
        let mut rhs = vec![0.0; n];
        let mut sol = vec![0.0; n];
        let refactor_every = match self.options.linear_solver {
            LinearSolver::Direct => 1,
            LinearSolver::StaleFactor { refactor_every, .. } => refactor_every.max(1),
        };
        let mut refactor = self.steps_since_factor + 1 >= refactor_every;
        let iterations = 1 + self.options.newton_iterations;
        let mut converged = false;
        for it in 0..iterations {
            let ta = Instant::now();
            // The first linearization is at the start-of-step state (x₀, v₀), Baraff &
            // Witkin's one linearized solve, with the stiffness term `K δ`, `δ = h v₀`,
            // moving it to the consistent point; later iterations at the iterate. (A first
            // linearization at x₀ + h v₀ lets trapezoidal ringing feed on itself.)
            let first = it == 0;
            let delta = if first {
                let mut d = self.velocity_vector();
                d.iter_mut().for_each(|x| *x *= h);
                Some(d)
            } else {
                self.advance_positions(h, theta);
                None
            };
            let mut asm = self.asm.take();
            if let Some(a) = asm.as_mut() {
                a.begin();
                // Without an end-of-step evaluation, the first one (at the start state, the
                // end of the previous step) gives the energy for the check.
                let energy = first && !self.options.end_of_step_evaluation;
                self.evaluate(Some((a, hth)), energy, delta.as_deref());
                if energy {
                    if let Some((e0, closed_prev)) = self.last_energy
                        && closed_prev
                        && closed
                    {
                        report.energy_growth = energy_excess(&e0, &self.energy);
                    }
                    self.last_energy = Some((self.energy, closed));
                }
                // The constraint rows: replayed as zeros, written below.
                for row in &self.rows {
                    for _ in row.sides.iter().flatten() {
                        for _ in 0..6 {
                            a.add(0, 0, 0.0);
                        }
                    }
                    a.add(0, 0, 0.0);
                }
                a.end()?;
            } else {
                self.evaluate(None, false, None);
            }
            self.asm = asm;
            // Residual R = h [(1 − θ) f₀ + θ f] − M (v − v₀) + gyroscopic.
            for i in 0..self.free.len() {
                let p = self.free[i];
                let m = self.mass[p];
                for c in 0..3 {
                    let d = self.pdof(p) + c;
                    rhs[d] = h * ((1.0 - theta) * self.force0[d] + theta * self.force[d])
                        - m * (self.v[p][c] - self.v0[p][c]);
                    if first {
                        rhs[d] -= hth * self.kd[d];
                    }
                }
            }
            for (b, b0) in self.bodies.iter().zip(&self.bodies0) {
                let Some(dof) = b.dof else { continue };
                let wt = b0.w * (1.0 - theta) + b.w * theta;
                let gyro = -wt.cross(&(b.inertia * wt));
                let dl = (b.v - b0.v) * b.mass;
                let da = b.inertia * (b.w - b0.w);
                for c in 0..3 {
                    let d = dof + c;
                    rhs[d] = h * ((1.0 - theta) * self.force0[d] + theta * self.force[d]) - dl[c];
                    let d = dof + 3 + c;
                    rhs[d] = h * ((1.0 - theta) * self.force0[d] + theta * self.force[d] + gyro[c])
                        - da[c];
                }
                if first {
                    for c in 0..6 {
                        rhs[dof + c] -= hth * self.kd[dof + c];
                    }
                }
            }
            #[cfg(feature = "fem")]
            for p in &self.pieces {
                for k in 0..p.modes() {
                    let d = p.qdof + k;
                    rhs[d] = h * ((1.0 - theta) * self.force0[d] + theta * self.force[d])
                        - (p.qd[k] - p.qd0[k]);
                    if first {
                        rhs[d] -= hth * self.kd[d];
                    }
                }
            }
            report.assemble_seconds += ta.elapsed().as_secs_f64();
            let vel = self.velocity_vector();
            // Active set over the limit rows.
            for pass in 0..self.options.max_limit_passes.max(1) {
                self.write_rows();
                for (r, row) in self.rows.iter().enumerate() {
                    rhs[self.ndof + r] = if row.active {
                        row.rhs - self.row_dot(row, &vel)
                    } else {
                        0.0
                    };
                }
                // A changed active set changes the matrix: the direct strategy refactors, the
                // stale one lets GMRES absorb the change.
                let direct = self.options.linear_solver == LinearSolver::Direct;
                if let Err(e) = self.solve(
                    &rhs,
                    &mut sol,
                    refactor || (direct && pass > 0),
                    &mut report,
                ) {
                    // Leave the world as it was before the step (BDF2's start is shifted,
                    // later Newton iterations have moved the positions).
                    self.restore_all();
                    return Err(e);
                }
                refactor = false;
                let mut changed = false;
                for li in 0..self.limits.len() {
                    let l = self.limits[li].clone();
                    let row = &self.rows[l.row];
                    let mu = sol[self.ndof + l.row];
                    let mut new_v = vel.clone();
                    for (nv, s) in new_v.iter_mut().zip(&sol[..self.ndof]) {
                        *nv += s;
                    }
                    let rate = self.row_dot(row, &new_v);
                    let state = match l.state {
                        LimitState::Lower if mu > 1e-12 => LimitState::Inactive,
                        LimitState::Upper if mu < -1e-12 => LimitState::Inactive,
                        LimitState::Inactive if rate < l.target_low - 1e-12 => LimitState::Lower,
                        LimitState::Inactive if rate > l.target_high + 1e-12 => LimitState::Upper,
                        s => s,
                    };
                    if state != l.state {
                        changed = true;
                        self.limits[li].state = state;
                        let lim = self.limits[li].clone();
                        Self::apply_limit_state(&mut self.rows[lim.row], &lim);
                    }
                }
                if !changed {
                    break;
                }
            }
            // Update the velocities.
            let mut update: f64 = 0.0;
            for i in 0..self.free.len() {
                let p = self.free[i];
                for c in 0..3 {
                    let dv = sol[self.pdof(p) + c];
                    self.v[p][c] += dv;
                    update = update.max(dv.abs() * hth);
                }
            }
            for b in &mut self.bodies {
                let Some(dof) = b.dof else { continue };
                for c in 0..3 {
                    b.v[c] += sol[dof + c];
                    b.w[c] += sol[dof + 3 + c];
                    // Linear (m) and angular (rad) updates share the tolerance.
                    update = update
                        .max(sol[dof + c].abs() * hth)
                        .max(sol[dof + 3 + c].abs() * hth);
                }
            }
            #[cfg(feature = "fem")]
            for p in &mut self.pieces {
                // Modal coordinates are m·√kg: over √(piece mass) they are node displacements.
                let scale = hth / self.bodies[p.frame].mass.sqrt();
                for k in 0..p.values.len() {
                    let dq = sol[p.qdof + k];
                    p.qd[k] += dq;
                    update = update.max(dq.abs() * scale);
                }
            }
            report.solves = it + 1;
            report.newton_update = update;
            if self.options.newton_iterations > 0 && update <= self.options.newton_tolerance {
                converged = true;
                break;
            }
        }
        // BDF2: the joints' reactions over the step, the last solve's multipliers of the rows
        // that join the joint-frame origins (an impulse over h), for the next step's levers.
        if self.options.integrator == Integrator::Bdf2 {
            for (j, joint) in self.joints.iter().enumerate() {
                if let Some(first) = joint.first_row {
                    let mu = &sol[self.ndof + first..self.ndof + first + 3];
                    self.joint_reaction[j] = Vector3::new(mu[0], mu[1], mu[2]) / h;
                }
            }
        }
        self.advance_positions(h, theta);
        if self.options.post_stabilization && !self.rows.is_empty() {
            self.post_stabilize();
        }
        self.steps_since_factor += 1;
        if self.options.newton_iterations > 0 && !converged && self.options.fail_on_newton {
            let e = RuntimeError::NewtonNotConverged {
                iterations: report.solves,
                update: report.newton_update,
            };
            self.restore_all();
            return Err(e);
        }

        // Checks.
        if let Err(e) = self.check_state() {
            self.restore_all();
            return Err(e);
        }
        self.time = t1;
        if self.options.end_of_step_evaluation {
            let ta = Instant::now();
            self.evaluate(None, true, None);
            self.force0.copy_from_slice(&self.force);
            self.force0_valid = true;
            report.assemble_seconds += ta.elapsed().as_secs_f64();
            if closed {
                report.energy_growth = energy_excess(&energy0, &self.energy);
            }
        } else {
            self.force0_valid = false;
        }
        report.inverted_elements = self.inverted;
        if self.options.fail_on_inversion && self.inverted > 0 {
            let count = self.inverted;
            self.time -= dt;
            self.restore_all();
            return Err(RuntimeError::InvertedElements { count });
        }
        report.active_limits = self
            .limits
            .iter()
            .filter(|l| l.state != LimitState::Inactive)
            .count();
        report.energy = self.energy;
        report.time = self.time;
        if let Some(start) = self.step_start.take() {
            self.spare = self.history.replace(start);
        }
        Ok(report)
    }

    /// The bilateral joint residuals `C(x)` at the current positions, row by row (limit
    /// rows: 0).
    fn joint_residuals(&self, out: &mut [f64]) {
        out.iter_mut().for_each(|c| *c = 0.0);
        for joint in &self.joints {
            let Some(first) = joint.first_row else {
                continue;
            };
            let (pp, qp) = self.joint_frame(joint, true);
            let (pc, qc) = self.joint_frame(joint, false);
            let c = pp - pc;
            for k in 0..3 {
                out[first + k] = c[k];
            }
            if let JointKind::Revolute { axis } = joint.kind {
                let u = v3(axis);
                let a = qp * u;
                let (p1, p2) = perpendiculars(&u);
                out[first + 3] = a.dot(&(qc * p1));
                out[first + 4] = a.dot(&(qc * p2));
            }
        }
    }

    /// Post-stabilisation (Cline & Pai 2003): moves the dynamic bodies by the smallest
    /// correction in the mass metric that cancels the joints' position error to first
    /// order, `δx = M⁻¹ Gᵀ μ` with `(G M⁻¹ Gᵀ) μ = −C(x₁)` (active limit rows keep their
    /// angle: target 0). The rows touch rigid bodies only, so this is a small dense solve;
    /// particles are not moved (the springs bring them along in the next step).
    fn post_stabilize(&mut self) {
        let rows: Vec<usize> = (0..self.rows.len())
            .filter(|&r| self.rows[r].active)
            .collect();
        if rows.is_empty() {
            return;
        }
        let mut c = vec![0.0; self.rows.len()];
        self.joint_residuals(&mut c);
        // M⁻¹ Gᵀ columns, per row: (body, 6 values).
        let minv_g = |row: &Row, s: usize| -> Option<(usize, [f64; 6])> {
            let (body, _) = row.sides[s]?;
            let b = &self.bodies[body];
            let g = row.g[s];
            let lin = Vector3::new(g[0], g[1], g[2]) / b.mass;
            let ang = b.inertia.try_inverse().unwrap_or_else(Matrix3::zeros)
                * Vector3::new(g[3], g[4], g[5]);
            Some((body, [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z]))
        };
        let m = rows.len();
        let mut s = nalgebra::DMatrix::<f64>::zeros(m, m);
        let mut rhs = nalgebra::DVector::<f64>::zeros(m);
        for (a, &ra) in rows.iter().enumerate() {
            rhs[a] = if self.limits.iter().any(|l| l.row == ra) {
                0.0
            } else {
                -c[ra]
            };
            for side in 0..2 {
                let Some((body, mg)) = minv_g(&self.rows[ra], side) else {
                    continue;
                };
                for (b, &rb) in rows.iter().enumerate() {
                    for sb in 0..2 {
                        if self.rows[rb].sides[sb].map(|x| x.0) == Some(body) {
                            let g = self.rows[rb].g[sb];
                            s[(b, a)] += (0..6).map(|k| g[k] * mg[k]).sum::<f64>();
                        }
                    }
                }
            }
        }
        for a in 0..m {
            s[(a, a)] += 1e-12 * (1.0 + s[(a, a)]);
        }
        let Some(mu) = s.clone().cholesky().map(|ch| ch.solve(&rhs)) else {
            return;
        };
        let mut delta: Vec<[f64; 6]> = vec![[0.0; 6]; self.bodies.len()];
        for (a, &ra) in rows.iter().enumerate() {
            for side in 0..2 {
                if let Some((body, mg)) = minv_g(&self.rows[ra], side) {
                    for k in 0..6 {
                        delta[body][k] += mg[k] * mu[a];
                    }
                }
            }
        }
        for (b, d) in self.bodies.iter_mut().zip(&delta) {
            if b.dof.is_some() {
                b.pos += Vector3::new(d[0], d[1], d[2]);
                b.rot *= exp_map(&Vector3::new(d[3], d[4], d[5]));
            }
        }
    }

    /// Restores the start-of-step state, kinematic bodies included.
    fn restore_all(&mut self) {
        self.restore();
        if let Some(start) = self.step_start.take() {
            self.put_back(&start);
        }
        self.update_activations(self.time);
    }

    fn is_closed(&self) -> bool {
        self.bodies.iter().all(|b| {
            b.motion != Motion::Kinematic
                || (b.v.norm_squared() == 0.0 && b.w.norm_squared() == 0.0)
        }) && self.activation.iter().all(|&a| a == 0.0)
            && self.external.is_empty()
            && self.external_nodes.is_empty()
    }

    /// The first unknown of particle `p` (one of `free`: not a node of a reduced piece).
    #[inline]
    fn pdof(&self, p: usize) -> usize {
        self.dof_of[p]
    }

    /// Refuses to set the state of a node of a reduced piece (its motion is its piece's).
    fn settable(&self, particle: usize) -> Result<(), RuntimeError> {
        if let Some(Some((piece, _))) = self.reduced_owner.get(particle) {
            return Err(RuntimeError::Input(format!(
                "particle {particle} is a node of reduced FE piece {piece} (Options::reduced_modes): \
                 its position and velocity follow the piece's frame and modes"
            )));
        }
        Ok(())
    }

    fn velocity_vector(&self) -> Vec<f64> {
        let mut v = vec![0.0; self.ndof];
        for i in 0..self.free.len() {
            let p = self.free[i];
            for c in 0..3 {
                v[self.pdof(p) + c] = self.v[p][c];
            }
        }
        for b in &self.bodies {
            if let Some(dof) = b.dof {
                for c in 0..3 {
                    v[dof + c] = b.v[c];
                    v[dof + 3 + c] = b.w[c];
                }
            }
        }
        #[cfg(feature = "fem")]
        for p in &self.pieces {
            v[p.qdof..p.qdof + p.qd.len()].copy_from_slice(&p.qd);
        }
        v
    }

    fn check_state(&self) -> Result<(), RuntimeError> {
        let mut speed: f64 = 0.0;
        let finite = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite());
        for (x, v) in self.x.iter().zip(&self.v) {
            if !finite(x) || !finite(v) {
                return Err(RuntimeError::NonFinite);
            }
            speed = speed.max(v.norm());
        }
        for b in &self.bodies {
            if !finite(&b.pos)
                || !finite(&b.v)
                || !finite(&b.w)
                || !b.rot.coords.iter().all(|c| c.is_finite())
            {
                return Err(RuntimeError::NonFinite);
            }
            if b.dof.is_some() {
                speed = speed.max(b.v.norm());
            }
        }
        #[cfg(feature = "fem")]
        if self
            .pieces
            .iter()
            .any(|p| p.q.iter().chain(&p.qd).any(|x| !x.is_finite()))
        {
            return Err(RuntimeError::NonFinite);
        }
        if speed > self.options.max_speed {
            return Err(RuntimeError::Exploded {
                speed,
                limit: self.options.max_speed,
            });
        }
        Ok(())
    }
}

/// Where a chunk of FE elements writes: generalized forces, node rotation sums, `K δ`.
#[cfg(feature = "fem")]
struct FeOut<'a> {
    force: &'a mut [f64],
    node_rot: Option<&'a mut [Matrix3<f64>]>,
    kd: &'a mut [f64],
}

/// The second thread's buffers, kept between steps.
#[cfg(feature = "fem")]
#[derive(Debug)]
struct FeThread {
    part: nape_linalg::AssemblyPart,
    force: Vec<f64>,
    node_rot: Vec<Matrix3<f64>>,
    kd: Vec<f64>,
    scratch: ElementEval,
}

/// Evaluates a run of FE elements: forces (elastic and Rayleigh β) into `out.force`, with
/// an adder also the blocks of `(hθ)² K + hθ C` and, with `delta`, `K δ`; returns the
/// inverted elements and the strain energy.
#[cfg(feature = "fem")]
#[allow(clippy::too_many_arguments)]
fn fe_chunk<A: Adder>(
    elements: &[FeElem],
    x: &[Vector3<f64>],
    v: &[Vector3<f64>],
    mut asm: Option<(&mut A, f64)>,
    energy: bool,
    delta: Option<&[f64]>,
    mut out: FeOut<'_>,
    eval: &mut ElementEval,
) -> (usize, f64) {
    let mut inverted = 0;
    let mut potential = 0.0;
    let mut xs = [Point3::origin(); fem::MAX_NODES];
    let mut vs = [Vector3::zeros(); fem::MAX_NODES];
    let mut damp = [Vector3::zeros(); fem::MAX_NODES];
    // Velocities and the `K δ` term's displacements in the element's rotated frame.
    let mut rv = [Vector3::zeros(); fem::MAX_NODES];
    let mut rd = [Vector3::zeros(); fem::MAX_NODES];
    let mut kv = [Vector3::zeros(); fem::MAX_NODES];
    for e in elements {
        let n = e.element.kind().node_count();
        for k in 0..n {
            let i = e.nodes[k] as usize;
            xs[k] = Point3::from(x[i]);
            vs[k] = v[i];
        }
        // Forces and rotation only: the tangent `R K Rᵀ` is applied and assembled below in
        // the rotated frame, lower blocks only (it is symmetric).
        e.element.corotated_force(&xs[..n], eval);
        if eval.inverted() {
            inverted += 1;
        }
        let rot = eval.rotation;
        let rt = rot.transpose();
        if let Some(r) = out.node_rot.as_deref_mut() {
            for k in 0..n {
                r[e.nodes[k] as usize] += rot;
            }
        }
        if asm.is_some() {
            // Rayleigh β R K Rᵀ v (α M is per particle), and R K Rᵀ δ, as R Σ K (Rᵀ ·).
            let beta = e.rayleigh.beta;
            for k in 0..n {
                rv[k] = rt * vs[k];
            }
            if let Some(dl) = delta {
                for k in 0..n {
                    let d = e.dofs[k] as usize;
                    rd[k] = rt * Vector3::new(dl[d], dl[d + 1], dl[d + 2]);
                }
            }
            e.element.apply_stiffness(&rv[..n], &mut kv[..n]);
            for i in 0..n {
                damp[i] = -(rot * kv[i]) * beta;
            }
            if delta.is_some() {
                e.element.apply_stiffness(&rd[..n], &mut kv[..n]);
                for i in 0..n {
                    let di = e.dofs[i] as usize;
                    let kd = rot * kv[i];
                    for c in 0..3 {
                        out.kd[di + c] += kd[c];
                    }
                }
            }
        } else {
            let rayleigh = Rayleigh {
                alpha: 0.0,
                beta: e.rayleigh.beta,
            };
            e.element
                .damping(&rot, &vs[..n], rayleigh, &mut damp[..n], None);
        }
        if energy {
            let rest = e.element.rest_positions();
            for k in 0..n {
                let y = rt * xs[k].coords - rest[k];
                potential += 0.5 * y.dot(&(-(rt * eval.forces[k])));
            }
        }
        for k in 0..n {
            let d = e.dofs[k] as usize;
            let f = eval.forces[k] + damp[k];
            for c in 0..3 {
                out.force[d + c] += f[c];
            }
        }
        if let Some((a, hth)) = asm.as_mut() {
            // h² K + h β K, rotated: (h² + h β) R K Rᵀ.
            let scale = *hth * *hth + *hth * e.rayleigh.beta;
            e.element
                .rotated_stiffness_blocks(&rot, scale, |i, j, blk| {
                    let (di, dj) = (e.dofs[i] as usize, e.dofs[j] as usize);
                    if i == j {
                        for r in 0..3 {
                            for c in 0..=r {
                                a.add(di + r, di + c, blk[(r, c)]);
                            }
                        }
                    } else {
                        for r in 0..3 {
                            for c in 0..3 {
                                a.add(di + r, dj + c, blk[(r, c)]);
                            }
                        }
                    }
                });
        }
    }
    (inverted, potential)
}

/// The energy gained from `e0` to `e1` beyond the tolerance (1e-6 of the energies' scale),
/// if any.
fn energy_excess(e0: &Energy, e1: &Energy) -> Option<f64> {
    let scale = e0.kinetic + e0.potential.abs() + e1.kinetic;
    let excess = e1.total() - e0.total() - 1e-6 * scale - 1e-12;
    (excess > 0.0).then_some(excess)
}

/// The elastic energy of a Peck muscle's passive element at length `l`, J: the integral of
/// `γ f_o min((l − l_o)/(l_max − l_o), 1)` from `l_o` (the active and damping parts are not
/// conservative).
#[cfg(feature = "actuators")]
fn passive_energy(m: &PeckMuscle, l: f64) -> f64 {
    let (lo, lmax) = (m.optimal_length, m.max_length);
    let f = m.passive_fraction * m.max_force;
    if l <= lo {
        0.0
    } else if l < lmax {
        0.5 * f * (l - lo).powi(2) / (lmax - lo)
    } else {
        0.5 * f * (lmax - lo) + f * (l - lmax)
    }
}

/// The angle of `rel` about the unit axis `u` (the twist part of the rotation), in (−π, π].
fn revolute_angle(rel: &UnitQuaternion<f64>, u: &Vector3<f64>) -> f64 {
    let q = rel.quaternion();
    let s = q.imag().dot(u);
    2.0 * s.atan2(q.w)
}

#[cfg(test)]
mod tests {
    #[cfg(not(all(feature = "fem", feature = "actuators", feature = "skin")))]
    #[test]
    fn models_with_left_out_parts_are_refused() {
        // The sample model has FE bodies, actuators and simulated skin vertices.
        let model = nape_format::sample::sample_model();
        let err = super::World::new(&model, super::Options::default())
            .expect_err("a left-out part is refused");
        assert!(matches!(err, super::RuntimeError::Unsupported(_)), "{err}");
    }

    #[test]
    fn a_rigid_model_steps_in_every_configuration() {
        let mut model = nape_format::sample::sample_model();
        model.fe_bodies.clear();
        model.actuators.clear();
        model.springs = Default::default();
        model.skin = Default::default();
        model.anchors.clear();
        if let Some(s) = model.scene.as_mut() {
            s.activation_tracks.clear();
        }
        let mut world = super::World::new(&model, super::Options::default()).expect("rigid");
        for _ in 0..10 {
            world.step(1.0 / 60.0).expect("step");
        }
        assert_eq!(world.particle_count(), 0);
    }
}
