//! Muscles as swept slabs: a mid-surface spanned between an origin ridge and an insertion
//! ridge, thickened with lens-shaped (elliptic) cross sections that close to a knife-edge
//! ridge at both ends.
//!
//! Parametrisation: `u` runs along the fibres from the origin (0) to the insertion (1), `v`
//! across the muscle (0..1). A cross section at `u` is the closed curve
//! `S(u, v(φ)) ± n(u, v(φ)) · H(u) · sin φ` with `v = (1 − cos φ) / 2`: an ellipse of semi-axes
//! `W/2` and `H` laid on the mid-surface. `H` rises from zero at each end along a quarter
//! ellipse, so the ends close smoothly onto a ridge line; the ridge is a row of shared
//! vertices, which keeps the surface a closed 2-manifold.

use crate::polygonize::TriMesh;
use crate::sdf::{Aabb, P3, Sdf, V3};

/// A polyline across the muscle, with a `v` value (0..1, increasing) at each point.
#[derive(Clone, Debug)]
pub(crate) struct CrossCurve {
    pub points: Vec<P3>,
    pub v: Vec<f64>,
}

impl CrossCurve {
    /// A curve through `points` with `v` proportional to arc length.
    pub fn by_length(points: Vec<P3>) -> CrossCurve {
        let mut s = vec![0.0];
        for w in points.windows(2) {
            let last = s[s.len() - 1];
            s.push(last + (w[1] - w[0]).norm());
        }
        let total = s[s.len() - 1].max(1e-12);
        CrossCurve { v: s.iter().map(|x| x / total).collect(), points }
    }

    /// A curve with explicit `v` knots.
    pub fn with_knots(points: Vec<P3>, v: Vec<f64>) -> CrossCurve {
        CrossCurve { points, v }
    }

    /// The point at `v` (piecewise linear).
    pub fn at(&self, v: f64) -> P3 {
        let n = self.points.len();
        if n == 1 {
            return self.points[0];
        }
        let mut i = 0;
        while i + 2 < n && self.v[i + 1] < v {
            i += 1;
        }
        let (a, b) = (self.v[i], self.v[i + 1]);
        let t = if b > a { ((v - a) / (b - a)).clamp(0.0, 1.0) } else { 0.0 };
        self.points[i] + (self.points[i + 1] - self.points[i]) * t
    }
}

/// What to avoid while shaping a muscle's belly.
pub(crate) struct Obstacle<'a> {
    pub sdf: &'a Sdf,
    pub bounds: Aabb,
}

/// The layer a muscle's belly is laid in: the level set `-depth` of an envelope.
pub(crate) struct Layer<'a> {
    pub envelope: &'a Sdf,
    pub depth: f64,
}

/// The shape of one muscle.
pub(crate) struct MuscleSpec<'a> {
    /// Cross curves from the origin ridge (first) to the insertion ridge (last).
    pub curves: Vec<CrossCurve>,
    /// Full thickness of the belly in metres.
    pub thickness: f64,
    /// Lengths of the thickness ramps at the origin and the insertion, in metres.
    pub ramps: [f64; 2],
    /// Fraction of the length at each end left untouched by the layer and the obstacles.
    pub free_ends: [f64; 2],
    /// Optional layer the belly is projected onto.
    pub layer: Option<Layer<'a>>,
    /// Bodies the belly keeps `clearance` away from.
    pub obstacles: Vec<Obstacle<'a>>,
    /// Gap kept from the obstacles, in metres.
    pub clearance: f64,
    /// Target edge length in metres.
    pub edge: f64,
}

/// A swept muscle: its mesh and the spheres whose union approximates it.
pub(crate) struct Muscle {
    pub mesh: TriMesh,
    pub spheres: Vec<(P3, f64)>,
}

const FINE_V: usize = 48;
const FINE_U: usize = 160;

