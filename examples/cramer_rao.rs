//! How small can a window's camera rotation error be on a synthetic scene? The Cramér–Rao
//! bound, beside what the estimators reach.
//!
//! For each window of `triscope eval --synthetic PRESET --window W` this builds the Fisher
//! information of the camera parameters at the true cameras and joints: the Gauss–Newton
//! information `Σ JᵀJ / σ²` of every inlier observation (joints marginalised by the Schur
//! complement, `bundle_adjust` at the truth with zero iterations), where `σ` is the noise of
//! the scene's generator (`--noise-px` times a factor uniform on 0.5…1.5, so `1/σ²` averages
//! `(4/3) / noise²`, `NoiseModel::mean_precision_px2`) in each camera's normalised units. Its inverse bounds the covariance of
//! any unbiased estimator that also knew which observations are outliers and how noisy each
//! one is. The expected rotation error of each camera under that Gaussian (the mean length of
//! its rotation vector, by seeded Monte Carlo) is printed beside `ba-gt`'s, `pt`'s and
//! `pt-points`' measured errors on the same windows (the same runs as `triscope eval`).
//!
//! Outliers are recognised by their distance from the true projection (> 30 px; the
//! generator moves an outlier 60–250 px, and Gaussian noise of σ ≤ 1.5 × 4 px reaches 30 px
//! with probability ~10⁻⁵).
//!
//! With `--dataset DIR` (a Pose2Sim folder with its calibration) the same is done at the
//! calibration's cameras and the reference joints (triangulated with them), each camera's σ
//! taken from its detections' median distance to the reference's projection and outliers
//! beyond 3σ. Real detection errors are neither independent nor Gaussian, so there the bound
//! says only how much of an estimator's distance from the calibration chance alone explains.
//!
//! `cargo run --release --example cramer_rao [-- --frames 50 --window 20 --noise-px 4 --outliers 0.05]`
//! `cargo run --release --example cramer_rao -- --dataset assets/pose2sim-balancing --frames 100 --window 100`

use clap::Parser;
use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use triscope::estimate::bundle::{bundle_adjust, camera_block, BundleOptions, Robust};
use triscope::estimate::Method;
use triscope::eval::{run_methods, EvalOptions, Window};
use triscope::geometry::align::normalize_poses;
use triscope::geometry::metrics::camera_errors;
use triscope::scene::synthetic::{generate, Motion, NoiseModel, Preset, SyntheticOptions};
use triscope::scene::{Skeleton3, JOINT_COUNT};

#[derive(Parser)]
struct Args {
    #[arg(long, value_enum, default_value = "h36m")]
    preset: Preset,
    #[arg(long, default_value_t = 50)]
    frames: usize,
    #[arg(long, default_value_t = 20)]
    window: usize,
    #[arg(long, default_value_t = 4.0)]
    noise_px: f64,
    #[arg(long, default_value_t = 0.05)]
    outliers: f64,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also run `pt` and `pt-points` (slower) beside `ba-gt`.
    #[arg(long)]
    with_pt: bool,
    /// A Pose2Sim dataset with its calibration instead of a synthetic scene (the bundled demo:
    /// `assets/pose2sim-balancing`); `--frames` then caps its frames.
    #[arg(long)]
    dataset: Option<std::path::PathBuf>,
}

