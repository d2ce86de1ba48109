//! A tiny valid model, for examples and for tests in this and other crates.

use crate::{
    ActivationTrack, Actuator, Anchor, BindingKind, Body, ElementKind, FeBody, InputFile, Joint,
    JointKind, JointTrack, Material, Model, Motion, Pose, Provenance, Scene, Skin, SkinBinding,
    SpringKind, Springs,
};
use sha2::{Digest, Sha256};

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn tet_volume(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> f64 {
    let (u, v, w) = (sub(b, a), sub(c, a), sub(d, a));
    (u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
        + u[2] * (v[0] * w[1] - v[1] * w[0]))
        / 6.0
}

/// Signed volume of an element (VTK order, positive when valid) by splitting it into tets:
/// exact for elements with planar faces (those of [`sample_model`]), an approximation of the
/// trilinear volume otherwise.
pub fn element_volume(kind: ElementKind, p: &[[f64; 3]]) -> f64 {
    let split: &[[usize; 4]] = match kind {
        ElementKind::Tet4 => &[[0, 1, 2, 3]],
        ElementKind::Wedge6 => &[[0, 1, 2, 3], [1, 2, 3, 4], [2, 3, 4, 5]],
        ElementKind::Hex8 => &[
            [0, 1, 3, 4],
            [1, 2, 3, 6],
            [1, 4, 5, 6],
            [3, 4, 6, 7],
            [1, 3, 4, 6],
        ],
    };
    let sum: f64 = split
        .iter()
        .map(|t| tet_volume(p[t[0]], p[t[1]], p[t[2]], p[t[3]]))
        .sum();
    // VTK winds the wedge's first triangle away from the second.
    if kind == ElementKind::Wedge6 {
        -sum
    } else {
        sum
    }
}

/// A rotation about a unit axis as `[w, x, y, z]`.
fn quat(axis: [f64; 3], angle: f64) -> [f64; 4] {
    let (s, c) = (angle / 2.0).sin_cos();
    [c, axis[0] * s, axis[1] * s, axis[2] * s]
}

/// The quaternion product `a b` (first `b`, then `a`).
fn multiply(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// The inverse of a unit quaternion.
fn conjugate(q: [f64; 4]) -> [f64; 4] {
    [q[0], -q[1], -q[2], -q[3]]
}

/// Rotates `p` by the unit quaternion `q`.
fn rotate(q: [f64; 4], p: [f64; 3]) -> [f64; 3] {
    let r = multiply(multiply(q, [0.0, p[0], p[1], p[2]]), conjugate(q));
    [r[1], r[2], r[3]]
}

/// Maps a point of the inner frame to the outer frame.
fn apply(pose: &Pose, p: [f64; 3]) -> [f64; 3] {
    let r = rotate(pose.rotation, p);
    [
        r[0] + pose.translation[0],
        r[1] + pose.translation[1],
        r[2] + pose.translation[2],
    ]
}

/// Places a point: shear, then rotate about z by 20°, then move to the neck.
fn place(p: [f64; 3]) -> [f64; 3] {
    let sheared = [p[0] + 0.2 * p[2], p[1], p[2]];
    let (s, c) = 20f64.to_radians().sin_cos();
    [
        0.01 + c * sheared[0] - s * sheared[1],
        -0.02 + s * sheared[0] + c * sheared[1],
        1.45 + sheared[2],
    ]
}

fn tetra_surface(size: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let v = vec![
        [0.0, 0.0, 0.0],
        [size, 0.0, 0.0],
        [0.0, size, 0.0],
        [0.0, 0.0, size],
    ];
    let t = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    (v, t)
}

fn body(name: &str, role: &str, motion: Motion, mass: f64, size: f64, rest: Pose) -> Body {
    let (surface_vertices, surface_triangles) = tetra_surface(size);
    let i = mass * size * size / 10.0;
    Body {
        name: name.into(),
        role: role.into(),
        motion,
        mass,
        com: [size / 4.0; 3],
        inertia: [i, i, i, -i / 20.0, 0.0, -i / 30.0],
        rest_pose: rest,
        surface_vertices,
        surface_triangles,
    }
}

/// A tiny valid model: three rigid bodies (static base, kinematic skull, dynamic mandible),
/// a ball and a revolute joint, one FE body with a hex, a wedge and a tet (sheared and
/// rotated, positively oriented in VTK order), every anchor kind, every spring kind, a
/// four-vertex skin patch with every binding kind, an actuator and a scene with a joint and
/// an activation track. For examples, tests of other crates and the Python reader test.
///
/// Physically valid too (`nape-check` passes it): positive masses, volumes and inertias,
/// joint pivots on both bodies' surfaces with coinciding joint frames at rest, the constraint's
/// bone end on the bone's surface, FE anchors inside their elements, every simulated skin
/// vertex tied by a connecting spring.
pub fn sample_model() -> Model {
    // The bodies are tetrahedra with a corner at their frame origin. Each joint's pivot is a
    // point on both bodies' surfaces: on the base's slanted face and the skull's bottom face,
    // then on the skull's face y = 0 and the mandible's face y = 0; the child's rest pose
    // follows from the pivot, and the child's joint frame is turned so that both joint
    // frames coincide in the world at rest (rest angles 0, within the limits).
    let base_rest = Pose {
        translation: [0.0, 0.0, 1.30],
        rotation: [1.0, 0.0, 0.0, 0.0],
    };
    let base_pivot = [0.02, 0.02, 0.06]; // on x + y + z = 0.1
    let skull_pivot = [0.01, 0.01, 0.0]; // on z = 0
    let skull_rotation = quat([0.0, 0.0, 1.0], 0.5);
    let skull_rest = Pose {
        translation: sub(
            apply(&base_rest, base_pivot),
            rotate(skull_rotation, skull_pivot),
        ),
        rotation: skull_rotation,
    };
    let skull_hinge = [0.05, 0.0, 0.05]; // on y = 0
    let mandible_hinge = [0.02, 0.0, 0.02]; // on y = 0
    let mandible_rotation = quat([1.0, 0.0, 0.0], -0.25);
    let mandible_rest = Pose {
        translation: sub(
            apply(&skull_rest, skull_hinge),
            rotate(mandible_rotation, mandible_hinge),
        ),
        rotation: mandible_rotation,
    };
    let bodies = vec![
        body("base", "base", Motion::Static, 5.0, 0.1, base_rest),
        body("skull", "skull", Motion::Kinematic, 4.5, 0.15, skull_rest),
        body(
            "mandible",
            "mandible",
            Motion::Dynamic,
            0.2,
            0.08,
            mandible_rest,
        ),
    ];
    let joints = vec![
        Joint {
            name: "base-skull".into(),
            kind: JointKind::Ball,
            parent: 0,
            child: 1,
            parent_frame: Pose {
                translation: base_pivot,
                rotation: [1.0, 0.0, 0.0, 0.0],
            },
            child_frame: Pose {
                translation: skull_pivot,
                rotation: conjugate(skull_rotation),
            },
            limits: [[-0.6, 0.5], [-0.4, 0.4], [-1.2, 1.2]],
        },
        Joint {
            name: "skull-mandible".into(),
            kind: JointKind::Revolute {
                axis: [1.0, 0.0, 0.0],
            },
            parent: 1,
            child: 2,
            parent_frame: Pose {
                translation: skull_hinge,
                rotation: [1.0, 0.0, 0.0, 0.0],
            },
            child_frame: Pose {
                translation: mandible_hinge,
                rotation: multiply(conjugate(mandible_rotation), skull_rotation),
            },
            limits: [[0.0, 0.5], [0.0, 0.0], [0.0, 0.0]],
        },
    ];

    // FE body: a sheared, rotated hex (20 x 10 x 10 mm), a wedge and a tet.
    let local: Vec<[f64; 3]> = vec![
        // hex, VTK order: bottom 0-3 counter-clockwise, top 4-7
        [0.0, 0.0, 0.0],
        [0.02, 0.0, 0.0],
        [0.02, 0.01, 0.0],
        [0.0, 0.01, 0.0],
        [0.0, 0.0, 0.01],
        [0.02, 0.0, 0.01],
        [0.02, 0.01, 0.01],
        [0.0, 0.01, 0.01],
        // wedge: triangle 8-10 (clockwise seen from the top, VTK), top 11-13
        [0.03, 0.0, 0.0],
        [0.03, 0.015, 0.0],
        [0.05, 0.0, 0.0],
        [0.03, 0.0, 0.012],
        [0.03, 0.015, 0.012],
        [0.05, 0.0, 0.012],
        // tet
        [0.06, 0.0, 0.0],
        [0.075, 0.0, 0.0],
        [0.06, 0.012, 0.0],
        [0.06, 0.0, 0.018],
    ];
    let nodes: Vec<[f64; 3]> = local.iter().map(|&p| place(p)).collect();
    let element_kinds = vec![ElementKind::Hex8, ElementKind::Wedge6, ElementKind::Tet4];
    let connectivity: Vec<u32> = (0..18).collect();
    let density = 1060.0;
    let mut rest_volumes = Vec::new();
    let mut node_masses = vec![0.0; nodes.len()];
    let mut at = 0usize;
    for &kind in &element_kinds {
        let idx = &connectivity[at..at + kind.nodes()];
        let pts: Vec<[f64; 3]> = idx.iter().map(|&i| nodes[i as usize]).collect();
        let v = element_volume(kind, &pts);
        rest_volumes.push(v);
        for &i in idx {
            node_masses[i as usize] += density * v / kind.nodes() as f64;
        }
        at += kind.nodes();
    }
    let fe = FeBody {
        name: "sternohyoid".into(),
        nodes,
        node_masses,
        element_kinds,
        connectivity,
        rest_volumes,
        material: Material {
            youngs_modulus: 50e6,
            poisson_ratio: 0.4,
            density,
            rayleigh_alpha: 0.0,
            rayleigh_beta: 0.01,
        },
    };

    // Skin: a 2 x 2 vertex patch in front of the FE body.
    let skin_vertices: Vec<[f64; 3]> = vec![
        [0.0, -0.06, 1.44],
        [0.03, -0.06, 1.44],
        [0.0, -0.06, 1.47],
        [0.03, -0.06, 1.47],
    ];
    let mut anchors = vec![
        Anchor::SkinVertex { vertex: 0 },
        Anchor::SkinVertex { vertex: 1 },
        Anchor::SkinVertex { vertex: 2 },
        Anchor::SkinVertex { vertex: 3 },
        // 4: rigid on the base (on its slanted face x + y + z = 0.1: the bone end of the
        // constraint), 5: FE element (tet centroid), 6: FE node, 7: world
        Anchor::Rigid {
            body: 0,
            point: [0.03, 0.03, 0.04],
        },
        Anchor::FeElement {
            fe_body: 0,
            element: 2,
            weights: [0.25, 0.25, 0.25, 0.25, 0.0, 0.0, 0.0, 0.0],
        },
        Anchor::FeNode {
            fe_body: 0,
            node: 0,
        },
        Anchor::World {
            point: [0.0, 0.0, 1.2],
        },
        // 8: rigid on the skull, 9: rigid on the mandible, 10: FE element in the hex
        Anchor::Rigid {
            body: 1,
            point: [0.0, -0.02, -0.03],
        },
        Anchor::Rigid {
            body: 2,
            point: [0.0, 0.01, 0.02],
        },
        Anchor::FeElement {
            fe_body: 0,
            element: 0,
            weights: [0.125; 8],
        },
        // 11: the wedge's first node (a crossed strand holds the wedge)
        Anchor::FeNode {
            fe_body: 0,
            node: 8,
        },
        // 12, 13: a hexahedron node and a tetrahedron node, joined by a tie (format 1.2)
        Anchor::FeNode {
            fe_body: 0,
            node: 1,
        },
        Anchor::FeNode {
            fe_body: 0,
            node: 14,
        },
    ];
    let mut springs = Springs::default();
    for [a, b] in [[0u32, 1], [0, 2], [1, 3], [2, 3], [0, 3]] {
        let l = (0..3)
            .map(|i| (skin_vertices[a as usize][i] - skin_vertices[b as usize][i]).powi(2))
            .sum::<f64>()
            .sqrt();
        springs.push(SpringKind::Epidermal, [a, b], 1.2e3, 0.1, l);
    }
    springs.push(SpringKind::Connecting, [0, 5], 0.5e3, 0.1, 0.05);
    springs.push(SpringKind::Connecting, [1, 10], 0.5e3, 0.1, 0.05);
    springs.push(SpringKind::Connecting, [2, 4], 0.5e3, 0.1, 0.05);
    springs.push(SpringKind::Constraint, [6, 4], 2.0e3, 0.0, 0.004);
    // Crossed strands hold the FE body's other two pieces (each piece must be held): the tet
    // to the mandible, the wedge to the base.
    springs.push(SpringKind::Crossed, [5, 9], 6.0e3, 0.1, 0.2);
    springs.push(SpringKind::Crossed, [11, 4], 6.0e3, 0.1, 0.13);
    let tie = (0..3)
        .map(|i| (fe.nodes[1][i] - fe.nodes[14][i]).powi(2))
        .sum::<f64>()
        .sqrt();
    springs.push(SpringKind::Tie, [12, 13], 3.0e4, 0.1 * tie, tie);
    anchors.shrink_to_fit();
    let skin = Skin {
        vertex_masses: vec![0.001, 0.001, 0.001, 0.0],
        vertices: skin_vertices,
        triangles: vec![[0, 1, 3], [0, 3, 2]],
        springs: (0..8).collect(),
        bindings: vec![
            SkinBinding {
                kind: BindingKind::Fe,
                anchor: 5,
            },
            SkinBinding {
                kind: BindingKind::Fe,
                anchor: 10,
            },
            SkinBinding {
                kind: BindingKind::Rigid,
                anchor: 4,
            },
            SkinBinding {
                kind: BindingKind::Static,
                anchor: 8,
            },
        ],
    };
    let actuators = vec![Actuator {
        name: "anterior_digastric".into(),
        anchors: [9, 8],
        f_o: 40.0,
        l_o: 0.0351,
        l_max: 0.0451,
        gamma: 0.015,
        d_m: 0.0,
        tendon_ratio: 0.0,
    }];
    let scene = Scene {
        name: "flexion".into(),
        duration: 2.0,
        gravity: [0.0, 0.0, -9.8],
        roi_z: [1.3, 1.6],
        joint_tracks: vec![JointTrack {
            joint: 0,
            times: vec![0.0, 1.0, 2.0],
            values: vec![[0.0; 3], [0.4, 0.0, 0.0], [0.0; 3]],
        }],
        activation_tracks: vec![ActivationTrack {
            actuator: 0,
            times: vec![0.0, 0.5],
            values: vec![0.0, 0.3],
        }],
    };
    let input = b"sample input";
    let sha = Sha256::digest(input);
    let hex: String = sha.iter().map(|b| format!("{b:02x}")).collect();
    Model {
        provenance: Provenance {
            tool: "nape-format sample".into(),
            tool_version: env!("CARGO_PKG_VERSION").into(),
            pipeline_sha256: String::new(),
            inputs: vec![InputFile {
                path: "sample-input.txt".into(),
                sha256: hex,
            }],
            attribution: String::new(),
        },
        // The base-skull joint takes the whole of any head motion.
        head_shares: vec![[1.0; 3], [0.0; 3]],
        bodies,
        joints,
        actuators,
        springs,
        fe_bodies: vec![fe],
        anchors,
        skin,
        scene: Some(scene),
    }
}
