//! Structured hexahedral lattices for test and benchmark meshes: node numbering, the cells'
//! corners in VTK hex order, and the conforming splits of a hex cell into wedges and tets.
//!
//! A lattice of `cells = [nx, ny, nz]` cells has `(nx + 1) (ny + 1) (nz + 1)` nodes numbered
//! x fastest, then y, then z ([`lattice_index`]); its cells are visited in the same order
//! ([`lattice_hexes`]). Index arithmetic only: callers place the nodes.

/// The node numbering of a lattice of `cells` cells per axis: node `(i, j, k)` is
/// `(k (ny + 1) + j) (nx + 1) + i`.
pub fn lattice_index(cells: [usize; 3]) -> impl Fn(usize, usize, usize) -> usize + Copy {
    move |i, j, k| (k * (cells[1] + 1) + j) * (cells[0] + 1) + i
}

/// The lattice coordinates `[i, j, k]` of every node, in numbering order.
pub fn lattice_nodes(cells: [usize; 3]) -> impl Iterator<Item = [usize; 3]> {
    (0..=cells[2])
        .flat_map(move |k| (0..=cells[1]).flat_map(move |j| (0..=cells[0]).map(move |i| [i, j, k])))
}

/// Every cell `[i, j, k]` of the lattice (x fastest, then y, then z) with its 8 corners in VTK
/// hex order under [`lattice_index`].
pub fn lattice_hexes(cells: [usize; 3]) -> impl Iterator<Item = ([usize; 3], [usize; 8])> {
    let id = lattice_index(cells);
    (0..cells[2]).flat_map(move |k| {
        (0..cells[1])
            .flat_map(move |j| (0..cells[0]).map(move |i| ([i, j, k], hex_corners(id, i, j, k))))
    })
}

/// The 8 corners of lattice cell `(i, j, k)` in VTK hex order, given a node numbering.
pub fn hex_corners(
    id: impl Fn(usize, usize, usize) -> usize,
    i: usize,
    j: usize,
    k: usize,
) -> [usize; 8] {
    [
        id(i, j, k),
        id(i + 1, j, k),
        id(i + 1, j + 1, k),
        id(i, j + 1, k),
        id(i, j, k + 1),
        id(i + 1, j, k + 1),
        id(i + 1, j + 1, k + 1),
        id(i, j + 1, k + 1),
    ]
}

/// The two VTK wedges of a hex cell, split by the plane through its edges 0-4 and 2-6 (their
/// triangles lie on the hex's bottom and top faces, split along the diagonals 0-2 and 4-6,
/// each wound with its normal away from the other).
pub fn hex_to_wedges(hex: &[usize; 8]) -> [Vec<usize>; 2] {
    [[0, 2, 1], [0, 3, 2]]
        .map(|[a, b, c]| vec![hex[a], hex[b], hex[c], hex[a + 4], hex[b + 4], hex[c + 4]])
}

/// Kuhn's six tets of a hex cell around its diagonal 0-6 (conforming between translated
/// cells; the bottom and top faces split along 0-2 and 4-6, as [`hex_to_wedges`]), each
/// oriented positive for the positions `nodes`.
pub fn hex_to_tets<P: Copy + Into<[f64; 3]>>(hex: &[usize; 8], nodes: &[P]) -> Vec<Vec<usize>> {
    [[1, 2], [2, 3], [3, 7], [7, 4], [4, 5], [5, 1]]
        .iter()
        .map(|&[a, b]| {
            let mut t = vec![hex[0], hex[a], hex[b], hex[6]];
            let p: Vec<[f64; 3]> = t.iter().map(|&v| nodes[v].into()).collect();
            if signed_volume6(&p) < 0.0 {
                t.swap(1, 2);
            }
            t
        })
        .collect()
}

/// Six times the signed volume of tet `p[0..4]`: `(p1 − p0) × (p2 − p0) · (p3 − p0)`.
fn signed_volume6(p: &[[f64; 3]]) -> f64 {
    let d = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let (u, v, w) = (d(p[1], p[0]), d(p[2], p[0]), d(p[3], p[0]));
    let c = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    c[0] * w[0] + c[1] * w[1] + c[2] * w[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_and_nodes_follow_one_numbering() {
        let cells = [3, 2, 4];
        let id = lattice_index(cells);
        let nodes: Vec<_> = lattice_nodes(cells).collect();
        assert_eq!(nodes.len(), 4 * 3 * 5);
        for (n, &[i, j, k]) in nodes.iter().enumerate() {
            assert_eq!(id(i, j, k), n);
        }
        let hexes: Vec<_> = lattice_hexes(cells).collect();
        assert_eq!(hexes.len(), 3 * 2 * 4);
        assert_eq!(hexes[0], ([0, 0, 0], [0, 1, 5, 4, 12, 13, 17, 16]));
        assert_eq!(hexes[1].0, [1, 0, 0]);
        assert_eq!(hexes[3].0, [0, 1, 0]);
    }

    #[test]
    fn kuhn_tets_are_positive_on_a_unit_cube() {
        let cells = [1, 1, 1];
        let p: Vec<[f64; 3]> = lattice_nodes(cells)
            .map(|[i, j, k]| [i as f64, j as f64, k as f64])
            .collect();
        let (_, hex) = lattice_hexes(cells).next().unwrap();
        let tets = hex_to_tets(&hex, &p);
        let total: f64 = tets
            .iter()
            .map(|t| {
                let q: Vec<_> = t.iter().map(|&v| p[v]).collect();
                let v = signed_volume6(&q);
                assert!(v > 0.0);
                v / 6.0
            })
            .sum();
        assert!((total - 1.0).abs() < 1e-12);
        assert_eq!(hex_to_wedges(&hex)[0], vec![0, 3, 1, 4, 7, 5]);
    }
}
