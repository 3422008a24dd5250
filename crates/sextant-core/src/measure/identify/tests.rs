//! Tests of the parent module.

use super::*;
use crate::catalog::{default_synthetic_catalog, synthetic_catalog};
use crate::measure::detect::DetectionConfig;
use crate::measure::observe;
use crate::sim::frame::{FixedPattern, FrameModel};
use crate::sim::sky::stars_in_view;
use rand::Rng;

#[test]
fn correcting_aberration_removes_its_bias_from_the_attitude() {
    use crate::measure::wahba::attitude_error_arcsec;
    let cat = default_synthetic_catalog().unwrap();
    // 30 km/s at right angles to the boresight (+x): every star 20.6" towards +y.
    let v = Vector3::new(0.0, 30_000.0, 0.0);
    let apparent = cat.apparent(v).unwrap();
    let truth = Attitude::from_ra_dec_roll_deg(0.0, 0.0, 15.0).unwrap();
    let model = FrameModel::default();
    let view = stars_in_view(&apparent, &model, &truth, [0.0; 3], 7.5, 0.0).unwrap();
    let obs: Vec<Observed> = view
        .iter()
        .map(|t| Observed {
            direction_sensor: Vector3::from(t.direction_sensor),
            sigma_rad: 5e-6,
            flux: 10.0 - t.v_mag,
        })
        .collect();
    let db = Database::build(
        &cat,
        IdentifyConfig::for_camera(model.camera.half_diagonal_fov_rad(), model.camera.focal_length_px()),
    );
    let id = lost_in_space(&db, &cat, &obs).expect("identified on catalog places");
    let (raw, _) = attitude_error_arcsec(&id.solution.attitude, &truth);
    assert!((raw - 20.6).abs() < 0.5, "uncorrected {raw}\"");
    let fixed = correct_aberration(&id, &obs, v).unwrap();
    let (xb, roll) = attitude_error_arcsec(&fixed.solution.attitude, &truth);
    assert!(xb < 0.01 && roll.abs() < 0.5, "corrected {xb}\" / {roll}\"");
    assert_eq!(fixed.matches, id.matches);
    assert!(fixed.residuals_arcsec.iter().all(|r| *r < 0.01), "{:?}", fixed.residuals_arcsec);
    assert!(correct_aberration(&id, &obs, Vector3::new(3e8, 0.0, 0.0)).is_err());
}

#[test]
fn propagation_turns_the_sensor_by_the_rate() {
    let prior = Attitude::from_ra_dec_roll_deg(10.0, 20.0, 30.0).unwrap();
    let next = propagate(&prior, [0.0, 0.0, 0.1], 2.0);
    let [ra, dec, roll] = next.to_ra_dec_roll_deg();
    // 0.2 rad about the boresight: the boresight stays, the roll grows by 11.46°.
    assert!((ra - 10.0).abs() < 1e-9 && (dec - 20.0).abs() < 1e-9, "{ra} {dec}");
    assert!((roll - 30.0 - 0.2f64.to_degrees()).abs() < 1e-9, "{roll}");
    // rate_between undoes it, about any axis.
    let w = [0.03, -0.02, 0.05];
    let later = propagate(&prior, w, 0.1);
    let back = rate_between(&prior, &later, 0.1).unwrap();
    assert!(back.iter().zip(w).all(|(a, b)| (a - b).abs() < 1e-12), "{back:?}");
    assert!(rate_between(&prior, &later, 0.0).is_none() && rate_between(&prior, &later, f64::NAN).is_none());
}

#[test]
fn binomial_tail_is_right() {
    assert!((binomial_tail(10, 0, 0.3) - 1.0).abs() < 1e-12);
    assert!((binomial_tail(4, 4, 0.5) - 1.0 / 16.0).abs() < 1e-12);
    assert!((binomial_tail(3, 2, 0.5) - 0.5).abs() < 1e-12);
}

