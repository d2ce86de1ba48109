//! Helpers shared by the integration tests: small meshes and glTF/STL/PLY builders.
#![allow(dead_code, clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use nape_mesh::{LengthUnit, Point, SurfaceMesh};
use nape_meshio::{MeshError, MeshFormat, ReadOptions, read_mesh_bytes};

/// Options in metres.
pub fn metres() -> ReadOptions {
    ReadOptions::new(LengthUnit::Metre)
}

/// Reads bytes as if they were the file `name`.
pub fn read_as(name: &str, bytes: &[u8], opts: &ReadOptions) -> Result<SurfaceMesh, MeshError> {
    let path = Path::new(name);
    read_mesh_bytes(bytes, MeshFormat::from_path(path).unwrap(), path, opts)
}

/// The error message of reading bytes as the file `name` (panics if it reads).
pub fn read_error(name: &str, bytes: &[u8]) -> String {
    match read_as(name, bytes, &metres()) {
        Ok(m) => panic!("{name} read {} faces, expected an error", m.face_count()),
        Err(e) => e.to_string(),
    }
}

/// Standard base64 with padding (for glTF data URIs).
pub fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Little-endian bytes of f32 triples.
pub fn f32_bytes(points: &[[f32; 3]]) -> Vec<u8> {
    points
        .iter()
        .flatten()
        .flat_map(|v| v.to_le_bytes())
        .collect()
}

/// A GLB container around a JSON document and an optional binary chunk.
pub fn glb(json: &str, bin: Option<&[u8]>) -> Vec<u8> {
    let mut j = json.as_bytes().to_vec();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut body = Vec::new();
    body.extend_from_slice(&(j.len() as u32).to_le_bytes());
    body.extend_from_slice(b"JSON");
    body.extend_from_slice(&j);
    if let Some(bin) = bin {
        let mut b = bin.to_vec();
        while !b.len().is_multiple_of(4) {
            b.push(0);
        }
        body.extend_from_slice(&(b.len() as u32).to_le_bytes());
        body.extend_from_slice(b"BIN\0");
        body.extend_from_slice(&b);
    }
    let mut out = b"glTF".to_vec();
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(12 + body.len() as u32).to_le_bytes());
    out.extend_from_slice(&body);
    out
}

/// A binary STL of the given triangles.
pub fn binary_stl(header: &[u8], triangles: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut out = header.to_vec();
    out.resize(80, 0);
    out.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
    for t in triangles {
        out.extend_from_slice(&f32_bytes(&[[0.0, 0.0, 1.0]]));
        out.extend_from_slice(&f32_bytes(t));
        out.extend_from_slice(&[0, 0]);
    }
    out
}

/// The unit cube as six quads in group `cube`.
pub fn cube() -> SurfaceMesh {
    SurfaceMesh::cuboid(Point::origin(), Point::new(1.0, 1.0, 1.0), "cube")
}

/// A temporary directory for files a test writes.
pub fn scratch() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

/// Files in a directory (names), sorted.
pub fn dir_listing(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}
