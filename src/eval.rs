//! Runs methods over the frames or windows of a scene, computes the metrics of BRIEF §3 and
//! formats them as a table or JSON.
//!
//! Units of estimation: per frame (`window = 1`, the paper's setting), per window of N frames,
//! or the whole clip. Camera metrics are averaged over estimates (one per window); `e_2d_px`
//! and `mpjpe_mm` over every joint of every frame. `failures` counts estimates with no answer
//! or a camera more than 10° off.
//!
//! Determinism: window `w` of method `m` draws from ChaCha8 seeded with `seed`, stream
//! `w · 64 + m.stream()` (a number fixed per method, not its place in the list), whatever thread
//! runs it and whichever other methods run beside it.

use std::time::Instant;

use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::estimate::probtri::likelihood::LikelihoodKind;
use crate::estimate::probtri::{run_pt, Init, PtOptions, StageTimes};
use crate::estimate::{run_baseline, BaselineOptions, Estimate, EstimateError, Method};
pub use crate::geometry::metrics::median;
use crate::geometry::metrics::{camera_error, procrustes_errors, CameraError};
use crate::geometry::Gauge;
use crate::scene::Skeleton3;
use crate::scene::{Frame, Reference3d, Scene};
use crate::trace::Trace;

/// Frames per estimate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Window {
    Frames(usize),
    All,
}

impl std::str::FromStr for Window {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "all" {
            return Ok(Self::All);
        }
        match s.parse::<usize>() {
            Ok(n) if n >= 1 => Ok(Self::Frames(n)),
            _ => Err(format!(
                "window must be a positive number of frames or `all`, got {s:?}"
            )),
        }
    }
}

#[derive(Clone, Debug)]
pub struct EvalOptions {
    pub methods: Vec<Method>,
    pub window: Window,
    pub seed: u64,
    pub baseline: BaselineOptions,
    /// Options of `pt`; `pt-points` uses the same with the point likelihood.
    pub pt: PtOptions,
    /// Keep the trace of this window (index) of each PT method.
    pub trace_window: Option<usize>,
    /// A user's heatmaps, `[frame][camera]`, for the PT methods.
    pub heatmaps: Option<std::sync::Arc<crate::scene::heatmap::FrameHeatmaps>>,
    /// Set, the runs not yet started are skipped (each an [`EstimateError::Cancelled`]): the app
    /// drops an evaluation it no longer shows without waiting for it.
    pub cancel: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

impl EvalOptions {
    pub fn new(methods: Vec<Method>, window: Window, seed: u64) -> Self {
        Self {
            methods,
            window,
            seed,
            baseline: BaselineOptions::default(),
            pt: PtOptions::default(),
            trace_window: None,
            heatmaps: None,
            cancel: None,
        }
    }

    /// The PT options `method` runs with (`pt-points` scores with the points likelihood);
    /// `None` for a baseline.
    pub fn pt_of(&self, method: Method) -> Option<PtOptions> {
        match method {
            Method::Pt => Some(self.pt),
            Method::PtPoints => Some(self.pt.with_point_likelihood()),
            _ => None,
        }
    }
}

/// A camera rotation error above this counts the estimate as a failure.
pub const FAILURE_DEG: f64 = 10.0;

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct CameraReport {
    pub camera: String,
    pub rot_err_deg: f64,
    pub trans_dir_err_deg: f64,
    pub e_t_mm: f64,
    pub rot_err_deg_median: f64,
    pub e_2d_px: f64,
    pub e_2d_px_median: f64,
    /// Median distance from the camera's detections to the epipolar lines of the other views'
    /// (px, [`epipolar_distances_px`] under the estimated cameras): no triangulation, no
    /// ground truth.
    #[serde(default = "not_measured")]
    pub epipolar_px_median: f64,
}

fn not_measured() -> f64 {
    f64::NAN
}

/// `v` where it was measured (a mean or median of nothing is NaN).
fn measured(v: f64) -> Option<f64> {
    (!v.is_nan()).then_some(v)
}

/// An estimate that failed: no answer, or a camera more than 10° off.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailedWindow {
    /// Index (into the scene's frames) of the estimate's first frame.
    pub first_frame: usize,
    /// Why: the error where the method gave none, else the worst camera's rotation error.
    pub why: String,
}

