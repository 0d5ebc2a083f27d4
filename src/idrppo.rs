//! The IDRPPO procedure (paper section 2.3, `docs/model.md` section 5): fill the gaps of
//! a type I motion and map new type I poses to type II poses, `y_II = f_2(g(y_I))`.
//!
//! 1. Fit the GIDRM on Y_I, missing frames included as free latent points (S11 x S12).
//! 2. Projection position optimisation of each gap's latent points (S21), unless
//!    switched off (the paper's IDRNPPO ablation).
//! 3. Refit the GIDRM from step 1's parameters and step 2's latent points (S31 x S32):
//!    the mapping f_1. Missing frames are `f_1(X_1[missing])`. Fit the back-mapping
//!    g: Y_I -> X_1 by orthogonal forward selection on the observed frames.
//! 4. With a paired type II motion: fit f_2: X_1 -> Y_II with X_1 fixed (S41 x S42).
//! 5. [`Model::transfer`]: `y_II' = f_2(g(y_I'))`.
//!
//! Beyond the paper, [`GapPlacement::DynamicsBridge`] places the missing frames' latent
//! points on the learned dynamics instead of on the chord AB (see its docs and
//! `docs/results.md` for when it helps).

use std::time::Instant;

use ndarray::{s, Array1, Array2, ArrayView1, ArrayView2, Axis};

use crate::error::{Error, Result};
use crate::gidrm::{
    interpolate_missing_latent, whitened_pca, DynamicsWeight, FitReport, Gidrm, GidrmModel,
    LatentFreedom, ProjectionCost, Start, TrainingSet,
};
use crate::projection::{find_gaps, project_gaps, ProjectionParams, ProjectionReport};
use crate::rbf::{RbfNetwork, RbfParams, Width};

/// How the missing frames' latent points start before step 1 (the same for IDRPPO and
/// IDRNPPO, so the ablation compares like with like).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum MissingStart {
    /// Linear interpolation between the PCA latent points of the observed frames before
    /// and after the gap (what the earlier GPDM runs in `findings.md` used). Default.
    #[default]
    Interpolate,
    /// A copy of the latent point of the last observed frame before the gap.
    HoldPrevious,
}

/// Where the missing frames' latent points are placed between steps 1 and 3.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum GapPlacement {
    /// The paper: projection position optimisation on the chord AB (eqs. 13-16).
    #[default]
    Projection,
    /// The ablation IDRNPPO: leave them where step 1 put them.
    None,
    /// Beyond the paper: the learned dynamics' mean rollout from A, with a
    /// linear-in-time correction that lands it on B one step after the gap
    /// ([`dynamics_bridge`]). It keeps the gait's shape through long gaps, where the
    /// chord AB is short and the projection crowds the points.
    DynamicsBridge,
    /// Beyond the paper: step 1 is fitted on the observed frames only, each gap splitting
    /// its sequence into two segments, so no dynamics pair touches a missing frame and the
    /// learned dynamics cannot be bent (its noise precision driven up) by free missing
    /// points; the missing frames' latent points are then the [`dynamics_bridge`] of that
    /// model from A to B, and step 3 refits on every frame from there. Measured in
    /// `docs/results.md`: with free missing points in step 1 they already sit exactly on
    /// the fitted dynamics, so [`GapPlacement::DynamicsBridge`] changes nothing there.
    ObservedBridge,
}

/// Where [`Model::transfer_projected_with`] starts each pose's latent search.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum ProjectionStart {
    /// The paper's back-mapping g(y). The default.
    #[default]
    BackMapping,
    /// The latent point of the training frame nearest to the pose in the channel-weighted
    /// distance ([`GidrmModel::nearest_training_latent`]): a global start that does not
    /// inherit g's phase errors.
    NearestFrame,
    /// Whichever of the two has the lower projection cost, pose by pose.
    Best,
}

