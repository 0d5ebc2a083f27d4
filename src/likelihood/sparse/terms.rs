//! The two terms of the sparse objective, the mapping f (observation) and the dynamics,
//! each on its own buffers and reading only the shared [`Geometry`]: given the latent
//! and inducing points they are independent, so [`super::SparseObjective`] may run them
//! on two threads. Each leaves its gradient contributions in its own buffers;
//! [`apply_observation`] then [`apply_dynamics`] add them into dL/dX and dL/dZ, always in
//! that order, so the sums are bitwise the same on one thread or two.

use ndarray::{s, Array1, Array2, ArrayView2};

use super::bound::Adjoints;
use super::for_each_block;
use super::workspace::{DynamicsBuffers, Geometry, ObservationBuffers};
use crate::error::Result;
use crate::kernel::{DynamicsKernel, ObservationKernel};
use crate::likelihood::{first_points_prior, sum_of_squares, w_terms, Layout};

/// What the observation term reads besides the geometry: the scaled outputs Y W, their
/// squared norm, the scales w and the prior's kappa.
#[derive(Debug, Clone, Copy)]
pub(super) struct ObservationInputs<'a> {
    pub(super) yw: ArrayView2<'a, f64>,
    pub(super) yw_sq: f64,
    pub(super) w: &'a Array1<f64>,
    pub(super) kappa: f64,
}

/// The observation kernel's cross and inducing matrices into the bound's buffers.
pub(super) fn fill_observation_kernels(
    geo: &Geometry,
    ob: &mut ObservationBuffers,
    beta: ObservationKernel,
) -> Result<()> {
    beta.fill_cross(ob.xo.view(), geo.zt.view(), ob.bound.knm_mut(), &mut ob.e_o, &mut ob.s.sums)?;
    beta.fill_noise_free(&geo.r2_mm, &mut ob.s.rbf_mm);
    ob.bound.kmm.assign(&ob.s.rbf_mm);
    Ok(())
}

/// The observation term and, with `need_grad`, dL/d ln beta (priors included); its
/// dL/dX rows and dL/dZ stay in `ob` for [`apply_observation`].
pub(super) fn observation_term(
    geo: &Geometry,
    ob: &mut ObservationBuffers,
    beta: ObservationKernel,
    inputs: &ObservationInputs<'_>,
    need_grad: bool,
) -> Result<(f64, [f64; 2])> {
    let no = ob.xo.nrows() as f64;
    fill_observation_kernels(geo, ob, beta)?;
    let diag = beta.noise_free_diagonal_sum(ob.xo.view());
    let wanted = if need_grad { Adjoints::Kernel } else { Adjoints::None };
    let (bound, adjoints) =
        ob.bound.evaluate(inputs.yw, inputs.yw_sq, diag, beta.precision, wanted)?;
    let value =
        bound + beta.inv_width.ln() + beta.precision.ln() + w_terms(inputs.w, no, inputs.kappa);
    let Some(adjoints) = adjoints else { return Ok((value, [0.0; 2])) };
    let t = &mut ob.s;
    t.sums.reset();
    for_each_block(ob.xo.nrows(), |r0, b| {
        let rows = s![r0..r0 + b, ..];
        let mut g = t.g_block.slice_mut(s![..b, ..]);
        ob.bound.gradient_rows(inputs.yw, r0, g.view_mut())?;
        let (e, x, dx) = (ob.e_o.slice(rows), ob.xo.slice(rows), ob.dx_o.slice_mut(rows));
        beta.backprop_cross_rows(g.view(), e, x, geo.zt.view(), &mut t.sums, dx)
    })?;
    let [g_cross, _] = beta.finish_cross(&t.sums, geo.z.view(), &mut t.dz_cross);
    let [g_inducing, _] = beta.backprop(
        &ob.bound.g_mm,
        &t.rbf_mm,
        &geo.r2_mm,
        geo.z.view(),
        Some(&mut t.dz_inducing),
    );
    Ok((value, [g_cross + g_inducing + 1.0, adjoints.ln_precision + 1.0]))
}

