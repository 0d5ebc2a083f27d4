//! Gap filling on real walks: every method on the same seeded gaps, per subject and gap
//! length, through `idrppo::eval::protocol::gapfill_experiment` (each method fills every
//! channel, the root's path included; absolute error with that root path beside the
//! root-relative error). The same as `idrppo evaluate gapfill`.
//!
//! ```text
//! cargo run --release --example gapfill_experiment -- [DIR | --out DIR] [--subjects 35,07,16]
//!     [--lengths 5,10,15,30,45,60] [--gaps 20] [--seed 2021]
//!     [--methods linear,spline,idrnppo,idrppo,improved,auto,improved-takes,auto-takes,
//!                improved-takes-restarts,auto-takes-restarts,
//!                auto-restarts,auto-vrestarts,auto-vrestarts-context,auto-takes-vrestarts]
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
//!
//! The example's own methods (not the protocol's `GapMethod`s; listed after those in the
//! tables, with no figures): `auto-restarts` is auto whose real gap's fit has 3 starts
//! (`AutoFillBuilder::final_restarts`), the simulated gaps' one; `auto-vrestarts` gives
//! the simulated gaps' fits the same 3 starts (`AutoFillBuilder::validation_restarts`),
//! `auto-vrestarts-context` adds `AutoFillBuilder::match_context`, and
//! `auto-takes-vrestarts` is `auto-vrestarts` learning from the session's other takes.

use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Instant;

use idrppo::eval::protocol::{
    gapfill_experiment, plan_for, protocol_fillers, run_gapfill_with, session_takes, GapMethod,
    GapScore, GapfillExperiment, GapfillOptions, MotionFiller, ProtocolFiller, Subject, Take,
    PROTOCOL_RESTARTS,
};
use idrppo::fill::{AutoFill, FillMethod, Filler};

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
    let keys = list::<String>(&args, "--methods", "linear,spline,idrnppo,idrppo,improved")?;
    let methods: Vec<GapMethod> = keys.iter().filter_map(|k| GapMethod::from_key(k)).collect();
    let own = keys
        .iter()
        .filter(|k| GapMethod::from_key(k).is_none())
        .map(|k| OwnMethod::from_key(k).ok_or(format!("unknown method {k}")))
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
    if !own.is_empty() {
        return run_own(data, &out, &experiment, &own, clock);
    }
    let written =
        gapfill_experiment(data, &out, &experiment, &mut |subject, s| progress(clock, subject, s));
    match written {
        Ok(tables) => tables.iter().for_each(|(_, md)| println!("{md}")),
        Err(idrppo::Error::NotAvailable(why)) => println!("{why}; nothing to do"),
        Err(e) => return Err(e.into()),
    }
    Ok(())
}

/// The example's own methods: auto with other starts than the protocol's methods.
#[derive(Debug, Clone, Copy)]
enum OwnMethod {
    /// `auto-restarts`: the real gap's fit from 3 starts, the simulated gaps' from one.
    Restarts,
    /// `auto-vrestarts`: every fit, real and simulated, from 3 starts.
    ValidationRestarts,
    /// `auto-vrestarts-context`: `auto-vrestarts` with matched-context placement.
    ValidationRestartsContext,
    /// `auto-takes-vrestarts`: `auto-vrestarts` learning from the session's other takes.
    TakesValidationRestarts,
}

impl OwnMethod {
    fn from_key(key: &str) -> Option<OwnMethod> {
        Some(match key {
            "auto-restarts" => OwnMethod::Restarts,
            "auto-vrestarts" => OwnMethod::ValidationRestarts,
            "auto-vrestarts-context" => OwnMethod::ValidationRestartsContext,
            "auto-takes-vrestarts" => OwnMethod::TakesValidationRestarts,
            _ => return None,
        })
    }

    fn label(self) -> &'static str {
        match self {
            OwnMethod::Restarts => "auto, 3 starts of the real fit",
            OwnMethod::ValidationRestarts => "auto, 3 starts of every fit",
            OwnMethod::ValidationRestartsContext => "auto, 3 starts of every fit, matched context",
            OwnMethod::TakesValidationRestarts => "auto + session takes, 3 starts of every fit",
        }
    }

    /// The method's filler on `takes` (per take for the session method).
    fn filler(self, takes: &[Take], session_frames: usize) -> Res<ProtocolFiller> {
        let b = AutoFill::builder().final_restarts(PROTOCOL_RESTARTS);
        let b = match self {
            OwnMethod::Restarts => b,
            OwnMethod::ValidationRestartsContext => {
                b.validation_restarts(PROTOCOL_RESTARTS).match_context(true)
            }
            _ => b.validation_restarts(PROTOCOL_RESTARTS),
        };
        let builder = Filler::builder().method(FillMethod::Auto(b.build()?));
        if !matches!(self, OwnMethod::TakesValidationRestarts) {
            return Ok(ProtocolFiller::One(Box::new(builder.build()?)));
        }
        let per_take = (0..takes.len())
            .map(|i| {
                let others = session_takes(takes, &takes[i], i + 1, session_frames);
                builder.clone().training_takes(others).build()
            })
            .collect::<Result<_, _>>()?;
        Ok(ProtocolFiller::PerTake(per_take))
    }
}

/// One scored gap, on stderr (the example's progress).
fn progress(clock: Instant, subject: Subject, s: &GapScore) {
    eprintln!(
        "[{:>6.1}s] {} take {} frames {:?} method {}: {:.1} mm",
        clock.elapsed().as_secs_f64(),
        subject.number(),
        s.gap.take,
        s.gap.frames,
        s.method,
        s.absolute_mm
    )
}

/// The protocol with the protocol's methods and then `own`, one gap after another, each
/// subject's `gapfill_NN.md` and `.tsv` written into `out` (as `gapfill_experiment`,
/// without figures).
fn run_own(
    data: Option<&Path>,
    out: &Path,
    experiment: &GapfillExperiment,
    own: &[OwnMethod],
    clock: Instant,
) -> Res<()> {
    std::fs::create_dir_all(out)?;
    let o = &experiment.options;
    for &subject in &experiment.subjects {
        let trials: Option<Vec<&str>> = match (subject, &experiment.takes35) {
            (Subject::S35, Some(t)) => Some(t.iter().map(String::as_str).collect()),
            _ => None,
        };
        let takes = match data {
            Some(d) => subject.walks_in(d, trials.as_deref())?,
            None => subject.walks(trials.as_deref())?,
        };
        let start = clock.elapsed().as_secs_f64();
        let plan = plan_for(&takes, o)?;
        let mut fillers = protocol_fillers(&takes, o)?;
        let mut labels: Vec<&str> = o.methods.iter().map(|m| m.label()).collect();
        for m in own {
            fillers.push(m.filler(&takes, o.session_frames)?);
            labels.push(m.label());
        }
        let named: Vec<(&str, &dyn MotionFiller)> =
            labels.iter().zip(&fillers).map(|(l, f)| (*l, f as &dyn MotionFiller)).collect();
        let report = run_gapfill_with(&takes, &o.lengths, &plan, &named, &mut |s| {
            progress(clock, subject, s)
        })?;
        let n = subject.number();
        let md = format!(
            "### Subject {n}\n\n{}\nRun time {:.0} s.\n",
            report.to_markdown(&takes, o),
            clock.elapsed().as_secs_f64() - start
        );
        std::fs::write(out.join(format!("gapfill_{n}.md")), &md)?;
        std::fs::write(out.join(format!("gapfill_{n}.tsv")), report.to_tsv(&takes))?;
        println!("{md}");
    }
    Ok(())
}
