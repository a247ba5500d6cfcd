//! The 3D view: ground-truth and estimated frusta, skeletons, the chosen iteration's sampled
//! hypotheses coloured by weight, the volume's high-probability voxels, a chosen start
//! candidate's cameras, and a selected joint's rays from every camera. Everything is in camera 0's frame in normalised units (the estimates'
//! gauge).
//!
//! [`build_scene3d`] turns an analysis into draw data (segments, dots, labels, pickable
//! points); [`view3d_ui`] only draws it and handles the eye.

use std::sync::Arc;

use egui::{Color32, Pos2, Rect, Sense};
use glam::{Mat4, Vec3, Vec4};
use nalgebra::{Isometry3, Point3, Vector2, Vector3};

use super::model::FrameAnalysis;
use super::renderer::{paint_callback, LineVertex, LinesCallback};
use super::style::{inferno, method_color, viridis, weight_scale, START, TRUTH};
use super::Selection;
use crate::estimate::Method;
use crate::geometry::{camera_center, Camera};
use crate::scene::skeleton::BONES;
use crate::scene::Skeleton3;
use crate::trace::Trace;

/// An orbiting eye: looks at `target` from `distance`, turned by `yaw` and raised by `pitch`.
/// "Up" is camera 0's −y, since image y points down.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Eye {
    pub target: Vec3,
    pub yaw: f32,
    pub pitch: f32,
    pub distance: f32,
}

const UP: Vec3 = Vec3::new(0.0, -1.0, 0.0);

impl Default for Eye {
    fn default() -> Self {
        Self {
            target: Vec3::new(0.0, 0.0, 1.0),
            yaw: 0.7,
            pitch: 0.45,
            distance: 4.0,
        }
    }
}

impl Eye {
    /// Frames `points` (their centroid, at a distance that shows their spread).
    pub fn fit(points: &[Vec3]) -> Self {
        if points.is_empty() {
            return Self::default();
        }
        let centre = points.iter().copied().sum::<Vec3>() / points.len() as f32;
        let radius = points
            .iter()
            .map(|p| (*p - centre).length())
            .fold(0.0, f32::max)
            .max(0.1);
        Self {
            target: centre,
            distance: 3.4 * radius,
            ..Self::default()
        }
    }

    pub fn position(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * Vec3::new(cp * sy, 0.0, -cp * cy) + self.distance * sp * UP
    }

    pub fn clip_from_world(&self, aspect: f32) -> Mat4 {
        let view = glam::camera::rh::view::look_at_mat4(self.position(), self.target, UP);
        let near = (0.01 * self.distance).max(1e-4);
        let projection = glam::camera::rh::proj::directx::perspective(
            45f32.to_radians(),
            aspect.max(1e-3),
            near,
            100.0 * self.distance,
        );
        projection * view
    }

    fn orbit(&mut self, delta: egui::Vec2) {
        self.yaw += delta.x * 0.008;
        self.pitch = (self.pitch + delta.y * 0.008).clamp(-1.5, 1.5);
    }

    fn pan(&mut self, delta: egui::Vec2, rect: Rect) {
        let forward = (self.target - self.position()).normalize();
        let right = forward.cross(UP).normalize();
        let up = right.cross(forward);
        let per_point = self.distance / rect.height().max(1.0);
        self.target += (-delta.x * right + delta.y * up) * per_point;
    }
}

/// What the 3D view shows.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene3dOptions {
    pub methods: Vec<Method>,
    pub trace_method: Method,
    pub iteration: usize,
    pub show_hypotheses: bool,
    pub show_voxels: bool,
    pub show_skeletons: bool,
    /// A start candidate of the traced method's trace (an index into `start_candidates`).
    pub shown_start: Option<usize>,
    /// A selected joint's detections: each camera's ray through its detection, under the
    /// ground truth and each shown method, where the joint is triangulated from them.
    pub rays: Option<JointRays>,
}

/// One joint's detections in the window's first frame, for drawing their rays; or one camera's
/// ray through a clicked pixel (`joint: None`).
#[derive(Clone, Debug, PartialEq)]
pub struct JointRays {
    /// The joint, whose triangulated position sets how far each ray reaches.
    pub joint: Option<usize>,
    /// Per camera, the detection's undistorted normalised point (`None`: not detected).
    pub normalized: Vec<Option<Vector2<f64>>>,
}

