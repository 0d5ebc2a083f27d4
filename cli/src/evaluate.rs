//! `idrppo evaluate`: the library's experiment runners with typed options.

use idrppo::eval::protocol::{
    gapfill_experiment, transfer_experiment, GapMethod, GapfillExperiment, GapfillOptions, Subject,
    TransferMethod, TransferOptions,
};

use crate::args::{EvaluateArgs, Experiment, GapfillEvalArgs, TransferEvalArgs};

/// Run `idrppo evaluate`.
pub fn run(a: EvaluateArgs) -> Result<(), String> {
    match a.experiment {
        Experiment::Gapfill(g) => gapfill(g),
        Experiment::Transfer(t) => transfer(t),
    }
}

fn parse<T>(
    keys: &[String],
    what: &str,
    f: impl Fn(&str) -> Option<T>,
    known: &str,
) -> Result<Vec<T>, String> {
    keys.iter().map(|k| f(k).ok_or_else(|| format!("unknown {what} '{k}': use {known}"))).collect()
}

fn gapfill(a: GapfillEvalArgs) -> Result<(), String> {
    let subjects = parse(&a.subjects, "subject", Subject::from_number, "35, 07, 16")?;
    let methods = parse(
        &a.methods,
        "method",
        GapMethod::from_key,
        "linear, spline, idrnppo, idrppo, improved, auto, landing, improved-takes, auto-takes",
    )?;
    let experiment = GapfillExperiment {
        subjects,
        takes35: Some(a.takes35),
        options: GapfillOptions {
            lengths: a.lengths,
            gaps_per_length: a.gaps,
            seed: a.seed,
            methods,
            ..GapfillOptions::default()
        },
        threads: a.threads,
    };
    let written = gapfill_experiment(a.data.as_deref(), &a.out, &experiment, &mut |subject, s| {
        eprintln!(
            "subject {} take {} frames {}..{} method {}: {:.1} mm",
            subject.number(),
            s.gap.take,
            s.gap.frames.start,
            s.gap.frames.end,
            s.method,
            s.absolute_mm
        )
    })
    .map_err(|e| e.to_string())?;
    for (_, md) in written {
        println!("{md}");
    }
    eprintln!("wrote the tables and figures into {}", a.out.display());
    Ok(())
}

fn transfer(a: TransferEvalArgs) -> Result<(), String> {
    let methods = parse(
        &a.methods,
        "method",
        TransferMethod::from_key,
        "oracle, nearest, pca, kernel, idrppo, motion",
    )?;
    let options =
        TransferOptions { methods, pairs_per_fold: a.pairs, ..TransferOptions::default() };
    let md = transfer_experiment(a.data.as_deref(), &a.out, a.frames, &options, &mut |s| {
        eprintln!("fold {} pair {} {}: {:.1} mm", s.fold, s.pair, s.method.label(), s.error_mm)
    })
    .map_err(|e| e.to_string())?;
    println!("{md}");
    eprintln!("wrote the table and figure into {}", a.out.display());
    Ok(())
}
