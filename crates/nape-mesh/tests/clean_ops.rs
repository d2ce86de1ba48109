//! Each cleaning operation on synthetic meshes with a known defect, and the `clean` pipeline.
#![allow(clippy::unwrap_used)] // Tests fail loudly on purpose.

mod common;

use std::f64::consts::PI;

use common::*;
use nape_mesh::clean::*;
use nape_mesh::topology::{EdgeMap, assess, boundary_loops, face_components};
use nape_mesh::{Point, SurfaceMesh, Vector};

fn watertight(m: &SurfaceMesh) -> bool {
    let q = assess(m);
    q.is_watertight_solid()
}

#[test]
fn weld_closes_a_cube_with_duplicated_seams() {
    let mut m = cube_with_seams();
    assert!(!assess(&m).closed);
    let r = weld_vertices(&mut m, 1e-6);
    assert_eq!(r.vertices_merged, 16);
    assert_eq!(m.vertex_count(), 8);
    assert_eq!(m.face_count(), 6);
    assert!(m.faces.iter().all(|f| f.len() == 4), "quads stay quads");
    assert!(watertight(&m));
}

#[test]
fn weld_respects_the_tolerance() {
    let mut jittered = cube_with_seams();
    for (i, p) in jittered.positions.iter_mut().enumerate() {
        p.x += 1e-8 * (i % 3) as f64;
    }
    let mut exact = jittered.clone();
    assert_eq!(
        weld_vertices(&mut exact, 0.0).vertices_merged,
        count_exact(&jittered)
    );
    assert!(count_exact(&jittered) < 16);
    let mut tol = jittered.clone();
    assert_eq!(weld_vertices(&mut tol, 1e-6).vertices_merged, 16);
    let mut tight = jittered;
    assert!(weld_vertices(&mut tight, 1e-9).vertices_merged < 16);
}

/// How many vertices of `m` are exact copies of an earlier one.
fn count_exact(m: &SurfaceMesh) -> usize {
    let mut seen = std::collections::HashSet::new();
    m.positions
        .iter()
        .filter(|p| !seen.insert([p.x, p.y, p.z].map(f64::to_bits)))
        .count()
}

#[test]
fn weld_collapses_faces_that_lose_corners() {
    // A cube plus a sliver quad whose corners pairwise coincide.
    let mut m = cube();
    let base = m.positions.len() as u32;
    m.positions.extend([
        Point::new(3.0, 0.0, 0.0),
        Point::new(3.0, 0.0, 0.0),
        Point::new(3.0, 1.0, 0.0),
        Point::new(3.0, 1.0, 0.0),
    ]);
    m.push_face(&[base, base + 1, base + 2, base + 3], 0);
    let r = weld_vertices(&mut m, 1e-6);
    assert_eq!(r.vertices_merged, 2);
    assert_eq!(r.faces_collapsed, 1);
    assert_eq!(r.corners_collapsed, 2);
    assert_eq!(m.face_count(), 6);
    m.check().unwrap();
}

#[test]
fn duplicate_and_repeated_vertex_faces_are_dropped() {
    let mut m = cube();
    let f0 = m.faces[0].clone();
    let mut rev = m.faces[1].clone();
    rev.reverse();
    m.push_face(&f0, 0); // same orientation
    m.push_face(&rev, 0); // opposite orientation
    m.push_face(&[0, 1, 0, 5], 0); // repeats a vertex
    assert_eq!(EdgeMap::new(&m).non_manifold_edges().len(), 8);
    let r = drop_degenerate_faces(&mut m, 1e-14);
    assert_eq!(r.duplicate_faces, 2);
    assert_eq!(r.repeated_vertex_faces, 1);
    assert_eq!(m.face_count(), 6);
    assert!(watertight(&m));
}

