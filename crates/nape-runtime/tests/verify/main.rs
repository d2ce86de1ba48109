//! Verification of the mechanics kernels (DESIGN §6): patch tests, rigid motions, inverted
//! elements, Jacobians against finite differences, volumes and masses, energy behaviour of
//! implicit integrators, and a cantilever refinement study. Run with `--nocapture` to see
//! the measured figures.
#![allow(clippy::unwrap_used, clippy::needless_range_loop, missing_docs)]

mod bdf2;
mod cantilever;
mod common;
mod cook;
mod fe_energy;
mod inversion;
mod jacobians;
mod mass;
mod oscillator;
mod patch;
mod patch_world;
mod reduced;
mod rigid;
mod statics;
mod world;
