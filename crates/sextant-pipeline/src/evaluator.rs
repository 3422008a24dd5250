//! The evaluator: scores star lists and attitude solutions against the simulator's truth, frame by
//! frame, matched by header stamp. Messages of one frame may arrive in any order; each waits (in a
//! bounded buffer) for the others.

use crate::convert::attitude_from_msg;
use anyhow::Result;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use sextant_core::units::ARCSEC_PER_RAD;
use sextant_msgs::builtin_interfaces::Time;
use sextant_msgs::sextant::{AttitudeError, AttitudeSolution, CentroidError, SkyTruth, StarObservations};
use sextant_msgs::std_msgs::Header;
use std::collections::BTreeMap;

/// Configuration of the `evaluator` node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct EvaluatorConfig {
    /// True stars up to this V count towards completeness. Default 6.0.
    pub mag_limit: f64,
    /// A detection within this distance of a true star matches it, px. Default 1.5.
    pub match_radius_px: f64,
    /// Frames kept waiting for their other messages. Default 256.
    pub buffer_frames: usize,
}

impl Default for EvaluatorConfig {
    fn default() -> Self {
        EvaluatorConfig { mag_limit: 6.0, match_radius_px: crate::score::CENTROID_MATCH_RADIUS_PX, buffer_frames: 256 }
    }
}

#[derive(Default)]
struct Pending {
    truth: Option<SkyTruth>,
    stars: Option<StarObservations>,
    attitude: Option<AttitudeSolution>,
    centroid_done: bool,
}

/// What the evaluator produced for a message.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outputs {
    /// Star-list scores completed by the message.
    pub centroid: Vec<CentroidError>,
    /// Attitude scores completed by the message.
    pub attitude: Vec<AttitudeError>,
    /// Of the valid ones, the stamp (s) and the error about the sensor axes ([`error_axes_arcsec`]).
    pub attitude_axes: Vec<(f64, [f64; 3])>,
}

/// The evaluator.
pub struct Evaluator {
    cfg: EvaluatorConfig,
    pending: BTreeMap<Time, Pending>,
    /// Frames dropped from the buffer before they were complete.
    pub evicted: u64,
}

impl Evaluator {
    /// An evaluator.
    pub fn new(cfg: EvaluatorConfig) -> Evaluator {
        Evaluator { cfg, pending: BTreeMap::new(), evicted: 0 }
    }

    /// Add truth.
    pub fn on_truth(&mut self, m: SkyTruth) -> Outputs {
        let t = m.header.stamp;
        self.entry(t).truth = Some(m);
        self.flush(t)
    }

    /// Add a star list.
    pub fn on_stars(&mut self, m: StarObservations) -> Outputs {
        let t = m.header.stamp;
        self.entry(t).stars = Some(m);
        self.flush(t)
    }

    /// Add an attitude solution.
    pub fn on_attitude(&mut self, m: AttitudeSolution) -> Outputs {
        let t = m.header.stamp;
        self.entry(t).attitude = Some(m);
        self.flush(t)
    }

    fn entry(&mut self, t: Time) -> &mut Pending {
        while self.pending.len() >= self.cfg.buffer_frames.max(1) && !self.pending.contains_key(&t) {
            self.pending.pop_first();
            self.evicted += 1;
        }
        self.pending.entry(t).or_default()
    }

    fn flush(&mut self, t: Time) -> Outputs {
        let mut out = Outputs::default();
        let Some(p) = self.pending.get_mut(&t) else { return out };
        let Some(truth) = &p.truth else { return out };
        if let (Some(stars), false) = (&p.stars, p.centroid_done) {
            out.centroid.push(centroid_error(truth, stars, &self.cfg));
            p.centroid_done = true;
        }
        if let (Some(stars), Some(att)) = (&p.stars, &p.attitude) {
            match attitude_error(truth, stars, att) {
                Ok(e) => out.attitude.push(e),
                Err(e) => log::warn!("frame at {:.3} s: {e:#}", t.as_secs_f64()),
            }
            if let Ok(Some(axes)) = error_axes_arcsec(truth, att) {
                out.attitude_axes.push((t.as_secs_f64(), axes));
            }
            self.pending.remove(&t);
        }
        out
    }
}

