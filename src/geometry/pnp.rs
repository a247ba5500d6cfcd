//! Perspective-n-point: a camera's pose from known 3D points and their normalised images.
//!
//! Linear step: the 3×4 matrix `P ≃ [R | t]` satisfies, per point `X` with image `(x, y)`,
//! `x (p₃·X̃) − p₁·X̃ = 0` and `y (p₃·X̃) − p₂·X̃ = 0` (`X̃` homogeneous). With ≥ 6 points the
//! least-squares `P` is the smallest right singular vector (after Hartley normalisation of the
//! 3D points): the eigenvector of `AᵀA`'s smallest eigenvalue, found by inverse iteration
//! (about 15 steps of a Cholesky solve) rather than a full eigen-decomposition, which is the
//! fallback where the two smallest eigenvalues are too close. `P`'s left 3×3 block is `s R`;
//! its sign is chosen so that `det > 0`, `R` is the nearest rotation (`U Vᵀ` of its SVD) and
//! `s` the mean singular value.
//!
//! Refinement: Levenberg–Marquardt on the weighted reprojection error in normalised
//! coordinates, with the update `R ← Exp(ω) R`, `t ← t + δ`. For `X_c = R X + t`,
//! `∂X_c/∂ω = −[R X]ₓ`, `∂X_c/∂δ = I`, and `∂(x/z, y/z)/∂X_c = [[1/z, 0, −x/z²], [0, 1/z, −y/z²]]`.
//!
//! # Pitfalls
//! - Coplanar 3D points (a person standing still, arms down) make the linear system rank
//!   deficient; the refinement may still converge from a reasonable start, but RANSAC's
//!   minimal samples often fail. Such samples are skipped, not trusted.
//! - The linear solution is only defined up to sign; fixing it by `det > 0` is what makes the
//!   points land in front of the camera. A result with most points behind is rejected.

use nalgebra::{
    Isometry3, Matrix3, Matrix4, Matrix6, Point3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3, Vector6,
};
use rand::seq::index::sample;
use rand::Rng;

use super::GeometryError;

/// One 3D–2D correspondence.
#[derive(Clone, Copy, Debug)]
pub struct PointCorrespondence {
    pub point: Point3<f64>,
    pub normalized: Vector2<f64>,
    pub weight: f64,
}

fn normalize_points(points: &[PointCorrespondence]) -> Matrix4<f64> {
    let n = points.len().max(1) as f64;
    let mean = points.iter().fold(Vector3::zeros(), |a, c| a + c.point.coords) / n;
    let spread = points.iter().map(|c| (c.point.coords - mean).norm()).sum::<f64>() / n;
    let s = if spread > 1e-15 { 3f64.sqrt() / spread } else { 1.0 };
    let mut t = Matrix4::identity() * s;
    t[(3, 3)] = 1.0;
    t.fixed_view_mut::<3, 1>(0, 3).copy_from(&(-s * mean));
    t
}

