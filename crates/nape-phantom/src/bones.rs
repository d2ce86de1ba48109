//! The bones and cartilages as signed distance functions.
//!
//! Every shape is authored in millimetres in a local frame (see [`crate::layout`]). Each
//! bone has a *raw* shape (a smooth union of primitives) and a *final* shape: the raw shape
//! minus its neighbours' raw shapes dilated by a joint gap, which makes the bones pairwise
//! disjoint by construction (the glenoid fossa of the mandible, the clavicular notches of the
//! manubrium and the acromioclavicular facet come out of this carving).

use nalgebra::Matrix3;
use nape_manifest::Role;

use crate::layout::{Frame, Layout, MM, Vertebra, VertebraKind, mm};
use crate::sdf::{P3, Sdf, V3};

/// Joint gap between neighbouring bones, in millimetres.
const GAP: f64 = 1.5;
/// Gap between the mandibular condyle and the glenoid fossa, in millimetres: the articular
/// disc of the temporomandibular joint is about 2-3 mm thick.
const TMJ_GAP: f64 = 3.0;

/// One bone or cartilage file.
pub(crate) struct Bone {
    pub stem: &'static str,
    pub name: &'static str,
    pub role: Role,
    /// Anatomical side (only for naming and mirroring; base parts have manifest side none).
    pub mirror_of: Option<&'static str>,
    pub raw: Sdf,
    pub sdf: Sdf,
}

impl Bone {
    /// Lattice spacing and target edge length at resolution 2, in metres.
    pub fn spacing(&self) -> (f64, f64) {
        let (h, edge) = match self.stem {
            "cranium" => (3.0, 4.5),
            "face" => (2.2, 3.5),
            "sternum" => (2.0, 3.5),
            s if s.starts_with("scapula") => (1.8, 3.5),
            "mandible" => (1.8, 3.0),
            s if s.starts_with("clavicle") => (2.0, 3.0),
            "hyoid" | "thyroid" | "cricoid" => (0.9, 1.8),
            _ => (1.3, 2.4),
        };
        (h * MM, edge * MM)
    }
}

fn axes(f: &Frame) -> Matrix3<f64> {
    Matrix3::from_rows(&[f.ex.transpose(), f.ey.transpose(), f.ez.transpose()])
}

fn ell(f: &Frame, c: (f64, f64, f64), r: (f64, f64, f64)) -> Sdf {
    Sdf::Ellipsoid {
        c: f.p(c.0, c.1, c.2),
        axes: axes(f),
        r: V3::new(f.l(r.0), f.l(r.1), f.l(r.2)),
    }
}

fn cone(f: &Frame, a: (f64, f64, f64), ra: f64, b: (f64, f64, f64), rb: f64) -> Sdf {
    Sdf::Cone {
        a: f.p(a.0, a.1, a.2),
        b: f.p(b.0, b.1, b.2),
        ra: f.l(ra),
        rb: f.l(rb),
    }
}

fn sphere(f: &Frame, c: (f64, f64, f64), r: f64) -> Sdf {
    Sdf::sphere(f.p(c.0, c.1, c.2), f.l(r))
}

fn quad(f: &Frame, q: [(f64, f64, f64); 4], r: f64) -> Sdf {
    let p = q.map(|c| f.p(c.0, c.1, c.2));
    Sdf::quad(p[0], p[1], p[2], p[3], f.l(r))
}

fn chain(f: &Frame, pts: &[(f64, f64, f64)], r: f64, k: f64) -> Sdf {
    let p: Vec<P3> = pts.iter().map(|c| f.p(c.0, c.1, c.2)).collect();
    let radii = vec![f.l(r); p.len()];
    Sdf::chain(&p, &radii, f.l(k))
}

/// Both sides of a left-side primitive: `make(s)` with `s = ±1` multiplying x.
fn pair(make: impl Fn(f64) -> Sdf) -> [Sdf; 2] {
    [make(1.0), make(-1.0)]
}

