//! Probabilistic Triangulation on synthetic scenes: its likelihoods, failures and determinism.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use triscope::estimate::probtri::likelihood::{
    log_likelihood, log_likelihood_above, log_likelihoods, triangulate_frame, Evidence, LikelihoodKind,
    LikelihoodOptions,
};
use triscope::estimate::probtri::{run_pt, run_pt_from, PtOptions};
use triscope::estimate::EstimateError;
use triscope::geometry::align::normalize_poses;
use triscope::geometry::metrics::worst_rotation_deg;
use triscope::geometry::Gauge;
use triscope::scene::synthetic::{generate, SyntheticOptions};
use triscope::scene::Scene;

fn scene(frames: usize) -> (Scene, Vec<Isometry3<f64>>) {
    scene_with(&SyntheticOptions {
        frames,
        seed: 4,
        ..Default::default()
    })
}

/// A synthetic scene and its cameras in the estimates' gauge.
fn scene_with(options: &SyntheticOptions) -> (Scene, Vec<Isometry3<f64>>) {
    let scene = generate(options).unwrap();
    let (truth, _) = normalize_poses(scene.camera_from_world.as_ref().unwrap()).unwrap();
    (scene, truth)
}

/// `frames` synthetic frames with 4 px of noise and 10 % outliers.
fn noisy(frames: usize, seed: u64) -> SyntheticOptions {
    SyntheticOptions {
        seed,
        ..SyntheticOptions::noisy(frames, 4.0, 0.1)
    }
}

/// The bundled real demo and its marker-system cameras in the estimates' gauge.
fn demo() -> (Scene, Vec<Isometry3<f64>>) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/pose2sim-balancing");
    let scene = triscope::scene::io::dataset::load_pose2sim(&dir).unwrap();
    let (truth, _) = normalize_poses(scene.camera_from_world.as_ref().unwrap()).unwrap();
    (scene, truth)
}

/// Camera `k` rotated by `degrees` about `axis` through its own centre.
fn rotated(truth: &[Isometry3<f64>], k: usize, axis: Vector3<f64>, degrees: f64) -> Vec<Isometry3<f64>> {
    let mut y = truth.to_vec();
    let centre = triscope::geometry::camera_center(&y[k]);
    let r = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), degrees.to_radians()) * y[k].rotation;
    y[k] = Isometry3::from_parts((-(r * centre.coords)).into(), r);
    if k == 1 {
        y[1].translation.vector = y[1].translation.vector.normalize();
    }
    y
}

#[test]
fn product_likelihood_is_best_at_the_truth_and_falls_monotonically() {
    let (scene, truth) = scene(1);
    let options = LikelihoodOptions::default();
    let evidence = Evidence::new(&scene.frames, &scene.cameras, &options, None);
    for (k, axis) in [
        (2, Vector3::new(0.0, 1.0, 0.0)),
        (3, Vector3::new(1.0, 0.3, 0.0)),
        (1, Vector3::new(0.2, 0.0, 1.0)),
    ] {
        // Strictly falling while the turned camera still sees the person, then flat at the
        // floor (its view's terms all ε, the robust DLT drops it): never rising. The floor is
        // where 45° ends. The fall must span at least the first 1°: on this rig 1° moves a view's
        // joints by about 20 px, under two heatmap σ (1.25 cells of about 10 px).
        let floor = log_likelihood(&evidence, &rotated(&truth, k, axis, 45.0), &options);
        let mut previous = log_likelihood(&evidence, &truth, &options);
        for degrees in [0.5, 1.0, 2.0, 3.5, 5.0, 10.0, 20.0, 30.0, 45.0] {
            let ll = log_likelihood(&evidence, &rotated(&truth, k, axis, degrees), &options);
            if degrees <= 1.0 {
                assert!(
                    ll > floor + 1.0,
                    "camera {k} at {degrees}°: {ll} already at the floor {floor}"
                );
            }
            if previous > floor + 1e-3 {
                assert!(ll < previous - 1e-3, "camera {k} at {degrees}°: {ll} ≥ {previous}");
            } else {
                // (1e-3 nats: "flat" allows the robust DLT's round-off on the plateau.)
                assert!(ll <= previous + 1e-3, "camera {k} at {degrees}°: {ll} > {previous}");
            }
            previous = ll;
        }
    }
}

