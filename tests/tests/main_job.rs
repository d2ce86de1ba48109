//! The main job end to end: `nape run` on the default pipeline generates the phantom with
//! real-data dirt, cleans it, fits the skin, meshes every FE muscle into a volume, binds the
//! skin and the muscles, bakes, checks, bakes and simulates scenes, studies the jaw opening's
//! scene bake and writes the report; a second run with nothing changed skips every stage, a
//! changed simulation parameter reruns only the simulations and the report, and a changed
//! study file only the study and the report. To keep CI short the test runs
//! `pipelines/default.toml` with a shorter `[sim]` section (two scenes, 0.5 s each) in
//! place of its six full scenes, and a small study (`study.toml`, written here) in place of
//! its quick study.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use nape_fixtures::workspace_root;
use nape_tests::tool;
use serde_json::Value;

/// Every stage of the test pipeline, in order (as `nape run` names them).
const STAGES: [&str; 16] = [
    "anatomy",
    "clean",
    "fit",
    "volume",
    "constraints",
    "skin",
    "bake",
    "check",
    "scene flexion",
    "scene jaw-open",
    "sim flexion",
    "sim jaw-open",
    "export flexion",
    "export jaw-open",
    "study",
    "report",
];

/// The simulated scenes of the test pipeline.
const SCENES: [&str; 2] = ["flexion", "jaw-open"];

/// A small study of the jaw opening's scene bake (0.1 s at 1/30 and 1/60 s, backward Euler,
/// the stability grid for 0.05 s), written to `dir/study.toml` with `rates`.
fn small_study(dir: &Path, rates: &str) -> PathBuf {
    let path = dir.join("study.toml");
    let scene = workspace_root().join("pipelines/scenes/jaw-open.toml");
    std::fs::write(
        &path,
        format!(
            "[study]\nname = \"test\"\npipeline = \"not-run-under-artifacts.toml\"\n\
             [error]\nscenes = [\"{}\"]\nduration = 0.1\nrates = {rates}\n\
             integrators = [\"backward-euler\"]\nnewton_iterations = [0, 1]\n\
             solvers = [\"direct\"]\npruning = [true]\n\
             reference = {{ divisor = 4, newton_iterations = 4, newton_tolerance = 1e-8 }}\n\
             [stability]\nduration = 0.05\n",
            scene.display()
        ),
    )
    .unwrap();
    path
}

/// `pipelines/default.toml` with its paths made absolute and its `[sim]` section replaced
/// by two 0.5 s scenes with a VTU frame every `vtu_every` steps, written to
/// `dir/quick.toml`; `extra` is appended to `[sim]`; with `study`, a `[study]` section runs
/// that study file.
fn quick_pipeline(dir: &Path, vtu_every: usize, extra: &str, study: Option<&Path>) -> PathBuf {
    let root = workspace_root().join("pipelines");
    let text = std::fs::read_to_string(root.join("default.toml")).unwrap();
    let head = text.split("\n[sim]").next().unwrap();
    let head = head.replace("\"profiles/", &format!("\"{}/profiles/", root.display()));
    let scenes: Vec<String> = SCENES
        .iter()
        .map(|s| format!("\"{}/scenes/{s}.toml\"", root.display()))
        .collect();
    let path = dir.join("quick.toml");
    std::fs::write(
        &path,
        format!(
            "{head}\n[sim]\nscenes = [{}]\nduration = 0.5\nvtu_every = {vtu_every}\n{extra}\n{}",
            scenes.join(", "),
            study.map_or(String::new(), |s| format!(
                "[study]\nfile = \"{}\"\n",
                s.display()
            ))
        ),
    )
    .unwrap();
    path
}

/// The width and height of a PNG file, from its IHDR chunk; panics if it is not a PNG.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    assert_eq!(&bytes[12..16], b"IHDR", "{}", path.display());
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

