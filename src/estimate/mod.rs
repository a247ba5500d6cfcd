//! Estimators. Each takes a window of frames (cameras are static over it) in normalised
//! coordinates and returns the cameras in the normalised gauge (camera 0 = world,
//! `‖t₁‖ = 1`) and the 3D joints of every frame of the window in that gauge.

pub mod baselines;
pub mod bundle;
pub mod probtri;

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::geometry::GeometryError;
use crate::scene::Skeleton3;

pub use baselines::{run_baseline, BaselineOptions};

/// What a method found for one window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// `camera_from_cam0` per camera, normalised gauge.
    pub camera_from_cam0: Vec<Isometry3<f64>>,
    /// 3D joints per frame of the window, normalised gauge.
    pub joints: Vec<Skeleton3>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
pub enum Method {
    /// Ground-truth cameras and confidence-weighted DLT: the upper bound.
    Calibrated,
    /// Eight-point RANSAC on cameras 0–1, triangulation, PnP for the others.
    Ransac8,
    /// Bundle adjustment from the identity (the paper's "BA").
    Ba,
    /// Bundle adjustment from `ransac8`.
    BaRansac,
    /// Bundle adjustment from the ground truth: the best the 2D evidence allows.
    BaGt,
    /// Probabilistic Triangulation (product-form heatmap likelihood by default).
    Pt,
    /// Probabilistic Triangulation with the point likelihood.
    PtPoints,
}

impl Method {
    /// Every method, in the order of their random streams ([`Method::stream`]).
    pub const ALL: [Method; 7] = [
        Self::Calibrated,
        Self::Ransac8,
        Self::Ba,
        Self::BaRansac,
        Self::BaGt,
        Self::Pt,
        Self::PtPoints,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Self::Calibrated => "calibrated",
            Self::Ransac8 => "ransac8",
            Self::Ba => "ba",
            Self::BaRansac => "ba-ransac",
            Self::BaGt => "ba-gt",
            Self::Pt => "pt",
            Self::PtPoints => "pt-points",
        }
    }

    /// The random stream of this method's runs: its place in [`Method::ALL`], so that a
    /// method's result does not depend on which others are evaluated with it.
    pub fn stream(self) -> u64 {
        Self::ALL.iter().position(|&m| m == self).map_or(0, |i| i as u64)
    }

    pub fn needs_ground_truth(self) -> bool {
        matches!(self, Self::Calibrated | Self::BaGt)
    }
}

/// "s" after a count other than one.
pub(crate) fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EstimateError {
    #[error("{method} needs ground-truth cameras, and this scene has none")]
    NeedsGroundTruth { method: &'static str },
    #[error("the first two cameras share {got} joint{} in this window; the eight-point algorithm needs 8", plural(*.got))]
    TooFewCorrespondences { got: usize },
    /// `camera` is an index (0 = the first); the message numbers cameras from 1, as the
    /// datasets' `cam_01` … do.
    #[error("camera {}: {source}", .camera + 1)]
    Camera { camera: usize, source: GeometryError },
    #[error(
        "too little evidence: at most {got} joint{} {} seen in two views in any frame, {needed} needed",
        plural(*.got),
        if *.got == 1 { "is" } else { "are" }
    )]
    TooLittleEvidence { got: usize, needed: usize },
    #[error("every sampled hypothesis put the person behind a camera")]
    NoValidHypothesis,
    #[error("{0}")]
    Geometry(#[from] GeometryError),
    /// The evaluation this run belonged to was cancelled before it started.
    #[error("not run: the evaluation was cancelled")]
    Cancelled,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cameras_error_numbers_it_from_one_as_the_datasets_do() {
        let e = EstimateError::Camera {
            camera: 2,
            source: GeometryError::TooFewPoints { needed: 6, got: 4 },
        };
        assert_eq!(e.to_string(), "camera 3: too few points: 4, at least 6 needed");
    }
}
