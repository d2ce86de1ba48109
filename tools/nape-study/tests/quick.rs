//! `nape-study pipelines/studies/quick.toml --quick` end to end: the CSVs have the contract
//! columns, the reference rows have zero error, backward Euler's error falls as the step
//! shrinks, the stability grid has at least 40 cases per integrator and no silent failure,
//! and the plots and summary are written. A bad study file fails naming the file.
//!
//! The study runs the `nape` tool for the phantom pipeline: build the workspace first
//! (`cargo test --workspace --release` does).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Splits one CSV line (quoted fields may hold commas and doubled quotes).
fn split(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// A CSV file as rows of column → value.
fn read_csv(path: &Path) -> (Vec<String>, Vec<HashMap<String, String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = split(lines.next().unwrap());
    let rows = lines
        .map(|l| {
            let cells = split(l);
            assert_eq!(cells.len(), header.len(), "{}: {l}", path.display());
            header.iter().cloned().zip(cells).collect()
        })
        .collect();
    (header, rows)
}

fn f(row: &HashMap<String, String>, col: &str) -> f64 {
    row[col]
        .parse()
        .unwrap_or_else(|_| panic!("{col} = {:?} in {row:?}", row[col]))
}

#[test]
fn quick_study() {
    let out = tempfile::tempdir().unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_nape-study"))
        .arg(workspace_root().join("pipelines/studies/quick.toml"))
        .arg("--quick")
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        run.status.success(),
        "exit {:?}: {stderr}",
        run.status.code()
    );

    let (header, rows) = read_csv(&out.path().join("error_vs_runtime.csv"));
    for col in [
        "scene",
        "setting",
        "dt",
        "integrator",
        "newton_iters",
        "rms_skin_mm",
        "max_skin_mm",
        "wall_ms_per_sim_s",
        "rms_fe_mm",
        "rel_skin",
        "cpu_ms_per_sim_s",
        "pruned",
        "solver",
    ] {
        assert!(header.iter().any(|h| h == col), "error CSV lacks {col}");
    }
    let reference: Vec<_> = rows.iter().filter(|r| r["reference"] == "true").collect();
    assert_eq!(
        reference.len(),
        1,
        "one reference row for jaw-open (the mesh axis reuses it: base is the finest)"
    );
    assert!(f(reference[0], "rms_skin_mm") < 1e-9);
    assert!(f(reference[0], "max_fe_mm") < 1e-9);
    // Backward Euler, one linearized solve, direct: the error falls as dt shrinks.
    let be: Vec<(f64, f64)> = {
        let mut v: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| {
                r["reference"] == "false"
                    && r["mesh_axis"] == "false"
                    && r["integrator"] == "backward-euler"
                    && r["newton_iters"] == "0"
                    && r["solver"] == "direct"
            })
            .map(|r| (f(r, "dt"), f(r, "rms_skin_mm")))
            .collect();
        v.sort_by(|a, b| b.0.total_cmp(&a.0));
        v
    };
    assert_eq!(be.len(), 3, "{be:?}");
    for w in be.windows(2) {
        assert!(w[1].1 < w[0].1, "error does not fall with dt: {be:?}");
    }
    assert!(be[0].1 > 0.0);
    // Every failed setting is a row with its failure, not a crash.
    for r in &rows {
        assert!(
            r["failure"].is_empty() || r["rms_skin_mm"].is_empty(),
            "{r:?}"
        );
        assert!(f(r, "wall_ms_per_sim_s") > 0.0, "{r:?}");
    }

    tolerance_axis(&rows);
    mesh_axis(&rows);

    let (header, cases) = read_csv(&out.path().join("stability.csv"));
    for col in [
        "case",
        "integrator",
        "verdict",
        "max_energy_ratio",
        "nan",
        "min_scaled_jacobian",
        "worst_inverted",
        "max_joint_error_m",
        "error",
    ] {
        assert!(header.iter().any(|h| h == col), "stability CSV lacks {col}");
    }
    for integrator in ["backward-euler", "newmark", "bdf2"] {
        let n = cases
            .iter()
            .filter(|c| c["integrator"] == integrator)
            .count();
        assert!(n >= 40, "{integrator}: {n} cases");
    }
    for c in &cases {
        let v = c["verdict"].as_str();
        assert!(
            ["stable", "flagged-by-runtime"].contains(&v),
            "silent or unknown verdict: {c:?}"
        );
        assert_eq!(v == "flagged-by-runtime", !c["error"].is_empty(), "{c:?}");
    }
    assert!(
        cases
            .iter()
            .any(|c| c["case"] == "baseline" && c["verdict"] == "stable"),
        "the unmodified sample model is stable"
    );

    for name in ["pareto_jaw-open.png", "mesh_jaw-open.png"] {
        let png = std::fs::read(out.path().join(name)).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{name}");
    }
    let summary = std::fs::read_to_string(out.path().join("summary.md")).unwrap();
    assert!(summary.contains("## Stability") && summary.contains("Pareto"));
    assert!(summary.contains("## Mesh resolution (jaw-open)"));
}

