//! `nape-volume`: volume meshes for nape's finite-element muscles.
//!
//! - `nape-volume extrude <SURFACE> --offset 2.5mm [--segments 1] [--normal-angle 30]
//!   [--target-elements 91] --out scm.vtu [--report scm.json]`: ray-cast hexahedral
//!   extrusion (hexahedra from paired triangles, wedges elsewhere).
//! - `nape-volume tet <SURFACE> [--max-volume 1000mm3] [--radius-edge 2.0] --out trap.vtu
//!   [--report trap.json]`: TetGen tetrahedralization (run in a child process, so that a
//!   TetGen abort becomes an error message).
//!
//! Surfaces are nape-clean outputs (metres unless `--units` says otherwise). `--out` may be
//! given several times; `.vtu` writes VTK XML, `.msh` writes Gmsh 4.1. Every output is
//! written atomically, and only after the whole mesh was made and checked.
//!
//! Exit codes: 0 success; 1 the input could not be meshed (unreadable file, open, inverted or
//! self-intersecting surface, TetGen failure, invalid mesh) or an output could not be
//! written; 2 bad command line.
//!
//! Licence: AGPL-3.0-or-later, because it runs TetGen.

mod quantity;

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use nape_mesh::LengthUnit;
use nape_volume::quality::QualitySummary;
use nape_volume::{ExtrudeOptions, ExtrudeStats, QuadStrategy, VolumeMesh, VtuData, VtuEncoding};
use nape_volume_tool::{TetOptions, TetRunner, tetrahedralize};
use serde::Serialize;
use tetgen_sys::isolate::{self, Worker};

/// The hidden subcommand the tool re-executes itself with to run TetGen in a child.
const WORKER: &str = "__tetgen-worker";

/// Volume meshes for nape's FE muscles: hexahedral extrusion and TetGen tetrahedralization.
#[derive(Debug, Parser)]
#[command(name = "nape-volume", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Print nothing on success.
    #[arg(short, long, global = true)]
    quiet: bool,
    /// Print details (timings, extrusion statistics) on stderr.
    #[arg(short, long, global = true)]
    verbose: bool,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Extrude the surface inward into hexahedra (and wedges) by casting rays along the
    /// inverted vertex normals (Luo et al. 2013).
    Extrude(ExtrudeArgs),
    /// Fill the closed surface with tetrahedra using TetGen.
    Tet(TetArgs),
}

