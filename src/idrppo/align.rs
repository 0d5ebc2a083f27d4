//! Monotone alignment of a sequence of latent points to a latent path (dynamic
//! programming): the input's phase read through the model rather than from its foot
//! contacts.
//!
//! For points z_0..z_{M-1} and a path X (one segment of training frames in time order),
//! the alignment a(0..M) minimises `sum_t ||z_t - X[a(t)]||^2` over index sequences with
//! steps a(t+1) - a(t) in {0, 1, 2} (the input up to twice as fast as the path, or
//! stalling for one frame), never two stalls in a row, with a free start and end. A
//! cyclic path (a whole gait cycle) may step from its last frames on to its first:
//! indices advance modulo its length. Several segments: the path stays in one (it never
//! steps across a boundary), the one of least cost, the first on a tie.

use ndarray::ArrayView2;

use crate::error::{Error, Result};

/// An alignment: the path frame of every input point, and its total squared distance.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Alignment {
    /// a(t): the path row of input point t (rows of the whole path).
    pub frames: Vec<usize>,
    /// `sum_t ||z_t - X[a(t)]||^2`.
    pub cost: f64,
}

/// The best alignment of `z` (M x Q) to one path segment `path` (n x Q); indices local
/// to the segment.
///
/// # Errors
/// As [`check`]; [`Error::TooFewFrames`] when a path that is not cyclic is too short
/// for the input (M > 2n: at most every other step a stall).
pub(crate) fn align_segment(
    z: ArrayView2<'_, f64>,
    path: ArrayView2<'_, f64>,
    cyclic: bool,
) -> Result<Alignment> {
    check(z, path)?;
    best_in_segment(z, path, cyclic).ok_or(Error::TooFewFrames {
        what: "latent path frames for the input (it may stall only every other frame)",
        needed: z.nrows().div_ceil(2),
        got: path.nrows(),
    })
}

/// [`align_segment`] on checked input; `None` without an admissible alignment.
fn best_in_segment(
    z: ArrayView2<'_, f64>,
    path: ArrayView2<'_, f64>,
    cyclic: bool,
) -> Option<Alignment> {
    let (m, n) = (z.nrows(), path.nrows());
    let dist = |t: usize, i: usize| -> f64 {
        z.row(t).iter().zip(path.row(i)).map(|(a, b)| (a - b) * (a - b)).sum()
    };
    // State i * 2 + s: at path frame i, s = 1 when the last step was a stall.
    let states = 2 * n;
    let mut cost: Vec<f64> =
        (0..states).map(|k| if k % 2 == 0 { dist(0, k / 2) } else { f64::INFINITY }).collect();
    let mut back = vec![usize::MAX; m * states];
    let advance = |i: usize, step: usize| -> Option<usize> {
        let j = i + step;
        if cyclic {
            Some(j % n)
        } else {
            (j < n).then_some(j)
        }
    };
    for t in 1..m {
        let mut next = vec![f64::INFINITY; states];
        for i in 0..n {
            for s in 0..2 {
                let c = cost[2 * i + s];
                if !c.is_finite() {
                    continue;
                }
                let mut relax = |to: usize| {
                    if c < next[to] {
                        next[to] = c;
                        back[t * states + to] = 2 * i + s;
                    }
                };
                if s == 0 {
                    relax(2 * i + 1);
                }
                for step in [1, 2] {
                    if let Some(j) = advance(i, step) {
                        relax(2 * j);
                    }
                }
            }
        }
        for (k, c) in next.iter_mut().enumerate() {
            *c += dist(t, k / 2);
        }
        cost = next;
    }
    let (mut state, best) = cost
        .iter()
        .copied()
        .enumerate()
        .fold((0, f64::INFINITY), |(bk, bc), (k, c)| if c < bc { (k, c) } else { (bk, bc) });
    if best == f64::INFINITY {
        return None;
    }
    let mut frames = vec![0; m];
    for t in (0..m).rev() {
        frames[t] = state / 2;
        if t > 0 {
            state = back[t * states + state];
        }
    }
    Some(Alignment { frames, cost: best })
}

