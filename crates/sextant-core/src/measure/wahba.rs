//! Attitude from matched star vectors: Wahba's problem, by SVD and by QUEST, with covariance.
//!
//! # Problem
//! Given unit vectors `b_i` measured in the sensor frame, the matching catalog directions `r_i`
//! in ICRF, and each measurement's angular standard deviation `σ_i` (radians), find the rotation
//! `A = inertial_from_sensor` minimising `Σ w_i |r_i − A b_i|²` with `w_i = 1/σ_i²`.
//!
//! - [`solve_svd`]: Markley (1988): `B = Σ w_i r_i b_iᵀ = U S Vᵀ`, `A = U diag(1, 1, det U det V) Vᵀ`.
//! - [`solve_quest`]: Shuster & Oh (1981): the largest eigenvalue of Davenport's `K` by Newton's
//!   method on its characteristic polynomial from `λ₀ = Σ w_i`, then the quaternion from the
//!   Gibbs vector; the sequential rotation of the reference frame is applied when the rotation
//!   is near 180° about an axis (where the Gibbs vector diverges).
//!
//! # Covariance
//! With the QUEST measurement model (each `b_i` perturbed isotropically by `σ_i` in the plane
//! perpendicular to it), the covariance of the small rotation error `φ` (sensor frame, radians,
//! `A_true = A_est · exp([φ×])`) is `P = (Σ w_i (I − b_i b_iᵀ))⁻¹` (Shuster 1990). Its z-z term is
//! the roll variance, x-x and y-y the cross-boresight ones (`docs/conventions.md`).
//!
//! # References
//! F. L. Markley, "Attitude determination using vector observations and the singular value
//! decomposition", J. Astronautical Sciences 36(3), 245–258, 1988. M. D. Shuster, S. D. Oh,
//! "Three-axis attitude determination from vector observations", J. Guidance and Control 4(1),
//! 70–77, 1981. M. D. Shuster, "Kalman filtering of spacecraft attitude and the QUEST model",
//! J. Astronautical Sciences 38(3), 377–393, 1990.

use crate::attitude::Attitude;
use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// One matched star: the measured and the reference direction and the measurement's noise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VectorPair {
    /// Measured unit vector, sensor frame.
    pub body: Vector3<f64>,
    /// Reference unit vector, ICRF.
    pub reference: Vector3<f64>,
    /// Angular standard deviation of the measurement, radians.
    pub sigma_rad: f64,
}

/// Why no attitude could be computed. Typed, never a panic.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum WahbaError {
    /// Fewer than two pairs.
    #[error("{0} vector pairs: at least 2 non-parallel ones are needed")]
    TooFewVectors(usize),
    /// A vector or sigma is NaN or infinite, or a sigma is not positive.
    #[error("pair {0} has a non-finite vector or a non-positive sigma")]
    NonFinite(usize),
    /// A vector is not of unit length (within 1e-6).
    #[error("pair {0} has a vector of length {1}, expected 1")]
    NotUnit(usize, f64),
    /// All vectors are (anti)parallel: the rotation about them is unobservable.
    #[error("the vectors are parallel: the attitude is not determined")]
    Degenerate,
}

/// An attitude with its uncertainty and fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeSolution {
    /// The attitude, `inertial_from_sensor`.
    pub attitude: Attitude,
    /// Covariance of the rotation error in the sensor frame, rad² (x, y cross-boresight, z roll).
    pub covariance_rad2: Matrix3<f64>,
    /// `Σ w_i |r_i − A b_i|²`: χ²-distributed with 2n − 3 degrees of freedom for honest sigmas.
    pub loss: f64,
    /// Number of pairs used.
    pub matched: usize,
}

/// The 99 % point of the standard normal distribution.
const Z_99: f64 = 2.326_347_874;

/// The `p` quantile of χ² with `dof` degrees of freedom, `z` being the standard normal quantile
/// of `p` (Wilson–Hilferty: `dof · (1 − 2/(9 dof) + z·sqrt(2/(9 dof)))³`, within 1 % of the exact
/// 99 % point from 3 degrees of freedom on).
pub fn chi_square_quantile(dof: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * dof);
    dof * (1.0 - a + z * a.sqrt()).powi(3)
}

