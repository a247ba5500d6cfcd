//! Per-camera 2D views: the heatmaps the estimator used (over the person's box), the detected
//! keypoints with their confidence, each method's reprojection and its residual.

use std::collections::HashMap;

use egui::{Color32, Pos2, Rect, Sense, Stroke, TextureHandle};
use nalgebra::Vector2;

use super::model::FrameAnalysis;
use super::style::{inferno, method_color};
use super::Selection;
use crate::estimate::Method;
use crate::scene::heatmap::Heatmaps;
use crate::scene::skeleton::{BONES, JOINT_NAMES};
use crate::scene::{Scene, JOINT_COUNT};

/// Heatmap textures of the current analysis, made once.
#[derive(Default)]
pub struct TextureCache {
    key: u64,
    textures: HashMap<(usize, Option<usize>), TextureHandle>,
}

impl TextureCache {
    pub fn get(
        &mut self,
        ctx: &egui::Context,
        analysis_key: u64,
        camera: usize,
        joint: Option<usize>,
        maps: &Heatmaps,
    ) -> TextureHandle {
        if self.key != analysis_key {
            self.textures.clear();
            self.key = analysis_key;
        }
        self.textures
            .entry((camera, joint))
            .or_insert_with(|| {
                ctx.load_texture(
                    format!("heatmap-{camera}-{joint:?}"),
                    heatmap_image(maps, joint),
                    egui::TextureOptions::LINEAR,
                )
            })
            .clone()
    }
}

/// One joint's map, or the maximum over joints, in the inferno colour map.
pub fn heatmap_image(maps: &Heatmaps, joint: Option<usize>) -> egui::ColorImage {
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
    egui::ColorImage::new([w, h], pixels)
}

/// What the camera views show.
#[derive(Clone, Debug, PartialEq)]
pub struct CamerasOptions {
    pub methods: Vec<Method>,
    /// Heatmap of one joint, or the maximum over joints.
    pub joint: Option<usize>,
    pub residuals: bool,
}

/// Draws one view per camera in a grid; returns a clicked joint.
pub fn cameras_ui(
    ui: &mut egui::Ui,
    scene: &Scene,
    analysis: &FrameAnalysis,
    analysis_key: u64,
    textures: &mut TextureCache,
    options: &CamerasOptions,
) -> Option<Selection> {
    let k = scene.cameras.len();
    let columns = (k as f64).sqrt().ceil().max(1.0) as usize;
    let rows = k.div_ceil(columns);
    let area = ui.available_rect_before_wrap();
    let cell = egui::vec2(area.width() / columns as f32, area.height() / rows.max(1) as f32);
    let mut clicked = None;
    for camera in 0..k {
        let (row, col) = (camera / columns, camera % columns);
        let min = area.min + egui::vec2(col as f32 * cell.x, row as f32 * cell.y);
        let rect = Rect::from_min_size(min, cell).shrink(3.0);
        let response = ui.interact(rect, ui.scope_id().with(("camera-view", camera)), Sense::click());
        if let Some(selection) = camera_ui(
            ui,
            rect,
            &response,
            scene,
            analysis,
            analysis_key,
            textures,
            options,
            camera,
        ) {
            clicked = Some(selection);
        }
    }
    ui.allocate_rect(area, Sense::hover());
    clicked
}

#[allow(clippy::too_many_arguments)]
fn camera_ui(
    ui: &egui::Ui,
    rect: Rect,
    response: &egui::Response,
    scene: &Scene,
    analysis: &FrameAnalysis,
    analysis_key: u64,
    textures: &mut TextureCache,
    options: &CamerasOptions,
    camera: usize,
) -> Option<Selection> {
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 0.0, Color32::from_rgb(12, 12, 16));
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
    let to_screen = |p: &Vector2<f64>| -> Pos2 {
        let u = ((p - offset) / extent).map(|v| v as f32);
        square.min + egui::vec2(u.x, u.y) * side
    };
    if let (Some(maps), Some(cs)) = (maps, corners) {
        let texture = textures.get(ui.ctx(), analysis_key, camera, options.joint, maps);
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
    // Which joints this view gives the estimator: every detected one, weighted by confidence.
    let missing: Vec<&str> = (0..JOINT_COUNT)
        .filter(|&j| view[j].is_none())
        .map(|j| JOINT_NAMES[j])
        .collect();
    let title = if missing.is_empty() {
        format!("{} · all {JOINT_COUNT} joints used", scene.cameras[camera].name)
    } else {
        format!(
            "{} · {} joints used, not detected: {}",
            scene.cameras[camera].name,
            JOINT_COUNT - missing.len(),
            missing.join(", ")
        )
    };
    painter.text(
        rect.min + egui::vec2(4.0, 1.0),
        egui::Align2::LEFT_TOP,
        title,
        egui::FontId::proportional(13.0),
        Color32::WHITE,
    );
    // Detections: bones, then joints sized and lit by confidence.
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
    // Reprojections and residuals of each shown method.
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
            let Some(pixel) = scene.cameras[camera].project_to_pixel(&estimate.camera_from_cam0[camera], p) else {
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
    let click = response.clicked().then(|| response.interact_pointer_pos()).flatten()?;
    (0..JOINT_COUNT)
        .filter_map(|j| view[j].as_ref().map(|o| (j, to_screen(&o.pixel).distance(click))))
        .filter(|(_, d)| *d < 10.0)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(joint, _)| Selection::Detection { camera, joint })
}

/// Numbers of one detection: pixel, confidence, and each method's residual.
pub fn detection_text(scene: &Scene, analysis: &FrameAnalysis, camera: usize, joint: usize) -> String {
    let mut text = format!("{} in {}", JOINT_NAMES[joint], scene.cameras[camera].name);
    let Some(o) = scene
        .frames
        .get(analysis.frames.start)
        .and_then(|f| f.views[camera][joint].as_ref())
    else {
        text.push_str(": not detected (not used)");
        return text;
    };
    text.push_str(&format!(
        "\npixel ({:.1}, {:.1}), confidence {:.2}",
        o.pixel.x, o.pixel.y, o.confidence
    ));
    for run in &analysis.runs {
        let Ok(e) = &run.estimate else { continue };
        let residual = e
            .joints
            .first()
            .and_then(|s| s[joint])
            .and_then(|p| scene.cameras[camera].project_to_pixel(&e.camera_from_cam0[camera], &p))
            .map(|px| (px - o.pixel).norm());
        if let Some(r) = residual {
            text.push_str(&format!("\n{}: residual {r:.1} px", run.method.name()));
        }
    }
    text
}
