//! Every analytic Jacobian against central finite differences of its force, at generic
//! states: the consistent corotated tangent, the Rayleigh damping matrix, and the position
//! and velocity Jacobians of springs and Peck muscles.

use nalgebra::{DMatrix, Matrix3, Point3, Vector3};
use nape_runtime::fem::{Element, ElementEval, ElementKind, Rayleigh, Tangent};
use nape_runtime::hill::PeckMuscle;
use nape_runtime::spring::{LineForce, Spring};

use crate::common::{MUSCLE, Rng, reference_element, rotation};

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm().max(f64::MIN_POSITIVE)
}

/// A generic deformed state: rotated by a large angle, each node moved by 15 % of the size.
fn deformed(rest: &[Point3<f64>], rng: &mut Rng, scale: f64) -> Vec<Point3<f64>> {
    let r = rotation(rng.vector(), 1.3);
    rest.iter()
        .map(|p| Point3::from(r * p.coords + rng.vector() * (0.15 * scale)))
        .collect()
}

fn tangent_matrix(eval: &ElementEval, n: usize) -> DMatrix<f64> {
    DMatrix::from_fn(3 * n, 3 * n, |r, c| {
        eval.tangent_block(r / 3, c / 3)[(r % 3, c % 3)]
    })
}

/// −∂f/∂x by central differences of the corotated force.
fn fd_tangent(e: &Element, x: &[Point3<f64>], h: f64) -> DMatrix<f64> {
    let n = e.kind().node_count();
    let mut k = DMatrix::zeros(3 * n, 3 * n);
    let mut eval = ElementEval::default();
    for c in 0..3 * n {
        let mut force = |s: f64| {
            let mut y = x.to_vec();
            y[c / 3][c % 3] += s * h;
            e.corotated(&y, Tangent::None, &mut eval);
            eval.forces
        };
        let (fp, fm) = (force(1.0), force(-1.0));
        for r in 0..3 * n {
            k[(r, c)] = -(fp[r / 3][r % 3] - fm[r / 3][r % 3]) / (2.0 * h);
        }
    }
    k
}

#[test]
fn consistent_corotated_tangent_matches_finite_differences() {
    let mut rng = Rng(3);
    for kind in ElementKind::ALL {
        for trial in 0..5 {
            let scale = 0.01;
            let rest = reference_element(kind, &mut rng, 0.2, scale);
            let e = Element::new(kind, &rest, &MUSCLE).expect("valid element");
            let x = deformed(&rest, &mut rng, scale);
            let mut eval = ElementEval::default();
            e.corotated(&x, Tangent::Consistent, &mut eval);
            let n = kind.node_count();
            let analytic = tangent_matrix(&eval, n);
            let fd = fd_tangent(&e, &x, 1e-6 * scale);
            let err = rel(&analytic, &fd);
            e.corotated(&x, Tangent::Warped, &mut eval);
            let warped = rel(&tangent_matrix(&eval, n), &fd);
            if trial == 0 {
                println!(
                    "{kind:?}: consistent tangent FD error {err:.2e}; warped tangent differs by {warped:.2e}"
                );
            }
            assert!(err < 1e-6, "{kind:?} trial {trial}: {err:e}");
            // The warped stiffness leaves out ∂R/∂x: visibly different away from rest.
            assert!(warped > 1e-3, "{kind:?} trial {trial}: warped {warped:e}");
        }
    }
}

#[test]
fn warped_and_consistent_tangents_agree_under_rigid_motion() {
    let mut rng = Rng(5);
    for kind in ElementKind::ALL {
        let rest = reference_element(kind, &mut rng, 0.2, 0.02);
        let e = Element::new(kind, &rest, &MUSCLE).expect("valid element");
        let r = rotation(rng.vector(), 2.5);
        let x: Vec<_> = rest
            .iter()
            .map(|p| Point3::from(r * p.coords + Vector3::new(0.1, 0.2, 0.3)))
            .collect();
        let n = kind.node_count();
        let mut eval = ElementEval::default();
        e.corotated(&x, Tangent::Warped, &mut eval);
        let warped = tangent_matrix(&eval, n);
        e.corotated(&x, Tangent::Consistent, &mut eval);
        assert!(rel(&tangent_matrix(&eval, n), &warped) < 1e-9, "{kind:?}");
        // And the warped stiffness is the rotated rest stiffness: symmetric.
        assert!((&warped - warped.transpose()).norm() < 1e-9 * warped.norm());
    }
}