/// One estimate of a method (a frame, or a window of frames), so that a clip's errors can be
/// followed frame by frame. `None` where the value does not exist: no ground truth, or no
/// answer.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WindowReport {
    /// Index (into the scene's frames) of the estimate's first frame.
    pub first_frame: usize,
    /// Frames the estimate pooled.
    pub frames: usize,
    /// Per camera, its rotation error (°; camera 0, the gauge, is 0).
    pub rot_err_deg: Vec<Option<f64>>,
    /// The worst camera's rotation error (°).
    pub worst_rot_err_deg: Option<f64>,
    /// The mean joint error (mm) and mean reprojection error (px) over the window's joints, and
    /// the median epipolar distance (px) of its detections.
    pub mpjpe_mm: Option<f64>,
    pub e_2d_px: Option<f64>,
    pub epipolar_px_median: Option<f64>,
    /// Wall time of the estimate.
    pub seconds: f64,
    /// Why the estimate failed, as in [`MethodReport::failed_windows`]; `None` where it did not.
    pub failed: Option<String>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct MethodReport {
    pub name: String,
    pub rot_err_deg: f64,
    pub trans_dir_err_deg: f64,
    pub e_r: f64,
    pub e_t_mm: f64,
    pub e_2d_px: f64,
    /// [`CameraReport::epipolar_px_median`] over every camera's detections.
    #[serde(default = "not_measured")]
    pub epipolar_px_median: f64,
    pub mpjpe_mm: f64,
    /// MPJPE after aligning each frame's estimated skeleton to the reference by a similarity
    /// (Procrustes, "PA-MPJPE"): the error of the skeleton's shape alone, without the
    /// position, orientation and scale that the estimated cameras give it in camera 0's frame.
    pub pa_mpjpe_mm: f64,
    /// MPJPE of the volume readout (soft-argmax of the weighted-average 3D heatmap), for
    /// Probabilistic Triangulation with a heatmap likelihood.
    pub mpjpe_volume_mm: Option<f64>,
    /// Mean wall time per estimate.
    pub seconds: f64,
    /// Mean wall time per estimate of each stage of Probabilistic Triangulation.
    #[serde(default)]
    pub stage_seconds: Option<StageTimes>,
    pub failures: usize,
    /// Each failed estimate, in order.
    #[serde(default)]
    pub failed_windows: Vec<FailedWindow>,
    pub per_camera: Vec<CameraReport>,
    /// Estimates made (windows).
    pub estimates: usize,
    /// Median over estimates of the worst camera's rotation error.
    pub worst_rot_err_deg_median: f64,
    /// Why estimates failed: each distinct reason once, with its count.
    pub notes: Vec<String>,
    /// Every estimate, in order.
    #[serde(default)]
    pub windows: Vec<WindowReport>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct EvalReport {
    pub dataset: String,
    pub frames: usize,
    pub window: String,
    pub reference_3d: Reference3d,
    /// Whether the scene has ground-truth cameras (else every camera error is NaN).
    #[serde(default)]
    pub ground_truth_cameras: bool,
    pub methods: Vec<MethodReport>,
    /// The seed every method's random choices flowed from (`--seed`); `None` where the runs
    /// were not made here (a trace file without one).
    #[serde(default)]
    pub seed: Option<u64>,
    /// The options of the PT runs (`pt`'s; `pt-points` scores with the points likelihood), where
    /// the report has any.
    #[serde(default)]
    pub pt: Option<PtOptions>,
}

/// One method's result on one window, with its metrics inputs.
pub struct WindowResult {
    pub result: Result<Estimate, EstimateError>,
    pub seconds: f64,
    pub volume_joints: Option<Vec<Skeleton3>>,
    pub trace: Option<Trace>,
    /// Where a `pt` run's time went (not in the trace, which a clock must not change).
    pub stages: Option<StageTimes>,
}

fn windows(frames: usize, window: Window) -> Vec<std::ops::Range<usize>> {
    let size = match window {
        Window::All => frames.max(1),
        Window::Frames(n) => n,
    };
    (0..frames).step_by(size).map(|s| s..(s + size).min(frames)).collect()
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Root mean square, in order; NaN when empty.
pub fn rms(values: impl IntoIterator<Item = f64>) -> f64 {
    let (sum, n) = values.into_iter().fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}

/// Reprojection errors (pixels) of an estimate's joints through its cameras, per camera. A joint
/// behind a camera, or past where its lens folds the image back
/// ([`crate::geometry::camera::Distortion::unfolded_at`]), has no pixel there and is left out:
/// the folded pixel lies back inside the image, where it could sit on the detection and read
/// as a small error.
pub fn reprojection_errors(scene: &Scene, frames: &[Frame], estimate: &Estimate) -> Vec<Vec<f64>> {
    let mut out = vec![Vec::new(); scene.cameras.len()];
    for (frame, joints) in frames.iter().zip(&estimate.joints) {
        for (k, (view, camera)) in frame.views.iter().zip(&scene.cameras).enumerate() {
            for (obs, joint) in view.iter().zip(joints) {
                let (Some(o), Some(p)) = (obs, joint) else {
                    continue;
                };
                if let Some(pixel) = camera.project_to_drawn_pixel(&estimate.camera_from_cam0[k], p) {
                    out[k].push((pixel - o.pixel).norm());
                }
            }
        }
    }
    out
}

/// Runs every method on every window; results by method, then window.
pub fn run_methods(scene: &Scene, options: &EvalOptions, progress: &(dyn Fn() + Sync)) -> Vec<Vec<WindowResult>> {
    let gauge_truth: Option<Vec<Isometry3<f64>>> = scene.camera_from_world.as_ref().and_then(|poses| {
        let gauge = Gauge::from_poses(poses).ok()?;
        Some(poses.iter().map(|p| gauge.normalize_pose(p)).collect())
    });
    let focal: Vec<f64> = scene.cameras.iter().map(|c| c.intrinsics.mean_focal()).collect();
    let ranges = windows(scene.frames.len(), options.window);
    options
        .methods
        .iter()
        .map(|&method| {
            ranges
                .par_iter()
                .enumerate()
                .map(|(w, range)| {
                    if options
                        .cancel
                        .as_ref()
                        .is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed))
                    {
                        progress();
                        return WindowResult {
                            result: Err(EstimateError::Cancelled),
                            seconds: 0.0,
                            volume_joints: None,
                            trace: None,
                            stages: None,
                        };
                    }
                    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
                    rng.set_stream((w as u64) * 64 + method.stream());
                    let frames = &scene.frames[range.clone()];
                    let start = Instant::now();
                    let (result, volume_joints, trace, stages) = match method {
                        Method::Pt | Method::PtPoints => {
                            let pt = options.pt_of(method).expect("PT methods have PT options");
                            match run_pt(
                                frames,
                                &scene.cameras,
                                gauge_truth.as_deref(),
                                options.heatmaps.as_ref().map(|h| &h[range.clone()]),
                                &pt,
                                &mut rng,
                            ) {
                                Ok(r) => {
                                    let keep = options.trace_window == Some(w);
                                    let volume = r.trace.joints_volume.clone();
                                    let trace = keep.then_some(r.trace).map(|mut trace| {
                                        trace.seed = Some(options.seed);
                                        trace
                                    });
                                    (Ok(r.estimate), volume, trace, Some(r.stages))
                                }
                                Err(e) => (Err(e), None, None, None),
                            }
                        }
                        _ => (
                            run_baseline(
                                method,
                                frames,
                                &focal,
                                gauge_truth.as_deref(),
                                &options.baseline,
                                &mut rng,
                            ),
                            None,
                            None,
                            None,
                        ),
                    };
                    let seconds = start.elapsed().as_secs_f64();
                    progress();
                    WindowResult {
                        result,
                        seconds,
                        volume_joints,
                        trace,
                        stages,
                    }
                })
                .collect()
        })
        .collect()
}

