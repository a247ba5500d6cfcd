//! A wgpu line renderer drawn inside egui through a paint callback. It knows nothing about the
//! viewer: it takes coloured line segments in world space and a `clip_from_world` matrix.
//!
//! Thousands of hypotheses are tens of thousands of segments: one vertex buffer and one draw
//! call per view, instead of as many egui shapes.
//!
//! Pitfalls: egui renders into a gamma-space (non-sRGB) target with premultiplied alpha, so
//! colours go through unchanged and the shader premultiplies; there is no depth buffer, so
//! later segments draw over earlier ones.

use std::collections::HashMap;
use std::sync::Arc;

use eframe::egui_wgpu::wgpu;
use eframe::egui_wgpu::{self, CallbackResources, CallbackTrait, RenderState, ScreenDescriptor};

/// One end of a segment: world position and sRGB colour with straight alpha.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LineVertex {
    pub position: [f32; 3],
    pub color: [u8; 4],
}

const SHADER: &str = r#"
struct Uniforms { clip_from_world: mat4x4<f32> };
@group(0) @binding(0) var<uniform> uniforms: Uniforms;

struct VertexOut {
    @builtin(position) position: vec4<f32>,
    @location(0) color: vec4<f32>,
};

@vertex
fn vs_main(@location(0) position: vec3<f32>, @location(1) color: vec4<f32>) -> VertexOut {
    var out: VertexOut;
    out.position = uniforms.clip_from_world * vec4<f32>(position, 1.0);
    out.color = vec4<f32>(color.rgb * color.a, color.a);
    return out;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    return in.color;
}
"#;

struct ViewBuffers {
    uniform: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    vertices: wgpu::Buffer,
    capacity: u64,
    count: u32,
    /// What `vertices` holds: a frame that only moves the eye uploads nothing.
    uploaded: Option<Arc<Vec<LineVertex>>>,
}

/// GPU state shared by every 3D view, kept in egui's callback resources.
pub struct LineRenderer {
    pipeline: wgpu::RenderPipeline,
    bind_group_layout: wgpu::BindGroupLayout,
    views: HashMap<egui::Id, ViewBuffers>,
}

impl LineRenderer {
    /// Creates the pipeline and stores it where [`LinesCallback`] finds it.
    pub fn register(render_state: &RenderState) {
        let device = &render_state.device;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("triscope_lines"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let bind_group_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("triscope_lines_uniforms"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: std::num::NonZeroU64::new(64),
                },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("triscope_lines"),
            bind_group_layouts: &[Some(&bind_group_layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("triscope_lines"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<LineVertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Unorm8x4],
                })],
                compilation_options: wgpu::PipelineCompilationOptions::default(),
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::LineList,
                ..Default::default()
            },
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_main"),
                targets: &[Some(wgpu::ColorTargetState {
                    format: render_state.target_format,
                    blend: Some(wgpu::BlendState::PREMULTIPLIED_ALPHA_BLENDING),
                    write_mask: wgpu::ColorWrites::ALL,
                })],
                compilation_options: wgpu::PipelineCompilationOptions::default(),
            }),
            multiview_mask: None,
            cache: None,
        });
        render_state.renderer.write().callback_resources.insert(LineRenderer {
            pipeline,
            bind_group_layout,
            views: HashMap::new(),
        });
    }
}

/// Draws `vertices` (pairs are segments) of one view, identified by `id`.
pub struct LinesCallback {
    pub id: egui::Id,
    pub clip_from_world: [[f32; 4]; 4],
    pub vertices: Arc<Vec<LineVertex>>,
}

impl CallbackTrait for LinesCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &ScreenDescriptor,
        _encoder: &mut wgpu::CommandEncoder,
        resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(renderer) = resources.get_mut::<LineRenderer>() else {
            return Vec::new();
        };
        let needed = (self.vertices.len() * std::mem::size_of::<LineVertex>()).max(16) as u64;
        let layout = &renderer.bind_group_layout;
        let view = renderer.views.entry(self.id).or_insert_with(|| {
            let uniform = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("triscope_lines_uniform"),
                size: 64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("triscope_lines_uniforms"),
                layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniform.as_entire_binding(),
                }],
            });
            ViewBuffers {
                uniform,
                bind_group,
                vertices: vertex_buffer(device, needed),
                capacity: needed,
                count: 0,
                uploaded: None,
            }
        });
        if view.capacity < needed {
            let capacity = needed.next_power_of_two();
            view.vertices = vertex_buffer(device, capacity);
            view.capacity = capacity;
            view.uploaded = None;
        }
        queue.write_buffer(&view.uniform, 0, bytemuck::cast_slice(&self.clip_from_world));
        let current = view.uploaded.as_ref().is_some_and(|u| Arc::ptr_eq(u, &self.vertices));
        if !current && !self.vertices.is_empty() {
            queue.write_buffer(&view.vertices, 0, bytemuck::cast_slice(self.vertices.as_slice()));
        }
        view.uploaded = Some(self.vertices.clone());
        view.count = self.vertices.len() as u32;
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        render_pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        let Some(renderer) = resources.get::<LineRenderer>() else {
            return;
        };
        let Some(view) = renderer.views.get(&self.id) else {
            return;
        };
        if view.count == 0 {
            return;
        }
        render_pass.set_pipeline(&renderer.pipeline);
        render_pass.set_bind_group(0, &view.bind_group, &[]);
        render_pass.set_vertex_buffer(0, view.vertices.slice(..));
        render_pass.draw(0..view.count, 0..1);
    }
}

fn vertex_buffer(device: &wgpu::Device, size: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("triscope_lines_vertices"),
        size,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// The egui shape that draws `callback` in `rect`.
pub fn paint_callback(rect: egui::Rect, callback: LinesCallback) -> egui::Shape {
    egui::Shape::Callback(egui_wgpu::Callback::new_paint_callback(rect, callback))
}
