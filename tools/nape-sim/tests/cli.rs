//! The command-line contract of nape-sim, on nape-format's sample model (a tiny model with a
//! scene, an FE body, a skin patch with every binding kind and an actuator).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_nape-sim"))
}

fn sample(dir: &Path) -> PathBuf {
    let p = dir.join("sample.nape");
    nape_format::write_file(&nape_format::sample::sample_model(), &p).expect("write sample");
    p
}

fn run(args: &[&str]) -> Output {
    Command::new(bin())
        .args(args)
        .arg("--quiet")
        .output()
        .expect("run nape-sim")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn summary(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary is JSON")
}

/// Every message of an MCAP file, decoded by the mcap crate (which checks the structure).
fn mcap_messages(path: &Path) -> Vec<(String, String, Vec<u8>)> {
    let bytes = std::fs::read(path).expect("mcap");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary section")
        .expect("present");
    assert!(summary.stats.is_some(), "statistics record");
    mcap::MessageStream::new(&bytes)
        .expect("stream")
        .map(|m| {
            let m = m.expect("message");
            (
                m.channel.topic.clone(),
                m.channel.message_encoding.clone(),
                m.data.to_vec(),
            )
        })
        .collect()
}

#[test]
fn a_run_writes_every_output_with_the_contract_fields() {
    let dir = tempfile::tempdir().expect("tempdir");
    let model = sample(dir.path());
    let out = dir.path().join("run");
    let o = run(&[
        s(&model),
        "--out",
        s(&out),
        "--dt",
        "0.02",
        "--vtu-every",
        "20",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sm = summary(&out);
    assert_eq!(sm["steps"], 100, "2 s scene at 0.02 s");
    assert_eq!(sm["dt"], 0.02);
    assert!(sm["wall_s"].as_f64().expect("wall_s") > 0.0);
    assert!(sm["steps_per_s"].as_f64().expect("steps_per_s") > 0.0);
    assert_eq!(sm["failures"], serde_json::json!([]));
    let msj = sm["min_scaled_jacobian"]
        .as_f64()
        .expect("min_scaled_jacobian");
    assert!(msj > 0.0 && msj <= 1.0, "{msj}");
    let rest = sm["rest_min_scaled_jacobian"].as_f64().expect("rest");
    assert!(msj <= rest, "the run's minimum includes the rest state");
    assert!(
        sm["max_energy_j"]
            .as_f64()
            .expect("max_energy_j")
            .is_finite()
    );
    // frames 0, 20, ..., 100
    assert_eq!(sm["vtu_frames"], 6);
    let pvd = std::fs::read_to_string(out.join("frames.pvd")).expect("pvd");
    assert_eq!(pvd.matches("<DataSet").count(), 6);
    for step in [0, 20, 100] {
        assert!(out.join(format!("frames/frame_{step:06}.vtu")).exists());
    }
    let msgs = mcap_messages(&out.join("trajectory.mcap"));
    assert_eq!(
        msgs.len() as u64,
        sm["mcap_messages"].as_u64().expect("count")
    );
    let count = |t: &str| msgs.iter().filter(|m| m.0 == t).count();
    assert_eq!(count("/tf"), 101);
    assert_eq!(count("/skin"), 101);
    assert_eq!(count("/bones"), 1);
    for (topic, enc, data) in &msgs {
        if enc == "json" {
            let v: serde_json::Value = serde_json::from_slice(data).expect("JSON message");
            assert!(v.is_object(), "{topic}");
        } else {
            assert_eq!(enc, "nape.f64le");
            assert_eq!(data.len() % 8, 0, "{topic}");
        }
    }
    // the head moves in the sample's flexion: the skin must move
    assert!(sm["max_skin_displacement_m"].as_f64().expect("disp") > 1e-4);
    assert!(out.join("lbs.json").exists() && out.join("lbs.md").exists());
    // no temporary file is left behind
    for e in std::fs::read_dir(&out).expect("dir").flatten() {
        assert!(!e.file_name().to_string_lossy().ends_with(".partial"));
    }
}

#[test]
fn an_absurd_time_step_is_a_flagged_failure_with_a_valid_partial_recording() {
    let dir = tempfile::tempdir().expect("tempdir");
    let model = sample(dir.path());
    let out = dir.path().join("run");
    let o = run(&[
        s(&model),
        "--out",
        s(&out),
        "--dt",
        "0.5",
        "--integrator",
        "newmark",
        "--duration",
        "60",
    ]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("failed at step"), "{err}");
    let sm = summary(&out);
    let failures = sm["failures"].as_array().expect("failures");
    assert_eq!(failures.len(), 1);
    let f = &failures[0];
    assert!(f["step"].as_u64().expect("step") >= 1);
    assert!(f["time"].as_f64().expect("time") > 0.0);
    assert!(!f["cause"].as_str().expect("cause").is_empty());
    let steps = sm["steps"].as_u64().expect("steps");
    assert!(steps < 120, "stopped early");
    // an error fails the step (not counted); a flagged step (inverted elements) completed
    let failed = f["step"].as_u64().expect("step");
    assert!(
        failed == steps + 1 || failed == steps,
        "{failed} vs {steps}"
    );
    let msgs = mcap_messages(&out.join("trajectory.mcap"));
    assert_eq!(
        msgs.iter().filter(|m| m.0 == "/tf").count() as u64,
        steps + 1,
        "every completed step recorded"
    );
    let pvd = std::fs::read_to_string(out.join("frames.pvd")).expect("pvd");
    for line in pvd.lines().filter(|l| l.contains("<DataSet")) {
        let file = line
            .split("file=\"")
            .nth(1)
            .and_then(|r| r.split('"').next())
            .expect("file");
        assert!(out.join(file).exists(), "{file} listed but missing");
    }
}

#[test]
fn bad_inputs_exit_1_naming_the_file_and_write_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let missing = dir.path().join("missing.nape");
    let o = run(&[s(&missing), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.nape"));
    assert!(!out.exists());

    let garbage = dir.path().join("garbage.nape");
    std::fs::write(&garbage, b"not a model").expect("write");
    let o = run(&[s(&garbage), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("garbage.nape"));
    assert!(!out.exists());

    let model = sample(dir.path());
    let scene = dir.path().join("jaw.toml");
    std::fs::write(
        &scene,
        "[scene]\nname = \"jaw-open\"\nduration = \"two seconds\"\n",
    )
    .expect("write");
    let o = run(&[s(&model), "--scene", s(&scene), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("jaw.toml"));
    assert!(!out.exists());

    let o = run(&[s(&model), "--out", s(&out), "--dt=-1"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(!out.exists());

    let o = run(&[s(&model), "--out", s(&out), "--integrator", "euler"]);
    assert_eq!(o.status.code(), Some(2), "usage error");
}

#[test]
fn a_scene_file_is_compiled_against_the_model() {
    let dir = tempfile::tempdir().expect("tempdir");
    let model = sample(dir.path());
    let scene = dir.path().join("nod.toml");
    std::fs::write(
        &scene,
        "[scene]\nname = \"nod\"\nduration = \"0.2 s\"\n\n[[joint]]\nname = \"base-skull\"\ndof = \"x\"\nkeys = [{ time = \"0 s\", angle = \"0 deg\" }, { time = \"0.2 s\", angle = \"10 deg\" }]\n",
    )
    .expect("write");
    let out = dir.path().join("run");
    let o = run(&[
        s(&model),
        "--scene",
        s(&scene),
        "--out",
        s(&out),
        "--dt",
        "0.05",
        "--no-lbs",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sm = summary(&out);
    assert_eq!(
        sm["steps"], 4,
        "the scene file's 0.2 s, not the baked scene's 2 s"
    );
    assert_eq!(sm["scene"], "nod");
    assert!(
        sm["scene_source"]
            .as_str()
            .expect("source")
            .contains("nod.toml")
    );
    assert!(sm["max_skin_displacement_m"].as_f64().expect("disp") > 1e-4);
    assert!(sm["lbs"].is_null());
}

#[test]
fn a_runtime_error_names_the_failed_step_and_records_the_last_state_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    let model = sample(dir.path());
    let out = dir.path().join("run");
    // inversions tolerated: the huge step blows up (speed limit) on the first step
    let o = run(&[
        s(&model),
        "--out",
        s(&out),
        "--dt",
        "50",
        "--integrator",
        "newmark",
        "--duration",
        "600",
        "--max-inverted",
        "100000",
    ]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let sm = summary(&out);
    assert_eq!(sm["steps"], 0);
    let f = &sm["failures"][0];
    assert_eq!(
        f["step"], 1,
        "the step that failed, not counted as completed"
    );
    assert_eq!(f["time"], 50.0);
    // a runtime error (the speed limit, today), not the inversion flag
    let cause = f["cause"].as_str().expect("cause");
    assert!(!cause.is_empty() && !cause.contains("inverted"), "{f}");
    let msgs = mcap_messages(&out.join("trajectory.mcap"));
    assert_eq!(
        msgs.iter().filter(|m| m.0 == "/tf").count(),
        1,
        "the rest state, once"
    );
    assert_eq!(sm["vtu_frames"], 1);
}

/// Runs the sample model at dt = 0.02 s into `dir/name` with `extra` arguments; asserts that it
/// completed without a failure and returns its summary.
fn sample_run(dir: &Path, name: &str, extra: &[&str]) -> serde_json::Value {
    let model = sample(dir);
    let out = dir.join(name);
    let mut args = vec![s(&model), "--out", s(&out), "--dt", "0.02"];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sm = summary(&out);
    assert_eq!(sm["failures"], serde_json::json!([]), "{extra:?}");
    sm
}

#[test]
fn reduced_fe_pieces_run_with_fewer_unknowns_and_are_recorded_in_the_summary() {
    let dir = tempfile::tempdir().expect("tempdir");
    let dofs = |sm: &serde_json::Value| sm["counts"]["dofs"].as_u64().expect("dofs");
    let full = sample_run(dir.path(), "run-0", &["--reduced-modes", "0"]);
    let reduced = sample_run(dir.path(), "run-4", &["--reduced-modes", "4"]);
    assert_eq!(full["reduced_modes"], 0);
    assert_eq!(reduced["reduced_modes"], 4);
    assert!(
        dofs(&reduced) < dofs(&full),
        "unknowns full {} vs reduced {}",
        dofs(&full),
        dofs(&reduced)
    );
    // Only the sample's hex (8 nodes) reduced: fewer unknowns than full, more than all.
    let partly = sample_run(
        dir.path(),
        "run-partly",
        &["--reduced-modes", "4", "--reduced-min-nodes", "7"],
    );
    assert_eq!(partly["reduced_min_nodes"], 7);
    assert!(dofs(&reduced) < dofs(&partly) && dofs(&partly) < dofs(&full));
}

#[test]
fn bdf2_runs_and_is_recorded_in_the_summary() {
    // 0.2 s: the sample's gram-sized pieces on 800 N springs are far from resolved at 0.02 s,
    // and BDF2 trips the speed limit at step 21 where backward Euler keeps going
    // (docs/runtime.md, "Integrator choice").
    let dir = tempfile::tempdir().expect("tempdir");
    let sm = sample_run(
        dir.path(),
        "run",
        &["--integrator", "bdf2", "--duration", "0.2"],
    );
    assert_eq!(sm["integrator"], "bdf2");
    assert_eq!(sm["steps"], sm["steps_planned"]);
}
