//! A golden digest of a short phantom run (issue 6, DESIGN §7 "like rapier: a golden digest
//! test pins deterministic stepping"): the default pipeline's phantom baked for the flexion
//! scene, 30 steps of 1/60 s with the default `Options`, the digest of every particle
//! position and every body pose after them.
//!
//! Two runs in one process must give the same digest whatever the recorded value; the
//! recorded value [`GOLDEN`] pins the numbers. It is *our own output*, not a reference: it
//! changes whenever the stepping changes numerically (integrator, linear solver strategy,
//! assembly order, kernels), and the bake's output too. Updating it is legitimate only for an
//! intended numerical change: run this test, copy the printed value into [`GOLDEN`], and say
//! in the commit message what changed and why the new numbers are right (the verification
//! tests in `crates/nape-runtime/tests/verify` still pass).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use nape_fixtures::workspace_root;
use nape_runtime::{Options, World};
use nape_tests::tool;

/// Our own output, recorded with the runtime of commit 9a20a9c (backward Euler, one
/// linearized solve, direct refactorization every step) and that commit's phantom bake.
/// Update only as the module documentation says.
const GOLDEN: u64 = 0x2ee3_be84_cda0_431b;

/// FNV-1a over the values rounded to 1e-10 (m, or unit quaternion components), so that the
/// digest pins the algorithm rather than the last bits of one CPU's floating point.
fn digest(values: impl Iterator<Item = f64>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in values {
        for b in ((v * 1e10).round() as i64).to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

/// The phantom baked for the flexion scene: `$NAPE_FLEXION_MODEL` when set (scripts/test.sh
/// bakes it once for the tests that step it), else baked here, in `dir`, with the built
/// `nape` and `nape-bake` tools.
fn bake_flexion(dir: &Path) -> PathBuf {
    if let Some(p) = std::env::var_os("NAPE_FLEXION_MODEL") {
        return PathBuf::from(p);
    }
    let artifacts = dir.join("run");
    let run = Command::new(tool("nape").unwrap())
        .arg("run")
        .arg(workspace_root().join("pipelines/default.toml"))
        .arg("--out")
        .arg(&artifacts)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let model = dir.join("flexion.nape");
    let bake = Command::new(tool("nape-bake").unwrap())
        .arg("--pipeline")
        .arg(workspace_root().join("pipelines/default.toml"))
        .arg("--artifacts")
        .arg(&artifacts)
        .arg("--scene")
        .arg(workspace_root().join("pipelines/scenes/flexion.toml"))
        .arg("--out")
        .arg(&model)
        .output()
        .unwrap();
    assert!(
        bake.status.success(),
        "{}",
        String::from_utf8_lossy(&bake.stderr)
    );
    model
}

#[test]
fn golden_digest_of_thirty_phantom_flexion_steps() {
    let tmp = tempfile::tempdir().unwrap();
    let model = nape_format::read_file(&bake_flexion(tmp.path())).unwrap();
    let run = || {
        let mut world = World::new(&model, Options::default()).unwrap();
        for _ in 0..30 {
            world.step(1.0 / 60.0).unwrap();
        }
        let mut values: Vec<f64> = world
            .particle_positions()
            .iter()
            .flat_map(|p| [p.x, p.y, p.z])
            .collect();
        for b in 0..model.bodies.len() {
            let pose = world.body_pose(b);
            values.extend(pose.translation);
            values.extend(pose.rotation);
        }
        // The run moved: the flexion turns the head, the skin follows.
        let mut moved: f64 = 0.0;
        for (f, body) in model.fe_bodies.iter().enumerate() {
            for (x, x0) in world.fe_nodes(f).iter().zip(&body.nodes) {
                moved = moved.max((x - nalgebra::Vector3::from(*x0)).norm());
            }
        }
        let mut skin = Vec::new();
        world.skin_positions(&mut skin);
        for (x, x0) in skin.iter().zip(&model.skin.vertices) {
            moved = moved.max((nalgebra::Vector3::from(*x) - nalgebra::Vector3::from(*x0)).norm());
        }
        (digest(values.into_iter()), moved, world.particle_count())
    };
    let (first, moved, particles) = run();
    let (second, _, _) = run();
    println!(
        "phantom flexion, 30 steps: {particles} particles, largest displacement {moved:.4e} m, digest {first:#018x}"
    );
    assert!(moved > 1e-3, "the phantom did not move: {moved}");
    assert_eq!(
        first, second,
        "two runs in one process differ: stepping is not deterministic"
    );
    assert_eq!(
        first, GOLDEN,
        "the phantom run's digest is {first:#018x}, recorded {GOLDEN:#018x}: the stepping changed \
         numerically. If that change is intended (solver, integrator, kernels or bake changed on \
         purpose, and the verification tests pass), set GOLDEN in tests/tests/phantom_golden.rs \
         to {first:#018x} and say why in the commit message; otherwise this is a regression"
    );
}
