//! The main job end to end: `nape run pipelines/default.toml` generates the phantom with
//! real-data dirt, cleans it, and a second run with nothing changed skips every stage.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

use nape_fixtures::workspace_root;
use nape_tests::tool;
use serde_json::Value;

#[test]
fn default_pipeline_cleans_the_dirty_phantom_and_reruns_nothing() {
    let nape = tool("nape").unwrap();
    let out = tempfile::tempdir().unwrap();
    let pipeline = workspace_root().join("pipelines/default.toml");
    let run = || {
        Command::new(&nape)
            .arg("run")
            .arg(&pipeline)
            .arg("--out")
            .arg(out.path())
            .output()
            .unwrap()
    };
    let first = run();
    let log = String::from_utf8_lossy(&first.stdout).into_owned()
        + &String::from_utf8_lossy(&first.stderr);
    assert!(first.status.success(), "{log}");
    assert!(
        log.contains("anatomy: running") && log.contains("clean: running"),
        "{log}"
    );

    let report: Vec<Value> = serde_json::from_str(
        &std::fs::read_to_string(out.path().join("clean/report.json")).unwrap(),
    )
    .unwrap();
    let manifest = nape_manifest::Manifest::load(&out.path().join("anatomy/manifest.toml"))
        .expect("phantom manifest");
    let bodies = manifest.bodies().len();
    assert_eq!(report.len(), bodies, "one cleaned surface per body");
    let mut repaired = 0;
    for e in &report {
        let what = e["output"].as_str().unwrap();
        for key in ["closed", "manifold", "oriented_outward"] {
            assert_eq!(e[key], true, "{what}: {key}");
        }
        assert!(e["volume_m3"].as_f64().unwrap() > 0.0, "{what}");
        // One component per merged part (the skull is cranium + face, the base eight bones).
        let parts = e["input"].as_array().map_or(1, Vec::len);
        assert_eq!(e["components"], parts, "{what}: components");
        assert_eq!(e["self_intersections"], 0, "{what}: self-intersections");
        let changed = e["changes"].as_array().unwrap().iter().any(|c| {
            c.as_object()
                .unwrap()
                .iter()
                .any(|(k, v)| k != "operation" && k != "input" && v.as_u64().is_some_and(|n| n > 0))
        });
        repaired += usize::from(changed);
    }
    assert!(repaired > 0, "the dirty phantom needed no repair at all");

    let second = run();
    let log2 = String::from_utf8_lossy(&second.stdout).into_owned();
    assert!(second.status.success(), "{log2}");
    assert!(
        log2.contains("anatomy: up to date") && log2.contains("clean: up to date"),
        "{log2}"
    );
}

#[test]
fn dry_run_explains_and_runs_nothing() {
    let nape = tool("nape").unwrap();
    let out = tempfile::tempdir().unwrap();
    let o = Command::new(&nape)
        .arg("run")
        .arg(workspace_root().join("pipelines/default.toml"))
        .arg("--out")
        .arg(out.path())
        .arg("--dry-run")
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{log}");
    assert!(log.contains("would run (never run)"), "{log}");
    assert!(
        std::fs::read_dir(out.path()).unwrap().next().is_none(),
        "dry run wrote files"
    );
}
