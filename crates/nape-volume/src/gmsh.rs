//! Gmsh `.msh` 4.1 (ASCII) writer: nodes, cells, and physical groups.
//!
//! Each body (the distinct [`Cell::body`](crate::Cell::body) values) becomes one volume
//! entity with a 3-D physical group named after the body, and its boundary faces become one
//! surface entity with a 2-D physical group `<name>_surface`. Cell data is not written
//! (meshio's `.msh` reader mishandles cell data on mixed meshes; use the VTU for that).
//! Wedges are reordered to Gmsh's prism convention (first triangle wound towards the second).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write;

use crate::mesh::{CellKind, Point, VolumeMesh};

fn gmsh_type(kind: CellKind) -> u32 {
    match kind {
        CellKind::Tet4 => 4,
        CellKind::Hex8 => 5,
        CellKind::Wedge6 => 6,
    }
}

/// VTK local node order → Gmsh local node order.
fn gmsh_order(kind: CellKind) -> &'static [usize] {
    match kind {
        CellKind::Tet4 => &[0, 1, 2, 3],
        CellKind::Hex8 => &[0, 1, 2, 3, 4, 5, 6, 7],
        CellKind::Wedge6 => &[0, 2, 1, 3, 5, 4],
    }
}

fn body_name(mesh: &VolumeMesh, body: i32) -> String {
    usize::try_from(body)
        .ok()
        .and_then(|b| mesh.body_names.get(b))
        .filter(|n| !n.is_empty())
        .map(|n| n.replace('"', "'"))
        .unwrap_or_else(|| format!("body{body}"))
}

fn bounds(points: impl Iterator<Item = Point>) -> [f64; 6] {
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::INFINITY,
        -f64::INFINITY,
        -f64::INFINITY,
        -f64::INFINITY,
    ];
    for p in points {
        for k in 0..3 {
            b[k] = b[k].min(p[k]);
            b[k + 3] = b[k + 3].max(p[k]);
        }
    }
    b
}

/// Writes `mesh` as Gmsh 4.1 ASCII to `out`.
pub fn write_msh<W: Write>(mut out: W, mesh: &VolumeMesh) -> std::io::Result<()> {
    let mut s = String::new();
    s.push_str("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n");

    // Bodies in ascending id order; entity tag k+1 for the k-th body.
    let mut bodies: BTreeMap<i32, Vec<usize>> = BTreeMap::new();
    for (ci, c) in mesh.cells.iter().enumerate() {
        bodies.entry(c.body).or_default().push(ci);
    }
    let boundary = mesh.boundary_faces();
    let mut faces_of: BTreeMap<i32, Vec<&Vec<u32>>> = BTreeMap::new();
    for (f, ci) in &boundary {
        faces_of.entry(mesh.cells[*ci].body).or_default().push(f);
    }
    let tags: Vec<(i32, usize)> = bodies
        .keys()
        .enumerate()
        .map(|(k, &b)| (b, k + 1))
        .collect();

    s.push_str("$PhysicalNames\n");
    let _ = writeln!(s, "{}", 2 * tags.len());
    for &(b, t) in &tags {
        let _ = writeln!(s, "2 {t} \"{}_surface\"", body_name(mesh, b));
        let _ = writeln!(s, "3 {t} \"{}\"", body_name(mesh, b));
    }
    s.push_str("$EndPhysicalNames\n");

    s.push_str("$Entities\n");
    let _ = writeln!(s, "0 0 {} {}", tags.len(), tags.len());
    for &(b, t) in &tags {
        let faces = faces_of.get(&b).map(Vec::as_slice).unwrap_or(&[]);
        let bb = bounds(
            faces
                .iter()
                .flat_map(|f| f.iter())
                .map(|&i| mesh.nodes[i as usize]),
        );
        let _ = writeln!(
            s,
            "{t} {:e} {:e} {:e} {:e} {:e} {:e} 1 {t} 0",
            bb[0], bb[1], bb[2], bb[3], bb[4], bb[5]
        );
    }
    for &(b, t) in &tags {
        let cells = &bodies[&b];
        let bb = bounds(
            cells
                .iter()
                .flat_map(|&ci| mesh.cells[ci].nodes().to_vec())
                .map(|i| mesh.nodes[i as usize]),
        );
        let _ = writeln!(
            s,
            "{t} {:e} {:e} {:e} {:e} {:e} {:e} 1 {t} 1 {t}",
            bb[0], bb[1], bb[2], bb[3], bb[4], bb[5]
        );
    }
    s.push_str("$EndEntities\n");

    // All nodes in one block on the first volume entity.
    let n = mesh.nodes.len();
    let first_volume = tags.first().map_or(1, |t| t.1);
    s.push_str("$Nodes\n");
    let _ = writeln!(s, "1 {n} 1 {n}");
    let _ = writeln!(s, "3 {first_volume} 0 {n}");
    for i in 1..=n {
        let _ = writeln!(s, "{i}");
    }
    for p in &mesh.nodes {
        let _ = writeln!(s, "{:e} {:e} {:e}", p.x, p.y, p.z);
    }
    s.push_str("$EndNodes\n");

    // Element blocks: per body, surface triangles, surface quads, then one per cell kind.
    let mut blocks: Vec<(u32, usize, u32, Vec<Vec<u32>>)> = Vec::new();
    for &(b, t) in &tags {
        let faces = faces_of.get(&b).map(Vec::as_slice).unwrap_or(&[]);
        for (len, ty) in [(3usize, 2u32), (4, 3)] {
            let list: Vec<Vec<u32>> = faces
                .iter()
                .filter(|f| f.len() == len)
                .map(|f| f.to_vec())
                .collect();
            if !list.is_empty() {
                blocks.push((2, t, ty, list));
            }
        }
        for kind in CellKind::ALL {
            let list: Vec<Vec<u32>> = bodies[&b]
                .iter()
                .map(|&ci| &mesh.cells[ci])
                .filter(|c| c.kind == kind)
                .map(|c| gmsh_order(kind).iter().map(|&l| c.nodes[l]).collect())
                .collect();
            if !list.is_empty() {
                blocks.push((3, t, gmsh_type(kind), list));
            }
        }
    }
    let total: usize = blocks.iter().map(|b| b.3.len()).sum();
    s.push_str("$Elements\n");
    let _ = writeln!(s, "{} {total} 1 {total}", blocks.len());
    let mut tag = 1usize;
    for (dim, entity, ty, list) in &blocks {
        let _ = writeln!(s, "{dim} {entity} {ty} {}", list.len());
        for e in list {
            let _ = write!(s, "{tag}");
            for &i in e {
                let _ = write!(s, " {}", i + 1);
            }
            s.push('\n');
            tag += 1;
        }
    }
    s.push_str("$EndElements\n");
    out.write_all(s.as_bytes())?;
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::tests::unit_hex;

    #[test]
    fn hex_becomes_a_volume_with_six_boundary_quads() {
        let mut m = unit_hex();
        m.body_names = vec!["scm_left".into()];
        let mut buf = Vec::new();
        write_msh(&mut buf, &m).unwrap();
        let text = String::from_utf8(buf).unwrap();
        assert!(text.contains("3 1 \"scm_left\""));
        assert!(text.contains("2 1 \"scm_left_surface\""));
        assert!(text.contains("$Elements\n2 7 1 7\n2 1 3 6\n"));
        assert!(text.contains("3 1 5 1\n7 1 2 3 4 5 6 7 8\n"));
    }
}
