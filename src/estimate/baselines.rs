//! The classical baselines of BRIEF §4.

use nalgebra::Isometry3;
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::bundle::{bundle_adjust, BundleOptions, Robust};
use super::{Estimate, EstimateError, Method};
use crate::geometry::essential::{relative_pose_ransac, Correspondence, RansacOptions};
use crate::geometry::pnp::{pnp_ransac, PnpRansacOptions, PointCorrespondence};
use crate::geometry::triangulate::{triangulate, RayObservation};
use crate::scene::{Frame, Skeleton3, JOINT_COUNT};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BaselineOptions {
    /// Eight-point RANSAC inlier threshold (Sampson distance), pixels.
    pub essential_threshold_px: f64,
    /// PnP RANSAC inlier threshold (reprojection error), pixels.
    pub pnp_threshold_px: f64,
    pub robust: Robust,
    /// Robust loss scale, pixels.
    pub robust_scale_px: f64,
    /// Levenberg–Marquardt iterations of the bundle-adjusting baselines, at most; they stop
    /// earlier once a step lowers the cost by less than 10⁻¹⁰ of it. Single frames are badly
    /// conditioned, and LM crawls along their ridge: with a cap of 100, 46 of the 148 bundle
    /// adjustments of `ba`, `ba-ransac` and `ba-gt` on synthetic h36m per frame stopped at the
    /// cap, and 48 of 292 on the demo (the slowest took 474 and 66 193 iterations to stop).
    /// At 1000 `ba-ransac`'s median worst camera per frame on the demo fell from 29.1° to
    /// 12.7°: the baseline a careful engineer would run is run to convergence.
    pub bundle_iterations: usize,
    /// Hypotheses drawn by the eight-point RANSAC: at least, and at most (its adaptive count,
    /// from the best inlier ratio so far, stops anywhere between).
    pub essential_min_iterations: usize,
    pub essential_max_iterations: usize,
    /// Hypotheses drawn by the PnP RANSAC, at most.
    pub pnp_max_iterations: usize,
}

impl BaselineOptions {
    /// A quicker RANSAC, for when the result only centres the estimator's initial proposal.
    /// The cap of 200 eight-point hypotheses matters on single frames: on a person's 17 joints
    /// the best inlier ratio is often low enough for an adaptive count of 500–2000 (the
    /// default cap), which made this RANSAC more than half of `pt-points`' time with the
    /// paper's initialisation.
    pub fn quick() -> Self {
        Self {
            essential_min_iterations: 40,
            essential_max_iterations: 200,
            pnp_max_iterations: 100,
            ..Self::default()
        }
    }
}

impl Default for BaselineOptions {
    fn default() -> Self {
        Self {
            essential_threshold_px: 8.0,
            pnp_threshold_px: 15.0,
            robust: Robust::Cauchy,
            robust_scale_px: 10.0,
            bundle_iterations: 1000,
            essential_min_iterations: 300,
            essential_max_iterations: RansacOptions::default().max_iterations,
            pnp_max_iterations: 500,
        }
    }
}

/// Confidence-weighted DLT of every joint of every frame with the given cameras. Joints
/// triangulated behind a camera are dropped.
pub fn triangulate_frames(frames: &[Frame], camera_from_cam0: &[Isometry3<f64>]) -> Vec<Skeleton3> {
    frames
        .iter()
        .map(|frame| crate::scene::triangulate_views(&frame.views, camera_from_cam0))
        .collect()
}

