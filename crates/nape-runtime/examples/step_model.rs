//! Loads a baked model (`.nape`) and steps its scene, printing the model's size and the
//! time spent per step: `cargo run --release -p nape-runtime --example step_model -- FILE
//! [STEPS] [dt] [be|tr|bdf2] [direct|stale:N] [newton] [threads] [end|noend]` (`NAPE_STALE_TOL`
//! sets the stale factor's GMRES tolerance, default 1e-8; `NAPE_WARP` warps it; `NAPE_MODES=r`
//! reduces the FE pieces to a frame and r modes each, `Options::reduced_modes`, and
//! `NAPE_MIN_NODES=n` only those of n nodes or more, `Options::reduced_min_nodes`). The runtime
//! library itself reads no files; this example does, through `nape_format::read_file`.

use std::time::Instant;

use nape_runtime::{Integrator, Options, World};

mod solver_arg;

/// Nanoseconds this process has spent on a CPU (Linux `/proc/self/schedstat`), if readable:
/// the machine is shared, so wall time overstates the cost.
fn cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Peak resident memory of this process, MiB (Linux `VmHWM`), if readable.
fn peak_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .ok_or("usage: step_model FILE [STEPS] [dt] [be|tr|bdf2] [direct|stale:N] [newton]")?;
    let steps: usize = args.get(2).map_or(Ok(60), |s| s.parse())?;
    let dt: f64 = args.get(3).map_or(Ok(1.0 / 60.0), |s| s.parse())?;
    let integrator = match args.get(4).map(String::as_str) {
        Some("be") => Integrator::BackwardEuler,
        Some("bdf2") => Integrator::Bdf2,
        _ => Integrator::Trapezoidal,
    };
    let linear_solver = solver_arg::linear_solver(args.get(5).map(String::as_str), 10);
    let newton: usize = args.get(6).map_or(Ok(0), |s| s.parse())?;
    let threads: usize = args.get(7).map_or(Ok(1), |s| s.parse())?;
    let end_eval = args.get(8).is_some_and(|s| s == "end");
    let t = Instant::now();
    let mut model = nape_format::read_file(std::path::Path::new(path))?;
    if std::env::var("NAPE_NO_SKIN").is_ok() {
        // Measurement aid: the skin's vertices become fixed points, so the FE and rigid
        // system is solved without the skin's unknowns.
        let vertices = model.skin.vertices.clone();
        for a in &mut model.anchors {
            if let nape_format::Anchor::SkinVertex { vertex } = a {
                *a = nape_format::Anchor::World {
                    point: vertices[*vertex as usize],
                };
            }
        }
        model.skin = Default::default();
    }
    let read = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let options = Options {
        integrator,
        linear_solver,
        newton_iterations: newton,
        newton_tolerance: 1e-8,
        threads,
        end_of_step_evaluation: end_eval,
        warp_stale_factor: std::env::var("NAPE_WARP").is_ok(),
        reduced_modes: std::env::var("NAPE_MODES")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0),
        reduced_min_nodes: std::env::var("NAPE_MIN_NODES")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0),
        ..Options::default()
    };
    let mut world = World::new(&model, options)?;
    let build = t.elapsed().as_secs_f64();
    let elements: usize = model.fe_bodies.iter().map(|f| f.element_kinds.len()).sum();
    let (nnz, factor) = world.system_size();
    println!(
        "{path}: {} bodies, {} joints, {} FE bodies ({elements} elements), {} springs, {} actuators, {} skin vertices ({} particles); {} unknowns + {} constraint rows; KKT nnz {nnz}, factor nnz {factor}",
        model.bodies.len(),
        model.joints.len(),
        model.fe_bodies.len(),
        model.springs.len(),
        model.actuators.len(),
        model.skin.vertices.len(),
        world.particle_count(),
        world.dofs(),
        world.constraint_rows(),
    );
    println!(
        "read {read:.3} s, World::new {build:.3} s; {integrator:?}, {linear_solver:?}, newton {newton}, dt {dt}"
    );
    let (mut assemble, mut factor_s, mut solve, mut factorizations, mut iterations) =
        (0.0, 0.0, 0.0, 0, 0);
    let mut skin0 = Vec::new();
    world.skin_positions(&mut skin0);
    let t = Instant::now();
    let cpu0 = cpu_ns();
    let mut inverted = 0;
    for s in 0..steps {
        let r = world.step(dt).map_err(|e| format!("step {s}: {e}"))?;
        assemble += r.assemble_seconds;
        factor_s += r.factor_seconds;
        solve += r.solve_seconds;
        factorizations += r.factorizations;
        iterations += r.linear_iterations;
        inverted = inverted.max(r.inverted_elements);
    }
    let wall = t.elapsed().as_secs_f64();
    let cpu = cpu_ns().zip(cpu0).map(|(b, a)| (b - a) as f64 * 1e-9);
    let mut skin = Vec::new();
    world.skin_positions(&mut skin);
    let moved = skin
        .iter()
        .zip(&skin0)
        .map(|(a, b)| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max);
    let n = steps as f64;
    if let Some(cpu) = cpu {
        println!(
            "on-CPU {cpu:.3} s: {:.1} steps per CPU second ({:.2} ms per step)",
            n / cpu,
            1e3 * cpu / n
        );
    }
    println!(
        "{steps} steps in {wall:.3} s: {:.1} steps/s; per step: assemble {:.2} ms, factor {:.2} ms ({factorizations} factorizations), solve {:.2} ms ({iterations} GMRES iterations); max inverted {inverted}; skin moved up to {:.1} mm; energy {:?}",
        n / wall,
        1e3 * assemble / n,
        1e3 * factor_s / n,
        1e3 * solve / n,
        1e3 * moved,
        world.energy(),
    );
    if let Some(peak) = peak_mib() {
        println!("peak resident memory {peak:.0} MiB");
    }
    Ok(())
}
