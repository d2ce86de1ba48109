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

/// One stage to run: a tool, its arguments, what it reads and where it writes.
#[derive(Clone, Debug)]
pub struct Stage {
    /// Stage name (`anatomy`, `clean`, ...), also its output folder.
    pub name: &'static str,
    /// The tool binary's name.
    pub tool: &'static str,
    /// Arguments (paths already resolved).
    pub args: Vec<String>,
    /// Files and directories whose contents key the stage (besides arguments and the tool).
    pub inputs: Vec<PathBuf>,
    /// The stage's output directory.
    pub out_dir: PathBuf,
    /// The files the stage owns in `out_dir` when it shares the directory with other
    /// stages; empty when it owns the whole directory.
    pub outputs: Vec<PathBuf>,
}

/// Every stage name, in order.
pub const STAGES: [&str; 8] = [
    "anatomy",
    "clean",
    "fit",
    "volume",
    "constraints",
    "skin",
    "bake",
    "check",
];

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
        stages.extend([clean, fit, volume, constraints, skin, bake, check]);
        debug_assert!(stages.iter().all(|s| STAGES.contains(&s.name)));
        Ok(stages)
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
    /// <OUT>/bake/report.json`: keyed by the pipeline file (its `[bake]` section), the tables
    /// directory if it names one, and the outputs of the stages it reads.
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
        let mut inputs = vec![pipeline_path.to_path_buf()];
        inputs.extend(reads.iter().map(|s| s.out_dir.clone()));
        inputs.dedup();
        if let Some(tables) = self.bake.get("tables").and_then(|t| t.as_str()) {
            inputs.push(cx.resolve(Path::new(tables)));
        }
        Stage {
            name: "bake",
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
fn check_stage(cx: &Paths<'_>, bake_dir: &Path) -> Stage {
    let out_dir = cx.out.join("check");
    Stage {
        name: "check",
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
        assert_eq!(names, STAGES);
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
                "check"
            ]
        );
        assert_eq!(stages[0].inputs, [PathBuf::from("/p/a")]);
    }
}
