//! UI tests: the app on the bundled demo, rendered headless by egui_kittest's wgpu renderer
//! (lavapipe in CI), driven by role and label. Every random choice comes from the fixed seed,
//! the clock is kittest's, and measured times are hidden, so the images are reproducible.
//! Views with the 3D paint callback get a looser pixel budget, as rerun does for 3D.
//!
//! They need a graphics adapter (lavapipe will do: `apt-get install mesa-vulkan-drivers`).
//! Without one they say so and pass, unless `TRISCOPE_REQUIRE_GPU` is set, as CI sets it.
//!
//! `UPDATE_SNAPSHOTS=1 cargo test --test ui` rewrites tests/snapshots/.
#![cfg(feature = "gui")]

mod common;

use egui::Key;
use egui_kittest::kittest::Queryable;
use egui_kittest::{OsThreshold, SnapshotOptions};
use triscope::app::model::SceneSource;
use triscope::app::snapshot::{gpu_available, NO_ADAPTER};
use triscope::app::{cameras_view, AppConfig, Tab};
use triscope::estimate::Method;
use triscope::scene::heatmap::{HeatmapOptions, Heatmaps};

const SIZE: [u32; 2] = [1400, 900];

/// The app on `config`, or `None` (with a note) where no adapter exists and none is required.
fn harness(config: AppConfig, size: [u32; 2]) -> Option<egui_kittest::Harness<'static, triscope::app::TriscopeApp>> {
    if !gpu_available() {
        assert!(std::env::var_os("TRISCOPE_REQUIRE_GPU").is_none(), "{NO_ADAPTER}");
        eprintln!("skipping a UI test: {NO_ADAPTER}");
        return None;
    }
    Some(triscope::app::snapshot::harness(config, size))
}

fn config(tab: Tab) -> AppConfig {
    AppConfig {
        tab,
        evaluate_clip: false,
        hide_timings: true,
        ..AppConfig::default()
    }
}

/// The app on a dataset folder (its keypoints as the detections say), settled.
fn dataset_harness(
    dir: &std::path::Path,
    tab: Tab,
) -> Option<egui_kittest::Harness<'static, triscope::app::TriscopeApp>> {
    let mut h = harness(
        AppConfig {
            source: SceneSource::Dataset(dir.to_path_buf(), None),
            ..config(tab)
        },
        SIZE,
    )?;
    settle(&mut h);
    Some(h)
}

/// Lines drawn by the GPU may differ by a few pixels across drivers.
fn loose() -> SnapshotOptions {
    SnapshotOptions::new().max_failed_pixels(OsThreshold::new(400))
}

/// Steps the app until its background jobs are done (at most 10 s), then lets it draw.
fn settle(h: &mut egui_kittest::Harness<'static, triscope::app::TriscopeApp>) {
    for _ in 0..2000 {
        h.step();
        if !h.state().busy() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    h.run_steps(2);
}

fn differing_pixels(a: &image::RgbaImage, b: &image::RgbaImage) -> usize {
    assert_eq!(a.dimensions(), b.dimensions());
    a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count()
}

#[test]
fn overview_shows_every_method_on_the_demo() {
    let Some(mut h) = harness(config(Tab::Overview), SIZE) else {
        return;
    };
    let analysis = h.state().analysis().expect("blocking mode finishes the analysis");
    assert_eq!(analysis.runs.len(), 7);
    assert!(analysis.trace(Method::Pt).is_some() && analysis.trace(Method::PtPoints).is_some());
    // The table lists every method; the timeline shows the last iteration.
    for m in ["calibrated", "ransac8", "ba-ransac", "ba-gt", "pt-points"] {
        assert!(h.query_all_by_label(m).count() >= 1, "no {m} in the overview");
    }
    h.get_by_label_contains("iteration 3 of 3:");
    // With ground truth, the overview's table gives the errors against it.
    assert_eq!(h.query_all_by_label("rot. err °").count(), 1);
    assert_eq!(h.query_all_by_label("epipolar px").count(), 0);
    // The camera grid stays inside the window: its right column ends where the page does (a
    // header row too wide for the column once widened the page past the window's edge).
    let left = h.get_by_label_contains("cam_01 · ").rect().min.x;
    let right = h.get_by_label_contains("cam_02 · ").rect().min.x;
    assert!(
        right + (right - left) <= SIZE[0] as f32 + 1.0,
        "columns at {left} and {right}"
    );
    assert!(h.get_by_label("its view's peak").rect().max.x <= SIZE[0] as f32);
    h.snapshot_options("overview", &loose());
    // The demo's two folders with stray files give one note each, naming both files.
    h.get_by_label("2 notes").click();
    h.run_steps(2);
    let strays: Vec<String> = h
        .query_all_by_label_contains("skipped 2 files whose names do not follow")
        .map(|n| n.value().unwrap_or_default())
        .collect();
    assert_eq!(strays.len(), 2, "{strays:?}");
    assert!(strays
        .iter()
        .all(|n| n.contains("`del_000000_0.json`, `del_000001_0.json`")));
}

#[test]
fn stepping_the_timeline_redraws_the_hypotheses() {
    let Some(mut h) = harness(config(Tab::View3d), SIZE) else {
        return;
    };
    let last = h.render().expect("render");
    h.get_by_label("|< Initialisation").click();
    h.run_steps(2);
    h.get_by_label_contains("initialisation of 3:");
    let first = h.render().expect("render");
    // The initial proposal's samples are spread far wider than the last iteration's.
    assert!(differing_pixels(&last, &first) > 2000, "the 3D view did not change");
    h.snapshot_options("3d_initialisation", &loose());

    h.get_by_label("Next >").click();
    h.run_steps(2);
    h.get_by_label_contains("iteration 1 of 3:");
    h.key_press(Key::ArrowRight);
    h.run_steps(2);
    h.get_by_label_contains("iteration 2 of 3:");
    h.key_press(Key::ArrowLeft);
    h.key_press(Key::ArrowLeft);
    h.run_steps(2);
    h.get_by_label_contains("initialisation of 3:");
}

#[test]
fn switching_views_by_their_tabs() {
    let Some(mut h) = harness(config(Tab::Overview), SIZE) else {
        return;
    };
    h.get_by_label("Volume").click();
    h.run_steps(3);
    h.get_by_label_contains("ring: soft-argmax");
    h.snapshot("volume");

    h.get_by_label("Cameras").click();
    h.run_steps(3);
    h.get_by_label("Heatmap");
    h.snapshot("cameras");

    h.get_by_label("Plots").click();
    h.run_steps(3);
    h.get_by_label("effective sample size");
    h.snapshot("plots");
}

#[test]
fn the_samples_can_be_laid_out_by_t_sne_and_back() {
    let Some(mut h) = harness(config(Tab::Plots), SIZE) else {
        return;
    };
    h.get_by_label_contains("samples on their two principal axes");
    let pca = h.render().expect("render");
    h.get_by_label("t-SNE").click();
    settle(&mut h);
    h.get_by_label_contains("samples by t-SNE (neighbourhoods kept, distances not)");
    let tsne = h.render().expect("render");
    assert!(differing_pixels(&pca, &tsne) > 2000, "the layout did not change");
    h.get_by_label("PCA").click();
    settle(&mut h);
    let again = h.render().expect("render");
    // The same picture, up to the pointer the click leaves over the button (~150 pixels).
    let changed = differing_pixels(&pca, &again);
    assert!(changed < 400, "PCA is not drawn as before: {changed} pixels differ");
}

#[test]
fn the_samples_colour_key_gives_the_shown_iterations_log_likelihood_range() {
    let Some(mut h) = harness(config(Tab::Plots), SIZE) else {
        return;
    };
    let trace = h
        .state()
        .analysis()
        .and_then(|a| a.trace(Method::Pt))
        .expect("blocking mode finishes pt's run")
        .clone();
    let range = |i: usize| {
        let finite: Vec<f64> = trace.iterations[i]
            .samples
            .iter()
            .map(|s| s.log_likelihood)
            .filter(|l| l.is_finite())
            .collect();
        let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi, trace.iterations[i].samples.len() - finite.len())
    };
    // The last iteration is shown first: its range, nothing masked there.
    let last = trace.iterations.len() - 1;
    h.get_by_label_contains(&format!("iteration {last}: weights"));
    let (lo, hi, masked) = range(last);
    assert!(lo < hi && masked == 0, "{lo} {hi} {masked}");
    let (low, high) = triscope::app::plots::log_likelihood_key(lo, hi);
    h.get_by_label(&low);
    h.get_by_label(&high);
    assert!(h.query_by_label_contains("masked (grey)").is_none());

    // The initialisation: the broad prior puts some samples behind a camera (masked, grey).
    h.get_by_label("|< Initialisation").click();
    h.run_steps(3);
    h.get_by_label_contains("iteration 0: weights");
    let (lo0, hi0, masked0) = range(0);
    assert!(masked0 > 0 && (lo0, hi0) != (lo, hi), "{lo0} {hi0} {masked0}");
    let (low0, high0) = triscope::app::plots::log_likelihood_key(lo0, hi0);
    h.get_by_label(&low0);
    h.get_by_label(&high0);
    h.get_by_label(&format!("· {masked0} masked (grey)"));
}

#[test]
fn landscape_sweeps_every_likelihood() {
    let Some(mut h) = harness(config(Tab::Landscape), SIZE) else {
        return;
    };
    for kind in ["product", "heatmap-points", "points", "paper"] {
        assert!(h.query_all_by_label(kind).count() >= 1, "no {kind} plot");
    }
    h.snapshot("landscape");
}

/// A dataset that fails to load at start leaves no scene: the pages say so and what to do,
/// not "computing…" for ever, and the demo opens from the Scene panel.
#[test]
fn a_bad_dataset_at_start_says_there_is_no_scene() {
    let missing = std::env::temp_dir().join("triscope-no-such-dataset");
    let Some(mut h) = harness(
        AppConfig {
            source: SceneSource::Dataset(missing, None),
            ..config(Tab::Overview)
        },
        SIZE,
    ) else {
        return;
    };
    settle(&mut h);
    assert_eq!(h.state().errors().len(), 1, "{:?}", h.state().errors());
    assert!(h.state().analysis().is_none());
    assert!(
        h.query_all_by_label_contains("No scene: open a dataset").count() >= 1,
        "the overview's views say there is no scene"
    );
    assert!(h.query_by_label_contains("computing").is_none());
    assert_eq!(
        h.query_all_by_label("no scene").count(),
        2,
        "the top bar and the Scene panel"
    );
    h.get_by_label("Demo").click();
    settle(&mut h);
    assert!(h.state().analysis().is_some());
    assert!(h.query_by_label_contains("No scene").is_none());
    assert_eq!(h.query_all_by_label("bundled demo (Pose2Sim balancing)").count(), 2);
}

#[test]
fn a_bad_dataset_shows_an_error_and_keeps_the_scene() {
    let Some(mut h) = harness(config(Tab::Table), SIZE) else {
        return;
    };
    let missing = std::env::temp_dir().join("triscope-no-such-dataset");
    h.state_mut().open(SceneSource::Dataset(missing, None));
    settle(&mut h);
    assert_eq!(h.state().errors().len(), 1, "{:?}", h.state().errors());
    h.get_by_label_contains("Error: could not open");
    // The demo's analysis is still there and still shown.
    assert!(h.state().analysis().is_some());
    h.get_by_label("This window");
    assert!(
        h.query_all_by_label("pt-points").count() >= 2,
        "pt-points is in the controls and the table"
    );
    h.get_by_label("Dismiss").click();
    h.run_steps(2);
    assert!(h.query_by_label_contains("Error: could not open").is_none());
}

#[test]
fn the_table_page_says_where_each_pt_run_spent_its_time() {
    let shown = AppConfig {
        hide_timings: false,
        ..config(Tab::Table)
    };
    let Some(h) = harness(shown, SIZE) else {
        return;
    };
    let analysis = h.state().analysis().expect("blocking mode finishes the analysis");
    for method in [Method::Pt, Method::PtPoints] {
        let run = analysis.run(method).expect("the demo runs pt");
        let stages = run.stages.expect("a pt run returns its stage times");
        // The stages are parts of the run the table's time column measures.
        assert!(
            stages.total() > 0.0 && stages.total() <= run.seconds,
            "{method:?}: stages {} s of {} s",
            stages.total(),
            run.seconds
        );
        let text = triscope::app::table::stage_times_text(&stages, false);
        assert!(text.starts_with("start ") && text.contains(" · readout "), "{text}");
        h.get_by_label(&format!("time by stage: {text}"));
    }
    // Only pt's two runs have stages.
    assert!(analysis.runs.iter().filter(|r| r.stages.is_some()).count() == 2);
    assert_eq!(h.query_all_by_label_contains("time by stage: ").count(), 2);

    // Hidden timings (snapshots) hide every figure; the overview's table has no room for them.
    let Some(hidden) = harness(config(Tab::Table), SIZE) else {
        return;
    };
    let lines: Vec<String> = hidden
        .query_all_by_label_contains("time by stage: ")
        .map(|n| n.value().unwrap_or_default())
        .collect();
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert!(
        lines
            .iter()
            .all(|l| l.contains("readout —") && !l.chars().any(|c| c.is_ascii_digit())),
        "{lines:?}"
    );
    let Some(overview) = harness(config(Tab::Overview), SIZE) else {
        return;
    };
    overview.get_by_label("This window");
    assert!(overview.query_by_label_contains("time by stage").is_none());
}

