//! Generated gaits: round trips, cycles, resampling, flight phase. No data files needed.

mod common;
use idrppo::motion::cycles::{self, ContactParams, Side};
use idrppo::motion::generate::{self, GaitParams};
use idrppo::motion::prepare::{self, Interp};
use idrppo::motion::{amc, bvh, fk, Motion};
use ndarray::Array2;

#[test]
fn generated_layout_is_cmu_like() {
    let m = generate::walk(&GaitParams::walk()).unwrap();
    assert_eq!(m.n_channels(), 62);
    assert_eq!(m.n_frames(), 33 * 4);
    assert_eq!(
        &m.channel_names()[..7],
        &["root.TX", "root.TY", "root.TZ", "root.RX", "root.RY", "root.RZ", "lfemur.rx"]
    );
    assert_eq!(m.channel_names()[61], "rthumb.rz");
    let speed = GaitParams::walk().speed_mps();
    assert!((speed - 1.4 * 30.0 / 33.0).abs() < 1e-12);
    // Clavicles and fingers are constant, as in CMU 35.
    let (_, sel) = prepare::drop_constant_channels(m.data(), 1e-9).unwrap();
    let dropped: Vec<String> =
        sel.dropped().iter().map(|&c| m.channel_names()[c].clone()).collect();
    assert!(dropped.contains(&"lfingers.rx".to_string()), "{dropped:?}");
    assert!(dropped.iter().all(|d| d.contains("clavicle") || d.contains("fingers")), "{dropped:?}");
}

#[test]
fn generated_amc_and_bvh_round_trips_are_exact() {
    let mut p = GaitParams::walk();
    p.noise_deg = 0.5;
    let m = generate::walk(&p).unwrap();
    let text = amc::amc_string(&m).unwrap();
    let back = amc::parse_amc(&text, m.skeleton().unwrap(), m.fps(), "<memory>").unwrap();
    common::assert_exact(&m, &back);
    let b = bvh::acclaim_to_bvh(&m).unwrap();
    let text = bvh::bvh_string(&b).unwrap();
    let back = bvh::parse_bvh(&text, "<memory>", &bvh::BvhOptions::default()).unwrap();
    common::assert_exact(&b, &back);
    // And the BVH conversion keeps the joint positions.
    let pa = fk::joint_positions_mm(&m).unwrap();
    let pb = fk::joint_positions_mm(&back).unwrap();
    let skel = m.skeleton().unwrap();
    for (jb, joint) in back.skeleton().unwrap().joints().iter().enumerate() {
        let at = if joint.end_site {
            skel.joint_index(joint.name.trim_end_matches("_End")).unwrap()
        } else {
            skel.joints()[skel.joint_index(&joint.name).unwrap()].parent.unwrap_or(0)
        };
        for f in 0..m.n_frames() {
            for d in 0..3 {
                assert!((pa[[f, at, d]] - pb[[f, jb, d]]).abs() < 1e-6, "{}", joint.name);
            }
        }
    }
}

