//! The workspace's caches (a reused objective gives what a fresh one gives), and the
//! gradient on the faer path above the small-matrix kernels.

use ndarray::{Array1, Array2};

use super::*;

fn objective(free: Vec<usize>, missing: &[bool]) -> Objective {
    let (n, d, q) = (24, 6, 2);
    let y = Array2::from_shape_fn((n, d), |(t, c)| ((t as f64) * 0.3 + c as f64).sin());
    let x = Array2::from_shape_fn((n, q), |(t, j)| ((t as f64) * 0.25 + 1.7 * j as f64).cos());
    let layout = Layout::new(n, q, missing, &[0, 10]).unwrap();
    let yo = y.select(ndarray::Axis(0), &layout.observed);
    let w = Array1::from_shape_fn(d, |c| 1.0 + 0.1 * c as f64);
    let settings = ObjectiveSettings { lambda: 1.5, kappa: 1e3 };
    Objective::new(layout, settings, yo, x, free, w).unwrap()
}

fn theta_at(obj: &Objective, k: usize) -> Vec<f64> {
    let x = Array2::from_shape_fn((24, 2), |(t, j)| ((t + k) as f64 * 0.21 + j as f64).sin());
    let s = 1.0 + 0.2 * k as f64;
    let h = Hyperparameters::from_array([s, 50.0 * s, 0.9 / s, 1.1 * s, 0.3, 80.0 / s]);
    obj.pack(x.view(), &h).unwrap()
}

#[test]
fn a_reused_objective_matches_a_fresh_one_with_fixed_and_free_latents() {
    let mut missing = vec![false; 24];
    missing[5] = true;
    missing[17] = true;
    for free in [Vec::new(), (0..24).collect(), vec![3, 5, 17]] {
        let reused = objective(free.clone(), &missing);
        for k in 0..4 {
            let theta = theta_at(&reused, k);
            let mut g1 = vec![0.0; theta.len()];
            let v1 = reused.evaluate(&theta, Some(&mut g1)).unwrap();
            let only = reused.evaluate(&theta, None).unwrap();
            let fresh = objective(free.clone(), &missing);
            let mut g2 = vec![0.0; theta.len()];
            let v2 = fresh.evaluate(&theta, Some(&mut g2)).unwrap();
            assert_eq!(v1, v2, "value, free rows {free:?}, point {k}");
            assert_eq!(g1, g2, "gradient, free rows {free:?}, point {k}");
            assert!((only - v1).abs() <= 1e-12 * v1.abs(), "{only} vs {v1}");
        }
    }
}

/// Above the small-matrix kernels' limit (n > 384 on every processor: faer's inverse and
/// the one-triangle dL/dK) the gradient still matches central differences of the value,
/// for the hyperparameters and latent entries spread over the rows.
#[test]
fn the_gradient_above_the_small_kernels_limit_matches_central_differences() {
    let (n, d, q) = (400, 5, 2);
    let y = Array2::from_shape_fn((n, d), |(t, c)| ((t as f64) * 0.05 + c as f64).sin());
    let x = Array2::from_shape_fn((n, q), |(t, j)| ((t as f64) * 0.04 + 1.3 * j as f64).cos());
    let mut missing = vec![false; n];
    missing[7] = true;
    let layout = Layout::new(n, q, &missing, &[0, 150]).unwrap();
    let yo = y.select(ndarray::Axis(0), &layout.observed);
    let w = Array1::from_shape_fn(d, |c| 1.0 + 0.1 * c as f64);
    let settings = ObjectiveSettings { lambda: 1.5, kappa: 1e3 };
    let obj = Objective::new(layout, settings, yo, x.clone(), (0..n).collect(), w).unwrap();
    let h = Hyperparameters::from_array([2.0, 30.0, 0.8, 1.2, 0.3, 60.0]);
    let theta = obj.pack(x.view(), &h).unwrap();
    let mut grad = vec![0.0; theta.len()];
    obj.evaluate(&theta, Some(&mut grad)).unwrap();
    let hyper = (theta.len() - N_HYPER..theta.len()).collect::<Vec<_>>();
    let latent = [0, 1, 13, 14, 299, 300, 301, 798, 799];
    for &k in latent.iter().chain(&hyper) {
        let e = 1e-5;
        let (mut a, mut b) = (theta.clone(), theta.clone());
        a[k] += e;
        b[k] -= e;
        let fd = (obj.evaluate(&a, None).unwrap() - obj.evaluate(&b, None).unwrap()) / (2.0 * e);
        assert!((fd - grad[k]).abs() < 1e-5 * (1.0 + fd.abs()), "entry {k}: {} vs {fd}", grad[k]);
    }
}
