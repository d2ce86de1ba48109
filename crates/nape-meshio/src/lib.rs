//! Mesh file formats for nape: OBJ, STL, PLY, OFF and glTF in; OBJ, PLY and STL out.
//!
//! Every file declares its length unit ([`ReadOptions::units`]); readers multiply positions
//! by [`LengthUnit::metres`] (about the origin: nothing is ever moved) and return a
//! [`SurfaceMesh`] that passes [`SurfaceMesh::check`]. Every error names the file, and text
//! formats give the line:
//!
//! ```text
//! skin.obj:1204: face refers to vertex 13999, but only 13380 vertices are defined
//! ```
//!
//! # Formats and the choices behind them
//!
//! | format | read | write | how |
//! | --- | --- | --- | --- |
//! | OBJ | positions, polygons, `g`/`o` groups | yes | hand-written |
//! | STL | ASCII and binary | binary | hand-written reader, `stl_io` writer |
//! | PLY | ASCII, binary LE/BE | ASCII, binary LE/BE | `ply-rs-bw`, header checked first |
//! | OFF | OFF, COFF, NOFF, CNOFF, STOFF | no | hand-written |
//! | glTF | `.gltf` (data URIs, external `.bin`), `.glb` | no | `gltf` for the JSON document |
//!
//! - **OBJ** is read by a small hand parser rather than `tobj`: `tobj` reports no line numbers,
//!   and it splits each group into its own vertex list (so a surface shared by two groups
//!   loses its connectivity and vertex counts no longer match the file). The parser keeps one
//!   vertex list in file order, polygons as written (quads and n-gons are not triangulated),
//!   `v/vt/vn`, `v//vn` and negative (relative) indices, vertex lines with extra components
//!   (`w` or colours), `\` line continuations and inline `#` comments. `g` and `o` both
//!   start a group named by the rest of the line (so `o` names the group when no `g`
//!   follows); faces before any group go to a group named after the file stem. `vt`, `vn`,
//!   `usemtl`, `mtllib`, `s`, `l`, `p` and the free-form statements are skipped. Comments and
//!   group names may hold any bytes (names are decoded lossily); numeric fields must be
//!   numbers, and a statement keyword that is not ASCII is reported as binary data.
//! - **STL** is told apart by content: binary when the size is exactly `84 + 50 n` for the
//!   header's count `n`, else ASCII when it starts with `solid`. `stl_io` is not used to read:
//!   it picks ASCII for any file starting with `solid` (which many binary exporters write in
//!   the header), gives no line numbers, and treats `-0` and `0` as different positions.
//!   Exact duplicate positions are welded (STL has no indices); each ASCII `solid` becomes a
//!   group named after it.
//! - **PLY** uses `ply-rs-bw` (it parses all three encodings and every scalar type, caps its
//!   preallocations and reports line numbers). Before any element is read, the header's counts
//!   are checked against the bytes that follow it, so a header claiming billions of elements
//!   is rejected without allocating. Vertex `x`, `y`, `z` may be of any numeric type; faces are
//!   `vertex_indices` or `vertex_index` lists of any integer type.
//! - **OFF** is simple enough that a crate would not help: one vertex or face per line, `#`
//!   comments, counts on the header line or the next; allocations are bounded by file size.
//! - **glTF** uses the `gltf` crate to parse and validate the JSON document. The GLB container,
//!   buffer loading (data URIs are decoded by `gltf`) and accessor decoding are done here with
//!   checked offsets and lengths, because the crate's readers index slices without checks.
//!   The default scene's node tree is walked with world transforms (mirroring transforms keep
//!   outward winding); triangle lists, strips and fans are read, points and lines skipped. A
//!   node's faces form a group named after the node, else its mesh; a group selection matches
//!   the node name or the mesh name. glTF vertices are not welded (cleaning does that).
//!
//! # Hostile input
//!
//! No reader panics on any input (a corpus of bad files and property tests over random and
//! mutated files check this). No allocation is sized by a count a file claims without first
//! checking that the file is large enough to hold it, so hostile headers cost no more memory
//! than the file's size; glTF node trees may instance a mesh at most 64 times over what the
//! buffers hold. NaN or infinite coordinates, out-of-range or negative indices, polygons with
//! fewer than three corners, truncated files and files without faces are errors.
//!
//! # Not supported
//!
//! OBJ curves and surfaces, materials and texture coordinates; binary OFF and 4-D OFF;
//! glTF sparse accessors, quantized or Draco-compressed positions (`KHR_mesh_quantization`,
//! `KHR_draco_mesh_compression`), skinning and morph targets (skinned meshes are read in their
//! bind pose, placed by their node's transform).
//!
//! # Writing
//!
//! All writes are atomic: the data goes to a temporary file in the target's directory, which
//! is flushed, synced and then renamed over the target, so no half-written file is ever left.
//! Output is deterministic. OBJ and ASCII PLY numbers use Rust's shortest round-trip
//! formatting, so writing and reading back (in metres) gives exactly the same mesh. Writers
//! keep groups in order of first use and drop groups no face uses; group names are trimmed
//! and control characters replaced by `_`. PLY output carries group names as header comments
//! `nape group <index> <name>` and, with several groups, a per-face `uint group` property,
//! which other PLY readers ignore. [`write_obj_with_header`] adds comment lines (licence
//! statements that derived files must repeat) and [`write_file_atomically`] writes the reports
//! that go with meshes the same way.