#[derive(Debug, Args)]
struct Common {
    /// The surface mesh (OBJ, PLY, STL, OFF, glTF), closed and outward: a nape-clean output.
    surface: PathBuf,
    /// Length unit of the surface file.
    #[arg(long, default_value = "m")]
    units: LengthUnit,
    /// Use only this group (OBJ g/o, glTF node or mesh) of the surface file.
    #[arg(long)]
    group: Option<String>,
    /// Output file: .vtu (VTK XML) or .msh (Gmsh 4.1); may be repeated.
    #[arg(long, required = true)]
    out: Vec<PathBuf>,
    /// Write the JSON report here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// VTU data encoding.
    #[arg(long, value_enum, default_value_t = Encoding::Raw)]
    encoding: Encoding,
    /// Body name (Gmsh physical group); default: the surface file's stem.
    #[arg(long)]
    body_name: Option<String>,
    /// Body id written as cell data.
    #[arg(long, default_value_t = 0)]
    body_id: i32,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Encoding {
    /// ASCII text.
    Ascii,
    /// Base64 inside each data array.
    Base64,
    /// Raw appended binary (ParaView's default; smallest).
    Raw,
}

#[derive(Debug, Args)]
struct ExtrudeArgs {
    #[command(flatten)]
    common: Common,
    /// Inward offset of the inner nodes, with a unit (paper: 2.5mm).
    #[arg(long, value_parser = quantity::parse_length)]
    offset: f64,
    /// Element layers along each ray.
    #[arg(long, default_value_t = ExtrudeOptions::default().segments)]
    segments: u32,
    /// Largest angle (degrees) between a face's vertex normals, and between them and the
    /// face normal, for the face to be extruded.
    #[arg(long, default_value_t = ExtrudeOptions::default().normal_angle_deg)]
    normal_angle: f64,
    /// Decimate the surface first so the element count lands near this number.
    #[arg(long)]
    target_elements: Option<usize>,
    /// Cap the offset at this fraction of the local thickness.
    #[arg(long, default_value_t = ExtrudeOptions::default().max_thickness_fraction)]
    thickness_fraction: f64,
    /// Every corner's scaled Jacobian must reach this; elements still below it after
    /// relaxation are dropped.
    #[arg(long, default_value_t = ExtrudeOptions::default().min_scaled_jacobian)]
    min_scaled_jacobian: f64,
    /// How triangles become hexahedron bases: pair adjacent triangles (the rest become
    /// wedges), or split each triangle into three quads (hexahedra only).
    #[arg(long, value_enum, default_value_t = Quads::Pair)]
    quads: Quads,
    /// Quad corners may deviate this many degrees from 90° for two triangles to pair.
    #[arg(long, default_value_t = ExtrudeOptions::default().quad_angle_tolerance_deg)]
    quad_angle_tolerance: f64,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Quads {
    /// Pair adjacent triangles into quads; unpaired triangles become wedges.
    Pair,
    /// Split every triangle into three quads: hexahedra only.
    Split,
}

#[derive(Debug, Args)]
struct TetArgs {
    #[command(flatten)]
    common: Common,
    /// Maximum tet volume, with a cubic unit (paper: 1000mm3).
    #[arg(long, value_parser = quantity::parse_volume, default_value = "1000mm3")]
    max_volume: f64,
    /// Maximum radius-edge ratio (paper: 2.0).
    #[arg(long, default_value_t = 2.0)]
    radius_edge: f64,
    /// Minimum dihedral angle in degrees (TetGen's quality bound).
    #[arg(long)]
    min_dihedral: Option<f64>,
    /// Let TetGen split surface triangles (default: keep the surface exactly, -Y).
    #[arg(long)]
    split_surface: bool,
    /// Give up on TetGen after this many seconds.
    #[arg(long, default_value_t = 600.0)]
    timeout: f64,
}

/// The JSON report.
#[derive(Debug, Serialize)]
struct Report<'a> {
    tool: &'static str,
    version: &'static str,
    command: &'static str,
    input: &'a Path,
    outputs: &'a [PathBuf],
    parameters: serde_json::Value,
    /// The input surface's assessment.
    surface: nape_mesh::topology::MeshQuality,
    #[serde(flatten)]
    quality: QualitySummary,
    /// Relative difference between the mesh volume and the volume enclosed by the surface
    /// (tet only: an extrusion fills a shell, not the whole volume).
    #[serde(skip_serializing_if = "Option::is_none")]
    volume_relative_error: Option<f64>,
    /// Tets whose radius-edge ratio exceeds the requested bound (tet only). With the surface
    /// kept (-Y) TetGen cannot improve tets that lean on the surface, so some may.
    #[serde(skip_serializing_if = "Option::is_none")]
    tets_over_radius_edge: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    extrusion: Option<&'a ExtrudeStats>,
    timings_s: Timings,
}

#[derive(Debug, Default, Serialize)]
struct Timings {
    read: f64,
    mesh: f64,
    quality: f64,
    write: f64,
}

fn secs(d: Duration) -> f64 {
    (d.as_secs_f64() * 1e6).round() / 1e6
}

fn main() -> ExitCode {
    if std::env::args_os().nth(1).is_some_and(|a| a == WORKER) {
        let code = isolate::worker_main_from_env();
        return ExitCode::from(u8::try_from(code).unwrap_or(2));
    }
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // --help and --version are not errors.
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let common = match &cli.command {
        Command::Extrude(a) => &a.common,
        Command::Tet(a) => &a.common,
    };
    if let Err(msg) = check_outputs(common) {
        eprintln!("nape-volume: {msg}");
        return ExitCode::from(2);
    }
    match run(&cli) {
        Ok(summary) => {
            if !cli.quiet {
                println!("{summary}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("nape-volume: {e:#}");
            ExitCode::from(1)
        }
    }
}

/// Output paths must end in .vtu or .msh (a usage error otherwise).
fn check_outputs(c: &Common) -> std::result::Result<(), String> {
    for o in &c.out {
        match o.extension().and_then(|e| e.to_str()) {
            Some("vtu" | "msh") => {}
            _ => return Err(format!("{}: output must end in .vtu or .msh", o.display())),
        }
    }
    Ok(())
}

fn run(cli: &Cli) -> Result<String> {
    let t0 = Instant::now();
    let common = match &cli.command {
        Command::Extrude(a) => &a.common,
        Command::Tet(a) => &a.common,
    };
    let read_opts = nape_meshio::ReadOptions {
        units: common.units,
        group: common.group.clone(),
    };
    let surface = nape_meshio::read_mesh(&common.surface, &read_opts)?;
    let mut timings = Timings {
        read: secs(t0.elapsed()),
        ..Timings::default()
    };
    let surface_name = |e: &dyn std::fmt::Display| format!("{}: {e}", common.surface.display());

    let t1 = Instant::now();
    let (mut mesh, parameters, stats, surface_quality, command) = match &cli.command {
        Command::Extrude(a) => {
            let opts = ExtrudeOptions {
                offset_m: a.offset,
                segments: a.segments,
                normal_angle_deg: a.normal_angle,
                max_thickness_fraction: a.thickness_fraction,
                min_scaled_jacobian: a.min_scaled_jacobian,
                quad_angle_tolerance_deg: a.quad_angle_tolerance,
                quads: match a.quads {
                    Quads::Pair => QuadStrategy::PairTriangles,
                    Quads::Split => QuadStrategy::SplitTriangles,
                },
                target_elements: a.target_elements,
                body: common.body_id,
                ..ExtrudeOptions::default()
            };
            let out = nape_volume::extrude(&surface, &opts)
                .map_err(|e| anyhow::anyhow!(surface_name(&e)))?;
            let q = nape_mesh::topology::assess(&surface);
            let params = serde_json::json!({
                "offset_m": opts.offset_m,
                "segments": opts.segments,
                "normal_angle_deg": opts.normal_angle_deg,
                "target_elements": opts.target_elements,
                "max_thickness_fraction": opts.max_thickness_fraction,
                "min_scaled_jacobian": opts.min_scaled_jacobian,
                "quad_angle_tolerance_deg": opts.quad_angle_tolerance_deg,
                "quads": opts.quads,
                "relax_iterations": opts.relax_iterations,
                "units": common.units.symbol(),
                "group": common.group,
            });
            (out.mesh, params, Some(out.stats), q, "extrude")
        }
        Command::Tet(a) => {
            if !(a.timeout > 0.0 && a.timeout.is_finite()) {
                bail!("--timeout must be a positive number of seconds");
            }
            let worker = Worker::current_exe()?
                .arg(WORKER)
                .timeout(Duration::from_secs_f64(a.timeout));
            let opts = TetOptions {
                max_volume_m3: Some(a.max_volume),
                radius_edge: Some(a.radius_edge),
                min_dihedral_deg: a.min_dihedral,
                preserve_surface: !a.split_surface,
                body: common.body_id,
                runner: TetRunner::Isolated(worker),
            };
            let out =
                tetrahedralize(&surface, &opts).map_err(|e| anyhow::anyhow!(surface_name(&e)))?;
            let params = serde_json::json!({
                "max_volume_m3": a.max_volume,
                "radius_edge": a.radius_edge,
                "min_dihedral_deg": a.min_dihedral,
                "preserve_surface": !a.split_surface,
                "tetgen_switches": out.switches,
                "tetgen_coordinate_scale": out.scale,
                "units": common.units.symbol(),
                "group": common.group,
            });
            (out.mesh, params, None, out.surface, "tet")
        }
    };
    timings.mesh = secs(t1.elapsed());
    let name = common
        .body_name
        .clone()
        .or_else(|| {
            common
                .surface
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
        })
        .unwrap_or_else(|| "body".into());
    if let Ok(b) = usize::try_from(common.body_id) {
        mesh.body_names.resize(b + 1, String::new());
        mesh.body_names[b] = name;
    }

    let t2 = Instant::now();
    let per_cell = nape_volume::mesh_quality(&mesh);
    let summary = nape_volume::summarize(&mesh, &per_cell);
    timings.quality = secs(t2.elapsed());
    // No inverted or flat element ever leaves the tool.
    if summary.inverted_elements > 0
        || summary.min_volume_m3.is_nan()
        || summary.min_volume_m3 <= 0.0
    {
        bail!(
            "{}: the mesh has {} inverted or flat elements (min scaled Jacobian {:.3}); nothing written",
            common.surface.display(),
            summary.inverted_elements,
            summary.min_scaled_jacobian
        );
    }
    let tets_over_radius_edge = match &cli.command {
        Command::Tet(a) => Some(
            per_cell
                .iter()
                .filter(|c| c.radius_edge.is_some_and(|r| r > a.radius_edge))
                .count(),
        ),
        Command::Extrude(_) => None,
    };
    let volume_relative_error = (command == "tet")
        .then(|| (summary.volume_m3 - surface_quality.volume_m3).abs() / surface_quality.volume_m3);

    let t3 = Instant::now();
    let encoding = match common.encoding {
        Encoding::Ascii => VtuEncoding::Ascii,
        Encoding::Base64 => VtuEncoding::Base64,
        Encoding::Raw => VtuEncoding::RawAppended,
    };
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    for o in &common.out {
        files.push((o.clone(), encode(&mesh, &per_cell, o, encoding)?));
    }
    timings.write = secs(t3.elapsed());
    if let Some(r) = &common.report {
        let report = Report {
            tool: "nape-volume",
            version: env!("CARGO_PKG_VERSION"),
            command,
            input: &common.surface,
            outputs: &common.out,
            parameters,
            surface: surface_quality,
            quality: summary.clone(),
            volume_relative_error,
            tets_over_radius_edge,
            extrusion: stats.as_ref(),
            timings_s: timings,
        };
        let mut json = serde_json::to_vec_pretty(&report)?;
        json.push(b'\n');
        files.push((r.clone(), json));
    }
    write_all_atomically(&files)?;

    if cli.verbose {
        if let Some(s) = &stats {
            eprintln!("nape-volume: extrusion {}", serde_json::to_string(s)?);
        }
        eprintln!(
            "nape-volume: read {:.3} s, mesh {:.3} s",
            secs(t1.duration_since(t0)),
            secs(t1.elapsed())
        );
    }
    let e = &summary.elements;
    Ok(format!(
        "{}: {} nodes, {} elements ({} hexahedra, {} wedges, {} tetrahedra), volume {:.6e} m³, min scaled Jacobian {:.3}",
        common.surface.display(),
        summary.nodes,
        e.total,
        e.hexahedron,
        e.wedge,
        e.tetra,
        summary.volume_m3,
        summary.min_scaled_jacobian
    ))
}

fn encode(
    mesh: &VolumeMesh,
    q: &[nape_volume::CellQuality],
    path: &Path,
    encoding: VtuEncoding,
) -> Result<Vec<u8>> {
    let mut buf = Vec::new();
    match path.extension().and_then(|e| e.to_str()) {
        Some("msh") => nape_volume::gmsh::write_msh(&mut buf, mesh)?,
        _ => nape_volume::write_vtu(&mut buf, mesh, &VtuData::standard(mesh, Some(q)), encoding)?,
    }
    Ok(buf)
}

/// Writes every file to a temporary file beside its target, then renames them all: a failure
/// leaves no partial file behind.
fn write_all_atomically(files: &[(PathBuf, Vec<u8>)]) -> Result<()> {
    let mut temps = Vec::new();
    for (path, bytes) in files {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let mut t = tempfile::Builder::new()
            .prefix(".nape-volume-")
            .suffix(".tmp")
            .tempfile_in(&dir)
            .with_context(|| {
                format!(
                    "{}: cannot create a file in {}",
                    path.display(),
                    dir.display()
                )
            })?;
        t.write_all(bytes)
            .with_context(|| format!("{}: write failed", path.display()))?;
        t.as_file()
            .sync_all()
            .with_context(|| format!("{}: sync failed", path.display()))?;
        temps.push((t, path));
    }
    for (t, path) in temps {
        t.persist(path)
            .with_context(|| format!("{}: cannot replace the file", path.display()))?;
    }
    Ok(())
}
