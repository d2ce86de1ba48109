//! Unit tests: one per error kind, determinism, alignment, versioning, atomic writes.

use safetensors::Dtype;

use crate::codec::testing::{Parts, f64_bytes, join, split, u32_bytes};
use crate::sample::sample_model;
use crate::*;

fn sample_bytes() -> Vec<u8> {
    write(&sample_model()).expect("the sample is valid")
}

fn edit(f: impl FnOnce(&mut Parts)) -> Vec<u8> {
    let mut parts = split(&sample_bytes());
    f(&mut parts);
    join(&parts, None)
}

fn err(bytes: &[u8]) -> FormatError {
    match read(bytes) {
        Ok(_) => panic!("expected the file to be rejected"),
        Err(e) => e,
    }
}

#[test]
fn sample_round_trips_and_rejoins_identically() {
    let bytes = sample_bytes();
    let (model, manifest) = read_with_manifest(&bytes).expect("reads");
    assert_eq!(model, sample_model());
    assert_eq!(manifest.version, CURRENT_VERSION);
    assert_eq!(manifest.units, Units::si());
    assert_eq!(manifest.content_sha256.len(), 64);
    // The test helper's reassembly is faithful: no edit gives a file that reads the same.
    let rejoined = join(&split(&bytes), None);
    assert_eq!(read(&rejoined).expect("reads"), model);
}

#[test]
fn writing_is_deterministic() {
    let a = sample_bytes();
    let b = sample_bytes();
    assert_eq!(a, b);
    let again = write(&read(&a).expect("reads")).expect("writes");
    assert_eq!(a, again);
}

#[test]
fn every_tensor_is_aligned_to_its_element_size() {
    let bytes = sample_bytes();
    let (n, meta) = safetensors::SafeTensors::read_metadata(&bytes).expect("container");
    assert_eq!((8 + n) % 8, 0);
    let tensors = meta.tensors();
    assert!(tensors.len() > 40, "{} tensors", tensors.len());
    let mut sizes = std::collections::BTreeSet::new();
    for (name, info) in tensors {
        let size = info.dtype.bitsize() / 8;
        sizes.insert(size);
        let offset = 8 + n + info.data_offsets.0;
        assert_eq!(offset % size, 0, "{name} at {offset}, element size {size}");
    }
    assert_eq!(sizes.into_iter().collect::<Vec<_>>(), vec![1, 4, 8]);
}

#[test]
fn truncated_files_are_rejected() {
    let bytes = sample_bytes();
    assert!(matches!(
        err(&bytes[..5]),
        FormatError::Truncated { len: 5 }
    ));
    assert!(matches!(err(&[]), FormatError::Truncated { len: 0 }));
    // Cut inside the data: the container no longer adds up.
    let e = err(&bytes[..bytes.len() - 3]);
    assert!(matches!(e, FormatError::Container(_)), "{e}");
    // Cut inside the header.
    let e = err(&bytes[..100]);
    assert!(
        matches!(e, FormatError::HeaderPastEnd { file_len: 100, .. }),
        "{e}"
    );
}

#[test]
fn bad_header_lengths_are_rejected() {
    let mut bytes = sample_bytes();
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
    bytes[..8].copy_from_slice(&(1u64 << 40).to_le_bytes());
    let e = err(&bytes);
    assert!(
        matches!(e, FormatError::HeaderTooLarge { header_len, .. } if header_len == 1 << 40),
        "{e}"
    );
    bytes[..8].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(matches!(err(&bytes), FormatError::HeaderTooLarge { .. }));
    let len = bytes.len() as u64;
    bytes[..8].copy_from_slice(&len.to_le_bytes());
    assert!(matches!(err(&bytes), FormatError::HeaderPastEnd { .. }));
    bytes[..8].copy_from_slice(&(n + 1).to_le_bytes());
    assert!(
        matches!(err(&bytes), FormatError::HeaderMisaligned { header_len } if header_len == n + 1)
    );
    bytes[..8].copy_from_slice(&(n - 8).to_le_bytes());
    assert!(matches!(err(&bytes), FormatError::Container(_)));
}

#[test]
fn wrong_dtype_is_rejected() {
    let bytes = edit(|p| {
        let (_, shape, data) = p.tensors.remove("springs.k").expect("present");
        let as_u32: Vec<u8> = data
            .chunks(8)
            .flat_map(|c| [c[0], c[1], c[2], c[3]])
            .collect();
        p.tensors
            .insert("springs.k".into(), (Dtype::U32, shape, as_u32));
    });
    let e = err(&bytes);
    match &e {
        FormatError::WrongDtype {
            name,
            found,
            expected,
        } => {
            assert_eq!(name, "springs.k");
            assert_eq!(found, "U32");
            assert_eq!(expected, "F64");
        }
        other => panic!("{other}"),
    }
    assert!(e.to_string().contains("springs.k"));
}

