//! Analyses the debugger shows beside a trace, computed here so that they can be tested without
//! a UI: a 2D embedding of an iteration's samples, and the likelihood along a one-parameter
//! sweep of one camera's rotation.
//!
//! Embedding: each hypothesis is the tangent vector `(log(R_k R̄_kᵀ), c_k − c̄_k)` of its
//! non-reference cameras about the posterior mean (rotation vector in radians, centre in
//! normalised units), stacked; the 2D coordinates are its projection on the two leading
//! principal axes of the weighted cloud.
//!
//! t-SNE (the paper's Figure 4 shows its samples this way): exact t-SNE (van der Maaten and
//! Hinton 2008) of the same tangent vectors. `P` from Gaussian affinities whose bandwidth per
//! sample gives the chosen perplexity (bisection on the entropy), symmetrised; `Q` from a
//! Student t with one degree of freedom in 2D; gradient descent on KL(P‖Q) with momentum,
//! per-coordinate gains and early exaggeration, started from the PCA coordinates scaled to a
//! standard deviation of 10⁻⁴. No random start and a fixed summation order, so the same samples
//! give the same picture bit for bit, whatever the thread count; that is why this is written
//! here rather than taken from the `bhtsne` crate, which starts from an unseeded random map and
//! sums in parallel. Exact t-SNE costs O(N²) per step: three runs of `triscope bench --repeats 9`
//! measured 89–117 ms for 256 samples and 1.15–1.26 s for 1024 (2 threads), so the app computes
//! it off the UI thread.
//!
//! Sweep: camera `k` is turned by `θ` about an axis of its own frame, keeping its centre
//! (`R' = R(axis, θ) · R`, `t' = −R' c`), or its translation direction is turned by `θ` about
//! one of the two axes perpendicular to it (`t' = R(u, θ) · t`, `R` and `‖t‖` kept), and every
//! likelihood is evaluated on the same evidence. Curves are shifted so that each one's maximum is 0, since only their shapes
//! compare across likelihoods.
//!
//! Sample volume: the explicit 3D heatmap of any recorded hypothesis on the first frame of its
//! window, by the estimator's own readout (`volume::average_volume`, one hypothesis of weight 1)
//! on the trace's common grid (cubes centred at the answer's joints); for an iteration's best
//! sample it is, bit for bit, the volume that `--record-volumes` records.
//!
//! Pitfalls: t-SNE keeps neighbourhoods, not distances: clusters (modes, such as the
//! depth-reversed mirror) are real, but their sizes and the gaps between them are not, so a
//! contracting cloud is read on the PCA, not on t-SNE. The rotation log is taken of `R_k R̄_kᵀ`, not of `R_k − R̄_k`, so that samples near
//! ±180° stay near each other only when they are; a sweep through the ground truth needs the
//! truth in the estimate's gauge (camera 0 = identity, ‖t₁‖ = 1).

