//! Essential matrix: Hartley-normalised eight-point algorithm, decomposition with the
//! cheirality check, and a seeded RANSAC around both.
//!
//! With normalised coordinates `x₀` (camera 0) and `x₁` (camera 1) and the relative pose
//! `X₁ = R X₀ + t`, the epipolar constraint is `x₁ᵀ E x₀ = 0` with `E = [t]ₓ R`.
//! Each correspondence gives one linear equation in the nine entries of `E`; with ≥ 8 of them
//! the least-squares solution is the right singular vector of the smallest singular value
//! (rows weighted by confidence). Points are first translated and scaled (Hartley) so that the
//! system is well conditioned; the solution is mapped back and projected onto the essential
//! manifold by setting its singular values to `(1, 1, 0)`.
//!
//! `E = U diag(1,1,0) Vᵀ` has four decompositions `(U W Vᵀ | U Wᵀ Vᵀ) × (±u₃)`; only one puts
//! the triangulated points in front of both cameras (cheirality).
//!
//! # Pitfalls
//! - `E` maps camera 0's points to epipolar lines in camera 1 (`x₁ᵀ E x₀`); its transpose is
//!   the other direction. Swapping them inverts the recovered pose.
//! - `t` comes out with unit norm and an unknown sign; the sign is fixed only by cheirality,
//!   so a decomposition must triangulate points, not just look at `E`.
//! - `U` and `V` from an SVD may have determinant −1; their sign must be flipped before
//!   building rotations, or `R` is a reflection.
//! - A person is close to planar in some frames; the eight-point algorithm then has a
//!   one-parameter family of solutions. RANSAC cannot fix that, more frames can.

use nalgebra::{DMatrix, Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};
use rand::seq::index::sample;
use rand::Rng;

use super::triangulate::{triangulate, RayObservation};
use super::GeometryError;

/// One correspondence between cameras 0 and 1, normalised coordinates.
#[derive(Clone, Copy, Debug)]
pub struct Correspondence {
    pub x0: Vector2<f64>,
    pub x1: Vector2<f64>,
    pub weight: f64,
}

fn hartley(points: impl Iterator<Item = Vector2<f64>> + Clone) -> Matrix3<f64> {
    let n = points.clone().count().max(1) as f64;
    let mean = points.clone().fold(Vector2::zeros(), |a, p| a + p) / n;
    let spread = points.map(|p| (p - mean).norm()).sum::<f64>() / n;
    let s = if spread > 1e-15 { std::f64::consts::SQRT_2 / spread } else { 1.0 };
    Matrix3::new(s, 0.0, -s * mean.x, 0.0, s, -s * mean.y, 0.0, 0.0, 1.0)
}

fn homogeneous(p: Vector2<f64>) -> Vector3<f64> {
    Vector3::new(p.x, p.y, 1.0)
}

/// Projects a 3×3 matrix onto the essential manifold (singular values 1, 1, 0).
pub fn closest_essential(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    Some(u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0)) * v_t)
}

/// Weighted, Hartley-normalised eight-point algorithm on all given correspondences.
pub fn eight_point(correspondences: &[Correspondence]) -> Result<Matrix3<f64>, GeometryError> {
    let usable: Vec<_> = correspondences.iter().filter(|c| c.weight > 0.0).collect();
    if usable.len() < 8 {
        return Err(GeometryError::TooFewPoints { needed: 8, got: usable.len() });
    }
    let t0 = hartley(usable.iter().map(|c| c.x0));
    let t1 = hartley(usable.iter().map(|c| c.x1));
    let mut a = DMatrix::<f64>::zeros(usable.len().max(9), 9);
    for (row, c) in usable.iter().enumerate() {
        let p0 = t0 * homogeneous(c.x0);
        let p1 = t1 * homogeneous(c.x1);
        for i in 0..3 {
            for j in 0..3 {
                a[(row, 3 * i + j)] = c.weight * p1[i] * p0[j];
            }
        }
    }
    let svd = a.svd(false, true);
    let v_t = svd.v_t.ok_or(GeometryError::Degenerate("eight-point SVD failed"))?;
    // The smallest singular value's right singular vector; nalgebra sorts them descending.
    let (smallest, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .ok_or(GeometryError::Degenerate("eight-point SVD empty"))?;
    let e = v_t.row(smallest);
    let normalized = Matrix3::new(e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], e[8]);
    let e = t1.transpose() * normalized * t0;
    closest_essential(&e).ok_or(GeometryError::Degenerate("essential projection SVD failed"))
}

