//! The `nape-volume` binary: reports, exit codes, errors on bad surfaces, atomic outputs.
#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use std::path::{Path, PathBuf};
use std::process::Command;

use nape_mesh::{Point, SurfaceMesh};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_nape-volume");

/// A closed, outward UV sphere (metres) centred at `c`.
fn sphere(r: f64, c: [f64; 3]) -> SurfaceMesh {
    let (rings, segs) = (10u32, 20u32);
    let mut pos = vec![Point::new(c[0], c[1], c[2] + r)];
    for i in 1..rings {
        let th = std::f64::consts::PI * f64::from(i) / f64::from(rings);
        for j in 0..segs {
            let ph = 2.0 * std::f64::consts::PI * f64::from(j) / f64::from(segs);
            pos.push(Point::new(
                c[0] + r * th.sin() * ph.cos(),
                c[1] + r * th.sin() * ph.sin(),
                c[2] + r * th.cos(),
            ));
        }
    }
    pos.push(Point::new(c[0], c[1], c[2] - r));
    let ring = |i: u32, j: u32| 1 + i * segs + (j % segs);
    let south = pos.len() as u32 - 1;
    let mut t = Vec::new();
    for j in 0..segs {
        t.push([0, ring(0, j), ring(0, j + 1)]);
        t.push([south, ring(rings - 2, j + 1), ring(rings - 2, j)]);
    }
    for i in 0..rings - 2 {
        for j in 0..segs {
            t.push([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)]);
            t.push([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]);
        }
    }
    SurfaceMesh::from_triangles(pos, t, "sphere")
}

fn save(dir: &Path, name: &str, m: &SurfaceMesh) -> PathBuf {
    let p = dir.join(name);
    nape_meshio::write_obj(&p, m).unwrap();
    p
}

