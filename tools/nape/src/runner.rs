//! Runs the stages of a pipeline, each keyed by the hash of its tool, parameters and inputs.

use std::collections::BTreeMap;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::pipeline::{OnFailure, Pipeline, STAGES, Stage};

/// The stage timings file in `<OUT>/logs/`: every stage's last run (seconds, outcome), which
/// the report shows. The report stage reads it, so its own run is not written there.
pub const TIMINGS: &str = "timings.json";

/// What a pipeline run came to.
#[derive(Clone, Debug, Default)]
pub struct Outcome {
    /// Simulations the runtime failed (`sim <scene>: <cause>`), run now or before and
    /// unchanged since: the pipeline finished, but not every scene did.
    pub failed_simulations: Vec<String>,
}

/// How to run a pipeline.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Plan only.
    pub dry_run: bool,
    /// Force this stage and all later ones to rerun.
    pub from: Option<String>,
    /// Print only errors.
    pub quiet: bool,
}

/// What keys a stage: a hash each of its tool, its arguments (with its extra parameters) and
/// its inputs.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
struct StageKey {
    tool: String,
    args: String,
    inputs: String,
}

/// The marker a finished stage leaves: its key, and for a simulation the runtime failed, the
/// failure (so that a skipped failed scene still counts as failed).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Marker {
    #[serde(flatten)]
    key: StageKey,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    simulation_failed: Option<String>,
}

/// One line of the timings file.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Timing {
    /// Stage name.
    stage: String,
    /// Scene, for the per-scene stages.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    instance: Option<String>,
    /// Wall time of its last run, s.
    seconds: f64,
    /// `ok` or `simulation failed: <cause>`.
    outcome: String,
}

/// The timings file.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct Timings {
    stages: Vec<Timing>,
}

/// The prefix of the marker a successful stage leaves in its output directory
/// (`.nape-stage-<stage>.json`; several stages may share a directory).
const MARKER_PREFIX: &str = ".nape-stage";

fn marker_path(stage: &Stage) -> PathBuf {
    stage
        .out_dir
        .join(format!("{MARKER_PREFIX}-{}.json", stage.name))
}

