//! Selecting connected components and dropping shells enclosed by other shells.

use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::Vector as PVector;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy};
use parry3d_f64::query::Ray;
use serde::{Deserialize, Serialize};

use crate::mesh::{Point, SurfaceMesh, Vector};
use crate::topology::{EdgeMap, component_areas, face_components};

/// Which face-connected components to keep.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KeepComponents {
    /// Keep every component.
    All,
    /// Keep only the component with the largest area.
    Largest,
    /// Keep the components whose area is at least this fraction (0..=1) of the largest.
    AboveAreaFraction(f64),
}

/// What [`keep_components`] did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ComponentsReport {
    /// Components before.
    pub components_before: usize,
    /// Components kept.
    pub components_kept: usize,
    /// Faces removed with the dropped components.
    pub faces_removed: usize,
    /// Area removed, in m².
    pub area_removed_m2: f64,
}

/// Keeps the components selected by `keep` (by area) and drops the others and their unused
/// vertices.
pub fn keep_components(mesh: &mut SurfaceMesh, keep: KeepComponents) -> ComponentsReport {
    let edges = EdgeMap::new(mesh);
    let comps = face_components(mesh, &edges);
    let areas = component_areas(mesh, &comps);
    let largest = areas.iter().copied().fold(0.0f64, f64::max);
    let largest_index = areas.iter().position(|&a| a == largest);
    let kept: Vec<bool> = (0..comps.count)
        .map(|c| match keep {
            KeepComponents::All => true,
            KeepComponents::Largest => Some(c) == largest_index,
            KeepComponents::AboveAreaFraction(fr) => areas[c] >= fr * largest,
        })
        .collect();
    let area_removed_m2 = (0..comps.count)
        .filter(|&c| !kept[c])
        .map(|c| areas[c])
        .sum::<f64>()
        + 0.0;
    let faces_removed = mesh.retain_faces(|f| kept[comps.face_component[f] as usize]);
    if faces_removed > 0 {
        mesh.remove_unused_vertices();
    }
    ComponentsReport {
        components_before: comps.count,
        components_kept: kept.iter().filter(|&&k| k).count(),
        faces_removed,
        area_removed_m2,
    }
}

/// What [`drop_inner_shells`] did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct InnerShellReport {
    /// Components examined.
    pub components: usize,
    /// Components found inside another (larger) component and removed.
    pub shells_removed: usize,
    /// Faces removed with them.
    pub faces_removed: usize,
}

/// How many sample points per component, and rays per sample, the enclosure test uses.
const SAMPLES: usize = 5;
/// Ray directions for the parity test: fixed, irrational-looking, not axis-aligned.
const RAY_DIRS: [[f64; 3]; 3] = [
    [0.5773, 0.5915, 0.5628],
    [-0.6412, 0.3127, 0.7009],
    [0.2264, -0.8531, 0.4701],
];

