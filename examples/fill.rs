//! Fill three one-second gaps of a generated 120-fps walk, with the crate's default
//! model fill and with a cubic spline, and print each one's error against the truth.
//!
//! ```text
//! cargo run --release --example fill                      # 10,000 frames, three 1-s gaps
//! cargo run --release --example fill -- --frames 2000     # a shorter take
//! cargo run --release --example fill -- --threads 2       # the three windows on 2 threads
//! ```
//! Prints, per method, the mean joint-position error over the filled frames (absolute,
//! with the method's own root path, and root-relative), the seconds of the fill and the
//! process's peak memory. One thread unless `--threads N` (0: one per core); the filled
//! data are the same for any number.

use std::time::Instant;

use idrppo::eval::metrics::{mean_joint_error, mean_joint_error_root_relative};
use idrppo::fill::{FillMethod, Filler, Gaps};
use idrppo::motion::fk::joint_positions_mm;
use idrppo::motion::generate::{walk, GaitParams};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let frames: usize = match args.iter().position(|a| a == "--frames") {
        Some(i) => args.get(i + 1).ok_or("--frames needs a number")?.parse()?,
        None => 10_000,
    };
    let threads: usize = match args.iter().position(|a| a == "--threads") {
        Some(i) => args.get(i + 1).ok_or("--threads needs a number")?.parse()?,
        None => 1,
    };
    let fps = 120.0;
    let cycle_frames = 132; // 1.1 s per walking cycle
    let params = GaitParams {
        fps,
        cycle_frames,
        n_cycles: frames.div_ceil(cycle_frames),
        noise_deg: 0.3,
        ..GaitParams::walk()
    };
    let truth = walk(&params)?.frames(0, frames)?;
    let second = fps as usize;
    let ranges: Vec<_> =
        [1, 2, 3].iter().map(|k| k * frames / 4..k * frames / 4 + second).collect();
    let gaps = Gaps::new(frames, &ranges)?;
    println!("generated walk: {frames} frames at {fps} fps; gaps {ranges:?}; {threads} thread(s)");
    let pt = joint_positions_mm(&truth)?;
    let mask = gaps.mask();
    for (name, method) in [("model (default)", None), ("spline", Some(FillMethod::Spline))] {
        let mut builder = Filler::builder().threads(threads);
        if let Some(m) = method {
            builder = builder.method(m);
        }
        let t = Instant::now();
        let filled = builder.build()?.fill(&truth, &gaps)?;
        let secs = t.elapsed().as_secs_f64();
        let pf = joint_positions_mm(&filled.motion)?;
        let abs = mean_joint_error(pf.view(), pt.view(), Some(&mask))?;
        let rel = mean_joint_error_root_relative(pf.view(), pt.view(), 0, Some(&mask))?;
        println!(
            "{name:16} mean error {abs:7.2} mm absolute, {rel:7.2} mm root-relative; {secs:6.2} s"
        );
    }
    match peak_memory_mb() {
        Some(mb) => println!("peak memory {mb:.0} MB"),
        None => println!("peak memory: not available on this system"),
    }
    Ok(())
}

/// The process's peak resident memory (Linux: VmHWM in /proc/self/status).
fn peak_memory_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}