#[test]
fn exports_round_trip() {
    let Some(mut h) = harness(config(Tab::Overview), SIZE) else {
        return;
    };
    let dir_scratch = common::scratch("ui-export");
    let dir = dir_scratch.path();

    let trace_path = dir.join("trace.json");
    h.state().export_trace(&trace_path).expect("trace export");
    let entries = triscope::trace::read_trace_file(&trace_path).expect("the trace reads back");
    assert_eq!(entries.len(), 1);
    let (method, entry) = &entries[0];
    assert_eq!(*method, Method::Pt);
    let trace = &entry.trace;
    let shown = h.state().analysis().unwrap().trace(Method::Pt).unwrap();
    assert_eq!(trace.iterations.len(), shown.iterations.len());
    assert_eq!(trace.posterior_mean, shown.posterior_mean);
    assert_eq!(trace.map, shown.map);

    let calibration_path = dir.join("Calib.toml");
    let note = h
        .state()
        .export_calibration(&calibration_path)
        .expect("calibration export");
    assert!(note.contains("body height"), "{note}");
    // One frame has no windows to measure an uncertainty from: the file and the notice say so.
    assert!(note.contains("uncertainty not measured"), "{note}");
    let text = std::fs::read_to_string(&calibration_path).unwrap();
    assert!(text.starts_with("# Cameras estimated from the person alone"), "{text}");
    assert!(text.contains("(pt, seed 0) on frame 0 of"), "{text}");
    assert!(text.contains("# Uncertainty: not measured"), "{text}");
    let cameras = triscope::scene::io::calibration::read_calibration(&calibration_path).expect("reads back");
    // The menu's way, as a job: the same file, and the notice when it is written.
    let from_job = dir.join("Calib_job.toml");
    h.state_mut().start_export_calibration(from_job.clone());
    settle(&mut h);
    assert!(
        h.state()
            .notices()
            .iter()
            .any(|n| n.contains("Calib_job.toml") && n.contains("calibration of pt written")),
        "{:?}",
        h.state().notices()
    );
    assert_eq!(std::fs::read_to_string(&from_job).unwrap(), text);
    let estimate = h
        .state()
        .analysis()
        .unwrap()
        .run(Method::Pt)
        .unwrap()
        .estimate
        .clone()
        .unwrap();
    assert_eq!(cameras.len(), estimate.camera_from_cam0.len());
    // The export's world is its own (z up, on the floor); relative rotations are the estimate's.
    let world_from_cam0 = cameras[0].camera_from_world.unwrap().inverse();
    for (c, e) in cameras.iter().zip(&estimate.camera_from_cam0) {
        let cam_from_cam0 = c.camera_from_world.unwrap() * world_from_cam0;
        assert!(cam_from_cam0.rotation.angle_to(&e.rotation) < 1e-6);
    }
}

/// The demo, a folder of heatmaps of its first `frames` frames as a user writes them, and
/// those maps as loaded. They are wider than the app renders its own (σ 2.5 cells), so which
/// maps a run used shows in its scores.
#[allow(clippy::type_complexity)]
fn wide_heatmaps_of_the_demo(
    tag: &str,
    frames: usize,
) -> (triscope::scene::Scene, tempfile::TempDir, Vec<Vec<Option<Heatmaps>>>) {
    let demo = SceneSource::Demo.load().unwrap();
    let dir = common::scratch(&format!("ui-{tag}"));
    let wide = HeatmapOptions {
        sigma_cells: 2.5,
        ..Default::default()
    };
    common::export_with(&demo.window(0..frames), dir.path(), &wide);
    let loaded = triscope::scene::io::heatmaps::load_heatmaps(dir.path(), &demo)
        .unwrap()
        .maps;
    (demo, dir, loaded)
}

/// A user's heatmaps (`--heatmaps DIR`) are what `pt` scores with and what the Cameras page
/// shows, and *File → Render heatmaps from keypoints* goes back.
#[test]
fn the_users_heatmaps_are_scored_and_shown_until_dropped() {
    use std::sync::Arc;
    use triscope::eval::{run_methods, EvalOptions, Window};
    let (demo, dir, loaded) = wide_heatmaps_of_the_demo("heatmaps", 2);
    let Some(mut h) = harness(
        AppConfig {
            heatmaps: Some(dir.path().to_path_buf()),
            ..config(Tab::Cameras)
        },
        SIZE,
    ) else {
        return;
    };
    h.run_steps(2);
    assert_eq!(h.state().heatmaps_dir(), Some(dir.path()));
    h.get_by_label_contains("heatmaps: yours, from");
    let analysis = h.state().analysis().unwrap();
    for (k, shown) in analysis.heatmaps.iter().enumerate() {
        assert_eq!(
            shown.as_ref().unwrap().values,
            loaded[0][k].as_ref().unwrap().values,
            "camera {k}"
        );
    }
    // pt's answer is the library's on the same maps.
    let mut options = EvalOptions::new(vec![Method::Pt], Window::All, 0);
    options.pt = h.state().settings().pt;
    options.heatmaps = Some(Arc::new(loaded[0..1].to_vec()));
    let expected = run_methods(&demo.window(0..1), &options, &|| {})
        .remove(0)
        .remove(0)
        .result
        .unwrap();
    let on_users = analysis.run(Method::Pt).unwrap().estimate.clone().unwrap();
    assert_eq!(on_users.camera_from_cam0, expected.camera_from_cam0);
    let scores = |a: &triscope::app::model::FrameAnalysis| -> Vec<f64> {
        let trace = a.trace(Method::Pt).unwrap();
        trace.iterations[0].samples.iter().map(|s| s.log_likelihood).collect()
    };
    let scored_on_users = scores(analysis);

    h.get_by_role_and_label(egui::accesskit::Role::Button, "File").click();
    h.run_steps(2);
    h.get_by_label("Render heatmaps from keypoints").click();
    settle(&mut h);
    assert!(h.state().heatmaps_dir().is_none());
    assert!(h.query_by_label_contains("heatmaps: yours").is_none());
    let analysis = h.state().analysis().unwrap();
    let rendered = Heatmaps::render(&demo.frames[0].views[0], &h.state().settings().pt.likelihood.heatmap).unwrap();
    assert_eq!(analysis.heatmaps[0].as_ref().unwrap().values, rendered.values);
    // The same draws (same seed) scored on other maps. (The answer can be the same: on this
    // frame pt answers with its bundle-adjusted start.)
    let scored_on_rendered = scores(analysis);
    assert_eq!(scored_on_rendered.len(), scored_on_users.len());
    assert!(scored_on_rendered
        .iter()
        .zip(&scored_on_users)
        .all(|(a, b)| a != b || !a.is_finite()));
}

/// The demo's first `frames` frames' heatmaps (rendered at the default σ) written in COCO-17's
/// channel order, as a COCO network would predict them.
fn coco_heatmaps_of_the_demo(tag: &str, frames: usize) -> (triscope::scene::Scene, tempfile::TempDir) {
    let demo = SceneSource::Demo.load().unwrap();
    let dir = common::scratch(&format!("ui-{tag}"));
    let h36m = dir.path().join("h36m");
    let rendered = common::export_with(&demo.window(0..frames), &h36m, &HeatmapOptions::default());
    common::export_as_coco(&demo.window(0..frames), &rendered, dir.path());
    std::fs::remove_dir_all(h36m).unwrap();
    (demo, dir)
}

/// The app on the demo with COCO-ordered heatmaps `dir`, settled: its first analysis scored on
/// them as read for the default σ.
fn coco_heatmaps_harness(dir: &std::path::Path) -> Option<egui_kittest::Harness<'static, triscope::app::TriscopeApp>> {
    let mut h = harness(
        AppConfig {
            heatmaps: Some(dir.to_path_buf()),
            heatmap_joints: Some(triscope::scene::io::heatmaps::HeatmapJoints::Coco17),
            ..config(Tab::Cameras)
        },
        SIZE,
    )?;
    settle(&mut h);
    let first = h.state().analysis().unwrap().user_heatmaps.clone().unwrap();
    assert_eq!(first.rendered_with, HeatmapOptions::default());
    Some(h)
}

/// COCO-17-ordered heatmaps lack four joints, which the app renders from the keypoints; when
/// the heatmap σ changes, the next run scores channels rendered with the new σ (by the run's
/// job, not the UI thread), and the app keeps that copy for the runs after it.
#[test]
fn coco_ordered_heatmaps_follow_the_heatmap_sigma_of_the_next_run() {
    use std::sync::Arc;
    use triscope::scene::io::heatmaps::{load_heatmaps_as, HeatmapJoints};
    let (demo, dir) = coco_heatmaps_of_the_demo("coco-sigma", 2);
    let Some(mut h) = coco_heatmaps_harness(dir.path()) else {
        return;
    };
    let first = h.state().analysis().unwrap().user_heatmaps.clone().unwrap();

    let wide = HeatmapOptions {
        sigma_cells: 2.5,
        ..Default::default()
    };
    h.state_mut().settings_mut().pt.likelihood.heatmap = wide;
    h.run_steps(2);
    h.get_by_label("Run *").click();
    settle(&mut h);
    let analysis = h.state().analysis().unwrap();
    assert_eq!(analysis.settings.pt.likelihood.heatmap, wide);
    let scored = analysis.user_heatmaps.clone().unwrap();
    assert_eq!(scored.rendered_with, wide);
    // What reading the folder for σ 2.5 gives: the four rendered channels at σ 2.5, the
    // user's own as they were.
    let expected = load_heatmaps_as(dir.path(), &demo, Some(HeatmapJoints::Coco17), &wide).unwrap();
    assert!(*scored.maps == expected.maps);
    assert!(*scored.maps != *first.maps);
    assert!(
        analysis.heatmaps == expected.maps[0],
        "the Cameras page shows the maps scored"
    );

    // Run again with the same σ: the same copy, not rendered again.
    h.get_by_role_and_label(egui::accesskit::Role::Button, "Run").click();
    settle(&mut h);
    let again = h.state().analysis().unwrap().user_heatmaps.clone().unwrap();
    assert!(Arc::ptr_eq(&again, &scored));
}

/// A trace scored on a user's heatmaps says so when opened without them, and is shown again
/// over them (not re-run) once they are opened.
#[test]
fn a_trace_scored_on_a_users_heatmaps_is_shown_over_them_once_opened() {
    use std::sync::Arc;
    use triscope::eval::{evaluate_traced, EvalOptions, Window};
    let (demo, dir, loaded) = wide_heatmaps_of_the_demo("trace-heatmaps", 1);
    // What `triscope eval --frames 0:1 --methods pt --heatmaps DIR --trace FILE` writes.
    let mut options = EvalOptions::new(vec![Method::Pt], Window::All, 0);
    options.trace_window = Some(0);
    options.heatmaps = Some(Arc::new(loaded[0..1].to_vec()));
    let (_, traces) = evaluate_traced(&demo.window(0..1), &options, &|| {});
    assert_eq!(traces[0].1.users_heatmaps, 4);
    let path = dir.path().join("trace.json");
    triscope::trace::write_trace_file(&path, &[(Method::Pt, 0, &traces[0].1)]).unwrap();

    let Some(mut h) = harness(
        AppConfig {
            trace: Some(path.clone()),
            ..config(Tab::Cameras)
        },
        SIZE,
    ) else {
        return;
    };
    settle(&mut h);
    let notices = h.state().notices().join("\n");
    assert!(notices.contains("was scored on 4 of your heatmaps"), "{notices}");
    let rendered = Heatmaps::render(&demo.frames[0].views[0], &HeatmapOptions::default());
    assert!(h.state().analysis().unwrap().heatmaps[0] == rendered);

    h.state_mut().open_heatmaps(dir.path().to_path_buf());
    settle(&mut h);
    let analysis = h.state().analysis().unwrap();
    assert_eq!(
        analysis.trace_file.as_deref(),
        Some(path.as_path()),
        "shown again, not re-run"
    );
    assert_eq!(analysis.runs.len(), 1);
    assert_eq!(analysis.trace(Method::Pt).unwrap(), &traces[0].1);
    assert!(analysis.heatmaps[0] == loaded[0][0], "the maps it was scored on");
}

