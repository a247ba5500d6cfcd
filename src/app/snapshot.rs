//! Headless rendering: the app itself, driven by egui_kittest's wgpu renderer with no display
//! (any Vulkan or GL driver, lavapipe in CI). What it saves is what the window would show.

use eframe::egui_wgpu::wgpu;
use egui_kittest::Harness;

use super::{AppConfig, TriscopeApp};

/// Whether wgpu finds any graphics adapter (a GPU, or a software one such as lavapipe), with
/// the backends `WGPU_BACKEND` allows.
pub fn gpu_available() -> bool {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    !pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all())).is_empty()
}

pub const NO_ADAPTER: &str = "no graphics adapter found: headless rendering needs a Vulkan or GL driver \
     (on Debian: apt-get install mesa-vulkan-drivers libvulkan1)";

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
    if !gpu_available() {
        return Err(NO_ADAPTER.into());
    }
    let mut harness = harness(config, size);
    harness.render().map_err(|e| {
        format!("headless rendering failed: {e} (is a Vulkan or GL driver installed, e.g. mesa-vulkan-drivers?)")
    })
}

/// Frame times of the app stepped headless (milliseconds, medians over the frames).
#[derive(Clone, Debug)]
pub struct FrameTimes {
    pub frames: usize,
    pub hypotheses: usize,
    pub segments: usize,
    /// The egui pass: layout, draw data, tessellation.
    pub ui_ms: f64,
    /// Rendering the frame on the GPU (here a software one) and reading it back.
    pub render_ms: f64,
}

/// Steps the 3D view `frames` times with the eye turning a little each frame (so every frame
/// redraws), with `samples` hypotheses per iteration.
pub fn bench_frames(samples: usize, frames: usize, size: [u32; 2]) -> Result<FrameTimes, String> {
    if !gpu_available() {
        return Err(NO_ADAPTER.into());
    }
    let mut config = AppConfig {
        tab: super::Tab::View3d,
        evaluate_clip: false,
        hide_timings: true,
        ..AppConfig::default()
    };
    config.settings.pt.samples = samples;
    let mut h = harness(config, size);
    let (mut ui, mut render) = (Vec::new(), Vec::new());
    for _ in 0..frames.max(1) {
        h.state_mut().turn_eye(0.01);
        let t0 = std::time::Instant::now();
        h.step();
        let t1 = std::time::Instant::now();
        h.render().map_err(|e| format!("headless rendering failed: {e}"))?;
        ui.push((t1 - t0).as_secs_f64() * 1e3);
        render.push(t1.elapsed().as_secs_f64() * 1e3);
    }
    let (hypotheses, segments) = h.state().drawn();
    Ok(FrameTimes {
        frames: frames.max(1),
        hypotheses,
        segments,
        ui_ms: crate::eval::median(&ui),
        render_ms: crate::eval::median(&render),
    })
}
