//! Criterion bench of the whole IDRPPO pipeline: a generated 132-frame walk (54 modelled
//! channels) with a 30-frame gap and a paired run, steps 1-4 with the default schedule,
//! IDRPPO and the IDRNPPO ablation; and the default Motion-level fill of three gaps on one
//! and two threads.
//!
//! `cargo bench --bench pipeline`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use idrppo::fill::ChannelSelection;
use idrppo::idrppo::GapPlacement;
use idrppo::motion::generate::{walk_run_pair, GaitParams};
use idrppo::{Idrppo, TrainingSet};

fn bench_pipeline(c: &mut Criterion) {
    let mut wp = GaitParams::walk();
    wp.noise_deg = 0.3;
    wp.seed = 7;
    let (walk, run) = walk_run_pair(&wp, &GaitParams::run()).unwrap();
    // The moving channels without the root's horizontal translation.
    let pose = |m: &idrppo::motion::Motion| {
        ChannelSelection::moving(m, 1e-9).unwrap().without_root_translation(m).select(m).unwrap()
    };
    let (y1, y2) = (pose(&walk), pose(&run));
    let missing: Vec<bool> = (0..y1.nrows()).map(|t| (50..80).contains(&t)).collect();
    let data = TrainingSet::new(y1).with_missing(missing);
    let mut group = c.benchmark_group("pipeline");
    group.sample_size(10);
    for (name, placement) in [
        ("idrppo/N132_gap30_paired", GapPlacement::default()),
        ("idrnppo/N132_gap30_paired", GapPlacement::None),
    ] {
        let cfg = Idrppo::builder().gap_placement(placement).build().unwrap();
        group.bench_function(name, |b| {
            b.iter(|| black_box(cfg.fit(&data, Some(y2.view())).unwrap().predict().len()))
        });
    }
    group.finish();
}

/// A Motion-level fill of three 1-second gaps in a generated 40-s, 120-fps walk (three
/// windows of the default fill), on one thread and on two.
fn bench_fill(c: &mut Criterion) {
    use idrppo::fill::{Filler, Gaps};
    let params = GaitParams {
        fps: 120.0,
        cycle_frames: 132,
        n_cycles: 37,
        noise_deg: 0.3,
        ..GaitParams::walk()
    };
    let motion = idrppo::motion::generate::walk(&params).unwrap();
    let n = motion.n_frames();
    let ranges: Vec<_> = [1, 2, 3].iter().map(|k| k * n / 4..k * n / 4 + 120).collect();
    let gaps = Gaps::new(n, &ranges).unwrap();
    let mut group = c.benchmark_group("fill");
    group.sample_size(10);
    for threads in [1usize, 2] {
        let filler = Filler::builder().threads(threads).build().unwrap();
        group.bench_function(format!("three_1s_gaps/threads/{threads}"), |b| {
            b.iter(|| black_box(filler.fill(&motion, &gaps).unwrap().report.gaps.len()))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_pipeline, bench_fill);
criterion_main!(benches);
