//! The work behind the `nape-clean` tool: read anatomy surfaces in their declared units,
//! clean each one with a [`CleanProfile`], optionally merge them into one body, assess the
//! result, and write cleaned OBJ files plus a JSON report — all or nothing.

pub mod profile;

use std::path::{Path, PathBuf};

use nape_manifest::{Anatomy, Manifest, ManifestError, MeshEntry, RoleKind};
use nape_mesh::clean::{CleanError, CleanProfile, OperationReport, clean};
use nape_mesh::topology::{MeshQuality, assess};
use nape_mesh::{LengthUnit, SurfaceMesh};
use nape_meshio::{MeshError, ReadOptions, read_mesh};
use rayon::prelude::*;
use serde::Serialize;

/// The smallest and largest extent (bounding-box diagonal, metres) accepted as a body part
/// before the size check calls the declared units implausible.
pub const PLAUSIBLE_EXTENT_M: (f64, f64) = (1e-3, 3.0);

/// What to clean and how.
#[derive(Clone, Debug)]
pub struct Request {
    /// Input mesh files.
    pub inputs: Vec<PathBuf>,
    /// Units every input is authored in.
    pub units: LengthUnit,
    /// Only this group of each input is used (OBJ group, glTF mesh or node).
    pub group: Option<String>,
    /// Merge all cleaned inputs into one body written as `<merge>.obj`.
    pub merge: Option<String>,
    /// The cleaning operations and their parameters.
    pub profile: CleanProfile,
    /// Output directory.
    pub out_dir: PathBuf,
    /// Whether to reject inputs whose size is implausible for a body part in the declared
    /// units (the usual sign of a wrong `--units`).
    pub size_check: SizeCheck,
}

/// Whether to check that an input's size is plausible for a body part.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SizeCheck {
    /// Reject extents outside [`PLAUSIBLE_EXTENT_M`].
    Anatomical,
    /// Accept any size (for non-anatomical test geometry).
    Off,
}

/// One entry of `report.json`: what went in, what came out, and what each operation did.
#[derive(Clone, Debug, Serialize)]
pub struct OutputReport {
    /// The input file (a single input), or every input of a merge, as given.
    pub input: InputField,
    /// The written OBJ file.
    pub output: PathBuf,
    /// Units the inputs were read in.
    pub units: LengthUnit,
    /// Faces read (summed over merged inputs).
    pub faces_in: usize,
    /// Faces written.
    pub faces_out: usize,
    /// Vertices read (summed over merged inputs).
    pub vertices_in: usize,
    /// Vertices written.
    pub vertices_out: usize,
    /// No boundary edges.
    pub closed: bool,
    /// No non-manifold edges or vertices.
    pub manifold: bool,
    /// Consistently oriented with every component's signed volume positive.
    pub oriented_outward: bool,
    /// Face-connected components in the output.
    pub components: usize,
    /// Enclosed volume in m³.
    pub volume_m3: f64,
    /// Pairs of non-adjacent triangles that intersect.
    pub self_intersections: usize,
    /// Everything [`assess`] measured on the output.
    pub quality: MeshQuality,
    /// What each operation did, in order, with counts.
    pub changes: Vec<Change>,
}

/// The `input` field: a path for one input, a list for a merge.
#[derive(Clone, Debug, Serialize)]
#[serde(untagged)]
pub enum InputField {
    /// A single input.
    One(PathBuf),
    /// The inputs of a merge.
    Many(Vec<PathBuf>),
}

/// One operation applied to one input (or to the merged body).
#[derive(Clone, Debug, Serialize)]
pub struct Change {
    /// The input it was applied to, or `None` for operations on the merged body.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub input: Option<PathBuf>,
    /// The operation and its counts.
    #[serde(flatten)]
    pub report: ChangeReport,
}

/// What one operation did: a cleaning operation, or the merge of several inputs.
#[derive(Clone, Debug, Serialize)]
#[serde(untagged)]
pub enum ChangeReport {
    /// A cleaning operation (serialises with its `operation` tag).
    Clean(OperationReport),
    /// The merge of cleaned inputs into one body.
    Merge(MergeReport),
}

