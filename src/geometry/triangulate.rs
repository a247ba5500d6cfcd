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
//! dragging the point.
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
