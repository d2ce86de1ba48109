//! The study's section: `nape-study`'s `error_vs_runtime.csv` as one error-against-run-time
//! plot per scene with its Pareto front and the default setting, and `stability.csv` as
//! verdict counts per integrator with every failing case and its reason (docs/study.md).

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::ReportError;
use crate::figures::{self, ErrorPoint};
use crate::sections::Builder;

/// The columns of `error_vs_runtime.csv` the report uses.
#[derive(Clone, Debug, Deserialize)]
pub(crate) struct ErrorRow {
    scene: String,
    setting: String,
    reference: bool,
    default: bool,
    dt: f64,
    integrator: String,
    newton_iters: u32,
    solver: String,
    failure: String,
    rms_skin_mm: Option<f64>,
    max_skin_mm: Option<f64>,
    wall_ms_per_sim_s: f64,
    on_front: bool,
}

/// The columns of `stability.csv` the report uses.
#[derive(Clone, Debug, Deserialize)]
pub(crate) struct StabilityRow {
    case: String,
    integrator: String,
    verdict: String,
    max_energy_ratio: f64,
    nan: bool,
    error: String,
}

/// The verdicts of docs/study.md, in the order the table shows them.
const VERDICTS: [&str; 4] = [
    "stable",
    "flagged-by-runtime",
    "silent-failure",
    "not-applicable",
];

/// The verdicts of a failing case.
const FAILING: [&str; 2] = ["flagged-by-runtime", "silent-failure"];

fn read_csv<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Vec<T>, ReportError> {
    let mut reader = csv::Reader::from_path(path).map_err(|e| csv_error(path, e))?;
    reader
        .deserialize()
        .collect::<Result<Vec<T>, _>>()
        .map_err(|e| csv_error(path, e))
}

fn csv_error(path: &Path, e: csv::Error) -> ReportError {
    match e.into_kind() {
        csv::ErrorKind::Io(io) => ReportError::io(path, io),
        other => ReportError::parse(path, format!("{other:?}")),
    }
}

/// `1/60` for a step of 1/60 s.
fn step(dt: f64) -> String {
    if dt > 0.0 {
        format!("1/{:.0}", 1.0 / dt)
    } else {
        format!("{dt}")
    }
}

fn mm(v: Option<f64>) -> String {
    v.map_or("–".into(), |x| format!("{x:.4}"))
}

/// Verdict counts per integrator, in the order the integrators first appear: one row per
/// integrator, `[integrator, cases, count per VERDICTS..]`.
pub(crate) fn verdict_rows(rows: &[StabilityRow]) -> Vec<Vec<String>> {
    let mut order: Vec<&str> = Vec::new();
    let mut counts: BTreeMap<&str, BTreeMap<&str, usize>> = BTreeMap::new();
    for r in rows {
        if !order.contains(&r.integrator.as_str()) {
            order.push(&r.integrator);
        }
        *counts
            .entry(&r.integrator)
            .or_default()
            .entry(&r.verdict)
            .or_default() += 1;
    }
    order
        .iter()
        .map(|i| {
            let c = &counts[i];
            let mut line = vec![i.to_string(), c.values().sum::<usize>().to_string()];
            line.extend(
                VERDICTS
                    .iter()
                    .map(|v| c.get(v).copied().unwrap_or(0).to_string()),
            );
            line
        })
        .collect()
}

/// Why a failing case failed: the runtime's message, or what went wrong unflagged.
fn reason(r: &StabilityRow) -> String {
    if !r.error.is_empty() {
        r.error.clone()
    } else if r.nan {
        "the state became non-finite and the runtime did not report it".into()
    } else {
        format!(
            "the energy grew to {:.1} times the energy scale without a flag",
            r.max_energy_ratio
        )
    }
}

/// Every failing case (flagged by the runtime or silent): `[case, integrator, verdict,
/// reason]`.
pub(crate) fn failing_rows(rows: &[StabilityRow]) -> Vec<Vec<String>> {
    rows.iter()
        .filter(|r| FAILING.contains(&r.verdict.as_str()))
        .map(|r| {
            vec![
                r.case.clone(),
                r.integrator.clone(),
                r.verdict.clone(),
                reason(r),
            ]
        })
        .collect()
}

