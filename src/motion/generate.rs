//! A parametric walking and running gait on a CMU-like skeleton built in code.
//!
//! The skeleton ([`cmu_skeleton`]) has the CMU bone names, `:bonedata` order and dof
//! layout (62 channels: root `TX TY TZ RX RY RZ`, then each bone's dofs), with rounded,
//! symmetric bone lengths of an adult (about 1.75 m tall); no shared data file is used.
//! The character walks along +Z, Y is up, lengths are in ASF units (56.444 mm).
//!
//! Every channel is a smooth periodic function of the gait phase φ (period
//! [`GaitParams::cycle_frames`] frames; φ = 0 is the start of the left foot's stance), so
//! a GP model can learn it: hips swing with a phase warp that gives the stance its
//! [`GaitParams::stance_fraction`], knees and ankles are sums of smooth periodic bumps,
//! the arms swing against the legs, the pelvis and spine twist and roll. The root height
//! is chosen from forward kinematics so that the lowest point of the feet touches the
//! ground (a low-order Fourier fit, so it stays smooth); a run adds a lift (two smooth bumps,
//! one between each pair of stances) of [`GaitParams::flight_height_m`], which gives a flight phase (both
//! feet off the ground). A walk has no flight phase. Optional Gaussian noise (degrees) on
//! the moving rotation channels comes from a built-in splitmix64 generator, so the output
//! depends only on the seed. Clavicle and finger channels are constant, as in CMU 35.

use std::f64::consts::PI;

use ndarray::Array2;

pub use super::cmu_skeleton::cmu_skeleton;
use super::fk::{compose_listed, euler_listed, mat_mul, rotation, transpose, Mat3};
use super::{Axis, Motion, Skeleton};
use crate::{Error, Result};

/// Millimetres per ASF length unit of the generated skeleton (CMU: 25.4 / 0.45).
pub const UNIT_MM: f64 = 25.4 / 0.45;

/// Walk or run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum GaitKind {
    /// Walking: no flight phase.
    Walk,
    /// Running: a flight phase between the stances.
    Run,
}

/// Parameters of a generated gait. Start from [`GaitParams::walk`] or [`GaitParams::run`].
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GaitParams {
    /// Walk or run.
    pub kind: GaitKind,
    /// Frames per second.
    pub fps: f64,
    /// Frames per gait cycle (two steps: left contact to left contact).
    pub cycle_frames: usize,
    /// Number of cycles to generate.
    pub n_cycles: usize,
    /// Distance travelled per cycle, metres (speed = stride·fps / cycle_frames).
    pub stride_m: f64,
    /// Fraction of the cycle each foot is on the ground (walk > 0.5, run < 0.5).
    pub stance_fraction: f64,
    /// Hip flexion amplitude in degrees; `None` derives it from the stride so the stance
    /// foot moves little.
    pub hip_amplitude_deg: Option<f64>,
    /// Knee flexion at heel strike (degrees).
    pub knee_base_deg: f64,
    /// Extra knee flexion in early stance (degrees).
    pub knee_stance_deg: f64,
    /// Extra knee flexion in swing (degrees).
    pub knee_swing_deg: f64,
    /// Ankle flexion amplitude (degrees).
    pub ankle_deg: f64,
    /// Arm swing amplitude at the shoulder (degrees).
    pub arm_swing_deg: f64,
    /// Elbow flexion (degrees).
    pub elbow_deg: f64,
    /// Pelvis twist amplitude (degrees); the thorax counter-rotates by half.
    pub twist_deg: f64,
    /// Forward lean of the trunk (degrees).
    pub lean_deg: f64,
    /// Run only: lift of the root between stances (metres); sets the flight phase.
    pub flight_height_m: f64,
    /// Standard deviation of Gaussian noise added to moving rotation channels (degrees).
    pub noise_deg: f64,
    /// Seed of the noise generator.
    pub seed: u64,
    /// Phase of frame 0 in cycles (0 = left stance starts).
    pub phase: f64,
}