/// Linear PnP on all given correspondences (≥ 6).
pub fn pnp_linear(points: &[PointCorrespondence]) -> Result<Isometry3<f64>, GeometryError> {
    let usable: Vec<_> = points.iter().copied().filter(|c| c.weight > 0.0).collect();
    if usable.len() < 6 {
        return Err(GeometryError::TooFewPoints {
            needed: 6,
            got: usable.len(),
        });
    }
    let t3 = normalize_points(&usable);
    // Normal equations AᵀA (12×12): the same null vector as the SVD of A, fixed size.
    let mut ata = nalgebra::SMatrix::<f64, 12, 12>::zeros();
    for c in &usable {
        let x = t3 * c.point.to_homogeneous();
        let w = c.weight;
        let mut r1 = nalgebra::SVector::<f64, 12>::zeros();
        let mut r2 = nalgebra::SVector::<f64, 12>::zeros();
        for j in 0..4 {
            r1[j] = -w * x[j];
            r1[8 + j] = w * c.normalized.x * x[j];
            r2[4 + j] = -w * x[j];
            r2[8 + j] = w * c.normalized.y * x[j];
        }
        ata += r1 * r1.transpose() + r2 * r2.transpose();
    }
    let p = smallest_eigenvector(&ata);
    let p_normalized = nalgebra::Matrix3x4::from_fn(|r, c| p[4 * r + c]);
    let mut p = p_normalized * t3;
    let mut m: Matrix3<f64> = p.fixed_view::<3, 3>(0, 0).into_owned();
    if m.determinant() < 0.0 {
        p = -p;
        m = -m;
    }
    let svd = m.svd(true, true);
    let (u, v_t) = (
        svd.u.ok_or(GeometryError::Degenerate("PnP rotation SVD failed"))?,
        svd.v_t.ok_or(GeometryError::Degenerate("PnP rotation SVD failed"))?,
    );
    let scale = svd.singular_values.mean();
    if scale <= 1e-15 {
        return Err(GeometryError::Degenerate("PnP matrix has no rotation part"));
    }
    let r = u * v_t;
    let t: Vector3<f64> = p.column(3) / scale;
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let pose = Isometry3::from_parts(Translation3::from(t), rotation);
    let in_front = usable.iter().filter(|c| (pose * c.point).z > 0.0).count();
    if 2 * in_front < usable.len() {
        return Err(GeometryError::Degenerate("PnP puts most points behind the camera"));
    }
    Ok(pose)
}

/// The unit eigenvector of the smallest eigenvalue of a symmetric positive semi-definite
/// 12×12 matrix. By inverse iteration on `M + εI` (ε = 10⁻¹² of the trace: the same
/// eigenvectors, and positive definite where `M` is singular, as for noise-free points),
/// about a third of the full eigen-decomposition's instructions; that decomposition where the
/// two smallest eigenvalues are too close for the iteration to settle in 40 steps.
fn smallest_eigenvector(m: &nalgebra::SMatrix<f64, 12, 12>) -> nalgebra::SVector<f64, 12> {
    let shift = 1e-12 * m.trace().max(f64::MIN_POSITIVE);
    let shifted = m + nalgebra::SMatrix::<f64, 12, 12>::identity() * shift;
    if let Some(cholesky) = shifted.cholesky() {
        let mut x = nalgebra::SVector::<f64, 12>::repeat(1.0 / 12f64.sqrt());
        for _ in 0..40 {
            let y = cholesky.solve(&x);
            let norm = y.norm();
            if !norm.is_finite() || norm == 0.0 {
                break;
            }
            // Inverse iteration keeps the direction up to sign: align it to compare steps.
            let y = if y.dot(&x) < 0.0 { -y / norm } else { y / norm };
            let change = (y - x).norm();
            x = y;
            if change < 1e-13 {
                return x;
            }
        }
    }
    let eigen = nalgebra::SymmetricEigen::new(*m);
    eigen.eigenvectors.column(eigen.eigenvalues.imin()).into_owned()
}

/// Weighted squared reprojection error, the refinement's cost.
pub fn reprojection_cost(pose: &Isometry3<f64>, points: &[PointCorrespondence]) -> f64 {
    points
        .iter()
        .map(|c| {
            let p = pose * c.point;
            if p.z <= 0.0 {
                return c.weight * 1.0;
            }
            c.weight * (Vector2::new(p.x / p.z, p.y / p.z) - c.normalized).norm_squared()
        })
        .sum()
}

/// Applies the refinement's update `(ω, δ)` to a pose.
pub fn apply_update(pose: &Isometry3<f64>, omega: &Vector3<f64>, delta: &Vector3<f64>) -> Isometry3<f64> {
    let rotation = UnitQuaternion::from_scaled_axis(*omega) * pose.rotation;
    Isometry3::from_parts(Translation3::from(pose.translation.vector + delta), rotation)
}

