//! Headless rendering: the app itself, driven by egui_kittest's wgpu renderer with no display
//! (any Vulkan or GL driver, lavapipe in CI). What it saves is what the window would show.

use egui_kittest::Harness;

use super::{AppConfig, TriscopeApp};

/// A harness holding the app at `size` (points, 1 pixel per point), every job finished.
pub fn harness(config: AppConfig, size: [u32; 2]) -> Harness<'static, TriscopeApp> {
    let config = AppConfig {
        blocking: true,
        ..config
    };
    let mut harness = Harness::builder()
        .with_size(egui::vec2(size[0] as f32, size[1] as f32))
        .with_pixels_per_point(1.0)
        .wgpu()
        .build_eframe(move |cc| TriscopeApp::new(cc, config));
    // Plots and panels settle their sizes over the first frames.
    harness.run_steps(4);
    harness
}

/// Renders the app as configured to an image.
pub fn render(config: AppConfig, size: [u32; 2]) -> Result<image::RgbaImage, String> {
    let mut harness = harness(config, size);
    harness.render().map_err(|e| {
        format!("headless rendering failed: {e} (is a Vulkan or GL driver installed, e.g. mesa-vulkan-drivers?)")
    })
}
