//! The whole IDRPPO pipeline on motion the crate generates: fill a 30-frame gap in a walk
//! and turn walking into running, printing IDRPPO beside the IDRNPPO ablation (and the
//! dynamics-bridge placement that goes beyond the paper), with the time of each step.
//!
//! `cargo run --release --example pipeline`
//!
//! Data: a generated 4-cycle walk (33 frames a cycle, 132 frames, 30 fps, small noise) on
//! a CMU-like skeleton, and a run paired with it frame by frame (same phase per frame).
//! "improved" is `Idrppo::improved()`: the missing frames placed on the dynamics learned
//! from the observed frames, with the boundary correction (see `docs/results.md`).
//! The model sees the moving channels without the root's horizontal translation; errors
//! are joint-position errors in mm from forward kinematics with the true root translation.

use std::time::Instant;

use idrppo::eval::{
    duplicate_frames, mean_joint_error, mean_joint_error_root_relative, Displacement, GapFiller,
};
use idrppo::eval::{LinearInterpolation, ModelChannels, NaturalCubicSpline};
use idrppo::idrppo::GapPlacement;
use idrppo::motion::fk::joint_positions_mm;
use idrppo::motion::generate::{walk_run_pair, GaitParams};
use idrppo::{Idrppo, TrainingSet};
use ndarray::s;