fn vertebra(v: &Vertebra) -> Sdf {
    let f = &v.frame;
    let (w, d, h) = (v.width, v.depth, v.height);
    let (ty, tz) = v.tip;
    let px = v.pillar_x;
    let tx = v.transverse_x;
    let mut items: Vec<Sdf> = Vec::new();
    let body = |round: f64| Sdf::EllipticCylinder {
        c: f.o,
        axes: axes(f),
        rx: f.l(w * 0.5),
        ry: f.l(d * 0.5),
        hz: f.l(h * 0.5),
        round: f.l(round),
    };
    match v.kind {
        VertebraKind::Atlas => {
            let hz = h * 0.5;
            items.extend(pair(|s| ell(f, (s * 19.0, 4.0, 0.0), (7.5, 10.0, hz))));
            items.push(chain(
                f,
                &[
                    (-13.0, -5.0, 0.0),
                    (-8.0, -10.0, 0.0),
                    (0.0, -12.0, 0.0),
                    (8.0, -10.0, 0.0),
                    (13.0, -5.0, 0.0),
                ],
                3.5,
                1.0,
            ));
            items.push(ell(f, (0.0, -14.0, 0.0), (5.0, 3.5, 5.5)));
            items.push(chain(
                f,
                &[
                    (-17.0, 12.0, 0.0),
                    (-13.0, 22.0, 0.0),
                    (-6.0, 28.0, 0.0),
                    (0.0, 30.0, 0.0),
                    (6.0, 28.0, 0.0),
                    (13.0, 22.0, 0.0),
                    (17.0, 12.0, 0.0),
                ],
                3.2,
                1.0,
            ));
            items.push(ell(f, (0.0, 32.0, -1.0), (5.0, 3.5, 5.0)));
            items.extend(pair(|s| {
                cone(f, (s * 24.0, 4.0, 0.0), 5.0, (s * tx, 6.0, -1.0), 4.0)
            }));
        }
        VertebraKind::Axis => {
            items.push(body(2.0));
            items.push(cone(
                f,
                (0.0, -1.0, h * 0.5 - 3.0),
                5.2,
                (0.0, -1.5, h * 0.5 + 9.5),
                4.3,
            ));
            items.extend(pair(|s| {
                ell(f, (s * 11.5, 1.0, h * 0.5 - 2.0), (6.5, 8.0, 2.5))
            }));
            let lo = -h * 0.5 - 0.6 + 5.0;
            items.extend(pair(|s| {
                cone(
                    f,
                    (s * px, d * 0.5 + 6.0, lo),
                    5.0,
                    (s * px, d * 0.5 + 6.0, 0.0),
                    5.0,
                )
            }));
            items.extend(pair(|s| {
                cone(
                    f,
                    (s * 6.0, d * 0.5 - 2.0, 1.0),
                    3.5,
                    (s * (px - 2.0), d * 0.5 + 5.0, 0.0),
                    4.0,
                )
            }));
            items.extend(pair(|s| {
                cone(f, (s * 8.0, 0.5, 0.0), 3.5, (s * tx, 2.0, -1.0), 3.0)
            }));
            items.extend(pair(|s| {
                cone(
                    f,
                    (s * px, d * 0.5 + 8.0, -1.0),
                    3.5,
                    (0.0, d * 0.5 + 18.0, -3.0),
                    3.8,
                )
            }));
            items.push(cone(
                f,
                (0.0, d * 0.5 + 18.0, -3.0),
                4.5,
                (0.0, ty, tz),
                3.5,
            ));
            items.extend(pair(|s| sphere(f, (s * 3.5, ty, tz), 3.8)));
        }
        VertebraKind::Cervical => {
            items.push(body(2.0));
            let zl = h * 0.5 + 0.6 - 5.0;
            items.extend(pair(|s| {
                cone(
                    f,
                    (s * px, d * 0.5 + 6.0, -zl),
                    5.0,
                    (s * px, d * 0.5 + 6.0, zl),
                    5.0,
                )
            }));
            items.extend(pair(|s| {
                cone(
                    f,
                    (s * (w * 0.5 - 3.0), d * 0.5 - 2.0, 0.5),
                    3.2,
                    (s * (px - 2.0), d * 0.5 + 4.5, 0.0),
                    3.5,
                )
            }));
            items.extend(pair(|s| {
                cone(
                    f,
                    (s * (w * 0.5 - 1.0), 0.5, 0.5),
                    3.6,
                    (s * tx, 3.0, -1.0),
                    3.0,
                )
            }));
            items.extend(pair(|s| {
                cone(
                    f,
                    (s * px, d * 0.5 + 8.0, -1.0),
                    3.0,
                    (0.0, d * 0.5 + 17.0, -2.0),
                    3.0,
                )
            }));
            items.push(cone(
                f,
                (0.0, d * 0.5 + 17.0, -2.0),
                3.2,
                (0.0, ty, tz),
                2.8,
            ));
            if v.label == "C7" {
                items.push(sphere(f, (0.0, ty, tz), 3.8));
            } else {
                items.extend(pair(|s| sphere(f, (s * 3.0, ty, tz), 3.0)));
            }
        }
        VertebraKind::Thoracic => {
            items.push(body(2.5));
            let zl = h * 0.5 + 0.5 - 5.0;
            items.extend(pair(|s| {
                cone(
                    f,
                    (s * px, d * 0.5 + 7.0, -zl),
                    5.0,
                    (s * px, d * 0.5 + 7.0, zl),
                    5.0,
                )
            }));
            items.extend(pair(|s| {
                cone(
                    f,
                    (s * (w * 0.5 - 4.0), d * 0.5 - 2.0, 1.0),
                    3.8,
                    (s * px, d * 0.5 + 5.0, 1.0),
                    4.0,
                )
            }));
            items.extend(pair(|s| {
                cone(
                    f,
                    (s * px, d * 0.5 + 7.0, 2.0),
                    4.8,
                    (s * tx, d * 0.5 + 14.0, 3.0),
                    4.0,
                )
            }));
            items.extend(pair(|s| {
                cone(
                    f,
                    (s * (px - 1.0), d * 0.5 + 9.0, 0.0),
                    3.5,
                    (0.0, d * 0.5 + 18.0, -3.0),
                    3.8,
                )
            }));
            items.push(cone(
                f,
                (0.0, d * 0.5 + 18.0, -3.0),
                4.0,
                (0.0, ty, tz),
                3.2,
            ));
            items.push(sphere(f, (0.0, ty, tz), 3.8));
        }
    }
    Sdf::union(f.l(2.5), items)
}

