//! Running TetGen in a child process, so that an assertion failure inside TetGen (which
//! aborts the process running it) becomes an error instead of killing the caller.
//!
//! The parent writes the PLC and switches to a temporary file, starts a worker program with
//! the file paths in the environment variables [`INPUT_ENV`] and [`OUTPUT_ENV`], waits, and
//! reads the result file. The worker is any program that calls [`worker_main_from_env`]
//! when it sees those variables — typically the calling tool itself, re-executed with a
//! hidden subcommand:
//!
//! ```no_run
//! use tetgen_sys::isolate::{self, Worker};
//! # fn demo(plc: &tetgen_sys::Plc) -> Result<(), Box<dyn std::error::Error>> {
//! // In main(): serve as the worker when asked to.
//! if std::env::args().nth(1).as_deref() == Some("__tetgen-worker") {
//!     std::process::exit(isolate::worker_main_from_env());
//! }
//! // Elsewhere: run TetGen in a re-executed copy of this program.
//! let worker = Worker::current_exe()?.arg("__tetgen-worker");
//! let mesh = isolate::tetrahedralize_isolated(plc, &tetgen_sys::Switches::default(), &worker)?;
//! # Ok(()) }
//! ```

use std::ffi::OsString;
use std::io::Read;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::{Plc, Switches, TetMesh, TetgenError, codec};

/// The environment variable holding the worker's input file.
pub const INPUT_ENV: &str = "TETGEN_SYS_WORKER_INPUT";
/// The environment variable holding the file the worker writes its result to.
pub const OUTPUT_ENV: &str = "TETGEN_SYS_WORKER_OUTPUT";

/// How to start the worker process.
#[derive(Clone, Debug)]
pub struct Worker {
    program: PathBuf,
    args: Vec<OsString>,
    envs: Vec<(OsString, OsString)>,
    timeout: Option<Duration>,
}

impl Worker {
    /// A worker started as `program` (with arguments added by [`Worker::arg`]).
    pub fn new(program: impl Into<PathBuf>) -> Self {
        Worker {
            program: program.into(),
            args: Vec::new(),
            envs: Vec::new(),
            timeout: None,
        }
    }

    /// A worker that re-executes the running program.
    pub fn current_exe() -> Result<Self, TetgenError> {
        let exe = std::env::current_exe()
            .map_err(|e| TetgenError::Worker(format!("cannot find the running program: {e}")))?;
        Ok(Worker::new(exe))
    }

    /// Adds a command-line argument.
    pub fn arg(mut self, arg: impl Into<OsString>) -> Self {
        self.args.push(arg.into());
        self
    }

    /// Sets an extra environment variable for the worker.
    pub fn env(mut self, key: impl Into<OsString>, value: impl Into<OsString>) -> Self {
        self.envs.push((key.into(), value.into()));
        self
    }

    /// Kills the worker and fails if it runs longer than `timeout`.
    pub fn timeout(mut self, timeout: Duration) -> Self {
        self.timeout = Some(timeout);
        self
    }
}

/// Whether this process was started as a worker (the input variable is set).
pub fn is_worker_invocation() -> bool {
    std::env::var_os(INPUT_ENV).is_some()
}

/// The worker's main: reads the input named by [`INPUT_ENV`], runs TetGen in this process,
/// and writes the result (a mesh or TetGen's error) to the file named by [`OUTPUT_ENV`].
/// Returns the process exit code: 0 when a result file was written, 2 otherwise. An
/// assertion inside TetGen aborts this process instead, which the parent reports.
pub fn worker_main_from_env() -> i32 {
    let (Some(input), Some(output)) = (std::env::var_os(INPUT_ENV), std::env::var_os(OUTPUT_ENV))
    else {
        eprintln!("tetgen worker: {INPUT_ENV} and {OUTPUT_ENV} must be set");
        return 2;
    };
    let bytes = match std::fs::read(&input) {
        Ok(b) => b,
        Err(e) => {
            eprintln!(
                "tetgen worker: cannot read {}: {e}",
                PathBuf::from(input).display()
            );
            return 2;
        }
    };
    let result = codec::decode_input(&bytes).and_then(|(plc, sw)| crate::tetrahedralize(&plc, &sw));
    match std::fs::write(&output, codec::encode_output(&result)) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!(
                "tetgen worker: cannot write {}: {e}",
                PathBuf::from(output).display()
            );
            2
        }
    }
}

