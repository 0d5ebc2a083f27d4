//! Tests of the projection position optimisation.

use idrppo::projection::{find_gaps, Gap, Projection, ProjectionObjective};
use idrppo::Error;
use ndarray::{array, s, Array1, Array2};
use proptest::prelude::*;

/// A latent sequence of `n` frames in q dimensions, a smooth curve.
fn sequence(n: usize, q: usize) -> Array2<f64> {
    Array2::from_shape_fn((n, q), |(k, j)| {
        let t = k as f64 * 0.2;
        (t * (1.0 + 0.4 * j as f64) + j as f64).sin() + 0.3 * t
    })
}

fn check_solution(obj: &ProjectionObjective, x: &Array2<f64>, tol: f64) {
    let m = x.nrows();
    let (p, d) = obj.decompose(x.view()).unwrap();
    for i in 0..m {
        let tp = obj.target_projection(i + 1, m);
        assert!((p[i] - tp).abs() < tol, "p[{i}] = {} vs {tp}", p[i]);
        let td = obj.target_distance(m);
        assert!((d[i] - td).abs() < tol, "d[{i}] = {} vs {td}", d[i]);
    }
}

#[test]
fn find_gaps_basic() {
    let mut missing = vec![false; 20];
    for k in [3, 4, 5, 10, 15, 16] {
        missing[k] = true;
    }
    let gaps = find_gaps(&missing, &[0]).unwrap();
    assert_eq!(
        gaps,
        vec![Gap { start: 3, end: 6 }, Gap { start: 10, end: 11 }, Gap { start: 15, end: 17 }]
    );
    assert_eq!(gaps[0].len(), 3);
    // Same with two segments 0..12, 12..20.
    let gaps = find_gaps(&missing, &[0, 12]).unwrap();
    assert_eq!(gaps.len(), 3);
    assert!(find_gaps(&[false; 5], &[0]).unwrap().is_empty());
}

#[test]
fn gaps_at_edges_are_errors() {
    let mut m = vec![false; 10];
    m[0] = true;
    assert!(matches!(find_gaps(&m, &[0]), Err(Error::GapAtEdge { start: 0, end: 1, .. })));
    let mut m = vec![false; 10];
    m[8] = true;
    m[9] = true;
    assert!(matches!(find_gaps(&m, &[0]), Err(Error::GapAtEdge { start: 8, end: 10, .. })));
    // A gap ending at a segment boundary (frame 5 is the last of segment 0..6).
    let mut m = vec![false; 12];
    m[4] = true;
    m[5] = true;
    assert!(matches!(
        find_gaps(&m, &[0, 6]),
        Err(Error::GapAtEdge { start: 4, end: 6, seg_start: 0, seg_end: 6 })
    ));
    // A gap starting at a segment start.
    let mut m = vec![false; 12];
    m[6] = true;
    assert!(matches!(
        find_gaps(&m, &[0, 6]),
        Err(Error::GapAtEdge { seg_start: 6, seg_end: 12, .. })
    ));
    // project_gaps reports it too.
    let x = sequence(10, 2);
    let mut m = vec![false; 10];
    m[0] = true;
    assert!(matches!(
        Projection::default().project_gaps(x.view(), &m, &[0]),
        Err(Error::GapAtEdge { .. })
    ));
}

#[test]
fn bad_masks_and_params() {
    let m = vec![false; 10];
    assert!(matches!(find_gaps(&m, &[1]), Err(Error::InvalidMask(_))));
    assert!(matches!(find_gaps(&m, &[0, 5, 5]), Err(Error::InvalidMask(_))));
    assert!(matches!(find_gaps(&m, &[0, 10]), Err(Error::InvalidMask(_))));
    let x = sequence(10, 2);
    assert!(matches!(
        Projection::default().project_gaps(x.view(), &m[..9], &[0]),
        Err(Error::InvalidMask(_))
    ));
    for p in [
        Projection::builder().offset(-1.0),
        Projection::builder().step(0.0),
        Projection::builder().step(0.6),
        Projection::builder().tolerance(f64::NAN),
    ] {
        assert!(matches!(p.build(), Err(Error::InvalidParameter { .. })));
    }
    // An empty segment list is refused (one sequence is &[0]).
    assert!(matches!(find_gaps(&m, &[]), Err(Error::InvalidMask(_))));
    let mut xn = x.clone();
    xn[[2, 1]] = f64::NAN;
    assert!(matches!(
        Projection::default().project_gaps(xn.view(), &m, &[0]),
        Err(Error::NonFinite { .. })
    ));
    let a = array![0.0, 0.0];
    let b = array![1.0, 0.0, 0.0];
    assert!(matches!(ProjectionObjective::new(a.view(), b.view(), 0.0), Err(Error::Shape { .. })));
    assert!(matches!(
        ProjectionObjective::new(a.view(), a.view(), -0.5),
        Err(Error::InvalidParameter { .. })
    ));
    let obj = ProjectionObjective::new(a.view(), a.view(), 0.5).unwrap();
    assert!(matches!(obj.value(Array2::zeros((3, 3)).view()), Err(Error::Shape { .. })));
}

