//! Pipeline files (`pipelines/*.toml`) and the stage graph they expand to.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Deserialize;

/// A pipeline file: where the anatomy comes from and the parameters of each stage.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pipeline {
    /// Name and description.
    pub pipeline: Meta,
    /// Where the anatomy comes from.
    pub anatomy: AnatomySource,
    /// Parameters of the clean stage.
    #[serde(default)]
    pub clean: CleanStage,
    /// Parameters of the fit stage.
    #[serde(default)]
    pub fit: FitStage,
    /// Parameters of the volume stage.
    #[serde(default)]
    pub volume: VolumeStage,
    /// Parameters of the constraints stage.
    #[serde(default)]
    pub constraints: ConstraintsStage,
    /// Parameters of the skin-binding stage.
    #[serde(default)]
    pub skin: SkinStage,
    /// Parameters of the bake stage, read by `nape-bake` itself from the pipeline file
    /// (docs/baked-format.md, "Baking"); `tables` names an input directory.
    #[serde(default)]
    pub bake: toml::Table,
    /// The scenes to simulate and how (the scene-bake and sim stages).
    #[serde(default)]
    pub sim: SimStage,
    /// The study stage (`nape-study` on this run's bakes), if any.
    pub study: Option<StudyStage>,
    /// Parameters of the report stage.
    #[serde(default)]
    pub report: ReportStage,
}

/// Name and description of a pipeline.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Meta {
    /// Short name.
    pub name: String,
    /// One line on what it is for.
    #[serde(default)]
    pub description: String,
}

/// Where the anatomy comes from: the procedural phantom or a directory with a manifest.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnatomySource {
    /// Generate the phantom with these options.
    pub phantom: Option<PhantomStage>,
    /// Read an anatomy directory (relative to the pipeline file); `--anatomy` overrides it.
    pub dir: Option<PathBuf>,
}

/// Options of the phantom stage.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhantomStage {
    /// Mesh density level.
    #[serde(default = "default_resolution")]
    pub resolution: u32,
    /// Variation seed.
    #[serde(default)]
    pub seed: u64,
    /// Inject real-data dirt.
    #[serde(default)]
    pub dirty: bool,
}

fn default_resolution() -> u32 {
    2
}

/// Options of the clean stage.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CleanStage {
    /// A `nape-clean` profile TOML, relative to the pipeline file.
    pub profile: Option<PathBuf>,
}

/// Options of the fit stage (`nape-bind fit`): registers the cleaned skin to the anatomy and
/// pushes the neck out until it encloses every bone and muscle with a clearance.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitStage {
    /// Landmark file, relative to the pipeline file; without it the skin is only
    /// axis-mapped, refined and checked.
    pub landmarks: Option<PathBuf>,
    /// Skin axes onto anatomy axes (e.g. `x,-z,y`); overrides the landmark file's.
    pub axes: Option<String>,
    /// Landmark fit model: `rigid`, `similarity` (default) or `affine`.
    pub model: Option<String>,
    /// Minimum depth of anatomy inside the skin, with a unit (default 2mm).
    pub clearance: Option<String>,
    /// Neck region growth at full refinement weight, with a unit (default 10mm).
    pub margin: Option<String>,
    /// Length over which the refinement fades out, with a unit (default 40mm).
    pub falloff: Option<String>,
}

/// Options of the volume stage.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VolumeStage {
    /// A `nape-volume anatomy` profile TOML (per-role method and parameters), relative to the
    /// pipeline file; the paper's settings otherwise.
    pub profile: Option<PathBuf>,
}

/// Options of the constraints stage (`nape-bind constraints`).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstraintsStage {
    /// Attachment table, relative to the pipeline file (default: nape's).
    pub attachments: Option<PathBuf>,
    /// Region selector files, relative to the pipeline file.
    #[serde(default)]
    pub select: Vec<PathBuf>,
}

/// Options of the skin-binding stage (`nape-bind skin`).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkinStage {
    /// Reach, with a unit (default 40mm).
    pub max_distance: Option<String>,
    /// Muscle preference, with a unit (default 5mm).
    pub muscle_preference: Option<String>,
}

/// Options of the simulation stages: which scenes, and `nape-sim`'s options for all of them
/// (docs/simulation.md). Each scene is baked pruned (`nape-bake --scene`, stage `scene`) and
/// simulated (`nape-sim`, stage `sim`) into `<OUT>/sim/<scene>/`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimStage {
    /// Scenes: a name (`flexion`: `scenes/flexion.toml` beside the pipeline file) or a path
    /// to a scene file ending in `.toml`, relative to the pipeline file. None: no simulation.
    #[serde(default)]
    pub scenes: Vec<String>,
    /// Time step, s (default 1/60).
    pub dt: Option<f64>,
    /// `backward-euler` (default), `newmark` or `bdf2` (nape-sim's `--integrator`).
    pub integrator: Option<String>,
    /// A VTU frame every N steps (default 10); the report renders these frames.
    pub vtu_every: Option<usize>,
    /// An MCAP frame every N steps (default 1).
    pub mcap_every: Option<usize>,
    /// Simulated duration of every scene, s, replacing each scene's own.
    pub duration: Option<f64>,
    /// Inverted FE elements tolerated after a step before a run counts as failed (default 0).
    pub max_inverted: Option<usize>,
    /// Threads for the factorization (default 1).
    pub threads: Option<usize>,
}

