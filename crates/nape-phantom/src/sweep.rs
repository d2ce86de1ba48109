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
        CrossCurve {
            v: s.iter().map(|x| x / total).collect(),
            points,
        }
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
        let t = if b > a {
            ((v - a) / (b - a)).clamp(0.0, 1.0)
        } else {
            0.0
        };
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
    /// Values of `v` (multiples of `1 / FINE_V`) that get a column of vertices of their own,
    /// so that the ridge points placed there are vertices of the mesh.
    pub pins: Vec<f64>,
}

/// A swept muscle: its mesh and the spheres whose union approximates it.
pub(crate) struct Muscle {
    pub mesh: TriMesh,
    pub spheres: Vec<(P3, f64)>,
}

/// Columns (across the muscle) of the fine grid the mid-surface is sampled on.
pub(crate) const FINE_V: usize = 48;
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
            (
                p[n - 1] + (p[n - 1] - p[n - 2]),
                t[n - 1] + (t[n - 1] - t[n - 2]),
            )
        } else {
            (p[k as usize], t[k as usize])
        }
    };
    let (p0, t0) = get(i as isize - 1);
    let (p1, t1) = get(i as isize);
    let (p2, t2) = get(i as isize + 1);
    let (p3, t3) = get(i as isize + 2);
    let lerp = |a: P3, b: P3, ta: f64, tb: f64| {
        if (tb - ta).abs() < 1e-15 {
            a
        } else {
            a + (b - a) * ((x - ta) / (tb - ta))
        }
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

/// The fine grid of mid-surface samples, `grid[i][j]` at `u_i`, `v_j`.
type Grid = Vec<Vec<P3>>;

fn fibre_lengths(g: &Grid) -> Vec<f64> {
    let mut s = vec![0.0];
    for i in 1..g.len() {
        let last = s[i - 1];
        s.push(last + (g[i][FINE_V / 2] - g[i - 1][FINE_V / 2]).norm());
    }
    s
}

/// Laplacian smoothing of the grid, each point moving by its weight (rows along `u`,
/// columns along `v`).
fn smooth_grid(g: &mut Grid, w: &[f64], along_u: usize, along_v: usize) {
    for _ in 0..along_u {
        let old = g.clone();
        for i in 1..FINE_U {
            for j in 0..=FINE_V {
                let lap = old[i - 1][j].coords + old[i + 1][j].coords - old[i][j].coords * 2.0;
                g[i][j] += lap * (0.25 * w[i]);
            }
        }
    }
    for _ in 0..along_v {
        let old = g.clone();
        for i in 1..FINE_U {
            for j in 1..FINE_V {
                let lap = old[i][j - 1].coords + old[i][j + 1].coords - old[i][j].coords * 2.0;
                g[i][j] += lap * (0.25 * w[i]);
            }
        }
    }
}

/// The lens factor across the muscle: half-thickness at `v` relative to the middle.
fn lens(v: f64) -> f64 {
    2.0 * (v * (1.0 - v)).max(0.0).sqrt()
}

fn normal_at(g: &Grid, i: usize, j: usize) -> V3 {
    let du = g[(i + 1).min(FINE_U)][j] - g[i.saturating_sub(1)][j];
    let dv = g[i][(j + 1).min(FINE_V)] - g[i][j.saturating_sub(1)];
    let n = du.cross(&dv);
    let l = n.norm();
    if l > 1e-15 { n / l } else { V3::z() }
}

/// Pushes the belly out of the obstacles (each point by its weight).
fn push(g: &mut Grid, w: &[f64], half: &[f64], spec: &MuscleSpec) {
    for i in 1..FINE_U {
        if w[i] <= 0.0 {
            continue;
        }
        for (j, point) in g[i].iter_mut().enumerate() {
            let need = half[i] * lens(j as f64 / FINE_V as f64) + spec.clearance;
            let mut p = *point;
            for _ in 0..4 {
                let mut moved = false;
                for ob in &spec.obstacles {
                    if ob.bounds.distance(&p) > need {
                        continue;
                    }
                    let (f, grad) = ob.sdf.gradient(&p, 1e-4);
                    let gn = grad.norm();
                    if f < need && gn > 1e-9 {
                        p += grad * ((need - f) * w[i] / gn);
                        moved = true;
                    }
                }
                if !moved {
                    break;
                }
            }
            *point = p;
        }
    }
}

/// Builds the muscle.
pub(crate) fn sweep(spec: &MuscleSpec) -> Muscle {
    let m = spec.curves.len();
    // Knots in u from the (square-rooted) chord lengths of the middle fibre.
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
    let fine_v: Vec<f64> = (0..=FINE_V).map(|j| j as f64 / FINE_V as f64).collect();
    let mut grid: Grid = (0..=FINE_U)
        .map(|i| {
            let u = i as f64 / FINE_U as f64;
            fine_v
                .iter()
                .map(|&v| {
                    let pts: Vec<P3> = spec.curves.iter().map(|c| c.at(v)).collect();
                    catmull_rom(&pts, &knots, u)
                })
                .collect()
        })
        .collect();
    let half_t = spec.thickness * 0.5;
    let profile = |s: f64, length: f64| -> f64 {
        let [r0, r1] = spec.ramps;
        let mut h: f64 = 1.0;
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
    let weights = |s: &[f64]| -> Vec<f64> {
        let length = s[FINE_U];
        let a = (spec.free_ends[0] * length).max(1e-9);
        let b = (spec.free_ends[1] * length).max(1e-9);
        s.iter()
            .map(|&x| smoothstep(x / a) * smoothstep((length - x) / b))
            .collect()
    };
    let s0 = fibre_lengths(&grid);
    let w = weights(&s0);
    let half0: Vec<f64> = s0.iter().map(|&x| profile(x, s0[FINE_U])).collect();
    // Belly: into the layer, smoothed, out of the obstacles.
    if let Some(layer) = &spec.layer {
        for i in 1..FINE_U {
            if w[i] <= 0.0 {
                continue;
            }
            for p in grid[i].iter_mut() {
                let q = layer.envelope.project(p, -layer.depth, 1e-4, 6, 0.02);
                *p += (q - *p) * w[i];
            }
        }
        smooth_grid(&mut grid, &w, 20, 4);
    }
    if !spec.obstacles.is_empty() {
        push(&mut grid, &w, &half0, spec);
        smooth_grid(&mut grid, &w, 12, 4);
        push(&mut grid, &w, &half0, spec);
        smooth_grid(&mut grid, &w, 4, 2);
    }
    let s = fibre_lengths(&grid);
    let length = s[FINE_U];
    // Half-thickness per fine row: the profile, capped so that no offset folds
    // (half-thickness times curvature at most 0.6, along u and across v).
    let width_of = |row: &[P3]| -> Vec<f64> {
        let mut acc = vec![0.0];
        for j in 1..row.len() {
            let last = acc[j - 1];
            acc.push(last + (row[j] - row[j - 1]).norm());
        }
        acc
    };
    // Curvature over a stencil about one half-thickness wide (finer stencils only see the
    // noise of the pushes).
    let du_mean = length / FINE_U as f64;
    let dv_mean = grid
        .iter()
        .map(|r| *width_of(r).last().unwrap_or(&0.0))
        .sum::<f64>()
        / ((FINE_U + 1) * FINE_V) as f64;
    let ku = ((half_t / du_mean.max(1e-12)).ceil() as usize).clamp(1, FINE_U / 8);
    let kv = ((half_t / dv_mean.max(1e-12)).ceil() as usize).clamp(1, FINE_V / 8);
    let mut cap = vec![f64::INFINITY; FINE_U + 1];
    for i in ku..=FINE_U - ku {
        for j in kv..=FINE_V - kv {
            let n = normal_at(&grid, i, j);
            let (a, c) = (grid[i - ku][j], grid[i + ku][j]);
            let du = 0.5 * (a - c).norm();
            let (b, d) = (grid[i][j - kv], grid[i][j + kv]);
            let dv = 0.5 * (b - d).norm();
            let au = (a.coords + c.coords - grid[i][j].coords * 2.0) / (du * du).max(1e-18);
            let av = (b.coords + d.coords - grid[i][j].coords * 2.0) / (dv * dv).max(1e-18);
            let k = au.dot(&n).abs().max(av.dot(&n).abs());
            let l = lens(fine_v[j]);
            if k > 0.0 && l > 0.0 {
                cap[i] = cap[i].min(0.6 / (k * l));
            }
        }
    }
    // The cap may change by at most 0.25 per unit length along the fibres, so the
    // thickness never steps.
    let mut env = cap.clone();
    for i in 1..=FINE_U {
        env[i] = env[i].min(env[i - 1] + 0.25 * (s[i] - s[i - 1]));
    }
    for i in (0..FINE_U).rev() {
        env[i] = env[i].min(env[i + 1] + 0.25 * (s[i + 1] - s[i]));
    }
    let half: Vec<f64> = (0..=FINE_U)
        .map(|i| profile(s[i], length).min(env[i]))
        .collect();
    // Rings: uniform in arc length of the profile curve (mean fibre length, half).
    let cols = [0, FINE_V / 4, FINE_V / 2, 3 * FINE_V / 4, FINE_V];
    let mut prof = vec![0.0];
    for i in 1..=FINE_U {
        let ds = cols
            .iter()
            .map(|&j| (grid[i][j] - grid[i - 1][j]).norm())
            .sum::<f64>()
            / cols.len() as f64;
        let dh = half[i] - half[i - 1];
        let last = prof[i - 1];
        prof.push(last + (ds * ds + dh * dh).sqrt());
    }
    let prof_len = prof[FINE_U];
    let rings = ((prof_len / spec.edge).round() as usize).max(4);
    let mean_w = grid
        .iter()
        .map(|r| *width_of(r).last().unwrap_or(&0.0))
        .sum::<f64>()
        / (FINE_U + 1) as f64;
    let half_n = (((mean_w + half_t * 1.2) / spec.edge).round() as usize).max(3);
    let n_ring = 2 * half_n;

    // Vertices along the rings sit at one common set of `v` values, so that the ring-to-ring
    // edges follow the fibres. The set comes from the average width distribution (the mean
    // over the rows of the arc-length fraction at each `v`) and the lens of the thickest row.
    let rows_w: Vec<Vec<f64>> = grid.iter().map(|r| width_of(r)).collect();
    let mut mean_frac = vec![0.0; FINE_V + 1];
    let mut mean_width = 0.0;
    for w in &rows_w {
        let total = w[FINE_V].max(1e-12);
        for j in 0..=FINE_V {
            mean_frac[j] += w[j] / total / (FINE_U + 1) as f64;
        }
        mean_width += w[FINE_V] / (FINE_U + 1) as f64;
    }
    mean_frac[FINE_V] = 1.0;
    let h_max = half.iter().copied().fold(0.0, f64::max);
    // Half lens of the representative row: width fraction and lens factor per vertex.
    let mut lens_frac: Vec<(f64, f64)> = {
        const PHI: usize = 96;
        let pt = |k: usize| {
            let phi = std::f64::consts::PI * k as f64 / PHI as f64;
            (mean_width * (1.0 - phi.cos()) * 0.5, h_max * phi.sin())
        };
        let mut acc = vec![0.0];
        for k in 1..=PHI {
            let (a, b) = (pt(k - 1), pt(k));
            let last = acc[k - 1];
            acc.push(last + ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt());
        }
        let total = acc[PHI];
        (0..=half_n)
            .map(|k| {
                let target = total * k as f64 / half_n as f64;
                let mut q = 0;
                while q + 1 < PHI && acc[q + 1] < target {
                    q += 1;
                }
                let tt = if acc[q + 1] > acc[q] {
                    ((target - acc[q]) / (acc[q + 1] - acc[q])).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let phi = std::f64::consts::PI * (q as f64 + tt) / PHI as f64;
                let frac = (1.0 - phi.cos()) * 0.5;
                (frac, phi.sin())
            })
            .collect()
    };
    // Fine-grid v coordinate (index + fraction) of each width fraction.
    let v_of = |frac: f64| -> f64 {
        let mut j = 0;
        while j + 1 < FINE_V && mean_frac[j + 1] < frac {
            j += 1;
        }
        let d = mean_frac[j + 1] - mean_frac[j];
        let t = if d > 0.0 {
            ((frac - mean_frac[j]) / d).clamp(0.0, 1.0)
        } else {
            0.0
        };
        j as f64 + t
    };
    let mut v_k: Vec<f64> = lens_frac.iter().map(|&(f, _)| v_of(f)).collect();
    // Pinned columns: the nearest vertex column moves onto the pin (by at most half the
    // spacing, so the columns stay in order), with the lens factor of its new width fraction.
    for &pin in &spec.pins {
        let fv = pin * FINE_V as f64;
        let nearest =
            (0..=half_n).min_by(|&a, &b| (v_k[a] - fv).abs().total_cmp(&(v_k[b] - fv).abs()));
        if let Some(k) = nearest {
            v_k[k] = fv;
            let j = (fv.floor() as usize).min(FINE_V - 1);
            let frac = mean_frac[j] + (mean_frac[j + 1] - mean_frac[j]) * (fv - j as f64);
            lens_frac[k] = (frac, lens(frac));
        }
    }
    // Mid-surface point and unit normal at fractional fine indices.
    let surface = |fu: f64, fv: f64| -> (P3, V3) {
        let i = (fu.floor() as usize).min(FINE_U - 1);
        let j = (fv.floor() as usize).min(FINE_V - 1);
        let (tu, tv) = (fu - i as f64, fv - j as f64);
        let bil = |a: V3, b: V3, c: V3, d: V3| {
            a * ((1.0 - tu) * (1.0 - tv))
                + b * (tu * (1.0 - tv))
                + c * (tu * tv)
                + d * ((1.0 - tu) * tv)
        };
        let p = bil(
            grid[i][j].coords,
            grid[i + 1][j].coords,
            grid[i + 1][j + 1].coords,
            grid[i][j + 1].coords,
        );
        let n = bil(
            normal_at(&grid, i, j),
            normal_at(&grid, i + 1, j),
            normal_at(&grid, i + 1, j + 1),
            normal_at(&grid, i, j + 1),
        );
        let l = n.norm();
        (P3::from(p), if l > 1e-15 { n / l } else { V3::z() })
    };
    // Fine row (fractional) and half-thickness of each ring.
    let ring_u: Vec<(f64, f64)> = (0..=rings)
        .map(|r| {
            let target = prof_len * r as f64 / rings as f64;
            let mut i = 0;
            while i + 1 < FINE_U && prof[i + 1] < target {
                i += 1;
            }
            let t = if prof[i + 1] > prof[i] {
                ((target - prof[i]) / (prof[i + 1] - prof[i])).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let h = if r == 0 || r == rings {
                0.0
            } else {
                half[i] + (half[i + 1] - half[i]) * t
            };
            (i as f64 + t, h)
        })
        .collect();

    let mut mesh = TriMesh::default();
    let mut spheres = Vec::new();
    let mut ring_ids: Vec<Vec<u32>> = Vec::with_capacity(rings + 1);
    for (r, &(fu, h)) in ring_u.iter().enumerate() {
        let mut ids = Vec::new();
        let mut put = |p: P3, mesh: &mut TriMesh| {
            ids.push(mesh.positions.len() as u32);
            mesh.positions.push(p);
        };
        if r == 0 || r == rings {
            for &fv in &v_k {
                put(surface(fu, fv).0, &mut mesh);
            }
        } else {
            for (k, &fv) in v_k.iter().enumerate() {
                let (p, n) = surface(fu, fv);
                put(p + n * (h * lens_frac[k].1), &mut mesh);
            }
            for k in (1..half_n).rev() {
                let (p, n) = surface(fu, v_k[k]);
                put(p - n * (h * lens_frac[k].1), &mut mesh);
            }
            // Spheres for the skin clearance: centres on the mid-surface.
            let step = h.max(spec.edge).max(1e-4);
            let count = ((mean_width / step).ceil() as usize).max(1);
            for k in 0..=count {
                let frac = k as f64 / count as f64;
                let fv = v_of(frac);
                spheres.push((surface(fu, fv).0, h * lens(frac)));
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
        write!(
            f,
            "SphereSet({} spheres, reach {})",
            self.spheres.len(),
            self.reach
        )
    }
}

impl SphereSet {
    /// Indexes `spheres`; queries farther than `reach` from every sphere return `reach`.
    pub fn new(spheres: Vec<(P3, f64)>, reach: f64) -> SphereSet {
        let mut bounds = Aabb::empty();
        for (c, r) in &spheres {
            bounds = bounds.union(&Aabb {
                min: c - V3::repeat(*r),
                max: c + V3::repeat(*r),
            });
        }
        let grid = bounds.expand(reach);
        let ext = if grid.is_empty() {
            V3::zeros()
        } else {
            grid.max - grid.min
        };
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
            [
                (f(lo.x, dims[0]), f(hi.x, dims[0])),
                (f(lo.y, dims[1]), f(hi.y, dims[1])),
                (f(lo.z, dims[2]), f(hi.z, dims[2])),
            ]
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
        SphereSet {
            origin,
            cell,
            dims,
            start,
            items,
            spheres,
            reach,
            bounds,
        }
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
        let (Some(i), Some(j), Some(k)) = (
            idx(q.x, self.dims[0]),
            idx(q.y, self.dims[1]),
            idx(q.z, self.dims[2]),
        ) else {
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
