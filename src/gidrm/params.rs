//! The GIDRM's parameters: [`Gidrm`] (checked) built by [`GidrmBuilder`] (unchecked).

use crate::error::{Error, Result};
use crate::likelihood::Hyperparameters;

/// Weight lambda of the dynamics term.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum DynamicsWeight {
    /// lambda = 1: the plain GPDM (the paper, the reference values).
    Plain,
    /// lambda = D / q: the balanced GPDM, which keeps the latent trajectory smooth when D >> q.
    Balanced,
    /// Any positive value.
    Custom(f64),
}

impl DynamicsWeight {
    /// The value of lambda for `d` channels and latent dimension `q` (`q >= 1`).
    pub fn value(&self, d: usize, q: usize) -> f64 {
        match *self {
            DynamicsWeight::Plain => 1.0,
            DynamicsWeight::Balanced => d as f64 / q.max(1) as f64,
            DynamicsWeight::Custom(v) => v,
        }
    }
}

/// The minimiser of the inner runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Optimizer {
    /// This crate's L-BFGS ([`crate::optim::Lbfgs`]): curvature memory kept across the W
    /// updates, failed trial points shorten the step. The default.
    #[default]
    Lbfgs,
    /// argmin's `LBFGS` with a Moré-Thuente line search, restarted every outer iteration.
    ArgminLbfgs,
}

/// Which objective a fit minimises: the exact GP marginals (dense, O(N^3)) or their
/// variational DTC bound on M inducing points (sparse, O(N M^2 + N M D), for long takes;
/// `docs/model.md` section 2.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Approximation {
    /// The exact objective (the default, and the paper's).
    #[default]
    Dense,
    /// The variational DTC bound for f and for the dynamics with `inducing` points, started
    /// by k-means on the starting latent points and optimised with them
    /// ([`Gidrm::fit_with`] returns a [`crate::GidrmModel`] with them). 1 <= inducing <= N
    /// for [`Gidrm::fit`]; the IDRPPO pipeline fits a window with N <= M dense, and so
    /// windows with partly observed frames ([`crate::GidrmModel::approximation`] records
    /// what was fitted).
    Sparse {
        /// Number of inducing points M.
        inducing: usize,
    },
}

/// Which latent points the optimiser may move.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum LatentFreedom {
    /// Every latent point is optimised.
    Free,
    /// X is held fixed: only the hyperparameters and W are fitted (the paper's f_2).
    Fixed,
    /// Rows marked `true` are held fixed; the others move.
    FixedRows(Vec<bool>),
}

/// Outer x inner iteration counts of a fit: `outer` times { W in closed form; `inner`
/// L-BFGS steps } (the paper's S11 x S12, S31 x S32, S41 x S42).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Iterations {
    /// Outer iterations (closed-form W updates).
    pub outer: usize,
    /// L-BFGS steps per outer iteration.
    pub inner: usize,
}

impl Iterations {
    /// `outer` x `inner` iterations.
    pub fn new(outer: usize, inner: usize) -> Self {
        Self { outer, inner }
    }

    /// Both counts at least 1, else [`Error::InvalidParameter`] naming `name`.
    pub(crate) fn check(&self, name: &'static str) -> Result<()> {
        if self.outer == 0 || self.inner == 0 {
            return Err(Error::InvalidParameter {
                name,
                value: format!("{} x {}", self.outer, self.inner),
                reason: "outer and inner iteration counts must be at least 1",
            });
        }
        Ok(())
    }
}

/// The checked parameters of a GIDRM fit. Build with [`Gidrm::builder`]; fit with
/// [`Gidrm::fit`].
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Gidrm {
    pub(crate) latent_dim: usize,
    pub(crate) dynamics_weight: DynamicsWeight,
    pub(crate) kappa: f64,
    pub(crate) iterations: Iterations,
    pub(crate) tolerance: f64,
    pub(crate) lbfgs_memory: usize,
    pub(crate) hyper: Hyperparameters,
    pub(crate) freedom: LatentFreedom,
    pub(crate) optimizer: Optimizer,
    #[cfg_attr(feature = "serde", serde(default))]
    pub(crate) approximation: Approximation,
    #[cfg_attr(feature = "serde", serde(default = "one_term_thread"))]
    pub(crate) term_threads: usize,
}