/// Mean and max joint-position error (mm) over the missing frames, and the duplicate-frame
/// statistics of the gap with one observed frame on each side.
fn gap_stats(
    filled: &idrppo::motion::Motion,
    truth: &ndarray::Array3<f64>,
    missing: &[bool],
    gap_start: usize,
    gap_len: usize,
) -> idrppo::Result<(f64, f64, idrppo::eval::DuplicateStats)> {
    let pred = joint_positions_mm(filled)?;
    let mean = mean_joint_error(pred.view(), truth.view(), Some(missing))?;
    let per_frame = idrppo::eval::per_frame_joint_error(pred.view(), truth.view())?;
    let max = missing
        .iter()
        .zip(per_frame.iter())
        .filter(|(m, _)| **m)
        .map(|(_, e)| *e)
        .fold(0.0, f64::max);
    let dup = duplicate_frames(
        pred.slice(s![gap_start - 1..gap_start + gap_len + 1, .., ..]),
        1.0,
        Displacement::MaxJoint,
    )?;
    Ok((mean, max, dup))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut wp = GaitParams::walk();
    wp.noise_deg = 0.3;
    wp.seed = 7;
    let (walk, run) = walk_run_pair(&wp, &GaitParams::run())?;
    let n = walk.n_frames();
    let (gap_start, gap_len) = (50, 30);
    let missing: Vec<bool> = (0..n).map(|t| t >= gap_start && t < gap_start + gap_len).collect();
    let observed: Vec<usize> = (0..n).filter(|&t| !missing[t]).collect();
    let walk_ch = ModelChannels::of(&walk, Some(&observed), 1e-9, true);
    let run_ch = ModelChannels::of(&run, None, 1e-9, true);
    let y1 = walk_ch.select(&walk);
    let y2 = run_ch.select(&run);
    println!(
        "generated walk: {n} frames x {} channels ({} modelled); paired run: {} modelled channels; gap: frames {gap_start}..{} ({gap_len} frames, {:.1} s)",
        walk.data().ncols(),
        y1.ncols(),
        y2.ncols(),
        gap_start + gap_len,
        gap_len as f64 / walk.fps()
    );
    let truth_walk = joint_positions_mm(&walk)?;
    let mut y1_gappy = y1.clone();
    y1_gappy.slice_mut(s![gap_start..gap_start + gap_len, ..]).fill(f64::NAN);
    let data = TrainingSet::new(y1_gappy.clone()).with_missing(missing.clone());

    // A test walk the model never saw: other noise, shifted phase; its paired run is the truth.
    let mut tp = wp.clone();
    tp.seed = 99;
    tp.phase = 0.37;
    tp.n_cycles = 2;
    let (test_walk, test_run) = walk_run_pair(&tp, &GaitParams::run())?;
    let test_y1 = walk_ch.select(&test_walk);
    let truth_run = joint_positions_mm(&test_run)?;

    println!(
        "\n{:<34} {:>9} {:>9} {:>7} {:>9} {:>9} | {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}",
        "method",
        "gap mm",
        "max mm",
        "dup",
        "run mm",
        "run rr",
        "step1 s",
        "place s",
        "step3 s",
        "g s",
        "step4 s",
        "total s"
    );
    let variants = [
        ("IDRPPO (paper: projection)", Idrppo::builder()),
        ("IDRNPPO (ablation: no projection)", Idrppo::builder().gap_placement(GapPlacement::None)),
        ("improved (Idrppo::improved())", Idrppo::improved()),
    ];
    for (name, builder) in variants {
        let config = builder.build()?;
        let model = config.fit(&data, Some(y2.view()))?;
        let filled = walk_ch.restore(model.predict(), &walk)?;
        let (gap_err, max_err, dup) =
            gap_stats(&filled, &truth_walk, &missing, gap_start, gap_len)?;
        let run_pred = model.transfer(test_y1.view())?;
        let run_motion = run_ch.restore(run_pred.view(), &test_run)?;
        let run_joints = joint_positions_mm(&run_motion)?;
        let run_err = mean_joint_error(run_joints.view(), truth_run.view(), None)?;
        let run_rr = mean_joint_error_root_relative(run_joints.view(), truth_run.view(), 0, None)?;
        let r = model.report().expect("a fitted model has its report");
        println!(
            "{:<34} {:>9.1} {:>9.1} {:>7.2} {:>9.1} {:>9.1} | {:>7.3} {:>7.3} {:>7.3} {:>7.3} {:>7.3} {:>7.3}",
            name,
            gap_err,
            max_err,
            dup.rate,
            run_err,
            run_rr,
            r.step1.seconds,
            r.placement.seconds,
            r.step3.seconds,
            r.back_mapping.seconds,
            r.step4.as_ref().map_or(0.0, |s| s.seconds),
            r.total_seconds
        );
        if let Some(p) = &r.placement.projection {
            for g in &p.gaps {
                println!(
                    "    projection of frames {}..{}: F {:.4} -> {:.2e} in {} steps",
                    g.gap.start, g.gap.end, g.objective_before, g.objective_after, g.iterations
                );
            }
        }
        println!(
            "    back-mapping: {} centres, training MSE {:.2e}; f1 objective {:.1}, f2 objective {:.1}",
            r.back_mapping.centres,
            r.back_mapping.training_mse,
            r.step3.fit.final_objective,
            r.step4.as_ref().map_or(f64::NAN, |s| s.fit.final_objective)
        );
    }

    // Baselines on the same gap.
    for filler in [&LinearInterpolation as &dyn GapFiller, &NaturalCubicSpline] {
        let t = Instant::now();
        let filled = filler.fill(y1_gappy.view(), &missing)?;
        let secs = t.elapsed().as_secs_f64();
        let (gap_err, max_err, dup) = gap_stats(
            &walk_ch.restore(filled.view(), &walk)?,
            &truth_walk,
            &missing,
            gap_start,
            gap_len,
        )?;
        println!(
            "{:<34} {:>9.1} {:>9.1} {:>7.2} {:>9} {:>9} | {:>55.6}",
            filler.name(),
            gap_err,
            max_err,
            dup.rate,
            "-",
            "-",
            secs
        );
    }
    println!("\ncolumns: gap mm = mean joint-position error over the missing frames; dup = share of consecutive gap frames moving < 1 mm;");
    println!("run mm / run rr = absolute / root-relative error of the transferred test walk against its true paired run.");
    println!("timings: wall seconds of each pipeline step on this machine (one thread, linear algebra: {}).", idrppo::linalg::backend_name());
    Ok(())
}
