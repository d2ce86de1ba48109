//! Small rotation helpers shared by the stepper: cross-product matrices, the exponential
//! and logarithm maps, and the joints' Euler-angle parameterisation.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// `[a]×`, the cross-product matrix: `[a]× b = a × b`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// The rotation `exp([φ]×)` as a unit quaternion.
pub fn exp_map(phi: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(*phi)
}

/// The rotation vector `φ` with `exp([φ]×) = q`, `|φ| ≤ π`.
pub fn log_map(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    q.scaled_axis()
}

/// A quaternion from the format's `[w, x, y, z]`.
pub fn quat(wxyz: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        wxyz[0], wxyz[1], wxyz[2], wxyz[3],
    ))
}

/// The format's `[w, x, y, z]` of a quaternion.
pub fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// `R = Rx(a) Ry(b) Rz(c)` (intrinsic X-Y′-Z″, the joints' convention).
pub fn euler_xyz(a: [f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a[0])
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), a[1])
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a[2])
}

/// The angles `(a, b, c)` with `R = Rx(a) Ry(b) Rz(c)`, `b ∈ [−π/2, π/2]`.
pub fn euler_xyz_angles(r: &Matrix3<f64>) -> [f64; 3] {
    let b = r[(0, 2)].clamp(-1.0, 1.0).asin();
    let a = (-r[(1, 2)]).atan2(r[(2, 2)]);
    let c = (-r[(0, 1)]).atan2(r[(0, 0)]);
    [a, b, c]
}

/// The matrix `E(a, b)` mapping Euler-angle rates to the angular velocity of `R` expressed
/// in the outer (parent) frame: `ω = E [ȧ, ḃ, ċ]ᵀ`, columns `e_x`, `Rx(a) e_y`,
/// `Rx(a) Ry(b) e_z`.
pub fn euler_xyz_rate_matrix(a: [f64; 3]) -> Matrix3<f64> {
    let rx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a[0]);
    let ry = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), a[1]);
    Matrix3::from_columns(&[Vector3::x(), rx * Vector3::y(), rx * (ry * Vector3::z())])
}

/// Two unit vectors completing the unit `axis` to a right-handed orthonormal basis.
pub fn perpendiculars(axis: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if axis.x.abs() < 0.6 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let p = axis.cross(&helper).normalize();
    let q = axis.cross(&p);
    (p, q)
}

/// The positive part of `G = (s · f) I − (f sᵀ + s fᵀ) / 2` in closed form.
///
/// `G` is `s · f` along `s × f` and, in the plane of `s` and `f`, `(s · f ∓ |s| |f|) / 2`
/// along `ŝ ± f̂`. For `s · f ≥ 0` only the `ŝ + f̂` eigenvalue is negative and is taken out;
/// otherwise only the `ŝ − f̂` one is positive and is all that is kept. Either direction has
/// length at least √2 there, so the form is well conditioned for parallel and antiparallel
/// `s` and `f` too. It costs a tenth of a 3 × 3 symmetric eigendecomposition, which took an
/// eighth of a reduced step on the BodyParts3D neck (docs/runtime.md).
pub fn clamped_lever_stiffness(s: &Vector3<f64>, f: &Vector3<f64>) -> Matrix3<f64> {
    let (ls, lf) = (s.norm(), f.norm());
    if ls == 0.0 || lf == 0.0 {
        return Matrix3::zeros();
    }
    let (sh, fh) = (s / ls, f / lf);
    let sf = s.dot(f);
    if sf >= 0.0 {
        let w = (sh + fh).normalize();
        let g = Matrix3::identity() * sf - (f * s.transpose() + s * f.transpose()) * 0.5;
        g - w * w.transpose() * (0.5 * (sf - ls * lf))
    } else {
        let u = (sh - fh).normalize();
        u * u.transpose() * (0.5 * (sf + ls * lf))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_angles_round_trip_and_rates_match_differences() {
        let a = [0.3, -0.4, 1.1];
        let r = euler_xyz(a).to_rotation_matrix().into_inner();
        let back = euler_xyz_angles(&r);
        for i in 0..3 {
            assert!((back[i] - a[i]).abs() < 1e-12);
        }
        let rate = Vector3::new(0.7, -0.2, 0.5);
        let h = 1e-7;
        let a2 = [a[0] + h * rate.x, a[1] + h * rate.y, a[2] + h * rate.z];
        let dq = euler_xyz(a2) * euler_xyz(a).inverse();
        let omega = log_map(&dq) / h;
        let want = euler_xyz_rate_matrix(a) * rate;
        assert!((omega - want).norm() < 1e-6, "{omega} vs {want}");
    }

    #[test]
    fn perpendiculars_are_orthonormal_and_right_handed() {
        for axis in [
            Vector3::x(),
            Vector3::y(),
            Vector3::new(1.0, 2.0, 3.0).normalize(),
        ] {
            let (p, q) = perpendiculars(&axis);
            assert!(p.dot(&axis).abs() < 1e-15 && q.dot(&axis).abs() < 1e-15);
            assert!((p.cross(&q) - axis).norm() < 1e-15);
        }
    }

    /// `G`'s positive part by a symmetric eigendecomposition.
    fn eigen_clamp(s: &Vector3<f64>, f: &Vector3<f64>) -> Matrix3<f64> {
        let g = Matrix3::identity() * s.dot(f) - (f * s.transpose() + s * f.transpose()) * 0.5;
        let eig = g.symmetric_eigen();
        (0..3).fold(Matrix3::zeros(), |m, k| {
            let v = eig.eigenvectors.column(k);
            m + v * v.transpose() * eig.eigenvalues[k].max(0.0)
        })
    }

    #[test]
    fn the_closed_form_lever_stiffness_is_the_positive_part_of_g() {
        // Generic directions from a fixed linear congruential sequence, then the special
        // cases: parallel, antiparallel, nearly parallel, orthogonal, zero.
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut cases: Vec<(Vector3<f64>, Vector3<f64>)> = (0..200)
            .map(|_| {
                let s = Vector3::new(next(), next(), next()) * 0.05;
                let f = Vector3::new(next(), next(), next()) * 800.0;
                (s, f)
            })
            .collect();
        let s = Vector3::new(0.01, -0.02, 0.03);
        let tilt = Vector3::new(0.0, 1e-8, 0.0);
        cases.extend([
            (s, s * 1e4),
            (s, -s * 1e4),
            (s, (s + tilt) * 1e4),
            (s, (-s + tilt) * 1e4),
            (s, s.cross(&Vector3::x()) * 1e4),
            (s, Vector3::zeros()),
            (Vector3::zeros(), s),
        ]);
        for (s, f) in cases {
            let (a, b) = (clamped_lever_stiffness(&s, &f), eigen_clamp(&s, &f));
            let scale = s.norm() * f.norm();
            assert!(
                (a - b).norm() <= 1e-9 * scale.max(1e-300),
                "s {s:?} f {f:?}: {a} vs {b}"
            );
            assert!(a.symmetric_eigen().eigenvalues.min() >= -1e-12 * scale);
        }
    }
}
