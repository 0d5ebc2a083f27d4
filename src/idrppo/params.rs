//! The IDRPPO parameters: [`Idrppo`] (checked) built by [`IdrppoBuilder`], composed of
//! the GIDRM's parameters, the steps' iteration counts, the back-mapping's RBF and the
//! gap placement.

use crate::error::{Error, Result};
use crate::gidrm::{Approximation, DynamicsWeight, Gidrm, Iterations};
use crate::projection::{Projection, ProjectionBuilder};
use crate::rbf::{Rbf, RbfBuilder};

/// Where the missing frames' latent points are placed between steps 1 and 3.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum GapPlacement {
    /// The paper: projection position optimisation on the chord AB (eqs. 13-16,
    /// `docs/model.md` section 4), with its settings (S21, the offset c, ...).
    Projection(Projection),
    /// The ablation IDRNPPO: leave them where step 1 put them.
    None,
    /// Beyond the paper (`docs/model.md` section 6): step 1 is fitted on the observed
    /// frames only, each gap splitting its sequence into two segments, so no dynamics
    /// pair touches a missing frame; the missing frames' latent points are then the
    /// [`super::dynamics_bridge`] of that model from A to B, refined by `iterations`
    /// L-BFGS steps of [`super::optimise_bridge`] (0 keeps the rollout with its linear
    /// end correction), and step 3 refits on every frame from there. With
    /// `boundary_correction`, each filled frame gets the residuals `y - f_1(x)` of the
    /// observed frames just before and after its gap, blended linearly in time, so the
    /// filled frames join the observed ones without a jump.
    ObservedBridge {
        /// L-BFGS iterations of the bridge optimisation.
        iterations: usize,
        /// Whether the boundary correction is applied to the filled frames.
        boundary_correction: bool,
    },
}

impl Default for GapPlacement {
    /// The paper's projection with its default settings.
    fn default() -> Self {
        GapPlacement::Projection(Projection::default())
    }
}

impl GapPlacement {
    /// Whether the filled frames get the boundary correction.
    pub fn boundary_correction(&self) -> bool {
        matches!(self, GapPlacement::ObservedBridge { boundary_correction: true, .. })
    }
}

/// The checked IDRPPO parameters. Build with [`Idrppo::builder`] (the paper's method)
/// or [`Idrppo::improved`]; fit with [`Idrppo::fit`].
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Idrppo {
    pub(crate) gidrm: Gidrm,
    pub(crate) latent_learning: Iterations,
    pub(crate) refit: Iterations,
    pub(crate) type2_mapping: Iterations,
    pub(crate) back_mapping: Rbf,
    pub(crate) placement: GapPlacement,
    pub(crate) refit_moves_missing: bool,
    /// Rollout durations [`GapPlacement::ObservedBridge`] chooses among
    /// ([`super::bridge::landing_bridge`]); 1 = the single rollout.
    #[cfg_attr(feature = "serde", serde(default = "one"))]
    pub(crate) bridge_candidates: usize,
    /// Seeded starts of steps 1-3, the lowest step-3 objective kept
    /// ([`IdrppoBuilder::restarts`]); 1 = the single unperturbed start.
    #[cfg_attr(feature = "serde", serde(default = "one"))]
    pub(crate) restarts: usize,
    /// The index of the first start tried ([`IdrppoBuilder::first_restart`]); 0 = the
    /// unperturbed start.
    #[cfg_attr(feature = "serde", serde(default))]
    pub(crate) first_restart: usize,
}

/// Largest [`IdrppoBuilder::first_restart`] accepted (so `first + restarts` cannot
/// overflow, also for a loaded model).
const MAX_FIRST_RESTART: usize = 1_000_000;

/// The serde default of [`Idrppo::bridge_candidates`] and of the restarts (models saved
/// before they existed).
#[cfg(feature = "serde")]
fn one() -> usize {
    1
}

impl Default for Idrppo {
    /// The paper's method: q = 3, balanced dynamics weight lambda = D/q, kappa = 1e3;
    /// S11 x S12 = 50 x 10, S21 = 100, S31 x S32 = 20 x 10, S41 x S42 = 20 x 10;
    /// back-mapping epsilon1 = 1e-4 with the median-heuristic width; projection offset
    /// c = 0; the refit may move the missing frames' points.
    fn default() -> Self {
        Self {
            gidrm: Gidrm { dynamics_weight: DynamicsWeight::Balanced, ..Gidrm::default() },
            latent_learning: Iterations::new(50, 10),
            refit: Iterations::new(20, 10),
            type2_mapping: Iterations::new(20, 10),
            back_mapping: Rbf { epsilon: 1e-4, ..Rbf::default() },
            placement: GapPlacement::default(),
            refit_moves_missing: true,
            bridge_candidates: 1,
            restarts: 1,
            first_restart: 0,
        }
    }
}

