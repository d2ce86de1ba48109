//! `nape-study pipelines/studies/peers-quick.toml --quick` end to end: the phantom pipeline,
//! the trapezius in nape and in MuJoCo (`scripts/peers/mujoco_flex.py` with `.venv`'s Python,
//! which scripts/install-deps.sh fills from tests/python/requirements.txt), the cantilever.
//! Asserts that both engines completed runs with finite errors against nape's reference,
//! that a ratio nape / MuJoCo was computed, and that every cantilever setting was timed; no
//! timing is asserted (the machine is shared). A peers file with an unknown field fails
//! naming the file and the field.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn rows(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn quick_peers_study_compares_both_engines_and_times_the_beam() {
    let root = workspace_root();
    let out = tempfile::tempdir().unwrap();
    let status = Command::new(env!("CARGO_BIN_EXE_nape-study"))
        .arg(root.join("pipelines/studies/peers-quick.toml"))
        .arg("--quick")
        .arg("--out")
        .arg(out.path())
        .status()
        .unwrap();
    assert!(status.success(), "nape-study exited with {status}");

    let peers = rows(&out.path().join("peers.csv"));
    let col = |name: &str| peers[0].iter().position(|c| c == name).unwrap();
    let (engine, kind, stable, rms) = (
        col("engine"),
        col("kind"),
        col("stable"),
        col("rms_node_mm"),
    );
    let finite = |r: &Vec<String>| r[rms].parse::<f64>().is_ok_and(f64::is_finite);
    for e in ["nape", "mujoco"] {
        let done: Vec<_> = peers[1..]
            .iter()
            .filter(|r| r[engine] == e && r[kind] != "reference" && r[stable] == "true")
            .collect();
        assert!(!done.is_empty(), "no completed {e} run: {peers:?}");
        assert!(
            done.iter().all(|r| finite(r)),
            "{e}: an error is not finite: {done:?}"
        );
    }
    let reference: Vec<_> = peers[1..]
        .iter()
        .filter(|r| r[kind] == "reference")
        .collect();
    assert_eq!(reference.len(), 1);
    assert_eq!(reference[0][rms].parse::<f64>().unwrap(), 0.0);

    let summary = std::fs::read_to_string(out.path().join("peers.md")).unwrap();
    let line = summary
        .lines()
        .find(|l| l.starts_with("**Ratio at MuJoCo"))
        .expect("the headline ratio");
    let ratio: f64 = line
        .split("= ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no ratio in {line:?}"));
    assert!(ratio.is_finite() && ratio > 0.0, "{line}");

    let beam = rows(&out.path().join("cantilever.csv"));
    assert_eq!(beam.len(), 1 + 8, "{beam:?}");
    let wall = beam[0]
        .iter()
        .position(|c| c == "wall_ms_per_step")
        .unwrap();
    assert!(
        beam[1..]
            .iter()
            .all(|r| r[wall].parse::<f64>().unwrap() > 0.0)
    );
}

#[test]
fn an_unknown_field_in_a_peers_file_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(workspace_root().join("pipelines/studies/peers-quick.toml"))
        .unwrap()
        .replace("[peers]\n", "[peers]\nmuscel = \"x\"\n");
    let file = dir.path().join("bad.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.path().join("out");
    let output = Command::new(env!("CARGO_BIN_EXE_nape-study"))
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(1));
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(err.contains("bad.toml") && err.contains("muscel"), "{err}");
    assert!(!out.exists(), "output written for a bad study file");
}