#[test]
fn wrong_length_is_rejected() {
    let bytes = edit(|p| {
        let t = p.tensors.get_mut("bodies.mass").expect("present");
        t.1 = vec![4];
        t.2.extend_from_slice(&1.0f64.to_le_bytes());
    });
    match err(&bytes) {
        FormatError::WrongShape {
            name,
            found,
            expected,
        } => {
            assert_eq!(name, "bodies.mass");
            assert_eq!(found, vec![4]);
            assert_eq!(expected, vec![3]);
        }
        other => panic!("{other}"),
    }
    // Rows of the wrong width.
    let bytes = edit(|p| {
        let t = p.tensors.get_mut("skin.vertices").expect("present");
        t.1 = vec![3, 4];
    });
    assert!(matches!(err(&bytes), FormatError::WrongShape { name, .. } if name == "skin.vertices"));
    // Counts that disagree between tensors of one group.
    let bytes = edit(|p| {
        let t = p.tensors.get_mut("springs.k").expect("present");
        t.1 = vec![t.1[0] - 1];
        t.2.truncate(t.2.len() - 8);
    });
    assert!(matches!(err(&bytes), FormatError::WrongShape { name, .. } if name == "springs.k"));
}

#[test]
fn out_of_range_indices_are_rejected() {
    let bytes = edit(|p| {
        let t = p.tensors.get_mut("springs.anchors").expect("present");
        t.2[4..8].copy_from_slice(&999u32.to_le_bytes()); // spring 0, second end
    });
    match err(&bytes) {
        FormatError::IndexOutOfRange { field, index, len } => {
            assert_eq!(field, "springs.anchors[0][1]");
            assert_eq!(index, 999);
            assert_eq!(len, 14);
        }
        other => panic!("{other}"),
    }
    let bytes = edit(|p| {
        let t = p.tensors.get_mut("fe.connectivity").expect("present");
        t.2[0..4].copy_from_slice(&18u32.to_le_bytes());
    });
    assert!(
        matches!(err(&bytes), FormatError::IndexOutOfRange { field, index: 18, len: 18 } if field == "fe.connectivity[body 0][0]")
    );
    let bytes = edit(|p| {
        let t = p.tensors.get_mut("joints.bodies").expect("present");
        t.2[0..4].copy_from_slice(&3u32.to_le_bytes());
    });
    assert!(
        matches!(err(&bytes), FormatError::IndexOutOfRange { field, .. } if field == "joints.bodies[0][0]")
    );
    // An offset table running past its data.
    let bytes = edit(|p| {
        let t = p
            .tensors
            .get_mut("bodies.surface_vertex_offsets")
            .expect("present");
        t.2[4..8].copy_from_slice(&100u32.to_le_bytes());
    });
    assert!(
        matches!(err(&bytes), FormatError::Invalid { field, .. } if field.starts_with("bodies.surface_vertex_offsets"))
    );
}

#[test]
fn non_finite_values_are_rejected() {
    for (tensor, value, field) in [
        ("bodies.mass", f64::NAN, "bodies.mass[1]"),
        ("fe.nodes", f64::INFINITY, "fe.nodes[body 0][0]"),
        (
            "springs.rest_length",
            f64::NEG_INFINITY,
            "springs.rest_length[1]",
        ),
    ] {
        let bytes = edit(|p| {
            let t = p.tensors.get_mut(tensor).expect("present");
            t.2[8..16].copy_from_slice(&value.to_le_bytes());
        });
        match err(&bytes) {
            FormatError::NonFinite { field: f, .. } => {
                assert!(f.starts_with(field), "{f} for {field}")
            }
            other => panic!("{tensor}: {other}"),
        }
    }
}

#[test]
fn corrupted_content_fails_the_digest() {
    let mut bytes = sample_bytes();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    match err(&bytes) {
        FormatError::DigestMismatch { stored, computed } => {
            assert_ne!(stored, computed);
            assert_eq!(computed.len(), 64);
        }
        other => panic!("{other}"),
    }
    // A changed name in the metadata is covered too.
    let mut bytes = sample_bytes();
    let at = bytes
        .windows(8)
        .position(|w| w == b"mandible")
        .expect("the name is in the header");
    bytes[at] = b'M';
    assert!(matches!(err(&bytes), FormatError::DigestMismatch { .. }));
}

