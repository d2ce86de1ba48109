//! Signed distance functions in metres (negative inside), the building blocks of the bones
//! and the skin.
//!
//! Every primitive is an exact Euclidean distance or a close approximation of one (the
//! ellipsoid and elliptic cylinder), so offsets such as "the bone dilated by 6 mm" are
//! meaningful. Smooth unions use the polynomial smooth minimum, which never lies above the
//! plain minimum: a smooth union only adds material.

use nalgebra::{Matrix3, Point3, Vector3};

pub(crate) type P3 = Point3<f64>;
pub(crate) type V3 = Vector3<f64>;

/// An axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Aabb {
    pub min: P3,
    pub max: P3,
}

impl Aabb {
    /// The empty box (union identity).
    pub fn empty() -> Self {
        Aabb {
            min: P3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY),
            max: P3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY),
        }
    }

    /// The smallest box holding every point.
    pub fn of_points<'a>(points: impl IntoIterator<Item = &'a P3>) -> Self {
        let mut b = Aabb::empty();
        for p in points {
            b.min = b.min.inf(p);
            b.max = b.max.sup(p);
        }
        b
    }

    /// Whether the box holds nothing.
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x || self.min.y > self.max.y || self.min.z > self.max.z
    }

    /// The box grown by `d` on every side.
    pub fn expand(&self, d: f64) -> Self {
        let v = V3::repeat(d);
        Aabb {
            min: self.min - v,
            max: self.max + v,
        }
    }

    /// The smallest box holding both.
    pub fn union(&self, o: &Aabb) -> Self {
        Aabb {
            min: self.min.inf(&o.min),
            max: self.max.sup(&o.max),
        }
    }

    /// The overlap of both (may be empty).
    pub fn intersection(&self, o: &Aabb) -> Self {
        Aabb {
            min: self.min.sup(&o.min),
            max: self.max.inf(&o.max),
        }
    }

    /// Euclidean distance from `p` to the box (0 inside).
    pub fn distance(&self, p: &P3) -> f64 {
        let dx = (self.min.x - p.x).max(p.x - self.max.x).max(0.0);
        let dy = (self.min.y - p.y).max(p.y - self.max.y).max(0.0);
        let dz = (self.min.z - p.z).max(p.z - self.max.z).max(0.0);
        (dx * dx + dy * dy + dz * dz).sqrt()
    }
}

/// Polynomial smooth minimum with blend radius `k` (plain minimum for `k <= 0`).
pub(crate) fn smin(a: f64, b: f64, k: f64) -> f64 {
    if k <= 0.0 {
        return a.min(b);
    }
    let h = (k - (a - b).abs()).max(0.0) / k;
    a.min(b) - h * h * k * 0.25
}

/// Polynomial smooth maximum with blend radius `k`.
pub(crate) fn smax(a: f64, b: f64, k: f64) -> f64 {
    -smin(-a, -b, k)
}

/// A signed distance function: a tree of primitives and blends.
#[derive(Clone, Debug)]
pub(crate) enum Sdf {
    /// Spheres swept along a segment with a linearly varying radius (a round cone; a
    /// capsule when both radii are equal).
    Cone { a: P3, b: P3, ra: f64, rb: f64 },
    /// An ellipsoid with semi-axes `r` along the rows of `axes` (approximate distance).
    Ellipsoid { c: P3, axes: Matrix3<f64>, r: V3 },
    /// A cylinder with an elliptic cross section (semi-axes `rx`, `ry` along the first two
    /// rows of `axes`), half height `hz` along the third row, edges rounded by `round`.
    EllipticCylinder {
        c: P3,
        axes: Matrix3<f64>,
        rx: f64,
        ry: f64,
        hz: f64,
        round: f64,
    },
    /// A planar triangle thickened by `r` (a plate with rounded borders).
    Triangle { a: P3, b: P3, c: P3, r: f64 },
    /// The half-space `n · p <= d` (`n` unit).
    HalfSpace { n: V3, d: f64 },
    /// Smooth union of the children (blend radius `k`), with cached child bounds.
    Union {
        k: f64,
        items: Vec<Sdf>,
        bounds: Vec<Aabb>,
    },
    /// Smooth intersection.
    Intersect { k: f64, a: Box<Sdf>, b: Box<Sdf> },
    /// Smooth difference `a` minus `b` (`bb` caches the bounds of `b`).
    Subtract {
        k: f64,
        a: Box<Sdf>,
        b: Box<Sdf>,
        bb: Aabb,
    },
    /// The shape dilated by `d` (eroded when negative).
    Offset { d: f64, a: Box<Sdf> },
    /// The shape mirrored through the plane x = 0.
    Mirror { a: Box<Sdf> },
    /// A union of spheres (distance capped at the set's reach).
    Spheres {
        set: std::sync::Arc<crate::sweep::SphereSet>,
    },
}

