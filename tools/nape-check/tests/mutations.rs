//! Mutation tests: the valid sample passes (exit 0); each invariant broken in turn in a file
//! makes the built `nape-check --json` exit with 1 and name that invariant in its report;
//! files that are not readable models exit with 2.

use std::path::Path;
use std::process::Command;

use nape_format::sample::sample_model;
use nape_format::{Anchor, Model, write_unvalidated};
use serde_json::Value;

/// Runs `nape-check --json` on `bytes` written to a temporary file: exit code and report.
fn run(bytes: &[u8]) -> (i32, Value) {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("model.nape");
    std::fs::write(&path, bytes).expect("writes");
    run_path(&path)
}

fn run_path(path: &Path) -> (i32, Value) {
    let out = Command::new(env!("CARGO_BIN_EXE_nape-check"))
        .arg(path)
        .arg("--json")
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    let json: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {:?}", out.stdout));
    (out.status.code().expect("exited"), json)
}

fn encode(m: &Model) -> Vec<u8> {
    write_unvalidated(m).expect("encodes")
}

/// The names of the invariants the report lists violations of.
fn named(json: &Value) -> Vec<String> {
    json["violations"]
        .as_array()
        .expect("violations")
        .iter()
        .map(|v| v["invariant"].as_str().expect("a name").to_string())
        .collect()
}

fn items(json: &Value, invariant: &str) -> Vec<String> {
    json["violations"]
        .as_array()
        .expect("violations")
        .iter()
        .filter(|v| v["invariant"] == invariant)
        .map(|v| {
            format!(
                "{}: {}",
                v["item"].as_str().unwrap_or(""),
                v["detail"].as_str().unwrap_or("")
            )
        })
        .collect()
}

#[test]
fn the_sample_passes() {
    let (code, json) = run(&encode(&sample_model()));
    assert_eq!(code, 0, "{json:#}");
    assert_eq!(json["ok"], true);
    assert_eq!(json["readable"], true);
    assert_eq!(json["violation_count"], 0);
    assert!(named(&json).is_empty());
    // Every invariant has a summary, the digest was checked.
    let summaries = json["invariants"].as_array().expect("summaries");
    assert_eq!(summaries.len(), nape_check::Invariant::ALL.len());
    let digest = summaries
        .iter()
        .find(|s| s["invariant"] == "digest")
        .expect("digest summary");
    assert_eq!(digest["checked"], 1);
}

fn with_weights(m: &mut Model, a: usize, w: [f64; 8]) {
    match &mut m.anchors[a] {
        Anchor::FeElement { weights, .. } => *weights = w,
        other => panic!("anchor {a} is {other:?}"),
    }
}

