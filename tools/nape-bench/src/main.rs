//! `nape-bench --out <DIR> [--model <FILE.nape>] [--reference <FILE>] ...`: the runtime
//! benchmark of issue 6 (docs/runtime.md, "Speed"). Writes `bench.json` and `bench.md` into
//! the output directory and prints the Markdown.
//!
//! Without `--model` it bakes the scene (`--scene`, flexion) from the pipeline (`--pipeline`,
//! the BodyParts3D neck) into `<OUT>/model/`. Without `--reference` the reference run is
//! computed and cached in `<OUT>/reference.bin`; a `--reference` file that does not exist yet
//! is computed and cached there. Without `--scaling-model` the phantom pipeline is baked at
//! each of `--resolutions` into `<OUT>/phantom-r<N>/` (`--resolutions ""`: no scaling).
//!
//! Exit codes: 0 the benchmark ran and wrote its outputs; 1 unusable input, a failed bake,
//! reference or run of the benchmarked model (the message names the file or the run),
//! nothing written; 2 wrong usage; 3 the outputs were written, but a model of the scaling
//! table failed to bake or step (listed in the table, left out of the fit).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use nape_bench::clock::{self, Clocks};
use nape_bench::reference::{self, ReferenceSettings};
use nape_bench::report::{Failure, Load, Machine, Memory, ModelInfo, Report, Scaling};
use nape_bench::speed::{self, Setting};
use nape_bench::{BenchError, models, scaling, write_output};
use nape_runtime::World;

/// Benchmark the nape runtime on a baked model: steps per second, skin error, load time,
/// memory, and step time over phantom resolutions.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
struct Args {
    /// Output directory (bench.json, bench.md, and the bakes and reference it makes).
    #[arg(long)]
    out: PathBuf,
    /// The baked model with its scene; default: baked from --pipeline and --scene.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Pipeline baked when --model is not given.
    #[arg(long, default_value = "pipelines/bodyparts3d-neck.toml")]
    pipeline: PathBuf,
    /// Anatomy directory for --pipeline (replaces its `[anatomy] dir`).
    #[arg(long)]
    anatomy: Option<PathBuf>,
    /// Scene baked for --pipeline and for every phantom resolution.
    #[arg(long, default_value = "pipelines/scenes/flexion.toml")]
    scene: PathBuf,
    /// Reference cache: read when it exists, else computed and written there.
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Simulated time of each run, s; default: the scene's duration.
    #[arg(long)]
    seconds: Option<f64>,
    /// Time step, s.
    #[arg(long, default_value_t = 1.0 / 60.0)]
    dt: f64,
    /// Thread counts to run (`Options::threads`).
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    threads: Vec<usize>,
    /// Newton iterations to run (0: one linearized solve).
    #[arg(long, value_delimiter = ',', default_value = "0,1,2")]
    newton: Vec<usize>,
    /// Integrators to run (the reference is backward Euler either way).
    #[arg(long, value_delimiter = ',', default_value = "backward-euler")]
    integrators: Vec<speed::BenchIntegrator>,
    /// FE models to run: 0 the full corotated FE model, N > 0 every FE piece reduced to a
    /// frame and its N lowest modes (`Options::reduced_modes`); errors are against the
    /// reference of the full model either way.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    modes: Vec<usize>,
    /// With --modes N > 0, reduce only the FE pieces of at least this many nodes (the
    /// smaller ones stay full FE; `Options::reduced_min_nodes`).
    #[arg(long, default_value_t = 0)]
    min_nodes: usize,
    /// Reference steps per dt.
    #[arg(long, default_value_t = 32)]
    reference_substeps: usize,
    /// Reference Newton iterations per step at most.
    #[arg(long, default_value_t = 20)]
    reference_newton: usize,
    /// Reference Newton tolerance, m.
    #[arg(long, default_value_t = 1e-9)]
    reference_tolerance: f64,
    /// Phantom pipeline baked at each resolution.
    #[arg(long, default_value = "pipelines/default.toml")]
    phantom_pipeline: PathBuf,
    /// Phantom resolutions of the scaling table (empty: none).
    #[arg(long, value_delimiter = ',', default_value = "1,2,3,4")]
    resolutions: Vec<String>,
    /// Models of the scaling table instead of phantom bakes (repeat the option).
    #[arg(long)]
    scaling_model: Vec<PathBuf>,
    /// FE model of the scaling table, as one value of --modes.
    #[arg(long, default_value_t = 0)]
    scaling_modes: usize,
    /// Timed steps per model of the scaling table.
    #[arg(long, default_value_t = 30)]
    scaling_steps: usize,
}

