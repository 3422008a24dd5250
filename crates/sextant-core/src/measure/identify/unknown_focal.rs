//! Lost in space when the focal length is known only to a range (a lens's nominal value, or
//! nothing at all): the camera-agnostic search behind `sextant solve IMAGE [--fov-deg F]`.
//!
//! # Method
//! Pattern keys are ratios of angles, so they barely depend on the focal length: for a field of
//! half-width θ a wrong focal length changes a ratio by about θ²/3 of its error (10⁻³ of a ratio
//! for a 10° field known to 10 %), well inside the key's bins. So:
//! 1. Back-project the detections with the range's geometric mean `f₀` (pinhole, principal point
//!    at the image centre) and query the database as [`super::lost_in_space`] does.
//! 2. For each candidate, the focal length that makes the observed pattern as large as the
//!    catalog's: `f = f₀·θ_obs/θ_cat` of the pattern's largest angle. Candidates outside the
//!    range are dropped; the four stars are back-projected again with `f` and must fit as a
//!    rigid rotation (Wahba).
//! 3. Verification as in [`super::lost_in_space`] (binomial chance-match probability), against
//!    the brightest catalog stars in the field (`verify_catalog_stars` of them: real frames
//!    reach a depth no setting can know in advance) and the brightest `verify_observations`
//!    detections.
//! 4. The accepted match is refined in six rounds of re-matching (radius 3, 2, then 1 times the
//!    match radius among the verification stars, where a wide radius finds few chance matches;
//!    then three rounds on every detection: a focal length 1 % off moves the edge stars by more
//!    than the radius): the attitude solved on the matches (outliers left out), the focal
//!    length by least squares on all matched stars' predicted normalised coordinates
//!    (`f = Σ m·t / Σ t·t`, `m` the pixel offset from the principal point, `t` the predicted
//!    `(X/Z, Y/Z)`).

use super::{
    binomial_tail, keys, largest_angle, match_in_field, quads, shape, solve_matches, Database, Identification, Mode,
    Observed,
};
use crate::catalog::Catalog;
use crate::measure::wahba::{solve_svd, VectorPair};
use nalgebra::Vector3;

/// Refinement rounds: match radius in units of the search's, and whether only the verification
/// stars (the brightest detections and catalog stars) take part.
const REFINE_ROUNDS: [(f64, bool); 6] =
    [(3.0, true), (2.0, true), (1.0, true), (1.0, false), (1.0, false), (1.0, false)];

/// A detection in pixels (ROS convention: the centre of pixel `(u, v)` is at `(u, v)`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelObservation {
    /// Column coordinate, pixels.
    pub x_px: f64,
    /// Row coordinate, pixels.
    pub y_px: f64,
    /// Position standard deviation, pixels (per axis).
    pub sigma_px: f64,
    /// Brightness, any unit (larger is brighter).
    pub flux: f64,
}

/// What is known of the image and how to search it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldSearch {
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Smallest and largest focal length to consider, pixels.
    pub focal_length_px_range: [f64; 2],
    /// A detection within this distance of a predicted star matches it, pixels (real lenses
    /// distort by pixels near the corners: a few pixels, scaled with the image).
    pub match_radius_px: f64,
    /// Brightest detections used for verification.
    pub verify_observations: usize,
    /// Brightest catalog stars in the field used for verification.
    pub verify_catalog_stars: usize,
}

impl FieldSearch {
    /// A search for a `width_px` x `height_px` image whose horizontal field lies in
    /// `[fov_min_deg, fov_max_deg]`; match radius 0.4 % of the larger side (at least 2 px).
    pub fn for_fov_range(width_px: u32, height_px: u32, fov_min_deg: f64, fov_max_deg: f64) -> Self {
        let f = |fov_deg: f64| 0.5 * f64::from(width_px) / (0.5 * fov_deg.to_radians()).tan();
        FieldSearch {
            width_px,
            height_px,
            focal_length_px_range: [f(fov_max_deg), f(fov_min_deg)],
            match_radius_px: (0.004 * f64::from(width_px.max(height_px))).max(2.0),
            verify_observations: 60,
            verify_catalog_stars: 120,
        }
    }

