//! Beyond the paper (`docs/model.md` section 6): a gap's latent points placed on the
//! learned dynamics, from A (the last observed frame before the gap) to B (the first
//! after it).

use ndarray::{s, Array2, ArrayView1, ArrayView2};

use crate::error::{Error, Result};
use crate::gidrm::GidrmModel;
use crate::optim::{Lbfgs, LbfgsSettings};

fn check_ends(
    model: &GidrmModel,
    a: ArrayView1<'_, f64>,
    b: ArrayView1<'_, f64>,
    m: usize,
    q: usize,
) -> Result<()> {
    if q != model.latent_dim() || a.len() != q || b.len() != q {
        return Err(Error::Shape {
            what: "bridge ends and start",
            expected: format!("points of {} latent dimensions", model.latent_dim()),
            got: format!("A: {}, B: {}, start: {m}x{q}", a.len(), b.len()),
        });
    }
    crate::error::check_input("bridge end A", a.insert_axis(ndarray::Axis(0)))?;
    crate::error::check_input("bridge end B", b.insert_axis(ndarray::Axis(0)))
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
    check_ends(model, a, b, m, model.latent_dim())?;
    let roll = model.rollout(a, m + 1)?; // x_1 .. x_{M+1}; x_{M+1} should land on B
    let miss = &b - &roll.row(m);
    let mut out = roll.slice(s![..m, ..]).to_owned();
    for i in 0..m {
        let f = (i + 1) as f64 / (m + 1) as f64;
        out.row_mut(i).scaled_add(f, &miss);
    }
    Ok(out)
}

/// Latent points for an M-frame gap between A and B chosen among `candidates` rollouts
/// of the learned dynamics from A that differ in duration: each takes `d` steps (from
/// 3/4 to 5/4 of the gap's M + 1, evenly spaced, M + 1 among them when `candidates` is
/// odd) and is resampled in time to M + 1 points, so it walks the gait faster or slower;
/// the one whose end lands nearest B (ties: the duration nearest M + 1) gets the linear
/// end correction of [`dynamics_bridge`]. A rollout that starts in the wrong phase
/// misses B by a whole stride; one of another speed can land on it. One candidate is
/// [`dynamics_bridge`] itself. All durations share one rollout (prefixes of the
/// longest), so the cost is one rollout of 5/4 of the gap.
pub fn landing_bridge(
    model: &GidrmModel,
    a: ArrayView1<'_, f64>,
    b: ArrayView1<'_, f64>,
    m: usize,
    candidates: usize,
) -> Result<Array2<f64>> {
    check_ends(model, a, b, m, model.latent_dim())?;
    let span = m + 1;
    if candidates <= 1 || span < 4 {
        return dynamics_bridge(model, a, b, m);
    }
    let (lo, hi) = ((3 * span).div_ceil(4), (5 * span) / 4);
    let roll = model.rollout(a, hi)?; // x_1 .. x_hi
    let point = |tau: f64| -> ndarray::Array1<f64> {
        // tau in rollout steps from A (0 = A).
        let i = tau.floor() as usize;
        let f = tau - i as f64;
        let at = |k: usize| if k == 0 { a.to_owned() } else { roll.row(k - 1).to_owned() };
        if f <= 0.0 || i >= hi {
            at(i.min(hi))
        } else {
            at(i) * (1.0 - f) + at(i + 1) * f
        }
    };
    let n = candidates.min(hi - lo + 1).max(1);
    let durations: Vec<usize> = (0..n)
        .map(|k| if n == 1 { span } else { lo + (k * (hi - lo) + (n - 1) / 2) / (n - 1) })
        .collect();
    let miss = |d: usize| {
        let e = &b - &point(d as f64);
        e.dot(&e)
    };
    let best = durations.iter().copied().fold(span, |best, d| {
        let (md, mb) = (miss(d), miss(best));
        if md < mb || (md == mb && d.abs_diff(span) < best.abs_diff(span)) {
            d
        } else {
            best
        }
    });
    let path: Vec<ndarray::Array1<f64>> =
        (1..=span).map(|i| point(i as f64 * best as f64 / span as f64)).collect();
    let miss = &b - &path[m];
    let mut out = Array2::zeros((m, model.latent_dim()));
    for (i, p) in path.iter().take(m).enumerate() {
        let f = (i + 1) as f64 / span as f64;
        out.row_mut(i).assign(&(p + &(&miss * f)));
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
    check_ends(model, a, b, m, q)?;
    crate::error::check_input("bridge start", start)?;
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
    if iterations == 0 || theta.is_empty() {
        return Ok((start.to_owned(), before, before));
    }
    let mut lbfgs = Lbfgs::new(theta.len(), LbfgsSettings::default());
    let (after, _, _) = lbfgs.minimize(&mut theta, &mut grad, iterations, energy)?;
    let out = Array2::from_shape_vec((m, q), theta).map_err(|e| Error::Shape {
        what: "bridge points",
        expected: format!("{m}x{q}"),
        got: e.to_string(),
    })?;
    Ok((out, before, after))
}
