//! Benchmark: cleaning all 75 BodyParts3D files with the default profile (read, clean,
//! assess, in parallel on every core), as `nape-clean` does before writing. Target: under
//! 10 s on 2 cores.
//!
//! Run with `cargo bench -p nape-clean` (set `NAPE_ANATOMY` to use another copy of the data).

use std::path::PathBuf;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use nape_clean::{Request, SizeCheck, prepare};
use nape_mesh::LengthUnit;
use nape_mesh::clean::CleanProfile;

fn bodyparts3d_inputs() -> Option<Vec<PathBuf>> {
    let dir = nape_fixtures::anatomy_dir("bench clean_all_75_bodyparts3d_files")?;
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir.join("bodyparts3d/obj"))
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "obj"))
        .collect();
    files.sort();
    Some(files)
}

fn clean_all(c: &mut Criterion) {
    let Some(inputs) = bodyparts3d_inputs() else {
        return;
    };
    let req = Request {
        inputs,
        units: LengthUnit::Millimetre,
        group: None,
        merge: None,
        profile: CleanProfile::default(),
        out_dir: PathBuf::from("unused"),
        size_check: SizeCheck::Anatomical,
    };
    let mut group = c.benchmark_group("nape-clean");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(30));
    group.bench_function("all_75_bodyparts3d_files_default_profile", |b| {
        b.iter(|| {
            let outcome = prepare(&req, &|| {}).expect("BodyParts3D cleans");
            assert_eq!(outcome.reports.len(), 75);
            outcome
        })
    });
    group.finish();
}

criterion_group!(benches, clean_all);
criterion_main!(benches);
