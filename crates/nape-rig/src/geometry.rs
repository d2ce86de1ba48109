//! Geometric rules on the rigid bodies: the midline, facing surface patches, extreme points,
//! and the test of a joint point against two surfaces.

use nalgebra::{Point3, Vector3};
use nape_bind::Body;
use nape_manifest::Role;
use serde::Serialize;

/// A point, metres.
pub type Point = Point3<f64>;

/// A rigid body of the anatomy with what the rules need.
pub struct Solid {
    /// Its role.
    pub role: Role,
    /// Its name.
    pub name: String,
    /// The mesh file.
    pub file: std::path::PathBuf,
    /// nape-bind's body: frame origin and OBB tree in the body frame.
    pub body: Body,
    /// Vertex positions, anatomy frame.
    pub vertices: Vec<Point>,
    /// The frame origin (volume centroid), anatomy frame.
    pub origin: Point,
}

impl Solid {
    /// The lowest and highest y of its vertices.
    pub fn y_range(&self) -> (f64, f64) {
        self.vertices
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.y), hi.max(p.y))
            })
    }

    /// Distance from `p` (anatomy frame) to the surface, the closest point, and whether `p` is
    /// inside.
    pub fn probe(&self, p: &Point) -> (f64, Point, bool) {
        match self.body.closest(p) {
            Some(h) => (h.distance, h.point, self.body.contains(p)),
            None => (f64::INFINITY, *p, false),
        }
    }

    /// A point of the anatomy frame in the body frame.
    pub fn local(&self, p: &Point) -> [f64; 3] {
        let v = p - self.origin;
        [v.x, v.y, v.z]
    }
}

/// A pair of facing points: one on each body, each the other's closest point or a vertex.
#[derive(Clone, Copy, Debug)]
pub struct Pair {
    /// The point on the first body.
    pub a: Point,
    /// The point on the second body.
    pub b: Point,
    /// Their distance.
    pub distance: f64,
}

/// How far apart two jointed bodies may be for their facing patches to be looked for, metres.
pub const FACING_REACH: f64 = 0.04;

/// The facing patches of `a` and `b`: for every vertex of one (that `keep_a` / `keep_b`
/// accepts) its closest point on the other within `reach`, kept when both ends pass their
/// filters; of those pairs, the ones within `band` of the smallest distance. Empty when no
/// kept vertex is within reach.
pub fn facing_pairs(
    a: &Solid,
    b: &Solid,
    keep_a: &dyn Fn(&Point) -> bool,
    keep_b: &dyn Fn(&Point) -> bool,
    band: f64,
    reach: f64,
) -> Vec<Pair> {
    let mut pairs = Vec::new();
    for p in a.vertices.iter().filter(|p| keep_a(p)) {
        if let Some(h) = b.body.closest_within(p, reach) {
            pairs.push(Pair {
                a: *p,
                b: h.point,
                distance: h.distance,
            });
        }
    }
    for p in b.vertices.iter().filter(|p| keep_b(p)) {
        if let Some(h) = a.body.closest_within(p, reach) {
            pairs.push(Pair {
                a: h.point,
                b: *p,
                distance: h.distance,
            });
        }
    }
    let dmin = pairs
        .iter()
        .map(|p| p.distance)
        .fold(f64::INFINITY, f64::min);
    pairs.retain(|p| p.distance <= dmin + band);
    pairs
}

/// The mean of the pairs' midpoints.
pub fn mean_midpoint(pairs: &[Pair]) -> Option<Point> {
    if pairs.is_empty() {
        return None;
    }
    let sum = pairs
        .iter()
        .fold(Vector3::zeros(), |s, p| s + (p.a.coords + p.b.coords) * 0.5);
    Some(Point::from(sum / pairs.len() as f64))
}

/// The vertex of `points` that passes `keep` and lies farthest along `dir` (the first on
/// ties).
pub fn extreme<'a>(
    points: impl IntoIterator<Item = &'a Point>,
    keep: impl Fn(&Point) -> bool,
    dir: &Vector3<f64>,
) -> Option<Point> {
    let mut best: Option<(f64, Point)> = None;
    for p in points {
        if !keep(p) {
            continue;
        }
        let k = p.coords.dot(dir);
        if best.is_none_or(|(b, _)| k > b) {
            best = Some((k, *p));
        }
    }
    best.map(|(_, p)| p)
}

/// A joint point tested against the two bodies it joins.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PointCheck {
    /// What the point is (`pivot`, `left`, `right`).
    pub label: String,
    /// The point, anatomy frame, metres.
    pub point: [f64; 3],
    /// Distance to the parent's surface, metres.
    pub parent_distance: f64,
    /// Distance to the child's surface, metres.
    pub child_distance: f64,
    /// Whether the point lies inside the parent.
    pub inside_parent: bool,
    /// Whether the point lies inside the child.
    pub inside_child: bool,
    /// Within the tolerance of both surfaces.
    pub near_both: bool,
    /// Outside both, with the two bodies on opposite sides of it (the closest points lie in
    /// opposite directions) and neither farther than the between reach.
    pub between: bool,
    /// `near_both || between`.
    pub ok: bool,
    /// Whether the rig requires `ok` (the pivot of a facing-patch joint, the two side points
    /// of a bilateral one; a bilateral joint's pivot is reported only).
    pub required: bool,
}

