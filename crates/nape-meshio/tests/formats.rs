//! What each reader accepts: OBJ, STL, PLY, OFF and glTF features, units and groups.
#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

mod common;

use common::*;
use nape_mesh::{LengthUnit, SurfaceMesh};
use nape_meshio::{MeshError, ReadOptions, list_groups, read_mesh};

fn faces(m: &SurfaceMesh) -> Vec<Vec<u32>> {
    m.faces.iter().map(|f| f.to_vec()).collect()
}

fn coords(m: &SurfaceMesh) -> Vec<[f64; 3]> {
    m.positions.iter().map(|p| [p.x, p.y, p.z]).collect()
}

// ------------------------------------------------------------------------------------ OBJ

#[test]
fn obj_keeps_polygons_groups_and_every_corner_form() {
    let obj = b"# made by hand \xff\xfe (non-UTF-8 comment)\n\
        o Body\n\
        v 0 0 0 1\n\
        v 1 0 0 0.5 0.25 0.125\n\
        v 1 1 0\n\
        v 0 1 0 # inline comment\n\
        v 0.5 0.5 1\n\
        vt 0 0\nvn 0 0 1\nusemtl skin\nmtllib skin.mtl\ns 1\n\
        f 1/1/1 2/1/1 3/1/1 4/1/1\n\
        g lid \xe9\n\
        f -5//1 -4//1 -1//1\n\
        f 2 3 \\\n  5\n\
        l 1 2\np 1\n\
        g Body\n\
        f 1/1 2/1 3/1 4/1 5/1 # a pentagon\n";
    let m = read_as("part.obj", obj, &metres()).unwrap();
    assert_eq!(m.vertex_count(), 5);
    assert_eq!(coords(&m)[1], [1.0, 0.0, 0.0]);
    assert_eq!(
        faces(&m),
        vec![
            vec![0, 1, 2, 3],
            vec![0, 1, 4],
            vec![1, 2, 4],
            vec![0, 1, 2, 3, 4]
        ]
    );
    assert_eq!(
        m.groups,
        vec!["Body".to_string(), "lid \u{FFFD}".to_string()]
    );
    assert_eq!(m.face_groups, vec![0, 1, 1, 0]);
}

#[test]
fn obj_faces_before_any_group_are_named_after_the_file() {
    let m = read_as(
        "dir/skin.obj",
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
        &metres(),
    )
    .unwrap();
    assert_eq!(m.groups, vec!["skin".to_string()]);
}

#[test]
fn obj_allows_faces_before_their_vertices() {
    let m = read_as("a.obj", b"f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n", &metres()).unwrap();
    assert_eq!(faces(&m), vec![vec![0, 1, 2]]);
}

#[test]
fn obj_errors_name_the_file_and_the_line() {
    let mut obj = String::new();
    for i in 0..3 {
        obj.push_str(&format!("v {i} 0 0\n"));
    }
    obj.push_str("f 1 2 3\nf 1 2 13999\n");
    let err = read_error("skin.obj", obj.as_bytes());
    assert_eq!(
        err,
        "skin.obj:5: face refers to vertex 13999, but only 3 vertices are defined"
    );
}

#[test]
fn obj_units_scale_about_the_origin() {
    let obj = b"v 1349.86 -25.4 0.001\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    let raw = read_as("a.obj", obj, &metres()).unwrap();
    assert_eq!(coords(&raw)[0], [1349.86, -25.4, 0.001]);
    for unit in LengthUnit::ALL {
        let m = read_as("a.obj", obj, &ReadOptions::new(unit)).unwrap();
        for (p, q) in m.positions.iter().zip(&raw.positions) {
            assert_eq!(p.coords, q.coords * unit.metres(), "{unit}");
        }
    }
    let m = read_as("a.obj", obj, &ReadOptions::new(LengthUnit::Inch)).unwrap();
    assert_eq!(coords(&m)[1], [0.0254, 0.0, 0.0]);
}

