//! The triscope command line: `app` (the debugger; also what runs without a subcommand),
//! `snapshot` (the app rendered headless to a PNG), `eval` (metrics as a table or JSON), `info`
//! (what a dataset holds), `calibrate` (export a calibration) and `bench` (PT timings).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use triscope::estimate::bundle::Robust;
use triscope::estimate::probtri::likelihood::{LikelihoodKind, LikelihoodOptions};
use triscope::estimate::probtri::search::SearchOptions;
use triscope::estimate::probtri::{Init, Output, ProposalKind, PtOptions, Strategy};
use triscope::estimate::{BaselineOptions, Method};
use triscope::eval::{evaluate_traced, format_markdown, format_table, run_count, EvalOptions, Window};
use triscope::scene::heatmap::{FrameHeatmaps, HeatmapOptions};
use triscope::scene::io::dataset::load_dataset_with;
use triscope::scene::skeleton::SourceLayout;
use triscope::scene::synthetic::{generate, Motion, NoiseModel, Preset, SyntheticOptions};
use triscope::scene::Scene;

/// The bundled real demo (Pose2Sim balancing, 4 cameras, 100 frames).
const BUNDLED_DATASET: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/pose2sim-balancing");

#[derive(Parser)]
#[command(
    name = "triscope",
    version,
    about = "Uncalibrated multi-view 3D human pose: Probabilistic Triangulation and its baselines"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[cfg(feature = "gui")]
