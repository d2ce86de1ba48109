//! The C ABI's overhead per step, as a fraction of the step time (docs/embedding.md,
//! "Overhead"):
//!
//! ```sh
//! cargo run --release -p nape-capi --example overhead -- MODEL.nape [STEPS] [--json OUT]
//! ```
//!
//! Two worlds of the model step the same scene in alternation, one through the ABI
//! (`nape_world_step`, then the skin, the FE nodes borrowed and the body poses read into
//! caller buffers) and one through `nape_runtime::World` directly (`step`, `skin_positions`,
//! the `fe_nodes` slices, `body_pose`). Per step, each side's time minus the runtime's own
//! step time (measured around `World::step`: the ABI reports it as `step_seconds`) is what
//! that side adds; the ABI's overhead is its addition minus the Rust side's (the readout
//! any embedding needs). Subtracting the measured step time cancels the step's own noise,
//! which on a shared machine is far larger than the overhead. Prints a Markdown table;
//! `--json` also writes the figures (the Python benchmark reads the Rust readout time).

// The example calls the C ABI with raw pointers, as a C program does.
#![allow(unsafe_code)]

use std::ffi::CString;
use std::ptr::{null, null_mut};
use std::time::Instant;

use nape_capi::*;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

fn check(s: NapeStatus, what: &str) -> Result<(), String> {
    if s == NapeStatus::Ok {
        return Ok(());
    }
    // SAFETY: nape_last_error returns a live NUL-terminated string on this thread.
    let msg = unsafe { std::ffi::CStr::from_ptr(nape_last_error()) };
    Err(format!("{what}: {s:?}: {}", msg.to_string_lossy()))
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: overhead MODEL.nape [STEPS] [--json OUT]";
    let path = args.first().ok_or(usage)?;
    let steps: usize = match args.get(1).filter(|a| !a.starts_with("--")) {
        Some(s) => s.parse().map_err(|e| format!("STEPS {s:?}: {e}"))?,
        None => 200,
    };
    let json = args
        .iter()
        .position(|a| a == "--json")
        .map(|i| args.get(i + 1).cloned().ok_or(usage))
        .transpose()?;
    let dt = 1.0 / 60.0;

    let model =
        nape_format::read_file(std::path::Path::new(path)).map_err(|e| format!("{path}: {e}"))?;
    let counts = NapeCounts::of(&model);
    let mut rust = nape_runtime::World::new(&model, nape_runtime::Options::default())
        .map_err(|e| e.to_string())?;

    let cpath = CString::new(path.as_str()).map_err(|e| e.to_string())?;
    let (mut cmodel, mut cworld) = (null_mut(), null_mut());
    // SAFETY: valid C string and out-pointers; the handles are freed at the end.
    unsafe {
        check(nape_model_load_file(cpath.as_ptr(), &mut cmodel), "load")?;
        check(nape_world_new(cmodel, null(), &mut cworld), "world")?;
        nape_model_free(cmodel);
    }
    let mut skin = vec![0.0; 3 * counts.skin_vertices];
    let mut poses = vec![0.0; 7 * counts.bodies];
    let mut rust_skin = Vec::new();
    let mut rust_poses = Vec::with_capacity(counts.bodies);

    let (mut step_abi, mut step_rust) = (Vec::new(), Vec::new());
    let (mut add_abi, mut add_rust, mut overhead) = (Vec::new(), Vec::new(), Vec::new());
    let mut touched = 0.0;
    for i in 0..steps {
        // Alternate which side goes first, so that neither always follows the other.
        for side in [i % 2, 1 - i % 2] {
            if side == 0 {
                let t = Instant::now();
                let mut report = NapeStepReport::default();
                // SAFETY: live world, buffers of the sizes passed, out-pointers valid.
                unsafe {
                    check(nape_world_step(cworld, dt, &mut report), "step")?;
                    check(
                        nape_world_skin_positions(
                            cworld,
                            skin.as_mut_ptr(),
                            skin.len(),
                            null_mut(),
                        ),
                        "skin",
                    )?;
                    for f in 0..counts.fe_bodies {
                        let (mut p, mut n) = (null(), 0);
                        check(nape_world_fe_nodes_borrow(cworld, f, &mut p, &mut n), "fe")?;
                        touched += *p;
                    }
                    check(
                        nape_world_body_poses(cworld, poses.as_mut_ptr(), poses.len(), null_mut()),
                        "poses",
                    )?;
                }
                let total = t.elapsed().as_secs_f64();
                step_abi.push(report.step_seconds);
                add_abi.push(total - report.step_seconds);
            } else {
                let t = Instant::now();
                rust.step(dt).map_err(|e| e.to_string())?;
                let stepped = t.elapsed().as_secs_f64();
                rust.skin_positions(&mut rust_skin);
                for f in 0..counts.fe_bodies {
                    touched += rust.fe_nodes(f)[0].x;
                }
                rust_poses.clear();
                rust_poses.extend((0..counts.bodies).map(|b| rust.body_pose(b)));
                let total = t.elapsed().as_secs_f64();
                step_rust.push(stepped);
                add_rust.push(total - stepped);
            }
        }
        overhead.push(add_abi[i] - add_rust[i]);
    }
    // The two worlds stepped the same way: their states agree bit for bit.
    let mut abi_digest = 0;
    // SAFETY: live world, valid out-pointer; freed once.
    unsafe {
        check(nape_state_digest(cworld, &mut abi_digest), "digest")?;
        nape_world_free(cworld);
    }
    if abi_digest != state_digest(&rust, &counts) {
        return Err("the ABI world and the Rust world diverged".into());
    }

    let sum = |v: &[f64]| v.iter().sum::<f64>();
    let step_total = sum(&step_rust) + sum(&step_abi);
    let fraction = 2.0 * sum(&overhead) / step_total;
    let (step_med, rust_med) = (
        median(&mut step_rust.clone()),
        median(&mut add_rust.clone()),
    );
    let (abi_med, over_med) = (median(&mut add_abi.clone()), median(&mut overhead.clone()));
    println!(
        "model: {path} ({} skin vertices, {} FE nodes, {} bodies); {steps} steps at dt = 1/60 s",
        counts.skin_vertices, counts.fe_nodes, counts.bodies
    );
    println!();
    println!("| per step (median) | ms |");
    println!("|---|---|");
    println!("| runtime step (`World::step`) | {:.3} |", 1e3 * step_med);
    println!(
        "| Rust readout (skin, FE node slices, poses) | {:.4} |",
        1e3 * rust_med
    );
    println!(
        "| C ABI: call wrappers + readout into caller buffers | {:.4} |",
        1e3 * abi_med
    );
    println!(
        "| C ABI overhead (ABI minus Rust) | {:.4} |",
        1e3 * over_med
    );
    println!();
    println!(
        "C ABI overhead: {:.3} % of the step time (sum over the steps; median {:.3} %)",
        100.0 * fraction,
        100.0 * over_med / step_med
    );
    if let Some(out) = json {
        let text = format!(
            "{{\"model\": {path:?}, \"steps\": {steps}, \"step_seconds_median\": {step_med:e}, \
             \"rust_readout_seconds_median\": {rust_med:e}, \"abi_added_seconds_median\": {abi_med:e}, \
             \"abi_overhead_seconds_median\": {over_med:e}, \"abi_overhead_fraction\": {fraction:e}, \
             \"checksum\": {touched:e}}}\n"
        );
        std::fs::write(&out, text).map_err(|e| format!("{out}: {e}"))?;
    }
    Ok(())
}