#[test]
fn the_point_likelihood_stops_early_only_below_its_floor_and_is_otherwise_exact() {
    // The person search's coordinate ascent takes only better trials, scoring them against the
    // best so far as a floor: exact only if a stopped evaluation is always below the floor and
    // an unstopped one unchanged.
    let (scene, truth) = scene_with(&noisy(3, 11));
    let options = LikelihoodOptions {
        kind: LikelihoodKind::Points,
        ..Default::default()
    };
    let evidence = Evidence::new(&scene.frames, &scene.cameras, &options, None);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (mut stopped, mut kept) = (0, 0);
    for _ in 0..300 {
        let k = rng.random_range(1..truth.len());
        let axis = Vector3::new(rng.random(), rng.random(), rng.random()) - Vector3::repeat(0.5);
        let y = rotated(&truth, k, axis, rng.random_range(0.0..40.0));
        let full = log_likelihood(&evidence, &y, &options);
        assert!(full <= 0.0, "point terms are ≤ 0: {full}");
        let floor = full + rng.random_range(-30.0..30.0);
        let bounded = log_likelihood_above(&evidence, &y, &options, floor);
        if bounded == f64::NEG_INFINITY {
            assert!(full < floor, "stopped at floor {floor} although the value is {full}");
            stopped += 1;
        } else {
            assert_eq!(bounded.to_bits(), full.to_bits(), "floor {floor}");
            kept += 1;
        }
    }
    // Both branches were exercised.
    assert!(stopped > 50 && kept > 50, "{stopped} stopped, {kept} kept");
}

#[test]
fn the_point_likelihood_is_its_formula_for_any_number_of_views() {
    // `−Σⱼ Σₖ cₖⱼ ln(1 + eₖⱼ²/s²)` with libm's `ln`, a joint behind a camera at its floor per
    // view, and the frame's mask, against the likelihood (which takes its logarithms four
    // views at a time): rigs of 2 to 8 cameras, so that every count of views left over after
    // the fours is met.
    let behind = -(1.0 + 1e4f64).ln();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (mut finite, mut behind_terms) = (0, 0);
    for cameras in [2, 3, 4, 5, 6, 7, 8] {
        let (scene, truth) = scene_with(&SyntheticOptions {
            cameras: Some(cameras),
            ..noisy(2, 30 + cameras as u64)
        });
        let options = LikelihoodOptions {
            kind: LikelihoodKind::Points,
            ..Default::default()
        };
        let evidence = Evidence::new(&scene.frames, &scene.cameras, &options, None);
        let s2 = evidence.robust_scale * evidence.robust_scale;
        for trial in 0..12 {
            let y = if trial == 0 {
                truth.clone()
            } else {
                let k = rng.random_range(1..truth.len());
                let axis = Vector3::new(rng.random(), rng.random(), rng.random()) - Vector3::repeat(0.5);
                rotated(&truth, k, axis, rng.random_range(0.0..60.0))
            };
            let mut reference = 0.0;
            for frame in &evidence.frames {
                let (mut triangulated, mut in_front) = (0usize, 0usize);
                for (j, joint) in triangulate_frame(frame, &y, evidence.robust_scale).iter().enumerate() {
                    let Some((point, front)) = joint else { continue };
                    triangulated += 1;
                    let seen: Vec<(usize, (nalgebra::Vector2<f64>, f64))> = (0..cameras)
                        .filter_map(|k| frame.observations[k][j].map(|o| (k, o)))
                        .collect();
                    if !front {
                        reference += seen.len() as f64 * behind;
                        behind_terms += 1;
                        continue;
                    }
                    in_front += 1;
                    for (k, (n, c)) in seen {
                        let p = y[k] * point;
                        let e2 = if p.z > 0.0 {
                            (nalgebra::Vector2::new(p.x / p.z, p.y / p.z) - n).norm_squared()
                        } else {
                            1e4 * s2
                        };
                        reference -= c * (1.0 + e2 / s2).ln();
                    }
                }
                if triangulated > 0 && (in_front as f64) < 0.8 * triangulated as f64 {
                    reference = f64::NEG_INFINITY;
                }
            }
            let value = log_likelihood(&evidence, &y, &options);
            if reference == f64::NEG_INFINITY {
                assert_eq!(value, f64::NEG_INFINITY, "{cameras} cameras, trial {trial}");
                continue;
            }
            finite += 1;
            assert!(
                (value - reference).abs() <= 1e-12 * reference.abs().max(1.0),
                "{cameras} cameras, trial {trial}: {value} against {reference}"
            );
        }
    }
    assert!(finite > 40, "only {finite} hypotheses unmasked");
    assert!(behind_terms > 0, "no joint behind a camera was met");
}

