//! `nape-study <STUDY.toml> [--anatomy <DIR> | --artifacts <OUT>] --out <DIR> [--quick]`: runs
//! a study (docs/study.md) and writes `error_vs_runtime.csv`, `stability.csv`, `pareto_<scene>.png`
//! and `summary.md` into the output directory.
//!
//! Exit codes: 0 the study ran and no stability case failed silently; 1 unusable input or a
//! failed pipeline, bake or reference run (the message names the file or scene); 2 wrong
//! usage; 3 the study ran and wrote its outputs, but a stability case went non-finite or
//! unbounded without the runtime reporting it (listed in `summary.md`).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use nape_study::config::Study;
use nape_study::stability::Verdict;
use nape_study::{StudyError, models, output, stability, sweep};

/// Measure nape's settings: error against run time, and stability on extreme cases.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
struct Args {
    /// The study file (pipelines/studies/*.toml).
    study: PathBuf,
    /// Anatomy directory, passed to `nape run` (replaces the pipeline's `[anatomy] dir`).
    #[arg(long, conflicts_with = "artifacts")]
    anatomy: Option<PathBuf>,
    /// A `nape run` output directory whose bakes to study (`<DIR>/sim/<scene>/model.nape`,
    /// `<DIR>/bake/model.nape`) instead of running the study's pipeline.
    #[arg(long)]
    artifacts: Option<PathBuf>,
    /// Output directory; without `--artifacts` the pipeline's artifacts go to
    /// `<OUT>/pipeline/`.
    #[arg(long)]
    out: PathBuf,
    /// Apply the study's `[quick]` table (fewer scenes, steps and settings).
    #[arg(long)]
    quick: bool,
}

fn machine() -> String {
    let load = std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "unknown".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{cores} cores, load average {load} when the study started")
}

/// The models of a study run from its pipeline: every scene's, and the mesh axis's
/// variants of its scene (`base` first).
struct Baked {
    scenes: Vec<models::SceneModels>,
    mesh: Vec<(String, nape_format::Model)>,
}

/// Runs the study's pipeline (through the bake, `<OUT>/pipeline.toml`) and bakes each scene
/// from its artifacts; then, for the mesh axis, each variant's pipeline
/// (`<OUT>/mesh/<variant>/pipeline.toml`) and its scene bake.
fn bake_models(
    study: &Study,
    args: &Args,
    progress: &indicatif::MultiProgress,
) -> Result<Baked, StudyError> {
    let spinner = progress.add(indicatif::ProgressBar::new_spinner());
    spinner.set_message(format!("nape run {}", study.pipeline.display()));
    spinner.enable_steady_tick(std::time::Duration::from_millis(200));
    let pipeline = models::derived_pipeline(&study.pipeline, None, &args.out)?;
    let artifacts = models::run_pipeline(
        &pipeline,
        &args.out.join("pipeline"),
        args.anatomy.as_deref(),
    )?;
    spinner.set_message("baking");
    let full = if study.pruning.contains(&false) {
        Some(models::bake_full(&pipeline, &artifacts)?)
    } else {
        None
    };
    let mut scene_models = Vec::new();
    for (name, file) in &study.scenes {
        scene_models.push(models::bake_scene(
            &pipeline,
            &artifacts,
            name,
            file,
            full.as_ref(),
        )?);
    }
    let mut mesh = Vec::new();
    if let Some(axis) = &study.mesh {
        let (scene, file) = &axis.scene;
        let base = match scene_models.iter().find(|m| &m.scene == scene) {
            Some(m) => m.pruned.clone(),
            None => models::bake_scene(&pipeline, &artifacts, scene, file, None)?.pruned,
        };
        mesh.push(("base".to_string(), base));
        for v in &axis.variants {
            let dir = args.out.join("mesh").join(&v.name);
            spinner.set_message(format!("nape run (mesh variant {})", v.name));
            let p = models::derived_pipeline(&study.pipeline, Some(v), &dir)?;
            let a = models::run_pipeline(&p, &dir.join("pipeline"), args.anatomy.as_deref())?;
            spinner.set_message(format!("baking (mesh variant {})", v.name));
            mesh.push((
                v.name.clone(),
                models::bake_scene(&p, &a, scene, file, None)?.pruned,
            ));
        }
    }
    spinner.finish_and_clear();
    Ok(Baked {
        scenes: scene_models,
        mesh,
    })
}

fn run(args: &Args) -> Result<bool, StudyError> {
    let machine = machine();
    if nape_study::peers::config::is_peers_study(&args.study) {
        if args.artifacts.is_some() {
            return Err(StudyError::Study {
                path: args.study.clone(),
                message: "a peers study runs its own pipeline: --artifacts does not apply".into(),
            });
        }
        let study = nape_study::peers::config::PeersStudy::load(&args.study, args.quick)?;
        nape_study::peers::run(&study, args.anatomy.as_deref(), &args.out, &machine)?;
        return Ok(true);
    }
    let study = Study::load(&args.study, args.quick)?;
    let progress = indicatif::MultiProgress::new();
    let Baked {
        scenes: scene_models,
        mesh,
    } = match &args.artifacts {
        Some(dir) => {
            if study.mesh.is_some() {
                eprintln!(
                    "nape-study: --artifacts: the mesh axis needs a pipeline run per variant; \
                     left out"
                );
            }
            Baked {
                scenes: models::from_artifacts(&study, dir)?,
                mesh: Vec::new(),
            }
        }
        None => bake_models(&study, args, &progress)?,
    };
    std::fs::create_dir_all(&args.out).map_err(|e| StudyError::Output {
        path: args.out.clone(),
        message: e.to_string(),
    })?;
    let mut rows = Vec::new();
    let mut references = Vec::new();
    for m in &scene_models {
        let (r, reference) =
            sweep::run_scene(&study, &m.scene, &m.pruned, m.full.as_ref(), &progress)?;
        rows.extend(r);
        references.push((m.scene.clone(), reference));
    }
    if let (Some(axis), false) = (&study.mesh, mesh.is_empty()) {
        let scene = &axis.scene.0;
        let reused = references
            .iter()
            .find(|(s, _)| s == scene)
            .and_then(|(_, r)| r.as_ref());
        rows.extend(sweep::run_mesh(&study, scene, &mesh, reused, &progress)?);
    }
    let base = &scene_models
        .first()
        .ok_or_else(|| StudyError::Study {
            path: study.path.clone(),
            message: "no scene to build the stability grid on".into(),
        })?
        .pruned;
    let outcomes = stability::run_grid(
        base,
        study.stability_duration,
        study.energy_bound,
        &progress,
    );
    let files = output::write_all(
        &args.out,
        &study,
        &rows,
        &outcomes,
        &machine,
        &base.provenance.attribution,
    )?;
    for f in files {
        eprintln!("nape-study: wrote {}", f.display());
    }
    let silent: Vec<_> = outcomes
        .iter()
        .filter(|o| o.verdict == Verdict::Silent)
        .collect();
    for o in &silent {
        eprintln!(
            "nape-study: SILENT FAILURE {} / {}: {}",
            o.case.name,
            o.integrator.name(),
            o.explanation(study.energy_bound)
        );
    }
    Ok(silent.is_empty())
}

fn main() -> ExitCode {
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    match run(&args) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(3),
        Err(e) => {
            eprintln!("nape-study: {e}");
            ExitCode::from(1)
        }
    }
}
