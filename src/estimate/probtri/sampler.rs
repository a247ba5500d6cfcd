//! The Monte Carlo loop of Probabilistic Triangulation: adaptive importance sampling over
//! camera hypotheses.
//!
//! Iteration `i` draws M hypotheses from the proposal `qᵢ` and evaluates their likelihood.
//! The estimate's weights are importance weights of *all* hypotheses drawn so far against the
//! mixture of the proposals used, `wₛ ∝ π(yₛ) L(yₛ) / q̄(yₛ)`, `q̄ = (1/(i+1)) Σₗ qₗ`
//! (deterministic-mixture adaptive importance sampling), self-normalised; `π` is the broad
//! prior (uniform rotations, wide translations), flat at the scale of any posterior.
//!
//! The next proposal is refitted by weighted maximum likelihood on the batch with weights
//! `L^(1/Tᵢ)`: the refit targets `qᵢ · L^(1/Tᵢ)`, a tempered step from the current proposal
//! towards the posterior. `Tᵢ ≥ 1` is the smallest temperature that keeps the refit's effective
//! sample size at least M/6 (inside the M/8–M/4 band of BRIEF §2), so one lucky hypothesis
//! cannot collapse the proposal; the last iteration is at `T = 1`. (Tempering the full
//! importance ratio instead cannot hold the ESS: with a single frame the posterior is far
//! narrower than any proposal, and a hot target is broader than the samples.) The `elite`
//! strategy of the authors' code refits on the best M/8 hypotheses of the batch with equal
//! weights and returns the best hypothesis.
//!
//! Output: the posterior-mean cameras (`is`) or the best hypothesis (`elite`), the MAP
//! hypothesis, joints by robust algebraic triangulation with the output cameras, and, when the
//! likelihood uses heatmaps, the soft-argmax of the weighted-average 3D heatmaps.
//!
//! Determinism: the random deviates of each batch are drawn sequentially from one seeded
//! generator (their poses are then computed in parallel); likelihoods and proposal densities
//! are evaluated in parallel but collected in order, so results are identical for any number
//! of threads. The first batch may be drawn and partly scored ahead, on the core that waits for
//! the start's last bundle adjustment, from a copy of the generator; it is kept
//! only where the start it was drawn around stays the start, so that too changes nothing. Each
//! later batch is drawn and scored beside the densities and the record of the iteration before
//! it, from the generator itself: nothing else draws from it meanwhile.
//!
//! # Pitfalls
//! - The weights are against the density the hypotheses were drawn from: the mixture of every
//!   iteration's proposal, the initial one's broad component included. Weighting a batch by
//!   its own proposal alone over-counts where two proposals overlap.
//! - Self-normalised weights estimate posterior expectations with an `O(1/M)` bias, and the
//!   effective sample size measures only how even they are: a proposal that misses a mode (the
//!   depth-reversed mirror) can report a comfortable ESS.
//! - The posterior mean of a posterior with two modes lies between them, on cameras neither
//!   supports; `--output map` answers with the best hypothesis instead. Rotations are averaged
//!   by the principal eigenvector of `Σ w q qᵀ`, which `q` and `−q` give alike.
//! - Everything is in the gauge of camera 0 with `‖t₁‖ = 1`: errors against a ground truth
//!   need the same gauge (and a scale) first.