/// Runs (or plans) every stage of the pipeline at `pipeline_path`.
pub fn run(
    pipeline_path: &Path,
    anatomy: Option<&Path>,
    out: &Path,
    opts: &RunOptions,
) -> Result<Outcome> {
    let pipeline = Pipeline::load(pipeline_path)?;
    let stages = pipeline.stages(pipeline_path, anatomy, out)?;
    let bin_dir = std::env::current_exe()
        .context("cannot locate the nape executable")?
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let logs = out.join("logs");
    let timings_path = logs.join(TIMINGS);
    let mut timings = read_timings(&timings_path);
    let hash_cache = logs.join(HASH_CACHE);
    let mut hashes = HashCache::load(&hash_cache);
    if !opts.dry_run && !timings_path.exists() {
        fs::create_dir_all(&logs).with_context(|| format!("{}", logs.display()))?;
        write_atomic(&timings_path, &serde_json::to_vec_pretty(&timings)?)?;
    }
    let mut forced = false;
    // Outputs of the stages that (would) run: in a dry run, a stage reading one of them
    // cannot be hashed yet.
    let mut remade: Vec<PathBuf> = Vec::new();
    let mut outcome = Outcome::default();
    let total = stages.len();
    let started = Instant::now();
    if !opts.quiet {
        println!(
            "pipeline {}: {}",
            pipeline.pipeline.name, pipeline.pipeline.description
        );
    }
    for (i, stage) in stages.iter().enumerate() {
        // `--from X` forces X and every later stage, also when the pipeline has no X stage
        // (`--from study` without `[study]` still reruns the report).
        let rank = |name: &str| STAGES.iter().position(|s| *s == name);
        forced |= opts
            .from
            .as_deref()
            .is_some_and(|f| rank(stage.name) >= rank(f));
        let tool = bin_dir.join(stage.tool);
        if !tool.is_file() {
            bail!(
                "{} not found next to nape (in {}): build the tools with \
                 `cargo build --release --bins`",
                stage.tool,
                bin_dir.display()
            );
        }
        let upstream_remade = stage.inputs.iter().any(|input| {
            remade
                .iter()
                .any(|r| input.starts_with(r) || r.starts_with(input))
        });
        let key = if upstream_remade && opts.dry_run {
            None
        } else {
            Some(stage_key(stage, &tool, &mut hashes)?)
        };
        let previous = read_marker(stage);
        let reason = match (&key, &previous) {
            _ if forced => Some("forced by --from".to_string()),
            (None, _) => Some("an upstream stage reruns".to_string()),
            (_, None) => Some("never run".to_string()),
            (Some(k), Some(p)) => why_changed(k, &p.key),
        };
        let label = format!("[{}/{}] {}", i + 1, total, stage.id());
        let Some(reason) = reason else {
            let failed = previous.and_then(|p| p.simulation_failed);
            if !opts.quiet {
                match &failed {
                    Some(f) => println!("{label}: up to date (simulation failed: {f})"),
                    None => println!("{label}: up to date"),
                }
            }
            if let Some(f) = failed {
                outcome
                    .failed_simulations
                    .push(format!("{}: {f}", stage.id()));
            }
            continue;
        };
        remade.extend(stage_outputs(stage));
        if opts.dry_run {
            println!(
                "{label}: would run ({reason}): {} {}",
                stage.tool,
                stage.args.join(" ")
            );
            continue;
        }
        if !opts.quiet {
            println!("{label}: running ({reason})");
        }
        let t0 = Instant::now();
        let failed = run_stage(stage, &tool, &logs)?;
        let key = match key {
            Some(k) => k,
            None => stage_key(stage, &tool, &mut hashes)?,
        };
        write_marker(
            stage,
            &Marker {
                key,
                simulation_failed: failed.clone(),
            },
        )?;
        let seconds = t0.elapsed().as_secs_f64();
        if !stage.inputs.contains(&timings_path) {
            timings.record(stage, seconds, failed.as_deref());
            write_atomic(&timings_path, &serde_json::to_vec_pretty(&timings)?)?;
        }
        if !opts.quiet {
            match &failed {
                Some(f) => println!("{label}: simulation failed in {seconds:.2} s: {f}"),
                None => println!("{label}: done in {seconds:.2} s"),
            }
        }
        if let Some(f) = failed {
            outcome
                .failed_simulations
                .push(format!("{}: {f}", stage.id()));
        }
    }
    if !opts.dry_run {
        hashes.save(&hash_cache)?;
    }
    if !opts.quiet && !opts.dry_run {
        let failures = match outcome.failed_simulations.len() {
            0 => String::new(),
            n => format!(
                " ({n} simulation{} failed: {})",
                if n == 1 { "" } else { "s" },
                outcome.failed_simulations.join("; ")
            ),
        };
        println!(
            "pipeline {} finished in {:.2} s: {}{failures}",
            pipeline.pipeline.name,
            started.elapsed().as_secs_f64(),
            out.display()
        );
        if let Some(report) = stages.iter().find(|s| s.name == "report") {
            println!("report: {}", report.out_dir.join("index.html").display());
        }
    }
    Ok(outcome)
}

/// What a stage (re)makes: its outputs, or its whole directory.
fn stage_outputs(stage: &Stage) -> Vec<PathBuf> {
    if stage.outputs.is_empty() {
        vec![stage.out_dir.clone()]
    } else {
        stage.outputs.clone()
    }
}

impl Timings {
    /// Replaces (or adds, in stage order of arrival) the line of `stage`.
    fn record(&mut self, stage: &Stage, seconds: f64, failed: Option<&str>) {
        let line = Timing {
            stage: stage.name.to_string(),
            instance: stage.instance.clone(),
            seconds,
            outcome: failed.map_or("ok".to_string(), |f| format!("simulation failed: {f}")),
        };
        match self
            .stages
            .iter_mut()
            .find(|t| t.stage == line.stage && t.instance == line.instance)
        {
            Some(t) => *t = line,
            None => self.stages.push(line),
        }
    }
}

fn read_timings(path: &Path) -> Timings {
    fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default()
}

fn why_changed(now: &StageKey, before: &StageKey) -> Option<String> {
    let mut what = Vec::new();
    if now.tool != before.tool {
        what.push("tool changed");
    }
    if now.args != before.args {
        what.push("parameters changed");
    }
    if now.inputs != before.inputs {
        what.push("inputs changed");
    }
    (!what.is_empty()).then(|| what.join(", "))
}

