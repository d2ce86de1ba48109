//! Every operation must be panic-free on arbitrary meshes that pass `SurfaceMesh::check`,
//! and keep the mesh invariants.
#![allow(clippy::unwrap_used)] // Tests fail loudly on purpose.

use nape_mesh::clean::*;
use nape_mesh::topology::assess;
use nape_mesh::{Point, SurfaceMesh};
use proptest::prelude::*;

/// Meshes on a coarse grid (so vertices coincide, edges are collinear and faces coplanar),
/// with random polygons that may repeat vertices.
fn arbitrary_mesh() -> impl Strategy<Value = SurfaceMesh> {
    (3usize..24)
        .prop_flat_map(|n| {
            let positions = prop::collection::vec((0i32..3, 0i32..3, 0i32..3), n);
            let faces = prop::collection::vec(prop::collection::vec(0..n as u32, 3..6), 1..40);
            (positions, faces)
        })
        .prop_map(|(positions, faces)| {
            let mut m = SurfaceMesh {
                positions: positions
                    .into_iter()
                    .map(|(x, y, z)| Point::new(f64::from(x), f64::from(y), f64::from(z)) * 0.01)
                    .collect(),
                ..Default::default()
            };
            let g = m.group_index("random");
            for f in faces {
                m.push_face(&f, g);
            }
            m
        })
}

fn check_ok(m: &SurfaceMesh) {
    if !m.faces.is_empty() {
        m.check().unwrap();
    }
    let _ = assess(m);
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 96,
        // No per-case `timeout`: proptest runs timed cases in forked children, and a child
        // forked while the test harness prints its "running for over 60 seconds" notice
        // deadlocked on the output lock (a CI run on the loaded box hung there). A slow shrink
        // still ends the test with its case.
        max_shrink_time: 60_000,
        ..ProptestConfig::default()
    })]

    #[test]
    fn operations_do_not_panic(mesh in arbitrary_mesh()) {
        prop_assume!(mesh.check().is_ok());
        let mut m = mesh.clone();
        weld_vertices(&mut m, 1e-3);
        check_ok(&m);
        drop_degenerate_faces(&mut m, 1e-14);
        check_ok(&m);
        repair_non_manifold(&mut m);
        check_ok(&m);
        let q = assess(&m);
        prop_assert_eq!(q.non_manifold_edges, 0);
        prop_assert_eq!(q.non_manifold_vertices, 0);
        orient_faces(&mut m);
        check_ok(&m);
        drop_inner_shells(&mut m);
        check_ok(&m);
        fill_holes(&mut m, &HoleFilling::default());
        check_ok(&m);
        keep_components(&mut m, KeepComponents::AboveAreaFraction(0.5));
        check_ok(&m);
        let _ = count_self_intersections(&m);

        let mut c = mesh.clone();
        clip(&mut c, &ClipRegion::Box { min_m: [0.005, -1.0, -1.0], max_m: [1.0, 0.015, 1.0] });
        check_ok(&c);
        let mut d = mesh.clone();
        decimate(&mut d, &DecimateTarget { max_faces: Some(4), max_error_m: None, avoid_crossings: false });
        check_ok(&d);
    }

    #[test]
    fn clean_returns_a_valid_mesh_or_an_error(mesh in arbitrary_mesh()) {
        prop_assume!(mesh.check().is_ok());
        for profile in [
            CleanProfile::default(),
            CleanProfile {
                clip: Some(ClipRegion::HalfSpaces(vec![HalfSpace { point_m: [0.01, 0.01, 0.01], normal: [1.0, 1.0, 0.5] }])),
                decimate: Some(DecimateTarget { max_faces: Some(6), max_error_m: Some(0.01), avoid_crossings: false }),
                keep_components: KeepComponents::All,
                ..CleanProfile::default()
            },
        ] {
            match clean(&mesh, &profile) {
                Ok((out, ops)) => {
                    out.check().unwrap();
                    prop_assert!(!ops.is_empty());
                    prop_assert!(serde_json::to_string(&ops).is_ok());
                }
                Err(CleanError::NothingLeft { .. }) => {}
                Err(e) => prop_assert!(false, "unexpected error {e}"),
            }
        }
    }
}
