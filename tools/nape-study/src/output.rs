//! The study's outputs: `error_vs_runtime.csv`, `stability.csv`, one Pareto plot per scene
//! (`pareto_<scene>.png`) and `summary.md`. Every file is written to a temporary name in
//! the output directory and renamed into place.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::StudyError;
use crate::config::{IntegratorChoice, Study};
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
                format!("reference-{}", s.label())
            } else {
                s.label()
            },
            r.reference.to_string(),
            s.is_default().to_string(),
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

fn font() -> Result<(), String> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
                .map_err(|_| "the embedded DejaVu Sans font does not load".to_string())
        })
        .clone()
}

/// The Pareto plot of one scene as PNG bytes: RMS skin error against wall ms per simulated
/// second, both axes logarithmic; the front joined and drawn in red, the default ringed.
pub fn pareto_png(scene: &str, rows: &[Row]) -> Result<Vec<u8>, String> {
    font()?;
    let points: Vec<(&Row, f64, f64)> = rows
        .iter()
        .filter(|r| !r.reference)
        .filter_map(|r| {
            r.skin_mm
                .map(|(rms, _)| (r, r.wall_ms_per_sim_s, rms.max(1e-6)))
        })
        .collect();
    if points.is_empty() {
        return Err(format!("scene {scene}: no completed setting to plot"));
    }
    let (w, h) = (900u32, 600u32);
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let range = |v: &mut dyn Iterator<Item = f64>| {
            let (lo, hi) = v.fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
            (lo / 1.5, hi * 1.5)
        };
        let (x0, x1) = range(&mut points.iter().map(|p| p.1));
        let (y0, y1) = range(&mut points.iter().map(|p| p.2));
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{scene}: RMS skin error against run time"),
                ("sans-serif", 22),
            )
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("wall ms per simulated second")
            .y_desc("RMS skin error, mm")
            .label_style(("sans-serif", 14))
            .x_labels(8)
            .y_labels(10)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.3}"))
            .draw()
            .map_err(|e| e.to_string())?;
        for (integrator, color) in [
            (IntegratorChoice::BackwardEuler, BLUE),
            (IntegratorChoice::Newmark, GREEN),
        ] {
            chart
                .draw_series(
                    points
                        .iter()
                        .filter(|p| p.0.setting.integrator == integrator)
                        .map(|p| Circle::new((p.1, p.2), 4, color.filled())),
                )
                .map_err(|e| e.to_string())?
                .label(integrator.name())
                .legend(move |(x, y)| Circle::new((x, y), 4, color.filled()));
        }
        let mut front: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.0.on_front)
            .map(|p| (p.1, p.2))
            .collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart
            .draw_series(LineSeries::new(front.clone(), RED.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label("Pareto front")
            .legend(|(x, y)| PathElement::new(vec![(x - 8, y), (x + 8, y)], RED.stroke_width(2)));
        chart
            .draw_series(
                front
                    .iter()
                    .map(|&p| Circle::new(p, 6, RED.stroke_width(2))),
            )
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(
                points
                    .iter()
                    .filter(|p| p.0.setting.is_default())
                    .map(|p| Circle::new((p.1, p.2), 10, BLACK.stroke_width(2))),
            )
            .map_err(|e| e.to_string())?
            .label("default (be, 1/60 s, n0, direct)")
            .legend(|(x, y)| Circle::new((x, y), 6, BLACK.stroke_width(2)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .border_style(BLACK)
            .background_style(WHITE.mix(0.9))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    let mut png_bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png_bytes, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(|e| e.to_string())?;
        writer.write_image_data(&rgb).map_err(|e| e.to_string())?;
    }
    Ok(png_bytes)
}

fn num(v: Option<f64>) -> String {
    v.map_or_else(|| "—".into(), |x| format!("{x:.3}"))
}

/// The error table of one scene in Markdown.
fn error_table(rows: &[&Row]) -> String {
    let mut s = String::from(
        "| setting | dt | integrator | Newton | solver | pruned | RMS skin mm | max skin mm | RMS FE mm | rel. skin | wall ms/sim s | CPU ms/sim s | front | failure |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let st = &r.setting;
        let _ = writeln!(
            s,
            "| {}{} | 1/{} | {} | {} | {} | {} | {} | {} | {} | {} | {:.0} | {} | {} | {} |",
            if r.reference { "reference " } else { "" },
            st.label(),
            st.rate,
            st.integrator.name(),
            st.newton_iterations,
            st.solver.name(),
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
    let Some(d) = rows.iter().find(|r| r.setting.is_default()) else {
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
    let mut scenes: Vec<&str> = rows.iter().map(|r| r.scene.as_str()).collect();
    scenes.dedup();
    for scene in scenes {
        let sr: Vec<&Row> = rows.iter().filter(|r| r.scene == scene).collect();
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
    s.push_str("## Stability\n\n");
    let count = |i: IntegratorChoice, v: Verdict| {
        outcomes
            .iter()
            .filter(|o| o.integrator == i && o.verdict == v)
            .count()
    };
    s.push_str("| integrator | cases | stable | flagged-by-runtime | silent-failure | not-applicable |\n|---|---|---|---|---|---|\n");
    for i in [IntegratorChoice::BackwardEuler, IntegratorChoice::Newmark] {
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
    let mut scenes: Vec<&str> = rows.iter().map(|r| r.scene.as_str()).collect();
    scenes.dedup();
    for scene in scenes {
        let sr: Vec<Row> = rows.iter().filter(|r| r.scene == scene).cloned().collect();
        let png = pareto_png(scene, &sr).map_err(|message| StudyError::Output {
            path: out.join(format!("pareto_{scene}.png")),
            message,
        })?;
        put(format!("pareto_{scene}.png"), &png)?;
    }
    put(
        "summary.md".into(),
        summary(study, rows, outcomes, machine, attribution).as_bytes(),
    )?;
    Ok(files)
}