/// Options of the study stage: `nape-study <file> --artifacts <OUT> --out <OUT>/study
/// [--quick]` studies this run's scene bakes (docs/study.md).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyStage {
    /// The study file (`studies/quick.toml`), relative to the pipeline file; its scenes must
    /// be among `[sim] scenes`.
    pub file: PathBuf,
    /// Apply the study's `[quick]` table.
    #[serde(default)]
    pub quick: bool,
}

/// Options of the report stage (`nape-report`).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportStage {
    /// Width of one rendered view, pixels (default 320).
    pub view_width: Option<u32>,
}

/// What a stage's failing tool means for the pipeline.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum OnFailure {
    /// The pipeline stops with the stage's message.
    Stop,
    /// A simulation: when the tool failed but wrote this `summary.json` naming its failures,
    /// the run is recorded as a failed simulation and the pipeline goes on (the report shows
    /// it and `nape run` exits with 3 at the end); any other failure stops the pipeline.
    SimulationSummary(PathBuf),
}

/// One stage to run: a tool, its arguments, what it reads and where it writes.
#[derive(Clone, Debug)]
pub struct Stage {
    /// Stage name (`anatomy`, `clean`, ...), also its output folder.
    pub name: &'static str,
    /// The instance of a stage that runs once per scene (`scene`, `sim`): the scene's name.
    pub instance: Option<String>,
    /// The tool binary's name.
    pub tool: &'static str,
    /// Arguments (paths already resolved).
    pub args: Vec<String>,
    /// Files and directories whose contents key the stage (besides arguments and the tool).
    pub inputs: Vec<PathBuf>,
    /// The stage's output directory.
    pub out_dir: PathBuf,
    /// The files (or directories) the stage owns in `out_dir` when it shares the directory
    /// with other stages; empty when it owns the whole directory.
    pub outputs: Vec<PathBuf>,
    /// Parameters that key the stage besides its arguments: the sections of the pipeline
    /// file the tool reads, when it is given the whole file (so that editing another section
    /// does not rerun it).
    pub params: Vec<String>,
    /// What the tool failing means.
    pub on_failure: OnFailure,
}

impl Stage {
    /// A stage with no instance, no extra parameters, that stops the pipeline when it fails.
    fn new(
        name: &'static str,
        tool: &'static str,
        args: Vec<String>,
        inputs: Vec<PathBuf>,
        out_dir: PathBuf,
    ) -> Stage {
        Stage {
            name,
            instance: None,
            tool,
            args,
            inputs,
            out_dir,
            outputs: Vec::new(),
            params: Vec::new(),
            on_failure: OnFailure::Stop,
        }
    }

    /// `name` or `name instance`: how the stage is shown and its log is named.
    pub fn id(&self) -> String {
        match &self.instance {
            Some(i) => format!("{} {i}", self.name),
            None => self.name.to_string(),
        }
    }
}

/// Every stage name, in order. `scene`, `sim` and `export` run once per scene of `[sim]
/// scenes`; the study stage (error against run time, stability; only with `[study]`) reads
/// the scene bakes in `<OUT>/sim/` and writes `<OUT>/study/`, which the report then reads.
pub const STAGES: [&str; 13] = [
    "anatomy",
    "clean",
    "fit",
    "volume",
    "constraints",
    "skin",
    "bake",
    "check",
    "scene",
    "sim",
    "export",
    "study",
    "report",
];

/// The layers the `export` stage writes into `motion.glb` (everything the viewer toggles).
pub const EXPORT_LAYERS: &str = "skin,bones,muscles,springs";

/// What every stage builder needs: where relative paths in the pipeline file start, and the
/// output root.
struct Paths<'a> {
    /// The pipeline file's directory.
    base: &'a Path,
    /// The output root (`--out`).
    out: &'a Path,
}

impl Paths<'_> {
    /// A path from the pipeline file, relative to the file.
    fn resolve(&self, p: &Path) -> PathBuf {
        self.base.join(p)
    }
}

impl Pipeline {
    /// Reads a pipeline file.
    pub fn load(path: &Path) -> Result<Pipeline> {
        let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
        let p: Pipeline =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        if p.anatomy.phantom.is_some() == p.anatomy.dir.is_some() {
            bail!(
                "{}: [anatomy] needs exactly one of `phantom` or `dir`",
                path.display()
            );
        }
        Ok(p)
    }

