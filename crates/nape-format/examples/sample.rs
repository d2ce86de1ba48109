//! Writes a tiny valid `.nape` model (three rigid bodies, one FE body with a hex, a wedge and
//! a tet, every anchor and spring kind, a skin patch, a scene) and, beside it,
//! `<path>.expected.json` with the figures the Python reader must recompute: total mass
//! (bodies, FE nodes and skin) and element volumes. Used by `tests/python/test_nape_model.py`.
//!
//! `cargo run --release -p nape-format --example sample -- <path.nape> [--empty]`
//!
//! `--empty` writes the empty model instead (every group of size zero, no scene).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use nape_format::{Model, read, sample::sample_model, write_file};

fn main() -> ExitCode {
    let Some(path) = std::env::args_os().nth(1).map(PathBuf::from) else {
        eprintln!("usage: sample <out.nape> [--empty]");
        return ExitCode::from(2);
    };
    let model = match std::env::args().nth(2).as_deref() {
        None => sample_model(),
        Some("--empty") => Model::default(),
        Some(other) => {
            eprintln!("unknown option {other}; usage: sample <out.nape> [--empty]");
            return ExitCode::from(2);
        }
    };
    let t = Instant::now();
    if let Err(e) = write_file(&model, &path) {
        eprintln!("{e}");
        return ExitCode::from(1);
    }
    let write_s = t.elapsed().as_secs_f64();
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("{}: {e}", path.display());
            return ExitCode::from(1);
        }
    };
    let t = Instant::now();
    match read(&bytes) {
        Ok(back) if back == model => {}
        Ok(_) => {
            eprintln!("read back a different model");
            return ExitCode::from(1);
        }
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(1);
        }
    }
    let read_s = t.elapsed().as_secs_f64();
    let rigid: f64 = model.bodies.iter().map(|b| b.mass).sum();
    let fe: f64 = model.fe_bodies.iter().flat_map(|f| &f.node_masses).sum();
    let skin: f64 = model.skin.vertex_masses.iter().sum();
    let expected = serde_json::json!({
        "total_mass": rigid + fe + skin,
        "rigid_mass": rigid,
        "fe_mass": fe,
        "skin_mass": skin,
        "element_volumes": model.fe_bodies.iter().map(|f| f.rest_volumes.clone()).collect::<Vec<_>>(),
        "element_kinds": model.fe_bodies.iter().map(|f| f.element_kinds.iter().map(|k| k.tag()).collect::<Vec<_>>()).collect::<Vec<_>>(),
        "bytes": bytes.len(),
    });
    let mut json_path = path.clone().into_os_string();
    json_path.push(".expected.json");
    let text = match serde_json::to_string_pretty(&expected) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(1);
        }
    };
    if let Err(e) = std::fs::write(&json_path, text + "\n") {
        eprintln!("{}: {e}", PathBuf::from(json_path).display());
        return ExitCode::from(1);
    }
    println!("{}", expected);
    eprintln!(
        "wrote {} ({} bytes) in {:.3} ms, read and validated in {:.3} ms",
        path.display(),
        bytes.len(),
        write_s * 1e3,
        read_s * 1e3
    );
    ExitCode::SUCCESS
}