/// Pair points of `a` with points of `b` within `radius_px`, nearest pairs first, each point used
/// at most once: `(index in a, index in b)`. Points are `(u, v)` pixels; `None` points take no
/// part (flagged detections).
pub fn pair_nearest(a: &[Option<(f64, f64)>], b: &[Option<(f64, f64)>], radius_px: f64) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (ai, pa) in a.iter().enumerate() {
        let Some((au, av)) = pa else { continue };
        for (bi, pb) in b.iter().enumerate() {
            let Some((bu, bv)) = pb else { continue };
            let d = (bu - au).hypot(bv - av);
            if d <= radius_px {
                pairs.push((d, ai, bi));
            }
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    let (mut used_a, mut used_b) = (vec![false; a.len()], vec![false; b.len()]);
    let mut out = Vec::new();
    for (_, ai, bi) in pairs {
        if !used_a[ai] && !used_b[bi] {
            used_a[ai] = true;
            used_b[bi] = true;
            out.push((ai, bi));
        }
    }
    out
}

/// The clean detections of a star list as points for [`pair_nearest`] (flagged ones are `None`).
pub fn clean_points(stars: &StarObservations) -> Vec<Option<(f64, f64)>> {
    stars.stars.iter().map(|s| (s.flags == 0).then_some((s.u_px, s.v_px))).collect()
}

/// Match clean detections to true stars (nearest first, each used once): `(truth index, star index)`.
pub fn matches(truth: &SkyTruth, stars: &StarObservations, radius: f64) -> Vec<(usize, usize)> {
    let true_points: Vec<_> = truth.stars.iter().map(|t| Some((t.u_px, t.v_px))).collect();
    pair_nearest(&true_points, &clean_points(stars), radius)
}

/// Running totals of scored frames: the one aggregate behind the evaluator node's closing line
/// and `sextant eval`'s summary table. Add every frame once ([`Scores::add_frame`]), its attitude
/// score and its star-list score when there are any.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scores {
    /// Frames added.
    pub frames: u64,
    /// Frames with a valid attitude.
    pub solved: u64,
    /// Valid attitudes with a wrong identification.
    pub wrong: u64,
    /// Valid attitude scores added.
    pub attitudes: u64,
    sum_cross_boresight2: f64,
    sum_roll2: f64,
    sum_nees: f64,
    /// Star-list scores with a finite centroid RMS.
    pub centroid_frames: u64,
    sum_centroid2: f64,
    /// True stars within the evaluator's magnitude limit, summed over the star-list scores.
    pub stars_true: u64,
    /// Of those, matched by a clean detection.
    pub stars_matched: u64,
    /// Clean detections matching no true star.
    pub spurious: u64,
    /// `(stamp s, error about sensor x, y, z arcsec)` of the valid attitudes added with
    /// [`Scores::add_error_axes`], for [`Scores::error_terms`].
    pub error_series: Vec<(f64, [f64; 3])>,
}

impl Scores {
    /// Count a frame, solved or not.
    pub fn add_frame(&mut self, solved: bool) {
        self.frames += 1;
        self.solved += u64::from(solved);
    }

    /// Add an attitude score (only valid ones carry errors).
    pub fn add_attitude(&mut self, e: &AttitudeError) {
        if !e.valid {
            return;
        }
        self.attitudes += 1;
        self.wrong += u64::from(e.wrong_identification);
        self.sum_cross_boresight2 += e.cross_boresight_arcsec.powi(2);
        self.sum_roll2 += e.roll_arcsec.powi(2);
        if e.nees.is_finite() {
            self.sum_nees += e.nees;
        }
    }

    /// Add a valid attitude's error about the sensor axes ([`error_axes_arcsec`]) at `stamp_s`.
    pub fn add_error_axes(&mut self, stamp_s: f64, axes_arcsec: [f64; 3]) {
        if stamp_s.is_finite() && axes_arcsec.iter().all(|a| a.is_finite()) {
            self.error_series.push((stamp_s, axes_arcsec));
        }
    }