/// Eight-point RANSAC on cameras 0–1 over all frames of the window, triangulation, PnP
/// RANSAC for the other cameras, and re-triangulation with all of them.
pub fn ransac8(
    frames: &[Frame],
    focal_px: &[f64],
    options: &BaselineOptions,
    rng: &mut (impl Rng + Clone),
) -> Result<Estimate, EstimateError> {
    let cameras = focal_px.len();
    let mut correspondences = Vec::new();
    let mut ids = Vec::new();
    for (f, frame) in frames.iter().enumerate() {
        for j in 0..JOINT_COUNT {
            if let (Some(a), Some(b)) = (frame.views[0][j], frame.views[1][j]) {
                correspondences.push(Correspondence {
                    x0: a.normalized,
                    x1: b.normalized,
                    weight: a.confidence.min(b.confidence),
                });
                ids.push((f, j));
            }
        }
    }
    if correspondences.len() < 8 {
        return Err(EstimateError::TooFewCorrespondences {
            got: correspondences.len(),
        });
    }
    let focal01 = 0.5 * (focal_px[0] + focal_px[1]);
    let relative = relative_pose_ransac(
        &correspondences,
        &RansacOptions {
            threshold: options.essential_threshold_px / focal01,
            min_iterations: options.essential_min_iterations,
            max_iterations: options.essential_max_iterations,
            ..Default::default()
        },
        rng,
    )
    .map_err(|source| EstimateError::Camera { camera: 1, source })?;
    let mut poses = vec![Isometry3::identity(); cameras];
    poses[1] = relative.camera1_from_camera0;
    // Joints from cameras 0–1 (RANSAC inliers in front of both).
    let mut pair_points: Vec<Skeleton3> = vec![[None; JOINT_COUNT]; frames.len()];
    for ((&(f, j), c), inlier) in ids.iter().zip(&correspondences).zip(&relative.inliers) {
        if !inlier {
            continue;
        }
        let rays = [
            RayObservation {
                camera_from_world: &poses[0],
                normalized: c.x0,
                weight: 1.0,
            },
            RayObservation {
                camera_from_world: &poses[1],
                normalized: c.x1,
                weight: 1.0,
            },
        ];
        pair_points[f][j] = triangulate(&rays).filter(|t| t.min_depth > 0.0).map(|t| t.point);
    }
    for k in 2..cameras {
        let points: Vec<PointCorrespondence> = frames
            .iter()
            .zip(&pair_points)
            .flat_map(|(frame, skeleton)| {
                (0..JOINT_COUNT).filter_map(move |j| {
                    let point = skeleton[j]?;
                    let o = frame.views[k][j]?;
                    Some(PointCorrespondence {
                        point,
                        normalized: o.normalized,
                        weight: o.confidence,
                    })
                })
            })
            .collect();
        let pnp_options = PnpRansacOptions {
            threshold: options.pnp_threshold_px / focal_px[k],
            max_iterations: options.pnp_max_iterations,
            ..Default::default()
        };
        let (pose, _) =
            pnp_ransac(&points, &pnp_options, rng).map_err(|source| EstimateError::Camera { camera: k, source })?;
        poses[k] = pose;
    }
    let joints = triangulate_frames(frames, &poses);
    Ok(Estimate {
        camera_from_cam0: poses,
        joints,
    })
}

fn bundle(
    frames: &[Frame],
    focal_px: &[f64],
    start: &[Isometry3<f64>],
    joints: &[Skeleton3],
    options: &BaselineOptions,
) -> Estimate {
    let mean_focal = focal_px.iter().sum::<f64>() / focal_px.len() as f64;
    let bundle_options = BundleOptions {
        max_iterations: options.bundle_iterations,
        robust: options.robust,
        robust_scale: options.robust_scale_px / mean_focal,
        ..BundleOptions::default()
    };
    let result = bundle_adjust(frames, start, joints, &bundle_options);
    Estimate {
        camera_from_cam0: result.camera_from_cam0,
        joints: result.joints,
    }
}

/// The paper's "BA": every camera starts at the reference camera's orientation, camera
/// centres one unit along camera 0's x axis, and every joint one unit in front of camera 0
/// on its ray.
pub fn identity_start(frames: &[Frame], cameras: usize) -> (Vec<Isometry3<f64>>, Vec<Skeleton3>) {
    let mut poses = vec![Isometry3::identity(); cameras];
    for pose in poses.iter_mut().skip(1) {
        pose.translation.vector = nalgebra::Vector3::new(-1.0, 0.0, 0.0);
    }
    let joints = frames
        .iter()
        .map(|frame| {
            std::array::from_fn(|j| {
                frame.views[0][j].map(|o| nalgebra::Point3::new(o.normalized.x, o.normalized.y, 1.0))
            })
        })
        .collect();
    (poses, joints)
}

/// Runs one baseline on a window. `truth` is the ground-truth `camera_from_cam0`
/// (normalised), needed by `calibrated` and `ba-gt`.
pub fn run_baseline(
    method: Method,
    frames: &[Frame],
    focal_px: &[f64],
    truth: Option<&[Isometry3<f64>]>,
    options: &BaselineOptions,
    rng: &mut (impl Rng + Clone),
) -> Result<Estimate, EstimateError> {
    let cameras = focal_px.len();
    match method {
        Method::Calibrated => {
            let truth = truth.ok_or(EstimateError::NeedsGroundTruth { method: method.name() })?;
            Ok(Estimate {
                camera_from_cam0: truth.to_vec(),
                joints: triangulate_frames(frames, truth),
            })
        }
        Method::Ransac8 => ransac8(frames, focal_px, options, rng),
        Method::Ba => {
            let (poses, joints) = identity_start(frames, cameras);
            Ok(bundle(frames, focal_px, &poses, &joints, options))
        }
        Method::BaRansac => {
            let start = ransac8(frames, focal_px, options, rng)?;
            Ok(bundle(
                frames,
                focal_px,
                &start.camera_from_cam0,
                &start.joints,
                options,
            ))
        }
        Method::Pt | Method::PtPoints => {
            unreachable!("Probabilistic Triangulation runs through probtri::run_pt, not run_baseline")
        }
        Method::BaGt => {
            let truth = truth.ok_or(EstimateError::NeedsGroundTruth { method: method.name() })?;
            let joints = triangulate_frames(frames, truth);
            Ok(bundle(frames, focal_px, truth, &joints, options))
        }
    }
}
