//! The study's outputs: `error_vs_runtime.csv`, `stability.csv`, one Pareto plot per scene
//! (`pareto_<scene>.png`) and `summary.md`. Every file is written to a temporary name in
//! the output directory and renamed into place.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::StudyError;
use crate::config::{IntegratorChoice, SolverChoice, Study};
use crate::stability::{Outcome, Verdict};
use crate::sweep::Row;

/// The columns of `error_vs_runtime.csv`, in order.
pub const ERROR_COLUMNS: &[&str] = &[
    "scene",
    "setting",
    "reference",
    "default",
    "pruned",
    "dt",
    "integrator",
    "newton_iters",
    "solver",
    "steps",
    "steps_planned",
    "failure",
    "rms_skin_mm",
    "max_skin_mm",
    "rms_fe_mm",
    "max_fe_mm",
    "rel_skin",
    "wall_ms_per_sim_s",
    "cpu_ms_per_sim_s",
    "factorizations",
    "skin_vertices_compared",
    "fe_bodies_compared",
    "on_front",
    "newton_tolerance",
    "solver_tolerance",
    "solves",
    "mesh",
    "mesh_axis",
    "unknowns",
    "elements",
    "factor_entries",
    "skin_interpolated",
];

/// The columns of `stability.csv`, in order.
pub const STABILITY_COLUMNS: &[&str] = &[
    "case",
    "group",
    "integrator",
    "dt",
    "verdict",
    "max_energy_ratio",
    "nan",
    "min_scaled_jacobian",
    "worst_inverted",
    "final_inverted",
    "recovered",
    "max_joint_error_m",
    "energy_growth_flags",
    "steps",
    "steps_planned",
    "wall_ms",
    "cpu_ms",
    "error",
];

/// Writes `bytes` to `path` through a temporary file in the same directory.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), StudyError> {
    let err = |e: std::io::Error| StudyError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let name = path
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".{name}.partial"));
    std::fs::write(&tmp, bytes).map_err(err)?;
    std::fs::rename(&tmp, path).map_err(err)
}

/// A CSV field: quoted when it holds a comma, quote or newline.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(String::new, |x| format!("{x}"))
}

/// `error_vs_runtime.csv`.
pub fn error_csv(rows: &[Row]) -> String {
    let mut out = ERROR_COLUMNS.join(",");
    out.push('\n');
    for r in rows {
        let s = &r.setting;
        let cells = [
            r.scene.clone(),
            if r.reference {
                format!("reference-{}", r.label())
            } else {
                r.label()
            },
            r.reference.to_string(),
            r.is_default().to_string(),
            s.pruned.to_string(),
            format!("{}", 1.0 / f64::from(s.rate)),
            s.integrator.name().to_string(),
            s.newton_iterations.to_string(),
            s.solver.name().to_string(),
            r.steps.to_string(),
            r.steps_planned.to_string(),
            r.failure.clone().unwrap_or_default(),
            opt(r.skin_mm.map(|e| e.0)),
            opt(r.skin_mm.map(|e| e.1)),
            opt(r.fe_mm.map(|e| e.0)),
            opt(r.fe_mm.map(|e| e.1)),
            opt(r.relative_skin),
            format!("{}", r.wall_ms_per_sim_s),
            opt(r.cpu_ms_per_sim_s),
            r.factorizations.to_string(),
            r.compared.0.to_string(),
            r.compared.1.to_string(),
            r.on_front.to_string(),
            if s.newton_iterations > 0 {
                format!("{}", s.newton_tolerance)
            } else {
                String::new()
            },
            if s.solver == SolverChoice::Stale {
                format!("{}", s.solver_tolerance)
            } else {
                String::new()
            },
            r.solves.to_string(),
            r.mesh.clone(),
            r.mesh_axis.to_string(),
            r.size.unknowns.to_string(),
            r.size.elements.to_string(),
            r.size.factor_entries.to_string(),
            r.skin_interpolated.to_string(),
        ];
        let line: Vec<String> = cells.iter().map(|c| field(c)).collect();
        out.push_str(&line.join(","));
        out.push('\n');
    }
    out
}

