//! The readers on the real anatomy: every BodyParts3D part against its manifest, and the
//! MakeHuman skin.
#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use nape_mesh::LengthUnit;
use nape_meshio::{MeshError, ReadOptions, list_groups, read_mesh};

#[test]
fn every_bodyparts3d_part_matches_its_manifest() {
    let anatomy = nape_fixtures::require_anatomy!();
    let dir = anatomy.join("bodyparts3d");
    let manifest = std::fs::read_to_string(dir.join("MANIFEST.tsv")).unwrap();
    let mut lines = manifest.lines();
    let header: Vec<&str> = lines.next().unwrap().split('\t').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (file, vertices, triangles) = (col("file"), col("vertices_raw"), col("triangles"));
    let (zmin, zmax) = (col("zmin"), col("zmax"));
    let opts = ReadOptions::new(LengthUnit::Millimetre);
    let mut checked = 0;
    for line in lines.filter(|l| !l.trim().is_empty()) {
        let row: Vec<&str> = line.split('\t').collect();
        let path = dir.join("obj").join(row[file]);
        let mesh = read_mesh(&path, &opts).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            mesh.vertex_count(),
            row[vertices].parse::<usize>().unwrap(),
            "{}",
            row[file]
        );
        assert_eq!(
            mesh.face_count(),
            row[triangles].parse::<usize>().unwrap(),
            "{}",
            row[file]
        );
        assert!(mesh.is_triangle_mesh(), "{}", row[file]);
        // Millimetres became metres and nothing moved: the manifest's z range, / 1000.
        let (lo, hi) = mesh.bounds().unwrap();
        let z = |c: usize| row[c].parse::<f64>().unwrap() / 1000.0;
        assert!(
            (lo.z - z(zmin)).abs() < 1e-4 && (hi.z - z(zmax)).abs() < 1e-4,
            "{}",
            row[file]
        );
        checked += 1;
    }
    assert_eq!(checked, 75);
}

#[test]
fn makehuman_body_group_in_decimetres() {
    let anatomy = nape_fixtures::require_anatomy!();
    let path = anatomy.join("makehuman/base.obj");
    let body = read_mesh(
        &path,
        &ReadOptions::new(LengthUnit::Decimetre).with_group("body"),
    )
    .unwrap();
    assert_eq!(body.vertex_count(), 13_380);
    assert_eq!(body.face_count(), 13_378);
    assert!(
        body.faces.iter().all(|f| f.len() == 4),
        "the body is all quads"
    );
    assert_eq!(body.groups, vec!["body".to_string()]);
    let (lo, hi) = body.bounds().unwrap();
    let height = hi.y - lo.y;
    assert!((height - 1.67).abs() < 0.01, "height {height} m");
    assert!(
        body.signed_volume() > 0.03,
        "a closed, outward body of a few tens of litres"
    );

    let groups = list_groups(&path).unwrap();
    assert_eq!(groups[0], "body");
    assert!(groups.iter().any(|g| g == "helper-tights"));
    match read_mesh(
        &path,
        &ReadOptions::new(LengthUnit::Decimetre).with_group("skin"),
    ) {
        Err(MeshError::NoSuchGroup { available, .. }) => assert_eq!(available, groups),
        other => panic!("expected NoSuchGroup, got {other:?}"),
    }
}