/// The default of [`GidrmBuilder::term_threads`] (also for parameters saved before it).
fn one_term_thread() -> usize {
    1
}

impl Default for Gidrm {
    /// q = 3, lambda = 1, kappa = 1e3, 100 x 10 iterations, tolerance 1e-10, L-BFGS
    /// memory 10, the original code's hyperparameters, every latent point free.
    fn default() -> Self {
        Self {
            latent_dim: 3,
            dynamics_weight: DynamicsWeight::Plain,
            kappa: 1e3,
            iterations: Iterations::new(100, 10),
            tolerance: 1e-10,
            lbfgs_memory: 10,
            hyper: Hyperparameters::default(),
            freedom: LatentFreedom::Free,
            optimizer: Optimizer::Lbfgs,
            approximation: Approximation::Dense,
            term_threads: one_term_thread(),
        }
    }
}

/// Unchecked, consuming builder for [`Gidrm`]; [`GidrmBuilder::build`] checks every value.
#[derive(Debug, Clone, Default)]
pub struct GidrmBuilder {
    g: Gidrm,
}

impl GidrmBuilder {
    /// Latent dimension q (default 3).
    pub fn latent_dim(mut self, q: usize) -> Self {
        self.g.latent_dim = q;
        self
    }
    /// Dynamics weight lambda (default [`DynamicsWeight::Plain`]).
    pub fn dynamics_weight(mut self, w: DynamicsWeight) -> Self {
        self.g.dynamics_weight = w;
        self
    }
    /// Scale kappa of the half-normal prior on w (default 1e3, as the original code).
    pub fn kappa(mut self, kappa: f64) -> Self {
        self.g.kappa = kappa;
        self
    }
    /// Outer x inner iterations (default 100 x 10).
    pub fn iterations(mut self, iterations: Iterations) -> Self {
        self.g.iterations = iterations;
        self
    }
    /// Early stop when an outer iteration lowers the objective by less than
    /// `tolerance x (1 + |L|)` twice in a row (default 1e-10; 0 disables).
    pub fn tolerance(mut self, tolerance: f64) -> Self {
        self.g.tolerance = tolerance;
        self
    }
    /// L-BFGS memory (default 10).
    pub fn lbfgs_memory(mut self, m: usize) -> Self {
        self.g.lbfgs_memory = m;
        self
    }
    /// Initial hyperparameters (default beta = [1, e], alpha = [0.1, 1, 0.9, e]).
    pub fn hyperparameters(mut self, h: Hyperparameters) -> Self {
        self.g.hyper = h;
        self
    }
    /// Which latent points may move (default all).
    pub fn latent_freedom(mut self, f: LatentFreedom) -> Self {
        self.g.freedom = f;
        self
    }
    /// The inner minimiser (default [`Optimizer::Lbfgs`]).
    pub fn optimizer(mut self, o: Optimizer) -> Self {
        self.g.optimizer = o;
        self
    }
    /// Dense or sparse objective (default [`Approximation::Dense`]).
    pub fn approximation(mut self, a: Approximation) -> Self {
        self.g.approximation = a;
        self
    }
    /// Threads for one sparse evaluation: 1 (the default) or 2, the mapping f's term and
    /// the dynamics term computed concurrently, with bitwise the same value and gradient.
    /// Off by default because a second core usually serves another independent fit (a
    /// window or gap of a fill, `threads` there). Meant for one long sparse fit with a
    /// free physical core; measured not faster on a two-vCPU machine
    /// (`docs/performance.md`). Dense fits ignore it.
    pub fn term_threads(mut self, n: usize) -> Self {
        self.g.term_threads = n;
        self
    }
    /// Check the parameters: q >= 1, lambda and kappa finite and positive, iterations
    /// at least 1 x 1, tolerance finite and >= 0, memory >= 1, at least 1 inducing point
    /// for a sparse fit, `term_threads` 1 or 2, hyperparameters finite and positive.
    /// Errors: [`Error::InvalidParameter`] naming the first bad value.
    pub fn build(self) -> Result<Gidrm> {
        self.g.check()?;
        Ok(self.g)
    }
}

