//! `GidrmModel::latent_search` and `Model::transfer_searched`: the per-pose objective's
//! analytic gradient against central differences, the search of training poses back to
//! their own latent points, and shape / finiteness errors.

#![allow(clippy::needless_range_loop)]

use idrppo::gidrm::LatentSearchCost;
use idrppo::idrppo::SearchStart;
use idrppo::{Error, Gidrm, GidrmModel, Idrppo, Iterations, TrainingSet};
use ndarray::{Array1, Array2, Axis};

const D: usize = 8;
const PERIOD: usize = 30;

/// Smooth periodic motion: phase-shifted sines with a second harmonic.
fn motion(n: usize, scale: f64) -> Array2<f64> {
    Array2::from_shape_fn((n, D), |(t, d)| {
        let p = 2.0 * std::f64::consts::PI * t as f64 / PERIOD as f64;
        let d = d as f64;
        scale * ((1.0 + 0.2 * d) * (p + 0.7 * d).sin() + 0.3 * (2.0 * p + d).cos()) + d
    })
}

fn fitted() -> GidrmModel {
    let g = Gidrm::builder().iterations(Iterations::new(20, 10)).build().unwrap();
    g.fit(&TrainingSet::new(motion(2 * PERIOD, 1.0))).unwrap()
}

#[test]
fn objective_gradient_matches_central_differences() {
    let m = fitted();
    let y = motion(2 * PERIOD, 1.0);
    let x_lat = m.latent().to_owned();
    for cost in
        [LatentSearchCost::Weighted, LatentSearchCost::Likelihood, LatentSearchCost::Unweighted]
    {
        for (k, &frame) in [0usize, 7, 19, 44].iter().enumerate() {
            // Away from the minimum so the gradient is not ~0.
            let x = &x_lat.row(frame) + &Array1::from(vec![0.3 - 0.2 * k as f64, -0.25, 0.15]);
            let yk = y.row((frame + 11) % y.nrows());
            let (v, g) = m.latent_search_cost(x.view(), yk, cost).unwrap();
            assert!(v.is_finite());
            let h = 1e-4;
            for j in 0..3 {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[j] += h;
                xm[j] -= h;
                let fd = (m.latent_search_cost(xp.view(), yk, cost).unwrap().0
                    - m.latent_search_cost(xm.view(), yk, cost).unwrap().0)
                    / (2.0 * h);
                // h = 1e-4: f(x) = k(x)^T K^-1 Y sums large terms of both signs (K^-1 Y is big on
                // noise-free data), so smaller steps drown in rounding; the match is ~1e-7.
                // The likelihood's s(x) = k(x,x) - k^T K^-1 k is itself a difference of nearly
                // equal terms on near-noise-free data: a looser relative tolerance there.
                let rel = if cost == LatentSearchCost::Likelihood { 2e-5 } else { 1e-6 };
                let tol =
                    rel * (1.0 + fd.abs().max(g[j].abs())) + 100.0 * f64::EPSILON * v.abs() / h;
                assert!(
                    (fd - g[j]).abs() < tol,
                    "{cost:?} frame {frame} dim {j}: analytic {} vs central {fd}",
                    g[j]
                );
            }
        }
    }
}

