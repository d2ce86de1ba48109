//! `tests/c/flexion_digest.c`, built with the system C compiler against `libnape_capi.a`,
//! steps the phantom flexion bake 100 times and prints a state digest computed in C; it
//! must equal, bit for bit, the digest of a `nape_runtime::World` stepped the same way in
//! Rust (and the library's `nape_state_digest`).
//!
//! The model is `$NAPE_FLEXION_MODEL` when set (scripts/test.sh bakes it once for this test
//! and the Python tests), else this test bakes it with the built `nape` and `nape-bake`
//! tools (`cargo build --release --bins` first).

#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use nape_capi::{NapeCounts, state_digest};
use nape_fixtures::workspace_root;

const STEPS: usize = 100;

/// `target/<profile>`: test executables live in `target/<profile>/deps/`.
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().and_then(Path::parent).unwrap().to_path_buf()
}

fn run(cmd: &mut Command) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\n{}{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The phantom flexion bake, and the directory that holds it when this test made it.
fn flexion_model() -> (PathBuf, Option<tempfile::TempDir>) {
    if let Some(p) = std::env::var_os("NAPE_FLEXION_MODEL") {
        return (PathBuf::from(p), None);
    }
    let bin = profile_dir();
    let (nape, bake) = (bin.join("nape"), bin.join("nape-bake"));
    assert!(
        nape.is_file() && bake.is_file(),
        "{} and {} are not built: run `cargo build --release --bins` first (scripts/test.sh \
         does), or set NAPE_FLEXION_MODEL to a phantom flexion bake",
        nape.display(),
        bake.display()
    );
    let dir = tempfile::tempdir().unwrap();
    let root = workspace_root();
    let pipeline = root.join("pipelines/default.toml");
    let artifacts = dir.path().join("default");
    run(Command::new(&nape)
        .arg("run")
        .arg(&pipeline)
        .arg("--out")
        .arg(&artifacts));
    let model = dir.path().join("flexion.nape");
    run(Command::new(&bake)
        .arg("--pipeline")
        .arg(&pipeline)
        .arg("--artifacts")
        .arg(&artifacts)
        .arg("--scene")
        .arg(root.join("pipelines/scenes/flexion.toml"))
        .arg("--out")
        .arg(&model));
    (model, Some(dir))
}

/// The static library built with the rlib this test links: `cargo test` leaves it in
/// `target/<profile>/deps/` (only `cargo build` copies it up to `target/<profile>/`).
fn static_library() -> PathBuf {
    let deps = profile_dir().join("deps/libnape_capi.a");
    let lib = if deps.is_file() {
        deps
    } else {
        profile_dir().join("libnape_capi.a")
    };
    assert!(
        lib.is_file(),
        "{} is missing: cargo builds it with this crate's library (crate-type staticlib)",
        lib.display()
    );
    lib
}

/// Compiles the C program against the static library.
fn build_c_program(out_dir: &Path) -> PathBuf {
    let lib = static_library();
    let root = workspace_root();
    let exe = out_dir.join("flexion_digest");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    run(Command::new(&cc)
        .args([
            "-std=c99",
            "-O2",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
        ])
        .arg("-I")
        .arg(root.join("crates/nape-capi/include"))
        .arg(root.join("tests/c/flexion_digest.c"))
        .arg(&lib)
        // What rustc's staticlibs need on Linux (`--print native-static-libs`).
        .args([
            "-lgcc_s",
            "-lutil",
            "-lrt",
            "-lpthread",
            "-lm",
            "-ldl",
            "-lc",
        ])
        .arg("-o")
        .arg(&exe));
    exe
}

fn field<'a>(output: &'a str, key: &str) -> &'a str {
    output
        .lines()
        .find_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix(' ')))
        .unwrap_or_else(|| panic!("no `{key}` line in the C program's output:\n{output}"))
}

#[test]
fn the_c_program_and_the_rust_runtime_give_the_same_flexion_digest() {
    let (model_path, _baked) = flexion_model();
    let tmp = tempfile::tempdir().unwrap();
    let exe = build_c_program(tmp.path());
    let output = run(Command::new(&exe).arg(&model_path).arg(STEPS.to_string()));

    let model = nape_format::read_file(&model_path).unwrap();
    let counts = NapeCounts::of(&model);
    let mut world = nape_runtime::World::new(&model, nape_runtime::Options::default()).unwrap();
    let rest = state_digest(&world, &counts);
    for _ in 0..STEPS {
        world.step(1.0 / 60.0).unwrap();
    }
    let rust = format!("0x{:016x}", state_digest(&world, &counts));
    assert_ne!(rust, format!("0x{rest:016x}"), "the flexion moves the neck");

    assert_eq!(field(&output, "steps"), STEPS.to_string());
    assert_eq!(
        field(&output, "skin_vertices"),
        counts.skin_vertices.to_string()
    );
    assert_eq!(field(&output, "fe_nodes"), counts.fe_nodes.to_string());
    assert_eq!(field(&output, "bodies"), counts.bodies.to_string());
    let time: f64 = field(&output, "time").parse().unwrap();
    assert_eq!(time, world.time(), "{output}");
    assert_eq!(field(&output, "digest_abi"), rust, "{output}");
    assert_eq!(field(&output, "digest_c"), rust, "{output}");
    println!("flexion digest after {STEPS} steps: {rust}");
}

#[test]
fn the_c_program_reports_a_bad_file_with_the_runtime_message() {
    let tmp = tempfile::tempdir().unwrap();
    let exe = build_c_program(tmp.path());
    let bad = tmp.path().join("bad.nape");
    std::fs::write(&bad, [0u8; 4]).unwrap();
    let out = Command::new(&exe).arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("NAPE_STATUS_FORMAT")
            && stderr.contains("bad.nape")
            && stderr.contains("truncated"),
        "{stderr}"
    );
}
