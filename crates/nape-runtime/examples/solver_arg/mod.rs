//! The linear-solver argument the examples share: `direct` (or none), or `stale:N` for a
//! factor refreshed every N steps with GMRES between, to `NAPE_STALE_TOL` (default 1e-8).

use nape_runtime::LinearSolver;

/// The solver `arg` names; `stale` without a valid `:N` refreshes every `default_every` steps.
pub fn linear_solver(arg: Option<&str>, default_every: usize) -> LinearSolver {
    match arg {
        Some(s) if s.starts_with("stale") => LinearSolver::StaleFactor {
            refactor_every: s
                .trim_start_matches("stale:")
                .parse()
                .unwrap_or(default_every),
            max_iterations: 30,
            tolerance: std::env::var("NAPE_STALE_TOL")
                .ok()
                .and_then(|t| t.parse().ok())
                .unwrap_or(1e-8),
        },
        _ => LinearSolver::Direct,
    }
}
