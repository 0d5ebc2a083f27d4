//! Monotone alignment of a sequence of latent points to a latent path (dynamic
//! programming): the input's phase read through the model rather than from its foot
//! contacts.
//!
//! For points z_0..z_{M-1} and a path X (one segment of training frames in time order),
//! the alignment a(0..M) minimises `sum_t ||z_t - X[a(t)]||^2` over index sequences with
//! steps a(t+1) - a(t) in {0, 1, 2} (the input up to twice as fast as the path, or
//! stalling for one frame), never two stalls in a row, with a free start and end. A
//! cyclic path (a whole gait cycle) may step from its last frames on to its first:
//! indices advance modulo its length n, and a step is counted on the unrolled cycle, so
//! on a cyclic path of one or two frames a step of n returns to the same frame a whole
//! cycle on and is no stall. Several segments: the path stays in one (it never steps
//! across a boundary), the one of least cost, the first on a tie.
//!
//! Cost: O(M n Q) time for an n-frame segment of width Q; memory one byte per state
//! (two states per path frame and input frame: 2 M n bytes), refused beyond
//! [`MAX_ALIGNMENT_CELLS`] input x path frames before anything is allocated.

use ndarray::{s, ArrayView2};

use crate::error::{check_input, Error, Result};
use crate::gidrm::training::segment_ranges;

/// The most input x path frames (M n) of one segment's alignment: its predecessor table
/// then holds 200 MB (2 bytes per input x path frame), its time some seconds.
pub(crate) const MAX_ALIGNMENT_CELLS: usize = 100_000_000;

