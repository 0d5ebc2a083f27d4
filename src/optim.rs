//! A small L-BFGS minimiser with a strong-Wolfe line search, written for the GIDRM fit.
//!
//! Why not only argmin's `LBFGS` (still available, see [`crate::gidrm::Optimizer`]; its adapter is at the end of
//! this module):
//! the GIDRM schedule alternates a closed-form W update with short inner runs, and
//! argmin's solver restarts its curvature memory every run and starts each run with a
//! unit steepest-descent step (on real data the gradient norm is in the thousands, so
//! that step overflows the hyperparameters). Here the memory survives the W update (the
//! objective changes only a little), the first step is scaled, and a trial point whose
//! objective cannot be evaluated (a failed factorisation, an overflow) shortens the step
//! instead of ending the fit. Buffers are allocated once per run, not per iteration.

use std::cell::{Cell, RefCell};

use argmin::core::{CostFunction, Executor, Gradient, State};
use argmin::solver::linesearch::{LineSearch, MoreThuenteLineSearch};
use argmin::solver::quasinewton::LBFGS;

use crate::error::{Error, Result};

/// L-BFGS settings.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LbfgsSettings {
    /// Number of correction pairs kept.
    pub memory: usize,
    /// Sufficient-decrease constant c1 of the Wolfe conditions.
    pub c1: f64,
    /// Curvature constant c2 of the Wolfe conditions.
    pub c2: f64,
    /// Most objective evaluations in one line search.
    pub max_line_evaluations: usize,
    /// Stop when the largest gradient entry falls below this.
    pub gradient_tolerance: f64,
}

impl Default for LbfgsSettings {
    fn default() -> Self {
        Self { memory: 10, c1: 1e-4, c2: 0.9, max_line_evaluations: 25, gradient_tolerance: 1e-9 }
    }
}

/// Why an inner run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// The iteration budget was used.
    MaxIterations,
    /// The gradient is below the tolerance.
    Converged,
    /// The line search found no acceptable step (the best point is kept).
    LineSearch,
}