#[test]
fn default_pipeline_cleans_and_meshes_the_dirty_phantom_and_reruns_nothing() {
    let nape = tool("nape").unwrap();
    let out = tempfile::tempdir().unwrap();
    let pipelines = tempfile::tempdir().unwrap();
    let study = small_study(pipelines.path(), "[30, 60]");
    let pipeline = quick_pipeline(pipelines.path(), 6, "", Some(&study));
    let run = || {
        Command::new(&nape)
            .arg("run")
            .arg(&pipeline)
            .arg("--out")
            .arg(out.path())
            .output()
            .unwrap()
    };
    let first = run();
    let log = String::from_utf8_lossy(&first.stdout).into_owned()
        + &String::from_utf8_lossy(&first.stderr);
    assert!(first.status.success(), "{log}");
    for stage in STAGES {
        assert!(log.contains(&format!("{stage}: running")), "{log}");
    }

    let report: Vec<Value> = serde_json::from_str(
        &std::fs::read_to_string(out.path().join("clean/report.json")).unwrap(),
    )
    .unwrap();
    let manifest = nape_manifest::Manifest::load(&out.path().join("anatomy/manifest.toml"))
        .expect("phantom manifest");
    let bodies = manifest.bodies().len();
    assert_eq!(report.len(), bodies, "one cleaned surface per body");
    let mut repaired = 0;
    for e in &report {
        let what = e["output"].as_str().unwrap();
        for key in ["closed", "manifold", "oriented_outward"] {
            assert_eq!(e[key], true, "{what}: {key}");
        }
        assert!(e["volume_m3"].as_f64().unwrap() > 0.0, "{what}");
        // One component per merged part (the skull is cranium + face, the base eight bones).
        let parts = e["input"].as_array().map_or(1, Vec::len);
        assert_eq!(e["components"], parts, "{what}: components");
        assert_eq!(e["self_intersections"], 0, "{what}: self-intersections");
        let changed = e["changes"].as_array().unwrap().iter().any(|c| {
            c.as_object()
                .unwrap()
                .iter()
                .any(|(k, v)| k != "operation" && k != "input" && v.as_u64().is_some_and(|n| n > 0))
        });
        repaired += usize::from(changed);
    }
    assert!(repaired > 0, "the dirty phantom needed no repair at all");

    // The volume stage: <OUT>/volume/<body>.vtu (+ <body>.json) for every FE muscle of the
    // cleaned anatomy, each a valid mesh, listed in the volumes manifest.
    let cleaned = nape_manifest::Manifest::load(&out.path().join("clean/manifest.toml"))
        .expect("cleaned manifest");
    let muscles: Vec<String> = cleaned
        .mesh
        .iter()
        .filter(|m| m.role.kind() == nape_manifest::RoleKind::Muscle)
        .map(|m| m.file.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(muscles.len(), 8, "{muscles:?}");
    let volume = out.path().join("volume");
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(volume.join("report.json")).unwrap())
            .unwrap();
    let rows = summary["bodies"].as_array().unwrap();
    assert_eq!(rows.len(), muscles.len());
    let volumes_manifest = std::fs::read_to_string(volume.join("manifest.toml")).unwrap();
    for (name, row) in muscles.iter().zip(rows) {
        assert_eq!(row["body"], name.as_str());
        let vtu = std::fs::read(volume.join(format!("{name}.vtu"))).unwrap();
        assert!(vtu.starts_with(b"<?xml"), "{name}.vtu");
        let rep: Value = serde_json::from_str(
            &std::fs::read_to_string(volume.join(format!("{name}.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(rep["inverted_elements"], 0, "{name}");
        assert!(rep["min_scaled_jacobian"].as_f64().unwrap() > 0.0, "{name}");
        // Within a quarter of the paper's count (91 / 90 / 152 hexahedra, 3,497 tets).
        let paper = row["paper"]["elements"].as_i64().unwrap();
        let diff = row["difference_from_paper"].as_i64().unwrap();
        assert!(diff.abs() * 4 <= paper, "{name}: {}", row["elements"]);
        assert!(
            volumes_manifest.contains(&format!("name = \"{name}\"")),
            "{name} not in volume/manifest.toml"
        );
    }

    // The fit stage: the skin encloses every bone and muscle vertex of the neck region with
    // the clearance, and the skin binding reads the fitted skin.
    let fit: Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("fit/report.json")).unwrap())
            .unwrap();
    assert_eq!(fit["fit"]["passed"], true, "{fit}");
    assert_eq!(fit["fit"]["after"]["region_outside"], 0, "{fit}");
    assert!(out.path().join("fit/skin.obj").is_file());

    // The binding stages: soft constraints at both ends of every muscle, the neck's skin
    // bound, every anchor on the surface it was projected onto.
    let bind = out.path().join("bind");
    let read = |f: &str| -> Value {
        serde_json::from_str(&std::fs::read_to_string(bind.join(f)).unwrap()).unwrap()
    };
    let cr = read("constraints-report.json");
    assert_eq!(cr["missing_ends"].as_array().unwrap().len(), 0, "{cr}");
    assert_eq!(cr["muscles"].as_array().unwrap().len(), 8);
    assert!(cr["max_anchor_surface_error_m"].as_f64().unwrap() < 1e-9);
    let constraints = read("constraints.json");
    assert_eq!(constraints["stiffness_n_per_m"], 2.0e3);
    let sr = read("skin-report.json");
    let counts = &sr["counts"];
    let in_region = counts["in_region"].as_u64().unwrap();
    assert!(in_region > 1000, "{sr}");
    // A handful of region vertices may stay unbound (made static, listed with a reason).
    assert!(
        counts["unbound"].as_u64().unwrap() * 100 <= in_region,
        "{sr}"
    );
    assert_eq!(
        counts["bound"].as_u64().unwrap() + counts["unbound"].as_u64().unwrap(),
        in_region
    );
    assert!(counts["fem"].as_u64().unwrap() > 0 && counts["rigid"].as_u64().unwrap() > 0);
    assert!(
        sr["max_anchor_surface_error_m"].as_f64().unwrap() < 5e-4,
        "FE anchors sit on their cells' faces, within the quads' bulge"
    );
    assert!(
        sr["max_natural_outside"].as_f64().unwrap() < 1e-12,
        "every FE anchor inside its cell"
    );
    let skin = read("skin.json");
    assert_eq!(
        skin["vertices"].as_array().unwrap().len() as u64,
        counts["vertices"].as_u64().unwrap()
    );
    for f in ["skin.vtu", "constraints.vtu"] {
        assert!(bind.join(f).is_file(), "{f}");
    }

    // The bake and check stages: one model file with every part, and nape-check passes.
    let bake = read("../bake/report.json");
    let m = &bake["model"];
    assert_eq!(m["fe_bodies"], 8, "{m}");
    assert_eq!(m["bodies"], 13, "{m}");
    assert_eq!(m["joints"], 10, "{m}");
    assert_eq!(
        m["simulated_skin_vertices"], sr["counts"]["bound"],
        "every bound skin vertex is simulated"
    );
    for kind in ["epidermal", "connecting", "constraint", "crossed"] {
        assert!(m["springs"][kind].as_u64().unwrap() > 0, "{kind}: {m}");
    }
    let model = nape_format::read_file(&out.path().join("bake/model.nape")).unwrap();
    assert_eq!(model.fe_bodies.len(), 8);
    let check = read("../check/report.json");
    assert_eq!(check["ok"], true, "{}", check["violations"]);

    // Scene bakes and simulations: <OUT>/sim/<scene>/ with nape-sim's outputs, every run
    // complete, pruned below the full model.
    for scene in SCENES {
        let dir = out.path().join("sim").join(scene);
        for f in [
            "model.nape",
            "trajectory.mcap",
            "frames.pvd",
            "summary.json",
            "lbs.json",
            "motion.glb",
            "export.json",
        ] {
            assert!(dir.join(f).is_file(), "{scene}: {f}");
        }
        let export: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("export.json")).unwrap())
                .unwrap();
        assert_eq!(export["frames"], 16, "{scene}: 0.5 s at 30 fps");
        let summary: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(
            summary["failures"].as_array().unwrap().len(),
            0,
            "{scene}: {summary}"
        );
        assert_eq!(summary["steps"], 30, "{scene}: 0.5 s at 1/60 s");
        assert_eq!(summary["steps"], summary["steps_planned"], "{scene}");
        let pruned = nape_format::read_file(&dir.join("model.nape")).unwrap();
        assert!(
            pruned.skin.vertices.len() < model.skin.vertices.len(),
            "{scene}"
        );
    }

    // The report: HTML and Markdown naming every scene, with its frames and energy PNGs.
    let report = out.path().join("report");
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    let md = std::fs::read_to_string(report.join("index.md")).unwrap();
    for scene in SCENES {
        for (suffix, min_w) in [("frames", 2 * 320), ("energy", 600)] {
            let png = format!("{scene}-{suffix}.png");
            assert!(
                html.contains(&format!("src=\"{png}\"")),
                "{png} not in index.html"
            );
            assert!(md.contains(&format!("]({png})")), "{png} not in index.md");
            let (w, h) = png_size(&report.join(&png));
            assert!(w >= min_w && h > 200, "{png}: {w}x{h}");
        }
        assert!(md.contains(&format!("## {scene}\n")), "{scene} section");
    }
    for table in [
        "element counts beside the paper",
        "Binding",
        "Check",
        "Stage timings",
        "Physics against linear blend skinning",
    ] {
        assert!(md.contains(table), "{table} section missing");
    }
    assert!(
        md.contains("2 scenes simulated: 2 completed, 0 failed"),
        "{md}"
    );
    assert!(!md.contains("Could not read"), "{md}");
    // The viewer beside it (docs/report.md, "The viewer"), linked from index.html.
    assert!(html.contains("<a href=\"viewer.html\">"), "no viewer link");
    let viewer = std::fs::read_to_string(report.join("viewer.html")).unwrap();
    for scene in SCENES {
        assert!(
            viewer.contains(&format!("\"name\":\"{scene}\"")),
            "{scene} not in viewer.html"
        );
    }
    assert!(report.join("viewer-data/viewer.js").is_file());
    study_in_report(out.path(), &html, &md);

    let second = run();
    let log2 = String::from_utf8_lossy(&second.stdout).into_owned();
    assert!(second.status.success(), "{log2}");
    for stage in STAGES {
        assert!(log2.contains(&format!("{stage}: up to date")), "{log2}");
    }
    assert!(!log2.contains("running"), "{log2}");

    // --from study: the study and the report rerun, nothing else.
    let forced = Command::new(&nape)
        .arg("run")
        .arg(&pipeline)
        .arg("--out")
        .arg(out.path())
        .args(["--from", "study"])
        .output()
        .unwrap();
    let log_f = String::from_utf8_lossy(&forced.stdout).into_owned();
    assert!(forced.status.success(), "{log_f}");
    for stage in STAGES {
        let expected = match stage {
            "study" | "report" => "running (forced by --from)",
            _ => "up to date",
        };
        assert!(
            log_f.contains(&format!("{stage}: {expected}")),
            "{stage}: {log_f}"
        );
    }

    // One simulation parameter changed: only the simulations and the report rerun (the
    // exports are keyed by the recordings, which `vtu_every` leaves byte for byte the same;
    // the study steps the scene bakes, which a [sim] option does not change).
    quick_pipeline(pipelines.path(), 10, "", Some(&study));
    let third = run();
    let log3 = String::from_utf8_lossy(&third.stdout).into_owned()
        + &String::from_utf8_lossy(&third.stderr);
    assert!(third.status.success(), "{log3}");
    for stage in STAGES {
        let expected = if stage.starts_with("sim ") {
            "running (parameters changed"
        } else if stage == "report" {
            "running (inputs changed"
        } else {
            "up to date"
        };
        assert!(
            log3.contains(&format!("{stage}: {expected}")),
            "{stage}: {log3}"
        );
    }
    let pvd = std::fs::read_to_string(out.path().join("sim/flexion/frames.pvd")).unwrap();
    assert_eq!(
        pvd.matches("<DataSet").count(),
        4,
        "steps 0, 10, 20, 30: {pvd}"
    );

    // The study file changed: only the study and the report rerun.
    small_study(pipelines.path(), "[30, 60, 120]");
    let changed = run();
    let log5 = String::from_utf8_lossy(&changed.stdout).into_owned()
        + &String::from_utf8_lossy(&changed.stderr);
    assert!(changed.status.success(), "{log5}");
    for stage in STAGES {
        let expected = match stage {
            "study" | "report" => "running (inputs changed",
            _ => "up to date",
        };
        assert!(
            log5.contains(&format!("{stage}: {expected}")),
            "{stage}: {log5}"
        );
    }
    let errors = std::fs::read_to_string(out.path().join("study/error_vs_runtime.csv")).unwrap();
    assert!(errors.contains("be-120hz-n0-direct-pruned"), "{errors}");

    // A scene the runtime must fail: jaw-open under 2e6 m/s² of gravity, where the first
    // step reaches about 6 km/s, beyond the runtime's 100 m/s speed limit (the trapezoidal
    // rule used to serve here, then 2e4 m/s², until the bake left out the loosely held
    // fragments and then tied the muscles' pieces together). The pipeline still finishes
    // with the report, which shows the failure, and exits with 3.
    let crash = pipelines.path().join("crash");
    std::fs::create_dir_all(&crash).unwrap();
    let jaw = std::fs::read_to_string(workspace_root().join("pipelines/scenes/jaw-open.toml"))
        .unwrap()
        .replacen("\nduration = ", "\ngravity = \"2e6 m/s2\"\nduration = ", 1);
    assert!(jaw.contains("gravity = \"2e6 m/s2\""));
    std::fs::write(crash.join("jaw-open.toml"), jaw).unwrap();
    let text = std::fs::read_to_string(quick_pipeline(pipelines.path(), 10, "", None)).unwrap();
    let root_jaw = format!(
        "\"{}\"",
        workspace_root()
            .join("pipelines/scenes/jaw-open.toml")
            .display()
    );
    assert!(text.contains(&root_jaw));
    std::fs::write(
        &pipeline,
        text.replace(
            &root_jaw,
            &format!("\"{}\"", crash.join("jaw-open.toml").display()),
        ),
    )
    .unwrap();
    let fourth = run();
    let log4 = String::from_utf8_lossy(&fourth.stdout).into_owned()
        + &String::from_utf8_lossy(&fourth.stderr);
    let md = std::fs::read_to_string(report.join("index.md")).unwrap();
    let mut failed = 0;
    for scene in SCENES {
        let summary: Value = serde_json::from_str(
            &std::fs::read_to_string(out.path().join("sim").join(scene).join("summary.json"))
                .unwrap(),
        )
        .unwrap();
        if summary["failures"].as_array().unwrap().is_empty() {
            continue;
        }
        failed += 1;
        assert!(
            log4.contains(&format!("sim {scene}: simulation failed")),
            "{log4}"
        );
        assert!(
            md.contains(&format!("Simulation of {scene} failed at step")),
            "{md}"
        );
        assert!(report.join(format!("{scene}-frames.png")).is_file());
        assert!(
            log4.contains(&format!("export {scene}: running")),
            "a failed run is exported too: {log4}"
        );
    }
    assert_eq!(failed, 1, "only the crash scene fails: {log4}");
    assert_eq!(fourth.status.code(), Some(3), "{log4}");
    assert!(log4.contains("report: running"), "{log4}");
}

