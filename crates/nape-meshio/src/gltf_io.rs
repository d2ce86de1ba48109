//! glTF 2.0 (`.gltf` with embedded or external buffers, and `.glb`) through the `gltf` crate
//! for the JSON document and its validation. The GLB container, buffer loading and accessor
//! decoding are done here with checked arithmetic, so that hostile offsets, lengths and counts
//! become errors instead of panics or huge allocations.

use std::path::{Path, PathBuf};

use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;
use gltf::{Accessor, Document, Semantic};
use nalgebra::{Matrix4, Point3};
use nape_mesh::{Point, SurfaceMesh};

use crate::MeshError;
use crate::text::Source;

/// How many times over its buffers' vertices a file may instance meshes.
const AMPLIFICATION: usize = 64;

/// A loaded document: the JSON tree and each buffer's bytes.
struct Loaded {
    doc: Document,
    buffers: Vec<Vec<u8>>,
}

/// Reads a little-endian `u32` at `at`.
fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    let b: [u8; 4] = bytes.get(at..at.checked_add(4)?)?.try_into().ok()?;
    Some(u32::from_le_bytes(b))
}

/// Splits a GLB container into its JSON chunk and optional binary chunk.
fn split_glb<'b>(bytes: &'b [u8], src: &Source) -> Result<(&'b [u8], Option<&'b [u8]>), MeshError> {
    if bytes.len() < 20 {
        return Err(src.whole(format!(
            "{} bytes is too short for a GLB file (12-byte header and a chunk header)",
            bytes.len()
        )));
    }
    let version = u32_at(bytes, 4).unwrap_or(0);
    if version != 2 {
        return Err(src.whole(format!("GLB version {version}; only glTF 2.0 is supported")));
    }
    let declared = u32_at(bytes, 8).unwrap_or(0) as usize;
    if declared > bytes.len() {
        return Err(src.whole(format!(
            "the GLB header declares {declared} bytes, but the file has {} (truncated file?)",
            bytes.len()
        )));
    }
    if declared < 20 {
        return Err(src.whole(format!(
            "the GLB header declares an impossible length of {declared} bytes"
        )));
    }
    let body = &bytes[..declared];
    let mut at = 12usize;
    let mut json = None;
    let mut bin = None;
    while at < body.len() {
        let (Some(length), Some(kind)) = (u32_at(body, at), body.get(at + 4..at + 8)) else {
            return Err(src.whole(format!("truncated GLB chunk header at byte {at}")));
        };
        let start = at + 8;
        let end = start.checked_add(length as usize).filter(|&e| e <= body.len()).ok_or_else(|| {
            src.whole(format!(
                "GLB chunk at byte {at} declares {length} bytes, but only {} remain (truncated file?)",
                body.len() - start
            ))
        })?;
        let data = &body[start..end];
        match kind {
            b"JSON" if json.is_none() => json = Some(data),
            b"BIN\0" if json.is_some() && bin.is_none() => bin = Some(data),
            b"JSON" | b"BIN\0" => {
                return Err(src.whole(format!("unexpected GLB chunk order at byte {at}")));
            }
            _ if json.is_none() => {
                return Err(src.whole("the first GLB chunk is not the JSON chunk"));
            }
            _ => {} // Unknown chunks after JSON are ignored, as the specification says.
        }
        // Chunks are padded to four bytes.
        at = end.checked_add(3).map_or(usize::MAX, |e| e & !3);
    }
    let json = json.ok_or_else(|| src.whole("the GLB file has no JSON chunk"))?;
    Ok((json, bin))
}