fn run(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(BIN).args(args).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn tet_writes_vtu_msh_and_a_complete_report() {
    let dir = tempfile::tempdir().unwrap();
    let surface = save(dir.path(), "ball.obj", &sphere(0.02, [0.0, -0.1, 1.4]));
    let (vtu, msh, rep) = (
        dir.path().join("b.vtu"),
        dir.path().join("b.msh"),
        dir.path().join("b.json"),
    );
    let (code, stdout, stderr) = run(&[
        "tet",
        s(&surface),
        "--max-volume",
        "100mm3",
        "--radius-edge",
        "1.8",
        "--out",
        s(&vtu),
        "--out",
        s(&msh),
        "--report",
        s(&rep),
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("tetrahedra"), "{stdout}");
    let r: Value = serde_json::from_slice(&std::fs::read(&rep).unwrap()).unwrap();
    for key in [
        "elements",
        "nodes",
        "volume_m3",
        "min_scaled_jacobian",
        "min_volume_m3",
        "max_volume_m3",
        "max_radius_edge",
        "parameters",
        "histograms",
        "surface",
    ] {
        assert!(!r[key].is_null(), "report lacks {key}: {r}");
    }
    assert!((r["parameters"]["max_volume_m3"].as_f64().unwrap() - 1e-7).abs() < 1e-20);
    assert_eq!(r["parameters"]["radius_edge"].as_f64(), Some(1.8));
    let tets = r["elements"]["tetra"].as_u64().unwrap();
    assert!(tets > 100);
    assert_eq!(r["elements"]["total"].as_u64(), Some(tets));
    assert!(r["max_volume_m3"].as_f64().unwrap() <= 1e-7 * (1.0 + 1e-9));
    assert!(r["min_scaled_jacobian"].as_f64().unwrap() > 0.0);
    let surface_volume = r["surface"]["volume_m3"].as_f64().unwrap();
    let volume = r["volume_m3"].as_f64().unwrap();
    assert!((volume - surface_volume).abs() <= 1e-3 * surface_volume);
    assert!(
        std::fs::read_to_string(&msh)
            .unwrap()
            .starts_with("$MeshFormat\n4.1 0 8\n")
    );
    assert!(std::fs::read(&vtu).unwrap().starts_with(b"<?xml"));
}

#[test]
fn extrude_reports_hexes_wedges_and_its_statistics() {
    let dir = tempfile::tempdir().unwrap();
    let surface = save(dir.path(), "ball.obj", &sphere(0.02, [0.0, 0.0, 0.0]));
    let (vtu, rep) = (dir.path().join("e.vtu"), dir.path().join("e.json"));
    let (code, _, stderr) = run(&[
        "extrude",
        s(&surface),
        "--offset",
        "2.5mm",
        "--segments",
        "2",
        "--out",
        s(&vtu),
        "--report",
        s(&rep),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let r: Value = serde_json::from_slice(&std::fs::read(&rep).unwrap()).unwrap();
    assert!(r["elements"]["hexahedron"].as_u64().unwrap() > 100, "{r}");
    assert!(r["min_scaled_jacobian"].as_f64().unwrap() >= 0.1);
    assert_eq!(r["parameters"]["offset_m"].as_f64(), Some(2.5e-3));
    assert_eq!(r["parameters"]["segments"].as_u64(), Some(2));
    assert!(r["extrusion"]["quads"].as_u64().unwrap() > 0);
    assert!(r.get("max_radius_edge").is_none_or(Value::is_null));
}

/// Each bad surface gives exit code 1, a message naming the file and the problem, and no
/// output — for both commands.
#[test]
fn bad_surfaces_fail_with_exit_code_1_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let mut crossing = sphere(0.02, [0.0, 0.0, 0.0]);
    crossing.append(&sphere(0.02, [0.015, 0.0, 0.0]));
    let mut open = sphere(0.02, [0.0, 0.0, 0.0]);
    open.retain_faces(|f| f != 7);
    let mut inverted = sphere(0.02, [0.0, 0.0, 0.0]);
    for f in &mut inverted.faces {
        f.reverse();
    }
    let cases = [
        (
            save(dir.path(), "crossing.obj", &crossing),
            "intersects itself",
        ),
        (save(dir.path(), "open.obj", &open), "open"),
        (save(dir.path(), "inverted.obj", &inverted), "inverted"),
    ];
    for (surface, what) in &cases {
        for cmd in ["tet", "extrude"] {
            let out = dir.path().join(format!("{cmd}.vtu"));
            let rep = dir.path().join(format!("{cmd}.json"));
            let mut args = vec![cmd, s(surface), "--out", s(&out), "--report", s(&rep)];
            if cmd == "extrude" {
                args.extend(["--offset", "2mm"]);
            }
            let (code, _, stderr) = run(&args);
            if cmd == "extrude" && *what == "intersects itself" {
                // Extrusion tolerates crossings: it leaves out the faces involved.
                assert_eq!(code, 0, "{stderr}");
                std::fs::remove_file(&out).unwrap();
                std::fs::remove_file(&rep).unwrap();
                continue;
            }
            assert_eq!(code, 1, "{cmd} {}: {stderr}", surface.display());
            assert!(stderr.contains(what), "{cmd}: {stderr}");
            assert!(
                stderr.contains(s(surface)),
                "{cmd}: message must name the file: {stderr}"
            );
            assert!(
                !out.exists() && !rep.exists(),
                "{cmd} wrote output for a bad surface"
            );
        }
    }
}

#[test]
fn command_line_mistakes_exit_with_2() {
    let dir = tempfile::tempdir().unwrap();
    let surface = save(dir.path(), "ball.obj", &sphere(0.02, [0.0; 3]));
    let out = dir.path().join("x.vtu");
    for args in [
        vec!["extrude", s(&surface), "--offset", "2.5", "--out", s(&out)],
        vec![
            "tet",
            s(&surface),
            "--max-volume",
            "1000mm",
            "--out",
            s(&out),
        ],
        vec!["tet", s(&surface)],
        vec!["tet", s(&surface), "--out", "mesh.txt"],
        vec!["frobnicate"],
    ] {
        let (code, _, stderr) = run(&args);
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert!(!out.exists());
    }
    let (code, stdout, _) = run(&["--help"]);
    assert_eq!(code, 0);
    assert!(stdout.contains("extrude") && stdout.contains("tet"));
}

#[test]
fn a_missing_input_or_unwritable_output_fails_without_partial_files() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, stderr) = run(&["tet", "/nonexistent/ball.obj", "--out", "x.vtu"]);
    assert_eq!(code, 1);
    assert!(stderr.contains("/nonexistent/ball.obj"), "{stderr}");

    let surface = save(dir.path(), "ball.obj", &sphere(0.02, [0.0; 3]));
    let good = dir.path().join("good.vtu");
    let bad = dir.path().join("no/such/dir/bad.vtu");
    let (code, _, stderr) = run(&["tet", s(&surface), "--out", s(&good), "--out", s(&bad)]);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        !good.exists(),
        "the first output must not be written when another fails"
    );
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
}