use nalgebra::{Isometry3, Point3};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::likelihood::{
    log_likelihood, log_likelihoods, log_likelihoods_together, triangulate_frame, Evidence, LikelihoodKind,
    LikelihoodOptions, LIKELIHOOD_BATCH,
};
use super::proposal::{posterior_mean, Coupled, Hypothesis, Proposal, ACG_FLOOR, TRANSLATION_FLOOR};
use super::search::SearchOptions;
use crate::estimate::baselines::{ransac8, triangulate_frames, BaselineOptions};
use crate::estimate::bundle::{bundle_adjust, BundleOptions};
use crate::estimate::{Estimate, EstimateError};
use crate::geometry::metrics::{camera_errors, CameraError};
use crate::geometry::Camera;
use crate::scene::heatmap::Heatmaps;
use crate::scene::{Frame, Skeleton3, JOINT_COUNT};
use crate::trace::{IterationRecord, SampleRecord, StartCandidate, Trace, VolumeRecord};
use nalgebra::DMatrix;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum Init {
    /// A portion around the eight-point + PnP estimate, the rest from the broad prior.
    Mixture,
    /// Beyond the paper: the mixture with its eight-point + PnP centre refined by bundle
    /// adjustment, and the alternatives to it (no person search)
    // Over the demo's 100 frames the mixture's start is 4–10° off or a mirror, and the sampler
    // hardly moves from it: that narrow a likelihood peak is not reached by sampling.
    MixtureBa,
    /// The broad prior alone.
    Uniform,
    /// Beyond the paper: a search that places each camera where it sees the person, and
    /// eight-point + PnP, each refined by bundle adjustment, centre the local components
    // (`super::search`; the local components are Gaussians on the joint tangent space with the
    // Laplace covariance of the best candidate, × 1, 3 and 10.)
    Search,
    /// Beyond the paper: the broad prior's most likely draws, refined by bundle adjustment,
    /// centre the local components (no closed-form estimate, no person search)
    // Over the bundled demo's 100 frames bundle adjustment finds the cameras from about a third
    // of such starts; the importance sampler alone, started from the same prior, did not in any
    // run measured (70–138° off).
    UniformBa,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum Strategy {
    /// Importance weights and weighted refits (the paper).
    Is,
    /// Refit on the best 1/8 (the authors' code).
    Elite,
}

/// Which cameras `pt` answers with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum Output {
    /// The importance-weighted posterior mean (the paper).
    Mean,
    /// The most likely hypothesis evaluated (a sample, or the initial proposal's centre).
    Map,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum ProposalKind {
    /// Independent ACG / Student t per camera (the paper).
    Independent,
    /// A joint Gaussian on the tangent space of all poses.
    Coupled,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PtOptions {
    pub samples: usize,
    pub iterations: usize,
    pub init: Init,
    pub strategy: Strategy,
    pub proposal: ProposalKind,
    /// For `is`; `elite` always answers with its best hypothesis.
    pub output: Output,
    pub likelihood: LikelihoodOptions,
    /// Share of the initial samples drawn around the closed-form estimate.
    pub local_fraction: f64,
    /// Scales of the local components, equal shares: rotation (radians) and translation
    /// (normalised units). Several scales, because a closed-form estimate may be exact or
    /// 10° off.
    pub local_scales: [(f64, f64); 3],
    /// Points per side of the readout volumes.
    pub volume_points: usize,
    /// Frames (evenly spaced) whose likelihood scores the hypotheses of a longer window. When
    /// this was added, 20 made `pt` 5× faster on the bundled demo's 100 frames (2.2 s against
    /// 11.8 s) but left camera 4 at 1.49° instead of 1.04°; the default keeps every frame of
    /// such a clip.
    pub likelihood_frames: usize,
    /// Record the weighted-average volume of every frame of the window (otherwise only the
    /// first frame's).
    pub record_all_volumes: bool,
    /// Also record the volume of each iteration's best sample so far (first frame), once per
    /// distinct sample.
    pub record_sample_volumes: bool,
    /// The person search of `Init::Search`.
    pub search: SearchOptions,
}

impl Default for PtOptions {
    fn default() -> Self {
        Self {
            samples: 256,
            iterations: 4,
            init: Init::Search,
            strategy: Strategy::Is,
            proposal: ProposalKind::Coupled,
            output: Output::Map,
            likelihood: LikelihoodOptions::default(),
            local_fraction: 0.5,
            local_scales: [
                (1f64.to_radians(), 0.01),
                (4f64.to_radians(), 0.04),
                (12f64.to_radians(), 0.12),
            ],
            volume_points: 13,
            likelihood_frames: 100,
            record_all_volumes: false,
            record_sample_volumes: false,
            search: SearchOptions::default(),
        }
    }
}

impl PtOptions {
    /// The `pt-points` configuration: the same with the point likelihood.
    pub fn with_point_likelihood(mut self) -> Self {
        self.likelihood.kind = LikelihoodKind::Points;
        self
    }
}

#[derive(Clone, Debug)]
pub struct PtResult {
    pub estimate: Estimate,
    pub trace: Trace,
    /// Where the run's time went. Not in the trace: a trace is the same for the same seed, a
    /// clock is not.
    pub stages: StageTimes,
}

/// Wall time of a run's stages in seconds (`triscope bench` prints them). Where stages run side
/// by side (an iteration's densities and record beside the next proposal's fit, drawing and
/// likelihoods) they share that time in proportion to what each took there, so that the stages
/// add up to the run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimes {
    /// The evidence and the initial proposal: its centre's search, eight-point estimate and
    /// bundle adjustment of the candidates and their alternatives.
    pub start: f64,
    /// Drawing every iteration's samples. The first batch is drawn and scored beside the
    /// mirror's bundle adjustment where that runs: its times count here and
    /// under `likelihood`, not under `start`.
    pub drawing: f64,
    /// Their likelihoods.
    pub likelihood: f64,
    /// Every sample's density under every iteration's proposal, and the mixture of them.
    pub densities: f64,
    /// Weights, the iteration's record and the refit of the proposal.
    pub refit: f64,
    /// After the loop: the answer, its joints and volumes, the trace.
    pub readout: f64,
}

impl StageTimes {
    pub fn total(&self) -> f64 {
        self.start + self.drawing + self.likelihood + self.densities + self.refit + self.readout
    }

    /// "start 15.9 ms · drawing 1.4 · … (of 59.2 ms)", each figure as `ms` writes it from
    /// seconds.
    pub fn describe(&self, ms: impl Fn(f64) -> String) -> String {
        let parts: Vec<String> = self
            .named()
            .iter()
            .enumerate()
            .map(|(i, (stage, seconds))| format!("{stage} {}{}", ms(*seconds), if i == 0 { " ms" } else { "" }))
            .collect();
        format!("{} (of {} ms)", parts.join(" · "), ms(self.total()))
    }

    /// Each stage from `of(its field)`: a statistic of many runs taken stage by stage.
    pub fn from_stages(of: impl Fn(fn(&StageTimes) -> f64) -> f64) -> StageTimes {
        StageTimes {
            start: of(|s| s.start),
            drawing: of(|s| s.drawing),
            likelihood: of(|s| s.likelihood),
            densities: of(|s| s.densities),
            refit: of(|s| s.refit),
            readout: of(|s| s.readout),
        }
    }

    /// The stages by name, in the order they run.
    pub fn named(&self) -> [(&'static str, f64); 6] {
        [
            ("start", self.start),
            ("drawing", self.drawing),
            ("likelihood", self.likelihood),
            ("densities", self.densities),
            ("refit", self.refit),
            ("readout", self.readout),
        ]
    }
}

/// A run's [`StageTimes`], each stage lapped as it ends.
struct Stopwatch {
    clock: std::time::Instant,
    stages: StageTimes,
}

impl Stopwatch {
    fn start() -> Self {
        Self {
            clock: std::time::Instant::now(),
            stages: StageTimes::default(),
        }
    }

    /// Seconds since the last lap (or the start).
    fn lap(&mut self) -> f64 {
        let now = std::time::Instant::now();
        let seconds = (now - self.clock).as_secs_f64();
        self.clock = now;
        seconds
    }
}

/// Joints seen by at least two views, needed in at least one frame of the window.
pub const MIN_JOINTS: usize = 6;

fn ess(weights: &[f64]) -> f64 {
    let s: f64 = weights.iter().sum();
    let s2: f64 = weights.iter().map(|w| w * w).sum();
    if s2 > 0.0 {
        s * s / s2
    } else {
        0.0
    }
}

/// Weights at temperature `t`, `π L^(1/T) / q̄`, from `log_q = log q̄ − log π`.
fn tempered(log_l: &[f64], log_q: &[f64], t: f64) -> Vec<f64> {
    let mut weights = Vec::with_capacity(log_l.len());
    tempered_into(log_l, log_q, t, &mut weights);
    weights
}

/// [`tempered`] into `weights` (cleared first): the log-weights, then normalised in place.
fn tempered_into(log_l: &[f64], log_q: &[f64], t: f64, weights: &mut Vec<f64>) {
    weights.clear();
    weights.extend(
        log_l
            .iter()
            .zip(log_q)
            .map(|(l, q)| if l.is_finite() { l / t - q } else { f64::NEG_INFINITY }),
    );
    let max = weights.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        weights.fill(0.0);
        return;
    }
    weights.iter_mut().for_each(|w| *w = (*w - max).exp());
    let s: f64 = weights.iter().sum();
    weights.iter_mut().for_each(|w| *w /= s);
}

/// The smallest `T ≥ 1` with ESS ≥ `target`; where none reaches it, the `T` of largest ESS.
/// (ESS is small at both ends: at `T = 1` one hypothesis dominates, and a hot target is broader
/// than the proposal's samples can represent.)
fn choose_temperature(log_l: &[f64], log_q: &[f64], target: f64) -> f64 {
    let mut best = (1.0, f64::NEG_INFINITY);
    let mut weights = Vec::with_capacity(log_l.len());
    for step in 0..=80 {
        let t = 10f64.powf(step as f64 * 0.1);
        tempered_into(log_l, log_q, t, &mut weights);
        let e = ess(&weights);
        if e >= target {
            return t;
        }
        if e > best.1 {
            best = (t, e);
        }
    }
    best.0
}

fn log_mean_exp(values: &[f64]) -> f64 {
    let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        return max;
    }
    max + (values.iter().map(|v| (v - max).exp()).sum::<f64>() / values.len() as f64).ln()
}

/// Runs Probabilistic Triangulation on a window of frames.
///
/// `truth` (normalised `camera_from_cam0`) is used only to record errors in the trace.
pub fn run_pt(
    frames: &[Frame],
    cameras: &[Camera],
    truth: Option<&[Isometry3<f64>]>,
    heatmaps: Option<&[Vec<Option<Heatmaps>>]>,
    options: &PtOptions,
    rng: &mut (impl Rng + Clone + Send),
) -> Result<PtResult, EstimateError> {
    run_pt_from(frames, cameras, truth, heatmaps, options, None, rng)
}

/// [`run_pt`] with the centre of the initial mixture's local component given (`start`,
/// normalised) instead of computed by eight-point + PnP; `None` computes it.
pub fn run_pt_from(
    frames: &[Frame],
    cameras: &[Camera],
    truth: Option<&[Isometry3<f64>]>,
    heatmaps: Option<&[Vec<Option<Heatmaps>>]>,
    options: &PtOptions,
    start: Option<Hypothesis>,
    rng: &mut (impl Rng + Clone + Send),
) -> Result<PtResult, EstimateError> {
    // Started here, so that the stages cover the whole call, the hand-over below included.
    let watch = Stopwatch::start();
    let run = || run_on_worker(frames, cameras, truth, heatmaps, options, start, rng, watch);
    if rayon::current_thread_index().is_some() {
        return run();
    }
    // From outside rayon's pool (`triscope bench`, a caller's own thread) each of a frame's
    // thirty-odd parallel regions would start by waking a worker and end by waking this
    // thread, tens of µs each on this host; on a worker they start at once.
    rayon::scope(|_| run())
}

