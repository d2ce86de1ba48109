//! The command-line contract of nape-export on a trajectory of nape-format's sample model:
//! outputs and the size report, exit codes for bad input (1) and wrong usage (2), and no
//! output file left behind by a failure.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_nape-export"))
}

struct Run {
    dir: tempfile::TempDir,
    model: PathBuf,
    trajectory: PathBuf,
}

/// A 0.3 s nape-sim run of the sample model.
fn simulate() -> Run {
    let dir = tempfile::tempdir().expect("tempdir");
    let model = dir.path().join("sample.nape");
    nape_format::write_file(&nape_format::sample::sample_model(), &model).expect("model");
    let out = dir.path().join("sim");
    let s = nape_sim::run(&nape_sim::SimOptions {
        model: model.clone(),
        scene: None,
        out: out.clone(),
        dt: 1.0 / 60.0,
        integrator: nape_runtime::Integrator::BackwardEuler,
        vtu_every: 1000,
        mcap_every: 1,
        duration: Some(0.3),
        lbs: true,
        threads: 1,
        progress: false,
        max_inverted: 0,
        reduced_modes: 0,
        reduced_min_nodes: 0,
    })
    .expect("simulate");
    assert!(s.failures.is_empty());
    Run {
        dir,
        model,
        trajectory: out.join("trajectory.mcap"),
    }
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn export(run: &Run, traj: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(bin())
        .arg(traj)
        .args(["--model", s(&run.model), "--out", s(out)])
        .args(extra)
        .output()
        .expect("run nape-export")
}

/// Nothing but the inputs' own files in `dir` (no output, no temporary).
fn leftovers(dir: &Path, keep: &[&str]) -> Vec<String> {
    std::fs::read_dir(dir)
        .expect("dir")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| !keep.contains(&n.as_str()))
        .collect()
}

#[test]
fn a_glb_and_its_size_report() {
    let run = simulate();
    let out = run.dir.path().join("motion.glb");
    let report = run.dir.path().join("export.json");
    let o = export(
        &run,
        &run.trajectory,
        &out,
        &[
            "--layers",
            "skin,bones,muscles",
            "--fps",
            "20",
            "--report",
            s(&report),
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("7 frames at 20 fps"), "{stdout}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).expect("json");
    let bytes = std::fs::read(&out).expect("glb");
    assert_eq!(r["file_bytes"], bytes.len() as u64);
    assert_eq!(r["frames"], 7);
    assert_eq!(r["recorded_frames"], 19);
    for layer in ["skin", "skin_lbs", "bones", "muscles", "json", "animation"] {
        assert!(
            r["bytes"][layer].as_u64().is_some_and(|b| b > 0),
            "{layer}: {r}"
        );
    }
    assert!(r["bytes"].get("springs").is_none());
    let parts: u64 = r["bytes"]
        .as_object()
        .expect("bytes")
        .values()
        .filter_map(|v| v.as_u64())
        .sum();
    // GLB header and chunk headers (28 bytes) plus at most 3 bytes of JSON padding
    assert!(
        (28..=31).contains(&(bytes.len() as u64 - parts)),
        "{parts} of {}",
        bytes.len()
    );
    assert_eq!(r["vertices"]["skin"], 4);
    let g = gltf::Gltf::from_slice(&bytes).expect("a glTF the gltf crate accepts");
    assert_eq!(g.animations().count(), 1);
    assert_eq!(
        leftovers(
            run.dir.path(),
            &["sample.nape", "sim", "motion.glb", "export.json"]
        ),
        Vec::<String>::new()
    );
}

#[test]
fn unusable_inputs_exit_1_and_leave_nothing() {
    let run = simulate();
    let dir = run.dir.path();
    let bytes = std::fs::read(&run.trajectory).expect("mcap");
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).expect("write");
    let other = dir.join("other.nape");
    let mut m = nape_format::sample::sample_model();
    m.skin.vertices[1][0] += 0.002;
    nape_format::write_file(&m, &other).expect("another model");
    let out = dir.join("motion.glb");
    let missing = dir.join("missing.mcap");
    let cases: [(&Path, Vec<&str>, &str); 4] = [
        (&missing, vec![], "missing.mcap"),
        (&cut, vec![], "cut.mcap"),
        (&run.trajectory, vec!["--fps", "120"], "recorded at 60"),
        (&run.trajectory, vec!["--model", s(&other)], "not the one"),
    ];
    for (traj, extra, says) in cases {
        let mut o = Command::new(bin());
        o.arg(traj).args(["--out", s(&out)]);
        if !extra.contains(&"--model") {
            o.args(["--model", s(&run.model)]);
        }
        let o = o.args(&extra).output().expect("run");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains(says), "{says}: {err}");
        assert!(!out.exists(), "{says}: an output was left");
    }
    assert!(leftovers(dir, &["sample.nape", "sim", "cut.mcap", "other.nape"]).is_empty());
}

#[test]
fn wrong_usage_exits_2() {
    let run = simulate();
    let dir = run.dir.path();
    for (out, extra, says) in [
        ("motion.fbx", vec![], ".glb, .usda or .usdc"),
        (
            "motion.glb",
            vec!["--layers", "skin,hair"],
            "unknown layer \"hair\"",
        ),
        ("motion.glb", vec!["--fps", "0"], "positive"),
        ("motion.glb", vec!["--no-such-flag"], "no-such-flag"),
    ] {
        let o = export(&run, &run.trajectory, &dir.join(out), &extra);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{out} {extra:?}: {err}");
        assert!(err.contains(says), "{err}");
        assert!(!dir.join(out).exists());
    }
}

#[test]
fn usd_without_a_usable_python_says_what_is_missing() {
    let run = simulate();
    let out = run.dir.path().join("motion.usdc");
    let o = Command::new(bin())
        .arg(&run.trajectory)
        .args(["--model", s(&run.model), "--out", s(&out)])
        .env("NAPE_PYTHON", run.dir.path().join("no-python"))
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("usd-core") && err.contains("NAPE_PYTHON"),
        "{err}"
    );
    assert!(leftovers(run.dir.path(), &["sample.nape", "sim"]).is_empty());
}