/// Tests `p` against `parent` and `child`.
pub fn check_point(
    label: &str,
    p: &Point,
    parent: &Solid,
    child: &Solid,
    tolerance: f64,
    between_reach: f64,
) -> PointCheck {
    let (dp, qp, ip) = parent.probe(p);
    let (dc, qc, ic) = child.probe(p);
    let near_both = dp <= tolerance && dc <= tolerance;
    let between = !ip && !ic && (qp - p).dot(&(qc - p)) < 0.0 && dp.max(dc) <= between_reach;
    PointCheck {
        label: label.to_string(),
        point: [p.x, p.y, p.z],
        parent_distance: dp,
        child_distance: dc,
        inside_parent: ip,
        inside_child: ic,
        near_both,
        between,
        ok: near_both || between,
        required: true,
    }
}

/// A joint point that fails the surface test ([`check_point`]) moved to the midpoint of its
/// closest points on the two surfaces, up to three times while it still fails; a point that
/// passes is returned as it is. The mean of a curved patch's midpoints can lie off the middle
/// of the gap: on the phantom at resolutions 5 and 8 a TMJ side point came out 1.4 mm from the
/// skull and 5.0 mm from the condyle (the tolerance).
pub fn settled(p: Point, parent: &Solid, child: &Solid, tolerance: f64, reach: f64) -> Point {
    let mut p = p;
    for _ in 0..3 {
        if check_point("", &p, parent, child, tolerance, reach).ok {
            break;
        }
        let (_, qp, _) = parent.probe(&p);
        let (_, qc, _) = child.probe(&p);
        p = nalgebra::center(&qp, &qc);
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use nape_manifest::Side;
    use nape_mesh::SurfaceMesh;

    fn solid(role: Role, lo: [f64; 3], hi: [f64; 3]) -> Solid {
        let m = SurfaceMesh::cuboid(Point::from(lo), Point::from(hi), role.name());
        let body = Body::rigid(role.name(), role, Side::None, &m).unwrap();
        let origin = Point::from(body.origin());
        Solid {
            role,
            name: role.name().into(),
            file: "test.obj".into(),
            body,
            vertices: m.positions.clone(),
            origin,
        }
    }

    #[test]
    fn the_facing_patch_of_two_stacked_boxes_puts_the_pivot_mid_gap() {
        // Two 20 mm boxes, a 4 mm gap between them along z.
        let lower = solid(Role::C4, [-0.01, -0.01, 0.0], [0.01, 0.01, 0.02]);
        let upper = solid(Role::C3, [-0.01, -0.01, 0.024], [0.01, 0.01, 0.044]);
        let pairs = facing_pairs(&upper, &lower, &|_| true, &|_| true, 1e-3, FACING_REACH);
        assert!(!pairs.is_empty());
        assert!(pairs.iter().all(|p| (p.distance - 0.004).abs() < 1e-12));
        let pivot = mean_midpoint(&pairs).unwrap();
        assert!(
            (pivot - Point::new(0.0, 0.0, 0.022)).norm() < 1e-12,
            "{pivot}"
        );
        let c = check_point("pivot", &pivot, &lower, &upper, 5e-3, 0.02);
        assert!(c.ok && c.near_both, "{c:?}");
        assert!((c.parent_distance - 0.002).abs() < 1e-12);
        // Too strict a tolerance fails the near test but the point is still between them.
        let c = check_point("pivot", &pivot, &lower, &upper, 1e-3, 0.02);
        assert!(!c.near_both && c.between && c.ok, "{c:?}");
        // A point beside both boxes is neither.
        let side = Point::new(0.03, 0.0, 0.022);
        let c = check_point("side", &side, &lower, &upper, 5e-3, 0.02);
        assert!(!c.ok, "{c:?}");
        // A filter that keeps nothing finds nothing; bodies out of reach neither.
        assert!(facing_pairs(&upper, &lower, &|_| false, &|_| false, 1e-3, 0.04).is_empty());
        assert!(facing_pairs(&upper, &lower, &|_| true, &|_| true, 1e-3, 0.003).is_empty());
    }

    #[test]
    fn extreme_picks_the_farthest_kept_point() {
        let pts = [
            Point::new(0.0, 0.0, 0.0),
            Point::new(1.0, 0.0, 0.0),
            Point::new(0.0, 2.0, 0.0),
        ];
        let y = Vector3::y();
        assert_eq!(extreme(&pts, |_| true, &y), Some(pts[2]));
        assert_eq!(extreme(&pts, |p| p.y < 1.0, &Vector3::x()), Some(pts[1]));
        assert_eq!(extreme(&pts, |_| false, &y), None);
    }

    #[test]
    fn a_point_beside_the_gap_settles_into_it_and_a_passing_point_stays() {
        let parent = solid(Role::Skull, [0.0, 0.0, 0.0], [0.01, 0.01, 0.01]);
        let child = solid(Role::Mandible, [0.012, 0.0, 0.0], [0.022, 0.01, 0.01]);
        let (tol, reach) = (5e-3, 20e-3);
        // 6 mm above the 2 mm gap: 6.1 mm from each, not between them.
        let beside = Point::new(0.011, 0.016, 0.005);
        assert!(!check_point("", &beside, &parent, &child, tol, reach).ok);
        let p = settled(beside, &parent, &child, tol, reach);
        let c = check_point("", &p, &parent, &child, tol, reach);
        assert!(c.ok, "{c:?}");
        assert!((c.parent_distance - 1e-3).abs() < 1e-9 && (c.child_distance - 1e-3).abs() < 1e-9);
        // A point already in the gap is not moved.
        let inside = Point::new(0.0105, 0.004, 0.005);
        assert!(check_point("", &inside, &parent, &child, tol, reach).ok);
        assert_eq!(settled(inside, &parent, &child, tol, reach), inside);
    }
}