impl Sdf {
    /// A sphere.
    pub fn sphere(c: P3, r: f64) -> Sdf {
        Sdf::Cone {
            a: c,
            b: c,
            ra: r,
            rb: r,
        }
    }

    /// An axis-aligned ellipsoid.
    pub fn ellipsoid(c: P3, r: V3) -> Sdf {
        Sdf::Ellipsoid {
            c,
            axes: Matrix3::identity(),
            r,
        }
    }

    /// A planar quadrilateral `a b c d` thickened by `r` (two triangles, exact union).
    pub fn quad(a: P3, b: P3, c: P3, d: P3, r: f64) -> Sdf {
        Sdf::union(
            0.0,
            vec![
                Sdf::Triangle { a, b, c, r },
                Sdf::Triangle { a, b: c, c: d, r },
            ],
        )
    }

    /// A chain of round cones through `points` with radii `radii` (same length), blended
    /// with radius `k`.
    pub fn chain(points: &[P3], radii: &[f64], k: f64) -> Sdf {
        let items = points
            .windows(2)
            .zip(radii.windows(2))
            .map(|(p, r)| Sdf::Cone {
                a: p[0],
                b: p[1],
                ra: r[0],
                rb: r[1],
            })
            .collect();
        Sdf::union(k, items)
    }

    /// Smooth union of `items` with blend radius `k`.
    pub fn union(k: f64, items: Vec<Sdf>) -> Sdf {
        let bounds = items.iter().map(Sdf::bounds).collect();
        Sdf::Union { k, items, bounds }
    }

    /// `self` minus `other`, blended with radius `k`.
    pub fn minus(self, other: Sdf, k: f64) -> Sdf {
        let bb = other.bounds();
        Sdf::Subtract {
            k,
            a: Box::new(self),
            b: Box::new(other),
            bb,
        }
    }

    /// `self` intersected with `other`, blended with radius `k`.
    pub fn intersect(self, other: Sdf, k: f64) -> Sdf {
        Sdf::Intersect {
            k,
            a: Box::new(self),
            b: Box::new(other),
        }
    }

    /// `self` dilated by `d`.
    pub fn offset(self, d: f64) -> Sdf {
        Sdf::Offset {
            d,
            a: Box::new(self),
        }
    }

