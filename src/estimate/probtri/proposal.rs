//! Proposals over camera hypotheses: the paper's independent per-camera ACG / Student t, the
//! initial mixture, and (beyond the paper) a Gaussian on the joint tangent space of all K−1
//! poses that can follow the ridge where several cameras trade off.
//!
//! All densities are with respect to one base measure so that proposals of different kinds can
//! be mixed: per camera, the uniform measure on `S³` for the rotation (quaternion), Lebesgue on
//! `R³` for translations, and area on `S²` for camera 1's translation direction.
//!
//! Coupled proposal: a hypothesis is `y = centre ⊕ δ`, `δ ∈ R^(6(K−1)−1)`: per camera,
//! `R = Exp(ω) R_c`, and `t = t_c + δ_t` (camera 1: `t₁ = normalise(t_c + B δ)`, gnomonic).
//! Its density on the base measure carries the two Jacobians: `p_S³(q) = p_ω(ω) · 2θ² / (1 − cos θ)`
//! (`θ = ‖ω‖`; the factor 1/4 at θ → 0 is the S³ area element of rotations) and
//! `p_S²(d) = p_δ(δ) · (1 + ‖δ‖²)^(3/2)`.
//!
//! # Pitfalls
//! - The exponential chart covers rotations up to π; the tangent basis of camera 1 is
//!   re-chosen at every centre, so tangent coordinates of two proposals are not comparable.
//! - A hypothesis with `t₁` on the far hemisphere of the centre has no gnomonic preimage: its
//!   coupled density is 0.

use std::sync::Arc;

use nalgebra::{
    Cholesky, DMatrix, DVector, DVectorView, DVectorViewMut, Isometry3, Translation3, UnitQuaternion, Vector3, Vector4,
};
use rand::Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

use super::distribution::{mean_rotation, AngularCentralGaussian, StudentT};
use crate::geometry::tangent_basis;
use crate::trace::{DistributionRecord, IndependentCamera};

pub type Hypothesis = Vec<Isometry3<f64>>;

#[derive(Clone, Debug)]
pub struct CameraProposal {
    pub rotation: AngularCentralGaussian,
    pub translation: StudentT,
}

#[derive(Clone, Debug)]
pub struct Coupled {
    pub center: Hypothesis,
    basis: (Vector3<f64>, Vector3<f64>),
    chol: DMatrix<f64>,
    /// The Gaussian sampled (`chol chol`ᵀ = Σ) has mean `precision.mean` and Σ⁻¹ equal to the
    /// precision's matrix divided by `precision_scale`: Gaussians that differ only in scale (the
    /// Laplace scales of `--init search`) share one precision, and their densities one
    /// quadratic form.
    precision: Arc<Precision>,
    precision_scale: f64,
    log_norm: f64,
    eigenvalues: Vec<f64>,
}

#[derive(Debug)]
struct Precision {
    mean: DVector<f64>,
    /// Σ⁻¹ by columns, each padded with zeros to whole blocks of four rows.
    columns: Vec<[f64; 4]>,
    blocks: usize,
}

impl Precision {
    fn new(mean: DVector<f64>, inverse: &DMatrix<f64>) -> Self {
        let n = inverse.nrows();
        let blocks = n.div_ceil(4);
        let mut columns = vec![[0.0; 4]; n * blocks];
        for (j, column) in inverse.column_iter().enumerate() {
            for (i, v) in column.iter().enumerate() {
                columns[j * blocks + i / 4][i % 4] = *v;
            }
        }
        Self { mean, columns, blocks }
    }

    /// `(δ − μ)ᵀ Σ⁻¹ (δ − μ)` as `(δ − μ) · Σ⁻¹(δ − μ)`, the product by columns of `Σ⁻¹` added
    /// four rows at a time: it vectorises, where a dot product per column is a serial sum.
    fn quadratic_form(&self, delta: &[f64]) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if self.blocks <= 8 && std::arch::is_x86_feature_detected!("avx2") {
            macro_rules! blocks {
                ($($b:literal)*) => {
                    match self.blocks {
                        // SAFETY: the CPU has AVX2 (checked above).
                        $($b => return unsafe { self.quadratic_form_avx2::<$b>(delta) },)*
                        _ => {}
                    }
                };
            }
            blocks!(1 2 3 4 5 6 7 8);
        }
        self.quadratic_form_portable(delta)
    }

    /// [`Self::quadratic_form_portable`] with `B` blocks of four rows held in AVX2 registers
    /// (up to 6 cameras: dimension 6(K − 1) − 1 ≤ 29 < 32). The same operations in the same
    /// order, no FMA: bit-identical to it.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn quadratic_form_avx2<const B: usize>(&self, delta: &[f64]) -> f64 {
        use std::arch::x86_64::*;
        let mut e = [[0.0; 4]; B];
        for (i, (x, m)) in delta.iter().zip(self.mean.as_slice()).enumerate() {
            e[i / 4][i % 4] = x - m;
        }
        let mut product = [_mm256_setzero_pd(); B];
        for (column, &ej) in self.columns.chunks_exact(B).zip(e.as_flattened()) {
            let ej = _mm256_set1_pd(ej);
            for (p, c) in product.iter_mut().zip(column) {
                // SAFETY: `c` is four f64 (an unaligned load).
                let c = unsafe { _mm256_loadu_pd(c.as_ptr()) };
                *p = _mm256_add_pd(*p, _mm256_mul_pd(c, ej));
            }
        }
        let mut sum = _mm256_setzero_pd();
        for (a, p) in e.iter().zip(&product) {
            // SAFETY: `a` is four f64 (an unaligned load).
            let a = unsafe { _mm256_loadu_pd(a.as_ptr()) };
            sum = _mm256_add_pd(sum, _mm256_mul_pd(a, *p));
        }
        let mut lanes = [0.0; 4];
        // SAFETY: `lanes` is four f64 (an unaligned store).
        unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), sum) };
        (lanes[0] + lanes[1]) + (lanes[2] + lanes[3])
    }

    /// Any number of blocks, on any CPU.
    fn quadratic_form_portable(&self, delta: &[f64]) -> f64 {
        let mut e = vec![[0.0; 4]; self.blocks];
        for (i, (x, m)) in delta.iter().zip(self.mean.as_slice()).enumerate() {
            e[i / 4][i % 4] = x - m;
        }
        let mut product = vec![[0.0; 4]; self.blocks];
        for (column, &ej) in self.columns.chunks_exact(self.blocks).zip(e.as_flattened()) {
            for (p, c) in product.iter_mut().zip(column) {
                for l in 0..4 {
                    p[l] += c[l] * ej;
                }
            }
        }
        let mut sum = [0.0; 4];
        for (a, p) in e.iter().zip(&product) {
            for l in 0..4 {
                sum[l] += a[l] * p[l];
            }
        }
        (sum[0] + sum[1]) + (sum[2] + sum[3])
    }
}

