//! The entry-wise masked GIDRM objective: its gradient against central differences over
//! random masks, its value against a per-channel computation, and equality with the
//! ordinary objective on whole-frame masks.

use idrppo::likelihood::{
    Hyperparameters, Layout, MaskedData, MaskedObjective, Objective, ObjectiveSettings,
};
use idrppo::linalg::Cholesky;
use ndarray::{Array1, Array2, Axis};
use proptest::prelude::*;

#[derive(Debug, Clone)]
struct Case {
    n: usize,
    d: usize,
    q: usize,
    y: Vec<f64>,
    x: Vec<f64>,
    log_hyper: [f64; 6],
    w: Vec<f64>,
    mask: Vec<bool>,
    whole: Vec<bool>,
    all_free: bool,
    lambda: f64,
}

fn case() -> impl Strategy<Value = Case> {
    (6usize..13, 2usize..7, 1usize..3).prop_flat_map(|(n, d, q)| {
        let q = q.min(d - 1).max(1);
        (
            proptest::collection::vec(-2.0..2.0f64, n * d),
            proptest::collection::vec(-1.5..1.5f64, n * q),
            proptest::array::uniform6(-1.0..1.0f64),
            proptest::collection::vec(0.3..3.0f64, d),
            proptest::collection::vec(proptest::bool::weighted(0.3), n * d),
            proptest::collection::vec(proptest::bool::weighted(0.15), n),
            any::<bool>(),
            prop_oneof![Just(1.0), 0.2..5.0f64],
        )
            .prop_map(
                move |(y, x, log_hyper, w, mut mask, mut whole, all_free, lambda)| {
                    // the first 3 frames complete: every channel observed somewhere
                    for m in mask.iter_mut().take(3 * d) {
                        *m = false;
                    }
                    for m in whole.iter_mut().take(3) {
                        *m = false;
                    }
                    Case { n, d, q, y, x, log_hyper, w, mask, whole, all_free, lambda }
                },
            )
    })
}

fn settings(c: &Case) -> ObjectiveSettings {
    ObjectiveSettings { lambda: c.lambda, kappa: 2.0 }
}

fn entry_mask(c: &Case) -> Array2<bool> {
    Array2::from_shape_fn((c.n, c.d), |(i, j)| c.whole[i] || c.mask[i * c.d + j])
}

fn free(c: &Case) -> Vec<usize> {
    if c.all_free {
        (0..c.n).collect()
    } else {
        (0..c.n).filter(|i| i % 3 != 1).collect()
    }
}

fn build(c: &Case, mask: &Array2<bool>) -> (MaskedObjective, Vec<f64>) {
    let y = Array2::from_shape_vec((c.n, c.d), c.y.clone()).unwrap();
    let x = Array2::from_shape_vec((c.n, c.q), c.x.clone()).unwrap();
    let data = MaskedData { latent_dim: c.q, segment_starts: &[0], y: y.view(), mask: mask.view() };
    let obj =
        MaskedObjective::new(data, settings(c), x.clone(), free(c), Array1::from(c.w.clone()))
            .unwrap();
    let h = Hyperparameters::from_array(c.log_hyper.map(f64::exp));
    let theta = obj.pack(x.view(), &h).unwrap();
    (obj, theta)
}

/// The ordinary objective on the frames observed in `rows_missing`, channels `chans`.
fn ordinary(c: &Case, rows_missing: &[bool], chans: &[usize]) -> Objective {
    let y = Array2::from_shape_vec((c.n, c.d), c.y.clone()).unwrap();
    let x = Array2::from_shape_vec((c.n, c.q), c.x.clone()).unwrap();
    let layout = Layout::new(c.n, c.q, rows_missing, &[0]).unwrap();
    let y_obs = y.select(Axis(0), &layout.observed).select(Axis(1), chans);
    let w = Array1::from(c.w.clone()).select(Axis(0), chans);
    Objective::new(layout, settings(c), y_obs, x, free(c), w).unwrap()
}