/// Decodes `%XX` escapes of a relative URI.
fn percent_decode(uri: &str) -> Option<String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = std::str::from_utf8(bytes.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// Parses the document and loads every buffer it declares.
fn load(bytes: &[u8], src: &Source) -> Result<Loaded, MeshError> {
    if bytes.is_empty() {
        return Err(src.whole("the file is empty"));
    }
    let glb = bytes.starts_with(b"glTF");
    let (json, blob) = if glb {
        split_glb(bytes, src)?
    } else {
        (bytes, None)
    };
    let root = gltf::json::Root::from_slice(json).map_err(|e| {
        let line = (!glb && e.line() > 0).then_some(e.line());
        let chunk = if glb { " in the GLB JSON chunk" } else { "" };
        src.error(line, format!("invalid glTF JSON{chunk}: {e}"))
    })?;
    // The crate's validation indexes the POSITION accessor before checking that it exists.
    for (mi, mesh) in root.meshes.iter().enumerate() {
        for (pi, prim) in mesh.primitives.iter().enumerate() {
            let positions = gltf::json::validation::Checked::Valid(Semantic::Positions);
            if let Some(index) = prim.attributes.get(&positions)
                && index.value() >= root.accessors.len()
            {
                return Err(src.whole(format!(
                    "mesh {mi} primitive {pi}: POSITION names accessor {}, but the file has \
                     only {} accessors",
                    index.value(),
                    root.accessors.len()
                )));
            }
        }
    }
    // Validate as the crate does, but tolerate missing POSITION `min`/`max` (required by the
    // specification, omitted by some exporters, and not needed here).
    let mut problems: Vec<String> = Vec::new();
    {
        use gltf::json::validation::{Error, Validate};
        root.validate(&root, gltf::json::Path::new, &mut |path, error| {
            let path = path().to_string();
            let bounds = path.ends_with(".min") || path.ends_with(".max");
            if !(error == Error::Missing && bounds) {
                problems.push(format!("{path}: {error}"));
            }
        });
    }
    if !problems.is_empty() {
        let more = problems.len().saturating_sub(3);
        let more = if more > 0 {
            format!(" (and {more} more)")
        } else {
            String::new()
        };
        problems.truncate(3);
        return Err(src.whole(format!(
            "invalid glTF document: {}{more}",
            problems.join("; ")
        )));
    }
    let doc = Document::from_json_without_validation(root);
    let base = src.path.parent().unwrap_or(Path::new(""));
    let mut buffers = Vec::new();
    for buffer in doc.buffers() {
        let i = buffer.index();
        let want = buffer.length();
        let data: Vec<u8> = match buffer.source() {
            gltf::buffer::Source::Bin => blob
                .ok_or_else(|| {
                    src.whole(format!(
                        "buffer {i} refers to the GLB binary chunk, but there is none"
                    ))
                })?
                .to_vec(),
            gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                gltf::buffer::Data::from_source(buffer.source(), None)
                    .map_err(|e| {
                        let e = e.to_string();
                        let e = e.trim_end_matches('.');
                        src.whole(format!("buffer {i}: cannot decode its data URI: {e}"))
                    })?
                    .0
            }
            gltf::buffer::Source::Uri(uri) => {
                let relative = uri
                    .strip_prefix("file://")
                    .or(uri.strip_prefix("file:"))
                    .unwrap_or(uri);
                if relative.contains(':') && !relative.starts_with('/') {
                    return Err(src.whole(format!("buffer {i}: unsupported URI {uri:?}")));
                }
                let decoded = percent_decode(relative)
                    .ok_or_else(|| src.whole(format!("buffer {i}: malformed URI {uri:?}")))?;
                let file: PathBuf = base.join(decoded);
                read_prefix(&file, want).map_err(|e| {
                    src.whole(format!("buffer {i}: cannot read {}: {e}", file.display()))
                })?
            }
        };
        if data.len() < want {
            return Err(src.whole(format!(
                "buffer {i} declares {want} bytes, but its data has only {} (truncated?)",
                data.len()
            )));
        }
        buffers.push(data);
    }
    Ok(Loaded { doc, buffers })
}

/// The first `len` bytes of a file (never more, whatever the file's size).
fn read_prefix(path: &Path, len: usize) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let file = std::fs::File::open(path)?;
    let mut data = Vec::new();
    file.take(len as u64).read_to_end(&mut data)?;
    Ok(data)
}

/// The bytes, element size and stride of an accessor, all bounds checked.
struct View<'b> {
    data: &'b [u8],
    stride: usize,
    count: usize,
}

