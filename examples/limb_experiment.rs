//! Limb occlusion on real walks (issue 10): one limb at a time missing for 15-120
//! frames, filled by the model from the observed channels (from the take alone, and
//! with up to `--session-frames` frames of the subject's other takes as extra training
//! segments) and by PCA intercorrelation, spline and linear; error over the occluded
//! joints and the calibration of the model's sd, through
//! `idrppo::eval::protocol::run_limb_occlusion`.
//!
//! ```text
//! cargo run --release --example limb_experiment -- [--subjects 35,07,16]
//!     [--lengths 15,30,60,120] [--gaps 20] [--seed 2021] [--pca-variance 0.99]
//!     [--figure docs/figures/limb_band_35.svg] [--no-sd-check] [--session-frames 120]
//! ```
//! Subject 35's 35_29 (125 frames at 30 fps, the only shared walk long enough) is
//! occluded at the lengths none of the subject's protocol takes fits (120 frames), one
//! observed frame kept at its start (`run_limb_occlusion_with_long_takes`); 07 and 16
//! have no such take. Prints one markdown table per subject; with `--figure`, also draws the left arm of
//! the first take of the first subject hidden over frames 40..70 (the most moving
//! channel of the shoulder and elbow, filled, with its 68 % and 95 % bands and the
//! truth).

use std::str::FromStr;
use std::time::Instant;

use idrppo::eval::pca_intercorrelation::PcaIntercorrelation;
use idrppo::eval::protocol::{
    limb_band_figure, run_limb_occlusion_with_long_takes, Limb, LimbOptions, Subject,
};

type Res<T> = Result<T, Box<dyn std::error::Error>>;

fn list<T: FromStr>(args: &[String], key: &str, default: &str) -> Res<Vec<T>>
where
    T::Err: std::fmt::Display,
{
    let text = args
        .iter()
        .position(|a| a == key)
        .and_then(|i| args.get(i + 1))
        .map_or(default, String::as_str);
    let parse = |s: &str| s.parse::<T>().map_err(|e| format!("{key} {s}: {e}"));
    Ok(text.split(',').map(parse).collect::<Result<_, _>>()?)
}

/// The trials occluded only at lengths no protocol take of the subject fits: subject
/// 35's 35_29 has 125 frames at 30 fps, its protocol walks at most 114; the shared walks
/// of 07 (79, 82 frames) and 16 (118) leave 120-frame occlusions without a take.
fn long_trials(subject: &str) -> &'static [&'static str] {
    match subject {
        "35" => &["29"],
        _ => &[],
    }
}

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let options = LimbOptions {
        lengths: list(&args, "--lengths", "15,30,60,120")?,
        gaps_per_length: list(&args, "--gaps", "20")?[0],
        seed: list(&args, "--seed", "2021")?[0],
        pca: PcaIntercorrelation {
            variance_kept: list(&args, "--pca-variance", "0.99")?[0],
            ..PcaIntercorrelation::default()
        },
        sd_check: !args.iter().any(|a| a == "--no-sd-check"),
        session_frames: list(&args, "--session-frames", "120")?[0],
        ..LimbOptions::default()
    };
    let mut figure =
        args.iter().position(|a| a == "--figure").and_then(|i| args.get(i + 1)).cloned();
    for n in list::<String>(&args, "--subjects", "35,07,16")? {
        let subject = Subject::from_number(&n).ok_or(format!("unknown subject {n}"))?;
        let takes =
            subject.walk_trials().iter().map(|t| subject.take(t)).collect::<Result<Vec<_>, _>>()?;
        let long =
            long_trials(&n).iter().map(|t| subject.take(t)).collect::<Result<Vec<_>, _>>()?;
        let clock = Instant::now();
        let report = run_limb_occlusion_with_long_takes(&takes, &long, &options)?;
        let names: Vec<&str> = long.iter().map(|t| t.name.as_str()).collect();
        println!(
            "## Subject {n} ({} takes, long takes [{}], {:.0} s)\n",
            takes.len(),
            names.join(", "),
            clock.elapsed().as_secs_f64()
        );
        println!("{}", report.table()?);
        if let (Some(path), Some(take)) = (figure.take(), takes.first()) {
            let band = limb_band_figure(&path, take, Limb::LeftArm, 40..70, &options.model)?;
            println!(
                "Figure {path}: {} of {}, {:.0} % of the hidden values in the 68 % band, {:.0} % in the 95 % band\n",
                band.channel,
                take.name,
                100.0 * band.inside[0],
                100.0 * band.inside[1]
            );
        }
    }
    Ok(())
}