/// L-BFGS state that survives between runs (the curvature memory).
#[derive(Debug, Clone)]
pub struct Lbfgs {
    settings: LbfgsSettings,
    s: Vec<Vec<f64>>,
    y: Vec<Vec<f64>>,
    rho: Vec<f64>,
    /// Index of the oldest pair in the ring buffers.
    head: usize,
    len: usize,
    alpha: Vec<f64>,
    /// Objective evaluations so far.
    pub evaluations: usize,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl Lbfgs {
    /// A new minimiser for `n` parameters.
    pub fn new(n: usize, settings: LbfgsSettings) -> Self {
        let m = settings.memory.max(1);
        Self {
            settings,
            s: vec![vec![0.0; n]; m],
            y: vec![vec![0.0; n]; m],
            rho: vec![0.0; m],
            head: 0,
            len: 0,
            alpha: vec![0.0; m],
            evaluations: 0,
        }
    }

    /// Forget the curvature memory.
    pub fn reset(&mut self) {
        self.len = 0;
        self.head = 0;
    }

    /// d = -H g by the two-loop recursion (H0 = gamma I from the newest pair, or a step
    /// of length at most 1 along -g when the memory is empty).
    fn direction(&mut self, g: &[f64], d: &mut [f64]) {
        let m = self.s.len();
        d.iter_mut().zip(g).for_each(|(di, gi)| *di = -gi);
        if self.len == 0 {
            let norm = dot(g, g).sqrt();
            let scale = 1.0 / norm.max(1.0);
            d.iter_mut().for_each(|v| *v *= scale);
            return;
        }
        for k in (0..self.len).rev() {
            let i = (self.head + k) % m;
            let a = self.rho[i] * dot(&self.s[i], d);
            self.alpha[i] = a;
            d.iter_mut().zip(&self.y[i]).for_each(|(di, yi)| *di -= a * yi);
        }
        let newest = (self.head + self.len - 1) % m;
        let gamma = dot(&self.s[newest], &self.y[newest]) / dot(&self.y[newest], &self.y[newest]);
        d.iter_mut().for_each(|v| *v *= gamma);
        for k in 0..self.len {
            let i = (self.head + k) % m;
            let b = self.rho[i] * dot(&self.y[i], d);
            let a = self.alpha[i];
            d.iter_mut().zip(&self.s[i]).for_each(|(di, si)| *di += (a - b) * si);
        }
    }

    fn push(&mut self, s: &[f64], y: &[f64]) {
        let sy = dot(s, y);
        if sy.is_nan() || sy <= 1e-12 * dot(s, s).sqrt() * dot(y, y).sqrt() {
            return; // not a descent-consistent pair: skip it, keep H positive definite
        }
        let m = self.s.len();
        let slot = if self.len < m {
            self.len += 1;
            (self.head + self.len - 1) % m
        } else {
            let slot = self.head;
            self.head = (self.head + 1) % m;
            slot
        };
        self.s[slot].copy_from_slice(s);
        self.y[slot].copy_from_slice(y);
        self.rho[slot] = 1.0 / sy;
    }

    /// Run at most `iterations` steps from `x` (overwritten with the result). `f` writes
    /// the gradient into its second argument and returns the objective; an `Err` at a trial
    /// point shortens the step, an `Err` at the start is returned. Returns the final
    /// objective, its gradient (in `g`), the iterations done and why the run stopped.
    pub fn minimize<F>(
        &mut self,
        x: &mut [f64],
        g: &mut [f64],
        iterations: usize,
        mut f: F,
    ) -> Result<(f64, usize, Stop)>
    where
        F: FnMut(&[f64], &mut [f64]) -> Result<f64>,
    {
        let n = x.len();
        if g.len() != n || self.s.first().is_some_and(|v| v.len() != n) {
            return Err(crate::error::Error::Shape {
                what: "L-BFGS parameters and gradient",
                expected: format!("{} entries", self.s.first().map_or(n, |v| v.len())),
                got: format!("{} parameters, {} gradient entries", n, g.len()),
            });
        }
        let mut fx = f(x, g)?;
        self.evaluations += 1;
        let mut d = vec![0.0; n];
        let mut trial = Point::new(n);
        let mut lo = Point::new(n);
        let mut s = vec![0.0; n];
        let mut yv = vec![0.0; n];
        let st = self.settings;
        for iter in 0..iterations {
            if g.iter().fold(0.0f64, |m, v| m.max(v.abs())) < st.gradient_tolerance {
                return Ok((fx, iter, Stop::Converged));
            }
            self.direction(g, &mut d);
            let mut dphi0 = dot(g, &d);
            if dphi0.is_nan() || dphi0 >= 0.0 {
                self.reset();
                self.direction(g, &mut d);
                dphi0 = dot(g, &d);
            }
            let found = line_search(
                x,
                fx,
                g,
                &d,
                dphi0,
                &st,
                &mut trial,
                &mut lo,
                &mut f,
                &mut self.evaluations,
            );
            let accepted = match found {
                Some(true) => &trial,
                Some(false) => &lo,
                None if self.len > 0 => {
                    // A stale curvature memory (e.g. after the W update) gave a poor
                    // direction: forget it and retry from steepest descent.
                    self.reset();
                    continue;
                }
                None => return Ok((fx, iter, Stop::LineSearch)),
            };
            for i in 0..n {
                s[i] = accepted.x[i] - x[i];
                yv[i] = accepted.g[i] - g[i];
            }
            x.copy_from_slice(&accepted.x);
            g.copy_from_slice(&accepted.g);
            fx = accepted.f;
            self.push(&s, &yv);
        }
        Ok((fx, iterations, Stop::MaxIterations))
    }
}

/// A trial point of the line search: step, parameters, objective, gradient, slope.
struct Point {
    step: f64,
    x: Vec<f64>,
    f: f64,
    g: Vec<f64>,
    slope: f64,
}

impl Point {
    fn new(n: usize) -> Self {
        Self { step: 0.0, x: vec![0.0; n], f: f64::INFINITY, g: vec![0.0; n], slope: 0.0 }
    }