/// A trace scored on COCO-ordered heatmaps at another σ than the app's shows the maps it was
/// scored on (the four channels rendered from the keypoints at the trace's σ), and the app keeps
/// them for the runs after it.
#[test]
fn a_trace_on_coco_ordered_heatmaps_shows_them_at_its_own_sigma() {
    use std::sync::Arc;
    use triscope::eval::{evaluate_traced, EvalOptions, Window};
    use triscope::scene::io::heatmaps::{load_heatmaps_as, HeatmapJoints};
    let (demo, dir) = coco_heatmaps_of_the_demo("coco-trace", 1);
    let wide = HeatmapOptions {
        sigma_cells: 2.5,
        ..Default::default()
    };
    let at_wide = load_heatmaps_as(dir.path(), &demo, Some(HeatmapJoints::Coco17), &wide)
        .unwrap()
        .maps;
    // What `triscope eval --frames 0:1 --methods pt --heatmaps DIR --heatmap-joints coco17
    // --heatmap-sigma 2.5 --trace FILE` writes.
    let mut options = EvalOptions::new(vec![Method::Pt], Window::All, 0);
    options.trace_window = Some(0);
    options.pt.likelihood.heatmap = wide;
    options.heatmaps = Some(Arc::new(at_wide[0..1].to_vec()));
    let (_, traces) = evaluate_traced(&demo.window(0..1), &options, &|| {});
    let path = dir.path().join("trace.json");
    triscope::trace::write_trace_file(&path, &[(Method::Pt, 0, &traces[0].1)]).unwrap();

    // The app has read the maps for its own σ, then the trace is opened (*File → Open trace…*).
    let Some(mut h) = coco_heatmaps_harness(dir.path()) else {
        return;
    };
    h.state_mut().open_trace(path.clone());
    settle(&mut h);
    let analysis = h.state().analysis().unwrap();
    assert_eq!(analysis.trace_file.as_deref(), Some(path.as_path()));
    assert_eq!(analysis.settings.pt.likelihood.heatmap, wide);
    assert!(analysis.heatmaps == at_wide[0], "the maps the trace was scored on");
    // Run at the trace's σ: the copy it showed, not rendered again.
    let shown = analysis.user_heatmaps.clone().unwrap();
    h.get_by_role_and_label(egui::accesskit::Role::Button, "Run").click();
    settle(&mut h);
    let rerun = h.state().analysis().unwrap();
    assert!(rerun.trace_file.is_none());
    assert!(Arc::ptr_eq(rerun.user_heatmaps.as_ref().unwrap(), &shown));
}

/// A folder that is not a heatmap folder is refused with its name; the app runs on rendered maps.
#[test]
fn a_bad_heatmap_folder_is_named_and_the_app_runs_on() {
    let missing = std::env::temp_dir().join("triscope-no-such-heatmaps");
    let Some(mut h) = harness(
        AppConfig {
            heatmaps: Some(missing.clone()),
            ..config(Tab::Overview)
        },
        SIZE,
    ) else {
        return;
    };
    h.run_steps(2);
    assert!(h.state().heatmaps_dir().is_none());
    assert!(
        h.state()
            .errors()
            .iter()
            .any(|e| e.contains("could not use the heatmaps") && e.contains("triscope-no-such-heatmaps")),
        "{:?}",
        h.state().errors()
    );
    assert!(h.state().analysis().is_some_and(|a| a.run(Method::Pt).is_some()));
}

/// The export's metric scale is set in the side panel: the subject's height, or a known
/// distance between two cameras, which the written file then holds exactly.
#[test]
fn the_export_scale_is_set_in_the_side_panel() {
    let Some(mut h) = harness(config(Tab::Overview), SIZE) else {
        return;
    };
    let dir_scratch = common::scratch("ui-scale");
    let dir = dir_scratch.path();
    let path = dir.join("Calib.toml");
    h.get_by_label("Export scale").click();
    h.run_steps(2);
    h.get_by_label("the subject's height").click();
    h.run_steps(2);
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "height m")
        .set_value_accesskit(1.9);
    h.run_steps(2);
    let note = h.state().export_calibration(&path).unwrap();
    assert!(note.contains("body height 1.900 m ± 0.020 m"), "{note}");
    assert!(std::fs::read_to_string(&path)
        .unwrap()
        .contains("# Scale: body height 1.900 m"));

    h.get_by_label("a camera distance").click();
    h.run_steps(2);
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "distance m")
        .set_value_accesskit(3.0);
    h.run_steps(2);
    let note = h.state().export_calibration(&path).unwrap();
    assert!(
        note.contains("distance 3.000 m between the centres of cameras 1 and 2"),
        "{note}"
    );
    let cameras = triscope::scene::io::calibration::read_calibration(&path).unwrap();
    let centre = |k: usize| cameras[k].camera_from_world.unwrap().inverse() * nalgebra::Point3::origin();
    assert!(((centre(0) - centre(1)).norm() - 3.0).abs() < 1e-9);
}

/// A longer window's export carries its uncertainty, measured with the analysis's own seed and
/// options (as `triscope calibrate` measures it).
#[test]
fn a_windows_calibration_export_carries_its_uncertainty() {
    use triscope::app::model::{analyse, export_calibration, RunSettings, WindowChoice};
    use triscope::calibrate::window_spread;
    let scene = SceneSource::Demo.load().unwrap();
    let mut settings = RunSettings {
        first_frame: 30,
        window: WindowChoice::Frames(10),
        seed: 2,
        ..Default::default()
    };
    settings.pt.iterations = 3;
    let analysis = analyse(&scene, &settings, None, &|| {});
    let path_scratch = common::scratch("ui-calib-window");
    let path = path_scratch.path().join("Calib.toml");
    let note = export_calibration(&scene, &analysis, Method::PtPoints, &Default::default(), &path).expect("export");
    let text = std::fs::read_to_string(&path).unwrap();
    let cameras = triscope::scene::io::calibration::read_calibration(&path).expect("reads back");
    assert_eq!(cameras.len(), 4);
    assert!(text.contains("(pt-points, seed 2) on frames 30–39 (10)"), "{text}");
    // With the PT options that make them again (here three iterations, not the CLI's four).
    assert!(
        text.contains("# PT: init search, 256 samples × 3 iterations, likelihood points,"),
        "{text}"
    );
    assert!(
        text.contains("# Uncertainty (the spread of 2 windows of 5 frames"),
        "{text}"
    );
    // The same figures as the library's, run with the analysis's options, in file and notice.
    let mut options = triscope::eval::EvalOptions::new(Vec::new(), triscope::eval::Window::All, 2);
    options.pt = settings.pt;
    let window = scene.window(30..40);
    let clip = &analysis
        .run(Method::PtPoints)
        .unwrap()
        .estimate
        .as_ref()
        .unwrap()
        .camera_from_cam0;
    let spread = window_spread(&window, &options, Method::PtPoints, 5, clip).unwrap();
    for k in 1..4 {
        let degrees = format!("±{:.2}°", spread.standard_error(spread.rotation_rms_deg[k]));
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("#   cam_0{} ", k + 1)))
            .unwrap_or_else(|| panic!("camera {k} missing in\n{text}"));
        assert!(line.contains(&degrees), "{line} against {degrees}");
        assert!(note.contains(line.trim_start_matches("#   ")), "{note}");
    }
}

#[test]
fn a_trace_file_from_eval_is_shown_without_rerunning_and_a_foreign_one_is_refused() {
    use triscope::eval::{evaluate_traced, EvalOptions, Window};
    let dir_scratch = common::scratch("ui-trace");
    let dir = dir_scratch.path();
    // What `triscope eval --frames 5:7 --window all --methods pt,pt-points --trace FILE` writes.
    let mut scene = SceneSource::Demo.load().unwrap();
    scene.select_frames(5..7);
    let mut options = EvalOptions::new(vec![Method::Pt, Method::PtPoints], Window::All, 3);
    options.trace_window = Some(0);
    // Not the app's default shape (`--heatmap-sigma 2 --cube-points 5`): the shown heatmaps
    // must be the recorded run's.
    options.pt.likelihood.heatmap.sigma_cells = 2.0;
    options.pt.likelihood.cube_points = 5;
    // Nor the app's run options (`--seed 3 --init mixture --samples 128`): the controls must
    // show the recorded ones.
    options.pt.init = triscope::estimate::probtri::Init::Mixture;
    options.pt.samples = 128;
    let (_, traces) = evaluate_traced(&scene, &options, &|| {});
    let path = dir.join("demo.json");
    let entries: Vec<_> = traces.iter().map(|(m, t)| (*m, 0, t)).collect();
    triscope::trace::write_trace_file(&path, &entries).unwrap();

    let Some(mut h) = harness(
        AppConfig {
            trace: Some(path.clone()),
            ..config(Tab::Plots)
        },
        SIZE,
    ) else {
        return;
    };
    settle(&mut h);
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
    let analysis = h.state().analysis().expect("the trace file's analysis");
    assert_eq!(analysis.frames, 5..7);
    assert_eq!(analysis.runs.len(), 2, "only the traced methods, nothing re-run");
    for (method, trace) in &traces {
        let shown = analysis.trace(*method).unwrap();
        assert_eq!(shown, trace, "{} is shown as recorded", method.name());
        let estimate = analysis.run(*method).unwrap().estimate.as_ref().unwrap();
        assert_eq!(estimate.camera_from_cam0, trace.answer);
    }
    assert!(analysis.report.methods.iter().all(|m| m.rot_err_deg.is_finite()));
    let shape = analysis.settings.pt.likelihood;
    assert_eq!((shape.heatmap.sigma_cells, shape.cube_points), (2.0, 5));
    let shown = h.state().settings();
    assert_eq!(
        (shown.seed, shown.pt.init, shown.pt.samples),
        (3, triscope::estimate::probtri::Init::Mixture, 128),
        "the controls show how the traces were made"
    );
    assert_eq!(shown.pt.likelihood, options.pt.likelihood);
    // And the table computed from the file says so too (its heading, its Markdown).
    assert_eq!(analysis.report.seed, Some(3));
    assert_eq!(
        analysis.report.pt.map(|p| (p.init, p.samples)),
        Some((options.pt.init, 128))
    );
    // The controls are the shown run's: Run is not marked as changed.
    h.get_by_role_and_label(egui::accesskit::Role::Button, "Run");
    let recorded_maps: Vec<_> = scene.frames[0]
        .views
        .iter()
        .map(|v| triscope::scene::heatmap::Heatmaps::render(v, &options.pt.likelihood.heatmap))
        .collect();
    assert!(
        analysis.heatmaps == recorded_maps,
        "the heatmaps shown are those the run scored with"
    );
    h.get_by_label("recorded in demo.json");
    h.get_by_label_contains("frames 5–6 (2 frames)");

    // A trace of another scene (5 synthetic cameras) is refused, and the shown one stays.
    let synthetic = triscope::scene::synthetic::generate(&triscope::scene::synthetic::SyntheticOptions {
        cameras: Some(5),
        frames: 1,
        ..Default::default()
    })
    .unwrap();
    let (_, foreign) = evaluate_traced(&synthetic, &options, &|| {});
    let foreign_path = dir.join("foreign.json");
    triscope::trace::write_trace_file(&foreign_path, &[(foreign[0].0, 0, &foreign[0].1)]).unwrap();
    h.state_mut().open_trace(foreign_path);
    settle(&mut h);
    let errors = h.state().errors().join("\n");
    assert!(errors.contains("the trace has 5 cameras"), "{errors}");
    assert_eq!(h.state().analysis().unwrap().frames, 5..7);
}

#[test]
fn the_controls_generate_a_synthetic_scene_and_run_a_window() {
    let Some(mut h) = harness(config(Tab::Table), SIZE) else {
        return;
    };
    h.get_by_label("Synthetic scene").click();
    h.run_steps(2);
    h.get_by_label("Generate").click();
    settle(&mut h);
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
    assert!(h.query_all_by_label_contains("synthetic h36m, seed 0").count() >= 1);
    h.get_by_label_contains("frame 0 (1 of 50)");

    // A 20-frame window: the Run button marks the unapplied change, then runs it.
    h.get_by_label("20").click();
    h.run_steps(2);
    h.get_by_label("Run *").click();
    settle(&mut h);
    h.get_by_label_contains("frames 0–19 (20 frames)");
    let analysis = h.state().analysis().unwrap();
    assert_eq!(analysis.frames, 0..20);
    assert!(analysis.truth.is_some());
    // Applied: the button is plain "Run" again.
    h.get_by_role_and_label(egui::accesskit::Role::Button, "Run");
    assert!(h.query_by_label("Run *").is_none());
}

#[test]
fn the_init_menu_runs_from_the_uniform_prior_and_the_timeline_says_where_it_started() {
    let Some(mut h) = harness(config(Tab::Overview), SIZE) else {
        return;
    };
    settle(&mut h);
    h.get_by_label("|< Initialisation").click();
    h.run_steps(2);
    h.get_by_label_contains("start: best of 2 search / eight-point candidates and ");
    // With how each candidate scored after refinement, as the trace recorded them.
    h.get_by_label_contains("(log L: search ");
    h.get_by_label_contains(", eight-point ");
    h.get_by_label_contains(", mirror ");
    // The menu shows the CLI's names.
    h.get_by_label("Init").click();
    h.run_steps(2);
    h.get_by_label("uniform-ba").click();
    h.run_steps(2);
    h.get_by_label("Run *").click();
    settle(&mut h);
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());
    h.get_by_label("|< Initialisation").click();
    h.run_steps(2);
    h.get_by_label_contains("start: best of 16 uniform-prior candidates and ");
    h.get_by_label_contains(" to the best, refined by bundle adjustment");
}

#[test]
fn the_start_candidates_list_what_the_trace_recorded() {
    let Some(mut h) = harness(config(Tab::Overview), SIZE) else {
        return;
    };
    settle(&mut h);
    let recorded = h
        .state()
        .analysis()
        .unwrap()
        .trace(Method::Pt)
        .unwrap()
        .start_candidates
        .clone();
    let sources: Vec<&str> = recorded.iter().map(|c| c.source.as_str()).collect();
    assert_eq!(&sources[..3], ["search", "eight-point", "mirror"]);
    assert!(h.query_by_label("mirror").is_none(), "collapsed until opened");
    h.get_by_label("Start candidates").click();
    h.run_steps(2);
    h.get_by_label("mirror");
    h.get_by_label("eight-point");
    // The demo has ground truth: the worst camera's error is a column.
    h.get_by_label("worst°");
    for c in &recorded {
        if c.log_likelihood.is_finite() {
            let shown = format!("{:.2}", c.log_likelihood);
            assert!(h.query_all_by_label(&shown).count() >= 1, "{} {shown} shown", c.source);
        }
    }
    assert_eq!(
        h.query_all_by_label("masked").count(),
        recorded.iter().filter(|c| !c.log_likelihood.is_finite()).count()
    );

    // Clicking a source draws its cameras (3 frusta of 9 segments) in the 3D view; again, not.
    let (_, segments) = h.state().drawn();
    h.get_by_label("mirror").click();
    h.run_steps(2);
    h.get_by_label("start candidate shown: mirror");
    assert_eq!(h.state().drawn().1, segments + 27);
    h.get_by_label("mirror").click();
    h.run_steps(2);
    assert!(h.query_by_label("start candidate shown: mirror").is_none());
    assert_eq!(h.state().drawn().1, segments);
}