#[test]
fn searching_training_poses_recovers_their_latent_points() {
    let m = fitted();
    let y = motion(2 * PERIOD, 1.0);
    let frames = [3usize, 12, 25, 40, 51];
    let yk = y.select(Axis(0), &frames);
    let truth = m.latent().select(Axis(0), &frames);
    let start =
        &truth + &Array2::from_shape_fn(truth.dim(), |(i, j)| 0.08 * ((i + 2 * j) as f64).sin());
    let x = m.latent_search(yk.view(), start.view(), 200, LatentSearchCost::Weighted).unwrap();
    let recon = m.predict_mean(x.view()).unwrap();
    let fit_recon = m.predict_mean(truth.view()).unwrap();
    for k in 0..frames.len() {
        // The projected pose is at least as close to y as the training point's own f(x_i)
        // (up to the tiny prior), and the latent point comes back near x_i.
        let e_proj: f64 = (&recon.row(k) - &yk.row(k)).mapv(|v| v * v).sum();
        let e_fit: f64 = (&fit_recon.row(k) - &yk.row(k)).mapv(|v| v * v).sum();
        let e_start: f64 = (&m.predict_mean(start.row(k).insert_axis(Axis(0))).unwrap().row(0)
            - &yk.row(k))
            .mapv(|v| v * v)
            .sum();
        assert!(
            e_proj <= e_start,
            "frame {}: projection worsened the pose ({e_proj} > {e_start})",
            frames[k]
        );
        assert!(
            e_proj < e_fit + 1e-3,
            "frame {}: pose error {e_proj} vs training point's {e_fit}",
            frames[k]
        );
        let dist: f64 = (&x.row(k) - &truth.row(k)).mapv(|v| v * v).sum().sqrt();
        let start_dist: f64 = (&start.row(k) - &truth.row(k)).mapv(|v| v * v).sum().sqrt();
        assert!(
            dist < 0.5 * start_dist,
            "frame {}: |x - x_i| = {dist}, start was {start_dist}",
            frames[k]
        );
    }
    // The likelihood cost also brings training poses back near their own latent points.
    let xl = m.latent_search(yk.view(), start.view(), 200, LatentSearchCost::Likelihood).unwrap();
    for k in 0..frames.len() {
        let dist: f64 = (&xl.row(k) - &truth.row(k)).mapv(|v| v * v).sum().sqrt();
        let start_dist: f64 = (&start.row(k) - &truth.row(k)).mapv(|v| v * v).sum().sqrt();
        assert!(
            dist < 0.5 * start_dist,
            "likelihood, frame {}: {dist} vs start {start_dist}",
            frames[k]
        );
    }
    // iterations = 0 returns the start.
    assert_eq!(
        m.latent_search(yk.view(), start.view(), 0, LatentSearchCost::Weighted).unwrap(),
        start
    );
}

#[test]
fn latent_search_rejects_bad_shapes_and_values() {
    let m = fitted();
    let y = motion(4, 1.0);
    let start = Array2::<f64>::zeros((4, 3));
    assert!(matches!(
        m.latent_search(y.slice(ndarray::s![.., ..5]), start.view(), 5, LatentSearchCost::Weighted),
        Err(Error::Shape { .. })
    ));
    assert!(matches!(
        m.latent_search(
            y.view(),
            Array2::<f64>::zeros((3, 3)).view(),
            5,
            LatentSearchCost::Weighted
        ),
        Err(Error::Shape { .. })
    ));
    assert!(matches!(
        m.latent_search(
            y.view(),
            Array2::<f64>::zeros((4, 2)).view(),
            5,
            LatentSearchCost::Weighted
        ),
        Err(Error::Shape { .. })
    ));
    let mut bad = y.clone();
    bad[[1, 2]] = f64::NAN;
    assert!(matches!(
        m.latent_search(bad.view(), start.view(), 5, LatentSearchCost::Weighted),
        Err(Error::NonFinite { .. })
    ));
    let mut bad_start = start.clone();
    bad_start[[2, 0]] = f64::INFINITY;
    assert!(matches!(
        m.latent_search(y.view(), bad_start.view(), 5, LatentSearchCost::Weighted),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        m.latent_search_cost(Array1::zeros(2).view(), y.row(0), LatentSearchCost::Weighted),
        Err(Error::Shape { .. })
    ));
}

