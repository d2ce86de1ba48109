//! Unit tests of each check: the sample passes, and one change at a time breaks exactly the
//! invariant it should (and says where).

use nape_format::sample::sample_model;
use nape_format::{
    Anchor, Body, ElementKind, FeBody, Material, Model, Motion, Pose, SpringKind, write,
};

use crate::{CheckOptions, CheckReport, Invariant, check, check_bytes};

fn run(m: &Model) -> CheckReport {
    check(m, &CheckOptions::default())
}

/// The invariants with at least one violation.
fn violated(r: &CheckReport) -> Vec<Invariant> {
    r.invariants
        .iter()
        .filter(|s| s.violations > 0)
        .map(|s| s.invariant)
        .collect()
}

/// Asserts that exactly `want` are violated and returns the violations' text.
fn only(m: &Model, want: &[Invariant]) -> String {
    let r = run(m);
    assert_eq!(violated(&r), want, "{}", r.human());
    assert!(!r.ok);
    r.violations
        .iter()
        .map(|v| format!("{}: {}: {}\n", v.invariant, v.item, v.detail))
        .collect()
}

#[test]
fn invariants_are_listed_in_declaration_order() {
    for (i, inv) in Invariant::ALL.iter().enumerate() {
        assert_eq!(*inv as usize, i, "{inv}");
        let json = serde_json::to_string(inv).expect("serializes");
        assert_eq!(json, format!("\"{}\"", inv.name()));
    }
}

#[test]
fn the_sample_passes_and_every_invariant_is_exercised() {
    let r = run(&sample_model());
    assert!(r.ok, "{}", r.human());
    assert_eq!(r.violation_count, 0);
    for s in &r.invariants {
        // The digest is only known for a file.
        if s.invariant != Invariant::Digest {
            assert!(s.checked > 0, "{} checked nothing", s.invariant);
        }
    }
    let t = &r.totals;
    assert_eq!((t.rigid_mass_kg, t.skin_mass_kg), (9.7, 0.003));
    assert_eq!(
        t.total_mass_kg,
        t.rigid_mass_kg + t.fe_mass_kg + t.skin_mass_kg
    );
    let fe = &r.fe_bodies[0];
    assert_eq!(fe.mass_kg, t.fe_mass_kg);
    assert_eq!(fe.measured, 3);
    assert!(fe.min_scaled_jacobian.expect("measured") > 0.5);
    // Row-sum lumping: the node masses add up to density times volume.
    assert!((fe.mass_kg - fe.density_volume_kg).abs() < 1e-12 * fe.mass_kg);
    for j in &r.joints {
        assert!(j.frame_gap_m.expect("measured") < 1e-12, "{j:?}");
        assert!(
            j.parent_distance_m.expect("measured").abs() < 1e-12,
            "{j:?}"
        );
        assert!(j.child_distance_m.expect("measured").abs() < 1e-12, "{j:?}");
    }
    assert!(r.constraints.max_distance_m.expect("one") < 1e-12);
    // Deterministic output.
    assert_eq!(r.to_json(), run(&sample_model()).to_json());
}

#[test]
fn the_digest_is_checked_for_files() {
    let mut bytes = write(&sample_model()).expect("writes");
    let r = check_bytes(&bytes, &CheckOptions::default()).expect("decodes");
    assert!(r.ok, "{}", r.human());
    assert_eq!(r.summary(Invariant::Digest).map(|s| s.checked), Some(1));
    // The lowest byte of the first F64 tensor's first value (data starts after the header).
    let header_len = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    bytes[8 + header_len] ^= 0x01;
    let r = check_bytes(&bytes, &CheckOptions::default()).expect("decodes");
    assert_eq!(violated(&r), [Invariant::Digest], "{}", r.human());
}

#[test]
fn non_finite_values_are_named() {
    let mut m = sample_model();
    m.bodies[1].mass = f64::NAN;
    m.fe_bodies[0].nodes[3][1] = f64::INFINITY;
    m.springs.d[2] = f64::NEG_INFINITY;
    let text = only(
        &m,
        &[Invariant::Finite, Invariant::Mass, Invariant::SpringDamping],
    );
    assert!(
        text.contains("finite: body 1 \"skull\": mass = NaN"),
        "{text}"
    );
    assert!(
        text.contains("finite: fe_body 0 \"sternohyoid\": node 3 = [") && text.contains("inf"),
        "{text}"
    );
    assert!(
        text.contains("finite: spring 2 (epidermal): d = -inf"),
        "{text}"
    );
}

