//! Writers: exact round trips, deterministic bytes, atomic replacement, refusal of bad meshes.
#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

mod common;

use common::*;
use nape_mesh::{LengthUnit, Point, SurfaceMesh};
use nape_meshio::{
    MeshError, PlyEncoding, ReadOptions, read_mesh, write_file_atomically, write_mesh, write_obj,
    write_obj_with_header, write_ply, write_stl,
};

/// A mesh with awkward numbers, a quad, a pentagon and interleaved groups.
fn awkward() -> SurfaceMesh {
    let mut m = SurfaceMesh::new();
    for p in [
        [0.1, -0.0, 1e-300],
        [1.0 / 3.0, 2.0e15, -7.25],
        [f64::MAX, f64::MIN_POSITIVE, 5e-324],
        [123456.789, -1e-7, 0.3],
        [1.0, 2.0, 3.0],
    ] {
        m.positions.push(Point::new(p[0], p[1], p[2]));
    }
    let a = m.group_index("left arm");
    let b = m.group_index("b");
    m.push_face(&[0, 1, 2], a);
    m.push_face(&[0, 1, 2, 3], b);
    m.push_face(&[4, 3, 2, 1, 0], a);
    m
}

fn same_bits(a: &SurfaceMesh, b: &SurfaceMesh) -> bool {
    a.positions.len() == b.positions.len()
        && a.positions.iter().zip(&b.positions).all(|(p, q)| {
            p.coords
                .iter()
                .zip(q.coords.iter())
                .all(|(x, y)| x.to_bits() == y.to_bits())
        })
        && a.faces == b.faces
        && a.face_groups == b.face_groups
        && a.groups == b.groups
}

#[test]
fn obj_round_trip_is_exact_and_output_is_deterministic() {
    let dir = scratch();
    let m = awkward();
    let path = dir.path().join("out.obj");
    write_obj(&path, &m).unwrap();
    let first = std::fs::read(&path).unwrap();
    let back = read_mesh(&path, &ReadOptions::new(LengthUnit::Metre)).unwrap();
    assert!(same_bits(&m, &back), "{back:?}");
    write_obj(&path, &back).unwrap();
    assert_eq!(
        std::fs::read(&path).unwrap(),
        first,
        "same mesh, same bytes"
    );

    let text = String::from_utf8(first).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "# written by nape; units: metres");
    assert_eq!(lines[2], "v 0.1 -0 1e-300");
    let groups: Vec<&str> = lines
        .iter()
        .filter(|l| l.starts_with("g "))
        .copied()
        .collect();
    assert_eq!(groups, vec!["g left arm", "g b", "g left arm"]);
    assert!(
        text.contains("\nf 5 4 3 2 1\n"),
        "polygons are written as they are"
    );
}

#[test]
fn ply_round_trip_is_exact_in_every_encoding() {
    let dir = scratch();
    let m = awkward();
    for (k, enc) in [
        PlyEncoding::Ascii,
        PlyEncoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian,
    ]
    .into_iter()
    .enumerate()
    {
        let path = dir.path().join(format!("out{k}.ply"));
        write_ply(&path, &m, enc).unwrap();
        let back = read_mesh(&path, &ReadOptions::new(LengthUnit::Metre)).unwrap();
        assert!(same_bits(&m, &back), "{enc:?}: {back:?}");
        let bytes = std::fs::read(&path).unwrap();
        write_ply(&path, &back, enc).unwrap();
        assert_eq!(
            std::fs::read(&path).unwrap(),
            bytes,
            "{enc:?} output is deterministic"
        );
        assert!(bytes.starts_with(b"ply\n"));
    }
    // One group: no per-face property, but the name comes back.
    let path = dir.path().join("cube.ply");
    write_ply(&path, &cube(), PlyEncoding::Ascii).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("comment nape group 0 cube\n"), "{text}");
    assert!(!text.contains("property uint group"));
    assert_eq!(
        read_mesh(&path, &ReadOptions::new(LengthUnit::Metre)).unwrap(),
        cube()
    );
}

#[test]
fn writers_leave_groups_in_first_use_order_and_drop_unused_ones() {
    let dir = scratch();
    let mut m = cube();
    m.groups.insert(0, "unused".to_string());
    m.face_groups.iter_mut().for_each(|g| *g += 1);
    for name in ["a.obj", "a.ply"] {
        let path = dir.path().join(name);
        write_mesh(&path, &m).unwrap();
        assert_eq!(
            read_mesh(&path, &ReadOptions::new(LengthUnit::Metre)).unwrap(),
            cube()
        );
    }
}