#[test]
fn a_zero_area_triangle_is_flipped_away_without_opening_the_surface() {
    // An octahedron where triangle (a, b, c) is split at the midpoint m of edge a-b and the
    // gap is closed by the zero-area triangle (a, b, m).
    let mut o = SurfaceMesh::from_triangles(
        vec![
            Point::new(1.0, 0.0, 0.0),
            Point::new(-1.0, 0.0, 0.0),
            Point::new(0.0, 1.0, 0.0),
            Point::new(0.0, -1.0, 0.0),
            Point::new(0.0, 0.0, 1.0),
            Point::new(0.0, 0.0, -1.0),
        ],
        [
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ],
        "octa",
    );
    assert!(watertight(&o));
    let volume = o.signed_volume();
    // Split face 0 = (0, 2, 4) on edge 0-2.
    o.positions.push(Point::new(0.5, 0.5, 0.0));
    let m = 6;
    o.faces[0] = [0, m, 4].into_iter().collect();
    o.push_face(&[m, 2, 4], 0);
    o.push_face(&[0, 2, m], 0);
    let before = assess(&o);
    assert!(before.closed && before.manifold);
    assert_eq!(before.degenerate_faces, 1);
    let r = drop_degenerate_faces(&mut o, 1e-14);
    assert_eq!(r.zero_area_faces_flipped, 1);
    assert_eq!(r.zero_area_faces, 0);
    let after = assess(&o);
    assert!(after.is_watertight_solid(), "{after:?}");
    assert_eq!(after.degenerate_faces, 0);
    assert!((o.signed_volume() - volume).abs() < 1e-12);
}

#[test]
fn a_fin_on_an_edge_is_cut_loose_and_dropped() {
    let mut m = cube();
    m.positions.push(Point::new(0.5, -1.0, -1.0));
    let apex = (m.positions.len() - 1) as u32;
    m.push_face(&[0, 1, apex], 0);
    let q = assess(&m);
    assert_eq!(q.non_manifold_edges, 1);
    let r = repair_non_manifold(&mut m);
    assert_eq!(r.non_manifold_edges, 1);
    assert_eq!(r.faces_detached, 1);
    let q = assess(&m);
    assert!(q.manifold, "{q:?}");
    assert_eq!(q.components, 2);
    let k = keep_components(&mut m, KeepComponents::Largest);
    assert_eq!(k.faces_removed, 1);
    assert!(watertight(&m));
}

#[test]
fn two_cubes_sharing_an_edge_become_two_closed_cubes() {
    // Cubes [0,1]³ and [1,2]×[1,2]×[0,1] share the edge x = y = 1.
    let mut m = cube();
    m.append(&translated(cube(), Vector::new(1.0, 1.0, 0.0)));
    weld_vertices(&mut m, 1e-9);
    let q = assess(&m);
    assert_eq!(q.non_manifold_edges, 1);
    assert_eq!(q.components, 1);
    let r = repair_non_manifold(&mut m);
    assert_eq!(r.faces_detached, 0, "all four faces pair up");
    assert_eq!(r.vertices_added, 2);
    let q = assess(&m);
    assert!(q.is_watertight_solid(), "{q:?}");
    assert_eq!(q.components, 2);
    assert!((q.volume_m3 - 2.0).abs() < 1e-12);
}

#[test]
fn a_bow_tie_vertex_is_split() {
    // Two cubes touching at one corner.
    let mut m = cube();
    m.append(&translated(cube(), Vector::new(1.0, 1.0, 1.0)));
    weld_vertices(&mut m, 1e-9);
    assert_eq!(m.vertex_count(), 15);
    let q = assess(&m);
    assert_eq!(q.non_manifold_vertices, 1);
    assert!(q.closed);
    let r = repair_non_manifold(&mut m);
    assert_eq!(r.vertices_split, 1);
    assert_eq!(r.vertices_added, 1);
    let q = assess(&m);
    assert!(q.is_watertight_solid(), "{q:?}");
    assert_eq!(m.vertex_count(), 16);
}

#[test]
fn orientation_is_made_consistent_and_outward() {
    let mut m = uv_sphere(Point::origin(), 1.0, 12, 16);
    for f in m.faces.iter_mut().step_by(3) {
        f.reverse();
    }
    assert!(!assess(&m).consistently_oriented);
    let r = orient_faces(&mut m);
    assert_eq!(r.conflicting_edges, 0);
    assert!(r.faces_flipped > 0);
    assert!(watertight(&m));

    let mut inside_out = reversed(icosphere(Point::origin(), 1.0, 2));
    assert!(inside_out.signed_volume() < 0.0);
    let r = orient_faces(&mut inside_out);
    assert_eq!(r.patches_flipped_outward, 1);
    assert!(watertight(&inside_out));
}

