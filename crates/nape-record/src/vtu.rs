//! VTK XML unstructured grids with mixed cells (VTK 5 triangle, 10 tet, 12 hex, 13 wedge:
//! skin, FE muscles and bones in one frame) and the `.pvd` collection that lists a time
//! series for ParaView. Raw appended binary, little-endian, `UInt64` headers, the layout
//! `nape_volume::vtu` writes and meshio 5.3 reads (nape-volume's writer takes volume meshes
//! only, so the mixed grid with surface triangles is written here).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::RecordError;
use crate::atomic::write_atomic;

/// VTK cell type of a triangle.
pub const VTK_TRIANGLE: u8 = 5;

/// Cell data values.
#[derive(Clone, Debug, PartialEq)]
pub enum CellValues {
    /// `Int32`.
    I32(Vec<i32>),
    /// `Float64`.
    F64(Vec<f64>),
}

/// An unstructured grid being assembled.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Grid {
    /// Point positions, m.
    pub points: Vec<[f64; 3]>,
    connectivity: Vec<i64>,
    offsets: Vec<i64>,
    types: Vec<u8>,
    /// Point data: name, components, values (points × components).
    pub point_data: Vec<(String, usize, Vec<f64>)>,
    /// Cell data: name and one value per cell.
    pub cell_data: Vec<(String, CellValues)>,
}

impl Grid {
    /// An empty grid.
    pub fn new() -> Self {
        Grid::default()
    }

    /// Appends points; returns the index of the first.
    pub fn add_points(&mut self, points: &[[f64; 3]]) -> usize {
        let base = self.points.len();
        self.points.extend_from_slice(points);
        base
    }

    /// Appends one cell of VTK type `vtk_type` with node indices relative to `base`.
    pub fn add_cell(&mut self, vtk_type: u8, base: usize, nodes: &[u32]) {
        self.connectivity
            .extend(nodes.iter().map(|&n| (base + n as usize) as i64));
        self.offsets.push(self.connectivity.len() as i64);
        self.types.push(vtk_type);
    }

    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        self.types.len()
    }

    /// Encodes the grid as a VTU document, checking array lengths and indices.
    pub fn encode(&self) -> Result<Vec<u8>, RecordError> {
        let np = self.points.len();
        let nc = self.types.len();
        if let Some(bad) = self
            .connectivity
            .iter()
            .find(|&&i| i < 0 || i as usize >= np)
        {
            return Err(RecordError::Shape(format!(
                "a cell refers to point {bad}, but there are {np} points"
            )));
        }
        for (name, comps, v) in &self.point_data {
            if v.len() != np * comps {
                return Err(RecordError::Shape(format!(
                    "point data {name:?}: {} values for {np} points × {comps}",
                    v.len()
                )));
            }
        }
        for (name, v) in &self.cell_data {
            let n = match v {
                CellValues::I32(v) => v.len(),
                CellValues::F64(v) => v.len(),
            };
            if n != nc {
                return Err(RecordError::Shape(format!(
                    "cell data {name:?}: {n} values for {nc} cells"
                )));
            }
        }
        let mut xml = String::new();
        let mut app: Vec<u8> = Vec::new();
        let mut array = |xml: &mut String, ty: &str, name: &str, comps: usize, bytes: Vec<u8>| {
            let _ = writeln!(
                xml,
                "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"appended\" offset=\"{}\"/>",
                app.len()
            );
            app.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
            app.extend_from_slice(&bytes);
        };
        let f64s = |v: &mut dyn Iterator<Item = f64>| v.flat_map(|x| x.to_le_bytes()).collect();
        xml.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n");
        let _ = writeln!(
            xml,
            "<Piece NumberOfPoints=\"{np}\" NumberOfCells=\"{nc}\">"
        );
        xml.push_str("<PointData>\n");
        for (name, comps, v) in &self.point_data {
            array(
                &mut xml,
                "Float64",
                name,
                *comps,
                f64s(&mut v.iter().copied()),
            );
        }
        xml.push_str("</PointData>\n<CellData>\n");
        for (name, v) in &self.cell_data {
            match v {
                CellValues::I32(v) => array(
                    &mut xml,
                    "Int32",
                    name,
                    1,
                    v.iter().flat_map(|x| x.to_le_bytes()).collect(),
                ),
                CellValues::F64(v) => {
                    array(&mut xml, "Float64", name, 1, f64s(&mut v.iter().copied()))
                }
            }
        }
        xml.push_str("</CellData>\n<Points>\n");
        array(
            &mut xml,
            "Float64",
            "Points",
            3,
            f64s(&mut self.points.iter().flatten().copied()),
        );
        xml.push_str("</Points>\n<Cells>\n");
        array(
            &mut xml,
            "Int64",
            "connectivity",
            1,
            self.connectivity
                .iter()
                .flat_map(|x| x.to_le_bytes())
                .collect(),
        );
        array(
            &mut xml,
            "Int64",
            "offsets",
            1,
            self.offsets.iter().flat_map(|x| x.to_le_bytes()).collect(),
        );
        array(&mut xml, "UInt8", "types", 1, self.types.clone());
        xml.push_str("</Cells>\n</Piece>\n</UnstructuredGrid>\n<AppendedData encoding=\"raw\">\n_");
        let mut out = xml.into_bytes();
        out.extend_from_slice(&app);
        out.extend_from_slice(b"\n</AppendedData>\n</VTKFile>\n");
        Ok(out)
    }
}