impl GaitParams {
    /// A walk at 30 fps, 33 frames per cycle (1.1 s), 1.4 m per cycle (1.27 m/s), 4 cycles.
    pub fn walk() -> GaitParams {
        GaitParams {
            kind: GaitKind::Walk,
            fps: 30.0,
            cycle_frames: 33,
            n_cycles: 4,
            stride_m: 1.4,
            stance_fraction: 0.6,
            hip_amplitude_deg: None,
            knee_base_deg: 5.0,
            knee_stance_deg: 12.0,
            knee_swing_deg: 55.0,
            ankle_deg: 10.0,
            arm_swing_deg: 18.0,
            elbow_deg: 20.0,
            twist_deg: 5.0,
            lean_deg: 3.0,
            flight_height_m: 0.0,
            noise_deg: 0.0,
            seed: 1,
            phase: 0.0,
        }
    }
    /// A run at 30 fps, 21 frames per cycle (0.7 s), 2.3 m per cycle (3.3 m/s), 4 cycles.
    pub fn run() -> GaitParams {
        GaitParams {
            kind: GaitKind::Run,
            fps: 30.0,
            cycle_frames: 21,
            n_cycles: 4,
            stride_m: 2.3,
            stance_fraction: 0.36,
            hip_amplitude_deg: None,
            knee_base_deg: 15.0,
            knee_stance_deg: 25.0,
            knee_swing_deg: 95.0,
            ankle_deg: 15.0,
            arm_swing_deg: 30.0,
            elbow_deg: 80.0,
            twist_deg: 7.0,
            lean_deg: 8.0,
            flight_height_m: 0.08,
            noise_deg: 0.0,
            seed: 2,
            phase: 0.0,
        }
    }
    /// Speed in m/s.
    pub fn speed_mps(&self) -> f64 {
        self.stride_m * self.fps / self.cycle_frames as f64
    }
    /// Set the stride so the gait has this speed (m/s).
    pub fn with_speed(mut self, speed_mps: f64) -> GaitParams {
        self.stride_m = speed_mps * self.cycle_frames as f64 / self.fps;
        self
    }
    fn validate(&self) -> Result<()> {
        let bad = |name: &'static str, value: String, reason: &'static str| {
            Err(Error::InvalidParameter { name, value, reason })
        };
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return bad("fps", self.fps.to_string(), "must be finite and positive");
        }
        if self.cycle_frames < 4 {
            return bad("cycle_frames", self.cycle_frames.to_string(), "must be at least 4");
        }
        if self.n_cycles == 0 {
            return bad("n_cycles", "0".into(), "must be at least 1");
        }
        if self.cycle_frames.checked_mul(self.n_cycles).is_none_or(|n| n > super::MAX_FRAMES) {
            let value = format!("{} x {}", self.cycle_frames, self.n_cycles);
            return bad("cycle_frames x n_cycles", value, "must be at most motion::MAX_FRAMES");
        }
        if !(self.stride_m.is_finite() && self.stride_m >= 0.0 && self.stride_m < 4.0) {
            return bad("stride_m", self.stride_m.to_string(), "must be in [0, 4) metres");
        }
        if !(self.stance_fraction > 0.2 && self.stance_fraction < 0.8) {
            return bad(
                "stance_fraction",
                self.stance_fraction.to_string(),
                "must be in (0.2, 0.8)",
            );
        }
        let all = [
            self.knee_base_deg,
            self.knee_stance_deg,
            self.knee_swing_deg,
            self.ankle_deg,
            self.arm_swing_deg,
            self.elbow_deg,
            self.twist_deg,
            self.lean_deg,
            self.flight_height_m,
            self.noise_deg,
            self.phase,
            self.hip_amplitude_deg.unwrap_or(0.0),
        ];
        if all.iter().any(|v| !v.is_finite()) {
            return bad("gait amplitude", format!("{all:?}"), "must be finite");
        }
        if self.noise_deg < 0.0 || self.flight_height_m < 0.0 {
            return bad(
                "noise_deg / flight_height_m",
                format!("{} / {}", self.noise_deg, self.flight_height_m),
                "must not be negative",
            );
        }
        Ok(())
    }
}

