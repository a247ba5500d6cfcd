//! Similarity alignment (Umeyama) and the gauge every estimate is expressed in.
//!
//! **Umeyama (1991).** For point sets `a_i`, `b_i` with means `μ_a`, `μ_b`, variance `σ_a²`
//! and covariance `Σ = (1/n) Σ (b_i − μ_b)(a_i − μ_a)ᵀ = U D Vᵀ`, the similarity minimising
//! `Σ ‖b_i − (s R a_i + t)‖²` is `R = U S Vᵀ` with `S = diag(1, 1, det(U)det(V))`,
//! `s = tr(D S) / σ_a²` and `t = μ_b − s R μ_a`.
//!
//! **Gauge.** Extrinsics from 2D evidence alone are defined up to a similarity. We fix it as
//! BRIEF §2 says: camera 0 is the world (`R₀ = I`, `t₀ = 0`) and the scale is such that
//! camera 1's translation has unit norm, `‖t₁‖ = 1`. A [`Gauge`] remembers the transform and
//! the scale so that normalised results can be taken back to world units.
//!
//! # Pitfalls
//! - Without the `S` correction Umeyama returns a reflection for noisy, nearly planar data.
//! - Scaling a scene scales camera translations and points alike; rotations and normalised
//!   image coordinates are unchanged. Forgetting to scale `t` is the classic gauge bug.
//! - The gauge needs `‖t₁‖ > 0`: two cameras at one centre (pure rotation) have no scale.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Similarity3, Translation3, UnitQuaternion, Vector3};

use super::GeometryError;

/// The similarity `b ≈ s R a + t` that best maps `a` onto `b`.
pub fn umeyama(a: &[Point3<f64>], b: &[Point3<f64>], with_scale: bool) -> Result<Similarity3<f64>, GeometryError> {
    if a.len() != b.len() || a.len() < 3 {
        return Err(GeometryError::TooFewPoints {
            needed: 3,
            got: a.len().min(b.len()),
        });
    }
    let n = a.len() as f64;
    let mean_a = a.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let mean_b = b.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let var_a = a.iter().map(|p| (p.coords - mean_a).norm_squared()).sum::<f64>() / n;
    if var_a <= 1e-300 {
        return Err(GeometryError::Degenerate("Umeyama: source points coincide"));
    }
    let cov = a.iter().zip(b).fold(Matrix3::zeros(), |s, (pa, pb)| {
        s + (pb.coords - mean_b) * (pa.coords - mean_a).transpose()
    }) / n;
    let svd = cov.svd(true, true);
    let (u, v_t) = (
        svd.u.ok_or(GeometryError::Degenerate("Umeyama SVD failed"))?,
        svd.v_t.ok_or(GeometryError::Degenerate("Umeyama SVD failed"))?,
    );
    let mut s = Vector3::new(1.0, 1.0, 1.0);
    if u.determinant() * v_t.determinant() < 0.0 {
        s.z = -1.0;
    }
    let r = u * Matrix3::from_diagonal(&s) * v_t;
    let scale = if with_scale {
        svd.singular_values.dot(&s) / var_a
    } else {
        1.0
    };
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let t = mean_b - scale * (rotation * mean_a);
    Ok(Similarity3::from_parts(Translation3::from(t), rotation, scale))
}

/// The transform from world coordinates to the normalised gauge (camera 0 = world,
/// `‖t₁‖ = 1`), and back.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Gauge {
    pub cam0_from_world: Isometry3<f64>,
    /// World units per normalised unit: the original `‖t₁‖`.
    pub scale: f64,
}

impl Gauge {
    /// The gauge of a set of `camera_from_world` poses (at least two).
    pub fn from_poses(camera_from_world: &[Isometry3<f64>]) -> Result<Self, GeometryError> {
        if camera_from_world.len() < 2 {
            return Err(GeometryError::TooFewCameras(camera_from_world.len()));
        }
        let cam0_from_world = camera_from_world[0];
        let cam1_from_cam0 = camera_from_world[1] * cam0_from_world.inverse();
        let scale = cam1_from_cam0.translation.vector.norm();
        if scale.is_nan() || scale <= 1e-12 {
            return Err(GeometryError::Degenerate(
                "the first two cameras share a centre: the gauge has no scale",
            ));
        }
        Ok(Self { cam0_from_world, scale })
    }

