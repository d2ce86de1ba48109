//! The default clean profile on the real anatomy: every BodyParts3D file and the MakeHuman
//! skin must come out as one closed, 2-manifold, outward-oriented solid.
#![allow(clippy::unwrap_used)] // Tests fail loudly on purpose.

mod common;

use common::load_obj;
use nape_mesh::clean::{CleanProfile, OperationReport, clean, weld_vertices};
use nape_mesh::topology::{EdgeMap, assess, face_components};

struct ManifestRow {
    file: String,
    triangles: usize,
    closed_2manifold: bool,
    components: usize,
}

fn manifest(dir: &std::path::Path) -> Vec<ManifestRow> {
    let text = std::fs::read_to_string(dir.join("bodyparts3d/MANIFEST.tsv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split('\t').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (file, tris, closed, comps) = (
        col("file"),
        col("triangles"),
        col("closed_2manifold"),
        col("components"),
    );
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let c: Vec<&str> = l.split('\t').collect();
            ManifestRow {
                file: c[file].to_string(),
                triangles: c[tris].parse().unwrap(),
                closed_2manifold: c[closed] == "True",
                components: c[comps].parse().unwrap(),
            }
        })
        .collect()
}

#[test]
fn every_bodyparts3d_file_cleans_to_one_watertight_solid() {
    let dir = nape_fixtures::require_anatomy!();
    let rows = manifest(&dir);
    assert_eq!(rows.len(), 75);
    let profile = CleanProfile::default();
    let mut failures = Vec::new();
    for row in &rows {
        let raw = load_obj(&dir.join("bodyparts3d/obj").join(&row.file), 1e-3, None);
        assert_eq!(raw.face_count(), row.triangles, "{}", row.file);

        // The topology agrees with the manifest's independent measurement after welding
        // (which counts components through manifold edges only, so compare counts where
        // every edge is manifold).
        let mut welded = raw.clone();
        weld_vertices(&mut welded, 0.0);
        let q = assess(&welded);
        assert_eq!(
            q.closed && q.manifold,
            row.closed_2manifold,
            "{}: {q:?}",
            row.file
        );
        if row.closed_2manifold {
            let comps = face_components(&welded, &EdgeMap::new(&welded)).count;
            assert_eq!(
                comps, row.components,
                "{}: components after welding",
                row.file
            );
        }

        let (out, ops) = clean(&raw, &profile).unwrap_or_else(|e| panic!("{}: {e}", row.file));
        let q = assess(&out);
        let ok = q.closed
            && q.manifold
            && q.oriented_outward
            && q.volume_m3 > 0.0
            && q.components == 1
            && q.degenerate_faces == 0;
        if !ok {
            failures.push(format!(
                "{}: {}",
                row.file,
                serde_json::to_string(&q).unwrap()
            ));
            continue;
        }
        // Cleaning drops fragments and shells, never the body: the enclosed volume stays.
        let v_in = raw.signed_volume();
        assert!(
            (q.volume_m3 - v_in).abs() <= 0.01 * q.volume_m3,
            "{}: volume {} m³ after cleaning, {} m³ before",
            row.file,
            q.volume_m3,
            v_in
        );
        assert!(out.face_count() <= raw.face_count(), "{}", row.file);
        // Files with fragments report removing them.
        let before = ops.iter().find_map(|o| match o {
            OperationReport::DropInnerShells(r) => Some(r.components),
            _ => None,
        });
        if row.components > 1 {
            assert!(before.is_some_and(|c| c > 1), "{}: {ops:?}", row.file);
        }
    }
    assert!(
        failures.is_empty(),
        "not watertight after cleaning:\n{}",
        failures.join("\n")
    );
}

#[test]
fn the_descending_trapezius_loses_its_non_manifold_edges() {
    let dir = nape_fixtures::require_anatomy!();
    for file in ["FJ1521.obj", "FJ1521M.obj"] {
        let mut raw = load_obj(&dir.join("bodyparts3d/obj").join(file), 1e-3, None);
        let (out, _) = clean(&raw, &CleanProfile::default()).unwrap();
        weld_vertices(&mut raw, 0.0);
        assert_eq!(assess(&raw).non_manifold_edges, 4, "{file}");
        let q = assess(&out);
        assert_eq!(
            (q.non_manifold_edges, q.non_manifold_vertices),
            (0, 0),
            "{file}"
        );
        assert!(q.is_watertight_solid());
    }
}

#[test]
fn the_makehuman_body_comes_out_closed_and_stays_quads() {
    let dir = nape_fixtures::require_anatomy!();
    let raw = load_obj(&dir.join("makehuman/base.obj"), 0.1, Some("body"));
    assert_eq!(raw.face_count(), 13_378);
    assert!(!assess(&raw).closed, "texture seams split the vertices");
    let (out, _) = clean(&raw, &CleanProfile::default()).unwrap();
    let q = assess(&out);
    assert!(q.is_watertight_solid(), "{q:?}");
    assert_eq!(q.components, 1);
    assert_eq!((q.vertices, q.faces), (13_380, 13_378));
    assert!(out.faces.iter().all(|f| f.len() == 4));
    // About 1.67 m tall (y up).
    let height = q.bounds_max_m[1] - q.bounds_min_m[1];
    assert!((1.6..1.75).contains(&height), "{height}");
}
