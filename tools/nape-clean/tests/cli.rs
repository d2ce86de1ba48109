//! The `nape-clean` command line: exit codes, error messages, atomic outputs, and the
//! must-reach checks on the real anatomy.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use nape_fixtures::{require_anatomy, workspace_root};
use serde_json::Value;

fn nape_clean(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nape-clean"))
        .args(args)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn report(out: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(out.join("report.json")).unwrap();
    serde_json::from_str::<Value>(&text)
        .unwrap()
        .as_array()
        .unwrap()
        .clone()
}

/// An icosphere-like closed mesh (octahedron subdivided) of the given radius, as OBJ text.
fn sphere_obj(radius: f64) -> String {
    let mut s = String::from("# test sphere\n");
    let n = 12;
    for i in 0..=n {
        let th = std::f64::consts::PI * i as f64 / n as f64;
        for j in 0..2 * n {
            let ph = std::f64::consts::PI * j as f64 / n as f64;
            s += &format!(
                "v {} {} {}\n",
                radius * th.sin() * ph.cos(),
                radius * th.sin() * ph.sin(),
                radius * th.cos()
            );
        }
    }
    let idx = |i: usize, j: usize| i * 2 * n + (j % (2 * n)) + 1;
    for i in 0..n {
        for j in 0..2 * n {
            let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
            s += &format!("f {a} {b} {c} {d}\n");
        }
    }
    s
}

fn files_in(dir: &Path) -> Vec<PathBuf> {
    match std::fs::read_dir(dir) {
        Ok(rd) => rd.map(|e| e.unwrap().path()).collect(),
        Err(_) => Vec::new(),
    }
}

#[test]
fn every_bad_input_fails_with_exit_1_naming_the_file_and_writes_nothing() {
    let corpus = workspace_root().join("tests/data/bad-inputs");
    let mut checked = 0;
    for path in files_in(&corpus) {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name == "README.md" || name.ends_with(".py") || name.ends_with(".bin") {
            continue;
        }
        let out = tempfile::tempdir().unwrap();
        let o = nape_clean(&[
            path.to_str().unwrap(),
            "--units",
            "mm",
            "--out",
            out.path().to_str().unwrap(),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(
            err.contains(&name),
            "{name}: message does not name the file: {err}"
        );
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert!(
            files_in(out.path()).is_empty(),
            "{name}: outputs were written"
        );
        checked += 1;
    }
    assert!(
        checked >= 40,
        "only {checked} bad inputs found in {}",
        corpus.display()
    );
}

#[test]
fn wrong_units_are_caught_with_a_suggestion() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("ball.obj");
    std::fs::write(&input, sphere_obj(60.0)).unwrap(); // a 120 mm ball
    let out = dir.path().join("out");
    let o = nape_clean(&[
        input.to_str().unwrap(),
        "--units",
        "m",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("ball.obj") && err.contains("check --units"),
        "{err}"
    );
    assert!(err.contains("mm"), "no unit suggested: {err}");
    assert!(!out.exists() || files_in(&out).is_empty());

    let o = nape_clean(&[
        input.to_str().unwrap(),
        "--units",
        "mm",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let r = report(&out);
    let volume = r[0]["volume_m3"].as_f64().unwrap();
    let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.06f64.powi(3);
    assert!(
        (volume - exact).abs() / exact < 0.05,
        "volume {volume} vs {exact}"
    );
}

#[test]
fn usage_errors_exit_with_2() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("ball.obj");
    std::fs::write(&input, sphere_obj(60.0)).unwrap();
    let out = dir.path().join("out");
    let (i, o) = (input.to_str().unwrap(), out.to_str().unwrap());
    for args in [
        vec![i, "--out", o],                                    // no --units
        vec![i, "--units", "furlong", "--out", o],              // unknown unit
        vec![i, "--units", "mm", "--out", o, "--keep", "most"], // bad --keep
        vec![i, "--units", "mm", "--out", o, "--weld", "3"],    // length without units
        vec![i, "--units", "mm", "--out", o, "--clip-box", "1,2,3"],
    ] {
        let res = nape_clean(&args);
        assert_eq!(res.status.code(), Some(2), "{args:?}: {}", stderr(&res));
    }
    assert!(!out.exists());
}

#[test]
fn one_bad_input_among_good_ones_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.obj");
    std::fs::write(&good, sphere_obj(30.0)).unwrap();
    let bad = workspace_root().join("tests/data/bad-inputs/nan-coordinate.obj");
    let out = dir.path().join("out");
    let o = nape_clean(&[
        good.to_str().unwrap(),
        bad.to_str().unwrap(),
        "--units",
        "mm",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("nan-coordinate.obj"));
    assert!(
        files_in(&out).is_empty(),
        "partial outputs: {:?}",
        files_in(&out)
    );
}

#[test]
fn clipping_a_ball_in_half_keeps_it_closed_with_half_the_volume() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("ball.obj");
    std::fs::write(&input, sphere_obj(50.0)).unwrap();
    let out = dir.path().join("out");
    let o = nape_clean(&[
        input.to_str().unwrap(),
        "--units",
        "mm",
        "--clip-plane",
        "0,0,0,0,0,1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let r = &report(&out)[0];
    assert_eq!(r["closed"], true);
    assert_eq!(r["manifold"], true);
    assert_eq!(r["oriented_outward"], true);
    let full = report_volume_of_sphere(&input, dir.path());
    let half = r["volume_m3"].as_f64().unwrap();
    assert!((half / full - 0.5).abs() < 1e-6, "half {half} of {full}");
}

#[test]
fn a_merged_part_outside_the_clip_region_is_left_out_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let low = dir.path().join("low.obj");
    let high = dir.path().join("high.obj");
    std::fs::write(&low, sphere_obj(50.0)).unwrap();
    // The same ball 200 mm higher: wholly outside the kept side `z <= 100 mm`.
    let lifted: String = sphere_obj(50.0)
        .lines()
        .map(|l| match l.strip_prefix("v ") {
            Some(rest) => {
                let v: Vec<f64> = rest.split(' ').map(|x| x.parse().unwrap()).collect();
                format!("v {} {} {}\n", v[0], v[1], v[2] + 200.0)
            }
            None => format!("{l}\n"),
        })
        .collect();
    std::fs::write(&high, lifted).unwrap();
    let out = dir.path().join("out");
    let run = |plane: &str, out: &Path| {
        nape_clean(&[
            low.to_str().unwrap(),
            high.to_str().unwrap(),
            "--units",
            "mm",
            "--merge",
            "body",
            "--clip-plane",
            plane,
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let o = run("0,0,100,0,0,1", &out);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let r = &report(&out)[0];
    assert_clean(r, "merged body");
    assert_eq!(r["components"], 1);
    let merge = r["changes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["operation"] == "merge")
        .unwrap();
    assert_eq!(merge["inputs_merged"], 1);
    let away = merge["inputs_clipped_away"].as_array().unwrap();
    assert_eq!(away.len(), 1);
    assert!(away[0].as_str().unwrap().ends_with("high.obj"));

    // When the region misses every part, the body is an error and nothing is written.
    let none = dir.path().join("none");
    let o = run("0,0,-1000,0,0,1", &none);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("clip"), "{}", stderr(&o));
    assert!(files_in(&none).is_empty());
}

fn report_volume_of_sphere(input: &Path, dir: &Path) -> f64 {
    let out = dir.join("full");
    let o = nape_clean(&[
        input.to_str().unwrap(),
        "--units",
        "mm",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0));
    report(&out)[0]["volume_m3"].as_f64().unwrap()
}

fn assert_clean(entry: &Value, what: &str) {
    for key in ["closed", "manifold", "oriented_outward"] {
        assert_eq!(entry[key], true, "{what}: {key} is {}", entry[key]);
    }
    assert!(
        entry["volume_m3"].as_f64().unwrap() > 0.0,
        "{what}: volume {}",
        entry["volume_m3"]
    );
}

#[test]
fn all_75_bodyparts3d_files_come_out_closed_manifold_outward_one_component() {
    let anatomy = require_anatomy!();
    let obj = anatomy.join("bodyparts3d/obj");
    let mut inputs: Vec<String> = files_in(&obj)
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "obj"))
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    inputs.sort();
    assert_eq!(inputs.len(), 75);
    let out = tempfile::tempdir().unwrap();
    let mut args: Vec<&str> = inputs.iter().map(String::as_str).collect();
    args.extend(["--units", "mm", "--out", out.path().to_str().unwrap(), "-q"]);
    let o = nape_clean(&args);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let r = report(out.path());
    assert_eq!(r.len(), 75);
    for entry in &r {
        let what = entry["input"].as_str().unwrap();
        assert_clean(entry, what);
        assert_eq!(entry["components"], 1, "{what}");
        assert!(entry["faces_out"].as_u64().unwrap() > 100, "{what}");
        // Metres, in the input's frame: BodyParts3D's neck sits around z = 1.3 .. 1.5 m.
        let zmax = entry["quality"]["bounds_max_m"][2].as_f64().unwrap();
        assert!((0.9..1.8).contains(&zmax), "{what}: z max {zmax} m");
    }
    // The outputs carry BodyParts3D's licence statement.
    let cleaned = std::fs::read_to_string(out.path().join("FJ1595.obj")).unwrap();
    assert!(
        cleaned.lines().take(10).any(|l| l.contains("BodyParts3D")),
        "no attribution"
    );
}

#[test]
fn skull_and_base_merge_into_one_body_each_and_the_skin_comes_out_closed() {
    let anatomy = require_anatomy!();
    let out = tempfile::tempdir().unwrap();
    let o = nape_clean(&[
        "--anatomy",
        anatomy.to_str().unwrap(),
        "--out",
        out.path().to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let r = report(out.path());
    let by_output = |name: &str| {
        r.iter()
            .find(|e| e["output"].as_str().unwrap().ends_with(name))
            .unwrap_or_else(|| panic!("no output {name}"))
    };
    let skull = by_output("skull.obj");
    assert_eq!(skull["input"].as_array().unwrap().len(), 21);
    assert_clean(skull, "skull");
    let base = by_output("base.obj");
    assert_eq!(base["input"].as_array().unwrap().len(), 24);
    assert_clean(base, "base");
    let skin = by_output("skin.obj");
    assert_clean(skin, "skin");
    assert_eq!(skin["components"], 1);
    // MakeHuman is in decimetres and about 1.67 m tall; the cleaned skin is in metres.
    let q = &skin["quality"];
    let height = q["bounds_max_m"][1].as_f64().unwrap() - q["bounds_min_m"][1].as_f64().unwrap();
    assert!((1.5..1.8).contains(&height), "skin height {height} m");
    // The manifest for the next stage lists one file per body, in metres.
    let manifest =
        nape_manifest::Manifest::load(&out.path().join("manifest.toml")).expect("manifest");
    assert_eq!(manifest.mesh.len(), r.len());
    assert!(
        manifest
            .mesh
            .iter()
            .all(|m| m.units == nape_mesh::LengthUnit::Metre)
    );
}