/// Small deterministic PRNG (splitmix64).
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Standard normal (Box–Muller).
    pub fn next_normal(&mut self) -> f64 {
        let u1 = 1.0 - self.next_f64();
        let u2 = self.next_f64();
        (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
    }
}

/// Smooth periodic bump centred at `c` (cycles), width set by `kappa`; 1 at the centre.
fn bump(phi: f64, c: f64, kappa: f64) -> f64 {
    (kappa * ((2.0 * PI * (phi - c)).cos() - 1.0)).exp()
}

/// Phase warp with w(0) = 0, w(s) = 0.5, w(1) = 1, smooth and monotone.
fn warp(phi: f64, s: f64) -> f64 {
    let beta = (0.5 - s) * 2.0 * PI / (1.0 - (2.0 * PI * s).cos());
    phi + beta * (1.0 - (2.0 * PI * phi).cos()) / (2.0 * PI)
}

/// Acclaim dof values (in the joint's dof order) for a wanted local rotation
/// Q = C·M·C⁻¹ of a bone with three rotation dofs `rx ry rz`.
fn dofs_for_local(axis: [f64; 3], q: &Mat3) -> [f64; 3] {
    let c = compose_listed(&[(Axis::Z, axis[2]), (Axis::Y, axis[1]), (Axis::X, axis[0])]);
    let m = mat_mul(&mat_mul(&transpose(&c), q), &c);
    let [rz, ry, rx] = euler_listed(&m, [Axis::Z, Axis::Y, Axis::X]);
    [rx, ry, rz]
}

/// Noise-free channel values at phase φ (root TY = 0, TZ = 0).
fn pose(params: &GaitParams, skel: &Skeleton, phi: f64, hip_amp: f64) -> Vec<f64> {
    let mut row = vec![0.0; skel.n_channels()];
    let mut col = vec![0usize; skel.n_joints()];
    let mut c = 0;
    for (i, j) in skel.joints().iter().enumerate() {
        col[i] = c;
        c += j.channels.len();
    }
    let mut set = |name: &str, values: &[f64]| {
        if let Some(i) = skel.joint_index(name) {
            for (k, v) in values.iter().enumerate().take(skel.joints()[i].channels.len()) {
                row[col[i] + k] = *v;
            }
        }
    };
    let s = params.stance_fraction;
    let tau = 2.0 * PI;
    let run = params.kind == GaitKind::Run;
    // Root: lateral sway, pitch (lean + bob), yaw twist, roll.
    let sway = 0.02 * 1000.0 / UNIT_MM * (tau * phi).sin();
    set(
        "root",
        &[
            if run { 0.3 * sway } else { sway },
            0.0,
            0.0,
            params.lean_deg + 1.5 * (2.0 * tau * phi).cos(),
            params.twist_deg * (tau * phi).sin(),
            -3.0 * (tau * phi).sin(),
        ],
    );
    for (side, offset, sign) in [("l", 0.0, 1.0), ("r", 0.5, -1.0)] {
        let p = (phi + offset).rem_euclid(1.0);
        let w = warp(p, s);
        let hip = -params.lean_deg - hip_amp * (tau * w).cos();
        let knee = params.knee_base_deg
            + params.knee_stance_deg * bump(p, 0.2 * s, 10.0)
            + params.knee_swing_deg * bump(p, s + 0.32 * (1.0 - s), 5.0 + 4.0 * s);
        let ankle = -5.0 + params.ankle_deg * ((tau * (w - 0.1)).sin() - 0.6 * bump(p, s, 12.0));
        set(
            &format!("{side}femur"),
            &[hip, 2.0 * sign * (tau * p).sin(), sign * (3.0 + 2.0 * (tau * p).cos())],
        );
        set(&format!("{side}tibia"), &[knee]);
        set(&format!("{side}foot"), &[ankle, sign * (-5.0 + 2.0 * (tau * w).sin())]);
        set(&format!("{side}toes"), &[8.0 * bump(p, s, 10.0)]);
        // Arms swing against the leg of the same side.
        let swing = params.arm_swing_deg * (tau * w).cos();
        let q = mat_mul(&rotation(Axis::X, swing), &rotation(Axis::Z, -sign * 82.0));
        let axis = [180.0, -30.0 * sign, -90.0 * sign];
        set(&format!("{side}humerus"), &dofs_for_local(axis, &q));
        let elbow = params.elbow_deg + 0.3 * params.arm_swing_deg * (1.0 + (tau * w).cos());
        set(&format!("{side}radius"), &[elbow]);
        set(&format!("{side}wrist"), &[sign * (5.0 + 3.0 * (tau * w).sin())]);
        set(
            &format!("{side}hand"),
            &[-20.0 + 4.0 * (tau * w).cos(), sign * (20.0 + 3.0 * (tau * w).sin())],
        );
        set(&format!("{side}fingers"), &[7.125]);
        set(
            &format!("{side}thumb"),
            &[5.0 + 2.0 * (tau * w).cos(), sign * (30.0 + 2.0 * (tau * w).sin())],
        );
        set(&format!("{side}clavicle"), &[0.0, 0.0]);
    }
    let twist = params.twist_deg * (tau * phi).sin();
    let roll = (tau * phi).sin();
    let bob = (2.0 * tau * phi).cos();
    set("lowerback", &[5.0 + 1.5 * bob, -0.3 * twist, 1.5 * roll]);
    set("upperback", &[0.5 + 0.8 * bob, -0.3 * twist, 1.0 * roll]);
    set("thorax", &[-3.0 + 0.5 * bob, -0.4 * twist, 0.5 * roll]);
    set("lowerneck", &[-10.0 - params.lean_deg - 1.0 * bob, 0.2 * twist, -roll]);
    set("upperneck", &[12.0 - 0.8 * bob, 0.2 * twist, -roll]);
    set("head", &[5.0 - 0.5 * bob, 0.1 * twist, -0.5 * roll]);
    row
}