/// The section: `dir` is the study's output directory, `None` when no study ran.
pub(crate) fn section(b: &mut Builder, dir: Option<&Path>) {
    b.doc.heading(1, "Error against run time");
    let Some(dir) = dir else {
        b.doc.paragraph(
            "No study in this pipeline run: a [study] section in the pipeline file runs \
             nape-study on the run's scene bakes (error of time step, integrator, Newton and \
             solver settings against a converged reference, and a stability grid), and this \
             section plots it (docs/study.md).",
        );
        return;
    };
    let errors_path = dir.join("error_vs_runtime.csv");
    match read_csv::<ErrorRow>(&errors_path) {
        Ok(rows) => errors(b, dir, &rows),
        Err(e) => b.problem("the study's error table", &e),
    }
    b.doc.heading(1, "Stability");
    match read_csv::<StabilityRow>(&dir.join("stability.csv")) {
        Ok(rows) => stability(b, &rows),
        Err(e) => b.problem("the study's stability table", &e),
    }
}

fn errors(b: &mut Builder, dir: &Path, rows: &[ErrorRow]) {
    b.doc.paragraph(format!(
        "From nape-study ({}; summary.md there has every setting): per scene a reference run \
         (backward Euler, Newton converged, direct solve, a step 32 times finer than the \
         finest swept), then every swept setting, its RMS skin vertex error against the \
         reference over every sample against its wall time of stepping per simulated second, \
         both axes logarithmic. Backward Euler blue, Newmark green, the Pareto front (no \
         setting both faster and more accurate) joined and ringed in red, the default setting \
         (backward Euler, 1/60 s, one linearized solve, direct, scene bake) ringed in black. \
         Wall times on a shared machine are noisy, so the front can move between runs; the \
         CSV's cpu_ms_per_sim_s column has the on-CPU time of the stepping thread.",
        dir.display()
    ));
    let mut scenes: Vec<&str> = Vec::new();
    for r in rows {
        if !scenes.contains(&r.scene.as_str()) {
            scenes.push(&r.scene);
        }
    }
    if scenes.is_empty() {
        b.doc.warning("The study's error table has no rows.");
    }
    for scene in scenes {
        b.doc.heading(2, format!("Study: {scene}"));
        let mine: Vec<&ErrorRow> = rows
            .iter()
            .filter(|r| r.scene == scene && !r.reference)
            .collect();
        let points: Vec<ErrorPoint> = mine
            .iter()
            .filter_map(|r| {
                Some(ErrorPoint {
                    wall_ms_per_sim_s: r.wall_ms_per_sim_s,
                    rms_skin_mm: r.rms_skin_mm?,
                    integrator: r.integrator.clone(),
                    on_front: r.on_front,
                    default: r.default,
                })
            })
            .collect();
        match figures::error_plot(
            &format!("{scene}: RMS skin error against run time"),
            &points,
            720,
            440,
        ) {
            Ok(img) => b.image(
                format!("study-{scene}.png"),
                format!("{scene}: RMS skin error against wall ms per simulated second"),
                &img,
            ),
            Err(e) => b.problem(&format!("the study plot of {scene}"), &e),
        }
        let failed: Vec<&&ErrorRow> = mine.iter().filter(|r| !r.failure.is_empty()).collect();
        let mut text = format!(
            "{} settings, {} on the Pareto front, {} failed",
            mine.len(),
            mine.iter().filter(|r| r.on_front).count(),
            failed.len()
        );
        if !failed.is_empty() {
            let names: Vec<String> = failed
                .iter()
                .map(|r| format!("{} ({})", r.setting, r.failure))
                .collect();
            text.push_str(&format!(": {}", names.join("; ")));
        }
        text.push_str(". ");
        text.push_str(&default_verdict(&mine));
        b.doc.paragraph(text);
        let mut shown: Vec<&&ErrorRow> = mine.iter().filter(|r| r.on_front || r.default).collect();
        shown.sort_by(|x, y| x.wall_ms_per_sim_s.total_cmp(&y.wall_ms_per_sim_s));
        let table = shown
            .iter()
            .map(|r| {
                vec![
                    r.setting.clone(),
                    step(r.dt),
                    r.integrator.clone(),
                    r.newton_iters.to_string(),
                    r.solver.clone(),
                    mm(r.rms_skin_mm),
                    mm(r.max_skin_mm),
                    format!("{:.0}", r.wall_ms_per_sim_s),
                    if r.on_front { "yes" } else { "" }.into(),
                    if r.default { "yes" } else { "" }.into(),
                ]
            })
            .collect();
        b.doc.table(
            &[
                "setting",
                "dt (s)",
                "integrator",
                "Newton",
                "solver",
                "RMS skin (mm)",
                "max skin (mm)",
                "wall ms / sim s",
                "front",
                "default",
            ],
            table,
        );
    }
}