#[test]
fn a_start_candidate_asked_for_at_launch_is_drawn_and_an_absent_one_is_named() {
    let Some(mut h) = harness(
        AppConfig {
            start_candidate: Some(2),
            ..config(Tab::View3d)
        },
        SIZE,
    ) else {
        return;
    };
    settle(&mut h);
    h.get_by_label("start candidate shown: mirror");
    drop(h);
    let Some(mut h) = harness(
        AppConfig {
            start_candidate: Some(99),
            ..config(Tab::View3d)
        },
        SIZE,
    ) else {
        return;
    };
    settle(&mut h);
    assert!(h.query_by_label_contains("start candidate shown").is_none());
    let notices = h.state().notices().join("\n");
    assert!(
        notices.contains("start candidate 99: the pt trace has 3 (0 to 2)"),
        "{notices}"
    );
}

#[test]
fn the_run_menus_list_every_value_by_its_cli_name() {
    let Some(mut h) = harness(config(Tab::Overview), SIZE) else {
        return;
    };
    settle(&mut h);
    for (menu, values) in [
        (
            "Init",
            &["mixture", "mixture-ba", "uniform", "search", "uniform-ba"][..],
        ),
        ("Likelihood (pt)", &["product", "heatmap-points", "points", "paper"]),
        ("Strategy", &["is", "elite"]),
        ("Proposal", &["independent", "coupled"]),
        ("Output", &["mean", "map"]),
    ] {
        h.get_by_label(menu).click();
        h.run_steps(2);
        for value in values {
            assert!(
                h.query_all_by_label(value).next().is_some(),
                "the {menu} menu lists {value}"
            );
        }
        h.get_by_label(menu).click();
        h.run_steps(2);
    }
    // Each value says on hover what it is, as `--help` does.
    h.get_by_label("Init").click();
    h.run_steps(2);
    h.get_by_role_and_label(egui::accesskit::Role::Button, "uniform-ba")
        .hover();
    // egui waits half a second before a tooltip (a step is 1/60 s).
    h.run_steps(60);
    h.get_by_label_contains("the broad prior's most likely draws");
    h.get_by_label("Init").click();
    h.run_steps(2);
    // And the table's columns what they measure.
    assert!(h.query_by_label_contains("angle between the estimated").is_none());
    h.get_by_label("rot. err °").hover();
    h.run_steps(60);
    h.get_by_label_contains("angle between the estimated and true rotation");
}

#[test]
fn the_likelihood_shape_is_set_in_the_run_panel_and_the_heatmaps_follow_it() {
    let Some(mut h) = harness(config(Tab::Cameras), SIZE) else {
        return;
    };
    settle(&mut h);
    h.get_by_label("Likelihood shape").click();
    h.run_steps(2);
    for control in [
        "heatmap σ (cells)",
        "heatmap size (cells)",
        "cube side (× height)",
        "cube points",
        "ε",
    ] {
        assert!(h.query_all_by_label(control).next().is_some(), "{control} is shown");
    }
    // A wider σ (as its slider would set it): the run is marked, then made with it.
    h.state_mut().settings_mut().pt.likelihood.heatmap.sigma_cells = 2.5;
    h.run_steps(2);
    h.get_by_label("Run *").click();
    settle(&mut h);
    let analysis = h.state().analysis().unwrap();
    assert_eq!(analysis.settings.pt.likelihood.heatmap.sigma_cells, 2.5);
    let scene = SceneSource::Demo.load().unwrap();
    let wide = HeatmapOptions {
        sigma_cells: 2.5,
        ..Default::default()
    };
    let expected: Vec<_> = scene.frames[0]
        .views
        .iter()
        .map(|v| Heatmaps::render(v, &wide))
        .collect();
    assert!(
        analysis.heatmaps == expected,
        "the Cameras view shows the run's heatmaps"
    );
    // Back to the default shape: the shown run differs from the settings again.
    h.get_by_label("Default shape").click();
    h.run_steps(2);
    assert_eq!(
        h.state().settings().pt.likelihood.heatmap.sigma_cells,
        HeatmapOptions::default().sigma_cells
    );
    h.get_by_label("Run *");
}

#[test]
fn a_selected_sample_shows_its_own_volume() {
    let Some(mut h) = harness(config(Tab::Volume), SIZE) else {
        return;
    };
    settle(&mut h);
    let readout = |h: &egui_kittest::Harness<'static, triscope::app::TriscopeApp>| {
        // A label's text is its AccessKit value.
        h.get_by_label_contains("ring: soft-argmax")
            .value()
            .expect("the readout line has a text")
    };
    let average = readout(&h);
    // The least likely finite sample of the last iteration, as a click in the 3D view selects it.
    let trace = h.state().analysis().unwrap().trace(Method::Pt).unwrap();
    // The colour key states the shown cube's largest value (the head's, by default).
    let head = triscope::scene::skeleton::JOINT_NAMES
        .iter()
        .position(|&n| n == "head")
        .unwrap();
    h.get_by_role_and_label(egui::accesskit::Role::ComboBox, "Joint")
        .value()
        .filter(|v| v == "head")
        .expect("the Volume page opens on the head");
    let average_record = trace
        .volumes
        .iter()
        .find(|v| v.frame == 0 && v.sample.is_none())
        .unwrap();
    let head_volume = average_record.joints.iter().find(|v| v.joint == head).unwrap();
    let (low, high) = triscope::app::volume_view::volume_key(head_volume);
    assert!(
        high.ends_with(", the cube's largest value") && !high.starts_with("0.000"),
        "{high}"
    );
    h.get_by_label(&low);
    h.get_by_label(&high);
    let (iteration, last) = (trace.iterations.len() - 1, trace.iterations.last().unwrap());
    let sample = (0..last.samples.len())
        .filter(|&s| last.samples[s].log_likelihood.is_finite())
        .min_by(|&a, &b| {
            last.samples[a]
                .log_likelihood
                .total_cmp(&last.samples[b].log_likelihood)
        })
        .unwrap();
    h.state_mut()
        .select(Some(triscope::app::Selection::Sample { iteration, sample }));
    h.run_steps(2);
    h.get_by_label_contains("its volume: Volume page");
    let menu = egui::accesskit::Role::ComboBox;
    h.get_by_role_and_label(menu, "Volume").click();
    h.run_steps(2);
    h.get_by_label(&format!("selected sample: iteration {iteration}, #{sample}"))
        .click();
    h.run_steps(2);
    let selected = readout(&h);
    assert_ne!(selected, average, "the selected sample's volume is not the average's");
    h.snapshot("volume_selected_sample");
    // Back to the average by the same menu.
    h.get_by_role_and_label(menu, "Volume").click();
    h.run_steps(2);
    h.get_by_label("weighted average").click();
    h.run_steps(2);
    assert_eq!(readout(&h), average);
}

/// Three frames of the demo with a calibration of intrinsics only (no ground truth).
fn demo_without_ground_truth() -> tempfile::TempDir {
    let demo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/pose2sim-balancing");
    let dir_scratch = common::scratch("ui-nogt");
    let dir = dir_scratch.path();
    std::fs::create_dir_all(dir.join("calibration")).unwrap();
    let text: String = std::fs::read_to_string(demo.join("calibration/Calib.toml"))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with("rotation") && !l.starts_with("translation"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(dir.join("calibration/Calib.toml"), text).unwrap();
    for k in 1..=4 {
        let folder = dir.join(format!("pose/cam{k:02}_json"));
        std::fs::create_dir_all(&folder).unwrap();
        for f in 0..3 {
            let name = format!("cam{k:02}.{f:04}.json");
            std::fs::copy(demo.join(format!("pose/cam{k:02}_json/{name}")), folder.join(name)).unwrap();
        }
    }
    // One stray file, so the scene has one note.
    let stray = "pose/cam04_json/del_000000_0.json";
    std::fs::copy(demo.join(stray), dir.join(stray)).unwrap();
    dir_scratch
}

#[test]
fn a_body_25_dataset_is_read_as_such_and_the_notes_say_so() {
    let dir_scratch = common::demo_in_body25("ui");
    let dir = dir_scratch.path();
    let Some(mut h) = dataset_harness(dir, Tab::Overview) else {
        return;
    };
    let scene = h.state().scene().expect("the dataset loads");
    assert_eq!(scene.keypoints, Some(triscope::scene::skeleton::SourceLayout::Body25));
    let said: Vec<&String> = h
        .state()
        .notices()
        .iter()
        .filter(|n| n.contains("25 keypoints read as OpenPose BODY_25 ("))
        .collect();
    assert_eq!(said.len(), 1, "{:?}", h.state().notices());
    h.get_by_label_contains("notes").click();
    h.run_steps(2);
    h.get_by_label_contains("25 keypoints read as OpenPose BODY_25 (");

    // The Scene panel's Keypoints menu says what auto decided, offers the 25-keypoint layouts
    // only, and reloads the dataset as chosen.
    let menu = egui::accesskit::Role::ComboBox;
    let combo = h.get_by_role_and_label(menu, "Keypoints");
    assert_eq!(combo.value().as_deref(), Some("auto: BODY_25"));
    combo.click();
    h.run_steps(2);
    assert!(h.query_by_label("COCO-17").is_none() && h.query_by_label("BODY_25").is_some());
    h.get_by_label("BODY_25B").click();
    settle(&mut h);
    let scene = h.state().scene().expect("the dataset reloads");
    assert_eq!(scene.keypoints, Some(triscope::scene::skeleton::SourceLayout::Body25b));
    assert!(
        h.state().notices().iter().any(
            |n| n.contains("keypoints read as OpenPose BODY_25B, as asked, though they look like OpenPose BODY_25")
        ),
        "{:?}",
        h.state().notices()
    );
    assert_eq!(
        h.get_by_role_and_label(menu, "Keypoints").value().as_deref(),
        Some("BODY_25B")
    );
}

#[test]
fn a_dataset_of_mixed_layouts_shows_them_all_in_the_keypoints_menu() {
    use triscope::scene::skeleton::SourceLayout;
    let dir_scratch = common::demo_with_coco_camera("ui", 2);
    let dir = dir_scratch.path();
    let Some(mut h) = dataset_harness(dir, Tab::Overview) else {
        return;
    };
    let scene = h.state().scene().expect("the dataset loads");
    assert_eq!(
        scene.mixed_keypoints(),
        Some(
            &[
                SourceLayout::Body25b,
                SourceLayout::Coco17,
                SourceLayout::Body25b,
                SourceLayout::Body25b
            ][..]
        )
    );
    let menu = egui::accesskit::Role::ComboBox;
    let combo = h.get_by_role_and_label(menu, "Keypoints");
    assert_eq!(combo.value().as_deref(), Some("auto: mixed"));
    // Every layout of the two keypoint counts; a 25-keypoint one reads those folders only.
    combo.click();
    h.run_steps(2);
    for layout in ["BODY_25", "BODY_25B", "COCO-17"] {
        assert!(h.query_by_label(layout).is_some(), "{layout} not offered");
    }
    h.get_by_label("BODY_25").click();
    settle(&mut h);
    let scene = h.state().scene().expect("the dataset reloads");
    assert_eq!(
        scene.camera_keypoints,
        [
            SourceLayout::Body25,
            SourceLayout::Coco17,
            SourceLayout::Body25,
            SourceLayout::Body25
        ]
    );
    assert_eq!(
        h.get_by_role_and_label(menu, "Keypoints").value().as_deref(),
        Some("BODY_25")
    );
}

#[test]
fn without_ground_truth_the_overview_table_gives_the_figures_that_need_none() {
    let dataset = demo_without_ground_truth();
    let Some(mut h) = dataset_harness(dataset.path(), Tab::Overview) else {
        return;
    };
    let report = &h.state().analysis().unwrap().report;
    assert!(!report.ground_truth_cameras);
    for title in ["rot. err °", "worst cam° md", "MPJPE mm"] {
        assert_eq!(h.query_all_by_label(title).count(), 0, "{title} without ground truth");
    }
    for title in ["E_2D px", "epipolar px", "failed"] {
        assert_eq!(h.query_all_by_label(title).count(), 1, "no {title}");
    }
    // The figures shown are the report's.
    let pt = report.methods.iter().find(|m| m.name == "pt-points").unwrap();
    assert!(
        pt.epipolar_px_median.is_finite() && pt.epipolar_px_median < 20.0,
        "{}",
        pt.epipolar_px_median
    );
    let shown = format!("{:.1}", pt.epipolar_px_median);
    assert!(
        h.query_all_by_label(&shown).count() + h.query_all_by_label(&format!("{shown} *")).count() >= 1,
        "{shown} not shown"
    );
    // The Table page leaves out every error against ground truth, and says so.
    h.get_by_label("Table").click();
    h.run_steps(2);
    for title in ["E_R", "rot. err °", "worst cam° md", "E_t mm", "MPJPE mm", "PA mm"] {
        assert_eq!(h.query_all_by_label(title).count(), 0, "{title} on the Table page");
    }
    for title in ["E_2D px", "epipolar px", "time s", "failed"] {
        assert!(h.query_all_by_label(title).count() >= 1, "no {title} on the Table page");
    }
    h.get_by_label_contains("no ground-truth cameras: the errors against them are left out");
    // A camera clicked in the 3D view gives its fit, as the window's table has it.
    h.state_mut().select(Some(triscope::app::Selection::Camera {
        method: Some(Method::PtPoints),
        camera: 2,
    }));
    h.run_steps(2);
    let c = &h
        .state()
        .analysis()
        .unwrap()
        .report
        .methods
        .iter()
        .find(|m| m.name == "pt-points")
        .unwrap()
        .per_camera[2];
    h.get_by_label_contains(&format!(
        "fit to the detections (medians): E_2D {:.1} px, epipolar {:.1} px",
        c.e_2d_px_median, c.epipolar_px_median
    ));
    assert!(h.query_by_label_contains("error: rotation").is_none());
}

#[test]
fn without_ground_truth_the_plots_show_the_samples_spread() {
    let dataset = demo_without_ground_truth();
    let Some(h) = dataset_harness(dataset.path(), Tab::Plots) else {
        return;
    };
    assert!(h.state().analysis().unwrap().truth.is_none());
    assert_eq!(h.state().notices().len(), 1, "{:?}", h.state().notices());
    h.get_by_label("1 note");
    h.get_by_label_contains("no ground truth: spread of the samples about the posterior mean");
    h.get_by_label_contains("camera centres' spread about the posterior mean");
    // The series the plots draw: one per camera, one point per iteration, and the cloud that
    // starts with the broad prior's draws contracts.
    let trace = h.state().analysis().unwrap().trace(Method::Pt).unwrap();
    let c = triscope::app::plots::convergence(trace);
    assert!(c.rotation_error.is_empty());
    assert_eq!(c.rotation_spread.len(), 3);
    for (k, series) in c.rotation_spread.iter().enumerate() {
        assert_eq!(series.len(), trace.iterations.len());
        let (first, last) = (series[0][1], series.last().unwrap()[1]);
        assert!(last.is_finite() && last < first, "camera {k}: {first}° then {last}°");
    }
}

/// Every character the app may show has a glyph in its font (egui's default: a missing one
/// would be drawn as a box): the string literals of the library (the app's texts, the errors
/// and notices it shows; not the CLI's `main.rs` and `bench.rs`) and the menus' help.
#[test]
fn every_character_the_app_shows_has_a_glyph() {
    use triscope::app::value_help;
    let mut texts: Vec<(String, String)> = Vec::new();
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut dirs = vec![src];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            if path.is_dir() {
                dirs.push(path);
            } else if name.ends_with(".rs") && name != "main.rs" && name != "bench.rs" {
                for line in std::fs::read_to_string(&path).unwrap().lines() {
                    // String literals only: comments and docs are not shown.
                    if line.trim_start().starts_with("//") {
                        continue;
                    }
                    for (i, literal) in line.split('"').enumerate() {
                        if i % 2 == 1 {
                            texts.push((name.clone(), literal.to_string()));
                        }
                    }
                }
            }
        }
    }
    fn helps<T: clap::ValueEnum>() -> Vec<(String, String)> {
        T::value_variants()
            .iter()
            .filter_map(|v| value_help(v))
            .map(|h| ("a menu's help".to_string(), h))
            .collect()
    }
    use triscope::estimate::probtri::likelihood::LikelihoodKind;
    use triscope::estimate::probtri::sampler::{Init, Output, ProposalKind, Strategy};
    texts.extend(helps::<Init>());
    texts.extend(helps::<LikelihoodKind>());
    texts.extend(helps::<Strategy>());
    texts.extend(helps::<ProposalKind>());
    texts.extend(helps::<Output>());
    texts.extend(helps::<triscope::scene::synthetic::Preset>());
    let ctx = egui::Context::default();
    // One pass installs the fonts; nothing is drawn, so its textures are dropped.
    ctx.run_pass(egui::RawInput::default(), |_| {}).textures_delta.clear();
    let font = egui::FontId::proportional(14.0);
    let mut missing: Vec<String> = Vec::new();
    for (file, text) in &texts {
        for c in text.chars().filter(|c| !c.is_ascii()) {
            if !ctx.fonts_mut(|f| f.has_glyph(&font, c)) {
                missing.push(format!("{c:?} in {file}: {text:?}"));
            }
        }
    }
    assert!(!texts.is_empty());
    assert!(missing.is_empty(), "no glyph for:\n{}", missing.join("\n"));
}