/// A state's predecessor in the table, one byte: `2 step + s` for the state one input
/// frame earlier at path frame a(t) - step (modulo n when cyclic; step 0 a stall), whose
/// last step was a stall when s = 1. `NONE`: no admissible predecessor.
const NONE: u8 = u8::MAX;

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
/// As [`check`] and [`check_size`]; [`Error::TooFewFrames`] when a path that is not
/// cyclic is too short for the input (M > 2n: at most every other step a stall).
pub(crate) fn align_segment(
    z: ArrayView2<'_, f64>,
    path: ArrayView2<'_, f64>,
    cyclic: bool,
) -> Result<Alignment> {
    check(z, path)?;
    check_size(z.nrows(), path.nrows())?;
    best_in_segment(z, path, cyclic).ok_or(Error::TooFewFrames {
        what: "latent path frames for the input (it may stall only every other frame: align \
               with cyclic = true or a shorter input)",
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
    let mut next = vec![f64::INFINITY; states];
    let mut back = vec![NONE; m * states];
    let advance = |i: usize, step: usize| -> Option<usize> {
        let j = i + step;
        if cyclic {
            Some(j % n)
        } else {
            (j < n).then_some(j)
        }
    };
    for t in 1..m {
        next.fill(f64::INFINITY);
        let from = &mut back[t * states..(t + 1) * states];
        for i in 0..n {
            for s in 0..2 {
                let c = cost[2 * i + s];
                if !c.is_finite() {
                    continue;
                }
                let mut relax = |to: usize, step: usize| {
                    if c < next[to] {
                        next[to] = c;
                        from[to] = (2 * step + s) as u8;
                    }
                };
                if s == 0 {
                    relax(2 * i + 1, 0);
                }
                for step in [1, 2] {
                    if let Some(j) = advance(i, step) {
                        relax(2 * j, step);
                    }
                }
            }
        }
        for (k, c) in next.iter_mut().enumerate() {
            *c += dist(t, k / 2);
        }
        std::mem::swap(&mut cost, &mut next);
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
        let i = state / 2;
        frames[t] = i;
        if t > 0 {
            let code = back[t * states + state];
            debug_assert_ne!(code, NONE, "a reached state without a predecessor");
            let (step, s) = (usize::from(code / 2), usize::from(code % 2));
            state = 2 * ((i + 2 * n - step) % n) + s;
        }
    }
    Some(Alignment { frames, cost: best })
}

/// The best alignment of `z` to the path `path` of segments starting at
/// `segment_starts` (rows of `path`, as `segment_ranges` takes them: 0 first, strictly
/// increasing), each cyclic or not: the least-cost one of [`align_segment`] on each
/// segment, the first on a tie, indices into `path`.
///
/// # Errors
/// As [`check`]; [`Error::InvalidMask`] for a bad start list; [`check_size`] on the
/// longest segment; [`Error::TooFewFrames`] when no segment admits the input (not
/// cyclic, each shorter than M / 2), naming the longest segment's length.
pub(crate) fn align(
    z: ArrayView2<'_, f64>,
    path: ArrayView2<'_, f64>,
    segment_starts: &[usize],
    cyclic: bool,
) -> Result<Alignment> {
    check(z, path)?;
    let ranges = segment_ranges(path.nrows(), segment_starts)?;
    let longest = ranges.iter().map(|(a, b)| b - a).max().unwrap_or(0);
    check_size(z.nrows(), longest)?;
    let mut best: Option<Alignment> = None;
    for (a, b) in ranges {
        let Some(mut found) = best_in_segment(z, path.slice(s![a..b, ..]), cyclic) else {
            continue;
        };
        if best.as_ref().is_none_or(|kept| found.cost < kept.cost) {
            found.frames.iter_mut().for_each(|f| *f += a);
            best = Some(found);
        }
    }
    best.ok_or(Error::TooFewFrames {
        what: "latent path frames in a segment for the input (it may stall only every other \
               frame: align with cyclic = true or a shorter input)",
        needed: z.nrows().div_ceil(2),
        got: longest,
    })
}

/// Both non-empty, of one width, finite and within the input magnitude (the squared
/// distances must not overflow).
///
/// # Errors
/// [`Error::TooFewFrames`] for no point or an empty path, [`Error::Shape`] when their
/// widths differ, [`Error::NonFinite`] for a non-finite value ("latent points to align",
/// "latent path to align to"), [`Error::InvalidParameter`] for one beyond 1e150.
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
    check_input("latent points to align", z)?;
    check_input("latent path to align to", path)
}

/// The size guard of one segment's alignment (`m` input frames, `n` path frames),
/// before its table is allocated.
///
/// # Errors
/// [`Error::TooLarge`] when m n exceeds [`MAX_ALIGNMENT_CELLS`].
fn check_size(m: usize, n: usize) -> Result<()> {
    let budget = MAX_ALIGNMENT_CELLS / n.max(1);
    if m > budget {
        return Err(Error::TooLarge {
            what: format!(
                "alignment of the input poses to a latent path segment of {n} frames (at most \
                 {MAX_ALIGNMENT_CELLS} input x path frames, 2 bytes each)"
            ),
            frames: m,
            budget,
            fix: "align the input in shorter pieces (a few gait cycles each), or fit the model \
                  on shorter training segments",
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
    /// or two frames a step of n lands where a stall does and is no stall, so the frames
    /// do not tell the steps: not checked).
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

        /// Several segments (random lengths, sometimes a copy of one appended, which
        /// ties with it exactly): the cost is the least over the segments of the brute
        /// force, every frame lies in one segment, the first of least cost, and the
        /// frames attain the cost there.
        #[test]
        fn segments_take_the_first_best_one(
            m in 1usize..6,
            lens in proptest::collection::vec(1usize..5, 1..4),
            copy in proptest::option::of(any::<proptest::sample::Index>()),
            q in 1usize..3,
            cyclic in any::<bool>(),
            seed in proptest::collection::vec(-3.0f64..3.0, 40),
        ) {
            let z = small(m, q, seed[..m * q].to_vec());
            let mut values = seed[10..].iter().copied();
            let mut segs: Vec<Array2<f64>> =
                lens.iter().map(|&n| small(n, q, values.by_ref().take(n * q).collect())).collect();
            if let Some(k) = copy {
                segs.push(segs[k.index(segs.len())].clone());
            }
            let views: Vec<_> = segs.iter().map(|a| a.view()).collect();
            let path = ndarray::concatenate(ndarray::Axis(0), &views).unwrap();
            let starts: Vec<usize> = segs
                .iter()
                .scan(0, |at, a| {
                    *at += a.nrows();
                    Some(*at - a.nrows())
                })
                .collect();
            let brute: Vec<f64> = segs.iter().map(|a| brute_force(&z, a, cyclic)).collect();
            let want = brute.iter().copied().fold(f64::INFINITY, f64::min);
            let found = align(z.view(), path.view(), &starts, cyclic);
            if want == f64::INFINITY {
                let longest = lens.iter().copied().max().unwrap();
                prop_assert!(
                    matches!(found, Err(Error::TooFewFrames { got, .. }) if got == longest),
                    "{:?}", found
                );
                return Ok(());
            }
            let found = found.unwrap();
            prop_assert!((found.cost - want).abs() < 1e-9, "dp {} brute {}", found.cost, want);
            let k = starts.iter().rposition(|&s| s <= found.frames[0]).unwrap();
            let (a, b) = (starts[k], starts[k] + segs[k].nrows());
            prop_assert!(found.frames.iter().all(|&f| (a..b).contains(&f)), "{:?}", found);
            let first = brute.iter().position(|&c| c == want).unwrap();
            prop_assert_eq!(k, first, "brute costs {:?}", brute);
            let local: Vec<usize> = found.frames.iter().map(|f| f - a).collect();
            let again = cost_of(&z, &segs[k], &local, cyclic);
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
        // Over the boundary the whole path follows at no cost; in segments the second
        // one wins (stalling at its first frame, cost 8^2), the first costs over 200.
        let over = small(4, 1, vec![2.0, 10.0, 11.0, 12.0]);
        let a = align(over.view(), path.view(), &[0, 3], false).unwrap();
        assert_eq!((a.frames.as_slice(), a.cost), (&[3, 3, 4, 5][..], 64.0));
        let whole = align(over.view(), path.view(), &[0], false).unwrap();
        assert_eq!((whole.frames.as_slice(), whole.cost), (&[2, 3, 4, 5][..], 0.0));
        for bad in [&[0, 6][..], &[3], &[], &[0, 3, 3]] {
            let got = align(z.view(), path.view(), bad, false);
            assert!(
                matches!(&got, Err(Error::InvalidMask(m)) if m.contains("segment starts")),
                "{bad:?}: {got:?}"
            );
        }
        // Not cyclic and too short in every segment: the longest segment is named.
        let long = small(9, 1, vec![0.0; 9]);
        assert!(matches!(
            align(long.view(), path.view(), &[0, 2], false),
            Err(Error::TooFewFrames { needed: 5, got: 4, .. })
        ));
        assert_eq!(align(long.view(), path.view(), &[0, 2], true).unwrap().frames.len(), 9);
    }

    /// A segment too large for the table is refused before it is allocated, naming
    /// the longest segment and the most input frames it takes.
    #[test]
    fn too_large_is_refused_before_allocating() {
        let path = Array2::<f64>::zeros((10_000, 1));
        let z = Array2::<f64>::zeros((20_000, 1));
        let refused = |r: Result<Alignment>, n: usize| {
            let budget = MAX_ALIGNMENT_CELLS / n;
            matches!(r, Err(Error::TooLarge { frames: 20_000, budget: b, .. }) if b == budget)
        };
        assert!(refused(align_segment(z.view(), path.view(), true), 10_000));
        assert!(refused(align(z.view(), path.view(), &[0, 5], false), 9_995));
        assert!(check_size(MAX_ALIGNMENT_CELLS / 10_000, 10_000).is_ok());
        assert!(check_size(MAX_ALIGNMENT_CELLS / 10_000 + 1, 10_000).is_err());
    }

    /// Empty points, an empty path, differing widths, non-finite and huge values are
    /// refused by name.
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
            align(wide.view(), path.view(), &[0], true),
            Err(Error::Shape { what: "latent points to align", .. })
        ));
        let mut nan = Array2::<f64>::zeros((4, 2));
        nan[[3, 1]] = f64::NAN;
        assert!(matches!(
            align(nan.view(), path.view(), &[0], false),
            Err(Error::NonFinite { what: "latent points to align", row: 3, col: 1 })
        ));
        assert!(matches!(
            align_segment(path.view(), nan.view(), true),
            Err(Error::NonFinite { what: "latent path to align to", row: 3, col: 1 })
        ));
        let mut huge = Array2::<f64>::zeros((2, 2));
        huge[[0, 0]] = 1e200;
        assert!(matches!(
            align(huge.view(), path.view(), &[0], true),
            Err(Error::InvalidParameter { name: "latent points to align", .. })
        ));
    }
}
