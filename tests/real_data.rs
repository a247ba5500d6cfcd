//! The bundled Pose2Sim demo: loading, subject choice, and the calibrated reprojection.

mod common;

use std::path::{Path, PathBuf};

use triscope::estimate::Method;
use triscope::eval::{evaluate, median, EvalOptions, Window};
use triscope::scene::io::dataset::load_pose2sim;
use triscope::scene::io::openpose::read_people;

fn demo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/pose2sim-balancing")
}

/// `triscope eval ARGS --dataset <the demo>`, which must succeed: its stdout and stderr.
fn eval_on_demo(args: &[&str]) -> (String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_triscope"))
        .arg("eval")
        .args(args)
        .arg("--dataset")
        .arg(demo())
        .output()
        .expect("the CLI runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = |bytes: Vec<u8>| String::from_utf8(bytes).expect("the CLI writes UTF-8");
    (text(out.stdout), text(out.stderr))
}

#[test]
fn loads_the_demo_with_warnings_for_stray_files() {
    let scene = load_pose2sim(&demo()).unwrap();
    assert_eq!(scene.cameras.len(), 4);
    assert_eq!(scene.frames.len(), 100);
    assert_eq!(scene.frames[0].number, 0);
    assert_eq!(scene.frames[99].number, 99);
    // One warning per folder with strays (cam03_json and cam04_json), naming both files.
    let stray: Vec<&String> = scene.warnings.iter().filter(|w| w.contains("del_00000")).collect();
    assert_eq!(stray.len(), 2, "{:?}", scene.warnings);
    for w in stray {
        assert!(
            w.contains("skipped 2 files") && w.contains("`del_000000_0.json`, `del_000001_0.json`"),
            "{w}"
        );
        assert!(w.contains("pattern `camNN.NNNN.json`"), "{w}");
    }
    // Nearly every joint is detected in every view.
    for k in 0..4 {
        let detected: usize = scene.frames.iter().map(|f| f.views[k].iter().flatten().count()).sum();
        assert!(detected > 1600, "camera {k}: {detected}");
    }
}

#[test]
fn frame_37_of_cam01_keeps_the_split_subject_not_the_background_person() {
    let scene = load_pose2sim(&demo()).unwrap();
    let frame = scene.frames.iter().find(|f| f.number == 37).unwrap();
    let (_, people) = read_people(&demo().join("pose/cam01_json/cam01.0037.json")).unwrap();
    // The file lists the subject in two parts and a background person at the left edge; the
    // rule "highest mean confidence over all keypoints" picks the background person.
    let mean_conf = |p: &triscope::scene::io::openpose::Person| {
        p.keypoints.iter().map(|k| k[2]).sum::<f64>() / p.keypoints.len() as f64
    };
    let naive = people
        .iter()
        .max_by(|a, b| mean_conf(a).total_cmp(&mean_conf(b)))
        .unwrap();
    let naive_x = naive.detected().map(|k| k[0]).sum::<f64>() / naive.detected().count() as f64;
    let chosen: Vec<f64> = frame.views[0].iter().flatten().map(|o| o.pixel.x).collect();
    let chosen_x = chosen.iter().sum::<f64>() / chosen.len() as f64;
    assert!(
        naive_x < 150.0,
        "the naive pick is the background person at x ≈ {naive_x}"
    );
    assert!(chosen_x > 300.0, "the chosen subject is at x ≈ {chosen_x}");
    assert_eq!(chosen.len(), 17, "both halves of the split subject are kept");
    // And it agrees with the other cameras: its reprojection error is like any other frame's.
    let poses = scene.camera_from_world.as_ref().unwrap();
    let joints = frame.joints_world.as_ref().unwrap();
    let errors: Vec<f64> = frame.views[0]
        .iter()
        .zip(joints)
        .filter_map(|(o, p)| Some((scene.cameras[0].project_to_pixel(&poses[0], &(*p)?)? - o.as_ref()?.pixel).norm()))
        .collect();
    assert!(median(&errors) < 30.0, "median reprojection {} px", median(&errors));
}

#[test]
fn calibrated_triangulation_reproduces_the_detections() {
    let scene = load_pose2sim(&demo()).unwrap();
    let report = evaluate(
        &scene,
        &EvalOptions::new(vec![Method::Calibrated], Window::Frames(1), 0),
        &|| {},
    );
    let m = &report.methods[0];
    assert_eq!(m.failures, 0);
    // OpenPose against a marker-system calibration: medians of 8–23 px per camera.
    for c in &m.per_camera {
        assert!(
            c.e_2d_px_median > 5.0 && c.e_2d_px_median < 25.0,
            "{}: median {} px",
            c.camera,
            c.e_2d_px_median
        );
    }
    assert!(
        m.mpjpe_mm < 1e-6,
        "the reference is this triangulation: {} mm",
        m.mpjpe_mm
    );
}

#[test]
fn bundle_adjustment_over_the_clip_reaches_the_floor() {
    let scene = load_pose2sim(&demo()).unwrap();
    let report = evaluate(
        &scene,
        &EvalOptions::new(vec![Method::BaRansac, Method::BaGt], Window::All, 0),
        &|| {},
    );
    let (ba, floor) = (&report.methods[0], &report.methods[1]);
    assert_eq!(ba.failures + floor.failures, 0);
    for c in floor.per_camera.iter().skip(1) {
        assert!(c.rot_err_deg < 3.0, "floor {}: {}°", c.camera, c.rot_err_deg);
    }
    assert!(ba.rot_err_deg < 5.0, "ba-ransac {}°", ba.rot_err_deg);
}

/// `eval` says where `pt`'s time went, in its table and its JSON; other methods have no stages.
#[test]
fn eval_reports_the_time_by_stage_of_pt_runs() {
    let run = |format: &str| {
        eval_on_demo(&[
            "--frames",
            "0:2",
            "--methods",
            "calibrated,pt-points",
            "--format",
            format,
        ])
        .0
    };
    let report: serde_json::Value = serde_json::from_str(&run("json")).expect("eval writes JSON");
    let methods = report["methods"].as_array().expect("a list of methods");
    assert!(methods[0]["stage_seconds"].is_null(), "{}", methods[0]);
    let stages = &methods[1]["stage_seconds"];
    let parts: Vec<f64> = ["start", "drawing", "likelihood", "densities", "refit", "readout"]
        .iter()
        .map(|s| stages[s].as_f64().unwrap_or(f64::NAN))
        .collect();
    let seconds = methods[1]["seconds"].as_f64().expect("seconds");
    assert!(parts.iter().all(|p| *p >= 0.0), "{stages}");
    // The stages are parts of the estimate's wall time.
    assert!(parts.iter().sum::<f64>() <= seconds, "{stages} against {seconds} s");

    let table = run("table");
    let line = table
        .lines()
        .find(|l| l.starts_with("time by stage, mean per estimate: pt-points: start "))
        .unwrap_or_else(|| panic!("no stage line in\n{table}"));
    assert!(line.contains(" · readout ") && line.ends_with(" ms)"), "{line}");
    assert_eq!(table.matches("time by stage").count(), 1, "{table}");
}

#[test]
fn eval_tells_a_failed_estimate_once() {
    let run = |format: &str| eval_on_demo(&["--frames", "60:80", "--methods", "ransac8", "--format", format]);
    // Two of these frames' PnP finds no pose for camera 3 (OpenPose's detections there).
    let failure = "camera 3: degenerate configuration";
    let (table, log) = run("table");
    assert_eq!(
        table.matches(failure).count() + log.matches(failure).count(),
        1,
        "{table}\n{log}"
    );
    assert!(table.contains(&format!("note: ransac8: 2× {failure}")), "{table}");
    // JSON goes to a file more often than to the eye: the note is in it and on the terminal.
    let (json, log) = run("json");
    assert!(json.contains(&format!("\"2× {failure}")), "{json}");
    assert_eq!(log.matches(failure).count(), 1, "{log}");
}

/// `--ignore-ground-truth` evaluates the demo as a recording without extrinsics: the same
/// estimates (the methods never see the ground truth), no errors against it.
#[test]
fn eval_can_ignore_the_ground_truth() {
    let run = |extra: &[&str], format: &str| {
        let mut args = vec![
            "--frames",
            "0:3",
            "--methods",
            "ba-ransac,pt-points",
            "--format",
            format,
        ];
        args.extend(extra);
        eval_on_demo(&args).0
    };
    let with: serde_json::Value = serde_json::from_str(&run(&[], "json")).unwrap();
    let without: serde_json::Value = serde_json::from_str(&run(&["--ignore-ground-truth"], "json")).unwrap();
    assert_eq!(with["ground_truth_cameras"], true);
    assert_eq!(without["ground_truth_cameras"], false);
    assert_eq!(without["reference_3d"], "None");
    for (a, b) in with["methods"]
        .as_array()
        .unwrap()
        .iter()
        .zip(without["methods"].as_array().unwrap())
    {
        assert!(a["rot_err_deg"].as_f64().is_some() && b["rot_err_deg"].is_null(), "{b}");
        assert!(b["mpjpe_mm"].is_null(), "{b}");
        // The methods' answers are the same, and so are the figures that need no ground truth.
        for figure in ["e_2d_px", "epipolar_px_median"] {
            assert_eq!(a[figure], b[figure], "{figure}: {a} against {b}");
            assert!(b[figure].as_f64().is_some_and(f64::is_finite), "{figure}: {b}");
        }
    }
    let table = run(&["--ignore-ground-truth"], "table");
    assert!(
        table.contains("\nno ground-truth cameras: the errors against them are left out"),
        "{table}"
    );
    assert!(!table.contains("rot°"), "{table}");
}

/// Compares `scene`'s 17 joints in every frame and view with `original`'s, the head with
/// `head_from`'s (left out where `None`): the same joints detected, at the same pixels (within
/// 10⁻⁹ px) with the same confidences. Returns how many were compared, and how many of them
/// were heads.
fn same_joints(
    original: &triscope::scene::Scene,
    scene: &triscope::scene::Scene,
    head_from: Option<&triscope::scene::Scene>,
) -> (usize, usize) {
    use triscope::scene::skeleton::JOINT_NAMES;
    let head = JOINT_NAMES.iter().position(|&n| n == "head").unwrap();
    let (mut compared, mut heads) = (0, 0);
    for (f, (a, b)) in original.frames.iter().zip(&scene.frames).enumerate() {
        assert_eq!(a.number, b.number);
        for (k, (va, vb)) in a.views.iter().zip(&b.views).enumerate() {
            for j in 0..JOINT_NAMES.len() {
                let expected = match head_from {
                    _ if j != head => va[j],
                    Some(h) => h.frames[f].views[k][j],
                    None => continue,
                };
                match (expected, vb[j]) {
                    (Some(x), Some(y)) => {
                        assert!(
                            (x.pixel - y.pixel).norm() < 1e-9 && x.confidence == y.confidence,
                            "frame {}, camera {k}, joint {j}: {x:?} against {y:?}",
                            a.number
                        );
                        compared += 1;
                        heads += (j == head) as usize;
                    }
                    (None, None) => {}
                    (x, y) => panic!("frame {}, camera {k}, joint {j}: {x:?} against {y:?}", a.number),
                }
            }
        }
    }
    (compared, heads)
}

/// `calibrate`'s body-height scale (1.7 m) of the ground-truth cameras and the joints
/// triangulated with them: what the layout's head joint does to the scale, and nothing else.
fn body_height_scale(scene: &triscope::scene::Scene) -> triscope::calibrate::Calibration {
    use triscope::calibrate::{calibration_from_estimate, ScaleSource};
    let poses = scene.camera_from_world.as_ref().unwrap();
    let (normalised, gauge) = triscope::geometry::align::normalize_poses(poses).unwrap();
    let joints: Vec<triscope::scene::Skeleton3> = scene
        .frames
        .iter()
        .map(|f| f.joints_world.unwrap().map(|p| p.map(|p| gauge.normalize_point(&p))))
        .collect();
    let scale = ScaleSource::BodyHeight { metres: 1.7, sd: 0.1 };
    calibration_from_estimate(scene, &normalised, &joints, &scale).unwrap()
}

#[test]
fn body_25_detections_are_told_from_body_25b_and_read_as_such() {
    use triscope::scene::io::dataset::load_pose2sim_with;
    use triscope::scene::skeleton::{SourceLayout, JOINT_NAMES};
    let original = load_pose2sim(&demo()).unwrap();
    assert_eq!(original.keypoints, Some(SourceLayout::Body25b));
    // The demo is plainly BODY_25B: nothing is said of its layout.
    assert!(
        !original.warnings.iter().any(|w| w.contains("BODY_25")),
        "{:?}",
        original.warnings
    );

    let dir_scratch = common::demo_in_body25("real-data");

    let dir = dir_scratch.path();
    let scene = load_pose2sim(dir).unwrap();
    assert_eq!(scene.keypoints, Some(SourceLayout::Body25));
    let said: Vec<&String> = scene.warnings.iter().filter(|w| w.contains("BODY_25")).collect();
    assert_eq!(said.len(), 1, "{:?}", scene.warnings);
    // Every vote BODY_25's (one per side where both layouts' ankles and the heel are seen).
    let votes: usize = said[0]
        .split("25 keypoints read as OpenPose BODY_25 (")
        .nth(1)
        .and_then(|rest| rest.split(' ').next().map(str::to_string))
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{}", said[0]));
    assert!(
        votes > 400 && said[0].contains(" detections for BODY_25, 0 for BODY_25B"),
        "{}",
        said[0]
    );
    // The same 17 joints as from BODY_25B, but the head: the ears' mean, where BODY_25B has
    // a head top.
    let (compared, _) = same_joints(&original, &scene, None);
    assert!(compared > 6000, "{compared}");

    // Read as BODY_25B on request: a warning says what the detections look like, and the
    // ankles are the eyes.
    let forced = load_pose2sim_with(dir, Some(SourceLayout::Body25b)).unwrap();
    assert_eq!(forced.keypoints, Some(SourceLayout::Body25b));
    assert!(
        forced.warnings.iter().any(
            |w| w.contains("keypoints read as OpenPose BODY_25B, as asked, though they look like OpenPose BODY_25")
        ),
        "{:?}",
        forced.warnings
    );
    let r_ankle = JOINT_NAMES.iter().position(|&n| n == "r_ankle").unwrap();
    let (truth, misread) = (
        original.frames[0].views[0][r_ankle].unwrap().pixel,
        forced.frames[0].views[0][r_ankle].unwrap().pixel,
    );
    assert!((truth - misread).norm() > 500.0, "{truth} {misread}");
    // The body-height scale knows the BODY_25 head is the ears' mean, lower than BODY_25B's
    // head top: the same cameras get the same scale from either reading (EAR_HEIGHT_FRACTION
    // was measured on this subject, so this checks that the layout is used, not the constant),
    // and 9 % more per unit were the ears taken for a head top.
    let (top, ears) = (body_height_scale(&original), body_height_scale(&scene));
    assert!(
        ears.scale_description.contains("median ears-to-ankle"),
        "{}",
        ears.scale_description
    );
    assert!(
        top.scale_description.contains("median head-to-ankle"),
        "{}",
        top.scale_description
    );
    let ratio = ears.metres_per_unit / top.metres_per_unit;
    assert!((ratio - 1.0).abs() < 0.01, "{ratio}");
    let mut as_head_top = scene.clone();
    as_head_top.keypoints = Some(SourceLayout::Body25b);
    let misread = body_height_scale(&as_head_top).metres_per_unit / top.metres_per_unit;
    assert!(misread > 1.08, "{misread}");

    // A layout of another keypoint count is refused, naming the folder.
    let error = load_pose2sim_with(dir, Some(SourceLayout::Coco17))
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("cam01_json") && error.contains("hold 25 keypoints per person; COCO-17 has 17"),
        "{error}"
    );
}

