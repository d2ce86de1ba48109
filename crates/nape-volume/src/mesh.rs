//! The volume mesh type: nodes in metres and linear cells (tet, wedge, hex) in VTK node order.

use nalgebra::Point3;

/// A node position in metres.
pub type Point = Point3<f64>;

/// The linear cell types nape's volume meshes use, with VTK's node order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum CellKind {
    /// 4-node tetrahedron (VTK 10): positive when `(p1-p0)×(p2-p0)·(p3-p0) > 0`.
    Tet4,
    /// 6-node wedge (VTK 13): triangle 0-1-2 and the triangle 3-4-5 opposite it, with 0-1-2
    /// winding so that its right-hand normal points away from 3-4-5 (VTK's convention).
    Wedge6,
    /// 8-node hexahedron (VTK 12): quad 0-1-2-3 whose right-hand normal points towards the
    /// opposite quad 4-5-6-7, node `i + 4` above node `i`.
    Hex8,
}

impl CellKind {
    /// Every kind, in report order.
    pub const ALL: [CellKind; 3] = [CellKind::Tet4, CellKind::Wedge6, CellKind::Hex8];

    /// Number of nodes.
    pub fn node_count(self) -> usize {
        match self {
            CellKind::Tet4 => 4,
            CellKind::Wedge6 => 6,
            CellKind::Hex8 => 8,
        }
    }

    /// The VTK cell type id (10, 13, 12).
    pub fn vtk_type(self) -> u8 {
        match self {
            CellKind::Tet4 => 10,
            CellKind::Wedge6 => 13,
            CellKind::Hex8 => 12,
        }
    }

    /// The name meshio and the reports use: `tetra`, `wedge`, `hexahedron`.
    pub fn name(self) -> &'static str {
        match self {
            CellKind::Tet4 => "tetra",
            CellKind::Wedge6 => "wedge",
            CellKind::Hex8 => "hexahedron",
        }
    }

    /// The faces as local node indices, each wound so its right-hand normal points out of
    /// the cell (triangles have 3 entries, quads 4).
    pub fn faces(self) -> &'static [&'static [usize]] {
        match self {
            CellKind::Tet4 => &[&[0, 2, 1], &[0, 1, 3], &[1, 2, 3], &[0, 3, 2]],
            CellKind::Wedge6 => &[
                &[0, 1, 2],
                &[3, 5, 4],
                &[0, 3, 4, 1],
                &[1, 4, 5, 2],
                &[2, 5, 3, 0],
            ],
            CellKind::Hex8 => &[
                &[0, 3, 2, 1],
                &[4, 5, 6, 7],
                &[0, 1, 5, 4],
                &[1, 2, 6, 5],
                &[2, 3, 7, 6],
                &[3, 0, 4, 7],
            ],
        }
    }

    /// The edges as pairs of local node indices.
    pub fn edges(self) -> &'static [[usize; 2]] {
        match self {
            CellKind::Tet4 => &[[0, 1], [1, 2], [2, 0], [0, 3], [1, 3], [2, 3]],
            CellKind::Wedge6 => &[
                [0, 1],
                [1, 2],
                [2, 0],
                [3, 4],
                [4, 5],
                [5, 3],
                [0, 3],
                [1, 4],
                [2, 5],
            ],
            CellKind::Hex8 => &[
                [0, 1],
                [1, 2],
                [2, 3],
                [3, 0],
                [4, 5],
                [5, 6],
                [6, 7],
                [7, 4],
                [0, 4],
                [1, 5],
                [2, 6],
                [3, 7],
            ],
        }
    }
}

/// One cell: its kind, nodes (the first `kind.node_count()` entries are used), region and
/// body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    /// The cell type.
    pub kind: CellKind,
    /// Node indices in VTK order; entries past `kind.node_count()` are 0.
    pub nodes: [u32; 8],
    /// Region id (TetGen region attribute, or the extrusion layer), 0 by default.
    pub region: i32,
    /// Body id: which muscle the cell belongs to (an index into
    /// [`VolumeMesh::body_names`] when that is filled).
    pub body: i32,
}

