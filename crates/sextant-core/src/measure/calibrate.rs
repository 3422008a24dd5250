//! Camera calibration from identified stars: focal length, principal point and Brown–Conrady
//! distortion fitted to the matched stars of one or more solved frames.
//!
//! # Model and fit
//! Star `j` of frame `i`, catalog direction `r_ij` (ICRF), is predicted at
//! `camera.project(A_iᵀ r_ij)` with `A_i = A_i⁰ · exp([δθ_i]×)` (`inertial_from_sensor` of the
//! frame's solution, corrected by a small sensor-frame rotation) and the camera's pinhole and
//! Brown–Conrady terms (`crate::camera`). The residual is predicted − measured pixel position;
//! Levenberg–Marquardt (central-difference Jacobian, Marquardt's diagonal scaling) minimises
//! their sum of squares over the camera terms and every frame's `δθ_i`.
//!
//! # Which terms
//! [`calibrate_auto`] fits the nested models `f`; `f, k1`; `f, k1, k2`; `+ c_x, c_y`;
//! `+ p1, p2` and keeps the one with the smallest Bayesian information criterion
//! `n ln(RSS/n) + k ln n` (`n` residuals, `k` parameters): a term stays only when the data
//! support it. On a single frame of a narrow field the principal point is nearly a rotation (a
//! shift of every star), so it is rarely kept; several frames at different rolls separate them.
//!
//! # Outliers
//! After a first fit, stars whose residual exceeds `max(5·RMS, 1 px)` (blends, mismatches) are
//! left out and the fit repeated.
//!
//! Uncertainties: `σ² (JᵀJ)⁻¹` at the solution with `σ² = RSS / (n − k)`.

use crate::attitude::Attitude;
use crate::camera::{Camera, Distortion};
use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};

/// The identified stars of one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationFrame {
    /// `(measured pixel position, catalog direction in ICRF)` of every matched star.
    pub stars: Vec<([f64; 2], Vector3<f64>)>,
    /// The frame's solved attitude (the starting point of its correction).
    pub attitude: Attitude,
}

/// Camera terms a fit may free.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Term {
    /// Focal length, pixels.
    FocalLength,
    /// Principal point `c_x`, `c_y`.
    PrincipalPoint,
    /// Radial `k1`.
    K1,
    /// Radial `k2`.
    K2,
    /// Tangential `p1`, `p2`.
    Tangential,
}

/// One fitted term: name, value and 1-sigma.
#[derive(Clone, Debug, PartialEq)]
pub struct Fitted {
    /// `f_px`, `cx_px`, `cy_px`, `k1`, `k2`, `p1`, `p2`.
    pub name: &'static str,
    /// Value.
    pub value: f64,
    /// 1-sigma uncertainty.
    pub sigma: f64,
}

/// A fitted camera.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// The camera (1 µm pixels: `focal_length_mm` is `f` in pixels / 1000).
    pub camera: Camera,
    /// The frames' corrected attitudes.
    pub attitudes: Vec<Attitude>,
    /// Free terms with their values and uncertainties.
    pub fitted: Vec<Fitted>,
    /// RMS of the residuals of the stars used, pixels.
    pub rms_px: f64,
    /// Stars used (after outlier rejection) and stars given.
    pub stars_used: usize,
    /// Stars given.
    pub stars_total: usize,
    /// Bayesian information criterion of the fit.
    pub bic: f64,
}

impl Calibration {
    /// The fitted value of `name`, if it was free.
    pub fn value(&self, name: &str) -> Option<&Fitted> {
        self.fitted.iter().find(|f| f.name == name)
    }
}

/// Errors of a calibration.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// Too few stars for the free terms.
    #[error("{stars} matched stars cannot fix {parameters} parameters (need at least {needed})")]
    TooFewStars {
        /// Stars given.
        stars: usize,
        /// Parameters to fit.
        parameters: usize,
        /// Stars needed.
        needed: usize,
    },
    /// The normal equations were singular or the fit diverged.
    #[error("the fit did not converge ({0})")]
    NoConvergence(String),
}

