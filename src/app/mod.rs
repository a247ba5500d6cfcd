//! The desktop debugger (eframe + egui on wgpu). It shows what the estimator recorded: one
//! analysis (every method on the chosen frame or window, with the PT traces) computed on a
//! worker thread, the whole clip's table, and the likelihood landscape. Views turn that data
//! into drawings and never re-run the estimator.

pub mod cameras_view;
pub mod model;
mod pages;
mod panels;
pub mod plots;
pub mod renderer;
pub mod snapshot;
pub mod style;
pub mod table;
pub mod view3d;
pub mod volume_view;

use std::path::PathBuf;
use std::sync::mpsc::{channel, Receiver};
use std::sync::Arc;
use std::time::{Duration, Instant};

use egui::Key;

use crate::estimate::Method;
use crate::eval::{default_methods, EvalReport};
use crate::scene::synthetic::{NoiseModel, SyntheticOptions};
use crate::scene::Scene;
use cameras_view::TextureCache;
use model::{
    analyse, analyse_steps, evaluate_clip, evaluate_clip_steps, landscape, settle, FrameAnalysis, HeatmapsForRun, Job,
    Landscape, LandscapeRequest, RunSettings, SceneSource, UserHeatmaps, WindowChoice,
};
use view3d::{Eye, Scene3d, Scene3dOptions};
use volume_view::VolumeOptions;

/// Something clicked in a view.
#[derive(Clone, Debug, PartialEq)]
pub enum Selection {
    /// A camera of the ground truth (`method: None`) or of a method's estimate.
    Camera { method: Option<Method>, camera: usize },
    /// A sampled hypothesis of the shown trace.
    Sample { iteration: usize, sample: usize },
    /// A 3D joint of a method's skeleton.
    Joint { method: Option<Method>, joint: usize },
    /// A detected 2D keypoint.
    Detection { camera: usize, joint: usize },
    /// A pixel of a camera's view clicked away from every detection: where must a point seen
    /// there lie in the other views (its epipolar lines), and along which ray in 3D.
    ImagePoint {
        camera: usize,
        pixel: nalgebra::Vector2<f64>,
    },
}

/// The app's pages; `triscope snapshot --view` renders one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Tab {
    Overview,
    #[value(name = "3d")]
    View3d,
    Cameras,
    Volume,
    Plots,
    Landscape,
    Table,
}

impl Tab {
    pub const ALL: [Tab; 7] = [
        Tab::Overview,
        Tab::View3d,
        Tab::Cameras,
        Tab::Volume,
        Tab::Plots,
        Tab::Landscape,
        Tab::Table,
    ];

    pub fn title(self) -> &'static str {
        match self {
            Tab::Overview => "Overview",
            Tab::View3d => "3D",
            Tab::Cameras => "Cameras",
            Tab::Volume => "Volume",
            Tab::Plots => "Plots",
            Tab::Landscape => "Landscape",
            Tab::Table => "Table",
        }
    }
}

/// How the app starts.
#[derive(Clone, Debug)]
pub struct AppConfig {
    pub source: SceneSource,
    pub settings: RunSettings,
    pub tab: Tab,
    /// The trace iteration shown first (default: the last).
    pub iteration: Option<usize>,
    /// How the Plots page lays out an iteration's samples at first.
    pub embedding: plots::EmbeddingKind,
    /// Compute everything before the first frame (headless snapshots and tests).
    pub blocking: bool,
    /// Also evaluate every frame of the clip for the table (about 20 s on the demo, 2 cores).
    pub evaluate_clip: bool,
    /// Show "—" for measured times, so that images do not depend on the clock.
    pub hide_timings: bool,
    /// A trace file (`triscope eval --trace`) to show over the scene instead of running the
    /// methods first.
    pub trace: Option<PathBuf>,
    /// A folder of the user's heatmaps for the scene (`--heatmaps`, as `triscope eval` reads).
    pub heatmaps: Option<PathBuf>,
    /// The joint order of the user's heatmaps (`--heatmap-joints`); `None`: told from the maps.
    pub heatmap_joints: Option<crate::scene::io::heatmaps::HeatmapJoints>,
    /// A start candidate of the first analysis' trace to draw in the 3D views (an index into
    /// its `start_candidates`).
    pub start_candidate: Option<usize>,
    /// A detection to select once the first analysis is shown, `CAMERA:JOINT` by name.
    pub detection: Option<String>,
    /// A pixel to select once the first analysis is shown, `CAMERA:X,Y` (`cam_01:757.8,328.7`).
    pub point: Option<String>,
    /// Asks where a file is or goes ([`system_file_dialog`]; tests put a stand-in here).
    pub file_dialog: fn(FileAction) -> Option<PathBuf>,
}

impl Default for AppConfig {
    fn default() -> Self {
        Self {
            source: SceneSource::Demo,
            settings: RunSettings::default(),
            tab: Tab::Overview,
            iteration: None,
            embedding: plots::EmbeddingKind::Pca,
            blocking: false,
            evaluate_clip: true,
            hide_timings: false,
            trace: None,
            heatmaps: None,
            heatmap_joints: None,
            start_candidate: None,
            detection: None,
            point: None,
            file_dialog: system_file_dialog,
        }
    }
}

/// What the user picks a file or folder for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileAction {
    OpenDataset,
    OpenTrace,
    OpenHeatmaps,
    ExportCalibration,
    ExportTrace,
}

impl FileAction {
    /// The menu's words for it, without the ellipsis.
    pub fn title(self) -> &'static str {
        match self {
            FileAction::OpenDataset => "Open dataset",
            FileAction::OpenTrace => "Open trace",
            FileAction::OpenHeatmaps => "Open heatmaps",
            FileAction::ExportCalibration => "Export calibration",
            FileAction::ExportTrace => "Export trace",
        }
    }

    /// What the path names, for a typed one.
    fn hint(self) -> &'static str {
        match self {
            FileAction::OpenDataset => "a Pose2Sim folder or a FreeMoCap recording",
            FileAction::OpenTrace => "a trace file (.json, from triscope eval --trace)",
            FileAction::OpenHeatmaps => "a folder of .npy or .npz heatmaps",
            FileAction::ExportCalibration => "the calibration file to write (.toml)",
            FileAction::ExportTrace => "the trace file to write (.json)",
        }
    }

    fn verb(self) -> &'static str {
        match self {
            FileAction::OpenDataset | FileAction::OpenTrace | FileAction::OpenHeatmaps => "Open",
            FileAction::ExportCalibration | FileAction::ExportTrace => "Save",
        }
    }
}

