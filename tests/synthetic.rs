//! The baselines on seeded synthetic scenes.

use triscope::estimate::Method;
use triscope::eval::{evaluate, EvalOptions, Figure, Window};
use triscope::scene::synthetic::{generate, Motion, Preset, SyntheticOptions};

fn options(methods: &[Method], window: Window) -> EvalOptions {
    EvalOptions::new(methods.to_vec(), window, 3)
}

#[test]
fn noise_free_h36m_every_well_started_baseline_recovers_the_cameras() {
    let scene = generate(&SyntheticOptions {
        preset: Preset::H36m,
        frames: 8,
        ..Default::default()
    })
    .unwrap();
    let methods = [Method::Calibrated, Method::Ransac8, Method::BaRansac, Method::BaGt];
    let report = evaluate(&scene, &options(&methods, Window::Frames(1)), &|| {});
    for m in &report.methods {
        assert_eq!(m.failures, 0, "{}: {:?}", m.name, m.notes);
        for c in m.per_camera.iter().skip(1) {
            assert!(
                c.rot_err_deg.to_radians() < 1e-6,
                "{} {}: {}°",
                m.name,
                c.camera,
                c.rot_err_deg
            );
            assert!(
                c.trans_dir_err_deg.to_radians() < 1e-6,
                "{} {}: {}°",
                m.name,
                c.camera,
                c.trans_dir_err_deg
            );
        }
        assert!(
            m.mpjpe_mm < 1e-3 && m.e_2d_px < 1e-3,
            "{}: MPJPE {} mm, E_2D {} px",
            m.name,
            m.mpjpe_mm,
            m.e_2d_px
        );
    }
}

#[test]
fn noise_free_recovery_holds_on_panoptic_and_random_rigs_and_trc_motion() {
    for (preset, motion, cameras) in [
        (Preset::Panoptic, Motion::Walk, 6),
        (Preset::Random, Motion::Trc, 3),
        (Preset::Panoptic, Motion::Trc, 2),
    ] {
        let scene = generate(&SyntheticOptions {
            preset,
            motion,
            cameras: Some(cameras),
            frames: 5,
            seed: 9,
            ..Default::default()
        })
        .unwrap();
        let report = evaluate(
            &scene,
            &options(&[Method::Ransac8, Method::BaRansac], Window::All),
            &|| {},
        );
        for m in &report.methods {
            assert_eq!(m.failures, 0, "{preset:?} {}: {:?}", m.name, m.notes);
            assert!(
                m.rot_err_deg < 0.01,
                "{preset:?} {motion:?} {}: {}°",
                m.name,
                m.rot_err_deg
            );
        }
    }
}

#[test]
fn bundle_adjustment_from_ransac_improves_on_ransac_with_noise() {
    let scene = generate(&SyntheticOptions::noisy(20, 2.0, 0.0)).unwrap();
    let report = evaluate(
        &scene,
        &options(&[Method::Ransac8, Method::BaRansac, Method::BaGt], Window::All),
        &|| {},
    );
    let (ransac, ba, floor) = (&report.methods[0], &report.methods[1], &report.methods[2]);
    assert!(
        ba.rot_err_deg < ransac.rot_err_deg,
        "BA {}° vs RANSAC {}°",
        ba.rot_err_deg,
        ransac.rot_err_deg
    );
    assert!(
        ba.rot_err_deg < 1.0 && ba.mpjpe_mm < 30.0,
        "BA {}°, {} mm",
        ba.rot_err_deg,
        ba.mpjpe_mm
    );
    // From RANSAC and from the truth BA ends in the same minimum.
    assert!(
        (ba.rot_err_deg - floor.rot_err_deg).abs() < 0.05,
        "{} vs {}",
        ba.rot_err_deg,
        floor.rot_err_deg
    );
}

#[test]
fn bundle_adjustment_from_the_identity_falls_into_a_local_minimum() {
    let scene = generate(&SyntheticOptions {
        frames: 6,
        ..Default::default()
    })
    .unwrap();
    let report = evaluate(
        &scene,
        &options(&[Method::Ba, Method::BaRansac], Window::Frames(1)),
        &|| {},
    );
    assert!(
        report.methods[0].failures >= 5,
        "BA from identity: {} of 6 failed",
        report.methods[0].failures
    );
    assert_eq!(report.methods[1].failures, 0);
}