/// One camera of COCO-17 beside three of BODY_25B: each is read in its own layout, the head
/// is the ears' mean in all four (BODY_25B's head top is no COCO keypoint), and a warning says so.
#[test]
fn a_camera_of_another_layout_is_read_in_its_own_with_one_head_for_all() {
    use triscope::scene::io::dataset::load_pose2sim_with;
    use triscope::scene::skeleton::SourceLayout;
    let original = load_pose2sim(&demo()).unwrap();
    let dir_scratch = common::demo_with_coco_camera("real-data", 2);
    let dir = dir_scratch.path();
    let mixed = load_pose2sim(dir).unwrap();
    assert_eq!(mixed.keypoints, Some(SourceLayout::Coco17));
    let (b, c) = (SourceLayout::Body25b, SourceLayout::Coco17);
    assert_eq!(mixed.mixed_keypoints(), Some(&[b, c, b, b][..]));
    assert_eq!(original.mixed_keypoints(), None);
    assert_eq!(original.camera_keypoints, [b; 4]);
    let said: Vec<&String> = mixed
        .warnings
        .iter()
        .filter(|w| w.contains("different layouts"))
        .collect();
    assert_eq!(said.len(), 1, "{:?}", mixed.warnings);
    assert!(
        said[0].contains("cam01_json OpenPose BODY_25B, cam02_json COCO-17, cam03_json OpenPose BODY_25B")
            && said[0].contains("the head as the ears' mean in all"),
        "{}",
        said[0]
    );
    // Every joint as the demo's but the head, which is the ears' mean as in the BODY_25
    // rewrite (whose head is the same two keypoints').
    let ears_dir_scratch = common::demo_in_body25("mixed");
    let ears_dir = ears_dir_scratch.path();
    let ears = load_pose2sim(ears_dir).unwrap();
    let (compared, heads) = same_joints(&original, &mixed, Some(&ears));
    assert!(compared > 6000 && heads > 300, "{compared} {heads}");
    // The same joints as the BODY_25 rewrite's, and the scale knows their head is the ears:
    // the same scale (with BODY_25B's head top in three cameras it was 0.7 % larger).
    let (mixed_scale, ears_scale) = (
        body_height_scale(&mixed).metres_per_unit,
        body_height_scale(&ears).metres_per_unit,
    );
    assert!(
        (mixed_scale / ears_scale - 1.0).abs() < 1e-9,
        "{mixed_scale} {ears_scale}"
    );

    // A forced 25-keypoint layout reads the 25-keypoint folders and leaves the COCO one be.
    let forced = load_pose2sim_with(dir, Some(SourceLayout::Body25b)).unwrap();
    assert_eq!(forced.keypoints, Some(SourceLayout::Coco17));
    assert_eq!(forced.frames[0].views[1], mixed.frames[0].views[1]);
    let forced = load_pose2sim_with(dir, Some(SourceLayout::Coco17)).unwrap();
    assert_eq!(forced.frames[0].views[0], mixed.frames[0].views[0]);
}

