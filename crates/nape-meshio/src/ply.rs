//! PLY (ASCII, binary little and big endian) through `ply-rs-bw`, with the header checked
//! against the file size before any element is read.
//!
//! nape keeps group names in PLY as header comments `nape group <index> <name>` and, when
//! there is more than one group, a per-face `uint group` property; other readers ignore both.

use std::io::{Cursor, Write};

use nape_mesh::{Point, Polygon, SurfaceMesh};
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{
    Addable, ElementDef, Encoding, Header, PropertyAccess, PropertyAccessResult, PropertyDef,
    PropertyType, ScalarType,
};

use crate::text::Source;
use crate::{MeshError, PlyEncoding};

/// Prefix of the header comments that carry nape's group names.
const GROUP_COMMENT: &str = "nape group ";

/// A vertex element: only `x`, `y`, `z` are kept, of any scalar type.
#[derive(Default)]
struct PlyVertex {
    p: [f64; 3],
}

impl PlyVertex {
    fn set(&mut self, name: &str, v: f64) -> PropertyAccessResult {
        let axis = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return PropertyAccessResult::Ignored,
        };
        self.p[axis] = v;
        PropertyAccessResult::Set
    }
}

impl PropertyAccess for PlyVertex {
    fn new() -> Self {
        Self::default()
    }
    fn set_char(&mut self, name: &str, v: i8) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_uchar(&mut self, name: &str, v: u8) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_short(&mut self, name: &str, v: i16) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_ushort(&mut self, name: &str, v: u16) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_int(&mut self, name: &str, v: i32) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_uint(&mut self, name: &str, v: u32) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_float(&mut self, name: &str, v: f32) -> PropertyAccessResult {
        self.set(name, f64::from(v))
    }
    fn set_double(&mut self, name: &str, v: f64) -> PropertyAccessResult {
        self.set(name, v)
    }
    fn get_double(&self, name: &str) -> Option<f64> {
        match name {
            "x" => Some(self.p[0]),
            "y" => Some(self.p[1]),
            "z" => Some(self.p[2]),
            _ => None,
        }
    }
}

/// A face element: the corner list (any integer type) and nape's optional group index.
#[derive(Default)]
struct PlyFace {
    corners: Polygon,
    /// A corner index that is negative or does not fit `u32`.
    bad_index: Option<i64>,
    group: Option<i64>,
    /// For writing: the corners as the declared list type.
    out_u32: Vec<u32>,
    out_i32: Vec<i32>,
}

impl PlyFace {
    fn set_list(&mut self, name: &str, values: impl Iterator<Item = i64>) -> PropertyAccessResult {
        if !is_index_list(name) {
            return PropertyAccessResult::Ignored;
        }
        self.corners.clear();
        for v in values {
            match u32::try_from(v) {
                Ok(i) => self.corners.push(i),
                Err(_) => {
                    self.bad_index.get_or_insert(v);
                }
            }
        }
        PropertyAccessResult::Set
    }

    fn set_scalar(&mut self, name: &str, v: i64) -> PropertyAccessResult {
        if name == "group" {
            self.group = Some(v);
            PropertyAccessResult::Set
        } else {
            PropertyAccessResult::Ignored
        }
    }
}

/// Whether a face property name is the corner list.
fn is_index_list(name: &str) -> bool {
    name == "vertex_indices" || name == "vertex_index"
}