/// Runs one stage's tool; `Ok(Some(cause))` when it is a simulation the runtime failed
/// (the tool exited non-zero but its summary names the failures), an error when the tool
/// failed in any other way.
fn run_stage(stage: &Stage, tool: &Path, logs: &Path) -> Result<Option<String>> {
    fs::create_dir_all(logs).with_context(|| format!("{}", logs.display()))?;
    let log_path = logs.join(format!("{}.log", stage.id().replace(' ', "-")));
    // A stage that does not finish must not look finished: drop its marker and its stale
    // outputs first.
    if stage.outputs.is_empty() {
        if stage.out_dir.exists() {
            fs::remove_dir_all(&stage.out_dir)
                .with_context(|| format!("cannot clear {}", stage.out_dir.display()))?;
        }
    } else {
        for f in stage.outputs.iter().chain([&marker_path(stage)]) {
            let removed = if f.is_dir() {
                fs::remove_dir_all(f)
            } else if f.exists() {
                fs::remove_file(f)
            } else {
                Ok(())
            };
            removed.with_context(|| format!("cannot remove {}", f.display()))?;
        }
    }
    fs::create_dir_all(&stage.out_dir)
        .with_context(|| format!("cannot create {}", stage.out_dir.display()))?;
    let log = fs::File::create(&log_path).with_context(|| format!("{}", log_path.display()))?;
    let status = Command::new(tool)
        .args(&stage.args)
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .status()
        .with_context(|| format!("cannot start {}", tool.display()))?;
    if status.success() {
        return Ok(None);
    }
    if let OnFailure::SimulationSummary(summary) = &stage.on_failure
        && let Some(cause) = simulation_failure(summary)
    {
        return Ok(Some(cause));
    }
    let text = fs::read_to_string(&log_path).unwrap_or_default();
    let tail: Vec<&str> = text.lines().rev().take(20).collect();
    let tail: Vec<&str> = tail.into_iter().rev().collect();
    bail!(
        "stage {} failed ({}); earlier stages' outputs are intact. Log {}:\n{}",
        stage.id(),
        status,
        log_path.display(),
        tail.join("\n")
    );
}

/// The first failure a simulation summary names (`step N (t = T s): cause`), or `None` when
/// the file is missing, unreadable or names no failure.
fn simulation_failure(summary: &Path) -> Option<String> {
    let text = fs::read_to_string(summary).ok()?;
    let value: serde_json::Value = serde_json::from_str(&text).ok()?;
    let first = value.get("failures")?.as_array()?.first()?;
    Some(format!(
        "step {} (t = {:.3} s): {}",
        first.get("step")?,
        first.get("time")?.as_f64()?,
        first.get("cause")?.as_str()?
    ))
}

fn stage_key(stage: &Stage, tool: &Path, cache: &mut HashCache) -> Result<StageKey> {
    let tool_hash = cache.hash_path(tool)?;
    let mut args = stage.args.join("\u{1f}");
    if !stage.params.is_empty() {
        args.push('\u{1e}');
        args.push_str(&stage.params.join("\u{1f}"));
    }
    let args_hash = hex(&Sha256::digest(args.as_bytes()));
    let mut h = Sha256::new();
    for input in &stage.inputs {
        h.update(cache.hash_path(input)?.as_bytes());
    }
    Ok(StageKey {
        tool: tool_hash,
        args: args_hash,
        inputs: hex(&h.finalize()),
    })
}

/// The hash cache file in `<OUT>/logs/`.
const HASH_CACHE: &str = "hash-cache.json";

/// A file's SHA-256 as last computed, with the size and modification time it had then.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
struct CachedHash {
    len: u64,
    modified_ns: u128,
    sha256: String,
}

/// File hashes of earlier runs (`<OUT>/logs/hash-cache.json`), so that a file whose size and
/// modification time (nanoseconds) are unchanged is not read again: tool binaries and large
/// inputs are hashed once, not on every run. Keys stay content hashes.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct HashCache {
    files: BTreeMap<PathBuf, CachedHash>,
    #[serde(skip)]
    changed: bool,
}

impl HashCache {
    fn load(path: &Path) -> HashCache {
        fs::read_to_string(path)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default()
    }