    /// Expands the pipeline into its stages, in order; each stage reads the output
    /// directory of the one before it. `anatomy_override` replaces `[anatomy] dir`.
    pub fn stages(
        &self,
        pipeline_path: &Path,
        anatomy_override: Option<&Path>,
        out: &Path,
    ) -> Result<Vec<Stage>> {
        let cx = Paths {
            base: pipeline_path.parent().unwrap_or(Path::new(".")),
            out,
        };
        let mut stages = Vec::new();
        let anatomy_dir = match (&self.anatomy.phantom, anatomy_override, &self.anatomy.dir) {
            (_, Some(dir), _) => dir.to_path_buf(),
            (Some(ph), None, _) => {
                let stage = phantom_stage(&cx, ph);
                let dir = stage.out_dir.clone();
                stages.push(stage);
                dir
            }
            (None, None, Some(dir)) => cx.resolve(dir),
            (None, None, None) => bail!("{}: no anatomy source", pipeline_path.display()),
        };
        let clean = self.clean_stage(&cx, &anatomy_dir);
        let fit = self.fit_stage(&cx, &clean.out_dir);
        let volume = self.volume_stage(&cx, &clean.out_dir);
        let constraints = self.constraints_stage(&cx, &clean.out_dir, &volume.out_dir);
        let skin = self.skin_stage(&cx, &clean.out_dir, &fit.out_dir, &volume.out_dir);
        let bake = self.bake_stage(&cx, pipeline_path, [&clean, &fit, &volume, &skin]);
        let check = check_stage(&cx, &bake.out_dir);
        let scenes = self.scene_files(pipeline_path, &cx)?;
        let scene_bakes: Vec<Stage> = scenes
            .iter()
            .map(|(name, file)| self.scene_bake_stage(&cx, pipeline_path, &bake, name, file))
            .collect();
        let sims: Vec<Stage> = scenes
            .iter()
            .zip(&scene_bakes)
            .map(|((name, file), baked)| self.sim_stage(name, file, baked))
            .collect();
        let exports: Vec<Stage> = sims.iter().map(export_stage).collect();
        let study = match &self.study {
            Some(s) => Some(study_stage(&cx, pipeline_path, s, &bake, &scene_bakes)?),
            None => None,
        };
        let report = self.report_stage(
            &cx,
            [&volume, &constraints, &skin, &bake, &check],
            &sims,
            &exports,
            study.as_ref(),
        );
        stages.extend([clean, fit, volume, constraints, skin, bake, check]);
        stages.extend(scene_bakes);
        stages.extend(sims);
        stages.extend(exports);
        stages.extend(study);
        stages.push(report);
        debug_assert!(stages.iter().all(|s| STAGES.contains(&s.name)));
        Ok(stages)
    }

    /// The pipeline's `[pipeline]` and `[bake]` sections, the part of the file `nape-bake`
    /// reads: they key the bake stages instead of the whole file.
    fn bake_params(&self) -> Vec<String> {
        let bake = toml::to_string(&self.bake).unwrap_or_default();
        vec![format!("[pipeline] name = {:?}", self.pipeline.name), bake]
    }

    /// The tables directory `[bake] tables` names, if any.
    fn bake_tables(&self, cx: &Paths<'_>) -> Option<PathBuf> {
        let tables = self.bake.get("tables").and_then(|t| t.as_str())?;
        Some(cx.resolve(Path::new(tables)))
    }

