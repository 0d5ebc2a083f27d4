//! The IDRPPO steps (paper section 2.3, `docs/model.md` section 5), one function each:
//!
//! 1. [`Stage::LatentLearning`]: the GIDRM on Y_I, missing frames as free latent points.
//! 2. [`Stage::Placement`]: the gap points placed ([`GapPlacement`]).
//! 3. [`Stage::Refit`]: the refit f_1; [`Stage::BackMapping`]: g by OFS.
//! 4. [`Stage::Type2Mapping`]: f_2 with X_1 fixed (with a type II motion).

use std::time::Instant;

use ndarray::{s, Array2, ArrayView2, Axis};

use super::bridge::{landing_bridge, optimise_bridge};
use super::model::{completion, Model};
use super::params::{GapPlacement, Idrppo};
use crate::error::{Error, Result};
use crate::gidrm::{
    interpolate_missing_latent, start_with_entry_mask, whitened_pca, Approximation, FitReport,
    Gidrm, GidrmModel, LatentFreedom, Start, TrainingSet,
};
use crate::motion::generate::SplitMix64;
use crate::observer::{Observer, Progress, Silent, Stage};
use crate::projection::{find_gaps, Gap, ProjectionReport};
use crate::rbf::RbfNetwork;

/// Time and outcome of one GIDRM fit inside the pipeline.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// The fit's own report (objectives, iterations, evaluations, jitter).
    pub fit: FitReport,
    /// Wall time of the step in seconds.
    pub seconds: f64,
}

/// What the placement step (2) did.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacementReport {
    /// The placement used.
    pub placement: GapPlacement,
    /// Per-gap projection objectives before and after (projection only).
    pub projection: Option<ProjectionReport>,
    /// Per-gap bridge energies before and after the optimisation (bridges only).
    pub bridge_energies: Vec<(f64, f64)>,
    /// Wall time in seconds.
    pub seconds: f64,
}

/// What the back-mapping fit did.
#[derive(Debug, Clone, PartialEq)]
pub struct BackMappingReport {
    /// Centres chosen.
    pub centres: usize,
    /// Mean squared error of g on its training frames (latent units).
    pub training_mse: f64,
    /// The RBF width b used.
    pub width: f64,
    /// Wall time in seconds.
    pub seconds: f64,
}

/// What every step of the pipeline did.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineReport {
    /// Step 1: GIDRM on Y_I.
    pub step1: StepReport,
    /// Step 2: placement of the missing frames' latent points.
    pub placement: PlacementReport,
    /// Step 3: the refit, f_1.
    pub step3: StepReport,
    /// Step 3: the back-mapping g.
    pub back_mapping: BackMappingReport,
    /// Step 4: f_2 (with a type II motion).
    pub step4: Option<StepReport>,
    /// Whole pipeline, seconds.
    pub total_seconds: f64,
}

impl Idrppo {
    /// Run steps 1-4 on a type I motion (with its missing-frame mask and segments) and,
    /// optionally, a type II motion paired with it frame by frame, silently.
    pub fn fit(&self, type1: &TrainingSet, type2: Option<ArrayView2<'_, f64>>) -> Result<Model> {
        self.fit_with(type1, type2, &mut Silent)
    }

    /// [`Idrppo::fit`], reporting every step's iterations to `observer` under its
    /// [`Stage`]. Every input is checked before step 1 starts.
    pub fn fit_with(
        &self,
        type1: &TrainingSet,
        type2: Option<ArrayView2<'_, f64>>,
        observer: &mut dyn Observer,
    ) -> Result<Model> {
        let clock = Instant::now();
        // Parameters from a builder are checked already; deserialised ones are not.
        self.check()?;
        let gaps = self.check_inputs(type1, type2)?;
        let first = self.first_restart;
        let mut best = self.steps_1_to_3(type1, &gaps, first, observer)?;
        for k in first + 1..first + self.restarts {
            // A perturbed start that fails numerically is one chance less, not an error;
            // any other error is the caller's. The first of equal objectives stays, so
            // n = 1 is exactly the single fit.
            match self.steps_1_to_3(type1, &gaps, k, observer) {
                Ok(fit) if fit.step3.fit.final_objective < best.step3.fit.final_objective => {
                    best = fit;
                }
                Ok(_) => {}
                Err(e) if is_numerical(&e) => {}
                Err(e) => return Err(e),
            }
        }
        let Steps13 { f1, step1, placement, step3 } = best;
        let completed = completion(&f1, self.placement.boundary_correction())?;
        let t = Instant::now();
        let g = self.back_mapping_step(&f1, observer)?;
        let back_mapping = BackMappingReport {
            centres: g.n_centres(),
            training_mse: g.selection().map_or(0.0, |s| s.training_mse),
            width: g.width(),
            seconds: t.elapsed().as_secs_f64(),
        };
        let (f2, step4) = match type2 {
            Some(y2) => {
                let t = Instant::now();
                let f2 = self.type2_step(&f1, y2, observer)?;
                let rep =
                    StepReport { fit: f2.report().clone(), seconds: t.elapsed().as_secs_f64() };
                (Some(f2), Some(rep))
            }
            None => (None, None),
        };
        let report = PipelineReport {
            step1,
            placement,
            step3,
            back_mapping,
            step4,
            total_seconds: clock.elapsed().as_secs_f64(),
        };
        Ok(Model::new(self.clone(), f1, g, f2, completed, Some(report))
            .with_observed_entries(type1))
    }