#[test]
fn obj_group_selection_compacts_vertices_and_lists_groups_when_missing() {
    let obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nv 6 5 5\nv 5 6 5\n\
        g a\nf 1 2 3\ng b\nf 4 5 6\n";
    let m = read_as("two.obj", obj, &metres().with_group("b")).unwrap();
    assert_eq!(m.vertex_count(), 3);
    assert_eq!(faces(&m), vec![vec![0, 1, 2]]);
    assert_eq!(coords(&m)[0], [5.0, 5.0, 5.0]);
    assert_eq!(m.groups, vec!["b".to_string()]);
    match read_as("two.obj", obj, &metres().with_group("c")) {
        Err(MeshError::NoSuchGroup {
            group, available, ..
        }) => {
            assert_eq!(group, "c");
            assert_eq!(available, vec!["a".to_string(), "b".to_string()]);
        }
        other => panic!("expected NoSuchGroup, got {other:?}"),
    }
    let err = read_as("two.obj", obj, &metres().with_group("c"))
        .unwrap_err()
        .to_string();
    assert_eq!(err, "two.obj: no group named \"c\" (the file has: a, b)");
}

#[test]
fn list_groups_reads_group_names_from_disk() {
    let dir = scratch();
    let path = dir.path().join("g.obj");
    std::fs::write(
        &path,
        "v 0 0 0\nv 1 0 0\nv 0 1 0\ng x\nf 1 2 3\no y\nf 1 2 3\n",
    )
    .unwrap();
    assert_eq!(
        list_groups(&path).unwrap(),
        vec!["x".to_string(), "y".to_string()]
    );
    let missing = dir.path().join("missing.obj");
    let err = read_mesh(&missing, &metres()).unwrap_err();
    assert!(matches!(err, MeshError::Io { .. }));
    assert!(err.to_string().starts_with(&missing.display().to_string()));
}

// ------------------------------------------------------------------------------------ STL

#[test]
fn ascii_stl_welds_positions_and_makes_a_group_per_solid() {
    let stl = b"solid first\n\
        facet normal 0 0 1\n outer loop\n  vertex 0 0 0\n  vertex 1 0 0\n  vertex 0 1 0\n endloop\nendfacet\n\
        FACET NORMAL 0 0 1\n OUTER LOOP\n  VERTEX 1 0 0\n  VERTEX 1 1 0\n  VERTEX 0 1 0\n ENDLOOP\nENDFACET\n\
        endsolid first\n\
        solid\n\
        facet normal 0 0 1\n outer loop\n  vertex -0 0 0\n  vertex 0 0 1\n  vertex 1 0 0\n endloop\nendfacet\n\
        endsolid\n";
    let m = read_as("parts.stl", stl, &metres()).unwrap();
    assert_eq!(m.vertex_count(), 5, "shared corners and -0/0 are welded");
    assert_eq!(faces(&m), vec![vec![0, 1, 2], vec![1, 3, 2], vec![0, 4, 1]]);
    assert_eq!(m.groups, vec!["first".to_string(), "parts".to_string()]);
    assert_eq!(m.face_groups, vec![0, 0, 1]);
}

#[test]
fn binary_stl_from_stl_io_reads_back_welded() {
    let cube = cube().triangulated();
    let tris: Vec<stl_io::Triangle> = cube
        .faces
        .iter()
        .map(|f| {
            let v = |i: u32| {
                let p = cube.positions[i as usize];
                stl_io::Vertex::new([p.x as f32, p.y as f32, p.z as f32])
            };
            stl_io::Triangle {
                normal: stl_io::Normal::new([0.0; 3]),
                vertices: [v(f[0]), v(f[1]), v(f[2])],
            }
        })
        .collect();
    let mut bytes = Vec::new();
    stl_io::write_stl(&mut bytes, tris.iter()).unwrap();
    let m = read_as(
        "cube.stl",
        &bytes,
        &ReadOptions::new(LengthUnit::Centimetre),
    )
    .unwrap();
    assert_eq!(m.vertex_count(), 8);
    assert_eq!(m.face_count(), 12);
    assert!((m.signed_volume() - 1e-6).abs() < 1e-18, "1 cm³ = 1e-6 m³");
}

#[test]
fn binary_stl_whose_header_starts_with_solid_is_still_binary() {
    let t = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let bytes = binary_stl(b"solid exported by a CAD tool", &[t, t]);
    let m = read_as("cad.stl", &bytes, &metres()).unwrap();
    assert_eq!(m.face_count(), 2);
    assert_eq!(m.vertex_count(), 3);
}

