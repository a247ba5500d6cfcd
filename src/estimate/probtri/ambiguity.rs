//! Beyond the paper: the two ways a start found from few frames is most often wrong, and the
//! alternative start each one suggests.
//!
//! **The depth-reversed ("Necker") mirror.** Under weak perspective (a person small against its
//! distance from the cameras) the scene reflected through the plane normal to camera 0's axis
//! at the person's centroid `X̄`, `X' = X̄ + D(X − X̄)` with `D = diag(1, 1, −1)`, projects as the
//! original does into cameras `R' = D R D`, `t' = t + (R − R') X̄` (camera_from_cam0): a point
//! at `a = R(X − X̄)` from the centroid, which camera `k` sees at `b = R X̄ + t`, is seen by the
//! mirrored camera at `D a + b`: the same image point but for a shift of about
//! `2 (b_xy + a_xy) a_z / b_z²`, small where the person is small against its distance and near
//! the camera's axis. Camera 0 stays where it is.
//!
//! **One wrong camera.** Where the others agree, camera `k` is placed again from them alone:
//! the joints triangulated without view `k` (robust DLT), then linear PnP and Cauchy-reweighted
//! Levenberg–Marquardt against view `k`'s keypoints.
//!
//! On synthetic `h36m` per frame (4 px, 5 % outliers, seeds 0–3), 29 of `pt-points`' 200
//! answers had a camera more than 10° off; bundle adjustment from the truth scored higher on
//! 15 of them (the other 14 are the data's: bundle adjustment from the truth also ends more
//! than 10° off). Of those 15, nine were the mirror, all three cameras 130–180° off, and bundle
//! adjustment of the mirror ended at the truth's optimum; five had one camera 75–170° off, and
//! the resection of that camera found four of them.
//!
//! # Pitfalls
//! - The mirror is exact only in the weak-perspective limit: refine it (bundle adjustment)
//!   before scoring it.
//! - Both alternatives move camera 1's centre: the gauge `‖t₁‖ = 1` is restored here.
//! - Resection needs two other views of a joint; with two cameras only the mirror is offered.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use rayon::prelude::*;

use super::proposal::Hypothesis;
use crate::geometry::align::normalize_poses;
use crate::geometry::pnp::{pnp_linear, refine_pose_robust, PointCorrespondence};
use crate::geometry::triangulate::{triangulate_robust, RayObservation};
use crate::scene::{Frame, Skeleton3, JOINT_COUNT};

/// Cauchy passes of the resection's triangulation and of its pose refinement.
const ROBUST_PASSES: usize = 3;

/// A resected camera turned by less than this (°) is the camera it was: bundle adjustment would
/// bring it back, so it is not offered. On synthetic `h36m` per frame (seeds 0–7) the
/// resections of right cameras turned 0.6° (median); 30 of 813 turned more than 5°. The
/// resections that found a wrong camera's true pose turned 4.8–170°.
const RESECTION_MIN_TURN_DEG: f64 = 3.0;

/// An alternative to a start, with what it is.
pub struct Alternative {
    /// `mirror` or `camera k resected`, as the trace's `start_candidates` name it.
    pub source: String,
    pub poses: Hypothesis,
}

/// The mirror of `camera_from_cam0`, in the normalised gauge (`None` where no joint
/// triangulates in front of the cameras). `robust_scale` is the Cauchy scale (normalised image
/// units) of the triangulation.
pub fn mirror_alternative(
    frames: &[Frame],
    camera_from_cam0: &[Isometry3<f64>],
    robust_scale: f64,
) -> Option<Alternative> {
    let centroid = centroid(frames, camera_from_cam0, robust_scale)?;
    normalized(mirror(camera_from_cam0, &centroid)).map(|poses| Alternative {
        source: "mirror".to_string(),
        poses,
    })
}

/// For each camera `k ≥ 1` that the others place somewhere else, its resection, in the
/// normalised gauge; cameras in order (each camera's in parallel: none reads another's).
/// `robust_scale` is the Cauchy scale of the triangulation and of the pose refinement.
pub fn resection_alternatives(
    frames: &[Frame],
    camera_from_cam0: &[Isometry3<f64>],
    robust_scale: f64,
) -> Vec<Alternative> {
    (1..camera_from_cam0.len())
        .into_par_iter()
        .filter_map(|k| {
            let pose = resection(frames, camera_from_cam0, k, robust_scale)?;
            if pose.rotation.angle_to(&camera_from_cam0[k].rotation).to_degrees() < RESECTION_MIN_TURN_DEG {
                return None;
            }
            let mut poses = camera_from_cam0.to_vec();
            poses[k] = pose;
            // Numbered from 1, as the estimator's errors and the datasets' cam_01 … are.
            normalized(poses).map(|poses| Alternative {
                source: format!("camera {} resected", k + 1),
                poses,
            })
        })
        .collect()
}

