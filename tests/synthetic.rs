//! The baselines on seeded synthetic scenes.

use triscope::estimate::Method;
use triscope::eval::{evaluate, EvalOptions, Window};
use triscope::scene::synthetic::{generate, Motion, NoiseModel, Preset, SyntheticOptions};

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
    let scene = generate(&SyntheticOptions {
        frames: 20,
        noise: NoiseModel {
            noise_px: 2.0,
            ..Default::default()
        },
        ..Default::default()
    })
    .unwrap();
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
    let scene = generate(&SyntheticOptions {
        frames: 12,
        noise: NoiseModel {
            noise_px: 3.0,
            outliers: 0.05,
            ..Default::default()
        },
        ..Default::default()
    })
    .unwrap();
    let opts = options(&[Method::Ransac8, Method::BaRansac, Method::Ba], Window::Frames(3));
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut report = pool.install(|| evaluate(&scene, &opts, &|| {}));
        for m in &mut report.methods {
            m.seconds = 0.0;
        }
        serde_json::to_string(&report).unwrap()
    };
    assert_eq!(run(1), run(2));
}

/// A method's answer does not depend on which other methods are evaluated beside it.
#[test]
fn a_methods_result_does_not_depend_on_the_others_listed() {
    use triscope::estimate::Method;
    use triscope::eval::{evaluate, EvalOptions, Window};
    let scene = triscope::scene::synthetic::generate(&triscope::scene::synthetic::SyntheticOptions {
        frames: 2,
        noise: triscope::scene::synthetic::NoiseModel {
            noise_px: 4.0,
            outliers: 0.05,
            ..Default::default()
        },
        ..Default::default()
    })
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
