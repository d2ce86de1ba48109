//! BDF2 as a backward Euler step from a shifted start ([`crate::Integrator::Bdf2`]).
//!
//! The second-order backward differentiation formula with a constant step `h`,
//! `x₁ − ⁴⁄₃ x₀ + ⅓ x₋₁ = ⅔ h v₁` and `M (v₁ − ⁴⁄₃ v₀ + ⅓ v₋₁) = ⅔ h f(x₁, v₁)`, is backward
//! Euler with the step `h' = ⅔ h` from the start `x̂ = x₀ + (x₀ − x₋₁) / 3`,
//! `v̂ = v₀ + (v₀ − v₋₁) / 3`. So the stepper shifts the state to `(x̂, v̂)` and runs its
//! backward Euler step of length `h'`: the linearization, the constraint rows, the limits and
//! post-stabilisation stay as they are. Rigid rotations shift along the exponential map
//! (`R̂ = R₀ exp(log(R₋₁ᵀ R₀) / 3)`); body-frame angular velocities and modal coordinates
//! shift like the particles. Kinematic bodies shift too, so that their finite-difference
//! velocity over `h'` to the end pose is BDF2's `(3 x₁ − 4 x₀ + x₋₁) / (2 h)`.
//!
//! The first step, a step of another length, and the first step after the state was set
//! from outside have no usable history and are plain backward Euler steps.

use nalgebra::{UnitQuaternion, Vector3};

use super::World;
use crate::math::{exp_map, log_map};

/// A body's position, rotation, velocity and body-frame angular velocity.
type BodyState = (
    Vector3<f64>,
    UnitQuaternion<f64>,
    Vector3<f64>,
    Vector3<f64>,
);

/// The state at the start of the last completed step, and that step's length.
#[derive(Clone, Debug, Default)]
pub(super) struct History {
    /// Length of the step that followed this state, s.
    pub dt: f64,
    x: Vec<Vector3<f64>>,
    v: Vec<Vector3<f64>>,
    /// Per body: position, rotation, velocity, angular velocity.
    bodies: Vec<BodyState>,
    /// Per reduced piece: modal coordinates and their rates.
    #[cfg_attr(not(feature = "fem"), allow(dead_code))]
    modes: Vec<(Vec<f64>, Vec<f64>)>,
}

/// `a + (a − b) / 3`.
fn shifted(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    a + (a - b) / 3.0
}

impl World {
    /// The current state into `h` (its buffers reused), as the history of a step of length
    /// `dt` about to start.
    pub(super) fn snapshot_into(&self, h: &mut History, dt: f64) {
        h.dt = dt;
        h.x.clone_from(&self.x);
        h.v.clone_from(&self.v);
        h.bodies.clear();
        h.bodies
            .extend(self.bodies.iter().map(|b| (b.pos, b.rot, b.v, b.w)));
        #[cfg(feature = "fem")]
        {
            h.modes.resize(self.pieces.len(), Default::default());
            for (m, p) in h.modes.iter_mut().zip(&self.pieces) {
                m.0.clone_from(&p.q);
                m.1.clone_from(&p.qd);
            }
        }
    }

    /// Puts back a state taken by [`World::snapshot`].
    pub(super) fn put_back(&mut self, s: &History) {
        self.x.copy_from_slice(&s.x);
        self.v.copy_from_slice(&s.v);
        for (b, &(pos, rot, v, w)) in self.bodies.iter_mut().zip(&s.bodies) {
            (b.pos, b.rot, b.v, b.w) = (pos, rot, v, w);
        }
        #[cfg(feature = "fem")]
        if !self.pieces.is_empty() {
            for (p, (q, qd)) in self.pieces.iter_mut().zip(&s.modes) {
                p.q.clone_from(q);
                p.qd.clone_from(qd);
            }
            self.sync_pieces();
        }
        self.force0_valid = false;
    }

    /// Shifts the state to BDF2's backward Euler start `x₀ + (x₀ − x₋₁) / 3` (and the same
    /// for velocities), `prev` being the state one step back.
    pub(super) fn shift_to_bdf2_start(&mut self, prev: &History) {
        for i in 0..self.free.len() {
            let p = self.free[i];
            self.x[p] = shifted(&self.x[p], &prev.x[p]);
            self.v[p] = shifted(&self.v[p], &prev.v[p]);
        }
        for (b, (pos, rot, v, w)) in self.bodies.iter_mut().zip(&prev.bodies) {
            if b.motion == nape_format::Motion::Static {
                continue;
            }
            b.pos = shifted(&b.pos, pos);
            b.rot *= exp_map(&(log_map(&(rot.inverse() * b.rot)) / 3.0));
            if b.dof.is_some() {
                b.v = shifted(&b.v, v);
                b.w = shifted(&b.w, w);
            }
        }
        #[cfg(feature = "fem")]
        if !self.pieces.is_empty() {
            for (p, (q, qd)) in self.pieces.iter_mut().zip(&prev.modes) {
                for k in 0..p.q.len() {
                    p.q[k] += (p.q[k] - q[k]) / 3.0;
                    p.qd[k] += (p.qd[k] - qd[k]) / 3.0;
                }
            }
            self.sync_pieces();
        }
        self.force0_valid = false;
    }
}
