//! Smoke tests of the `nape-bench` binary on the format's tiny sample model (seconds, not
//! minutes): the table has its columns and finite figures, the reference is cached and reused,
//! bad input fails naming the file and writes nothing. No figure is compared with a time.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nape-bench"))
        .args(args)
        .output()
        .expect("run nape-bench")
}

/// The sample model and a larger one (its FE body repeated, unattached), for the scaling table.
fn models(dir: &Path) -> (PathBuf, PathBuf) {
    let small = nape_format::sample::sample_model();
    let mut big = small.clone();
    for i in 0..6 {
        let mut fe = small.fe_bodies[0].clone();
        fe.name = format!("copy-{i}");
        big.fe_bodies.push(fe);
    }
    let (a, b) = (dir.join("small.nape"), dir.join("big.nape"));
    nape_format::write_file(&small, &a).unwrap();
    nape_format::write_file(&big, &b).unwrap();
    (a, b)
}

/// Every number in `v` (a JSON tree) is finite: serde_json writes NaN and infinities as
/// `null`, so the fields that must hold numbers are checked by name.
fn number(v: &serde_json::Value, key: &str) -> f64 {
    let x = v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` is not a number in {v}"));
    assert!(x.is_finite(), "{key} = {x}");
    x
}

#[test]
fn the_table_has_every_column_and_finite_figures_and_the_reference_is_reused() {
    let dir = tempfile::tempdir().unwrap();
    let (small, big) = models(dir.path());
    let out = dir.path().join("out");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let args = [
        "--model".to_string(),
        s(&small),
        "--out".into(),
        s(&out),
        "--seconds".into(),
        "0.1".into(),
        "--reference-substeps".into(),
        "2".into(),
        "--reference-newton".into(),
        "2".into(),
        "--scaling-model".into(),
        s(&small),
        "--scaling-model".into(),
        s(&big),
        "--scaling-steps".into(),
        "3".into(),
    ];
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = bench(&args);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let md = std::fs::read_to_string(out.join("bench.md")).unwrap();
    for column in [
        "| threads | Newton iterations | solves per step | steps/s (wall) | steps per CPU s",
        "CPU ms per step (all threads)",
        "RMS skin error (mm) | max skin error (mm) |",
        "| model | unknowns | constraint rows | elements | skin vertices | KKT entries | factor entries | CPU ms per step | wall ms per step |",
        "Load: read",
        "Peak resident memory",
        "Exponent k",
    ] {
        assert!(md.contains(column), "bench.md lacks `{column}`:\n{md}");
    }
    assert_eq!(String::from_utf8_lossy(&run.stdout).trim(), md.trim());

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("bench.json")).unwrap()).unwrap();
    assert_eq!(json["steps"], 6);
    let runs = json["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 6, "threads 1, 2 × Newton 0, 1, 2");
    for r in runs {
        assert!(number(r, "wall_seconds") > 0.0);
        number(r, "median_step_ms");
        assert!(number(r, "solves_per_step") >= 1.0);
        let e = &r["error"];
        assert!(number(e, "max_mm") >= number(e, "rms_mm"));
    }
    // One thread and two step alike (the threaded assembly is exact on this model).
    assert_eq!(runs[0]["error"], runs[3]["error"]);
    for p in json["scaling"]["points"].as_array().unwrap() {
        assert!(number(p, "wall_ms_per_step") > 0.0);
        assert!(p["unknowns"].as_u64().unwrap() > 0);
    }
    number(&json["scaling"], "exponent");
    number(&json["load"], "read_seconds");
    number(&json["load"], "world_seconds");
    assert_eq!(json["reference"]["source"]["kind"], "computed");
    assert!(out.join("reference.bin").is_file() && out.join("reference.bin.json").is_file());

    // Again with the cached reference: read, confirmed by its sidecar, same errors.
    let again = dir.path().join("again");
    let reference = s(&out.join("reference.bin"));
    let mut args2 = args.clone();
    args2[3] = again.to_str().unwrap();
    args2.extend(["--reference", &reference, "--threads", "1", "--newton", "0"]);
    let run = bench(&args2);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let json2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(again.join("bench.json")).unwrap()).unwrap();
    assert_eq!(json2["reference"]["source"]["kind"], "cached");
    assert_eq!(json2["reference"]["source"]["verified"], true);
    assert_eq!(json2["runs"][0]["error"], runs[0]["error"]);
}

#[test]
fn bad_input_names_the_file_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let missing = dir.path().join("missing.nape");
    let run = bench(&[
        "--model",
        missing.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(1));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("missing.nape"), "{err}");
    assert!(!out.join("bench.json").exists() && !out.join("bench.md").exists());

    // A reference the run cannot use is refused before anything is written, naming it.
    let (small, _) = models(dir.path());
    let refused = |reference: &Path, named: &str| {
        let run = bench(&[
            "--model",
            small.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--reference",
            reference.to_str().unwrap(),
            "--resolutions",
            "",
        ]);
        assert_eq!(run.status.code(), Some(1));
        assert!(String::from_utf8_lossy(&run.stderr).contains(named));
        assert!(!out.join("bench.json").exists());
    };
    // A reference of another model (wrong size).
    let reference = dir.path().join("wrong.bin");
    std::fs::write(&reference, [0u8; 100]).unwrap();
    refused(&reference, "wrong.bin");
    // A reference to compute into a missing directory.
    refused(
        &dir.path().join("no-such-dir").join("ref.bin"),
        "no-such-dir",
    );

    // Wrong usage exits with 2.
    let run = bench(&["--out", out.to_str().unwrap(), "--dt", "0"]);
    assert_eq!(run.status.code(), Some(2));
}
