//! Reading `nape-sim`'s recorded frames: the `.pvd` index and the VTU frames it lists (raw
//! appended binary with `UInt64` headers, the layout `nape-record::vtu` writes; cell data
//! `part` and `body`, point data `displacement`), turned into the triangle layers the
//! report draws.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use quick_xml::events::Event;

use crate::ReportError;

/// Cell data `part`: what a cell of a frame is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Part {
    /// The simulated (physics) skin.
    Skin,
    /// An FE muscle element.
    Muscle,
    /// A bone surface triangle.
    Bone,
    /// The linear blend skinning skin.
    LbsSkin,
}

impl Part {
    fn from_code(code: i32) -> Option<Part> {
        match code {
            0 => Some(Part::Skin),
            1 => Some(Part::Muscle),
            2 => Some(Part::Bone),
            3 => Some(Part::LbsSkin),
            _ => None,
        }
    }
}

/// One recorded frame as triangle layers (FE elements replaced by the faces on the
/// boundary of their FE body, quads split), in world coordinates, m.
#[derive(Clone, Debug, Default)]
pub struct Frame {
    /// Simulated time, s (from the `.pvd` index).
    pub time: f64,
    /// Point positions.
    pub points: Vec<[f64; 3]>,
    /// Triangles per part.
    pub layers: HashMap<Part, Vec<[u32; 3]>>,
    /// Root-mean-square displacement from rest of the physics skin's points, m.
    pub skin_rms_displacement: f64,
}

impl Frame {
    /// Triangles of one part (empty when the frame has none).
    pub fn triangles(&self, part: Part) -> &[[u32; 3]] {
        self.layers.get(&part).map_or(&[], Vec::as_slice)
    }

