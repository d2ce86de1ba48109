//! Where everything goes: the seeded variation, the cervical column levels and the local
//! frames the parts are authored in (in millimetres, converted to metres on the way out).

use crate::sdf::{P3, V3};

/// One millimetre in metres.
pub(crate) const MM: f64 = 1e-3;

/// A point given in millimetres, in metres.
pub(crate) fn mm(x: f64, y: f64, z: f64) -> P3 {
    P3::new(x * MM, y * MM, z * MM)
}

/// The seeded anatomical variation: factors near 1 that scale parts of the anatomy.
///
/// Seed 0 gives every factor exactly 1 (the canonical phantom). Any other seed draws each
/// factor uniformly from the range given on its field, from a SplitMix64 stream of the seed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variation {
    /// Uniform scale of the whole phantom about the origin, 0.97–1.03.
    pub scale: f64,
    /// Heights of the cervical vertebral bodies and discs (C1–C7, hence the neck length and
    /// the height of the head above the shoulders), 0.96–1.04.
    pub neck_length: f64,
    /// Depth of the cervical lordosis (5 mm canonical), 0.7–1.3.
    pub lordosis: f64,
    /// Neck soft tissue: the lateral and antero-posterior semi-axes of the neck, 0.95–1.05.
    pub neck_girth: f64,
    /// Size of the skull and mandible about the occipital condyles, 0.97–1.03.
    pub head: f64,
    /// Lateral reach of the clavicles and scapulae (shoulder breadth), 0.96–1.04.
    pub shoulders: f64,
    /// Size of the hyoid, thyroid and cricoid cartilages about their own centres, 0.96–1.04.
    pub larynx: f64,
}

impl Variation {
    /// The canonical phantom (every factor 1).
    pub const CANONICAL: Variation = Variation {
        scale: 1.0,
        neck_length: 1.0,
        lordosis: 1.0,
        neck_girth: 1.0,
        head: 1.0,
        shoulders: 1.0,
        larynx: 1.0,
    };

    /// The variation drawn from `seed` (see the type's documentation).
    pub fn from_seed(seed: u64) -> Variation {
        if seed == 0 {
            return Variation::CANONICAL;
        }
        let mut rng = SplitMix64::new(seed);
        let mut draw = |half: f64| 1.0 + half * (2.0 * rng.next_f64() - 1.0);
        Variation {
            scale: draw(0.03),
            neck_length: draw(0.04),
            lordosis: draw(0.3),
            neck_girth: draw(0.05),
            head: draw(0.03),
            shoulders: draw(0.04),
            larynx: draw(0.04),
        }
    }
}

/// The SplitMix64 generator (Steele, Lea & Flood 2014): tiny, fast and fully specified, so
/// a seed means the same numbers on every platform and in every version.
#[derive(Clone, Debug)]
pub(crate) struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in 0..n (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }
}

/// A local frame: origin, orthonormal axes, and a scale on the millimetre coordinates.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Frame {
    pub o: P3,
    pub ex: V3,
    pub ey: V3,
    pub ez: V3,
    pub scale: f64,
}

impl Frame {
    /// The world frame at `o` (metres) with a scale.
    pub fn at(o: P3, scale: f64) -> Frame {
        Frame {
            o,
            ex: V3::x(),
            ey: V3::y(),
            ez: V3::z(),
            scale,
        }
    }

    /// A local point given in millimetres, in world metres.
    pub fn p(&self, x: f64, y: f64, z: f64) -> P3 {
        self.o + (self.ex * x + self.ey * y + self.ez * z) * (MM * self.scale)
    }

    /// A local length in millimetres, in metres.
    pub fn l(&self, r: f64) -> f64 {
        r * MM * self.scale
    }
}

/// Extension of the head about the condyles, in radians (7 degrees, chin up).
pub(crate) const HEAD_EXTENSION: f64 = 7.0 * std::f64::consts::PI / 180.0;

/// The kind of a vertebra, which decides its shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum VertebraKind {
    Atlas,
    Axis,
    Cervical,
    Thoracic,
}

/// One vertebra's placement and dimensions (millimetres).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Vertebra {
    pub label: &'static str,
    pub kind: VertebraKind,
    /// Body width (x), depth (y) and height (z).
    pub width: f64,
    pub depth: f64,
    pub height: f64,
    /// Spinous process tip in the local frame (y, z).
    pub tip: (f64, f64),
    /// Lateral mass (articular pillar) x.
    pub pillar_x: f64,
    /// Transverse process tip x.
    pub transverse_x: f64,
    /// Local frame at the body centre (z along the column).
    pub frame: Frame,
}

