//! Walking -> running transfer on CMU subject 35 (30 fps), the protocol of
//! `idrppo::eval::protocol::transfer`: cycles cut at left-foot contact, resampled to the
//! same number of frames; 8-fold cross-validation over the jog trials; training on
//! (walk cycle, jog cycle) pairs of the other folds, testing on the fold's walk cycles
//! against its jog cycles at the same phase (root-relative error, mm). A fold whose jog
//! yields no cycle is reported and left out.
//!
//! ```text
//! cargo run --release --example transfer_experiment -- [DIR | --out DIR] [--pairs all|K]
//!     [--frames 64] [--methods oracle,nearest,pca,kernel,idrppo,motion]
//! ```
//! Writes `transfer.md` and `transfer_per_fold.svg` under DIR (default `out/transfer`).

use std::path::PathBuf;
use std::time::Instant;

use idrppo::eval::protocol::subjects::cmu35_folds;
use idrppo::eval::protocol::{cross_validate, TransferMethod, TransferOptions};
use idrppo::plot;

type Res<T> = Result<T, Box<dyn std::error::Error>>;

/// The value after `--key`, if given.
fn value<'a>(args: &'a [String], key: &str) -> Option<&'a str> {
    args.iter().position(|a| a == key).and_then(|i| args.get(i + 1)).map(String::as_str)
}

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    // The folder: `--out DIR`, or a first argument that is not an option.
    let first = args.first().map(String::as_str).filter(|a| !a.starts_with("--"));
    let out = PathBuf::from(value(&args, "--out").or(first).unwrap_or("out/transfer"));
    let frames: usize = value(&args, "--frames").unwrap_or("64").parse()?;
    let pairs_per_fold = match value(&args, "--pairs").unwrap_or("all") {
        "all" => None,
        k => Some(k.parse::<usize>()?),
    };
    let methods = value(&args, "--methods")
        .unwrap_or("oracle,nearest,pca,kernel,idrppo,motion")
        .split(',')
        .map(|k| TransferMethod::from_key(k).ok_or(format!("unknown method {k}")))
        .collect::<Result<Vec<_>, _>>()?;
    let folds = match cmu35_folds(frames) {
        Ok(f) => f,
        Err(e) => {
            println!("subject 35 data: {e}; nothing to do");
            return Ok(());
        }
    };
    let options = TransferOptions { methods, pairs_per_fold, ..TransferOptions::default() };
    let clock = Instant::now();
    let report = cross_validate(&folds, &options, &mut |s| {
        eprintln!(
            "[{:>6.1}s] fold {} pair {} {}: {:.1} mm",
            clock.elapsed().as_secs_f64(),
            s.fold,
            s.pair,
            s.method.label(),
            s.error_mm
        )
    })?;
    let pairs = pairs_per_fold.map_or("every training pair".into(), |k| format!("{k} per fold"));
    let md = format!(
        "Cycles of {frames} frames; {pairs}; run time {:.0} s.\n\n{}",
        clock.elapsed().as_secs_f64(),
        report.to_markdown(&folds)
    );
    std::fs::create_dir_all(&out)?;
    std::fs::write(out.join("transfer.md"), &md)?;
    println!("{md}");
    let x_label = format!(
        "fold (0 = {}, ..., {} = {})",
        report.folds[0],
        folds.len() - 1,
        report.folds[folds.len() - 1]
    );
    plot::error_curves(
        out.join("transfer_per_fold.svg"),
        &report.fold_series(),
        "walk -> run transfer: mean root-relative error per fold",
        &x_label,
        "mm",
    )?;
    Ok(())
}
