//! Stars smeared into streaks by the body rate during the exposure.
//!
//! A sensor turning at `ω` (its angular velocity in the sensor frame) sees a fixed star's
//! direction `d` move by `−ω × d`; over an exposure `T` the star's image runs from the projection
//! of `d + ω×d·T/2` to that of `d − ω×d·T/2` ([`predicted_smear_px`]), and the streak's midpoint
//! is the mid-exposure direction. The detector ([`crate::measure::detect`]) keeps a blob whose
//! shape matches the smear expected where it lies ([`BlobShape::matches`]) and measures it by
//! its centre of gravity ([`streak_centroid`]) instead of flagging it as merged; a blob much
//! shorter than the expected streak (a faint streak broken into pieces) is flagged
//! [`crate::measure::detect::flags::FAINT`].
//!
//! The smear comes from a known rate ([`Motion`]: a gyro, or the rate of the previous
//! solutions) or, without one, from the frame itself ([`estimate_smear`]: a smear common to the
//! frame's streaks, or the rotation over the exposure that explains the shapes of its blobs,
//! whichever explains more of them).
//!
//! # Shape of a streak
//! A Gaussian PSF of width `σ` smeared over a segment of length `L` has, along the segment, the
//! second moment `σ² + L²/12` and across it `σ²`: a blob's length is
//! `sqrt(12 (λ₁ − λ₂))` from the eigenvalues `λ₁ ≥ λ₂` of its signal-weighted second moments,
//! and its direction (modulo 180°) that of the first eigenvector. The moments are taken over the
//! blob's pixels above the growth threshold, which cuts the wings: lengths come out a little
//! short, hence the tolerances of [`BlobShape::matches`].

use crate::camera::Camera;
use nalgebra::Vector3;

/// Smears shorter than this are left to the ordinary centroiding algorithms, pixels (at 1.5 px
/// a 7x7 window's algorithms already underestimate their error: the rate sweep in docs/streaks.md).
pub const STREAK_MIN_PX: f64 = 1.5;

/// The sensor's motion during an exposure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// Angular velocity of the sensor in the sensor frame, rad/s.
    pub rate_sensor_rad_s: [f64; 3],
    /// Exposure time, seconds.
    pub exposure_s: f64,
}

/// The image motion, start to end of the exposure, of a star seen at pixel `uv` (its
/// mid-exposure position), pixels; `None` when `uv` does not back-project or the ends leave the
/// image plane.
pub fn predicted_smear_px(camera: &Camera, uv: [f64; 2], motion: &Motion) -> Option<[f64; 2]> {
    let d = camera.unproject(uv).ok()?.into_inner();
    let omega = Vector3::from(motion.rate_sensor_rad_s);
    if !omega.iter().all(|w| w.is_finite()) || !motion.exposure_s.is_finite() {
        return None;
    }
    let step = -omega.cross(&d) * (0.5 * motion.exposure_s);
    let (a, b) = (camera.project(&(d - step))?, camera.project(&(d + step))?);
    Some([b[0] - a[0], b[1] - a[1]])
}

/// The longest [`predicted_smear_px`] at the image centre and its four corners, pixels (0 when
/// none back-projects): the one number gates compare, as the centre is the shortest point of a
/// cross-boresight smear and the corners the longest of a roll.
pub fn predicted_smear_max_px(camera: &Camera, motion: &Motion) -> f64 {
    let (w, h) = (f64::from(camera.width_px) - 1.0, f64::from(camera.height_px) - 1.0);
    [(0.5, 0.5), (0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
        .iter()
        .filter_map(|&(a, b)| predicted_smear_px(camera, [a * w, b * h], motion))
        .map(|s| s[0].hypot(s[1]))
        .fold(0.0, f64::max)
}

/// Signal-weighted centre and second central moments of a blob's background-subtracted pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlobShape {
    /// Centre, frame pixels.
    pub x_px: f64,
    /// Centre, frame pixels.
    pub y_px: f64,
    /// Summed signal, DN.
    pub signal_dn: f64,
    /// Second central moments `[[uu, uv], [uv, vv]]`, px².
    pub moments_px2: [[f64; 2]; 2],
    /// Pixels.
    pub pixels: usize,
}

impl BlobShape {
    /// The shape of `(u, v, signal)` pixels (only positive signal counts); `None` without any.
    pub fn of(pixels: impl Iterator<Item = (usize, usize, f64)>) -> Option<BlobShape> {
        let (mut s, mut su, mut sv, mut suu, mut suv, mut svv, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0);
        for (u, v, w) in pixels {
            n += 1;
            if w <= 0.0 {
                continue;
            }
            let (u, v) = (u as f64, v as f64);
            s += w;
            su += w * u;
            sv += w * v;
            suu += w * u * u;
            suv += w * u * v;
            svv += w * v * v;
        }
        if s <= 0.0 {
            return None;
        }
        let (x, y) = (su / s, sv / s);
        let m = [[suu / s - x * x, suv / s - x * y], [suv / s - x * y, svv / s - y * y]];
        Some(BlobShape { x_px: x, y_px: y, signal_dn: s, moments_px2: m, pixels: n })
    }

    /// The eigenvalues `λ₁ ≥ λ₂` of the second moments, px².
    pub fn principal_moments_px2(&self) -> (f64, f64) {
        let [[a, b], [_, c]] = self.moments_px2;
        let half_diff = (0.25 * (a - c).powi(2) + b * b).sqrt();
        (0.5 * (a + c) + half_diff, 0.5 * (a + c) - half_diff)
    }

    /// Length (`sqrt(12 (λ₁ − λ₂))`, px) and direction (radians in `(−π/2, π/2]`) of the blob.
    pub fn length_and_angle(&self) -> (f64, f64) {
        let [[a, b], [_, c]] = self.moments_px2;
        let half_diff = (0.25 * (a - c).powi(2) + b * b).sqrt();
        let angle = 0.5 * (2.0 * b).atan2(a - c);
        ((24.0 * half_diff).max(0.0).sqrt(), angle)
    }

    /// Whether the blob is a streak of `smear_px` (start to end): its length within
    /// `max(1.25 px, 35 %)` of the smear's and, for smears of 3 px or more, its direction within 25°.
    pub fn matches(&self, smear_px: [f64; 2]) -> bool {
        let expected = smear_px[0].hypot(smear_px[1]);
        let (len, angle) = self.length_and_angle();
        if (len - expected).abs() > (0.35 * expected).max(1.25) {
            return false;
        }
        if expected < 3.0 {
            return true;
        }
        angle_between_lines(angle, smear_px[1].atan2(smear_px[0])) <= 25f64.to_radians()
    }
}

/// The angle between two undirected lines of angles `a` and `b`, radians in `[0, π/2]`.
fn angle_between_lines(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::PI);
    d.min(std::f64::consts::PI - d)
}