pub mod error;
mod gltf_io;
mod obj;
mod off;
mod ply;
mod stl;
mod text;

use std::fmt;
use std::io::{BufWriter, Write};
use std::path::Path;

pub use error::MeshError;
use nape_mesh::{LengthUnit, SurfaceMesh};

use crate::text::Source;

/// A mesh file format, chosen by file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MeshFormat {
    /// Wavefront OBJ (`.obj`).
    Obj,
    /// STL, ASCII or binary (`.stl`).
    Stl,
    /// Stanford PLY, ASCII or binary (`.ply`).
    Ply,
    /// Object File Format (`.off`).
    Off,
    /// glTF 2.0, JSON or binary (`.gltf`, `.glb`).
    Gltf,
}

impl MeshFormat {
    /// The format named by a file's extension (case-insensitive).
    pub fn from_path(path: &Path) -> Result<Self, MeshError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("obj") => Ok(MeshFormat::Obj),
            Some("stl") => Ok(MeshFormat::Stl),
            Some("ply") => Ok(MeshFormat::Ply),
            Some("off") => Ok(MeshFormat::Off),
            Some("gltf" | "glb") => Ok(MeshFormat::Gltf),
            _ => Err(MeshError::UnknownFormat {
                path: path.to_path_buf(),
            }),
        }
    }

    /// The usual name of the format (`OBJ`, `STL`, ...).
    pub fn name(self) -> &'static str {
        match self {
            MeshFormat::Obj => "OBJ",
            MeshFormat::Stl => "STL",
            MeshFormat::Ply => "PLY",
            MeshFormat::Off => "OFF",
            MeshFormat::Gltf => "glTF",
        }
    }
}

impl fmt::Display for MeshFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How to read a mesh file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ReadOptions {
    /// The unit the file's coordinates are in; positions are scaled to metres.
    pub units: LengthUnit,
    /// Keep only the faces of this group (OBJ `g`/`o` name, STL solid name, glTF node or mesh
    /// name); vertices no kept face uses are dropped.
    pub group: Option<String>,
}

impl ReadOptions {
    /// Read the whole file, whose coordinates are in `units`.
    pub fn new(units: LengthUnit) -> Self {
        ReadOptions { units, group: None }
    }

    /// The same options, keeping only group `group`.
    pub fn with_group(mut self, group: impl Into<String>) -> Self {
        self.group = Some(group.into());
        self
    }
}