#[test]
fn indices_out_of_range_are_named_and_never_panic() {
    let mut m = sample_model();
    m.joints[1].child = 7;
    m.springs.anchors[0][1] = 99;
    m.fe_bodies[0].connectivity[17] = 18;
    m.skin.triangles[1][2] = 4;
    m.skin.springs[7] = 12;
    m.skin.bindings[0].anchor = 14;
    if let Anchor::FeElement { element, .. } = &mut m.anchors[5] {
        *element = 3;
    }
    if let Some(scene) = &mut m.scene {
        scene.joint_tracks[0].joint = 2;
        scene.activation_tracks[0].actuator = 1;
    }
    m.bodies[2].surface_triangles[0][0] = 4;
    let r = run(&m);
    assert!(r.violates(Invariant::IndexRange), "{}", r.human());
    let s = r.summary(Invariant::IndexRange).expect("listed");
    assert_eq!(s.violations, 10, "{}", r.human());
    let text: String = r
        .violations
        .iter()
        .filter(|v| v.invariant == Invariant::IndexRange)
        .map(|v| format!("{}: {}\n", v.item, v.detail))
        .collect();
    for want in [
        "joint 1 \"skull-mandible\": child = 7 is out of range (must be below 3)",
        "spring 0 (epidermal): anchor 1 = 99 is out of range (must be below 14)",
        "fe_body 0 \"sternohyoid\": connectivity entry 17 = 18",
        "skin: triangle 1 corner 2 = 4",
        "skin: spring entry 7 = 12",
        "skin vertex 0: binding anchor = 14",
        "anchor 5 (fe_element): element = 3 is out of range (must be below 3)",
        "scene joint track 0: joint = 2",
        "scene activation track 0: actuator = 1",
        "body 2 \"mandible\": surface triangle 0 corner 0 = 4",
    ] {
        assert!(text.contains(want), "{want} not in\n{text}");
    }
}

#[test]
fn arrays_of_different_lengths_are_named_and_never_panic() {
    let mut m = sample_model();
    m.springs.k.pop();
    m.fe_bodies[0].node_masses.pop();
    m.fe_bodies[0].rest_volumes.clear();
    m.fe_bodies[0].connectivity.truncate(10);
    m.skin.bindings.pop();
    m.skin.vertex_masses.push(1.0);
    let r = run(&m);
    let s = r.summary(Invariant::ArrayLengths).expect("listed");
    assert_eq!(s.violations, 6, "{}", r.human());
}

#[test]
fn names_and_provenance() {
    let mut m = sample_model();
    m.bodies[2].name = "skull".into();
    m.joints[0].name.clear();
    let text = only(&m, &[Invariant::Names]);
    assert!(text.contains("body 2 \"skull\": duplicate name (first used by body 1)"));
    assert!(text.contains("joint 0: empty name"));
    let mut m = sample_model();
    m.provenance.pipeline_sha256 = "ABCD".into();
    only(&m, &[Invariant::Provenance]);
}

#[test]
fn quaternions_and_axes_must_be_unit() {
    let mut m = sample_model();
    for q in &mut m.bodies[0].rest_pose.rotation {
        *q *= 1.001;
    }
    m.joints[1].kind = nape_format::JointKind::Revolute {
        axis: [1.0, 0.01, 0.0],
    };
    let r = run(&m);
    assert_eq!(
        r.summary(Invariant::UnitNorm).map(|s| s.violations),
        Some(2)
    );
}

#[test]
fn masses_must_be_positive_except_static_skin_vertices() {
    let mut m = sample_model();
    m.bodies[0].mass = 0.0;
    m.fe_bodies[0].node_masses[4] = -1e-6;
    m.skin.vertex_masses[1] = 0.0; // bound to an FE body
    let text = only(&m, &[Invariant::Mass]);
    assert!(
        text.contains("body 0 \"base\": mass 0 kg is not positive"),
        "{text}"
    );
    assert!(text.contains("fe_body 0 \"sternohyoid\" node 4"), "{text}");
    assert!(text.contains("skin vertex 1 (fe)"), "{text}");
    // Vertex 3 is static with mass 0 in the sample; negative is not allowed.
    assert_eq!(sample_model().skin.vertex_masses[3], 0.0);
    let mut m = sample_model();
    m.skin.vertex_masses[3] = -0.001;
    only(&m, &[Invariant::Mass]);
}