    fn copy_from(&mut self, other: &Point) {
        self.step = other.step;
        self.x.copy_from_slice(&other.x);
        self.f = other.f;
        self.g.copy_from_slice(&other.g);
        self.slope = other.slope;
    }
}

/// Evaluate at `x0 + step d` into `p`; false if the objective could not be evaluated.
fn probe<F>(x0: &[f64], d: &[f64], step: f64, p: &mut Point, f: &mut F, evals: &mut usize) -> bool
where
    F: FnMut(&[f64], &mut [f64]) -> Result<f64>,
{
    for i in 0..x0.len() {
        p.x[i] = x0[i] + step * d[i];
    }
    p.step = step;
    *evals += 1;
    match f(&p.x, &mut p.g) {
        Ok(v) if v.is_finite() => {
            p.f = v;
            p.slope = dot(&p.g, d);
            true
        }
        _ => {
            p.f = f64::INFINITY;
            false
        }
    }
}

/// Strong-Wolfe line search (Nocedal & Wright, algorithms 3.5 and 3.6): bracket, then zoom
/// by safeguarded quadratic interpolation. A point that cannot be evaluated counts as
/// "too high". Returns `Some(true)` when `trial` holds the accepted point, `Some(false)`
/// when `lo` does (a sufficient-decrease point, the curvature condition unmet), `None`
/// when no step decreased the objective.
#[allow(clippy::too_many_arguments)]
fn line_search<F>(
    x0: &[f64],
    f0: f64,
    _g0: &[f64],
    d: &[f64],
    dphi0: f64,
    st: &LbfgsSettings,
    trial: &mut Point,
    lo: &mut Point,
    f: &mut F,
    evals: &mut usize,
) -> Option<bool>
where
    F: FnMut(&[f64], &mut [f64]) -> Result<f64>,
{
    let armijo = |p: &Point| p.f <= f0 + st.c1 * p.step * dphi0;
    let wolfe = |p: &Point| p.slope.abs() <= -st.c2 * dphi0;
    lo.step = 0.0;
    lo.f = f0;
    lo.slope = dphi0;
    let mut have_lo = false;
    let mut hi_step: Option<(f64, f64)> = None;
    let mut step = 1.0;
    let mut used = 0;
    // bracketing phase
    while used < st.max_line_evaluations {
        used += 1;
        let ok = probe(x0, d, step, trial, f, evals);
        if !ok || !armijo(trial) || (have_lo && trial.f >= lo.f) {
            hi_step = Some((step, trial.f));
            break;
        }
        if wolfe(trial) {
            return Some(true);
        }
        if trial.slope >= 0.0 {
            hi_step = Some((lo.step, lo.f));
            lo.copy_from(trial);
            have_lo = true;
            break;
        }
        lo.copy_from(trial);
        have_lo = true;
        step *= 4.0;
    }
    // zoom phase
    // Out of evaluations while still extrapolating: keep the last point that passed Armijo.
    let Some((mut hi, mut f_hi)) = hi_step else { return have_lo.then_some(false) };
    while used < st.max_line_evaluations {
        used += 1;
        let width = hi - lo.step;
        if width.abs() < 1e-14 * (1.0 + lo.step.abs()) {
            break;
        }
        let t = zoom_trial(lo, hi, f_hi);
        let ok = probe(x0, d, t, trial, f, evals);
        if !ok || !armijo(trial) || trial.f >= lo.f {
            hi = t;
            f_hi = trial.f;
        } else {
            if wolfe(trial) {
                return Some(true);
            }
            if trial.slope * (hi - lo.step) >= 0.0 {
                hi = lo.step;
                f_hi = lo.f;
            }
            lo.copy_from(trial);
            have_lo = true;
        }
    }
    have_lo.then_some(false)
}

/// The next trial step of the zoom phase between `lo` and `hi`: the minimiser of the
/// quadratic through f(lo), f'(lo) and f(hi), kept within the middle 80% of the
/// interval (bisection otherwise; a fifth of the way when f(hi) is not finite).
fn zoom_trial(lo: &Point, hi: f64, f_hi: f64) -> f64 {
    let width = hi - lo.step;
    let t = if f_hi.is_finite() {
        let denom = 2.0 * (f_hi - lo.f - lo.slope * width);
        if denom > 0.0 {
            lo.step - lo.slope * width * width / denom
        } else {
            lo.step + 0.5 * width
        }
    } else {
        lo.step + 0.2 * width
    };
    let (a, b) = (lo.step + 0.1 * width, lo.step + 0.9 * width);
    let (l, u) = if a < b { (a, b) } else { (b, a) };
    if t >= l && t <= u {
        t
    } else {
        lo.step + 0.5 * width
    }
}

// ---- argmin adapter: the GIDRM objective as an argmin problem ----

/// A remembered evaluation: (objective, parameters, gradient).
type Evaluated = (f64, Vec<f64>, Vec<f64>);

/// The argmin problem: one objective, cost and gradient computed together and cached,
/// the best point seen kept (a failed line search then falls back to it).
struct Problem<'a> {
    objective: &'a crate::likelihood::Objective,
    last: RefCell<Option<Evaluated>>,
    best: RefCell<Option<Evaluated>>,
    failure: RefCell<Option<Error>>,
    evaluations: Cell<usize>,
}