/// What a file or folder dropped on the window opens: a trace file (`.json`), a dataset (a
/// Pose2Sim folder or a FreeMoCap recording), or a folder of heatmaps (`camNN.npz` archives, or
/// `camNN/` folders of `.npy` maps). A folder that is none of these is taken for a dataset, so
/// that the dataset loader says what it lacks.
pub fn dropped_action(path: &std::path::Path) -> Result<FileAction, String> {
    if path.is_dir() {
        let is_dataset = path.join("pose").is_dir() || crate::scene::io::freemocap::find_2d_data(path).is_some();
        let has = |entry: &std::path::Path, ext: &str| entry.extension().is_some_and(|e| e.eq_ignore_ascii_case(ext));
        let holds_heatmaps = std::fs::read_dir(path).is_ok_and(|entries| {
            entries.flatten().map(|e| e.path()).any(|entry| {
                has(&entry, "npz")
                    || (entry.is_dir()
                        && std::fs::read_dir(&entry).is_ok_and(|inner| inner.flatten().any(|f| has(&f.path(), "npy"))))
            })
        });
        return Ok(if holds_heatmaps && !is_dataset {
            FileAction::OpenHeatmaps
        } else {
            FileAction::OpenDataset
        });
    }
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json")) {
        return Ok(FileAction::OpenTrace);
    }
    Err(format!(
        "{}: not something triscope opens (drop a dataset folder, a folder of heatmaps, or a trace file .json)",
        path.display()
    ))
}

/// The system's file dialog (rfd) for `action`. `None` when the user cancels, and also when no
/// dialog could open: on Linux rfd needs xdg-desktop-portal or zenity and says nothing to the
/// app when both are missing.
pub fn system_file_dialog(action: FileAction) -> Option<PathBuf> {
    let dialog = rfd::FileDialog::new();
    match action {
        FileAction::OpenDataset | FileAction::OpenHeatmaps => dialog.pick_folder(),
        FileAction::OpenTrace => dialog.add_filter("trace", &["json"]).pick_file(),
        FileAction::ExportCalibration => dialog.set_file_name("Calib_triscope.toml").save_file(),
        FileAction::ExportTrace => dialog.set_file_name("trace.json").save_file(),
    }
}

/// A typed path, with a leading `~` read as the home folder as a shell would.
fn typed_path(text: &str) -> PathBuf {
    let home = std::env::var_os("HOME").filter(|h| !h.is_empty());
    match (text.strip_prefix('~'), home) {
        (Some(""), Some(home)) => PathBuf::from(home),
        (Some(rest), Some(home)) if rest.starts_with('/') => PathBuf::from(home).join(&rest[1..]),
        _ => PathBuf::from(text),
    }
}

/// Ctrl+O (⌘O on a Mac), as desktop apps open a file.
const OPEN_DATASET: egui::KeyboardShortcut = egui::KeyboardShortcut::new(egui::Modifiers::COMMAND, Key::O);

/// A file dialog that answers "nothing" sooner than this did not open: nobody cancels one that
/// fast.
const NO_DIALOG_WITHIN: Duration = Duration::from_millis(300);

/// A file dialog's answer.
struct DialogAnswer {
    action: FileAction,
    path: Option<PathBuf>,
    /// No path, and at once: the dialog never opened.
    at_once: bool,
}

/// The window that asks for a path while the system's dialog is open, and instead of it where
/// none can open.
struct PathPrompt {
    action: FileAction,
    text: String,
    no_dialog: bool,
    /// The field has been given the keyboard once (so that typing goes there).
    focused: bool,
}

/// What the views show and how.
struct ViewState {
    tab: Tab,
    iteration: Option<usize>,
    trace_method: Method,
    methods: Vec<Method>,
    show_hypotheses: bool,
    show_voxels: bool,
    show_skeletons: bool,
    residuals: bool,
    heatmap_joint: Option<usize>,
    /// The Cameras page's one camera shown alone, if any.
    camera_alone: Option<usize>,
    /// Each camera view's zoom (absent: unzoomed).
    camera_zooms: std::collections::HashMap<usize, cameras_view::ViewZoom>,
    playing: bool,
    last_step: f64,
    eye: Option<Eye>,
    volume: VolumeOptions,
    landscape: LandscapeRequest,
    embedding: plots::EmbeddingKind,
    selection: Option<Selection>,
    /// A start candidate drawn in the 3D view: the traced method and its index.
    shown_start: Option<(Method, usize)>,
    export_scale: model::ExportScale,
}

/// What an embedding was computed from: analysis, traced method, iteration, layout.
type EmbeddingKey = (u64, Method, usize, plots::EmbeddingKind);

/// Whose volume a selected sample's is: analysis, traced method, iteration, sample.
type SampleKey = (u64, Method, usize, usize);

/// The whole clip's table on windows of `window` frames, and the run settings it was made with.
struct ClipTable {
    window: usize,
    settings: RunSettings,
    report: EvalReport,
}

pub struct TriscopeApp {
    config: AppConfig,
    source: SceneSource,
    draft_source: SyntheticOptions,
    scene: Option<Arc<Scene>>,
    /// The settings the next run uses (edited in the controls).
    settings: RunSettings,
    analysis: Option<Arc<FrameAnalysis>>,
    /// Bumped for every new analysis (texture and draw caches key on it).
    analysis_key: u64,
    clip: Option<ClipTable>,
    /// Frames per window of the clip's table (one of [`model::CLIP_WINDOWS`]).
    clip_window: usize,
    /// The finished tables of the windows not shown, so that switching back shows one at once
    /// instead of evaluating it again.
    other_clips: Vec<ClipTable>,
    /// Set when the clip's evaluation in flight is no longer wanted.
    clip_cancel: Arc<std::sync::atomic::AtomicBool>,
    /// The run settings of the clip's evaluation in flight.
    clip_settings: RunSettings,
    landscape: Option<Landscape>,
    scene_job: Option<Job<(SceneSource, Result<Scene, String>)>>,
    analysis_job: Option<Job<FrameAnalysis>>,
    /// Reading a trace file into an analysis: the file, and the analysis or why not.
    trace_job: Option<Job<(PathBuf, Result<FrameAnalysis, String>)>>,
    /// A trace file to open once the scene has loaded.
    pending_trace: Option<PathBuf>,
    /// The user's heatmaps for the scene, which `pt` scores with and the views show.
    user_heatmaps: Option<Arc<UserHeatmaps>>,
    /// Those maps as the last run's heatmap options score them, rendered by the jobs that use
    /// them; adopted as `user_heatmaps` once rendered.
    heatmaps_for_run: Option<Arc<HeatmapsForRun>>,
    /// Reading a heatmap folder for the scene: the folder, and its maps or why not.
    heatmaps_job: Option<Job<(PathBuf, Result<UserHeatmaps, String>)>>,
    /// A heatmap folder to read once the scene has loaded.
    pending_heatmaps: Option<PathBuf>,
    clip_job: Option<Job<ClipTable>>,
    landscape_job: Option<Job<Landscape>>,
    /// Writing a calibration (with its uncertainty, which runs the method on sub-windows).
    export_job: Option<Job<Result<String, String>>>,
    dialogs: Option<Receiver<DialogAnswer>>,
    path_prompt: Option<PathPrompt>,
    /// The window's title as last sent (sent again only when it changes).
    window_title: String,
    view: ViewState,
    errors: Vec<String>,
    notices: Vec<String>,
    gpu: bool,
    textures: TextureCache,
    scene3d_cache: Option<(u64, Scene3dOptions, Arc<Scene3d>)>,
    embedding_cache: Option<(EmbeddingKey, Arc<plots::Embedding>)>,
    /// The selected sample's volume (computed from the trace on the Volume page once per
    /// selection: 3 ms on the demo's frame 0, release build).
    sample_volume_cache: Option<(SampleKey, Option<Arc<crate::trace::VolumeRecord>>)>,
    /// A t-SNE being computed (it takes ~0.1 s for 256 samples, seconds for thousands).
    embedding_job: Option<Job<(EmbeddingKey, Option<plots::Embedding>)>>,
    embedding_pending: Option<EmbeddingKey>,
    /// Set to stop the running t-SNE when another replaces it.
    embedding_stop: Arc<std::sync::atomic::AtomicBool>,
    launched: Instant,
    first_result_after: Option<Duration>,
    ctx: egui::Context,
}