    /// Steps 1-3 from start `restart` (0: the unperturbed start; see
    /// [`crate::IdrppoBuilder::restarts`]): the refit f_1 and the steps' reports.
    fn steps_1_to_3(
        &self,
        type1: &TrainingSet,
        gaps: &[Gap],
        restart: usize,
        observer: &mut dyn Observer,
    ) -> Result<Steps13> {
        let t = Instant::now();
        let (m1, x1) = self.latent_learning_step(type1, gaps, restart, observer)?;
        let step1 = StepReport { fit: m1.report().clone(), seconds: t.elapsed().as_secs_f64() };
        let (x1, placement) = self.placement_step(&m1, x1, type1, gaps, observer)?;
        let t = Instant::now();
        let f1 = self.refit_step(type1, &m1, x1, observer)?;
        let step3 = StepReport { fit: f1.report().clone(), seconds: t.elapsed().as_secs_f64() };
        Ok(Steps13 { f1, step1, placement, step3 })
    }

    /// Every check that can fail before the fits: the type I data, the type II motion's
    /// size and values, gaps at an edge, and the observed runs an observed bridge needs.
    fn check_inputs(
        &self,
        type1: &TrainingSet,
        type2: Option<ArrayView2<'_, f64>>,
    ) -> Result<Vec<Gap>> {
        let q = self.gidrm.latent_dim;
        type1.validate(q)?;
        if let Some(y2) = type2 {
            check_type2(y2, type1.y().nrows(), q)?;
        }
        let gaps = find_gaps(type1.missing(), type1.segment_starts())?;
        if matches!(self.placement, GapPlacement::ObservedBridge { .. }) && !gaps.is_empty() {
            let (observed, _) = observed_runs(type1);
            if observed.len() < q + 2 {
                return Err(Error::InvalidMask(format!(
                    "GapPlacement::ObservedBridge learns the dynamics from runs of at least 2 \
                     consecutive observed frames; the gaps leave {} such frames and latent_dim \
                     q = {q} needs at least {}: leave more observed frames between the gaps and \
                     the ends, or use GapPlacement::Projection",
                    observed.len(),
                    q + 2
                )));
            }
        }
        Ok(gaps)
    }

    /// Step 1: the GIDRM on Y_I from whitened PCA (missing frames interpolated; perturbed
    /// for a `restart` > 0), or on the observed frames only for an observed bridge. Returns the model and every
    /// frame's latent point.
    fn latent_learning_step(
        &self,
        type1: &TrainingSet,
        gaps: &[Gap],
        restart: usize,
        observer: &mut dyn Observer,
    ) -> Result<(GidrmModel, Array2<f64>)> {
        let mut x_start = start_latent(type1, self.gidrm.latent_dim)?;
        perturb_start(&mut x_start, restart);
        let gidrm = self.gidrm.for_step(self.latent_learning, LatentFreedom::Free);
        let stage = Stage::LatentLearning;
        if !matches!(self.placement, GapPlacement::ObservedBridge { .. }) || gaps.is_empty() {
            let start = Start { latent: Some(x_start), ..Start::default() };
            let m1 = for_data(gidrm, type1).fit_staged(type1, start, stage, observer)?;
            let x1 = m1.latent().to_owned();
            return Ok((m1, x1));
        }
        // The observed frames alone, one segment per run of consecutive observed frames.
        // A run of a single frame has no dynamics pair: it keeps its PCA start until step 3.
        let (observed, starts) = observed_runs(type1);
        let data = TrainingSet::new(type1.y().select(Axis(0), &observed)).with_segments(starts);
        let start = Start { latent: Some(x_start.select(Axis(0), &observed)), ..Start::default() };
        let m1 = for_data(gidrm, &data).fit_staged(&data, start, stage, observer)?;
        let mut x1 = x_start;
        for (k, &r) in observed.iter().enumerate() {
            x1.row_mut(r).assign(&m1.latent().row(k));
        }
        Ok((m1, x1))
    }

