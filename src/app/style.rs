//! Colours shared by every view: one per method, colour maps with their scale.

use egui::Color32;

use crate::estimate::Method;

pub const TRUTH: Color32 = Color32::from_rgb(160, 160, 160);

/// A start candidate shown in the 3D view (unlike every method's colour and viridis).
pub const START: Color32 = Color32::from_rgb(255, 100, 190);

pub fn method_color(method: Method) -> Color32 {
    match method {
        Method::Calibrated => Color32::from_rgb(230, 230, 230),
        Method::Ransac8 => Color32::from_rgb(255, 150, 40),
        Method::Ba => Color32::from_rgb(230, 60, 60),
        Method::BaRansac => Color32::from_rgb(200, 90, 220),
        Method::BaGt => Color32::from_rgb(170, 120, 70),
        Method::Pt => Color32::from_rgb(40, 160, 255),
        Method::PtPoints => Color32::from_rgb(60, 210, 120),
    }
}

/// Viridis at `t` ∈ [0, 1] (clamped): the weight and likelihood scale.
pub fn viridis(t: f64) -> Color32 {
    let c = colorous::VIRIDIS.eval_continuous(t.clamp(0.0, 1.0));
    Color32::from_rgb(c.r, c.g, c.b)
}

/// Inferno at `t` ∈ [0, 1] (clamped): heatmaps and volumes.
pub fn inferno(t: f64) -> Color32 {
    let c = colorous::INFERNO.eval_continuous(t.clamp(0.0, 1.0));
    Color32::from_rgb(c.r, c.g, c.b)
}

/// Decades of normalised weight the weight colour scale spans.
pub const WEIGHT_DECADES: f64 = 4.0;

/// Position of a weight on the colour scale: `1 + log10(w / w_max) / decades`.
pub fn weight_scale(weight: f64, max_weight: f64) -> f64 {
    if weight <= 0.0 || max_weight <= 0.0 {
        return 0.0;
    }
    (1.0 + (weight / max_weight).log10() / WEIGHT_DECADES).clamp(0.0, 1.0)
}

/// A horizontal colour bar with its end labels; in a wrapping row it starts a new row where
/// it does not fit (a nested row placed there anyway would widen the page).
pub fn color_bar_ui(ui: &mut egui::Ui, map: fn(f64) -> Color32, low: &str, high: &str) {
    const BAR: f32 = 120.0;
    if ui.layout().main_wrap {
        let font = egui::TextStyle::Body.resolve(ui.style());
        let text = |s: &str| ui.fonts_mut(|f| f.layout_no_wrap(s.to_string(), font.clone(), Color32::WHITE).size().x);
        let width = text(low) + BAR + text(high) + 3.0 * ui.spacing().item_spacing.x;
        // What is left of the row (`available_width` is the whole row's in a wrapping layout).
        if ui.max_rect().right() - ui.cursor().left() < width {
            ui.end_row();
        }
    }
    ui.horizontal(|ui| {
        ui.label(low);
        let (rect, _) = ui.allocate_exact_size(egui::vec2(BAR, 12.0), egui::Sense::hover());
        let steps = 32;
        for i in 0..steps {
            let x0 = rect.left() + rect.width() * i as f32 / steps as f32;
            let x1 = rect.left() + rect.width() * (i + 1) as f32 / steps as f32;
            let r = egui::Rect::from_min_max(egui::pos2(x0, rect.top()), egui::pos2(x1, rect.bottom()));
            ui.painter().rect_filled(r, 0.0, map((i as f64 + 0.5) / steps as f64));
        }
        ui.label(high);
    });
}