/// The weak-perspective mirror about the plane through `centroid` normal to camera 0's axis.
pub fn mirror(camera_from_cam0: &[Isometry3<f64>], centroid: &Vector3<f64>) -> Hypothesis {
    let d = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
    camera_from_cam0
        .iter()
        .map(|pose| {
            let r = *pose.rotation.to_rotation_matrix().matrix();
            let mirrored = d * r * d;
            let t = pose.translation.vector + (r - mirrored) * centroid;
            Isometry3::from_parts(
                Translation3::from(t),
                // D R D is a rotation: det = det(R), and it is orthogonal.
                UnitQuaternion::from_matrix(&mirrored),
            )
        })
        .collect()
}

/// Robust triangulation of joint `j` of `frame` from every view but `skip` (`None` when fewer
/// than two views see it or it lands behind one of them).
fn triangulate_without(
    frame: &Frame,
    camera_from_cam0: &[Isometry3<f64>],
    j: usize,
    skip: Option<usize>,
    robust_scale: f64,
) -> Option<nalgebra::Point3<f64>> {
    let rays: Vec<RayObservation> = frame
        .views
        .iter()
        .zip(camera_from_cam0)
        .enumerate()
        .filter(|(k, _)| Some(*k) != skip)
        .filter_map(|(_, (view, pose))| {
            view[j].map(|o| RayObservation {
                camera_from_world: pose,
                normalized: o.normalized,
                weight: o.confidence,
            })
        })
        .collect();
    if rays.len() < 2 {
        return None;
    }
    triangulate_robust(&rays, robust_scale, ROBUST_PASSES)
        .filter(|t| t.min_depth > 0.0)
        .map(|t| t.point)
}

/// Mean of the robustly triangulated joints of every frame.
fn centroid(frames: &[Frame], camera_from_cam0: &[Isometry3<f64>], robust_scale: f64) -> Option<Vector3<f64>> {
    let (mut sum, mut n) = (Vector3::zeros(), 0usize);
    for frame in frames {
        for j in 0..JOINT_COUNT {
            if let Some(p) = triangulate_without(frame, camera_from_cam0, j, None, robust_scale) {
                sum += p.coords;
                n += 1;
            }
        }
    }
    (n > 0).then(|| sum / n as f64)
}

/// Camera `k` placed from the joints the other views triangulate.
pub fn resection(
    frames: &[Frame],
    camera_from_cam0: &[Isometry3<f64>],
    k: usize,
    robust_scale: f64,
) -> Option<Isometry3<f64>> {
    let points: Vec<PointCorrespondence> = frames
        .iter()
        .flat_map(|frame| {
            let joints: Skeleton3 =
                std::array::from_fn(|j| triangulate_without(frame, camera_from_cam0, j, Some(k), robust_scale));
            (0..JOINT_COUNT).filter_map(move |j| {
                let o = frame.views[k][j]?;
                Some(PointCorrespondence {
                    point: joints[j]?,
                    normalized: o.normalized,
                    weight: o.confidence,
                })
            })
        })
        .collect();
    let linear = pnp_linear(&points).ok()?;
    Some(refine_pose_robust(&linear, &points, robust_scale, ROBUST_PASSES + 1))
}