    /// `[sim] scenes` as (name, file): a bare name is `scenes/<name>.toml` beside the
    /// pipeline file; names must be unique (each is a directory of `<OUT>/sim/`).
    fn scene_files(&self, pipeline_path: &Path, cx: &Paths<'_>) -> Result<Vec<(String, PathBuf)>> {
        let mut out: Vec<(String, PathBuf)> = Vec::new();
        for entry in &self.sim.scenes {
            let (name, file) = if entry.ends_with(".toml") {
                let file = cx.resolve(Path::new(entry));
                let name = file
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default();
                (name, file)
            } else {
                (
                    entry.clone(),
                    cx.resolve(&Path::new("scenes").join(format!("{entry}.toml"))),
                )
            };
            if name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.') {
                bail!(
                    "{}: [sim] scenes: {entry:?} is not a scene name or file",
                    pipeline_path.display()
                );
            }
            if out.iter().any(|(n, _)| *n == name) {
                bail!(
                    "{}: [sim] scenes: {name:?} is listed twice",
                    pipeline_path.display()
                );
            }
            out.push((name, file));
        }
        Ok(out)
    }

    /// `nape-bake --pipeline <P> --artifacts <OUT> --scene <S> --out <OUT>/sim/<scene>/model.nape
    /// --report <OUT>/sim/<scene>/bake-report.json`: the model pruned to what the scene moves
    /// and looks at (docs/scenes.md). Keyed by the scene file, the `[bake]` section and the
    /// full bake, whose provenance hashes every artifact the scene bake reads.
    fn scene_bake_stage(
        &self,
        cx: &Paths<'_>,
        pipeline_path: &Path,
        bake: &Stage,
        name: &str,
        scene: &Path,
    ) -> Stage {
        let out_dir = cx.out.join("sim").join(name);
        let outputs = ["model.nape", "bake-report.json"]
            .map(|f| out_dir.join(f))
            .to_vec();
        let args = vec![
            "--pipeline".into(),
            path_arg(pipeline_path),
            "--artifacts".into(),
            path_arg(cx.out),
            "--scene".into(),
            path_arg(scene),
            "--out".into(),
            path_arg(&outputs[0]),
            "--report".into(),
            path_arg(&outputs[1]),
        ];
        let mut inputs = vec![scene.to_path_buf(), bake.out_dir.clone()];
        inputs.extend(self.bake_tables(cx));
        Stage {
            instance: Some(name.to_string()),
            outputs,
            params: self.bake_params(),
            ..Stage::new("scene", "nape-bake", args, inputs, out_dir)
        }
    }

    /// `nape-sim <OUT>/sim/<scene>/model.nape --scene <S> --out <OUT>/sim/<scene> [options]
    /// --quiet`: `trajectory.mcap`, `frames.pvd` with `frames/`, `summary.json`, `lbs.json`,
    /// `lbs.md`. A run the runtime fails is recorded, not fatal (`OnFailure`).
    fn sim_stage(&self, name: &str, scene: &Path, baked: &Stage) -> Stage {
        let out_dir = baked.out_dir.clone();
        let model = baked.outputs[0].clone();
        let mut args = vec![
            path_arg(&model),
            "--scene".into(),
            path_arg(scene),
            "--out".into(),
            path_arg(&out_dir),
            "--quiet".into(),
        ];
        let s = &self.sim;
        let options: [(&str, Option<String>); 7] = [
            ("--dt", s.dt.map(|v| v.to_string())),
            ("--integrator", s.integrator.clone()),
            ("--vtu-every", s.vtu_every.map(|v| v.to_string())),
            ("--mcap-every", s.mcap_every.map(|v| v.to_string())),
            ("--duration", s.duration.map(|v| v.to_string())),
            ("--max-inverted", s.max_inverted.map(|v| v.to_string())),
            ("--threads", s.threads.map(|v| v.to_string())),
        ];
        for (flag, value) in options {
            if let Some(v) = value {
                args.extend([flag.into(), v]);
            }
        }
        let outputs = [
            "trajectory.mcap",
            "frames.pvd",
            "frames",
            "summary.json",
            "lbs.json",
            "lbs.md",
        ]
        .map(|f| out_dir.join(f))
        .to_vec();
        let summary = out_dir.join("summary.json");
        Stage {
            instance: Some(name.to_string()),
            outputs,
            on_failure: OnFailure::SimulationSummary(summary),
            ..Stage::new(
                "sim",
                "nape-sim",
                args,
                vec![model, scene.to_path_buf()],
                out_dir,
            )
        }
    }

    /// `nape-report --artifacts <OUT> --out <OUT>/report --scene <name>... [--view-width W]
    /// [--study <OUT>/study]`: keyed by the small files it reads (reports, summaries, the
    /// `.pvd` indexes, the study's CSVs and the stage timings) and by each scene's
    /// `motion.glb`, which the viewer embeds; the MCAP and VTU files it also reads are named
    /// by `summary.json` and `frames.pvd`, which change whenever a simulation reruns.
    fn report_stage(
        &self,
        cx: &Paths<'_>,
        reads: [&Stage; 5],
        sims: &[Stage],
        exports: &[Stage],
        study: Option<&Stage>,
    ) -> Stage {
        let out_dir = cx.out.join("report");
        let mut args = vec![
            "--artifacts".into(),
            path_arg(cx.out),
            "--out".into(),
            path_arg(&out_dir),
        ];
        for sim in sims {
            args.extend(["--scene".into(), sim.instance.clone().unwrap_or_default()]);
        }
        if let Some(w) = self.report.view_width {
            args.extend(["--view-width".into(), w.to_string()]);
        }
        let [volume, constraints, skin, bake, check] = reads;
        let mut inputs = vec![
            volume.out_dir.join("report.json"),
            constraints.outputs[2].clone(),
            skin.outputs[2].clone(),
            bake.out_dir.join("report.json"),
            check.out_dir.join("report.json"),
            cx.out.join("clean").join("manifest.toml"),
            cx.out.join("logs").join(crate::runner::TIMINGS),
        ];
        for sim in sims {
            inputs.extend(["summary.json", "frames.pvd", "lbs.json"].map(|f| sim.out_dir.join(f)));
        }
        inputs.extend(exports.iter().map(|e| e.outputs[0].clone()));
        if let Some(study) = study {
            args.extend(["--study".into(), path_arg(&study.out_dir)]);
            inputs.extend(STUDY_TABLES.map(|f| study.out_dir.join(f)));
        }
        Stage::new("report", "nape-report", args, inputs, out_dir)
    }

    /// `nape-clean --anatomy <anatomy> --out <OUT>/clean [--profile P]`.
    fn clean_stage(&self, cx: &Paths<'_>, anatomy_dir: &Path) -> Stage {
        let out_dir = cx.out.join("clean");
        let mut args = vec![
            "--anatomy".into(),
            path_arg(anatomy_dir),
            "--out".into(),
            path_arg(&out_dir),
        ];
        let mut inputs = vec![anatomy_dir.to_path_buf()];
        if let Some(profile) = &self.clean.profile {
            let profile = cx.resolve(profile);
            args.extend(["--profile".into(), path_arg(&profile)]);
            inputs.push(profile);
        }
        Stage {
            name: "clean",
            instance: None,
            params: Vec::new(),
            on_failure: OnFailure::Stop,
            tool: "nape-clean",
            args,
            inputs,
            out_dir,
            outputs: Vec::new(),
        }
    }

    /// `nape-bind fit --skin <clean>/skin.obj --anatomy <clean>/manifest.toml --out
    /// <OUT>/fit/skin.obj --report <OUT>/fit/report.json [--landmarks F] [...]`.
    fn fit_stage(&self, cx: &Paths<'_>, clean_dir: &Path) -> Stage {
        let out_dir = cx.out.join("fit");
        let mut args = vec![
            "fit".into(),
            "--skin".into(),
            path_arg(&clean_dir.join("skin.obj")),
            "--anatomy".into(),
            path_arg(&clean_dir.join("manifest.toml")),
            "--out".into(),
            path_arg(&out_dir.join("skin.obj")),
            "--report".into(),
            path_arg(&out_dir.join("report.json")),
        ];
        let mut inputs = vec![clean_dir.to_path_buf()];
        if let Some(landmarks) = &self.fit.landmarks {
            let landmarks = cx.resolve(landmarks);
            args.extend(["--landmarks".into(), path_arg(&landmarks)]);
            inputs.push(landmarks);
        }
        for (flag, value) in [
            ("--axes", &self.fit.axes),
            ("--model", &self.fit.model),
            ("--clearance", &self.fit.clearance),
            ("--margin", &self.fit.margin),
            ("--falloff", &self.fit.falloff),
        ] {
            if let Some(v) = value {
                args.extend([flag.into(), v.clone()]);
            }
        }
        Stage {
            name: "fit",
            instance: None,
            params: Vec::new(),
            on_failure: OnFailure::Stop,
            tool: "nape-bind",
            args,
            inputs,
            out_dir,
            outputs: Vec::new(),
        }
    }

    /// `nape-volume anatomy --anatomy <clean>/manifest.toml --out <OUT>/volume [--profile P]`.
    fn volume_stage(&self, cx: &Paths<'_>, clean_dir: &Path) -> Stage {
        let out_dir = cx.out.join("volume");
        let mut args = vec![
            "anatomy".into(),
            "--anatomy".into(),
            path_arg(&clean_dir.join("manifest.toml")),
            "--out".into(),
            path_arg(&out_dir),
        ];
        let mut inputs = vec![clean_dir.to_path_buf()];
        if let Some(profile) = &self.volume.profile {
            let profile = cx.resolve(profile);
            args.extend(["--profile".into(), path_arg(&profile)]);
            inputs.push(profile);
        }
        Stage {
            name: "volume",
            instance: None,
            params: Vec::new(),
            on_failure: OnFailure::Stop,
            tool: "nape-volume",
            args,
            inputs,
            out_dir,
            outputs: Vec::new(),
        }
    }

    fn constraints_stage(&self, cx: &Paths<'_>, clean_dir: &Path, volume_dir: &Path) -> Stage {
        let out_dir = cx.out.join("bind");
        let outputs = [
            "constraints.json",
            "constraints.vtu",
            "constraints-report.json",
        ]
        .map(|f| out_dir.join(f))
        .to_vec();
        let mut args = vec![
            "constraints".into(),
            "--anatomy".into(),
            path_arg(&clean_dir.join("manifest.toml")),
            "--volumes".into(),
            path_arg(volume_dir),
            "--out".into(),
            path_arg(&outputs[0]),
            "--report".into(),
            path_arg(&outputs[2]),
        ];
        let mut inputs = vec![clean_dir.to_path_buf(), volume_dir.to_path_buf()];
        if let Some(a) = &self.constraints.attachments {
            let a = cx.resolve(a);
            args.extend(["--attachments".into(), path_arg(&a)]);
            inputs.push(a);
        }
        for sel in &self.constraints.select {
            let sel = cx.resolve(sel);
            args.extend(["--select".into(), path_arg(&sel)]);
            inputs.push(sel);
        }
        Stage {
            name: "constraints",
            instance: None,
            params: Vec::new(),
            on_failure: OnFailure::Stop,
            tool: "nape-bind",
            args,
            inputs,
            out_dir,
            outputs,
        }
    }

    fn skin_stage(
        &self,
        cx: &Paths<'_>,
        clean_dir: &Path,
        fit_dir: &Path,
        volume_dir: &Path,
    ) -> Stage {
        let out_dir = cx.out.join("bind");
        let outputs = ["skin.json", "skin.vtu", "skin-report.json"]
            .map(|f| out_dir.join(f))
            .to_vec();
        let mut args = vec![
            "skin".into(),
            "--skin".into(),
            path_arg(&fit_dir.join("skin.obj")),
            "--anatomy".into(),
            path_arg(&clean_dir.join("manifest.toml")),
            "--volumes".into(),
            path_arg(volume_dir),
            "--out".into(),
            path_arg(&outputs[0]),
            "--report".into(),
            path_arg(&outputs[2]),
        ];
        for (flag, value) in [
            ("--max-distance", &self.skin.max_distance),
            ("--muscle-preference", &self.skin.muscle_preference),
        ] {
            if let Some(v) = value {
                args.extend([flag.into(), v.clone()]);
            }
        }
        Stage {
            name: "skin",
            instance: None,
            params: Vec::new(),
            on_failure: OnFailure::Stop,
            tool: "nape-bind",
            args,
            inputs: vec![
                clean_dir.to_path_buf(),
                fit_dir.to_path_buf(),
                volume_dir.to_path_buf(),
            ],
            out_dir,
            outputs,
        }
    }
}