/// Skull frame helper: the head frame.
fn cranium_raw(f: &Frame) -> Sdf {
    let base_z = f.p(0.0, 0.0, 4.0).z;
    let braincase = ell(f, (0.0, -19.5, 70.0), (75.0, 97.5, 84.0)).intersect(
        Sdf::HalfSpace {
            n: -V3::z(),
            d: -base_z,
        },
        f.l(10.0),
    );
    let mut items = vec![braincase, ell(f, (0.0, 36.0, 22.0), (52.0, 36.0, 22.0))];
    items.extend(pair(|s| ell(f, (s * 19.0, 0.0, 0.0), (6.5, 11.0, 5.0))));
    items.extend(pair(|s| {
        cone(
            f,
            (s * 48.0, -18.0, 18.0),
            8.0,
            (s * 42.0, -24.0, -3.0),
            4.5,
        )
    }));
    Sdf::union(f.l(6.0), items)
}

fn face_raw(f: &Frame) -> Sdf {
    // The body of the maxillae ends in a back wall (the maxillary tuberosities): without it
    // the braincase floor and the bottom of the ellipsoid would meet in a thin knife edge.
    let back = Sdf::HalfSpace {
        n: f.ey,
        d: f.ey.dot(&f.p(0.0, -70.0, 0.0).coords),
    };
    let mut items = vec![ell(f, (0.0, -85.0, 12.0), (34.0, 34.0, 24.0)).intersect(back, f.l(3.0))];
    items.push(chain(
        f,
        &[
            (-28.0, -58.0, -6.0),
            (-26.0, -80.0, -8.0),
            (-15.0, -100.0, -9.0),
            (0.0, -106.0, -9.0),
            (15.0, -100.0, -9.0),
            (26.0, -80.0, -8.0),
            (28.0, -58.0, -6.0),
        ],
        8.0,
        3.0,
    ));
    items.extend(pair(|s| {
        ell(f, (s * 50.0, -80.0, 20.0), (14.0, 15.0, 14.0))
    }));
    items.extend(pair(|s| {
        cone(
            f,
            (s * 56.0, -72.0, 18.0),
            5.0,
            (s * 62.0, -46.0, 20.0),
            4.0,
        )
    }));
    // Frontal processes of the maxillae and the nasal bones, joined to the maxilla. They
    // stand a few millimetres in front of the braincase: grazing it, its carve would leave
    // knife edges along them.
    items.extend(pair(|s| {
        cone(
            f,
            (s * 16.0, -107.0, 22.0),
            5.0,
            (s * 8.0, -120.0, 44.0),
            4.0,
        )
    }));
    items.push(chain(
        f,
        &[
            (0.0, -107.0, 20.0),
            (0.0, -124.0, 28.0),
            (0.0, -122.0, 44.0),
        ],
        5.5,
        3.0,
    ));
    Sdf::union(f.l(8.0), items)
}