/// The encoding of a written PLY file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PlyEncoding {
    /// Text, one element per line (numbers round-trip exactly).
    Ascii,
    /// Binary, little-endian (the compact default).
    BinaryLittleEndian,
    /// Binary, big-endian.
    BinaryBigEndian,
}

/// Reads a mesh file in the format its extension names (see [`MeshFormat::from_path`]).
pub fn read_mesh(path: &Path, opts: &ReadOptions) -> Result<SurfaceMesh, MeshError> {
    let format = MeshFormat::from_path(path)?;
    let bytes = read_file(path)?;
    read_mesh_bytes(&bytes, format, path, opts)
}

/// Reads a mesh from bytes already in memory. `path_for_messages` names the file in errors,
/// gives the default group name (its stem) and, for glTF, the directory external buffers are
/// read from.
pub fn read_mesh_bytes(
    bytes: &[u8],
    format: MeshFormat,
    path_for_messages: &Path,
    opts: &ReadOptions,
) -> Result<SurfaceMesh, MeshError> {
    let src = Source {
        path: path_for_messages,
    };
    let mut mesh = match format {
        MeshFormat::Gltf => gltf_io::read(bytes, &src, opts.group.as_deref())?,
        _ => {
            let mesh = read_all(bytes, format, &src)?;
            match &opts.group {
                None => mesh,
                Some(g) => mesh.select_group(g).ok_or_else(|| MeshError::NoSuchGroup {
                    path: src.path_buf(),
                    group: g.clone(),
                    available: mesh.groups.clone(),
                })?,
            }
        }
    };
    mesh.scale(opts.units.metres());
    mesh.check().map_err(|defect| MeshError::Defect {
        path: src.path_buf(),
        defect,
    })?;
    Ok(mesh)
}

/// Reads a non-glTF file whole, in file units.
fn read_all(bytes: &[u8], format: MeshFormat, src: &Source) -> Result<SurfaceMesh, MeshError> {
    match format {
        MeshFormat::Obj => obj::read(bytes, src),
        MeshFormat::Stl => stl::read(bytes, src),
        MeshFormat::Ply => ply::read(bytes, src),
        MeshFormat::Off => off::read(bytes, src),
        MeshFormat::Gltf => gltf_io::read(bytes, src, None),
    }
}

/// The group names a file has, in file order: what [`ReadOptions::group`] can select (for
/// glTF, node group names followed by mesh names).
pub fn list_groups(path: &Path) -> Result<Vec<String>, MeshError> {
    let format = MeshFormat::from_path(path)?;
    let bytes = read_file(path)?;
    let src = Source { path };
    match format {
        MeshFormat::Gltf => gltf_io::names(&bytes, &src),
        _ => Ok(read_all(&bytes, format, &src)?.groups),
    }
}