/// The demo rewritten as HALPE_26 (what Pose2Sim and Sports2D detect by default), HALPE_136
/// (AlphaPose's whole body), COCO-133 (RTMPose's) and BlazePose (MediaPipe's) is read by its
/// keypoint count, with no warning: the same 17 joints as the demo's, HALPE's head its head top
/// as BODY_25B's,
/// COCO-133's and BlazePose's the ears' mean, and the body-height scale follows.
#[test]
fn halpe_26_coco_133_and_blazepose_detections_are_read_by_their_keypoint_count() {
    use triscope::scene::skeleton::{SourceLayout, JOINT_NAMES};
    let original = load_pose2sim(&demo()).unwrap();
    let ears_scratch = common::demo_in_body25("halpe-ears");
    let ears = load_pose2sim(ears_scratch.path()).unwrap();
    let head = JOINT_NAMES.iter().position(|&n| n == "head").unwrap();
    let top_scale = body_height_scale(&original).metres_per_unit;
    let ears_scale = body_height_scale(&ears).metres_per_unit;
    for (layout, rewrite, head_from) in [
        (
            SourceLayout::Halpe26,
            common::halpe26_from_body25b as fn(&[f64]) -> Vec<f64>,
            &original,
        ),
        (SourceLayout::Halpe136, common::halpe136_from_body25b, &original),
        (SourceLayout::Coco133, common::coco133_from_body25b, &ears),
        (SourceLayout::BlazePose, common::blazepose_from_body25b, &ears),
    ] {
        let name = layout.describe();
        let scratch = common::demo_rewritten(&name.to_lowercase(), |_, k| rewrite(k));
        let scene = load_pose2sim(scratch.path()).unwrap();
        assert_eq!(scene.keypoints, Some(layout), "{name}");
        assert_eq!(scene.camera_keypoints, [layout; 4], "{name}");
        assert!(
            !scene
                .warnings
                .iter()
                .any(|w| w.contains("keypoints") || w.contains("layout")),
            "{name}: {:?}",
            scene.warnings
        );
        let (compared, heads) = same_joints(&original, &scene, Some(head_from));
        assert!(compared > 6000 && heads > 300, "{name}: {compared} {heads}");
        let calibration = body_height_scale(&scene);
        let (expected_scale, head_word) = if layout.head_is_ears() {
            (ears_scale, "median ears-to-ankle")
        } else {
            (top_scale, "median head-to-ankle")
        };
        assert!(
            calibration.metres_per_unit == expected_scale && calibration.scale_description.contains(head_word),
            "{name}: {} {expected_scale} {}",
            calibration.metres_per_unit,
            calibration.scale_description
        );
    }
    // HALPE_26 beside a COCO-17 camera: its head top is not COCO's, so the head is the ears'
    // mean in all four, as in the BODY_25 rewrite.
    let scratch = common::demo_rewritten("halpe-coco", |camera, k| {
        let halpe = common::halpe26_from_body25b(k);
        if camera == 2 {
            halpe[..17 * 3].to_vec()
        } else {
            halpe
        }
    });
    let mixed = load_pose2sim(scratch.path()).unwrap();
    assert_eq!(mixed.keypoints, Some(SourceLayout::Coco17));
    let heads = |s: &triscope::scene::Scene| -> Vec<_> {
        s.frames
            .iter()
            .flat_map(|f| f.views.iter().map(|v| v[head].map(|o| o.pixel)))
            .collect()
    };
    assert_eq!(heads(&mixed), heads(&ears));
}

