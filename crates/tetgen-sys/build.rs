//! Finds Debian's TetGen (`/usr/include/tetgen.h`, `libtet.so`), compiles the C++ shim and
//! links `libtet`. Fails with the install command when TetGen is missing.
//!
//! Override the search with `TETGEN_INCLUDE_DIR` and `TETGEN_LIB_DIR`.

use std::path::{Path, PathBuf};

const INSTALL: &str = "apt-get install -y libtet1.5-dev";

fn main() {
    println!("cargo:rerun-if-changed=shim/tetgen_shim.cpp");
    println!("cargo:rerun-if-env-changed=TETGEN_INCLUDE_DIR");
    println!("cargo:rerun-if-env-changed=TETGEN_LIB_DIR");

    let include_dirs: Vec<PathBuf> = match std::env::var_os("TETGEN_INCLUDE_DIR") {
        Some(d) => vec![PathBuf::from(d)],
        None => vec![
            PathBuf::from("/usr/include"),
            PathBuf::from("/usr/local/include"),
        ],
    };
    let Some(include) = include_dirs.iter().find(|d| d.join("tetgen.h").is_file()) else {
        fail(&format!(
            "tetgen.h not found in {}",
            include_dirs
                .iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    };

    let multiarch = format!(
        "/usr/lib/{}-linux-gnu",
        std::env::var("CARGO_CFG_TARGET_ARCH").unwrap_or_else(|_| "x86_64".into())
    );
    let lib_dirs: Vec<PathBuf> = match std::env::var_os("TETGEN_LIB_DIR") {
        Some(d) => vec![PathBuf::from(d)],
        None => [
            multiarch.as_str(),
            "/usr/lib",
            "/usr/local/lib",
            "/usr/lib64",
        ]
        .iter()
        .map(PathBuf::from)
        .collect(),
    };
    let Some(lib) = lib_dirs.iter().find(|d| has_libtet(d)) else {
        fail(&format!(
            "libtet.so not found in {}",
            lib_dirs
                .iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    };

    cc::Build::new()
        .cpp(true)
        .file("shim/tetgen_shim.cpp")
        .include(include)
        .define("TETLIBRARY", None)
        .flag_if_supported("-std=c++11")
        .flag_if_supported("-Wno-unused-parameter")
        .compile("nape_tetgen_shim");

    println!("cargo:rustc-link-search=native={}", lib.display());
    println!("cargo:rustc-link-lib=dylib=tet");
}

fn has_libtet(dir: &Path) -> bool {
    dir.join("libtet.so").exists() || dir.join("libtet.a").exists()
}

fn fail(what: &str) -> ! {
    eprintln!("error: TetGen is missing: {what}");
    eprintln!("install it with: {INSTALL}");
    eprintln!("(or set TETGEN_INCLUDE_DIR and TETGEN_LIB_DIR)");
    panic!("TetGen is missing ({what}); install it with: {INSTALL}");
}
