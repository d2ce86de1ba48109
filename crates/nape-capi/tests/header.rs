//! `include/nape.h` is what cbindgen generates from this crate today: a stale header fails
//! this test with the command that regenerates it.

#![allow(clippy::expect_used)]

use std::path::Path;

fn generate() -> String {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let bindings = cbindgen::Builder::new()
        .with_crate(dir)
        .with_config(config)
        .generate()
        .expect("cbindgen could not generate the header");
    let mut out = Vec::new();
    bindings.write(&mut out);
    String::from_utf8(out).expect("cbindgen wrote UTF-8")
}

#[test]
fn the_committed_header_is_what_cbindgen_generates() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("include/nape.h");
    let generated = generate();
    if std::env::var_os("NAPE_BLESS").is_some_and(|v| v == "1") {
        std::fs::write(&path, &generated).expect("write include/nape.h");
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "{} is out of date with the Rust sources of nape-capi: regenerate it with\n  \
         NAPE_BLESS=1 cargo test -p nape-capi --test header\nand commit it",
        path.display()
    );
}

#[test]
fn the_header_declares_every_entry_point_the_docs_name() {
    let generated = generate();
    for name in [
        "nape_last_error",
        "nape_model_load_file",
        "nape_model_load_bytes",
        "nape_world_new",
        "nape_world_step",
        "nape_world_skin_positions",
        "nape_world_body_poses",
        "nape_world_fe_nodes_borrow",
        "nape_state_digest",
        "NAPE_STATUS_BUFFER_TOO_SMALL",
    ] {
        assert!(generated.contains(name), "nape.h lacks {name}");
    }
}
