//! What a Probabilistic Triangulation run recorded: the only thing the debugger's views read.
//! Serialisable (`triscope eval --trace FILE` writes it as JSON); showing a trace never
//! re-runs anything.

use nalgebra::{Isometry3, Matrix3, Matrix4, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::geometry::metrics::CameraError;
use crate::scene::Skeleton3;

/// Serde for `f64` fields that may be infinite or NaN (a masked hypothesis has log-likelihood
/// `−∞`): JSON has no such numbers, so they are written as the strings `"-inf"`, `"inf"` and
/// `"NaN"`, and read back from them.
mod non_finite {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else if v.is_nan() {
            s.serialize_str("NaN")
        } else if *v > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Number {
        Finite(f64),
        Text(String),
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        match Number::deserialize(d)? {
            Number::Finite(v) => Ok(v),
            Number::Text(t) => match t.as_str() {
                "-inf" => Ok(f64::NEG_INFINITY),
                "inf" => Ok(f64::INFINITY),
                "NaN" => Ok(f64::NAN),
                other => Err(serde::de::Error::custom(format!(
                    "expected a number, \"inf\", \"-inf\" or \"NaN\", got {other:?}"
                ))),
            },
        }
    }
}

/// One sampled hypothesis: all K poses (`camera_from_cam0`, camera 0 = identity).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SampleRecord {
    pub poses: Vec<Isometry3<f64>>,
    #[serde(with = "non_finite")]
    pub log_likelihood: f64,
    /// Log density of the proposal the weights were computed against (the mixture of all
    /// iterations' proposals so far).
    #[serde(with = "non_finite")]
    pub log_proposal: f64,
    /// Normalised importance weight `π L / q̄` over all samples drawn up to its iteration.
    #[serde(with = "non_finite")]
    pub weight: f64,
    /// Weight in the refit of the next proposal (tempered likelihood within the batch; the
    /// elite indicator for `elite`).
    #[serde(with = "non_finite")]
    pub refit_weight: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IndependentCamera {
    pub acg_lambda: Matrix4<f64>,
    pub acg_eigenvalues: [f64; 4],
    pub t_mean: Vector3<f64>,
    pub t_scale: Matrix3<f64>,
}

/// The proposal an iteration drew from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum DistributionRecord {
    /// The initial mixture: `local_fraction` around the closed-form estimate, the rest from
    /// the broad prior.
    /// (`local` holds one component per scale.)
    Initial {
        local_fraction: f64,
        local: Vec<DistributionRecord>,
        broad: Vec<IndependentCamera>,
    },
    /// Independent ACG / Student-t per non-reference camera.
    Independent { cameras: Vec<IndependentCamera> },
    /// A joint Gaussian on the tangent space of all K−1 poses at `center`.
    Coupled {
        center: Vec<Isometry3<f64>>,
        covariance_eigenvalues: Vec<f64>,
    },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    pub index: usize,
    #[serde(with = "non_finite")]
    pub temperature: f64,
    /// Effective sample size of the importance weights (all samples so far).
    #[serde(with = "non_finite")]
    pub ess: f64,
    /// Effective sample size of the refit weights.
    #[serde(with = "non_finite")]
    pub refit_ess: f64,
    pub samples: Vec<SampleRecord>,
    pub distribution: DistributionRecord,
    /// Weighted posterior mean after this iteration (all samples so far, at T = 1).
    pub posterior_mean: Vec<Isometry3<f64>>,
    pub best: Vec<Isometry3<f64>>,
    #[serde(with = "non_finite")]
    pub best_log_likelihood: f64,
    /// Errors of the posterior mean and of the best sample against ground truth, per
    /// non-reference camera.
    pub mean_errors: Option<Vec<CameraError>>,
    pub best_errors: Option<Vec<CameraError>>,
}

/// An explicit 3D heatmap of one joint on a cube in camera 0's frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointVolume {
    pub joint: usize,
    /// Corner of the cube (smallest x, y, z) and its side, normalised units.
    pub corner: Point3<f64>,
    pub side: f64,
    /// Points per side; `values[(a · n + b) · n + c]` at `corner + side/(n−1) · (a, b, c)`.
    pub n: usize,
    pub values: Vec<f32>,
    pub soft_argmax: Point3<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VolumeRecord {
    /// Index of the frame in the window.
    pub frame: usize,
    /// `None` for the weighted average; `(iteration, sample)` for one hypothesis.
    pub sample: Option<(usize, usize)>,
    pub joints: Vec<JointVolume>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    pub frames: Vec<i64>,
    pub cameras: usize,
    /// Closed-form estimate the initial mixture was centred on, or why there was none.
    pub closed_form: Option<Vec<Isometry3<f64>>>,
    pub closed_form_note: Option<String>,
    pub iterations: Vec<IterationRecord>,
    pub posterior_mean: Vec<Isometry3<f64>>,
    /// The most likely hypothesis evaluated: the best sample or the initial proposal's centre.
    pub map: Vec<Isometry3<f64>>,
    #[serde(with = "non_finite")]
    pub final_ess: f64,
    pub joints_algebraic: Vec<Skeleton3>,
    /// Soft-argmax of the weighted-average volumes (when the likelihood has heatmaps).
    pub joints_volume: Option<Vec<Skeleton3>>,
    pub volumes: Vec<VolumeRecord>,
}
