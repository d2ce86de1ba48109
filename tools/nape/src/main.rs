//! `nape`: runs nape pipelines. `nape run <PIPELINE.toml> --out <DIR>` executes each stage's
//! tool, skipping stages whose tool, parameters and inputs are unchanged since their last
//! successful run.
//!
//! Exit codes: 0 every stage finished and every simulation completed; 1 a stage failed (the
//! pipeline stopped there, earlier outputs intact) or the pipeline file is unusable; 2 wrong
//! usage; 3 the pipeline finished, report included, but the runtime failed at least one
//! scene's simulation (the report and the last line say which and why).

mod pipeline;
mod runner;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// nape: physics-based neck models from anatomy meshes.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a pipeline: every stage whose tool, parameters or inputs changed.
    Run {
        /// The pipeline file (e.g. pipelines/default.toml).
        pipeline: PathBuf,
        /// Output directory; each stage writes into its own folder below it.
        #[arg(long)]
        out: PathBuf,
        /// Anatomy directory, replacing the pipeline's `[anatomy] dir`.
        #[arg(long)]
        anatomy: Option<PathBuf>,
        /// Show the plan and why each stage would run, without running anything.
        #[arg(long)]
        dry_run: bool,
        /// Rerun this stage and every later one even when up to date.
        #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(pipeline::STAGES))]
        from: Option<String>,
        /// Print only errors.
        #[arg(short, long)]
        quiet: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            pipeline,
            out,
            anatomy,
            dry_run,
            from,
            quiet,
        } => {
            let opts = runner::RunOptions {
                dry_run,
                from,
                quiet,
            };
            match runner::run(&pipeline, anatomy.as_deref(), &out, &opts) {
                Ok(outcome) if outcome.failed_simulations.is_empty() => ExitCode::SUCCESS,
                Ok(outcome) => {
                    for f in &outcome.failed_simulations {
                        eprintln!("nape: simulation failed: {f}");
                    }
                    ExitCode::from(3)
                }
                Err(e) => {
                    eprintln!("nape: {e:#}");
                    ExitCode::from(1)
                }
            }
        }
    }
}
