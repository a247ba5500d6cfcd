//! The app's fixed panels: menu, controls, selection, timeline, messages.

use std::time::Duration;

use egui::{Color32, RichText};

use super::cameras_view::detection_text;
use super::model::SceneSource;
use super::model::WindowChoice;
use super::{style, value_help, value_name, FileAction, Selection, Tab, TriscopeApp};
use crate::estimate::probtri::likelihood::LikelihoodOptions;
use crate::estimate::Method;
use crate::eval::default_methods;
use crate::geometry::camera_center;
use crate::geometry::metrics::{camera_error, worst_rotation_deg};
use crate::scene::skeleton::{SourceLayout, JOINT_NAMES};

/// While files are dragged over the window: what dropping them does.
pub(super) fn drop_target_ui(ctx: &egui::Context) {
    if ctx.input(|i| i.raw.hovered_files.is_empty()) {
        return;
    }
    let painter = ctx.layer_painter(egui::LayerId::new(
        egui::Order::Foreground,
        egui::Id::unique("drop target"),
    ));
    let rect = ctx.content_rect();
    painter.rect_filled(rect, 0.0, Color32::from_black_alpha(200));
    painter.text(
        rect.center(),
        egui::Align2::CENTER_CENTER,
        "Drop a dataset folder, a folder of heatmaps, or a trace file (.json)",
        egui::FontId::proportional(20.0),
        Color32::WHITE,
    );
}

