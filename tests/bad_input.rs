//! Bad input gets a clear error that names the file and the problem, never a panic.

use std::fs;
use std::path::{Path, PathBuf};

use triscope::scene::io::dataset::load_pose2sim;

fn demo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/pose2sim-balancing")
}

/// A fresh copy of the demo with `cameras` cameras and `frames` frames, in a temporary folder
/// removed when dropped.
fn small_dataset(cameras: usize, frames: usize) -> tempfile::TempDir {
    let scratch = tempfile::Builder::new().prefix("triscope-bad-").tempdir().unwrap();
    let dir = scratch.path();
    fs::create_dir_all(dir.join("calibration")).unwrap();
    fs::copy(
        demo().join("calibration/Calib.toml"),
        dir.join("calibration/Calib.toml"),
    )
    .unwrap();
    for k in 1..=cameras {
        let folder = dir.join(format!("pose/cam{k:02}_json"));
        fs::create_dir_all(&folder).unwrap();
        for f in 0..frames {
            let name = format!("cam{k:02}.{f:04}.json");
            fs::copy(demo().join(format!("pose/cam{k:02}_json/{name}")), folder.join(name)).unwrap();
        }
    }
    scratch
}

/// The CLI's output for `args` on the dataset `dir`.
fn cli_on(dir: &Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_triscope"))
        .args(args)
        .arg("--dataset")
        .arg(dir)
        .output()
        .unwrap()
}

fn error_of(dir: &Path) -> String {
    load_pose2sim(dir).expect_err("bad input must be an error").to_string()
}

#[test]
fn a_clean_small_copy_loads() {
    let scratch = small_dataset(2, 3);
    let dir = scratch.path();
    let scene = load_pose2sim(dir).unwrap();
    assert_eq!((scene.cameras.len(), scene.frames.len()), (2, 3));
}

#[test]
fn empty_or_broken_strays_that_outnumber_the_frames_do_not_replace_them() {
    let scratch = small_dataset(2, 3);
    let dir = scratch.path();
    let folder = dir.join("pose/cam02_json");
    // Twelve empty files of one pattern and one broken file: more files than frames.
    for i in 0..12 {
        fs::write(
            folder.join(format!("del_{i:06}_0.json")),
            r#"{"version":1.3,"people":[]}"#,
        )
        .unwrap();
    }
    fs::write(folder.join("notes_1.json"), "not json").unwrap();
    let scene = load_pose2sim(dir).unwrap();
    assert_eq!(scene.frames.len(), 3);
    // Camera 2's frames are the real ones: nearly every joint detected.
    let detected: usize = scene.frames.iter().map(|f| f.views[1].iter().flatten().count()).sum();
    assert!(detected >= 45, "{detected} of 51 joints");
    let w: Vec<&String> = scene.warnings.iter().filter(|w| w.contains("skipped")).collect();
    assert_eq!(w.len(), 1, "{:?}", scene.warnings);
    assert!(
        w[0].contains("skipped 13 files") && w[0].contains("pattern `camNN.NNNN.json`"),
        "{}",
        w[0]
    );
}