/// The bundled demo as a FreeMoCap recording would hold it: the subject's keypoints of every
/// camera in one `(cameras, frames, 553, 3)` array of BlazePose's body (hands and face NaN, the
/// third column a depth to ignore), and an Anipose calibration in millimetres with five
/// distortion coefficients. `joints` gives the 17 joints' pixels to write (BlazePose's sources
/// of each; both ears at the head's pixel).
fn freemocap_recording(tag: &str, joints: &triscope::scene::Scene) -> tempfile::TempDir {
    use triscope::scene::skeleton::SourceLayout;
    let scratch = common::scratch(tag);
    let dir = scratch.path();
    let (cameras, frames, points) = (joints.cameras.len(), joints.frames.len(), 553);
    let mut values = vec![f64::NAN; cameras * frames * points * 3];
    for (f, frame) in joints.frames.iter().enumerate() {
        for (c, view) in frame.views.iter().enumerate() {
            for (sources, obs) in SourceLayout::BlazePose.sources().iter().zip(view) {
                let Some(obs) = obs else { continue };
                // Single-keypoint joints, and the head (the ears' mean), carry their pixel.
                if sources.len() == 1 || *sources == [7, 8] {
                    for &p in *sources {
                        let at = ((c * frames + f) * points + p) * 3;
                        values[at..at + 3].copy_from_slice(&[obs.pixel.x, obs.pixel.y, -0.25]);
                    }
                }
            }
        }
    }
    let raw = dir.join("output_data/raw_data");
    std::fs::create_dir_all(&raw).unwrap();
    common::write_npy_f64(
        &raw.join("mediapipe_2dData_numCams_numFrames_numTrackedPoints_pixelXY.npy"),
        &[cameras, frames, points, 3],
        &values,
    );
    let list = |v: &[f64]| {
        format!(
            "[ {} ]",
            v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(", ")
        )
    };
    let mut toml = String::new();
    for (c, (camera, pose)) in joints
        .cameras
        .iter()
        .zip(joints.camera_from_world.as_ref().unwrap())
        .enumerate()
    {
        let k = &camera.intrinsics;
        let d = &camera.distortion;
        toml += &format!(
            "[cam_{c}]\nname = \"recording_synced_Cam{}\"\nsize = {}\nmatrix = [ {}, {}, [ 0.0, 0.0, 1.0] ]\ndistortions = {}\nrotation = {}\ntranslation = {}\n\n",
            c + 1,
            list(&camera.image_size),
            list(&[k.fx, k.skew, k.cx]),
            list(&[0.0, k.fy, k.cy]),
            list(&[d.k1, d.k2, d.p1, d.p2, 0.0]),
            list(pose.rotation.scaled_axis().as_slice()),
            list((pose.translation.vector * 1000.0).as_slice()),
        );
    }
    toml += "[metadata]\ncharuco_square_size = 58.0\n";
    std::fs::write(dir.join("recording_camera_calibration.toml"), toml).unwrap();
    scratch
}