/// `f` on a zeroed buffer of length `n`: on the stack for up to 11 cameras (dimension
/// 6(K − 1) − 1 ≤ 59), one is needed for every density and every draw.
fn with_tangent_buffer<R>(n: usize, f: impl FnOnce(&mut [f64]) -> R) -> R {
    let mut stack = [0.0; 64];
    if n <= stack.len() {
        f(&mut stack[..n])
    } else {
        f(&mut vec![0.0; n])
    }
}

#[derive(Clone, Debug)]
pub enum Proposal {
    Independent(Vec<CameraProposal>),
    /// `local_fraction` split equally over the `local` components (several scales around
    /// the closed-form estimate), the rest from `broad`.
    Mixture {
        local_fraction: f64,
        local: Vec<Proposal>,
        broad: Vec<CameraProposal>,
    },
    Coupled(Coupled),
}

/// The random deviates of draws, in the order [`Proposal::sample`] takes them from the
/// generator, read back in that order by [`Proposal::draw_of`].
struct Deviates<'a> {
    values: &'a [f64],
}

impl Deviates<'_> {
    fn next(&mut self) -> f64 {
        let (first, rest) = self
            .values
            .split_first()
            .expect("read back by the proposal that drew them, which takes as many as it drew");
        self.values = rest;
        *first
    }

    /// The next `n` values, as [`Self::next`] would give them one by one.
    fn take(&mut self, n: usize) -> &[f64] {
        let (first, rest) = self
            .values
            .split_at_checked(n)
            .expect("read back by the proposal that drew them, which takes as many as it drew");
        self.values = rest;
        first
    }
}

fn standard_normal(rng: &mut impl Rng) -> f64 {
    rng.sample(StandardNormal)
}

/// Per camera: the rotation's four normal deviates, the translation's three and its χ².
fn draw_independent(cameras: usize, rng: &mut impl Rng, out: &mut Vec<f64>) {
    for _ in 0..cameras {
        out.extend((0..7).map(|_| standard_normal(rng)));
        out.push(StudentT::chi_squared(rng));
    }
}

fn independent_from(cameras: &[CameraProposal], deviates: &mut Deviates) -> Hypothesis {
    // Sized once: a hypothesis is made for every draw.
    let mut poses = Vec::with_capacity(cameras.len() + 1);
    poses.push(Isometry3::identity());
    for (i, c) in cameras.iter().enumerate() {
        let rotation = c.rotation.draw_of(Vector4::from_fn(|_, _| deviates.next()));
        let z = Vector3::from_fn(|_, _| deviates.next());
        let mut t = c.translation.draw_of(z, deviates.next());
        if i == 0 {
            t = t.normalize();
        }
        poses.push(Isometry3::from_parts(Translation3::from(t), rotation));
    }
    poses
}

/// The local component that a mixture's uniform deviate `u` picks; `None`: the broad part.
fn local_component(u: f64, local_fraction: f64, local: &[Proposal]) -> Option<&Proposal> {
    (u < local_fraction && !local.is_empty())
        .then(|| &local[(((u / local_fraction) * local.len() as f64) as usize).min(local.len() - 1)])
}

fn log_density_independent(cameras: &[CameraProposal], y: &Hypothesis) -> f64 {
    cameras
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let pose = &y[i + 1];
            let t = pose.translation.vector;
            c.rotation.log_density(&pose.rotation)
                + if i == 0 {
                    c.translation.log_direction_density(&t.normalize())
                } else {
                    c.translation.log_density(&t)
                }
        })
        .sum()
}

