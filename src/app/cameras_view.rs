//! Per-camera 2D views: the heatmaps the estimator used (over the person's box), the detected
//! keypoints with their confidence, each method's reprojection and its residual.

use std::collections::HashMap;

use egui::{Color32, Pos2, Rect, Sense, Stroke, TextureHandle};
use nalgebra::Vector2;

use super::model::FrameAnalysis;
use super::style::{inferno, method_color};
use super::table::{method_of, number_text};
use super::Selection;
use crate::estimate::Method;
use crate::geometry::camera_center;
use crate::geometry::epipolar::{epipolar_curve, epipolar_distance_of_normalized_px};
use crate::scene::heatmap::Heatmaps;
use crate::scene::skeleton::{BONES, JOINT_NAMES};
use crate::scene::{Scene, View, JOINT_COUNT};

/// Heatmap textures of the current analysis and each one's peak value, made once.
#[derive(Default)]
pub struct TextureCache {
    key: u64,
    textures: HashMap<(usize, Option<usize>), (TextureHandle, f32)>,
}

impl TextureCache {
    pub fn get(
        &mut self,
        ctx: &egui::Context,
        analysis_key: u64,
        camera: usize,
        joint: Option<usize>,
        maps: &Heatmaps,
    ) -> (TextureHandle, f32) {
        if self.key != analysis_key {
            self.textures.clear();
            self.key = analysis_key;
        }
        self.textures
            .entry((camera, joint))
            .or_insert_with(|| {
                let (image, peak) = heatmap_image(maps, joint);
                let texture = ctx.load_texture(
                    format!("heatmap-{camera}-{joint:?}"),
                    image,
                    egui::TextureOptions::LINEAR,
                );
                (texture, peak)
            })
            .clone()
    }
}

/// One joint's map, or the maximum over joints, in the inferno colour map from 0 to its own
/// peak, and that peak.
pub fn heatmap_image(maps: &Heatmaps, joint: Option<usize>) -> (egui::ColorImage, f32) {
    let (w, h) = (maps.width, maps.height);
    let value = |row: usize, col: usize| match joint {
        Some(j) => maps.values[(j * h + row) * w + col],
        None => (0..maps.joints)
            .map(|j| maps.values[(j * h + row) * w + col])
            .fold(0f32, f32::max),
    };
    let max = (0..h)
        .flat_map(|r| (0..w).map(move |c| (r, c)))
        .map(|(r, c)| value(r, c))
        .fold(0f32, f32::max);
    let pixels = (0..h)
        .flat_map(|r| (0..w).map(move |c| (r, c)))
        .map(|(r, c)| inferno(if max > 0.0 { (value(r, c) / max) as f64 } else { 0.0 }))
        .collect();
    (egui::ColorImage::new([w, h], pixels), max)
}

/// A view's title: the camera, the joints it gives the estimator, and the peak its heatmap is
/// scaled to (each view to its own: a user's maps need not share a scale), `None` without
/// heatmaps.
pub fn view_title(scene: &Scene, camera: usize, view: &View, heatmap_peak: Option<f32>) -> String {
    let missing: Vec<&str> = (0..JOINT_COUNT)
        .filter(|&j| view[j].is_none())
        .map(|j| JOINT_NAMES[j])
        .collect();
    let name = &scene.cameras[camera].name;
    let mut title = if missing.is_empty() {
        format!("{name} · all {JOINT_COUNT} joints used")
    } else {
        format!(
            "{name} · {} joints used, not detected: {}",
            JOINT_COUNT - missing.len(),
            missing.join(", ")
        )
    };
    match heatmap_peak {
        Some(peak) if peak > 0.0 => title.push_str(&format!(" · peak {}", peak_text(peak))),
        Some(_) => title.push_str(" · heatmap empty"),
        None => {}
    }
    title
}

/// `title`, with the zoom where the view is zoomed.
fn zoomed_title(title: String, zoom: &ViewZoom) -> String {
    if zoom.scale > 1.0 {
        format!("{title} · zoom ×{:.1}", zoom.scale)
    } else {
        title
    }
}

/// Three significant digits, whatever the scale of a user's maps.
fn peak_text(peak: f32) -> String {
    let decimals = (2 - peak.abs().log10().floor() as i32).clamp(0, 6) as usize;
    format!("{peak:.decimals$}")
}

/// What the camera views show.
#[derive(Clone, Debug, PartialEq)]
pub struct CamerasOptions {
    pub methods: Vec<Method>,
    /// Heatmap of one joint, or the maximum over joints.
    pub joint: Option<usize>,
    pub residuals: bool,
    /// One camera across the whole area, or every camera in a grid.
    pub only: Option<usize>,
    /// The selected detection or clicked point: ringed, with its epipolar line under each
    /// shown method's cameras drawn in the other views.
    pub epipolar_from: Option<EpipolarFrom>,
}

