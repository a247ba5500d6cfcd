//! Degenerate scenes: every method gives an answer or a clear per-frame failure, never a panic.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector2};
use triscope::estimate::Method;
use triscope::eval::{evaluate, EvalOptions, Window};
use triscope::scene::synthetic::{generate, SyntheticOptions};
use triscope::scene::{Observation, Scene};

const ALL: [Method; 7] = Method::ALL;

/// Re-observes every frame's reference joints through the scene's cameras (noise-free).
fn reobserve(scene: &mut Scene) {
    let poses = scene.camera_from_world.clone().unwrap();
    for frame in &mut scene.frames {
        let joints = frame.joints_world.unwrap();
        for (k, view) in frame.views.iter_mut().enumerate() {
            for (j, obs) in view.iter_mut().enumerate() {
                *obs = joints[j]
                    .and_then(|p| scene.cameras[k].project_to_pixel(&poses[k], &p))
                    .and_then(|px| Observation::from_pixel(&scene.cameras[k], px, 0.9));
            }
        }
    }
}

fn run_all(scene: &Scene) -> triscope::eval::EvalReport {
    evaluate(scene, &EvalOptions::new(ALL.to_vec(), Window::Frames(1), 0), &|| {})
}

#[test]
fn all_joints_at_one_pixel() {
    let mut scene = generate(&SyntheticOptions {
        frames: 2,
        ..Default::default()
    })
    .unwrap();
    for frame in &mut scene.frames {
        for (k, view) in frame.views.iter_mut().enumerate() {
            let camera = scene.cameras[k].clone();
            for obs in view.iter_mut() {
                *obs = Observation::from_pixel(&camera, Vector2::new(500.0, 500.0), 0.9);
            }
        }
    }
    let report = run_all(&scene);
    for m in &report.methods {
        assert_eq!(m.estimates, 2, "{}", m.name);
    }
    // No method can recover cameras from a single point seen everywhere.
    for m in report
        .methods
        .iter()
        .filter(|m| m.name != "calibrated" && m.name != "ba-gt")
    {
        assert_eq!(m.failures, 2, "{}: {:?}", m.name, m.notes);
    }
}

#[test]
fn a_static_nearly_coplanar_person() {
    let mut scene = generate(&SyntheticOptions {
        frames: 2,
        ..Default::default()
    })
    .unwrap();
    // Flatten the person onto a vertical plane (1 mm thick) and hold the first pose.
    let first = scene.frames[0].joints_world.unwrap();
    for frame in &mut scene.frames {
        frame.joints_world = Some(first.map(|p| p.map(|p| Point3::new(p.x, 0.001 * p.y, p.z))));
    }
    reobserve(&mut scene);
    let report = run_all(&scene);
    for m in &report.methods {
        assert_eq!(m.estimates, 2, "{}", m.name);
    }
    assert_eq!(report.methods[0].failures, 0, "calibrated still works");
}

#[test]
fn pure_rotation_between_the_first_two_cameras() {
    let mut scene = generate(&SyntheticOptions {
        frames: 2,
        ..Default::default()
    })
    .unwrap();
    let poses = scene.camera_from_world.as_mut().unwrap();
    // Camera 1 shares camera 0's centre, turned 20°: no baseline, so no gauge scale.
    let centre = triscope::geometry::camera_center(&poses[0]);
    let rotation = UnitQuaternion::from_euler_angles(0.0, 0.35, 0.0) * poses[0].rotation;
    poses[1] = Isometry3::from_parts((-(rotation * centre.coords)).into(), rotation);
    reobserve(&mut scene);
    let report = run_all(&scene);
    for m in &report.methods {
        assert_eq!(m.estimates, 2, "{}", m.name);
        // Without a gauge there is no truth to score against: the errors are absent (null in
        // JSON), not invented.
        assert!(m.rot_err_deg.is_nan(), "{}: {}", m.name, m.rot_err_deg);
    }
    let calibrated = &report.methods[0];
    assert!(
        calibrated
            .notes
            .iter()
            .any(|n| n.contains("needs ground-truth cameras")),
        "{:?}",
        calibrated.notes
    );
}
