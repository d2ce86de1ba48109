//! Object File Format (OFF, with the COFF/NOFF/CNOFF/STOFF variants): a small hand parser.
//!
//! One vertex or face per line; `#` starts a comment; the header keyword may carry the counts
//! on the same line or be left out. Per-vertex colours, normals and texture coordinates and
//! per-face colours are skipped.

use nape_mesh::{Point, Polygon, SurfaceMesh};

use crate::MeshError;
use crate::text::{self, Lines, Source};

/// Content lines: comments cut, blank lines skipped, with their numbers.
fn content_lines(bytes: &[u8]) -> impl Iterator<Item = (usize, &[u8])> {
    Lines::new(bytes).filter_map(|(n, line)| {
        let line = match line.iter().position(|&b| b == b'#') {
            Some(i) => &line[..i],
            None => line,
        };
        let line = text::trim(line);
        (!line.is_empty()).then_some((n, line))
    })
}

/// Whether a token is an OFF header keyword (`OFF`, `COFF`, `NOFF`, `STOFF`, `4OFF`, ...).
fn is_header(tok: &[u8]) -> bool {
    tok.len() >= 3
        && tok.ends_with(b"OFF")
        && tok[..tok.len() - 3].iter().all(|b| b"STCN4n".contains(b))
}

/// Reads an OFF file.
pub(crate) fn read(bytes: &[u8], src: &Source) -> Result<SurfaceMesh, MeshError> {
    let bytes = text::strip_bom(bytes);
    if bytes.is_empty() {
        return Err(src.whole("the file is empty"));
    }
    text::reject_utf16(bytes, src, "OFF")?;
    let mut lines = content_lines(bytes);
    let Some((first_line, first)) = lines.next() else {
        return Err(src.whole("the file holds only comments and blank lines"));
    };
    let mut toks: Vec<&[u8]> = text::tokens(first).collect();
    let mut counts_line = first_line;
    if let Some(&key) = toks.first() {
        if is_header(key) {
            if key.contains(&b'4') || key.contains(&b'n') {
                return Err(src.at(
                    first_line,
                    format!(
                        "{} is a 4-D or n-D OFF variant; only 3-D OFF is supported",
                        text::show(key)
                    ),
                ));
            }
            toks.remove(0);
            if toks
                .first()
                .is_some_and(|t| t.eq_ignore_ascii_case(b"BINARY"))
            {
                return Err(src.at(first_line, "binary OFF is not supported; use ASCII OFF"));
            }
            if toks.is_empty() {
                let Some((n, line)) = lines.next() else {
                    return Err(src.at(
                        first_line,
                        "the file ends after the OFF header, before the counts",
                    ));
                };
                counts_line = n;
                toks = text::tokens(line).collect();
            }
        } else if text::parse_integer(key, "").is_err() {
            return Err(src.at(
                first_line,
                format!(
                    "expected the OFF header (`OFF`, `COFF`, `NOFF`, ...), found {}",
                    text::show(key)
                ),
            ));
        }
    }
    let count = |i: usize, what: &str| -> Result<usize, MeshError> {
        let tok = toks.get(i).ok_or_else(|| {
            src.at(
                counts_line,
                "expected the counts `vertices faces edges` after the header",
            )
        })?;
        let v = text::parse_integer(tok, what).map_err(|m| src.at(counts_line, m))?;
        usize::try_from(v).map_err(|_| src.at(counts_line, format!("{what} {v} is negative")))
    };
    let vertex_count = count(0, "a vertex count")?;
    let face_count = count(1, "a face count")?;
    if vertex_count > u32::MAX as usize {
        return Err(src.at(
            counts_line,
            format!("{vertex_count} vertices do not fit 32-bit indices"),
        ));
    }
    // Allocate by what the file can hold (a vertex line needs at least 6 bytes), not by the
    // claimed counts.
    let mut mesh = SurfaceMesh::new();
    mesh.positions.reserve(vertex_count.min(bytes.len() / 6));
    mesh.faces.reserve(face_count.min(bytes.len() / 8));
    let truncated = |what: &str, got: usize, want: usize| {
        src.whole(format!(
            "the file ends after {got} of the {want} {what} its header declares at line \
             {counts_line} (truncated file or wrong counts)"
        ))
    };
    for i in 0..vertex_count {
        let Some((n, line)) = lines.next() else {
            return Err(truncated("vertices", i, vertex_count));
        };
        let mut toks = text::tokens(line);
        let mut p = [0.0; 3];
        for (axis, slot) in p.iter_mut().enumerate() {
            let tok = toks
                .next()
                .ok_or_else(|| src.at(n, format!("vertex has {axis} coordinates; it needs 3")))?;
            *slot = text::parse_coordinate(tok).map_err(|m| src.at(n, m))?;
        }
        mesh.positions.push(Point::new(p[0], p[1], p[2]));
    }
    if face_count == 0 {
        return Err(src.at(
            counts_line,
            format!("no faces: the header declares {vertex_count} vertices and 0 faces"),
        ));
    }
    let group = mesh.group_index(&src.default_group());
    for i in 0..face_count {
        let Some((n, line)) = lines.next() else {
            return Err(truncated("faces", i, face_count));
        };
        let mut toks = text::tokens(line);
        let corners_tok = toks.next().unwrap_or_default();
        let corners =
            text::parse_integer(corners_tok, "a corner count").map_err(|m| src.at(n, m))?;
        if corners < 3 {
            return Err(src.at(
                n,
                format!("face has {corners} corners; a polygon needs at least 3"),
            ));
        }
        let mut face = Polygon::new();
        for k in 0..corners {
            let tok = toks.next().ok_or_else(|| {
                src.at(
                    n,
                    format!("face declares {corners} corners but lists only {k}"),
                )
            })?;
            let v = text::parse_integer(tok, "a vertex index").map_err(|m| src.at(n, m))?;
            match u32::try_from(v) {
                Ok(index) if (index as usize) < vertex_count => face.push(index),
                _ => {
                    return Err(src.at(
                        n,
                        format!(
                            "face refers to vertex {v}, but only {vertex_count} vertices are \
                             defined (OFF indices start at 0)"
                        ),
                    ));
                }
            }
        }
        mesh.push_face(&face, group);
    }
    Ok(mesh)
}