/// Sampson distance of a correspondence to `E`, normalised units (not squared).
pub fn sampson_distance(e: &Matrix3<f64>, c: &Correspondence) -> f64 {
    let x0 = homogeneous(c.x0);
    let x1 = homogeneous(c.x1);
    let ex0 = e * x0;
    let etx1 = e.transpose() * x1;
    let num = x1.dot(&ex0);
    let den = ex0.x * ex0.x + ex0.y * ex0.y + etx1.x * etx1.x + etx1.y * etx1.y;
    if den <= 0.0 {
        return f64::INFINITY;
    }
    (num * num / den).sqrt()
}

/// The four `(R, t)` decompositions of `E` (as `camera1_from_camera0`, `‖t‖ = 1`).
pub fn decompose(e: &Matrix3<f64>) -> Option<[Isometry3<f64>; 4]> {
    let svd = e.svd(true, true);
    let (mut u, mut v_t) = (svd.u?, svd.v_t?);
    if u.determinant() < 0.0 {
        u = -u;
    }
    if v_t.determinant() < 0.0 {
        v_t = -v_t;
    }
    let w = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let r_a = u * w * v_t;
    let r_b = u * w.transpose() * v_t;
    let t: Vector3<f64> = u.column(2).into_owned().normalize();
    let make = |r: &Matrix3<f64>, t: Vector3<f64>| {
        let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
        Isometry3::from_parts(Translation3::from(t), rotation)
    };
    Some([make(&r_a, t), make(&r_a, -t), make(&r_b, t), make(&r_b, -t)])
}

/// Number of correspondences triangulated in front of both cameras under `pose`.
pub fn count_in_front(pose: &Isometry3<f64>, correspondences: &[Correspondence]) -> usize {
    let identity = Isometry3::identity();
    correspondences
        .iter()
        .filter(|c| {
            let views = [
                RayObservation { camera_from_world: &identity, normalized: c.x0, weight: 1.0 },
                RayObservation { camera_from_world: pose, normalized: c.x1, weight: 1.0 },
            ];
            triangulate(&views).is_some_and(|p| p.min_depth > 0.0)
        })
        .count()
}

/// The decomposition of `E` that puts most points in front of both cameras.
pub fn pose_from_essential(
    e: &Matrix3<f64>,
    correspondences: &[Correspondence],
) -> Result<Isometry3<f64>, GeometryError> {
    let candidates = decompose(e).ok_or(GeometryError::Degenerate("essential decomposition SVD failed"))?;
    let scored = candidates.map(|pose| (count_in_front(&pose, correspondences), pose));
    let best = scored.iter().max_by_key(|(count, _)| *count).expect("four candidates");
    if best.0 == 0 {
        return Err(GeometryError::Degenerate("no decomposition puts points in front of both cameras"));
    }
    Ok(best.1)
}

#[derive(Clone, Copy, Debug)]
pub struct RansacOptions {
    /// Inlier threshold on the Sampson distance, normalised units.
    pub threshold: f64,
    pub max_iterations: usize,
    /// Stop once the probability of having drawn an all-inlier sample exceeds this.
    pub confidence: f64,
}

impl Default for RansacOptions {
    fn default() -> Self {
        Self { threshold: 0.005, max_iterations: 2000, confidence: 0.999 }
    }
}

#[derive(Clone, Debug)]
pub struct RelativePose {
    /// `camera1_from_camera0`, `‖t‖ = 1`.
    pub camera1_from_camera0: Isometry3<f64>,
    pub essential: Matrix3<f64>,
    pub inliers: Vec<bool>,
}

