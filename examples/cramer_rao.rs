//! How small can a window's camera rotation error be on a synthetic scene? The Cramér–Rao
//! bound, beside what the estimators reach.
//!
//! For each window of `triscope eval --synthetic PRESET --window W` this builds the Fisher
//! information of the camera parameters at the true cameras and joints: the Gauss–Newton
//! information `Σ JᵀJ / σ²` of every inlier observation (joints marginalised by the Schur
//! complement, `bundle_adjust` at the truth with zero iterations), where `σ` is the noise of
//! the scene's generator (`--noise-px` times a factor uniform on 0.5…1.5, so `1/σ²` averages
//! `(4/3) / noise²`) in each camera's normalised units. Its inverse bounds the covariance of
//! any unbiased estimator that also knew which observations are outliers and how noisy each
//! one is. The expected rotation error of each camera under that Gaussian (the mean length of
//! its rotation vector, by seeded Monte Carlo) is printed beside `ba-gt`'s, `pt`'s and
//! `pt-points`' measured errors on the same windows (the same runs as `triscope eval`).
//!
//! Outliers are recognised by their distance from the true projection (> 30 px; the
//! generator moves an outlier 60–250 px, and Gaussian noise of σ ≤ 1.5 × 4 px reaches 30 px
//! with probability ~10⁻⁵).
//!
//! `cargo run --release --example cramer_rao [-- --frames 50 --window 20 --noise-px 4 --outliers 0.05]`

use clap::Parser;
use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use triscope::estimate::bundle::{bundle_adjust, BundleOptions, Robust};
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
    let scene = generate(&SyntheticOptions {
        preset: args.preset,
        cameras: None,
        frames: args.frames,
        seed: args.seed,
        noise: NoiseModel {
            noise_px: args.noise_px,
            outliers: args.outliers,
            missing: 0.0,
            swaps: 0.0,
        },
        motion: Motion::Walk,
    })?;
    let world = scene
        .camera_from_world
        .as_ref()
        .ok_or("a synthetic scene has its cameras")?;
    let (truth, gauge) = normalize_poses(world)?;
    // 1/σ² averaged over the generator's σ = noise · U(0.5, 1.5): (4/3) / noise².
    let information_per_px2 = 4.0 / 3.0 / (args.noise_px * args.noise_px);

    let mut methods = vec![Method::BaGt];
    if args.with_pt {
        methods.extend([Method::Pt, Method::PtPoints]);
    }
    let options = EvalOptions::new(methods.clone(), Window::Frames(args.window), args.seed);
    let runs = run_methods(&scene, &options, &|| {});

    let k = scene.cameras.len();
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    println!(
        "{:?}, {} frames in windows of {}, {} px noise, {} outliers: rotation error (°) per camera 2..{k}\n",
        args.preset, args.frames, args.window, args.noise_px, args.outliers
    );
    let mut bound_sum = vec![0.0; k];
    let mut measured_sum = vec![vec![0.0; k]; methods.len()];
    let starts: Vec<usize> = (0..args.frames).step_by(args.window).collect();
    for (w, &start) in starts.iter().enumerate() {
        let end = (start + args.window).min(args.frames);
        // Inliers only, each weighted by its Fisher information in normalised units (f²/σ²).
        let mut frames = scene.frames[start..end].to_vec();
        let mut joints: Vec<Skeleton3> = Vec::with_capacity(frames.len());
        let mut inliers = 0usize;
        for frame in &mut frames {
            let world_joints = frame.joints_world.ok_or("a synthetic frame has its joints")?;
            for (c, view) in frame.views.iter_mut().enumerate() {
                let camera = &scene.cameras[c];
                let focal = camera.intrinsics.mean_focal();
                for j in 0..JOINT_COUNT {
                    let (Some(o), Some(p)) = (view[j].as_mut(), world_joints[j]) else {
                        continue;
                    };
                    let keep = camera
                        .project_to_pixel(&world[c], &p)
                        .is_some_and(|pixel| (pixel - o.pixel).norm() <= 30.0);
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
            },
        );
        let covariance = at_truth
            .camera_information
            .and_then(|info| info.try_inverse())
            .ok_or("the window's information is singular")?;
        print!("frames {start}:{end} ({inliers} inlier observations)\n  bound    ");
        for (c, sum) in bound_sum.iter_mut().enumerate().skip(1) {
            // bundle_adjust's parametrisation: camera 1's (ω, δ₁, δ₂), then (ω, δ) per camera.
            let offset = if c == 1 { 0 } else { 5 + 6 * (c - 2) };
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