#[test]
fn the_overview_shows_the_window_and_the_clip_side_by_side_without_scrolling() {
    let synthetic = SceneSource::Synthetic(triscope::scene::synthetic::SyntheticOptions {
        frames: 3,
        ..Default::default()
    });
    let clip = AppConfig {
        source: synthetic,
        evaluate_clip: true,
        ..config(Tab::Overview)
    };
    let Some(mut h) = harness(clip, SIZE) else {
        return;
    };
    settle(&mut h);
    let (window, whole) = (
        h.get_by_label("This window").rect(),
        h.get_by_label("Whole clip, per frame").rect(),
    );
    assert!(
        (window.top() - whole.top()).abs() < 1.0 && whole.left() > window.right(),
        "{window:?} {whole:?}"
    );
    // Both tables' last lines lie inside the window: nothing to scroll to.
    let screen = egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(SIZE[0] as f32, SIZE[1] as f32));
    for footnote in [
        "1 frame · * best without ground truth",
        "3 frames, one estimate each · * best without ground truth",
    ] {
        let line = h.get_by_label_contains(footnote).rect();
        assert!(screen.contains_rect(line), "{footnote}: {line:?}");
    }
    // A few columns each; the Table page has them all.
    assert_eq!(h.query_all_by_label("worst cam° md").count(), 2);
    assert!(h.query_by_label("E_2D px").is_none());
    h.get_by_label("Table").click();
    h.run_steps(2);
    assert_eq!(h.query_all_by_label("E_2D px").count(), 2);
}

/// Each camera view is scaled to its own heatmap's peak, and its title says which, for the
/// maximum over joints and for one joint's map.
#[test]
fn the_camera_views_name_the_peak_their_heatmaps_are_scaled_to() {
    use triscope::app::cameras_view::view_title;
    let Some(mut h) = harness(config(Tab::Cameras), SIZE) else {
        return;
    };
    settle(&mut h);
    h.get_by_label("its view's peak");
    let scene = SceneSource::Demo.load().unwrap();
    let analysis = h.state().analysis().unwrap().clone();
    let peak = |k: usize, joint: Option<usize>| -> f32 {
        let maps = analysis.heatmaps[k].as_ref().unwrap();
        let values = match joint {
            Some(j) => maps.joint(j),
            None => &maps.values[..],
        };
        values.iter().copied().fold(0f32, f32::max)
    };
    let titles = |joint: Option<usize>| -> Vec<String> {
        (0..scene.cameras.len())
            .map(|k| view_title(&scene, k, &scene.frames[0].views[k], Some(peak(k, joint))))
            .collect()
    };
    for title in titles(None) {
        assert!(
            title.contains(" · peak 0.9") || title.contains(" · peak 1.00"),
            "{title}"
        );
        h.get_by_label(&title);
    }
    let combo = h.get_by_role_and_label(egui::accesskit::Role::ComboBox, "Heatmap");
    assert_eq!(combo.value().as_deref(), Some("all joints (max)"));
    combo.click();
    h.run_steps(2);
    h.get_by_label("r_knee").click();
    h.run_steps(3);
    let knee = triscope::scene::skeleton::JOINT_NAMES
        .iter()
        .position(|n| *n == "r_knee");
    // A single joint's map peaks lower than the maximum over joints in some view.
    assert_ne!(titles(knee), titles(None));
    for title in titles(knee) {
        h.get_by_label(&title);
    }
}

/// The primary button pressed or released at `pos`.
fn primary(pos: egui::Pos2, pressed: bool) -> egui::Event {
    egui::Event::PointerButton {
        pos,
        button: egui::PointerButton::Primary,
        pressed,
        modifiers: egui::Modifiers::default(),
    }
}

/// `clicks` clicks at `pos`, all in the next frame (kittest runs a frame, 0.25 s, per queued
/// event: too slow for egui's 0.3 s double-click).
fn clicks_in_one_frame(
    h: &mut egui_kittest::Harness<'static, triscope::app::TriscopeApp>,
    pos: egui::Pos2,
    clicks: usize,
) {
    let events = &mut h.input_mut().events;
    events.push(egui::Event::PointerMoved(pos));
    for _ in 0..clicks {
        events.extend([primary(pos, true), primary(pos, false)]);
    }
}

/// A double-click on the label containing `text`.
fn double_click_label(h: &mut egui_kittest::Harness<'static, triscope::app::TriscopeApp>, text: &str) {
    let pos = h.get_by_label_contains(text).rect().center();
    clicks_in_one_frame(h, pos, 2);
    h.run_steps(3);
}

/// The Cameras page shows one camera alone, chosen in its menu or by double-clicking its view,
/// and every camera again by a double-click on the one shown.
#[test]
fn a_camera_view_is_shown_alone_and_all_come_back() {
    let Some(mut h) = harness(config(Tab::Cameras), SIZE) else {
        return;
    };
    settle(&mut h);
    let names = ["cam_01", "cam_02", "cam_03", "cam_04"];
    let shown = |h: &egui_kittest::Harness<'static, triscope::app::TriscopeApp>| -> Vec<&str> {
        names
            .iter()
            .copied()
            .filter(|n| h.query_by_label_contains(&format!("{n} · ")).is_some())
            .collect()
    };
    assert_eq!(shown(&h), names);
    assert!(h.query_by_label_contains(" in this window").is_none());
    let first_place = h.get_by_label_contains("cam_01 · ").rect().min;
    assert!(h.get_by_label_contains("cam_03 · ").rect().min.y > first_place.y + 100.0);
    let combo = h.get_by_role_and_label(egui::accesskit::Role::ComboBox, "Camera");
    assert_eq!(combo.value().as_deref(), Some("all cameras"));
    combo.click();
    h.run_steps(2);
    h.get_by_label("cam_03").click();
    h.run_steps(3);
    assert_eq!(shown(&h), ["cam_03"]);
    // Alone, the view takes the grid's first place (its title where cam_01's was).
    let alone = h.get_by_label_contains("cam_03 · ").rect();
    assert_eq!(alone.min, first_place, "{alone:?}");
    h.snapshot("cameras_alone");
    // Beside it, its numbers in the window's table.
    h.get_by_label("cam_03 in this window");
    let report = h.state().analysis().unwrap().report.clone();
    for m in &report.methods {
        let c = &m.per_camera[2];
        for value in [format!("{:.2}", c.rot_err_deg), format!("{:.1}", c.e_2d_px_median)] {
            assert!(h.query_all_by_label(&value).next().is_some(), "{}: {value}", m.name);
        }
    }
    double_click_label(&mut h, "cam_03 · ");
    assert_eq!(shown(&h), names);
    double_click_label(&mut h, "cam_02 · ");
    assert_eq!(shown(&h), ["cam_02"]);
    assert_eq!(
        h.get_by_role_and_label(egui::accesskit::Role::ComboBox, "Camera")
            .value()
            .as_deref(),
        Some("cam_02")
    );
    // By key: 4 shows cam_04 alone, 9 (no such camera) changes nothing, 0 shows them all.
    for (key, expected) in [
        (Key::Num4, vec!["cam_04"]),
        (Key::Num9, vec!["cam_04"]),
        (Key::Num0, names.to_vec()),
    ] {
        h.key_press(key);
        h.run_steps(2);
        assert_eq!(shown(&h), expected, "{key:?}");
    }
}

/// Scrolls by `points` (up: zoom in) with the pointer at `pos`, and lets the zoom settle.
fn scroll_at(h: &mut egui_kittest::Harness<'static, triscope::app::TriscopeApp>, pos: egui::Pos2, points: f32) {
    let events = &mut h.input_mut().events;
    events.push(egui::Event::PointerMoved(pos));
    events.push(egui::Event::MouseWheel {
        unit: egui::MouseWheelUnit::Point,
        delta: egui::vec2(0.0, points),
        phase: egui::TouchPhase::Move,
        source: egui::MouseWheelSource::Unknown,
        modifiers: egui::Modifiers::default(),
    });
    h.run_steps(12);
}

