//! Forward kinematics: world joint positions per frame.
//!
//! * Acclaim (ASF/AMC), as in Lawrence's `acclaim2xyz.m`: C = rotation of the bone's
//!   `axis` (applied in its order token, first letter first: `XYZ` gives Rz·Ry·Rx);
//!   M = the frame's dof rotations composed the same way (first listed applied first;
//!   missing dofs are 0); R_world(bone) = R_world(parent)·C·M·C⁻¹;
//!   end(bone) = end(parent) + R_world(bone)·(length·direction). The root is at
//!   `position` + (TX, TY, TZ) with rotation `orientation` + (RX, RY, RZ) in its `axis`
//!   order. Positions are bone **ends**; the root's is the root position.
//! * BVH: joint = parent + R_world(parent)·OFFSET, R_world = R_world(parent)·R_local,
//!   R_local composed in listed channel order (R = R_first·R_second·R_third). A root with
//!   position channels sits at those values (the root OFFSET is not added). Positions are
//!   joint **starts**; end sites are included as joints.
//!
//! Y is up. [`joint_positions`] returns file units, [`joint_positions_mm`] millimetres.

use ndarray::{Array3, ArrayView1};

use super::{Axis, Channel, Convention, Joint, Motion, Skeleton};
use crate::{Error, Result};

/// A 3×3 rotation matrix, row-major.
pub type Mat3 = [[f64; 3]; 3];

/// The identity.
pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Rotation by `deg` degrees about `axis` (right-handed, column vectors).
pub fn rotation(axis: Axis, deg: f64) -> Mat3 {
    let (s, c) = deg.to_radians().sin_cos();
    match axis {
        Axis::X => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        Axis::Y => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        Axis::Z => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
    }
}

/// Matrix product a·b.
pub fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    r
}

/// Transpose (the inverse of a rotation).
pub fn transpose(a: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[j][i];
        }
    }
    r
}

/// a·v.
pub fn mat_vec(a: &Mat3, v: &[f64; 3]) -> [f64; 3] {
    [
        a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
        a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
        a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2],
    ]
}

/// Acclaim composition: rotations applied in the given order, first applied first
/// (`[(X, a), (Y, b), (Z, c)]` gives Rz(c)·Ry(b)·Rx(a)).
pub fn compose_applied_first(rotations: &[(Axis, f64)]) -> Mat3 {
    rotations.iter().fold(IDENTITY, |acc, &(ax, d)| mat_mul(&rotation(ax, d), &acc))
}

/// BVH composition: rotations multiplied in listed order (`[(Z, a), (X, b), (Y, c)]`
/// gives Rz(a)·Rx(b)·Ry(c)).
pub fn compose_listed(rotations: &[(Axis, f64)]) -> Mat3 {
    rotations.iter().fold(IDENTITY, |acc, &(ax, d)| mat_mul(&acc, &rotation(ax, d)))
}

/// Euler angles (degrees) with R = R_a(θ1)·R_b(θ2)·R_c(θ3) for three distinct axes
/// `order = [a, b, c]` (BVH channel order). Inverse of [`compose_listed`] away from gimbal lock.
pub fn euler_listed(r: &Mat3, order: [Axis; 3]) -> [f64; 3] {
    let (i, j, k) = (order[0].index(), order[1].index(), order[2].index());
    let even = matches!((i, j, k), (0, 1, 2) | (1, 2, 0) | (2, 0, 1));
    let s = if even { 1.0 } else { -1.0 };
    let b = (s * r[i][k]).clamp(-1.0, 1.0).asin();
    let a = (-s * r[j][k]).atan2(r[k][k]);
    let c = (-s * r[i][j]).atan2(r[i][i]);
    [a.to_degrees(), b.to_degrees(), c.to_degrees()]
}

/// Joint names in joint order (the second axis of [`joint_positions`]).
pub fn joint_names(skeleton: &Skeleton) -> Vec<String> {
    skeleton.joints().iter().map(|j| j.name.clone()).collect()
}

/// World joint positions, frames × joints × 3, in the file's length units.
/// [`Error::FkOverflow`] if a position is not finite (values too large); iterative, so
/// any nesting depth is fine.
pub fn joint_positions(motion: &Motion) -> Result<Array3<f64>> {
    let skel = motion
        .skeleton()
        .ok_or(Error::NotAvailable("forward kinematics needs a motion with a skeleton"))?;
    let n = motion.n_frames();
    let nj = skel.n_joints();
    let mut out = Array3::<f64>::zeros((n, nj, 3));
    let fk = Fk::new(skel);
    let mut pos = vec![[0.0; 3]; nj];
    let mut rot = vec![IDENTITY; nj];
    for (f, row) in motion.data().rows().into_iter().enumerate() {
        fk.frame(f, row, &mut pos, &mut rot)?;
        for (j, p) in pos.iter().enumerate() {
            for d in 0..3 {
                out[[f, j, d]] = p[d];
            }
        }
    }
    Ok(out)
}

/// World joint positions, frames × joints × 3, in millimetres.
pub fn joint_positions_mm(motion: &Motion) -> Result<Array3<f64>> {
    let scale = motion
        .skeleton()
        .ok_or(Error::NotAvailable("forward kinematics needs a motion with a skeleton"))?
        .unit_mm();
    let mut p = joint_positions(motion)?;
    p *= scale;
    if let Some(((frame, j, _), _)) = p.indexed_iter().find(|(_, v)| !v.is_finite()) {
        let joint = motion.skeleton().map(|s| s.joints()[j].name.clone()).unwrap_or_default();
        return Err(Error::FkOverflow { frame, joint });
    }
    Ok(p)
}

