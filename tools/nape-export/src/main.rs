//! `nape-export <TRAJECTORY.mcap> --model <MODEL.nape> --out <FILE.glb|FILE.usda|FILE.usdc>
//! [--fps <N>] [--layers skin,bones,muscles,springs] [--report <JSON>]` (docs/export.md).
//! Exit codes: 0 success, 1 unusable input (the message names the file and the problem),
//! 2 wrong usage.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use nape_export::{ExportOptions, Layer, export, usd};

/// Takes a nape-sim trajectory and the baked model it stepped into glTF 2.0 binary (bones as
/// animated nodes, skins and muscles as morph targets) or USD (time-sampled points and bone
/// transforms, written by the nape Python package through usd-core).
#[derive(Parser, Debug)]
#[command(name = "nape-export", version)]
struct Args {
    /// The trajectory nape-sim wrote (trajectory.mcap).
    trajectory: PathBuf,
    /// The baked model the trajectory was simulated with (.nape).
    #[arg(long)]
    model: PathBuf,
    /// The output: .glb, .usda or .usdc.
    #[arg(long)]
    out: PathBuf,
    /// Output frames per second (default: the recording's rate, at most 30).
    #[arg(long)]
    fps: Option<f64>,
    /// Comma-separated layers: skin (with the LBS skin), bones, muscles, springs.
    #[arg(long, default_value = "skin,bones")]
    layers: String,
    /// Also write the size report as JSON here.
    #[arg(long)]
    report: Option<PathBuf>,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let layers = match Layer::parse_list(&a.layers) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("nape-export: {e}");
            return ExitCode::from(e.exit_code());
        }
    };
    let opts = ExportOptions {
        trajectory: a.trajectory,
        model: a.model,
        out: a.out,
        fps: a.fps,
        layers,
        python: usd::python(),
    };
    let report = match export(&opts) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("nape-export: {e}");
            return ExitCode::from(e.exit_code());
        }
    };
    let parts: Vec<String> = report
        .bytes
        .iter()
        .map(|(k, v)| format!("{k} {:.2} MB", *v as f64 / 1e6))
        .collect();
    let verts: Vec<String> = report
        .vertices
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    println!(
        "nape-export: {} frames at {} fps ({} s) of {} -> {} ({:.2} MB{}{}); vertices: {}; {:.2} s",
        report.frames,
        report.fps,
        report.duration_s,
        report.scene,
        report.out,
        report.file_bytes as f64 / 1e6,
        if parts.is_empty() { "" } else { ": " },
        parts.join(", "),
        verts.join(", "),
        report.seconds
    );
    if let Some(path) = &a.report {
        let json = match serde_json::to_vec_pretty(&report) {
            Ok(j) => j,
            Err(e) => {
                eprintln!("nape-export: encoding the report: {e}");
                return ExitCode::from(1);
            }
        };
        if let Err(e) = nape_record::atomic::write_atomic(path, &json) {
            eprintln!("nape-export: {e}");
            return ExitCode::from(1);
        }
    }
    ExitCode::SUCCESS
}