/// A `.pvd` collection index, rewritten (atomically) after every frame so that it always
/// lists exactly the frames on disk.
#[derive(Clone, Debug)]
pub struct PvdIndex {
    path: PathBuf,
    frames: Vec<(f64, String)>,
}

impl PvdIndex {
    /// An index at `path`; nothing is written until the first frame.
    pub fn new(path: &Path) -> Self {
        PvdIndex {
            path: path.to_path_buf(),
            frames: Vec::new(),
        }
    }

    /// Writes `grid` to `dir/<file>` (atomically) and lists it at `time`; `file` is relative
    /// to the index's directory.
    pub fn write_frame(&mut self, time: f64, file: &str, grid: &Grid) -> Result<(), RecordError> {
        let dir = self.path.parent().unwrap_or(Path::new("."));
        write_atomic(&dir.join(file), &grid.encode()?)?;
        self.frames.push((time, file.to_string()));
        self.write()
    }

    /// Frames listed.
    pub fn frames(&self) -> &[(f64, String)] {
        &self.frames
    }

    /// Writes the index (also with no frame: an empty collection).
    pub fn write(&self) -> Result<(), RecordError> {
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n<Collection>\n",
        );
        for (t, f) in &self.frames {
            let _ = writeln!(
                s,
                "<DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{f}\"/>"
            );
        }
        s.push_str("</Collection>\n</VTKFile>\n");
        write_atomic(&self.path, s.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Grid {
        let mut g = Grid::new();
        let b = g.add_points(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        g.add_cell(VTK_TRIANGLE, b, &[0, 1, 2]);
        g.add_cell(10, b, &[0, 1, 2, 3]);
        g.cell_data
            .push(("part".into(), CellValues::I32(vec![0, 1])));
        g.point_data.push(("displacement".into(), 3, vec![0.0; 12]));
        g
    }

    #[test]
    fn encodes_mixed_cells_with_offsets_and_types() {
        let bytes = grid().encode().expect("encode");
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.contains("NumberOfPoints=\"4\" NumberOfCells=\"2\""));
        // connectivity 7 × i64 = 56 bytes after an 8-byte header; types are 5 and 10
        assert!(bytes.windows(2).any(|w| w == [5, 10]));
        assert!(text.ends_with("</VTKFile>\n"));
    }

    #[test]
    fn refuses_bad_indices_and_lengths() {
        let mut g = grid();
        g.add_cell(VTK_TRIANGLE, 2, &[0, 1, 2]);
        assert!(g.encode().is_err());
        let mut g = grid();
        g.point_data.push(("x".into(), 1, vec![1.0]));
        assert!(g.encode().is_err());
    }

    #[test]
    fn the_index_lists_the_frames_written() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut pvd = PvdIndex::new(&dir.path().join("frames.pvd"));
        pvd.write().expect("empty");
        pvd.write_frame(0.0, "f0.vtu", &grid()).expect("frame");
        pvd.write_frame(0.5, "f1.vtu", &grid()).expect("frame");
        let s = std::fs::read_to_string(dir.path().join("frames.pvd")).expect("read");
        assert_eq!(s.matches("<DataSet").count(), 2);
        assert!(s.contains("timestep=\"0.5\""));
        assert!(dir.path().join("f1.vtu").exists());
    }
}