fn catmull_rom(p: &[P3], t: &[f64], x: f64) -> P3 {
    // Non-uniform Catmull-Rom (Barry-Goldman) through p with knots t, ends extrapolated.
    let n = p.len();
    if n == 1 {
        return p[0];
    }
    let mut i = 0;
    while i + 2 < n && t[i + 1] < x {
        i += 1;
    }
    let get = |k: isize| -> (P3, f64) {
        if k < 0 {
            (p[0] + (p[0] - p[1]), t[0] - (t[1] - t[0]))
        } else if k as usize >= n {
            (p[n - 1] + (p[n - 1] - p[n - 2]), t[n - 1] + (t[n - 1] - t[n - 2]))
        } else {
            (p[k as usize], t[k as usize])
        }
    };
    let (p0, t0) = get(i as isize - 1);
    let (p1, t1) = get(i as isize);
    let (p2, t2) = get(i as isize + 1);
    let (p3, t3) = get(i as isize + 2);
    let lerp = |a: P3, b: P3, ta: f64, tb: f64| {
        if (tb - ta).abs() < 1e-15 { a } else { a + (b - a) * ((x - ta) / (tb - ta)) }
    };
    let a1 = lerp(p0, p1, t0, t1);
    let a2 = lerp(p1, p2, t1, t2);
    let a3 = lerp(p2, p3, t2, t3);
    let b1 = lerp(a1, a2, t0, t2);
    let b2 = lerp(a2, a3, t1, t3);
    lerp(b1, b2, t1, t2)
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Builds the muscle.
pub(crate) fn sweep(spec: &MuscleSpec) -> Muscle {
    let m = spec.curves.len();
    // Knots in u from the chord lengths of the middle fibre.
    let mid: Vec<P3> = spec.curves.iter().map(|c| c.at(0.5)).collect();
    let mut knots = vec![0.0];
    for w in mid.windows(2) {
        let last = knots[knots.len() - 1];
        knots.push(last + (w[1] - w[0]).norm().sqrt().max(1e-9));
    }
    let total = knots[m - 1];
    for k in &mut knots {
        *k /= total;
    }
    // Fine grid of the mid-surface.
    let fine_v: Vec<f64> = (0..=FINE_V).map(|j| j as f64 / FINE_V as f64).collect();
    let fine_u: Vec<f64> = (0..=FINE_U).map(|i| i as f64 / FINE_U as f64).collect();
    let mut grid: Vec<Vec<P3>> = fine_u
        .iter()
        .map(|&u| {
            fine_v
                .iter()
                .map(|&v| {
                    let pts: Vec<P3> = spec.curves.iter().map(|c| c.at(v)).collect();
                    catmull_rom(&pts, &knots, u)
                })
                .collect()
        })
        .collect();
    // Arc length along the middle fibre, for the end weights and the thickness profile.
    let fibre_len = |g: &Vec<Vec<P3>>| -> Vec<f64> {
        let mut s = vec![0.0];
        for i in 1..g.len() {
            let last = s[i - 1];
            s.push(last + (g[i][FINE_V / 2] - g[i - 1][FINE_V / 2]).norm());
        }
        s
    };
    let s0 = fibre_len(&grid);
    let length = s0[FINE_U];
    let weight = |s: f64| {
        let a = spec.free_ends[0] * length;
        let b = spec.free_ends[1] * length;
        smoothstep(s / a.max(1e-9)) * smoothstep((length - s) / b.max(1e-9))
    };
    let half_t = spec.thickness * 0.5;
    let profile_in = |s: f64, length: f64| -> f64 {
        let [r0, r1] = spec.ramps;
        let mut h = 1.0;
        if s < r0 {
            let x = 1.0 - s / r0;
            h = (1.0 - x * x).max(0.0).sqrt();
        }
        if length - s < r1 {
            let x = 1.0 - (length - s) / r1;
            h = h.min((1.0 - x * x).max(0.0).sqrt());
        }
        half_t * h
    };
    // Layer projection and obstacle avoidance of the belly.
    if spec.layer.is_some() || !spec.obstacles.is_empty() {
        for i in 1..FINE_U {
            let w = weight(s0[i]);
            if w <= 0.0 {
                continue;
            }
            let h_here = profile_in(s0[i], length);
            for j in 0..=FINE_V {
                let mut p = grid[i][j];
                if let Some(layer) = &spec.layer {
                    let q = layer.envelope.project(&p, -layer.depth, 1e-4, 6, 0.02);
                    p += (q - p) * w;
                }
                let lens = h_here * 2.0 * (fine_v[j] * (1.0 - fine_v[j])).sqrt();
                for _ in 0..4 {
                    let mut moved = false;
                    for ob in &spec.obstacles {
                        let need = lens + spec.clearance;
                        if ob.bounds.distance(&p) > need {
                            continue;
                        }
                        let (f, g) = ob.sdf.gradient(&p, 1e-4);
                        if f < need {
                            let gn = g.norm();
                            if gn > 1e-9 {
                                p += g * ((need - f) * w / gn);
                                moved = true;
                            }
                        }
                    }
                    if !moved {
                        break;
                    }
                }
                grid[i][j] = p;
            }
        }
    }
    let s = fibre_len(&grid);
    let length = s[FINE_U];
    let profile = |x: f64| profile_in(x, length);
    // Normals of the mid-surface.
    let normal_at = |i: usize, j: usize| -> V3 {
        let du = grid[(i + 1).min(FINE_U)][j] - grid[i.saturating_sub(1)][j];
        let dv = grid[i][(j + 1).min(FINE_V)] - grid[i][j.saturating_sub(1)];
        let n = du.cross(&dv);
        let l = n.norm();
        if l > 1e-15 { n / l } else { V3::z() }
    };
    // Rings: uniform in arc length of the profile curve (s, H(s)).
    let mut prof = vec![0.0];
    for i in 1..=FINE_U {
        let ds = s[i] - s[i - 1];
        let dh = profile(s[i]) - profile(s[i - 1]);
        let last = prof[i - 1];
        prof.push(last + (ds * ds + dh * dh).sqrt());
    }
    let prof_len = prof[FINE_U];
    let rings = ((prof_len / spec.edge).round() as usize).max(4);
    // Widths and ring vertex count.
    let width_of = |row: &Vec<P3>| -> Vec<f64> {
        let mut w = vec![0.0];
        for j in 1..row.len() {
            let last = w[j - 1];
            w.push(last + (row[j] - row[j - 1]).norm());
        }
        w
    };
    let max_w = grid.iter().map(|r| *width_of(r).last().unwrap_or(&0.0)).fold(0.0, f64::max);
    let half_n = (((max_w + half_t * 1.2) / spec.edge).round() as usize).max(3);
    let n_ring = 2 * half_n;

    // Interpolate the fine grid at fractional (fu, v-by-width).
    let sample = |fu: f64| -> (Vec<P3>, Vec<V3>, Vec<f64>, f64) {
        let i = (fu.floor() as usize).min(FINE_U - 1);
        let t = fu - i as f64;
        let row: Vec<P3> = (0..=FINE_V).map(|j| grid[i][j] + (grid[i + 1][j] - grid[i][j]) * t).collect();
        let nrm: Vec<V3> = (0..=FINE_V)
            .map(|j| {
                let n = normal_at(i, j) * (1.0 - t) + normal_at(i + 1, j) * t;
                let l = n.norm();
                if l > 1e-15 { n / l } else { V3::z() }
            })
            .collect();
        let w = width_of(&row);
        let sh = s[i] + (s[i + 1] - s[i]) * t;
        (row, nrm, w, profile(sh))
    };
    let locate = |w: &Vec<f64>, x: f64| -> (usize, f64) {
        let mut j = 0;
        while j + 2 < w.len() && w[j + 1] < x {
            j += 1;
        }
        let t = if w[j + 1] > w[j] { ((x - w[j]) / (w[j + 1] - w[j])).clamp(0.0, 1.0) } else { 0.0 };
        (j, t)
    };

    let mut mesh = TriMesh::default();
    let mut spheres = Vec::new();
    let mut ring_ids: Vec<Vec<u32>> = Vec::with_capacity(rings + 1);
    for r in 0..=rings {
        let target = prof_len * r as f64 / rings as f64;
        let mut i = 0;
        while i + 1 < FINE_U && prof[i + 1] < target {
            i += 1;
        }
        let t = if prof[i + 1] > prof[i] { ((target - prof[i]) / (prof[i + 1] - prof[i])).clamp(0.0, 1.0) } else { 0.0 };
        let (row, nrm, w, h) = sample(i as f64 + t);
        let h = if r == 0 || r == rings { 0.0 } else { h };
        let width = *w.last().unwrap_or(&0.0);
        // Lens half: arc-length resampling in the (width, thickness) plane.
        const PHI: usize = 96;
        let mut lens_s = vec![0.0];
        let lens_pt = |k: usize| {
            let phi = std::f64::consts::PI * k as f64 / PHI as f64;
            (width * (1.0 - phi.cos()) * 0.5, h * phi.sin())
        };
        for k in 1..=PHI {
            let (a, b) = (lens_pt(k - 1), lens_pt(k));
            let last = lens_s[k - 1];
            lens_s.push(last + ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt());
        }
        let lens_total = lens_s[PHI];
        let mut half: Vec<(f64, f64)> = Vec::with_capacity(half_n + 1);
        for k in 0..=half_n {
            let target = lens_total * k as f64 / half_n as f64;
            let mut q = 0;
            while q + 1 < PHI && lens_s[q + 1] < target {
                q += 1;
            }
            let tt = if lens_s[q + 1] > lens_s[q] { ((target - lens_s[q]) / (lens_s[q + 1] - lens_s[q])).clamp(0.0, 1.0) } else { 0.0 };
            let (a, b) = (lens_pt(q), lens_pt(q + 1));
            half.push((a.0 + (b.0 - a.0) * tt, a.1 + (b.1 - a.1) * tt));
        }
        let at = |x: f64, off: f64| -> P3 {
            let (j, tt) = locate(&w, x);
            let p = row[j] + (row[j + 1] - row[j]) * tt;
            let n = nrm[j] * (1.0 - tt) + nrm[j + 1] * tt;
            p + n.normalize() * off
        };
        let mut ids = Vec::new();
        if r == 0 || r == rings {
            for &(x, _) in &half {
                ids.push(mesh.positions.len() as u32);
                mesh.positions.push(at(x, 0.0));
            }
        } else {
            for (k, &(x, y)) in half.iter().enumerate().take(half_n + 1) {
                let _ = k;
                ids.push(mesh.positions.len() as u32);
                mesh.positions.push(at(x, y));
            }
            for k in (1..half_n).rev() {
                let (x, y) = half[k];
                ids.push(mesh.positions.len() as u32);
                mesh.positions.push(at(x, -y));
            }
            // Spheres for the skin clearance: centres on the mid-surface.
            let step = (h.max(spec.edge)).max(1e-4);
            let count = ((width / step).ceil() as usize).max(1);
            for k in 0..=count {
                let x = width * k as f64 / count as f64;
                let v = x / width.max(1e-12);
                let rad = h * 2.0 * (v * (1.0 - v)).max(0.0).sqrt();
                spheres.push((at(x, 0.0), rad));
            }
        }
        ring_ids.push(ids);
    }
    // Triangles. `end` marks a ridge end vertex: quads touching one must split along the
    // diagonal through it, or the quads above and below the ridge would share a diagonal.
    let quad = |mesh: &mut TriMesh, q: [u32; 4], end: [bool; 4]| {
        let [a, b, c, d] = q;
        let p = |i: u32| mesh.positions[i as usize];
        let ac = if end[0] || end[2] {
            true
        } else if end[1] || end[3] {
            false
        } else {
            (p(a) - p(c)).norm_squared() <= (p(b) - p(d)).norm_squared()
        };
        if ac {
            mesh.triangles.push([a, b, c]);
            mesh.triangles.push([a, c, d]);
        } else {
            mesh.triangles.push([a, b, d]);
            mesh.triangles.push([b, c, d]);
        }
    };
    let ridge_index = |k: usize| k.min(n_ring - k);
    for r in 0..rings {
        let (lo, hi) = (&ring_ids[r], &ring_ids[r + 1]);
        for k in 0..n_ring {
            let k1 = (k + 1) % n_ring;
            let is_end = |j: usize| j == 0 || j == half_n;
            let (a, b, ea, eb) = if r == 0 {
                let (x, y) = (ridge_index(k), ridge_index(k1));
                (lo[x], lo[y], is_end(x), is_end(y))
            } else {
                (lo[k], lo[k1], false, false)
            };
            let (c, d, ec, ed) = if r + 1 == rings {
                let (x, y) = (ridge_index(k1), ridge_index(k));
                (hi[x], hi[y], is_end(x), is_end(y))
            } else {
                (hi[k1], hi[k], false, false)
            };
            quad(&mut mesh, [a, b, c, d], [ea, eb, ec, ed]);
        }
    }
    // Outward orientation.
    let vol: f64 = mesh
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize].coords);
            a.dot(&b.cross(&c))
        })
        .sum();
    if vol < 0.0 {
        for t in &mut mesh.triangles {
            t.swap(1, 2);
        }
    }
    Muscle { mesh, spheres }
}

