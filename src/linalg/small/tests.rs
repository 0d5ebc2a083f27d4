//! Tests of the small-matrix Cholesky (`super`): against faer, the SIMD tile this
//! processor runs (AVX-512 or AVX2 + FMA) against the portable one, failures.

use super::*;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt;
use faer::{MatMut, MatRef, Par};
use proptest::prelude::*;

/// A well-conditioned symmetric positive definite n x n matrix (column-major; it is
/// symmetric): `B B^T / n + I` for a pseudo-random B from `seed`.
fn spd(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut next = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let b: Vec<f64> = (0..n * n).map(|_| next()).collect();
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            let dot: f64 = (0..n).map(|p| b[i * n + p] * b[j * n + p]).sum();
            a[i + j * n] = dot / n as f64 + f64::from(i == j);
        }
    }
    a
}

/// faer's factor of `a` (lower triangle, zeros above).
fn faer_factor(a: &[f64], n: usize) -> Vec<f64> {
    let mut l = a.to_vec();
    let req = llt::factor::cholesky_in_place_scratch::<f64>(n, Par::Seq, Default::default());
    let mut buf = MemBuffer::new(req);
    llt::factor::cholesky_in_place(
        MatMut::from_column_major_slice_mut(&mut l, n, n),
        Default::default(),
        Par::Seq,
        MemStack::new(&mut buf),
        Default::default(),
    )
    .unwrap();
    lower_only(&l, n)
}

/// faer's inverse from the factor `l`, full matrix.
fn faer_inverse(l: &[f64], n: usize) -> Vec<f64> {
    let mut out = vec![0.0; n * n];
    let mut buf = MemBuffer::new(llt::inverse::inverse_scratch::<f64>(n, Par::Seq));
    llt::inverse::inverse(
        MatMut::from_column_major_slice_mut(&mut out, n, n),
        MatRef::from_column_major_slice(l, n, n),
        Par::Seq,
        MemStack::new(&mut buf),
    );
    mirror_lower(&mut out, n, 1.0);
    out
}

fn lower_only(a: &[f64], n: usize) -> Vec<f64> {
    let mut l = a.to_vec();
    for j in 0..n {
        l[j * n..j * n + j].fill(0.0);
    }
    l
}

/// max |x - y| / max |y|; infinite where an entry differs by NaN (a NaN or unwritten
/// entry must fail, and `f64::max` would skip it).
fn rel(x: &[f64], y: &[f64]) -> f64 {
    let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = |(a, b): (&f64, &f64)| {
        let d = (a - b).abs();
        if d.is_nan() {
            f64::INFINITY
        } else {
            d
        }
    };
    x.iter().zip(y).map(diff).fold(0.0f64, f64::max) / scale
}

/// Every implementation this processor runs.
fn isas() -> Vec<Isa> {
    let mut v = vec![Isa::Portable];
    if Isa::detect() != Isa::Portable {
        v.push(Isa::detect());
    }
    // The AVX2 tile on AVX-512 processors too (detection prefers AVX-512 there).
    #[cfg(target_arch = "x86_64")]
    if let Some(token) = Avx2Detected::detect() {
        if !v.contains(&Isa::Avx2(token)) {
            v.push(Isa::Avx2(token));
        }
    }
    v
}

/// Factor and inverse of `isa` against faer's at size n.
fn check_against_faer(isa: Isa, n: usize, seed: u64) -> std::result::Result<(), TestCaseError> {
    let a = spd(n, seed);
    let want = faer_factor(&a, n);
    let mut l = a.clone();
    // NaN above the diagonal: nothing may read it.
    for j in 0..n {
        l[j * n..j * n + j].fill(f64::NAN);
    }
    prop_assert!(factor(isa, &mut l, n), "{isa:?} n = {n}: factor failed");
    let got = lower_only(&l, n);
    let e = rel(&got, &want);
    prop_assert!(e <= 1e-12, "{isa:?} n = {n}: factor relative error {e:e}");
    let mut inv = vec![f64::NAN; n * n];
    inverse(isa, &l, n, &mut inv);
    let e = rel(&inv, &faer_inverse(&want, n));
    prop_assert!(e <= 1e-12, "{isa:?} n = {n}: inverse relative error {e:e}");
    Ok(())
}

