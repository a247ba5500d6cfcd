//! Bundle adjustment: Levenberg–Marquardt over all camera poses (gauge fixed) and 3D joints,
//! minimising confidence-weighted, optionally robust, reprojection error in normalised
//! coordinates.
//!
//! Unknowns: camera 1's rotation and translation *direction* (`‖t₁‖ = 1`, 5 parameters),
//! cameras 2…K−1's rotation and translation (6 each) and every joint of every frame seen in at
//! least two views (3 each); camera 0 is the world and fixed. Updates: `R ← Exp(ω) R`,
//! `t ← t + δ` (for camera 1, `t₁ ← normalise(t₁ + B δ)` with `B` a basis of the tangent plane),
//! `X ← X + δX`.
//!
//! The normal equations have the block form `[[U, W], [Wᵀ, V]]` with `V` block-diagonal
//! (one 3×3 block per joint), so the joints are eliminated by the Schur complement
//! `S = U − W V⁻¹ Wᵀ` and only the small camera system is solved densely. `W` is kept as one
//! fixed-size block per camera–joint pair (a joint's row of `W` is zero for the cameras that do
//! not see it), so nothing is allocated per residual or per joint. Robust losses are
//! applied by iteratively re-weighted least squares (the weight of a residual of size `e` is
//! `ρ'(e²)`), and a step is accepted only when the robust cost falls.
//!
//! # Pitfalls
//! - Started far from the truth (the identity, as the paper's "BA" is), the cost has many
//!   local minima; BA then converges confidently to a wrong answer. That is the behaviour the
//!   paper reports and the evaluation shows; it is not a bug to be hidden.
//! - A joint seen by one camera only has no depth; it is left out, not guessed.

use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix2x3, Matrix3, Matrix6x3, Point3, SMatrix, Translation3, UnitQuaternion, Vector2,
    Vector3,
};
use serde::{Deserialize, Serialize};

use crate::geometry::pnp::projection_jacobian;
use crate::geometry::tangent_basis;
use crate::scene::{Frame, Skeleton3, JOINT_COUNT};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum Robust {
    None,
    Huber,
    Cauchy,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BundleOptions {
    pub max_iterations: usize,
    pub robust: Robust,
    /// The robust loss's scale, normalised units.
    pub robust_scale: f64,
    /// Stop once an accepted step lowers the cost by less than this fraction of it (10⁻¹⁰ by
    /// default; `pt`'s start refinement uses 10⁻⁶).
    #[serde(default = "default_min_relative_decrease")]
    pub min_relative_decrease: f64,
}

fn default_min_relative_decrease() -> f64 {
    1e-10
}

impl Default for BundleOptions {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            robust: Robust::Cauchy,
            robust_scale: 0.01,
            min_relative_decrease: default_min_relative_decrease(),
        }
    }
}

#[derive(Clone, Debug)]
pub struct BundleResult {
    pub camera_from_cam0: Vec<Isometry3<f64>>,
    /// Per frame; `None` for joints that were not adjusted (fewer than two views).
    pub joints: Vec<Skeleton3>,
    pub initial_cost: f64,
    pub final_cost: f64,
    pub iterations: usize,
    /// Gauss–Newton information of the camera parameters at the solution, joints
    /// marginalised (Schur complement), in the parametrisation of the module docs: camera 1's
    /// `(ω, δ₁, δ₂)`, then `(ω, δ)` per camera. Its inverse is the Laplace covariance of the
    /// cost `Σ c ρ(e²)`.
    pub camera_information: Option<DMatrix<f64>>,
}

struct Residual {
    point: usize,
    camera: usize,
    observed: Vector2<f64>,
    confidence: f64,
}

fn rho(robust: Robust, c2: f64, e2: f64) -> (f64, f64) {
    // (ρ(e²), ρ'(e²))
    match robust {
        Robust::None => (e2, 1.0),
        Robust::Huber => {
            let c = c2.sqrt();
            let e = e2.sqrt();
            if e <= c {
                (e2, 1.0)
            } else {
                (2.0 * c * e - c2, c / e)
            }
        }
        Robust::Cauchy => (c2 * (1.0 + e2 / c2).ln(), 1.0 / (1.0 + e2 / c2)),
    }
}