    /// Step 2: place the gaps' latent points.
    fn placement_step(
        &self,
        m1: &GidrmModel,
        mut x1: Array2<f64>,
        type1: &TrainingSet,
        gaps: &[Gap],
        observer: &mut dyn Observer,
    ) -> Result<(Array2<f64>, PlacementReport)> {
        let t = Instant::now();
        let mut projection = None;
        let mut bridge_energies = Vec::new();
        if !gaps.is_empty() {
            match self.placement {
                GapPlacement::Projection(p) => {
                    let (x, rep) = p.project_gaps_with(
                        x1.view(),
                        type1.missing(),
                        type1.segment_starts(),
                        observer,
                    )?;
                    x1 = x;
                    projection = Some(rep);
                }
                GapPlacement::None => {}
                GapPlacement::ObservedBridge { iterations, .. } => {
                    for (k, gap) in gaps.iter().enumerate() {
                        let a = x1.row(gap.start - 1).to_owned();
                        let b = x1.row(gap.end).to_owned();
                        let n = self.bridge_candidates;
                        let start = landing_bridge(m1, a.view(), b.view(), gap.len(), n)?;
                        let (bridge, before, after) =
                            optimise_bridge(m1, a.view(), b.view(), start.view(), iterations)?;
                        observer.observe(&Progress {
                            stage: Stage::Bridge,
                            iteration: k,
                            max_iterations: gaps.len(),
                            objective: after,
                        });
                        bridge_energies.push((before, after));
                        x1.slice_mut(s![gap.start..gap.end, ..]).assign(&bridge);
                    }
                }
            }
        }
        let report = PlacementReport {
            placement: self.placement,
            projection,
            bridge_energies,
            seconds: t.elapsed().as_secs_f64(),
        };
        Ok((x1, report))
    }

    /// Step 3: refit the GIDRM on Y_I from step 1's hyperparameters and step 2's points.
    fn refit_step(
        &self,
        type1: &TrainingSet,
        m1: &GidrmModel,
        x1: Array2<f64>,
        observer: &mut dyn Observer,
    ) -> Result<GidrmModel> {
        let freedom = if self.refit_moves_missing {
            LatentFreedom::Free
        } else {
            LatentFreedom::FixedRows(type1.missing().to_vec())
        };
        let start = Start { latent: Some(x1), ..Start::warm(m1) };
        for_data(self.gidrm.for_step(self.refit, freedom), type1).fit_staged(
            type1,
            start,
            Stage::Refit,
            observer,
        )
    }

    /// Step 3: the back-mapping g, Y_I -> X_1 by OFS on f_1's observed frames.
    pub(crate) fn back_mapping_step(
        &self,
        f1: &GidrmModel,
        observer: &mut dyn Observer,
    ) -> Result<RbfNetwork> {
        let observed = f1.layout().observed.clone();
        let x_obs = f1.latent().select(Axis(0), &observed);
        let g = self.back_mapping.fit(f1.observed_frames(), x_obs.view())?;
        let mse = g.selection().map_or(0.0, |s| s.training_mse);
        observer.observe(&Progress {
            stage: Stage::BackMapping,
            iteration: 0,
            max_iterations: 1,
            objective: mse,
        });
        Ok(g)
    }

    /// Step 4: f_2, the GIDRM of the type II motion on f_1's latent points held fixed.
    pub(crate) fn type2_step(
        &self,
        f1: &GidrmModel,
        y2: ArrayView2<'_, f64>,
        observer: &mut dyn Observer,
    ) -> Result<GidrmModel> {
        let data = TrainingSet::new(y2.to_owned()).with_segments(f1.segment_starts().to_vec());
        let start = Start::warm(f1);
        let mut gidrm = self.gidrm.for_step(self.type2_mapping, LatentFreedom::Fixed);
        gidrm.latent_dim = f1.latent_dim();
        for_data(gidrm, &data).fit_staged(&data, start, Stage::Type2Mapping, observer)
    }
}

/// Steps 1-3 of one start: the refit f_1 and the steps' reports.
struct Steps13 {
    f1: GidrmModel,
    step1: StepReport,
    placement: PlacementReport,
    step3: StepReport,
}

