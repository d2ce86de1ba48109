//! Property tests: arbitrary small valid models round-trip exactly (model → bytes → model
//! equal, bytes → model → bytes identical), and corrupted or truncated files never panic.

use nape_format::sample::sample_model;
use nape_format::*;
use proptest::prelude::*;

/// A small deterministic generator (SplitMix64) driven by a proptest seed: the model's
/// index structure must be consistent, which is easier to build imperatively.
struct Gen(u64);

impl Gen {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn index(&mut self, n: usize) -> u32 {
        self.below(n) as u32
    }
    /// Any finite f64, from every bit pattern (subnormals, -0.0, huge values) to plain ones.
    fn f(&mut self) -> f64 {
        loop {
            let v = if self.next().is_multiple_of(2) {
                f64::from_bits(self.next())
            } else {
                (self.next() % 2001) as f64 / 1000.0 - 1.0
            };
            if v.is_finite() {
                return v;
            }
        }
    }
    fn v3(&mut self) -> [f64; 3] {
        [self.f(), self.f(), self.f()]
    }
    fn unit<const N: usize>(&mut self) -> [f64; N] {
        loop {
            let mut v = [0.0; N];
            for x in &mut v {
                *x = (self.next() % 2001) as f64 / 1000.0 - 1.0;
            }
            let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            if n > 0.1 {
                return v.map(|x| x / n);
            }
        }
    }
    fn pose(&mut self) -> Pose {
        Pose {
            translation: self.v3(),
            rotation: self.unit::<4>(),
        }
    }
    fn name(&mut self, prefix: &str, i: usize) -> String {
        // Unicode and JSON-special characters in names must survive the metadata.
        const ODD: [&str; 5] = ["", "\"", "\\", "é", "\u{1F9B4}"];
        format!("{prefix}{i}{}", ODD[self.below(ODD.len())])
    }
    fn hex(&mut self) -> String {
        (0..4).map(|_| format!("{:016x}", self.next())).collect()
    }
    fn sorted_times(&mut self, n: usize) -> Vec<f64> {
        let mut t = self.f().abs().min(1e6);
        (0..n)
            .map(|_| {
                let out = t;
                t += 0.001 + (self.next() % 1000) as f64 / 100.0;
                out
            })
            .collect()
    }
}

#[derive(Debug, Clone)]
struct Sizes {
    seed: u64,
    bodies: usize,
    joints: usize,
    fe_bodies: usize,
    skin_vertices: usize,
    springs: usize,
    actuators: usize,
    scene: bool,
}

fn sizes() -> impl Strategy<Value = Sizes> {
    (
        any::<u64>(),
        0usize..4,
        0usize..4,
        0usize..3,
        0usize..6,
        0usize..8,
        0usize..3,
        any::<bool>(),
    )
        .prop_map(
            |(seed, bodies, joints, fe_bodies, skin_vertices, springs, actuators, scene)| Sizes {
                seed,
                bodies,
                joints,
                fe_bodies,
                skin_vertices,
                springs,
                actuators,
                scene,
            },
        )
}

