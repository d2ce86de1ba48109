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
}

/// Every stage name, in order.
pub const STAGES: [&str; 2] = ["anatomy", "clean"];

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

    /// Expands the pipeline into its stages. `anatomy_override` replaces `[anatomy] dir`.
    pub fn stages(
        &self,
        pipeline_path: &Path,
        anatomy_override: Option<&Path>,
        out: &Path,
    ) -> Result<Vec<Stage>> {
        let base = pipeline_path.parent().unwrap_or(Path::new("."));
        let mut stages = Vec::new();
        let anatomy_dir = match (&self.anatomy.phantom, anatomy_override, &self.anatomy.dir) {
            (_, Some(dir), _) => dir.to_path_buf(),
            (Some(ph), None, _) => {
                let dir = out.join("anatomy");
                let mut args = vec![
                    "--out".into(),
                    path_arg(&dir),
                    "--resolution".into(),
                    ph.resolution.to_string(),
                    "--seed".into(),
                    ph.seed.to_string(),
                ];
                if ph.dirty {
                    args.push("--dirty".into());
                }
                stages.push(Stage {
                    name: "anatomy",
                    tool: "nape-phantom",
                    args,
                    inputs: vec![],
                    out_dir: dir.clone(),
                });
                dir
            }
            (None, None, Some(dir)) => base.join(dir),
            (None, None, None) => bail!("{}: no anatomy source", pipeline_path.display()),
        };
        let clean_dir = out.join("clean");
        let mut args = vec![
            "--anatomy".into(),
            path_arg(&anatomy_dir),
            "--out".into(),
            path_arg(&clean_dir),
        ];
        let mut inputs = vec![anatomy_dir.clone()];
        if let Some(profile) = &self.clean.profile {
            let profile = base.join(profile);
            args.extend(["--profile".into(), path_arg(&profile)]);
            inputs.push(profile);
        }
        stages.push(Stage {
            name: "clean",
            tool: "nape-clean",
            args,
            inputs,
            out_dir: clean_dir,
        });
        Ok(stages)
    }
}

fn path_arg(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}
