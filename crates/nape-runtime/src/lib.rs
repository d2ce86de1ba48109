//! The mechanics kernels of the nape runtime (DESIGN §2), verified on their own before the
//! baked format and the stepper exist:
//!
//! - [`fem`]: linear isoparametric tet4, wedge6 and hex8 elements in VTK node order, their
//!   rest data (shape-function gradients at Gauss points, volume, stiffness, lumped masses)
//!   and the corotated linear force with its tangents (Müller & Gross 2004), the inversion
//!   fix of Irving, Teran & Fedkiw 2004, and Rayleigh damping;
//! - [`spring`]: two-point line forces, and the paper's spring with strain-rate damping
//!   (Luo et al. 2013, Eq. 8);
//! - [`hill`]: the linearized Hill-type actuator of the paper (Eqs. 1–3), as ArtiSynth's
//!   `PeckAxialMuscle` evaluates it.
//!
//! Every kernel returns its forces together with their exact derivatives, so that an implicit
//! integrator can linearize them. SI units throughout: metres, kilograms, seconds, newtons.
//! Nothing here allocates in the per-step paths, reads files or panics on bad states: an
//! inverted element or a zero-length spring gives finite forces and is reported.

pub mod fem;
pub mod hill;
pub mod math;
pub mod spring;
pub mod world;

pub use world::{Energy, Integrator, LinearSolver, Options, RuntimeError, StepReport, World};
