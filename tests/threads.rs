//! Thread-count independence: a fill with several windows, and the gap-filling protocol,
//! give the same data, reports (but for the seconds) and progress with one thread as
//! with two.

use idrppo::fill::{AutoFill, FillMethod, Filled, Filler, Gaps, Window};
use idrppo::motion::generate::{walk, GaitParams};
use idrppo::motion::Motion;
use idrppo::observer::Progress;
use idrppo::{Idrppo, Iterations};

fn generated_walk(cycles: usize) -> Motion {
    let mut p = GaitParams::walk();
    p.n_cycles = cycles;
    p.noise_deg = 0.2;
    walk(&p).unwrap()
}

fn quick() -> Idrppo {
    Idrppo::improved()
        .latent_learning(Iterations::new(4, 8))
        .refit(Iterations::new(2, 8))
        .build()
        .unwrap()
}

/// Fill with `threads`, recording every progress report.
fn fill(
    method: FillMethod,
    threads: usize,
    motion: &Motion,
    gaps: &Gaps,
) -> (Filled, Vec<Progress>) {
    let filler = Filler::builder()
        .method(method)
        .window(Window::Seconds(1.0))
        .threads(threads)
        .build()
        .unwrap();
    let mut seen = Vec::new();
    let filled = filler.fill_with(motion, gaps, &mut |p: &Progress| seen.push(*p)).unwrap();
    (filled, seen)
}

fn assert_same(a: &(Filled, Vec<Progress>), b: &(Filled, Vec<Progress>)) {
    assert_eq!(a.0.motion.data(), b.0.motion.data(), "filled data differ");
    assert_eq!(a.0.sd, b.0.sd, "sd differs");
    assert_eq!(a.1, b.1, "progress differs");
    assert_eq!(a.0.report.gaps.len(), b.0.report.gaps.len());
    for (x, y) in a.0.report.gaps.iter().zip(&b.0.report.gaps) {
        assert_eq!((&x.gap, x.method, &x.window), (&y.gap, y.method, &y.window));
        assert_eq!((x.iterations, x.objective), (y.iterations, y.objective));
        assert_eq!(x.auto, y.auto);
    }
}

#[test]
fn model_fill_is_the_same_with_one_and_two_threads() {
    let m = generated_walk(6);
    let n = m.n_frames();
    let gaps = Gaps::new(n, &[30..36, n / 2..n / 2 + 5, n - 40..n - 34]).unwrap();
    let one = fill(FillMethod::Model(quick()), 1, &m, &gaps);
    let mut windows: Vec<_> = one.0.report.gaps.iter().map(|g| g.window.start).collect();
    windows.dedup();
    assert!(windows.len() >= 2, "the test needs several windows: {windows:?}");
    let two = fill(FillMethod::Model(quick()), 2, &m, &gaps);
    assert_same(&one, &two);
    let all = fill(FillMethod::Model(quick()), 0, &m, &gaps);
    assert_same(&one, &all);
}

#[test]
fn auto_fill_is_the_same_with_one_and_two_threads() {
    let m = generated_walk(6);
    let n = m.n_frames();
    let gaps = Gaps::new(n, &[30..36, n - 40..n - 34]).unwrap();
    let auto = || FillMethod::Auto(AutoFill::builder().model(quick()).seed(7).build().unwrap());
    let one = fill(auto(), 1, &m, &gaps);
    let two = fill(auto(), 2, &m, &gaps);
    assert_same(&one, &two);
}

#[test]
fn the_gapfill_protocol_is_the_same_with_one_and_two_threads() {
    use idrppo::eval::protocol::{run_gapfill_threads, GapMethod, GapfillOptions, Take};
    let takes: Vec<Take> = (0..2)
        .map(|k| {
            let mut p = GaitParams::walk();
            p.n_cycles = 2;
            p.seed = 11 + k;
            Take { name: format!("walk{k}"), motion: walk(&p).unwrap() }
        })
        .collect();
    let options = GapfillOptions {
        lengths: vec![5, 15],
        gaps_per_length: 3,
        methods: vec![GapMethod::Linear, GapMethod::Spline],
        ..GapfillOptions::default()
    };
    let run = |threads: usize| {
        let mut seen = Vec::new();
        let mut r = run_gapfill_threads(&takes, &options, threads, &mut |s| {
            seen.push((s.gap.index, s.method))
        })
        .unwrap();
        r.scores.iter_mut().for_each(|s| s.seconds = 0.0);
        (r, seen)
    };
    let (one, seen1) = run(1);
    let (two, seen2) = run(2);
    assert_eq!(one.scores.len(), 2 * 6);
    assert_eq!(one.scores, two.scores);
    assert_eq!(one.skipped, two.skipped);
    assert_eq!(one.failures.len(), two.failures.len());
    assert_eq!(seen1, seen2);
}