impl View<'_> {
    /// The bytes of element `k`.
    fn element(&self, k: usize, size: usize) -> &[u8] {
        let at = k * self.stride;
        &self.data[at..at + size]
    }
}

/// Checks an accessor against its buffer view and buffer and returns its bytes.
fn accessor_view<'b>(
    acc: &Accessor,
    buffers: &'b [Vec<u8>],
    what: &str,
    src: &Source,
) -> Result<View<'b>, MeshError> {
    let i = acc.index();
    if acc.sparse().is_some() {
        return Err(src.whole(format!(
            "{what} accessor {i} is sparse, which nape does not read"
        )));
    }
    let view = acc
        .view()
        .ok_or_else(|| src.whole(format!("{what} accessor {i} has no bufferView")))?;
    let elem = acc.data_type().size() * acc.dimensions().multiplicity();
    let stride = view.stride().unwrap_or(elem);
    if stride < elem {
        return Err(src.whole(format!(
            "buffer view {} has a stride of {stride} bytes, less than accessor {i}'s {elem}-byte elements",
            view.index()
        )));
    }
    let buffer = buffers.get(view.buffer().index()).ok_or_else(|| {
        src.whole(format!(
            "buffer view {} names a missing buffer",
            view.index()
        ))
    })?;
    let view_end = view
        .offset()
        .checked_add(view.length())
        .filter(|&e| e <= buffer.len())
        .ok_or_else(|| {
            src.whole(format!(
                "buffer view {} (bytes {}..+{}) lies outside buffer {} of {} bytes",
                view.index(),
                view.offset(),
                view.length(),
                view.buffer().index(),
                buffer.len()
            ))
        })?;
    let view_data = &buffer[view.offset()..view_end];
    let count = acc.count();
    if count == 0 {
        return Ok(View {
            data: &[],
            stride,
            count,
        });
    }
    let needed = (count - 1)
        .checked_mul(stride)
        .and_then(|n| n.checked_add(elem))
        .and_then(|n| n.checked_add(acc.offset()));
    match needed {
        Some(n) if n <= view_data.len() => Ok(View {
            data: &view_data[acc.offset()..n],
            stride,
            count,
        }),
        _ => Err(src.whole(format!(
            "{what} accessor {i} ({count} elements of {elem} bytes, stride {stride}, offset {}) \
             needs more than the {} bytes of buffer view {}",
            acc.offset(),
            view_data.len(),
            view.index()
        ))),
    }
}

/// Reads a POSITION accessor (VEC3 of float).
fn read_positions(
    acc: &Accessor,
    buffers: &[Vec<u8>],
    src: &Source,
) -> Result<Vec<[f32; 3]>, MeshError> {
    if acc.data_type() != DataType::F32 || acc.dimensions() != Dimensions::Vec3 {
        return Err(src.whole(format!(
            "POSITION accessor {} is {:?} of {:?}; nape reads VEC3 of FLOAT",
            acc.index(),
            acc.dimensions(),
            acc.data_type()
        )));
    }
    let view = accessor_view(acc, buffers, "POSITION", src)?;
    Ok((0..view.count)
        .map(|k| {
            let e = view.element(k, 12);
            let f = |o: usize| f32::from_le_bytes([e[o], e[o + 1], e[o + 2], e[o + 3]]);
            [f(0), f(4), f(8)]
        })
        .collect())
}

/// Reads an index accessor (SCALAR of unsigned byte, short or int).
fn read_indices(acc: &Accessor, buffers: &[Vec<u8>], src: &Source) -> Result<Vec<u32>, MeshError> {
    let size = match acc.data_type() {
        DataType::U8 => 1,
        DataType::U16 => 2,
        DataType::U32 => 4,
        other => {
            return Err(src.whole(format!(
                "index accessor {} has component type {other:?}; indices must be unsigned",
                acc.index()
            )));
        }
    };
    if acc.dimensions() != Dimensions::Scalar {
        return Err(src.whole(format!("index accessor {} is not SCALAR", acc.index())));
    }
    let view = accessor_view(acc, buffers, "index", src)?;
    Ok((0..view.count)
        .map(|k| {
            let e = view.element(k, size);
            match size {
                1 => u32::from(e[0]),
                2 => u32::from(u16::from_le_bytes([e[0], e[1]])),
                _ => u32::from_le_bytes([e[0], e[1], e[2], e[3]]),
            }
        })
        .collect())
}

