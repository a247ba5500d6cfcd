//! triscope: uncalibrated multi-view 3D human pose estimation by Probabilistic
//! Triangulation, its classical baselines, and the data they run on. The library holds no UI.

pub mod bench;
pub mod calibrate;
pub mod estimate;
pub mod eval;
pub mod geometry;
pub mod scene;
pub mod trace;
