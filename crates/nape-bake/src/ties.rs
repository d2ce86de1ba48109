//! Tie springs across the gaps inside one FE body.
//!
//! The volume stage can leave one muscle as several connected pieces (elements sharing no
//! node) with gaps of a few millimetres between them, where the ray-cast extrusion found no
//! opposite surface. Each piece is then held only where its own soft constraints are: a piece
//! of a sternocleidomastoid held at the sternum alone hangs from three springs and swings
//! through the whole head motion (26 mm apart between a 1/60 s and a 1/240 s run of the
//! BodyParts3D flexion; docs/runtime.md, session 8). The muscle is continuous, so the bake can
//! tie every piece to the pieces of the same muscle within [`TieParams::gap`] (opt-in, see
//! [`DEFAULT_TIES`]): each node of a
//! piece facing another (within the smallest gap between the two plus [`TieParams::band`]) is
//! joined to its [`TieParams::neighbours`] nearest nodes of the other piece by springs at their
//! rest distance. Springs to three nodes in different directions resist shear across the gap
//! as well as its opening, which one spring per node would not.

use nalgebra::Point3;

/// How the pieces of an FE body are tied, SI units.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct TieParams {
    /// Pieces whose nearest nodes are farther apart than this are not tied, m (0: no ties).
    pub gap: f64,
    /// Nodes within the pieces' smallest gap plus this are tied, m.
    pub band: f64,
    /// Nodes of the other piece each tied node is joined to.
    pub neighbours: usize,
    /// Stiffness of each tie spring, N/m.
    pub stiffness: f64,
    /// Damping on the length rate of each tie spring, N·s/m (`None`: the muscle's Rayleigh
    /// β times `stiffness`, so a tie is damped like the tissue it stands for).
    pub damping: Option<f64>,
}

/// Default ties: **off** (`gap` 0). What `[bake.tie] gap = "6 mm"` turns on: pieces up to
/// 6 mm apart (the widest gap inside a BodyParts3D muscle is 4.6 mm), nodes within 1.5 mm of
/// the closest approach, three neighbours, 3e4 N/m (15 times a soft constraint; 1e4 and 1e5
/// N/m gave the same motion to 0.02 mm RMS), damped like the muscle (β k). They cut the whole
/// BodyParts3D flexion's error from 0.93 to 0.54 mm RMS, but on the jaw opening one linearized
/// solve then leaves the Newton path (0.43 mm RMS apart at 1/3,840 s after 0.33 s, against
/// 0.004 mm untied; docs/runtime.md), so they stay opt-in until that is understood.
pub const DEFAULT_TIES: TieParams = TieParams {
    gap: 0.0,
    band: 1.5e-3,
    neighbours: 3,
    stiffness: 3e4,
    damping: None,
};

/// The gap of the ties when they are turned on, m (the value `DEFAULT_TIES` documents).
pub const TIE_GAP: f64 = 6e-3;

/// One tie: two nodes of an FE body (mesh numbering) and their rest distance, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tie {
    /// A node of one piece.
    pub a: u32,
    /// A node of another piece.
    pub b: u32,
    /// Their distance at rest, m.
    pub length: f64,
}