impl AttitudeSolution {
    /// The a posteriori variance factor to scale [`covariance_rad2`](Self::covariance_rad2) by:
    /// `loss / (2n − 3)` when the loss rejects the sigmas (above χ²'s 99 % point with `2n − 3`
    /// degrees of freedom), else 1. Residuals larger than the centroid covariances say (smear
    /// the model does not know, an unresolved double) then widen the covariance; a loss that is
    /// merely on the high side of its own distribution does not. (Scaling by
    /// `max(1, loss / dof)` on every frame would inflate honest covariances by 14–21 % on
    /// average at 5–10 stars, 4 % at 100, since the maximum of a ratio whose mean is 1 has a
    /// mean above 1.)
    pub fn variance_factor(&self) -> f64 {
        let dof = (2 * self.matched).saturating_sub(3).max(1) as f64;
        if self.loss > chi_square_quantile(dof, Z_99) {
            self.loss / dof
        } else {
            1.0
        }
    }
}

fn check(pairs: &[VectorPair]) -> Result<(), WahbaError> {
    if pairs.len() < 2 {
        return Err(WahbaError::TooFewVectors(pairs.len()));
    }
    for (i, p) in pairs.iter().enumerate() {
        if !(p.body.iter().chain(p.reference.iter()).all(|x| x.is_finite())
            && p.sigma_rad.is_finite()
            && p.sigma_rad > 0.0)
        {
            return Err(WahbaError::NonFinite(i));
        }
        for n in [p.body.norm(), p.reference.norm()] {
            if (n - 1.0).abs() > 1e-6 {
                return Err(WahbaError::NotUnit(i, n));
            }
        }
    }
    Ok(())
}

/// `Σ w_i (I − b_i b_iᵀ)`, the Fisher information of the rotation; errors when singular.
fn information(pairs: &[VectorPair]) -> Result<Matrix3<f64>, WahbaError> {
    let mut info = Matrix3::zeros();
    for p in pairs {
        let w = 1.0 / (p.sigma_rad * p.sigma_rad);
        info += (Matrix3::identity() - p.body * p.body.transpose()) * w;
    }
    // Parallel vectors leave the rotation about them unobservable: the smallest eigenvalue is
    // ~0 relative to the largest.
    let eig = info.symmetric_eigenvalues();
    let (lo, hi) = (eig.min(), eig.max());
    if !(lo > 1e-9 * hi) {
        return Err(WahbaError::Degenerate);
    }
    Ok(info)
}

fn finish(pairs: &[VectorPair], a: Rotation3<f64>) -> Result<AttitudeSolution, WahbaError> {
    let info = information(pairs)?;
    let cov = info.try_inverse().ok_or(WahbaError::Degenerate)?;
    let loss = pairs.iter().map(|p| (p.reference - a * p.body).norm_squared() / (p.sigma_rad * p.sigma_rad)).sum();
    Ok(AttitudeSolution {
        attitude: Attitude::from_unit_quaternion(UnitQuaternion::from_rotation_matrix(&a)),
        covariance_rad2: (cov + cov.transpose()) * 0.5,
        loss,
        matched: pairs.len(),
    })
}

/// The attitude profile matrix `B = Σ w_i r_i b_iᵀ`.
fn profile(pairs: &[VectorPair]) -> Matrix3<f64> {
    pairs.iter().map(|p| p.reference * p.body.transpose() / (p.sigma_rad * p.sigma_rad)).sum()
}

/// Wahba's problem by the singular value decomposition (Markley 1988).
pub fn solve_svd(pairs: &[VectorPair]) -> Result<AttitudeSolution, WahbaError> {
    check(pairs)?;
    information(pairs)?;
    let svd = profile(pairs).svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else { return Err(WahbaError::Degenerate) };
    let d = u.determinant() * v_t.determinant();
    let a = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t;
    finish(pairs, Rotation3::from_matrix_unchecked(a))
}