/// Mean length of `ω ~ N(0, Σ)` in degrees, from `draws` seeded draws.
fn expected_angle_deg(covariance: &Matrix3<f64>, draws: usize, rng: &mut ChaCha8Rng) -> Option<f64> {
    let l = covariance.cholesky()?.l();
    let total: f64 = (0..draws)
        .map(|_| {
            let z = Vector3::from_fn(|_, _| StandardNormal.sample(&mut *rng));
            (l * z).norm()
        })
        .sum();
    Some((total / draws as f64).to_degrees())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    if args.window == 0 || args.frames == 0 {
        return Err("--frames and --window must be at least 1".into());
    }
    let noise_model = NoiseModel::pixels(args.noise_px, args.outliers);
    let mut scene = match &args.dataset {
        Some(dir) => triscope::scene::io::dataset::load_pose2sim(dir)?,
        None => generate(&SyntheticOptions {
            preset: args.preset,
            cameras: None,
            frames: args.frames,
            seed: args.seed,
            noise: noise_model,
            motion: Motion::Walk,
        })?,
    };
    if scene.frames.len() > args.frames {
        scene.select_frames(0..args.frames);
    }
    let frame_count = scene.frames.len();
    let world = scene
        .camera_from_world
        .as_ref()
        .ok_or("the scene has no ground-truth calibration")?
        .clone();
    let (truth, gauge) = normalize_poses(&world)?;
    // Per camera: 1/σ² (px⁻²) and the distance from the reference's projection beyond which
    // an observation counts as an outlier.
    let noise: Vec<(f64, f64)> = match &args.dataset {
        // The generator's σ varies about `noise_px`: 1/σ² on average.
        None => vec![(noise_model.mean_precision_px2(), 30.0); scene.cameras.len()],
        // Real detections: σ from the median distance to the reference's projection (for 2D
        // Gaussian noise the median is 1.177 σ), outliers beyond 3 σ.
        Some(_) => (0..scene.cameras.len())
            .map(|c| {
                let (camera, pose) = (&scene.cameras[c], &world[c]);
                let mut distances: Vec<f64> = scene
                    .frames
                    .iter()
                    .filter_map(|f| Some((f.joints_world?, &f.views[c])))
                    .flat_map(|(joints, view)| {
                        (0..JOINT_COUNT).filter_map(move |j| {
                            let pixel = camera.project_to_pixel(pose, &joints[j]?)?;
                            Some((pixel - view[j]?.pixel).norm())
                        })
                    })
                    .collect();
                distances.sort_by(f64::total_cmp);
                let sigma = distances.get(distances.len() / 2).copied().unwrap_or(f64::NAN) / 1.1774;
                (1.0 / (sigma * sigma), 3.0 * sigma)
            })
            .collect(),
    };

    let mut methods = vec![Method::BaGt];
    if args.with_pt {
        methods.extend([Method::Pt, Method::PtPoints]);
    }
    let options = EvalOptions::new(methods.clone(), Window::Frames(args.window), args.seed);
    let runs = run_methods(&scene, &options, &|| {});

    let k = scene.cameras.len();
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    match &args.dataset {
        None => println!(
            "{:?}, {frame_count} frames in windows of {}, {} px noise, {} outliers: rotation error (°) per camera 2..{k}\n",
            args.preset, args.window, args.noise_px, args.outliers
        ),
        Some(dir) => println!(
            "{}, {frame_count} frames in windows of {}, noise σ per camera {} px (from the median distance to the reference): rotation error (°) per camera 2..{k}\n",
            dir.display(),
            args.window,
            noise
                .iter()
                .map(|(information, _)| format!("{:.1}", information.sqrt().recip()))
                .collect::<Vec<_>>()
                .join(" / ")
        ),
    }
    let mut bound_sum = vec![0.0; k];
    let mut measured_sum = vec![vec![0.0; k]; methods.len()];
    let starts: Vec<usize> = (0..frame_count).step_by(args.window).collect();
    for (w, &start) in starts.iter().enumerate() {
        let end = (start + args.window).min(frame_count);
        // Inliers only, each weighted by its Fisher information in normalised units (f²/σ²).
        let mut frames = scene.frames[start..end].to_vec();
        let mut joints: Vec<Skeleton3> = Vec::with_capacity(frames.len());
        let mut inliers = 0usize;
        for frame in &mut frames {
            let Some(world_joints) = frame.joints_world else {
                joints.push([None; JOINT_COUNT]);
                continue;
            };
            for (c, view) in frame.views.iter_mut().enumerate() {
                let camera = &scene.cameras[c];
                let focal = camera.intrinsics.mean_focal();
                let (information_per_px2, outlier_px) = noise[c];
                for j in 0..JOINT_COUNT {
                    let (Some(o), Some(p)) = (view[j].as_mut(), world_joints[j]) else {
                        continue;
                    };
                    let keep = camera
                        .project_to_pixel(&world[c], &p)
                        .is_some_and(|pixel| (pixel - o.pixel).norm() <= outlier_px);
                    if keep {
                        o.confidence = focal * focal * information_per_px2;
                        inliers += 1;
                    } else {
                        view[j] = None;
                    }
                }
            }
            joints.push(world_joints.map(|p| p.map(|p| gauge.normalize_point(&p))));
        }
        let at_truth = bundle_adjust(
            &frames,
            &truth,
            &joints,
            &BundleOptions {
                max_iterations: 0,
                robust: Robust::None,
                robust_scale: 1.0,
                ..BundleOptions::default()
            },
        );
        let covariance = at_truth
            .camera_information
            .and_then(|info| info.try_inverse())
            .ok_or("the window's information is singular")?;
        print!("frames {start}:{end} ({inliers} inlier observations)\n  bound    ");
        for (c, sum) in bound_sum.iter_mut().enumerate().skip(1) {
            // Each block starts with the camera's rotation ω.
            let (offset, _) = camera_block(c);
            let block: Matrix3<f64> = covariance.fixed_view::<3, 3>(offset, offset).into_owned();
            let angle =
                expected_angle_deg(&block, 4000, &mut rng).ok_or("a rotation block is not positive definite")?;
            *sum += angle;
            print!(" {angle:.3}");
        }
        println!();
        for (m, method) in methods.iter().enumerate() {
            print!("  {:<9}", method.name());
            match &runs[m][w].result {
                Ok(estimate) => {
                    // (camera_errors starts at camera 1: camera 0 is the reference.)
                    for (c, e) in camera_errors(&estimate.camera_from_cam0, &truth).iter().enumerate() {
                        measured_sum[m][c + 1] += e.rot_err_deg;
                        print!(" {:.3}", e.rot_err_deg);
                    }
                    println!();
                }
                Err(e) => println!(" failed: {e}"),
            }
        }
    }
    let n = starts.len() as f64;
    let mean = |v: &[f64]| v[1..].iter().sum::<f64>() / (k - 1) as f64 / n;
    println!("\nmean over cameras and windows: bound {:.3}°", mean(&bound_sum));
    for (m, method) in methods.iter().enumerate() {
        println!(
            "                               {} {:.3}°",
            method.name(),
            mean(&measured_sum[m])
        );
    }
    Ok(())
}