    fn save(&self, path: &Path) -> Result<()> {
        if !self.changed {
            return Ok(());
        }
        if let Some(dir) = path.parent() {
            fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
        }
        write_atomic(path, &serde_json::to_vec(self)?)
    }

    /// SHA-256 of one file's contents.
    fn hash_file(&mut self, f: &Path) -> Result<String> {
        let meta = fs::metadata(f).with_context(|| format!("{}", f.display()))?;
        let modified_ns = meta
            .modified()
            .ok()
            .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
            .map_or(0, |d| d.as_nanos());
        let key = f.canonicalize().unwrap_or_else(|_| f.to_path_buf());
        if let Some(c) = self.files.get(&key)
            && c.len == meta.len()
            && c.modified_ns == modified_ns
            && modified_ns != 0
        {
            return Ok(c.sha256.clone());
        }
        let sha256 = hex(&Sha256::digest(
            fs::read(f).with_context(|| format!("{}", f.display()))?,
        ));
        self.files.insert(
            key,
            CachedHash {
                len: meta.len(),
                modified_ns,
                sha256: sha256.clone(),
            },
        );
        self.changed = true;
        Ok(sha256)
    }

    /// SHA-256 over a file's, or a directory's files' (names and content hashes, sorted,
    /// recursively), contents.
    fn hash_path(&mut self, path: &Path) -> Result<String> {
        let mut h = Sha256::new();
        let mut files = Vec::new();
        collect_files(path, &mut files)?;
        files.sort();
        for f in files {
            let rel = f.strip_prefix(path).unwrap_or(&f);
            h.update(rel.to_string_lossy().as_bytes());
            h.update([0]);
            h.update(self.hash_file(&f)?.as_bytes());
        }
        Ok(hex(&h.finalize()))
    }
}

fn collect_files(path: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    let meta = fs::metadata(path).with_context(|| format!("{}", path.display()))?;
    if meta.is_file() {
        out.push(path.to_path_buf());
        return Ok(());
    }
    for entry in fs::read_dir(path).with_context(|| format!("{}", path.display()))? {
        let entry = entry?;
        let name = entry.file_name();
        if name.to_string_lossy().starts_with(MARKER_PREFIX) {
            continue;
        }
        collect_files(&entry.path(), out)?;
    }
    Ok(())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn read_marker(stage: &Stage) -> Option<Marker> {
    let text = fs::read_to_string(marker_path(stage)).ok()?;
    serde_json::from_str(&text).ok()
}

fn write_marker(stage: &Stage, marker: &Marker) -> Result<()> {
    write_atomic(&marker_path(stage), &serde_json::to_vec_pretty(marker)?)
}

/// Writes `bytes` to a temporary file beside `path` and renames it into place.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut tmp =
        tempfile::NamedTempFile::new_in(dir).with_context(|| format!("{}", dir.display()))?;
    tmp.write_all(bytes)
        .with_context(|| format!("{}", path.display()))?;
    tmp.persist(path)
        .with_context(|| format!("{}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hash_cache_rehashes_a_file_whose_size_or_time_changed() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let f = dir.path().join("a.txt");
        let write = |text: &str| fs::write(&f, text).unwrap_or_else(|e| panic!("{e}"));
        write("one");
        let mut cache = HashCache::default();
        let first = cache.hash_path(dir.path()).unwrap_or_default();
        assert!(cache.changed);
        // Unchanged: served from the cache, the same key.
        cache.changed = false;
        assert_eq!(cache.hash_path(dir.path()).unwrap_or_default(), first);
        assert!(!cache.changed, "an unchanged file was read again");
        // New content of another size: a new key, whatever the clock did.
        write("three");
        let second = cache.hash_path(dir.path()).unwrap_or_default();
        assert_ne!(second, first);
        // The same size, a later modification time: rehashed.
        std::thread::sleep(std::time::Duration::from_millis(20));
        write("four!");
        let third = cache.hash_path(dir.path()).unwrap_or_default();
        assert_ne!(third, second);
        // Saved and loaded, it still knows the file.
        let saved = dir.path().join("cache.json");
        cache.save(&saved).unwrap_or_else(|e| panic!("{e}"));
        let mut loaded = HashCache::load(&saved);
        assert_eq!(loaded.hash_path(&f).ok(), cache.hash_path(&f).ok());
        assert!(!loaded.changed);
    }
}