/// Each detecting camera's ray through its detection, from its centre (`camera_from_cam0` in
/// `poses`) to 1.25 times as far as `target` (the joint triangulated under these cameras), or
/// to `length` without one: `(camera, start, end)`.
pub fn joint_rays(
    poses: &[Isometry3<f64>],
    normalized: &[Option<Vector2<f64>>],
    target: Option<&Point3<f64>>,
    length: f64,
) -> Vec<(usize, Point3<f64>, Point3<f64>)> {
    poses
        .iter()
        .zip(normalized)
        .enumerate()
        .filter_map(|(k, (pose, n))| {
            let n = (*n)?;
            let centre = camera_center(pose);
            let direction = (pose.rotation.inverse() * Vector3::new(n.x, n.y, 1.0)).normalize();
            let reach = target.map_or(length, |t| 1.25 * (t - centre).norm());
            Some((k, centre, centre + direction * reach))
        })
        .collect()
}

/// What can be clicked in the 3D view.
#[derive(Clone, Debug)]
pub struct Pickable {
    pub position: Vec3,
    pub selection: Selection,
}

/// Draw data of the 3D view.
#[derive(Clone, Debug, Default)]
pub struct Scene3d {
    pub lines: Arc<Vec<LineVertex>>,
    pub dots: Vec<(Vec3, Color32, f32)>,
    pub labels: Vec<(Vec3, String, Color32)>,
    pub pickables: Vec<Pickable>,
    /// Points that the default eye frames.
    pub extent: Vec<Vec3>,
    pub hypotheses: usize,
}

fn v3(p: &Point3<f64>) -> Vec3 {
    Vec3::new(p.x as f32, p.y as f32, p.z as f32)
}

fn rgba(c: Color32) -> [u8; 4] {
    [c.r(), c.g(), c.b(), c.a()]
}

fn segment(lines: &mut Vec<LineVertex>, a: Vec3, b: Vec3, color: Color32) {
    let color = rgba(color);
    lines.push(LineVertex {
        position: a.into(),
        color,
    });
    lines.push(LineVertex {
        position: b.into(),
        color,
    });
}

/// A frustum of depth `size` for `camera_from_cam0`, with a tick on its top edge.
fn frustum(lines: &mut Vec<LineVertex>, pose: &Isometry3<f64>, camera: &Camera, size: f64, color: Color32) {
    let world_from_camera = pose.inverse();
    let k = &camera.intrinsics;
    let [w, h] = camera.image_size;
    let corner = |u: f64, v: f64| {
        let y = (v - k.cy) / k.fy;
        let x = (u - k.cx - k.skew * y) / k.fx;
        let scale = size / (1.0 + x * x + y * y).sqrt();
        v3(&(world_from_camera * Point3::new(x * scale, y * scale, scale)))
    };
    let c = v3(&camera_center(pose));
    let corners = [corner(0.0, 0.0), corner(w, 0.0), corner(w, h), corner(0.0, h)];
    for i in 0..4 {
        segment(lines, c, corners[i], color);
        segment(lines, corners[i], corners[(i + 1) % 4], color);
    }
    let top_mid = (corners[0] + corners[1]) / 2.0;
    let up = (corners[0] - corners[3]) * 0.25;
    segment(lines, top_mid, top_mid + up, color);
}

fn cross(lines: &mut Vec<LineVertex>, p: Vec3, size: f32, color: Color32) {
    for axis in [Vec3::X, Vec3::Y, Vec3::Z] {
        segment(lines, p - axis * size, p + axis * size, color);
    }
}

fn skeleton(lines: &mut Vec<LineVertex>, dots: &mut Vec<(Vec3, Color32, f32)>, joints: &Skeleton3, color: Color32) {
    for &(a, b) in BONES.iter() {
        if let (Some(pa), Some(pb)) = (joints[a], joints[b]) {
            segment(lines, v3(&pa), v3(&pb), color);
        }
    }
    dots.extend(joints.iter().flatten().map(|p| (v3(p), color, 2.5)));
}

/// Largest distance between camera centres: sets the frustum size.
fn scene_size(poses: &[Isometry3<f64>]) -> f64 {
    let centres: Vec<Point3<f64>> = poses.iter().map(camera_center).collect();
    crate::scene::largest_distance(centres.iter()).max(1e-3)
}

