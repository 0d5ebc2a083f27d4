//! The fitted IDRPPO model: the completed type I motion, f_1, g, and f_2; transfer
//! `y_II = f_2(g(y_I))` and its refinement by the pose -> latent search.

use ndarray::{Array1, Array2, ArrayView1, ArrayView2, Axis};

use super::params::Idrppo;
use super::steps::{check_type2, PipelineReport};
use crate::error::{Error, Result};
use crate::gidrm::{GidrmModel, LatentSearchCost, TrainingSet};
use crate::observer::Silent;
use crate::projection::find_gaps;
use crate::rbf::RbfNetwork;

/// Where [`Model::transfer_searched`] starts each pose's latent search.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum SearchStart {
    /// The paper's back-mapping g(y). The default.
    #[default]
    BackMapping,
    /// The latent point of the training frame nearest to the pose
    /// ([`GidrmModel::nearest_training_latent`]): a global start that does not inherit
    /// g's phase errors.
    NearestFrame,
    /// Whichever of the two has the lower search cost, pose by pose.
    Best,
}

/// A fitted IDRPPO model: the completed type I motion, f_1, g, and f_2 when a type II
/// motion was given.
#[derive(Debug, Clone)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(into = "super::saved::SavedModel", try_from = "super::saved::SavedModel")
)]
pub struct Model {
    pub(crate) config: Idrppo,
    pub(crate) f1: GidrmModel,
    pub(crate) g: RbfNetwork,
    pub(crate) f2: Option<GidrmModel>,
    completed: Array2<f64>,
    report: Option<PipelineReport>,
    /// Fitted on partly observed frames: their observed entries are in `completed`
    /// but not in the saved format, so such a model is not saved (see `to_json`).
    pub(crate) partly_observed: bool,
}

/// The completed type I motion of f_1: its observed training frames unchanged, the
/// missing frames `f_1(x)`, with the boundary correction when asked for.
pub(crate) fn completion(f1: &GidrmModel, boundary_correction: bool) -> Result<Array2<f64>> {
    let missing = f1.missing();
    let n = missing.len();
    let mut completed = Array2::zeros((n, f1.n_channels()));
    let observed = &f1.layout().observed;
    for (k, &r) in observed.iter().enumerate() {
        completed.row_mut(r).assign(&f1.observed_frames().row(k));
    }
    let missing_rows: Vec<usize> = (0..n).filter(|&i| missing[i]).collect();
    if missing_rows.is_empty() {
        return Ok(completed);
    }
    let ym = f1.predict_mean(f1.latent().select(Axis(0), &missing_rows).view())?;
    for (k, &r) in missing_rows.iter().enumerate() {
        completed.row_mut(r).assign(&ym.row(k));
    }
    if boundary_correction {
        for gap in find_gaps(missing, f1.segment_starts())? {
            let (a, b) = (gap.start - 1, gap.end);
            let ends = f1.predict_mean(f1.latent().select(Axis(0), &[a, b]).view())?;
            let ra = &completed.row(a) - &ends.row(0);
            let rb = &completed.row(b) - &ends.row(1);
            let m = gap.len();
            for i in 0..m {
                let f = (i + 1) as f64 / (m + 1) as f64;
                let mut row = completed.row_mut(gap.start + i);
                row.scaled_add(1.0 - f, &ra);
                row.scaled_add(f, &rb);
            }
        }
    }
    Ok(completed)
}

impl Model {
    pub(crate) fn new(
        config: Idrppo,
        f1: GidrmModel,
        g: RbfNetwork,
        f2: Option<GidrmModel>,
        completed: Array2<f64>,
        report: Option<PipelineReport>,
    ) -> Self {
        Self { config, f1, g, f2, completed, report, partly_observed: false }
    }

    /// The observed entries of `type1`'s partly observed frames written back into the
    /// completed motion (f_1 is built on the complete frames, so its completion covers
    /// those frames whole).
    pub(crate) fn with_observed_entries(mut self, type1: &TrainingSet) -> Self {
        if let Some(mask) = type1.entry_mask() {
            let y = type1.y();
            for ((t, c), &missing) in mask.indexed_iter() {
                if !missing {
                    self.completed[[t, c]] = y[[t, c]];
                }
            }
            self.partly_observed =
                mask.rows().into_iter().any(|r| r.iter().any(|&m| m) && r.iter().any(|&m| !m));
        }
        self
    }