/// Where the drawn epipolar lines start: a detection of the window's first frame (the same
/// joint's detections in the other views are ringed too), or any pixel clicked.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EpipolarFrom {
    Detection { camera: usize, joint: usize },
    Point { camera: usize, pixel: Vector2<f64> },
}

impl EpipolarFrom {
    /// The lines' source of a selection, if it has one.
    pub fn of(selection: &Selection) -> Option<Self> {
        match *selection {
            Selection::Detection { camera, joint } => Some(Self::Detection { camera, joint }),
            Selection::ImagePoint { camera, pixel } => Some(Self::Point { camera, pixel }),
            _ => None,
        }
    }

    pub fn camera(&self) -> usize {
        match *self {
            Self::Detection { camera, .. } | Self::Point { camera, .. } => camera,
        }
    }

    pub fn joint(&self) -> Option<usize> {
        match *self {
            Self::Detection { joint, .. } => Some(joint),
            Self::Point { .. } => None,
        }
    }

    /// Its pixel in its camera; `None` for a joint the frame does not have there.
    pub fn pixel(&self, scene: &Scene, analysis: &FrameAnalysis) -> Option<Vector2<f64>> {
        match *self {
            Self::Detection { camera, joint } => scene
                .frames
                .get(analysis.frames.start)?
                .views
                .get(camera)?
                .get(joint)?
                .as_ref()
                .map(|o| o.pixel),
            Self::Point { pixel, .. } => Some(pixel),
        }
    }
}

/// A view's zoom: screen = centre + (unzoomed − centre) · scale + pan, with the centre the
/// middle of the view's square.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewZoom {
    pub scale: f32,
    pub pan: egui::Vec2,
}

impl Default for ViewZoom {
    fn default() -> Self {
        Self {
            scale: 1.0,
            pan: egui::Vec2::ZERO,
        }
    }
}

impl ViewZoom {
    /// The largest zoom: a detection's pixel then spans dozens of screen points.
    pub const MAX_SCALE: f32 = 64.0;

    pub fn apply(&self, centre: Pos2, unzoomed: Pos2) -> Pos2 {
        centre + (unzoomed - centre) * self.scale + self.pan
    }

    /// The inverse of [`Self::apply`]: where a screen point lies in the unzoomed view.
    pub fn unapply(&self, centre: Pos2, screen: Pos2) -> Pos2 {
        centre + (screen - centre - self.pan) / self.scale
    }

    /// Zooms by `factor` about the screen point `at`, which stays where it is; back at scale 1
    /// the view is as unzoomed (no pan left over).
    pub fn zoom_about(&mut self, centre: Pos2, at: Pos2, factor: f32) {
        let scale = (self.scale * factor).clamp(1.0, Self::MAX_SCALE);
        let ratio = scale / self.scale;
        self.pan = (at - centre) - (at - centre - self.pan) * ratio;
        self.scale = scale;
        if scale == 1.0 {
            self.pan = egui::Vec2::ZERO;
        }
    }
}

/// What a click in the camera views asked for.
#[derive(Clone, Debug, PartialEq)]
pub enum CamerasEvent {
    /// A detection, clicked.
    Selected(Selection),
    /// A view, double-clicked: it alone, or back to every camera when it was alone.
    Toggled(usize),
}

/// Draws one view per camera in a grid (or the one camera of `options.only`, where the scene
/// has it); returns what a click asked for.
pub fn cameras_ui(
    ui: &mut egui::Ui,
    scene: &Scene,
    analysis: &FrameAnalysis,
    analysis_key: u64,
    textures: &mut TextureCache,
    zooms: &mut HashMap<usize, ViewZoom>,
    options: &CamerasOptions,
) -> Option<CamerasEvent> {
    let k = scene.cameras.len();
    let shown: Vec<usize> = match options.only {
        Some(c) if c < k => vec![c],
        _ => (0..k).collect(),
    };
    let n = shown.len();
    let columns = (n as f64).sqrt().ceil().max(1.0) as usize;
    let rows = n.div_ceil(columns);
    let area = ui.available_rect_before_wrap();
    let cell = egui::vec2(area.width() / columns as f32, area.height() / rows.max(1) as f32);
    let mut event = None;
    for (place, &camera) in shown.iter().enumerate() {
        let (row, col) = (place / columns, place % columns);
        let min = area.min + egui::vec2(col as f32 * cell.x, row as f32 * cell.y);
        let rect = Rect::from_min_size(min, cell).shrink(3.0);
        let response = ui.interact(
            rect,
            ui.scope_id().with(("camera-view", camera)),
            Sense::click_and_drag(),
        );
        if let Some(selection) = camera_ui(
            ui,
            rect,
            &response,
            scene,
            analysis,
            analysis_key,
            textures,
            zooms.entry(camera).or_default(),
            options,
            camera,
        ) {
            event = Some(CamerasEvent::Selected(selection));
        }
        if response.double_clicked() {
            event = Some(CamerasEvent::Toggled(camera));
        }
    }
    ui.allocate_rect(area, Sense::hover());
    event
}

