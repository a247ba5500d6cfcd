//! `triscope bench`: medians of wall time of Probabilistic Triangulation runs, and how they
//! grow with the sample count M, the camera count K and the cube size. Not a test: numbers
//! depend on the machine.

use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::estimate::probtri::likelihood::{log_likelihoods, Evidence, LikelihoodKind, LikelihoodOptions};
use crate::estimate::probtri::proposal::{Hypothesis, Proposal};
use crate::estimate::probtri::{run_pt, Init, ProposalKind, PtOptions, StageTimes};
use crate::eval::median;
use crate::geometry::align::normalize_poses;
use crate::scene::synthetic::{generate, NoiseModel, SyntheticOptions};
use crate::scene::Scene;

fn scene(cameras: usize, frames: usize) -> Scene {
    generate(&SyntheticOptions {
        cameras: Some(cameras),
        frames,
        noise: NoiseModel::pixels(4.0, 0.0),
        ..Default::default()
    })
    .expect("the bench scene parameters are valid")
}

/// Median seconds of `repeats` runs of PT on `scene`'s frames `frames` (one window).
pub fn time_pt(scene: &Scene, frames: std::ops::Range<usize>, options: &PtOptions, repeats: usize) -> f64 {
    time_pt_by_stage(scene, frames, options, repeats).0
}

/// [`time_pt`] and, of the same runs, the median of each stage ([`StageTimes`]; the medians of
/// the parts need not add up to the median of the whole).
pub fn time_pt_by_stage(
    scene: &Scene,
    frames: std::ops::Range<usize>,
    options: &PtOptions,
    repeats: usize,
) -> (f64, StageTimes) {
    let runs: Vec<(f64, StageTimes)> = (0..repeats)
        .map(|r| {
            let mut rng = ChaCha8Rng::seed_from_u64(r as u64);
            let start = Instant::now();
            let stages = run_pt(
                &scene.frames[frames.clone()],
                &scene.cameras,
                None,
                None,
                options,
                &mut rng,
            )
            .map(|r| r.stages)
            .unwrap_or_default();
            (start.elapsed().as_secs_f64(), stages)
        })
        .collect();
    let stages = StageTimes::from_stages(|stage| median(&runs.iter().map(|(_, s)| stage(s)).collect::<Vec<_>>()));
    (median(&runs.iter().map(|(t, _)| *t).collect::<Vec<_>>()), stages)
}

/// One line of stage medians in milliseconds.
fn stages_line(name: &str, s: &StageTimes) -> String {
    let stages: Vec<String> = s
        .named()
        .iter()
        .map(|(stage, seconds)| format!("{stage} {:.2}", 1e3 * seconds))
        .collect();
    format!("  {name:9} by stage (medians, ms): {}\n", stages.join(", "))
}

/// The processor, as Linux names it: the machine under a virtual one can change between days,
/// and timings are comparable only on the same one.
fn cpu_description() -> String {
    let Ok(text) = std::fs::read_to_string("/proc/cpuinfo") else {
        return "CPU not known (no /proc/cpuinfo)".to_string();
    };
    let field = |key: &str| {
        text.lines()
            .find(|l| l.split(':').next().is_some_and(|k| k.trim() == key))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
            .unwrap_or_else(|| "?".to_string())
    };
    let avx512 = field("flags").split_whitespace().any(|f| f == "avx512f");
    format!(
        "CPU {} (family {}, model {}, {} MHz, {}AVX-512)",
        field("model name"),
        field("cpu family"),
        field("model"),
        field("cpu MHz"),
        if avx512 { "" } else { "no " }
    )
}