/// Offset and size of camera `k`'s parameters in the reduced system (`k ≥ 1`): the rows and
/// columns of [`BundleResult::camera_information`] that are camera `k`'s.
pub fn camera_block(k: usize) -> (usize, usize) {
    if k == 1 {
        (0, 5)
    } else {
        (5 + 6 * (k - 2), 6)
    }
}

/// Adjusts `camera_from_cam0` (normalised gauge, camera 0 = identity) and the joints.
pub fn bundle_adjust(
    frames: &[Frame],
    initial_poses: &[Isometry3<f64>],
    initial_joints: &[Skeleton3],
    options: &BundleOptions,
) -> BundleResult {
    let cameras = initial_poses.len();
    let mut poses = initial_poses.to_vec();
    poses[0] = Isometry3::identity();
    if cameras > 1 && poses[1].translation.vector.norm() > 0.0 {
        poses[1].translation.vector = poses[1].translation.vector.normalize();
    }
    let (problem, mut points) = Problem::new(frames, initial_joints, cameras, options);
    let mut cost = problem.cost(&poses, &points);
    let initial_cost = cost;
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut scratch = Vec::with_capacity(cameras);
    if problem.reduced > 0 && !points.is_empty() {
        for _ in 0..options.max_iterations {
            iterations += 1;
            let normal = problem.normal_equations(&poses, &points);
            let mut accepted = false;
            for _ in 0..12 {
                let Some((new_poses, new_points)) = problem.damped_step(&normal, &poses, &points, lambda, &mut scratch)
                else {
                    lambda *= 10.0;
                    continue;
                };
                let new_cost = problem.cost(&new_poses, &new_points);
                if new_cost.is_finite() && new_cost < cost {
                    let relative = (cost - new_cost) / cost.max(1e-300);
                    poses = new_poses;
                    points = new_points;
                    cost = new_cost;
                    lambda = (lambda / 3.0).max(1e-12);
                    accepted = relative > options.min_relative_decrease;
                    break;
                }
                lambda *= 4.0;
            }
            if !accepted {
                break;
            }
        }
    }
    let mut joints: Vec<Skeleton3> = vec![[None; JOINT_COUNT]; frames.len()];
    for ((f, j), p) in problem.point_ids.iter().zip(&points) {
        joints[*f][*j] = Some(*p);
    }
    let camera_information =
        (problem.reduced > 0 && !points.is_empty()).then(|| problem.camera_information(&poses, &points, &mut scratch));
    BundleResult {
        camera_information,
        camera_from_cam0: poses,
        joints,
        initial_cost,
        final_cost: cost,
        iterations,
    }
}

/// Cameras and joints after a step.
type Step = (Vec<Isometry3<f64>>, Vec<Point3<f64>>);

/// The residuals of a bundle adjustment: every joint seen in at least two views (with a start)
/// and its observations.
struct Problem {
    /// (frame, joint) of each point.
    point_ids: Vec<(usize, usize)>,
    residuals: Vec<Residual>,
    /// Each point's residuals, consecutive and in camera order.
    point_residuals: Vec<std::ops::Range<usize>>,
    /// Size of the reduced camera system (the module docs' parameters).
    reduced: usize,
    robust: Robust,
    /// The robust loss's scale, squared.
    c2: f64,
}

impl Problem {
    /// The problem and each point's starting position.
    fn new(
        frames: &[Frame],
        initial_joints: &[Skeleton3],
        cameras: usize,
        options: &BundleOptions,
    ) -> (Self, Vec<Point3<f64>>) {
        let mut point_ids: Vec<(usize, usize)> = Vec::new();
        let mut starts: Vec<Point3<f64>> = Vec::new();
        let mut residuals: Vec<Residual> = Vec::new();
        let mut point_residuals: Vec<std::ops::Range<usize>> = Vec::new();
        for (f, frame) in frames.iter().enumerate() {
            for j in 0..JOINT_COUNT {
                let Some(start) = initial_joints.get(f).and_then(|s| s[j]) else {
                    continue;
                };
                let seen: Vec<usize> = (0..cameras)
                    .filter(|&k| frame.views[k][j].is_some_and(|o| o.confidence > 0.0))
                    .collect();
                if seen.len() < 2 {
                    continue;
                }
                let id = starts.len();
                point_ids.push((f, j));
                starts.push(start);
                point_residuals.push(residuals.len()..residuals.len() + seen.len());
                for k in seen {
                    let o = frame.views[k][j].expect("filtered to observed joints");
                    residuals.push(Residual {
                        point: id,
                        camera: k,
                        observed: o.normalized,
                        confidence: o.confidence,
                    });
                }
            }
        }
        let problem = Self {
            point_ids,
            residuals,
            point_residuals,
            reduced: if cameras > 1 { 6 * (cameras - 1) - 1 } else { 0 },
            robust: options.robust,
            c2: options.robust_scale * options.robust_scale,
        };
        (problem, starts)
    }