impl TriscopeApp {
    pub fn new(cc: &eframe::CreationContext<'_>, config: AppConfig) -> Self {
        let gpu = match &cc.wgpu_render_state {
            Some(render_state) => {
                renderer::LineRenderer::register(render_state);
                true
            }
            None => false,
        };
        cc.egui_ctx.set_visuals(egui::Visuals::dark());
        let draft_source = match &config.source {
            SceneSource::Synthetic(o) => *o,
            _ => SyntheticOptions {
                noise: NoiseModel::pixels(4.0, 0.05),
                ..SyntheticOptions::default()
            },
        };
        let mut app = Self {
            source: config.source.clone(),
            draft_source,
            scene: None,
            settings: config.settings.clone(),
            analysis: None,
            analysis_key: 0,
            clip: None,
            landscape: None,
            scene_job: None,
            analysis_job: None,
            trace_job: None,
            pending_trace: config.trace.clone(),
            user_heatmaps: None,
            heatmaps_for_run: None,
            heatmaps_job: None,
            pending_heatmaps: config.heatmaps.clone(),
            clip_job: None,
            clip_window: 1,
            other_clips: Vec::new(),
            clip_cancel: Arc::default(),
            clip_settings: RunSettings::default(),
            landscape_job: None,
            export_job: None,
            dialogs: None,
            path_prompt: None,
            window_title: WINDOW_TITLE.to_string(),
            view: ViewState {
                tab: config.tab,
                iteration: config.iteration,
                trace_method: Method::Pt,
                methods: Vec::new(),
                show_hypotheses: true,
                show_voxels: false,
                show_skeletons: true,
                residuals: true,
                heatmap_joint: None,
                camera_alone: None,
                camera_zooms: Default::default(),
                playing: false,
                last_step: 0.0,
                eye: None,
                volume: VolumeOptions::default(),
                landscape: LandscapeRequest::default(),
                embedding: config.embedding,
                selection: None,
                shown_start: None,
                export_scale: model::ExportScale::default(),
            },
            errors: Vec::new(),
            notices: Vec::new(),
            gpu,
            textures: TextureCache::default(),
            scene3d_cache: None,
            embedding_cache: None,
            sample_volume_cache: None,
            embedding_job: None,
            embedding_pending: None,
            embedding_stop: Arc::default(),
            launched: Instant::now(),
            first_result_after: None,
            ctx: cc.egui_ctx.clone(),
            config,
        };
        app.load_scene(app.source.clone());
        if app.config.blocking {
            app.finish_jobs();
        }
        app
    }