#[test]
fn inertia_must_be_positive_definite_and_satisfy_the_triangle_inequality() {
    let mut m = sample_model();
    m.bodies[1].inertia = [1e-3, 1e-3, -1e-4, 0.0, 0.0, 0.0];
    only(&m, &[Invariant::InertiaSpd]);
    let mut m = sample_model();
    m.bodies[1].inertia = [1e-3, 1e-3, 3e-3, 0.0, 0.0, 0.0];
    let text = only(&m, &[Invariant::InertiaTriangle]);
    assert!(text.contains("body 1 \"skull\""), "{text}");
    // Off-diagonal terms count: these entries have a negative principal moment.
    let mut m = sample_model();
    m.bodies[1].inertia = [1e-3, 1e-3, 1e-3, 2e-3, 0.0, 0.0];
    only(&m, &[Invariant::InertiaSpd]);
    // A flat plate reaches the bound (Izz = Ixx + Iyy) and passes.
    let mut m = sample_model();
    m.bodies[1].inertia = [1e-3, 2e-3, 3e-3, 0.0, 0.0, 0.0];
    assert!(run(&m).ok);
}

#[test]
fn joint_bodies_and_limits() {
    let mut m = sample_model();
    m.joints[0].limits[1] = [0.4, -0.4];
    m.joints[1].limits[2] = [0.0, 0.1];
    let r = run(&m);
    assert_eq!(violated(&r), [Invariant::JointLimits], "{}", r.human());
    assert_eq!(
        r.summary(Invariant::JointLimits).map(|s| s.violations),
        Some(2)
    );
    let mut m = sample_model();
    m.joints[0].child = 0;
    let r = run(&m);
    assert!(r.violates(Invariant::JointBodies), "{}", r.human());
}

/// Moves joint `j`'s pivot by `delta` (world) on both bodies, keeping the frames coincident.
fn move_pivot(m: &mut Model, j: usize, delta: [f64; 3]) {
    use nalgebra::Vector3;
    let local = |m: &Model, body: u32| {
        let r =
            crate::geometry::rotation(m.bodies[body as usize].rest_pose.rotation).expect("unit");
        r.inverse() * Vector3::from(delta)
    };
    let (p, c) = (local(m, m.joints[j].parent), local(m, m.joints[j].child));
    for k in 0..3 {
        m.joints[j].parent_frame.translation[k] += p[k];
        m.joints[j].child_frame.translation[k] += c[k];
    }
}

#[test]
fn joint_frames_must_coincide_at_rest() {
    let mut m = sample_model();
    m.joints[0].child_frame.translation[2] += 1e-4;
    let text = only(&m, &[Invariant::JointFramesCoincide]);
    assert!(text.contains("0.1000 mm apart"), "{text}");
    // 1e-7 m is within the 1e-6 m tolerance.
    let mut m = sample_model();
    m.joints[0].child_frame.translation[2] += 1e-7;
    assert!(run(&m).ok);
}

#[test]
fn pivots_must_be_on_or_inside_both_surfaces() {
    // 20 mm up from the base's slanted face: 11.5 mm outside the base, inside the skull.
    let mut m = sample_model();
    move_pivot(&mut m, 0, [0.0, 0.0, 0.02]);
    let text = only(&m, &[Invariant::JointPivotSurface]);
    assert!(
        text.contains("11.5470 mm outside the surface of the parent body 0 \"base\""),
        "{text}"
    );
    let r = run(&m);
    assert!(
        r.joints[0].child_distance_m.expect("measured") < 0.0,
        "inside the skull"
    );
    // 4 mm out is within the 5 mm tolerance, and a tighter tolerance refuses it.
    let mut m = sample_model();
    move_pivot(&mut m, 0, [0.0, 0.0, 0.004 * 3f64.sqrt()]);
    assert!(run(&m).ok, "{}", run(&m).human());
    let strict = CheckOptions {
        pivot_tolerance_m: 3e-3,
        ..CheckOptions::default()
    };
    assert!(check(&m, &strict).violates(Invariant::JointPivotSurface));
    // A body without surface triangles cannot hold a pivot.
    let mut m = sample_model();
    m.bodies[2].surface_triangles.clear();
    let text = only(&m, &[Invariant::JointPivotSurface]);
    assert!(text.contains("has no surface triangles"), "{text}");
}