/// The best alignment of `z` to the path `path` of segments starting at
/// `segment_starts` (rows of `path`; empty or without 0: 0 is a start), each cyclic or
/// not: the least-cost one of [`align_segment`] on each segment, indices into `path`.
///
/// # Errors
/// As [`check`]; [`Error::InvalidParameter`] for a start beyond the path.
pub(crate) fn align(
    z: ArrayView2<'_, f64>,
    path: ArrayView2<'_, f64>,
    segment_starts: &[usize],
    cyclic: bool,
) -> Result<Alignment> {
    check(z, path)?;
    let mut best: Option<Alignment> = None;
    let n = path.nrows();
    for (a, b) in segments(segment_starts, n)? {
        let Some(mut found) = best_in_segment(z, path.slice(ndarray::s![a..b, ..]), cyclic) else {
            continue;
        };
        if best.as_ref().is_none_or(|b| found.cost < b.cost) {
            found.frames.iter_mut().for_each(|f| *f += a);
            best = Some(found);
        }
    }
    best.ok_or(Error::TooFewFrames {
        what: "latent path frames in a segment for the input (it may stall only every other frame)",
        needed: z.nrows().div_ceil(2),
        got: n,
    })
}

/// The row ranges (start, end) of the segments of an `n`-row path starting at
/// `starts` (0 a start whether listed or not), in order.
///
/// # Errors
/// [`Error::InvalidParameter`] for a start beyond the path.
pub(crate) fn segments(starts: &[usize], n: usize) -> Result<Vec<(usize, usize)>> {
    if let Some(&s) = starts.iter().find(|&&s| s >= n && s > 0) {
        return Err(Error::InvalidParameter {
            name: "segment_starts",
            value: s.to_string(),
            reason: "a segment start must be a row of the latent path",
        });
    }
    let mut starts: Vec<usize> = std::iter::once(0).chain(starts.iter().copied()).collect();
    starts.sort_unstable();
    starts.dedup();
    let ends = starts.iter().skip(1).copied().chain(std::iter::once(n));
    Ok(starts.iter().copied().zip(ends).collect())
}