impl Cell {
    /// A cell from its kind and exactly `kind.node_count()` nodes, or `None` for a wrong
    /// node count.
    pub fn new(kind: CellKind, nodes: &[u32], region: i32, body: i32) -> Option<Self> {
        if nodes.len() != kind.node_count() {
            return None;
        }
        let mut n = [0u32; 8];
        n[..nodes.len()].copy_from_slice(nodes);
        Some(Cell {
            kind,
            nodes: n,
            region,
            body,
        })
    }

    /// The used node indices.
    pub fn nodes(&self) -> &[u32] {
        &self.nodes[..self.kind.node_count()]
    }
}

/// A volume mesh: nodes in metres and linear cells.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VolumeMesh {
    /// Node positions in metres.
    pub nodes: Vec<Point>,
    /// Cells in VTK node order.
    pub cells: Vec<Cell>,
    /// Names of the bodies, indexed by [`Cell::body`] (may be empty).
    pub body_names: Vec<String>,
}

/// What is wrong with a [`VolumeMesh`] that breaks its invariants.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum VolumeMeshDefect {
    /// A node coordinate is NaN or infinite.
    #[error("node {0} has a non-finite coordinate")]
    NonFinite(usize),
    /// A cell refers to a node that does not exist.
    #[error("cell {cell} refers to node {node}, but there are only {nodes} nodes")]
    NodeOutOfRange {
        /// Cell index.
        cell: usize,
        /// The node index.
        node: u32,
        /// Node count.
        nodes: usize,
    },
    /// A cell uses the same node twice.
    #[error("cell {0} uses a node twice")]
    RepeatedNode(usize),
    /// The mesh has no cells.
    #[error("the volume mesh has no cells")]
    Empty,
}

impl VolumeMesh {
    /// Number of cells of `kind`.
    pub fn count(&self, kind: CellKind) -> usize {
        self.cells.iter().filter(|c| c.kind == kind).count()
    }

    /// The positions of a cell's nodes.
    pub fn cell_points(&self, cell: &Cell) -> Vec<Point> {
        cell.nodes()
            .iter()
            .map(|&i| self.nodes[i as usize])
            .collect()
    }

