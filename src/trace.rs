//! What a Probabilistic Triangulation run recorded: the only thing the debugger's views read.
//! Serialisable; showing a trace never re-runs anything.
//!
//! A trace file (`triscope eval --trace FILE`, the app's File → Export trace) is a JSON list of
//! `{"method": "pt" | "pt-points", "window": W, "trace": {…}}`; the app opens one over the
//! scene it was computed on (`triscope app --trace FILE`, File → Open trace).

use std::ops::Range;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Matrix4, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::estimate::probtri::likelihood::LikelihoodOptions;
use crate::estimate::probtri::PtOptions;
use crate::estimate::Method;
use crate::geometry::metrics::CameraError;
use crate::scene::{Scene, Skeleton3};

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
    /// The most likely sample drawn so far: of this iteration or of an earlier one.
    pub best: Vec<Isometry3<f64>>,
    #[serde(with = "non_finite")]
    pub best_log_likelihood: f64,
    /// Errors of the posterior mean and of the best sample against ground truth, per
    /// non-reference camera.
    pub mean_errors: Option<Vec<CameraError>>,
    pub best_errors: Option<Vec<CameraError>>,
}

impl IterationRecord {
    /// Each sample's poses with its normalised weight (what the 2D layouts of the samples take).
    pub fn weighted_poses(&self) -> Vec<(&[Isometry3<f64>], f64)> {
        self.samples.iter().map(|s| (s.poses.as_slice(), s.weight)).collect()
    }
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
    /// The run's answer: `map` or `posterior_mean`, as its options chose (`joints_algebraic`
    /// are triangulated with it).
    pub answer: Vec<Isometry3<f64>>,
    #[serde(with = "non_finite")]
    pub final_ess: f64,
    pub joints_algebraic: Vec<Skeleton3>,
    /// Soft-argmax of the weighted-average volumes (when the likelihood has heatmaps).
    pub joints_volume: Option<Vec<Skeleton3>>,
    pub volumes: Vec<VolumeRecord>,
    /// The likelihood the run scored with (kind, ε, cube, heatmaps), so that a shown trace's
    /// heatmaps and likelihood sweeps are the ones it used; `None` in files written before
    /// it was recorded.
    #[serde(default)]
    pub likelihood: Option<LikelihoodOptions>,
    /// How many of the window's (frame, camera) heatmaps the run scored with were the user's
    /// (`--heatmaps`); 0 when all were rendered from the keypoints or the likelihood reads none.
    #[serde(default)]
    pub users_heatmaps: usize,
    /// The starts the initial proposal's centre was chosen from (`--init search`: the person
    /// search's and the eight-point estimate; `--init uniform-ba`: the prior's best draws;
    /// `--init mixture-ba`: the eight-point estimate; then the alternatives to the best of those,
    /// or to each where all were masked, and then to the best of those), each after bundle
    /// adjustment, in the order they were found; empty for the other initialisations and in
    /// files written before they were recorded.
    #[serde(default)]
    pub start_candidates: Vec<StartCandidate>,
    /// The options the run was made with, so that a shown trace's settings are the run's;
    /// `None` in files written before they were recorded.
    #[serde(default)]
    pub options: Option<PtOptions>,
    /// The seed of the evaluation that made the run (`--seed`; each window and method draws from
    /// its own stream of it); `None` where `run_pt` was called with a generator of its own.
    #[serde(default)]
    pub seed: Option<u64>,
}

/// A start of the initial proposal, after bundle adjustment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StartCandidate {
    /// Where it came from: `search`, `eight-point` or `uniform prior`, or an alternative to the
    /// best of those (`mirror`, `camera N resected`, numbered from 1 as `cam_01` …; `estimate::probtri::ambiguity`).
    pub source: String,
    pub poses: Vec<Isometry3<f64>>,
    /// Under the run's likelihood (`−∞` where the hypothesis is masked: joints behind a
    /// camera).
    #[serde(with = "non_finite")]
    pub log_likelihood: f64,
}

/// One entry of a trace file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TraceEntry {
    /// `pt` or `pt-points`.
    pub method: String,
    /// Index of the window (of `triscope eval --window`) the trace is of.
    #[serde(default)]
    pub window: usize,
    pub trace: Trace,
}

#[derive(Debug, thiserror::Error)]
pub enum TraceFileError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: not a triscope trace file (a JSON list of {{method, window, trace}}): {source}")]
    Json { path: PathBuf, source: serde_json::Error },
    #[error("{path}: the file holds no trace")]
    Empty { path: PathBuf },
    #[error("{path}: entry {index}: `method` is {name:?}; traces are of pt or pt-points")]
    Method { path: PathBuf, index: usize, name: String },
    #[error("{path}: entry {index} ({method}): {problem}")]
    Invalid {
        path: PathBuf,
        index: usize,
        method: String,
        problem: String,
    },
}

/// Writes `entries` (method, window, trace) as a trace file, streamed (no copy in memory).
pub fn write_trace_file(path: &Path, entries: &[(Method, usize, &Trace)]) -> Result<(), TraceFileError> {
    #[derive(Serialize)]
    struct EntryRef<'a> {
        method: &'static str,
        window: usize,
        trace: &'a Trace,
    }
    let entries: Vec<EntryRef> = entries
        .iter()
        .map(|&(method, window, trace)| EntryRef {
            method: method.name(),
            window,
            trace,
        })
        .collect();
    let io = |source| TraceFileError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
    serde_json::to_writer(&mut file, &entries).map_err(|source| TraceFileError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    std::io::Write::flush(&mut file).map_err(io)
}

