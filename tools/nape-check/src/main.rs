//! `nape-check`: checks a baked nape model (`.nape`) and names every violated invariant.
//!
//! Exit codes (a contract CI relies on): 0 every invariant holds, 1 violations (each named in
//! the output), 2 the file is unreadable (missing, truncated, not a safetensors/nape file,
//! bad header) or the command line is wrong.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Parser;
use nape_check::{CheckError, CheckOptions, CheckReport, check_decoded};

/// Check a baked nape model: structure, digest, finite values, index ranges, positive
/// masses, inertias and element volumes, spring and actuator parameters, anchors inside
/// their elements, skin bindings and connecting springs, joint pivots and constraint anchors
/// on their bodies' surfaces. Prints a summary (or with --json the JSON report) naming every
/// violation.
///
/// Exit codes: 0 every invariant holds, 1 violations, 2 unreadable file or wrong usage.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None, after_help = EXAMPLES)]
struct Cli {
    /// The baked model (.nape).
    file: PathBuf,
    /// Print the JSON report on stdout instead of the summary.
    #[arg(long)]
    json: bool,
    /// Also write the JSON report to this file (atomically).
    #[arg(long, value_name = "FILE.json")]
    report: Option<PathBuf>,
    /// How far a joint pivot may lie outside each of its bodies' surfaces (a length with
    /// units).
    #[arg(long, value_name = "LEN", default_value = "5mm", value_parser = length)]
    pivot_tolerance: f64,
    /// How far from the pivot, along the joint's lateral line, a bilateral joint's two
    /// articulations may be (0mm: no bilateral joints; every pivot on both surfaces).
    #[arg(long, value_name = "LEN", default_value = "80mm", value_parser = length_or_zero)]
    bilateral_reach: f64,
    /// How far a soft constraint's bone end may be from the bone's surface.
    #[arg(long, value_name = "LEN", default_value = "1mm", value_parser = length)]
    anchor_tolerance: f64,
    /// Violations listed per invariant (all are counted).
    #[arg(long, value_name = "N", default_value_t = 100)]
    max_listed: usize,
    /// Print the read and check times on stderr.
    #[arg(long)]
    timing: bool,
}

const EXAMPLES: &str = "Examples:
  nape-check out/default/bake/model.nape
  nape-check model.nape --json > report.json
  nape-check model.nape --report check.json --pivot-tolerance 3mm --anchor-tolerance 0.5mm";

fn length(s: &str) -> Result<f64, String> {
    nape_mesh::quantity::parse_length(s)
}

fn length_or_zero(s: &str) -> Result<f64, String> {
    nape_mesh::quantity::parse_length_or_zero(s)
}

/// Writes `text` to `path` through a temporary file in the same directory.
fn write_atomically(path: &Path, text: &str) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".nape-check-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .with_context(|| format!("{}: cannot create a temporary file", path.display()))?;
    tmp.write_all(text.as_bytes())
        .and_then(|()| tmp.as_file().sync_all())
        .with_context(|| format!("{}: cannot write", path.display()))?;
    tmp.persist(path)
        .map_err(|e| e.error)
        .with_context(|| format!("{}: cannot write", path.display()))?;
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let options = CheckOptions {
        pivot_tolerance_m: cli.pivot_tolerance,
        bilateral_reach_m: cli.bilateral_reach,
        anchor_tolerance_m: cli.anchor_tolerance,
        max_listed: cli.max_listed,
        ..CheckOptions::default()
    };
    let name = cli.file.display().to_string();

    let t = Instant::now();
    let outcome = std::fs::read(&cli.file)
        .map_err(|source| CheckError::Io {
            path: name.clone(),
            source,
        })
        .and_then(|bytes| {
            let read_s = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let decoded =
                nape_format::read_unchecked(&bytes).map_err(|source| CheckError::Format {
                    path: name.clone(),
                    source,
                })?;
            let decode_s = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let report = check_decoded(&decoded.0, &decoded.2, &options);
            if cli.timing {
                eprintln!(
                    "nape-check: {name}: {} bytes read in {:.1} ms, decoded (with the digest) in {:.1} ms, checked in {:.1} ms",
                    bytes.len(),
                    read_s * 1e3,
                    decode_s * 1e3,
                    t.elapsed().as_secs_f64() * 1e3
                );
            }
            Ok(report)
        });
    let (report, code) = match outcome {
        Ok(mut report) => {
            report.file = Some(name.clone());
            let code = if report.ok { 0 } else { 1 };
            (report, code)
        }
        Err(e) => {
            eprintln!("nape-check: {e}");
            (
                CheckReport::unreadable(Some(name.clone()), e.to_string(), &options),
                2,
            )
        }
    };

    let json = report.to_json();
    if let Some(path) = &cli.report
        && let Err(e) = write_atomically(path, &(json.clone() + "\n"))
    {
        eprintln!("nape-check: {e:#}");
        return ExitCode::from(2);
    }
    // Unreadable: the message is on stderr already; --json still prints the report.
    let text = match (cli.json, report.readable) {
        (true, _) => json + "\n",
        (false, true) => report.human(),
        (false, false) => String::new(),
    };
    let mut out = std::io::stdout().lock();
    // A closed stdout (`| head`) must not turn into a panic; the exit code still tells.
    let _ = out.write_all(text.as_bytes()).and_then(|()| out.flush());
    ExitCode::from(code)
}
