//! Walking -> running transfer on CMU subject 35 (30 fps), through
//! `idrppo::eval::protocol::transfer_experiment`: cycles cut at left-foot contact,
//! resampled to the same number of frames; 8-fold cross-validation over the jog trials;
//! training on (walk cycle, jog cycle) pairs of the other folds, testing on the fold's walk
//! cycles against its jog cycles at the same phase (root-relative error, mm). A fold whose
//! jog yields no cycle is reported and left out. The same as `idrppo evaluate transfer`.
//!
//! ```text
//! cargo run --release --example transfer_experiment -- [DIR | --out DIR] [--pairs all|K]
//!     [--frames 64] [--methods oracle,nearest,pca,kernel,idrppo,searched,anchored,
//!     anchored-half,aligned,motion,motion-all,motion-mean,motion-phase,motion-anchored,
//!     motion-anchored-half,motion-aligned,motion-anchored8,phase-pair,motion-sparse8,
//!     mean-jog]
//!     [--inducing 100] [--folds 0,3] [--data CMU_DIR]
//! ```
//! `idrppo`, `searched`, `anchored`, `anchored-half` and `aligned` share one fit per
//! pair; `motion-all`, `motion-phase`, `motion-anchored`, `motion-anchored-half` and
//! `motion-aligned` one fit per fold (sparse, every cycle), `motion` and `motion-anchored8`
//! another (dense, 8 pairs).
//! `--folds` scores only those folds (each still trained on all the others): a quick
//! look, not a table to report. `--inducing` is M of the sparse per-fold transfers.
//! Writes `transfer.md` and `transfer_per_fold.svg` under DIR (default `out/transfer`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use idrppo::eval::protocol::{transfer_experiment, TransferMethod, TransferOptions};

type Res<T> = Result<T, Box<dyn std::error::Error>>;

/// The value after `--key`, if given.
fn value<'a>(args: &'a [String], key: &str) -> Option<&'a str> {
    args.iter().position(|a| a == key).and_then(|i| args.get(i + 1)).map(String::as_str)
}

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let first = args.first().map(String::as_str).filter(|a| !a.starts_with("--"));
    let out = PathBuf::from(value(&args, "--out").or(first).unwrap_or("out/transfer"));
    let frames: usize = value(&args, "--frames").unwrap_or("64").parse()?;
    let pairs_per_fold = match value(&args, "--pairs").unwrap_or("all") {
        "all" => None,
        k => Some(k.parse::<usize>()?),
    };
    let methods = value(&args, "--methods")
        .unwrap_or("oracle,nearest,pca,kernel,idrppo,searched,motion")
        .split(',')
        .map(|k| TransferMethod::from_key(k).ok_or(format!("unknown method {k}")))
        .collect::<Result<Vec<_>, _>>()?;
    let inducing: usize = value(&args, "--inducing").unwrap_or("100").parse()?;
    let test_folds = value(&args, "--folds")
        .map(|f| f.split(',').map(str::parse::<usize>).collect::<Result<Vec<_>, _>>())
        .transpose()?;
    let options = TransferOptions {
        methods,
        pairs_per_fold,
        inducing,
        test_folds,
        ..TransferOptions::default()
    };
    let clock = Instant::now();
    let data = value(&args, "--data").map(Path::new);
    let md = transfer_experiment(data, &out, frames, &options, &mut |s| {
        eprintln!(
            "[{:>6.1}s] fold {} pair {} {}: {:.1} mm",
            clock.elapsed().as_secs_f64(),
            s.fold,
            s.pair,
            s.method.label(),
            s.error_mm
        )
    });
    match md {
        Ok(md) => println!("{md}"),
        Err(idrppo::Error::NotAvailable(why)) => println!("{why}; nothing to do"),
        Err(e) => return Err(e.into()),
    }
    Ok(())
}