fn build(s: &Sizes) -> Model {
    let mut g = Gen(s.seed);
    let motions = [Motion::Static, Motion::Kinematic, Motion::Dynamic];
    let bodies: Vec<Body> = (0..s.bodies)
        .map(|i| {
            let nv = g.below(5);
            let surface_vertices: Vec<[f64; 3]> = (0..nv).map(|_| g.v3()).collect();
            let nt = if nv == 0 { 0 } else { g.below(4) };
            let surface_triangles = (0..nt)
                .map(|_| [g.index(nv), g.index(nv), g.index(nv)])
                .collect();
            Body {
                name: g.name("body", i),
                role: {
                    let r = g.below(3);
                    g.name("role", r)
                },
                motion: motions[g.below(3)],
                mass: g.f(),
                com: g.v3(),
                inertia: [g.f(), g.f(), g.f(), g.f(), g.f(), g.f()],
                rest_pose: g.pose(),
                surface_vertices,
                surface_triangles,
            }
        })
        .collect();
    let joints: Vec<Joint> = if s.bodies < 2 {
        Vec::new()
    } else {
        (0..s.joints)
            .map(|i| {
                let parent = g.index(s.bodies);
                let child = (parent + 1 + g.index(s.bodies - 1)) % s.bodies as u32;
                let ball = g.next().is_multiple_of(2);
                let mut limits = [[0.0; 2]; 3];
                for (d, row) in limits.iter_mut().enumerate() {
                    if ball || d == 0 {
                        let (a, b) = (g.f(), g.f());
                        *row = [a.min(b), a.max(b)];
                    }
                }
                Joint {
                    name: g.name("joint", i),
                    kind: if ball {
                        JointKind::Ball
                    } else {
                        JointKind::Revolute {
                            axis: g.unit::<3>(),
                        }
                    },
                    parent,
                    child,
                    parent_frame: g.pose(),
                    child_frame: g.pose(),
                    limits,
                }
            })
            .collect()
    };
    let kinds = [ElementKind::Tet4, ElementKind::Wedge6, ElementKind::Hex8];
    let fe_bodies: Vec<FeBody> = (0..s.fe_bodies)
        .map(|i| {
            let nn = 1 + g.below(10);
            let ne = g.below(4);
            let element_kinds: Vec<ElementKind> = (0..ne).map(|_| kinds[g.below(3)]).collect();
            let connectivity = element_kinds
                .iter()
                .flat_map(|k| (0..k.nodes()).map(|_| g.index(nn)).collect::<Vec<_>>())
                .collect();
            FeBody {
                name: g.name("fe", i),
                nodes: (0..nn).map(|_| g.v3()).collect(),
                node_masses: (0..nn).map(|_| g.f()).collect(),
                rest_volumes: (0..ne).map(|_| g.f()).collect(),
                element_kinds,
                connectivity,
                material: Material {
                    youngs_modulus: g.f(),
                    poisson_ratio: g.f(),
                    density: g.f(),
                    rayleigh_alpha: g.f(),
                    rayleigh_beta: g.f(),
                },
            }
        })
        .collect();

    // Anchors: a few of every kind that the model can support.
    let mut anchors = vec![Anchor::World { point: g.v3() }];
    for b in 0..s.bodies {
        anchors.push(Anchor::Rigid {
            body: b as u32,
            point: g.v3(),
        });
    }
    for (f, fe) in fe_bodies.iter().enumerate() {
        anchors.push(Anchor::FeNode {
            fe_body: f as u32,
            node: g.index(fe.nodes.len()),
        });
        if !fe.element_kinds.is_empty() {
            let e = g.below(fe.element_kinds.len());
            let mut weights = [0.0; MAX_ELEMENT_NODES];
            for w in weights.iter_mut().take(fe.element_kinds[e].nodes()) {
                *w = g.f();
            }
            anchors.push(Anchor::FeElement {
                fe_body: f as u32,
                element: e as u32,
                weights,
            });
        }
    }
    for v in 0..s.skin_vertices {
        anchors.push(Anchor::SkinVertex { vertex: v as u32 });
    }
    let rigid_or_world: Vec<u32> = anchors
        .iter()
        .enumerate()
        .filter(|(_, a)| matches!(a, Anchor::Rigid { .. } | Anchor::World { .. }))
        .map(|(i, _)| i as u32)
        .collect();
    let rigid: Vec<u32> = anchors
        .iter()
        .enumerate()
        .filter(|(_, a)| matches!(a, Anchor::Rigid { .. }))
        .map(|(i, _)| i as u32)
        .collect();
    let fe_anchors: Vec<u32> = anchors
        .iter()
        .enumerate()
        .filter(|(_, a)| matches!(a, Anchor::FeElement { .. } | Anchor::FeNode { .. }))
        .map(|(i, _)| i as u32)
        .collect();

    let spring_kinds = [
        SpringKind::Epidermal,
        SpringKind::Connecting,
        SpringKind::Constraint,
        SpringKind::Crossed,
        SpringKind::Tie,
    ];
    let mut springs = Springs::default();
    for _ in 0..s.springs {
        let a = [g.index(anchors.len()), g.index(anchors.len())];
        let kind = spring_kinds[g.below(spring_kinds.len())];
        let (k, d, l) = (g.f(), g.f(), g.f());
        springs.push(kind, a, k, d, l);
    }
    let actuators = (0..s.actuators)
        .map(|i| Actuator {
            name: g.name("act", i),
            anchors: [g.index(anchors.len()), g.index(anchors.len())],
            f_o: g.f(),
            l_o: g.f(),
            l_max: g.f(),
            gamma: g.f(),
            d_m: g.f(),
            tendon_ratio: g.f(),
        })
        .collect::<Vec<_>>();

    let nv = s.skin_vertices;
    let bindings = (0..nv)
        .map(|_| match g.below(3) {
            1 if !rigid.is_empty() => SkinBinding {
                kind: BindingKind::Rigid,
                anchor: rigid[g.below(rigid.len())],
            },
            2 if !fe_anchors.is_empty() => SkinBinding {
                kind: BindingKind::Fe,
                anchor: fe_anchors[g.below(fe_anchors.len())],
            },
            _ => SkinBinding {
                kind: BindingKind::Static,
                anchor: rigid_or_world[g.below(rigid_or_world.len())],
            },
        })
        .collect();
    let skin = Skin {
        vertices: (0..nv).map(|_| g.v3()).collect(),
        vertex_masses: (0..nv).map(|_| g.f()).collect(),
        triangles: if nv == 0 {
            Vec::new()
        } else {
            (0..g.below(4))
                .map(|_| [g.index(nv), g.index(nv), g.index(nv)])
                .collect()
        },
        springs: (0..springs.len() as u32)
            .filter(|_| g.next().is_multiple_of(2))
            .collect(),
        bindings,
    };

    let scene = s.scene.then(|| {
        let driven: Vec<u32> = (0..joints.len() as u32)
            .filter(|_| g.next().is_multiple_of(2))
            .collect();
        let joint_tracks = driven
            .into_iter()
            .map(|j| {
                let n = 1 + g.below(4);
                let dofs = joints[j as usize].kind.dofs();
                JointTrack {
                    joint: j,
                    times: g.sorted_times(n),
                    values: (0..n)
                        .map(|_| {
                            let mut v = [0.0; 3];
                            for x in v.iter_mut().take(dofs) {
                                *x = g.f();
                            }
                            v
                        })
                        .collect(),
                }
            })
            .collect();
        let active: Vec<u32> = (0..actuators.len() as u32)
            .filter(|_| g.next().is_multiple_of(2))
            .collect();
        let activation_tracks = active
            .into_iter()
            .map(|a| {
                let n = 1 + g.below(4);
                ActivationTrack {
                    actuator: a,
                    times: g.sorted_times(n),
                    values: (0..n).map(|_| g.f()).collect(),
                }
            })
            .collect();
        let (z0, z1) = (g.f(), g.f());
        Scene {
            name: g.name("scene", 0),
            duration: g.f(),
            gravity: g.v3(),
            roi_z: [z0.min(z1), z0.max(z1)],
            joint_tracks,
            activation_tracks,
        }
    });

    // Head shares, when present, spread each motion evenly over the joints.
    let head_shares = if joints.is_empty() || g.next().is_multiple_of(2) {
        Vec::new()
    } else {
        vec![[1.0 / joints.len() as f64; 3]; joints.len()]
    };
    Model {
        head_shares,
        provenance: Provenance {
            tool: g.name("tool", 0),
            tool_version: "0.1.0".into(),
            pipeline_sha256: if g.next().is_multiple_of(2) {
                g.hex()
            } else {
                String::new()
            },
            inputs: (0..g.below(3))
                .map(|i| InputFile {
                    path: g.name("input", i),
                    sha256: g.hex(),
                })
                .collect(),
            attribution: if g.next().is_multiple_of(2) {
                g.name("attribution", 0)
            } else {
                String::new()
            },
        },
        bodies,
        joints,
        actuators,
        springs,
        fe_bodies,
        anchors,
        skin,
        scene,
    }
}