/// RANSAC over minimal eight-point samples, then a least-squares refit on all inliers and
/// the cheirality-checked decomposition.
pub fn relative_pose_ransac(
    correspondences: &[Correspondence],
    options: &RansacOptions,
    rng: &mut impl Rng,
) -> Result<RelativePose, GeometryError> {
    let usable: Vec<Correspondence> = correspondences.iter().copied().filter(|c| c.weight > 0.0).collect();
    let n = usable.len();
    if n < 8 {
        return Err(GeometryError::TooFewPoints { needed: 8, got: n });
    }
    let inliers_of = |e: &Matrix3<f64>| -> Vec<bool> {
        usable.iter().map(|c| sampson_distance(e, c) < options.threshold).collect()
    };
    let score = |mask: &[bool]| -> f64 { usable.iter().zip(mask).filter(|(_, &m)| m).map(|(c, _)| c.weight).sum() };

    let mut best: Option<(f64, Vec<bool>)> = None;
    let mut needed = options.max_iterations;
    let mut iteration = 0;
    while iteration < needed.min(options.max_iterations) {
        iteration += 1;
        let picked: Vec<Correspondence> = sample(rng, n, 8).into_iter().map(|i| usable[i]).collect();
        let Ok(e) = eight_point(&picked) else { continue };
        let mask = inliers_of(&e);
        let s = score(&mask);
        if best.as_ref().is_none_or(|(b, _)| s > *b) {
            let ratio = mask.iter().filter(|&&m| m).count() as f64 / n as f64;
            let all_inlier = ratio.powi(8);
            if all_inlier > 1.0 - 1e-12 {
                needed = iteration;
            } else if all_inlier > 0.0 {
                needed = ((1.0 - options.confidence).ln() / (1.0 - all_inlier).ln()).ceil() as usize;
            }
            best = Some((s, mask));
        }
    }
    let (_, mut mask) = best.ok_or(GeometryError::Degenerate("no RANSAC sample gave an essential matrix"))?;
    // Refit on the inliers; one more round of inlier selection with the refined model.
    let mut essential = eight_point(&select(&usable, &mask))?;
    let refined_mask = inliers_of(&essential);
    if refined_mask.iter().filter(|&&m| m).count() >= 8 {
        mask = refined_mask;
        essential = eight_point(&select(&usable, &mask))?;
    }
    let inlier_points = select(&usable, &mask);
    let pose = pose_from_essential(&essential, &inlier_points)?;
    // Report the mask in terms of the caller's slice.
    let mut it = mask.into_iter();
    let inliers = correspondences.iter().map(|c| c.weight > 0.0 && it.next().unwrap_or(false)).collect();
    Ok(RelativePose { camera1_from_camera0: pose, essential, inliers })
}

fn select(points: &[Correspondence], mask: &[bool]) -> Vec<Correspondence> {
    points.iter().zip(mask).filter(|(_, &m)| m).map(|(c, _)| *c).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::project;
    use nalgebra::Point3;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn scene(rng: &mut ChaCha8Rng) -> (Isometry3<f64>, Vec<Point3<f64>>) {
        let target = Point3::new(0.0, 0.0, 3.0);
        let mut pose = crate::geometry::look_at(Point3::new(2.8, 0.4, 1.0), target, -nalgebra::Vector3::y());
        let scale = pose.translation.vector.norm();
        pose.translation.vector /= scale;
        let points = (0..40)
            .map(|_| Point3::from((target.coords + nalgebra::Vector3::new(rng.random_range(-0.6..0.6), rng.random_range(-0.9..0.9), rng.random_range(-0.4..0.4))) / scale))
            .collect();
        (pose, points)
    }

    fn rotation_angle(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
        a.rotation.angle_to(&b.rotation)
    }

    #[test]
    fn noise_free_eight_point_recovers_the_pose() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (pose, points) = scene(&mut rng);
        let corr: Vec<_> = points
            .iter()
            .map(|p| Correspondence { x0: project(&Isometry3::identity(), p).unwrap(), x1: project(&pose, p).unwrap(), weight: 1.0 })
            .collect();
        let e = eight_point(&corr).unwrap();
        let got = pose_from_essential(&e, &corr).unwrap();
        assert!(rotation_angle(&got, &pose) < 1e-8, "{}", rotation_angle(&got, &pose));
        assert!((got.translation.vector - pose.translation.vector).norm() < 1e-8);
        for c in &corr {
            assert!(sampson_distance(&e, c) < 1e-10);
        }
    }

    #[test]
    fn ransac_rejects_outliers_and_is_seeded() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (pose, points) = scene(&mut rng);
        let mut corr: Vec<_> = points
            .iter()
            .map(|p| Correspondence { x0: project(&Isometry3::identity(), p).unwrap(), x1: project(&pose, p).unwrap(), weight: 1.0 })
            .collect();
        for c in corr.iter_mut().step_by(5) {
            c.x1 += Vector2::new(0.1, -0.07);
        }
        let options = RansacOptions { threshold: 1e-4, ..Default::default() };
        let a = relative_pose_ransac(&corr, &options, &mut ChaCha8Rng::seed_from_u64(3)).unwrap();
        let b = relative_pose_ransac(&corr, &options, &mut ChaCha8Rng::seed_from_u64(3)).unwrap();
        assert_eq!(a.camera1_from_camera0, b.camera1_from_camera0);
        assert!(rotation_angle(&a.camera1_from_camera0, &pose) < 1e-8);
        let outliers_flagged = a.inliers.iter().step_by(5).all(|&m| !m);
        assert!(outliers_flagged);
    }

    #[test]
    fn too_few_points_is_an_error() {
        let c = Correspondence { x0: Vector2::zeros(), x1: Vector2::zeros(), weight: 1.0 };
        assert!(matches!(eight_point(&[c; 7]), Err(GeometryError::TooFewPoints { .. })));
    }
}