#[test]
fn a_flipped_inner_shell_is_dropped() {
    let mut m = box_mesh(Point::origin(), Point::new(2.0, 2.0, 2.0));
    m.append(&reversed(icosphere(Point::new(1.0, 1.0, 1.0), 0.5, 1)));
    // An outside neighbour must stay.
    m.append(&icosphere(Point::new(5.0, 1.0, 1.0), 0.5, 1));
    let r = drop_inner_shells(&mut m);
    assert_eq!(r.components, 3);
    assert_eq!(r.shells_removed, 1);
    assert_eq!(r.faces_removed, 80);
    let q = assess(&m);
    assert_eq!(q.components, 2);
    assert!((q.volume_m3 - 8.0 - icosphere(Point::origin(), 0.5, 1).signed_volume()).abs() < 1e-9);
}

#[test]
fn components_are_kept_by_area() {
    let big = uv_sphere(Point::origin(), 1.0, 16, 24);
    let small = translated(cube(), Vector::new(3.0, 0.0, 0.0));
    let tiny = translated(
        icosphere(Point::origin(), 0.05, 1),
        Vector::new(-3.0, 0.0, 0.0),
    );
    let mut all = big.clone();
    all.append(&small);
    all.append(&tiny);

    let mut m = all.clone();
    let r = keep_components(&mut m, KeepComponents::Largest);
    assert_eq!((r.components_before, r.components_kept), (3, 1));
    assert_eq!(m.face_count(), big.face_count());

    let mut m = all.clone();
    // The cube has area 6, the sphere about 4π ≈ 12.5, the tiny sphere about 0.03.
    let r = keep_components(&mut m, KeepComponents::AboveAreaFraction(0.1));
    assert_eq!(r.components_kept, 2);
    assert!((r.area_removed_m2 - tiny.area()).abs() < 1e-12);

    let mut m = all;
    assert_eq!(
        keep_components(&mut m, KeepComponents::All).faces_removed,
        0
    );
}

#[test]
fn small_holes_are_filled_and_large_ones_left() {
    let full = uv_sphere(Point::origin(), 1.0, 16, 24);
    let mut m = full.clone();
    // Open a hole of one quad and a larger one of a whole polar cap (24 triangles).
    m.faces.remove(100);
    m.face_groups.remove(100);
    let keep: Vec<bool> = (0..m.faces.len()).map(|i| i >= 24).collect();
    m.retain_faces(|i| keep[i]);
    assert_eq!(boundary_loops(&EdgeMap::new(&m)).len(), 2);

    let mut small_only = m.clone();
    let r = fill_holes(
        &mut small_only,
        &HoleFilling {
            max_edges: 8,
            max_perimeter_m: None,
        },
    );
    assert_eq!(
        (r.holes_found, r.holes_filled, r.holes_too_large),
        (2, 1, 1)
    );
    assert_eq!(r.triangles_added, 2);

    let r = fill_holes(
        &mut m,
        &HoleFilling {
            max_edges: 64,
            max_perimeter_m: None,
        },
    );
    assert_eq!(r.holes_filled, 2);
    assert_eq!(r.triangles_added, 2 + 22);
    let q = assess(&m);
    assert!(q.is_watertight_solid(), "{q:?}");
    // The flat cap loses a little volume compared with the pole fan.
    assert!(q.volume_m3 < full.signed_volume() && q.volume_m3 > 0.99 * full.signed_volume());

    let mut by_perimeter = cube();
    by_perimeter.faces.remove(0);
    by_perimeter.face_groups.remove(0);
    let r = fill_holes(
        &mut by_perimeter,
        &HoleFilling {
            max_edges: 64,
            max_perimeter_m: Some(3.9),
        },
    );
    assert_eq!(r.holes_too_large, 1);
}

#[test]
fn a_large_hole_is_ear_clipped() {
    // A cylinder-like torus cut: remove a ring of 200 quads from a fine torus' tube end is
    // awkward; use a sphere with a 160-edge equatorial cut instead.
    let full = uv_sphere(Point::origin(), 1.0, 40, 160);
    let mut m = full.clone();
    // Drop the southern half (rings below the equator plus the south fan).
    let keep: Vec<bool> = m
        .faces
        .iter()
        .map(|f| f.iter().all(|&v| m.positions[v as usize].z > -1e-9))
        .collect();
    m.retain_faces(|i| keep[i]);
    m.remove_unused_vertices();
    let loops = boundary_loops(&EdgeMap::new(&m));
    assert_eq!(loops.len(), 1);
    assert_eq!(loops[0].len(), 160);
    let r = fill_holes(
        &mut m,
        &HoleFilling {
            max_edges: 200,
            max_perimeter_m: None,
        },
    );
    assert_eq!(r.holes_filled, 1);
    assert_eq!(r.triangles_added, 158);
    let q = assess(&m);
    assert!(q.is_watertight_solid(), "{q:?}");
    let hemisphere = 2.0 / 3.0 * PI;
    assert!(
        (q.volume_m3 - hemisphere).abs() < 0.01 * hemisphere,
        "{}",
        q.volume_m3
    );
}

