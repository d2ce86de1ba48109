//! Wavefront OBJ: a hand-written reader (positions, polygons, groups) and writer.

use std::borrow::Cow;
use std::io::Write;

use nape_mesh::{Point, Polygon, SurfaceMesh};

use crate::MeshError;
use crate::text::{self, Exact, Lines, Source};

/// OBJ statements that carry nothing nape uses; they are skipped without comment.
const IGNORED: &[&[u8]] = &[
    b"vt",
    b"vn",
    b"vp",
    b"l",
    b"p",
    b"s",
    b"mg",
    b"usemtl",
    b"mtllib",
    b"usemap",
    b"maplib",
    b"bevel",
    b"c_interp",
    b"d_interp",
    b"lod",
    b"shadow_obj",
    b"trace_obj",
    b"ctech",
    b"stech",
    b"cstype",
    b"deg",
    b"bmat",
    b"step",
    b"curv",
    b"curv2",
    b"surf",
    b"parm",
    b"trim",
    b"hole",
    b"scrv",
    b"sp",
    b"end",
    b"con",
    b"call",
    b"csh",
    b"res",
];

/// Reads an OBJ file's vertex positions (in file units), polygons and groups.
pub(crate) fn read(bytes: &[u8], src: &Source) -> Result<SurfaceMesh, MeshError> {
    let bytes = text::strip_bom(bytes);
    if bytes.is_empty() {
        return Err(src.whole("the file is empty"));
    }
    text::reject_utf16(bytes, src, "OBJ")?;
    let mut mesh = SurfaceMesh::new();
    let mut group_name: String = src.default_group();
    let mut group: Option<u32> = None;
    // Faces naming a vertex not (yet) defined: checked once the whole file is read.
    let mut forward: Vec<(usize, i64)> = Vec::new();
    let mut unknown: Option<(usize, String)> = None;
    let mut unknown_count = 0usize;
    let mut corners = Polygon::new();

    let mut lines = Lines::new(bytes);
    while let Some((number, first)) = lines.next() {
        // A trailing backslash continues a statement on the next line.
        let mut line: Cow<[u8]> = Cow::Borrowed(first);
        while line.last() == Some(&b'\\') && !text::trim(&line).starts_with(b"#") {
            let mut joined = line.into_owned();
            joined.pop();
            joined.push(b' ');
            if let Some((_, next)) = lines.next() {
                joined.extend_from_slice(next);
            }
            line = Cow::Owned(joined);
        }
        let trimmed = text::trim(&line);
        if trimmed.is_empty() || trimmed[0] == b'#' {
            continue;
        }
        let key_end = trimmed
            .iter()
            .position(|b| b.is_ascii_whitespace())
            .unwrap_or(trimmed.len());
        let (key, rest) = trimmed.split_at(key_end);
        match key {
            b"v" => {
                let mut xyz = [0.0; 3];
                let mut toks = statement_tokens(rest);
                for (axis, slot) in xyz.iter_mut().enumerate() {
                    let tok = toks.next().ok_or_else(|| {
                        src.at(
                            number,
                            format!("vertex has {axis} coordinates; it needs x, y and z"),
                        )
                    })?;
                    *slot = text::parse_coordinate(tok).map_err(|m| src.at(number, m))?;
                }
                if mesh.positions.len() >= u32::MAX as usize {
                    return Err(src.at(number, "more than 4294967295 vertices"));
                }
                mesh.positions.push(Point::new(xyz[0], xyz[1], xyz[2]));
            }
            b"f" | b"fo" => {
                corners.clear();
                let defined = mesh.positions.len() as i64;
                for tok in statement_tokens(rest) {
                    let index_part = tok.split(|&b| b == b'/').next().unwrap_or(tok);
                    let v = text::parse_integer(index_part, "a vertex index")
                        .map_err(|m| src.at(number, m))?;
                    let zero_based = match v {
                        0 => {
                            return Err(src.at(number, "vertex index 0 (OBJ indices start at 1)"));
                        }
                        v if v > 0 => {
                            if v > defined {
                                forward.push((number, v));
                            }
                            v - 1
                        }
                        v => {
                            if -v > defined {
                                return Err(src.at(
                                    number,
                                    format!(
                                        "face refers to vertex {v} (relative), but only \
                                         {defined} vertices are defined before it"
                                    ),
                                ));
                            }
                            defined + v
                        }
                    };
                    let index = u32::try_from(zero_based).map_err(|_| {
                        src.at(number, format!("vertex index {v} does not fit in 32 bits"))
                    })?;
                    corners.push(index);
                }
                if corners.len() < 3 {
                    return Err(src.at(
                        number,
                        format!(
                            "face has {} corners; a polygon needs at least 3",
                            corners.len()
                        ),
                    ));
                }
                let g = *group.get_or_insert_with(|| mesh.group_index(&group_name));
                mesh.faces.push(corners.clone());
                mesh.face_groups.push(g);
            }
            b"g" | b"o" => {
                let name = text::name_text(rest);
                group_name = if name.is_empty() {
                    src.default_group()
                } else {
                    name
                };
                group = None;
            }
            _ if IGNORED.contains(&key) => {}
            _ if key.iter().all(|b| b.is_ascii_alphanumeric() || *b == b'_') => {
                unknown_count += 1;
                if unknown.is_none() {
                    unknown = Some((number, text::show(key)));
                }
            }
            _ => {
                return Err(src.at(
                    number,
                    format!(
                        "not an OBJ statement: {} (binary or corrupted data?)",
                        text::show(key)
                    ),
                ));
            }
        }
    }

    let count = mesh.positions.len() as i64;
    if let Some(&(line, v)) = forward.iter().find(|&&(_, v)| v > count) {
        return Err(src.at(
            line,
            format!("face refers to vertex {v}, but only {count} vertices are defined"),
        ));
    }
    if mesh.faces.is_empty() {
        let hint = match &unknown {
            Some((line, key)) => format!(
                " ({unknown_count} lines hold statements that are not OBJ, the first at line \
                 {line}: {key}; is this really an OBJ file?)"
            ),
            None => String::new(),
        };
        let what = if mesh.positions.is_empty() {
            "no vertices and no faces".to_string()
        } else {
            format!(
                "no faces: the file defines {} vertices but no `f` statements",
                count
            )
        };
        return Err(src.whole(format!("{what}{hint}")));
    }
    Ok(mesh)
}

