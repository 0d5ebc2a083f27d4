//! Gap filling on real walks: every method on the same seeded gaps, per subject and gap
//! length, through `idrppo::eval::protocol::gapfill_experiment` (each method fills every
//! channel, the root's path included; absolute error with that root path beside the
//! root-relative error). The same as `idrppo evaluate gapfill`.
//!
//! ```text
//! cargo run --release --example gapfill_experiment -- [DIR | --out DIR] [--subjects 35,07,16]
//!     [--lengths 5,10,15,30,45,60] [--gaps 20] [--seed 2021]
//!     [--methods linear,spline,idrnppo,idrppo,improved,auto,improved-takes,auto-takes,
//!                improved-takes-restarts,auto-takes-restarts]
//!     [--takes35 02,05,09,13,03,07] [--session-frames 120] [--data CMU_DIR] [--threads N]
//! ```
//! Writes `gapfill_SUBJECT.md`, `.tsv` (every score) and `gapfill_SUBJECT_*.svg` under DIR
//! (default `out/gapfill`).
//!
//! `--lengths` places its own gaps: `--lengths 30` draws other 30-frame gaps than the
//! default list's (the draws follow the list, `place_gaps`), so its numbers compare with
//! a run of the same `--lengths` only. A prefix of the default list (`5,10,15,30`) keeps
//! the default plan's gaps; `auto_decisions` always uses the default plan.
//!
//! `improved-takes` and `auto-takes` learn also from the subject's other takes (whole,
//! in the order after the filled take, up to `--session-frames` frames; never the take
//! holding the gap).

use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Instant;

use idrppo::eval::protocol::{
    gapfill_experiment, GapMethod, GapfillExperiment, GapfillOptions, Subject,
};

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
    let subjects = list::<String>(&args, "--subjects", "35,07,16")?
        .iter()
        .map(|n| Subject::from_number(n).ok_or(format!("unknown subject {n}")))
        .collect::<Result<Vec<_>, _>>()?;
    let methods = list::<String>(&args, "--methods", "linear,spline,idrnppo,idrppo,improved")?
        .iter()
        .map(|k| GapMethod::from_key(k).ok_or(format!("unknown method {k}")))
        .collect::<Result<Vec<_>, _>>()?;
    let experiment = GapfillExperiment {
        subjects,
        takes35: Some(list(&args, "--takes35", "02,05,09,13,03,07")?),
        options: GapfillOptions {
            lengths: list(&args, "--lengths", "5,10,15,30,45,60")?,
            gaps_per_length: list(&args, "--gaps", "20")?[0],
            seed: list(&args, "--seed", "2021")?[0],
            methods,
            session_frames: list(&args, "--session-frames", "120")?[0],
            ..GapfillOptions::default()
        },
        threads: list(&args, "--threads", "1")?[0],
    };
    let default_lengths = GapfillOptions::default().lengths;
    let lengths = &experiment.options.lengths;
    if !default_lengths.starts_with(lengths) {
        eprintln!(
            "note: --lengths {lengths:?} is not a prefix of {default_lengths:?}: its gaps are \
             not the default plan's (compare with a run of the same --lengths only)"
        );
    }
    let clock = Instant::now();
    let data = value(&args, "--data").map(Path::new);
    let written = gapfill_experiment(data, &out, &experiment, &mut |subject, s| {
        eprintln!(
            "[{:>6.1}s] {} take {} frames {:?} method {}: {:.1} mm",
            clock.elapsed().as_secs_f64(),
            subject.number(),
            s.gap.take,
            s.gap.frames,
            s.method,
            s.absolute_mm
        )
    });
    match written {
        Ok(tables) => tables.iter().for_each(|(_, md)| println!("{md}")),
        Err(idrppo::Error::NotAvailable(why)) => println!("{why}; nothing to do"),
        Err(e) => return Err(e.into()),
    }
    Ok(())
}