impl<'a> Problem<'a> {
    fn new(objective: &'a crate::likelihood::Objective) -> Self {
        Self {
            objective,
            last: RefCell::new(None),
            best: RefCell::new(None),
            failure: RefCell::new(None),
            evaluations: Cell::new(0),
        }
    }

    fn eval(&self, p: &[f64]) -> std::result::Result<(f64, Vec<f64>), argmin::core::Error> {
        if let Some((v, lp, g)) = self.last.borrow().as_ref() {
            if lp.as_slice() == p {
                return Ok((*v, g.clone()));
            }
        }
        let mut grad = vec![0.0; p.len()];
        let value = match self.objective.evaluate(p, Some(&mut grad)) {
            Ok(v) => v,
            Err(e) => {
                let msg = e.to_string();
                *self.failure.borrow_mut() = Some(e);
                return Err(argmin::core::Error::msg(msg));
            }
        };
        self.evaluations.set(self.evaluations.get() + 1);
        let better = self.best.borrow().as_ref().is_none_or(|(b, _, _)| value < *b);
        if better {
            *self.best.borrow_mut() = Some((value, p.to_vec(), grad.clone()));
        }
        *self.last.borrow_mut() = Some((value, p.to_vec(), grad.clone()));
        Ok((value, grad))
    }
}

/// argmin owns its problem; this borrows ours so its state survives the run.
struct Borrowed<'p, 'a>(&'p Problem<'a>);

impl CostFunction for Borrowed<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Self::Param) -> std::result::Result<f64, argmin::core::Error> {
        self.0.eval(p).map(|(v, _)| v)
    }
}

impl Gradient for Borrowed<'_, '_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, p: &Self::Param) -> std::result::Result<Vec<f64>, argmin::core::Error> {
        self.0.eval(p).map(|(_, g)| g)
    }
}

/// What one argmin run did.
pub(crate) struct ArgminRun {
    /// The best parameters found.
    pub(crate) theta: Vec<f64>,
    /// Their objective.
    pub(crate) value: f64,
    /// Iterations run.
    pub(crate) iterations: usize,
    /// Whether a line-search failure ended the run.
    pub(crate) line_search_stop: bool,
    /// Objective evaluations.
    pub(crate) evaluations: usize,
}

