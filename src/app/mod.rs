//! The desktop debugger (eframe + egui on wgpu). It shows what the estimator recorded: one
//! analysis (every method on the chosen frame or window, with the PT traces) computed on a
//! worker thread, the whole clip's table, and the likelihood landscape. Views turn that data
//! into drawings and never re-run the estimator.

pub mod cameras_view;
pub mod model;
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

use egui::{Color32, Key, RichText};

use crate::estimate::probtri::likelihood::LikelihoodKind;
use crate::estimate::probtri::{Init, Output, ProposalKind, Strategy};
use crate::estimate::Method;
use crate::eval::EvalReport;
use crate::geometry::camera_center;
use crate::geometry::metrics::camera_error;
use crate::scene::skeleton::JOINT_NAMES;
use crate::scene::synthetic::{NoiseModel, Preset, SyntheticOptions};
use crate::scene::Scene;
use cameras_view::{cameras_ui, detection_text, CamerasOptions, TextureCache};
use model::{
    analyse, analyse_steps, evaluate_clip, evaluate_clip_steps, landscape, methods_for, FrameAnalysis, Job, Landscape,
    LandscapeRequest, Poll, RunSettings, SceneSource, WindowChoice,
};
use view3d::{build_scene3d, view3d_ui, Eye, Scene3d, Scene3dOptions};
use volume_view::{volume_ui, VolumeOptions};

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
    /// Compute everything before the first frame (headless snapshots and tests).
    pub blocking: bool,
    /// Also evaluate every frame of the clip for the table (about 20 s on the demo, 2 cores).
    pub evaluate_clip: bool,
    /// Show "—" for measured times, so that images do not depend on the clock.
    pub hide_timings: bool,
}

impl Default for AppConfig {
    fn default() -> Self {
        Self {
            source: SceneSource::Demo,
            settings: RunSettings::default(),
            tab: Tab::Overview,
            iteration: None,
            blocking: false,
            evaluate_clip: true,
            hide_timings: false,
        }
    }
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
    playing: bool,
    last_step: f64,
    eye: Option<Eye>,
    volume: VolumeOptions,
    landscape: LandscapeRequest,
    selection: Option<Selection>,
}