// ------------------------------------------------------------------------------------ PLY

#[test]
fn ascii_ply_with_extra_elements_and_properties() {
    let ply = b"ply\r\nformat ascii 1.0\r\ncomment from a scanner\r\n\
        element vertex 4\r\nproperty int x\r\nproperty short y\r\nproperty double z\r\n\
        property uchar red\r\nproperty float nx\r\n\
        element face 2\r\nproperty uchar flags\r\nproperty list uchar uint vertex_index\r\n\
        element edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\n\
        end_header\r\n\
        0 0 0 255 0.5\r\n2 0 0 0 0\r\n2 2 0 0 0\r\n0 2 -1.5 0 0\r\n\
        7 4 0 1 2 3\r\n0 3 0 2 3\r\n\
        0 1\r\n";
    let m = read_as("scan.ply", ply, &metres()).unwrap();
    assert_eq!(
        coords(&m),
        vec![
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [2.0, 2.0, 0.0],
            [0.0, 2.0, -1.5]
        ]
    );
    assert_eq!(faces(&m), vec![vec![0, 1, 2, 3], vec![0, 2, 3]]);
    assert_eq!(m.groups, vec!["scan".to_string()]);
}

/// A binary PLY of a triangle with `short` coordinates and `ushort` indices, in either order.
fn binary_ply(big_endian: bool) -> Vec<u8> {
    let format = if big_endian {
        "binary_big_endian"
    } else {
        "binary_little_endian"
    };
    let mut out = format!(
        "ply\nformat {format} 1.0\nelement vertex 3\nproperty short x\nproperty short y\n\
         property short z\nelement face 1\nproperty list uchar ushort vertex_indices\nend_header\n"
    )
    .into_bytes();
    let short = |v: i16| {
        if big_endian {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        }
    };
    let ushort = |v: u16| {
        if big_endian {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        }
    };
    for v in [0, 0, 0, 10, 0, 0, 0, -10, 0] {
        out.extend_from_slice(&short(v));
    }
    out.push(3);
    for i in [0, 2, 1] {
        out.extend_from_slice(&ushort(i));
    }
    out
}

#[test]
fn binary_ply_in_both_byte_orders() {
    for big in [false, true] {
        let m = read_as(
            "tri.ply",
            &binary_ply(big),
            &ReadOptions::new(LengthUnit::Millimetre),
        )
        .unwrap();
        assert_eq!(
            coords(&m),
            vec![[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, -0.01, 0.0]]
        );
        assert_eq!(faces(&m), vec![vec![0, 2, 1]]);
    }
}

// ------------------------------------------------------------------------------------ OFF

#[test]
fn off_variants_comments_and_count_placement() {
    let plain = b"# a comment\nOFF\n# counts next\n4 2 0\n0 0 0\n1 0 0\n1 1 0 # c\n0 1 0\n\n4 0 1 2 3\n3 0 2 3\n";
    let m = read_as("q.off", plain, &metres()).unwrap();
    assert_eq!(faces(&m), vec![vec![0, 1, 2, 3], vec![0, 2, 3]]);
    assert_eq!(coords(&m)[2], [1.0, 1.0, 0.0]);

    let coff = b"COFF 3 1 3\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 255\n3 0 1 2 0.5 0.5 0.5\n";
    assert_eq!(
        faces(&read_as("c.off", coff, &metres()).unwrap()),
        vec![vec![0, 1, 2]]
    );

    let noff = b"NOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n";
    let m = read_as("n.off", noff, &ReadOptions::new(LengthUnit::Centimetre)).unwrap();
    assert_eq!(coords(&m)[1], [0.01, 0.0, 0.0]);

    let headerless = b"3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 2 1 0\n";
    assert_eq!(
        faces(&read_as("h.off", headerless, &metres()).unwrap()),
        vec![vec![2, 1, 0]]
    );
}

// ----------------------------------------------------------------------------------- glTF