/// Volume of the part of a ball of radius `r` below the plane `z = h` (|h| ≤ r).
fn ball_below(r: f64, h: f64) -> f64 {
    let cap = r - h;
    4.0 / 3.0 * PI * r.powi(3) - PI * cap * cap * (3.0 * r - cap) / 3.0
}

#[test]
fn a_clipped_sphere_is_capped_with_the_analytic_volume() {
    let sphere = icosphere(Point::new(0.1, -0.2, 0.3), 1.0, 4);
    let polyhedral = sphere.signed_volume() / (4.0 / 3.0 * PI);
    let mut m = sphere;
    let region = ClipRegion::HalfSpaces(vec![HalfSpace {
        point_m: [0.0, 0.0, 0.3 + 0.4],
        normal: [0.0, 0.0, 2.0],
    }]);
    let r = clip(&mut m, &region);
    assert_eq!(r.cap_loops, 1);
    assert_eq!(r.uncapped_loops, 0);
    assert!(r.faces_cut > 0 && r.faces_removed > 0);
    let q = assess(&m);
    assert!(q.is_watertight_solid(), "{q:?}");
    assert_eq!(q.components, 1);
    assert_eq!(q.self_intersections, 0);
    let expected = ball_below(1.0, 0.4) * polyhedral;
    assert!(
        (q.volume_m3 - expected).abs() < 2e-3 * expected,
        "{} vs {expected}",
        q.volume_m3
    );
    assert!(q.bounds_max_m[2] <= 0.7 + 1e-12);
}

#[test]
fn clipping_a_torus_through_its_plane_caps_an_annulus() {
    let (big, small) = (1.0, 0.3);
    let mut m = torus(big, small, 96, 48);
    let full = m.signed_volume();
    let r = clip(
        &mut m,
        &ClipRegion::HalfSpaces(vec![HalfSpace {
            point_m: [0.0, 0.0, 0.05],
            normal: [0.0, 0.0, 1.0],
        }]),
    );
    assert_eq!(r.cap_loops, 2, "outer loop and its hole");
    let q = assess(&m);
    assert!(q.is_watertight_solid(), "{q:?}");
    // Below z = 0.05: half the torus plus a slab of the tube (segment of a circle).
    let h = 0.05f64;
    let segment = small * small * (h / small).asin() + h * (small * small - h * h).sqrt();
    let expected = (PI * small * small / 2.0 + segment) * 2.0 * PI * big;
    let ratio = full / (2.0 * PI * PI * big * small * small);
    assert!(
        (q.volume_m3 - expected * ratio).abs() < 5e-3 * expected,
        "{} vs {expected}",
        q.volume_m3
    );
}

#[test]
fn clipping_to_a_box_keeps_quads_inside_and_stays_closed() {
    let mut m = uv_sphere(Point::origin(), 1.0, 24, 32);
    let r = clip(
        &mut m,
        &ClipRegion::Box {
            min_m: [-0.6, -2.0, -0.5],
            max_m: [0.6, 2.0, 2.0],
        },
    );
    assert_eq!(r.planes, 6);
    assert!(r.cap_loops >= 3);
    let q = assess(&m);
    assert!(q.is_watertight_solid(), "{q:?}");
    assert!(
        m.faces.iter().any(|f| f.len() == 4),
        "untouched quads stay quads"
    );
    assert!(q.bounds_min_m[0] >= -0.6 - 1e-12 && q.bounds_max_m[0] <= 0.6 + 1e-12);
    assert!(q.bounds_min_m[2] >= -0.5 - 1e-12);
}