impl Cli {
    fn app_config(self) -> triscope::app::AppConfig {
        match self.command {
            Some(Command::App(args)) => args.config(),
            _ => triscope::app::AppConfig::default(),
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Open the visual debugger (the default without a subcommand).
    #[cfg(feature = "gui")]
    App(AppArgs),
    /// Render the app without a display and save it as a PNG.
    #[cfg(feature = "gui")]
    Snapshot(SnapshotArgs),
    /// Time the app's frames (headless, 3D view) with many hypotheses drawn.
    #[cfg(feature = "gui")]
    BenchUi {
        /// Samples per iteration (the hypotheses drawn).
        #[arg(long, default_value_t = 1024)]
        hypotheses: usize,
        /// Frames to time.
        #[arg(long, default_value_t = 60)]
        frames: usize,
        /// Window size in pixels, `WxH`.
        #[arg(long, default_value = "1600x1000")]
        size: String,
    },
    /// Run methods over a dataset or a synthetic scene and print their metrics.
    Eval(EvalArgs),
    /// Summarise a dataset or synthetic scene: cameras, frames, detections, warnings.
    Info(SceneArgs),
    /// Estimate the cameras from the person alone (whole clip) and write a Pose2Sim/Anipose
    /// calibration.
    Calibrate(CalibrateArgs),
    /// Time Probabilistic Triangulation (medians) and how it scales with M, K and the cube.
    Bench {
        /// Runs per measurement.
        #[arg(long, default_value_t = 9)]
        repeats: usize,
        /// Only the one-frame and whole-clip timings, not how they scale.
        #[arg(long)]
        headline: bool,
    },
}

#[cfg(feature = "gui")]
#[derive(Args, Clone)]
struct AppArgs {
    /// A Pose2Sim-style folder or a FreeMoCap recording. Default: the bundled demo.
    #[arg(long, conflicts_with = "synthetic")]
    dataset: Option<PathBuf>,
    /// A synthetic scene instead of a dataset (4 px noise, 5% outliers).
    #[arg(long, value_enum)]
    synthetic: Option<Preset>,
    /// The dataset's keypoint layout, as `eval --keypoints` (auto: as the detections say).
    #[arg(long, value_enum, default_value_t = KeypointsArg::Auto, requires = "dataset")]
    keypoints: KeypointsArg,
    /// Seed of the synthetic scene and of the methods.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The frame shown first (index).
    #[arg(long, default_value_t = 0)]
    frame: usize,
    /// The page shown first.
    #[arg(long, value_enum, default_value = "overview")]
    view: triscope::app::Tab,
    /// The trace iteration shown first (default: the last).
    #[arg(long)]
    iteration: Option<usize>,
    /// How the Plots page lays out an iteration's samples.
    #[arg(long, value_enum, default_value = "pca")]
    embedding: triscope::app::plots::EmbeddingKind,
    /// Skip the whole-clip evaluation that fills the table.
    #[arg(long)]
    no_clip: bool,
    /// Show the traces of a trace file (`triscope eval --trace`, computed on this scene)
    /// instead of running the methods first.
    #[arg(long)]
    trace: Option<PathBuf>,
    /// A folder of your heatmaps for the scene (camNN/FRAME.npy or camNN.npz, with their pixel
    /// mappings; as `eval --heatmaps`), scored by `pt` and shown instead of rendered ones.
    #[arg(long)]
    heatmaps: Option<PathBuf>,
    /// The channel order of `--heatmaps` (and of heatmaps opened from the File menu), as `eval
    /// --heatmap-joints`.
    #[arg(long, value_enum, default_value_t = HeatmapJointsArg::Auto)]
    heatmap_joints: HeatmapJointsArg,
    /// Draw this start candidate of the traced method (0-based, in the order of the trace's
    /// `start_candidates` and the *Start candidates* list) in the 3D views.
    #[arg(long)]
    start_candidate: Option<usize>,
    /// Select this detection of the first frame shown, `CAMERA:JOINT` by name (`cam_01:head`):
    /// ringed, with its epipolar lines in the other views and its numbers in the side panel.
    #[arg(long, value_name = "CAMERA:JOINT")]
    detection: Option<String>,
    /// Select this pixel of a camera's view, `CAMERA:X,Y` (`cam_01:757.8,328.7`): its epipolar
    /// lines in the other views and its ray in the 3D view.
    #[arg(long, value_name = "CAMERA:X,Y", conflicts_with = "detection")]
    point: Option<String>,
}

#[cfg(feature = "gui")]
impl AppArgs {
    fn config(&self) -> triscope::app::AppConfig {
        use triscope::app::model::{RunSettings, SceneSource};
        let source = match (&self.dataset, self.synthetic) {
            (Some(dir), _) => SceneSource::Dataset(dir.clone(), self.keypoints.layout()),
            (None, Some(preset)) => SceneSource::Synthetic(SyntheticOptions {
                preset,
                seed: self.seed,
                noise: NoiseModel::pixels(4.0, 0.05),
                ..SyntheticOptions::default()
            }),
            (None, None) => SceneSource::Demo,
        };
        triscope::app::AppConfig {
            source,
            settings: RunSettings {
                first_frame: self.frame,
                seed: self.seed,
                ..RunSettings::default()
            },
            tab: self.view,
            iteration: self.iteration,
            embedding: self.embedding,
            evaluate_clip: !self.no_clip,
            trace: self.trace.clone(),
            heatmaps: self.heatmaps.clone(),
            heatmap_joints: self.heatmap_joints.joints(),
            start_candidate: self.start_candidate,
            detection: self.detection.clone(),
            point: self.point.clone(),
            ..Default::default()
        }
    }
}

#[cfg(feature = "gui")]
#[derive(Args, Clone)]
struct SnapshotArgs {
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
    /// Image size in pixels, `WxH`.
    #[arg(long, default_value = "1600x1000")]
    size: String,
    /// Show measured times as "—" (images independent of the clock).
    #[arg(long)]
    hide_timings: bool,
    #[command(flatten)]
    app: AppArgs,
}

#[cfg(feature = "gui")]
fn parse_size(text: &str) -> Result<(u32, u32), String> {
    text.split_once('x')
        .and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)))
        .filter(|&(w, h)| (64..=8192).contains(&w) && (64..=8192).contains(&h))
        .ok_or_else(|| format!("--size {text}: expected WxH, 64 to 8192 pixels each, e.g. 1600x1000"))
}

#[cfg(feature = "gui")]
fn bench_ui(hypotheses: usize, frames: usize, size: &str) -> Result<(), String> {
    let (w, h) = parse_size(size)?;
    let t = triscope::app::snapshot::bench_frames(hypotheses.clamp(1, 65536), frames, [w, h])?;
    println!(
        "3D view, {w}×{h}, {} hypotheses ({} segments), {} frames: egui pass {:.2} ms, GPU render + readback {:.2} ms (medians)",
        t.hypotheses, t.segments, t.frames, t.ui_ms, t.render_ms
    );
    Ok(())
}