/// The sensor's rotation over the exposure, `ω·T` (rad, sensor frame, up to sign: a streak has
/// no arrow), estimated from the shapes of a frame's blobs. Each blob's second moments beyond the
/// PSF's, times 12, are `s sᵀ` with `s = A ω T` its smear ([`predicted_smear_px`], linear in the
/// rate: `A` is the 2x3 Jacobian at the blob's position), so `12 (M − σ²I) = A W Aᵀ` is linear
/// in `W = (ωT)(ωT)ᵀ`: least squares over the 30 brightest blobs of at least 8 pixels gives `W`,
/// and `ωT` is its first eigenvector scaled by the root of its eigenvalue. Cross-boresight rates
/// and rolls alike. `None` with fewer than 4 such blobs or no positive eigenvalue; whether the
/// estimate explains the blobs is [`estimate_smear`]'s test.
pub fn estimate_rotation(shapes: &[BlobShape], camera: &Camera, psf_sigma_px: f64) -> Option<[f64; 3]> {
    let mut used: Vec<&BlobShape> = shapes.iter().filter(|s| s.pixels >= 8).collect();
    if used.len() < 4 {
        return None;
    }
    used.sort_by(|a, b| b.signal_dn.total_cmp(&a.signal_dn));
    used.truncate(30);
    let psf_var = psf_sigma_px * psf_sigma_px + 1.0 / 12.0;
    let jacobian = |x: f64, y: f64| -> Option<[[f64; 3]; 2]> {
        let mut a = [[0.0; 3]; 2];
        for k in 0..3 {
            let mut rate = [0.0; 3];
            rate[k] = 1e-3;
            let s = predicted_smear_px(camera, [x, y], &Motion { rate_sensor_rad_s: rate, exposure_s: 1.0 })?;
            a[0][k] = s[0] / 1e-3;
            a[1][k] = s[1] / 1e-3;
        }
        Some(a)
    };
    // Unknowns: W00, W11, W22, W01, W02, W12.
    let pairs = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];
    let mut normal = nalgebra::Matrix6::<f64>::zeros();
    let mut rhs = nalgebra::Vector6::<f64>::zeros();
    let mut rows = 0;
    for sh in &used {
        let Some(a) = jacobian(sh.x_px, sh.y_px) else { continue };
        let m = sh.moments_px2;
        for (r, c, target) in [(0, 0, m[0][0] - psf_var), (1, 1, m[1][1] - psf_var), (0, 1, m[0][1])] {
            let coef = nalgebra::Vector6::from_iterator(pairs.iter().map(|&(k, l)| {
                if k == l {
                    a[r][k] * a[c][l]
                } else {
                    a[r][k] * a[c][l] + a[r][l] * a[c][k]
                }
            }));
            normal += coef * coef.transpose();
            rhs += coef * (12.0 * target);
            rows += 1;
        }
    }
    if rows < 12 {
        return None;
    }
    // A little ridge keeps the roll terms determined when every blob sits near the centre.
    let scale = normal.trace() / 6.0;
    let w = (normal + nalgebra::Matrix6::identity() * (1e-9 * scale)).lu().solve(&rhs)?;
    let wm = nalgebra::Matrix3::new(w[0], w[3], w[4], w[3], w[1], w[5], w[4], w[5], w[2]);
    let eig = wm.symmetric_eigen();
    let (i, lambda) =
        eig.eigenvalues.iter().enumerate().fold((0, f64::NEG_INFINITY), |b, (i, &l)| if l > b.1 { (i, l) } else { b });
    if !(lambda > 0.0) {
        return None;
    }
    let v = eig.eigenvectors.column(i) * lambda.sqrt();
    Some([v[0], v[1], v[2]])
}

/// The smear a frame's blobs reveal: the same everywhere (a cross-boresight rate over a narrow
/// field) or that of a rotation (any rate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SmearField {
    /// One smear vector, px.
    Uniform([f64; 2]),
    /// The rotation over the exposure `ωT`, rad (the smear of [`predicted_smear_px`]).
    Rotation([f64; 3]),
}

impl SmearField {
    /// The smear expected at `uv`, px.
    pub fn at(&self, camera: &Camera, uv: [f64; 2]) -> Option<[f64; 2]> {
        match *self {
            SmearField::Uniform(s) => Some(s),
            SmearField::Rotation(r) => {
                predicted_smear_px(camera, uv, &Motion { rate_sensor_rad_s: r, exposure_s: 1.0 })
            }
        }
    }
}

/// An estimated smear is used only when it reaches this length somewhere on the frame, pixels:
/// a real lens's coma and a slightly trailed photograph make blobs as elongated as a 3–4 px
/// streak (`tests/data/real-sky/orion_trees.jpg` reads as 3.5 px of trailing), and those are
/// better measured as round stars by the window algorithms.
pub const ESTIMATED_MIN_SMEAR_PX: f64 = 4.0;

/// Two streaks are enough to estimate a frame's smear when both are at least this long, pixels
/// (twice [`ESTIMATED_MIN_SMEAR_PX`]): at 4°/s a sparse field shows only two or three blobs
/// above the detection threshold before the line filter, and three matching ones were needed.
/// No real lens's coma or trailing in `tests/data/real-sky` comes near 8 px.
pub const TWO_STREAKS_MIN_PX: f64 = 8.0;