/// Every method the scene supports (those needing ground truth only when it has some), in
/// [`Method::ALL`] order: the default of `triscope eval` and of the app.
pub fn default_methods(scene: &Scene) -> Vec<Method> {
    Method::ALL
        .into_iter()
        .filter(|m| scene.camera_from_world.is_some() || !m.needs_ground_truth())
        .collect()
}

/// Number of method × window runs an evaluation makes (for progress bars).
pub fn run_count(scene: &Scene, options: &EvalOptions) -> usize {
    options.methods.len() * windows(scene.frames.len(), options.window).len()
}

/// Per camera, the median distance in pixels from its detections to the epipolar lines of the
/// same joint's detections in every other camera, over all frames, under `camera_from_world`
/// (`geometry::epipolar`); `None` for a camera that shares no joint with another. A check of a
/// calibration against the detections that needs no triangulation.
pub fn epipolar_medians_px(scene: &Scene, camera_from_world: &[Isometry3<f64>]) -> Vec<Option<f64>> {
    epipolar_distances_px(scene, &scene.frames, camera_from_world)
        .into_iter()
        .map(|distances| (!distances.is_empty()).then(|| median(&distances)))
        .collect()
}

/// Per camera `b`, the distance in pixels from each of its detections in `frames` to the
/// epipolar line of the same joint's detection in each other camera, under `camera_from_world`
/// (any common frame: camera 0's will do). A detection whose line lies wholly behind a camera
/// has none (`geometry::epipolar`).
pub fn epipolar_distances_px(scene: &Scene, frames: &[Frame], camera_from_world: &[Isometry3<f64>]) -> Vec<Vec<f64>> {
    let k = scene.cameras.len().min(camera_from_world.len());
    (0..k)
        .map(|b| {
            let mut distances = Vec::new();
            for frame in frames {
                for a in (0..k).filter(|&a| a != b) {
                    for (oa, ob) in frame.views[a].iter().zip(&frame.views[b]) {
                        let (Some(oa), Some(ob)) = (oa, ob) else { continue };
                        distances.extend(crate::geometry::epipolar::epipolar_distance_of_normalized_px(
                            &camera_from_world[a],
                            oa.normalized,
                            &scene.cameras[b],
                            &camera_from_world[b],
                            ob.normalized,
                        ));
                    }
                }
            }
            distances
        })
        .collect()
}

/// Evaluates methods on a scene.
pub fn evaluate(scene: &Scene, options: &EvalOptions, progress: &(dyn Fn() + Sync)) -> EvalReport {
    evaluate_traced(scene, options, progress).0
}

/// Evaluates methods on a scene and returns the traces kept (`options.trace_window`), by
/// method.
pub fn evaluate_traced(
    scene: &Scene,
    options: &EvalOptions,
    progress: &(dyn Fn() + Sync),
) -> (EvalReport, Vec<(Method, Trace)>) {
    let (report, mut results) = evaluate_runs(scene, options, progress);
    let traces = options
        .methods
        .iter()
        .zip(results.iter_mut())
        .flat_map(|(m, per_window)| {
            per_window
                .iter_mut()
                .filter_map(|w| w.trace.take())
                .map(|t| (*m, t))
                .collect::<Vec<_>>()
        })
        .collect();
    (report, traces)
}

/// The report of results computed elsewhere (a trace file's answers), each on the whole of
/// `scene` (cut to their window) as one estimate.
pub fn report_of_results(scene: &Scene, results: &[(Method, WindowResult)]) -> EvalReport {
    report(
        scene,
        Window::Frames(scene.frames.len()),
        results
            .iter()
            .map(|(method, result)| (*method, std::slice::from_ref(result))),
    )
}