    /// Axis-aligned bounds of the points some triangle of `part` uses.
    pub fn bounds(&self, part: Part) -> Option<([f64; 3], [f64; 3])> {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for t in self.triangles(part) {
            for &v in t {
                let p = self.points[v as usize];
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
        }
        lo[0].is_finite().then_some((lo, hi))
    }
}

/// The frames a `.pvd` collection lists: (time, VTU path), in file order.
pub fn read_pvd(path: &Path) -> Result<Vec<(f64, PathBuf)>, ReportError> {
    let text = std::fs::read_to_string(path).map_err(|e| ReportError::io(path, e))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut reader = quick_xml::Reader::from_str(&text);
    let mut out = Vec::new();
    loop {
        match reader.read_event() {
            Ok(Event::Eof) => break,
            Ok(Event::Empty(e) | Event::Start(e)) if e.name().as_ref() == b"DataSet" => {
                let attrs = attributes(&e).map_err(|m| ReportError::parse(path, m))?;
                let time = attrs
                    .get("timestep")
                    .and_then(|t| t.parse::<f64>().ok())
                    .ok_or_else(|| {
                        ReportError::parse(path, "a DataSet without a numeric timestep")
                    })?;
                let file = attrs
                    .get("file")
                    .ok_or_else(|| ReportError::parse(path, "a DataSet without a file"))?;
                out.push((time, dir.join(file)));
            }
            Ok(_) => {}
            Err(e) => return Err(ReportError::parse(path, e.to_string())),
        }
    }
    Ok(out)
}

fn attributes(e: &quick_xml::events::BytesStart<'_>) -> Result<HashMap<String, String>, String> {
    let mut out = HashMap::new();
    for a in e.attributes() {
        let a = a.map_err(|e| e.to_string())?;
        let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
        let value = a.unescape_value().map_err(|e| e.to_string())?.into_owned();
        out.insert(key, value);
    }
    Ok(out)
}

/// One appended data array: its type and where its bytes are.
struct ArrayRef {
    ty: String,
    components: usize,
    offset: usize,
}

/// Reads one VTU frame written by `nape-record` at simulated `time`.
pub fn read_frame(path: &Path, time: f64) -> Result<Frame, ReportError> {
    let bytes = std::fs::read(path).map_err(|e| ReportError::io(path, e))?;
    let bad = |m: String| ReportError::parse(path, m);
    let marker = b"<AppendedData encoding=\"raw\">";
    let at = find(&bytes, marker).ok_or_else(|| bad("no raw <AppendedData> section".into()))?;
    let underscore = bytes[at + marker.len()..]
        .iter()
        .position(|&b| b == b'_')
        .ok_or_else(|| bad("no '_' opening the appended data".into()))?;
    let data = &bytes[at + marker.len() + underscore + 1..];
    let header = std::str::from_utf8(&bytes[..at]).map_err(|e| bad(e.to_string()))?;
    if !header.contains("header_type=\"UInt64\"") {
        return Err(bad(
            "only UInt64 headers are read (nape-record's frames)".into()
        ));
    }
    let mut arrays: HashMap<String, ArrayRef> = HashMap::new();
    let mut reader = quick_xml::Reader::from_str(header);
    loop {
        match reader.read_event() {
            Ok(Event::Eof) => break,
            Ok(Event::Empty(e) | Event::Start(e)) if e.name().as_ref() == b"DataArray" => {
                let a = attributes(&e).map_err(bad)?;
                let name = a.get("Name").cloned().unwrap_or_default();
                if a.get("format").map(String::as_str) != Some("appended") {
                    return Err(bad(format!("array {name:?} is not appended")));
                }
                let offset = a
                    .get("offset")
                    .and_then(|o| o.parse().ok())
                    .ok_or_else(|| bad(format!("array {name:?} has no offset")))?;
                let components = a
                    .get("NumberOfComponents")
                    .and_then(|o| o.parse().ok())
                    .unwrap_or(1);
                let ty = a.get("type").cloned().unwrap_or_default();
                arrays.insert(
                    name,
                    ArrayRef {
                        ty,
                        components,
                        offset,
                    },
                );
            }
            Ok(_) => {}
            Err(e) => return Err(bad(e.to_string())),
        }
    }
    let block = |name: &str, ty: &str, width: usize| -> Result<(&[u8], usize), ReportError> {
        let a = arrays
            .get(name)
            .ok_or_else(|| bad(format!("no {name:?} array")))?;
        if a.ty != ty {
            return Err(bad(format!("array {name:?} is {}, expected {ty}", a.ty)));
        }
        let head = data
            .get(a.offset..a.offset + 8)
            .ok_or_else(|| bad(format!("array {name:?} starts past the end")))?;
        let len = u64::from_le_bytes(head.try_into().unwrap_or([0; 8])) as usize;
        let body = data
            .get(a.offset + 8..a.offset + 8 + len)
            .ok_or_else(|| bad(format!("array {name:?} ends past the end of the file")))?;
        if !len.is_multiple_of(width) {
            return Err(bad(format!("array {name:?}: {len} bytes")));
        }
        Ok((body, a.components))
    };
    let f64s = |b: &[u8]| -> Vec<f64> {
        b.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect()
    };
    let i64s = |b: &[u8]| -> Vec<i64> {
        b.chunks_exact(8)
            .map(|c| i64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect()
    };
    let (pts, comps) = block("Points", "Float64", 8)?;
    if comps != 3 {
        return Err(bad(format!("Points have {comps} components")));
    }
    let points: Vec<[f64; 3]> = f64s(pts)
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    let connectivity = i64s(block("connectivity", "Int64", 8)?.0);
    let offsets = i64s(block("offsets", "Int64", 8)?.0);
    let types = block("types", "UInt8", 1)?.0.to_vec();
    let i32s = |b: &[u8]| -> Vec<i32> {
        b.chunks_exact(4)
            .map(|c| i32::from_le_bytes(c.try_into().unwrap_or([0; 4])))
            .collect()
    };
    let part = i32s(block("part", "Int32", 4)?.0);
    let body = i32s(block("body", "Int32", 4)?.0);
    let (disp, dcomps) = block("displacement", "Float64", 8)?;
    let disp = f64s(disp);
    let n = types.len();
    if offsets.len() != n
        || part.len() != n
        || body.len() != n
        || dcomps != 3
        || disp.len() != points.len() * 3
    {
        return Err(bad(format!(
            "array lengths disagree: {n} cell types, {} offsets, {} part, {} body values; {} points, {} displacement values",
            offsets.len(),
            part.len(),
            body.len(),
            points.len(),
            disp.len()
        )));
    }
    let mut frame = Frame {
        time,
        points,
        ..Frame::default()
    };
    // FE faces per body: sorted node key → (count, the face as written).
    let mut fe_faces: HashMap<(i32, Vec<u32>), (usize, Vec<u32>)> = HashMap::new();
    let mut start = 0usize;
    let np = frame.points.len();
    for c in 0..n {
        let end =
            usize::try_from(offsets[c]).map_err(|_| bad(format!("cell {c}: negative offset")))?;
        let nodes = connectivity.get(start..end).ok_or_else(|| {
            bad(format!(
                "cell {c}: offsets out of order or past the connectivity"
            ))
        })?;
        let nodes: Vec<u32> = nodes
            .iter()
            .map(|&i| u32::try_from(i).ok().filter(|&i| (i as usize) < np))
            .collect::<Option<_>>()
            .ok_or_else(|| bad(format!("cell {c} refers to a point that does not exist")))?;
        start = end;
        let part =
            Part::from_code(part[c]).ok_or_else(|| bad(format!("cell {c}: part {}", part[c])))?;
        if part == Part::Muscle {
            for face in cell_faces(types[c])
                .ok_or_else(|| bad(format!("cell {c}: VTK type {}", types[c])))?
            {
                let f: Vec<u32> = face
                    .iter()
                    .map(|&k| nodes.get(k).copied())
                    .collect::<Option<_>>()
                    .ok_or_else(|| {
                        bad(format!("cell {c}: too few nodes for VTK type {}", types[c]))
                    })?;
                let mut key = f.clone();
                key.sort_unstable();
                fe_faces.entry((body[c], key)).or_insert((0, f)).0 += 1;
            }
        } else {
            if types[c] != 5 || nodes.len() != 3 {
                return Err(bad(format!(
                    "cell {c}: a surface cell that is not a triangle"
                )));
            }
            frame
                .layers
                .entry(part)
                .or_default()
                .push([nodes[0], nodes[1], nodes[2]]);
        }
    }
    let mut boundary: Vec<_> = fe_faces
        .into_iter()
        .filter(|(_, (count, _))| *count == 1)
        .collect();
    // Deterministic order (the map's is not).
    boundary.sort_unstable_by(|a, b| a.0.cmp(&b.0));
    let muscles = frame.layers.entry(Part::Muscle).or_default();
    for (_, (_, f)) in boundary {
        for k in 1..f.len() - 1 {
            muscles.push([f[0], f[k], f[k + 1]]);
        }
    }
    // RMS displacement of the physics skin.
    let mut used = vec![false; np];
    for t in frame.triangles(Part::Skin) {
        for &v in t {
            used[v as usize] = true;
        }
    }
    let (mut sum, mut count) = (0.0, 0usize);
    for (i, _) in used.iter().enumerate().filter(|(_, u)| **u) {
        sum += disp[3 * i].powi(2) + disp[3 * i + 1].powi(2) + disp[3 * i + 2].powi(2);
        count += 1;
    }
    frame.skin_rms_displacement = if count > 0 {
        (sum / count as f64).sqrt()
    } else {
        0.0
    };
    Ok(frame)
}

/// The faces of a VTK cell type in VTK node order (tet 10, hexahedron 12, wedge 13).
fn cell_faces(vtk_type: u8) -> Option<&'static [&'static [usize]]> {
    const TET: &[&[usize]] = &[&[0, 2, 1], &[0, 1, 3], &[1, 2, 3], &[0, 3, 2]];
    const HEX: &[&[usize]] = &[
        &[0, 3, 2, 1],
        &[4, 5, 6, 7],
        &[0, 1, 5, 4],
        &[1, 2, 6, 5],
        &[2, 3, 7, 6],
        &[3, 0, 4, 7],
    ];
    const WEDGE: &[&[usize]] = &[
        &[0, 1, 2],
        &[3, 5, 4],
        &[0, 3, 4, 1],
        &[1, 4, 5, 2],
        &[2, 5, 3, 0],
    ];
    match vtk_type {
        10 => Some(TET),
        12 => Some(HEX),
        13 => Some(WEDGE),
        _ => None,
    }
}

fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack.windows(needle.len()).position(|w| w == needle)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nape_record::vtu::{CellValues, Grid, PvdIndex, VTK_TRIANGLE};

