//! Volume slices: for a chosen joint, the explicit 3D heatmap (the weighted average, or an
//! iteration's best sample) as three maximum projections and one axis-aligned slice, with the
//! soft-argmax and the ground truth marked.

use egui::{Color32, Pos2, Rect, Stroke};
use nalgebra::Point3;

use super::style::inferno;
use crate::scene::skeleton::JOINT_NAMES;
use crate::trace::{JointVolume, Trace, VolumeRecord};

#[derive(Clone, Debug, PartialEq)]
pub struct VolumeOptions {
    /// `None`: the weighted average; `Some(i)`: the best sample of iteration `i`.
    pub source: Option<usize>,
    pub joint: usize,
    /// 0, 1, 2: slice across x, y, z.
    pub axis: usize,
    pub slice: usize,
}

impl Default for VolumeOptions {
    fn default() -> Self {
        Self {
            source: None,
            joint: 10,
            axis: 2,
            slice: 6,
        }
    }
}

pub fn record(trace: &Trace, source: Option<usize>) -> Option<&VolumeRecord> {
    trace
        .volumes
        .iter()
        .find(|v| v.frame == 0 && v.sample.map(|(i, _)| i) == source)
}

/// The two in-plane axes of a view across `axis`.
fn plane(axis: usize) -> (usize, usize) {
    match axis {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
}

fn value(v: &JointVolume, idx: [usize; 3]) -> f32 {
    v.values[(idx[0] * v.n + idx[1]) * v.n + idx[2]]
}

/// An `n × n` image across `axis`: the slice at `slice`, or the maximum along the axis.
fn image(v: &JointVolume, axis: usize, slice: Option<usize>) -> Vec<f32> {
    let n = v.n;
    let (u, w) = plane(axis);
    let mut out = vec![0f32; n * n];
    for a in 0..n {
        for b in 0..n {
            let mut idx = [0usize; 3];
            idx[u] = a;
            idx[w] = b;
            out[b * n + a] = match slice {
                Some(s) => {
                    idx[axis] = s.min(n - 1);
                    value(v, idx)
                }
                None => (0..n)
                    .map(|s| {
                        idx[axis] = s;
                        value(v, idx)
                    })
                    .fold(0f32, f32::max),
            };
        }
    }
    out
}

fn image_ui(
    ui: &mut egui::Ui,
    v: &JointVolume,
    axis: usize,
    slice: Option<usize>,
    truth: Option<Point3<f64>>,
    title: &str,
    side: f32,
) {
    let n = v.n;
    let side = side.max(60.0);
    ui.vertical(|ui| {
        ui.label(title);
        let (rect, _) = ui.allocate_exact_size(egui::vec2(side, side), egui::Sense::hover());
        let painter = ui.painter_at(rect);
        let pixels = image(v, axis, slice);
        let max = v.values.iter().copied().fold(0f32, f32::max).max(f32::MIN_POSITIVE);
        let cell = side / n as f32;
        for b in 0..n {
            for a in 0..n {
                let r = Rect::from_min_size(
                    rect.min + egui::vec2(a as f32 * cell, b as f32 * cell),
                    egui::vec2(cell, cell),
                );
                painter.rect_filled(r, 0.0, inferno((pixels[b * n + a] / max) as f64));
            }
        }
        let (u, w) = plane(axis);
        let step = v.side / (n.max(2) - 1) as f64;
        let to_screen = |p: &Point3<f64>| {
            let c = (p - v.corner) / step;
            Pos2::new(
                rect.left() + (c[u] as f32 + 0.5) * cell,
                rect.top() + (c[w] as f32 + 0.5) * cell,
            )
        };
        painter.circle_stroke(to_screen(&v.soft_argmax), 5.0, Stroke::new(2.0, Color32::WHITE));
        if let Some(t) = truth {
            let s = to_screen(&t);
            painter.line_segment(
                [s - egui::vec2(5.0, 0.0), s + egui::vec2(5.0, 0.0)],
                Stroke::new(2.0, Color32::GREEN),
            );
            painter.line_segment(
                [s - egui::vec2(0.0, 5.0), s + egui::vec2(0.0, 5.0)],
                Stroke::new(2.0, Color32::GREEN),
            );
        }
    });
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// Controls and images of the volume view.
pub fn volume_ui(
    ui: &mut egui::Ui,
    trace: &Trace,
    truth: Option<&crate::scene::Skeleton3>,
    options: &mut VolumeOptions,
) {
    let sources: Vec<Option<usize>> = std::iter::once(None)
        .chain(trace.volumes.iter().filter_map(|v| v.sample.map(|(i, _)| Some(i))))
        .collect();
    ui.horizontal(|ui| {
        let label = |s: Option<usize>| match s {
            None => "weighted average".to_string(),
            Some(i) => format!("best sample of iteration {i}"),
        };
        egui::ComboBox::from_label("Volume")
            .selected_text(label(options.source))
            .show_ui(ui, |ui| {
                for s in &sources {
                    ui.selectable_value(&mut options.source, *s, label(*s));
                }
            });
        egui::ComboBox::from_label("Joint")
            .selected_text(JOINT_NAMES[options.joint])
            .show_ui(ui, |ui| {
                for (j, name) in JOINT_NAMES.iter().enumerate() {
                    ui.selectable_value(&mut options.joint, j, *name);
                }
            });
        egui::ComboBox::from_label("Slice across")
            .selected_text(AXES[options.axis])
            .show_ui(ui, |ui| {
                for (a, name) in AXES.iter().enumerate() {
                    ui.selectable_value(&mut options.axis, a, *name);
                }
            });
    });
    let Some(record) = record(trace, options.source) else {
        ui.label("This trace recorded no volume (the point likelihood has no heatmaps).");
        return;
    };
    let Some(volume) = record.joints.iter().find(|v| v.joint == options.joint) else {
        ui.label(format!(
            "No volume for {} (seen in fewer than two views).",
            JOINT_NAMES[options.joint]
        ));
        return;
    };
    ui.add(egui::Slider::new(&mut options.slice, 0..=volume.n.saturating_sub(1)).text("Slice"));
    let truth_point = truth.and_then(|s| s[options.joint]);
    let side = ((ui.available_width() - 40.0) / 4.0)
        .min(ui.available_height() - 90.0)
        .min(360.0);
    ui.horizontal_wrapped(|ui| {
        for axis in [2, 1, 0] {
            let (u, w) = plane(axis);
            image_ui(
                ui,
                volume,
                axis,
                None,
                truth_point,
                &format!("max over {} ({}–{})", AXES[axis], AXES[u], AXES[w]),
                side,
            );
        }
        image_ui(
            ui,
            volume,
            options.axis,
            Some(options.slice),
            truth_point,
            &format!("slice {} = {}", AXES[options.axis], options.slice),
            side,
        );
    });
    ui.label(format!(
        "ring: soft-argmax ({:.3}, {:.3}, {:.3})   {}   cube side {:.3}, {}³ points (camera 0's frame, normalised units)",
        volume.soft_argmax.x,
        volume.soft_argmax.y,
        volume.soft_argmax.z,
        match truth_point {
            Some(t) => format!("cross: reference ({:.3}, {:.3}, {:.3}), {:.3} away", t.x, t.y, t.z, (t - volume.soft_argmax).norm()),
            None => "no reference".into(),
        },
        volume.side,
        volume.n
    ));
}