/// Reads a trace file; every entry is checked to be a consistent trace (see [`Trace::check`]).
pub fn read_trace_file(path: &Path) -> Result<Vec<(Method, TraceEntry)>, TraceFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| TraceFileError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_trace_file(path, &text)
}

/// [`read_trace_file`] on the file's text (`path` names it in errors).
pub fn parse_trace_file(path: &Path, text: &str) -> Result<Vec<(Method, TraceEntry)>, TraceFileError> {
    let entries: Vec<TraceEntry> = serde_json::from_str(text).map_err(|source| TraceFileError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    if entries.is_empty() {
        return Err(TraceFileError::Empty {
            path: path.to_path_buf(),
        });
    }
    entries
        .into_iter()
        .enumerate()
        .map(|(index, entry)| {
            let method = [Method::Pt, Method::PtPoints]
                .into_iter()
                .find(|m| m.name() == entry.method)
                .ok_or_else(|| TraceFileError::Method {
                    path: path.to_path_buf(),
                    index,
                    name: entry.method.clone(),
                })?;
            entry.trace.check().map_err(|problem| TraceFileError::Invalid {
                path: path.to_path_buf(),
                index,
                method: entry.method.clone(),
                problem,
            })?;
            Ok((method, entry))
        })
        .collect()
}

impl Trace {
    /// Checks that the trace is consistent with itself (every hypothesis has `cameras` poses,
    /// one skeleton per frame, volumes of frames and samples that exist), so that the views
    /// can index it without checking again.
    pub fn check(&self) -> Result<(), String> {
        let k = self.cameras;
        if k < 2 {
            return Err(format!("`cameras` is {k}; at least 2 are needed"));
        }
        if self.frames.is_empty() {
            return Err("`frames` is empty".into());
        }
        let poses = |what: &str, p: &[Isometry3<f64>]| -> Result<(), String> {
            if p.len() != k {
                return Err(format!("{what} has {} poses, `cameras` is {k}", p.len()));
            }
            Ok(())
        };
        poses("`posterior_mean`", &self.posterior_mean)?;
        poses("`map`", &self.map)?;
        poses("`answer`", &self.answer)?;
        if let Some(c) = &self.closed_form {
            poses("`closed_form`", c)?;
        }
        if self.iterations.is_empty() {
            return Err("`iterations` is empty".into());
        }
        if let Some((field, range, value)) = self.likelihood.as_ref().and_then(|l| l.out_of_range()) {
            return Err(format!("`likelihood.{field}` is {value}, must be {range}"));
        }
        for (i, it) in self.iterations.iter().enumerate() {
            poses(&format!("iteration {i}: `posterior_mean`"), &it.posterior_mean)?;
            poses(&format!("iteration {i}: `best`"), &it.best)?;
            for (s, sample) in it.samples.iter().enumerate() {
                poses(&format!("iteration {i}, sample {s}"), &sample.poses)?;
            }
            for (what, errors) in [("mean_errors", &it.mean_errors), ("best_errors", &it.best_errors)] {
                if errors.as_ref().is_some_and(|e| e.len() != k - 1) {
                    return Err(format!("iteration {i}: `{what}` is not one per camera but camera 0"));
                }
            }
        }
        let n = self.frames.len();
        if self.joints_algebraic.len() != n {
            return Err(format!(
                "`joints_algebraic` has {} skeletons for {n} frames",
                self.joints_algebraic.len()
            ));
        }
        if self.joints_volume.as_ref().is_some_and(|v| v.len() != n) {
            return Err(format!("`joints_volume` is not one skeleton per frame ({n})"));
        }
        for v in &self.volumes {
            if v.frame >= n {
                return Err(format!("a volume of frame {} of a {n}-frame window", v.frame));
            }
            if let Some((i, s)) = v.sample {
                if self.iterations.get(i).is_none_or(|it| s >= it.samples.len()) {
                    return Err(format!("a volume of sample {s} of iteration {i}, which does not exist"));
                }
            }
            for j in &v.joints {
                if j.values.len() != j.n * j.n * j.n || j.joint >= crate::scene::JOINT_COUNT {
                    return Err(format!("volume of joint {}: not n³ values", j.joint));
                }
            }
        }
        Ok(())
    }

    /// The scene frames (indices) the trace is of: its frame numbers must be consecutive
    /// frames of `scene`, which must have as many cameras.
    pub fn frames_in(&self, scene: &Scene) -> Result<Range<usize>, String> {
        if self.cameras != scene.cameras.len() {
            return Err(format!(
                "the trace has {} cameras, the scene ({}) {}",
                self.cameras,
                scene.name,
                scene.cameras.len()
            ));
        }
        let first = self.frames[0];
        let start = scene
            .frames
            .iter()
            .position(|f| f.number == first)
            .ok_or_else(|| format!("frame {first} is not in the scene ({})", scene.name))?;
        for (i, number) in self.frames.iter().enumerate() {
            if scene.frames.get(start + i).map(|f| f.number) != Some(*number) {
                return Err(format!(
                    "frames {}…{} are not consecutive frames of the scene ({})",
                    first,
                    self.frames[self.frames.len() - 1],
                    scene.name
                ));
            }
        }
        Ok(start..start + self.frames.len())
    }
}
