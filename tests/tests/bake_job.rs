//! `nape-bake` on the default pipeline's artifacts: the same inputs give a byte-identical
//! model, wherever they lie; scene bakes are smaller than the full model and say why; bad or
//! stale inputs fail with the file named and nothing written (issue 5).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use nape_fixtures::workspace_root;
use nape_tests::tool;
use serde_json::Value;

/// The default pipeline's artifacts, made once for every test here.
fn artifacts() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let run = Command::new(tool("nape").unwrap())
            .arg("run")
            .arg(workspace_root().join("pipelines/default.toml"))
            .arg("--out")
            .arg(dir.path())
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        dir
    })
    .path()
}

fn bake(artifacts: &Path, scene: Option<&str>, out: &Path, report: Option<&Path>) -> Output {
    let mut c = Command::new(tool("nape-bake").unwrap());
    c.arg("--pipeline")
        .arg(workspace_root().join("pipelines/default.toml"))
        .arg("--artifacts")
        .arg(artifacts)
        .arg("--out")
        .arg(out);
    if let Some(s) = scene {
        c.arg("--scene")
            .arg(workspace_root().join("pipelines/scenes").join(s));
    }
    if let Some(r) = report {
        c.arg("--report").arg(r);
    }
    c.output().unwrap()
}

fn check(model: &Path) -> Value {
    let o = Command::new(tool("nape-check").unwrap())
        .arg(model)
        .arg("--json")
        .output()
        .unwrap();
    let report: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", report["violations"]);
    report
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

#[test]
fn baking_twice_gives_byte_identical_files_even_from_a_moved_copy() {
    let art = artifacts();
    let tmp = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        tmp.path().join("a.nape"),
        tmp.path().join("b.nape"),
        tmp.path().join("c.nape"),
    );
    for out in [&a, &b] {
        let o = bake(art, Some("flexion.toml"), out, None);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let moved = tmp.path().join("elsewhere");
    copy_dir(art, &moved);
    let o = bake(&moved, Some("flexion.toml"), &c, None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&a).unwrap();
    assert_eq!(bytes, std::fs::read(&b).unwrap());
    assert_eq!(bytes, std::fs::read(&c).unwrap());
    // The provenance names the inputs relative to the artifacts directory.
    let model = nape_format::read(&bytes).unwrap();
    let paths: Vec<&str> = model
        .provenance
        .inputs
        .iter()
        .map(|i| i.path.as_str())
        .collect();
    assert!(
        paths.contains(&"bind/skin.json") && paths.contains(&"flexion.toml"),
        "{paths:?}"
    );
    assert!(paths.iter().all(|p| !p.starts_with('/')), "{paths:?}");
}

#[test]
fn scene_bakes_are_smaller_than_the_full_model_and_report_what_went() {
    let art = artifacts();
    let tmp = tempfile::tempdir().unwrap();
    let bake_one = |scene: Option<&str>| -> (PathBuf, Value) {
        let name = scene.unwrap_or("full.toml").replace(".toml", "");
        let (out, report) = (
            tmp.path().join(format!("{name}.nape")),
            tmp.path().join(format!("{name}.json")),
        );
        let o = bake(art, scene, &out, Some(&report));
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        (out, r)
    };
    let (full, full_report) = bake_one(None);
    check(&full);
    assert!(full_report["prune"].is_null());
    // The extruded muscles come in pieces; the ones soft constraints do not hold at three
    // non-collinear nodes are left out and the skin over them re-bound (nape-check's
    // fe_piece_held passes above).
    let assembly = &full_report["assembly"];
    for piece in assembly["dropped_pieces"].as_array().unwrap() {
        assert!(
            piece["reason"]
                .as_str()
                .unwrap()
                .contains("fewer than three non-collinear nodes"),
            "{piece}"
        );
    }
    for fe in assembly["fe_bodies"].as_array().unwrap() {
        let pieces = fe["components"].as_array().unwrap();
        assert!(
            pieces
                .iter()
                .any(|c| c["constrained_nodes"].as_u64().unwrap() > 0),
            "{fe}"
        );
    }
    let size = |p: &Path| std::fs::metadata(p).unwrap().len();
    for scene in ["flexion.toml", "jaw-open.toml"] {
        let (model, report) = bake_one(Some(scene));
        check(&model);
        assert!(size(&model) < size(&full), "{scene}: not smaller");
        let prune = &report["prune"];
        let changes = prune["changes"].as_array().unwrap();
        assert!(!changes.is_empty(), "{scene}");
        assert!(
            changes
                .iter()
                .all(|c| !c["reason"].as_str().unwrap().is_empty()),
            "{scene}: every change has a reason"
        );
        assert_eq!(prune["before"], full_report["model"], "{scene}");
        assert_eq!(prune["after"], report["model"], "{scene}");
        let m = nape_format::read_file(&model).unwrap();
        assert!(m.scene.is_some());
    }
    // Flexion drives the cervical joints in flexion only: the other two angles are locked.
    let (_, flexion) = bake_one(Some("flexion.toml"));
    assert_eq!(
        flexion["model"]["locked_joint_dofs"], 16,
        "{}",
        flexion["model"]
    );
    // Jaw opening moves no cervical joint: the skull and C1-C7 merge into the ground, and what
    // only they hold (sternocleidomastoids, trapezius) goes, with fewer degrees of freedom.
    let (_, jaw) = bake_one(Some("jaw-open.toml"));
    let merged: Vec<&str> = jaw["prune"]["merged_into_ground"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    for b in ["skull", "C1", "C7", "base"] {
        assert!(merged.contains(&b), "{merged:?}");
    }
    assert_eq!(jaw["model"]["fe_bodies"], 4, "{}", jaw["model"]);
    assert!(
        jaw["model"]["dofs"].as_u64().unwrap() < full_report["model"]["dofs"].as_u64().unwrap() / 2
    );
}

#[test]
fn bad_and_stale_inputs_name_the_file_and_write_nothing() {
    let art = artifacts();
    let tmp = tempfile::tempdir().unwrap();
    let broken = tmp.path().join("art");
    copy_dir(art, &broken);
    let out = tmp.path().join("model.nape");
    let fails = |what: &str, needle: &str| {
        let o = bake(&broken, None, &out, None);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{what}: {err}");
        assert!(err.contains(needle), "{what}: {err}");
        assert!(!out.exists(), "{what}: wrote a model");
    };
    // Truncated JSON.
    let skin = broken.join("bind/skin.json");
    let good = std::fs::read(&skin).unwrap();
    std::fs::write(&skin, &good[..good.len() / 2]).unwrap();
    fails("truncated skin.json", "skin.json");
    // Not UTF-8.
    std::fs::write(&skin, [0xff, 0xfe, 0x00, 0x41]).unwrap();
    fails("binary skin.json", "skin.json");
    // A binding made from another skin (one vertex record short).
    let mut v: Value = serde_json::from_slice(&good).unwrap();
    v["vertices"].as_array_mut().unwrap().pop();
    std::fs::write(&skin, serde_json::to_vec(&v).unwrap()).unwrap();
    fails("stale skin.json", "vertex bindings for a skin of");
    std::fs::write(&skin, &good).unwrap();
    // A missing volume mesh.
    std::fs::remove_file(broken.join("volume/thyrohyoid-left.vtu")).unwrap();
    fails("missing VTU", "thyrohyoid-left.vtu");
    // Missing artifacts altogether.
    let o = bake(&tmp.path().join("nothing"), None, &out, None);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("manifest.toml"));
    // A bad parameter names the pipeline file and the field.
    let pipeline = tmp.path().join("p.toml");
    std::fs::write(
        &pipeline,
        "[pipeline]\nname = \"p\"\n[anatomy]\nphantom = {}\n[bake.muscle]\nyoungs_modulus = \"50\"\n",
    )
    .unwrap();
    let o = Command::new(tool("nape-bake").unwrap())
        .args([
            "--pipeline".as_ref(),
            pipeline.as_os_str(),
            "--artifacts".as_ref(),
        ])
        .arg(art)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("p.toml") && err.contains("bake.muscle.youngs_modulus"),
        "{err}"
    );
    // A scene naming a joint the model lacks.
    let scene = tmp.path().join("s.toml");
    std::fs::write(
        &scene,
        "[scene]\nname = \"s\"\nduration = \"1 s\"\n[[joint]]\nname = \"elbow\"\n\
         keys = [{ time = \"0 s\", angle = \"0 deg\" }]\n",
    )
    .unwrap();
    let o = Command::new(tool("nape-bake").unwrap())
        .arg("--pipeline")
        .arg(workspace_root().join("pipelines/default.toml"))
        .arg("--artifacts")
        .arg(art)
        .arg("--scene")
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("s.toml") && err.contains("elbow"), "{err}");
    assert!(!out.exists());
    // Usage.
    let o = Command::new(tool("nape-bake").unwrap()).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
}