/// The IDRPPO configuration, with every knob of the method. Build with [`Idrppo::builder`].
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Idrppo {
    latent_dim: usize,
    dynamics_weight: DynamicsWeight,
    kappa: f64,
    step1: (usize, usize),
    projection_iterations: usize,
    step3: (usize, usize),
    step4: (usize, usize),
    epsilon1: f64,
    width: Width,
    max_centres: Option<usize>,
    offset: f64,
    refit_moves_missing: bool,
    placement: GapPlacement,
    missing_start: MissingStart,
    #[cfg_attr(feature = "serde", serde(default))]
    boundary_correction: bool,
    #[cfg_attr(feature = "serde", serde(default))]
    bridge_iterations: usize,
}

impl Default for Idrppo {
    /// Defaults (reasons in `docs/pipeline.md`): q = 3; balanced dynamics weight
    /// lambda = D/q (keeps the latent path smooth when D >> q, measured in
    /// `findings.md`); kappa = 1e3; S11 x S12 = 50 x 10; S21 = 100; S31 x S32 = 20 x 10;
    /// S41 x S42 = 20 x 10; epsilon1 = 1e-4; median-heuristic width; c = 0; the refit may
    /// move the missing frames' points; projection on; interpolated starts.
    fn default() -> Self {
        Self {
            latent_dim: 3,
            dynamics_weight: DynamicsWeight::Balanced,
            kappa: 1e3,
            step1: (50, 10),
            projection_iterations: 100,
            step3: (20, 10),
            step4: (20, 10),
            epsilon1: 1e-4,
            width: Width::MedianHeuristic,
            max_centres: None,
            offset: 0.0,
            refit_moves_missing: true,
            placement: GapPlacement::Projection,
            missing_start: MissingStart::Interpolate,
            boundary_correction: false,
            bridge_iterations: 0,
        }
    }
}

/// Builder for [`Idrppo`]; [`IdrppoBuilder::build`] checks every value.
#[derive(Debug, Clone, Default)]
pub struct IdrppoBuilder(Idrppo);

