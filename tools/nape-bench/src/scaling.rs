//! How step time grows with the model: the time per step (backward Euler, one linearized
//! solve, one thread) of each model, and the exponent `k` of `time ∝ unknowns^k` by least
//! squares on the logarithms.

use std::path::Path;

use nape_runtime::World;
use serde::Serialize;

use crate::BenchError;
use crate::clock::Clocks;
use crate::speed::Setting;

/// Steps taken before the timed ones (first-step allocations, caches).
const WARMUP_STEPS: usize = 2;

/// One model's size and time per step.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Point {
    /// What the model is (`phantom, resolution 2`, or its file name).
    pub label: String,
    /// The phantom's resolution, when it is one.
    pub resolution: Option<u32>,
    /// The model file.
    pub file: String,
    /// Velocity unknowns.
    pub unknowns: usize,
    /// Constraint rows.
    pub constraint_rows: usize,
    /// FE elements.
    pub elements: usize,
    /// Skin vertices.
    pub skin_vertices: usize,
    /// Entries of the KKT matrix's lower triangle.
    pub kkt_entries: usize,
    /// Entries of the factor.
    pub factor_entries: usize,
    /// Timed steps.
    pub steps: usize,
    /// On-CPU time of the stepping thread per step, ms.
    pub cpu_ms_per_step: Option<f64>,
    /// Wall time per step, ms.
    pub wall_ms_per_step: f64,
}

/// Loads `file` and times `steps` steps of `dt` of its scene after [`WARMUP_STEPS`].
pub fn measure(
    file: &Path,
    label: String,
    resolution: Option<u32>,
    dt: f64,
    steps: usize,
    reduced_modes: usize,
) -> Result<Point, BenchError> {
    let model = nape_format::read_file(file).map_err(|e| BenchError::Model {
        path: file.to_path_buf(),
        message: e.to_string(),
    })?;
    let what = file.display().to_string();
    let setting = Setting {
        integrator: crate::speed::BenchIntegrator::BackwardEuler,
        threads: 1,
        newton_iterations: 0,
        reduced_modes,
        reduced_min_nodes: 0,
    };
    let mut world =
        World::new(&model, setting.options()).map_err(|source| BenchError::Runtime {
            what: what.clone(),
            source,
        })?;
    let mut clocks = Clocks::start();
    for step in 0..WARMUP_STEPS + steps {
        if step == WARMUP_STEPS {
            clocks = Clocks::start();
        }
        world.step(dt).map_err(|source| BenchError::Step {
            what: what.clone(),
            step,
            source,
        })?;
    }
    let total = clocks.elapsed();
    let (kkt_entries, factor_entries) = world.system_size();
    let n = steps.max(1) as f64;
    Ok(Point {
        label,
        resolution,
        file: file.display().to_string(),
        unknowns: world.dofs(),
        constraint_rows: world.constraint_rows(),
        elements: model.fe_bodies.iter().map(|f| f.element_kinds.len()).sum(),
        skin_vertices: model.skin.vertices.len(),
        kkt_entries,
        factor_entries,
        steps,
        cpu_ms_per_step: total.thread_cpu.map(|c| 1e3 * c / n),
        wall_ms_per_step: 1e3 * total.wall / n,
    })
}

/// The slope of `ln y` against `ln x` by least squares; `None` with fewer than two distinct
/// `x` or any value that is not positive and finite.
pub fn fit_exponent(points: &[(f64, f64)]) -> Option<f64> {
    if points
        .iter()
        .any(|&(x, y)| !(x > 0.0 && y > 0.0 && x.is_finite() && y.is_finite()))
    {
        return None;
    }
    let n = points.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = points.iter().map(|(x, y)| (x.ln(), y.ln())).unzip();
    let mx = lx.iter().sum::<f64>() / n;
    let my = ly.iter().sum::<f64>() / n;
    let sxx: f64 = lx.iter().map(|x| (x - mx).powi(2)).sum();
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    (sxx > 1e-12).then(|| sxy / sxx)
}

/// The exponent of the points' time per step (on-CPU where every point has it, else wall)
/// against `size` (unknowns, factor entries...), and which clock it used.
pub fn exponent(points: &[Point], size: impl Fn(&Point) -> usize) -> (Option<f64>, &'static str) {
    let cpu: Option<Vec<(f64, f64)>> = points
        .iter()
        .map(|p| p.cpu_ms_per_step.map(|c| (size(p) as f64, c)))
        .collect();
    match cpu {
        Some(xy) => (fit_exponent(&xy), "on-CPU"),
        None => {
            let xy: Vec<(f64, f64)> = points
                .iter()
                .map(|p| (size(p) as f64, p.wall_ms_per_step))
                .collect();
            (fit_exponent(&xy), "wall")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_recovers_a_power_law() {
        let pts: Vec<(f64, f64)> = [1e3, 3e3, 1e4, 3e4]
            .iter()
            .map(|&x: &f64| (x, 2e-3 * x.powf(1.37)))
            .collect();
        let k = fit_exponent(&pts).expect("fit");
        assert!((k - 1.37).abs() < 1e-12, "{k}");
        assert_eq!(fit_exponent(&pts[..1]), None);
        assert_eq!(fit_exponent(&[(5.0, 1.0), (5.0, 2.0)]), None);
        assert_eq!(fit_exponent(&[(5.0, 1.0), (6.0, 0.0)]), None);
    }

    #[test]
    fn the_sample_model_is_measured() {
        let dir = tempfile::tempdir().expect("tempdir");
        let file = dir.path().join("s.nape");
        nape_format::write_file(&nape_format::sample::sample_model(), &file).expect("write");
        let p = measure(&file, "sample".into(), None, 1.0 / 60.0, 3, 0).expect("measure");
        assert!(p.unknowns > 0 && p.factor_entries >= p.unknowns, "{p:?}");
        assert!(p.wall_ms_per_step > 0.0 && p.wall_ms_per_step.is_finite());
        // Reduced: the FE nodes' unknowns are replaced by a frame and modes per piece.
        let r = measure(&file, "sample".into(), None, 1.0 / 60.0, 3, 4).expect("reduced");
        assert!(r.unknowns < p.unknowns, "{r:?} vs {p:?}");
        let e = measure(&dir.path().join("none.nape"), "x".into(), None, 0.1, 1, 0)
            .expect_err("missing");
        assert!(e.to_string().contains("none.nape"), "{e}");
    }
}