    /// `Σ c ρ(e²)`; a point behind a camera costs as a residual of 10 (normalised units).
    fn cost(&self, poses: &[Isometry3<f64>], points: &[Point3<f64>]) -> f64 {
        self.residuals
            .iter()
            .map(|r| {
                let p = poses[r.camera] * points[r.point];
                let e2 = if p.z > 1e-12 {
                    (Vector2::new(p.x / p.z, p.y / p.z) - r.observed).norm_squared()
                } else {
                    1e2
                };
                r.confidence * rho(self.robust, self.c2, e2).0
            })
            .sum()
    }

    /// The re-weighted normal equations at (poses, points).
    fn normal_equations(&self, poses: &[Isometry3<f64>], points: &[Point3<f64>]) -> Normal {
        let basis = tangent_basis(&poses[1].translation.vector);
        let mut normal = Normal {
            u: DMatrix::zeros(self.reduced, self.reduced),
            g_c: DVector::zeros(self.reduced),
            v: vec![Matrix3::zeros(); points.len()],
            g_p: vec![Vector3::zeros(); points.len()],
            w: vec![Matrix6x3::zeros(); self.residuals.len()],
            basis,
        };
        for (i, r) in self.residuals.iter().enumerate() {
            let Some((proj, j_pose, j_point)) = projection_jacobian(&poses[r.camera], &points[r.point]) else {
                continue;
            };
            let e = proj - r.observed;
            let weight = r.confidence * rho(self.robust, self.c2, e.norm_squared()).1;
            normal.v[r.point] += weight * j_point.transpose() * j_point;
            normal.g_p[r.point] += weight * j_point.transpose() * e;
            if r.camera == 0 {
                continue;
            }
            let (offset, _) = camera_block(r.camera);
            if r.camera == 1 {
                let (b1, b2) = basis;
                let jt: Matrix2x3<f64> = j_pose.fixed_view::<2, 3>(0, 3).into_owned();
                let mut j_cam = SMatrix::<f64, 2, 5>::zeros();
                j_cam
                    .fixed_view_mut::<2, 3>(0, 0)
                    .copy_from(&j_pose.fixed_view::<2, 3>(0, 0));
                j_cam.set_column(3, &(jt * b1));
                j_cam.set_column(4, &(jt * b2));
                add_camera_terms(&mut normal, i, offset, &j_cam, weight, &e, &j_point);
            } else {
                add_camera_terms(&mut normal, i, offset, &j_pose, weight, &e, &j_point);
            }
        }
        normal
    }

