//! The muscles: sternocleidomastoid, sternohyoid, thyrohyoid and the neck part of the
//! trapezius, each a swept slab (see [`crate::sweep`]) between ridges that sit a little
//! inside the bones they attach to.

use nape_manifest::Role;

use crate::bones::Bone;
use crate::layout::{Layout, MM, mm};
use crate::sdf::{P3, Sdf, V3};
use crate::sweep::{CrossCurve, FINE_V, Layer, Muscle, MuscleSpec, Obstacle, SphereSet, sweep};

/// One muscle file (left side; the right side is its mirror image).
pub(crate) struct MuscleDef {
    pub role: Role,
    pub muscle: Muscle,
    /// Stems of the bones it attaches to.
    pub attachments: Vec<&'static str>,
}

fn find<'a>(bones: &'a [Bone], stem: &str) -> &'a Sdf {
    // Every stem used below exists in `bones::bones`; fall back to the first bone otherwise.
    bones
        .iter()
        .find(|b| b.stem == stem)
        .map(|b| &b.sdf)
        .unwrap_or(&bones[0].sdf)
}

/// Where the ray through `p` along `-outward`, started 25 mm outside, first gets `depth`
/// metres inside `bone` (bisected to 1 µm); `p` itself if it never does.
fn snap(bone: &Sdf, p: P3, outward: V3, depth: f64) -> P3 {
    let o = outward.normalize();
    let start = p + o * (25.0 * MM);
    let step = 0.2 * MM;
    let mut prev = start;
    for k in 1..=300 {
        let q = start - o * (step * k as f64);
        if bone.eval(&q) + depth <= 0.0 {
            let (mut a, mut b) = (prev, q);
            for _ in 0..10 {
                let c = nalgebra::center(&a, &b);
                if bone.eval(&c) + depth <= 0.0 {
                    b = c;
                } else {
                    a = c;
                }
            }
            return b;
        }
        prev = q;
    }
    p
}

fn snap_all(bone: &Sdf, pts: &[P3], outward: V3, depth: f64) -> Vec<P3> {
    pts.iter().map(|&p| snap(bone, p, outward, depth)).collect()
}

fn lx(lay: &Layout, x: f64, y: f64, z: f64) -> P3 {
    lay.larynx.p(x, y + 4.92, z - 75.0)
}

