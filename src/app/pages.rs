//! The app's pages (tabs): each turns the current analysis into a view.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use egui::RichText;

use super::cameras_view::{camera_numbers_ui, cameras_ui, CamerasEvent, CamerasOptions, EpipolarFrom};
use super::model::Job;
use super::model::{FrameAnalysis, WindowChoice, CLIP_WINDOWS};
use super::plots::EmbeddingKind;
use super::table::Columns;
use super::view3d::{build_scene3d, view3d_ui, Eye, JointRays, Scene3d, Scene3dOptions};
use super::volume_view::volume_ui;
use super::{plots, style, table, Selection, TriscopeApp};
use crate::estimate::Method;
use crate::scene::skeleton::JOINT_NAMES;
use crate::trace::{Trace, VolumeRecord};

impl TriscopeApp {
    /// The 3D draw data, rebuilt only when the analysis or what is shown changes.
    fn scene3d(&mut self) -> Option<Arc<Scene3d>> {
        let analysis = self.analysis.clone()?;
        let scene = self.scene.clone()?;
        let options = Scene3dOptions {
            methods: self.view.methods.clone(),
            trace_method: self.view.trace_method,
            iteration: self.iteration(),
            show_hypotheses: self.view.show_hypotheses,
            show_voxels: self.view.show_voxels,
            show_skeletons: self.view.show_skeletons,
            shown_start: self.shown_start(),
            rays: self.selected_joint_rays(&scene, &analysis),
        };
        if let Some((key, o, s)) = &self.scene3d_cache {
            if *key == self.analysis_key && *o == options {
                return Some(s.clone());
            }
        }
        let built = Arc::new(build_scene3d(&analysis, &scene.cameras, &options));
        self.scene3d_cache = Some((self.analysis_key, options, built.clone()));
        Some(built)
    }

    /// The rays of the selected joint (a 3D joint or a detection) in the window's first frame,
    /// or the one ray of a clicked image point.
    fn selected_joint_rays(&self, scene: &crate::scene::Scene, analysis: &FrameAnalysis) -> Option<JointRays> {
        let joint = match self.view.selection {
            Some(Selection::Joint { joint, .. } | Selection::Detection { joint, .. }) => joint,
            Some(Selection::ImagePoint { camera, pixel }) => {
                let n = scene.cameras.get(camera)?.normalized_from_pixel(pixel)?;
                let mut normalized = vec![None; scene.cameras.len()];
                normalized[camera] = Some(n);
                return Some(JointRays {
                    joint: None,
                    normalized,
                });
            }
            _ => return None,
        };
        let frame = scene.frames.get(analysis.frames.start)?;
        Some(JointRays {
            joint: Some(joint),
            normalized: frame
                .views
                .iter()
                .map(|v| v.get(joint).and_then(|o| o.as_ref()).map(|o| o.normalized))
                .collect(),
        })
    }