#[test]
fn batched_likelihoods_equal_one_at_a_time_evaluations() {
    // The sampler scores its hypotheses in batches, frame by frame: every value must be the
    // one a hypothesis gets alone, masked ones included, whatever its place in a batch.
    let (scene, truth) = scene_with(&noisy(4, 12));
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let hypotheses: Vec<Vec<Isometry3<f64>>> = (0..37)
        .map(|i| {
            let k = rng.random_range(1..truth.len());
            let axis = Vector3::new(rng.random(), rng.random(), rng.random()) - Vector3::repeat(0.5);
            let mut y = rotated(&truth, k, axis, rng.random_range(0.0..30.0));
            if i % 5 == 0 {
                // Mirrored: joints behind the cameras, masked.
                y.iter_mut().for_each(|p| p.translation.vector = -p.translation.vector);
            }
            y
        })
        .collect();
    for kind in [
        LikelihoodKind::Product,
        LikelihoodKind::HeatmapPoints,
        LikelihoodKind::Points,
        LikelihoodKind::Paper,
    ] {
        let options = LikelihoodOptions {
            kind,
            ..Default::default()
        };
        let evidence = Evidence::new(&scene.frames, &scene.cameras, &options, None);
        let batched = log_likelihoods(&evidence, &hypotheses, &options);
        assert_eq!(batched.len(), hypotheses.len());
        for (i, (y, b)) in hypotheses.iter().zip(&batched).enumerate() {
            let alone = log_likelihood(&evidence, y, &options);
            assert_eq!(
                b.to_bits(),
                alone.to_bits(),
                "{kind:?}, hypothesis {i}: {b} against {alone}"
            );
        }
        let masked = batched.iter().filter(|l| **l == f64::NEG_INFINITY).count();
        assert!(
            masked >= 5 && masked < hypotheses.len() - 10,
            "{kind:?}: {masked} of {} masked",
            hypotheses.len()
        );
    }
}

#[test]
fn the_papers_literal_term_prefers_hypotheses_that_miss() {
    let (scene, truth) = scene(1);
    // The cube of BRIEF §2's study (side 0.2 × body height, 8³ points), for both terms.
    let product = LikelihoodOptions {
        cube_fraction: 0.2,
        cube_points: 8,
        ..Default::default()
    };
    let paper = LikelihoodOptions {
        kind: LikelihoodKind::Paper,
        ..product
    };
    let ev_paper = Evidence::new(&scene.frames, &scene.cameras, &paper, None);
    let ev_product = Evidence::new(&scene.frames, &scene.cameras, &product, None);
    let truth_paper = log_likelihood(&ev_paper, &truth, &paper);
    let truth_product = log_likelihood(&ev_product, &truth, &product);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (mut paper_beaten, mut product_beaten, mut valid) = (0, 0, 0);
    for _ in 0..64 {
        // Every non-reference camera turned 20–40° about a random axis.
        let mut y = truth.clone();
        for k in 1..y.len() {
            let axis = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            y = rotated(&y, k, axis, rng.random_range(20.0..40.0));
        }
        let lp = log_likelihood(&ev_paper, &y, &paper);
        if !lp.is_finite() {
            continue;
        }
        valid += 1;
        paper_beaten += (lp > truth_paper) as usize;
        product_beaten += (log_likelihood(&ev_product, &y, &product) > truth_product) as usize;
    }
    assert!(valid >= 16, "{valid} unmasked hypotheses");
    assert!(
        paper_beaten * 10 >= valid * 9,
        "paper term: {paper_beaten} of {valid} wrong hypotheses beat the truth"
    );
    assert_eq!(
        product_beaten, 0,
        "product form: {product_beaten} of {valid} beat the truth"
    );
}