    /// The attitude error split into the terms of a star-sensor specification
    /// ([`ErrorTerms`]), from the series added with [`Scores::add_error_axes`].
    pub fn error_terms(&self) -> ErrorTerms {
        ErrorTerms::of(&self.error_series)
    }

    /// Add a star-list score.
    pub fn add_centroid(&mut self, c: &CentroidError) {
        self.stars_true += u64::from(c.stars_true);
        self.stars_matched += u64::from(c.stars_matched);
        self.spurious += u64::from(c.spurious);
        if c.rms_error_px.is_finite() {
            self.sum_centroid2 += c.rms_error_px.powi(2);
            self.centroid_frames += 1;
        }
    }

    fn per_attitude(&self, sum: f64) -> f64 {
        sum / self.attitudes.max(1) as f64
    }

    /// RMS cross-boresight error of the valid attitudes, arcsec.
    pub fn cross_boresight_rms_arcsec(&self) -> f64 {
        self.per_attitude(self.sum_cross_boresight2).sqrt()
    }

    /// RMS roll error of the valid attitudes, arcsec.
    pub fn roll_rms_arcsec(&self) -> f64 {
        self.per_attitude(self.sum_roll2).sqrt()
    }

    /// Mean NEES of the valid attitudes (3 for an honest covariance).
    pub fn mean_nees(&self) -> f64 {
        self.per_attitude(self.sum_nees)
    }

    /// RMS over frames of the per-frame centroid RMS, px.
    pub fn centroid_rms_px(&self) -> f64 {
        (self.sum_centroid2 / self.centroid_frames.max(1) as f64).sqrt()
    }

    /// Matched over true stars.
    pub fn completeness(&self) -> f64 {
        self.stars_matched as f64 / self.stars_true.max(1) as f64
    }

    /// Spurious detections per frame.
    pub fn spurious_per_frame(&self) -> f64 {
        self.spurious as f64 / self.frames.max(1) as f64
    }
}

/// The attitude error of a run split as ECSS-E-ST-60-20C splits a star sensor's error, per
/// sensor axis (x and y cross-boresight, z the roll about the boresight), arcsec:
///
/// | term | here | ECSS-E-ST-60-20C |
/// |---|---|---|
/// | `bias` | the mean error | bias (the constant part) |
/// | `low_frequency` | `sqrt(max(0, var − nea²))`: the error that changes slowly from frame to frame | low-frequency error: FOV and pixel spatial errors (the centroid biases of the stars in view, which change as they move across the field), thermo-elastic (none in a simulation) |
/// | `nea` | `sqrt(Σ (e[k+1] − e[k])² / 2(n−1))` over consecutive frames | temporal noise, the noise-equivalent angle (white from frame to frame: its variance is half that of a difference) |
/// | `rms` | `sqrt(bias² + var)` | the total |
///
/// Pairs of frames further apart than 1.5 times the median interval (a frame not solved between
/// them) are left out of the temporal noise. With fewer than 2 frames the terms are NaN.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorTerms {
    /// Frames in the series.
    pub frames: usize,
    /// Mean error per axis.
    pub bias: [f64; 3],
    /// Slowly varying error per axis (spatial errors).
    pub low_frequency: [f64; 3],
    /// Temporal noise per axis (noise-equivalent angle, 1σ).
    pub nea: [f64; 3],
    /// Total RMS per axis.
    pub rms: [f64; 3],
}