impl PropertyAccess for PlyFace {
    fn new() -> Self {
        Self::default()
    }
    fn set_char(&mut self, name: &str, v: i8) -> PropertyAccessResult {
        self.set_scalar(name, i64::from(v))
    }
    fn set_uchar(&mut self, name: &str, v: u8) -> PropertyAccessResult {
        self.set_scalar(name, i64::from(v))
    }
    fn set_short(&mut self, name: &str, v: i16) -> PropertyAccessResult {
        self.set_scalar(name, i64::from(v))
    }
    fn set_ushort(&mut self, name: &str, v: u16) -> PropertyAccessResult {
        self.set_scalar(name, i64::from(v))
    }
    fn set_int(&mut self, name: &str, v: i32) -> PropertyAccessResult {
        self.set_scalar(name, i64::from(v))
    }
    fn set_uint(&mut self, name: &str, v: u32) -> PropertyAccessResult {
        self.set_scalar(name, i64::from(v))
    }
    fn set_list_char(&mut self, name: &str, v: Vec<i8>) -> PropertyAccessResult {
        self.set_list(name, v.into_iter().map(i64::from))
    }
    fn set_list_uchar(&mut self, name: &str, v: Vec<u8>) -> PropertyAccessResult {
        self.set_list(name, v.into_iter().map(i64::from))
    }
    fn set_list_short(&mut self, name: &str, v: Vec<i16>) -> PropertyAccessResult {
        self.set_list(name, v.into_iter().map(i64::from))
    }
    fn set_list_ushort(&mut self, name: &str, v: Vec<u16>) -> PropertyAccessResult {
        self.set_list(name, v.into_iter().map(i64::from))
    }
    fn set_list_int(&mut self, name: &str, v: Vec<i32>) -> PropertyAccessResult {
        self.set_list(name, v.into_iter().map(i64::from))
    }
    fn set_list_uint(&mut self, name: &str, v: Vec<u32>) -> PropertyAccessResult {
        self.set_list(name, v.into_iter().map(i64::from))
    }
    fn get_uint(&self, name: &str) -> Option<u32> {
        (name == "group")
            .then(|| self.group.and_then(|g| u32::try_from(g).ok()))
            .flatten()
    }
    fn get_list_uint(&self, name: &str) -> Option<&[u32]> {
        is_index_list(name).then_some(self.out_u32.as_slice())
    }
    fn get_list_int(&self, name: &str) -> Option<&[i32]> {
        is_index_list(name).then_some(self.out_i32.as_slice())
    }
}

/// An element nape does not use: every property is read and dropped.
struct Skip;

impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

/// Size in bytes of a binary scalar.
fn scalar_size(t: &ScalarType) -> u64 {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

/// Whether a scalar type is an integer type.
fn is_integer(t: &ScalarType) -> bool {
    !matches!(t, ScalarType::Float | ScalarType::Double)
}

/// A `ply-rs-bw` error as a short message: its line prefix, nested details and trailing
/// periods removed.
fn crate_message(e: &ply_rs_bw::parser::ParseError) -> String {
    let text = e.to_string();
    let text = match (e.line(), text.strip_prefix("Line ")) {
        (Some(_), Some(rest)) => rest.split_once(": ").map_or(rest, |(_, m)| m).to_string(),
        _ => text,
    };
    let first = text.split("\n\t").next().unwrap_or_default();
    first.trim_end_matches('.').to_string()
}

/// The name of a scalar type as written in PLY headers.
fn type_name(t: &ScalarType) -> &'static str {
    match t {
        ScalarType::Char => "char",
        ScalarType::UChar => "uchar",
        ScalarType::Short => "short",
        ScalarType::UShort => "ushort",
        ScalarType::Int => "int",
        ScalarType::UInt => "uint",
        ScalarType::Float => "float",
        ScalarType::Double => "double",
    }
}

/// The one-based line `number` of `bytes`, without its line ending.
fn line_text(bytes: &[u8], number: usize) -> &[u8] {
    crate::text::Lines::new(bytes)
        .nth(number.saturating_sub(1))
        .map_or(&[], |(_, l)| l)
}

/// Why an ASCII element line could not be read: the first value that is not a number, or a
/// count mismatch.
fn ascii_line_problem(line: &[u8], def: &ElementDef) -> String {
    let values: Vec<&[u8]> = crate::text::tokens(line).collect();
    if let Some(bad) = values.iter().find(|v| {
        crate::text::parse_integer(v, "").is_err()
            && std::str::from_utf8(v)
                .ok()
                .and_then(|t| t.parse::<f64>().ok())
                .is_none()
    }) {
        return format!("expected a number, found {}", crate::text::show(bad));
    }
    let scalars = def
        .properties
        .values()
        .filter(|p| matches!(p.data_type, PropertyType::Scalar(_)));
    format!(
        "{} does not match the {} properties the header declares for element `{}` ({} scalars)",
        crate::text::show(line),
        def.properties.len(),
        def.name,
        scalars.count()
    )
}