use nalgebra::{DMatrix, Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rayon::prelude::*;

use crate::estimate::probtri::likelihood::{log_likelihoods, Evidence, LikelihoodKind, LikelihoodOptions};
use crate::estimate::probtri::volume::average_volume;
use crate::estimate::probtri::PtOptions;
use crate::geometry::camera_center;
use crate::geometry::Camera;
use crate::scene::heatmap::Heatmaps;
use crate::scene::Frame;
use crate::trace::{Trace, VolumeRecord};

/// Tangent coordinates of one hypothesis about `center` (cameras 1..K).
fn tangent(poses: &[Isometry3<f64>], center: &[Isometry3<f64>]) -> Vec<f64> {
    let mut v = Vec::with_capacity(6 * poses.len().saturating_sub(1));
    for (p, c) in poses.iter().zip(center).skip(1) {
        let r = (p.rotation * c.rotation.inverse()).scaled_axis();
        let d = camera_center(p) - camera_center(c);
        v.extend([r.x, r.y, r.z, d.x, d.y, d.z]);
    }
    v
}

/// Weighted PCA of hypotheses about `center`: 2D coordinates per sample (same order) and the
/// share of the weighted variance each of the two axes explains.
pub fn embed_samples(samples: &[(&[Isometry3<f64>], f64)], center: &[Isometry3<f64>]) -> (Vec<[f64; 2]>, [f64; 2]) {
    let rows: Vec<Vec<f64>> = samples.iter().map(|(p, _)| tangent(p, center)).collect();
    let dim = rows.first().map_or(0, Vec::len);
    if rows.len() < 2 || dim == 0 {
        return (vec![[0.0, 0.0]; rows.len()], [0.0, 0.0]);
    }
    let total_weight: f64 = samples.iter().map(|(_, w)| w.max(0.0)).sum();
    // Uniform weights when all are zero (e.g. the first iteration of a degenerate run).
    let weight = |i: usize| {
        if total_weight > 0.0 {
            samples[i].1.max(0.0) / total_weight
        } else {
            1.0 / samples.len() as f64
        }
    };
    let mut mean = vec![0.0; dim];
    for (i, r) in rows.iter().enumerate() {
        mean.iter_mut().zip(r).for_each(|(m, x)| *m += weight(i) * x);
    }
    // Rows scaled by √w so that AᵀA is the weighted covariance.
    let a = DMatrix::from_fn(rows.len(), dim, |i, j| weight(i).sqrt() * (rows[i][j] - mean[j]));
    let svd = a.svd(false, true);
    let Some(v_t) = svd.v_t else {
        return (vec![[0.0, 0.0]; rows.len()], [0.0, 0.0]);
    };
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
    let variance: f64 = svd.singular_values.iter().map(|s| s * s).sum();
    let axis = |n: usize| order.get(n).map(|&i| v_t.row(i).transpose());
    let (Some(a0), Some(a1)) = (axis(0), axis(1).or_else(|| axis(0).map(|a| a * 0.0))) else {
        return (vec![[0.0, 0.0]; rows.len()], [0.0, 0.0]);
    };
    let coords = rows
        .iter()
        .map(|r| {
            let centred: Vec<f64> = r.iter().zip(&mean).map(|(x, m)| x - m).collect();
            let dot = |axis: &nalgebra::DVector<f64>| centred.iter().zip(axis.iter()).map(|(x, a)| x * a).sum::<f64>();
            [dot(&a0), dot(&a1)]
        })
        .collect();
    let share = |n: usize| {
        order.get(n).map_or(0.0, |&i| {
            svd.singular_values[i].powi(2) / variance.max(f64::MIN_POSITIVE)
        })
    };
    (coords, [share(0), share(1)])
}

/// Settings of [`tsne_samples`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TsneOptions {
    /// Effective number of neighbours; clamped to `(N − 1) / 3`.
    pub perplexity: f64,
    pub iterations: usize,
    /// Iterations with `P` multiplied by [`TsneOptions::exaggeration`].
    pub exaggeration_iterations: usize,
    pub exaggeration: f64,
}

impl Default for TsneOptions {
    fn default() -> Self {
        Self {
            perplexity: 30.0,
            iterations: 750,
            exaggeration_iterations: 250,
            exaggeration: 12.0,
        }
    }
}

/// Row `i` of the conditional affinities `P(j|i)` for squared distances `d2` (the entry `i`
/// itself ignored), with the bandwidth that makes the row's perplexity `perplexity`.
fn affinity_row(d2: &[f64], i: usize, perplexity: f64) -> Vec<f64> {
    let target = perplexity.ln();
    let (mut beta, mut lo, mut hi) = (1.0, 0.0, f64::INFINITY);
    // Distances relative to the nearest neighbour keep exp() from underflowing.
    let nearest = d2
        .iter()
        .enumerate()
        .filter(|&(j, _)| j != i)
        .map(|(_, &d)| d)
        .fold(f64::INFINITY, f64::min);
    let mut row = vec![0.0; d2.len()];
    for _ in 0..200 {
        let mut sum = 0.0;
        let mut weighted = 0.0;
        for (j, (&d, p)) in d2.iter().zip(row.iter_mut()).enumerate() {
            *p = if j == i { 0.0 } else { (-(d - nearest) * beta).exp() };
            sum += *p;
            weighted += *p * (d - nearest);
        }
        // Entropy of the normalised row: ln Σ + β E[d].
        let entropy = sum.ln() + beta * weighted / sum;
        let converged = (entropy - target).abs() < 1e-10;
        row.iter_mut().for_each(|p| *p /= sum);
        if converged {
            break;
        }
        if entropy > target {
            lo = beta;
            beta = if hi.is_finite() { (beta + hi) / 2.0 } else { beta * 2.0 };
        } else {
            hi = beta;
            beta = (beta + lo) / 2.0;
        }
    }
    row
}

