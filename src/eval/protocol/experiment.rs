//! The experiments of `docs/results.md` as calls: run a protocol on the CMU data and write
//! its tables (markdown, per-gap TSV) and figures (SVG, feature `plot`) into a folder.
//! The examples `gapfill_experiment` and `transfer_experiment` and the command's
//! `idrppo evaluate` are thin wrappers over these two functions.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::error::{Error, Result};
use crate::eval::protocol::subjects::cmu35_folds_in;
use crate::eval::protocol::{
    cross_validate, run_gapfill_threads, GapScore, GapfillOptions, PairScore, Subject,
    TransferOptions,
};
use crate::shared::shared_path;

/// The gap-filling experiment: which subjects (and subject 35's takes) under which options.
#[derive(Debug, Clone)]
pub struct GapfillExperiment {
    /// Subjects, in the order their tables are written.
    pub subjects: Vec<Subject>,
    /// Subject 35's trials (two digits each); `None`: [`Subject::walk_trials`].
    pub takes35: Option<Vec<String>>,
    /// The protocol's options.
    pub options: GapfillOptions,
    /// Gaps filled at once (1: one after another, the default; 0: one per core); the
    /// scores are the same for any number ([`super::run_gapfill_threads`]).
    pub threads: usize,
}

impl Default for GapfillExperiment {
    /// Subjects 35, 16, 07 with the protocol's defaults.
    fn default() -> Self {
        GapfillExperiment {
            subjects: vec![Subject::S35, Subject::S16, Subject::S07],
            takes35: None,
            options: GapfillOptions::default(),
            threads: 1,
        }
    }
}

/// The CMU folder (`data/mocap/cmu` layout): `data`, or the shared data's.
fn cmu_dir(data: Option<&Path>) -> Result<PathBuf> {
    match data {
        Some(d) => Ok(d.to_path_buf()),
        None => shared_path("data/mocap/cmu").ok_or(Error::NotAvailable(
            "the CMU data was not found: give its folder (the data/mocap/cmu layout) or set IDRPPO_SHARED",
        )),
    }
}

fn write(path: PathBuf, text: &str) -> Result<()> {
    std::fs::write(&path, text).map_err(|source| Error::Io { path, source })
}

/// Run the gap-filling protocol per subject on the CMU folder `data` (the shared data's
/// when `None`) and write `gapfill_NN.md`, `gapfill_NN.tsv` and the figures
/// `gapfill_NN_*.svg` into `out`. Returns each subject's markdown.
///
/// # Errors
/// As the readers and [`super::run_gapfill`]; [`Error::Io`] when `out` cannot be written.
pub fn gapfill_experiment(
    data: Option<&Path>,
    out: &Path,
    experiment: &GapfillExperiment,
    progress: &mut dyn FnMut(Subject, &GapScore),
) -> Result<Vec<(Subject, String)>> {
    let cmu = cmu_dir(data)?;
    std::fs::create_dir_all(out).map_err(|source| Error::Io { path: out.into(), source })?;
    let mut written = Vec::new();
    for &subject in &experiment.subjects {
        let trials: Option<Vec<&str>> = match (subject, &experiment.takes35) {
            (Subject::S35, Some(t)) => Some(t.iter().map(String::as_str).collect()),
            _ => None,
        };
        let takes = subject.walks_in(&cmu, trials.as_deref())?;
        let clock = Instant::now();
        let report =
            run_gapfill_threads(&takes, &experiment.options, experiment.threads, &mut |s| {
                progress(subject, s)
            })?;
        let n = subject.number();
        let md = format!(
            "### Subject {n}\n\n{}\nRun time {:.0} s.\n",
            report.to_markdown(&takes, &experiment.options),
            clock.elapsed().as_secs_f64()
        );
        write(out.join(format!("gapfill_{n}.md")), &md)?;
        write(out.join(format!("gapfill_{n}.tsv")), &report.to_tsv(&takes))?;
        #[cfg(feature = "plot")]
        gapfill_figures(out, n, &takes, &experiment.options, &report)?;
        written.push((subject, md));
    }
    Ok(written)
}

#[cfg(feature = "plot")]
fn gapfill_figures(
    out: &Path,
    subject: &str,
    takes: &[crate::eval::protocol::Take],
    o: &GapfillOptions,
    r: &crate::eval::protocol::GapfillReport,
) -> Result<()> {
    use crate::plot;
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

/// Run the transfer cross-validation on subject 35 of the CMU folder `data` (the shared
/// data's when `None`), cycles of `frames_per_cycle` frames, and write `transfer.md` and
/// `transfer_per_fold.svg` into `out`. Returns the markdown.
///
/// # Errors
/// As the readers and [`cross_validate`]; [`Error::Io`] when `out` cannot be written.
pub fn transfer_experiment(
    data: Option<&Path>,
    out: &Path,
    frames_per_cycle: usize,
    options: &TransferOptions,
    progress: &mut dyn FnMut(&PairScore),
) -> Result<String> {
    let folds = cmu35_folds_in(&cmu_dir(data)?, frames_per_cycle)?;
    let clock = Instant::now();
    let report = cross_validate(&folds, options, progress)?;
    let pairs =
        options.pairs_per_fold.map_or("every training pair".into(), |k| format!("{k} per fold"));
    let md = format!(
        "Cycles of {frames_per_cycle} frames; {pairs}; run time {:.0} s.\n\n{}",
        clock.elapsed().as_secs_f64(),
        report.to_markdown(&folds)
    );
    std::fs::create_dir_all(out).map_err(|source| Error::Io { path: out.into(), source })?;
    write(out.join("transfer.md"), &md)?;
    #[cfg(feature = "plot")]
    if !folds.is_empty() {
        let x_label = format!(
            "fold (0 = {}, ..., {} = {})",
            report.folds[0],
            folds.len() - 1,
            report.folds[folds.len() - 1]
        );
        crate::plot::error_curves(
            out.join("transfer_per_fold.svg"),
            &report.fold_series(),
            "walk -> run transfer: mean root-relative error per fold",
            &x_label,
            "mm",
        )?;
    }
    Ok(md)
}