/// Removes components that lie inside another, larger component: inner walls, inverted
/// cavities and other enclosed shells.
///
/// A component counts as enclosed by another when the majority of its sample points (face
/// centroids spread over it) are inside that component by a ray-parity test voted over
/// three rays, with a BVH over all triangles. Only components whose bounding box lies inside
/// the other's are tested.
pub fn drop_inner_shells(mesh: &mut SurfaceMesh) -> InnerShellReport {
    let edges = EdgeMap::new(mesh);
    let comps = face_components(mesh, &edges);
    let mut report = InnerShellReport {
        components: comps.count,
        ..Default::default()
    };
    if comps.count < 2 {
        return report;
    }
    let areas = component_areas(mesh, &comps);
    let tris: Vec<([u32; 3], usize)> = mesh.triangles().collect();
    let pos = &mesh.positions;
    let inf = |p: Point| PVector::new(p.x, p.y, p.z);
    let aabbs: Vec<Aabb> = tris
        .iter()
        .map(|(t, _)| {
            let [a, b, c] = t.map(|i| pos[i as usize]);
            Aabb::new(inf(a.inf(&b).inf(&c)), inf(a.sup(&b).sup(&c)))
        })
        .collect();
    // Component bounds.
    let mut lo = vec![Point::new(f64::MAX, f64::MAX, f64::MAX); comps.count];
    let mut hi = vec![Point::new(f64::MIN, f64::MIN, f64::MIN); comps.count];
    for (f, face) in mesh.faces.iter().enumerate() {
        let c = comps.face_component[f] as usize;
        for &v in face {
            lo[c] = lo[c].inf(&pos[v as usize]);
            hi[c] = hi[c].sup(&pos[v as usize]);
        }
    }
    let inside_box =
        |a: usize, b: usize| (0..3).all(|k| lo[a][k] >= lo[b][k] && hi[a][k] <= hi[b][k]);
    let faces_of = comps.faces();
    let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs);
    let mut removed = vec![false; comps.count];
    for a in 0..comps.count {
        let candidates: Vec<usize> = (0..comps.count)
            .filter(|&b| b != a && areas[b] > areas[a] && inside_box(a, b))
            .collect();
        if candidates.is_empty() {
            continue;
        }
        let fa = &faces_of[a];
        let samples: Vec<Point> = (0..SAMPLES.min(fa.len()))
            .map(|k| {
                let f = &mesh.faces[fa[k * fa.len() / SAMPLES.min(fa.len())] as usize];
                Point::from(
                    f.iter().map(|&v| pos[v as usize].coords).sum::<Vector>() / f.len() as f64,
                )
            })
            .collect();
        // votes[k] = samples found inside candidates[k] (candidates are sorted).
        let mut votes = vec![0usize; candidates.len()];
        for p in &samples {
            let mut ray_votes = vec![0usize; candidates.len()];
            for d in RAY_DIRS {
                let dir = Vector::new(d[0], d[1], d[2]);
                let ray = Ray::new(inf(*p), PVector::new(dir.x, dir.y, dir.z));
                let mut crossings = vec![0u32; candidates.len()];
                for leaf in bvh.leaves(|node| node.cast_ray(&ray, f64::MAX) < f64::MAX) {
                    let (t, fi) = tris[leaf as usize];
                    let c = comps.face_component[fi] as usize;
                    let Ok(slot) = candidates.binary_search(&c) else {
                        continue;
                    };
                    let [x, y, z] = t.map(|i| pos[i as usize]);
                    if ray_hits_triangle(p, &dir, &x, &y, &z) {
                        crossings[slot] += 1;
                    }
                }
                for (k, &n) in crossings.iter().enumerate() {
                    if n % 2 == 1 {
                        ray_votes[k] += 1;
                    }
                }
            }
            for (k, &n) in ray_votes.iter().enumerate() {
                if n * 2 > RAY_DIRS.len() {
                    votes[k] += 1;
                }
            }
        }
        if votes.iter().any(|&n| n * 2 > samples.len()) {
            removed[a] = true;
        }
    }
    report.shells_removed = removed.iter().filter(|&&r| r).count();
    if report.shells_removed > 0 {
        report.faces_removed = mesh.retain_faces(|f| !removed[comps.face_component[f] as usize]);
        mesh.remove_unused_vertices();
    }
    report
}

/// Möller–Trumbore: whether the ray `o + t d`, `t > 0`, crosses triangle `a b c`.
fn ray_hits_triangle(o: &Point, d: &Vector, a: &Point, b: &Point, c: &Point) -> bool {
    let e1 = b - a;
    let e2 = c - a;
    let p = d.cross(&e2);
    let det = e1.dot(&p);
    let scale = e1.norm() * e2.norm() * d.norm();
    if det.abs() <= 1e-14 * scale {
        return false;
    }
    let inv = 1.0 / det;
    let s = o - a;
    let u = s.dot(&p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let q = s.cross(&e1);
    let v = d.dot(&q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    e2.dot(&q) * inv > 0.0
}