/// Evaluates methods on a scene and returns the report with every method's raw results (by
/// method, then window), estimates and kept traces included: what the app draws.
pub fn evaluate_runs(
    scene: &Scene,
    options: &EvalOptions,
    progress: &(dyn Fn() + Sync),
) -> (EvalReport, Vec<Vec<WindowResult>>) {
    let results = run_methods(scene, options, progress);
    let mut report = report(
        scene,
        options.window,
        options.methods.iter().copied().zip(results.iter().map(Vec::as_slice)),
    );
    report.seed = Some(options.seed);
    // `pt`'s where it ran, else `pt-points`'.
    report.pt = [Method::Pt, Method::PtPoints]
        .into_iter()
        .filter(|m| options.methods.contains(m))
        .find_map(|m| options.pt_of(m));
    (report, results)
}

/// The report of each method's results on the windows `window` cuts `scene` into.
fn report<'a>(
    scene: &Scene,
    window: Window,
    results: impl Iterator<Item = (Method, &'a [WindowResult])>,
) -> EvalReport {
    let ranges = windows(scene.frames.len(), window);
    let truth = scene
        .camera_from_world
        .as_ref()
        .and_then(|poses| Gauge::from_poses(poses).ok().map(|g| (g, poses)));
    let methods = results
        .map(|(method, per_window)| {
            summarize(
                scene,
                method,
                &ranges,
                per_window,
                truth.as_ref().map(|(g, p)| (g, p.as_slice())),
            )
        })
        .collect();
    EvalReport {
        dataset: scene.name.clone(),
        frames: scene.frames.len(),
        window: match window {
            Window::All => "all".into(),
            Window::Frames(n) => n.to_string(),
        },
        reference_3d: scene.reference,
        ground_truth_cameras: truth.is_some(),
        methods,
        seed: None,
        pt: None,
    }
}

fn summarize(
    scene: &Scene,
    method: Method,
    ranges: &[std::ops::Range<usize>],
    per_window: &[WindowResult],
    truth: Option<(&Gauge, &[Isometry3<f64>])>,
) -> MethodReport {
    let truth = truth.map(|(gauge, poses)| Truth {
        gauge,
        poses: poses.iter().map(|p| gauge.normalize_pose(p)).collect(),
        scale_mm: gauge.scale * scene.mm_per_unit,
    });
    let mut tallies = Tallies::new(scene.cameras.len());
    for (range, w) in ranges.iter().zip(per_window) {
        let frames = &scene.frames[range.clone()];
        let failures = tallies.failed_windows.len();
        let mut window = WindowReport {
            first_frame: range.start,
            frames: range.len(),
            rot_err_deg: vec![None; scene.cameras.len()],
            seconds: w.seconds,
            ..Default::default()
        };
        match &w.result {
            Ok(estimate) => {
                (window.e_2d_px, window.epipolar_px_median) = tallies.add_fit(scene, frames, estimate);
                if let Some(truth) = &truth {
                    (window.rot_err_deg, window.worst_rot_err_deg, window.mpjpe_mm) =
                        tallies.add_truth(scene, range.start, frames, w, estimate, truth);
                }
            }
            Err(err) => tallies.failed(range.start, err.to_string()),
        }
        window.failed = tallies.failed_windows[failures..].first().map(|f| f.why.clone());
        tallies.windows.push(window);
    }
    let scale_mm = truth.as_ref().map_or(f64::NAN, |t| t.scale_mm);
    tallies.report(scene, method, per_window, scale_mm)
}

/// The ground truth an estimate is measured against.
struct Truth<'a> {
    gauge: &'a Gauge,
    /// The cameras in `gauge`'s normalised frame.
    poses: Vec<Isometry3<f64>>,
    /// Millimetres per normalised unit.
    scale_mm: f64,
}

/// What a method's windows add up to, before their means and medians.
struct Tallies {
    /// Per camera, its error in every window that answered (with ground truth).
    per_camera_errors: Vec<Vec<CameraError>>,
    /// Per camera, reprojection errors and epipolar distances (px).
    reprojection: Vec<Vec<f64>>,
    epipolar: Vec<Vec<f64>>,
    /// Joint errors (mm): as estimated, after a similarity per frame, and of the volume's
    /// readout.
    joint_errors: Vec<f64>,
    aligned_errors: Vec<f64>,
    volume_errors: Vec<f64>,
    /// Each window's worst rotation error (°).
    worst: Vec<f64>,
    failed_windows: Vec<FailedWindow>,
    /// Why windows had no estimate, and how many, in the order first met.
    reasons: Vec<(String, usize)>,
    windows: Vec<WindowReport>,
}

impl Tallies {
    fn new(cameras: usize) -> Self {
        Self {
            per_camera_errors: vec![Vec::new(); cameras],
            reprojection: vec![Vec::new(); cameras],
            epipolar: vec![Vec::new(); cameras],
            joint_errors: Vec::new(),
            aligned_errors: Vec::new(),
            volume_errors: Vec::new(),
            worst: Vec::new(),
            failed_windows: Vec::new(),
            reasons: Vec::new(),
            windows: Vec::new(),
        }
    }

    /// A window from `first_frame` with no estimate, for `reason`.
    fn failed(&mut self, first_frame: usize, reason: String) {
        self.failed_windows.push(FailedWindow {
            first_frame,
            why: reason.clone(),
        });
        match self.reasons.iter_mut().find(|(r, _)| *r == reason) {
            Some((_, n)) => *n += 1,
            None => self.reasons.push((reason, 1)),
        }
    }

