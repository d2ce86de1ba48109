//! `nape-study --artifacts <OUT>`: the bakes of a `nape run` output directory instead of the
//! study's pipeline. A directory without the study scene's bake fails with exit 1 naming
//! the missing file and the scene, before anything is written. (The working case runs in
//! tests/tests/main_job.rs, as `nape run`'s study stage.)

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::Command;

#[test]
fn a_missing_scene_bake_is_named_and_nothing_is_written() {
    let artifacts = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let study_out = out.path().join("study");
    let run = Command::new(env!("CARGO_BIN_EXE_nape-study"))
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../pipelines/studies/quick.toml"))
        .arg("--quick")
        .arg("--artifacts")
        .arg(artifacts.path())
        .arg("--out")
        .arg(&study_out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    let missing = artifacts.path().join("sim/jaw-open/model.nape");
    assert!(
        stderr.contains(&missing.display().to_string()) && stderr.contains("scene jaw-open"),
        "{stderr}"
    );
    assert!(!study_out.exists(), "nothing is written");
}

#[test]
fn artifacts_and_anatomy_exclude_each_other() {
    let run = Command::new(env!("CARGO_BIN_EXE_nape-study"))
        .args(["x.toml", "--artifacts", "a", "--anatomy", "b", "--out", "o"])
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    assert!(!Path::new("o").exists());
}