#[test]
fn c_zero_puts_points_evenly_on_segment() {
    let n = 30;
    let x = sequence(n, 3);
    let mut missing = vec![false; n];
    for m in missing.iter_mut().take(20).skip(8) {
        *m = true;
    }
    let params = Projection::builder()
        .iterations(200)
        .offset(0.0)
        .tolerance(1e-12)
        .step(0.25)
        .build()
        .unwrap();
    let (out, rep) = params.project_gaps(x.view(), &missing, &[0]).unwrap();
    assert_eq!(rep.gaps.len(), 1);
    let a = x.row(7);
    let b = x.row(20);
    let m = 12;
    for i in 1..=m {
        let expected = &a + &((&b - &a) * (i as f64 / (m + 1) as f64));
        let got = out.row(7 + i);
        let err = (&got - &expected).mapv(f64::abs).sum();
        assert!(err < 1e-9, "frame {i}: {got} vs {expected}");
    }
    // Observed frames untouched.
    for k in (0..n).filter(|&k| !missing[k]) {
        assert_eq!(out.row(k), x.row(k));
    }
    let r = &rep.gaps[0];
    assert!(r.objective_after < 1e-18 && r.objective_after < r.objective_before);
    assert!(r.iterations < 200, "stopped by tolerance");
    assert!(r.gradient_norm < 1e-12);
}

#[test]
fn c_positive_satisfies_eqs_13_14() {
    let n = 40;
    let q = 3;
    let x = sequence(n, q);
    let mut missing = vec![false; n];
    for m in missing.iter_mut().take(25).skip(10) {
        *m = true;
    }
    let c = 0.8;
    let params = Projection::builder()
        .iterations(100)
        .offset(c)
        .tolerance(1e-12)
        .step(0.25)
        .build()
        .unwrap();
    let (out, rep) = params.project_gaps(x.view(), &missing, &[0]).unwrap();
    let obj = ProjectionObjective::new(x.row(9), x.row(25), c).unwrap();
    check_solution(&obj, &out.slice(s![10..25, ..]).to_owned(), 1e-9);
    // Each point keeps its side: the residual direction is unchanged.
    let u = obj.direction().unwrap().to_owned();
    for k in 10..25 {
        let r0 = &(&x.row(k) - &x.row(9)) - &(&u * (&x.row(k) - &x.row(9)).dot(&u));
        let r1 = &(&out.row(k) - &x.row(9)) - &(&u * (&out.row(k) - &x.row(9)).dot(&u));
        let cos = r0.dot(&r1) / (r0.dot(&r0).sqrt() * r1.dot(&r1).sqrt());
        assert!(cos > 1.0 - 1e-9, "frame {k} changed side: cos {cos}");
    }
    assert!(rep.gaps[0].objective_after < 1e-18);
}

#[test]
fn objective_never_rises() {
    let x = sequence(30, 4);
    let mut missing = vec![false; 30];
    for m in missing.iter_mut().take(22).skip(5) {
        *m = true;
    }
    for step in [0.05, 0.25, 0.5] {
        for c in [0.0, 1.5] {
            let params = Projection::builder()
                .iterations(50)
                .offset(c)
                .tolerance(0.0)
                .step(step)
                .build()
                .unwrap();
            let (_, rep) = params.project_gaps(x.view(), &missing, &[0]).unwrap();
            let h = &rep.gaps[0].objective_history;
            assert_eq!(h.len(), rep.gaps[0].iterations + 1);
            for w in h.windows(2) {
                assert!(
                    w[1] <= w[0] * (1.0 + 1e-12) + 1e-20 * (1.0 + h[0]),
                    "rose: {} -> {}",
                    w[0],
                    w[1]
                );
            }
            assert!(h[h.len() - 1] < h[0]);
        }
    }
}