/// Both non-empty, of one width.
///
/// # Errors
/// [`Error::TooFewFrames`] for no point or an empty path, [`Error::Shape`] when their
/// widths differ.
fn check(z: ArrayView2<'_, f64>, path: ArrayView2<'_, f64>) -> Result<()> {
    if z.nrows() == 0 {
        return Err(Error::TooFewFrames { what: "poses to align", needed: 1, got: 0 });
    }
    if path.nrows() == 0 {
        return Err(Error::TooFewFrames { what: "latent path to align to", needed: 1, got: 0 });
    }
    if z.ncols() != path.ncols() {
        return Err(Error::Shape {
            what: "latent points to align",
            expected: format!("M x {} (the latent path's width)", path.ncols()),
            got: format!("{}x{}", z.nrows(), z.ncols()),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;
    use proptest::prelude::*;

    /// Every admissible index sequence of `m` points on an `n`-frame path, by brute
    /// force: the least cost.
    fn brute_force(z: &Array2<f64>, path: &Array2<f64>, cyclic: bool) -> f64 {
        let (m, n) = (z.nrows(), path.nrows());
        let dist = |t: usize, i: usize| -> f64 {
            z.row(t).iter().zip(path.row(i)).map(|(a, b)| (a - b) * (a - b)).sum()
        };
        let mut best = f64::INFINITY;
        for start in 0..n {
            for code in 0..3usize.pow(m as u32 - 1) {
                let (mut i, mut c, mut last, mut ok) = (start, dist(0, start), 1, true);
                let mut code = code;
                for t in 1..m {
                    let step = code % 3;
                    code /= 3;
                    if step == 0 && last == 0 || !cyclic && i + step >= n {
                        ok = false;
                        break;
                    }
                    i = (i + step) % n;
                    c += dist(t, i);
                    last = step;
                }
                if ok {
                    best = best.min(c);
                }
            }
        }
        best
    }

    /// The cost of `frames` and that its steps are admissible (on a cyclic path of one
    /// or two frames a step of 1 or 2 may land where a stall does: not checked).
    fn cost_of(z: &Array2<f64>, path: &Array2<f64>, frames: &[usize], cyclic: bool) -> f64 {
        let n = path.nrows();
        let mut last = 1;
        for w in frames.windows(2).filter(|_| !cyclic || n > 2) {
            let step = if cyclic { (w[1] + n - w[0]) % n } else { w[1].wrapping_sub(w[0]) };
            assert!(step <= 2, "step {step} in {frames:?}");
            assert!(!(step == 0 && last == 0), "two stalls in {frames:?}");
            last = step;
        }
        frames
            .iter()
            .enumerate()
            .map(|(t, &i)| (&z.row(t) - &path.row(i)).mapv(|v| v * v).sum())
            .sum()
    }

    fn small(rows: usize, cols: usize, values: Vec<f64>) -> Array2<f64> {
        Array2::from_shape_vec((rows, cols), values).unwrap()
    }

    proptest! {
        /// The DP's cost is the brute force's least cost, and its frames attain it.
        #[test]
        fn the_dp_is_the_exact_optimum(
            m in 1usize..6,
            n in 1usize..6,
            q in 1usize..3,
            cyclic in any::<bool>(),
            seed in proptest::collection::vec(-3.0f64..3.0, 60),
        ) {
            let z = small(m, q, seed[..m * q].to_vec());
            let path = small(n, q, seed[30..30 + n * q].to_vec());
            let want = brute_force(&z, &path, cyclic);
            let found = align_segment(z.view(), path.view(), cyclic);
            if want == f64::INFINITY {
                let refused = matches!(found, Err(Error::TooFewFrames { .. }));
                prop_assert!(!cyclic && m > 2 * n && refused, "{:?}", found);
                return Ok(());
            }
            let found = found.unwrap();
            prop_assert!((found.cost - want).abs() < 1e-9, "dp {} brute {}", found.cost, want);
            prop_assert_eq!(found.frames.len(), m);
            let again = cost_of(&z, &path, &found.frames, cyclic);
            prop_assert!((again - found.cost).abs() < 1e-9);
        }
    }

    /// A path and points that follow it at another speed: twice as fast steps by 2;
    /// a stall is taken where the points dwell, but never twice running (the cost pays
    /// for it instead); the wrap moves on past the last frame only when cyclic.
    #[test]
    fn hand_made_paths() {
        let path = small(6, 1, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        let fast = small(3, 1, vec![0.0, 2.0, 4.0]);
        assert_eq!(align_segment(fast.view(), path.view(), false).unwrap().frames, [0, 2, 4]);
        let dwell = small(4, 1, vec![1.0, 1.0, 1.0, 2.0]);
        let a = align_segment(dwell.view(), path.view(), false).unwrap();
        assert!(a.frames == [0, 1, 1, 2] || a.frames == [1, 1, 2, 2], "{a:?}");
        assert!((a.cost - 1.0).abs() < 1e-12);
        let around = small(4, 1, vec![4.0, 5.0, 0.0, 1.0]);
        let cyc = align_segment(around.view(), path.view(), true).unwrap();
        assert_eq!((cyc.frames.as_slice(), cyc.cost), (&[4, 5, 0, 1][..], 0.0));
        assert!(align_segment(around.view(), path.view(), false).unwrap().cost > 1.0);
    }

    /// Segments: the path stays in the better one and never steps across a boundary
    /// (the points run over the boundary of two segments, yet the alignment stays).
    #[test]
    fn segments_are_never_crossed() {
        let path = small(6, 1, vec![0.0, 1.0, 2.0, 10.0, 11.0, 12.0]);
        let z = small(3, 1, vec![11.0, 12.0, 13.0]);
        let a = align(z.view(), path.view(), &[0, 3], false).unwrap();
        assert_eq!(a.frames, [4, 5, 5]);
        let over = small(4, 1, vec![1.0, 2.0, 10.0, 11.0]);
        let a = align(over.view(), path.view(), &[3], false).unwrap();
        assert!(a.frames.iter().all(|&f| f < 3) || a.frames.iter().all(|&f| f >= 3), "{a:?}");
        let whole = align(over.view(), path.view(), &[], false).unwrap();
        assert_eq!(whole.frames, [1, 2, 3, 4]);
        assert!(matches!(
            align(z.view(), path.view(), &[6], false),
            Err(Error::InvalidParameter { name: "segment_starts", .. })
        ));
    }

    /// Empty points, an empty path and differing widths are refused by name.
    #[test]
    fn bad_input_is_named() {
        let path = small(3, 2, vec![0.0; 6]);
        let none = Array2::<f64>::zeros((0, 2));
        assert!(matches!(
            align_segment(none.view(), path.view(), true),
            Err(Error::TooFewFrames { what: "poses to align", .. })
        ));
        assert!(matches!(
            align_segment(path.view(), none.view(), true),
            Err(Error::TooFewFrames { what: "latent path to align to", .. })
        ));
        let wide = Array2::<f64>::zeros((2, 3));
        assert!(matches!(
            align(wide.view(), path.view(), &[], true),
            Err(Error::Shape { what: "latent points to align", .. })
        ));
    }
}
