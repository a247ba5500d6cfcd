//! Analyses the debugger shows beside a trace, computed here so that they can be tested without
//! a UI: a 2D embedding of an iteration's samples, and the likelihood along a one-parameter
//! sweep of one camera's rotation.
//!
//! Embedding: each hypothesis is the tangent vector `(log(R_k R̄_kᵀ), c_k − c̄_k)` of its
//! non-reference cameras about the posterior mean (rotation vector in radians, centre in
//! normalised units), stacked; the 2D coordinates are its projection on the two leading
//! principal axes of the weighted cloud.
//!
//! Sweep: camera `k` is turned by `θ` about an axis of its own frame, keeping its centre
//! (`R' = R(axis, θ) · R`, `t' = −R' c`), or its translation direction is turned by `θ` about
//! one of the two axes perpendicular to it (`t' = R(u, θ) · t`, `R` and `‖t‖` kept), and every
//! likelihood is evaluated on the same evidence. Curves are shifted so that each one's maximum is 0, since only their shapes
//! compare across likelihoods.
//!
//! Pitfalls: the rotation log is taken of `R_k R̄_kᵀ`, not of `R_k − R̄_k`, so that samples near
//! ±180° stay near each other only when they are; a sweep through the ground truth needs the
//! truth in the estimate's gauge (camera 0 = identity, ‖t₁‖ = 1).

use nalgebra::{DMatrix, Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::estimate::probtri::likelihood::{log_likelihood, Evidence, LikelihoodKind, LikelihoodOptions};
use crate::geometry::camera_center;
use crate::geometry::Camera;
use crate::scene::heatmap::Heatmaps;
use crate::scene::Frame;

/// Tangent coordinates of one hypothesis about `center` (cameras 1..K).
fn tangent(poses: &[Isometry3<f64>], center: &[Isometry3<f64>]) -> Vec<f64> {
    let mut v = Vec::with_capacity(6 * poses.len().saturating_sub(1));
    for (p, c) in poses.iter().zip(center).skip(1) {
        let r = (p.rotation * c.rotation.inverse()).scaled_axis();
        let d = camera_center(p) - camera_center(c);
        v.extend([r.x, r.y, r.z, d.x, d.y, d.z]);
    }
    v
}

/// Weighted PCA of hypotheses about `center`: 2D coordinates per sample (same order) and the
/// share of the weighted variance each of the two axes explains.
pub fn embed_samples(samples: &[(&[Isometry3<f64>], f64)], center: &[Isometry3<f64>]) -> (Vec<[f64; 2]>, [f64; 2]) {
    let rows: Vec<Vec<f64>> = samples.iter().map(|(p, _)| tangent(p, center)).collect();
    let dim = rows.first().map_or(0, Vec::len);
    if rows.len() < 2 || dim == 0 {
        return (vec![[0.0, 0.0]; rows.len()], [0.0, 0.0]);
    }
    let total_weight: f64 = samples.iter().map(|(_, w)| w.max(0.0)).sum();
    // Uniform weights when all are zero (e.g. the first iteration of a degenerate run).
    let weight = |i: usize| {
        if total_weight > 0.0 {
            samples[i].1.max(0.0) / total_weight
        } else {
            1.0 / samples.len() as f64
        }
    };
    let mut mean = vec![0.0; dim];
    for (i, r) in rows.iter().enumerate() {
        mean.iter_mut().zip(r).for_each(|(m, x)| *m += weight(i) * x);
    }
    // Rows scaled by √w so that AᵀA is the weighted covariance.
    let a = DMatrix::from_fn(rows.len(), dim, |i, j| weight(i).sqrt() * (rows[i][j] - mean[j]));
    let svd = a.svd(false, true);
    let Some(v_t) = svd.v_t else {
        return (vec![[0.0, 0.0]; rows.len()], [0.0, 0.0]);
    };
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
    let variance: f64 = svd.singular_values.iter().map(|s| s * s).sum();
    let axis = |n: usize| order.get(n).map(|&i| v_t.row(i).transpose());
    let (Some(a0), Some(a1)) = (axis(0), axis(1).or_else(|| axis(0).map(|a| a * 0.0))) else {
        return (vec![[0.0, 0.0]; rows.len()], [0.0, 0.0]);
    };
    let coords = rows
        .iter()
        .map(|r| {
            let centred: Vec<f64> = r.iter().zip(&mean).map(|(x, m)| x - m).collect();
            let dot = |axis: &nalgebra::DVector<f64>| centred.iter().zip(axis.iter()).map(|(x, a)| x * a).sum::<f64>();
            [dot(&a0), dot(&a1)]
        })
        .collect();
    let share = |n: usize| {
        order.get(n).map_or(0.0, |&i| {
            svd.singular_values[i].powi(2) / variance.max(f64::MIN_POSITIVE)
        })
    };
    (coords, [share(0), share(1)])
}

/// `camera_from_cam0` of camera `k` turned by `angle` (radians) about `axis_in_camera`, its
/// centre kept.
pub fn turn_camera(pose: &Isometry3<f64>, axis_in_camera: Vector3<f64>, angle: f64) -> Isometry3<f64> {
    let centre: Point3<f64> = camera_center(pose);
    let rotation = UnitQuaternion::from_scaled_axis(axis_in_camera.normalize() * angle) * pose.rotation;
    let t = -(rotation * centre.coords);
    Isometry3::from_parts(Translation3::from(t), rotation)
}

/// `camera_from_cam0` with its translation direction turned by `angle` about tangent axis
/// `tangent` (0 or 1) of `t`; rotation and `‖t‖` kept.
pub fn turn_translation(pose: &Isometry3<f64>, tangent: usize, angle: f64) -> Isometry3<f64> {
    let t = pose.translation.vector;
    let norm = t.norm();
    if norm == 0.0 {
        return *pose;
    }
    let (u, v) = crate::geometry::tangent_basis(&(t / norm));
    let axis = if tangent == 0 { u } else { v };
    let turned = UnitQuaternion::from_scaled_axis(axis.normalize() * angle) * t;
    Isometry3::from_parts(Translation3::from(turned), pose.rotation)
}

/// What a sweep varies.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SweepKind {
    /// Turn the camera about this axis of its own frame, its centre kept.
    Rotation(Vector3<f64>),
    /// Turn the translation direction about tangent axis 0 or 1.
    TranslationDirection(usize),
}