    fn wake(&self) -> impl Fn() + Send + 'static {
        let ctx = self.ctx.clone();
        move || ctx.request_repaint()
    }

    /// Opens another scene; on failure the error is shown and the current one stays.
    pub fn open(&mut self, source: SceneSource) {
        self.load_scene(source);
    }

    pub fn analysis(&self) -> Option<&FrameAnalysis> {
        self.analysis.as_deref()
    }

    /// The whole clip's per-frame report, once evaluated.
    pub fn clip(&self) -> Option<&EvalReport> {
        self.clip.as_ref().map(|c| &c.report)
    }

    /// Frames per window of the clip's table.
    pub fn clip_window(&self) -> usize {
        self.clip_window
    }

    /// The methods the views draw (the Show panel's).
    pub fn shown_methods(&self) -> &[Method] {
        &self.view.methods
    }

    /// Shows the clip's table on windows of `window` frames (where it changes): the one finished
    /// earlier, or a new evaluation.
    pub fn set_clip_window(&mut self, window: usize) {
        if window == self.clip_window || window == 0 {
            return;
        }
        self.clip_window = window;
        self.cancel_clip_job();
        if let Some(shown) = self.clip.take() {
            self.other_clips.retain(|c| c.window != shown.window);
            self.other_clips.push(shown);
        }
        if let Some(i) = self.other_clips.iter().position(|c| c.window == window) {
            self.clip = Some(self.other_clips.swap_remove(i));
        } else {
            self.config.evaluate_clip = true;
            self.start_clip();
        }
    }

    /// What is selected (clicked) in the views, if anything.
    pub fn selection(&self) -> Option<Selection> {
        self.view.selection.clone()
    }

    /// A camera view's zoom on the Cameras page.
    pub fn camera_zoom(&self, camera: usize) -> cameras_view::ViewZoom {
        self.view.camera_zooms.get(&camera).copied().unwrap_or_default()
    }

    /// Where the scene shown (or loading) comes from.
    pub fn source(&self) -> &SceneSource {
        &self.source
    }

    /// The scene shown (none before the first load).
    pub fn scene(&self) -> Option<&Scene> {
        self.scene.as_deref()
    }

    /// What the app told the user so far (not errors).
    pub fn notices(&self) -> &[String] {
        &self.notices
    }

    pub fn errors(&self) -> &[String] {
        &self.errors
    }

    /// The run panel's settings, as its controls have set them (the next Run's).
    pub fn settings(&self) -> &RunSettings {
        &self.settings
    }

    /// Selects as a click in a view would (tests, scripts).
    pub fn select(&mut self, selection: Option<Selection>) {
        self.view.selection = selection;
    }

    /// The run panel's settings, to set as a control would (tests, scripts).
    pub fn settings_mut(&mut self) -> &mut RunSettings {
        &mut self.settings
    }

    /// Turns the 3D eye (benchmarks).
    pub fn turn_eye(&mut self, yaw: f32) {
        if let Some(eye) = &mut self.view.eye {
            eye.yaw += yaw;
        }
    }

    /// Hypotheses and line segments the 3D view drew last.
    pub fn drawn(&self) -> (usize, usize) {
        self.scene3d_cache
            .as_ref()
            .map_or((0, 0), |(_, _, s)| (s.hypotheses, s.lines.len() / 2))
    }

    /// Whether a computation is still running.
    pub fn busy(&self) -> bool {
        self.scene_job.is_some()
            || self.analysis_job.is_some()
            || self.trace_job.is_some()
            || self.heatmaps_job.is_some()
            || self.clip_job.is_some()
            || self.landscape_job.is_some()
            || self.embedding_job.is_some()
            || self.export_job.is_some()
    }

    fn load_scene(&mut self, source: SceneSource) {
        let job_source = source.clone();
        self.scene_job = Some(Job::spawn(
            format!("loading {}", source.label()),
            1,
            self.wake(),
            move |_| {
                let result = job_source.load();
                (job_source, result)
            },
        ));
    }

    fn start_analysis(&mut self) {
        let Some(scene) = self.scene.clone() else { return };
        let settings = self.settings.clone();
        // The window's frames, named as the timeline names them.
        let frames = &scene.frames[settings.frame_range(scene.frames.len())];
        let label = match (frames.first(), frames.last()) {
            (Some(first), Some(last)) if frames.len() > 1 => {
                format!("analysing frames {}–{}", first.number, last.number)
            }
            (Some(one), _) => format!("analysing frame {}", one.number),
            _ => "analysing".to_string(),
        };
        let heatmaps = self.user_heatmaps_for_settings(&scene);
        self.analysis_job = Some(Job::spawn(label, analyse_steps(&scene), self.wake(), move |tick| {
            analyse(&scene, &settings, heatmaps.map(|h| h.get()), tick)
        }));
    }

    /// Shows the traces of a trace file over the current scene (the one they were computed on);
    /// on failure the error is shown and the current analysis stays.
    pub fn open_trace(&mut self, path: PathBuf) {
        let Some(scene) = self.scene.clone() else {
            self.pending_trace = Some(path);
            return;
        };
        let settings = self.settings.clone();
        // As loaded: the file says which σ its runs rendered the keypoints' channels with.
        let heatmaps = self.user_heatmaps.clone();
        self.trace_job = Some(Job::spawn(
            format!("reading {}", path.display()),
            1,
            self.wake(),
            move |_| {
                let result = model::analysis_from_trace_file(&scene, &path, &settings, heatmaps);
                (path, result)
            },
        ));
    }

    /// Reads a folder of the user's heatmaps for the current scene; once read, every method
    /// runs again on them. On failure the error is shown and the current heatmaps stay.
    pub fn open_heatmaps(&mut self, dir: PathBuf) {
        let Some(scene) = self.scene.clone() else {
            self.pending_heatmaps = Some(dir);
            return;
        };
        let joints = self.config.heatmap_joints;
        let render = self.settings.pt.likelihood.heatmap;
        self.heatmaps_job = Some(Job::spawn(
            format!("reading {}", dir.display()),
            1,
            self.wake(),
            move |_| {
                let result = UserHeatmaps::load(&dir, &scene, joints, &render);
                (dir, result)
            },
        ));
    }

    /// Back to heatmaps rendered from the keypoints; every method runs again.
    pub fn drop_heatmaps(&mut self) {
        if self.set_user_heatmaps(None).is_some() {
            self.restart_after_heatmaps();
        }
    }

    /// New heatmaps: the analysis and the clip's table are of the old ones.
    fn restart_after_heatmaps(&mut self) {
        self.drop_clip();
        self.start_analysis();
    }

    /// Forgets the clip's tables (of every window) and cancels its evaluation in flight.
    fn drop_clip(&mut self) {
        self.cancel_clip_job();
        self.clip = None;
        self.other_clips.clear();
    }

    /// Cancels the clip's evaluation in flight (the runs it has not started), so that a new one
    /// has the cores.
    fn cancel_clip_job(&mut self) {
        self.clip_cancel.store(true, std::sync::atomic::Ordering::Relaxed);
        self.clip_job = None;
    }

    /// The user's heatmaps as the current settings score them: the channels rendered from the
    /// keypoints follow the likelihood's heatmap σ and size when those were changed since. The
    /// jobs render them (`HeatmapsForRun::get`), once for all of them, not the UI thread.
    fn user_heatmaps_for_settings(&mut self, scene: &Arc<Scene>) -> Option<Arc<HeatmapsForRun>> {
        self.adopt_rendered_heatmaps();
        let current = self.user_heatmaps.clone()?;
        let render = self.settings.pt.likelihood.heatmap;
        if let Some(cell) = self.heatmaps_for_run.as_ref().filter(|c| c.is_for(&current, &render)) {
            return Some(cell.clone());
        }
        let cell = Arc::new(HeatmapsForRun::new(current, scene.clone(), render));
        self.heatmaps_for_run = Some(cell.clone());
        Some(cell)
    }

    /// Takes the maps a job rendered for the current ones as the current ones, so that they are
    /// not rendered again.
    fn adopt_rendered_heatmaps(&mut self) {
        let Some(cell) = &self.heatmaps_for_run else { return };
        let Some(current) = &self.user_heatmaps else { return };
        let render = self.settings.pt.likelihood.heatmap;
        if let Some(ready) = cell.ready().filter(|_| cell.is_for(current, &render)) {
            if !Arc::ptr_eq(ready, current) {
                let ready = ready.clone();
                self.set_user_heatmaps(Some(ready));
            }
        }
    }

    /// Replaces the user's heatmaps (and forgets those rendered from the old ones); returns the
    /// old ones.
    fn set_user_heatmaps(&mut self, heatmaps: Option<Arc<UserHeatmaps>>) -> Option<Arc<UserHeatmaps>> {
        self.heatmaps_for_run = None;
        std::mem::replace(&mut self.user_heatmaps, heatmaps)
    }

    /// The folder of the user's heatmaps in use, if any.
    pub fn heatmaps_dir(&self) -> Option<&std::path::Path> {
        self.user_heatmaps.as_ref().map(|h| h.dir.as_path())
    }

    fn start_clip(&mut self) {
        let Some(scene) = self.scene.clone() else { return };
        if !self.config.evaluate_clip {
            return;
        }
        let settings = self.settings.clone();
        self.clip_settings = settings.clone();
        let heatmaps = self.user_heatmaps_for_settings(&scene);
        let blocking = self.config.blocking;
        let window = self.clip_window;
        // A new evaluation replaces one in flight.
        self.clip_cancel.store(true, std::sync::atomic::Ordering::Relaxed);
        self.clip_cancel = Arc::default();
        let cancel = self.clip_cancel.clone();
        self.clip_job = Some(Job::spawn(
            if window == 1 {
                "evaluating every frame"
            } else {
                "evaluating every window of the clip"
            },
            evaluate_clip_steps(&scene, window),
            self.wake(),
            move |tick| {
                let heatmaps = heatmaps.map(|h| h.get());
                // Its own pool, so that the analysis the user waits for is not queued behind
                // a hundred background frames in rayon's global pool.
                let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
                let threads = if blocking { cores } else { (cores / 2).max(1) };
                let report = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
                    Ok(pool) => {
                        pool.install(|| evaluate_clip(&scene, &settings, window, heatmaps.as_deref(), cancel, tick))
                    }
                    Err(_) => evaluate_clip(&scene, &settings, window, heatmaps.as_deref(), cancel, tick),
                };
                ClipTable {
                    window,
                    settings,
                    report,
                }
            },
        ));
    }

    fn start_landscape(&mut self) {
        let (Some(scene), Some(analysis)) = (self.scene.clone(), self.analysis.clone()) else {
            return;
        };
        let request = self.view.landscape.clone();
        self.landscape_job = Some(Job::spawn("sweeping the likelihoods", 1, self.wake(), move |_| {
            landscape(&scene, &analysis, &request)
        }));
    }

    /// Waits for every job, and for those they start (headless mode).
    fn finish_jobs(&mut self) {
        let mut landscape_started = false;
        loop {
            self.settle_jobs(true);
            if self.view.tab == Tab::Landscape
                && self.landscape.is_none()
                && self.analysis.is_some()
                && !landscape_started
            {
                landscape_started = true;
                self.start_landscape();
            } else if !self.busy() {
                break;
            }
        }
    }

    fn scene_loaded(&mut self, source: SceneSource, result: Result<Scene, String>) {
        match result {
            Ok(scene) => {
                self.source = source;
                for w in &scene.warnings {
                    self.notices.push(format!("{}: {w}", scene.name));
                }
                self.view.methods = default_methods(&scene);
                self.settings.first_frame = self.settings.first_frame.min(scene.frames.len().saturating_sub(1));
                self.scene = Some(Arc::new(scene));
                self.analysis = None;
                self.drop_clip();
                self.landscape = None;
                self.view.eye = None;
                self.view.selection = None;
                // Maps being read are for the previous scene.
                self.heatmaps_job = None;
                if let Some(old) = self.set_user_heatmaps(None) {
                    self.notices.push(format!(
                        "the heatmaps of {} were for the previous scene: this one's are rendered from its keypoints",
                        old.dir.display()
                    ));
                }
                if let Some(dir) = self.pending_heatmaps.take() {
                    // The trace, if one waits too, opens once the heatmaps are read.
                    self.open_heatmaps(dir);
                } else {
                    match self.pending_trace.take() {
                        Some(path) => self.open_trace(path),
                        None => self.start_analysis(),
                    }
                }
            }
            Err(e) => self.errors.push(format!("could not open {}: {e}", source.label())),
        }
    }

    fn analysis_done(&mut self, analysis: FrameAnalysis) {
        if self.first_result_after.is_none() {
            let after = self.launched.elapsed();
            self.first_result_after = Some(after);
            if !self.config.blocking {
                eprintln!(
                    "triscope: first analysis shown {:.2} s after launch",
                    after.as_secs_f64()
                );
            }
        }
        for run in &analysis.runs {
            if let Err(e) = &run.estimate {
                self.notices.push(format!("{} on this window: {e}", run.method.name()));
            }
        }
        self.analysis = Some(Arc::new(analysis));
        self.adopt_rendered_heatmaps();
        // Its start candidates are another trace's: the drawn one is not among them (but the
        // first analysis draws the one the command line asked for).
        self.view.shown_start = self.config.start_candidate.take().map(|i| (self.view.trace_method, i));
        if let Some(i) = self.view.shown_start.map(|(_, i)| i) {
            let count = self.trace().map_or(0, |t| t.start_candidates.len());
            if i >= count {
                self.notices.push(format!(
                    "start candidate {i}: the {} trace has {count} (0 to {})",
                    self.view.trace_method.name(),
                    count.saturating_sub(1)
                ));
            }
        }
        if let (Some(spec), Some(scene)) = (self.config.detection.take(), &self.scene) {
            match detection_of(scene, &spec) {
                Ok(selection) => self.view.selection = Some(selection),
                Err(e) => self.notices.push(e),
            }
        }
        if let (Some(spec), Some(scene)) = (self.config.point.take(), &self.scene) {
            match image_point_of(scene, &spec) {
                Ok(selection) => self.view.selection = Some(selection),
                Err(e) => self.notices.push(e),
            }
        }
        self.analysis_key += 1;
        self.landscape = None;
        // The clip's table comes after the first screen is ready.
        if self.clip.is_none() && self.clip_job.is_none() {
            self.start_clip();
        }
    }

    /// Takes what finished jobs answered (waiting for them when `block`), in the order they
    /// start one another: scene, analysis, clip, landscape.
    fn settle_jobs(&mut self, block: bool) {
        if let Some((result, _)) = settle(&mut self.scene_job, block) {
            match result {
                Some((source, result)) => self.scene_loaded(source, result),
                None => self.errors.push("loading the scene failed unexpectedly".into()),
            }
        }
        if let Some((result, _)) = settle(&mut self.heatmaps_job, block) {
            match result {
                Some((dir, Ok(heatmaps))) => {
                    let given: usize = heatmaps.maps.iter().flatten().filter(|m| m.is_some()).count();
                    self.notices.push(format!(
                        "heatmaps from {}: {given} maps for {} frames × {} cameras (the keypoints' are rendered where none is given)",
                        dir.display(),
                        heatmaps.maps.len(),
                        heatmaps.maps.first().map_or(0, Vec::len)
                    ));
                    self.notices.extend(heatmaps.notes.iter().cloned());
                    self.set_user_heatmaps(Some(Arc::new(heatmaps)));
                    // A shown trace file is shown again over the new maps, not re-run.
                    let shown_trace = self.analysis.as_ref().and_then(|a| a.trace_file.clone());
                    match self.pending_trace.take().or(shown_trace) {
                        Some(path) => self.open_trace(path),
                        None => self.restart_after_heatmaps(),
                    }
                }
                Some((_, Err(e))) => {
                    // `e` names the file.
                    self.errors.push(format!("could not use the heatmaps: {e}"));
                    if let Some(path) = self.pending_trace.take() {
                        self.open_trace(path);
                    } else if self.analysis.is_none() && self.analysis_job.is_none() {
                        self.start_analysis();
                    }
                }
                None => self.errors.push("reading the heatmaps failed unexpectedly".into()),
            }
        }
        if let Some((result, _)) = settle(&mut self.analysis_job, block) {
            match result {
                Some(analysis) => self.analysis_done(analysis),
                None => self
                    .errors
                    .push("the analysis failed unexpectedly (a bug: please report it)".into()),
            }
        }
        if let Some((result, _)) = settle(&mut self.trace_job, block) {
            match result {
                Some((path, Ok(analysis))) => {
                    // The file's analysis replaces whatever the methods were computing.
                    self.analysis_job = None;
                    // The controls show the settings the file's runs were made with.
                    self.settings = analysis.settings.clone();
                    // The user's maps as the file's σ renders them: kept for the runs after it.
                    let shown = analysis.user_heatmaps.clone();
                    if let Some(shown) = shown.filter(|s| {
                        self.user_heatmaps
                            .as_ref()
                            .is_some_and(|u| u.dir == s.dir && !Arc::ptr_eq(u, s))
                    }) {
                        self.set_user_heatmaps(Some(shown));
                    }
                    let methods: Vec<&str> = analysis.runs.iter().map(|r| r.method.name()).collect();
                    self.notices.push(format!(
                        "showing the traces of {} in {} (Run re-runs every method)",
                        methods.join(", "),
                        path.display()
                    ));
                    let users: usize = analysis
                        .runs
                        .iter()
                        .filter_map(|r| r.trace.as_ref())
                        .map(|t| t.users_heatmaps)
                        .max()
                        .unwrap_or(0);
                    if users > 0 && self.user_heatmaps.is_none() {
                        self.notices.push(format!(
                            "{} was scored on {users} of your heatmaps: the views show heatmaps rendered from the keypoints until you open those (File > Open heatmaps…)",
                            path.display()
                        ));
                    } else if users == 0 && self.user_heatmaps.is_some() {
                        self.notices.push(format!(
                            "{} was scored on heatmaps rendered from the keypoints: those are shown, not yours",
                            path.display()
                        ));
                    }
                    if let Some(first) = analysis.runs.first() {
                        self.view.trace_method = first.method;
                    }
                    self.analysis_done(analysis);
                }
                Some((_, Err(e))) => {
                    // `e` names the file.
                    self.errors.push(format!("could not show the traces: {e}"));
                    if self.analysis.is_none() && self.analysis_job.is_none() {
                        self.start_analysis();
                    }
                }
                None => self.errors.push("reading the trace failed unexpectedly".into()),
            }
        }
        if let Some((result, started)) = settle(&mut self.clip_job, block) {
            match result {
                Some(report) => {
                    if !block {
                        eprintln!(
                            "triscope: whole clip evaluated in {:.1} s",
                            started.elapsed().as_secs_f64()
                        );
                    }
                    self.clip = Some(report);
                }
                None => self.errors.push("the clip evaluation failed unexpectedly".into()),
            }
        }
        if let Some((result, _)) = settle(&mut self.landscape_job, block) {
            match result {
                Some(landscape) => self.landscape = Some(landscape),
                None => self.errors.push("the likelihood sweep failed unexpectedly".into()),
            }
        }
        if let Some((result, _)) = settle(&mut self.export_job, block) {
            match result {
                Some(Ok(note)) => self.notices.push(note),
                Some(Err(e)) => self.errors.push(e),
                None => self.errors.push("the calibration export failed unexpectedly".into()),
            }
        }
        if let Some((result, _)) = settle(&mut self.embedding_job, block) {
            self.embedding_pending = None;
            match result {
                Some((key, Some(embedding))) => self.embedding_cache = Some((key, Arc::new(embedding))),
                Some((_, None)) => {} // stopped: a newer one replaced it
                None => self.errors.push("the t-SNE of the samples failed unexpectedly".into()),
            }
        }
    }

    fn poll_jobs(&mut self) {
        self.settle_jobs(false);
        if let Some(rx) = &self.dialogs {
            if let Ok(answer) = rx.try_recv() {
                self.dialogs = None;
                self.dialog_answered(answer);
            }
        }
        if self.busy() {
            // Progress bars move; the finished job also wakes the UI.
            self.ctx.request_repaint_after(Duration::from_millis(200));
        }
    }

    fn trace(&self) -> Option<&crate::trace::Trace> {
        self.analysis.as_ref()?.trace(self.view.trace_method)
    }

    /// The start candidate of the shown trace drawn in the 3D view (its index), if one is.
    fn shown_start(&self) -> Option<usize> {
        self.view
            .shown_start
            .filter(|(method, _)| *method == self.view.trace_method)
            .map(|(_, i)| i)
    }

    /// The source of the start candidate drawn in the 3D view, if one is.
    fn shown_start_source(&self) -> Option<&str> {
        let i = self.shown_start()?;
        self.trace()?.start_candidates.get(i).map(|c| c.source.as_str())
    }

    fn iteration_count(&self) -> usize {
        self.trace().map_or(0, |t| t.iterations.len())
    }

    fn iteration(&self) -> usize {
        let n = self.iteration_count();
        self.view
            .iteration
            .map_or(n.saturating_sub(1), |i| i.min(n.saturating_sub(1)))
    }

    fn step_iteration(&mut self, delta: isize) {
        let n = self.iteration_count() as isize;
        if n == 0 {
            return;
        }
        let i = (self.iteration() as isize + delta).clamp(0, n - 1);
        self.view.iteration = Some(i as usize);
    }

    /// Plays the iterations, from the first if the last is shown, or pauses.
    fn toggle_play(&mut self) {
        self.view.playing = !self.view.playing;
        if self.view.playing {
            if self.iteration() + 1 >= self.iteration_count() {
                self.view.iteration = Some(0);
            }
            // The shown iteration stays its 0.6 s before the first step.
            self.view.last_step = self.ctx.input(|i| i.time);
        }
    }

    fn step_frame(&mut self, delta: isize) {
        let Some(scene) = &self.scene else { return };
        let n = scene.frames.len() as isize;
        let step = match self.settings.window {
            WindowChoice::Frames(w) => w.max(1) as isize,
            WindowChoice::All => return,
        };
        let f = (self.settings.first_frame as isize + delta * step).clamp(0, n - 1) as usize;
        if f != self.settings.first_frame {
            self.settings.first_frame = f;
            self.start_analysis();
        }
    }

    /// Asks for a path for `action`: the system's dialog, with a field to type it beside.
    fn ask(&mut self, action: FileAction) {
        // rfd blocks until the dialog closes: keep it off the UI thread.
        let (tx, rx) = channel();
        let wake = self.wake();
        let dialog = self.config.file_dialog;
        std::thread::spawn(move || {
            let asked = Instant::now();
            let path = dialog(action);
            let at_once = path.is_none() && asked.elapsed() < NO_DIALOG_WITHIN;
            let _ = tx.send(DialogAnswer { action, path, at_once });
            wake();
        });
        self.dialogs = Some(rx);
        self.path_prompt = Some(PathPrompt {
            action,
            text: String::new(),
            no_dialog: false,
            focused: false,
        });
    }

    fn dialog_answered(&mut self, answer: DialogAnswer) {
        match answer.path {
            Some(path) => {
                self.path_prompt = None;
                self.file_chosen(answer.action, path);
            }
            // The prompt stays, to type the path in. (Its dialog's answer is the only one
            // received: a new prompt or a closed one drops the receiver.)
            None if answer.at_once => {
                if let Some(prompt) = self.path_prompt.as_mut() {
                    prompt.no_dialog = true;
                }
            }
            None => self.path_prompt = None,
        }
    }

    /// Opens what was dropped on the window ([`dropped_action`]; the first of several).
    fn files_dropped(&mut self, ctx: &egui::Context) {
        let dropped: Vec<PathBuf> = ctx.input(|i| i.raw.dropped_files.iter().map(|f| f.path().to_path_buf()).collect());
        let Some(first) = dropped.first() else {
            return;
        };
        if dropped.len() > 1 {
            self.notices.push(format!(
                "{} items dropped: opened {} only",
                dropped.len(),
                first.display()
            ));
        }
        match dropped_action(first) {
            Ok(action) => self.file_chosen(action, first.clone()),
            Err(e) => self.errors.push(e),
        }
    }

    fn file_chosen(&mut self, action: FileAction, path: PathBuf) {
        match action {
            FileAction::OpenDataset => self.load_scene(SceneSource::Dataset(path, None)),
            FileAction::OpenTrace => self.open_trace(path),
            FileAction::OpenHeatmaps => self.open_heatmaps(path),
            FileAction::ExportCalibration => self.start_export_calibration(path),
            FileAction::ExportTrace => match self.export_trace(&path) {
                Ok(()) => self.notices.push(format!("trace written to {}", path.display())),
                Err(e) => self.errors.push(e),
            },
        }
    }

    /// Writes the shown method's cameras of the current window as a Pose2Sim calibration
    /// ([`model::export_calibration`]), here and now (tests; the menu runs it as a job).
    pub fn export_calibration(&self, path: &std::path::Path) -> Result<String, String> {
        let (Some(scene), Some(analysis)) = (&self.scene, &self.analysis) else {
            return Err("nothing to export yet: no analysis".into());
        };
        model::export_calibration(scene, analysis, self.view.trace_method, &self.view.export_scale, path)
    }

    /// [`Self::export_calibration`] as a job (the menu's way: the uncertainty takes seconds);
    /// its notice or error is shown when it ends.
    pub fn start_export_calibration(&mut self, path: PathBuf) {
        let (Some(scene), Some(analysis)) = (self.scene.clone(), self.analysis.clone()) else {
            self.errors.push("nothing to export yet: no analysis".into());
            return;
        };
        let (method, scale) = (self.view.trace_method, self.view.export_scale);
        self.export_job = Some(Job::spawn("exporting the calibration", 1, self.wake(), move |_| {
            model::export_calibration(&scene, &analysis, method, &scale, &path)
        }));
    }

    /// Writes the shown method's trace as a trace file (which File → Open trace reads back).
    pub fn export_trace(&self, path: &std::path::Path) -> Result<(), String> {
        let method = self.view.trace_method;
        let trace = self
            .trace()
            .ok_or_else(|| format!("{} has no trace on this window", method.name()))?;
        crate::trace::write_trace_file(path, &[(method, 0, trace)]).map_err(|e| e.to_string())
    }

    fn keys(&mut self, ctx: &egui::Context) {
        if ctx.input_mut(|i| i.consume_shortcut(&OPEN_DATASET)) {
            self.ask(FileAction::OpenDataset);
        }
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let (left, right, shift) = ctx.input(|i| {
            (
                i.key_pressed(Key::ArrowLeft),
                i.key_pressed(Key::ArrowRight),
                i.modifiers.shift,
            )
        });
        // Escape selects nothing, unless it is closing a menu or a drop-down.
        if ctx.input(|i| i.key_pressed(Key::Escape)) && !egui::Popup::is_any_open(ctx) {
            self.view.selection = None;
        }
        // Space plays, as in video players, unless a focused widget takes it as a click.
        if ctx.memory(|m| m.focused().is_none()) && ctx.input(|i| i.key_pressed(Key::Space)) {
            self.toggle_play();
        }
        let delta = right as isize - left as isize;
        if delta != 0 {
            if shift {
                self.step_frame(delta);
            } else {
                self.step_iteration(delta);
            }
        }
        // Where the camera views are: 1…9 shows that camera alone, 0 every camera.
        if matches!(self.view.tab, Tab::Cameras | Tab::Overview) {
            let cameras = self.scene.as_ref().map_or(0, |s| s.cameras.len());
            const DIGITS: [Key; 10] = [
                Key::Num0,
                Key::Num1,
                Key::Num2,
                Key::Num3,
                Key::Num4,
                Key::Num5,
                Key::Num6,
                Key::Num7,
                Key::Num8,
                Key::Num9,
            ];
            // (Not Escape: it closes an open menu.)
            let pressed = ctx.input(|i| DIGITS.iter().position(|&k| i.key_pressed(k)));
            match pressed {
                Some(0) => self.view.camera_alone = None,
                Some(n) if n <= cameras => self.view.camera_alone = Some(n - 1),
                _ => return,
            }
            self.view.camera_zooms.clear();
        }
    }
}