/// [`run_pt_from`] on one of rayon's workers, its stages timed by `watch`.
#[allow(clippy::too_many_arguments)]
fn run_on_worker(
    frames: &[Frame],
    cameras: &[Camera],
    truth: Option<&[Isometry3<f64>]>,
    heatmaps: Option<&[Vec<Option<Heatmaps>>]>,
    options: &PtOptions,
    start: Option<Hypothesis>,
    rng: &mut (impl Rng + Clone + Send),
    mut watch: Stopwatch,
) -> Result<PtResult, EstimateError> {
    let k = cameras.len();
    check_evidence(frames, k)?;
    let users_heatmaps = match (&heatmaps, options.likelihood.kind) {
        (Some(maps), kind) if kind != LikelihoodKind::Points => maps.iter().flatten().flatten().count(),
        _ => 0,
    };
    // All frames for the readout; at most `likelihood_frames` of them score the hypotheses.
    let readout = Evidence::new(frames, cameras, &options.likelihood, heatmaps);
    let subset = scoring_subset(&readout, options.likelihood_frames);
    let evidence = subset.as_ref().unwrap_or(&readout);
    let m = options.samples.max(8);
    let start = initial_proposal(frames, cameras, evidence, options, start, m, rng);
    let ahead = start.first.as_ref().map_or(0.0, |f| f.drawing + f.likelihood);
    watch.stages.start = watch.lap() - ahead;

    let sampled = importance_sampling(
        evidence,
        start.proposal,
        start.first,
        truth,
        options,
        m,
        rng,
        &mut watch,
    );
    let Sampled {
        samples,
        log_l,
        final_weights,
        records,
        best_so_far,
    } = sampled;
    let best = (0..samples.len())
        .max_by(|a, b| log_l[*a].total_cmp(&log_l[*b]))
        .expect("samples were drawn");
    if !log_l[best].is_finite() {
        return Err(EstimateError::NoValidHypothesis);
    }
    // The most likely hypothesis the run has evaluated: the best sample, or the centre of the
    // initial proposal where that is better (a continuous proposal never draws its centre).
    let closed_form = start.closed_form;
    let centre_l = closed_form
        .as_ref()
        .map_or(f64::NEG_INFINITY, |c| log_likelihood(evidence, c, &options.likelihood));
    let map = if centre_l > log_l[best] {
        closed_form.clone().expect("a finite centre likelihood has a centre")
    } else {
        samples[best].clone()
    };
    let mean = match records.last() {
        Some(last) if final_weights.iter().sum::<f64>() > 0.0 => last.posterior_mean.clone(),
        _ => map.clone(),
    };
    let output = match (options.strategy, options.output) {
        (Strategy::Is, Output::Mean) => mean.clone(),
        _ => map.clone(),
    };
    let joints_algebraic: Vec<Skeleton3> = readout
        .frames
        .iter()
        .map(|f| {
            triangulate_frame(f, &output, readout.robust_scale).map(|j| j.filter(|(_, front)| *front).map(|(p, _)| p))
        })
        .collect();

    let uses_heatmaps = options.likelihood.kind != LikelihoodKind::Points;
    let mut volumes = Vec::new();
    let joints_volume = uses_heatmaps.then(|| {
        let hypotheses = readout_hypotheses(&samples, &final_weights, &output, options);
        let (joints, recorded) = average_volumes(&readout, &joints_algebraic, &hypotheses, options);
        volumes.extend(recorded);
        joints
    });
    if uses_heatmaps && options.record_sample_volumes {
        volumes.extend(best_sample_volumes(
            &readout,
            &joints_algebraic,
            &samples,
            &best_so_far,
            m,
            options,
        ));
    }
    let trace = Trace {
        frames: frames.iter().map(|f| f.number).collect(),
        cameras: k,
        closed_form,
        closed_form_note: start.note,
        iterations: records,
        posterior_mean: mean,
        map,
        answer: output.clone(),
        final_ess: ess(&final_weights),
        joints_algebraic: joints_algebraic.clone(),
        joints_volume,
        volumes,
        likelihood: Some(options.likelihood),
        users_heatmaps,
        start_candidates: start.candidates,
        options: Some(*options),
        seed: None,
    };
    watch.stages.readout = watch.lap();
    Ok(PtResult {
        estimate: Estimate {
            camera_from_cam0: output,
            joints: joints_algebraic,
        },
        trace,
        stages: watch.stages,
    })
}

/// At least two cameras, and [`MIN_JOINTS`] joints seen in two views in some frame.
fn check_evidence(frames: &[Frame], cameras: usize) -> Result<(), EstimateError> {
    if cameras < 2 {
        return Err(EstimateError::Geometry(crate::geometry::GeometryError::TooFewCameras(
            cameras,
        )));
    }
    let best_frame_joints = frames
        .iter()
        .map(|f| {
            (0..JOINT_COUNT)
                .filter(|&j| f.views.iter().filter(|v| v[j].is_some()).count() >= 2)
                .count()
        })
        .max()
        .unwrap_or(0);
    if best_frame_joints < MIN_JOINTS {
        return Err(EstimateError::TooLittleEvidence {
            got: best_frame_joints,
            needed: MIN_JOINTS,
        });
    }
    Ok(())
}

/// At most `likelihood_frames` of the window's frames, evenly spaced, to score the hypotheses
/// (the cameras are static: a few dozen frames pin them, and the cost of a likelihood grows
/// with every frame); `None` where the window is no longer than that.
fn scoring_subset(readout: &Evidence, likelihood_frames: usize) -> Option<Evidence> {
    let n = likelihood_frames.max(1);
    if readout.frames.len() <= n {
        return None;
    }
    let step = readout.frames.len() as f64 / n as f64;
    Some(Evidence {
        frames: (0..n)
            .map(|i| readout.frames[((i as f64 + 0.5) * step) as usize].clone())
            .collect(),
        cameras: readout.cameras,
        robust_scale: readout.robust_scale,
    })
}

/// The initial proposal and where its centre came from, for the trace.
struct Start<R> {
    proposal: Proposal,
    /// The centre of its local components (none: the broad prior alone).
    closed_form: Option<Hypothesis>,
    /// Where the centre came from, or why there is none.
    note: Option<String>,
    /// Every refined start candidate, in order.
    candidates: Vec<StartCandidate>,
    /// The first iteration's batch, drawn from `proposal` ahead of the loop.
    first: Option<FirstBatch<R>>,
}

/// The first iteration's batch and the likelihoods of its first hypotheses, drawn and scored on
/// the core that would otherwise wait for the mirror's bundle adjustment (about 0.65 ms of a
/// frame's start, which usually runs to its iteration cap), around the best start found without
/// the mirror and from a copy of the generator; scoring stops when the mirror is refined. Kept
/// only where the mirror does not win, so it is what the loop would draw and score (the same
/// bits), and dropped otherwise, having used only that core's wait.
struct FirstBatch<R> {
    batch: Vec<Hypothesis>,
    /// The likelihoods of the batch's first hypotheses: whole chunks of [`LIKELIHOOD_BATCH`],
    /// as [`log_likelihoods`] scores them.
    log_l: Vec<f64>,
    /// The generator after the batch's draws.
    rng: R,
    /// Seconds spent drawing and scoring it.
    drawing: f64,
    likelihood: f64,
}