#[test]
fn cycle_cutting_finds_the_generated_cycle_length() {
    for p in [GaitParams::walk(), GaitParams::run()] {
        let mut p = p;
        p.n_cycles = 5;
        let m = generate::generate(&p).unwrap();
        for side in [Side::Left, Side::Right] {
            let c = cycles::find_contacts(&m, side, &ContactParams::default()).unwrap();
            assert!(c.len() >= 4, "{:?} {side:?}: contacts {c:?}", p.kind);
            for w in c.windows(2) {
                let len = w[1] - w[0];
                assert!((len - p.cycle_frames as f64).abs() < 1e-6, "{:?}: {c:?}", p.kind);
            }
            let cyc = cycles::cut_cycles(&m, &c, 40, Interp::Cubic).unwrap();
            assert_eq!(cyc.len(), c.len() - 1);
            // Every cycle of a periodic gait looks the same, apart from the forward root position.
            for k in 1..cyc.len() {
                for ((i, j), v) in cyc[k].data.indexed_iter() {
                    if j != 2 {
                        let d = (v - cyc[0].data[[i, j]]).abs();
                        assert!(
                            d < 1e-3,
                            "{:?} cycle {k} frame {i} channel {}: {d}",
                            p.kind,
                            m.channel_names()[j]
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn run_has_flight_phase_and_walk_has_none() {
    let w = generate::walk(&GaitParams::walk()).unwrap();
    let r = generate::run(&GaitParams::run()).unwrap();
    let hw = generate::foot_heights_mm(&w).unwrap();
    let hr = generate::foot_heights_mm(&r).unwrap();
    let low_w = hw.rows().into_iter().map(|r| r[0].min(r[1])).fold(f64::NEG_INFINITY, f64::max);
    let pen_w = hw.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(low_w < 15.0, "walk: the lower foot rises to {low_w} mm");
    assert!(pen_w > -15.0, "walk: a foot sinks to {pen_w} mm");
    let fw = generate::flight_frames(&w, 20.0).unwrap();
    assert!(fw.iter().all(|f| !f), "walk has no flight");
    let fr = generate::flight_frames(&r, 20.0).unwrap();
    let n_flight = fr.iter().filter(|f| **f).count();
    assert!(n_flight >= r.n_frames() / 10, "run flight frames: {n_flight} of {}", r.n_frames());
    let _ = hr;
}

#[test]
fn walk_run_pair_is_in_phase() {
    let (w, r) = generate::walk_run_pair(&GaitParams::walk(), &GaitParams::run()).unwrap();
    assert_eq!(w.n_frames(), r.n_frames());
    let cw = cycles::find_contacts(&w, Side::Left, &ContactParams::default()).unwrap();
    let cr = cycles::find_contacts(&r, Side::Left, &ContactParams::default()).unwrap();
    assert!(!cw.is_empty() && !cr.is_empty());
    // Contacts happen at nearly the same phase in both (same phase per frame by construction).
    let n = GaitParams::walk().cycle_frames as f64;
    let (pw, pr) = (cw[0].rem_euclid(n) / n, cr[0].rem_euclid(n) / n);
    let d = (pw - pr).abs().min(1.0 - (pw - pr).abs());
    assert!(d < 0.15, "phases {pw} {pr}");
    assert!(r.fps() > w.fps());
    // Deterministic and seed dependent.
    let mut p = GaitParams::walk();
    p.noise_deg = 1.0;
    let a = generate::walk(&p).unwrap();
    let b = generate::walk(&p).unwrap();
    assert_eq!(a, b);
    p.seed = 99;
    assert_ne!(a, generate::walk(&p).unwrap());
}

#[test]
fn resampling_preserves_a_sinusoid() {
    let n = 61;
    let f = |t: f64| (2.0 * std::f64::consts::PI * t / 30.0).sin() * 40.0;
    let data = Array2::from_shape_fn((n, 2), |(i, j)| if j == 0 { f(i as f64) } else { i as f64 });
    let m = Motion::new(data, vec!["a.rx".into(), "b.TX".into()], 30.0).unwrap();
    let up = prepare::resample_fps(&m, 120.0, Interp::Cubic).unwrap();
    assert_eq!(up.n_frames(), 241);
    for i in 0..up.n_frames() {
        let t = i as f64 / 4.0;
        assert!((up.data()[[i, 0]] - f(t)).abs() < 0.05, "t={t}");
        assert!((up.data()[[i, 1]] - t).abs() < 1e-9);
    }
    let lin = prepare::resample_fps(&m, 120.0, Interp::Linear).unwrap();
    for i in 0..lin.n_frames() {
        assert!((lin.data()[[i, 0]] - f(i as f64 / 4.0)).abs() < 0.3);
    }
    let down = cycles::resample_frames(m.data(), 31, Interp::Cubic).unwrap();
    for i in 0..31 {
        assert!((down[[i, 0]] - f(2.0 * i as f64)).abs() < 1e-9);
    }
}
