//! Essential matrix: Hartley-normalised eight-point algorithm, decomposition with the
//! cheirality check, and a seeded RANSAC around both.
//!
//! With normalised coordinates `x₀` (camera 0) and `x₁` (camera 1) and the relative pose
//! `X₁ = R X₀ + t`, the epipolar constraint is `x₁ᵀ E x₀ = 0` with `E = [t]ₓ R`.
//! Each correspondence gives one linear equation in the nine entries of `E`; with ≥ 8 of them
//! the least-squares solution is the right singular vector of the smallest singular value
//! (rows weighted by confidence); for exactly 8 (RANSAC's minimal samples) the 8×9 system's
//! exact null vector, by elimination with full pivoting. Points are first translated and
//! scaled (Hartley) so that the system is well conditioned; the solution is mapped back and
//! projected onto the essential manifold by setting its singular values to `(1, 1, 0)`.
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
//!   one-parameter family of solutions. RANSAC cannot fix that, more frames can. A minimal
//!   sample whose rows are dependent has no single null vector: elimination says so (a pivot
//!   below 10⁻¹² of the first) and the least-squares path answers instead.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};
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
    let s = if spread > 1e-15 {
        std::f64::consts::SQRT_2 / spread
    } else {
        1.0
    };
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
        return Err(GeometryError::TooFewPoints {
            needed: 8,
            got: usable.len(),
        });
    }
    let t0 = hartley(usable.iter().map(|c| c.x0));
    let t1 = hartley(usable.iter().map(|c| c.x1));
    let row_of = |c: &Correspondence| {
        let p0 = t0 * homogeneous(c.x0);
        let p1 = t1 * homogeneous(c.x1);
        nalgebra::SVector::<f64, 9>::from_fn(|k, _| c.weight * p1[k / 3] * p0[k % 3])
    };
    let map_back = |e: &[f64]| {
        let normalized = Matrix3::new(e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], e[8]);
        let e = t1.transpose() * normalized * t0;
        closest_essential(&e).ok_or(GeometryError::Degenerate("essential projection SVD failed"))
    };
    // A minimal sample (RANSAC's): the exact null vector of the 8×9 system by elimination,
    // not the eigen-decomposition below: RANSAC's eight-point in a third of the instructions.
    if usable.len() == 8 {
        let mut a = nalgebra::SMatrix::<f64, 8, 9>::zeros();
        for (r, c) in usable.iter().enumerate() {
            a.set_row(r, &row_of(c).transpose());
        }
        if let Some(e) = null_vector_8x9(a) {
            return map_back(e.as_slice());
        }
    }
    // Normal equations AᵀA (9×9) rather than the SVD of the n×9 A: the same null vector,
    // a fixed-size eigen-decomposition, and no allocation.
    let mut ata = nalgebra::SMatrix::<f64, 9, 9>::zeros();
    for c in &usable {
        let row = row_of(c);
        ata += row * row.transpose();
    }
    let eigen = nalgebra::SymmetricEigen::new(ata);
    let (smallest, _) = eigen
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .ok_or(GeometryError::Degenerate("eight-point eigen-decomposition empty"))?;
    map_back(eigen.eigenvectors.column(smallest).as_slice())
}

/// The unit null vector of an 8×9 matrix of rank 8, by Gaussian elimination with full pivoting
/// and back-substitution with the last (free) unknown set to 1; `None` where a pivot is below
/// 10⁻¹² of the first (rank below 8: the null space is not a line).
fn null_vector_8x9(mut a: nalgebra::SMatrix<f64, 8, 9>) -> Option<nalgebra::SVector<f64, 9>> {
    let mut columns: [usize; 9] = std::array::from_fn(|k| k);
    let mut first_pivot = 0.0;
    for k in 0..8 {
        let (mut pr, mut pc, mut best) = (k, k, 0.0);
        for c in k..9 {
            for r in k..8 {
                if a[(r, c)].abs() > best {
                    (pr, pc, best) = (r, c, a[(r, c)].abs());
                }
            }
        }
        if k == 0 {
            first_pivot = best;
        }
        if best <= 1e-12 * first_pivot || best == 0.0 {
            return None;
        }
        a.swap_rows(k, pr);
        a.swap_columns(k, pc);
        columns.swap(k, pc);
        for r in k + 1..8 {
            let f = a[(r, k)] / a[(k, k)];
            for c in k..9 {
                a[(r, c)] -= f * a[(k, c)];
            }
        }
    }
    let mut y = [0.0; 9];
    y[8] = 1.0;
    for k in (0..8).rev() {
        let tail: f64 = (k + 1..9).map(|c| a[(k, c)] * y[c]).sum();
        y[k] = -tail / a[(k, k)];
    }
    let mut x = nalgebra::SVector::<f64, 9>::zeros();
    for (k, &c) in columns.iter().enumerate() {
        x[c] = y[k];
    }
    Some(x.normalize())
}

