//! Issue 4's acceptance runs on the core library: 1000 seeded attitudes at the default camera
//! with full noise, rendered, detected, identified lost-in-space and solved; then the same with
//! three false stars added to every star list.
//!
//! Criteria (issue 4): >= 99.5 % of the frames with at least 4 measured stars solved, none
//! wrongly (error above 60″); the normalised squared attitude error averages 3 ± 0.5. The sky is
//! the Hipparcos catalog of `data/`.

use rand::Rng;
use sextant_core::attitude::Attitude;
use sextant_core::measure::detect::DetectionConfig;
use sextant_core::measure::identify::{lost_in_space, Database, IdentifyConfig, Observed};
use sextant_core::measure::observe;
use sextant_core::measure::wahba::attitude_error_arcsec;
use sextant_core::sim::frame::{FixedPattern, FrameModel};
use sextant_core::sim::sky::stars_in_view;

fn run(false_stars: usize, seed: u64) -> (u32, u32, u32, f64) {
    let catalog = crate::frames::hipparcos();
    let model = FrameModel::default();
    let cam = model.camera;
    let db = Database::build(&catalog, IdentifyConfig::for_camera(cam.half_diagonal_fov_rad(), cam.focal_length_px()));
    let pattern = FixedPattern::new(&model);
    let mut rng = sextant_core::rng::stream(seed, &[]);
    let (mut eligible, mut solved, mut wrong) = (0u32, 0u32, 0u32);
    let mut nees = Vec::new();
    for k in 0..1000u64 {
        let truth = Attitude::random(&mut rng);
        let stars: Vec<_> = stars_in_view(&catalog, &model, &truth, [0.0; 3], 7.5, 6.0)
            .expect("view")
            .iter()
            .map(|t| t.pixel_star())
            .collect();
        let frame = model.render(&stars, &pattern, seed, k).expect("render");
        let mut obs: Vec<Observed> = observe(&frame, &model.instrument(), &DetectionConfig::default()).expect("detect");
        if obs.len() < 4 {
            continue;
        }
        eligible += 1;
        let brightest = obs.iter().map(|o| o.flux).fold(1.0, f64::max);
        for _ in 0..false_stars {
            let uv = [rng.random::<f64>() * 1023.0, rng.random::<f64>() * 1023.0];
            let d = cam.unproject(uv).expect("unproject").into_inner();
            obs.push(Observed { direction_sensor: d, sigma_rad: 0.05 / cam.focal_length_px(), flux: brightest });
        }
        if let Some(id) = lost_in_space(&db, &catalog, &obs) {
            let (cb, roll) = attitude_error_arcsec(&id.solution.attitude, &truth);
            if cb.hypot(roll) < 60.0 {
                solved += 1;
                let phi = (truth.sensor_from_inertial() * id.solution.attitude.inertial_from_sensor()).scaled_axis();
                let p_inv = id.solution.covariance_rad2.try_inverse().expect("covariance");
                nees.push((phi.transpose() * p_inv * phi)[0]);
            } else {
                wrong += 1;
            }
        }
    }
    (eligible, solved, wrong, nees.iter().sum::<f64>() / nees.len() as f64)
}

fn check(false_stars: usize, seed: u64) {
    let (eligible, solved, wrong, nees) = run(false_stars, seed);
    eprintln!(
        "identification, {false_stars} false stars: {solved} of {eligible} solved, {wrong} wrong, mean NEES {nees:.2}"
    );
    assert_eq!(wrong, 0, "{wrong} wrong attitudes accepted");
    assert!(f64::from(solved) >= 0.995 * f64::from(eligible), "solved {solved} of {eligible}");
    assert!((nees - 3.0).abs() < 0.5, "mean normalised squared error {nees}");
}

#[test]
fn lost_in_space_over_1000_attitudes() {
    check(0, 41);
}

#[test]
fn lost_in_space_over_1000_attitudes_with_3_false_stars() {
    check(3, 42);
}