/// Where a camera's pixels are drawn: the heatmap grid's box (or the whole image), fitted in a
/// square and zoomed.
#[derive(Clone, Copy)]
struct PixelMapping {
    /// The framed box's top-left pixel and its larger side, in pixels.
    offset: Vector2<f64>,
    extent: f64,
    /// The square the box is fitted in, on screen.
    square: Rect,
    zoom: ViewZoom,
}

impl PixelMapping {
    fn screen_from_pixel(&self, pixel: &Vector2<f64>) -> Pos2 {
        let u = ((pixel - self.offset) / self.extent).map(|v| v as f32);
        self.zoom.apply(
            self.square.center(),
            self.square.min + egui::vec2(u.x, u.y) * self.square.width(),
        )
    }

    fn pixel_from_screen(&self, at: Pos2) -> Vector2<f64> {
        let u = (self.zoom.unapply(self.square.center(), at) - self.square.min) / self.square.width();
        self.offset + Vector2::new(u.x as f64, u.y as f64) * self.extent
    }
}

/// One camera's view in `rect`: its heatmaps, title, detections, each shown method's
/// reprojections and the selection's lines; returns what a click on it picked.
#[allow(clippy::too_many_arguments)]
fn camera_ui(
    ui: &mut egui::Ui,
    rect: Rect,
    response: &egui::Response,
    scene: &Scene,
    analysis: &FrameAnalysis,
    analysis_key: u64,
    textures: &mut TextureCache,
    zoom: &mut ViewZoom,
    options: &CamerasOptions,
    camera: usize,
) -> Option<Selection> {
    ui.painter_at(rect)
        .rect_filled(rect, 0.0, Color32::from_rgb(12, 12, 16));
    let frame = scene.frames.get(analysis.frames.start)?;
    let view = &frame.views[camera];
    let title_height = 16.0;
    let image_rect = Rect::from_min_max(rect.min + egui::vec2(0.0, title_height), rect.max);
    // The heatmap box is square; fit it in the cell.
    let side = image_rect.width().min(image_rect.height());
    let square = Rect::from_center_size(image_rect.center(), egui::vec2(side, side));
    let maps = analysis.heatmaps.get(camera).and_then(Option::as_ref);
    // The grid's outer corners in pixels (cell centres sit at integer cells, so the grid spans
    // −½ … n − ½); the view frames their bounding box, or the whole image without heatmaps.
    let corners: Option<[Vector2<f64>; 4]> = maps.map(|m| {
        let (w, h) = (m.width as f64 - 0.5, m.height as f64 - 0.5);
        let at = |c: f64, r: f64| m.image_from_heatmap.pixel_from_cell(Vector2::new(c, r));
        [at(-0.5, -0.5), at(w, -0.5), at(w, h), at(-0.5, h)]
    });
    let (offset, extent) = match &corners {
        Some(cs) => {
            let lo = cs.iter().fold(Vector2::repeat(f64::INFINITY), |a, p| a.inf(p));
            let hi = cs.iter().fold(Vector2::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
            (lo, (hi - lo).max().max(1e-9))
        }
        None => {
            let [w, h] = scene.cameras[camera].image_size;
            (Vector2::zeros(), w.max(h))
        }
    };
    // Scroll zooms about the pointer, a drag pans a zoomed view.
    if let Some(at) = response.hover_pos() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            zoom.zoom_about(square.center(), at, (scroll / 200.0).exp());
        }
    }
    if response.dragged() && zoom.scale > 1.0 {
        zoom.pan += response.drag_delta();
    }
    let mapping = PixelMapping {
        offset,
        extent,
        square,
        zoom: *zoom,
    };
    let to_screen = |p: &Vector2<f64>| mapping.screen_from_pixel(p);
    // Below the title, so a zoomed image does not cover it.
    let painter = ui.painter_at(image_rect);
    let mut peak = None;
    if let (Some(maps), Some(cs)) = (maps, corners) {
        let (texture, shown_peak) = textures.get(ui.ctx(), analysis_key, camera, options.joint, maps);
        peak = Some(shown_peak);
        // A textured quad: the mapping may shear or rotate the grid.
        let mut mesh = egui::Mesh::with_texture(texture.id());
        for (p, uv) in cs.iter().zip([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]) {
            mesh.vertices.push(egui::epaint::Vertex {
                pos: to_screen(p),
                uv: Pos2::new(uv.0, uv.1),
                color: Color32::WHITE,
            });
        }
        mesh.add_triangle(0, 1, 2);
        mesh.add_triangle(0, 2, 3);
        painter.add(egui::Shape::mesh(mesh));
    }
    view_title_ui(
        ui,
        rect,
        title_height,
        &zoomed_title(view_title(scene, camera, view, peak), zoom),
        zoom,
    );
    paint_detections(&painter, view, &to_screen);
    paint_reprojections(&painter, rect, scene, analysis, options, camera, &to_screen);
    if let Some(from) = options.epipolar_from {
        paint_selection(&painter, rect, scene, analysis, options, from, camera, &to_screen);
    }
    // The detection nearest the pointer, within 10 points.
    let nearest = |at: Pos2| {
        (0..JOINT_COUNT)
            .filter_map(|j| view[j].as_ref().map(|o| (j, to_screen(&o.pixel).distance(at))))
            .filter(|(_, d)| *d < 10.0)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(joint, _)| joint)
    };
    // Else the epipoles under the pointer (they may coincide), within 8 points.
    let epipoles_at = |at: Pos2| -> Option<String> {
        let from = options.epipolar_from.filter(|f| f.camera() != camera)?.camera();
        let names: Vec<&str> = epipoles(scene, analysis, &options.methods, from, camera)
            .into_iter()
            .filter(|(_, e)| e.is_some_and(|e| to_screen(&e).distance(at) < 8.0))
            .map(|(method, _)| method.name())
            .collect();
        let (last, rest) = names.split_last()?;
        let methods = if rest.is_empty() {
            last.to_string()
        } else {
            format!("{} and {last}", rest.join(", "))
        };
        Some(format!(
            "{} seen from {}, where {methods} put{} it (the epipole: its epipolar lines meet here)",
            scene.cameras[from].name,
            scene.cameras[camera].name,
            if rest.is_empty() { "s" } else { "" }
        ))
    };
    if let Some(at) = response.hover_pos() {
        if let Some(joint) = nearest(at) {
            response
                .clone()
                .on_hover_text_at_pointer(detection_text(scene, analysis, camera, joint));
        } else if let Some(text) = epipoles_at(at) {
            response.clone().on_hover_text_at_pointer(text);
        }
    }
    let click = response.clicked().then(|| response.interact_pointer_pos()).flatten()?;
    if let Some(joint) = nearest(click) {
        return Some(Selection::Detection { camera, joint });
    }
    // Elsewhere on the image: that pixel, if the sensor has it and the lens model can
    // undistort it.
    if !image_rect.contains(click) {
        return None;
    }
    let pixel = mapping.pixel_from_screen(click);
    let lens = &scene.cameras[camera];
    (lens.contains_pixel(pixel) && lens.normalized_from_pixel(pixel).is_some())
        .then_some(Selection::ImagePoint { camera, pixel })
}

