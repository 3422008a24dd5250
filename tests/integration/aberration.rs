//! Stellar aberration against an independent implementation: ERFA's `ab` (pyerfa, the C library
//! behind astropy; `pip install astropy` brings it), on 200 seeded directions and observer
//! velocities up to 40 km/s (the Earth's orbital speed plus a spacecraft's, with margin). ERFA's
//! gravitational term is switched off by a Sun distance of 1e12 AU: Sextant's formula is the pure
//! special-relativistic one.
//!
//! Tolerance: both are double precision and the displacement is < 30″ = 1.5e-4 rad, so rounding
//! is ~1e-16 rad; 1e-6″ (5e-12 rad) leaves room and still catches any first-order or
//! second-order mistake (the second-order term is ~1e-3″ at these speeds).

use nalgebra::Vector3;
use rand::Rng;
use sextant_core::units::ARCSEC_PER_RAD;
use sextant_core::world::aberration::{apparent_from_catalog, catalog_from_apparent, SPEED_OF_LIGHT_M_S};
use std::io::Write;
use std::process::{Command, Stdio};

const ERFA: &str = r#"
import json, sys
import numpy as np
import erfa
cases = json.load(sys.stdin)
out = []
for u, v in cases:
    beta = np.array(v) / 299792458.0
    out.append(list(erfa.ab(np.array(u), beta, 1e12, np.sqrt(1.0 - beta @ beta))))
print(json.dumps(out))
"#;

fn unit(rng: &mut impl Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        let n = v.norm();
        if n > 0.1 && n < 1.0 {
            return v / n;
        }
    }
}

