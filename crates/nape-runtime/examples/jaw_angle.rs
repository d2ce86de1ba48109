//! The mandible's angle at the TMJ over a baked scene (the rig's passive-support measurement,
//! docs/rig.md "Tried, not adopted: passive support"): `cargo run --release -p nape-runtime
//! --example jaw_angle -- FILE [dt]`. Steps the whole scene with the default options and
//! prints the TMJ angle's range (positive opens) and the time of its largest opening.

use nape_runtime::{Options, World};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).ok_or("usage: jaw_angle FILE [dt]")?;
    let dt: f64 = args.get(2).map_or(Ok(1.0 / 60.0), |s| s.parse())?;
    let model = nape_format::read_file(std::path::Path::new(path))?;
    let duration = model.scene.as_ref().map_or(3.0, |s| s.duration);
    let tmj = model
        .joints
        .iter()
        .position(|j| j.name == "TMJ")
        .ok_or("no joint named TMJ")?;
    let mut world = World::new(&model, Options::default())?;
    let steps = (duration / dt).round() as usize;
    let (mut lo, mut hi, mut at) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    let mut samples = Vec::new();
    for s in 0..steps {
        world.step(dt)?;
        let a = world.joint_angles(tmj)[0];
        if a > hi {
            hi = a;
            at = world.time();
        }
        lo = lo.min(a);
        if s % (steps / 12).max(1) == 0 {
            samples.push(format!("{:.2}", a.to_degrees()));
        }
    }
    println!(
        "{path}: TMJ angle min {:.2} deg, max {:.2} deg at {:.2} s; samples (deg): {}",
        lo.to_degrees(),
        hi.to_degrees(),
        at,
        samples.join(" ")
    );
    Ok(())
}