fn by_setting<'a>(rows: &'a [HashMap<String, String>], label: &str) -> &'a HashMap<String, String> {
    rows.iter()
        .find(|r| r["setting"] == label)
        .unwrap_or_else(|| panic!("no row {label}"))
}

/// `--quick` sweeps Newton tolerances 1e-7 m (the runtime's) and 1 m: every update is below
/// 1 m, so that setting stops after its first solve and is the same run as one linearized
/// solve, to the last digit; at 1e-7 m Newton iterates (more solves than steps, another
/// result).
fn tolerance_axis(rows: &[HashMap<String, String>]) {
    let sweep: Vec<_> = rows.iter().filter(|r| r["mesh_axis"] == "false").collect();
    // reference + 2 integrators x 3 rates x (n0, n1 at 1e-7, n1 at 1): 19 rows.
    assert_eq!(
        sweep.len(),
        19,
        "{:?}",
        sweep.iter().map(|r| &r["setting"]).collect::<Vec<_>>()
    );
    for integrator in ["be", "nm"] {
        for rate in [30, 60, 120] {
            let n0 = by_setting(rows, &format!("{integrator}-{rate}hz-n0-direct-pruned"));
            let loose = by_setting(
                rows,
                &format!("{integrator}-{rate}hz-n1-tol1e0-direct-pruned"),
            );
            let tight = by_setting(rows, &format!("{integrator}-{rate}hz-n1-direct-pruned"));
            assert_eq!(loose["newton_tolerance"], "1");
            assert_eq!(tight["newton_tolerance"], "0.0000001");
            assert_eq!(
                n0["newton_tolerance"], "",
                "unused without Newton iterations"
            );
            assert_eq!(loose["solves"], loose["steps"], "{loose:?}");
            for col in ["rms_skin_mm", "max_skin_mm", "rms_fe_mm", "steps"] {
                assert_eq!(loose[col], n0[col], "{col}: {loose:?} against {n0:?}");
            }
            let steps: usize = tight["steps"].parse().unwrap();
            let solves: usize = tight["solves"].parse().unwrap();
            assert!(solves > steps, "Newton at 1e-7 m iterates: {tight:?}");
        }
    }
    // At 1e-7 m the Newton iteration changes the result. (Whether it lowers the error is the
    // model's business: on the tied phantom of 17 Dec 2026 it does not at every rate.)
    for rate in [30, 60, 120] {
        let loose = by_setting(rows, &format!("be-{rate}hz-n1-tol1e0-direct-pruned"));
        let tight = by_setting(rows, &format!("be-{rate}hz-n1-direct-pruned"));
        assert_ne!(tight["rms_skin_mm"], loose["rms_skin_mm"], "1/{rate} s");
        println!(
            "1/{rate} s: RMS skin {} mm at 1 m, {} mm at 1e-7 m",
            loose["rms_skin_mm"], tight["rms_skin_mm"]
        );
    }
}

/// `--quick` keeps the mesh variant `res1` (the phantom at resolution 1) beside `base`, at
/// 1/30 and 1/60 s: base is the finest, so its rows are the sweep's own default-family runs
/// against the same reference (equal errors); `res1` has fewer unknowns and another skin,
/// compared by closest point (every compared vertex interpolated).
fn mesh_axis(rows: &[HashMap<String, String>]) {
    let mesh: Vec<_> = rows.iter().filter(|r| r["mesh_axis"] == "true").collect();
    assert_eq!(mesh.len(), 4, "{mesh:?}");
    for rate in [30, 60] {
        let base = by_setting(rows, &format!("mesh-base-be-{rate}hz-n0-direct-pruned"));
        let sweep = by_setting(rows, &format!("be-{rate}hz-n0-direct-pruned"));
        for col in [
            "rms_skin_mm",
            "max_skin_mm",
            "unknowns",
            "elements",
            "skin_vertices_compared",
        ] {
            assert_eq!(base[col], sweep[col], "{col}");
        }
        assert_eq!(base["skin_interpolated"], "0");
        let res1 = by_setting(rows, &format!("mesh-res1-be-{rate}hz-n0-direct-pruned"));
        assert_eq!(res1["mesh"], "res1");
        assert_eq!(res1["default"], "false");
        assert!(res1["failure"].is_empty(), "{res1:?}");
        let n = f(res1, "skin_vertices_compared");
        assert!(n > 0.0 && f(res1, "skin_interpolated") == n, "{res1:?}");
        assert!(f(res1, "unknowns") < f(base, "unknowns"));
        assert!(f(res1, "factor_entries") > 0.0 && f(res1, "elements") > 0.0);
        let e = f(res1, "rms_skin_mm");
        assert!(e.is_finite() && e > 0.0 && e < 5.0, "{res1:?}");
    }
}

#[test]
fn unknown_field_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(workspace_root().join("pipelines/studies/quick.toml"))
        .unwrap()
        .replace("[stability]", "[stability]\nbogus = 1");
    let study = dir.path().join("bad.toml");
    std::fs::write(&study, text).unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_nape-study"))
        .arg(&study)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("bad.toml") && stderr.contains("bogus"),
        "{stderr}"
    );
    assert!(!dir.path().join("out").exists(), "nothing written");
}
