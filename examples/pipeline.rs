//! The Motion-level pipeline on motion the crate generates: fill a 30-frame gap in a walk
//! with the model, the natural cubic spline and linear interpolation, score each fill
//! against the true walk, then learn walking -> running and apply it to a new walk.
//!
//! `cargo run --release --example pipeline`
//!
//! Data: a generated 4-cycle walk (33 frames a cycle, 132 frames, 30 fps, small noise) on
//! a CMU-like skeleton. Every fill reads the observed frames only: the model
//! (`Idrppo::improved()`) fills the moving channels and the root's path
//! (`RootPath::ModelVelocity`), nothing of the gap's true frames enters. Errors are
//! joint-position errors in mm over the missing frames from forward kinematics of the
//! filled motion: absolute (the fill's own root path) and root-relative.

use std::time::Instant;

use idrppo::eval::metrics::{
    duplicate_frames, mean_joint_error, mean_joint_error_root_relative, per_frame_joint_error,
    Displacement,
};
use idrppo::fill::{FillMethod, Filler, Gaps};
use idrppo::motion::fk::joint_positions_mm;
use idrppo::motion::generate::{flight_frames, run, walk, GaitParams};
use idrppo::transfer::{Pairing, Transfer};
use idrppo::Idrppo;
use ndarray::s;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut wp = GaitParams::walk();
    wp.noise_deg = 0.3;
    wp.seed = 7;
    let walking = walk(&wp)?;
    let n = walking.n_frames();
    let (g0, g1) = (50, 80);
    let gaps = Gaps::single(n, g0..g1)?;
    let missing = gaps.mask();
    let truth = joint_positions_mm(&walking)?;
    println!(
        "generated walk: {n} frames x {} channels at {} fps; gap: frames {g0}..{g1} ({:.1} s)\n",
        walking.n_channels(),
        walking.fps(),
        (g1 - g0) as f64 / walking.fps()
    );
    println!(
        "{:<28} {:>9} {:>9} {:>9} {:>6} {:>9} {:>8}",
        "fill", "gap mm", "rr mm", "max mm", "dup", "channels", "s"
    );
    for (name, method) in [
        ("model (Idrppo::improved())", FillMethod::Model(Idrppo::improved().build()?)),
        ("natural cubic spline", FillMethod::Spline),
        ("linear interpolation", FillMethod::Linear),
    ] {
        let filled = Filler::builder().method(method).build()?.fill(&walking, &gaps)?;
        let pred = joint_positions_mm(&filled.motion)?;
        let abs = mean_joint_error(pred.view(), truth.view(), Some(&missing))?;
        let rr = mean_joint_error_root_relative(pred.view(), truth.view(), 0, Some(&missing))?;
        let per_frame = per_frame_joint_error(pred.view(), truth.view())?;
        let max = (g0..g1).map(|t| per_frame[t]).fold(0.0, f64::max);
        let dup =
            duplicate_frames(pred.slice(s![g0 - 1..g1 + 1, .., ..]), 1.0, Displacement::MaxJoint)?;
        println!(
            "{name:<28} {abs:>9.1} {rr:>9.1} {max:>9.1} {:>6.2} {:>9} {:>8.3}",
            dup.rate,
            filled.report.channels.len(),
            filled.report.seconds
        );
    }
    println!("\ngap mm / rr mm = mean absolute / root-relative joint-position error over the missing frames;");
    println!("max mm = worst missing frame; dup = share of consecutive gap frames moving < 1 mm;");
    println!("channels = channels the method filled (a model: without the root translation, which its root path fills).");

    // Walking -> running: learned from the walk and a generated run (unpaired cycles),
    // applied to a walk the model never saw (other noise, shifted phase).
    let jog = run(&GaitParams::run())?;
    let mut tp = wp.clone();
    tp.seed = 99;
    tp.phase = 0.37;
    tp.n_cycles = 2;
    let test_walk = walk(&tp)?;
    let clock = Instant::now();
    let transfer = Transfer::builder().frames_per_cycle(32).pairing(Pairing::Count(4)).build()?;
    let model = transfer.learn(std::slice::from_ref(&walking), std::slice::from_ref(&jog))?;
    let learn_s = clock.elapsed().as_secs_f64();
    let clock = Instant::now();
    let running = model.apply(&test_walk)?;
    let apply_s = clock.elapsed().as_secs_f64();
    let r = model.report();
    let share = |m: &idrppo::motion::Motion| -> idrppo::Result<f64> {
        let f = flight_frames(m, 30.0)?;
        Ok(f.iter().filter(|&&x| x).count() as f64 / f.len().max(1) as f64)
    };
    println!(
        "\ntransfer: {} walk and {} run cycles, {} pairs of 32 frames; cycle {:.2} s -> {:.2} s",
        r.type1_cycles.iter().sum::<usize>(),
        r.type2_cycles.iter().sum::<usize>(),
        r.pairs.len(),
        r.type1_cycle_seconds,
        r.type2_cycle_seconds
    );
    println!(
        "test walk {} frames -> running {} frames; flight share {:.2} (generated run: {:.2}, walk: {:.2})",
        test_walk.n_frames(),
        running.n_frames(),
        share(&running)?,
        share(&jog)?,
        share(&test_walk)?
    );
    println!(
        "learn {learn_s:.2} s, apply {apply_s:.3} s (linear algebra: {})",
        idrppo::linalg::backend_name()
    );
    Ok(())
}