/// `stability.csv`.
pub fn stability_csv(outcomes: &[Outcome]) -> String {
    let mut out = STABILITY_COLUMNS.join(",");
    out.push('\n');
    for o in outcomes {
        let cells = [
            o.case.name.clone(),
            o.case.group.to_string(),
            o.integrator.name().to_string(),
            format!("{}", o.case.dt),
            o.verdict.name().to_string(),
            format!("{}", o.max_energy_ratio),
            o.nan.to_string(),
            if o.min_scaled_jacobian.is_finite() {
                format!("{}", o.min_scaled_jacobian)
            } else {
                String::new()
            },
            o.worst_inverted.to_string(),
            o.final_inverted.to_string(),
            (o.worst_inverted > 0 && o.final_inverted == 0).to_string(),
            format!("{}", o.max_joint_error),
            o.energy_growth_flags.to_string(),
            o.steps.0.to_string(),
            o.steps.1.to_string(),
            format!("{}", o.wall_ms),
            opt(o.cpu_ms),
            o.error.clone().unwrap_or_default(),
        ];
        let line: Vec<String> = cells.iter().map(|c| field(c)).collect();
        out.push_str(&line.join(","));
        out.push('\n');
    }
    out
}

/// The Pareto plot of one scene as PNG bytes: RMS skin error against wall ms per simulated
/// second, both axes logarithmic (nape-report's `error_plot`, which the pipeline report
/// draws from the same CSV); the front joined in red, the default ringed.
pub fn pareto_png(scene: &str, rows: &[Row]) -> Result<Vec<u8>, String> {
    let points: Vec<nape_report::figures::ErrorPoint> = rows
        .iter()
        .filter(|r| !r.reference)
        .filter_map(|r| {
            r.skin_mm.map(|(rms, _)| nape_report::figures::ErrorPoint {
                wall_ms_per_sim_s: r.wall_ms_per_sim_s,
                rms_skin_mm: rms.max(1e-6),
                integrator: r.setting.integrator.name().to_string(),
                on_front: r.on_front,
                default: r.is_default(),
            })
        })
        .collect();
    if points.is_empty() {
        return Err(format!("scene {scene}: no completed setting to plot"));
    }
    let title = if rows.iter().any(|r| r.mesh_axis) {
        format!("{scene}: mesh variants, RMS skin error against run time")
    } else {
        format!("{scene}: RMS skin error against run time")
    };
    nape_report::figures::error_plot(&title, &points, 900, 600)
        .map_err(|e| e.to_string())?
        .encode_png()
        .map_err(|e| e.to_string())
}

fn num(v: Option<f64>) -> String {
    v.map_or_else(|| "—".into(), |x| format!("{x:.3}"))
}

/// The error table of one scene in Markdown.
fn error_table(rows: &[&Row]) -> String {
    let mut s = String::from(
        "| setting | dt | integrator | Newton | Newton tol. m | solver | GMRES tol. | solves | pruned | RMS skin mm | max skin mm | RMS FE mm | rel. skin | wall ms/sim s | CPU ms/sim s | front | failure |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let st = &r.setting;
        let _ = writeln!(
            s,
            "| {}{} | 1/{} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.0} | {} | {} | {} |",
            if r.reference { "reference " } else { "" },
            st.label(),
            st.rate,
            st.integrator.name(),
            st.newton_iterations,
            if st.newton_iterations > 0 {
                format!("{:e}", st.newton_tolerance)
            } else {
                "—".into()
            },
            st.solver.name(),
            if st.solver == SolverChoice::Stale {
                format!("{:e}", st.solver_tolerance)
            } else {
                "—".into()
            },
            r.solves,
            st.pruned,
            num(r.skin_mm.map(|e| e.0)),
            num(r.skin_mm.map(|e| e.1)),
            num(r.fe_mm.map(|e| e.0)),
            num(r.relative_skin),
            r.wall_ms_per_sim_s,
            r.cpu_ms_per_sim_s
                .map_or_else(|| "—".into(), |c| format!("{c:.0}")),
            if r.on_front { "**yes**" } else { "" },
            r.failure.as_deref().unwrap_or(""),
        );
    }
    s
}

/// What the summary says about the default setting of one scene.
fn default_verdict(rows: &[&Row]) -> String {
    let Some(d) = rows.iter().find(|r| r.is_default()) else {
        return "The sweep does not include the default setting (backward Euler, 1/60 s, one \
                linearized solve, direct, pruned)."
            .into();
    };
    let Some((rms, _)) = d.skin_mm else {
        return format!(
            "The default setting failed: {}.",
            d.failure.as_deref().unwrap_or("unknown")
        );
    };
    let front: Vec<&&Row> = rows.iter().filter(|r| r.on_front).collect();
    let mut s = format!(
        "The default ({}) has an RMS skin error of {rms:.3} mm at {:.0} wall ms per simulated \
         second. ",
        d.setting.label(),
        d.wall_ms_per_sim_s
    );
    if d.on_front {
        s.push_str(
            "It is **on the Pareto front**: no swept setting is both faster and more accurate. ",
        );
    } else {
        let better: Vec<String> = front
            .iter()
            .filter(|r| {
                r.wall_ms_per_sim_s <= d.wall_ms_per_sim_s && r.skin_mm.is_some_and(|e| e.0 <= rms)
            })
            .map(|r| r.setting.label())
            .collect();
        let _ = write!(
            s,
            "It is **not on the front**: dominated by {} (on this run's timings; wall times on the \
             shared machine are noisy, compare the CPU column). ",
            if better.is_empty() {
                "settings on the front".to_string()
            } else {
                better.join(", ")
            }
        );
    }
    let failed_nm = rows
        .iter()
        .filter(|r| r.setting.integrator == IntegratorChoice::Newmark && r.failure.is_some())
        .count();
    let nm = rows
        .iter()
        .filter(|r| r.setting.integrator == IntegratorChoice::Newmark)
        .count();
    if nm > 0 {
        let _ = write!(s, "Newmark failed in {failed_nm} of its {nm} settings. ");
    }
    s
}