/// First batches drawn ahead and used by the loop (any test's runs).
#[cfg(test)]
static AHEAD_KEPT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Chunks a test has the batch drawn ahead scored by, whatever the mirror's refinement does
/// (`usize::MAX`: as it does, until the mirror is refined; 0: not drawn ahead at all), so that
/// its runs do not depend on timing.
#[cfg(test)]
static AHEAD_CHUNKS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(usize::MAX);

/// Whether the batch drawn ahead, `scored` chunks into its scoring, stops there.
#[cfg_attr(not(test), allow(unused_variables))]
fn stop_ahead(mirror_done: &AtomicBool, scored: usize) -> bool {
    #[cfg(test)]
    {
        let chunks = AHEAD_CHUNKS.load(Ordering::Relaxed);
        if chunks != usize::MAX {
            return scored >= chunks;
        }
    }
    mirror_done.load(Ordering::Acquire)
}

/// The initial mixture: the broad prior, with local components at `closed_form` (Gaussians
/// of its Laplace covariance `laplace` at [`LAPLACE_SCALES`] where there is one, else
/// independent ACG/t of `options.local_scales`).
fn initial_mixture(
    closed_form: Option<&Hypothesis>,
    laplace: Option<&DMatrix<f64>>,
    options: &PtOptions,
    cameras: usize,
) -> Proposal {
    let local: Vec<Proposal> = match (closed_form, laplace) {
        (Some(c), Some(covariance)) => Coupled::gaussians_at_scales(c, covariance, &LAPLACE_SCALES)
            .into_iter()
            .map(Proposal::Coupled)
            .collect(),
        (Some(c), None) => options
            .local_scales
            .iter()
            .map(|&(r, t)| Proposal::Independent(Proposal::around(c, r, t)))
            .collect(),
        (None, _) => Vec::new(),
    };
    Proposal::Mixture {
        local_fraction: if closed_form.is_some() {
            options.local_fraction
        } else {
            0.0
        },
        local,
        broad: Proposal::broad(cameras),
    }
}

/// The initial proposal of `options.init`: the broad prior, mixed with local components around
/// a start (`start` where given; otherwise found by the person search, eight-point + PnP, or
/// the prior's best draws, refined by bundle adjustment as the option says).
fn initial_proposal<R: Rng + Clone + Send>(
    frames: &[Frame],
    cameras: &[Camera],
    evidence: &Evidence,
    options: &PtOptions,
    start: Option<Hypothesis>,
    m: usize,
    rng: &mut R,
) -> Start<R> {
    let k = cameras.len();
    let focal: Vec<f64> = cameras.iter().map(|c| c.intrinsics.mean_focal()).collect();
    let mut laplace: Option<DMatrix<f64>> = None;
    // The first batch drawn ahead (`FirstBatch`) around a provisional start, from `rng`, a
    // copy of the generator as the loop will find it, and scored until `mirror_done`.
    let ahead = |mut rng: R| {
        move |centre: &Hypothesis, laplace: Option<&DMatrix<f64>>, mirror_done: &AtomicBool| {
            if stop_ahead(mirror_done, 0) {
                return None;
            }
            let clock = std::time::Instant::now();
            let batch = initial_mixture(Some(centre), laplace, options, k).sample_batch(m, &mut rng);
            let drawing = clock.elapsed().as_secs_f64();
            let mut log_l = Vec::with_capacity(batch.len());
            for (scored, chunk) in batch.chunks(LIKELIHOOD_BATCH).enumerate() {
                if stop_ahead(mirror_done, scored) {
                    break;
                }
                log_l.extend(log_likelihoods_together(evidence, chunk, &options.likelihood));
            }
            Some(FirstBatch {
                batch,
                log_l,
                rng,
                drawing,
                likelihood: clock.elapsed().as_secs_f64() - drawing,
            })
        }
    };
    let mut first: Option<FirstBatch<R>> = None;
    // The best candidate after bundle adjustment (its Laplace covariance into `laplace`) and
    // the note that says where it came from.
    let mut start_candidates: Vec<StartCandidate> = Vec::new();
    let mut refined_start = |candidates: &[(&str, Hypothesis)], source: &str, nothing: &str, rng: &R| {
        let (best, recorded, drawn) = refine_candidates(
            frames,
            &focal,
            candidates,
            evidence,
            &options.likelihood,
            ahead(rng.clone()),
        );
        first = drawn.flatten();
        let offered = recorded.len() - candidates.len();
        let masked = recorded[..candidates.len()]
            .iter()
            .all(|c| !c.log_likelihood.is_finite());
        start_candidates = recorded;
        match best {
            Some((best, information)) => {
                laplace = information;
                (
                    Some(best),
                    Some(format!(
                        "best of {} {source} candidates and {offered} alternative{} to {}, \
                         refined by bundle adjustment",
                        candidates.len(),
                        crate::estimate::plural(offered),
                        if masked {
                            "them (each put the person behind a camera)"
                        } else {
                            "the best"
                        }
                    )),
                )
            }
            None => (None, Some(format!("{nothing}; initialised from the broad prior"))),
        }
    };
    let (closed_form, note) = match (options.init, start) {
        (Init::Uniform, _) => (
            None,
            Some("uniform initialisation: no closed-form estimate used".to_string()),
        ),
        (Init::Mixture | Init::Search | Init::UniformBa | Init::MixtureBa, Some(s)) => {
            (Some(s), Some("local component centred on a given start".to_string()))
        }
        (Init::Search, None) => {
            // The search and the eight-point estimate side by side, each on its own stream
            // drawn from `rng` (so neither depends on how the other's work is scheduled).
            let (mut search_rng, mut eight_rng) = (
                rand_chacha::ChaCha8Rng::seed_from_u64(rng.random()),
                rand_chacha::ChaCha8Rng::seed_from_u64(rng.random()),
            );
            let (found, eight) = rayon::join(
                || super::search::person_search(frames, cameras, &options.search, &mut search_rng),
                || ransac8(frames, &focal, &BaselineOptions::quick(), &mut eight_rng),
            );
            let mut candidates: Vec<(&str, Hypothesis)> = found.into_iter().map(|y| ("search", y)).collect();
            if let Ok(e) = eight {
                candidates.push(("eight-point", e.camera_from_cam0));
            }
            refined_start(
                &candidates,
                "search / eight-point",
                "person search and eight-point found nothing",
                rng,
            )
        }
        (Init::UniformBa, None) => {
            let starts: Vec<(&str, Hypothesis)> = uniform_starts(evidence, options, rng)
                .into_iter()
                .map(|y| ("uniform prior", y))
                .collect();
            refined_start(
                &starts,
                "uniform-prior",
                "no draw of the uniform prior put the person in front of the cameras",
                rng,
            )
        }
        (Init::Mixture | Init::MixtureBa, None) => match ransac8(frames, &focal, &BaselineOptions::quick(), rng) {
            Ok(e) if options.init == Init::MixtureBa => refined_start(
                &[("eight-point", e.camera_from_cam0)],
                "eight-point",
                "the eight-point estimate and its alternatives put the person behind a camera",
                rng,
            ),
            Ok(e) => (Some(e.camera_from_cam0), None),
            Err(e) => (
                None,
                Some(format!(
                    "closed-form estimate failed ({e}); initialised from the broad prior"
                )),
            ),
        },
    };
    Start {
        proposal: initial_mixture(closed_form.as_ref(), laplace.as_ref(), options, k),
        closed_form,
        note,
        candidates: start_candidates,
        first,
    }
}