fn camera_from(p: &[f64], terms: &[Term], base: &Camera) -> Camera {
    let mut cam = *base;
    let [mut cx, mut cy] = base.principal_point();
    let (mut k1, mut k2, k3, mut p1, mut p2) = match base.distortion {
        Distortion::BrownConrady { k1, k2, k3, p1, p2 } => (k1, k2, k3, p1, p2),
        Distortion::None => (0.0, 0.0, 0.0, 0.0, 0.0),
    };
    let mut i = 0;
    for t in terms {
        match t {
            Term::FocalLength => {
                cam.focal_length_mm = p[i] * cam.pixel_pitch_um / 1000.0;
                i += 1;
            }
            Term::PrincipalPoint => {
                (cx, cy) = (p[i], p[i + 1]);
                i += 2;
            }
            Term::K1 => {
                k1 = p[i];
                i += 1;
            }
            Term::K2 => {
                k2 = p[i];
                i += 1;
            }
            Term::Tangential => {
                (p1, p2) = (p[i], p[i + 1]);
                i += 2;
            }
        }
    }
    cam.principal_point_px = Some([cx, cy]);
    cam.distortion = if [k1, k2, k3, p1, p2].iter().all(|&c| c == 0.0) {
        Distortion::None
    } else {
        Distortion::BrownConrady { k1, k2, k3, p1, p2 }
    };
    cam
}

fn names(terms: &[Term]) -> Vec<&'static str> {
    let mut out = Vec::new();
    for t in terms {
        match t {
            Term::FocalLength => out.push("f_px"),
            Term::PrincipalPoint => out.extend(["cx_px", "cy_px"]),
            Term::K1 => out.push("k1"),
            Term::K2 => out.push("k2"),
            Term::Tangential => out.extend(["p1", "p2"]),
        }
    }
    out
}

fn start(terms: &[Term], base: &Camera) -> Vec<f64> {
    let [cx, cy] = base.principal_point();
    let (k1, k2, p1, p2) = match base.distortion {
        Distortion::BrownConrady { k1, k2, p1, p2, .. } => (k1, k2, p1, p2),
        Distortion::None => (0.0, 0.0, 0.0, 0.0),
    };
    let mut out = Vec::new();
    for t in terms {
        match t {
            Term::FocalLength => out.push(base.focal_length_px()),
            Term::PrincipalPoint => out.extend([cx, cy]),
            Term::K1 => out.push(k1),
            Term::K2 => out.push(k2),
            Term::Tangential => out.extend([p1, p2]),
        }
    }
    out
}

fn attitude_of(a0: &Attitude, d: &[f64]) -> Attitude {
    Attitude::from_unit_quaternion(
        a0.inertial_from_sensor() * UnitQuaternion::from_scaled_axis(Vector3::new(d[0], d[1], d[2])),
    )
}

/// Residuals (predicted − measured, pixels) of the used stars.
fn residuals(
    p: &[f64],
    terms: &[Term],
    n_cam: usize,
    base: &Camera,
    frames: &[CalibrationFrame],
    used: &[Vec<bool>],
) -> Option<Vec<f64>> {
    let cam = camera_from(&p[..n_cam], terms, base);
    let mut out = Vec::new();
    for (i, fr) in frames.iter().enumerate() {
        let a = attitude_of(&fr.attitude, &p[n_cam + 3 * i..n_cam + 3 * i + 3]);
        let s_from_i = a.sensor_from_inertial();
        for (j, (uv, r)) in fr.stars.iter().enumerate() {
            if !used[i][j] {
                continue;
            }
            let q = cam.project(&(s_from_i * r))?;
            out.push(q[0] - uv[0]);
            out.push(q[1] - uv[1]);
        }
    }
    Some(out)
}