/// A CSV file as a header and rows.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut reader =
        csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header = reader
        .headers()
        .unwrap()
        .iter()
        .map(str::to_string)
        .collect();
    let rows = reader
        .records()
        .map(|r| r.unwrap().iter().map(str::to_string).collect())
        .collect();
    (header, rows)
}

/// The study's section of the report: the error plot of the studied scene, and the stability
/// counts per integrator and the failing cases as `stability.csv` has them.
fn study_in_report(out: &Path, html: &str, md: &str) {
    let report = out.join("report");
    let png = "study-jaw-open.png";
    assert!(
        html.contains(&format!("src=\"{png}\"")),
        "{png} not in index.html"
    );
    assert!(md.contains(&format!("]({png})")), "{png} not in index.md");
    let (w, h) = png_size(&report.join(png));
    assert!(w >= 600 && h >= 400, "{png}: {w}x{h}");
    let (errors_head, errors) = read_csv(&out.join("study/error_vs_runtime.csv"));
    let col = |head: &[String], name: &str| head.iter().position(|c| c == name).unwrap();
    let setting = col(&errors_head, "setting");
    // 2 rates x 2 Newton counts, and the reference.
    assert_eq!(errors.len(), 5, "{errors:?}");
    let default = errors
        .iter()
        .find(|r| r[col(&errors_head, "default")] == "true")
        .unwrap();
    assert!(
        md.contains(&format!("| {} | 1/60 | backward-euler |", default[setting])),
        "the default row is in the table: {md}"
    );

    let (head, rows) = read_csv(&out.join("study/stability.csv"));
    let (integrator, verdict, case) = (
        col(&head, "integrator"),
        col(&head, "verdict"),
        col(&head, "case"),
    );
    for name in ["backward-euler", "newmark", "bdf2"] {
        let mine: Vec<&Vec<String>> = rows.iter().filter(|r| r[integrator] == name).collect();
        assert!(mine.len() >= 40, "{name}: {} cases", mine.len());
        let n = |v: &str| mine.iter().filter(|r| r[verdict] == v).count();
        let line = format!(
            "| {name} | {} | {} | {} | {} | {} |",
            mine.len(),
            n("stable"),
            n("flagged-by-runtime"),
            n("silent-failure"),
            n("not-applicable")
        );
        assert!(md.contains(&line), "{line} not in the report: {md}");
    }
    for r in rows
        .iter()
        .filter(|r| ["flagged-by-runtime", "silent-failure"].contains(&r[verdict].as_str()))
    {
        let line = format!("| {} | {} | {} |", r[case], r[integrator], r[verdict]);
        assert!(md.contains(&line), "failing case {line} not listed: {md}");
    }
}

#[test]
fn dry_run_explains_and_runs_nothing() {
    let nape = tool("nape").unwrap();
    let out = tempfile::tempdir().unwrap();
    let o = Command::new(&nape)
        .arg("run")
        .arg(workspace_root().join("pipelines/default.toml"))
        .arg("--out")
        .arg(out.path())
        .arg("--dry-run")
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{log}");
    assert!(log.contains("would run (never run)"), "{log}");
    assert!(
        std::fs::read_dir(out.path()).unwrap().next().is_none(),
        "dry run wrote files"
    );
}