/// What the Monte Carlo loop drew and recorded.
struct Sampled {
    /// Every iteration's hypotheses, batch after batch (`m` each).
    samples: Vec<Hypothesis>,
    log_l: Vec<f64>,
    /// The estimate's weights of every sample: importance weights at T = 1.
    final_weights: Vec<f64>,
    records: Vec<IterationRecord>,
    /// Index into `samples` of each iteration's best so far (batches are `m` long, so it names
    /// the iteration and sample it was drawn in).
    best_so_far: Vec<usize>,
}

/// The loop: each iteration draws `m` hypotheses from its proposal, scores them, weighs every
/// sample so far against the mixture of the proposals used, records the iteration and refits
/// the next proposal. Each stage's time is added to `watch`.
#[allow(clippy::too_many_arguments)]
fn importance_sampling<R: Rng + Send>(
    evidence: &Evidence,
    initial: Proposal,
    mut first: Option<FirstBatch<R>>,
    truth: Option<&[Isometry3<f64>]>,
    options: &PtOptions,
    m: usize,
    rng: &mut R,
    watch: &mut Stopwatch,
) -> Sampled {
    let k = evidence.cameras;
    let mut proposals: Vec<Proposal> = vec![initial];
    let mut samples: Vec<Hypothesis> = Vec::new();
    let mut log_l: Vec<f64> = Vec::new();
    let mut densities = Densities::default();
    let prior = Proposal::Independent(Proposal::broad(k));
    let mut final_weights: Vec<f64> = Vec::new();
    let mut records = Vec::with_capacity(options.iterations);
    let mut best_so_far: Vec<usize> = Vec::with_capacity(options.iterations);
    let errors_of = |poses: &[Isometry3<f64>]| -> Option<Vec<CameraError>> { truth.map(|t| camera_errors(poses, t)) };

    let iterations = options.iterations.max(1);
    // The batch drawn and scored beside the previous iteration's densities (see below).
    let mut next_batch: Option<(Vec<Hypothesis>, Vec<f64>)> = None;
    for i in 0..iterations {
        let (batch, batch_l) = match (first.take(), next_batch.take()) {
            // Drawn from `initial` ahead of the loop, and partly scored: what this iteration
            // would draw and score.
            (Some(ahead), _) => {
                #[cfg(test)]
                AHEAD_KEPT.fetch_add(1, Ordering::Relaxed);
                *rng = ahead.rng;
                watch.stages.drawing += ahead.drawing;
                watch.stages.likelihood += ahead.likelihood;
                watch.lap();
                let mut batch_l = ahead.log_l;
                batch_l.extend(log_likelihoods(
                    evidence,
                    &ahead.batch[batch_l.len()..],
                    &options.likelihood,
                ));
                watch.stages.likelihood += watch.lap();
                (ahead.batch, batch_l)
            }
            (None, Some(drawn)) => drawn,
            (None, None) => {
                let batch = proposals[i].sample_batch(m, rng);
                watch.stages.drawing += watch.lap();
                let batch_l = log_likelihoods(evidence, &batch, &options.likelihood);
                watch.stages.likelihood += watch.lap();
                (batch, batch_l)
            }
        };
        let start = samples.len();
        samples.extend(batch);
        log_l.extend(batch_l);
        let last = i + 1 == iterations;
        // The refit's weights and the next proposal read the likelihoods, not the proposals'
        // densities, and the next batch reads neither: the weights are chosen, the proposal
        // fitted and its batch drawn and scored while the densities are computed and the
        // iteration recorded (each alone, collected in order: the same bits). On a frame of
        // `pt-points` the temperature's scan, the fit and the record were a serial 0.6 ms that
        // left the other core idle. The record's refit weights are filled in after.
        let record = |mixture: &[f64], densities: &Densities| {
            // The estimate's weights, all samples so far at T = 1 (kept after the loop).
            let final_weights = tempered(&log_l, mixture, 1.0);
            let best = (0..samples.len())
                .max_by(|a, b| log_l[*a].total_cmp(&log_l[*b]))
                .expect("samples were drawn");
            let mean = if final_weights.iter().sum::<f64>() > 0.0 {
                posterior_mean(&samples, &final_weights)
            } else {
                samples[best].clone()
            };
            let record = IterationRecord {
                index: i,
                temperature: f64::NAN,
                ess: ess(&final_weights),
                refit_ess: f64::NAN,
                samples: (start..samples.len())
                    .map(|s| SampleRecord {
                        poses: samples[s].clone(),
                        log_likelihood: log_l[s],
                        log_proposal: mixture[s] + densities.log_prior[s],
                        weight: final_weights[s],
                        refit_weight: f64::NAN,
                    })
                    .collect(),
                distribution: proposals[i].record(),
                mean_errors: errors_of(&mean),
                best_errors: errors_of(&samples[best]),
                posterior_mean: mean,
                best: samples[best].clone(),
                best_log_likelihood: log_l[best],
            };
            (final_weights, best, record)
        };
        let weighed = || {
            let clock = std::time::Instant::now();
            let mixture = densities.extend(&proposals, &prior, &samples[..start], &samples[start..], iterations);
            let densities_seconds = clock.elapsed().as_secs_f64();
            let recorded = record(&mixture, &densities);
            (
                recorded,
                densities_seconds,
                clock.elapsed().as_secs_f64() - densities_seconds,
            )
        };
        let refit = || {
            let clock = std::time::Instant::now();
            let (temperature, weights) = refit_weights(options.strategy, &log_l, start, m, last);
            let next = (!last).then(|| {
                let proposal = next_proposal(options.proposal, &proposals[i], &samples, &weights, k);
                let drawn = std::time::Instant::now();
                let batch = proposal.sample_batch(m, &mut *rng);
                let drawing = drawn.elapsed().as_secs_f64();
                let batch_l = log_likelihoods(evidence, &batch, &options.likelihood);
                (
                    proposal,
                    batch,
                    batch_l,
                    [drawing, drawn.elapsed().as_secs_f64() - drawing],
                )
            });
            let seconds = clock.elapsed().as_secs_f64();
            (temperature, weights, next, seconds)
        };
        watch.stages.refit += watch.lap();
        let (
            ((weights_now, best, mut record), densities_seconds, record_seconds),
            (temperature, weights, next, refit_seconds),
        ) = rayon::join(weighed, refit);
        record.temperature = temperature;
        record.refit_ess = ess(&weights);
        for (sample, w) in record.samples.iter_mut().zip(&weights[start..]) {
            sample.refit_weight = *w;
        }
        final_weights = weights_now;
        best_so_far.push(best);
        records.push(record);
        // What ran side by side shares its time in proportion to what each part took alone, so
        // that the stages still add up to the run; the weights, the fit and the record are the
        // refit's.
        let both = watch.lap();
        let [drawing, likelihood] = next.as_ref().map_or([0.0; 2], |n| n.3);
        let weights_and_fit = refit_seconds - drawing - likelihood;
        let alone = densities_seconds + record_seconds + refit_seconds;
        let share = if alone > 0.0 { both / alone } else { 0.0 };
        watch.stages.densities += densities_seconds * share;
        watch.stages.drawing += drawing * share;
        watch.stages.likelihood += likelihood * share;
        watch.stages.refit += (record_seconds + weights_and_fit) * share;
        match next {
            Some((proposal, batch, batch_l, _)) => {
                proposals.push(proposal);
                next_batch = Some((batch, batch_l));
            }
            None => break,
        }
    }
    Sampled {
        samples,
        log_l,
        final_weights,
        records,
        best_so_far,
    }
}

