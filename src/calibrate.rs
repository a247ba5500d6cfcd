//! `triscope calibrate`: cameras estimated from the person alone, given a metric scale and a
//! floor-aligned world, written as a Pose2Sim/Anipose calibration.
//!
//! **Scale.** Estimates are normalised (`‖t₁‖ = 1`). The metric scale comes from one of: a known
//! body height (head top to floor; the mean adult height 1.70 m ± 0.10 m by default), using that
//! the ankle joint sits at 0.039 × height above the floor (Winter's anthropometric table), so the
//! head-to-ankle distance is 0.961 × height, measured as the median over frames (where the head
//! joint is the ears' mean, as read from BODY_25 or COCO-17, 0.875 × height:
//! [`EAR_HEIGHT_FRACTION`]); a known distance between two camera centres; or the ground truth
//! when the dataset has it.
//!
//! **World.** z points up along the median ankle-to-head direction; the origin is on the floor
//! under the median ankle midpoint; x is camera 0's x axis made horizontal. Pose2Sim and
//! Anipose then triangulate in a z-up frame standing on the floor.
//!
//! **Uncertainty.** The clip is cut into disjoint windows (20 frames each, fewer in a clip under
//! 100 frames), each is
//! estimated alone, and per camera the root mean square over windows of the rotation angle and
//! centre distance to the whole clip's estimate is `s`; the whole clip's standard error is then
//! about `s / √W` for `W` windows, as if the windows' errors were independent and the clip's
//! estimate were their mean. It is measured, not modelled: it holds what the detections do from
//! window to window, which a Laplace covariance of the robust cost, treating every joint of every
//! frame as independent, would not.
//!
//! # Pitfalls
//! - The window spread cannot see an error every window shares (a bias of the detector against
//!   the marker system, say): the whole clip can be further from a ground truth than `s / √W`.
//! - The body-height scale assumes the subject stands for most of the clip; a sitting or
//!   crouching subject makes it short. Its uncertainty (± 6 % for ± 0.10 m) carries to every
//!   distance in the export.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::estimate::Method;
use crate::eval::{median, rms, run_methods, EvalOptions, Window};
use crate::geometry::{camera_center, Camera, Gauge};
use crate::scene::io::calibration::CalibratedCamera;
use crate::scene::skeleton::SourceLayout;
use crate::scene::{Scene, Skeleton3};

/// Frames per window of [`window_spread`] by default.
pub const SPREAD_WINDOW_FRAMES: usize = 20;

/// Frames per window for a clip of `frames`: 20, or fewer (at least 5) so that a short clip
/// still has five windows.
pub fn spread_window_frames(frames: usize) -> usize {
    (frames / 5).clamp(5, SPREAD_WINDOW_FRAMES)
}

/// How far the cameras of disjoint windows of a clip lie from the whole clip's estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct WindowSpread {
    pub frames_per_window: usize,
    /// Windows that gave an estimate (of all the clip's full windows).
    pub windows: usize,
    /// Per camera, root mean square over windows of the rotation angle to the clip's estimate,
    /// degrees (camera 0: 0).
    pub rotation_rms_deg: Vec<f64>,
    /// Per camera, root mean square over windows of the camera centre's distance to the clip's,
    /// normalised units (camera 0: 0).
    pub centre_rms: Vec<f64>,
}

impl WindowSpread {
    /// `s / √W`: the whole clip's standard error if the windows' errors were independent.
    pub fn standard_error(&self, rms: f64) -> f64 {
        rms / (self.windows as f64).sqrt()
    }
}

impl WindowSpread {
    /// What the figures are, for a reader of the output.
    pub fn describe(&self) -> String {
        format!(
            "the spread of {} windows of {} frames about the whole clip's cameras, / √{}",
            self.windows, self.frames_per_window, self.windows
        )
    }

