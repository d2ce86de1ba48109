//! `nape-report --artifacts <OUT> --out <OUT>/report [--scene <NAME>]... [--view-width <PX>]
//! [--study <DIR>]`: writes the report of a pipeline run (docs/report.md). Exit codes: 0
//! written (also when simulations failed: the report shows them), 1 an input could not be
//! read or drawn (the report is still written, with the problem in it; the message names
//! the file), 2 wrong usage.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

/// Writes the report of a nape pipeline run: index.html, index.md, PNGs and viewer.html.
#[derive(Parser, Debug)]
#[command(name = "nape-report", version, about)]
struct Args {
    /// The pipeline's output directory (`nape run --out`).
    #[arg(long)]
    artifacts: PathBuf,
    /// The report directory to write.
    #[arg(long)]
    out: PathBuf,
    /// A simulated scene (`<artifacts>/sim/<scene>/`), in report order; repeat.
    #[arg(long = "scene")]
    scenes: Vec<String>,
    /// Width and height of one rendered panel, pixels.
    #[arg(long, default_value_t = 320, value_parser = clap::value_parser!(u32).range(16..=4096))]
    view_width: u32,
    /// The study's output directory, when a study ran.
    #[arg(long)]
    study: Option<PathBuf>,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let report = nape_report::generate(&nape_report::ReportOptions {
        artifacts: a.artifacts,
        scenes: a.scenes,
        view_width: a.view_width,
        study: a.study,
    });
    if let Err(e) = report.write(&a.out) {
        eprintln!("nape-report: {e}");
        return ExitCode::from(1);
    }
    for (scene, failure) in &report.failed_scenes {
        eprintln!("nape-report: {scene}: the simulation failed at {failure} (shown in the report)");
    }
    println!(
        "nape-report: {} ({} images)",
        a.out.join("index.html").display(),
        report.images.len()
    );
    if report.problems.is_empty() {
        ExitCode::SUCCESS
    } else {
        for p in &report.problems {
            eprintln!("nape-report: {p}");
        }
        ExitCode::from(1)
    }
}
