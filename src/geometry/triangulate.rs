//! Confidence-weighted linear (DLT) triangulation.
//!
//! For each view `i` with pose `P_i = [R_i | t_i]` (rows `p1 p2 p3`) and normalised
//! observation `(x_i, y_i)` of weight `w_i`, the point `X` (homogeneous) satisfies
//! `w_i (x_i p3 − p1) X = 0` and `w_i (y_i p3 − p2) X = 0`. Stacking all rows into `A`, the
//! least-squares solution with `X = (X, Y, Z, 1)` (the inhomogeneous DLT of Hartley and
//! Zisserman) solves the 3×3 normal equations taken from the 4×4 matrix `AᵀA`. That costs a
//! closed-form 3×3 solve instead of an eigen-decomposition, which matters: the estimator
//! triangulates every joint of every sampled hypothesis.
//!
//! [`triangulate_robust`] re-weights the views by a Cauchy function of their reprojection
//! error (iteratively re-weighted least squares), which keeps one outlying view from
//! dragging the point. [`triangulate_lanes`] does the same for several points side by side
//! (the estimator's joints), with the same result for each, bit for bit.
//!
//! # Pitfalls
//! - DLT minimises an algebraic error, not the reprojection error; it is exact on noise-free
//!   data and a good start for refinement otherwise.
//! - A point triangulated behind some camera is a real answer of the linear system; callers
//!   that need cheirality must check depths ([`TriangulatedPoint::min_depth`]).
//! - With two nearly parallel rays the system is ill-conditioned; the result is far away.
//!   A singular system (identical rays) is rejected.
//! - The inhomogeneous form cannot represent points at infinity; for a person in front of the
//!   cameras that is no loss.

use nalgebra::{Isometry3, Matrix3x4, Point3, Vector2};

/// One view of one point: the camera's pose, the normalised observation and its weight.
#[derive(Clone, Copy, Debug)]
pub struct RayObservation<'a> {
    pub camera_from_world: &'a Isometry3<f64>,
    pub normalized: Vector2<f64>,
    pub weight: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangulatedPoint {
    pub point: Point3<f64>,
    /// Smallest depth of the point over the views used.
    pub min_depth: f64,
}

fn rays_of(views: &[RayObservation]) -> Vec<Ray> {
    views
        .iter()
        .map(|v| Ray {
            projection: projection_matrix(v.camera_from_world),
            normalized: v.normalized,
            weight: v.weight,
        })
        .collect()
}

/// Weighted DLT; `None` with fewer than two weighted views or a degenerate system.
pub fn triangulate(views: &[RayObservation]) -> Option<TriangulatedPoint> {
    triangulate_rays_robust(&rays_of(views), 1.0, 0)
}

/// Weighted DLT followed by `passes` Cauchy re-weightings with scale `cauchy_scale`
/// (normalised units).
pub fn triangulate_robust(views: &[RayObservation], cauchy_scale: f64, passes: usize) -> Option<TriangulatedPoint> {
    triangulate_rays_robust(&rays_of(views), cauchy_scale, passes)
}

/// A view of a point with its `camera_from_world` as a precomputed 3×4 matrix: the form the
/// estimator's hot loop uses (one matrix per hypothesis and camera, reused for every joint).
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub projection: Matrix3x4<f64>,
    pub normalized: Vector2<f64>,
    pub weight: f64,
}

/// `[R | t]` of a pose.
pub fn projection_matrix(camera_from_world: &Isometry3<f64>) -> Matrix3x4<f64> {
    camera_from_world.to_homogeneous().fixed_view::<3, 4>(0, 0).into_owned()
}

/// The two DLT rows `x p₃ − p₁` and `y p₃ − p₂` of a ray, before weighting: computed once per
/// ray, reused by every re-weighting pass.
fn dlt_rows(ray: &Ray) -> [[f64; 4]; 2] {
    let p = &ray.projection;
    [(0, ray.normalized.x), (1, ray.normalized.y)]
        .map(|(row, coordinate)| std::array::from_fn(|c| coordinate * p[(2, c)] - p[(row, c)]))
}