    /// The card's flow: a model from a GIDRM `f1` of the type I motion fitted on its own
    /// (with [`crate::Gidrm::fit`]) and a type II motion paired with f1's frames (N x
    /// D_II). Fits g by OFS on f1's observed frames and f_2 with f1's latent points fixed,
    /// as step 4 of `config` ([`Idrppo::back_mapping`], [`Idrppo::type2_mapping`],
    /// [`Idrppo::gidrm`]); steps 1-3 are f1's own fit.
    ///
    /// ```
    /// use idrppo::motion::generate::{walk_run_pair, GaitParams};
    /// use idrppo::{Gidrm, Idrppo, Iterations, Model, TrainingSet};
    ///
    /// # fn main() -> idrppo::Result<()> {
    /// let (walk, run) = walk_run_pair(&GaitParams::walk(), &GaitParams::run())?;
    /// let channels: Vec<usize> = (3..15).collect();
    /// let y_walk = walk.data().select(ndarray::Axis(1), &channels);
    /// let y_run = run.data().select(ndarray::Axis(1), &channels);
    ///
    /// let f1 = Gidrm::builder()
    ///     .iterations(Iterations::new(5, 5))
    ///     .build()?
    ///     .fit(&TrainingSet::new(y_walk.clone()))?;
    /// let config = Idrppo::builder().type2_mapping(Iterations::new(3, 5)).build()?;
    /// let model = Model::from_gidrm(f1, y_run.view(), &config)?;
    /// let running = model.transfer(y_walk.view())?;
    /// assert_eq!(running.dim(), y_run.dim());
    /// assert!(running.iter().all(|v| v.is_finite()));
    /// # Ok(())
    /// # }
    /// ```
    pub fn from_gidrm(
        f1: GidrmModel,
        type2: ArrayView2<'_, f64>,
        config: &Idrppo,
    ) -> Result<Model> {
        config.check()?;
        check_type2(type2, f1.latent().nrows(), f1.latent_dim())?;
        let g = config.back_mapping_step(&f1, &mut Silent)?;
        let f2 = config.type2_step(&f1, type2, &mut Silent)?;
        let completed = completion(&f1, config.placement.boundary_correction())?;
        Ok(Model::new(config.clone(), f1, g, Some(f2), completed, None))
    }

    /// f_2, or the error that says transfer needs a type II motion.
    fn f2_for_transfer(&self) -> Result<&GidrmModel> {
        self.f2.as_ref().ok_or(Error::NotAvailable(
            "transfer needs a type II motion: fit with Some(type2) to learn f_2",
        ))
    }

    fn check_type1(&self, poses: ArrayView2<'_, f64>) -> Result<()> {
        let d = self.f1.n_channels();
        if poses.ncols() != d {
            return Err(Error::Shape {
                what: "type I poses",
                expected: format!("M x {d} (the type I channels)"),
                got: format!("{}x{}", poses.nrows(), poses.ncols()),
            });
        }
        crate::error::check_input("type I poses", poses)
    }