/// The mesh axis in the summary: one row per variant and rate, with the model's size.
fn mesh_section(scene: &str, rows: &[&Row]) -> String {
    let reference = rows.iter().find(|r| r.reference);
    let finest = reference.map_or("base", |r| r.mesh.as_str());
    let mut s = format!(
        "## Mesh resolution ({scene})\n\n![mesh variants](mesh_{scene}.png)\n\nEvery variant is \
         the study's pipeline run again with its mesh settings (a model of its own), stepped with \
         the runtime's default setting (backward Euler, one linearized solve, direct, scene bake) \
         and compared with the reference run ({}) on the finest variant, `{finest}` (most \
         unknowns){}. A skin vertex whose rest position is not one of the finest skin's is compared \
         through the reference's displacement interpolated at its closest rest point \
         (barycentric); FE nodes are compared only where a body has the same mesh.\n\n",
        reference.map_or_else(
            || "the settings sweep's".to_string(),
            |r| format!("`{}`", r.setting.label())
        ),
        if reference.is_none() {
            ", the same run as the settings sweep's reference"
        } else {
            ""
        }
    );
    s.push_str(
        "| mesh | dt | unknowns | elements | factor entries | skin compared (interpolated) | RMS skin mm | max skin mm | RMS FE mm | rel. skin | CPU ms/sim s | wall ms/sim s | CPU steps/s | front | failure |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let st = &r.setting;
        let _ = writeln!(
            s,
            "| {}{} | 1/{} | {} | {} | {} | {} ({}) | {} | {} | {} | {} | {} | {:.0} | {} | {} | {} |",
            if r.reference { "reference " } else { "" },
            r.mesh,
            st.rate,
            r.size.unknowns,
            r.size.elements,
            r.size.factor_entries,
            r.compared.0,
            r.skin_interpolated,
            num(r.skin_mm.map(|e| e.0)),
            num(r.skin_mm.map(|e| e.1)),
            num(r.fe_mm.map(|e| e.0)),
            num(r.relative_skin),
            r.cpu_ms_per_sim_s
                .map_or_else(|| "—".into(), |c| format!("{c:.0}")),
            r.wall_ms_per_sim_s,
            r.cpu_ms_per_sim_s.filter(|c| *c > 0.0).map_or_else(
                || "—".into(),
                |c| format!("{:.0}", f64::from(st.rate) * 1e3 / c)
            ),
            if r.on_front { "**yes**" } else { "" },
            r.failure.as_deref().unwrap_or(""),
        );
    }
    s.push('\n');
    s
}

