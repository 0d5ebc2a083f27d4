//! Independent windows on several threads, with results and progress identical to one
//! thread.
//!
//! Each window's fit runs whole on one thread (the objective itself is single-threaded
//! unless a sparse fit asks for its two terms at once, `GidrmBuilder::term_threads`); the
//! progress a fit reports is recorded and replayed to the caller's
//! observer in window order once the windows are done, so an observer sees the same
//! sequence as with one thread, only later.

#[cfg(feature = "threads")]
use crate::error::Error;
use crate::error::Result;
use crate::observer::{Observer, Progress};

/// Records progress to replay it later, in order.
#[derive(Debug, Default)]
struct Recorder(Vec<Progress>);

impl Observer for Recorder {
    fn observe(&mut self, progress: &Progress) {
        self.0.push(*progress);
    }
}

/// The number of threads a `threads` option means: 0 is every core the system offers.
pub(crate) fn resolve_threads(threads: usize) -> usize {
    if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    }
}

/// Run `fit` for windows `0..n` and hand each result, in window order, to `then`.
/// With one thread (or one window) `fit` and `then` alternate and `fit` reports to
/// `observer` directly; with more, the fits run on a pool of `threads` threads, their
/// progress is recorded and replayed to `observer` just before that window's `then`.
/// The first error in window order is returned, as the sequential loop would.
pub(crate) fn for_each_window<T: Send>(
    threads: usize,
    n: usize,
    observer: &mut dyn Observer,
    fit: impl Fn(usize, &mut dyn Observer) -> Result<T> + Sync,
    mut then: impl FnMut(usize, T, &mut dyn Observer) -> Result<()>,
) -> Result<()> {
    let threads = resolve_threads(threads).min(n);
    if threads <= 1 {
        for i in 0..n {
            let t = fit(i, observer)?;
            then(i, t, observer)?;
        }
        return Ok(());
    }
    let runs = run_parallel(threads, n, &fit)?;
    for (i, (result, events)) in runs.into_iter().enumerate() {
        for p in &events {
            observer.observe(p);
        }
        then(i, result?, observer)?;
    }
    Ok(())
}

#[cfg(feature = "threads")]
fn run_parallel<T: Send>(
    threads: usize,
    n: usize,
    fit: &(impl Fn(usize, &mut dyn Observer) -> Result<T> + Sync),
) -> Result<Vec<(Result<T>, Vec<Progress>)>> {
    use rayon::prelude::*;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|_| {
        Error::NotAvailable("the operating system refused the fill's worker threads")
    })?;
    Ok(pool.install(|| {
        (0..n)
            .into_par_iter()
            .map(|i| {
                let mut rec = Recorder::default();
                let r = fit(i, &mut rec);
                (r, rec.0)
            })
            .collect()
    }))
}

/// Without the `threads` feature the windows run one after another.
#[cfg(not(feature = "threads"))]
fn run_parallel<T: Send>(
    _threads: usize,
    n: usize,
    fit: &(impl Fn(usize, &mut dyn Observer) -> Result<T> + Sync),
) -> Result<Vec<(Result<T>, Vec<Progress>)>> {
    Ok((0..n)
        .map(|i| {
            let mut rec = Recorder::default();
            let r = fit(i, &mut rec);
            (r, rec.0)
        })
        .collect())
}
