//! nape-volume on the real BodyParts3D muscles (millimetres), cleaned here with
//! `nape_mesh::clean::clean` (the same library nape-clean runs) and written to metres.
//!
//! Must reach (issue 3): both sternocleidomastoids, sternohyoids and thyrohyoids extrude
//! into valid meshes (every corner positive); the neck part of the descending trapezius
//! tetrahedralizes with 1000 mm³ / 2.0, its volume equals the surface's to 0.1 % and every
//! tet is within the max volume. The counts are printed next to the paper's. And
//! `nape-volume anatomy` meshes all eight muscle bodies of the cleaned anatomy.
#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use std::path::{Path, PathBuf};
use std::process::Command;

use nape_mesh::LengthUnit;
use nape_mesh::clean::{CleanProfile, ClipRegion, DecimateTarget, HalfSpace, clean};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_nape-volume");

/// Reads a BodyParts3D OBJ (mm), cleans it with `profile` and writes it as OBJ in metres.
fn cleaned(anatomy: &Path, file: &str, profile: &CleanProfile, out: &Path) -> PathBuf {
    let src = anatomy.join("bodyparts3d/obj").join(file);
    let raw = nape_meshio::read_mesh(&src, &nape_meshio::ReadOptions::new(LengthUnit::Millimetre))
        .unwrap_or_else(|e| panic!("{e}"));
    let (mesh, _) = clean(&raw, profile).unwrap_or_else(|e| panic!("{file}: {e}"));
    let path = out.join(file);
    nape_meshio::write_obj(&path, &mesh).unwrap();
    path
}

