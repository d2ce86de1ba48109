//! The nape-phantom command line: what it writes, and how it fails.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::{Command, Output};

use nape_manifest::Manifest;
use nape_mesh::LengthUnit;
use nape_mesh::topology::assess;
use nape_meshio::{ReadOptions, read_mesh};
use serde_json::Value;

fn phantom(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nape-phantom"))
        .args(args)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn writes_every_part_a_manifest_and_a_description() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ph");
    let o = phantom(&[
        "--out",
        out.to_str().unwrap(),
        "--resolution",
        "1",
        "--seed",
        "3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));

    let manifest = Manifest::load(&out.join("manifest.toml")).unwrap();
    let info: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("phantom.json")).unwrap()).unwrap();
    let parts = info["parts"].as_array().unwrap();
    assert_eq!(parts.len(), manifest.mesh.len());
    assert_eq!(info["seed"], 3);
    assert_eq!(info["resolution"], 1);
    // Every manifest file exists, reads back in metres as a closed outward solid, and has the
    // triangle count phantom.json claims.
    for (entry, part) in manifest.mesh.iter().zip(parts) {
        assert_eq!(entry.units, LengthUnit::Metre);
        assert_eq!(part["file"].as_str().unwrap(), entry.file.to_str().unwrap());
        let mesh = read_mesh(&out.join(&entry.file), &ReadOptions::new(entry.units)).unwrap();
        let q = assess(&mesh);
        assert!(q.is_watertight_solid(), "{}: {q:?}", entry.file.display());
        assert_eq!(
            mesh.face_count() as u64,
            part["triangles"].as_u64().unwrap()
        );
    }
    // Nothing but the parts, the manifest and the description.
    assert_eq!(files_in(&out).len(), manifest.mesh.len() + 2);
    // Every contract role is present.
    for role in [
        "skull",
        "mandible",
        "C1",
        "C7",
        "hyoid",
        "thyroid",
        "cricoid",
        "base",
        "sternocleidomastoid",
        "sternohyoid",
        "thyrohyoid",
        "trapezius",
        "skin",
    ] {
        assert!(
            manifest.mesh.iter().any(|m| m.role.name() == role),
            "no {role} in the manifest"
        );
    }
}

#[test]
fn dirty_output_is_dirty() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("dirty");
    let o = phantom(&[
        "--out",
        out.to_str().unwrap(),
        "--resolution",
        "1",
        "--dirty",
        "-q",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(o.stderr.is_empty(), "-q printed {}", stderr(&o));
    let manifest = Manifest::load(&out.join("manifest.toml")).unwrap();
    let broken = manifest
        .mesh
        .iter()
        .filter(|e| {
            let m = read_mesh(&out.join(&e.file), &ReadOptions::new(e.units)).unwrap();
            let q = assess(&m);
            !q.is_watertight_solid() || q.components != 1
        })
        .count();
    assert!(broken >= 4, "only {broken} dirty parts");
}

#[test]
fn bad_resolution_is_a_usage_error_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never");
    for bad in ["0", "17", "two"] {
        let o = phantom(&["--out", out.to_str().unwrap(), "--resolution", bad]);
        assert_eq!(o.status.code(), Some(2), "{bad}: {}", stderr(&o));
        assert!(stderr(&o).contains("resolution"), "{}", stderr(&o));
        assert!(!out.exists());
    }
}

#[test]
fn unwritable_output_is_an_error_naming_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("occupied");
    std::fs::write(&file, "not a directory").unwrap();
    let o = phantom(&["--out", file.to_str().unwrap(), "--resolution", "1"]);
    assert_eq!(o.status.code(), Some(1));
    let msg = stderr(&o);
    assert!(
        msg.contains("occupied") && !msg.contains("panicked"),
        "{msg}"
    );
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "not a directory");
}