impl Pipeline {
    /// `nape-bake --pipeline <P> --artifacts <OUT> --out <OUT>/bake/model.nape --report
    /// <OUT>/bake/report.json`: keyed by the pipeline file's `[pipeline]` name and `[bake]`
    /// section (not the whole file: a `[sim]` change must not rebake; the model's provenance
    /// keeps the hash of the file it was baked from), the tables directory if it names one,
    /// and the outputs of the stages it reads.
    fn bake_stage(&self, cx: &Paths<'_>, pipeline_path: &Path, reads: [&Stage; 4]) -> Stage {
        let out_dir = cx.out.join("bake");
        let args = vec![
            "--pipeline".into(),
            path_arg(pipeline_path),
            "--artifacts".into(),
            path_arg(cx.out),
            "--out".into(),
            path_arg(&out_dir.join("model.nape")),
            "--report".into(),
            path_arg(&out_dir.join("report.json")),
        ];
        let mut inputs: Vec<PathBuf> = reads.iter().map(|s| s.out_dir.clone()).collect();
        inputs.dedup();
        inputs.extend(self.bake_tables(cx));
        Stage {
            name: "bake",
            instance: None,
            params: self.bake_params(),
            on_failure: OnFailure::Stop,
            tool: "nape-bake",
            args,
            inputs,
            out_dir,
            outputs: Vec::new(),
        }
    }
}

