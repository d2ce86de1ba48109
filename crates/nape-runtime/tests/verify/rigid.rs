//! Rigid motions: the corotated force of any element, rotated by any angle and translated,
//! vanishes (relative to the force a unit displacement of the element's size would give);
//! the plain linear force does not.

use nalgebra::{Point3, Vector3};
use nape_runtime::fem::{Element, ElementEval, ElementKind, Tangent};
use proptest::prelude::*;

use crate::common::{MUSCLE, Rng, reference_element, rotation};

/// Largest nodal force over the force scale `max |K_ij| × element size`.
fn relative(element: &Element, forces: &[Vector3<f64>]) -> f64 {
    let n = element.kind().node_count();
    let kmax = (0..n * n)
        .map(|b| element.stiffness_block(b / n, b % n).amax())
        .fold(0.0, f64::max);
    let rest = element.rest_positions();
    let size = rest
        .iter()
        .map(|p| (p - rest[0]).norm())
        .fold(0.0, f64::max);
    forces[..n].iter().map(|f| f.amax()).fold(0.0, f64::max) / (kmax * size)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn rigid_motion_gives_zero_corotated_force(
        kind in 0usize..3,
        seed in any::<u64>(),
        ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0,
        angle in 0.0f64..std::f64::consts::PI,
        tx in -1.0f64..1.0, ty in -1.0f64..1.0, tz in -1.0f64..1.0,
        scale in 1e-3f64..1e-1,
    ) {
        let kind = ElementKind::ALL[kind];
        let mut rng = Rng(seed);
        let rest = reference_element(kind, &mut rng, 0.2, scale);
        let e = Element::new(kind, &rest, &MUSCLE).expect("valid element");
        let r = rotation(Vector3::new(ax, ay, az), angle);
        let t = Vector3::new(tx, ty, tz) * scale * 10.0;
        let x: Vec<Point3<f64>> = rest.iter().map(|p| Point3::from(r * p.coords + t)).collect();
        let mut eval = ElementEval::default();
        e.corotated(&x, Tangent::None, &mut eval);
        let corotated = relative(&e, &eval.forces);
        prop_assert!(corotated < 1e-10, "{kind:?} corotated {corotated:e}");
        prop_assert!((eval.rotation - r).norm() < 1e-9);
        prop_assert!(!eval.inverted());
        let mut lin = [Vector3::zeros(); 8];
        e.linear_force(&x, &mut lin);
        let linear = relative(&e, &lin);
        // A rotation by θ moves nodes by about θ × size: the linear force grows with it
        // (about 0.02 θ on this scale: 9.6e-4 was found at θ = 0.052, so test from 0.1).
        if angle > 0.1 {
            prop_assert!(linear > 1e-3, "{kind:?} linear {linear:e} at {angle}");
        }
    }
}
