//! Prints what nape reads from mesh files: `meshinfo <unit> <file>... [--group NAME]`.
use std::path::Path;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some((unit, rest)) = args.split_first() else {
        eprintln!("usage: meshinfo <unit> <file>... [--group NAME]");
        std::process::exit(2);
    };
    let Ok(units) = unit.parse() else {
        eprintln!("unknown unit {unit:?}");
        std::process::exit(2);
    };
    let mut opts = nape_meshio::ReadOptions::new(units);
    let mut files = Vec::new();
    let mut it = rest.iter();
    while let Some(a) = it.next() {
        if a == "--group" {
            opts.group = it.next().cloned();
        } else {
            files.push(a.clone());
        }
    }
    for f in files {
        let start = std::time::Instant::now();
        match nape_meshio::read_mesh(Path::new(&f), &opts) {
            Ok(m) => {
                let (lo, hi) = m.bounds().unwrap_or_default();
                println!(
                    "{f}: {} vertices, {} faces, {} groups, bounds {:?}..{:?} m, {:.1} ms",
                    m.vertex_count(),
                    m.face_count(),
                    m.groups.len(),
                    lo.coords.as_slice(),
                    hi.coords.as_slice(),
                    start.elapsed().as_secs_f64() * 1e3
                );
            }
            Err(e) => println!("error: {e}"),
        }
    }
}