/// What the merge did.
#[derive(Clone, Debug, Serialize)]
pub struct MergeReport {
    /// Always `merge`.
    pub operation: &'static str,
    /// How many inputs were merged.
    pub inputs_merged: usize,
    /// Inputs left out because the clip region does not overlap them (a body's part that
    /// lies wholly outside the region, e.g. the ascending trapezius below the neck).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub inputs_clipped_away: Vec<PathBuf>,
    /// Faces in the merged body.
    pub faces: usize,
}

/// Why cleaning could not produce its outputs. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum CleanToolError {
    /// An input could not be read or is unusable.
    #[error(transparent)]
    Read(#[from] MeshError),
    /// An input's size makes its declared units implausible.
    #[error(
        "{}: extent {extent:.4} m when read in {units}; that is not a plausible body part \
         (expected {:.0e} to {:.0} m): check --units{}",
        path.display(), PLAUSIBLE_EXTENT_M.0, PLAUSIBLE_EXTENT_M.1, suggestion(*extent, *units)
    )]
    ImplausibleSize {
        /// The file.
        path: PathBuf,
        /// Its bounding-box diagonal in metres, as read.
        extent: f64,
        /// The declared units.
        units: LengthUnit,
    },
    /// Cleaning removed everything or hit an impossible case.
    #[error("{}: {message}", path.display())]
    Clean {
        /// The file (or merged body).
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The anatomy directory or its manifest is unusable.
    #[error(transparent)]
    Manifest(#[from] ManifestError),
    /// The files of one body disagree on units or group.
    #[error(
        "{}: body {body} mixes units or groups across its files; split it or make them agree",
        manifest
    )]
    MixedBody {
        /// Where the manifest came from.
        manifest: String,
        /// The body id.
        body: String,
    },
    /// Two inputs would be written to the same output file.
    #[error("{} and {} would both be written to {}: rename one or use --merge", a.display(), b.display(), out.display())]
    OutputClash {
        /// First input.
        a: PathBuf,
        /// Second input.
        b: PathBuf,
        /// The shared output path.
        out: PathBuf,
    },
    /// An output could not be written.
    #[error(transparent)]
    Write(MeshError),
    /// The report could not be written.
    #[error("{}: {source}", path.display())]
    Report {
        /// The report file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
}

fn suggestion(extent: f64, units: LengthUnit) -> String {
    let raw = extent / units.metres();
    let plausible: Vec<&str> = LengthUnit::ALL
        .iter()
        .filter(|u| **u != units)
        .filter(|u| (0.01..=2.5).contains(&(raw * u.metres())))
        .map(|u| u.symbol())
        .collect();
    if plausible.is_empty() {
        String::new()
    } else {
        format!(" (plausible: {})", plausible.join(" or "))
    }
}

/// Reads and cleans one input; returns the cleaned mesh, the counts read and the changes.
fn clean_one(
    path: &Path,
    req: &Request,
) -> Result<(SurfaceMesh, usize, usize, Vec<OperationReport>), CleanToolError> {
    let opts = ReadOptions {
        units: req.units,
        group: req.group.clone(),
    };
    let mesh = read_mesh(path, &opts)?;
    if req.size_check == SizeCheck::Anatomical {
        let extent = mesh
            .bounds()
            .map(|(lo, hi)| (hi - lo).norm())
            .unwrap_or(0.0);
        if !(PLAUSIBLE_EXTENT_M.0..=PLAUSIBLE_EXTENT_M.1).contains(&extent) {
            return Err(CleanToolError::ImplausibleSize {
                path: path.to_path_buf(),
                extent,
                units: req.units,
            });
        }
    }
    let (faces_in, vertices_in) = (mesh.face_count(), mesh.vertex_count());
    match clean(&mesh, &req.profile) {
        Ok((cleaned, ops)) => Ok((cleaned, faces_in, vertices_in, ops)),
        // In a merge, a part wholly outside the clip region is left out of the body (the
        // merge reports it); the body fails only if every part is.
        Err(CleanError::NothingLeft {
            operation: "clip", ..
        }) if req.merge.is_some() => Ok((SurfaceMesh::new(), faces_in, vertices_in, Vec::new())),
        Err(e) => Err(CleanToolError::Clean {
            path: path.to_path_buf(),
            message: e.to_string(),
        }),
    }
}