/// Positions relative to joint 0 (the root) of each frame (the unchecked form of
/// [`crate::eval::root_relative`], which is the one definition).
pub fn root_relative(positions: &Array3<f64>) -> Array3<f64> {
    if positions.shape()[1] == 0 {
        return positions.clone();
    }
    crate::eval::metrics::subtract_root(positions.view(), 0)
}

/// Precomputed per-joint data for forward kinematics of one skeleton.
pub(crate) struct Fk<'a> {
    skel: &'a Skeleton,
    /// Per joint: C and C⁻¹ (Acclaim).
    c: Vec<(Mat3, Mat3)>,
    /// Per joint: first column of its channels.
    first_col: Vec<usize>,
    /// Number of channels (the length of a frame's row).
    n_channels: usize,
}

impl<'a> Fk<'a> {
    pub(crate) fn new(skel: &'a Skeleton) -> Fk<'a> {
        let mut first_col = Vec::with_capacity(skel.n_joints());
        let mut col = 0;
        for j in skel.joints() {
            first_col.push(col);
            col += j.channels.len();
        }
        let c = skel
            .joints()
            .iter()
            .map(|j| {
                let m = compose_applied_first(&[
                    (j.axis_order[0], j.axis[j.axis_order[0].index()]),
                    (j.axis_order[1], j.axis[j.axis_order[1].index()]),
                    (j.axis_order[2], j.axis[j.axis_order[2].index()]),
                ]);
                (m, transpose(&m))
            })
            .collect();
        Fk { skel, c, first_col, n_channels: col }
    }

    /// Positions and world rotations of every joint for frame `f` (its channel values in
    /// `row`). [`Error::Shape`] for a row of the wrong length, [`Error::FkOverflow`] for a
    /// non-finite position.
    pub(crate) fn frame(
        &self,
        f: usize,
        row: ArrayView1<'_, f64>,
        pos: &mut [[f64; 3]],
        rot: &mut [Mat3],
    ) -> Result<()> {
        let joints = self.skel.joints();
        let nj = joints.len();
        if row.len() != self.n_channels || pos.len() != nj || rot.len() != nj {
            return Err(Error::Shape {
                what: "forward kinematics frame",
                expected: format!("{} values and {nj} joints", self.n_channels),
                got: format!(
                    "{} values, {} positions, {} rotations",
                    row.len(),
                    pos.len(),
                    rot.len()
                ),
            });
        }
        for &i in self.skel.topological_order() {
            let j = &joints[i];
            let dofs = Dofs::of(j, row, self.first_col[i]);
            let (p, r) = match (self.skel.convention(), j.parent) {
                (Convention::Acclaim, None) => acclaim_root(j, &dofs),
                (Convention::Acclaim, Some(p)) => {
                    let m = compose_applied_first(&dofs.rots[..dofs.nr]);
                    let (c, ci) = &self.c[i];
                    let r = mat_mul(&rot[p], &mat_mul(&mat_mul(c, &m), ci));
                    (add(pos[p], mat_vec(&r, &add(j.offset, dofs.t))), r)
                }
                (Convention::Bvh, None) => {
                    let r = compose_listed(&dofs.rots[..dofs.nr]);
                    (if dofs.has_t { dofs.t } else { j.offset }, r)
                }
                (Convention::Bvh, Some(p)) => {
                    let r = mat_mul(&rot[p], &compose_listed(&dofs.rots[..dofs.nr]));
                    (add(pos[p], mat_vec(&rot[p], &add(j.offset, dofs.t))), r)
                }
            };
            if !p.iter().all(|v| v.is_finite()) {
                return Err(Error::FkOverflow { frame: f, joint: j.name.clone() });
            }
            pos[i] = p;
            rot[i] = r;
        }
        Ok(())
    }
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// The Acclaim root: orientation + rotation values in the root's axis order; position
/// + translation values.
fn acclaim_root(j: &Joint, dofs: &Dofs) -> ([f64; 3], Mat3) {
    let mut angles = j.axis;
    for &(a, v) in &dofs.rots[..dofs.nr] {
        angles[a.index()] += v;
    }
    let o = j.axis_order;
    let r = compose_applied_first(&[
        (o[0], angles[o[0].index()]),
        (o[1], angles[o[1].index()]),
        (o[2], angles[o[2].index()]),
    ]);
    (add(j.offset, dofs.t), r)
}

/// One joint's channel values in a frame: the translation and up to three rotations.
struct Dofs {
    t: [f64; 3],
    has_t: bool,
    rots: [(Axis, f64); 3],
    nr: usize,
}

impl Dofs {
    fn of(j: &Joint, row: ArrayView1<'_, f64>, base: usize) -> Dofs {
        let mut d = Dofs { t: [0.0; 3], has_t: false, rots: [(Axis::X, 0.0); 3], nr: 0 };
        for (k, ch) in j.channels.iter().enumerate() {
            let v = row.get(base + k).copied().unwrap_or(0.0);
            match *ch {
                Channel::Translation(a) => {
                    d.t[a.index()] += v;
                    d.has_t = true;
                }
                Channel::Rotation(a) if d.nr < 3 => {
                    d.rots[d.nr] = (a, v);
                    d.nr += 1;
                }
                Channel::Rotation(_) => {}
            }
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_listed_inverts_compose_for_all_orders() {
        use Axis::*;
        let orders = [[X, Y, Z], [X, Z, Y], [Y, X, Z], [Y, Z, X], [Z, X, Y], [Z, Y, X]];
        for o in orders {
            let angles = [23.0, -41.0, 67.0];
            let r = compose_listed(&[(o[0], angles[0]), (o[1], angles[1]), (o[2], angles[2])]);
            let back = euler_listed(&r, o);
            for k in 0..3 {
                assert!((back[k] - angles[k]).abs() < 1e-9, "{o:?}: {back:?}");
            }
        }
    }
}