fn mandible_raw(f: &Frame) -> Sdf {
    let mut items = Vec::new();
    items.extend(pair(|s| ell(f, (s * 46.0, -38.0, 19.0), (9.0, 5.0, 4.5))));
    items.extend(pair(|s| {
        cone(f, (s * 45.0, -39.0, 16.0), 4.5, (s * 44.0, -42.0, 4.0), 4.0)
    }));
    items.extend(pair(|s| {
        quad(
            f,
            [
                (s * 44.0, -40.0, 6.0),
                (s * 42.0, -62.0, 6.0),
                (s * 42.0, -64.0, -32.0),
                (s * 44.0, -42.0, -36.0),
            ],
            3.5,
        )
    }));
    items.extend(pair(|s| {
        cone(f, (s * 42.0, -60.0, 4.0), 4.5, (s * 40.0, -64.0, 20.0), 3.0)
    }));
    let lower = [
        (44.0, -42.0, -38.0),
        (40.0, -62.0, -48.0),
        (32.0, -85.0, -55.0),
        (17.0, -102.0, -59.0),
        (0.0, -107.0, -60.0),
    ];
    let upper = [
        (42.0, -60.0, -22.0),
        (36.0, -72.0, -24.0),
        (28.0, -90.0, -26.0),
        (14.0, -104.0, -27.0),
        (0.0, -108.0, -27.0),
    ];
    for s in [1.0, -1.0] {
        for i in 0..lower.len() - 1 {
            let m = |p: (f64, f64, f64)| (s * p.0, p.1, p.2);
            items.push(quad(
                f,
                [m(lower[i]), m(lower[i + 1]), m(upper[i + 1]), m(upper[i])],
                5.0,
            ));
        }
    }
    items.push(ell(f, (0.0, -108.0, -52.0), (14.0, 7.0, 10.0)));
    Sdf::union(f.l(4.0), items)
}

/// The larynx coordinates are authored as canonical absolute millimetres; this maps them
/// into the larynx frame (origin at the C4 body centre on the midline).
fn lx(l: &Frame, x: f64, y: f64, z: f64) -> P3 {
    l.p(x, y + 4.92, z - 75.0)
}

fn hyoid_raw(l: &Frame) -> Sdf {
    let xs = [-11.0, -6.0, 0.0, 6.0, 11.0];
    let ys = [-55.0, -61.0, -62.5, -61.0, -55.0];
    let mut items = Vec::new();
    for i in 0..4 {
        items.push(Sdf::quad(
            lx(l, xs[i], ys[i], 81.0),
            lx(l, xs[i + 1], ys[i + 1], 81.0),
            lx(l, xs[i + 1], ys[i + 1], 87.0),
            lx(l, xs[i], ys[i], 87.0),
            l.l(2.5),
        ));
    }
    for s in [1.0, -1.0] {
        items.push(Sdf::Cone {
            a: lx(l, s * 11.0, -55.0, 84.0),
            b: lx(l, s * 21.0, -33.0, 87.0),
            ra: l.l(2.8),
            rb: l.l(2.1),
        });
        items.push(Sdf::sphere(lx(l, s * 21.0, -33.0, 87.0), l.l(2.7)));
    }
    Sdf::union(l.l(2.0), items)
}

fn thyroid_raw(l: &Frame) -> Sdf {
    let mut items = Vec::new();
    for s in [1.0, -1.0] {
        items.push(Sdf::quad(
            lx(l, s * 1.5, -56.0, 53.0),
            lx(l, s * 21.0, -29.0, 51.0),
            lx(l, s * 22.0, -30.0, 74.0),
            lx(l, s * 1.5, -58.0, 72.0),
            l.l(2.0),
        ));
        items.push(Sdf::Cone {
            a: lx(l, s * 21.5, -29.5, 73.0),
            b: lx(l, s * 22.0, -27.0, 80.0),
            ra: l.l(2.2),
            rb: l.l(2.0),
        });
        items.push(Sdf::Cone {
            a: lx(l, s * 21.0, -29.0, 52.0),
            b: lx(l, s * 18.5, -27.0, 44.0),
            ra: l.l(2.2),
            rb: l.l(2.0),
        });
    }
    Sdf::union(l.l(3.0), items).minus(Sdf::sphere(lx(l, 0.0, -61.0, 77.0), l.l(5.0)), l.l(1.5))
}