#[test]
fn pt_climbs_the_likelihood_from_a_perturbed_start() {
    let (scene, truth) = scene(5);
    let start = rotated(
        &rotated(&truth, 2, Vector3::new(0.0, 1.0, 0.2), 3.0),
        3,
        Vector3::new(1.0, 0.0, 0.0),
        3.0,
    );
    let options = PtOptions::default();
    let evidence = Evidence::new(&scene.frames, &scene.cameras, &options.likelihood, None);
    let ll = |y: &[Isometry3<f64>]| log_likelihood(&evidence, y, &options.likelihood);
    let r = run_pt_from(
        &scene.frames,
        &scene.cameras,
        Some(&truth),
        None,
        &options,
        Some(start.clone()),
        &mut ChaCha8Rng::seed_from_u64(0),
    )
    .unwrap();
    let (l_start, l_map, l_truth) = (ll(&start), ll(&r.trace.map), ll(&truth));
    assert!(l_map > l_start + 100.0, "MAP {l_map} vs start {l_start}");
    assert!(
        l_map <= l_truth,
        "noise-free: nothing beats the truth ({l_map} > {l_truth})"
    );
    let worst = worst_rotation_deg(&r.estimate.camera_from_cam0, &truth);
    assert!(worst < 10.0, "worst camera {worst}°");
    // The trace records every iteration's samples, weights and errors.
    assert_eq!(r.trace.iterations.len(), 4);
    for it in &r.trace.iterations {
        assert_eq!(it.samples.len(), 256);
        assert!(it.mean_errors.is_some() && it.ess >= 1.0 && it.temperature >= 1.0);
        let refit: f64 = it.samples.iter().map(|s| s.refit_weight).sum();
        assert!((refit - 1.0).abs() < 1e-9, "refit weights sum to {refit}");
    }
    let best: Vec<f64> = r.trace.iterations.iter().map(|it| it.best_log_likelihood).collect();
    assert!(
        best.windows(2).all(|w| w[1] >= w[0]),
        "the best so far never gets worse: {best:?}"
    );
    assert!(r.trace.joints_volume.is_some() && !r.trace.volumes.is_empty());
}

#[test]
fn too_little_evidence_is_a_clear_failure() {
    let (mut scene, _) = scene(1);
    for view in &mut scene.frames[0].views {
        view[5..].iter_mut().for_each(|joint| *joint = None);
    }
    let err = run_pt(
        &scene.frames,
        &scene.cameras,
        None,
        None,
        &PtOptions::default(),
        &mut ChaCha8Rng::seed_from_u64(0),
    )
    .unwrap_err();
    assert!(
        matches!(err, EstimateError::TooLittleEvidence { got: 5, needed: 6 }),
        "{err}"
    );
    assert!(err.to_string().contains("too little evidence"));
}

#[test]
fn pt_is_bit_identical_whatever_the_thread_count() {
    let (scene, truth) = scene(2);
    // The default options (`pt`, then `pt-points`): 256 samples are split into more chunks
    // than 64 would be.
    let run = |threads: usize, options: &PtOptions| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let r = run_pt(
                &scene.frames,
                &scene.cameras,
                Some(&truth),
                None,
                options,
                &mut ChaCha8Rng::seed_from_u64(5),
            )
            .unwrap();
            serde_json::to_string(&r.trace).unwrap()
        })
    };
    // Odd and larger pools than this machine's two cores split the work in other places.
    for options in [PtOptions::default(), PtOptions::default().with_point_likelihood()] {
        let one = run(1, &options);
        for threads in [2, 3, 8] {
            assert!(
                one == run(threads, &options),
                "{:?}: the trace on {threads} threads differs from one thread's",
                options.likelihood
            );
        }
    }
}

#[test]
fn person_search_beats_eight_point_as_a_single_frame_start_on_the_real_demo() {
    use triscope::estimate::baselines::ransac8;
    use triscope::estimate::probtri::search::{person_search, SearchOptions};
    let (scene, truth) = demo();
    let focal: Vec<f64> = scene.cameras.iter().map(|c| c.intrinsics.mean_focal()).collect();
    let worst = |y: &[Isometry3<f64>]| worst_rotation_deg(y, &truth);
    let (mut search, mut eight) = (Vec::new(), Vec::new());
    for f in (0..100).step_by(10) {
        let frames = &scene.frames[f..f + 1];
        let mut rng = ChaCha8Rng::seed_from_u64(f as u64);
        let options = SearchOptions {
            candidates: 1,
            ..Default::default()
        };
        let found = person_search(frames, &scene.cameras, &options, &mut rng);
        search.push(found.first().map_or(180.0, |y| worst(y)));
        eight
            .push(ransac8(frames, &focal, &Default::default(), &mut rng).map_or(180.0, |e| worst(&e.camera_from_cam0)));
    }
    let (s, e) = (triscope::eval::median(&search), triscope::eval::median(&eight));
    assert!(
        s < 45.0 && s < e,
        "median worst-camera error: search {s}°, eight-point {e}°"
    );
}