/// Weighted least squares on the rows: the 3×3 normal equations, accumulated as their upper
/// triangle (they are symmetric) and solved by the adjugate.
fn solve_rows(rows: &[[[f64; 4]; 2]], weights: &[f64]) -> Option<Point3<f64>> {
    let (mut a00, mut a01, mut a02, mut a11, mut a12, mut a22) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut b0, mut b1, mut b2) = (0.0, 0.0, 0.0);
    let mut used = 0;
    for (pair, &w) in rows.iter().zip(weights) {
        if w <= 0.0 {
            continue;
        }
        used += 1;
        for row in pair {
            let (r0, r1, r2, r3) = (row[0] * w, row[1] * w, row[2] * w, row[3] * w);
            a00 += r0 * r0;
            a01 += r0 * r1;
            a02 += r0 * r2;
            a11 += r1 * r1;
            a12 += r1 * r2;
            a22 += r2 * r2;
            b0 -= r0 * r3;
            b1 -= r1 * r3;
            b2 -= r2 * r3;
        }
    }
    if used < 2 {
        return None;
    }
    let scale = a00 + a11 + a22;
    // Cofactors; the determinant expands along the first row.
    let c00 = a11 * a22 - a12 * a12;
    let c01 = a02 * a12 - a01 * a22;
    let c02 = a01 * a12 - a02 * a11;
    let det = a00 * c00 - a01 * (a01 * a22 - a02 * a12) + a02 * c02;
    if scale.is_nan() || scale <= 0.0 || det <= 1e-15 * scale * scale * scale {
        return None;
    }
    let c11 = a00 * a22 - a02 * a02;
    let c12 = a01 * a02 - a00 * a12;
    let c22 = a00 * a11 - a01 * a01;
    let point = Point3::new(
        (c00 * b0 + c01 * b1 + c02 * b2) / det,
        (c01 * b0 + c11 * b1 + c12 * b2) / det,
        (c02 * b0 + c12 * b1 + c22 * b2) / det,
    );
    point.coords.iter().all(|v| v.is_finite()).then_some(point)
}

/// Rays per point handled without a heap allocation (more cameras take the allocating path).
const INLINE_RAYS: usize = 16;

pub fn triangulate_rays_robust(rays: &[Ray], cauchy_scale: f64, passes: usize) -> Option<TriangulatedPoint> {
    if rays.len() > INLINE_RAYS {
        let mut rows = vec![[[0.0; 4]; 2]; rays.len()];
        let mut weights = vec![0.0; rays.len()];
        return robust_with(rays, cauchy_scale, passes, &mut rows, &mut weights);
    }
    let mut rows = [[[0.0; 4]; 2]; INLINE_RAYS];
    let mut weights = [0.0; INLINE_RAYS];
    robust_with(
        rays,
        cauchy_scale,
        passes,
        &mut rows[..rays.len()],
        &mut weights[..rays.len()],
    )
}

fn robust_with(
    rays: &[Ray],
    cauchy_scale: f64,
    passes: usize,
    rows: &mut [[[f64; 4]; 2]],
    weights: &mut [f64],
) -> Option<TriangulatedPoint> {
    for ((row, w), ray) in rows.iter_mut().zip(weights.iter_mut()).zip(rays) {
        *row = dlt_rows(ray);
        *w = ray.weight;
    }
    let mut point = solve_rows(rows, weights)?;
    let c2 = cauchy_scale * cauchy_scale;
    for _ in 0..passes {
        for (w, ray) in weights.iter_mut().zip(rays) {
            let p = ray.projection * point.to_homogeneous();
            *w = if p.z <= 0.0 {
                ray.weight * 1e-3
            } else {
                let e2 = (Vector2::new(p.x / p.z, p.y / p.z) - ray.normalized).norm_squared();
                ray.weight / (1.0 + e2 / c2)
            };
        }
        match solve_rows(rows, weights) {
            Some(next) => point = next,
            None => break,
        }
    }
    let min_depth = rays
        .iter()
        .filter(|r| r.weight > 0.0)
        .map(|r| (r.projection * point.to_homogeneous()).z)
        .fold(f64::INFINITY, f64::min);
    Some(TriangulatedPoint { point, min_depth })
}

/// Points triangulated side by side by [`triangulate_lanes`].
pub const LANES: usize = 4;

/// One view's observation of each of [`LANES`] points: normalised coordinates and weight,
/// `None` where the view does not see the point.
pub type LaneObservations = [Option<(Vector2<f64>, f64)>; LANES];