/// `nape-check <OUT>/bake/model.nape --report <OUT>/check/report.json`: fails the pipeline
/// when the baked model breaks an invariant.
/// `nape-export <OUT>/sim/<scene>/trajectory.mcap --model <OUT>/sim/<scene>/model.nape --out
/// <OUT>/sim/<scene>/motion.glb --layers skin,bones,muscles,springs --report
/// <OUT>/sim/<scene>/export.json` (docs/export.md), keyed by the recording and the model; it
/// shares the scene's directory, owning `motion.glb` and `export.json`.
fn export_stage(sim: &Stage) -> Stage {
    let dir = sim.out_dir.clone();
    let (trajectory, model) = (dir.join("trajectory.mcap"), dir.join("model.nape"));
    let outputs = vec![dir.join("motion.glb"), dir.join("export.json")];
    let args = vec![
        path_arg(&trajectory),
        "--model".into(),
        path_arg(&model),
        "--out".into(),
        path_arg(&outputs[0]),
        "--layers".into(),
        EXPORT_LAYERS.into(),
        "--report".into(),
        path_arg(&outputs[1]),
    ];
    Stage {
        instance: sim.instance.clone(),
        outputs,
        ..Stage::new("export", "nape-export", args, vec![trajectory, model], dir)
    }
}

fn check_stage(cx: &Paths<'_>, bake_dir: &Path) -> Stage {
    let out_dir = cx.out.join("check");
    Stage {
        name: "check",
        instance: None,
        params: Vec::new(),
        on_failure: OnFailure::Stop,
        tool: "nape-check",
        args: vec![
            path_arg(&bake_dir.join("model.nape")),
            "--report".into(),
            path_arg(&out_dir.join("report.json")),
        ],
        inputs: vec![bake_dir.to_path_buf()],
        out_dir,
        outputs: Vec::new(),
    }
}

/// The study outputs the report reads.
const STUDY_TABLES: [&str; 2] = ["error_vs_runtime.csv", "stability.csv"];

/// `nape-study <file> --artifacts <OUT> --out <OUT>/study [--quick]`: the study's sweep and
/// stability grid on this run's scene bakes. Keyed by the study file, its scene files and
/// the bakes it reads (each study scene's `<OUT>/sim/<scene>/model.nape`, the full
/// `<OUT>/bake/model.nape`), not by the simulations: a `[sim]` option changes none of them.
fn study_stage(
    cx: &Paths<'_>,
    pipeline_path: &Path,
    study: &StudyStage,
    bake: &Stage,
    scene_bakes: &[Stage],
) -> Result<Stage> {
    let file = cx.resolve(&study.file);
    let out_dir = cx.out.join("study");
    let mut inputs = vec![file.clone(), bake.out_dir.join("model.nape")];
    for (name, scene_file) in study_scenes(&file, study.quick)? {
        let Some(baked) = scene_bakes
            .iter()
            .find(|s| s.instance.as_deref() == Some(name.as_str()))
        else {
            bail!(
                "{}: [study] {}: scene {name:?} is not one of [sim] scenes (the study steps \
                 the pipeline's scene bakes)",
                pipeline_path.display(),
                file.display()
            );
        };
        inputs.extend([baked.outputs[0].clone(), scene_file]);
    }
    let mut args = vec![
        path_arg(&file),
        "--artifacts".into(),
        path_arg(cx.out),
        "--out".into(),
        path_arg(&out_dir),
    ];
    if study.quick {
        args.push("--quick".into());
    }
    Ok(Stage::new("study", "nape-study", args, inputs, out_dir))
}

/// The scenes a study file steps, as (name, file): `[error] scenes`, or `[quick] scenes`
/// under `quick` when it has them; a bare name is `../scenes/<name>.toml` from the study
/// file, a `.toml` entry a path relative to it (as `nape-study` reads them).
fn study_scenes(file: &Path, quick: bool) -> Result<Vec<(String, PathBuf)>> {
    let text = std::fs::read_to_string(file).with_context(|| format!("{}", file.display()))?;
    let t: toml::Table =
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
    let list = |section: &str| t.get(section).and_then(|s| s.get("scenes"));
    let scenes = match (quick, list("quick")) {
        (true, Some(q)) => q,
        _ => list("error").with_context(|| format!("{}: no [error] scenes", file.display()))?,
    };
    let base = file.parent().unwrap_or(Path::new("."));
    let Some(scenes) = scenes.as_array() else {
        bail!("{}: scenes must be a list of names", file.display());
    };
    scenes
        .iter()
        .map(|s| {
            let s = s
                .as_str()
                .with_context(|| format!("{}: scenes must be a list of names", file.display()))?;
            Ok(if s.ends_with(".toml") {
                let p = base.join(s);
                let name = p
                    .file_stem()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .into_owned();
                (name, p)
            } else {
                (
                    s.to_string(),
                    base.join("../scenes").join(format!("{s}.toml")),
                )
            })
        })
        .collect()
}