impl IdrppoBuilder {
    /// Latent dimension q.
    pub fn latent_dim(mut self, q: usize) -> Self {
        self.0.latent_dim = q;
        self
    }
    /// Dynamics weight lambda.
    pub fn dynamics_weight(mut self, w: DynamicsWeight) -> Self {
        self.0.dynamics_weight = w;
        self
    }
    /// kappa of the prior on w.
    pub fn kappa(mut self, kappa: f64) -> Self {
        self.0.kappa = kappa;
        self
    }
    /// Step 1 iterations S11 x S12.
    pub fn step1_iterations(mut self, outer: usize, inner: usize) -> Self {
        self.0.step1 = (outer, inner);
        self
    }
    /// Step 2 iterations S21.
    pub fn projection_iterations(mut self, s21: usize) -> Self {
        self.0.projection_iterations = s21;
        self
    }
    /// Step 3 iterations S31 x S32.
    pub fn step3_iterations(mut self, outer: usize, inner: usize) -> Self {
        self.0.step3 = (outer, inner);
        self
    }
    /// Step 4 iterations S41 x S42.
    pub fn step4_iterations(mut self, outer: usize, inner: usize) -> Self {
        self.0.step4 = (outer, inner);
        self
    }
    /// Mean-squared-error target epsilon1 of the back-mapping's centre selection.
    pub fn epsilon1(mut self, eps: f64) -> Self {
        self.0.epsilon1 = eps;
        self
    }
    /// Width b of the back-mapping's RBF.
    pub fn width(mut self, width: Width) -> Self {
        self.0.width = width;
        self
    }
    /// Most centres of the back-mapping (default: all observed frames).
    pub fn max_centres(mut self, n: usize) -> Self {
        self.0.max_centres = Some(n);
        self
    }
    /// Offset c of the projection from the chord AB (eq. 14).
    pub fn offset(mut self, c: f64) -> Self {
        self.0.offset = c;
        self
    }
    /// Whether step 3 may move the missing frames' latent points.
    pub fn refit_moves_missing(mut self, yes: bool) -> Self {
        self.0.refit_moves_missing = yes;
        self
    }
    /// Switch the projection step on (IDRPPO) or off (the IDRNPPO ablation).
    pub fn projection(mut self, on: bool) -> Self {
        self.0.placement = if on { GapPlacement::Projection } else { GapPlacement::None };
        self
    }
    /// Where missing frames' latent points go between steps 1 and 3.
    pub fn gap_placement(mut self, p: GapPlacement) -> Self {
        self.0.placement = p;
        self
    }
    /// How missing frames' latent points start before step 1.
    pub fn missing_start(mut self, m: MissingStart) -> Self {
        self.0.missing_start = m;
        self
    }
    /// Beyond the paper: add to each filled frame the residuals `y - f_1(x)` of the observed
    /// frames just before (A) and after (B) its gap, blended linearly in time, so the filled
    /// frames join the observed ones without the jump of f_1's reconstruction error at the
    /// gap's edges. Off by default (the paper has no such step); measured in
    /// `docs/results.md`.
    pub fn boundary_correction(mut self, yes: bool) -> Self {
        self.0.boundary_correction = yes;
        self
    }
    /// L-BFGS iterations of [`optimise_bridge`] after the dynamics bridges
    /// ([`GapPlacement::DynamicsBridge`], [`GapPlacement::ObservedBridge`]); 0 (default)
    /// keeps the rollout with its linear end correction.
    pub fn bridge_iterations(mut self, iterations: usize) -> Self {
        self.0.bridge_iterations = iterations;
        self
    }
    /// Check the configuration.
    pub fn build(self) -> Result<Idrppo> {
        let c = self.0;
        // Every GIDRM setting is checked by building the three fits' configurations.
        for (outer, inner) in [c.step1, c.step3, c.step4] {
            c.gidrm(outer, inner, LatentFreedom::Free)?;
        }
        if c.projection_iterations == 0 {
            return Err(Error::InvalidParameter {
                name: "projection_iterations",
                value: "0".into(),
                reason: "S21 must be at least 1",
            });
        }
        if !(c.offset.is_finite() && c.offset >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "offset",
                value: c.offset.to_string(),
                reason: "c must be finite and >= 0",
            });
        }
        if !(c.epsilon1.is_finite() && c.epsilon1 >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "epsilon1",
                value: c.epsilon1.to_string(),
                reason: "must be finite and >= 0",
            });
        }
        if let Width::Fixed(b) = c.width {
            if !(b.is_finite() && b > 0.0) {
                return Err(Error::InvalidParameter {
                    name: "width",
                    value: b.to_string(),
                    reason: "b must be finite and positive",
                });
            }
        }
        if c.max_centres == Some(0) {
            return Err(Error::InvalidParameter {
                name: "max_centres",
                value: "0".into(),
                reason: "must be at least 1",
            });
        }
        Ok(c)
    }
}

/// Time and outcome of one GIDRM fit inside the pipeline.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct StepReport {
    /// The fit's own report (objectives, iterations, evaluations, jitter).
    pub fit: FitReport,
    /// Wall time of the step in seconds.
    pub seconds: f64,
}

/// What the placement step (2) did.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PlacementReport {
    /// The placement used.
    pub placement: GapPlacement,
    /// Per-gap projection objectives before and after (projection only).
    pub projection: Option<ProjectionReport>,
    /// Wall time in seconds.
    pub seconds: f64,
}

/// What the back-mapping fit did.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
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
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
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

/// A fitted IDRPPO model: the completed type I motion, f_1, g, and f_2 when a type II
/// motion was given.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Model {
    config: Idrppo,
    f1: GidrmModel,
    g: RbfNetwork,
    f2: Option<GidrmModel>,
    completed: Array2<f64>,
    missing: Vec<bool>,
    report: PipelineReport,
}

impl Idrppo {
    /// A builder with the defaults of [`Idrppo::default`]: the paper's method.
    pub fn builder() -> IdrppoBuilder {
        IdrppoBuilder::default()
    }