/// Every sample's log-density under every proposal so far, and under the broad prior.
#[derive(Default)]
struct Densities {
    /// log qₗ(yₛ) for every sample s and proposal l: a place per iteration for each sample, of
    /// which the first as many as there are proposals so far are filled. One buffer rather than
    /// a vector per sample: a frame draws 1 024.
    log_q: Vec<f64>,
    /// log π(yₛ), π the broad prior: proper, and flat at the scale of any posterior.
    log_prior: Vec<f64>,
}

impl Densities {
    /// Adds the densities of the newest of `proposals` at the `old` samples, and of every
    /// proposal and the `prior` at the `batch` drawn from it; returns each sample's (old, then
    /// new) log q̄ − log π, q̄ the mixture of the proposals. One parallel region (on this host
    /// each costs tens of µs to start), collected in order, and each value is computed alone,
    /// so threads do not change it.
    fn extend(
        &mut self,
        proposals: &[Proposal],
        prior: &Proposal,
        old: &[Hypothesis],
        batch: &[Hypothesis],
        iterations: usize,
    ) -> Vec<f64> {
        let newest = proposals.last().expect("a batch is drawn from a proposal");
        let (n, stride) = (proposals.len(), iterations);
        debug_assert!(n <= stride, "at most one proposal per iteration");
        self.log_q.resize((old.len() + batch.len()) * stride, 0.0);
        let (old_q, new_q) = self.log_q.split_at_mut(old.len() * stride);
        let mut new_prior = vec![0.0; batch.len()];
        let (old_mixture, new_mixture) = rayon::join(
            || {
                old_q
                    .par_chunks_mut(stride)
                    .zip(old)
                    .zip(&self.log_prior)
                    .map(|((q, y), p)| {
                        q[n - 1] = newest.log_density(y);
                        log_mean_exp(&q[..n]) - p
                    })
                    .collect::<Vec<f64>>()
            },
            || {
                new_q
                    .par_chunks_mut(stride)
                    .zip(batch)
                    .zip(&mut new_prior)
                    .map(|((q, y), log_prior)| {
                        for (q, proposal) in q.iter_mut().zip(proposals) {
                            *q = proposal.log_density(y);
                        }
                        *log_prior = prior.log_density(y);
                        log_mean_exp(&q[..n]) - *log_prior
                    })
                    .collect::<Vec<f64>>()
            },
        );
        self.log_prior.extend(new_prior);
        let mut mixture = old_mixture;
        mixture.extend(new_mixture);
        mixture
    }
}

/// The refit's temperature and weights of every sample so far, of which only the batch that
/// starts at `start` (`m` long) weighs anything.
fn refit_weights(strategy: Strategy, log_l: &[f64], start: usize, m: usize, last: bool) -> (f64, Vec<f64>) {
    match strategy {
        Strategy::Is => {
            // Refit weights: the batch, tempered likelihood (its proposal is the implicit
            // prior of the refit). The estimate's weights stay proper IS weights.
            // Earlier batches weigh exactly 0, so the batch alone gives the same sums.
            let batch_l = &log_l[start..];
            let zeros = vec![0.0; batch_l.len()];
            let t = if last {
                1.0
            } else {
                choose_temperature(batch_l, &zeros, m as f64 / 6.0)
            };
            let mut weights = vec![0.0; start];
            weights.extend(tempered(batch_l, &zeros, t));
            (t, weights)
        }
        Strategy::Elite => {
            let mut order: Vec<usize> = (start..log_l.len()).collect();
            order.sort_by(|a, b| log_l[*b].total_cmp(&log_l[*a]));
            let elite = (m / 8).max(1);
            let mut w = vec![0.0; log_l.len()];
            for &s in order.iter().take(elite) {
                if log_l[s].is_finite() {
                    w[s] = 1.0;
                }
            }
            let total: f64 = w.iter().sum();
            if total > 0.0 {
                w.iter_mut().for_each(|x| *x /= total);
            }
            (1.0, w)
        }
    }
}

/// The proposal refitted to the weighted `samples` (of `cameras` cameras), of the family `kind`,
/// from `current`.
fn next_proposal(
    kind: ProposalKind,
    current: &Proposal,
    samples: &[Hypothesis],
    weights: &[f64],
    cameras: usize,
) -> Proposal {
    if weights.iter().sum::<f64>() <= 0.0 {
        // Every hypothesis masked: keep exploring with the same proposal.
        return current.clone();
    }
    match kind {
        ProposalKind::Independent => {
            let previous = match current {
                Proposal::Independent(c) => c.clone(),
                Proposal::Mixture { local, broad, .. } => match local.last() {
                    Some(Proposal::Independent(c)) => c.clone(),
                    _ => broad.clone(),
                },
                Proposal::Coupled(_) => Proposal::broad(cameras),
            };
            Proposal::Independent(Proposal::fit_independent(samples, weights, &previous))
        }
        ProposalKind::Coupled => {
            let centre = posterior_mean(samples, weights);
            Proposal::Coupled(Coupled::fit(
                &centre,
                samples,
                weights,
                TRANSLATION_FLOOR.max(ACG_FLOOR.sqrt()),
            ))
        }
    }
}

/// The hypotheses the readout volumes average, with their weights: the heaviest samples (at
/// most 32, up to 99 % of the weight) for the posterior mean, the answer alone for the MAP and
/// for `elite`.
fn readout_hypotheses<'a>(
    samples: &'a [Hypothesis],
    final_weights: &[f64],
    output: &'a Hypothesis,
    options: &PtOptions,
) -> Vec<(&'a Hypothesis, f64)> {
    let mut order: Vec<usize> = (0..samples.len()).filter(|&s| final_weights[s] > 0.0).collect();
    order.sort_by(|a, b| final_weights[*b].total_cmp(&final_weights[*a]));
    let mut kept = Vec::new();
    let mut mass = 0.0;
    for &s in order.iter().take(32) {
        kept.push(s);
        mass += final_weights[s];
        if mass > 0.99 {
            break;
        }
    }
    let answer_only = kept.is_empty()
        || (options.output == Output::Map && options.strategy == Strategy::Is)
        || options.strategy == Strategy::Elite;
    if answer_only {
        vec![(output, 1.0)]
    } else {
        kept.iter().map(|&s| (&samples[s], final_weights[s] / mass)).collect()
    }
}

/// Every frame's joints read out of the weighted-average volume of `hypotheses`, and the
/// volumes recorded (the first frame's, or every frame's with `record_all_volumes`).
fn average_volumes(
    readout: &Evidence,
    joints_algebraic: &[Skeleton3],
    hypotheses: &[(&Hypothesis, f64)],
    options: &PtOptions,
) -> (Vec<Skeleton3>, Vec<VolumeRecord>) {
    let per_frame: Vec<(Skeleton3, Option<VolumeRecord>)> = (0..readout.frames.len())
        .into_par_iter()
        .map(|f| {
            let record = f == 0 || options.record_all_volumes;
            let (joints, vols) = super::volume::average_volume(
                readout,
                f,
                &joints_algebraic[f],
                hypotheses,
                &options.likelihood,
                options.volume_points,
                record,
            );
            (
                joints,
                record.then_some(VolumeRecord {
                    frame: f,
                    sample: None,
                    joints: vols,
                }),
            )
        })
        .collect();
    let mut joints = Vec::with_capacity(per_frame.len());
    let mut volumes = Vec::new();
    for (j, v) in per_frame {
        joints.push(j);
        volumes.extend(v);
    }
    (joints, volumes)
}

