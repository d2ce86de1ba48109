//! Closest-point queries per second: nape-spatial's OBB tree against parry's TriMesh BVH on
//! the same mesh and query set (points within 2 cm of a ~20k-triangle surface), and, when
//! the real anatomy is present, on the merged C1–C7 vertebrae queried with MakeHuman skin
//! vertices of the neck region.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Point3;
use nape_mesh::{LengthUnit, SurfaceMesh};
use nape_spatial::ObbTree;
use parry3d_f64::math::Vector as PV;
use parry3d_f64::query::PointQuery;

fn run(c: &mut Criterion, name: &str, mesh: &SurfaceMesh, queries: &[Point3<f64>]) {
    let tree = ObbTree::from_mesh(mesh).unwrap();
    let parry = common::parry_mesh(mesh);
    let pq: Vec<PV> = queries.iter().map(|p| PV::new(p.x, p.y, p.z)).collect();
    let mut g = c.benchmark_group(name);
    g.throughput(Throughput::Elements(queries.len() as u64));
    g.bench_function("obb", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for p in queries {
                s += tree.closest_point(p).map_or(0.0, |h| h.distance);
            }
            black_box(s)
        })
    });
    g.bench_function("parry", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for p in &pq {
                s += parry.project_local_point(*p, false).point.x;
            }
            black_box(s)
        })
    });
    g.finish();
}

fn synthetic(c: &mut Criterion) {
    let mesh = common::blob(Point3::new(0.0, 0.0, 1.4), 0.05, 0.12, 100, 100);
    let queries = common::near_points(&mesh, 10_000, 0.02, 7);
    run(c, "blob_20k", &mesh, &queries);
}

fn anatomy(c: &mut Criterion) {
    let dir = nape_fixtures::anatomy_path();
    let skin_path = dir.join("makehuman/base.obj");
    let files = [
        "FJ3176", "FJ3177", "FJ3161", "FJ3164", "FJ3167", "FJ3170", "FJ3172",
    ];
    if !skin_path.is_file() || !dir.join("bodyparts3d/obj").is_dir() {
        println!(
            "note: real anatomy not found at {} (set NAPE_ANATOMY); skipping",
            dir.display()
        );
        return;
    }
    let mut bones = SurfaceMesh::new();
    for f in files {
        let p = dir.join(format!("bodyparts3d/obj/{f}.obj"));
        let m = nape_meshio::read_mesh(&p, &nape_meshio::ReadOptions::new(LengthUnit::Millimetre))
            .unwrap();
        bones.append(&m);
    }
    let skin = nape_meshio::read_mesh(
        &skin_path,
        &nape_meshio::ReadOptions::new(LengthUnit::Decimetre).with_group("body"),
    )
    .unwrap();
    // The README's rough axis map (x, -z, y) * 1.03 with the feet at z = 0, then the neck
    // band (within 3 cm of the vertebrae's height, 12 cm of their mid-plane) centred on the
    // vertebrae horizontally: a stand-in for the real registration.
    let (lo, hi) = bones.bounds().unwrap();
    let mapped: Vec<Point3<f64>> = skin
        .positions
        .iter()
        .map(|p| Point3::new(p.x, -p.z, p.y) * 1.03)
        .collect();
    let feet = mapped.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let bone_mid = (lo.coords + hi.coords) * 0.5;
    let band: Vec<Point3<f64>> = mapped
        .iter()
        .map(|p| p - nalgebra::Vector3::new(0.0, 0.0, feet))
        .filter(|p| p.z >= lo.z - 0.03 && p.z <= hi.z + 0.03 && (p.x - bone_mid.x).abs() < 0.12)
        .collect();
    if band.is_empty() {
        println!("note: no skin vertices in the neck band; skipping the anatomy benchmark");
        return;
    }
    let mid = band
        .iter()
        .fold(nalgebra::Vector3::zeros(), |s, p| s + p.coords)
        / band.len() as f64;
    let shift = nalgebra::Vector3::new(bone_mid.x - mid.x, bone_mid.y - mid.y, 0.0);
    let queries: Vec<Point3<f64>> = band.iter().map(|p| p + shift).collect();
    let tree = ObbTree::from_mesh(&bones).unwrap();
    let mean = queries
        .iter()
        .map(|p| tree.closest_point(p).unwrap().distance)
        .sum::<f64>()
        / queries.len() as f64;
    println!(
        "anatomy: C1-C7 {} triangles, {} skin vertices in the neck band, mean distance {mean:.4} m",
        bones.triangles().count(),
        queries.len()
    );
    run(c, "c1_c7_skin", &bones, &queries);
}

criterion_group!(benches, synthetic, anatomy);
criterion_main!(benches);