/// A node's local transform in f64.
fn local_matrix(node: &gltf::Node) -> Matrix4<f64> {
    let m = node.transform().matrix();
    // glTF matrices are column-major: m[column][row].
    Matrix4::from_fn(|r, c| f64::from(m[c][r]))
}

/// The group name of a node: its own name, else its mesh's, else `mesh<index>`.
fn group_name(node: &gltf::Node, mesh: &gltf::Mesh) -> String {
    match (node.name(), mesh.name()) {
        (Some(n), _) if !n.trim().is_empty() => n.trim().to_string(),
        (_, Some(m)) if !m.trim().is_empty() => m.trim().to_string(),
        _ => format!("mesh{}", mesh.index()),
    }
}

/// What [`walk`] found.
struct Walked {
    mesh: SurfaceMesh,
    /// Every name a group selection may use: node group names and mesh names.
    names: Vec<String>,
    /// Whether any node matched the requested group.
    matched: bool,
}

/// Walks the default scene (or the first one, or every root node when there are no scenes),
/// keeping the primitives of nodes that match `group` (all when `None`).
fn walk(loaded: &Loaded, group: Option<&str>, src: &Source) -> Result<Walked, MeshError> {
    let doc = &loaded.doc;
    let roots: Vec<gltf::Node> = match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(scene) => scene.nodes().collect(),
        None => {
            let mut is_child = vec![false; doc.nodes().len()];
            for node in doc.nodes() {
                for child in node.children() {
                    is_child[child.index()] = true;
                }
            }
            doc.nodes().filter(|n| !is_child[n.index()]).collect()
        }
    };
    let mut out = Walked {
        mesh: SurfaceMesh::new(),
        names: Vec::new(),
        matched: false,
    };
    let mut visited = vec![false; doc.nodes().len()];
    let mut stack: Vec<(gltf::Node, Matrix4<f64>)> = roots
        .into_iter()
        .rev()
        .map(|n| (n, Matrix4::identity()))
        .collect();
    let mut skipped_modes = 0usize;
    // Nodes may reuse a mesh (instancing); cap the output so that a small file cannot ask for
    // an unbounded number of vertices.
    let buffered: usize = loaded.buffers.iter().map(Vec::len).sum();
    let budget = (buffered / 12)
        .max(1 << 16)
        .saturating_mul(AMPLIFICATION)
        .min(u32::MAX as usize);
    while let Some((node, parent)) = stack.pop() {
        let ni = node.index();
        if std::mem::replace(&mut visited[ni], true) {
            return Err(src.whole(format!(
                "node {ni} is reached twice; the node hierarchy must be a tree"
            )));
        }
        let world = parent * local_matrix(&node);
        if world.iter().any(|v| !v.is_finite()) {
            return Err(src.whole(format!("node {ni} has a non-finite transform")));
        }
        for child in node.children().collect::<Vec<_>>().into_iter().rev() {
            stack.push((child, world));
        }
        let Some(mesh) = node.mesh() else { continue };
        let name = group_name(&node, &mesh);
        for n in [Some(name.as_str()), mesh.name()].into_iter().flatten() {
            if !out.names.iter().any(|e| e == n) {
                out.names.push(n.to_string());
            }
        }
        let wanted =
            group.is_none_or(|g| g == name || node.name() == Some(g) || mesh.name() == Some(g));
        if !wanted {
            continue;
        }
        out.matched = true;
        let g = out.mesh.group_index(&name);
        let flip = world.fixed_view::<3, 3>(0, 0).determinant() < 0.0;
        for prim in mesh.primitives() {
            let what = format!("mesh {} primitive {}", mesh.index(), prim.index());
            let mode = prim.mode();
            if !matches!(
                mode,
                Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
            ) {
                skipped_modes += 1;
                continue;
            }
            let acc = prim
                .get(&Semantic::Positions)
                .ok_or_else(|| src.whole(format!("{what} has no POSITION attribute")))?;
            let positions = read_positions(&acc, &loaded.buffers, src)?;
            let indices = match prim.indices() {
                Some(acc) => read_indices(&acc, &loaded.buffers, src)?,
                None => (0..positions.len() as u32).collect(),
            };
            if let Some(&bad) = indices.iter().find(|&&i| i as usize >= positions.len()) {
                return Err(src.whole(format!(
                    "{what} refers to vertex {bad}, but its POSITION accessor has only {} vertices",
                    positions.len()
                )));
            }
            let base = out.mesh.positions.len();
            if base + positions.len() > budget {
                return Err(src.whole(format!(
                    "the node tree instances its meshes into more than {budget} vertices, over \
                     {AMPLIFICATION} times what the file's buffers hold (a hostile node tree?)"
                )));
            }
            for (k, p) in positions.iter().enumerate() {
                let q = world.transform_point(&Point3::new(
                    f64::from(p[0]),
                    f64::from(p[1]),
                    f64::from(p[2]),
                ));
                if !(q.x.is_finite() && q.y.is_finite() && q.z.is_finite()) {
                    return Err(src.whole(format!(
                        "{what}: vertex {k} is not finite after node {ni}'s transform ({}, {}, {})",
                        p[0], p[1], p[2]
                    )));
                }
                out.mesh.positions.push(Point::new(q.x, q.y, q.z));
            }
            let base = base as u32;
            let mut push = |t: [u32; 3]| {
                let t = if flip { [t[0], t[2], t[1]] } else { t };
                out.mesh.push_face(&t.map(|i| i + base), g);
            };
            match mode {
                Mode::Triangles => {
                    if indices.len() % 3 != 0 {
                        return Err(src.whole(format!(
                            "{what} has {} indices, not a multiple of 3",
                            indices.len()
                        )));
                    }
                    indices
                        .chunks_exact(3)
                        .for_each(|t| push([t[0], t[1], t[2]]));
                }
                Mode::TriangleStrip => {
                    for (k, w) in indices.windows(3).enumerate() {
                        let t = if k % 2 == 0 {
                            [w[0], w[1], w[2]]
                        } else {
                            [w[1], w[0], w[2]]
                        };
                        // Repeated indices stitch strips together; they are not triangles.
                        if t[0] != t[1] && t[1] != t[2] && t[0] != t[2] {
                            push(t);
                        }
                    }
                }
                _ => {
                    for w in indices.get(1..).unwrap_or_default().windows(2) {
                        push([indices[0], w[0], w[1]]);
                    }
                }
            }
        }
    }
    if out.mesh.faces.is_empty() && (group.is_none() || out.matched) {
        let detail = if skipped_modes > 0 {
            format!(" ({skipped_modes} point or line primitives were skipped)")
        } else if doc.meshes().len() == 0 {
            " (the document has no meshes)".to_string()
        } else {
            " (no node of the scene has a mesh with triangles)".to_string()
        };
        return Err(src.whole(format!("no triangles{detail}")));
    }
    Ok(out)
}

/// Reads a glTF or GLB file, keeping only the nodes whose node or mesh name is `group`.
pub(crate) fn read(
    bytes: &[u8],
    src: &Source,
    group: Option<&str>,
) -> Result<SurfaceMesh, MeshError> {
    let loaded = load(bytes, src)?;
    let walked = walk(&loaded, group, src)?;
    match group {
        Some(g) if !walked.matched => Err(MeshError::NoSuchGroup {
            path: src.path_buf(),
            group: g.to_string(),
            available: walked.names,
        }),
        _ => Ok(walked.mesh),
    }
}

/// The names a group selection may use: node group names, then mesh names.
pub(crate) fn names(bytes: &[u8], src: &Source) -> Result<Vec<String>, MeshError> {
    let loaded = load(bytes, src)?;
    Ok(walk(&loaded, None, src)?.names)
}
