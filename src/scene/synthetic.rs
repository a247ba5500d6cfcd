//! Seeded synthetic scenes: camera rigs, motion, and 2D noise.
//!
//! Rigs (world: metres, z up, the subject near the origin):
//! - `h36m`: 4 cameras (by default) around the room, about 90° apart, 4–5 m from the subject,
//!   1.4–2.2 m high, 1000×1000 px, f ≈ 1150 px, mild radial distortion;
//! - `panoptic`: 5 cameras (by default, 2–8 sensible) spread over a dome of radius 3.5–4.2 m,
//!   elevations −5° to 35°, 1920×1080 px, f ≈ 1400–1600 px;
//! - `random`: cameras anywhere on a shell of radius 2.5–7 m at heights 0.3–3 m, focal lengths
//!   800–2000 px, random sizes.
//!
//! Motion: `walk` is a procedural walker on a circle of radius 0.8 m (legs and arms swing in
//! antiphase); `trc` replays the bundled Pose2Sim reference (balancing, 100 frames, played back
//! and forth), turned from its y-up axes to z-up and centred.
//!
//! Noise, per view and joint: Gaussian pixel noise of standard deviation `noise_px × U(0.5,
//! 1.5)`; with probability `outliers` the joint is moved 60–250 px away; with probability
//! `missing` it is dropped (and always when it projects outside the image); with probability
//! `swaps` a whole view swaps left and right. Confidence tracks the noise:
//! `c = U(0.85, 1) / (1 + (σ / 8 px)²)` for inliers, `U(0.1, 0.5)` for outliers.