    /// Per camera but the first, `"cam_02 ±1.48° ±82 mm"`: the standard errors of rotation and
    /// centre, the centre in millimetres at `metres_per_unit`.
    pub fn camera_cells(&self, cameras: &[Camera], metres_per_unit: f64) -> Vec<String> {
        cameras
            .iter()
            .enumerate()
            .skip(1)
            .filter(|(k, _)| *k < self.rotation_rms_deg.len())
            .map(|(k, c)| {
                format!(
                    "{} ±{:.2}° ±{:.0} mm",
                    c.name,
                    self.standard_error(self.rotation_rms_deg[k]),
                    self.standard_error(self.centre_rms[k]) * metres_per_unit * 1000.0
                )
            })
            .collect()
    }
}

/// Runs `method` with `options` (its seed and PT options; the methods and window are set here)
/// on each full window of `frames_per_window` frames of `scene` and measures its cameras
/// against `clip` (the whole clip's `camera_from_cam0`, normalised). `None` when fewer than two
/// windows give an estimate.
pub fn window_spread(
    scene: &Scene,
    options: &EvalOptions,
    method: Method,
    frames_per_window: usize,
    clip: &[Isometry3<f64>],
) -> Option<WindowSpread> {
    let n = frames_per_window.max(1);
    let mut options = options.clone();
    options.methods = vec![method];
    options.window = Window::Frames(n);
    options.trace_window = None;
    options.pt.record_sample_volumes = false;
    // Full windows only (each window's random stream is its index's, so a trailing partial one
    // changes no other).
    let full = scene.window(0..scene.frames.len() / n * n);
    let runs = run_methods(&full, &options, &|| {}).into_iter().next()?;
    let estimates: Vec<&[Isometry3<f64>]> = runs
        .iter()
        .filter_map(|w| w.result.as_ref().ok())
        .map(|e| e.camera_from_cam0.as_slice())
        .filter(|y| y.len() == clip.len())
        .collect();
    if estimates.len() < 2 {
        return None;
    }
    let (rotation_rms_deg, centre_rms) = (0..clip.len())
        .map(|k| {
            let angles = estimates
                .iter()
                .map(|y| y[k].rotation.angle_to(&clip[k].rotation).to_degrees());
            let centres = estimates
                .iter()
                .map(|y| (camera_center(&y[k]) - camera_center(&clip[k])).norm());
            (rms(angles), rms(centres))
        })
        .unzip();
    Some(WindowSpread {
        frames_per_window: n,
        windows: estimates.len(),
        rotation_rms_deg,
        centre_rms,
    })
}

/// Ankle height as a fraction of body height.
pub const ANKLE_HEIGHT_FRACTION: f64 = 0.039;
/// Height of the ears' mean, the head joint of BODY_25 and COCO-17, as a fraction of body
/// height, where BODY_25B's head joint is its head top (1). Measured on the demo, whose
/// BODY_25B detections hold both: triangulated with the ground-truth calibration, the ears'
/// mean lies 0.910 of the head top's distance above the ankles (medians over the 100 frames),
/// so 0.039 + 0.910 × (1 − 0.039). One subject: a few per cent either way.
pub const EAR_HEIGHT_FRACTION: f64 = 0.914;

/// The head joint's height above the ankles as a fraction of body height, for the layout the
/// joints were read from (synthetic scenes' head is the head top).
pub fn head_above_ankle_fraction(keypoints: Option<SourceLayout>) -> f64 {
    let head = if head_is_ears(keypoints) {
        EAR_HEIGHT_FRACTION
    } else {
        1.0
    };
    head - ANKLE_HEIGHT_FRACTION
}

/// Whether the layout's head joint is the ears' mean (BODY_25, COCO-17) rather than a head top.
fn head_is_ears(keypoints: Option<SourceLayout>) -> bool {
    keypoints.is_some_and(SourceLayout::head_is_ears)
}

/// Body height in normalised units from the median head-to-ankle distance.
fn body_height_units(head_ankle: &[f64], keypoints: Option<SourceLayout>) -> f64 {
    median(head_ankle) / head_above_ankle_fraction(keypoints)
}
/// Mean adult body height (metres) and its uncertainty, the default scale.
pub const DEFAULT_BODY_HEIGHT_M: f64 = 1.70;
pub const DEFAULT_BODY_HEIGHT_SD_M: f64 = 0.10;

