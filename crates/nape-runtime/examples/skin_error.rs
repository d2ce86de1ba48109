//! RMS skin error of a run against a reference run at dt/32 with Newton iterations to
//! convergence (the figure issue 6 asks for): `cargo run --release -p nape-runtime --example
//! skin_error -- FILE [seconds] [dt] [be|tr|bdf2] [newton] [direct|stale:N]`. Reads the model
//! file (the runtime library reads none). `NAPE_REFERENCE=PATH` keeps the reference run's
//! skin frames in PATH (raw little-endian f64) and reuses them when PATH exists;
//! `NAPE_REFERENCE_SUBSTEPS` (32) and `NAPE_REFERENCE_NEWTON` (20) change the reference
//! (1 and 0: the direct solve at the same step, to isolate a solver's own error) and
//! `NAPE_REFERENCE_INTEGRATOR=bdf2` its integrator (backward Euler);
//! `NAPE_TEST_SUBSTEPS=k` runs the tested setting at dt/k, compared every k steps;
//! `NAPE_MODES=r` and `NAPE_REFERENCE_MODES=r` run the tested setting and the reference with
//! reduced FE pieces (`Options::reduced_modes`; `NAPE_MIN_NODES=n`, both runs: only pieces of
//! n nodes or more, `Options::reduced_min_nodes`); `NAPE_JAW_FORCE=F` pushes the body named
//! `mandible` up with F newtons at its centre of mass in both runs (a stand-in for jaw-closing
//! tone, docs/runtime.md "Reduced FE pieces").

use nape_runtime::{Integrator, Options, World};

mod solver_arg;

type Frames = Vec<Vec<[f64; 3]>>;

