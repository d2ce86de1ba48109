//! `nape-bake`: bakes a pipeline's artifacts (and a scene) into one `.nape` model file.
//!
//! ```text
//! nape-bake --pipeline pipelines/default.toml --out out/default/bake/model.nape \
//!           [--scene pipelines/scenes/flexion.toml] [--report out/default/bake/report.json] \
//!           [--artifacts out/default]
//! ```
//!
//! Exit codes: 0 written, 1 the inputs are bad or disagree (the message names the file), 2
//! usage. Nothing is written unless everything succeeded.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Parser;

/// Bake a pipeline's artifacts into a model file the runtime steps.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
struct Args {
    /// The pipeline file (its `[bake]` section holds the parameters).
    #[arg(long)]
    pipeline: PathBuf,
    /// A scene file: bake only what this scene needs (docs/scenes.md).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// The model file to write (`.nape`).
    #[arg(long)]
    out: PathBuf,
    /// Write the bake report (JSON) here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// The pipeline's output directory, with `clean/`, `fit/`, `volume/` and `bind/`.
    /// Default: the directory above `--out` when `--out` lies in a `bake/` directory.
    #[arg(long)]
    artifacts: Option<PathBuf>,
}

fn artifacts_dir(args: &Args) -> Result<PathBuf> {
    if let Some(dir) = &args.artifacts {
        return Ok(dir.clone());
    }
    let parent = args
        .out
        .parent()
        .filter(|p| p.file_name() == Some("bake".as_ref()));
    match parent.and_then(Path::parent) {
        Some(dir) => Ok(if dir.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            dir.to_path_buf()
        }),
        None => bail!(
            "{}: cannot tell where the pipeline's artifacts are; pass --artifacts <DIR> (the \
             directory with clean/, fit/, volume/ and bind/) or write to <DIR>/bake/<FILE>",
            args.out.display()
        ),
    }
}

fn run(args: &Args) -> Result<()> {
    let start = std::time::Instant::now();
    let baked = nape_bake::bake(&nape_bake::BakeInputs {
        pipeline: args.pipeline.clone(),
        artifacts: artifacts_dir(args)?,
        scene: args.scene.clone(),
    })?;
    let bytes = nape_format::write(&baked.model)?;
    let sha = sha_of(&bytes);
    let report = args
        .report
        .as_ref()
        .map(|_| -> Result<Vec<u8>> {
            let mut value = serde_json::to_value(&baked.report)?;
            value["output"] = serde_json::json!({
                "file": args.out,
                "bytes": bytes.len(),
                "sha256": sha,
            });
            value["seconds"]["total"] = serde_json::json!(start.elapsed().as_secs_f64());
            let mut out = serde_json::to_vec_pretty(&value)?;
            out.push(b'\n');
            Ok(out)
        })
        .transpose()?;
    write_atomically(&args.out, &bytes)?;
    if let (Some(path), Some(report)) = (&args.report, report) {
        write_atomically(path, &report)?;
    }
    let c = &baked.report.model;
    eprintln!(
        "nape-bake: {} ({} bytes): {} bodies ({} dynamic), {} joints, {} actuators, {} FE bodies \
         ({} nodes, {} elements), {} springs, {} skin vertices ({} simulated), {} DOFs{}",
        args.out.display(),
        bytes.len(),
        c.bodies,
        c.dynamic_bodies,
        c.joints,
        c.actuators,
        c.fe_bodies,
        c.fe_nodes,
        c.fe_elements,
        c.springs.values().sum::<usize>(),
        c.skin_vertices,
        c.simulated_skin_vertices,
        c.dofs,
        baked
            .report
            .scene
            .as_ref()
            .map(|s| format!(", scene {s}"))
            .unwrap_or_default(),
    );
    Ok(())
}

fn sha_of(bytes: &[u8]) -> String {
    nape_bake::artifacts::sha256_hex(bytes)
}

fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create the directory", dir.display()))?;
    }
    nape_meshio::write_file_atomically(path, bytes)
        .with_context(|| format!("{}: cannot write", path.display()))
}

fn main() -> ExitCode {
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("nape-bake: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