/// The running factorial sums give the same bits as the quadratic form they replaced (every
/// factorial's logs summed afresh), so false-match probabilities, and the answers that compare
/// them, did not move.
#[test]
fn binomial_tail_keeps_the_bits_of_the_quadratic_form() {
    let quadratic = |n: usize, k: usize, p: f64| {
        let ln_fact = |m: usize| (1..=m).map(|i| (i as f64).ln()).sum::<f64>();
        let mut total = 0.0;
        for j in k..=n {
            let ln_term =
                ln_fact(n) - ln_fact(j) - ln_fact(n - j) + j as f64 * p.ln() + (n - j) as f64 * (1.0 - p).ln();
            total += ln_term.exp();
        }
        f64::min(total, 1.0)
    };
    for n in [1usize, 4, 17, 60, 130, 400] {
        for k in [1usize, 2, 5, 12, 40].into_iter().filter(|&k| k <= n) {
            for p in [1e-6, 0.003, 0.05, 0.4] {
                assert_eq!(binomial_tail(n, k, p).to_bits(), quadratic(n, k, p).to_bits(), "n {n} k {k} p {p}");
            }
        }
    }
}

#[test]
fn database_round_trips_through_bytes_and_rejects_damage() {
    let catalog = synthetic_catalog(3000, 1.0, 6.0, 4).unwrap();
    let cfg = IdentifyConfig::for_camera(0.25, 2909.0);
    let db = Database::build(&catalog, cfg);
    let bytes = db.to_bytes();
    let back = Database::from_bytes(&bytes).unwrap();
    assert_eq!(back.to_bytes(), bytes);
    assert_eq!(back.patterns(), db.patterns());
    assert_eq!(back.config(), db.config());
    let e = Database::from_bytes(&bytes[..bytes.len() - 3]).unwrap_err().to_string();
    assert!(e.contains("truncated") && e.starts_with("invalid identification database"), "{e}");
    assert!(Database::from_bytes(b"NOPE").unwrap_err().to_string().contains("magic"));
    let mut v2 = bytes.clone();
    v2[4] = 2;
    assert!(Database::from_bytes(&v2).unwrap_err().to_string().contains("version"));
    // Every truncation point fails cleanly.
    for cut in (0..bytes.len()).step_by(bytes.len() / 97 + 1) {
        assert!(Database::from_bytes(&bytes[..cut]).is_err());
    }
}

#[test]
fn keys_cover_neighbouring_bins_near_edges() {
    let mut k = Vec::new();
    keys(&[0.1, 0.2, 0.3, 0.4, 0.5, 1.0], 10, 0.0, &mut k);
    assert_eq!(k.len(), 1);
    keys(&[0.1001, 0.25, 0.35, 0.45, 0.55, 1.0], 10, 0.004, &mut k);
    assert_eq!(k.len(), 2, "only the first ratio is near an edge");
}