    /// The estimate's fit to the window's detections (no ground truth needed); returns the
    /// window's mean reprojection error and median epipolar distance (px).
    fn add_fit(&mut self, scene: &Scene, frames: &[Frame], estimate: &Estimate) -> (Option<f64>, Option<f64>) {
        let reprojection = reprojection_errors(scene, frames, estimate);
        let epipolar = epipolar_distances_px(scene, frames, &estimate.camera_from_cam0);
        let here = (
            measured(mean(&reprojection.concat())),
            measured(median(&epipolar.concat())),
        );
        for (k, errors) in reprojection.into_iter().enumerate() {
            self.reprojection[k].extend(errors);
        }
        for (k, distances) in epipolar.into_iter().enumerate() {
            self.epipolar[k].extend(distances);
        }
        here
    }

    /// The estimate against the ground truth: its cameras' errors, the window's failure where
    /// the worst is past [`FAILURE_DEG`], and its joints' and readout's errors against the
    /// reference. Returns the window's rotation error per camera and its worst (°, the value
    /// whose median the report gives), and its mean joint error (mm).
    fn add_truth(
        &mut self,
        scene: &Scene,
        first_frame: usize,
        frames: &[Frame],
        window: &WindowResult,
        estimate: &Estimate,
        truth: &Truth,
    ) -> (Vec<Option<f64>>, Option<f64>, Option<f64>) {
        let (gauge, truth_poses, scale_mm) = (truth.gauge, &truth.poses, truth.scale_mm);
        let cameras = self.per_camera_errors.len();
        let errors: Vec<CameraError> = (0..cameras)
            .map(|k| camera_error(&estimate.camera_from_cam0[k], &truth_poses[k]))
            .collect();
        // The worst camera and its error (0 when every error is NaN, as `f64::max` folds).
        let (worst_camera, worst_here) = (1..cameras).fold((None, 0.0), |(k, w), j| {
            if errors[j].rot_err_deg > w {
                (Some(j), errors[j].rot_err_deg)
            } else {
                (k, w)
            }
        });
        if worst_here > FAILURE_DEG || worst_here.is_nan() {
            let worst_camera = worst_camera.map_or("a camera", |k| scene.cameras[k].name.as_str());
            self.failed_windows.push(FailedWindow {
                first_frame,
                why: format!("{worst_camera} {worst_here:.1}° off"),
            });
        }
        self.worst.push(worst_here);
        let rot_err_deg = errors.iter().map(|e| measured(e.rot_err_deg)).collect();
        for (k, e) in errors.into_iter().enumerate() {
            self.per_camera_errors[k].push(e);
        }
        let joints_before = self.joint_errors.len();
        for (frame, joints) in frames.iter().zip(&estimate.joints) {
            let Some(reference) = &frame.joints_world else {
                continue;
            };
            let (mut estimated, mut referenced) = (Vec::new(), Vec::new());
            for (est, refp) in joints.iter().zip(reference) {
                if let (Some(e), Some(r)) = (est, refp) {
                    let r = gauge.normalize_point(r);
                    self.joint_errors.push((e - r).norm() * scale_mm);
                    estimated.push(*e);
                    referenced.push(r);
                }
            }
            self.aligned_errors.extend(
                procrustes_errors(&estimated, &referenced)
                    .into_iter()
                    .map(|e| e * scale_mm),
            );
        }
        if let Some(volume) = &window.volume_joints {
            for (frame, joints) in frames.iter().zip(volume) {
                let Some(reference) = &frame.joints_world else { continue };
                for (est, refp) in joints.iter().zip(reference) {
                    if let (Some(e), Some(r)) = (est, refp) {
                        self.volume_errors
                            .push((e - gauge.normalize_point(r)).norm() * scale_mm);
                    }
                }
            }
        }
        (
            rot_err_deg,
            measured(worst_here),
            measured(mean(&self.joint_errors[joints_before..])),
        )
    }

    /// The means and medians of the report.
    fn report(self, scene: &Scene, method: Method, per_window: &[WindowResult], scale_mm: f64) -> MethodReport {
        let cameras = scene.cameras.len();
        let field = |k: usize, f: &dyn Fn(&CameraError) -> f64| -> Vec<f64> {
            self.per_camera_errors[k].iter().map(f).collect()
        };
        let per_camera: Vec<CameraReport> = (0..cameras)
            .map(|k| CameraReport {
                camera: scene.cameras[k].name.clone(),
                rot_err_deg: mean(&field(k, &|e| e.rot_err_deg)),
                trans_dir_err_deg: mean(&field(k, &|e| e.trans_dir_err_deg)),
                e_t_mm: mean(&field(k, &|e| e.translation_distance * scale_mm)),
                rot_err_deg_median: median(&field(k, &|e| e.rot_err_deg)),
                e_2d_px: mean(&self.reprojection[k]),
                e_2d_px_median: median(&self.reprojection[k]),
                epipolar_px_median: median(&self.epipolar[k]),
            })
            .collect();
        let all_cameras = |f: &dyn Fn(&CameraError) -> f64| -> f64 {
            mean(&(1..cameras).flat_map(|k| field(k, f)).collect::<Vec<_>>())
        };
        let seconds: Vec<f64> = per_window.iter().map(|w| w.seconds).collect();
        let stages: Vec<&StageTimes> = per_window.iter().filter_map(|w| w.stages.as_ref()).collect();
        MethodReport {
            name: method.name().to_string(),
            rot_err_deg: all_cameras(&|e| e.rot_err_deg),
            trans_dir_err_deg: all_cameras(&|e| e.trans_dir_err_deg),
            e_r: all_cameras(&|e| e.quaternion_distance),
            e_t_mm: all_cameras(&|e| e.translation_distance * scale_mm),
            e_2d_px: mean(&self.reprojection.concat()),
            epipolar_px_median: median(&self.epipolar.concat()),
            mpjpe_mm: mean(&self.joint_errors),
            pa_mpjpe_mm: mean(&self.aligned_errors),
            mpjpe_volume_mm: (!self.volume_errors.is_empty()).then(|| mean(&self.volume_errors)),
            seconds: mean(&seconds),
            stage_seconds: (!stages.is_empty())
                .then(|| StageTimes::from_stages(|stage| mean(&stages.iter().map(|s| stage(s)).collect::<Vec<_>>()))),
            failures: self.failed_windows.len(),
            failed_windows: self.failed_windows,
            per_camera,
            estimates: per_window.len(),
            worst_rot_err_deg_median: median(&self.worst),
            notes: self.reasons.into_iter().map(|(r, n)| format!("{n}× {r}")).collect(),
            windows: self.windows,
        }
    }
}