    /// `camera_from_world` (world units) → `camera_from_cam0` (normalised).
    pub fn normalize_pose(&self, camera_from_world: &Isometry3<f64>) -> Isometry3<f64> {
        let mut pose = camera_from_world * self.cam0_from_world.inverse();
        pose.translation.vector /= self.scale;
        pose
    }

    /// `camera_from_cam0` (normalised) → `camera_from_world` (world units).
    pub fn denormalize_pose(&self, camera_from_cam0: &Isometry3<f64>) -> Isometry3<f64> {
        let mut pose = *camera_from_cam0;
        pose.translation.vector *= self.scale;
        pose * self.cam0_from_world
    }

    pub fn normalize_point(&self, point_world: &Point3<f64>) -> Point3<f64> {
        Point3::from((self.cam0_from_world * point_world).coords / self.scale)
    }

    pub fn denormalize_point(&self, point_cam0: &Point3<f64>) -> Point3<f64> {
        self.cam0_from_world.inverse() * Point3::from(point_cam0.coords * self.scale)
    }
}

/// Puts arbitrary poses (any gauge) into the normalised gauge; returns the gauge used.
pub fn normalize_poses(camera_from_world: &[Isometry3<f64>]) -> Result<(Vec<Isometry3<f64>>, Gauge), GeometryError> {
    let gauge = Gauge::from_poses(camera_from_world)?;
    Ok((
        camera_from_world.iter().map(|p| gauge.normalize_pose(p)).collect(),
        gauge,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::look_at;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn umeyama_recovers_a_known_similarity() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let truth = Similarity3::from_parts(
            Translation3::new(0.3, -1.0, 2.0),
            UnitQuaternion::from_euler_angles(0.4, -0.2, 1.1),
            2.5,
        );
        let a: Vec<_> = (0..20)
            .map(|_| Point3::new(rng.random(), rng.random(), rng.random()))
            .collect();
        let b: Vec<_> = a.iter().map(|p| truth * p).collect();
        let got = umeyama(&a, &b, true).unwrap();
        assert!((got.scaling() - 2.5).abs() < 1e-10);
        for (pa, pb) in a.iter().zip(&b) {
            assert!((got * pa - pb).norm() < 1e-10);
        }
    }

    #[test]
    fn gauge_round_trips_and_fixes_camera_one_scale() {
        let poses = [
            look_at(Point3::new(4.0, 0.0, 1.5), Point3::origin(), Vector3::z()),
            look_at(Point3::new(0.0, 4.5, 1.2), Point3::origin(), Vector3::z()),
            look_at(Point3::new(-3.5, -2.0, 2.0), Point3::origin(), Vector3::z()),
        ];
        let (normalized, gauge) = normalize_poses(&poses).unwrap();
        assert!(normalized[0].rotation.angle() < 1e-12 && normalized[0].translation.vector.norm() < 1e-12);
        assert!((normalized[1].translation.vector.norm() - 1.0).abs() < 1e-12);
        let point = Point3::new(0.2, 0.1, 1.0);
        let n = gauge.normalize_point(&point);
        for (pose, norm_pose) in poses.iter().zip(&normalized) {
            // Same image before and after normalisation.
            let a = pose * point;
            let b = norm_pose * n;
            assert!((a.xy() / a.z - b.xy() / b.z).norm() < 1e-12);
            assert!((gauge.denormalize_pose(norm_pose).to_homogeneous() - pose.to_homogeneous()).norm() < 1e-10);
        }
        assert!((gauge.denormalize_point(&n) - point).norm() < 1e-12);
    }

    #[test]
    fn gauge_needs_two_distinct_centres() {
        let p = look_at(Point3::new(4.0, 0.0, 1.5), Point3::origin(), Vector3::z());
        assert!(Gauge::from_poses(&[p]).is_err());
        assert!(Gauge::from_poses(&[p, p]).is_err());
    }
}