#[test]
fn aberration_matches_erfa_ab() {
    let mut rng = sextant_core::rng::stream(15, &[0]);
    let cases: Vec<(Vector3<f64>, Vector3<f64>)> =
        (0..200).map(|_| (unit(&mut rng), unit(&mut rng) * rng.random_range(0.0..40_000.0))).collect();
    let json: Vec<[[f64; 3]; 2]> = cases.iter().map(|(u, v)| [[u.x, u.y, u.z], [v.x, v.y, v.z]]).collect();
    let input = serde_json::to_string(&json).expect("json");
    let mut child = Command::new("python3")
        .args(["-c", ERFA])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3");
    child.stdin.take().expect("stdin").write_all(input.as_bytes()).expect("write");
    let out = child.wait_with_output().expect("python3");
    assert!(out.status.success(), "pyerfa (pip install astropy): {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let reference: Vec<[f64; 3]> = serde_json::from_str(text.trim()).expect("erfa's JSON");
    assert_eq!(reference.len(), cases.len(), "{text}");
    let mut worst = 0.0f64;
    let mut largest_shift = 0.0f64;
    for ((u, v), r) in cases.iter().zip(&reference) {
        let ours = apparent_from_catalog(*u, *v).expect("valid");
        let erfa = Vector3::new(r[0], r[1], r[2]).normalize();
        let diff = ours.cross(&erfa).norm() * ARCSEC_PER_RAD;
        worst = worst.max(diff);
        largest_shift = largest_shift.max(u.cross(&ours).norm() * ARCSEC_PER_RAD);
        // And the correction takes ERFA's apparent place back to the catalog direction.
        let back = catalog_from_apparent(erfa, *v).expect("valid");
        assert!(back.cross(u).norm() * ARCSEC_PER_RAD < 1e-6, "{u:?} {v:?}");
    }
    eprintln!("aberration vs erfa.ab: worst {worst:.2e}\" over 200 cases, shifts up to {largest_shift:.1}\"");
    assert!(worst < 1e-6, "worst difference {worst}\" from erfa.ab");
    // The cases span the effect: 40 km/s moves a star up to asin(β) = 27.5".
    let max_possible = (40_000.0 / SPEED_OF_LIGHT_M_S).asin() * ARCSEC_PER_RAD;
    assert!(largest_shift > 20.0 && largest_shift <= max_possible + 1e-9, "{largest_shift}");
}

/// What aberration does to a star tracker's attitude, end to end on the core library: frames
/// rendered from the apparent sky of a LEO spacecraft on 2026 March 20 (the Earth's velocity from
/// `sextant_core::world::ephemeris`, plus 7.6 km/s of orbital velocity at right angles to it), detected
/// and identified lost in space, solved against the catalog (no correction) and against the
/// apparent catalog (`Catalog::apparent`, the correction). Uncorrected, the whole field moves
/// towards the apex, so the attitude is off by β sin θ (θ: the boresight's angle from the apex);
/// corrected, the error is the noise (issue 15 expects 20–26″ and the noise level).
#[test]
fn aberration_biases_the_attitude_by_beta_sin_theta_unless_corrected() {
    use sextant_core::attitude::Attitude;
    use sextant_core::measure::detect::DetectionConfig;
    use sextant_core::measure::identify::{lost_in_space, Database, IdentifyConfig, Observed};
    use sextant_core::measure::observe;
    use sextant_core::measure::wahba::attitude_error_arcsec;
    use sextant_core::sim::frame::{FixedPattern, FrameModel};
    use sextant_core::sim::sky::stars_in_view;
    use sextant_core::world::ephemeris::earth_heliocentric;

    let earth = earth_heliocentric(2_461_120.5).expect("2026-03-20");
    let across = earth.velocity_m_s.cross(&Vector3::z()).normalize();
    let velocity = earth.velocity_m_s + across * 7_600.0;
    let beta = velocity.norm() / SPEED_OF_LIGHT_M_S;
    let catalog = crate::frames::hipparcos();
    let apparent = catalog.apparent(velocity).expect("apparent sky");
    let model = FrameModel::default();
    let cam = model.camera;
    let db = Database::build(&catalog, IdentifyConfig::for_camera(cam.half_diagonal_fov_rad(), cam.focal_length_px()));
    let pattern = FixedPattern::new(&model);
    // Frame `k` of the sky `sky` at `truth`, detected.
    let observed = |sky: &sextant_core::catalog::Catalog, truth: &Attitude, k: u64| -> Vec<Observed> {
        let view = stars_in_view(sky, &model, truth, [0.0; 3], 7.5, 6.0).expect("view");
        let stars: Vec<_> = view.iter().map(|t| t.pixel_star()).collect();
        let frame = model.render(&stars, &pattern, 1515, k).expect("render");
        observe(&frame, &model.instrument(), &DetectionConfig::default()).expect("detect")
    };
    let mut rng = sextant_core::rng::stream(1515, &[]);
    let (mut solved, mut worst_bias_miss, mut bias_sum, mut corrected_sq, mut biggest) =
        (0u32, 0.0f64, 0.0, 0.0, 0.0f64);
    let mut rest_sq = 0.0;
    for k in 0..60u64 {
        let truth = Attitude::random(&mut rng);
        let obs = observed(&apparent, &truth, k);
        // The same attitude and noise without the motion: the noise level to compare with.
        let still_obs = observed(&catalog, &truth, k);
        let (Some(raw), Some(fixed), Some(at_rest)) = (
            lost_in_space(&db, &catalog, &obs),
            lost_in_space(&db, &apparent, &obs),
            lost_in_space(&db, &catalog, &still_obs),
        ) else {
            continue;
        };
        let (xb_rest, _) = attitude_error_arcsec(&at_rest.solution.attitude, &truth);
        rest_sq += xb_rest * xb_rest;
        solved += 1;
        let theta = truth.boresight_icrf().angle(&velocity);
        let expected = (beta * theta.sin()).asin() * ARCSEC_PER_RAD;
        let (xb_raw, _) = attitude_error_arcsec(&raw.solution.attitude, &truth);
        let (xb_fixed, roll_fixed) = attitude_error_arcsec(&fixed.solution.attitude, &truth);
        worst_bias_miss = worst_bias_miss.max((xb_raw - expected).abs());
        bias_sum += xb_raw;
        biggest = biggest.max(xb_raw);
        corrected_sq += xb_fixed * xb_fixed;
        assert!(xb_fixed < 2.0 && roll_fixed.abs() < 30.0, "frame {k}: corrected {xb_fixed}\" / {roll_fixed}\"");
    }
    assert!(solved >= 55, "{solved} of 60 solved");
    let corrected_rms = (corrected_sq / f64::from(solved)).sqrt();
    let rest_rms = (rest_sq / f64::from(solved)).sqrt();
    eprintln!(
        "aberration at {:.1} km/s (asin beta = {:.1}\"), {solved} frames: uncorrected cross-boresight mean {:.1}\", \
         largest {biggest:.1}\", within {worst_bias_miss:.2}\" of beta sin theta; corrected RMS {corrected_rms:.2}\" \
         (the same attitudes at rest: {rest_rms:.2}\")",
        velocity.norm() / 1e3,
        beta.asin() * ARCSEC_PER_RAD,
        bias_sum / f64::from(solved)
    );
    // The bias is the boresight's shift to within the noise and the field's differential
    // aberration (the apparent field is also magnified by ~β cos θ: arcseconds at its edge).
    assert!(worst_bias_miss < 3.0, "uncorrected bias {worst_bias_miss}\" from beta sin theta");
    assert!(biggest > 18.0, "some boresights near right angles to the apex: {biggest}\"");
    // Corrected, the error is the noise: the RMS of 55+ frames is within 30 % of the same
    // attitudes at rest (each RMS of 55 two-dimensional errors spreads by ~1/(2 sqrt 55) = 7 %).
    assert!(corrected_rms < 1.3 * rest_rms, "corrected RMS {corrected_rms}\" against {rest_rms}\" at rest");
}
