//! The camera-pose distributions of Probabilistic Triangulation.
//!
//! **Angular central Gaussian** on unit quaternions (`S³`), `ACG(Λ)`: draw `z ~ N(0, Λ)` in
//! `R⁴` and return `q = z / ‖z‖`. Its density with respect to the uniform measure on `S³`
//! (total area `2π²`) is `p(q) = |Λ|^(-1/2) (qᵀΛ⁻¹q)^(-2) / (2π²)`. It is antipodally
//! symmetric, `p(q) = p(−q)`, which is exactly the double cover of rotations by quaternions.
//! The weighted maximum-likelihood `Λ` solves Tyler's (1987) fixed point
//! `Λ = 4 Σ wᵢ qᵢqᵢᵀ / (qᵢᵀΛ⁻¹qᵢ) / Σ wᵢ`, defined up to scale (normalised to `tr Λ = 4`).
//!
//! **Multivariate Student t** on translations (`R³`, `ν = 3`): `t = μ + L z / √(u/ν)` with
//! `z ~ N(0, I)`, `u ~ χ²_ν`, `LLᵀ = Σ`. Density
//! `Γ((ν+3)/2) / (Γ(ν/2) (νπ)^(3/2) |Σ|^(1/2)) · (1 + δ/ν)^(-(ν+3)/2)`, `δ = (t−μ)ᵀΣ⁻¹(t−μ)`.
//! The weighted refit is the EM iteration for fixed `ν`: `uᵢ = (ν+3)/(ν+δᵢ)`,
//! `μ = Σ wᵢuᵢtᵢ / Σ wᵢuᵢ`, `Σ = Σ wᵢuᵢ(tᵢ−μ)(tᵢ−μ)ᵀ / Σ wᵢ`.
//!
//! Camera 1's translation lives on the unit sphere (the gauge): it is drawn from the t and
//! normalised, and its density is that of the *direction*, `p(d) = ∫₀^∞ f(r d) r² dr`,
//! computed by quadrature along the ray.
//!
//! # Pitfalls
//! - The refits collapse onto a single sample when one weight dominates; both keep a floor
//!   on the eigenvalues (relative for `Λ`, absolute for `Σ`) so that the next iteration still
//!   explores.
//! - `q` and `−q` are one rotation: averaging quaternions must use the principal eigenvector
//!   of `Σ wᵢqᵢqᵢᵀ`, never the arithmetic mean.

