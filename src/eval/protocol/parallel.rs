//! The gap-filling protocol with its gaps on several threads, scores identical to one
//! thread (but for the seconds each fill took).

use super::fillers::MotionFiller;
use super::gapfill::{
    plan_for, protocol_fillers, run_gapfill_with, GapScore, GapfillOptions, GapfillReport, Take,
};
use super::gaps::GapPlan;
use crate::error::Result;

/// [`super::run_gapfill`] with its gaps filled `threads` at a time (1: one after
/// another; 0: one per core). Each gap runs every method on one thread, as
/// [`run_gapfill_with`] does on a plan of that gap alone; the per-gap reports are joined
/// in the plan's order and `progress` sees the scores in that order once all gaps are
/// done (with one thread, as each is scored: exactly [`super::run_gapfill`]).
///
/// # Errors
/// As [`super::run_gapfill`].
pub fn run_gapfill_threads(
    takes: &[Take],
    options: &GapfillOptions,
    threads: usize,
    progress: &mut dyn FnMut(&GapScore),
) -> Result<GapfillReport> {
    let plan = plan_for(takes, options)?;
    let fillers = protocol_fillers(takes, options)?;
    let labels: Vec<&str> = options.methods.iter().map(|m| m.label()).collect();
    let one_gap = |k: usize| {
        let named: Vec<(&str, &dyn MotionFiller)> =
            labels.iter().zip(&fillers).map(|(l, f)| (*l, f as &dyn MotionFiller)).collect();
        let sub = GapPlan { gaps: vec![plan.gaps[k].clone()], skipped: Vec::new() };
        run_gapfill_with(takes, &options.lengths, &sub, &named, &mut |_| {})
    };
    let n = plan.gaps.len();
    let threads = crate::fill::resolve_threads(threads).min(n);
    if threads <= 1 {
        let named: Vec<(&str, &dyn MotionFiller)> =
            labels.iter().zip(&fillers).map(|(l, f)| (*l, f as &dyn MotionFiller)).collect();
        return run_gapfill_with(takes, &options.lengths, &plan, &named, progress);
    }
    let parts = map_parallel(threads, n, &one_gap)?;
    let mut report = GapfillReport {
        methods: labels.iter().map(|l| l.to_string()).collect(),
        lengths: options.lengths.clone(),
        skipped: plan.skipped.clone(),
        ..GapfillReport::default()
    };
    for part in parts {
        let part = part?;
        part.scores.iter().for_each(&mut *progress);
        report.scores.extend(part.scores);
        report.failures.extend(part.failures);
    }
    Ok(report)
}

#[cfg(feature = "threads")]
fn map_parallel<T: Send>(
    threads: usize,
    n: usize,
    f: &(impl Fn(usize) -> T + Sync),
) -> Result<Vec<T>> {
    use rayon::prelude::*;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|_| {
        crate::Error::NotAvailable("the operating system refused the protocol's worker threads")
    })?;
    Ok(pool.install(|| (0..n).into_par_iter().map(f).collect()))
}

/// Without the `threads` feature the gaps run one after another.
#[cfg(not(feature = "threads"))]
fn map_parallel<T: Send>(
    _threads: usize,
    n: usize,
    f: &(impl Fn(usize) -> T + Sync),
) -> Result<Vec<T>> {
    Ok((0..n).map(f).collect())
}