/// A camera view zooms by scrolling over it, pans by dragging, and says its zoom in its title;
/// showing a view alone starts unzoomed.
#[test]
fn a_camera_view_zooms_and_pans_and_says_so() {
    let Some(mut h) = harness(config(Tab::Cameras), SIZE) else {
        return;
    };
    settle(&mut h);
    let title = h.get_by_label_contains("cam_02 · ").rect();
    // Inside the view, below its title.
    let inside = title.center() + egui::vec2(0.0, 120.0);
    scroll_at(&mut h, inside, 200.0);
    let zoom = h.state().camera_zoom(1);
    assert!((zoom.scale - 1f32.exp()).abs() < 0.01, "{zoom:?}");
    assert_eq!(
        h.state().camera_zoom(0).scale,
        1.0,
        "only the view under the pointer zooms"
    );
    h.get_by_label_contains("cam_02 · all 17 joints used · peak 0.992 · zoom ×2.7");
    assert!(h
        .query_by_label_contains("cam_01 · all 17 joints used · peak 0.999 · zoom")
        .is_none());

    // A drag, one event a frame as a hand makes it.
    let end = inside + egui::vec2(60.0, 20.0);
    h.event(primary(inside, true));
    for step in 1..=6 {
        h.event(egui::Event::PointerMoved(
            inside + egui::vec2(10.0, 20.0 / 6.0) * step as f32,
        ));
    }
    h.event(primary(end, false));
    h.run_steps(3);
    let panned = h.state().camera_zoom(1);
    assert_eq!(panned.scale, zoom.scale);
    assert!(
        (panned.pan - zoom.pan - egui::vec2(60.0, 20.0)).length() < 1.0,
        "{zoom:?} → {panned:?}"
    );

    double_click_label(&mut h, "cam_02 · ");
    assert_eq!(
        h.state().camera_zoom(1),
        triscope::app::cameras_view::ViewZoom::default()
    );
    h.get_by_label("cam_02 · all 17 joints used · peak 0.992");
    assert!(
        h.query_by_label("1:1").is_none(),
        "an unzoomed view has no reset button"
    );

    // Zoomed again, alone now: its 1:1 button unzooms it and leaves it alone.
    let inside = h.get_by_label_contains("cam_02 · ").rect().center() + egui::vec2(0.0, 120.0);
    scroll_at(&mut h, inside, 400.0);
    assert!(h.state().camera_zoom(1).scale > 5.0, "{:?}", h.state().camera_zoom(1));
    h.get_by_label("1:1").click();
    h.run_steps(3);
    assert_eq!(
        h.state().camera_zoom(1),
        triscope::app::cameras_view::ViewZoom::default()
    );
    h.get_by_label("cam_02 · all 17 joints used · peak 0.992");
    assert!(
        h.query_by_label_contains("cam_01 · ").is_none(),
        "the button does not bring the other views back"
    );
}

