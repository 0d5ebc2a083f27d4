//! The auto fill method against its two candidates on real CMU walks: subject 35
//! (30 fps takes) and subject 07 (120 fps, filled at the 30 fps working rate). Seeded
//! whole-frame gaps of 5, 15 and 30 frames at 30 fps (x4 at 120 fps), filled by the
//! spline, the improved model (`Filler` default) and `FillMethod::Auto` (default
//! settings). Prints the mean absolute joint-position error, mm, over the gap frames
//! (honest root: each method fills the root's path itself) and what auto chose.
//!
//! ```text
//! cargo run --release --example auto_check -- [GAPS_PER_TAKE_AND_LENGTH]
//! ```

use idrppo::eval::metrics::mean_joint_error;
use idrppo::fill::{AutoFill, FillMethod, Filler, Gaps, MethodUsed};
use idrppo::motion::fk::joint_positions_mm;
use idrppo::motion::generate::SplitMix64;
use idrppo::motion::{amc, asf, Motion};

type Res<T> = Result<T, Box<dyn std::error::Error>>;

fn error_mm(filled: &Motion, truth: &Motion, gaps: &Gaps) -> Res<f64> {
    let (p, t) = (joint_positions_mm(filled)?, joint_positions_mm(truth)?);
    Ok(mean_joint_error(p.view(), t.view(), Some(&gaps.mask()))?)
}

fn main() -> Res<()> {
    let per: usize = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(3);
    let takes: [(&str, &str, &[&str], f64); 2] = [
        (
            "35",
            "35/35.asf",
            &[
                "35/derived-30fps/35_02.30fps.amc",
                "35/derived-30fps/35_05.30fps.amc",
                "35/derived-30fps/35_09.30fps.amc",
            ],
            30.0,
        ),
        ("07", "07/07.asf", &["07/07_01.amc"], 120.0),
    ];
    let auto5 = AutoFill::builder().simulations(5).build()?;
    let methods = [
        ("spline", Filler::builder().method(FillMethod::Spline).build()?),
        ("linear", Filler::builder().method(FillMethod::Linear).build()?),
        ("model", Filler::builder().build()?),
        ("auto", Filler::builder().method(FillMethod::Auto(AutoFill::default())).build()?),
        ("auto(5 sims)", Filler::builder().method(FillMethod::Auto(auto5)).build()?),
    ];
    println!("mean absolute joint error, mm (auto: 3 simulated gaps per gap, the default)");
    println!("subject  len@30fps  gaps   spline   linear    model     auto  auto(5)   auto chose (spline/blend/model)");
    for (subject, skel, files, fps) in takes {
        let Some(skel) = idrppo::shared::shared_path(&format!("data/mocap/cmu/{skel}")) else {
            println!("{subject}: shared CMU data not found");
            continue;
        };
        let skel = asf::read_asf(&skel)?;
        let scale = (fps / 30.0).round() as usize;
        let mut rng = SplitMix64::new(2026);
        let motions: Vec<Motion> = files
            .iter()
            .filter_map(|f| idrppo::shared::shared_path(&format!("data/mocap/cmu/{f}")))
            .map(|p| amc::read_amc(p, &skel, fps))
            .collect::<Result<_, _>>()?;
        for len in [5usize, 15, 30] {
            let (mut sums, mut count, mut chose) = ([0.0; 5], 0, [0; 3]);
            for m in &motions {
                for _ in 0..per {
                    let l = len * scale;
                    let start =
                        10 * scale + (rng.next_u64() as usize) % (m.n_frames() - 20 * scale - l);
                    let gaps = Gaps::single(m.n_frames(), start..start + l)?;
                    for (k, (_, f)) in methods.iter().enumerate() {
                        let out = f.fill(m, &gaps)?;
                        sums[k] += error_mm(&out.motion, m, &gaps)?;
                        if k == 3 {
                            chose[match out.report.gaps[0].method {
                                MethodUsed::Spline => 0,
                                MethodUsed::Blend => 1,
                                _ => 2,
                            }] += 1;
                        }
                    }
                    count += 1;
                }
            }
            let [s, l, md, a, a5] = sums.map(|v| v / count as f64);
            let c = chose.map(|v| v.to_string()).join("/");
            println!("{subject:>7}  {len:>9}  {count:>4}  {s:7.1}  {l:7.1}  {md:7.1}  {a:7.1}  {a5:7.1}   {c}");
        }
    }
    Ok(())
}