/// Bitwise equality of every float, which `PartialEq` does not check (-0.0 == 0.0).
fn same_bits(a: &Model, b: &Model) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn valid_models_round_trip(s in sizes()) {
        let model = build(&s);
        prop_assert!(model.validate().is_ok(), "{:?}", model.validate());
        let bytes = write(&model).expect("a valid model writes");
        let back = read(&bytes).expect("what we write reads");
        prop_assert_eq!(&back, &model);
        prop_assert!(same_bits(&back, &model));
        let again = write(&back).expect("writes again");
        prop_assert_eq!(again, bytes);
    }

    #[test]
    fn flipped_bytes_never_panic(s in sizes(), flips in prop::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..8)) {
        let mut bytes = write(&build(&s)).expect("a valid model writes");
        for (at, x) in &flips {
            let i = at.index(bytes.len());
            bytes[i] ^= x;
        }
        // Any flip changes the content, so the digest (or an earlier check) must refuse it.
        prop_assert!(read(&bytes).is_err());
    }

    #[test]
    fn truncated_and_extended_files_never_panic(s in sizes(), cut in any::<prop::sample::Index>(), tail in prop::collection::vec(any::<u8>(), 1..16)) {
        let bytes = write(&build(&s)).expect("a valid model writes");
        let at = cut.index(bytes.len());
        prop_assert!(read(&bytes[..at]).is_err());
        let mut longer = bytes.clone();
        longer.extend_from_slice(&tail);
        prop_assert!(read(&longer).is_err());
    }

    #[test]
    fn header_bytes_flipped_in_the_sample_never_panic(at in 0usize..4096, x in 1u8..=255) {
        let mut bytes = write(&sample_model()).expect("the sample writes");
        let i = at % bytes.len();
        bytes[i] ^= x;
        prop_assert!(read(&bytes).is_err());
    }

    #[test]
    fn read_unchecked_never_panics_and_what_it_decodes_encodes_again(
        s in sizes(),
        flips in prop::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 0..8),
        cut in any::<Option<prop::sample::Index>>(),
    ) {
        let mut bytes = write(&build(&s)).expect("a valid model writes");
        for (at, x) in &flips {
            let i = at.index(bytes.len());
            bytes[i] ^= x;
        }
        if let Some(cut) = cut {
            bytes.truncate(cut.index(bytes.len()));
        }
        if let Ok((model, _, status)) = read_unchecked(&bytes) {
            if flips.is_empty() && cut.is_none() {
                prop_assert_eq!(status, DigestStatus::Match);
            }
            // Whatever decodes (NaN and all) encodes again and decodes to the same bits.
            let again = write_unvalidated(&model).expect("a decoded model encodes");
            let (back, _, status) = read_unchecked(&again).expect("what we encode decodes");
            prop_assert_eq!(status, DigestStatus::Match);
            prop_assert!(same_bits(&back, &model));
        }
    }
}