#[test]
fn many_stray_files_make_one_short_warning_per_folder() {
    let scratch = small_dataset(2, 20);
    let dir = scratch.path();
    let folder = dir.join("pose/cam02_json");
    // Fewer than the frames, so the frames' pattern is still the folder's.
    for i in 0..8 {
        fs::write(folder.join(format!("backup_{i:02}.json")), r#"{"people": []}"#).unwrap();
    }
    let scene = load_pose2sim(dir).unwrap();
    assert_eq!(scene.frames.len(), 20, "the strays are not frames");
    let strays: Vec<&String> = scene.warnings.iter().filter(|w| w.contains("skipped")).collect();
    assert_eq!(strays.len(), 1, "{:?}", scene.warnings);
    let w = strays[0];
    assert!(w.contains("cam02_json") && w.contains("skipped 8 files"), "{w}");
    assert!(w.contains("pattern `camNN.NNNN.json`"), "{w}");
    // The first five (in name order) by name, the rest counted.
    assert!(
        w.contains(
            "`backup_00.json`, `backup_01.json`, `backup_02.json`, `backup_03.json`, `backup_04.json` and 3 more"
        ),
        "{w}"
    );
    assert!(!w.contains("backup_05"), "{w}");
}

#[test]
fn malformed_json_names_the_file_and_position() {
    let scratch = small_dataset(2, 3);
    let dir = scratch.path();
    let file = dir.join("pose/cam02_json/cam02.0001.json");
    let text = fs::read_to_string(&file).unwrap();
    fs::write(&file, &text[..text.len() / 2]).unwrap();
    let err = error_of(dir);
    assert!(
        err.contains("cam02.0001.json") && err.contains("malformed JSON at line"),
        "{err}"
    );
}

#[test]
fn nan_coordinates_are_named() {
    let scratch = small_dataset(2, 3);
    let dir = scratch.path();
    let file = dir.join("pose/cam01_json/cam01.0002.json");
    let text = fs::read_to_string(&file).unwrap();
    let start = text.find("\"pose_keypoints_2d\":[").unwrap() + "\"pose_keypoints_2d\":[".len();
    let end = start + text[start..].find(',').unwrap();
    fs::write(&file, format!("{}NaN{}", &text[..start], &text[end..])).unwrap();
    let err = error_of(dir);
    assert!(err.contains("cam01.0002.json") && err.contains("NaN"), "{err}");
}

#[test]
fn wrong_keypoint_count_names_the_field() {
    let scratch = small_dataset(2, 2);
    let dir = scratch.path();
    fs::write(
        dir.join("pose/cam01_json/cam01.0000.json"),
        r#"{"people":[{"pose_keypoints_2d":[1,2,0.5,3,4,0.5]}]}"#,
    )
    .unwrap();
    let err = error_of(dir);
    assert!(
        err.contains("cam01.0000.json")
            && err.contains("people[0].pose_keypoints_2d")
            && err.contains(
                "2 keypoints; expected 25 (OpenPose BODY_25B or BODY_25), 26, 68 or 136 (HALPE_26, HALPE_68, HALPE_136), 17 (COCO-17), 133 (COCO-133) or 33 (BlazePose)"
            ),
        "{err}"
    );
}

#[test]
fn an_empty_camera_folder_is_named() {
    let scratch = small_dataset(3, 2);
    let dir = scratch.path();
    for entry in fs::read_dir(dir.join("pose/cam03_json")).unwrap() {
        fs::remove_file(entry.unwrap().path()).unwrap();
    }
    let err = error_of(dir);
    assert!(
        err.contains("cam03_json") && err.contains("empty camera folder"),
        "{err}"
    );
}

#[test]
fn a_calibration_missing_a_camera_is_named() {
    let scratch = small_dataset(3, 2);
    let dir = scratch.path();
    let calib = dir.join("calibration/Calib.toml");
    let text = fs::read_to_string(&calib).unwrap();
    let start = text.find("[cam_03]").unwrap();
    let end = text.find("[cam_04]").unwrap();
    fs::write(&calib, format!("{}{}", &text[..start], &text[end..])).unwrap();
    let err = error_of(dir);
    assert!(
        err.contains("Calib.toml") && err.contains("cam03_json") && err.contains("no calibration"),
        "{err}"
    );
}

#[test]
fn a_single_camera_is_refused() {
    let scratch = small_dataset(1, 2);
    let dir = scratch.path();
    let err = error_of(dir);
    assert!(err.contains("pose") && err.contains("only one camera folder"), "{err}");
}

#[test]
fn fewer_than_eight_usable_joints_is_refused() {
    let scratch = small_dataset(2, 1);
    let dir = scratch.path();
    // Keep only the head and shoulders: 5 of the 17 joints.
    let mut keypoints = vec![0.0; 75];
    for (i, (x, y)) in [
        (0, (500.0, 430.0)),
        (5, (520.0, 500.0)),
        (6, (450.0, 500.0)),
        (18, (510.0, 340.0)),
    ] {
        keypoints[3 * i] = x;
        keypoints[3 * i + 1] = y;
        keypoints[3 * i + 2] = 0.9;
    }
    let body = serde_json::json!({"people": [{"pose_keypoints_2d": keypoints}]}).to_string();
    for k in 1..=2 {
        fs::write(dir.join(format!("pose/cam{k:02}_json/cam{k:02}.0000.json")), &body).unwrap();
    }
    let err = error_of(dir);
    assert!(err.contains("at least 8 are needed"), "{err}");
}

#[test]
fn a_missing_folder_and_a_missing_calibration_are_named() {
    let err = error_of(Path::new("/nonexistent/triscope-data"));
    assert!(
        err.contains("/nonexistent/triscope-data") && err.contains("not a folder"),
        "{err}"
    );
    let scratch = small_dataset(2, 2);
    let dir = scratch.path();
    fs::remove_file(dir.join("calibration/Calib.toml")).unwrap();
    let err = error_of(dir);
    assert!(err.contains("calibration") && err.contains("intrinsics"), "{err}");
}

#[test]
fn the_cli_reports_the_error_and_exits_nonzero() {
    let scratch = small_dataset(1, 2);
    let dir = scratch.path();
    let out = cli_on(dir, &["eval"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("error:") && stderr.contains("only one camera folder"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn the_pt_options_are_checked_and_named() {
    for (option, value) in [
        ("--samples", "4"),
        ("--iterations", "0"),
        ("--likelihood-frames", "0"),
        ("--search-draws", "8"),
        ("--search-candidates", "0"),
        ("--heatmap-sigma", "0"),
        ("--cube-fraction", "-0.1"),
        ("--epsilon", "1"),
        ("--heatmap-size", "1"),
        ("--cube-points", "0"),
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_triscope"))
            .args([
                "eval",
                "--methods",
                "pt",
                "--frames",
                "0:1",
                &format!("{option}={value}"),
            ])
            .output()
            .unwrap();
        assert!(!out.status.success(), "{option} {value} was accepted");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(&format!("error: {option} must be")), "{stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

#[test]
fn an_intrinsics_only_calibration_loads_without_ground_truth_and_pt_runs() {
    let scratch = small_dataset(4, 3);
    let dir = scratch.path();
    let calib = dir.join("calibration/Calib.toml");
    let text: String = fs::read_to_string(&calib)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with("rotation") && !l.starts_with("translation"))
        .map(|l| format!("{l}\n"))
        .collect();
    fs::write(&calib, text).unwrap();
    let scene = load_pose2sim(dir).unwrap();
    assert!(scene.camera_from_world.is_none() && scene.frames.iter().all(|f| f.joints_world.is_none()));
    // `info` says so in words.
    let info = cli_on(dir, &["info"]);
    let first = String::from_utf8_lossy(&info.stdout)
        .lines()
        .next()
        .unwrap_or_default()
        .to_string();
    assert!(
        first.ends_with("4 cameras, 3 frames, ground-truth cameras: no, 3D reference: none"),
        "{first}"
    );
    let out = cli_on(
        dir,
        &[
            "eval",
            "--methods",
            "calibrated,pt-points",
            "--window",
            "all",
            "--format",
            "json",
        ],
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let methods = report["methods"].as_array().unwrap();
    assert!(methods[0]["notes"][0]
        .as_str()
        .unwrap()
        .contains("needs ground-truth cameras"));
    assert!(
        methods[1]["rot_err_deg"].is_null() && methods[1]["e_2d_px"].as_f64().unwrap() < 50.0,
        "{}",
        methods[1]
    );
}

#[test]
fn infinite_and_negative_values_are_named() {
    let scratch = small_dataset(2, 2);
    let dir = scratch.path();
    let file = dir.join("pose/cam02_json/cam02.0001.json");
    let text = fs::read_to_string(&file).unwrap();
    let start = text.find("\"pose_keypoints_2d\":[").unwrap() + "\"pose_keypoints_2d\":[".len();
    let end = start + text[start..].find(',').unwrap();
    fs::write(&file, format!("{}1e999{}", &text[..start], &text[end..])).unwrap();
    let err = error_of(dir);
    assert!(err.contains("cam02.0001.json"), "{err}");
    // A negative confidence (the third number of a keypoint).
    let second = end + 1 + text[end + 1..].find(',').unwrap();
    let third_end = second + 1 + text[second + 1..].find(',').unwrap();
    fs::write(&file, format!("{},-0.5{}", &text[..second], &text[third_end..])).unwrap();
    let err = error_of(dir);
    assert!(
        err.contains("cam02.0001.json") && err.contains("negative confidence"),
        "{err}"
    );
}

#[test]
fn degenerate_intrinsics_are_named_and_an_extra_camera_is_a_warning() {
    let scratch = small_dataset(2, 2);
    let dir = scratch.path();
    let calib = dir.join("calibration/Calib.toml");
    let text = fs::read_to_string(&calib).unwrap();
    // The demo calibrates 4 cameras for these 2 folders: a warning, not an error.
    let scene = load_pose2sim(dir).unwrap();
    assert!(
        scene
            .warnings
            .iter()
            .any(|w| w.contains("4 cameras calibrated, 2 have detections")),
        "{:?}",
        scene.warnings
    );
    fs::write(&calib, text.replacen("[ [ 1681.244873046875,", "[ [ 0.0,", 1)).unwrap();
    let err = error_of(dir);
    assert!(err.contains("cam_01.matrix") && err.contains("fx > 0"), "{err}");
    fs::write(&calib, text.replacen("[ [ 1681.244873046875,", "[ [ 16812.4,", 1)).unwrap();
    let err = error_of(dir);
    assert!(err.contains("cam_01.matrix") && err.contains("pixel aspect"), "{err}");
}

#[test]
fn bad_trace_files_are_named_errors() {
    use rand::SeedableRng;
    use triscope::estimate::probtri::{run_pt, PtOptions};
    use triscope::estimate::Method;
    use triscope::scene::synthetic::{generate, SyntheticOptions};
    use triscope::trace::{read_trace_file, write_trace_file};

    let scene = generate(&SyntheticOptions {
        frames: 2,
        ..Default::default()
    })
    .unwrap();
    let options = PtOptions {
        samples: 16,
        iterations: 2,
        ..PtOptions::default().with_point_likelihood()
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let trace = run_pt(&scene.frames, &scene.cameras, None, None, &options, &mut rng)
        .unwrap()
        .trace;
    let scratch = tempfile::Builder::new()
        .prefix("triscope-bad-trace-")
        .tempdir()
        .unwrap();
    let dir = scratch.path();
    let good = dir.join("good.json");
    write_trace_file(&good, &[(Method::PtPoints, 0, &trace)]).unwrap();
    let read = read_trace_file(&good).unwrap();
    assert_eq!(read[0].0, Method::PtPoints);
    assert_eq!(read[0].1.trace, trace);
    assert_eq!(read[0].1.trace.frames_in(&scene), Ok(0..2));

    let case = |name: &str, text: &str| -> String {
        let path = dir.join(name);
        fs::write(&path, text).unwrap();
        let e = read_trace_file(&path)
            .expect_err("a bad trace file must be an error")
            .to_string();
        assert!(e.contains(name), "{e} names the file");
        e
    };
    let good_text = fs::read_to_string(&good).unwrap();
    // A file written before traces recorded their likelihood still reads, without it.
    let mut old: serde_json::Value = serde_json::from_str(&good_text).unwrap();
    assert!(old[0]["trace"].as_object_mut().unwrap().remove("likelihood").is_some());
    let old_path = dir.join("old.json");
    fs::write(&old_path, old.to_string()).unwrap();
    assert_eq!(read_trace_file(&old_path).unwrap()[0].1.trace.likelihood, None);
    // A recorded likelihood out of range (here heatmaps of 10⁸ × 10⁸ cells, which the app would
    // render) is named, not used.
    let mut huge = trace.clone();
    huge.likelihood.as_mut().unwrap().heatmap.size = 100_000_000;
    write_trace_file(&old_path, &[(Method::PtPoints, 0, &huge)]).unwrap();
    let e = read_trace_file(&old_path).unwrap_err().to_string();
    assert!(
        e.contains("`likelihood.heatmap.size` is 100000000, must be in 2..=1024"),
        "{e}"
    );
    assert!(case("not-json.json", "{oops").contains("not a triscope trace file"));
    assert!(case("empty.json", "[]").contains("holds no trace"));
    assert!(case("method.json", &good_text.replacen("\"pt-points\"", "\"ba\"", 1))
        .contains("traces are of pt or pt-points"));
    // A hypothesis with a camera missing: caught before any view indexes it.
    let mut short = trace.clone();
    short.iterations[1].samples[3].poses.pop();
    let path = dir.join("short.json");
    write_trace_file(&path, &[(Method::PtPoints, 0, &short)]).unwrap();
    let e = read_trace_file(&path).unwrap_err().to_string();
    assert!(e.contains("iteration 1, sample 3 has 3 poses, `cameras` is 4"), "{e}");
    let mut frames = trace.clone();
    frames.joints_algebraic.pop();
    write_trace_file(&path, &[(Method::PtPoints, 0, &frames)]).unwrap();
    assert!(read_trace_file(&path)
        .unwrap_err()
        .to_string()
        .contains("`joints_algebraic` has 1 skeletons for 2 frames"));
    // Over another scene: a frame it does not have, another camera count.
    let mut other = scene.clone();
    other.select_frames(1..2);
    assert!(trace
        .frames_in(&other)
        .unwrap_err()
        .contains("frame 0 is not in the scene"));
    let mut gap = trace.clone();
    gap.frames[1] = 7;
    assert!(gap
        .frames_in(&scene)
        .unwrap_err()
        .contains("frames 0…7 are not consecutive frames"));
    let five = generate(&SyntheticOptions {
        cameras: Some(5),
        frames: 2,
        ..Default::default()
    })
    .unwrap();
    assert!(trace.frames_in(&five).unwrap_err().contains("the trace has 4 cameras"));
}

#[test]
fn keypoints_far_outside_the_image_are_left_out_with_a_warning() {
    let scratch = small_dataset(2, 3);
    let dir = scratch.path();
    let file = dir.join("pose/cam02_json/cam02.0001.json");
    let clean = load_pose2sim(dir).unwrap();
    let seen =
        |scene: &triscope::scene::Scene| -> usize { scene.frames[1].views[1].iter().filter(|o| o.is_some()).count() };
    // The subject's first keypoint (the nose, BODY_25B) thrown 10⁶ px off the image.
    let text = fs::read_to_string(&file).unwrap();
    let start = text.find("\"pose_keypoints_2d\":[").unwrap() + "\"pose_keypoints_2d\":[".len();
    let end = start + text[start..].find(',').unwrap();
    fs::write(&file, format!("{}1e6{}", &text[..start], &text[end..])).unwrap();
    let scene = load_pose2sim(dir).unwrap();
    let warning = scene
        .warnings
        .iter()
        .find(|w| w.contains("outside the"))
        .unwrap_or_else(|| panic!("no warning in {:?}", scene.warnings));
    assert!(
        warning.contains("cam02_json") && warning.contains("1 keypoint") && warning.contains("frame 1"),
        "{warning}"
    );
    assert_eq!(seen(&scene) + 1, seen(&clean), "the nose must be left out, and only it");
    // The nose is the only source of joint 9 (neck_nose).
    assert!(scene.frames[1].views[1][9].is_none() && clean.frames[1].views[1][9].is_some());
    assert_eq!(scene.frames[0], clean.frames[0], "other frames are untouched");
}

#[test]
fn a_frame_range_past_the_dataset_is_cut_with_a_warning_and_one_beyond_it_is_an_error() {
    let scratch = small_dataset(2, 3);
    let dir = scratch.path();
    let run = |frames: &str| {
        cli_on(
            dir,
            &[
                "eval",
                "--methods",
                "calibrated",
                "--format",
                "json",
                "--frames",
                frames,
            ],
        )
    };
    let cut = run("1:50");
    assert!(cut.status.success(), "{}", String::from_utf8_lossy(&cut.stderr));
    let stderr = String::from_utf8_lossy(&cut.stderr);
    assert!(
        stderr.contains("warning: --frames 1:50: the scene has 3 frames; using 1:3"),
        "{stderr}"
    );
    let report: serde_json::Value = serde_json::from_slice(&cut.stdout).unwrap();
    assert_eq!(report["frames"].as_u64(), Some(2), "{report}");
    let inside = run("0:2");
    assert!(!String::from_utf8_lossy(&inside.stderr).contains("--frames"));
    let beyond = run("5:9");
    assert!(!beyond.status.success());
    let stderr = String::from_utf8_lossy(&beyond.stderr);
    assert!(stderr.contains("error: --frames 5:9: no frames in range"), "{stderr}");
}

#[test]
fn an_output_that_cannot_be_written_is_refused_before_the_run_and_an_existing_one_is_kept() {
    let scratch = small_dataset(2, 3);
    let dir = scratch.path();
    let scratch = dir.join("outputs");
    std::fs::create_dir(&scratch).unwrap();
    let run = |args: &[&str]| cli_on(dir, args);
    // A run that passes the output check and fails on its options after it.
    let failing_with_trace = |trace: &Path| {
        let out = run(&[
            "eval",
            "--methods",
            "pt",
            "--samples",
            "0",
            "--trace",
            trace.to_str().unwrap(),
        ]);
        assert!(!out.status.success());
        assert!(String::from_utf8_lossy(&out.stderr).contains("--samples"));
    };
    let missing = scratch.join("no-such-folder/run.json");
    let out = run(&["eval", "--methods", "pt", "--trace", missing.to_str().unwrap()]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("error: --trace") && stderr.contains("no-such-folder") && stderr.contains("does not exist"),
        "{stderr}"
    );
    // Refused before anything ran: no table was printed.
    assert!(out.stdout.is_empty(), "{}", String::from_utf8_lossy(&out.stdout));

    let folder = scratch.to_str().unwrap();
    let out = run(&["calibrate", "--method", "calibrated", "--out", folder]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("error: --out") && stderr.contains("is a folder"),
        "{stderr}"
    );
    assert!(out.stdout.is_empty(), "{}", String::from_utf8_lossy(&out.stdout));

    // An existing file passes the check untouched, and a run that fails after it leaves it so.
    let existing = scratch.join("old.json");
    std::fs::write(&existing, "an earlier trace").unwrap();
    failing_with_trace(&existing);
    assert_eq!(std::fs::read_to_string(&existing).unwrap(), "an earlier trace");
    // A new file's check leaves nothing behind.
    let fresh = scratch.join("fresh.json");
    failing_with_trace(&fresh);
    assert!(!fresh.exists());
}
