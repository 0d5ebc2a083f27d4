//! One function per subcommand. Each reads its files, calls the library, writes and prints.

use std::ops::Range;

use idrppo::eval::metrics;
use idrppo::motion::cycles::{self, ContactParams, Side};
use idrppo::motion::{fk, prepare, Motion};

use crate::args::{Cli, Command, ConvertArgs, InspectArgs, ScoreArgs};
use crate::files::{read_motion, write_motion};

/// Run the parsed command line; `Err` is a user error (exit status 1).
pub fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Fill(a) => crate::fill::run(a),
        Command::Transfer(a) => crate::transfer::run(a),
        Command::Inspect(a) => inspect(a),
        Command::Convert(a) => convert(a),
        Command::Score(a) => score(a),
        Command::Evaluate(a) => crate::evaluate::run(a),
    }
}

fn inspect(a: InspectArgs) -> Result<(), String> {
    let motion = read_motion(&a.file, &a.read)?;
    println!("file:     {}", a.file.display());
    println!("frames:   {}", motion.n_frames());
    println!("fps:      {}", motion.fps());
    println!("seconds:  {:.3}", motion.n_frames() as f64 / motion.fps());
    println!("channels: {}", motion.n_channels());
    let (_, kept) =
        prepare::drop_constant_channels(motion.data(), 1e-9).map_err(|e| e.to_string())?;
    let constant: Vec<&str> =
        kept.dropped().iter().map(|&c| motion.channel_names()[c].as_str()).collect();
    println!("constant channels: {} {}", constant.len(), constant.join(" "));
    let keep = cycles::trim_frozen_end(motion.data(), 1e-9).map_err(|e| e.to_string())?;
    if keep < motion.n_frames() {
        println!("frozen frames at the end: {}", motion.n_frames() - keep);
    }
    let trimmed = motion.frames(0, keep).map_err(|e| e.to_string())?;
    for side in [Side::Left, Side::Right] {
        match cycles::find_contacts(&trimmed, side, &ContactParams::default()) {
            Ok(c) => {
                let lens: Vec<String> =
                    c.windows(2).map(|w| format!("{:.1}", w[1] - w[0])).collect();
                println!(
                    "gait cycles ({side:?} foot): {} [{}] frames",
                    c.len().saturating_sub(1),
                    lens.join(", ")
                );
            }
            Err(e) => println!("gait cycles ({side:?} foot): none found ({e})"),
        }
    }
    Ok(())
}

fn convert(a: ConvertArgs) -> Result<(), String> {
    let motion = read_motion(&a.input, &a.read)?;
    write_motion(&a.output, &motion)?;
    eprintln!("wrote {} ({} frames)", a.output.display(), motion.n_frames());
    Ok(())
}

/// The frames of `ranges` as a mask over `n` frames, or the error naming the range.
pub fn frame_mask(ranges: &[Range<usize>], n: usize, what: &str) -> Result<Vec<bool>, String> {
    let mut mask = vec![false; n];
    for r in ranges {
        if r.end > n {
            return Err(format!(
                "{what} {}..{} is outside the take's {n} frames (0-based, end exclusive: the last frame is {})",
                r.start,
                r.end,
                n.saturating_sub(1)
            ));
        }
        mask[r.clone()].iter_mut().for_each(|m| *m = true);
    }
    Ok(mask)
}

fn score(a: ScoreArgs) -> Result<(), String> {
    let truth = read_motion(&a.truth, &a.read)?;
    let filled = read_motion(&a.filled, &a.read)?;
    check_same_layout(&truth, &filled)?;
    let mask = frame_mask(&a.frames, truth.n_frames(), "--frames")?;
    let pt = fk::joint_positions_mm(&truth).map_err(|e| e.to_string())?;
    let pf = fk::joint_positions_mm(&filled).map_err(|e| e.to_string())?;
    let abs = metrics::per_frame_joint_error(pf.view(), pt.view()).map_err(|e| e.to_string())?;
    let rel = metrics::per_frame_joint_error_root_relative(pf.view(), pt.view(), 0)
        .map_err(|e| e.to_string())?;
    let pick = |e: &ndarray::Array1<f64>| -> (f64, f64) {
        let v: Vec<f64> = e.iter().zip(&mask).filter(|(_, &m)| m).map(|(x, _)| *x).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        (mean, v.iter().copied().fold(0.0, f64::max))
    };
    let (abs_mean, abs_max) = pick(&abs);
    let (rel_mean, rel_max) = pick(&rel);
    let n = mask.iter().filter(|&&m| m).count();
    println!("frames {n}");
    println!("mean {abs_mean:.3} mm absolute, {rel_mean:.3} mm root-relative");
    println!("max {abs_max:.3} mm absolute, {rel_max:.3} mm root-relative");
    Ok(())
}

fn check_same_layout(a: &Motion, b: &Motion) -> Result<(), String> {
    if a.n_frames() != b.n_frames() || a.channel_names() != b.channel_names() {
        return Err(format!(
            "the two takes differ: {} frames x {} channels against {} x {}; score takes the truth and its filled copy (same skeleton, same frames)",
            a.n_frames(),
            a.n_channels(),
            b.n_frames(),
            b.n_channels()
        ));
    }
    Ok(())
}