#[test]
fn the_rest_pose_must_respect_the_joint() {
    use nalgebra::{UnitQuaternion, Vector3};
    let turn = |m: &mut Model, j: usize, axis: Vector3<f64>, angle: f64| {
        let q = crate::geometry::rotation(m.joints[j].child_frame.rotation).expect("unit")
            * UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
        m.joints[j].child_frame.rotation = [q.w, q.i, q.j, q.k];
    };
    // Revolute about x with limits [0, 0.5]: 0.3 is fine, 0.7 is not, and a turn about y
    // leaves the joint's axis.
    let mut m = sample_model();
    turn(&mut m, 1, Vector3::x(), 0.3);
    assert!(run(&m).ok, "{}", run(&m).human());
    let mut m = sample_model();
    turn(&mut m, 1, Vector3::x(), 0.7);
    let text = only(&m, &[Invariant::JointRestPose]);
    assert!(text.contains("rest angle 0 = 0.700000 rad"), "{text}");
    let mut m = sample_model();
    turn(&mut m, 1, Vector3::y(), 0.01);
    let text = only(&m, &[Invariant::JointRestPose]);
    assert!(text.contains("off the revolute axis"), "{text}");
    // Ball: flexion 0.55 is above its 0.5 limit.
    let mut m = sample_model();
    turn(&mut m, 0, Vector3::x(), 0.55);
    let text = only(&m, &[Invariant::JointRestPose]);
    assert!(text.contains("rest angle 0 = 0.550000 rad"), "{text}");
}

#[test]
fn actuator_parameters() {
    for change in [
        (|a: &mut nape_format::Actuator| a.f_o = 0.0) as fn(&mut nape_format::Actuator),
        |a| a.l_max = a.l_o,
        |a| a.l_o = -0.01,
        |a| a.gamma = -0.1,
        |a| a.d_m = -1.0,
        |a| a.tendon_ratio = 1.0,
    ] {
        let mut m = sample_model();
        change(&mut m.actuators[0]);
        let text = only(&m, &[Invariant::ActuatorParameters]);
        assert!(text.contains("actuator 0 \"anterior_digastric\""), "{text}");
    }
}

#[test]
fn spring_parameters() {
    let mut m = sample_model();
    m.springs.rest_length[3] = 0.0;
    let text = only(&m, &[Invariant::SpringRestLength]);
    assert!(text.contains("spring 3 (epidermal)"), "{text}");
    let mut m = sample_model();
    m.springs.k[8] = f64::INFINITY;
    only(&m, &[Invariant::Finite, Invariant::SpringStiffness]);
    let mut m = sample_model();
    m.springs.k[8] = 0.0;
    only(&m, &[Invariant::SpringStiffness]);
    let mut m = sample_model();
    m.springs.d[8] = -0.1;
    only(&m, &[Invariant::SpringDamping]);
}

#[test]
fn constraint_anchors_must_be_on_their_bone() {
    // Anchor 4 is the base end of constraint spring 8; 20 mm down it is 11.5 mm inside.
    let mut m = sample_model();
    if let Anchor::Rigid { point, .. } = &mut m.anchors[4] {
        point[2] -= 0.02;
    }
    let text = only(&m, &[Invariant::ConstraintAnchorSurface]);
    assert!(
        text.contains("spring 8 (constraint): its bone end anchor 4 (rigid)")
            && text.contains("11.5470 mm from the surface of body 0 \"base\""),
        "{text}"
    );
    let loose = CheckOptions {
        anchor_tolerance_m: 0.02,
        ..CheckOptions::default()
    };
    assert!(check(&m, &loose).ok);
    // A constraint between two FE anchors has no bone end.
    let mut m = sample_model();
    m.springs.anchors[8] = [6, 5];
    let text = only(&m, &[Invariant::ConstraintAnchorSurface]);
    assert!(text.contains("has no rigid (bone) end"), "{text}");
}

#[test]
fn materials() {
    let mut m = sample_model();
    m.fe_bodies[0].material.poisson_ratio = 0.5;
    m.fe_bodies[0].material.density = 0.0;
    let r = run(&m);
    assert_eq!(violated(&r), [Invariant::Material]);
    assert_eq!(
        r.summary(Invariant::Material).map(|s| s.violations),
        Some(2)
    );
}