    /// A conservative bounding box of the region where the function is negative.
    pub fn bounds(&self) -> Aabb {
        match self {
            Sdf::Cone { a, b, ra, rb } => {
                let r = ra.max(*rb);
                Aabb::of_points([a, b]).expand(r)
            }
            Sdf::Ellipsoid { c, axes, r } => {
                // Extent along world axis i: sqrt(sum_j (axes[j][i] r_j)^2).
                let mut e = V3::zeros();
                for i in 0..3 {
                    let mut s = 0.0;
                    for j in 0..3 {
                        let t = axes[(j, i)] * r[j];
                        s += t * t;
                    }
                    e[i] = s.sqrt();
                }
                Aabb {
                    min: c - e,
                    max: c + e,
                }
            }
            Sdf::EllipticCylinder {
                c,
                axes,
                rx,
                ry,
                hz,
                ..
            } => {
                let half = V3::new(*rx, *ry, *hz);
                let mut e = V3::zeros();
                for i in 0..3 {
                    e[i] = (0..3).map(|j| (axes[(j, i)] * half[j]).abs()).sum();
                }
                Aabb {
                    min: c - e,
                    max: c + e,
                }
            }
            Sdf::Triangle { a, b, c, r } => Aabb::of_points([a, b, c]).expand(*r),
            Sdf::HalfSpace { .. } => Aabb {
                min: P3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY),
                max: P3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY),
            },
            Sdf::Union { k, bounds, .. } => bounds
                .iter()
                .fold(Aabb::empty(), |acc, b| acc.union(b))
                .expand(k * 0.25),
            Sdf::Intersect { a, b, .. } => a.bounds().intersection(&b.bounds()),
            Sdf::Subtract { a, .. } => a.bounds(),
            Sdf::Offset { d, a } => a.bounds().expand(d.max(0.0)),
            Sdf::Mirror { a } => {
                let b = a.bounds();
                Aabb {
                    min: P3::new(-b.max.x, b.min.y, b.min.z),
                    max: P3::new(-b.min.x, b.max.y, b.max.z),
                }
            }
            Sdf::Spheres { set } => set.bounds(),
        }
    }

    /// The signed distance at `p`.
    pub fn eval(&self, p: &P3) -> f64 {
        match self {
            Sdf::Cone { a, b, ra, rb } => cone(p, a, b, *ra, *rb),
            Sdf::Ellipsoid { c, axes, r } => {
                let q = axes * (p - c);
                ellipsoid(&q, r)
            }
            Sdf::EllipticCylinder {
                c,
                axes,
                rx,
                ry,
                hz,
                round,
            } => {
                let q = axes * (p - c);
                let rr = round.min(rx.min(*ry)).min(*hz) * 0.999;
                let d2 = ellipse2(q.x, q.y, rx - rr, ry - rr);
                let dz = q.z.abs() - (hz - rr);
                let ox = d2.max(0.0);
                let oz = dz.max(0.0);
                (ox * ox + oz * oz).sqrt() + d2.max(dz).min(0.0) - rr
            }
            Sdf::Triangle { a, b, c, r } => point_triangle_distance(p, a, b, c) - r,
            Sdf::HalfSpace { n, d } => n.dot(&p.coords) - d,
            Sdf::Union { k, items, bounds } => {
                // Nearest boxes first, so that far items are culled.
                let mut order: smallvec::SmallVec<[(f64, u32); 32]> = bounds
                    .iter()
                    .enumerate()
                    .map(|(i, b)| (b.distance(p), i as u32))
                    .collect();
                order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                let mut best = f64::INFINITY;
                for (d, i) in order {
                    if best.is_finite() && d >= best + k.max(0.0) {
                        break;
                    }
                    let v = items[i as usize].eval(p);
                    best = if best.is_finite() {
                        smin(best, v, *k)
                    } else {
                        v
                    };
                }
                best
            }
            Sdf::Intersect { k, a, b } => smax(a.eval(p), b.eval(p), *k),
            Sdf::Subtract { k, a, b, bb } => {
                let va = a.eval(p);
                // Far outside `a`, or far from `b`, the subtraction cannot matter.
                if va > *k || bb.distance(p) >= k - va {
                    return va;
                }
                smax(va, -b.eval(p), *k)
            }
            Sdf::Offset { d, a } => a.eval(p) - d,
            Sdf::Mirror { a } => a.eval(&P3::new(-p.x, p.y, p.z)),
            Sdf::Spheres { set } => set.eval(p),
        }
    }

    /// Value and gradient at `p` by central differences with step `h`.
    pub fn gradient(&self, p: &P3, h: f64) -> (f64, V3) {
        let f = self.eval(p);
        let mut g = V3::zeros();
        for i in 0..3 {
            let mut e = V3::zeros();
            e[i] = h;
            g[i] = (self.eval(&(p + e)) - self.eval(&(p - e))) / (2.0 * h);
        }
        (f, g)
    }

    /// Moves `p` onto the level set `value` by Newton steps along the gradient; returns the
    /// final point. `h` is the finite-difference step, `max_step` caps each move.
    pub fn project(&self, p: &P3, value: f64, h: f64, iterations: usize, max_step: f64) -> P3 {
        let mut q = *p;
        for _ in 0..iterations {
            let (f, g) = self.gradient(&q, h);
            let gg = g.norm_squared();
            if gg < 1e-12 {
                break;
            }
            let mut step = g * ((f - value) / gg);
            let n = step.norm();
            if n > max_step {
                step *= max_step / n;
            }
            q -= step;
            if n < 1e-9 {
                break;
            }
        }
        q
    }
}

/// Distance to a round cone (the union of spheres swept from `a` with radius `ra` to `b`
/// with radius `rb`): exact outside.
fn cone(p: &P3, a: &P3, b: &P3, ra: f64, rb: f64) -> f64 {
    let ab = b - a;
    let l = ab.norm();
    if l < 1e-12 {
        return (p - a).norm() - ra.max(rb);
    }
    let u = ab / l;
    let ap = p - a;
    let s = ap.dot(&u);
    let h = (ap - u * s).norm();
    let dr = (rb - ra) / l;
    if dr.abs() >= 1.0 {
        // One sphere contains the other.
        return if ra > rb {
            (p - a).norm() - ra
        } else {
            (p - b).norm() - rb
        };
    }
    let x = (s + dr * h / (1.0 - dr * dr).sqrt()).clamp(0.0, l);
    let q = a + u * x;
    (p - q).norm() - (ra + dr * x)
}

/// Approximate signed distance to an origin-centred ellipsoid with semi-axes `r`.
fn ellipsoid(q: &V3, r: &V3) -> f64 {
    let k0 = V3::new(q.x / r.x, q.y / r.y, q.z / r.z).norm();
    let k1 = V3::new(q.x / (r.x * r.x), q.y / (r.y * r.y), q.z / (r.z * r.z)).norm();
    if k1 < 1e-12 {
        return -r.min();
    }
    k0 * (k0 - 1.0) / k1
}