fn cricoid_raw(l: &Frame) -> Sdf {
    let n = 24;
    let pts: Vec<P3> = (0..=n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            lx(
                l,
                12.0 * a.sin(),
                -37.0 - 9.5 * a.cos(),
                37.0 - 3.0 * a.cos(),
            )
        })
        .collect();
    let ring = Sdf::chain(&pts, &vec![l.l(3.0); pts.len()], 0.0);
    let lamina = Sdf::quad(
        lx(l, -10.0, -27.5, 38.0),
        lx(l, 10.0, -27.5, 38.0),
        lx(l, 9.0, -27.0, 53.0),
        lx(l, -9.0, -27.0, 53.0),
        l.l(3.0),
    );
    Sdf::union(l.l(3.0), vec![ring, lamina])
}

fn sternum_raw() -> Sdf {
    let manubrium = Sdf::quad(
        mm(-25.0, -60.0, -36.0),
        mm(25.0, -60.0, -36.0),
        mm(15.0, -73.0, -82.0),
        mm(-15.0, -73.0, -82.0),
        6.0 * MM,
    );
    let body = Sdf::quad(
        mm(-14.0, -74.0, -84.0),
        mm(14.0, -74.0, -84.0),
        mm(16.0, -103.0, -165.0),
        mm(-16.0, -103.0, -165.0),
        5.0 * MM,
    );
    Sdf::union(6.0 * MM, vec![manubrium, body])
        .minus(Sdf::sphere(mm(0.0, -61.0, -31.0), 6.0 * MM), 2.0 * MM)
}

fn clavicle_raw(lay: &Layout) -> Sdf {
    let g = |x, y, z| lay.girdle(x, y, z);
    let pts = [
        g(33.0, -58.0, -34.0),
        g(55.0, -64.0, -29.0),
        g(85.0, -60.0, -22.0),
        g(112.0, -42.0, -14.0),
        g(135.0, -16.0, -9.0),
        g(145.0, -5.0, -8.0),
    ];
    let radii = [8.5, 6.5, 6.0, 5.5, 5.5, 6.0].map(|r| r * MM);
    let shaft = Sdf::chain(&pts, &radii, 4.0 * MM);
    let end = Sdf::ellipsoid(g(146.0, -5.0, -8.0), V3::new(7.0, 10.0, 5.0) * MM);
    Sdf::union(4.0 * MM, vec![shaft, end])
}

fn scapula_raw(lay: &Layout) -> Sdf {
    let g = |x, y, z| lay.girdle(x, y, z);
    let (sa, ia, la) = (
        g(62.0, 52.0, -18.0),
        g(95.0, 72.0, -172.0),
        g(128.0, 20.0, -50.0),
    );
    let blade = Sdf::Triangle {
        a: sa,
        b: ia,
        c: la,
        r: 3.0 * MM,
    };
    let border = Sdf::Cone {
        a: la,
        b: ia,
        ra: 5.0 * MM,
        rb: 3.5 * MM,
    };
    let glenoid = Sdf::ellipsoid(g(136.0, 14.0, -48.0), V3::new(5.0, 12.0, 17.0) * MM);
    let spine = Sdf::chain(
        &[
            g(71.0, 60.0, -51.0),
            g(103.0, 53.0, -36.0),
            g(132.0, 36.0, -22.0),
        ],
        &[4.0 * MM, 4.5 * MM, 5.0 * MM],
        3.0 * MM,
    );
    let acromion = Sdf::quad(
        g(132.0, 34.0, -22.0),
        g(160.0, 14.0, -10.0),
        g(158.0, 0.0, -12.0),
        g(136.0, 18.0, -22.0),
        3.5 * MM,
    );
    // The coracoid rises from the neck of the glenoid: its base overlaps the glenoid rather
    // than running 2 mm beside it (a crevice the coarsest lattice cannot resolve).
    let coracoid = Sdf::chain(
        &[
            g(127.0, 21.0, -43.0),
            g(124.0, 5.0, -33.0),
            g(128.0, -18.0, -33.0),
        ],
        &[5.0 * MM, 4.5 * MM, 4.0 * MM],
        2.0 * MM,
    );
    Sdf::union(
        5.0 * MM,
        vec![blade, border, glenoid, spine, acromion, coracoid],
    )
}

/// A shape mirrored through the midsagittal plane.
pub(crate) fn mirror(s: &Sdf) -> Sdf {
    Sdf::Mirror {
        a: Box::new(s.clone()),
    }
}