use nalgebra::{Cholesky, Matrix3, Matrix4, SymmetricEigen, UnitQuaternion, Vector3, Vector4};
use rand::Rng;
use rand_distr::{ChiSquared, Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Degrees of freedom of the translation distributions.
pub const NU: f64 = 3.0;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AngularCentralGaussian {
    pub lambda: Matrix4<f64>,
    #[serde(skip)]
    cache: Option<AcgCache>,
}

#[derive(Clone, Debug, PartialEq)]
struct AcgCache {
    inverse: Matrix4<f64>,
    chol: Matrix4<f64>,
    log_norm: f64,
}

impl AngularCentralGaussian {
    pub fn new(lambda: Matrix4<f64>) -> Self {
        let mut d = Self { lambda, cache: None };
        d.prepare();
        d
    }

    /// The uniform distribution on rotations (`Λ = I`).
    pub fn uniform() -> Self {
        Self::new(Matrix4::identity())
    }

    /// Concentrated around `mean` with an angular spread of about `sigma_rad` (radians of
    /// rotation angle, per axis).
    pub fn around(mean: &UnitQuaternion<f64>, sigma_rad: f64) -> Self {
        let m = mean.into_inner().coords;
        // Rotation by angle θ moves the quaternion by θ/2; tangent variance relative to the
        // axis is (σ/2)².
        let s2 = (sigma_rad / 2.0).powi(2);
        let lambda = m * m.transpose() + (Matrix4::identity() - m * m.transpose()) * s2;
        Self::new(lambda)
    }

    fn prepare(&mut self) {
        let eig = SymmetricEigen::new(self.lambda);
        let det: f64 = eig.eigenvalues.iter().product();
        let inverse =
            eig.eigenvectors * Matrix4::from_diagonal(&eig.eigenvalues.map(|v| 1.0 / v)) * eig.eigenvectors.transpose();
        let chol = Cholesky::new(self.lambda)
            .map(|c| c.l())
            .unwrap_or_else(|| eig.eigenvectors * Matrix4::from_diagonal(&eig.eigenvalues.map(|v| v.max(0.0).sqrt())));
        let log_norm = -(2.0 * std::f64::consts::PI * std::f64::consts::PI).ln() - 0.5 * det.ln();
        self.cache = Some(AcgCache {
            inverse,
            chol,
            log_norm,
        });
    }

    fn cache(&self) -> &AcgCache {
        self.cache.as_ref().expect("the cache is built by every constructor")
    }

    pub fn sample(&self, rng: &mut impl Rng) -> UnitQuaternion<f64> {
        self.draw_of(Vector4::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal)))
    }

    /// The draw made of four standard normal deviates `z` (what [`Self::sample`] takes from
    /// the generator): `L z` normalised, `L` the Cholesky factor of Λ.
    pub fn draw_of(&self, z: Vector4<f64>) -> UnitQuaternion<f64> {
        let x = self.cache().chol * z;
        // nalgebra's Quaternion::from(Vector4) reads (i, j, k, w).
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::from(x))
    }

    pub fn log_density(&self, q: &UnitQuaternion<f64>) -> f64 {
        let v = q.into_inner().coords;
        let c = self.cache();
        c.log_norm - 2.0 * (v.transpose() * c.inverse * v)[0].ln()
    }

    /// Weighted Tyler fixed point; eigenvalues floored at `floor × largest`.
    pub fn fit(samples: &[UnitQuaternion<f64>], weights: &[f64], floor: f64, start: &Self) -> Self {
        let total: f64 = weights.iter().sum();
        let mut lambda = start.lambda;
        if total.is_nan() || total <= 0.0 {
            return start.clone();
        }
        for _ in 0..30 {
            let inverse = match lambda.try_inverse() {
                Some(i) => i,
                None => break,
            };
            let mut next = Matrix4::zeros();
            for (q, &w) in samples.iter().zip(weights) {
                if w <= 0.0 {
                    continue;
                }
                let v = q.into_inner().coords;
                let d = (v.transpose() * inverse * v)[0].max(1e-300);
                next += v * v.transpose() * (w / d);
            }
            next *= 4.0 / total;
            next = floor_eigenvalues(&next, floor);
            next *= 4.0 / next.trace();
            let change = (next - lambda).norm();
            lambda = next;
            if change < 1e-10 {
                break;
            }
        }
        Self::new(lambda)
    }

    /// The principal axis of `Λ`: the distribution's mode.
    pub fn mode(&self) -> UnitQuaternion<f64> {
        let eig = SymmetricEigen::new(self.lambda);
        let (i, _) = eig
            .eigenvalues
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .expect("4 eigenvalues");
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::from(eig.eigenvectors.column(i).into_owned()))
    }

    /// Eigenvalues of `Λ`, ascending.
    pub fn eigenvalues(&self) -> [f64; 4] {
        let mut e: Vec<f64> = SymmetricEigen::new(self.lambda).eigenvalues.iter().copied().collect();
        e.sort_by(f64::total_cmp);
        [e[0], e[1], e[2], e[3]]
    }
}

fn floor_eigenvalues(m: &Matrix4<f64>, floor: f64) -> Matrix4<f64> {
    let sym = (m + m.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym);
    let max = eig.eigenvalues.max();
    let values = eig.eigenvalues.map(|v| v.max(floor * max).max(1e-300));
    eig.eigenvectors * Matrix4::from_diagonal(&values) * eig.eigenvectors.transpose()
}

