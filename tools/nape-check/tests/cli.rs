//! The command line: exit codes, the human summary, `--report`, tolerances with units, a
//! missing file, and no panic on any input.

use std::path::Path;
use std::process::{Command, Output};

use nape_format::sample::sample_model;
use nape_format::write_unvalidated;
use proptest::prelude::*;

fn nape_check(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nape-check"))
        .args(args)
        .output()
        .expect("runs")
}

fn write_sample(dir: &Path, change: impl FnOnce(&mut nape_format::Model)) -> std::path::PathBuf {
    let mut m = sample_model();
    change(&mut m);
    let path = dir.join("model.nape");
    std::fs::write(&path, write_unvalidated(&m).expect("encodes")).expect("writes");
    path
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn a_valid_file_exits_0_with_a_readable_summary() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = write_sample(dir.path(), |_| {});
    let out = nape_check(&[path.as_os_str()]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let s = text(&out.stdout);
    assert!(s.contains("OK, every invariant holds"), "{s}");
    assert!(s.contains(&path.display().to_string()), "{s}");
    assert!(s.contains("joint_pivot_surface"), "{s}");
    assert!(s.contains("min scaled Jacobian"), "{s}");
    assert!(out.stderr.is_empty(), "{}", text(&out.stderr));
}

#[test]
fn violations_are_named_in_the_summary_and_the_report_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = write_sample(dir.path(), |m| {
        m.bodies[1].mass = -1.0;
        m.springs.rest_length[0] = 0.0;
    });
    let out = nape_check(&[path.as_os_str()]);
    assert_eq!(out.status.code(), Some(1));
    let s = text(&out.stdout);
    assert!(s.contains("FAIL, 2 violations of 2 invariants"), "{s}");
    assert!(
        s.contains("mass: body 1 \"skull\": mass -1 kg is not positive"),
        "{s}"
    );
    assert!(
        s.contains("spring_rest_length: spring 0 (epidermal)"),
        "{s}"
    );

    // --report writes the same JSON that --json prints.
    let report = dir.path().join("out").join("check.json");
    std::fs::create_dir(dir.path().join("out")).expect("mkdir");
    let out = nape_check(&[
        path.as_os_str(),
        "--json".as_ref(),
        "--report".as_ref(),
        report.as_os_str(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let written = std::fs::read_to_string(&report).expect("the report is written");
    assert_eq!(written, text(&out.stdout));
    let json: serde_json::Value = serde_json::from_str(&written).expect("JSON");
    assert_eq!(json["violation_count"], 2);
    assert_eq!(json["file"], path.display().to_string());
    // Nothing else is left in the report's directory (atomic write).
    let names: Vec<_> = std::fs::read_dir(dir.path().join("out"))
        .expect("lists")
        .map(|e| e.expect("entry").file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

#[test]
fn tolerances_take_units() {
    let dir = tempfile::tempdir().expect("temp dir");
    // The constraint's bone end 2 mm off the base's slanted face (along its normal).
    let path = write_sample(dir.path(), |m| {
        if let nape_format::Anchor::Rigid { point, .. } = &mut m.anchors[4] {
            let step = 0.002 / 3f64.sqrt();
            for p in point.iter_mut() {
                *p += step;
            }
        }
    });
    let out = nape_check(&[path.as_os_str()]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stdout));
    assert!(text(&out.stdout).contains("2.0000 mm from the surface"));
    let out = nape_check(&[
        path.as_os_str(),
        "--anchor-tolerance".as_ref(),
        "2.5mm".as_ref(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stdout));
    let out = nape_check(&[
        path.as_os_str(),
        "--anchor-tolerance".as_ref(),
        "0.25cm".as_ref(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stdout));
    // A tolerance without a unit is wrong usage.
    let out = nape_check(&[path.as_os_str(), "--pivot-tolerance".as_ref(), "5".as_ref()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("has no unit"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn a_missing_file_exits_2_naming_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    let missing = dir.path().join("no-such-model.nape");
    let out = nape_check(&[missing.as_os_str()]);
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(err.contains(&missing.display().to_string()), "{err}");
    let out = nape_check(&[missing.as_os_str(), "--json".as_ref()]);
    assert_eq!(out.status.code(), Some(2));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(json["readable"], false);
    assert!(
        json["error"]
            .as_str()
            .is_some_and(|e| e.contains("no-such-model.nape"))
    );
    // A directory is unreadable too; no arguments is wrong usage.
    let out = nape_check(&[dir.path().as_os_str()]);
    assert_eq!(out.status.code(), Some(2));
    let out = nape_check(&[]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_truncated_file_exits_2_naming_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = write_sample(dir.path(), |_| {});
    let bytes = std::fs::read(&path).expect("reads");
    std::fs::write(&path, &bytes[..bytes.len() - 100]).expect("writes");
    let out = nape_check(&[path.as_os_str()]);
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(
        err.contains(&path.display().to_string()) && err.contains("not a readable nape model"),
        "{err}"
    );
    assert!(out.stdout.is_empty(), "{}", text(&out.stdout));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Flipped and truncated files: exit 0, 1 or 2, never a panic, and the JSON parses.
    #[test]
    fn no_input_makes_the_binary_panic(
        flips in prop::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 0..6),
        cut in any::<Option<prop::sample::Index>>(),
    ) {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = write_sample(dir.path(), |_| {});
        let mut bytes = std::fs::read(&path).expect("reads");
        for (at, x) in &flips {
            let i = at.index(bytes.len());
            bytes[i] ^= x;
        }
        if let Some(cut) = cut {
            bytes.truncate(cut.index(bytes.len()));
        }
        std::fs::write(&path, &bytes).expect("writes");
        let out = nape_check(&[path.as_os_str(), "--json".as_ref()]);
        let code = out.status.code();
        prop_assert!(matches!(code, Some(0..=2)), "{:?}", code);
        prop_assert!(!text(&out.stderr).contains("panicked"));
        let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
        prop_assert_eq!(json["ok"].as_bool(), Some(code == Some(0)));
    }
}