/// [`triangulate_rays_robust`] of up to [`LANES`] points at once: `observations[k][l]` is view
/// `k`'s observation of point `l`, `projections[k]` its `[R | t]`. Each point's result is
/// bit-identical to [`triangulate_rays_robust`] on its own rays (in view order): the same
/// operations in the same order, lane by lane, with unseen views carried as rows of weight 0,
/// which add exact zeros. Why: one point's re-weighting passes are a chain of dependent
/// divisions, and side by side the CPU runs several chains at once. Rigs with more views than
/// the inline working arrays hold (16) take the one-point path.
pub fn triangulate_lanes(
    projections: &[Matrix3x4<f64>],
    observations: &[LaneObservations],
    cauchy_scale: f64,
    passes: usize,
) -> [Option<TriangulatedPoint>; LANES] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked on the line above).
        return unsafe { triangulate_lanes_avx2(projections, observations, cauchy_scale, passes) };
    }
    triangulate_lanes_portable(projections, observations, cauchy_scale, passes)
}

/// [`triangulate_lanes`] compiled for AVX2 (the four lanes in one register), its re-weighting
/// in intrinsics. No fused multiply-adds (Rust never contracts `a * b + c`): bit-identical to
/// [`triangulate_lanes_portable`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn triangulate_lanes_avx2(
    projections: &[Matrix3x4<f64>],
    observations: &[LaneObservations],
    cauchy_scale: f64,
    passes: usize,
) -> [Option<TriangulatedPoint>; LANES] {
    triangulate_lanes_with::<true>(projections, observations, cauchy_scale, passes)
}

/// [`triangulate_lanes`] on any CPU.
fn triangulate_lanes_portable(
    projections: &[Matrix3x4<f64>],
    observations: &[LaneObservations],
    cauchy_scale: f64,
    passes: usize,
) -> [Option<TriangulatedPoint>; LANES] {
    triangulate_lanes_with::<false>(projections, observations, cauchy_scale, passes)
}

/// [`triangulate_lanes`] with the re-weighting in AVX2 intrinsics (`AVX2`, only on a CPU that
/// has it) or in portable code; the two give the same bits.
#[inline(always)]
fn triangulate_lanes_with<const AVX2: bool>(
    projections: &[Matrix3x4<f64>],
    observations: &[LaneObservations],
    cauchy_scale: f64,
    passes: usize,
) -> [Option<TriangulatedPoint>; LANES] {
    let views = projections.len().min(observations.len());
    // Working arrays sized to the rig (they are zeroed on every call).
    match views {
        0..=4 => lanes_with::<4, AVX2>(projections, observations, cauchy_scale, passes),
        5..=8 => lanes_with::<8, AVX2>(projections, observations, cauchy_scale, passes),
        9..=INLINE_RAYS => lanes_with::<INLINE_RAYS, AVX2>(projections, observations, cauchy_scale, passes),
        _ => std::array::from_fn(|l| {
            triangulate_rays_robust(&lane_rays(projections, observations, l), cauchy_scale, passes)
        }),
    }
}

/// The rays of lane `l`'s point, in view order: its input to the one-point path.
fn lane_rays(projections: &[Matrix3x4<f64>], observations: &[LaneObservations], l: usize) -> Vec<Ray> {
    projections
        .iter()
        .zip(observations)
        .filter_map(|(projection, seen)| {
            seen[l].map(|(normalized, weight)| Ray {
                projection: *projection,
                normalized,
                weight,
            })
        })
        .collect()
}

