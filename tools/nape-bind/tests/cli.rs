//! `nape-bind constraints` and `nape-bind skin` as a user runs them: a small anatomy written to
//! disk (two bone cubes, a hexahedral muscle between them, a skin box around everything),
//! the outputs read back, and bad inputs that must fail cleanly.
#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use std::path::{Path, PathBuf};
use std::process::Command;

use nape_manifest::{AnatomyInfo, Manifest, MeshEntry, Role, Side};
use nape_mesh::{LengthUnit, Point, SurfaceMesh};
use nape_volume::{Cell, CellKind, VolumeMesh, VtuData, VtuEncoding, write_vtu};
use serde_json::Value;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nape-bind"))
}

fn cube(c: [f64; 3], h: [f64; 3], name: &str) -> SurfaceMesh {
    SurfaceMesh::cuboid(
        Point::new(c[0] - h[0], c[1] - h[1], c[2] - h[2]),
        Point::new(c[0] + h[0], c[1] + h[1], c[2] + h[2]),
        name,
    )
}

/// One hexahedral column along z from `z0` to `z1`, `n` cells, cross-section 10 × 10 mm.
fn column(z0: f64, z1: f64, n: usize) -> VolumeMesh {
    let mut nodes = Vec::new();
    for k in 0..=n {
        let z = z0 + (z1 - z0) * k as f64 / n as f64;
        for (x, y) in [
            (-0.005, 0.025),
            (0.005, 0.025),
            (0.005, 0.035),
            (-0.005, 0.035),
        ] {
            nodes.push(Point::new(x, y, z));
        }
    }
    let cells = (0..n as u32)
        .map(|k| {
            let b = 4 * k;
            let ids = [b, b + 1, b + 2, b + 3, b + 4, b + 5, b + 6, b + 7];
            Cell::new(CellKind::Hex8, &ids, 0, 0).unwrap()
        })
        .collect();
    VolumeMesh {
        nodes,
        cells,
        body_names: Vec::new(),
    }
}

/// Writes the anatomy: `clean/` (manifest + OBJs) and `volume/` (the muscle's VTU).
fn anatomy(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let clean = dir.join("clean");
    let volume = dir.join("volume");
    std::fs::create_dir_all(&clean).unwrap();
    std::fs::create_dir_all(&volume).unwrap();
    let parts = [
        (
            "hyoid",
            Role::Hyoid,
            cube([0.0, 0.03, 0.06], [0.01; 3], "hyoid"),
        ),
        (
            "thyroid",
            Role::Thyroid,
            cube([0.0, 0.03, -0.06], [0.01; 3], "thyroid"),
        ),
        (
            "thyrohyoid-left",
            Role::Thyrohyoid,
            cube([0.0, 0.03, 0.0], [0.005, 0.005, 0.05], "m"),
        ),
        (
            "skin",
            Role::Skin,
            SurfaceMesh::icosphere(Point::new(0.0, 0.03, 0.0), 0.04, 2, "skin"),
        ),
    ];
    let mut manifest = Manifest {
        anatomy: AnatomyInfo {
            name: "test".into(),
            ..AnatomyInfo::default()
        },
        mesh: Vec::new(),
    };
    for (name, role, mesh) in &parts {
        let file = format!("{name}.obj");
        nape_meshio::write_obj(&clean.join(&file), mesh).unwrap();
        manifest.mesh.push(MeshEntry {
            file: file.into(),
            role: *role,
            side: if *role == Role::Thyrohyoid {
                Side::Left
            } else {
                Side::None
            },
            units: LengthUnit::Metre,
            name: name.to_string(),
            group: None,
            part: None,
        });
    }
    let manifest_path = clean.join("manifest.toml");
    std::fs::write(&manifest_path, manifest.to_toml()).unwrap();
    let mesh = column(-0.0515, 0.0515, 10);
    let mut buf = Vec::new();
    write_vtu(
        &mut buf,
        &mesh,
        &VtuData::default(),
        VtuEncoding::RawAppended,
    )
    .unwrap();
    std::fs::write(volume.join("thyrohyoid-left.vtu"), buf).unwrap();
    (manifest_path, volume, clean.join("skin.obj"))
}

