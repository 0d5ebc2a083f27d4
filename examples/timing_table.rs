//! The paper's Table 1 rows (wall time of: generating running, generating missing walking
//! frames, the error test) for IDRPPO, IDRNPPO and the observed-bridge placement, on a
//! motion of about 130 frames.
//!
//! ```text
//! cargo run --release --example timing_table
//! ```
//! Running: a generated 132-frame walk with its paired run (the model needs paired
//! sequences of equal length); fit with the run as type II, then transfer a new walk.
//! Missing frames: CMU 35_29 (125 frames, 30 fps) with a 30-frame gap (frames 50..80), or
//! the generated walk when the shared data is absent. Error test: forward kinematics and
//! joint-position error of the filled motion. Two iteration budgets: the crate defaults
//! (50x10 / 20x10 / 20x10) and the reduced budget of the experiments (20x10 / 10x10 / 20x10).

use std::time::Instant;

use idrppo::eval::{mean_joint_error, ModelChannels};
use idrppo::idrppo::GapPlacement;
use idrppo::motion::fk::joint_positions_mm;
use idrppo::motion::generate::{walk_run_pair, GaitParams};
use idrppo::motion::{amc, asf, Motion};
use idrppo::Iterations;
use idrppo::{Idrppo, TrainingSet};
use ndarray::s;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut wp = GaitParams::walk();
    wp.noise_deg = 0.3;
    wp.seed = 7;
    let (walk, run) = walk_run_pair(&wp, &GaitParams::run())?;
    let mut tp = wp.clone();
    tp.seed = 99;
    tp.phase = 0.37;
    tp.n_cycles = 2;
    let (test_walk, _) = walk_run_pair(&tp, &GaitParams::run())?;
    let (gap_label, gap_motion): (String, Motion) = match (
        idrppo::shared::shared_path("data/mocap/cmu/35/35.asf"),
        idrppo::shared::shared_path("data/mocap/cmu/35/derived-30fps/35_29.30fps.amc"),
    ) {
        (Some(a), Some(m)) => ("CMU 35_29".into(), amc::read_amc(m, &asf::read_asf(a)?, 30.0)?),
        _ => ("generated walk".into(), walk.clone()),
    };
    let wch = ModelChannels::of(&walk, None, 1e-9, true);
    let rch = ModelChannels::of(&run, None, 1e-9, true);
    let (y1, y2, ty) = (wch.select(&walk), rch.select(&run), wch.select(&test_walk));
    let n = gap_motion.n_frames();
    let (g0, gl) = (50, 30);
    let missing: Vec<bool> = (0..n).map(|t| t >= g0 && t < g0 + gl).collect();
    let observed: Vec<usize> = (0..n).filter(|&t| !missing[t]).collect();
    let gch = ModelChannels::of(&gap_motion, Some(&observed), 1e-9, true);
    let mut yg = gch.select(&gap_motion);
    yg.slice_mut(s![g0..g0 + gl, ..]).fill(f64::NAN);
    let gap_data = TrainingSet::new(yg).with_missing(missing.clone());
    let truth = joint_positions_mm(&gap_motion)?;
    println!(
        "running: generated walk {} frames x {} channels -> run {} channels; missing frames: {gap_label}, {n} frames x {} channels, gap {g0}..{}",
        y1.nrows(),
        y1.ncols(),
        y2.ncols(),
        gch.kept().len(),
        g0 + gl
    );
    println!(
        "linear algebra: {}; machine: {} logical cores\n",
        idrppo::linalg::backend_name(),
        std::thread::available_parallelism().map(|v| v.get()).unwrap_or(1)
    );
    println!("| budget | method | generate running (s) | generate missing walking frames (s) | error test (s) | gap error (mm) |");
    println!("|---|---|---|---|---|---|");
    for (budget, s1, s3, s4) in
        [("defaults 50x10/20x10/20x10", 50, 20, 20), ("experiments 20x10/10x10/20x10", 20, 10, 20)]
    {
        for (name, placement) in [
            ("IDRPPO (paper)", GapPlacement::default()),
            ("IDRNPPO", GapPlacement::None),
            (
                "observed bridge",
                GapPlacement::ObservedBridge { iterations: 0, boundary_correction: false },
            ),
        ] {
            let cfg = Idrppo::builder()
                .latent_learning(Iterations::new(s1, 10))
                .refit(Iterations::new(s3, 10))
                .type2_mapping(Iterations::new(s4, 10))
                .gap_placement(placement)
                .build()?;
            let t = Instant::now();
            let model = cfg.fit(&TrainingSet::new(y1.clone()), Some(y2.view()))?;
            let _run = model.transfer(ty.view())?;
            let t_run = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let gm = cfg.fit(&gap_data, None)?;
            let filled = gm.predict().to_owned();
            let t_gap = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let pred = joint_positions_mm(&gch.restore(filled.view(), &gap_motion)?)?;
            let err = mean_joint_error(pred.view(), truth.view(), Some(&missing))?;
            let t_err = t.elapsed().as_secs_f64();
            println!("| {budget} | {name} | {t_run:.2} | {t_gap:.2} | {t_err:.4} | {err:.1} |");
        }
    }
    println!("\nThe paper's Table 1 (MATLAB): 2-10 s per row.");
    Ok(())
}