/// The ties of one FE body with nodes `nodes` and elements `cells` (node lists): for every
/// ordered pair of its connected pieces within `params.gap`, the facing nodes of the first
/// joined to their nearest nodes of the second; each node pair once, in a deterministic
/// order (by node numbers).
pub fn find_ties(nodes: &[Point3<f64>], cells: &[&[u32]], params: &TieParams) -> Vec<Tie> {
    if params.gap <= 0.0 || params.neighbours == 0 {
        return Vec::new();
    }
    let piece_of_cell = nape_format::connected_pieces(nodes.len(), cells);
    let pieces = piece_of_cell.iter().max().map_or(0, |m| m + 1);
    if pieces < 2 {
        return Vec::new();
    }
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); pieces];
    let mut seen = vec![false; nodes.len()];
    for (cell, &p) in cells.iter().zip(&piece_of_cell) {
        for &n in *cell {
            if !std::mem::replace(&mut seen[n as usize], true) {
                members[p].push(n);
            }
        }
    }
    let dist = |a: u32, b: u32| (nodes[a as usize] - nodes[b as usize]).norm();
    let mut pairs = std::collections::BTreeMap::new();
    for (pa, from) in members.iter().enumerate() {
        for (pb, to) in members.iter().enumerate() {
            if pa == pb {
                continue;
            }
            let nearest: Vec<f64> = from
                .iter()
                .map(|&a| to.iter().map(|&b| dist(a, b)).fold(f64::INFINITY, f64::min))
                .collect();
            let closest = nearest.iter().copied().fold(f64::INFINITY, f64::min);
            if closest > params.gap {
                continue;
            }
            for (&a, &d) in from.iter().zip(&nearest) {
                if d > closest + params.band {
                    continue;
                }
                let mut by_distance: Vec<(f64, u32)> =
                    to.iter().map(|&b| (dist(a, b), b)).collect();
                by_distance.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
                for &(length, b) in by_distance.iter().take(params.neighbours) {
                    pairs.insert((a.min(b), a.max(b)), length);
                }
            }
        }
    }
    pairs
        .into_iter()
        .map(|((a, b), length)| Tie { a, b, length })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two unit-millimetre grids of `n × n × 1` hexahedra side by side along x, `gap` apart:
    /// nodes and cells (8 nodes each).
    fn two_slabs(n: usize, gap: f64) -> (Vec<Point3<f64>>, Vec<Vec<u32>>) {
        let h = 1e-3;
        let mut nodes = Vec::new();
        let mut cells = Vec::new();
        for x0 in [0.0, n as f64 * h + gap] {
            let base = nodes.len() as u32;
            let id = |i: usize, j: usize, k: usize| {
                base + (k * (n + 1) * (n + 1) + j * (n + 1) + i) as u32
            };
            for k in 0..2 {
                for j in 0..=n {
                    for i in 0..=n {
                        nodes.push(Point3::new(x0 + i as f64 * h, j as f64 * h, k as f64 * h));
                    }
                }
            }
            for j in 0..n {
                for i in 0..n {
                    cells.push(vec![
                        id(i, j, 0),
                        id(i + 1, j, 0),
                        id(i + 1, j + 1, 0),
                        id(i, j + 1, 0),
                        id(i, j, 1),
                        id(i + 1, j, 1),
                        id(i + 1, j + 1, 1),
                        id(i, j + 1, 1),
                    ]);
                }
            }
        }
        (nodes, cells)
    }

    fn ties(nodes: &[Point3<f64>], cells: &[Vec<u32>], params: &TieParams) -> Vec<Tie> {
        let cells: Vec<&[u32]> = cells.iter().map(|c| c.as_slice()).collect();
        find_ties(nodes, &cells, params)
    }

    #[test]
    fn facing_faces_of_two_pieces_are_tied_across_the_gap_and_only_there() {
        let n = 3;
        let (nodes, cells) = two_slabs(n, 2e-3);
        let half = nodes.len() as u32 / 2;
        // A band narrower than the elements: only the facing faces.
        let params = TieParams {
            gap: TIE_GAP,
            band: 0.5e-3,
            ..DEFAULT_TIES
        };
        let t = ties(&nodes, &cells, &params);
        assert!(!t.is_empty());
        for tie in &t {
            // Always across the gap: one end in each slab.
            assert!(tie.a < half && tie.b >= half, "{tie:?}");
            // From the facing faces (x = 3 mm and x = 5 mm), within the band.
            let (xa, xb) = (nodes[tie.a as usize].x, nodes[tie.b as usize].x);
            assert!(
                (xa - 3e-3).abs() < 1e-12 && (xb - 5e-3).abs() < 1e-12,
                "{xa} {xb}"
            );
            assert!(
                (tie.length - (nodes[tie.a as usize] - nodes[tie.b as usize]).norm()).abs() < 1e-15
            );
            assert!(
                tie.length >= 2e-3 - 1e-12 && tie.length <= 2.3e-3,
                "{}",
                tie.length
            );
        }
        // Every facing node of both faces is tied, some to three nodes in different
        // directions (so the gap resists shear).
        let facing = 2 * (n + 1);
        let mut ends: Vec<u32> = t.iter().flat_map(|t| [t.a, t.b]).collect();
        ends.sort_unstable();
        ends.dedup();
        assert_eq!(ends.len(), 2 * facing);
        let first = t.iter().filter(|x| x.a == 0 || x.b == 0).count();
        assert_eq!(first, 0, "node 0 is on the far face");
        let corner = 3; // (3 mm, 0, 0)
        let dirs: Vec<_> = t
            .iter()
            .filter(|x| x.a == corner)
            .map(|x| (nodes[x.b as usize] - nodes[x.a as usize]).normalize())
            .collect();
        assert_eq!(dirs.len(), 3);
        assert!(dirs.iter().any(|d| d.y.abs() > 0.3 || d.z.abs() > 0.3));
    }

    #[test]
    fn pieces_farther_than_the_gap_one_piece_and_disabled_ties_give_none() {
        let on = TieParams {
            gap: TIE_GAP,
            ..DEFAULT_TIES
        };
        let (nodes, cells) = two_slabs(2, 7e-3);
        assert!(ties(&nodes, &cells, &on).is_empty());
        let wide = TieParams {
            gap: 8e-3,
            ..DEFAULT_TIES
        };
        assert!(!ties(&nodes, &cells, &wide).is_empty());
        // The default is off.
        let (nodes, cells) = two_slabs(2, 1e-3);
        assert!(ties(&nodes, &cells, &DEFAULT_TIES).is_empty());
        assert!(!ties(&nodes, &cells, &on).is_empty());
        // One slab alone: one piece, nothing to tie.
        let one: Vec<Vec<u32>> = cells[..4].to_vec();
        assert!(ties(&nodes, &one, &on).is_empty());
    }

    #[test]
    fn ties_do_not_depend_on_the_order_of_the_cells() {
        let on = TieParams {
            gap: TIE_GAP,
            ..DEFAULT_TIES
        };
        let (nodes, mut cells) = two_slabs(3, 1.5e-3);
        let a = ties(&nodes, &cells, &on);
        assert!(!a.is_empty());
        cells.reverse();
        assert_eq!(a, ties(&nodes, &cells, &on));
    }
}
