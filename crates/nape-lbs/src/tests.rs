use super::measure::{ElementGrid, RegionVolume, Stats};
use super::*;
use nape_format::{Body, ElementKind, FeBody, Material, Motion, Skin};

/// A closed unit cube surface (outward), 8 vertices and 12 triangles.
fn cube(lo: f64, hi: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let v = |i: u32| {
        [
            if i & 1 == 0 { lo } else { hi },
            if i & 2 == 0 { lo } else { hi },
            if i & 4 == 0 { lo } else { hi },
        ]
    };
    let verts = (0..8).map(v).collect();
    let tris = vec![
        [0, 2, 1],
        [1, 2, 3], // z = lo
        [4, 5, 6],
        [5, 7, 6], // z = hi
        [0, 1, 4],
        [1, 5, 4], // y = lo
        [2, 6, 3],
        [3, 6, 7], // y = hi
        [0, 4, 2],
        [2, 4, 6], // x = lo
        [1, 3, 5],
        [3, 7, 5], // x = hi
    ];
    (verts, tris)
}

#[test]
fn closed_surface_volume_and_capped_open_region() {
    let (v, t) = cube(0.0, 2.0);
    let all = RegionVolume::new(&t, |_| true);
    assert_eq!(all.loop_count(), 0);
    assert!((all.volume(&v) - 8.0).abs() < 1e-12);
    // drop the top face (vertices 4..8 with z = hi are not all... keep the region to
    // triangles not on z = hi by excluding one vertex: the cap over the hole restores it)
    let open: Vec<[u32; 3]> = t
        .iter()
        .copied()
        .filter(|x| x != &[4, 5, 6] && x != &[5, 7, 6])
        .collect();
    let r = RegionVolume::new(&open, |_| true);
    assert_eq!(r.loop_count(), 1);
    assert!((r.volume(&v) - 8.0).abs() < 1e-12, "{}", r.volume(&v));
    // translating the whole mesh does not change the volume
    let moved: Vec<[f64; 3]> = v
        .iter()
        .map(|p| [p[0] + 3.0, p[1] - 1.0, p[2] + 7.0])
        .collect();
    assert!((r.volume(&moved) - 8.0).abs() < 1e-9);
}

