//! Extrusion speed on the real muscles (issue 3: each under 2 s on 2 cores): the hexahedral
//! extrusion (2.5 mm, one segment) of both sternocleidomastoids, sternohyoids and
//! thyrohyoids, at full resolution and in target mode (the paper's 91 / 90 / 152).
//! TetGen's benchmark is in the nape-volume tool (`tools/nape-volume/benches/tet.rs`).
//! Surfaces are cleaned in setup with `nape_mesh::clean::clean`, outside the timing.
//! Skips (with a note) when the anatomy is not present.
#![allow(clippy::unwrap_used)] // Benchmark code: a failed unwrap aborts the run.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use nape_mesh::clean::{CleanProfile, clean};
use nape_mesh::{LengthUnit, SurfaceMesh};
use nape_volume::{ExtrudeOptions, extrude};

fn load(file: &str, profile: &CleanProfile) -> Option<SurfaceMesh> {
    let path = nape_fixtures::anatomy_path()
        .join("bodyparts3d/obj")
        .join(file);
    if !path.is_file() {
        return None;
    }
    let raw = nape_meshio::read_mesh(
        &path,
        &nape_meshio::ReadOptions::new(LengthUnit::Millimetre),
    )
    .unwrap();
    Some(clean(&raw, profile).unwrap().0)
}

fn bench_volume(c: &mut Criterion) {
    if load("FJ1573.obj", &CleanProfile::default()).is_none() {
        eprintln!(
            "SKIP volume benchmarks: real anatomy not found at {}",
            nape_fixtures::anatomy_path().display()
        );
        return;
    }
    let mut group = c.benchmark_group("volume");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(3));
    for (file, name, paper) in [
        ("FJ1573.obj", "left sternocleidomastoid", 91),
        ("FJ1595.obj", "right sternocleidomastoid", 91),
        ("FJ1574.obj", "left sternohyoid", 90),
        ("FJ1596.obj", "right sternohyoid", 90),
        ("FJ1577.obj", "left thyrohyoid", 152),
        ("FJ1599.obj", "right thyrohyoid", 152),
    ] {
        let surface = load(file, &CleanProfile::default()).unwrap();
        group.bench_function(format!("extrude {name} (2.5 mm)"), |b| {
            b.iter(|| extrude(black_box(&surface), &ExtrudeOptions::default()).unwrap())
        });
        let target = ExtrudeOptions {
            target_elements: Some(paper),
            ..ExtrudeOptions::default()
        };
        group.bench_function(format!("extrude {name} (target {paper})"), |b| {
            b.iter(|| extrude(black_box(&surface), &target).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, bench_volume);
criterion_main!(benches);
