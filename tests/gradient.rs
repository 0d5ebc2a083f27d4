//! The analytic gradient of the GIDRM objective against central finite differences, on
//! random small problems: several N, D, q, with and without missing frames and segments,
//! latent points free, partly fixed or fixed; and the kernel matrices' positive definiteness.

use idrppo::kernel::{DynamicsKernel, ObservationKernel};
use idrppo::likelihood::{Hyperparameters, Layout, Objective, ObjectiveSettings};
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
    missing: Vec<bool>,
    segments: Vec<usize>,
    freedom: u8,
    lambda: f64,
}

fn case() -> impl Strategy<Value = Case> {
    (6usize..14, 2usize..7, 1usize..4).prop_flat_map(|(n, d, q)| {
        let q = q.min(d - 1).max(1);
        (
            proptest::collection::vec(-2.0..2.0f64, n * d),
            proptest::collection::vec(-1.5..1.5f64, n * q),
            proptest::array::uniform6(-1.0..1.0f64),
            proptest::collection::vec(0.3..3.0f64, d),
            proptest::collection::vec(proptest::bool::weighted(0.25), n),
            0usize..3,
            0u8..3,
            prop_oneof![Just(1.0), 0.2..5.0f64],
        )
            .prop_map(move |(y, x, log_hyper, w, mut missing, nseg, freedom, lambda)| {
                // keep at least 3 observed frames
                for m in missing.iter_mut().take(3) {
                    *m = false;
                }
                // segments of at least 3 frames
                let segments: Vec<usize> = (0..=nseg).map(|k| k * (n / (nseg + 1))).collect();
                let segments =
                    if segments.windows(2).all(|w| w[1] - w[0] >= 3) { segments } else { vec![0] };
                Case { n, d, q, y, x, log_hyper, w, missing, segments, freedom, lambda }
            })
    })
}

fn build(c: &Case) -> (Objective, Vec<f64>) {
    let y = Array2::from_shape_vec((c.n, c.d), c.y.clone()).unwrap();
    let x = Array2::from_shape_vec((c.n, c.q), c.x.clone()).unwrap();
    let layout = Layout::new(c.n, c.q, &c.missing, &c.segments).unwrap();
    let y_obs = y.select(Axis(0), &layout.observed);
    let free: Vec<usize> = match c.freedom {
        0 => (0..c.n).collect(),
        1 => (0..c.n).filter(|i| i % 2 == 0).collect(),
        _ => Vec::new(),
    };
    let h = Hyperparameters::from_array(c.log_hyper.map(f64::exp));
    let obj = Objective::new(
        layout,
        ObjectiveSettings { lambda: c.lambda, kappa: 2.0 },
        y_obs,
        x.clone(),
        free,
        Array1::from(c.w.clone()),
    )
    .unwrap();
    let theta = obj.pack(x.view(), &h).unwrap();
    (obj, theta)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn gradient_matches_central_differences(c in case()) {
        let (obj, theta) = build(&c);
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
                "entry {i}: analytic {} vs central difference {fd} (scale {scale})", grad[i]
            );
        }
    }

    #[test]
    fn closed_form_w_minimises_the_objective_in_w(c in case()) {
        let (mut obj, theta) = build(&c);
        let w = obj.closed_form_w(&theta).unwrap();
        obj.set_w(w.clone());
        let best = obj.evaluate(&theta, None).unwrap();
        for k in 0..w.len() {
            for factor in [0.9, 1.1] {
                let mut w2 = w.clone();
                w2[k] *= factor;
                obj.set_w(w2);
                prop_assert!(obj.evaluate(&theta, None).unwrap() >= best - 1e-9 * best.abs().max(1.0));
            }
        }
    }

    #[test]
    fn kernel_matrices_are_symmetric_positive_definite(
        n in 2usize..20,
        q in 1usize..5,
        pts in proptest::collection::vec(-3.0..3.0f64, 20 * 5),
        lh in proptest::array::uniform6(-2.0..2.0f64),
    ) {
        let x = Array2::from_shape_vec((n, q), pts[..n * q].to_vec()).unwrap();
        let h = lh.map(f64::exp);
        let ky = ObservationKernel { inv_width: h[0], precision: h[1] }.matrix(x.view());
        let kx = DynamicsKernel { rbf_amplitude: h[2], rbf_inv_width: h[3], linear: h[4], precision: h[5] }.matrix(x.view());
        for k in [ky, kx] {
            prop_assert!((&k - &k.t()).iter().all(|v| v.abs() < 1e-14));
            let c = Cholesky::factor(k.view(), "kernel").unwrap();
            prop_assert_eq!(c.jitter(), 0.0);
            let (vals, _) = idrppo::linalg::symmetric_eigen_descending(k.view()).unwrap();
            prop_assert!(vals[n - 1] > 0.0, "smallest eigenvalue {}", vals[n - 1]);
        }
    }
}