/// Lowest point of each foot (ankle, ball and toe tip) above the ground y = 0, in mm:
/// frames × 2 (left, right). Works for any Acclaim skeleton with CMU bone names.
pub fn foot_heights_mm(motion: &Motion) -> Result<Array2<f64>> {
    let skel = motion
        .skeleton()
        .ok_or(Error::NotAvailable("foot heights need a motion with a skeleton"))?;
    let idx = |names: [&str; 3]| -> Result<Vec<usize>> {
        names
            .iter()
            .map(|n| {
                skel.joint_index(n).ok_or(Error::NotAvailable("skeleton lacks CMU foot bones"))
            })
            .collect()
    };
    let left = idx(["ltibia", "lfoot", "ltoes"])?;
    let right = idx(["rtibia", "rfoot", "rtoes"])?;
    let p = super::fk::joint_positions_mm(motion)?;
    Ok(Array2::from_shape_fn((motion.n_frames(), 2), |(f, s)| {
        let js = if s == 0 { &left } else { &right };
        js.iter().map(|&j| p[[f, j, 1]]).fold(f64::INFINITY, f64::min)
    }))
}

/// Frames where both feet (every point of each: ankle, ball and toe tip) are more than
/// `threshold_mm` above the ground y = 0: [`crate::eval::flight_frames`] with the floor at 0.
pub fn flight_frames(motion: &Motion, threshold_mm: f64) -> Result<Vec<bool>> {
    let skel = motion
        .skeleton()
        .ok_or(Error::NotAvailable("flight frames need a motion with a skeleton"))?;
    let feet = ["ltibia", "lfoot", "ltoes", "rtibia", "rfoot", "rtoes"]
        .iter()
        .map(|n| skel.joint_index(n).ok_or(Error::NotAvailable("skeleton lacks CMU foot bones")))
        .collect::<Result<Vec<usize>>>()?;
    let p = super::fk::joint_positions_mm(motion)?;
    let cfg = crate::eval::FootContact {
        height_threshold: threshold_mm,
        floor: Some(0.0),
        ..crate::eval::FootContact::default()
    };
    crate::eval::flight_frames(p.view(), &feet, &cfg)
}