/// One mutation: its name, the change, the invariant it must break, and a text the item or
/// detail of that violation must contain.
type Case = (&'static str, fn(&mut Model), &'static str, &'static str);

const CASES: &[Case] = &[
    (
        "index out of range",
        |m| m.springs.anchors[0][1] = 99,
        "index_range",
        "spring 0",
    ),
    (
        "inverted element",
        |m| m.fe_bodies[0].connectivity.swap(15, 16), // the tet's nodes 1 and 2
        "element_volume",
        "element 2 (tet4)",
    ),
    (
        "inverted element corner",
        |m| m.fe_bodies[0].connectivity.swap(15, 16),
        "element_scaled_jacobian",
        "element 2 (tet4)",
    ),
    (
        "stored rest volume wrong",
        |m| m.fe_bodies[0].rest_volumes[0] *= 1.001,
        "rest_volume",
        "element 0 (hex8)",
    ),
    (
        "zero mass",
        |m| m.bodies[2].mass = 0.0,
        "mass",
        "body 2 \"mandible\"",
    ),
    (
        "zero FE node mass",
        |m| m.fe_bodies[0].node_masses[7] = 0.0,
        "mass",
        "node 7",
    ),
    (
        "non-SPD inertia",
        |m| m.bodies[1].inertia = [1e-3, -1e-3, 1e-3, 0.0, 0.0, 0.0],
        "inertia_spd",
        "body 1",
    ),
    (
        "inertia breaking the triangle inequality",
        |m| m.bodies[1].inertia = [1e-3, 1e-3, 2.5e-3, 0.0, 0.0, 0.0],
        "inertia_triangle",
        "body 1",
    ),
    (
        "zero rest length",
        |m| m.springs.rest_length[9] = 0.0,
        "spring_rest_length",
        "spring 9 (crossed)",
    ),
    (
        "a tie with a bone end",
        |m| m.springs.kind[9] = nape_format::SpringKind::Tie,
        "tie_ends",
        "spring 9 (tie)",
    ),
    (
        "infinite stiffness",
        |m| m.springs.k[4] = f64::INFINITY,
        "spring_stiffness",
        "spring 4 (epidermal)",
    ),
    (
        "negative damping",
        |m| m.springs.d[4] = -1.0,
        "spring_damping",
        "spring 4",
    ),
    (
        "actuator with l_o above l_max",
        |m| m.actuators[0].l_o = 0.05,
        "actuator_parameters",
        "actuator 0",
    ),
    (
        "anchor weights not summing to 1",
        |m| with_weights(m, 10, [0.1; 8]),
        "anchor_weights_sum",
        "anchor 10",
    ),
    (
        "anchor outside its element",
        |m| with_weights(m, 5, [-0.5, 0.5, 0.5, 0.5, 0.0, 0.0, 0.0, 0.0]),
        "anchor_inside_element",
        "anchor 5",
    ),
    (
        "anchor weights past the element's nodes",
        |m| with_weights(m, 5, [0.25, 0.25, 0.25, 0.2, 0.05, 0.0, 0.0, 0.0]),
        "anchor_unused_weights",
        "anchor 5",
    ),
    (
        "skin vertex without connecting spring",
        |m| m.skin.springs.retain(|&s| s != 5), // vertex 0's connecting spring
        "skin_connecting_spring",
        "skin vertex 0 (fe)",
    ),
    (
        "skin binding of the wrong kind",
        |m| m.skin.bindings[3].anchor = 6, // static vertex on an FE node
        "skin_binding",
        "skin vertex 3 (static)",
    ),
    (
        "pivot far from a body",
        |m| {
            // 3 cm along the base's x axis on both frames: off the base, still coinciding.
            m.joints[0].parent_frame.translation[0] += 0.03;
            let (s, c) = 0.5f64.sin_cos();
            m.joints[0].child_frame.translation[0] += 0.03 * c;
            m.joints[0].child_frame.translation[1] -= 0.03 * s;
        },
        "joint_pivot_surface",
        "parent body 0 \"base\"",
    ),
    (
        "joint frames apart",
        |m| m.joints[1].child_frame.translation[1] += 0.001,
        "joint_frames_coincide",
        "joint 1",
    ),
    (
        "rest pose outside the limits",
        |m| m.joints[1].limits[0] = [0.1, 0.5],
        "joint_rest_pose",
        "joint 1",
    ),
    (
        "constraint anchor far from its bone",
        |m| {
            if let Anchor::Rigid { point, .. } = &mut m.anchors[4] {
                point[0] += 0.01; // off the base's slanted face
            }
        },
        "constraint_anchor_surface",
        "spring 8 (constraint)",
    ),
    (
        "NaN in a field",
        |m| m.fe_bodies[0].nodes[2][0] = f64::NAN,
        "finite",
        "node 2",
    ),
    (
        "non-unit quaternion",
        |m| m.bodies[2].rest_pose.rotation = [1.0, 0.5, 0.0, 0.0],
        "unit_norm",
        "body 2",
    ),
    (
        "parent and child the same",
        |m| m.joints[1].child = 1,
        "joint_bodies",
        "joint 1",
    ),
    (
        "empty name",
        |m| m.fe_bodies[0].name = String::new(),
        "names",
        "fe_body 0",
    ),
    (
        "Poisson ratio of 0.5",
        |m| m.fe_bodies[0].material.poisson_ratio = 0.5,
        "material",
        "fe_body 0",
    ),
    (
        "activation above 1",
        |m| {
            if let Some(s) = &mut m.scene {
                s.activation_tracks[0].values[1] = 1.2;
            }
        },
        "scene",
        "activation track 0",
    ),
    (
        "skin springs out of order",
        |m| m.skin.springs.swap(0, 1),
        "skin_spring_order",
        "skin",
    ),
];

#[test]
fn each_broken_invariant_is_named_with_exit_code_1() {
    let mut failures = Vec::new();
    for &(what, change, invariant, item) in CASES {
        let mut m = sample_model();
        change(&mut m);
        let bytes = encode(&m);
        let (code, json) = run(&bytes);
        let names = named(&json);
        let found = items(&json, invariant);
        if code != 1
            || !names.iter().any(|n| n == invariant)
            || !found.iter().any(|t| t.contains(item))
        {
            failures.push(format!(
                "{what}: exit {code}, violations {names:?}, {invariant}: {found:#?}"
            ));
        }
        // The summary counts it too.
        let summary = json["invariants"]
            .as_array()
            .expect("summaries")
            .iter()
            .find(|s| s["invariant"] == invariant)
            .cloned()
            .unwrap_or(Value::Null);
        if !(summary["violations"].as_u64() >= Some(1) && summary["checked"].as_u64() >= Some(1)) {
            failures.push(format!("{what}: summary {summary}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn what_the_reader_refuses_is_still_named() {
    // These files are refused by nape_format::read (structural rules), yet nape-check reads
    // them and names the problem with exit code 1, not 2.
    for (change, invariant) in [
        (
            (|m| m.springs.anchors[0][1] = 99) as fn(&mut Model),
            "index_range",
        ),
        (|m| m.bodies[0].mass = f64::NAN, "finite"),
        (
            |m| m.bodies[2].rest_pose.rotation = [1.0, 0.5, 0.0, 0.0],
            "unit_norm",
        ),
    ] {
        let mut m = sample_model();
        change(&mut m);
        let bytes = encode(&m);
        assert!(nape_format::read(&bytes).is_err());
        let (code, json) = run(&bytes);
        assert_eq!(code, 1, "{json:#}");
        assert!(named(&json).iter().any(|n| n == invariant));
    }
}

#[test]
fn a_flipped_tensor_byte_is_a_digest_violation() {
    let mut bytes = encode(&sample_model());
    // The first tensor's first byte (the F64 tensors come first: the lowest mantissa byte of
    // actuators.d_m[0], a value that stays valid).
    let header_len = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    bytes[8 + header_len] ^= 0x01;
    let (code, json) = run(&bytes);
    assert_eq!(code, 1, "{json:#}");
    assert_eq!(named(&json), ["digest"]);
    assert!(items(&json, "digest")[0].contains("does not match"));
}

#[test]
fn unreadable_files_exit_with_2() {
    let good = encode(&sample_model());
    // A safetensors file that is not a nape model: valid header, no nape metadata.
    let mut other = Vec::new();
    let mut header = br#"{"x":{"dtype":"U8","shape":[1],"data_offsets":[0,1]}}"#.to_vec();
    while !header.len().is_multiple_of(8) {
        header.push(b' ');
    }
    other.extend_from_slice(&(header.len() as u64).to_le_bytes());
    other.extend_from_slice(&header);
    other.push(7);
    let mut huge_header = good.clone();
    huge_header[..8].copy_from_slice(&u64::MAX.to_le_bytes());
    let mut bad_json = good.clone();
    bad_json[8] = b'[';
    for (what, bytes) in [
        ("truncated", good[..good.len() / 2].to_vec()),
        ("truncated to the header length", good[..6].to_vec()),
        ("one byte short", good[..good.len() - 1].to_vec()),
        ("empty", Vec::new()),
        (
            "garbage",
            (0..4096u32)
                .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
                .collect(),
        ),
        ("text", b"this is not a model\n".to_vec()),
        ("other safetensors", other),
        ("header length past the end", huge_header),
        ("bad header JSON", bad_json),
    ] {
        let (code, json) = run(&bytes);
        assert_eq!(code, 2, "{what}: {json:#}");
        assert_eq!(json["readable"], false, "{what}");
        assert_eq!(json["ok"], false, "{what}");
        assert!(
            json["error"].as_str().is_some_and(|e| !e.is_empty()),
            "{what}"
        );
    }
}