#[test]
fn zero_iterations_change_nothing() {
    let x = sequence(12, 2);
    let mut missing = vec![false; 12];
    missing[5] = true;
    let params = Projection::builder().iterations(0).build().unwrap();
    let (out, rep) = params.project_gaps(x.view(), &missing, &[0]).unwrap();
    assert_eq!(out, x);
    assert_eq!(rep.gaps[0].iterations, 0);
    assert_eq!(rep.gaps[0].objective_before, rep.gaps[0].objective_after);
}

#[test]
fn zero_length_chord() {
    // A gait-like loop: frame 0 and frame 10 coincide.
    let n = 12;
    let mut x = Array2::from_shape_fn((n, 2), |(k, j)| {
        let t = k as f64 / 10.0 * std::f64::consts::TAU;
        if j == 0 {
            t.cos()
        } else {
            t.sin()
        }
    });
    let first = x.row(0).to_owned();
    x.row_mut(10).assign(&first);
    let mut missing = vec![false; n];
    for m in missing.iter_mut().take(10).skip(1) {
        *m = true;
    }
    for c in [0.0, 2.0] {
        let params = Projection::builder()
            .iterations(200)
            .offset(c)
            .tolerance(1e-12)
            .step(0.25)
            .build()
            .unwrap();
        let (out, rep) = params.project_gaps(x.view(), &missing, &[0]).unwrap();
        assert!(rep.gaps[0].degenerate);
        assert!(out.iter().all(|v| v.is_finite()));
        let a = x.row(0);
        for k in 1..10 {
            let dist = (&out.row(k) - &a).mapv(|v| v * v).sum().sqrt();
            assert!((dist - c / 10.0).abs() < 1e-9, "frame {k}: distance {dist}");
        }
        assert!(rep.gaps[0].objective_after < 1e-18);
    }
    // Objective at A = B: gradient is finite, zero at points on A.
    let a = array![1.0, 2.0, 3.0];
    let obj = ProjectionObjective::new(a.view(), a.view(), 1.0).unwrap();
    assert!(obj.is_degenerate());
    let pts = array![[1.0, 2.0, 3.0], [2.0, 2.0, 3.0]];
    let (f, g) = obj.value_and_gradient(pts.view()).unwrap();
    // d = 0 and 1, target 1/3.
    assert!((f - (1.0 / 9.0 + 4.0 / 9.0)).abs() < 1e-14);
    assert!(g.iter().all(|v| v.is_finite()));
    assert_eq!(g.row(0).sum(), 0.0);
}

#[test]
fn point_on_line_with_offset_moves_off_it() {
    let n = 8;
    let mut x = Array2::<f64>::zeros((n, 3));
    for k in 0..n {
        x[[k, 0]] = k as f64;
    }
    let mut missing = vec![false; n];
    missing[3] = true;
    missing[4] = true;
    let params = Projection::builder()
        .iterations(100)
        .offset(0.9)
        .tolerance(1e-12)
        .step(0.25)
        .build()
        .unwrap();
    let (out, _) = params.project_gaps(x.view(), &missing, &[0]).unwrap();
    let obj = ProjectionObjective::new(x.row(2), x.row(5), 0.9).unwrap();
    check_solution(&obj, &out.slice(s![3..5, ..]).to_owned(), 1e-9);
}

#[test]
fn several_gaps_and_segments() {
    let n = 50;
    let x = sequence(n, 3);
    let mut missing = vec![false; n];
    let gaps = [(3usize, 7usize), (12, 13), (20, 24), (30, 40), (44, 46)];
    for &(s0, e0) in &gaps {
        for m in missing.iter_mut().take(e0).skip(s0) {
            *m = true;
        }
    }
    let segs = [0, 10, 27];
    let c = 0.3;
    let params =
        Projection::builder().iterations(100).offset(c).tolerance(1e-12).step(0.5).build().unwrap();
    let (out, rep) = params.project_gaps(x.view(), &missing, &segs).unwrap();
    assert_eq!(rep.gaps.len(), gaps.len());
    for (r, &(s0, e0)) in rep.gaps.iter().zip(&gaps) {
        assert_eq!(r.gap, Gap { start: s0, end: e0 });
        let obj = ProjectionObjective::new(x.row(s0 - 1), x.row(e0), c).unwrap();
        check_solution(&obj, &out.slice(s![s0..e0, ..]).to_owned(), 1e-9);
        // Step 0.5 solves this objective in one step.
        assert!(r.iterations <= 2, "iterations {}", r.iterations);
    }
}

