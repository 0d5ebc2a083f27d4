//! The reference fit of the original GPDM code, rerun with this crate.
//!
//! `cargo run --release --example gpdm_reference`
//!
//! Reads `../shared/reference/gpdm-07_01/` (or `$IDRPPO_SHARED/reference/gpdm-07_01`):
//! CMU 07_01, 130 frames x 50 channels, from the whitened-PCA start `X0_pca.csv`, and runs
//! the 100 x 10 schedule (closed-form W, then 10 L-BFGS steps). Prints the objective at
//! every tenth outer iteration, the final objective against the original's -3617.388,
//! wall time and evaluation counts.

use std::time::Instant;

use idrppo::gidrm::{Gidrm, Start, TrainingSet};
use idrppo::observer::Progress;
use idrppo::shared::{read_csv_matrix, shared_path};
use idrppo::Iterations;

/// The original GPDM code's final objective for this fit (reference README).
const ORIGINAL_FINAL: f64 = -3617.388;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let Some(dir) = shared_path("reference/gpdm-07_01") else {
        eprintln!("reference data not found: set IDRPPO_SHARED to the shared folder (expected ../shared/reference/gpdm-07_01)");
        std::process::exit(2);
    };
    let y = read_csv_matrix(&dir.join("Y_centered.csv"))?;
    let x0 = read_csv_matrix(&dir.join("X0_pca.csv"))?;
    println!(
        "data: {} frames x {} channels (CMU 07_01), linear algebra: {}",
        y.nrows(),
        y.ncols(),
        idrppo::linalg::backend_name()
    );
    let (outer, inner) = (100, 10);
    let gidrm =
        Gidrm::builder().iterations(Iterations::new(outer, inner)).tolerance(0.0).build()?;
    let clock = Instant::now();
    let mut reached: Option<(usize, f64)> = None;
    let model = gidrm.fit_with(
        &TrainingSet::new(y),
        Start { latent: Some(x0), hyper: None, inducing: None },
        &mut |p: &Progress| {
            if reached.is_none() && p.objective <= ORIGINAL_FINAL {
                reached = Some((p.iteration + 1, clock.elapsed().as_secs_f64()));
            }
            if p.iteration % 10 == 9 || p.iteration == 0 {
                println!(
                    "outer {:3}: L = {:12.4}  {:7.3} s",
                    p.iteration + 1,
                    p.objective,
                    clock.elapsed().as_secs_f64()
                );
            }
        },
    )?;
    let secs = clock.elapsed().as_secs_f64();
    match reached {
        Some((outer, t)) => println!(
            "the original's final objective {ORIGINAL_FINAL} was reached at outer iteration {outer}, after {t:.3} s"
        ),
        None => println!("the original's final objective {ORIGINAL_FINAL} was not reached"),
    }
    let r = model.report();
    let h = model.hyperparameters();
    println!("final L = {:.4} (original GPDM code: -3617.388; lower is better)", r.final_objective);
    println!(
        "{} outer x {} inner iterations ({} inner in total), {} objective+gradient evaluations, {:.3} s wall ({:.3} ms per evaluation)",
        r.outer_iterations, inner, r.inner_iterations, r.evaluations, secs, 1e3 * secs / r.evaluations as f64
    );
    println!(
        "beta = [{:.5}, {:.1}], alpha = [rbf {:.6}, width {:.5}, linear {:.5}, precision {:.2}], max jitter {:e}, line-search stops {}",
        h.observation.inv_width, h.observation.precision, h.dynamics.rbf_amplitude, h.dynamics.rbf_inv_width,
        h.dynamics.linear, h.dynamics.precision, r.max_jitter, r.line_search_stops
    );
    println!("original: theta = [0.46089, 1, 16910.0], thetad = [linear 0.48050, width 1.54124, rbf 0.028190, precision 8591.96]; 25.8 s in Octave");
    Ok(())
}
