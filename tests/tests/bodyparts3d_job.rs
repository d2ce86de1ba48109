//! The real anatomy end to end: `nape run pipelines/bodyparts3d-neck.toml` on BodyParts3D
//! with the MakeHuman skin must fit the skin around every bone and muscle of the neck, bind
//! every skin vertex of the neck region, tie every FE muscle to bones at both of its ends,
//! put every anchor on the surface it was projected onto (issue 4's bar), and bake into
//! models that nape-check passes, full and for two scenes (issue 5's); then every scene is
//! simulated and the report shows each one, a failed simulation included (issue 9's).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::Command;

use nape_fixtures::{anatomy_dir, workspace_root};
use nape_tests::tool;
use serde_json::Value;

fn read(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn the_fitted_makehuman_skin_encloses_and_binds_the_bodyparts3d_neck() {
    let Some(anatomy) =
        anatomy_dir("the_fitted_makehuman_skin_encloses_and_binds_the_bodyparts3d_neck")
    else {
        return;
    };
    let nape = tool("nape").unwrap();
    let out = tempfile::tempdir().unwrap();
    let run = Command::new(&nape)
        .arg("run")
        .arg(workspace_root().join("pipelines/bodyparts3d-neck.toml"))
        .arg("--anatomy")
        .arg(&anatomy)
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    let log =
        String::from_utf8_lossy(&run.stdout).into_owned() + &String::from_utf8_lossy(&run.stderr);
    // 0, or 3 when the runtime failed a scene's simulation (the pipeline still finished).
    assert!(matches!(run.status.code(), Some(0 | 3)), "{log}");
    simulations_and_report(out.path(), run.status.code(), &log);

    // No bone or muscle vertex between the C7 and mastoid levels outside the fitted skin,
    // each at least the clearance inside.
    let fit = read(&out.path().join("fit/report.json"));
    let f = &fit["fit"];
    assert_eq!(f["passed"], true, "{}", f["failures"]);
    assert_eq!(f["after"]["region_outside"], 0);
    assert!(
        f["after"]["region_min_depth_mm"].as_f64().unwrap() >= f["clearance_mm"].as_f64().unwrap()
    );
    // The raw landmark fit did leave anatomy outside: the refinement did real work.
    assert!(f["before"]["region_outside"].as_u64().unwrap() > 0);

    // Every skin vertex of the neck region bound, on its surface.
    let bind = out.path().join("bind");
    let skin = read(&bind.join("skin-report.json"));
    let counts = &skin["counts"];
    assert!(counts["in_region"].as_u64().unwrap() > 300, "{counts}");
    assert_eq!(counts["unbound"], 0, "{}", skin["unbound"]);
    assert_eq!(counts["bound"], counts["in_region"]);
    assert!(counts["fem"].as_u64().unwrap() > 0 && counts["rigid"].as_u64().unwrap() > 0);
    assert!(
        skin["max_anchor_surface_error_m"].as_f64().unwrap() < 5e-4,
        "FE anchors sit on their cells' faces, within the quads' bulge"
    );
    assert!(
        skin["max_natural_outside"].as_f64().unwrap() < 1e-12,
        "every FE anchor inside its cell"
    );

    // Every FE muscle tied at both ends, every constraint anchor on its bone.
    let cons = read(&bind.join("constraints-report.json"));
    assert_eq!(cons["missing_ends"].as_array().unwrap().len(), 0, "{cons}");
    assert_eq!(cons["muscles"].as_array().unwrap().len(), 8);
    assert!(cons["max_anchor_surface_error_m"].as_f64().unwrap() < 1e-9);

    // The neck bakes, and nape-check passes on it (the pipeline's check stage) and on the
    // flexion and jaw-opening bakes, which are smaller.
    let check = read(&out.path().join("check/report.json"));
    assert_eq!(check["ok"], true, "{}", check["violations"]);
    let full = std::fs::metadata(out.path().join("bake/model.nape"))
        .unwrap()
        .len();
    for scene in ["flexion", "jaw-open"] {
        let model = out.path().join(format!("{scene}.nape"));
        let bake = Command::new(tool("nape-bake").unwrap())
            .arg("--pipeline")
            .arg(workspace_root().join("pipelines/bodyparts3d-neck.toml"))
            .arg("--artifacts")
            .arg(out.path())
            .arg("--scene")
            .arg(workspace_root().join(format!("pipelines/scenes/{scene}.toml")))
            .arg("--out")
            .arg(&model)
            .output()
            .unwrap();
        assert!(
            bake.status.success(),
            "{}",
            String::from_utf8_lossy(&bake.stderr)
        );
        assert!(std::fs::metadata(&model).unwrap().len() < full, "{scene}");
        let check = Command::new(tool("nape-check").unwrap())
            .arg(&model)
            .output()
            .unwrap();
        assert_eq!(
            check.status.code(),
            Some(0),
            "{scene}: {}",
            String::from_utf8_lossy(&check.stdout)
        );
    }
}

/// Every scene of the pipeline simulated into `<OUT>/sim/<scene>/`, the report naming each
/// failed one, the exit status 3 exactly when one failed, and the BodyParts3D attribution in
/// the report.
fn simulations_and_report(out: &Path, code: Option<i32>, log: &str) {
    let md = std::fs::read_to_string(out.join("report/index.md")).unwrap();
    assert!(out.join("report/index.html").is_file());
    assert!(
        md.contains("BodyParts3D, (c) The Database Center for Life Science"),
        "attribution missing from the report"
    );
    let mut failed = 0;
    for scene in [
        "flexion",
        "extension",
        "rotation",
        "lateral-flexion",
        "jaw-open",
        "excitation",
    ] {
        let dir = out.join("sim").join(scene);
        let summary = read(&dir.join("summary.json"));
        assert!(dir.join("trajectory.mcap").is_file() && dir.join("frames.pvd").is_file());
        assert!(
            out.join(format!("report/{scene}-frames.png")).is_file(),
            "{scene}"
        );
        assert!(
            out.join(format!("report/{scene}-energy.png")).is_file(),
            "{scene}"
        );
        if summary["failures"].as_array().unwrap().is_empty() {
            assert_eq!(summary["steps"], summary["steps_planned"], "{scene}");
        } else {
            failed += 1;
            assert!(
                md.contains(&format!("Simulation of {scene} failed at step")),
                "{scene}: the report hides its failure"
            );
            assert!(
                log.contains(&format!("sim {scene}: simulation failed")),
                "{log}"
            );
        }
    }
    assert_eq!(code, Some(if failed > 0 { 3 } else { 0 }), "{log}");
    assert!(md.contains(&format!(
        "6 scenes simulated: {} completed, {failed} failed",
        6 - failed
    )));
}