/// `v` with `precision` decimals; from 10⁷ on (a failed method's errors run to 10¹⁴ px) in
/// scientific notation, so that a table's columns keep their width. The app's tables write
/// their figures by it too.
pub fn figure_text(v: f64, precision: usize) -> String {
    if v.is_finite() && v.abs() >= 1e7 {
        format!("{v:.1e}")
    } else {
        format!("{v:.precision$}")
    }
}

/// [`figure_text`], "-" where not measured.
fn cell(v: f64, precision: usize) -> String {
    if v.is_nan() {
        "-".into()
    } else {
        figure_text(v, precision)
    }
}

/// A figure of a [`MethodReport`] that a table shows: `triscope eval`'s text and Markdown
/// tables and the app's pick from these, each with its own titles and digits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Figure {
    ER,
    RotationError,
    WorstRotationMedian,
    TranslationError,
    TranslationDirection,
    E2d,
    Epipolar,
    Mpjpe,
    PaMpjpe,
    VolumeMpjpe,
    Seconds,
    Failures,
}

impl Figure {
    pub const ALL: [Figure; 12] = [
        Self::ER,
        Self::RotationError,
        Self::WorstRotationMedian,
        Self::TranslationError,
        Self::TranslationDirection,
        Self::E2d,
        Self::Epipolar,
        Self::Mpjpe,
        Self::PaMpjpe,
        Self::VolumeMpjpe,
        Self::Seconds,
        Self::Failures,
    ];

    /// The method's value; NaN where it was not measured.
    pub fn of(self, m: &MethodReport) -> f64 {
        match self {
            Self::ER => m.e_r,
            Self::RotationError => m.rot_err_deg,
            Self::WorstRotationMedian => m.worst_rot_err_deg_median,
            Self::TranslationError => m.e_t_mm,
            Self::TranslationDirection => m.trans_dir_err_deg,
            Self::E2d => m.e_2d_px,
            Self::Epipolar => m.epipolar_px_median,
            Self::Mpjpe => m.mpjpe_mm,
            Self::PaMpjpe => m.pa_mpjpe_mm,
            Self::VolumeMpjpe => m.mpjpe_volume_mm.unwrap_or(f64::NAN),
            Self::Seconds => m.seconds,
            Self::Failures => m.failures as f64,
        }
    }

    /// An error against ground-truth cameras (or the reference joints they give): tables of a
    /// scene without them leave it out, where it would read "-" on every row.
    pub fn needs_truth(self) -> bool {
        !matches!(self, Self::E2d | Self::Epipolar | Self::Seconds | Self::Failures)
    }

    /// A measured wall time, which differs from run to run.
    pub fn is_timing(self) -> bool {
        self == Self::Seconds
    }
}

/// The summary columns of [`format_table`] and [`format_markdown`] before "fail": the figure,
/// its title, the plain table's width and the digits written.
const SUMMARY_COLUMNS: [(Figure, &str, usize, usize); 11] = [
    (Figure::RotationError, "rot°", 9, 3),
    (Figure::WorstRotationMedian, "worst°md", 9, 3),
    (Figure::ER, "E_R", 8, 4),
    (Figure::TranslationError, "E_t mm", 9, 1),
    (Figure::TranslationDirection, "tdir°", 8, 2),
    (Figure::E2d, "E_2D px", 9, 2),
    (Figure::Epipolar, "epi px md", 9, 2),
    (Figure::Mpjpe, "MPJPE mm", 9, 1),
    (Figure::PaMpjpe, "PA mm", 8, 1),
    (Figure::VolumeMpjpe, "vol mm", 8, 1),
    (Figure::Seconds, "s/est", 9, 4),
];

/// A method's figures in [`SUMMARY_COLUMNS`]' order.
fn summary_cells(m: &MethodReport) -> [String; 11] {
    SUMMARY_COLUMNS.map(|(figure, _, _, digits)| cell(figure.of(m), digits))
}

/// The [`SUMMARY_COLUMNS`] a report shows, as (title, width, the method's cell).
fn shown_columns(report: &EvalReport) -> Vec<(&'static str, usize, usize)> {
    SUMMARY_COLUMNS
        .iter()
        .enumerate()
        .filter(|(_, (figure, ..))| report.ground_truth_cameras || !figure.needs_truth())
        .map(|(i, (_, title, width, _))| (*title, *width, i))
        .collect()
}