#[test]
fn versions_are_checked() {
    let newer_major = edit(|p| p.doc = p.doc.replace("\"major\":1", "\"major\":2"));
    let e = err(&newer_major);
    assert!(
        matches!(&e, FormatError::UnsupportedVersion { found, supported } if found == "2.2" && supported == "1.2")
    );
    let msg = e.to_string();
    assert!(msg.contains("2.2") && msg.contains("1.2"), "{msg}");
    let older_major = edit(|p| p.doc = p.doc.replace("\"major\":1", "\"major\":0"));
    assert!(matches!(
        err(&older_major),
        FormatError::UnsupportedVersion { .. }
    ));

    // A newer minor version reads, ignoring a tensor this reader does not know.
    let newer_minor = edit(|p| {
        p.doc = p.doc.replace("\"minor\":2", "\"minor\":3");
        p.tensors.insert(
            "zzz.future".into(),
            (Dtype::F64, vec![1], f64_bytes(&[1.0])),
        );
    });
    let (model, manifest) = read_with_manifest(&newer_minor).expect("newer minor reads");
    assert_eq!(model, sample_model());
    assert_eq!(manifest.version.to_string(), "1.3");
    // A 1.0 file has no head shares: it reads with none.
    let v1_0 = edit(|p| {
        p.doc = p.doc.replace("\"minor\":2", "\"minor\":0");
        p.tensors.remove("joints.head_share");
    });
    let (model, manifest) = read_with_manifest(&v1_0).expect("a 1.0 file reads");
    assert_eq!(manifest.version.to_string(), "1.0");
    assert!(model.head_shares.is_empty());
    assert_eq!(model.joints, sample_model().joints);
    // The same tensor in a file of this version is an error.
    let unknown = edit(|p| {
        p.tensors.insert(
            "zzz.future".into(),
            (Dtype::F64, vec![1], f64_bytes(&[1.0])),
        );
    });
    assert!(
        matches!(err(&unknown), FormatError::UnexpectedTensor { name, .. } if name == "zzz.future")
    );

    let other_format = edit(|p| p.doc = p.doc.replace("\"nape-model\"", "\"not-nape\""));
    assert!(
        matches!(err(&other_format), FormatError::WrongFormat { found } if found == "not-nape")
    );
    let bad_units = edit(|p| p.doc = p.doc.replace("\"length\":\"m\"", "\"length\":\"mm\""));
    assert!(
        matches!(err(&bad_units), FormatError::Invalid { field, .. } if field == "metadata.units")
    );
}

#[test]
fn metadata_problems_are_rejected() {
    let no_meta = edit(|p| p.doc = "{}".repeat(50));
    assert!(matches!(err(&no_meta), FormatError::Metadata(_)));
    // A plain safetensors file without our metadata.
    let plain =
        safetensors::serialize(Vec::<(&str, &safetensors::tensor::TensorView)>::new(), None)
            .expect("serializes");
    assert!(matches!(err(&plain), FormatError::Metadata(_)));
    // Names in the document that disagree with the tensors (four bodies named, three stored).
    let extra_body = edit(|p| {
        p.doc = p.doc.replace(
            "\"bodies\":[",
            "\"bodies\":[{\"name\":\"extra\",\"role\":\"x\"},",
        )
    });
    assert!(matches!(err(&extra_body), FormatError::WrongShape { .. }));
    let dup = edit(|p| p.doc = p.doc.replace("\"name\":\"skull\"", "\"name\":\"base\""));
    assert!(
        matches!(err(&dup), FormatError::Invalid { field, .. } if field == "metadata.bodies[1].name")
    );
}

#[test]
fn missing_tensors_are_named() {
    let bytes = edit(|p| {
        p.tensors.remove("anchors.weights");
    });
    assert!(
        matches!(err(&bytes), FormatError::MissingTensor { name } if name == "anchors.weights")
    );
}

#[test]
fn bad_tags_are_rejected() {
    for (tensor, field) in [
        ("springs.kind", "springs.kind[0]"),
        ("anchors.kind", "anchors.kind[0]"),
        ("bodies.motion", "bodies.motion[0]"),
        ("fe.element_kind", "fe.element_kind[0]"),
        ("skin.binding_kind", "skin.binding_kind[0]"),
        ("joints.kind", "joints.kind[0]"),
    ] {
        let bytes = edit(|p| p.tensors.get_mut(tensor).expect("present").2[0] = 77);
        match err(&bytes) {
            FormatError::BadTag { field: f, tag: 77 } => assert_eq!(f, field),
            other => panic!("{tensor}: {other}"),
        }
    }
}