/// The view's title at the top of `rect` (which joints the view gives the estimator, the
/// heatmap's scale; a label, so it can be read back), and on a zoomed view a button at its
/// right end that shows all of it again.
fn view_title_ui(ui: &mut egui::Ui, rect: Rect, height: f32, title: &str, zoom: &mut ViewZoom) {
    let reset_width = if zoom.scale > 1.0 { 36.0 } else { 0.0 };
    let title_rect = Rect::from_min_size(
        rect.min + egui::vec2(4.0, 0.0),
        egui::vec2(rect.width() - 8.0 - reset_width, height),
    );
    if reset_width > 0.0 {
        let button_rect = Rect::from_min_size(
            egui::pos2(title_rect.max.x + 2.0, rect.min.y),
            egui::vec2(reset_width - 2.0, height),
        );
        let reset = ui
            .put(
                button_rect,
                egui::Button::new(egui::RichText::new("1:1").size(11.0))
                    .small()
                    .wrap_mode(egui::TextWrapMode::Extend),
            )
            .on_hover_text("Unzoomed: the whole view");
        if reset.clicked() {
            *zoom = ViewZoom::default();
        }
    }
    ui.scope_builder(egui::UiBuilder::new().max_rect(title_rect), |ui| {
        ui.add(
            egui::Label::new(egui::RichText::new(title).size(13.0).color(Color32::WHITE))
                // Clicks go through to the view (a double-click shows it alone).
                .selectable(false)
                .truncate(),
        );
    });
}