    pub(super) fn view3d_panel_ui(&mut self, ui: &mut egui::Ui) {
        let Some(scene3d) = self.scene3d() else {
            self.waiting_ui(ui);
            return;
        };
        let shown_start = self.shown_start_source().map(str::to_string);
        let eye = self.view.eye.get_or_insert_with(|| Eye::fit(&scene3d.extent));
        let truth = self.analysis.as_ref().is_some_and(|a| a.truth.is_some());
        plots::method_legend_ui(
            ui,
            &self.view.methods,
            truth,
            "drag: orbit · right- or shift-drag: pan · scroll: zoom · double-click: reset · click: numbers \
             (a joint: its rays from every camera)",
        );
        if let Some(source) = shown_start {
            ui.label(RichText::new(format!("start candidate shown: {source}")).color(super::style::START));
        }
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

    pub(super) fn cameras_panel_ui(&mut self, ui: &mut egui::Ui) {
        let (Some(scene), Some(analysis)) = (self.scene.clone(), self.analysis.clone()) else {
            self.waiting_ui(ui);
            return;
        };
        // Wrapped: in the overview's narrow column the key takes a second line.
        let names: Vec<&str> = scene.cameras.iter().map(|c| c.name.as_str()).collect();
        let only = self.view.camera_alone.filter(|&c| c < names.len());
        ui.horizontal_wrapped(|ui| {
            egui::ComboBox::from_label("Camera")
                .selected_text(only.map_or("all cameras", |c| names[c]))
                .show_ui(ui, |ui| {
                    ui.selectable_value(&mut self.view.camera_alone, None, "all cameras");
                    for (c, name) in names.iter().enumerate() {
                        ui.selectable_value(&mut self.view.camera_alone, Some(c), *name);
                    }
                });
            ui.add_space(12.0);
            egui::ComboBox::from_label("Heatmap")
                .selected_text(self.view.heatmap_joint.map_or("all joints (max)", |j| JOINT_NAMES[j]))
                .show_ui(ui, |ui| {
                    ui.selectable_value(&mut self.view.heatmap_joint, None, "all joints (max)");
                    for (j, name) in JOINT_NAMES.iter().enumerate() {
                        ui.selectable_value(&mut self.view.heatmap_joint, Some(j), *name);
                    }
                });
            super::style::color_bar_ui(ui, super::style::inferno, "0", "its view's peak");
        });
        // Its own row, wrapped to the column: one that does not fit would widen the page.
        ui.label(
            RichText::new(
                "circle: detection (size: confidence) · cross: reprojection · line: residual · hover: \
                 numbers · click: its epipolar lines (or any point's) · scroll: zoom · drag: pan · double-click or 1–9: \
                 one camera, 0: all",
            )
            .weak(),
        );
        let options = CamerasOptions {
            methods: self.view.methods.clone(),
            joint: self.view.heatmap_joint,
            residuals: self.view.residuals,
            only,
            epipolar_from: self.view.selection.as_ref().and_then(EpipolarFrom::of),
        };
        let zooms = &mut self.view.camera_zooms;
        // A camera alone leaves room beside it for its numbers in the window's table.
        let area = ui.available_rect_before_wrap();
        let stats_width = if only.is_some() && area.width() > 900.0 {
            300.0
        } else {
            0.0
        };
        let view_area = egui::Rect::from_min_max(area.min, egui::pos2(area.right() - stats_width, area.bottom()));
        if let Some(camera) = only.filter(|_| stats_width > 0.0) {
            let stats_area = egui::Rect::from_min_max(egui::pos2(view_area.right() + 8.0, area.top()), area.max);
            ui.scope_builder(egui::UiBuilder::new().max_rect(stats_area), |ui| {
                camera_numbers_ui(ui, &analysis.report, camera, names[camera]);
            });
        }
        let event = ui
            .scope_builder(egui::UiBuilder::new().max_rect(view_area), |ui| {
                cameras_ui(
                    ui,
                    &scene,
                    &analysis,
                    self.analysis_key,
                    &mut self.textures,
                    zooms,
                    &options,
                )
            })
            .inner;
        ui.allocate_rect(area, egui::Sense::hover());
        match event {
            Some(CamerasEvent::Selected(s)) => self.view.selection = Some(s),
            Some(CamerasEvent::Toggled(c)) => {
                // A double-click asks for one view, not for the point its first click picked.
                if matches!(self.view.selection, Some(Selection::ImagePoint { camera, .. }) if camera == c) {
                    self.view.selection = None;
                }
                self.view.camera_alone = if only == Some(c) { None } else { Some(c) };
                zooms.clear();
            }
            None => {}
        }
    }

    pub(super) fn volume_panel_ui(&mut self, ui: &mut egui::Ui) {
        let Some(analysis) = self.analysis.clone() else {
            self.waiting_ui(ui);
            return;
        };
        match analysis.trace(self.view.trace_method) {
            Some(trace) => {
                let selected = self.selected_sample_volume(&analysis, trace);
                volume_ui(
                    ui,
                    trace,
                    selected.as_deref(),
                    analysis.truth_joints.first(),
                    &mut self.view.volume,
                );
            }
            None => {
                ui.label(format!(
                    "{} left no trace on this window.",
                    self.view.trace_method.name()
                ));
            }
        }
    }

    /// The volume of the sample selected in the 3D view, computed from the trace by the
    /// estimator's readout (`analysis::sample_volume`) and kept until the selection changes.
    fn selected_sample_volume(&mut self, analysis: &FrameAnalysis, trace: &Trace) -> Option<Arc<VolumeRecord>> {
        let Some(Selection::Sample { iteration, sample }) = self.view.selection else {
            return None;
        };
        let key = (self.analysis_key, self.view.trace_method, iteration, sample);
        if self.sample_volume_cache.as_ref().map(|(k, _)| *k) != Some(key) {
            let scene = self.scene.as_ref()?;
            // The maps the run scored with (the user's, when given); the first frame's are read.
            let volume = scene.frames.get(analysis.frames.start).and_then(|first| {
                let heatmaps = analysis.window_heatmaps();
                let compute =
                    || crate::analysis::sample_volume(first, &scene.cameras, heatmaps, trace, iteration, sample);
                // On a one-thread pool of its own (the readout is parallel over joints): on the
                // global pool this UI thread would wait behind a running analysis's work.
                match rayon::ThreadPoolBuilder::new().num_threads(1).build() {
                    Ok(pool) => pool.install(compute),
                    Err(_) => compute(),
                }
                .map(Arc::new)
            });
            self.sample_volume_cache = Some((key, volume));
        }
        self.sample_volume_cache.as_ref().and_then(|(_, v)| v.clone())
    }

    pub(super) fn plots_panel_ui(&mut self, ui: &mut egui::Ui) {
        let (Some(scene), Some(analysis)) = (self.scene.clone(), self.analysis.clone()) else {
            self.waiting_ui(ui);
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
        let kind = self.view.embedding;
        ui.horizontal(|ui| {
            let layout = match kind {
                EmbeddingKind::Pca => "on their two principal axes",
                EmbeddingKind::Tsne => "by t-SNE (neighbourhoods kept, distances not)",
            };
            ui.label(format!(
                "iteration {iteration}: weights (left) and samples {layout}, coloured by log-likelihood (right)"
            ));
            ui.selectable_value(&mut self.view.embedding, EmbeddingKind::Pca, "PCA");
            ui.selectable_value(&mut self.view.embedding, EmbeddingKind::Tsne, "t-SNE");
        });
        let kind = self.view.embedding;
        // Computed once per shown iteration and layout, not per frame; t-SNE off the UI thread.
        let key = (self.analysis_key, self.view.trace_method, iteration, kind);
        let embedding = match &self.embedding_cache {
            Some((k, e)) if *k == key => Some(e.clone()),
            // PCA is quick; headless runs (snapshots, tests) compute t-SNE here too.
            _ if kind == EmbeddingKind::Pca || self.config.blocking => {
                let e = Arc::new(plots::embedding(trace, iteration, kind));
                self.embedding_cache = Some((key, e.clone()));
                Some(e)
            }
            _ => {
                if self.embedding_pending != Some(key) {
                    let analysis = analysis.clone();
                    let method = self.view.trace_method;
                    // The t-SNE of another iteration or run is no longer wanted.
                    self.embedding_stop.store(true, Ordering::Relaxed);
                    let stop = Arc::new(AtomicBool::new(false));
                    self.embedding_stop = stop.clone();
                    self.embedding_pending = Some(key);
                    self.embedding_job = Some(Job::spawn("t-SNE of the samples", 1, self.wake(), move |_| {
                        let stopped = || stop.load(Ordering::Relaxed);
                        let embedding = match analysis.trace(method) {
                            Some(t) => plots::embedding_until(t, iteration, kind, &stopped),
                            None => Some(plots::Embedding::default()),
                        };
                        (key, embedding)
                    }));
                }
                None
            }
        };
        let selected = match self.view.selection {
            Some(Selection::Sample { iteration: i, sample }) if i == iteration => Some(sample),
            _ => None,
        };
        if let Some(sample) = plots::samples_ui(ui, trace, iteration, embedding.as_deref(), selected) {
            self.view.selection = Some(Selection::Sample { iteration, sample });
        }
    }

    pub(super) fn landscape_panel_ui(&mut self, ui: &mut egui::Ui) {
        let Some(scene) = self.scene.clone() else {
            self.waiting_ui(ui);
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
                "log-likelihood along a turn of one camera about its own axis (centre kept) or of its translation direction, through the estimate and through the ground truth; each curve's maximum is 0; a gap is a turn that puts a joint behind a camera (masked)",
            )
            .weak(),
        );
        let stale = self.landscape.as_ref().is_none_or(|l| l.request != self.view.landscape);
        if stale && self.landscape_job.is_none() && self.analysis.is_some() {
            self.start_landscape();
        }
        match &self.landscape {
            Some(l) => plots::landscape_ui(ui, l, style::method_color(l.request.through)),
            None => self.waiting_ui(ui),
        }
    }

    /// The Table page: the window's and the clip's tables with every column, and where each
    /// `pt` run's time went.
    pub(super) fn table_panel_ui(&mut self, ui: &mut egui::Ui) {
        let Some(analysis) = self.analysis.clone() else {
            self.waiting_ui(ui);
            return;
        };
        let opened = egui::ScrollArea::vertical()
            .id_salt("tables")
            .show(ui, |ui| {
                self.window_table_ui(ui, &analysis, Columns::All);
                table::stage_times_ui(ui, &analysis.runs, self.config.hide_timings);
                ui.add_space(10.0);
                let mut window = self.clip_window;
                ui.horizontal(|ui| {
                    ui.label("Clip evaluated");
                    for w in CLIP_WINDOWS {
                        let name = if w == 1 {
                            "per frame".to_string()
                        } else {
                            format!("in {w}-frame windows")
                        };
                        ui.selectable_value(&mut window, w, name);
                    }
                });
                self.set_clip_window(window);
                self.clip_table_ui(ui, Columns::All);
                let (Some(clip), Some(scene)) = (self.clip(), &self.scene) else {
                    return None;
                };
                ui.add_space(6.0);
                let failed = table::failed_frames_ui(ui, clip, &scene.frames, self.clip_window);
                // The same estimates along the clip: where the failures bunch, and how far off.
                let (metric, series) = plots::clip_error_series(clip, &scene.frames, &self.view.methods);
                if !series.is_empty() {
                    ui.add_space(10.0);
                    ui.label(metric.heading());
                }
                let picked = plots::clip_errors_ui(ui, metric, &series, self.clip_window);
                failed.or(picked)
            })
            .inner;
        // Open the window clicked (a failed one's button, or a point of the plot) as the clip
        // estimated it: the same frames, the same window.
        if let Some(index) = opened {
            self.settings.window = WindowChoice::Frames(self.clip_window);
            self.settings.first_frame = index;
            self.start_analysis();
        }
    }

    /// The analysed window's table; its width.
    fn window_table_ui(&self, ui: &mut egui::Ui, analysis: &FrameAnalysis, columns: Columns) -> f32 {
        // The copy button on the Table page, where every column is shown.
        let copyable = (columns == Columns::All).then_some(&analysis.report);
        table::table_title_ui(ui, "This window", copyable, self.config.hide_timings);
        table::table_ui(ui, "window-table", &analysis.report, self.config.hide_timings, columns)
    }

    /// The whole clip's table, its progress, or how to start it; the table's width (0 without one).
    fn clip_table_ui(&self, ui: &mut egui::Ui, columns: Columns) -> f32 {
        let copyable = self.clip().filter(|_| columns == Columns::All);
        let title = match self.clip_window {
            1 => "Whole clip, per frame".to_string(),
            w => format!("Whole clip, {w}-frame windows"),
        };
        table::table_title_ui(ui, &title, copyable, self.config.hide_timings);
        // The clip is evaluated once, with the settings of its time: say so when the window
        // shown was run with others, rather than compare the two tables silently.
        // Those of the evaluation in flight, else of the table shown.
        let clip_settings = match &self.clip_job {
            Some(_) => Some(&self.clip_settings),
            None => self.clip.as_ref().map(|c| &c.settings),
        };
        let differs = self
            .analysis
            .as_ref()
            .zip(clip_settings)
            .is_some_and(|(a, c)| (a.settings.seed, &a.settings.pt) != (c.seed, &c.pt));
        if differs {
            ui.label(
                RichText::new("evaluated with other run settings than this window's: press “Evaluate clip” for these")
                    .small()
                    .color(ui.visuals().warn_fg_color),
            );
        }
        match (self.clip(), &self.clip_job) {
            (Some(clip), _) => table::table_ui(ui, "clip-table", clip, self.config.hide_timings, columns),
            (None, Some(job)) => {
                ui.add(egui::ProgressBar::new(job.fraction()).text(format!("{}…", job.label)));
                0.0
            }
            (None, None) => {
                ui.label("Not evaluated (press “Evaluate clip”).");
                0.0
            }
        }
    }

    /// The overview's two tables, a few columns each: side by side where the last frame's
    /// tables fit so, else one above the other.
    fn overview_tables_ui(&self, ui: &mut egui::Ui) {
        let Some(analysis) = self.analysis.clone() else {
            self.waiting_ui(ui);
            return;
        };
        let measured = egui::Id::unique("overview-table-width");
        let widest = ui.data(|d| d.get_temp::<f32>(measured));
        let side_by_side = widest.is_some_and(|w| ui.available_width() >= 2.0 * w + 3.0 * ui.spacing().item_spacing.x);
        let window_ui = |ui: &mut egui::Ui| self.window_table_ui(ui, &analysis, Columns::Overview);
        let shown = egui::ScrollArea::vertical().id_salt("tables").show(ui, |ui| {
            let widths = if side_by_side {
                ui.columns(2, |columns| {
                    (
                        window_ui(&mut columns[0]),
                        self.clip_table_ui(&mut columns[1], Columns::Overview),
                    )
                })
            } else {
                let window = window_ui(ui);
                ui.add_space(6.0);
                (window, self.clip_table_ui(ui, Columns::Overview))
            };
            ui.data_mut(|d| d.insert_temp(measured, widths.0.max(widths.1)));
            ui.label(RichText::new("Every metric, with the runs' times by stage: the Table page").small());
        });
        let height = shown.content_size.y;
        ui.data_mut(|d| d.insert_temp(overview_tables_height_id(), height));
    }

    pub(super) fn overview_ui(&mut self, ui: &mut egui::Ui) {
        let rect = ui.available_rect_before_wrap();
        // The tables' strip: 38 % of the page, or what the last frame's tables took where that is
        // more (a laptop's window), up to half the page.
        let tables = ui
            .data(|d| d.get_temp::<f32>(overview_tables_height_id()))
            .unwrap_or(0.0);
        let strip = (rect.height() * 0.38).max(tables + 12.0).min(rect.height() * 0.5);
        let top = egui::Rect::from_min_max(rect.min, egui::pos2(rect.max.x, rect.bottom() - strip));
        let (left, right) = split_columns(top, 0.5);
        let bottom = egui::Rect::from_min_max(egui::pos2(rect.left(), top.bottom() + 6.0), rect.max);
        let (bottom_left, bottom_right) = split_columns(bottom, 0.36);
        ui.scope_builder(egui::UiBuilder::new().max_rect(left), |ui| self.view3d_panel_ui(ui));
        ui.scope_builder(
            egui::UiBuilder::new().max_rect(right.shrink2(egui::vec2(4.0, 0.0))),
            |ui| self.cameras_panel_ui(ui),
        );
        ui.scope_builder(egui::UiBuilder::new().max_rect(bottom_left), |ui| {
            let (scene, analysis) = (self.scene.clone(), self.analysis.clone());
            match (scene, analysis.as_deref().and_then(|a| a.trace(self.view.trace_method))) {
                (Some(scene), Some(trace)) => {
                    let names: Vec<String> = scene.cameras.iter().map(|c| c.name.clone()).collect();
                    plots::convergence_ui(ui, trace, self.iteration(), &names, true);
                }
                _ => self.waiting_ui(ui),
            }
        });
        ui.scope_builder(
            egui::UiBuilder::new().max_rect(bottom_right.shrink2(egui::vec2(6.0, 0.0))),
            |ui| self.overview_tables_ui(ui),
        );
        ui.allocate_rect(rect, egui::Sense::hover());
    }
}

/// Where the overview keeps its tables' height, for the next frame's layout.
fn overview_tables_height_id() -> egui::Id {
    egui::Id::unique("overview-tables-height")
}

fn split_columns(rect: egui::Rect, fraction: f32) -> (egui::Rect, egui::Rect) {
    let x = rect.left() + rect.width() * fraction;
    (
        egui::Rect::from_min_max(rect.min, egui::pos2(x, rect.bottom())),
        egui::Rect::from_min_max(egui::pos2(x, rect.top()), rect.max),
    )
}

impl TriscopeApp {
    /// Where a page has nothing to show yet: a spinner while something is computed, else what
    /// is missing and what to do (after a scene failed to load nothing is coming).
    fn waiting_ui(&self, ui: &mut egui::Ui) {
        if self.busy() {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label("computing…");
            });
        } else if self.scene.is_none() {
            ui.label("No scene: open a dataset (Open dataset… in the Scene panel) or the Demo.");
        } else if self.analysis.is_none() {
            ui.label("Nothing analysed yet: press Run.");
        } else {
            ui.label(format!(
                "Nothing to show: {} left no trace on this window.",
                self.view.trace_method.name()
            ));
        }
    }
}