#[test]
fn misaligned_tensors_are_rejected() {
    let mut parts = split(&sample_bytes());
    parts
        .tensors
        .insert("aaa.pad".into(), (Dtype::U8, vec![1], vec![0]));
    let mut order: Vec<String> = vec!["aaa.pad".into()];
    order.extend(parts.tensors.keys().filter(|n| *n != "aaa.pad").cloned());
    let bytes = join(&parts, Some(order));
    match err(&bytes) {
        FormatError::Misaligned {
            align,
            offset,
            name,
        } => {
            assert!(align == 4 || align == 8, "{name}: {align}");
            assert_ne!(offset % align, 0);
        }
        other => panic!("{other}"),
    }
}

#[test]
fn canonical_encoding_is_enforced() {
    // Padding entries must be zero so that one model has one encoding.
    let bytes = edit(|p| {
        let t = p.tensors.get_mut("anchors.point").expect("present");
        t.2[0..8].copy_from_slice(&1.0f64.to_le_bytes()); // anchor 0 is a skin vertex
    });
    assert!(
        matches!(err(&bytes), FormatError::Invalid { field, .. } if field == "anchors.point[0]")
    );
    let bytes = edit(|p| {
        let t = p.tensors.get_mut("joints.axis").expect("present");
        t.2[0..8].copy_from_slice(&1.0f64.to_le_bytes()); // joint 0 is a ball joint
    });
    assert!(matches!(err(&bytes), FormatError::Invalid { field, .. } if field == "joints.axis[0]"));
    // Connectivity offsets must match the element kinds.
    let bytes = edit(|p| {
        let t = p
            .tensors
            .get_mut("fe.connectivity_offsets")
            .expect("present");
        t.2 = u32_bytes(&[0, 7, 14, 18]);
    });
    assert!(
        matches!(err(&bytes), FormatError::Invalid { field, .. } if field == "fe.connectivity_offsets[1]")
    );
}

#[test]
fn validate_catches_in_memory_mistakes() {
    let good = sample_model();
    good.validate().expect("the sample is valid");

    let mut m = good.clone();
    m.bodies[1].rest_pose.rotation = [1.0, 0.1, 0.0, 0.0];
    assert!(
        matches!(m.validate(), Err(FormatError::Invalid { field, .. }) if field == "bodies.rest[1].rotation")
    );

    let mut m = good.clone();
    m.joints[0].child = 0;
    assert!(
        matches!(m.validate(), Err(FormatError::Invalid { field, .. }) if field == "joints.bodies[0]")
    );

    let mut m = good.clone();
    m.joints[0].limits[1] = [0.5, -0.5];
    assert!(m.validate().is_err());

    let mut m = good.clone();
    m.skin.bindings[2].anchor = 5; // a rigid binding on an FE anchor
    assert!(
        matches!(m.validate(), Err(FormatError::Invalid { field, .. }) if field == "skin.binding_anchor[2]")
    );

    let mut m = good.clone();
    m.springs.k.pop();
    assert!(
        matches!(m.validate(), Err(FormatError::Invalid { field, .. }) if field == "springs.k")
    );

    let mut m = good.clone();
    if let Anchor::FeElement { weights, .. } = &mut m.anchors[5] {
        weights[6] = 0.1; // the tet has four nodes
    }
    assert!(
        matches!(m.validate(), Err(FormatError::Invalid { field, .. }) if field == "anchors.weights[5][6]")
    );

    let mut m = good.clone();
    if let Some(scene) = &mut m.scene {
        scene.joint_tracks[0].times[2] = 1.0;
    }
    assert!(m.validate().is_err());

    let mut m = good.clone();
    m.provenance.inputs[0].sha256 = "ABC".into();
    assert!(m.validate().is_err());

    let mut m = good;
    m.fe_bodies[0].connectivity.push(0);
    assert!(
        matches!(m.validate(), Err(FormatError::Invalid { field, .. }) if field == "fe.connectivity[body 0]")
    );
    // The writer refuses what validate refuses.
    assert!(write(&m).is_err());
}