/// `log(exp(total) + Σ_c share · q_c(y))` over a mixture's local components. They often share
/// a centre (the Laplace Gaussians of `--init search` are one covariance at several scales):
/// tangent coordinates are computed once per centre, and quadratic forms once per precision.
fn log_sum_exp_local(mut total: f64, share: f64, local: &[Proposal], y: &Hypothesis) -> f64 {
    let dimension = local.iter().find_map(|c| match c {
        Proposal::Coupled(g) => Some(g.chol.nrows()),
        _ => None,
    });
    with_tangent_buffer(dimension.unwrap_or(0), |delta| {
        let mut centre: Option<(&Hypothesis, Option<f64>)> = None;
        let mut quadratic: Option<(&Arc<Precision>, f64)> = None;
        for c in local {
            let log_q = match c {
                Proposal::Coupled(g) if g.chol.nrows() == delta.len() => {
                    if !matches!(centre, Some((at, _)) if at == &g.center) {
                        centre = Some((&g.center, g.local_into(y, delta)));
                        quadratic = None;
                    }
                    match centre.and_then(|(_, log_jacobian)| log_jacobian) {
                        Some(log_jacobian) => {
                            let q = match quadratic {
                                Some((p, q)) if Arc::ptr_eq(p, &g.precision) => q,
                                _ => g.precision.quadratic_form(delta),
                            };
                            quadratic = Some((&g.precision, q));
                            g.log_density_from(log_jacobian, q)
                        }
                        None => f64::NEG_INFINITY,
                    }
                }
                _ => c.log_density(y),
            };
            total = log_sum_exp(total, share + log_q);
        }
        total
    })
}

fn log_sum_exp(a: f64, b: f64) -> f64 {
    let m = a.max(b);
    if m == f64::NEG_INFINITY {
        return m;
    }
    m + ((a - m).exp() + (b - m).exp()).ln()
}

/// The rotation vector ω of `q` (`q = Exp(ω)`, ‖ω‖ ≤ π) and the factor `2θ² / (1 − cos θ)`
/// (θ = ‖ω‖) from a density on ω to one on S³. With `q = (cos θ/2, sin θ/2 · u)`,
/// `1 − cos θ = 2 sin²(θ/2)` and the factor is `(θ / sin(θ/2))²`: 4 at θ = 0, π² at θ = π.
fn log_map(q: &UnitQuaternion<f64>) -> (Vector3<f64>, f64) {
    let (w, v) = (q.scalar(), q.vector().into_owned());
    // q and −q are one rotation: take the half with w ≥ 0 (θ ≤ π).
    let (w, v) = if w < 0.0 { (-w, -v) } else { (w, v) };
    let s = v.norm();
    if s < 1e-12 {
        // θ ≈ 2s: ω ≈ 2v, factor → 4.
        return (v * 2.0, 4.0);
    }
    let theta = 2.0 * s.atan2(w);
    let ratio = theta / s;
    (v * ratio, ratio * ratio)
}