    fn centre(&self) -> [f64; 2] {
        [(f64::from(self.width_px) - 1.0) * 0.5, (f64::from(self.height_px) - 1.0) * 0.5]
    }

    fn half_diagonal_rad(&self, f_px: f64) -> f64 {
        (0.5 * f64::from(self.width_px).hypot(f64::from(self.height_px)) / f_px).atan()
    }
}

/// A solved image: the identification and the focal length found with it.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldSolution {
    /// Attitude, matches, residuals (as [`super::lost_in_space`] gives them).
    pub identification: Identification,
    /// The fitted focal length, pixels.
    pub focal_length_px: f64,
    /// The horizontal field of view that focal length gives, degrees.
    pub horizontal_fov_deg: f64,
    /// The detections as observations with the fitted focal length (the indices of
    /// `identification.matches` point into it, and into the input).
    pub observations: Vec<Observed>,
}

/// A detection as an observation for the focal length `f_px` (pinhole, principal point at the
/// image centre `[cx, cy]`).
fn observe_one(s: &PixelObservation, [cx, cy]: [f64; 2], f_px: f64) -> Observed {
    Observed {
        direction_sensor: Vector3::new((s.x_px - cx) / f_px, (s.y_px - cy) / f_px, 1.0).normalize(),
        sigma_rad: s.sigma_px / f_px,
        flux: s.flux,
    }
}

fn observe_at(stars: &[PixelObservation], search: &FieldSearch, f_px: f64) -> Vec<Observed> {
    stars.iter().map(|s| observe_one(s, search.centre(), f_px)).collect()
}

/// Lost in space with the focal length in `search.focal_length_px_range`. `None` when nothing
/// passes verification (a wrong attitude is worse than none).
pub fn lost_in_space_unknown_focal(
    db: &Database,
    catalog: &Catalog,
    stars: &[PixelObservation],
    search: &FieldSearch,
) -> Option<FieldSolution> {
    lost_in_space_fields(&[(db, *search)], catalog, stars)
}

/// Lost in space over several field ranges at once, each with the database built for it (a
/// ladder of fields when nothing is known): every pattern of detections, brightest first, is
/// looked up in every range's database before the next pattern, so the answer comes from the
/// brightest pattern that verifies in any range instead of after every pattern of the ranges
/// tried before. The detections' order and verification set are those of the first range.
/// Looks at the brightest [`super::MAX_OBSERVATIONS`] detections (ties by index), as
/// [`super::lost_in_space`] does, so a frame of tens of thousands of detections (hot pixels, a
/// Bayer mosaic) costs what a thousand do; the solution's indices point into `stars`.
pub fn lost_in_space_fields(
    fields: &[(&Database, FieldSearch)],
    catalog: &Catalog,
    stars: &[PixelObservation],
) -> Option<FieldSolution> {
    if stars.len() <= super::MAX_OBSERVATIONS {
        return fields_all(fields, catalog, stars);
    }
    let mut order: Vec<usize> = (0..stars.len()).collect();
    order.sort_by(|&a, &b| stars[b].flux.total_cmp(&stars[a].flux).then(a.cmp(&b)));
    order.truncate(super::MAX_OBSERVATIONS);
    let brightest: Vec<PixelObservation> = order.iter().map(|&i| stars[i]).collect();
    let mut found = fields_all(fields, catalog, &brightest)?;
    for m in &mut found.identification.matches {
        m.0 = order[m.0];
    }
    let (_, search) = fields.first()?;
    found.observations = observe_at(stars, search, found.focal_length_px);
    Some(found)
}