impl Gidrm {
    /// Every value in range (what [`GidrmBuilder::build`] checks).
    pub(crate) fn check(&self) -> Result<()> {
        let g = self;
        if g.latent_dim == 0 {
            return Err(Error::InvalidParameter {
                name: "latent_dim",
                value: "0".into(),
                reason: "q must be at least 1",
            });
        }
        if let DynamicsWeight::Custom(v) = g.dynamics_weight {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::InvalidParameter {
                    name: "dynamics_weight",
                    value: v.to_string(),
                    reason: "lambda must be finite and positive",
                });
            }
        }
        if !(g.kappa.is_finite() && g.kappa > 0.0) {
            return Err(Error::InvalidParameter {
                name: "kappa",
                value: g.kappa.to_string(),
                reason: "kappa must be finite and positive",
            });
        }
        g.iterations.check("iterations")?;
        if !(g.tolerance.is_finite() && g.tolerance >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "tolerance",
                value: g.tolerance.to_string(),
                reason: "must be finite and >= 0",
            });
        }
        if g.lbfgs_memory == 0 {
            return Err(Error::InvalidParameter {
                name: "lbfgs_memory",
                value: "0".into(),
                reason: "must be at least 1",
            });
        }
        if g.approximation == (Approximation::Sparse { inducing: 0 }) {
            return Err(Error::InvalidParameter {
                name: "approximation (Sparse { inducing })",
                value: "0".into(),
                reason: "a sparse fit needs at least 1 inducing point (and at most N)",
            });
        }
        if !(1..=2).contains(&g.term_threads) {
            return Err(Error::InvalidParameter {
                name: "term_threads",
                value: g.term_threads.to_string(),
                reason: "must be 1 (one thread) or 2 (f and the dynamics term concurrently)",
            });
        }
        g.hyper.validate()
    }

    /// A builder with the defaults of [`Gidrm::default`].
    pub fn builder() -> GidrmBuilder {
        GidrmBuilder::default()
    }
    /// Latent dimension q.
    pub fn latent_dim(&self) -> usize {
        self.latent_dim
    }
    /// Dynamics weight lambda.
    pub fn dynamics_weight(&self) -> DynamicsWeight {
        self.dynamics_weight
    }
    /// kappa of the prior on w.
    pub fn kappa(&self) -> f64 {
        self.kappa
    }
    /// Outer x inner iteration counts.
    pub fn iterations(&self) -> Iterations {
        self.iterations
    }
    /// Early-stop tolerance.
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }
    /// L-BFGS memory.
    pub fn lbfgs_memory(&self) -> usize {
        self.lbfgs_memory
    }
    /// Initial hyperparameters.
    pub fn hyperparameters(&self) -> &Hyperparameters {
        &self.hyper
    }
    /// Which latent points may move.
    pub fn latent_freedom(&self) -> &LatentFreedom {
        &self.freedom
    }
    /// The inner minimiser.
    pub fn optimizer(&self) -> Optimizer {
        self.optimizer
    }
    /// Dense or sparse objective.
    pub fn approximation(&self) -> Approximation {
        self.approximation
    }
    /// Threads for one sparse evaluation (1 or 2; [`GidrmBuilder::term_threads`]).
    pub fn term_threads(&self) -> usize {
        self.term_threads
    }
    /// These parameters with other (checked) iterations and latent freedom: one IDRPPO step.
    pub(crate) fn for_step(&self, iterations: Iterations, freedom: LatentFreedom) -> Gidrm {
        Gidrm { iterations, freedom, ..self.clone() }
    }
}