    /// A builder for the crate's improved gap filling: [`GapPlacement::ObservedBridge`]
    /// (dynamics learned from the observed frames), the bridge optimised under that
    /// dynamics with both ends held (50 iterations), and the boundary correction. On real
    /// CMU walks it beats the paper's IDRPPO and its IDRNPPO ablation at every gap length,
    /// and linear and spline interpolation from 10 frames (1/3 s) up (`docs/results.md`);
    /// for shorter gaps the spline is better. Everything else as [`Idrppo::builder`].
    pub fn improved() -> IdrppoBuilder {
        IdrppoBuilder::default()
            .gap_placement(GapPlacement::ObservedBridge)
            .bridge_iterations(50)
            .boundary_correction(true)
    }

    fn gidrm(&self, outer: usize, inner: usize, freedom: LatentFreedom) -> Result<Gidrm> {
        Gidrm::builder()
            .latent_dim(self.latent_dim)
            .dynamics_weight(self.dynamics_weight)
            .kappa(self.kappa)
            .iterations(outer, inner)
            .latent_freedom(freedom)
            .build()
    }

    /// The placement of missing frames' latent points used between steps 1 and 3.
    pub fn placement(&self) -> GapPlacement {
        self.placement
    }

    /// Starting latent points for every frame (whitened PCA of the observed rows, missing
    /// frames by [`MissingStart`]).
    fn start_latent(&self, data: &TrainingSet) -> Result<Array2<f64>> {
        let observed = data.observed();
        let yo = data.y().select(Axis(0), &observed);
        let mean = yo.mean_axis(Axis(0)).expect("observed rows were validated");
        let xo = whitened_pca((&yo - &mean).view(), self.latent_dim)?;
        let mut x = interpolate_missing_latent(xo.view(), data.missing(), data.segment_starts())?;
        if self.missing_start == MissingStart::HoldPrevious {
            for gap in find_gaps(data.missing(), data.segment_starts())? {
                let a = x.row(gap.start - 1).to_owned();
                for i in gap.start..gap.end {
                    x.row_mut(i).assign(&a);
                }
            }
        }
        Ok(x)
    }