/// `summary.md`.
pub fn summary(
    study: &Study,
    rows: &[Row],
    outcomes: &[Outcome],
    machine: &str,
    attribution: &str,
) -> String {
    let mut s = format!("# nape-study: {}\n\n{}\n\n", study.name, study.description);
    if !attribution.is_empty() {
        let _ = writeln!(s, "Source data: {attribution}\n");
    }
    let _ = writeln!(
        s,
        "Study file `{}`{}; {machine}. Errors: simulated skin vertices and FE nodes against the \
         reference at every 1/{} s over {} s; times are of `World::step` only (wall, and on-CPU \
         from `/proc/thread-self/schedstat`).\n",
        study.path.display(),
        if study.quick { " with `--quick`" } else { "" },
        study.common_sample_rate(),
        study.duration
    );
    s.push_str("## Error against run time\n\n");
    let mut scenes: Vec<&str> = rows
        .iter()
        .filter(|r| !r.mesh_axis)
        .map(|r| r.scene.as_str())
        .collect();
    scenes.dedup();
    for scene in scenes {
        let sr: Vec<&Row> = rows
            .iter()
            .filter(|r| r.scene == scene && !r.mesh_axis)
            .collect();
        let _ = writeln!(
            s,
            "### {scene}\n\n![Pareto plot](pareto_{scene}.png)\n\n{}\n\nOn the front: {}.\n\n{}",
            default_verdict(&sr),
            sr.iter()
                .filter(|r| r.on_front)
                .map(|r| format!("`{}`", r.setting.label()))
                .collect::<Vec<_>>()
                .join(", "),
            error_table(&sr)
        );
    }
    let mesh: Vec<&Row> = rows.iter().filter(|r| r.mesh_axis).collect();
    if let Some(first) = mesh.first() {
        s.push_str(&mesh_section(&first.scene, &mesh));
    }
    s.push_str("## Stability\n\n");
    let count = |i: IntegratorChoice, v: Verdict| {
        outcomes
            .iter()
            .filter(|o| o.integrator == i && o.verdict == v)
            .count()
    };
    s.push_str("| integrator | cases | stable | flagged-by-runtime | silent-failure | not-applicable |\n|---|---|---|---|---|---|\n");
    for i in IntegratorChoice::ALL {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} |",
            i.name(),
            outcomes.iter().filter(|o| o.integrator == i).count(),
            count(i, Verdict::Stable),
            count(i, Verdict::Flagged),
            count(i, Verdict::Silent),
            count(i, Verdict::Unusable)
        );
    }
    let silent: Vec<&Outcome> = outcomes
        .iter()
        .filter(|o| o.verdict == Verdict::Silent)
        .collect();
    if silent.is_empty() {
        s.push_str("\nNo silent failure: every case that went non-finite or unbounded was reported by the runtime.\n\n");
    } else {
        s.push_str(
            "\n**SILENT FAILURES (the runtime did not report these; nape-study exits 3):**\n\n",
        );
        for o in &silent {
            let _ = writeln!(
                s,
                "- **{} / {}**: {}",
                o.case.name,
                o.integrator.name(),
                o.explanation(study.energy_bound)
            );
        }
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "Each case ran {} s on the bake of scene `{}` (its drives removed) modified in memory; \
         energy is unbounded when it grows above its first-step value by more than {}x the model's energy \
         scale (its moving mass at 1 m/s and lifted 0.1 m); a driven case (whip, pose past the \
         limit) is judged on finiteness only, since the drive's work is not booked.\n",
        study.stability_duration,
        study.scenes.first().map_or("", |s| s.0.as_str()),
        study.energy_bound
    );
    s.push_str("| case | integrator | dt | verdict | energy growth / scale | min scaled Jacobian | why |\n|---|---|---|---|---|---|---|\n");
    for o in outcomes {
        let _ = writeln!(
            s,
            "| {} | {} | {:.5} | {} | {:.3} | {} | {} |",
            o.case.name,
            o.integrator.name(),
            o.case.dt,
            o.verdict.name(),
            o.max_energy_ratio,
            if o.min_scaled_jacobian.is_finite() {
                format!("{:.3}", o.min_scaled_jacobian)
            } else {
                "—".into()
            },
            o.explanation(study.energy_bound).replace('|', "/")
        );
    }
    s
}

/// Writes every output into `out`; returns the files written. `attribution` is the source
/// data's attribution (the models' provenance), repeated in `summary.md`.
pub fn write_all(
    out: &Path,
    study: &Study,
    rows: &[Row],
    outcomes: &[Outcome],
    machine: &str,
    attribution: &str,
) -> Result<Vec<PathBuf>, StudyError> {
    let mut files = Vec::new();
    let mut put = |name: String, bytes: &[u8]| -> Result<(), StudyError> {
        let p = out.join(name);
        write_atomically(&p, bytes)?;
        files.push(p);
        Ok(())
    };
    put("error_vs_runtime.csv".into(), error_csv(rows).as_bytes())?;
    put("stability.csv".into(), stability_csv(outcomes).as_bytes())?;
    let mut plots: Vec<(&str, bool)> = rows
        .iter()
        .map(|r| (r.scene.as_str(), r.mesh_axis))
        .collect();
    plots.dedup();
    for (scene, mesh) in plots {
        let sr: Vec<Row> = rows
            .iter()
            .filter(|r| r.scene == scene && r.mesh_axis == mesh)
            .cloned()
            .collect();
        let name = if mesh {
            format!("mesh_{scene}.png")
        } else {
            format!("pareto_{scene}.png")
        };
        let png = pareto_png(scene, &sr).map_err(|message| StudyError::Output {
            path: out.join(&name),
            message,
        })?;
        put(name, &png)?;
    }
    put(
        "summary.md".into(),
        summary(study, rows, outcomes, machine, attribution).as_bytes(),
    )?;
    Ok(files)
}