/// Unchecked, consuming builder for [`Idrppo`]; [`IdrppoBuilder::build`] checks every value.
#[derive(Debug, Clone, Default)]
pub struct IdrppoBuilder {
    c: Idrppo,
}

impl IdrppoBuilder {
    /// The GIDRM parameters of the three fits: q, dynamics weight, kappa, tolerance,
    /// L-BFGS memory, optimizer, starting hyperparameters (default: [`Gidrm::default`]
    /// with [`DynamicsWeight::Balanced`]). Its iterations and latent freedom are set
    /// per step by this builder.
    pub fn gidrm(mut self, gidrm: Gidrm) -> Self {
        self.c.gidrm = gidrm;
        self
    }
    /// Step 1, the GIDRM of the type I motion: S11 x S12 (default 50 x 10).
    pub fn latent_learning(mut self, iterations: Iterations) -> Self {
        self.c.latent_learning = iterations;
        self
    }
    /// Step 3, the refit f_1: S31 x S32 (default 20 x 10).
    pub fn refit(mut self, iterations: Iterations) -> Self {
        self.c.refit = iterations;
        self
    }
    /// Step 4, f_2 with the latent points fixed: S41 x S42 (default 20 x 10).
    pub fn type2_mapping(mut self, iterations: Iterations) -> Self {
        self.c.type2_mapping = iterations;
        self
    }
    /// The back-mapping g's RBF settings (default epsilon1 = 1e-4, the rest as
    /// [`Rbf::default`]).
    pub fn back_mapping(mut self, rbf: Rbf) -> Self {
        self.c.back_mapping = rbf;
        self
    }
    /// Where the missing frames' latent points go between steps 1 and 3 (default the
    /// paper's [`GapPlacement::Projection`]).
    pub fn gap_placement(mut self, placement: GapPlacement) -> Self {
        self.c.placement = placement;
        self
    }
    /// Whether step 3 may move the missing frames' latent points (default true).
    pub fn refit_moves_missing(mut self, yes: bool) -> Self {
        self.c.refit_moves_missing = yes;
        self
    }
    /// Rollout durations the observed bridge chooses among by how near B each lands
    /// (default 1: the single rollout; more targets the long gaps whose rollout starts
    /// in the wrong phase, see [`super::bridge::landing_bridge`]). At most 64.
    pub fn bridge_candidates(mut self, n: usize) -> Self {
        self.c.bridge_candidates = n;
        self
    }
    /// Fit steps 1-3 from `n` starts and keep the fit with the lowest step-3 objective
    /// (default 1: the single start, the paper's). Start 0 is the usual one (whitened
    /// PCA); start k > 0 adds seeded Gaussian noise (seed k, sd
    /// [`Idrppo::RESTART_SPREAD`] of each latent dimension's spread) to it, so a fit
    /// that lands in a poor optimum gets other chances on the same data. Costs n times
    /// the fits. At most 16.
    pub fn restarts(mut self, n: usize) -> Self {
        self.c.restarts = n;
        self
    }
    /// The index of the first start [`IdrppoBuilder::restarts`] tries (default 0, the
    /// unperturbed start): `restarts(1).first_restart(k)` fits start k alone, so each
    /// start can be examined on its own.
    pub fn first_restart(mut self, k: usize) -> Self {
        self.c.first_restart = k;
        self
    }
    /// Check the parameters. Errors: [`Error::InvalidParameter`] naming the bad value.
    pub fn build(self) -> Result<Idrppo> {
        self.c.check()?;
        Ok(self.c)
    }
}

impl Idrppo {
    /// The [`IdrppoBuilder::bridge_candidates`] of the landing bridge that
    /// [`crate::fill::AutoFill`] and the protocol's `landing` method use with
    /// [`Idrppo::improved`].
    pub const LANDING_BRIDGES: usize = 9;

    /// The sd of a restart's start noise as a share of each latent dimension's sd
    /// ([`IdrppoBuilder::restarts`]).
    pub const RESTART_SPREAD: f64 = 0.3;

    /// A builder with the defaults of [`Idrppo::default`]: the paper's method.
    pub fn builder() -> IdrppoBuilder {
        IdrppoBuilder::default()
    }

    /// A builder for the crate's improved gap filling (`docs/model.md` section 6):
    /// [`GapPlacement::ObservedBridge`] with 50 bridge iterations and the boundary
    /// correction; everything else as [`Idrppo::builder`].
    pub fn improved() -> IdrppoBuilder {
        Self::builder().gap_placement(GapPlacement::ObservedBridge {
            iterations: 50,
            boundary_correction: true,
        })
    }