/// Fit the free `terms` (the others stay as in `base`) and every frame's small attitude
/// correction. `base` is the starting camera (its size, focal length, principal point).
pub fn calibrate(frames: &[CalibrationFrame], base: &Camera, terms: &[Term]) -> Result<Calibration, CalibrationError> {
    let n_cam = names(terms).len();
    let total: usize = frames.iter().map(|f| f.stars.len()).sum();
    let n_par = n_cam + 3 * frames.len();
    let needed = n_par.div_ceil(2) + 2;
    if total < needed {
        return Err(CalibrationError::TooFewStars { stars: total, parameters: n_par, needed });
    }
    let mut used: Vec<Vec<bool>> = frames.iter().map(|f| vec![true; f.stars.len()]).collect();
    let mut p: Vec<f64> = start(terms, base);
    p.extend(std::iter::repeat_n(0.0, 3 * frames.len()));
    let mut jtj = DMatrix::zeros(n_par, n_par);
    let mut rss = 0.0;
    let mut n_res = 0;
    for round in 0..2 {
        let LmResult { p: q, jtj: j, r } = levenberg_marquardt(&p, terms, n_cam, base, frames, &used)?;
        p = q;
        jtj = j;
        rss = r.iter().map(|x| x * x).sum::<f64>();
        n_res = r.len();
        if round == 1 {
            break;
        }
        // Leave out the outliers and fit again.
        let rms = (rss / n_res.max(1) as f64).sqrt();
        let limit = (5.0 * rms).max(1.0);
        let cam = camera_from(&p[..n_cam], terms, base);
        let mut dropped = 0;
        for (i, fr) in frames.iter().enumerate() {
            let a = attitude_of(&fr.attitude, &p[n_cam + 3 * i..n_cam + 3 * i + 3]);
            for (k, (uv, r)) in fr.stars.iter().enumerate() {
                let e = cam
                    .project(&(a.sensor_from_inertial() * r))
                    .map(|q| (q[0] - uv[0]).hypot(q[1] - uv[1]))
                    .unwrap_or(f64::INFINITY);
                if e > limit && used[i][k] {
                    used[i][k] = false;
                    dropped += 1;
                }
            }
        }
        if dropped == 0 {
            break;
        }
    }
    let dof = n_res.saturating_sub(n_par).max(1) as f64;
    let sigma2 = rss / dof;
    let cov = jtj.try_inverse().ok_or_else(|| CalibrationError::NoConvergence("singular normal equations".into()))?;
    let fitted = names(terms)
        .into_iter()
        .enumerate()
        .map(|(k, name)| Fitted { name, value: p[k], sigma: (cov[(k, k)] * sigma2).max(0.0).sqrt() })
        .collect();
    let n = n_res as f64;
    Ok(Calibration {
        camera: camera_from(&p[..n_cam], terms, base),
        attitudes: frames
            .iter()
            .enumerate()
            .map(|(i, f)| attitude_of(&f.attitude, &p[n_cam + 3 * i..n_cam + 3 * i + 3]))
            .collect(),
        fitted,
        rms_px: (rss / n.max(1.0) * 2.0).sqrt(),
        stars_used: used.iter().flatten().filter(|&&u| u).count(),
        stars_total: total,
        bic: n * (rss / n).max(1e-300).ln() + n_par as f64 * n.ln(),
    })
}

/// The end of a Levenberg–Marquardt run.
struct LmResult {
    /// Parameters.
    p: Vec<f64>,
    /// `JᵀJ` at them.
    jtj: DMatrix<f64>,
    /// Residuals at them.
    r: Vec<f64>,
}