/// A truncated Fourier series through equally spaced samples of one period, as a function
/// of the phase in cycles.
fn fourier_fit(y: &[f64], harmonics: usize) -> impl Fn(f64) -> f64 {
    let n = y.len().max(1) as f64;
    let mean = y.iter().sum::<f64>() / n;
    let coef: Vec<(f64, f64)> = (1..=harmonics)
        .map(|k| {
            let (mut a, mut b) = (0.0, 0.0);
            for (j, v) in y.iter().enumerate() {
                let ang = 2.0 * PI * k as f64 * j as f64 / n;
                a += v * ang.cos();
                b += v * ang.sin();
            }
            (a * 2.0 / n, b * 2.0 / n)
        })
        .collect();
    move |x: f64| {
        mean + coef
            .iter()
            .enumerate()
            .map(|(k, (a, b))| {
                let ang = 2.0 * PI * (k + 1) as f64 * x;
                a * ang.cos() + b * ang.sin()
            })
            .sum::<f64>()
    }
}

/// The forward root motion within a cycle (minus its linear trend) that keeps the lower
/// (stance) ankle still, as a low-order Fourier fit over the cycle phase.
fn forward_fit(
    params: &GaitParams,
    skel: &Skeleton,
    h: ndarray::ArrayView2<'_, f64>,
    pos: ndarray::ArrayView3<'_, f64>,
    harmonics: usize,
) -> impl Fn(f64) -> f64 {
    let s = params.stance_fraction;
    let n_cyc = params.cycle_frames;
    let stride_units = params.stride_m * 1000.0 / UNIT_MM;
    let ankles = [skel.joint_index("ltibia").unwrap_or(0), skel.joint_index("rtibia").unwrap_or(0)];
    let mut steps = Vec::with_capacity(n_cyc);
    for j in 0..n_cyc {
        let k = (j + 1) % n_cyc;
        let lower = if h[[j, 0]] + h[[k, 0]] <= h[[j, 1]] + h[[k, 1]] { 0 } else { 1 };
        let x = j as f64 / n_cyc as f64;
        let in_flight = params.kind == GaitKind::Run && {
            let p = (params.phase + x).rem_euclid(0.5);
            p > s - 0.5 / n_cyc as f64 && p < 0.5
        };
        let d = -(pos[[k, ankles[lower], 2]] - pos[[j, ankles[lower], 2]]);
        steps.push(if in_flight || d <= 0.0 { f64::NAN } else { d });
    }
    let known: Vec<f64> = steps.iter().copied().filter(|v| v.is_finite()).collect();
    let mean_known =
        if known.is_empty() { 1.0 } else { known.iter().sum::<f64>() / known.len() as f64 };
    let steps: Vec<f64> =
        steps.iter().map(|v| if v.is_finite() { *v } else { mean_known }).collect();
    let total: f64 = steps.iter().sum();
    let scale = if total > 0.0 { stride_units / total } else { 0.0 };
    // Cumulative forward position within the cycle minus its linear trend.
    let mut acc = 0.0;
    let mut periodic = Vec::with_capacity(n_cyc);
    for (j, d) in steps.iter().enumerate() {
        periodic.push(acc - stride_units * j as f64 / n_cyc as f64);
        acc += d * scale;
    }
    fourier_fit(&periodic, harmonics)
}