/// A FreeMoCap recording (its 2D array and its calibration in millimetres) reads as the same
/// scene as the Pose2Sim folder it was written from: the same joints at the same pixels (each
/// at confidence 1: FreeMoCap keeps none), BlazePose's head, the ground-truth cameras, and
/// the millimetres said.
#[test]
fn a_freemocap_recording_reads_as_the_pose2sim_folder_it_was_written_from() {
    use triscope::scene::io::dataset::load_dataset_with;
    use triscope::scene::skeleton::SourceLayout;
    // BlazePose's head is the ears' mean, as in the demo rewritten in BODY_25.
    let ears_scratch = common::demo_in_body25("freemocap-ears");
    let ears = load_pose2sim(ears_scratch.path()).unwrap();
    let recording = freemocap_recording("freemocap", &ears);
    let scene = load_dataset_with(recording.path(), None).unwrap();
    assert_eq!(scene.keypoints, Some(SourceLayout::BlazePose));
    assert_eq!(scene.camera_keypoints, [SourceLayout::BlazePose; 4]);
    assert_eq!(scene.mm_per_unit, 1.0);
    assert_eq!(scene.frames.len(), ears.frames.len());
    let mut compared = 0;
    for (f, (a, b)) in ears.frames.iter().zip(&scene.frames).enumerate() {
        assert_eq!(b.number, f as i64);
        for (k, (va, vb)) in a.views.iter().zip(&b.views).enumerate() {
            for (j, (x, y)) in va.iter().zip(vb).enumerate() {
                match (x, y) {
                    (Some(x), Some(y)) => {
                        assert!(
                            (x.pixel - y.pixel).norm() < 1e-9 && y.confidence == 1.0,
                            "frame {f}, camera {k}, joint {j}: {x:?} against {y:?}"
                        );
                        compared += 1;
                    }
                    (None, None) => {}
                    (x, y) => panic!("frame {f}, camera {k}, joint {j}: {x:?} against {y:?}"),
                }
            }
        }
    }
    assert!(compared > 6000, "{compared}");
    // The ground truth, in millimetres: the same rotations, translations × 1000.
    for (a, b) in ears
        .camera_from_world
        .as_ref()
        .unwrap()
        .iter()
        .zip(scene.camera_from_world.as_ref().unwrap())
    {
        assert!(a.rotation.angle_to(&b.rotation) < 1e-9);
        assert!((a.translation.vector * 1000.0 - b.translation.vector).norm() < 1e-6);
    }
    for (a, b) in ears.cameras.iter().zip(&scene.cameras) {
        assert_eq!(
            (a.intrinsics, a.distortion, a.image_size),
            (b.intrinsics, b.distortion, b.image_size)
        );
    }
    assert_eq!(scene.cameras[1].name, "recording_synced_Cam2");
    // The CLI reads it too, and says how it read it.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_triscope"))
        .args(["info", "--dataset"])
        .arg(recording.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("BlazePose") && stdout.contains("calibration in millimetres"),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Its calibration exported goes back in FreeMoCap's millimetres: with the ground truth's
    // cameras and scale, the camera centres lie as far apart as the input's do, in mm.
    let exported = recording.path().join("exported.toml");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_triscope"))
        .args([
            "calibrate",
            "--frames",
            "0:5",
            "--method",
            "calibrated",
            "--scale-from-ground-truth",
        ])
        .arg("--dataset")
        .arg(recording.path())
        .arg("--out")
        .arg(&exported)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("translations in millimetres"),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Its sections named as the recording's were.
    let text = std::fs::read_to_string(&exported).unwrap();
    assert!(
        text.contains("[cam_0]") && text.contains("[cam_3]") && !text.contains("[cam_01]"),
        "{text}"
    );
    let centres = |poses: Vec<nalgebra::Isometry3<f64>>| -> Vec<nalgebra::Vector3<f64>> {
        poses
            .iter()
            .map(|p| -(p.rotation.inverse() * p.translation.vector))
            .collect()
    };
    let written = centres(
        triscope::scene::io::calibration::read_calibration(&exported)
            .unwrap()
            .into_iter()
            .map(|c| c.camera_from_world.unwrap())
            .collect(),
    );
    let given = centres(scene.camera_from_world.clone().unwrap());
    for a in 0..4 {
        for b in a + 1..4 {
            let (w, g) = ((written[a] - written[b]).norm(), (given[a] - given[b]).norm());
            assert!(
                g > 500.0 && (w - g).abs() < 1e-6 * g,
                "cameras {a}, {b}: {w} mm against {g} mm"
            );
        }
    }
    // Its sections numbered from 1 as Pose2Sim's are (`cam_01` …), the calibration still
    // matches the array's cameras in order.
    let calibration = recording.path().join("recording_camera_calibration.toml");
    let text = std::fs::read_to_string(&calibration).unwrap();
    let renamed = (0..4).rev().fold(text, |t, c| {
        t.replace(&format!("[cam_{c}]"), &format!("[cam_{:02}]", c + 1))
    });
    assert!(renamed.contains("[cam_04]") && !renamed.contains("[cam_0]"));
    std::fs::write(&calibration, renamed).unwrap();
    let again = load_dataset_with(recording.path(), None).unwrap();
    assert_eq!(again.cameras, scene.cameras);
    assert!(again.frames.iter().zip(&scene.frames).all(|(a, b)| a.views == b.views));
}

/// A FreeMoCap recording that cannot be read says which file and what is wrong.
#[test]
fn a_broken_freemocap_recording_names_the_file_and_the_problem() {
    use triscope::scene::io::dataset::load_dataset_with;
    let scratch = common::scratch("freemocap-broken");
    let dir = scratch.path();
    let raw = dir.join("output_data/raw_data");
    std::fs::create_dir_all(&raw).unwrap();
    let data = raw.join("sometracker_2dData_numCams_numFrames_numTrackedPoints_pixelXY.npy");
    // No calibration (the array, in float32, is read).
    common::write_npy(&data, &[2, 1, 17, 2], &[100.0; 68]);
    let err = load_dataset_with(dir, None).unwrap_err().to_string();
    assert!(
        err.contains("no *calibration*.toml") && err.contains("intrinsics are required"),
        "{err}"
    );
    // A point count no layout has, from a tracker not known by name.
    common::write_npy_f64(&data, &[2, 1, 20, 2], &[100.0; 80]);
    let err = load_dataset_with(dir, None).unwrap_err().to_string();
    assert!(
        err.contains("pixelXY.npy") && err.contains("field `shape`") && err.contains("20 points per camera and frame"),
        "{err}"
    );
    // Cut short.
    common::write_npy_f64(&data, &[2, 1, 17, 2], &[100.0; 30]);
    let err = load_dataset_with(dir, None).unwrap_err().to_string();
    assert!(
        err.contains("holds fewer values than its shape [2, 1, 17, 2] says"),
        "{err}"
    );
    // Not (cameras, frames, points, 2 or 3).
    common::write_npy_f64(&data, &[2, 17, 2], &[100.0; 68]);
    let err = load_dataset_with(dir, None).unwrap_err().to_string();
    assert!(
        err.contains("field `shape`") && err.contains("expected (cameras, frames, points, 2 or 3)"),
        "{err}"
    );
    // Where newer FreeMoCap versions put a tracker's data, it is found (and read: the
    // calibration is what is missing).
    let nested = dir.join("nested");
    let tracker = nested.join("output_data/vitpose/raw_data");
    std::fs::create_dir_all(&tracker).unwrap();
    common::write_npy_f64(
        &tracker.join("vitpose_2dData_numCams_numFrames_numTrackedPoints_pixelXY.npy"),
        &[2, 1, 17, 2],
        &[100.0; 68],
    );
    let err = load_dataset_with(&nested, None).unwrap_err().to_string();
    assert!(err.contains("no *calibration*.toml"), "{err}");
    // mediapipe's data with fewer points than BlazePose's body.
    let short = raw.join("mediapipe_2dData_numCams_numFrames_numTrackedPoints_pixelXY.npy");
    std::fs::remove_file(&data).unwrap();
    common::write_npy_f64(&short, &[2, 1, 21, 3], &[100.0; 126]);
    let err = load_dataset_with(dir, None).unwrap_err().to_string();
    assert!(
        err.contains("21 points per camera and frame; BlazePose has 33"),
        "{err}"
    );
}

/// The scene's warnings that contain `text`.
fn warnings_containing(scene: &triscope::scene::Scene, text: &str) -> Vec<String> {
    scene.warnings.iter().filter(|w| w.contains(text)).cloned().collect()
}

/// Detections scaled for another image than the calibration's (camera 2's x multiplied by
/// height / width, as a tracker that takes the image's rows for its width writes them) get a
/// warning naming that camera and the calibration, since many keypoints then lie beyond the
/// image; the demo as it is gets none.
#[test]
fn keypoints_beyond_the_calibrations_image_are_warned_of() {
    let said = |scene: &triscope::scene::Scene| warnings_containing(scene, "lie outside");
    assert_eq!(said(&load_pose2sim(&demo()).unwrap()), Vec::<String>::new());
    let scratch = common::demo_rewritten("scaled-x", |camera, k| {
        k.chunks(3)
            .flat_map(|p| {
                let x = if camera == 2 { p[0] * 1920.0 / 1088.0 } else { p[0] };
                [x, p[1], p[2]]
            })
            .collect()
    });
    let warnings = said(&load_pose2sim(scratch.path()).unwrap());
    assert!(
        warnings.len() == 1
            && warnings[0].contains("cam02_json")
            && warnings[0].contains("outside the 1088×1920 image that")
            && warnings[0].contains("Calib.toml"),
        "{warnings:?}"
    );
}

/// A calibration whose `size` has width and height swapped for one camera is warned of by
/// its principal point, which then lies far from the image's centre; the demo as it is is not.
#[test]
fn a_calibration_size_with_width_and_height_swapped_is_warned_of() {
    let said = |scene: &triscope::scene::Scene| warnings_containing(scene, "principal point");
    assert_eq!(said(&load_pose2sim(&demo()).unwrap()), Vec::<String>::new());
    let scratch = common::demo_rewritten("swapped-size", |_, k| k.to_vec());
    let calibration = scratch.path().join("calibration/Calib.toml");
    let text = std::fs::read_to_string(&calibration).unwrap();
    let portrait = "size = [ 1088.0, 1920.0]";
    // cam_02's section is the second.
    let at = text.match_indices(portrait).nth(1).unwrap().0;
    let swapped = format!(
        "{}size = [ 1920.0, 1088.0]{}",
        &text[..at],
        &text[at + portrait.len()..]
    );
    std::fs::write(&calibration, swapped).unwrap();
    let warnings = said(&load_pose2sim(scratch.path()).unwrap());
    assert!(
        warnings.len() == 1
            && warnings[0].contains("Calib.toml: field `cam_02.size`")
            && warnings[0].contains("far from the centre of the 1920×1088 image"),
        "{warnings:?}"
    );
}

/// A FreeMoCap array's third column is OpenPose's confidence (its undetected points at
/// (0, 0, 0)) but mediapipe's depth guess: read as each means it.
#[test]
fn a_freemocap_arrays_third_column_is_read_as_its_tracker_means_it() {
    use triscope::scene::io::freemocap::read_2d_data;
    let scratch = common::scratch("freemocap-third");
    let (cameras, frames, points) = (2, 2, 137);
    let mut values = vec![0.0; cameras * frames * points * 3];
    // Camera 0, frame 0: point 0 detected at 0.8, point 1 not; frame 1: no one.
    values[..3].copy_from_slice(&[100.0, 200.0, 0.8]);
    let write = |name: &str, values: &[f64]| {
        let path = scratch.path().join(name);
        common::write_npy_f64(&path, &[cameras, frames, points, 3], values);
        read_2d_data(&path).unwrap()
    };
    let openpose = write(
        "openpose_2dData_numCams_numFrames_numTrackedPoints_pixelXY.npy",
        &values,
    );
    assert_eq!(openpose.layout.keypoint_count(), 25);
    let seen = openpose.cameras[0][0].as_ref().unwrap();
    assert_eq!((seen[0], seen[1]), ([100.0, 200.0, 0.8], [0.0, 0.0, 0.0]));
    assert!(openpose.cameras[0][1].is_none() && openpose.cameras[1].iter().all(Option::is_none));
    // mediapipe's third column is no confidence: every finite point is detected, at 1.
    let mediapipe = write(
        "mediapipe_2dData_numCams_numFrames_numTrackedPoints_pixelXY.npy",
        &values,
    );
    let seen = mediapipe.cameras[0][0].as_ref().unwrap();
    assert_eq!((seen[0], seen[1]), ([100.0, 200.0, 1.0], [0.0, 0.0, 1.0]));
    // Nor is a third column with values outside [0, 1].
    values[5] = 37.5;
    let other = write("yolo_2dData_numCams_numFrames_numTrackedPoints_pixelXY.npy", &values);
    assert_eq!(other.cameras[0][0].as_ref().unwrap()[0], [100.0, 200.0, 1.0]);
}

/// The marker-system calibration puts the detections near their epipolar lines (the app draws
/// them for a clicked detection, `triscope info` gives these medians); a camera turned by a
/// single degree puts its detections clearly off.
#[test]
fn the_demo_detections_lie_near_their_epipolar_lines_under_the_marker_calibration() {
    let scene = load_pose2sim(&demo()).unwrap();
    let truth = scene.camera_from_world.clone().expect("the demo has a calibration");
    let at_truth = triscope::eval::epipolar_medians_px(&scene, &truth);
    let mut turned = truth.clone();
    turned[1] = nalgebra::Isometry3::rotation(nalgebra::Vector3::x() * 1f64.to_radians()) * turned[1];
    let off = triscope::eval::epipolar_medians_px(&scene, &turned);
    let (at_truth_2, off_2) = (at_truth[1].unwrap(), off[1].unwrap());
    assert!(at_truth_2 < 10.0, "{at_truth:?}");
    assert!(
        off_2 > 2.0 * at_truth_2,
        "{off:?} turned by 1°, {at_truth:?} at the calibration"
    );
    // The others' distances to cam_02's lines grow too, each less than cam_02's own.
    for k in [0, 2, 3] {
        let (a, b) = (at_truth[k].unwrap(), off[k].unwrap());
        assert!(b > a && b - a < off_2 - at_truth_2, "camera {k}: {a} → {b}");
    }
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_triscope"))
        .args(["info", "--dataset"])
        .arg(demo())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .find(|l| l.trim_start().starts_with("cam_02:"))
        .unwrap_or_default();
    assert!(
        line.ends_with(&format!(
            ", {at_truth_2:.1} px median from the calibration's epipolar lines"
        )),
        "{stdout}"
    );
}

/// The README's description of `eval --format json` names every field the JSON has, and none
/// it lacks.
#[test]
fn the_readme_names_every_field_of_the_eval_json() {
    let (json, _) = eval_on_demo(&["--frames", "0:2", "--methods", "calibrated,pt", "--format", "json"]);
    let report: serde_json::Value = serde_json::from_str(&json).expect("eval writes JSON");
    let keys =
        |v: &serde_json::Value| -> Vec<String> { v.as_object().expect("a JSON object").keys().cloned().collect() };
    let pt = &report["methods"][1];
    assert_eq!(pt["name"], "pt");
    let failed = &pt["failed_windows"][0];
    assert!(failed.is_object(), "pt fails on frame 1 of the demo: {json}");
    let mut fields: Vec<String> = [
        keys(&report),
        keys(pt),
        keys(&pt["per_camera"][0]),
        keys(failed),
        keys(&pt["stage_seconds"]),
        keys(&pt["windows"][0]),
    ]
    .concat();
    fields.sort();
    fields.dedup();

    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let start = readme
        .find("JSON output (`--format json`) is `")
        .expect("the README describes the JSON");
    let paragraph = &readme[start..];
    let paragraph = &paragraph[..paragraph.find("\n\n").unwrap_or(paragraph.len())];
    let mut named: Vec<String> = paragraph
        .split('"')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .filter(|s| !s.contains(' '))
        .collect();
    named.sort();
    named.dedup();
    let missing: Vec<&String> = fields.iter().filter(|f| !named.contains(f)).collect();
    let stale: Vec<&String> = named.iter().filter(|n| !fields.contains(n)).collect();
    assert!(missing.is_empty(), "fields the README leaves out: {missing:?}");
    assert!(stale.is_empty(), "names in the README the JSON lacks: {stale:?}");
}