/// Reads a whole file, naming it in the error.
fn read_file(path: &Path) -> Result<Vec<u8>, MeshError> {
    std::fs::read(path).map_err(|source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `mesh` as OBJ (positions in metres, exact round trip), atomically.
pub fn write_obj(path: &Path, mesh: &SurfaceMesh) -> Result<(), MeshError> {
    check_for_writing(path, mesh)?;
    write_atomically(path, |out| obj::write(out, mesh))
}

/// Writes `mesh` as OBJ like [`write_obj`], with `comments` as extra `#` lines after nape's
/// header (for example licence or attribution statements that derived files must repeat).
/// Multi-line comments become several lines; control characters become spaces.
pub fn write_obj_with_header(
    path: &Path,
    mesh: &SurfaceMesh,
    comments: &[impl AsRef<str>],
) -> Result<(), MeshError> {
    check_for_writing(path, mesh)?;
    let lines: Vec<&str> = comments.iter().flat_map(|c| c.as_ref().lines()).collect();
    write_atomically(path, |out| obj::write_with_comments(out, mesh, &lines))
}

/// Writes any bytes to `path` atomically (temporary file in the same directory, synced,
/// then renamed), for the reports and manifests that accompany written meshes.
pub fn write_file_atomically(path: &Path, bytes: &[u8]) -> Result<(), MeshError> {
    write_atomically(path, |out| out.write_all(bytes))
}

/// Writes `mesh` as PLY in the given encoding (positions in metres as `double`), atomically.
pub fn write_ply(path: &Path, mesh: &SurfaceMesh, encoding: PlyEncoding) -> Result<(), MeshError> {
    check_for_writing(path, mesh)?;
    write_atomically(path, |out| ply::write(out, mesh, encoding))
}

/// Writes `mesh` as binary STL (triangulated, `f32` positions in metres, no groups),
/// atomically.
pub fn write_stl(path: &Path, mesh: &SurfaceMesh) -> Result<(), MeshError> {
    check_for_writing(path, mesh)?;
    write_atomically(path, |out| stl::write(out, mesh))
}

/// Writes `mesh` in the format its extension names: `.obj`, `.ply` (binary little-endian) or
/// `.stl`.
pub fn write_mesh(path: &Path, mesh: &SurfaceMesh) -> Result<(), MeshError> {
    match MeshFormat::from_path(path)? {
        MeshFormat::Obj => write_obj(path, mesh),
        MeshFormat::Ply => write_ply(path, mesh, PlyEncoding::BinaryLittleEndian),
        MeshFormat::Stl => write_stl(path, mesh),
        format => Err(MeshError::UnsupportedWrite {
            path: path.to_path_buf(),
            format,
        }),
    }
}

/// Refuses to write a mesh that breaks the [`SurfaceMesh`] invariants.
fn check_for_writing(path: &Path, mesh: &SurfaceMesh) -> Result<(), MeshError> {
    mesh.check().map_err(|defect| MeshError::Defect {
        path: path.to_path_buf(),
        defect,
    })
}

/// Writes a file through a temporary file in the same directory, renamed into place only
/// once everything is written and synced.
fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<&mut std::fs::File>) -> std::io::Result<()>,
) -> Result<(), MeshError> {
    let io = |source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut builder = tempfile::Builder::new();
    builder.prefix(".nape-").suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o644));
    }
    let mut tmp = builder.tempfile_in(dir).map_err(io)?;
    {
        let mut out = BufWriter::new(tmp.as_file_mut());
        write(&mut out).map_err(io)?;
        out.flush().map_err(io)?;
    }
    tmp.as_file().sync_all().map_err(io)?;
    tmp.persist(path).map_err(|e| io(e.error))?;
    Ok(())
}

/// The groups faces use, in order of first use, and the map from old group index to the new
/// position (for groups in use).
fn used_groups_in_order(mesh: &SurfaceMesh) -> (Vec<u32>, Vec<u32>) {
    let mut remap = vec![u32::MAX; mesh.groups.len()];
    let mut order = Vec::new();
    for &g in &mesh.face_groups {
        if remap[g as usize] == u32::MAX {
            remap[g as usize] = order.len() as u32;
            order.push(g);
        }
    }
    (order, remap)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_follow_extensions_case_insensitively() {
        let f = |p: &str| MeshFormat::from_path(Path::new(p));
        assert_eq!(f("a/B.OBJ").unwrap(), MeshFormat::Obj);
        assert_eq!(f("x.Stl").unwrap(), MeshFormat::Stl);
        assert_eq!(f("x.ply").unwrap(), MeshFormat::Ply);
        assert_eq!(f("x.off").unwrap(), MeshFormat::Off);
        assert_eq!(f("x.gltf").unwrap(), MeshFormat::Gltf);
        assert_eq!(f("x.GLB").unwrap(), MeshFormat::Gltf);
        let err = f("notes.txt").unwrap_err().to_string();
        assert!(err.starts_with("notes.txt: unknown mesh format"), "{err}");
        assert!(f("noext").is_err());
    }
}