#[derive(Clone, Debug, PartialEq)]
pub enum ScaleSource {
    /// Body height in metres, with its standard deviation.
    BodyHeight {
        metres: f64,
        sd: f64,
    },
    /// The distance in metres between the centres of cameras `a` and `b`.
    CameraDistance {
        a: usize,
        b: usize,
        metres: f64,
    },
    GroundTruth,
}

/// The standard deviation taken for a body height the user measured.
pub const MEASURED_BODY_HEIGHT_SD_M: f64 = 0.02;

impl ScaleSource {
    /// The default: the mean adult height, with its spread.
    pub fn average_adult() -> Self {
        Self::BodyHeight {
            metres: DEFAULT_BODY_HEIGHT_M,
            sd: DEFAULT_BODY_HEIGHT_SD_M,
        }
    }

    /// The subject's measured height.
    pub fn measured_height(metres: f64) -> Self {
        Self::BodyHeight {
            metres,
            sd: MEASURED_BODY_HEIGHT_SD_M,
        }
    }
}

/// Why a clip has no uncertainty (a line for the CLI and the file's comments).
pub fn spread_not_measured(frames: usize) -> String {
    format!(
        "not measured (fewer than two windows of {} frames gave an estimate)",
        spread_window_frames(frames)
    )
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrateError {
    #[error("no frame shows the head and both ankles triangulated; the body-height scale needs them")]
    NoBodyHeight,
    /// Cameras numbered from 1, as the user gave them.
    #[error("cameras {a} and {b}: the distance needs two different cameras of the dataset's 1 to {cameras}")]
    BadCameraPair { a: usize, b: usize, cameras: usize },
    #[error("the dataset has no ground-truth calibration to take the scale from")]
    NoGroundTruth,
    #[error("the scale must be positive and finite, got {0}")]
    BadScale(f64),
}

#[derive(Clone, Debug)]
pub struct Calibration {
    /// The cameras, their translations in [`Self::translation_unit`].
    pub cameras: Vec<CalibratedCamera>,
    /// The dataset's own length unit, so that the file drops in where its calibration was.
    pub translation_unit: TranslationUnit,
    /// Metres per normalised unit.
    pub metres_per_unit: f64,
    /// Relative uncertainty of the scale (0 when exact).
    pub relative_scale_sd: f64,
    pub scale_description: String,
    /// Camera-centre errors (mm) against the ground truth, in camera 0's frame, when known.
    pub centre_errors_mm: Option<Vec<f64>>,
    /// Per camera, how far its detections lie from the other cameras' epipolar lines under
    /// these cameras (median px over the clip, `eval::epipolar_medians_px`): the fit to the
    /// detections, known without ground truth.
    pub epipolar_medians_px: Vec<Option<f64>>,
}

/// The length unit of an exported calibration's translations.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TranslationUnit {
    /// Pose2Sim's and Anipose's.
    Metres,
    /// FreeMoCap's (its charuco square size is in mm).
    Millimetres,
}

impl TranslationUnit {
    /// The unit of `scene`'s own calibration: millimetres where a unit of it is one.
    pub fn of(scene: &Scene) -> Self {
        if scene.mm_per_unit == 1.0 {
            Self::Millimetres
        } else {
            Self::Metres
        }
    }

    pub fn per_metre(self) -> f64 {
        match self {
            Self::Metres => 1.0,
            Self::Millimetres => 1000.0,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Metres => "metres",
            Self::Millimetres => "millimetres",
        }
    }
}

fn ankle_mid(s: &Skeleton3) -> Option<Point3<f64>> {
    Some(Point3::from((s[3]?.coords + s[6]?.coords) / 2.0))
}