/// The output path for an input: `<out>/<stem>.obj`.
pub fn output_path(out_dir: &Path, input: &Path) -> PathBuf {
    let stem = input
        .file_stem()
        .map(|s| s.to_os_string())
        .unwrap_or_else(|| "mesh".into());
    out_dir.join(stem).with_extension("obj")
}

/// The cleaned meshes and their report entries, before anything is written.
pub struct Outcome {
    /// `(output path, mesh)` per output.
    pub meshes: Vec<(PathBuf, SurfaceMesh)>,
    /// One report entry per output, in the same order.
    pub reports: Vec<OutputReport>,
}

/// Reads, cleans (in parallel), merges and assesses; writes nothing. `progress` is called
/// once per finished input.
pub fn prepare(req: &Request, progress: &(dyn Fn() + Sync)) -> Result<Outcome, CleanToolError> {
    let results: Vec<_> = req
        .inputs
        .par_iter()
        .map(|p| {
            let r = clean_one(p, req);
            progress();
            r
        })
        .collect();
    let mut cleaned = Vec::with_capacity(results.len());
    for r in results {
        cleaned.push(r?);
    }

    let mut outcome = Outcome {
        meshes: Vec::new(),
        reports: Vec::new(),
    };
    match &req.merge {
        Some(name) => {
            let mut body = SurfaceMesh::new();
            let mut changes = Vec::new();
            let (mut faces_in, mut vertices_in) = (0, 0);
            let mut clipped_away = Vec::new();
            for (path, (mesh, f, v, ops)) in req.inputs.iter().zip(&cleaned) {
                faces_in += f;
                vertices_in += v;
                if mesh.faces.is_empty() {
                    clipped_away.push(path.clone());
                    continue;
                }
                let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
                let mut part = mesh.clone();
                if let Some(stem) = stem {
                    part.groups = vec![stem; 1];
                    part.face_groups.iter_mut().for_each(|g| *g = 0);
                }
                body.append(&part);
                changes.extend(ops.iter().map(|op| Change {
                    input: Some(path.clone()),
                    report: ChangeReport::Clean(op.clone()),
                }));
            }
            if body.faces.is_empty() {
                return Err(CleanToolError::Clean {
                    path: req.inputs.first().cloned().unwrap_or_default(),
                    message: format!(
                        "no faces are left after `clip` in any of the {} inputs of `{name}`: \
                         the clip region does not overlap the body",
                        req.inputs.len()
                    ),
                });
            }
            changes.push(Change {
                input: None,
                report: ChangeReport::Merge(MergeReport {
                    operation: "merge",
                    inputs_merged: req.inputs.len() - clipped_away.len(),
                    inputs_clipped_away: clipped_away,
                    faces: body.face_count(),
                }),
            });
            let output = req.out_dir.join(format!("{name}.obj"));
            let report = report_for(
                InputField::Many(req.inputs.clone()),
                &output,
                &body,
                (faces_in, vertices_in),
                changes,
                req.units,
            );
            outcome.meshes.push((output, body));
            outcome.reports.push(report);
        }
        None => {
            let mut seen: Vec<(PathBuf, &PathBuf)> = Vec::new();
            for (path, (mesh, f, v, ops)) in req.inputs.iter().zip(cleaned) {
                let output = output_path(&req.out_dir, path);
                if let Some((_, other)) = seen.iter().find(|(o, _)| *o == output) {
                    return Err(CleanToolError::OutputClash {
                        a: (*other).clone(),
                        b: path.clone(),
                        out: output,
                    });
                }
                seen.push((output.clone(), path));
                let changes = ops
                    .into_iter()
                    .map(|op| Change {
                        input: None,
                        report: ChangeReport::Clean(op),
                    })
                    .collect();
                let report = report_for(
                    InputField::One(path.clone()),
                    &output,
                    &mesh,
                    (f, v),
                    changes,
                    req.units,
                );
                outcome.meshes.push((output, mesh));
                outcome.reports.push(report);
            }
        }
    }
    Ok(outcome)
}