impl eframe::App for TriscopeApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.poll_jobs();
        let ctx = ui.ctx().clone();
        let title = format!("{WINDOW_TITLE} — {}", self.scene_label());
        if title != self.window_title {
            ctx.send_viewport_cmd(egui::ViewportCommand::Title(title.clone()));
            self.window_title = title;
        }
        self.keys(&ctx);
        egui::Panel::top("menu").show(ui, |ui| self.menu_ui(ui));
        egui::Panel::bottom("timeline").show(ui, |ui| self.timeline_ui(ui));
        egui::Panel::left("controls").default_size(250.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| self.controls_ui(ui));
        });
        self.path_prompt_ui(&ctx);
        self.files_dropped(&ctx);
        panels::drop_target_ui(&ctx);
        egui::CentralPanel::default().show(ui, |ui| {
            self.messages_ui(ui);
            ui.horizontal(|ui| {
                for tab in Tab::ALL {
                    ui.selectable_value(&mut self.view.tab, tab, tab.title());
                }
            });
            ui.separator();
            match self.view.tab {
                Tab::Overview => self.overview_ui(ui),
                Tab::View3d => self.view3d_panel_ui(ui),
                Tab::Cameras => self.cameras_panel_ui(ui),
                Tab::Volume => self.volume_panel_ui(ui),
                Tab::Plots => self.plots_panel_ui(ui),
                Tab::Landscape => self.landscape_panel_ui(ui),
                Tab::Table => self.table_panel_ui(ui),
            }
        });
    }
}