/// Start `restart` of [`crate::IdrppoBuilder::restarts`]: for `restart` > 0, Gaussian
/// noise seeded by `restart`, of sd [`Idrppo::RESTART_SPREAD`] times each column's sd,
/// added to every latent point; start 0 is left as it is.
fn perturb_start(x: &mut Array2<f64>, restart: usize) {
    if restart == 0 {
        return;
    }
    let mut rng = SplitMix64::new(0x5EED_0000 ^ restart as u64);
    let sds: Vec<f64> = x.columns().into_iter().map(|c| c.std(0.0)).collect();
    for mut row in x.rows_mut() {
        for (v, sd) in row.iter_mut().zip(&sds) {
            *v += Idrppo::RESTART_SPREAD * sd * rng.next_normal();
        }
    }
}

/// The parameters of one fit on `data`: a sparse choice with at least as many inducing
/// points as frames (M >= N) is fitted dense (it would cost O(N^3) anyway, and M = N is
/// the bound's ill-conditioned case), and so is data with partly observed frames (an
/// entry-wise mask, which the sparse objective does not take); the fitted model's
/// [`GidrmModel::approximation`] records the choice.
fn for_data(mut gidrm: Gidrm, data: &TrainingSet) -> Gidrm {
    if let Approximation::Sparse { inducing } = gidrm.approximation {
        if data.entry_mask().is_some() || inducing >= data.y().nrows() {
            gidrm.approximation = Approximation::Dense;
        }
    }
    gidrm
}

/// The type II motion: `n` frames (paired with the type I frames), more than q channels,
/// finite values of usable magnitude.
pub(crate) fn check_type2(y2: ArrayView2<'_, f64>, n: usize, q: usize) -> Result<()> {
    if y2.nrows() != n {
        return Err(Error::Shape {
            what: "type II motion",
            expected: format!("{n} frames (paired frame by frame with the type I motion's {n})"),
            got: format!("{} frames x {} channels", y2.nrows(), y2.ncols()),
        });
    }
    if y2.ncols() <= q {
        return Err(Error::Shape {
            what: "type II motion",
            expected: format!(
                "more than latent_dim = {q} channels (f_2 maps q latent dimensions to them)"
            ),
            got: format!("{} frames x {} channels", y2.nrows(), y2.ncols()),
        });
    }
    crate::error::check_input("type II motion", y2)
}

/// Starting latent points for every frame: whitened PCA of the observed rows, missing
/// frames interpolated between their neighbours.
fn start_latent(data: &TrainingSet, q: usize) -> Result<Array2<f64>> {
    let observed = data.observed();
    let yo = data.y().select(Axis(0), &observed);
    let mean = yo.mean_axis(Axis(0)).ok_or(Error::TooFewFrames {
        what: "IDRPPO (observed frames)",
        needed: 2,
        got: 0,
    })?;
    let xo = whitened_pca((&yo - &mean).view(), q)?;
    match data.entry_mask() {
        Some(mask) => start_with_entry_mask(xo.view(), data.y(), mask, data.segment_starts()),
        None => interpolate_missing_latent(xo.view(), data.missing(), data.segment_starts()),
    }
}

/// The observed frames in runs of at least 2 consecutive frames (a gap or a segment
/// start cuts the time line), and the start of each run in that list.
fn observed_runs(data: &TrainingSet) -> (Vec<usize>, Vec<usize>) {
    let all = data.observed();
    let segments = data.segment_starts();
    let mut runs: Vec<Vec<usize>> = Vec::new();
    for (k, &r) in all.iter().enumerate() {
        let cut = k == 0 || r != all[k - 1] + 1 || segments.contains(&r);
        match runs.last_mut() {
            Some(run) if !cut => run.push(r),
            _ => runs.push(vec![r]),
        }
    }
    runs.retain(|run| run.len() >= 2);
    let mut observed = Vec::new();
    let mut starts = Vec::new();
    for run in &runs {
        starts.push(observed.len());
        observed.extend_from_slice(run);
    }
    (observed, starts)
}

/// True for the errors a perturbed start can meet by its own numerics (a factorisation,
/// a non-finite value, an optimiser that fails or diverges), which skip that start.
fn is_numerical(e: &Error) -> bool {
    matches!(
        e,
        Error::NotPositiveDefinite { .. }
            | Error::NonFinite { .. }
            | Error::NonFiniteResult { .. }
            | Error::Diverged { .. }
            | Error::Optimizer { .. }
            | Error::NoConvergence { .. }
    )
}
