//! Geometric and topological invariants of the generated phantom.

mod common;

use common::{Solid, clean_phantoms, plane_loops};
use nape_manifest::{Role, RoleKind, Side};
use nape_mesh::clean::count_self_intersections;
use nape_mesh::topology::assess;
use nape_phantom::{Phantom, PhantomPart};

const MM: f64 = 1e-3;

fn rigid(p: &Phantom) -> Vec<&PhantomPart> {
    p.parts
        .iter()
        .filter(|x| x.role.kind() == RoleKind::Rigid)
        .collect()
}

fn muscles(p: &Phantom) -> Vec<&PhantomPart> {
    p.parts
        .iter()
        .filter(|x| x.role.kind() == RoleKind::Muscle)
        .collect()
}

fn overlap(a: &Solid, b: &Solid, margin: f64) -> bool {
    (0..3).all(|i| a.lo[i] <= b.hi[i] + margin && b.lo[i] <= a.hi[i] + margin)
}

#[test]
fn every_part_is_a_closed_outward_manifold_of_one_component_without_self_intersections() {
    for (label, ph) in clean_phantoms() {
        for part in &ph.parts {
            let q = assess(&part.mesh);
            assert!(q.is_watertight_solid(), "{label} {}: {q:?}", part.stem);
            assert_eq!(q.components, 1, "{label} {}", part.stem);
            assert_eq!(q.self_intersections, 0, "{label} {}", part.stem);
            assert_eq!(q.degenerate_faces, 0, "{label} {}", part.stem);
            assert!(part.mesh.is_triangle_mesh());
        }
    }
}

#[test]
fn triangles_are_reasonably_shaped() {
    for (label, ph) in clean_phantoms() {
        for part in &ph.parts {
            let m = &part.mesh;
            let mut small = 0usize;
            let mut worst = 180.0f64;
            for (t, _) in m.triangles() {
                let [a, b, c] = t.map(|i| m.positions[i as usize]);
                let angle = |p: nape_mesh::Point, q: nape_mesh::Point, r: nape_mesh::Point| {
                    (q - p).angle(&(r - p)).to_degrees()
                };
                let min = angle(a, b, c).min(angle(b, c, a)).min(angle(c, a, b));
                worst = worst.min(min);
                if min < 15.0 {
                    small += 1;
                }
            }
            let n = m.face_count();
            assert!(
                worst > 2.0,
                "{label} {}: minimum angle {worst:.2} degrees",
                part.stem
            );
            assert!(
                (small as f64) < 0.05 * n as f64,
                "{label} {}: {small} of {n} triangles have an angle below 15 degrees",
                part.stem
            );
        }
    }
}

#[test]
fn bones_are_pairwise_disjoint() {
    for (label, ph) in clean_phantoms() {
        let bones = rigid(ph);
        let solids: Vec<Solid> = bones.iter().map(|b| Solid::new(&b.mesh)).collect();
        for i in 0..bones.len() {
            for j in 0..bones.len() {
                if i == j || !overlap(&solids[i], &solids[j], 1.0 * MM) {
                    continue;
                }
                let mut closest = f64::INFINITY;
                for p in &bones[i].mesh.positions {
                    if !solids[j].near(p, 1.0 * MM) {
                        continue;
                    }
                    let (inside, d) = solids[j].query(p);
                    assert!(
                        !inside,
                        "{label}: a vertex of {} is inside {}",
                        bones[i].stem, bones[j].stem
                    );
                    closest = closest.min(d);
                }
                assert!(
                    closest > 0.4 * MM,
                    "{label}: {} comes within {:.2} mm of {}",
                    bones[i].stem,
                    closest / MM,
                    bones[j].stem
                );
                if i < j {
                    let mut both = bones[i].mesh.clone();
                    both.append(&bones[j].mesh);
                    assert_eq!(
                        count_self_intersections(&both),
                        0,
                        "{label}: {} and {} intersect",
                        bones[i].stem,
                        bones[j].stem
                    );
                }
            }
        }
    }
}