#[test]
fn the_stage_times_account_for_the_run_and_stay_out_of_the_trace() {
    let (scene, truth) = scene(1);
    let options = PtOptions::default().with_point_likelihood();
    let run = || {
        let started = std::time::Instant::now();
        let result = run_pt(
            &scene.frames[0..1],
            &scene.cameras,
            Some(&truth),
            None,
            &options,
            &mut ChaCha8Rng::seed_from_u64(3),
        )
        .unwrap();
        (started.elapsed().as_secs_f64(), result)
    };
    let (elapsed, first) = run();
    let s = first.stages;
    for (name, seconds) in [
        ("start", s.start),
        ("drawing", s.drawing),
        ("likelihood", s.likelihood),
        ("densities", s.densities),
        ("refit", s.refit),
        ("readout", s.readout),
    ] {
        assert!(seconds.is_finite() && seconds >= 0.0, "{name}: {seconds} s");
    }
    // The search start and 4 × 256 likelihoods take measurable time.
    assert!(s.start > 0.0 && s.likelihood > 0.0, "{s:?}");
    // The stages cover the run, and nothing outside it.
    assert!(
        s.total() <= elapsed && s.total() > 0.9 * elapsed,
        "stages {:.6} s of a {elapsed:.6} s run",
        s.total()
    );
    // A second run's clock differs; its trace must not.
    let (_, second) = run();
    assert_eq!(
        serde_json::to_string(&first.trace).unwrap(),
        serde_json::to_string(&second.trace).unwrap()
    );
}

#[test]
fn pt_points_recovers_noise_free_cameras_per_frame() {
    let (scene, truth) = scene(4);
    let options = PtOptions::default().with_point_likelihood();
    for f in 0..4 {
        let r = run_pt(
            &scene.frames[f..f + 1],
            &scene.cameras,
            Some(&truth),
            None,
            &options,
            &mut ChaCha8Rng::seed_from_u64(f as u64),
        )
        .unwrap();
        let worst = worst_rotation_deg(&r.estimate.camera_from_cam0, &truth);
        assert!(worst < 0.1, "frame {f}: worst camera {worst}°");
    }
}

#[test]
fn pt_recovers_noise_free_cameras_and_its_volume_readout_the_joints() {
    let (scene, truth) = scene(3);
    let gauge = Gauge::from_poses(scene.camera_from_world.as_ref().unwrap()).unwrap();
    for f in 0..3 {
        let r = run_pt(
            &scene.frames[f..f + 1],
            &scene.cameras,
            Some(&truth),
            None,
            &PtOptions::default(),
            &mut ChaCha8Rng::seed_from_u64(f as u64),
        )
        .unwrap();
        let worst = worst_rotation_deg(&r.estimate.camera_from_cam0, &truth);
        assert!(worst < 0.1, "frame {f}: worst camera {worst}°");
        let reference = scene.frames[f].joints_world.unwrap();
        let volume = &r.trace.joints_volume.as_ref().unwrap()[0];
        for (j, (v, t)) in volume.iter().zip(&reference).enumerate() {
            let (Some(v), Some(t)) = (v, t) else { continue };
            // Normalised units: camera 1 is one unit from camera 0 (≈ 6 m here), so 1e-3 ≈ 6 mm.
            let e = (v - gauge.normalize_point(t)).norm();
            assert!(e < 1e-3, "frame {f} joint {j}: volume readout {e} off");
        }
    }
}

#[test]
fn bundle_adjusted_uniform_draws_find_the_demo_cameras_where_sampling_alone_does_not() {
    use triscope::estimate::probtri::Init;
    let (scene, truth) = demo();
    let worst = |init: Init| {
        let options = PtOptions {
            init,
            ..PtOptions::default().with_point_likelihood()
        };
        let r = run_pt(
            &scene.frames,
            &scene.cameras,
            None,
            None,
            &options,
            &mut ChaCha8Rng::seed_from_u64(0),
        )
        .unwrap();
        worst_rotation_deg(&r.estimate.camera_from_cam0, &truth)
    };
    // All 100 frames: bundle adjustment from the ground truth ends 1.81° from it on its worst
    // camera (the data's floor), so 2.5° is the floor's neighbourhood.
    let (refined, sampled) = (worst(Init::UniformBa), worst(Init::Uniform));
    assert!(
        refined < 2.5 && sampled > 20.0,
        "worst camera: uniform-ba {refined}°, uniform {sampled}°"
    );
}