/// Render → detect → identify over 100 seeded attitudes, half of them with 3 false stars
/// (bright, at random places) added: every frame with enough stars is identified, never
/// wrongly; tracking from the truth agrees.
#[test]
fn lost_in_space_on_rendered_frames() {
    let catalog = default_synthetic_catalog().unwrap();
    let model = FrameModel::default();
    let cam = &model.camera;
    let cfg = IdentifyConfig::for_camera(cam.half_diagonal_fov_rad(), cam.focal_length_px());
    let db = Database::build(&catalog, cfg);
    assert!(
        db.pattern_stars() > 500 && db.patterns() > 1000,
        "{} stars {} patterns",
        db.pattern_stars(),
        db.patterns()
    );
    let pattern = FixedPattern::new(&model);
    let mut rng = crate::rng::stream(99, &[]);
    let (mut solved, mut wrong, mut frames) = (0, 0, 0);
    let mut max_gap: f64 = 0.0;
    let mut nees = Vec::new();
    for k in 0..100u64 {
        let truth = Attitude::random(&mut rng);
        let stars: Vec<_> = stars_in_view(&catalog, &model, &truth, [0.0; 3], 7.5, 6.0)
            .unwrap()
            .iter()
            .map(|t| t.pixel_star())
            .collect();
        let frame = model.render(&stars, &pattern, 3, k).unwrap();
        let mut obs: Vec<Observed> = observe(&frame, &model.instrument(), &DetectionConfig::default()).unwrap();
        if obs.len() < 8 {
            continue;
        }
        if k % 2 == 1 {
            for _ in 0..3 {
                let uv = [rng.random::<f64>() * 1023.0, rng.random::<f64>() * 1023.0];
                let d = cam.unproject(uv).unwrap();
                obs.push(Observed { direction_sensor: d.into_inner(), sigma_rad: 1e-5, flux: 5000.0 });
            }
        }
        frames += 1;
        if let Some(id) = lost_in_space(&db, &catalog, &obs) {
            if id.solution.attitude.angle_to(&truth) < 1e-3 {
                solved += 1;
                let err = (truth.sensor_from_inertial() * id.solution.attitude.inertial_from_sensor()).scaled_axis();
                let p_inv = id.solution.covariance_rad2.try_inverse().unwrap();
                nees.push((err.transpose() * p_inv * err)[0]);
            } else {
                wrong += 1;
            }
            let tracked = track(&db, &catalog, &obs, &truth).expect("tracking from the truth");
            let gap = tracked.solution.attitude.angle_to(&id.solution.attitude);
            max_gap = max_gap.max(gap);
            assert!(tracked.solution.attitude.angle_to(&truth) < 1e-4, "tracking off the truth");
        }
    }
    let mean_nees = nees.iter().sum::<f64>() / nees.len() as f64;
    eprintln!(
        "identify: database {} stars, {} patterns; solved {solved} of {frames}, wrong {wrong}; \
         tracking vs lost-in-space {max_gap:.1e} rad at most; mean NEES {mean_nees:.2}",
        db.pattern_stars(),
        db.patterns()
    );
    // Normalised squared attitude errors average 3 for an honest covariance; the mean of n
    // has standard error sqrt(6/n) (0.245 for 100): 3 ± 4 SE.
    assert!((mean_nees - 3.0).abs() < 4.0 * (6.0 / nees.len() as f64).sqrt(), "mean NEES {mean_nees}");
    assert_eq!(wrong, 0, "wrong attitudes accepted");
    assert!(solved as f64 >= 0.95 * frames as f64, "solved {solved} of {frames}");
}

/// The outlier test without its acos answers as the acos would, near the bound and away from
/// it, for angles from 0.01″ to 0.2 rad and vectors not quite unit.
#[test]
fn the_chord_outlier_test_agrees_with_the_angle() {
    let mut rng = crate::rng::stream(41, &[]);
    let exact = |u: &Vector3<f64>, v: &Vector3<f64>, s: f64| {
        let e = u.angle(v) / s;
        e * e <= OUTLIER_CHI2
    };
    let (mut near, mut kept) = (0, 0);
    for k in 0..200_000 {
        let u = Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, 1.0).normalize()
            * (1.0 + 1e-12 * (rng.random::<f64>() - 0.5));
        let sigma = 10f64.powf(-7.0 + 5.0 * rng.random::<f64>());
        // Angles around the bound (half the cases within 0.1 % of it) and anywhere below 0.2 rad.
        let bound = OUTLIER_CHI2.sqrt() * sigma;
        let angle =
            if k % 2 == 0 { bound * (1.0 + 2e-3 * (rng.random::<f64>() - 0.5)) } else { 0.2 * rng.random::<f64>() };
        let axis = u.cross(&Vector3::new(rng.random(), rng.random(), rng.random())).normalize();
        let v = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle) * u;
        let got = within_outlier_bound(&u, &v, sigma);
        assert_eq!(got, exact(&u, &v, sigma), "angle {angle:e}, sigma {sigma:e}");
        near += usize::from(k % 2 == 0);
        kept += usize::from(got);
    }
    // Both answers were given many times.
    assert!(near == 100_000 && kept > 40_000 && kept < 160_000, "{kept}");
}