/// Jacobian rows of the normalised projection of `point` with respect to `(ω, δ)`; also
/// returns the projection. `None` behind the camera.
pub fn projection_jacobian(
    pose: &Isometry3<f64>,
    point: &Point3<f64>,
) -> Option<(Vector2<f64>, nalgebra::Matrix2x6<f64>, nalgebra::Matrix2x3<f64>)> {
    let rotated = pose.rotation * point.coords;
    let pc = rotated + pose.translation.vector;
    if pc.z <= 1e-12 {
        return None;
    }
    let iz = 1.0 / pc.z;
    let d_proj = nalgebra::Matrix2x3::new(iz, 0.0, -pc.x * iz * iz, 0.0, iz, -pc.y * iz * iz);
    let minus_skew = -rotated.cross_matrix();
    let mut j = nalgebra::Matrix2x6::zeros();
    j.fixed_view_mut::<2, 3>(0, 0).copy_from(&(d_proj * minus_skew));
    j.fixed_view_mut::<2, 3>(0, 3).copy_from(&d_proj);
    // With respect to the point itself: ∂X_c/∂X = R.
    let d_point = d_proj * pose.rotation.to_rotation_matrix().matrix();
    Some((Vector2::new(pc.x * iz, pc.y * iz), j, d_point))
}

