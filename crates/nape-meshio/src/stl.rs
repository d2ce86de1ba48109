//! STL, ASCII and binary: a hand-written reader that validates the binary size and reports
//! ASCII line numbers, welding exact duplicate positions; binary output through `stl_io`.

use std::collections::HashMap;
use std::io::Write;

use nape_mesh::{Point, Polygon, SurfaceMesh};

use crate::MeshError;
use crate::text::{self, Lines, Source};

/// Bytes before the first triangle of a binary STL: an 80-byte header and a `u32` count.
const HEADER: usize = 84;
/// Bytes per binary triangle: normal, three corners (12 `f32`) and a 2-byte attribute.
const RECORD: usize = 50;

/// Welds positions that are bit-for-bit equal (with `-0` and `0` treated as equal).
struct Welder {
    index: HashMap<[u64; 3], u32>,
}

impl Welder {
    fn new() -> Self {
        Welder {
            index: HashMap::new(),
        }
    }

    /// The index of `p` in `mesh.positions`, appending it if it is new.
    fn index(&mut self, mesh: &mut SurfaceMesh, p: [f64; 3]) -> u32 {
        // Adding 0.0 turns -0.0 into +0.0 and leaves every other value alone.
        let key = p.map(|c| (c + 0.0).to_bits());
        *self.index.entry(key).or_insert_with(|| {
            mesh.positions.push(Point::new(p[0], p[1], p[2]));
            (mesh.positions.len() - 1) as u32
        })
    }
}

/// Whether the bytes start like ASCII STL (`solid`, case-insensitive, after optional blanks).
fn looks_ascii(bytes: &[u8]) -> bool {
    let t = text::strip_bom(bytes).trim_ascii_start();
    t.len() >= 5
        && t[..5].eq_ignore_ascii_case(b"solid")
        && t.get(5).is_none_or(|b| b.is_ascii_whitespace())
}

/// The triangle count a binary header claims, if the file is long enough to have one.
fn claimed_triangles(bytes: &[u8]) -> Option<u64> {
    let count: [u8; 4] = bytes.get(80..84)?.try_into().ok()?;
    Some(u64::from(u32::from_le_bytes(count)))
}

/// Reads an STL file (ASCII or binary, told apart by content).
pub(crate) fn read(bytes: &[u8], src: &Source) -> Result<SurfaceMesh, MeshError> {
    if bytes.is_empty() {
        return Err(src.whole("the file is empty"));
    }
    let claimed = claimed_triangles(bytes);
    let binary_size = claimed.map(|n| HEADER as u64 + RECORD as u64 * n);
    if binary_size == Some(bytes.len() as u64) {
        return read_binary(bytes, src);
    }
    let size_message = || match (claimed, binary_size) {
        (Some(n), Some(need)) => format!(
            "binary STL header claims {n} triangles, which take 84 + 50 × {n} = {need} bytes, \
             but the file has {} bytes ({})",
            bytes.len(),
            if (bytes.len() as u64) < need {
                "truncated file or corrupt header"
            } else {
                "trailing data or corrupt header"
            }
        ),
        _ => format!(
            "{} bytes is too short for a binary STL (its header alone is 84 bytes), and the \
             file does not start with `solid` as ASCII STL does",
            bytes.len()
        ),
    };
    text::reject_utf16(bytes, src, "ASCII STL")?;
    if looks_ascii(bytes) {
        match read_ascii(bytes, src) {
            Ok(mesh) => Ok(mesh),
            // A binary file whose free-form header happens to start with "solid".
            Err(_) if claimed.is_some() && bytes.iter().take(4096).any(|&b| b == 0) => {
                Err(src.whole(size_message()))
            }
            Err(e) => Err(e),
        }
    } else {
        Err(src.whole(size_message()))
    }
}

/// Reads a binary STL whose size was checked against its triangle count.
fn read_binary(bytes: &[u8], src: &Source) -> Result<SurfaceMesh, MeshError> {
    let records = &bytes[HEADER..];
    if records.is_empty() {
        return Err(src.whole("binary STL with no triangles"));
    }
    let mut mesh = SurfaceMesh::new();
    let group = mesh.group_index(&src.default_group());
    let mut welder = Welder::new();
    for (t, record) in records.chunks_exact(RECORD).enumerate() {
        let mut corners = [0u32; 3];
        for (c, slot) in corners.iter_mut().enumerate() {
            let mut p = [0.0f64; 3];
            for (axis, value) in p.iter_mut().enumerate() {
                let at = 12 + 12 * c + 4 * axis;
                let raw = [record[at], record[at + 1], record[at + 2], record[at + 3]];
                *value = f64::from(f32::from_le_bytes(raw));
            }
            if p.iter().any(|v| !v.is_finite()) {
                return Err(src.whole(format!(
                    "triangle {t} (byte offset {}) has a non-finite coordinate ({}, {}, {})",
                    HEADER + t * RECORD,
                    p[0],
                    p[1],
                    p[2]
                )));
            }
            *slot = welder.index(&mut mesh, p);
        }
        mesh.push_face(&corners, group);
    }
    Ok(mesh)
}