enum DialogAnswer {
    OpenDataset(Option<PathBuf>),
    ExportCalibration(Option<PathBuf>),
    ExportTrace(Option<PathBuf>),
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
    clip: Option<EvalReport>,
    landscape: Option<Landscape>,
    scene_job: Option<Job<(SceneSource, Result<Scene, String>)>>,
    analysis_job: Option<Job<FrameAnalysis>>,
    clip_job: Option<Job<EvalReport>>,
    landscape_job: Option<Job<Landscape>>,
    dialogs: Option<Receiver<DialogAnswer>>,
    view: ViewState,
    errors: Vec<String>,
    notices: Vec<String>,
    gpu: bool,
    textures: TextureCache,
    scene3d_cache: Option<(u64, Scene3dOptions, Scene3d)>,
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
                noise: NoiseModel {
                    noise_px: 4.0,
                    outliers: 0.05,
                    ..NoiseModel::default()
                },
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
            clip_job: None,
            landscape_job: None,
            dialogs: None,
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
                playing: false,
                last_step: 0.0,
                eye: None,
                volume: VolumeOptions::default(),
                landscape: LandscapeRequest::default(),
                selection: None,
            },
            errors: Vec::new(),
            notices: Vec::new(),
            gpu,
            textures: TextureCache::default(),
            scene3d_cache: None,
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

    pub fn errors(&self) -> &[String] {
        &self.errors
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
            || self.clip_job.is_some()
            || self.landscape_job.is_some()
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
        let label = format!(
            "analysing frame {}",
            scene.frames.get(settings.first_frame).map_or(0, |f| f.number)
        );
        self.analysis_job = Some(Job::spawn(label, analyse_steps(&scene), self.wake(), move |tick| {
            analyse(&scene, &settings, tick)
        }));
    }

    fn start_clip(&mut self) {
        let Some(scene) = self.scene.clone() else { return };
        if !self.config.evaluate_clip {
            return;
        }
        let settings = self.settings.clone();
        let blocking = self.config.blocking;
        self.clip_job = Some(Job::spawn(
            "evaluating every frame",
            evaluate_clip_steps(&scene),
            self.wake(),
            move |tick| {
                // Its own pool, so that the analysis the user waits for is not queued behind
                // a hundred background frames in rayon's global pool.
                let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
                let threads = if blocking { cores } else { (cores / 2).max(1) };
                match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
                    Ok(pool) => pool.install(|| evaluate_clip(&scene, &settings, tick)),
                    Err(_) => evaluate_clip(&scene, &settings, tick),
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

    /// Waits for every job (headless mode).
    fn finish_jobs(&mut self) {
        for _ in 0..4 {
            if let Some(job) = self.scene_job.take() {
                match job.wait() {
                    Some((source, result)) => self.scene_loaded(source, result),
                    None => self.errors.push("loading the scene failed unexpectedly".into()),
                }
            }
            if let Some(job) = self.analysis_job.take() {
                if let Some(a) = job.wait() {
                    self.analysis_done(a);
                }
            }
            if let Some(job) = self.clip_job.take() {
                self.clip = job.wait();
            }
            if self.view.tab == Tab::Landscape && self.landscape.is_none() {
                self.start_landscape();
            }
            if let Some(job) = self.landscape_job.take() {
                self.landscape = job.wait();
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
                self.view.methods = methods_for(&scene);
                self.settings.first_frame = self.settings.first_frame.min(scene.frames.len().saturating_sub(1));
                self.scene = Some(Arc::new(scene));
                self.analysis = None;
                self.clip = None;
                self.landscape = None;
                self.view.eye = None;
                self.view.selection = None;
                self.clip_job = None;
                self.start_analysis();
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
        self.analysis_key += 1;
        self.landscape = None;
        // The clip's table comes after the first screen is ready.
        if self.clip.is_none() && self.clip_job.is_none() {
            self.start_clip();
        }
    }

    fn poll_jobs(&mut self) {
        if let Some(job) = &self.scene_job {
            match job.poll() {
                Poll::Running => {}
                Poll::Done((source, result)) => {
                    self.scene_job = None;
                    self.scene_loaded(source, result);
                }
                Poll::Lost => {
                    self.scene_job = None;
                    self.errors.push("loading the scene failed unexpectedly".into());
                }
            }
        }
        if let Some(job) = &self.analysis_job {
            match job.poll() {
                Poll::Running => {}
                Poll::Done(a) => {
                    self.analysis_job = None;
                    self.analysis_done(a);
                }
                Poll::Lost => {
                    self.analysis_job = None;
                    self.errors
                        .push("the analysis failed unexpectedly (a bug: please report it)".into());
                }
            }
        }
        if let Some(job) = &self.clip_job {
            match job.poll() {
                Poll::Running => {}
                Poll::Done(r) => {
                    eprintln!(
                        "triscope: whole clip evaluated in {:.1} s",
                        job.started.elapsed().as_secs_f64()
                    );
                    self.clip_job = None;
                    self.clip = Some(r);
                }
                Poll::Lost => {
                    self.clip_job = None;
                    self.errors.push("the clip evaluation failed unexpectedly".into());
                }
            }
        }
        if let Some(job) = &self.landscape_job {
            match job.poll() {
                Poll::Running => {}
                Poll::Done(l) => {
                    self.landscape_job = None;
                    self.landscape = Some(l);
                }
                Poll::Lost => {
                    self.landscape_job = None;
                    self.errors.push("the likelihood sweep failed unexpectedly".into());
                }
            }
        }
        if let Some(rx) = &self.dialogs {
            if let Ok(answer) = rx.try_recv() {
                self.dialogs = None;
                self.dialog_answered(answer);
            }
        }
        let running = self.scene_job.is_some()
            || self.analysis_job.is_some()
            || self.clip_job.is_some()
            || self.landscape_job.is_some();
        if running {
            // Progress bars move; the finished job also wakes the UI.
            self.ctx.request_repaint_after(Duration::from_millis(200));
        }
    }

    fn trace(&self) -> Option<&crate::trace::Trace> {
        self.analysis.as_ref()?.trace(self.view.trace_method)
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

    fn ask(&mut self, make: impl FnOnce() -> DialogAnswer + Send + 'static) {
        // rfd blocks until the dialog closes: keep it off the UI thread.
        let (tx, rx) = channel();
        let wake = self.wake();
        std::thread::spawn(move || {
            let _ = tx.send(make());
            wake();
        });
        self.dialogs = Some(rx);
    }

    fn dialog_answered(&mut self, answer: DialogAnswer) {
        match answer {
            DialogAnswer::OpenDataset(Some(dir)) => self.load_scene(SceneSource::Dataset(dir)),
            DialogAnswer::ExportCalibration(Some(path)) => match self.export_calibration(&path) {
                Ok(note) => self.notices.push(note),
                Err(e) => self.errors.push(e),
            },
            DialogAnswer::ExportTrace(Some(path)) => match self.export_trace(&path) {
                Ok(()) => self.notices.push(format!("trace written to {}", path.display())),
                Err(e) => self.errors.push(e),
            },
            _ => {}
        }
    }

    /// Writes the shown method's cameras of the current window as a Pose2Sim calibration,
    /// scaled by the default body height.
    pub fn export_calibration(&self, path: &std::path::Path) -> Result<String, String> {
        use crate::calibrate::{
            calibration_from_estimate, ScaleSource, DEFAULT_BODY_HEIGHT_M, DEFAULT_BODY_HEIGHT_SD_M,
        };
        let (Some(scene), Some(analysis)) = (&self.scene, &self.analysis) else {
            return Err("nothing to export yet: no analysis".into());
        };
        let method = self.view.trace_method;
        let estimate = analysis
            .run(method)
            .and_then(|r| r.estimate.as_ref().ok())
            .ok_or_else(|| format!("{} has no estimate on this window", method.name()))?;
        let mut window = (**scene).clone();
        window.select_frames(analysis.frames.clone());
        let scale = ScaleSource::BodyHeight {
            metres: DEFAULT_BODY_HEIGHT_M,
            sd: DEFAULT_BODY_HEIGHT_SD_M,
        };
        let calibration = calibration_from_estimate(&window, &estimate.camera_from_cam0, &estimate.joints, &scale)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        let text = crate::scene::io::calibration::format_calibration(&calibration.cameras);
        std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(format!(
            "calibration of {} written to {} (scale: {})",
            method.name(),
            path.display(),
            calibration.scale_description
        ))
    }

    pub fn export_trace(&self, path: &std::path::Path) -> Result<(), String> {
        let trace = self
            .trace()
            .ok_or_else(|| format!("{} has no trace on this window", self.view.trace_method.name()))?;
        let json = serde_json::to_string(trace).map_err(|e| format!("{}: {e}", path.display()))?;
        std::fs::write(path, json).map_err(|e| format!("{}: {e}", path.display()))
    }

    fn keys(&mut self, ctx: &egui::Context) {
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
        let delta = right as isize - left as isize;
        if delta != 0 {
            if shift {
                self.step_frame(delta);
            } else {
                self.step_iteration(delta);
            }
        }
    }

    fn menu_ui(&mut self, ui: &mut egui::Ui) {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                if ui.button("Open dataset…").clicked() {
                    self.ask(|| DialogAnswer::OpenDataset(rfd::FileDialog::new().pick_folder()));
                }
                if ui.button("Bundled demo").clicked() {
                    self.load_scene(SceneSource::Demo);
                }
                ui.separator();
                if ui.button("Export calibration…").clicked() {
                    self.ask(|| {
                        DialogAnswer::ExportCalibration(
                            rfd::FileDialog::new().set_file_name("Calib_triscope.toml").save_file(),
                        )
                    });
                }
                if ui.button("Export trace…").clicked() {
                    self.ask(|| {
                        DialogAnswer::ExportTrace(rfd::FileDialog::new().set_file_name("trace.json").save_file())
                    });
                }
                ui.separator();
                if ui.button("Quit").clicked() {
                    ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
                }
            });
            ui.menu_button("View", |ui| {
                for tab in Tab::ALL {
                    if ui.selectable_label(self.view.tab == tab, tab.title()).clicked() {
                        self.view.tab = tab;
                    }
                }
            });
            ui.separator();
            ui.label(RichText::new(self.source.label()).weak());
        });
    }

    fn controls_ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Scene");
        ui.label(self.source.label());
        ui.horizontal(|ui| {
            if ui.button("Demo").clicked() {
                self.load_scene(SceneSource::Demo);
            }
            if ui.button("Open dataset…").clicked() {
                self.ask(|| DialogAnswer::OpenDataset(rfd::FileDialog::new().pick_folder()));
            }
        });
        egui::CollapsingHeader::new("Synthetic scene").show(ui, |ui| {
            let o = &mut self.draft_source;
            egui::ComboBox::from_label("Preset")
                .selected_text(format!("{:?}", o.preset).to_lowercase())
                .show_ui(ui, |ui| {
                    for p in [Preset::H36m, Preset::Panoptic, Preset::Random] {
                        ui.selectable_value(&mut o.preset, p, format!("{p:?}").to_lowercase());
                    }
                });
            ui.add(egui::Slider::new(&mut o.noise.noise_px, 0.0..=20.0).text("noise px"));
            ui.add(egui::Slider::new(&mut o.noise.outliers, 0.0..=0.5).text("outliers"));
            ui.add(egui::Slider::new(&mut o.noise.missing, 0.0..=0.5).text("missing"));
            ui.add(egui::DragValue::new(&mut o.seed).prefix("seed "));
            if ui.button("Generate").clicked() {
                let source = SceneSource::Synthetic(*o);
                self.load_scene(source);
            }
        });
        ui.separator();
        ui.heading("Run");
        let frames = self.scene.as_ref().map_or(1, |s| s.frames.len());
        ui.horizontal(|ui| {
            ui.label("Window");
            for (label, w) in [
                ("1 frame", WindowChoice::Frames(1)),
                ("20", WindowChoice::Frames(20)),
                ("all", WindowChoice::All),
            ] {
                ui.selectable_value(&mut self.settings.window, w, label);
            }
        });
        ui.add(egui::Slider::new(&mut self.settings.first_frame, 0..=frames.saturating_sub(1)).text("first frame"));
        ui.add(egui::DragValue::new(&mut self.settings.seed).prefix("seed "));
        let pt = &mut self.settings.pt;
        ui.add(
            egui::Slider::new(&mut pt.samples, 16..=2048)
                .logarithmic(true)
                .text("samples"),
        );
        ui.add(egui::Slider::new(&mut pt.iterations, 1..=12).text("iterations"));
        egui::ComboBox::from_label("Init")
            .selected_text(format!("{:?}", pt.init).to_lowercase())
            .show_ui(ui, |ui| {
                for v in [Init::Search, Init::Mixture, Init::Uniform] {
                    ui.selectable_value(&mut pt.init, v, format!("{v:?}").to_lowercase());
                }
            });
        egui::ComboBox::from_label("Likelihood (pt)")
            .selected_text(plots::kind_name(pt.likelihood.kind))
            .show_ui(ui, |ui| {
                for v in [
                    LikelihoodKind::Product,
                    LikelihoodKind::HeatmapPoints,
                    LikelihoodKind::Points,
                    LikelihoodKind::Paper,
                ] {
                    ui.selectable_value(&mut pt.likelihood.kind, v, plots::kind_name(v));
                }
            });
        egui::ComboBox::from_label("Strategy")
            .selected_text(format!("{:?}", pt.strategy).to_lowercase())
            .show_ui(ui, |ui| {
                for v in [Strategy::Is, Strategy::Elite] {
                    ui.selectable_value(&mut pt.strategy, v, format!("{v:?}").to_lowercase());
                }
            });
        egui::ComboBox::from_label("Proposal")
            .selected_text(format!("{:?}", pt.proposal).to_lowercase())
            .show_ui(ui, |ui| {
                for v in [ProposalKind::Coupled, ProposalKind::Independent] {
                    ui.selectable_value(&mut pt.proposal, v, format!("{v:?}").to_lowercase());
                }
            });
        egui::ComboBox::from_label("Output")
            .selected_text(format!("{:?}", pt.output).to_lowercase())
            .show_ui(ui, |ui| {
                for v in [Output::Map, Output::Mean] {
                    ui.selectable_value(&mut pt.output, v, format!("{v:?}").to_lowercase());
                }
            });
        ui.horizontal(|ui| {
            let changed = self.analysis.as_ref().is_some_and(|a| a.settings != self.settings);
            let run = ui.add_enabled(
                self.scene.is_some(),
                egui::Button::new(if changed { "Run *" } else { "Run" }),
            );
            if run.clicked() {
                self.start_analysis();
            }
            if ui
                .button("Evaluate clip")
                .on_hover_text("every frame, every method, for the table")
                .clicked()
            {
                self.config.evaluate_clip = true;
                self.start_clip();
            }
        });
        ui.separator();
        ui.heading("Show");
        let methods = self.scene.as_ref().map_or_else(Vec::new, |s| methods_for(s));
        ui.horizontal_wrapped(|ui| {
            for m in &methods {
                let mut on = self.view.methods.contains(m);
                let text = RichText::new(m.name()).color(style::method_color(*m));
                if ui.checkbox(&mut on, text).changed() {
                    if on {
                        self.view.methods.push(*m);
                    } else {
                        self.view.methods.retain(|x| x != m);
                    }
                }
            }
        });
        ui.checkbox(&mut self.view.show_hypotheses, "sampled hypotheses");
        ui.checkbox(&mut self.view.show_voxels, "volume voxels (>= half max)");
        ui.checkbox(&mut self.view.show_skeletons, "skeletons");
        ui.checkbox(&mut self.view.residuals, "2D residuals");
        ui.horizontal(|ui| {
            ui.label("Trace of");
            ui.selectable_value(&mut self.view.trace_method, Method::Pt, "pt");
            ui.selectable_value(&mut self.view.trace_method, Method::PtPoints, "pt-points");
        });
        style::color_bar_ui(ui, style::viridis, "w/w_max 1e-4", "1");
        ui.separator();
        ui.heading("Selection");
        match &self.view.selection {
            None => {
                ui.label(RichText::new("Click a camera, a sample or a joint.").weak());
            }
            Some(s) => {
                let text = self.selection_text(s);
                ui.label(RichText::new(text).monospace());
            }
        }
    }

    fn selection_text(&self, selection: &Selection) -> String {
        let (Some(scene), Some(analysis)) = (&self.scene, &self.analysis) else {
            return String::new();
        };
        let truth = analysis.truth.as_ref();
        match *selection {
            Selection::Camera { method, camera } => {
                let pose = match method {
                    None => truth.map(|t| t[camera]),
                    Some(m) => analysis
                        .run(m)
                        .and_then(|r| r.estimate.as_ref().ok())
                        .map(|e| e.camera_from_cam0[camera]),
                };
                let Some(pose) = pose else { return String::new() };
                let c = camera_center(&pose);
                let mut text = format!(
                    "{} of {}\ncentre ({:.3}, {:.3}, {:.3})\nrotation {:.2}° about ({:.2}, {:.2}, {:.2})",
                    scene.cameras[camera].name,
                    method.map_or("ground truth", |m| m.name()),
                    c.x,
                    c.y,
                    c.z,
                    pose.rotation.angle().to_degrees(),
                    pose.rotation.axis().map_or(0.0, |a| a.x),
                    pose.rotation.axis().map_or(0.0, |a| a.y),
                    pose.rotation.axis().map_or(0.0, |a| a.z),
                );
                if let (Some(t), Some(_)) = (truth, method) {
                    let e = camera_error(&pose, &t[camera]);
                    text.push_str(&format!(
                        "\nerror: rotation {:.2}°, translation direction {:.2}°",
                        e.rot_err_deg, e.trans_dir_err_deg
                    ));
                }
                text
            }
            Selection::Sample { iteration, sample } => {
                let Some(s) = self
                    .trace()
                    .and_then(|t| t.iterations.get(iteration))
                    .and_then(|i| i.samples.get(sample))
                else {
                    return String::new();
                };
                let mut text = format!(
                    "sample {sample} of iteration {iteration}\nlog L {:.2}\nlog q {:.2}\nweight {:.3e}\nrefit weight {:.3e}",
                    s.log_likelihood, s.log_proposal, s.weight, s.refit_weight
                );
                if let Some(t) = truth {
                    for (k, (p, tp)) in s.poses.iter().zip(t).enumerate().skip(1) {
                        let e = camera_error(p, tp);
                        text.push_str(&format!(
                            "\n{}: {:.2}° / {:.2}°",
                            scene.cameras[k].name, e.rot_err_deg, e.trans_dir_err_deg
                        ));
                    }
                }
                text
            }
            Selection::Joint { method, joint } => {
                let p = method
                    .and_then(|m| analysis.run(m))
                    .and_then(|r| r.estimate.as_ref().ok())
                    .and_then(|e| e.joints.first().and_then(|s| s[joint]));
                let Some(p) = p else { return String::new() };
                let mut text = format!(
                    "{} of {}\n({:.3}, {:.3}, {:.3})",
                    JOINT_NAMES[joint],
                    method.map_or("reference", |m| m.name()),
                    p.x,
                    p.y,
                    p.z
                );
                if let Some(t) = analysis.truth_joints.first().and_then(|s| s[joint]) {
                    text.push_str(&format!("\n{:.4} from the reference (normalised)", (p - t).norm()));
                }
                text
            }
            Selection::Detection { camera, joint } => detection_text(scene, analysis, camera, joint),
        }
    }

    fn timeline_ui(&mut self, ui: &mut egui::Ui) {
        let n = self.iteration_count();
        let current = self.iteration();
        ui.horizontal(|ui| {
            if ui.button("|< Initialisation").clicked() {
                self.view.iteration = Some(0);
            }
            if ui.button("< Previous").clicked() {
                self.step_iteration(-1);
            }
            let mut i = current;
            if n > 0 && ui.add(egui::Slider::new(&mut i, 0..=n - 1).text("iteration")).changed() {
                self.view.iteration = Some(i);
            }
            if ui.button("Next >").clicked() {
                self.step_iteration(1);
            }
            let play_label = if self.view.playing { "Pause" } else { "Play" };
            if ui.button(play_label).clicked() {
                self.view.playing = !self.view.playing;
                if self.view.playing && current + 1 >= n {
                    self.view.iteration = Some(0);
                }
            }
            if let Some(it) = self.trace().and_then(|t| t.iterations.get(current)) {
                let phase = if current == 0 {
                    "initialisation".to_string()
                } else {
                    format!("iteration {current}")
                };
                ui.label(format!(
                    "{phase} of {}: {} samples, T = {:.2}, ESS {:.1}, best log L {:.1}",
                    n.saturating_sub(1),
                    it.samples.len(),
                    it.temperature,
                    it.ess,
                    it.best_log_likelihood
                ));
            } else {
                ui.label(format!("no trace for {}", self.view.trace_method.name()));
            }
        });
        ui.horizontal(|ui| {
            if ui.button("< Previous frame").clicked() {
                self.step_frame(-1);
            }
            if ui.button("Next frame >").clicked() {
                self.step_frame(1);
            }
            if let (Some(scene), Some(a)) = (&self.scene, &self.analysis) {
                let numbers: Vec<i64> = scene.frames[a.frames.clone()].iter().map(|f| f.number).collect();
                ui.label(match numbers.as_slice() {
                    [one] => format!("frame {one} ({} of {})", a.frames.start + 1, scene.frames.len()),
                    [first, .., last] => format!("frames {first}–{last} ({} frames)", numbers.len()),
                    [] => String::new(),
                });
            }
            ui.label(RichText::new("keys: Left/Right iteration, Shift+Left/Right frame").weak());
            for job in [
                self.scene_job.as_ref().map(|j| (j.label.clone(), j.fraction())),
                self.analysis_job.as_ref().map(|j| (j.label.clone(), j.fraction())),
                self.clip_job.as_ref().map(|j| (j.label.clone(), j.fraction())),
                self.landscape_job.as_ref().map(|j| (j.label.clone(), j.fraction())),
            ]
            .into_iter()
            .flatten()
            {
                ui.add(egui::ProgressBar::new(job.1).desired_width(160.0).text(job.0));
            }
        });
        if self.view.playing {
            let now = ui.input(|i| i.time);
            if now - self.view.last_step > 0.6 {
                self.view.last_step = now;
                if current + 1 >= n {
                    self.view.playing = false;
                } else {
                    self.step_iteration(1);
                }
            }
            ui.ctx().request_repaint_after(Duration::from_millis(100));
        }
    }

    fn messages_ui(&mut self, ui: &mut egui::Ui) {
        let mut dismiss = None;
        for (i, e) in self.errors.iter().enumerate() {
            ui.horizontal(|ui| {
                ui.label(RichText::new(format!("Error: {e}")).color(Color32::LIGHT_RED));
                if ui.small_button("Dismiss").clicked() {
                    dismiss = Some(i);
                }
            });
        }
        if let Some(i) = dismiss {
            self.errors.remove(i);
        }
        if !self.notices.is_empty() {
            egui::CollapsingHeader::new(format!("{} notes", self.notices.len()))
                .id_salt("notices")
                .show(ui, |ui| {
                    for n in &self.notices {
                        ui.label(RichText::new(n).weak());
                    }
                    if ui.small_button("Clear").clicked() {
                        self.notices.clear();
                    }
                });
        }
    }

    fn scene3d(&mut self) -> Option<Scene3d> {
        let analysis = self.analysis.clone()?;
        let scene = self.scene.clone()?;
        let options = Scene3dOptions {
            methods: self.view.methods.clone(),
            trace_method: self.view.trace_method,
            iteration: self.iteration(),
            show_hypotheses: self.view.show_hypotheses,
            show_voxels: self.view.show_voxels,
            show_skeletons: self.view.show_skeletons,
        };
        if let Some((key, o, s)) = &self.scene3d_cache {
            if *key == self.analysis_key && *o == options {
                return Some(s.clone());
            }
        }
        let built = build_scene3d(&analysis, &scene.cameras, &options);
        self.scene3d_cache = Some((self.analysis_key, options, built.clone()));
        Some(built)
    }

    fn view3d_panel_ui(&mut self, ui: &mut egui::Ui) {
        let Some(scene3d) = self.scene3d() else {
            waiting_ui(ui);
            return;
        };
        let eye = self.view.eye.get_or_insert_with(|| Eye::fit(&scene3d.extent));
        let truth = self.analysis.as_ref().is_some_and(|a| a.truth.is_some());
        plots::method_legend_ui(ui, &self.view.methods, truth);
        if let Some(s) = view3d_ui(
            ui,
            egui::Id::unique("view3d"),
            &scene3d,
            eye,
            self.gpu,
            self.view.selection.as_ref(),
        ) {
            self.view.selection = Some(s);
        }
    }

    fn cameras_panel_ui(&mut self, ui: &mut egui::Ui) {
        let (Some(scene), Some(analysis)) = (self.scene.clone(), self.analysis.clone()) else {
            waiting_ui(ui);
            return;
        };
        ui.horizontal(|ui| {
            egui::ComboBox::from_label("Heatmap")
                .selected_text(self.view.heatmap_joint.map_or("all joints (max)", |j| JOINT_NAMES[j]))
                .show_ui(ui, |ui| {
                    ui.selectable_value(&mut self.view.heatmap_joint, None, "all joints (max)");
                    for (j, name) in JOINT_NAMES.iter().enumerate() {
                        ui.selectable_value(&mut self.view.heatmap_joint, Some(j), *name);
                    }
                });
            ui.label(RichText::new("circle: detection (size: confidence), cross: reprojection, line: residual").weak());
        });
        let options = CamerasOptions {
            methods: self.view.methods.clone(),
            joint: self.view.heatmap_joint,
            residuals: self.view.residuals,
        };
        if let Some(s) = cameras_ui(ui, &scene, &analysis, self.analysis_key, &mut self.textures, &options) {
            self.view.selection = Some(s);
        }
    }

    fn volume_panel_ui(&mut self, ui: &mut egui::Ui) {
        let Some(analysis) = self.analysis.clone() else {
            waiting_ui(ui);
            return;
        };
        match analysis.trace(self.view.trace_method) {
            Some(trace) => volume_ui(ui, trace, analysis.truth_joints.first(), &mut self.view.volume),
            None => {
                ui.label(format!(
                    "{} left no trace on this window.",
                    self.view.trace_method.name()
                ));
            }
        }
    }

    fn plots_panel_ui(&mut self, ui: &mut egui::Ui) {
        let (Some(scene), Some(analysis)) = (self.scene.clone(), self.analysis.clone()) else {
            waiting_ui(ui);
            return;
        };
        let Some(trace) = analysis.trace(self.view.trace_method) else {
            ui.label(format!(
                "{} left no trace on this window.",
                self.view.trace_method.name()
            ));
            return;
        };
        let names: Vec<String> = scene.cameras.iter().map(|c| c.name.clone()).collect();
        let iteration = self.iteration();
        let total = ui.available_height();
        ui.allocate_ui(egui::vec2(ui.available_width(), total * 0.6), |ui| {
            plots::convergence_ui(ui, trace, iteration, &names, false);
        });
        ui.label(format!("iteration {iteration}: weights (left) and samples on their two principal axes, coloured by log-likelihood (right)"));
        plots::samples_ui(ui, trace, iteration);
    }

    fn landscape_panel_ui(&mut self, ui: &mut egui::Ui) {
        let Some(scene) = self.scene.clone() else {
            waiting_ui(ui);
            return;
        };
        let request = &mut self.view.landscape;
        ui.horizontal(|ui| {
            egui::ComboBox::from_label("Camera")
                .selected_text(scene.cameras.get(request.camera).map_or("", |c| c.name.as_str()))
                .show_ui(ui, |ui| {
                    for (k, c) in scene.cameras.iter().enumerate().skip(1) {
                        ui.selectable_value(&mut request.camera, k, &c.name);
                    }
                });
            const SWEEPS: [&str; 5] = [
                "rotation about x (tilt)",
                "rotation about y (pan)",
                "rotation about z (roll)",
                "translation direction (1st tangent)",
                "translation direction (2nd tangent)",
            ];
            egui::ComboBox::from_label("Sweep")
                .selected_text(SWEEPS[request.axis.min(4)])
                .show_ui(ui, |ui| {
                    for (a, name) in SWEEPS.iter().enumerate() {
                        ui.selectable_value(&mut request.axis, a, *name);
                    }
                });
            egui::ComboBox::from_label("Range")
                .selected_text(format!("±{:.0}°", request.half_range_deg))
                .show_ui(ui, |ui| {
                    for r in [10.0, 45.0, 180.0] {
                        ui.selectable_value(&mut request.half_range_deg, r, format!("±{r:.0}°"));
                    }
                });
            ui.selectable_value(&mut request.through, Method::Pt, "through pt");
            ui.selectable_value(&mut request.through, Method::PtPoints, "through pt-points");
        });
        ui.label(
            RichText::new(
                "log-likelihood along a turn of one camera about its own axis (centre kept) or of its translation direction, through the estimate and through the ground truth; each curve's maximum is 0",
            )
            .weak(),
        );
        let stale = self.landscape.as_ref().is_none_or(|l| l.request != self.view.landscape);
        if stale && self.landscape_job.is_none() && self.analysis.is_some() {
            self.start_landscape();
        }
        match &self.landscape {
            Some(l) => plots::landscape_ui(ui, l, style::method_color(l.request.through)),
            None => waiting_ui(ui),
        }
    }

    fn table_panel_ui(&mut self, ui: &mut egui::Ui) {
        let Some(analysis) = self.analysis.clone() else {
            waiting_ui(ui);
            return;
        };
        egui::ScrollArea::vertical().id_salt("tables").show(ui, |ui| {
            ui.label(RichText::new("This window").strong());
            table::table_ui(ui, "window-table", &analysis.report, self.config.hide_timings);
            ui.add_space(10.0);
            ui.label(RichText::new("Whole clip, per frame").strong());
            match (&self.clip, &self.clip_job) {
                (Some(clip), _) => table::table_ui(ui, "clip-table", clip, self.config.hide_timings),
                (None, Some(job)) => {
                    ui.add(egui::ProgressBar::new(job.fraction()).text("evaluating every frame…"));
                }
                (None, None) => {
                    ui.label("Not evaluated (press “Evaluate clip”).");
                }
            }
        });
    }

    fn overview_ui(&mut self, ui: &mut egui::Ui) {
        let rect = ui.available_rect_before_wrap();
        let top = egui::Rect::from_min_max(rect.min, egui::pos2(rect.max.x, rect.top() + rect.height() * 0.62));
        let (left, right) = split_columns(top, 0.5);
        let bottom = egui::Rect::from_min_max(egui::pos2(rect.left(), top.bottom() + 6.0), rect.max);
        let (bottom_left, bottom_right) = split_columns(bottom, 0.42);
        ui.scope_builder(egui::UiBuilder::new().max_rect(left), |ui| self.view3d_panel_ui(ui));
        ui.scope_builder(
            egui::UiBuilder::new().max_rect(right.shrink2(egui::vec2(4.0, 0.0))),
            |ui| self.cameras_panel_ui(ui),
        );
        ui.scope_builder(egui::UiBuilder::new().max_rect(bottom_left), |ui| {
            if let (Some(scene), Some(trace)) = (self.scene.clone(), self.trace().cloned()) {
                let names: Vec<String> = scene.cameras.iter().map(|c| c.name.clone()).collect();
                plots::convergence_ui(ui, &trace, self.iteration(), &names, true);
            } else {
                waiting_ui(ui);
            }
        });
        ui.scope_builder(
            egui::UiBuilder::new().max_rect(bottom_right.shrink2(egui::vec2(6.0, 0.0))),
            |ui| self.table_panel_ui(ui),
        );
        ui.allocate_rect(rect, egui::Sense::hover());
    }
}

fn split_columns(rect: egui::Rect, fraction: f32) -> (egui::Rect, egui::Rect) {
    let x = rect.left() + rect.width() * fraction;
    (
        egui::Rect::from_min_max(rect.min, egui::pos2(x, rect.bottom())),
        egui::Rect::from_min_max(egui::pos2(x, rect.top()), rect.max),
    )
}

fn waiting_ui(ui: &mut egui::Ui) {
    ui.horizontal(|ui| {
        ui.spinner();
        ui.label("computing…");
    });
}

impl eframe::App for TriscopeApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.poll_jobs();
        let ctx = ui.ctx().clone();
        self.keys(&ctx);
        egui::Panel::top("menu").show(ui, |ui| self.menu_ui(ui));
        egui::Panel::bottom("timeline").show(ui, |ui| self.timeline_ui(ui));
        egui::Panel::left("controls").default_size(250.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| self.controls_ui(ui));
        });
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

/// Opens the app in a window.
pub fn run_native(config: AppConfig) -> Result<(), String> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1400.0, 880.0])
            .with_title("triscope"),
        ..Default::default()
    };
    eframe::run_native(
        "triscope",
        options,
        Box::new(|cc| Ok(Box::new(TriscopeApp::new(cc, config)))),
    )
    .map_err(|e| format!("could not open a window ({e}); `triscope snapshot` renders without a display"))
}