#[test]
fn same_seed_same_report_whatever_the_thread_count() {
    let scene = generate(&SyntheticOptions::noisy(12, 3.0, 0.05)).unwrap();
    let opts = options(&[Method::Ransac8, Method::BaRansac, Method::Ba], Window::Frames(3));
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut report = pool.install(|| evaluate(&scene, &opts, &|| {}));
        for m in &mut report.methods {
            m.seconds = 0.0;
            m.stage_seconds = None;
            m.windows.iter_mut().for_each(|w| w.seconds = 0.0);
        }
        serde_json::to_string(&report).unwrap()
    };
    let one = run(1);
    for threads in [2, 3] {
        assert!(
            one == run(threads),
            "the report on {threads} threads differs from one thread's"
        );
    }
}

/// A method's answer does not depend on which other methods are evaluated beside it.
#[test]
fn a_methods_result_does_not_depend_on_the_others_listed() {
    use triscope::estimate::Method;
    use triscope::eval::{evaluate, EvalOptions, Window};
    let scene =
        triscope::scene::synthetic::generate(&triscope::scene::synthetic::SyntheticOptions::noisy(2, 4.0, 0.05))
            .unwrap();
    let alone = evaluate(
        &scene,
        &EvalOptions::new(vec![Method::PtPoints], Window::Frames(1), 7),
        &|| {},
    );
    let listed = evaluate(
        &scene,
        &EvalOptions::new(
            vec![Method::Ransac8, Method::Ba, Method::PtPoints],
            Window::Frames(1),
            7,
        ),
        &|| {},
    );
    let (a, b) = (&alone.methods[0], &listed.methods[2]);
    assert_eq!(a.name, b.name);
    assert_eq!(a.rot_err_deg.to_bits(), b.rot_err_deg.to_bits());
    assert_eq!(a.mpjpe_mm.to_bits(), b.mpjpe_mm.to_bits());
}

/// Bundle adjustment's `camera_information` (the Laplace covariance of `pt`'s initial
/// proposal, and the Cramér–Rao bound of `examples/cramer_rao.rs`) is the Fisher information
/// of the cameras: over seeded draws of Gaussian pixel noise, each camera's rotation error `ω`
/// from bundle adjustment has `ωᵀ Σ⁻¹ ω` distributed as χ² with 3 degrees of freedom (mean 3),
/// `Σ` the rotation block of the information's inverse at the truth.
#[test]
fn bundle_adjustment_information_is_the_fisher_information_of_the_cameras() {
    use nalgebra::{Matrix3, Vector2};
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    use triscope::estimate::bundle::{bundle_adjust, camera_block, BundleOptions, Robust};
    use triscope::geometry::align::normalize_poses;
    use triscope::scene::{Observation, Skeleton3};

    let scene = generate(&SyntheticOptions {
        frames: 10,
        seed: 3,
        ..Default::default()
    })
    .unwrap();
    let world = scene.camera_from_world.as_ref().expect("synthetic scenes have cameras");
    let (truth, gauge) = normalize_poses(world).unwrap();
    let joints: Vec<Skeleton3> = scene
        .frames
        .iter()
        .map(|f| {
            f.joints_world
                .expect("synthetic frames have joints")
                .map(|p| p.map(|p| gauge.normalize_point(&p)))
        })
        .collect();
    let sigma_px = 2.0;
    // Weights f²: in pixels every observation counts alike (maximum likelihood).
    let weighted = |frames: &mut [triscope::scene::Frame], scale: f64| {
        for frame in frames {
            for (c, view) in frame.views.iter_mut().enumerate() {
                let f = scene.cameras[c].intrinsics.mean_focal();
                for o in view.iter_mut().flatten() {
                    o.confidence = f * f * scale;
                }
            }
        }
    };
    let fixed = |iterations| BundleOptions {
        max_iterations: iterations,
        robust: Robust::None,
        robust_scale: 1.0,
        ..BundleOptions::default()
    };
    let mut at_truth = scene.frames.clone();
    weighted(&mut at_truth, 1.0 / (sigma_px * sigma_px));
    let covariance = bundle_adjust(&at_truth, &truth, &joints, &fixed(0))
        .camera_information
        .expect("the scene's cameras are observed")
        .try_inverse()
        .expect("ten frames determine the cameras");
    let blocks: Vec<Matrix3<f64>> = (1..truth.len())
        .map(|k| {
            // Each camera's block starts with its rotation ω.
            let (offset, _) = camera_block(k);
            covariance
                .fixed_view::<3, 3>(offset, offset)
                .into_owned()
                .try_inverse()
                .expect("a covariance block is invertible")
        })
        .collect();

    let draws = 200;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut statistic = vec![0.0; truth.len()];
    for _ in 0..draws {
        let mut frames = scene.frames.clone();
        for frame in &mut frames {
            for (c, view) in frame.views.iter_mut().enumerate() {
                for o in view.iter_mut() {
                    let Some(clean) = *o else { continue };
                    let noise = Vector2::new(StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng));
                    *o = Observation::from_pixel(&scene.cameras[c], clean.pixel + noise * sigma_px, 1.0);
                }
            }
        }
        weighted(&mut frames, 1.0);
        let estimate = bundle_adjust(&frames, &truth, &joints, &fixed(50)).camera_from_cam0;
        for k in 1..truth.len() {
            let omega = (estimate[k].rotation * truth[k].rotation.inverse()).scaled_axis();
            statistic[k] += (omega.transpose() * blocks[k - 1] * omega)[0] / draws as f64;
        }
    }
    // χ²₃ has mean 3 and variance 6: over 200 draws the mean's standard deviation is 0.17.
    for (k, s) in statistic.iter().enumerate().skip(1) {
        assert!((2.4..3.6).contains(s), "camera {k}: mean ωᵀΣ⁻¹ω = {s:.2}, expected 3");
    }
}