    /// The completed type I motion: observed frames unchanged, missing frames f_1(X_1).
    pub fn predict(&self) -> ArrayView2<'_, f64> {
        self.completed.view()
    }

    /// Map new type I poses (M x D_I) to type II poses (M x D_II): f_2(g(y)).
    pub fn transfer(&self, type1_poses: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        let f2 = self.f2_for_transfer()?;
        self.check_type1(type1_poses)?;
        let x = self.g.predict(type1_poses)?;
        f2.predict_mean(x.view())
    }

    /// Map one type I pose to a type II pose.
    pub fn transfer_one(&self, pose: ArrayView1<'_, f64>) -> Result<Array1<f64>> {
        let y = self.transfer(pose.insert_axis(Axis(0)))?;
        Ok(y.row(0).to_owned())
    }

    /// Beyond the paper: map new type I poses (M x D_I) to type II poses (M x D_II)
    /// through latent points refined by the pose -> latent search of f_1,
    /// `f_2(x*)` with `x* = f_1.latent_search(y, start, iterations, cost)`
    /// ([`GidrmModel::latent_search`]), started from g(y), the nearest training frame, or
    /// the better of the two ([`SearchStart`]). [`Model::transfer`] (the paper's g) stays
    /// the default.
    pub fn transfer_searched(
        &self,
        type1_poses: ArrayView2<'_, f64>,
        iterations: usize,
        cost: LatentSearchCost,
        start: SearchStart,
    ) -> Result<Array2<f64>> {
        let f2 = self.f2_for_transfer()?;
        let x = self.back_map_searched(type1_poses, iterations, cost, start)?;
        f2.predict_mean(x.view())
    }

    /// Beyond the paper: map an ordered sequence of type I poses (M x D_I) to type II
    /// poses through the model's own training latent path. g maps a pose unlike the
    /// training ones off the learned path, where f_2 is poor; here g only reads the
    /// phase: the frames of X_1 that g(y_t) follows best ([`Model::aligned_frames`]),
    /// and row t is f_2's mean at X_1[a(t)]. With `cyclic` each training segment is
    /// taken as a whole cycle (its last frame followed by its first), as for the
    /// resampled gait cycles of a transfer.
    ///
    /// # Errors
    /// [`Error::NotAvailable`] without f_2; as [`Model::aligned_frames`].
    pub fn transfer_aligned(
        &self,
        type1_poses: ArrayView2<'_, f64>,
        cyclic: bool,
    ) -> Result<Array2<f64>> {
        let f2 = self.f2_for_transfer()?;
        let frames = self.aligned_frames(type1_poses, cyclic)?;
        f2.predict_mean(self.f1.latent().select(Axis(0), &frames).view())
    }

    /// The training frames (rows of X_1) that the ordered poses follow: z_t = g(y_t)
    /// aligned to X_1 by dynamic programming, minimising `sum_t ||z_t - X_1[a(t)]||^2`
    /// over a(t+1) - a(t) in {0, 1, 2} (the input up to twice as fast as the training
    /// motion, or stalling for one frame, never two running), free start and end,
    /// within one training segment (never across a boundary; with `cyclic` the index
    /// wraps from a segment's last frame to its first, and on a cyclic segment of one or
    /// two frames a step of its length, back to the same frame, counts as no stall): the
    /// segment of least cost, the first on a tie. Needs no type II motion.
    ///
    /// Cost: O(M n Q) time per training segment of n frames (M poses, Q the latent
    /// dimension; O(M N Q) over all N training frames); memory 2 M n bytes for the
    /// longest segment (one byte per state of the dynamic programme).
    ///
    /// # Errors
    /// [`Error::Shape`] for a width other than f_1's channels; [`Error::TooFewFrames`]
    /// for no pose, or without `cyclic` when every segment is too short for the input
    /// (fewer than M / 2 frames: it may stall only every other frame), naming the longest;
    /// [`Error::NonFinite`] for a non-finite pose (or latent point);
    /// [`Error::InvalidParameter`] for values above 1e150 in magnitude;
    /// [`Error::TooLarge`] when M n exceeds 1e8 for the longest segment (the input is
    /// refused before any table is allocated: align it in shorter pieces).
    pub fn aligned_frames(
        &self,
        type1_poses: ArrayView2<'_, f64>,
        cyclic: bool,
    ) -> Result<Vec<usize>> {
        let z = self.back_map(type1_poses)?;
        let path = self.f1.latent();
        Ok(super::align::align(z.view(), path, self.f1.segment_starts(), cyclic)?.frames)
    }

    /// Latent points of new type I poses through the back-mapping g.
    pub fn back_map(&self, type1_poses: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        self.check_type1(type1_poses)?;
        self.g.predict(type1_poses)
    }

    /// Latent points of new type I poses by the search of [`Model::transfer_searched`].
    /// Needs no type II motion.
    pub fn back_map_searched(
        &self,
        type1_poses: ArrayView2<'_, f64>,
        iterations: usize,
        cost: LatentSearchCost,
        start: SearchStart,
    ) -> Result<Array2<f64>> {
        self.check_type1(type1_poses)?;
        let x0 = match start {
            SearchStart::BackMapping => self.g.predict(type1_poses)?,
            SearchStart::NearestFrame => self.f1.nearest_training_latent(type1_poses, cost)?,
            SearchStart::Best => {
                let mut x0 = self.g.predict(type1_poses)?;
                let xn = self.f1.nearest_training_latent(type1_poses, cost)?;
                for (k, y) in type1_poses.rows().into_iter().enumerate() {
                    let eg = self.f1.latent_search_cost(x0.row(k), y, cost)?.0;
                    let en = self.f1.latent_search_cost(xn.row(k), y, cost)?.0;
                    if en < eg {
                        x0.row_mut(k).assign(&xn.row(k));
                    }
                }
                x0
            }
        };
        self.f1.latent_search(type1_poses, x0.view(), iterations, cost)
    }

    /// X_1: the latent points of every type I frame after the refit.
    pub fn latent(&self) -> ArrayView2<'_, f64> {
        self.f1.latent()
    }

    /// The missing-frame mask the model was fitted with.
    pub fn missing(&self) -> &[bool] {
        self.f1.missing()
    }

    /// f_1: the refitted GIDRM of the type I motion.
    pub fn f1(&self) -> &GidrmModel {
        &self.f1
    }

    /// f_2: the GIDRM mapping X_1 to the type II motion, if one was given.
    pub fn f2(&self) -> Option<&GidrmModel> {
        self.f2.as_ref()
    }

    /// g: the back-mapping from type I poses to latent points.
    pub fn back_mapping(&self) -> &RbfNetwork {
        &self.g
    }

    /// The parameters it was fitted with.
    pub fn config(&self) -> &Idrppo {
        &self.config
    }

    /// What each step did, with wall times; `None` for a model made by
    /// [`Model::from_gidrm`] or loaded from JSON (the fit record is not saved).
    pub fn report(&self) -> Option<&PipelineReport> {
        self.report.as_ref()
    }
}