/// Builds the left muscles in dependency order (thyrohyoid, sternohyoid,
/// sternocleidomastoid, trapezius); each later muscle keeps clear of the earlier ones.
pub(crate) fn muscles(
    lay: &Layout,
    bones: &[Bone],
    envelope: &Sdf,
    density: f64,
) -> Vec<MuscleDef> {
    let edge = |base_mm: f64| base_mm * MM / density;
    let hyoid = find(bones, "hyoid");
    let thyroid = find(bones, "thyroid");
    let sternum = find(bones, "sternum");
    let clavicle = find(bones, "clavicle-left");
    let scapula = find(bones, "scapula-left");
    let cranium = find(bones, "cranium");
    let head = &lay.head;
    let mut out: Vec<MuscleDef> = Vec::new();
    let mut done: Vec<Sdf> = Vec::new();

    // Thyrohyoid: oblique line of the thyroid lamina to the greater horn of the hyoid.
    let th = {
        let out = V3::new(0.81, -0.59, 0.0).normalize();
        let origin = snap_all(
            thyroid,
            &[lx(lay, 10.0, -45.5, 57.0), lx(lay, 20.0, -31.5, 59.0)],
            out,
            1.2 * MM,
        );
        let insertion = snap_all(
            hyoid,
            &[lx(lay, 13.0, -53.0, 81.5), lx(lay, 20.5, -35.0, 84.5)],
            V3::new(0.0, 0.0, -1.0),
            1.0 * MM,
        );
        // The belly stands off the lamina by its half thickness and a gap.
        let middle: Vec<P3> = origin
            .iter()
            .zip(&insertion)
            .map(|(a, b)| nalgebra::center(a, b) + out * (5.5 * MM * lay.var.larynx))
            .collect();
        let spec = MuscleSpec {
            curves: vec![
                CrossCurve::by_length(origin),
                CrossCurve::by_length(middle),
                CrossCurve::by_length(insertion),
            ],
            thickness: 6.0 * MM * lay.var.larynx,
            ramps: [7.0 * MM, 7.0 * MM],
            free_ends: [0.3, 0.3],
            layer: None,
            obstacles: obstacles(bones, &[]),
            clearance: 1.0 * MM,
            edge: edge(2.0),
            pins: Vec::new(),
        };
        sweep(&spec)
    };
    done.push(spheres_sdf(&th));
    out.push(MuscleDef {
        role: Role::Thyrohyoid,
        muscle: th,
        attachments: vec!["thyroid", "hyoid"],
    });

    // Sternohyoid: lower border of the hyoid body to the back of the manubrium.
    let sh = {
        let spec = MuscleSpec {
            curves: vec![
                CrossCurve::by_length(snap_all(
                    hyoid,
                    &[lx(lay, 2.0, -62.5, 80.5), lx(lay, 9.0, -60.5, 80.5)],
                    V3::new(0.0, -0.4, -1.0),
                    1.0 * MM,
                )),
                CrossCurve::by_length(vec![lx(lay, 4.0, -65.0, 66.0), lx(lay, 16.0, -58.0, 66.0)]),
                CrossCurve::by_length(vec![lx(lay, 3.0, -59.0, 40.0), lx(lay, 17.0, -53.0, 40.0)]),
                CrossCurve::by_length(vec![mm(4.0, -56.0, 0.0), mm(19.0, -53.0, 0.0)]),
                CrossCurve::by_length(vec![mm(5.0, -49.5, -25.0), mm(19.0, -48.5, -25.0)]),
                CrossCurve::by_length(snap_all(
                    sternum,
                    &[mm(4.0, -52.0, -40.0), mm(19.0, -51.0, -38.0)],
                    V3::new(0.0, 1.0, 0.3),
                    2.0 * MM,
                )),
            ],
            thickness: 6.0 * MM,
            ramps: [7.0 * MM, 8.0 * MM],
            free_ends: [0.08, 0.08],
            layer: None,
            obstacles: obstacles(bones, &done),
            clearance: 1.5 * MM,
            edge: edge(2.5),
            pins: Vec::new(),
        };
        sweep(&spec)
    };
    done.push(spheres_sdf(&sh));
    out.push(MuscleDef {
        role: Role::Sternohyoid,
        muscle: sh,
        attachments: vec!["hyoid", "sternum"],
    });

    // Sternocleidomastoid: mastoid process and superior nuchal line to the manubrium and the
    // medial third of the clavicle.
    let scm = {
        let top = snap_all(
            cranium,
            &[head.p(45.0, -24.0, 0.0), head.p(55.0, 4.0, 20.0)],
            V3::new(1.0, 0.0, -0.5),
            2.0 * MM,
        );
        let bottom = vec![
            snap(
                sternum,
                mm(6.0, -65.0, -42.0),
                V3::new(0.0, -1.0, 0.2),
                2.0 * MM,
            ),
            mm(24.0, -67.0, -33.0),
            snap(
                clavicle,
                lay.girdle(50.0, -68.0, -24.0),
                V3::new(0.0, -0.3, 1.0),
                2.0 * MM,
            ),
        ];
        let nz = |z: f64| z * lay.var.neck_length;
        let spec = MuscleSpec {
            curves: vec![
                CrossCurve::by_length(top),
                CrossCurve::by_length(vec![mm(48.0, -22.0, nz(118.0)), mm(55.0, 2.0, nz(122.0))]),
                CrossCurve::by_length(vec![mm(31.0, -44.0, nz(73.0)), mm(45.0, -23.0, nz(77.0))]),
                CrossCurve::by_length(vec![mm(17.0, -56.0, nz(23.0)), mm(40.0, -47.0, nz(20.0))]),
                CrossCurve::by_length(bottom),
            ],
            thickness: 10.0 * MM,
            ramps: [12.0 * MM, 12.0 * MM],
            free_ends: [0.12, 0.1],
            layer: None,
            obstacles: obstacles(bones, &done),
            clearance: 1.5 * MM,
            edge: edge(3.5),
            pins: Vec::new(),
        };
        sweep(&spec)
    };
    done.push(spheres_sdf(&scm));
    out.push(MuscleDef {
        role: Role::Sternocleidomastoid,
        muscle: scm,
        attachments: vec!["cranium", "sternum", "clavicle-left"],
    });

    // Trapezius, descending and transverse parts: superior nuchal line, nuchal ligament and
    // the spinous processes of C7-T2, to the lateral third of the clavicle, the acromion and
    // the spine of the scapula.
    let trap = {
        let tip = |label: &str| {
            lay.vertebra(label)
                .map(|v| v.frame.p(2.0, v.tip.0, v.tip.1))
                .unwrap_or(P3::origin())
        };
        let c7 = find(bones, "c7");
        let t1 = find(bones, "t1");
        let t2 = find(bones, "t2");
        // The ridge runs over each spinous tip, 1.5 mm inside it: one point per tip (several
        // points wrapped around a tip fold the slab onto itself). Each sits on a column of
        // the sweep's fine grid and is pinned to a ridge vertex, so the mesh does enter the
        // tip.
        let on_tip = |bone: &Sdf, label: &str| snap(bone, tip(label), V3::y(), 1.5 * MM);
        let col = |j: usize| j as f64 / FINE_V as f64;
        let tips = [col(28), col(38), 1.0];
        let origin = CrossCurve::with_knots(
            vec![
                snap(
                    cranium,
                    head.p(30.0, 62.0, 30.0),
                    V3::new(0.0, 1.0, -0.5),
                    2.0 * MM,
                ),
                snap(
                    cranium,
                    head.p(2.0, 72.0, 38.0),
                    V3::new(0.0, 1.0, -0.5),
                    2.0 * MM,
                ),
                mm(2.0, 50.0, 88.0 * lay.var.neck_length),
                on_tip(c7, "C7"),
                on_tip(t1, "T1"),
                on_tip(t2, "T2"),
            ],
            vec![0.0, 0.08, 0.33, tips[0], tips[1], tips[2]],
        );
        let insertion = CrossCurve::with_knots(
            vec![
                snap(
                    clavicle,
                    lay.girdle(100.0, -44.0, -14.0),
                    V3::new(0.0, 0.5, 1.0),
                    2.0 * MM,
                ),
                snap(
                    clavicle,
                    lay.girdle(138.0, -14.0, -3.0),
                    V3::new(0.0, 0.3, 1.0),
                    2.0 * MM,
                ),
                snap(scapula, lay.girdle(150.0, 6.0, -7.0), V3::z(), 2.0 * MM),
                snap(
                    scapula,
                    lay.girdle(132.0, 33.0, -20.0),
                    V3::new(0.0, 0.7, 0.7),
                    2.0 * MM,
                ),
                snap(
                    scapula,
                    lay.girdle(108.0, 45.0, -30.0),
                    V3::new(0.0, 0.7, 0.7),
                    2.0 * MM,
                ),
            ],
            vec![0.0, 0.35, 0.6, 0.8, 1.0],
        );
        let depth = 9.0 * MM;
        let mid_v: Vec<f64> = (0..=12).map(|k| k as f64 / 12.0).collect();
        let middle = CrossCurve::with_knots(
            mid_v
                .iter()
                .map(|&v| {
                    let m = nalgebra::center(&origin.at(v), &insertion.at(v));
                    envelope.project(&m, -depth, 1e-4, 30, 0.02)
                })
                .collect(),
            mid_v.clone(),
        );
        let spec = MuscleSpec {
            curves: vec![origin, middle, insertion],
            thickness: 6.0 * MM,
            ramps: [10.0 * MM, 10.0 * MM],
            free_ends: [0.12, 0.25],
            layer: Some(Layer { envelope, depth }),
            obstacles: obstacles(bones, &done),
            clearance: 1.5 * MM,
            edge: edge(4.5),
            pins: tips.to_vec(),
        };
        sweep(&spec)
    };
    out.push(MuscleDef {
        role: Role::Trapezius,
        muscle: trap,
        attachments: vec!["cranium", "c7", "t1", "t2", "clavicle-left", "scapula-left"],
    });
    out
}

fn obstacles<'a>(bones: &'a [Bone], extra: &'a [Sdf]) -> Vec<Obstacle<'a>> {
    let mut v: Vec<Obstacle> = bones
        .iter()
        .map(|b| Obstacle {
            sdf: &b.sdf,
            bounds: b.sdf.bounds(),
        })
        .collect();
    for e in extra {
        v.push(Obstacle {
            sdf: e,
            bounds: e.bounds(),
        });
    }
    v
}

/// The union of a muscle's spheres as a distance function (reach 12 mm).
pub(crate) fn spheres_sdf(m: &Muscle) -> Sdf {
    Sdf::Spheres {
        set: std::sync::Arc::new(SphereSet::new(m.spheres.clone(), 12.0 * MM)),
    }
}
