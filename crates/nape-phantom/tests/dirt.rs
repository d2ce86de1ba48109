//! The dirty variant carries each kind of real-data dirt, and only repairable dirt.

mod common;

use std::collections::HashSet;

use nape_mesh::SurfaceMesh;
use nape_mesh::topology::{EdgeMap, assess, face_components};

/// What a minimal cleaner does: weld identical positions, drop faces with a repeated
/// corner, duplicates and faces hanging on a vertex of their own, keep the largest
/// component.
fn repair(m: &SurfaceMesh) -> SurfaceMesh {
    let mut w = common::weld_exact(m);
    let mut seen = HashSet::new();
    let mut uses = vec![0u32; w.positions.len()];
    for f in &w.faces {
        for &i in f.iter() {
            uses[i as usize] += 1;
        }
    }
    let faces = w.faces.clone();
    w.retain_faces(|i| {
        let f = &faces[i];
        let mut k: Vec<u32> = f.to_vec();
        k.sort_unstable();
        let repeated = k.windows(2).any(|p| p[0] == p[1]);
        let lonely = f.iter().any(|&v| uses[v as usize] == 1);
        !repeated && !lonely && seen.insert(k)
    });
    let edges = EdgeMap::new(&w);
    let comps = face_components(&w, &edges);
    let groups = comps.faces();
    let largest = groups
        .iter()
        .max_by_key(|g| g.len())
        .cloned()
        .unwrap_or_default();
    let keep: HashSet<u32> = largest.into_iter().collect();
    w.retain_faces(|i| keep.contains(&(i as u32)));
    w.remove_unused_vertices();
    w
}

#[test]
fn dirty_phantom_has_every_kind_of_dirt() {
    let ph = common::dirty();
    let mut seams = 0;
    let mut fragments = 0;
    let mut shells = 0;
    let mut non_manifold = 0;
    let mut duplicates = 0;
    let mut degenerate = 0;
    for p in &ph.parts {
        let q = assess(&p.mesh);
        let d = &p.dirt;
        if d.seam_vertices > 0 {
            assert!(
                q.boundary_edges > 0,
                "{}: a seam must leave the mesh open",
                p.stem
            );
            seams += 1;
        }
        if d.stray_fragments + d.inner_shells > 0 {
            assert!(
                q.components > 1,
                "{}: fragments must be separate components",
                p.stem
            );
            fragments += d.stray_fragments;
            shells += d.inner_shells;
        }
        if d.fins > 0 {
            assert!(
                q.non_manifold_edges >= d.fins,
                "{}: {} fins, {} non-manifold edges",
                p.stem,
                d.fins,
                q.non_manifold_edges
            );
            non_manifold += d.fins;
        }
        if d.degenerate_faces > 0 {
            assert!(
                q.degenerate_faces > 0,
                "{}: degenerate faces not detected",
                p.stem
            );
            degenerate += d.degenerate_faces;
        }
        let mut keys = HashSet::new();
        let dup = p
            .mesh
            .faces
            .iter()
            .filter(|f| {
                let mut k = f.to_vec();
                k.sort_unstable();
                !keys.insert(k)
            })
            .count();
        assert_eq!(dup, d.duplicate_faces, "{}", p.stem);
        duplicates += dup;
        if *d == nape_phantom::DirtReport::default() {
            assert!(
                q.is_watertight_solid() && q.components == 1,
                "{} should be clean: {q:?}",
                p.stem
            );
        }
    }
    assert!(
        seams >= 2
            && fragments >= 5
            && shells >= 2
            && non_manifold >= 4
            && duplicates >= 3
            && degenerate >= 4
    );
    // An inner shell is inverted: its own volume is negative.
    let c4 = ph.part("c4").unwrap_or_else(|| panic!("no c4"));
    let edges = EdgeMap::new(&c4.mesh);
    let comps = face_components(&c4.mesh, &edges);
    let vols = nape_mesh::topology::component_volumes(&c4.mesh, &comps);
    assert!(vols.iter().any(|&v| v < 0.0), "{vols:?}");
}

#[test]
fn dirt_is_repairable_back_to_the_clean_part() {
    let dirty = common::dirty();
    let clean = common::canonical();
    for p in dirty
        .parts
        .iter()
        .filter(|p| p.dirt != nape_phantom::DirtReport::default())
    {
        let fixed = repair(&p.mesh);
        let q = assess(&fixed);
        assert!(q.is_watertight_solid(), "{}: {q:?}", p.stem);
        let reference = clean
            .part(&p.stem)
            .unwrap_or_else(|| panic!("no clean {}", p.stem));
        assert_eq!(
            fixed.face_count(),
            reference.mesh.face_count(),
            "{}",
            p.stem
        );
        let (a, b) = (fixed.signed_volume(), reference.mesh.signed_volume());
        assert!(
            (a - b).abs() < 1e-9 * b.abs().max(1e-12) + 1e-15,
            "{}: {a} vs {b}",
            p.stem
        );
    }
}