/// Tokens of a statement up to an inline `#` comment.
fn statement_tokens(rest: &[u8]) -> impl Iterator<Item = &[u8]> {
    text::tokens(rest).take_while(|t| t[0] != b'#')
}

/// Writes `mesh` (positions in metres) as OBJ: a header comment, `v` lines with exact
/// round-trip numbers, then faces with a `g` line wherever the group changes.
pub(crate) fn write(out: &mut impl Write, mesh: &SurfaceMesh) -> std::io::Result<()> {
    write_with_comments(out, mesh, &[])
}

/// Like [`write`], with extra comment lines after the header line.
pub(crate) fn write_with_comments(
    out: &mut impl Write,
    mesh: &SurfaceMesh,
    comments: &[&str],
) -> std::io::Result<()> {
    writeln!(out, "# written by nape; units: metres")?;
    for c in comments {
        let clean: String = c
            .chars()
            .map(|ch| if ch.is_control() { ' ' } else { ch })
            .collect();
        writeln!(out, "# {}", clean.trim_end())?;
    }
    let used_groups = {
        let mut used = vec![false; mesh.groups.len()];
        for &g in &mesh.face_groups {
            used[g as usize] = true;
        }
        used.iter().filter(|&&u| u).count()
    };
    writeln!(
        out,
        "# {} vertices, {} faces, {} groups",
        mesh.vertex_count(),
        mesh.face_count(),
        used_groups
    )?;
    for p in &mesh.positions {
        writeln!(out, "v {} {} {}", Exact(p.x), Exact(p.y), Exact(p.z))?;
    }
    let mut current: Option<u32> = None;
    for (face, &g) in mesh.faces.iter().zip(&mesh.face_groups) {
        if current != Some(g) {
            writeln!(out, "g {}", text::sanitize_name(&mesh.groups[g as usize]))?;
            current = Some(g);
        }
        out.write_all(b"f")?;
        for &i in face {
            write!(out, " {}", u64::from(i) + 1)?;
        }
        out.write_all(b"\n")?;
    }
    Ok(())
}