#[test]
fn files_are_written_atomically_and_read_back() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("model.nape");
    write_file(&sample_model(), &path).expect("writes");
    assert_eq!(read_file(&path).expect("reads"), sample_model());
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .expect("lists")
        .map(|e| e.expect("entry").file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("model.nape")]);
    // A failed write leaves the old file.
    let mut bad = sample_model();
    bad.bodies[0].mass = f64::NAN;
    assert!(write_file(&bad, &path).is_err());
    assert_eq!(read_file(&path).expect("reads"), sample_model());
    let missing = dir.path().join("missing.nape");
    assert!(matches!(read_file(&missing), Err(FormatError::Io { path, .. }) if path == missing));
}

#[test]
fn empty_model_round_trips() {
    let m = Model::default();
    let bytes = write(&m).expect("writes");
    assert_eq!(read(&bytes).expect("reads"), m);
}

#[test]
fn the_digest_check_can_be_skipped_but_not_validation() {
    let mut bytes = sample_bytes();
    let (n, meta) = safetensors::SafeTensors::read_metadata(&bytes).expect("container");
    let at = 8 + n + meta.info("bodies.mass").expect("present").data_offsets.0;
    bytes[at] ^= 1; // lowest mantissa bit of body 0's mass
    assert!(matches!(err(&bytes), FormatError::DigestMismatch { .. }));
    let fast = ReadOptions {
        verify_digest: false,
    };
    let (model, _) = read_with(&bytes, fast).expect("reads without the digest");
    assert_ne!(model.bodies[0].mass, sample_model().bodies[0].mass);
    assert!((model.bodies[0].mass - sample_model().bodies[0].mass).abs() < 1e-12);
    // Structural checks still run.
    bytes[at + 7] = 0x7f;
    bytes[at + 6] = 0xf8; // NaN
    assert!(
        matches!(read_with(&bytes, fast), Err(FormatError::NonFinite { field, .. }) if field == "bodies.mass[0]")
    );
}

#[test]
fn read_unchecked_reports_the_digest_and_skips_validation() {
    let bytes = sample_bytes();
    let (model, manifest, status) = read_unchecked(&bytes).expect("reads");
    assert_eq!(model, sample_model());
    assert_eq!(status, DigestStatus::Match);
    assert_eq!(manifest, read_with_manifest(&bytes).expect("reads").1);

    // A flipped data byte: read refuses the digest, read_unchecked reports it.
    // (The lowest bit of the first spring stiffness: a byte whose flip decodes.)
    let mut flipped = bytes.clone();
    let header = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    let json: serde_json::Value =
        serde_json::from_slice(&bytes[8..8 + header]).expect("the header is JSON");
    let k0 = json["springs.k"]["data_offsets"][0]
        .as_u64()
        .expect("springs.k has offsets") as usize;
    flipped[8 + header + k0] ^= 1;
    let (_, manifest, status) = read_unchecked(&flipped).expect("still decodes");
    match status {
        DigestStatus::Mismatch { stored, computed } => {
            assert_eq!(stored, manifest.content_sha256);
            assert_ne!(stored, computed);
        }
        DigestStatus::Match => panic!("the flip must change the digest"),
    }

    // What validate refuses (NaN, an index out of range) still decodes, with a good digest.
    let mut bad = sample_model();
    bad.bodies[1].mass = f64::NAN;
    bad.springs.anchors[0][1] = 999;
    assert!(write(&bad).is_err());
    let bytes = write_unvalidated(&bad).expect("encodes anyway");
    assert!(matches!(err(&bytes), FormatError::NonFinite { .. }));
    let (model, _, status) = read_unchecked(&bytes).expect("decodes");
    assert_eq!(status, DigestStatus::Match);
    assert!(model.bodies[1].mass.is_nan());
    assert_eq!(model.springs.anchors[0][1], 999);

    // Structural failures stay errors.
    assert!(matches!(
        read_unchecked(&bytes[..bytes.len() - 1]),
        Err(FormatError::Container(_))
    ));
    assert!(matches!(
        read_unchecked(b"garbage!garbage!"),
        Err(FormatError::HeaderTooLarge { .. } | FormatError::HeaderPastEnd { .. })
    ));
    let wrong_shape = edit(|p| {
        let t = p.tensors.get_mut("springs.k").expect("present");
        t.1 = vec![t.1[0] - 1];
        t.2.truncate(t.2.len() - 8);
    });
    assert!(matches!(
        read_unchecked(&wrong_shape),
        Err(FormatError::WrongShape { .. })
    ));
    // Groups whose arrays disagree in length cannot be encoded at all.
    let mut uneven = sample_model();
    uneven.springs.k.pop();
    assert!(write_unvalidated(&uneven).is_err());
}