/// The first frame's volume of each iteration's best hypothesis so far, named by where it was
/// drawn (iteration, index), once: the best of a later iteration may be an earlier one's sample.
fn best_sample_volumes(
    readout: &Evidence,
    joints_algebraic: &[Skeleton3],
    samples: &[Hypothesis],
    best_so_far: &[usize],
    m: usize,
    options: &PtOptions,
) -> Vec<VolumeRecord> {
    let mut distinct = best_so_far.to_vec();
    distinct.dedup();
    distinct
        .into_iter()
        .map(|best| {
            let (_, joints) = super::volume::average_volume(
                readout,
                0,
                &joints_algebraic[0],
                &[(&samples[best], 1.0)],
                &options.likelihood,
                options.volume_points,
                true,
            );
            VolumeRecord {
                frame: 0,
                sample: Some((best / m, best % m)),
                joints,
            }
        })
        .collect()
}

/// Inflations of the Laplace covariance for the local components of `--init search`.
const LAPLACE_SCALES: [f64; 3] = [1.0, 3.0, 10.0];

/// Starts of [`Init::UniformBa`] kept for bundle adjustment, and the most draws made to find them.
const UNIFORM_STARTS: usize = 16;
const UNIFORM_MAX_DRAWS: usize = 16_384;

/// The [`UNIFORM_STARTS`] most likely draws of the broad prior under the point likelihood,
/// best first. Most draws put the person behind a camera (masked, and cheap to reject), so they are
/// drawn in batches until enough survive: sequentially from `rng`, scored in parallel, so the
/// result does not depend on the thread count.
fn uniform_starts(evidence: &Evidence, options: &PtOptions, rng: &mut impl Rng) -> Vec<Hypothesis> {
    let points = LikelihoodOptions {
        kind: LikelihoodKind::Points,
        ..options.likelihood
    };
    let prior = Proposal::Independent(Proposal::broad(evidence.cameras));
    let batch = options.samples.max(8);
    let mut survivors: Vec<(f64, Hypothesis)> = Vec::new();
    let mut drawn = 0;
    while survivors.len() < UNIFORM_STARTS && drawn < UNIFORM_MAX_DRAWS {
        let draws = prior.sample_batch(batch, rng);
        drawn += batch;
        let scores = log_likelihoods(evidence, &draws, &points);
        survivors.extend(scores.into_iter().zip(draws).filter(|(l, _)| l.is_finite()));
    }
    survivors.sort_by(|a, b| b.0.total_cmp(&a.0));
    survivors.into_iter().take(UNIFORM_STARTS).map(|(_, y)| y).collect()
}

/// The best refined start and its Laplace covariance (where the information was invertible).
type RefinedStart = (Hypothesis, Option<DMatrix<f64>>);

/// A candidate after bundle adjustment: its likelihood, poses and Laplace covariance.
type Refined = (f64, Hypothesis, Option<DMatrix<f64>>);

/// Refines candidate hypotheses by robust bundle adjustment, then the alternatives to the best
/// of them ([`super::ambiguity`]: its depth-reversed mirror, and each camera resected from the
/// others), and returns the one of highest likelihood, with the Laplace covariance of its
/// cameras (inverse Gauss–Newton information of the robust point cost, which is `−log L_points`
/// up to the factor 1/s²), and every refined candidate with its source and likelihood, in
/// order, for the trace.
///
/// `speculate` is called with the best start found without the mirror of the best candidate
/// (and its Laplace covariance) while that mirror is refined, and a flag raised once it is; what
/// it returns comes back only where that start is still the best once the mirror is in.
fn refine_candidates<S: Send, F: FnOnce(&Hypothesis, Option<&DMatrix<f64>>, &AtomicBool) -> S + Send>(
    frames: &[Frame],
    focal: &[f64],
    candidates: &[(&str, Hypothesis)],
    evidence: &Evidence,
    likelihood: &LikelihoodOptions,
    speculate: F,
) -> (Option<RefinedStart>, Vec<StartCandidate>, Option<S>) {
    let mean_focal = focal.iter().sum::<f64>() / focal.len() as f64;
    let baseline = BaselineOptions::default();
    let bundle_options = BundleOptions {
        max_iterations: 50,
        robust: baseline.robust,
        robust_scale: baseline.robust_scale_px / mean_focal,
        // A start only centres the proposal and competes with its samples. Its last steps, each
        // lowering the cost by less than 10⁻⁶ of it (a slow, linear approach: 50 iterations
        // for a third of the starts), took about 0.5 ms of a frame's 11 and changed the
        // failures on synthetic h36m (seeds 0–15) and on the demo (seeds 0–7) by at most one.
        min_relative_decrease: 1e-6,
    };
    let refine = |c: &Hypothesis| -> Refined {
        let joints = triangulate_frames(frames, c);
        let r = bundle_adjust(frames, c, &joints, &bundle_options);
        let s2 = bundle_options.robust_scale * bundle_options.robust_scale;
        // −log L ≈ cost / s²: information 2·JᵀWJ / s².
        let covariance = r
            .camera_information
            .as_ref()
            .and_then(|info| (info * (2.0 / s2)).try_inverse())
            .filter(|c| c.iter().all(|v| v.is_finite()) && (0..c.nrows()).all(|i| c[(i, i)] > 0.0));
        (
            log_likelihood(evidence, &r.camera_from_cam0, likelihood),
            r.camera_from_cam0,
            covariance,
        )
    };
    let mut sources: Vec<String> = candidates.iter().map(|(s, _)| s.to_string()).collect();
    let mut refined: Vec<Refined> = candidates.par_iter().map(|(_, c)| refine(c)).collect();
    // Offers the alternatives of `refined[base]`; with `speculate`, returns what it made of the
    // best without the mirror, and that one's index among all the refined.
    let offer = |base: usize, refined: &mut Vec<Refined>, sources: &mut Vec<String>, speculate: Option<F>| {
        // The mirror's refinement (its bundle adjustment usually runs to the cap, about 0.65 ms
        // of a frame's start) beside the resections, their refinements (about 0.3 ms) and the
        // speculation; collected in that order.
        let (before, scale) = (&refined[..], bundle_options.robust_scale);
        let (poses, before_mirror) = (&before[base].1, before.len());
        let mirror_done = AtomicBool::new(false);
        let (mirror, (resections, resected, speculated)) = rayon::join(
            || {
                let mirror =
                    super::ambiguity::mirror_alternative(frames, poses, scale).map(|a| (a.source, refine(&a.poses)));
                mirror_done.store(true, Ordering::Release);
                mirror
            },
            || {
                let resections = super::ambiguity::resection_alternatives(frames, poses, scale);
                let resected: Vec<Refined> = resections.par_iter().map(|a| refine(&a.poses)).collect();
                let speculated = speculate.and_then(|f| {
                    let (i, (_, y, c)) = best_of(before.iter().chain(&resected))?;
                    Some((i, f(y, c.as_ref(), &mirror_done)))
                });
                (resections, resected, speculated)
            },
        );
        let after_mirror = usize::from(mirror.is_some());
        for (source, r) in mirror
            .into_iter()
            .chain(resections.into_iter().map(|a| a.source).zip(resected))
        {
            sources.push(source);
            refined.push(r);
        }
        // The mirror sits between the refined before and the resections.
        speculated.map(|(i, s)| (if i < before_mirror { i } else { i + after_mirror }, s))
    };
    let mut speculated = None;
    match best_of(refined.iter()).map(|(i, _)| i) {
        // The alternatives of the best.
        Some(first) => speculated = offer(first, &mut refined, &mut sources, Some(speculate)),
        // Every candidate puts the person behind a camera: the alternatives of each, then those
        // of the best of them (a masked eight-point estimate's mirror can be a mirror of the
        // answer in turn).
        None => {
            (0..refined.len()).for_each(|base| {
                offer(base, &mut refined, &mut sources, None);
            });
            if let Some((best, _)) = best_of(refined.iter()) {
                offer(best, &mut refined, &mut sources, None);
            }
        }
    }
    let recorded = sources
        .into_iter()
        .zip(&refined)
        .map(|(source, (l, y, _))| StartCandidate {
            source,
            poses: y.clone(),
            log_likelihood: *l,
        })
        .collect();
    let best_index = best_of(refined.iter()).map(|(i, _)| i);
    let speculated = speculated.filter(|(i, _)| Some(*i) == best_index).map(|(_, s)| s);
    let best = best_index.map(|i| {
        let (_, y, c) = refined.swap_remove(i);
        (y, c)
    });
    (best, recorded, speculated)
}

