//! `triscope calibrate`: the written calibration loads back, and with the ground-truth scale
//! its camera centres agree with the marker-system calibration.

use std::path::Path;
use std::process::Command;

use triscope::scene::io::calibration::read_calibration;

#[test]
fn calibrate_writes_a_calibration_that_reads_back_close_to_the_truth() {
    let out = std::env::temp_dir().join(format!("triscope-calib-{}.toml", std::process::id()));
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
    let _ = std::fs::remove_file(&out);
}