#[cfg(feature = "gui")]
fn snapshot(args: SnapshotArgs) -> Result<(), String> {
    let (w, h) = parse_size(&args.size)?;
    image::ImageFormat::from_path(&args.out).map_err(|e| {
        format!(
            "--out {}: {e} (PNG is what the README's screenshots use)",
            args.out.display()
        )
    })?;
    check_writable(&args.out, "--out")?;
    let mut config = args.app.config();
    config.hide_timings = args.hide_timings;
    let start = std::time::Instant::now();
    let image = triscope::app::snapshot::render(config, [w, h])?;
    image
        .save(&args.out)
        .map_err(|e| format!("{}: {e}", args.out.display()))?;
    eprintln!(
        "wrote {} ({w}×{h}) in {:.1} s",
        args.out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

#[derive(Args, Clone)]
struct SceneArgs {
    /// A Pose2Sim-style folder (pose/camNN_json, calibration/*.toml) or a FreeMoCap recording
    /// (output_data/raw_data/*_2dData_….npy, *calibration*.toml). Default: the bundled demo.
    #[arg(long, conflicts_with = "synthetic")]
    dataset: Option<PathBuf>,
    /// A synthetic scene instead of a dataset.
    #[arg(long, value_enum)]
    synthetic: Option<Preset>,
    /// Frames to use, `A:B` (indices, B exclusive; either may be omitted).
    #[arg(long)]
    frames: Option<String>,
    /// Use the first K cameras (synthetic: generate K cameras).
    #[arg(long)]
    cameras: Option<usize>,
    /// Seed for synthetic scenes and for every random choice of the methods.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Synthetic: Gaussian pixel noise, standard deviation in pixels.
    #[arg(long, default_value_t = 0.0)]
    noise_px: f64,
    /// Synthetic: probability that a joint is an outlier.
    #[arg(long, default_value_t = 0.0)]
    outliers: f64,
    /// Synthetic: probability that a joint is missing.
    #[arg(long, default_value_t = 0.0)]
    missing: f64,
    /// Synthetic: probability that a view swaps left and right.
    #[arg(long, default_value_t = 0.0)]
    swaps: f64,
    /// Synthetic: motion source.
    #[arg(long, value_enum, default_value_t = Motion::Walk)]
    motion: Motion,
    /// A dataset's keypoint layout. `auto` tells OpenPose's BODY_25 from BODY_25B (both 25
    /// keypoints) by where the subject's ankles lie; 26 keypoints are HALPE_26's (Pose2Sim's
    /// and Sports2D's default model), 68 and 136 AlphaPose's HALPE_68 and HALPE_136, 17 COCO's,
    /// 133 COCO-133's (whole body), 33 BlazePose's (MediaPipe).
    #[arg(long, value_enum, default_value_t = KeypointsArg::Auto)]
    keypoints: KeypointsArg,
    /// Use no ground truth: the scene's cameras and 3D reference are left out, its intrinsics
    /// kept, as on a recording without a calibration's extrinsics (what a user of their own
    /// recording sees: no errors against ground truth, E_2D and the epipolar distance).
    #[arg(long)]
    ignore_ground_truth: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum HeatmapJointsArg {
    Auto,
    H36m,
    Coco17,
}

impl HeatmapJointsArg {
    fn joints(self) -> Option<triscope::scene::io::heatmaps::HeatmapJoints> {
        use triscope::scene::io::heatmaps::HeatmapJoints;
        match self {
            Self::Auto => None,
            Self::H36m => Some(HeatmapJoints::H36m),
            Self::Coco17 => Some(HeatmapJoints::Coco17),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum KeypointsArg {
    Auto,
    Body25,
    Body25b,
    Halpe26,
    Halpe68,
    Halpe136,
    Coco17,
    Coco133,
    Blazepose,
}

impl KeypointsArg {
    fn layout(self) -> Option<SourceLayout> {
        match self {
            Self::Auto => None,
            Self::Body25 => Some(SourceLayout::Body25),
            Self::Body25b => Some(SourceLayout::Body25b),
            Self::Halpe26 => Some(SourceLayout::Halpe26),
            Self::Halpe68 => Some(SourceLayout::Halpe68),
            Self::Halpe136 => Some(SourceLayout::Halpe136),
            Self::Coco17 => Some(SourceLayout::Coco17),
            Self::Coco133 => Some(SourceLayout::Coco133),
            Self::Blazepose => Some(SourceLayout::BlazePose),
        }
    }
}

#[derive(Args)]
struct EvalArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Comma-separated methods. Default: all that the scene supports.
    #[arg(long, value_delimiter = ',', value_enum)]
    methods: Vec<Method>,
    /// Frames per estimate: a number, or `all`. 1 is per frame, as the paper evaluates.
    #[arg(long, default_value = "1")]
    window: Window,
    /// Robust loss of bundle adjustment.
    #[arg(long, value_enum, default_value_t = Robust::Cauchy)]
    robust: Robust,
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
    #[command(flatten)]
    pt: PtArgs,
    /// Write the trace of one window of each PT method as JSON.
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Record in the trace the 3D heatmap volumes of every frame and of each iteration's best
    /// hypothesis (large), not only the first frame's weighted average.
    #[arg(long)]
    record_volumes: bool,
    /// The window (index) whose trace `--trace` writes.
    #[arg(long, default_value_t = 0)]
    trace_window: usize,
}

/// Probabilistic Triangulation's options, shared by `eval` and `calibrate`.
#[derive(Args)]
struct PtArgs {
    /// PT: hypotheses per iteration.
    #[arg(long, default_value_t = 256)]
    samples: usize,
    /// PT: Monte Carlo iterations.
    #[arg(long, default_value_t = 4)]
    iterations: usize,
    /// PT: initial proposal.
    #[arg(long, value_enum, default_value_t = Init::Search)]
    init: Init,
    /// PT: update strategy.
    #[arg(long, value_enum, default_value_t = Strategy::Is)]
    strategy: Strategy,
    /// PT: likelihood of `pt` (`pt-points` always uses `points`).
    #[arg(long, value_enum, default_value_t = LikelihoodKind::Product)]
    likelihood: LikelihoodKind,
    /// PT: points per side of the product likelihood's cube around each joint (n of n³).
    #[arg(long, default_value_t = LikelihoodOptions::default().cube_points)]
    cube_points: usize,
    /// PT: side of the product likelihood's cube, as a fraction of the body height under the
    /// hypothesis.
    #[arg(long, default_value_t = LikelihoodOptions::default().cube_fraction)]
    cube_fraction: f64,
    /// PT: the heatmap likelihoods' floor ε of each view's factor `ε + (1 − ε)·H`.
    #[arg(long, default_value_t = LikelihoodOptions::default().epsilon)]
    epsilon: f64,
    /// PT: side of the heatmaps rendered from the keypoints, in cells (each view's grid spans
    /// its keypoints' box and a margin).
    #[arg(long, default_value_t = HeatmapOptions::default().size)]
    heatmap_size: usize,
    /// PT: spread σ of each rendered joint at confidence 1, in cells (σ / √confidence below).
    #[arg(long, default_value_t = HeatmapOptions::default().sigma_cells)]
    heatmap_sigma: f64,
    /// PT: frames (evenly spaced) whose likelihood scores the hypotheses of a longer window.
    #[arg(long, default_value_t = PtOptions::default().likelihood_frames)]
    likelihood_frames: usize,
    /// PT (`--init search`): placements drawn per camera by the person search.
    #[arg(long, default_value_t = SearchOptions::default().per_camera)]
    search_draws: usize,
    /// PT (`--init search`): the search's best distinct hypotheses that bundle adjustment
    /// refines (beside the eight-point estimate).
    #[arg(long, default_value_t = SearchOptions::default().candidates)]
    search_candidates: usize,
    /// PT: answer with the posterior mean or the most likely hypothesis.
    #[arg(long, value_enum, default_value_t = Output::Map)]
    output: Output,
    /// PT: proposal family after the first iteration.
    #[arg(long, value_enum, default_value_t = ProposalKind::Coupled)]
    proposal: ProposalKind,
    /// PT: a folder of the user's heatmaps (camNN/FRAME.npy or camNN.npz, with their pixel
    /// mappings; see README) instead of heatmaps rendered from the keypoints.
    #[arg(long)]
    heatmaps: Option<PathBuf>,
    /// PT: the channel order of `--heatmaps`. `auto` tells Human3.6M's from COCO-17's by where
    /// the maps' maxima lie against the keypoints.
    #[arg(long, value_enum, default_value_t = HeatmapJointsArg::Auto, requires = "heatmaps")]
    heatmap_joints: HeatmapJointsArg,
}

impl PtArgs {
    /// The options these arguments give, checked.
    fn options(&self, record_volumes: bool) -> Result<PtOptions, String> {
        for (option, value, least) in [
            ("--samples", self.samples, 8),
            ("--iterations", self.iterations, 1),
            ("--likelihood-frames", self.likelihood_frames, 1),
            ("--search-draws", self.search_draws, 16),
            ("--search-candidates", self.search_candidates, 1),
        ] {
            if value < least {
                return Err(format!("{option} must be ≥ {least} (got {value})"));
            }
        }
        let mut pt = PtOptions {
            samples: self.samples,
            iterations: self.iterations,
            init: self.init,
            strategy: self.strategy,
            proposal: self.proposal,
            output: self.output,
            record_all_volumes: record_volumes,
            record_sample_volumes: record_volumes,
            likelihood_frames: self.likelihood_frames,
            search: SearchOptions {
                per_camera: self.search_draws,
                candidates: self.search_candidates,
                ..Default::default()
            },
            ..Default::default()
        };
        pt.likelihood.kind = self.likelihood;
        pt.likelihood.cube_points = self.cube_points;
        pt.likelihood.cube_fraction = self.cube_fraction;
        pt.likelihood.epsilon = self.epsilon;
        pt.likelihood.heatmap.size = self.heatmap_size;
        pt.likelihood.heatmap.sigma_cells = self.heatmap_sigma;
        if let Some((field, range, value)) = pt.likelihood.out_of_range() {
            let option = match field {
                "epsilon" => "--epsilon",
                "cube_points" => "--cube-points",
                "cube_fraction" => "--cube-fraction",
                "heatmap.size" => "--heatmap-size",
                "heatmap.sigma_cells" => "--heatmap-sigma",
                other => other,
            };
            return Err(format!("{option} must be {range} (got {value})"));
        }
        Ok(pt)
    }

    /// The user's heatmaps for `scene`, when `--heatmaps` names a folder; the channels the
    /// files have no map for rendered as the run renders the keypoints' heatmaps (`render`).
    fn heatmaps(
        &self,
        scene: &triscope::scene::Scene,
        render: &HeatmapOptions,
    ) -> Result<Option<std::sync::Arc<FrameHeatmaps>>, String> {
        match &self.heatmaps {
            Some(dir) => {
                let loaded =
                    triscope::scene::io::heatmaps::load_heatmaps_as(dir, scene, self.heatmap_joints.joints(), render)
                        .map_err(|e| e.to_string())?;
                for note in &loaded.notes {
                    eprintln!("warning: {note}");
                }
                Ok(Some(std::sync::Arc::new(loaded.maps)))
            }
            None => Ok(None),
        }
    }
}

#[derive(Args)]
struct CalibrateArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// The calibration file to write (Pose2Sim TOML).
    #[arg(long)]
    out: PathBuf,
    /// The estimator.
    #[arg(long, value_enum, default_value_t = Method::PtPoints)]
    method: Method,
    /// Metric scale from the subject's height in metres (default: 1.70 ± 0.10 m).
    #[arg(long, conflicts_with_all = ["camera_distance", "scale_from_ground_truth"])]
    body_height: Option<f64>,
    /// Metric scale from a known distance between two camera centres: `A:B:METRES` (cameras
    /// numbered from 1).
    #[arg(long, conflicts_with = "scale_from_ground_truth")]
    camera_distance: Option<String>,
    /// Metric scale from the dataset's ground-truth calibration.
    #[arg(long)]
    scale_from_ground_truth: bool,
    #[command(flatten)]
    pt: PtArgs,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum Format {
    Table,
    Json,
    /// The table's columns and the per-camera errors as Markdown tables.
    Markdown,
}

fn parse_range(text: &str, len: usize) -> Result<std::ops::Range<usize>, String> {
    let (a, b) = text
        .split_once(':')
        .ok_or_else(|| format!("--frames must be A:B, got {text:?}"))?;
    let parse = |s: &str, default: usize| {
        if s.is_empty() {
            Ok(default)
        } else {
            s.parse::<usize>()
                .map_err(|_| format!("--frames: {s:?} is not a frame index"))
        }
    };
    let (a, b) = (parse(a, 0)?, parse(b, len)?);
    if a >= b {
        return Err(format!("--frames {text}: empty range"));
    }
    Ok(a..b)
}

fn load_scene(args: &SceneArgs) -> Result<Scene, String> {
    let mut scene = if let Some(preset) = args.synthetic {
        let frames = match &args.frames {
            Some(text) => parse_range(text, usize::MAX)?.end.min(100_000),
            None => 50,
        };
        let options = SyntheticOptions {
            preset,
            cameras: args.cameras,
            frames,
            seed: args.seed,
            noise: NoiseModel {
                noise_px: args.noise_px,
                outliers: args.outliers,
                missing: args.missing,
                swaps: args.swaps,
            },
            motion: args.motion,
        };
        if args.keypoints != KeypointsArg::Auto {
            return Err("--keypoints applies to datasets only (a synthetic scene has its 17 joints)".into());
        }
        generate(&options).map_err(|e| e.to_string())?
    } else {
        let noise_given = args.noise_px != 0.0 || args.outliers != 0.0 || args.missing != 0.0 || args.swaps != 0.0;
        if noise_given {
            return Err("--noise-px, --outliers, --missing and --swaps apply to synthetic scenes only".into());
        }
        let dir = args.dataset.clone().unwrap_or_else(|| PathBuf::from(BUNDLED_DATASET));
        let mut scene = load_dataset_with(&dir, args.keypoints.layout()).map_err(|e| e.to_string())?;
        if let Some(k) = args.cameras {
            if k < 2 || k > scene.cameras.len() {
                return Err(format!(
                    "--cameras {k}: the dataset has {} cameras and at least 2 are needed",
                    scene.cameras.len()
                ));
            }
            scene.keep_cameras(k);
        }
        scene
    };
    if args.ignore_ground_truth {
        scene.forget_ground_truth();
    }
    if let Some(text) = &args.frames {
        let available = scene.frames.len();
        let range = parse_range(text, available)?;
        scene.select_frames(range.clone());
        if scene.frames.is_empty() {
            return Err(format!("--frames {text}: no frames in range"));
        }
        if range.end > available {
            scene.warnings.push(format!(
                "--frames {text}: the scene has {available} frames; using {}:{available}",
                range.start
            ));
        }
    }
    Ok(scene)
}

/// Checks, before a run that may take minutes, that `path` can be written: its folder exists
/// and takes new files, and the path is not a folder. An existing file is opened for appending
/// (not truncated: a run that fails later leaves it as it was); a new one is created and
/// removed again.
fn check_writable(path: &std::path::Path, flag: &str) -> Result<(), String> {
    let problem = |what: String| Err(format!("{flag} {}: {what}", path.display()));
    if path.is_dir() {
        return problem("is a folder, not a file".to_string());
    }
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => std::path::Path::new("."),
    };
    if !folder.is_dir() {
        return problem(format!("the folder {} does not exist", folder.display()));
    }
    if path.exists() {
        std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map(|_| ())
            .or_else(|e| problem(format!("cannot write: {e}")))
    } else {
        std::fs::File::create(path)
            .and_then(|_| std::fs::remove_file(path))
            .or_else(|e| problem(format!("cannot write: {e}")))
    }
}

fn eval(args: EvalArgs) -> Result<(), String> {
    if let Some(path) = &args.trace {
        check_writable(path, "--trace")?;
    }
    let scene = load_scene(&args.scene)?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let methods = if args.methods.is_empty() {
        triscope::eval::default_methods(&scene)
    } else {
        args.methods.clone()
    };
    let pt = args.pt.options(args.record_volumes)?;
    let options = EvalOptions {
        methods,
        window: args.window,
        seed: args.scene.seed,
        baseline: BaselineOptions {
            robust: args.robust,
            ..Default::default()
        },
        heatmaps: args.pt.heatmaps(&scene, &pt.likelihood.heatmap)?,
        pt,
        trace_window: args.trace.as_ref().map(|_| args.trace_window),
        cancel: None,
    };
    let bar = indicatif::ProgressBar::new(run_count(&scene, &options) as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} estimates, {elapsed}")
            .expect("the template is valid"),
    );
    let (report, traces) = evaluate_traced(&scene, &options, &|| bar.inc(1));
    if let Some(path) = &args.trace {
        let entries: Vec<_> = traces.iter().map(|(m, t)| (*m, args.trace_window, t)).collect();
        triscope::trace::write_trace_file(path, &entries).map_err(|e| e.to_string())?;
        eprintln!("trace written to {}", path.display());
    }
    bar.finish_and_clear();
    match args.format {
        Format::Table => print!("{}", format_table(&report)),
        Format::Json => println!("{}", serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?),
        Format::Markdown => print!("{}", format_markdown(&report)),
    }
    // The table ends with the notes; JSON and Markdown, often written to a file, leave them
    // to the terminal as well.
    if !matches!(args.format, Format::Table) {
        for m in &report.methods {
            for n in &m.notes {
                eprintln!("{}: {n}", m.name);
            }
        }
    }
    Ok(())
}

fn calibrate(args: CalibrateArgs) -> Result<(), String> {
    use triscope::calibrate::{calibration_from_estimate, spread_not_measured, ScaleSource};
    check_writable(&args.out, "--out")?;
    let scene = load_scene(&args.scene)?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let scale = if args.scale_from_ground_truth {
        ScaleSource::GroundTruth
    } else if let Some(text) = &args.camera_distance {
        let parts: Vec<&str> = text.split(':').collect();
        let parse = || -> Option<ScaleSource> {
            let [a, b, m] = parts.as_slice() else { return None };
            Some(ScaleSource::CameraDistance {
                a: a.parse::<usize>().ok()?.checked_sub(1)?,
                b: b.parse::<usize>().ok()?.checked_sub(1)?,
                metres: m.parse().ok()?,
            })
        };
        parse()
            .ok_or_else(|| format!("--camera-distance must be A:B:METRES with cameras numbered from 1, got {text:?}"))?
    } else {
        match args.body_height {
            Some(h) if h.is_finite() && h > 0.3 && h < 3.0 => ScaleSource::measured_height(h),
            Some(h) => {
                return Err(format!(
                    "--body-height {h}: expected a height in metres between 0.3 and 3"
                ))
            }
            None => ScaleSource::average_adult(),
        }
    };
    let mut options = EvalOptions::new(vec![args.method], Window::All, args.scene.seed);
    options.pt = args.pt.options(false)?;
    options.heatmaps = args.pt.heatmaps(&scene, &options.pt.likelihood.heatmap)?;
    let results = triscope::eval::run_methods(&scene, &options, &|| {});
    let estimate = match results
        .into_iter()
        .next()
        .and_then(|w| w.into_iter().next())
        .map(|w| w.result)
    {
        Some(Ok(e)) => e,
        Some(Err(e)) => return Err(format!("{}: {e}", args.method.name())),
        None => return Err("no estimate was made".into()),
    };
    let calibration = calibration_from_estimate(&scene, &estimate.camera_from_cam0, &estimate.joints, &scale)
        .map_err(|e| e.to_string())?;
    let spread = triscope::calibrate::window_spread(
        &scene,
        &options,
        args.method,
        triscope::calibrate::spread_window_frames(scene.frames.len()),
        &estimate.camera_from_cam0,
    );
    let comments = triscope::calibrate::export_comments(&scene, args.method, &options, &calibration, spread.as_ref());
    let text = triscope::scene::io::calibration::format_calibration(&calibration.cameras, &comments);
    std::fs::write(&args.out, text).map_err(|e| format!("{}: cannot write: {e}", args.out.display()))?;
    println!(
        "wrote {} ({} cameras, {}, {}; translations in {})",
        args.out.display(),
        calibration.cameras.len(),
        triscope::counted(scene.frames.len(), "frame"),
        args.method.name(),
        calibration.translation_unit.name()
    );
    println!(
        "scale: {} → {:.4} m per unit (±{:.1} %)",
        calibration.scale_description,
        calibration.metres_per_unit,
        100.0 * calibration.relative_scale_sd
    );
    println!(
        "fit: the detections a median {} from the other cameras' epipolar lines",
        calibration.epipolar_cells(&scene.cameras).join(", ")
    );
    if let Some(errors) = &calibration.centre_errors_mm {
        let cells: Vec<String> = errors
            .iter()
            .zip(&scene.cameras)
            .skip(1)
            .map(|(e, c)| format!("{} {e:.0} mm", c.name))
            .collect();
        println!(
            "camera-centre error against the ground truth (camera 0's frame): {}",
            cells.join(", ")
        );
    }
    if let Some(truth) = scene.camera_from_world.as_deref() {
        if let Ok((truth, _)) = triscope::geometry::align::normalize_poses(truth) {
            let errors = triscope::geometry::metrics::camera_errors(&estimate.camera_from_cam0, &truth);
            let cells: Vec<String> = errors
                .iter()
                .zip(scene.cameras.iter().skip(1))
                .map(|(e, c)| format!("{} {:.2}°", c.name, e.rot_err_deg))
                .collect();
            println!("rotation error against the ground truth: {}", cells.join(", "));
        }
    }
    match &spread {
        Some(spread) => println!(
            "uncertainty ({}): {} (also in the file's comments)",
            spread.describe(),
            spread
                .camera_cells(&scene.cameras, calibration.metres_per_unit)
                .join(", ")
        ),
        None => println!("uncertainty: {}", spread_not_measured(scene.frames.len())),
    }
    Ok(())
}

fn info(args: SceneArgs) -> Result<(), String> {
    let scene = load_scene(&args)?;
    println!(
        "{}: {} cameras, {}, ground-truth cameras: {}, 3D reference: {}",
        scene.name,
        scene.cameras.len(),
        triscope::counted(scene.frames.len(), "frame"),
        if scene.camera_from_world.is_some() { "yes" } else { "no" },
        scene.reference.describe()
    );
    if triscope::calibrate::TranslationUnit::of(&scene) == triscope::calibrate::TranslationUnit::Millimetres {
        // FreeMoCap's; Pose2Sim's metres go unsaid.
        println!("  calibration in millimetres (and an exported one too)");
    }
    let mixed = scene.mixed_keypoints();
    match (mixed, scene.keypoints) {
        (Some(_), Some(joints)) => println!(
            "  keypoints: each camera's below, read as {} joints (the head the ears' mean in all)",
            joints.describe()
        ),
        (None, Some(layout)) => println!("  keypoints: {}", layout.describe()),
        _ => {}
    }
    // How well the given calibration fits the detections, where there is one.
    let epipolar = scene
        .camera_from_world
        .as_ref()
        .map(|poses| triscope::eval::epipolar_medians_px(&scene, poses));
    for (k, c) in scene.cameras.iter().enumerate() {
        let detected: usize = scene.frames.iter().map(|f| f.views[k].iter().flatten().count()).sum();
        let fit = match epipolar.as_ref().map(|e| e[k]) {
            Some(Some(px)) => format!(", {px:.1} px median from the calibration's epipolar lines"),
            Some(None) => ", no joint shared with another camera".to_string(),
            None => String::new(),
        };
        let layout = mixed
            .and_then(|layouts| layouts.get(k))
            .map_or(String::new(), |l| format!(", {}", l.describe()));
        println!(
            "  {}: {}×{} px, f = {:.1} px, {} joint detections{layout}{fit}",
            c.name,
            c.image_size[0],
            c.image_size[1],
            c.intrinsics.mean_focal(),
            detected
        );
    }
    for w in &scene.warnings {
        println!("  warning: {w}");
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Eval(args)) => eval(args),
        Some(Command::Info(args)) => info(args),
        Some(Command::Calibrate(args)) => calibrate(args),
        Some(Command::Bench { repeats, headline }) => {
            print!("{}", triscope::bench::run(repeats.max(1), headline));
            Ok(())
        }
        #[cfg(feature = "gui")]
        Some(Command::App(args)) => triscope::app::run_native(args.config()),
        #[cfg(feature = "gui")]
        Some(Command::Snapshot(args)) => snapshot(args),
        #[cfg(feature = "gui")]
        Some(Command::BenchUi {
            hypotheses,
            frames,
            size,
        }) => bench_ui(hypotheses, frames, &size),
        #[cfg(feature = "gui")]
        None => triscope::app::run_native(Cli::parse_from(["triscope", "app"]).app_config()),
        #[cfg(not(feature = "gui"))]
        None => {
            eprintln!("triscope: built without the app (feature `gui`); evaluating the bundled demo (see --help)");
            match Cli::parse_from(["triscope", "eval"]).command {
                Some(Command::Eval(args)) => eval(args),
                _ => unreachable!("`triscope eval` parses as the eval subcommand"),
            }
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