fn fd_gradient(obj: &ProjectionObjective, x: &Array2<f64>, h: f64) -> Array2<f64> {
    let mut g = Array2::zeros(x.raw_dim());
    for i in 0..x.nrows() {
        for j in 0..x.ncols() {
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[[i, j]] += h;
            xm[[i, j]] -= h;
            g[[i, j]] = (obj.value(xp.view()).unwrap() - obj.value(xm.view()).unwrap()) / (2.0 * h);
        }
    }
    g
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn gradient_matches_finite_differences(
        (m, q, a, b, pts) in (1usize..8, 2usize..5).prop_flat_map(|(m, q)| (
            Just(m), Just(q),
            proptest::collection::vec(-3.0f64..3.0, q),
            proptest::collection::vec(-3.0f64..3.0, q),
            proptest::collection::vec(-4.0f64..4.0, m * q),
        )),
        c in 0.0f64..3.0,
        degenerate in any::<bool>(),
    ) {
        let a = Array1::from(a);
        let b = if degenerate { a.clone() } else { Array1::from(b) };
        let x = Array2::from_shape_vec((m, q), pts).unwrap();
        let obj = ProjectionObjective::new(a.view(), b.view(), c).unwrap();
        // Stay away from the kink at d_i = 0.
        let (_, d) = obj.decompose(x.view()).unwrap();
        prop_assume!(d.iter().all(|&v| v > 1e-2));
        let g = obj.gradient(x.view()).unwrap();
        let fd = fd_gradient(&obj, &x, 1e-6);
        for (ga, gf) in g.iter().zip(fd.iter()) {
            prop_assert!((ga - gf).abs() < 1e-5 * (1.0 + ga.abs()), "analytic {} vs fd {}", ga, gf);
        }
        // The value is the sum of squares of the eq. 13/14 residuals.
        let (p, d) = obj.decompose(x.view()).unwrap();
        let mut f = 0.0;
        for i in 0..m {
            f += (p[i] - obj.target_projection(i + 1, m)).powi(2);
            f += (d[i] - obj.target_distance(m)).powi(2);
        }
        prop_assert!((f - obj.value(x.view()).unwrap()).abs() < 1e-9 * (1.0 + f));
    }

    #[test]
    fn optimisation_reaches_targets(
        (m, q, pts) in (1usize..10, 1usize..5).prop_flat_map(|(m, q)| (
            Just(m), Just(q),
            proptest::collection::vec(-3.0f64..3.0, (m + 2) * q),
        )),
        c in prop_oneof![Just(0.0), 0.0f64..2.0],
        step in 0.1f64..=0.5,
    ) {
        let x = Array2::from_shape_vec((m + 2, q), pts).unwrap();
        let mut missing = vec![true; m + 2];
        missing[0] = false;
        missing[m + 1] = false;
        let params = Projection::builder().iterations(300).offset(c).tolerance(1e-12).step(step).build().unwrap();
        let (out, rep) = params.project_gaps(x.view(), &missing, &[0]).unwrap();
        let h = &rep.gaps[0].objective_history;
        for w in h.windows(2) {
            prop_assert!(w[1] <= w[0] * (1.0 + 1e-12) + 1e-20 * (1.0 + h[0]));
        }
        let obj = ProjectionObjective::new(x.row(0), x.row(m + 1), c).unwrap();
        let (p, d) = obj.decompose(out.slice(s![1..m + 1, ..])).unwrap();
        for i in 0..m {
            prop_assert!((p[i] - obj.target_projection(i + 1, m)).abs() < 1e-8);
            if q > 1 || obj.is_degenerate() {
                prop_assert!((d[i] - obj.target_distance(m)).abs() < 1e-8);
            }
        }
    }
}