/// Wahba's problem by QUEST (Shuster & Oh 1981), with sequential rotations near 180°.
pub fn solve_quest(pairs: &[VectorPair]) -> Result<AttitudeSolution, WahbaError> {
    check(pairs)?;
    information(pairs)?;
    // Rotating the reference frame by 180° about x, y or z moves the solution away from the
    // Gibbs singularity; try the identity first and take the best-conditioned one.
    let flips = [
        Matrix3::identity(),
        Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0)),
        Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, -1.0)),
        Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0)),
    ];
    let b0 = profile(pairs);
    let lambda0: f64 = pairs.iter().map(|p| 1.0 / (p.sigma_rad * p.sigma_rad)).sum();
    let mut best: Option<(f64, Rotation3<f64>)> = None;
    for flip in flips {
        // References rotated by `flip` (a 180° rotation): B' = flip · B.
        let b = flip * b0;
        let s = b + b.transpose();
        let z = Vector3::new(b[(1, 2)] - b[(2, 1)], b[(2, 0)] - b[(0, 2)], b[(0, 1)] - b[(1, 0)]);
        let sigma = b.trace();
        let kappa = s.cofactor_trace();
        let delta = s.determinant();
        let (a_, b_, c_, d_) = (
            sigma * sigma - kappa,
            sigma * sigma + z.norm_squared(),
            delta + (z.transpose() * s * z)[0],
            (z.transpose() * s * s * z)[0],
        );
        // Newton on the characteristic polynomial f(λ) = (λ² − a)(λ² − b) − cλ + cσ − d.
        let mut lam = lambda0;
        for _ in 0..50 {
            let f = (lam * lam - a_) * (lam * lam - b_) - c_ * lam + c_ * sigma - d_;
            let df = 2.0 * lam * (2.0 * lam * lam - a_ - b_) - c_;
            if df == 0.0 {
                break;
            }
            let step = f / df;
            lam -= step;
            if step.abs() < 1e-15 * lambda0 {
                break;
            }
        }
        // Gibbs vector y = [(λ + σ)I − S]⁻¹ z; conditioning = |det|.
        let m = Matrix3::identity() * (lam + sigma) - s;
        let det = m.determinant();
        let Some(inv) = m.try_inverse() else { continue };
        let y = inv * z;
        let q = Quaternion::from_parts(1.0, y);
        let uq = UnitQuaternion::from_quaternion(q);
        // QUEST's quaternion maps reference to body (Shuster's attitude matrix); ours maps body
        // to reference: invert, then undo the flip of the references.
        let a_flipped = uq.to_rotation_matrix().inverse();
        let a = Rotation3::from_matrix_unchecked(flip.transpose() * a_flipped.into_inner());
        let score = det.abs() / (lambda0 * lambda0 * lambda0);
        if best.as_ref().is_none_or(|(s0, _)| score > *s0) {
            best = Some((score, a));
        }
        if score > 1e-3 {
            break;
        }
    }
    let (_, a) = best.ok_or(WahbaError::Degenerate)?;
    finish(pairs, a)
}

/// Attitude error of `estimate` against `truth` as `(cross_boresight, roll)` in arcseconds: the
/// rotation `truthᵀ · estimate` as a rotation vector in the sensor frame; cross-boresight is its
/// x-y magnitude, roll its z component.
pub fn attitude_error_arcsec(estimate: &Attitude, truth: &Attitude) -> (f64, f64) {
    let err = truth.sensor_from_inertial() * estimate.inertial_from_sensor();
    let phi = err.scaled_axis();
    let to_arcsec = crate::units::ARCSEC_PER_RAD;
    (phi.x.hypot(phi.y) * to_arcsec, phi.z * to_arcsec)
}

trait CofactorTrace {
    fn cofactor_trace(&self) -> f64;
}