fn symmetric(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

impl Coupled {
    pub fn dimension(cameras: usize) -> usize {
        6 * (cameras - 1) - 1
    }

    /// A Gaussian at `center` with the given tangent covariance.
    pub fn gaussian(center: Hypothesis, covariance: DMatrix<f64>) -> Self {
        let d = covariance.nrows();
        Self::new(center, DVector::zeros(d), covariance)
    }

    fn new(center: Hypothesis, mean: DVector<f64>, covariance: DMatrix<f64>) -> Self {
        let sym = symmetric(&covariance);
        let eigenvalues: Vec<f64> = sym.clone().symmetric_eigen().eigenvalues.iter().copied().collect();
        Self::with_eigenvalues(center, mean, sym, eigenvalues)
    }

    /// [`Self::new`] for a symmetric covariance whose eigenvalues are known.
    fn with_eigenvalues(center: Hypothesis, mean: DVector<f64>, sym: DMatrix<f64>, eigenvalues: Vec<f64>) -> Self {
        let d = mean.len();
        // Where Σ is not positive definite (a singular Laplace covariance) the proposal is the
        // narrow isotropic Gaussian it samples, and its density is that one's.
        let (chol, log_det) = match Cholesky::new(sym) {
            Some(c) => (c.l(), eigenvalues.iter().map(|v| v.max(1e-300).ln()).sum()),
            None => (DMatrix::identity(d, d) * 1e-3, d as f64 * 1e-6f64.ln()),
        };
        let inverse_chol = chol
            .solve_lower_triangular(&DMatrix::identity(d, d))
            .expect("a Cholesky factor has a positive diagonal");
        let inverse = inverse_chol.tr_mul(&inverse_chol);
        let log_norm = -0.5 * (d as f64 * (2.0 * std::f64::consts::PI).ln() + log_det);
        let basis = tangent_basis(&center[1].translation.vector);
        Self {
            center,
            basis,
            chol,
            precision: Arc::new(Precision::new(mean, &inverse)),
            precision_scale: 1.0,
            log_norm,
            eigenvalues,
        }
    }

    /// Zero-mean Gaussians at `center` with covariances `covariance · s²` for each scale `s`.
    /// Each samples by its own Cholesky factor, as [`Self::gaussian`] would; where the
    /// covariance is positive definite they share one `Σ⁻¹`, so that a mixture of them computes
    /// one quadratic form per hypothesis.
    pub fn gaussians_at_scales(center: &Hypothesis, covariance: &DMatrix<f64>, scales: &[f64]) -> Vec<Self> {
        let scaled: Vec<DMatrix<f64>> = scales.iter().map(|s| covariance * (s * s)).collect();
        let positive = std::iter::once(covariance)
            .chain(&scaled)
            .all(|c| Cholesky::new(symmetric(c)).is_some());
        let mut family: Vec<Self> = scaled.into_iter().map(|c| Self::gaussian(center.clone(), c)).collect();
        if positive {
            let shared = Self::gaussian(center.clone(), covariance.clone());
            for (g, s) in family.iter_mut().zip(scales) {
                g.precision = Arc::clone(&shared.precision);
                g.precision_scale = s * s;
            }
        }
        family
    }

    /// Only the chart at `center` (tangent coordinates and back): no density.
    fn chart(center: Hypothesis) -> Self {
        let d = Self::dimension(center.len());
        let basis = tangent_basis(&center[1].translation.vector);
        Self {
            center,
            basis,
            chol: DMatrix::identity(d, d),
            precision: Arc::new(Precision::new(DVector::zeros(d), &DMatrix::identity(d, d))),
            precision_scale: 1.0,
            log_norm: 0.0,
            eigenvalues: vec![1.0; d],
        }
    }

    fn retract(&self, delta: &[f64]) -> Hypothesis {
        // Sized once: a hypothesis is made for every draw.
        let mut out = Vec::with_capacity(self.center.len());
        out.push(Isometry3::identity());
        let mut o = 0;
        for k in 1..self.center.len() {
            let c = &self.center[k];
            let omega = Vector3::new(delta[o], delta[o + 1], delta[o + 2]);
            o += 3;
            let rotation = UnitQuaternion::from_scaled_axis(omega) * c.rotation;
            let t = if k == 1 {
                let t = c.translation.vector.normalize() + self.basis.0 * delta[o] + self.basis.1 * delta[o + 1];
                o += 2;
                t.normalize()
            } else {
                let t = c.translation.vector + Vector3::new(delta[o], delta[o + 1], delta[o + 2]);
                o += 3;
                t
            };
            out.push(Isometry3::from_parts(Translation3::from(t), rotation));
        }
        out
    }

    /// Tangent coordinates of `y` at the centre, into `delta` (of the proposal's dimension),
    /// and the log Jacobian to the base measure; `None` where `y` has no preimage.
    fn local_into(&self, y: &Hypothesis, delta: &mut [f64]) -> Option<f64> {
        // The product of the Jacobian factors: one `ln` per hypothesis, not one per camera.
        let mut jacobian = 1.0;
        let mut o = 0;
        for (k, (c, yk)) in self.center.iter().zip(y).enumerate().skip(1) {
            let (omega, factor) = log_map(&(yk.rotation * c.rotation.inverse()));
            jacobian *= factor;
            delta[o..o + 3].copy_from_slice(omega.as_slice());
            o += 3;
            if k == 1 {
                let tc = c.translation.vector.normalize();
                let d = yk.translation.vector.normalize();
                let along = d.dot(&tc);
                if along <= 1e-9 {
                    return None;
                }
                let g = d / along - tc;
                let (a, b) = (g.dot(&self.basis.0), g.dot(&self.basis.1));
                // (1 + ‖δ‖²)^(3/2), at most about 10²⁷ (`along` > 10⁻⁹).
                let r2 = 1.0 + a * a + b * b;
                jacobian *= r2 * r2.sqrt();
                delta[o] = a;
                delta[o + 1] = b;
                o += 2;
            } else {
                let dt = yk.translation.vector - c.translation.vector;
                delta[o..o + 3].copy_from_slice(dt.as_slice());
                o += 3;
            }
        }
        Some(jacobian.ln())
    }

    fn log_density(&self, y: &Hypothesis) -> f64 {
        with_tangent_buffer(self.chol.nrows(), |delta| match self.local_into(y, delta) {
            Some(log_jacobian) => self.log_density_from(log_jacobian, self.precision.quadratic_form(delta)),
            None => f64::NEG_INFINITY,
        })
    }

    /// The log-density from the log Jacobian of `y`'s tangent coordinates ([`Self::local_into`]),
    /// which Gaussians with one centre share, and the quadratic form of its [`Precision`],
    /// which Gaussians of one family ([`Self::gaussians_at_scales`]) share.
    fn log_density_from(&self, log_jacobian: f64, quadratic: f64) -> f64 {
        self.log_norm - 0.5 * quadratic / self.precision_scale + log_jacobian
    }

    #[cfg(test)]
    fn sample(&self, rng: &mut impl Rng) -> Hypothesis {
        let z: Vec<f64> = (0..self.chol.nrows()).map(|_| standard_normal(rng)).collect();
        self.draw_of(&z)
    }

    /// The draw made of standard normal deviates `z` (one per dimension): `centre ⊕ (μ + L z)`.
    fn draw_of(&self, z: &[f64]) -> Hypothesis {
        // `L z` as `&L * z` computes it (`gemv`, β = 0), into the stack, then `μ` added in
        // place: each sum is `μᵢ + (L z)ᵢ`, and no vector is allocated per draw.
        with_tangent_buffer(z.len(), |buffer| {
            let mut delta = DVectorViewMut::from_slice(buffer, z.len());
            delta.gemv(1.0, &self.chol, &DVectorView::from_slice(z, z.len()), 0.0);
            delta += &self.precision.mean;
            self.retract(buffer)
        })
    }

    /// Weighted refit: centre at the weighted mean, covariance of the tangent coordinates.
    pub fn fit(center: &Hypothesis, samples: &[Hypothesis], weights: &[f64], floor: f64) -> Self {
        let cameras = center.len();
        let d = Self::dimension(cameras);
        let at = Self::chart(center.clone());
        // Only the weighted samples' coordinates (a refit weights one batch of several), in
        // parallel and collected in order: `d` after `d` in one buffer per chunk of samples,
        // not a vector per sample.
        let chunks: Vec<(Vec<f64>, Vec<f64>)> = samples
            .par_chunks(FIT_CHUNK)
            .zip(weights.par_chunks(FIT_CHUNK))
            .map(|(ys, ws)| {
                let (mut coordinates, mut kept) = (Vec::new(), Vec::new());
                for (y, &w) in ys.iter().zip(ws).filter(|(_, &w)| w > 0.0) {
                    let end = coordinates.len();
                    coordinates.resize(end + d, 0.0);
                    if at.local_into(y, &mut coordinates[end..]).is_some() {
                        kept.push(w);
                    } else {
                        coordinates.truncate(end);
                    }
                }
                (coordinates, kept)
            })
            .collect();
        let local = || {
            chunks
                .iter()
                .flat_map(|(coordinates, kept)| coordinates.chunks_exact(d).zip(kept))
        };
        let total: f64 = local().map(|(_, w)| w).sum();
        if total.is_nan() || total <= 0.0 {
            return Self::new(
                center.clone(),
                DVector::zeros(d),
                DMatrix::identity(d, d) * floor * floor,
            );
        }
        // Accumulated in place (no vector or matrix per sample), in the order and so to the
        // bits of `Σ x·w` and `Σ (e eᵀ)·w`.
        let mut mean = DVector::zeros(d);
        for (x, w) in local() {
            for (m, x) in mean.iter_mut().zip(x) {
                *m += x * *w;
            }
        }
        mean /= total;
        let new_center = at.retract(mean.as_slice());
        let mut cov = DMatrix::zeros(d, d);
        let mut e = vec![0.0; d];
        for (x, w) in local() {
            for ((e, x), m) in e.iter_mut().zip(x).zip(mean.iter()) {
                *e = x - m;
            }
            // Column by column over slices (column-major), so that it vectorises.
            for (j, column) in cov.as_mut_slice().chunks_exact_mut(d).enumerate() {
                let ej = e[j];
                for (c, ei) in column.iter_mut().zip(&e) {
                    *c += ei * ej * *w;
                }
            }
        }
        cov /= total;
        let eig = cov.symmetric_eigen();
        let values = eig.eigenvalues.map(|v| v.max(floor * floor));
        let cov = &eig.eigenvectors * DMatrix::from_diagonal(&values) * eig.eigenvectors.transpose();
        let sym = (&cov + cov.transpose()) * 0.5;
        Self::with_eigenvalues(new_center, DVector::zeros(d), sym, values.iter().copied().collect())
    }
}

/// Samples per parallel task of [`Coupled::fit`]'s tangent coordinates.
const FIT_CHUNK: usize = 64;

/// Floors of the refits: relative eigenvalue floor of Λ, absolute floor (normalised units) of
/// translation scales and tangent standard deviations.
pub const ACG_FLOOR: f64 = 1e-6;
pub const TRANSLATION_FLOOR: f64 = 1e-3;

impl Proposal {
    pub fn sample(&self, rng: &mut impl Rng) -> Hypothesis {
        let mut values = Vec::new();
        self.draw_deviates(rng, &mut values);
        self.draw_of(&mut Deviates { values: &values })
    }

    /// `m` draws, [`Self::sample`]'s to the bit: the generator's part (each draw's deviates,
    /// in order) on this thread, and what turns them into poses (the Cholesky products and
    /// exponential maps, most of a draw's time) in parallel, collected in order. On 2 threads
    /// a frame's four batches of 256 took 0.42 ms against 0.60 drawn one by one.
    pub fn sample_batch(&self, m: usize, rng: &mut impl Rng) -> Vec<Hypothesis> {
        let mut values = Vec::new();
        let mut starts = Vec::with_capacity(m + 1);
        for _ in 0..m {
            starts.push(values.len());
            self.draw_deviates(rng, &mut values);
        }
        starts.push(values.len());
        starts
            .par_windows(2)
            .map(|w| {
                self.draw_of(&mut Deviates {
                    values: &values[w[0]..w[1]],
                })
            })
            .collect()
    }

    /// One draw's deviates, appended to `out` in the order they are taken from `rng`.
    fn draw_deviates(&self, rng: &mut impl Rng, out: &mut Vec<f64>) {
        match self {
            Self::Independent(c) => draw_independent(c.len(), rng, out),
            Self::Mixture {
                local_fraction,
                local,
                broad,
            } => {
                let u: f64 = rng.random();
                out.push(u);
                match local_component(u, *local_fraction, local) {
                    Some(component) => component.draw_deviates(rng, out),
                    None => draw_independent(broad.len(), rng, out),
                }
            }
            Self::Coupled(c) => out.extend((0..c.chol.nrows()).map(|_| standard_normal(rng))),
        }
    }

    /// The draw made of the deviates [`Self::draw_deviates`] took.
    fn draw_of(&self, deviates: &mut Deviates) -> Hypothesis {
        match self {
            Self::Independent(c) => independent_from(c, deviates),
            Self::Mixture {
                local_fraction,
                local,
                broad,
            } => match local_component(deviates.next(), *local_fraction, local) {
                Some(component) => component.draw_of(deviates),
                None => independent_from(broad, deviates),
            },
            Self::Coupled(c) => c.draw_of(deviates.take(c.chol.nrows())),
        }
    }

    pub fn log_density(&self, y: &Hypothesis) -> f64 {
        match self {
            Self::Independent(c) => log_density_independent(c, y),
            Self::Mixture {
                local_fraction,
                local,
                broad,
            } => {
                if *local_fraction <= 0.0 || local.is_empty() {
                    return log_density_independent(broad, y);
                }
                let share = (local_fraction / local.len() as f64).ln();
                let total = if *local_fraction < 1.0 {
                    (1.0 - local_fraction).ln() + log_density_independent(broad, y)
                } else {
                    f64::NEG_INFINITY
                };
                log_sum_exp_local(total, share, local, y)
            }
            Self::Coupled(c) => c.log_density(y),
        }
    }

    /// The broad prior: uniform rotations; camera 1's direction uniform; other cameras'
    /// translations a wide t around camera 0.
    pub fn broad(cameras: usize) -> Vec<CameraProposal> {
        (1..cameras)
            .map(|k| CameraProposal {
                rotation: AngularCentralGaussian::uniform(),
                translation: StudentT::isotropic(Vector3::zeros(), if k == 1 { 1.0 } else { 1.5 }),
            })
            .collect()
    }

    /// Concentrated around a closed-form estimate.
    pub fn around(estimate: &Hypothesis, rotation_sigma_rad: f64, translation_sigma: f64) -> Vec<CameraProposal> {
        estimate
            .iter()
            .skip(1)
            .map(|p| CameraProposal {
                rotation: AngularCentralGaussian::around(&p.rotation, rotation_sigma_rad),
                translation: StudentT::isotropic(p.translation.vector, translation_sigma),
            })
            .collect()
    }

    /// Weighted refit of independent per-camera distributions, started from `previous`; the
    /// cameras in parallel (each fit is its own, so the thread count does not change it).
    pub fn fit_independent(
        samples: &[Hypothesis],
        weights: &[f64],
        previous: &[CameraProposal],
    ) -> Vec<CameraProposal> {
        previous
            .par_iter()
            .enumerate()
            .map(|(i, prev)| {
                let rotations: Vec<UnitQuaternion<f64>> = samples.iter().map(|y| y[i + 1].rotation).collect();
                let translations: Vec<Vector3<f64>> = samples.iter().map(|y| y[i + 1].translation.vector).collect();
                let rotation = AngularCentralGaussian::fit(&rotations, weights, ACG_FLOOR, &prev.rotation);
                let translation = StudentT::fit(&translations, weights, TRANSLATION_FLOOR, &prev.translation);
                CameraProposal { rotation, translation }
            })
            .collect()
    }

    pub fn record(&self) -> DistributionRecord {
        let cams = |c: &[CameraProposal]| -> Vec<IndependentCamera> {
            c.iter()
                .map(|c| IndependentCamera {
                    acg_lambda: c.rotation.lambda,
                    acg_eigenvalues: c.rotation.eigenvalues(),
                    t_mean: c.translation.mean,
                    t_scale: c.translation.scale,
                })
                .collect()
        };
        match self {
            Self::Independent(c) => DistributionRecord::Independent { cameras: cams(c) },
            Self::Mixture {
                local_fraction,
                local,
                broad,
            } => DistributionRecord::Initial {
                local_fraction: *local_fraction,
                local: local.iter().map(|c| c.record()).collect(),
                broad: cams(broad),
            },
            Self::Coupled(c) => DistributionRecord::Coupled {
                center: c.center.clone(),
                covariance_eigenvalues: c.eigenvalues.clone(),
            },
        }
    }
}

/// Weighted posterior mean of hypotheses: per camera the principal-eigenvector rotation mean
/// and the weighted mean translation (camera 1's normalised).
pub fn posterior_mean(samples: &[Hypothesis], weights: &[f64]) -> Hypothesis {
    let cameras = samples.first().map_or(0, |s| s.len());
    let total: f64 = weights.iter().sum();
    (0..cameras)
        .map(|k| {
            if k == 0 {
                return Isometry3::identity();
            }
            let rotations: Vec<UnitQuaternion<f64>> = samples.iter().map(|y| y[k].rotation).collect();
            let rotation = mean_rotation(&rotations, weights);
            let mut t = samples
                .iter()
                .zip(weights)
                .fold(Vector3::zeros(), |a, (y, w)| a + y[k].translation.vector * *w)
                / total;
            if k == 1 {
                t = t.normalize();
            }
            Isometry3::from_parts(Translation3::from(t), rotation)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn centre() -> Hypothesis {
        vec![
            Isometry3::identity(),
            Isometry3::from_parts(
                Translation3::new(0.6, 0.0, 0.8),
                UnitQuaternion::from_euler_angles(0.1, 1.2, 0.0),
            ),
            Isometry3::from_parts(
                Translation3::new(-0.5, 0.2, 2.0),
                UnitQuaternion::from_euler_angles(-0.2, 2.5, 0.1),
            ),
        ]
    }

    /// `E_q[p(y)/q(y)] = 1` for any normalised densities p, q with supp p ⊆ supp q: checks that
    /// two proposals' densities live on the same base measure and are normalised.
    fn ratio_mean(p: &Proposal, q: &Proposal, n: usize, rng: &mut ChaCha8Rng) -> f64 {
        (0..n)
            .map(|_| {
                let y = q.sample(rng);
                (p.log_density(&y) - q.log_density(&y)).exp()
            })
            .sum::<f64>()
            / n as f64
    }

    #[test]
    fn coupled_and_independent_densities_share_a_base_measure() {
        // Two cameras (a rotation and a direction): sample the broad prior, whose density is
        // exactly 1/(2π²) · 1/(4π), and check E_broad[coupled / broad] = 1, which holds only if
        // the coupled density, Jacobians included, is normalised on the same base measure.
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let c: Hypothesis = centre()[..2].to_vec();
        let d = Coupled::dimension(2);
        let coupled = Proposal::Coupled(Coupled::new(
            c,
            DVector::zeros(d),
            DMatrix::identity(d, d) * 0.5f64.powi(2),
        ));
        let broad = Proposal::Independent(Proposal::broad(2));
        let y = broad.sample(&mut rng);
        let exact = -(2.0 * std::f64::consts::PI.powi(2)).ln() - (4.0 * std::f64::consts::PI).ln();
        assert!(
            (broad.log_density(&y) - exact).abs() < 1e-3,
            "{} vs {exact}",
            broad.log_density(&y)
        );
        let m = ratio_mean(&coupled, &broad, 400_000, &mut rng);
        assert!((m - 1.0).abs() < 0.08, "E_broad[coupled/broad] = {m}");
    }

    #[test]
    fn coupled_refit_recovers_centre_and_spread() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let c = centre();
        let d = Coupled::dimension(3);
        let sigma = 0.02;
        let truth = Coupled::new(c.clone(), DVector::zeros(d), DMatrix::identity(d, d) * sigma * sigma);
        let samples: Vec<Hypothesis> = (0..20_000).map(|_| truth.sample(&mut rng)).collect();
        let mut start = c.clone();
        start[2].translation.vector.x += 0.01;
        let fit = Coupled::fit(&start, &samples, &vec![1.0; samples.len()], 1e-6);
        for (got, want) in fit.center.iter().zip(&c).skip(1) {
            assert!(got.rotation.angle_to(&want.rotation) < 1e-3);
            assert!((got.translation.vector - want.translation.vector).norm() < 2e-3);
        }
        for v in &fit.eigenvalues {
            assert!((v.sqrt() - sigma).abs() < 0.1 * sigma, "{}", v.sqrt());
        }
    }

    #[test]
    fn the_rotation_vector_and_its_jacobian_match_the_exponential_chart() {
        // Against nalgebra's rotation vector and the factor 2θ²/(1 − cos θ) written out, for
        // rotations from 10⁻⁸ rad to nearly π, each with both quaternion signs.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for angle in [1e-8, 1e-4, 0.3, 1.5, 2.9, std::f64::consts::PI - 1e-6] {
            for _ in 0..20 {
                let axis = nalgebra::Unit::new_normalize(Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal)));
                let q = UnitQuaternion::from_axis_angle(&axis, angle);
                let want_factor = if angle > 1e-6 {
                    2.0 * angle * angle / (1.0 - angle.cos())
                } else {
                    4.0
                };
                for q in [q, UnitQuaternion::new_unchecked(-q.into_inner())] {
                    let (omega, factor) = log_map(&q);
                    assert!(
                        (omega - q.scaled_axis()).norm() < 1e-9 * angle.max(1.0),
                        "{angle}: {omega}"
                    );
                    assert!((omega.norm() - angle).abs() < 1e-9, "{angle}: {}", omega.norm());
                    assert!(
                        (factor - want_factor).abs() < 1e-6 * want_factor,
                        "{angle}: {factor} against {want_factor}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_covariance_that_is_not_positive_definite_gives_the_density_of_what_is_sampled() {
        // A Laplace covariance can be singular; the proposal then samples a narrow isotropic
        // Gaussian (σ = 10⁻³), and its density must be that Gaussian's, not one of a matrix it
        // does not sample.
        let c = centre();
        let d = Coupled::dimension(3);
        let mut covariance = DMatrix::identity(d, d) * 1e-4;
        covariance[(0, 0)] = -1e-4;
        let g = Coupled::gaussian(c.clone(), covariance);
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let spread: f64 = (0..200)
            .map(|_| g.sample(&mut rng)[2].translation.vector - c[2].translation.vector)
            .map(|t| t.norm_squared() / 3.0)
            .sum::<f64>()
            / 200.0;
        assert!((spread.sqrt() - 1e-3).abs() < 2e-4, "σ sampled {}", spread.sqrt());
        // At the centre: the Gaussian's normaliser and the rotations' factor 4 per camera.
        let want = -0.5 * d as f64 * (2.0 * std::f64::consts::PI * 1e-6).ln() + 2.0 * 4f64.ln();
        let got = Proposal::Coupled(g).log_density(&c);
        assert!((got - want).abs() < 1e-9, "{got} against {want}");
    }

    fn random_covariance(d: usize, rng: &mut ChaCha8Rng) -> DMatrix<f64> {
        let a = DMatrix::from_fn(d, d, |_, _| rng.sample::<f64, _>(StandardNormal) * 0.01);
        &a * a.transpose() + DMatrix::identity(d, d) * 1e-5
    }

    #[test]
    fn the_quadratic_form_is_the_same_on_every_path() {
        // Dimensions 1–40: every block count of the AVX2 path (1–8) and the portable loop past
        // it. Against nalgebra's product to rounding, and the two paths to the bit.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for d in 1..=40 {
            let inverse = random_covariance(d, &mut rng);
            let mean = DVector::from_fn(d, |_, _| rng.sample::<f64, _>(StandardNormal));
            let precision = Precision::new(mean.clone(), &inverse);
            for _ in 0..5 {
                let delta = DVector::from_fn(d, |_, _| rng.sample::<f64, _>(StandardNormal));
                let e = &delta - &mean;
                let want = (e.transpose() * &inverse * &e)[0];
                let got = precision.quadratic_form(delta.as_slice());
                assert!(
                    (got - want).abs() <= 1e-12 * want.abs(),
                    "d = {d}: {got} against {want}"
                );
                let portable = precision.quadratic_form_portable(delta.as_slice());
                assert_eq!(got.to_bits(), portable.to_bits(), "d = {d}: {got} against {portable}");
            }
        }
    }

    #[test]
    fn gaussians_of_one_family_have_the_densities_of_their_own_covariances() {
        // The Laplace scales share one Σ⁻¹; each member's density, alone and in a mixture,
        // must be that of the Gaussian with its own covariance Σ·s², and it must sample the same.
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let c = centre();
        let d = Coupled::dimension(3);
        let covariance = random_covariance(d, &mut rng);
        let scales = [1.0, 3.0, 10.0];
        let family = Coupled::gaussians_at_scales(&c, &covariance, &scales);
        assert!(family.iter().all(|g| Arc::ptr_eq(&g.precision, &family[0].precision)));
        let alone: Vec<Coupled> = scales
            .iter()
            .map(|s| Coupled::gaussian(c.clone(), &covariance * (s * s)))
            .collect();
        let mixture = |local: Vec<Coupled>| Proposal::Mixture {
            local_fraction: 0.5,
            local: local.into_iter().map(Proposal::Coupled).collect(),
            broad: Proposal::broad(3),
        };
        let (shared, separate) = (mixture(family.clone()), mixture(alone.clone()));
        for g in &alone {
            for _ in 0..50 {
                let y = g.sample(&mut rng);
                for (f, a) in family.iter().zip(&alone) {
                    let (got, want) = (f.log_density(&y), a.log_density(&y));
                    assert!((got - want).abs() < 1e-9 * want.abs().max(1.0), "{got} against {want}");
                }
                let (got, want) = (shared.log_density(&y), separate.log_density(&y));
                assert!((got - want).abs() < 1e-9 * want.abs().max(1.0), "{got} against {want}");
            }
        }
        for (f, a) in family.iter().zip(&alone) {
            let (mut r1, mut r2) = (ChaCha8Rng::seed_from_u64(9), ChaCha8Rng::seed_from_u64(9));
            assert_eq!(f.sample(&mut r1), a.sample(&mut r2));
        }
    }

    #[test]
    fn a_batch_is_its_draws_one_by_one_whatever_the_threads() {
        // Every kind of proposal the sampler draws from: the initial mixture (coupled local
        // components and the broad prior), the paper's independent ACG / t, the coupled Gaussian.
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        let c = centre();
        let covariance = random_covariance(Coupled::dimension(3), &mut rng);
        let proposals = [
            Proposal::Mixture {
                local_fraction: 0.6,
                local: Coupled::gaussians_at_scales(&c, &covariance, &[1.0, 4.0])
                    .into_iter()
                    .map(Proposal::Coupled)
                    .collect(),
                broad: Proposal::broad(3),
            },
            Proposal::Independent(Proposal::around(&c, 0.1, 0.05)),
            Proposal::Coupled(Coupled::gaussian(c.clone(), covariance)),
        ];
        for (p, proposal) in proposals.iter().enumerate() {
            let mut one_by_one = ChaCha8Rng::seed_from_u64(11);
            let want: Vec<Hypothesis> = (0..300).map(|_| proposal.sample(&mut one_by_one)).collect();
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let mut batched = ChaCha8Rng::seed_from_u64(11);
                let got = pool.install(|| proposal.sample_batch(300, &mut batched));
                assert_eq!(got, want, "proposal {p}, {threads} threads");
                // The generator is left where the single draws leave it.
                assert_eq!(
                    batched.random::<u64>(),
                    one_by_one.clone().random::<u64>(),
                    "proposal {p}"
                );
            }
        }
    }
}