/// [`triangulate_lanes`] for at most `V` views.
#[inline(always)]
fn lanes_with<const V: usize, const AVX2: bool>(
    projections: &[Matrix3x4<f64>],
    observations: &[LaneObservations],
    cauchy_scale: f64,
    passes: usize,
) -> [Option<TriangulatedPoint>; LANES] {
    // Only the views that see a lane's point take part, in view order: a view that sees none
    // would add zeros to every sum (which leaves them bit for bit as they are) at the cost of
    // a projection per pass. The person search scores two views of four.
    let mut view_of = [0usize; V];
    let mut views = 0;
    for (k, seen) in observations.iter().enumerate().take(projections.len().min(V)) {
        if seen.iter().any(Option::is_some) {
            view_of[views] = k;
            views += 1;
        }
    }
    let projections: [Matrix3x4<f64>; V] = std::array::from_fn(|i| {
        if i < views {
            projections[view_of[i]]
        } else {
            Matrix3x4::zeros()
        }
    });
    // rows[i][r][c][l]: row r, column c of view view_of[i]'s DLT rows for point l, before weighting.
    let mut rows = [[[[0.0; LANES]; 4]; 2]; V];
    // All ones where view i sees point l, else zero: a mask, so that unseen lanes' weights are
    // zeroed by a bitwise and rather than a branch per lane.
    let mut seen = [[0u64; LANES]; V];
    let mut base = [[0.0; LANES]; V];
    let mut observed = [[[0.0; LANES]; 2]; V];
    for i in 0..views {
        for l in 0..LANES {
            let Some((normalized, weight)) = observations[view_of[i]][l] else {
                continue;
            };
            let ray = Ray {
                projection: projections[i],
                normalized,
                weight,
            };
            let r = dlt_rows(&ray);
            for (row, pair) in rows[i].iter_mut().zip(r) {
                for (column, value) in row.iter_mut().zip(pair) {
                    column[l] = value;
                }
            }
            seen[i][l] = u64::MAX;
            base[i][l] = weight;
            (observed[i][0][l], observed[i][1][l]) = (normalized.x, normalized.y);
        }
    }
    let (rows, base, observed, seen) = (&rows[..views], &base[..views], &observed[..views], &seen[..views]);
    let mut weights = [[0.0; LANES]; V];
    weights[..views].copy_from_slice(base);
    let (first, solved) = solve_lanes(rows, &weights[..views]);
    let mut point = first;
    // A point whose first solve failed has no answer; one whose later solve fails keeps its
    // previous point and stops (as the one-point path breaks out of its passes).
    let mut active = solved;
    let c2 = cauchy_scale * cauchy_scale;
    for _ in 0..passes {
        if !active.iter().any(|&a| a) {
            break;
        }
        for k in 0..views {
            let p = project_lanes(&projections[k], &point);
            let view = ViewLanes {
                projected: &p,
                observed: &observed[k],
                base: &base[k],
                seen: &seen[k],
            };
            weights[k] = reweight::<AVX2>(&view, c2);
        }
        let (next, ok) = solve_lanes(rows, &weights[..views]);
        for l in 0..LANES {
            if active[l] {
                if ok[l] {
                    (0..3).for_each(|i| point[i][l] = next[i][l]);
                } else {
                    active[l] = false;
                }
            }
        }
    }
    let mut min_depth = [f64::INFINITY; LANES];
    for k in 0..views {
        let p = project_lanes(&projections[k], &point);
        for l in 0..LANES {
            if seen[k][l] != 0 && base[k][l] > 0.0 {
                min_depth[l] = min_depth[l].min(p[2][l]);
            }
        }
    }
    std::array::from_fn(|l| {
        solved[l].then(|| TriangulatedPoint {
            point: Point3::new(point[0][l], point[1][l], point[2][l]),
            min_depth: min_depth[l],
        })
    })
}

/// One view's lanes as a re-weighting pass reads them.
struct ViewLanes<'a> {
    /// `P · (X, 1)` of each lane's current point.
    projected: &'a [[f64; LANES]; 3],
    /// The observed normalised coordinates.
    observed: &'a [[f64; LANES]; 2],
    /// The observations' own weights.
    base: &'a [f64; LANES],
    /// All ones where the view sees the lane's point, else zero.
    seen: &'a [u64; LANES],
}

/// [`reweight_portable`], in AVX2 registers where `AVX2` says the CPU has them.
#[inline(always)]
fn reweight<const AVX2: bool>(view: &ViewLanes, c2: f64) -> [f64; LANES] {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: `AVX2` is true only under `triangulate_lanes_avx2`, which runs on CPUs with AVX2.
        return unsafe { reweight_avx2(view, c2) };
    }
    reweight_portable(view, c2)
}