/// The Markdown report holds every method's row with the plain table's values, and one cell per
/// camera, each table's rows as wide as its header.
/// The epipolar column needs no ground truth and no triangulation: under the true cameras it is
/// the detection noise's figure, and it counts the detections of a rig that puts the person
/// behind its cameras, which the reprojection error leaves out.
#[test]
fn the_epipolar_column_counts_a_mirrored_rig_that_e_2d_leaves_out() {
    use triscope::eval::{report_of_results, WindowResult};
    let scene = generate(&SyntheticOptions::noisy(6, 2.0, 0.0)).unwrap();
    let (truth, _) = triscope::geometry::align::normalize_poses(scene.camera_from_world.as_ref().unwrap()).unwrap();
    // t → −t and X → −X: every camera's view of every joint is unchanged, from behind.
    let mirrored: Vec<nalgebra::Isometry3<f64>> = truth
        .iter()
        .map(|p| nalgebra::Isometry3::from_parts((-p.translation.vector).into(), p.rotation))
        .collect();
    // The mirror's joints as bundle adjustment, which knows no cheirality, would leave them
    // (the triangulation refuses points behind the cameras).
    let joints = triscope::estimate::baselines::triangulate_frames(&scene.frames, &truth);
    let mirrored_joints: Vec<_> = joints.iter().map(|s| s.map(|j| j.map(|x| -x))).collect();
    let result = |poses: &[nalgebra::Isometry3<f64>], joints: &[_]| WindowResult {
        result: Ok(triscope::estimate::Estimate {
            camera_from_cam0: poses.to_vec(),
            joints: joints.to_vec(),
        }),
        seconds: 0.0,
        volume_joints: None,
        trace: None,
        stages: None,
    };
    let report = report_of_results(
        &scene,
        &[
            (Method::Calibrated, result(&truth, &joints)),
            (Method::Ba, result(&mirrored, &mirrored_joints)),
        ],
    );
    let [at_truth, at_mirror] = &report.methods[..] else {
        panic!("two rows")
    };
    // Per camera, the ground truth's own figure (`triscope info`'s).
    let medians = triscope::eval::epipolar_medians_px(&scene, scene.camera_from_world.as_ref().unwrap());
    for (c, m) in at_truth.per_camera.iter().zip(&medians) {
        let m = m.expect("every camera shares joints with the others");
        assert!(
            (c.epipolar_px_median - m).abs() < 1e-6,
            "{}: {} against {m}",
            c.camera,
            c.epipolar_px_median
        );
    }
    assert!(
        (1.0..4.0).contains(&at_truth.epipolar_px_median),
        "{} px at 2 px of noise",
        at_truth.epipolar_px_median
    );
    // E_2D leaves out the joints behind a camera, which have no pixel: here all of them.
    assert!(at_mirror.e_2d_px.is_nan(), "E_2D {} px mirrored", at_mirror.e_2d_px);
    assert!(
        at_mirror.epipolar_px_median > 10.0 * at_truth.epipolar_px_median,
        "epipolar {} px mirrored, {} px at the truth",
        at_mirror.epipolar_px_median,
        at_truth.epipolar_px_median
    );
}