/// The analysis' draw data for the chosen trace iteration.
pub fn build_scene3d(analysis: &FrameAnalysis, cameras: &[Camera], options: &Scene3dOptions) -> Scene3d {
    let mut lines = Vec::new();
    let mut out = Scene3d::default();
    let reference_poses = analysis.truth.clone().or_else(|| {
        analysis
            .run(options.trace_method)
            .and_then(|r| r.estimate.as_ref().ok())
            .map(|e| e.camera_from_cam0.clone())
    });
    let size = reference_poses.as_deref().map_or(1.0, scene_size) * 0.12;

    if let Some(truth) = &analysis.truth {
        for (k, (pose, camera)) in truth.iter().zip(cameras).enumerate() {
            frustum(&mut lines, pose, camera, size, TRUTH);
            let c = v3(&camera_center(pose));
            out.labels.push((c, camera.name.clone(), TRUTH));
            out.extent.push(c);
            out.pickables.push(Pickable {
                position: c,
                selection: Selection::Camera {
                    method: None,
                    camera: k,
                },
            });
        }
        if options.show_skeletons {
            if let Some(joints) = analysis.truth_joints.first() {
                skeleton(&mut lines, &mut out.dots, joints, TRUTH);
                out.extent.extend(joints.iter().flatten().map(v3));
            }
        }
    }
    for run in &analysis.runs {
        if !options.methods.contains(&run.method) || run.method == Method::Calibrated {
            continue;
        }
        let Ok(estimate) = &run.estimate else { continue };
        let color = method_color(run.method);
        for (k, (pose, camera)) in estimate.camera_from_cam0.iter().zip(cameras).enumerate() {
            frustum(&mut lines, pose, camera, size, color);
            let c = v3(&camera_center(pose));
            // Frame the truth, or else the traced method: a failed baseline may be far off.
            if analysis.truth.is_none() && run.method == options.trace_method {
                out.extent.push(c);
            }
            out.pickables.push(Pickable {
                position: c,
                selection: Selection::Camera {
                    method: Some(run.method),
                    camera: k,
                },
            });
        }
        if options.show_skeletons {
            if let Some(joints) = estimate.joints.first() {
                skeleton(&mut lines, &mut out.dots, joints, color);
                for (j, p) in joints.iter().enumerate() {
                    if let Some(p) = p {
                        out.pickables.push(Pickable {
                            position: v3(p),
                            selection: Selection::Joint {
                                method: Some(run.method),
                                joint: j,
                            },
                        });
                    }
                }
            }
        }
    }
    if let Some(rays) = &options.rays {
        let truth = analysis
            .truth
            .as_deref()
            .map(|t| (t, analysis.truth_joints.first(), TRUTH));
        let estimates = analysis
            .runs
            .iter()
            .filter(|r| options.methods.contains(&r.method) && r.method != Method::Calibrated)
            .filter_map(|r| {
                let e = r.estimate.as_ref().ok()?;
                Some((e.camera_from_cam0.as_slice(), e.joints.first(), method_color(r.method)))
            });
        for (poses, joints, color) in truth.into_iter().chain(estimates) {
            let target = rays.joint.and_then(|joint| joints.and_then(|j| j[joint].as_ref()));
            for (_, start, end) in joint_rays(poses, &rays.normalized, target, size * 10.0) {
                segment(&mut lines, v3(&start), v3(&end), color.gamma_multiply(0.8));
            }
        }
    }
    if let Some(trace) = analysis.trace(options.trace_method) {
        if options.show_hypotheses {
            out.hypotheses = hypotheses(&mut lines, &mut out.pickables, trace, options, size * 0.25);
        }
        if options.show_voxels {
            voxels(&mut lines, trace, size * 0.04);
        }
        if let Some(start) = options.shown_start.and_then(|i| trace.start_candidates.get(i)) {
            // Camera 0 is the gauge: the same for every candidate.
            for (pose, camera) in start.poses.iter().zip(cameras).skip(1) {
                frustum(&mut lines, pose, camera, size, START);
                let c = v3(&camera_center(pose));
                out.labels
                    .push((c, format!("{}: {}", start.source, camera.name), START));
            }
        }
    }
    if out.extent.is_empty() {
        out.extent.push(Vec3::ZERO);
    }
    out.lines = Arc::new(lines);
    out
}