impl SweepKind {
    pub fn apply(&self, pose: &Isometry3<f64>, angle: f64) -> Isometry3<f64> {
        match *self {
            Self::Rotation(axis) => turn_camera(pose, axis, angle),
            Self::TranslationDirection(tangent) => turn_translation(pose, tangent, angle),
        }
    }
}

/// One likelihood's curve along a sweep, shifted so its maximum is 0 (`−∞` where masked).
#[derive(Clone, Debug, PartialEq)]
pub struct SweepCurve {
    pub kind: LikelihoodKind,
    pub log_likelihood: Vec<f64>,
}

/// The log-likelihood of every `kinds` along a sweep of camera `camera` through `poses`, at
/// `angles` (radians).
#[allow(clippy::too_many_arguments)]
pub fn rotation_sweep(
    frames: &[Frame],
    cameras: &[Camera],
    heatmaps: Option<Vec<Vec<Option<Heatmaps>>>>,
    base: &LikelihoodOptions,
    kinds: &[LikelihoodKind],
    poses: &[Isometry3<f64>],
    camera: usize,
    sweep: SweepKind,
    angles: &[f64],
) -> Vec<SweepCurve> {
    use rayon::prelude::*;
    kinds
        .iter()
        .map(|&kind| {
            let options = LikelihoodOptions { kind, ..*base };
            let evidence = Evidence::new(frames, cameras, &options, heatmaps.clone());
            let mut values: Vec<f64> = angles
                .par_iter()
                .map(|&angle| {
                    let mut turned = poses.to_vec();
                    turned[camera] = sweep.apply(&poses[camera], angle);
                    log_likelihood(&evidence, &turned, &options)
                })
                .collect();
            let best = values
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .fold(f64::NEG_INFINITY, f64::max);
            if best.is_finite() {
                values.iter_mut().for_each(|v| *v -= best);
            }
            SweepCurve {
                kind,
                log_likelihood: values,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(axis: Vector3<f64>, angle: f64, t: Vector3<f64>) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(t), UnitQuaternion::from_scaled_axis(axis * angle))
    }

    #[test]
    fn turning_keeps_the_centre_and_turns_by_the_angle() {
        let p = pose(Vector3::y(), 0.7, Vector3::new(0.3, -0.1, 2.0));
        let q = turn_camera(&p, Vector3::x(), 0.25);
        assert!((camera_center(&p) - camera_center(&q)).norm() < 1e-12);
        assert!((q.rotation.angle_to(&p.rotation) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn turning_the_translation_keeps_rotation_and_length() {
        let p = pose(Vector3::y(), 0.7, Vector3::new(0.3, -0.1, 2.0));
        for tangent in [0, 1] {
            let q = turn_translation(&p, tangent, 0.3);
            assert_eq!(q.rotation, p.rotation);
            let (t, u) = (p.translation.vector, q.translation.vector);
            assert!((t.norm() - u.norm()).abs() < 1e-12);
            assert!((t.angle(&u) - 0.3).abs() < 1e-12);
        }
    }

    #[test]
    fn embedding_finds_the_axis_the_samples_spread_along() {
        let center = vec![
            Isometry3::identity(),
            pose(Vector3::y(), 0.3, Vector3::new(1.0, 0.0, 0.0)),
        ];
        // Spread along camera 1's rotation about z only.
        let hypotheses: Vec<Vec<Isometry3<f64>>> = (-10..=10)
            .map(|i| {
                let mut h = center.clone();
                h[1] = turn_camera(&center[1], Vector3::z(), 0.01 * i as f64);
                h
            })
            .collect();
        let samples: Vec<(&[Isometry3<f64>], f64)> = hypotheses.iter().map(|h| (h.as_slice(), 1.0)).collect();
        let (coords, share) = embed_samples(&samples, &center);
        assert!(share[0] > 0.999, "first axis explains {share:?}");
        // Monotone along the first axis (up to the axis's sign), flat along the second.
        let first: Vec<f64> = coords.iter().map(|c| c[0]).collect();
        let increasing = first.windows(2).all(|w| w[1] > w[0]);
        let decreasing = first.windows(2).all(|w| w[1] < w[0]);
        assert!(increasing || decreasing);
        assert!(coords.iter().all(|c| c[1].abs() < 1e-9));
    }
}