#[test]
fn the_markdown_report_carries_the_tables_numbers() {
    let scene = generate(&SyntheticOptions::noisy(3, 2.0, 0.0)).unwrap();
    let report = evaluate(
        &scene,
        &options(&[Method::Calibrated, Method::Ba, Method::Ransac8], Window::Frames(1)),
        &|| {},
    );
    let text = triscope::eval::format_markdown(&report);
    // The heading says what reproduces the runs: the seed, and no PT options without a PT run.
    assert!(text.lines().next().unwrap().ends_with(", seed 3"), "{text}");
    assert!(!text.contains("PT:"), "{text}");
    let rows: Vec<Vec<&str>> = text
        .lines()
        .filter(|l| l.starts_with('|'))
        .map(|l| l.trim_matches('|').split('|').map(str::trim).collect())
        .collect();
    // Two tables, each a header, a rule and one row per method.
    assert_eq!(rows.len(), 2 * (2 + report.methods.len()), "{text}");
    let (main, cameras) = rows.split_at(2 + report.methods.len());
    for table in [main, cameras] {
        assert!(table.iter().all(|r| r.len() == table[0].len()), "{text}");
    }
    assert_eq!(main[0][1], "rot°");
    let names: Vec<&str> = report.methods[0].per_camera.iter().map(|c| c.camera.as_str()).collect();
    assert_eq!(cameras[0][1..], names[..], "{text}");
    assert_eq!(names.len(), scene.cameras.len());
    for (m, (row, camera_row)) in report.methods.iter().zip(main[2..].iter().zip(&cameras[2..])) {
        assert_eq!(row[0], m.name);
        assert_eq!(row[1], format!("{:.3}", m.rot_err_deg), "{text}");
        assert_eq!(row[7], format!("{:.2}", m.epipolar_px_median), "{text}");
        assert_eq!(row[12], format!("{}/{}", m.failures, m.estimates));
        assert_eq!(camera_row[0], m.name);
        for (cell, c) in camera_row[1..].iter().zip(&m.per_camera) {
            assert_eq!(
                *cell,
                format!(
                    "{:.2} / {:.2} · {:.1} / {:.1} · {:.1}",
                    c.rot_err_deg, c.rot_err_deg_median, c.e_2d_px, c.e_2d_px_median, c.epipolar_px_median
                )
            );
        }
    }
}

#[test]
fn a_cancelled_evaluation_runs_nothing_and_says_so() {
    let scene = generate(&SyntheticOptions {
        frames: 6,
        ..Default::default()
    })
    .unwrap();
    let mut options = options(&[Method::Ransac8, Method::PtPoints], Window::Frames(1));
    let cancel = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    options.cancel = Some(cancel.clone());
    let ticks = std::sync::atomic::AtomicUsize::new(0);
    let tick = || {
        ticks.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    };
    let report = evaluate(&scene, &options, &tick);
    assert!(
        report.methods.iter().all(|m| m.failures < m.estimates),
        "not cancelled: runs"
    );
    cancel.store(true, std::sync::atomic::Ordering::Relaxed);
    let report = evaluate(&scene, &options, &tick);
    for m in &report.methods {
        assert_eq!((m.estimates, m.failures), (6, 6), "{}", m.name);
        assert!(
            m.notes.iter().any(|n| n.contains("cancelled")),
            "{}: {:?}",
            m.name,
            m.notes
        );
    }
    // The progress bar still reaches its end.
    assert_eq!(ticks.load(std::sync::atomic::Ordering::Relaxed), 2 * 12);
}

/// A report with PT runs names their options as the CLI does, so that a pasted table says how
/// to make it again.
#[test]
fn a_report_of_pt_names_its_options() {
    let scene = generate(&SyntheticOptions {
        frames: 1,
        ..Default::default()
    })
    .unwrap();
    let mut options = options(&[Method::PtPoints], Window::Frames(1));
    options.pt.init = triscope::estimate::probtri::Init::Mixture;
    options.pt.samples = 64;
    let report = evaluate(&scene, &options, &|| {});
    let text = triscope::eval::format_table(&report);
    assert!(
        text.contains("PT: init mixture, 64 samples × 4 iterations, likelihood points, strategy is"),
        "{text}"
    );
    assert_eq!(report.pt.map(|p| p.samples), Some(64));
    assert_eq!(report.seed, Some(3));
    // The search's size is named only where the search runs.
    assert!(!text.contains("search draws"), "{text}");
    options.pt.init = triscope::estimate::probtri::Init::Search;
    let text = triscope::eval::format_table(&evaluate(&scene, &options, &|| {}));
    assert!(
        text.contains("output map, search draws 1024, search candidates 1"),
        "{text}"
    );
}