impl CofactorTrace for Matrix3<f64> {
    /// `tr(adj S)`: the sum of the principal 2x2 minors.
    fn cofactor_trace(&self) -> f64 {
        let m = self;
        (m[(1, 1)] * m[(2, 2)] - m[(1, 2)] * m[(2, 1)])
            + (m[(0, 0)] * m[(2, 2)] - m[(0, 2)] * m[(2, 0)])
            + (m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;
    use rand_distr::StandardNormal;

    fn random_unit(rng: &mut impl Rng) -> Vector3<f64> {
        let v = Vector3::new(rng.sample(StandardNormal), rng.sample(StandardNormal), rng.sample(StandardNormal));
        v.normalize()
    }

    /// Stars within a 10° cone around the boresight (+z), seen at `truth`, with noise `sigma`.
    fn scene(truth: &Attitude, n: usize, sigma: f64, rng: &mut impl Rng) -> Vec<VectorPair> {
        (0..n)
            .map(|_| {
                let b_true = Vector3::new(rng.random::<f64>() * 0.35 - 0.175, rng.random::<f64>() * 0.35 - 0.175, 1.0)
                    .normalize();
                let r = truth.inertial_from_sensor() * b_true;
                // Perturb in the tangent plane.
                let e1 = b_true.cross(&Vector3::x()).normalize();
                let e2 = b_true.cross(&e1);
                let z1: f64 = rng.sample(StandardNormal);
                let z2: f64 = rng.sample(StandardNormal);
                let body = (b_true + e1 * (sigma * z1) + e2 * (sigma * z2)).normalize();
                VectorPair { body, reference: r, sigma_rad: sigma }
            })
            .collect()
    }

    #[test]
    fn chi_square_quantile_matches_tabulated_points() {
        // χ²(0.99) from tables: dof 3 → 11.345, 7 → 18.475, 13 → 27.688, 30 → 50.892.
        for (dof, q) in [(3.0, 11.345), (7.0, 18.475), (13.0, 27.688), (30.0, 50.892)] {
            let got = chi_square_quantile(dof, Z_99);
            assert!((got / q - 1.0).abs() < 0.01, "dof {dof}: {got} vs {q}");
        }
    }

    #[test]
    fn the_variance_factor_leaves_honest_sigmas_alone_and_catches_optimistic_ones() {
        let mut rng = crate::rng::stream(11, &[]);
        let truth = Attitude::from_ra_dec_roll_deg(40.0, 10.0, 5.0).unwrap();
        let sigma = 1e-5;
        let (mut honest, mut optimistic, mut scaled) = (0.0, 0.0, 0);
        let trials = 2000;
        for _ in 0..trials {
            // 6 stars: 9 degrees of freedom.
            let pairs = scene(&truth, 6, sigma, &mut rng);
            let s = solve_svd(&pairs).unwrap();
            honest += s.variance_factor() / trials as f64;
            scaled += usize::from(s.variance_factor() > 1.0);
            // The same scene claimed at half its real noise: the loss is 4× too large.
            let claimed: Vec<_> = pairs.iter().map(|p| VectorPair { sigma_rad: sigma / 2.0, ..*p }).collect();
            let s = solve_svd(&claimed).unwrap();
            optimistic += s.variance_factor() / trials as f64;
        }
        // 1 % of honest frames are scaled (binomial sd 0.22 % at 2000 trials; 5 sd bound), and
        // then by a factor of ~2.4, so the mean stays within 5 % of 1.
        assert!((scaled as f64 / trials as f64) < 0.01 + 5.0 * (0.01f64 * 0.99 / trials as f64).sqrt(), "{scaled}");
        assert!(honest < 1.05, "mean factor on honest sigmas {honest}");
        // Half the sigma: the loss is ~4 dof, so the factor restores ~4 on average; most frames
        // exceed the 99 % point (21.7 at 9 dof, 2.4 dof), the rest keep 1.
        assert!(optimistic > 3.3 && optimistic < 4.5, "mean factor on halved sigmas {optimistic}");
    }

    #[test]
    fn noise_free_scenes_are_solved_exactly_by_both() {
        let mut rng = crate::rng::stream(1, &[]);
        for k in 0..200 {
            let q = UnitQuaternion::from_quaternion(Quaternion::from_parts(
                rng.random::<f64>() - 0.5,
                random_unit(&mut rng),
            ));
            let truth = Attitude::from_unit_quaternion(if k == 0 {
                UnitQuaternion::from_scaled_axis(Vector3::x() * std::f64::consts::PI)
            } else {
                q
            });
            let pairs = scene(&truth, 6, 1e-12, &mut rng);
            for sol in [solve_svd(&pairs).unwrap(), solve_quest(&pairs).unwrap()] {
                assert!(sol.attitude.angle_to(&truth) < 1e-9, "k {k}: {}", sol.attitude.angle_to(&truth));
            }
        }
    }

    /// The covariance is honest: the normalised squared attitude error φᵀ P⁻¹ φ averages 3.
    /// Over 2,000 scenes its mean has standard error sqrt(6/2000) = 0.055; the bound is 4 SE.
    #[test]
    fn covariance_is_honest_and_both_solvers_agree() {
        let mut rng = crate::rng::stream(2, &[]);
        let sigma = 5e-5; // 10 arcsec
        let mut nees = 0.0;
        let trials = 2000;
        for _ in 0..trials {
            let truth = Attitude::from_unit_quaternion(UnitQuaternion::from_scaled_axis(
                random_unit(&mut rng) * rng.random::<f64>() * 3.0,
            ));
            let pairs = scene(&truth, 8, sigma, &mut rng);
            let svd = solve_svd(&pairs).unwrap();
            let quest = solve_quest(&pairs).unwrap();
            assert!(svd.attitude.angle_to(&quest.attitude) < 1e-9);
            let err = truth.sensor_from_inertial() * svd.attitude.inertial_from_sensor();
            let phi = err.scaled_axis();
            let p_inv = svd.covariance_rad2.try_inverse().unwrap();
            nees += (phi.transpose() * p_inv * phi)[0];
        }
        let mean = nees / f64::from(trials);
        assert!((mean - 3.0).abs() < 4.0 * (6.0f64 / f64::from(trials)).sqrt(), "mean NEES {mean}");
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        let x = Vector3::x();
        let y = Vector3::y();
        let ok = VectorPair { body: x, reference: x, sigma_rad: 1e-4 };
        assert_eq!(solve_svd(&[ok]).unwrap_err(), WahbaError::TooFewVectors(1));
        assert_eq!(solve_quest(&[]).unwrap_err(), WahbaError::TooFewVectors(0));
        let nan = VectorPair { body: Vector3::new(f64::NAN, 0.0, 1.0), ..ok };
        assert_eq!(solve_svd(&[ok, nan]).unwrap_err(), WahbaError::NonFinite(1));
        let zero_sigma = VectorPair { body: y, reference: y, sigma_rad: 0.0 };
        assert_eq!(solve_quest(&[ok, zero_sigma]).unwrap_err(), WahbaError::NonFinite(1));
        let long = VectorPair { body: x * 2.0, ..ok };
        assert!(matches!(solve_svd(&[ok, long]), Err(WahbaError::NotUnit(1, _))));
        // Duplicated and antiparallel vectors: degenerate, not a wrong answer.
        assert_eq!(solve_svd(&[ok, ok, ok]).unwrap_err(), WahbaError::Degenerate);
        let anti = VectorPair { body: -x, reference: -x, sigma_rad: 1e-4 };
        assert_eq!(solve_quest(&[ok, anti]).unwrap_err(), WahbaError::Degenerate);
    }

    #[test]
    fn errors_split_into_cross_boresight_and_roll() {
        let truth = Attitude::from_ra_dec_roll_deg(40.0, 10.0, 5.0).unwrap();
        let tilt = Attitude::from_unit_quaternion(
            truth.inertial_from_sensor() * UnitQuaternion::from_scaled_axis(Vector3::x() * 1e-5),
        );
        let (cb, roll) = attitude_error_arcsec(&tilt, &truth);
        assert!((cb - 2.0627).abs() < 1e-3 && roll.abs() < 1e-9, "{cb} {roll}");
        let rolled = Attitude::from_unit_quaternion(
            truth.inertial_from_sensor() * UnitQuaternion::from_scaled_axis(Vector3::z() * -2e-5),
        );
        let (cb, roll) = attitude_error_arcsec(&rolled, &truth);
        assert!(cb.abs() < 1e-9 && (roll + 4.1253).abs() < 1e-3, "{cb} {roll}");
    }
}
