//! Gap filling on real walks: every method on the same seeded gaps, per subject and gap
//! length, through the protocol of `idrppo::eval::protocol` (each method fills every
//! channel, the root's path included; absolute error with that root path beside the
//! root-relative error).
//!
//! ```text
//! cargo run --release --example gapfill_experiment -- [DIR | --out DIR] [--subjects 35,07,16]
//!     [--lengths 5,10,15,30,45,60] [--gaps 20] [--seed 2021]
//!     [--methods linear,spline,idrnppo,idrppo,improved] [--takes35 02,05,09,13,03,07]
//! ```
//! Writes `gapfill_SUBJECT.md` (tables), `gapfill_SUBJECT.tsv` (every score) and `gapfill_SUBJECT_*.svg` under DIR (default
//! `out/gapfill`).

use std::path::PathBuf;
use std::str::FromStr;
use std::time::Instant;

use idrppo::eval::protocol::{
    run_gapfill, GapMethod, GapfillOptions, GapfillReport, Subject, Take,
};
use idrppo::plot;

type Res<T> = Result<T, Box<dyn std::error::Error>>;

/// The value after `--key`, if given.
fn value<'a>(args: &'a [String], key: &str) -> Option<&'a str> {
    args.iter().position(|a| a == key).and_then(|i| args.get(i + 1)).map(String::as_str)
}

fn list<T: FromStr>(args: &[String], key: &str, default: &str) -> Res<Vec<T>>
where
    T::Err: std::fmt::Display,
{
    let text = value(args, key).unwrap_or(default);
    let parse = |s: &str| s.parse::<T>().map_err(|e| format!("{key} {s}: {e}"));
    Ok(text.split(',').map(parse).collect::<Result<_, _>>()?)
}

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    // The folder: `--out DIR`, or a first argument that is not an option.
    let first = args.first().map(String::as_str).filter(|a| !a.starts_with("--"));
    let out = PathBuf::from(value(&args, "--out").or(first).unwrap_or("out/gapfill"));
    let subjects: Vec<String> = list(&args, "--subjects", "35,07,16")?;
    let takes35: Vec<String> = list(&args, "--takes35", "02,05,09,13,03,07")?;
    let keys: Vec<String> = list(&args, "--methods", "linear,spline,idrnppo,idrppo,improved")?;
    let methods = keys
        .iter()
        .map(|k| GapMethod::from_key(k).ok_or(format!("unknown method {k}")))
        .collect::<Result<Vec<_>, _>>()?;
    let options = GapfillOptions {
        lengths: list(&args, "--lengths", "5,10,15,30,45,60")?,
        gaps_per_length: list(&args, "--gaps", "20")?[0],
        seed: list(&args, "--seed", "2021")?[0],
        methods,
        ..GapfillOptions::default()
    };
    std::fs::create_dir_all(&out)?;
    for number in &subjects {
        let subject = Subject::from_number(number).ok_or(format!("unknown subject {number}"))?;
        let trials: Vec<&str> = takes35.iter().map(String::as_str).collect();
        let takes = match subject.walks((subject == Subject::S35).then_some(&trials[..])) {
            Ok(t) => t,
            Err(e) => {
                println!("subject {number}: {e}; skipped");
                continue;
            }
        };
        let clock = Instant::now();
        let report = run_gapfill(&takes, &options, &mut |s| {
            eprintln!(
                "[{:>6.1}s] {number} take {} frames {:?} method {}: {:.1} mm",
                clock.elapsed().as_secs_f64(),
                s.gap.take,
                s.gap.frames,
                s.method,
                s.absolute_mm
            )
        })?;
        let md = format!(
            "### Subject {number}\n\n{}\nRun time {:.0} s.\n",
            report.to_markdown(&takes, &options),
            clock.elapsed().as_secs_f64()
        );
        std::fs::write(out.join(format!("gapfill_{number}.md")), &md)?;
        std::fs::write(out.join(format!("gapfill_{number}.tsv")), report.to_tsv(&takes))?;
        println!("{md}");
        figures(&out, number, &takes, &options, &report)?;
    }
    Ok(())
}

fn figures(
    out: &std::path::Path,
    subject: &str,
    takes: &[Take],
    o: &GapfillOptions,
    r: &GapfillReport,
) -> Res<()> {
    let file = |name: &str| out.join(format!("gapfill_{subject}_{name}.svg"));
    let title = format!("subject {subject}: mean absolute error over the gap");
    plot::error_vs_length(file("error_vs_length"), &o.lengths, &r.series(false), &title, "mm")?;
    let title = format!("subject {subject}: median absolute error over the gap");
    plot::error_vs_length(file("median_vs_length"), &o.lengths, &r.series(true), &title, "mm")?;
    let len = if o.lengths.contains(&30) { 30 } else { o.lengths[o.lengths.len() / 2] };
    if let Some((g, curves)) = r.per_frame_curves(len) {
        let title =
            format!("{}, gap frames {}..{}", takes[g.take].name, g.frames.start, g.frames.end);
        plot::error_curves(file("per_frame_error"), &curves, &title, "frame in gap", "mm")?;
    }
    Ok(())
}