/// Camera centres of the iteration's samples as small crosses, heaviest last (drawn on top).
fn hypotheses(
    lines: &mut Vec<LineVertex>,
    pickables: &mut Vec<Pickable>,
    trace: &Trace,
    options: &Scene3dOptions,
    size: f64,
) -> usize {
    let Some(iteration) = trace.iterations.get(options.iteration) else {
        return 0;
    };
    let max_weight = iteration.samples.iter().map(|s| s.weight).fold(0.0, f64::max);
    let mut order: Vec<usize> = (0..iteration.samples.len()).collect();
    order.sort_by(|&a, &b| iteration.samples[a].weight.total_cmp(&iteration.samples[b].weight));
    for &i in &order {
        let sample = &iteration.samples[i];
        let t = weight_scale(sample.weight, max_weight);
        let color = viridis(t).gamma_multiply(0.35 + 0.65 * t as f32);
        for pose in sample.poses.iter().skip(1) {
            let c = v3(&camera_center(pose));
            cross(lines, c, size as f32, color);
            pickables.push(Pickable {
                position: c,
                selection: Selection::Sample {
                    iteration: options.iteration,
                    sample: i,
                },
            });
        }
    }
    iteration.samples.len()
}

/// The weighted-average volume's voxels above half of each joint's maximum.
fn voxels(lines: &mut Vec<LineVertex>, trace: &Trace, size: f64) {
    let Some(record) = trace.volumes.iter().find(|v| v.sample.is_none() && v.frame == 0) else {
        return;
    };
    for volume in &record.joints {
        let max = volume.values.iter().copied().fold(0f32, f32::max);
        if max <= 0.0 {
            continue;
        }
        let n = volume.n;
        let step = volume.side / (n.max(2) - 1) as f64;
        for a in 0..n {
            for b in 0..n {
                for c in 0..n {
                    let value = volume.values[(a * n + b) * n + c] / max;
                    if value < 0.5 {
                        continue;
                    }
                    let p = volume.corner + nalgebra::Vector3::new(a as f64, b as f64, c as f64) * step;
                    cross(lines, v3(&p), size as f32, inferno(value as f64));
                }
            }
        }
    }
}

/// Screen position of a world point, `None` behind the eye.
pub fn project(clip_from_world: &Mat4, rect: Rect, p: Vec3) -> Option<Pos2> {
    let clip = *clip_from_world * Vec4::new(p.x, p.y, p.z, 1.0);
    if clip.w <= 1e-6 {
        return None;
    }
    let ndc = clip.truncate() / clip.w;
    Some(Pos2::new(
        rect.left() + (ndc.x + 1.0) * 0.5 * rect.width(),
        rect.top() + (1.0 - ndc.y) * 0.5 * rect.height(),
    ))
}