/// [`lost_in_space_fields`] on every detection given.
fn fields_all(
    fields: &[(&Database, FieldSearch)],
    catalog: &Catalog,
    stars: &[PixelObservation],
) -> Option<FieldSolution> {
    if stars.len() < 4 || stars.iter().any(|s| !(s.x_px.is_finite() && s.y_px.is_finite() && s.sigma_px > 0.0)) {
        return None;
    }
    let ranges_ok = fields.iter().all(|(_, s)| {
        let [lo, hi] = s.focal_length_px_range;
        lo > 0.0 && hi >= lo && hi.is_finite()
    });
    let (first_db, first) = fields.first()?;
    if !ranges_ok {
        return None;
    }
    // Per range: its mid focal length, the detections seen with it, and the largest pattern its
    // database holds as it would look with that focal length at the range's shortest one.
    let views: Vec<(f64, Vec<Observed>, f64)> = fields
        .iter()
        .map(|(db, search)| {
            let [f_min, f_max] = search.focal_length_px_range;
            let f0 = (f_min * f_max).sqrt();
            (f0, observe_at(stars, search, f0), db.cfg.max_pattern_sep_rad * f0 / f_min * 1.02)
        })
        .collect();
    let mut order: Vec<usize> = (0..stars.len()).collect();
    order.sort_by(|&a, &b| stars[b].flux.total_cmp(&stars[a].flux));
    let verify: Vec<usize> = order.iter().copied().take(first.verify_observations).collect();
    order.truncate(first_db.cfg.query_stars);
    let mut key_buf = Vec::new();
    for [a, b, c, d] in quads(order.len()) {
        let idx = [order[a], order[b], order[c], order[d]];
        for ((db, search), (f0, obs0, max_sep)) in fields.iter().zip(&views) {
            let cfg = &db.cfg;
            let [f_min, f_max] = search.focal_length_px_range;
            let v = idx.map(|i| obs0[i].direction_sensor);
            let (sh, ord) = shape(&v);
            if sh[5] > *max_sep {
                continue;
            }
            keys(&sh, cfg.bins, cfg.ratio_tolerance, &mut key_buf);
            for k in &key_buf {
                for cand in db.candidates(*k) {
                    let refs = cand.map(|j| db.dirs[j as usize]);
                    let f = f0 * sh[5] / largest_angle(&refs);
                    if !(f >= f_min * 0.98 && f <= f_max * 1.02) {
                        continue;
                    }
                    if let Some(found) = verify_candidate(db, catalog, stars, search, &idx, &ord, &refs, f, &verify) {
                        return Some(found);
                    }
                }
            }
        }
    }
    None
}