    /// Checks finiteness, index ranges and repeated nodes.
    pub fn check(&self) -> Result<(), VolumeMeshDefect> {
        if let Some(i) = self
            .nodes
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite()))
        {
            return Err(VolumeMeshDefect::NonFinite(i));
        }
        if self.cells.is_empty() {
            return Err(VolumeMeshDefect::Empty);
        }
        for (ci, c) in self.cells.iter().enumerate() {
            let n = c.nodes();
            if let Some(&node) = n.iter().find(|&&i| i as usize >= self.nodes.len()) {
                return Err(VolumeMeshDefect::NodeOutOfRange {
                    cell: ci,
                    node,
                    nodes: self.nodes.len(),
                });
            }
            for (i, a) in n.iter().enumerate() {
                if n[i + 1..].contains(a) {
                    return Err(VolumeMeshDefect::RepeatedNode(ci));
                }
            }
        }
        Ok(())
    }

    /// The boundary faces: cell faces not shared with another cell, wound outward, each with
    /// the index of its cell. Faces are matched by their sorted node sets.
    pub fn boundary_faces(&self) -> Vec<(Vec<u32>, usize)> {
        use std::collections::HashMap;
        let mut seen: HashMap<Vec<u32>, (usize, Vec<u32>, usize)> = HashMap::new();
        for (ci, c) in self.cells.iter().enumerate() {
            for f in c.kind.faces() {
                let face: Vec<u32> = f.iter().map(|&l| c.nodes[l]).collect();
                let mut key = face.clone();
                key.sort_unstable();
                seen.entry(key)
                    .and_modify(|e| e.0 += 1)
                    .or_insert((1, face, ci));
            }
        }
        let mut out: Vec<(Vec<u32>, usize)> = seen
            .into_values()
            .filter(|e| e.0 == 1)
            .map(|(_, f, c)| (f, c))
            .collect();
        out.sort_by(|a, b| a.1.cmp(&b.1).then_with(|| a.0.cmp(&b.0)));
        out
    }

    /// Drops nodes no cell uses and renumbers the rest (order kept). Returns how many were
    /// dropped.
    pub fn remove_unused_nodes(&mut self) -> usize {
        let mut map = vec![u32::MAX; self.nodes.len()];
        for c in &self.cells {
            for &i in c.nodes() {
                map[i as usize] = 0;
            }
        }
        let mut kept = Vec::with_capacity(self.nodes.len());
        for (i, m) in map.iter_mut().enumerate() {
            if *m == 0 {
                *m = kept.len() as u32;
                kept.push(self.nodes[i]);
            }
        }
        let dropped = self.nodes.len() - kept.len();
        self.nodes = kept;
        for c in &mut self.cells {
            let k = c.kind.node_count();
            for i in &mut c.nodes[..k] {
                *i = map[*i as usize];
            }
        }
        dropped
    }

    /// Appends another mesh, renumbering its nodes (bodies keep their ids).
    pub fn append(&mut self, other: &VolumeMesh) {
        let off = self.nodes.len() as u32;
        self.nodes.extend_from_slice(&other.nodes);
        for c in &other.cells {
            let mut c = *c;
            let k = c.kind.node_count();
            for i in &mut c.nodes[..k] {
                *i += off;
            }
            self.cells.push(c);
        }
        if self.body_names.len() < other.body_names.len() {
            self.body_names
                .resize(other.body_names.len(), String::new());
        }
        for (i, n) in other.body_names.iter().enumerate() {
            if self.body_names[i].is_empty() {
                self.body_names[i] = n.clone();
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A unit cube as one hex.
    pub(crate) fn unit_hex() -> VolumeMesh {
        let nodes = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1.0, 1.0, 1.0],
            [0.0, 1.0, 1.0],
        ]
        .iter()
        .map(|p| Point::new(p[0], p[1], p[2]))
        .collect();
        let cell = Cell::new(CellKind::Hex8, &[0, 1, 2, 3, 4, 5, 6, 7], 0, 0);
        VolumeMesh {
            nodes,
            cells: cell.into_iter().collect(),
            body_names: vec![],
        }
    }

    #[test]
    fn a_single_hex_has_six_outward_boundary_quads() {
        let m = unit_hex();
        m.check().unwrap();
        let faces = m.boundary_faces();
        assert_eq!(faces.len(), 6);
        let centre = Point::new(0.5, 0.5, 0.5);
        for (f, _) in faces {
            let p: Vec<Point> = f.iter().map(|&i| m.nodes[i as usize]).collect();
            let n = (p[1] - p[0]).cross(&(p[3] - p[0]));
            let c = p
                .iter()
                .fold(nalgebra::Vector3::zeros(), |s, q| s + q.coords)
                / 4.0;
            assert!(
                n.dot(&(c - centre.coords)) > 0.0,
                "face {f:?} points inward"
            );
        }
    }

    #[test]
    fn two_hexes_share_a_face() {
        let mut m = unit_hex();
        for i in 0..4 {
            let p = m.nodes[i + 4];
            m.nodes.push(Point::new(p.x, p.y, 2.0));
        }
        m.cells
            .extend(Cell::new(CellKind::Hex8, &[4, 5, 6, 7, 8, 9, 10, 11], 1, 0));
        assert_eq!(m.boundary_faces().len(), 10);
        m.cells[1].nodes[2] = 4;
        assert_eq!(m.check(), Err(VolumeMeshDefect::RepeatedNode(1)));
    }

    #[test]
    fn remove_unused_nodes_renumbers() {
        let mut m = unit_hex();
        m.nodes.insert(0, Point::new(9.0, 9.0, 9.0));
        for i in &mut m.cells[0].nodes {
            *i += 1;
        }
        assert_eq!(m.remove_unused_nodes(), 1);
        assert_eq!(m, unit_hex());
    }
}