    /// Run steps 1-4 on a type I motion (with its missing-frame mask and segments) and,
    /// optionally, a type II motion paired with it frame by frame.
    pub fn fit(&self, type1: &TrainingSet, type2: Option<ArrayView2<'_, f64>>) -> Result<Model> {
        let clock = Instant::now();
        type1.validate(self.latent_dim)?;
        let n = type1.y().nrows();
        if let Some(y2) = type2 {
            if y2.nrows() != n {
                return Err(Error::Shape {
                    what: "type II motion",
                    expected: format!(
                        "{n} frames (paired frame by frame with the type I motion's {n})"
                    ),
                    got: format!("{} frames x {} channels", y2.nrows(), y2.ncols()),
                });
            }
            crate::error::check_finite("type II motion", y2)?;
        }
        let missing = type1.missing().to_vec();
        let segments = type1.segment_starts().to_vec();
        // Reject gaps at a sequence's edge before any work (both variants alike).
        let gaps = find_gaps(&missing, &segments)?;

        // Step 1.
        let t = Instant::now();
        let x_start = self.start_latent(type1)?;
        let (o1, i1) = self.step1;
        let observed_only = self.placement == GapPlacement::ObservedBridge && !gaps.is_empty();
        let (m1, mut x1) = if observed_only {
            // The observed frames alone, one segment per run of consecutive observed frames
            // (a gap or a segment start cuts the time line). A run of a single frame has no
            // dynamics pair: it is left out of step 1 and keeps its PCA start until step 3.
            let all_observed = type1.observed();
            let mut runs: Vec<Vec<usize>> = Vec::new();
            for (k, &r) in all_observed.iter().enumerate() {
                let cut = k == 0 || r != all_observed[k - 1] + 1 || segments.contains(&r);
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
            let data_o =
                TrainingSet::new(type1.y().select(Axis(0), &observed)).with_segments(starts);
            let m1 = self.gidrm(o1, i1, LatentFreedom::Free)?.fit_with(
                &data_o,
                Start { latent: Some(x_start.select(Axis(0), &observed)), hyper: None },
                &mut |_| {},
            )?;
            let mut x1 = x_start;
            for (k, &r) in observed.iter().enumerate() {
                x1.row_mut(r).assign(&m1.latent().row(k));
            }
            (m1, x1)
        } else {
            let m1 = self.gidrm(o1, i1, LatentFreedom::Free)?.fit_with(
                type1,
                Start { latent: Some(x_start), hyper: None },
                &mut |_| {},
            )?;
            let x1 = m1.latent().to_owned();
            (m1, x1)
        };
        let step1 = StepReport { fit: m1.report().clone(), seconds: t.elapsed().as_secs_f64() };

        // Step 2.
        let t = Instant::now();
        let mut projection = None;
        if !gaps.is_empty() {
            match self.placement {
                GapPlacement::Projection => {
                    let params = ProjectionParams {
                        iterations: self.projection_iterations,
                        offset: self.offset,
                        ..Default::default()
                    };
                    let (x, rep) = project_gaps(x1.view(), &missing, &segments, &params)?;
                    x1 = x;
                    projection = Some(rep);
                }
                GapPlacement::None => {}
                GapPlacement::DynamicsBridge | GapPlacement::ObservedBridge => {
                    for gap in &gaps {
                        let a = x1.row(gap.start - 1).to_owned();
                        let b = x1.row(gap.end).to_owned();
                        let mut bridge = dynamics_bridge(&m1, a.view(), b.view(), gap.len())?;
                        if self.bridge_iterations > 0 {
                            let iters = self.bridge_iterations;
                            bridge =
                                optimise_bridge(&m1, a.view(), b.view(), bridge.view(), iters)?.0;
                        }
                        x1.slice_mut(s![gap.start..gap.end, ..]).assign(&bridge);
                    }
                }
            }
        }
        let placement = PlacementReport {
            placement: self.placement,
            projection,
            seconds: t.elapsed().as_secs_f64(),
        };

        // Step 3: refit (f_1), then the back-mapping g.
        let t = Instant::now();
        let freedom = if self.refit_moves_missing {
            LatentFreedom::Free
        } else {
            LatentFreedom::FixedRows(missing.clone())
        };
        let (o3, i3) = self.step3;
        let f1 = self.gidrm(o3, i3, freedom)?.fit_with(
            type1,
            Start { latent: Some(x1), hyper: Some(*m1.hyperparameters()) },
            &mut |_| {},
        )?;
        let step3 = StepReport { fit: f1.report().clone(), seconds: t.elapsed().as_secs_f64() };
        let mut completed = type1.y().to_owned();
        let missing_rows: Vec<usize> = (0..n).filter(|&i| missing[i]).collect();
        if !missing_rows.is_empty() {
            let xm = f1.latent().select(Axis(0), &missing_rows);
            let ym = f1.predict_mean(xm.view())?;
            for (k, &r) in missing_rows.iter().enumerate() {
                completed.row_mut(r).assign(&ym.row(k));
            }
            if self.boundary_correction {
                for gap in &gaps {
                    let (a, b) = (gap.start - 1, gap.end);
                    let ends = f1.predict_mean(f1.latent().select(Axis(0), &[a, b]).view())?;
                    let ra = &type1.y().row(a) - &ends.row(0);
                    let rb = &type1.y().row(b) - &ends.row(1);
                    let m = gap.len();
                    for i in 0..m {
                        let f = (i + 1) as f64 / (m + 1) as f64;
                        let mut row = completed.row_mut(gap.start + i);
                        row.scaled_add(1.0 - f, &ra);
                        row.scaled_add(f, &rb);
                    }
                }
            }
        }
        let t = Instant::now();
        let observed = type1.observed();
        let y_obs = type1.y().select(Axis(0), &observed);
        let x_obs = f1.latent().select(Axis(0), &observed);
        let mut rbf = RbfParams::new().epsilon(self.epsilon1).width(self.width);
        if let Some(k) = self.max_centres {
            rbf = rbf.max_centres(k);
        }
        let g = rbf.fit(y_obs.view(), x_obs.view())?;
        let back_mapping = BackMappingReport {
            centres: g.n_centres(),
            training_mse: g.training_mse(),
            width: g.width(),
            seconds: t.elapsed().as_secs_f64(),
        };

        // Step 4: f_2 with X_1 fixed.
        let (f2, step4) = match type2 {
            Some(y2) => {
                let t = Instant::now();
                let (o4, i4) = self.step4;
                let data2 = TrainingSet::new(y2.to_owned()).with_segments(segments.clone());
                let f2 = self.gidrm(o4, i4, LatentFreedom::Fixed)?.fit_with(
                    &data2,
                    Start {
                        latent: Some(f1.latent().to_owned()),
                        hyper: Some(*f1.hyperparameters()),
                    },
                    &mut |_| {},
                )?;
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
        Ok(Model { config: self.clone(), f1, g, f2, completed, missing, report })
    }
}

/// Latent points for an M-frame gap between A and B that follow the learned dynamics:
/// the mean rollout from A, plus a linear-in-time correction that moves its end, one step
/// past the gap, onto B. With a good dynamics model the correction is small and the
/// points keep the shape (and speed) of the gait; the chord AB plays no role.
pub fn dynamics_bridge(
    model: &GidrmModel,
    a: ArrayView1<'_, f64>,
    b: ArrayView1<'_, f64>,
    m: usize,
) -> Result<Array2<f64>> {
    let roll = model.rollout(a, m + 1)?; // x_1 .. x_{M+1}; x_{M+1} should land on B
    let miss = &b - &roll.row(m);
    let mut out = roll.slice(s![..m, ..]).to_owned();
    for i in 0..m {
        let f = (i + 1) as f64 / (m + 1) as f64;
        out.row_mut(i).scaled_add(f, &miss);
    }
    Ok(out)
}

/// Refine a gap's latent points (M x q, e.g. from [`dynamics_bridge`]) so the whole path
/// A, x_1 .. x_M, B follows the learned dynamics with both ends held: minimise
/// `E = 1/2 sum_t |x_{t+1} - mean(x_t)|^2` over the M free points by L-BFGS with the
/// dynamics mean's analytic Jacobian. The forward rollout's linear end correction
/// spreads a phase error evenly; this spreads it where the dynamics allow. Returns the
/// points and the energy before and after.
pub fn optimise_bridge(
    model: &GidrmModel,
    a: ArrayView1<'_, f64>,
    b: ArrayView1<'_, f64>,
    start: ArrayView2<'_, f64>,
    iterations: usize,
) -> Result<(Array2<f64>, f64, f64)> {
    let (m, q) = start.dim();
    if q != model.latent_dim() || a.len() != q || b.len() != q {
        return Err(Error::Shape {
            what: "bridge ends and start",
            expected: format!("points of {} latent dimensions", model.latent_dim()),
            got: format!("A: {}, B: {}, start: {m}x{q}", a.len(), b.len()),
        });
    }
    let energy = |theta: &[f64], grad: &mut [f64]| -> Result<f64> {
        grad.iter_mut().for_each(|g| *g = 0.0);
        let point = |t: usize| -> ArrayView1<'_, f64> {
            if t == 0 {
                a.view()
            } else if t == m + 1 {
                b.view()
            } else {
                ArrayView1::from(&theta[(t - 1) * q..t * q])
            }
        };
        let mut e = 0.0;
        for t in 0..=m {
            let (mean, jac) = model.dynamics_mean_jacobian(point(t))?;
            let r = &point(t + 1) - &mean;
            e += 0.5 * r.dot(&r);
            if t < m {
                for c in 0..q {
                    grad[t * q + c] += r[c];
                }
            }
            if t >= 1 {
                let jt_r = jac.t().dot(&r);
                for c in 0..q {
                    grad[(t - 1) * q + c] -= jt_r[c];
                }
            }
        }
        Ok(e)
    };
    let mut theta: Vec<f64> = start.iter().copied().collect();
    let mut grad = vec![0.0; theta.len()];
    let before = energy(&theta, &mut grad)?;
    let mut lbfgs = crate::optim::Lbfgs::new(theta.len(), crate::optim::LbfgsSettings::default());
    let (after, _, _) = lbfgs.minimize(&mut theta, &mut grad, iterations, energy)?;
    let out = Array2::from_shape_vec((m, q), theta).map_err(|e| Error::Shape {
        what: "bridge points",
        expected: format!("{m}x{q}"),
        got: e.to_string(),
    })?;
    Ok((out, before, after))
}

impl Model {
    /// f_2, or the error that says transfer needs a type II motion.
    fn f2_for_transfer(&self) -> Result<&GidrmModel> {
        self.f2.as_ref().ok_or(Error::NotAvailable(
            "transfer needs a type II motion: fit with Some(type2) to learn f_2",
        ))
    }

    /// The completed type I motion: observed frames unchanged, missing frames f_1(X_1).
    pub fn predict(&self) -> ArrayView2<'_, f64> {
        self.completed.view()
    }

    /// Map new type I poses (M x D_I) to type II poses (M x D_II): f_2(g(y)).
    pub fn transfer(&self, type1_poses: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        let f2 = self.f2_for_transfer()?;
        let d = self.f1.n_channels();
        if type1_poses.ncols() != d {
            return Err(Error::Shape {
                what: "type I poses",
                expected: format!("M x {d} (the type I channels)"),
                got: format!("{}x{}", type1_poses.nrows(), type1_poses.ncols()),
            });
        }
        let x = self.g.predict(type1_poses)?;
        f2.predict_mean(x.view())
    }

    /// Beyond the paper: map new type I poses (M x D_I) to type II poses (M x D_II) with
    /// a refined back-mapping, `f_2(x*)`, where `x* = f_1.project(y, g(y), iterations)`
    /// ([`GidrmModel::project`]): starting from the paper's RBF back-mapping g, each latent
    /// point is moved by L-BFGS to minimise the channel-weighted error between `f_1(x)`
    /// and the given pose. Why: g is a separate regression fitted on the training frames
    /// only, so on new poses it smooths and loses phase precision; the projection instead
    /// asks which latent point the type I model itself would explain the pose with.
    /// [`Model::transfer`] (the paper's g) stays the default. Errors as
    /// [`Model::transfer`], plus those of [`GidrmModel::project`].
    ///
    /// Measured on CMU 35 walk -> jog (`docs/results.md` section 2.1): with several pairs
    /// stacked it beats g (31.3 vs 33.5 mm); one pair at a time it does not (44.2 vs 43.5),
    /// because W lets barely-moving channels decide the phase. There
    /// [`ProjectionCost::Unweighted`] via [`Model::transfer_projected_with`] is better
    /// (40.2 from g, 39.8 from the nearest frame), still not below a nearest-frame lookup.
    pub fn transfer_projected(
        &self,
        type1_poses: ArrayView2<'_, f64>,
        iterations: usize,
    ) -> Result<Array2<f64>> {
        self.transfer_projected_with(
            type1_poses,
            iterations,
            ProjectionCost::Weighted,
            ProjectionStart::BackMapping,
        )
    }

    /// [`Model::transfer_projected`] with a choice of [`ProjectionCost`] and
    /// [`ProjectionStart`].
    pub fn transfer_projected_with(
        &self,
        type1_poses: ArrayView2<'_, f64>,
        iterations: usize,
        cost: ProjectionCost,
        start: ProjectionStart,
    ) -> Result<Array2<f64>> {
        let f2 = self.f2_for_transfer()?;
        let x = self.back_map_projected_with(type1_poses, iterations, cost, start)?;
        f2.predict_mean(x.view())
    }

    /// Latent points of new type I poses: g, then projected onto f_1 (see
    /// [`Model::transfer_projected`]). Needs no type II motion.
    pub fn back_map_projected(
        &self,
        type1_poses: ArrayView2<'_, f64>,
        iterations: usize,
    ) -> Result<Array2<f64>> {
        self.back_map_projected_with(
            type1_poses,
            iterations,
            ProjectionCost::Weighted,
            ProjectionStart::BackMapping,
        )
    }

    /// [`Model::back_map_projected`] with a choice of [`ProjectionCost`] and
    /// [`ProjectionStart`].
    pub fn back_map_projected_with(
        &self,
        type1_poses: ArrayView2<'_, f64>,
        iterations: usize,
        cost: ProjectionCost,
        start: ProjectionStart,
    ) -> Result<Array2<f64>> {
        let d = self.f1.n_channels();
        if type1_poses.ncols() != d {
            return Err(Error::Shape {
                what: "type I poses",
                expected: format!("M x {d} (the type I channels)"),
                got: format!("{}x{}", type1_poses.nrows(), type1_poses.ncols()),
            });
        }
        let x0 = match start {
            ProjectionStart::BackMapping => self.g.predict(type1_poses)?,
            ProjectionStart::NearestFrame => self.f1.nearest_training_latent(type1_poses, cost)?,
            ProjectionStart::Best => {
                let mut x0 = self.g.predict(type1_poses)?;
                let xn = self.f1.nearest_training_latent(type1_poses, cost)?;
                for (k, y) in type1_poses.rows().into_iter().enumerate() {
                    let eg = self.f1.project_objective_with(x0.row(k), y, cost)?.0;
                    let en = self.f1.project_objective_with(xn.row(k), y, cost)?.0;
                    if en < eg {
                        x0.row_mut(k).assign(&xn.row(k));
                    }
                }
                x0
            }
        };
        self.f1.project_with(type1_poses, x0.view(), iterations, cost)
    }

    /// Map one type I pose to a type II pose.
    pub fn transfer_one(&self, pose: ArrayView1<'_, f64>) -> Result<Array1<f64>> {
        let y = self.transfer(pose.insert_axis(Axis(0)))?;
        Ok(y.row(0).to_owned())
    }

    /// Latent points of new type I poses through the back-mapping g.
    pub fn back_map(&self, type1_poses: ArrayView2<'_, f64>) -> Result<Array2<f64>> {
        self.g.predict(type1_poses)
    }

    /// X_1: the latent points of every type I frame after the refit.
    pub fn latent(&self) -> ArrayView2<'_, f64> {
        self.f1.latent()
    }