/// Detections: bones, then joints sized and lit by confidence.
fn paint_detections(painter: &egui::Painter, view: &View, to_screen: &impl Fn(&Vector2<f64>) -> Pos2) {
    for &(a, b) in BONES.iter() {
        if let (Some(oa), Some(ob)) = (&view[a], &view[b]) {
            painter.line_segment(
                [to_screen(&oa.pixel), to_screen(&ob.pixel)],
                Stroke::new(1.0, Color32::from_white_alpha(90)),
            );
        }
    }
    for o in view.iter().flatten() {
        let c = o.confidence.clamp(0.0, 1.0) as f32;
        painter.circle_stroke(
            to_screen(&o.pixel),
            2.0 + 3.0 * c,
            Stroke::new(1.5, Color32::from_white_alpha((80.0 + 175.0 * c) as u8)),
        );
    }
}

/// Each shown method's reprojections (crosses) in `camera`, and their residuals to the
/// detections where asked.
fn paint_reprojections(
    painter: &egui::Painter,
    rect: Rect,
    scene: &Scene,
    analysis: &FrameAnalysis,
    options: &CamerasOptions,
    camera: usize,
    to_screen: &impl Fn(&Vector2<f64>) -> Pos2,
) {
    let Some(view) = scene.frames.get(analysis.frames.start).map(|f| &f.views[camera]) else {
        return;
    };
    for run in &analysis.runs {
        if !options.methods.contains(&run.method) {
            continue;
        }
        let Ok(estimate) = &run.estimate else { continue };
        let Some(joints) = estimate.joints.first() else {
            continue;
        };
        let color = method_color(run.method);
        for (j, p) in joints.iter().enumerate() {
            let Some(p) = p else { continue };
            let Some(pixel) = scene.cameras[camera].project_to_drawn_pixel(&estimate.camera_from_cam0[camera], p)
            else {
                continue;
            };
            let s = to_screen(&pixel);
            if !rect.contains(s) {
                continue;
            }
            painter.line_segment(
                [s - egui::vec2(3.0, 3.0), s + egui::vec2(3.0, 3.0)],
                Stroke::new(1.5, color),
            );
            painter.line_segment(
                [s - egui::vec2(3.0, -3.0), s + egui::vec2(3.0, -3.0)],
                Stroke::new(1.5, color),
            );
            if options.residuals {
                if let Some(o) = &view[j] {
                    painter.line_segment([to_screen(&o.pixel), s], Stroke::new(1.0, color.gamma_multiply(0.7)));
                }
            }
        }
    }
}

/// The selected detection or point, ringed where it is; in the other views, each method's line
/// it must lie on and where that method sees its camera, and the same joint's detection ringed.
#[allow(clippy::too_many_arguments)]
fn paint_selection(
    painter: &egui::Painter,
    rect: Rect,
    scene: &Scene,
    analysis: &FrameAnalysis,
    options: &CamerasOptions,
    from: EpipolarFrom,
    camera: usize,
    to_screen: &impl Fn(&Vector2<f64>) -> Pos2,
) {
    let ring = Stroke::new(2.0, SELECTED_COLOR);
    if from.camera() == camera {
        if let Some(pixel) = from.pixel(scene, analysis) {
            let at = to_screen(&pixel);
            painter.circle_stroke(at, 9.0, ring);
            if from.joint().is_none() {
                // A point, not a detection: its centre marked as well.
                painter.line_segment([at - egui::vec2(4.0, 0.0), at + egui::vec2(4.0, 0.0)], ring);
                painter.line_segment([at - egui::vec2(0.0, 4.0), at + egui::vec2(0.0, 4.0)], ring);
            }
        }
        return;
    }
    for (method, curve) in epipolar_curves(scene, analysis, &options.methods, from, camera) {
        let points: Vec<Pos2> = curve.iter().map(to_screen).collect();
        painter.add(egui::Shape::line(points, Stroke::new(1.5, method_color(method))));
    }
    // Where each method's lines meet: the source camera seen from this one. Diamonds of methods
    // that agree nest around each other, so that each stays visible.
    let mut drawn: Vec<Pos2> = Vec::new();
    for (method, epipole) in epipoles(scene, analysis, &options.methods, from.camera(), camera) {
        let Some(at) = epipole.map(|e| to_screen(&e)).filter(|at| rect.contains(*at)) else {
            continue;
        };
        let size = 6.0 + 3.0 * drawn.iter().filter(|p| p.distance(at) < 3.0).count() as f32;
        drawn.push(at);
        let diamond = [
            egui::vec2(0.0, -size),
            egui::vec2(size, 0.0),
            egui::vec2(0.0, size),
            egui::vec2(-size, 0.0),
        ];
        let points: Vec<Pos2> = diamond.iter().map(|d| at + *d).collect();
        painter.add(egui::Shape::closed_line(points, Stroke::new(2.0, method_color(method))));
    }
    let detected = scene.frames.get(analysis.frames.start).and_then(|f| {
        let joint = from.joint()?;
        f.views[camera][joint].as_ref()
    });
    if let Some(o) = detected {
        painter.circle_stroke(to_screen(&o.pixel), 9.0, ring);
    }
}

