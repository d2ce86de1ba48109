//! `nape-sim <MODEL.nape> --scene <TOML> --out <DIR> [--dt <S>] [--integrator
//! newmark|backward-euler] [--vtu-every <N>]`: docs/simulation.md. Exit codes: 0 success,
//! 1 unusable input or a runtime failure (the summary names it), 2 wrong usage.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, ValueEnum};
use nape_runtime::Integrator;
use nape_sim::{SimOptions, run};

#[derive(Clone, Copy, Debug, ValueEnum)]
enum IntegratorArg {
    /// Newmark γ = 1/2, β = 1/4 (trapezoidal; the paper's).
    Newmark,
    /// Backward Euler (the runtime's default: docs/runtime.md).
    BackwardEuler,
    /// BDF2: second order, damps unresolved frequencies like backward Euler.
    Bdf2,
}

/// Runs a baked nape model through a scene and records it (MCAP for Foxglove, VTU series for
/// ParaView, summary.json, and the linear blend skinning comparison lbs.json / lbs.md).
#[derive(Parser, Debug)]
#[command(name = "nape-sim", version)]
struct Args {
    /// The baked model (.nape).
    model: PathBuf,
    /// The scene file (pipelines/scenes/*.toml); omit it to run the scene the model was baked with.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Time step, s.
    #[arg(long, default_value_t = 1.0 / 60.0)]
    dt: f64,
    /// Time integrator.
    #[arg(long, value_enum, default_value = "backward-euler")]
    integrator: IntegratorArg,
    /// Write a VTU frame every N steps (plus the first and the last); the LBS comparison is
    /// measured at the same frames.
    #[arg(long, default_value_t = 10)]
    vtu_every: usize,
    /// Write an MCAP frame every N steps (plus the first and the last).
    #[arg(long, default_value_t = 1)]
    mcap_every: usize,
    /// Simulated duration, s (default: the scene's).
    #[arg(long)]
    duration: Option<f64>,
    /// Skip the linear blend skinning comparison.
    #[arg(long)]
    no_lbs: bool,
    /// Threads for the factorization.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Inverted FE elements tolerated after a step before the run counts as failed.
    #[arg(long, default_value_t = 0)]
    max_inverted: usize,
    /// Simulate every FE piece as a rigid frame plus its N lowest vibration modes (about
    /// four times faster on the BodyParts3D neck, about a millimetre from the full FE model:
    /// docs/runtime.md, "Reduced FE pieces"); 0: the full corotated FE model.
    #[arg(long, default_value_t = 0)]
    reduced_modes: usize,
    /// With --reduced-modes, reduce only the FE pieces of at least N nodes; the smaller ones
    /// stay full FE (0: every piece).
    #[arg(long, default_value_t = 0)]
    reduced_min_nodes: usize,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let opts = SimOptions {
        model: a.model,
        scene: a.scene,
        out: a.out,
        dt: a.dt,
        integrator: match a.integrator {
            IntegratorArg::Newmark => Integrator::Trapezoidal,
            IntegratorArg::BackwardEuler => Integrator::BackwardEuler,
            IntegratorArg::Bdf2 => Integrator::Bdf2,
        },
        vtu_every: a.vtu_every,
        mcap_every: a.mcap_every,
        duration: a.duration,
        lbs: !a.no_lbs,
        threads: a.threads,
        progress: !a.quiet,
        max_inverted: a.max_inverted,
        reduced_modes: a.reduced_modes,
        reduced_min_nodes: a.reduced_min_nodes,
    };
    match run(&opts) {
        Ok(s) if s.failures.is_empty() => {
            println!(
                "nape-sim: {} steps of {} s in {:.2} s ({:.1} steps/s); min scaled Jacobian {}; max energy {:.4e} J; {} VTU frames, {} MCAP messages -> {}",
                s.steps,
                s.dt,
                s.wall_s,
                s.steps_per_s,
                s.min_scaled_jacobian
                    .map_or("-".into(), |m| format!("{m:.3}")),
                s.max_energy_j,
                s.vtu_frames,
                s.mcap_messages,
                opts.out.display()
            );
            ExitCode::SUCCESS
        }
        Ok(s) => {
            for f in &s.failures {
                eprintln!(
                    "nape-sim: {}: the simulation failed at step {} (t = {} s): {}",
                    opts.model.display(),
                    f.step,
                    f.time,
                    f.cause
                );
            }
            eprintln!(
                "nape-sim: {} steps recorded before the failure in {}",
                s.steps,
                opts.out.display()
            );
            ExitCode::from(1)
        }
        Err(e) => {
            eprintln!("nape-sim: {e}");
            ExitCode::from(1)
        }
    }
}
