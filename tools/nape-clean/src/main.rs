//! `nape-clean`: weld, repair, orient, filter, fill, clip, decimate, remesh and check anatomy surface
//! meshes; write cleaned OBJ files in metres and a JSON report of every change.
//!
//! Exit codes: 0 success, 1 an input is unusable (the message names the file and the
//! problem), 2 wrong usage.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use nape_clean::profile::{ProfileFile, parse_length};
use nape_clean::{AnatomyRequest, Request, SizeCheck};
use nape_mesh::LengthUnit;
use nape_mesh::clean::{ClipRegion, DecimateTarget, HalfSpace, KeepComponents, RemeshTarget};

/// Clean anatomy surface meshes: one cleaned OBJ per input (or one merged body), in metres and
/// in the input's own frame, plus `report.json`.
///
/// Operations run in a fixed order: weld, drop degenerate and duplicate faces, repair
/// non-manifold edges and vertices, orient outward, drop inner shells, keep components,
/// fill holes, clip and cap, decimate. A profile TOML sets them; flags override it. With
/// --merge every input is cleaned on its own first (a part wholly outside the clip region is
/// left out and reported), then the parts are merged into one body.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None, after_help = EXAMPLES)]
struct Cli {
    /// Input mesh files (.obj, .stl, .ply, .off, .gltf, .glb).
    #[arg(required_unless_present = "anatomy", conflicts_with = "anatomy")]
    files: Vec<PathBuf>,
    /// Units the inputs are authored in: mm, cm, dm, m or in.
    #[arg(long, required_unless_present = "anatomy")]
    units: Option<LengthUnit>,
    /// Clean a whole anatomy directory instead (its manifest.toml, or the BodyParts3D layout):
    /// one cleaned body per role and side, plus a manifest.toml for the next stage.
    #[arg(long, value_name = "DIR")]
    anatomy: Option<PathBuf>,
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Profile TOML setting the operations (fields of the default profile; `[role.<name>]`
    /// tables override them per role with --anatomy).
    #[arg(long, value_name = "TOML")]
    profile: Option<PathBuf>,
    /// Use only this group of each input (OBJ `g`/`o`, glTF node or mesh name).
    #[arg(long, value_name = "NAME")]
    group: Option<String>,
    /// Merge all inputs into one body, written as <NAME>.obj.
    #[arg(long, value_name = "NAME")]
    merge: Option<String>,
    /// Weld tolerance, a length with units (e.g. `0.001mm`).
    #[arg(long, value_name = "LEN")]
    weld: Option<String>,
    /// Components to keep: `largest`, `all`, or an area fraction of the largest (e.g. 0.05).
    #[arg(long, value_name = "WHICH")]
    keep: Option<String>,
    /// Keep components enclosed by others.
    #[arg(long)]
    keep_inner_shells: bool,
    /// Do not repair non-manifold edges and vertices.
    #[arg(long)]
    no_repair: bool,
    /// Do not change face orientation.
    #[arg(long)]
    no_orient: bool,
    /// Fill holes with at most this many boundary edges (0 disables).
    #[arg(long, value_name = "EDGES")]
    fill_holes: Option<usize>,
    /// Clip to a box `xmin,ymin,zmin,xmax,ymax,zmax` in the input units, and cap the cut.
    #[arg(long, value_name = "BOX", conflicts_with = "clip_plane")]
    clip_box: Option<String>,
    /// Keep the side of a plane `px,py,pz,nx,ny,nz` (point in input units, normal pointing
    /// away from the kept side); repeat for several planes.
    #[arg(long, value_name = "PLANE")]
    clip_plane: Vec<String>,
    /// Decimate to at most this many triangles (per input file: in a merge, per part).
    #[arg(long, value_name = "N")]
    decimate_faces: Option<usize>,
    /// Decimate within this surface deviation, a length with units (e.g. `0.2mm`).
    #[arg(long, value_name = "LEN")]
    decimate_error: Option<String>,
    /// Remesh isotropically to this edge length, a length with units (e.g. `5mm`), keeping
    /// edges sharper than 45 degrees.
    #[arg(long, value_name = "LEN")]
    remesh: Option<String>,
    /// Accept inputs whose size is implausible for a body part in the declared units.
    #[arg(long)]
    allow_any_size: bool,
    /// Worker threads (default: all cores).
    #[arg(long, short = 'j')]
    jobs: Option<usize>,
    /// Print only errors.
    #[arg(short, long, conflicts_with = "verbose")]
    quiet: bool,
    /// Print each output's checks.
    #[arg(short, long)]
    verbose: bool,
}

const EXAMPLES: &str = "Examples:
  nape-clean FJ1595.obj --units mm --out clean/
  nape-clean FJ3199.obj FJ3200.obj ... --units mm --merge skull --out clean/
  nape-clean base.obj --units dm --group body --out clean/
  nape-clean --anatomy ../shared/anatomy --out clean/";

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Unusable settings (profile or flag values) are wrong usage: exit code 2.
    let profile = match settings(&cli) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("nape-clean: {e:#}");
            return ExitCode::from(2);
        }
    };
    match run(&cli, profile) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("nape-clean: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn settings(cli: &Cli) -> Result<ProfileFile> {
    if let Some(jobs) = cli.jobs {
        rayon::ThreadPoolBuilder::new()
            .num_threads(jobs.max(1))
            .build_global()?;
    }
    let mut profile = match &cli.profile {
        Some(path) => ProfileFile::load(path)?,
        None => ProfileFile::default(),
    };
    apply_flags(cli, &mut profile)?;
    Ok(profile)
}