    /// The Levenberg–Marquardt step at damping `lambda`: the joints eliminated, the reduced
    /// camera system solved, the joints back-substituted; `None` where a damped block or the
    /// reduced system is singular.
    fn damped_step(
        &self,
        normal: &Normal,
        poses: &[Isometry3<f64>],
        points: &[Point3<f64>],
        lambda: f64,
        scratch: &mut Vec<Block>,
    ) -> Option<Step> {
        let (u, g_c, v, g_p) = (&normal.u, &normal.g_c, &normal.v, &normal.g_p);
        let mut s = u.clone();
        for i in 0..self.reduced {
            s[(i, i)] += lambda * (u[(i, i)] + 1e-9);
        }
        let mut rhs = -g_c.clone();
        let mut v_inv = Vec::with_capacity(points.len());
        for p in 0..points.len() {
            let mut vp = v[p];
            for i in 0..3 {
                vp[(i, i)] += lambda * (v[p][(i, i)] + 1e-9);
            }
            let inv = vp.try_inverse()?;
            let blocks = camera_blocks(&self.residuals, &normal.w, self.point_residuals[p].clone());
            eliminate_point(&mut s, true, Some((&mut rhs, &g_p[p])), blocks, &inv, scratch);
            v_inv.push(inv);
        }
        // (Only the lower triangle of `s` is filled in, and only it is read.)
        let dc = s.cholesky()?.solve(&rhs);
        let mut new_poses = poses.to_vec();
        for (k, pose) in new_poses.iter_mut().enumerate().skip(1) {
            let (offset, _) = camera_block(k);
            let omega = Vector3::new(dc[offset], dc[offset + 1], dc[offset + 2]);
            let rotation = UnitQuaternion::from_scaled_axis(omega) * pose.rotation;
            let t = if k == 1 {
                let (b1, b2) = normal.basis;
                (pose.translation.vector + b1 * dc[offset + 3] + b2 * dc[offset + 4]).normalize()
            } else {
                pose.translation.vector + Vector3::new(dc[offset + 3], dc[offset + 4], dc[offset + 5])
            };
            *pose = Isometry3::from_parts(Translation3::from(t), rotation);
        }
        let new_points: Vec<Point3<f64>> = (0..points.len())
            .map(|p| {
                // Wᵀ δc, each component one running sum over the point's camera rows in order.
                let mut wt_dc = Vector3::zeros();
                for (offset, size, w) in camera_blocks(&self.residuals, &normal.w, self.point_residuals[p].clone()) {
                    for i in 0..size {
                        for l in 0..3 {
                            wt_dc[l] += w[(i, l)] * dc[offset + i];
                        }
                    }
                }
                let dp = -(v_inv[p] * (g_p[p] + wt_dc));
                points[p] + dp
            })
            .collect();
        Some((new_poses, new_points))
    }

    /// The reduced camera system at (poses, points), undamped: the cameras' Gauss–Newton
    /// information with the joints marginalised (its inverse is their Laplace covariance).
    fn camera_information(
        &self,
        poses: &[Isometry3<f64>],
        points: &[Point3<f64>],
        scratch: &mut Vec<Block>,
    ) -> DMatrix<f64> {
        let normal = self.normal_equations(poses, points);
        let mut s = normal.u;
        for (v, range) in normal.v.iter().zip(&self.point_residuals) {
            if let Some(inv) = v.try_inverse() {
                let blocks = camera_blocks(&self.residuals, &normal.w, range.clone());
                eliminate_point(&mut s, false, None, blocks, &inv, scratch);
            }
        }
        s
    }
}

/// The normal equations at (poses, points): the camera block `U` and its gradient, the joints'
/// 3×3 blocks `V` and gradients, and the camera–joint blocks `W`, one per residual (its
/// camera's rows; rows past the camera's size, and camera 0's blocks, stay zero).
struct Normal {
    u: DMatrix<f64>,
    g_c: DVector<f64>,
    v: Vec<Matrix3<f64>>,
    g_p: Vec<Vector3<f64>>,
    w: Vec<Matrix6x3<f64>>,
    basis: (Vector3<f64>, Vector3<f64>),
}

/// Adds residual `i`'s camera terms (`j_cam` its Jacobian in the camera's `N` parameters).
/// Fixed-size blocks instead of dense rows: nalgebra multiplies both the same way, so every
/// value equals the dense system's.
fn add_camera_terms<const N: usize>(
    normal: &mut Normal,
    i: usize,
    offset: usize,
    j_cam: &SMatrix<f64, 2, N>,
    weight: f64,
    e: &Vector2<f64>,
    j_point: &Matrix2x3<f64>,
) {
    let jt_w = j_cam.transpose() * weight;
    let block = jt_w * j_cam;
    for c in 0..N {
        for r in 0..N {
            normal.u[(offset + r, offset + c)] += block[(r, c)];
        }
    }
    let ge = jt_w * e;
    for r in 0..N {
        normal.g_c[offset + r] += ge[r];
    }
    let w = jt_w * j_point;
    for c in 0..3 {
        for r in 0..N {
            normal.w[i][(r, c)] += w[(r, c)];
        }
    }
}