impl TriscopeApp {
    pub(super) fn menu_ui(&mut self, ui: &mut egui::Ui) {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                let shortcut = ui.ctx().format_shortcut(&super::OPEN_DATASET);
                if ui
                    .add(egui::Button::new("Open dataset…").shortcut_text(shortcut))
                    .clicked()
                {
                    self.ask(FileAction::OpenDataset);
                }
                if ui.button("Bundled demo").clicked() {
                    self.load_scene(SceneSource::Demo);
                }
                if ui.button("Open trace…").clicked() {
                    self.ask(FileAction::OpenTrace);
                }
                if ui.button("Open heatmaps…").clicked() {
                    self.ask(FileAction::OpenHeatmaps);
                }
                if ui
                    .add_enabled(
                        self.user_heatmaps.is_some(),
                        egui::Button::new("Render heatmaps from keypoints"),
                    )
                    .clicked()
                {
                    self.drop_heatmaps();
                }
                ui.separator();
                if ui.button("Export calibration…").clicked() {
                    self.ask(FileAction::ExportCalibration);
                }
                if ui.button("Export trace…").clicked() {
                    self.ask(FileAction::ExportTrace);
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
            ui.label(RichText::new(self.scene_label()).weak());
        });
    }

    /// The scene shown, or that none is (a first scene that failed to load is not shown).
    pub(super) fn scene_label(&self) -> String {
        match (&self.scene, self.scene_job.is_some()) {
            (Some(_), _) => self.source.label(),
            (None, true) => format!("loading {}…", self.source.label()),
            (None, false) => "no scene".to_string(),
        }
    }

    /// The side panel: the scene, the run's settings, what is shown, and the selection.
    pub(super) fn controls_ui(&mut self, ui: &mut egui::Ui) {
        self.scene_ui(ui);
        ui.separator();
        self.run_ui(ui);
        ui.separator();
        self.show_ui(ui);
        ui.separator();
        self.selection_ui(ui);
    }

    /// The scene shown and where another comes from: the demo, a dataset, a synthetic scene.
    fn scene_ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Scene");
        ui.label(self.scene_label());
        ui.horizontal(|ui| {
            if ui.button("Demo").clicked() {
                self.load_scene(SceneSource::Demo);
            }
            if ui.button("Open dataset…").clicked() {
                self.ask(FileAction::OpenDataset);
            }
        });
        self.keypoints_ui(ui);
        if let Some(h) = &self.user_heatmaps {
            let name = h
                .dir
                .file_name()
                .map_or_else(|| h.dir.display().to_string(), |n| n.to_string_lossy().into());
            ui.label(RichText::new(format!("heatmaps: yours, from {name}")).color(Color32::LIGHT_BLUE))
                .on_hover_text(format!(
                    "pt scores with the heatmaps of {} (File > Render heatmaps from keypoints goes back)",
                    h.dir.display()
                ));
        }
        egui::CollapsingHeader::new("Synthetic scene").show(ui, |ui| {
            let o = &mut self.draft_source;
            value_enum_combo_ui(ui, "Preset", &mut o.preset);
            ui.add(egui::Slider::new(&mut o.noise.noise_px, 0.0..=20.0).text("noise px"));
            ui.add(egui::Slider::new(&mut o.noise.outliers, 0.0..=0.5).text("outliers"));
            ui.add(egui::Slider::new(&mut o.noise.missing, 0.0..=0.5).text("missing"));
            ui.add(egui::DragValue::new(&mut o.seed).prefix("seed "));
            if ui.button("Generate").clicked() {
                let source = SceneSource::Synthetic(*o);
                self.load_scene(source);
            }
        });
    }

    /// The window, the seed and Probabilistic Triangulation's settings, and the buttons that run.
    fn run_ui(&mut self, ui: &mut egui::Ui) {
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
        value_enum_combo_ui(ui, "Init", &mut pt.init);
        value_enum_combo_ui(ui, "Likelihood (pt)", &mut pt.likelihood.kind);
        likelihood_shape_ui(ui, &mut pt.likelihood);
        value_enum_combo_ui(ui, "Strategy", &mut pt.strategy);
        value_enum_combo_ui(ui, "Proposal", &mut pt.proposal);
        value_enum_combo_ui(ui, "Output", &mut pt.output);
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
    }

    /// Which methods and layers the views draw, and whose trace.
    fn show_ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Show");
        let methods = self.scene.as_ref().map_or_else(Vec::new, |s| default_methods(s));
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
        if self.trace().is_some_and(|t| !t.start_candidates.is_empty()) {
            egui::CollapsingHeader::new("Start candidates").show(ui, |ui| self.start_candidates_ui(ui));
        }
        egui::CollapsingHeader::new("Export scale").show(ui, |ui| self.export_scale_ui(ui));
    }

    /// What was clicked, and its numbers.
    fn selection_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.heading("Selection");
            if self.view.selection.is_some()
                && ui
                    .small_button("Clear")
                    .on_hover_text("Select nothing: no ring, lines or rays drawn (or press Esc)")
                    .clicked()
            {
                self.view.selection = None;
            }
        });
        match &self.view.selection {
            None => {
                ui.label(
                    RichText::new("Click a camera, a sample, a joint, a detection or any point of a camera's view.")
                        .weak(),
                );
            }
            Some(Selection::Detection { camera, joint }) => {
                if let (Some(scene), Some(analysis)) = (&self.scene, &self.analysis) {
                    super::cameras_view::detection_ui(ui, scene, analysis, *camera, *joint);
                }
            }
            Some(Selection::ImagePoint { camera, pixel }) => {
                if let (Some(scene), Some(analysis)) = (&self.scene, &self.analysis) {
                    super::cameras_view::image_point_ui(ui, scene, analysis, *camera, *pixel);
                }
            }
            Some(s) => {
                let text = self.selection_text(s);
                ui.label(RichText::new(text).monospace());
            }
        }
    }

    /// The starts the shown trace's initial proposal was chosen from, as it recorded them: source,
    /// log-likelihood after bundle adjustment, and with ground truth the worst camera's rotation
    /// error; the chosen one (the trace's `closed_form`, the initial proposal's centre) marked.
    /// Clicking a source draws its cameras in the 3D view.
    fn start_candidates_ui(&mut self, ui: &mut egui::Ui) {
        let Some(trace) = self.trace() else { return };
        let truth = self.analysis.as_ref().and_then(|a| a.truth.as_ref());
        let rows: Vec<(String, f64, Option<f64>)> = trace
            .start_candidates
            .iter()
            .map(|c| {
                let worst = truth.map(|t| worst_rotation_deg(&c.poses, t));
                (c.source.clone(), c.log_likelihood, worst)
            })
            .collect();
        let chosen = trace
            .closed_form
            .as_ref()
            .and_then(|centre| trace.start_candidates.iter().position(|c| c.poses == *centre));
        let method = self.view.trace_method;
        egui::Grid::new("start candidates").striped(true).show(ui, |ui| {
            ui.label(RichText::new("source").strong());
            ui.label(RichText::new("log L").strong())
                .on_hover_text("log-likelihood of the run's likelihood, after bundle adjustment");
            if truth.is_some() {
                ui.label(RichText::new("worst°").strong())
                    .on_hover_text("the worst camera's rotation error against the ground truth");
            }
            ui.end_row();
            for (i, (source, log_likelihood, worst)) in rows.iter().enumerate() {
                let text = |t: String| {
                    if chosen == Some(i) {
                        RichText::new(t).strong().color(Color32::from_rgb(120, 230, 140))
                    } else {
                        RichText::new(t)
                    }
                };
                let shown = self.view.shown_start == Some((method, i));
                if ui
                    .selectable_label(shown, text(source.clone()))
                    .on_hover_text("draw its cameras in the 3D view")
                    .clicked()
                {
                    self.view.shown_start = (!shown).then_some((method, i));
                }
                if log_likelihood.is_finite() {
                    ui.label(text(format!("{log_likelihood:.2}")));
                } else {
                    ui.label(text("masked".to_string()))
                        .on_hover_text("joints behind a camera: the likelihood masks it");
                }
                if let Some(worst) = worst {
                    ui.label(text(format!("{worst:.2}")));
                }
                ui.end_row();
            }
        });
        if chosen.is_some() {
            ui.label(RichText::new("green: the chosen start, the initial proposal's centre").weak());
        }
    }

    /// Where *File → Export calibration* takes its metric scale from.
    fn export_scale_ui(&mut self, ui: &mut egui::Ui) {
        use super::model::ExportScaleKind;
        let cameras = self.scene.as_ref().map_or(2, |s| s.cameras.len()).max(2);
        let has_truth = self.scene.as_ref().is_some_and(|s| s.camera_from_world.is_some());
        let scale = &mut self.view.export_scale;
        // Narrow sliders, so that their labels fit the side panel.
        ui.spacing_mut().slider_width = 90.0;
        ui.radio_value(
            &mut scale.kind,
            ExportScaleKind::AverageAdult,
            "average adult (1.70 ± 0.10 m)",
        );
        ui.radio_value(&mut scale.kind, ExportScaleKind::BodyHeight, "the subject's height");
        if scale.kind == ExportScaleKind::BodyHeight {
            ui.add(egui::Slider::new(&mut scale.body_height_m, 0.5..=2.5).text("height m"));
        }
        ui.radio_value(&mut scale.kind, ExportScaleKind::CameraDistance, "a camera distance");
        if scale.kind == ExportScaleKind::CameraDistance {
            ui.horizontal(|ui| {
                ui.add(
                    egui::DragValue::new(&mut scale.cameras.0)
                        .range(1..=cameras)
                        .prefix("cam "),
                );
                ui.add(
                    egui::DragValue::new(&mut scale.cameras.1)
                        .range(1..=cameras)
                        .prefix("to cam "),
                );
            });
            ui.add(
                egui::Slider::new(&mut scale.distance_m, 0.1..=30.0)
                    .logarithmic(true)
                    .text("distance m"),
            );
        }
        ui.add_enabled_ui(has_truth, |ui| {
            ui.radio_value(&mut scale.kind, ExportScaleKind::GroundTruth, "the ground truth")
                .on_disabled_hover_text("this scene has no ground-truth calibration");
        });
    }

    pub(super) fn selection_text(&self, selection: &Selection) -> String {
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
                // How well the detections agree with it, as the window's table measured it (the
                // ground truth's row is `calibrated`).
                let row = method.map_or(crate::estimate::Method::Calibrated.name(), |m| m.name());
                if let Some(c) = analysis
                    .report
                    .methods
                    .iter()
                    .find(|m| m.name == row)
                    .and_then(|m| m.per_camera.get(camera))
                {
                    text.push_str(&format!(
                        "\nfit to the detections (medians): E_2D {} px, epipolar {} px",
                        super::table::number_text(c.e_2d_px_median, 1),
                        super::table::number_text(c.epipolar_px_median, 1)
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
                let heatmaps = self
                    .trace()
                    .and_then(|t| t.likelihood)
                    .is_some_and(|l| l.kind != crate::estimate::probtri::likelihood::LikelihoodKind::Points);
                if heatmaps {
                    text.push_str("\nits volume: Volume page, \"selected sample\"");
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
            Selection::ImagePoint { camera, pixel } => super::cameras_view::image_point_text(scene, camera, pixel),
        }
    }

    pub(super) fn timeline_ui(&mut self, ui: &mut egui::Ui) {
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
            if ui
                .button(play_label)
                .on_hover_text("steps through the iterations, one each 0.6 s (key: Space)")
                .clicked()
            {
                self.toggle_play();
            }
            let trace = self.trace();
            if let Some(it) = trace.and_then(|t| t.iterations.get(current)) {
                let phase = if current == 0 {
                    "initialisation".to_string()
                } else {
                    format!("iteration {current}")
                };
                let mut status = format!(
                    "{phase} of {}: {} samples, T = {:.2}, ESS {:.1}, best log L {:.1}",
                    n.saturating_sub(1),
                    it.samples.len(),
                    it.temperature,
                    it.ess,
                    it.best_log_likelihood
                );
                // Where the initial proposal came from (the search, eight-point, the prior).
                if let Some(t) = trace.filter(|_| current == 0) {
                    if let Some(note) = &t.closed_form_note {
                        status += &format!(" · start: {note}");
                    }
                    // And how the candidates scored after refinement (did they agree?).
                    if !t.start_candidates.is_empty() {
                        let scores: Vec<String> = t
                            .start_candidates
                            .iter()
                            .map(|c| format!("{} {:.1}", c.source, c.log_likelihood))
                            .collect();
                        status += &format!(" (log L: {})", scores.join(", "));
                    }
                }
                ui.add(egui::Label::new(status).truncate());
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
                if let Some(file) = &a.trace_file {
                    let name = file
                        .file_name()
                        .map_or_else(|| file.display().to_string(), |n| n.to_string_lossy().into());
                    ui.label(RichText::new(format!("recorded in {name}")).color(Color32::LIGHT_BLUE))
                        .on_hover_text(format!("the traces of {}; Run re-runs every method", file.display()));
                }
            }
            ui.label(RichText::new("keys: Left/Right iteration, Shift+Left/Right frame, Esc select nothing").weak());
            for job in [
                self.scene_job.as_ref().map(|j| (j.label.clone(), j.fraction())),
                self.analysis_job.as_ref().map(|j| (j.label.clone(), j.fraction())),
                self.trace_job.as_ref().map(|j| (j.label.clone(), j.fraction())),
                self.heatmaps_job.as_ref().map(|j| (j.label.clone(), j.fraction())),
                self.clip_job.as_ref().map(|j| (j.label.clone(), j.fraction())),
                self.landscape_job.as_ref().map(|j| (j.label.clone(), j.fraction())),
                self.export_job.as_ref().map(|j| (j.label.clone(), j.fraction())),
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

    /// The path prompt of [`Self::ask`], over the app.
    pub(super) fn path_prompt_ui(&mut self, ctx: &egui::Context) {
        let Some(prompt) = self.path_prompt.as_mut() else {
            return;
        };
        let action = prompt.action;
        let (mut chosen, mut closed) = (None, false);
        egui::Window::new(action.title())
            .collapsible(false)
            .resizable(false)
            .anchor(egui::Align2::CENTER_CENTER, [0.0, 0.0])
            .min_width(460.0)
            .show(ctx, |ui| {
                if prompt.no_dialog {
                    ui.label(
                        RichText::new(
                            "No file dialog could open (on Linux one needs xdg-desktop-portal or zenity). \
                             Type the path:",
                        )
                        .color(Color32::LIGHT_RED),
                    );
                } else {
                    ui.label("Waiting for the system's file dialog; or type the path:");
                }
                let edit = ui.add(
                    egui::TextEdit::singleline(&mut prompt.text)
                        .hint_text(action.hint())
                        .desired_width(f32::INFINITY),
                );
                if !prompt.focused {
                    edit.request_focus();
                    prompt.focused = true;
                }
                let entered = edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                let typed = prompt.text.trim();
                ui.horizontal(|ui| {
                    let button = ui.add_enabled(!typed.is_empty(), egui::Button::new(action.verb()));
                    if !typed.is_empty() && (button.clicked() || entered) {
                        chosen = Some(super::typed_path(typed));
                    }
                    closed = ui.button("Cancel").clicked() || ui.input(|i| i.key_pressed(egui::Key::Escape));
                });
            });
        if chosen.is_some() || closed {
            // A dialog still open answers nobody now.
            self.dialogs = None;
            self.path_prompt = None;
        }
        if let Some(path) = chosen {
            self.file_chosen(action, path);
        }
    }

    pub(super) fn messages_ui(&mut self, ui: &mut egui::Ui) {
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
            let count = self.notices.len();
            egui::CollapsingHeader::new(format!("{count} note{}", crate::estimate::plural(count)))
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

    /// A dataset's keypoint layout: as the detections say (`auto`), or as chosen here, which
    /// reloads the dataset (`--keypoints`).
    fn keypoints_ui(&mut self, ui: &mut egui::Ui) {
        let SceneSource::Dataset(dir, asked) = &self.source else {
            return;
        };
        let Some(scene) = self.scene.as_ref() else {
            return;
        };
        // The layouts read, once each in camera order (one for most datasets).
        let read: Vec<SourceLayout> = match scene.mixed_keypoints() {
            Some(layouts) => layouts.iter().fold(Vec::new(), |mut read, &l| {
                if !read.contains(&l) {
                    read.push(l);
                }
                read
            }),
            None => scene.keypoints.into_iter().collect(),
        };
        if read.is_empty() {
            return;
        }
        // The panel is narrow: "BODY_25", not "OpenPose BODY_25".
        let short = |layout: SourceLayout| layout.describe().trim_start_matches("OpenPose ");
        let name = |layout: Option<SourceLayout>| layout.map_or("auto", short);
        let listed = read.iter().map(|l| l.describe()).collect::<Vec<_>>().join(" and ");
        let mut chosen = *asked;
        egui::ComboBox::from_label("Keypoints")
            .width(110.0)
            .selected_text(match chosen {
                // The panel is too narrow for two names.
                None if read.len() > 1 => "auto: mixed".to_string(),
                None => format!("auto: {}", short(read[0])),
                Some(layout) => short(layout).to_string(),
            })
            .show_ui(ui, |ui| {
                // The layouts of every keypoint count the cameras hold (a forced layout reads
                // the folders of its count).
                let offered = SourceLayout::ALL
                    .into_iter()
                    .filter(|l| read.iter().any(|r| r.keypoint_count() == l.keypoint_count()));
                for layout in std::iter::once(None).chain(offered.map(Some)) {
                    ui.selectable_value(&mut chosen, layout, name(layout));
                }
            })
            .response
            .on_hover_text(format!(
                "read as {}; auto tells OpenPose's BODY_25 from BODY_25B by where the subject's ankles lie",
                listed
            ));
        if chosen != *asked {
            let dir = dir.clone();
            self.load_scene(SceneSource::Dataset(dir, chosen));
        }
    }
}

/// A combo box over every value of a CLI option, in the CLI's order and by its names.
/// A menu of every value by its CLI name, each explained on hover as `--help` explains it.
fn value_enum_combo_ui<T: clap::ValueEnum + Clone + PartialEq>(ui: &mut egui::Ui, label: &str, value: &mut T) {
    let combo = egui::ComboBox::from_label(label)
        .selected_text(value_name(value))
        .show_ui(ui, |ui| {
            for v in T::value_variants() {
                let item = ui.selectable_value(value, v.clone(), value_name(v));
                if let Some(help) = value_help(v) {
                    item.on_hover_text(help);
                }
            }
        });
    if let Some(help) = value_help(value) {
        combo.response.on_hover_text(help);
    }
}

/// The heatmap likelihoods' shape (`triscope eval --heatmap-sigma --heatmap-size
/// --cube-fraction --cube-points --epsilon`), folded away: the defaults are what measured best.
fn likelihood_shape_ui(ui: &mut egui::Ui, likelihood: &mut LikelihoodOptions) {
    egui::CollapsingHeader::new("Likelihood shape").show(ui, |ui| {
        let l = likelihood;
        ui.add(egui::Slider::new(&mut l.heatmap.sigma_cells, 0.25..=4.0).text("heatmap σ (cells)"));
        ui.add(egui::Slider::new(&mut l.heatmap.size, 16..=256).text("heatmap size (cells)"));
        ui.add(
            egui::Slider::new(&mut l.cube_fraction, 0.005..=0.3)
                .logarithmic(true)
                .text("cube side (× height)"),
        );
        ui.add(egui::Slider::new(&mut l.cube_points, 1..=10).text("cube points"));
        ui.add(
            egui::Slider::new(&mut l.epsilon, 0.001..=0.2)
                .logarithmic(true)
                .text("ε"),
        );
        if ui.button("Default shape").clicked() {
            *l = LikelihoodOptions {
                kind: l.kind,
                ..Default::default()
            };
        }
    });
}