#[test]
fn a_decimated_sphere_stays_closed() {
    let sphere = icosphere(Point::origin(), 0.05, 4);
    assert_eq!(sphere.face_count(), 5120);
    let mut m = sphere.clone();
    let r = decimate(
        &mut m,
        &DecimateTarget {
            max_faces: Some(500),
            max_error_m: None,
        },
    );
    assert!(r.triangles_after <= 500 && r.triangles_after > 300, "{r:?}");
    assert!(r.closed && r.manifold, "{r:?}");
    let q = assess(&m);
    assert!(q.is_watertight_solid(), "{q:?}");
    assert!((q.volume_m3 - sphere.signed_volume()).abs() < 0.03 * sphere.signed_volume());
    // Vertices are a subset of the input's: none moved.
    assert!(m.positions.iter().all(|p| sphere.positions.contains(p)));

    let mut bounded = sphere.clone();
    let r = decimate(
        &mut bounded,
        &DecimateTarget {
            max_faces: None,
            max_error_m: Some(1e-3),
        },
    );
    assert!(
        r.error_m <= 1e-3 && r.triangles_after < 2000 && r.closed,
        "{r:?}"
    );
}

#[test]
fn self_intersections_are_counted() {
    let sphere = uv_sphere(Point::origin(), 1.0, 24, 32);
    assert_eq!(count_self_intersections(&sphere), 0);
    assert_eq!(
        count_self_intersections(&icosphere(Point::origin(), 1.0, 3)),
        0
    );

    let mut two = cube();
    two.append(&translated(cube(), Vector::new(0.5, 0.5, 0.5)));
    let n = count_self_intersections(&two);
    assert!(n > 0);
    let pairs = self_intersecting_faces(&two);
    assert_eq!(pairs.len(), n);
    // Each pair is one face of each cube.
    assert!(pairs.iter().all(|&(a, b)| a < 6 && b >= 6));

    // Touching side by side (coplanar contact) is not an intersection.
    let mut apart = cube();
    apart.append(&translated(cube(), Vector::new(1.5, 0.0, 0.0)));
    assert_eq!(count_self_intersections(&apart), 0);
}