/// The `(offset, size, W)` blocks of a point's residuals with cameras other than camera 0, in
/// camera order.
fn camera_blocks<'a>(
    residuals: &'a [Residual],
    w: &'a [Matrix6x3<f64>],
    range: std::ops::Range<usize>,
) -> impl Iterator<Item = (usize, usize, &'a Matrix6x3<f64>)> + 'a {
    range.filter(|&i| residuals[i].camera != 0).map(move |i| {
        let (offset, size) = camera_block(residuals[i].camera);
        (offset, size, &w[i])
    })
}

/// A camera's block of one point's row of `W`: its offset and size in the reduced system, `W`
/// and `W V⁻¹`.
type Block = (usize, usize, Matrix6x3<f64>, Matrix6x3<f64>);

/// Eliminates one point from the reduced camera system: `S −= W V⁻¹ Wᵀ` and, given the point's
/// gradient, `rhs += W V⁻¹ g`, block by block. Rows of cameras that do not see the point are
/// zero in `W`, and only add zeros: they are skipped. With `lower_only`, the blocks above the
/// diagonal are left alone: the Cholesky factorisation reads only the lower triangle.
fn eliminate_point<'a>(
    s: &mut DMatrix<f64>,
    lower_only: bool,
    rhs: Option<(&mut DVector<f64>, &Vector3<f64>)>,
    blocks: impl Iterator<Item = (usize, usize, &'a Matrix6x3<f64>)>,
    v_inv: &Matrix3<f64>,
    scratch: &mut Vec<Block>,
) {
    scratch.clear();
    scratch.extend(blocks.map(|(offset, size, w)| (offset, size, *w, w * v_inv)));
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked on the line above).
        return unsafe { subtract_blocks_avx2(s, lower_only, rhs, scratch) };
    }
    // SAFETY: the portable path uses no AVX2.
    unsafe { subtract_blocks::<false>(s, lower_only, rhs, scratch) }
}

/// [`subtract_blocks`] compiled for AVX2 (no fused multiply-adds: the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn subtract_blocks_avx2(
    s: &mut DMatrix<f64>,
    lower_only: bool,
    rhs: Option<(&mut DVector<f64>, &Vector3<f64>)>,
    scratch: &[Block],
) {
    // SAFETY: compiled for AVX2, so it runs only where the CPU has it.
    unsafe { subtract_blocks::<true>(s, lower_only, rhs, scratch) }
}

/// `column −= (W V⁻¹) w` for the first `R` rows, each entry a running sum in the order of
/// nalgebra's product. With `AVX2` rows 0–3 are one register and rows 4–5 another (LLVM left
/// them scalar): the same operations lane by lane, so the same bits.
///
/// # Safety
/// `AVX2` only on a CPU that has AVX2.
#[inline(always)]
unsafe fn subtract_column<const R: usize, const AVX2: bool>(column: &mut [f64], wv: &Matrix6x3<f64>, w: [f64; 3]) {
    let column: &mut [f64; R] = column.try_into().expect("the caller slices R entries");
    // Column-major: W V⁻¹'s column l is a[6 l .. 6 l + 6].
    let a = wv.as_slice();
    // The rows the registers took.
    #[cfg(target_arch = "x86_64")]
    let first = if AVX2 && R >= 4 {
        use std::arch::x86_64::{
            _mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_set1_pd, _mm256_storeu_pd, _mm256_sub_pd, _mm_add_pd,
            _mm_loadu_pd, _mm_mul_pd, _mm_set1_pd, _mm_storeu_pd, _mm_sub_pd,
        };
        // SAFETY: the caller's promise (AVX2); every load and store stays inside `a` (18
        // entries: column l's rows 0–5 at 6 l…6 l + 5) and `column` (R entries: rows 0–3, and
        // 4–5 only when R = 6).
        unsafe {
            let term = |l: usize| _mm256_mul_pd(_mm256_loadu_pd(a.as_ptr().add(6 * l)), _mm256_set1_pd(w[l]));
            let sum = _mm256_add_pd(_mm256_add_pd(term(0), term(1)), term(2));
            _mm256_storeu_pd(
                column.as_mut_ptr(),
                _mm256_sub_pd(_mm256_loadu_pd(column.as_ptr()), sum),
            );
            if R == 6 {
                // Rows 4 and 5 likewise, two lanes.
                let term = |l: usize| _mm_mul_pd(_mm_loadu_pd(a.as_ptr().add(6 * l + 4)), _mm_set1_pd(w[l]));
                let sum = _mm_add_pd(_mm_add_pd(term(0), term(1)), term(2));
                _mm_storeu_pd(
                    column.as_mut_ptr().add(4),
                    _mm_sub_pd(_mm_loadu_pd(column.as_ptr().add(4)), sum),
                );
                6
            } else {
                4
            }
        }
    } else {
        0
    };
    #[cfg(not(target_arch = "x86_64"))]
    let first = 0;
    for r in first..R {
        column[r] -= a[r] * w[0] + a[6 + r] * w[1] + a[12 + r] * w[2];
    }
}