/// What the per-camera rows give, and one camera's figures in that order.
fn camera_heading(report: &EvalReport, separator: &str) -> String {
    let rotation = if report.ground_truth_cameras {
        format!("rotation error ° (mean / median){separator}")
    } else {
        String::new()
    };
    format!("per camera: {rotation}E_2D px (mean / median){separator}epipolar px (median)")
}

fn camera_cells(report: &EvalReport, c: &CameraReport, pair: &str, separator: &str) -> String {
    let rotation = if report.ground_truth_cameras {
        format!(
            "{}{pair}{}{separator}",
            cell(c.rot_err_deg, 2),
            cell(c.rot_err_deg_median, 2)
        )
    } else {
        String::new()
    };
    format!(
        "{rotation}{}{pair}{}{separator}{}",
        cell(c.e_2d_px, 1),
        cell(c.e_2d_px_median, 1),
        cell(c.epipolar_px_median, 1)
    )
}

/// The line that opens [`format_table`] and [`format_markdown`]: dataset, frames, window, 3D
/// reference.
fn report_heading(report: &EvalReport) -> String {
    let seed = report.seed.map_or_else(String::new, |s| format!(", seed {s}"));
    let mut out = format!(
        "{}: {}, window {}, 3D reference: {}{seed}\n",
        report.dataset,
        crate::counted(report.frames, "frame"),
        report.window,
        report.reference_3d.describe()
    );
    if let Some(pt) = &report.pt {
        let points = report.methods.iter().any(|m| m.name == Method::PtPoints.name());
        out += &format!("PT: {}\n", describe_pt(pt, points));
    }
    if !report.ground_truth_cameras {
        out +=
            "no ground-truth cameras: the errors against them are left out; E_2D and the epipolar distance need none\n";
    }
    out
}

/// A PT run's options as the CLI names them: what reproduces it beside the seed (`with_points`:
/// `pt-points` ran too, with the points likelihood).
pub fn describe_pt(pt: &PtOptions, with_points: bool) -> String {
    use crate::value_name;
    let kind = pt.likelihood.kind;
    let likelihood = if kind == LikelihoodKind::Points || !with_points {
        value_name(&kind)
    } else {
        format!("{} (pt-points: points)", value_name(&kind))
    };
    // The person search's size only where it runs (its default changed on 2026-12-23).
    let search = if pt.init == Init::Search {
        format!(
            ", search draws {}, search candidates {}",
            pt.search.per_camera, pt.search.candidates
        )
    } else {
        String::new()
    };
    format!(
        "init {}, {} samples × {} iterations, likelihood {likelihood}, strategy {}, proposal {}, output {}{search}",
        value_name(&pt.init),
        pt.samples,
        pt.iterations,
        value_name(&pt.strategy),
        value_name(&pt.proposal),
        value_name(&pt.output)
    )
}

/// The report as Markdown (for a paper or an issue): the columns of [`format_table`] in one
/// table, then each camera's rotation and reprojection error (mean / median) and epipolar
/// distance (median) in another.
pub fn format_markdown(report: &EvalReport) -> String {
    let columns = shown_columns(report);
    let mut out = report_heading(report) + "\n";
    let titles: Vec<&str> = columns.iter().map(|(title, _, _)| *title).collect();
    out += &format!("| method | {} | fail |\n", titles.join(" | "));
    out += &format!("|---|{}\n", "---:|".repeat(columns.len() + 1));
    for m in &report.methods {
        let cells = summary_cells(m);
        let shown: Vec<&str> = columns.iter().map(|(_, _, i)| cells[*i].as_str()).collect();
        out += &format!(
            "| {} | {} | {}/{} |\n",
            m.name,
            shown.join(" | "),
            m.failures,
            m.estimates
        );
    }
    let cameras: Vec<&str> = report
        .methods
        .first()
        .map(|m| m.per_camera.iter().map(|c| c.camera.as_str()).collect())
        .unwrap_or_default();
    out += &format!("\n{}\n\n| method |", camera_heading(report, " · "));
    for c in &cameras {
        out += &format!(" {c} |");
    }
    out += &format!("\n|---|{}\n", "---:|".repeat(cameras.len()));
    for m in &report.methods {
        out += &format!("| {} |", m.name);
        for c in &m.per_camera {
            out += &format!(" {} |", camera_cells(report, c, " / ", " · "));
        }
        out += "\n";
    }
    out
}