/// Builds the export from normalised cameras (`camera_from_cam0`) and joints of every frame.
pub fn calibration_from_estimate(
    scene: &Scene,
    camera_from_cam0: &[Isometry3<f64>],
    joints: &[Skeleton3],
    scale: &ScaleSource,
) -> Result<Calibration, CalibrateError> {
    let head_ankle: Vec<f64> = joints
        .iter()
        .filter_map(|s| Some((s[10]? - ankle_mid(s)?).norm()))
        .collect();
    let (metres_per_unit, relative_sd, description) = match scale {
        ScaleSource::BodyHeight { metres, sd } => {
            if head_ankle.is_empty() {
                return Err(CalibrateError::NoBodyHeight);
            }
            let height_units = body_height_units(&head_ankle, scene.keypoints);
            (
                metres / height_units,
                sd / metres,
                format!(
                    "body height {metres:.3} m ± {sd:.3} m (median {}-to-ankle over {})",
                    if head_is_ears(scene.keypoints) { "ears" } else { "head" },
                    crate::counted(head_ankle.len(), "frame")
                ),
            )
        }
        ScaleSource::CameraDistance { a, b, metres } => {
            let k = camera_from_cam0.len();
            if *a >= k || *b >= k || a == b {
                return Err(CalibrateError::BadCameraPair {
                    a: a + 1,
                    b: b + 1,
                    cameras: k,
                });
            }
            let d = (camera_center(&camera_from_cam0[*a]) - camera_center(&camera_from_cam0[*b])).norm();
            (
                metres / d,
                0.0,
                format!(
                    "distance {metres:.3} m between the centres of cameras {} and {}",
                    a + 1,
                    b + 1
                ),
            )
        }
        ScaleSource::GroundTruth => {
            let poses = scene.camera_from_world.as_ref().ok_or(CalibrateError::NoGroundTruth)?;
            let gauge = Gauge::from_poses(poses).map_err(|_| CalibrateError::NoGroundTruth)?;
            (
                gauge.scale * scene.mm_per_unit / 1000.0,
                0.0,
                "the ground-truth calibration's camera 1 distance".to_string(),
            )
        }
    };
    if !(metres_per_unit.is_finite() && metres_per_unit > 0.0) {
        return Err(CalibrateError::BadScale(metres_per_unit));
    }
    // Floor-aligned world: z up along the body, origin on the floor under the ankles.
    let ups: Vec<Vector3<f64>> = joints
        .iter()
        .filter_map(|s| Some((s[10]? - ankle_mid(s)?).normalize()))
        .collect();
    let up = if ups.is_empty() {
        -Vector3::y()
    } else {
        (ups.iter().sum::<Vector3<f64>>() / ups.len() as f64).normalize()
    };
    let ankles: Vec<Point3<f64>> = joints.iter().filter_map(ankle_mid).collect();
    let ankle = if ankles.is_empty() {
        Point3::origin()
    } else {
        let c = |i: usize| median(&ankles.iter().map(|p| p[i]).collect::<Vec<_>>());
        Point3::new(c(0), c(1), c(2))
    };
    let height_units = if head_ankle.is_empty() {
        0.0
    } else {
        body_height_units(&head_ankle, scene.keypoints)
    };
    let origin = ankle - up * (ANKLE_HEIGHT_FRACTION * height_units);
    let x = (Vector3::x() - up * up.x).normalize();
    let y = up.cross(&x);
    // cam0_from_world maps world axes (x, y, up) to camera 0 coordinates.
    let rotation =
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, up])));
    let translation_unit = TranslationUnit::of(scene);
    let file_per_unit = metres_per_unit * translation_unit.per_metre();
    let cam0_from_world = Isometry3::from_parts(Translation3::from(origin.coords * file_per_unit), rotation);
    let cameras: Vec<CalibratedCamera> = scene
        .cameras
        .iter()
        .zip(camera_from_cam0)
        .enumerate()
        .map(|(k, (camera, pose))| {
            let mut metric = *pose;
            metric.translation.vector *= file_per_unit;
            CalibratedCamera {
                // As the dataset's calibration named it, so that the file drops in for it.
                section: scene
                    .calibration_sections
                    .get(k)
                    .cloned()
                    .unwrap_or_else(|| format!("cam_{:02}", k + 1)),
                camera: camera.clone(),
                camera_from_world: Some(metric * cam0_from_world),
            }
        })
        .collect();
    let centre_errors_mm = scene.camera_from_world.as_ref().map(|truth| {
        let truth_cam0 = truth[0];
        camera_from_cam0
            .iter()
            .zip(truth)
            .map(|(estimate, t)| {
                let est = camera_center(estimate).coords * metres_per_unit;
                let gt = camera_center(&(t * truth_cam0.inverse())).coords * scene.mm_per_unit / 1000.0;
                (est - gt).norm() * 1000.0
            })
            .collect()
    });
    Ok(Calibration {
        cameras,
        translation_unit,
        metres_per_unit,
        relative_scale_sd: relative_sd,
        scale_description: description,
        centre_errors_mm,
        epipolar_medians_px: crate::eval::epipolar_medians_px(scene, camera_from_cam0),
    })
}

