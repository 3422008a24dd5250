//! The solve rate with a rolling shutter at 2°/s (issue 15).
//!
//! 200 seeded attitudes of the Hipparcos sky, each turning at 2°/s about a random axis, rendered
//! with a global shutter and with a rolling one (30 µs per row: a 31 ms readout of 1024 rows),
//! detected (the smear found from the blobs' shapes), identified lost-in-space and solved. A
//! solution is scored against the attitude at the frame's stamp (mid-readout). Printed as the
//! table of docs/frames.md, "Rolling shutter":
//! `cargo test --release -p sextant-tests --test integration rolling_shutter -- --nocapture`.

use rand::Rng;
use sextant_core::attitude::Attitude;
use sextant_core::measure::detect::DetectionConfig;
use sextant_core::measure::identify::{lost_in_space, Database, IdentifyConfig};
use sextant_core::measure::observe;
use sextant_core::measure::wahba::attitude_error_arcsec;
use sextant_core::sim::frame::{FixedPattern, FrameModel};
use sextant_core::sim::sky::stars_in_view;

/// (frames with 4 stars, solved within 60″, solved beyond, the solved frames' errors ″).
fn run(model: &FrameModel, rate_deg_s: f64, deskew: bool) -> (u32, u32, u32, Vec<f64>) {
    let catalog = crate::frames::hipparcos();
    let cam = model.camera;
    let db = Database::build(&catalog, IdentifyConfig::for_camera(cam.half_diagonal_fov_rad(), cam.focal_length_px()));
    let pattern = FixedPattern::new(model);
    let (mut eligible, mut solved, mut off) = (0u32, 0u32, 0u32);
    let mut errors = Vec::new();
    for k in 0..200u64 {
        let mut rng = sextant_core::rng::stream(17, &[k]);
        let truth = Attitude::random(&mut rng);
        let axis =
            nalgebra::Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5)
                .normalize();
        let rate = axis * rate_deg_s.to_radians();
        let stars: Vec<_> = stars_in_view(&catalog, model, &truth, rate.into(), 7.5, 6.0)
            .expect("view")
            .iter()
            .map(|t| t.pixel_star())
            .collect();
        let frame = model.render(&stars, &pattern, 7, k).expect("render");
        let mut obs = observe(&frame, &model.instrument(), &DetectionConfig::default()).expect("detect");
        if deskew {
            // The rate as a gyro gives it.
            sextant_core::measure::rolling_shutter::deskew(&mut obs, &cam, model.row_time_s, rate.into());
        }
        if obs.len() < 4 {
            continue;
        }
        eligible += 1;
        if let Some(id) = lost_in_space(&db, &catalog, &obs) {
            let (cb, roll) = attitude_error_arcsec(&id.solution.attitude, &truth);
            let e = cb.hypot(roll);
            if e < 60.0 {
                solved += 1;
            } else {
                off += 1;
            }
            errors.push(e);
        }
    }
    (eligible, solved, off, errors)
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// A rolling shutter at 2°/s: every frame is identified, but uncorrected the shear puts most
/// solutions beyond 60″ of the stamp's attitude; deskewed by the rate (a gyro's) they are as good
/// as a global shutter's, within the sampling noise of 200 frames.
#[test]
fn rolling_shutter_solve_rate_at_2_deg_s() {
    let global = FrameModel::default();
    let rolling = FrameModel { row_time_s: 30e-6, ..global };
    eprintln!(
        "shutter | frames with >= 4 stars | solved < 60\" | solved >= 60\" | median error \" | 95th percentile \""
    );
    let mut rows = Vec::new();
    for (name, model, deskew) in [
        ("global", &global, false),
        ("rolling 30 us/row", &rolling, false),
        ("rolling, deskewed by the rate", &rolling, true),
    ] {
        let (eligible, solved, off, mut errors) = run(model, 2.0, deskew);
        let (median, p95) = (percentile(&mut errors, 0.5), percentile(&mut errors, 0.95));
        eprintln!("{name} | {eligible} | {solved} | {off} | {median:.2} | {p95:.2}");
        rows.push((eligible, solved, off, median, p95));
    }
    let [g, raw, fixed] = [rows[0], rows[1], rows[2]];
    for r in [g, fixed] {
        assert_eq!(r.2, 0, "{} attitudes beyond 60\"", r.2);
        assert!(f64::from(r.1) >= 0.95 * f64::from(r.0), "{} of {}", r.1, r.0);
    }
    // Uncorrected: identified (the shear is within the matching tolerance), but sheared.
    assert!(f64::from(raw.1 + raw.2) >= 0.95 * f64::from(raw.0), "{} + {} of {}", raw.1, raw.2, raw.0);
    assert!(raw.3 > 5.0 * g.3, "median {} vs {}", raw.3, g.3);
    assert!(fixed.3 < 1.5 * g.3 && fixed.4 < 1.5 * g.4, "deskewed {fixed:?} vs global {g:?}");
}