/// Every bone and cartilage of the phantom.
pub(crate) fn bones(lay: &Layout) -> Vec<Bone> {
    let gap = |s: &Sdf| s.clone().offset(GAP * MM);
    let k = 1.5 * MM;
    let head = &lay.head;
    let vraw: Vec<Sdf> = lay.vertebrae.iter().map(vertebra).collect();
    let cranium = cranium_raw(head);
    let face = face_raw(head);
    let mandible = mandible_raw(head);
    let hyoid = hyoid_raw(&lay.larynx);
    let thyroid = thyroid_raw(&lay.larynx);
    let cricoid = cricoid_raw(&lay.larynx);
    let sternum = sternum_raw();
    let clavicle = clavicle_raw(lay);
    let scapula = scapula_raw(lay);
    let clav_r = mirror(&clavicle);

    let mut out = Vec::new();
    let mut push = |stem, name, role, raw: Sdf, sdf: Sdf, mirror_of| {
        out.push(Bone {
            stem,
            name,
            role,
            mirror_of,
            raw,
            sdf,
        });
    };
    push(
        "cranium",
        "Cranium (neurocranium, with the occipital condyles and mastoid processes)",
        Role::Skull,
        cranium.clone(),
        cranium
            .clone()
            .minus(mandible.clone().offset(TMJ_GAP * MM), k)
            .minus(gap(&vraw[0]), k),
        None,
    );
    push(
        "face",
        "Facial skeleton (maxillae, zygomatic and nasal bones)",
        Role::Skull,
        face.clone(),
        face.clone()
            .minus(gap(&cranium), k)
            .minus(gap(&mandible), k),
        None,
    );
    push(
        "mandible",
        "Mandible",
        Role::Mandible,
        mandible.clone(),
        mandible.clone(),
        None,
    );
    let names = [
        ("c1", "Atlas (C1)", Role::C1),
        ("c2", "Axis (C2)", Role::C2),
        ("c3", "Third cervical vertebra (C3)", Role::C3),
        ("c4", "Fourth cervical vertebra (C4)", Role::C4),
        ("c5", "Fifth cervical vertebra (C5)", Role::C5),
        ("c6", "Sixth cervical vertebra (C6)", Role::C6),
        (
            "c7",
            "Seventh cervical vertebra (C7, vertebra prominens)",
            Role::C7,
        ),
        ("t1", "First thoracic vertebra (T1)", Role::Base),
        ("t2", "Second thoracic vertebra (T2)", Role::Base),
        ("t3", "Third thoracic vertebra (T3)", Role::Base),
    ];
    for (i, (stem, name, role)) in names.into_iter().enumerate() {
        // Each vertebra gives way to the one below it.
        let sdf = match vraw.get(i + 1) {
            Some(below) => vraw[i].clone().minus(gap(below), k),
            None => vraw[i].clone(),
        };
        push(stem, name, role, vraw[i].clone(), sdf, None);
    }
    push(
        "hyoid",
        "Hyoid bone",
        Role::Hyoid,
        hyoid.clone(),
        hyoid.clone(),
        None,
    );
    push(
        "thyroid",
        "Thyroid cartilage",
        Role::Thyroid,
        thyroid.clone(),
        thyroid.clone().minus(gap(&hyoid), k),
        None,
    );
    push(
        "cricoid",
        "Cricoid cartilage",
        Role::Cricoid,
        cricoid.clone(),
        cricoid.clone().minus(gap(&thyroid), k),
        None,
    );
    push(
        "sternum",
        "Sternum (manubrium and body)",
        Role::Base,
        sternum.clone(),
        sternum
            .clone()
            .minus(gap(&clavicle), k)
            .minus(gap(&clav_r), k),
        None,
    );
    push(
        "clavicle-left",
        "Left clavicle",
        Role::Base,
        clavicle.clone(),
        clavicle.clone(),
        None,
    );
    push(
        "clavicle-right",
        "Right clavicle",
        Role::Base,
        clav_r.clone(),
        clav_r,
        Some("clavicle-left"),
    );
    let scap = scapula.clone().minus(gap(&clavicle), k);
    push(
        "scapula-left",
        "Left scapula",
        Role::Base,
        scapula.clone(),
        scap.clone(),
        None,
    );
    push(
        "scapula-right",
        "Right scapula",
        Role::Base,
        mirror(&scapula),
        mirror(&scap),
        Some("scapula-left"),
    );
    out
}