    /// These parameters with the three GIDRM fits dense or sparse (`approximation`),
    /// checked: e.g. `Idrppo::improved().build()?.with_approximation(Approximation::Sparse
    /// { inducing: 100 })` for long windows. In the pipeline a window with no more frames
    /// than M is fitted dense, and so is every fit that sees partly observed frames (the
    /// sparse objective takes whole-frame masks only; the observed bridge's first fit, on
    /// the complete frames alone, follows the choice); each fitted GIDRM's
    /// [`crate::GidrmModel::approximation`] records what was used.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `inducing` for `Sparse { inducing: 0 }`.
    pub fn with_approximation(&self, approximation: Approximation) -> Result<Idrppo> {
        let mut c = self.clone();
        c.gidrm.approximation = approximation;
        c.check()?;
        Ok(c)
    }

    /// These parameters with one sparse evaluation on `n` threads (1 or 2, checked;
    /// [`crate::gidrm::GidrmBuilder::term_threads`]): meant for one long sparse fit with a
    /// free physical core (measured not faster on a two-vCPU machine, `docs/performance.md`);
    /// results are bitwise those of one thread.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `term_threads` for other values.
    pub fn with_term_threads(&self, n: usize) -> Result<Idrppo> {
        let mut c = self.clone();
        c.gidrm.term_threads = n;
        c.check()?;
        Ok(c)
    }

    /// Every value in range (what [`IdrppoBuilder::build`] and a model load check).
    pub(crate) fn check(&self) -> Result<()> {
        self.gidrm.check()?;
        if !(1..=64).contains(&self.bridge_candidates) {
            return Err(Error::InvalidParameter {
                name: "bridge_candidates",
                value: self.bridge_candidates.to_string(),
                reason: "must be from 1 to 64",
            });
        }
        if !(1..=16).contains(&self.restarts) {
            return Err(Error::InvalidParameter {
                name: "restarts",
                value: self.restarts.to_string(),
                reason: "must be from 1 to 16",
            });
        }
        if self.first_restart > MAX_FIRST_RESTART {
            return Err(Error::InvalidParameter {
                name: "first_restart",
                value: self.first_restart.to_string(),
                reason: "must be at most 1000000 (a start's index seeds its perturbation)",
            });
        }
        self.latent_learning.check("latent_learning iterations (S11 x S12)")?;
        self.refit.check("refit iterations (S31 x S32)")?;
        self.type2_mapping.check("type2_mapping iterations (S41 x S42)")?;
        let r = &self.back_mapping;
        let mut rbf = RbfBuilder::default()
            .epsilon(r.epsilon)
            .width(r.width)
            .bias(r.bias)
            .dependence_tol(r.dependence_tol);
        if let Some(k) = r.max_centres {
            rbf = rbf.max_centres(k);
        }
        rbf.build()?;
        if let GapPlacement::Projection(p) = &self.placement {
            ProjectionBuilder::default()
                .iterations(p.iterations)
                .offset(p.offset)
                .tolerance(p.tolerance)
                .step(p.step)
                .build()?;
        }
        if matches!(self.gidrm.freedom, crate::gidrm::LatentFreedom::FixedRows(_)) {
            return Err(Error::InvalidParameter {
                name: "gidrm latent_freedom",
                value: "FixedRows".into(),
                reason: "IDRPPO sets the latent freedom per step; use refit_moves_missing",
            });
        }
        Ok(())
    }

    /// The GIDRM parameters of the three fits.
    pub fn gidrm(&self) -> &Gidrm {
        &self.gidrm
    }
    /// Step 1 iterations (S11 x S12).
    pub fn latent_learning(&self) -> Iterations {
        self.latent_learning
    }
    /// Step 3 iterations (S31 x S32).
    pub fn refit(&self) -> Iterations {
        self.refit
    }
    /// Step 4 iterations (S41 x S42).
    pub fn type2_mapping(&self) -> Iterations {
        self.type2_mapping
    }
    /// The back-mapping's RBF settings.
    pub fn back_mapping(&self) -> &Rbf {
        &self.back_mapping
    }
    /// The placement of missing frames' latent points used between steps 1 and 3.
    pub fn placement(&self) -> GapPlacement {
        self.placement
    }
    /// Whether step 3 may move the missing frames' latent points.
    pub fn refit_moves_missing(&self) -> bool {
        self.refit_moves_missing
    }
    /// Rollout durations the observed bridge chooses among.
    pub fn bridge_candidates(&self) -> usize {
        self.bridge_candidates
    }
    /// Starts of steps 1-3 the lowest objective is chosen among.
    pub fn restarts(&self) -> usize {
        self.restarts
    }
    /// The index of the first start tried.
    pub fn first_restart(&self) -> usize {
        self.first_restart
    }
}