fn run(cli: &Cli, profile: ProfileFile) -> Result<()> {
    let size_check = if cli.allow_any_size {
        SizeCheck::Off
    } else {
        SizeCheck::Anatomical
    };

    let count = if let Some(dir) = &cli.anatomy {
        let req = AnatomyRequest {
            anatomy_dir: dir.clone(),
            profile,
            out_dir: cli.out.clone(),
            size_check,
        };
        let bar = progress(cli, req.file_count()?);
        let outcome = nape_clean::prepare_anatomy(&req, &|| bar.inc(1))?;
        bar.finish_and_clear();
        let n = outcome.reports.len();
        nape_clean::write_anatomy(&req, &outcome)?;
        summarize(cli, &outcome.reports);
        n
    } else {
        let Some(units) = cli.units else {
            bail!("--units is required")
        };
        let req = Request {
            inputs: cli.files.clone(),
            units,
            group: cli.group.clone(),
            merge: cli.merge.clone(),
            profile: profile.base.clone(),
            out_dir: cli.out.clone(),
            size_check,
        };
        let bar = progress(cli, req.inputs.len() as u64);
        let outcome = nape_clean::prepare(&req, &|| bar.inc(1))?;
        bar.finish_and_clear();
        nape_clean::write(&req.out_dir, &req.inputs, &outcome)?;
        summarize(cli, &outcome.reports);
        outcome.reports.len()
    };
    if !cli.quiet {
        eprintln!(
            "nape-clean: wrote {count} surfaces and report.json to {}",
            cli.out.display()
        );
    }
    Ok(())
}

fn progress(cli: &Cli, n: u64) -> ProgressBar {
    if cli.quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(n);
    if let Ok(style) = ProgressStyle::with_template("cleaning {bar:30} {pos}/{len} {elapsed}") {
        bar.set_style(style);
    }
    bar
}

fn summarize(cli: &Cli, reports: &[nape_clean::OutputReport]) {
    if cli.quiet {
        return;
    }
    for r in reports {
        let ok = r.closed && r.manifold && r.oriented_outward;
        if cli.verbose || !ok {
            eprintln!(
                "{}: {} faces, {} components, closed {}, manifold {}, outward {}, {:.3e} m³, \
                 {} self-intersections",
                r.output.display(),
                r.faces_out,
                r.components,
                r.closed,
                r.manifold,
                r.oriented_outward,
                r.volume_m3,
                r.self_intersections
            );
        }
    }
}

/// Applies the command-line overrides to the profile's base settings.
fn apply_flags(cli: &Cli, profile: &mut ProfileFile) -> Result<()> {
    let scale = cli.units.map(LengthUnit::metres).unwrap_or(1.0);
    let p = &mut profile.base;
    if let Some(w) = &cli.weld {
        p.weld_tolerance_m = parse_length(w).context("--weld")?;
    }
    if let Some(k) = &cli.keep {
        p.keep_components = match k.as_str() {
            "largest" => KeepComponents::Largest,
            "all" => KeepComponents::All,
            f => KeepComponents::AboveAreaFraction(f.parse().with_context(|| {
                format!("--keep {f:?}: expected largest, all or a fraction such as 0.05")
            })?),
        };
    }
    p.drop_inner_shells &= !cli.keep_inner_shells;
    p.repair_non_manifold &= !cli.no_repair;
    p.orient &= !cli.no_orient;
    if let Some(n) = cli.fill_holes {
        p.fill_holes.max_edges = n;
    }
    if let Some(b) = &cli.clip_box {
        let v = numbers(b, 6).context("--clip-box")?;
        p.clip = Some(ClipRegion::Box {
            min_m: [v[0] * scale, v[1] * scale, v[2] * scale],
            max_m: [v[3] * scale, v[4] * scale, v[5] * scale],
        });
    }
    if !cli.clip_plane.is_empty() {
        let mut planes = Vec::new();
        for s in &cli.clip_plane {
            let v = numbers(s, 6).context("--clip-plane")?;
            planes.push(HalfSpace {
                point_m: [v[0] * scale, v[1] * scale, v[2] * scale],
                normal: [v[3], v[4], v[5]],
            });
        }
        p.clip = Some(ClipRegion::HalfSpaces(planes));
    }
    if cli.decimate_faces.is_some() || cli.decimate_error.is_some() {
        let max_error_m = match &cli.decimate_error {
            Some(e) => Some(parse_length(e).context("--decimate-error")?),
            None => None,
        };
        p.decimate = Some(DecimateTarget {
            max_faces: cli.decimate_faces,
            max_error_m,
            avoid_crossings: false,
        });
    }
    if let Some(l) = &cli.remesh {
        p.remesh = Some(RemeshTarget {
            edge_length_m: parse_length(l).context("--remesh")?,
            iterations: 10,
            feature_angle_deg: 45.0,
        });
    }
    p.validate().context("the cleaning settings")?;
    Ok(())
}

fn numbers(s: &str, n: usize) -> Result<Vec<f64>> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .with_context(|| format!("{t:?} is not a number"))
        })
        .collect::<Result<_>>()?;
    if v.len() != n || v.iter().any(|x| !x.is_finite()) {
        bail!("{s:?}: expected {n} finite comma-separated numbers");
    }
    Ok(v)
}