/// One run of argmin's L-BFGS (Moré-Thuente line search, first step scaled to move the
/// parameters by at most 1) on a GIDRM objective from `theta`. Errors are those of the
/// objective at the start, or [`Error::Optimizer`] / [`Error::NonFiniteResult`].
pub(crate) fn argmin_lbfgs(
    objective: &crate::likelihood::Objective,
    theta: Vec<f64>,
    memory: usize,
    iterations: usize,
) -> Result<ArgminRun> {
    let optimizer =
        |e: &dyn std::fmt::Display| Error::Optimizer { outer: 0, message: e.to_string() };
    let problem = Problem::new(objective);
    // Evaluate the start first: a failure here is a genuine error of the model.
    let (_, g0) = problem
        .eval(&theta)
        .map_err(|e| problem.failure.borrow_mut().take().unwrap_or_else(|| optimizer(&e)))?;
    let g0_norm = g0.iter().map(|g| g * g).sum::<f64>().sqrt();
    let mut linesearch =
        MoreThuenteLineSearch::new().with_bounds(1e-20, 1e20).map_err(|e| optimizer(&e))?;
    LineSearch::initial_step_length(&mut linesearch, (1.0 / g0_norm).min(1.0))
        .map_err(|e| optimizer(&e))?;
    let solver = LBFGS::new(linesearch, memory)
        .with_tolerance_grad(1e-12)
        .and_then(|s| s.with_tolerance_cost(1e-15))
        .map_err(|e| optimizer(&e))?;
    let result = Executor::new(Borrowed(&problem), solver)
        .configure(|state| state.param(theta).max_iters(iterations as u64))
        .run();
    let (iters, stopped) = match &result {
        Ok(r) => (r.state().get_iter() as usize, false),
        Err(_) => (iterations, true),
    };
    if let Some(e) = problem.failure.borrow_mut().take() {
        if matches!(e, Error::NonFiniteResult { .. } | Error::NonFinite { .. })
            && problem.best.borrow().is_none()
        {
            return Err(e);
        }
    }
    let (value, best, _) =
        problem.best.borrow_mut().take().ok_or_else(|| optimizer(&"no successful evaluation"))?;
    if !value.is_finite() || best.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFiniteResult { what: "argmin L-BFGS parameters".into() });
    }
    Ok(ArgminRun {
        theta: best,
        value,
        iterations: iters,
        line_search_stop: stopped,
        evaluations: problem.evaluations.get(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;

    /// Rosenbrock: the classic curved valley.
    fn rosen(x: &[f64], g: &mut [f64]) -> Result<f64> {
        let (a, b) = (x[0], x[1]);
        g[0] = -2.0 * (1.0 - a) - 400.0 * a * (b - a * a);
        g[1] = 200.0 * (b - a * a);
        Ok((1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2))
    }

    #[test]
    fn minimises_rosenbrock() {
        let mut opt = Lbfgs::new(2, LbfgsSettings::default());
        let mut x = vec![-1.2, 1.0];
        let mut g = vec![0.0; 2];
        let (f, _, _) = opt.minimize(&mut x, &mut g, 200, rosen).unwrap();
        assert!(f < 1e-12, "f = {f}");
        assert!((x[0] - 1.0).abs() < 1e-6 && (x[1] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn failed_trial_points_shorten_the_step() {
        // f = x^2 undefined for |x| > 2: a unit step from x = 1.9 with a huge gradient fails.
        let f = |x: &[f64], g: &mut [f64]| -> Result<f64> {
            if x[0].abs() > 2.0 {
                return Err(Error::NotAvailable("outside the domain"));
            }
            g[0] = 2.0 * x[0];
            Ok(x[0] * x[0])
        };
        let mut opt = Lbfgs::new(1, LbfgsSettings::default());
        let mut x = vec![1.9];
        let mut g = vec![0.0];
        let (fx, _, _) = opt.minimize(&mut x, &mut g, 50, f).unwrap();
        assert!(fx < 1e-12);
    }
}