    /// A frame with one skin triangle and two tets of one FE body sharing a face.
    fn write_sample(dir: &Path) -> PathBuf {
        let mut g = Grid::new();
        let b = g.add_points(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
        g.add_cell(VTK_TRIANGLE, b, &[0, 1, 2]);
        let t = g.add_points(&[
            [0.0; 3],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ]);
        g.add_cell(10, t, &[0, 1, 2, 3]);
        g.add_cell(10, t, &[0, 2, 1, 4]);
        g.cell_data
            .push(("part".into(), CellValues::I32(vec![0, 1, 1])));
        g.cell_data
            .push(("body".into(), CellValues::I32(vec![-1, 0, 0])));
        let mut disp = vec![0.0; 8 * 3];
        disp[0] = 3.0; // skin point 0 moved 3 m along x
        g.point_data.push(("displacement".into(), 3, disp));
        let mut pvd = PvdIndex::new(&dir.join("frames.pvd"));
        pvd.write_frame(0.25, "frames/f.vtu", &g).expect("write");
        dir.join("frames.pvd")
    }

    #[test]
    fn reads_a_recorded_frame_and_keeps_only_the_fe_boundary() {
        let dir = tempfile::tempdir().expect("tempdir");
        std::fs::create_dir_all(dir.path().join("frames")).expect("mkdir");
        let pvd = write_sample(dir.path());
        let frames = read_pvd(&pvd).expect("pvd");
        assert_eq!(frames.len(), 1);
        assert_eq!(frames[0].0, 0.25);
        let f = read_frame(&frames[0].1, frames[0].0).expect("frame");
        assert_eq!(f.points.len(), 8);
        assert_eq!(f.triangles(Part::Skin), &[[0, 1, 2]]);
        // Two tets, 8 faces, the shared one dropped: 6 boundary triangles.
        assert_eq!(f.triangles(Part::Muscle).len(), 6);
        assert!(f.triangles(Part::Bone).is_empty());
        // RMS over the 3 skin points: sqrt(9 / 3).
        assert!((f.skin_rms_displacement - 3f64.sqrt()).abs() < 1e-12);
        let (lo, hi) = f.bounds(Part::Skin).expect("bounds");
        assert_eq!((lo, hi), ([0.0; 3], [1.0, 1.0, 0.0]));
    }

    #[test]
    fn a_truncated_frame_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        std::fs::create_dir_all(dir.path().join("frames")).expect("mkdir");
        write_sample(dir.path());
        let path = dir.path().join("frames/f.vtu");
        let bytes = std::fs::read(&path).expect("read");
        std::fs::write(&path, &bytes[..bytes.len() - 40]).expect("write");
        let e = read_frame(&path, 0.0).expect_err("truncated").to_string();
        assert!(e.contains("f.vtu"), "{e}");
        std::fs::write(&path, b"not a vtu").expect("write");
        assert!(read_frame(&path, 0.0).is_err());
    }
}