/// `poses` (camera 0 at the origin) scaled to `‖t₁‖ = 1`; `None` where camera 1 sits on camera 0.
fn normalized(poses: Hypothesis) -> Option<Hypothesis> {
    normalize_poses(&poses).ok().map(|(poses, _)| poses)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::metrics::worst_rotation_deg;
    use crate::scene::synthetic::{generate, SyntheticOptions};

    /// Every alternative, in the order the start offers them: the mirror, then the resections.
    fn alternatives(frames: &[Frame], camera_from_cam0: &[Isometry3<f64>], robust_scale: f64) -> Vec<Alternative> {
        mirror_alternative(frames, camera_from_cam0, robust_scale)
            .into_iter()
            .chain(resection_alternatives(frames, camera_from_cam0, robust_scale))
            .collect()
    }

    fn scene(noise_px: f64) -> crate::scene::Scene {
        generate(&SyntheticOptions {
            seed: 3,
            ..SyntheticOptions::noisy(2, noise_px, 0.0)
        })
        .expect("the test scene's parameters are valid")
    }

    fn truth(scene: &crate::scene::Scene) -> Hypothesis {
        let world = scene.camera_from_world.as_ref().expect("synthetic scenes have cameras");
        normalize_poses(world).expect("the rig has a baseline").0
    }

    /// Mean reprojection error (px) through `poses` of the joints triangulated with the true
    /// cameras, mirrored about `mirrored_about` when given.
    fn mean_reprojection_px(
        scene: &crate::scene::Scene,
        poses: &[Isometry3<f64>],
        mirrored_about: Option<Vector3<f64>>,
    ) -> f64 {
        let truth = truth(scene);
        let (mut sum, mut n) = (0.0, 0);
        let focal = scene.cameras[0].intrinsics.mean_focal();
        for frame in &scene.frames {
            for j in 0..JOINT_COUNT {
                let Some(x) = triangulate_without(frame, &truth, j, None, 1.0) else {
                    continue;
                };
                let x = match mirrored_about {
                    Some(c) => c + Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0)) * (x.coords - c),
                    None => x.coords,
                };
                for (view, pose) in frame.views.iter().zip(poses) {
                    let (Some(o), p) = (view[j], pose * nalgebra::Point3::from(x)) else {
                        continue;
                    };
                    sum += (nalgebra::Vector2::new(p.x / p.z, p.y / p.z) - o.normalized).norm() * focal;
                    n += 1;
                }
            }
        }
        sum / n as f64
    }

    #[test]
    fn the_mirror_sees_the_mirrored_person_where_the_cameras_see_the_person() {
        let scene = scene(0.0);
        let truth = truth(&scene);
        let c = centroid(&scene.frames, &truth, 1.0).expect("the person is seen");
        let mirrored = mirror(&truth, &c);
        // Camera 0 stays; the others turn by tens of degrees.
        assert!(mirrored[0].rotation.angle_to(&truth[0].rotation) < 1e-12);
        assert!((mirrored[0].translation.vector - truth[0].translation.vector).norm() < 1e-12);
        assert!(worst_rotation_deg(&mirrored, &truth) > 20.0);
        // Exactly: each mirrored camera sees the mirrored joint where its true camera sees the
        // joint, reflected in depth (its own z) about the centroid.
        let d = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        for (k, (m, t)) in mirrored.iter().zip(&truth).enumerate() {
            let b = (t * nalgebra::Point3::from(c)).coords;
            for x in [Vector3::new(0.3, -0.2, 0.4), Vector3::new(-0.5, 0.7, -0.1)] {
                let seen = (t * nalgebra::Point3::from(c + x)).coords;
                let mirrored_seen = (m * nalgebra::Point3::from(c + d * x)).coords;
                let expected = b + d * (seen - b);
                assert!((mirrored_seen - expected).norm() < 1e-9, "camera {k}");
            }
        }
        // So in the images the mirror explains the mirrored person better than the true cameras
        // do, though not exactly: the depth reversal moves a joint in the image by about
        // 2·(x/z)·(Δz/z), first order in Δz/z wherever the person is off a camera's axis
        // (measured here: 10.6 px against 37.7 px).
        let plain = mean_reprojection_px(&scene, &truth, None);
        let mirror_px = mean_reprojection_px(&scene, &mirrored, Some(c));
        let wrong_px = mean_reprojection_px(&scene, &truth, Some(c));
        assert!(plain < 1e-6, "noise-free truth reprojects exactly: {plain} px");
        assert!(
            mirror_px < 0.5 * wrong_px,
            "mirror {mirror_px} px, unmatched {wrong_px} px"
        );
        // Mirroring twice is the identity.
        let back = mirror(&mirrored, &c);
        assert!(worst_rotation_deg(&back, &truth) < 1e-9);
    }

    #[test]
    fn one_wrong_camera_is_placed_again_from_the_others() {
        let scene = scene(2.0);
        let truth = truth(&scene);
        let mut wrong = truth.clone();
        wrong[2] = Isometry3::from_parts(
            wrong[2].translation,
            UnitQuaternion::from_euler_angles(0.0, 2.5, 0.0) * wrong[2].rotation,
        );
        let scale = 10.0 / scene.cameras[0].intrinsics.mean_focal();
        let placed = resection(&scene.frames, &wrong, 2, scale).expect("34 joints seen by three other views");
        let error = placed.rotation.angle_to(&truth[2].rotation).to_degrees();
        assert!(error < 2.0, "camera 2 resected {error}° from the truth");
        // At the truth every camera resects to where it is: only the mirror is offered.
        let at_truth: Vec<String> = alternatives(&scene.frames, &truth, scale)
            .into_iter()
            .map(|a| a.source)
            .collect();
        assert_eq!(at_truth, ["mirror"]);
        // With camera 2 wrong, its resection is offered and right (another camera, triangulated
        // partly through the wrong one, may be offered too: bundle adjustment scores it).
        let offered = alternatives(&scene.frames, &wrong, scale);
        assert_eq!(offered[0].source, "mirror");
        let resected = offered
            .iter()
            // Index 2 is the third camera: labels count from 1.
            .find(|a| a.source == "camera 3 resected")
            .expect("the third camera is offered");
        let error = worst_rotation_deg(&resected.poses, &truth);
        assert!(error < 2.0, "the offered resection is {error}° from the truth");
    }
}