/// Generate a gait.
pub fn generate(params: &GaitParams) -> Result<Motion> {
    params.validate()?;
    let skel = cmu_skeleton();
    let s = params.stance_fraction;
    let n_cyc = params.cycle_frames;
    let leg_m = (7.5 + 7.95) * UNIT_MM / 1000.0;
    let hip_amp = params.hip_amplitude_deg.unwrap_or_else(|| {
        (params.stride_m * s / (2.0 * leg_m)).clamp(0.0, 0.9).asin().to_degrees()
    });
    // One cycle of noise-free poses, then the root height from FK.
    let phases: Vec<f64> = (0..n_cyc).map(|j| params.phase + j as f64 / n_cyc as f64).collect();
    let mut cycle = Array2::<f64>::zeros((n_cyc, skel.n_channels()));
    for (j, &phi) in phases.iter().enumerate() {
        let row = pose(params, &skel, phi, hip_amp);
        cycle.row_mut(j).assign(&ndarray::ArrayView1::from(&row[..]));
    }
    let probe = Motion::with_skeleton(cycle.clone(), skel.clone(), params.fps)?;
    let h = foot_heights_mm(&probe)?;
    // Root height that puts the lower foot on the ground, and forward root motion that
    // keeps the lower (stance) ankle still; both smoothed by a low-order Fourier fit.
    let need: Vec<f64> = h.rows().into_iter().map(|r| -r[0].min(r[1]) / UNIT_MM).collect();
    let harmonics = 5.min((n_cyc - 1) / 2);
    let ty_fit = fourier_fit(&need, harmonics);
    let pos = super::fk::joint_positions(&probe)?;
    let stride_units = params.stride_m * 1000.0 / UNIT_MM;
    let tz_fit = forward_fit(params, &skel, h.view(), pos.view(), harmonics);
    let lift_units = params.flight_height_m * 1000.0 / UNIT_MM;
    let n = n_cyc * params.n_cycles;
    let mut data = Array2::<f64>::zeros((n, skel.n_channels()));
    let mut rng = SplitMix64::new(params.seed);
    // Channels that stay constant (clavicles, fingers) get no noise.
    let layout = skel.channel_layout();
    let noisy: Vec<bool> = layout
        .iter()
        .map(|&(ji, c)| {
            let name = &skel.joints()[ji].name;
            c.is_rotation() && !name.ends_with("clavicle") && !name.ends_with("fingers")
        })
        .collect();
    for t in 0..n {
        let j = t % n_cyc;
        let x = j as f64 / n_cyc as f64;
        let mut row = cycle.row(j).to_owned();
        let mut ty = ty_fit(x);
        if params.kind == GaitKind::Run {
            let phi = params.phase + x;
            let c = 0.5 * (s + 0.5);
            ty += lift_units * (bump(phi, c, 12.0) + bump(phi, c + 0.5, 12.0));
        }
        row[1] = ty;
        row[2] = stride_units * (t / n_cyc) as f64 + stride_units * x + tz_fit(x);
        if params.noise_deg > 0.0 {
            for (k, v) in row.iter_mut().enumerate() {
                if noisy[k] {
                    *v += params.noise_deg * rng.next_normal();
                }
            }
        }
        data.row_mut(t).assign(&row);
    }
    Motion::with_skeleton(data, skel, params.fps)
}

/// A walk ([`GaitParams::walk`] with changes).
pub fn walk(params: &GaitParams) -> Result<Motion> {
    let mut p = params.clone();
    p.kind = GaitKind::Walk;
    generate(&p)
}

/// A run ([`GaitParams::run`] with changes).
pub fn run(params: &GaitParams) -> Result<Motion> {
    let mut p = params.clone();
    p.kind = GaitKind::Run;
    generate(&p)
}

/// A walk and a run with the same number of frames, frame by frame at the same phase:
/// frame t of both is at phase `walk.phase + t / walk.cycle_frames`. The run takes the
/// walk's `cycle_frames`, `n_cycles` and `phase`, and keeps its own cycle duration
/// (`run.cycle_frames / run.fps` seconds) by changing its frame rate accordingly.
pub fn walk_run_pair(
    walk_params: &GaitParams,
    run_params: &GaitParams,
) -> Result<(Motion, Motion)> {
    walk_params.validate()?;
    run_params.validate()?;
    let w = walk(walk_params)?;
    let mut rp = run_params.clone();
    let run_cycle_s = run_params.cycle_frames as f64 / run_params.fps;
    rp.cycle_frames = walk_params.cycle_frames;
    rp.n_cycles = walk_params.n_cycles;
    rp.phase = walk_params.phase;
    rp.fps = rp.cycle_frames as f64 / run_cycle_s;
    let r = run(&rp)?;
    Ok((w, r))
}
