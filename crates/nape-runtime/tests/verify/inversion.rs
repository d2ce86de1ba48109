//! Inverted elements: detected, finite forces, and the forces push the element back: the
//! inverted (negated) singular value of `F` grows along the forces, and following the forces
//! (gradient flow) makes the element positive again. (`det F` itself need not grow at once:
//! for a mirror image with ν = 0.4 the volumetric term first stretches the other two
//! singular values.)

use nalgebra::{Matrix3, Point3, Vector3};
use nape_runtime::fem::{Element, ElementEval, ElementKind, Tangent, polar_decomposition};

use crate::common::{MUSCLE, Rng, reference_element};

/// `det F` at the centroid, for positions `x`.
fn det(e: &Element, x: &[Point3<f64>]) -> f64 {
    e.deformation_gradient(x).determinant()
}

/// The smallest signed singular value of `F` at the centroid (negative when inverted).
fn inverted_stretch(e: &Element, x: &[Point3<f64>]) -> f64 {
    polar_decomposition(&e.deformation_gradient(x))
        .singular_values
        .min()
}

/// Follows the forces with small steps until `det F > 0`; returns the number of steps.
fn recover(e: &Element, mut x: Vec<Point3<f64>>) -> Option<usize> {
    let n = e.kind().node_count();
    let kmax = (0..n * n)
        .map(|b| e.stiffness_block(b / n, b % n).amax())
        .fold(0.0, f64::max);
    let mut eval = ElementEval::default();
    for step in 0..2000 {
        e.corotated(&x, Tangent::None, &mut eval);
        if !eval.inverted() && det(e, &x) > 0.0 {
            return Some(step);
        }
        for (xi, fi) in x.iter_mut().zip(&eval.forces[..n]) {
            assert!(fi.iter().all(|c| c.is_finite()));
            *xi += fi * (0.05 / kmax);
        }
    }
    None
}

fn check(kind: ElementKind, x: Vec<Point3<f64>>, e: &Element, what: &str) {
    let mut eval = ElementEval::default();
    e.corotated(&x, Tangent::Consistent, &mut eval);
    let n = kind.node_count();
    assert!(eval.inverted(), "{kind:?} {what}: not reported inverted");
    assert!(
        (eval.rotation.determinant() - 1.0).abs() < 1e-12,
        "{kind:?} {what}"
    );
    for i in 0..n {
        assert!(
            eval.forces[i].iter().all(|c| c.is_finite()),
            "{kind:?} {what}"
        );
        for j in 0..n {
            assert!(
                eval.tangent_block(i, j).iter().all(|c| c.is_finite()),
                "{kind:?} {what}"
            );
        }
    }
    // The rate of the inverted singular value along x' = f, by a forward difference (a
    // mirror image has three equal singular values: which one is inverted is decided at x).
    let h = 1e-7 * e.rest_positions()[1].norm().max(1e-3);
    let fmax = eval.forces[..n]
        .iter()
        .map(|f| f.norm())
        .fold(0.0, f64::max);
    let shift = |s: f64| -> Vec<Point3<f64>> {
        x.iter()
            .zip(&eval.forces[..n])
            .map(|(p, f)| p + f * (s * h / fmax))
            .collect()
    };
    let rate = inverted_stretch(e, &shift(1.0))
        - eval
            .polar
            .expect("corotated computes the SVD")
            .singular_values
            .min();
    if what != "flat" {
        assert!(
            rate > 0.0,
            "{kind:?} {what}: forces do not undo the inversion ({rate:e})"
        );
    }
    let steps = recover(e, x).unwrap_or_else(|| panic!("{kind:?} {what}: did not recover"));
    println!(
        "inverted {kind:?} ({what}): inverted singular value rate along f {rate:.2e}, recovered in {steps} steps"
    );
}

#[test]
fn inverted_elements_get_finite_forces_that_push_them_back() {
    let mut rng = Rng(11);
    for kind in ElementKind::ALL {
        let rest = reference_element(kind, &mut rng, 0.05, 0.01);
        let e = Element::new(kind, &rest, &MUSCLE).expect("valid element");
        let n = kind.node_count();
        // Mirror image through a plane: det F = −1 everywhere.
        let mirror = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        let reflected: Vec<_> = rest
            .iter()
            .map(|p| Point3::from(mirror * p.coords))
            .collect();
        check(kind, reflected, &e, "reflected");
        // Squashed through itself: the top nodes pushed below the bottom ones.
        let top = if kind == ElementKind::Tet4 { 3 } else { n / 2 };
        let crushed: Vec<_> = rest
            .iter()
            .enumerate()
            .map(|(i, p)| {
                if i >= top {
                    Point3::new(p.x, p.y, -0.3 * p.z)
                } else {
                    *p
                }
            })
            .collect();
        check(kind, crushed, &e, "crushed");
        // Flattened to a plane: det F = 0.
        let flat: Vec<_> = rest.iter().map(|p| Point3::new(p.x, p.y, 0.0)).collect();
        check(kind, flat, &e, "flat");
    }
}
