//! The skin: a head-neck-shoulders bust.
//!
//! The skin is the smooth union of a soft-tissue *envelope* (head, face, neck, shoulders and
//! upper torso) with every bone dilated by [`BONE_CLEARANCE`] and every muscle dilated by
//! [`MUSCLE_CLEARANCE`], cut flat below the scapulae. The dilations guarantee the clearance
//! where the envelope alone would be too tight (over the clavicles, the acromion, the
//! mastoid, the chin), so the skin follows the subcutaneous bones like real skin does.

use crate::layout::{Layout, MM, mm};
use crate::sdf::{Aabb, P3, Sdf, V3};

/// Soft tissue kept over every bone, in metres.
pub(crate) const BONE_CLEARANCE: f64 = 6.0 * MM;
/// Soft tissue kept over every muscle, in metres.
pub(crate) const MUSCLE_CLEARANCE: f64 = 6.0 * MM;

/// The soft-tissue envelope (without the bone and muscle clearances).
pub(crate) fn envelope(lay: &Layout, face: &Sdf, mandible: &Sdf) -> Sdf {
    let h = &lay.head;
    let g = lay.var.neck_girth;
    let head_axes =
        nalgebra::Matrix3::from_rows(&[h.ex.transpose(), h.ey.transpose(), h.ez.transpose()]);
    let ell = |c: (f64, f64, f64), r: (f64, f64, f64)| Sdf::Ellipsoid {
        c: h.p(c.0, c.1, c.2),
        axes: head_axes,
        r: V3::new(h.l(r.0), h.l(r.1), h.l(r.2)),
    };
    let top = lay.landmarks.c1_top_z / MM + 20.0;
    let bottom = -35.0;
    // The neck: with the clearances over the larynx, the strap muscles and the
    // sternocleidomastoids it gives a mid-neck circumference of about 0.38 m (adult males:
    // 0.36-0.40 m).
    let neck = Sdf::EllipticCylinder {
        c: mm(0.0, -3.0, 0.5 * (top + bottom)),
        axes: nalgebra::Matrix3::identity(),
        rx: 54.0 * g * MM,
        ry: 54.0 * g * MM,
        hz: 0.5 * (top - bottom) * MM,
        round: 30.0 * MM,
    };
    let sw = lay.var.shoulders;
    let e = |c: P3, r: (f64, f64, f64)| Sdf::Ellipsoid {
        c,
        axes: nalgebra::Matrix3::identity(),
        r: V3::new(r.0, r.1, r.2) * MM,
    };
    // Upper back and shoulder mass behind the neck, upper chest in front, chest below.
    let back = e(mm(0.0, 22.0, -45.0), (150.0 * sw, 62.0, 55.0));
    let front = e(mm(0.0, -45.0, -80.0), (135.0 * sw, 62.0, 45.0));
    let chest = Sdf::EllipticCylinder {
        c: mm(0.0, -18.0, -130.0),
        axes: nalgebra::Matrix3::identity(),
        rx: 158.0 * sw * MM,
        ry: 104.0 * MM,
        hz: 90.0 * MM,
        round: 40.0 * MM,
    };
    let mut items = vec![
        // Scalp over the braincase; temples over the zygomatic arches; face and jaw; nose,
        // lips; the nape below the occiput.
        ell((0.0, -19.5, 70.0), (82.0, 104.0, 91.0)),
        ell((0.0, -50.0, 22.0), (74.0, 42.0, 32.0)),
        ell((0.0, -78.0, 12.0), (64.0, 52.0, 46.0)),
        // (The jaw's soft tissue ends above the hyoid, so the neck below is not padded.)
        ell((0.0, -62.0, -30.0), (58.0, 58.0, 30.0)),
        Sdf::Cone {
            a: h.p(0.0, -122.0, 42.0),
            b: h.p(0.0, -140.0, 14.0),
            ra: h.l(8.0),
            rb: h.l(10.0),
        },
        ell((0.0, -118.0, -20.0), (26.0, 12.0, 14.0)),
        ell((0.0, 45.0, -10.0), (60.0, 40.0, 40.0)),
        neck,
        back,
        front,
        chest,
        // The face follows the facial skeleton and the jaw line.
        face.clone().offset(8.0 * MM),
        mandible.clone().offset(8.0 * MM),
    ];
    for s in [1.0, -1.0] {
        let m = |p: P3| P3::new(s * p.x, p.y, p.z);
        // Deltoid and the top of the shoulder.
        items.push(Sdf::Cone {
            a: m(lay.girdle(50.0, 14.0, -6.0)),
            b: m(lay.girdle(165.0, 2.0, -32.0)),
            ra: 32.0 * MM,
            rb: 36.0 * MM,
        });
    }
    Sdf::union(35.0 * MM, items)
}

/// The full skin field: envelope, bone and muscle clearances, and the cut below.
pub(crate) fn skin(lay: &Layout, envelope: &Sdf, bones: &[Sdf], muscles: &[Sdf]) -> Sdf {
    let bone_terms: Vec<Sdf> = bones
        .iter()
        .map(|b| b.clone().offset(BONE_CLEARANCE))
        .collect();
    let muscle_terms: Vec<Sdf> = muscles
        .iter()
        .map(|m| m.clone().offset(MUSCLE_CLEARANCE))
        .collect();
    let all = Sdf::union(
        8.0 * MM,
        vec![
            envelope.clone(),
            Sdf::union(0.0, bone_terms),
            Sdf::union(0.0, muscle_terms),
        ],
    );
    all.intersect(
        Sdf::HalfSpace {
            n: -V3::z(),
            d: -lay.landmarks.bust_bottom_z,
        },
        15.0 * MM,
    )
}

/// Bounds for polygonizing the skin.
pub(crate) fn skin_bounds(skin: &Sdf, lay: &Layout) -> Aabb {
    let b = skin.bounds();
    Aabb {
        min: P3::new(b.min.x, b.min.y, lay.landmarks.bust_bottom_z - 0.01),
        max: b.max,
    }
}
