//! Baking a pipeline's artifacts and loading the baked model (issue 5's targets: bake the
//! BodyParts3D neck under 10 s, load a model under 10 ms).
//!
//! The artifacts come from a `nape run`: `NAPE_BAKE_ARTIFACTS` (default `out/default`, the
//! README's main job) baked with `NAPE_BAKE_PIPELINE` (default `pipelines/default.toml`).
//! For the real neck:
//!
//! ```sh
//! target/release/nape run pipelines/bodyparts3d-neck.toml --out out/bp3d
//! NAPE_BAKE_ARTIFACTS=out/bp3d NAPE_BAKE_PIPELINE=pipelines/bodyparts3d-neck.toml \
//!   cargo bench -p nape-bake --bench bake
//! ```

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn from_env(var: &str, default: &str) -> PathBuf {
    // Relative paths are taken from the workspace root (benches run in the crate directory).
    root().join(std::env::var_os(var).map_or_else(|| PathBuf::from(default), PathBuf::from))
}

fn bench(c: &mut Criterion) {
    let artifacts = from_env("NAPE_BAKE_ARTIFACTS", "out/default");
    let pipeline = from_env("NAPE_BAKE_PIPELINE", "pipelines/default.toml");
    if !artifacts.join("bind/skin.json").is_file() {
        println!(
            "skip: no artifacts in {} (run `scripts/main.sh` or set NAPE_BAKE_ARTIFACTS)",
            artifacts.display()
        );
        return;
    }
    let inputs = |scene: Option<&str>| nape_bake::BakeInputs {
        pipeline: pipeline.clone(),
        artifacts: artifacts.clone(),
        scene: scene.map(|s| root().join("pipelines/scenes").join(s)),
    };
    let mut group = c.benchmark_group("bake");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(10));
    for (name, scene) in [("full", None), ("flexion", Some("flexion.toml"))] {
        let inputs = inputs(scene);
        group.bench_function(name, |b| {
            b.iter(|| {
                let baked = nape_bake::bake(&inputs).unwrap_or_else(|e| panic!("{e}"));
                black_box(nape_format::write(&baked.model).unwrap_or_else(|e| panic!("{e}")))
            })
        });
    }
    group.finish();
    let baked = nape_bake::bake(&inputs(None)).unwrap_or_else(|e| panic!("{e}"));
    let bytes = nape_format::write(&baked.model).unwrap_or_else(|e| panic!("{e}"));
    println!("model: {} bytes", bytes.len());
    let file = tempfile::NamedTempFile::new().unwrap_or_else(|e| panic!("{e}"));
    std::fs::write(file.path(), &bytes).unwrap_or_else(|e| panic!("{e}"));
    let mut group = c.benchmark_group("load");
    group.bench_function("bytes", |b| {
        b.iter(|| black_box(nape_format::read(black_box(&bytes)).unwrap_or_else(|e| panic!("{e}"))))
    });
    group.bench_function("bytes-trusted", |b| {
        // A runtime loading its own bake may skip the SHA-256 of the content.
        let options = nape_format::ReadOptions {
            verify_digest: false,
        };
        b.iter(|| {
            black_box(
                nape_format::read_with(black_box(&bytes), options)
                    .unwrap_or_else(|e| panic!("{e}")),
            )
        })
    });
    group.bench_function("file", |b| {
        b.iter(|| black_box(nape_format::read_file(file.path()).unwrap_or_else(|e| panic!("{e}"))))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