/// An environment variable's value, or `default` when unset or unparsable.
fn env_or(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The reference frames from `path`, if it holds `frames` frames of `vertices` vertices.
///
/// The format (raw little-endian f64, frame by vertex by x y z) is `nape-bench`'s reference
/// cache (`tools/nape-bench/src/reference.rs`, the reader and writer that checks a sidecar
/// too); this example keeps its own short loop because the runtime must not depend on a tool.
fn load_reference(path: &str, frames: usize, vertices: usize) -> Option<Frames> {
    let bytes = std::fs::read(path).ok()?;
    if bytes.len() != frames * vertices * 24 {
        return None;
    }
    let mut values = bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")));
    Some(
        (0..frames)
            .map(|_| {
                (0..vertices)
                    .map(|_| [0; 3].map(|_| values.next().expect("sized above")))
                    .collect()
            })
            .collect(),
    )
}

fn run(
    model: &nape_format::Model,
    options: Options,
    dt: f64,
    frames: usize,
    substeps: usize,
) -> Result<Vec<Vec<[f64; 3]>>, Box<dyn std::error::Error>> {
    let mut world = World::new(model, options)?;
    if let Ok(f) = std::env::var("NAPE_JAW_FORCE") {
        let f: f64 = f.parse()?;
        if let Some(b) = model.bodies.iter().position(|b| b.name == "mandible") {
            world.set_body_force(b, [0.0, 0.0, f])?;
        }
    }
    let mut out = Vec::new();
    let mut skin = Vec::new();
    for f in 0..frames {
        for s in 0..substeps {
            world
                .step(dt)
                .map_err(|e| format!("frame {f} substep {s}: {e}"))?;
        }
        world.skin_positions(&mut skin);
        out.push(skin.clone());
    }
    Ok(out)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .ok_or("usage: skin_error FILE [seconds] [dt] [be|tr|bdf2] [newton]")?;
    let seconds: f64 = args.get(2).map_or(Ok(0.5), |s| s.parse())?;
    let dt: f64 = args.get(3).map_or(Ok(1.0 / 60.0), |s| s.parse())?;
    let integrator = match args.get(4).map(String::as_str) {
        Some("tr") => Integrator::Trapezoidal,
        Some("bdf2") => Integrator::Bdf2,
        _ => Integrator::BackwardEuler,
    };
    let newton: usize = args.get(5).map_or(Ok(0), |s| s.parse())?;
    // `stale:N`: the factor refreshed every N steps (1 without N).
    let linear_solver = solver_arg::linear_solver(args.get(6).map(String::as_str), 1);
    let model = nape_format::read_file(std::path::Path::new(path))?;
    let frames = (seconds / dt).round() as usize;
    let reference = Options {
        integrator: match std::env::var("NAPE_REFERENCE_INTEGRATOR").as_deref() {
            Ok("bdf2") => Integrator::Bdf2,
            _ => Integrator::BackwardEuler,
        },
        newton_iterations: env_or("NAPE_REFERENCE_NEWTON", 20),
        newton_tolerance: 1e-9,
        end_of_step_evaluation: false,
        reduced_modes: env_or("NAPE_REFERENCE_MODES", 0),
        reduced_min_nodes: env_or("NAPE_MIN_NODES", 0),
        ..Options::default()
    };
    let cache = std::env::var("NAPE_REFERENCE").ok();
    let vertices = model.skin.vertices.len();
    let want = match cache
        .as_deref()
        .and_then(|p| load_reference(p, frames, vertices))
    {
        Some(w) => w,
        None => {
            let t = std::time::Instant::now();
            let sub = env_or("NAPE_REFERENCE_SUBSTEPS", 32);
            let want = run(&model, reference, dt / sub as f64, frames, sub)?;
            eprintln!(
                "reference: {frames} frames x {sub} substeps in {:.1} s",
                t.elapsed().as_secs_f64()
            );
            if let Some(p) = &cache {
                let bytes: Vec<u8> = want
                    .iter()
                    .flatten()
                    .flatten()
                    .flat_map(|v| v.to_le_bytes())
                    .collect();
                std::fs::write(p, bytes)?;
            }
            want
        }
    };
    let test = Options {
        integrator,
        newton_iterations: newton,
        newton_tolerance: 1e-9,
        linear_solver,
        end_of_step_evaluation: false,
        reduced_modes: env_or("NAPE_MODES", 0),
        reduced_min_nodes: env_or("NAPE_MIN_NODES", 0),
        ..Options::default()
    };
    let k = env_or("NAPE_TEST_SUBSTEPS", 1);
    let got = run(&model, test, dt / k as f64, frames, k)?;
    let (mut sum, mut count, mut max): (f64, usize, f64) = (0.0, 0, 0.0);
    let mut moved: f64 = 0.0;
    for (g, w) in got.iter().zip(&want) {
        for (a, b) in g.iter().zip(w) {
            let d2 = (0..3).map(|c| (a[c] - b[c]).powi(2)).sum::<f64>();
            sum += d2;
            count += 1;
            max = max.max(d2.sqrt());
        }
    }
    // The error by what carries each vertex: a static binding, a rigid body, an FE body.
    let carrier = |v: usize| -> String {
        let b = &model.skin.bindings[v];
        let kind = if b.kind == nape_format::BindingKind::Static {
            "static"
        } else {
            "bound"
        };
        let on = match model.anchors.get(b.anchor as usize) {
            Some(nape_format::Anchor::Rigid { body, .. }) => {
                model.bodies[*body as usize].name.clone()
            }
            Some(nape_format::Anchor::FeElement { fe_body, .. })
            | Some(nape_format::Anchor::FeNode { fe_body, .. }) => {
                model.fe_bodies[*fe_body as usize].name.clone()
            }
            _ => "world".into(),
        };
        format!("{kind} to {on}")
    };
    let mut groups: std::collections::BTreeMap<String, (f64, usize, f64)> = Default::default();
    for (g, w) in got.iter().zip(&want) {
        for (v, (a, b)) in g.iter().zip(w).enumerate() {
            let d2 = (0..3).map(|c| (a[c] - b[c]).powi(2)).sum::<f64>();
            let e = groups.entry(carrier(v)).or_default();
            e.0 += d2;
            e.1 += 1;
            e.2 = e.2.max(d2.sqrt());
        }
    }
    let per_frame: Vec<String> = got
        .iter()
        .zip(&want)
        .step_by((got.len() / 12).max(1))
        .map(|(g, w)| {
            let s: f64 = g
                .iter()
                .zip(w)
                .map(|(a, b)| (0..3).map(|c| (a[c] - b[c]).powi(2)).sum::<f64>())
                .sum();
            format!("{:.2}", 1e3 * (s / g.len().max(1) as f64).sqrt())
        })
        .collect();
    eprintln!(
        "  RMS by frame (mm, every {}th): {}",
        (got.len() / 12).max(1),
        per_frame.join(" ")
    );
    for (name, (sum, count, max)) in &groups {
        eprintln!(
            "  {name}: {} vertices, RMS {:.4} mm, max {:.4} mm",
            count / got.len().max(1),
            1e3 * (sum / *count as f64).sqrt(),
            1e3 * max
        );
    }
    for (a, b) in want.last().into_iter().flatten().zip(&want[0]) {
        moved = moved.max((0..3).map(|c| (a[c] - b[c]).powi(2)).sum::<f64>().sqrt());
    }
    println!(
        "{path}: {integrator:?}, newton {newton}, dt {dt:.5} s over {seconds} s: RMS skin error {:.4} mm, max {:.4} mm (reference: {:?}, dt/32, Newton to 1e-9 m; skin moves up to {:.1} mm)",
        1e3 * (sum / count.max(1) as f64).sqrt(),
        1e3 * max,
        reference.integrator,
        1e3 * moved
    );
    Ok(())
}