/// A 10 mm cube body from x = `x0` (y, z from 0 to 10 mm).
fn body(name: &str, x0: f64) -> Body {
    let (v, surface_triangles) = cube(0.0, 0.01);
    let surface_vertices = v.iter().map(|p| [p[0] + x0, p[1], p[2]]).collect();
    Body {
        name: name.into(),
        role: "vertebra".into(),
        motion: Motion::Kinematic,
        mass: 1.0,
        com: [0.0; 3],
        inertia: [1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
        rest_pose: Pose::IDENTITY,
        surface_vertices,
        surface_triangles,
    }
}

fn two_bone_model(skin: Vec<[f64; 3]>) -> Model {
    let n = skin.len();
    let mut model = Model {
        bodies: vec![body("a", 0.0), body("b", 0.05)],
        ..Model::default()
    };
    model.anchors.push(Anchor::Rigid {
        body: 0,
        point: [0.0; 3],
    });
    model.skin = Skin {
        vertices: skin,
        vertex_masses: vec![1e-4; n],
        triangles: Vec::new(),
        springs: Vec::new(),
        bindings: vec![
            nape_format::SkinBinding {
                kind: BindingKind::Rigid,
                anchor: 0
            };
            n
        ],
    };
    model
}

#[test]
fn weights_follow_the_nearest_bone_and_sum_to_one() {
    // one vertex next to bone a, one halfway, one next to bone b
    let model = two_bone_model(vec![
        [0.005, 0.005, 0.012],
        [0.03, 0.005, 0.005],
        [0.055, 0.005, 0.062],
    ]);
    let w = Weights::compute(&model, LbsOptions::default()).expect("weights");
    for inf in &w.influences {
        let s: f64 = inf.iter().map(|x| x.1).sum();
        assert!((s - 1.0).abs() < 1e-12);
    }
    assert_eq!(w.influences[0][0].0, 0);
    assert!(w.influences[0][0].1 > 0.95, "{:?}", w.influences[0]);
    assert_eq!(w.influences[2][0].0, 1);
    let mid = &w.influences[1];
    assert_eq!(mid.len(), 2);
    assert!((mid[0].1 - 0.5).abs() < 1e-6, "{mid:?}");
}

#[test]
fn skinning_moves_a_vertex_rigidly_with_its_only_bone_and_blends_between() {
    let model = two_bone_model(vec![[0.005, 0.005, 0.012], [0.03, 0.005, 0.005]]);
    let w = Weights::compute(
        &model,
        LbsOptions {
            falloff: 0.005,
            ..LbsOptions::default()
        },
    )
    .expect("weights");
    let shift = Pose {
        translation: [0.0, 0.0, 0.01],
        rotation: [1.0, 0.0, 0.0, 0.0],
    };
    let mut out = Vec::new();
    w.skin(&[Pose::IDENTITY, shift], &mut out);
    // vertex 0 is only on bone a: it does not move
    assert!((out[0][2] - 0.012).abs() < 1e-12);
    // vertex 1 is halfway: half of bone b's shift
    assert!((out[1][2] - 0.010).abs() < 1e-9, "{:?}", out[1]);
}

#[test]
fn points_inside_elements_and_bones() {
    let fe = FeBody {
        name: "m".into(),
        nodes: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        node_masses: vec![1.0; 4],
        element_kinds: vec![ElementKind::Tet4],
        connectivity: vec![0, 1, 2, 3],
        rest_volumes: vec![1.0 / 6.0],
        material: Material {
            youngs_modulus: 1.0,
            poisson_ratio: 0.3,
            density: 1.0,
            rayleigh_alpha: 0.0,
            rayleigh_beta: 0.0,
        },
    };
    let nodes = fe.nodes.clone();
    let g = ElementGrid::new(std::slice::from_ref(&fe), &[&nodes], 0.3);
    assert_eq!(g.inside(&[0.1, 0.1, 0.1]), Some(0));
    assert_eq!(g.inside(&[0.5, 0.5, 0.5]), None);
    assert_eq!(g.inside(&[-0.1, 0.1, 0.1]), None);

    let model = two_bone_model(vec![[0.0; 3]]);
    let inside = measure::BoneInside::new(&model, |_| true).expect("trees");
    let rest = measure::poses(&[Pose::IDENTITY, Pose::IDENTITY]);
    assert_eq!(inside.inside(&[0.005, 0.004, 0.006], &rest), Some(0));
    assert_eq!(inside.inside(&[0.055, 0.004, 0.006], &rest), Some(1));
    assert_eq!(inside.inside(&[0.03, 0.03, 0.03], &rest), None);
    let moved = measure::poses(&[
        Pose {
            translation: [0.1, 0.0, 0.0],
            rotation: [1.0, 0.0, 0.0, 0.0],
        },
        Pose::IDENTITY,
    ]);
    assert_eq!(inside.inside(&[0.005, 0.004, 0.006], &moved), None);
    assert_eq!(inside.inside(&[0.105, 0.004, 0.006], &moved), Some(0));
}

#[test]
fn stats_of_values() {
    let s = Stats::of([1.0, 3.0, 2.0]);
    assert_eq!((s.count, s.mean, s.min, s.max), (3, 2.0, 1.0, 3.0));
    assert_eq!(Stats::of([]).count, 0);
}

#[test]
fn a_huge_distorted_element_is_still_found_without_filling_the_grid() {
    let fe = FeBody {
        name: "m".into(),
        nodes: vec![
            [0.0; 3],
            [100.0, 0.0, 0.0],
            [0.0, 100.0, 0.0],
            [0.0, 0.0, 100.0],
        ],
        node_masses: vec![1.0; 4],
        element_kinds: vec![ElementKind::Tet4],
        connectivity: vec![0, 1, 2, 3],
        rest_volumes: vec![1.0],
        material: Material {
            youngs_modulus: 1.0,
            poisson_ratio: 0.3,
            density: 1.0,
            rayleigh_alpha: 0.0,
            rayleigh_beta: 0.0,
        },
    };
    let nodes = fe.nodes.clone();
    let g = ElementGrid::new(std::slice::from_ref(&fe), &[&nodes], 0.01);
    assert_eq!(g.inside(&[10.0, 10.0, 10.0]), Some(0));
    assert_eq!(g.inside(&[60.0, 60.0, 60.0]), None);
}

// ---- the neck volume (NeckRegion) ----

use super::measure::{NeckRegion, RegionError, Unmeasurable};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

/// A closed-off tube of skin: `n` vertices per ring of radius `r` at `z = -0.02 + 0.01 k`,
/// `k < rings`, triangles facing outwards (the skin goes on beyond both planes).
fn tube(n: usize, r: f64, rings: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let mut v = Vec::new();
    for k in 0..rings {
        for j in 0..n {
            let a = std::f64::consts::TAU * j as f64 / n as f64;
            v.push([r * a.cos(), r * a.sin(), -0.02 + 0.01 * k as f64]);
        }
    }
    let id = |k: usize, j: usize| (k * n + j % n) as u32;
    let mut t = Vec::new();
    for k in 0..rings - 1 {
        for j in 0..n {
            t.push([id(k, j), id(k, j + 1), id(k + 1, j + 1)]);
            t.push([id(k, j), id(k + 1, j + 1), id(k + 1, j)]);
        }
    }
    (v, t)
}

/// An independent estimate of the volume a closed triangle surface encloses: points of a
/// grid of spacing `h` counted inside by the parity of crossings along +x.
fn grid_volume(tris: &[[Vector3<f64>; 3]], h: f64) -> f64 {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for t in tris {
        for p in t {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
    }
    // offsets that no vertex or edge of the test shapes meets exactly
    let (oy, oz) = (0.3137 * h, 0.4711 * h);
    let mut count = 0usize;
    let mut y = lo.y + oy;
    while y < hi.y {
        let mut z = lo.z + oz;
        while z < hi.z {
            let mut xs: Vec<f64> = Vec::new();
            for [a, b, c] in tris {
                // the line {(x, y, z)} against the triangle's yz projection
                let d = (b.y - a.y) * (c.z - a.z) - (c.y - a.y) * (b.z - a.z);
                if d.abs() < 1e-18 {
                    continue;
                }
                let u = ((y - a.y) * (c.z - a.z) - (c.y - a.y) * (z - a.z)) / d;
                let v = ((b.y - a.y) * (z - a.z) - (y - a.y) * (b.z - a.z)) / d;
                if u >= 0.0 && v >= 0.0 && u + v <= 1.0 {
                    xs.push(a.x + u * (b.x - a.x) + v * (c.x - a.x));
                }
            }
            xs.sort_by(f64::total_cmp);
            let mut x = lo.x + 0.5 * h;
            while x < hi.x {
                if xs.iter().filter(|&&s| s < x).count() % 2 == 1 {
                    count += 1;
                }
                x += h;
            }
            z += h;
        }
        y += h;
    }
    count as f64 * h * h * h
}

/// Lower rings follow body 0, upper ones body 1.
fn two_body_follow(v: &[[f64; 3]]) -> Vec<Vec<(u32, f64)>> {
    v.iter()
        .map(|p| vec![(if p[2] < 0.07 { 0 } else { 1 }, 1.0)])
        .collect()
}

#[test]
fn neck_volume_of_a_closed_cylinder_region_under_a_known_linear_map() {
    let (n, r) = (48, 0.06);
    let (v, t) = tube(n, r, 19);
    let follow = two_body_follow(&v);
    let region = NeckRegion::new(&v, &t, [-0.001, 0.141], &follow).unwrap();
    // rings at z = 0 … 0.14: 14 bands of 2n triangles, two planar loops
    assert_eq!(region.triangle_count(), 14 * 2 * n);
    assert_eq!(region.dropped_triangles(), 0);
    let still = [Isometry3::identity(); 2];
    let exact = 0.5 * n as f64 * r * r * (std::f64::consts::TAU / n as f64).sin() * 0.14;
    let v0 = region.volume(&v, &still).unwrap();
    assert!((v0 - exact).abs() < 1e-12 * exact, "{v0} against {exact}");
    // x → Q (diag(a, b, 1) x): volume × a b; the planes and the caps' apexes (on the axis)
    // stay, the rigid Q moves both bodies
    let (a, b) = (1.25, 0.8 * 0.9);
    let q = Isometry3::from_parts(
        Translation3::new(0.3, -0.1, 1.2),
        UnitQuaternion::from_euler_angles(0.4, -0.2, 1.1),
    );
    let x: Vec<[f64; 3]> = v
        .iter()
        .map(|p| {
            let s = q * Point3::new(a * p[0], b * p[1], p[2]);
            [s.x, s.y, s.z]
        })
        .collect();
    let v1 = region.volume(&x, &[q, q]).unwrap();
    assert!(
        (v1 / v0 - a * b).abs() < 1e-9,
        "{} against {}",
        v1 / v0,
        a * b
    );
    // and the independent count agrees with the divergence theorem
    let est = grid_volume(&region.closed_surface(&x, &[q, q]), 0.0015);
    assert!((est / v1 - 1.0).abs() < 0.01, "grid {est} against {v1}");
}

/// The jaw-opening failure: a neck tube whose upper front skin (the chin) is carried by a
/// mandible hinged behind it, opened 20°; the physics simulates only the patch under the
/// jaw (what the jaw-open scene bake keeps simulated).
#[test]
fn jaw_opening_breaks_the_old_capped_patch_but_not_the_neck_region() {
    let (v, t) = tube(48, 0.06, 19);
    // mandible weight: front skin (y < 0) from z = 0.08 up, full at 0.12
    let w_jaw = |p: &[f64; 3]| {
        if p[1] >= -0.01 {
            return 0.0;
        }
        ((p[2] - 0.08) / 0.04).clamp(0.0, 1.0) * ((-p[1] - 0.01) / 0.03).clamp(0.0, 1.0)
    };
    let follow: Vec<Vec<(u32, f64)>> = v
        .iter()
        .map(|p| {
            let w = w_jaw(p);
            if w > 0.0 {
                vec![(1, w), (0, 1.0 - w)]
            } else {
                vec![(0, 1.0)]
            }
        })
        .collect();
    // hinge about x through (0, 0.03, 0.15), opening: the chin goes down and back
    let hinge = Point3::new(0.0, 0.03, 0.15);
    let open = Isometry3::from_parts(Translation3::from(hinge.coords), UnitQuaternion::identity())
        * Isometry3::rotation(Vector3::x() * 20f64.to_radians())
        * Isometry3::from_parts(
            Translation3::from(-hinge.coords),
            UnitQuaternion::identity(),
        );
    let moves = [Isometry3::identity(), open];
    // blended (LBS-like) skin
    let x: Vec<[f64; 3]> = v
        .iter()
        .zip(&follow)
        .map(|(p, f)| {
            let p = Point3::new(p[0], p[1], p[2]);
            let s = f.iter().fold(Vector3::zeros(), |acc, &(b, w)| {
                acc + w * (moves[b as usize] * p).coords
            });
            [s.x, s.y, s.z]
        })
        .collect();
    // the old measure: the simulated patch under the jaw, capped over its one rim
    let patch = |i: u32| {
        let p = v[i as usize];
        p[1] < -0.02 && p[2] > 0.075 && p[2] < 0.135
    };
    let old = RegionVolume::new(&t, patch);
    assert_eq!(old.loop_count(), 1, "an open patch, not a tube");
    let (o0, o1) = (old.volume(&v), old.volume(&x));
    let old_change = (o1 - o0) / o0;
    assert!(
        o0 < 0.05 * 0.5 * 48.0 * 0.0036 * 0.14 && old_change.abs() > 0.5,
        "the old measure's patch volume {o0} m³, change {old_change}"
    );
    // the new one: the tube between the planes, caps following their rims' bodies
    let region = NeckRegion::new(&v, &t, [-0.001, 0.141], &follow).unwrap();
    let v0 = region.volume(&v, &[Isometry3::identity(); 2]).unwrap();
    let v1 = region.volume(&x, &moves).unwrap();
    let change = (v1 - v0) / v0;
    assert!(change > -0.3 && change < 0.1, "{change}");
    let est = grid_volume(&region.closed_surface(&x, &moves), 0.0015);
    assert!((est / v1 - 1.0).abs() < 0.01, "grid {est} against {v1}");
    eprintln!(
        "old {:+.1} %, new {:+.2} %",
        100.0 * old_change,
        100.0 * change
    );
}

#[test]
fn a_region_that_cannot_be_closed_is_refused_with_its_reason() {
    let (v, t) = tube(24, 0.06, 19);
    let follow = two_body_follow(&v);
    let still = [Isometry3::identity(); 2];
    // a hole in the skin between the planes: three loops
    let holed: Vec<[u32; 3]> = t.iter().copied().filter(|x| x[0] != 24 * 8 + 3).collect();
    assert_eq!(
        NeckRegion::new(&v, &holed, [-0.001, 0.141], &follow).unwrap_err(),
        RegionError::Loops(3)
    );
    assert!(matches!(
        NeckRegion::new(&v, &t, [0.1, 0.05], &follow),
        Err(RegionError::Planes(..))
    ));
    assert!(matches!(
        NeckRegion::new(&v, &t, [1.0, 2.0], &follow),
        Err(RegionError::Empty(..))
    ));
    assert!(matches!(
        NeckRegion::new(&v, &[[0, 1, 9999]], [-0.001, 0.141], &follow),
        Err(RegionError::Index(0, _))
    ));
    // inward-facing skin
    let inward: Vec<[u32; 3]> = t.iter().map(|x| [x[0], x[2], x[1]]).collect();
    assert!(matches!(
        NeckRegion::new(&v, &inward, [-0.001, 0.141], &follow),
        Err(RegionError::Rest(_))
    ));
    let region = NeckRegion::new(&v, &t, [-0.001, 0.141], &follow).unwrap();
    // the upper rim mirrored through its plane's axis: the loop turns the other way round
    let mut x = v.clone();
    for p in x.iter_mut().filter(|p| p[2] > 0.135) {
        p[1] = -p[1];
    }
    let e = region.volume(&x, &still).unwrap_err();
    assert!(
        matches!(e, Unmeasurable::CapFolds { name: "upper", .. }),
        "{e}"
    );
    // not finite
    let mut x = v.clone();
    x[24 * 5][0] = f64::NAN;
    assert_eq!(
        region.volume(&x, &still).unwrap_err(),
        Unmeasurable::NonFinite(24 * 5)
    );
    // squashed flat: nothing enclosed
    let flat: Vec<[f64; 3]> = v.iter().map(|p| [p[0], 0.0, p[2]]).collect();
    assert!(region.volume(&flat, &still).is_err());
}