impl ErrorTerms {
    /// The terms of a series of `(stamp s, [x, y, z] arcsec)` (sorted by stamp here).
    pub fn of(series: &[(f64, [f64; 3])]) -> ErrorTerms {
        let mut s: Vec<(f64, [f64; 3])> = series.to_vec();
        s.sort_by(|a, b| a.0.total_cmp(&b.0));
        let n = s.len();
        let nan = [f64::NAN; 3];
        let mut out = ErrorTerms { frames: n, bias: nan, low_frequency: nan, nea: nan, rms: nan };
        if n < 2 {
            return out;
        }
        let mut gaps: Vec<f64> = s.windows(2).map(|w| w[1].0 - w[0].0).collect();
        gaps.sort_by(f64::total_cmp);
        let limit = 1.5 * gaps[gaps.len() / 2];
        for axis in 0..3 {
            let mean = s.iter().map(|e| e.1[axis]).sum::<f64>() / n as f64;
            let var = s.iter().map(|e| (e.1[axis] - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            let (mut d2, mut pairs) = (0.0, 0usize);
            for w in s.windows(2).filter(|w| w[1].0 - w[0].0 <= limit) {
                d2 += (w[1].1[axis] - w[0].1[axis]).powi(2);
                pairs += 1;
            }
            let nea = if pairs > 0 { (d2 / (2.0 * pairs as f64)).sqrt() } else { f64::NAN };
            out.bias[axis] = mean;
            out.nea[axis] = nea;
            out.low_frequency[axis] = (var - nea * nea).max(0.0).sqrt();
            out.rms[axis] = (mean * mean + var).sqrt();
        }
        out
    }
}

/// The error of a valid solution about the sensor axes, arcsec: the rotation vector `φ` of
/// `sensor_from_inertial(truth) · inertial_from_sensor(estimate)`, the estimated sensor frame
/// seen from the true one (x, y cross-boresight, z the roll about the boresight). `None` for an
/// invalid solution; an error for a malformed quaternion.
pub fn error_axes_arcsec(truth: &SkyTruth, att: &AttitudeSolution) -> Result<Option<[f64; 3]>> {
    if !att.valid {
        return Ok(None);
    }
    let t = attitude_from_msg(&truth.inertial_from_sensor)?;
    let e = attitude_from_msg(&att.inertial_from_sensor)?;
    let phi: Vector3<f64> = crate::score::error_axes_rad(&t, &e) * ARCSEC_PER_RAD;
    Ok(Some([phi.x, phi.y, phi.z]))
}

/// Score a star list.
pub fn centroid_error(truth: &SkyTruth, stars: &StarObservations, cfg: &EvaluatorConfig) -> CentroidError {
    let m = matches(truth, stars, cfg.match_radius_px);
    let in_limit = |ti: usize| truth.stars[ti].magnitude <= cfg.mag_limit;
    let scored: Vec<_> = m.iter().filter(|(ti, _)| in_limit(*ti)).collect();
    let n = scored.len().max(1) as f64;
    let (mut su, mut sv, mut s2, mut sm2) = (0.0, 0.0, 0.0, 0.0);
    for &&(ti, si) in &scored {
        let (t, s) = (&truth.stars[ti], &stars.stars[si]);
        let (du, dv) = (s.u_px - t.u_px, s.v_px - t.v_px);
        su += du;
        sv += dv;
        s2 += du * du + dv * dv;
        if s.magnitude.is_finite() {
            sm2 += (s.magnitude - t.magnitude).powi(2);
        }
    }
    let clean = stars.stars.iter().filter(|s| s.flags == 0).count();
    let nan_if_empty = |v: f64| if scored.is_empty() { f64::NAN } else { v };
    CentroidError {
        header: Header { stamp: truth.header.stamp, frame_id: truth.header.frame_id.clone() },
        algorithm: stars.algorithm.clone(),
        stars_true: truth.stars.iter().filter(|t| t.magnitude <= cfg.mag_limit).count() as u32,
        stars_detected: clean as u32,
        stars_matched: scored.len() as u32,
        spurious: (clean - m.len()) as u32,
        rms_error_px: nan_if_empty((s2 / n).sqrt()),
        mean_error_u_px: nan_if_empty(su / n),
        mean_error_v_px: nan_if_empty(sv / n),
        rms_magnitude_error: nan_if_empty((sm2 / n).sqrt()),
    }
}

/// Score an attitude solution. Errors for a malformed truth quaternion.
pub fn attitude_error(truth: &SkyTruth, stars: &StarObservations, att: &AttitudeSolution) -> Result<AttitudeError> {
    let mut out = AttitudeError {
        header: Header { stamp: truth.header.stamp, frame_id: "icrf".into() },
        algorithm: att.algorithm.clone(),
        valid: att.valid,
        stars_matched: att.matched_catalog_id.len() as u32,
        cross_boresight_arcsec: f64::NAN,
        roll_arcsec: f64::NAN,
        total_arcsec: f64::NAN,
        nees: f64::NAN,
        wrong_identification: false,
    };
    if !att.valid {
        return Ok(out);
    }
    let Some(axes) = error_axes_arcsec(truth, att)? else { return Ok(out) };
    let phi = Vector3::from(axes) / ARCSEC_PER_RAD;
    out.cross_boresight_arcsec = phi.x.hypot(phi.y) * ARCSEC_PER_RAD;
    out.roll_arcsec = phi.z * ARCSEC_PER_RAD;
    out.total_arcsec = phi.norm() * ARCSEC_PER_RAD;
    let p = Matrix3::from_row_slice(&att.covariance_rad2);
    out.nees = crate::score::nees(&phi, &p).unwrap_or(f64::NAN);
    // The shared rule (crate::score): each matched star on the true star of its id.
    // Identification check: each matched star must sit on the true star of that catalog id.
    for (&oi, &id) in att.matched_observation_index.iter().zip(&att.matched_catalog_id) {
        let Some(s) = stars.stars.get(oi as usize) else {
            out.wrong_identification = true;
            continue;
        };
        let ok = truth.stars.iter().any(|t| {
            t.catalog_id == id && crate::score::names_the_right_star((s.u_px - t.u_px).hypot(s.v_px - t.v_px))
        });
        out.wrong_identification |= !ok;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use sextant_msgs::sextant::{StarObservation, TrueStar};

    /// A bias, a slow sinusoid (the spatial error) and white noise per axis come out as the
    /// three terms. n = 4000 frames: the NEA's relative standard error is 1/sqrt(2n) = 1.1 %, the
    /// bias's σ/sqrt(n) (the sinusoid spans whole periods), tolerances 5 of them.
    #[test]
    fn error_terms_split_bias_slow_error_and_temporal_noise() {
        use rand::Rng;
        let mut rng = sextant_core::rng::stream(5, &[]);
        let (bias, slow, white) = ([1.0, -2.0, 5.0], [0.0, 2.0, 4.0], [0.5, 1.0, 3.0]);
        let n = 4000;
        let mut series: Vec<(f64, [f64; 3])> = (0..n)
            .map(|k| {
                let t = k as f64 * 0.1;
                let phase = 2.0 * std::f64::consts::PI * k as f64 / 400.0;
                let mut e = [0.0; 3];
                for a in 0..3 {
                    let g: f64 = rng.sample(rand_distr::StandardNormal);
                    e[a] = bias[a] + slow[a] * phase.sin() + white[a] * g;
                }
                (t, e)
            })
            .collect();
        // An unsolved frame: the pair around the gap is left out; and arrival order does not matter.
        series.remove(1234);
        series.swap(0, 10);
        let t = ErrorTerms::of(&series);
        assert_eq!(t.frames, n - 1);
        for a in 0..3 {
            let nea_tol = 5.0 * white[a] / (2.0 * n as f64).sqrt();
            assert!((t.nea[a] - white[a]).abs() < nea_tol, "axis {a}: nea {} vs {}", t.nea[a], white[a]);
            assert!((t.bias[a] - bias[a]).abs() < 5.0 * white[a] / (n as f64).sqrt(), "axis {a}: bias {}", t.bias[a]);
            let lf = slow[a] / 2f64.sqrt();
            // The slow term's own scatter: var − nea² carries the NEA's error, ~2σ·δσ.
            let lf_tol =
                if lf > 0.0 { 5.0 * white[a] * nea_tol / lf + 0.05 * lf } else { (4.0 * white[a] * nea_tol).sqrt() };
            assert!((t.low_frequency[a] - lf).abs() < lf_tol, "axis {a}: low frequency {} vs {lf}", t.low_frequency[a]);
            let rms = (bias[a] * bias[a] + lf * lf + white[a] * white[a]).sqrt();
            assert!((t.rms[a] - rms).abs() < 0.03 * rms, "axis {a}: rms {} vs {rms}", t.rms[a]);
        }
        assert!(ErrorTerms::of(&series[..1]).nea[0].is_nan());
    }

    fn truth() -> SkyTruth {
        SkyTruth {
            header: Header { stamp: Time { sec: 1, nanosec: 0 }, frame_id: "star_tracker".into() },
            stars: vec![
                TrueStar { catalog_id: 7, u_px: 10.0, v_px: 20.0, magnitude: 3.0, ..Default::default() },
                TrueStar { catalog_id: 8, u_px: 100.0, v_px: 200.0, magnitude: 5.0, ..Default::default() },
                TrueStar { catalog_id: 9, u_px: 500.0, v_px: 500.0, magnitude: 7.0, ..Default::default() },
            ],
            ..Default::default()
        }
    }

    fn star(u: f64, v: f64, mag: f64) -> StarObservation {
        StarObservation { u_px: u, v_px: v, magnitude: mag, ..Default::default() }
    }

    #[test]
    fn scores_a_star_list_in_any_arrival_order() {
        let stars = StarObservations {
            header: truth().header,
            algorithm: "cog".into(),
            stars: vec![
                star(10.3, 20.4, 3.1),
                star(100.0, 200.0, 5.0),
                star(700.0, 700.0, 6.0),
                StarObservation { flags: 2, ..star(500.0, 500.0, 7.0) },
            ],
            ..Default::default()
        };
        let mut ev = Evaluator::new(EvaluatorConfig::default());
        assert!(ev.on_stars(stars.clone()).centroid.is_empty(), "waits for truth");
        let out = ev.on_truth(truth());
        let c = &out.centroid[0];
        assert_eq!((c.stars_true, c.stars_detected, c.stars_matched, c.spurious), (2, 3, 2, 1));
        assert!((c.rms_error_px - (0.25f64 / 2.0).sqrt()).abs() < 1e-12, "{}", c.rms_error_px);
        assert!((c.mean_error_u_px - 0.15).abs() < 1e-12);
        assert!((c.rms_magnitude_error - (0.01f64 / 2.0).sqrt()).abs() < 1e-12);

        // Attitude: a 10" error about x with a (10")² covariance has NEES 1; a wrong id is caught.
        let arc = 1.0 / ARCSEC_PER_RAD;
        let q = nalgebra::UnitQuaternion::from_scaled_axis(Vector3::new(10.0 * arc, 0.0, 0.0));
        let cov = (10.0 * arc).powi(2);
        let att = AttitudeSolution {
            header: truth().header,
            valid: true,
            inertial_from_sensor: sextant_msgs::geometry_msgs::Quaternion { x: q.i, y: q.j, z: q.k, w: q.w },
            covariance_rad2: [cov, 0.0, 0.0, 0.0, cov, 0.0, 0.0, 0.0, cov],
            matched_observation_index: vec![0, 1],
            matched_catalog_id: vec![7, 9],
            ..Default::default()
        };
        let e = &ev.on_attitude(att.clone()).attitude[0];
        assert!((e.cross_boresight_arcsec - 10.0).abs() < 1e-9 && e.roll_arcsec.abs() < 1e-9);
        assert!((e.nees - 1.0).abs() < 1e-9, "{}", e.nees);
        assert!(e.wrong_identification, "id 9 is not at star 1");
        let good =
            attitude_error(&truth(), &stars, &AttitudeSolution { matched_catalog_id: vec![7, 8], ..att }).unwrap();
        assert!(!good.wrong_identification);
    }

    #[test]
    fn the_buffer_is_bounded() {
        let mut ev = Evaluator::new(EvaluatorConfig { buffer_frames: 4, ..Default::default() });
        for k in 0..10 {
            ev.on_stars(StarObservations {
                header: Header { stamp: Time { sec: k, nanosec: 0 }, ..Default::default() },
                ..Default::default()
            });
        }
        assert_eq!(ev.evicted, 6);
        // An invalid solution is scored as such.
        let out = ev.on_truth(SkyTruth {
            header: Header { stamp: Time { sec: 9, nanosec: 0 }, ..Default::default() },
            ..Default::default()
        });
        assert_eq!(out.centroid.len(), 1);
        let out = ev.on_attitude(AttitudeSolution {
            header: Header { stamp: Time { sec: 9, nanosec: 0 }, ..Default::default() },
            ..Default::default()
        });
        assert!(!out.attitude[0].valid && out.attitude[0].total_arcsec.is_nan());
    }
}
