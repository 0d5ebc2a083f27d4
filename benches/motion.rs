//! Motion parsing and forward-kinematics throughput (frames per second), on the largest
//! shared CMU AMC file, or on a generated walk when the shared data is missing.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use idrppo::motion::generate::{self, GaitParams};
use idrppo::motion::{amc, asf, bvh, fk};

fn data() -> (String, idrppo::motion::Skeleton, String, String) {
    let shared = idrppo::shared::shared_path("data/mocap/cmu/16/16_15.amc")
        .zip(idrppo::shared::shared_path("data/mocap/cmu/16/16.asf"));
    if let Some((amc_path, asf_path)) = shared {
        let skel = asf::read_asf(&asf_path).expect("16.asf");
        let text = std::fs::read_to_string(&amc_path).expect("16_15.amc");
        let bvh_text = idrppo::shared::shared_path("data/mocap/cmu/16/16_15.bvh")
            .map(|p| std::fs::read_to_string(p).expect("16_15.bvh"))
            .unwrap_or_default();
        return ("16_15".into(), skel, text, bvh_text);
    }
    let mut p = GaitParams::walk();
    p.n_cycles = 15;
    let m = generate::walk(&p).expect("generated walk");
    let text = amc::amc_string(&m).expect("amc");
    let bvh_text = bvh::bvh_string(&m).expect("bvh");
    ("generated".into(), m.skeleton().unwrap().clone(), text, bvh_text)
}

fn bench(c: &mut Criterion) {
    let (label, skel, amc_text, bvh_text) = data();
    let motion = amc::parse_amc(&amc_text, &skel, 120.0, "bench.amc").expect("parse");
    let n = motion.n_frames() as u64;
    let mut g = c.benchmark_group("motion");
    g.throughput(Throughput::Elements(n));
    g.bench_function(format!("parse_amc/{label}"), |b| {
        b.iter(|| amc::parse_amc(black_box(&amc_text), &skel, 120.0, "bench.amc").unwrap())
    });
    if !bvh_text.is_empty() {
        g.bench_function(format!("parse_bvh/{label}"), |b| {
            b.iter(|| {
                bvh::parse_bvh(black_box(&bvh_text), "bench.bvh", &Default::default()).unwrap()
            })
        });
    }
    g.bench_function(format!("fk/{label}"), |b| {
        b.iter(|| fk::joint_positions_mm(black_box(&motion)).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