/// Add the observation term's dL/dZ (through K_nm, then K_mm) and dL/dX rows.
pub(super) fn apply_observation(
    ob: &ObservationBuffers,
    observed: &[usize],
    gradx: &mut Array2<f64>,
    gradz: &mut Array2<f64>,
) {
    *gradz += &ob.s.dz_cross;
    *gradz += &ob.s.dz_inducing;
    for (i, &r) in observed.iter().enumerate() {
        let mut row = gradx.row_mut(r);
        row += &ob.dx_o.row(i);
    }
}

/// The dynamics term (weighted by `lambda`) and, with `need_grad`, dL/d ln alpha (priors
/// included); its dL/dX and dL/dZ stay in `dy` for [`apply_dynamics`].
pub(super) fn dynamics_term(
    geo: &Geometry,
    dy: &mut DynamicsBuffers,
    alpha: DynamicsKernel,
    lay: &Layout,
    lambda: f64,
    need_grad: bool,
) -> Result<(f64, [f64; 4])> {
    let t = &mut dy.s;
    alpha.fill_cross(dy.xin.view(), geo.zt.view(), dy.bound.knm_mut(), &mut dy.e_x, &mut t.sums)?;
    alpha.fill_noise_free(&geo.r2_mm, &geo.gram_mm, &mut dy.bound.kmm, &mut t.rbf_mm);
    let diag = alpha.noise_free_diagonal_sum(dy.xin.view());
    let wanted = if need_grad { Adjoints::WithOutputs } else { Adjoints::None };
    let y2 = sum_of_squares(dy.xout.view());
    let (bound, adjoints) = dy.bound.evaluate(dy.xout.view(), y2, diag, alpha.precision, wanted)?;
    let value = lambda * (bound + first_points_prior(lay, &geo.x))
        + alpha.to_array().iter().map(|v| v.ln()).sum::<f64>();
    let Some(adjoints) = adjoints else { return Ok((value, [0.0; 4])) };
    t.sums.reset();
    for_each_block(dy.xin.nrows(), |r0, b| {
        let rows = s![r0..r0 + b, ..];
        let mut g = t.g_block.slice_mut(s![..b, ..]);
        dy.bound.gradient_rows(dy.xout.view(), r0, g.view_mut())?;
        let (e, x, dx) = (dy.e_x.slice(rows), dy.xin.slice(rows), dy.dx_in.slice_mut(rows));
        alpha.backprop_cross_rows(g.view(), e, x, geo.zt.view(), &mut t.sums, dx)
    })?;
    let g_cross = alpha.finish_cross(&t.sums, geo.z.view(), &mut t.dz_cross);
    let g_inducing = alpha.backprop(
        &dy.bound.g_mm,
        &t.rbf_mm,
        &geo.r2_mm,
        &geo.gram_mm,
        geo.z.view(),
        Some((&mut t.dz_inducing, &mut t.gz)),
    );
    let g_diag = alpha.backprop_diagonal_sum(adjoints.diagonal_sum, dy.xin.view(), &mut dy.dx_in);
    let mut g = [0.0; 4];
    for (j, v) in g.iter_mut().enumerate() {
        // K_mm carries no noise: its chain rule's noise entry does not apply.
        let inducing = if j == 3 { 0.0 } else { g_inducing[j] };
        *v = lambda * (g_cross[j] + inducing + g_diag[j]) + 1.0;
    }
    g[3] += lambda * adjoints.ln_precision;
    Ok((value, g))
}

/// Add the dynamics term's dL/dZ (through K_nm, then K_mm) and dL/dX (inputs, outputs,
/// the first points' prior), each weighted by `lambda`.
pub(super) fn apply_dynamics(
    dy: &DynamicsBuffers,
    lay: &Layout,
    lambda: f64,
    x: &Array2<f64>,
    gradx: &mut Array2<f64>,
    gradz: &mut Array2<f64>,
) {
    gradz.scaled_add(lambda, &dy.s.dz_cross);
    gradz.scaled_add(lambda, &dy.s.dz_inducing);
    for (k, &r) in lay.pairs_in.iter().enumerate() {
        gradx.row_mut(r).scaled_add(lambda, &dy.dx_in.row(k));
    }
    for (k, &r) in lay.pairs_out.iter().enumerate() {
        gradx.row_mut(r).scaled_add(lambda, &dy.bound.g_y.row(k));
    }
    for &r in &lay.firsts {
        gradx.row_mut(r).scaled_add(lambda, &x.row(r));
    }
}