/// The paper's mixture over all 100 frames of the demo answers with its eight-point + PnP start
/// (4–10° off, or a mirror); with that start refined by bundle adjustment (`mixture-ba`) it ends
/// at the data's floor, even where the eight-point estimate puts the person behind a camera
/// (seed 11 here): the alternatives of a masked start are tried, and those of their best.
#[test]
fn the_papers_mixture_with_its_start_bundle_adjusted_finds_the_demo_cameras() {
    use triscope::estimate::probtri::Init;
    let (scene, truth) = demo();
    let run = |init: Init, seed: u64| {
        let options = PtOptions {
            init,
            ..PtOptions::default().with_point_likelihood()
        };
        run_pt(
            &scene.frames,
            &scene.cameras,
            None,
            None,
            &options,
            &mut ChaCha8Rng::seed_from_u64(seed),
        )
        .unwrap()
    };
    let paper = run(Init::Mixture, 0);
    let paper_worst = worst_rotation_deg(&paper.estimate.camera_from_cam0, &truth);
    assert!(paper_worst > 3.0, "the paper's mixture: {paper_worst}°");
    for seed in [0, 11] {
        let refined = run(Init::MixtureBa, seed);
        let worst = worst_rotation_deg(&refined.estimate.camera_from_cam0, &truth);
        // The floor (bundle adjustment from the ground truth) is 1.81° on its worst camera.
        assert!(worst < 2.5, "seed {seed}: mixture-ba {worst}°");
        let sources: Vec<&str> = refined
            .trace
            .start_candidates
            .iter()
            .map(|c| c.source.as_str())
            .collect();
        assert_eq!(sources[..2], ["eight-point", "mirror"], "seed {seed}: {sources:?}");
        if seed == 11 {
            assert_eq!(
                refined.trace.start_candidates[0].log_likelihood,
                f64::NEG_INFINITY,
                "seed 11's eight-point start is masked: {sources:?}"
            );
        }
    }
}

#[test]
fn pt_over_twenty_frames_of_the_demo_meets_five_degrees_with_the_default_likelihood() {
    use triscope::estimate::Method;
    use triscope::eval::{evaluate, EvalOptions, Window};
    let (scene, _) = demo();
    // `triscope eval --methods pt --window 20 --seed 1`: a seed at which the previous shape of
    // the product likelihood (σ 1.5 cells, cube 0.05 × height, 6³) missed the goal (5.54°).
    let report = evaluate(
        &scene,
        &EvalOptions::new(vec![Method::Pt], Window::Frames(20), 1),
        &|| {},
    );
    let pt = &report.methods[0];
    assert_eq!((pt.estimates, pt.failures), (5, 0), "{:?}", pt.notes);
    assert!(
        pt.worst_rot_err_deg_median <= 5.0,
        "median worst camera over 20-frame windows: {}°",
        pt.worst_rot_err_deg_median
    );
}