#[test]
fn nearly_flat_neighbours_are_not_intersections() {
    // A finely triangulated flat box lid far from the origin (as anatomy in metres is), with
    // its vertices off the plane by rounding-sized amounts: neighbours are nearly coplanar
    // and must not be reported by rounding.
    let (n, h) = (40usize, 1e-3);
    let mut positions = Vec::new();
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    for i in 0..=n {
        for j in 0..=n {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let noise = (state % 8) as f64 * 2.3e-16;
            positions.push(Point::new(
                0.05 + i as f64 * h,
                -0.1 + j as f64 * h,
                1.4 + noise,
            ));
        }
    }
    let id = |i: usize, j: usize| (i * (n + 1) + j) as u32;
    let mut tris = Vec::new();
    for i in 0..n {
        for j in 0..n {
            tris.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            tris.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let lid = SurfaceMesh::from_triangles(positions, tris, "lid");
    assert_eq!(count_self_intersections(&lid), 0);
    // A triangle piercing the lid is still found, however thin the crossing.
    let mut pierced = lid.clone();
    let c = Point::new(0.05 + 20.5 * h, -0.1 + 20.5 * h, 1.4);
    pierced.append(&SurfaceMesh::from_triangles(
        vec![
            c + Vector::new(-0.2 * h, 0.0, -1e-9),
            c + Vector::new(0.2 * h, 0.0, -1e-9),
            c + Vector::new(0.0, 0.0, 1e-9),
        ],
        [[0, 1, 2]],
        "pin",
    ));
    assert!(count_self_intersections(&pierced) > 0);
}

#[test]
fn clean_repairs_a_dirty_cube() {
    // Seams, a flipped face, a duplicate, a fragment and an inverted inner shell.
    let mut m = cube_with_seams();
    m.faces[2].reverse();
    let dup = m.faces[3].clone();
    m.push_face(&dup, 0);
    m.append(&translated(
        icosphere(Point::origin(), 0.01, 0),
        Vector::new(5.0, 0.0, 0.0),
    ));
    m.append(&reversed(icosphere(Point::new(0.5, 0.5, 0.5), 0.2, 1)));
    let (out, ops) = clean(&m, &CleanProfile::default()).unwrap();
    let q = assess(&out);
    assert!(q.is_watertight_solid(), "{q:?}");
    assert_eq!(q.components, 1);
    assert_eq!(out.face_count(), 6);
    assert!((q.volume_m3 - 1.0).abs() < 1e-12);
    let names: Vec<&str> = ops.iter().map(OperationReport::name).collect();
    assert_eq!(
        names,
        [
            "weld",
            "drop_degenerate",
            "repair_non_manifold",
            "orient",
            "drop_inner_shells",
            "keep_components",
            "fill_holes"
        ]
    );
    let json = serde_json::to_value(&ops).unwrap();
    assert_eq!(json[0]["operation"], "weld");
    assert_eq!(json[0]["vertices_merged"], 16);
    assert_eq!(json[1]["duplicate_faces"], 1);
    assert_eq!(json[4]["shells_removed"], 1);
    assert_eq!(json[5]["components_before"], 2);
}

#[test]
fn clean_with_clip_and_decimation_stays_watertight() {
    let profile = CleanProfile {
        clip: Some(ClipRegion::Box {
            min_m: [-1.0, -1.0, -0.3],
            max_m: [1.0, 1.0, 0.6],
        }),
        decimate: Some(DecimateTarget {
            max_faces: Some(800),
            max_error_m: None,
        }),
        ..CleanProfile::default()
    };
    let (out, ops) = clean(&uv_sphere(Point::origin(), 1.0, 48, 64), &profile).unwrap();
    let q = assess(&out);
    assert!(q.is_watertight_solid(), "{q:?}");
    assert_eq!(q.components, 1);
    assert!(q.faces <= 800);
    assert!(ops.iter().any(|o| o.name() == "clip"));
    assert!(ops.iter().any(|o| o.name() == "decimate"));
}

#[test]
fn clean_reports_impossible_cases() {
    let far = CleanProfile {
        clip: Some(ClipRegion::Box {
            min_m: [10.0, 10.0, 10.0],
            max_m: [11.0, 11.0, 11.0],
        }),
        ..CleanProfile::default()
    };
    let err = clean(&cube(), &far).unwrap_err();
    assert!(
        matches!(
            err,
            CleanError::NothingLeft {
                operation: "clip",
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("clip region"));

    let bad = CleanProfile {
        weld_tolerance_m: -1.0,
        ..CleanProfile::default()
    };
    assert!(matches!(
        clean(&cube(), &bad),
        Err(CleanError::InvalidProfile {
            field: "weld_tolerance_m",
            ..
        })
    ));
    let bad = CleanProfile {
        decimate: Some(DecimateTarget::default()),
        ..CleanProfile::default()
    };
    assert!(matches!(
        clean(&cube(), &bad),
        Err(CleanError::InvalidProfile {
            field: "decimate",
            ..
        })
    ));
    let bad = CleanProfile {
        clip: Some(ClipRegion::HalfSpaces(vec![HalfSpace {
            point_m: [0.0; 3],
            normal: [0.0; 3],
        }])),
        ..CleanProfile::default()
    };
    assert!(matches!(
        clean(&cube(), &bad),
        Err(CleanError::InvalidProfile { field: "clip", .. })
    ));
    assert!(matches!(
        clean(&SurfaceMesh::new(), &CleanProfile::default()),
        Err(CleanError::InvalidMesh(_))
    ));
}

#[test]
fn profiles_read_from_toml_and_reject_unknown_fields() {
    let p: CleanProfile = toml::from_str(
        r#"
        weld_tolerance_m = 2e-6
        keep_components = { above_area_fraction = 0.05 }
        fill_holes = { max_edges = 10 }
        clip = { box = { min_m = [-0.1, -0.2, 1.3], max_m = [0.1, 0.0, 1.5] } }
        decimate = { max_faces = 4000 }
        "#,
    )
    .unwrap();
    assert_eq!(p.weld_tolerance_m, 2e-6);
    assert_eq!(p.keep_components, KeepComponents::AboveAreaFraction(0.05));
    assert_eq!(p.fill_holes.max_edges, 10);
    assert!(p.drop_inner_shells, "unset fields keep their defaults");
    assert_eq!(p.decimate.as_ref().and_then(|d| d.max_faces), Some(4000));
    assert!(matches!(p.clip, Some(ClipRegion::Box { .. })));
    let largest: CleanProfile = toml::from_str("keep_components = \"largest\"").unwrap();
    assert_eq!(largest, CleanProfile::default());
    assert!(toml::from_str::<CleanProfile>("weld_tolerance = 1e-6").is_err());
    let round: CleanProfile = toml::from_str(&toml::to_string(&p).unwrap()).unwrap();
    assert_eq!(round, p);
}

#[test]
fn components_of_a_merged_body_are_counted() {
    let mut m = cube();
    m.append(&translated(cube(), Vector::new(3.0, 0.0, 0.0)));
    let c = face_components(&m, &EdgeMap::new(&m));
    assert_eq!(c.count, 2);
    assert_eq!(c.faces()[1], (6..12).collect::<Vec<u32>>());
}

#[test]
fn filled_holes_and_caps_take_the_group_of_their_surroundings() {
    let mut m = cube();
    let side = m.group_index("side");
    for g in &mut m.face_groups[1..] {
        *g = side;
    }
    m.faces.remove(0);
    m.face_groups.remove(0);
    fill_holes(&mut m, &HoleFilling::default());
    assert_eq!(m.face_count(), 7);
    assert!(m.face_groups.iter().all(|&g| g == side));

    let mut s = uv_sphere(Point::origin(), 1.0, 12, 16);
    let top = s.group_index("top");
    for (f, g) in s.faces.iter().zip(s.face_groups.iter_mut()) {
        if f.iter().all(|&v| s.positions[v as usize].z > 0.0) {
            *g = top;
        }
    }
    let r = clip(
        &mut s,
        &ClipRegion::HalfSpaces(vec![HalfSpace {
            point_m: [0.0, 0.0, 0.2],
            normal: [0.0, 0.0, 1.0],
        }]),
    );
    assert!(r.cap_triangles > 0);
    let caps = &s.face_groups[s.face_groups.len() - r.cap_triangles..];
    assert!(
        caps.iter().all(|&g| g == top),
        "the cut runs through the top group"
    );
}

#[test]
fn a_moebius_strip_reports_its_conflicting_edge() {
    let n = 24;
    let mut m = SurfaceMesh::new();
    let g = m.group_index("strip");
    for i in 0..n {
        let u = 2.0 * PI * i as f64 / n as f64;
        for s in [-0.2, 0.2] {
            let (r, z) = (1.0 + s * (u / 2.0).cos(), s * (u / 2.0).sin());
            m.positions.push(Point::new(r * u.cos(), r * u.sin(), z));
        }
    }
    let v = |i: usize, s: usize| (2 * (i % n) + s) as u32;
    for i in 0..n - 1 {
        m.push_face(&[v(i, 0), v(i + 1, 0), v(i + 1, 1), v(i, 1)], g);
    }
    // The twist: the last quad joins side 0 to side 1.
    m.push_face(&[v(n - 1, 0), v(0, 1), v(0, 0), v(n - 1, 1)], g);
    let q = assess(&m);
    assert!(q.manifold && !q.closed);
    let r = orient_faces(&mut m);
    assert_eq!(r.conflicting_edges, 1);
    assert!(!assess(&m).consistently_oriented);
}

#[test]
fn a_decimation_that_crosses_itself_is_redone_with_a_larger_budget() {
    // A torus taken to 30 triangles folds through itself (meshoptimizer alone: 4 crossing
    // pairs, which the repairs do not remove); clean redoes the decimation with 15 % more
    // faces until it does not cross.
    let thin = torus(1.0, 0.3, 120, 60);
    let target = DecimateTarget {
        max_faces: Some(30),
        max_error_m: None,
    };
    let mut alone = thin.clone();
    decimate(&mut alone, &target);
    assert!(count_self_intersections(&alone) > 0);
    let profile = CleanProfile {
        decimate: Some(target),
        ..CleanProfile::default()
    };
    let (out, ops) = clean(&thin, &profile).unwrap();
    assert_eq!(count_self_intersections(&out), 0);
    let report = ops
        .iter()
        .find_map(|o| match o {
            OperationReport::Decimate(r) => Some(r),
            _ => None,
        })
        .expect("decimated");
    assert!(report.crossing_retries >= 1, "{report:?}");
    assert_eq!(report.crossings_after, 0);
    assert!(
        report.triangles_after > 40 && report.triangles_after <= 80,
        "{report:?}"
    );
    // A sphere decimates without crossing: no retry.
    let (_, ops) = clean(&uv_sphere(Point::origin(), 1.0, 24, 32), &profile).unwrap();
    assert!(ops.iter().any(|o| matches!(o, OperationReport::Decimate(r) if r.crossing_retries == 0 && r.crossings_after == 0)));
}