#[allow(clippy::too_many_arguments)]
fn verify_candidate(
    db: &Database,
    catalog: &Catalog,
    stars: &[PixelObservation],
    search: &FieldSearch,
    idx: &[usize; 4],
    ord: &[usize; 4],
    refs: &[Vector3<f64>; 4],
    f: f64,
    verify: &[usize],
) -> Option<FieldSolution> {
    let cfg = &db.cfg;
    let centre = search.centre();
    let radius = search.match_radius_px / f;
    // The four pattern stars first: most candidates end at the rigidity test.
    let pairs: Vec<VectorPair> = (0..4)
        .map(|j| {
            let o = observe_one(&stars[idx[ord[j]]], centre, f);
            VectorPair { body: o.direction_sensor, reference: refs[j], sigma_rad: o.sigma_rad }
        })
        .collect();
    let sol = solve_svd(&pairs).ok()?;
    let rigid = pairs.iter().all(|p| (sol.attitude.inertial_from_sensor() * p.body).angle(&p.reference) < 3.0 * radius);
    if !rigid {
        return None;
    }
    let vobs: Vec<Observed> = verify.iter().map(|&i| observe_one(&stars[i], centre, f)).collect();
    let fov_half = search.half_diagonal_rad(f);
    let (matched, in_field) = match_in_field(
        catalog,
        &sol.attitude,
        fov_half,
        cfg.verify_mag_limit,
        search.verify_catalog_stars,
        &vobs,
        radius,
    );
    if matched.len() < cfg.min_matches {
        return None;
    }
    // The chance that a detection lands within the radius of one of the field's predictions.
    let field_px2 = f64::from(search.width_px) * f64::from(search.height_px);
    let p = (in_field as f64 * std::f64::consts::PI * search.match_radius_px.powi(2) / field_px2).min(1.0);
    let pf = binomial_tail(vobs.len(), matched.len(), p);
    if pf > cfg.max_false_probability {
        return None;
    }
    // Refine the focal length and attitude: match widely first (a focal length a little off
    // moves the edge stars by more than the radius) among the verification stars (bright ones:
    // few chance matches in a wide radius), fit the attitude on the matches (outliers left out)
    // and the focal length on all of them; then narrow down, and use every detection. The
    // result is the round (or the verified candidate itself) that matched the most detections.
    let [cx, cy] = search.centre();
    let (mut f_now, mut attitude) = (f, sol.attitude);
    let solve_all = |f: f64, attitude: &crate::attitude::Attitude| {
        let obs = observe_at(stars, search, f);
        let (matched, _) = match_in_field(
            catalog,
            attitude,
            search.half_diagonal_rad(f),
            cfg.verify_mag_limit,
            usize::MAX,
            &obs,
            radius,
        );
        let solved = (matched.len() >= cfg.min_matches).then(|| solve_matches(&obs, &matched)).flatten();
        solved.map(|(solution, used)| (f, obs, solution, used))
    };
    let mut best = solve_all(f, &sol.attitude);
    for (widen, bright_only) in REFINE_ROUNDS {
        let all = observe_at(stars, search, f_now);
        let (obs, index, cap): (Vec<Observed>, Vec<usize>, usize) = if bright_only {
            (verify.iter().map(|&i| all[i]).collect(), verify.to_vec(), search.verify_catalog_stars)
        } else {
            (all, (0..stars.len()).collect(), usize::MAX)
        };
        let (matched, _) = match_in_field(
            catalog,
            &attitude,
            search.half_diagonal_rad(f_now),
            cfg.verify_mag_limit,
            cap,
            &obs,
            radius * widen,
        );
        if matched.len() < cfg.min_matches {
            continue;
        }
        let Some((solution, _)) = solve_matches(&obs, &matched) else { continue };
        let s_from_i = solution.attitude.sensor_from_inertial();
        let (mut num, mut den) = (0.0, 0.0);
        for &(k, _, r) in &matched {
            let (t, s) = (s_from_i * r, &stars[index[k]]);
            let (tx, ty) = (t.x / t.z, t.y / t.z);
            num += (s.x_px - cx) * tx + (s.y_px - cy) * ty;
            den += tx * tx + ty * ty;
        }
        if !(den > 0.0 && (num / den).is_finite()) {
            continue;
        }
        (f_now, attitude) = (num / den, solution.attitude);
        if let Some(candidate) = solve_all(f_now, &attitude) {
            if best.as_ref().is_none_or(|b| candidate.3.len() > b.3.len()) {
                best = Some(candidate);
            }
        }
    }
    let (f, obs, solution, used) = best?;
    let identification = Identification {
        residuals_arcsec: super::residuals(&obs, &solution, &used),
        solution,
        matches: used.iter().map(|&(i, id, _)| (i, id)).collect(),
        references_icrf: used.iter().map(|&(_, _, r)| r).collect(),
        false_probability: pf,
        mode: Mode::LostInSpace,
    };
    let horizontal_fov_deg = 2.0 * (0.5 * f64::from(search.width_px) / f).atan().to_degrees();
    Some(FieldSolution { identification, focal_length_px: f, horizontal_fov_deg, observations: obs })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::Attitude;
    use crate::camera::Camera;
    use crate::catalog::default_synthetic_catalog;
    use crate::measure::identify::IdentifyConfig;
    use crate::sim::frame::FrameModel;
    use crate::sim::sky::stars_in_view;
    use rand::Rng;

    /// Star lists of a 14.3° camera (1280x960, f = 5000 px) at 20 seeded attitudes, 0.1 px of
    /// noise and 3 false stars, searched over a ladder of three fields (10.5°, 13.1°, 16.4°)
    /// without being told which: every boresight within 5″ (roll within 60″), the focal length
    /// within 0.1 %.
    #[test]
    fn a_ladder_of_fields_finds_the_attitude_and_the_focal_length() {
        let catalog = default_synthetic_catalog().unwrap();
        let model = FrameModel {
            camera: Camera {
                width_px: 1280,
                height_px: 960,
                focal_length_mm: 5.0,
                pixel_pitch_um: 1.0,
                ..Camera::default()
            },
            ..FrameModel::default()
        };
        let fields = [10.5f64, 13.1, 16.4];
        let dbs: Vec<Database> =
            fields.iter().map(|f| Database::build(&catalog, IdentifyConfig::for_field(f.to_radians()))).collect();
        let ladder: Vec<(&Database, FieldSearch)> = dbs
            .iter()
            .zip(fields)
            .map(|(db, f)| (db, FieldSearch::for_fov_range(1280, 960, f / 1.12, f * 1.12)))
            .collect();
        let mut rng = crate::rng::stream(3, &[]);
        for _ in 0..20 {
            let truth = Attitude::random(&mut rng);
            let mut stars: Vec<PixelObservation> = stars_in_view(&catalog, &model, &truth, [0.0; 3], 7.0, 6.0)
                .unwrap()
                .iter()
                .map(|t| PixelObservation {
                    x_px: t.x_px + 0.1 * (rng.random::<f64>() - 0.5) * 3.46,
                    y_px: t.y_px + 0.1 * (rng.random::<f64>() - 0.5) * 3.46,
                    sigma_px: 0.1,
                    flux: t.flux_dn,
                })
                .collect();
            let top = stars.iter().map(|s| s.flux).fold(0.0, f64::max);
            for _ in 0..3 {
                stars.push(PixelObservation {
                    x_px: rng.random::<f64>() * 1279.0,
                    y_px: rng.random::<f64>() * 959.0,
                    sigma_px: 0.1,
                    flux: top,
                });
            }
            let found = lost_in_space_fields(&ladder, &catalog, &stars).expect("solved");
            let (cb, roll) =
                crate::measure::wahba::attitude_error_arcsec(&found.identification.solution.attitude, &truth);
            assert!(cb < 5.0 && roll.abs() < 60.0, "{cb}″ {roll}″");
            assert!((found.focal_length_px / 5000.0 - 1.0).abs() < 1e-3, "{}", found.focal_length_px);
        }
        // A frame of 6,000 detections, the real stars among 5,000+ fainter ones put first
        // (hot pixels, a Bayer mosaic): the brightest 1,000 are searched, and the answer's
        // indices point into the whole list.
        let truth = Attitude::random(&mut rng);
        let real: Vec<PixelObservation> = stars_in_view(&catalog, &model, &truth, [0.0; 3], 7.0, 6.0)
            .unwrap()
            .iter()
            .map(|t| PixelObservation { x_px: t.x_px, y_px: t.y_px, sigma_px: 0.1, flux: t.flux_dn })
            .collect();
        let faintest = real.iter().map(|s| s.flux).fold(f64::INFINITY, f64::min);
        let mut many: Vec<PixelObservation> = (0..6000 - real.len())
            .map(|_| PixelObservation {
                x_px: rng.random::<f64>() * 1279.0,
                y_px: rng.random::<f64>() * 959.0,
                sigma_px: 0.1,
                flux: 0.5 * faintest * rng.random::<f64>(),
            })
            .collect();
        let first_real = many.len();
        many.extend(real.iter().copied());
        let found = lost_in_space_fields(&ladder, &catalog, &many).expect("solved among 6,000 detections");
        let (cb, _) = crate::measure::wahba::attitude_error_arcsec(&found.identification.solution.attitude, &truth);
        assert!(cb < 5.0, "{cb}″");
        assert_eq!(found.observations.len(), many.len());
        assert!(found.identification.matches.iter().all(|&(i, _)| i >= first_real), "matched a faint false star");
        // Too few stars, or a bad range: no answer, no panic.
        assert!(lost_in_space_fields(&ladder, &catalog, &[]).is_none());
        let bad = FieldSearch { focal_length_px_range: [0.0, -1.0], ..ladder[0].1 };
        assert!(lost_in_space_unknown_focal(
            &dbs[0],
            &catalog,
            &[PixelObservation { x_px: 1.0, y_px: 1.0, sigma_px: 0.1, flux: 1.0 }; 5],
            &bad
        )
        .is_none());
    }
}