/// Levenberg–Marquardt from `p0`.
fn levenberg_marquardt(
    p0: &[f64],
    terms: &[Term],
    n_cam: usize,
    base: &Camera,
    frames: &[CalibrationFrame],
    used: &[Vec<bool>],
) -> Result<LmResult, CalibrationError> {
    let fail = |what: &str| CalibrationError::NoConvergence(what.to_string());
    let res = |p: &[f64]| residuals(p, terms, n_cam, base, frames, used);
    let mut p = p0.to_vec();
    let mut r = res(&p).ok_or_else(|| fail("a star projects behind the camera"))?;
    let mut cost: f64 = r.iter().map(|x| x * x).sum();
    let n = p.len();
    // Finite-difference steps: relative for f, absolute for the rest.
    let term_names = names(terms);
    let step = |k: usize, v: f64| {
        if k < n_cam && term_names[k] == "f_px" {
            1e-6 * v.abs().max(1.0)
        } else if k < n_cam && term_names[k].starts_with('c') {
            1e-3
        } else if k < n_cam {
            1e-6
        } else {
            1e-7
        }
    };
    let mut lambda = 1e-3;
    let mut jtj = DMatrix::zeros(n, n);
    for _ in 0..100 {
        let m = r.len();
        let mut jac = DMatrix::zeros(m, n);
        for k in 0..n {
            let h = step(k, p[k]);
            let (mut a, mut b) = (p.clone(), p.clone());
            a[k] += h;
            b[k] -= h;
            let (ra, rb) = (
                res(&a).ok_or_else(|| fail("step behind the camera"))?,
                res(&b).ok_or_else(|| fail("step behind the camera"))?,
            );
            for i in 0..m {
                jac[(i, k)] = (ra[i] - rb[i]) / (2.0 * h);
            }
        }
        jtj = jac.transpose() * &jac;
        let g = jac.transpose() * DVector::from_column_slice(&r);
        let mut improved = false;
        for _ in 0..20 {
            let mut a = jtj.clone();
            for k in 0..n {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let Some(delta) = a.lu().solve(&(-&g)) else {
                lambda *= 10.0;
                continue;
            };
            let trial: Vec<f64> = p.iter().zip(delta.iter()).map(|(x, d)| x + d).collect();
            if let Some(rt) = res(&trial) {
                let ct: f64 = rt.iter().map(|x| x * x).sum();
                if ct < cost {
                    let rel = (cost - ct) / cost.max(1e-300);
                    p = trial;
                    r = rt;
                    cost = ct;
                    lambda = (lambda * 0.3).max(1e-12);
                    improved = true;
                    if rel < 1e-12 {
                        return Ok(LmResult { p, jtj, r });
                    }
                    break;
                }
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    if !cost.is_finite() {
        return Err(fail("non-finite residuals"));
    }
    Ok(LmResult { p, jtj, r })
}

/// The nested models [`calibrate_auto`] compares, in order.
pub const MODELS: [&[Term]; 5] = [
    &[Term::FocalLength],
    &[Term::FocalLength, Term::K1],
    &[Term::FocalLength, Term::K1, Term::K2],
    &[Term::FocalLength, Term::K1, Term::K2, Term::PrincipalPoint],
    &[Term::FocalLength, Term::K1, Term::K2, Term::PrincipalPoint, Term::Tangential],
];

/// Fit every model of [`MODELS`] and return them all (in order, `None` where a fit failed) with
/// the index of the one of smallest BIC.
pub fn calibrate_auto(
    frames: &[CalibrationFrame],
    base: &Camera,
) -> Result<(Vec<Option<Calibration>>, usize), CalibrationError> {
    let mut fits = Vec::new();
    let mut first_err = None;
    for terms in MODELS {
        match calibrate(frames, base, terms) {
            Ok(c) => fits.push(Some(c)),
            Err(e) => {
                first_err.get_or_insert(e);
                fits.push(None);
            }
        }
    }
    let best = fits
        .iter()
        .enumerate()
        .filter_map(|(i, c)| c.as_ref().map(|c| (i, c.bic)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i);
    match best {
        Some(i) => Ok((fits, i)),
        None => Err(first_err.unwrap_or(CalibrationError::NoConvergence("no model".into()))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    /// Stars seen by a distorted camera at three attitudes, with 0.05 px noise per axis (0.071 px
    /// RMS in distance): the fit finds
    /// the distortion within 3 sigma of its uncertainty, and BIC keeps k1 and k2.
    #[test]
    fn a_known_distortion_is_recovered_within_its_uncertainty() {
        let truth = Camera {
            width_px: 1280,
            height_px: 960,
            focal_length_mm: 4.2,
            pixel_pitch_um: 1.0,
            principal_point_px: Some([645.0, 475.0]),
            distortion: Distortion::BrownConrady { k1: -0.12, k2: 0.05, k3: 0.0, p1: 0.0, p2: 0.0 },
        };
        let mut rng = crate::rng::stream(7, &[]);
        let mut frames = Vec::new();
        for k in 0..3 {
            let a = Attitude::from_ra_dec_roll_deg(40.0 * k as f64, 10.0 * k as f64, 70.0 * k as f64).unwrap();
            let mut stars = Vec::new();
            while stars.len() < 60 {
                let uv = [rng.random::<f64>() * 1279.0, rng.random::<f64>() * 959.0];
                let d = truth.unproject(uv).unwrap().into_inner();
                let r = a.inertial_from_sensor() * d;
                let noisy = [
                    uv[0] + 0.05 * (rng.random::<f64>() - 0.5) * 3.46,
                    uv[1] + 0.05 * (rng.random::<f64>() - 0.5) * 3.46,
                ];
                stars.push((noisy, r));
            }
            // The solver's attitude is a little off; the fit corrects it.
            let off = UnitQuaternion::from_scaled_axis(Vector3::new(2e-4, -1e-4, 3e-4));
            frames.push(CalibrationFrame {
                stars,
                attitude: Attitude::from_unit_quaternion(a.inertial_from_sensor() * off),
            });
        }
        let start = Camera { focal_length_mm: 4.0, principal_point_px: None, distortion: Distortion::None, ..truth };
        let (fits, best) = calibrate_auto(&frames, &start).unwrap();
        let c = fits[best].as_ref().unwrap();
        assert!(best >= 2, "k1 and k2 are kept: model {best}");
        for (name, want) in [("f_px", 4200.0), ("k1", -0.12), ("k2", 0.05)] {
            let f = c.value(name).unwrap();
            assert!((f.value - want).abs() < 3.0 * f.sigma + 1e-12, "{name}: {} ± {} vs {want}", f.value, f.sigma);
        }
        assert!(c.rms_px < 0.08, "{}", c.rms_px);
        let pinhole = fits[0].as_ref().unwrap();
        assert!(pinhole.rms_px > 5.0 * c.rms_px, "{} vs {}", pinhole.rms_px, c.rms_px);
    }

    #[test]
    fn too_few_stars_is_an_error() {
        let frames = vec![CalibrationFrame {
            stars: vec![([1.0, 2.0], Vector3::z())],
            attitude: Attitude::from_ra_dec_roll_deg(0.0, 0.0, 0.0).unwrap(),
        }];
        let e = calibrate(&frames, &Camera::default(), MODELS[2]).unwrap_err();
        assert!(matches!(e, CalibrationError::TooFewStars { .. }), "{e}");
    }
}