/// Exact t-SNE of hypotheses about `center` (module docs): 2D coordinates per sample, same
/// order. Deterministic: no random start.
pub fn tsne_samples(
    samples: &[(&[Isometry3<f64>], f64)],
    center: &[Isometry3<f64>],
    options: &TsneOptions,
) -> Vec<[f64; 2]> {
    tsne_samples_until(samples, center, options, &|| false).expect("never stopped")
}

/// [`tsne_samples`], giving up (`None`) as soon as `stop` says so (checked every step): the app
/// drops a t-SNE nobody will look at any more.
pub fn tsne_samples_until(
    samples: &[(&[Isometry3<f64>], f64)],
    center: &[Isometry3<f64>],
    options: &TsneOptions,
    stop: &(dyn Fn() -> bool + Sync),
) -> Option<Vec<[f64; 2]>> {
    let n = samples.len();
    let rows: Vec<Vec<f64>> = samples.iter().map(|(p, _)| tangent(p, center)).collect();
    if n < 4 || rows[0].is_empty() {
        return Some(vec![[0.0, 0.0]; n]);
    }
    let mut d2 = vec![0.0; n * n];
    for i in 0..n {
        for j in i + 1..n {
            let d: f64 = rows[i].iter().zip(&rows[j]).map(|(a, b)| (a - b) * (a - b)).sum();
            d2[i * n + j] = d;
            d2[j * n + i] = d;
        }
    }
    let perplexity = options.perplexity.min((n - 1) as f64 / 3.0).max(1.0);
    let conditional: Vec<Vec<f64>> = (0..n)
        .map(|i| affinity_row(&d2[i * n..(i + 1) * n], i, perplexity))
        .collect();
    let mut p = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            p[i * n + j] = ((conditional[i][j] + conditional[j][i]) / (2.0 * n as f64)).max(1e-300);
        }
    }
    // Start: the PCA coordinates, scaled to a standard deviation of 1e-4.
    let (pca, _) = embed_samples(samples, center);
    let spread = (pca.iter().map(|c| c[0] * c[0] + c[1] * c[1]).sum::<f64>() / (2 * n) as f64).sqrt();
    let scale = if spread > 0.0 { 1e-4 / spread } else { 0.0 };
    let mut y: Vec<[f64; 2]> = pca
        .iter()
        .enumerate()
        // Coincident samples (all PCA coordinates equal) still need distinct starts.
        .map(|(i, c)| {
            if scale > 0.0 {
                [c[0] * scale, c[1] * scale]
            } else {
                [1e-4 * (i as f64).cos(), 1e-4 * (i as f64).sin()]
            }
        })
        .collect();
    let learning_rate = (n as f64 / options.exaggeration / 4.0).max(50.0);
    let mut velocity = vec![[0.0; 2]; n];
    let mut gains = vec![[1.0f64; 2]; n];
    for step in 0..options.iterations {
        if stop() {
            return None;
        }
        let exaggeration = if step < options.exaggeration_iterations {
            options.exaggeration
        } else {
            1.0
        };
        let momentum = if step < options.exaggeration_iterations {
            0.5
        } else {
            0.8
        };
        // One pass per row: with kᵢⱼ = 1 / (1 + ‖yᵢ − yⱼ‖²) and Z = Σ kᵢⱼ, the gradient is
        // 4 (E Σⱼ pᵢⱼ kᵢⱼ Δᵢⱼ − Σⱼ kᵢⱼ² Δᵢⱼ / Z). Rows in parallel, each summed in order, and
        // Z summed over the rows in order: the same result for any thread count.
        let parts: Vec<([f64; 2], [f64; 2], f64)> = (0..n)
            .into_par_iter()
            .map(|i| {
                let (mut attract, mut repel, mut sum) = ([0.0; 2], [0.0; 2], 0.0);
                let row = &p[i * n..(i + 1) * n];
                for (j, (yj, &pij)) in y.iter().zip(row).enumerate() {
                    if i == j {
                        continue;
                    }
                    let (dx, dy) = (y[i][0] - yj[0], y[i][1] - yj[1]);
                    let k = 1.0 / (1.0 + dx * dx + dy * dy);
                    sum += k;
                    attract[0] += pij * k * dx;
                    attract[1] += pij * k * dy;
                    repel[0] += k * k * dx;
                    repel[1] += k * k * dy;
                }
                (attract, repel, sum)
            })
            .collect();
        let z: f64 = parts.iter().map(|part| part.2).sum();
        for (i, (attract, repel, _)) in parts.iter().enumerate() {
            for c in 0..2 {
                let gradient = 4.0 * (exaggeration * attract[c] - repel[c] / z);
                // Delta-bar-delta gains: grow while the step keeps its direction.
                gains[i][c] = if (gradient > 0.0) != (velocity[i][c] > 0.0) {
                    gains[i][c] + 0.2
                } else {
                    (gains[i][c] * 0.8).max(0.01)
                };
                velocity[i][c] = momentum * velocity[i][c] - learning_rate * gains[i][c] * gradient;
            }
        }
        let mut mean = [0.0; 2];
        for (yi, v) in y.iter_mut().zip(&velocity) {
            yi[0] += v[0];
            yi[1] += v[1];
            mean[0] += yi[0] / n as f64;
            mean[1] += yi[1] / n as f64;
        }
        y.iter_mut().for_each(|yi| {
            yi[0] -= mean[0];
            yi[1] -= mean[1];
        });
    }
    Some(y)
}