fn json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn constraints_tie_both_ends_and_write_file_vtu_and_report() {
    let dir = tempfile::tempdir().unwrap();
    let (manifest, volumes, _) = anatomy(dir.path());
    let out = dir.path().join("bind/constraints.json");
    let report = dir.path().join("bind/constraints-report.json");
    let st = bin()
        .args(["constraints", "-q", "--anatomy"])
        .arg(&manifest)
        .arg("--volumes")
        .arg(&volumes)
        .arg("--out")
        .arg(&out)
        .arg("--report")
        .arg(&report)
        .status()
        .unwrap();
    assert!(st.success());
    let file = json(&out);
    assert_eq!(file["stiffness_n_per_m"], 2.0e3);
    let cs = file["constraints"].as_array().unwrap();
    // The column's end layers (4 nodes each) dip 1.5 mm into the bones; nothing else is
    // within 2 mm.
    assert_eq!(cs.len(), 8, "{cs:?}");
    for c in cs {
        assert_eq!(c["muscle"], "thyrohyoid-left");
        let bone = c["bone"].as_str().unwrap();
        let node = c["node"].as_u64().unwrap();
        assert_eq!(bone, if node < 4 { "thyroid" } else { "hyoid" });
        assert!((c["distance_m"].as_f64().unwrap() - 0.0015).abs() < 1e-12);
        assert_eq!(c["local"].as_array().unwrap().len(), 3);
    }
    let r = json(&report);
    assert_eq!(r["missing_ends"].as_array().unwrap().len(), 0);
    assert!(r["max_anchor_surface_error_m"].as_f64().unwrap() < 1e-9);
    let (vtu_lines, _) = {
        let bytes = std::fs::read(out.with_extension("vtu")).unwrap();
        let text = String::from_utf8_lossy(&bytes).into_owned();
        (text.matches("NumberOfCells=\"8\"").count(), ())
    };
    assert_eq!(vtu_lines, 1);
}

#[test]
fn skin_binds_the_region_and_marks_the_rest_static() {
    let dir = tempfile::tempdir().unwrap();
    let (manifest, volumes, skin) = anatomy(dir.path());
    let out = dir.path().join("bind/skin.json");
    let report = dir.path().join("bind/skin-report.json");
    let st = bin()
        .args(["skin", "-q", "--skin"])
        .arg(&skin)
        .arg("--anatomy")
        .arg(&manifest)
        .arg("--volumes")
        .arg(&volumes)
        .arg("--out")
        .arg(&out)
        .arg("--report")
        .arg(&report)
        .args(["--region-z", "-15mm,15mm", "--require-all"])
        .status()
        .unwrap();
    assert!(st.success());
    let skin_mesh =
        nape_meshio::read_mesh(&skin, &nape_meshio::ReadOptions::new(LengthUnit::Metre)).unwrap();
    let file = json(&out);
    let vs = file["vertices"].as_array().unwrap();
    assert_eq!(
        vs.len(),
        skin_mesh.positions.len(),
        "one record per skin vertex"
    );
    let (mut fem, mut stat) = (0, 0);
    for (i, v) in vs.iter().enumerate() {
        assert_eq!(v["vertex"], i);
        let p = skin_mesh.positions[i];
        let kind = v["kind"].as_str().unwrap();
        if p.z.abs() > 0.015 {
            assert_eq!(
                kind, "static",
                "vertex {i} at z = {} is outside the region",
                p.z
            );
            stat += 1;
            continue;
        }
        // Around the equator the muscle column is the closest tissue.
        assert_eq!(
            (kind, v["body"].as_str().unwrap()),
            ("fem", "thyrohyoid-left")
        );
        assert_eq!(v["weights"].as_array().unwrap().len(), 8);
        assert!(v["element"].is_u64());
        fem += 1;
        let d = v["distance_m"].as_f64().unwrap();
        assert!(d > 0.02 && d < 0.04, "{d}");
    }
    assert!(fem > 0 && stat > 0);
    let r = json(&report);
    assert_eq!(r["counts"]["fem"], fem);
    assert_eq!(r["counts"]["rigid"], 0);
    assert_eq!(r["counts"]["static_vertices"], stat);
    assert_eq!(r["counts"]["unbound"], 0);
    assert!(
        r["max_anchor_surface_error_m"].as_f64().unwrap() < 5e-4,
        "FE anchors sit on their cells' faces, within the quads' bulge"
    );
    assert!(
        r["max_natural_outside"].as_f64().unwrap() < 1e-12,
        "every FE anchor inside its cell"
    );
    assert!(out.with_extension("vtu").is_file());
}