#[test]
fn a_sample_volume_computed_from_the_trace_is_the_one_the_run_recorded() {
    let (scene, truth) = scene_with(&SyntheticOptions {
        seed: 4,
        ..SyntheticOptions::noisy(2, 4.0, 0.0)
    });
    let options = PtOptions {
        record_sample_volumes: true,
        ..PtOptions::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let trace = run_pt(&scene.frames, &scene.cameras, Some(&truth), None, &options, &mut rng)
        .unwrap()
        .trace;
    let recorded: Vec<_> = trace.volumes.iter().filter(|v| v.sample.is_some()).collect();
    // Each iteration's best so far, once, named by where it was drawn.
    let mut bests: Vec<&Vec<Isometry3<f64>>> = trace.iterations.iter().map(|it| &it.best).collect();
    bests.dedup();
    assert_eq!(recorded.len(), bests.len());
    for (r, best) in recorded.iter().zip(bests) {
        let (i, s) = r.sample.unwrap();
        assert_eq!(
            &trace.iterations[i].samples[s].poses, best,
            "the record names its sample"
        );
    }
    for r in &recorded {
        let (i, s) = r.sample.unwrap();
        let computed = triscope::analysis::sample_volume(&scene.frames[0], &scene.cameras, None, &trace, i, s)
            .expect("a recorded sample of a heatmap likelihood has a volume");
        assert_eq!(&computed, *r, "iteration {i}, sample {s}");
    }
    // The least likely sample of the last iteration has another volume than the best's.
    let last = trace.iterations.len() - 1;
    let best_record = recorded.last().unwrap();
    let best = best_record.sample.unwrap();
    let worst = (0..trace.iterations[last].samples.len())
        .filter(|&s| trace.iterations[last].samples[s].log_likelihood.is_finite())
        .min_by(|&a, &b| {
            let l = |s: usize| trace.iterations[last].samples[s].log_likelihood;
            l(a).total_cmp(&l(b))
        })
        .unwrap();
    assert_ne!((last, worst), best);
    let other = triscope::analysis::sample_volume(&scene.frames[0], &scene.cameras, None, &trace, last, worst).unwrap();
    assert_ne!(other.joints, best_record.joints);
    // Out of range, or a likelihood without heatmaps: no volume.
    assert!(triscope::analysis::sample_volume(&scene.frames[0], &scene.cameras, None, &trace, last + 1, 0).is_none());
    let points = run_pt(
        &scene.frames,
        &scene.cameras,
        None,
        None,
        &options.with_point_likelihood(),
        &mut ChaCha8Rng::seed_from_u64(3),
    )
    .unwrap()
    .trace;
    assert!(triscope::analysis::sample_volume(&scene.frames[0], &scene.cameras, None, &points, 0, 0).is_none());
}

#[test]
fn the_trace_records_the_start_candidates_and_the_centre_is_their_best() {
    use triscope::estimate::probtri::Init;
    let (scene, _) = scene_with(&SyntheticOptions {
        seed: 4,
        ..SyntheticOptions::noisy(1, 4.0, 0.05)
    });
    for init in [Init::Search, Init::UniformBa, Init::MixtureBa, Init::Mixture] {
        let options = PtOptions {
            init,
            ..PtOptions::default().with_point_likelihood()
        };
        let trace = run_pt(
            &scene.frames,
            &scene.cameras,
            None,
            None,
            &options,
            &mut ChaCha8Rng::seed_from_u64(1),
        )
        .unwrap()
        .trace;
        let candidates = &trace.start_candidates;
        let sources: Vec<&str> = candidates.iter().map(|c| c.source.as_str()).collect();
        // The starts, then the alternatives to the best of them: its mirror, then resected cameras.
        let alternatives_follow = |starts: usize| {
            sources[starts] == "mirror"
                && sources[starts + 1..]
                    .iter()
                    .all(|s| (2..=4).any(|k| *s == format!("camera {k} resected")))
        };
        match init {
            Init::Search => {
                assert_eq!(sources[..2], ["search", "eight-point"], "{init:?}");
                assert!(alternatives_follow(2), "{init:?}: {sources:?}");
            }
            Init::UniformBa => {
                let starts = sources.iter().take_while(|s| **s == "uniform prior").count();
                assert!(starts > 0 && alternatives_follow(starts), "{init:?}: {sources:?}");
            }
            // On this one noisy frame the eight-point RANSAC finds nothing in front of camera 2:
            // no candidate, the broad prior (the demo's test covers the candidates).
            Init::MixtureBa if sources.is_empty() => {
                let note = trace.closed_form_note.clone().unwrap_or_default();
                assert!(note.contains("closed-form estimate failed"), "{note}");
                continue;
            }
            Init::MixtureBa => {
                assert_eq!(sources[0], "eight-point", "{init:?}");
                assert!(alternatives_follow(1), "{init:?}: {sources:?}");
            }
            _ => {
                assert!(candidates.is_empty(), "{init:?}: {sources:?}");
                continue;
            }
        }
        // The initial proposal is centred on the best of them, and each score is the run's
        // likelihood of those poses.
        let evidence = Evidence::new(&scene.frames, &scene.cameras, &options.likelihood, None);
        for c in candidates {
            assert_eq!(
                c.log_likelihood,
                log_likelihood(&evidence, &c.poses, &options.likelihood)
            );
        }
        let best = candidates
            .iter()
            .filter(|c| c.log_likelihood.is_finite())
            .max_by(|a, b| a.log_likelihood.total_cmp(&b.log_likelihood))
            .unwrap();
        assert_eq!(trace.closed_form.as_ref(), Some(&best.poses), "{init:?}");
    }
}
