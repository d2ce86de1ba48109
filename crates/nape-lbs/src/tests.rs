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