/// Runs the benchmark and returns its report as text; `headline` stops after the one-frame and
/// whole-clip timings.
pub fn run(repeats: usize, headline: bool) -> String {
    let mut out = String::new();
    let threads = rayon::current_num_threads();
    out += &format!(
        "Probabilistic Triangulation, synthetic h36m (4 px noise), median of {repeats} run{}, {threads} thread{}, {} build of the hot loops\n{}\n\n",
        crate::estimate::plural(repeats),
        crate::estimate::plural(threads),
        crate::estimate::probtri::likelihood::hot_loop_build(),
        cpu_description()
    );
    let four = scene(4, 100);
    let pt = PtOptions::default();
    let points = pt.with_point_likelihood();
    let (pt_time, pt_stages) = time_pt_by_stage(&four, 0..1, &pt, repeats);
    let (points_time, points_stages) = time_pt_by_stage(&four, 0..1, &points, repeats);
    out += &format!(
        "one frame, K = 4, M = 256 × 4 iterations, cube {}³:  pt {:.1} ms   pt-points {:.1} ms\n",
        pt.likelihood.cube_points,
        1e3 * pt_time,
        1e3 * points_time
    );
    out += &stages_line("pt", &pt_stages);
    out += &stages_line("pt-points", &points_stages);
    let paper = |o: PtOptions| PtOptions {
        init: Init::Mixture,
        proposal: ProposalKind::Independent,
        ..o
    };
    out += &format!(
        "the same, initialised as the paper (mixture):      pt {:.1} ms   pt-points {:.1} ms\n",
        1e3 * time_pt(&four, 0..1, &paper(pt), repeats),
        1e3 * time_pt(&four, 0..1, &paper(points), repeats)
    );
    out += &format!(
        "the likelihood alone, one thread, µs per hypothesis and frame (256 hypotheses drawn 2° (σ) around the truth, 10 frames):\n  product {:.1}   points {:.1}   (against 100 frames: product {:.1})\n",
        1e6 * time_likelihood(&four, LikelihoodKind::Product, 10, repeats),
        1e6 * time_likelihood(&four, LikelihoodKind::Points, 10, repeats),
        1e6 * time_likelihood(&four, LikelihoodKind::Product, 100, repeats.min(3))
    );
    out += &format!(
        "100 frames, --window all:                          pt {:.2} s    pt-points {:.2} s\n\n",
        time_pt(&four, 0..100, &pt, repeats.min(3)),
        time_pt(&four, 0..100, &points, repeats.min(3))
    );
    if headline {
        return out;
    }
    out += "one frame, pt (ms) against M (samples per iteration):\n";
    for m in [64, 128, 256, 512, 1024] {
        out += &format!(
            "  M = {m:4}: {:7.1}\n",
            1e3 * time_pt(&four, 0..1, &PtOptions { samples: m, ..pt }, repeats)
        );
    }
    out += "one frame, pt (ms) against K (cameras):\n";
    for k in [2, 3, 4, 6, 8] {
        let s = scene(k, 1);
        out += &format!("  K = {k}: {:7.1}\n", 1e3 * time_pt(&s, 0..1, &pt, repeats));
    }
    out += "one frame, pt (ms) against the cube (points per side):\n";
    for n in [4, 6, 8, 10] {
        let mut o = pt;
        o.likelihood.cube_points = n;
        out += &format!(
            "  {n}³ = {:4}: {:7.1}\n",
            n * n * n,
            1e3 * time_pt(&four, 0..1, &o, repeats)
        );
    }
    let mut o = pt;
    o.likelihood.kind = LikelihoodKind::HeatmapPoints;
    out += &format!(
        "one frame, heatmap-points likelihood: {:.1} ms\n",
        1e3 * time_pt(&four, 0..1, &o, repeats)
    );
    out += "t-SNE of the last iteration's samples (the app's Plots page), ms:\n";
    for m in [256, 1024] {
        out += &format!(
            "  M = {m:4}: {:7.1}\n",
            1e3 * time_tsne(&four, &PtOptions { samples: m, ..points }, repeats)
        );
    }
    out
}

/// Median seconds per hypothesis and frame of one likelihood on one thread, scored as the
/// sampler scores (`log_likelihoods`, in batches frame by frame) against the scene's first
/// `frames` frames: the hot loop alone, without the sampler around it.
pub fn time_likelihood(scene: &Scene, kind: LikelihoodKind, frames: usize, repeats: usize) -> f64 {
    let options = LikelihoodOptions {
        kind,
        ..Default::default()
    };
    let frames = &scene.frames[0..frames.min(scene.frames.len())];
    let evidence = Evidence::new(frames, &scene.cameras, &options, None);
    let truth = scene
        .camera_from_world
        .as_ref()
        .expect("synthetic scenes know their cameras");
    let (centre, _) = normalize_poses(truth).expect("the synthetic rig has distinct centres");
    let proposal = Proposal::Independent(Proposal::around(&centre, 2f64.to_radians(), 0.02));
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let hypotheses: Vec<Hypothesis> = (0..256).map(|_| proposal.sample(&mut rng)).collect();
    let Ok(one_thread) = rayon::ThreadPoolBuilder::new().num_threads(1).build() else {
        return f64::NAN;
    };
    let times: Vec<f64> = (0..repeats)
        .map(|_| {
            let start = Instant::now();
            let total: f64 = one_thread
                .install(|| log_likelihoods(&evidence, &hypotheses, &options))
                .iter()
                .sum();
            std::hint::black_box(total);
            start.elapsed().as_secs_f64() / (hypotheses.len() * frames.len()) as f64
        })
        .collect();
    median(&times)
}

/// Median seconds of the t-SNE of the last iteration's samples of one PT run.
fn time_tsne(scene: &Scene, options: &PtOptions, repeats: usize) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let Ok(run) = run_pt(&scene.frames[0..1], &scene.cameras, None, None, options, &mut rng) else {
        return f64::NAN;
    };
    let Some(last) = run.trace.iterations.last() else {
        return f64::NAN;
    };
    let samples = last.weighted_poses();
    let times: Vec<f64> = (0..repeats)
        .map(|_| {
            let start = Instant::now();
            let _ = crate::analysis::tsne_samples(&samples, &last.posterior_mean, &Default::default());
            start.elapsed().as_secs_f64()
        })
        .collect();
    median(&times)
}