impl Calibration {
    /// "cam_01 6.7 px, cam_02 6.1 px, …": [`Self::epipolar_medians_px`] by camera name.
    pub fn epipolar_cells(&self, cameras: &[Camera]) -> Vec<String> {
        cameras
            .iter()
            .zip(&self.epipolar_medians_px)
            .map(|(c, m)| match m {
                Some(px) => format!("{} {px:.1} px", c.name),
                None => format!("{} –", c.name),
            })
            .collect()
    }
}

/// The comment lines an exported calibration starts with: what made it, from which frames, its
/// scale and, when measured, how far to trust each camera. TOML readers (Pose2Sim's, Anipose's)
/// skip comments, so the file stays a plain calibration.
pub fn export_comments(
    scene: &Scene,
    method: Method,
    options: &EvalOptions,
    calibration: &Calibration,
    spread: Option<&WindowSpread>,
) -> Vec<String> {
    let seed = options.seed;
    let frames = match (scene.frames.first(), scene.frames.last()) {
        (Some(a), Some(b)) if scene.frames.len() > 1 => {
            format!("frames {}–{} ({})", a.number, b.number, scene.frames.len())
        }
        (Some(a), _) => format!("frame {}", a.number),
        _ => "no frames".to_string(),
    };
    let from = if method.needs_ground_truth() {
        "Cameras made with the dataset's ground-truth calibration"
    } else {
        "Cameras estimated from the person alone"
    };
    let mut lines = vec![
        format!(
            "{from} by triscope {} ({}, seed {seed}) on {frames} of {}.",
            env!("CARGO_PKG_VERSION"),
            method.name(),
            scene.name
        ),
        format!(
            "Intrinsics as given; world z up along the body, origin on the floor under the ankles; translations in {}.",
            calibration.translation_unit.name()
        ),
        format!(
            "Scale: {}, giving {:.4} m per unit (±{:.1} %, carried by every distance).",
            calibration.scale_description,
            calibration.metres_per_unit,
            100.0 * calibration.relative_scale_sd
        ),
    ];
    // What makes the same cameras again, beside the method and the seed.
    if let Some(pt) = options.pt_of(method) {
        lines.insert(1, format!("PT: {}.", crate::eval::describe_pt(&pt, false)));
    }
    lines.push(format!(
        "Fit: each camera's detections lie a median {} from the other cameras' epipolar lines under these cameras.",
        calibration.epipolar_cells(&scene.cameras).join(", ")
    ));
    match spread {
        Some(spread) => {
            lines.push(format!("Uncertainty ({}):", spread.describe()));
            lines.extend(
                spread
                    .camera_cells(&scene.cameras, calibration.metres_per_unit)
                    .into_iter()
                    .map(|cell| format!("  {cell}")),
            );
        }
        None => lines.push(format!("Uncertainty: {}.", spread_not_measured(scene.frames.len()))),
    }
    lines
}
