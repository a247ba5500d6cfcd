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

use nalgebra::{Isometry3, Matrix3, Matrix3x4, Point3, Vector2, Vector3, Vector4};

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

fn solve_rays(rays: &[Ray], weights: &[f64]) -> Option<Point3<f64>> {
    let mut a = Matrix3::<f64>::zeros();
    let mut b = Vector3::<f64>::zeros();
    let mut used = 0;
    for (ray, &w) in rays.iter().zip(weights) {
        if w <= 0.0 {
            continue;
        }
        used += 1;
        let p = &ray.projection;
        for (row, coordinate) in [(0, ray.normalized.x), (1, ray.normalized.y)] {
            let r = Vector4::new(
                coordinate * p[(2, 0)] - p[(row, 0)],
                coordinate * p[(2, 1)] - p[(row, 1)],
                coordinate * p[(2, 2)] - p[(row, 2)],
                coordinate * p[(2, 3)] - p[(row, 3)],
            ) * w;
            let r3 = r.xyz();
            a += r3 * r3.transpose();
            b -= r3 * r[3];
        }
    }
    if used < 2 {
        return None;
    }
    let scale = a.trace();
    let det = a.determinant();
    if scale.is_nan() || scale <= 0.0 || det <= 1e-15 * scale * scale * scale {
        return None;
    }
    // A is symmetric positive definite here: the adjugate solve of a 3×3 system is exact and
    // several times cheaper than a general factorisation in this hot path.
    let (m00, m01, m02, m11, m12, m22) = (a[(0, 0)], a[(0, 1)], a[(0, 2)], a[(1, 1)], a[(1, 2)], a[(2, 2)]);
    let c00 = m11 * m22 - m12 * m12;
    let c01 = m02 * m12 - m01 * m22;
    let c02 = m01 * m12 - m02 * m11;
    let c11 = m00 * m22 - m02 * m02;
    let c12 = m01 * m02 - m00 * m12;
    let c22 = m00 * m11 - m01 * m01;
    let point = Point3::new(
        (c00 * b.x + c01 * b.y + c02 * b.z) / det,
        (c01 * b.x + c11 * b.y + c12 * b.z) / det,
        (c02 * b.x + c12 * b.y + c22 * b.z) / det,
    );
    point.coords.iter().all(|v| v.is_finite()).then_some(point)
}

pub fn triangulate_rays_robust(rays: &[Ray], cauchy_scale: f64, passes: usize) -> Option<TriangulatedPoint> {
    let mut weights: Vec<f64> = rays.iter().map(|r| r.weight).collect();
    let mut point = solve_rays(rays, &weights)?;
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
        match solve_rays(rays, &weights) {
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