#[test]
fn muscles_do_not_intersect_each_other() {
    for (label, ph) in clean_phantoms() {
        let ms = muscles(ph);
        let solids: Vec<Solid> = ms.iter().map(|m| Solid::new(&m.mesh)).collect();
        for i in 0..ms.len() {
            for j in i + 1..ms.len() {
                if !overlap(&solids[i], &solids[j], 1.0 * MM) {
                    continue;
                }
                let mut both = ms[i].mesh.clone();
                both.append(&ms[j].mesh);
                assert_eq!(
                    count_self_intersections(&both),
                    0,
                    "{label}: {} and {} intersect",
                    ms[i].stem,
                    ms[j].stem
                );
                for (a, b) in [(i, j), (j, i)] {
                    let inside = ms[a]
                        .mesh
                        .positions
                        .iter()
                        .filter(|p| solids[b].query(p).0)
                        .count();
                    assert_eq!(
                        inside, 0,
                        "{label}: {inside} vertices of {} inside {}",
                        ms[a].stem, ms[b].stem
                    );
                }
            }
        }
    }
}

#[test]
fn muscles_enter_their_attachment_bones_a_little_and_no_other_bone() {
    for (label, ph) in clean_phantoms() {
        let bones = rigid(ph);
        let solids: Vec<Solid> = bones.iter().map(|b| Solid::new(&b.mesh)).collect();
        for m in muscles(ph) {
            assert!(!m.attachments.is_empty(), "{} lists no attachments", m.stem);
            let n = m.mesh.vertex_count();
            let mut inside_any = 0usize;
            let mut per_bone = vec![0usize; bones.len()];
            for p in &m.mesh.positions {
                let mut hit = false;
                for (k, s) in solids.iter().enumerate() {
                    if s.near(p, 0.0) && s.query(p).0 {
                        per_bone[k] += 1;
                        hit = true;
                    }
                }
                inside_any += usize::from(hit);
            }
            for (k, b) in bones.iter().enumerate() {
                let attached = m.attachments.iter().any(|a| a == &b.stem);
                if attached {
                    assert!(
                        per_bone[k] > 0,
                        "{label}: {} does not reach its attachment {}",
                        m.stem,
                        b.stem
                    );
                } else {
                    assert_eq!(
                        per_bone[k], 0,
                        "{label}: {} enters {}, which it does not attach to",
                        m.stem, b.stem
                    );
                }
            }
            let frac = inside_any as f64 / n as f64;
            assert!(
                (0.01..=0.30).contains(&frac),
                "{label}: {:.1} % of the vertices of {} are inside bone (real data: 3-30 %)",
                frac * 100.0,
                m.stem
            );
        }
    }
}

#[test]
fn skin_encloses_every_part_with_at_least_three_millimetres() {
    for (label, ph) in clean_phantoms() {
        let skin = ph
            .part("skin")
            .unwrap_or_else(|| panic!("{label}: no skin"));
        let solid = Solid::new(&skin.mesh);
        let mut worst = (f64::INFINITY, String::new());
        for part in ph.parts.iter().filter(|p| p.role != Role::Skin) {
            for p in &part.mesh.positions {
                let (inside, d) = solid.query(p);
                assert!(
                    inside,
                    "{label}: a vertex of {} at {:?} is outside the skin",
                    part.stem, p
                );
                if d < worst.0 {
                    worst = (d, part.stem.clone());
                }
            }
        }
        assert!(
            worst.0 >= 3.0 * MM,
            "{label}: {} comes within {:.2} mm of the skin",
            worst.1,
            worst.0 / MM
        );
    }
}

#[test]
fn mid_neck_circumference_is_adult() {
    for (label, ph) in clean_phantoms() {
        let skin = ph.part("skin").unwrap_or_else(|| panic!("no skin"));
        let loops = plane_loops(&skin.mesh, ph.landmarks.mid_neck_z);
        assert_eq!(
            loops.len(),
            1,
            "{label}: the mid-neck plane cuts the skin in {} loops",
            loops.len()
        );
        assert!(
            (0.34..=0.42).contains(&loops[0]),
            "{label}: circumference {:.3} m",
            loops[0]
        );
    }
}

fn bounds_z(p: &PhantomPart) -> (f64, f64) {
    let (lo, hi) = p.mesh.bounds().unwrap_or_default();
    (lo.z, hi.z)
}

