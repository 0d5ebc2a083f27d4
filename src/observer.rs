//! Progress of a fit: one observer type for every fit of the crate.
//!
//! A fit calls [`Observer::observe`] after each of its iterations with a [`Progress`]:
//! which [`Stage`] of the procedure is running, the iteration, the most it will run and
//! the objective there. Any `FnMut(&Progress)` closure is an observer; [`Silent`] is the
//! one that does nothing (what `fit` uses). The library itself prints nothing.
//!
//! ```
//! use idrppo::observer::{Progress, Stage};
//! use idrppo::motion::generate::{walk_run_pair, GaitParams};
//! use idrppo::{Idrppo, Iterations, TrainingSet};
//!
//! # fn main() -> idrppo::Result<()> {
//! let (walk, _) = walk_run_pair(&GaitParams::walk(), &GaitParams::run())?;
//! let y = walk.data().to_owned();
//! let y = y.select(ndarray::Axis(1), &[3, 4, 5, 6, 7, 8, 9, 10]);
//! let missing: Vec<bool> = (0..y.nrows()).map(|t| (20..26).contains(&t)).collect();
//! let data = TrainingSet::new(y).with_missing(missing);
//! let config = Idrppo::builder()
//!     .latent_learning(Iterations::new(3, 5))
//!     .refit(Iterations::new(2, 5))
//!     .build()?;
//! let mut stages: Vec<Stage> = Vec::new();
//! let mut observer = |p: &Progress| {
//!     if stages.last() != Some(&p.stage) {
//!         stages.push(p.stage);
//!     }
//! };
//! config.fit_with(&data, None, &mut observer)?;
//! assert_eq!(stages, [Stage::LatentLearning, Stage::Placement, Stage::Refit, Stage::BackMapping]);
//! # Ok(())
//! # }
//! ```

/// Which part of a fit is running.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Stage {
    /// A GIDRM fit on its own ([`crate::Gidrm::fit_with`]).
    Gidrm,
    /// IDRPPO step 1: the GIDRM of the type I motion, missing frames free (S11 x S12).
    LatentLearning,
    /// IDRPPO step 2: placement of the missing frames' latent points (S21).
    Placement,
    /// IDRPPO step 3: the refit f_1 (S31 x S32).
    Refit,
    /// IDRPPO step 3: the back-mapping g (one report per selected centre).
    BackMapping,
    /// IDRPPO step 4: f_2 with the latent points fixed (S41 x S42).
    Type2Mapping,
    /// Beyond the paper: the optimised dynamics bridge of one gap.
    Bridge,
    /// A Motion-level fill ([`crate::fill::Filler::fill_with`]) has finished window
    /// `index` (0-based) of `of`; the objective is the window's final fit objective (0
    /// when the window needed no model fit). The fits inside a window report their own
    /// stages before it.
    Window {
        /// Which window.
        index: usize,
        /// How many windows there are.
        of: usize,
    },
    /// A transfer ([`crate::transfer::Transfer::learn_with`]) has cut and paired its
    /// cycles: `iteration` is the number of pairs, `max_iterations` the stacked frames;
    /// the IDRPPO fit's stages follow.
    Pairing,
}

/// What an observer sees after one iteration of a fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// The part of the fit running.
    pub stage: Stage,
    /// The iteration just finished (0-based) within the stage.
    pub iteration: usize,
    /// The most iterations the stage will run (it may stop earlier).
    pub max_iterations: usize,
    /// The stage's objective after the iteration.
    pub objective: f64,
}

/// Receives the [`Progress`] of a fit.
pub trait Observer {
    /// Called after each iteration.
    fn observe(&mut self, progress: &Progress);
}

impl<F: FnMut(&Progress)> Observer for F {
    fn observe(&mut self, progress: &Progress) {
        self(progress)
    }
}

/// The observer that does nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Observer for Silent {
    fn observe(&mut self, _progress: &Progress) {}
}

impl std::fmt::Display for Progress {
    /// `Refit 3/20 objective -1234.5`; a finished window reads `window 2/5 done`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.stage {
            Stage::Window { index, of } => write!(f, "window {}/{of} done", index + 1),
            Stage::Pairing => {
                write!(f, "pairing: {} cycle pairs, {} frames", self.iteration, self.max_iterations)
            }
            stage => write!(
                f,
                "{stage:?} {}/{} objective {:.4}",
                self.iteration + 1,
                self.max_iterations,
                self.objective
            ),
        }
    }
}

/// A ready observer that writes one progress line to a writer of the caller's choice
/// (standard error, a log file): every `every`-th iteration of a stage, its last one,
/// and every window and pairing report. Write errors are ignored: progress is not worth
/// failing a fit for.
///
/// ```
/// use idrppo::observer::{Observer, Progress, ProgressLines, Stage};
/// let mut out = Vec::new();
/// let mut lines = ProgressLines::new(&mut out).every(10);
/// for i in 0..20 {
///     lines.observe(&Progress { stage: Stage::Refit, iteration: i, max_iterations: 20, objective: -1.0 });
/// }
/// drop(lines);
/// let text = String::from_utf8(out).unwrap();
/// assert_eq!(text.lines().collect::<Vec<_>>(), ["Refit 1/20 objective -1.0000", "Refit 11/20 objective -1.0000", "Refit 20/20 objective -1.0000"]);
/// ```
#[derive(Debug)]
pub struct ProgressLines<W: std::io::Write> {
    out: W,
    every: usize,
}

impl<W: std::io::Write> ProgressLines<W> {
    /// Lines to `out`, every iteration.
    pub fn new(out: W) -> Self {
        ProgressLines { out, every: 1 }
    }

    /// Only every `n`-th iteration of a stage (and its last); 0 counts as 1.
    pub fn every(mut self, n: usize) -> Self {
        self.every = n.max(1);
        self
    }
}

impl<W: std::io::Write> Observer for ProgressLines<W> {
    fn observe(&mut self, p: &Progress) {
        let always = matches!(p.stage, Stage::Window { .. } | Stage::Pairing);
        if always || p.iteration.is_multiple_of(self.every) || p.iteration + 1 >= p.max_iterations {
            let _ = writeln!(self.out, "{p}");
        }
    }
}