/// A union of spheres as a distance function (exact outside, capped at `reach`), with a
/// dense grid of candidate lists: each cell lists the spheres whose surface comes within
/// `reach` of it, so a query looks at one cell.
pub(crate) struct SphereSet {
    origin: P3,
    cell: f64,
    dims: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
    spheres: Vec<(P3, f64)>,
    reach: f64,
    bounds: Aabb,
}

impl std::fmt::Debug for SphereSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SphereSet({} spheres, reach {})", self.spheres.len(), self.reach)
    }
}

impl SphereSet {
    /// Indexes `spheres`; queries farther than `reach` from every sphere return `reach`.
    pub fn new(spheres: Vec<(P3, f64)>, reach: f64) -> SphereSet {
        let mut bounds = Aabb::empty();
        for (c, r) in &spheres {
            bounds = bounds.union(&Aabb { min: c - V3::repeat(*r), max: c + V3::repeat(*r) });
        }
        let grid = bounds.expand(reach);
        let ext = if grid.is_empty() { V3::zeros() } else { grid.max - grid.min };
        let mut cell = (reach * 0.5).max(1e-4);
        // Keep the grid below about four million cells.
        while (ext.x / cell + 1.0) * (ext.y / cell + 1.0) * (ext.z / cell + 1.0) > 4.0e6 {
            cell *= 1.5;
        }
        let dims = [
            (ext.x / cell).ceil() as usize + 1,
            (ext.y / cell).ceil() as usize + 1,
            (ext.z / cell).ceil() as usize + 1,
        ];
        let origin = grid.min;
        let total = dims[0] * dims[1] * dims[2];
        let range = |c: &P3, r: f64| -> [(usize, usize); 3] {
            let lo = c - V3::repeat(r + reach) - origin.coords;
            let hi = c + V3::repeat(r + reach) - origin.coords;
            let f = |x: f64, n: usize| ((x / cell).floor().max(0.0) as usize).min(n - 1);
            [(f(lo.x, dims[0]), f(hi.x, dims[0])), (f(lo.y, dims[1]), f(hi.y, dims[1])), (f(lo.z, dims[2]), f(hi.z, dims[2]))]
        };
        let mut count = vec![0u32; total + 1];
        for (c, r) in &spheres {
            let [x, y, z] = range(&P3::from(c.coords), *r);
            for i in x.0..=x.1 {
                for j in y.0..=y.1 {
                    for k in z.0..=z.1 {
                        count[(i * dims[1] + j) * dims[2] + k + 1] += 1;
                    }
                }
            }
        }
        for i in 0..total {
            count[i + 1] += count[i];
        }
        let start = count.clone();
        let mut fill = count;
        let mut items = vec![0u32; start[total] as usize];
        for (s, (c, r)) in spheres.iter().enumerate() {
            let [x, y, z] = range(&P3::from(c.coords), *r);
            for i in x.0..=x.1 {
                for j in y.0..=y.1 {
                    for k in z.0..=z.1 {
                        let cidx = (i * dims[1] + j) * dims[2] + k;
                        items[fill[cidx] as usize] = s as u32;
                        fill[cidx] += 1;
                    }
                }
            }
        }
        SphereSet { origin, cell, dims, start, items, spheres, reach, bounds }
    }

    /// Bounds of the union.
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// Distance to the union, capped at `reach`.
    pub fn eval(&self, p: &P3) -> f64 {
        let q = p - self.origin;
        let idx = |x: f64, n: usize| -> Option<usize> {
            let i = (x / self.cell).floor();
            (i >= 0.0 && (i as usize) < n).then_some(i as usize)
        };
        let (Some(i), Some(j), Some(k)) = (idx(q.x, self.dims[0]), idx(q.y, self.dims[1]), idx(q.z, self.dims[2])) else {
            return self.reach;
        };
        let c = (i * self.dims[1] + j) * self.dims[2] + k;
        let mut best = self.reach;
        for &s in &self.items[self.start[c] as usize..self.start[c + 1] as usize] {
            let (centre, r) = self.spheres[s as usize];
            best = best.min((p - centre).norm() - r);
        }
        best
    }
}