/// Eight-point on all correspondences, iteratively re-weighted: each pass multiplies the
/// confidence weights by `1 / (1 + (d / scale)²)` of the previous solution's Sampson distance.
pub fn eight_point_irls(
    correspondences: &[Correspondence],
    scale: f64,
    passes: usize,
) -> Result<Matrix3<f64>, GeometryError> {
    let mut e = eight_point(correspondences)?;
    for _ in 0..passes {
        let reweighted: Vec<Correspondence> = correspondences
            .iter()
            .map(|c| Correspondence {
                weight: c.weight / (1.0 + (sampson_distance(&e, c) / scale).powi(2)),
                ..*c
            })
            .collect();
        match eight_point(&reweighted) {
            Ok(next) => e = next,
            Err(_) => break,
        }
    }
    Ok(e)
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
    correspondences.iter().filter(|c| in_front(pose, c)).count()
}

/// Whether a correspondence triangulates in front of camera 0 (the identity) and of `pose`.
pub fn in_front(pose: &Isometry3<f64>, c: &Correspondence) -> bool {
    let identity = Isometry3::identity();
    let views = [
        RayObservation {
            camera_from_world: &identity,
            normalized: c.x0,
            weight: 1.0,
        },
        RayObservation {
            camera_from_world: pose,
            normalized: c.x1,
            weight: 1.0,
        },
    ];
    triangulate(&views).is_some_and(|p| p.min_depth > 0.0)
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
        return Err(GeometryError::Degenerate(
            "no decomposition puts points in front of both cameras",
        ));
    }
    Ok(best.1)
}

/// `E = [t]ₓ R` of a relative pose.
pub fn essential_from_pose(pose: &Isometry3<f64>) -> Matrix3<f64> {
    pose.translation.vector.cross_matrix() * pose.rotation.to_rotation_matrix().matrix()
}

fn signed_sampson(e: &Matrix3<f64>, c: &Correspondence) -> f64 {
    let x0 = homogeneous(c.x0);
    let x1 = homogeneous(c.x1);
    let ex0 = e * x0;
    let etx1 = e.transpose() * x1;
    let den = ex0.x * ex0.x + ex0.y * ex0.y + etx1.x * etx1.x + etx1.y * etx1.y;
    if den <= 0.0 {
        0.0
    } else {
        x1.dot(&ex0) / den.sqrt()
    }
}

fn perturb(pose: &Isometry3<f64>, d: &[f64; 5], basis: &(Vector3<f64>, Vector3<f64>)) -> Isometry3<f64> {
    let rotation = UnitQuaternion::from_scaled_axis(Vector3::new(d[0], d[1], d[2])) * pose.rotation;
    let t = (pose.translation.vector + basis.0 * d[3] + basis.1 * d[4]).normalize();
    Isometry3::from_parts(Translation3::from(t), rotation)
}

