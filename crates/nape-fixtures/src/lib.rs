//! Test support for nape: where the real anatomy data set is, and what to do when it is not
//! there.
//!
//! Tests and benchmarks that need the real anatomy (BodyParts3D bones and muscles, the
//! MakeHuman skin) call [`anatomy_dir`] or the [`require_anatomy!`] macro. The directory is
//! `$NAPE_ANATOMY` if set, else `../shared/anatomy` beside the workspace root. When it is
//! missing, the test fails under CI (`CI=true`) and prints a clear skip line elsewhere.
//!
//! [`lattice`] is the structured hexahedral lattice that test and benchmark meshes are built
//! on (node numbering, VTK hex corners, wedge and Kuhn tet splits).

use std::path::{Path, PathBuf};

pub mod lattice;

/// The workspace root (the directory holding the top-level `Cargo.toml`).
pub fn workspace_root() -> PathBuf {
    // This crate lives at <root>/crates/nape-fixtures.
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// Whether we run under CI (`CI` set to `true` or `1`).
pub fn under_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true" || v == "1")
}

/// Where the real anatomy is expected: `$NAPE_ANATOMY`, else `<root>/../shared/anatomy`.
pub fn anatomy_path() -> PathBuf {
    match std::env::var_os("NAPE_ANATOMY") {
        Some(p) => PathBuf::from(p),
        None => workspace_root().join("../shared/anatomy"),
    }
}

/// The real anatomy directory if it holds the BodyParts3D and MakeHuman data.
///
/// Returns `None` (after printing a skip line naming `test`) when the data is missing
/// outside CI; panics with the expected path under CI, because there a missing data set
/// must fail the run rather than silently skip it.
pub fn anatomy_dir(test: &str) -> Option<PathBuf> {
    let dir = anatomy_path();
    let present = dir.join("bodyparts3d/obj").is_dir() && dir.join("makehuman/base.obj").is_file();
    if present {
        return Some(dir);
    }
    if under_ci() {
        panic!(
            "{test}: the real anatomy is missing at {} (set NAPE_ANATOMY); under CI=true this \
             test must run",
            dir.display()
        );
    }
    eprintln!(
        "SKIP {test}: real anatomy not found at {} (set NAPE_ANATOMY to run it)",
        dir.display()
    );
    None
}

/// Evaluates to the anatomy directory, or returns from the calling test after printing a
/// skip line (failing instead under CI). See [`anatomy_dir`].
#[macro_export]
macro_rules! require_anatomy {
    () => {
        match $crate::anatomy_dir(module_path!()) {
            Some(dir) => dir,
            None => return,
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn workspace_root_holds_the_workspace_manifest() {
        let manifest = std::fs::read_to_string(workspace_root().join("Cargo.toml")).unwrap();
        assert!(manifest.contains("[workspace]"));
    }
}