/// The smear of a frame estimated from its blobs' shapes, when it has streaks: the better of
/// [`common_smear`] and [`estimate_rotation`], by the number of blobs (of at least 8 pixels) whose
/// shape matches the streak the candidate predicts there ([`BlobShape::matches`], smears of 2 px
/// or more: shorter ones cannot be told from a round star by their moments). `None` unless at
/// least 3 blobs match (or 2 for the common smear, where both are predicted at least
/// [`TWO_STREAKS_MIN_PX`] long),
/// at least half of the blobs predicted to be streaks do, and the smear
/// reaches [`ESTIMATED_MIN_SMEAR_PX`] at one of those blobs (not merely at an extrapolated
/// corner: a rotation fitted to a real lens's coma can predict long streaks there).
pub fn estimate_smear(shapes: &[BlobShape], camera: &Camera, psf_sigma_px: f64) -> Option<SmearField> {
    let candidates = [
        common_smear(shapes).map(SmearField::Uniform),
        estimate_rotation(shapes, camera, psf_sigma_px).map(SmearField::Rotation),
    ];
    let mut best: Option<(usize, SmearField)> = None;
    for field in candidates.into_iter().flatten() {
        let (mut long, mut matched, mut longest, mut shortest_matched) = (0usize, 0usize, 0.0f64, f64::INFINITY);
        for sh in shapes.iter().filter(|s| s.pixels >= 8) {
            let Some(p) = field.at(camera, [sh.x_px, sh.y_px]) else { continue };
            let len = p[0].hypot(p[1]);
            longest = longest.max(len);
            if len >= 2.0 {
                long += 1;
                if sh.matches(p) {
                    matched += 1;
                    shortest_matched = shortest_matched.min(len);
                }
            }
        }
        // Two streaks only for the common smear, which checks that they agree; a rotation has
        // three unknowns, and one fitted to a sparse frame's few blobs can match two of them
        // with the wrong direction elsewhere (seen at 5°/s: 19 px at 34° off the true 25 px).
        let two_long =
            matches!(field, SmearField::Uniform(_)) && matched == 2 && shortest_matched >= TWO_STREAKS_MIN_PX;
        let enough = (matched >= 3 || two_long) && 2 * matched >= long && longest >= ESTIMATED_MIN_SMEAR_PX;
        if enough && best.is_none_or(|(m, _)| matched > m) {
            best = Some((matched, field));
        }
    }
    best.map(|(_, f)| f)
}

/// The smear common to a frame's streaks, from the shapes of its blobs: the ten brightest blobs
/// longer than [`STREAK_MIN_PX`] with at least 8 pixels vote with their direction (doubled
/// angles, so a line and its reverse agree) and length. `None` unless at least 3 such blobs
/// exist and their directions agree (mean resultant of the doubled angles ≥ 0.8); then the
/// median length along their mean direction (the sign of a streak is unknown: `[x, y]` and
/// `[−x, −y]` are the same). Two blobs are enough when both are at least
/// [`TWO_STREAKS_MIN_PX`] long, their lengths within 35 % and their directions within about
/// 18° (resultant ≥ 0.95); the length is then the brighter's.
pub fn common_smear(shapes: &[BlobShape]) -> Option<[f64; 2]> {
    let mut long: Vec<&BlobShape> =
        shapes.iter().filter(|s| s.pixels >= 8 && s.length_and_angle().0 >= STREAK_MIN_PX).collect();
    // The brightest first: a faint streak's blob is only its brightest part, short of the smear.
    long.sort_by(|a, b| b.signal_dn.total_cmp(&a.signal_dn));
    let votes: Vec<(f64, f64)> = long.iter().take(10).map(|s| s.length_and_angle()).collect();
    let two = votes.len() == 2;
    if votes.len() < 2 || two && votes.iter().any(|v| v.0 < TWO_STREAKS_MIN_PX) {
        return None;
    }
    let (c, s) = votes.iter().fold((0.0, 0.0), |(c, s), (_, a)| (c + (2.0 * a).cos(), s + (2.0 * a).sin()));
    let n = votes.len() as f64;
    // Two streaks must agree closer than three or more: within about 18° (a resultant of 0.95).
    if c.hypot(s) / n < if two { 0.95 } else { 0.8 } {
        return None;
    }
    let angle = 0.5 * s.atan2(c);
    let len = if two {
        // Lengths within 35 % of each other; the brighter's is the nearer the smear.
        if (votes[0].0 - votes[1].0).abs() > 0.35 * votes[0].0.max(votes[1].0) {
            return None;
        }
        votes[0].0
    } else {
        let mut lengths: Vec<f64> = votes.iter().map(|v| v.0).collect();
        lengths.sort_by(f64::total_cmp);
        lengths[lengths.len() / 2]
    };
    Some([len * angle.cos(), len * angle.sin()])
}

/// Added in quadrature to both axes of a streak's centre of gravity's covariance, px, where the
/// fit ([`streak_fit`]) is refused: the centre of gravity over the 2-px streak region has a
/// pixel-phase bias its noise propagation does not know. The brightest streaks showed it before
/// the fit existed: Rigel and Betelgeuse (SNR ~800) at 1°/s were off by 0.013–0.020 px across
/// the track, frame after frame, with a noise sigma of 0.002 px (`cargo run --release -p
/// sextant-pipeline --example centroid_consistency -- 1`, docs/streaks.md). The fit has no such
/// bias and carries no floor: in the same run its SNR 316–1000 bin reads a mean `e²/σ²` of
/// 1.02 at 1°/s and 0.96 at 2°/s.
pub const STREAK_FLOOR_PX: f64 = 0.01;

/// `cov` with [`STREAK_FLOOR_PX`]² added to its diagonal.
pub fn with_streak_floor(cov: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let f2 = STREAK_FLOOR_PX * STREAK_FLOOR_PX;
    [[cov[0][0] + f2, cov[0][1]], [cov[1][0], cov[1][1] + f2]]
}

/// A streak's centre of gravity: `(x px, y px, flux DN, covariance px²)`.
pub type StreakCentroid = (f64, f64, f64, [[f64; 2]; 2]);

/// The centre of gravity of a streak over `pixels` (`(u, v, signal DN)`, background removed) and
/// its covariance by error propagation, `Σ (u − x)² var(signal)/S²` and the like, with
/// `variance` the pixel variance of a signal: `(x, y, flux, cov)`. The midpoint of a smeared
/// symmetric PSF is its mid-exposure position, so the centre of gravity is unbiased for it when
/// the region is symmetric about the streak (the blob dilated by a pixel).
pub fn streak_centroid(pixels: &[(usize, usize, f64)], variance: &dyn Fn(f64) -> f64) -> Option<StreakCentroid> {
    let s: f64 = pixels.iter().map(|p| p.2).sum();
    if !(s > 0.0) {
        return None;
    }
    let x = pixels.iter().map(|p| p.0 as f64 * p.2).sum::<f64>() / s;
    let y = pixels.iter().map(|p| p.1 as f64 * p.2).sum::<f64>() / s;
    let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
    for &(u, v, w) in pixels {
        let var = variance(w);
        let (du, dv) = (u as f64 - x, v as f64 - y);
        cxx += du * du * var;
        cxy += du * dv * var;
        cyy += dv * dv * var;
    }
    let s2 = s * s;
    Some((x, y, s, [[cxx / s2, cxy / s2], [cxy / s2, cyy / s2]]))
}

