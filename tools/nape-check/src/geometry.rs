//! Rigid frames, closed-surface distance and containment in a body's frame.

use nalgebra::{Point3, Quaternion, UnitQuaternion, Vector3};
use nape_format::{Body, Pose};
use nape_spatial::ObbTree;

/// A position in metres.
pub(crate) type P = Point3<f64>;

/// A rigid transform from a (possibly slightly non-unit) stored pose.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Frame {
    /// Orientation of the inner frame in the outer frame.
    pub rotation: UnitQuaternion<f64>,
    /// Origin of the inner frame in the outer frame.
    pub translation: Vector3<f64>,
}

/// The unit quaternion of `[w, x, y, z]`, normalised; `None` if it is not finite or zero.
pub(crate) fn rotation(q: [f64; 4]) -> Option<UnitQuaternion<f64>> {
    let q = Quaternion::new(q[0], q[1], q[2], q[3]);
    let n = q.norm();
    (n.is_finite() && n > 0.0).then(|| UnitQuaternion::from_quaternion(q))
}

impl Frame {
    /// The frame of a pose; `None` if it has no usable rotation or translation.
    pub fn of(pose: &Pose) -> Option<Frame> {
        let translation = Vector3::from(pose.translation);
        if !translation.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(Frame {
            rotation: rotation(pose.rotation)?,
            translation,
        })
    }

    /// `self ∘ inner`: the inner pose composed into this frame's outer frame.
    pub fn compose(&self, inner: &Frame) -> Frame {
        Frame {
            rotation: self.rotation * inner.rotation,
            translation: self.rotation * inner.translation + self.translation,
        }
    }

    /// A point of the outer frame in the inner frame.
    pub fn inverse_apply(&self, p: &P) -> P {
        self.rotation.inverse() * (p - self.translation)
    }
}

/// A body's closed surface in its own frame: an OBB tree for distances and the triangles
/// for the winding number.
pub(crate) struct Surface {
    tree: ObbTree,
    vertices: Vec<P>,
    triangles: Vec<[u32; 3]>,
}

/// Why a body has no usable surface.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum NoSurface {
    /// It has no triangles (a violation of the invariant that needs the surface).
    Empty,
    /// A triangle index out of range or a non-finite vertex (violations of `index_range`
    /// and `finite`, reported there).
    Broken,
}

impl Surface {
    /// The surface of `body`, or why it has none.
    pub fn of(body: &Body) -> Result<Surface, NoSurface> {
        if body.surface_triangles.is_empty() {
            return Err(NoSurface::Empty);
        }
        let vertices: Vec<P> = body.surface_vertices.iter().map(|&v| P::from(v)).collect();
        let tree = ObbTree::from_triangles(&vertices, &body.surface_triangles)
            .map_err(|_| NoSurface::Broken)?;
        Ok(Surface {
            tree,
            vertices,
            triangles: body.surface_triangles.clone(),
        })
    }

    /// Unsigned distance from `p` (body frame) to the surface, metres.
    pub fn distance(&self, p: &P) -> f64 {
        self.tree
            .closest_point(p)
            .map_or(f64::INFINITY, |hit| hit.distance)
    }

    /// Whether `p` (body frame) is enclosed: generalised winding number above 1/2 (exact
    /// for closed, outward-oriented surfaces; graceful for small holes). O(triangles).
    pub fn contains(&self, p: &P) -> bool {
        winding_number(p, &self.vertices, &self.triangles) > 0.5
    }
}

/// Generalised winding number of a triangle soup around `p` (the sum of the triangles'
/// signed solid angles over 4π; Van Oosterom & Strackee's formula): 1 inside a closed
/// outward-oriented surface, 0 outside.
pub(crate) fn winding_number(p: &P, vertices: &[P], triangles: &[[u32; 3]]) -> f64 {
    let mut sum = 0.0;
    for t in triangles {
        let (Some(a), Some(b), Some(c)) = (
            vertices.get(t[0] as usize),
            vertices.get(t[1] as usize),
            vertices.get(t[2] as usize),
        ) else {
            continue;
        };
        let (a, b, c) = (a - p, b - p, c - p);
        let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
        let num = a.dot(&b.cross(&c));
        let den = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
        sum += 2.0 * num.atan2(den);
    }
    sum / (4.0 * std::f64::consts::PI)
}

/// Intrinsic X-Y′-Z″ Euler angles `(a, b, c)` of `r = Rx(a) Ry(b) Rz(c)`, rad.
pub(crate) fn euler_xyz(r: &UnitQuaternion<f64>) -> [f64; 3] {
    let m = r.to_rotation_matrix();
    let m = m.matrix();
    let b = m[(0, 2)].clamp(-1.0, 1.0).asin();
    let a = (-m[(1, 2)]).atan2(m[(2, 2)]);
    let c = (-m[(0, 1)]).atan2(m[(0, 0)]);
    [a, b, c]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> (Vec<P>, Vec<[u32; 3]>) {
        let v = (0..8)
            .map(|i| P::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64))
            .collect();
        // Outward, counter-clockwise seen from outside.
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let t = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        (v, t)
    }

    #[test]
    fn winding_number_is_one_inside_and_zero_outside() {
        let (v, t) = cube();
        assert!((winding_number(&P::new(0.5, 0.5, 0.5), &v, &t) - 1.0).abs() < 1e-12);
        assert!((winding_number(&P::new(0.9, 0.1, 0.2), &v, &t) - 1.0).abs() < 1e-12);
        assert!(winding_number(&P::new(1.5, 0.5, 0.5), &v, &t).abs() < 1e-12);
        assert!(winding_number(&P::new(-3.0, 7.0, 0.5), &v, &t).abs() < 1e-12);
    }

    #[test]
    fn euler_angles_invert_the_intrinsic_xyz_product() {
        let (a, b, c) = (0.3, -0.4, 1.1);
        let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), b)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), c);
        let e = euler_xyz(&r);
        for (got, want) in e.iter().zip([a, b, c]) {
            assert!((got - want).abs() < 1e-12, "{e:?}");
        }
    }

    #[test]
    fn frames_compose_and_invert() {
        let outer = Frame::of(&Pose {
            translation: [1.0, 2.0, 3.0],
            rotation: [0.5f64.cos(), 0.0, 0.0, 0.5f64.sin()],
        })
        .expect("a pose");
        let p = P::new(0.1, -0.2, 0.3);
        let q = outer.rotation * p + outer.translation;
        assert!((outer.inverse_apply(&q) - p).norm() < 1e-14);
        let inner = Frame::of(&Pose {
            translation: [0.1, -0.2, 0.3],
            rotation: [1.0, 0.0, 0.0, 0.0],
        })
        .expect("a pose");
        // The inner frame's origin, composed, lands where the outer frame maps p.
        assert!((outer.compose(&inner).translation - q.coords).norm() < 1e-14);
        assert!(rotation([0.0; 4]).is_none());
        assert!(rotation([f64::NAN, 0.0, 0.0, 1.0]).is_none());
    }
}