/// Where the default setting stands among a scene's settings.
fn default_verdict(rows: &[&ErrorRow]) -> String {
    let Some(d) = rows.iter().find(|r| r.default) else {
        return "The sweep does not include the default setting.".into();
    };
    let Some(d_rms) = d.rms_skin_mm else {
        return format!("The default setting failed: {}.", d.failure);
    };
    if d.on_front {
        return format!(
            "The default ({}) is on the front: {d_rms:.4} mm RMS at {:.0} ms per simulated \
             second.",
            d.setting, d.wall_ms_per_sim_s
        );
    }
    let better: Vec<&str> = rows
        .iter()
        .filter(|r| {
            r.rms_skin_mm.is_some_and(|e| {
                e <= d_rms
                    && r.wall_ms_per_sim_s <= d.wall_ms_per_sim_s
                    && (e < d_rms || r.wall_ms_per_sim_s < d.wall_ms_per_sim_s)
            })
        })
        .map(|r| r.setting.as_str())
        .collect();
    format!(
        "The default ({}, {d_rms:.4} mm RMS at {:.0} ms per simulated second) is not on the \
         front; at least as fast and as accurate: {}.",
        d.setting,
        d.wall_ms_per_sim_s,
        if better.is_empty() {
            "none completed".to_string()
        } else {
            better.join(", ")
        }
    )
}

fn stability(b: &mut Builder, rows: &[StabilityRow]) {
    b.doc.paragraph(
        "nape-study's grid of stiff and extreme cases on the study's first scene bake, drives \
         removed, each run with every integrator (backward Euler, Newmark, BDF2; docs/study.md, \
         \"Stability grid\"): stable \
         (finite and bounded), flagged-by-runtime (the runtime returned an error or flagged \
         the energy growth), silent-failure (non-finite or unbounded and not reported: a \
         runtime bug), not-applicable (the model lacks what the case changes).",
    );
    let mut head = vec!["integrator", "cases"];
    head.extend(VERDICTS);
    b.doc.table(&head, verdict_rows(rows));
    let failing = failing_rows(rows);
    if failing.is_empty() {
        b.doc.paragraph("No case failed.");
    } else {
        b.doc.paragraph(format!("{} failing cases:", failing.len()));
        b.doc
            .table(&["case", "integrator", "verdict", "reason"], failing);
    }
    let silent = rows
        .iter()
        .filter(|r| r.verdict == "silent-failure")
        .count();
    if silent > 0 {
        b.doc.warning(format!(
            "{silent} stability cases failed without the runtime reporting it."
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STABILITY: &str = "\
case,group,integrator,dt,verdict,max_energy_ratio,nan,min_scaled_jacobian,error
baseline,baseline,backward-euler,0.016,stable,0,false,0.5,
stiff,material,backward-euler,0.016,flagged-by-runtime,0.1,false,0.5,\"step 3: inverted, 2 elements\"
baseline,baseline,newmark,0.016,stable,0.2,false,0.5,
whip,drive,newmark,0.016,silent-failure,0,true,,
blow,drive,newmark,0.016,silent-failure,42,false,,
limit,joint,newmark,0.016,not-applicable,0,false,,
";

    fn rows() -> Vec<StabilityRow> {
        let dir = tempfile::tempdir().expect("temp dir");
        let p = dir.path().join("stability.csv");
        std::fs::write(&p, STABILITY).expect("write");
        read_csv(&p).expect("reads")
    }

    #[test]
    fn verdicts_are_counted_per_integrator() {
        let strings = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(
            verdict_rows(&rows()),
            [
                strings(&["backward-euler", "2", "1", "1", "0", "0"]),
                strings(&["newmark", "4", "1", "0", "2", "1"]),
            ]
        );
    }

    #[test]
    fn every_failing_case_is_listed_with_its_reason() {
        let failing = failing_rows(&rows());
        let cases: Vec<(&str, &str)> = failing
            .iter()
            .map(|r| (r[0].as_str(), r[1].as_str()))
            .collect();
        assert_eq!(
            cases,
            [
                ("stiff", "backward-euler"),
                ("whip", "newmark"),
                ("blow", "newmark")
            ]
        );
        assert_eq!(failing[0][3], "step 3: inverted, 2 elements");
        assert!(failing[1][3].contains("non-finite"), "{:?}", failing[1]);
        assert!(failing[2][3].contains("42.0 times"), "{:?}", failing[2]);
    }

    #[test]
    fn a_broken_table_names_its_file() {
        let dir = tempfile::tempdir().expect("temp dir");
        let p = dir.path().join("stability.csv");
        std::fs::write(&p, "case,integrator\nx,y\n").expect("write");
        let e = read_csv::<StabilityRow>(&p).expect_err("columns missing");
        assert!(e.to_string().contains("stability.csv"), "{e}");
    }
}
