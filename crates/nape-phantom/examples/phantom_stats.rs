//! Generates the phantom, prints per-part statistics and the generation time, and optionally
//! writes plain OBJ files: `cargo run --release --example phantom_stats -- [res] [seed] [dir]`.

use std::io::Write;
use std::time::Instant;

use nape_mesh::topology::assess;
use nape_phantom::{PhantomOptions, generate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let resolution = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(2);
    let seed = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let dir = args.get(3);
    let opts = PhantomOptions {
        resolution,
        seed,
        dirty: false,
    };
    let t = Instant::now();
    let ph = generate(&opts)?;
    println!(
        "generated resolution {resolution} seed {seed} in {:.3} s",
        t.elapsed().as_secs_f64()
    );
    let mut total = 0;
    for p in &ph.parts {
        let q = assess(&p.mesh);
        total += q.triangles;
        let mut min_angle = 180.0f64;
        for f in &p.mesh.faces {
            let v: Vec<_> = f.iter().map(|&i| p.mesh.positions[i as usize]).collect();
            for k in 0..3 {
                let a = v[(k + 1) % 3] - v[k];
                let b = v[(k + 2) % 3] - v[k];
                let ang = a.angle(&b).to_degrees();
                if ang.is_finite() {
                    min_angle = min_angle.min(ang);
                }
            }
        }
        println!(
            "{:28} tris {:6} closed {} manifold {} oriented {} comps {} vol {:9.3} cm3 selfx {} minangle {:5.1}",
            p.stem,
            q.triangles,
            q.closed,
            q.manifold,
            q.oriented_outward,
            q.components,
            q.volume_m3 * 1e6,
            q.self_intersections,
            min_angle
        );
        if q.self_intersections > 0 {
            let pairs = nape_mesh::clean::self_intersecting_faces(&p.mesh);
            let mut zs: Vec<String> = pairs
                .iter()
                .take(6)
                .map(|&(a, _)| {
                    let f = &p.mesh.faces[a as usize];
                    let c = (p.mesh.positions[f[0] as usize].coords
                        + p.mesh.positions[f[1] as usize].coords
                        + p.mesh.positions[f[2] as usize].coords)
                        / 3.0
                        * 1000.0;
                    format!("({:.0},{:.0},{:.0})", c.x, c.y, c.z)
                })
                .collect();
            zs.dedup();
            println!("   selfx at {}", zs.join(" "));
            let vs: Vec<String> = pairs
                .iter()
                .take(8)
                .map(|&(a, b)| {
                    format!(
                        "{:?}/{:?}",
                        p.mesh.faces[a as usize].as_slice(),
                        p.mesh.faces[b as usize].as_slice()
                    )
                })
                .collect();
            println!("   pairs {}", vs.join(" "));
            if std::env::var("PHANTOM_PAIRS").is_ok() {
                for &(a, b) in pairs.iter().take(3) {
                    for f in [a, b] {
                        let pts: Vec<String> = p.mesh.faces[f as usize]
                            .iter()
                            .map(|&i| {
                                let q = p.mesh.positions[i as usize] * 1000.0;
                                format!("({:.2},{:.2},{:.2})", q.x, q.y, q.z)
                            })
                            .collect();
                        println!("      face {f}: {}", pts.join(" "));
                    }
                }
            }
        }
        if !q.manifold || !q.oriented_outward {
            println!(
                "   nm edges {} nm verts {} boundary {} consistent {}",
                q.non_manifold_edges,
                q.non_manifold_vertices,
                q.boundary_edges,
                q.consistently_oriented
            );
        }
        if let Some(d) = dir {
            std::fs::create_dir_all(d)?;
            let mut f =
                std::io::BufWriter::new(std::fs::File::create(format!("{d}/{}.obj", p.stem))?);
            for v in &p.mesh.positions {
                writeln!(f, "v {} {} {}", v.x, v.y, v.z)?;
            }
            for t in &p.mesh.faces {
                writeln!(f, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
            }
        }
    }
    println!("total triangles {total}");
    Ok(())
}