use nalgebra::{Isometry3, Point3, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::io::trc::{parse_trc, Trc};
use super::skeleton::{LEFT_RIGHT_PAIRS, TRC_SOURCES};
use super::{Frame, Observation, Reference3d, Scene, Skeleton3, View, JOINT_COUNT};
use crate::geometry::{look_at, Camera, Distortion, Intrinsics};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum Preset {
    H36m,
    Panoptic,
    Random,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum Motion {
    Walk,
    Trc,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NoiseModel {
    pub noise_px: f64,
    pub outliers: f64,
    pub missing: f64,
    pub swaps: f64,
}

/// Each observation's Gaussian pixel noise is `noise_px` times a factor drawn uniformly from
/// this range (so confidence has noise to track).
const NOISE_SPREAD: std::ops::Range<f64> = 0.5..1.5;

impl NoiseModel {
    /// Gaussian pixel noise of about `noise_px` on every observation and a fraction `outliers`
    /// of gross outliers; nothing missing, nothing swapped.
    pub const fn pixels(noise_px: f64, outliers: f64) -> Self {
        Self {
            noise_px,
            outliers,
            missing: 0.0,
            swaps: 0.0,
        }
    }

    /// The mean of `1/σ²` (px⁻²) over the observations' noise levels: the Fisher information
    /// of a coordinate of an inlier, on average (infinite without noise).
    pub fn mean_precision_px2(&self) -> f64 {
        let (a, b) = (NOISE_SPREAD.start, NOISE_SPREAD.end);
        // E[1/u²] for u uniform on [a, b].
        (1.0 / a - 1.0 / b) / (b - a) / (self.noise_px * self.noise_px)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SyntheticOptions {
    pub preset: Preset,
    /// Number of cameras; the preset's default when `None`.
    pub cameras: Option<usize>,
    pub frames: usize,
    pub seed: u64,
    pub noise: NoiseModel,
    pub motion: Motion,
}

impl Default for SyntheticOptions {
    fn default() -> Self {
        Self {
            preset: Preset::H36m,
            cameras: None,
            frames: 50,
            seed: 0,
            noise: NoiseModel::default(),
            motion: Motion::Walk,
        }
    }
}

impl SyntheticOptions {
    /// The default rig and motion over `frames` frames, with [`NoiseModel::pixels`].
    pub fn noisy(frames: usize, noise_px: f64, outliers: f64) -> Self {
        Self {
            frames,
            noise: NoiseModel::pixels(noise_px, outliers),
            ..Self::default()
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SyntheticError {
    #[error("a synthetic scene needs at least 2 cameras, got {0}")]
    TooFewCameras(usize),
    #[error("a synthetic scene needs at least 1 frame")]
    NoFrames,
    #[error("noise parameter `{name}` = {value} is out of range ({range})")]
    BadParameter {
        name: &'static str,
        value: f64,
        range: &'static str,
    },
}

const BUNDLED_TRC: &str = include_str!("../../assets/pose2sim-balancing/reference/Balancing_for_IK.trc");

/// The bundled reference motion, parsed.
pub fn bundled_trc() -> Trc {
    parse_trc(
        std::path::Path::new("assets/pose2sim-balancing/reference/Balancing_for_IK.trc"),
        BUNDLED_TRC,
    )
    .expect("the bundled TRC is valid: it is parsed by a test")
}

/// Pose2Sim writes TRC with y up (OpenSim); this is the z-up world: `(x, y, z) = (Z, X, Y)`.
pub fn zup_from_trc(p: &Point3<f64>) -> Point3<f64> {
    Point3::new(p.z, p.x, p.y)
}

/// The 17 joints of every TRC row (file axes, metres); `None` where a source marker is blank.
pub fn trc_skeletons(trc: &Trc) -> Vec<Skeleton3> {
    let indices: Vec<Vec<Option<usize>>> = TRC_SOURCES
        .iter()
        .map(|names| names.iter().map(|n| trc.marker_index(n)).collect())
        .collect();
    trc.frames
        .iter()
        .map(|(_, markers)| {
            std::array::from_fn(|j| {
                let mut sum = Vector3::zeros();
                for index in &indices[j] {
                    sum += markers.get((*index)?)?.as_ref()?.coords;
                }
                Some(Point3::from(sum * trc.metres_per_unit / indices[j].len() as f64))
            })
        })
        .collect()
}

fn walk_skeleton(t: f64) -> Skeleton3 {
    let radius = 0.8;
    let speed = 1.0;
    let angle = speed / radius * t;
    let position = Vector3::new(radius * angle.cos(), radius * angle.sin(), 0.0);
    let forward = Vector3::new(-angle.sin(), angle.cos(), 0.0);
    let left = Vector3::z().cross(&forward);
    let up = Vector3::z();
    let phase = 2.0 * std::f64::consts::PI * 0.9 * t;
    let pelvis = position + up * (0.95 + 0.02 * (2.0 * phase).cos());
    let limb = |root: Vector3<f64>, upper: f64, lower: f64, swing: f64, bend: f64, out: f64| {
        let dir1 = (forward * swing.sin() - up * swing.cos() + left * out).normalize();
        let mid = root + dir1 * upper;
        let a = swing + bend;
        let dir2 = (forward * a.sin() - up * a.cos() + left * out).normalize();
        (mid, mid + dir2 * lower)
    };
    let l_hip = pelvis + left * 0.12;
    let r_hip = pelvis - left * 0.12;
    let knee_bend = |p: f64| -0.6 * (p + std::f64::consts::FRAC_PI_2).sin().max(0.0);
    let (l_knee, l_ankle) = limb(l_hip, 0.45, 0.43, 0.4 * phase.sin(), knee_bend(phase), 0.02);
    let (r_knee, r_ankle) = limb(
        r_hip,
        0.45,
        0.43,
        -0.4 * phase.sin(),
        knee_bend(phase + std::f64::consts::PI),
        -0.02,
    );
    let thorax = pelvis + up * 0.5 + forward * 0.03;
    let spine = (pelvis + thorax) / 2.0;
    let neck_nose = thorax + up * 0.13 + forward * 0.09;
    let head = thorax + up * 0.3 + forward * 0.02;
    let l_shoulder = thorax + left * 0.18;
    let r_shoulder = thorax - left * 0.18;
    let (l_elbow, l_wrist) = limb(l_shoulder, 0.29, 0.26, -0.35 * phase.sin(), 0.35, 0.15);
    let (r_elbow, r_wrist) = limb(r_shoulder, 0.29, 0.26, 0.35 * phase.sin(), 0.35, -0.15);
    let joints = [
        pelvis, r_hip, r_knee, r_ankle, l_hip, l_knee, l_ankle, spine, thorax, neck_nose, head, l_shoulder, l_elbow,
        l_wrist, r_shoulder, r_elbow, r_wrist,
    ];
    joints.map(|p| Some(Point3::from(p)))
}

fn motion(options: &SyntheticOptions) -> Vec<Skeleton3> {
    match options.motion {
        Motion::Walk => (0..options.frames).map(|f| walk_skeleton(f as f64 / 50.0)).collect(),
        Motion::Trc => {
            let source: Vec<Skeleton3> = trc_skeletons(&bundled_trc())
                .iter()
                .map(|s| s.map(|p| p.map(|p| zup_from_trc(&p))))
                .collect();
            let points: Vec<Point3<f64>> = source.iter().flat_map(|s| s.iter().flatten().copied()).collect();
            let mean = points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / points.len().max(1) as f64;
            let floor = points.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
            let shift = Vector3::new(-mean.x, -mean.y, -floor);
            let n = source.len();
            (0..options.frames)
                .map(|f| {
                    // Play back and forth so any number of frames is continuous motion.
                    let period = 2 * (n - 1).max(1);
                    let k = f % period;
                    let i = if k < n { k } else { period - k };
                    source[i].map(|p| p.map(|p| p + shift))
                })
                .collect()
        }
    }
}

fn rig(options: &SyntheticOptions, rng: &mut ChaCha8Rng) -> (Vec<Camera>, Vec<Isometry3<f64>>) {
    let count = options.cameras.unwrap_or(match options.preset {
        Preset::H36m => 4,
        Preset::Panoptic => 5,
        Preset::Random => 4,
    });
    let mut cameras = Vec::with_capacity(count);
    let mut poses = Vec::with_capacity(count);
    let start = rng.random_range(0.0..std::f64::consts::TAU);
    for k in 0..count {
        let spacing = std::f64::consts::TAU / count as f64;
        let (azimuth, distance, height, size, focal, k1) = match options.preset {
            Preset::H36m => (
                start + spacing * k as f64 + rng.random_range(-0.15..0.15),
                rng.random_range(4.0..5.0),
                rng.random_range(1.4..2.2),
                [1000.0, 1000.0],
                1150.0 + rng.random_range(-5.0..5.0),
                rng.random_range(-0.05..0.05),
            ),
            Preset::Panoptic => {
                let radius: f64 = rng.random_range(3.5..4.2);
                let elevation: f64 = rng.random_range(-5f64..35.0).to_radians();
                (
                    start + spacing * k as f64 + rng.random_range(-0.3..0.3),
                    radius * elevation.cos(),
                    1.0 + radius * elevation.sin(),
                    [1920.0, 1080.0],
                    rng.random_range(1400.0..1600.0),
                    0.0,
                )
            }
            Preset::Random => (
                rng.random_range(0.0..std::f64::consts::TAU),
                rng.random_range(2.5..7.0),
                rng.random_range(0.3..3.0),
                [[1000.0, 1000.0], [1920.0, 1080.0], [1088.0, 1920.0], [1280.0, 720.0]][rng.random_range(0..4)],
                rng.random_range(800.0..2000.0),
                rng.random_range(-0.1..0.1),
            ),
        };
        let center = Point3::new(distance * azimuth.cos(), distance * azimuth.sin(), height);
        let target = Point3::new(
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(0.8..1.1),
        );
        poses.push(look_at(center, target, Vector3::z()));
        cameras.push(Camera {
            name: format!("cam{:02}", k + 1),
            image_size: size,
            intrinsics: Intrinsics {
                fx: focal,
                fy: focal * rng.random_range(0.998..1.002),
                cx: size[0] / 2.0 + rng.random_range(-4.0..4.0),
                cy: size[1] / 2.0 + rng.random_range(-4.0..4.0),
                skew: 0.0,
            },
            distortion: Distortion {
                k1,
                k2: 0.0,
                p1: 0.0,
                p2: 0.0,
            },
        });
    }
    (cameras, poses)
}

fn observe(
    camera: &Camera,
    pose: &Isometry3<f64>,
    skeleton: &Skeleton3,
    noise: &NoiseModel,
    rng: &mut ChaCha8Rng,
) -> View {
    let mut view: View = [None; JOINT_COUNT];
    let [w, h] = camera.image_size;
    for (j, joint) in skeleton.iter().enumerate() {
        // Draw every random number whether or not it is used, so one joint's fate does not
        // shift the others' noise.
        let u_missing: f64 = rng.random();
        let u_outlier: f64 = rng.random();
        let sigma = noise.noise_px * rng.random_range(NOISE_SPREAD);
        let gauss = Vector2::new(
            rng.sample::<f64, _>(StandardNormal),
            rng.sample::<f64, _>(StandardNormal),
        );
        let jump = rng.random_range(60.0..250.0);
        let direction: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let confidence_inlier = rng.random_range(0.85..1.0) / (1.0 + (sigma / 8.0).powi(2));
        let confidence_outlier = rng.random_range(0.1..0.5);
        let Some(point) = joint else { continue };
        let Some(pixel) = camera.project_to_pixel(pose, point) else {
            continue;
        };
        if u_missing < noise.missing {
            continue;
        }
        let (pixel, confidence) = if u_outlier < noise.outliers {
            (
                pixel + Vector2::new(direction.cos(), direction.sin()) * jump,
                confidence_outlier,
            )
        } else {
            (pixel + gauss * sigma, confidence_inlier)
        };
        if !(pixel.x >= 0.0 && pixel.y >= 0.0 && pixel.x < w && pixel.y < h) {
            continue;
        }
        view[j] = Observation::from_pixel(camera, pixel, confidence);
    }
    let swap: f64 = rng.random();
    if swap < noise.swaps {
        for &(a, b) in &LEFT_RIGHT_PAIRS {
            view.swap(a, b);
        }
    }
    view
}

/// Generates a synthetic scene; the same options give the same scene.
pub fn generate(options: &SyntheticOptions) -> Result<Scene, SyntheticError> {
    let n = &options.noise;
    for (name, value) in [("outliers", n.outliers), ("missing", n.missing), ("swaps", n.swaps)] {
        if !(0.0..=1.0).contains(&value) {
            return Err(SyntheticError::BadParameter {
                name,
                value,
                range: "0 to 1",
            });
        }
    }
    if !(n.noise_px >= 0.0 && n.noise_px.is_finite()) {
        return Err(SyntheticError::BadParameter {
            name: "noise_px",
            value: n.noise_px,
            range: "≥ 0",
        });
    }
    if options.frames == 0 {
        return Err(SyntheticError::NoFrames);
    }
    let mut rig_rng = ChaCha8Rng::seed_from_u64(options.seed);
    let (cameras, poses) = rig(options, &mut rig_rng);
    if cameras.len() < 2 {
        return Err(SyntheticError::TooFewCameras(cameras.len()));
    }
    let skeletons = motion(options);
    let mut noise_rng = ChaCha8Rng::seed_from_u64(options.seed);
    noise_rng.set_stream(1);
    let frames = skeletons
        .iter()
        .enumerate()
        .map(|(f, skeleton)| Frame {
            number: f as i64,
            views: cameras
                .iter()
                .zip(&poses)
                .map(|(c, p)| observe(c, p, skeleton, &options.noise, &mut noise_rng))
                .collect(),
            joints_world: Some(*skeleton),
        })
        .collect();
    let preset = match options.preset {
        Preset::H36m => "h36m",
        Preset::Panoptic => "panoptic",
        Preset::Random => "random",
    };
    Ok(Scene {
        name: format!("synthetic-{preset}"),
        cameras,
        camera_from_world: Some(poses),
        frames,
        reference: Reference3d::Exact,
        mm_per_unit: 1000.0,
        warnings: Vec::new(),
        keypoints: None,
        camera_keypoints: Vec::new(),
        calibration_sections: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_scene_and_different_seed_differs() {
        let options = SyntheticOptions {
            noise: NoiseModel {
                noise_px: 3.0,
                outliers: 0.1,
                missing: 0.1,
                swaps: 0.05,
            },
            frames: 5,
            ..Default::default()
        };
        let a = generate(&options).unwrap();
        let b = generate(&options).unwrap();
        assert_eq!(a, b);
        let c = generate(&SyntheticOptions { seed: 1, ..options }).unwrap();
        assert_ne!(a.camera_from_world, c.camera_from_world);
    }

    #[test]
    fn a_window_is_the_scene_cut_to_its_frames() {
        let scene = generate(&SyntheticOptions {
            frames: 6,
            ..Default::default()
        })
        .unwrap();
        let mut cut = scene.clone();
        cut.select_frames(2..4);
        assert_eq!(scene.window(2..4), cut);
        assert_eq!(scene.window(2..4).frames[0].number, scene.frames[2].number);
        // Clamped like select_frames.
        assert_eq!(scene.window(5..40).frames.len(), 1);
        assert!(scene.window(9..12).frames.is_empty());
    }

    #[test]
    fn noise_free_observations_are_exact_projections() {
        for preset in [Preset::H36m, Preset::Panoptic, Preset::Random] {
            let scene = generate(&SyntheticOptions {
                preset,
                frames: 3,
                ..Default::default()
            })
            .unwrap();
            let poses = scene.camera_from_world.as_ref().unwrap();
            let mut seen = 0;
            for frame in &scene.frames {
                let joints = frame.joints_world.as_ref().unwrap();
                for ((view, pose), camera) in frame.views.iter().zip(poses).zip(&scene.cameras) {
                    for (obs, joint) in view.iter().zip(joints) {
                        if let (Some(o), Some(p)) = (obs, joint) {
                            let n = crate::geometry::project(pose, p).unwrap();
                            assert!((o.normalized - n).norm() < 1e-9);
                            assert!((camera.pixel_from_normalized(n) - o.pixel).norm() < 1e-6);
                            seen += 1;
                        }
                    }
                }
            }
            assert!(seen > 3 * 17 * 2, "{preset:?}: most joints visible, saw {seen}");
        }
    }

    #[test]
    fn walking_skeleton_keeps_bone_lengths() {
        let a = walk_skeleton(0.0);
        let b = walk_skeleton(0.77);
        for &(i, j) in &crate::scene::skeleton::BONES {
            let la = (a[i].unwrap() - a[j].unwrap()).norm();
            let lb = (b[i].unwrap() - b[j].unwrap()).norm();
            assert!((la - lb).abs() < 0.02, "bone {i}-{j}: {la} vs {lb}");
        }
        assert!(a[3].unwrap().z < 0.2 && a[10].unwrap().z > 1.5);
    }

    #[test]
    fn bundled_trc_maps_to_an_upright_skeleton() {
        let trc = bundled_trc();
        assert_eq!(trc.frames.len(), 100);
        let s = trc_skeletons(&trc);
        let head = zup_from_trc(&s[0][10].unwrap());
        let ankle = zup_from_trc(&s[0][3].unwrap());
        assert!(head.z - ankle.z > 1.3, "head {head:?} above ankle {ankle:?}");
    }
}