/// Every n to 40, sizes around the tiles' shapes and a power of two, and the detected
/// tile's own limit and the size below it (the portable tile: the AVX-512 limit).
#[test]
fn every_size_to_the_threshold_matches_faer() {
    for isa in isas() {
        let lim = if isa == Isa::Portable { AVX512_MAX } else { isa.max_size() };
        let sizes = [47, 48, 49, 63, 64, 65, 97, 130, 131, 200, 255, 256, 257, 300];
        for n in (1..=40).chain(sizes.into_iter().filter(|&n| n < lim)).chain([lim - 1, lim]) {
            check_against_faer(isa, n, n as u64).unwrap();
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn random_sizes_match_faer(n in 1usize..=300, seed in 0u64..1000) {
        for isa in isas() {
            check_against_faer(isa, n, seed)?;
        }
    }
}

/// The SIMD tile computes what the portable one does, to rounding (fused multiply-adds).
#[test]
fn the_simd_paths_agree_with_the_portable_one() {
    let simd = Isa::detect();
    if simd == Isa::Portable {
        return;
    }
    for n in [3, 4, 5, 8, 9, 12, 13, 16, 17, 23, 24, 25, 37, 130, 211] {
        let a = spd(n, 7 + n as u64);
        let (mut lp, mut ls) = (a.clone(), a.clone());
        assert!(factor(Isa::Portable, &mut lp, n) && factor(simd, &mut ls, n));
        let (lp, ls) = (lower_only(&lp, n), lower_only(&ls, n));
        assert!(rel(&ls, &lp) <= 1e-13, "n = {n}: factor {:e}", rel(&ls, &lp));
        let (mut ip, mut is) = (vec![0.0; n * n], vec![0.0; n * n]);
        inverse(Isa::Portable, &lp, n, &mut ip);
        inverse(simd, &lp, n, &mut is);
        assert!(rel(&is, &ip) <= 1e-13, "n = {n}: inverse {:e}", rel(&is, &ip));
    }
}

/// An indefinite matrix, a NaN and an infinity in the lower triangle all fail, for a
/// bad entry in every block position.
#[test]
fn indefinite_and_non_finite_matrices_fail() {
    // 37: a short last block; 48: the last block full, two tiles, the last pivot failing.
    for (n, isa) in [37, 48].into_iter().flat_map(|n| isas().into_iter().map(move |i| (n, i))) {
        for k in [0, 5, 8, 20, 36, n - 1] {
            let mut a = spd(n, 3);
            a[k + k * n] = -1.0;
            assert!(!factor(isa, &mut a, n), "{isa:?}: indefinite at {k}");
            for bad in [f64::NAN, f64::INFINITY] {
                let mut a = spd(n, 3);
                a[n - 1 + k * n] = bad;
                assert!(!factor(isa, &mut a, n), "{isa:?}: {bad} at ({}, {k})", n - 1);
            }
        }
    }
}

/// A K^-1 K = I check independent of faer, at a size with a short last block and tile.
#[test]
fn the_inverse_inverts() {
    let n = 61;
    let a = spd(n, 11);
    for isa in isas() {
        let mut l = a.clone();
        assert!(factor(isa, &mut l, n));
        let mut inv = vec![0.0; n * n];
        inverse(isa, &l, n, &mut inv);
        for i in 0..n {
            for j in 0..n {
                let v: f64 = (0..n).map(|p| a[i + p * n] * inv[p + j * n]).sum();
                assert!((v - f64::from(i == j)).abs() < 1e-12, "{isa:?} ({i}, {j}): {v}");
            }
        }
    }
}

/// `alpha A^-1 - beta B B^T` against faer's inverse and the product summed directly, for
/// inner sizes 0 (no product), 1, 3 (the dynamics term's q) and 50 (the channels), sizes
/// with short last blocks and tiles, and a signed alpha and beta.
#[test]
fn the_inverse_minus_an_outer_product_matches_its_definition() {
    for isa in isas() {
        for (n, k) in [(1, 1), (9, 3), (25, 0), (37, 50), (61, 1), (130, 50), (129, 3)] {
            let a = spd(n, 5 + n as u64);
            let mut l = a.clone();
            assert!(factor(isa, &mut l, n));
            let b: Vec<f64> = (0..n * k).map(|i| ((i as f64) * 0.37).sin()).collect();
            let inv = faer_inverse(&lower_only(&l, n), n);
            for (alpha, beta) in [(25.0, 0.5), (-1.5, -2.0)] {
                let want: Vec<f64> = (0..n * n)
                    .map(|e| {
                        let (i, j) = (e % n, e / n);
                        let bb: f64 = (0..k).map(|p| b[i + p * n] * b[j + p * n]).sum();
                        alpha * inv[e] - beta * bb
                    })
                    .collect();
                let mut got = vec![f64::NAN; n * n];
                inverse_minus_outer(isa, &l, n, alpha, Some((&b, k, beta)), &mut got);
                let e = rel(&got, &want);
                assert!(e <= 1e-12, "{isa:?} n = {n}, k = {k}: relative error {e:e}");
                assert!(got.iter().enumerate().all(|(e, v)| *v == got[(e % n) * n + e / n]));
            }
        }
    }
}

/// The inverse reads no scratch entry it did not write: NaN left in the thread's scratch
/// (below the diagonal of W^T, where only the rows next to it are zeroed) changes nothing.
#[test]
fn the_inverse_reads_no_stale_scratch() {
    for isa in isas() {
        for n in [9, 61, 130] {
            let a = spd(n, 17);
            let mut l = a.clone();
            assert!(factor(isa, &mut l, n));
            let mut clean = vec![0.0; n * n];
            SCRATCH.with(|s| *s.borrow_mut() = vec![0.0; n * n]);
            inverse(isa, &l, n, &mut clean);
            SCRATCH.with(|s| *s.borrow_mut() = vec![f64::NAN; n * n]);
            let mut stale = vec![0.0; n * n];
            inverse(isa, &l, n, &mut stale);
            assert_eq!(rel(&stale, &clean), 0.0, "{isa:?} n = {n}");
        }
    }
}