/// Weighted average rotation: the principal eigenvector of `Σ wᵢ qᵢqᵢᵀ` (sign-invariant).
pub fn mean_rotation(samples: &[UnitQuaternion<f64>], weights: &[f64]) -> UnitQuaternion<f64> {
    let mut m = Matrix4::zeros();
    for (q, &w) in samples.iter().zip(weights) {
        let v = q.into_inner().coords;
        m += v * v.transpose() * w;
    }
    AngularCentralGaussian { lambda: m, cache: None }.mode()
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudentT {
    pub mean: Vector3<f64>,
    pub scale: Matrix3<f64>,
    #[serde(skip)]
    cache: Option<(Matrix3<f64>, Matrix3<f64>, f64)>,
}

impl StudentT {
    pub fn new(mean: Vector3<f64>, scale: Matrix3<f64>) -> Self {
        let sym = (scale + scale.transpose()) * 0.5;
        let chol = Cholesky::new(sym)
            .map(|c| c.l())
            .unwrap_or_else(|| Matrix3::identity() * 1e-6);
        let inverse = sym.try_inverse().unwrap_or_else(Matrix3::identity);
        let det = sym.determinant().max(1e-300);
        let ln_gamma = statrs::function::gamma::ln_gamma;
        let log_norm =
            ln_gamma((NU + 3.0) / 2.0) - ln_gamma(NU / 2.0) - 1.5 * (NU * std::f64::consts::PI).ln() - 0.5 * det.ln();
        Self {
            mean,
            scale: sym,
            cache: Some((chol, inverse, log_norm)),
        }
    }

    pub fn isotropic(mean: Vector3<f64>, sigma: f64) -> Self {
        Self::new(mean, Matrix3::identity() * sigma * sigma)
    }

    fn cache(&self) -> &(Matrix3<f64>, Matrix3<f64>, f64) {
        self.cache.as_ref().expect("the cache is built by every constructor")
    }

    pub fn sample(&self, rng: &mut impl Rng) -> Vector3<f64> {
        let z = Vector3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
        self.draw_of(z, Self::chi_squared(rng))
    }

    /// A χ²(ν) deviate, the scale mixture's part of a draw.
    pub fn chi_squared(rng: &mut impl Rng) -> f64 {
        ChiSquared::new(NU).expect("ν > 0").sample(rng)
    }

    /// The draw made of three standard normal deviates `z` and a χ²(ν) deviate `u` (what
    /// [`Self::sample`] takes from the generator, in that order): `μ + L z / √(u/ν)`.
    pub fn draw_of(&self, z: Vector3<f64>, u: f64) -> Vector3<f64> {
        self.mean + self.cache().0 * z / (u / NU).sqrt()
    }

    pub fn log_density(&self, t: &Vector3<f64>) -> f64 {
        let (_, inverse, log_norm) = self.cache();
        let d = t - self.mean;
        let delta = (d.transpose() * inverse * d)[0];
        log_norm - (NU + 3.0) / 2.0 * (1.0 + delta / NU).ln()
    }

    /// Log density of the direction `d` (unit) of a sample: `log ∫₀^∞ f(r d) r² dr`.
    ///
    /// With ν = 3 the integrand is `ν³ r² / (a r² − 2 b r + C)³` (`a = dᵀΣ⁻¹d`,
    /// `b = dᵀΣ⁻¹μ`, `C = ν + μᵀΣ⁻¹μ`), a rational function: completing the square,
    /// `a r² − 2 b r + C = a((r − r₀)² + h²)`, and the integral has a closed form in
    /// `atan`. [`Self::log_direction_density_quadrature`] checks it.
    pub fn log_direction_density(&self, d: &Vector3<f64>) -> f64 {
        const { assert!(NU == 3.0, "the closed form is for ν = 3") };
        let (_, inverse, log_norm) = self.cache();
        let a = (d.transpose() * inverse * d)[0];
        let b = (d.transpose() * inverse * self.mean)[0];
        let c = NU + (self.mean.transpose() * inverse * self.mean)[0];
        let r0 = b / a;
        let h2 = ((a * c - b * b) / (a * a)).max(1e-300);
        let h = h2.sqrt();
        let s = -r0;
        let q = s * s + h2;
        let f0 = s / (4.0 * h2 * q * q) + 3.0 * s / (8.0 * h2 * h2 * q) + 3.0 / (8.0 * h2 * h2 * h) * (s / h).atan();
        let pi = std::f64::consts::PI;
        let j0 = 3.0 * pi / (16.0 * h2 * h2 * h) - f0;
        let j1 = 1.0 / (4.0 * q * q);
        let g = s / (2.0 * h2 * q) + (s / h).atan() / (2.0 * h2 * h);
        let j2 = (pi / (4.0 * h2 * h) - g) - h2 * j0;
        let integral = (j2 + 2.0 * r0 * j1 + r0 * r0 * j0) / (a * a * a);
        log_norm + (NU.powi(3) * integral).max(1e-300).ln()
    }

    /// [`Self::log_direction_density`] by quadrature along the ray (slow; the reference).
    pub fn log_direction_density_quadrature(&self, d: &Vector3<f64>) -> f64 {
        let (_, inverse, log_norm) = self.cache();
        let a = (d.transpose() * inverse * d)[0];
        let b = (d.transpose() * inverse * self.mean)[0];
        let c = (self.mean.transpose() * inverse * self.mean)[0];
        let r0 = (b / a).max(0.0);
        let width = 1.0 / a.sqrt();
        let upper = r0 + 400.0 * width;
        let n = 200_000;
        let h = upper / n as f64;
        let mut sum = 0.0;
        for i in 0..=n {
            let r = i as f64 * h;
            let delta = (a * r * r - 2.0 * b * r + c).max(0.0);
            let f = (1.0 + delta / NU).powf(-(NU + 3.0) / 2.0) * r * r;
            sum += if i == 0 || i == n { 0.5 * f } else { f };
        }
        log_norm + (sum * h).max(1e-300).ln()
    }

    /// Weighted EM refit (fixed ν); scale eigenvalues floored at `floor²`.
    pub fn fit(samples: &[Vector3<f64>], weights: &[f64], floor: f64, start: &Self) -> Self {
        let total: f64 = weights.iter().sum();
        if total.is_nan() || total <= 0.0 {
            return start.clone();
        }
        // Samples of weight 0 add exact zeros to every sum below: leaving them out changes no
        // bit, and a refit on one batch of several gives most samples weight 0.
        let (samples, weights): (Vec<Vector3<f64>>, Vec<f64>) = samples
            .iter()
            .zip(weights)
            .filter(|(_, &w)| w > 0.0)
            .map(|(t, &w)| (*t, w))
            .unzip();
        let mut current = start.clone();
        for _ in 0..20 {
            let (_, inverse, _) = current.cache();
            let mut wu_sum = 0.0;
            let mut mean = Vector3::zeros();
            let us: Vec<f64> = samples
                .iter()
                .map(|t| {
                    let d = t - current.mean;
                    (NU + 3.0) / (NU + (d.transpose() * inverse * d)[0])
                })
                .collect();
            for ((t, &w), &u) in samples.iter().zip(&weights).zip(&us) {
                wu_sum += w * u;
                mean += t * (w * u);
            }
            mean /= wu_sum;
            let mut scale = Matrix3::zeros();
            for ((t, &w), &u) in samples.iter().zip(&weights).zip(&us) {
                let d = t - mean;
                scale += d * d.transpose() * (w * u);
            }
            scale /= total;
            let eig = SymmetricEigen::new((scale + scale.transpose()) * 0.5);
            let values = eig.eigenvalues.map(|v| v.max(floor * floor));
            let scale = eig.eigenvectors * Matrix3::from_diagonal(&values) * eig.eigenvectors.transpose();
            let next = Self::new(mean, scale);
            let change = (next.mean - current.mean).norm() + (next.scale - current.scale).norm();
            current = next;
            if change < 1e-12 {
                break;
            }
        }
        current
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn acg_density_integrates_to_one() {
        // Monte Carlo over the uniform distribution: E_uniform[p(q)] · area... equivalently
        // E_uniform[p(q) / p_uniform(q)] = 1.
        let acg = AngularCentralGaussian::new(Matrix4::from_diagonal(&Vector4::new(3.0, 0.5, 0.3, 0.2)));
        let uniform = AngularCentralGaussian::uniform();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let n = 200_000;
        let mean: f64 = (0..n)
            .map(|_| {
                let q = uniform.sample(&mut rng);
                (acg.log_density(&q) - uniform.log_density(&q)).exp()
            })
            .sum::<f64>()
            / n as f64;
        assert!((mean - 1.0).abs() < 0.02, "{mean}");
    }

    #[test]
    fn acg_samples_match_its_second_moment_and_refit_recovers_lambda() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let truth = AngularCentralGaussian::new(Matrix4::from_diagonal(&Vector4::new(2.5, 1.0, 0.4, 0.1)));
        let samples: Vec<_> = (0..20_000).map(|_| truth.sample(&mut rng)).collect();
        let weights = vec![1.0; samples.len()];
        let fit = AngularCentralGaussian::fit(&samples, &weights, 1e-9, &AngularCentralGaussian::uniform());
        let scaled = truth.lambda * (4.0 / truth.lambda.trace());
        assert!(
            (fit.lambda - scaled).norm() < 0.05 * scaled.norm(),
            "{:?} vs {:?}",
            fit.lambda,
            scaled
        );
    }

    #[test]
    fn concentrated_acg_spreads_as_its_construction_says() {
        // ACG(m mᵀ + s²(I − m mᵀ)) is, by definition, the direction of z∥ m + w with
        // z∥ ~ N(0, 1) and w ~ N(0, s² I) orthogonal to m: its rotation angle from m is
        // 2·atan(‖w‖ / |z∥|). Heavy-tailed (a ratio of normals), so compare medians.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mean = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
        let sigma = 5f64.to_radians();
        let acg = AngularCentralGaussian::around(&mean, sigma);
        let n = 20_000;
        let mut angles: Vec<f64> = (0..n).map(|_| acg.sample(&mut rng).angle_to(&mean)).collect();
        let s = sigma / 2.0;
        let mut reference: Vec<f64> = (0..n)
            .map(|_| {
                let along: f64 = rng.sample(StandardNormal);
                let w = Vector3::from_fn(|_, _| s * rng.sample::<f64, _>(StandardNormal));
                2.0 * (w.norm() / along.abs()).atan()
            })
            .collect();
        angles.sort_by(f64::total_cmp);
        reference.sort_by(f64::total_cmp);
        let (a, b) = (angles[n / 2], reference[n / 2]);
        assert!(
            (a - b).abs() < 0.03 * b,
            "median {}° vs {}°",
            a.to_degrees(),
            b.to_degrees()
        );
        assert!(acg.mode().angle_to(&mean) < 1e-9);
    }

    #[test]
    fn student_t_moments_density_and_refit() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let scale = Matrix3::new(0.5, 0.1, 0.0, 0.1, 0.3, 0.05, 0.0, 0.05, 0.2);
        let truth = StudentT::new(Vector3::new(1.0, -2.0, 0.5), scale);
        let samples: Vec<_> = (0..40_000).map(|_| truth.sample(&mut rng)).collect();
        // ν = 3: covariance = Σ ν/(ν−2) = 3Σ.
        let mean = samples.iter().sum::<Vector3<f64>>() / samples.len() as f64;
        assert!((mean - truth.mean).norm() < 0.03, "{mean:?}");
        let fit = StudentT::fit(
            &samples,
            &vec![1.0; samples.len()],
            1e-6,
            &StudentT::isotropic(Vector3::zeros(), 1.0),
        );
        assert!(
            (fit.mean - truth.mean).norm() < 0.02 && (fit.scale - scale).norm() < 0.03,
            "{:?}",
            fit
        );
        // The density integrates to one (importance sampling from itself vs a wide Gaussian box).
        let wide = StudentT::isotropic(truth.mean, 2.0);
        let n = 100_000;
        let integral: f64 = (0..n)
            .map(|_| {
                let t = wide.sample(&mut rng);
                (truth.log_density(&t) - wide.log_density(&t)).exp()
            })
            .sum::<f64>()
            / n as f64;
        assert!((integral - 1.0).abs() < 0.02, "{integral}");
    }

    #[test]
    fn closed_form_direction_density_matches_quadrature() {
        let t = StudentT::new(
            Vector3::new(0.8, 0.3, -0.2),
            Matrix3::new(0.2, 0.05, 0.0, 0.05, 0.1, 0.02, 0.0, 0.02, 0.3),
        );
        for d in [
            Vector3::new(1.0, 0.2, 0.0),
            Vector3::new(-0.3, 1.0, 0.4),
            Vector3::new(-1.0, -0.2, 0.1),
            Vector3::new(0.0, 0.0, 1.0),
        ] {
            let d = d.normalize();
            let (a, b) = (t.log_direction_density(&d), t.log_direction_density_quadrature(&d));
            assert!((a - b).abs() < 1e-4, "{d:?}: {a} vs {b}");
        }
    }

    #[test]
    fn direction_density_matches_normalised_samples() {
        // Histogram-free check: E_{d ~ projected t}[1 / p(d)] = area of S² = 4π.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let t = StudentT::isotropic(Vector3::new(0.8, 0.3, 0.1), 0.4);
        let n = 50_000;
        let mean: f64 = (0..n)
            .map(|_| {
                let d = t.sample(&mut rng).normalize();
                (-t.log_direction_density(&d)).exp()
            })
            .sum::<f64>()
            / n as f64;
        assert!(
            (mean - 4.0 * std::f64::consts::PI).abs() < 0.05 * 4.0 * std::f64::consts::PI,
            "{mean}"
        );
    }
}
