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
//! the generated walk when the shared data is absent, filled at the Motion level
//! (`Filler` with the model, the whole take as the window, the root's path from the
//! model's velocity: observed frames only). Error test: forward kinematics and
//! joint-position error (absolute and root-relative) of the filled motion over the gap.
//! Two iteration budgets: the crate defaults (50x10 / 20x10 / 20x10) and the reduced
//! budget of the experiments (20x10 / 10x10 / 20x10).

use std::time::Instant;

use idrppo::eval::metrics::{mean_joint_error, mean_joint_error_root_relative};
use idrppo::fill::{ChannelSelection, FillMethod, Filler, Gaps, Window};
use idrppo::idrppo::GapPlacement;
use idrppo::motion::fk::joint_positions_mm;
use idrppo::motion::generate::{walk_run_pair, GaitParams};
use idrppo::motion::{amc, asf, Motion};
use idrppo::{Idrppo, Iterations, TrainingSet};
use ndarray::Array2;

/// The moving channels of `m` without the root's horizontal translation.
fn pose_channels(m: &Motion) -> idrppo::Result<Array2<f64>> {
    ChannelSelection::moving(m, 1e-9)?.without_root_translation(m).select(m)
}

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
    let (y1, y2) = (pose_channels(&walk)?, pose_channels(&run)?);
    // The test walk in the training walk's channels.
    let ty = ChannelSelection::moving(&walk, 1e-9)?
        .without_root_translation(&walk)
        .select(&test_walk)?;
    let n = gap_motion.n_frames();
    let (g0, gl) = (50, 30);
    let gaps = Gaps::single(n, g0..g0 + gl)?;
    let missing = gaps.mask();
    let truth = joint_positions_mm(&gap_motion)?;
    println!(
        "running: generated walk {} frames x {} channels -> run {} channels; missing frames: {gap_label}, {n} frames x {} channels, gap {g0}..{}",
        y1.nrows(),
        y1.ncols(),
        y2.ncols(),
        gap_motion.n_channels(),
        g0 + gl
    );
    println!(
        "linear algebra: {}; machine: {} logical cores\n",
        idrppo::linalg::backend_name(),
        std::thread::available_parallelism().map(|v| v.get()).unwrap_or(1)
    );
    println!("| budget | method | generate running (s) | generate missing walking frames (s) | error test (s) | gap error (mm) | gap error root-relative (mm) |");
    println!("|---|---|---|---|---|---|---|");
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
            let filler = Filler::builder()
                .method(FillMethod::Model(cfg.clone()))
                .window(Window::Whole)
                .build()?;
            let filled = filler.fill(&gap_motion, &gaps)?;
            let t_gap = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let pred = joint_positions_mm(&filled.motion)?;
            let err = mean_joint_error(pred.view(), truth.view(), Some(&missing))?;
            let rr = mean_joint_error_root_relative(pred.view(), truth.view(), 0, Some(&missing))?;
            let t_err = t.elapsed().as_secs_f64();
            println!(
                "| {budget} | {name} | {t_run:.2} | {t_gap:.2} | {t_err:.4} | {err:.1} | {rr:.1} |"
            );
        }
    }
    println!("\nThe paper's Table 1 (MATLAB): 2-10 s per row.");
    Ok(())
}