pub use crate::value_name;

/// What a value means, as the CLI's `--help` says it (the variant's doc comment).
pub fn value_help<T: clap::ValueEnum>(value: &T) -> Option<String> {
    value
        .to_possible_value()
        .and_then(|p| p.get_help().map(ToString::to_string))
}

/// The window's title before a scene is named in it.
const WINDOW_TITLE: &str = "triscope";

/// Opens the app in a window.
pub fn run_native(config: AppConfig) -> Result<(), String> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1400.0, 880.0])
            .with_title(WINDOW_TITLE),
        ..Default::default()
    };
    eframe::run_native(
        "triscope",
        options,
        Box::new(|cc| Ok(Box::new(TriscopeApp::new(cc, config)))),
    )
    .map_err(|e| format!("could not open a window ({e}); `triscope snapshot` renders without a display"))
}

/// The index of the camera named `name`, or a message (for `--FLAG SPEC`) that lists the names.
fn camera_named(scene: &Scene, flag: &str, spec: &str, name: &str) -> Result<usize, String> {
    scene.cameras.iter().position(|c| c.name == name).ok_or_else(|| {
        let names: Vec<&str> = scene.cameras.iter().map(|c| c.name.as_str()).collect();
        format!("--{flag} {spec}: no camera {name} (the scene has {})", names.join(", "))
    })
}