/// Landmarks of the phantom, in metres, in the phantom frame (before the overall scale is
/// applied they are in the same frame as the meshes; [`crate::Phantom::landmarks`] reports
/// them scaled).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Landmarks {
    /// Top of the atlas (C1) lateral masses, z.
    pub c1_top_z: f64,
    /// Bottom of the C7 vertebral body, z.
    pub c7_bottom_z: f64,
    /// The mid-neck level: halfway between `c1_top_z` and `c7_bottom_z`.
    pub mid_neck_z: f64,
    /// Centres of the vertebral bodies C2..C7, T1..T3 (C1 has no body: the centre of its
    /// lateral masses).
    pub vertebra_centres: [P3; 10],
    /// Midpoint between the occipital condyles.
    pub condyles: P3,
    /// Tip of the left mastoid process (the right one is its mirror image).
    pub mastoid_tip_left: P3,
    /// The jugular (suprasternal) notch on the top of the manubrium.
    pub jugular_notch: P3,
    /// Laryngeal prominence (front of the thyroid cartilage).
    pub laryngeal_prominence: P3,
    /// Lowest point of the bust (the skin's cut through the upper torso), z.
    pub bust_bottom_z: f64,
}

/// Everything the part builders need.
#[derive(Clone, Debug)]
pub(crate) struct Layout {
    pub var: Variation,
    /// C1, C2, ..., C7, T1, T2, T3.
    pub vertebrae: Vec<Vertebra>,
    /// Skull frame at the midpoint between the condyle centres (world axes, head scale).
    pub head: Frame,
    /// Larynx frame (world axes, larynx scale) at the C3/C4 level, on the midline.
    pub larynx: Frame,
    /// Landmarks, before the overall scale.
    pub landmarks: Landmarks,
}

