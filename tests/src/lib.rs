//! Workspace-level end-to-end tests of the nape tools (see `tests/`). The library part only
//! locates the built tool binaries.

use std::path::PathBuf;

/// The directory holding the workspace's built binaries for the profile the tests run in
/// (`target/release` under `cargo test --release`).
pub fn bin_dir() -> PathBuf {
    // Test executables live in target/<profile>/deps/.
    let exe = std::env::current_exe().unwrap_or_default();
    exe.parent()
        .and_then(|deps| deps.parent())
        .map(PathBuf::from)
        .unwrap_or_default()
}

/// The path of a built tool, or an explanation of how to build it.
pub fn tool(name: &str) -> Result<PathBuf, String> {
    let path = bin_dir().join(name);
    if path.is_file() {
        Ok(path)
    } else {
        Err(format!(
            "{} is not built: run `cargo build --release --bins` first (scripts/test.sh does)",
            path.display()
        ))
    }
}