/// The detection `CAMERA:JOINT` names (`cam_01:head`), or what is wrong with the name.
pub fn detection_of(scene: &Scene, spec: &str) -> Result<Selection, String> {
    use crate::scene::skeleton::JOINT_NAMES;
    let Some((camera, joint)) = spec.split_once(':') else {
        return Err(format!("--detection {spec}: expected CAMERA:JOINT, as cam_01:head"));
    };
    let camera_index = camera_named(scene, "detection", spec, camera)?;
    let Some(joint_index) = JOINT_NAMES.iter().position(|j| *j == joint) else {
        return Err(format!(
            "--detection {spec}: no joint {joint} (the joints are {})",
            JOINT_NAMES.join(", ")
        ));
    };
    Ok(Selection::Detection {
        camera: camera_index,
        joint: joint_index,
    })
}

/// The pixel `CAMERA:X,Y` names (`cam_01:757.8,328.7`), or what is wrong with it: it must lie
/// on the camera's sensor where its lens model can be undistorted.
pub fn image_point_of(scene: &Scene, spec: &str) -> Result<Selection, String> {
    let expected = || format!("--point {spec}: expected CAMERA:X,Y in pixels, as cam_01:540,300");
    let (camera, xy) = spec.split_once(':').ok_or_else(expected)?;
    let (x, y) = xy.split_once(',').ok_or_else(expected)?;
    let (Ok(x), Ok(y)) = (x.trim().parse::<f64>(), y.trim().parse::<f64>()) else {
        return Err(expected());
    };
    let index = camera_named(scene, "point", spec, camera)?;
    let c = &scene.cameras[index];
    let pixel = nalgebra::Vector2::new(x, y);
    if !c.contains_pixel(pixel) {
        let [width, height] = c.image_size;
        return Err(format!("--point {spec}: outside {camera}'s {width}×{height} px image"));
    }
    if c.normalized_from_pixel(pixel).is_none() {
        return Err(format!(
            "--point {spec}: {camera}'s lens model cannot undistort that pixel"
        ));
    }
    Ok(Selection::ImagePoint { camera: index, pixel })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dropped_folder_or_file_opens_as_what_it_holds() {
        let root = tempfile::tempdir().expect("a temporary folder can be made");
        let dir = |name: &str| {
            let d = root.path().join(name);
            std::fs::create_dir_all(&d).expect("a temporary folder can be made");
            d
        };
        let touch = |path: PathBuf| std::fs::write(path, b"").expect("a temporary file can be written");
        let pose2sim = dir("pose2sim");
        dir("pose2sim/pose/cam01_json");
        assert_eq!(dropped_action(&pose2sim), Ok(FileAction::OpenDataset));
        let npy = dir("npy");
        touch(dir("npy/cam01").join("0000.npy"));
        assert_eq!(dropped_action(&npy), Ok(FileAction::OpenHeatmaps));
        let npz = dir("npz");
        touch(npz.join("cam01.npz"));
        assert_eq!(dropped_action(&npz), Ok(FileAction::OpenHeatmaps));
        // A dataset that also holds heatmaps is the dataset; an empty folder goes to the
        // dataset loader, which names what is missing.
        touch(pose2sim.join("cam01.npz"));
        assert_eq!(dropped_action(&pose2sim), Ok(FileAction::OpenDataset));
        assert_eq!(dropped_action(&dir("empty")), Ok(FileAction::OpenDataset));
        let trace = root.path().join("run.JSON");
        touch(trace.clone());
        assert_eq!(dropped_action(&trace), Ok(FileAction::OpenTrace));
        let other = root.path().join("notes.txt");
        touch(other.clone());
        let error = dropped_action(&other).expect_err("a text file is not opened");
        assert!(
            error.contains("notes.txt") && error.contains("not something triscope opens"),
            "{error}"
        );
    }

    #[test]
    fn a_typed_path_reads_a_leading_tilde_as_home() {
        let Some(home) = std::env::var_os("HOME").filter(|h| !h.is_empty()) else {
            return;
        };
        let home = PathBuf::from(home);
        assert_eq!(typed_path("~"), home);
        assert_eq!(typed_path("~/data/run 1"), home.join("data/run 1"));
        // Another user's home, and a tilde inside a name, are left as typed.
        assert_eq!(typed_path("~alice/data"), PathBuf::from("~alice/data"));
        assert_eq!(typed_path("data/~/x"), PathBuf::from("data/~/x"));
        assert_eq!(typed_path("/abs/path"), PathBuf::from("/abs/path"));
    }
}