fn model_error(path: &Path) -> impl Fn(nape_format::FormatError) -> BenchError + '_ {
    move |e| BenchError::Model {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn spinner(progress: &indicatif::MultiProgress, message: String) -> indicatif::ProgressBar {
    let s = progress.add(indicatif::ProgressBar::new_spinner());
    s.set_message(message);
    s.enable_steady_tick(std::time::Duration::from_millis(200));
    s
}

fn resolutions(args: &Args) -> Result<Vec<u32>, BenchError> {
    args.resolutions
        .iter()
        .filter(|r| !r.trim().is_empty())
        .map(|r| {
            r.trim().parse().map_err(|_| {
                BenchError::Usage(format!("--resolutions: `{r}` is not a whole number"))
            })
        })
        .collect()
}

fn check_args(args: &Args) -> Result<(), BenchError> {
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !positive(args.dt) || args.seconds.is_some_and(|s| !positive(s)) {
        return Err(BenchError::Usage(
            "--dt and --seconds must be positive".into(),
        ));
    }
    if args.threads.is_empty()
        || args.threads.contains(&0)
        || args.newton.is_empty()
        || args.modes.is_empty()
    {
        return Err(BenchError::Usage(
            "--threads needs counts of at least 1, --newton and --modes at least one value".into(),
        ));
    }
    if args.reference_substeps == 0 || args.scaling_steps == 0 {
        return Err(BenchError::Usage(
            "--reference-substeps and --scaling-steps must be at least 1".into(),
        ));
    }
    Ok(())
}

fn run(args: &Args) -> Result<Report, BenchError> {
    check_args(args)?;
    let resolutions = resolutions(args)?;
    let load_start = clock::load_average();
    std::fs::create_dir_all(&args.out).map_err(|e| BenchError::Output {
        path: args.out.clone(),
        message: e.to_string(),
    })?;
    let progress = indicatif::MultiProgress::new();
    let file = match &args.model {
        Some(f) => f.clone(),
        None => {
            let s = spinner(
                &progress,
                format!(
                    "baking {} for {}",
                    args.pipeline.display(),
                    args.scene.display()
                ),
            );
            let f = models::bake(
                &args.pipeline,
                None,
                args.anatomy.as_deref(),
                &args.scene,
                &args.out.join("model"),
            )?;
            s.finish_and_clear();
            f
        }
    };
    let bytes = std::fs::read(&file).map_err(|e| BenchError::Model {
        path: file.clone(),
        message: e.to_string(),
    })?;
    let sha = reference::sha256_hex(&bytes);
    drop(bytes);
    let model = nape_format::read_file(&file).map_err(model_error(&file))?;
    let seconds = match (args.seconds, &model.scene) {
        (Some(s), _) => s,
        (None, Some(scene)) => scene.duration,
        (None, None) => {
            return Err(BenchError::Model {
                path: file.clone(),
                message: "the model has no scene: pass --seconds".into(),
            });
        }
    };
    let frames = ((seconds / args.dt).round() as usize).max(1);
    let settings = ReferenceSettings {
        dt: args.dt,
        substeps: args.reference_substeps,
        newton_iterations: args.reference_newton,
        newton_tolerance: args.reference_tolerance,
    };
    let reference_path = args
        .reference
        .clone()
        .unwrap_or_else(|| args.out.join("reference.bin"));
    let vertices = model.skin.vertices.len();
    let reference = if reference_path.exists() {
        reference::load(&reference_path, &sha, vertices, frames, &settings)?
    } else {
        // Refuse before the long run, not after it, when the cache cannot be written.
        let dir = reference_path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        if !dir.is_dir() {
            return Err(BenchError::Reference {
                path: reference_path,
                message: "does not exist and cannot be written: its directory is missing".into(),
            });
        }
        reference::compute(&model, &sha, frames, &settings, &reference_path, &progress)?
    };
    drop(model);
    let skin_motion_mm = reference.frames.first().map_or(0.0, |first| {
        reference
            .frames
            .iter()
            .flat_map(|frame| frame.iter().zip(first))
            .map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f64>().sqrt())
            .fold(0.0, f64::max)
            * 1e3
    });

    // Load time and memory: reading the file and World::new, timed from here.
    let peak_reset = clock::reset_peak_memory();
    let before_load = clock::resident_mib();
    let clocks = Clocks::start();
    let model = nape_format::read_file(&file).map_err(model_error(&file))?;
    let read_seconds = clocks.elapsed().wall;
    let world = World::new(
        &model,
        Setting {
            integrator: speed::BenchIntegrator::BackwardEuler,
            threads: 1,
            newton_iterations: 0,
            reduced_modes: 0,
            reduced_min_nodes: 0,
        }
        .options(),
    )
    .map_err(|source| BenchError::Runtime {
        what: file.display().to_string(),
        source,
    })?;
    let loaded = clocks.elapsed();
    let (kkt_entries, factor_entries) = world.system_size();
    let info = ModelInfo {
        file: file.display().to_string(),
        sha256: sha,
        scene: model.scene.as_ref().map(|s| s.name.clone()),
        bodies: model.bodies.len(),
        fe_bodies: model.fe_bodies.len(),
        elements: model.fe_bodies.iter().map(|f| f.element_kinds.len()).sum(),
        springs: model.springs.len(),
        actuators: model.actuators.len(),
        skin_vertices: vertices,
        particles: world.particle_count(),
        unknowns: world.dofs(),
        constraint_rows: world.constraint_rows(),
        kkt_entries,
        factor_entries,
    };
    drop(world);

    let settings_run: Vec<Setting> = args
        .threads
        .iter()
        .flat_map(|&threads| {
            args.newton.iter().flat_map(move |&newton_iterations| {
                args.modes.iter().flat_map(move |&reduced_modes| {
                    args.integrators.iter().map(move |&integrator| Setting {
                        integrator,
                        threads,
                        newton_iterations,
                        reduced_modes,
                        reduced_min_nodes: args.min_nodes,
                    })
                })
            })
        })
        .collect();
    let bar = progress.add(indicatif::ProgressBar::new(
        (settings_run.len() * frames) as u64,
    ));
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} steps, ETA {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut runs = Vec::new();
    for setting in settings_run {
        bar.set_message(format!(
            "timing {}, {} thread(s), Newton {}, {}",
            setting.integrator.label(),
            setting.threads,
            setting.newton_iterations,
            setting.fe_label()
        ));
        runs.push(speed::run(
            &model,
            setting,
            args.dt,
            &reference.frames,
            &bar,
        )?);
    }
    bar.finish_and_clear();
    let peak = clock::peak_resident_mib();
    drop(model);

    let scaling = scaling_table(args, &resolutions, &progress)?;
    Ok(Report {
        command: std::env::args().collect::<Vec<_>>().join(" "),
        machine: Machine {
            cores: std::thread::available_parallelism().map_or(0, |n| n.get()),
            cpu: clock::cpu_name(),
            load_start,
            load_end: clock::load_average(),
        },
        model: info,
        dt: args.dt,
        steps: frames,
        load: Load {
            read_seconds,
            world_seconds: loaded.wall - read_seconds,
            cpu_seconds: loaded.thread_cpu,
        },
        memory: Memory {
            before_load_mib: before_load,
            peak_mib: peak,
            peak_reset_before_load: peak_reset,
        },
        reference: nape_bench::report::ReferenceInfo {
            settings: reference.settings,
            source: reference.source.clone(),
            frames,
            skin_motion_mm,
        },
        runs,
        scaling,
    })
}

