//! `nape-phantom`: writes nape's procedural default neck anatomy (see the `nape-phantom`
//! crate) as one OBJ file per part, in metres, plus `manifest.toml` (the role manifest every
//! later stage reads) and `phantom.json` (options, anatomical variation, landmarks, per-part
//! triangle counts, attachments and injected dirt).
//!
//! The whole phantom is generated in memory first; then every file is written atomically,
//! the manifest last, so that a directory with a manifest always holds a complete phantom.
//!
//! Exit codes: 0 success, 1 an output could not be written, 2 wrong usage (including a
//! resolution out of range).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Parser;
use nape_meshio::{write_file_atomically, write_obj_with_header};
use nape_phantom::{MAX_RESOLUTION, Phantom, PhantomOptions, generate};
use serde_json::json;

/// Write the procedural default neck anatomy: one OBJ per part (metres) and manifest.toml.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None, after_help = EXAMPLES)]
struct Cli {
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Mesh density, 1 (coarse) to 16; triangle counts grow about linearly with it.
    #[arg(long, default_value_t = 2, value_name = "N",
          value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_RESOLUTION)))]
    resolution: u32,
    /// Seed of the anatomical variation (0 is the canonical phantom) and of the dirt.
    #[arg(long, default_value_t = 0, value_name = "S")]
    seed: u64,
    /// Inject the dirt of real data (seam duplicates, fragments, flipped inner shells,
    /// non-manifold fins, duplicate and degenerate faces) so that nape-clean has work to do.
    #[arg(long)]
    dirty: bool,
    /// Print nothing on success.
    #[arg(short, long)]
    quiet: bool,
}

const EXAMPLES: &str = "Examples:
  nape-phantom --out phantom
  nape-phantom --out phantom-dirty --dirty
  nape-phantom --out fine --resolution 4 --seed 7";

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("nape-phantom: error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run(cli: &Cli) -> Result<()> {
    let options = PhantomOptions {
        resolution: cli.resolution,
        seed: cli.seed,
        dirty: cli.dirty,
    };
    let t = Instant::now();
    let phantom = generate(&options).context("generating the phantom")?;
    let seconds = t.elapsed().as_secs_f64();
    std::fs::create_dir_all(&cli.out)
        .with_context(|| format!("{}: cannot create the output directory", cli.out.display()))?;
    write(&phantom, &cli.out, seconds)?;
    if !cli.quiet {
        let triangles: usize = phantom.parts.iter().map(|p| p.mesh.face_count()).sum();
        eprintln!(
            "nape-phantom: {} parts, {triangles} triangles (resolution {}, seed {}{}) in {seconds:.1} s -> {}",
            phantom.parts.len(),
            options.resolution,
            options.seed,
            if options.dirty { ", dirty" } else { "" },
            cli.out.display()
        );
    }
    Ok(())
}

/// Writes the parts, `phantom.json` and, last, `manifest.toml`.
fn write(phantom: &Phantom, out: &Path, seconds: f64) -> Result<()> {
    let manifest = phantom.manifest();
    let header = [format!(
        "nape-phantom {}: {}",
        env!("CARGO_PKG_VERSION"),
        manifest.anatomy.source
    )];
    for part in &phantom.parts {
        let path = out.join(format!("{}.obj", part.stem));
        let comments = [
            header[0].clone(),
            format!("{} ({}, {})", part.name, part.role, part.side.name()),
        ];
        write_obj_with_header(&path, &part.mesh, &comments)?;
    }
    let info = describe(phantom, seconds);
    let text = serde_json::to_string_pretty(&info).context("serializing phantom.json")?;
    write_file_atomically(&out.join("phantom.json"), format!("{text}\n").as_bytes())?;
    write_file_atomically(&out.join("manifest.toml"), manifest.to_toml().as_bytes())?;
    Ok(())
}

fn point(p: &nape_mesh::Point) -> [f64; 3] {
    [p.x, p.y, p.z]
}

/// The content of `phantom.json`.
fn describe(ph: &Phantom, seconds: f64) -> serde_json::Value {
    let v = &ph.variation;
    let l = &ph.landmarks;
    let parts: Vec<_> = ph
        .parts
        .iter()
        .map(|p| {
            let d = &p.dirt;
            json!({
                "file": format!("{}.obj", p.stem),
                "role": p.role.name(),
                "side": p.side.name(),
                "name": p.name,
                "triangles": p.mesh.face_count(),
                "vertices": p.mesh.positions.len(),
                "attachments": p.attachments,
                "dirt": {
                    "seam_vertices": d.seam_vertices,
                    "stray_fragments": d.stray_fragments,
                    "inner_shells": d.inner_shells,
                    "fins": d.fins,
                    "duplicate_faces": d.duplicate_faces,
                    "degenerate_faces": d.degenerate_faces,
                },
            })
        })
        .collect();
    json!({
        "generator": format!("nape-phantom {}", env!("CARGO_PKG_VERSION")),
        "units": "m",
        "axes": nape_phantom::AXES,
        "resolution": ph.options.resolution,
        "seed": ph.options.seed,
        "dirty": ph.options.dirty,
        "generation_seconds": seconds,
        "variation": {
            "scale": v.scale,
            "neck_length": v.neck_length,
            "lordosis": v.lordosis,
            "neck_girth": v.neck_girth,
            "head": v.head,
            "shoulders": v.shoulders,
            "larynx": v.larynx,
        },
        "landmarks": {
            "c1_top_z": l.c1_top_z,
            "c7_bottom_z": l.c7_bottom_z,
            "mid_neck_z": l.mid_neck_z,
            "bust_bottom_z": l.bust_bottom_z,
            "vertebra_centres": {
                "labels": ["C1", "C2", "C3", "C4", "C5", "C6", "C7", "T1", "T2", "T3"],
                "points": l.vertebra_centres.iter().map(point).collect::<Vec<_>>(),
            },
            "condyles": point(&l.condyles),
            "mastoid_tip_left": point(&l.mastoid_tip_left),
            "jugular_notch": point(&l.jugular_notch),
            "laryngeal_prominence": point(&l.laryngeal_prominence),
        },
        "parts": parts,
    })
}