/// A model with one FE body: a single element of `kind` at `nodes`, its rest volume given,
/// held at its first node by a crossed strand to the world.
fn one_element(kind: ElementKind, nodes: Vec<[f64; 3]>, rest_volume: f64) -> Model {
    let n = nodes.len();
    let mut springs = nape_format::Springs::default();
    springs.push(SpringKind::Crossed, [0, 1], 1.0, 0.0, 1e-3);
    Model {
        anchors: vec![
            Anchor::FeNode {
                fe_body: 0,
                node: 0,
            },
            Anchor::World { point: nodes[0] },
        ],
        springs,
        fe_bodies: vec![FeBody {
            name: "muscle".into(),
            node_masses: vec![1e-3; n],
            connectivity: (0..n as u32).collect(),
            nodes,
            element_kinds: vec![kind],
            rest_volumes: vec![rest_volume],
            material: Material {
                youngs_modulus: 1e5,
                poisson_ratio: 0.45,
                density: 1000.0,
                rayleigh_alpha: 0.0,
                rayleigh_beta: 0.0,
            },
        }],
        ..Model::default()
    }
}

fn cube() -> Vec<[f64; 3]> {
    vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
        [1.0, 1.0, 1.0],
        [0.0, 1.0, 1.0],
    ]
}

#[test]
fn element_volumes_and_scaled_jacobians() {
    // The unit cube, and a warped hex whose trilinear volume is not the tet split's.
    assert!(run(&one_element(ElementKind::Hex8, cube(), 1.0)).ok);
    // Node 6 moved by d: det J = 1 + d . (vw, uw, uv), so V = 1 + (dx + dy + dz) / 4 (the
    // 2x2x2 Gauss rule is exact; a tet split of the non-planar faces would not be).
    let mut warped = cube();
    warped[6] = [1.2, 1.3, 1.4];
    let exact = 1.0 + (0.2 + 0.3 + 0.4) / 4.0;
    let r = run(&one_element(ElementKind::Hex8, warped, exact));
    assert!(r.ok, "{}", r.human());
    // Inverted: the top face below the bottom one.
    let mut flipped = cube();
    for p in &mut flipped[4..] {
        p[2] = -1.0;
    }
    let text = only(
        &one_element(ElementKind::Hex8, flipped, 1.0),
        &[
            Invariant::ElementVolume,
            Invariant::ElementScaledJacobian,
            Invariant::RestVolume,
        ],
    );
    assert!(
        text.contains("fe_body 0 \"muscle\" element 0 (hex8)"),
        "{text}"
    );
    // One corner pushed through: the volume stays positive, that corner's Jacobian is not.
    let mut dented = cube();
    dented[6] = [0.3, 0.3, 0.3];
    let m = one_element(ElementKind::Hex8, dented, 1.0);
    let v = run(&m).fe_bodies[0].volume_m3;
    assert!((v - (1.0 - 3.0 * 0.7 / 4.0)).abs() < 1e-12, "{v}");
    let m = one_element(ElementKind::Hex8, m.fe_bodies[0].nodes.clone(), v);
    only(&m, &[Invariant::ElementScaledJacobian]);
    // A wedge in VTK order (0-1-2 wound away from 3-4-5) and a tet.
    let wedge = vec![
        [0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 0.0, 2.0],
        [0.0, 1.0, 2.0],
        [1.0, 0.0, 2.0],
    ];
    assert!(run(&one_element(ElementKind::Wedge6, wedge, 1.0)).ok);
    let tet = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    assert!(run(&one_element(ElementKind::Tet4, tet.clone(), 1.0 / 6.0)).ok);
    let mut inverted = tet;
    inverted.swap(1, 2);
    only(
        &one_element(ElementKind::Tet4, inverted, -1.0 / 6.0),
        &[Invariant::ElementVolume, Invariant::ElementScaledJacobian],
    );
}

#[test]
fn stored_rest_volumes_must_match() {
    let mut m = sample_model();
    m.fe_bodies[0].rest_volumes[1] *= 1.0 + 1e-6;
    let text = only(&m, &[Invariant::RestVolume]);
    assert!(text.contains("element 1 (wedge6)"), "{text}");
    let mut m = sample_model();
    m.fe_bodies[0].rest_volumes[1] *= 1.0 + 1e-12;
    assert!(run(&m).ok);
}

fn set_weights(m: &mut Model, a: usize, w: [f64; 8]) {
    match &mut m.anchors[a] {
        Anchor::FeElement { weights, .. } => *weights = w,
        other => panic!("anchor {a} is {other:?}"),
    }
}