/// The scaling table: the given models, or the phantom baked at each resolution.
fn scaling_table(
    args: &Args,
    resolutions: &[u32],
    progress: &indicatif::MultiProgress,
) -> Result<Option<Scaling>, BenchError> {
    let mut points = Vec::new();
    let mut failures = Vec::new();
    let mut record = |label: String, point: Result<scaling::Point, BenchError>| match point {
        Ok(p) => points.push(p),
        Err(e) => {
            eprintln!("nape-bench: {label}: {e}");
            failures.push(Failure {
                label,
                message: e.to_string(),
            });
        }
    };
    if !args.scaling_model.is_empty() {
        for f in &args.scaling_model {
            let label = f.file_name().map_or(f.display().to_string(), |n| {
                n.to_string_lossy().into_owned()
            });
            let s = spinner(progress, format!("timing {label}"));
            let point = scaling::measure(
                f,
                label.clone(),
                None,
                args.dt,
                args.scaling_steps,
                args.scaling_modes,
            );
            record(label, point);
            s.finish_and_clear();
        }
    } else {
        for &r in resolutions {
            let s = spinner(
                progress,
                format!("phantom resolution {r}: nape run and bake"),
            );
            let label = format!("phantom, resolution {r}");
            let point = models::bake(
                &args.phantom_pipeline,
                Some(r),
                None,
                &args.scene,
                &args.out.join(format!("phantom-r{r}")),
            )
            .and_then(|f| {
                s.set_message(format!("phantom resolution {r}: timing"));
                scaling::measure(
                    &f,
                    label.clone(),
                    Some(r),
                    args.dt,
                    args.scaling_steps,
                    args.scaling_modes,
                )
            });
            record(label, point);
            s.finish_and_clear();
        }
    }
    if points.is_empty() && failures.is_empty() {
        return Ok(None);
    }
    let (exponent, clock) = scaling::exponent(&points, |p| p.unknowns);
    let (exponent_factor, _) = scaling::exponent(&points, |p| p.factor_entries);
    Ok(Some(Scaling {
        points,
        exponent,
        exponent_factor,
        clock: clock.to_string(),
        failures,
        reduced_modes: args.scaling_modes,
    }))
}

fn main() -> ExitCode {
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    let written = run(&args).and_then(|report| {
        let json = serde_json::to_string_pretty(&report).map_err(|e| BenchError::Output {
            path: args.out.join("bench.json"),
            message: e.to_string(),
        })?;
        let md = report.to_markdown();
        write_output(&args.out.join("bench.json"), json.as_bytes())?;
        write_output(&args.out.join("bench.md"), md.as_bytes())?;
        let complete = report
            .scaling
            .as_ref()
            .is_none_or(|s| s.failures.is_empty());
        Ok((md, complete))
    });
    match written {
        Ok((md, complete)) => {
            println!("{md}");
            eprintln!(
                "nape-bench: wrote {} and {}",
                args.out.join("bench.json").display(),
                args.out.join("bench.md").display()
            );
            if complete {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(3)
            }
        }
        Err(BenchError::Usage(m)) => {
            eprintln!("nape-bench: {m}");
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("nape-bench: {e}");
            ExitCode::from(1)
        }
    }
}
