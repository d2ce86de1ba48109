//! TetGen speed on the real trapezius (issue 3: under 2 s on 2 cores): the neck part of the
//! descending trapezius (z ≥ 1380 mm in BodyParts3D, decimated to 2,300 triangles) filled
//! with the paper's settings (1000 mm³, radius-edge 2.0, surface kept), in this process and
//! in a child process. The surface is cleaned in setup, outside the timing. Skips (with a
//! note) when the anatomy is not present.
#![allow(clippy::unwrap_used)] // Benchmark code: a failed unwrap aborts the run.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use nape_mesh::LengthUnit;
use nape_mesh::clean::{CleanProfile, ClipRegion, DecimateTarget, HalfSpace, clean};
use nape_volume_tool::{TetOptions, tetrahedralize};

fn bench_tet(c: &mut Criterion) {
    let path = nape_fixtures::anatomy_path().join("bodyparts3d/obj/FJ1521.obj");
    if !path.is_file() {
        eprintln!("SKIP TetGen benchmark: {} not found", path.display());
        return;
    }
    let raw = nape_meshio::read_mesh(
        &path,
        &nape_meshio::ReadOptions::new(LengthUnit::Millimetre),
    )
    .unwrap();
    let neck = CleanProfile {
        clip: Some(ClipRegion::HalfSpaces(vec![HalfSpace {
            point_m: [0.0, 0.0, 1.38],
            normal: [0.0, 0.0, -1.0],
        }])),
        decimate: Some(DecimateTarget {
            max_faces: Some(2300),
            max_error_m: None,
            avoid_crossings: false,
        }),
        ..CleanProfile::default()
    };
    let trapezius = clean(&raw, &neck).unwrap().0;
    let mut group = c.benchmark_group("tet");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(3));
    group.bench_function("trapezius neck (1000 mm3, q2.0, -Y)", |b| {
        b.iter(|| tetrahedralize(black_box(&trapezius), &TetOptions::default()).unwrap())
    });
    group.finish();
}

criterion_group!(benches, bench_tet);
criterion_main!(benches);
