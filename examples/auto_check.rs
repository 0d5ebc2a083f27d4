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
//!
//! With the default 3 gaps per take and length (takes 35_02, 35_05, 35_09 and 07_01;
//! 5 minutes on two shared cores at load 1-2, 2026-12-15, branch `quality`):
//!
//! ```text
//! subject  len@30fps  gaps   spline   linear    model     auto  auto(5)   auto chose linear/spline/blend/model/ends (fallbacks)
//!      35          5     9      6.2     14.1     10.4      6.2      6.2   0/8/1/0/0 (0)
//!      35         15     9     28.1     54.4     19.4     16.4     18.0   0/1/7/0/1 (0)
//!      35         30     9     82.4    105.1     27.9     29.3     29.3   0/0/1/8/0 (8)
//!      07          5     3      6.3     16.3     14.2      6.3      6.3   0/3/0/0/0 (0)
//!      07         15     3     41.7     86.4     28.3     60.9     60.9   0/2/1/0/0 (0)
//!      07         30     3    152.2    185.6     93.6     94.0     94.0   0/0/0/3/0 (3)
//! ```
//!
//! (Subject 07 here is filled at its 120 fps input rate: at 15 frames one of the three
//! gaps went to the blend and lost badly to the spline, a miss of the validation on
//! 3 gaps that the 30 fps protocol of docs/results.md section 1.4 does not show.)
//!
//! These takes are short (3-3.5 s), so a 30-frame gap leaves no room for a simulated
//! gap with context on both sides: those gaps go to the model by the fallback.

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
    println!("mean absolute joint error, mm (auto: the defaults, 3 simulated gaps per gap, 6 up to 0.34 s)");
    println!("subject  len@30fps  gaps   spline   linear    model     auto  auto(5)   auto chose linear/spline/blend/model/ends (fallbacks)");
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
            let (mut sums, mut count, mut chose) = ([0.0; 5], 0, [0; 6]);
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
                            let r = &out.report.gaps[0];
                            chose[match r.method {
                                MethodUsed::Linear => 0,
                                MethodUsed::Spline => 1,
                                MethodUsed::Blend => 2,
                                MethodUsed::Model => 3,
                                MethodUsed::ModelMatchedEnds | MethodUsed::ModelLinearMean => 4,
                            }] += 1;
                            chose[5] += usize::from(r.auto.as_ref().is_some_and(|a| a.fallback));
                        }
                    }
                    count += 1;
                }
            }
            let [s, l, md, a, a5] = sums.map(|v| v / count as f64);
            let [li, sp, bl, mo, en, fb] = chose;
            let c = format!("{li}/{sp}/{bl}/{mo}/{en} ({fb})");
            println!("{subject:>7}  {len:>9}  {count:>4}  {s:7.1}  {l:7.1}  {md:7.1}  {a:7.1}  {a5:7.1}   {c}");
        }
    }
    Ok(())
}
