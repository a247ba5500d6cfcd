//! How flat is the top of `pt`'s likelihood over the bundled demo's whole clip?
//!
//! Runs `triscope eval --methods pt --window all --seed S` (the same runs, through the
//! library) for several seeds, then climbs the likelihood from each answer by a seeded
//! (1+1) evolution strategy on all camera parameters, and prints each answer's and each
//! climb's rotation errors against the ground truth with their log-likelihoods. If the climbs
//! end at one point the seeds' spread is Monte Carlo noise; if they end level but apart, the
//! likelihood itself cannot tell those cameras apart.
//!
//! `cargo run --release --example likelihood_ridge [-- --likelihood points --seeds 4 --frames 40:60]`

use clap::Parser;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use triscope::estimate::probtri::likelihood::{log_likelihood, Evidence, LikelihoodKind};
use triscope::estimate::Method;
use triscope::eval::{run_methods, EvalOptions, Window};
use triscope::geometry::align::normalize_poses;
use triscope::geometry::metrics::camera_errors;

#[derive(Parser)]
struct Args {
    /// Seeds 0..N of the `pt` runs.
    #[arg(long, default_value_t = 8)]
    seeds: u64,
    /// `product` runs `pt`, `points` runs `pt-points`.
    #[arg(long, default_value = "product")]
    likelihood: String,
    /// Likelihood evaluations per climb.
    #[arg(long, default_value_t = 3000)]
    evaluations: usize,
    #[arg(long, default_value = "assets/pose2sim-balancing")]
    dataset: std::path::PathBuf,
    /// Frames `A:B` (B exclusive) of the dataset instead of all.
    #[arg(long)]
    frames: Option<String>,
}

/// `y` with camera `1 + i / 6`'s parameter `i % 6` moved by `step`: a rotation about a
/// camera axis (radians) or a translation (normalised units; camera 1 kept at ‖t‖ = 1).
fn moved(y: &mut [Isometry3<f64>], i: usize, step: f64) {
    let (k, c) = (1 + i / 6, i % 6);
    if c < 3 {
        let mut axis = Vector3::zeros();
        axis[c] = step;
        y[k].rotation = UnitQuaternion::from_scaled_axis(axis) * y[k].rotation;
    } else {
        y[k].translation.vector[c - 3] += step;
        if k == 1 {
            y[1].translation.vector = y[1].translation.vector.normalize();
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let mut scene = triscope::scene::io::dataset::load_pose2sim(&args.dataset)?;
    if let Some(text) = &args.frames {
        let (a, b) = text.split_once(':').ok_or("--frames must be A:B")?;
        let range = a.parse::<usize>()?..b.parse::<usize>()?;
        if range.is_empty() || range.end > scene.frames.len() {
            return Err(format!("--frames {text}: the dataset has {} frames", scene.frames.len()).into());
        }
        scene.select_frames(range);
    }
    let truth = scene
        .camera_from_world
        .as_ref()
        .ok_or("the dataset has no ground-truth calibration")?;
    let (truth, _) = normalize_poses(truth)?;
    let (method, kind) = match args.likelihood.as_str() {
        "product" => (Method::Pt, LikelihoodKind::Product),
        "points" => (Method::PtPoints, LikelihoodKind::Points),
        other => return Err(format!("--likelihood must be product or points, got {other:?}").into()),
    };
    let mut options = EvalOptions::new(vec![method], Window::All, 0);
    options.pt.likelihood.kind = kind;
    let evidence = Evidence::new(&scene.frames, &scene.cameras, &options.pt.likelihood, None);
    let score = |y: &[Isometry3<f64>]| log_likelihood(&evidence, y, &options.pt.likelihood);
    let errors = |y: &[Isometry3<f64>]| {
        camera_errors(y, &truth)
            .iter()
            .map(|e| format!("{:.2}", e.rot_err_deg))
            .collect::<Vec<_>>()
            .join("/")
    };
    println!(
        "{} over {} frames; cameras 2/3/4 rotation error (°), log-likelihood\n",
        args.likelihood,
        scene.frames.len()
    );
    println!("ground truth: {:.1}", score(&truth));
    for seed in 0..args.seeds {
        options.seed = seed;
        let result = run_methods(&scene, &options, &|| {});
        let answer = match &result[0][0].result {
            Ok(estimate) => estimate.camera_from_cam0.clone(),
            Err(e) => {
                println!("seed {seed}: {e}");
                continue;
            }
        };
        let answer_l = score(&answer);
        let (mut best, mut best_l) = (answer.clone(), answer_l);
        // (1+1)-ES with the 1/5 success rule; σ in degrees (rotations) and 1/100 units.
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut sigma = 0.05f64;
        let parameters = 6 * (best.len() - 1);
        for _ in 0..args.evaluations {
            let mut trial = best.clone();
            for i in 0..parameters {
                let z: f64 = StandardNormal.sample(&mut rng);
                let unit = if i % 6 < 3 { sigma.to_radians() } else { sigma * 0.01 };
                moved(&mut trial, i, unit * z);
            }
            let l = score(&trial);
            if l > best_l {
                (best, best_l) = (trial, l);
                sigma *= 1.5;
            } else {
                sigma *= 0.9;
            }
            sigma = sigma.clamp(0.002, 0.5);
        }
        println!(
            "seed {seed}: answer {} ({answer_l:.1})  climbed {} ({best_l:.1})",
            errors(&answer),
            errors(&best)
        );
    }
    Ok(())
}