/// Runs [`crate::tetrahedralize`] in a child process started from `worker`. An abort or a
/// crash of the worker becomes [`TetgenError::Aborted`] with the worker's last output.
pub fn tetrahedralize_isolated(
    plc: &Plc,
    switches: &Switches,
    worker: &Worker,
) -> Result<TetMesh, TetgenError> {
    crate::validate(plc, switches)?;
    let io = |what: &str, e: std::io::Error| TetgenError::Worker(format!("{what}: {e}"));
    let dir = tempfile::Builder::new()
        .prefix("tetgen-sys-")
        .tempdir()
        .map_err(|e| io("cannot create a temporary directory", e))?;
    let input = dir.path().join("input.bin");
    let output = dir.path().join("output.bin");
    std::fs::write(&input, codec::encode_input(plc, switches))
        .map_err(|e| io("cannot write the worker input", e))?;

    let mut cmd = Command::new(&worker.program);
    cmd.args(&worker.args)
        .env(INPUT_ENV, &input)
        .env(OUTPUT_ENV, &output)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in &worker.envs {
        cmd.env(k, v);
    }
    let mut child = cmd
        .spawn()
        .map_err(|e| io(&format!("cannot start {}", worker.program.display()), e))?;
    let readers = [
        child.stdout.take().map(|s| spawn_reader(Box::new(s))),
        child.stderr.take().map(|s| spawn_reader(Box::new(s))),
    ];

    let started = Instant::now();
    let status = loop {
        match child
            .try_wait()
            .map_err(|e| io("cannot wait for the worker", e))?
        {
            Some(status) => break status,
            None => {
                if worker.timeout.is_some_and(|t| started.elapsed() > t) {
                    // Kill and reap our own child; errors here mean it already exited.
                    let _ = child.kill();
                    let _ = child.wait();
                    return Err(TetgenError::Worker(format!(
                        "TetGen did not finish within {:.1} s",
                        started.elapsed().as_secs_f64()
                    )));
                }
                std::thread::sleep(Duration::from_millis(2));
            }
        }
    };
    let texts: Vec<String> = readers
        .into_iter()
        .map(|r| r.and_then(|h| h.join().ok()).unwrap_or_default())
        .collect();

    if status.success() {
        let bytes = std::fs::read(&output).map_err(|e| io("the worker wrote no result", e))?;
        return codec::decode_output(&bytes);
    }
    let detail = tail(&format!("{}\n{}", texts[0], texts[1]), 6);
    Err(TetgenError::Aborted {
        how: describe_status(&status),
        detail,
    })
}

fn spawn_reader(mut source: Box<dyn Read + Send>) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let mut buf = Vec::new();
        // A read error just ends the captured text; the exit status tells what happened.
        let _ = source.read_to_end(&mut buf);
        String::from_utf8_lossy(&buf).into_owned()
    })
}

/// The last `n` non-empty lines of `text`, joined by " | ".
fn tail(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    lines[lines.len().saturating_sub(n)..].join(" | ")
}

#[cfg(unix)]
fn describe_status(status: &std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match status.signal() {
        Some(6) => "SIGABRT, an assertion inside TetGen failed".into(),
        Some(11) => "SIGSEGV, TetGen crashed".into(),
        Some(9) => "SIGKILL, the worker was killed (out of memory?)".into(),
        Some(s) => format!("killed by signal {s}"),
        None => format!("worker exited with {status}"),
    }
}

#[cfg(not(unix))]
fn describe_status(status: &std::process::ExitStatus) -> String {
    format!("worker exited with {status}")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The worker entry point of the tests below: they re-execute this test binary running
    /// only this (ignored) test, with the worker variables set. Not a test by itself.
    #[test]
    #[ignore = "worker entry point for the isolation tests, run by them"]
    fn worker_entry() {
        if is_worker_invocation() {
            std::process::exit(worker_main_from_env());
        }
    }

    fn self_worker() -> Worker {
        Worker::current_exe()
            .unwrap()
            .arg("--exact")
            .arg("--include-ignored")
            .arg("isolate::tests::worker_entry")
            .arg("--nocapture")
            .arg("--test-threads=1")
    }

    fn cube() -> Plc {
        crate::tests::cube(1.0)
    }

    #[test]
    fn isolated_run_matches_in_process_run() {
        let sw = Switches {
            max_volume: Some(0.01),
            radius_edge: Some(2.0),
            ..Switches::default()
        };
        let a = crate::tetrahedralize(&cube(), &sw).unwrap();
        let b = tetrahedralize_isolated(&cube(), &sw, &self_worker()).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn two_cubes_crossing_each_other_fail_cleanly() {
        // Two unit cubes overlapping in a corner: their facets intersect. Depending on the
        // case TetGen throws (self-intersection) or trips an assertion (abort); either way
        // the parent gets an error and survives.
        let mut plc = cube();
        let other = cube();
        let off = plc.points.len() as u32;
        plc.points.extend(
            other
                .points
                .iter()
                .map(|p| [p[0] + 0.5, p[1] + 0.5, p[2] + 0.5]),
        );
        plc.facets.extend(
            other
                .facets
                .iter()
                .map(|f| f.iter().map(|&v| v + off).collect()),
        );
        let r = tetrahedralize_isolated(&plc, &Switches::default(), &self_worker());
        assert!(
            matches!(
                r,
                Err(TetgenError::SelfIntersection | TetgenError::Aborted { .. })
            ),
            "{r:?}"
        );
    }

    #[test]
    fn a_worker_that_aborts_is_reported() {
        // `false`-like program: /bin/sh killing itself with SIGABRT stands in for TetGen's
        // assertion failure.
        let w = Worker::new("/bin/sh")
            .arg("-c")
            .arg("echo 'tetgen.cxx:1: Assertion failed' >&2; kill -ABRT $$");
        match tetrahedralize_isolated(&cube(), &Switches::default(), &w) {
            Err(TetgenError::Aborted { how, detail }) => {
                assert!(how.contains("SIGABRT"), "{how}");
                assert!(detail.contains("Assertion failed"), "{detail}");
            }
            other => panic!("expected an abort, got {other:?}"),
        }
    }

    #[test]
    fn a_missing_worker_program_is_an_error() {
        let w = Worker::new("/nonexistent/tetgen-worker");
        assert!(matches!(
            tetrahedralize_isolated(&cube(), &Switches::default(), &w),
            Err(TetgenError::Worker(m)) if m.contains("cannot start")
        ));
    }

    #[test]
    fn timeout_kills_a_hanging_worker() {
        let w = Worker::new("/bin/sh")
            .arg("-c")
            .arg("sleep 5")
            .timeout(Duration::from_millis(100));
        assert!(matches!(
            tetrahedralize_isolated(&cube(), &Switches::default(), &w),
            Err(TetgenError::Worker(m)) if m.contains("did not finish")
        ));
    }
}