/// The Table page copies a table as Markdown: every method and column, the values as shown,
/// the best of each column in bold; the overview offers no copy.
#[test]
fn the_table_page_copies_a_table_as_markdown() {
    let Some(mut h) = harness(config(Tab::Table), SIZE) else {
        return;
    };
    settle(&mut h);
    assert_eq!(h.query_all_by_label("Copy as Markdown").count(), 1, "no clip table yet");
    h.get_by_label("Copy as Markdown").click();
    // One frame per queued event: the click's frame is the last one (its output is read).
    h.step();
    let copied: Vec<String> = h
        .output()
        .platform_output
        .commands
        .iter()
        .filter_map(|c| match c {
            egui::OutputCommand::CopyText(t) => Some(t.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(copied.len(), 1, "{copied:?}");
    let text = &copied[0];
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("| method | E_R | rot. err ° |"), "{text}");
    assert_eq!(lines[0].matches('|').count(), lines[1].matches('|').count());
    let report = &h.state().analysis().unwrap().report;
    for (m, line) in report.methods.iter().zip(&lines[2..]) {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        assert_eq!(cells[1], m.name, "{line}");
        assert_eq!(cells[3].trim_matches('*'), format!("{:.2}", m.rot_err_deg), "{line}");
        assert_eq!(
            cells[7].trim_matches('*'),
            format!("{:.1}", m.epipolar_px_median),
            "{line}"
        );
        // Measured times stay hidden as on screen.
        assert_eq!(cells[10], "—", "{line}");
    }
    assert_eq!(lines.len(), 2 + report.methods.len() + 2, "{text}");
    // As the screen stars it: the rotation error is bold on the rows that read as the least
    // among the methods that use no ground truth, and on no other.
    let estimators: Vec<(usize, String)> = report
        .methods
        .iter()
        .enumerate()
        .filter(|(_, m)| {
            !triscope::estimate::Method::ALL
                .into_iter()
                .any(|method| method.name() == m.name && method.needs_ground_truth())
        })
        .map(|(i, m)| (i, format!("{:.2}", m.rot_err_deg)))
        .collect();
    let least = estimators
        .iter()
        .map(|(i, _)| report.methods[*i].rot_err_deg)
        .min_by(f64::total_cmp)
        .expect("the demo's table has estimators");
    let best: Vec<usize> = estimators
        .iter()
        .filter(|(_, text)| *text == format!("{least:.2}"))
        .map(|(i, _)| *i)
        .collect();
    for (i, line) in lines[2..2 + report.methods.len()].iter().enumerate() {
        assert_eq!(
            line.split('|').nth(3).unwrap().contains("**"),
            best.contains(&i),
            "{text}"
        );
    }
    assert!(
        lines
            .last()
            .unwrap()
            .starts_with("pose2sim-balancing · 1 frame · **bold**"),
        "{text}"
    );

    let Some(overview) = harness(config(Tab::Overview), SIZE) else {
        return;
    };
    assert!(overview.query_by_label("Copy as Markdown").is_none());
}

/// The first answer of `at` over cam_01's view of the Cameras grid, tried on a 14-point grid
/// below its title (finer than a detection's 10-point reach), row by row.
fn scan_cam_01<T>(
    h: &mut egui_kittest::Harness<'static, triscope::app::TriscopeApp>,
    mut at: impl FnMut(&mut egui_kittest::Harness<'static, triscope::app::TriscopeApp>, egui::Pos2) -> Option<T>,
) -> Option<T> {
    let title = h.get_by_label_contains("cam_01 · ").rect();
    let across = h.get_by_label_contains("cam_02 · ").rect().min.x - title.min.x;
    let down = h.get_by_label_contains("cam_03 · ").rect().min.y - title.min.y;
    for row in 1..(down / 14.0) as usize {
        for col in 0..(across / 14.0) as usize {
            let point = title.min + egui::vec2(col as f32 * 14.0, row as f32 * 14.0 + 4.0);
            if let Some(found) = at(h, point) {
                return Some(found);
            }
        }
    }
    None
}

/// Hovering a detection names it, its confidence and each method's residual: found by moving
/// the pointer over the view on a grid finer than the 10-point reach, not by a known position.
#[test]
fn hovering_a_detection_shows_its_numbers() {
    let Some(mut h) = harness(config(Tab::Cameras), SIZE) else {
        return;
    };
    settle(&mut h);
    let found = scan_cam_01(&mut h, |h, at| {
        h.input_mut().events.push(egui::Event::PointerMoved(at));
        h.run_steps(2);
        let tip = h.query_by_label_contains(" in cam_01\npixel (")?;
        egui_kittest::kittest::NodeT::accesskit_node(&tip).label()
    });
    let tip = found.expect("some detection of cam_01 shows a tooltip when hovered");
    assert!(tip.contains("confidence") && tip.contains("pt: residual"), "{tip}");
}

/// With a point of cam_01 picked, hovering where a method puts cam_01 in cam_03's view (its
/// epipole, a diamond) names it: found by moving the pointer over that view on a grid finer than
/// the 8-point reach (11 points: every spot is within 7.8 of a grid point), not by a known
/// position.
#[test]
fn hovering_an_epipole_names_the_camera_seen_there() {
    let Some(mut h) = harness(
        AppConfig {
            point: Some("cam_01:250,800".into()),
            ..config(Tab::Cameras)
        },
        SIZE,
    ) else {
        return;
    };
    settle(&mut h);
    let title = h.get_by_label_contains("cam_03 · ").rect();
    let across = h.get_by_label_contains("cam_04 · ").rect().min.x - title.min.x;
    let bottom = h.get_by_label_contains("cam_04 · ").rect().min.y + across;
    let mut found = None;
    'scan: for row in 1..((bottom - title.min.y) / 11.0) as usize {
        for col in 0..(across / 11.0) as usize {
            let at = title.min + egui::vec2(col as f32 * 11.0, row as f32 * 11.0);
            h.input_mut().events.push(egui::Event::PointerMoved(at));
            h.run_steps(2);
            if let Some(tip) = h.query_by_label_contains("cam_01 seen from cam_03, where ") {
                found = egui_kittest::kittest::NodeT::accesskit_node(&tip).label();
                break 'scan;
            }
        }
    }
    let tip = found.expect("some method's epipole of cam_01 lies in cam_03's view and names itself when hovered");
    assert!(tip.contains(" it (the epipole: its epipolar lines meet here)"), "{tip}");
    // The methods it names put cam_01 there.
    let (scene, analysis) = (h.state().scene().unwrap(), h.state().analysis().unwrap());
    let inside: Vec<&str> = cameras_view::epipoles(
        scene,
        analysis,
        &analysis.runs.iter().map(|r| r.method).collect::<Vec<_>>(),
        0,
        2,
    )
    .into_iter()
    .filter(|(_, e)| e.is_some_and(|e| scene.cameras[2].contains_pixel(e)))
    .map(|(m, _)| m.name())
    .collect();
    assert!(inside.iter().any(|m| tip.contains(m)), "{tip} names none of {inside:?}");
}

/// A detection clicked in one view is ringed, each shown method's epipolar line of it is drawn
/// in the other views, and the side panel gives the distances from the same joint's detections
/// there to those lines: the curves drawn and the numbers shown agree. Found by clicking over
/// cam_01's view on a grid, not at a known position.
#[test]
fn a_clicked_detection_shows_its_epipolar_lines_and_distances() {
    let Some(mut h) = harness(config(Tab::Cameras), SIZE) else {
        return;
    };
    settle(&mut h);
    let selected = scan_cam_01(&mut h, |h, at| {
        clicks_in_one_frame(h, at, 1);
        h.run_steps(2);
        // A click away from every detection picks a point (another test's).
        h.state()
            .selection()
            .filter(|s| matches!(s, triscope::app::Selection::Detection { .. }))
    });
    let Some(triscope::app::Selection::Detection { camera: 0, joint }) = selected else {
        panic!("no click on cam_01's view selected one of its detections: {selected:?}");
    };
    h.run_steps(2);
    let (scene, analysis) = (h.state().scene().unwrap(), h.state().analysis().unwrap());
    let numbers = cameras_view::detection_numbers(scene, analysis, 0, joint);
    assert_eq!(numbers.others, ["cam_02", "cam_03", "cam_04"]);
    // Every method answered frame 0, and its distances are in the side panel's table.
    assert_eq!(numbers.rows.len(), analysis.runs.len());
    let calibrated = numbers
        .rows
        .iter()
        .find(|r| r.method == Method::Calibrated)
        .expect("the demo has ground truth");
    for (b, name) in [(1, "cam_02"), (2, "cam_03"), (3, "cam_04")] {
        h.get_by_label(name);
        let shown = calibrated.epipolar_px[b - 1].expect("every demo camera sees the ray");
        assert!(
            h.query_all_by_label(&format!("{shown:.1}")).next().is_some(),
            "{name}: {shown:.1}"
        );
        // The drawn line of the ground-truth cameras passes the joint's detection in cam b at
        // the distance the table gives (the lenses barely bend it).
        let curves = cameras_view::epipolar_curves(
            scene,
            analysis,
            &[Method::Calibrated],
            cameras_view::EpipolarFrom::Detection { camera: 0, joint },
            b,
        );
        let [(Method::Calibrated, curve)] = curves.as_slice() else {
            panic!("{name}: {curves:?}");
        };
        let detection = scene.frames[0].views[b][joint].as_ref().unwrap().pixel;
        let off = curve
            .windows(2)
            .map(|w| {
                let (a, d) = (w[0], w[1] - w[0]);
                let t = ((detection - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
                (detection - (a + d * t)).norm()
            })
            .fold(f64::INFINITY, f64::min);
        assert!((off - shown).abs() < 0.05, "{name}: curve {off} px, table {shown} px");
    }
    h.snapshot("cameras_epipolar");
}

/// A click on cam_01's view away from every detection picks that pixel: the side panel names
/// it, the other views get its epipolar lines (those of a detection's own pixel are the
/// detection's), the 3D view its ray under the ground truth and each method, and a
/// double-click, which shows the view alone, does not leave it picked.
#[test]
fn a_clicked_point_away_from_the_detections_shows_its_epipolar_lines_and_ray() {
    use cameras_view::EpipolarFrom;
    let Some(mut h) = harness(config(Tab::Cameras), SIZE) else {
        return;
    };
    settle(&mut h);
    let mut clicked_at = None;
    let selected = scan_cam_01(&mut h, |h, at| {
        clicks_in_one_frame(h, at, 1);
        h.run_steps(2);
        clicked_at = Some(at);
        h.state()
            .selection()
            .filter(|s| matches!(s, triscope::app::Selection::ImagePoint { .. }))
    });
    let Some(triscope::app::Selection::ImagePoint { camera: 0, pixel }) = selected else {
        panic!("no click on cam_01's view picked a point of it: {selected:?}");
    };
    h.get_by_label_contains(&format!("a point of cam_01 at pixel ({:.1}, {:.1})", pixel.x, pixel.y));
    let (scene, analysis) = (h.state().scene().unwrap(), h.state().analysis().unwrap());
    let [width, height] = scene.cameras[0].image_size;
    assert!(
        pixel.x >= 0.0 && pixel.x <= width && pixel.y >= 0.0 && pixel.y <= height,
        "{pixel:?}"
    );
    let lines_of = |source, b| cameras_view::epipolar_curves(scene, analysis, &[Method::Calibrated], source, b);
    let point = EpipolarFrom::Point { camera: 0, pixel };
    assert!(
        (1..4).any(|b| !lines_of(point, b).is_empty()),
        "no other view sees the ray of {pixel:?}"
    );
    // Each method's lines in another view start at its epipole, cam_01's centre seen there,
    // which the side panel tables; some view sees cam_01 in the picture.
    let mut seen = 0;
    for b in 1..4 {
        let all = analysis.runs.iter().map(|r| r.method).collect::<Vec<_>>();
        for (method, epipole) in cameras_view::epipoles(scene, analysis, &all, 0, b) {
            let Some(e) = epipole.filter(|e| scene.cameras[b].contains_pixel(*e)) else {
                continue;
            };
            seen += 1;
            let curves = cameras_view::epipolar_curves(scene, analysis, &[method], point, b);
            let start = curves
                .first()
                .and_then(|(_, c)| c.first())
                .expect("a line from a seen epipole");
            assert!(
                (start - e).norm() < 1e-6,
                "{method:?} in camera {b}: {start:?} against {e:?}"
            );
            assert!(
                h.query_all_by_label(&format!("{:.0}, {:.0}", e.x, e.y))
                    .next()
                    .is_some(),
                "{method:?}'s epipole in camera {b} is not in the side panel"
            );
        }
    }
    assert!(seen > 0, "no view sees cam_01's centre under any method");
    // A point at a detection's pixel has that detection's lines.
    let (joint, detection) = scene.frames[0].views[0]
        .iter()
        .enumerate()
        .find_map(|(j, o)| Some((j, o.as_ref()?.pixel)))
        .expect("cam_01 detects the person in frame 0");
    for b in 1..4 {
        assert_eq!(
            lines_of(
                EpipolarFrom::Point {
                    camera: 0,
                    pixel: detection
                },
                b
            ),
            lines_of(EpipolarFrom::Detection { camera: 0, joint }, b)
        );
    }
    // In the 3D view, one ray from cam_01 under the ground truth and each other method that
    // answered (calibrated's cameras are the ground truth's).
    let answered = analysis
        .runs
        .iter()
        .filter(|r| r.method != Method::Calibrated && r.estimate.is_ok())
        .count();
    h.get_by_label("3D").click();
    h.run_steps(3);
    let (_, with_ray) = h.state().drawn();
    h.state_mut().select(None);
    h.run_steps(3);
    assert_eq!(with_ray - h.state().drawn().1, 1 + answered);
    // A double-click there shows cam_01 alone and picks nothing.
    h.get_by_label("Cameras").click();
    h.run_steps(3);
    clicks_in_one_frame(&mut h, clicked_at.expect("the scan clicked"), 2);
    h.run_steps(3);
    assert_eq!(h.state().selection(), None);
    assert!(h.query_by_label_contains("cam_02 · ").is_none(), "cam_01 alone");
}

/// `--detection CAMERA:JOINT` selects that detection once the first analysis is shown, and the
/// 3D view draws its joint's rays; a name the scene does not have is a note that lists the
/// names it has, and nothing is selected.
#[test]
fn a_detection_named_on_the_command_line_is_selected() {
    let Some(mut h) = harness(
        AppConfig {
            detection: Some("cam_03:r_wrist".into()),
            ..config(Tab::Cameras)
        },
        SIZE,
    ) else {
        return;
    };
    settle(&mut h);
    let r_wrist = triscope::scene::skeleton::JOINT_NAMES
        .iter()
        .position(|j| *j == "r_wrist")
        .unwrap();
    assert_eq!(
        h.state().selection(),
        Some(triscope::app::Selection::Detection {
            camera: 2,
            joint: r_wrist
        })
    );
    h.get_by_label_contains("r_wrist in cam_03");
    // In the 3D view, its ray from each of the 4 cameras under the ground truth and under each
    // other method that answered (calibrated's cameras are the ground truth's).
    h.get_by_label("3D").click();
    h.run_steps(3);
    let (_, with_rays) = h.state().drawn();
    let answered = h
        .state()
        .analysis()
        .unwrap()
        .runs
        .iter()
        .filter(|r| r.method != Method::Calibrated && r.estimate.is_ok())
        .count();
    h.state_mut().select(None);
    h.run_steps(3);
    assert_eq!(with_rays - h.state().drawn().1, 4 * (1 + answered));
    assert_refused_at_launch(
        |spec| AppConfig {
            detection: Some(spec.into()),
            ..config(Tab::Cameras)
        },
        &[
            (
                "cam_09:r_wrist",
                "no camera cam_09 (the scene has cam_01, cam_02, cam_03, cam_04)",
            ),
            ("cam_01:wrist", "no joint wrist (the joints are "),
            ("cam_01", "expected CAMERA:JOINT"),
        ],
    );
}

/// Each spec given at launch (by `with`) selects nothing and leaves a note that contains the
/// text beside it.
fn assert_refused_at_launch(with: impl Fn(&str) -> AppConfig, cases: &[(&str, &str)]) {
    for (spec, says) in cases {
        let Some(mut h) = harness(with(spec), SIZE) else {
            return;
        };
        settle(&mut h);
        assert_eq!(h.state().selection(), None, "{spec}");
        assert!(
            h.state().notices().iter().any(|n| n.contains(says)),
            "{spec}: {:?}",
            h.state().notices()
        );
    }
}

/// `--point CAMERA:X,Y` selects that pixel once the first analysis is shown; a name, pixel or
/// form the scene cannot take is a note that says why, and nothing is selected.
#[test]
fn a_point_named_on_the_command_line_is_selected() {
    let Some(mut h) = harness(
        AppConfig {
            point: Some("cam_02:600.5,300".into()),
            ..config(Tab::Cameras)
        },
        SIZE,
    ) else {
        return;
    };
    settle(&mut h);
    assert_eq!(
        h.state().selection(),
        Some(triscope::app::Selection::ImagePoint {
            camera: 1,
            pixel: nalgebra::Vector2::new(600.5, 300.0)
        })
    );
    h.get_by_label_contains("a point of cam_02 at pixel (600.5, 300.0)");
    // Escape while a drop-down is open only closes it; then it selects nothing.
    // (cam_03 is also a column of the point's epipole table.)
    let picked = h.state().selection();
    let cam_03 =
        |h: &egui_kittest::Harness<'static, triscope::app::TriscopeApp>| h.query_all_by_label("cam_03").count();
    let closed = cam_03(&h);
    h.get_by_role_and_label(egui::accesskit::Role::ComboBox, "Camera")
        .click();
    h.run_steps(2);
    assert_eq!(cam_03(&h), closed + 1, "the camera drop-down is open");
    h.key_press(Key::Escape);
    h.run_steps(2);
    assert_eq!(cam_03(&h), closed, "Escape closes the drop-down");
    assert_eq!(h.state().selection(), picked);
    h.key_press(Key::Escape);
    h.run_steps(2);
    assert_eq!(h.state().selection(), None);
    // As does the side panel's Clear.
    h.state_mut().select(picked);
    h.run_steps(2);
    h.get_by_label("Clear").click();
    h.run_steps(2);
    assert_eq!(h.state().selection(), None);
    assert!(h.query_by_label("Clear").is_none());
    assert_refused_at_launch(
        |spec| AppConfig {
            point: Some(spec.into()),
            ..config(Tab::Cameras)
        },
        &[
            (
                "cam_09:1,2",
                "no camera cam_09 (the scene has cam_01, cam_02, cam_03, cam_04)",
            ),
            ("cam_01:5000,10", "outside cam_01's 1088×1920 px image"),
            ("cam_01:12", "expected CAMERA:X,Y in pixels"),
            ("cam_01:a,b", "expected CAMERA:X,Y in pixels"),
        ],
    );
}

/// A point clicked in the samples' scatter selects that sample (its numbers in the side
/// panel): found by clicking over the scatter on a grid, not at a known position.
#[test]
fn clicking_a_point_of_the_scatter_selects_its_sample() {
    let Some(mut h) = harness(config(Tab::Plots), SIZE) else {
        return;
    };
    settle(&mut h);
    let last = h
        .state()
        .analysis()
        .and_then(|a| a.trace(Method::Pt))
        .unwrap()
        .iterations
        .len()
        - 1;
    // The scatter lies between the row that titles it and its colour key, right of the key's start.
    let top = h
        .get_by_label_contains(&format!("iteration {last}: weights"))
        .rect()
        .max
        .y;
    let key = h.get_by_label_contains("colour: log L").rect();
    let mut selected = None;
    'scan: for row in 1..((key.min.y - top) / 12.0) as usize {
        for col in 1..((SIZE[0] as f32 - key.min.x) / 12.0) as usize {
            let at = egui::pos2(key.min.x + col as f32 * 12.0, top + row as f32 * 12.0);
            clicks_in_one_frame(&mut h, at, 1);
            h.run_steps(2);
            if let Some(s) = h.state().selection() {
                selected = Some(s);
                break 'scan;
            }
        }
    }
    let Some(triscope::app::Selection::Sample { iteration, sample }) = selected else {
        panic!("no click on the scatter selected a sample: {selected:?}");
    };
    assert_eq!(iteration, last);
    h.get_by_label_contains(&format!("sample {sample} of iteration {last}"));
}

/// The Table page on a synthetic clip of `frames` frames, its clip evaluated (per frame).
fn table_page_on_synthetic(frames: usize) -> Option<egui_kittest::Harness<'static, triscope::app::TriscopeApp>> {
    let synthetic = SceneSource::Synthetic(triscope::scene::synthetic::SyntheticOptions {
        frames,
        ..Default::default()
    });
    let mut h = harness(
        AppConfig {
            source: synthetic,
            evaluate_clip: true,
            ..config(Tab::Table)
        },
        SIZE,
    )?;
    settle(&mut h);
    Some(h)
}

/// The Table page lists each method's failed frames of the whole clip; clicking one opens that
/// frame alone, as the clip estimated it.
#[test]
fn a_failed_frame_of_the_clip_opens_from_the_table_page() {
    let Some(mut h) = table_page_on_synthetic(6) else {
        return;
    };
    let clip = h.state().clip().expect("blocking mode evaluates the clip").clone();
    // Bundle adjustment from the identity fails on synthetic h36m (the paper's Table 4).
    let ba = clip.methods.iter().find(|m| m.name == "ba").unwrap();
    assert_eq!(ba.failed_windows.len(), ba.failures);
    assert!(ba.failures > 0, "{ba:?}");
    h.get_by_label_contains("Failed frames");
    let failed = ba.failed_windows.last().unwrap().clone();
    let index = failed.first_frame;
    assert!(index > 0, "a frame other than the one shown: {:?}", ba.failed_windows);
    // Why it failed: the worst camera and how far off, over 10°.
    let (camera, off) = failed.why.split_once(' ').unwrap();
    let degrees: f64 = off.trim_end_matches("° off").parse().unwrap();
    assert!(camera.starts_with("cam") && degrees > 10.0, "{}", failed.why);
    let number = h.state().scene().unwrap().frames[index].number.to_string();
    let button = h
        .query_all_by_role_and_label(egui::accesskit::Role::Button, &number)
        .next()
        .expect("a button per failed frame");
    button.hover();
    h.run_steps(8);
    h.get_by_label(&failed.why);
    h.query_all_by_role_and_label(egui::accesskit::Role::Button, &number)
        .next()
        .unwrap()
        .click();
    settle(&mut h);
    assert_eq!(h.state().settings().first_frame, index);
    assert_eq!(h.state().analysis().unwrap().frames.start, index);
    // As the clip estimated it: ba fails there too.
    let here = h
        .state()
        .analysis()
        .unwrap()
        .report
        .methods
        .iter()
        .find(|m| m.name == "ba")
        .unwrap()
        .failures;
    assert_eq!(here, 1);
}

/// The clip's table can be evaluated in 20-frame windows too: its title says so, its failures
/// are windows, and clicking one opens that window, as the clip estimated it.
#[test]
fn the_clip_is_evaluated_in_windows_and_a_failed_window_opens() {
    let Some(mut h) = table_page_on_synthetic(24) else {
        return;
    };
    h.get_by_label("Whole clip, per frame");
    assert_eq!(h.state().clip().unwrap().methods[0].estimates, 24);
    h.get_by_label("in 20-frame windows").click();
    settle(&mut h);
    assert_eq!(h.state().clip_window(), 20);
    h.get_by_label("Whole clip, 20-frame windows");
    let clip = h.state().clip().expect("the clip evaluated again").clone();
    let ba = clip.methods.iter().find(|m| m.name == "ba").unwrap();
    assert_eq!(ba.estimates, 2, "frames 0–19 and 20–23");
    assert_eq!(ba.failed_windows.len(), ba.failures);
    let failed = ba
        .failed_windows
        .iter()
        .find(|f| f.first_frame == 20)
        .unwrap_or_else(|| panic!("bundle adjustment from the identity fails on the second window: {ba:?}"))
        .clone();
    h.get_by_label_contains("Failed 20-frame windows");
    let frames = &h.state().scene().unwrap().frames;
    let name = format!("{}–{}", frames[20].number, frames[23].number);
    h.get_by_role_and_label(egui::accesskit::Role::Button, &name).click();
    settle(&mut h);
    assert_eq!(h.state().settings().first_frame, 20);
    assert_eq!(h.state().analysis().unwrap().frames, 20..24);
    let here = h
        .state()
        .analysis()
        .unwrap()
        .report
        .methods
        .iter()
        .find(|m| m.name == "ba")
        .unwrap();
    assert_eq!(here.failures, 1, "ba fails there too: {}", failed.why);
}

/// A finished clip table is kept when another window is chosen: switching back shows it at once
/// (the same report, its measured times included) instead of evaluating the clip again.
#[test]
fn switching_back_to_a_finished_clip_table_shows_it_without_evaluating_again() {
    let Some(mut h) = table_page_on_synthetic(4) else {
        return;
    };
    let per_frame = format!("{:?}", h.state().clip().expect("blocking mode evaluates the clip"));
    h.get_by_label("in 20-frame windows").click();
    settle(&mut h);
    h.get_by_label("Whole clip, 20-frame windows");
    let windows = format!("{:?}", h.state().clip().expect("the clip evaluated in windows"));
    assert_ne!(windows, per_frame);
    h.get_by_label("per frame").click();
    h.run_steps(1);
    assert!(!h.state().busy(), "nothing is evaluated again");
    h.get_by_label("Whole clip, per frame");
    assert_eq!(format!("{:?}", h.state().clip().unwrap()), per_frame);
    h.get_by_label("in 20-frame windows").click();
    h.run_steps(1);
    assert!(!h.state().busy());
    assert_eq!(format!("{:?}", h.state().clip().unwrap()), windows);
}

/// The clip's table is evaluated once: when the window shown was run with other settings, the
/// table says so until the clip is evaluated with them.
#[test]
fn the_clip_table_says_when_it_was_run_with_other_settings() {
    let Some(mut h) = table_page_on_synthetic(4) else {
        return;
    };
    let warning = "evaluated with other run settings";
    assert!(h.query_by_label_contains(warning).is_none());
    // Another initialisation chosen, then Run (marked "Run *" until then): the window's settings
    // change, the clip's do not.
    h.get_by_label("Init").click();
    h.run_steps(2);
    h.get_by_role_and_label(egui::accesskit::Role::Button, "mixture")
        .click();
    h.run_steps(2);
    assert_eq!(h.state().settings().pt.init, triscope::estimate::probtri::Init::Mixture);
    h.get_by_role_and_label(egui::accesskit::Role::Button, "Run *").click();
    h.run_steps(2);
    settle(&mut h);
    assert_eq!(
        h.state().analysis().unwrap().settings.pt.init,
        triscope::estimate::probtri::Init::Mixture
    );
    h.get_by_label_contains(warning);
    h.get_by_label("Evaluate clip").click();
    settle(&mut h);
    assert!(h.query_by_label_contains(warning).is_none());
}

/// Under the clip's table, each shown method's worst camera along the clip; it follows the
/// Show panel, and without a method to draw (the calibrated oracle is never drawn) it is gone.
#[test]
fn the_clip_errors_plot_follows_the_shown_methods() {
    let Some(mut h) = table_page_on_synthetic(6) else {
        return;
    };
    let heading = "Along the clip: each method's worst camera, estimate by estimate";
    h.get_by_label(heading);
    let shown: Vec<Method> = h.state().shown_methods().to_vec();
    for m in shown.iter().filter(|m| **m != Method::Calibrated) {
        h.get_by_role_and_label(egui::accesskit::Role::CheckBox, m.name())
            .click();
        h.run_steps(2);
    }
    assert_eq!(h.state().shown_methods(), [Method::Calibrated]);
    assert!(h.query_by_label(heading).is_none(), "nothing left to draw");
    h.get_by_role_and_label(egui::accesskit::Role::CheckBox, "pt").click();
    h.run_steps(2);
    h.get_by_label(heading);
}

/// Steps the app until `done` holds (a file dialog answers on its own thread).
fn step_until(
    h: &mut egui_kittest::Harness<'static, triscope::app::TriscopeApp>,
    done: impl Fn(&egui_kittest::Harness<'static, triscope::app::TriscopeApp>) -> bool,
) {
    for _ in 0..400 {
        h.step();
        if done(h) {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    panic!("the app never got there");
}

/// Types `path` into the path window's field, as a user would after clicking it.
fn type_into_the_path_field(
    h: &mut egui_kittest::Harness<'static, triscope::app::TriscopeApp>,
    path: &std::path::Path,
) {
    h.get_by_role(egui::accesskit::Role::TextInput).focus();
    h.run_steps(1);
    h.get_by_role(egui::accesskit::Role::TextInput)
        .type_text(path.to_str().expect("the test's paths are UTF-8"));
    h.run_steps(1);
}

/// Where no file dialog can open (Linux without xdg-desktop-portal or zenity: rfd answers
/// nothing, at once), the app says so and takes a typed path instead, to open a dataset and to
/// write a trace.
#[test]
fn without_a_file_dialog_a_typed_path_opens_a_dataset_and_saves_a_trace() {
    let Some(mut h) = harness(
        AppConfig {
            file_dialog: |_| None,
            ..config(Tab::Overview)
        },
        SIZE,
    ) else {
        return;
    };
    h.get_by_label("Open dataset…").click();
    step_until(&mut h, |h| {
        h.query_by_label_contains("No file dialog could open").is_some()
    });
    // Nothing typed, nothing to open.
    h.get_by_role_and_label(egui::accesskit::Role::Button, "Open").click();
    h.run_steps(2);
    assert!(matches!(h.state().source(), SceneSource::Demo));
    h.get_by_label_contains("No file dialog could open");
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/pose2sim-balancing");
    type_into_the_path_field(&mut h, &dir);
    h.get_by_role_and_label(egui::accesskit::Role::Button, "Open").click();
    settle(&mut h);
    assert!(
        matches!(h.state().source(), SceneSource::Dataset(opened, None) if *opened == dir),
        "{:?}",
        h.state().source()
    );
    assert!(h.query_by_label_contains("No file dialog could open").is_none());
    assert!(h.state().errors().is_empty(), "{:?}", h.state().errors());

    let out = tempfile::tempdir().unwrap();
    let path = out.path().join("typed.json");
    h.get_by_role_and_label(egui::accesskit::Role::Button, "File").click();
    h.run_steps(2);
    h.get_by_label("Export trace…").click();
    step_until(&mut h, |h| {
        h.query_by_label_contains("No file dialog could open").is_some()
    });
    type_into_the_path_field(&mut h, &path);
    h.key_press(Key::Enter);
    h.run_steps(2);
    let written = triscope::trace::read_trace_file(&path).expect("the typed path holds the trace");
    assert!(!written.is_empty());
    assert!(h.state().notices().iter().any(|n| n.contains("trace written to")));
}

/// A dialog the user closes without a path (it took longer than no dialog would) takes the
/// prompt with it; the prompt's own Cancel drops a dialog's later answer.
#[test]
fn a_cancelled_file_dialog_closes_its_prompt() {
    let Some(mut h) = harness(
        AppConfig {
            file_dialog: |_| {
                std::thread::sleep(std::time::Duration::from_millis(600));
                None
            },
            ..config(Tab::Overview)
        },
        SIZE,
    ) else {
        return;
    };
    h.get_by_label("Open dataset…").click();
    h.run_steps(2);
    h.get_by_label_contains("Waiting for the system's file dialog");
    step_until(&mut h, |h| {
        h.query_by_label_contains("Waiting for the system's file dialog")
            .is_none()
    });
    assert!(h.query_by_label_contains("No file dialog could open").is_none());

    h.get_by_label("Open dataset…").click();
    h.run_steps(2);
    h.get_by_role_and_label(egui::accesskit::Role::Button, "Cancel").click();
    h.run_steps(2);
    assert!(h
        .query_by_label_contains("Waiting for the system's file dialog")
        .is_none());
    std::thread::sleep(std::time::Duration::from_millis(700));
    h.run_steps(2);
    assert!(h.query_by_label_contains("file dialog").is_none());
    assert!(matches!(h.state().source(), SceneSource::Demo));

    // Escape closes it too. (Ctrl+O, as desktop apps open a file, asks as the button does.)
    h.key_press_modifiers(egui::Modifiers::COMMAND, Key::O);
    h.run_steps(2);
    h.get_by_label_contains("Waiting for the system's file dialog");
    h.key_press(Key::Escape);
    h.run_steps(2);
    assert!(h
        .query_by_label_contains("Waiting for the system's file dialog")
        .is_none());
}

/// A file dropped on the window, as the windowing layer hands it over.
#[derive(Debug)]
struct Dropped(std::path::PathBuf);

impl egui::DroppedFile for Dropped {
    fn path(&self) -> &std::path::Path {
        &self.0
    }

    fn bytes(&self) -> Result<Vec<u8>, String> {
        std::fs::read(&self.0).map_err(|e| e.to_string())
    }
}

fn drop_on(h: &mut egui_kittest::Harness<'static, triscope::app::TriscopeApp>, path: &std::path::Path) {
    h.input_mut()
        .dropped_files
        .push(std::sync::Arc::new(Dropped(path.to_path_buf())));
    h.step();
    settle(h);
}

/// A dataset folder dropped on the window opens it; a trace file dropped opens over it; what
/// triscope cannot open is refused with its name, and the scene stays.
#[test]
fn what_is_dropped_on_the_window_opens() {
    let Some(mut h) = harness(config(Tab::Overview), SIZE) else {
        return;
    };
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/pose2sim-balancing");
    drop_on(&mut h, &dir);
    assert!(
        matches!(h.state().source(), SceneSource::Dataset(opened, None) if *opened == dir),
        "{:?}",
        h.state().source()
    );
    let out = tempfile::tempdir().unwrap();
    let trace = out.path().join("dropped.json");
    h.state().export_trace(&trace).unwrap();
    drop_on(&mut h, &trace);
    h.get_by_label_contains("recorded in dropped.json");

    let text = out.path().join("notes.txt");
    std::fs::write(&text, "not a trace").unwrap();
    drop_on(&mut h, &text);
    let errors = h.state().errors().join("\n");
    assert!(errors.contains("notes.txt: not something triscope opens"), "{errors}");
    assert!(matches!(h.state().source(), SceneSource::Dataset(..)));
    h.get_by_label_contains("recorded in dropped.json");
}

/// Space plays the iterations from the first (the last is shown) and pauses them again, as the
/// Play button does.
#[test]
fn space_plays_and_pauses_the_iterations() {
    let Some(mut h) = harness(config(Tab::Plots), SIZE) else {
        return;
    };
    h.get_by_label_contains("iteration 3 of 3:");
    h.get_by_role_and_label(egui::accesskit::Role::Button, "Play");
    h.key_press(Key::Space);
    h.run_steps(2);
    h.get_by_role_and_label(egui::accesskit::Role::Button, "Pause");
    h.get_by_label_contains("initialisation of 3:");
    h.key_press(Key::Space);
    h.run_steps(2);
    h.get_by_role_and_label(egui::accesskit::Role::Button, "Play");
}

/// On a laptop's window (1366 × 700) the overview's tables still show every method: their
/// strip grows to what they take, and nothing of them falls below the timeline.
#[test]
fn the_overview_tables_fit_a_laptop_window() {
    let Some(mut h) = harness(
        AppConfig {
            evaluate_clip: true,
            ..config(Tab::Overview)
        },
        [1366, 700],
    ) else {
        return;
    };
    settle(&mut h);
    let timeline = h.get_by_label("|< Initialisation").rect().min.y;
    let rows = h.query_all_by_label("pt-points").count();
    // The legend, the checkbox, the trace switch and a row in each of the two tables.
    assert!(rows >= 5, "{rows} nodes labelled pt-points");
    for node in h.query_all_by_label("pt-points") {
        assert!(
            node.rect().max.y <= timeline,
            "{:?} below the timeline at {timeline}",
            node.rect()
        );
    }
    // Each table's footnote.
    let footnotes: Vec<egui::Rect> = h
        .query_all_by_label_contains("best without ground truth")
        .map(|n| n.rect())
        .collect();
    assert_eq!(footnotes.len(), 2);
    for footnote in footnotes {
        assert!(
            footnote.max.y <= timeline,
            "{footnote:?} below the timeline at {timeline}"
        );
    }
}

/// The window's title names the scene shown, and follows another scene opened.
#[test]
fn the_window_title_names_the_scene() {
    let Some(mut h) = harness(config(Tab::Overview), SIZE) else {
        return;
    };
    let titles = |h: &egui_kittest::Harness<'static, triscope::app::TriscopeApp>| -> Vec<String> {
        h.output()
            .viewport_output
            .values()
            .flat_map(|v| &v.commands)
            .filter_map(|c| match c {
                egui::ViewportCommand::Title(t) => Some(t.clone()),
                _ => None,
            })
            .collect()
    };
    let mut sent = Vec::new();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/pose2sim-balancing");
    h.state_mut().open(SceneSource::Dataset(dir.clone(), None));
    for _ in 0..2000 {
        h.step();
        sent.extend(titles(&h));
        if !h.state().busy() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    h.step();
    sent.extend(titles(&h));
    let label = SceneSource::Dataset(dir, None).label();
    assert_eq!(sent.last(), Some(&format!("triscope — {label}")), "{sent:?}");
    // Sent when it changes, not every frame.
    h.run_steps(3);
    assert!(titles(&h).is_empty());
}