/// A glTF document with one buffer (given as a URI), views and accessors as JSON snippets.
fn gltf_json(uri: Option<&str>, byte_length: usize, rest: &str) -> String {
    let uri = uri.map(|u| format!(r#","uri":"{u}""#)).unwrap_or_default();
    format!(
        r#"{{"asset":{{"version":"2.0"}},"buffers":[{{"byteLength":{byte_length}{uri}}}],{rest}}}"#
    )
}

/// Positions of a unit right triangle and a unit square (as 4 strip/fan vertices), and u16
/// indices.
fn sample_buffer() -> Vec<u8> {
    let mut b = f32_bytes(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]); // 0..36
    b.extend(f32_bytes(&[
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
    ])); // 36..84
    for i in [0u16, 1, 2, 0] {
        b.extend_from_slice(&i.to_le_bytes()); // 84..92 (index 3 is padding)
    }
    b
}

const SAMPLE_VIEWS: &str = r#""bufferViews":[
    {"buffer":0,"byteOffset":0,"byteLength":36},
    {"buffer":0,"byteOffset":36,"byteLength":48},
    {"buffer":0,"byteOffset":84,"byteLength":6}],
  "accessors":[
    {"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"},
    {"bufferView":1,"componentType":5126,"count":4,"type":"VEC3"},
    {"bufferView":2,"componentType":5123,"count":3,"type":"SCALAR"}]"#;

#[test]
fn gltf_walks_the_node_tree_with_world_transforms() {
    let buf = sample_buffer();
    let uri = format!("data:application/octet-stream;base64,{}", base64(&buf));
    let json = gltf_json(
        Some(&uri),
        buf.len(),
        &format!(
            r#"{SAMPLE_VIEWS},
  "meshes":[{{"name":"triMesh","primitives":[{{"attributes":{{"POSITION":0}},"indices":2}}]}},
            {{"name":"stripMesh","primitives":[{{"attributes":{{"POSITION":1}},"mode":5}}]}}],
  "nodes":[{{"name":"body","translation":[10,0,0],"children":[1],"mesh":0}},
           {{"name":"arm","scale":[2,2,2],"mesh":1}},
           {{"mesh":0}}],
  "scenes":[{{"nodes":[2]}},{{"nodes":[0]}}],
  "scene":1"#
        ),
    );
    let m = read_as("scene.gltf", json.as_bytes(), &metres()).unwrap();
    // Node "body" (translated triangle), then its child "arm" (scaled, translated strip).
    assert_eq!(m.groups, vec!["body".to_string(), "arm".to_string()]);
    assert_eq!(
        coords(&m),
        vec![
            [10.0, 0.0, 0.0],
            [11.0, 0.0, 0.0],
            [10.0, 1.0, 0.0],
            [10.0, 0.0, 0.0],
            [12.0, 0.0, 0.0],
            [10.0, 2.0, 0.0],
            [12.0, 2.0, 0.0],
        ]
    );
    // Strip 0,1,2,3 gives (0,1,2) and (2,1,3): both counter-clockwise like the triangle.
    assert_eq!(faces(&m), vec![vec![0, 1, 2], vec![3, 4, 5], vec![5, 4, 6]]);
    assert_eq!(m.face_groups, vec![0, 1, 1]);
    assert!(m.signed_volume().abs() < 1e-12);
    assert!((m.area() - (0.5 + 4.0)).abs() < 1e-12);

    // Selection by node name or by mesh name.
    let arm = read_as(
        "scene.gltf",
        json.as_bytes(),
        &metres().with_group("stripMesh"),
    )
    .unwrap();
    assert_eq!(arm.face_count(), 2);
    assert_eq!(arm.groups, vec!["arm".to_string()]);
    let body = read_as("scene.gltf", json.as_bytes(), &metres().with_group("body")).unwrap();
    assert_eq!(body.face_count(), 1);
    match read_as("scene.gltf", json.as_bytes(), &metres().with_group("leg")) {
        Err(MeshError::NoSuchGroup { available, .. }) => {
            assert_eq!(available, vec!["body", "triMesh", "arm", "stripMesh"]);
        }
        other => panic!("expected NoSuchGroup, got {other:?}"),
    }
}