/// Approximate signed distance to an origin-centred ellipse with semi-axes `a`, `b`.
fn ellipse2(x: f64, y: f64, a: f64, b: f64) -> f64 {
    let k0 = ((x / a).powi(2) + (y / b).powi(2)).sqrt();
    let k1 = ((x / (a * a)).powi(2) + (y / (b * b)).powi(2)).sqrt();
    if k1 < 1e-12 {
        return -a.min(b);
    }
    k0 * (k0 - 1.0) / k1
}

/// Euclidean distance from `p` to the triangle `a b c` (nape-spatial's exact closest point).
pub(crate) fn point_triangle_distance(p: &P3, a: &P3, b: &P3, c: &P3) -> f64 {
    (p - nape_spatial::closest_point_on_triangle(p, a, b, c).0).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cone_is_exact_for_capsules_and_spheres() {
        let c = Sdf::Cone {
            a: P3::new(0.0, 0.0, 0.0),
            b: P3::new(1.0, 0.0, 0.0),
            ra: 0.25,
            rb: 0.25,
        };
        assert!((c.eval(&P3::new(0.5, 1.0, 0.0)) - 0.75).abs() < 1e-12);
        assert!((c.eval(&P3::new(2.0, 0.0, 0.0)) - 0.75).abs() < 1e-12);
        assert!((c.eval(&P3::new(0.5, 0.0, 0.0)) + 0.25).abs() < 1e-12);
        // Tapered: the surface point on the big end is at distance 0.
        let t = Sdf::Cone {
            a: P3::origin(),
            b: P3::new(1.0, 0.0, 0.0),
            ra: 0.5,
            rb: 0.1,
        };
        assert!(t.eval(&P3::new(-0.5, 0.0, 0.0)).abs() < 1e-12);
        assert!(t.eval(&P3::new(1.1, 0.0, 0.0)).abs() < 1e-12);
    }

    #[test]
    fn ellipsoid_and_cylinder_vanish_on_their_surface() {
        let e = Sdf::ellipsoid(P3::origin(), V3::new(3.0, 2.0, 1.0));
        for p in [
            P3::new(3.0, 0.0, 0.0),
            P3::new(0.0, -2.0, 0.0),
            P3::new(0.0, 0.0, 1.0),
        ] {
            assert!(e.eval(&p).abs() < 1e-12);
        }
        assert!((e.eval(&P3::new(0.0, 0.0, 2.0)) - 1.0).abs() < 1e-12);
        let c = Sdf::EllipticCylinder {
            c: P3::origin(),
            axes: Matrix3::identity(),
            rx: 2.0,
            ry: 1.0,
            hz: 0.5,
            round: 0.1,
        };
        assert!(c.eval(&P3::new(0.0, 0.0, 0.5)).abs() < 1e-9);
        assert!(c.eval(&P3::new(2.0, 0.0, 0.0)).abs() < 1e-9);
        assert!(c.eval(&P3::origin()) < -0.4);
    }

    #[test]
    fn triangle_distance_covers_every_region() {
        let (a, b, c) = (P3::origin(), P3::new(1.0, 0.0, 0.0), P3::new(0.0, 1.0, 0.0));
        let d = |p: P3| point_triangle_distance(&p, &a, &b, &c);
        assert!((d(P3::new(0.2, 0.2, 0.5)) - 0.5).abs() < 1e-12);
        assert!((d(P3::new(-1.0, -1.0, 0.0)) - 2f64.sqrt()).abs() < 1e-12);
        assert!((d(P3::new(0.5, -1.0, 0.0)) - 1.0).abs() < 1e-12);
        assert!((d(P3::new(1.0, 1.0, 0.0)) - 0.5f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn union_culling_does_not_change_values_near_the_surface() {
        let items: Vec<Sdf> = (0..10)
            .map(|i| Sdf::sphere(P3::new(i as f64 * 3.0, 0.0, 0.0), 1.0))
            .collect();
        let u = Sdf::union(0.5, items.clone());
        for i in 0..100 {
            let p = P3::new(i as f64 * 0.3 - 1.0, 0.7, 0.1);
            let plain = items
                .iter()
                .map(|s| s.eval(&p))
                .fold(f64::INFINITY, |a, b| {
                    if a.is_finite() { smin(a, b, 0.5) } else { b }
                });
            assert!((u.eval(&p) - plain).abs() < 1e-12);
        }
    }

    #[test]
    fn projection_lands_on_the_level_set() {
        let s = Sdf::sphere(P3::origin(), 1.0);
        let q = s.project(&P3::new(0.3, 0.2, 0.1), -0.1, 1e-4, 20, 1.0);
        assert!((q.coords.norm() - 0.9).abs() < 1e-6);
    }
}