/// `nape-phantom --out <OUT>/anatomy --resolution N --seed S [--dirty]`.
fn phantom_stage(cx: &Paths<'_>, ph: &PhantomStage) -> Stage {
    let out_dir = cx.out.join("anatomy");
    let mut args = vec![
        "--out".into(),
        path_arg(&out_dir),
        "--resolution".into(),
        ph.resolution.to_string(),
        "--seed".into(),
        ph.seed.to_string(),
    ];
    if ph.dirty {
        args.push("--dirty".into());
    }
    Stage {
        name: "anatomy",
        instance: None,
        params: Vec::new(),
        on_failure: OnFailure::Stop,
        tool: "nape-phantom",
        args,
        inputs: vec![],
        out_dir,
        outputs: Vec::new(),
    }
}

fn path_arg(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pipeline(text: &str) -> Pipeline {
        toml::from_str(text).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn stages_run_in_order_and_each_reads_the_previous_output() {
        let p = pipeline(
            r#"
            [pipeline]
            name = "t"
            [anatomy]
            phantom = { resolution = 1 }
            [volume]
            profile = "profiles/v.toml"
            "#,
        );
        let out = Path::new("/o");
        let stages = p
            .stages(Path::new("/p/x.toml"), None, out)
            .unwrap_or_default();
        let names: Vec<&str> = stages.iter().map(|s| s.name).collect();
        // No [sim] scenes and no [study]: no scene, sim or study stage, the report all the
        // same.
        let expected: Vec<&str> = STAGES
            .iter()
            .copied()
            .filter(|s| !["scene", "sim", "export", "study"].contains(s))
            .collect();
        assert_eq!(names, expected);
        let volume = &stages[3];
        assert_eq!(volume.tool, "nape-volume");
        assert_eq!(
            volume.args,
            [
                "anatomy",
                "--anatomy",
                "/o/clean/manifest.toml",
                "--out",
                "/o/volume",
                "--profile",
                "/p/profiles/v.toml"
            ]
        );
        assert_eq!(
            volume.inputs,
            [
                PathBuf::from("/o/clean"),
                PathBuf::from("/p/profiles/v.toml")
            ]
        );
        assert_eq!(volume.out_dir, Path::new("/o/volume"));
    }

    #[test]
    fn an_anatomy_directory_skips_the_phantom_stage() {
        let p = pipeline("[pipeline]\nname = \"t\"\n[anatomy]\ndir = \"a\"\n");
        let stages = p
            .stages(Path::new("/p/x.toml"), None, Path::new("/o"))
            .unwrap_or_default();
        let names: Vec<&str> = stages.iter().map(|s| s.name).collect();
        assert_eq!(
            names,
            [
                "clean",
                "fit",
                "volume",
                "constraints",
                "skin",
                "bake",
                "check",
                "report"
            ]
        );
        assert_eq!(stages[0].inputs, [PathBuf::from("/p/a")]);
    }

    const SIM: &str = r#"
        [pipeline]
        name = "t"
        [anatomy]
        dir = "a"
        [bake]
        gravity = "9.81 m/s2"
        [sim]
        scenes = ["flexion", "other/jaw.toml"]
        vtu_every = 5
        dt = 0.01
        "#;

    #[test]
    fn every_scene_is_baked_then_simulated_into_its_own_directory() {
        let stages = pipeline(SIM)
            .stages(Path::new("/p/x.toml"), None, Path::new("/o"))
            .unwrap_or_default();
        let ids: Vec<String> = stages.iter().map(Stage::id).collect();
        assert_eq!(
            ids[7..],
            [
                "scene flexion",
                "scene jaw",
                "sim flexion",
                "sim jaw",
                "export flexion",
                "export jaw",
                "report"
            ]
        );
        let bake = &stages[7];
        assert_eq!(bake.tool, "nape-bake");
        assert_eq!(bake.out_dir, Path::new("/o/sim/flexion"));
        assert_eq!(bake.outputs[0], Path::new("/o/sim/flexion/model.nape"));
        assert_eq!(
            bake.inputs,
            [
                PathBuf::from("/p/scenes/flexion.toml"),
                PathBuf::from("/o/bake")
            ]
        );
        let sim = &stages[10];
        assert_eq!(sim.tool, "nape-sim");
        assert_eq!(
            sim.args,
            [
                "/o/sim/jaw/model.nape",
                "--scene",
                "/p/other/jaw.toml",
                "--out",
                "/o/sim/jaw",
                "--quiet",
                "--dt",
                "0.01",
                "--vtu-every",
                "5"
            ]
        );
        assert_eq!(
            sim.on_failure,
            OnFailure::SimulationSummary("/o/sim/jaw/summary.json".into())
        );
        let export = &stages[12];
        assert_eq!(export.tool, "nape-export");
        assert_eq!(
            export.args,
            [
                "/o/sim/jaw/trajectory.mcap",
                "--model",
                "/o/sim/jaw/model.nape",
                "--out",
                "/o/sim/jaw/motion.glb",
                "--layers",
                EXPORT_LAYERS,
                "--report",
                "/o/sim/jaw/export.json"
            ]
        );
        assert_eq!(
            export.inputs,
            [
                PathBuf::from("/o/sim/jaw/trajectory.mcap"),
                PathBuf::from("/o/sim/jaw/model.nape")
            ]
        );
        assert_eq!(export.outputs[0], Path::new("/o/sim/jaw/motion.glb"));
        let report = &stages[13];
        assert_eq!(report.args[4..], ["--scene", "flexion", "--scene", "jaw"]);
        assert!(
            report
                .inputs
                .contains(&PathBuf::from("/o/sim/jaw/summary.json"))
        );
        assert!(
            !report.inputs.iter().any(|i| i.ends_with("trajectory.mcap")),
            "the report is keyed by the summaries, not the recordings"
        );
        assert!(
            report
                .inputs
                .contains(&PathBuf::from("/o/sim/jaw/motion.glb")),
            "the viewer embeds each scene's motion.glb"
        );
    }

    #[test]
    fn the_bakes_are_keyed_by_the_bake_section_not_the_whole_file() {
        let a = pipeline(SIM);
        let mut b = pipeline(SIM);
        b.sim.dt = Some(0.02);
        let stages = |p: &Pipeline| {
            p.stages(Path::new("/p/x.toml"), None, Path::new("/o"))
                .unwrap_or_default()
        };
        let (sa, sb) = (stages(&a), stages(&b));
        for (x, y) in sa.iter().zip(&sb) {
            let same = x.args == y.args && x.params == y.params && x.inputs == y.inputs;
            assert_eq!(same, x.name != "sim", "{}", x.id());
        }
        let bake = sa
            .iter()
            .find(|s| s.name == "bake")
            .map(|s| s.params.clone());
        assert!(bake.is_some_and(|p| p.iter().any(|x| x.contains("gravity"))));
        assert!(!sa[5].inputs.contains(&PathBuf::from("/p/x.toml")));
    }

    /// `SIM` with a `[study]` whose study file (in `dir`) has `scenes` under `[error]` and
    /// `quick` under `[quick]`.
    fn with_study(dir: &Path, scenes: &str, quick: &str) -> (Pipeline, PathBuf) {
        let studies = dir.join("studies");
        std::fs::create_dir_all(&studies).unwrap_or_else(|e| panic!("{e}"));
        let file = studies.join("s.toml");
        std::fs::write(
            &file,
            format!("[error]\nscenes = {scenes}\n[quick]\nscenes = {quick}\n"),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let text = format!("{SIM}\n[study]\nfile = \"studies/s.toml\"\nquick = true\n");
        (pipeline(&text), dir.join("x.toml"))
    }

    #[test]
    fn the_study_runs_on_the_scene_bakes_after_the_simulations() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let (p, path) = with_study(dir.path(), r#"["flexion", "other"]"#, r#"["jaw"]"#);
        let out = Path::new("/o");
        let stages = p.stages(&path, None, out).unwrap_or_default();
        let ids: Vec<String> = stages.iter().map(Stage::id).collect();
        assert_eq!(ids[ids.len() - 3..], ["export jaw", "study", "report"]);
        let study = &stages[stages.len() - 2];
        let file = dir.path().join("studies/s.toml");
        assert_eq!(study.tool, "nape-study");
        assert_eq!(
            study.args,
            [
                path_arg(&file),
                "--artifacts".into(),
                "/o".into(),
                "--out".into(),
                "/o/study".into(),
                "--quick".into()
            ]
        );
        // --quick: the [quick] scenes; keyed by the bakes, not by the simulations.
        assert_eq!(
            study.inputs,
            [
                file,
                PathBuf::from("/o/bake/model.nape"),
                PathBuf::from("/o/sim/jaw/model.nape"),
                dir.path().join("studies/../scenes/jaw.toml")
            ]
        );
        let report = &stages[stages.len() - 1];
        assert!(
            report
                .args
                .ends_with(&["--study".into(), "/o/study".into()])
        );
        assert!(
            report
                .inputs
                .contains(&PathBuf::from("/o/study/stability.csv"))
        );
        // A [sim] option changes the simulations, not the study.
        let mut q = p.clone();
        q.sim.vtu_every = Some(7);
        let again = q.stages(&path, None, out).unwrap_or_default();
        let s2 = &again[again.len() - 2];
        assert_eq!((&s2.args, &s2.inputs), (&study.args, &study.inputs));
    }

    #[test]
    fn a_study_scene_must_be_simulated_by_the_pipeline() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let (p, path) = with_study(dir.path(), r#"["flexion"]"#, r#"["rotation"]"#);
        let err = p
            .stages(&path, None, Path::new("/o"))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            err.contains("x.toml") && err.contains("\"rotation\" is not one of [sim] scenes"),
            "{err}"
        );
    }

    #[test]
    fn scene_names_must_be_unique_and_plain() {
        for scenes in [
            r#"["a", "a"]"#,
            r#"["x/a.toml", "a"]"#,
            r#"["../a"]"#,
            r#"[".toml"]"#,
        ] {
            let p = pipeline(&format!(
                "[pipeline]\nname = \"t\"\n[anatomy]\ndir = \"a\"\n[sim]\nscenes = {scenes}\n"
            ));
            assert!(
                p.stages(Path::new("/p/x.toml"), None, Path::new("/o"))
                    .is_err(),
                "{scenes}"
            );
        }
    }
}