/// The least flux SNR (flux over its Fisher sigma) at which [`streak_fit`] is kept. Below it the
/// fit is unstable and claims too little error: over 400 seeded 25-px streaks of 100 to 1600 DN
/// its mean 2-D NEES was 9.5, 3.6, 2.3, 1.75 and 1.68 (2 is honest) while the centre of
/// gravity's stayed at or under 1.9 (`the_streak_fit_is_refused_on_faint_streaks`'s streaks,
/// measured with the fit's length still held; not re-measured since it is free). A faint
/// streak keeps its centre of gravity.
pub const STREAK_FIT_MIN_SNR: f64 = 10.0;

/// A streak's mid-exposure position fitted by weighted least squares to the smeared PSF over
/// `pixels` (`(u, v, signal DN)`, background removed): a Gaussian of `psf_sigma_px` (plus the
/// pixel's 1/12 px² in quadrature) run uniformly along the direction of `smear_px`, with the
/// midpoint, the flux and the length free (Gauss–Newton from `start` and `smear_px`'s length,
/// weights `1 / variance(model)`). The length is free because an estimated smear can be 25 %
/// short (its blobs' moments are cut by the growth threshold), and a model shorter than the
/// streak slides along its plateau. The centre of gravity weighs every pixel by its distance from the
/// centre, so along a long streak its noise grows with the length while the position is only in
/// the streak's two ends; the fit reads it there. The covariance is the inverse of the Fisher
/// information `JᵀWJ` (its position block, the length marginalised). `None` when the fit does
/// not converge within 30 steps, leaves the region (moves more than the streak's length plus
/// 2 px from `start`), takes a length outside half to twice `smear_px`'s, finds
/// no flux, or its flux SNR is under [`STREAK_FIT_MIN_SNR`]: the caller keeps the centre of
/// gravity.
pub fn streak_fit(
    pixels: &[(usize, usize, f64)],
    smear_px: [f64; 2],
    psf_sigma_px: f64,
    variance: &dyn Fn(f64) -> f64,
    start: [f64; 2],
) -> Option<StreakCentroid> {
    let len0 = smear_px[0].hypot(smear_px[1]);
    let sigma = (psf_sigma_px * psf_sigma_px + 1.0 / 12.0).sqrt();
    if pixels.len() < 5 || !(len0 >= 1.0) || !(sigma > 0.0) || !start.iter().all(|c| c.is_finite()) {
        return None;
    }
    let (ex, ey) = (smear_px[0] / len0, smear_px[1] / len0);
    let phi = |z: f64| (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
    // The profile per unit flux at along/across offsets (a, b) for a streak of length `len`, and
    // its partial derivatives in a, b and len.
    let profile = |a: f64, b: f64, len: f64| -> [f64; 4] {
        let across = phi(b / sigma) / sigma;
        let (z1, z0) = ((a + 0.5 * len) / sigma, (a - 0.5 * len) / sigma);
        let along = crate::psf::gauss_interval(z0 / std::f64::consts::SQRT_2, z1 / std::f64::consts::SQRT_2) / len;
        let d_along = (phi(z1) - phi(z0)) / (len * sigma);
        let d_len = ((phi(z1) + phi(z0)) / (2.0 * sigma) - along) / len;
        [along * across, d_along * across, -along * across * b / (sigma * sigma), d_len * across]
    };
    let (mut x, mut y, mut len) = (start[0], start[1], len0);
    let mut flux: f64 = pixels.iter().map(|p| p.2).sum::<f64>().max(1.0);
    let mut info = nalgebra::Matrix4::<f64>::zeros();
    for step in 0..STREAK_FIT_MAX_STEPS {
        info = nalgebra::Matrix4::zeros();
        let mut grad = nalgebra::Vector4::<f64>::zeros();
        for &(u, v, data) in pixels {
            let (du, dv) = (u as f64 - x, v as f64 - y);
            let (a, b) = (du * ex + dv * ey, -du * ey + dv * ex);
            let [m, dm_da, dm_db, dm_dlen] = profile(a, b, len);
            let model = flux * m;
            let wgt = 1.0 / variance(model);
            // ∂a/∂x = −ex, ∂a/∂y = −ey; ∂b/∂x = ey, ∂b/∂y = −ex.
            let j = nalgebra::Vector4::new(
                flux * (-dm_da * ex + dm_db * ey),
                flux * (-dm_da * ey - dm_db * ex),
                m,
                flux * dm_dlen,
            );
            info += j * j.transpose() * wgt;
            grad += j * ((data - model) * wgt);
        }
        let delta = info.lu().solve(&grad)?;
        if !delta.iter().all(|d| d.is_finite()) {
            return None;
        }
        // Half a pixel at most per step (the profile is flat along the middle of a long streak),
        // and a pixel of length.
        let shift = delta[0].hypot(delta[1]);
        let scale = (0.5 / shift.max(0.5)).min(1.0 / delta[3].abs().max(1.0));
        x += delta[0] * scale;
        y += delta[1] * scale;
        flux += delta[2] * scale;
        len += delta[3] * scale;
        let inside = flux > 0.0 && len >= 0.5 * len0 && len <= 2.0 * len0;
        if !inside || (x - start[0]).hypot(y - start[1]) > len0 + 2.0 {
            return None;
        }
        if shift < 1e-5 && delta[3].abs() < 1e-4 {
            break;
        }
        if step + 1 == STREAK_FIT_MAX_STEPS {
            return None;
        }
    }
    let cov = info.try_inverse()?;
    let c = [[cov[(0, 0)], cov[(0, 1)]], [cov[(1, 0)], cov[(1, 1)]]];
    if !(c[0][0] > 0.0 && c[1][1] > 0.0 && flux >= STREAK_FIT_MIN_SNR * cov[(2, 2)].max(0.0).sqrt()) {
        return None;
    }
    Some((x, y, flux, c))
}

/// Gauss–Newton steps [`streak_fit`] takes at most before it gives up.
const STREAK_FIT_MAX_STEPS: usize = 30;

/// Scale of [`line_filter`]'s output: DN × 16, so a u16 frame keeps the filtered mean to 1/16 DN.
pub const LINE_FILTER_SCALE: f64 = 16.0;

/// The frame averaged along the expected streak through every pixel: the matched filter of a
/// streak (its signal adds up along the line, the noise of `n` pixels averages down by `√n`, so
/// a faint streak crosses a threshold its single pixels do not). `smear_of_tile(tx, ty)` gives
/// the smear for each `tile_px` square; samples are the nearest pixels at unit steps along it
/// (clamped to the frame). Output in DN × [`LINE_FILTER_SCALE`], rounded half up.
pub fn line_filter(
    frame: &crate::image::Frame,
    tile_px: usize,
    smear_of_tile: &dyn Fn(usize, usize) -> [f64; 2],
) -> crate::image::Frame {
    let (w, h) = (frame.width, frame.height);
    let mut out = vec![0u16; w * h];
    let tiles_x = w.div_ceil(tile_px.max(1));
    let mut offsets: Vec<(isize, isize)> = Vec::new();
    let mut acc: Vec<u32> = Vec::new();
    for ty in 0..h.div_ceil(tile_px.max(1)) {
        for tx in 0..tiles_x {
            let s = smear_of_tile(tx, ty);
            let n = (s[0].hypot(s[1]).ceil() as usize).max(1) + 1;
            offsets.clear();
            for k in 0..n {
                let t = if n == 1 { 0.0 } else { k as f64 / (n - 1) as f64 - 0.5 };
                offsets.push(((t * s[0]).round() as isize, (t * s[1]).round() as isize));
            }
            let (u0, u1) = (tx * tile_px, ((tx + 1) * tile_px).min(w));
            let (v0, v1) = (ty * tile_px, ((ty + 1) * tile_px).min(h));
            // `LINE_FILTER_SCALE · sum / n` rounded half up, in integers (16 · sum / n exactly).
            let scaled = |sum: u64| ((32 * sum + n as u64) / (2 * n as u64)).min(u64::from(u16::MAX)) as u16;
            let inside = offsets.iter().all(|&(du, dv)| {
                u0 as isize + du >= 0
                    && u1 as isize - 1 + du < w as isize
                    && v0 as isize + dv >= 0
                    && v1 as isize - 1 + dv < h as isize
            });
            if inside {
                // Row by row: every sample of the tile's row shifted by one offset at once.
                acc.clear();
                acc.resize(u1 - u0, 0);
                for v in v0..v1 {
                    acc.iter_mut().for_each(|a| *a = 0);
                    for &(du, dv) in &offsets {
                        let start = (v as isize + dv) as usize * w + (u0 as isize + du) as usize;
                        let src = &frame.dn[start..start + (u1 - u0)];
                        acc.iter_mut().zip(src).for_each(|(a, &d)| *a += u32::from(d));
                    }
                    for (o, &a) in out[v * w + u0..v * w + u1].iter_mut().zip(acc.iter()) {
                        *o = scaled(u64::from(a));
                    }
                }
                continue;
            }
            for v in v0..v1 {
                for u in u0..u1 {
                    let mut sum = 0u32;
                    for &(du, dv) in &offsets {
                        let uu = (u as isize + du).clamp(0, w as isize - 1) as usize;
                        let vv = (v as isize + dv).clamp(0, h as isize - 1) as usize;
                        sum += u32::from(frame.dn[vv * w + uu]);
                    }
                    out[v * w + u] = scaled(u64::from(sum));
                }
            }
        }
    }
    crate::image::Frame { width: w, height: h, dn: out }
}

/// The pixels within `radius_px` of the segment from `centre − smear/2` to `centre + smear/2`,
/// inside the frame: the region a streak's centre of gravity is taken over. `None` when the
/// region reaches past the frame's border (a cut streak's centre of gravity is biased).
pub fn streak_region(
    centre: [f64; 2],
    smear: [f64; 2],
    radius_px: f64,
    width: usize,
    height: usize,
) -> Option<Vec<(usize, usize)>> {
    let (a, b) = (
        [centre[0] - 0.5 * smear[0], centre[1] - 0.5 * smear[1]],
        [centre[0] + 0.5 * smear[0], centre[1] + 0.5 * smear[1]],
    );
    let (u0, u1) = (a[0].min(b[0]) - radius_px, a[0].max(b[0]) + radius_px);
    let (v0, v1) = (a[1].min(b[1]) - radius_px, a[1].max(b[1]) + radius_px);
    if u0 < 0.0 || v0 < 0.0 || u1 > (width - 1) as f64 || v1 > (height - 1) as f64 {
        return None;
    }
    let len2 = smear[0] * smear[0] + smear[1] * smear[1];
    let mut out = Vec::new();
    for v in v0.ceil() as usize..=v1.floor() as usize {
        for u in u0.ceil() as usize..=u1.floor() as usize {
            let (pu, pv) = (u as f64 - a[0], v as f64 - a[1]);
            let t = if len2 > 0.0 { ((pu * smear[0] + pv * smear[1]) / len2).clamp(0.0, 1.0) } else { 0.0 };
            let (du, dv) = (pu - t * smear[0], pv - t * smear[1]);
            if du * du + dv * dv <= radius_px * radius_px {
                out.push((u, v));
            }
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_streak_floor_adds_to_the_variances_only() {
        let f2 = STREAK_FLOOR_PX * STREAK_FLOOR_PX;
        let c = with_streak_floor([[1e-6, 2e-7], [2e-7, 4e-6]]);
        assert_eq!(c[0][1], 2e-7);
        assert_eq!(c[1][0], 2e-7);
        assert!((c[0][0] - 1e-6 - f2).abs() < 1e-18 && (c[1][1] - 4e-6 - f2).abs() < 1e-18, "{c:?}");
    }

    fn segment(x0: f64, y0: f64, smear: [f64; 2], sigma: f64) -> Vec<(usize, usize, f64)> {
        // A smeared Gaussian rendered on a 64x64 grid, noise free.
        let mut px = Vec::new();
        for v in 0..64 {
            for u in 0..64 {
                let mut val = 0.0;
                for k in 0..200 {
                    let t = (k as f64 + 0.5) / 200.0 - 0.5;
                    let (cx, cy) = (x0 + t * smear[0], y0 + t * smear[1]);
                    val += (-((u as f64 - cx).powi(2) + (v as f64 - cy).powi(2)) / (2.0 * sigma * sigma)).exp();
                }
                if val > 1e-3 {
                    px.push((u, v, val));
                }
            }
        }
        px
    }

    #[test]
    fn a_streak_has_the_length_and_direction_of_its_smear() {
        for smear in [[12.0, 0.0], [6.0, 8.0], [-5.0, 5.0], [0.0, 20.0]] {
            let px = segment(32.3, 31.7, smear, 0.663);
            let shape = BlobShape::of(px.iter().copied()).unwrap();
            let (len, angle) = shape.length_and_angle();
            let want = smear[0].hypot(smear[1]);
            assert!((len - want).abs() < 0.05 * want, "{smear:?}: length {len}");
            assert!(angle_between_lines(angle, smear[1].atan2(smear[0])) < 1e-3, "{smear:?}: angle {angle}");
            assert!(shape.matches(smear) && shape.matches([-smear[0], -smear[1]]));
            assert!(!shape.matches([smear[1], -smear[0]]), "a perpendicular smear does not match");
            assert!(!shape.matches([smear[0] * 2.0, smear[1] * 2.0]), "twice as long does not match");
            // The centre of gravity is the midpoint (to the 1e-3 cut of the rendered wings).
            let (x, y, _, cov) = streak_centroid(&px, &|_| 1.0).unwrap();
            assert!((x - 32.3).abs() < 3e-3 && (y - 31.7).abs() < 3e-3, "{x} {y}");
            assert!(cov[0][0] > 0.0 && cov[1][1] > 0.0);
        }
    }

    /// Blobs shaped as the smear of a known rotation at positions across the field (moments
    /// `σ²I + s sᵀ/12`) give the rotation back, up to sign; round blobs give none.
    #[test]
    fn the_rotation_over_the_exposure_comes_back_from_the_streaks() {
        let cam = Camera::default();
        let sigma = 0.663;
        let var = sigma * sigma + 1.0 / 12.0;
        let shapes_for = |rotation: [f64; 3]| -> Vec<BlobShape> {
            let m = Motion { rate_sensor_rad_s: rotation, exposure_s: 1.0 };
            let mut out = Vec::new();
            for (i, (x, y)) in
                [(100.0, 120.0), (900.0, 150.0), (500.0, 500.0), (200.0, 850.0), (800.0, 900.0), (300.0, 400.0)]
                    .into_iter()
                    .enumerate()
            {
                let s = predicted_smear_px(&cam, [x, y], &m).unwrap();
                out.push(BlobShape {
                    x_px: x,
                    y_px: y,
                    signal_dn: 1000.0 + i as f64,
                    moments_px2: [
                        [var + s[0] * s[0] / 12.0, s[0] * s[1] / 12.0],
                        [s[0] * s[1] / 12.0, var + s[1] * s[1] / 12.0],
                    ],
                    pixels: 40,
                });
            }
            out
        };
        // 2°/s cross-boresight, 5°/s roll, and both, over 0.1 s.
        for rotation in
            [[0.0, 2f64.to_radians() * 0.1, 0.0], [0.0, 0.0, 5f64.to_radians() * 0.1], [0.002, -0.001, 0.006]]
        {
            let got = estimate_rotation(&shapes_for(rotation), &cam, sigma).expect("a rotation");
            let sign = if got.iter().zip(&rotation).map(|(a, b)| a * b).sum::<f64>() >= 0.0 { 1.0 } else { -1.0 };
            let err: f64 = got.iter().zip(&rotation).map(|(a, b)| (sign * a - b).powi(2)).sum::<f64>().sqrt();
            let norm = rotation.iter().map(|r| r * r).sum::<f64>().sqrt();
            assert!(err < 0.02 * norm, "{rotation:?}: got {got:?}");
        }
        assert_eq!(estimate_smear(&shapes_for([0.0; 3]), &cam, sigma), None, "no streaks, no smear");
        let roll = shapes_for([0.0, 0.0, 0.01]);
        assert!(
            matches!(estimate_smear(&roll, &cam, sigma), Some(SmearField::Rotation(_))),
            "a roll is no common smear"
        );
        let cross = shapes_for([0.0, 0.004, 0.0]);
        assert!(estimate_smear(&cross, &cam, sigma).is_some());
        // Two streaks of 11 px are enough; two of 6 px are not (a coma's elongation can be that).
        assert!(matches!(estimate_smear(&cross[..2], &cam, sigma), Some(SmearField::Uniform(_))));
        assert_eq!(estimate_smear(&shapes_for([0.0, 0.002, 0.0])[..2], &cam, sigma), None);
        assert_eq!(
            estimate_rotation(&shapes_for([0.0, 0.02, 0.0])[..3], &cam, sigma),
            None,
            "three blobs are not enough"
        );
    }

    #[test]
    fn the_line_filter_averages_along_the_smear() {
        let (w, h) = (64, 48);
        let mut dn = vec![100u16; w * h];
        // A 9-pixel horizontal streak of 20 DN above the background on row 20.
        for u in 26..35 {
            dn[20 * w + u] = 120;
        }
        let frame = crate::image::Frame { width: w, height: h, dn };
        let g = line_filter(&frame, 16, &|_, _| [8.0, 0.0]);
        let at = |u: usize, v: usize| f64::from(g.dn[v * w + u]) / LINE_FILTER_SCALE;
        assert_eq!(at(5, 5), 100.0, "flat background stays");
        assert!((at(30, 20) - 120.0).abs() < 1e-9, "the streak's centre sees the whole streak: {}", at(30, 20));
        assert!(at(30, 21) == 100.0 && at(45, 20) == 100.0);
        // A vertical smear does not collect the horizontal streak.
        let v = line_filter(&frame, 16, &|_, _| [0.0, 8.0]);
        assert!((f64::from(v.dn[20 * w + 30]) / LINE_FILTER_SCALE - 100.0 - 20.0 / 9.0).abs() < 0.1);
    }

    /// The row-by-row path of interior tiles gives what the per-pixel definition gives: the mean
    /// of the clamped samples times 16, rounded (the filter before it was made fast, in f64).
    #[test]
    fn the_line_filter_is_the_mean_of_the_clamped_samples() {
        use rand::Rng;
        let (w, h, tile) = (200, 150, 32);
        let mut rng = crate::rng::stream(3, &[]);
        let dn: Vec<u16> = (0..w * h).map(|_| rng.random_range(0..4096u16)).collect();
        let frame = crate::image::Frame { width: w, height: h, dn };
        let smear_of = |tx: usize, ty: usize| [(tx as f64 * 3.7) - 9.0, ty as f64 * 5.3 - 7.1];
        let g = line_filter(&frame, tile, &smear_of);
        for v in 0..h {
            for u in 0..w {
                let s = smear_of(u / tile, v / tile);
                let n = (s[0].hypot(s[1]).ceil() as usize).max(1) + 1;
                let mut sum = 0.0;
                for k in 0..n {
                    let t = if n == 1 { 0.0 } else { k as f64 / (n - 1) as f64 - 0.5 };
                    let uu = (u as isize + (t * s[0]).round() as isize).clamp(0, w as isize - 1) as usize;
                    let vv = (v as isize + (t * s[1]).round() as isize).clamp(0, h as isize - 1) as usize;
                    sum += f64::from(frame.dn[vv * w + uu]);
                }
                let want = (sum * LINE_FILTER_SCALE / n as f64).round().min(f64::from(u16::MAX)) as u16;
                assert_eq!(g.dn[v * w + u], want, "pixel ({u}, {v}), smear {s:?}");
            }
        }
    }

    #[test]
    fn the_streak_region_is_a_capsule_inside_the_frame() {
        let r = streak_region([20.0, 20.0], [10.0, 0.0], 2.0, 64, 64).unwrap();
        assert!(r.contains(&(15, 20)) && r.contains(&(25, 22)) && r.contains(&(13, 20)));
        assert!(!r.contains(&(12, 20)) && !r.contains(&(20, 23)) && !r.contains(&(25, 22 + 1)));
        assert_eq!(streak_region([3.0, 20.0], [10.0, 0.0], 2.0, 64, 64), None, "cut by the border");
    }

    /// The 2-D NEES of a position error `d` against its covariance `c`.
    fn nees2(d: [f64; 2], c: [[f64; 2]; 2]) -> f64 {
        let det = c[0][0] * c[1][1] - c[0][1] * c[1][0];
        (d[0] * d[0] * c[1][1] - 2.0 * d[0] * d[1] * c[0][1] + d[1] * d[1] * c[0][0]) / det
    }

    /// `template` (a noise-free streak of unit total `total`, midpoint `mid`, along `smear`)
    /// scaled to `flux` DN with Gaussian noise of `variance`, cut to the capsule 2 px around the
    /// true segment, as the detector cuts it.
    fn noisy_capsule(
        template: &[(usize, usize, f64)],
        total: f64,
        flux: f64,
        mid: [f64; 2],
        smear: [f64; 2],
        variance: &dyn Fn(f64) -> f64,
        rng: &mut impl rand::Rng,
    ) -> Vec<(usize, usize, f64)> {
        use rand_distr::{Distribution, StandardNormal};
        let len = smear[0].hypot(smear[1]);
        let e = [smear[0] / len, smear[1] / len];
        template
            .iter()
            .map(|&(u, v, t)| {
                let mean = flux * t / total;
                let z: f64 = StandardNormal.sample(rng);
                (u, v, mean + z * variance(mean).sqrt())
            })
            .filter(|&(u, v, _)| {
                let (du, dv) = (u as f64 - mid[0], v as f64 - mid[1]);
                let (a, b) = (du * e[0] + dv * e[1], (-du * e[1] + dv * e[0]).abs());
                (a.abs() - len / 2.0).max(0.0).hypot(b) <= 2.0
            })
            .collect()
    }

    /// A 20-px streak of 3000 e⁻ in read and shot noise, 400 seeded draws: the fit's errors match
    /// the sigma it claims (mean 2-D NEES 2; 400 draws of χ²₂ have a mean within ±0.3 of 2 at
    /// 3 sigma, widened to [1.6, 2.6] for the PSF's pixel integration, which the fit
    /// approximates by σ² + 1/12), and along the streak it is closer than the centre of gravity
    /// over the same capsule (0.084 against 0.152 px RMS); the same from a smear 25 % short.
    #[test]
    fn the_streak_fit_is_honest_and_beats_the_centre_of_gravity_along_the_streak() {
        use rand::Rng;
        let (smear, sigma, flux) = ([19.7, 3.5], 0.663, 3000.0);
        let (read2, mid) = (25.0, [31.6, 32.3]);
        let template = segment(mid[0], mid[1], smear, sigma);
        let total: f64 = template.iter().map(|p| p.2).sum();
        let variance = |signal: f64| read2 + signal.max(0.0);
        let (mut nees, mut nees_short, mut along_fit, mut along_cog) = (0.0, 0.0, 0.0, 0.0);
        let len = smear[0].hypot(smear[1]);
        let along = |x: f64, y: f64| ((x - mid[0]) * smear[0] + (y - mid[1]) * smear[1]) / len;
        let trials = 400;
        for k in 0..trials {
            let mut rng = crate::rng::stream(7, &[k]);
            let start = [mid[0] + rng.random::<f64>() - 0.5, mid[1] + rng.random::<f64>() - 0.5];
            let px = noisy_capsule(&template, total, flux, mid, smear, &variance, &mut rng);
            let (x, y, f, c) = streak_fit(&px, smear, sigma, &variance, start).expect("converges");
            assert!((f - flux).abs() < 0.2 * flux, "flux {f}");
            nees += nees2([x - mid[0], y - mid[1]], c);
            along_fit += along(x, y).powi(2);
            let (xc, yc, _, _) = streak_centroid(&px, &variance).unwrap();
            along_cog += along(xc, yc).powi(2);
            // Started from a smear 25 % short, as a frame's own estimate can be: the length is free.
            let short = [0.75 * smear[0], 0.75 * smear[1]];
            let (x, y, _, c) = streak_fit(&px, short, sigma, &variance, start).expect("converges from short");
            nees_short += nees2([x - mid[0], y - mid[1]], c);
        }
        let mean_nees = nees / f64::from(trials as u32);
        assert!((1.6..=2.6).contains(&mean_nees), "mean NEES {mean_nees}");
        let mean_short = nees_short / f64::from(trials as u32);
        assert!((1.6..=2.6).contains(&mean_short), "mean NEES from a short smear {mean_short}");
        let (fit, cog) = ((along_fit / trials as f64).sqrt(), (along_cog / trials as f64).sqrt());
        // Measured: 0.084 px against 0.152 px.
        assert!(fit < 0.7 * cog, "along the streak: fit {fit} px, centre of gravity {cog} px");
    }

    /// Faint streaks keep their centre of gravity: the fit is refused under
    /// [`STREAK_FIT_MIN_SNR`]. 25-px streaks in read noise (30 DN²) and shot noise (gain 4),
    /// 400 seeded draws per flux. Without the SNR limit the fit's mean 2-D NEES was 9.5, 3.6,
    /// 2.3, 1.75 and 1.68 at 100, 200, 400, 800 and 1600 DN, the centre of gravity's 0.86–1.89
    /// (measured while the fit still held the length; not re-measured since it is free).
    #[test]
    fn the_streak_fit_is_refused_on_faint_streaks() {
        use rand::Rng;
        let (len, sigma, read2, mid) = (25.0, 0.663, 30.0, [31.6, 32.3]);
        let smear = [len * 0.985, len * 0.17];
        let template = segment(mid[0], mid[1], smear, sigma);
        let total: f64 = template.iter().map(|p| p.2).sum();
        let variance = |signal: f64| read2 + signal.max(0.0) / 4.0;
        // Fits kept of 400, and the mean NEES of those kept.
        let run = |flux: f64| -> (u32, f64) {
            let (mut kept, mut nees) = (0u32, 0.0);
            for k in 0..400 {
                let mut rng = crate::rng::stream(8, &[k]);
                let start = [mid[0] + rng.random::<f64>() - 0.5, mid[1] + rng.random::<f64>() - 0.5];
                let px = noisy_capsule(&template, total, flux, mid, smear, &variance, &mut rng);
                if let Some((x, y, _, c)) = streak_fit(&px, smear, sigma, &variance, start) {
                    kept += 1;
                    nees += nees2([x - mid[0], y - mid[1]], c);
                }
            }
            (kept, nees / f64::from(kept.max(1)))
        };
        assert_eq!(run(200.0).0, 0, "SNR about 3: never fitted");
        let (kept, nees) = run(1600.0);
        assert_eq!(kept, 400, "SNR about 20: always fitted");
        // 400 draws of chi-square(2): mean within +-0.3 of 2 at 3 sigma; [1.4, 2.6] as above.
        assert!((1.4..=2.6).contains(&nees), "mean NEES {nees}");
    }

    #[test]
    fn the_streak_fit_refuses_what_it_cannot_fit() {
        let v = |_: f64| 1.0;
        let px = segment(32.0, 32.0, [10.0, 0.0], 0.663);
        assert!(streak_fit(&px[..3], [10.0, 0.0], 0.663, &v, [32.0, 32.0]).is_none(), "too few pixels");
        assert!(streak_fit(&px, [0.0, 0.0], 0.663, &v, [32.0, 32.0]).is_none(), "no smear");
        assert!(streak_fit(&px, [10.0, 0.0], 0.663, &v, [f64::NAN, 32.0]).is_none(), "no start");
        let dark: Vec<_> = px.iter().map(|&(u, v, _)| (u, v, 0.0)).collect();
        assert!(streak_fit(&dark, [10.0, 0.0], 0.663, &v, [32.0, 32.0]).is_none(), "no signal");
        // Noise free, it lands on the midpoint.
        let (x, y, _, _) = streak_fit(&px, [10.0, 0.0], 0.663, &v, [32.8, 31.5]).unwrap();
        assert!((x - 32.0).abs() < 1e-2 && (y - 32.0).abs() < 1e-2, "{x} {y}");
    }

    #[test]
    fn common_smear_needs_agreeing_streaks() {
        let shape = |smear: [f64; 2]| BlobShape::of(segment(32.0, 32.0, smear, 0.663).into_iter()).unwrap();
        let same = [shape([10.0, 1.0]), shape([-10.0, -1.2]), shape([9.0, 0.8]), shape([11.0, 1.0])];
        let s = common_smear(&same).unwrap();
        assert!((s[0].hypot(s[1]) - 10.0).abs() < 1.1 && (s[1] / s[0] - 0.1).abs() < 0.03, "{s:?}");
        assert!(common_smear(&same[..2]).is_some(), "two 10-px streaks are enough");
        assert_eq!(common_smear(&[shape([6.0, 0.5]), shape([-6.0, -0.6])]), None, "two 6-px streaks are not");
        // Two long streaks that agree are; two that disagree in length or direction are not.
        let long = [shape([20.0, 2.0]), shape([-19.0, -2.2])];
        let s = common_smear(&long).unwrap();
        assert!((s[0].hypot(s[1]) - 20.0).abs() < 2.0 && (s[1] / s[0] - 0.1).abs() < 0.03, "{s:?}");
        assert_eq!(common_smear(&[shape([20.0, 2.0]), shape([12.0, 1.2])]), None, "lengths disagree");
        assert_eq!(common_smear(&[shape([20.0, 0.0]), shape([18.0, 9.0])]), None, "26° apart");
        let crossed = [shape([10.0, 0.0]), shape([0.0, 10.0]), shape([7.0, 7.0]), shape([-7.0, 7.0])];
        assert_eq!(common_smear(&crossed), None);
        let round = [shape([0.0, 0.0]), shape([0.5, 0.0]), shape([0.0, 1.0])];
        assert_eq!(common_smear(&round), None, "point sources are not streaks");
    }

    #[test]
    fn the_predicted_smear_is_the_rate_times_the_exposure_through_the_lens() {
        let cam = Camera::default();
        let f = cam.focal_length_px();
        let c = [f64::from(cam.width_px - 1) / 2.0, f64::from(cam.height_px - 1) / 2.0];
        // 1°/s about sensor y for 0.1 s: 0.1° of image motion along x at the centre.
        let m = Motion { rate_sensor_rad_s: [0.0, 1f64.to_radians(), 0.0], exposure_s: 0.1 };
        let s = predicted_smear_px(&cam, c, &m).unwrap();
        let want = f * (0.1f64.to_radians()).tan();
        assert!((s[0].abs() - want).abs() < 1e-3 * want && s[1].abs() < 1e-9, "{s:?} vs {want}");
        // About the boresight: nothing at the centre, tangential at the edge.
        let roll = Motion { rate_sensor_rad_s: [0.0, 0.0, 5f64.to_radians()], exposure_s: 0.1 };
        let s0 = predicted_smear_px(&cam, c, &roll).unwrap();
        assert!(s0[0].hypot(s0[1]) < 1e-9);
        let s1 = predicted_smear_px(&cam, [c[0] + 400.0, c[1]], &roll).unwrap();
        assert!(s1[0].abs() < 1e-6 && (s1[1].abs() - 400.0 * 5f64.to_radians() * 0.1).abs() < 0.05, "{s1:?}");
        let bad = Motion { rate_sensor_rad_s: [f64::NAN, 0.0, 0.0], exposure_s: 0.1 };
        assert_eq!(predicted_smear_px(&cam, c, &bad), None);
    }
}
