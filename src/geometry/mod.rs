//! Pure multi-view geometry: cameras, triangulation, epipolar geometry, PnP, alignment and
//! metrics. No I/O and no UI. Written here rather than taken from a crate because no
//! maintained Rust crate offers confidence-weighted DLT, a seeded eight-point RANSAC and PnP
//! with the conventions this project needs (normalised coordinates, `target_from_source`).

pub mod align;
pub mod camera;
pub mod epipolar;
pub mod essential;
pub mod metrics;
pub mod pnp;
pub mod ransac;
pub mod triangulate;

pub use align::{umeyama, Gauge};
pub use camera::{camera_center, look_at, project, Camera, Distortion, Intrinsics};

/// An orthonormal basis `(b₁, b₂)` of the plane orthogonal to `t` (the tangent plane of the
/// unit sphere at `t / ‖t‖`), with `(t̂, b₁, b₂)` right-handed.
pub fn tangent_basis(t: &nalgebra::Vector3<f64>) -> (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>) {
    let n = t.normalize();
    let helper = if n.x.abs() < 0.9 {
        nalgebra::Vector3::x()
    } else {
        nalgebra::Vector3::y()
    };
    let b1 = n.cross(&helper).normalize();
    (b1, n.cross(&b1))
}

/// What can go wrong in the geometry.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    #[error("too few points: {got}, at least {needed} needed")]
    TooFewPoints { needed: usize, got: usize },
    #[error("at least 2 cameras are needed, got {0}")]
    TooFewCameras(usize),
    #[error("degenerate configuration: {0}")]
    Degenerate(&'static str),
}