/// `camera_from_cam0` of camera `k` turned by `angle` (radians) about `axis_in_camera`, its
/// centre kept.
pub fn turn_camera(pose: &Isometry3<f64>, axis_in_camera: Vector3<f64>, angle: f64) -> Isometry3<f64> {
    let centre: Point3<f64> = camera_center(pose);
    let rotation = UnitQuaternion::from_scaled_axis(axis_in_camera.normalize() * angle) * pose.rotation;
    let t = -(rotation * centre.coords);
    Isometry3::from_parts(Translation3::from(t), rotation)
}

/// `camera_from_cam0` with its translation direction turned by `angle` about tangent axis
/// `tangent` (0 or 1) of `t`; rotation and `‖t‖` kept.
pub fn turn_translation(pose: &Isometry3<f64>, tangent: usize, angle: f64) -> Isometry3<f64> {
    let t = pose.translation.vector;
    let norm = t.norm();
    if norm == 0.0 {
        return *pose;
    }
    let (u, v) = crate::geometry::tangent_basis(&(t / norm));
    let axis = if tangent == 0 { u } else { v };
    let turned = UnitQuaternion::from_scaled_axis(axis.normalize() * angle) * t;
    Isometry3::from_parts(Translation3::from(turned), pose.rotation)
}

/// What a sweep varies.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SweepKind {
    /// Turn the camera about this axis of its own frame, its centre kept.
    Rotation(Vector3<f64>),
    /// Turn the translation direction about tangent axis 0 or 1.
    TranslationDirection(usize),
}

impl SweepKind {
    pub fn apply(&self, pose: &Isometry3<f64>, angle: f64) -> Isometry3<f64> {
        match *self {
            Self::Rotation(axis) => turn_camera(pose, axis, angle),
            Self::TranslationDirection(tangent) => turn_translation(pose, tangent, angle),
        }
    }
}

/// One likelihood's curve along a sweep, shifted so its maximum is 0 (`−∞` where masked).
#[derive(Clone, Debug, PartialEq)]
pub struct SweepCurve {
    pub kind: LikelihoodKind,
    pub log_likelihood: Vec<f64>,
}

/// The log-likelihood of every `kinds` along a sweep of camera `camera` through `poses`, at
/// `angles` (radians).
#[allow(clippy::too_many_arguments)]
pub fn rotation_sweep(
    frames: &[Frame],
    cameras: &[Camera],
    heatmaps: Option<&[Vec<Option<Heatmaps>>]>,
    base: &LikelihoodOptions,
    kinds: &[LikelihoodKind],
    poses: &[Isometry3<f64>],
    camera: usize,
    sweep: SweepKind,
    angles: &[f64],
) -> Vec<SweepCurve> {
    kinds
        .iter()
        .map(|&kind| {
            let options = LikelihoodOptions { kind, ..*base };
            let evidence = Evidence::new(frames, cameras, &options, heatmaps);
            let turned: Vec<Vec<Isometry3<f64>>> = angles
                .iter()
                .map(|&angle| {
                    let mut turned = poses.to_vec();
                    turned[camera] = sweep.apply(&poses[camera], angle);
                    turned
                })
                .collect();
            let mut values = log_likelihoods(&evidence, &turned, &options);
            let best = values
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .fold(f64::NEG_INFINITY, f64::max);
            if best.is_finite() {
                values.iter_mut().for_each(|v| *v -= best);
            }
            SweepCurve {
                kind,
                log_likelihood: values,
            }
        })
        .collect()
}