/// Draws `scene` with `eye` (orbit: drag; pan: right-drag or shift-drag; zoom: scroll;
/// double-click: reset) and returns what was clicked.
pub fn view3d_ui(
    ui: &mut egui::Ui,
    id: egui::Id,
    scene: &Scene3d,
    eye: &mut Eye,
    gpu: bool,
    selected: Option<&Selection>,
) -> Option<Selection> {
    let rect = ui.available_rect_before_wrap();
    let response = ui.allocate_rect(rect, Sense::click_and_drag());
    if response.dragged_by(egui::PointerButton::Secondary)
        || (response.dragged_by(egui::PointerButton::Primary) && ui.input(|i| i.modifiers.shift))
    {
        eye.pan(response.drag_delta(), rect);
    } else if response.dragged_by(egui::PointerButton::Primary) {
        eye.orbit(response.drag_delta());
    }
    if response.hovered() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            eye.distance = (eye.distance * (-scroll * 0.002).exp()).clamp(1e-3, 1e4);
        }
    }
    if response.double_clicked() {
        *eye = Eye::fit(&scene.extent);
    }
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 0.0, Color32::from_rgb(18, 20, 24));
    let clip_from_world = eye.clip_from_world(rect.width() / rect.height().max(1.0));
    if gpu {
        painter.add(paint_callback(
            rect,
            LinesCallback {
                id,
                clip_from_world: clip_from_world.to_cols_array_2d(),
                vertices: scene.lines.clone(),
            },
        ));
    } else {
        painter.text(
            rect.center(),
            egui::Align2::CENTER_CENTER,
            "no wgpu renderer: the 3D view needs it",
            egui::FontId::proportional(14.0),
            Color32::LIGHT_RED,
        );
    }
    for (p, color, radius) in &scene.dots {
        if let Some(s) = project(&clip_from_world, rect, *p) {
            painter.circle_filled(s, *radius, *color);
        }
    }
    for (p, text, color) in &scene.labels {
        if let Some(s) = project(&clip_from_world, rect, *p) {
            painter.text(
                s + egui::vec2(4.0, -4.0),
                egui::Align2::LEFT_BOTTOM,
                text,
                egui::FontId::proportional(12.0),
                *color,
            );
        }
    }
    // Ring the selected object wherever it is now.
    if let Some(selected) = selected {
        for p in scene.pickables.iter().filter(|p| &p.selection == selected) {
            if let Some(s) = project(&clip_from_world, rect, p.position) {
                painter.circle_stroke(s, 7.0, egui::Stroke::new(2.0, Color32::WHITE));
            }
        }
    }
    let clicked = response.clicked().then(|| response.interact_pointer_pos()).flatten()?;
    scene
        .pickables
        .iter()
        .filter_map(|p| project(&clip_from_world, rect, p.position).map(|s| (s.distance(clicked), p)))
        .filter(|(d, _)| *d < 10.0)
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, p)| p.selection.clone())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::model::{analyse, RunSettings};
    use crate::scene::synthetic::{generate, SyntheticOptions};

    fn one_frame() -> crate::scene::Scene {
        generate(&SyntheticOptions {
            frames: 1,
            ..Default::default()
        })
        .expect("the default synthetic options are valid")
    }

    fn distance_to_line(p: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>) -> f64 {
        let d = (b - a).normalize();
        let v = p - a;
        (v - d * v.dot(&d)).norm()
    }

    #[test]
    fn noise_free_rays_meet_at_the_joint_and_reach_past_it() {
        let scene = one_frame();
        let poses = scene
            .camera_from_world
            .clone()
            .expect("synthetic scenes have ground truth");
        let frame = &scene.frames[0];
        let joints = frame.joints_world.expect("synthetic frames have exact joints");
        for joint in 0..crate::scene::JOINT_COUNT {
            let mut normalized: Vec<_> = frame.views.iter().map(|v| v[joint].map(|o| o.normalized)).collect();
            // A camera that did not detect the joint has no ray.
            normalized[1] = None;
            let target = joints[joint].expect("every synthetic joint exists");
            let rays = joint_rays(&poses, &normalized, Some(&target), 1.0);
            let detecting: Vec<usize> = (0..poses.len()).filter(|&k| normalized[k].is_some()).collect();
            assert_eq!(rays.iter().map(|r| r.0).collect::<Vec<_>>(), detecting);
            for (k, start, end) in rays {
                assert!((start - camera_center(&poses[k])).norm() < 1e-12);
                let off = distance_to_line(&target, &start, &end);
                assert!(off < 1e-9, "joint {joint}, camera {k}: {off}");
                let (to_joint, to_end) = ((target - start).norm(), (end - start).norm());
                assert!((to_end / to_joint - 1.25).abs() < 1e-9, "{to_end} against {to_joint}");
            }
        }
    }

    #[test]
    fn a_selected_joint_adds_one_segment_per_camera_and_camera_set() {
        let scene = one_frame();
        let analysis = analyse(&scene, &RunSettings::default(), None, &|| {});
        let methods = vec![Method::Ba, Method::PtPoints, Method::Calibrated];
        let options = Scene3dOptions {
            methods: methods.clone(),
            trace_method: Method::Pt,
            iteration: 0,
            show_hypotheses: false,
            show_voxels: false,
            show_skeletons: true,
            shown_start: None,
            rays: None,
        };
        let without = build_scene3d(&analysis, &scene.cameras, &options).lines.len();
        let joint = 9;
        let mut normalized: Vec<_> = scene.frames[0]
            .views
            .iter()
            .map(|v| v[joint].map(|o| o.normalized))
            .collect();
        normalized[2] = None;
        let with = build_scene3d(
            &analysis,
            &scene.cameras,
            &Scene3dOptions {
                rays: Some(JointRays {
                    joint: Some(joint),
                    normalized,
                }),
                ..options
            },
        )
        .lines
        .len();
        // The ground truth, ba and pt-points (calibrated is the ground truth's cameras, drawn
        // once), each from the cameras that detected the joint.
        let answered = methods
            .iter()
            .filter(|m| **m != Method::Calibrated)
            .filter(|m| analysis.run(**m).is_some_and(|r| r.estimate.is_ok()))
            .count();
        assert_eq!(answered, 2);
        let cameras = scene.cameras.len() - 1;
        assert_eq!(with - without, 2 * cameras * (1 + answered));
    }
}