/// The report as an aligned table, one method per row, then per-camera rows.
pub fn format_table(report: &EvalReport) -> String {
    let columns = shown_columns(report);
    let mut out = report_heading(report);
    let right = |cell: &dyn Fn(usize) -> String| -> String {
        columns
            .iter()
            .map(|(_, width, i)| format!(" {:>width$}", cell(*i)))
            .collect()
    };
    out += &format!(
        "{:<11}{} {:>8}\n",
        "method",
        right(&|i| SUMMARY_COLUMNS[i].1.to_string()),
        "fail"
    );
    for m in &report.methods {
        let cells = summary_cells(m);
        out += &format!(
            "{:<11}{} {:>4}/{:<3}\n",
            m.name,
            right(&|i| cells[i].clone()),
            m.failures,
            m.estimates,
        );
    }
    out += &format!("\n{}\n", camera_heading(report, ", "));
    for m in &report.methods {
        let cams: Vec<String> = m
            .per_camera
            .iter()
            .map(|c| format!("{} {}", c.camera, camera_cells(report, c, "/", " ")))
            .collect();
        out += &format!("{:<11} {}\n", m.name, cams.join("  "));
    }
    for m in &report.methods {
        if let Some(stages) = &m.stage_seconds {
            let text = stages.describe(|seconds| format!("{:.1}", 1e3 * seconds));
            out += &format!("time by stage, mean per estimate: {}: {text}\n", m.name);
        }
    }
    for m in &report.methods {
        for n in &m.notes {
            out += &format!("note: {}: {n}\n", m.name);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::{Camera, Distortion, Intrinsics};
    use crate::scene::{Observation, Reference3d, JOINT_COUNT};
    use nalgebra::{Point3, Vector2};

    #[test]
    fn a_joint_past_the_lens_fold_has_no_reprojection_error() {
        // k1 = −0.35 folds the image back past r ≈ 0.976: a joint at r = 1.2 is imaged at
        // r = 1.2 (1 − 0.35 · 1.44) ≈ 0.595, back inside.
        let camera = Camera {
            name: "wide".into(),
            image_size: [1000.0, 1000.0],
            intrinsics: Intrinsics {
                fx: 400.0,
                fy: 400.0,
                cx: 500.0,
                cy: 500.0,
                skew: 0.0,
            },
            distortion: Distortion {
                k1: -0.35,
                ..Default::default()
            },
        };
        let identity = Isometry3::identity();
        let inside = Point3::new(0.5, 0.0, 1.0);
        let past = Point3::new(1.2, 0.0, 1.0);
        let folded = camera.project_to_pixel(&identity, &past).expect("in front");
        assert!(folded.x < 500.0 + 400.0 * 0.976, "{folded:?}");
        let mut view: crate::scene::View = Default::default();
        let detected_at = camera.project_to_pixel(&identity, &inside).unwrap() + Vector2::new(3.0, 0.0);
        view[0] = Observation::from_pixel(&camera, detected_at, 1.0);
        // A detection exactly where the far joint's folded pixel lands.
        view[1] = Observation::from_pixel(&camera, folded, 1.0);
        let mut joints: crate::scene::Skeleton3 = [None; JOINT_COUNT];
        joints[0] = Some(inside);
        joints[1] = Some(past);
        let scene = Scene {
            name: "fold".into(),
            cameras: vec![camera],
            camera_from_world: None,
            frames: vec![Frame {
                number: 0,
                views: vec![view],
                joints_world: None,
            }],
            reference: Reference3d::None,
            mm_per_unit: 1000.0,
            warnings: Vec::new(),
            keypoints: None,
            camera_keypoints: Vec::new(),
            calibration_sections: Vec::new(),
        };
        let estimate = Estimate {
            camera_from_cam0: vec![identity],
            joints: vec![joints],
        };
        let errors = reprojection_errors(&scene, &scene.frames, &estimate);
        assert_eq!(errors.len(), 1);
        assert_eq!(errors[0].len(), 1, "{errors:?}");
        assert!((errors[0][0] - 3.0).abs() < 1e-9, "{errors:?}");
    }

    #[test]
    fn the_table_keeps_its_columns_and_leaves_out_the_errors_it_cannot_measure() {
        let method = |name: &str, e_2d_px: f64| MethodReport {
            name: name.into(),
            e_2d_px,
            estimates: 1,
            ..Default::default()
        };
        let report = EvalReport {
            methods: vec![method("calibrated", 17.71), method("ransac8", 2.362e14)],
            ..Default::default()
        };
        let table = format_table(&report);
        let rows: Vec<&str> = table.lines().skip_while(|l| !l.starts_with("method")).take(3).collect();
        assert!(rows[2].contains(" 2.4e14 "), "{table}");
        assert!(rows[1].contains(" 17.71 "), "{table}");
        // The rows end their figures' columns at the same places (the names are left-aligned).
        let ends = |line: &str| -> Vec<usize> {
            line.char_indices()
                .filter(|(i, c)| !c.is_whitespace() && line[i + c.len_utf8()..].starts_with(' '))
                .map(|(i, c)| line[..i + c.len_utf8()].chars().count())
                .collect()
        };
        assert_eq!(ends(rows[1])[1..], ends(rows[2])[1..], "{table}");
        let width = |line: &str| line.chars().count();
        assert_eq!(
            (width(rows[1]), width(rows[2])),
            (width(rows[0]), width(rows[0])),
            "{table}"
        );
        // No ground-truth cameras: no columns of errors against them, and the heading says so.
        assert!(
            table.contains("\nno ground-truth cameras: the errors against them are left out"),
            "{table}"
        );
        assert!(
            rows[0].starts_with("method        E_2D px epi px md     s/est"),
            "{table}"
        );
        assert!(
            table.contains("\nper camera: E_2D px (mean / median), epipolar px (median)\n"),
            "{table}"
        );
        let with_truth = format_table(&EvalReport {
            ground_truth_cameras: true,
            ..report.clone()
        });
        let header = with_truth.lines().find(|l| l.starts_with("method")).unwrap();
        assert!(
            header.contains(" rot° ") && header.contains(" MPJPE mm "),
            "{with_truth}"
        );
        assert!(!with_truth.contains("no ground-truth cameras"), "{with_truth}");
        assert_eq!(cell(f64::NAN, 2), "-");
        assert_eq!(cell(-3.0e8, 1), "-3.0e8");
        assert_eq!(cell(9_999_999.0, 1), "9999999.0");
    }
}