/// The volume of sample `sample` of iteration `iteration` of `trace` on `first_frame`, the first
/// frame of the trace's window, scored with the trace's likelihood options and `heatmaps` (as
/// [`Evidence::new`] takes them; `None` renders them from the keypoints, as the estimator does
/// unless a user's heatmaps were given). `None` when the trace has no such sample, or its
/// likelihood reads no heatmaps.
pub fn sample_volume(
    first_frame: &Frame,
    cameras: &[Camera],
    heatmaps: Option<&[Vec<Option<Heatmaps>>]>,
    trace: &Trace,
    iteration: usize,
    sample: usize,
) -> Option<VolumeRecord> {
    let options = trace.likelihood.unwrap_or_default();
    if options.kind == LikelihoodKind::Points {
        return None;
    }
    let poses = &trace.iterations.get(iteration)?.samples.get(sample)?.poses;
    let centres = trace.joints_algebraic.first()?;
    // The grid of the volumes the run recorded, else the estimator's default.
    let n = trace
        .volumes
        .iter()
        .flat_map(|v| v.joints.first())
        .map(|j| j.n)
        .next()
        .unwrap_or(PtOptions::default().volume_points);
    let evidence = Evidence::new(std::slice::from_ref(first_frame), cameras, &options, heatmaps);
    let (_, joints) = average_volume(&evidence, 0, centres, &[(poses, 1.0)], &options, n, true);
    Some(VolumeRecord {
        frame: 0,
        sample: Some((iteration, sample)),
        joints,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(axis: Vector3<f64>, angle: f64, t: Vector3<f64>) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(t), UnitQuaternion::from_scaled_axis(axis * angle))
    }

    #[test]
    fn turning_keeps_the_centre_and_turns_by_the_angle() {
        let p = pose(Vector3::y(), 0.7, Vector3::new(0.3, -0.1, 2.0));
        let q = turn_camera(&p, Vector3::x(), 0.25);
        assert!((camera_center(&p) - camera_center(&q)).norm() < 1e-12);
        assert!((q.rotation.angle_to(&p.rotation) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn turning_the_translation_keeps_rotation_and_length() {
        let p = pose(Vector3::y(), 0.7, Vector3::new(0.3, -0.1, 2.0));
        for tangent in [0, 1] {
            let q = turn_translation(&p, tangent, 0.3);
            assert_eq!(q.rotation, p.rotation);
            let (t, u) = (p.translation.vector, q.translation.vector);
            assert!((t.norm() - u.norm()).abs() < 1e-12);
            assert!((t.angle(&u) - 0.3).abs() < 1e-12);
        }
    }

    #[test]
    fn embedding_finds_the_axis_the_samples_spread_along() {
        let center = vec![
            Isometry3::identity(),
            pose(Vector3::y(), 0.3, Vector3::new(1.0, 0.0, 0.0)),
        ];
        // Spread along camera 1's rotation about z only.
        let hypotheses: Vec<Vec<Isometry3<f64>>> = (-10..=10)
            .map(|i| {
                let mut h = center.clone();
                h[1] = turn_camera(&center[1], Vector3::z(), 0.01 * i as f64);
                h
            })
            .collect();
        let samples: Vec<(&[Isometry3<f64>], f64)> = hypotheses.iter().map(|h| (h.as_slice(), 1.0)).collect();
        let (coords, share) = embed_samples(&samples, &center);
        assert!(share[0] > 0.999, "first axis explains {share:?}");
        // Monotone along the first axis (up to the axis's sign), flat along the second.
        let first: Vec<f64> = coords.iter().map(|c| c[0]).collect();
        let increasing = first.windows(2).all(|w| w[1] > w[0]);
        let decreasing = first.windows(2).all(|w| w[1] < w[0]);
        assert!(increasing || decreasing);
        assert!(coords.iter().all(|c| c[1].abs() < 1e-9));
    }

    #[test]
    fn tsne_affinities_have_the_asked_perplexity() {
        let d2: Vec<f64> = (0..40)
            .map(|j| (j as f64 * 0.37).sin().abs() * 5.0 + 0.1 * j as f64)
            .collect();
        for perplexity in [2.0, 5.0, 12.0] {
            let row = affinity_row(&d2, 3, perplexity);
            assert_eq!(row[3], 0.0);
            assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            let entropy: f64 = -row.iter().filter(|&&p| p > 0.0).map(|p| p * p.ln()).sum::<f64>();
            assert!(
                (entropy - perplexity.ln()).abs() < 1e-8,
                "perplexity {perplexity}: entropy {entropy}"
            );
        }
    }

    #[test]
    fn tsne_separates_two_modes_and_repeats_exactly() {
        use rand::{Rng, SeedableRng};
        let center = vec![
            Isometry3::identity(),
            pose(Vector3::y(), 0.3, Vector3::new(1.0, 0.0, 0.0)),
            pose(Vector3::x(), -0.2, Vector3::new(0.5, 1.0, 0.0)),
        ];
        // Two modes of camera 1 (±0.2 rad about z), each a small cloud in all 12 coordinates.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut jitter = |p: &Isometry3<f64>| {
            let axis = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            turn_camera(p, axis, rng.random_range(0.0..0.03))
        };
        let hypotheses: Vec<Vec<Isometry3<f64>>> = (0..60)
            .map(|i| {
                let mode = if i % 2 == 0 { 0.2 } else { -0.2 };
                vec![
                    center[0],
                    jitter(&turn_camera(&center[1], Vector3::z(), mode)),
                    jitter(&center[2]),
                ]
            })
            .collect();
        let samples: Vec<(&[Isometry3<f64>], f64)> = hypotheses.iter().map(|h| (h.as_slice(), 1.0)).collect();
        let options = TsneOptions {
            perplexity: 10.0,
            ..Default::default()
        };
        let map = tsne_samples(&samples, &center, &options);
        // Stopped on its tenth step it gives up; never stopped it is the same map.
        let steps = std::sync::atomic::AtomicUsize::new(0);
        let stop_at_ten = || steps.fetch_add(1, std::sync::atomic::Ordering::Relaxed) >= 10;
        assert_eq!(tsne_samples_until(&samples, &center, &options, &stop_at_ten), None);
        assert_eq!(steps.load(std::sync::atomic::Ordering::Relaxed), 11);
        assert_eq!(
            tsne_samples_until(&samples, &center, &options, &|| false).as_ref(),
            Some(&map)
        );
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a thread pool");
            let again = pool.install(|| tsne_samples(&samples, &center, &options));
            assert_eq!(map, again, "t-SNE on {threads} threads differs");
        }
        let distance = |a: &[f64; 2], b: &[f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        for (i, yi) in map.iter().enumerate() {
            // Its five nearest neighbours in the map are of its own mode.
            let mut others: Vec<(f64, usize)> = map
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(j, yj)| (distance(yi, yj), j))
                .collect();
            others.sort_by(|a, b| a.0.total_cmp(&b.0));
            assert!(
                others[..5].iter().all(|&(_, j)| j % 2 == i % 2),
                "sample {i}: neighbours {:?}",
                &others[..5]
            );
        }
        // The modes are apart: the gap between their centroids exceeds each one's spread.
        let centroid = |parity: usize| {
            let pts: Vec<&[f64; 2]> = map
                .iter()
                .enumerate()
                .filter(|(j, _)| j % 2 == parity)
                .map(|(_, y)| y)
                .collect();
            let c = [
                pts.iter().map(|y| y[0]).sum::<f64>() / pts.len() as f64,
                pts.iter().map(|y| y[1]).sum::<f64>() / pts.len() as f64,
            ];
            let spread = pts.iter().map(|y| distance(y, &c)).fold(0.0, f64::max);
            (c, spread)
        };
        let ((a, ra), (b, rb)) = (centroid(0), centroid(1));
        assert!(
            distance(&a, &b) > ra.max(rb),
            "gap {} against spreads {ra} and {rb}",
            distance(&a, &b)
        );
    }
}
