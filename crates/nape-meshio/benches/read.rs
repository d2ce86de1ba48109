//! Read speed on real data: the largest BodyParts3D part and the MakeHuman skin, plus OBJ and
//! binary PLY writing of the same mesh. Skips (with a note) when the anatomy is not present.
#![allow(clippy::unwrap_used)] // Benchmark code: a failed unwrap aborts the run.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nape_mesh::LengthUnit;
use nape_meshio::{PlyEncoding, ReadOptions, read_mesh, read_mesh_bytes, write_obj, write_ply};

fn bench_read(c: &mut Criterion) {
    let anatomy = nape_fixtures::anatomy_path();
    let largest = anatomy.join("bodyparts3d/obj/FJ3279.obj");
    let skin = anatomy.join("makehuman/base.obj");
    if !largest.is_file() || !skin.is_file() {
        eprintln!(
            "SKIP read benchmarks: real anatomy not found at {}",
            anatomy.display()
        );
        return;
    }
    let mut group = c.benchmark_group("read");
    for (name, path, opts) in [
        (
            "bodyparts3d FJ3279.obj (mm)",
            &largest,
            ReadOptions::new(LengthUnit::Millimetre),
        ),
        (
            "makehuman base.obj group body (dm)",
            &skin,
            ReadOptions::new(LengthUnit::Decimetre).with_group("body"),
        ),
    ] {
        let bytes = std::fs::read(path).unwrap();
        group.throughput(Throughput::Bytes(bytes.len() as u64));
        let format = nape_meshio::MeshFormat::Obj;
        group.bench_function(name, |b| {
            b.iter(|| read_mesh_bytes(black_box(&bytes), format, path, &opts).unwrap())
        });
    }
    let mesh = read_mesh(&largest, &ReadOptions::new(LengthUnit::Millimetre)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // Binary PLY read of the same mesh, for comparison with the text formats.
    let ply = dir.path().join("m.ply");
    write_ply(&ply, &mesh, PlyEncoding::BinaryLittleEndian).unwrap();
    let bytes = std::fs::read(&ply).unwrap();
    group.throughput(Throughput::Bytes(bytes.len() as u64));
    let metres = ReadOptions::new(LengthUnit::Metre);
    group.bench_function("binary PLY of FJ3279", |b| {
        b.iter(|| {
            read_mesh_bytes(
                black_box(&bytes),
                nape_meshio::MeshFormat::Ply,
                &ply,
                &metres,
            )
            .unwrap()
        })
    });
    group.finish();

    // Atomic writes of the same mesh (including the fsync before the rename).
    let mut group = c.benchmark_group("write FJ3279");
    for (name, file) in [("OBJ", "m.obj"), ("binary PLY", "m.ply")] {
        let out = dir.path().join(file);
        group.bench_function(name, |b| {
            b.iter(|| write_either(&out, &mesh));
        });
    }
    group.finish();
}

fn write_either(path: &Path, mesh: &nape_mesh::SurfaceMesh) {
    if path.extension().is_some_and(|e| e == "obj") {
        write_obj(path, mesh).unwrap();
    } else {
        write_ply(path, mesh, PlyEncoding::BinaryLittleEndian).unwrap();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench_read
}
criterion_main!(benches);