/// Reads a PLY file.
pub(crate) fn read(bytes: &[u8], src: &Source) -> Result<SurfaceMesh, MeshError> {
    if bytes.is_empty() {
        return Err(src.whole("the file is empty"));
    }
    crate::text::reject_utf16(bytes, src, "PLY")?;
    if !bytes.starts_with(b"ply") {
        return Err(src.error(Some(1), "not a PLY file: it does not start with `ply`"));
    }
    let mut reader = Reader::new(Cursor::new(bytes));
    let header = Parser::<Skip>::new()
        .read_header(&mut reader)
        .map_err(|e| {
            let message = match e.line() {
                Some(line) if e.to_string().contains("Couldn't parse line") => format!(
                    "cannot parse line {} (expected `format`, `element`, `property`, \
                 `comment`, `obj_info` or `end_header`)",
                    crate::text::show(line_text(bytes, line))
                ),
                _ => crate_message(&e),
            };
            src.error(e.line(), format!("invalid PLY header: {message}"))
        })?;
    let header_end = reader.get_ref().position() as usize;
    let header_lines = bytes[..header_end.min(bytes.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count();
    let remaining = bytes.len().saturating_sub(header_end) as u64;
    let binary = header.encoding != Encoding::Ascii;

    // Check what nape needs, and that the file can hold what the header claims.
    let vertex = header
        .elements
        .get("vertex")
        .ok_or_else(|| src.whole("the header declares no `vertex` element"))?;
    for axis in ["x", "y", "z"] {
        match vertex.properties.get(axis).map(|p| &p.data_type) {
            Some(PropertyType::Scalar(_)) => {}
            Some(PropertyType::List(..)) => {
                return Err(src.whole(format!("vertex property `{axis}` is a list, not a number")));
            }
            None => return Err(src.whole(format!("the vertex element has no `{axis}` property"))),
        }
    }
    let face = header
        .elements
        .get("face")
        .ok_or_else(|| src.whole("the header declares no `face` element (a point cloud?)"))?;
    let list = face
        .properties
        .values()
        .find(|p| is_index_list(&p.name))
        .ok_or_else(|| src.whole("the face element has no `vertex_indices` list"))?;
    match &list.data_type {
        PropertyType::List(count, value) if is_integer(count) && is_integer(value) => {}
        other => {
            let shown = match other {
                PropertyType::List(c, v) => format!("list {} {}", type_name(c), type_name(v)),
                PropertyType::Scalar(t) => type_name(t).to_string(),
            };
            return Err(src.whole(format!(
                "face property `{}` has type `{shown}`; it must be a list of integers",
                list.name
            )));
        }
    }
    let mut needed: u64 = 0;
    for def in header.elements.values() {
        let per_element: u64 = def
            .properties
            .values()
            .map(|p| match (&p.data_type, binary) {
                (PropertyType::Scalar(t), true) => scalar_size(t),
                (PropertyType::List(count, _), true) => scalar_size(count),
                // At least one character and a separator per value in ASCII.
                (_, false) => 2,
            })
            .sum();
        if per_element == 0 && def.count > 0 {
            return Err(src.whole(format!(
                "element `{}` declares {} entries but no properties",
                def.name, def.count
            )));
        }
        needed = needed.saturating_add(per_element.saturating_mul(def.count as u64));
    }
    // The last ASCII line may lack its newline.
    let slack = u64::from(!binary);
    if needed > remaining + slack {
        return Err(src.whole(format!(
            "the header declares {} vertices and {} faces, which need at least {needed} bytes, \
             but only {remaining} bytes follow the header (truncated file or wrong counts)",
            vertex.count, face.count
        )));
    }
    if vertex.count > u32::MAX as usize {
        return Err(src.whole(format!(
            "{} vertices do not fit 32-bit indices",
            vertex.count
        )));
    }
    if face.count == 0 {
        return Err(src.whole(format!(
            "no faces: the header declares {} vertices and 0 faces",
            vertex.count
        )));
    }

    let mut vertices: Vec<PlyVertex> = Vec::new();
    let mut faces: Vec<PlyFace> = Vec::new();
    let mut first_line = header_lines;
    let mut vertex_line = 0;
    let mut face_line = 0;
    for def in header.elements.values() {
        let payload_error = |e: ply_rs_bw::parser::ParseError| {
            let eof = e.kind() == std::io::ErrorKind::UnexpectedEof;
            if binary || eof {
                let line = if binary { None } else { e.line() };
                let message = if eof {
                    format!(
                        "the file ends inside the {} `{}` elements the header declares \
                         (truncated file?)",
                        def.count, def.name
                    )
                } else {
                    crate_message(&e)
                };
                return src.error(line, format!("in element `{}`: {message}", def.name));
            }
            let line = e.line().unwrap_or(0);
            let problem = ascii_line_problem(line_text(bytes, line), def);
            src.error(e.line(), format!("in element `{}`: {problem}", def.name))
        };
        match def.name.as_str() {
            "vertex" => {
                vertex_line = first_line;
                vertices = Parser::<PlyVertex>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(payload_error)?;
            }
            "face" => {
                face_line = first_line;
                faces = Parser::<PlyFace>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(payload_error)?;
            }
            _ => {
                Parser::<Skip>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(payload_error)?;
            }
        }
        first_line += def.count;
    }
    // Where an element is, for messages: a line in ASCII, an index in binary.
    let at = |base: usize, k: usize| (!binary).then_some(base + k + 1);

    let mut mesh = SurfaceMesh::new();
    mesh.positions.reserve(vertices.len());
    for (k, v) in vertices.iter().enumerate() {
        if v.p.iter().any(|c| !c.is_finite()) {
            return Err(src.error(
                at(vertex_line, k),
                format!(
                    "vertex {k} has a non-finite coordinate ({}, {}, {})",
                    v.p[0], v.p[1], v.p[2]
                ),
            ));
        }
        mesh.positions.push(Point::new(v.p[0], v.p[1], v.p[2]));
    }
    let groups = group_table(&header);
    match &groups {
        Some(names) => {
            for name in names {
                mesh.groups.push(name.clone());
            }
        }
        None => mesh.groups.push(src.default_group()),
    }
    let n = mesh.positions.len();
    for (k, f) in faces.into_iter().enumerate() {
        if let Some(v) = f.bad_index {
            return Err(src.error(
                at(face_line, k),
                format!("face {k} has an invalid vertex index {v}"),
            ));
        }
        if f.corners.len() < 3 {
            return Err(src.error(
                at(face_line, k),
                format!(
                    "face {k} has {} corners; a polygon needs at least 3",
                    f.corners.len()
                ),
            ));
        }
        if let Some(&i) = f.corners.iter().find(|&&i| i as usize >= n) {
            return Err(src.error(
                at(face_line, k),
                format!("face {k} refers to vertex {i}, but only {n} vertices are defined"),
            ));
        }
        let group = match (&groups, f.group) {
            (Some(names), Some(g)) => match usize::try_from(g) {
                Ok(g) if g < names.len() => g as u32,
                _ => {
                    return Err(src.error(
                        at(face_line, k),
                        format!(
                            "face {k} is in group {g}, but the header names {} groups",
                            names.len()
                        ),
                    ));
                }
            },
            _ => 0,
        };
        mesh.faces.push(f.corners);
        mesh.face_groups.push(group);
    }
    // Drop groups no face uses (a table without a per-face property names only group 0).
    if mesh.groups.len() > 1 {
        let mut used = vec![false; mesh.groups.len()];
        mesh.face_groups
            .iter()
            .for_each(|&g| used[g as usize] = true);
        if used.iter().any(|u| !u) {
            let mut map = vec![0u32; used.len()];
            let mut kept = Vec::new();
            for (g, name) in mesh.groups.iter().enumerate() {
                if used[g] {
                    map[g] = kept.len() as u32;
                    kept.push(name.clone());
                }
            }
            mesh.groups = kept;
            mesh.face_groups
                .iter_mut()
                .for_each(|g| *g = map[*g as usize]);
        }
    }
    Ok(mesh)
}

/// The group names from nape's header comments, in index order, if there are any and they
/// number `0..n` without gaps.
fn group_table(header: &Header) -> Option<Vec<String>> {
    let mut entries: Vec<(usize, String)> = header
        .comments
        .iter()
        .filter_map(|c| {
            let rest = c.trim_start().strip_prefix(GROUP_COMMENT)?;
            let (index, name) = rest.split_once(' ').unwrap_or((rest, ""));
            Some((index.parse().ok()?, name.trim().to_string()))
        })
        .collect();
    if entries.is_empty() {
        return None;
    }
    entries.sort_by_key(|e| e.0);
    let contiguous = entries
        .iter()
        .enumerate()
        .all(|(i, e)| e.0 == i && !e.1.is_empty());
    contiguous.then(|| entries.into_iter().map(|e| e.1).collect())
}

/// Writes `mesh` as PLY: `double` coordinates in metres, faces as `vertex_indices` lists, and
/// nape's group comments (plus a per-face `group` when there are several groups).
pub(crate) fn write(
    out: &mut impl Write,
    mesh: &SurfaceMesh,
    encoding: PlyEncoding,
) -> std::io::Result<()> {
    let (order, remap) = crate::used_groups_in_order(mesh);
    let mut header = Header::new();
    header.encoding = match encoding {
        PlyEncoding::Ascii => Encoding::Ascii,
        PlyEncoding::BinaryLittleEndian => Encoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian => Encoding::BinaryBigEndian,
    };
    header
        .comments
        .push("written by nape; units: metres".to_string());
    for (i, &g) in order.iter().enumerate() {
        let name = crate::text::sanitize_name(&mesh.groups[g as usize]);
        header.comments.push(format!("{GROUP_COMMENT}{i} {name}"));
    }
    let mut vertex = ElementDef::new("vertex".to_string());
    vertex.count = mesh.vertex_count();
    for axis in ["x", "y", "z"] {
        vertex.properties.add(PropertyDef::new(
            axis.to_string(),
            PropertyType::Scalar(ScalarType::Double),
        ));
    }
    let count_type = if mesh.faces.iter().all(|f| f.len() <= 255) {
        ScalarType::UChar
    } else {
        ScalarType::UInt
    };
    let signed = mesh.vertex_count() <= i32::MAX as usize;
    let index_type = if signed {
        ScalarType::Int
    } else {
        ScalarType::UInt
    };
    let mut face = ElementDef::new("face".to_string());
    face.count = mesh.face_count();
    face.properties.add(PropertyDef::new(
        "vertex_indices".to_string(),
        PropertyType::List(count_type, index_type),
    ));
    let with_groups = order.len() > 1;
    if with_groups {
        face.properties.add(PropertyDef::new(
            "group".to_string(),
            PropertyType::Scalar(ScalarType::UInt),
        ));
    }
    let vertices: Vec<PlyVertex> = mesh
        .positions
        .iter()
        .map(|p| PlyVertex { p: [p.x, p.y, p.z] })
        .collect();
    let faces: Vec<PlyFace> = mesh
        .faces
        .iter()
        .zip(&mesh.face_groups)
        .map(|(f, &g)| PlyFace {
            group: with_groups.then(|| i64::from(remap[g as usize])),
            out_u32: if signed { Vec::new() } else { f.to_vec() },
            out_i32: if signed {
                f.iter().map(|&i| i as i32).collect()
            } else {
                Vec::new()
            },
            ..PlyFace::default()
        })
        .collect();
    header.elements.add(vertex.clone());
    header.elements.add(face.clone());
    ply_rs_bw::writer::Writer::<Skip>::new().write_header(out, &header)?;
    ply_rs_bw::writer::Writer::<PlyVertex>::new()
        .write_payload_of_element(out, &vertices, &vertex, &header)?;
    ply_rs_bw::writer::Writer::<PlyFace>::new()
        .write_payload_of_element(out, &faces, &face, &header)?;
    Ok(())
}
