//! triscope: uncalibrated multi-view 3D human pose estimation by Probabilistic
//! Triangulation, its classical baselines, and the data they run on. The estimator, the scenes
//! and the evaluation hold no UI; the desktop app lives in [`app`] (feature `gui`).

pub mod analysis;
#[cfg(feature = "gui")]
pub mod app;
pub mod bench;
pub mod calibrate;
pub mod estimate;
pub mod eval;
pub mod geometry;
pub mod scene;
pub mod trace;