/// The subtraction of [`eliminate_point`], from its blocks `(offset, size, W, W V⁻¹)`.
///
/// # Safety
/// `AVX2` only on a CPU that has AVX2.
#[inline(always)]
unsafe fn subtract_blocks<const AVX2: bool>(
    s: &mut DMatrix<f64>,
    lower_only: bool,
    rhs: Option<(&mut DVector<f64>, &Vector3<f64>)>,
    scratch: &[Block],
) {
    if let Some((rhs, g)) = rhs {
        for (offset, size, _, wv) in scratch.iter() {
            let add = wv * g;
            for r in 0..*size {
                rhs[offset + r] += add[r];
            }
        }
    }
    // Block (W V⁻¹)ᵢ Wⱼᵀ entry by entry into S's columns (column-major slices: no index
    // checks per entry), each a running sum in the order of nalgebra's product.
    let n = s.nrows();
    let data = s.as_mut_slice();
    for &(row, rows, _, ref wv) in scratch.iter() {
        for &(col, cols, ref w, _) in scratch.iter() {
            if lower_only && col > row {
                continue;
            }
            for c in 0..cols {
                let start = (col + c) * n + row;
                let w = [w[(c, 0)], w[(c, 1)], w[(c, 2)]];
                // A fixed length per block size: the AVX2 path takes rows 0–3, and 4–5 of a 6.
                // SAFETY: the caller's promise (AVX2).
                unsafe {
                    match rows {
                        6 => subtract_column::<6, AVX2>(&mut data[start..start + 6], wv, w),
                        5 => subtract_column::<5, AVX2>(&mut data[start..start + 5], wv, w),
                        _ => unreachable!("a camera block has 5 or 6 rows (camera_block)"),
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A point seen by cameras 1–3 of four: blocks of 5, 6 and 6 rows.
    fn blocks(rng: &mut ChaCha8Rng) -> (Vec<Block>, Matrix3<f64>) {
        let v_inv = Matrix3::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let scratch = (1..4)
            .map(|k| {
                let (offset, size) = camera_block(k);
                let mut w = Matrix6x3::from_fn(|_, _| rng.random_range(-1.0..1.0));
                w.rows_mut(size, 6 - size).fill(0.0);
                (offset, size, w, w * v_inv)
            })
            .collect();
        (scratch, v_inv)
    }

    #[test]
    fn the_elimination_is_the_dense_schur_update_and_the_same_on_every_path() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 17;
        for _ in 0..20 {
            let (scratch, v_inv) = blocks(&mut rng);
            let s0 = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
            let rhs0 = DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
            let g = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), 0.5);
            // The dense W (n × 3) and the update S − W V⁻¹ Wᵀ, rhs + W V⁻¹ g.
            let mut w = DMatrix::zeros(n, 3);
            for (offset, size, block, _) in &scratch {
                w.view_mut((*offset, 0), (*size, 3)).copy_from(&block.rows(0, *size));
            }
            let v = DMatrix::from_fn(3, 3, |i, j| v_inv[(i, j)]);
            let dense = &s0 - &w * &v * w.transpose();
            let dense_rhs = &rhs0 + &w * &v * DVector::from_column_slice(g.as_slice());
            let run = |avx2: bool| {
                let (mut s, mut rhs) = (s0.clone(), rhs0.clone());
                // SAFETY: the AVX2 path only where the CPU has it (checked by the caller).
                unsafe {
                    if avx2 {
                        subtract_blocks::<true>(&mut s, false, Some((&mut rhs, &g)), &scratch);
                    } else {
                        subtract_blocks::<false>(&mut s, false, Some((&mut rhs, &g)), &scratch);
                    }
                }
                (s, rhs)
            };
            let (s, rhs) = run(false);
            assert!((&s - &dense).amax() < 1e-12, "{}", (&s - &dense).amax());
            assert!((&rhs - &dense_rhs).amax() < 1e-12);
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                let (s2, rhs2) = run(true);
                assert!(s.iter().zip(s2.iter()).all(|(a, b)| a.to_bits() == b.to_bits()));
                assert!(rhs.iter().zip(rhs2.iter()).all(|(a, b)| a.to_bits() == b.to_bits()));
            }
        }
    }
}