#[test]
fn fe_anchor_weights() {
    // Anchor 5 is in the tet (element 2), anchor 10 in the hex (element 0).
    let mut m = sample_model();
    set_weights(
        &mut m,
        10,
        [0.2, 0.125, 0.125, 0.125, 0.125, 0.125, 0.125, 0.125],
    );
    let text = only(&m, &[Invariant::AnchorWeightsSum]);
    assert!(text.contains("anchor 10 (fe_element) in fe_body 0 \"sternohyoid\" element 0 (hex8)"));
    let mut m = sample_model();
    set_weights(&mut m, 5, [1.2, -0.1, -0.05, -0.05, 0.0, 0.0, 0.0, 0.0]);
    only(&m, &[Invariant::AnchorInsideElement]);
    // On a face: -1e-17 is within the tolerance.
    let mut m = sample_model();
    set_weights(
        &mut m,
        5,
        [0.5 + 1e-17, 0.5, 0.0, -1e-17, 0.0, 0.0, 0.0, 0.0],
    );
    assert!(run(&m).ok, "{}", run(&m).human());
    // Non-negative, summing to 1, but no point of the hex has these shape functions.
    let mut m = sample_model();
    set_weights(&mut m, 10, [0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
    only(&m, &[Invariant::AnchorShapeFunctions]);
    // A corner of the hex is a point of it (natural coordinates (1, 1, 1)).
    let mut m = sample_model();
    set_weights(&mut m, 10, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    assert!(run(&m).ok);
    let mut m = sample_model();
    set_weights(&mut m, 5, [0.25, 0.25, 0.25, 0.25, 0.0, 0.1, 0.0, 0.0]);
    only(&m, &[Invariant::AnchorUnusedWeights]);
}

#[test]
fn skin_bindings_and_connecting_springs() {
    // Static vertex 3 on an FE anchor.
    let mut m = sample_model();
    m.skin.bindings[3].anchor = 5;
    let text = only(&m, &[Invariant::SkinBinding]);
    assert!(text.contains("skin vertex 3 (static)"), "{text}");
    // Vertex 2's connecting spring (7) dropped from the skin's list.
    let mut m = sample_model();
    m.skin.springs.retain(|&s| s != 7);
    let text = only(&m, &[Invariant::SkinConnectingSpring]);
    assert!(
        text.contains("skin vertex 2 (rigid)")
            && text.contains(
                "spring 7 (connecting) joins it to its binding anchor 4 (rigid) but is not listed"
            ),
        "{text}"
    );
    // ... or of the wrong kind.
    let mut m = sample_model();
    m.springs.kind[5] = SpringKind::Crossed;
    let text = only(&m, &[Invariant::SkinConnectingSpring]);
    assert!(text.contains("is not a connecting spring"), "{text}");
    // ... or going elsewhere.
    let mut m = sample_model();
    m.springs.anchors[6] = [1, 4];
    let text = only(&m, &[Invariant::SkinConnectingSpring]);
    assert!(
        text.contains("skin vertex 1 (fe)")
            && text.contains("no connecting spring in skin.springs joins anchor 1"),
        "{text}"
    );
}

#[test]
fn skin_spring_order_and_scene() {
    let mut m = sample_model();
    m.skin.springs.swap(2, 3);
    only(&m, &[Invariant::SkinSpringOrder]);
    let mut m = sample_model();
    if let Some(scene) = &mut m.scene {
        scene.activation_tracks[0].values[1] = 1.5;
        scene.joint_tracks[0].times[2] = 0.5;
        scene.roi_z = [1.7, 1.3];
        scene.duration = 0.0;
    }
    let r = run(&m);
    assert_eq!(violated(&r), [Invariant::Scene], "{}", r.human());
    assert_eq!(r.summary(Invariant::Scene).map(|s| s.violations), Some(4));
}

#[test]
fn violations_are_counted_beyond_the_listed_ones() {
    let mut m = sample_model();
    for v in &mut m.skin.vertices {
        v[0] = f64::NAN;
    }
    let few = CheckOptions {
        max_listed: 2,
        ..CheckOptions::default()
    };
    let r = check(&m, &few);
    let s = r.summary(Invariant::Finite).expect("listed");
    assert_eq!((s.violations, s.listed), (4, 2));
    assert_eq!(r.violations.len(), 2);
    assert!(r.human().contains("and 2 more"), "{}", r.human());
}

#[test]
fn whatever_validate_refuses_is_named_by_an_invariant() {
    // Each of these breaks a rule of Model::validate; nape-check must name it with an
    // invariant of its own, so that the format_rule safety net stays silent.
    type Change = Box<dyn Fn(&mut Model)>;
    let changes: Vec<Change> = vec![
        Box::new(|m| m.bodies[0].mass = f64::NAN),
        Box::new(|m| m.bodies[1].rest_pose.rotation = [1.0, 0.1, 0.0, 0.0]),
        Box::new(|m| m.joints[0].child = 0),
        Box::new(|m| m.joints[0].limits[1] = [0.5, -0.5]),
        Box::new(|m| m.joints[1].limits[1] = [0.0, 0.5]),
        Box::new(|m| m.skin.bindings[2].anchor = 5),
        Box::new(|m| {
            m.springs.k.pop();
        }),
        Box::new(|m| set_weights(m, 5, [0.25, 0.25, 0.25, 0.25, 0.0, 0.0, 0.1, 0.0])),
        Box::new(|m| {
            if let Some(s) = &mut m.scene {
                s.joint_tracks[0].times[2] = 1.0;
            }
        }),
        Box::new(|m| {
            if let Some(s) = &mut m.scene {
                // Joint 1 is revolute: its values use column 0 only.
                s.joint_tracks[0].joint = 1;
                s.joint_tracks[0].values[2] = [0.0, 0.2, 0.0];
            }
        }),
        Box::new(|m| {
            if let Some(s) = &mut m.scene {
                s.name.clear();
            }
        }),
        Box::new(|m| m.provenance.inputs[0].sha256 = "ABC".into()),
        Box::new(|m| m.fe_bodies[0].connectivity.push(0)),
        Box::new(|m| m.skin.springs.swap(0, 1)),
        Box::new(|m| m.fe_bodies[0].name = String::new()),
    ];
    for (i, change) in changes.iter().enumerate() {
        let mut m = sample_model();
        change(&mut m);
        let validate = m.validate();
        let r = run(&m);
        if validate.is_err() {
            assert!(
                !r.ok,
                "change {i}: validate refuses ({validate:?}) but nape-check passes"
            );
            assert!(
                !r.violates(Invariant::FormatRule),
                "change {i}: only the safety net caught {validate:?}\n{}",
                r.human()
            );
        }
    }
}

#[test]
fn a_model_with_a_body_but_nothing_else_is_checked() {
    let m = Model {
        bodies: vec![Body {
            name: "lonely".into(),
            role: "bone".into(),
            motion: Motion::Dynamic,
            mass: 1.0,
            com: [0.0; 3],
            inertia: [1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
            rest_pose: Pose::IDENTITY,
            surface_vertices: Vec::new(),
            surface_triangles: Vec::new(),
        }],
        ..Model::default()
    };
    assert!(run(&m).ok);
    assert!(run(&Model::default()).ok);
}

/// The 12 outward triangles of the box `[lo, hi]`, appended to a surface.
fn add_box(v: &mut Vec<[f64; 3]>, t: &mut Vec<[u32; 3]>, lo: [f64; 3], hi: [f64; 3]) {
    let base = v.len() as u32;
    for i in 0..8 {
        v.push([
            if i & 1 == 0 { lo[0] } else { hi[0] },
            if i & 2 == 0 { lo[1] } else { hi[1] },
            if i & 4 == 0 { lo[2] } else { hi[2] },
        ]);
    }
    for q in [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ] {
        t.push([base + q[0], base + q[1], base + q[2]]);
        t.push([base + q[0], base + q[2], base + q[3]]);
    }
}

/// Two bodies, each a pair of 20 mm boxes centred at x = ±`half_gap` (the child's above
/// z = 0, the parent's below, touching there), and a ball joint with its pivot at the
/// origin, between the pairs.
fn bilateral(half_gap: f64, child_sides: &[f64]) -> Model {
    let body = |name: &str, sides: &[f64], z: [f64; 2]| {
        let (mut v, mut t) = (Vec::new(), Vec::new());
        for &s in sides {
            add_box(
                &mut v,
                &mut t,
                [s * half_gap - 0.01, -0.01, z[0]],
                [s * half_gap + 0.01, 0.01, z[1]],
            );
        }
        Body {
            name: name.into(),
            role: "bone".into(),
            motion: Motion::Dynamic,
            mass: 0.1,
            com: [0.0; 3],
            inertia: [1e-5, 1e-5, 1e-5, 0.0, 0.0, 0.0],
            rest_pose: Pose::IDENTITY,
            surface_vertices: v,
            surface_triangles: t,
        }
    };
    Model {
        bodies: vec![
            body("lower", &[1.0, -1.0], [-0.02, 0.0]),
            body("upper", child_sides, [0.0, 0.02]),
        ],
        joints: vec![nape_format::Joint {
            name: "pair".into(),
            kind: nape_format::JointKind::Ball,
            parent: 0,
            child: 1,
            parent_frame: Pose::IDENTITY,
            child_frame: Pose::IDENTITY,
            limits: [[-0.5, 0.5]; 3],
        }],
        ..Model::default()
    }
}

#[test]
fn a_bilateral_joint_has_its_articulations_on_both_sides() {
    // The pivot is 20 mm from both bodies; at x = ±30 mm the line meets both.
    let m = bilateral(0.03, &[1.0, -1.0]);
    let r = run(&m);
    assert!(r.ok, "{}", r.human());
    let j = &r.joints[0];
    assert!(j.bilateral);
    assert!((j.parent_distance_m.expect("measured") - 0.02).abs() < 1e-12);
    let [a, b] = j.lateral_distances_m.expect("searched");
    assert!(a < 1e-9 && b < 1e-9, "{a} {b}");
    // Without the bilateral rule the pivot is simply far from both surfaces.
    let strict = CheckOptions {
        bilateral_reach_m: 0.0,
        ..CheckOptions::default()
    };
    let r = check(&m, &strict);
    assert_eq!(violated(&r), [Invariant::JointPivotSurface]);
    assert_eq!(
        r.summary(Invariant::JointPivotSurface)
            .map(|s| s.violations),
        Some(2)
    );
    // Articulations beyond the reach do not count.
    let r = run(&bilateral(0.1, &[1.0, -1.0]));
    assert!(r.violates(Invariant::JointPivotSurface), "{}", r.human());
    // The child only on one side: the other side has no articulation.
    let m = bilateral(0.03, &[1.0]);
    let text = only(&m, &[Invariant::JointPivotSurface]);
    assert!(
        text.contains("not the midpoint of two articulations")
            && text.contains("0.0000 mm (+ side)"),
        "{text}"
    );
}

#[test]
fn an_fe_piece_that_nothing_holds_is_named() {
    // A second, detached tetrahedron in the sample's FE body: nothing pulls on it.
    let mut m = sample_model();
    let fe = &mut m.fe_bodies[0];
    let base = fe.nodes.len() as u32;
    let origin = fe.nodes[0];
    for d in [
        [0.0, 0.0, 0.0],
        [0.01, 0.0, 0.0],
        [0.0, 0.01, 0.0],
        [0.0, 0.0, 0.01],
    ] {
        fe.nodes
            .push([origin[0] + 0.1 + d[0], origin[1] + d[1], origin[2] + d[2]]);
        fe.node_masses.push(1e-4);
    }
    fe.element_kinds.push(ElementKind::Tet4);
    fe.connectivity.extend([base, base + 1, base + 2, base + 3]);
    fe.rest_volumes.push(0.01f64.powi(3) / 6.0);
    let text = only(&m, &[Invariant::FePieceHeld]);
    assert!(
        text.contains("1 element(s)") && text.contains("fall freely"),
        "{text}"
    );
    // Held by a constraint spring to the base, it passes.
    let node = m.anchors.len() as u32;
    m.anchors.push(Anchor::FeNode {
        fe_body: 0,
        node: base,
    });
    let bone_end = m.anchors.len() as u32;
    let p = m.fe_bodies[0].nodes[base as usize];
    let base_pose = m.bodies[0].rest_pose;
    m.anchors.push(Anchor::Rigid {
        body: 0,
        point: [
            p[0] - base_pose.translation[0],
            p[1] - base_pose.translation[1],
            p[2] - base_pose.translation[2],
        ],
    });
    m.springs
        .push(SpringKind::Crossed, [node, bone_end], 100.0, 0.0, 0.01);
    let r = run(&m);
    assert!(
        !violated(&r).contains(&Invariant::FePieceHeld),
        "{}",
        r.human()
    );
}