/// The ring around a selected detection and its joint in the other views.
const SELECTED_COLOR: Color32 = Color32::from_rgb(255, 220, 60);

/// Samples of a drawn epipolar curve: enough for a lens's bend across a view.
const CURVE_POINTS: usize = 48;

/// The epipolar curve in camera `to` of a detection or point under each of `methods'` cameras
/// that has an answer, in `to`'s pixels (`geometry::epipolar`); none where the frame has no
/// such detection.
pub fn epipolar_curves(
    scene: &Scene,
    analysis: &FrameAnalysis,
    methods: &[Method],
    source: EpipolarFrom,
    to: usize,
) -> Vec<(Method, Vec<Vector2<f64>>)> {
    let from = source.camera();
    let Some(pixel) = source.pixel(scene, analysis) else {
        return Vec::new();
    };
    let (Some(a), Some(b)) = (scene.cameras.get(from), scene.cameras.get(to)) else {
        return Vec::new();
    };
    answered(analysis, methods)
        .filter_map(|(method, poses)| {
            let curve = epipolar_curve(a, poses.get(from)?, pixel, b, poses.get(to)?, CURVE_POINTS);
            (!curve.is_empty()).then_some((method, curve))
        })
        .collect()
}

/// Each of `methods` that has an answer on the analysis, with its cameras (`camera_from_cam0`).
fn answered<'a>(
    analysis: &'a FrameAnalysis,
    methods: &'a [Method],
) -> impl Iterator<Item = (Method, &'a [nalgebra::Isometry3<f64>])> + 'a {
    analysis
        .runs
        .iter()
        .filter(|run| methods.contains(&run.method))
        .filter_map(|run| Some((run.method, run.estimate.as_ref().ok()?.camera_from_cam0.as_slice())))
}

/// Where camera `from`'s centre is seen in camera `to` (its epipole: every epipolar curve of a
/// point of `from` starts there) under each of `methods'` cameras that has an answer, in
/// `to`'s pixels; `None` where the centre is behind `to` or past its lens's fold.
pub fn epipoles(
    scene: &Scene,
    analysis: &FrameAnalysis,
    methods: &[Method],
    from: usize,
    to: usize,
) -> Vec<(Method, Option<Vector2<f64>>)> {
    let Some(b) = scene.cameras.get(to) else {
        return Vec::new();
    };
    answered(analysis, methods)
        .filter_map(|(method, poses)| {
            let centre = nalgebra::Point3::from(camera_center(poses.get(from)?));
            Some((method, b.project_to_drawn_pixel(poses.get(to)?, &centre)))
        })
        .collect()
}

/// One camera's row of every method in the window's table: its rotation error (with ground
/// truth) and reprojection error, as the evaluation measured them.
pub fn camera_numbers_ui(ui: &mut egui::Ui, report: &crate::eval::EvalReport, camera: usize, name: &str) {
    ui.label(egui::RichText::new(format!("{name} in this window")).strong());
    egui::Grid::new("camera-numbers")
        .striped(true)
        .spacing([10.0, 4.0])
        .show(ui, |ui| {
            // Without ground-truth cameras there is no rotation error to give.
            let truth = report.ground_truth_cameras;
            let titles = [
                ("method", true),
                ("rot. err °", truth),
                ("E_2D px", true),
                ("median", true),
                ("epipolar", true),
            ];
            for (title, _) in titles.iter().filter(|(_, shown)| *shown) {
                ui.label(egui::RichText::new(*title).strong());
            }
            ui.end_row();
            for m in &report.methods {
                let Some(c) = m.per_camera.get(camera) else { continue };
                let color = method_of(&m.name).map_or(Color32::WHITE, method_color);
                ui.label(egui::RichText::new(&m.name).color(color));
                if truth {
                    ui.label(number_text(c.rot_err_deg, 2));
                }
                ui.label(number_text(c.e_2d_px, 1));
                ui.label(number_text(c.e_2d_px_median, 1));
                ui.label(number_text(c.epipolar_px_median, 1));
                ui.end_row();
            }
        });
    ui.label(
        egui::RichText::new(
            "E_2D: the estimated joints reprojected through the estimated camera against its detections; epipolar: the median distance (px) from its detections to the other views' epipolar lines",
        )
        .small()
        .weak(),
    );
}

/// One detection's numbers: what it is and, per method with an answer, its residual in this
/// view and, in every other view, the distance from that view's detection of the joint to this
/// one's epipolar line (`None` where that view lacks the joint or sees none of the ray).
#[derive(Clone, Debug, PartialEq)]
pub struct DetectionNumbers {
    /// "r_ankle in cam_01" and, where it is detected, its pixel and confidence.
    pub header: String,
    /// The other cameras' names, in the order of each row's distances.
    pub others: Vec<String>,
    pub rows: Vec<DetectionRow>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct DetectionRow {
    pub method: Method,
    pub residual_px: Option<f64>,
    pub epipolar_px: Vec<Option<f64>>,
}

pub fn detection_numbers(scene: &Scene, analysis: &FrameAnalysis, camera: usize, joint: usize) -> DetectionNumbers {
    let mut header = format!("{} in {}", JOINT_NAMES[joint], scene.cameras[camera].name);
    let frame = scene.frames.get(analysis.frames.start);
    let Some((frame, o)) = frame.and_then(|f| Some((f, f.views[camera][joint].as_ref()?))) else {
        header.push_str(": not detected (not used)");
        return DetectionNumbers {
            header,
            others: Vec::new(),
            rows: Vec::new(),
        };
    };
    header.push_str(&format!(
        "\npixel ({:.1}, {:.1}), confidence {:.2}",
        o.pixel.x, o.pixel.y, o.confidence
    ));
    let others: Vec<usize> = (0..scene.cameras.len()).filter(|&b| b != camera).collect();
    let rows = analysis
        .runs
        .iter()
        .filter_map(|run| {
            let e = run.estimate.as_ref().ok()?;
            let poses = &e.camera_from_cam0;
            let residual_px = e
                .joints
                .first()
                .and_then(|s| s[joint])
                .and_then(|p| scene.cameras[camera].project_to_drawn_pixel(&poses[camera], &p))
                .map(|px| (px - o.pixel).norm());
            let epipolar_px = others
                .iter()
                .map(|&b| {
                    let ob = frame.views[b][joint].as_ref()?;
                    epipolar_distance_of_normalized_px(
                        &poses[camera],
                        o.normalized,
                        &scene.cameras[b],
                        &poses[b],
                        ob.normalized,
                    )
                })
                .collect();
            Some(DetectionRow {
                method: run.method,
                residual_px,
                epipolar_px,
            })
        })
        .collect();
    DetectionNumbers {
        header,
        others: others.iter().map(|&b| scene.cameras[b].name.clone()).collect(),
        rows,
    }
}

fn px_text(value: Option<f64>) -> String {
    value.map_or("–".to_string(), |v| format!("{v:.1}"))
}

/// What the epipolar columns mean, once.
const EPIPOLAR_NOTE: &str = "px: the joint's residual here; under each other camera, its detection \
                             there from this one's epipolar line (the method's cameras)";

/// [`detection_numbers`] as text (the hover tooltip).
pub fn detection_text(scene: &Scene, analysis: &FrameAnalysis, camera: usize, joint: usize) -> String {
    let numbers = detection_numbers(scene, analysis, camera, joint);
    let mut text = numbers.header;
    if numbers.rows.is_empty() {
        return text;
    }
    text.push_str(&format!("\nepipolar: {}", numbers.others.join(" / ")));
    for row in &numbers.rows {
        text.push_str(&format!("\n{}:", row.method.name()));
        if let Some(r) = row.residual_px {
            text.push_str(&format!(" residual {r:.1} px ·"));
        }
        let epipolar: Vec<String> = row.epipolar_px.iter().map(|d| px_text(*d)).collect();
        text.push_str(&format!(" epipolar {} px", epipolar.join(" / ")));
    }
    text
}

/// What the side panel says of a clicked image point.
pub fn image_point_text(scene: &Scene, camera: usize, pixel: Vector2<f64>) -> String {
    let name = scene.cameras.get(camera).map_or("?", |c| c.name.as_str());
    format!(
        "a point of {name} at pixel ({:.1}, {:.1}), no detection: its epipolar lines in the other views \
         and its ray in 3D, under each shown method's cameras",
        pixel.x, pixel.y
    )
}

/// An epipole's pixel, or why there is none.
fn epipole_text(epipole: Option<Vector2<f64>>) -> String {
    epipole.map_or("behind".to_string(), |e| format!("{:.0}, {:.0}", e.x, e.y))
}

/// [`image_point_text`], then a table of where each method puts the point's camera in every other
/// view ([`epipoles`]), the side panel's selection.
pub fn image_point_ui(ui: &mut egui::Ui, scene: &Scene, analysis: &FrameAnalysis, camera: usize, pixel: Vector2<f64>) {
    ui.label(image_point_text(scene, camera, pixel));
    let others: Vec<usize> = (0..scene.cameras.len()).filter(|&b| b != camera).collect();
    let methods: Vec<Method> = analysis.runs.iter().map(|r| r.method).collect();
    let columns: Vec<Vec<(Method, Option<Vector2<f64>>)>> = others
        .iter()
        .map(|&b| epipoles(scene, analysis, &methods, camera, b))
        .collect();
    if columns.iter().all(|c| c.is_empty()) {
        return;
    }
    egui::Grid::new("epipole-numbers")
        .striped(true)
        .spacing([6.0, 2.0])
        .show(ui, |ui| {
            let small = |text: &str| egui::RichText::new(text).small();
            ui.label(small("method").strong());
            for &b in &others {
                ui.label(small(&scene.cameras[b].name).strong());
            }
            ui.end_row();
            for method in methods {
                ui.label(small(method.name()).color(method_color(method)));
                for (column, &b) in columns.iter().zip(&others) {
                    let cell = column.iter().find(|(m, _)| *m == method).map(|(_, e)| *e);
                    let text = small(&cell.map_or("–".to_string(), epipole_text));
                    // Outside the view's image: its lines meet off the picture.
                    let outside = cell.flatten().is_some_and(|e| !scene.cameras[b].contains_pixel(e));
                    ui.label(if outside { text.weak() } else { text });
                }
                ui.end_row();
            }
        });
    let name = scene.cameras.get(camera).map_or("?", |c| c.name.as_str());
    ui.label(
        egui::RichText::new(format!(
            "px: where {name}'s centre is seen in each other view (its epipole, a diamond there), under \
             the method's cameras: every epipolar line of {name} runs through it. Grey: outside that \
             view's image; behind: {name} is behind that camera"
        ))
        .small()
        .weak(),
    );
}

/// [`detection_numbers`] as a table (the side panel's selection).
pub fn detection_ui(ui: &mut egui::Ui, scene: &Scene, analysis: &FrameAnalysis, camera: usize, joint: usize) {
    let numbers = detection_numbers(scene, analysis, camera, joint);
    ui.label(egui::RichText::new(&numbers.header).monospace());
    if numbers.rows.is_empty() {
        return;
    }
    egui::Grid::new("detection-numbers")
        .striped(true)
        .spacing([6.0, 2.0])
        .show(ui, |ui| {
            let small = |text: &str| egui::RichText::new(text).small();
            ui.label(small("method").strong());
            ui.label(small("resid.").strong());
            for name in &numbers.others {
                ui.label(small(name).strong());
            }
            ui.end_row();
            for row in &numbers.rows {
                ui.label(small(row.method.name()).color(method_color(row.method)));
                ui.label(small(&px_text(row.residual_px)));
                for d in &row.epipolar_px {
                    ui.label(small(&px_text(*d)));
                }
                ui.end_row();
            }
        });
    ui.label(egui::RichText::new(EPIPOLAR_NOTE).small().weak());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_title_names_the_missing_joints_and_the_heatmaps_scale() {
        let options = crate::scene::synthetic::SyntheticOptions {
            frames: 1,
            ..Default::default()
        };
        let scene = crate::scene::synthetic::generate(&options).expect("the default synthetic options are valid");
        let mut view = scene.frames[0].views[1];
        view[3] = None;
        let title = view_title(&scene, 1, &view, Some(2.5e-3));
        let name = &scene.cameras[1].name;
        assert_eq!(
            title,
            format!(
                "{name} · 16 joints used, not detected: {} · peak 0.00250",
                JOINT_NAMES[3]
            )
        );
        assert!(view_title(&scene, 1, &view, Some(0.0)).ends_with(" · heatmap empty"));
        assert!(view_title(&scene, 1, &view, None).ends_with(JOINT_NAMES[3]));
        assert_eq!(peak_text(1234.5), "1234");
        assert_eq!(peak_text(0.9994), "0.999");
    }

    #[test]
    fn zooming_keeps_the_point_under_the_pointer_and_zooming_out_undoes_the_pan() {
        let centre = Pos2::new(300.0, 200.0);
        let unzoomed = Pos2::new(340.0, 150.0);
        let mut zoom = ViewZoom::default();
        let at = zoom.apply(centre, unzoomed);
        zoom.zoom_about(centre, at, 3.0);
        zoom.zoom_about(centre, at, 1.5);
        assert!((zoom.scale - 4.5).abs() < 1e-5);
        assert!(zoom.apply(centre, unzoomed).distance(at) < 1e-3);
        // Another point moves away from the pointer by the scale.
        let other = Pos2::new(350.0, 150.0);
        assert!((zoom.apply(centre, other).distance(at) - 4.5 * 10.0).abs() < 1e-3);
        zoom.pan += egui::vec2(25.0, -5.0);
        // A click is read back to the unzoomed view (a picked point's pixel).
        assert!(zoom.unapply(centre, zoom.apply(centre, other)).distance(other) < 1e-3);
        zoom.zoom_about(centre, Pos2::new(10.0, 10.0), 1e-3);
        assert_eq!(zoom, ViewZoom::default());
        zoom.zoom_about(centre, at, 1e6);
        assert_eq!(zoom.scale, ViewZoom::MAX_SCALE);
    }
}
