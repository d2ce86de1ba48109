//! Welding vertices by position and collapsing repeated corners.

use std::collections::HashMap;

use serde::Serialize;

use crate::mesh::{Point, SurfaceMesh};

/// What [`weld_vertices`] did.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct WeldReport {
    /// Vertices merged into another vertex within the tolerance.
    pub vertices_merged: usize,
    /// Vertices no face used, dropped.
    pub unused_vertices_removed: usize,
    /// Repeated consecutive corners removed from faces.
    pub corners_collapsed: usize,
    /// Faces left with fewer than three corners, removed.
    pub faces_collapsed: usize,
}

/// Merges vertices closer than `tolerance_m` metres (each vertex joins the first earlier
/// vertex within the tolerance; exact duplicates only for a tolerance of 0), then removes
/// repeated consecutive corners and the faces that collapse, and drops unused vertices.
///
/// Uses a spatial hash with cells of the tolerance's size: O(n) expected.
pub fn weld_vertices(mesh: &mut SurfaceMesh, tolerance_m: f64) -> WeldReport {
    let tol = if tolerance_m.is_finite() && tolerance_m > 0.0 {
        tolerance_m
    } else {
        0.0
    };
    let n = mesh.positions.len();
    let mut map: Vec<u32> = (0..n as u32).collect();
    let mut merged = 0;
    if tol == 0.0 {
        let mut seen: HashMap<[u64; 3], u32> = HashMap::with_capacity(n);
        for (i, p) in mesh.positions.iter().enumerate() {
            // +0.0 normalises -0.0 so both spellings of zero weld.
            let key = [p.x + 0.0, p.y + 0.0, p.z + 0.0].map(f64::to_bits);
            let rep = *seen.entry(key).or_insert(i as u32);
            if rep != i as u32 {
                map[i] = rep;
                merged += 1;
            }
        }
    } else {
        let cell = |p: &Point| -> [i64; 3] {
            [p.x, p.y, p.z].map(|c| (c / tol).floor() as i64) // saturating casts
        };
        let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::with_capacity(n);
        let tol2 = tol * tol;
        for (i, &p) in mesh.positions.iter().enumerate() {
            let c = cell(&p);
            let mut found = None;
            'search: for dx in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dz in -1i64..=1 {
                        let key = [
                            c[0].saturating_add(dx),
                            c[1].saturating_add(dy),
                            c[2].saturating_add(dz),
                        ];
                        if let Some(reps) = grid.get(&key) {
                            for &r in reps {
                                if (mesh.positions[r as usize] - p).norm_squared() <= tol2 {
                                    found = Some(r);
                                    break 'search;
                                }
                            }
                        }
                    }
                }
            }
            match found {
                Some(r) => {
                    map[i] = r;
                    merged += 1;
                }
                None => grid.entry(c).or_default().push(i as u32),
            }
        }
    }
    if merged > 0 {
        for f in &mut mesh.faces {
            for v in f.iter_mut() {
                *v = map[*v as usize];
            }
        }
    }
    let (corners_collapsed, faces_collapsed) = collapse_repeated_corners(mesh);
    let removed = mesh.remove_unused_vertices();
    WeldReport {
        vertices_merged: merged,
        unused_vertices_removed: removed.saturating_sub(merged),
        corners_collapsed,
        faces_collapsed,
    }
}

/// Removes repeated consecutive corners (cyclically) from every face and drops faces left
/// with fewer than three corners. Returns `(corners removed, faces removed)`.
pub fn collapse_repeated_corners(mesh: &mut SurfaceMesh) -> (usize, usize) {
    let mut corners = 0;
    for f in &mut mesh.faces {
        let before = f.len();
        f.dedup();
        while f.len() > 1 && f.first() == f.last() {
            f.pop();
        }
        corners += before - f.len();
    }
    let keep: Vec<bool> = mesh.faces.iter().map(|f| f.len() >= 3).collect();
    let faces = mesh.retain_faces(|i| keep[i]);
    (corners, faces)
}