fn report_for(
    input: InputField,
    output: &Path,
    mesh: &SurfaceMesh,
    (faces_in, vertices_in): (usize, usize),
    changes: Vec<Change>,
    units: LengthUnit,
) -> OutputReport {
    let quality = assess(mesh);
    OutputReport {
        input,
        output: output.to_path_buf(),
        units,
        faces_in,
        faces_out: mesh.face_count(),
        vertices_in,
        vertices_out: mesh.vertex_count(),
        closed: quality.closed,
        manifold: quality.manifold,
        oriented_outward: quality.oriented_outward,
        components: quality.components,
        volume_m3: quality.volume_m3,
        self_intersections: quality.self_intersections,
        quality,
        changes,
    }
}

/// Writes every cleaned mesh and `report.json` into `out_dir`. Each file is written
/// atomically; the report is written last. `inputs` are scanned for licence statements that
/// the outputs repeat.
pub fn write(
    out_dir: &Path,
    inputs: &[PathBuf],
    outcome: &Outcome,
) -> Result<PathBuf, CleanToolError> {
    std::fs::create_dir_all(out_dir).map_err(|source| CleanToolError::Report {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let header = attribution_header(inputs);
    for (path, mesh) in &outcome.meshes {
        nape_meshio::write_obj_with_header(path, mesh, &header).map_err(CleanToolError::Write)?;
    }
    let report_path = out_dir.join("report.json");
    let mut json =
        serde_json::to_string_pretty(&outcome.reports).map_err(|e| CleanToolError::Report {
            path: report_path.clone(),
            source: std::io::Error::other(e),
        })?;
    json.push('\n');
    nape_meshio::write_file_atomically(&report_path, json.as_bytes())
        .map_err(CleanToolError::Write)?;
    Ok(report_path)
}

/// A whole anatomy to clean: every body of its manifest (role kinds rigid, muscle and skin;
/// unused roles such as intervertebral discs are left out).
#[derive(Clone, Debug)]
pub struct AnatomyRequest {
    /// The anatomy directory (with `manifest.toml`, or the BodyParts3D layout).
    pub anatomy_dir: PathBuf,
    /// Settings, per role.
    pub profile: profile::ProfileFile,
    /// Output directory.
    pub out_dir: PathBuf,
    /// Size plausibility check.
    pub size_check: SizeCheck,
}

/// One request per body of the anatomy, each merging the body's files into `<body-id>.obj`.
fn body_requests(
    req: &AnatomyRequest,
) -> Result<(Anatomy, Vec<(Request, MeshEntry)>), CleanToolError> {
    let anatomy = Anatomy::open(&req.anatomy_dir)?;
    let mut out = Vec::new();
    for body in anatomy.manifest.bodies() {
        if body.role.kind() == RoleKind::Unused {
            continue;
        }
        let first = body.meshes[0];
        if body
            .meshes
            .iter()
            .any(|m| m.units != first.units || m.group != first.group)
        {
            return Err(CleanToolError::MixedBody {
                manifest: anatomy.manifest_origin.clone(),
                body: body.id(),
            });
        }
        let id = body.id();
        let names: Vec<&str> = body.meshes.iter().map(|m| m.name.as_str()).collect();
        let entry = MeshEntry {
            file: PathBuf::from(format!("{id}.obj")),
            role: body.role,
            side: body.side,
            units: nape_mesh::LengthUnit::Metre,
            name: if body.meshes.len() == 1 {
                first.name.clone()
            } else {
                names.join(", ")
            },
            group: None,
            part: None,
        };
        let request = Request {
            inputs: body.meshes.iter().map(|m| anatomy.path_of(m)).collect(),
            units: first.units,
            group: first.group.clone(),
            merge: Some(id),
            profile: req.profile.for_role(body.role).clone(),
            out_dir: req.out_dir.clone(),
            size_check: req.size_check,
        };
        out.push((request, entry));
    }
    Ok((anatomy, out))
}

impl AnatomyRequest {
    /// How many input files the anatomy's bodies have (for progress).
    pub fn file_count(&self) -> Result<u64, CleanToolError> {
        let (_, bodies) = body_requests(self)?;
        Ok(bodies.iter().map(|(r, _)| r.inputs.len() as u64).sum())
    }
}

/// A cleaned anatomy before anything is written.
pub struct AnatomyOutcome {
    /// Every body's cleaned mesh, in manifest body order.
    pub meshes: Vec<(PathBuf, SurfaceMesh)>,
    /// One report entry per body.
    pub reports: Vec<OutputReport>,
    /// The manifest of the cleaned bodies (units m, one file per body).
    pub manifest: Manifest,
    /// Every input file read.
    pub inputs: Vec<PathBuf>,
}

/// Cleans every body of an anatomy (bodies and their files in parallel); writes nothing.
pub fn prepare_anatomy(
    req: &AnatomyRequest,
    progress: &(dyn Fn() + Sync),
) -> Result<AnatomyOutcome, CleanToolError> {
    let (anatomy, bodies) = body_requests(req)?;
    let results: Vec<_> = bodies
        .par_iter()
        .map(|(r, _)| prepare(r, progress))
        .collect();
    let mut outcome = AnatomyOutcome {
        meshes: Vec::new(),
        reports: Vec::new(),
        manifest: Manifest {
            anatomy: anatomy.manifest.anatomy.clone(),
            mesh: Vec::new(),
        },
        inputs: Vec::new(),
    };
    for ((request, entry), result) in bodies.into_iter().zip(results) {
        let body = result?;
        outcome.meshes.extend(body.meshes);
        outcome.reports.extend(body.reports);
        outcome.manifest.mesh.push(entry);
        outcome.inputs.extend(request.inputs);
    }
    Ok(outcome)
}

/// Writes a cleaned anatomy: one OBJ per body, `report.json` and `manifest.toml`.
pub fn write_anatomy(req: &AnatomyRequest, outcome: &AnatomyOutcome) -> Result<(), CleanToolError> {
    let parts = Outcome {
        meshes: outcome.meshes.clone(),
        reports: outcome.reports.clone(),
    };
    write(&req.out_dir, &outcome.inputs, &parts)?;
    let manifest_path = req.out_dir.join("manifest.toml");
    let text = format!(
        "# Cleaned by nape-clean from {}; units are metres.\n{}",
        req.anatomy_dir.display(),
        outcome.manifest.to_toml()
    );
    nape_meshio::write_file_atomically(&manifest_path, text.as_bytes())
        .map_err(CleanToolError::Write)?;
    Ok(())
}

/// Licence or attribution comment lines found at the top of the inputs (BodyParts3D files
/// carry their CC BY-SA statement there); cleaned outputs repeat them, deduplicated.
pub fn attribution_header(inputs: &[PathBuf]) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for path in inputs {
        let Ok(bytes) = std::fs::read(path) else {
            continue;
        };
        let head = &bytes[..bytes.len().min(4096)];
        for line in String::from_utf8_lossy(head).lines().take(30) {
            let Some(comment) = line.trim().strip_prefix('#') else {
                continue;
            };
            let comment = comment.trim();
            let lower = comment.to_ascii_lowercase();
            let is_licence = ["licen", "attribut", "copyright", "(c)"]
                .iter()
                .any(|k| lower.contains(k));
            if is_licence && !lines.iter().any(|l| l == comment) {
                lines.push(comment.to_string());
            }
        }
    }
    if !lines.is_empty() {
        lines.insert(0, "derived from inputs that state:".to_string());
    }
    lines
}