#[test]
fn transfer_searched_maps_training_poses_and_checks_inputs() {
    let y1 = motion(2 * PERIOD, 1.0);
    let y2 = motion(2 * PERIOD, 1.6);
    let cfg = Idrppo::builder()
        .latent_learning(Iterations::new(10, 10))
        .refit(Iterations::new(5, 10))
        .type2_mapping(Iterations::new(10, 10))
        .build()
        .unwrap();
    let model = cfg.fit(&TrainingSet::new(y1.clone()), Some(y2.view())).unwrap();
    let plain = model.transfer(y1.view()).unwrap();
    let proj = model
        .transfer_searched(y1.view(), 50, LatentSearchCost::Weighted, SearchStart::BackMapping)
        .unwrap();
    assert_eq!(proj.dim(), y2.dim());
    let err = |p: &Array2<f64>| (p - &y2).mapv(|v| v * v).mean().unwrap().sqrt();
    let scale = y2.std(0.0);
    assert!(err(&proj) < 0.1 * scale, "projected transfer RMS {} (data sd {scale})", err(&proj));
    assert!(plain.iter().all(|v| v.is_finite()));
    // The projection never moves a point to a worse f_1 fit than g's.
    let x0 = model.back_map(y1.view()).unwrap();
    let x1 = model
        .back_map_searched(y1.view(), 50, LatentSearchCost::Weighted, SearchStart::BackMapping)
        .unwrap();
    for k in 0..y1.nrows() {
        let e0 = model
            .f1()
            .latent_search_cost(x0.row(k), y1.row(k), LatentSearchCost::Weighted)
            .unwrap()
            .0;
        let e1 = model
            .f1()
            .latent_search_cost(x1.row(k), y1.row(k), LatentSearchCost::Weighted)
            .unwrap()
            .0;
        assert!(e1 <= e0 + 1e-12, "frame {k}: {e1} > {e0}");
    }
    assert!(matches!(
        model.transfer_searched(
            y1.slice(ndarray::s![.., ..3]),
            5,
            LatentSearchCost::Weighted,
            SearchStart::BackMapping
        ),
        Err(Error::Shape { .. })
    ));
    let no_f2 = cfg.fit(&TrainingSet::new(y1.clone()), None).unwrap();
    assert!(matches!(
        no_f2.transfer_searched(y1.view(), 5, LatentSearchCost::Weighted, SearchStart::BackMapping),
        Err(Error::NotAvailable(_))
    ));
}

#[test]
fn nearest_training_latent_and_starts() {
    let m = fitted();
    let y = motion(2 * PERIOD, 1.0);
    // Training poses map to their own latent points.
    let xn = m.nearest_training_latent(y.view(), LatentSearchCost::Weighted).unwrap();
    assert_eq!(m.nearest_training_latent(y.view(), LatentSearchCost::Unweighted).unwrap(), xn);
    assert_eq!(xn, m.latent().to_owned());
    assert!(matches!(
        m.nearest_training_latent(y.slice(ndarray::s![.., ..3]), LatentSearchCost::Weighted),
        Err(Error::Shape { .. })
    ));

    let y2 = motion(2 * PERIOD, 1.6);
    let cfg = Idrppo::builder()
        .latent_learning(Iterations::new(10, 10))
        .refit(Iterations::new(5, 10))
        .type2_mapping(Iterations::new(10, 10))
        .build()
        .unwrap();
    let model = cfg.fit(&TrainingSet::new(y.clone()), Some(y2.view())).unwrap();
    // A shifted, scaled copy of the walk: not a training pose.
    let probe = motion(2 * PERIOD, 1.1).mapv(|v| v + 0.05);
    let w8 = LatentSearchCost::Weighted;
    let cost = |x: &Array2<f64>| -> f64 {
        (0..probe.nrows())
            .map(|k| {
                model
                    .f1()
                    .latent_search_cost(x.row(k), probe.row(k), LatentSearchCost::Weighted)
                    .unwrap()
                    .0
            })
            .sum()
    };
    let from = |start| model.back_map_searched(probe.view(), 50, w8, start).unwrap();
    let (xg, xb) = (from(SearchStart::BackMapping), from(SearchStart::Best));
    let xnf = from(SearchStart::NearestFrame);
    assert!(cost(&xb).is_finite() && cost(&xg).is_finite() && cost(&xnf).is_finite());
    let out = model.transfer_searched(probe.view(), 50, w8, SearchStart::Best).unwrap();
    assert_eq!(out.dim(), y2.dim());
    assert!(out.iter().all(|v| v.is_finite()));
}