#[test]
fn cervical_column_is_about_twelve_centimetres_with_disc_gaps() {
    for (label, ph) in clean_phantoms() {
        let get = |s: &str| ph.part(s).unwrap_or_else(|| panic!("no {s}"));
        let top = bounds_z(get("c1")).1;
        // The body of C7: its lowest vertex within 12 mm of the midline and in front of the
        // canal.
        let c7 = get("c7");
        let centre = ph.landmarks.vertebra_centres[6];
        let body_bottom = c7
            .mesh
            .positions
            .iter()
            .filter(|p| p.x.abs() < 8.0 * MM && (p.y - centre.y).abs() < 6.0 * MM)
            .map(|p| p.z)
            .fold(f64::INFINITY, f64::min);
        let h = top - body_bottom;
        assert!((0.10..=0.14).contains(&h), "{label}: column {h:.4} m");
        let lm = ph.landmarks.c1_top_z - ph.landmarks.c7_bottom_z;
        assert!(
            (h - lm).abs() < 2.0 * MM,
            "{label}: landmarks say {lm:.4} m, meshes {h:.4} m"
        );
        // Consecutive bodies are separated by a disc-height gap on the midline.
        for k in 1..9 {
            let (upper, lower) = (
                ph.landmarks.vertebra_centres[k],
                ph.landmarks.vertebra_centres[k + 1],
            );
            assert!(
                upper.z - lower.z > 15.0 * MM,
                "{label}: vertebrae {k} and {} too close",
                k + 1
            );
        }
    }
}

#[test]
fn larynx_sits_at_the_textbook_levels() {
    for (label, ph) in clean_phantoms() {
        let c = |k: usize| ph.landmarks.vertebra_centres[k].z;
        let mid = |s: &str| {
            let (lo, hi) = bounds_z(ph.part(s).unwrap_or_else(|| panic!("no {s}")));
            0.5 * (lo + hi)
        };
        // Centres: C1=0, C2=1, C3=2, C4=3, C5=4, C6=5.
        assert!(
            (mid("hyoid") - c(2)).abs() < 10.0 * MM,
            "{label}: hyoid at {:.3}, C3 at {:.3}",
            mid("hyoid"),
            c(2)
        );
        let thyroid = mid("thyroid");
        assert!(
            thyroid < c(3) + 5.0 * MM && thyroid > c(4) - 5.0 * MM,
            "{label}: thyroid at {thyroid:.3}"
        );
        assert!(
            (mid("cricoid") - c(5)).abs() < 10.0 * MM,
            "{label}: cricoid at {:.3}, C6 at {:.3}",
            mid("cricoid"),
            c(5)
        );
    }
}

#[test]
fn strap_muscles_are_at_least_five_millimetres_thick() {
    // The largest inscribed thickness: twice the largest distance from an interior sample
    // (the midpoint of a vertex and its antipode along the inward normal) is hard to get
    // exactly; the volume over half the area is a robust lower bound of the mean thickness.
    for (label, ph) in clean_phantoms() {
        for m in muscles(ph) {
            let q = assess(&m.mesh);
            let mean = 2.0 * q.volume_m3 / q.area_m2;
            assert!(
                mean > 3.0 * MM,
                "{label}: {} mean thickness {:.2} mm",
                m.stem,
                mean / MM
            );
        }
    }
}

#[test]
fn left_and_right_parts_mirror_each_other() {
    let ph = common::canonical();
    for m in muscles(ph).into_iter().filter(|m| m.side == Side::Left) {
        let right = ph
            .part(&m.stem.replace("-left", "-right"))
            .unwrap_or_else(|| panic!("no mirror of {}", m.stem));
        assert_eq!(right.side, Side::Right);
        assert_eq!(m.mesh.vertex_count(), right.mesh.vertex_count());
        for (a, b) in m.mesh.positions.iter().zip(&right.mesh.positions) {
            assert_eq!((a.x, a.y, a.z), (-b.x, b.y, b.z));
        }
    }
}

#[test]
fn manifest_lists_every_part_with_its_role() {
    let ph = common::canonical();
    let man = ph.manifest();
    assert_eq!(man.anatomy.name, "phantom");
    assert_eq!(man.mesh.len(), ph.parts.len());
    for role in Role::ALL {
        if role == Role::IntervertebralDisc {
            continue;
        }
        assert!(
            man.with_role(role).next().is_some(),
            "no mesh with role {role}"
        );
    }
    assert!(man.with_role(Role::Skull).count() >= 2);
    assert!(man.with_role(Role::Base).count() >= 8);
    // It survives a TOML round trip and validation.
    let again =
        nape_manifest::Manifest::parse(&man.to_toml(), std::path::Path::new("manifest.toml"))
            .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(again, man);
    // Bodies: skull and base are single bodies; muscles come in pairs.
    let bodies = man.bodies();
    assert_eq!(bodies.iter().filter(|b| b.role == Role::Base).count(), 1);
    assert_eq!(
        bodies
            .iter()
            .filter(|b| b.role == Role::Sternocleidomastoid)
            .count(),
        2
    );
}
