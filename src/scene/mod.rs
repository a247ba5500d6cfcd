//! Scenes: cameras, per-view 2D joints over frames, and what is known about the truth.
//! A scene is what every estimator reads; it is built by a loader ([`io::dataset`]) or a
//! generator ([`synthetic`]).

pub mod heatmap;
pub mod io;
pub mod skeleton;
pub mod synthetic;

use nalgebra::{Isometry3, Point3, Vector2};
use serde::{Deserialize, Serialize};

use crate::geometry::Camera;
pub use skeleton::JOINT_COUNT;

/// One detected joint in one view.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    pub pixel: Vector2<f64>,
    /// Undistorted normalised coordinates (`K⁻¹` and undistortion applied).
    pub normalized: Vector2<f64>,
    pub confidence: f64,
}

impl Observation {
    /// `None` where the pixel cannot be undistorted.
    pub fn from_pixel(camera: &Camera, pixel: Vector2<f64>, confidence: f64) -> Option<Self> {
        Some(Self {
            pixel,
            normalized: camera.normalized_from_pixel(pixel)?,
            confidence,
        })
    }
}

/// The 17 joints of one view in one frame.
pub type View = [Option<Observation>; JOINT_COUNT];

/// 3D joints of one frame, world coordinates.
pub type Skeleton3 = [Option<Point3<f64>>; JOINT_COUNT];

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// The frame's number in its source (file names, synthetic index).
    pub number: i64,
    /// One view per camera, in camera order.
    pub views: Vec<View>,
    /// Reference 3D joints (world), when known.
    pub joints_world: Option<Skeleton3>,
}

/// Where a scene's reference 3D joints come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Reference3d {
    #[default]
    None,
    /// Exact, as generated.
    Exact,
    /// Triangulated from the 2D evidence with the ground-truth calibration.
    TriangulatedWithCalibration,
}

impl Reference3d {
    /// In words, for the CLI's headers.
    pub fn describe(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Exact => "exact (as generated)",
            Self::TriangulatedWithCalibration => "triangulated with the ground-truth calibration",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    pub name: String,
    pub cameras: Vec<Camera>,
    /// Ground-truth `camera_from_world` per camera (world units), when known.
    pub camera_from_world: Option<Vec<Isometry3<f64>>>,
    pub frames: Vec<Frame>,
    pub reference: Reference3d,
    /// Millimetres per world unit (1000 for metres).
    pub mm_per_unit: f64,
    /// Problems found while loading that did not stop it.
    pub warnings: Vec<String>,
    /// The detector's keypoint layout the 2D joints were read from (none for synthetic scenes).
    /// Where cameras mix layouts the scene's joints follow the one given here (the head joint
    /// means one point in every camera: see `io::dataset`).
    #[serde(default)]
    pub keypoints: Option<crate::scene::skeleton::SourceLayout>,
    /// Each camera's layout as its files were recognised (empty for synthetic scenes); a
    /// BODY_25B camera beside COCO-17 ones is BODY_25B here, though its head is read as theirs.
    #[serde(default)]
    pub camera_keypoints: Vec<crate::scene::skeleton::SourceLayout>,
    /// Each camera's section in the calibration file it was read from (`cam_01`, FreeMoCap's
    /// `cam_0`), so that an exported calibration names them alike; empty for synthetic scenes.
    #[serde(default)]
    pub calibration_sections: Vec<String>,
}

/// The largest distance between two of the points (a skeleton's extent: its body height when
/// standing); 0 for fewer than two.
pub fn largest_distance<'a>(points: impl Iterator<Item = &'a Point3<f64>>) -> f64 {
    let points: Vec<&Point3<f64>> = points.collect();
    let mut best: f64 = 0.0;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            best = best.max((*a - *b).norm());
        }
    }
    best
}

/// Confidence-weighted DLT of every joint seen by at least two of `views` (one per camera, in
/// the same order as `camera_from_world`); joints triangulated behind a camera are dropped.
pub fn triangulate_views(views: &[View], camera_from_world: &[Isometry3<f64>]) -> Skeleton3 {
    use crate::geometry::triangulate::{triangulate, RayObservation};
    std::array::from_fn(|j| {
        let rays: Vec<RayObservation> = views
            .iter()
            .zip(camera_from_world)
            .filter_map(|(v, p)| {
                v[j].map(|o| RayObservation {
                    camera_from_world: p,
                    normalized: o.normalized,
                    weight: o.confidence,
                })
            })
            .collect();
        triangulate(&rays).filter(|t| t.min_depth > 0.0).map(|t| t.point)
    })
}

impl Scene {
    /// Joints seen in both of two cameras in a frame.
    pub fn shared_joints(frame: &Frame, a: usize, b: usize) -> usize {
        frame.views[a]
            .iter()
            .zip(&frame.views[b])
            .filter(|(x, y)| x.is_some() && y.is_some())
            .count()
    }

    /// `range` clamped to the frames there are.
    fn clamped(&self, range: std::ops::Range<usize>) -> std::ops::Range<usize> {
        let end = range.end.min(self.frames.len());
        range.start.min(end)..end
    }

    /// A scene of frames `range` only (indices into `frames`, clamped): the cameras, truth and
    /// metadata copied, the other frames not.
    pub fn window(&self, range: std::ops::Range<usize>) -> Scene {
        Scene {
            name: self.name.clone(),
            cameras: self.cameras.clone(),
            camera_from_world: self.camera_from_world.clone(),
            frames: self.frames[self.clamped(range)].to_vec(),
            reference: self.reference,
            mm_per_unit: self.mm_per_unit,
            warnings: self.warnings.clone(),
            keypoints: self.keypoints,
            camera_keypoints: self.camera_keypoints.clone(),
            calibration_sections: self.calibration_sections.clone(),
        }
    }

    /// The cameras' keypoint layouts where they differ (each camera's, in camera order), or
    /// `None` where one layout serves them all.
    pub fn mixed_keypoints(&self) -> Option<&[crate::scene::skeleton::SourceLayout]> {
        let first = self.camera_keypoints.first()?;
        self.camera_keypoints
            .iter()
            .any(|l| l != first)
            .then_some(self.camera_keypoints.as_slice())
    }

    /// Keeps frames `range` (indices into `frames`, clamped).
    pub fn select_frames(&mut self, range: std::ops::Range<usize>) {
        let range = self.clamped(range);
        self.frames = self.frames.drain(range).collect();
    }

    /// Leaves out the ground-truth cameras and the 3D reference (which is theirs, or as
    /// generated): the scene as a recording without a calibration's extrinsics is, its
    /// intrinsics kept.
    pub fn forget_ground_truth(&mut self) {
        self.camera_from_world = None;
        self.reference = Reference3d::None;
        for frame in &mut self.frames {
            frame.joints_world = None;
        }
    }

    /// Keeps the first `count` cameras.
    pub fn keep_cameras(&mut self, count: usize) {
        self.cameras.truncate(count);
        if let Some(poses) = &mut self.camera_from_world {
            poses.truncate(count);
        }
        for frame in &mut self.frames {
            frame.views.truncate(count);
        }
    }
}