/// The start's looser stop of bundle adjustment (`min_relative_decrease` 10⁻⁶, `pt`'s start
/// refinement) ends sooner than the baselines' 10⁻¹⁰ and, on noisy single frames with outliers
/// started 3° off, at nearly the same cost and cameras.
#[test]
fn a_looser_stop_of_bundle_adjustment_ends_sooner_at_nearly_the_same_cameras() {
    use nalgebra::{Isometry3, UnitQuaternion, Vector3};
    use rand::{Rng, SeedableRng};
    use triscope::estimate::baselines::{triangulate_frames, BaselineOptions};
    use triscope::estimate::bundle::{bundle_adjust, BundleOptions};
    use triscope::geometry::align::normalize_poses;

    let scene = generate(&SyntheticOptions::noisy(12, 4.0, 0.05)).unwrap();
    let (truth, _) = normalize_poses(scene.camera_from_world.as_ref().unwrap()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let focal = scene.cameras[0].intrinsics.mean_focal();
    let stop = |min_relative_decrease| BundleOptions {
        max_iterations: 50,
        robust_scale: BaselineOptions::default().robust_scale_px / focal,
        min_relative_decrease,
        ..BundleOptions::default()
    };
    let (mut tight_iterations, mut loose_iterations) = (0, 0);
    for frame in scene.frames.chunks(1) {
        let start: Vec<Isometry3<f64>> = truth
            .iter()
            .enumerate()
            .map(|(k, pose)| {
                if k == 0 {
                    return *pose;
                }
                let axis = Vector3::new(
                    rng.random::<f64>() - 0.5,
                    rng.random::<f64>() - 0.5,
                    rng.random::<f64>() - 0.5,
                );
                let turn = UnitQuaternion::from_scaled_axis(axis.normalize() * 3f64.to_radians());
                Isometry3::from_parts(pose.translation, turn * pose.rotation)
            })
            .collect();
        let joints = triangulate_frames(frame, &start);
        let tight = bundle_adjust(frame, &start, &joints, &stop(1e-10));
        let loose = bundle_adjust(frame, &start, &joints, &stop(1e-6));
        tight_iterations += tight.iterations;
        loose_iterations += loose.iterations;
        // The same steps until the looser stop: the tight run only goes on descending.
        assert!(loose.iterations <= tight.iterations);
        assert!(tight.final_cost <= loose.final_cost);
        // A stop at a step under 10⁻⁶ of the cost leaves under 10⁻⁵ to gain unless the steps
        // shrink by less than 0.9 each.
        let excess = loose.final_cost / tight.final_cost - 1.0;
        assert!(
            excess < 1e-5,
            "the looser stop's cost is {excess:.1e} above the tight one's"
        );
        let apart = (1..truth.len())
            .map(|k| {
                loose.camera_from_cam0[k]
                    .rotation
                    .angle_to(&tight.camera_from_cam0[k].rotation)
                    .to_degrees()
            })
            .fold(0.0, f64::max);
        assert!(apart < 0.05, "the stops' cameras are {apart:.3}° apart");
    }
    // Measured: 133 iterations against 232.
    assert!(
        4 * loose_iterations < 3 * tight_iterations,
        "{loose_iterations} iterations against {tight_iterations}"
    );
}

/// The detections' distances from the ground truth's epipolar lines are the detection noise
/// seen across a line: none without noise; with Gaussian noise of σᵢ on every detection, the
/// distance is about N(0, σ_a² + σ_b²) (the other view's noise moves its line by about as much,
/// the cameras being alike far from the person), whose median is 0.674 · √(2 E[σ²]).
#[test]
fn epipolar_distances_under_the_truth_are_the_detection_noise() {
    let scene_with = |noise_px: f64| generate(&SyntheticOptions::noisy(30, noise_px, 0.0)).unwrap();
    let exact = scene_with(0.0);
    for median in triscope::eval::epipolar_medians_px(&exact, exact.camera_from_world.as_ref().unwrap()) {
        assert!(median.unwrap() < 1e-6, "{median:?}");
    }
    let noisy = scene_with(4.0);
    // σᵢ = 4 px × U(0.5, 1.5): E[σ²] = 16 · (1 + 1/12).
    let expected = 0.674 * (2.0f64 * 16.0 * (1.0 + 1.0 / 12.0)).sqrt();
    for (k, median) in triscope::eval::epipolar_medians_px(&noisy, noisy.camera_from_world.as_ref().unwrap())
        .into_iter()
        .enumerate()
    {
        let median = median.unwrap();
        assert!(
            (median / expected - 1.0).abs() < 0.25,
            "camera {k}: {median} px against about {expected}"
        );
    }
}

/// The figures a table leaves out on a scene without ground truth are exactly those the
/// evaluation cannot measure there: with ground truth every figure of `pt` is measured, and
/// without it just those that need it read NaN.
#[test]
fn the_figures_that_need_ground_truth_are_those_only_it_measures() {
    let mut scene = generate(&SyntheticOptions::noisy(3, 2.0, 0.0)).unwrap();
    let options = options(&[Method::Pt], Window::Frames(1));
    let with = evaluate(&scene, &options, &|| {});
    scene.forget_ground_truth();
    let without = evaluate(&scene, &options, &|| {});
    for figure in Figure::ALL {
        assert!(figure.of(&with.methods[0]).is_finite(), "{figure:?} with ground truth");
        assert_eq!(
            figure.of(&without.methods[0]).is_nan(),
            figure.needs_truth(),
            "{figure:?} without ground truth"
        );
    }
}

/// Each estimate's own row (`windows`, in `--format json`) adds up to the method's figures, and
/// names the same failures.
#[test]
fn the_per_window_rows_add_up_to_the_report() {
    let scene = generate(&SyntheticOptions::noisy(12, 4.0, 0.05)).unwrap();
    let methods = [Method::Ransac8, Method::Ba, Method::BaRansac];
    for window in [Window::Frames(1), Window::Frames(5)] {
        let report = evaluate(&scene, &options(&methods, window), &|| {});
        for m in &report.methods {
            assert_eq!(m.windows.len(), m.estimates, "{}", m.name);
            // The windows tile the frames in order.
            let mut next = 0;
            for w in &m.windows {
                assert_eq!(w.first_frame, next, "{}", m.name);
                next += w.frames;
            }
            assert_eq!(next, scene.frames.len());
            // The same failures, with the same reasons, in the same order.
            let failed: Vec<(usize, &str)> = m
                .windows
                .iter()
                .filter_map(|w| w.failed.as_deref().map(|why| (w.first_frame, why)))
                .collect();
            let expected: Vec<(usize, &str)> = m
                .failed_windows
                .iter()
                .map(|f| (f.first_frame, f.why.as_str()))
                .collect();
            assert_eq!(failed, expected, "{}", m.name);
            // Each camera's mean error is the mean over the windows that answered.
            for (k, camera) in m.per_camera.iter().enumerate().skip(1) {
                let errors: Vec<f64> = m.windows.iter().filter_map(|w| w.rot_err_deg[k]).collect();
                let mean = errors.iter().sum::<f64>() / errors.len() as f64;
                assert!(
                    (mean - camera.rot_err_deg).abs() <= 1e-9 * mean.max(1.0),
                    "{} {}",
                    m.name,
                    camera.camera
                );
            }
            let worst: Vec<f64> = m.windows.iter().filter_map(|w| w.worst_rot_err_deg).collect();
            assert_eq!(triscope::eval::median(&worst), m.worst_rot_err_deg_median, "{}", m.name);
            // A window that did not fail has joints in front of its cameras to measure.
            for w in m.windows.iter().filter(|w| w.failed.is_none()) {
                assert!(w.mpjpe_mm.is_some() && w.e_2d_px.is_some(), "{}: {w:?}", m.name);
            }
        }
        // Some failed and some did not, so both kinds of row were checked.
        let failures: usize = report.methods.iter().map(|m| m.failures).sum();
        let estimates: usize = report.methods.iter().map(|m| m.estimates).sum();
        assert!(failures > 0 && failures < estimates, "{failures} of {estimates}");
    }
}