/// Channel d's own observation term over its observed rows, computed alone.
fn channel_term(
    c: &Case,
    mask: &Array2<bool>,
    d: usize,
    theta: &[f64],
    obj: &MaskedObjective,
) -> f64 {
    let (x, h) = obj.unpack(theta).unwrap();
    let rows: Vec<usize> = (0..c.n).filter(|&i| !mask[[i, d]]).collect();
    let k = h.observation.matrix(x.select(Axis(0), &rows).view());
    let chol = Cholesky::factor(k.view(), "test").unwrap();
    let y = Array1::from_iter(rows.iter().map(|&i| c.y[i * c.d + d]));
    let w = c.w[d];
    let quad = y.dot(&chol.solve_vec(&y).unwrap()) * w * w;
    let (nr, k2) = (rows.len() as f64, 4.0);
    let two_pi = 2.0 * std::f64::consts::PI;
    0.5 * nr * two_pi.ln() + 0.5 * chol.log_det() + 0.5 * quad - nr * w.ln() + w * w / (2.0 * k2)
        - 2f64.ln()
        + 0.5 * (two_pi * k2).ln()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn masked_gradient_matches_central_differences(c in case()) {
        let mask = entry_mask(&c);
        let (obj, theta) = build(&c, &mask);
        let mut grad = vec![0.0; theta.len()];
        let f0 = obj.evaluate(&theta, Some(&mut grad)).unwrap();
        prop_assert!(f0.is_finite());
        let scale = grad.iter().fold(1.0f64, |m, g| m.max(g.abs()));
        for i in 0..theta.len() {
            let h = 1e-5 * (1.0 + theta[i].abs());
            let mut tp = theta.clone();
            tp[i] += h;
            let mut tm = theta.clone();
            tm[i] -= h;
            let fd = (obj.evaluate(&tp, None).unwrap() - obj.evaluate(&tm, None).unwrap()) / (2.0 * h);
            prop_assert!(
                (fd - grad[i]).abs() <= 1e-6 * scale + 1e-5 * grad[i].abs(),
                "entry {i}: analytic {} vs central difference {fd} (scale {scale}, {} groups)",
                grad[i], obj.n_groups()
            );
        }
    }

    #[test]
    fn masked_value_is_the_sum_of_per_channel_marginals(c in case()) {
        let mask = entry_mask(&c);
        let (obj, theta) = build(&c, &mask);
        // channel 0's group through the ordinary objective (it carries the dynamics and
        // the beta priors), every other channel alone.
        let rows0: Vec<bool> = (0..c.n).map(|i| mask[[i, 0]]).collect();
        let same: Vec<usize> = (0..c.d)
            .filter(|&d| (0..c.n).all(|i| mask[[i, d]] == rows0[i]))
            .collect();
        let mut expected = ordinary(&c, &rows0, &same).evaluate(&theta, None).unwrap();
        for d in (0..c.d).filter(|d| !same.contains(d)) {
            expected += channel_term(&c, &mask, d, &theta, &obj);
        }
        let got = obj.evaluate(&theta, None).unwrap();
        prop_assert!((got - expected).abs() <= 1e-9 * (1.0 + expected.abs()), "{got} vs {expected}");
    }

    #[test]
    fn whole_frame_mask_equals_the_ordinary_objective(c in case()) {
        let mask = Array2::from_shape_fn((c.n, c.d), |(i, _)| c.whole[i]);
        let (obj, theta) = build(&c, &mask);
        prop_assert_eq!(obj.n_groups(), 1);
        let all: Vec<usize> = (0..c.d).collect();
        let reference = ordinary(&c, &c.whole, &all);
        let mut g1 = vec![0.0; theta.len()];
        let mut g2 = vec![0.0; theta.len()];
        let v1 = obj.evaluate(&theta, Some(&mut g1)).unwrap();
        let v2 = reference.evaluate(&theta, Some(&mut g2)).unwrap();
        prop_assert!((v1 - v2).abs() <= 1e-10 * (1.0 + v2.abs()), "{v1} vs {v2}");
        for (a, b) in g1.iter().zip(&g2) {
            prop_assert!((a - b).abs() <= 1e-10 * (1.0 + b.abs()));
        }
    }

    #[test]
    fn masked_closed_form_w_minimises_in_w(c in case()) {
        let mask = entry_mask(&c);
        let (mut obj, theta) = build(&c, &mask);
        let w = obj.closed_form_w(&theta).unwrap();
        obj.set_w(w.clone()).unwrap();
        let best = obj.evaluate(&theta, None).unwrap();
        for k in 0..w.len() {
            for factor in [0.9, 1.1] {
                let mut w2 = w.clone();
                w2[k] *= factor;
                obj.set_w(w2).unwrap();
                prop_assert!(obj.evaluate(&theta, None).unwrap() >= best - 1e-9 * best.abs().max(1.0));
            }
        }
    }
}

#[test]
fn a_channel_never_observed_is_refused() {
    let y = Array2::<f64>::zeros((6, 3));
    let mut mask = Array2::from_elem((6, 3), false);
    mask.column_mut(2).fill(true);
    let x = Array2::<f64>::zeros((6, 1));
    let data = MaskedData { latent_dim: 1, segment_starts: &[0], y: y.view(), mask: mask.view() };
    let s = ObjectiveSettings { lambda: 1.0, kappa: 2.0 };
    let err = MaskedObjective::new(data, s, x, (0..6).collect(), Array1::ones(3)).unwrap_err();
    assert!(err.to_string().contains("channel 2"), "{err}");
}
