//! Every file of the bad-input corpus (`tests/data/bad-inputs/`) is rejected with an error
//! that names the file and says what is wrong (the phrase its README.md table expects).
#![allow(clippy::unwrap_used)] // Test code: a failed unwrap is a failed test.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nape_mesh::LengthUnit;
use nape_meshio::{ReadOptions, list_groups, read_mesh};

fn corpus_dir() -> PathBuf {
    nape_fixtures::workspace_root().join("tests/data/bad-inputs")
}

/// File name → expected phrase, from the README table.
fn expectations(dir: &Path) -> BTreeMap<String, String> {
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let mut out = BTreeMap::new();
    for line in readme.lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<&str> = line.trim_matches('|').split(" | ").map(str::trim).collect();
        assert_eq!(cells.len(), 3, "README row {line:?} should have 3 cells");
        let name = cells[0].trim_matches('`').to_string();
        let phrase = cells[2];
        let phrase = match phrase.strip_prefix("`` ") {
            Some(p) => p.strip_suffix(" ``").unwrap(),
            None => phrase
                .strip_prefix('`')
                .and_then(|p| p.strip_suffix('`'))
                .unwrap(),
        };
        assert!(
            out.insert(name.clone(), phrase.to_string()).is_none(),
            "{name} listed twice"
        );
    }
    out
}

#[test]
fn every_bad_input_is_rejected_with_a_clear_error() {
    let dir = corpus_dir();
    let expected = expectations(&dir);
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "README.md" && n != "make.py")
        .collect();
    files.sort();
    let listed: Vec<&String> = expected.keys().collect();
    assert_eq!(
        files.iter().collect::<Vec<_>>(),
        listed,
        "README table and directory disagree"
    );
    assert!(
        files.len() >= 60,
        "the corpus should cover every reader ({} files)",
        files.len()
    );

    let opts = ReadOptions::new(LengthUnit::Millimetre);
    let mut failures = Vec::new();
    for name in &files {
        let path = dir.join(name);
        let phrase = &expected[name];
        match read_mesh(&path, &opts) {
            Ok(mesh) => failures.push(format!("{name}: read {} faces", mesh.face_count())),
            Err(e) => {
                let message = e.to_string();
                if !message.starts_with(&path.display().to_string()) {
                    failures.push(format!(
                        "{name}: message does not start with the path: {message}"
                    ));
                } else if !message.contains(phrase.as_str()) {
                    failures.push(format!("{name}: expected {phrase:?} in: {message}"));
                }
                assert_eq!(e.path(), path);
            }
        }
        // Listing groups reads the same data and must fail the same way, never panic.
        assert!(list_groups(&path).is_err(), "{name}: list_groups succeeded");
    }
    assert!(
        failures.is_empty(),
        "{} of {} files:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}