    /// The missing-frame mask the model was fitted with.
    pub fn missing(&self) -> &[bool] {
        &self.missing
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

    /// The configuration it was fitted with.
    pub fn config(&self) -> &Idrppo {
        &self.config
    }

    /// What each step did, with wall times.
    pub fn report(&self) -> &PipelineReport {
        &self.report
    }

    /// The model as JSON (exact: floats round-trip).
    #[cfg(feature = "serde")]
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string(self).map_err(|e| Error::Serde(e.to_string()))
    }

    /// A model from JSON written by [`Model::to_json`].
    #[cfg(feature = "serde")]
    pub fn from_json(json: &str) -> Result<Self> {
        serde_json::from_str(json).map_err(|e| Error::Serde(e.to_string()))
    }

    /// Save as JSON to `path`.
    #[cfg(feature = "serde")]
    pub fn save_json(&self, path: &std::path::Path) -> Result<()> {
        let json = self.to_json()?;
        std::fs::write(path, json).map_err(|source| Error::Io { path: path.to_path_buf(), source })
    }

    /// Load from a JSON file written by [`Model::save_json`].
    #[cfg(feature = "serde")]
    pub fn load_json(path: &std::path::Path) -> Result<Self> {
        let json = std::fs::read_to_string(path)
            .map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
        Self::from_json(&json)
    }
}
