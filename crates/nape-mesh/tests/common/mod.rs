//! Synthetic meshes and the OBJ loading used by the nape-mesh tests and benchmarks.
#![allow(dead_code)]

use std::path::Path;

use nape_mesh::{Point, SurfaceMesh, Vector};

/// Unit cube [0,1]³ as six outward quads sharing eight vertices.
pub fn cube() -> SurfaceMesh {
    box_mesh(Point::origin(), Point::new(1.0, 1.0, 1.0))
}

/// An axis-aligned box as six outward quads.
pub fn box_mesh(lo: Point, hi: Point) -> SurfaceMesh {
    SurfaceMesh::cuboid(lo, hi, "box")
}

/// The unit cube with every face owning its own four vertices (24 vertices): the duplicated
/// seams of an exporter that splits vertices by normal.
pub fn cube_with_seams() -> SurfaceMesh {
    let c = cube();
    let mut m = SurfaceMesh {
        groups: c.groups.clone(),
        ..Default::default()
    };
    for f in &c.faces {
        let base = m.positions.len() as u32;
        for &v in f {
            m.positions.push(c.positions[v as usize]);
        }
        m.push_face(&[base, base + 1, base + 2, base + 3], 0);
    }
    m
}

/// A UV sphere of radius `r` about `centre`: quads between the rings, triangle fans at the
/// poles, outward.
pub fn uv_sphere(centre: Point, r: f64, rings: usize, segments: usize) -> SurfaceMesh {
    let mut m = SurfaceMesh::new();
    let g = m.group_index("sphere");
    m.positions.push(centre + Vector::new(0.0, 0.0, r));
    for i in 1..rings {
        let theta = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segments {
            let phi = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
            m.positions.push(
                centre
                    + Vector::new(
                        theta.sin() * phi.cos(),
                        theta.sin() * phi.sin(),
                        theta.cos(),
                    ) * r,
            );
        }
    }
    m.positions.push(centre + Vector::new(0.0, 0.0, -r));
    let south = (m.positions.len() - 1) as u32;
    let ring = |i: usize, j: usize| (1 + (i - 1) * segments + j % segments) as u32;
    for j in 0..segments {
        m.push_face(&[0, ring(1, j), ring(1, j + 1)], g);
    }
    for i in 1..rings - 1 {
        for j in 0..segments {
            m.push_face(
                &[
                    ring(i, j),
                    ring(i + 1, j),
                    ring(i + 1, j + 1),
                    ring(i, j + 1),
                ],
                g,
            );
        }
    }
    for j in 0..segments {
        m.push_face(&[south, ring(rings - 1, j + 1), ring(rings - 1, j)], g);
    }
    m
}

/// An icosphere: an icosahedron subdivided `levels` times and projected on the sphere.
pub fn icosphere(centre: Point, r: f64, levels: usize) -> SurfaceMesh {
    SurfaceMesh::icosphere(centre, r, levels, "ico")
}

/// A torus about the z axis: major radius `big`, tube radius `small`, quads, outward.
pub fn torus(big: f64, small: f64, around: usize, tube: usize) -> SurfaceMesh {
    let mut m = SurfaceMesh::new();
    let g = m.group_index("torus");
    for i in 0..around {
        let u = 2.0 * std::f64::consts::PI * i as f64 / around as f64;
        for j in 0..tube {
            let v = 2.0 * std::f64::consts::PI * j as f64 / tube as f64;
            let rr = big + small * v.cos();
            m.positions
                .push(Point::new(rr * u.cos(), rr * u.sin(), small * v.sin()));
        }
    }
    let id = |i: usize, j: usize| ((i % around) * tube + j % tube) as u32;
    for i in 0..around {
        for j in 0..tube {
            m.push_face(&[id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)], g);
        }
    }
    m
}

/// The mesh with every vertex moved by `offset`.
pub fn translated(mut m: SurfaceMesh, offset: Vector) -> SurfaceMesh {
    for p in &mut m.positions {
        *p += offset;
    }
    m
}

/// The mesh with every face reversed.
pub fn reversed(mut m: SurfaceMesh) -> SurfaceMesh {
    for f in &mut m.faces {
        f.reverse();
    }
    m
}

/// Reads an OBJ with `tobj` (one index per corner, polygons kept), merging all its objects
/// and groups into one mesh, or only the group called `group`, scaled by `scale` (to
/// metres).
pub fn load_obj(path: &Path, scale: f64, group: Option<&str>) -> SurfaceMesh {
    let opts = tobj::LoadOptions {
        single_index: true,
        triangulate: false,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj(path, &opts)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let mut mesh = SurfaceMesh::new();
    for model in models {
        if group.is_some_and(|g| model.name != g) {
            continue;
        }
        let mm = &model.mesh;
        let positions = mm
            .positions
            .chunks_exact(3)
            .map(|c| Point::new(f64::from(c[0]), f64::from(c[1]), f64::from(c[2])) * scale)
            .collect();
        let mut part = SurfaceMesh {
            positions,
            ..Default::default()
        };
        let g = part.group_index(&model.name);
        if mm.face_arities.is_empty() {
            for t in mm.indices.chunks_exact(3) {
                part.push_face(t, g);
            }
        } else {
            let mut at = 0;
            for &k in &mm.face_arities {
                part.push_face(&mm.indices[at..at + k as usize], g);
                at += k as usize;
            }
        }
        mesh.append(&part);
    }
    mesh
}