/// Levenberg–Marquardt refinement of a pose on weighted reprojection error.
pub fn refine_pose(pose: &Isometry3<f64>, points: &[PointCorrespondence], iterations: usize) -> Isometry3<f64> {
    let mut pose = *pose;
    let mut cost = reprojection_cost(&pose, points);
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        let mut h = Matrix6::zeros();
        let mut g = Vector6::zeros();
        for c in points.iter().filter(|c| c.weight > 0.0) {
            let Some((proj, j, _)) = projection_jacobian(&pose, &c.point) else {
                continue;
            };
            let r = proj - c.normalized;
            h += c.weight * j.transpose() * j;
            g += c.weight * j.transpose() * r;
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut damped = h;
            for i in 0..6 {
                damped[(i, i)] += lambda * h[(i, i)].max(1e-9);
            }
            let Some(step) = damped.cholesky().map(|c| c.solve(&(-g))) else {
                lambda *= 10.0;
                continue;
            };
            let candidate = apply_update(
                &pose,
                &step.fixed_rows::<3>(0).into_owned(),
                &step.fixed_rows::<3>(3).into_owned(),
            );
            let candidate_cost = reprojection_cost(&candidate, points);
            if candidate_cost < cost {
                let gain = cost - candidate_cost;
                pose = candidate;
                cost = candidate_cost;
                lambda = (lambda * 0.3).max(1e-12);
                improved = gain > 1e-15 * cost.max(1e-300);
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    pose
}

/// [`refine_pose`] with Cauchy re-weighting (scale in normalised units), `passes` times.
pub fn refine_pose_robust(
    pose: &Isometry3<f64>,
    points: &[PointCorrespondence],
    scale: f64,
    passes: usize,
) -> Isometry3<f64> {
    let mut pose = refine_pose(pose, points, 20);
    for _ in 0..passes {
        let reweighted: Vec<PointCorrespondence> = points
            .iter()
            .map(|c| {
                let e = reprojection_error(&pose, c);
                let w = if e.is_finite() {
                    c.weight / (1.0 + (e / scale).powi(2))
                } else {
                    0.0
                };
                PointCorrespondence { weight: w, ..*c }
            })
            .collect();
        pose = refine_pose(&pose, &reweighted, 20);
    }
    pose
}

#[derive(Clone, Copy, Debug)]
pub struct PnpRansacOptions {
    /// Inlier threshold on the reprojection error, normalised units.
    pub threshold: f64,
    pub max_iterations: usize,
    pub confidence: f64,
}

impl Default for PnpRansacOptions {
    fn default() -> Self {
        Self {
            threshold: 0.01,
            max_iterations: 500,
            confidence: 0.999,
        }
    }
}

fn reprojection_error(pose: &Isometry3<f64>, c: &PointCorrespondence) -> f64 {
    let p = pose * c.point;
    if p.z <= 0.0 {
        return f64::INFINITY;
    }
    (Vector2::new(p.x / p.z, p.y / p.z) - c.normalized).norm()
}

/// RANSAC over minimal six-point linear PnP, then linear refit and LM refinement on inliers.
pub fn pnp_ransac(
    points: &[PointCorrespondence],
    options: &PnpRansacOptions,
    rng: &mut (impl Rng + Clone),
) -> Result<(Isometry3<f64>, Vec<bool>), GeometryError> {
    let usable: Vec<_> = points.iter().copied().filter(|c| c.weight > 0.0).collect();
    let n = usable.len();
    if n < 6 {
        return Err(GeometryError::TooFewPoints { needed: 6, got: n });
    }
    let mut best: Option<(f64, Isometry3<f64>)> = None;
    let mut needed = options.max_iterations;
    // Poses and their inlier scores are computed ahead in parallel (`ransac::run`); judging
    // them is the sequential part.
    let fit = |picked: Option<&Vec<usize>>| {
        // First hypothesis: linear PnP on everything, then a Cauchy-re-weighted refinement.
        let pose = match picked {
            None => pnp_linear(&usable).map(|p| refine_pose_robust(&p, &usable, options.threshold, 4)),
            Some(indices) => pnp_linear(&indices.iter().map(|&i| usable[i]).collect::<Vec<_>>()),
        };
        pose.ok().map(|pose| {
            let inliers: Vec<_> = usable
                .iter()
                .filter(|c| reprojection_error(&pose, c) < options.threshold)
                .collect();
            let score: f64 = inliers.iter().map(|c| c.weight).sum();
            (pose, score, inliers.len())
        })
    };
    let draw = |rng: &mut _| sample(rng, n, 6).into_vec();
    super::ransac::run(
        rng,
        needed.min(options.max_iterations),
        draw,
        fit,
        |iteration, hypothesis| {
            if let Some((pose, score, inliers)) = hypothesis {
                if best.as_ref().is_none_or(|(b, _)| score > *b) {
                    let ratio = inliers as f64 / n as f64;
                    let all_inlier = ratio.powi(6);
                    if all_inlier > 1.0 - 1e-12 {
                        needed = iteration;
                    } else if all_inlier > 0.0 {
                        needed = ((1.0 - options.confidence).ln() / (1.0 - all_inlier).ln()).ceil() as usize;
                    }
                    best = Some((score, pose));
                }
            }
            needed.min(options.max_iterations)
        },
    );
    let (_, mut pose) = best.ok_or(GeometryError::Degenerate("no PnP sample gave a pose"))?;
    for _ in 0..2 {
        let inliers: Vec<_> = usable
            .iter()
            .copied()
            .filter(|c| reprojection_error(&pose, c) < options.threshold)
            .collect();
        if inliers.len() < 6 {
            break;
        }
        if let Ok(linear) = pnp_linear(&inliers) {
            if reprojection_cost(&linear, &inliers) < reprojection_cost(&pose, &inliers) {
                pose = linear;
            }
        }
        pose = refine_pose(&pose, &inliers, 30);
    }
    let mask = points
        .iter()
        .map(|c| c.weight > 0.0 && reprojection_error(&pose, c) < options.threshold)
        .collect();
    Ok((pose, mask))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::{look_at, project};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn correspondences(pose: &Isometry3<f64>, rng: &mut ChaCha8Rng) -> Vec<PointCorrespondence> {
        (0..30)
            .map(|_| {
                let point = Point3::new(
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.5..0.5),
                    rng.random_range(0.0..1.8),
                );
                PointCorrespondence {
                    point,
                    normalized: project(pose, &point).unwrap(),
                    weight: 1.0,
                }
            })
            .collect()
    }

    #[test]
    fn inverse_iteration_finds_the_smallest_eigenvector_of_the_decomposition() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let eigen_of = |m: &nalgebra::SMatrix<f64, 12, 12>| {
            let e = nalgebra::SymmetricEigen::new(*m);
            e.eigenvectors.column(e.eigenvalues.imin()).into_owned()
        };
        for case in 0..30 {
            let mut a = nalgebra::SMatrix::<f64, 12, 12>::from_fn(|_, _| rng.random_range(-1.0..1.0));
            if case % 3 == 1 {
                // Rank 11, as for six noise-free points: M is singular.
                let copy = a.row(0) * 0.5 + a.row(5);
                a.set_row(11, &copy);
            }
            let mut m = a.transpose() * a;
            if case % 3 == 2 {
                // Two nearly equal smallest eigenvalues: the iteration cannot settle and
                // hands over to the full decomposition.
                let e = nalgebra::SymmetricEigen::new(m);
                let mut values = e.eigenvalues;
                let mut order: Vec<usize> = (0..12).collect();
                order.sort_by(|x, y| values[*x].total_cmp(&values[*y]));
                values[order[1]] = values[order[0]] * (1.0 + 1e-9);
                m = e.eigenvectors
                    * nalgebra::SMatrix::<f64, 12, 12>::from_diagonal(&values)
                    * e.eigenvectors.transpose();
            }
            let got = smallest_eigenvector(&m);
            let want = eigen_of(&m);
            assert!((got.norm() - 1.0).abs() < 1e-12);
            if case % 3 == 2 {
                // Any unit vector of the two-dimensional eigenspace is an answer.
                let residual = (m * got - got * (got.transpose() * m * got)[0]).norm();
                assert!(residual < 1e-9 * m.norm(), "case {case}: residual {residual}");
            } else {
                assert!(got.dot(&want).abs() > 1.0 - 1e-10, "case {case}: {}", got.dot(&want));
            }
        }
    }

    #[test]
    fn linear_pnp_is_exact_without_noise() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let pose = look_at(Point3::new(3.0, -3.0, 1.6), Point3::new(0.0, 0.0, 0.9), Vector3::z());
        let corr = correspondences(&pose, &mut rng);
        let got = pnp_linear(&corr).unwrap();
        assert!(got.rotation.angle_to(&pose.rotation) < 1e-8);
        assert!((got.translation.vector - pose.translation.vector).norm() < 1e-8);
    }

    #[test]
    fn refinement_converges_from_a_perturbed_start() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let pose = look_at(Point3::new(-4.0, 1.0, 1.2), Point3::new(0.0, 0.0, 0.9), Vector3::z());
        let corr = correspondences(&pose, &mut rng);
        let start = apply_update(&pose, &Vector3::new(0.05, -0.04, 0.03), &Vector3::new(0.1, 0.05, -0.2));
        let got = refine_pose(&start, &corr, 50);
        assert!(got.rotation.angle_to(&pose.rotation) < 1e-9);
        assert!((got.translation.vector - pose.translation.vector).norm() < 1e-8);
    }

    #[test]
    fn ransac_pnp_ignores_outliers() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let pose = look_at(Point3::new(0.5, 4.0, 2.0), Point3::new(0.0, 0.0, 0.9), Vector3::z());
        let mut corr = correspondences(&pose, &mut rng);
        for c in corr.iter_mut().step_by(4) {
            c.normalized += Vector2::new(0.2, 0.1);
        }
        let (got, inliers) =
            pnp_ransac(&corr, &PnpRansacOptions::default(), &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        assert!(got.rotation.angle_to(&pose.rotation) < 1e-8);
        assert!(inliers.iter().step_by(4).all(|&m| !m));
    }
}