/// The refined candidate of highest likelihood (the first of equals) and its index; `None`
/// where every one is masked.
fn best_of<'a>(refined: impl Iterator<Item = &'a Refined>) -> Option<(usize, &'a Refined)> {
    refined
        .enumerate()
        .filter(|(_, (l, _, _))| l.is_finite())
        .max_by(|a, b| a.1 .0.total_cmp(&b.1 .0).then(b.0.cmp(&a.0)))
}

/// Soft-argmax of a volume: the centroid of the values above their minimum.
pub fn soft_argmax(corner: &Point3<f64>, side: f64, n: usize, values: &[f32]) -> Point3<f64> {
    let min = values.iter().copied().fold(f32::INFINITY, f32::min);
    let step = if n > 1 { side / (n - 1) as f64 } else { 0.0 };
    let mut sum = 0.0;
    let mut acc = nalgebra::Vector3::zeros();
    for a in 0..n {
        for b in 0..n {
            for c in 0..n {
                let v = (values[(a * n + b) * n + c] - min) as f64;
                sum += v;
                acc += nalgebra::Vector3::new(a as f64, b as f64, c as f64) * v;
            }
        }
    }
    if sum <= 0.0 {
        return corner + nalgebra::Vector3::repeat(side / 2.0);
    }
    corner + acc / sum * step
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn mixture_importance_weights_recover_a_known_posterior() {
        // Samples from two proposals, weighted against their equal mixture (as the sampler
        // does across iterations), estimate the mean and variance of N(0.5, 0.3²).
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let (q1, q2) = (Normal::new(0.0, 1.0).unwrap(), Normal::new(1.0, 0.5).unwrap());
        let log_normal =
            |x: f64, m: f64, s: f64| -0.5 * ((x - m) / s).powi(2) - s.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln();
        let xs: Vec<f64> = (0..20_000)
            .map(|i| {
                if i % 2 == 0 {
                    q1.sample(&mut rng)
                } else {
                    q2.sample(&mut rng)
                }
            })
            .collect();
        let log_l: Vec<f64> = xs.iter().map(|&x| -0.5 * ((x - 0.5) / 0.3).powi(2) + 7.0).collect();
        let log_q: Vec<f64> = xs
            .iter()
            .map(|&x| log_mean_exp(&[log_normal(x, 0.0, 1.0), log_normal(x, 1.0, 0.5)]))
            .collect();
        let w = tempered(&log_l, &log_q, 1.0);
        let mean: f64 = xs.iter().zip(&w).map(|(x, w)| x * w).sum();
        let var: f64 = xs.iter().zip(&w).map(|(x, w)| (x - mean).powi(2) * w).sum();
        assert!((mean - 0.5).abs() < 0.01, "{mean}");
        assert!((var.sqrt() - 0.3).abs() < 0.01, "{}", var.sqrt());
        // Against a single proposal's density the same samples are biased.
        let wrong = tempered(
            &log_l,
            &xs.iter().map(|&x| log_normal(x, 0.0, 1.0)).collect::<Vec<_>>(),
            1.0,
        );
        let biased: f64 = xs.iter().zip(&wrong).map(|(x, w)| x * w).sum();
        assert!((biased - 0.5).abs() > 0.05, "{biased}");
    }

    #[test]
    fn drawing_the_first_batch_beside_the_mirror_changes_nothing() {
        use crate::scene::synthetic::{generate, SyntheticOptions};
        use std::sync::atomic::Ordering;
        // Per frame with outliers, where the mirror's refinement sometimes wins (and the batch
        // drawn ahead must be dropped) and mostly does not (and it is used).
        const FRAMES: usize = 16;
        let scene = generate(&SyntheticOptions {
            seed: 1,
            ..SyntheticOptions::noisy(FRAMES, 4.0, 0.05)
        })
        .expect("the test scene's parameters are valid");
        let options = PtOptions::default().with_point_likelihood();
        // Drawn ahead and scored by `chunks` (`usize::MAX`: until the mirror is refined), or not
        // drawn ahead (0).
        let run = |f: usize, chunks: usize| {
            AHEAD_CHUNKS.store(chunks, Ordering::Relaxed);
            let mut rng = ChaCha8Rng::seed_from_u64(f as u64);
            let result = run_pt(&scene.frames[f..f + 1], &scene.cameras, None, None, &options, &mut rng)
                .expect("every frame has enough evidence");
            (result.trace, rng.random::<u64>())
        };
        let (mut mirror_won, mut mirror_lost) = (0, 0);
        let json = |trace: &Trace| serde_json::to_string(trace).expect("a trace serialises");
        for f in 0..FRAMES {
            let (plain, rng_plain) = run(f, 0);
            // Partly scored ahead (3 chunks of 16), wholly, and as timing has it.
            let mut kept = 0;
            for chunks in [3, 16, usize::MAX] {
                let kept_before = AHEAD_KEPT.load(Ordering::Relaxed);
                let (ahead, rng_ahead) = run(f, chunks);
                if chunks != usize::MAX {
                    kept += AHEAD_KEPT.load(Ordering::Relaxed) - kept_before;
                }
                // (Not `assert_eq!`: a trace is a few hundred kB of text.)
                assert!(
                    json(&ahead) == json(&plain),
                    "frame {f}, {chunks} chunks: the traces differ"
                );
                assert_eq!(
                    rng_ahead, rng_plain,
                    "frame {f}, {chunks} chunks: the generators end apart"
                );
            }
            let mirror = plain
                .start_candidates
                .iter()
                .find(|c| c.source == "mirror")
                .expect("every frame's start is offered its mirror");
            if plain.closed_form.as_ref() == Some(&mirror.poses) {
                mirror_won += 1;
            } else {
                mirror_lost += 1;
                // Other tests' runs may add to the count, never take from it.
                assert!(kept >= 2, "frame {f}: the batch drawn ahead was not used");
            }
        }
        AHEAD_CHUNKS.store(usize::MAX, Ordering::Relaxed);
        eprintln!("mirror won {mirror_won}, lost {mirror_lost}");
        assert!(
            mirror_won >= 1 && mirror_lost >= 1,
            "won {mirror_won}, lost {mirror_lost}"
        );
    }

    #[test]
    fn temperature_holds_the_refit_ess() {
        let log_l: Vec<f64> = (0..256).map(|i| -(i as f64) * 0.5).collect();
        let zeros = vec![0.0; 256];
        let t = choose_temperature(&log_l, &zeros, 256.0 / 6.0);
        let e = ess(&tempered(&log_l, &zeros, t));
        assert!(t > 1.0 && (256.0 / 6.0..256.0 / 4.0).contains(&e), "T {t}, ESS {e}");
        // Already broad enough: T = 1.
        let flat = vec![0.0; 256];
        assert_eq!(choose_temperature(&flat, &zeros, 40.0), 1.0);
    }
}
