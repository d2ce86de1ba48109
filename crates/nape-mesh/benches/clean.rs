//! Speed of the cleaning pipeline and the quality checks.
//!
//! On the real anatomy (when present, see `nape_fixtures::anatomy_path`): cleaning all 75
//! BodyParts3D files with the default profile (target: well under 10 s on 2 cores), and
//! self-intersections, `assess` and decimation on the merged 21-bone skull (127k input
//! triangles; target: self-intersections well under 1 s). Always: a synthetic sphere.

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use nape_mesh::clean::{CleanProfile, DecimateTarget, clean, count_self_intersections, decimate};
use nape_mesh::topology::assess;
use nape_mesh::{Point, SurfaceMesh};

fn anatomy() -> Option<(Vec<SurfaceMesh>, SurfaceMesh)> {
    let dir = nape_fixtures::anatomy_path();
    let manifest = std::fs::read_to_string(dir.join("bodyparts3d/MANIFEST.tsv")).ok()?;
    let mut files = Vec::new();
    let mut skull = SurfaceMesh::new();
    for line in manifest.lines().skip(1) {
        let cols: Vec<&str> = line.split('\t').collect();
        let (Some(file), Some(role)) = (cols.first(), cols.get(1)) else {
            continue;
        };
        let mesh = common::load_obj(&dir.join("bodyparts3d/obj").join(file), 1e-3, None);
        if *role == "skull" {
            let (cleaned, _) = clean(&mesh, &CleanProfile::default()).ok()?;
            skull.append(&cleaned);
        }
        files.push(mesh);
    }
    Some((files, skull))
}

fn benches(c: &mut Criterion) {
    let profile = CleanProfile::default();
    let mut sphere = common::uv_sphere(Point::origin(), 0.1, 200, 256);
    // Split every vertex per face, as a normal-splitting exporter does.
    let mut soup = SurfaceMesh {
        groups: sphere.groups.clone(),
        ..Default::default()
    };
    for f in &sphere.faces {
        let base = soup.positions.len() as u32;
        soup.positions
            .extend(f.iter().map(|&v| sphere.positions[v as usize]));
        let corners: Vec<u32> = (0..f.len() as u32).map(|i| base + i).collect();
        soup.push_face(&corners, 0);
    }
    c.bench_function("clean_soup_sphere_51k_faces", |b| {
        b.iter(|| clean(&soup, &profile).map(|(m, _)| m.face_count()))
    });
    sphere = sphere.triangulated();
    c.bench_function("self_intersections_sphere_102k_triangles", |b| {
        b.iter(|| count_self_intersections(&sphere))
    });

    let Some((files, skull)) = anatomy() else {
        eprintln!("SKIP real-anatomy benchmarks: data not found");
        return;
    };
    let mut group = c.benchmark_group("anatomy");
    group.sample_size(10);
    group.bench_function("clean_all_75_bodyparts3d_files", |b| {
        b.iter(|| {
            files
                .iter()
                .map(|m| clean(m, &profile).map(|(m, _)| m.face_count()).unwrap_or(0))
                .sum::<usize>()
        })
    });
    group.bench_function("self_intersections_skull", |b| {
        b.iter(|| count_self_intersections(&skull))
    });
    group.bench_function("assess_skull", |b| b.iter(|| assess(&skull)));
    group.bench_function("decimate_skull_to_20k", |b| {
        b.iter(|| {
            let mut m = skull.clone();
            decimate(
                &mut m,
                &DecimateTarget {
                    max_faces: Some(20_000),
                    max_error_m: None,
                    avoid_crossings: false,
                },
            )
        })
    });
    group.finish();
}

criterion_group!(clean_benches, benches);
criterion_main!(clean_benches);