/// Where the ASCII reader is in the `solid`/`facet`/`loop` nesting.
#[derive(Clone, Copy, PartialEq)]
enum State {
    Outside,
    InSolid,
    InFacet,
    InLoop,
    AfterLoop,
}

/// Reads an ASCII STL file; several `solid`s become several groups.
fn read_ascii(bytes: &[u8], src: &Source) -> Result<SurfaceMesh, MeshError> {
    let mut mesh = SurfaceMesh::new();
    let mut welder = Welder::new();
    let mut state = State::Outside;
    let mut group = 0u32;
    let mut corners = Polygon::new();
    let mut facet_line = 0usize;
    let mut last_line = 0usize;
    for (number, line) in Lines::new(text::strip_bom(bytes)) {
        last_line = number;
        let mut toks = text::tokens(line);
        let Some(key) = toks.next() else { continue };
        let is = |word: &str| key.eq_ignore_ascii_case(word.as_bytes());
        let unexpected = |expected: &str| {
            src.at(
                number,
                format!("expected {expected}, found {}", text::show(key)),
            )
        };
        match state {
            State::Outside => {
                if !is("solid") {
                    return Err(unexpected("`solid`"));
                }
                let rest = text::trim(line).get(5..).unwrap_or_default();
                let name = text::name_text(rest);
                let name = if name.is_empty() {
                    src.default_group()
                } else {
                    name
                };
                group = mesh.group_index(&name);
                state = State::InSolid;
            }
            State::InSolid => {
                if is("endsolid") {
                    state = State::Outside;
                } else if is("facet") {
                    // The normal is recomputed from the corners downstream; only check it.
                    for tok in toks.skip(1) {
                        text::parse_coordinate(tok).map_err(|m| src.at(number, m))?;
                    }
                    facet_line = number;
                    state = State::InFacet;
                } else {
                    return Err(unexpected("`facet` or `endsolid`"));
                }
            }
            State::InFacet => {
                if !(is("outer") && toks.next().is_some_and(|t| t.eq_ignore_ascii_case(b"loop"))) {
                    return Err(unexpected("`outer loop`"));
                }
                corners.clear();
                state = State::InLoop;
            }
            State::InLoop => {
                if is("vertex") {
                    let mut p = [0.0; 3];
                    for (axis, slot) in p.iter_mut().enumerate() {
                        let tok = toks.next().ok_or_else(|| {
                            src.at(number, format!("vertex has {axis} coordinates; it needs 3"))
                        })?;
                        *slot = text::parse_coordinate(tok).map_err(|m| src.at(number, m))?;
                    }
                    let index = welder.index(&mut mesh, p);
                    corners.push(index);
                } else if is("endloop") {
                    if corners.len() < 3 {
                        return Err(src.at(
                            number,
                            format!("facet has {} vertices; it needs at least 3", corners.len()),
                        ));
                    }
                    mesh.faces.push(corners.clone());
                    mesh.face_groups.push(group);
                    state = State::AfterLoop;
                } else {
                    return Err(unexpected("`vertex` or `endloop`"));
                }
            }
            State::AfterLoop => {
                if !is("endfacet") {
                    return Err(unexpected("`endfacet`"));
                }
                state = State::InSolid;
            }
        }
    }
    match state {
        State::Outside if mesh.faces.is_empty() => Err(src.whole("ASCII STL with no facets")),
        State::Outside => Ok(mesh),
        State::InSolid => Err(src.at(
            last_line,
            "the file ends before `endsolid` (truncated file?)",
        )),
        _ => Err(src.at(
            last_line,
            format!(
                "the file ends inside the facet that starts at line {facet_line} (truncated file?)"
            ),
        )),
    }
}

/// Writes `mesh` as binary STL (triangulated, `f32` coordinates in metres, normals from the
/// corners) through `stl_io`.
pub(crate) fn write(out: &mut impl Write, mesh: &SurfaceMesh) -> std::io::Result<()> {
    let p = |i: u32| mesh.positions[i as usize];
    let triangles: Vec<stl_io::Triangle> = mesh
        .triangles()
        .map(|(t, _)| {
            let [a, b, c] = t.map(p);
            let n = (b - a).cross(&(c - a));
            let n = if n.norm() > 0.0 { n.normalize() } else { n };
            let v = |q: Point| stl_io::Vertex::new([q.x as f32, q.y as f32, q.z as f32]);
            stl_io::Triangle {
                normal: stl_io::Normal::new([n.x as f32, n.y as f32, n.z as f32]),
                vertices: [v(a), v(b), v(c)],
            }
        })
        .collect();
    stl_io::write_stl(out, triangles.iter())
}
