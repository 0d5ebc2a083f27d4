//! The root-path measurement behind the default of `idrppo::fill::RootPath`: real CMU
//! subject 35 walks (30 fps), whole-frame gaps of 15, 30 and 45 frames at seeded
//! positions, filled by `Filler` with the default model and each root path, and by the
//! spline. Prints the mean absolute joint-position error (each method's own root path),
//! the root-relative error and the root's horizontal error, mm, over the gap frames.
//!
//! ```text
//! cargo run --release --example root_path -- [GAPS_PER_TRIAL]
//! ```

use idrppo::fill::{FillMethod, Filler, Gaps, RootPath};
use idrppo::motion::fk::{joint_positions_mm, root_relative};
use idrppo::motion::generate::SplitMix64;
use idrppo::motion::{amc, asf, Motion};

type Res<T> = Result<T, Box<dyn std::error::Error>>;

fn errors(a: &Motion, b: &Motion, gap: std::ops::Range<usize>) -> Res<[f64; 3]> {
    let (pa, pb) = (joint_positions_mm(a)?, joint_positions_mm(b)?);
    let (ra, rb) = (root_relative(&pa), root_relative(&pb));
    let nj = pa.dim().1;
    let dist = |x: &ndarray::Array3<f64>, y: &ndarray::Array3<f64>, t: usize, j: usize| {
        (0..3).map(|k| (x[[t, j, k]] - y[[t, j, k]]).powi(2)).sum::<f64>().sqrt()
    };
    let mut e = [0.0; 3];
    for t in gap.clone() {
        for j in 0..nj {
            e[0] += dist(&pa, &pb, t, j) / nj as f64;
            e[1] += dist(&ra, &rb, t, j) / nj as f64;
        }
        let (dx, dz) = (pa[[t, 0, 0]] - pb[[t, 0, 0]], pa[[t, 0, 2]] - pb[[t, 0, 2]]);
        e[2] += (dx * dx + dz * dz).sqrt();
    }
    Ok(e.map(|v| v / gap.len() as f64))
}

fn main() -> Res<()> {
    let per: usize = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(2);
    let (Some(asf_path), Some(dir)) = (
        idrppo::shared::shared_path("data/mocap/cmu/35/35.asf"),
        idrppo::shared::shared_path("data/mocap/cmu/35/derived-30fps"),
    ) else {
        println!("shared CMU data not found (../shared/data/mocap/cmu/35)");
        return Ok(());
    };
    let skel = asf::read_asf(&asf_path)?;
    let methods: [(&str, Filler); 3] = [
        ("model + ModelVelocity", Filler::builder().root_path(RootPath::ModelVelocity).build()?),
        ("model + Interpolate", Filler::builder().root_path(RootPath::Interpolate).build()?),
        ("spline (every channel)", Filler::builder().method(FillMethod::Spline).build()?),
    ];
    let mut rng = SplitMix64::new(2021);
    for len in [15usize, 30, 45] {
        let mut sums = vec![[0.0; 3]; methods.len()];
        let mut count = 0;
        for trial in ["02", "05", "09", "13"] {
            let m = amc::read_amc(dir.join(format!("35_{trial}.30fps.amc")), &skel, 30.0)?;
            for _ in 0..per {
                let start = 4 + (rng.next_u64() as usize) % (m.n_frames() - 8 - len);
                let gaps = Gaps::single(m.n_frames(), start..start + len)?;
                for (k, (_, f)) in methods.iter().enumerate() {
                    let out = f.fill(&m, &gaps)?;
                    let e = errors(&out.motion, &m, start..start + len)?;
                    (0..3).for_each(|i| sums[k][i] += e[i]);
                }
                count += 1;
            }
        }
        for (k, (name, _)) in methods.iter().enumerate() {
            let [a, r, h] = sums[k].map(|v| v / count as f64);
            println!("L={len:>2} {name:<24} absolute {a:6.1}  root-relative {r:6.1}  root horizontal {h:6.1}  ({count} gaps)");
        }
    }
    Ok(())
}