fn run(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(BIN).args(args).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn report(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

const STRAP_MUSCLES: [(&str, &str, usize); 6] = [
    ("FJ1573.obj", "left sternocleidomastoid", 91),
    ("FJ1595.obj", "right sternocleidomastoid", 91),
    ("FJ1574.obj", "left sternohyoid", 90),
    ("FJ1596.obj", "right sternohyoid", 90),
    ("FJ1577.obj", "left thyrohyoid", 152),
    ("FJ1599.obj", "right thyrohyoid", 152),
];

#[test]
fn strap_muscles_and_scm_extrude_into_valid_meshes() {
    let anatomy = nape_fixtures::require_anatomy!();
    let dir = tempfile::tempdir().unwrap();
    for (file, name, paper) in STRAP_MUSCLES {
        let surface = cleaned(&anatomy, file, &CleanProfile::default(), dir.path());
        let s = surface.to_str().unwrap();
        for (target, quads) in [
            (None, "pair"),
            (Some(paper), "pair"),
            (Some(paper), "split"),
        ] {
            let out = dir.path().join(format!("{file}.vtu"));
            let rep = dir.path().join(format!("{file}.json"));
            let mut args = vec![
                "extrude",
                s,
                "--offset",
                "2.5mm",
                "--quads",
                quads,
                "--out",
                out.to_str().unwrap(),
                "--report",
                rep.to_str().unwrap(),
            ];
            let t = target.map(|t| t.to_string());
            if let Some(t) = &t {
                args.extend(["--target-elements", t]);
            }
            let (code, stdout, stderr) = run(&args);
            assert_eq!(code, 0, "{name}: {stderr}");
            let r = report(&rep);
            let sj = r["min_scaled_jacobian"].as_f64().unwrap();
            let hex = r["elements"]["hexahedron"].as_u64().unwrap();
            let wedge = r["elements"]["wedge"].as_u64().unwrap();
            assert!(sj > 0.0, "{name}: {stdout}");
            assert!(hex > 0, "{name}: no hexahedra: {stdout}");
            assert_eq!(r["inverted_elements"].as_u64(), Some(0));
            println!(
                "{name:26} {quads:5} target {:>5}: {hex:5} hex {wedge:5} wedge (paper {paper} hex), surface {} tris, min SJ {sj:.3}, mesh {:.3} s, stats {}",
                t.as_deref().unwrap_or("-"),
                r["extrusion"]["surface_triangles"],
                r["timings_s"]["mesh"].as_f64().unwrap(),
                r["extrusion"],
            );
            if quads == "split" {
                assert_eq!(wedge, 0, "{name}: split mode makes only hexahedra");
            }
            if let Some(t) = target {
                let total = (hex + wedge) as usize;
                assert!(
                    total.abs_diff(t) * 4 <= t,
                    "{name}: {total} elements for target {t}"
                );
            }
        }
    }
}

/// The neck part of the descending trapezius: the part above z = 1380 mm (the top of the
/// seventh cervical vertebra is at 1392 mm, the shoulder line lower), decimated the way
/// nape-clean would before meshing.
fn trapezius_neck(anatomy: &Path, out: &Path, max_faces: Option<usize>) -> PathBuf {
    let profile = CleanProfile {
        clip: Some(ClipRegion::HalfSpaces(vec![HalfSpace {
            point_m: [0.0, 0.0, 1.38],
            normal: [0.0, 0.0, -1.0],
        }])),
        decimate: max_faces.map(|m| DecimateTarget {
            max_faces: Some(m),
            max_error_m: None,
            avoid_crossings: false,
        }),
        ..CleanProfile::default()
    };
    cleaned(anatomy, "FJ1521.obj", &profile, out)
}

#[test]
fn trapezius_neck_part_tetrahedralizes_with_the_paper_parameters() {
    let anatomy = nape_fixtures::require_anatomy!();
    let dir = tempfile::tempdir().unwrap();
    // Decimated to 2,300 triangles (the raw surface gives about 7,000 tets with -Y, twice
    // the paper's 3,497, and still carries three tiny self-intersections of the source data).
    let surface = trapezius_neck(&anatomy, dir.path(), Some(2300));
    let out = dir.path().join("trap.vtu");
    let rep = dir.path().join("trap.json");
    let (code, stdout, stderr) = run(&[
        "tet",
        surface.to_str().unwrap(),
        "--max-volume",
        "1000mm3",
        "--radius-edge",
        "2.0",
        "--out",
        out.to_str().unwrap(),
        "--report",
        rep.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let r = report(&rep);
    let err = r["volume_relative_error"].as_f64().unwrap();
    assert!(err < 1e-3, "volume off by {err}");
    assert!(r["max_volume_m3"].as_f64().unwrap() <= 1e-6 * (1.0 + 1e-9));
    assert!(r["min_scaled_jacobian"].as_f64().unwrap() > 0.0);
    assert!(r["max_radius_edge"].as_f64().unwrap() > 0.0);
    let tets = r["elements"]["tetra"].as_u64().unwrap();
    assert!(tets > 1000, "{tets} tets");
    println!(
        "trapezius neck: {tets} tets, {} nodes (paper 3,497 tets), surface {} tris, volume {:.1} cm³, max radius-edge {:.2}, mesh {:.3} s; {stdout}",
        r["nodes"],
        r["surface"]["triangles"],
        r["volume_m3"].as_f64().unwrap() * 1e6,
        r["max_radius_edge"].as_f64().unwrap(),
        r["timings_s"]["mesh"].as_f64().unwrap(),
    );
}

#[test]
fn the_undecimated_trapezius_is_refused_for_its_self_intersections() {
    // The source data folds over itself in three places (0.3 mm); TetGen would abort or
    // crash on it, so the tool refuses with exit code 1 and writes nothing.
    let anatomy = nape_fixtures::require_anatomy!();
    let dir = tempfile::tempdir().unwrap();
    let surface = trapezius_neck(&anatomy, dir.path(), None);
    let out = dir.path().join("trap.vtu");
    let (code, _, stderr) = run(&[
        "tet",
        surface.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("intersects itself"), "{stderr}");
    assert!(!out.exists());
}

/// `nape-volume anatomy` on the whole cleaned BodyParts3D anatomy, cleaned the way
/// `pipelines/bodyparts3d-neck.toml` does (nape-clean's library with
/// `pipelines/profiles/bodyparts3d.toml`: the trapezius clipped to its neck part and
/// decimated): all eight muscle bodies mesh with the paper's settings, each near the
/// paper's count.
#[test]
fn the_cleaned_anatomy_meshes_every_muscle_near_the_papers_counts() {
    let anatomy = nape_fixtures::require_anatomy!();
    let dir = tempfile::tempdir().unwrap();
    let profile = nape_fixtures::workspace_root().join("pipelines/profiles/bodyparts3d.toml");
    let req = nape_clean::AnatomyRequest {
        anatomy_dir: anatomy,
        profile: nape_clean::profile::ProfileFile::load(&profile).unwrap(),
        out_dir: dir.path().join("clean"),
        size_check: nape_clean::SizeCheck::Anatomical,
    };
    let outcome = nape_clean::prepare_anatomy(&req, &|| {}).unwrap();
    nape_clean::write_anatomy(&req, &outcome).unwrap();

    let out = dir.path().join("volume");
    let t = std::time::Instant::now();
    let (code, stdout, stderr) = run(&[
        "anatomy",
        "--anatomy",
        dir.path().join("clean/manifest.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let wall = t.elapsed().as_secs_f64();
    assert_eq!(code, 0, "{stderr}");
    println!("{stdout}nape-volume anatomy: {wall:.2} s wall");
    let summary = report(&out.join("report.json"));
    let bodies = summary["bodies"].as_array().unwrap();
    let names: Vec<&str> = bodies.iter().map(|b| b["body"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "sternocleidomastoid-left",
            "sternocleidomastoid-right",
            "sternohyoid-left",
            "sternohyoid-right",
            "thyrohyoid-left",
            "thyrohyoid-right",
            "trapezius-left",
            "trapezius-right",
        ]
    );
    assert!(
        summary["attribution"]
            .as_str()
            .unwrap()
            .contains("BodyParts3D")
    );
    // The paper meshes "the trapezius" into 3,497 tetrahedra; BodyParts3D has a left and a
    // right one, which pipelines/profiles/bodyparts3d.toml remeshes at 5 mm (about 1,760
    // each): their sum is compared with the paper's count.
    let mut trapezius = (0, 0);
    for b in bodies {
        let name = b["body"].as_str().unwrap();
        let paper = b["paper"]["elements"].as_i64().unwrap();
        let diff = b["difference_from_paper"].as_i64().unwrap();
        assert!(b["min_scaled_jacobian"].as_f64().unwrap() > 0.0, "{name}");
        if b["method"] == "tet" {
            trapezius.0 += b["elements"]["total"].as_i64().unwrap();
            trapezius.1 = paper;
        } else {
            // Hexahedra within 10 % of the paper's count.
            assert!(
                diff.abs() * 10 <= paper,
                "{name}: {} against the paper's {paper}",
                b["elements"]
            );
        }
        let rep = report(&out.join(format!("{name}.json")));
        assert_eq!(rep["inverted_elements"], 0, "{name}");
    }
    // Tetrahedra of both sides within 5 % of the paper's count.
    assert!(
        (trapezius.0 - trapezius.1).abs() * 20 <= trapezius.1,
        "trapezius, both sides: {} tetrahedra against the paper's {}",
        trapezius.0,
        trapezius.1
    );
    let manifest =
        nape_volume_tool::anatomy::VolumesManifest::load(&out.join("manifest.toml")).unwrap();
    assert_eq!(manifest.body.len(), 8);
}
