//! `triscope calibrate`: the written calibration loads back, with the ground-truth scale its
//! camera centres agree with the marker-system calibration, and in a dataset's place it
//! reprojects the detections closer than the markers' calibration does.

mod common;

use std::path::Path;
use std::process::Command;

use triscope::scene::io::calibration::read_calibration;

#[test]
fn calibrate_writes_a_calibration_that_reads_back_close_to_the_truth() {
    let out_scratch = common::scratch("calib");
    let out = out_scratch.path().join("Calib.toml");
    let run = Command::new(env!("CARGO_BIN_EXE_triscope"))
        .args([
            "calibrate",
            "--method",
            "ba-ransac",
            "--scale-from-ground-truth",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert!(stdout.contains("scale: the ground-truth"), "{stdout}");
    let cameras = read_calibration(&out).unwrap();
    // The file says what made it and how far to trust each camera, as printed.
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.starts_with("# Cameras estimated from the person alone by triscope"),
        "{text}"
    );
    assert!(text.contains("ba-ransac, seed 0) on frames 0–99 (100)"), "{text}");
    assert!(!text.contains("# PT:"), "no PT options for a baseline: {text}");
    assert!(
        text.contains("# Uncertainty (the spread of 5 windows of 20 frames"),
        "{text}"
    );
    for camera in ["cam_02", "cam_03", "cam_04"] {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("#   {camera} ±")))
            .unwrap_or_else(|| panic!("no uncertainty for {camera} in\n{text}"));
        assert!(
            stdout.contains(line.trim_start_matches("#   ")),
            "{line} not printed: {stdout}"
        );
    }
    let truth = read_calibration(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/pose2sim-balancing/calibration/Calib.toml"),
    )
    .unwrap();
    assert_eq!(cameras.len(), 4);
    // Same intrinsics; extrinsics that put the camera centres, relative to camera 1, within
    // 15 cm of the marker system's (the 2D evidence leaves 1–2° between them).
    let centre = |c: &triscope::scene::io::calibration::CalibratedCamera| {
        c.camera_from_world.unwrap().inverse() * nalgebra::Point3::origin()
    };
    for (est, gt) in cameras.iter().zip(&truth) {
        assert_eq!(est.camera, gt.camera);
        let d_est = centre(est) - centre(&cameras[0]);
        let d_gt = centre(gt) - centre(&truth[0]);
        assert!(
            (d_est.norm() - d_gt.norm()).abs() < 0.15,
            "{}: {} m vs {} m",
            est.section,
            d_est.norm(),
            d_gt.norm()
        );
    }
    // The exported world stands on the floor with z up: every camera is above it.
    for c in &cameras {
        assert!(centre(c).z > 0.0, "{} below the floor", c.section);
    }

    // In the dataset's place, the file is a calibration the pipeline uses: the cameras were
    // fitted to these detections, so triangulating with them reprojects every camera's
    // detections closer than the marker system's calibration does (a writer that transposed a
    // rotation or flipped a translation would reproject them far worse).
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/pose2sim-balancing");
    let dir_scratch = common::demo_rewritten("calib-dataset", |_, keypoints| keypoints.to_vec());
    let dir = dir_scratch.path();
    std::fs::copy(&out, dir.join("calibration/Calib.toml")).unwrap();
    let reprojection = |dataset: &Path| {
        use triscope::eval::{evaluate, EvalOptions, Window};
        let scene = triscope::scene::io::dataset::load_pose2sim(dataset).unwrap();
        let options = EvalOptions::new(vec![triscope::estimate::Method::Calibrated], Window::Frames(1), 0);
        evaluate(&scene, &options, &|| {}).methods[0]
            .per_camera
            .iter()
            .map(|c| c.e_2d_px)
            .collect::<Vec<f64>>()
    };
    let (ours, markers) = (reprojection(dir), reprojection(&demo));
    assert_eq!(ours.len(), 4);
    for (k, (a, b)) in ours.iter().zip(&markers).enumerate() {
        assert!(
            a < b,
            "camera {k}: {a} px with the written calibration, {b} px with the markers'"
        );
    }
    // The fit the file states (and calibrate printed) is what `triscope info` measures on the
    // dataset with the file in place, camera by camera: the written cameras are the estimated
    // ones (the fit is the same in every gauge and scale).
    let fit = text
        .lines()
        .find(|l| l.starts_with("# Fit: each camera's detections lie a median "))
        .unwrap_or_else(|| panic!("no fit in\n{text}"));
    assert!(stdout.contains(fit.split("a median ").nth(1).unwrap().split(" from").next().unwrap()));
    let info = Command::new(env!("CARGO_BIN_EXE_triscope"))
        .args(["info", "--dataset"])
        .arg(dir)
        .output()
        .unwrap();
    let info = String::from_utf8_lossy(&info.stdout);
    for camera in ["cam_01", "cam_02", "cam_03", "cam_04"] {
        let stated = fit
            .split(&format!("{camera} "))
            .nth(1)
            .and_then(|rest| rest.split(" px").next())
            .unwrap_or_else(|| panic!("{camera} not in {fit}"));
        let measured = info
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{camera}:")))
            .unwrap_or_else(|| panic!("{camera} not in {info}"));
        assert!(
            measured.ends_with(&format!(", {stated} px median from the calibration's epipolar lines")),
            "{camera}: {fit} against {measured}"
        );
    }
}

