//! The nape runtime: loads a baked model ([`nape_format::Model`]) and steps it (DESIGN §2,
//! `docs/runtime.md`). [`World`] holds the state — FE nodes and simulated skin vertices as
//! particles, dynamic rigid bodies with body-frame angular velocities, kinematic bodies
//! driven through the joint tree — and [`World::step`] advances it with backward Euler,
//! trapezoidal (Newmark γ = 1/2, β = 1/4) or BDF2, one linearized solve or Newton iterations,
//! joints and joint limits as rows of a KKT system solved by `nape-linalg`; FE pieces can be
//! reduced to a frame and their lowest modes ([`Options::reduced_modes`]).
//!
//! ```
//! use nape_runtime::{Options, World};
//! let model = nape_format::sample::sample_model();
//! let mut world = World::new(&model, Options::default()).expect("the sample steps");
//! world.set_activation(0, 0.3).expect("actuator 0 exists");
//! for _ in 0..10 {
//!     let report = world.step(1.0 / 60.0).expect("a finite, converged step");
//!     assert!(report.energy_growth.is_none() || report.time > 0.0);
//! }
//! let mut skin = Vec::new();
//! world.skin_positions(&mut skin);
//! assert_eq!(skin.len(), model.skin.vertices.len());
//! println!("skull at {:?}", world.body_pose(1).translation);
//! ```
//!
//! The mechanics kernels underneath, verified on their own:
//!
//! - [`fem`]: linear isoparametric tet4, wedge6 and hex8 elements in VTK node order, their
//!   rest data (shape-function gradients at Gauss points, volume, stiffness, lumped masses)
//!   and the corotated linear force with its tangents (Müller & Gross 2004), the inversion
//!   fix of Irving, Teran & Fedkiw 2004, and Rayleigh damping;
//! - [`spring`]: two-point line forces, and the paper's spring with strain-rate damping
//!   (Luo et al. 2013, Eq. 8);
//! - [`hill`]: the linearized Hill-type actuator of the paper (Eqs. 1–3), as ArtiSynth's
//!   `PeckAxialMuscle` evaluates it;
//! - [`math`]: rotation helpers (exponential map, the joints' Euler angles).
//!
//! Every kernel returns its forces together with their exact derivatives, so that an implicit
//! integrator can linearize them. SI units throughout: metres, kilograms, seconds, newtons.
//! Nothing reads files or panics on bad states: an inverted element or a zero-length spring
//! gives finite forces and is reported.

pub mod fem;
pub mod hill;
pub mod math;
pub mod spring;
pub mod world;

pub use world::{Energy, Integrator, LinearSolver, Options, RuntimeError, StepReport, World};