impl Layout {
    pub fn new(var: Variation) -> Layout {
        let l = var.neck_length;
        // Cervical bodies and discs, from C7 up (height, disc below).
        // T1 body centre at the origin, height 18 mm.
        let t1_half = 9.0;
        let c7_bottom = t1_half + 4.5 * l;
        // (label, kind, width, depth, height, disc above)
        let cervical: [(&str, VertebraKind, f64, f64, f64, f64); 6] = [
            ("C7", VertebraKind::Cervical, 24.0, 17.0, 14.0, 5.0),
            ("C6", VertebraKind::Cervical, 22.0, 17.0, 13.0, 5.0),
            ("C5", VertebraKind::Cervical, 20.0, 16.5, 13.0, 5.0),
            ("C4", VertebraKind::Cervical, 19.0, 16.0, 13.0, 4.5),
            ("C3", VertebraKind::Cervical, 18.0, 16.0, 13.0, 4.5),
            ("C2", VertebraKind::Axis, 18.0, 16.0, 14.0, 2.0),
        ];
        let mut z = c7_bottom;
        let mut centres = Vec::new();
        for &(label, kind, w, d, h, disc) in &cervical {
            let hh = h * l;
            centres.push((label, kind, w, d, hh, z + hh * 0.5));
            z += hh + disc * l;
        }
        // C1: lateral masses 15 mm tall above the C1-C2 gap.
        let c1_h = 15.0 * l;
        let c1_centre = z + c1_h * 0.5;
        let c1_top = z + c1_h;
        let lord = 5.0 * var.lordosis;
        let y_of = |z: f64| -> f64 {
            if z >= 0.0 {
                -lord * (std::f64::consts::PI * (z / c1_top).min(1.0)).sin()
            } else {
                -0.25 * z
            }
        };
        let slope = |z: f64| -> f64 {
            if z >= 0.0 {
                -lord * std::f64::consts::PI / c1_top
                    * (std::f64::consts::PI * (z / c1_top).min(1.0)).cos()
            } else {
                -0.25
            }
        };
        let frame_at = |z: f64| -> Frame {
            let ez = V3::new(0.0, slope(z), 1.0).normalize();
            let ex = V3::x();
            let ey = ez.cross(&ex);
            Frame {
                o: mm(0.0, y_of(z), z),
                ex,
                ey,
                ez,
                scale: 1.0,
            }
        };
        // Spinous tips (local y, z), pillar x, transverse tip x.
        let tips: [(f64, f64, f64, f64); 6] = [
            (52.0, -13.0, 19.0, 33.0), // C7
            (46.0, -12.0, 18.0, 30.0), // C6
            (41.0, -12.0, 17.5, 29.0), // C5
            (39.0, -11.0, 17.0, 28.0), // C4
            (38.0, -10.0, 17.0, 27.0), // C3
            (40.0, -8.0, 16.0, 24.0),  // C2
        ];
        let mut vertebrae = Vec::new();
        // C1 first: frame aligned with C2's, origin on the dens axis.
        let (_, _, _, c2_d, _, c2_z) = centres[5];
        let _ = c2_d;
        let c2_frame = frame_at(c2_z);
        let dens = c2_frame.p(0.0, -1.0, 0.0);
        let c1_frame = Frame {
            o: dens + c2_frame.ez * ((c1_centre - c2_z) * MM / c2_frame.ez.z),
            ..c2_frame
        };
        vertebrae.push(Vertebra {
            label: "C1",
            kind: VertebraKind::Atlas,
            width: 0.0,
            depth: 0.0,
            height: c1_h,
            tip: (32.0, -1.0),
            pillar_x: 19.0,
            transverse_x: 38.0,
            frame: c1_frame,
        });
        for (i, &(label, kind, w, d, h, zc)) in centres.iter().enumerate().rev() {
            let (ty, tz, px, tx) = tips[i];
            vertebrae.push(Vertebra {
                label,
                kind,
                width: w,
                depth: d,
                height: h,
                tip: (ty, tz),
                pillar_x: px,
                transverse_x: tx,
                frame: frame_at(zc),
            });
        }
        // Thoracic: T1 at the origin, T2 and T3 below (4 mm discs).
        // (label, width, depth, height, centre z, spinous tip)
        type Thoracic = (&'static str, f64, f64, f64, f64, (f64, f64));
        let thoracic: [Thoracic; 3] = [
            ("T1", 27.0, 18.0, 18.0, 0.0, (58.0, -10.0)),
            ("T2", 28.0, 20.0, 19.0, -(9.0 + 4.0 + 9.5), (57.0, -9.5)),
            (
                "T3",
                28.0,
                22.0,
                20.0,
                -(9.0 + 4.0 + 19.0 + 4.0 + 10.0),
                (60.0, -10.0),
            ),
        ];
        for &(label, w, d, h, zc, tip) in &thoracic {
            vertebrae.push(Vertebra {
                label,
                kind: VertebraKind::Thoracic,
                width: w,
                depth: d,
                height: h,
                tip,
                pillar_x: 13.0,
                transverse_x: 37.0,
                frame: frame_at(zc),
            });
        }
        // The head sits on the atlas: condyle centres 1.5 mm + 5 mm above the lateral masses.
        let condyles = c1_frame.p(0.0, 4.0, c1_h * 0.5 + 1.5 + 5.0 * var.head);
        // The head sits in slight extension (7 degrees, chin up) about the condyles, which
        // keeps the chin above the mid-neck plane.
        let (sn, cs) = HEAD_EXTENSION.sin_cos();
        let head = Frame {
            o: condyles,
            ex: V3::x(),
            ey: V3::new(0.0, cs, -sn),
            ez: V3::new(0.0, sn, cs),
            scale: var.head,
        };
        // Larynx frame: on the midline at the C4 level, 2 mm in front of nothing in
        // particular: the larynx coordinates below are given relative to (0, 0, z_C4).
        let c4 = vertebrae
            .iter()
            .find(|v| v.label == "C4")
            .map_or(P3::origin(), |v| v.frame.o);
        let larynx = Frame::at(P3::new(0.0, c4.y, c4.z), var.larynx);
        let mastoid_tip_left = head.p(42.0, -24.0, -3.0 - 4.5);
        let jugular_notch = mm(0.0, -62.0, -36.0);
        let laryngeal_prominence = larynx.p(0.0, -59.0 - 2.0 - c4.y / MM * 0.0, 75.0 - c4.z / MM);
        let mut vc = [P3::origin(); 10];
        for (k, v) in vertebrae.iter().enumerate() {
            vc[k] = v.frame.o;
        }
        let landmarks = Landmarks {
            c1_top_z: c1_top * MM,
            c7_bottom_z: c7_bottom * MM,
            mid_neck_z: 0.5 * (c1_top + c7_bottom) * MM,
            vertebra_centres: vc,
            condyles,
            mastoid_tip_left,
            jugular_notch,
            laryngeal_prominence,
            bust_bottom_z: -210.0 * MM,
        };
        Layout {
            var,
            vertebrae,
            head,
            larynx,
            landmarks,
        }
    }

    /// A point of the shoulder girdle given in millimetres (left side), with the lateral
    /// reach scaled by the shoulder factor.
    pub fn girdle(&self, x: f64, y: f64, z: f64) -> P3 {
        // Scale x about the sternoclavicular region (x = 30 mm).
        let s = self.var.shoulders;
        mm(30.0 + (x - 30.0) * s, y, z)
    }

    /// The vertebra with this label.
    pub fn vertebra(&self, label: &str) -> Option<&Vertebra> {
        self.vertebrae.iter().find(|v| v.label == label)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_zero_is_canonical_and_other_seeds_stay_in_range() {
        assert_eq!(Variation::from_seed(0), Variation::CANONICAL);
        for seed in 1..200 {
            let v = Variation::from_seed(seed);
            assert!((0.97..=1.03).contains(&v.scale));
            assert!((0.96..=1.04).contains(&v.neck_length));
            assert!((0.7..=1.3).contains(&v.lordosis));
            assert!((0.95..=1.05).contains(&v.neck_girth));
            assert!((0.97..=1.03).contains(&v.head));
            assert!((0.96..=1.04).contains(&v.shoulders));
            assert!((0.96..=1.04).contains(&v.larynx));
        }
        assert_ne!(Variation::from_seed(1), Variation::from_seed(2));
    }

    #[test]
    fn splitmix_reference_values() {
        // First outputs for seed 1234567 (published with the algorithm's reference code).
        let mut r = SplitMix64::new(1234567);
        assert_eq!(r.next_u64(), 6457827717110365317);
        assert_eq!(r.next_u64(), 3203168211198807973);
    }

    #[test]
    fn column_is_about_twelve_centimetres() {
        let l = Layout::new(Variation::CANONICAL);
        let h = l.landmarks.c1_top_z - l.landmarks.c7_bottom_z;
        assert!((0.115..0.125).contains(&h), "{h}");
    }
}