#[test]
fn rayleigh_damping_matrix_matches_finite_differences() {
    let mut rng = Rng(9);
    let rayleigh = Rayleigh {
        alpha: 3.0,
        beta: 2e-3,
    };
    for kind in ElementKind::ALL {
        let rest = reference_element(kind, &mut rng, 0.2, 0.01);
        let e = Element::new(kind, &rest, &MUSCLE).expect("valid element");
        let x = deformed(&rest, &mut rng, 0.01);
        let mut eval = ElementEval::default();
        e.corotated(&x, Tangent::None, &mut eval);
        let r = eval.rotation;
        let n = kind.node_count();
        let v: Vec<Vector3<f64>> = (0..n).map(|_| rng.vector()).collect();
        let mut f = [Vector3::zeros(); 8];
        let mut blocks = [Matrix3::zeros(); 64];
        e.damping(&r, &v, rayleigh, &mut f, Some(&mut blocks));
        let c = DMatrix::from_fn(3 * n, 3 * n, |a, b| {
            blocks[(a / 3) * n + b / 3][(a % 3, b % 3)]
        });
        let h = 1e-4;
        let mut fd = DMatrix::zeros(3 * n, 3 * n);
        for col in 0..3 * n {
            let eval_at = |s: f64| {
                let mut w = v.clone();
                w[col / 3][col % 3] += s * h;
                let mut out = [Vector3::zeros(); 8];
                e.damping(&r, &w, rayleigh, &mut out, None);
                out
            };
            let (fp, fm) = (eval_at(1.0), eval_at(-1.0));
            for row in 0..3 * n {
                fd[(row, col)] = -(fp[row / 3][row % 3] - fm[row / 3][row % 3]) / (2.0 * h);
            }
        }
        assert!(rel(&c, &fd) < 1e-9, "{kind:?}: {}", rel(&c, &fd));
        // Forces are −C v.
        let vv = nalgebra::DVector::from_fn(3 * n, |a, _| v[a / 3][a % 3]);
        let cv = &c * vv;
        for a in 0..3 * n {
            assert!((f[a / 3][a % 3] + cv[a]).abs() < 1e-9 * cv.amax());
        }
    }
}

/// FD check of a line force's position and velocity Jacobians.
fn check_line(
    eval: impl Fn([Point3<f64>; 2], [Vector3<f64>; 2]) -> LineForce,
    x: [Point3<f64>; 2],
    v: [Vector3<f64>; 2],
    what: &str,
) {
    let lf = eval(x, v);
    let as_matrix =
        |j: &[[Matrix3<f64>; 2]; 2]| DMatrix::from_fn(6, 6, |r, c| j[r / 3][c / 3][(r % 3, c % 3)]);
    let (jx, jv) = (as_matrix(&lf.d_position), as_matrix(&lf.d_velocity));
    let mut fdx = DMatrix::zeros(6, 6);
    let mut fdv = DMatrix::zeros(6, 6);
    let hx = 1e-7;
    let hv = 1e-5;
    for c in 0..6 {
        for (fd, h, on_x) in [(&mut fdx, hx, true), (&mut fdv, hv, false)] {
            let at = |s: f64| {
                let (mut y, mut w) = (x, v);
                if on_x {
                    y[c / 3][c % 3] += s * h;
                } else {
                    w[c / 3][c % 3] += s * h;
                }
                eval(y, w).forces
            };
            let (fp, fm) = (at(1.0), at(-1.0));
            for r in 0..6 {
                fd[(r, c)] = (fp[r / 3][r % 3] - fm[r / 3][r % 3]) / (2.0 * h);
            }
        }
    }
    let (ex, ev) = (rel(&jx, &fdx), rel(&jv, &fdv));
    assert!(ex < 1e-6, "{what}: position Jacobian {ex:e}");
    if jv.norm() > 0.0 || fdv.norm() > 0.0 {
        assert!(ev < 1e-6, "{what}: velocity Jacobian {ev:e}");
    }
    assert!((lf.forces[0] + lf.forces[1]).norm() < 1e-12 * lf.forces[0].norm().max(1.0));
}

#[test]
fn spring_jacobians_match_finite_differences() {
    let mut rng = Rng(21);
    for trial in 0..20 {
        let x = [
            Point3::from(rng.vector() * 0.05),
            Point3::from(rng.vector() * 0.05),
        ];
        let v = [rng.vector(), rng.vector()];
        let l = (x[1] - x[0]).norm();
        let spring = Spring::strain_rate_damped(1.2e3, 0.3, l * (1.0 + 0.3 * rng.next()))
            .expect("positive rest length");
        check_line(
            |y, w| spring.evaluate(y, w),
            x,
            v,
            &format!("spring {trial}"),
        );
        let zero_length = Spring::new(2.0e3, 0.5, 0.0);
        check_line(
            |y, w| zero_length.evaluate(y, w),
            x,
            v,
            &format!("zero-length spring {trial}"),
        );
    }
}

#[test]
fn peck_muscle_jacobians_match_finite_differences() {
    let mut rng = Rng(33);
    for tendon_ratio in [0.0, 0.5] {
        let m = PeckMuscle {
            max_force: 40.0,
            optimal_length: 0.0351,
            max_length: 0.0451,
            tendon_ratio,
            passive_fraction: 0.015,
            damping: 0.02,
        };
        for trial in 0..20 {
            let dir = rng.vector().normalize();
            // Lengths across the active range and the passive ramp (generic: off the kinks).
            let l = m.optimal_length * (0.8 + 0.5 * (trial as f64 + 0.37) / 20.0);
            let x0 = Point3::from(rng.vector() * 0.01);
            let x = [x0, x0 + dir * l];
            let v = [rng.vector() * 0.1, rng.vector() * 0.1];
            let alpha = 0.5 + 0.5 * rng.next();
            check_line(
                |y, w| m.evaluate(y, w, alpha),
                x,
                v,
                &format!("muscle r={tendon_ratio} {trial}"),
            );
        }
    }
}