/// Gold-standard step: Levenberg–Marquardt on the weighted Sampson error of a relative pose
/// (5 degrees of freedom: rotation and translation direction), numeric Jacobian. The
/// eight-point algorithm minimises an algebraic error that is biased with a person's narrow
/// field of view; this minimises the first-order geometric error instead.
pub fn refine_relative_pose(
    pose: &Isometry3<f64>,
    correspondences: &[Correspondence],
    iterations: usize,
) -> Isometry3<f64> {
    let cost = |p: &Isometry3<f64>| -> f64 {
        let e = essential_from_pose(p);
        correspondences
            .iter()
            .map(|c| c.weight * signed_sampson(&e, c).powi(2))
            .sum()
    };
    let mut pose = *pose;
    let mut current = cost(&pose);
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        let basis = super::tangent_basis(&pose.translation.vector);
        let e0 = essential_from_pose(&pose);
        let r0: Vec<f64> = correspondences
            .iter()
            .map(|c| c.weight.sqrt() * signed_sampson(&e0, c))
            .collect();
        let h = 1e-7;
        let columns: Vec<Vec<f64>> = (0..5)
            .map(|k| {
                let mut d = [0.0; 5];
                d[k] = h;
                let e = essential_from_pose(&perturb(&pose, &d, &basis));
                correspondences
                    .iter()
                    .zip(&r0)
                    .map(|(c, r)| (c.weight.sqrt() * signed_sampson(&e, c) - r) / h)
                    .collect()
            })
            .collect();
        let mut jtj = nalgebra::Matrix5::<f64>::zeros();
        let mut jtr = nalgebra::Vector5::<f64>::zeros();
        for a in 0..5 {
            jtr[a] = columns[a].iter().zip(&r0).map(|(j, r)| j * r).sum();
            for b in 0..5 {
                jtj[(a, b)] = columns[a].iter().zip(&columns[b]).map(|(x, y)| x * y).sum();
            }
        }
        let mut improved = false;
        for _ in 0..8 {
            let mut damped = jtj;
            for i in 0..5 {
                damped[(i, i)] += lambda * (jtj[(i, i)] + 1e-12);
            }
            let Some(step) = damped.cholesky().map(|c| c.solve(&(-jtr))) else {
                lambda *= 10.0;
                continue;
            };
            let candidate = perturb(&pose, &[step[0], step[1], step[2], step[3], step[4]], &basis);
            let c = cost(&candidate);
            if c < current {
                improved = (current - c) > 1e-12 * current;
                pose = candidate;
                current = c;
                lambda = (lambda * 0.3).max(1e-12);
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

const SAMPLE: usize = 8;

#[derive(Clone, Copy, Debug)]
pub struct RansacOptions {
    /// Inlier threshold on the Sampson distance, normalised units.
    pub threshold: f64,
    /// Drawn whatever the inlier ratio says: with a person's narrow field of view even
    /// all-inlier minimal samples are noisy, so the adaptive stop alone quits too early.
    pub min_iterations: usize,
    pub max_iterations: usize,
    /// Correspondences per hypothesis: 8 is minimal; a few more make each least-squares
    /// hypothesis far less noise-sensitive on a person's narrow spread of points.
    pub sample_size: usize,
    /// Stop once the probability of having drawn an all-inlier sample exceeds this.
    pub confidence: f64,
}

impl Default for RansacOptions {
    fn default() -> Self {
        Self {
            threshold: 0.005,
            min_iterations: 300,
            max_iterations: 2000,
            sample_size: SAMPLE,
            confidence: 0.999,
        }
    }
}

#[derive(Clone, Debug)]
pub struct RelativePose {
    /// `camera1_from_camera0`, `‖t‖ = 1`.
    pub camera1_from_camera0: Isometry3<f64>,
    pub essential: Matrix3<f64>,
    pub inliers: Vec<bool>,
}

/// Scores a model (MSAC: each inlier in front of both cameras under the model's best
/// decomposition adds `w (τ² − d²)`, so among models with equal support the tighter fit wins),
/// with that decomposition and mask.
fn verify(e: &Matrix3<f64>, usable: &[Correspondence], threshold: f64) -> Option<(f64, Isometry3<f64>, Vec<bool>)> {
    let distances: Vec<f64> = usable.iter().map(|c| sampson_distance(e, c)).collect();
    let mask: Vec<bool> = distances.iter().map(|&d| d < threshold).collect();
    let inliers = select(usable, &mask);
    if inliers.len() < 8 {
        return None;
    }
    let pose = pose_from_essential(e, &inliers).ok()?;
    let mut score = 0.0;
    let mask: Vec<bool> = usable
        .iter()
        .zip(&mask)
        .zip(&distances)
        .map(|((c, &inlier), &d)| {
            let front = inlier && in_front(&pose, c);
            if front {
                score += c.weight * (threshold * threshold - d * d);
            }
            front
        })
        .collect();
    Some((score, pose, mask))
}

/// LO-RANSAC over minimal eight-point samples: each model that beats the best MSAC score
/// is verified by cheirality (only inliers in front of both cameras count, which rejects the
/// degenerate models that fit many points with an epipole inside the person) and then
/// locally optimised by least-squares refits on its inliers.
pub fn relative_pose_ransac(
    correspondences: &[Correspondence],
    options: &RansacOptions,
    rng: &mut (impl Rng + Clone),
) -> Result<RelativePose, GeometryError> {
    let usable: Vec<Correspondence> = correspondences.iter().copied().filter(|c| c.weight > 0.0).collect();
    let n = usable.len();
    if n < 8 {
        return Err(GeometryError::TooFewPoints { needed: 8, got: n });
    }
    let t2 = options.threshold * options.threshold;
    let quick_score = |e: &Matrix3<f64>| -> f64 {
        usable
            .iter()
            .map(|c| c.weight * (t2 - sampson_distance(e, c).powi(2)).max(0.0))
            .sum()
    };

    // (score, E, pose, inlier mask)
    type Best = (f64, Matrix3<f64>, Isometry3<f64>, Vec<bool>);
    let mut best: Option<Best> = None;
    let mut needed = options.max_iterations;
    let limit = |needed: usize| needed.max(options.min_iterations).min(options.max_iterations);
    let sample_size = options.sample_size.clamp(8, n);
    // The hypotheses and their quick scores are computed ahead in parallel (`ransac::run`);
    // judging them, below, is the sequential part.
    let fit = |picked: Option<&Vec<usize>>| {
        // The first hypothesis is the robust least-squares fit to everything (eight-point
        // re-weighted by a Cauchy function of the Sampson distance): minimal samples of a
        // person's joints are badly conditioned, and this one costs a handful of solves.
        let e = match picked {
            None => eight_point_irls(&usable, options.threshold, 10),
            Some(indices) => eight_point(&indices.iter().map(|&i| usable[i]).collect::<Vec<_>>()),
        };
        e.ok().map(|e| (e, quick_score(&e)))
    };
    let draw = |rng: &mut _| sample(rng, n, sample_size).into_vec();
    super::ransac::run(rng, limit(needed), draw, fit, |iteration, hypothesis| {
        let Some((e, quick)) = hypothesis else {
            return limit(needed);
        };
        let best_score = best.as_ref().map_or(0.0, |b| b.0);
        if quick <= best_score {
            return limit(needed);
        }
        let Some((mut score, mut pose, mut mask)) = verify(&e, &usable, options.threshold) else {
            return limit(needed);
        };
        if score <= best_score {
            return limit(needed);
        }
        let mut e = e;
        // Local optimisation (LO-RANSAC's iterative scheme): least-squares refits on the
        // inliers of a shrinking threshold, each judged at the real threshold. Minimal
        // samples of a person's joints are badly conditioned; the refits carry a rough
        // model into the basin of the all-inlier least-squares fit.
        let mut current = e;
        for factor in [4.0, 3.0, 2.0, 1.5, 1.0, 1.0] {
            let Some((_, _, wide_mask)) = verify(&current, &usable, options.threshold * factor) else {
                break;
            };
            let Ok(refit) = eight_point(&select(&usable, &wide_mask)) else {
                break;
            };
            current = refit;
            if let Some((s, p, m)) = verify(&refit, &usable, options.threshold) {
                if s > score {
                    (score, pose, mask, e) = (s, p, m, refit);
                }
            }
        }
        // Then the geometric refinement on the (widened) inliers, judged the same way.
        if let Some((_, _, wide_mask)) = verify(&e, &usable, options.threshold * 2.0) {
            let refined = refine_relative_pose(&pose, &select(&usable, &wide_mask), 20);
            if let Some((s, p, m)) = verify(&essential_from_pose(&refined), &usable, options.threshold) {
                if s > score {
                    (score, pose, mask, e) = (s, p, m, essential_from_pose(&refined));
                }
            }
        }
        let ratio = mask.iter().filter(|&&m| m).count() as f64 / n as f64;
        let all_inlier = ratio.powi(sample_size as i32);
        if all_inlier > 1.0 - 1e-12 {
            needed = iteration;
        } else if all_inlier > 0.0 {
            needed = ((1.0 - options.confidence).ln() / (1.0 - all_inlier).ln()).ceil() as usize;
        }
        best = Some((score, e, pose, mask));
        limit(needed)
    });
    let (_, essential, pose, mask) = best.ok_or(GeometryError::Degenerate(
        "no RANSAC sample gave an essential matrix with points in front of both cameras",
    ))?;
    // Report the mask in terms of the caller's slice.
    let mut it = mask.into_iter();
    let inliers = correspondences
        .iter()
        .map(|c| c.weight > 0.0 && it.next().unwrap_or(false))
        .collect();
    Ok(RelativePose {
        camera1_from_camera0: pose,
        essential,
        inliers,
    })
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
            .map(|_| {
                Point3::from(
                    (target.coords
                        + nalgebra::Vector3::new(
                            rng.random_range(-0.6..0.6),
                            rng.random_range(-0.9..0.9),
                            rng.random_range(-0.4..0.4),
                        ))
                        / scale,
                )
            })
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
            .map(|p| Correspondence {
                x0: project(&Isometry3::identity(), p).unwrap(),
                x1: project(&pose, p).unwrap(),
                weight: 1.0,
            })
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
    fn a_minimal_sample_gives_the_pose_and_the_least_squares_null_vector() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let (pose, points) = scene(&mut rng);
        let corr: Vec<_> = points
            .iter()
            .take(8)
            .map(|p| Correspondence {
                x0: project(&Isometry3::identity(), p).unwrap(),
                x1: project(&pose, p).unwrap(),
                weight: rng.random_range(0.3..1.0),
            })
            .collect();
        let e = eight_point(&corr).unwrap();
        let got = pose_from_essential(&e, &corr).unwrap();
        assert!(rotation_angle(&got, &pose) < 1e-8, "{}", rotation_angle(&got, &pose));
        assert!((got.translation.vector - pose.translation.vector).norm() < 1e-8);
        // Noisy rows: elimination finds the vector that AᵀA's eigen-decomposition does.
        let a = nalgebra::SMatrix::<f64, 8, 9>::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let x = null_vector_8x9(a).unwrap();
        assert!((a * x).norm() < 1e-12, "|Ax| = {}", (a * x).norm());
        let eigen = nalgebra::SymmetricEigen::new(a.transpose() * a);
        let smallest = eigen.eigenvalues.imin();
        let want = eigen.eigenvectors.column(smallest);
        assert!(x.dot(&want).abs() > 1.0 - 1e-10, "{}", x.dot(&want));
        // Rank 7: no single null vector, and no answer from elimination.
        let mut deficient = a;
        let copy = deficient.row(0) * 2.0 - deficient.row(3);
        deficient.set_row(7, &copy);
        assert!(null_vector_8x9(deficient).is_none());
    }

    #[test]
    fn ransac_rejects_outliers_and_is_seeded() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (pose, points) = scene(&mut rng);
        let mut corr: Vec<_> = points
            .iter()
            .map(|p| Correspondence {
                x0: project(&Isometry3::identity(), p).unwrap(),
                x1: project(&pose, p).unwrap(),
                weight: 1.0,
            })
            .collect();
        for c in corr.iter_mut().step_by(5) {
            c.x1 += Vector2::new(0.1, -0.07);
        }
        let options = RansacOptions {
            threshold: 1e-4,
            ..Default::default()
        };
        let a = relative_pose_ransac(&corr, &options, &mut ChaCha8Rng::seed_from_u64(3)).unwrap();
        let b = relative_pose_ransac(&corr, &options, &mut ChaCha8Rng::seed_from_u64(3)).unwrap();
        assert_eq!(a.camera1_from_camera0, b.camera1_from_camera0);
        assert!(rotation_angle(&a.camera1_from_camera0, &pose) < 1e-8);
        let outliers_flagged = a.inliers.iter().step_by(5).all(|&m| !m);
        assert!(outliers_flagged);
    }

    #[test]
    fn too_few_points_is_an_error() {
        let c = Correspondence {
            x0: Vector2::zeros(),
            x1: Vector2::zeros(),
            weight: 1.0,
        };
        assert!(matches!(eight_point(&[c; 7]), Err(GeometryError::TooFewPoints { .. })));
    }
}