/// One view's re-weighting pass over the lanes: `base / (1 + e²/c²)` for a point in front of
/// the camera (`e` its reprojection error), `base · 10⁻³` behind it, 0 where the view does not
/// see the point. Both weights are computed in every lane and one chosen, without a branch, as
/// [`robust_with`] computes the one it needs.
#[inline(always)]
fn reweight_portable(view: &ViewLanes, c2: f64) -> [f64; LANES] {
    let ViewLanes {
        projected: p,
        observed,
        base,
        seen,
    } = view;
    std::array::from_fn(|l| {
        let dx = p[0][l] / p[2][l] - observed[0][l];
        let dy = p[1][l] / p[2][l] - observed[1][l];
        let robust = base[l] / (1.0 + (dx * dx + dy * dy) / c2);
        let behind = base[l] * 1e-3;
        let weight = if p[2][l] <= 0.0 { behind } else { robust };
        f64::from_bits(weight.to_bits() & seen[l])
    })
}

/// [`reweight_portable`] in AVX2 registers: LLVM left it scalar (a division at a time), and
/// these divisions are the re-weighting's chain. The same operations, so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn reweight_avx2(view: &ViewLanes, c2: f64) -> [f64; LANES] {
    use std::arch::x86_64::*;
    let ViewLanes {
        projected: p,
        observed,
        base,
        seen,
    } = view;
    // SAFETY: each is four f64 or u64 (unaligned loads).
    let (x, y, z, ox, oy, b, mask) = unsafe {
        (
            _mm256_loadu_pd(p[0].as_ptr()),
            _mm256_loadu_pd(p[1].as_ptr()),
            _mm256_loadu_pd(p[2].as_ptr()),
            _mm256_loadu_pd(observed[0].as_ptr()),
            _mm256_loadu_pd(observed[1].as_ptr()),
            _mm256_loadu_pd(base.as_ptr()),
            _mm256_loadu_si256(seen.as_ptr().cast()),
        )
    };
    let dx = _mm256_sub_pd(_mm256_div_pd(x, z), ox);
    let dy = _mm256_sub_pd(_mm256_div_pd(y, z), oy);
    let e2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
    let robust = _mm256_div_pd(
        b,
        _mm256_add_pd(_mm256_set1_pd(1.0), _mm256_div_pd(e2, _mm256_set1_pd(c2))),
    );
    let behind = _mm256_mul_pd(b, _mm256_set1_pd(1e-3));
    // `z ≤ 0`, false for NaN as the portable comparison is.
    let is_behind = _mm256_cmp_pd::<_CMP_LE_OQ>(z, _mm256_setzero_pd());
    let weight = _mm256_and_pd(_mm256_blendv_pd(robust, behind, is_behind), _mm256_castsi256_pd(mask));
    let mut lanes = [0.0; LANES];
    // SAFETY: `lanes` is four f64 (an unaligned store).
    unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), weight) };
    lanes
}

/// `P · (X, 1)` for each lane, in the order nalgebra's matrix-vector product sums (column by
/// column), so that depths and reprojections match the one-point path's bit for bit.
#[inline(always)]
fn project_lanes(p: &Matrix3x4<f64>, point: &[[f64; LANES]; 3]) -> [[f64; LANES]; 3] {
    std::array::from_fn(|i| {
        std::array::from_fn(|l| {
            let v = p[(i, 0)] * point[0][l];
            let v = v + p[(i, 1)] * point[1][l];
            let v = v + p[(i, 2)] * point[2][l];
            v + p[(i, 3)]
        })
    })
}