/// The whole clip's `pt-points` cameras and the ground truth, both normalised.
fn clip_and_truth(scene: &triscope::scene::Scene) -> (Vec<nalgebra::Isometry3<f64>>, Vec<nalgebra::Isometry3<f64>>) {
    use triscope::eval::{run_methods, EvalOptions, Window};
    let options = EvalOptions::new(vec![triscope::estimate::Method::PtPoints], Window::All, 0);
    let clip = run_methods(scene, &options, &|| {})
        .remove(0)
        .remove(0)
        .result
        .unwrap()
        .camera_from_cam0;
    let (truth, _) = triscope::geometry::align::normalize_poses(scene.camera_from_world.as_ref().unwrap()).unwrap();
    (clip, truth)
}

#[test]
fn the_window_spread_bounds_the_whole_clips_error_and_vanishes_without_noise() {
    use triscope::calibrate::window_spread;
    use triscope::scene::synthetic::{generate, SyntheticOptions};
    for (seed, noise_px) in [(0, 4.0), (1, 4.0), (0, 0.0)] {
        let scene = generate(&SyntheticOptions {
            seed,
            ..SyntheticOptions::noisy(100, noise_px, if noise_px > 0.0 { 0.05 } else { 0.0 })
        })
        .unwrap();
        let (clip, truth) = clip_and_truth(&scene);
        let options = triscope::eval::EvalOptions::new(Vec::new(), triscope::eval::Window::All, 0);
        let spread = window_spread(&scene, &options, triscope::estimate::Method::PtPoints, 20, &clip).unwrap();
        assert_eq!((spread.windows, spread.frames_per_window), (5, 20));
        assert_eq!((spread.rotation_rms_deg[0], spread.centre_rms[0]), (0.0, 0.0));
        for k in 1..clip.len() {
            let se = spread.standard_error(spread.rotation_rms_deg[k]);
            let error = clip[k].rotation.angle_to(&truth[k].rotation).to_degrees();
            if noise_px == 0.0 {
                assert!(se < 0.01, "seed {seed}, camera {k}: ±{se}° without noise");
            } else {
                // Measured over seeds 0–7 (README): every error within 1.04 standard errors.
                assert!(se > 0.05 && se < 2.0, "seed {seed}, camera {k}: ±{se}°");
                assert!(error <= 2.0 * se, "seed {seed}, camera {k}: {error}° against ±{se}°");
            }
        }
    }
}

/// `--camera-distance A:B:METRES` (cameras numbered from 1) sets the scale exactly; a pair that
/// is not two cameras of the dataset is an error in the user's numbering.
#[test]
fn a_camera_distance_sets_the_scale_and_a_bad_pair_is_named_as_given() {
    let out_scratch = common::scratch("calib-distance");
    let out = out_scratch.path().join("Calib.toml");
    let calibrate = |distance: &str| {
        Command::new(env!("CARGO_BIN_EXE_triscope"))
            .args([
                "calibrate",
                "--method",
                "ba-ransac",
                "--camera-distance",
                distance,
                "--out",
            ])
            .arg(&out)
            .output()
            .unwrap()
    };
    let run = calibrate("2:4:3.5");
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let cameras = read_calibration(&out).unwrap();
    let centre = |k: usize| cameras[k].camera_from_world.unwrap().inverse() * nalgebra::Point3::origin();
    assert!(((centre(1) - centre(3)).norm() - 3.5).abs() < 1e-9);
    assert!(std::fs::read_to_string(&out)
        .unwrap()
        .contains("# Scale: distance 3.500 m between the centres of cameras 2 and 4"));
    for (pair, says) in [("1:1:2", "cameras 1 and 1"), ("2:9:2", "cameras 2 and 9")] {
        let run = calibrate(pair);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success());
        assert!(stderr.contains(says) && stderr.contains("1 to 4"), "{pair}: {stderr}");
    }
}