#[test]
fn stl_output_reads_back_as_the_triangulated_mesh() {
    let dir = scratch();
    let path = dir.path().join("cube.stl");
    write_stl(&path, &cube()).unwrap();
    assert_eq!(std::fs::metadata(&path).unwrap().len(), 84 + 50 * 12);
    let back = read_mesh(&path, &ReadOptions::new(LengthUnit::Metre)).unwrap();
    assert_eq!(back.vertex_count(), 8);
    assert_eq!(back.face_count(), 12);
    assert!((back.signed_volume() - 1.0).abs() < 1e-12);
}

#[test]
fn writes_are_atomic_and_replace_the_target() {
    let dir = scratch();
    let path = dir.path().join("mesh.obj");
    std::fs::write(&path, "old contents").unwrap();
    write_obj(&path, &cube()).unwrap();
    assert!(
        std::fs::read_to_string(&path)
            .unwrap()
            .starts_with("# written by nape")
    );
    assert_eq!(
        dir_listing(dir.path()),
        vec![path.clone()],
        "no temporary file is left behind"
    );
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(
            mode, 0o644,
            "written files are readable by others, like ordinary files"
        );
    }
}

#[test]
fn a_defective_mesh_is_refused_and_the_old_file_kept() {
    let dir = scratch();
    let path = dir.path().join("keep.ply");
    std::fs::write(&path, "old").unwrap();
    let mut bad = cube();
    bad.positions[2].x = f64::NAN;
    let err = write_ply(&path, &bad, PlyEncoding::Ascii).unwrap_err();
    assert!(matches!(err, MeshError::Defect { .. }));
    assert!(
        err.to_string().starts_with(&path.display().to_string()),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
    assert_eq!(dir_listing(dir.path()), vec![path]);
}

#[test]
fn writing_names_the_file_when_it_cannot() {
    let dir = scratch();
    let missing_dir = dir.path().join("no/such/dir/out.obj");
    let err = write_obj(&missing_dir, &cube()).unwrap_err();
    assert!(matches!(err, MeshError::Io { .. }));
    assert!(
        err.to_string()
            .starts_with(&missing_dir.display().to_string())
    );

    let off = dir.path().join("out.off");
    let err = write_mesh(&off, &cube()).unwrap_err();
    assert_eq!(
        err.to_string(),
        format!(
            "{}: nape does not write OFF files (write .obj, .ply or .stl)",
            off.display()
        )
    );
    let xyz = dir.path().join("out.xyz");
    assert!(matches!(
        write_mesh(&xyz, &cube()),
        Err(MeshError::UnknownFormat { .. })
    ));
    assert!(dir_listing(dir.path()).is_empty());
}

#[test]
fn group_names_are_made_writable() {
    let dir = scratch();
    let mut m = cube();
    m.groups[0] = "  two\nlines\t ".to_string();
    let path = dir.path().join("names.obj");
    write_obj(&path, &m).unwrap();
    let back = read_mesh(&path, &ReadOptions::new(LengthUnit::Metre)).unwrap();
    assert_eq!(back.groups, vec!["two_lines".to_string()]);
}

#[test]
fn obj_header_comments_are_written_after_the_nape_line() {
    let dir = scratch();
    let path = dir.path().join("attributed.obj");
    let comments = vec![
        "derived from inputs that state:".to_string(),
        "BodyParts3D, (c) DBCLS\nCC BY-SA".to_string(),
    ];
    write_obj_with_header(&path, &cube(), &comments).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let head: Vec<&str> = text.lines().take(5).collect();
    assert_eq!(
        head,
        vec![
            "# written by nape; units: metres",
            "# derived from inputs that state:",
            "# BodyParts3D, (c) DBCLS",
            "# CC BY-SA",
            "# 8 vertices, 6 faces, 1 groups",
        ]
    );
    assert_eq!(
        read_mesh(&path, &ReadOptions::new(LengthUnit::Metre)).unwrap(),
        cube()
    );

    let report = dir.path().join("report.json");
    write_file_atomically(&report, b"{}\n").unwrap();
    assert_eq!(std::fs::read(&report).unwrap(), b"{}\n");
    assert_eq!(dir_listing(dir.path()).len(), 2);
}