#[test]
fn bad_inputs_fail_naming_the_file_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (manifest, volumes, skin) = anatomy(dir.path());
    let out = dir.path().join("bind/skin.json");
    let run = |args: &[&std::ffi::OsStr]| {
        let o = bin().args(args).output().unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    // A missing volume mesh.
    std::fs::rename(
        volumes.join("thyrohyoid-left.vtu"),
        dir.path().join("moved.vtu"),
    )
    .unwrap();
    let (code, err) = run(&[
        "constraints".as_ref(),
        "--anatomy".as_ref(),
        manifest.as_os_str(),
        "--volumes".as_ref(),
        volumes.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("thyrohyoid-left.vtu") && err.contains("no volume mesh"),
        "{err}"
    );
    // A truncated volume mesh.
    let bytes = std::fs::read(dir.path().join("moved.vtu")).unwrap();
    std::fs::write(
        volumes.join("thyrohyoid-left.vtu"),
        &bytes[..bytes.len() / 2],
    )
    .unwrap();
    let (code, err) = run(&[
        "skin".as_ref(),
        "--skin".as_ref(),
        skin.as_os_str(),
        "--anatomy".as_ref(),
        manifest.as_os_str(),
        "--volumes".as_ref(),
        volumes.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(code, Some(1));
    assert!(err.contains("thyrohyoid-left.vtu"), "{err}");
    std::fs::write(volumes.join("thyrohyoid-left.vtu"), &bytes).unwrap();
    // A skin with a NaN coordinate, and one that is not UTF-8.
    let nan = dir.path().join("nan.obj");
    std::fs::write(&nan, "v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n").unwrap();
    let binary = dir.path().join("binary.obj");
    std::fs::write(&binary, b"v 0 0 \xff\xfe\n").unwrap();
    for bad in [&nan, &binary] {
        let (code, err) = run(&[
            "skin".as_ref(),
            "--skin".as_ref(),
            bad.as_os_str(),
            "--anatomy".as_ref(),
            manifest.as_os_str(),
            "--volumes".as_ref(),
            volumes.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert_eq!(code, Some(1), "{err}");
        assert!(
            err.contains(bad.file_name().unwrap().to_str().unwrap()),
            "{err}"
        );
    }
    // An attachment table with an unknown role.
    let table = dir.path().join("att.toml");
    std::fs::write(
        &table,
        "units = \"mm\"\ndistance = 2\nstiffness_n_per_m = 2e3\n[[muscle]]\nrole = \"biceps\"\nbodies = [\"C3\"]\n",
    )
    .unwrap();
    let (code, err) = run(&[
        "constraints".as_ref(),
        "--anatomy".as_ref(),
        manifest.as_os_str(),
        "--volumes".as_ref(),
        volumes.as_os_str(),
        "--attachments".as_ref(),
        table.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(code, Some(1));
    assert!(err.contains("att.toml"), "{err}");
    // Wrong usage is exit 2.
    assert_eq!(run(&["skin".as_ref()]).0, Some(2));
    assert!(
        !dir.path().join("bind").exists(),
        "no output may be written on failure"
    );
}