#[test]
fn gltf_fans_unnamed_nodes_and_mirroring_transforms() {
    let buf = sample_buffer();
    let uri = format!("data:application/octet-stream;base64,{}", base64(&buf));
    let json = gltf_json(
        Some(&uri),
        buf.len(),
        &format!(
            r#"{SAMPLE_VIEWS},
  "meshes":[{{"primitives":[{{"attributes":{{"POSITION":1}},"mode":6}}]}}],
  "nodes":[{{"mesh":0}},{{"mesh":0,"matrix":[-1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}}],
  "scenes":[{{"nodes":[0,1]}}]"#
        ),
    );
    let m = read_as("fan.gltf", json.as_bytes(), &metres()).unwrap();
    assert_eq!(
        m.groups,
        vec!["mesh0".to_string()],
        "unnamed nodes fall back to mesh<index>"
    );
    // Fan 0,1,2,3 gives (0,1,2) and (0,2,3); the mirrored copy is flipped to stay outward.
    assert_eq!(
        faces(&m),
        vec![vec![0, 1, 2], vec![0, 2, 3], vec![4, 6, 5], vec![4, 7, 6]]
    );
    let normal_z = |f: &[u32]| {
        let p = |i: u32| m.positions[i as usize];
        (p(f[1]) - p(f[0])).cross(&(p(f[2]) - p(f[0]))).z
    };
    let signs: Vec<bool> = m.faces.iter().map(|f| normal_z(f) > 0.0).collect();
    // Fan triangle (0,2,3) is clockwise in the data; the mirrored copy keeps each orientation.
    assert_eq!(signs, vec![true, false, true, false]);
}

#[test]
fn gltf_with_an_external_buffer_and_as_glb() {
    let dir = scratch();
    let buf = sample_buffer();
    std::fs::write(dir.path().join("my data.bin"), &buf).unwrap();
    let rest = format!(
        r#"{SAMPLE_VIEWS},
  "meshes":[{{"name":"tri","primitives":[{{"attributes":{{"POSITION":0}},"indices":2}}]}}],
  "nodes":[{{"mesh":0}}],"scenes":[{{"nodes":[0]}}],"scene":0"#
    );
    let gltf_path = dir.path().join("ext.gltf");
    std::fs::write(
        &gltf_path,
        gltf_json(Some("my%20data.bin"), buf.len(), &rest),
    )
    .unwrap();
    let a = read_mesh(&gltf_path, &ReadOptions::new(LengthUnit::Centimetre)).unwrap();
    assert_eq!(coords(&a)[1], [0.01, 0.0, 0.0]);
    assert_eq!(a.groups, vec!["tri".to_string()]);
    assert_eq!(list_groups(&gltf_path).unwrap(), vec!["tri".to_string()]);

    let glb_path = dir.path().join("bin.glb");
    std::fs::write(
        &glb_path,
        glb(&gltf_json(None, buf.len(), &rest), Some(&buf)),
    )
    .unwrap();
    let b = read_mesh(&glb_path, &ReadOptions::new(LengthUnit::Centimetre)).unwrap();
    assert_eq!(a, b);
}

#[test]
fn gltf_instancing_cannot_amplify_a_small_file_without_bound() {
    // 66,000 vertices (792 kB) instanced by 80 nodes would be 5.3 M vertices: refused.
    let n = 66_000usize;
    let points: Vec<[f32; 3]> = (0..n).map(|i| [i as f32, (i % 7) as f32, 0.0]).collect();
    let buf = f32_bytes(&points);
    let nodes: Vec<String> = (0..80).map(|_| r#"{"mesh":0}"#.to_string()).collect();
    let roots: Vec<String> = (0..80).map(|i| i.to_string()).collect();
    let json = gltf_json(
        None,
        buf.len(),
        &format!(
            r#""bufferViews":[{{"buffer":0,"byteLength":{}}}],
  "accessors":[{{"bufferView":0,"componentType":5126,"count":{n},"type":"VEC3"}}],
  "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
  "nodes":[{}],"scenes":[{{"nodes":[{}]}}]"#,
            buf.len(),
            nodes.join(","),
            roots.join(",")
        ),
    );
    let err = read_error("forest.glb", &glb(&json, Some(&buf)));
    assert!(err.contains("instances its meshes into more than"), "{err}");
    // A few instances are fine.
    let few = json.replace(&format!("[{}]}}]", roots.join(",")), "[0,1,2]}]");
    let m = read_as("forest.glb", &glb(&few, Some(&buf)), &metres()).unwrap();
    assert_eq!(m.vertex_count(), 3 * n);
    assert_eq!(m.face_count(), 3 * n / 3);
}