/// [`solve_rows`] lane by lane: the point of each lane and whether it was solved.
#[inline(always)]
fn solve_lanes(rows: &[[[[f64; LANES]; 4]; 2]], weights: &[[f64; LANES]]) -> ([[f64; LANES]; 3], [bool; LANES]) {
    let z = [0.0; LANES];
    let (mut a00, mut a01, mut a02, mut a11, mut a12, mut a22) = (z, z, z, z, z, z);
    let (mut b0, mut b1, mut b2) = (z, z, z);
    let mut used = [0usize; LANES];
    for (pair, w) in rows.iter().zip(weights) {
        for l in 0..LANES {
            // A weight ≤ 0 adds nothing (the one-point path skips the view).
            let skip = w[l] <= 0.0;
            let w = if skip { 0.0 } else { w[l] };
            used[l] += !skip as usize;
            for row in pair {
                let (r0, r1, r2, r3) = (row[0][l] * w, row[1][l] * w, row[2][l] * w, row[3][l] * w);
                a00[l] += r0 * r0;
                a01[l] += r0 * r1;
                a02[l] += r0 * r2;
                a11[l] += r1 * r1;
                a12[l] += r1 * r2;
                a22[l] += r2 * r2;
                b0[l] -= r0 * r3;
                b1[l] -= r1 * r3;
                b2[l] -= r2 * r3;
            }
        }
    }
    // Every lane solved, then the unsolvable ones discarded: branch-free, so that the lanes run
    // in one register (the values kept are [`solve_rows`]'s).
    let mut point = [z; 3];
    let mut ok = [false; LANES];
    for l in 0..LANES {
        let (a00, a01, a02, a11, a12, a22) = (a00[l], a01[l], a02[l], a11[l], a12[l], a22[l]);
        let (b0, b1, b2) = (b0[l], b1[l], b2[l]);
        let scale = a00 + a11 + a22;
        let c00 = a11 * a22 - a12 * a12;
        let c01 = a02 * a12 - a01 * a22;
        let c02 = a01 * a12 - a02 * a11;
        let det = a00 * c00 - a01 * (a01 * a22 - a02 * a12) + a02 * c02;
        let c11 = a00 * a22 - a02 * a02;
        let c12 = a01 * a02 - a00 * a12;
        let c22 = a00 * a11 - a01 * a01;
        let p = [
            (c00 * b0 + c01 * b1 + c02 * b2) / det,
            (c01 * b0 + c11 * b1 + c12 * b2) / det,
            (c02 * b0 + c12 * b1 + c22 * b2) / det,
        ];
        // Non-short-circuit `|` and `&` keep it branch-free.
        let degenerate = (used[l] < 2) | scale.is_nan() | (scale <= 0.0) | (det <= 1e-15 * scale * scale * scale);
        let solved = !degenerate & p[0].is_finite() & p[1].is_finite() & p[2].is_finite();
        (0..3).for_each(|i| point[i][l] = if solved { p[i] } else { 0.0 });
        ok[l] = solved;
    }
    (point, ok)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::{look_at, project};
    use nalgebra::Vector3;

    #[test]
    fn noise_free_views_recover_the_point() {
        let poses = [
            look_at(Point3::new(4.0, 0.0, 1.5), Point3::origin(), Vector3::z()),
            look_at(Point3::new(0.0, 4.5, 1.2), Point3::origin(), Vector3::z()),
            look_at(Point3::new(-3.5, -2.0, 2.0), Point3::origin(), Vector3::z()),
        ];
        let truth = Point3::new(0.3, -0.2, 0.9);
        let views: Vec<_> = poses
            .iter()
            .map(|p| RayObservation {
                camera_from_world: p,
                normalized: project(p, &truth).unwrap(),
                weight: 0.7,
            })
            .collect();
        let t = triangulate(&views).unwrap();
        assert!((t.point - truth).norm() < 1e-9);
        assert!(t.min_depth > 0.0);
        assert!(triangulate(&views[..1]).is_none());
    }

    #[test]
    fn precomputed_rays_match_the_pose_form() {
        let poses: Vec<_> = (0..3)
            .map(|i| {
                let a = i as f64 * 2.0;
                look_at(
                    Point3::new(4.0 * a.cos(), 4.0 * a.sin(), 1.5),
                    Point3::origin(),
                    Vector3::z(),
                )
            })
            .collect();
        let truth = Point3::new(0.1, -0.3, 1.1);
        let mut views: Vec<_> = poses
            .iter()
            .map(|p| RayObservation {
                camera_from_world: p,
                normalized: project(p, &truth).unwrap(),
                weight: 0.8,
            })
            .collect();
        views[1].normalized += Vector2::new(0.02, 0.0);
        let rays: Vec<Ray> = views
            .iter()
            .map(|v| Ray {
                projection: projection_matrix(v.camera_from_world),
                normalized: v.normalized,
                weight: v.weight,
            })
            .collect();
        let a = triangulate_robust(&views, 0.01, 3).unwrap();
        let b = triangulate_rays_robust(&rays, 0.01, 3).unwrap();
        assert!((a.point - b.point).norm() < 1e-12 && (a.min_depth - b.min_depth).abs() < 1e-12);
    }

    #[test]
    fn lanes_of_an_empty_rig_have_no_answer() {
        assert!(triangulate_lanes(&[], &[], 0.01, 3).iter().all(Option::is_none));
        let seen: LaneObservations = [Some((Vector2::zeros(), 1.0)); LANES];
        assert!(triangulate_lanes(&[], &[seen], 0.01, 3).iter().all(Option::is_none));
    }

    #[test]
    fn lanes_equal_the_one_point_path_bit_for_bit() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut checked = [0usize; 3]; // solved, unsolvable, behind a camera
        for trial in 0..200 {
            // Rigs of 2–11 views, and a few beyond the inline arrays.
            let views = if trial % 50 == 49 { 18 } else { 2 + trial % 10 };
            let poses: Vec<_> = (0..views)
                .map(|i| {
                    let a = i as f64 * 1.3 + rng.random::<f64>();
                    let eye = Point3::new(4.0 * a.cos(), 4.0 * a.sin(), 1.0 + rng.random::<f64>());
                    look_at(eye, Point3::origin(), Vector3::z())
                })
                .collect();
            let projections: Vec<_> = poses.iter().map(projection_matrix).collect();
            // Lane 2 is sometimes outside the ring of cameras: behind some of them.
            let truths: [Point3<f64>; LANES] = std::array::from_fn(|l| {
                if l == 2 && trial % 3 == 0 {
                    Point3::new(8.0, rng.random::<f64>(), 1.0)
                } else {
                    Point3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, 1.0)
                }
            });
            let observations: Vec<LaneObservations> = poses
                .iter()
                .enumerate()
                .map(|(k, pose)| {
                    std::array::from_fn(|l| {
                        // In half the trials lane 3 is seen by no view (it has no answer); in
                        // a quarter view 1 sees no lane at all.
                        let blind = (l == 3 && trial % 2 == 0) || (k == 1 && trial % 4 == 1);
                        if rng.random::<f64>() < 0.2 || blind {
                            return None;
                        }
                        let p = pose * truths[l];
                        // Some observations are outliers, some have zero weight.
                        let noise = if rng.random::<f64>() < 0.15 { 0.2 } else { 0.003 };
                        let n = Vector2::new(p.x / p.z, p.y / p.z)
                            + Vector2::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5) * noise;
                        let weight = if rng.random::<f64>() < 0.05 {
                            0.0
                        } else {
                            rng.random::<f64>()
                        };
                        Some((n, weight))
                    })
                })
                .collect();
            for passes in 0..4 {
                // The dispatching entry (AVX2 where the CPU has it) and the portable build.
                let lanes = triangulate_lanes(&projections, &observations, 0.01, passes);
                let portable = triangulate_lanes_portable(&projections, &observations, 0.01, passes);
                assert_eq!(format!("{lanes:?}"), format!("{portable:?}"));
                for (l, lane) in lanes.iter().enumerate() {
                    let one = triangulate_rays_robust(&lane_rays(&projections, &observations, l), 0.01, passes);
                    match (lane, one) {
                        (Some(a), Some(b)) => {
                            let bits = |t: &TriangulatedPoint| {
                                [t.point.x, t.point.y, t.point.z, t.min_depth].map(f64::to_bits)
                            };
                            assert_eq!(bits(a), bits(&b), "trial {trial}, passes {passes}, lane {l}");
                            checked[if b.min_depth > 0.0 { 0 } else { 2 }] += 1;
                        }
                        (None, None) => checked[1] += 1,
                        _ => panic!("trial {trial}, passes {passes}, lane {l}: {lane:?} against {one:?}"),
                    }
                }
            }
        }
        assert!(checked.iter().all(|&c| c > 0), "every case met: {checked:?}");
    }

    #[test]
    fn robust_reweighting_resists_one_outlying_view() {
        let poses: Vec<_> = (0..4)
            .map(|i| {
                let a = i as f64 * std::f64::consts::FRAC_PI_2;
                look_at(
                    Point3::new(4.0 * a.cos(), 4.0 * a.sin(), 1.5),
                    Point3::origin(),
                    Vector3::z(),
                )
            })
            .collect();
        let truth = Point3::new(0.1, 0.2, 1.0);
        let mut views: Vec<_> = poses
            .iter()
            .map(|p| RayObservation {
                camera_from_world: p,
                normalized: project(p, &truth).unwrap(),
                weight: 1.0,
            })
            .collect();
        views[2].normalized += Vector2::new(0.08, -0.05);
        let plain = triangulate(&views).unwrap();
        let robust = triangulate_robust(&views, 0.005, 3).unwrap();
        assert!((robust.point - truth).norm() < 0.5 * (plain.point - truth).norm());
    }
}
